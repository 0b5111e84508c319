"""PNG plots of a run: tracking overlay, tracking error, control effort, input
deflections (allocation view), sliding variables and disturbances.

Diverged traces are drawn up to the axis limits set by the references and the
controllers that did not diverge, and their divergence time is marked, so a baseline
that explodes to 1e23 does not squash the other curves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .simulation import Trajectory
from .spec import Array, ScenarioSpec

_MAX_POINTS = 3000
_MAX_PANELS = 12
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:olive", "tab:cyan")


def _thin(tr: Trajectory) -> Array:
    step = max(1, tr.t.size // _MAX_POINTS)
    idx = np.arange(0, tr.t.size, step)
    if idx.size and idx[-1] != tr.t.size - 1:
        idx = np.append(idx, tr.t.size - 1)
    return idx


def _grid(count: int) -> tuple[int, int]:
    cols = 1 if count <= 3 else 2
    return math.ceil(count / cols), cols


def _limits(series: Sequence[Array], robust: bool = False) -> tuple[float, float] | None:
    """Axis limits covering ``series``; with ``robust``, an isolated spike (such as the
    high-gain law's start-up transient) is left outside when it would flatten the rest."""
    vals = [s[np.isfinite(s)] for s in series if s.size]
    vals = [v for v in vals if v.size]
    if not vals:
        return None
    allv = np.concatenate(vals)
    lo, hi = float(allv.min()), float(allv.max())
    if robust and allv.size > 100:
        q_lo, q_hi = np.quantile(allv, [0.005, 0.995])
        core = max(q_hi - q_lo, 1e-12)
        if hi - lo > 20 * core:
            lo, hi = float(q_lo) - 0.5 * core, float(q_hi) + 0.5 * core
    span = hi - lo
    pad = 0.08 * span if span > 0 else max(1e-9, 0.1 * abs(hi) or 1.0)
    return lo - pad, hi + pad


def _panels(spec: ScenarioSpec) -> list[int]:
    n = spec.plant.n
    if n <= _MAX_PANELS:
        return list(range(n))
    chosen = list(spec.tracked)
    for i, sig in enumerate(spec.references):
        if not sig.is_zero and i not in chosen:
            chosen.append(i)
    return sorted(chosen[:_MAX_PANELS]) or list(range(_MAX_PANELS))


def _bounded(tr: Trajectory) -> bool:
    """The states stayed bounded: the run did not diverge, or it was stopped at the edge
    of a nonlinear plant's data range (its states are inside the tables)."""
    return not tr.diverged or tr.divergence_reason is not None


def _mark_divergence(ax: plt.Axes, tr: Trajectory, colour: str) -> None:
    if tr.diverged and tr.divergence_time is not None:
        ax.axvline(tr.divergence_time, color=colour, ls=":", lw=1.0)
        what = "left data range" if tr.divergence_reason else "diverged"
        # Right of the line when it is near the start (a stop at t = 0 would be cut off).
        lo, hi = ax.get_xlim()
        early = tr.divergence_time < lo + 0.25 * (hi - lo)
        ax.annotate(f" {tr.controller} {what}\n t = {tr.divergence_time:.3g} s" if early
                    else f"{tr.controller} {what}\nt = {tr.divergence_time:.3g} s",
                    xy=(tr.divergence_time, 0.95), xycoords=("data", "axes fraction"),
                    fontsize=7, color=colour, ha="left" if early else "right", va="top")


def _clip_note(ax: plt.Axes, series: Sequence[Array], times: Sequence[Array]) -> None:
    """Say where a trace leaves the axes (its peak), so clipping is never silent."""
    lo, hi = ax.get_ylim()
    worst = None
    for y, t in zip(series, times, strict=True):
        finite = np.isfinite(y)
        if not finite.any():
            continue
        k = int(np.argmax(np.where(finite, np.abs(y), -np.inf)))
        if not lo <= y[k] <= hi and (worst is None or abs(y[k]) > abs(worst[0])):
            worst = (float(y[k]), float(t[k]))
    if worst is not None:
        ax.annotate(f"peak {worst[0]:.3g} at t = {worst[1]:.3g} s off scale",
                    xy=(0.99, 0.03), xycoords="axes fraction", ha="right", va="bottom",
                    fontsize=7, color="0.3")


def _figure(rows: int, cols: int, title: str) -> tuple[plt.Figure, np.ndarray]:
    width = 6.0 * cols if cols > 1 else 9.0
    fig, axes = plt.subplots(rows, cols, figsize=(width, 2.2 * rows + 0.8),
                             sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes


def _finish(fig: plt.Figure, axes: np.ndarray, used: int, path: Path | None,
            legend: bool = True) -> None:
    flat = axes.ravel()
    for ax in flat[used:]:
        ax.set_visible(False)
    for ax in flat[:used]:
        ax.grid(True, alpha=0.3)
    visible = [ax for ax in flat[:used]]
    for ax in visible[-(axes.shape[1]):]:
        ax.set_xlabel("time [s]")
    handles, labels = flat[0].get_legend_handles_labels()
    if handles and legend:
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(handles)),
                   fontsize=8, frameon=False)
    # Fixed margins: tight_layout would cost more than drawing the figure.
    rows = axes.shape[0]
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.09 if axes.shape[1] > 1 else 0.1, right=0.98,
                        top=1 - 0.55 / height, bottom=0.75 / height,
                        hspace=0.32 if rows > 1 else 0.2, wspace=0.22)
    if path is None:  # figures(): the caller keeps the figure
        return
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _state_figure(spec: ScenarioSpec, trajectories: dict[str, Trajectory], path: Path | None,
                  *, error: bool) -> None:
    plant = spec.plant
    panels = _panels(spec)
    rows, cols = _grid(len(panels))
    what = "Tracking error" if error else "Tracking"
    fig, axes = _figure(rows, cols, f"{spec.name}: {what}")
    first = max(trajectories.values(), key=lambda t: t.t.size)
    for p, i in enumerate(panels):
        ax = axes.ravel()[p]
        bounded: list[Array] = []
        if not error:
            idx = _thin(first)
            ax.plot(first.t[idx], first.x_ref[idx, i], "k--", lw=1.2, label="desired")
            bounded.append(first.x_ref[:, i])
        for c, (name, tr) in enumerate(trajectories.items()):
            colour = _COLOURS[c % len(_COLOURS)]
            idx = _thin(tr)
            y = (tr.y[idx, i] - tr.x_ref[idx, i]) if error else tr.y[idx, i]
            ax.plot(tr.t[idx], y, color=colour, lw=1.0, label=name)
            if _bounded(tr):
                bounded.append(y)
            _mark_divergence(ax, tr, colour)
        lim = _limits(bounded, robust=True)
        if lim is not None:
            ax.set_ylim(*lim)
            _clip_note(ax, [(t.y[:, i] - t.x_ref[:, i]) if error else t.y[:, i]
                            for t in trajectories.values() if _bounded(t)],
                       [t.t for t in trajectories.values() if _bounded(t)])
        unit = plant.state_units[i]
        label = plant.state_names[i] + (" error" if error else "")
        ax.set_ylabel(f"{label} [{unit}]" if unit else label, fontsize=8)
        if i in spec.tracked:
            ax.set_title(f"{plant.state_names[i]} (tracked)", fontsize=9)
    _finish(fig, axes, len(panels), path)


