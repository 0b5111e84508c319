"""Text and JSON renderings of a trim and its linearisation (used by ``smcsq trim``), for
the longitudinal model and for the six-degree-of-freedom one (``--turn-rate``).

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


# --- The six-degree-of-freedom trim (``smcsq trim --turn-rate``) ------------------------

def _lateral_modes(eig: np.ndarray) -> list[str]:
    """Names of the lateral-directional eigenvalues: the complex pair is the Dutch roll,
    the fastest real root the roll subsidence, the slowest the spiral (a fifth, zero,
    root is the heading)."""
    out = []
    real = sorted((e for e in eig if abs(e.imag) < 1e-12 and abs(e.real) >= 1e-12),
                  key=lambda e: e.real)
    for e in eig:
        if abs(e.imag) >= 1e-12:
            name = "Dutch roll"
        elif abs(e.real) < 1e-12:
            name = "heading"
        elif len(real) >= 2 and e == real[0]:
            name = "roll subsidence"
        elif len(real) >= 2 and e == real[-1]:
            name = "spiral"
        else:
            name = "real"
        out.append(f"{e.real:.5g}{e.imag:+.5g}j ({name})")
    return out


def six_dof_text(t: object, lin: object | None, psi: bool = False) -> str:
    """A six-degree-of-freedom trim (a :class:`smcsq.f16.turn.SixDofTrim`) and its
    longitudinal and lateral-directional blocks (a
    :class:`smcsq.f16.linearise.SixDofLinearModel`)."""
    d = t.as_dict()  # type: ignore[attr-defined]
    rows = [
        ("V_t", f"{d['V_t_ft_s']:.6g} ft/s  (Mach {d['mach']:.4f}, qbar "
                f"{d['qbar_lbf_ft2']:.5g} lbf/ft^2)"),
        ("altitude", f"{d['altitude_ft']:.6g} ft"),
        ("gamma", f"{math.degrees(d['gamma_rad']):.6g} deg"),
        ("turn rate", f"{d['turn_rate_rad_s']:.7g} rad/s"),
        ("xcg", f"{d['xcg']:.4g} cbar"),
        ("throttle", f"{d['throttle']:.7f}  (power {d['power_percent']:.7g} %)"),
        ("elevator", f"{d['elevator_deg']:.7f} deg"),
        ("aileron", f"{d['aileron_deg']:.7f} deg"),
        ("rudder", f"{d['rudder_deg']:.7f} deg"),
        ("alpha", f"{d['alpha_rad']:.7g} rad  ({math.degrees(d['alpha_rad']):.6f} deg)"),
        ("beta", f"{d['beta_rad']:.7g} rad  ({math.degrees(d['beta_rad']):.6f} deg)"),
        ("phi", f"{d['phi_rad']:.7g} rad  ({math.degrees(d['phi_rad']):.6f} deg)"),
        ("theta", f"{d['theta_rad']:.7g} rad  ({math.degrees(d['theta_rad']):.6f} deg)"),
        ("p, q, r", f"{d['p_rad_s']:.7g}, {d['q_rad_s']:.7g}, {d['r_rad_s']:.7g} rad/s"),
        ("a_n", f"{d['normal_acceleration_g']:.5g} g"),
        ("residual", f"{d['residual']:.3g}  (max |scaled state derivative|)"),
    ]
    w = max(len(k) for k, _ in rows) + 2
    kind = ("steady wings-level flight" if d["turn_rate_rad_s"] == 0.0
            else "steady coordinated turn")
    parts = [f"trim (Stevens & Lewis F-16, six degrees of freedom, {kind})"]
    parts += ["  " + k.ljust(w) + v for k, v in rows]
    if lin is None:
        return "\n".join(parts)
    lon = lin.longitudinal()  # type: ignore[attr-defined]
    lat = lin.lateral(psi)  # type: ignore[attr-defined]
    parts += ["", "linearisation (central differences; power lag eliminated: thrust follows "
              "throttle; deviations from trim)"]
    if d["turn_rate_rad_s"] != 0.0:
        parts.append("in a turn the axes are coupled; these are the diagonal blocks of the "
                     "full Jacobian")
    for title, block in (("longitudinal", lon), ("lateral-directional", lat)):
        labels = _labels(block.states, block.state_units)
        parts.append(f"{title}, d/dt [" + ", ".join(block.states) + "] = A x + B u")
        parts += ["A:", *_matrix_lines(np.asarray(block.A), labels, labels)]
        parts += ["B:", *_matrix_lines(np.asarray(block.B), labels,
                                       tuple(f"{i}/{'rad' if u == 'rad' else 'unit'}"
                                             for i, u in zip(block.inputs, block.input_units,
                                                             strict=True)))]
        eig = block.eigenvalues()
        if title == "lateral-directional":
            parts.append("eigenvalues: " + ", ".join(_lateral_modes(eig)))
        else:
            parts.append("eigenvalues: " + ", ".join(f"{e.real:.5g}{e.imag:+.5g}j"
                                                     for e in eig))
    return "\n".join(parts)


def six_dof_json(t: object, lin: object | None, psi: bool = False) -> dict[str, Any]:
    """:func:`six_dof_text` as plain numbers."""
    out: dict[str, Any] = {"trim": t.as_dict()}  # type: ignore[attr-defined]
    if lin is None:
        return out
    lm: dict[str, Any] = {"engine": "static"}
    for key, block in (("longitudinal", lin.longitudinal()),  # type: ignore[attr-defined]
                       ("lateral", lin.lateral(psi))):  # type: ignore[attr-defined]
        eig = block.eigenvalues()
        lm[key] = {"states": list(block.states), "state_units": list(block.state_units),
                   "inputs": list(block.inputs), "input_units": list(block.input_units),
                   "A": np.asarray(block.A).tolist(), "B": np.asarray(block.B).tolist(),
                   "eigenvalues": [[float(e.real), float(e.imag)] for e in eig]}
    out["linear"] = lm
    return out
