# Issue 13: the small-amplitude variant of aircraft_nonlinear_flight_path.yaml, whose
# 1 rad references take the nonlinear F-16 out of its tables at once. References 0.001
# times the thesis's, the run started on them, and the actuators' physical stops (which
# this run never reaches): both laws stay inside the data range for the 30 s, and the
# error metrics agree with the same run on the linearisation within 1 % (the consistency
# test, tests/test_nonlinear.py; README).
name: aircraft_nonlinear_flight_path_small
description: Flight-path tracking on the nonlinear F-16, references 0.001 x the thesis's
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
  R: [0.01, 1000.0]   # [elevator, throttle]: effort allocated to the elevator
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
  elevator: {limits: [-0.40241, 0.47025]}   # rad
  throttle: {limits: [-0.14941, 0.85058]}
simulation:
  t_final: 30.0
  dt: 0.001