def _running_effort(tr: Trajectory, j: int) -> Array:
    """``(1/t) int_0^t |u_j| dt`` (trapezoidal); its end value is eq. 123's term."""
    u = np.abs(tr.u_cmd[:, j])
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(tr.t))])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(tr.t > 0, cum / tr.t, u)


def _per_input_figure(spec: ScenarioSpec, trajectories: dict[str, Trajectory],
                      path: Path | None,
                      title: str, *, effort: bool) -> None:
    """One panel per input, controllers overlaid. ``effort``: the running average effort;
    otherwise the allocation view (applied solid, commanded dashed, limits drawn)."""
    plant = spec.plant
    m = plant.m
    fig, axes = _figure(m, 1, f"{spec.name}: {title}")
    ok = [t for t in trajectories.values() if not t.diverged]
    for j in range(m):
        ax = axes[j, 0]
        bounded: list[Array] = []
        for c, (name, tr) in enumerate(trajectories.items()):
            colour = _COLOURS[c % len(_COLOURS)]
            idx = _thin(tr)
            lines = ([_running_effort(tr, j)] if effort
                     else [tr.u_applied[:, j], tr.u_cmd[:, j]])
            ax.plot(tr.t[idx], lines[0][idx], color=colour, lw=1.1, label=name)
            if not effort:
                ax.plot(tr.t[idx], lines[1][idx], color=colour, lw=0.8, ls="--")
            if not tr.diverged:
                bounded += lines
            _mark_divergence(ax, tr, colour)
        act = spec.actuators[j]
        for limit in () if effort else (act.lower, act.upper):
            if math.isfinite(limit):
                ax.axhline(limit, color="k", lw=0.8, ls="-.")
                bounded.append(np.array([limit]))
        lim = _limits(bounded, robust=True)
        if lim is not None:
            ax.set_ylim(max(0.0, lim[0]) if effort else lim[0], lim[1])
            if not effort:
                _clip_note(ax, [t.u_cmd[:, j] for t in ok], [t.t for t in ok])
        name, unit = plant.input_names[j], plant.input_units[j]
        label = f"|{name}| avg" if effort else name
        ax.set_ylabel(f"{label} [{unit}]" if unit else label, fontsize=8)
    _finish(fig, axes, m, path)


