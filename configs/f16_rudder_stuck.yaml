# Issue 25: the thesis's own scenario (section 6): the rudder actuator fails, and the
# controller is to keep the aircraft flying on the remaining surfaces. The nonlinear
# six-degree-of-freedom Stevens & Lewis F-16 (axes: all; wings level at 502 ft/s,
# 10 000 ft, xcg 0.30: the lateral bank's trim) flies the bank-to-bank manoeuvre of f16_lateral_bank.yaml
# (phi a sine of +-30 deg, period 20 s, sideslip held at zero) through the book's servos;
# the rudder sticks at its trim position at t = 10 s (f16_rudder_failure.yaml: the
# rudder lost, effectiveness 0).
name: f16_rudder_stuck
description: Rudder stuck at its trim position at t = 10 s during a +-30 deg bank-to-bank manoeuvre on the six-degree-of-freedom F-16, book servos
plant:
  model: f16_nonlinear
  V_t: 502.0        # ft/s
  altitude: 10000.0 # ft
  xcg: 0.30
  axes: all         # states V_t, gamma_fp, q, theta, beta, phi, p, r
controllers:
  - squaring                              # the nominal law, not told of the failure
  - law: squaring                         # told 0.5 s after the failure, redesigned
    name: squaring_reconfigured
    reconfigure: {detection_delay: 0.5, auto: true}
  - law: squaring                         # designed for the aileron only (rudder
    name: squaring_aileron_only           # weighted 1e8) from t = 0
    design:
      Q: {track: [phi, beta], weight: 10.0}
      R: [1.0, 1.0, 1.0, 1.0e8]
      gamma: 2.0
  - pseudo_inverse
design:
  Q: {track: [phi, beta], weight: 10.0}
  R: [1.0, 1.0, 1.0, 0.01]  # [elevator, throttle, aileron, rudder]: the rudder cheap, so
                            # that the nominal law leans on it
  gamma: 2.0
references:
  phi: {type: sine, amplitude: 0.5235987755982988, frequency: 0.3141592653589793}   # 30 deg, 20 s
actuators:
  preset: f16_servos
  rudder: {stuck: {onset: 10.0, position: 0.0}}   # at its trim position
metrics:
  windows: {after_failure: [10.0, 30.0]}
simulation:
  t_final: 30.0
  dt: 0.01
