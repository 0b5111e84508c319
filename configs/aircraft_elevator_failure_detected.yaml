# Issue 26: the elevator failure of aircraft_elevator_failure.yaml (lost at t = 10 s)
# for controllers that see only their sensors, in moderate Dryden turbulence (as
# aircraft_gust_plant.yaml, acting on the dynamics) with noisy sensors on all four states
# (100 Hz samples; standard deviations 1 ft/s on V_t, about 0.1 deg and 0.1 deg/s on
# the angles and the pitch rate). Every controller feeds back its steady-state Kalman
# filter's estimate (the gust forming filters in its model). Three controllers:
#   nominal     the thesis law designed for the elevator, never told
#   detected    the same law; it detects the failure itself -- a bank of Kalman filters
#               (nominal, elevator lost, throttle lost) and a CUSUM test on their
#               likelihoods every 10 ms, the threshold set for one false alarm per 100
#               hours -- and switches to the auto redesign for the input it isolated
#   scheduled   the same law switched 0.5 s after the failure (detection_delay: the
#               simulator tells it), for comparison
# The no-failure twin is aircraft_elevator_failure_detected_twin.yaml.
name: aircraft_elevator_failure_detected
description: Elevator lost at t = 10 s in turbulence with noisy sensors; detected, scheduled and no reconfiguration
plant:
  model: thesis_longitudinal
controllers:
  - {law: squaring, name: nominal, estimator: {type: kalman}}
  - law: squaring
    name: detected
    estimator: {type: kalman}
    reconfigure: {detect: {false_alarm_rate: 0.01, sample_time: 0.01}, auto: true}
  - law: squaring
    name: scheduled
    estimator: {type: kalman}
    reconfigure: {detection_delay: 0.5, auto: true}
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [0.01, 1000.0]       # [elevator, throttle]: effort allocated to the elevator
  gamma: 20.0
references:
  V_t: {type: sine, amplitude: 1.0, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -1.0, frequency: 1.0}
  q: {type: sine, amplitude: 1.0, frequency: 1.0}
  theta: {type: cosine, amplitude: -1.0, frequency: 1.0}
actuators:
  elevator: {effectiveness: {scale: 0.0, onset: 10.0}}
sensors:
  - {state: V_t, noise: {intensity: 1.0e-2, sample_time: 0.01}}
  - {state: gamma_fp, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: q, noise: {intensity: 3.0e-8, sample_time: 0.01}}
  - {state: theta, noise: {intensity: 3.0e-8, sample_time: 0.01}}
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
seed: 1
metrics:
  windows:
    before_failure: [0.0, 10.0]
    after_failure: [10.0, 30.0]
    after_switch: [12.0, 30.0]
simulation:
  t_final: 30.0
  dt: 0.001
