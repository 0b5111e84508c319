"""Sweep files: a base scenario plus axes of values at dotted field paths.

Every point is expanded and validated as a scenario before anything runs; a point's
ID is a hash of its resolved scenario (names excluded), so renaming nothing reruns
nothing and ``--resume`` can tell a finished point from a changed one.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ..errors import FieldPath, InputError, Problem
from .yamlio import Source, load_yaml

Scalar = str | int | float | bool


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Range(_Strict):
    """``num`` values from ``start`` to ``stop`` (inclusive), linear or logarithmic."""

    start: Annotated[float, Field(allow_inf_nan=False)]
    stop: Annotated[float, Field(allow_inf_nan=False)]
    num: Annotated[int, Field(ge=1, le=100_000)]
    log: bool = False

    @model_validator(mode="after")
    def _positive_for_log(self) -> Range:
        if self.log and (self.start <= 0 or self.stop <= 0):
            raise PydanticCustomError("log_range", "a log range needs start and stop > 0")
        return self

    def values(self) -> list[float]:
        if self.log:
            return [float(v) for v in np.geomspace(self.start, self.stop, self.num)]
        return [float(v) for v in np.linspace(self.start, self.stop, self.num)]


def _scalar(value: Any) -> Any:
    if not isinstance(value, str | int | float | bool):
        raise PydanticCustomError("axis_value", "axis values must be numbers, strings or "
                                  "booleans, got {v}", {"v": repr(value)})
    return value


AxisValue = Annotated[Any, BeforeValidator(_scalar)]


class Axis(_Strict):
    path: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*$",
                      description="dotted field path, list indices as numbers: design.R.1")
    values: Annotated[list[AxisValue], Field(min_length=1)] | None = None
    range: Range | None = None
    label: str | None = Field(None, pattern=r"^[A-Za-z0-9_]+$",
                              description="column name and name part; default: last key")

    @model_validator(mode="after")
    def _one_source(self) -> Axis:
        if (self.values is None) == (self.range is None):
            raise PydanticCustomError("axis_values", "give exactly one of 'values' or 'range'")
        return self

    def resolved_values(self) -> list[Scalar]:
        return list(self.values) if self.values is not None else self.range.values()  # type: ignore[union-attr]

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        parts = [p for p in self.path.split(".") if not p.isdigit()]
        last = self.path.split(".")[-1]
        return parts[-1] + (f"_{last}" if last.isdigit() else "")


class Tables(_Strict):
    """The thesis's layout: rows = values of one axis, columns = controllers."""

    rows: str = Field(description="axis label or path whose values are the rows")
    metrics: list[str] = Field(default_factory=lambda: ["control_effort",
                                                        "tracking_accuracy", "rms_error"])


class SweepOutput(_Strict):
    plots: bool = False
    timeseries: bool = False


class SweepModel(_Strict):
    """A sweep over a base scenario."""

    name: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$")
    description: str = ""
    base: str | dict[str, Any] = Field(
        description="scenario file (relative to this file) or an inline scenario")
    mode: Literal["grid", "zip"] = "grid"
    axes: Annotated[list[Axis], Field(min_length=1)]
    tables: Tables | None = None
    heatmap_metric: str = "rms_error"
    output: SweepOutput = Field(default_factory=SweepOutput)


@dataclass(frozen=True)
class Point:
    """One expanded point of a sweep."""

    index: int
    name: str
    id: str
    data: dict[str, Any]
    values: dict[str, Scalar]


@dataclass(frozen=True)
class LoadedSweep:
    model: SweepModel
    source: Source
    name: str
    base_dir: Path
    points: tuple[Point, ...]
    axis_names: tuple[str, ...]

    def table_axis(self) -> str | None:
        if self.model.tables is None:
            return None
        want = self.model.tables.rows
        for axis in self.model.axes:
            if want in (axis.name, axis.path):
                return axis.name
        return None


def _fmt_value(value: Scalar) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        if value.is_integer() and abs(value) < 1e6:
            return str(int(value))
        return f"{value:.6g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")
    return str(value)


