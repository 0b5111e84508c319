# Issue 27: the thesis's reconfiguration experiment (configs/aircraft_elevator_failure.yaml,
# thesis 5.2: the elevator lost at t = 10 s) on the realistic flight-path scenario
# (configs/realistic/realistic_flight_path.yaml: 3 deg, 3 ft/s, the F-16's servo limits,
# the retuned design). Controllers as in the thesis's experiment -- nominal (not told),
# reconfigured 0.5 s after the failure, throttle-only from t = 0 (the design of
# configs/realistic/realistic_throttle_only.yaml), pseudo-inverse -- and the reconfigured
# law with a sat reaching law without and with conditional anti-windup (after the
# failure the throttle sits on its stops).
name: realistic_elevator_failure
description: Elevator lost at t = 10 s at 3 deg with servos and stops; nominal, reconfigured, throttle-only, pseudo-inverse (issue 27)
plant: {model: thesis_longitudinal}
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
  # the book's F-16 servos (preset f16_servos once it lands): elevator +-25 deg at
  # 60 deg/s behind a 20.2 rad/s lag (Stevens & Lewis), throttle 0..1 absolute (as a
  # deviation from the trim throttle 0.149416); the elevator lost at t = 10 s.
  elevator: {limits: [-0.4363, 0.4363], rate_limit: 1.0472, time_constant: 0.0495,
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
