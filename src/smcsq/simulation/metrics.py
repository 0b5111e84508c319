"""Performance metrics (design notes section 6). Pure functions of sampled signals.

Time integrals use the trapezoidal rule *with* the time vector (the thesis's
``trapz(y)`` without it assumed unit spacing). ``T`` is the simulated horizon
``t[-1] - t[0]``; for a diverged run that is the time until divergence.

Signals are arrays ``(..., N, k)``: time on the second-last axis, one column per state,
input or sliding component, and any leading axes a batch of runs of equal length (the
realisations of a Monte Carlo set are scored together, :func:`batch_rows`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base.spec import Array, MetricSettings

Row = tuple[str, str, float]  # (variable, metric, value)


@dataclass(frozen=True)
class MetricInfo:
    """What a metric is: the variables it has rows for, its unit and its total.

    ``per`` is ``state``, ``input``, ``sliding`` (components ``s1..sk``) or ``run``
    (only a ``total`` row). ``unit`` is the rule for the unit of a row, in the unit of
    its variable (``x``): ``x``, ``x*s`` (a time integral), ``x/s`` (a rate), ``1``
    (dimensionless) or ``s``. ``total`` says how the ``total`` row is formed from the
    variable rows, ``None`` when there is none.
    """

    per: str
    unit: str
    total: str | None
    description: str


# The one table of metrics (``smcsq list metrics``, the README's table, units).
METRIC_INFO: dict[str, MetricInfo] = {
    "rms_error": MetricInfo("state", "x", None, "RMS of e = y - x_d over the run"),
    "iae": MetricInfo("state", "x*s", "sum over states", "integral of |e| dt"),
    "max_abs_error": MetricInfo("state", "x", None, "max |e|"),
    "nrms_error": MetricInfo("state", "1", None,
                             "rms_error / rms(x_d) (absent for a zero reference)"),
    "tracking_accuracy": MetricInfo(
        "state", "1", "sum over states",
        "thesis eq. 125 |(x_d - x)/x_d|, mean over samples with |x_d| >= tracking_guard "
        "max|x_d| (absent for a zero reference)"),
    "control_effort": MetricInfo("input", "x", "sum over inputs",
                                 "thesis eq. 123 (1/T) int |u_cmd| dt"),
    "applied_control_effort": MetricInfo("input", "x", "sum over inputs",
                                         "(1/T) int |u_applied| dt"),
    "chattering": MetricInfo("input", "x/s", "sum over inputs",
                             "total variation of u_cmd per second, sum |du| / T"),
    "peak_input": MetricInfo("input", "x", None, "max |u_cmd|"),
    "reaching_time": MetricInfo("sliding", "s", None,
                                "first time after which |s_i| <= sliding_band to the end "
                                "(inf if never)"),
    "steady_rms_s": MetricInfo("sliding", "x", "root of the sum of squares",
                               "RMS of s_i over the last (1 - steady_from) of the run"),
    "rms_s": MetricInfo("sliding", "x", None, "RMS of s_i over the run"),
    "estimation_error_rms": MetricInfo(
        "state", "x", None, "RMS of x - x_hat, the estimator's error (controllers with an "
        "estimator only; over the run, or metrics.window)"),
    "detection_time": MetricInfo(
        "run", "s", "the run", "time from the failure's onset to the detector's alarm "
        "(reconfigure: {detect: ...}; only runs with a failure and an alarm)"),
    "alarm_time": MetricInfo("run", "s", "the run",
                             "when the detector raised its alarm (only runs with one)"),
    "isolated_input": MetricInfo("run", "1", "the run",
                                 "the input the alarm isolated, 1-based (0: no alarm)"),
    "false_alarm": MetricInfo("run", "1", "the run",
                              "1 if the alarm came with no failure, before it, or named "
                              "an input that did not fail"),
    "missed_detection": MetricInfo("run", "1", "the run",
                                   "1 if an input failed and no alarm came (only runs "
                                   "with a failure)"),
    "diverged": MetricInfo("run", "1", "the run", "1 if the run diverged, else 0"),
    "simulated_time": MetricInfo("run", "s", "the run",
                                 "time simulated (up to the divergence)"),
    "divergence_time": MetricInfo("run", "s", "the run",
                                  "when the run diverged (only for diverged runs)"),
    "left_data_range": MetricInfo("run", "1", "the run",
                                  "1 if a nonlinear plant's run was stopped where it left "
                                  "the tables' data range (only such runs; the variable: "
                                  "manifest divergence_state, divergence_reason)"),
}

# Every metric name controller_rows can write (sweep files refer to them).
METRIC_NAMES = tuple(METRIC_INFO)


# Facts about the whole run: never windowed. ``left_data_range`` (1, with the variable
# that left) is written for a nonlinear plant's run stopped at the edge of its tables
# (smcsq.simulation.nonlinear; results.scenario_metrics).
RUN_METRICS = ("diverged", "simulated_time", "divergence_time", "left_data_range",
               "detection_time", "alarm_time", "isolated_input", "false_alarm",
               "missed_detection")


def horizon(t: Array) -> float:
    return float(t[-1] - t[0]) if t.size > 1 else 0.0


def _uniform(t: Array) -> float | None:
    """The step of a uniform grid (None otherwise)."""
    dt = (t[-1] - t[0]) / (t.size - 1)
    if abs(t[1] - t[0] - dt) <= 1e-9 * dt and abs(t[-1] - t[-2] - dt) <= 1e-9 * dt:
        return float(dt)
    return None


# The kernels below take signals time-last, ``(..., k, N)`` (``_tl`` of the public
# layout): every reduction over time then runs along contiguous memory when the signal
# was read off the state samples (smcsq.simulation.trajectory lays signals out so), and sums and
# sums of squares are dot products (BLAS) rather than ufunc reductions -- a pass each.

def _tl(y: Array) -> Array:
    """The time-last view ``(..., k, N)`` of a signal ``(..., N, k)``."""
    return np.swapaxes(y, -1, -2)


def _sum(yT: Array) -> Array:
    """``sum_k y[..., k]`` along the (last) time axis, as a dot product with ones."""
    return np.vecdot(yT, np.ones(yT.shape[-1]))


def _integral(t: Array, yT: Array) -> Array:
    if t.size < 2:
        return np.zeros(yT.shape[:-1])
    dt = _uniform(t)
    if dt is not None:
        return dt * (_sum(yT) - 0.5 * (yT[..., 0] + yT[..., -1]))
    return np.trapezoid(yT, t, axis=-1)


def _time_mean(t: Array, yT: Array) -> Array:
    T = horizon(t)
    return _integral(t, yT) / T if T > 0 else np.asarray(yT[..., 0], dtype=float)


def _mean_square_tl(t: Array, yT: Array) -> Array:
    T = horizon(t)
    if t.size < 2 or T <= 0:
        return np.asarray(yT[..., 0] ** 2, dtype=float)
    dt = _uniform(t)
    if dt is None:
        return _time_mean(t, yT * yT)
    first, last = yT[..., 0], yT[..., -1]
    return dt * (np.vecdot(yT, yT) - 0.5 * (first * first + last * last)) / T


def _chattering(t: Array, uT: Array) -> Array:
    T = horizon(t)
    if T == 0:
        return np.zeros(uT.shape[:-1])
    return _sum(np.abs(np.diff(uT, axis=-1))) / T


def _reaching_time(t: Array, sT: Array, band: float) -> Array:
    outside = ~(np.abs(sT) <= band)
    n = t.size
    last = n - 1 - np.argmax(outside[..., ::-1], axis=-1)  # last sample outside
    never_outside = ~outside.any(axis=-1)
    after = t[np.minimum(last + 1, n - 1)]
    return np.where(never_outside, t[0], np.where(last == n - 1, math.inf, after))


def _first_from(t: Array, start: float) -> int:
    """The first sample at or after ``start``, with the rounding allowance of
    :func:`_in_window` (relative 1e-9, absolute below 1 s; an absolute 1e-12 s would be
    below one ulp of ``t`` beyond 4500 s)."""
    return int(np.searchsorted(t, start - 1e-9 * max(1.0, abs(start))))  # t increases


def _steady_rms(t: Array, sT: Array, steady_from: float) -> Array:
    start = t[0] + steady_from * horizon(t)
    first = _first_from(t, start)
    return np.sqrt(_mean_square_tl(t[first:], sT[..., first:]))


def integral(t: Array, y: Array) -> Array:
    """Trapezoidal ``int y dt`` along the time axis (a sum on the uniform output grid)."""
    return _integral(t, _tl(y))


def time_mean(t: Array, y: Array) -> Array:
    """``(1/T) int y dt``; the sample value when ``T = 0``."""
    return _time_mean(t, _tl(y))


def _mean_square(t: Array, y: Array) -> Array:
    """``(1/T) int y^2 dt`` per column without forming ``y^2`` (one pass)."""
    return _mean_square_tl(t, _tl(y))


def rms(t: Array, y: Array) -> Array:
    """Root mean square over time, ``sqrt((1/T) int y^2 dt)``."""
    return np.sqrt(_mean_square(t, y))


def detection_rows(t: Array, flag: Array, onset: float | None,
                   failed: tuple[int, ...]) -> list[Row]:
    """The detector's rows of one run from its flag (the isolated input's number, 0:
    none) sampled at ``t``: ``alarm_time``, ``detection_time`` (from ``onset``),
    ``isolated_input``, ``false_alarm``, ``missed_detection``."""
    raised = np.flatnonzero(flag > 0.5)
    rows: list[Row] = []
    if raised.size:
        k = int(raised[0])
        t_alarm, isolated = float(t[k]), round(float(flag[k]))
        rows.append(("total", "alarm_time", t_alarm))
        wrong = onset is None or t_alarm < onset or (isolated - 1) not in failed
        if onset is not None and not wrong:
            rows.append(("total", "detection_time", t_alarm - onset))
        rows += [("total", "isolated_input", float(isolated)),
                 ("total", "false_alarm", 1.0 if wrong else 0.0)]
    else:
        rows += [("total", "isolated_input", 0.0), ("total", "false_alarm", 0.0)]
    if onset is not None:
        rows.append(("total", "missed_detection", 0.0 if raised.size else 1.0))
    return rows


def estimation_rows(t: Array, error: Array, state_names: tuple[str, ...],
                    settings: MetricSettings) -> list[Row]:
    """``estimation_error_rms`` per state of ``error = x - x_hat`` (N, n): over the
    run, or ``settings.window``."""
    if settings.window is not None:
        keep = _in_window(t, settings.window)
        t, error = t[keep], error[keep]
    values = rms(t, error)
    return [(name, "estimation_error_rms", float(v))
            for name, v in zip(state_names, values, strict=True)]


def tracking_accuracy(x_ref: Array, x: Array, guard: float) -> Array:
    """Thesis eq. 125, ``|(x_d - x) / x_d|``, averaged over the samples where it is
    defined.

    The ratio is undefined where ``x_d`` crosses zero, so samples with
    ``|x_d| < guard * max|x_d|`` are left out; the mean (not the sum of eq. 125) makes
    the number independent of the sample step. NaN where ``x_d`` is identically zero
    (or so small, a peak of 1e-305 or less, that ``1 / (guard max|x_d|)`` overflows).
    """
    t = np.arange(x_ref.shape[-2], dtype=float)  # the grid does not enter eq. 125
    return ReferenceStats(t, x_ref, guard).tracking_accuracy(np.abs(x_ref - x))


def control_effort(t: Array, u: Array) -> Array:
    """Average control effort per input, thesis eq. 123: ``(1/T) int |u_j| dt``."""
    return time_mean(t, np.abs(u))


def chattering(t: Array, u: Array) -> Array:
    """Chattering index per input: ``sum_k |u_j(t_k+1) - u_j(t_k)| / T`` (total variation
    per unit time). Zero for a constant input; ``2 A * 2 f`` for a square wave of
    amplitude A and frequency f (it jumps by 2A, 2f times a second)."""
    return _chattering(t, _tl(u))


def reaching_time(t: Array, s: Array, band: float) -> Array:
    """First time after which ``|s_i|`` stays within ``band`` until the end; ``inf`` if
    it is outside the band at the last sample."""
    return _reaching_time(t, _tl(s), band)


def steady_rms(t: Array, s: Array, steady_from: float) -> Array:
    """RMS of each column over the last part of the run, ``t >= t0 + steady_from * T``."""
    return _steady_rms(t, _tl(s), steady_from)


class ReferenceStats:
    """What the metrics need of a reference over a time grid -- its RMS, and the weights
    ``1/|x_d|`` on the samples where eq. 125 is defined (0 elsewhere) -- computed once
    for every controller of a scenario (they share the reference).

    ``weights`` is time-last, ``(..., n, N)``."""

    def __init__(self, t: Array, x_ref: Array, guard: float):
        refT = _tl(x_ref)
        # max |x_d| without writing |x_d|: most states of a scenario have no reference,
        # and their rows are done with here (weights and count zero, not defined).
        peak = np.maximum(refT.max(axis=-1), -refT.min(axis=-1))
        # A reference whose guard threshold is below the smallest normal float (a peak
        # of 1e-305 or less) counts as zero: 1 / threshold would overflow.
        self.defined = guard * peak >= np.finfo(float).tiny
        self.rms = np.sqrt(_mean_square_tl(t, refT))
        # Every row (no copies), or the rows of the references that are not zero.
        every = bool(self.defined.all())
        rows = slice(None) if every else np.nonzero(self.defined)
        # Kept: |x_d| >= guard max|x_d|; 1 / max(|x_d|, threshold) is finite (the guard
        # is positive) and zero off the kept samples (no np.where: a pass of its own).
        mag = np.abs(refT[rows])
        threshold = guard * peak[rows][..., None]
        keep = mag >= threshold
        bound = np.maximum(mag, threshold, out=mag)
        weights = np.divide(keep, bound, out=bound)
        count = np.count_nonzero(keep, axis=-1)
        if every:
            self.weights, self.count = weights, count
        else:
            self.weights = np.zeros(refT.shape)
            self.count = np.zeros(peak.shape, dtype=np.intp)
            self.weights[rows], self.count[rows] = weights, count

    def tracking_accuracy(self, abs_e: Array) -> Array:
        """From ``|e|`` ``(..., N, n)``."""
        return self._accuracy(_tl(abs_e))

    def _accuracy(self, abs_eT: Array) -> Array:
        total = np.vecdot(abs_eT, self.weights)
        return np.where(self.defined, total / np.maximum(self.count, 1), math.nan)


_CACHED_GRIDS = 64  # grids a cache keeps (a diverged controller's run is a shorter grid)


def reference_cache(references: object) -> dict:
    """A cache of reference statistics for one scenario's reference signals
    ``references`` (a description of them, kept for the reader): shared by its
    controllers and its Monte Carlo realisations on the same grid.

    It lives as long as the caller keeps it -- never across scenarios: the reference is
    read off each loop's exosystem states, whose step matrix differs from loop to loop
    in the last bits, so statistics shared between scenarios (or sweep points) would
    make a result depend on what ran before it in the process."""
    return {"key": references, "stats": {}}


def _grid_key(t: Array, guard: float) -> tuple:
    return (t.size, float(t[0]), float(t[-1]), guard)


def _cached_reference(t: Array, guard: float, cache: dict | None) -> ReferenceStats | None:
    """The statistics ``cache`` holds for this grid, if any."""
    return None if cache is None else cache["stats"].get(_grid_key(t, guard))


def _reference(t: Array, x_ref: Array, guard: float, cache: dict | None) -> ReferenceStats:
    """The reference's statistics, from ``cache`` when it holds them for this grid."""
    if cache is None or x_ref.ndim != 2:
        return ReferenceStats(t, x_ref, guard)
    kept = cache["stats"]
    key = _grid_key(t, guard)
    stats = kept.get(key)
    if stats is None:
        if len(kept) >= _CACHED_GRIDS:
            kept.clear()
        stats = kept[key] = ReferenceStats(t, x_ref, guard)
    return stats


