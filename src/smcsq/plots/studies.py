"""Figures of studies over many runs: sweep heat maps, Monte Carlo distributions and the
comparison of a metric across runs (``smcsq compare --plot``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import Formatter, LogLocator, MaxNLocator, NullFormatter

from ..spec import Array
from .style import DPI, FONT, LABEL_FONT, axis_label, controller_styles, save_figure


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


def write_heatmap(title: str, x_label: str, xs: Sequence[object], y_label: str,
                  ys: Sequence[object], grids: dict[str, Array], folder: Path, stem: str, *,
                  metric: str, unit: str, formats: Sequence[str] = ("png",)) -> list[str]:
    """One panel per controller over a 2-D sweep grid, all on one colour scale with one
    colour bar (``metric [unit]``); a blank cell is a diverged or failed point."""
    names = list(grids)
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    pw, ph = 3.1, 2.6
    left, right, top, bottom, gap, vgap = 0.75, 1.25, 0.55, 0.75, 0.2, 0.75
    width = left + cols * pw + (cols - 1) * gap + right
    height = top + rows * ph + (rows - 1) * vgap + bottom
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, gridspec_kw={
        "left": left / width, "right": 1 - right / width, "top": 1 - top / height,
        "bottom": bottom / height, "wspace": gap / pw, "hspace": vgap / ph})
    fig.suptitle(title, fontsize=9.5, y=1 - 0.1 / height, va="top")
    norm = shared_norm(grids)
    cmap = matplotlib_cmap()
    mesh = None
    for k, name in enumerate(names):
        ax = axes.ravel()[k]
        mesh = ax.imshow(np.ma.masked_invalid(grids[name]), origin="lower", aspect="auto",
                         norm=norm, cmap=cmap, interpolation="nearest")
        step_x = max(1, math.ceil(len(xs) / 8))
        step_y = max(1, math.ceil(len(ys) / 8))
        ax.set_xticks(range(0, len(xs), step_x), [_tick(v) for v in xs[::step_x]],
                      fontsize=FONT, rotation=40, ha="right", rotation_mode="anchor")
        ax.set_yticks(range(0, len(ys), step_y), [_tick(v) for v in ys[::step_y]],
                      fontsize=FONT)
        ax.set_xlabel(x_label, fontsize=LABEL_FONT)
        if k % cols == 0:
            ax.set_ylabel(y_label, fontsize=LABEL_FONT)
        else:  # the same rows as the panel on the left
            ax.tick_params(labelleft=False)
        ax.set_title(name, fontsize=LABEL_FONT)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    if mesh is not None:
        cax = fig.add_axes((1 - (right - 0.18) / width, bottom / height, 0.14 / width,
                            1 - (top + bottom) / height))
        bar = fig.colorbar(mesh, cax=cax)
        if isinstance(norm, LogNorm):
            bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            bar.ax.yaxis.set_minor_formatter(NullFormatter())
        else:
            bar.ax.yaxis.set_major_locator(MaxNLocator(6))
        bar.ax.yaxis.set_major_formatter(DistinctFormatter())
        bar.ax.tick_params(labelsize=FONT)
        bar.set_label(axis_label(metric, unit), fontsize=LABEL_FONT)
    return _save(fig, folder, stem, formats)


def matplotlib_cmap() -> object:
    from matplotlib import colormaps

    return colormaps["viridis"].with_extremes(bad="white")


def write_monte_carlo_plot(title: str, panels: Sequence[tuple[str, str, str]],
                           values: Mapping[tuple[str, str, str], Array],
                           controllers: Sequence[str], folder: Path, stem: str,
                           units: Mapping[tuple[str, str], str],
                           formats: Sequence[str] = ("png",)) -> list[str]:
    """Distributions over realisations: one row per (variable, metric, label), one column
    per controller, each panel on its own scale (the controllers can differ by orders
    of magnitude), integer count ticks, the mean dashed."""
    styles = controller_styles(controllers)
    rows, cols = len(panels), len(controllers)
    pw, ph = 3.3, 1.65
    left, right, top, bottom, gap, vgap = 0.7, 0.2, 0.6, 0.2, 0.55, 0.62
    width = left + cols * pw + (cols - 1) * gap + right
    height = top + rows * ph + (rows - 1) * vgap + bottom + 0.3
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, gridspec_kw={
        "left": left / width, "right": 1 - right / width, "top": 1 - top / height,
        "bottom": (bottom + 0.3) / height, "wspace": gap / pw, "hspace": vgap / ph})
    fig.suptitle(title, fontsize=9.5, y=1 - 0.1 / height, va="top")
    for c, name in enumerate(controllers):
        for r, (variable, metric, label) in enumerate(panels):
            ax = axes[r, c]
            d = values.get((name, variable, metric), np.empty(0))
            d = d[np.isfinite(d)]
            if d.size:
                bins = int(min(30, max(6, 2 * math.sqrt(d.size))))
                ax.hist(d, bins=bins, color=styles[name].colour, alpha=0.85)
                mean = float(np.mean(d))
                std = float(np.std(d, ddof=1)) if d.size > 1 else 0.0
                ax.axvline(mean, color="k", lw=1.0, ls="--")
                ax.text(0.98, 0.95, f"mean {mean:.4g}\nstd {std:.2g}", transform=ax.transAxes,
                        ha="right", va="top", fontsize=6.5,
                        bbox={"fc": "white", "ec": "none", "alpha": 0.8})
            else:
                ax.text(0.5, 0.5, "no finite values", transform=ax.transAxes, ha="center",
                        fontsize=FONT)
            ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=4))
            ax.xaxis.set_major_locator(MaxNLocator(5))
            ax.xaxis.set_major_formatter(DistinctFormatter())
            ax.tick_params(labelsize=FONT)
            ax.grid(True, alpha=0.3)
            ax.set_xlabel(axis_label(label, units.get((variable, metric), "")),
                          fontsize=LABEL_FONT)
            if r == 0:
                ax.set_title(name, fontsize=9, color=styles[name].colour)
            if c == 0:
                ax.set_ylabel("realisations [count]", fontsize=LABEL_FONT)
    return _save(fig, folder, stem, formats)


def write_compare_plot(title: str, runs: Sequence[str], series: Mapping[str, Sequence[float]],
                       ylabel: str, path: Path) -> None:
    """Grouped bars: one group per run, one bar per series (controller, or controller
    and variable), coloured by controller; a log axis when the values span more than
    two decades. NaN (missing or diverged) is drawn as an empty slot with an ``x``."""
    names = list(series)
    styles = controller_styles(n.split(" ")[0] for n in names)
    width = max(5.5, 1.1 + 0.35 * len(runs) * max(1, len(names)) + 0.4 * len(runs))
    height = 3.0 + 0.2 * math.ceil(len(names) / 3)
    fig = Figure(figsize=(min(width, 16.0), height), dpi=DPI)
    FigureCanvasAgg(fig)
    legend_h = 0.25 + 0.2 * math.ceil(len(names) / 3)
    bottom = 0.95 if len(runs) > 3 else 0.6
    ax = fig.add_axes((0.9 / fig.get_figwidth(), bottom / height,
                       1 - 1.1 / fig.get_figwidth(), 1 - (bottom + 0.45 + legend_h) / height))
    fig.suptitle(title, fontsize=9.5, y=1 - 0.1 / height, va="top")
    values = np.array([[float(v) for v in series[n]] for n in names]).reshape(len(names),
                                                                              len(runs))
    finite = values[np.isfinite(values)]
    log = finite.size > 0 and finite.min() > 0 and finite.max() / finite.min() > 100
    bar_w = 0.8 / max(1, len(names))
    x = np.arange(len(runs))
    hatches = ("", "//", "..", "xx", "\\\\", "++")
    variables = list(dict.fromkeys(n.split(" ", 1)[1] if " " in n else "" for n in names))

    def hatch(name: str) -> str:
        v = name.split(" ", 1)[1] if " " in name else ""
        return hatches[variables.index(v) % len(hatches)]

    for k, name in enumerate(names):
        st = styles[name.split(" ")[0]]
        v = values[k]
        pos = x - 0.4 + bar_w * (k + 0.5)
        ok = np.isfinite(v)
        ax.bar(pos[ok], v[ok], width=bar_w * 0.92, color=st.colour,
               hatch=hatch(name), edgecolor="white",
               lw=0.5)
        for p in pos[~ok]:
            ax.plot([p], [finite.min() if (log and finite.size) else 0.0], marker="x",
                    color=st.colour, ms=6, clip_on=False)
    if log:
        ax.set_yscale("log")
    ax.set_xticks(x, list(runs), fontsize=FONT, rotation=20 if len(runs) > 3 else 0,
                  ha="right" if len(runs) > 3 else "center")
    ax.yaxis.set_major_formatter(DistinctFormatter())
    ax.tick_params(labelsize=FONT)
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_ylabel(ylabel, fontsize=LABEL_FONT)
    ax.set_xlabel("run", fontsize=LABEL_FONT)
    handles = [Patch(facecolor=styles[n.split(" ")[0]].colour, hatch=hatch(n),
                     edgecolor="white") for n in names]
    handles.append(Line2D([], [], marker="x", color="0.3", ls=""))
    fig.legend(handles, [*names, "missing / diverged"], loc="upper center",
               bbox_to_anchor=(0.5, 1 - 0.38 / height), ncol=3, fontsize=FONT, frameon=False)
    fmt = path.suffix.lstrip(".").lower() or "png"
    save_figure(fig, path, fmt if fmt in ("png", "pdf", "svg") else "png")
