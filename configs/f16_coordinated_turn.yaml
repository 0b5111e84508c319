# Issue 25: hold a steady 30 deg coordinated turn of the nonlinear six-degree-of-freedom
# Stevens & Lewis F-16 (axes: all; trimmed at 502 ft/s, 500 ft, xcg 0.30 in the turn the
# book's turn-coordination constraint gives for bank 30 deg) in the thesis's moderate
# Dryden turbulence at 500 ft (MIL-F-8785C, W20 = 30 kt), now with the lateral component
# v_g (sigma_v = sigma_u, L_v = L_u), acting on the aircraft through the air-relative
# airspeed, angle of attack and sideslip. Every state is held at its trim (references
# zero: deviations), bank and sideslip weighted; the book's servos.
name: f16_coordinated_turn
description: Hold a 30 deg coordinated turn of the six-degree-of-freedom F-16 in moderate Dryden turbulence (u_g, v_g, w_g), book servos
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 500.0   # ft
  xcg: 0.30
  axes: all
  bank: 30.0        # deg: the coordinated turn's bank (its turn rate is solved for)
controllers: [pseudo_inverse, squaring, squaring_exact, lqr]
design:
  Q: {track: [phi, beta], weight: 10.0}
  R: [1.0, 1.0, 1.0, 1.0]   # [elevator, throttle, aileron, rudder]
  gamma: 2.0
actuators: {preset: f16_servos}
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: plant
  lateral: true
seed: 1
simulation:
  t_final: 30.0
  dt: 0.01