def _values(t: Array, e: Array, x_ref: Array, u_cmd: Array, u_applied: Array,
            s: Array | None, settings: MetricSettings, cache: dict | None = None
            ) -> dict[str, Array]:
    """Every metric's values (leading batch axes kept), keyed by metric name: each
    signal is read once for its absolute value, and every sum is a dot product along
    the time axis (the time-last kernels above)."""
    ref = _reference(t, x_ref, settings.tracking_guard, cache)
    eT = _tl(e)
    rms_e = np.sqrt(_mean_square_tl(t, eT))
    abs_e = np.abs(eT)
    with np.errstate(divide="ignore", invalid="ignore"):
        nrms = np.where(ref.rms > 0, rms_e / ref.rms, math.nan)
    abs_cmd = np.abs(_tl(u_cmd))
    effort = _time_mean(t, abs_cmd)
    out = {"rms_error": rms_e, "iae": _integral(t, abs_e), "max_abs_error": abs_e.max(axis=-1),
           "nrms_error": nrms * np.ones_like(rms_e),
           "tracking_accuracy": ref._accuracy(abs_e) * np.ones_like(rms_e),
           "control_effort": effort,
           # The same signal when no actuator element acts (the read-out shares it).
           "applied_control_effort": effort if u_applied is u_cmd
           else _time_mean(t, np.abs(_tl(u_applied))),
           "chattering": _chattering(t, _tl(u_cmd)), "peak_input": abs_cmd.max(axis=-1)}
    if s is not None:
        sT = _tl(s)
        out["reaching_time"] = _reaching_time(t, sT, settings.sliding_band)
        out["steady_rms_s"] = _steady_rms(t, sT, settings.steady_from)
        out["rms_s"] = np.sqrt(_mean_square_tl(t, sT))
    return out