def _sliding_figure(spec: ScenarioSpec, trajectories: dict[str, Trajectory], path: Path | None
                    ) -> bool:
    with_s = {k: t for k, t in trajectories.items() if t.s is not None}
    if not with_s:
        return False
    rows, cols = _grid(len(with_s))
    fig, axes = _figure(rows, cols, f"{spec.name}: Sliding variables s")
    for p, (name, tr) in enumerate(with_s.items()):
        ax = axes.ravel()[p]
        idx = _thin(tr)
        assert tr.s is not None
        for k in range(min(tr.s.shape[1], 8)):
            ax.plot(tr.t[idx], tr.s[idx, k], lw=0.9, label=f"s{k + 1}")
        band = spec.metrics.sliding_band
        ax.axhspan(-band, band, color="0.85", zorder=0)
        lim = _limits([tr.s[:, k] for k in range(tr.s.shape[1])]) if not tr.diverged else (
            _limits([np.array([-10 * band, 10 * band])]))
        if lim is not None:
            ax.set_ylim(*lim)
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
        _mark_divergence(ax, tr, "k")
    _finish(fig, axes, len(with_s), path, legend=False)
    return True


def _disturbance_figure(spec: ScenarioSpec, trajectories: dict[str, Trajectory],
                        path: Path | None
                        ) -> bool:
    first = next(iter(trajectories.values()))
    if not first.channels:
        return False
    names = list(first.channels)
    rows, cols = _grid(len(names))
    fig, axes = _figure(rows, cols, f"{spec.name}: Disturbances")
    units = {"u_g": "ft/s", "w_g": "ft/s", "alpha_g": "rad"}
    for p, name in enumerate(names):
        ax = axes.ravel()[p]
        longest = max(trajectories.values(), key=lambda t: t.t.size)
        idx = _thin(longest)
        ax.plot(longest.t[idx], longest.channels[name][idx], lw=0.9, color="tab:gray",
                label="disturbance")
        unit = units.get(name, "")
        ax.set_ylabel(f"{name} [{unit}]" if unit else name, fontsize=8)
    _finish(fig, axes, len(names), path)
    return True


def write_plots(spec: ScenarioSpec, trajectories: dict[str, Trajectory], folder: Path
                ) -> list[str]:
    """Write every plot of a run into ``folder``; return the file names."""
    files = ["tracking.png", "tracking_error.png", "control_effort.png", "inputs.png"]
    _state_figure(spec, trajectories, folder / files[0], error=False)
    _state_figure(spec, trajectories, folder / files[1], error=True)
    _per_input_figure(spec, trajectories, folder / files[2],
                      "Control effort (running average of |u|)", effort=True)
    _per_input_figure(spec, trajectories, folder / files[3],
                      "Input deflections (applied solid, commanded dashed)", effort=False)
    if _sliding_figure(spec, trajectories, folder / "sliding.png"):
        files.append("sliding.png")
    if _disturbance_figure(spec, trajectories, folder / "disturbances.png"):
        files.append("disturbances.png")
    return files


FIGURE_NAMES = ("tracking", "tracking_error", "control_effort", "inputs", "sliding",
                "disturbances")


