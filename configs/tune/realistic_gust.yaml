# Issue 27: how the design of configs/realistic/realistic_flight_path.yaml was chosen.
# The thesis's weight 1e9 on gamma_fp makes the squaring law command 1.8e4 rad of
# elevator for a 3 deg reference; under the F-16's servo limits it sits on its stops.
# This study searches Q weight, gamma and the elevator's R for the squaring law's
# flight-path RMS error in moderate turbulence under those limits (one objective, TPE, 60
# trials), scored as the worst (p95) over four gust realisations: a design tuned on one
# gust fits that gust (one-realisation optimum 0.0088 rad, 0.11 rad on another).
name: realistic_gust
description: Retuning the squaring law for 3 deg flight-path tracking in turbulence under servo limits
base: ../realistic/realistic_gust.yaml
set:
  controllers: [squaring]
space:
  design.Q.weight: {log_uniform: [1.0e2, 1.0e9]}
  design.gamma: {log_uniform: [0.3, 20.0]}
  design.R.0: {log_uniform: [0.01, 1.0e4]}
objectives:
  - minimize: {controller: squaring, variable: gamma_fp, metric: rms_error}
robust: {realisations: 4, aggregate: p95}
seed: 1
trials: 60
