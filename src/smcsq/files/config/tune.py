"""Tune files: a base scenario, a search space at dotted field paths, objectives and
constraints built from metrics, and how a trial is scored over a Monte Carlo set.

Everything is checked before a trial runs: the base scenario, the ``set`` changes, every
dimension of the space at its bounds (and every choice), and that each objective and
constraint names a simulated controller and a metric the run produces. Problems are
reported with the tune file's line (or the base file's, for the base itself).
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from ...base.errors import FieldPath, InputError, Problem, format_path
from ...simulation.scenario import ScenarioSpec
from .paths import PATH_PATTERN
from .scenario import NAME_PATTERN, Flag, Integer
from .sweep import set_path
from .yamlio import Source, load_yaml

Aggregate = Literal["mean", "median", "p95", "worst"]
Scalar = str | int | float | bool

# Which metrics a run writes for which kind of variable (see
# smcsq.simulation.metrics.controller_rows).
STATE_METRICS = ("rms_error", "iae", "max_abs_error", "nrms_error", "tracking_accuracy")
INPUT_METRICS = ("control_effort", "applied_control_effort", "chattering", "peak_input")
TOTAL_METRICS = ("control_effort", "applied_control_effort", "chattering", "iae",
                 "tracking_accuracy", "steady_rms_s")
SLIDING_METRICS = ("reaching_time", "steady_rms_s", "rms_s")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Bounds = Annotated[list[Annotated[float, Field(allow_inf_nan=False)]],
                   Field(min_length=2, max_length=2)]


# Every dimension is validated at its bounds, every choice on its own, before a study
# starts (README, "Limits"): these caps bound that work.
MAX_CHOICES = 1000
MAX_DIMENSIONS = 100
# ... and the number of values validated in all (each dimension's two bounds, each
# choice): each builds and designs the whole scenario, about 4.7 ms of CPU on the shared
# 2-core machine (two dimensions of 1,000 choices: 9.4 s), so the cap keeps the check near
# 5 s (12 dimensions of 1,000 choices took over a minute, the caps above alone allow six).
# One choice list of the longest kind fits, with every other dimension's bounds.
MAX_PROBES = 1200


class Dimension(_Strict):
    """One dimension of the search space: exactly one of the four forms."""

    uniform: Bounds | None = Field(None, description="[low, high]: a float, uniformly")
    log_uniform: Bounds | None = Field(
        None, description="[low, high], both > 0: a float, uniformly in its logarithm")
    int: Annotated[list[Integer], Field(min_length=2, max_length=2)] | None = Field(
        None, description="[low, high]: an integer, inclusive")
    choice: Annotated[list[Scalar], Field(min_length=1, max_length=MAX_CHOICES)] | None = Field(
        None, description=f"one of these values (numbers, strings or booleans; at most "
                          f"{MAX_CHOICES}: each is validated before the study starts)")

    @model_validator(mode="after")
    def _one_form(self) -> Dimension:
        given = [k for k in ("uniform", "log_uniform", "int", "choice")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise PydanticCustomError("dimension", "give exactly one of uniform, log_uniform, "
                                      "int or choice (got {g})", {"g": ", ".join(given) or "none"})
        bounds = self.uniform or self.log_uniform or self.int
        if bounds is not None and not bounds[0] < bounds[1]:
            raise PydanticCustomError("bounds", "bounds must be [low, high] with low < high, "
                                      "got {b}", {"b": bounds})
        if self.log_uniform is not None and self.log_uniform[0] <= 0:
            raise PydanticCustomError("log_bounds", "log_uniform needs low > 0, got {b}",
                                      {"b": self.log_uniform})
        return self


class MetricRef(_Strict):
    """A metric of one controller's run, aggregated over the trial's realisations."""

    controller: str = Field(description="controller name in the base scenario")
    variable: str = Field(description="state or input name, 'total', or s1, s2, ...")
    metric: str = Field(description="metric name, e.g. rms_error, control_effort")
    aggregate: Aggregate | None = Field(
        None, description="mean, median, p95 or worst over the realisations that did not "
                          "diverge (default: robust.aggregate)")


class Objective(_Strict):
    """``minimize: {...}`` or ``maximize: {...}``."""

    minimize: MetricRef | None = Field(None, description="the metric to make small")
    maximize: MetricRef | None = Field(None, description="the metric to make large")

    @model_validator(mode="after")
    def _one(self) -> Objective:
        if (self.minimize is None) == (self.maximize is None):
            raise PydanticCustomError("objective", "give exactly one of minimize or maximize")
        return self


Bound = Annotated[float, Field(allow_inf_nan=False)] | Literal["base"]


class Constraint(_Strict):
    """A bound on an aggregated metric (``max`` or ``min``: a number, or ``base`` for the
    base design's own value on the same realisations), or ``within_limits: true``: each
    limited input's peak |command| (worst over the realisations) at most the nearer
    position limit's distance from zero, so the command stays within the limits."""

    controller: str = Field(description="controller name in the base scenario")
    variable: str | None = Field(None, description="state or input name, 'total', s1, ...")
    metric: str | None = Field(None, description="metric name")
    max: Bound | None = Field(None, description="upper bound: a number or 'base'")
    min: Bound | None = Field(None, description="lower bound: a number or 'base'")
    base_factor: Annotated[float, Field(gt=0, allow_inf_nan=False)] = Field(
        1.0, description="multiplies the base value where a bound is 'base'")
    aggregate: Aggregate | None = Field(
        None, description="how the metric is aggregated (default: robust.aggregate)")
    within_limits: Flag = Field(
        False, description="instead of a metric: the peak command of every input with "
                           "position limits stays within them")

    @model_validator(mode="after")
    def _form(self) -> Constraint:
        if self.within_limits:
            if any(v is not None for v in (self.variable, self.metric, self.max, self.min)):
                raise PydanticCustomError("constraint", "within_limits takes only controller")
            return self
        if self.variable is None or self.metric is None:
            raise PydanticCustomError("constraint", "a constraint needs variable and metric "
                                      "(or within_limits: true)")
        if (self.max is None) == (self.min is None):
            raise PydanticCustomError("constraint", "give exactly one of max or min")
        return self


class Robust(_Strict):
    """How a trial is scored: over a fixed Monte Carlo set of drawn plants and
    disturbance seeds (the same set for every trial)."""

    realisations: Annotated[Integer, Field(ge=1, le=100_000)] = Field(
        1, description="realisations per trial (1 for a deterministic, exact scenario)")
    aggregate: Aggregate = Field("mean", description="default aggregate of objectives and "
                                                     "constraints")
    seed: Annotated[Integer, Field(ge=0, lt=2**63)] | None = Field(
        None, description="base seed of the set (default: the base scenario's seed)")


class SamplerModel(_Strict):
    """An optuna sampler and its options."""

    type: Literal["tpe", "nsga2", "random"] = Field(description="tpe, nsga2 or random")
    n_startup_trials: Annotated[Integer, Field(ge=1)] | None = Field(
        None, description="tpe: random trials before the model is used (default 10)")
    population_size: Annotated[Integer, Field(ge=2)] | None = Field(
        None, description="nsga2: individuals per generation (default 50)")


class TuneModel(_Strict):
    """A tuning study over a base scenario."""

    name: str | None = Field(None, pattern=NAME_PATTERN,
                             description="study name and output folder (default: file name)")
    description: str = Field("", description="free text")
    base: str | dict[str, Any] = Field(
        description="scenario file (relative to this file) or an inline scenario")
    set: dict[Annotated[str, Field(pattern=PATH_PATTERN)], Any] = Field(
        default_factory=dict, description="fixed changes to the base at dotted paths "
                                          "(any YAML value), applied before the space")
    space: Annotated[dict[Annotated[str, Field(pattern=PATH_PATTERN)], Dimension],
                     Field(min_length=1, max_length=MAX_DIMENSIONS)] = Field(
        description="dotted field path -> dimension, e.g. design.gamma: {log_uniform: [1, "
                    "200]}; list indices as numbers (design.R.0)")
    objectives: Annotated[list[Objective], Field(min_length=1, max_length=4)] = Field(
        description="one objective, or several for a Pareto front")
    constraints: list[Constraint] = Field(
        default_factory=list, description="bounds a trial must meet to be feasible (not "
                                          "diverging is always required)")
    robust: Robust = Field(default_factory=Robust, description="the Monte Carlo set")
    sampler: Literal["tpe", "nsga2", "random"] | SamplerModel | None = Field(
        None, description="default: tpe for one objective, nsga2 for several")
    seed: Annotated[Integer, Field(ge=0, lt=2**63)] = Field(0, description="sampler seed")
    start_from_base: Flag = Field(
        True, description="make the base scenario's own values (where every dimension has "
                          "one inside its range) the study's first trial")
    trials: Annotated[Integer, Field(ge=1, le=1_000_000)] = Field(
        100, description="finished trials the study should hold (--trials overrides)")


# --- Loaded, checked study ---------------------------------------------------------------

@dataclass(frozen=True)
class SpaceDim:
    path: str
    kind: Literal["uniform", "log_uniform", "int", "choice"]
    low: float | None = None
    high: float | None = None
    choices: tuple[Scalar, ...] = ()

    def probes(self) -> list[Scalar]:
        """Values every trial's value lies between (bounds) or among (choices)."""
        if self.kind == "choice":
            return list(self.choices)
        if self.kind == "int":
            return [int(self.low), int(self.high)]  # type: ignore[arg-type]
        return [float(self.low), float(self.high)]  # type: ignore[arg-type]


@dataclass(frozen=True)
class Target:
    """An aggregated metric: an objective (``direction``) or a constraint (``bound``)."""

    controller: str
    variable: str
    metric: str
    aggregate: str
    direction: Literal["minimize", "maximize"] | None = None
    bound_kind: Literal["max", "min"] | None = None
    bound: float | None = None  # None: the base value times base_factor
    base_factor: float = 1.0
    unit: str = ""

    @property
    def key(self) -> tuple[str, str, str]:
        return self.controller, self.variable, self.metric

    @property
    def label(self) -> str:
        return f"{self.controller}/{self.variable}/{self.metric}/{self.aggregate}"

    @property
    def axis_label(self) -> str:
        text = f"{self.aggregate} {self.metric} of {self.variable} ({self.controller})"
        return f"{text} [{self.unit}]" if self.unit else text

    def bound_text(self) -> str:
        op = "<=" if self.bound_kind == "max" else ">="
        rhs = (f"{self.bound:g}" if self.bound is not None else
               "base" if self.base_factor == 1.0 else f"{self.base_factor:g} x base")
        return f"{self.label} {op} {rhs}"


@dataclass(frozen=True)
class LoadedTune:
    model: TuneModel
    source: Source
    name: str
    base_data: dict[str, Any]       # the base scenario with `set` applied
    base_dir: Path                  # where the base's relative paths resolve
    base_spec: ScenarioSpec
    dims: tuple[SpaceDim, ...]
    objectives: tuple[Target, ...]
    constraints: tuple[Target, ...]
    controllers: tuple[str, ...]    # simulated in every trial
    realisations: int
    robust_seed: int
    sampler: str
    sampler_options: dict[str, int]
    warnings: tuple[str, ...] = field(default=())

    def scenario_data(self, params: dict[str, Scalar]) -> dict[str, Any]:
        """The base scenario with ``params`` at their paths."""
        data = copy.deepcopy(self.base_data)
        for path, value in params.items():
            set_path(data, path, value)
        return data

    def spec(self, params: dict[str, Scalar]) -> ScenarioSpec:
        """The validated scenario of one trial, with only the simulated controllers."""
        import dataclasses

        from . import scenario_from_data

        data = self.scenario_data(params)
        loaded = scenario_from_data(Source(data=data, file=self.source.file),
                                    base_dir=self.base_dir, name=self.name)
        spec = loaded.spec
        keep = tuple(c for c in spec.controllers if c.name in self.controllers)
        return dataclasses.replace(spec, controllers=keep)

    def base_params(self) -> dict[str, Scalar] | None:
        """The base scenario's value at every dimension's path, if each has one inside
        the dimension's range (or among its choices); else None."""
        out: dict[str, Scalar] = {}
        for d in self.dims:
            value = get_path(self.base_data, d.path)
            if isinstance(value, str) and d.kind != "choice":
                try:  # YAML 1.1 reads 1.0e9 (no sign in the exponent) as text
                    value = float(value)
                except ValueError:
                    return None
            if d.kind == "choice":
                if value not in d.choices:
                    return None
            elif (isinstance(value, bool) or not isinstance(value, int | float)
                  or not d.low <= value <= d.high  # type: ignore[operator]
                  or (d.kind == "int" and value != int(value))):
                return None
            out[d.path] = int(value) if d.kind == "int" else (
                float(value) if d.kind != "choice" else value)
        return out

    def best_data(self, params: dict[str, Scalar], name: str) -> dict[str, Any]:
        """A complete scenario of ``params`` whose `smcsq run` reproduces the trial: the
        Monte Carlo set (seed, realisations) goes into the file."""
        data = self.scenario_data(params)
        data["name"] = name
        data["seed"] = self.robust_seed
        if self.base_spec.uncertain:
            data["monte_carlo"] = {"realisations": self.realisations}
        else:
            data.pop("monte_carlo", None)
        for key in ("plant", "design_plant"):  # relative plant files: make them absolute
            entry = data.get(key)
            if isinstance(entry, dict) and entry.get("model") == "file" and not Path(
                    str(entry.get("path", ""))).is_absolute():
                entry["path"] = str((self.base_dir / entry["path"]).resolve())
        return data

    def fingerprint(self) -> str:
        """Hash of what makes trials comparable (space, objectives, constraints, set,
        base): a study is resumed only with the same one."""
        content = {"base": self.base_data, "space": [vars(d) for d in self.dims],
                   "objectives": [vars(t) for t in self.objectives],
                   "constraints": [vars(t) for t in self.constraints],
                   "realisations": self.realisations, "robust_seed": self.robust_seed}
        text = json.dumps(content, sort_keys=True, default=str, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def get_path(data: Any, path: str) -> Any:
    """The value at a dotted path (list indices as numbers), or None if absent."""
    cur = data
    for key in path.split("."):
        if isinstance(cur, list) and key.isdigit() and int(key) < len(cur):
            cur = cur[int(key)]
        elif isinstance(cur, dict) and key in cur:
            cur = cur[key]
        else:
            return None
    return cur


def dump_scenario(data: dict[str, Any], header: str) -> str:
    """YAML text of a scenario, with ``header`` as comment lines."""
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comment + yaml.safe_dump(data, sort_keys=False, default_flow_style=None,
                                    allow_unicode=True, width=100)


def _sub_source(source: Source, prefix: FieldPath, data: Any) -> Source:
    lines = {p[len(prefix):]: ln for p, ln in source.lines.items() if p[:len(prefix)] == prefix}
    return Source(data=data, file=source.file, lines=lines)


def _load_base(model: TuneModel, source: Source) -> tuple[dict[str, Any], Source, Path]:
    from .sweep import load_base

    data, base_source, folder = load_base(model.base, source, Path(source.file).parent)
    if base_source is None:  # inline: its lines are the tune file's
        base_source = _sub_source(source, ("base",), model.base)
    return data, base_source, folder


def _blame_set(path: FieldPath, keys: list[str]) -> FieldPath:
    dotted = ".".join(str(p) for p in path)
    for key in keys:
        if dotted == key or dotted.startswith(key + ".") or key.startswith(dotted + "."):
            return ("set", key)
    return ("set",)


def _variable_metrics(spec: ScenarioSpec, variable: str) -> tuple[str, ...] | None:
    plant = spec.plant
    if variable in plant.state_names:
        return STATE_METRICS
    if variable in plant.input_names:
        return INPUT_METRICS
    if variable == "total":
        return TOTAL_METRICS
    if re.fullmatch(r"s[1-9][0-9]*", variable):
        return SLIDING_METRICS
    return None


def _unit(spec: ScenarioSpec, variable: str, metric: str) -> str:
    plant = spec.plant
    if variable in plant.state_names:
        u = plant.state_units[plant.state_names.index(variable)]
        if metric in ("nrms_error", "tracking_accuracy"):
            return ""
        return (f"{u} s" if u else "s") if metric == "iae" else u
    units = (plant.input_units if variable == "total" else
             [plant.input_units[plant.input_names.index(variable)]]
             if variable in plant.input_names else [])
    if metric in INPUT_METRICS and len(set(units)) == 1:
        u = units[0]
        return (f"{u}/s" if u and u != "1" else "1/s") if metric == "chattering" else u
    if metric == "reaching_time":
        return "s"
    return ""


def _target(ref: MetricRef | Constraint, spec: ScenarioSpec, names: list[str], path: FieldPath,
            source: Source, default_aggregate: str, problems: list[Problem]) -> bool:
    """Check a metric reference; append problems; True if it is usable."""
    ok = True
    if ref.controller not in names:
        problems.append(Problem(f"controller {ref.controller!r} is not in the base scenario; "
                                f"its controllers: {', '.join(names)}", (*path, "controller"),
                                source.line((*path, "controller"))))
        ok = False
    if isinstance(ref, Constraint) and ref.within_limits:
        return ok
    assert ref.variable is not None and ref.metric is not None
    allowed = _variable_metrics(spec, ref.variable)
    if allowed is None:
        valid = [*spec.plant.state_names, *spec.plant.input_names, "total", "s1", "s2", "..."]
        problems.append(Problem(f"unknown variable {ref.variable!r}; valid: {', '.join(valid)}",
                                (*path, "variable"), source.line((*path, "variable"))))
        return False
    if ref.metric not in allowed:
        problems.append(Problem(
            f"no metric {ref.metric!r} is written for variable {ref.variable!r}; metrics of "
            f"that variable: {', '.join(allowed)}", (*path, "metric"),
            source.line((*path, "metric"))))
        return False
    if ref.metric in ("nrms_error", "tracking_accuracy") and ref.variable in \
            spec.plant.state_names and spec.references[spec.plant.state_index(
                ref.variable)].is_zero:
        problems.append(Problem(f"{ref.metric} is not written for {ref.variable!r}: its "
                                "reference is zero", (*path, "metric"),
                                source.line((*path, "metric"))))
        return False
    return ok


def _read_tune(path: Path | str) -> tuple[Source, TuneModel, str]:
    """The tune file, validated against the schema, and the study's name."""
    from . import validation_error

    source = load_yaml(path)
    if not isinstance(source.data, dict):
        raise InputError.single("a tune file must be a mapping", file=source.file)
    try:
        model = TuneModel.model_validate(source.data)
    except ValidationError as exc:
        raise validation_error(exc, source, TuneModel) from None
    name = model.name or Path(source.file).stem
    if not re.fullmatch(NAME_PATTERN, name):
        raise InputError([Problem(f"study name {name!r} (from the file name) is not usable as a "
                                  "folder; set 'name:'", ("name",), source.line(("name",)))],
                         source.file)
    return source, model, name


def _base_with_set(model: TuneModel, source: Source, name: str
                   ) -> tuple[dict[str, Any], Path, ScenarioSpec]:
    """The base scenario with the ``set`` changes, where its relative paths resolve, and
    its validated spec; problems of the base itself against its own file and lines, those
    of a change against the change."""
    from . import scenario_from_data

    base, base_source, base_dir = _load_base(model, source)
    scenario_from_data(base_source, base_dir=base_dir, name=name)
    problems: list[Problem] = []
    for key, value in model.set.items():
        try:
            set_path(base, key, value)
        except ValueError as exc:
            problems.append(Problem(str(exc), ("set", key), source.line(("set", key))))
    if problems:
        raise InputError(problems, source.file)
    try:
        loaded = scenario_from_data(Source(data=base, file=source.file), base_dir=base_dir,
                                    name=name)
    except InputError as exc:
        keys = list(model.set)
        raise InputError([Problem(f"after set: {format_path(p.path)}: {p.message}",
                                  _blame_set(p.path, keys),
                                  source.line(_blame_set(p.path, keys)))
                          for p in exc.problems], source.file) from None
    return base, base_dir, loaded.spec


def _objectives(model: TuneModel, spec: ScenarioSpec, names: list[str], source: Source,
                problems: list[Problem]) -> list[Target]:
    default_agg = model.robust.aggregate
    objectives: list[Target] = []
    for i, obj in enumerate(model.objectives):
        direction: Literal["minimize", "maximize"] = ("minimize" if obj.minimize is not None
                                                      else "maximize")
        ref = obj.minimize or obj.maximize
        assert ref is not None
        if _target(ref, spec, names, ("objectives", i, direction), source, default_agg,
                   problems):
            objectives.append(Target(ref.controller, ref.variable, ref.metric,
                                     ref.aggregate or default_agg, direction=direction,
                                     unit=_unit(spec, ref.variable, ref.metric)))
    return objectives


def _limit_constraints(con: Constraint, i: int, spec: ScenarioSpec, source: Source,
                       problems: list[Problem]) -> list[Target]:
    """``within_limits: true``: a peak-command bound per input with position limits."""
    limited = [(j, a) for j, a in enumerate(spec.actuators) if a.limited]
    if not limited:
        problems.append(Problem("within_limits: no input of the base scenario has "
                                "position limits", ("constraints", i, "within_limits"),
                                source.line(("constraints", i, "within_limits"))))
    out = []
    for j, a in limited:
        # peak_input is max |command|: within [lower, upper] for sure when it stays
        # below the nearer limit's distance from zero.
        bound = min(abs(a.lower), abs(a.upper))
        name_j = spec.plant.input_names[j]
        out.append(Target(con.controller, name_j, "peak_input", "worst",
                          bound_kind="max", bound=float(bound),
                          unit=spec.plant.input_units[j]))
    return out


def _constraints(model: TuneModel, spec: ScenarioSpec, names: list[str], source: Source,
                 problems: list[Problem]) -> list[Target]:
    default_agg = model.robust.aggregate
    constraints: list[Target] = []
    for i, con in enumerate(model.constraints):
        if not _target(con, spec, names, ("constraints", i), source, default_agg, problems):
            continue
        if con.within_limits:
            constraints += _limit_constraints(con, i, spec, source, problems)
            continue
        assert con.variable is not None and con.metric is not None
        kind: Literal["max", "min"] = "max" if con.max is not None else "min"
        raw = con.max if con.max is not None else con.min
        constraints.append(Target(con.controller, con.variable, con.metric,
                                  con.aggregate or default_agg, bound_kind=kind,
                                  bound=None if raw == "base" else float(raw),  # type: ignore[arg-type]
                                  base_factor=con.base_factor,
                                  unit=_unit(spec, con.variable, con.metric)))
    return constraints


def _dimensions(model: TuneModel, source: Source, problems: list[Problem]
                ) -> tuple[list[SpaceDim], bool]:
    """The search space, and whether a dimension lies inside another (a problem)."""
    dims = []
    for key, d in model.space.items():
        if d.choice is not None:
            dims.append(SpaceDim(key, "choice", choices=tuple(d.choice)))
        else:
            kind_d = "uniform" if d.uniform else "log_uniform" if d.log_uniform else "int"
            bounds = d.uniform or d.log_uniform or d.int
            assert bounds is not None
            dims.append(SpaceDim(key, kind_d, low=bounds[0], high=bounds[1]))  # type: ignore[arg-type]
    overlap = False
    for a in dims:
        for b in dims:
            if a is not b and b.path.startswith(a.path + "."):
                overlap = True
                problems.append(Problem(f"{b.path!r} lies inside {a.path!r}; a value can be "
                                        "searched at one of them only", ("space", b.path),
                                        source.line(("space", b.path))))
    return dims, overlap


def _sampler(model: TuneModel, objectives: int) -> tuple[str, dict[str, int]]:
    """The sampler's name (default: tpe for one objective, nsga2 for several) and
    options."""
    sampler_model = model.sampler
    if sampler_model is None:
        sampler_model = "tpe" if objectives == 1 else "nsga2"
    if isinstance(sampler_model, str):
        return sampler_model, {}
    options = {k: v for k, v in (("n_startup_trials", sampler_model.n_startup_trials),
                                 ("population_size", sampler_model.population_size))
               if v is not None}
    return sampler_model.type, options


def load_tune(path: Path | str) -> LoadedTune:
    """Read a tune file, resolve its base scenario and check every part of it."""
    from ...simulation.runner import design_controllers

    source, model, name = _read_tune(path)
    base, base_dir, spec = _base_with_set(model, source, name)
    names = [c.name for c in spec.controllers]
    problems: list[Problem] = []
    objectives = _objectives(model, spec, names, source, problems)
    constraints = _constraints(model, spec, names, source, problems)
    simulated = tuple(n for n in names if n in {t.controller for t in (*objectives,
                                                                       *constraints)})
    dims, overlap = _dimensions(model, source, problems)
    warnings: list[str] = []
    realisations = model.robust.realisations
    if not spec.uncertain and realisations > 1:
        warnings.append(f"the base scenario has no uncertainty and no random disturbance: "
                        f"every realisation would be the same, so 1 is used instead of "
                        f"{realisations}")
        realisations = 1
    sampler, options = _sampler(model, len(objectives))
    tune = LoadedTune(model=model, source=source, name=name, base_data=base, base_dir=base_dir,
                      base_spec=spec, dims=tuple(dims), objectives=tuple(objectives),
                      constraints=tuple(constraints), controllers=simulated,
                      realisations=realisations,
                      robust_seed=model.robust.seed if model.robust.seed is not None
                      else spec.seed, sampler=sampler, sampler_options=options,
                      warnings=tuple(warnings))
    probes = sum(len(d.probes()) for d in dims)
    if probes > MAX_PROBES:  # refused before the first probe is built
        problems.append(Problem(
            f"the space has {probes:,} values to validate (each dimension's bounds and "
            f"every choice), more than the limit of {MAX_PROBES:,}: each is checked by "
            "building and designing the scenario before the study starts; give long lists "
            "of numbers as a range (uniform, log_uniform or int) instead", ("space",),
            source.line(("space",))))
    elif not overlap:  # independent of the objectives' problems: report both together
        problems.extend(_probe_space(tune, design_controllers))
    if problems:
        raise InputError(problems, source.file)
    return tune


def _probe_space(tune: LoadedTune, design: Any) -> list[Problem]:
    """Validate the scenario with each dimension at each of its bounds (or choices),
    the others at the base scenario's values, and design its controllers (so that each
    problem is blamed on the dimension that causes it)."""
    source = tune.source
    problems: list[Problem] = []
    for d in tune.dims:
        where: FieldPath = ("space", d.path)
        for value in d.probes():
            params = {d.path: value}
            try:
                spec = tune.spec(params)
                design(spec)
            except ValueError as exc:
                problems.append(Problem(f"cannot set {d.path!r}: {exc}", where,
                                        source.line(where)))
                break
            except InputError as exc:
                first = exc.problems[0]
                more = f" (and {len(exc.problems) - 1} more)" if len(exc.problems) > 1 else ""
                if first.path and ".".join(map(str, first.path)) not in (d.path,) and any(
                        p.path and ".".join(map(str, p.path)) == d.path for p in exc.problems):
                    first = next(p for p in exc.problems
                                 if ".".join(map(str, p.path)) == d.path)
                problems.append(Problem(
                    f"{d.path} = {value!r} gives an invalid scenario: "
                    f"{format_path(first.path)}: {first.message}{more}", where,
                    source.line(where)))
                break
    return problems
