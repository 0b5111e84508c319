"""Text and JSON renderings of a trim and its linearisation (used by ``smcsq trim``).

Pure string/dict builders: the command line only prints what these return.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .linearise import LinearModel
from .trim import TrimPoint


def _matrix_lines(M: np.ndarray, rows: tuple[str, ...], cols: tuple[str, ...]) -> list[str]:
    width = max(13, *(len(c) + 2 for c in cols))
    name_w = max(len(r) for r in rows) + 2
    out = [" " * (name_w + 2) + "".join(c.rjust(width) for c in cols)]
    for r, row in zip(rows, M, strict=True):
        out.append("  " + r.ljust(name_w) + "".join(f"{v:.5g}".rjust(width) for v in row))
    return out


def _labels(names: tuple[str, ...], units: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"{n} [{u}]" for n, u in zip(names, units, strict=True))


def trim_text(t: TrimPoint) -> str:
    """The trim as a two-column table."""
    rows = [
        ("V_t", f"{t.airspeed:.6g} ft/s  (Mach {t.mach:.4f}, qbar {t.qbar:.5g} lbf/ft^2)"),
        ("altitude", f"{t.altitude:.6g} ft"),
        ("gamma", f"{math.degrees(t.flight_path_angle):.6g} deg"),
        ("xcg", f"{t.params.xcg:.4g} cbar"),
        ("throttle", f"{t.throttle:.6f}  (power {t.power:.5g} %)"),
        ("elevator", f"{t.elevator_deg:.6f} deg  ({t.elevator:.6g} rad)"),
        ("alpha", f"{t.alpha_deg:.6f} deg  ({t.alpha:.6g} rad)"),
        ("theta", f"{t.theta_deg:.6f} deg  ({t.theta:.6g} rad)"),
        ("residual", f"{t.residual:.3g}  (max |scaled state derivative|)"),
    ]
    w = max(len(k) for k, _ in rows) + 2
    return "\n".join(["trim (Stevens & Lewis F-16, longitudinal, steady wings-level flight)"]
                     + ["  " + k.ljust(w) + v for k, v in rows])


def linear_text(lin: LinearModel, form: str) -> str:
    """The linear model in the book's states (elevator per deg) and/or smcsq's
    ``[V_t, gamma_fp, q, theta]`` (elevator per rad)."""
    engine = ("power-lag state kept" if lin.engine_mode == "lag"
              else "power lag eliminated: thrust follows throttle")
    parts = [f"linearisation (central differences; {engine}; deviations from trim)"]
    if form in ("book", "both"):
        labels = _labels(lin.states, lin.state_units)
        parts.append("book states, d/dt [" + ", ".join(lin.states) + "] = A x + B u")
        parts += ["A:", *_matrix_lines(np.asarray(lin.A), labels, labels)]
        parts += ["B:", *_matrix_lines(lin.elevator_per_degree(), labels,
                                       ("elevator/deg", "throttle"))]
    if form in ("flight-path", "both"):
        A, B, names, units = lin.flight_path()
        labels = _labels(names, units)
        parts.append("smcsq aircraft states, d/dt [" + ", ".join(names) + "] = A z + B u")
        parts += ["A:", *_matrix_lines(A, labels, labels)]
        parts += ["B:", *_matrix_lines(B, labels, ("elevator/rad", "throttle"))]
        eig = np.linalg.eigvals(A)
        eig = eig[np.lexsort((eig.imag, eig.real))]
        parts.append("eigenvalues: " + ", ".join(f"{e.real:.5g}{e.imag:+.5g}j" for e in eig))
    return "\n".join(parts)


def as_json(t: TrimPoint, lin: LinearModel | None, form: str) -> dict[str, Any]:
    """Machine-readable trim (and linearisation) with units in the keys or alongside."""
    out: dict[str, Any] = {"trim": t.as_dict()}
    if lin is None:
        return out
    lm: dict[str, Any] = {"engine": lin.engine_mode}
    if form in ("book", "both"):
        lm["book"] = {"states": list(lin.states), "state_units": list(lin.state_units),
                      "inputs": ["elevator", "throttle"], "input_units": ["deg", "1"],
                      "A": np.asarray(lin.A).tolist(), "B": lin.elevator_per_degree().tolist()}
    if form in ("flight-path", "both"):
        A, B, names, units = lin.flight_path()
        lm["flight_path"] = {"states": list(names), "state_units": list(units),
                             "inputs": ["elevator", "throttle"], "input_units": ["rad", "1"],
                             "A": A.tolist(), "B": B.tolist()}
    out["linear"] = lm
    return out
