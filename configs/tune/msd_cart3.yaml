# Thesis section 5.2, future work: "the selection of parameters such as Q, R, in the LQR
# problem were not optimized ... Additionally, the optimization of gamma". The thesis
# design for cart-3 tracking (configs/msd_track_cart3.yaml: weight 1e9 on cart3_pos,
# R = 10 I, gamma = 20) is hand-picked and judged on the exact plant only. This study
# searches gamma, the tracked state's Q weight and both diagonal entries of R for the
# squaring law, scoring every trial on the same 20 plants whose cart masses and link
# stiffnesses are each drawn from U(0.8, 1.2) times nominal (laws always designed on the
# nominal plant). It minimises the 95th percentile of cart 3's RMS error over those
# plants with the 95th percentile of the total control effort no worse than the thesis
# design's on the same plants.
name: msd_cart3
description: Robust tuning of the squaring law for cart-3 tracking (thesis 5.2)
base: ../msd_track_cart3.yaml
set:
  uncertainty:
    - {parameter: mass, relative: 0.2}
    - {parameter: stiffness, relative: 0.2}
space:
  design.gamma: {log_uniform: [1.0, 200.0]}
  design.Q.weight: {log_uniform: [1.0e3, 1.0e12]}
  design.R.0: {log_uniform: [0.01, 1000.0]}
  design.R.1: {log_uniform: [0.01, 1000.0]}
objectives:
  - minimize: {controller: squaring, variable: cart3_pos, metric: rms_error}
constraints:
  - {controller: squaring, variable: total, metric: control_effort, max: base}
robust:
  realisations: 20
  aggregate: p95
sampler: tpe
seed: 1
trials: 100
