# Issue 27: the thesis's gust experiment on the nonlinear F-16
# (configs/aircraft_nonlinear_gust.yaml: moderate Dryden turbulence through the
# aerodynamics) on the realistic nonlinear flight-path scenario (3 deg, 3 ft/s, servos and
# stops, the design of configs/realistic/realistic_gust.yaml).
name: realistic_nonlinear_gust
description: Flight-path tracking at 3 deg on the nonlinear F-16 in moderate turbulence, servos and stops (issue 27)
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
  # from the trim (elevator -1.94352 deg, throttle 0.149416 at 502 ft/s, 500 ft, xcg 0.30,
  # as in configs/aircraft_nonlinear_flight_path_small.yaml).
  elevator: {limits: [-0.40241, 0.47025], rate_limit: 1.0472, time_constant: 0.0495}
  throttle: {limits: [-0.14941, 0.85058]}
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
seed: 1
simulation:
  t_final: 20.0
  dt: 0.01
