"""Integration of piecewise-linear hybrid systems ``zdot = M(segment, mode) z``.

Every closed loop smcsq simulates has this form once references, constant terms and
held inputs are made states of ``z``:

* *segments* are separated by scheduled events (a reference step, an actuator failure)
  at which the matrix may change and a linear reset ``z+ = R z-`` is applied;
* *modes* are regions of state space in which a piecewise-affine element (a
  saturation, a rate limit, a boundary layer) is affine; the mode is a function of
  ``z`` (and, for hysteretic elements, of the previous mode);
* *held inputs* are states reset at step boundaries by *actions*: exogenous signals
  (first-order hold: value and slope), samplers (a discontinuous ``sign`` term every
  internal step, a digital controller every sample time) and delay lines
  (``u(t - tau)`` for a signal ``u`` of the loop, from a ring of its past samples).

Three paths, chosen by what the system has (and a fourth, the nonlinear plant's, on the
stepped driver of the third):

``exact``
    One mode per segment and nothing held: the solution at the output grid is
    ``Phi^k z0`` with ``Phi = expm(M dt)``, evaluated in blocks of matrix powers
    (no Python loop over time steps). Exact up to rounding. Delay lines keep this path:
    their rings become states of an augmented discrete-time system whose one-step map
    is ``(ring shift and hold update) o expm(M h)``, powered in the same way.
``linear``
    One mode per segment, held inputs precomputed: a loop ``z <- Phi z + f_k``,
    vectorised over a batch of realisations (delay lines are pushed in the loop).
``hybrid``
    State-dependent modes and/or sampled terms: a fixed internal step ``h``; in each
    step the mode is frozen and the step is exact for it (the exponential Euler /
    Rosenbrock step of a piecewise-linear system); when the mode changes inside a step
    the switching instant is located (bisection on the element's guard,
    :func:`bisect_crossing`) and the step is finished in the new mode. Sampled terms are
    held over each step (the discontinuous ``sign`` law is thus realised with switching
    frequency ``1/h``).

The stepped path
----------------
One driver (:func:`_stepped`) and interchangeable step strategies sharing a small
interface (:class:`StepStrategy`), as diffrax's ``diffeqsolve`` takes a solver: the
driver owns the fixed internal grid, scheduled events and their resets, the boundary
actions (:class:`BoundaryActions`), the mode judgements, the cap of switches per step,
divergence and recording; the strategy advances the loop over one sub-step in a frozen
segment and mode, says whether the state left the mode's region, locates the switch,
and may end a sub-step early (a kink of its model) or the run (its model's domain
left). :class:`ExponentialStep` is the ``hybrid`` path's; the nonlinear F-16's
re-linearised exponential integrator (:class:`smcsq.simulation.nonlinear.NonlinearIntegrator`)
is the other, handed to :func:`simulate` as ``strategy``.

Delay lines
-----------
A delay line realises ``u_d(t) = u(t - tau)`` with ``tau = d h`` a whole number of
internal steps, the pre-history ``u(t < 0) = u(0)``. The samples ``u(k h)`` are exact
(the loop is integrated exactly between boundaries); between them the delayed signal is
held: first-order (``u_d`` interpolates ``u((k-d) h)`` and ``u((k-d+1) h)``, both known
at ``k h`` since ``d >= 1``, so the line is causal; error ``O(h^2)``) or, for a signal
that is itself piecewise constant on the grid (a digital controller's output), zero-order
-- which is then exact. Actions run at each boundary in the order given, so a sensor
delay updated before a digital controller's sample is seen by it.
"""

from __future__ import annotations

import functools
import math
import sys
import threading
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.linalg import expm

from ..base.spec import Array
from ..base.thresholds import whole_ratio

Mode = Hashable

_MAX_SWITCHES_PER_STEP = 32


@dataclass(frozen=True)
class Sampler:
    """Held states ``z[index] = fn(segment, mode, z)`` set at step boundaries: every
    internal step, or every ``period`` seconds (a whole multiple of the internal step)."""

    index: Array
    fn: Callable[[int, Mode, Array], Array]
    period: float | None = None
    # ``fn`` also takes a batch ``z`` of shape (n, batch), returning (len(index), batch),
    # and does not read the mode: the sampled-mode batch path may call it on a batch.
    batched: bool = False


@dataclass(frozen=True)
class DelayLine:
    """``z[value_index](t) = u(t - delay)`` for the signal ``u = rows(segment, mode) z``.

    ``slope_index`` names the first-order-hold slope states (``value' = slope``);
    ``None`` holds zero-order. ``modal``: the rows depend on the mode (the engine then
    judges the mode at the boundary before reading the signal).
    """

    rows: Callable[[int, Mode], Array]
    delay: float
    value_index: Array
    slope_index: Array | None = None
    modal: bool = False


Action = Sampler | DelayLine


@dataclass
class HybridSystem:
    """A piecewise-linear hybrid system (see module docstring).

    Attributes
    ----------
    n
        State dimension.
    event_times
        Sorted times in ``(0, t_final)`` separating segments ``0 .. len(event_times)``.
    matrix
        ``matrix(segment, mode) -> M`` (n, n); the caller caches it.
    reset
        ``reset(event_index, mode) -> R`` applied at ``event_times[event_index]``.
    mode_of
        ``mode_of(segment, z, previous_mode) -> mode``; ``None`` for a single mode.
    guard
        ``guard(segment, mode, z) -> g``: ``g >= 0`` while ``z`` is in ``mode``'s region.
    held
        Indices of states reset at every internal step (exogenous and sampled inputs).
    exo_index, exo_slope_index
        Indices receiving exogenous values and (first-order hold) slopes.
    actions
        :class:`Sampler` and :class:`DelayLine` objects, run in this order at every
        internal step boundary (after the exogenous inputs are set).
    watch
        Indices of states checked for divergence.
    """

    n: int
    event_times: tuple[float, ...]
    matrix: Callable[[int, Mode], Array]
    reset: Callable[[int, Mode], Array]
    mode_of: Callable[[int, Array, Mode | None], Mode] | None = None
    guard: Callable[[int, Mode, Array], float] | None = None
    exo_index: Array = field(default_factory=lambda: np.zeros(0, dtype=int))
    exo_slope_index: Array = field(default_factory=lambda: np.zeros(0, dtype=int))
    exo_foh: Array = field(default_factory=lambda: np.zeros(0, dtype=bool))
    actions: tuple[Action, ...] = ()
    watch: Array = field(default_factory=lambda: np.zeros(0, dtype=int))
    # ``mode_rows(segment) -> V`` (m, n) when every mode is a function of ``V z`` alone,
    # and ``V z`` is moved only by samplers (no guard: a mode changes only when a sampler
    # fires); None otherwise. Lets a batch of realisations share the stepped path
    # (:func:`_sampled_batch`).
    mode_rows: Callable[[int], Array] | None = None

    @property
    def modal(self) -> bool:
        return self.mode_of is not None

    @property
    def has_exogenous(self) -> bool:
        return self.exo_index.size > 0

    @property
    def samplers(self) -> tuple[Sampler, ...]:
        return tuple(a for a in self.actions if isinstance(a, Sampler))

    @property
    def delay_lines(self) -> tuple[DelayLine, ...]:
        return tuple(a for a in self.actions if isinstance(a, DelayLine))

    @property
    def hybrid(self) -> bool:
        """Integrated one step at a time (modes or state-dependent samplers)."""
        return self.modal or bool(self.samplers)

    @property
    def sampled_batch(self) -> bool:
        """Whether a batch of realisations can be stepped together: its modes change only
        where its samplers fire (``mode_rows``), every sampler takes a batch, and no
        delay line is pushed (:func:`_sampled_batch`)."""
        return (self.hybrid and (not self.modal or self.mode_rows is not None)
                and not self.delay_lines and all(a.batched for a in self.samplers))


@dataclass
class Solution:
    """States at the output grid for a batch of realisations.

    ``z`` has shape (batch, N, n) (right limits: after resets and with the held values
    used over the following step), ``modes`` one mode key per output sample (single
    realisation only), ``segments`` the segment index per sample, ``length`` the number
    of valid samples per realisation (shorter where the run diverged).
    """

    z: Array
    segments: Array
    modes: list[Mode] | None
    length: Array
    switches: int = 0
    path: str = "exact"
    step: float = 0.0
    culprit: Array | None = None  # per realisation: position in ``watch`` that diverged
    # Per realisation of the stepped path: why its step strategy stopped it (None: it
    # did not; see StepStrategy).
    stopped: list[Stop | None] | None = None
    # The sampled-mode batch path (batch > 1): each realisation's mode per sample as a
    # code (batch, N) into ``mode_keys``.
    mode_codes: Array | None = None
    mode_keys: tuple[Mode, ...] = ()


def _culprit(values: Array) -> int:
    """The watched entry that diverged: the first non-finite one, else the largest."""
    bad = np.flatnonzero(~np.isfinite(values))
    return int(bad[0]) if bad.size else int(np.argmax(np.abs(values)))


