"""The scenario file format: pydantic models, and their translation into the frozen
numeric :class:`~smcsq.spec.ScenarioSpec`.

Every model forbids unknown keys and is frozen. Checks that need the plant (matrix
shapes, state names, Q and R properties, stabilisability) happen in
:func:`to_spec`, which raises :class:`~smcsq.errors.InputError` with the field path.
"""

from __future__ import annotations

import dataclasses
import math
from difflib import get_close_matches
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from .. import dryden, plants
from ..controllers import LAWS, check_design
from ..errors import FieldPath, InputError, Problem
from ..reconfigure import failure_onset
from ..spec import (
    MAX_STEP_DIVISOR,
    Actuator,
    ControllerSpec,
    Design,
    Disturbance,
    Gust,
    MetricSettings,
    NonlinearPlant,
    Plant,
    Reaching,
    Reconfigure,
    ScenarioSpec,
    Signal,
    SimulationSettings,
    Sinusoid,
    WhiteNoise,
    frozen_array,
)

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$"


def _not_bool(value: Any) -> Any:
    """YAML's true/false are not numbers (pydantic would read them as 1 and 0)."""
    if isinstance(value, bool):
        raise PydanticCustomError("bool_number", "expected a number, got {v}",
                                  {"v": str(value).lower()})
    return value


