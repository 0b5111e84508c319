"""The figures of one run, after the thesis's set: each state with its reference,
tracking error, control inputs (applied and commanded, with position limits), control
effort, sliding variables with the band, and disturbances.

Each figure is a function ``(spec, trajectories, canvas, styles) -> Figure`` that builds
its panels' curves; :func:`draw_panels` applies the rules of :mod:`smcsq.plots.style` to
all of them alike (scales, draw order, markers, events, notes, labels, legend).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..base.spec import Array
from ..simulation.scenario import ScenarioSpec
from ..simulation.trajectory import Trajectory
from .fork import can_fork
from .style import (
    BAND_COLOUR,
    LABEL_FONT,
    LIMIT,
    REFERENCE,
    Canvas,
    Curve,
    Mark,
    Style,
    annotate,
    axis_label,
    controller_styles,
    draw_curves,
    envelope,
    figure_order,
    fmt_time,
    merged_events,
    off_scale_lines,
    resolution,
    robust_limits,
    save_figure,
    time_limits,
    transient_windows,
)
from .style import EVENT as EVENT_LINE

Trajectories = dict[str, Trajectory]
MAX_PANELS = 12
# The start-up transient left out of the scales: the high-gain laws' first
# milliseconds, and an initial-condition error dying out (a fraction of the horizon).
STARTUP = 0.03
# The running average (1/t) int |u| keeps its start-up peak for long (it decays as 1/t).
EFFORT_STARTUP = 0.2
COMMANDED = {"lw": 0.75, "ls": (0, (1.5, 1.2)), "alpha": 0.6}
DIVERGENCE_LINE = {"ls": (0, (1.0, 1.5)), "lw": 1.0, "zorder": 16}
# Below this fraction of the sliding band a sliding variable is drawn at the floor.
SLIDING_FLOOR = 1e-4


def horizon(trajectories: Trajectories) -> float:
    return max(float(tr.t[-1]) for tr in trajectories.values() if tr.t.size)


def state_panels(spec: ScenarioSpec) -> list[int]:
    """Every state for up to 12; otherwise the tracked ones and those with a reference."""
    n = spec.plant.n
    if n <= MAX_PANELS:
        return list(range(n))
    chosen = list(spec.tracked)
    for i, sig in enumerate(spec.references):
        if not sig.is_zero and i not in chosen:
            chosen.append(i)
    return sorted(chosen[:MAX_PANELS]) or list(range(MAX_PANELS))


def unbounded(tr: Trajectory) -> bool:
    """The run diverged: its states must not set an axis. A run stopped at the edge of a
    nonlinear plant's data range stays inside the tables, so it does set the scale."""
    return tr.diverged and tr.divergence_reason is None


def deviation(spec: ScenarioSpec, name: str) -> str:
    """A state's or input's name as drawn: on a nonlinear plant the signals are
    deviations from the trim, written ``Δname``."""
    return f"Δ{name}" if spec.nonlinear is not None else name


def _title(spec: ScenarioSpec, what: str) -> str:
    trim = "deviations from trim; " if spec.nonlinear is not None else ""
    return f"{spec.name}: {trim}{what}"


def stop_text(tr: Trajectory) -> str | None:
    """How a controller's run ended early, as the console says it ("diverged at t =
    15.9 s", "left the data range at t = 0 s"); None for a complete run."""
    if not tr.diverged or tr.divergence_time is None:
        return None
    if tr.divergence_reason:
        return str(tr.divergence_reason).split(":", 1)[0]
    return f"diverged at t = {fmt_time(tr.divergence_time)} s"


def _legend_entries(trajectories: Trajectories, styles: dict[str, Style]
                    ) -> list[tuple[str, dict[str, object]]]:
    out = []
    for name, tr in trajectories.items():
        stop = stop_text(tr)
        out.append((f"{name} ({stop})" if stop else name, styles[name].handle()))
    return out


def _events(trajectories: Trajectories) -> list[tuple[float, str]]:
    return merged_events(tr.events for tr in trajectories.values())