# Samples per chunk of :func:`streamed_values`: a cart-3 chunk's state samples and
# signals (~0.8 and ~1.3 MB) stay in a core's cache between the product and the sums.
_CHUNK = 8192


def streamed_values(t: Array, z: Array, rows: dict[str, Array | None], ref: ReferenceStats,
                    settings: MetricSettings) -> dict[str, Array] | None:
    """:func:`_values` of one run read off its state samples ``z`` (N, Z) through the
    read-out rows (``error``, ``u_cmd``, ``u_applied`` -- None when it is ``u_cmd`` --
    and ``s``, None for a law without one), chunk by chunk: the signals are never
    formed whole, each chunk's product and sums run in cache. The same formulas as
    :func:`_values`, with the sums over time added up chunk by chunk (the values agree
    to rounding). ``ref``: the reference's statistics on this grid. None where the
    shortcut does not apply (a non-uniform grid, a run shorter than two samples or of
    zero length in time)."""
    n = t.size
    T = horizon(t)
    dt = _uniform(t) if n >= 2 else None
    if dt is None or T <= 0:
        return None
    s_rows = rows["s"]
    first_steady = 0
    dt_steady = None
    if s_rows is not None:
        start = t[0] + settings.steady_from * T
        first_steady = _first_from(t, start)
        if n - first_steady >= 2:
            dt_steady = _uniform(t[first_steady:])
            if dt_steady is None or horizon(t[first_steady:]) <= 0:
                return None
    blocks = [rows["error"], rows["u_cmd"]] + [r for r in (rows["u_applied"], s_rows)
                                               if r is not None]
    R = np.vstack(blocks)
    nu = rows["u_cmd"].shape[0]
    sums = _StreamSums(rows["error"].shape[0], nu, 0 if rows["u_applied"] is None else nu,
                       None if s_rows is None else s_rows.shape[0], ref.weights,
                       settings.sliding_band, first_steady, n)
    for a in range(0, n, _CHUNK):
        b = min(n, a + _CHUNK)
        sums.add(R @ z[a:b].T, a, b)  # (K, chunk), time-last and contiguous
    return sums.values(t, dt, T, ref, dt_steady)


