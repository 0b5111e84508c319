"""The rules every smcsq figure follows, in one place.

* **Styles.** One colour, line style and marker per controller, derived from its name
  (:func:`controller_styles`), from one colour-blind-safe palette (Okabe and Ito's,
  without its black and yellow: :data:`PALETTE`). A law's own name has the law's colour,
  line style and marker; any other name a colour, line style and marker of its own. No
  law is drawn in black or with the reference's dash pattern, so the reference
  (:data:`REFERENCE`: black, its own dashes, no marker) never looks like a law.
* **Units.** Every axis names its quantity and unit (:func:`axis_label`).
* **Scales.** A curve that diverges, drifts or chatters never sets the scale of the
  curves that stay bounded (:func:`robust_limits`): limits come from those curves
  outside the transients (the start-up, and the time just after each event) and from
  the anchors (reference, actuator limits); whatever leaves the axes is named in a note
  inside them, with its farthest value and its time.
* **Annotations.** Notes and event labels sit in bands reserved for them inside the
  axes (the y-range is extended to make room, :func:`annotate`): the off-scale note at
  the top, the labels of events and divergences at the bottom in rows, each beside its
  line, so that no label covers a curve that is on scale, another label or a spine. The
  time axis runs a little past both ends of the run, so that a line at t = 0 is not
  hidden by the spine.
* **Legend.** One legend per figure, between the title and the panels
  (:func:`figure_legend`), in every figure of a run, a Monte Carlo, a sweep, a tuning
  study and a comparison.
* **Drawing order.** The same for every panel of a figure (:func:`figure_order`):
  chattering traces first, then solid lines, then patterned ones (which let a solid
  line they cover show through their gaps), the markers above every line, the reference
  above everything.
* **Resolution.** PNGs at :data:`DPI` (200) dots per inch unless ``SMCSQ_DPI`` (set by
  the commands' ``--dpi``) says otherwise (:func:`resolution`).

Only this package imports matplotlib (Agg, without pyplot: figures are made and
encoded directly, which is what keeps a run's plots cheap).
"""

from __future__ import annotations

import math
import os
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.ticker import NullLocator

from ..base.spec import Array
from .agg import Canvas as AggCanvas

# Deterministic vector output: no dates in PDF/SVG, fixed SVG ids.
matplotlib.rcParams["svg.hashsalt"] = "smcsq"
matplotlib.rcParams["svg.fonttype"] = "none"
matplotlib.rcParams["pdf.compression"] = 6
matplotlib.rcParams["axes.unicode_minus"] = False
matplotlib.rcParams["path.simplify_threshold"] = 0.5
matplotlib.rcParams["text.hinting"] = "none"
matplotlib.rcParams["hatch.linewidth"] = 0.6

FORMATS = ("png", "pdf", "svg")
#: Dots per inch of a PNG: a 7.6 in wide figure is 1520 pixels, fine enough for print.
DPI = 200
DPI_RANGE = (50, 1200)
FONT = 7.5
LABEL_FONT = 8.0
TITLE_FONT = 9.5
NOTE_FONT = 6.5