def figures(spec: ScenarioSpec, trajectories: dict[str, Trajectory],
            which: Sequence[str] | None = None) -> dict[str, plt.Figure]:
    """The run's figures (those of :func:`write_plots`, by file stem) as matplotlib
    Figures, not saved; the caller owns them (``plt.close`` when done)."""
    makers = {
        "tracking": lambda: _state_figure(spec, trajectories, None, error=False),
        "tracking_error": lambda: _state_figure(spec, trajectories, None, error=True),
        "control_effort": lambda: _per_input_figure(
            spec, trajectories, None, "Control effort (running average of |u|)", effort=True),
        "inputs": lambda: _per_input_figure(
            spec, trajectories, None, "Input deflections (applied solid, commanded dashed)",
            effort=False),
        "sliding": lambda: _sliding_figure(spec, trajectories, None),
        "disturbances": lambda: _disturbance_figure(spec, trajectories, None),
    }
    out = {}
    for stem in which if which is not None else FIGURE_NAMES:
        before = set(plt.get_fignums())
        makers[stem]()
        new = [n for n in plt.get_fignums() if n not in before]
        if new:
            out[stem] = plt.figure(new[-1])
    return out


def write_monte_carlo_plot(spec: ScenarioSpec, values: dict[str, Array], path: Path) -> None:
    """Distributions over realisations: one histogram per metric (rows: the tracked
    states' RMS error, the total control effort) and controller (columns), each on its
    own scale -- the controllers can differ by orders of magnitude."""
    labels = [f"RMS error {spec.plant.state_names[i]}" for i in spec.tracked]
    labels.append("total control effort")
    names = list(values)
    rows, cols = len(labels), len(names)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols + 0.6, 2.3 * rows + 0.9),
                             squeeze=False)
    count = max(v.shape[0] for v in values.values())
    fig.suptitle(f"{spec.name}: distributions over {count} realisations")
    for c, name in enumerate(names):
        for k, label in enumerate(labels):
            ax = axes[k, c]
            d = values[name][:, k]
            d = d[np.isfinite(d)]
            if d.size:
                ax.hist(d, bins=30, color=_COLOURS[c % len(_COLOURS)], alpha=0.8)
                ax.axvline(float(np.mean(d)), color="k", lw=1.0, ls="--")
                std = float(np.std(d, ddof=1)) if d.size > 1 else 0.0
                ax.annotate(f"mean {np.mean(d):.4g}\nstd {std:.2g}", xy=(0.98, 0.95),
                            xycoords="axes fraction", ha="right", va="top", fontsize=7)
            ax.set_xlabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
            if k == 0:
                ax.set_title(name, fontsize=9)
            if c == 0:
                ax.set_ylabel("realisations", fontsize=8)
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.7 / height, bottom=0.6 / height,
                        hspace=0.55, wspace=0.25)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_heatmap(title: str, x_label: str, xs: Sequence[object], y_label: str,
                  ys: Sequence[object], grids: dict[str, Array], path: Path) -> None:
    """One heat map per controller over a 2-D sweep grid (log colour scale when the
    values span more than two decades)."""
    from matplotlib.colors import LogNorm

    names = list(grids)
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols + 0.4, 3.6 * rows + 0.8),
                             squeeze=False)
    fig.suptitle(title)
    for k, name in enumerate(names):
        ax = axes.ravel()[k]
        grid = grids[name]
        finite = grid[np.isfinite(grid)]
        norm = None
        if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
            norm = LogNorm(vmin=finite.min(), vmax=finite.max())
        mesh = ax.imshow(grid, origin="lower", aspect="auto", norm=norm, cmap="viridis")
        fig.colorbar(mesh, ax=ax, fraction=0.046)
        step_x = max(1, len(xs) // 8)
        step_y = max(1, len(ys) // 8)
        ax.set_xticks(range(0, len(xs), step_x),
                      [_tick(v) for v in xs[::step_x]], fontsize=7, rotation=45)
        ax.set_yticks(range(0, len(ys), step_y), [_tick(v) for v in ys[::step_y]], fontsize=7)
        ax.set_xlabel(x_label, fontsize=8)
        ax.set_ylabel(y_label, fontsize=8)
        ax.set_title(name, fontsize=9)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    fig.subplots_adjust(left=0.08, right=0.97, top=0.86, bottom=0.18, wspace=0.35, hspace=0.5)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _tick(value: object) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)