class _StreamSums:
    """The running sums of :func:`streamed_values` over a run's chunks: of ``e^2``,
    ``|e|``, the accuracy weights times ``|e|``, ``|u|``, ``|du|``, ``|u_applied|``,
    ``s^2`` (and from the steady part's first sample), the peaks, and the last sample
    outside the sliding band; and the first and last samples of every signal. The
    signals are stacked ``[e (ne); u (nu); u_applied (na); s (ns)]`` (``ns`` None: the
    law has no sliding variable)."""

    def __init__(self, ne: int, nu: int, na: int, ns: int | None, weights: Array,
                 band: float, first_steady: int, n: int):
        self.ke, self.ku, self.ka = ne, ne + nu, ne + nu + na
        self.sliding = ns is not None
        ns = ns or 0
        self.na, self.weights, self.band = na, weights, band
        self.first_steady, self.n = first_steady, n
        self.sq_e, self.abs_e_sum, self.max_e, self.acc = (np.zeros(ne) for _ in range(4))
        self.abs_u_sum, self.max_u, self.tv_u, self.abs_a_sum = (np.zeros(nu)
                                                                 for _ in range(4))
        self.sq_s, self.sq_steady, self.s_steady_first = (np.zeros(ns) for _ in range(3))
        self.last_out = np.full(ns, -1)
        self.prev_u: Array | None = None
        self.ones = np.ones(min(n, _CHUNK))
        self.first = self.last = np.zeros(0)

    def add(self, sig: Array, a: int, b: int) -> None:
        """The chunk ``sig`` of samples ``a .. b - 1``."""
        m, ones = b - a, self.ones
        e, u = sig[:self.ke], sig[self.ke:self.ku]
        self.sq_e += np.vecdot(e, e)
        ae = np.abs(e)
        self.abs_e_sum += np.vecdot(ae, ones[:m])  # _sum, with one vector of ones
        np.maximum(self.max_e, ae.max(axis=-1), out=self.max_e)
        self.acc += np.vecdot(ae, self.weights[..., a:b])
        au = np.abs(u)
        self.abs_u_sum += np.vecdot(au, ones[:m])
        np.maximum(self.max_u, au.max(axis=-1), out=self.max_u)
        self.tv_u += np.vecdot(np.abs(np.diff(u, axis=-1)), ones[:m - 1])
        if self.prev_u is not None:
            self.tv_u += np.abs(u[:, 0] - self.prev_u)
        self.prev_u = u[:, -1].copy()
        if self.na:
            self.abs_a_sum += np.vecdot(np.abs(sig[self.ku:self.ka]), ones[:m])
        if self.sliding:
            self._add_sliding(sig[self.ka:], a, b)
        if a == 0:
            self.first = sig[:, 0].copy()
        if b == self.n:
            self.last = sig[:, -1].copy()

    def _add_sliding(self, sv: Array, a: int, b: int) -> None:
        self.sq_s += np.vecdot(sv, sv)
        first_steady = self.first_steady
        if b > first_steady:
            tail = sv[:, max(0, first_steady - a):]
            self.sq_steady += np.vecdot(tail, tail)
            if a <= first_steady:
                self.s_steady_first = tail[:, 0].copy()
        outside = ~(np.abs(sv) <= self.band)
        hit = outside.any(axis=-1)
        if hit.any():
            last = a + (b - a) - 1 - np.argmax(outside[:, ::-1], axis=-1)
            self.last_out = np.where(hit, last, self.last_out)

    def values(self, t: Array, dt: float, T: float, ref: ReferenceStats,
               dt_steady: float | None) -> dict[str, Array]:
        """The metrics from the sums (trapezoidal ends: half the first and last
        samples off each sum), as :func:`_values` gives them."""
        ke, ku, ka, first, last = self.ke, self.ku, self.ka, self.first, self.last
        e0, e1 = first[:ke], last[:ke]
        u0, u1 = np.abs(first[ke:ku]), np.abs(last[ke:ku])
        rms_e = np.sqrt(dt * (self.sq_e - 0.5 * (e0 * e0 + e1 * e1)) / T)
        with np.errstate(divide="ignore", invalid="ignore"):
            nrms = np.where(ref.rms > 0, rms_e / ref.rms, math.nan)
        effort = dt * (self.abs_u_sum - 0.5 * (u0 + u1)) / T
        if self.na:
            a0, a1 = np.abs(first[ku:ka]), np.abs(last[ku:ka])
            applied = dt * (self.abs_a_sum - 0.5 * (a0 + a1)) / T
        else:
            applied = effort
        out = {"rms_error": rms_e,
               "iae": dt * (self.abs_e_sum - 0.5 * (np.abs(e0) + np.abs(e1))),
               "max_abs_error": self.max_e, "nrms_error": nrms * np.ones_like(rms_e),
               "tracking_accuracy": np.where(ref.defined,
                                             self.acc / np.maximum(ref.count, 1),
                                             math.nan) * np.ones_like(rms_e),
               "control_effort": effort, "applied_control_effort": applied,
               "chattering": self.tv_u / T, "peak_input": self.max_u}
        if self.sliding:
            out.update(self._sliding_values(t, dt, T, dt_steady))
        return out

    def _sliding_values(self, t: Array, dt: float, T: float, dt_steady: float | None
                        ) -> dict[str, Array]:
        n, last_out = self.n, self.last_out
        s0, s1 = self.first[self.ka:], self.last[self.ka:]
        out = {"reaching_time": np.where(last_out < 0, t[0], np.where(
            last_out == n - 1, math.inf, t[np.minimum(last_out + 1, n - 1)]))}
        if dt_steady is None:  # the steady part is one sample
            out["steady_rms_s"] = np.sqrt(s1 * s1)
        else:
            ss0 = self.s_steady_first
            out["steady_rms_s"] = np.sqrt(dt_steady * (self.sq_steady - 0.5 * (
                ss0 * ss0 + s1 * s1)) / horizon(t[self.first_steady:]))
        out["rms_s"] = np.sqrt(dt * (self.sq_s - 0.5 * (s0 * s0 + s1 * s1)) / T)
        return out


