"""Figures of studies over many runs: sweep heat maps (2-D grids) and sweep curves
(one axis), Monte Carlo distributions (per metric, and robust ones per controller), the
comparison of a metric across runs (``smcsq compare --plot``) and tuning studies
(history, Pareto front, parameter importances, objective against each parameter).

The tuning figures take plain arrays and tables, not optuna objects, so they are easy to
test. All follow :mod:`smcsq.plots.style`: the controllers' styles, units on every
axis, the one legend between the title and the panels, the resolution, deterministic
encoding; and, as in a run's figures, a note or a count never covers what it is about
(the axes leave room for it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import Formatter, LogLocator, MaxNLocator, NullFormatter

from ..base.spec import Array
from ..simulation.scenario import ScenarioSpec
from .agg import Canvas as AggCanvas
from .style import (
    FONT,
    LABEL_FONT,
    NOTE_FONT,
    axis_label,
    controller_styles,
    figure_legend,
    figure_title,
    legend_band,
    marker_style,
    resolution,
    save_figure,
    text_size,
)

if TYPE_CHECKING:
    import pandas as pd

#: Hatching of a diverged cell or bar (over a light grey face).
DIVERGED_HATCH = "////"
DIVERGED_FACE = "#e6e6e6"
DIVERGED_EDGE = "0.3"
DESIGN_POINT = {"marker": "*", "markersize": 9, "markerfacecolor": "white",
                "markeredgecolor": "black", "markeredgewidth": 0.9, "ls": "none"}
STAT_BOX = {"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.7", "alpha": 0.9, "lw": 0.5}
# Most tick labels along a heat map's axis; more values than this label every k-th
# value and put ticks only there (every tick has its label).
MAX_TICKS = 16


class DistinctFormatter(Formatter):
    """Plain numbers with as few significant digits as keep neighbouring ticks apart
    (three at least): ticks 11.75 and 11.8 never both read ``11.8``."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        return f"{x:.3g}"

    def format_ticks(self, values: Sequence[float]) -> list[str]:
        for digits in range(3, 16):
            labels = [f"{v:.{digits}g}" for v in values]
            if len(set(labels)) == len(labels):
                return labels
        return labels


def _tick(value: object) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def _save(fig: Figure, folder: Path, stem: str, formats: Sequence[str]) -> list[str]:
    names = []
    for fmt in formats:
        save_figure(fig, folder / f"{stem}.{fmt}", fmt)
        names.append(f"{stem}.{fmt}")
    return names


def panel_grid(rows: int, cols: int, *, pw: float, ph: float, title: str,
               legend: Sequence[str] = (), left: float = 0.8, right: float = 0.25,
               bottom: float = 0.6, wgap: float = 0.6, hgap: float = 0.6,
               extra_right: float = 0.0, head: float = 0.0) -> tuple[Figure, np.ndarray]:
    """A figure of ``rows`` x ``cols`` panels of ``pw`` x ``ph`` inches with fixed
    margins, the title and the band for the figure's legend (``legend``: its labels)
    above them (:func:`smcsq.plots.style.figure_legend` fills it), and ``head`` inches
    for the first row's panel titles."""
    width = left + cols * pw + (cols - 1) * wgap + right + extra_right
    top, _ = legend_band(list(legend), width)
    top += head
    height = top + rows * ph + (rows - 1) * hgap + bottom
    fig = Figure(figsize=(width, height), dpi=resolution())
    AggCanvas(fig)
    axes = np.empty((rows, cols), dtype=object)
    for r in range(rows):
        for c in range(cols):
            x = left + c * (pw + wgap)
            y = height - top - (r + 1) * ph - r * hgap
            axes[r, c] = fig.add_axes((x / width, y / height, pw / width, ph / height))
    figure_title(fig, title)
    return fig, axes


