# Issue 26 on the whole aircraft: the rudder failure of f16_rudder_failure.yaml (the
# six-degree-of-freedom Stevens & Lewis F-16, bank-to-bank +-30 deg, the book's servos,
# rudder lost at t = 10 s) for controllers that see only their sensors: all eight states
# measured at 100 Hz with noise (1 ft/s on V_t, about 0.1 deg and 0.1 deg/s on the angles
# and rates), moderate Dryden turbulence at 10 000 ft acting on the aircraft. Each
# controller feeds back its steady-state Kalman filter's estimate; the filter's model is
# the linearisation at the trim, so the process noise adds 0.1 per state on q, beta, p
# and r for what that model gets wrong at 30 deg of bank (with none the detector's
# lost-rudder hypothesis explains the nonlinear aircraft better than the nominal one and
# alarms within 3 s, failure or not; with 0.01 the no-failure twin still alarms in 25 of
# 40 runs: docs/estimation.md). Three controllers:
#   nominal     the thesis law, never told
#   detected    the same law; a bank of Kalman filters (nominal and each of the four
#               surfaces lost) driven by the surfaces' positions (the servos' position
#               sensors: their lags and limits are not taken for a failure) and a CUSUM
#               test every 10 ms, the threshold set for one false alarm per 100 hours;
#               it switches to the auto redesign for the input it isolates
#   scheduled   the same law switched 0.5 s after the failure (told), for comparison
# The no-failure twin is f16_rudder_failure_detected_twin.yaml.
name: f16_rudder_failure_detected
description: Rudder lost at t = 10 s in the six-degree-of-freedom F-16's bank-to-bank manoeuvre, in turbulence with noisy sensors; detected, scheduled and no reconfiguration
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 10000.0 # ft
  xcg: 0.30
  axes: all         # states V_t, gamma_fp, q, theta, beta, phi, p, r
controllers:
  - law: squaring
    name: nominal
    estimator: {type: kalman, process_noise: [0, 0, 0.1, 0, 0.1, 0, 0.1, 0.1]}
  - law: squaring
    name: detected
    estimator: {type: kalman, process_noise: [0, 0, 0.1, 0, 0.1, 0, 0.1, 0.1]}
    reconfigure:
      detect: {false_alarm_rate: 0.01, sample_time: 0.01, drive: surfaces}
      auto: true
  - law: squaring
    name: scheduled
    estimator: {type: kalman, process_noise: [0, 0, 0.1, 0, 0.1, 0, 0.1, 0.1]}
    reconfigure: {detection_delay: 0.5, auto: true}
design:
  Q: {track: [phi, beta], weight: 10.0}
  R: [1.0, 1.0, 1.0, 0.01]  # [elevator, throttle, aileron, rudder], as f16_rudder_failure
  gamma: 2.0
references:
  phi: {type: sine, amplitude: 0.5235987755982988, frequency: 0.3141592653589793}   # 30 deg, 20 s
actuators:
  preset: f16_servos
  rudder: {effectiveness: {scale: 0.0, onset: 10.0}}
sensors:
  - {state: V_t, noise: {intensity: 1.0e-2, sample_time: 0.01}}
  - {state: gamma_fp, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: q, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: theta, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: beta, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: phi, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: p, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: r, noise: {intensity: 3.0e-8, sample_time: 0.01}}
gust:
  altitude: 10000.0      # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
seed: 1
metrics:
  windows:
    before_failure: [0.0, 10.0]
    after_failure: [10.0, 30.0]
simulation:
  t_final: 30.0
  dt: 0.01