#: Okabe & Ito's colour-blind-safe palette without black (the reference's colour) and
#: yellow (too light for a thin line on white). tests/test_plots.py checks that every
#: pair stays apart under simulated protanopia and deuteranopia.
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9")
#: Line styles of the laws: solid, dashed, dash-dot, long dashes, dash-dot-dot, dots.
DASHES: tuple[object, ...] = ("-", (0, (5.0, 2.0)), (0, (6.0, 1.6, 1.3, 1.6)),
                              (0, (10.0, 2.5)), (0, (5.0, 1.5, 1.2, 1.5, 1.2, 1.5)),
                              (0, (1.2, 1.4)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h", "p", "*")
#: The bare laws' styles: each its own colour, line style and marker.
LAW_STYLES = {"pseudo_inverse": (PALETTE[0], DASHES[0], "o"),
              "squaring": (PALETTE[1], DASHES[1], "s"),
              "squaring_exact": (PALETTE[2], DASHES[2], "^"),
              "lqr": (PALETTE[3], DASHES[3], "D")}
LAW_COLOURS = {law: s[0] for law, s in LAW_STYLES.items()}
#: The reference: black, a dash pattern no law uses, no marker, above everything.
REFERENCE_DASH = (0, (2.2, 1.1))
REFERENCE = {"color": "black", "ls": REFERENCE_DASH, "lw": 1.2, "zorder": 20}
LIMIT = {"color": "0.2", "ls": (0, (7.0, 2.0, 1.0, 2.0)), "lw": 0.9, "zorder": 15}
BAND_COLOUR = "#bbbbbb"
EVENT = {"color": "0.3", "ls": (0, (3.0, 1.0, 1.0, 1.0)), "lw": 0.9, "zorder": 16}
NOTE_BOX = {"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.6", "alpha": 0.92,
            "lw": 0.5}
LABEL_BOX = {"boxstyle": "square,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}
MARKER_SIZE = 3.6
MARKS_PER_CURVE = 6
_MAX_NOTES = 3
# The time axis runs this fraction of the run past each end (a line at t = 0 or at the
# end stays visible beside the spine).
TIME_PAD = 0.012
# A transient (the start-up, or the time after an event) is this fraction of the run.
TRANSIENT = 0.03


def resolution() -> float:
    """Dots per inch of the PNGs: ``SMCSQ_DPI`` (the commands' ``--dpi``), else
    :data:`DPI`."""
    text = os.environ.get("SMCSQ_DPI", "").strip()
    if not text:
        return float(DPI)
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"SMCSQ_DPI must be a number of dots per inch, got {text!r}") from None
    if not DPI_RANGE[0] <= value <= DPI_RANGE[1]:
        raise ValueError(f"SMCSQ_DPI must lie in {DPI_RANGE[0]}..{DPI_RANGE[1]}, got {text}")
    return value


@dataclass(frozen=True)
class Style:
    """How one controller is drawn."""

    colour: str
    dash: object = "-"
    marker: str = "o"

    def line(self, lw: float = 1.1) -> dict[str, object]:
        """The line's keywords (no marker: markers are drawn sparsely, see
        :func:`draw_curves`)."""
        return {"color": self.colour, "ls": self.dash, "lw": lw}

    def handle(self, lw: float = 1.4) -> dict[str, object]:
        """A legend entry's keywords: the line with its marker."""
        return {**self.line(lw), **marker_style(self)}


def marker_style(style: Style) -> dict[str, object]:
    return {"marker": style.marker, "markersize": MARKER_SIZE, "markerfacecolor": style.colour,
            "markeredgecolor": "white", "markeredgewidth": 0.4}


def law_family(name: str) -> str | None:
    """The law a controller name belongs to: the longest law name it equals or starts
    with followed by ``_`` (``squaring_exact_sat`` -> ``squaring_exact``)."""
    best = None
    for law in LAW_STYLES:
        if (name == law or name.startswith(law + "_")) and (best is None or len(law) > len(best)):
            best = law
    return best


def controller_styles(names: Iterable[str]) -> dict[str, Style]:
    """One (colour, line style, marker) per controller, from each name.

    A bare law name has its law's style (:data:`LAW_STYLES`). Any other name (a variant
    such as ``squaring_sat``, or a name of the user's) gets, from a CRC-32 of the name,
    a colour not yet taken in the set while there is one, a line style other than its
    law's, and a marker not yet taken: so a name is drawn alike in every scenario, and
    two names of one set never share colour and line style (nor, for up to
    ``len(MARKERS)`` names, a marker). Ties are broken in the order given.
    """
    out: dict[str, Style] = {}
    names = list(dict.fromkeys(names))
    used_pairs: set[tuple[str, str]] = set()
    used_colours: set[str] = set()
    used_markers: set[str] = set()
    for name in names:  # bare law names first: they own their styles
        if name in LAW_STYLES:
            colour, dash, marker = LAW_STYLES[name]
            out[name] = Style(colour, dash, marker)
            used_pairs.add((colour, str(dash)))
            used_colours.add(colour)
            used_markers.add(marker)
    for name in names:
        if name in out:
            continue
        h = zlib.crc32(name.encode("utf-8"))
        family = law_family(name)
        start = h % len(PALETTE)
        colours = [*PALETTE[start:], *PALETTE[:start]]
        d0 = (h >> 8) % len(DASHES)
        dashes = [DASHES[(d0 + k) % len(DASHES)] for k in range(len(DASHES))]
        if family is not None:  # a variant: never its law's own line style
            own = LAW_STYLES[family][1]
            dashes = [d for d in dashes if d != own] + [own]
        choice = None
        for free_colour_only in (True, False):
            for dash in dashes:
                for colour in colours:
                    if (colour, str(dash)) in used_pairs:
                        continue
                    if free_colour_only and colour in used_colours:
                        continue
                    choice = (colour, dash)
                    break
                if choice:
                    break
            if choice:
                break
        colour, dash = choice or (colours[0], dashes[0])
        m0 = (h >> 16) % len(MARKERS)
        markers = [MARKERS[(m0 + k) % len(MARKERS)] for k in range(len(MARKERS))]
        marker = next((m for m in markers if m not in used_markers), markers[0])
        used_pairs.add((colour, str(dash)))
        used_colours.add(colour)
        used_markers.add(marker)
        out[name] = Style(colour, dash, marker)
    return {name: out[name] for name in names}


def axis_label(quantity: str, unit: str | None) -> str:
    """``quantity [unit]``; a dimensionless quantity is written ``[1]``."""
    return f"{quantity} [{unit or '1'}]"


def fmt_time(t: float) -> str:
    """A time in the figures' notes and legends (three significant digits)."""
    return f"{t:.3g}"


def envelope(t: Array, y: Array, buckets: int = 1000) -> tuple[Array, Array]:
    """Decimate a long trace to each bucket's minimum and maximum, in time order: the
    drawing keeps every peak and a chattering trace's full band at a fraction of the
    points (matplotlib would draw the same pixels from all of them)."""
    n = t.size
    if n <= 3 * buckets:
        return t, y
    k = n // buckets
    m = k * buckets
    yy = y[:m].reshape(buckets, k)
    tt = t[:m].reshape(buckets, k)
    lo = np.argmin(yy, axis=1)
    hi = np.argmax(yy, axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(buckets)
    ts = np.column_stack([tt[rows, first], tt[rows, second]]).ravel()
    ys = np.column_stack([yy[rows, first], yy[rows, second]]).ravel()
    return np.concatenate([t[:1], ts, t[m:]]), np.concatenate([y[:1], ys, y[m:]])


@dataclass
class Curve:
    """One trace of a panel: what is drawn and whether it may set the scale.

    ``owner`` is the controller it belongs to (its draw order); ``marker`` the style
    whose marker is drawn along it (None: a line only, such as a command)."""

    name: str
    t: Array
    y: Array
    style: dict[str, object]
    diverged: bool = False
    scale: bool = True  # False: never sets the limits (e.g. a command beyond a limit)
    label: str | None = None
    zorder: float = 3.0
    owner: str | None = None
    marker: Style | None = None
    ends_early: bool = False  # stopped before the horizon: its last sample is marked
    drift: bool = field(default=False, init=False)  # left out of the scale for drifting
    chatter: bool = field(default=False, init=False)  # left out for chattering
    # Chatters (band_share above CHATTER_SHARE) outside the transients (set by
    # robust_limits; None: not known, judged on the whole curve).
    chattering: bool | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        # Everything downstream (scales, notes, drawing) works on the min/max envelope:
        # it keeps every extreme, so peaks and their times are exact.
        self.t, self.y = envelope(np.asarray(self.t, dtype=float),
                                  np.asarray(self.y, dtype=float))
        if self.owner is None:
            self.owner = self.name

    def settled(self, transients: Sequence[tuple[float, float]]) -> Array:
        """The samples outside every transient window (none for a curve that ended
        inside the start-up: a run stopped at once does not set a scale)."""
        if not transients or not self.t.size:
            return self.y
        keep = np.ones(self.t.size, dtype=bool)
        for a, b in transients:
            keep &= ~((self.t >= a) & (self.t < b))
        return self.y[keep]

    def after(self, t_skip: float) -> Array:
        return self.settled([(-math.inf, t_skip)] if t_skip > 0 else [])


def transient_windows(t_end: float, events: Sequence[tuple[float, str]] = (), *,
                      startup: float = TRANSIENT) -> list[tuple[float, float]]:
    """The start-up (the first ``startup`` of the run) and the same time after each
    event: their samples do not set the scales (a failure's transient is not what the
    run settles to)."""
    out = [(-math.inf, startup * t_end)] if startup > 0 else []
    span = TRANSIENT * t_end
    out += [(float(t), float(t) + span) for t, _ in events if t > 0]
    return out


def drifting(t: Array, y: Array, t_skip: float) -> bool:
    """A trace that walks away or grows: the mean of its last quarter (after the
    start-up transient) differs from its first quarter's by more than 40 % of its range,
    or its last quarter swings over four times as wide as its first."""
    y = y[t >= t_skip] if t.size and t[-1] > t_skip else y
    y = y[np.isfinite(y)]
    if y.size < 40:
        return False
    span = float(np.ptp(y))
    if span <= 0.0:
        return False
    q = y.size // 4
    first, last = y[:q], y[-q:]
    walk = abs(float(np.mean(last) - np.mean(first))) / span
    growth = float(np.ptp(last)) / max(float(np.ptp(first)), 1e-300)
    return walk > 0.4 or growth > 4.0


def band_share(y: Array, buckets: int = 150) -> float:
    """How much of its range a trace covers within a short time: the median, over
    ``buckets`` stretches of the trace, of each stretch's range, over the whole range.
    A switching law's band fills its range at every instant (near 1); a smooth trace,
    noisy or not (a gust), moves through it slowly (near 0)."""
    y = y[np.isfinite(y)]
    span = _span(y)
    if y.size < 4 * buckets or span <= 0:
        return 0.0
    cuts = np.linspace(0, y.size, buckets + 1).astype(int)[:-1]
    local = np.maximum.reduceat(y, cuts) - np.minimum.reduceat(y, cuts)
    return float(np.median(local)) / span


#: A trace whose short stretches cover more than this share of its range chatters.
CHATTER_SHARE = 0.45
# A chattering trace this much wider than the widest smooth one does not set the scale.
CHATTER_WIDER = 2.0


#: A range below this share of the widest curve's is no scale: on axes that show the
#: widest such a curve is a flat line (1e-6 of a 2,000-pixel axis is 0.002 pixels).
NEGLIGIBLE = 1e-6


def _span(values: Array) -> float:
    v = values[np.isfinite(values)]
    return float(np.ptp(v)) if v.size else 0.0


def robust_limits(curves: Sequence[Curve], anchors: Sequence[Array] = (), *,
                  t_skip: float = 0.0, transients: Sequence[tuple[float, float]] | None = None,
                  pad: float = 0.08, floor: float | None = None,
                  log: bool = False) -> tuple[float, float]:
    """Axis limits set by the curves that stay bounded, outside the transients, and the
    anchors.

    ``transients`` (default: the time before ``t_skip``) are windows whose samples do
    not set the scale. A curve does not set the scale when it diverged, when ``scale``
    is off, when it drifts (:func:`drifting`) and its range exceeds five times the widest
    range of the other curves and of the anchors (when every curve drifts: than the
    narrowest one's range), or when it chatters (its short
    stretches cover most of its range, :func:`band_share`) and its range exceeds twice
    that. Within
    the remaining samples an isolated spike (the 0.1 %/99.9 % quantile range is less
    than a quarter of the full range) is left outside too. ``floor`` bounds the lower
    limit from below; ``log`` pads by factors instead of fractions. Each curve's
    ``drift``, ``chatter`` and ``chattering`` are set.
    """
    windows = list(transients) if transients is not None else (
        [(-math.inf, t_skip)] if t_skip > 0 else [])
    first_end = min((b for a, b in windows if a == -math.inf), default=0.0)
    steady: list[float] = [_span(a) for a in anchors]
    flags = []
    for c in curves:
        settled = c.settled(windows)
        walks = not c.diverged and drifting(c.t, c.y, first_end)
        c.chattering = band_share(settled) > CHATTER_SHARE
        chats = not c.diverged and c.chattering
        flags.append((walks, chats, _span(settled)))
        if not c.diverged and c.scale and not walks and not chats:
            steady.append(_span(settled))
    # A curve that is zero to rounding (a law that applies no input: 1e-19 rad where the
    # others move by 1e-2) is no measure of the scale, or the others all leave it.
    biggest = max([*steady, *(span for _, _, span in flags)], default=0.0)
    widest = max((s for s in steady if s > NEGLIGIBLE * biggest), default=0.0)
    if widest <= 0:  # every curve walks (running averages): the narrowest is the measure
        walkers = [span for c, (walks, _, span) in zip(curves, flags, strict=True)
                   if walks and c.scale and not c.diverged and span > NEGLIGIBLE * biggest]
        widest = min(walkers, default=0.0)
    parts = [np.asarray(a, dtype=float).ravel() for a in anchors]
    for c, (walks, chats, span) in zip(curves, flags, strict=True):
        wide = c.scale and widest > 0 and span > 5.0 * widest
        c.drift = bool(walks and wide)
        c.chatter = bool(chats and c.scale and widest > 0 and span > CHATTER_WIDER * widest
                         and not c.drift)
        if c.diverged or not c.scale or c.drift or c.chatter:
            continue
        parts.append(c.settled(windows))
    vals = np.concatenate(parts) if parts else np.empty(0)
    vals = vals[np.isfinite(vals)]
    if log:
        vals = vals[vals > 0]
    if not vals.size:  # nothing behaves: show what there is, before it leaves
        every = [c.y[np.isfinite(c.y)] for c in curves]
        vals = np.concatenate(every) if every else np.empty(0)
        if log:
            vals = vals[vals > 0]
        if not vals.size:
            return (0.1, 10.0) if log else (-1.0, 1.0)
        vals = np.clip(vals, -1e6, 1e6)
    if log:
        vals = np.log10(vals)
    lo, hi = float(vals.min()), float(vals.max())
    if vals.size > 400:
        q_lo, q_hi = (float(v) for v in np.quantile(vals, [0.001, 0.999]))
        if hi - lo > 4.0 * max(q_hi - q_lo, 1e-300):
            lo, hi = q_lo, q_hi
    for a in anchors:  # anchors are always inside
        a = np.asarray(a, dtype=float)
        a = a[np.isfinite(a)]
        if log:
            a = np.log10(a[a > 0])
        if a.size:
            lo, hi = min(lo, float(a.min())), max(hi, float(a.max()))
    # The transients of the behaving curves are shown whole when that at most doubles
    # the range: only a peak that would flatten the rest is left out.
    reach = max(0.5 * (hi - lo), 1e-300)
    for c in curves:
        if c.diverged or not c.scale or c.drift or c.chatter or not c.t.size:
            continue
        inside = np.zeros(c.t.size, dtype=bool)
        for a, b in windows:
            inside |= (c.t >= a) & (c.t < b)
        head = c.y[inside & np.isfinite(c.y)]
        if log:
            head = np.log10(head[head > 0])
        if head.size and head.min() >= lo - reach and head.max() <= hi + reach:
            lo, hi = min(lo, float(head.min())), max(hi, float(head.max()))
    span = hi - lo
    if span <= 0:
        span = max(abs(hi) * 0.2, 1e-12) if not log else 1.0
    lo, hi = lo - pad * span, hi + pad * span
    if log:
        lo, hi = 10.0 ** lo, 10.0 ** hi
    if floor is not None:
        lo = max(lo, floor)
        hi = max(hi, lo * (10.0 if log else 1.0) + (0.0 if log else 1e-12))
    return lo, hi


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def off_scale_lines(curves: Sequence[Curve], limits: tuple[float, float], unit: str, *,
                    below: bool = True, transients: Sequence[tuple[float, float]] = ()
                    ) -> list[str]:
    """One line per curve that leaves the axes (diverged ones are named in the legend):
    why, its farthest value and when. ``below=False``: only excursions above the axes
    count (a log axis's floor)."""
    lo, hi = limits
    if not below:
        lo = -math.inf
    first_end = min((b for a, b in transients if a == -math.inf), default=0.0)
    lines: list = []
    for c in curves:
        if c.diverged:
            continue
        y = c.y
        finite = np.isfinite(y)
        outside = finite & ((y < lo) | (y > hi))
        if not outside.any():
            continue
        if (c.drift or c.chatter) and (outside & (c.t >= first_end)).any():
            outside &= c.t >= first_end  # what it drifts to, not its start-up peak
        with np.errstate(invalid="ignore"):
            beyond = np.where(outside, np.maximum(y - hi, lo - y), -np.inf)
        k = int(np.argmax(beyond))
        t = float(c.t[k])
        if t < first_end:  # (a drifting curve's excursions after it come first, above)
            why = "start-up peak"
        elif c.drift:
            why = "drifts to"
        elif c.chatter:
            why = "chatters, up to"
        elif any(a <= t < b for a, b in transients):
            why = "transient peak"
        else:
            why = "peak"
        shown = "" if unit in ("", "1") else f" {unit}"
        rank = ("drifts to", "chatters, up to", "peak", "transient peak",
                "start-up peak").index(why)
        lines.append((rank, f"{c.name}: {why} {_fmt(float(y[k]))}{shown} at t = "
                            f"{fmt_time(t)} s"))
    # What the run settles to first, start-up peaks last (the first to be cut).
    lines = [text for _, text in sorted(lines, key=lambda item: item[0])]
    if len(lines) > _MAX_NOTES:
        lines = [*lines[:_MAX_NOTES - 1], f"and {len(lines) - _MAX_NOTES + 1} more"]
    return ["off scale:", *lines] if lines else []


def figure_order(curves: Iterable[Curve]) -> dict[str, int]:
    """One drawing rank per controller for every panel of a figure: those that chatter
    or diverge in any panel first (so a switching law's band, or a diverging
    oscillation, never hides a smooth trace), then
    solid lines, then patterned ones (a solid line they coincide with shows through
    their gaps); ties in the order given."""
    chatter: dict[str, bool] = {}
    solid: dict[str, bool] = {}
    for c in curves:
        owner = str(c.owner)
        chatter[owner] = chatter.get(owner, False) or _chatters(c) or c.diverged
        solid.setdefault(owner, c.style.get("ls", "-") in ("-", "solid"))
    names = list(chatter)
    ranked = sorted(range(len(names)), key=lambda k: (not chatter[names[k]],
                                                      not solid[names[k]], k))
    return {names[k]: r for r, k in enumerate(ranked)}


def draw_curves(ax: object, curves: Sequence[Curve], order: dict[str, int] | None = None,
                t_range: tuple[float, float] | None = None) -> None:
    """Draw the curves in the figure's order (:func:`figure_order`); a chattering trace
    as the two edges of its band (:func:`band_edges`), in its own colour and line style,
    so that it covers nothing drawn inside the band. Each controller's marker is drawn at a few
    instants along its curve, staggered between controllers so that coinciding curves
    show both, above every line; a curve that stops early has its last sample marked."""
    order = order if order is not None else figure_order(curves)
    n = max(len(order), 1)
    for c in curves:
        rank = order.get(str(c.owner), 0)
        c.zorder = 3.0 + 0.01 * rank
        t, y = c.t, c.y
        if _chatters(c):  # its band's edges: they hide nothing inside
            t, lower, upper = band_edges(c.t, c.y)
            ax.plot(t, lower, zorder=c.zorder, **c.style)  # type: ignore[attr-defined]
            y = upper
        ax.plot(t, y, zorder=c.zorder, **c.style)  # type: ignore[attr-defined]
        if c.marker is None or not t.size:
            continue
        t0, t1 = t_range if t_range is not None else (float(c.t[0]), float(c.t[-1]))
        step = (t1 - t0) / MARKS_PER_CURVE
        times = t0 + step * (np.arange(MARKS_PER_CURVE) + (rank + 1) / (n + 1))
        times = times[times <= t[-1]]
        idx = np.unique(np.clip(np.searchsorted(t, times), 0, t.size - 1))
        if c.ends_early:
            idx = np.unique(np.append(idx, t.size - 1))
        ok = idx[np.isfinite(y[idx])]
        if ok.size:
            ax.plot(t[ok], y[ok], ls="none", zorder=18.0 + 0.01 * rank,  # type: ignore[attr-defined]
                    **marker_style(c.marker))


def _chatters(c: Curve) -> bool:
    return c.chattering if c.chattering is not None else band_share(c.y) > CHATTER_SHARE


def band_edges(t: Array, y: Array, buckets: int = 150) -> tuple[Array, Array, Array]:
    """The lower and upper edge of a chattering trace's band: its minimum and maximum
    over each of ``buckets`` stretches of time (at each stretch's middle)."""
    if t.size <= 2 * buckets:
        return t, y, y
    cuts = np.linspace(0, t.size, buckets + 1).astype(int)
    starts = cuts[:-1]
    with np.errstate(invalid="ignore"):
        lower = np.fmin.reduceat(y, starts)
        upper = np.fmax.reduceat(y, starts)
    return t[(cuts[:-1] + cuts[1:] - 1) // 2], lower, upper


def merged_events(groups: Iterable[Sequence[tuple[float, str]]]) -> list[tuple[float, str]]:
    seen: dict[tuple[float, str], None] = {}
    for g in groups:
        for t, label in g:
            seen[(float(t), str(label))] = None
    return sorted(seen)


@dataclass(frozen=True)
class Mark:
    """A vertical line at ``t`` (an event, or a controller's divergence) and its label."""

    t: float
    label: str
    line: dict[str, object]


def time_limits(t_end: float) -> tuple[float, float]:
    """The time axis: the run, and :data:`TIME_PAD` of it past each end."""
    t_end = t_end if t_end > 0 else 1.0
    return -TIME_PAD * t_end, (1.0 + TIME_PAD) * t_end


_FONTS: dict[float, FontProperties] = {}


def text_size(fig: Figure, text: str, size: float) -> tuple[float, float]:
    """Width and height (inches) of one line of ``text`` at ``size`` points, measured by
    the figure's renderer."""
    prop = _FONTS.get(size)
    if prop is None:
        prop = _FONTS[size] = FontProperties(size=size)
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    w, h, _ = renderer.get_text_width_height_descent(text, prop, ismath=False)
    return w / fig.dpi, h / fig.dpi


def annotate(ax: object, *, limits: tuple[float, float], log: bool = False,
             notes: Sequence[str] = (), marks: Sequence[Mark] = (), labels: bool = True,
             x_limits: tuple[float, float] | None = None,
             refine: Callable[[tuple[float, float]], Sequence[str]] | None = None
             ) -> tuple[float, float]:
    """Lines and labels inside the axes, in bands reserved for them.

    Every mark's vertical line is drawn; with ``labels``, its label sits in the bottom
    band beside its line (right of it, or left where the right spine is near), in the
    lowest row where it overlaps no other label. ``notes`` (the off-scale lines) form one
    box in the top band. The y-limits are ``limits`` extended by both bands, so neither
    covers what lies inside ``limits``; ``refine`` gives the notes again for the
    extended limits (what the bands brought back inside is not named). Returns the
    limits set."""
    fig = ax.figure  # type: ignore[attr-defined]
    pw, ph = ax._smcsq_inches if hasattr(ax, "_smcsq_inches") else _axes_inches(ax)  # type: ignore[attr-defined]
    x0, x1 = x_limits if x_limits is not None else ax.get_xlim()  # type: ignore[attr-defined]
    ax.set_xlim(x0, x1)  # type: ignore[attr-defined]
    for m in marks:
        ax.axvline(m.t, **m.line)  # type: ignore[attr-defined]
    line_h = text_size(fig, "Ag", NOTE_FONT)[1] * 1.25
    gap, edge = 0.03, 0.05  # inches: label to its line, label to a spine
    rows: list[list[tuple[float, float]]] = []
    placed = []
    if labels:
        for m in sorted(marks, key=lambda m: m.t):
            w = text_size(fig, m.label, NOTE_FONT)[0] + 0.06
            x = (m.t - x0) / (x1 - x0) * pw
            left = x + gap
            if left + w > pw - edge:  # no room on the right: on the left of the line
                left = x - gap - w
            left = min(max(left, edge), pw - edge - w)
            span = (left - 0.02, left + w + 0.02)
            free = [r for r, row in enumerate(rows)
                    if all(span[1] <= a or span[0] >= b for a, b in row)]
            if not free:
                rows.append([])
            row_k = free[0] if free else len(rows) - 1
            rows[row_k].append(span)
            placed.append((left, row_k, m.label))
    bottom = (len(rows) * line_h * 1.15 + 0.04) if rows else 0.0
    top = (len(notes) * line_h + 0.1) if notes else 0.0
    data = max(ph - top - bottom, 0.25 * ph)
    lo, hi = limits
    if log:
        lo, hi = math.log10(lo), math.log10(hi)
    span = hi - lo
    lo, hi = lo - span * bottom / data, hi + span * top / data
    if log:
        lo, hi = 10.0 ** lo, 10.0 ** hi
    ax.set_ylim(lo, hi)  # type: ignore[attr-defined]
    if refine is not None and notes:
        notes = refine((lo, hi))
    for left, r, text in placed:
        y = (0.03 + r * line_h * 1.15) / ph
        ax.text((left + 0.03) / pw, y, text, transform=ax.transAxes,  # type: ignore[attr-defined]
                ha="left", va="bottom", fontsize=NOTE_FONT, color="0.15", zorder=31,
                bbox=LABEL_BOX)
    if notes:
        ax.text(0.06 / pw, 1.0 - 0.05 / ph, "\n".join(notes), transform=ax.transAxes,  # type: ignore[attr-defined]
                ha="left", va="top", fontsize=NOTE_FONT, color="0.15", bbox=NOTE_BOX,
                zorder=30, linespacing=1.1)
    return lo, hi


def _axes_inches(ax: object) -> tuple[float, float]:
    fig = ax.figure  # type: ignore[attr-defined]
    box = ax.get_position()  # type: ignore[attr-defined]
    w, h = fig.get_size_inches()
    return box.width * w, box.height * h


GRID = {"colors": "#dddddd", "linewidths": 0.6, "zorder": 0.5}
TICK_LEN = 0.045  # inches


def tick_values(lo: float, hi: float, count: int, log: bool = False) -> Array:
    """Round tick positions inside ``[lo, hi]``: about ``count`` steps of 1, 2, 2.5 or 5
    times a power of ten, or whole decades on a log axis."""
    if log:
        k0, k1 = math.ceil(math.log10(lo) - 1e-9), math.floor(math.log10(hi) + 1e-9)
        step = max(1, math.ceil((k1 - k0 + 1) / count))
        return 10.0 ** np.arange(k0, k1 + 1, step)
    return _linear_ticks(lo, hi, count)


def _linear_ticks(lo: float, hi: float, count: int) -> Array:
    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return np.array([lo]) if math.isfinite(lo) else np.empty(0)
    raw = span / count
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * 0.999)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return np.arange(first, last + 1) * step


def tick_labels(values: Array, log: bool = False) -> list[str]:
    """Labels with the decimals the step needs (``0.25``, ``1.5``, ``-40``, ``1e+04``)."""
    if log or values.size < 2:
        return [f"{v:g}" for v in values]
    step = float(np.min(np.diff(values)))
    big = float(np.max(np.abs(values)))
    if big >= 1e5 or big < 1e-3:
        return [f"{v:.3g}" if v != 0 else "0" for v in values]
    dec = max(0, -math.floor(math.log10(step) + 1e-9))
    if abs(round(step * 10 ** dec) - step * 10 ** dec) > 1e-6:  # 2.5 steps
        dec += 1
    out = [f"{v:.{dec}f}" for v in values]
    return ["0" if float(t) == 0 else t for t in out]


@dataclass
class Layout:
    rows: int
    cols: int
    width: float
    height: float
    legend_rows: int


def legend_band(labels: Sequence[str], width: float) -> tuple[float, int]:
    """Height (inches) of the title and legend above the panels, and the legend's rows."""
    rows = len(legend_layout(labels, width))
    return 0.42 + 0.2 * rows + (0.1 if rows else 0.0), rows


def figure_legend(fig: Figure, handles: Sequence[object], labels: Sequence[str]) -> None:
    """The figure's one legend, centred between the title and the panels (every figure
    leaves :func:`legend_band` for it)."""
    if not handles:
        return
    width, height = fig.get_size_inches()
    ncol = max(len(r) for r in legend_layout(list(labels), width))
    fig.legend(list(handles), list(labels), loc="upper center",
               bbox_to_anchor=(0.5, 1 - 0.36 / height), ncol=ncol, fontsize=FONT,
               frameon=False, handlelength=2.6, columnspacing=1.4, borderaxespad=0.0)


def figure_title(fig: Figure, title: str) -> None:
    """The title at the top, in a smaller font where it would not fit the width."""
    width, height = fig.get_size_inches()
    size = TITLE_FONT
    wide = text_size(fig, title, size)[0]
    if wide > width - 0.3:
        size = max(6.0, size * (width - 0.3) / wide)
    fig.suptitle(title, fontsize=size, y=1 - 0.1 / height, va="top")


class Canvas:
    """Draws figures with fixed margins (no tight layout: it costs more than drawing)
    and writes them in the chosen formats.

    Speed, measured (``benchmarks/bench_plots.py``): a run's figures share one Figure
    whose Axes are repositioned and recycled from figure to figure (an Axes costs
    more to make than to draw), and the ticks, tick labels and grid are drawn as a few
    plain artists from :func:`tick_values` instead of matplotlib's per-tick objects,
    which were half of the drawing time.
    """

    def __init__(self, formats: Sequence[str] = ("png",), dpi: float | None = None) -> None:
        bad = [f for f in formats if f not in FORMATS]
        if bad or not formats:
            raise ValueError(f"unknown figure format {bad}; valid: {', '.join(FORMATS)}")
        self.formats = tuple(dict.fromkeys(formats))
        self.dpi = float(dpi) if dpi is not None else resolution()
        self.fig = Figure(figsize=(8.0, 6.0), dpi=self.dpi)
        AggCanvas(self.fig)
        self.pool: list = []
        self.active: list = []

    def panels(self, count: int, *, cols: int | None = None, title: str,
               legend: Sequence[tuple[str, dict[str, object]]] = (),
               row_height: float = 1.75, width: float | None = None,
               xlabel: str = "time [s]") -> tuple[Figure, list]:
        """A figure with ``count`` panels (filled column by column, so a chain's
        positions and velocities sit in two columns), a title and the figure's one
        legend (``(label, line style)`` entries) between them."""
        if cols is None:
            cols = 1 if count <= 3 else 2
        rows = math.ceil(count / cols)
        width = width or (7.6 if cols == 1 else 10.4)
        top_in, legend_rows = legend_band([label for label, _ in legend], width)
        bottom_in, gap_in, left_in, right_in, wgap_in = 0.5, 0.3, 0.72, 0.2, 0.8
        height = top_in + bottom_in + rows * row_height + (rows - 1) * gap_in
        pw = (width - left_in - right_in - (cols - 1) * wgap_in) / cols
        fig = self.fig
        for legend_artist in list(fig.legends):
            legend_artist.remove()
        fig.set_size_inches(width, height)
        while len(self.pool) < count:
            ax = fig.add_axes((0.1, 0.1, 0.5, 0.5))
            ax.xaxis.set_major_locator(NullLocator())
            ax.yaxis.set_major_locator(NullLocator())
            self.pool.append(ax)
        self.active = []
        for k, ax in enumerate(self.pool):
            if k >= count:
                ax.set_visible(False)
                continue
            _recycle(ax)
            ax._smcsq_ticked = False
            c, r = divmod(k, rows)
            left = left_in + c * (pw + wgap_in)
            bottom = height - top_in - (r + 1) * row_height - r * gap_in
            ax.set_position((left / width, bottom / height, pw / width, row_height / height))
            last = r == rows - 1 or k == count - 1
            ax._smcsq_xlabels = last  # type: ignore[attr-defined]
            ax._smcsq_inches = (pw, row_height)  # type: ignore[attr-defined]
            ax.set_xlabel(xlabel if last else "", fontsize=LABEL_FONT)
            # Our tick labels are plain texts, so matplotlib cannot place the labels
            # beside them: fixed offsets in inches (tick labels are at most ~6 glyphs).
            ax.xaxis.set_label_coords(0.5, -0.27 / row_height)
            ax.yaxis.set_label_coords(-0.52 / pw, 0.5)
            self.active.append(ax)
        fig._smcsq_layout = Layout(rows, cols, width, height, legend_rows)  # type: ignore[attr-defined]
        figure_title(fig, title)
        self.legend(fig, legend)
        return fig, list(self.active)

    def legend(self, fig: Figure, entries: Sequence[tuple[str, dict[str, object]]]) -> None:
        """One legend for the figure, between the title and the panels."""
        figure_legend(fig, [Line2D([], [], **style) for _, style in entries],
                      [label for label, _ in entries])

    def finish(self) -> None:
        """Add the ticks, tick labels and grid for the panels' final limits."""
        for ax in self.active:
            if not getattr(ax, "_smcsq_ticked", False):
                draw_ticks(ax, ax._smcsq_xlabels, ax._smcsq_inches)
                ax._smcsq_ticked = True

    def save(self, fig: Figure, folder: Path, stem: str) -> list[str]:
        """Finish the panels, write ``stem.<format>`` for every format; returns the
        file names."""
        self.finish()
        names = []
        for fmt in self.formats:
            name = f"{stem}.{fmt}"
            save_figure(fig, folder / name, fmt)
            names.append(name)
        return names


def draw_ticks(ax: object, x_labels: bool, inches: tuple[float, float]) -> None:
    """Grid, tick marks and tick labels for the current limits, as two line
    collections and one text per label."""
    from matplotlib.collections import LineCollection
    from matplotlib.transforms import blended_transform_factory as blend

    log = ax.get_yscale() == "log"  # type: ignore[attr-defined]
    ax.yaxis.set_major_locator(NullLocator())  # type: ignore[attr-defined]
    ax.yaxis.set_minor_locator(NullLocator())  # type: ignore[attr-defined]
    ylo, yhi = sorted(ax.get_ylim())  # type: ignore[attr-defined]
    xlo, xhi = sorted(ax.get_xlim())  # type: ignore[attr-defined]
    yt = tick_values(ylo, yhi, 5, log)
    xt = tick_values(xlo, xhi, 7)
    ytr = blend(ax.transAxes, ax.transData)  # type: ignore[attr-defined]
    xtr = blend(ax.transData, ax.transAxes)  # type: ignore[attr-defined]
    lx, ly = TICK_LEN / inches[0], TICK_LEN / inches[1]
    ax.add_collection(LineCollection([[(0, v), (1, v)] for v in yt], transform=ytr, **GRID))  # type: ignore[attr-defined]
    ax.add_collection(LineCollection([[(v, 0), (v, 1)] for v in xt], transform=xtr, **GRID))  # type: ignore[attr-defined]
    ax.add_collection(LineCollection([[(0, v), (-lx, v)] for v in yt], transform=ytr,  # type: ignore[attr-defined]
                                     colors="black", linewidths=0.7, clip_on=False))
    ax.add_collection(LineCollection([[(v, 0), (v, -ly)] for v in xt], transform=xtr,  # type: ignore[attr-defined]
                                     colors="black", linewidths=0.7, clip_on=False))
    for v, label in zip(yt, tick_labels(yt, log), strict=True):
        ax.text(-1.6 * lx, v, label, transform=ytr, ha="right", va="center",  # type: ignore[attr-defined]
                fontsize=FONT, clip_on=False)
    if x_labels:
        for v, label in zip(xt, tick_labels(xt), strict=True):
            ax.text(v, -1.6 * ly, label, transform=xtr, ha="center", va="top",  # type: ignore[attr-defined]
                    fontsize=FONT, clip_on=False)


def legend_layout(entries: Sequence[str], width: float) -> list[list[str]]:
    """Rows of a legend with as many equal columns as fit ``width`` inches."""
    labels = list(entries)
    if not labels:
        return []
    widest = max(len(t) for t in labels) * 0.062 + 0.55  # inches per entry at 7.5 pt
    ncol = max(1, min(len(labels), int((width - 0.4) // widest)))
    return [labels[i:i + ncol] for i in range(0, len(labels), ncol)]


def _recycle(ax: object) -> None:
    for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images]:  # type: ignore[attr-defined]
        artist.remove()
    for loc in ("left", "center", "right"):
        ax.set_title("", loc=loc)  # type: ignore[attr-defined]
    ax.set_ylabel("")  # type: ignore[attr-defined]
    if ax.get_yscale() != "linear":  # type: ignore[attr-defined]
        ax.set_yscale("linear")  # type: ignore[attr-defined]
    ax.set_visible(True)  # type: ignore[attr-defined]


def save_figure(fig: Figure, path: Path, fmt: str) -> None:
    """Encode ``fig`` without timestamps, so identical inputs give identical bytes.

    PNG: the Agg buffer quantised to an adaptive 256-colour palette (a quarter of the
    size of the RGBA file, encoded faster, indistinguishable for line plots), at the
    figure's resolution (recorded in the file's pHYs chunk).
    """
    if fmt == "png":
        from PIL import Image

        canvas = fig.canvas
        canvas.draw()
        w, h = canvas.get_width_height()
        img = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        img = img.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE,
                                          dither=Image.Dither.NONE)
        dpi = round(float(fig.dpi))
        img.save(path, format="png", compress_level=3, dpi=(dpi, dpi))
    elif fmt == "pdf":
        fig.savefig(path, format="pdf", metadata={"CreationDate": None, "ModDate": None,
                                                  "Producer": None})
    else:
        fig.savefig(path, format="svg", metadata={"Date": None})
