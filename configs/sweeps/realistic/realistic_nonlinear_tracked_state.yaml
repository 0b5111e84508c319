# Issue 27: the thesis's Tables 3-4 (configs/sweeps/aircraft_tracked_state.yaml: the
# squaring law tuned to track each state in turn) on configs/realistic/realistic_nonlinear_flight_path.yaml
# (3 deg, 3 ft/s, the servos and stops, the retuned design; the nonlinear F-16).
name: realistic_nonlinear_tracked_state
description: Tracked state x controller at realistic amplitudes with servo limits (issue 27)
base: ../../realistic/realistic_nonlinear_flight_path.yaml
axes:
  - path: design.Q.track
    label: tracked
    values: [V_t, gamma_fp, q, theta]
tables:
  rows: tracked
  metrics: [rms_error, nrms_error, control_effort, diverged]
