# Issue 27: the thesis's gust experiment (configs/aircraft_gust.yaml, thesis 4.2.3.2:
# moderate Dryden turbulence injected into the output) on the realistic flight-path
# scenario (configs/realistic/realistic_flight_path.yaml: 3 deg, 3 ft/s, the F-16's servo
# limits). The flight-path design (weight 3e7, gamma 5, R elevator 1500) does not survive
# the gust in the measured output: it drives the elevator into its rate limit and
# oscillates (controller squaring_flight_path_design). Retuned for the gust with
# `smcsq tune configs/tune/realistic_gust.yaml` (60 trials, each scored by the worst of
# four gust realisations; best trial 51): weight 3.981e5, gamma 3.231, R elevator 2725.
name: realistic_gust
description: Flight-path tracking at 3 deg in moderate Dryden turbulence, servos and stops (issue 27)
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
    name: squaring_flight_path_design
    design:
      Q: {track: gamma_fp, weight: 3.0e7}
      R: [1500.0, 1000.0]   # [elevator, throttle]
      gamma: 5.0
design:
  Q: {track: gamma_fp, weight: 3.981e5}
  R: [2725.0, 1000.0]   # [elevator, throttle]
  gamma: 3.231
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
gust:
  altitude: 500.0        # ft
  intensity: moderate    # W20 = 30 kt
  spec: MIL-F-8785C
  injection: output
seed: 1
simulation:
  t_final: 20.0
  dt: 0.01
