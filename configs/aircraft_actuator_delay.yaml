# Thesis section 5.2 ("time delays") on the aircraft: the flight-path case of section
# 4.2.3.1 with transport delays of 10 ms on the elevator and 50 ms on the throttle
# (servo and engine response). The thesis's design (Q weight 1e9) has gains near 3e5 and
# a delay margin of 38 microseconds (`smcsq design`), so any realistic delay destroys
# it; the same law designed with Q weight 1e3 on gamma_fp (gains near 140, margin 13.5 ms
# for a uniform delay) is flown beside it to show what a delay-tolerant design costs in
# tracking. The pseudo-inverse law is unstable without any delay on this plant.
name: aircraft_actuator_delay
description: Flight-path tracking with 10 ms elevator and 50 ms throttle delays (thesis 5.2)
plant:
  model: thesis_longitudinal
controllers:
  - pseudo_inverse
  - squaring
  - law: squaring
    name: squaring_q1e3
    design:
      Q: {track: gamma_fp, weight: 1.0e3}
      R: [0.01, 1000.0]
      gamma: 20.0
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [0.01, 1000.0]   # [elevator, throttle]: effort allocated to the elevator
  gamma: 20.0
references:
  V_t: {type: sine, amplitude: 1.0, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -1.0, frequency: 1.0}
  q: {type: sine, amplitude: 1.0, frequency: 1.0}
  theta: {type: cosine, amplitude: -1.0, frequency: 1.0}
actuators:
  elevator: {delay: 0.01}
  throttle: {delay: 0.05}
simulation:
  t_final: 30.0
  dt: 0.001
