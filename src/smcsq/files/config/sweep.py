"""Sweep files: a base scenario plus axes of values at dotted field paths.

Every point is expanded and validated as a scenario before anything runs. A problem
of the file (a schema error, an axis path that names no field, a problem every point
has) stops the sweep; a point that is invalid for its own values is kept with its
message (it goes to ``failures.csv``) and the valid points run. A point's ID is a
hash of its resolved scenario (names excluded), so renaming reruns nothing and
``--resume`` can tell a finished point from a changed one.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
import re
from collections.abc import Sequence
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

from ...base import sharing
from ...base.errors import FieldPath, InputError, Problem
from ..readers import MAX_YAML_BYTES, check_regular
from .overrides import Override, apply_overrides, attribute
from .paths import PATH_PATTERN, check_path, set_path
from .scenario import Flag, Integer
from .yamlio import Source, load_yaml

__all__ = ["Axis", "LoadedSweep", "Point", "SweepModel", "load_sweep", "load_sweep_source",
           "point_id", "point_name", "set_path"]

Scalar = str | int | float | bool


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# Significant digits of a range's values. np.geomspace goes through log10 and power,
# whose SIMD implementations differ in the last bit between CPUs (7.945974047018523 with
# AVX-512, ...524 without), and a value is a table key and part of a point's ID: rounded
# to 12 digits (far below any parameter's resolution, far above that rounding) they are
# the same everywhere.
RANGE_DIGITS = 12


class Range(_Strict):
    """``num`` values from ``start`` to ``stop`` (inclusive), linear or logarithmic,
    each rounded to :data:`RANGE_DIGITS` significant digits (the ends exactly as given)."""

    start: Annotated[float, Field(allow_inf_nan=False)] = Field(description="first value")
    stop: Annotated[float, Field(allow_inf_nan=False)] = Field(description="last value")
    num: Annotated[Integer, Field(ge=1, le=100_000)] = Field(description="number of values")
    log: Flag = Field(False, description="logarithmic spacing (start, stop > 0)")

    @model_validator(mode="after")
    def _positive_for_log(self) -> Range:
        if self.log and (self.start <= 0 or self.stop <= 0):
            raise PydanticCustomError("log_range", "a log range needs start and stop > 0")
        return self

    def values(self) -> list[float]:
        raw = (np.geomspace if self.log else np.linspace)(self.start, self.stop, self.num)
        out = [float(f"{v:.{RANGE_DIGITS}g}") for v in raw.tolist()]
        out[0] = float(self.start)
        if self.num > 1:
            out[-1] = float(self.stop)
        return out


def _scalar(value: Any) -> Any:
    if not isinstance(value, str | int | float | bool):
        raise PydanticCustomError("axis_value", "axis values must be numbers, strings or "
                                  "booleans, got {v}", {"v": repr(value)})
    return value


AxisValue = Annotated[Any, BeforeValidator(_scalar)]


class Axis(_Strict):
    """One swept field: its dotted path and its values (a list or a range)."""

    path: str = Field(pattern=PATH_PATTERN,
                      description="dotted field path, list indices as numbers: design.R.1")
    values: Annotated[list[AxisValue], Field(min_length=1)] | None = Field(
        None, description="the values (numbers, strings or booleans)")
    range: Range | None = Field(None, description="{start, stop, num, log}: num values")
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
                                                        "tracking_accuracy", "rms_error"],
                               description="one table per metric (smcsq list metrics)")


class SweepOutput(_Strict):
    """What each point writes besides metrics.csv and manifest.json."""

    plots: Flag = Field(False, description="per-point PNG plots")
    timeseries: Flag = Field(False, description="per-point timeseries.csv")


class SweepModel(_Strict):
    """A sweep over a base scenario."""

    name: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$",
                             description="results folder name (default: the file name)")
    description: str = Field("", description="free text")
    base: str | dict[str, Any] = Field(
        description="scenario file (relative to this file) or an inline scenario")
    mode: Literal["grid", "zip"] = Field(
        "grid", description="grid: every combination of the axes; zip: the i-th values "
                            "together")
    axes: Annotated[list[Axis], Field(min_length=1)] = Field(description="the swept fields")
    tables: Tables | None = Field(None, description="tables in the thesis's layout")
    heatmap_metric: str = Field("rms_error", description="metric of the heat map (2-D grids)")
    output: SweepOutput = Field(default_factory=SweepOutput,
                                description="per-point files")


@dataclass(frozen=True)
class Point:
    """One expanded point of a sweep; ``error`` says why a point that is invalid for
    its values cannot run (it is recorded in ``failures.csv``)."""

    index: int
    name: str
    id: str
    data: dict[str, Any]
    values: dict[str, Scalar]
    error: str | None = None


@dataclass(frozen=True)
class LoadedSweep:
    model: SweepModel
    source: Source
    name: str
    base_dir: Path
    points: tuple[Point, ...]
    axis_names: tuple[str, ...]
    overrides: tuple[Override, ...] = ()

    @property
    def valid_points(self) -> tuple[Point, ...]:
        return tuple(p for p in self.points if p.error is None)

    @property
    def invalid_points(self) -> tuple[Point, ...]:
        return tuple(p for p in self.points if p.error is not None)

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
    from ...base.version import __version__  # read at each call

    content = {k: v for k, v in identity.items() if k not in ("name", "description")}
    content["smcsq_version"] = __version__
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_base(base: str | dict[str, Any], source: Source, base_dir: Path
              ) -> tuple[dict[str, Any], Source | None, Path]:
    """The base scenario of a sweep or tune file: a copy of an inline mapping, or a
    file relative to ``base_dir``; with its source (None when inline) and the folder
    its relative paths are resolved against."""
    if isinstance(base, dict):
        return copy.deepcopy(base), None, base_dir
    path = Path(base)
    if not path.is_absolute():
        path = base_dir / path
    if not os.path.lexists(path):
        raise InputError([Problem(f"base scenario {base!r} does not exist (resolved to "
                                  f"{path})", ("base",), source.line(("base",)))], source.file)
    try:  # a FIFO or a device is no scenario (and reading one would not end)
        check_regular(path, max_bytes=MAX_YAML_BYTES, what=f"base scenario {base!r}")
    except InputError as exc:
        raise InputError([Problem(f"{exc.problems[0].message} (resolved to {path})", ("base",),
                                  source.line(("base",)))], source.file) from None
    base_source = load_yaml(path)
    if not isinstance(base_source.data, dict):
        raise InputError.single("the base scenario must be a mapping", file=str(path))
    return copy.deepcopy(base_source.data), base_source, path.parent


def load_sweep(path: Path | str, overrides: Sequence[Override] = ()) -> LoadedSweep:
    """Read a sweep file, expand its points and validate every one of them.

    ``overrides`` (``--set``) change the base scenario of every point; an override
    named ``name`` (``--name``) renames the sweep. :class:`InputError` for a bad file:
    schema errors, an axis path that is not a field (reported once, with a
    suggestion), a problem shared by every point. A point invalid for its own values
    keeps its message in :attr:`Point.error`."""
    return load_sweep_source(load_yaml(path), overrides)


# Points of one sweep (counted from the axes before anything is expanded).
MAX_POINTS = 100_000


def load_sweep_source(source: Source, overrides: Sequence[Override] = (), *,
                      base_dir: Path | None = None) -> LoadedSweep:
    """:func:`load_sweep` of parsed data (``base_dir``: where a relative ``base`` file
    is; default the source file's folder).

    Points whose plant, Q and R are the same share one LQR solution
    (:mod:`smcsq.base.sharing`; each point's verdict is what validating it alone gives)."""
    sharing.SWEEPS.drop("scenario")  # only the points of the latest sweep are kept
    with sharing.shared(sharing.SWEEPS):
        return _load_sweep_source(source, overrides, base_dir)


_FOLDER_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$"


def _sweep_name(model: SweepModel, overrides: Sequence[Override], source: Source) -> str:
    """``--name`` (the last), else the file's ``name``, else the file name if it is
    usable as a folder, else ``sweep``."""
    renamed = [o for o in overrides if o.path == "name"]
    stem = Path(source.file).stem
    default = stem if re.fullmatch(_FOLDER_NAME, stem) else "sweep"
    sweep_name = str(renamed[-1].value) if renamed else (model.name or default)
    if renamed and not re.fullmatch(_FOLDER_NAME, sweep_name):
        raise InputError([Problem("not usable as a results folder: use letters, digits, "
                                  "_ . - and start with a letter or digit", (), None,
                                  renamed[-1].label)])
    return sweep_name


def _combinations(model: SweepModel, source: Source) -> tuple[list[list[Scalar]], list[tuple]]:
    """Each axis's values and the points' value combinations (zip or product), within
    :data:`MAX_POINTS`."""
    axes = model.axes
    counts = [a.range.num if a.range is not None else len(a.values or ()) for a in axes]
    total = (counts[0] if len(set(counts)) == 1 else -1) if model.mode == "zip" else int(
        np.prod(counts, dtype=object))
    if total > MAX_POINTS:
        raise InputError([Problem(
            f"the axes make {total:,} points, above the limit of {MAX_POINTS:,} (each point "
            "is validated and run; split the sweep)", ("axes",), source.line(("axes",)))],
            source.file)
    value_lists = [a.resolved_values() for a in axes]
    if model.mode == "zip":
        lengths = {len(v) for v in value_lists}
        if len(lengths) > 1:
            raise InputError([Problem(f"zip sweeps need axes of equal length, got "
                                      f"{[len(v) for v in value_lists]}", ("axes",),
                                      source.line(("axes",)))], source.file)
        return value_lists, list(zip(*value_lists, strict=True))
    return value_lists, list(itertools.product(*value_lists))


def _points(context: _PointContext, combos: list[tuple]) -> list[Point]:
    """Every point, validated; :class:`InputError` with the problems that points share
    (blamed on the axis values that cause them) and points whose names clash."""
    source = context.source
    # Each point's problems as (blame path, text without the point's name, line owner).
    point_problems: dict[int, list[Problem]] = {}
    points: list[Point] = []
    seen: dict[str, int] = {}
    clashes: list[Problem] = []
    memo = sharing.active()
    for index, (point, problems, validated) in enumerate(_validate_points(context, combos)):
        name = point.name
        if name in seen:
            clashes.append(Problem(f"points {seen[name]} and {index} have the same name "
                                   f"{name!r}; values must differ per axis", ("axes",), None))
        seen[name] = index
        points.append(point)
        if problems:
            point_problems[index] = problems
        elif memo is not None:  # for the workers forked after this (see sweeps.run_point)
            memo.put("scenario", scenario_key(point.data, context.scenario_dir, source.file,
                                              name), validated, first=KEPT_SCENARIOS)
    shared = _shared_problems(point_problems, len(combos))
    if clashes or shared:
        unique: dict[tuple[FieldPath, str], Problem] = {}
        for p in [*shared, *clashes]:
            if p.line is None and p.file is None:
                p.line = source.line(p.path)
            unique.setdefault((p.path, p.message), p)
        raise InputError(list(unique.values()), source.file)
    return points


def _load_sweep_source(source: Source, overrides: Sequence[Override],
                       base_dir: Path | None) -> LoadedSweep:
    from . import validation_error
    from .scenario import Scenario

    if not isinstance(source.data, dict):
        raise InputError.single("a sweep file must be a mapping", file=source.file)
    try:
        model = SweepModel.model_validate(source.data)
    except ValidationError as exc:
        raise validation_error(exc, source, SweepModel) from None
    sweep_dir = base_dir if base_dir is not None else Path(source.file).parent
    base, _, scenario_dir = load_base(model.base, source, sweep_dir)
    axes = model.axes
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError([Problem(f"axis labels repeat: {names}; give each a distinct 'label'",
                                  ("axes",), source.line(("axes",)))], source.file)
    _check_outputs(model, names, source)
    _check_axis_paths(axes, base, source, Scenario)
    sweep_name = _sweep_name(model, overrides, source)
    scenario_overrides = [o for o in overrides if o.path != "name"]
    if scenario_overrides:
        axis_paths = {a.path: "this path is an axis of the sweep; its values come from "
                              "the axis" for a in axes}
        base = apply_overrides(base, scenario_overrides, Scenario, reserved=axis_paths)
    value_lists, combos = _combinations(model, source)
    context = _PointContext(base, names, axes, value_lists, source, scenario_dir,
                            scenario_overrides)
    return LoadedSweep(model=model, source=source, name=sweep_name, base_dir=scenario_dir,
                       points=tuple(_points(context, combos)), axis_names=tuple(names),
                       overrides=tuple(overrides))


@dataclass(frozen=True)
class _PointContext:
    """What validating one point of a sweep needs besides its axis values."""

    base: dict[str, Any]
    names: list[str]
    axes: list[Axis]
    value_lists: list[list[Scalar]]
    source: Source
    scenario_dir: Path
    overrides: list[Override]


def _validate_point(ctx: _PointContext, index: int, combo: tuple
                    ) -> tuple[Point, list[Problem], Any]:
    """One point: its :class:`Point`, its problems (blamed on the axis values, the base
    or an override) and, when it has none, its validated scenario and designs."""
    from . import scenario_from_data

    data = copy.deepcopy(ctx.base)
    values = dict(zip(ctx.names, combo, strict=True))
    name = point_name(values)
    blame: FieldPath = ("axes",)
    problems: list[Problem] = []
    loaded = designs = None
    try:
        for a_i, (axis, value) in enumerate(zip(ctx.axes, combo, strict=True)):
            blame = _value_path(axis, a_i, value, ctx.value_lists[a_i])
            set_path(data, axis.path, value)
        data["name"] = name
        try:
            loaded = scenario_from_data(Source(data=data, file=ctx.source.file),
                                        base_dir=ctx.scenario_dir, name=name)
            designs = _design(loaded.spec)
        except InputError as exc:
            raise attribute(exc, ctx.overrides) from None
    except ValueError as exc:
        problems.append(Problem(str(exc), blame, None))
    except InputError as exc:
        for p in exc.problems:
            where = ".".join(str(x) for x in p.path) or "scenario"
            if p.file is not None and p.file.startswith(("--set", "--name")):
                problems.append(Problem(f"{where}: {p.message}", (), None, p.file))
            else:
                problems.append(Problem(f"{where}: {p.message}", _point_blame(
                    p.path, ctx.axes, combo, ctx.value_lists, ("base",)), None))
    if problems:
        return (Point(index=index, name=name, id=point_id(data), data=data, values=values,
                      error="; ".join(p.message for p in problems)), problems, None)
    assert loaded is not None
    return (Point(index=index, name=name, id=point_id(loaded.identity()), data=data,
                  values=values), problems, (loaded, designs))


# From this many points on, a sweep's points are validated in forked processes (one per
# CPU), each taking a run of consecutive points: 1.5-2 ms a cart-3 point, 1.5-2 s of a
# 1,000-point sweep's start otherwise spent on one core while the other idles.
PARALLEL_VALIDATION_FROM = 256
_CHUNK_POINTS = 32
_CONTEXT: tuple[_PointContext, list[tuple]] | None = None  # what forked validators read


def _validate_chunk(start: int, stop: int) -> list[tuple[Point, list[Problem], Any]]:
    """Points ``start..stop-1`` of the sweep being loaded (in a forked validator)."""
    assert _CONTEXT is not None
    ctx, combos = _CONTEXT
    with sharing.shared(sharing.SWEEPS):
        return [_validate_point(ctx, i, combos[i]) for i in range(start, stop)]


def _validators() -> int:
    """How many forked validators to use: one per CPU where fork is safe (Linux, this
    the only thread), else 0 (validate here)."""
    import multiprocessing
    import os
    import sys
    import threading

    if not sys.platform.startswith("linux") or threading.active_count() != 1 or (
            "fork" not in multiprocessing.get_all_start_methods()):
        return 0
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return cpus if cpus > 1 else 0


def _validate_points(ctx: _PointContext, combos: list[tuple]
                     ) -> list[tuple[Point, list[Problem], Any]]:
    """Every point, in order (:func:`_validate_point`), in forked validators for a large
    sweep: each result is the same as validating the point here (it depends on the
    point's inputs only, :mod:`smcsq.base.sharing`)."""
    workers = _validators() if len(combos) >= PARALLEL_VALIDATION_FROM else 0
    if not workers:
        return [_validate_point(ctx, i, combo) for i, combo in enumerate(combos)]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from ...base.workers import abandon, init_worker

    global _CONTEXT
    _CONTEXT = (ctx, combos)
    out: list[tuple[Point, list[Problem], Any]] = []
    try:
        with ProcessPoolExecutor(max_workers=workers, initializer=init_worker,
                                 mp_context=multiprocessing.get_context("fork")) as pool:
            try:
                futures = [pool.submit(_validate_chunk, a, min(len(combos), a + _CHUNK_POINTS))
                           for a in range(0, len(combos), _CHUNK_POINTS)]
                for future in futures:
                    out += future.result()
            except BaseException:
                abandon(pool)
                raise
    finally:
        _CONTEXT = None
    return out


def _shared_problems(point_problems: dict[int, list[Problem]], count: int) -> list[Problem]:
    """Problems that every point has: a bad base scenario, axis or override, reported
    once ("every point: ...") rather than as failures of each point."""
    if len(point_problems) < count or not point_problems:
        return []
    sets = [{(p.message, p.file) for p in ps} for ps in point_problems.values()]
    common = set.intersection(*sets)
    if not common:
        return []
    what = "every point" if count > 1 else "the point"
    out = []
    for message, file in sorted(common, key=str):
        # Blamed on the axis values, the points differ in the value's path: keep the
        # part they share (the axis).
        paths = [p.path for ps in point_problems.values() for p in ps
                 if (p.message, p.file) == (message, file)]
        prefix: list[str | int] = []
        for parts in zip(*paths, strict=False):
            if len(set(parts)) != 1:
                break
            prefix.append(parts[0])
        out.append(Problem(f"{what}: {message}", tuple(prefix), None, file))
    return out


def _check_axis_paths(axes: list[Axis], base: dict[str, Any], source: Source,
                      root: type[BaseModel]) -> None:
    """An axis path must name a field of the scenario: reported once, at the axis,
    with the valid keys and a suggestion (not once per point)."""
    problems = []
    for a_i, axis in enumerate(axes):
        bad = check_path(root, axis.path, base)
        if bad is not None:
            problems.append(Problem(f"path {axis.path!r}: {bad[1]}", ("axes", a_i, "path"),
                                    source.line(("axes", a_i, "path"))))
    if problems:
        raise InputError(problems, source.file)


def _check_outputs(model: SweepModel, axis_names: list[str], source: Source) -> None:
    """Table rows must name an axis; table and heat-map metrics must exist."""
    from ...simulation.metrics import METRIC_NAMES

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


def _design(spec: Any) -> Any:
    """Design the point's laws now, so that an LQR or (TB)^-1 failure stops the sweep
    before anything runs (as ``smcsq validate`` would); the designs
    (:func:`smcsq.simulation.runner.design_controllers`)."""
    from ...simulation.runner import design_controllers, reconfiguration_stages

    designs = design_controllers(spec)
    reconfiguration_stages(spec)
    return designs


# Validated points kept for the workers (the first ones; ~26 kB each).
KEPT_SCENARIOS = 2048


def scenario_key(data: dict[str, Any], base_dir: Path | str, file: str, name: str) -> bytes:
    """The exact key of a point's validation: its data, where its relative paths are
    resolved from, its file and its name."""
    from ...base import sharing

    return sharing.exact_key(data, str(base_dir), str(file), str(name))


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