def point_name(values: dict[str, Scalar]) -> str:
    """A readable folder name from the axis values (long ones end in a short hash)."""
    parts = [f"{k}-{_fmt_value(v)}" for k, v in values.items()]
    name = re.sub(r"[^A-Za-z0-9_.+-]", "_", "__".join(parts))
    if len(name) > 100:
        digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:10]
        name = f"{name[:88]}__{digest}"
    return name


def point_id(identity: dict[str, Any]) -> str:
    """Hash of a point's scenario (its non-default fields, see
    :meth:`LoadedScenario.identity`) without name and description, and of the smcsq
    version (whose defaults it relies on)."""
    from .. import __version__

    content = {k: v for k, v in identity.items() if k not in ("name", "description")}
    content["smcsq_version"] = __version__
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def set_path(data: dict[str, Any], path: str, value: Scalar) -> None:
    """Set ``value`` at a dotted path, creating missing mappings on the way."""
    keys = path.split(".")
    cur: Any = data
    for i, key in enumerate(keys):
        last = i == len(keys) - 1
        where = ".".join(keys[:i]) or "<scenario>"
        if isinstance(cur, list):
            if not key.isdigit():
                raise ValueError(f"{where} is a list; index it with a number, not {key!r}")
            k = int(key)
            if k >= len(cur):
                raise ValueError(f"{where} has {len(cur)} entries; index {k} is out of range")
            if last:
                cur[k] = value
            else:
                cur = cur[k]
        elif isinstance(cur, dict):
            if last:
                cur[key] = value
            else:
                if key not in cur or cur[key] is None:
                    cur[key] = {}
                cur = cur[key]
        else:
            raise ValueError(f"{where} is a value ({cur!r}), not a mapping or list")


def _base(model: SweepModel, source: Source, base_dir: Path) -> tuple[dict[str, Any], Path]:
    if isinstance(model.base, dict):
        return copy.deepcopy(model.base), base_dir
    path = Path(model.base)
    if not path.is_absolute():
        path = base_dir / path
    if not path.is_file():
        raise InputError([Problem(f"base scenario {model.base!r} does not exist (resolved to "
                                  f"{path})", ("base",), source.line(("base",)))], source.file)
    base_source = load_yaml(path)
    if not isinstance(base_source.data, dict):
        raise InputError.single("the base scenario must be a mapping", file=str(path))
    return base_source.data, path.parent


def load_sweep(path: Path | str) -> LoadedSweep:
    """Read a sweep file, expand its points and validate every one of them."""
    from . import scenario_from_data, validation_error

    source = load_yaml(path)
    if not isinstance(source.data, dict):
        raise InputError.single("a sweep file must be a mapping", file=source.file)
    try:
        model = SweepModel.model_validate(source.data)
    except ValidationError as exc:
        raise validation_error(exc, source, SweepModel) from None
    sweep_dir = Path(source.file).parent
    base, scenario_dir = _base(model, source, sweep_dir)
    axes = model.axes
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError([Problem(f"axis labels repeat: {names}; give each a distinct 'label'",
                                  ("axes",), source.line(("axes",)))], source.file)
    _check_outputs(model, names, source)
    value_lists = [a.resolved_values() for a in axes]
    if model.mode == "zip":
        lengths = {len(v) for v in value_lists}
        if len(lengths) > 1:
            raise InputError([Problem(f"zip sweeps need axes of equal length, got "
                                      f"{[len(v) for v in value_lists]}", ("axes",),
                                      source.line(("axes",)))], source.file)
        combos = list(zip(*value_lists, strict=True))
    else:
        combos = list(itertools.product(*value_lists))
    if len(combos) > 1_000_000:
        raise InputError.single(f"{len(combos)} points is too many (max 1e6)", ("axes",),
                                file=source.file)
    problems: list[Problem] = []
    points: list[Point] = []
    seen: dict[str, int] = {}
    sweep_name = model.name or Path(source.file).stem
    for index, combo in enumerate(combos):
        data = copy.deepcopy(base)
        values = dict(zip(names, combo, strict=True))
        name = point_name(values)
        blame: FieldPath = ("axes",)
        try:
            for a_i, (axis, value) in enumerate(zip(axes, combo, strict=True)):
                blame = _value_path(axis, a_i, value, value_lists[a_i])
                set_path(data, axis.path, value)
            data["name"] = name
            loaded = scenario_from_data(Source(data=data, file=source.file), base_dir=scenario_dir,
                                        name=name)
            _design(loaded.spec)
        except ValueError as exc:
            problems.append(Problem(f"point {name!r}: {exc}", blame, source.line(blame)))
            continue
        except InputError as exc:
            for p in exc.problems:
                where = ".".join(str(x) for x in p.path) or "scenario"
                problems.append(Problem(f"point {name!r}: {where}: {p.message}",
                                        _point_blame(p.path, axes, combo, value_lists,
                                                     ("base",)), None))
            continue
        if name in seen:
            problems.append(Problem(f"points {seen[name]} and {index} have the same name "
                                    f"{name!r}; values must differ per axis", ("axes",), None))
        seen[name] = index
        points.append(Point(index=index, name=name, id=point_id(loaded.identity()), data=data,
                            values=values))
        if len(problems) > 20:
            break
    if problems:
        unique: dict[tuple[FieldPath, str], Problem] = {}
        for p in problems:
            if p.line is None:
                p.line = source.line(p.path)
            unique.setdefault((p.path, p.message), p)
        raise InputError(list(unique.values()), source.file)
    return LoadedSweep(model=model, source=source, name=sweep_name, base_dir=scenario_dir,
                       points=tuple(points), axis_names=tuple(names))


