# Issue 13: the small-amplitude variant of aircraft_nonlinear_gust.yaml: moderate Dryden
# turbulence at 500 ft (W20 = 30 kt, seed 1) through the air-relative airspeed and angle
# of attack (injection: plant), references 0.001 times the thesis's, the run started on
# them, and the actuators' physical stops, which the squaring law reaches in the gusts
# (without them it commands the engine below idle within 0.12 s).
name: aircraft_nonlinear_gust_small
description: Flight-path tracking on the nonlinear F-16 in moderate turbulence, references 0.001 x the thesis's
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
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
seed: 1
simulation:
  t_final: 30.0
  dt: 0.001
