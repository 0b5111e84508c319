# Issue 25: the lateral-directional non-square problem. The Stevens & Lewis F-16's
# lateral block [beta, phi, p, r] with [aileron, rudder] (4 states, 2 inputs),
# linearised wings level at 502 ft/s, 10 000 ft, xcg 0.30 (the book's Example 3.8-1 at sea level: the ground is the data range's edge);
# a smooth bank-to-bank manoeuvre (phi a sine of +-30 deg, period 20 s) while the
# sideslip is held at zero, through the book's servos (20.2 rad/s lag, aileron +-21.5 deg
# at 80 deg/s, rudder +-30 deg at 120 deg/s).
name: f16_lateral_bank
description: Bank-to-bank (+-30 deg) with zero sideslip on the F-16's linear lateral-directional model, book servos
plant:
  model: f16_lateral
  V_t: 502.0        # ft/s
  altitude: 10000.0 # ft
  xcg: 0.30
controllers: [pseudo_inverse, squaring, squaring_exact, lqr]
design:
  Q: {track: [phi, beta], weight: 10.0}
  R: [1.0, 1.0]     # [aileron, rudder]
  gamma: 2.0
references:
  phi: {type: sine, amplitude: 0.5235987755982988, frequency: 0.3141592653589793}   # 30 deg, 20 s
actuators: {preset: f16_servos}
simulation:
  t_final: 40.0
  dt: 0.01