def _marks(trajectories: Trajectories, styles: dict[str, Style]) -> list[Mark]:
    """The run's events (grey) and each controller's divergence or stop (its colour)."""
    marks = [Mark(t, label, {k: v for k, v in EVENT_LINE.items()})
             for t, label in _events(trajectories)]
    for name, tr in trajectories.items():
        if tr.diverged and tr.divergence_time is not None:
            what = "stopped" if tr.divergence_reason else "diverged"
            marks.append(Mark(float(tr.divergence_time), f"{name} {what}",
                              {"color": styles[name].colour, **DIVERGENCE_LINE}))
    return marks


@dataclass
class Panel:
    """What one panel shows, before the figure's rules place it."""

    curves: list[Curve]
    ylabel: str
    unit: str
    anchors: list[Array] = field(default_factory=list)
    extra: Callable[[object], None] | None = None  # drawn after the curves (reference, limits)
    log: bool = False
    floor: float | None = None
    below: bool = True
    pad: float = 0.08
    title: str | None = None
    # Anchors kept inside only when the curves come near them (position limits): else
    # they are named in the note ``(label, values)``.
    far: tuple[str, Array] | None = None


def _curve(name: str, tr: Trajectory, y: Array, style: Style, **kw: object) -> Curve:
    return Curve(name, tr.t, y, style.line(), diverged=unbounded(tr), owner=name,
                 marker=style, ends_early=tr.diverged, **kw)  # type: ignore[arg-type]


def draw_panels(axes: list, panels: list[Panel], trajectories: Trajectories,
                styles: dict[str, Style], *, startup: float = STARTUP,
                events: bool = True) -> None:
    """Every panel of a figure under the same rules: one draw order, scales from the
    curves that stay bounded outside the transients (the start-up, ``startup`` of the
    run, and the time after each event), the off-scale note and the marks (events,
    divergences) inside the axes, their labels in the first panel."""
    t_end = horizon(trajectories)
    marks = _marks(trajectories, styles) if events else []
    windows = transient_windows(t_end, _events(trajectories), startup=startup)
    x_limits = time_limits(t_end)
    scales = [_limits(p, windows) for p in panels]
    for p, limits in zip(panels, scales, strict=True):
        for c in p.curves:
            if c.diverged:
                _cut_where_it_leaves(c, limits)
    order = figure_order(c for p in panels for c in p.curves)
    for k, (ax, p, limits) in enumerate(zip(axes, panels, scales, strict=True)):
        if p.log:
            ax.set_yscale("log")
        draw_curves(ax, p.curves, order, t_range=(0.0, t_end))
        if p.extra is not None:
            p.extra(ax)
        def notes(lim: tuple[float, float], p: Panel = p) -> list[str]:
            lines = off_scale_lines(p.curves, lim, p.unit, below=p.below,
                                    transients=windows)
            if p.far is not None and (np.min(p.far[1]) < lim[0] or np.max(p.far[1]) > lim[1]):
                shown = "" if p.unit in ("", "1") else f" {p.unit}"
                far = f"{p.far[0]} {' and '.join(f'{v:.3g}' for v in p.far[1])}{shown}"
                lines = [*(lines or ["off scale:"]), far]
            return lines

        annotate(ax, limits=limits, log=p.log, notes=notes(limits), marks=marks,
                 labels=k == 0, x_limits=x_limits, refine=notes)
        ax.set_ylabel(p.ylabel, fontsize=LABEL_FONT)
        if p.title:
            ax.set_title(p.title, fontsize=LABEL_FONT, loc="left", pad=2, fontweight="bold")


def _cut_where_it_leaves(c: Curve, limits: tuple[float, float]) -> None:
    """A diverged curve is drawn up to where it first leaves the axes by more than their
    height: past that it only swings or grows off scale, and a diverging oscillation
    drawn on would cover the panel as a solid slab (the legend and the dotted line say
    when it diverged)."""
    lo, hi = limits
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    far = np.flatnonzero(~(np.abs(c.y - mid) <= 3.0 * half))  # (NaN counts as far)
    if far.size and far[0] + 1 < c.y.size:
        c.t, c.y = c.t[:far[0] + 1], c.y[:far[0] + 1]