def shared_norm(grids: Mapping[str, Array]) -> Normalize:
    """One colour scale for every panel of a metric: logarithmic when every value is
    positive and they span more than 1.5 decades, linear otherwise."""
    finite = np.concatenate([g[np.isfinite(g)].ravel() for g in grids.values()] or
                            [np.empty(0)])
    if not finite.size:
        return Normalize(0.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    if lo > 0 and hi / lo > 10 ** 1.5:
        return LogNorm(lo, hi)
    if hi == lo:
        hi = lo + (abs(lo) * 0.1 or 1.0)
    return Normalize(lo, hi)


def position(values: Sequence[object], value: object) -> float | None:
    """Where ``value`` lies along an axis of ``values`` in index units (fractional
    between two values: geometrically when the values are log-spaced); None outside."""
    if value is None:
        return None
    if value in values:
        return float(list(values).index(value))
    try:
        xs = np.array([float(v) for v in values])  # type: ignore[arg-type]
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    if xs.size < 2 or not (xs.min() <= v <= xs.max()):
        return None
    if np.all(np.diff(xs) > 0):
        if xs.min() > 0 and v > 0 and np.allclose(np.diff(np.log(xs)), np.log(xs[1] / xs[0]),
                                                  rtol=1e-6):
            return float(np.interp(math.log(v), np.log(xs), np.arange(xs.size)))
        return float(np.interp(v, xs, np.arange(xs.size)))
    return None


def _index_ticks(ax: object, axis: str, values: Sequence[object], rotate: bool) -> None:
    """A tick and a label for every value (every k-th when there are more than
    :data:`MAX_TICKS`: then ticks only there)."""
    step = max(1, math.ceil(len(values) / MAX_TICKS))
    where = list(range(0, len(values), step))
    labels = [_tick(values[k]) for k in where]
    if axis == "x":
        ax.set_xticks(where, labels, fontsize=FONT,  # type: ignore[attr-defined]
                      **({"rotation": 40, "ha": "right", "rotation_mode": "anchor"}
                         if rotate else {}))
    else:
        ax.set_yticks(where, labels, fontsize=FONT)  # type: ignore[attr-defined]


def write_heatmap(title: str, x_label: str, xs: Sequence[object], y_label: str,
                  ys: Sequence[object], grids: dict[str, Array], folder: Path, stem: str, *,
                  metric: str, unit: str, formats: Sequence[str] = ("png",),
                  diverged: Mapping[str, Array] | None = None,
                  design: tuple[object, object] | None = None,
                  design_label: str = "design point") -> list[str]:
    """One panel per controller over a 2-D sweep grid, all on one colour scale with one
    colour bar (``metric [unit]``). A diverged cell (``diverged``: a boolean grid per
    controller) is hatched over light grey; a cell with no result (a failed point) is
    white. Every tick is labelled. ``design`` (an x and a y value, such as the base
    scenario's) is marked with a star in every panel, between grid values where it
    falls between them."""
    names = list(grids)
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    div = {n: np.asarray(diverged[n], dtype=bool) if diverged and n in diverged
           else np.zeros_like(grids[n], dtype=bool) for n in names}
    missing = any(np.any(~np.isfinite(grids[n]) & ~div[n]) for n in names)
    spot = None
    if design is not None:
        px, py = position(xs, design[0]), position(ys, design[1])
        spot = (px, py) if px is not None and py is not None else None
    entries: list[tuple[object, str]] = []
    if any(d.any() for d in div.values()):
        entries.append((Patch(facecolor=DIVERGED_FACE, edgecolor=DIVERGED_EDGE,
                              hatch=DIVERGED_HATCH, lw=0.0), "diverged (hatched)"))
    if missing:
        entries.append((Patch(facecolor="white", edgecolor="0.6", lw=0.6),
                        "no result (failed point)"))
    if spot is not None:
        entries.append((Line2D([], [], **DESIGN_POINT), design_label))
    fig, axes = panel_grid(rows, cols, pw=3.1, ph=2.6, title=title,
                           legend=[label for _, label in entries], left=1.0, right=0.3,
                           bottom=1.0, wgap=0.25, hgap=1.0, extra_right=1.2)
    norm = shared_norm(grids)
    cmap = matplotlib_cmap()
    mesh = None
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    for k, name in enumerate(names):
        ax = axes.ravel()[k]
        mesh = ax.imshow(np.ma.masked_invalid(grids[name]), origin="lower", aspect="auto",
                         norm=norm, cmap=cmap, interpolation="nearest")
        cells = [Rectangle((j - 0.5, i - 0.5), 1.0, 1.0) for i, j in zip(*np.nonzero(div[name]),
                                                                          strict=True)]
        if cells:
            ax.add_collection(PatchCollection(cells, facecolor=DIVERGED_FACE,
                                              edgecolor=DIVERGED_EDGE, hatch=DIVERGED_HATCH,
                                              lw=0.0, zorder=2))
        if spot is not None:
            ax.plot([spot[0]], [spot[1]], zorder=4, **DESIGN_POINT)
        ax.set_xlim(-0.5, len(xs) - 0.5)
        ax.set_ylim(-0.5, len(ys) - 0.5)
        _index_ticks(ax, "x", xs, rotate=True)
        _index_ticks(ax, "y", ys, rotate=False)
        ax.set_xlabel(x_label, fontsize=LABEL_FONT)
        if k % cols == 0:
            ax.set_ylabel(y_label, fontsize=LABEL_FONT)
        else:  # the same rows as the panel on the left
            ax.tick_params(labelleft=False)
        ax.set_title(name, fontsize=LABEL_FONT, color=controller_styles(names)[name].colour)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    if mesh is not None:
        first = axes[0, 0].get_position()
        last = axes[-1, 0].get_position()
        right_edge = max(ax.get_position().x1 for ax in axes.ravel()[:len(names)])
        cax = fig.add_axes((right_edge + 0.25 / fig.get_figwidth(), last.y0,
                            0.14 / fig.get_figwidth(), first.y1 - last.y0))
        bar = fig.colorbar(mesh, cax=cax)
        if isinstance(norm, LogNorm):
            bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            bar.ax.yaxis.set_minor_formatter(NullFormatter())
        else:
            bar.ax.yaxis.set_major_locator(MaxNLocator(6))
        bar.ax.yaxis.set_major_formatter(DistinctFormatter())
        bar.ax.tick_params(labelsize=FONT)
        bar.set_label(axis_label(metric, unit), fontsize=LABEL_FONT)
    figure_legend(fig, [h for h, _ in entries], [label for _, label in entries])
    return _save(fig, folder, stem, formats)


def write_sweep_plot(title: str, x_label: str, xs: Sequence[object],
                     panels: Sequence[tuple[str, Mapping[str, Array]]],
                     diverged: Mapping[str, Array], folder: Path, stem: str, *,
                     formats: Sequence[str] = ("png",), design: object = None,
                     design_label: str = "design point") -> list[str]:
    """A one-axis sweep: each panel (``(y label with unit, values per controller)``)
    draws every controller's metric against the swept value in its style. A point where
    a controller diverged has no value (its metrics cover only the time before): it is
    an ``x`` in the controller's colour along the top of the panel. Categorical values
    (names) are drawn as markers only; numbers as lines with markers. The y axis is
    logarithmic when a panel's values are positive and span more than a decade.
    ``design`` (the base scenario's value) is a vertical dotted line."""
    names = list(dict.fromkeys(n for _, series in panels for n in series))
    styles = controller_styles(names)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in xs)
    x = np.array([float(v) for v in xs]) if numeric else np.arange(len(xs), dtype=float)
    where = position(xs, design) if design is not None else None
    spot = (float(design) if numeric else where) if where is not None else None  # type: ignore[arg-type]
    any_div = any(np.any(np.asarray(d, dtype=bool)) for d in diverged.values())
    labels = list(names)
    handles: list[object] = [Line2D([], [], **styles[n].handle()) for n in names]
    if any_div:
        handles.append(Line2D([], [], ls="none", marker="x", color="0.25", markersize=5))
        labels.append("diverged (x, above the data)")
    if spot is not None:
        handles.append(Line2D([], [], color="0.3", ls=":", lw=1.0))
        labels.append(design_label)
    fig, axes = panel_grid(len(panels), 1, pw=6.6, ph=2.3 if len(panels) <= 2 else 1.7,
                           title=title, legend=labels,
                           left=0.9, bottom=0.9 if not numeric else 0.6, hgap=0.35)
    n = len(names)
    div_rows = [name for name in names
                if np.any(np.asarray(diverged.get(name, np.zeros(0)), dtype=bool))]
    row_h = 0.06  # axes fraction per row of divergence marks, above the data
    band = (len(div_rows) * row_h + 0.03) if div_rows else 0.0
    for r, (ylabel, series) in enumerate(panels):
        ax = axes[r, 0]
        values = np.concatenate([np.asarray(v, dtype=float) for v in series.values()] or
                                [np.empty(0)])
        finite = values[np.isfinite(values)]
        log = finite.size > 0 and finite.min() > 0 and finite.max() / finite.min() > 10
        if log:
            ax.set_yscale("log")
        for k, name in enumerate(names):
            if name not in series:
                continue
            y = np.asarray(series[name], dtype=float)
            st = styles[name]
            shift = 0.0 if numeric else (k - (n - 1) / 2) * 0.12
            line = st.line(1.1) if numeric else {"ls": "none"}
            ax.plot(x + shift, y, zorder=3 + 0.01 * k, **{**line, **marker_style(st),
                                                         "markersize": 4.5})
        if finite.size:  # the data below the band of divergence marks
            lo, hi = float(finite.min()), float(finite.max())
            if log:
                lo, hi = math.log10(lo), math.log10(hi)
            span = (hi - lo) or (abs(hi) * 0.2 or 1.0)
            lo, hi = lo - 0.06 * span, hi + 0.06 * span
            hi = lo + (hi - lo) / (1.0 - band)
            ax.set_ylim(*((10 ** lo, 10 ** hi) if log else (lo, hi)))
        for k, name in enumerate(div_rows):
            d = np.asarray(diverged[name], dtype=bool)
            shift = 0.0 if numeric else (names.index(name) - (n - 1) / 2) * 0.12
            ax.plot(x[d] + shift, np.full(int(d.sum()), 1.0 - 0.02 - (k + 0.5) * row_h),
                    ls="none", marker="x", color=styles[name].colour, markersize=5,
                    transform=ax.get_xaxis_transform(), zorder=5)
        if spot is not None:
            ax.axvline(spot, color="0.3", ls=":", lw=1.0, zorder=1)
        if numeric:
            ax.xaxis.set_major_formatter(DistinctFormatter())
            span = float(x.max() - x.min()) or 1.0
            ax.set_xlim(x.min() - 0.03 * span, x.max() + 0.03 * span)
        else:
            ax.set_xlim(-0.5, len(xs) - 0.5)
            ax.set_xticks(range(len(xs)), [str(v) for v in xs], fontsize=FONT)
        if r < len(panels) - 1:
            ax.tick_params(labelbottom=False)
        else:
            ax.set_xlabel(x_label, fontsize=LABEL_FONT)
        ax.set_ylabel(ylabel, fontsize=LABEL_FONT)
        ax.tick_params(labelsize=FONT)
        ax.grid(True, alpha=0.3)
    figure_legend(fig, handles, labels)
    return _save(fig, folder, stem, formats)


