# Issue 27: the thesis's flight-path experiment (configs/aircraft_flight_path.yaml, thesis
# 4.2.3.1) at an amplitude an aircraft flies, with the surfaces' real limits.
# References: the thesis's waveforms (sine 1 rad/s on V_t and q, -cosine on gamma_fp and
# theta; q_d = d theta_d / dt) at 3 deg (0.05236 rad) of flight path and pitch, 3 deg/s
# of pitch rate and 3 ft/s of airspeed, instead of 1 rad and 1 ft/s.
# Design: the thesis's Q weight 1e9 on gamma_fp cannot work with limits (its squaring law
# commands 1.8e4 rad of elevator for this 3 deg reference and sits on its stops all run).
# Retuned with `smcsq tune configs/tune/realistic_flight_path.yaml` (the squaring law's
# gamma_fp RMS error under these limits, 100 trials, best trial 85: weight 2.8e7, gamma
# 5.2, R elevator 1525; rounded here to 3e7, 5 and 1500; docs/realistic.md). Controllers: the two thesis laws, and the squaring law with a sat reaching law
# without and with each anti-windup rule (the integral reaches the command only through
# the switching term, so anti-windup needs one).
name: realistic_flight_path
description: Flight-path tracking at 3 deg with the F-16's servos and stops (issue 27)
plant: {model: thesis_longitudinal}
controllers:
  - pseudo_inverse
  - squaring
  - {law: squaring, name: squaring_sat, reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - {law: squaring, name: squaring_sat_conditional, antiwindup: conditional,
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - {law: squaring, name: squaring_sat_back, antiwindup: {rule: back_calculation, gain: 1.0},
     reaching: {function: sat, eta: 0.1, boundary_layer: 0.1}}
  - law: squaring
    name: squaring_thesis_design   # the thesis's design, for comparison
    design:
      Q: {track: gamma_fp, weight: 1.0e9}
      R: [0.01, 1000.0]
      gamma: 20.0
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
  # the book's F-16 servos (preset f16_servos once it lands): elevator +-25 deg at
  # 60 deg/s behind a 20.2 rad/s lag (Stevens & Lewis), throttle 0..1 absolute; as
  # deviations from the trim throttle 0.149416 (502 ft/s, 500 ft, the trim of the
  # nonlinear configs).
  elevator: {limits: [-0.4363, 0.4363], rate_limit: 1.0472, time_constant: 0.0495}
  throttle: {limits: [-0.14941, 0.85058]}
simulation:
  t_final: 20.0
  dt: 0.01
