# Issue 26: the Kalman filters of msd_kalman.yaml against the noise level of the cart-1
# position sensor (redesigned at each point from the noise they are told about).
name: msd_kalman_noise
description: Cart-1 sensor noise intensity x estimator (msd_kalman.yaml)
base: ../msd_kalman.yaml
axes:
  - path: sensors.0.noise.intensity
    label: noise
    values: [1.0e-8, 1.0e-6, 1.0e-4]
tables:
  rows: noise
  metrics: [rms_error, control_effort, estimation_error_rms]
