# Issue 13: aircraft_flight_path.yaml (thesis section 4.2.3.1) flown on the nonlinear
# Stevens & Lewis F-16 instead of a linear model. The laws are designed on the F-16's own
# linearisation at the trim (so its own B, not the thesis's eq. 133): 502 ft/s, xcg 0.30,
# level flight as in the book's Example 3.8-1, but at 500 ft instead of sea level, so that
# a descent does not leave the thrust tables' altitude range (0 to 50 000 ft) at once.
# Same references (1 rad), gamma, Q and R as the linear config. Both laws leave the
# tables' data range within a second (the squaring law asks for 1.7e7 deg of elevator at
# t = 0); aircraft_nonlinear_flight_path_small.yaml is the variant that stays inside.
name: aircraft_nonlinear_flight_path
description: Flight-path tracking on the nonlinear F-16 with the thesis's 1 rad references
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 500.0   # ft
  gamma: 0.0        # deg
  xcg: 0.30
  engine: static    # thrust follows the throttle (as in the linearisation)
controllers: [pseudo_inverse, squaring]
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [0.01, 1000.0]   # [elevator, throttle]: effort allocated to the elevator
  gamma: 20.0
references:
  V_t: {type: sine, amplitude: 1.0, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -1.0, frequency: 1.0}
  q: {type: sine, amplitude: 1.0, frequency: 1.0}
  theta: {type: cosine, amplitude: -1.0, frequency: 1.0}
simulation:
  t_final: 30.0
  dt: 0.001
