# Thesis section 5.2 ("more accurate actuator effects such as time delays"): the cart-3
# case of section 4.1.5 (Q weight 1e9 on cart 3, R = 10 I, gamma = 20) with a pure
# 20 ms delay between the controller and both actuators, for the four laws. `smcsq
# design` reports each law's delay margin (the squaring and LQR laws share their state
# feedback, hence their margin: about 17.6 ms; the exact law about 14.2 ms; the
# pseudo-inverse law about 80 ms), so 20 ms is beyond the high-gain laws' margins.
name: msd_input_delay
description: Cart-3 tracking with a 20 ms transport delay on both inputs (thesis 5.2 "time delays")
plant:
  model: mass_spring_damper
  carts: 4
  actuated_carts: [1, 4]
  mass: 1.0        # kg
  stiffness: 36.0  # N/m
  damping: 0.6     # N s/m
controllers: [pseudo_inverse, squaring, squaring_exact, lqr]
input_delay: 0.02   # s, between the controller and both actuators
design:
  Q: {track: cart3_pos, weight: 1.0e9}
  R: [10.0, 10.0]
  gamma: 20.0
references:
  cart1_pos: {type: sine, amplitude: 1.0, frequency: 1.0}
  cart2_pos: {type: sine, amplitude: 1.0, frequency: 1.0}
  cart3_pos: {type: sine, amplitude: 1.0, frequency: 1.0}
  cart4_pos: {type: sine, amplitude: 1.0, frequency: 1.0}
  cart1_vel: {type: cosine, amplitude: 1.0, frequency: 1.0}
  cart2_vel: {type: cosine, amplitude: 1.0, frequency: 1.0}
  cart3_vel: {type: cosine, amplitude: 1.0, frequency: 1.0}
  cart4_vel: {type: cosine, amplitude: 1.0, frequency: 1.0}
simulation:
  t_final: 30.0
  dt: 0.001
