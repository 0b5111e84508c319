# Issue 27: configs/realistic/realistic_elevator_failure.yaml (the thesis's
# reconfiguration experiment at 3 deg and 3 ft/s with the servos and stops) on the
# nonlinear F-16, the designs tuned on the linear model.
name: realistic_nonlinear_elevator_failure
description: Elevator lost at t = 10 s at 3 deg on the nonlinear F-16 with servos and stops (issue 27)
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 500.0   # ft
  gamma: 0.0        # deg
  xcg: 0.30
  engine: static
controllers:
  - {law: squaring, name: nominal}
  - {law: squaring, name: reconfigured, reconfigure: {detection_delay: 0.5, auto: true}}
  - law: squaring
    name: throttle_only
    design:
      Q: {track: gamma_fp, weight: 1554.0}
      R: [1000.0, 1.218]   # [elevator, throttle]: effort allocated to the throttle
      gamma: 1.333
  - pseudo_inverse
  - {law: squaring, name: reconfigured_sat, reconfigure: {detection_delay: 0.5, auto: true},
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - {law: squaring, name: reconfigured_sat_conditional, antiwindup: conditional,
     reconfigure: {detection_delay: 0.5, auto: true},
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
design:
  Q: {track: gamma_fp, weight: 3.0e7}
  R: [1500.0, 1000.0]   # [elevator, throttle]
  gamma: 5.0
references:
  V_t: {type: sine, amplitude: 3.0, frequency: 1.0}           # ft/s
  gamma_fp: {type: cosine, amplitude: -0.05236, frequency: 1.0}  # rad (3 deg)
  q: {type: sine, amplitude: 0.05236, frequency: 1.0}          # rad/s
  theta: {type: cosine, amplitude: -0.05236, frequency: 1.0}   # rad
initial_state: {gamma_fp: -0.05236, theta: -0.05236}   # start on the references
actuators:
  # the book's F-16 servos (preset f16_servos once it lands): elevator -25..25 deg at
  # 60 deg/s behind a 20.2 rad/s lag (Stevens & Lewis), throttle 0..1; as deviations
  # from the trim (elevator -1.94352 deg, throttle 0.149416); the elevator lost at 10 s.
  elevator: {limits: [-0.40241, 0.47025], rate_limit: 1.0472, time_constant: 0.0495,
             effectiveness: {scale: 0.0, onset: 10.0}}
  throttle: {limits: [-0.14941, 0.85058]}
metrics:
  windows:
    before_failure: [0.0, 10.0]
    after_failure: [10.0, 20.0]
    after_switch: [10.5, 20.0]
simulation:
  t_final: 20.0
  dt: 0.01