def _limits(p: Panel, windows: list[tuple[float, float]]) -> tuple[float, float]:
    """A panel's data limits; its ``far`` anchors count when the curves reach a fifth of
    their span (a position limit 100 times beyond every input would flatten them)."""
    limits = robust_limits(p.curves, p.anchors, transients=windows, pad=p.pad,
                           floor=p.floor, log=p.log)
    if p.far is None:
        return limits
    span = float(np.ptp(p.far[1]))
    if limits[1] - limits[0] >= 0.2 * span or span == 0:
        p.anchors = [*p.anchors, p.far[1]]
        limits = robust_limits(p.curves, p.anchors, transients=windows, pad=p.pad,
                               floor=p.floor, log=p.log)
        p.far = None
    return limits


def state_figure(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas,
                 styles: dict[str, Style], *, error: bool) -> Figure:
    """Each state against its reference (``error``: the tracking error ``y - x_d``)."""
    plant = spec.plant
    indices = state_panels(spec)
    entries = _legend_entries(trajectories, styles)
    if not error:
        entries.append(("reference", {k: v for k, v in REFERENCE.items() if k != "zorder"}))
    what = "tracking error y - x_d" if error else "tracking (reference: black, short dashes)"
    fig, axes = canvas.panels(len(indices), title=_title(spec, what), legend=entries)
    longest = max(trajectories.values(), key=lambda tr: tr.t.size)
    panels = []
    for i in indices:
        curves = [_curve(name, tr, tr.error[:, i] if error else tr.y[:, i], styles[name])
                  for name, tr in trajectories.items()]
        extra = None
        if not error:
            def extra(ax: object, i: int = i) -> None:
                ax.plot(*envelope(longest.t, longest.x_ref[:, i]), **REFERENCE)  # type: ignore[attr-defined]
        name = deviation(spec, plant.state_names[i]) + (" error" if error else "")
        panels.append(Panel(curves, axis_label(name, plant.state_units[i]),
                            plant.state_units[i],
                            anchors=[] if error else [longest.x_ref[:, i]], extra=extra,
                            title=(f"{plant.state_names[i]}: tracked" if i in spec.tracked
                                   else None)))
    draw_panels(axes, panels, trajectories, styles)
    return fig


def running_effort(t: Array, u: Array) -> Array:
    """``(1/t) int_0^t |u| dt`` (trapezoidal); its end value is eq. 123's term."""
    a = np.abs(u)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(t > 0, cum / np.where(t > 0, t, 1.0), a)


def _differs(a: Array, b: Array) -> bool:
    scale = max(float(np.max(np.abs(a), initial=0.0)), 1e-300)
    return bool(np.max(np.abs(a - b), initial=0.0) > 1e-9 * scale)


def input_figure(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas,
                 styles: dict[str, Style]) -> Figure:
    """Allocation view: applied inputs (the controllers' styles), the command where it
    differs (thin dotted), position limits. A command beyond a limit does not set the
    scale: the limits and what the plant receives do; limits far beyond every input
    (the inputs span less than a fifth of them) are named in the note instead."""
    plant = spec.plant
    entries = _legend_entries(trajectories, styles)
    any_cmd = any(_differs(tr.u_cmd, tr.u_applied) for tr in trajectories.values())
    if any_cmd:
        entries.append(("commanded (thin dotted)", {"color": "0.3", **COMMANDED}))
    limited = any(a.limited for a in spec.actuators)
    if limited:
        entries.append(("position limit", {k: v for k, v in LIMIT.items() if k != "zorder"}))
    fig, axes = canvas.panels(plant.m, title=_title(spec, "control inputs (applied; "
                              "commanded where it differs)"), legend=entries)
    panels = []
    for j in range(plant.m):
        act = spec.actuators[j]
        bounds = [v for v in (act.lower, act.upper) if math.isfinite(v)]
        curves = []
        for name, tr in trajectories.items():
            curves.append(_curve(name, tr, tr.u_applied[:, j], styles[name]))
            if _differs(tr.u_cmd[:, j], tr.u_applied[:, j]):
                curves.append(Curve(f"{name} command", tr.t, tr.u_cmd[:, j],
                                    {"color": styles[name].colour, **COMMANDED},
                                    diverged=unbounded(tr), scale=not bounds, owner=name))

        def extra(ax: object, bounds: list[float] = bounds) -> None:
            for b in bounds:
                ax.axhline(b, **LIMIT)  # type: ignore[attr-defined]

        unit = plant.input_units[j]
        panels.append(Panel(curves, axis_label(deviation(spec, plant.input_names[j]), unit),
                            unit, extra=extra,
                            far=("position limits", np.array(bounds)) if bounds else None))
    draw_panels(axes, panels, trajectories, styles)
    return fig


