"""Performance metrics (design notes section 6). Pure functions of sampled signals.

Time integrals use the trapezoidal rule *with* the time vector (the thesis's
``trapz(y)`` without it assumed unit spacing). ``T`` is the simulated horizon
``t[-1] - t[0]``; for a diverged run that is the time until divergence.
"""

from __future__ import annotations

import math

import numpy as np

from .spec import Array, MetricSettings

Row = tuple[str, str, float]  # (variable, metric, value)

# Every metric name controller_rows can write (sweep files refer to them).
METRIC_NAMES = ("rms_error", "iae", "max_abs_error", "nrms_error", "tracking_accuracy",
                "control_effort", "applied_control_effort", "chattering", "peak_input",
                "reaching_time", "steady_rms_s", "rms_s", "diverged", "simulated_time",
                "divergence_time", "left_data_range")


# Facts about the whole run: never windowed. ``left_data_range`` (1, with the variable
# that left) is written for a nonlinear plant's run stopped at the edge of its tables
# (smcsq.nonlinear; results.scenario_metrics).
RUN_METRICS = ("diverged", "simulated_time", "divergence_time", "left_data_range")


def horizon(t: Array) -> float:
    return float(t[-1] - t[0]) if t.size > 1 else 0.0


def integral(t: Array, y: Array) -> Array:
    """Trapezoidal ``int y dt`` along axis 0 (a sum on the uniform output grid)."""
    if t.size < 2:
        return np.zeros(y.shape[1:])
    dt = (t[-1] - t[0]) / (t.size - 1)
    if abs(t[1] - t[0] - dt) <= 1e-9 * dt and abs(t[-1] - t[-2] - dt) <= 1e-9 * dt:
        return dt * (y.sum(axis=0) - 0.5 * (y[0] + y[-1]))
    return np.trapezoid(y, t, axis=0)


def time_mean(t: Array, y: Array) -> Array:
    """``(1/T) int y dt``; the sample value when ``T = 0``."""
    T = horizon(t)
    return integral(t, y) / T if T > 0 else np.asarray(y[0], dtype=float)


def rms(t: Array, y: Array) -> Array:
    """Root mean square over time, ``sqrt((1/T) int y^2 dt)``."""
    return np.sqrt(time_mean(t, y * y))


def tracking_accuracy(x_ref: Array, x: Array, guard: float) -> Array:
    """Thesis eq. 125, ``|(x_d - x) / x_d|``, averaged over the samples where it is
    defined.

    The ratio is undefined where ``x_d`` crosses zero, so samples with
    ``|x_d| < guard * max|x_d|`` are left out; the mean (not the sum of eq. 125) makes
    the number independent of the sample step. NaN where ``x_d`` is identically zero.
    """
    mag = np.abs(x_ref)
    peak = mag.max(axis=0)
    keep = (mag >= guard * peak) & (peak > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(keep, np.abs(x_ref - x) / mag, 0.0)
    count = keep.sum(axis=0)
    return np.where(peak > 0, ratio.sum(axis=0) / np.maximum(count, 1), math.nan)


def control_effort(t: Array, u: Array) -> Array:
    """Average control effort per input, thesis eq. 123: ``(1/T) int |u_j| dt``."""
    return time_mean(t, np.abs(u))


def chattering(t: Array, u: Array) -> Array:
    """Chattering index per input: ``sum_k |u_j(t_k+1) - u_j(t_k)| / T`` (total variation
    per unit time). Zero for a constant input; ``2 A * 2 f`` for a square wave of
    amplitude A and frequency f (it jumps by 2A, 2f times a second)."""
    T = horizon(t)
    if T == 0:
        return np.zeros(u.shape[1])
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0) / T


def reaching_time(t: Array, s: Array, band: float) -> Array:
    """First time after which ``|s_i|`` stays within ``band`` until the end; ``inf`` if
    it is outside the band at the last sample."""
    out = np.empty(s.shape[1])
    for i in range(s.shape[1]):
        outside = np.flatnonzero(~(np.abs(s[:, i]) <= band))
        if outside.size == 0:
            out[i] = t[0]
        elif outside[-1] == t.size - 1:
            out[i] = math.inf
        else:
            out[i] = t[outside[-1] + 1]
    return out


def steady_rms(t: Array, s: Array, steady_from: float) -> Array:
    """RMS of each column over the last part of the run, ``t >= t0 + steady_from * T``."""
    start = t[0] + steady_from * horizon(t)
    keep = t >= start - 1e-12
    return rms(t[keep], s[keep])


