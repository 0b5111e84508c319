# The no-failure twin of f16_rudder_failure_detected.yaml (issue 26): the same aircraft,
# manoeuvre, turbulence, sensors and controllers, no failure. Its runs measure the
# detector's false alarms where the whole aircraft is flown (docs/estimation.md); the
# scheduled controller, with no failure to be told of, is left out.
name: f16_rudder_failure_detected_twin
description: No failure (the twin of f16_rudder_failure_detected) in the six-degree-of-freedom F-16's bank-to-bank manoeuvre, in turbulence with noisy sensors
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
design:
  Q: {track: [phi, beta], weight: 10.0}
  R: [1.0, 1.0, 1.0, 0.01]  # [elevator, throttle, aileron, rudder], as f16_rudder_failure
  gamma: 2.0
references:
  phi: {type: sine, amplitude: 0.5235987755982988, frequency: 0.3141592653589793}   # 30 deg, 20 s
actuators:
  preset: f16_servos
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
simulation:
  t_final: 30.0
  dt: 0.01