def matplotlib_cmap() -> object:
    from matplotlib import colormaps

    return colormaps["viridis"].with_extremes(bad="white")


def _headroom(ax: object, box_inches: float, top: float) -> None:
    """Raise the top of ``ax`` so that a box ``box_inches`` tall fits above ``top``
    (the highest bar), inside the axes."""
    ph = ax.get_position().height * ax.figure.get_figheight()  # type: ignore[attr-defined]
    share = min(box_inches / ph, 0.6)
    lo = ax.get_ylim()[0]  # type: ignore[attr-defined]
    ax.set_ylim(lo, lo + (top - lo) / (1.0 - share))  # type: ignore[attr-defined]


def write_monte_carlo_plot(title: str, panels: Sequence[tuple[str, str, str]],
                           values: Mapping[tuple[str, str, str], Array],
                           controllers: Sequence[str], folder: Path, stem: str,
                           units: Mapping[tuple[str, str], str],
                           formats: Sequence[str] = ("png",)) -> list[str]:
    """Distributions over realisations: one row per (variable, metric, label), one column
    per controller, each panel on its own scale (the controllers can differ by orders
    of magnitude), integer count ticks, the mean dashed, and the mean and standard
    deviation in a box above the bars. Realisations in which the controller diverged
    (``values[(controller, "total", "diverged")]``, in realisation order) are left out
    and counted in the box; a controller that diverged in every realisation says so in
    its panels instead of drawing them."""
    styles = controller_styles(controllers)
    rows, cols = len(panels), len(controllers)
    fig, axes = panel_grid(rows, cols, pw=3.3, ph=1.65, title=title,
                           legend=["mean (dashed)"], left=0.75, wgap=0.6, hgap=0.62,
                           head=0.15)
    for c, name in enumerate(controllers):
        flags = np.asarray(values.get((name, "total", "diverged"), np.empty(0)), dtype=float)
        for r, (variable, metric, label) in enumerate(panels):
            ax = axes[r, c]
            d = np.asarray(values.get((name, variable, metric), np.empty(0)), dtype=float)
            gone = flags > 0 if flags.size == d.size else np.zeros(d.size, dtype=bool)
            n_div, total = int(gone.sum()), int(d.size)
            d = d[~gone]
            d = d[np.isfinite(d)]
            if d.size:
                bins = int(min(30, max(6, 2 * math.sqrt(d.size))))
                counts, _, _ = ax.hist(d, bins=bins, color=styles[name].colour, alpha=0.85)
                mean = float(np.mean(d))
                std = float(np.std(d, ddof=1)) if d.size > 1 else 0.0
                ax.axvline(mean, color="k", lw=1.0, ls="--")
                lines = [f"mean {mean:.4g}", f"std {std:.2g}"]
                if n_div:
                    lines.append(f"{n_div} of {total} diverged, not shown")
                box = len(lines) * text_size(fig, "Ag", NOTE_FONT)[1] * 1.3 + 0.12
                ax.set_ylim(0, float(np.max(counts)) * 1.02)
                _headroom(ax, box, float(np.max(counts)) * 1.02)
                ax.text(0.98, 0.96, "\n".join(lines), transform=ax.transAxes, ha="right",
                        va="top", fontsize=NOTE_FONT, bbox=STAT_BOX, zorder=5)
            else:
                what = (f"diverged in all {total} realisations" if total and n_div == total
                        else "no finite values")
                ax.text(0.5, 0.5, what, transform=ax.transAxes, ha="center", va="center",
                        fontsize=FONT, color="#a00000" if n_div else "0.2")
                ax.set_yticks([])
                ax.set_xticks([])
            if d.size:
                ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=4))
                ax.xaxis.set_major_locator(MaxNLocator(5))
                ax.xaxis.set_major_formatter(DistinctFormatter())
            ax.tick_params(labelsize=FONT)
            ax.grid(True, alpha=0.3)
            ax.set_xlabel(axis_label(label, units.get((variable, metric), "")),
                          fontsize=LABEL_FONT)
            if r == 0:
                head = name if not (flags > 0).all() or not flags.size else (
                    f"{name}: diverged in all {flags.size}")
                ax.set_title(head, fontsize=9, color=styles[name].colour)
            if c == 0:
                ax.set_ylabel("realisations [count]", fontsize=LABEL_FONT)
    figure_legend(fig, [Line2D([], [], color="k", lw=1.0, ls="--")], ["mean (dashed)"])
    return _save(fig, folder, stem, formats)