def streamed_rows(t: Array, z: Array, rows: dict[str, Array | None],
                  x_ref: Callable[[], Array], state_names: tuple[str, ...],
                  input_names: tuple[str, ...], settings: MetricSettings, diverged: bool,
                  divergence_time: float | None, cache: dict | None) -> list[Row] | None:
    """:func:`run_rows` of one run through :func:`streamed_values`, or None where that
    does not apply (also with metric windows). ``x_ref()`` gives the reference signal,
    asked for only when ``cache`` lacks its statistics on this grid."""
    if settings.window is not None or settings.windows or settings.metric_windows:
        return None
    if t.size < 2 or _uniform(t) is None or horizon(t) <= 0:
        return None
    stats = _cached_reference(t, settings.tracking_guard, cache)
    if stats is None:
        stats = _reference(t, x_ref(), settings.tracking_guard, cache)
    v = streamed_values(t, z, rows, stats, settings)
    if v is None:
        return None
    return _emit(v, (), state_names, input_names, horizon(t), diverged, divergence_time)


_PER_STATE = ("rms_error", "iae", "max_abs_error", "nrms_error", "tracking_accuracy")
_PER_INPUT = ("control_effort", "applied_control_effort", "chattering", "peak_input")
_PER_S = ("reaching_time", "steady_rms_s", "rms_s")


