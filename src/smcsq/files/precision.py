"""The precision smcsq states for its metric files, and the one rule that compares two of
them at that precision.

Floating-point results depend on the summation order (BLAS kernels, blocking, threads,
SIMD width and libm differ between machines), and each loop amplifies rounding by its
own conditioning: the same scenario run on two machines gives metrics that agree to
1e-13 .. 1e-7 (relative), not bit for bit. Rounding the written numbers cannot hide that
(a value near a rounding boundary flips whatever the number of digits), so smcsq states
a precision per scenario instead (:data:`TOLERANCES`, each entry measured and justified
below) and applies one comparison, :func:`changed_cells`, in three places:

* a run (or sweep) that replaces a ``metrics.csv`` (or a sweep's ``sweep.csv`` and
  ``tables/*.csv``) keeps the previous file, byte for byte, when every value agrees with
  the new one at that precision (:func:`keep_if_unchanged`): the committed results of a
  fresh clone are left as they are by ``make run`` and ``make reproduce`` on any machine,
  and rewritten exactly when they changed;
* the test suite's golden comparison (``tests/test_golden.py``) is the same function, so
  a file that a run would rewrite is a file the tests report as changed;
* ``smcsq diff`` compares each result file at its scenario's precision unless
  ``--rtol``/``--atol`` are given (:func:`tolerance_for`).

Two numbers agree when ``|a - b| <= atol + rtol * |a|`` (``a`` the previous value), NaN
agrees with NaN and an infinity with the same infinity; text cells must be identical.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path

# Default for a scenario not listed (a user's own, or a new canonical scenario: give it an
# entry, a test insists).
RTOL = 1e-7
# Metrics that are exactly zero in exact arithmetic (a failed surface's applied effort,
# a zero reference's error, the exact law's s when it starts on the surface) come out as
# rounding residues: this absolute floor (the exact law's rms_s in msd_nonoptimal_input
# is 9.5e-11 as committed and 2.4e-10 with OpenBLAS's SSE kernels and numpy's baseline
# SIMD, where 1e-10 was once the floor).
ATOL = 1e-9
_WELL = 1e-8
# Each entry sits well above the rounding spread of its files and below the effect of a
# real change. ``benchmarks/golden_tolerances.py`` measures both: the spread as the
# largest relative change of a metric when the states and inputs are renumbered (every
# sum in another order, the mathematics unchanged), the effect as that of every gain
# changed by 1e-6 (relative); ``tests/test_golden.py`` re-checks both for one scenario of
# each class. Measured across machines (the committed files against a fresh run on
# another CPU): at most 7.5e-8 (aircraft_nonlinear_flight_path_small), below 1e-9 for
# most files.
TOLERANCES: dict[str, float] = {
    # Issue 27, configs/realistic/: the aircraft scenarios at 3 deg with servo limits, the
    # retuned designs (gains <= 1.3e2); many mode switches (limits, rate limits, sat
    # layers). Rounding spread 0 (linear) and <= 3.1e-11 (nonlinear) on this machine; the
    # 1e-6 gain change moves a metric by >= 3.8e-6 (linear), >= 3.9e-5 (nonlinear). The
    # spread of the failure scenarios' reconfigured reaching_time is not measurable by
    # renumbering (the redesigned law drops an input; benchmarks/golden_tolerances.py).
    "realistic_flight_path": 1e-7,
    "realistic_gust": 1e-7,
    "realistic_throttle_only": 1e-7,
    "realistic_elevator_failure": 1e-7,
    "realistic_nonlinear_flight_path": 1e-6,
    "realistic_nonlinear_gust": 1e-6,
    "realistic_nonlinear_throttle_only": 1e-6,
    "realistic_nonlinear_elevator_failure": 1e-6,
    # Mass-spring-damper, laws that converge: gains <= 1.1e4, gain rows within a factor
    # 2.2e2 of each other, inverted matrices with condition number <= 4.4; rounding
    # spread <= 1.8e-11, a 1e-6 gain change moves some metric by >= 9.4e-6.
    "msd_track_cart2": _WELL,
    "msd_track_cart3": _WELL,
    "msd_allocation_half_u1": _WELL,
    "msd_matched_disturbance_reaching": _WELL,
    "msd_nonoptimal_input": _WELL,
    # Tracking cart 1 or 4 the exact law diverges (zero dynamics at +27.7/s): the growth
    # to the threshold amplifies rounding to 5.2e-10 (gain rows 1.1e3 apart, TB condition
    # 97); the 1e-6 gain change moves the divergence by 0.11 (relative).
    "msd_track_cart1": 1e-7,
    "msd_track_cart4": 1e-7,
    # Aircraft, flight-path designs: gains 2.7e4, gain rows within 63 (throttle-only:
    # 8.4e3), B^T B condition 2.4e3; rounding spread <= 6.2e-11 with or without gusts,
    # limits and reaching laws; the 1e-6 gain change moves a metric by >= 1.8e-5.
    "aircraft_flight_path": _WELL,
    "aircraft_flight_path_limited": _WELL,
    "aircraft_gust": _WELL,
    "aircraft_gust_plant": _WELL,
    "aircraft_gust_reaching": _WELL,
    "aircraft_track_gamma_fp": _WELL,
    "aircraft_throttle_only": _WELL,
    # Tracking q, V_t or theta the heavily penalised throttle's gain row is 2.7e5, 3.6e4
    # and 1.8e7 times smaller than the elevator's (gains 3.2e5): a Riccati solution is
    # accurate to ~eps |X|, so that row -- and the throttle's metrics -- carry 1e-9 .. 1e-6
    # relative rounding (measured 1.9e-8 for q, 1.1e-6 for V_t, 2.5e-7 for theta). The
    # 1e-6 gain change moves a metric by 2.0e-5 in all three.
    "aircraft_track_q": 1e-6,
    "aircraft_track_V_t": 1e-5,
    "aircraft_track_theta": 1e-5,
    # Transport delays (gains as above, delays inside the loop): rounding spread 1.6e-10
    # (aircraft) and 3.4e-12 (mass-spring-damper), a 1e-6 gain change moves a metric by
    # >= 2.0e-5. The elevator failure with reconfiguration: 1.0e-10 with the states
    # renumbered (renumbering the inputs renames the reconfigured law's s components,
    # which unpermute_rows does not follow), a 1e-6 gain change moves a metric by 3.1e-5.
    "aircraft_actuator_delay": _WELL,
    "msd_input_delay": _WELL,
    "aircraft_elevator_failure": _WELL,
    # The nonlinear F-16 (exponential integrator on the re-linearised loop, table kinks
    # and data-range stops located by root finding): measured rounding spread / effect of
    # the 1e-6 gain change (the largest over metrics), benchmarks/golden_tolerances.py.
    # throttle-only 1.9e-12 / 2.0e-6, flight path 8.0e-12 / 8.8e-6; the small variants
    # 9.5e-9 (chattering 8.0e-8) / 5.1e-5 and 4.9e-9 / 2.6e-5. With the thesis's gust the
    # run stops where the table range is left, and the root-found stop time carries the
    # rounding: 8.3e-7 / 1.0e-5; its small variant 6.0e-8 with one renumbering but 7e-5 in
    # the squaring law's elevator chattering with another, and 1.7e-5 under OpenBLAS's
    # SSE kernels with numpy's baseline SIMD, so 1e-4 there: a 1e-5 gain change (4.7e-5)
    # cannot be told from rounding in this file, a 1e-4 change (1.9e-4) is caught.
    "aircraft_nonlinear_throttle_only": 1e-7,
    "aircraft_nonlinear_flight_path": 1e-7,
    "aircraft_nonlinear_throttle_only_small": 1e-6,
    "aircraft_nonlinear_flight_path_small": 1e-6,
    "aircraft_nonlinear_gust": 5e-6,
    "aircraft_nonlinear_gust_small": 1e-4,
    # The six-degree-of-freedom F-16 and its lateral block (issue 25): rounding spread 0 /
    # effect 3.1e-6 (f16_lateral_bank); the rudder failures 2.2e-6 for the gain change,
    # their spread unmeasurable as for aircraft_elevator_failure (renumbering the inputs
    # renames the reconfigured law's s components: its reaching time reads inf).
    "f16_lateral_bank": RTOL,
    "f16_rudder_failure": RTOL,
    "f16_rudder_stuck": RTOL,
    # The coordinated turn in turbulence (u_g, v_g, w_g): spread 1.1e-7 (the legacy law's
    # steady rms of s, which drifts out of the turn) / effect 2.4e-4.
    "f16_coordinated_turn": 1e-6,
    # Sweep tables: the tolerance of their worst point (same loops as above). The Q-weight
    # x gamma grid reaches weights of 1e11 where the exact law diverges: spread 4.3e-8,
    # a 1e-6 gain change moves its points by >= 4.3e-5.
    "msd_tracked_state": 1e-7,
    "aircraft_tracked_state": 1e-5,
    "msd_q_weight_gamma": 1e-6,
    # The delay sweep's points are msd_input_delay's loop with other delays; not measured
    # point by point yet, so the default.
    "msd_delay": RTOL,
    # Sensors and Kalman filters (issue 26): rounding spread 0 with the states renumbered
    # (benchmarks/golden_tolerances.py), a 1e-6 gain change moves a metric by 2.9e-5.
    "msd_kalman": _WELL,
    "msd_kalman_noise": _WELL,
    # The elevator failure detected by the controller (Kalman filters, the detector's
    # bank, plant-injected gusts): with the states renumbered 8.1e-9 (the nominal law's
    # diverging run), a 1e-6 gain change moves a metric by 1.6e-4; the no-failure twin
    # 4.4e-8 (an estimation error with states and inputs renumbered) and 5.2e-4.
    # Renumbering the inputs renames the reconfigured laws' s components, as for
    # aircraft_elevator_failure.
    # The realistic amplitude x Q-weight sweeps (issue 27): their thesis-design points
    # cycle between the elevator's stops, and the cycle's phase carries rounding: 2.0e-6
    # between this machine and the stand-in CPU (OpenBLAS Prescott kernels, NumPy without
    # AVX2/AVX-512); stated with a factor of five.
    # The conditional anti-windup's on/off rule at the amplitudes where the law no longer
    # tracks makes the flight-path sweep's worst point move by 6.4e-4 (a command's peak
    # over the stop) there.
    "realistic_flight_path_amplitude": 5e-3,
    "realistic_gust_amplitude": 1e-5,
    "realistic_nonlinear_flight_path_amplitude": 1e-5,
    "realistic_throttle_only_amplitude": 1e-5,
    # After the elevator fails, the reconfigured law rides the throttle's stops: the share
    # of its commanded throttle that is delivered moved by 9.8e-5 on the stand-in CPU.
    "realistic_elevator_failure_amplitude": 5e-3,
    # The realistic tracked-state sweeps did not move beyond the default on the stand-in.
    "realistic_tracked_state": RTOL,
    "realistic_nonlinear_tracked_state": RTOL,
    "aircraft_elevator_failure_detected": 1e-7,
    "aircraft_elevator_failure_detected_twin": 1e-6,
    # The six-degree-of-freedom rudder failure, detected: renumbering the inputs spreads
    # 8.6e-10 (the nonlinear model fixes the state order; a reconfigured law's s rows are
    # not comparable under renumbering), a 1e-6 gain change moves 2.2e-6.
    "f16_rudder_failure_detected": RTOL,
    "f16_rudder_failure_detected_twin": RTOL,
}
# A sampled sign law flips on the rounding of s ~ 0, so its runs are not reproducible
# pointwise across platforms: they are compared on invariants with a loose tolerance
# (and their other metrics not at all).
SWITCHING_INVARIANTS = frozenset({"rms_error", "iae", "max_abs_error", "control_effort",
                                  "applied_control_effort", "rms_s", "steady_rms_s",
                                  "diverged"})
SWITCHING_RTOL = 0.05
SWITCHING_ATOL = 1e-4

# rtol, atol of one row of a table, or None to leave the row out of the comparison.
RowTolerance = Callable[[list[str]], "tuple[float, float] | None"]


def tolerance(name: str) -> tuple[float, float]:
    """``(rtol, atol)`` stated for the metric files of scenario (or sweep) ``name``."""
    return TOLERANCES.get(name, RTOL), ATOL


def tolerance_for(path: Path) -> tuple[float, float]:
    """The precision of a result file by where it lies: a run's files by their folder
    (``<scenario>/metrics.csv``), a sweep's by the sweep's folder
    (``<sweep>/tables/*.csv``, ``<sweep>/sweep.csv``, ``<sweep>/points/...``)."""
    parts = Path(path).parts[:-1]
    for name in reversed(parts):  # the innermost folder named after a known scenario
        if name in TOLERANCES:
            return tolerance(name)
    return tolerance(parts[-1] if parts else "")


def switching_controllers(controllers: Iterable[object]) -> frozenset[str]:
    """Names of the controllers (spec entries) that use the discontinuous sign law."""
    return frozenset(c.name for c in controllers  # type: ignore[attr-defined]
                     if c.reaching is not None and c.reaching.function == "sign"  # type: ignore[attr-defined]
                     and c.reaching.eta > 0)  # type: ignore[attr-defined]


def metrics_tolerance(name: str, switching: Iterable[str] = ()) -> RowTolerance:
    """The per-row rule for a ``metrics.csv`` (columns scenario, controller, variable,
    metric, value[, unit]) of scenario ``name``: sign-law controllers on their
    invariants only, at the loose tolerance."""
    rtol, atol = tolerance(name)
    loose = frozenset(switching)

    def rule(row: list[str]) -> tuple[float, float] | None:
        if len(row) > 3 and row[1] in loose:
            return (SWITCHING_RTOL, SWITCHING_ATOL) if row[3] in SWITCHING_INVARIANTS else None
        return rtol, atol

    return rule


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def cells_agree(a: str, b: str, rtol: float, atol: float) -> bool:
    """Two CSV cells agree: the same text, or numbers within ``atol + rtol * |a|``."""
    if a == b:
        return True
    x, y = _number(a), _number(b)
    if x is None or y is None:
        return False
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    if math.isinf(x) or math.isinf(y):
        return x == y
    return abs(x - y) <= atol + rtol * abs(x)


def _rows(path: Path) -> list[list[str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.reader(fh))


def _keyed(rows: list[list[str]], numeric: set[int]) -> dict[tuple, list[str]]:
    """Rows by key: their cells outside the ``numeric`` columns, and a counter among
    rows of equal key (so a time series' i-th row of controller X meets its i-th)."""
    out: dict[tuple, list[str]] = {}
    seen: dict[tuple, int] = {}
    for row in rows:
        key = tuple(c for j, c in enumerate(row) if j not in numeric)
        seen[key] = count = seen.get(key, -1) + 1
        out[(*key, count)] = row
    return out


def changed_cells(previous: Path, new: Path, rule: RowTolerance | tuple[float, float],
                  limit: int = 20) -> list[str]:
    """What differs between two CSV files of the same table at the stated precision:
    the header, a row one side lacks, or a number beyond its row's tolerance (``rule``:
    ``(rtol, atol)`` for every row, or a function of the previous file's row). Rows are
    matched by their text: every column but ``value`` in a tidy table (scenario,
    controller, variable, metric, unit), otherwise the columns that are not all numbers,
    with a counter among equal keys. Empty when the files agree; at most ``limit``
    lines."""
    a, b = _rows(previous), _rows(new)
    if not a or not b or a[0] != b[0]:
        return [f"header {a[0] if a else []} -> {b[0] if b else []}"]
    header = a[0]
    if "value" in header:
        numeric = {header.index("value")}
    else:
        numeric = {j for j in range(len(header))
                   if all(j < len(r) and _number(r[j]) is not None for r in a[1:])}
    rows_a, rows_b = _keyed(a[1:], numeric), _keyed(b[1:], numeric)
    out = [f"row {list(k[:-1])} only in {previous.name if k in rows_a else new.name}"
           for k in rows_a.keys() ^ rows_b.keys()][:limit]
    for key, ra in rows_a.items():
        rb = rows_b.get(key)
        if rb is None:
            continue
        if len(ra) != len(rb):
            out.append(f"row {list(key[:-1])}: {len(ra)} cells -> {len(rb)} cells")
            continue
        tol = rule(ra) if callable(rule) else rule
        if tol is None:  # a row left out of the comparison: its keys matched
            continue
        for j in numeric:
            if not cells_agree(ra[j], rb[j], *tol):
                out.append(f"row {list(key[:-1])}, {header[j]}: {ra[j]} -> {rb[j]}")
        if len(out) >= limit:
            break
    return out[:limit]


def keep_if_unchanged(new: Path, previous: Path, rule: RowTolerance | tuple[float, float]
                      ) -> bool:
    """Put the bytes of ``previous`` in place of ``new`` when the two agree at the stated
    precision (:func:`changed_cells`); True if it did. A ``previous`` that is not a
    readable regular file is not used."""
    try:
        if previous.is_symlink() or not previous.is_file():
            return False
        if changed_cells(previous, new, rule, limit=1):
            return False
        shutil.copyfile(previous, new)
    except (OSError, UnicodeDecodeError, csv.Error):
        return False
    return True


def install(tmp: Path, dest: Path, rule: RowTolerance | tuple[float, float]) -> None:
    """Move the finished ``tmp`` onto ``dest``, unless ``dest`` already holds the same
    table at the stated precision (then ``tmp`` is removed and ``dest`` kept)."""
    if keep_if_unchanged(tmp, dest, rule):
        tmp.unlink()
    else:
        os.replace(tmp, dest)
