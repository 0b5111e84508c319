"""Speed of the six-degree-of-freedom F-16 (issue 25; targets: a 30 s run of
configs/f16_rudder_failure.yaml with its four controllers within 4 s, one state derivative
within 15 us).

The run is the whole of ``smcsq run`` but the files: loading and validating the scenario
(the trims and linearisations), designing the four laws, simulating each 30 s run and its
metrics (``simulate_scenario``). The derivative is
:func:`smcsq.f16.sixdof.derivative_function`'s closure at the rudder-failure trim, the call
the integrator makes once per step, and, for comparison, the 13-state
:func:`smcsq.f16.sixdof.state_derivative` (arrays in and out) and the longitudinal model's
:func:`smcsq.f16.model.state_derivative_one`. The machine is shared and noisy: the
measurements are interleaved and their medians reported. Prints figures; asserts nothing.

Run: ``.venv/bin/python benchmarks/bench_f16_sixdof.py [repeats]``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

import smcsq  # noqa: E402, F401  (sets the one-thread BLAS default before numpy loads)
from smcsq.f16 import sixdof  # noqa: E402
from smcsq.f16.model import state_derivative_one  # noqa: E402
from smcsq.files.config import load_scenario  # noqa: E402
from smcsq.studies.runs import simulate_scenario  # noqa: E402

CONFIG = ROOT / "configs" / "f16_rudder_failure.yaml"


def run_seconds() -> tuple[float, float, int]:
    """Wall time of load + validate + design + simulate + metrics, and of the simulation
    part alone; the number of internal steps of all controllers."""
    start = time.perf_counter()
    spec = load_scenario(CONFIG).spec
    loaded = time.perf_counter()
    out = simulate_scenario(spec)
    end = time.perf_counter()
    steps = sum(len(tr.t) for tr in out.trajectories.values())
    return end - start, end - loaded, steps


def derivative_seconds(trim, number: int = 20_000) -> tuple[float, float, float]:
    """Per call: the integrator's derivative closure, the 13-state array function and the
    longitudinal model's."""
    f = sixdof.derivative_function(trim.params, "static")
    # plain floats, as the integrator passes them (v.tolist()); numpy scalars are slower
    v = [float(a) for a in (*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u, 0, 0, 0)]
    start = time.perf_counter()
    for _ in range(number):
        f(*v)
    closure = (time.perf_counter() - start) / number
    x, u = np.array(trim.x), np.array(trim.u)
    n13 = number // 4
    start = time.perf_counter()
    for _ in range(n13):
        sixdof.state_derivative(x, u, trim.params, "static")
    full = (time.perf_counter() - start) / n13
    xl = [trim.airspeed, trim.alpha, trim.theta, 0.0, trim.altitude, trim.power]
    ul = [trim.elevator_deg, trim.throttle]
    start = time.perf_counter()
    for _ in range(number):
        state_derivative_one(xl, ul, trim.params, "static")
    longitudinal = (time.perf_counter() - start) / number
    return closure, full, longitudinal


def main(repeats: int = 5) -> None:
    trim = load_scenario(CONFIG).spec.nonlinear.trim
    runs, sims, derivs = [], [], []
    steps = 0
    run_seconds()  # warm-up (imports, caches)
    for _ in range(repeats):  # interleaved: a run, then the derivatives
        total, sim, steps = run_seconds()
        runs.append(total)
        sims.append(sim)
        derivs.append(derivative_seconds(trim))
    med = statistics.median
    print(f"f16_rudder_failure.yaml, 4 controllers x 30 s ({steps} output samples), "
          f"median of {repeats}:")
    print(f"  load + validate + design + simulate + metrics: {med(runs):.2f} s "
          f"(min {min(runs):.2f}, max {max(runs):.2f}; target <= 4 s)")
    print(f"  of which simulate + metrics: {med(sims):.2f} s")
    closure, full, lon = (med(d[i] for d in derivs) for i in range(3))
    fastest = min(d[0] for d in derivs)
    print(f"  one six-degree-of-freedom derivative (the integrator's call): "
          f"{closure * 1e6:.1f} us, fastest repeat {fastest * 1e6:.1f} us (target <= 15 us)")
    print(f"  sixdof.state_derivative (13 states, arrays): {full * 1e6:.1f} us; "
          f"the longitudinal state_derivative_one: {lon * 1e6:.1f} us")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
