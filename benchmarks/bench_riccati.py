"""The Riccati solve of large plants (issue 30): smcsq's solver (``smcsq.control.riccati``:
the matrix sign function with Newton-Kleinman refinement from ``FAST_FROM`` states on)
against ``scipy.linalg.solve_continuous_are`` (today's solver, and what python-control
uses without slycot) on the 200-cart chain (400 states, the thesis's 1e9 tracking
weight), with the accuracy of each (the CARE residual ``||Res||_1 / ||X||_1`` and the
distance to scipy's solution); SLICOT's ``sb02md``/``sb02od`` (slycot) too when slycot
is importable (it is not a dependency: ``pip install slycot`` to compare). Paired,
interleaved runs, medians; prints the machine's load. Asserts nothing.

Run: ``.venv/bin/python benchmarks/bench_riccati.py [--repeat N]``.
"""

from __future__ import annotations

import argparse

from common import load_probe, paired, report, report_load

# isort: split
import numpy as np
import scipy.linalg

from smcsq.control import riccati
from smcsq.models import plants


def cart_problem(N: int):
    plant = plants.mass_spring_damper(N, [1, N])
    Q = np.eye(2 * N)
    Q[2, 2] = 1e9
    return plant.A, plant.B, Q, 10 * np.eye(2)


def slycot_solvers(A, B, Q, R):
    try:
        import slycot
    except ImportError:
        return {}
    n, m = B.shape
    G = B @ np.linalg.solve(R, B.T)
    return {
        "slycot sb02md (Schur of H)": lambda: slycot.sb02md(n, A, G, Q, "C")[0],
        "slycot sb02od (pencil)": lambda: slycot.sb02od(n, m, A, B, Q, R, "C")[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--all", action="store_true", help="100 carts as well as 200")
    args = parser.parse_args()
    report_load(load_probe())
    for N in ((100, 200) if args.all else (200,)):
        A, B, Q, R = cart_problem(N)
        G = B @ np.linalg.solve(R, B.T)
        solvers = {"scipy solve_continuous_are (today)":
                   lambda A=A, B=B, Q=Q, R=R: scipy.linalg.solve_continuous_are(A, B, Q, R),
                   "smcsq sign function + Newton-Kleinman":
                   lambda A=A, B=B, Q=Q, R=R: riccati.solve_care(A, B, Q, R)}
        solvers.update(slycot_solvers(A, B, Q, R))
        answers = {name: fn() for name, fn in solvers.items()}
        times = dict(zip(solvers, paired(list(solvers.values()), repeat=args.repeat),
                         strict=True))
        X_ref = answers["scipy solve_continuous_are (today)"]
        print(f"\nRiccati solve, {N} carts ({2 * N} states), medians of {args.repeat} "
              "paired runs")
        base = times["scipy solve_continuous_are (today)"]
        for name, X in answers.items():
            res = riccati.relative_residual(A, G, Q, X)
            dist = np.linalg.norm(X - X_ref, 1) / np.linalg.norm(X_ref, 1)
            speedup = base / times[name]
            target = ">= 5x scipy" if N == 200 and name.startswith("smcsq") else ""
            ok = speedup >= 5 if target else None
            report(f"{name}", f"{times[name]:.2f} s = {speedup:.1f}x", target, ok)
            report("  residual; distance to scipy's X", f"{res:.1e}; {dist:.1e}", "")


if __name__ == "__main__":
    main()
