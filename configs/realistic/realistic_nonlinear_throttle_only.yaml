# Issue 27: the thesis's throttle-only experiment on the nonlinear F-16
# (configs/aircraft_nonlinear_throttle_only.yaml) at 3 deg and 3 ft/s with the servos and
# stops; the design of configs/realistic/realistic_throttle_only.yaml (tuned on the linear
# model, configs/tune/realistic_throttle_only.yaml).
name: realistic_nonlinear_throttle_only
description: Flight-path tracking at 3 deg with the throttle alone on the nonlinear F-16, servos and stops (issue 27)
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 500.0   # ft
  gamma: 0.0        # deg
  xcg: 0.30
  engine: static
controllers:
  - pseudo_inverse
  - squaring
  - {law: squaring, name: squaring_sat, reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - {law: squaring, name: squaring_sat_conditional, antiwindup: conditional,
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - {law: squaring, name: squaring_sat_back, antiwindup: {rule: back_calculation, gain: 1.0},
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
design:
  Q: {track: gamma_fp, weight: 1554.0}
  R: [1000.0, 1.218]   # [elevator, throttle]: effort allocated to the throttle
  gamma: 1.333
references:
  V_t: {type: sine, amplitude: 3.0, frequency: 1.0}           # ft/s
  gamma_fp: {type: cosine, amplitude: -0.05236, frequency: 1.0}  # rad (3 deg)
  q: {type: sine, amplitude: 0.05236, frequency: 1.0}          # rad/s
  theta: {type: cosine, amplitude: -0.05236, frequency: 1.0}   # rad
initial_state: {gamma_fp: -0.05236, theta: -0.05236}   # start on the references
actuators:
  # the book's F-16 servos (preset f16_servos once it lands): elevator -25..25 deg at
  # 60 deg/s behind a 20.2 rad/s lag (Stevens & Lewis), throttle 0..1; as deviations
  # from the trim (elevator -1.94352 deg, throttle 0.149416 at 502 ft/s, 500 ft, xcg 0.30,
  # as in configs/aircraft_nonlinear_flight_path_small.yaml).
  elevator: {limits: [-0.40241, 0.47025], rate_limit: 1.0472, time_constant: 0.0495,
             effectiveness: 0.0}   # lost from t = 0; the controller is not told
  throttle: {limits: [-0.14941, 0.85058]}
simulation:
  t_final: 20.0
  dt: 0.01
