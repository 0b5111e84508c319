# Issue 13: aircraft_throttle_only.yaml (thesis section 4.2.3.3: the elevator lost from
# t = 0, throttle only, R reversed; design notes section 8) flown on the nonlinear F-16,
# trimmed as in aircraft_nonlinear_flight_path.yaml (502 ft/s, 500 ft, xcg 0.30). The
# squaring law leaves the throttle's range (0..1, the power tables' data) at once; the
# pseudo-inverse law, whose throttle command stays small, flies the 30 s without tracking.
name: aircraft_nonlinear_throttle_only
description: Flight-path tracking with the throttle alone on the nonlinear F-16 (1 rad references)
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 500.0   # ft
  gamma: 0.0        # deg
  xcg: 0.30
  engine: static
controllers: [pseudo_inverse, squaring]
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [1000.0, 0.01]   # [elevator, throttle]: effort allocated to the throttle
  gamma: 20.0
references:
  V_t: {type: sine, amplitude: 1.0, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -1.0, frequency: 1.0}
  q: {type: sine, amplitude: 1.0, frequency: 1.0}
  theta: {type: cosine, amplitude: -1.0, frequency: 1.0}
simulation:
  t_final: 30.0
  dt: 0.001
actuators:
  elevator: {effectiveness: 0.0}   # lost from t = 0; the controller is not told