def _emit(v: dict[str, Array], b: tuple[int, ...], state_names: tuple[str, ...],
          input_names: tuple[str, ...], horizon_s: float, diverged: bool,
          divergence_time: float | None) -> list[Row]:
    """The rows of one run (index ``b`` into the batch axes of ``v``)."""
    rows: list[Row] = []
    state = {m: v[m][b] for m in _PER_STATE}
    for k, name in enumerate(state_names):
        for metric in _PER_STATE:
            value = state[metric][k]
            if math.isfinite(value):
                rows.append((name, metric, float(value)))
    inputs = {m: v[m][b] for m in _PER_INPUT}
    for j, name in enumerate(input_names):
        for metric in _PER_INPUT:
            rows.append((name, metric, float(inputs[metric][j])))
    for metric in ("control_effort", "applied_control_effort", "chattering"):
        rows.append(("total", metric, float(np.sum(inputs[metric]))))
    rows.append(("total", "iae", float(np.sum(state["iae"]))))
    acc = state["tracking_accuracy"]
    if np.any(np.isfinite(acc)):
        rows.append(("total", "tracking_accuracy", float(np.nansum(acc))))
    if "rms_s" in v:
        s_vals = {m: v[m][b] for m in _PER_S}
        for i in range(s_vals["rms_s"].shape[-1]):
            for metric in _PER_S:
                rows.append((f"s{i + 1}", metric, float(s_vals[metric][i])))
        rows.append(("total", "steady_rms_s",
                     float(np.sqrt(np.sum(s_vals["steady_rms_s"] ** 2)))))
    rows.append(("total", "diverged", 1.0 if diverged else 0.0))
    rows.append(("total", "simulated_time", horizon_s))
    if diverged and divergence_time is not None:
        rows.append(("total", "divergence_time", float(divergence_time)))
    return rows


