"""Simulation speed and accuracy (issue: the core).

On the cart-3 scenario (30 s, output every 1 ms, squaring law) times smcsq's
simulation against python-control's ``forced_response`` and ``input_output_response``
on the same closed loop, checks each against a tight Radau solution, and prints the
ratios; then the wall time of ``smcsq run`` with plots, and how the simulation time
grows with the number of carts. Prints figures; asserts nothing.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import control
import numpy as np
from scipy.integrate import solve_ivp

from smcsq import plants, simulation
from smcsq.config import load_scenario
from smcsq.spec import Actuator, Design, Signal

ROOT = Path(__file__).resolve().parents[1]


def best(fn, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def closed_loop(spec, law):
    """The LTI closed loop with the references as 2n inputs [x_d; xdot_d]."""
    A, B = spec.plant.A, spec.plant.B
    sys_cl = control.ss(A - B @ law.Kx, B @ np.hstack([law.Fd, law.Fdd]), np.eye(A.shape[0]),
                        0.0)
    return sys_cl


def references(spec, t):
    vals = [s.evaluate(t) for s in spec.references]
    return np.vstack([np.array([v[0] for v in vals]), np.array([v[1] for v in vals])])


def radau(spec, law, t_eval):
    A, B = spec.plant.A, spec.plant.B
    Acl = A - B @ law.Kx
    F = B @ np.hstack([law.Fd, law.Fdd])

    def f(t, x):
        return Acl @ x + F @ references(spec, np.array([t]))[:, 0]

    sol = solve_ivp(f, (t_eval[0], t_eval[-1]), spec.x0, method="Radau", t_eval=t_eval,
                    rtol=1e-11, atol=1e-13)
    return sol.y.T


def main() -> None:
    spec = load_scenario(ROOT / "configs" / "msd_track_cart3.yaml").spec
    spec = dataclasses.replace(spec, controllers=tuple(c for c in spec.controllers
                                                       if c.law == "squaring"))
    prepared = simulation.prepare(spec)
    law = prepared.designs["squaring"]
    t = np.arange(spec.simulation.n_steps + 1) * spec.simulation.dt
    check = slice(None, None, 100)
    print("computing the Radau reference (rtol 1e-11) ...", flush=True)
    x_ref = radau(spec, law, t[check])

    t_smcsq, traj = best(lambda: simulation.run_controller(prepared, "squaring")[0])
    err_smcsq = np.abs(traj.x[check] - x_ref).max()

    sys_cl = closed_loop(spec, law)
    U = references(spec, t)
    t_fr, fr = best(lambda: control.forced_response(sys_cl, T=t, U=U, X0=spec.x0), repeat=3)
    err_fr = np.abs(np.asarray(fr.states).T[check] - x_ref).max()

    t_io, io = best(lambda: control.input_output_response(sys_cl, T=t, U=U, X0=spec.x0),
                    repeat=1)
    err_io = np.abs(np.asarray(io.states).T[check] - x_ref).max()
    t_io_tight, io_t = best(lambda: control.input_output_response(
        sys_cl, T=t, U=U, X0=spec.x0, solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12}),
        repeat=1)
    err_io_t = np.abs(np.asarray(io_t.states).T[check] - x_ref).max()

    print("\ncart-3 scenario, 30 s, output every 1 ms, squaring law (30001 samples)")
    print(f"  {'method':44s} {'time [ms]':>10s} {'max |x - x_Radau|':>18s} {'smcsq speed-up':>15s}")
    rows = [("smcsq (exact discretisation, incl. signals)", t_smcsq, err_smcsq),
            ("control.forced_response", t_fr, err_fr),
            ("control.input_output_response (default tol)", t_io, err_io),
            ("control.input_output_response (rtol 1e-10)", t_io_tight, err_io_t)]
    for name, secs, err in rows:
        print(f"  {name:44s} {1e3 * secs:10.1f} {err:18.2e} {secs / t_smcsq:15.1f}x")

    print("\n`smcsq run configs/msd_track_cart3.yaml` with plots (wall, best of 3):")
    walls = []
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "smcsq", "run",
                        str(ROOT / "configs" / "msd_track_cart3.yaml"), "--out",
                        "/tmp/smcsq-bench"], check=True, capture_output=True)
        walls.append(time.perf_counter() - start)
    print(f"  {min(walls):.2f} s (3 controllers, 30001 samples, 6 PNG plots, timeseries)")

    print("\nscaling with the number of carts (squaring law, 30 s at 1 ms):")
    for N in (4, 16, 64):
        plant = plants.mass_spring_damper(N, [1, N])
        Q = np.eye(2 * N)
        Q[2, 2] = 1e9
        refs = tuple([Signal("sine", amplitude=1.0, frequency=1.0)] * N
                     + [Signal("cosine", amplitude=1.0, frequency=1.0)] * N)
        s = dataclasses.replace(spec, plant=plant, design=Design(Q, 10 * np.eye(2), 20.0),
                                references=refs, x0=np.zeros(2 * N),
                                actuators=(Actuator(), Actuator()), tracked=(2,))
        p = simulation.prepare(s)
        secs, _ = best(lambda p=p: simulation.run_controller(p, "squaring")[0], repeat=3)
        print(f"  N = {N:3d} carts ({2 * N:3d} states, {p.loops['squaring'].layout.size:3d} "
              f"closed-loop states): {1e3 * secs:8.1f} ms")


if __name__ == "__main__":
    main()