def write_compare_plot(title: str, runs: Sequence[str], series: Mapping[str, Sequence[float]],
                       ylabel: str, path: Path, *, units: Mapping[str, str] | None = None,
                       metric: str | None = None) -> None:
    """Grouped bars: one group per run, one bar per series (controller, or controller
    and variable: ``"squaring cart3_pos"``), coloured by controller, on a linear axis
    from zero. Series of different units (``units``: per series) get a panel each; a
    panel's y label names the metric, the variable when the panel has one, and the
    unit. NaN (missing or diverged) is drawn as an empty slot with an ``x``."""
    names = list(series)
    styles = controller_styles(n.split(" ")[0] for n in names)
    unit_of = {n: (units or {}).get(n, "") for n in names}
    groups = list(dict.fromkeys(unit_of[n] for n in names)) if units else [None]
    variables = list(dict.fromkeys(n.split(" ", 1)[1] if " " in n else "" for n in names))
    hatches = ("", "//", "..", "xx", "\\\\", "++")

    def hatch(name: str) -> str:
        v = name.split(" ", 1)[1] if " " in name else ""
        return hatches[variables.index(v) % len(hatches)]

    handles = [Patch(facecolor=styles[n.split(" ")[0]].colour, hatch=hatch(n),
                     edgecolor="white") for n in names]
    labels = [*names, "missing / diverged (x)"]
    handles.append(Line2D([], [], marker="x", color="0.3", ls=""))
    pw = min(max(4.5, 0.35 * len(runs) * max(1, len(names)) + 0.4 * len(runs)), 14.0)
    rotate = len(runs) > 3
    fig, axes = panel_grid(len(groups), 1, pw=pw, ph=2.6, title=title, legend=labels,
                           left=0.95, bottom=1.1 if rotate else 0.6, hgap=0.5)
    values = np.array([[float(v) for v in series[n]] for n in names]).reshape(len(names),
                                                                              len(runs))
    x = np.arange(len(runs))
    for g, group in enumerate(groups):
        ax = axes[g, 0]
        members = [k for k, n in enumerate(names) if group is None or unit_of[n] == group]
        finite = values[members][np.isfinite(values[members])]
        bar_w = 0.8 / max(1, len(members))
        for slot, k in enumerate(members):
            name = names[k]
            st = styles[name.split(" ")[0]]
            v = values[k]
            pos = x - 0.4 + bar_w * (slot + 0.5)
            ok = np.isfinite(v)
            ax.bar(pos[ok], v[ok], width=bar_w * 0.92, color=st.colour, hatch=hatch(name),
                   edgecolor="white", lw=0.5)
            for p in pos[~ok]:
                ax.plot([p], [0.0], marker="x", color=st.colour, ms=6, clip_on=False)
        top = float(finite.max()) if finite.size else 1.0
        low = min(0.0, float(finite.min()) if finite.size else 0.0)
        ax.set_ylim(low * 1.08, (top if top > 0 else 1.0) * 1.08)
        ax.set_xlim(-0.5, len(runs) - 0.5)
        if g == len(groups) - 1:
            ax.set_xticks(x, list(runs), fontsize=FONT, rotation=20 if rotate else 0,
                          ha="right" if rotate else "center")
            ax.set_xlabel("run", fontsize=LABEL_FONT)
        else:
            ax.set_xticks(x, [""] * len(runs))
        ax.yaxis.set_major_formatter(DistinctFormatter())
        ax.tick_params(labelsize=FONT)
        ax.grid(True, axis="y", alpha=0.3)
        if group is None:
            ax.set_ylabel(ylabel, fontsize=LABEL_FONT)
        else:
            shown = {names[k].split(" ", 1)[1] if " " in names[k] else "" for k in members}
            what = metric or ylabel
            if len(shown) == 1 and "" not in shown:
                what = f"{what} of {shown.pop()}"
            ax.set_ylabel(axis_label(what, group), fontsize=LABEL_FONT)
    figure_legend(fig, handles, labels)
    fmt = path.suffix.lstrip(".").lower() or "png"
    save_figure(fig, path, fmt if fmt in ("png", "pdf", "svg") else "png")