def controller_rows(t: Array, y: Array, x_ref: Array, u_cmd: Array, u_applied: Array,
                    s: Array | None, state_names: tuple[str, ...],
                    input_names: tuple[str, ...], settings: MetricSettings, diverged: bool,
                    divergence_time: float | None) -> list[Row]:
    """All metric rows of one controller's run, ``(variable, metric, value)``."""
    rows: list[Row] = []
    e = y - x_ref
    per_state = {
        "rms_error": rms(t, e),
        "iae": integral(t, np.abs(e)),
        "max_abs_error": np.max(np.abs(e), axis=0),
    }
    ref_rms = rms(t, x_ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_state["nrms_error"] = np.where(ref_rms > 0, per_state["rms_error"] / ref_rms,
                                           math.nan)
    per_state["tracking_accuracy"] = tracking_accuracy(x_ref, y, settings.tracking_guard)
    for k, name in enumerate(state_names):
        for metric, values in per_state.items():
            if math.isfinite(values[k]):
                rows.append((name, metric, float(values[k])))
    per_input = {
        "control_effort": control_effort(t, u_cmd),
        "applied_control_effort": control_effort(t, u_applied),
        "chattering": chattering(t, u_cmd),
        "peak_input": np.max(np.abs(u_cmd), axis=0),
    }
    for j, name in enumerate(input_names):
        for metric, values in per_input.items():
            rows.append((name, metric, float(values[j])))
    for metric in ("control_effort", "applied_control_effort", "chattering"):
        rows.append(("total", metric, float(np.sum(per_input[metric]))))
    rows.append(("total", "iae", float(np.sum(per_state["iae"]))))
    acc = per_state["tracking_accuracy"]
    if np.any(np.isfinite(acc)):
        rows.append(("total", "tracking_accuracy", float(np.nansum(acc))))
    if s is not None:
        reach = reaching_time(t, s, settings.sliding_band)
        steady = steady_rms(t, s, settings.steady_from)
        for i in range(s.shape[1]):
            rows.append((f"s{i + 1}", "reaching_time", float(reach[i])))
            rows.append((f"s{i + 1}", "steady_rms_s", float(steady[i])))
            rows.append((f"s{i + 1}", "rms_s", float(rms(t, s[:, i:i + 1])[0])))
        rows.append(("total", "steady_rms_s", float(np.sqrt(np.sum(steady ** 2)))))
    rows.append(("total", "diverged", 1.0 if diverged else 0.0))
    rows.append(("total", "simulated_time", horizon(t)))
    if diverged and divergence_time is not None:
        rows.append(("total", "divergence_time", float(divergence_time)))
    return rows


def _in_window(t: Array, window: tuple[float, float]) -> Array:
    """Indices of the samples in ``[t0, t1]`` (with a rounding allowance)."""
    t0, t1 = window
    tol = 1e-9 * max(1.0, abs(t1))
    return np.flatnonzero((t >= t0 - tol) & (t <= t1 + tol))


def run_rows(t: Array, y: Array, x_ref: Array, u_cmd: Array, u_applied: Array,
             s: Array | None, state_names: tuple[str, ...], input_names: tuple[str, ...],
             settings: MetricSettings, diverged: bool, divergence_time: float | None
             ) -> list[Row]:
    """:func:`controller_rows` over the windows of ``settings``.

    Every metric covers ``settings.window`` (default the run), a metric listed in
    ``settings.metric_windows`` its own window, and each named window of
    ``settings.windows`` adds every metric again as ``<metric>@<name>``. The run facts
    (``diverged``, ``simulated_time``, ``divergence_time``) always cover the run. A
    window that a diverged run does not reach gives no rows.
    """
    def over(window: tuple[float, float] | None) -> list[Row]:
        if window is None:
            return controller_rows(t, y, x_ref, u_cmd, u_applied, s, state_names,
                                   input_names, settings, diverged, divergence_time)
        k = _in_window(t, window)
        if k.size < 2:
            return []
        return [r for r in controller_rows(t[k], y[k], x_ref[k], u_cmd[k], u_applied[k],
                                           None if s is None else s[k], state_names,
                                           input_names, settings, diverged, divergence_time)
                if r[1] not in RUN_METRICS]

    if settings.window is None and not settings.metric_windows and not settings.windows:
        return over(None)
    whole = over(None)
    rows = [r for r in over(settings.window) if r[1] not in RUN_METRICS] if (
        settings.window is not None) else [r for r in whole if r[1] not in RUN_METRICS]
    for metric, window in settings.metric_windows:
        rows = [r for r in rows if r[1] != metric] + [r for r in over(window) if r[1] == metric]
    for name, window in settings.windows:
        rows += [(v, f"{m}@{name}", val) for v, m, val in over(window)]
    return rows + [r for r in whole if r[1] in RUN_METRICS]
