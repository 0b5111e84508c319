# Reconfiguration after a failure (thesis section 5.2, closing paragraph): the elevator
# is lost (effectiveness 0) at t = 10 s while the aircraft tracks the thesis's flight-path
# reference (section 4.2.3.1). Four controllers:
#   nominal        the thesis law designed for the elevator (R = diag(0.01, 1000)), not told
#   reconfigured   the same law, redesigned 0.5 s after the failure on the plant it then
#                  believes in (the elevator removed; smcsq.reconfigure states the rule)
#   throttle_only  the thesis law designed for the throttle from t = 0 (R = diag(1000, 0.01),
#                  as configs/aircraft_throttle_only.yaml)
#   pseudo_inverse the legacy law (it does not track even before the failure)
# Substitute A (Stevens & Lewis F-16, 502 ft/s, sea level) with the thesis's B (eq. 133).
name: aircraft_elevator_failure
description: Elevator lost at t = 10 s; nominal, reconfigured, throttle-only and pseudo-inverse laws
plant:
  model: thesis_longitudinal
controllers:
  - {law: squaring, name: nominal}
  - {law: squaring, name: reconfigured, reconfigure: {detection_delay: 0.5, auto: true}}
  - law: squaring
    name: throttle_only
    design:
      Q: {track: gamma_fp, weight: 1.0e9}
      R: [1000.0, 0.01]   # [elevator, throttle]: effort allocated to the throttle
      gamma: 20.0
  - pseudo_inverse
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [0.01, 1000.0]       # [elevator, throttle]: effort allocated to the elevator
  gamma: 20.0
references:
  V_t: {type: sine, amplitude: 1.0, frequency: 1.0}
  gamma_fp: {type: cosine, amplitude: -1.0, frequency: 1.0}
  q: {type: sine, amplitude: 1.0, frequency: 1.0}
  theta: {type: cosine, amplitude: -1.0, frequency: 1.0}
actuators:
  elevator: {effectiveness: {scale: 0.0, onset: 10.0}}
metrics:
  windows:
    before_failure: [0.0, 10.0]
    after_failure: [10.0, 30.0]
    after_switch: [10.5, 30.0]
simulation:
  t_final: 30.0
  dt: 0.001
