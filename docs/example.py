"""smcsq from Python: the thesis's cart-3 comparison and a throttle-only flight, both
built from dicts (no scenario file), printed as tables, one figure saved.

    python docs/example.py [OUT_DIR]        # figure into OUT_DIR (default: example_out/)

The test suite runs this script (tests/test_api.py) and checks what it prints against
the committed results of the same scenarios (results/*/metrics.csv).
"""

import sys
from pathlib import Path

import matplotlib.pyplot as plt

import smcsq

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_out")
out.mkdir(parents=True, exist_ok=True)

# --- 1. Four carts, track cart 3 (thesis section 4.1.5, Tables 1-2) -------------------
sine = {"type": "sine", "amplitude": 1.0, "frequency": 1.0}
cosine = {"type": "cosine", "amplitude": 1.0, "frequency": 1.0}
cart3 = smcsq.load({
    "name": "msd_track_cart3",
    "plant": {"model": "mass_spring_damper", "carts": 4, "actuated_carts": [1, 4]},
    "controllers": ["pseudo_inverse", "squaring", "squaring_exact"],
    "design": {"Q": {"track": "cart3_pos", "weight": 1e9}, "R": [10.0, 10.0], "gamma": 20.0},
    "references": {**{f"cart{i}_pos": sine for i in range(1, 5)},
                   **{f"cart{i}_vel": cosine for i in range(1, 5)}},
    "simulation": {"t_final": 30.0, "dt": 0.001},
})
res = smcsq.simulate(cart3)
m = res.metrics
table = m[((m.variable == "cart3_pos") & (m.metric == "rms_error"))
          | ((m.variable == "total") & (m.metric == "control_effort"))]
print("cart 3 tracked: RMS error of cart3_pos [m] and total control effort [N]")
print(table.pivot(index="controller", columns="metric", values="value")
      .to_string(float_format=lambda v: f"{v:.6g}"))
ratio = (res.value("pseudo_inverse", "rms_error", "cart3_pos")
         / res.value("squaring", "rms_error", "cart3_pos"))
print(f"pseudo-inverse / squaring RMS error ratio: {ratio:.1f}")
T = res.design["squaring"].frame("T")
print("squaring matrix T (thesis eq. 121):")
print(T.round(4).to_string())
print(f"delay margin of the squaring law: {1e3 * res.design['squaring'].delay_margin:.1f} ms")

# --- 2. Elevator lost: flight-path tracking on the throttle (thesis 4.2.3.3) -----------
throttle_only = smcsq.load({
    "name": "aircraft_throttle_only",
    "plant": {"model": "thesis_longitudinal"},
    "controllers": ["pseudo_inverse", "squaring"],
    "design": {"Q": {"track": "gamma_fp", "weight": 1e9}, "R": [1000.0, 0.01],
               "gamma": 20.0},
    "references": {"V_t": {"type": "sine"}, "q": {"type": "sine"},
                   "gamma_fp": {"type": "cosine", "amplitude": -1.0},
                   "theta": {"type": "cosine", "amplitude": -1.0}},
    "actuators": {"elevator": {"effectiveness": 0.0}},
    "simulation": {"t_final": 30.0, "dt": 0.001},
})
flight = smcsq.simulate(throttle_only)
for c in flight.controllers:
    state = "diverged" if c in flight.diverged else "ok"
    print(f"{c}: gamma_fp RMS error {flight.value(c, 'rms_error', 'gamma_fp'):.4g} rad, "
          f"throttle effort {flight.value(c, 'control_effort', 'throttle'):.4g} ({state})")
ts = flight.timeseries("squaring", stride=100)
print(ts[["gamma_fp", "gamma_fp_ref", "throttle_cmd"]].iloc[::50].round(4).to_string())

figures = flight.plot("tracking")
figures["tracking"].savefig(out / "throttle_only_tracking.png", dpi=90)
plt.close("all")
print(f"figure: {out / 'throttle_only_tracking.png'}")
