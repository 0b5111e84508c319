# Issue 27: the thesis's throttle-only experiment (configs/aircraft_throttle_only.yaml,
# thesis 4.2.3.3) at 3 deg of flight path and pitch and 3 ft/s of airspeed, with the
# F-16's servo limits and the elevator lost from t = 0. Design: the thesis's weight 1e9
# with R = diag(1000, 0.01) asks the throttle for thousands of times its range;
# retuned with `smcsq tune configs/tune/realistic_throttle_only.yaml` (100 trials, best
# trial 58: weight 1554, gamma 1.333, R throttle 1.218). Even so the throttle alone
# cannot fly 3 deg of flight path at 1 rad/s within 0..1 (docs/realistic.md).
name: realistic_throttle_only
description: Flight-path tracking at 3 deg with the throttle alone (elevator lost from t = 0), servos and stops (issue 27)
plant: {model: thesis_longitudinal}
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
  # the book's F-16 servos (preset f16_servos once it lands): elevator +-25 deg at
  # 60 deg/s behind a 20.2 rad/s lag (Stevens & Lewis), throttle 0..1 absolute; as
  # deviations from the trim throttle 0.149416 (502 ft/s, 500 ft, the trim of the
  # nonlinear configs).
  elevator: {limits: [-0.4363, 0.4363], rate_limit: 1.0472, time_constant: 0.0495,
             effectiveness: 0.0}
  throttle: {limits: [-0.14941, 0.85058]}
# the elevator is lost from t = 0 (effectiveness 0); the controller is not told
simulation:
  t_final: 20.0
  dt: 0.01