def effort_figure(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas,
                  styles: dict[str, Style]) -> Figure:
    """Running average of ``|u_cmd|`` per input; the scale is set after the first fifth
    of the run, where the start-up peak of the average has decayed."""
    plant = spec.plant
    entries = _legend_entries(trajectories, styles)
    fig, axes = canvas.panels(plant.m, title=_title(spec, "control effort, running "
                              "average (1/t) ∫|u_cmd| dt (end value: eq. 123)"),
                              legend=entries)
    panels = []
    for j in range(plant.m):
        curves = [_curve(name, tr, running_effort(tr.t, tr.u_cmd[:, j]), styles[name])
                  for name, tr in trajectories.items()]
        unit = plant.input_units[j]
        panels.append(Panel(curves, axis_label(f"avg |{deviation(spec, plant.input_names[j])}|",
                                               unit), unit, anchors=[np.zeros(1)]))
    draw_panels(axes, panels, trajectories, styles, startup=EFFORT_STARTUP)
    for ax in axes:  # an average of magnitudes: nothing below zero to show
        lo, hi = ax.get_ylim()
        if lo < 0 <= hi:
            ax.set_ylim(max(lo, -0.02 * (hi - lo)), hi)
    return fig


def sliding_figure(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas,
                   styles: dict[str, Style]) -> Figure | None:
    """The largest component of each law's sliding variable in multiples of the sliding
    band, ``max_i |s_i| / band``, on a log axis. The laws' sliding variables have
    different units (a state's for the pseudo-inverse law, mixed for the squaring laws),
    and the band is the threshold set for every component in its own unit, so this is
    the one dimensionless quantity they share: a law has reached the band when its
    curve stays below 1 (the ``reaching_time`` metric)."""
    with_s = {k: tr for k, tr in trajectories.items() if tr.s is not None and tr.s.size}
    if not with_s:
        return None
    band = spec.metrics.sliding_band
    entries = _legend_entries(with_s, styles)
    entries.append((f"sliding band: |s_i| <= {band:g} (1 on this axis)",
                    {"color": BAND_COLOUR, "lw": 6.0}))
    fig, (ax,) = canvas.panels(1, title=f"{spec.name}: sliding variables, largest "
                               "component over the sliding band (log scale)",
                               legend=entries, row_height=2.6)
    curves = []
    for name, tr in with_s.items():
        assert tr.s is not None
        mag = np.max(np.abs(tr.s), axis=1) / band
        curves.append(_curve(name, tr, np.maximum(mag, SLIDING_FLOOR * 0.1), styles[name]))

    def extra(ax: object) -> None:
        ax.axhspan(SLIDING_FLOOR * 1e-3, 1.0, color=BAND_COLOUR, alpha=0.5, zorder=1, lw=0)  # type: ignore[attr-defined]

    panel = Panel(curves, axis_label("max_i |s_i| / sliding band", "1"), "1",
                  anchors=[np.array([1.0])], extra=extra, log=True, floor=SLIDING_FLOOR,
                  below=False, pad=0.05)
    draw_panels([ax], [panel], with_s, styles)
    return fig


