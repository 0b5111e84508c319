"""Axis labels of scenario settings (a sweep's axes, a tuning study's parameters): the
setting's name and unit, from its dotted path and the plant's names and units.

``design.gamma`` -> ``gamma [1/s]``; ``design.Q.weight`` (tracking ``cart3_pos`` in m) ->
``Q weight on cart3_pos [1/m²]``; ``design.R.0`` (input ``u1`` in N) ->
``R weight on u1 [1/N²]``; ``input_delay`` -> ``input delay [s]``. The LQR cost
``∫ x'Qx + u'Ru dt`` is taken as dimensionless, so a weight's unit is one over its
signal's squared unit. A path this module does not know keeps its text and gets no
unit it cannot vouch for (``[unit not known]``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Names:
    """The plant's signal names and units, and the tracked states."""

    states: Sequence[str] = ()
    state_units: Sequence[str] = ()
    inputs: Sequence[str] = ()
    input_units: Sequence[str] = ()
    tracked: Sequence[str] = ()

    def state_unit(self, name: str) -> str | None:
        return _lookup(name, self.states, self.state_units)

    def input_unit(self, name: str) -> str | None:
        return _lookup(name, self.inputs, self.input_units)

    def input_name(self, key: str) -> str:
        """An input by name or position (``R.0`` is the first input's weight)."""
        if key.isdigit() and int(key) < len(self.inputs):
            return str(self.inputs[int(key)])
        return key


def _lookup(name: str, names: Sequence[str], units: Sequence[str]) -> str | None:
    for n, u in zip(names, units, strict=False):
        if n == name:
            return u or "1"
    return None


def _inverse_square(unit: str | None) -> str | None:
    if unit is None:
        return None
    if unit in ("", "1"):
        return "1"
    return f"1/{unit}²" if re.fullmatch(r"[A-Za-z]+", unit) else f"1/({unit})²"


def _label(quantity: str, unit: str | None) -> str:
    return f"{quantity} [{unit if unit is not None else 'unit not known'}]"


# Settings whose unit does not depend on the plant: the last part of the path.
_FIXED = {"gamma": ("gamma", "1/s"), "input_delay": ("input delay", "s"),
          "sensor_delay": ("sensor delay", "s"), "delay": ("delay", "s"),
          "time_constant": ("time constant", "s"), "onset": ("onset", "s"),
          "detection_delay": ("detection delay", "s"), "t_final": ("t_final", "s"),
          "dt": ("dt", "s"), "max_step": ("max_step", "s"), "sample_time": ("sample time", "s"),
          "effectiveness": ("effectiveness", "1"), "scale": ("effectiveness", "1"),
          "frequency": ("frequency", "rad/s"), "sliding_band": ("sliding band", "1"),
          "cutoff_hz": ("cut-off frequency", "Hz"), "w20": ("W20", "kt"),
          "seed": ("seed", "1"), "track": ("tracked state", None),
          "reference_scale": ("reference scale", "1"), "gain": ("anti-windup gain", "1/s")}


def parameter_label(path: str, names: Names = Names()) -> str:
    """``name [unit]`` of the setting at the dotted ``path`` (see the module)."""
    parts = path.split(".")
    # controllers.N.design.gamma and design.gamma alike
    if "design" in parts:
        rest = parts[parts.index("design") + 1:]
        if rest[:1] == ["Q"] and rest[1:2] == ["weight"]:
            track = names.tracked[0] if names.tracked else None
            unit = _inverse_square(names.state_unit(track)) if track else None
            return _label(f"Q weight on {track}" if track else "Q weight", unit)
        if rest[:1] == ["Q"] and rest[1:2] == ["base"]:
            return "Q weight on the other states [1/(their unit)²]"
        if rest[:1] == ["Q"] and len(rest) == 2 and names.state_unit(rest[1]):
            return _label(f"Q weight on {rest[1]}", _inverse_square(names.state_unit(rest[1])))
        if rest[:1] == ["R"] and len(rest) == 2:
            name = names.input_name(rest[1])
            return _label(f"R weight on {name}", _inverse_square(names.input_unit(name)))
        if rest[:1] == ["Q"] and rest[1:2] == ["track"]:
            return "tracked state"
    if parts[0] == "actuators" and len(parts) >= 3:
        name = names.input_name(parts[1])
        leaf = parts[-1]
        if leaf in ("lower", "upper", "limit", "limits"):
            return _label(f"{name} position {leaf}", names.input_unit(name))
        if leaf == "rate_limit":
            unit = names.input_unit(name)
            return _label(f"{name} rate limit", None if unit is None else
                          ("1/s" if unit in ("", "1") else f"{unit}/s"))
        if leaf in _FIXED:
            quantity, unit = _FIXED[leaf]
            return _label(f"{name} {quantity}", unit)
    if parts[0] == "references" and len(parts) >= 3:
        state, leaf = parts[1], parts[-1]
        if leaf in ("amplitude", "offset"):
            return _label(f"{state} reference {leaf}", names.state_unit(state))
        if leaf == "phase":
            return f"{state} reference phase [rad]"
        if leaf == "frequency":
            return f"{state} reference frequency [rad/s]"
    leaf = parts[-1]
    if leaf in _FIXED:
        quantity, unit = _FIXED[leaf]
        if unit is None:
            return quantity
        return _label(quantity, unit)
    return _label(path, None)