def _log_scale_fits(values: np.ndarray) -> bool:
    v = values[np.isfinite(values)]
    return bool(v.size) and float(v.min()) > 0 and float(v.max()) / float(v.min()) > 30


def _unit(label: str, unit: str) -> str:
    return axis_label(label, unit)


def write_distributions_plot(spec: ScenarioSpec, frame: pd.DataFrame, path: Path) -> None:
    """Per controller and metric (the tracked states' RMS error, the total control
    effort), the distribution over realisations in a panel of its own, on its own
    scale (the laws can differ by orders of magnitude): a box (quartiles, whiskers to
    the 5th and 95th percentiles), every realisation as a dot, and the mean, p95 and
    worst marked. Realisations in which the controller diverged are left out and
    counted under its name; a controller that diverged in all of them says so."""
    units = {(str(v), str(m)): str(u) for v, m, u in
             frame[["variable", "metric", "unit"]].drop_duplicates().itertuples(index=False)}
    panels = [(spec.plant.state_names[i], "rms_error",
               f"RMS error of {spec.plant.state_names[i]}") for i in spec.tracked]
    panels.append(("total", "control_effort", "total control effort (1/T)∫|u|dt"))
    names = list(dict.fromkeys(frame["controller"]))
    flags = frame[(frame["variable"] == "total") & (frame["metric"] == "diverged")]
    diverged = {(r.controller, r.realisation) for r in flags.itertuples() if r.value > 0}
    total = flags.groupby("controller")["realisation"].nunique().to_dict()
    count = int(frame["realisation"].nunique())
    title = (f"{spec.name}: {count} realisations"
             + (" (drawn plants, laws designed on the nominal plant)"
                if spec.uncertainty is not None else ""))
    legend = ["box: quartiles, whiskers 5-95 %", "mean", "p95", "worst"]
    fig, axes = panel_grid(len(panels), len(names), pw=1.7, ph=2.1, title=title,
                           legend=legend, left=0.95, wgap=0.95, hgap=0.75, bottom=0.55,
                           head=0.3)
    rng = np.random.default_rng(0)  # jitter of the dots only
    styles = controller_styles(names)  # one colour per controller everywhere
    for r, (variable, metric, label) in enumerate(panels):
        for c, name in enumerate(names):
            ax = axes[r, c]
            sel = frame[(frame["controller"] == name) & (frame["variable"] == variable)
                        & (frame["metric"] == metric)]
            keep = np.array([(name, k) not in diverged for k in sel["realisation"]], bool)
            v = sel["value"].to_numpy(dtype=float)[keep] if keep.size else np.zeros(0)
            v = v[np.isfinite(v)]
            n_div = sum(1 for k, _ in diverged if k == name)
            n_all = total.get(name, 0)
            colour = styles[name].colour
            if r == 0:
                ax.set_title(f"{name}\n{n_div}/{n_all} diverged", fontsize=FONT,
                             color=colour if n_div < n_all or not n_all else "#a00000")
            ax.set_xticks([])
            ax.set_xlim(-0.6, 0.75)
            ax.set_ylabel(_unit(label, units.get((variable, metric), "")),
                          fontsize=LABEL_FONT)
            ax.tick_params(axis="y", labelsize=FONT)
            if not v.size:
                what = (f"diverged in all\n{n_all} realisations" if n_all and n_div == n_all
                        else "no finite values")
                ax.text(0.5, 0.5, what, transform=ax.transAxes, ha="center", va="center",
                        fontsize=FONT, color="#a00000" if n_div else "0.2")
                ax.set_yticks([])
                continue
            ax.boxplot([v], positions=[0], widths=0.5, whis=(5, 95), showfliers=False,
                       medianprops={"color": "k"}, boxprops={"color": colour},
                       whiskerprops={"color": colour}, capprops={"color": colour})
            ax.set_xticks([])  # (boxplot labels its position)
            ax.set_xlim(-0.6, 0.75)
            ax.scatter(rng.uniform(-0.18, 0.18, v.size), v, s=8, color=colour, alpha=0.45,
                       lw=0)
            ax.scatter([0.45], [np.mean(v)], marker="D", s=22, color="k", zorder=3)
            ax.scatter([0.45], [np.percentile(v, 95)], marker="^", s=26, color="#D55E00",
                       zorder=3)
            ax.scatter([0.45], [np.max(v)], marker="x", s=26, color="k", zorder=3)
            lo, hi = float(v.min()), float(v.max())
            span = (hi - lo) or (abs(hi) * 0.02 or 1.0)
            ax.set_ylim(lo - 0.1 * span, hi + 0.1 * span)
            ax.yaxis.set_major_locator(MaxNLocator(5))
            ax.yaxis.set_major_formatter(DistinctFormatter())
            ax.grid(True, axis="y", alpha=0.3)
    handles = [Patch(facecolor="white", edgecolor="0.3"),
               Line2D([], [], ls="none", marker="D", color="k", markersize=4.5),
               Line2D([], [], ls="none", marker="^", color="#D55E00", markersize=5),
               Line2D([], [], ls="none", marker="x", color="k", markersize=5)]
    figure_legend(fig, handles, legend)
    save_figure(fig, path, "png")


