"""Text the command line prints: the run summary, labelled design matrices, the
catalogue of ``smcsq list``. Pure string builders (the CLI only prints them), sized
for an 80-column terminal.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..studies.runs import RunOutcome

WIDTH = 80
Style = Callable[[str, str], str]  # (text, role) -> text, roles: ok, bad, warn, head


def plain(text: str, role: str) -> str:
    return text


def _num(value: float) -> str:
    return "nan" if not math.isfinite(value) else f"{value:.4g}"


def wrap(text: str, indent: str = "  ", width: int = WIDTH) -> list[str]:
    return textwrap.wrap(text, width=width, initial_indent=indent,
                         subsequent_indent=indent + "  ", break_on_hyphens=False)


def summary(outcome: RunOutcome, target: str | None, style: Style = plain,
            width: int = WIDTH) -> str:
    """Per controller: tracked-state RMS error, control effort and status; a diverged
    or not asymptotically stable loop gets a note under the table. The per-input
    effort columns are left out when the table would not fit in ``width``."""
    spec = outcome.spec
    plant = spec.plant
    tracked = [plant.state_names[i] for i in spec.tracked]
    index = {(c, v, m): val for _, c, v, m, val, _unit in outcome.metrics}
    names = [c.name for c in spec.controllers]
    name_w = max(10, *(len(n) for n in names)) + 2
    status_w = len("DIVERGED")

    # (top header, bottom header, variable, metric): two header lines keep the
    # columns narrow (a value needs 9 characters).
    def columns(per_input: bool) -> list[tuple[str, str, str, str]]:
        cols = [("RMS err", s, s, "rms_error") for s in tracked]
        if per_input:
            cols += [("effort", u, u, "control_effort") for u in plant.input_names]
        cols.append(("effort", "total", "total", "control_effort"))
        return cols

    def widths(cols: list[tuple[str, str, str, str]]) -> list[int]:
        return [max(9, len(top), len(bottom)) + 2 for top, bottom, _, _ in cols]

    cols = columns(True)
    if 2 + name_w + sum(widths(cols)) + 2 + status_w > width:
        cols = columns(False)
    ws = widths(cols)
    lines = [spec.name + (f"  ->  {target}" if target else "")]
    top = "  " + " " * name_w + "".join(t.rjust(w) for (t, _, _, _), w in zip(
        cols, ws, strict=True))
    head = "  " + "controller".ljust(name_w) + "".join(
        b.rjust(w) for (_, b, _, _), w in zip(cols, ws, strict=True)) + "  status"
    lines += [style(top, "head"), style(head, "head")]
    notes: list[str] = []
    for c in spec.controllers:
        cells = "".join(_num(index.get((c.name, v, m), math.nan)).rjust(w)
                        for (_, _, v, m), w in zip(cols, ws, strict=True))
        tr = outcome.trajectories[c.name]
        design = outcome.prepared.designs[c.name]
        stopped = getattr(tr, "divergence_reason", None)  # a nonlinear plant's tables
        status = (style("STOPPED", "bad") if stopped else style("DIVERGED", "bad")
                  if tr.diverged else style("ok", "ok"))
        lines.append("  " + c.name.ljust(name_w) + cells + "  " + status)
        parts = []
        if stopped:
            parts.append(f"stopped: {stopped}; its metrics cover the run up to then "
                         "(metrics.csv: diverged = 1, left_data_range = 1)")
        elif getattr(tr, "unresolved", None):
            parts.append(f"diverged: {tr.unresolved}")
        elif tr.diverged:
            where = f" in {tr.divergence_state}" if tr.divergence_state else ""
            parts.append(f"diverged at t = {tr.divergence_time:.4g} s{where}; its metrics "
                         "cover the run up to then")
        if design.stability != "stable":
            parts.append(f"closed loop {design.stability} (largest real part of an "
                         f"eigenvalue {float(np.max(design.closed_loop_eigenvalues.real)):.3g})")
        if parts:
            notes += wrap(f"{c.name}: " + "; ".join(parts), width=width)
    return "\n".join(lines + notes)


# --- Matrices with labels --------------------------------------------------------------

def _cell(value: float, tiny: float) -> str:
    if value == 0 or abs(value) < tiny:
        return "0"
    if 1e-4 <= abs(value) < 1e6:
        return f"{value:.4f}"
    return f"{value:.4e}"


def labelled_matrix(M: Any, rows: Sequence[str], cols: Sequence[str], width: int = 100
                    ) -> str:
    """``M`` with a row label on each row and a column label over each column, in
    blocks of columns that fit ``width``; entries below 1e-12 of the largest print
    as 0."""
    A = np.atleast_2d(np.asarray(M, dtype=float))
    tiny = 1e-12 * float(np.max(np.abs(A))) if A.size else 0.0
    cells = [[_cell(float(v), tiny) for v in row] for row in A]
    row_w = max(len(r) for r in rows) + 2
    col_w = [max(len(cols[j]), *(len(cells[i][j]) for i in range(A.shape[0]))) + 2
             for j in range(A.shape[1])]
    blocks: list[list[int]] = [[]]
    used = row_w
    for j, w in enumerate(col_w):
        if blocks[-1] and used + w > width:
            blocks.append([])
            used = row_w
        blocks[-1].append(j)
        used += w
    out = []
    for b, block in enumerate(blocks):
        if len(blocks) > 1:
            out.append(f"  (columns {block[0] + 1}-{block[-1] + 1} of {A.shape[1]})")
        out.append(" " * row_w + "".join(cols[j].rjust(col_w[j]) for j in block))
        for i, r in enumerate(rows):
            out.append(r.ljust(row_w) + "".join(cells[i][j].rjust(col_w[j]) for j in block))
        if b < len(blocks) - 1:
            out.append("")
    return "\n".join(out)


def design_matrices(law: str, design: Any, states: Sequence[str], inputs: Sequence[str]
                    ) -> list[tuple[str, Any, Sequence[str], Sequence[str]]]:
    """``(title, matrix, row labels, column labels)`` of a law's design facts."""
    m = len(inputs)
    sliding = [f"s{k + 1}" for k in range(m)]
    inverted_rows = {"pseudo_inverse": states, "squaring_exact": sliding}.get(law, inputs)
    inverted_title = {"pseudo_inverse": "inverted matrix B (pseudo-inverse)",
                      "squaring": "inverted matrix B^T B",
                      "squaring_exact": "inverted matrix T B",
                      "lqr": "R (the LQR input weight)"}.get(law, "inverted matrix")
    out = []
    for title, M, rows, cols in (
            ("K (LQR gain, u = -K x)", design.K, inputs, states),
            ("T (squaring matrix, eq. 74)", design.T, sliding, states),
            ("law matrix L: u = -L[(A+gI)x - g x_d - xdot_d]", design.L, inputs, states),
            ("feedback Kx: u = -Kx x + ...", design.Kx, inputs, states),
            (inverted_title, design.inverted, inverted_rows, inputs)):
        if M is not None:
            out.append((title, M, rows, cols))
    return out


# --- The catalogue (smcsq list) --------------------------------------------------------

def catalogue_text(sections: Sequence[tuple[str, Sequence[tuple[str, str]]]],
                   width: int = WIDTH) -> str:
    """Sections of ``(name, description)`` entries, descriptions wrapped beside the
    names."""
    out: list[str] = []
    for title, entries in sections:
        out.append(title)
        name_w = min(26, max((len(n) for n, _ in entries), default=0) + 2)
        for name, text in entries:
            body = textwrap.wrap(text, width=width - name_w - 2) or [""]
            if len(name) + 2 > name_w:
                out.append(f"  {name}")
                out += [" " * (name_w + 2) + line for line in body]
            else:
                out.append(f"  {name.ljust(name_w)}{body[0]}")
                out += [" " * (name_w + 2) + line for line in body[1:]]
        out.append("")
    return "\n".join(out).rstrip() + "\n"