def _first_bad(values: Array, threshold: float) -> int | None:
    """First row index where any entry is non-finite or exceeds ``threshold``."""
    flat = values.reshape(values.shape[0], -1)
    with np.errstate(invalid="ignore"):
        peak = np.max(np.abs(flat), axis=1)
    bad = np.flatnonzero(~(peak <= threshold))  # NaN compares False
    return int(bad[0]) if bad.size else None


class _Expm:
    """Cache of ``expm(M tau)`` for the regular step and exact partial steps."""

    def __init__(self, system: HybridSystem):
        self.system = system
        self.full: dict[tuple[int, Mode, float], Array] = {}
        self.mats: dict[tuple[int, Mode], Array] = {}

    def matrix(self, seg: int, mode: Mode) -> Array:
        key = (seg, mode)
        M = self.mats.get(key)
        if M is None:
            M = self.mats[key] = self.system.matrix(seg, mode)
        return M

    def step(self, seg: int, mode: Mode, tau: float) -> Array:
        key = (seg, mode, tau)
        P = self.full.get(key)
        if P is None:
            P = expm(self.matrix(seg, mode) * tau)
            if len(self.full) < 4096:
                self.full[key] = P
        return P


def _grid_segments(times: Array, event_times: tuple[float, ...]) -> Array:
    """Segment index of each grid time (an event at a grid time belongs to the new one)."""
    return np.searchsorted(np.asarray(event_times), times, side="right")


def _snap(event_times: tuple[float, ...], step: float) -> tuple[float, ...]:
    """Events within rounding of a grid point are moved onto it, as the float ``k * step``
    the integrators compute, so that an event at t = 1.1 is not missed because
    ``1100 * (0.001 / 1)`` or ``3300 * (0.001 / 3)`` lands an ulp beside it."""
    out = []
    for te in event_times:
        k = round(te / step)
        out.append(k * step if abs(te - k * step) <= 1e-9 * step else te)
    return tuple(out)


def _step_of(te: float, h: float) -> int:
    """The internal step ``k`` with ``k h < te <= (k + 1) h``."""
    k = max(0, math.floor(te / h))
    while k > 0 and k * h >= te:
        k -= 1
    while (k + 1) * h < te:
        k += 1
    return k


def time_grid(system: HybridSystem, t_final: float, dt: float, step: float | None
              ) -> tuple[Array, float, int]:
    """The output times ``0, dt, .., t_final``, the internal step ``h`` (``dt`` unless
    ``step``) and the number of internal steps per output step; checks that ``h``
    divides ``dt`` and that every delay is a whole number of internal steps."""
    n_out = round(t_final / dt)
    times = np.arange(n_out + 1) * dt
    h = dt if step is None else step
    ratio = whole_ratio(dt, h) or 0  # within a relative 1e-9 (smcsq.base.thresholds)
    if ratio < 1:
        raise ValueError(f"internal step {h} must divide the output step {dt}")
    for line in system.delay_lines:
        _delay_steps(line, h)
    return times, h, ratio


def simulate(system: HybridSystem, z0: Array, t_final: float, dt: float, *,
             step: float | None = None, exogenous: Array | None = None,
             threshold: float = math.inf, stepwise: bool = False,
             strategy: StepStrategy | None = None, together: bool = False) -> Solution:
    """Integrate ``system`` from ``z0`` on the grid ``0, dt, .., t_final``.

    Parameters
    ----------
    z0
        Initial state (n,) or a batch (batch, n).
    dt
        Output step; ``t_final`` must be a multiple of it.
    step
        Internal step of the ``linear`` and stepped paths; must divide ``dt``
        (default ``dt``).
    exogenous
        Exogenous held inputs on the internal grid: (batch, K + 1, channels), K the
        number of internal steps.
    threshold
        Divergence bound on ``|z[watch]|``: the run of a realisation stops at the first
        output sample where it is exceeded or not finite.
    stepwise
        Integrate one internal step at a time (the hybrid path) even where a faster path
        applies: an independent check of the ``exact`` and ``linear`` paths.
    strategy
        The step map of the stepped path (:class:`StepStrategy`; default
        :class:`ExponentialStep`, the ``hybrid`` path): the nonlinear plant's integrator
        (:mod:`smcsq.simulation.nonlinear`) is one, and is always stepped.
    together
        Take a batch of one realisation, too, on the sampled-mode batch path where the
        system has one (``HybridSystem.sampled_batch``; a larger batch always does), so
        that a Monte Carlo's realisations are integrated alike whatever their batch.
    """
    z0 = np.atleast_2d(np.asarray(z0, dtype=float))
    times, h, ratio = time_grid(system, t_final, dt, step)
    if (strategy is None and not stepwise and system.sampled_batch
            and (z0.shape[0] > 1 or together)):
        return _sampled_batch(system, _snap(system.event_times, h), z0, times, h, ratio,
                              exogenous, threshold)
    if strategy is not None or system.hybrid or stepwise:
        if strategy is None and z0.shape[0] != 1:
            raise ValueError("the hybrid path integrates one realisation at a time, unless "
                             "its modes change only where its samplers fire")
        return _stepped_batch(system, strategy or ExponentialStep(system),
                              _snap(system.event_times, h), z0, times, h, ratio, exogenous,
                              threshold)
    if system.has_exogenous:
        return _linear(system, _snap(system.event_times, h), z0, times, h, ratio, exogenous,
                       threshold)
    if system.delay_lines:
        if _augmented_size(system, h) <= _MAX_AUGMENTED:
            return _exact_delayed(system, _snap(system.event_times, h), z0, times, h, ratio,
                                  threshold)
        # Long rings: their matrix powers would cost more than stepping.
        none = np.zeros((z0.shape[0], (times.size - 1) * ratio + 1, 0))
        return _linear(system, _snap(system.event_times, h), z0, times, h, ratio, none,
                       threshold)
    return _exact(system, _snap(system.event_times, dt), z0, times, threshold)


def _delay_steps(line: DelayLine, h: float) -> int:
    """``d`` with ``delay = d h``; a ValueError unless the delay is a whole number >= 1
    of internal steps (the config layer chooses the step so)."""
    d = whole_ratio(line.delay, h) or 0  # within a relative 1e-9 (smcsq.base.thresholds)
    if d < 1:
        raise ValueError(f"delay {line.delay} s is not a whole number of internal steps "
                         f"of {h} s")
    return d


class _Ring:
    """The last ``d`` samples of a delayed signal, oldest first (a circular buffer)."""

    def __init__(self, line: DelayLine, h: float):
        self.line = line
        self.d = _delay_steps(line, h)
        self.h = h
        self.buf: Array | None = None
        self.pos = 0

    def fill(self, z: Array, u0: Array) -> None:
        """Pre-history ``u(t < 0) = u(0)``: every slot and the held value are ``u0``."""
        self.buf = np.repeat(u0[None], self.d, axis=0)
        self.pos = 0
        z[self.line.value_index] = u0
        if self.line.slope_index is not None:
            z[self.line.slope_index] = 0.0

    def push(self, z: Array, u_new: Array) -> None:
        """Sample ``u(k h)``; hold ``u((k-d) h)`` (and the slope to ``u((k-d+1) h)``)."""
        buf = self.buf
        assert buf is not None
        old = buf[self.pos].copy()
        z[self.line.value_index] = old
        if self.line.slope_index is not None:
            nxt = buf[(self.pos + 1) % self.d] if self.d > 1 else u_new
            z[self.line.slope_index] = (nxt - old) / self.h
        buf[self.pos] = u_new
        self.pos = (self.pos + 1) % self.d


def _exact(system: HybridSystem, events: tuple[float, ...], z0: Array, times: Array,
           threshold: float) -> Solution:
    """Blocked matrix powers on each segment."""
    batch, n = z0.shape
    N = times.size
    dt = times[1] - times[0] if N > 1 else 1.0
    cache = _Expm(system)
    out = _reusable((batch, N + 256, n))  # room for the last block of powers
    seg_of = _grid_segments(times, events)
    bounds = (0.0, *events, math.inf)
    z = z0.T.copy()  # (n, batch)
    t = 0.0
    watch = system.watch
    length = N
    culprit = np.full(batch, -1)
    for seg in range(len(bounds) - 1):
        t_end = bounds[seg + 1]
        idx = np.flatnonzero(seg_of == seg)
        if idx.size:
            first = idx[0]
            if times[first] > t:
                z = cache.step(seg, None, times[first] - t) @ z
            Phi = cache.step(seg, None, dt)
            stop = _powers(out, Phi, z, first, idx[-1] + 1, watch, threshold)
            if stop is not None:
                length = stop
                culprit = np.array([_culprit(out[b, stop, watch]) for b in range(batch)])
                break
            z = out[:, idx[-1]].T.copy()
            t = times[idx[-1]]
        if math.isfinite(t_end) and t_end <= times[-1]:
            if t_end > t:
                z = cache.step(seg, None, t_end - t) @ z
            t = t_end
            z = system.reset(seg, None) @ z
    return Solution(z=out[:, :length], segments=seg_of[:length], modes=None,
                    length=np.full(batch, length), path="exact", step=float(dt),
                    culprit=culprit)


