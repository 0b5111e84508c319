"""Physics checks: warnings where a result is valid arithmetic but questionable physics.

Each returns messages for the console and the manifest's ``warnings``; none stops a
run. Pure functions of the numeric spec, the designs and the trajectories.

* :func:`reference_warnings`: the references are not a trajectory the plant can
  follow. Following ``x_d`` exactly needs ``B u = xdot_d - A x_d`` at every instant;
  where ``xdot_d - A x_d`` leaves the range of B no input does it, so an error that
  does not vanish is certain (the design's Q decides in which states).
* :func:`gain_warnings`: a closed-loop pole faster than :data:`BANDWIDTH_LIMIT`
  rad/s. No actuator or sensor is that fast; the result holds for an ideal, delay-free
  loop only (the delay margin in ``smcsq design`` says how little delay breaks it).
* :func:`authority_warnings`: before the run, the input a law commands at zero
  tracking error (``(Fd - Kx) x_d + Fdd xdot_d``; for the pseudo-inverse law the
  least-squares input that follows the references exactly) leaves
  an actuator's position limits: that reference is beyond the surface's authority.
* :func:`input_warnings`: a command that peaks at more than :data:`PEAK_FACTOR`
  times its actuator's position limit: the limits, not the law, shape that run.

"More than" is :func:`smcsq.base.thresholds.exceeds`: a value within a relative 1e-9 of its
threshold counts as on it and does not warn, so that a value on the threshold in exact
arithmetic gives the same warnings on every machine.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ..base import sharing
from ..base.thresholds import exceeds
from .scenario import ScenarioSpec

if TYPE_CHECKING:
    from ..control.laws import LawDesign
    from .trajectory import Trajectory

# rad/s: faster closed-loop poles get a warning (160 Hz; surface servos are ~20 rad/s,
# fast electric actuators ~1e3 rad/s).
BANDWIDTH_LIMIT = 1e3
# A commanded input above this many times its position limit gets a warning.
PEAK_FACTOR = 10.0
_SAMPLES = 2000


def _references(spec: ScenarioSpec) -> tuple[np.ndarray, np.ndarray]:
    """``x_d`` and ``xdot_d`` on up to 2000 instants of the run: (k, n) each."""
    sim = spec.simulation
    t = np.linspace(0.0, sim.t_final, min(_SAMPLES, sim.n_steps + 1))
    x_d = np.empty((t.size, spec.plant.n))
    xdot_d = np.empty_like(x_d)
    for i, sig in enumerate(spec.references):
        x_d[:, i], xdot_d[:, i] = sig.evaluate(t)
    return x_d, xdot_d


def reference_residual(spec: ScenarioSpec, refs: tuple[np.ndarray, np.ndarray] | None = None
                       ) -> np.ndarray:
    """``(I - B B^+) (xdot_d - A x_d)`` on up to 2000 instants of the run: (k, n)."""
    x_d, xdot_d = _references(spec) if refs is None else refs
    need = xdot_d - x_d @ spec.plant.A.T
    basis, _ = np.linalg.qr(spec.plant.B)  # B has full column rank (checked)
    return need - (need @ basis) @ basis.T


def reference_warnings(spec: ScenarioSpec) -> list[str]:
    """A warning when ``xdot_d - A x_d`` leaves the range of B (see the module).

    Inside :func:`smcsq.base.sharing.shared` (a sweep) remembered for the exact plant,
    references and horizon: the same for every point that does not change them."""
    memo = sharing.active()
    if memo is None:
        return _reference_warnings(spec)
    plant, sim = spec.plant, spec.simulation
    key = sharing.exact_key(plant.A, plant.B, plant.state_names, spec.references,
                            sim.t_final, sim.n_steps)
    known = memo.get("reference_warnings", key)
    if known is None:
        known = _reference_warnings(spec)
        memo.put("reference_warnings", key, tuple(known))
    return list(known)


def _reference_warnings(spec: ScenarioSpec) -> list[str]:
    if all(sig.is_zero for sig in spec.references):
        return []
    plant = spec.plant
    refs = _references(spec)
    res = np.abs(reference_residual(spec, refs)).max(axis=0)
    worst = float(res.max())
    scale = max(1.0, float(np.abs(refs[0]).max()), float(np.abs(refs[1]).max()))
    scale *= max(1.0, float(np.abs(plant.A).max()))
    if worst <= 1e-9 * scale:
        return []
    rows = [plant.state_names[i] for i in np.flatnonzero(res > 1e-3 * worst)]
    return [f"the references are not a trajectory this plant can follow: xdot_d - A x_d "
            f"leaves the range of B (in the equations of {', '.join(rows)}, by up to "
            f"{worst:.3g}), so no input keeps every state on its reference and an error "
            "that does not vanish is certain; the design's Q decides where it goes"]


def gain_warnings(spec: ScenarioSpec, designs: Mapping[str, LawDesign]) -> list[str]:
    """A warning per design whose fastest closed-loop pole exceeds
    :data:`BANDWIDTH_LIMIT` (controllers sharing a design are named together)."""
    groups: dict[int, tuple[LawDesign, list[str]]] = {}
    for name, d in designs.items():
        groups.setdefault(id(d), (d, []))[1].append(name)
    out = []
    for d, names in groups.values():
        eig = np.asarray(d.closed_loop_eigenvalues)
        fastest = float(np.max(np.abs(eig))) if eig.size else 0.0
        if exceeds(fastest, BANDWIDTH_LIMIT):
            out.append(f"{', '.join(names)}: the closed loop has a pole at |s| = "
                       f"{fastest:.3g} rad/s (above {BANDWIDTH_LIMIT:g} rad/s; gains up to "
                       f"{float(np.abs(d.Kx).max()):.3g}): no real actuator or sensor is "
                       "that fast, so this result holds for an ideal, delay-free loop only "
                       "(see the delay margin in smcsq design)")
    return out


def authority_warnings(spec: ScenarioSpec, designs: Mapping[str, LawDesign]) -> list[str]:
    """A warning per controller and limited input where the law's command at zero
    tracking error, ``(Fd - Kx) x_d + Fdd xdot_d``, leaves the position limits
    (knowable before the run): naming the reference with the largest share in it."""
    limited = [j for j, a in enumerate(spec.actuators) if a.limited]
    if not limited or all(sig.is_zero for sig in spec.references):
        return []
    x_d, xdot_d = _references(spec)
    plant = spec.plant
    out: list[str] = []
    for c in spec.controllers:
        d = designs.get(c.name)
        if d is None:
            continue
        F = np.asarray(d.Fd) - np.asarray(d.Kx)
        Fdd = np.asarray(d.Fdd)
        for j in limited:
            a = spec.actuators[j]
            u = x_d @ F[j] + xdot_d @ Fdd[j]
            over = np.maximum(u - a.upper, a.lower - u)
            k = int(np.argmax(over))
            if not over[k] > 1e-9 * max(1.0, abs(a.lower), abs(a.upper)):
                continue
            share = np.abs(F[j] * x_d[k] + Fdd[j] * xdot_d[k])
            state = plant.state_names[int(np.argmax(share))]
            unit = plant.input_units[j]
            unit = "" if unit in ("", "1") else f" {unit}"
            out.append(f"{c.name}: references.{state}: at zero tracking error this law "
                       f"commands {plant.input_names[j]} from {u.min():.3g} to "
                       f"{u.max():.3g}{unit}, beyond its limits [{a.lower:g}, {a.upper:g}]: "
                       "the references ask more than the surface's authority (this one "
                       "most), so they cannot be tracked")
    return out


def input_warnings(spec: ScenarioSpec, trajectories: Mapping[str, Trajectory]) -> list[str]:
    """A warning per controller and input whose command peaks at more than
    :data:`PEAK_FACTOR` times the input's position limit."""
    plant = spec.plant
    out: list[str] = []
    if not any(act.limited for act in spec.actuators):
        return out  # (and the commands are not read off the trajectories)
    for name, tr in trajectories.items():
        if tr.u_cmd.size == 0:
            continue
        peaks = np.max(np.abs(tr.u_cmd), axis=0)
        for j, act in enumerate(spec.actuators):
            bounds = [abs(b) for b in (act.lower, act.upper) if np.isfinite(b)]
            if not bounds or max(bounds) == 0:
                continue
            limit = max(bounds)
            if exceeds(float(peaks[j]), PEAK_FACTOR * limit):
                unit = plant.input_units[j]
                unit = "" if unit in ("", "1") else f" {unit}"
                out.append(f"{name}: the command of {plant.input_names[j]} peaks at "
                           f"{peaks[j]:.3g}{unit}, "
                           f"{peaks[j] / limit:.3g} times its limit {limit:g}: the limits, "
                           "not the law, shape this run")
    return out
