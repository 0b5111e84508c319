# Beyond the thesis: the turbulence of aircraft_gust.yaml (assumed values: moderate,
# W20 = 30 kt, at 500 ft, MIL-F-8785C, trim airspeed 502 ft/s, the same seed) injected
# physically into the plant instead of into the output: the air-relative perturbations
# dV = -u_g (ft/s) and dalpha = -w_g / V (rad) act through the aerodynamic derivatives,
# xdot += A[:, V_t] dV + A[:, theta] dalpha (design notes section 4). What is measured
# and tracked is the true state. Design as in aircraft_flight_path.yaml.
name: aircraft_gust_plant
description: Flight-path tracking in moderate Dryden turbulence injected into the plant
plant:
  model: thesis_longitudinal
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
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
seed: 1
simulation:
  t_final: 30.0
  dt: 0.001
