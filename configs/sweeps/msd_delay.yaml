# Thesis section 5.2 ("time delays"): the cart-3 case with a uniform input delay swept
# from 0 past every law's delay margin (`smcsq design configs/msd_input_delay.yaml`:
# squaring and LQR 17.6 ms, squaring_exact 14.2 ms, pseudo-inverse 80 ms).
# tables/diverged.csv shows where each law fails, tables/rms_error.csv how the tracking
# of cart 3 degrades before that.
name: msd_delay
description: Uniform input delay x law (cart-3 tracking)
base: ../msd_input_delay.yaml
axes:
  - path: input_delay
    label: delay
    values: [0.0, 0.005, 0.01, 0.013, 0.015, 0.017, 0.019, 0.025, 0.05, 0.075, 0.085, 0.1]
tables:
  rows: delay
  metrics: [rms_error, control_effort]
