# Issue 27: configs/realistic/realistic_nonlinear_flight_path.yaml from its realistic amplitude (3 deg,
# 3 ft/s: reference_scale 1) up to the thesis's 1 rad (reference_scale 19.099 = 1 rad /
# 3 deg), times the Q weight on the tracked state from 1e3 up to the thesis's 1e9, per
# law: where each law leaves the surfaces' linear range (the command's peak beyond its
# limit), where it diverges, its tracking error and its effort (docs/realistic.md).
name: realistic_nonlinear_flight_path_amplitude
description: Reference amplitude x Q weight on the realistic nonlinear flight path scenario (issue 27)
base: ../../realistic/realistic_nonlinear_flight_path.yaml
mode: grid
axes:
  - path: reference_scale
    label: scale
    range: {start: 1.0, stop: 19.099, num: 6, log: true}
  - path: design.Q.weight
    label: weight
    values: [1.0e3, 1.0e5, 3.0e7, 1.0e9]   # with the retuned design's weight
tables:
  rows: scale
  metrics: [rms_error, nrms_error, control_effort, diverged]
heatmap_metric: nrms_error