def disturbance_figure(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas,
                       styles: dict[str, Style]) -> Figure | None:
    """The disturbance signals (the same realisation for every controller)."""
    longest = max(trajectories.values(), key=lambda tr: tr.t.size)
    if not longest.channels:
        return None
    units = dict(zip(longest.channel_names, longest.channel_units, strict=False))
    units.setdefault("alpha_g", "rad")
    names = list(longest.channels)
    fig, axes = canvas.panels(len(names), title=f"{spec.name}: disturbances")
    t_end = horizon(trajectories)
    marks = [Mark(t, label, dict(EVENT_LINE)) for t, label in _events(trajectories)]
    for p, (ax, name) in enumerate(zip(axes, names, strict=True)):
        curve = Curve(name, longest.t, longest.channels[name], {"color": "0.35", "lw": 0.8})
        limits = robust_limits([curve], [], t_skip=0.0, pad=0.05)
        draw_curves(ax, [curve])
        annotate(ax, limits=limits, marks=marks, labels=p == 0, x_limits=time_limits(t_end))
        ax.set_ylabel(axis_label(name, units.get(name, "")), fontsize=LABEL_FONT)
    return fig


FigureFn = Callable[[ScenarioSpec, Trajectories, Canvas, dict[str, Style]], Figure | None]
FIGURES: tuple[tuple[str, FigureFn], ...] = (
    ("tracking", lambda s, t, c, st: state_figure(s, t, c, st, error=False)),
    ("tracking_error", lambda s, t, c, st: state_figure(s, t, c, st, error=True)),
    ("control_effort", effort_figure),
    ("inputs", input_figure),
    ("sliding", sliding_figure),
    ("disturbances", disturbance_figure),
)


FIGURE_NAMES = tuple(stem for stem, _ in FIGURES)


def figures(spec: ScenarioSpec, trajectories: Trajectories,
            which: tuple[str, ...] | list[str] | None = None) -> dict[str, Figure]:
    """The run's figures (those of :func:`write_plots`, by file stem) as matplotlib
    Figures, not saved; each has its own canvas, so the caller owns them."""
    styles = controller_styles(trajectories)
    out: dict[str, Figure] = {}
    for stem, make in FIGURES:
        if which is not None and stem not in which:
            continue
        canvas = Canvas(("png",))
        fig = make(spec, trajectories, canvas, styles)
        if fig is not None:
            canvas.finish()
            out[stem] = fig
    return out


def run_figures(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas
                ) -> Iterator[tuple[str, Figure]]:
    """Build the run's figures one at a time (a recycled figure is valid until the
    next one is built)."""
    styles = controller_styles(trajectories)
    for stem, make in FIGURES:
        fig = make(spec, trajectories, canvas, styles)
        if fig is not None:
            yield stem, fig


_CANVASES: dict[tuple[tuple[str, ...], float], Canvas] = {}
# What the forked child draws: about half the work, in both processes' warm state
# (after warm_up; CPU per figure for cart-3: the two state figures 0.18 s each, the
# inputs and the effort 0.07 s, the sliding variables 0.05 s; for a gust scenario the
# state figures 0.10 s and the disturbances 0.06 s).
_FORKED = ("tracking", "inputs", "disturbances")


@contextlib.contextmanager
def _without_collection() -> Iterator[None]:
    """No cyclic garbage collection while a run's figures are drawn: matplotlib makes
    tens of thousands of small objects a figure, and the collections they set off
    scanned the whole heap (0.05-0.1 s of CPU for a run's figures,
    ``benchmarks/bench_plots.py``). What they leave is collected afterwards, as usual."""
    import gc

    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _render(spec: ScenarioSpec, trajectories: Trajectories, canvas: Canvas, folder: Path,
            stems: tuple[str, ...]) -> list[str]:
    styles = controller_styles(trajectories)
    files: list[str] = []
    with _without_collection():
        for stem, make in FIGURES:
            if stem in stems:
                fig = make(spec, trajectories, canvas, styles)
                if fig is not None:
                    files += canvas.save(fig, folder, stem)
    return files