def controller_rows(t: Array, y: Array | None, x_ref: Array, u_cmd: Array, u_applied: Array,
                    s: Array | None, state_names: tuple[str, ...],
                    input_names: tuple[str, ...], settings: MetricSettings, diverged: bool,
                    divergence_time: float | None, error: Array | None = None,
                    cache: dict | None = None) -> list[Row]:
    """All metric rows of one controller's run, ``(variable, metric, value)``.

    ``error`` is ``y - x_ref`` when the caller has it already; ``cache`` keeps the
    reference's statistics for the next controller of the scenario."""
    e = _error(y, x_ref, error)
    v = _values(t, e, x_ref, u_cmd, u_applied, s, settings, cache)
    return _emit(v, (), state_names, input_names, horizon(t), diverged, divergence_time)


def _error(y: Array | None, x_ref: Array, error: Array | None) -> Array:
    """``y - x_ref``, or ``error`` when the caller has it already (then ``y`` may be
    None)."""
    if error is not None:
        return error
    assert y is not None
    return y - x_ref


def _in_window(t: Array, window: tuple[float, float]) -> Array:
    """Indices of the samples in ``[t0, t1]`` (with a rounding allowance)."""
    t0, t1 = window
    tol = 1e-9 * max(1.0, abs(t1))
    return np.flatnonzero((t >= t0 - tol) & (t <= t1 + tol))


