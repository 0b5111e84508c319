# Issue 26: a controller that sees only its sensors. The four-cart chain of
# msd_track_cart1.yaml (thesis 4.1.5 design), but only the two actuated carts' positions
# are measured, each with band-limited white noise, and a random force acts on cart 1.
# The squaring law feeds back a state estimate: the steady-state Kalman filter on the
# design plant (process noise: the force's intensity; measurement noise: the sensors'),
# the digital controller (10 ms) uses the discrete Kalman predictor (dlqe at its sample
# time). (A Luenberger observer from two sensors has no unique gain -- scipy's
# place_poles picks one that depends on the states' order -- so it is tested in
# tests/test_estimation.py, not kept as a golden file.)
name: msd_kalman
description: Four mass-spring-damper, two noisy position sensors, continuous and digital Kalman filters
plant:
  model: mass_spring_damper
  carts: 4
  actuated_carts: [1, 4]
controllers:
  - {law: squaring, name: kalman, estimator: {type: kalman}}
  - {law: squaring, name: kalman_digital, sample_time: 0.01, estimator: {type: kalman}}
design:
  Q: {track: cart1_pos, weight: 1.0e9}
  R: [10.0, 10.0]
  gamma: 20.0
references:
  cart1_pos: {type: sine, amplitude: 1.0, frequency: 1.0}
  cart1_vel: {type: cosine, amplitude: 1.0, frequency: 1.0}
sensors:
  - {state: cart1_pos, noise: {intensity: 1.0e-6, sample_time: 0.01}}
  - {state: cart4_pos, noise: {intensity: 1.0e-6, sample_time: 0.01}}
disturbances:
  - {name: push, target: input, channel: u1, type: white_noise, intensity: 0.01,
     sample_time: 0.01}
seed: 7
simulation:
  t_final: 30.0
  dt: 0.001