def _check_outputs(model: SweepModel, axis_names: list[str], source: Source) -> None:
    """Table rows must name an axis; table and heat-map metrics must exist."""
    from ..metrics import METRIC_NAMES

    problems = []
    if model.tables is not None:
        paths = [a.path for a in model.axes]
        if model.tables.rows not in axis_names and model.tables.rows not in paths:
            problems.append(Problem(
                f"tables.rows {model.tables.rows!r} names no axis; axes: {axis_names}",
                ("tables", "rows"), source.line(("tables", "rows"))))
        for i, metric in enumerate(model.tables.metrics):
            if metric not in METRIC_NAMES:
                problems.append(Problem(f"unknown metric {metric!r}; valid: "
                                        f"{', '.join(METRIC_NAMES)}", ("tables", "metrics", i),
                                        source.line(("tables", "metrics", i))))
    if model.heatmap_metric not in METRIC_NAMES:
        problems.append(Problem(f"unknown metric {model.heatmap_metric!r}; valid: "
                                f"{', '.join(METRIC_NAMES)}", ("heatmap_metric",),
                                source.line(("heatmap_metric",))))
    if problems:
        raise InputError(problems, source.file)


def _design(spec: Any) -> None:
    """Design the point's laws now, so that an LQR or (TB)^-1 failure stops the sweep
    before anything runs (as ``smcsq validate`` would)."""
    from ..simulation import design_controllers, reconfiguration_stages

    design_controllers(spec)
    reconfiguration_stages(spec)


def _value_path(axis: Axis, a_i: int, value: Scalar, values: list[Scalar]) -> FieldPath:
    if axis.values is not None:
        k = next(i for i, v in enumerate(values) if v == value and type(v) is type(value))
        return ("axes", a_i, "values", k)
    return ("axes", a_i, "range")


def _point_blame(path: FieldPath, axes: list[Axis], combo: tuple, value_lists: list,
                 default: FieldPath) -> FieldPath:
    """The axis value responsible for a point's problem at ``path`` (by path prefix)."""
    dotted = ".".join(str(p) for p in path)
    best = None
    for a_i, axis in enumerate(axes):
        if dotted == axis.path or dotted.startswith(axis.path + ".") or axis.path.startswith(
                dotted + "."):
            best = _value_path(axis, a_i, combo[a_i], value_lists[a_i])
    if best is None:
        for a_i, axis in enumerate(axes):
            if axis.path.split(".")[0] == (str(path[0]) if path else ""):
                best = _value_path(axis, a_i, combo[a_i], value_lists[a_i])
    return best or default