def write_history_plot(title: str, numbers: np.ndarray, values: np.ndarray,
                       feasible: np.ndarray, labels: Sequence[str],
                       directions: Sequence[str], base: Sequence[float | None],
                       path: Path) -> None:
    """Objective against trial number: feasible and infeasible trials, failed trials
    along the bottom, the best feasible value so far, and the base design's value.

    ``values`` is (trials, objectives), NaN for a failed trial."""
    k = len(labels)
    entries = [(Line2D([], [], ls="none", marker="o", color="#0072B2", markersize=4.5),
                "feasible trial"),
               (Line2D([], [], ls="none", marker="x", color="0.45", markersize=5),
                "infeasible (constraint violated)"),
               (Line2D([], [], color="#009E73", lw=1.4), "best feasible so far")]
    if any(b is not None and math.isfinite(b) for b in base):
        entries.append((Line2D([], [], color="#D55E00", ls="--", lw=1.1), "base design"))
    failed_any = values.size and bool(np.any(~np.isfinite(values)))
    if failed_any:
        entries.append((Line2D([], [], ls="none", marker="|", color="#D55E00",
                               markersize=9), "failed trial"))
    fig, axes = panel_grid(k, 1, pw=6.6, ph=2.6, title=title,
                           legend=[label for _, label in entries], left=0.95, hgap=0.65)
    for j, ax in enumerate(axes[:, 0]):
        v = values[:, j] if values.size else np.zeros(0)
        ok = np.isfinite(v)
        good = ok & feasible
        bad = ok & ~feasible
        ax.scatter(numbers[good], v[good], s=14, color="#0072B2")
        ax.scatter(numbers[bad], v[bad], s=16, marker="x", color="0.45")
        if np.any(good):
            order = np.argsort(numbers[good])
            seq = v[good][order]
            best = (np.minimum.accumulate(seq) if directions[j] == "minimize"
                    else np.maximum.accumulate(seq))
            ax.step(numbers[good][order], best, where="post", color="#009E73", lw=1.4)
        if base[j] is not None and math.isfinite(base[j]):
            ax.axhline(base[j], color="#D55E00", ls="--", lw=1.1)
        if _log_scale_fits(np.append(v[ok], [b for b in [base[j]] if b is not None])):
            ax.set_yscale("log")
        failed = ~ok
        if np.any(failed):
            ax.plot(numbers[failed], np.full(int(failed.sum()), 0.02), "|", color="#D55E00",
                    ms=10, transform=ax.get_xaxis_transform())
        ax.set_ylabel(labels[j], fontsize=LABEL_FONT)
        ax.set_xlabel("trial number [1]", fontsize=LABEL_FONT)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.tick_params(labelsize=FONT)
        ax.grid(True, alpha=0.3)
    figure_legend(fig, [h for h, _ in entries], [label for _, label in entries])
    save_figure(fig, path, "png")


