# Thesis section 5.2, future work, on the aircraft (substitute A: Stevens & Lewis F-16,
# see the README). The thesis's flight-path design (configs/aircraft_flight_path.yaml:
# weight 1e9 on gamma_fp, R = diag(0.01, 1000), gamma = 20) is hand-picked. This study
# trades the flight-path RMS error against the control effort (two objectives, a Pareto
# front from NSGA-II) for the squaring law flying in moderate Dryden turbulence
# (W20 = 30 kt at 500 ft, MIL-F-8785C, injected into the output as in the thesis) on
# aircraft whose aerodynamic derivatives are each off by up to +-10 % (uniform):
# X_V, X_alpha, X_q (V_t row), Z_V and Z_alpha (gamma_fp row), M_alpha and M_q (q row).
# A derivative that sits in two entries of A in these coordinates (Z_alpha and M_alpha,
# in the gamma_fp and theta columns) gets one draw for both; X_alpha, which the theta
# column mixes with gravity, is perturbed in its gamma_fp entry only. Gravity and
# kinematic entries are exact. Each trial flies the same 8 aircraft and gust seeds.
name: aircraft_flight_path
description: Error-effort Pareto front of the squaring law in turbulence (thesis 5.2)
base: ../aircraft_flight_path.yaml
set:
  gust: {altitude: 500.0, intensity: moderate, spec: MIL-F-8785C, injection: output}
  seed: 1
  uncertainty:
    - {parameter: A, entries: [[V_t, V_t], [V_t, gamma_fp], [V_t, q], [gamma_fp, V_t], [q, q]],
       relative: 0.1}
    - {parameter: A, entries: [[gamma_fp, gamma_fp], [gamma_fp, theta]], relative: 0.1,
       shared: true}
    - {parameter: A, entries: [[q, gamma_fp], [q, theta]], relative: 0.1, shared: true}
space:
  design.gamma: {log_uniform: [1.0, 200.0]}
  design.Q.weight: {log_uniform: [1.0e3, 1.0e12]}
  design.R.0: {log_uniform: [1.0e-4, 100.0]}     # elevator
  design.R.1: {log_uniform: [0.1, 1.0e5]}        # throttle
objectives:
  - minimize: {controller: squaring, variable: gamma_fp, metric: rms_error}
  - minimize: {controller: squaring, variable: total, metric: control_effort}
robust:
  realisations: 8
  aggregate: mean
sampler: {type: nsga2, population_size: 16}
seed: 1
trials: 64