class Forked:
    """Figures being drawn by a forked child; :meth:`join` waits for it and draws here
    whatever it did not write."""

    def __init__(self, pid: int, spec: ScenarioSpec, trajectories: Trajectories,
                 folder: Path, canvas: Canvas) -> None:
        self.pid, self.spec, self.trajectories = pid, spec, trajectories
        self.folder, self.canvas = folder, canvas
        self.stems = _FORKED

    def cancel(self) -> None:
        """Stop the child (the run failed before its figures were needed)."""
        import os
        import signal

        with contextlib.suppress(OSError):
            os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)

    def join(self) -> list[str]:
        import os

        _, status = os.waitpid(self.pid, 0)
        if status != 0:  # it exits 0 only once every figure it had is written
            return _render(self.spec, self.trajectories, self.canvas, self.folder,
                           self.stems)
        # (a figure a run does not have, such as the disturbances of a run without
        # any, is no file)
        return [f"{stem}.{fmt}" for stem in self.stems for fmt in self.canvas.formats
                if (self.folder / f"{stem}.{fmt}").is_file()]


def warm_up(formats: tuple[str, ...], panels: int = 8) -> None:
    """Draw and encode a throw-away figure of ``panels`` panels on this process's canvas
    for ``formats``: the Axes (recycled by every later figure), the fonts, the text
    and path caches and the encoder are then ready (:mod:`smcsq.plots.painter` does it
    while the command is still simulating; it halves the first figure's cost)."""
    import io

    canvas = _canvas(formats)
    fig, axes = canvas.panels(panels, title="warm-up", legend=[("warm-up", REFERENCE)])
    for ax in axes:
        ax.plot([0.0, 1.0], [0.0, 1.0], **REFERENCE)
        ax.set_ylabel("warm-up [1]", fontsize=LABEL_FONT)
    canvas.finish()
    for fmt in canvas.formats:
        save_figure(fig, io.BytesIO(), fmt)  # type: ignore[arg-type]


def _canvas(formats: tuple[str, ...]) -> Canvas:
    key = (formats, resolution())
    canvas = _CANVASES.get(key)
    if canvas is None:
        canvas = _CANVASES[key] = Canvas(formats, dpi=key[1])
    return canvas


def start_forked(spec: ScenarioSpec, trajectories: Trajectories, folder: Path,
                 formats: tuple[str, ...] = ("png",)) -> Forked | None:
    """Fork a child that draws the two state figures (about as much work as all the
    others) into ``folder``, so that this process can write the time series and the
    other figures meanwhile; ``None`` where forking is not possible or wanted
    (``SMCSQ_PLOT_PROCESSES=1``, one core, a multi-threaded process)."""
    import os

    if not can_fork():
        return None
    canvas = _canvas(formats)
    pid = os.fork()
    if pid == 0:  # child: draw, then leave without running any of the parent's cleanup
        code = 1
        try:
            _render(spec, trajectories, canvas, folder, _FORKED)
            code = 0
        finally:
            os._exit(code)
    return Forked(pid, spec, trajectories, folder, canvas)


def write_plots(spec: ScenarioSpec, trajectories: Trajectories, folder: Path,
                formats: tuple[str, ...] = ("png",), *, parallel: bool = False,
                forked: Forked | None = None) -> list[str]:
    """Write every figure of a run into ``folder`` in each format; return the names
    (in a fixed order). The canvas is kept for the process, so a sweep's points
    recycle its Axes too.

    ``forked`` (from :func:`start_forked`) draws the state figures; ``parallel`` starts
    one here. If the child fails, its figures are drawn in this process.
    """
    canvas = _canvas(formats)
    all_stems = tuple(stem for stem, _ in FIGURES)
    if forked is None and parallel:
        forked = start_forked(spec, trajectories, folder, formats)
    if forked is None:
        return _render(spec, trajectories, canvas, folder, all_stems)
    try:
        mine = _render(spec, trajectories, canvas, folder,
                       tuple(s for s in all_stems if s not in forked.stems))
    finally:
        theirs = forked.join()
    done = set(mine) | set(theirs)
    return [f"{stem}.{fmt}" for stem in all_stems for fmt in canvas.formats
            if f"{stem}.{fmt}" in done]