def write_pareto_plot(title: str, values: np.ndarray, on_front: np.ndarray,
                      chosen: int | None, labels: Sequence[str], base: Sequence[float | None],
                      infeasible: np.ndarray, path: Path) -> None:
    """Two objectives: every feasible trial, the Pareto front, the trial closest to the
    utopia point, infeasible trials and the base design."""
    entries = []
    if infeasible.size:
        entries.append((Line2D([], [], ls="none", marker="x", color="0.6", markersize=5),
                        "infeasible trial"))
    entries += [(Line2D([], [], ls="none", marker="o", color="#0072B2", alpha=0.6,
                        markersize=4.5), "feasible trial"),
                (Line2D([], [], color="#009E73", marker="o", markersize=4, lw=1.2),
                 "Pareto front")]
    if chosen is not None:
        entries.append((Line2D([], [], ls="none", marker="o", markerfacecolor="none",
                               markeredgecolor="k", markersize=9),
                        "closest to the utopia point (best.yaml)"))
    show_base = all(b is not None and math.isfinite(b) for b in base)
    if show_base:
        entries.append((Line2D([], [], ls="none", marker="*", color="#D55E00",
                               markersize=9), "base design"))
    fig, axes = panel_grid(1, 1, pw=6.4, ph=3.8, title=title,
                           legend=[label for _, label in entries], left=0.95)
    ax = axes[0, 0]
    if infeasible.size:
        ax.scatter(infeasible[:, 0], infeasible[:, 1], s=14, marker="x", color="0.6")
    rest = values[~on_front]
    ax.scatter(rest[:, 0], rest[:, 1], s=14, color="#0072B2", alpha=0.6)
    front = values[on_front]
    order = np.argsort(front[:, 0])
    ax.plot(front[order, 0], front[order, 1], "-o", color="#009E73", ms=5, lw=1.2)
    if chosen is not None:
        ax.scatter([values[chosen, 0]], [values[chosen, 1]], s=110, facecolors="none",
                   edgecolors="k", lw=1.5)
    if show_base:
        ax.scatter([base[0]], [base[1]], s=70, marker="*", color="#D55E00")
    every = np.vstack([values, infeasible]) if infeasible.size else values
    for axis, col in (("x", 0), ("y", 1)):
        extra = [base[col]] if base[col] is not None else []
        if _log_scale_fits(np.append(every[:, col], extra)):
            (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    ax.set_xlabel(labels[0], fontsize=LABEL_FONT)
    ax.set_ylabel(labels[1], fontsize=LABEL_FONT)
    ax.tick_params(labelsize=FONT)
    ax.grid(True, alpha=0.3, which="both")
    figure_legend(fig, [h for h, _ in entries], [label for _, label in entries])
    save_figure(fig, path, "png")


def write_importance_plot(title: str, importances: Mapping[str, Mapping[str, float]],
                          path: Path, names: Mapping[str, str] | None = None) -> None:
    """Horizontal bars of each parameter's importance, one panel per objective;
    ``names``: each parameter's label (name and unit) by its path."""
    k = len(importances)
    shown = names or {}
    widest = max((len(shown.get(p, p)) for v in importances.values() for p in v), default=8)
    left = min(0.35 + 0.06 * widest, 3.2)
    fig, axes = panel_grid(1, k, pw=3.4, ph=0.45 + 0.32 * max(
        (len(v) for v in importances.values()), default=1), title=title, left=left,
        wgap=left + 0.2, bottom=0.6, head=0.2)
    for ax, (objective, values) in zip(axes[0], importances.items(), strict=True):
        params = list(values)[::-1]
        ax.barh(range(len(params)), [values[n] for n in params], color="#0072B2")
        ax.set_yticks(range(len(params)), [shown.get(n, n) for n in params], fontsize=FONT)
        ax.set_xlim(0, 1)
        ax.set_xlabel("importance [1] (PED-ANOVA, sum 1)", fontsize=LABEL_FONT)
        ax.set_title(objective, fontsize=LABEL_FONT)
        ax.tick_params(axis="x", labelsize=FONT)
        ax.grid(True, axis="x", alpha=0.3)
    save_figure(fig, path, "png")


def write_parameters_plot(title: str, params: Mapping[str, np.ndarray],
                          log_params: Sequence[str], values: np.ndarray,
                          feasible: np.ndarray, labels: Sequence[str], numbers: np.ndarray,
                          path: Path, names: Mapping[str, str] | None = None) -> None:
    """Each objective (rows) against each parameter (columns), feasible trials coloured
    by trial number, infeasible ones grey; ``names``: each parameter's label (name and
    unit) by its path."""
    keys = list(params)
    rows, cols = len(labels), len(keys)
    fig, axes = panel_grid(rows, cols, pw=2.5, ph=2.2, title=title,
                           legend=["infeasible trial (grey x)"], left=0.95, wgap=0.45,
                           hgap=0.75, bottom=0.65, extra_right=1.1)
    mappable = None
    shown = names or {}
    for j in range(rows):
        v = values[:, j]
        ok = np.isfinite(v)
        for c, key in enumerate(keys):
            ax = axes[j, c]
            x = params[key]
            numeric = x.dtype.kind in "fiu"
            if not numeric:
                cats = list(dict.fromkeys(x.tolist()))
                x = np.array([cats.index(e) for e in x.tolist()], dtype=float)
                ax.set_xticks(range(len(cats)), [str(e) for e in cats], fontsize=FONT)
            bad = ok & ~feasible
            ax.scatter(x[bad], v[bad], s=10, marker="x", color="0.6")
            good = ok & feasible
            mappable = ax.scatter(x[good], v[good], s=12, c=numbers[good], cmap="viridis",
                                  vmin=float(numbers.min()) if numbers.size else 0,
                                  vmax=float(numbers.max()) if numbers.size else 1)
            if key in log_params:
                ax.set_xscale("log")
            if _log_scale_fits(v[ok]):
                ax.set_yscale("log")
            if j == rows - 1:
                ax.set_xlabel(shown.get(key, key), fontsize=LABEL_FONT)
            if c == 0:
                ax.set_ylabel(labels[j], fontsize=LABEL_FONT)
            else:
                ax.tick_params(labelleft=False)
            ax.tick_params(labelsize=FONT)
            ax.grid(True, alpha=0.3)
    if rows and cols:  # one objective scale per row: the panels of a row share it
        for j in range(rows):
            lims = [axes[j, c].get_ylim() for c in range(cols)]
            lo, hi = min(a for a, _ in lims), max(b for _, b in lims)
            for c in range(cols):
                axes[j, c].set_ylim(lo, hi)
    if mappable is not None:
        top = axes[0, -1].get_position()
        bottom = axes[-1, -1].get_position()
        width = fig.get_figwidth()
        cax = fig.add_axes((top.x1 + 0.3 / width, bottom.y0, 0.14 / width, top.y1 - bottom.y0))
        bar = fig.colorbar(mappable, cax=cax)
        bar.set_label("trial number [1]", fontsize=LABEL_FONT)
        bar.ax.tick_params(labelsize=FONT)
        bar.locator = MaxNLocator(integer=True)
        bar.update_ticks()
    figure_legend(fig, [Line2D([], [], ls="none", marker="x", color="0.6", markersize=5)],
                  ["infeasible trial (grey x)"])
    save_figure(fig, path, "png")
