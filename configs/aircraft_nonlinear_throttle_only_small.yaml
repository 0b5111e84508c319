# Issue 13: the small-amplitude variant of aircraft_nonlinear_throttle_only.yaml (elevator
# lost from t = 0, throttle only). References 0.001 times the thesis's, the run started on
# them; the throttle has its physical stops (idle and full), which the squaring law
# reaches (without them it commands the engine below idle after 2.6 s).
name: aircraft_nonlinear_throttle_only_small
description: Throttle-only flight-path tracking on the nonlinear F-16, references 0.001 x the thesis's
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
references:   # the thesis's references scaled by 0.001
  V_t: {type: sine, amplitude: 0.001, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -0.001, frequency: 1.0}
  q: {type: sine, amplitude: 0.001, frequency: 1.0}
  theta: {type: cosine, amplitude: -0.001, frequency: 1.0}
# Start on the reference: with the squaring law's gain (2.5e5 rad of elevator per rad of
# gamma_fp error) even the scaled initial error of 0.001 rad would ask for 250 rad of
# elevator at t = 0.
initial_state: {gamma_fp: -0.001, theta: -0.001}
actuators:
  # The physical stops: the tables' elevator range -25..25 deg and the throttle's 0..1,
  # as deviations from the trim (elevator -1.94352 deg, throttle 0.149416 at 502 ft/s,
  # 500 ft, xcg 0.30; a test checks these numbers). The linear configs have no limits.
  elevator: {effectiveness: 0.0, limits: [-0.40241, 0.47025]}   # lost from t = 0
  throttle: {limits: [-0.14941, 0.85058]}
simulation:
  t_final: 30.0
  dt: 0.001
