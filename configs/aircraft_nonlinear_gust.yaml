# Issue 13: aircraft_gust.yaml (thesis section 4.2.3.2: moderate Dryden turbulence at
# 500 ft, W20 = 30 kt, MIL-F-8785C, seed 1) flown on the nonlinear F-16 trimmed at 502 ft/s,
# 500 ft, xcg 0.30. One difference from the linear config: the gust enters the aircraft
# (injection: plant), through the air-relative airspeed and angle of attack of the
# aerodynamic and thrust look-ups, V_air = V_t - u_g and alpha_air = alpha - w_g / V_t;
# injected at the output (the thesis's choice) it would only disturb what the controller
# measures. Both laws leave the tables' data range within a second with the thesis's
# 1 rad references; aircraft_nonlinear_gust_small.yaml is the variant that stays inside.
name: aircraft_nonlinear_gust
description: Flight-path tracking on the nonlinear F-16 in moderate Dryden turbulence (1 rad references)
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