Number = Annotated[float, BeforeValidator(_not_bool)]
Finite = Annotated[Number, Field(allow_inf_nan=False)]
Positive = Annotated[Number, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[Number, Field(ge=0, allow_inf_nan=False)]


class Strict(BaseModel):
    """Base: unknown keys rejected (the error lists the valid ones), values frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


# --- Plants ---------------------------------------------------------------------------

class MassSpringDamper(Strict):
    """The N-cart chain of thesis section 4.1 (springs and dampers between carts)."""

    model: Literal["mass_spring_damper"]
    carts: Annotated[int, Field(ge=2, le=200)] = 4
    actuated_carts: list[int] = Field(default_factory=lambda: [1, 4],
                                      description="1-based carts carrying a force input")
    mass: Positive | list[Positive] = 1.0
    stiffness: NonNegative | list[NonNegative] = 36.0
    damping: NonNegative | list[NonNegative] = 0.6


class Aircraft(Strict):
    """Longitudinal jet aircraft (substitute A; see the README)."""

    model: Literal["thesis_longitudinal", "f16_longitudinal"]


class AirDataNames(Strict):
    airspeed: str
    flight_path: str
    pitch: str


class InlinePlant(Strict):
    """A plant given by its matrices."""

    model: Literal["matrix"]
    A: list[list[Finite]]
    B: list[list[Finite]]
    C: list[list[Finite]] | None = None
    state_names: list[str] | None = None
    state_units: list[str] | None = None
    input_names: list[str] | None = None
    input_units: list[str] | None = None
    airdata: AirDataNames | None = None
    trim_airspeed: Positive | None = None


class FilePlant(Strict):
    """A plant read from ``.npz`` or ``.mat`` (arrays A, B, optional C and names)."""

    model: Literal["file"]
    path: str = Field(description="relative to the scenario file")
    state_names: list[str] | None = None
    state_units: list[str] | None = None
    input_names: list[str] | None = None
    input_units: list[str] | None = None


class F16Nonlinear(Strict):
    """The nonlinear Stevens & Lewis F-16 (longitudinal) flown about a trim; the laws are
    designed on its linearisation there (smcsq.nonlinear). Defaults: the book's Example
    3.8-1 (502 ft/s, sea level, level flight, xcg 0.30)."""

    model: Literal["f16_nonlinear"]
    V_t: Positive = Field(502.0, description="trim true airspeed, ft/s")
    altitude: Finite = Field(0.0, description="trim altitude, ft (the tables: 0 to 50 000)")
    gamma: Finite = Field(0.0, description="trim flight-path angle, deg")
    xcg: Finite = Field(0.30, description="centre of gravity, fraction of the mean "
                                          "aerodynamic chord (0.20 to 0.50)")
    engine: Literal["static", "lag"] = Field(
        "static", description="static: thrust follows the throttle (the power lag "
        "eliminated, as in the linearisation); lag: the book's power lag, a state the "
        "controller does not see")
    simulate: Literal["nonlinear", "linearised"] = Field(
        "nonlinear", description="fly the nonlinear equations, or the linearisation at the "
        "trim (for comparison)")


PlantModel = Annotated[MassSpringDamper | Aircraft | InlinePlant | FilePlant | F16Nonlinear,
                       Field(discriminator="model")]


# --- Design ---------------------------------------------------------------------------

class TrackWeight(Strict):
    """``Q`` shortcut: identity (times ``base``) with ``weight`` on the tracked state(s)."""

    track: str | list[str]
    weight: Positive = 1e9
    base: NonNegative = 1.0


Matrix = list[list[Finite]]


class DesignModel(Strict):
    Q: TrackWeight | Matrix | list[Finite] = Field(
        description="full matrix, diagonal list, or {track: <state>, weight: 1e9}")
    R: Matrix | list[Finite] | Finite = Field(description="full matrix, diagonal list or scalar")
    gamma: Finite = Field(description="sliding-surface constant, > 0")

    @field_validator("gamma")
    @classmethod
    def _gamma(cls, v: float) -> float:
        if v <= 0:
            raise PydanticCustomError("gamma", "gamma must be > 0, got {v}", {"v": v})
        return v


# --- Controllers ----------------------------------------------------------------------

class ReachingModel(Strict):
    """Switching term ``-G eta phi(s / boundary_layer)``."""

    function: Literal["sign", "sat", "tanh"]
    eta: NonNegative
    boundary_layer: Positive | None = Field(
        None, description="width of the sat/tanh layer (required for those)")

    @model_validator(mode="after")
    def _layer(self) -> ReachingModel:
        if self.function != "sign" and self.boundary_layer is None:
            raise PydanticCustomError(
                "missing_layer", "the {f} reaching law needs boundary_layer > 0",
                {"f": self.function})
        return self


class OutputFilter(Strict):
    """First-order low-pass filter on the commanded input."""

    cutoff_hz: Positive


class ReconfigureModel(Strict):
    """Reconfiguration after a failure (thesis section 5.2): ``detection_delay`` s after
    the first failure's onset the law switches to ``design`` (new Q, R, gamma on the
    nominal plant) or, with ``auto: true``, to a redesign on the plant the controller
    then believes in (``B diag(effectiveness)``, R divided by effectiveness squared, lost
    inputs removed)."""

    detection_delay: NonNegative = Field(description="s after the failure's onset")
    design: DesignModel | None = Field(None, description="the new Q, R and gamma")
    auto: bool = Field(False, description="redesign on the believed plant")

    @model_validator(mode="after")
    def _one(self) -> ReconfigureModel:
        if (self.design is None) == (not self.auto):
            raise PydanticCustomError("reconfigure", "give either design (the new Q, R, "
                                      "gamma) or auto: true, not both and not neither")
        return self


class ControllerModel(Strict):
    law: Literal["pseudo_inverse", "squaring", "squaring_exact", "lqr"]
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.+-]+$")
    reaching: ReachingModel | None = None
    output_filter: OutputFilter | None = None
    sample_time: Positive | None = Field(
        None, description="digital controller: evaluate the law every sample_time s and "
                          "hold it (zero-order hold); default continuous")
    design: DesignModel | None = Field(
        None, description="this controller's own Q, R and gamma (default: the scenario's "
                          "design)")
    reconfigure: ReconfigureModel | None = Field(
        None, description="switch to a new design once an actuator failure is detected")

    @model_validator(mode="before")
    @classmethod
    def _from_name(cls, data: Any) -> Any:
        return {"law": data} if isinstance(data, str) else data


# --- References -----------------------------------------------------------------------

class Zero(Strict):
    type: Literal["zero"]


class Constant(Strict):
    type: Literal["constant"]
    value: Finite = 0.0


class Harmonic(Strict):
    type: Literal["sine", "cosine"]
    amplitude: Finite = 1.0
    frequency: NonNegative = Field(1.0, description="rad/s")
    phase: Finite = Field(0.0, description="rad")
    offset: Finite = 0.0


class Step(Strict):
    type: Literal["step"]
    time: NonNegative = 0.0
    value: Finite = 1.0
    initial: Finite = 0.0


SignalModel = Annotated[Zero | Constant | Harmonic | Step, Field(discriminator="type")]


def to_signal(model: Zero | Constant | Harmonic | Step) -> Signal:
    if isinstance(model, Harmonic):
        return Signal(model.type, amplitude=model.amplitude, frequency=model.frequency,
                      phase=model.phase, offset=model.offset)
    if isinstance(model, Constant):
        return Signal("constant", offset=model.value)
    if isinstance(model, Step):
        return Signal("step", time=model.time, value=model.value, initial=model.initial)
    return Signal("zero")


# --- Actuators ------------------------------------------------------------------------

class Effectiveness(Strict):
    scale: NonNegative
    onset: NonNegative = Field(0.0, description="s; 1 before, scale from onset on")


class Stuck(Strict):
    onset: NonNegative = Field(description="s")
    position: Finite | None = Field(None, description="stuck value; omitted: hold position")


class ActuatorModel(Strict):
    effectiveness: Effectiveness | NonNegative = 1.0
    stuck: Stuck | None = None
    limits: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = Field(
        None, description="[lower, upper] position limits")
    rate_limit: Positive | None = Field(None, description="units per second")
    time_constant: Positive | None = Field(None, description="first-order lag, s")
    delay: NonNegative = Field(0.0, description="transport delay between the controller "
                                                "and this actuator, s (added to input_delay)")

    @field_validator("limits")
    @classmethod
    def _ordered(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not v[0] < v[1]:
            raise PydanticCustomError("limits", "limits must be [lower, upper] with lower < "
                                      "upper, got {v}", {"v": v})
        return v


# --- Disturbances ---------------------------------------------------------------------

class DisturbanceModel(Strict):
    """Matched (``input``), unmatched (``state``) or sensor disturbance."""

    name: str = Field(pattern=r"^[A-Za-z0-9_]+$")
    target: Literal["input", "state", "sensor"]
    channel: str = Field(description="input name (target input) or state name")
    type: Literal["sine", "cosine", "constant", "step", "white_noise"]
    amplitude: Finite = 1.0
    frequency: NonNegative = 1.0
    phase: Finite = 0.0
    offset: Finite = 0.0
    value: Finite = 0.0
    time: NonNegative = 0.0
    intensity: Positive | None = Field(None, description="white noise PSD (units^2 s)")
    sample_time: Positive | None = Field(None, description="white noise hold, s")


class GustModel(Strict):
    """Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797)."""

    enabled: bool = True
    altitude: Finite = Field(description="ft")
    airspeed: Finite | None = Field(None, description="ft/s; default the plant's trim")
    intensity: str | None = Field(None, description="light, moderate or severe")
    w20: Finite | None = Field(None, description="wind speed at 20 ft, knots")
    sigma_u: Annotated[Finite, Field(ge=0, le=1e3)] | None = Field(None, description="ft/s")
    sigma_w: Annotated[Finite, Field(ge=0, le=1e3)] | None = Field(None, description="ft/s")
    length_u: Annotated[Finite, Field(ge=1.0, le=1e6)] | None = Field(None, description="ft")
    length_w: Annotated[Finite, Field(ge=1.0, le=1e6)] | None = Field(None, description="ft")
    spec: str = "MIL-F-8785C"
    injection: Literal["output", "plant"] = "output"


# --- Simulation, metrics, output ------------------------------------------------------

class SimulationModel(Strict):
    t_final: Positive = Field(30.0, description="s")
    dt: Positive = Field(1e-3, description="output sample step, s")
    max_step: Positive | None = Field(
        None, description="internal step bound for the fixed-step path, s")
    divergence_threshold: Positive = Field(1e6, description="|x| above this stops the run")

    @model_validator(mode="after")
    def _grid(self) -> SimulationModel:
        ratio = self.t_final / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise PydanticCustomError(
                "grid", "t_final ({t}) must be a whole multiple of dt ({dt})",
                {"t": self.t_final, "dt": self.dt})
        if ratio > 5e6:
            raise PydanticCustomError("grid", "t_final/dt = {r} samples is too many (max 5e6); "
                                      "use a larger dt", {"r": f"{ratio:.0f}"})
        if self.max_step is not None and self.t_final / min(self.max_step, self.dt) > 2e7:
            raise PydanticCustomError(
                "grid", "t_final/max_step = {r} internal steps is too many (max 2e7); use a "
                "larger max_step", {"r": f"{self.t_final / self.max_step:.0f}"})
        return self


Window = Annotated[list[NonNegative], Field(min_length=2, max_length=2)]


class MetricsModel(Strict):
    tracking_guard: Annotated[float, Field(gt=0, lt=1)] = Field(
        0.1, description="tracking accuracy skips |x_d| below this fraction of max|x_d|")
    sliding_band: Positive = Field(1e-2, description="band for the reaching time")
    steady_from: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.5, description="steady RMS of s over the last (1 - steady_from) of the run")
    window: Window | None = Field(
        None, description="[t0, t1] s: every metric over this window (default: the run)")
    windows: dict[Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")], Window] = Field(
        default_factory=dict, description="extra named windows [t0, t1]: rows with metric "
                                          "'<metric>@<name>'")
    metric_windows: dict[str, Window] = Field(
        default_factory=dict, description="a window [t0, t1] for one metric, e.g. "
                                          "chattering: [1.0, 30.0]")


class SensorModel(Strict):
    """A measured state (what the controller sees of it)."""

    delay: NonNegative = Field(0.0, description="transport delay of the measurement, s")


class OutputModel(Strict):
    plots: bool = True
    timeseries: bool = True
    timeseries_stride: Annotated[int, Field(ge=1)] = Field(
        10, description="write every k-th sample to timeseries.csv")


class Scenario(Strict):
    """One experiment: a plant, controllers to compare, references and conditions."""

    name: str | None = Field(None, pattern=NAME_PATTERN,
                             description="letters, digits, _ . - ; starts with a letter or digit")
    description: str = ""
    plant: PlantModel
    controllers: Annotated[list[ControllerModel], Field(min_length=1)]
    design: DesignModel
    references: dict[str, SignalModel] = Field(default_factory=dict)
    initial_state: dict[str, Finite] | list[Finite] = Field(default_factory=dict)
    actuators: dict[str, ActuatorModel] = Field(default_factory=dict)
    input_delay: NonNegative = Field(0.0, description="transport delay of every input, s")
    sensors: dict[str, SensorModel] = Field(default_factory=dict,
                                            description="per measured state")
    disturbances: list[DisturbanceModel] = Field(default_factory=list)
    gust: GustModel | None = None
    simulation: SimulationModel = Field(default_factory=SimulationModel)
    metrics: MetricsModel = Field(default_factory=MetricsModel)
    output: OutputModel = Field(default_factory=OutputModel)
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0


# --- Translation to the numeric spec ---------------------------------------------------

def _f16_nonlinear(model: F16Nonlinear) -> tuple[Plant, NonlinearPlant | None]:
    """The linearisation at the requested trim, and the nonlinear plant to simulate
    (``None`` with ``simulate: linearised``); trim problems point at the plant's fields."""
    from ..f16.model import F16Parameters
    from ..f16.trim import trim
    from ..nonlinear import linear_plant

    fields = {"vt": "V_t", "altitude": "altitude", "gamma": "gamma", "xcg": "xcg"}
    if model.engine == "lag" and model.simulate == "linearised":
        raise InputError.single("engine: lag applies to the nonlinear simulation; the "
                                "linearisation has the power lag eliminated (use engine: "
                                "static with simulate: linearised)", ("plant", "engine"))
    try:
        point = trim(model.V_t, model.altitude, math.radians(model.gamma),
                     params=F16Parameters(xcg=model.xcg))
    except InputError as exc:
        for p in exc.problems:
            p.path = ("plant", *(fields.get(str(q), q) for q in p.path))
        raise
    nonlinear = NonlinearPlant("f16", point, model.engine)
    plant = linear_plant(nonlinear, simulated=model.simulate == "nonlinear")
    return plant, nonlinear if model.simulate == "nonlinear" else None