def batch_rows(t: Array, error: Array, x_ref: Array, u_cmd: Array, u_applied: Array,
               s: Array | None, state_names: tuple[str, ...], input_names: tuple[str, ...],
               settings: MetricSettings) -> list[list[Row]]:
    """:func:`run_rows` for a batch of runs of equal length that did not diverge:
    ``error``, ``u_cmd``, ``u_applied`` and ``s`` are (B, N, k); ``x_ref`` is shared
    (N, n) or per run. One list of rows per run, as :func:`run_rows` gives each."""
    batch = error.shape[0]

    def over(window: tuple[float, float] | None, drop_run: bool) -> list[list[Row]]:
        k = slice(None) if window is None else _in_window(t, window)
        tk = t[k]
        if tk.size < 2:
            return [[] for _ in range(batch)]
        uc = u_cmd[:, k]
        ua = uc if u_applied is u_cmd else u_applied[:, k]
        v = _values(tk, error[:, k], x_ref[..., k, :], uc, ua, None if s is None else s[:, k],
                    settings)
        out = [_emit(v, (b,), state_names, input_names, horizon(tk), False, None)
               for b in range(batch)]
        return [[r for r in rows if r[1] not in RUN_METRICS] for rows in out] if (
            drop_run) else out

    return _windowed(over, settings, batch)


def _windowed(over, settings: MetricSettings, batch: int) -> list[list[Row]]:
    """Rows over ``settings``' windows (see :func:`run_rows`), for every run of a batch:
    ``over(window, drop_run)`` gives each run's rows over a window."""
    whole = over(None, False)
    if settings.window is None and not settings.metric_windows and not settings.windows:
        return whole
    base = over(settings.window, True) if settings.window is not None else [
        [r for r in rows if r[1] not in RUN_METRICS] for rows in whole]
    out = [list(rows) for rows in base]
    for metric, window in settings.metric_windows:
        extra = over(window, True)
        out = [[r for r in rows if r[1] != metric] + [r for r in ex if r[1] == metric]
               for rows, ex in zip(out, extra, strict=True)]
    for name, window in settings.windows:
        extra = over(window, True)
        out = [rows + [(v, f"{m}@{name}", val) for v, m, val in ex]
               for rows, ex in zip(out, extra, strict=True)]
    return [rows + [r for r in full if r[1] in RUN_METRICS]
            for rows, full in zip(out, whole, strict=True)]


def run_rows(t: Array, y: Array | None, x_ref: Array, u_cmd: Array, u_applied: Array,
             s: Array | None, state_names: tuple[str, ...], input_names: tuple[str, ...],
             settings: MetricSettings, diverged: bool, divergence_time: float | None,
             error: Array | None = None, cache: dict | None = None) -> list[Row]:
    """:func:`controller_rows` over the windows of ``settings``.

    Every metric covers ``settings.window`` (default the run), a metric listed in
    ``settings.metric_windows`` its own window, and each named window of
    ``settings.windows`` adds every metric again as ``<metric>@<name>``. The run facts
    (``diverged``, ``simulated_time``, ``divergence_time``) always cover the run. A
    window that a diverged run does not reach gives no rows.
    """
    e = _error(y, x_ref, error)

    def over(window: tuple[float, float] | None, drop_run: bool) -> list[list[Row]]:
        if window is None:
            rows = controller_rows(t, y, x_ref, u_cmd, u_applied, s, state_names,
                                   input_names, settings, diverged, divergence_time, e, cache)
            return [[r for r in rows if r[1] not in RUN_METRICS] if drop_run else rows]
        k = _in_window(t, window)
        if k.size < 2:
            return [[]]
        u = u_cmd[k]
        rows = controller_rows(t[k], None, x_ref[k], u, u if u_applied is u_cmd
                               else u_applied[k], None if s is None else s[k], state_names,
                               input_names, settings, diverged, divergence_time, e[k],
                               cache)
        return [[r for r in rows if r[1] not in RUN_METRICS]]

    return _windowed(over, settings, 1)[0]
