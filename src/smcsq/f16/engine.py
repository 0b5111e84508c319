"""F-16 engine (F100-PW-200 class): thrust tables, throttle gearing and power lag.

Source: Stevens and Lewis, *Aircraft Control and Simulation*, 2nd ed. (2003) / 3rd ed.
(2016), Appendix A, functions ``TGEAR``, ``PDOT``, ``RTAU`` and ``THRUST``; data from
NASA TP-1538 (1979).

Units: thrust in lbf, altitude in ft, power level and commanded power in percent
(0-100; 50 is military power), throttle 0..1.

* **Throttle gearing** (``TGEAR``): commanded power ``64.94 thtl`` for ``thtl <= 0.77``,
  ``217.38 thtl - 117.38`` above (so full throttle is 100 %, 0.77 is military power).
* **Power lag** (``PDOT``, ``RTAU``): ``d pow / dt = rtau (p2 - pow)``. Below 50 % on
  both sides the target is the command and ``rtau`` depends on the gap
  ``dp = p2 - pow``: 1/s for ``dp <= 25``, 0.1/s for ``dp >= 50`` and ``1.9 - 0.036 dp``
  between (continuous at both ends). Crossing 50 % from below, the target is 60 % with
  that ``rtau``; from above, 40 % with ``rtau = 5``; above 50 % on both sides the target
  is the command with ``rtau = 5``. The steady state of the lag is always
  ``pow = tgear(thtl)``.
* **Thrust** (``THRUST``): idle, military and maximum thrust tables against altitude
  0-50 000 ft (step 10 000) and Mach 0-1 (step 0.2), interpolated bilinearly with the
  index clamped above (linear extrapolation beyond 50 000 ft and Mach 1); then, for
  ``pow < 50``, ``T = T_idle + (T_mil - T_idle) pow / 50``, otherwise
  ``T = T_mil + (T_max - T_mil) (pow - 50) / 50``.

Cross-checks: the thrust tables were read from the book's Fortran as transcribed in
AlexS12/FlightMechanicsSimulator.jl (``f16_engine.f``), the AeroBenchVVPython port
(``thrust.py``) and a Modelica transcription (``F16/F100_PW_200.mo``). All three agree
except one idle entry (Mach 0.6, 10 000 ft): AeroBench has ``-170``, the other two
``-710``; ``-710`` is used. ``RTAU``'s slope is ``0.036`` in the Fortran and AeroBench
(the Modelica copy's ``0.36`` would make ``rtau`` discontinuous at 25 %).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .tables import cell

Array = NDArray[np.float64]

ALTITUDE_STEP_FT = 10_000.0
MACH_STEP = 0.2
ALTITUDE_RANGE_FT = (0.0, 50_000.0)
MACH_RANGE = (0.0, 1.0)
MILITARY_POWER = 50.0  # percent


def _table(rows: list[list[float]]) -> Array:
    """Rows are Mach 0, 0.2, ..., 1.0; columns altitude 0, 10k, ..., 50k ft. Stored as
    ``[altitude index, Mach index]``."""
    arr = np.array(rows, dtype=float).T.copy()
    arr.setflags(write=False)
    return arr


THRUST_IDLE = _table([
    [1060.0, 670.0, 880.0, 1140.0, 1500.0, 1860.0],
    [635.0, 425.0, 690.0, 1010.0, 1330.0, 1700.0],
    [60.0, 25.0, 345.0, 755.0, 1130.0, 1525.0],
    [-1020.0, -710.0, -300.0, 350.0, 910.0, 1360.0],
    [-2700.0, -1900.0, -1300.0, -247.0, 600.0, 1100.0],
    [-3600.0, -1400.0, -595.0, -342.0, -200.0, 700.0],
])
THRUST_MILITARY = _table([
    [12680.0, 9150.0, 6200.0, 3950.0, 2450.0, 1400.0],
    [12680.0, 9150.0, 6313.0, 4040.0, 2470.0, 1400.0],
    [12610.0, 9312.0, 6610.0, 4290.0, 2600.0, 1560.0],
    [12640.0, 9839.0, 7090.0, 4660.0, 2840.0, 1660.0],
    [12390.0, 10176.0, 7750.0, 5320.0, 3250.0, 1930.0],
    [11680.0, 9848.0, 8050.0, 6100.0, 3800.0, 2310.0],
])
THRUST_MAXIMUM = _table([
    [20000.0, 15000.0, 10800.0, 7000.0, 4000.0, 2500.0],
    [21420.0, 15700.0, 11225.0, 7323.0, 4435.0, 2600.0],
    [22700.0, 16860.0, 12250.0, 8154.0, 5000.0, 2835.0],
    [24240.0, 18910.0, 13760.0, 9285.0, 5700.0, 3215.0],
    [26070.0, 21075.0, 15975.0, 11115.0, 6860.0, 3950.0],
    [28886.0, 23319.0, 18300.0, 13484.0, 8642.0, 5057.0],
])


def tgear(throttle: ArrayLike) -> Array:
    """Commanded power (percent) for a throttle setting 0..1 (book ``TGEAR``)."""
    t = np.asarray(throttle, dtype=float)
    return np.where(t <= 0.77, 64.94 * t, 217.38 * t - 117.38)


def tgear_one(throttle: float) -> float:
    """:func:`tgear` for one float."""
    return 64.94 * throttle if throttle <= 0.77 else 217.38 * throttle - 117.38


def rtau(dp: ArrayLike) -> Array:
    """Reciprocal time constant (1/s) of the power lag for a power gap ``dp`` (book ``RTAU``)."""
    d = np.asarray(dp, dtype=float)
    return np.where(d <= 25.0, 1.0, np.where(d >= 50.0, 0.1, 1.9 - 0.036 * d))


def rtau_one(dp: float) -> float:
    """:func:`rtau` for one float."""
    if dp <= 25.0:
        return 1.0
    if dp >= 50.0:
        return 0.1
    return 1.9 - 0.036 * dp


def power_rate(power: ArrayLike, command: ArrayLike) -> Array:
    """Rate of change of the power level (percent/s) (book ``PDOT``).

    Parameters
    ----------
    power
        Actual power level ``pow`` (percent).
    command
        Commanded power ``tgear(thtl)`` (percent).
    """
    p3 = np.asarray(power, dtype=float)
    p1 = np.asarray(command, dtype=float)
    high_cmd = p1 >= MILITARY_POWER
    high_pow = p3 >= MILITARY_POWER
    target = np.where(high_cmd, np.where(high_pow, p1, 60.0), np.where(high_pow, 40.0, p1))
    rate = np.where(high_pow, 5.0, rtau(target - p3))
    return rate * (target - p3)


def power_rate_one(power: float, command: float) -> float:
    """:func:`power_rate` for one float."""
    if command >= MILITARY_POWER:
        if power >= MILITARY_POWER:
            return 5.0 * (command - power)
        return rtau_one(60.0 - power) * (60.0 - power)
    if power >= MILITARY_POWER:
        return 5.0 * (40.0 - power)
    return rtau_one(command - power) * (command - power)


def _bilinear(table: Array, i: NDArray[np.intp], fh: Array, j: NDArray[np.intp], fm: Array
              ) -> Array:
    low = table[i, j] + fh * (table[i + 1, j] - table[i, j])
    high = table[i, j + 1] + fh * (table[i + 1, j + 1] - table[i, j + 1])
    return low + fm * (high - low)


def thrust(power: ArrayLike, altitude: ArrayLike, mach: ArrayLike) -> Array:
    """Engine thrust (lbf) at power level ``power`` (percent), ``altitude`` (ft) and ``mach``
    (book ``THRUST``; vectorised)."""
    i, fh = cell(altitude, 0.0, ALTITUDE_STEP_FT, 6)
    j, fm = cell(mach, 0.0, MACH_STEP, 6)
    p = np.asarray(power, dtype=float)
    i, fh, j, fm, p = np.broadcast_arrays(i, fh, j, fm, p)
    t_mil = _bilinear(THRUST_MILITARY, i, fh, j, fm)
    t_idle = _bilinear(THRUST_IDLE, i, fh, j, fm)
    t_max = _bilinear(THRUST_MAXIMUM, i, fh, j, fm)
    return np.where(p < MILITARY_POWER, t_idle + (t_mil - t_idle) * p * 0.02,
                    t_mil + (t_max - t_mil) * (p - MILITARY_POWER) * 0.02)


class ScalarEngine:
    """The thrust tables as tuples of floats, for one-point look-ups without numpy."""

    def __init__(self) -> None:
        self.idle = tuple(tuple(float(v) for v in row) for row in THRUST_IDLE)
        self.mil = tuple(tuple(float(v) for v in row) for row in THRUST_MILITARY)
        self.max = tuple(tuple(float(v) for v in row) for row in THRUST_MAXIMUM)

    def thrust(self, power: float, altitude: float, mach: float) -> float:
        """:func:`thrust` for one point."""
        s = altitude / ALTITUDE_STEP_FT
        i = math.floor(s)
        i = 0 if i < 0 else (4 if i > 4 else i)
        fh = s - i
        s = mach / MACH_STEP
        j = math.floor(s)
        j = 0 if j < 0 else (4 if j > 4 else j)
        fm = s - j
        r0, r1 = self.mil[i], self.mil[i + 1]
        lo = r0[j] + fh * (r1[j] - r0[j])
        t_mil = lo + fm * (r0[j + 1] + fh * (r1[j + 1] - r0[j + 1]) - lo)
        if power < MILITARY_POWER:
            r0, r1 = self.idle[i], self.idle[i + 1]
            lo = r0[j] + fh * (r1[j] - r0[j])
            t_idle = lo + fm * (r0[j + 1] + fh * (r1[j + 1] - r0[j + 1]) - lo)
            return t_idle + (t_mil - t_idle) * power * 0.02
        r0, r1 = self.max[i], self.max[i + 1]
        lo = r0[j] + fh * (r1[j] - r0[j])
        t_max = lo + fm * (r0[j + 1] + fh * (r1[j + 1] - r0[j + 1]) - lo)
        return t_mil + (t_max - t_mil) * (power - MILITARY_POWER) * 0.02