def _plant(model: Any, base_dir: Path) -> Plant:
    if isinstance(model, F16Nonlinear):
        return _f16_nonlinear(model)[0]
    if isinstance(model, MassSpringDamper):
        return plants.mass_spring_damper(model.carts, model.actuated_carts, model.mass,
                                         model.stiffness, model.damping)
    if isinstance(model, Aircraft):
        return plants.longitudinal_aircraft(model.model)
    names = {k: getattr(model, k) for k in
             ("state_names", "state_units", "input_names", "input_units")}
    if isinstance(model, InlinePlant):
        for key in ("A", "B", "C"):
            rows = getattr(model, key)
            if rows is not None and len({len(r) for r in rows}) > 1:
                raise InputError.single(f"{key} has rows of different lengths",
                                        ("plant", key))
        air = model.airdata.model_dump() if model.airdata is not None else None
        return plants.matrix_plant(model.A, model.B, C=model.C, name="matrix", airdata=air,
                                   trim_airspeed=model.trim_airspeed, **names)
    path = Path(model.path)
    if not path.is_absolute():
        path = base_dir / path
    return plants.load_plant_file(path, **names)


def _state(plant: Plant, name: str, path: tuple[str | int, ...]) -> int:
    if name in plant.state_names:
        return plant.state_index(name)
    close = get_close_matches(name, plant.state_names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise InputError.single(f"unknown state {name!r}{hint}; states of this plant: "
                            f"{', '.join(plant.state_names)}", path)


def _input(plant: Plant, name: str, path: tuple[str | int, ...]) -> int:
    if name in plant.input_names:
        return plant.input_names.index(name)
    raise InputError.single(f"unknown input {name!r}; inputs of this plant: "
                            f"{', '.join(plant.input_names)}", path)


def _square(value: Any, size: int, label: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    path = ("design", label)
    if arr.ndim == 0:
        return float(arr) * np.eye(size)
    if arr.ndim == 1:
        if arr.size != size:
            raise InputError.single(f"{label} as a diagonal list needs {size} entries, got "
                                    f"{arr.size}", path)
        return np.diag(arr)
    if arr.shape != (size, size):
        raise InputError.single(f"{label} must be {size}x{size}, got "
                                f"{arr.shape[0]}x{arr.shape[1]}", path)
    return arr


def _design(model: DesignModel, plant: Plant) -> tuple[Design, tuple[int, ...]]:
    n, m = plant.n, plant.m
    tracked: tuple[int, ...] = ()
    if isinstance(model.Q, TrackWeight):
        names = [model.Q.track] if isinstance(model.Q.track, str) else model.Q.track
        tracked = tuple(_state(plant, s, ("design", "Q", "track")) for s in names)
        Q = model.Q.base * np.eye(n)
        for i in tracked:
            Q[i, i] = model.Q.weight
    else:
        if isinstance(model.Q, list) and model.Q and isinstance(model.Q[0], list) and len(
                {len(r) for r in model.Q}) > 1:
            raise InputError.single("Q has rows of different lengths", ("design", "Q"))
        Q = _square(model.Q, n, "Q")
        d = np.diag(Q)
        top = np.flatnonzero(d == d.max())
        if top.size == 1 and d.max() > np.median(d):
            tracked = (int(top[0]),)
    R = _square(model.R, m, "R")
    return Design(Q=frozen_array(Q), R=frozen_array(R), gamma=float(model.gamma)), tracked


def _own_design(model: DesignModel, plant: Plant, path: FieldPath) -> Design:
    """A controller's own (or reconfigured) design, problems reported under ``path``."""
    try:
        design, _ = _design(model, plant)
        check_design(plant, design)
    except InputError as exc:
        for p in exc.problems:
            p.path = (*path, *p.path)
        raise
    return design


def _reconfigure(model: ReconfigureModel, plant: Plant,
                 actuators: tuple[Actuator, ...] | None, t_final: float, path: FieldPath
                 ) -> Reconfigure:
    new = None if model.design is None else _own_design(model.design, plant, path)
    onset = None if actuators is None else failure_onset(actuators)
    if actuators is not None and onset is None:
        raise InputError.single(
            "reconfigure needs an actuator failure in the scenario (an effectiveness other "
            "than 1 or a stuck surface under 'actuators'); there is none", path)
    if onset is not None and onset + model.detection_delay >= t_final:
        raise InputError.single(
            f"the switch at t = {onset + model.detection_delay:g} s (failure at {onset:g} s "
            f"+ detection_delay) is not before the end of the run ({t_final} s)",
            (*path, "detection_delay"))
    return Reconfigure(detection_delay=float(model.detection_delay), design=new,
                       auto=model.auto)


def _controllers(models: list[ControllerModel], plant: Plant,
                 actuators: tuple[Actuator, ...] | None = None, t_final: float = math.inf
                 ) -> tuple[ControllerSpec, ...]:
    out = []
    for i, c in enumerate(models):
        own = None if c.design is None else _own_design(c.design, plant, ("controllers", i))
        reconf = None if c.reconfigure is None else _reconfigure(
            c.reconfigure, plant, actuators, t_final, ("controllers", i, "reconfigure"))
        name = c.name
        if name is None:
            name = c.law if c.reaching is None else f"{c.law}_{c.reaching.function}"
            if c.output_filter is not None:
                name += "_filtered"
            if c.sample_time is not None:
                name += "_digital"
        reach = None
        if c.reaching is not None:
            reach = Reaching(c.reaching.function, c.reaching.eta,
                             c.reaching.boundary_layer or 1.0)
            if c.law == "lqr":
                raise InputError.single("the lqr law has no sliding variable, so it takes no "
                                        "reaching law", ("controllers", i, "reaching"))
        out.append(ControllerSpec(name=name, law=c.law, reaching=reach,
                                  filter_cutoff_hz=None if c.output_filter is None
                                  else c.output_filter.cutoff_hz, sample_time=c.sample_time,
                                  design=own, reconfigure=reconf))
    names = [c.name for c in out]
    for i, name in enumerate(names):
        if names.index(name) != i:
            raise InputError.single(f"two controllers are named {name!r}; give each a "
                                    "distinct 'name'", ("controllers", i, "name"))
    assert set(c.law for c in out) <= set(LAWS)
    return tuple(out)


def _actuators(models: dict[str, ActuatorModel], plant: Plant, t_final: float,
               input_delay: float = 0.0) -> tuple[Actuator, ...]:
    if input_delay >= t_final:
        raise InputError.single(f"input_delay {input_delay} s is not shorter than the run "
                                f"({t_final} s)", ("input_delay",))
    acts = [Actuator(delay=input_delay) for _ in range(plant.m)]
    for name, a in models.items():
        j = _input(plant, name, ("actuators", name))
        eff = a.effectiveness
        scale, onset = (eff, 0.0) if isinstance(eff, float | int) else (eff.scale, eff.onset)
        lower, upper = (-math.inf, math.inf) if a.limits is None else a.limits
        for label, t in (("effectiveness", onset),
                         ("stuck", None if a.stuck is None else a.stuck.onset)):
            if t is not None and t > t_final:
                raise InputError.single(f"onset {t} s is after the end of the run "
                                        f"({t_final} s)", ("actuators", name, label))
        delay = input_delay + a.delay
        if delay >= t_final:
            raise InputError.single(f"the delay of {name} ({delay} s, with input_delay) is "
                                    f"not shorter than the run ({t_final} s)",
                                    ("actuators", name, "delay"))
        if a.stuck is not None and a.stuck.position is not None and not (
                lower <= a.stuck.position <= upper):
            raise InputError.single(f"stuck position {a.stuck.position} is outside the limits "
                                    f"[{lower}, {upper}]", ("actuators", name, "stuck"))
        acts[j] = Actuator(effectiveness=float(scale), effectiveness_onset=float(onset),
                           stuck_onset=None if a.stuck is None else a.stuck.onset,
                           stuck_position=None if a.stuck is None else a.stuck.position,
                           lower=float(lower), upper=float(upper), rate_limit=a.rate_limit,
                           time_constant=a.time_constant, delay=float(delay))
    return tuple(acts)


def _sensor_delays(model: Scenario, plant: Plant) -> tuple[float, ...]:
    delays = [0.0] * plant.n
    t_final = model.simulation.t_final
    for state, sensor in model.sensors.items():
        i = _state(plant, state, ("sensors", state))
        if sensor.delay >= t_final:
            raise InputError.single(f"delay {sensor.delay} s is not shorter than the run "
                                    f"({t_final} s)", ("sensors", state, "delay"))
        delays[i] = float(sensor.delay)
    return tuple(delays) if any(delays) else ()


def _delay_paths(model: Scenario, plant: Plant) -> list[tuple[float, FieldPath]]:
    """Every positive delay with the field that sets it."""
    out: list[tuple[float, FieldPath]] = []
    if model.input_delay > 0:
        out.append((model.input_delay, ("input_delay",)))
    for name, a in model.actuators.items():
        if a.delay > 0:
            out.append((model.input_delay + a.delay, ("actuators", name, "delay")))
    out += [(sn.delay, ("sensors", state, "delay")) for state, sn in model.sensors.items()
            if sn.delay > 0]
    return out


def _settings(model: Scenario, plant: Plant, problems: _Problems) -> SimulationSettings:
    """Horizon and steps; with delays, an internal step that divides every delay."""
    sim = model.simulation
    base = SimulationSettings(t_final=sim.t_final, dt=sim.dt, max_step=sim.max_step,
                              divergence_threshold=sim.divergence_threshold)
    delays = _delay_paths(model, plant)
    if not delays:
        return base
    settings = dataclasses.replace(base, delays=tuple(sorted({d for d, _ in delays})))
    if _step_exists(settings):
        return settings
    rule = (f"the internal step is dt/k (dt = {sim.dt:g} s, k <= {MAX_STEP_DIVISOR}"
            + (f", dt/k <= max_step = {sim.max_step:g} s" if sim.max_step else "") + ")")
    alone = [(d, p) for d, p in delays
             if not _step_exists(dataclasses.replace(base, delays=(d,)))]
    for d, path in alone or delays[:1]:
        what = (f"delay {d:g} s is not a whole number of internal steps" if alone else
                f"the delays {sorted({x for x, _ in delays})} have no common internal step")
        problems.items.append(Problem(f"{what}: {rule}; choose delays that are whole "
                                      "multiples of one such step", path))
    return base


def _step_exists(settings: SimulationSettings) -> bool:
    try:
        return settings.internal_step > 0
    except ValueError:
        return False


def _window(value: list[float], t_final: float, path: FieldPath) -> tuple[float, float]:
    t0, t1 = (float(v) for v in value)
    if not t0 < t1:
        raise InputError.single(f"a window is [t0, t1] with t0 < t1, got {value}", path)
    if t1 > t_final * (1 + 1e-12):
        raise InputError.single(f"window {value} ends after the run ({t_final} s)", path)
    return t0, t1


def _metric_settings(model: MetricsModel, t_final: float) -> MetricSettings:
    from ..metrics import METRIC_NAMES, RUN_METRICS

    windowed = [m for m in METRIC_NAMES if m not in RUN_METRICS]
    for metric in model.metric_windows:
        if metric not in windowed:
            close = get_close_matches(metric, windowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError.single(f"unknown metric {metric!r}{hint}; windowed metrics: "
                                    f"{', '.join(windowed)}", ("metrics", "metric_windows",
                                                               metric))
    return MetricSettings(
        tracking_guard=model.tracking_guard, sliding_band=model.sliding_band,
        steady_from=model.steady_from,
        window=None if model.window is None else _window(model.window, t_final,
                                                         ("metrics", "window")),
        windows=tuple((name, _window(w, t_final, ("metrics", "windows", name)))
                      for name, w in model.windows.items()),
        metric_windows=tuple((metric, _window(w, t_final, ("metrics", "metric_windows",
                                                           metric)))
                             for metric, w in model.metric_windows.items()))


def _disturbances(models: list[DisturbanceModel], plant: Plant, dt: float, t_final: float
                  ) -> tuple[Disturbance, ...]:
    out = []
    names = set()
    for i, d in enumerate(models):
        path = ("disturbances", i)
        if d.name in names:
            raise InputError.single(f"disturbance name {d.name!r} is used twice", (*path, "name"))
        names.add(d.name)
        index = (_input(plant, d.channel, (*path, "channel")) if d.target == "input"
                 else _state(plant, d.channel, (*path, "channel")))
        source: Sinusoid | WhiteNoise
        if d.type == "white_noise":
            if d.intensity is None:
                raise InputError.single("white_noise needs intensity > 0 (PSD, units^2 s)",
                                        (*path, "intensity"))
            ts = d.sample_time if d.sample_time is not None else dt
            source = WhiteNoise(intensity=d.intensity, sample_time=ts)
        elif d.type == "constant":
            source = Sinusoid(Signal("constant", offset=d.value))
        elif d.type == "step":
            if d.time > t_final:
                raise InputError.single(f"step time {d.time} s is after the end of the run "
                                        f"({t_final} s)", (*path, "time"))
            source = Sinusoid(Signal("step", time=d.time, value=d.value))
        else:
            source = Sinusoid(Signal(d.type, amplitude=d.amplitude, frequency=d.frequency,
                                     phase=d.phase, offset=d.offset))
        out.append(Disturbance(name=d.name, target=d.target, index=index, source=source))
    return tuple(out)


def _gust(model: GustModel | None, plant: Plant) -> Gust | None:
    if model is None or not model.enabled:
        return None
    if plant.airdata is None:
        raise InputError.single(
            "gusts need an aircraft plant (thesis_longitudinal, f16_longitudinal, "
            "f16_nonlinear) or a "
            "matrix plant with 'airdata' naming its airspeed, flight-path and pitch states",
            ("gust",))
    airspeed = model.airspeed if model.airspeed is not None else plant.airdata.trim_airspeed
    try:
        params = dryden.dryden_parameters(
            altitude=model.altitude, airspeed=airspeed, intensity=model.intensity,
            w20=model.w20, sigma_u=model.sigma_u, sigma_w=model.sigma_w,
            length_u=model.length_u, length_w=model.length_w, spec=model.spec)
    except InputError as exc:
        for p in exc.problems:
            p.path = ("gust", *p.path)
        raise
    return Gust(parameters=params, injection=model.injection)


class _Problems:
    """Collects the problems of independent checks, so that a file's errors are
    reported together."""

    def __init__(self) -> None:
        self.items: list[Problem] = []

    def attempt(self, fn: Any, *args: Any, default: Any = None) -> Any:
        try:
            return fn(*args)
        except InputError as exc:
            self.items.extend(exc.problems)
            return default


def _references(model: Scenario, plant: Plant, problems: _Problems) -> list[Signal]:
    refs = [Signal("zero")] * plant.n
    for state, sig in model.references.items():
        i = problems.attempt(_state, plant, state, ("references", state))
        if i is None:
            continue
        refs[i] = to_signal(sig)
        if refs[i].kind == "step" and refs[i].time > model.simulation.t_final:
            problems.items.append(Problem(f"step time {refs[i].time} s is after the end of "
                                          "the run", ("references", state, "time")))
    return refs


def _initial_state(model: Scenario, plant: Plant, problems: _Problems) -> np.ndarray:
    x0 = np.zeros(plant.n)
    if isinstance(model.initial_state, list):
        if len(model.initial_state) != plant.n:
            problems.items.append(Problem(
                f"initial_state as a list needs {plant.n} values (one per state), got "
                f"{len(model.initial_state)}", ("initial_state",)))
        else:
            x0[:] = model.initial_state
    else:
        for state, value in model.initial_state.items():
            i = problems.attempt(_state, plant, state, ("initial_state", state))
            if i is not None:
                x0[i] = value
    if np.max(np.abs(x0), initial=0.0) > model.simulation.divergence_threshold:
        problems.items.append(Problem("initial_state exceeds simulation.divergence_threshold",
                                      ("initial_state",)))
    return x0


def to_spec(model: Scenario, *, name: str, base_dir: Path) -> ScenarioSpec:
    """Resolve names, build the plant and check everything that needs it (every
    independent problem is collected before raising)."""
    nonlinear = None
    if isinstance(model.plant, F16Nonlinear):
        plant, nonlinear = _f16_nonlinear(model.plant)
    else:
        plant = _plant(model.plant, base_dir)
    problems = _Problems()
    design, tracked = problems.attempt(_design, model.design, plant, default=(None, ()))
    if design is not None:
        problems.attempt(check_design, plant, design)
    sim = model.simulation
    refs = _references(model, plant, problems)
    x0 = _initial_state(model, plant, problems)
    if nonlinear is not None:
        from ..nonlinear import initial_exit

        outside = initial_exit(nonlinear, plant, x0)
        if outside is not None:
            problems.items.append(Problem(
                f"the initial state is outside the F-16 tables' data range: "
                f"{outside.variable} = {outside.value:.6g} {outside.unit} is beyond "
                f"{outside.bound:g} {outside.unit}".replace("  ", " ").rstrip(),
                ("initial_state",)))
    actuators = problems.attempt(_actuators, model.actuators, plant, sim.t_final,
                                 model.input_delay)
    sensor_delays = problems.attempt(_sensor_delays, model, plant, default=())
    disturbances = problems.attempt(_disturbances, model.disturbances, plant, sim.dt,
                                    sim.t_final, default=())
    settings = _settings(model, plant, problems)
    h = settings.internal_step
    for i, d in enumerate(disturbances):
        if isinstance(d.source, WhiteNoise):
            ratio = d.source.sample_time / h
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                problems.items.append(Problem(
                    f"sample_time {d.source.sample_time} s must be a whole multiple of the "
                    f"internal step {h:g} s", ("disturbances", i, "sample_time")))
    controllers = problems.attempt(_controllers, model.controllers, plant, actuators,
                                   sim.t_final)
    metrics = problems.attempt(_metric_settings, model.metrics, sim.t_final)
    for i, c in enumerate(model.controllers):
        if c.sample_time is not None:
            ratio = c.sample_time / h
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                problems.items.append(Problem(
                    f"sample_time {c.sample_time} s must be a whole multiple of the internal "
                    f"step {h:g} s (set simulation.max_step to it or a divisor of it)",
                    ("controllers", i, "sample_time")))
    gust = problems.attempt(_gust, model.gust, plant)
    if problems.items:
        raise InputError(problems.items)
    return ScenarioSpec(
        name=name, plant=plant, design=design, controllers=controllers,
        references=tuple(refs), x0=frozen_array(x0), actuators=actuators,
        simulation=settings, metrics=metrics, disturbances=disturbances,
        gust=gust, seed=model.seed, tracked=tracked, sensor_delays=sensor_delays,
        nonlinear=nonlinear)
