"""Units of the metrics written to ``metrics.csv`` (its ``unit`` column).

One function, :func:`metric_unit`, gives the unit of a metric of a state, an input, a
sliding-variable component or the controller's ``total``; :func:`total_unit` decides
whether a ``total`` (a sum over states, inputs or components) has a unit at all.

Conventions:

* ``1`` is dimensionless; ``""`` is a unit the plant did not give (a ``matrix`` plant
  without ``state_units``/``input_units``);
* a time integral of ``u`` is ``u*s``, with ``x/s * s = x`` (the IAE of a velocity in
  m/s is in m); a rate is ``u/s``;
* a total exists only when the units of what it adds agree, where radians count as
  dimensionless (SI: 1 rad = 1 m/m). So the aircraft's total control effort, elevator
  [rad] plus throttle [1], is the thesis's eq. 123 sum with unit ``1``, while the
  total IAE of positions [m*s] and velocities [m] is not written at all;
* the components of a sliding variable carry the unit of their state for the
  pseudo-inverse law (``s = x~ + gamma int x~``) and ``mixed`` for the squaring laws
  (``s = T (x~ + gamma int x~)`` weighs states of different units), so their totals
  are not written.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..models.plants import Plant

DIMENSIONLESS = "1"
MIXED = "mixed"

_STATE_SAME = frozenset({"rms_error", "max_abs_error", "estimation_error_rms"})
_STATE_RATIO = frozenset({"nrms_error", "tracking_accuracy"})
_INPUT_SAME = frozenset({"control_effort", "applied_control_effort", "peak_input"})
_SLIDING_SAME = frozenset({"steady_rms_s", "rms_s"})
_TIMES = frozenset({"simulated_time", "divergence_time", "reaching_time", "detection_time",
                    "alarm_time"})


def time_integral(unit: str) -> str:
    """Unit of ``int u dt``."""
    if unit in ("", MIXED):
        return unit
    if unit == DIMENSIONLESS:
        return "s"
    if unit.endswith("/s"):
        return unit[:-2] or DIMENSIONLESS
    return f"{unit}*s"


def rate(unit: str) -> str:
    """Unit of ``du/dt`` (or a change of ``u`` per second)."""
    if unit in ("", MIXED):
        return unit
    if unit == DIMENSIONLESS:
        return "1/s"
    return f"{unit}/s"


def _canonical(unit: str) -> str:
    """For agreement only: radians are dimensionless."""
    parts = unit.replace("rad", DIMENSIONLESS)
    if parts in ("1*s", "s*1"):
        return "s"
    if parts.endswith("*1"):
        parts = parts[:-2]
    return parts


def total_unit(units: Sequence[str]) -> str | None:
    """The unit of a sum of quantities in ``units``, or ``None`` when they disagree
    (or one is ``mixed``): such a total is not written."""
    if not units or MIXED in units:
        return None
    if len(set(units)) == 1:
        return units[0]
    canon = {_canonical(u) for u in units}
    if len(canon) == 1 and "" not in units:
        return canon.pop()
    return None


def sliding_units(plant: Plant, law: str | None, count: int) -> list[str]:
    """Units of the ``count`` sliding-variable components of a law."""
    if law == "pseudo_inverse" and count == plant.n:
        return list(plant.state_units)
    return [MIXED] * count


def metric_unit(metric: str, variable: str, plant: Plant,
                sliding: Sequence[str] | None = None) -> str | None:
    """The unit of ``metric`` of ``variable`` (a state or input name, ``s1``.., or
    ``total``) for ``plant``; ``sliding`` gives the units of the sliding components
    (:func:`sliding_units`; default ``mixed``). ``None`` for a ``total`` whose parts
    disagree in unit (it is not written). A windowed metric ``<metric>@<window>`` has
    the unit of ``<metric>``."""
    metric = metric.split("@", 1)[0]
    if metric in _TIMES:
        return "s"
    if metric in ("diverged", "left_data_range", "isolated_input", "false_alarm",
                  "missed_detection"):
        return DIMENSIONLESS
    if variable == "total":
        if metric in _STATE_RATIO:
            return DIMENSIONLESS
        if metric == "iae":
            return total_unit([time_integral(u) for u in plant.state_units])
        if metric in _INPUT_SAME:
            return total_unit(list(plant.input_units))
        if metric == "chattering":
            return total_unit([rate(u) for u in plant.input_units])
        if metric in _SLIDING_SAME:
            return total_unit(list(sliding) if sliding is not None else [MIXED])
        return None
    if variable in plant.state_names:
        unit = plant.state_units[plant.state_names.index(variable)]
        if metric in _STATE_SAME:
            return unit
        if metric == "iae":
            return time_integral(unit)
        if metric in _STATE_RATIO:
            return DIMENSIONLESS
    if variable in plant.input_names:
        unit = plant.input_units[plant.input_names.index(variable)]
        if metric in _INPUT_SAME:
            return unit
        if metric == "chattering":
            return rate(unit)
    if metric in _SLIDING_SAME and variable.startswith("s") and variable[1:].isdigit():
        k = int(variable[1:]) - 1
        if sliding is not None and 0 <= k < len(sliding):
            return sliding[k]
        return MIXED
    return ""
