"""Speed of the nonlinear F-16 model (issue 13): one state derivative (single-state path
and vectorised path), a batch of 1000, one trim and one linearisation.

The later target is a 30 s nonlinear run of one controller within 2 s, roughly 30 000 to
120 000 derivative evaluations; the figures printed here say how much of that budget the
derivative itself takes. Prints figures; asserts nothing.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_f16.py``.
"""

from __future__ import annotations

import time

import smcsq  # noqa: F401  (first: its one-thread BLAS default, before numpy loads)

# isort: split
import numpy as np

from smcsq.f16.linearise import linearise
from smcsq.f16.model import F16Parameters, state_derivative, state_derivative_one
from smcsq.f16.trim import trim


def per_call(fn, number: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` seconds per call over ``number`` calls."""
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def main() -> None:
    params = F16Parameters(xcg=0.30)
    t = trim(502.0, 0.0, 0.0, params=params)
    x, u = np.array(t.x), np.array(t.u)
    rng = np.random.default_rng(0)
    xb = x + rng.normal(0.0, [10.0, 0.02, 0.02, 0.05, 50.0, 1.0], (1000, 6))
    ub = u + rng.normal(0.0, [1.0, 0.02], (1000, 2))

    one = per_call(lambda: state_derivative_one(x, u, params), 20_000)
    vec1 = per_call(lambda: state_derivative(x, u, params), 2_000)
    batch = per_call(lambda: state_derivative(xb, ub, params), 200)
    t_trim = per_call(lambda: trim(502.0, 0.0, 0.0, params=params), 20)
    t_lin = per_call(lambda: linearise(t), 50)

    print("F-16 longitudinal model (502 ft/s, sea level, xcg 0.30)")
    print(f"  derivative, single-state path : {one * 1e6:8.2f} us")
    print(f"  derivative, vectorised, 1 state: {vec1 * 1e6:8.2f} us")
    print(f"  derivative, batch of 1000     : {batch * 1e3:8.3f} ms "
          f"({batch / 1000 * 1e6:.3f} us per state)")
    print(f"  trim                          : {t_trim * 1e3:8.2f} ms "
          f"({t.evaluations} residual evaluations)")
    print(f"  linearisation (16 evaluations): {t_lin * 1e3:8.3f} ms")
    for n in (30_000, 120_000):
        print(f"  {n:>7} single-state evaluations: {n * one:.2f} s of the 2 s budget")


if __name__ == "__main__":
    main()