# A power's entries below this fraction of its largest carry nothing (the loop's
# states are summed with weights of order one) but are subnormal numbers in a strongly
# damped loop's high powers, which make every product through them ten times slower;
# below _FLUSH_FROM states the products are too small for that to matter.
_FLUSH = 1e-150
_FLUSH_FROM = 48
# The Python overhead of one small matrix product, in floating-point operations, and
# of one level of blocks (its powers, products and copies).
_OVERHEAD_FLOPS = 7e4
_LEVEL_FLOPS = 8e5
# A matrix-vector product (one pass over the matrix a step) costs this many times the
# operations of a matrix product.
_GEMV = 3.5


# Block sizes a plan considers (the output array has room for 256 samples past the end).
_BLOCKS = (2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256)


@functools.cache
def _plan(size: int, count: int, n_out: int) -> tuple[float, int]:
    """The cheapest way to form ``(F^k z)[:n_out]`` for ``k < count``, as (cost in
    floating-point operations, samples per block; 1 = step sequentially). A block of
    ``b`` samples costs ``b`` products of ``n_out x size`` by ``size x size`` for the
    stacked powers, and its ``count / b`` starts are the same problem again with
    ``F^b`` (planned the same way, so the starts of a long run are themselves
    blocked), filling them one product of ``2 count n_out size`` operations; every
    call carries ``_OVERHEAD_FLOPS``, every level ``_LEVEL_FLOPS``; stepping costs a
    matrix-vector pass (``_GEMV`` times its operations) a sample."""
    c = _OVERHEAD_FLOPS
    best = (count * (_GEMV * 2 * size * n_out + c), 1)
    for b in _BLOCKS:
        if b >= count:
            break
        m = -(-count // b)
        cost = (b * (2 * n_out * size * size + c) + math.log2(b) * (2 * size ** 3 + c)
                + _plan(size, m, size)[0] + 2 * m * b * n_out * size + _LEVEL_FLOPS)
        if cost < best[0]:
            best = (cost, b)
    return best


def _block_size(size: int, count: int) -> int:
    """Samples per block of the first level of :func:`_plan` (all states recorded)."""
    return _plan(size, count, size)[1]


def _flush(P: Array) -> Array:
    """``P`` with the entries below ``_FLUSH`` times its largest set to zero."""
    if P.size:
        mag = np.abs(P)
        P[mag < _FLUSH * mag.max()] = 0.0
    return P


def _orbit(F: Array, z: Array, count: int, flush: bool) -> Array:
    """``F^k z`` for ``k < count``, (count, batch, size): stepped, or in blocks whose
    starts come from :func:`_orbit` of ``F^b`` (:func:`_plan`)."""
    size, batch = z.shape
    b = _plan(size, count, size)[1]
    if b == 1:
        out = np.empty((count, batch, size))
        zk = z
        for i in range(count):
            out[i] = zk.T
            if i + 1 < count:
                zk = F @ zk
        return out
    PT, Fb = _stacked_powers(F, b, size, flush)
    m = -(-count // b)
    starts = _orbit(Fb, z, m, flush)
    allv = (starts.reshape(m * batch, size) @ PT.reshape(size, b * size)).reshape(
        m, batch, b, size).transpose(0, 2, 1, 3)
    return allv.reshape(m * b, batch, size)[:count]


def _stacked_powers(F: Array, b: int, n_out: int, flush: bool) -> tuple[Array, Array]:
    """The leading ``n_out`` rows of ``[I, F, .., F^(b-1)]`` laid out (size, b, n_out)
    (``R_j = R_(j-1) F``), and ``F^b``."""
    size = F.shape[0]
    PT = np.empty((size, b, n_out))
    top = np.eye(n_out, size)
    PT[:, 0] = top.T
    for j in range(1, b):
        top = top @ F
        if flush:
            _flush(top)
        PT[:, j] = top.T
    Fb = np.linalg.matrix_power(F, b)
    if flush:
        _flush(Fb)
    return PT, Fb


def _powers(out: Array, F: Array, z: Array, start: int, stop: int, watch: Array,
            threshold: float, flush: bool = True) -> int | None:
    """Fill ``out[:, start:stop] = (F^(k-start) z)[:n]`` for the ``n = out.shape[2]``
    recorded leading states; return the divergence index if any.

    The block starts ``F^(j b) z`` come first (:func:`_orbit`), then every sample of
    every block in one product with the stacked leading rows of ``[I, F, .., F^(b-1)]``,
    laid out so that the result is already time-major.
    """
    batch, _, n_out = out.shape
    size = F.shape[0]
    flush = flush and size >= _FLUSH_FROM
    if flush:
        F = _flush(F.copy())
    count = stop - start
    b = _plan(size, count, n_out)[1]
    n_blocks = -(-count // b)
    # A strongly unstable loop overflows here; the divergence check below catches it.
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        PT, Fb = _stacked_powers(F, b, n_out, flush)
        starts = _orbit(Fb, z, n_blocks, flush)
        bounded = False
        if watch.size:
            # A run that diverges: its first bad sample is at or before the first bad
            # block start, so only the blocks up to that one are filled (a loop that
            # diverges a second into 30 s fills 1/30 of the samples; the samples filled
            # are the same products).
            first = _first_bad_start(starts, watch, threshold)
            if first is not None:
                n_blocks = first + 1
                count = min(count, first * b + 1)
                starts = starts[:n_blocks]
            else:
                bounded = _within_bound(PT, starts, watch, threshold)
        S2, P2 = starts.reshape(n_blocks * batch, size), PT.reshape(size, b * n_out)
        if batch == 1 and start + n_blocks * b <= out.shape[1]:
            # Straight into the (padded) output: its rows are the samples in order.
            np.matmul(S2, P2, out=out[0, start:start + n_blocks * b].reshape(n_blocks, -1))
        else:
            allv = (S2 @ P2).reshape(n_blocks, batch, b, n_out).transpose(1, 0, 2, 3)
            out[:, start:start + count] = allv.reshape(batch, n_blocks * b, n_out)[:, :count]
    if watch.size and not bounded:
        bad = _first_bad_of(out, start, start + count, watch, threshold)
        if bad is not None:
            return start + bad
    return None


def _within_bound(PT: Array, starts: Array, watch: Array, threshold: float) -> bool:
    """No sample ``R_j s_i`` of a watched state can leave ``threshold``: a watched
    row of the stacked powers sums (in absolute value) to at most ``g``, every start is
    at most ``m`` in magnitude, and ``g m`` (with room for the rounding of the products)
    is inside the bound -- then the samples need no search. False when unsure (a
    non-finite start or power)."""
    gain = float(np.abs(PT[:, :, watch]).sum(axis=0).max(initial=0.0))
    peak = float(np.abs(starts).max(initial=0.0))
    return gain * peak * (1.0 + 1e-6) <= threshold  # NaN compares False


def _first_bad_start(starts: Array, watch: Array, threshold: float) -> int | None:
    """The first block whose start ``starts[i]`` (blocks, batch, size) has a watched
    state of some realisation that is not finite or exceeds ``threshold``."""
    with np.errstate(invalid="ignore"):
        ok = np.abs(starts[:, :, watch]) <= threshold  # NaN compares False
    bad = np.flatnonzero(~ok.all(axis=(1, 2)))
    return int(bad[0]) if bad.size else None


def _first_bad_of(out: Array, start: int, stop: int, watch: Array, threshold: float
                  ) -> int | None:
    """First sample in ``out[:, start:stop]`` (batch, N, n) at which a watched state
    of any realisation is not finite or exceeds ``threshold``."""
    with np.errstate(invalid="ignore"):
        # The usual case: every state (watched or not) inside the bound, one contiguous
        # pass each way (a strided pass over the watched columns costs three times more).
        block = out[:, start:stop]
        if block.max(initial=-math.inf) <= threshold and block.min(initial=math.inf) >= -threshold:
            return None
    lo, hi = int(watch[0]), int(watch[-1]) + 1
    vals = (out[:, start:stop, lo:hi] if hi - lo == watch.size
            else out[:, start:stop][:, :, watch])
    with np.errstate(invalid="ignore"):
        if vals.max(initial=-math.inf) <= threshold and vals.min(initial=math.inf) >= -threshold:
            return None
        # One elementwise pass (reductions over the batch and state axes of a
        # diverging run cost ten times more).
        ok = (np.abs(vals) <= threshold).all(axis=(0, 2))
    bad = np.flatnonzero(~ok)  # NaN compares False
    return int(bad[0]) if bad.size else None


# Above this many states (loop plus rings) the delayed loop is stepped, not powered.
_MAX_AUGMENTED = 400


def _augmented_size(system: HybridSystem, h: float) -> int:
    return system.n + sum(_delay_steps(line, h) * line.value_index.size
                          for line in system.delay_lines)


class _Augmented:
    """Delay lines as states of a discrete-time system: ``zeta = [z, ring_1, ..]``.

    Ring ``l`` holds the last ``d_l`` samples of its signal, oldest first. One internal
    step free of events maps ``zeta`` by ``boundary(seg) @ flow(seg, h)``: the loop flows
    exactly for ``h`` with the held values fixed in ``z`` (``flow`` leaves the rings
    alone), then each line in turn samples its signal, shifts its ring and sets its held
    value (and slope) -- the same update :class:`_Ring` performs, written as a matrix.
    """

    def __init__(self, system: HybridSystem, h: float):
        self.system = system
        self.h = h
        self.n = system.n
        self.lines = system.delay_lines
        self.d = [_delay_steps(line, h) for line in self.lines]
        self.offsets = []
        size = self.n
        for line, d in zip(self.lines, self.d, strict=True):
            self.offsets.append(size)
            size += d * line.value_index.size
        self.size = size
        self.cache = _Expm(system)
        self._flows: dict[tuple[int, float], Array] = {}
        self._boundaries: dict[int, Array] = {}
        self._steps: dict[tuple[int, int], Array] = {}

    def initial(self, z0: Array) -> Array:
        """``zeta`` at t = 0 for initial states ``z0`` (batch, n): pre-history ``u(0)``."""
        zeta = np.zeros((self.size, z0.shape[0]))
        z = z0.T.copy()
        for line, off, d in zip(self.lines, self.offsets, self.d, strict=True):
            u0 = line.rows(0, None) @ z
            z[line.value_index] = u0
            if line.slope_index is not None:
                z[line.slope_index] = 0.0
            k = line.value_index.size
            zeta[off:off + d * k] = np.tile(u0, (d, 1))
        zeta[:self.n] = z
        return zeta

    def flow(self, seg: int, tau: float) -> Array:
        key = (seg, tau)
        F = self._flows.get(key)
        if F is None:
            F = np.eye(self.size)
            F[:self.n, :self.n] = self.cache.step(seg, None, tau)
            if len(self._flows) < 256:
                self._flows[key] = F
        return F

    def boundary(self, seg: int) -> Array:
        """The actions at an internal step boundary in segment ``seg``, in order."""
        B = self._boundaries.get(seg)
        if B is not None:
            return B
        n, h = self.n, self.h
        B = np.eye(self.size)
        for line, off, d in zip(self.lines, self.offsets, self.d, strict=True):
            A = np.eye(self.size)
            C = np.asarray(line.rows(seg, None), dtype=float)
            k = line.value_index.size
            eye = np.eye(k)

            def slot(j: int, off: int = off, k: int = k) -> slice:
                return slice(off + j * k, off + (j + 1) * k)

            A[line.value_index] = 0.0
            A[line.value_index, slot(0)] = eye
            if line.slope_index is not None:
                A[line.slope_index] = 0.0
                if d > 1:
                    A[line.slope_index, slot(1)] = eye / h
                else:
                    A[line.slope_index, :n] = C / h
                A[line.slope_index, slot(0)] -= eye / h
            for j in range(d - 1):
                A[slot(j)] = 0.0
                A[slot(j), slot(j + 1)] = eye
            A[slot(d - 1)] = 0.0
            A[slot(d - 1), :n] = C
            B = A @ B
        self._boundaries[seg] = B
        return B

    def output_step(self, seg: int, ratio: int) -> Array:
        """``ratio`` internal steps of segment ``seg`` free of events."""
        key = (seg, ratio)
        F = self._steps.get(key)
        if F is None:
            F = np.linalg.matrix_power(self.boundary(seg) @ self.flow(seg, self.h), ratio)
            self._steps[key] = F
        return F

    def internal_step(self, zeta: Array, seg: int, k: int, events: tuple[float, ...]
                      ) -> tuple[Array, int]:
        """Step ``k`` (from ``k h`` to ``(k + 1) h``), applying events on the way."""
        h = self.h
        t, t1 = k * h, (k + 1) * h
        while seg < len(events) and events[seg] <= t1:
            tau = events[seg] - t
            if tau > 0:
                zeta = self.flow(seg, tau) @ zeta
            zeta[:self.n] = self.system.reset(seg, None) @ zeta[:self.n]
            t = events[seg]
            seg += 1
        if t1 > t:
            zeta = self.flow(seg, h if t == k * h else t1 - t) @ zeta
        return self.boundary(seg) @ zeta, seg


def _exact_delayed(system: HybridSystem, events: tuple[float, ...], z0: Array, times: Array,
                   h: float, ratio: int, threshold: float) -> Solution:
    """Blocked powers of the augmented one-step map (see :class:`_Augmented`); an output
    step containing an event is composed internal step by internal step."""
    aug = _Augmented(system, h)
    batch, n = z0.shape
    N = times.size
    out = np.empty((batch, N, n))
    segs = np.zeros(N, dtype=int)
    zeta = aug.initial(z0)
    out[:, 0] = zeta[:n].T
    watch = system.watch
    culprit = np.full(batch, -1)
    length = N
    seg = 0
    i = 0  # output sample reached
    with np.errstate(over="ignore", invalid="ignore"):
        while i < N - 1:
            next_event = events[seg] if seg < len(events) else math.inf
            # Output steps (i, j] that end before the next event run as powers.
            j = min(N - 1, int(np.searchsorted(times, next_event, side="left")) - 1)
            if j > i:
                F = aug.output_step(seg, ratio)
                stop = _powers(out, F, zeta, i, j + 1, watch, threshold)
                segs[i:j + 1] = seg
                if stop is not None:
                    length = stop
                    break
                zeta = np.linalg.matrix_power(F, j - i) @ zeta
                i = j
                continue
            for k in range(i * ratio, (i + 1) * ratio):
                zeta, seg = aug.internal_step(zeta, seg, k, events)
            i += 1
            out[:, i], segs[i] = zeta[:n].T, seg
            if watch.size and _first_bad(zeta[watch].T[None], threshold) is not None:
                length = i
                break
    if length < N:
        culprit = np.array([_culprit(out[b, length, watch]) for b in range(batch)])
    return Solution(z=out[:, :length], segments=segs[:length], modes=None,
                    length=np.full(batch, length), path="exact", step=float(h),
                    culprit=culprit)


def _foh_inputs(system: HybridSystem, exogenous: Array, h: float) -> Array:
    """Values and slopes of the held inputs at each internal step: (batch, K+1, 2c).

    First-order-hold channels ramp linearly to the next sample; the others are held."""
    slopes = np.zeros_like(exogenous)
    foh = system.exo_foh
    if foh.any():
        slopes[:, :-1, foh] = np.diff(exogenous[:, :, foh], axis=1) / h
    return np.concatenate([exogenous, slopes], axis=2)


def _advance(cache: _Expm, system: HybridSystem, events: tuple[float, ...], z: Array,
             seg: int, t: float, t_end: float, h: float) -> tuple[Array, int]:
    """Exact step from ``t`` to ``t_end`` in mode ``None``, applying events on the way."""
    while t < t_end:
        next_event = events[seg] if seg < len(events) else math.inf
        t_stop = min(t_end, next_event)
        tau = t_stop - t
        z = cache.step(seg, None, h if abs(tau - h) <= 1e-12 * h else tau) @ z
        t = t_stop
        if t_stop == next_event:
            z = system.reset(seg, None) @ z
            seg += 1
    return z, seg


_FORCED_BLOCK = 8
_LINEAR_CHUNK = 8192


def _runs(index: Array) -> list[tuple[int, int, int]]:
    """Contiguous runs of an increasing index array: (first, last + 1, position)."""
    out, pos = [], 0
    breaks = np.flatnonzero(np.diff(index) != 1) + 1
    for part in np.split(index, breaks):
        if part.size:
            out.append((int(part[0]), int(part[-1]) + 1, pos))
            pos += part.size
    return out


def _forced_steps(Phi: Array, keep: Array, held: Array, z: Array, inputs: Array,
                  out: Array | None = None) -> Array:
    """States after each of ``L`` steps of ``x <- A x + G w_k`` (``x = z[keep]``,
    ``A = Phi[keep, keep]``, ``G = Phi[keep, held]``), the held states set to the
    inputs: (batch, L, n) for ``z`` (n, batch) and ``inputs`` (batch, L + 1, p).

    In blocks of ``b`` steps: ``x_(k0+j) = A^j x_(k0) + sum_(l<j) A^(j-1-l) G w_(k0+l)``.
    The block starts run sequentially (one small product per block); every sample of
    every block then comes from two products, with the stacked powers and with the
    block-Toeplitz matrix of ``A^i G`` -- no Python loop over steps. Runs lead every
    array, so the products come out in the (run, time, state) layout of the result.
    """
    batch = z.shape[1]
    L = inputs.shape[1] - 1
    A, G = Phi[np.ix_(keep, keep)], Phi[np.ix_(keep, held)]
    nk, p = G.shape
    b = min(_FORCED_BLOCK, L)
    nb = -(-L // b)
    powers = [np.eye(nk)]
    for _ in range(b):
        powers.append(A @ powers[-1])
    TT = np.zeros((b * p, b * nk))  # transposed block Toeplitz: inputs l -> samples j > l
    for j in range(b):
        for lag in range(j + 1):
            TT[(j - lag) * p:(j - lag + 1) * p, j * nk:(j + 1) * nk] = (powers[lag] @ G).T
    PT = np.concatenate(powers[1:], axis=0).T  # (nk, b nk): A^1 .. A^b, transposed
    if nb * b == L:
        W = inputs[:, :L].reshape(batch, nb, b * p)
    else:
        W = np.zeros((batch, nb * b, p))
        W[:, :L] = inputs[:, :L]
        W = W.reshape(batch, nb, b * p)
    W = W.reshape(batch * nb, b * p)  # 2-D operands: numpy hands them to BLAS whole
    Fend = (W @ TT[:, (b - 1) * nk:]).reshape(batch, nb, nk)  # forced part at block ends
    starts = np.empty((batch, nb, nk))
    x = z[keep].T
    AbT = powers[b].T
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(nb):
            starts[:, i] = x
            x = x @ AbT + Fend[:, i]
        X = (starts.reshape(batch * nb, nk) @ PT + W @ TT).reshape(batch, nb * b, nk)
    if out is None:
        out = np.empty((batch, L, z.shape[0]))
    for lo, hi, pos in _runs(keep):
        out[:, :, lo:hi] = X[:, :L, pos:pos + hi - lo]
    for lo, hi, pos in _runs(held):
        out[:, :, lo:hi] = inputs[:, 1:, pos:pos + hi - lo]
    return out


def _linear(system: HybridSystem, events: tuple[float, ...], z0: Array, times: Array,
            h: float, ratio: int, exogenous: Array | None, threshold: float) -> Solution:
    """Internal steps with precomputed held inputs, batched over realisations.

    Steps free of events run as ``z <- Phi_kept z + Phi_held v_k``, in blocks
    (:func:`_forced_steps`) or, with delay lines, one step at a time; a step containing
    an event is split exactly at it. Each realisation diverges on its own: its length
    is recorded and the others run on (columns of the batch do not mix).
    """
    if exogenous is None:
        raise ValueError("exogenous inputs are required for this system")
    batch = z0.shape[0]
    N = times.size
    K = (N - 1) * ratio
    if exogenous.shape[:2] != (batch, K + 1):
        raise ValueError(f"exogenous inputs need shape ({batch}, {K + 1}, channels)")
    run = _LinearSteps(system, z0, _foh_inputs(system, exogenous, h), h, ratio, N)
    special = sorted({_step_of(te, h) for te in events if te <= K * h})
    lengths = np.full(batch, N)
    culprit = np.full(batch, -1)
    alive = np.ones(batch, dtype=bool)
    watch = system.watch
    k = checked = seg = 0
    with np.errstate(over="ignore", invalid="ignore"):
        while k < K:
            nxt = next((s for s in special if s >= k), K)
            k_stop = min(nxt, k + _LINEAR_CHUNK, K)
            if k_stop > k:
                run.free_steps(k, k_stop, seg)
                k = k_stop
            else:
                seg = run.event_step(k, seg, events)
                k += 1
            if watch.size:
                upto = k // ratio + 1
                _mark_diverged(run.out, checked, upto, watch, threshold, alive, lengths,
                               culprit)
                checked = upto
                if not alive.any():
                    break
    length = int(lengths.max())
    return Solution(z=run.out[:, :length], segments=run.segs[:length], modes=None,
                    length=lengths, path="linear", step=h, culprit=culprit)


class _LinearSteps:
    """The linear path's run (:func:`_linear`): the batch's state ``z`` (n, batch), the
    held inputs' values and slopes on the internal grid, the delay lines' rings and the
    output samples, advanced a stretch of internal steps at a time."""

    def __init__(self, system: HybridSystem, z0: Array, inputs: Array, h: float, ratio: int,
                 N: int):
        batch, n = z0.shape
        self.system, self.inputs, self.h, self.ratio = system, inputs, h, ratio
        self.held = np.concatenate([system.exo_index, system.exo_slope_index])
        self.keep = np.setdiff1d(np.arange(n), self.held)
        self.cache = _Expm(system)
        self.out = _reusable((batch, N, n))
        self.segs = np.zeros(N, dtype=int)
        z = z0.T.copy()
        z[self.held] = inputs[:, 0].T
        self.rings = [_Ring(line, h) for line in system.delay_lines]
        for ring in self.rings:
            ring.fill(z, ring.line.rows(0, None) @ z)
        self.out[:, 0] = z.T
        self.z = z

    def free_steps(self, k: int, k_stop: int, seg: int) -> None:
        """Internal steps ``k .. k_stop - 1``, free of events, in segment ``seg``."""
        Phi = self.cache.step(seg, None, self.h)
        if self.rings:
            self._ringed_steps(Phi, k, k_stop, seg)
            return
        keep, held, inputs, out, ratio = self.keep, self.held, self.inputs, self.out, self.ratio
        if ratio == 1:  # every step is an output sample: fill them in place
            states = _forced_steps(Phi, keep, held, self.z, inputs[:, k:k_stop + 1],
                                   out[:, k + 1:k_stop + 1])
            self.segs[k + 1:k_stop + 1] = seg
        else:
            states = _forced_steps(Phi, keep, held, self.z, inputs[:, k:k_stop + 1])
            first = -(-(k + 1) // ratio)  # output samples in (k, k_stop]
            grid = np.arange(first, k_stop // ratio + 1)
            out[:, grid] = states[:, grid * ratio - k - 1]
            self.segs[grid] = seg
        self.z = states[:, -1].T.copy()

    def _ringed_steps(self, Phi: Array, k: int, k_stop: int, seg: int) -> None:
        """:meth:`free_steps` one at a time, the delay lines pushed after each."""
        keep, held, inputs, rings = self.keep, self.held, self.inputs, self.rings
        Pk = Phi[:, keep]
        forced = np.einsum("ij,bkj->kib", Phi[:, held], inputs[:, k:k_stop])
        z = self.z
        for j in range(k_stop - k):
            z = Pk @ z[keep] + forced[j]
            kk = k + j + 1
            z[held] = inputs[:, kk].T
            for ring in rings:
                ring.push(z, ring.line.rows(seg, None) @ z)
            if kk % self.ratio == 0:
                self.out[:, kk // self.ratio] = z.T
                self.segs[kk // self.ratio] = seg
        self.z = z

    def event_step(self, k: int, seg: int, events: tuple[float, ...]) -> int:
        """Internal step ``k``, split at the events in it; the segment after it."""
        h = self.h
        z, seg = _advance(self.cache, self.system, events, self.z, seg, k * h, (k + 1) * h, h)
        k += 1
        z[self.held] = self.inputs[:, k].T
        for ring in self.rings:
            ring.push(z, ring.line.rows(seg, None) @ z)
        if k % self.ratio == 0:
            self.out[:, k // self.ratio] = z.T
            self.segs[k // self.ratio] = seg
        self.z = z
        return seg


def _mark_diverged(out: Array, start: int, stop: int, watch: Array, threshold: float,
                   alive: Array, lengths: Array, culprit: Array) -> None:
    """Record, for each realisation still alive, the first sample in ``[start, stop)``
    whose watched states exceed ``threshold`` or are not finite."""
    idx = np.flatnonzero(alive)
    if not idx.size or stop <= start:
        return
    with np.errstate(invalid="ignore"):
        # The usual case first: every state of every realisation inside the bound, one
        # contiguous pass each way (see _first_bad_of).
        block = out[:, start:stop]
        if block.max(initial=-math.inf) <= threshold and block.min(initial=math.inf) >= -threshold:
            return
    contiguous = watch.size and np.array_equal(watch, np.arange(watch[0], watch[-1] + 1))
    vals = (out[:, start:stop, watch[0]:watch[-1] + 1] if contiguous
            else out[:, start:stop][:, :, watch])
    with np.errstate(invalid="ignore"):
        # NaN compares False; two reductions instead of forming |vals|.
        bad = ~((vals.max(axis=2) <= threshold) & (vals.min(axis=2) >= -threshold))
    for b in idx:
        hits = np.flatnonzero(bad[b])
        if hits.size:
            lengths[b] = start + hits[0]
            culprit[b] = _culprit(out[b, start + hits[0], watch])
            alive[b] = False


def bisect_crossing(g: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """The crossing of ``g`` on ``[lo, hi]``, ``g(lo) >= 0 > g(hi)``, by bisection: a
    point on the ``g < 0`` side within ``tol`` of it (at most 100 halvings).

    For the switches and table kinks of the integrators. This was an Illinois (regula
    falsi) iteration whose secant point had the wrong sign, so it always bisected; with
    the sign corrected (:func:`secant_crossing`) no run got measurably faster (a switch
    is rare against the steps around it), the nonlinear runs' results moved within their
    kink tolerance (up to 1e-3 in a sliding law's chattering), and a bracket whose far
    end overflowed (``g(hi)`` of -1e219, the nonlinear path) needs the safeguard that
    bisection does not."""
    for _ in range(100):
        if hi - lo <= tol:
            break
        mid = 0.5 * (lo + hi)
        if g(mid) >= 0:
            lo = mid
        else:
            hi = mid
    return hi


def secant_crossing(g: Callable[[float], float], lo: float, hi: float, g_lo: float,
                    g_hi: float, tol: float) -> float:
    """:func:`bisect_crossing` for a ``g`` that is costly and mostly smooth (the delay
    margin's crossover, an eigenvalue problem per evaluation): a safeguarded secant --
    regula falsi (the secant point of the bracket, kept ``tol / 2`` inside it) with the
    Illinois rule (the value kept at an end that survives twice is halved), and a
    bisection step after three steps that left the bracket more than half as wide as at
    its last halving, so that any ``g`` (a kink, a jump, an end that overflowed) still
    converges. ``g_lo >= 0 > g_hi`` are ``g`` at the ends."""
    side = 0
    halved_at, steps = hi - lo, 0  # the width when it last halved; steps since then
    for _ in range(200):
        width = hi - lo
        if width <= tol:
            break
        denom = g_lo - g_hi
        if steps >= 3 or not denom > 0 or not math.isfinite(denom):
            mid = 0.5 * (lo + hi)
        else:
            # The secant through (lo, g_lo) and (hi, g_hi) crosses zero at
            # hi + g_hi (hi - lo) / (g_lo - g_hi): g_hi < 0 moves it left of hi.
            mid = min(max(hi + g_hi * width / denom, lo + 0.5 * tol), hi - 0.5 * tol)
            if not lo < mid < hi:
                mid = 0.5 * (lo + hi)
        g_mid = g(mid)
        if g_mid >= 0:
            lo, g_lo = mid, g_mid
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            hi, g_hi = mid, g_mid
            if side == 1:
                g_lo *= 0.5
            side = 1
        steps += 1
        if hi - lo <= 0.5 * halved_at:
            halved_at, steps = hi - lo, 0
    return hi


class BoundaryActions:
    """What happens at each internal step boundary of the stepped (hybrid) path: the
    held exogenous inputs are set, each sampler fires on its own period and each delay
    line samples its signal into its ring (:class:`_Ring`), in the system's order.

    Run by the stepped path's driver (:func:`_stepped`), whatever its step strategy.
    ``exogenous``: the (1, steps + 1, channels) samples of the exogenous inputs."""

    def __init__(self, system: HybridSystem, h: float, exogenous: Array | None,
                 steps: int) -> None:
        self.system = system
        self.held = np.concatenate([system.exo_index, system.exo_slope_index])
        self.inputs: Array | None = None  # held values at each of steps + 1 boundaries
        if system.has_exogenous:
            if exogenous is None or exogenous.shape[:2] != (1, steps + 1):
                raise ValueError(f"exogenous inputs need shape (1, {steps + 1}, channels)")
            self.inputs = _foh_inputs(system, exogenous, h)[0]
        # Whether boundaries move the state at all (then a mode is re-judged after them).
        self.active = self.inputs is not None or bool(system.actions)
        self.every: dict[int, int] = {}
        self.rings: dict[int, _Ring] = {}
        for a in system.actions:
            if isinstance(a, Sampler):
                every = 1 if a.period is None else (whole_ratio(a.period, h) or 0)
                if every < 1:
                    raise ValueError(f"sample time {a.period} must be a whole multiple of "
                                     f"the internal step {h}")
                self.every[id(a)] = every
            else:
                self.rings[id(a)] = _Ring(a, h)

    def apply(self, k: int, z: Array, seg: int, mode: Mode) -> bool:
        """The actions of boundary ``k`` on ``z`` (in place); whether a piecewise-constant
        value was set (a sampler fired, or a zero-order-hold delay line moved)."""
        system, mode_of = self.system, self.system.mode_of
        jumped = False
        if self.inputs is not None:
            z[self.held] = self.inputs[k]
        for a in system.actions:
            if isinstance(a, Sampler):
                if k % self.every[id(a)] == 0:
                    z[a.index] = a.fn(seg, mode, z)
                    jumped = True
                continue
            # An earlier action may have moved the state: judge the mode the signal's
            # rows need afresh (not kept: the mode proper is judged after all actions).
            m = mode_of(seg, z, mode) if a.modal and mode_of is not None else mode
            ring = self.rings[id(a)]
            if k == 0:
                ring.fill(z, a.rows(seg, m) @ z)
            else:
                ring.push(z, a.rows(seg, m) @ z)
            jumped = jumped or a.slope_index is None  # zero-order hold: jumps
        return jumped


class Stop(Protocol):
    """Why a step strategy ended a run early (the nonlinear plant's exit from its data
    range): ``time`` of the exit (s) and a sentence naming it."""

    time: float

    @property
    def reason(self) -> str: ...


class StepStrategy(Protocol):
    """The step map of the stepped path: how the loop advances over one sub-step in a
    frozen segment and mode. Everything else is the driver's (:func:`_stepped`): the
    fixed internal grid, scheduled events and resets, boundary actions, mode judgements,
    the switch count per step, divergence and recording.

    ``path`` names the path in the :class:`Solution`. A strategy keeps what it needs
    between sub-steps itself; the driver tells it, with ``made_jump``, whether the state
    or its derivative may have jumped since its last proposal was accepted (the first
    sub-step, a located switch, an event, a jump of a held input, a change of mode), as
    diffrax tells its solvers."""

    path: str
    stopped: Stop | None  # set when :meth:`step` returns None

    def begin(self, system: HybridSystem, h: float, mutable: bool) -> None:
        """A new run with internal step ``h``, before the initial boundary actions;
        ``mutable``: boundary actions change the state in place."""

    def start(self, seg: int, mode: Mode, z: Array) -> None:
        """The initial state, after its boundary actions and mode judgement."""

    def step(self, seg: int, mode: Mode, z: Array, t: float, t_stop: float,
             made_jump: bool) -> tuple[Array, bool, float, bool] | None:
        """The state at ``t_stop`` in the frozen ``(seg, mode)`` from ``z`` at ``t``, as
        ``(z_new, crossed, tau, shortened)``: ``crossed``, whether ``z_new`` is outside
        the mode's region (a switch inside the sub-step, located by :meth:`locate`);
        ``tau`` the sub-step's length, shorter than ``t_stop - t`` when ``shortened``
        (the strategy ended it early, at a kink of its model). None: the run stops at
        ``t`` (:attr:`stopped` says why)."""

    def locate(self, seg: int, mode: Mode, z: Array, tau: float, tol: float,
               z_new: Array) -> tuple[float, Array]:
        """The first switch within the sub-step just proposed (from ``z``, of length
        ``tau``, ending at ``z_new``): its offset in the sub-step, within ``tol`` on the
        outside of the mode's region, and the state there."""

    def finish(self, seg: int, mode: Mode, z: Array, t: float) -> Stop | None:
        """A run that reached ``t_final``: whether it stops there after all."""

    still_in: Callable[[int, Mode, Array], bool] | None
    """Whether a state is still in its mode without judging it afresh (None: always
    judge it; the mode judgement after the boundary actions is skipped when True)."""


class ExponentialStep:
    """The exact step of the piecewise-linear loop: ``z(t + tau) = expm(M tau) z`` in a
    frozen segment and mode, ``expm(M h)`` cached for the regular step; a switch is
    located by bisection on the element's affine guard along the same flow."""

    path = "hybrid"
    stopped: Stop | None = None
    still_in = None

    def __init__(self, system: HybridSystem) -> None:
        self.guard = system.guard
        self.cache = _Expm(system)
        self.h = 0.0

    def begin(self, system: HybridSystem, h: float, mutable: bool) -> None:
        self.h = h

    def start(self, seg: int, mode: Mode, z: Array) -> None:
        pass

    def step(self, seg: int, mode: Mode, z: Array, t: float, t_stop: float,
             made_jump: bool) -> tuple[Array, bool, float, bool]:
        h = self.h
        tau = t_stop - t
        z_new = self.cache.step(seg, mode, tau if abs(tau - h) > 1e-15 * h else h) @ z
        guard = self.guard
        return z_new, guard is not None and guard(seg, mode, z_new) < 0, tau, False

    def locate(self, seg: int, mode: Mode, z: Array, tau: float, tol: float,
               z_new: Array) -> tuple[float, Array]:
        M = self.cache.matrix(seg, mode)
        guard = self.guard
        assert guard is not None

        def g_at(s: float) -> float:
            return guard(seg, mode, expm(M * s) @ z)

        s_star = bisect_crossing(g_at, 0.0, tau, tol)
        return s_star, (expm(M * s_star) @ z if s_star < tau else z_new)

    def finish(self, seg: int, mode: Mode, z: Array, t: float) -> Stop | None:
        return None


@dataclass
class _Run:
    """One realisation of the stepped path: the samples (``out``, ``segs``, ``modes``),
    how many are valid, the diverged watched state (-1: none), the strategy's stop and
    the switches located."""

    out: Array
    segs: Array
    modes: list[Mode]
    length: int
    culprit: int
    stop: Stop | None
    switches: int


def _stepped(system: HybridSystem, strategy: StepStrategy, events: tuple[float, ...],
             z0: Array, times: Array, h: float, ratio: int, exogenous: Array | None,
             threshold: float) -> _Run:
    """The stepped path's driver (module docstring): a fixed internal step ``h``; in each
    the loop advances by ``strategy``'s step map with the mode frozen, split at scheduled
    events (and their resets) and at located switches; the boundary actions and then the
    mode judgement at every internal step boundary, the divergence check at every output
    sample.

    Long by necessity (docs/development.md, architecture notes): its body runs once per
    internal step (30 000 times for 30 s at 1 ms), and a function call split off the
    step loop costs 1-2 % of a hybrid or nonlinear run."""
    N = times.size
    K = (N - 1) * ratio
    boundary = BoundaryActions(system, h, exogenous, K)
    strategy.begin(system, h, boundary.active)
    out = np.empty((N, z0.size))
    modes: list[Mode] = [None] * N
    segs = np.zeros(N, dtype=int)
    seg, z, mode = 0, z0.copy(), None
    mode_of, reset, still_in, step = system.mode_of, system.reset, strategy.still_in, strategy.step
    switches, length, culprit, stop, last_recorded_at = 0, N, -1, None, 0
    watch, n_watch = system.watch, system.watch.size
    tol_t = 1e-12 * max(1.0, times[-1])
    # Held values change at step boundaries; a mode is always judged after they are set
    # (a held jump can cross a limit, or outrun a rate limiter, like an event).
    rejudge = mode_of is not None and boundary.active
    boundary.apply(0, z, seg, mode)
    if mode_of is not None:
        mode = mode_of(seg, z, None)
    strategy.start(seg, mode, z)
    out[0], modes[0], segs[0] = z, mode, seg
    made_jump = True
    for k in range(K):
        t, t_end, n_sw = k * h, (k + 1) * h, 0
        while t < t_end - tol_t:
            next_event = events[seg] if seg < len(events) else math.inf
            t_stop = min(t_end, next_event)
            proposed = step(seg, mode, z, t, t_stop, made_jump)
            if proposed is None:
                stop = strategy.stopped
                break
            z_new, crossed, tau, shortened = proposed
            if crossed and n_sw < _MAX_SWITCHES_PER_STEP:
                assert mode_of is not None
                s_star, z = strategy.locate(seg, mode, z, tau, tol_t, z_new)
                t += s_star
                mode = mode_of(seg, z, mode)
                n_sw += 1
                switches += 1
                made_jump = True
                continue
            z, made_jump = z_new, False
            if shortened:
                t += tau
                continue
            t = t_stop
            if t_stop == next_event:
                z = reset(seg, mode) @ z
                seg += 1
                mode = mode_of(seg, z, mode) if mode_of else None
                made_jump = True
        if stop is not None:
            break
        if boundary.apply(k + 1, z, seg, mode):
            made_jump = True  # a sampled input jumped
        if rejudge and (still_in is None or not still_in(seg, mode, z)):
            new = mode_of(seg, z, mode)  # type: ignore[misc]
            if new != mode:
                made_jump = True
            mode = new
        if (k + 1) % ratio == 0:
            i = (k + 1) // ratio
            out[i], modes[i], segs[i] = z, mode, seg
            last_recorded_at = k + 1
            if n_watch:
                # Not finite, or beyond the bound (in plain floats: a handful of watched
                # states costs less than numpy's calls).
                vals = z[watch].tolist()
                if not (max(map(abs, vals)) <= threshold and math.isfinite(sum(vals))):
                    length, culprit = i, _culprit(z[watch])
                    break
    if stop is None and length == N:
        stop = strategy.finish(seg, mode, z, K * h)
    if stop is not None:
        length = _kept(stop, last_recorded_at, ratio, h, tol_t, N)
    return _Run(out, segs, modes, length, culprit, stop, switches)


_MAX_BLOCK = 16  # steps of one block of the sampled-mode batch path (_SampledBatch)
_SCRATCH = threading.local()  # per thread: a Dask worker's threads never share one


def _reusable(shape: tuple[int, ...]) -> Array:
    """An uninitialised float array of ``shape``, in the memory of the last one this
    thread asked for when nothing refers to that any more (a Monte Carlo's batches, one
    after another). Fresh memory costs its first touch: on a virtual machine that
    returns freed pages to its host, 0.5-0.8 s for the 200 MB of a batch of 16 detector
    loops (measured), more than stepping them."""
    size = math.prod(shape)
    held = getattr(_SCRATCH, "array", None)
    # no reference outside this function (the count an unshared array shows here)
    if held is not None and held.size >= size and sys.getrefcount(held) <= _UNSHARED:
        return held[:size].reshape(shape)
    _SCRATCH.array = held = np.empty(size)
    return held.reshape(shape)


def _unshared_references() -> int:
    """``sys.getrefcount`` of an array held as :func:`_reusable` holds its scratch, with
    nothing else referring to it (measured, not assumed: interpreters count borrowed
    references differently)."""
    probe = threading.local()
    probe.array = np.empty(1)
    held = probe.array
    return sys.getrefcount(held)


_UNSHARED = _unshared_references()


def _sampled_batch(system: HybridSystem, events: tuple[float, ...], z0: Array, times: Array,
                   h: float, ratio: int, exogenous: Array | None, threshold: float
                   ) -> Solution:
    """The stepped path (:func:`_stepped` with :class:`ExponentialStep`) for a batch of
    realisations at once, for a system whose modes change only where its samplers fire
    (``HybridSystem.sampled_batch``); see :class:`_SampledBatch`."""
    return _SampledBatch(system, events, z0, times, h, ratio, exogenous, threshold).run()


class _SampledBatch:
    """A batch of realisations of a loop whose modes change only where its samplers fire
    (a failure detector's alarm): the same internal steps, events, boundary actions and
    mode judgements as :func:`_stepped`, for every realisation at once.

    Between two sampler firings (and away from events) nothing but the held exogenous
    inputs moves a realisation off its linear flow, so the steps there are taken as one
    block: with ``F = Q expm(M h)`` (``Q`` zeroing the held rows, which the boundary
    overwrites) and ``S`` placing the held values,
    ``z_{k+j} = F^j z_k + sum_{i<=j} F^(j-i) S w_{k+i}``, all ``j`` of the block and all
    realisations of one mode in two matrix products (at most ``_MAX_BLOCK`` steps: the
    held inputs' map grows as the square of a block's length). Steps holding an event
    are taken one by one. A diverged realisation's column is zeroed and stepped on
    (its samples past its ``length`` are not the zeros of :func:`_stepped_batch`). A
    realisation's mode is judged again only where a sampler moved the values its mode
    reads (``mode_rows``) or a segment began. The states agree with
    :func:`_stepped`'s to rounding (that path steps by ``expm(M tau)`` with ``tau`` the
    float ``t_end - t``, which differs from ``h`` in its last bits)."""

    def __init__(self, system: HybridSystem, events: tuple[float, ...], z0: Array,
                 times: Array, h: float, ratio: int, exogenous: Array | None,
                 threshold: float) -> None:
        self.system, self.events, self.h, self.ratio = system, events, h, ratio
        self.threshold = threshold
        self.N = times.size
        self.K = (self.N - 1) * ratio
        batch, n = z0.shape
        self.cache = _Expm(system)
        held = np.concatenate([system.exo_index, system.exo_slope_index])
        self.held, self.inputs = held, None
        if system.has_exogenous:
            if exogenous is None or exogenous.shape[:2] != (batch, self.K + 1):
                raise ValueError(f"exogenous inputs need shape ({batch}, {self.K + 1}, "
                                 "channels)")
            self.inputs = _foh_inputs(system, exogenous, h)  # (batch, K + 1, 2c)
        self.samplers = []
        for a in system.samplers:
            every = 1 if a.period is None else (whole_ratio(a.period, h) or 0)
            if every < 1:
                raise ValueError(f"sample time {a.period} must be a whole multiple of the "
                                 f"internal step {h}")
            self.samplers.append((a.index, a.fn, every))
        self.keys: list[Mode] = []
        self.key_code: dict[Mode, int] = {}
        self.blocks: dict[tuple[int, int, int], tuple[Array, Array | None]] = {}
        self.Z = z0.T.copy()  # (n, batch)
        self.out = _reusable((batch, self.N, n))
        self.codes_out = np.zeros((batch, self.N), dtype=int)
        self.segs = np.zeros(self.N, dtype=int)
        self.length = np.full(batch, self.N)
        self.culprit = np.full(batch, -1)
        self.alive = np.ones(batch, dtype=bool)
        self.codes = np.full(batch, -1)
        self.seg = 0
        self.rows: Array | None = None
        self.V: Array | None = None
        self.tol_t = 1e-12 * max(1.0, times[-1])
        watch = system.watch
        self.watching = watch.size > 0
        contiguous = self.watching and np.array_equal(
            watch, np.arange(watch[0], watch[0] + watch.size))
        self.watch = slice(int(watch[0]), int(watch[-1]) + 1) if contiguous else watch

    # --- modes ----------------------------------------------------------------------------
    def judge(self, which: Array) -> None:
        mode_of = self.system.mode_of
        for b in which:
            prev = self.keys[self.codes[b]] if self.codes[b] >= 0 else None
            mode = mode_of(self.seg, self.Z[:, b], prev) if mode_of is not None else None
            c = self.key_code.get(mode)
            if c is None:
                c = self.key_code[mode] = len(self.keys)
                self.keys.append(mode)
            self.codes[b] = c

    def begin_segment(self) -> None:
        self.judge(np.arange(self.Z.shape[1]))
        if self.system.mode_of is not None:
            self.rows = self.system.mode_rows(self.seg)  # type: ignore[misc]
            self.V = self.rows @ self.Z

    def groups(self) -> list[tuple[int, Array | None]]:
        """``(mode code, columns)`` of the modes present (columns None: all)."""
        present = np.unique(self.codes)
        if present.size == 1:
            return [(int(present[0]), None)]
        return [(int(c), np.flatnonzero(self.codes == c)) for c in present]

    # --- steps ----------------------------------------------------------------------------
    def apply(self, tau: float | None) -> None:
        """``Z <- expm(M tau) Z`` (``tau`` None: the event's reset), per mode present."""
        h, seg = self.h, self.seg
        out = np.empty_like(self.Z)
        for c, cols in self.groups():
            mode = self.keys[c]
            P = (self.system.reset(seg, mode) if tau is None else
                 self.cache.step(seg, mode, h if abs(tau - h) <= 1e-15 * h else tau))
            if cols is None:
                out = P @ self.Z
            else:
                out[:, cols] = P @ self.Z[:, cols]
        self.Z = out

    def block_maps(self, code: int, L: int) -> tuple[Array, Array | None]:
        """``[F; F^2; ..; F^L]`` (L n, n) and the held inputs' map (L n, L 2c)."""
        key = (self.seg, code, L)
        maps = self.blocks.get(key)
        if maps is None:
            F = self.cache.step(self.seg, self.keys[code], self.h).copy()
            n, held = F.shape[0], self.held
            F[held] = 0.0
            powers = [F]
            for _ in range(L - 1):
                powers.append(F @ powers[-1])
            G = None
            if self.inputs is not None:
                S = np.zeros((n, held.size))
                S[held, np.arange(held.size)] = 1.0
                FS = [S] + [P @ S for P in powers[:-1]]  # F^m S, m = 0 .. L-1
                G = np.zeros((L * n, L * held.size))
                for j in range(L):
                    for i in range(j + 1):
                        G[j * n:(j + 1) * n, i * held.size:(i + 1) * held.size] = FS[j - i]
            # transposed: the block is formed realisation by row, as ``out`` holds it
            maps = self.blocks[key] = (np.ascontiguousarray(np.vstack(powers).T),
                                       None if G is None else np.ascontiguousarray(G.T))
        return maps

    def block(self, k: int, L: int) -> Array:
        """Steps ``k .. k + L - 1`` with no event, sampler or mode change inside; the
        states at boundaries ``k + 1 .. k + L`` (batch, L, n); Z set to the last."""
        n, batch = self.Z.shape
        Y = np.empty((batch, L, n))
        for c, cols in self.groups():
            PT, GT = self.block_maps(c, L)
            Zc = self.Z.T if cols is None else self.Z[:, cols].T
            Yc = Zc @ PT  # (m, L n)
            if GT is not None:
                W = self.inputs[:, k + 1:k + L + 1]  # type: ignore[index]
                W = W if cols is None else W[cols]
                Yc += W.reshape(W.shape[0], -1) @ GT
            if cols is None:
                Y = Yc.reshape(batch, L, n)
            else:
                Y[cols] = Yc.reshape(cols.size, L, n)
        self.Z = Y[:, -1].T.copy()
        return Y

    def event_step(self, k: int) -> None:
        """Step ``k``, which holds an event: sub-steps to it, its reset, the next segment."""
        t, t_end = k * self.h, (k + 1) * self.h
        while t < t_end - self.tol_t:
            events = self.events
            next_event = events[self.seg] if self.seg < len(events) else math.inf
            t_stop = min(t_end, next_event)
            self.apply(t_stop - t)
            t = t_stop
            if t_stop == next_event:
                self.apply(None)
                self.seg += 1
                self.begin_segment()
        if self.inputs is not None:
            self.Z[self.held] = self.inputs[:, k + 1].T

    def sample(self, k: int) -> None:
        """The samplers due at boundary ``k`` (held inputs already set), then the modes
        of the realisations whose mode values moved."""
        fired = False
        for index, fn, every in self.samplers:
            if k % every == 0:
                self.Z[index] = fn(self.seg, None, self.Z)
                fired = True
        if fired and self.rows is not None:
            V = self.rows @ self.Z
            moved = np.flatnonzero((V != self.V).any(axis=0))
            if moved.size:
                self.judge(moved)
            self.V = V

    def record(self, k: int, Y: Array, before: Array) -> None:
        """The states ``Y`` (batch, L, n) at boundaries ``k + 1 .. k + L``: those on the
        output grid, and the divergence check there. The modes were ``before`` up to
        the last boundary, whose samplers may have changed them."""
        L = Y.shape[1]
        first = -(-(k + 1) // self.ratio) * self.ratio  # first output boundary > k
        if first > k + L:
            return
        a, b = first // self.ratio, (k + L) // self.ratio + 1
        rec = Y[:, first - (k + 1)::self.ratio] if self.ratio > 1 else Y
        self.out[:, a:b] = rec
        self.codes_out[:, a:b] = before[:, None]
        if (k + L) % self.ratio == 0:  # the last boundary is on the output grid
            self.codes_out[:, b - 1] = self.codes
        self.segs[a:b] = self.seg
        if not self.watching:
            return
        vals = rec[:, :, self.watch]  # (batch, samples, watched)
        peak = np.abs(vals).max(axis=2)
        bad = ~(peak <= self.threshold)  # NaN compares False
        hit = self.alive & bad.any(axis=1)
        for r in np.flatnonzero(hit):
            at = int(np.argmax(bad[r]))
            self.length[r], self.culprit[r] = a + at, _culprit(vals[r, at])
        if hit.any():
            self.alive &= ~hit
            self.Z[:, ~self.alive] = 0.0

    def next_stop(self, k: int) -> tuple[int, bool]:
        """The boundary where the block from ``k`` ends (a sampler's, an event's step,
        at most ``_MAX_BLOCK`` steps on, or the end) and whether step ``k`` itself holds
        an event (one at or before its end, as :func:`_stepped` applies it: also within
        ``tol_t`` before the boundary)."""
        h, events = self.h, self.events
        next_event = events[self.seg] if self.seg < len(events) else math.inf
        if next_event <= (k + 1) * h:
            return k + 1, True
        # The held inputs' map of a block grows as its length squared: a long sampler
        # period is taken in several blocks (a boundary without a sampler fires none).
        stop = min(self.K, k + _MAX_BLOCK)
        for _, _, every in self.samplers:
            stop = min(stop, (k // every + 1) * every)
        if math.isfinite(next_event):
            stop = min(stop, max(k + 1, _step_of(next_event, h)))
        return stop, False

    def run(self) -> Solution:
        if self.inputs is not None:
            self.Z[self.held] = self.inputs[:, 0].T
        self.sample(0)
        self.begin_segment()
        self.out[:, 0], self.codes_out[:, 0] = self.Z.T, self.codes
        k = 0
        with np.errstate(all="ignore"):  # a diverged realisation's column is zeroed
            while k < self.K and self.alive.any():
                stop, has_event = self.next_stop(k)
                if has_event:
                    self.event_step(k)
                    Y = self.Z.T[:, None].copy()
                else:
                    Y = self.block(k, stop - k)
                before = self.codes.copy()
                self.sample(stop)
                Y[:, -1] = self.Z.T  # the last boundary's samplers have acted
                self.record(k, Y, before)
                k = stop
        last = int(self.length.max())
        return Solution(z=self.out[:, :last], segments=self.segs[:last], modes=None,
                        length=self.length, path="hybrid", step=self.h,
                        culprit=self.culprit, stopped=[None] * self.Z.shape[1],
                        mode_codes=self.codes_out[:, :last], mode_keys=tuple(self.keys))


def _kept(stop: Stop, recorded_at: int, ratio: int, h: float, tol_t: float, N: int) -> int:
    """The samples a run stopped at ``stop.time`` keeps, its last recorded at internal
    step ``recorded_at``: those before the stop, not the one at it."""
    length = (recorded_at // ratio) + (0 if recorded_at * h >= stop.time - tol_t else 1)
    return max(1, min(length, N))


def _stepped_batch(system: HybridSystem, strategy: StepStrategy, events: tuple[float, ...],
                   z0: Array, times: Array, h: float, ratio: int, exogenous: Array | None,
                   threshold: float) -> Solution:
    """:func:`_stepped` for each realisation of the batch ``z0`` (batch, n) in turn."""
    runs = [_stepped(system, strategy, events, z0[b], times, h, ratio,
                     None if exogenous is None else exogenous[b:b + 1], threshold)
            for b in range(z0.shape[0])]
    length = max(r.length for r in runs)
    if len(runs) == 1:
        z = runs[0].out[None, :length]
    else:
        z = np.zeros((len(runs), length, z0.shape[1]))
        for b, r in enumerate(runs):
            z[b, :r.length] = r.out[:r.length]
    longest = max(runs, key=lambda r: r.length)
    return Solution(z=z, segments=longest.segs[:length],
                    modes=runs[0].modes[:length] if len(runs) == 1 else None,
                    length=np.array([r.length for r in runs]),
                    switches=sum(r.switches for r in runs), path=strategy.path, step=h,
                    culprit=np.array([r.culprit for r in runs]),
                    stopped=[r.stop for r in runs])
