"""The scenario file format: pydantic models, and their translation into the frozen
numeric :class:`~smcsq.simulation.scenario.ScenarioSpec`.

Every model forbids unknown keys and is frozen. Checks that need the plant (matrix
shapes, state names, Q and R properties, stabilisability) happen in
:func:`to_spec`, which raises :class:`~smcsq.base.errors.InputError` with the field path.
"""

from __future__ import annotations

import dataclasses
import math
from difflib import get_close_matches
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictInt,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ...base.errors import FieldPath, InputError, Problem
from ...base.spec import (
    MAX_STEP_DIVISOR,
    Actuator,
    AntiWindup,
    ChainParameters,
    ControllerSpec,
    Design,
    Detection,
    Distribution,
    Disturbance,
    EstimatorSpec,
    Measurement,
    MetricSettings,
    Reaching,
    Reconfigure,
    Signal,
    SimulationSettings,
    Sinusoid,
    UncertainParameter,
    Uncertainty,
    WhiteNoise,
    frozen_array,
    whole_steps,
)
from ...base.thresholds import exceeds, reaches, whole_ratio
from ...control.laws import LAWS, check_design
from ...control.reconfigure import failure_onset
from ...models import dryden, plants
from ...models.plants import Plant
from ...simulation.scenario import Gust, NonlinearPlant, ScenarioSpec

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$"


def _not_bool(value: Any) -> Any:
    """YAML's true/false are not numbers (pydantic would read them as 1 and 0)."""
    if isinstance(value, bool):
        raise PydanticCustomError("bool_number", "expected a number, got {v}",
                                  {"v": str(value).lower()})
    return value


def _int_not_bool(value: Any) -> Any:
    """YAML's true/false are not integers either (pydantic's lax mode reads them as 1 and
    0: ``seed: true`` was seed 1)."""
    if isinstance(value, bool):
        raise PydanticCustomError("bool_integer", "expected an integer, got {v}",
                                  {"v": str(value).lower()})
    return value


def _only_bool(value: Any) -> Any:
    """A flag is true or false (pydantic's lax mode reads 1, 0, "yes" and "off" too)."""
    if not isinstance(value, bool):
        raise PydanticCustomError("not_bool", "expected true or false, got {v}",
                                  {"v": repr(value)})
    return value


Number = Annotated[float, BeforeValidator(_not_bool)]
Integer = Annotated[int, BeforeValidator(_int_not_bool)]
Flag = Annotated[bool, BeforeValidator(_only_bool)]
Finite = Annotated[Number, Field(allow_inf_nan=False)]
Positive = Annotated[Number, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[Number, Field(ge=0, allow_inf_nan=False)]

#: The largest magnitude of a value that enters the loop (a reference, a disturbance, an
#: initial state, a switching gain): the plant's own rule (``plants.MAX_ENTRY``). Beyond
#: it the loop's matrix functions lose the signal (a sine of amplitude 1e100 came out with
#: a relative error of 1, one of 1e200 as NaN) long before anything overflows.
MAX_SIGNAL = plants.MAX_ENTRY
#: The narrowest boundary layer: a narrower one is the sign function, numerically
#: (``s / 1e-310`` overflows).
MIN_BOUNDARY_LAYER = 1e-12


def _signal_bound(value: float) -> float:
    if abs(value) > MAX_SIGNAL:
        raise PydanticCustomError(
            "signal_too_large", "{v} is beyond {m} in magnitude, the limit on a value "
            "that enters the loop (as on the plant's entries): the numerics do not resolve "
            "such a signal; state it in larger units", {"v": repr(value),
                                                        "m": f"{MAX_SIGNAL:g}"})
    return value


def _layer_bound(value: float) -> float:
    if value < MIN_BOUNDARY_LAYER:
        raise PydanticCustomError(
            "layer_too_narrow", "{v} is narrower than {m}, the narrowest boundary layer "
            "the numerics resolve (s / width overflows); such a layer is the sign "
            "function: use function: sign", {"v": repr(value),
                                             "m": f"{MIN_BOUNDARY_LAYER:g}"})
    return value


LoopValue = Annotated[Finite, AfterValidator(_signal_bound)]
PositiveLoopValue = Annotated[Positive, AfterValidator(_signal_bound)]
NonNegativeLoopValue = Annotated[NonNegative, AfterValidator(_signal_bound)]


class Strict(BaseModel):
    """Base: unknown keys rejected (the error lists the valid ones), values frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


# --- Plants ---------------------------------------------------------------------------

class MassSpringDamper(Strict):
    """The N-cart chain of thesis section 4.1 (springs and dampers between carts)."""

    model: Literal["mass_spring_damper"] = Field(description="plant type")
    carts: Annotated[Integer, Field(ge=2, le=200)] = Field(4, description="number of carts N")
    actuated_carts: list[Integer] = Field(default_factory=lambda: [1, 4],
                                      description="1-based carts carrying a force input, in "
                                                  "input order (inputs u1, u2, ...)")
    mass: Positive | list[Positive] = Field(1.0, description="cart mass, kg: one value or N")
    stiffness: NonNegative | list[NonNegative] = Field(
        36.0, description="spring constant of each link between neighbours, N/m: one value "
                          "or N-1")
    damping: NonNegative | list[NonNegative] = Field(
        0.6, description="damper constant of each link, N s/m: one value or N-1")


class Aircraft(Strict):
    """Longitudinal jet aircraft (the thesis prints no A: the Stevens & Lewis F-16's
    linearisation stands in for it; see the documentation's Models page)."""

    model: Literal["thesis_longitudinal", "f16_longitudinal"] = Field(
        description="thesis_longitudinal (thesis B, eq. 133) or f16_longitudinal (the "
                    "F-16's own B); states V_t, gamma_fp, q, theta; inputs elevator, throttle")


class AirDataNames(Strict):
    """The states a gust acts through, by name."""

    airspeed: str = Field(description="true airspeed state (ft/s)")
    flight_path: str = Field(description="flight-path angle state (rad)")
    pitch: str = Field(description="pitch angle state (rad)")


class InlinePlant(Strict):
    """A plant given by its matrices: ``xdot = A x + B u``."""

    model: Literal["matrix"] = Field(description="plant type")
    A: list[list[Finite]] = Field(description="state matrix, n x n (list of rows)")
    B: list[list[Finite]] = Field(description="input matrix, n x m with m <= n (m < n: "
                                              "non-square) and full column rank (list "
                                              "of rows)")
    C: list[list[Finite]] | None = Field(None, description="output matrix, p x n (recorded "
                                                           "only: the laws use the state)")
    state_names: list[str] | None = Field(None, description="n names (default x1, x2, ...)")
    state_units: list[str] | None = Field(None, description="n units, e.g. m, rad/s")
    input_names: list[str] | None = Field(None, description="m names (default u1, u2, ...)")
    input_units: list[str] | None = Field(None, description="m units, e.g. N, rad")
    airdata: AirDataNames | None = Field(None, description="states a gust acts through "
                                                           "(needed for 'gust')")
    trim_airspeed: Positive | None = Field(None, description="ft/s, with airdata")


# Arrays smcsq reads from a plant file; any other array is reported, not ignored.
PLANT_FILE_ARRAYS = plants.PLANT_FILE_ARRAYS


class FilePlant(Strict):
    """A plant read from ``.npz`` or ``.mat``: arrays ``A``, ``B`` and optionally ``C``,
    ``D`` (must be zero), ``state_names``, ``input_names``, ``state_units``,
    ``input_units``; names given here win over the file's."""

    model: Literal["file"] = Field(description="plant type")
    path: str = Field(description=".npz or .mat file, relative to the scenario file; arrays "
                                  + ", ".join(PLANT_FILE_ARRAYS))
    state_names: list[str] | None = Field(None, description="n names (overrides the file's)")
    state_units: list[str] | None = Field(None, description="n units (overrides the file's)")
    input_names: list[str] | None = Field(None, description="m names (overrides the file's)")
    input_units: list[str] | None = Field(None, description="m units (overrides the file's)")


class F16Nonlinear(Strict):
    """The nonlinear Stevens & Lewis F-16 (longitudinal) flown about a trim; the laws are
    designed on its linearisation there (smcsq.simulation.nonlinear). Defaults: the book's Example
    3.8-1 (502 ft/s, sea level, level flight, xcg 0.30)."""

    model: Literal["f16_nonlinear"] = Field(description="plant type")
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
    axes: Literal["longitudinal", "all"] = Field(
        "longitudinal", description="longitudinal: the longitudinal model (states V_t, "
        "gamma_fp, q, theta; inputs elevator, throttle); all: the six-degree-of-freedom "
        "aircraft (states V_t, gamma_fp = theta - alpha, q, theta, beta, phi, p, r; inputs "
        "elevator, throttle, aileron, rudder)")
    turn_rate: Finite = Field(0.0, description="with axes: all, trim in a steady "
                                               "coordinated turn at this rate, rad/s "
                                               "(positive to the right); 0: wings level")
    bank: Finite | None = Field(None, description="with axes: all, instead of turn_rate: "
                                                  "the coordinated turn's bank angle, deg")


class F16Lateral(Strict):
    """The lateral-directional block of the six-degree-of-freedom Stevens & Lewis F-16
    linearised at a trim (wings level, or a steady coordinated turn): states beta, phi
    [rad], p, r [rad/s]; inputs aileron, rudder [rad] (deviations from the trim). Defaults:
    the book's Example 3.8-1 (502 ft/s, sea level, level flight, xcg 0.30)."""

    model: Literal["f16_lateral"] = Field(description="plant type")
    V_t: Positive = Field(502.0, description="trim true airspeed, ft/s")
    altitude: Finite = Field(0.0, description="trim altitude, ft (the tables: 0 to 50 000)")
    gamma: Finite = Field(0.0, description="trim flight-path angle, deg")
    xcg: Finite = Field(0.30, description="centre of gravity, fraction of the mean "
                                          "aerodynamic chord (0.20 to 0.50)")
    turn_rate: Finite = Field(0.0, description="trim in a steady coordinated turn at this "
                                               "rate, rad/s (positive to the right); 0: "
                                               "wings level")
    bank: Finite | None = Field(None, description="instead of turn_rate: the coordinated "
                                                  "turn's bank angle, deg")


PlantModel = Annotated[MassSpringDamper | Aircraft | InlinePlant | FilePlant | F16Nonlinear
                       | F16Lateral, Field(discriminator="model")]


# --- Design ---------------------------------------------------------------------------

class TrackWeight(Strict):
    """``Q`` shortcut: identity (times ``base``) with ``weight`` on the tracked state(s)."""

    track: str | list[str] = Field(description="state name(s) to track")
    weight: Positive = Field(1e9, description="diagonal weight of the tracked state(s)")
    base: NonNegative = Field(1.0, description="weight of every other state")


Matrix = list[list[Finite]]


MAX_GAMMA = 1e9


class DesignModel(Strict):
    """LQR weights and the sliding-surface constant (thesis eq. 55, 74)."""

    Q: TrackWeight | Matrix | list[Finite] = Field(
        description="state weight: full n x n matrix, diagonal list of n, or "
                    "{track: <state>, weight: 1e9}")
    R: Matrix | list[Finite] | Finite = Field(
        description="input weight: full m x m matrix, diagonal list of m, or a scalar "
                    "(times I)")
    gamma: Finite = Field(description="sliding-surface constant, > 0 "
                                      "(s = xt + gamma int xt)")

    @field_validator("gamma")
    @classmethod
    def _gamma(cls, v: float) -> float:
        if v <= 0:
            raise PydanticCustomError("gamma", "gamma must be > 0, got {v}", {"v": v})
        if v > MAX_GAMMA:
            raise PydanticCustomError(
                "gamma", "gamma {v} is above " + f"{MAX_GAMMA:g}" + ": the surface constant "
                "is a rate (1/s), and T = (B^T B) K (A + gamma I)^-1 underflows beyond it",
                {"v": v})
        return v


# --- Controllers ----------------------------------------------------------------------

class ReachingModel(Strict):
    """Switching term ``-G eta phi(s / boundary_layer)``."""

    function: Literal["sign", "sat", "tanh"] = Field(
        description="phi: sign (discontinuous, held over each internal step), sat "
                    "(boundary layer) or tanh")
    eta: NonNegativeLoopValue = Field(description="switching gain, in the units of s per "
                                               "second")
    boundary_layer: Annotated[Positive, AfterValidator(_layer_bound)] | None = Field(
        None, description="width of the sat/tanh layer (required for those, not used by "
                          "sign)")

    @model_validator(mode="after")
    def _layer(self) -> ReachingModel:
        if self.function != "sign" and self.boundary_layer is None:
            raise PydanticCustomError(
                "missing_layer", "the {f} reaching law needs boundary_layer > 0",
                {"f": self.function})
        if self.function == "sign" and self.boundary_layer is not None:
            raise PydanticCustomError(
                "unused_layer", "boundary_layer does not apply to the sign reaching law "
                "(use function: sat or tanh for a boundary layer)")
        return self


class OutputFilter(Strict):
    """First-order low-pass filter on the commanded input."""

    cutoff_hz: Positive = Field(description="cut-off frequency, Hz")


class DetectModel(Strict):
    """Failure detection and isolation from the controller's own signals (issue 26): a
    bank of Kalman filters, one per candidate input lost, and a CUSUM test on their
    likelihoods, the threshold set from the false-alarm rate (the Estimation page)."""

    false_alarm_rate: Positive = Field(
        description="false alarms per hour of flight without a failure that the threshold "
                    "allows (h = ln(candidates / (rate sample_time)))")
    sample_time: Positive = Field(0.01, description="the detector's period, s")
    inputs: Annotated[list[str], Field(min_length=1)] | None = Field(
        None, description="the inputs that may fail (default: every input)")
    drive: Literal["command", "surfaces"] = Field(
        "command", description="what drives the filters: the controller's command, or "
        "the surfaces' positions as their servos' position sensors read them (then the "
        "servos' lags and limits, which the design model lacks, do not look like a "
        "failure)")


class ReconfigureModel(Strict):
    """Reconfiguration after a failure (thesis section 5.2): ``detection_delay`` s after
    the first failure's onset -- or when the detector of ``detect`` raises its alarm --
    the law switches to ``design`` (new Q, R, gamma on the nominal plant) or, with
    ``auto: true``, to a redesign on the plant the controller then believes in
    (``B diag(effectiveness)``, R divided by effectiveness squared, lost inputs
    removed)."""

    detection_delay: NonNegative | None = Field(
        None, description="s after the failure's onset (the simulator tells the controller)")
    detect: DetectModel | None = Field(
        None, description="or: the controller detects the failure and isolates the input "
                          "itself")
    design: DesignModel | None = Field(None, description="the new Q, R and gamma")
    auto: Flag = Field(False, description="redesign on the believed plant")

    @model_validator(mode="after")
    def _one(self) -> ReconfigureModel:
        if (self.design is None) == (not self.auto):
            raise PydanticCustomError("reconfigure", "give either design (the new Q, R, "
                                      "gamma) or auto: true, not both and not neither")
        if (self.detection_delay is None) == (self.detect is None):
            raise PydanticCustomError("reconfigure", "give either detection_delay (a "
                                      "scheduled switch) or detect (the controller detects "
                                      "the failure), not both and not neither")
        return self


class EstimatorModel(Strict):
    """A state estimator: the law feeds back its estimate (issue 26; the Estimation
    page of the documentation)."""

    type: Literal["kalman", "luenberger"] = Field(
        description="kalman: the steady-state Kalman filter on the design plant (discrete "
                    "at a digital controller's sample time), noise from the disturbance "
                    "models and the sensors; luenberger: an observer with given poles")
    poles: Annotated[list[Finite | str], Field(min_length=1)] | None = Field(
        None, description="luenberger: the eigenvalues of A - L C, one per state, in the "
                          "s-plane (complex ones as '-2+1j', with their conjugates)")
    process_noise: NonNegative | list[NonNegative] | None = Field(
        None, description="kalman: process-noise intensity (PSD) per state, added to the "
                          "scenario's disturbance models (one value: every state)")
    measurement_noise: Positive | list[Positive] | None = Field(
        None, description="kalman: measurement-noise intensity (PSD) per measured output, "
                          "added to the sensors' noise (one value: every output)")

    @model_validator(mode="after")
    def _fields_of_type(self) -> EstimatorModel:
        if self.type == "luenberger":
            if self.poles is None:
                raise PydanticCustomError("poles", "a luenberger estimator needs poles: "
                                          "[...], one per state")
            if self.process_noise is not None or self.measurement_noise is not None:
                raise PydanticCustomError("noise", "process_noise and measurement_noise "
                                          "apply to the kalman estimator only")
        elif self.poles is not None:
            raise PydanticCustomError("poles", "poles apply to the luenberger estimator "
                                      "only (the Kalman filter's follow from the noise)")
        return self


class AntiWindupModel(Strict):
    """Anti-windup of the error integral ``xi' = W e`` while the surfaces fall short of
    the command (a bare rule name is short for ``{rule: <name>}``; the rule is stated in
    smcsq.simulation.blocks.antiwindup and docs/realistic.md)."""

    rule: Literal["none", "conditional", "back_calculation"] = Field(
        description="none (the integral runs on, as in the thesis), conditional (it "
                    "stops while an input falls short) or back_calculation (it is driven "
                    "back by gain times the shortfall)")
    gain: Positive | None = Field(
        None, description="back_calculation only, 1/s (default 1): inside the boundary "
                          "layer the command approaches the delivered input at this rate "
                          "(tracking time constant 1/gain)")

    @model_validator(mode="before")
    @classmethod
    def _from_rule(cls, data: Any) -> Any:
        return {"rule": data} if isinstance(data, str) else data

    @model_validator(mode="after")
    def _gain(self) -> AntiWindupModel:
        if self.gain is not None and self.rule != "back_calculation":
            raise PydanticCustomError(
                "unused_gain", "gain applies to the back_calculation rule only (the {r} "
                "rule has none)", {"r": self.rule})
        return self

    def to_spec(self) -> AntiWindup | None:
        """``None`` for ``none``: the loop is built exactly as without the field."""
        if self.rule == "none":
            return None
        return AntiWindup(self.rule, 1.0 if self.gain is None else float(self.gain))


class ControllerModel(Strict):
    """One controller to compare (a bare law name is short for ``{law: <name>}``)."""

    law: Literal["pseudo_inverse", "squaring", "squaring_exact", "lqr"] = Field(
        description="pseudo_inverse (eq. 115), squaring (thesis law, eq. 76), "
                    "squaring_exact (eq. 68) or lqr (plain tracker)")
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.+-]+$", max_length=120,
                             description="label in tables and plots (default: the law, "
                                         "with _<reaching>, _filtered, _digital)")
    reaching: ReachingModel | None = Field(None, description="switching term added to the "
                                                             "equivalent control")
    output_filter: OutputFilter | None = Field(None, description="low-pass filter on the "
                                                                 "command")
    sample_time: Positive | None = Field(
        None, description="digital controller: evaluate the law every sample_time s and "
                          "hold it (zero-order hold); default continuous")
    design: DesignModel | None = Field(
        None, description="this controller's own Q, R and gamma (default: the scenario's "
                          "design)")
    reconfigure: ReconfigureModel | None = Field(
        None, description="switch to a new design once an actuator failure is detected")
    antiwindup: AntiWindupModel | None = Field(
        None, description="anti-windup of the error integral: none (default), "
                          "conditional or {rule: back_calculation, gain: 1}")
    estimator: EstimatorModel | None = Field(
        None, description="feed back a state estimate (kalman or luenberger) instead of "
                          "the measurement; needed when the sensors measure fewer than "
                          "every state")

    @model_validator(mode="before")
    @classmethod
    def _from_name(cls, data: Any) -> Any:
        return {"law": data} if isinstance(data, str) else data


# --- References -----------------------------------------------------------------------

class Zero(Strict):
    """x_d = 0."""

    type: Literal["zero"] = Field(description="signal type")


class Constant(Strict):
    """x_d = value."""

    type: Literal["constant"] = Field(description="signal type")
    value: LoopValue = Field(0.0, description="constant value, in the state's unit")


class Harmonic(Strict):
    """``amplitude * sin(frequency t + phase) + offset`` (or cos)."""

    type: Literal["sine", "cosine"] = Field(description="signal type")
    amplitude: LoopValue = Field(1.0, description="in the state's unit")
    frequency: NonNegative = Field(1.0, description="rad/s")
    phase: Finite = Field(0.0, description="rad")
    offset: LoopValue = Field(0.0, description="in the state's unit")


class Step(Strict):
    """``initial`` before ``time``, ``value`` from ``time`` on."""

    type: Literal["step"] = Field(description="signal type")
    time: NonNegative = Field(0.0, description="s, when the step happens")
    value: LoopValue = Field(1.0, description="value after the step")
    initial: LoopValue = Field(0.0, description="value before the step")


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
    """A change of effectiveness at ``onset`` (0 for a lost surface)."""

    scale: NonNegative = Field(description="effectiveness from onset on (1 nominal, 0 lost)")
    onset: NonNegative = Field(0.0, description="s; 1 before, scale from onset on")


class Stuck(Strict):
    """A surface stuck from ``onset``."""

    onset: NonNegative = Field(description="s")
    position: Finite | None = Field(None, description="stuck value; omitted: hold position")


class ActuatorModel(Strict):
    """What lies between the controller's command and the plant, for one input."""

    effectiveness: Effectiveness | NonNegative = Field(
        1.0, description="scale of the applied input (0.5: half as effective), or "
                         "{scale:, onset:}")
    stuck: Stuck | None = Field(None, description="stuck surface from an onset time")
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

# The fields each disturbance type reads (the others do not apply to it).
DISTURBANCE_FIELDS: dict[str, tuple[str, ...]] = {
    "sine": ("amplitude", "frequency", "phase", "offset"),
    "cosine": ("amplitude", "frequency", "phase", "offset"),
    "constant": ("value",),
    "step": ("time", "value"),
    "white_noise": ("intensity", "sample_time"),
}
_DISTURBANCE_COMMON = ("name", "target", "channel", "type")


class DisturbanceModel(Strict):
    """Matched (``input``), unmatched (``state``) or sensor disturbance."""

    name: str = Field(pattern=r"^[A-Za-z0-9_]+$", description="column name in timeseries.csv")
    target: Literal["input", "state", "sensor"] = Field(
        description="input: added to an input (matched); state: added to a state's "
                    "derivative; sensor: added to what the controller measures")
    channel: str = Field(description="input name (target input) or state name")
    type: Literal["sine", "cosine", "constant", "step", "white_noise"] = Field(
        description="signal type; each reads its own fields")
    amplitude: LoopValue = Field(1.0, description="sine/cosine amplitude")
    frequency: NonNegative = Field(1.0, description="sine/cosine frequency, rad/s")
    phase: Finite = Field(0.0, description="sine/cosine phase, rad")
    offset: LoopValue = Field(0.0, description="sine/cosine offset")
    value: LoopValue = Field(0.0, description="constant value, or step value after time")
    time: NonNegative = Field(0.0, description="step time, s")
    intensity: PositiveLoopValue | None = Field(None, description="white noise PSD (units^2 s)")
    sample_time: Positive | None = Field(None, description="white noise hold, s")

    @model_validator(mode="after")
    def _fields_of_type(self) -> DisturbanceModel:
        wrong = sorted(set(self.model_fields_set) - set(_DISTURBANCE_COMMON)
                       - set(DISTURBANCE_FIELDS[self.type]))
        if wrong:
            raise PydanticCustomError(
                "field_of_other_type", "{wrong} {verb} not apply to a {t} disturbance; it "
                "reads {valid}", {"wrong": ", ".join(wrong), "t": self.type,
                                  "verb": "does" if len(wrong) == 1 else "do",
                                  "valid": ", ".join(DISTURBANCE_FIELDS[self.type])})
        return self


class GustModel(Strict):
    """Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797)."""

    enabled: Flag = Field(True, description="false: no gust (keeps the settings)")
    altitude: Finite = Field(description="ft")
    airspeed: Finite | None = Field(None, description="ft/s; default the plant's trim")
    intensity: str | None = Field(None, description="light, moderate or severe")
    w20: Annotated[Finite, Field(ge=0, le=1e3)] | None = Field(
        None, description="wind speed at 20 ft, knots (at most 1000)")
    sigma_u: Annotated[Finite, Field(ge=0, le=1e3)] | None = Field(None, description="ft/s")
    sigma_w: Annotated[Finite, Field(ge=0, le=1e3)] | None = Field(None, description="ft/s")
    length_u: Annotated[Finite, Field(ge=1.0, le=1e6)] | None = Field(None, description="ft")
    length_w: Annotated[Finite, Field(ge=1.0, le=1e6)] | None = Field(None, description="ft")
    spec: str = Field("MIL-F-8785C", description="MIL-F-8785C or MIL-HDBK-1797")
    injection: Literal["output", "plant"] = Field(
        "output", description="output (the thesis's: added to what is measured and tracked) "
                              "or plant (added to xdot)")
    lateral: bool = Field(False, description="also the lateral component v_g (MIL-F-8785C "
                                             "Dryden form, sigma_v = sigma_u, L_v = L_u); "
                                             "the six-degree-of-freedom F-16 only")


# --- Simulation, metrics, output ------------------------------------------------------

class SimulationModel(Strict):
    """Horizon and steps."""

    t_final: Positive = Field(30.0, description="s")
    dt: Positive = Field(1e-3, description="output sample step, s")
    max_step: Positive | None = Field(
        None, description="internal step bound for the fixed-step path, s")
    divergence_threshold: Positive = Field(1e6, description="|x| above this stops the run")

    @model_validator(mode="after")
    def _grid(self) -> SimulationModel:
        # A whole multiple within a relative 1e-9 (smcsq.base.thresholds.whole_ratio): 0.3 / 0.1
        # is 2.9999999999999996. The limits compare the rounded count, or (internal
        # steps, not necessarily a whole number) with the same slack.
        samples = whole_ratio(self.t_final, self.dt)
        if samples is None:
            raise PydanticCustomError(
                "grid", "t_final ({t}) must be a whole multiple of dt ({dt})",
                {"t": self.t_final, "dt": self.dt})
        if samples < 1:  # t_final 1e-310 is 0 multiples of dt 0.01 (and the metrics need
            # two output samples: t = 0 and t = dt at least)
            raise PydanticCustomError(
                "grid", "t_final ({t}) is shorter than one step dt ({dt}): a run needs at "
                "least two output samples", {"t": repr(self.t_final), "dt": repr(self.dt)})
        if samples > 5e6:
            raise PydanticCustomError("grid", "t_final/dt = {r} samples is too many (max 5e6); "
                                      "use a larger dt", {"r": f"{samples}"})
        if self.max_step is not None and exceeds(self.t_final / min(self.max_step, self.dt),
                                                 2e7):
            raise PydanticCustomError(
                "grid", "t_final/max_step = {r} internal steps is too many (max 2e7); use a "
                "larger max_step", {"r": f"{self.t_final / self.max_step:.0f}"})
        return self


Window = Annotated[list[NonNegative], Field(min_length=2, max_length=2)]


class MetricsModel(Strict):
    """Metric settings (README, Metrics)."""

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


class SensorNoiseModel(Strict):
    """Band-limited white noise on one sensor: samples sqrt(intensity / sample_time)
    N(0, 1) held for sample_time, drawn from the scenario's seed."""

    intensity: Positive = Field(description="PSD, units^2 s")
    sample_time: Positive | None = Field(None, description="hold, s (default: dt)")


class MeasuredOutputModel(Strict):
    """One sensor when ``sensors:`` is a list: then only the listed outputs are
    measured (a state, or a row of C over the states)."""

    state: str | None = Field(None, description="the state it measures")
    row: dict[str, Finite] | None = Field(
        None, description="or a linear combination: coefficient per state name (a row of C)")
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_]+$",
                             description="label (default: the state's name, or y<k>)")
    noise: SensorNoiseModel | None = Field(None, description="its noise (default: none)")
    delay: NonNegative = Field(0.0, description="transport delay of the measurement, s")

    @model_validator(mode="after")
    def _one(self) -> MeasuredOutputModel:
        if (self.state is None) == (self.row is None):
            raise PydanticCustomError("sensor", "give either state: <name> or row: {state: "
                                      "coefficient, ...}, not both and not neither")
        return self


class OutputModel(Strict):
    """What a run writes besides metrics.csv and manifest.json."""

    plots: Flag = Field(True, description="write PNG plots")
    timeseries: Flag = Field(True, description="write timeseries.csv")
    timeseries_stride: Annotated[Integer, Field(ge=1)] = Field(
        10, description="write every k-th sample to timeseries.csv")


# --- Uncertainty ----------------------------------------------------------------------

class NormalModel(Strict):
    """Normal distribution."""

    mean: Finite = Field(description="mean of the draw")
    std: NonNegative = Field(description="standard deviation of the draw (0: no spread)")


class LognormalModel(Strict):
    """Lognormal distribution: ``ln X ~ N(ln median, sigma^2)``."""

    median: Positive = Field(description="median of the draw (> 0)")
    sigma: NonNegative = Field(description="standard deviation of ln X (0: no spread)")


# StrictInt: a YAML true/false is not an index (lax int would read true as 1).
EntryModel = Annotated[list[str | StrictInt], Field(min_length=2, max_length=2)]


class UncertainParameterModel(Strict):
    """One uncertain parameter (or family) of the simulated plant.

    Exactly one distribution: ``relative: r`` (the nominal value times U(1 - r, 1 + r)),
    ``uniform: [low, high]``, ``normal: {mean, std}`` or ``lognormal: {median, sigma}``.
    ``apply`` says what a draw d does to the nominal value v: ``value`` (d, the default),
    ``add`` (v + d) or ``multiply`` (v d).
    """

    parameter: Literal["mass", "stiffness", "damping", "A", "B", "effectiveness"] = Field(
        description="mass (per cart), stiffness or damping (per link) of a "
                    "mass_spring_damper plant; an entry of A or B; an input's actuator "
                    "effectiveness")
    index: Annotated[Integer, Field(ge=1)] | list[Annotated[Integer, Field(ge=1)]] | None = Field(
        None, description="mass: 1-based cart number(s); stiffness, damping: 1-based link "
                          "number(s) (link i joins carts i and i+1); default: every one")
    entry: EntryModel | None = Field(
        None, description="A: [row state, column state]; B: [row state, column input]; "
                          "names or 0-based indices")
    entries: Annotated[list[EntryModel], Field(min_length=1)] | None = Field(
        None, description="several entries of A or B, each drawn independently (or one draw "
                          "for all with shared: true)")
    input: str | list[str] | None = Field(
        None, description="effectiveness: input name(s); default: every input")
    shared: Flag = Field(False, description="one draw for every index of this item "
                                            "(default: an independent draw each)")
    relative: NonNegative | None = Field(
        None, description="half-width r of a uniform relative change: v * U(1 - r, 1 + r)")
    uniform: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = Field(
        None, description="[low, high] of a uniform draw")
    normal: NormalModel | None = Field(None, description="a normal draw")
    lognormal: LognormalModel | None = Field(None, description="a lognormal draw")
    apply: Literal["value", "add", "multiply"] | None = Field(
        None, description="value (the draw replaces the nominal value; default), add or "
                          "multiply; relative implies multiply")

    @model_validator(mode="after")
    def _one_distribution(self) -> UncertainParameterModel:
        given = [k for k in ("relative", "uniform", "normal", "lognormal")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise PydanticCustomError(
                "distribution", "give exactly one distribution: relative, uniform, normal or "
                "lognormal (got {g})", {"g": ", ".join(given) or "none"})
        if self.uniform is not None and self.uniform[0] > self.uniform[1]:
            raise PydanticCustomError("uniform", "uniform needs [low, high] with low <= high, "
                                      "got {v}", {"v": self.uniform})
        if self.relative is not None and self.apply not in (None, "multiply"):
            raise PydanticCustomError("apply", "relative is a multiplicative change; leave "
                                      "apply out (or set it to multiply)")
        if self.entry is not None and self.entries is not None:
            raise PydanticCustomError("entry", "give entry or entries, not both")
        return self

    def distribution(self) -> Distribution:
        if self.relative is not None:
            return Distribution("uniform", 1.0 - self.relative, 1.0 + self.relative)
        if self.uniform is not None:
            return Distribution("uniform", self.uniform[0], self.uniform[1])
        if self.normal is not None:
            return Distribution("normal", self.normal.mean, self.normal.std)
        assert self.lognormal is not None
        return Distribution("lognormal", self.lognormal.median, self.lognormal.sigma)

    @property
    def mode(self) -> Literal["value", "add", "multiply"]:
        return "multiply" if self.relative is not None else (self.apply or "value")


class MonteCarloModel(Strict):
    """Monte Carlo defaults of the scenario."""

    realisations: Annotated[Integer, Field(ge=1, le=1_000_000)] = Field(
        description="realisations `smcsq run` simulates (drawn plants and disturbance "
                    "seeds spawned from `seed`); the --monte-carlo option overrides it")


class Scenario(Strict):
    """One experiment: a plant, controllers to compare, references and conditions."""

    name: str | None = Field(None, pattern=NAME_PATTERN,
                             description="results folder name (default: the file name); "
                                         "letters, digits, _ . - ; starts with a letter or "
                                         "digit")
    description: str = Field("", description="free text")
    plant: PlantModel = Field(description="the plant: mass_spring_damper, "
                                          "thesis_longitudinal, f16_longitudinal, "
                                          "f16_nonlinear, f16_lateral, matrix or file")
    controllers: Annotated[list[ControllerModel], Field(min_length=1)] = Field(
        description="controllers to compare: law names or {law:, name:, reaching:, ...}")
    design: DesignModel = Field(description="Q, R and gamma shared by the controllers")
    references: dict[str, SignalModel] = Field(
        default_factory=dict, description="desired trajectory per state name; unlisted "
                                          "states: zero")
    initial_state: dict[str, LoopValue] | list[LoopValue] = Field(
        default_factory=dict, description="by state name, or a list of n values; default "
                                          "zero")
    reference_scale: Positive = Field(
        1.0, description="the size of the experiment: every reference (amplitude, offset, "
                         "step values) and the initial state times this factor (a sweep "
                         "axis from a realistic amplitude up to the thesis's)")
    actuators: dict[str, ActuatorModel | Literal["f16_servos"]] = Field(
        default_factory=dict, description="per input name: degradation, failure, limits, "
                                          "lag, delay (the controller is not told); "
                                          "'preset: f16_servos' (the F-16 plants) sets "
                                          "the book's servos, each field overridable "
                                          "per input")
    input_delay: NonNegative = Field(0.0, description="transport delay of every input, s")
    sensors: dict[str, SensorModel] | list[MeasuredOutputModel] = Field(
        default_factory=dict, description="a mapping per state name (every state measured; "
        "a delay per state), or a list of the measured outputs (only those measured; "
        "state or row, noise, delay)")
    disturbances: list[DisturbanceModel] = Field(
        default_factory=list, description="matched, unmatched or sensor disturbances")
    gust: GustModel | None = Field(None, description="Dryden turbulence (aircraft plants)")
    simulation: SimulationModel = Field(default_factory=SimulationModel,
                                        description="horizon and steps")
    metrics: MetricsModel = Field(default_factory=MetricsModel,
                                  description="metric settings and windows")
    output: OutputModel = Field(default_factory=OutputModel,
                                description="files besides metrics.csv and manifest.json")
    seed: Annotated[Integer, Field(ge=0, lt=2**63)] = Field(
        0, description="seed of the random disturbances (gusts, white noise) and of the "
                       "plant draws of an uncertain scenario")
    design_plant: PlantModel | None = Field(
        None, description="the plant the controllers are designed on (default: plant); "
                          "same states and inputs as plant, which is the one simulated")
    uncertainty: list[UncertainParameterModel] = Field(
        default_factory=list, description="uncertain parameters of the simulated plant; "
        "the controllers are designed on the nominal plant and every Monte Carlo "
        "realisation simulates a drawn one")
    monte_carlo: MonteCarloModel | None = Field(
        None, description="run a Monte Carlo by default (see --monte-carlo)")


def applicable_dump(model: Scenario) -> dict[str, Any]:
    """The resolved scenario (every default filled in, JSON-ready) without the fields
    that do not apply to an entry's type: a disturbance keeps only what its type reads,
    a sign reaching law has no boundary layer."""
    data = model.model_dump(mode="json", by_alias=True)
    for entry in data.get("disturbances", []):
        keep = set(_DISTURBANCE_COMMON) | set(DISTURBANCE_FIELDS[entry["type"]])
        for key in [k for k in entry if k not in keep]:
            del entry[key]
    for c in data.get("controllers", []):
        reach = c.get("reaching")
        if reach and reach.get("function") == "sign":
            reach.pop("boundary_layer", None)
    return data


# --- Translation to the numeric spec ---------------------------------------------------

_TRIM_FIELDS = {"vt": "V_t", "altitude": "altitude", "gamma": "gamma", "xcg": "xcg",
                "turn_rate": "turn_rate", "bank": "bank"}


def _six_dof_trim(model: F16Nonlinear | F16Lateral, where: str = "plant") -> Any:
    """The six-degree-of-freedom trim the plant asks for (wings level or a coordinated
    turn); its problems point at the plant's fields."""
    from ...f16.model import F16Parameters
    from ...f16.turn import trim_six_dof

    if model.bank is not None and model.turn_rate != 0.0:
        raise InputError.single("give turn_rate or bank, not both", (where, "bank"))
    try:
        return trim_six_dof(model.V_t, model.altitude, math.radians(model.gamma),
                            model.turn_rate,
                            bank=None if model.bank is None else math.radians(model.bank),
                            params=F16Parameters(xcg=model.xcg))
    except InputError as exc:
        for p in exc.problems:
            p.path = (where, *(_TRIM_FIELDS.get(str(q), q) for q in p.path))
        raise


def _f16_nonlinear(model: F16Nonlinear) -> tuple[Plant, NonlinearPlant | None]:
    """The linearisation at the requested trim, and the nonlinear plant to simulate
    (``None`` with ``simulate: linearised``); trim problems point at the plant's fields."""
    return _f16_nonlinear_trim(model)[:2]  # type: ignore[return-value]


def _f16_nonlinear_trim(model: F16Nonlinear
                        ) -> tuple[Plant, NonlinearPlant | None, dict[str, float]]:
    """:func:`_f16_nonlinear` and the trim's inputs by name (book units: surfaces in
    deg), for an actuator preset."""
    from ...f16.model import F16Parameters
    from ...f16.trim import trim
    from ...simulation.nonlinear import linear_plant

    if model.engine == "lag" and model.simulate == "linearised":
        raise InputError.single("engine: lag applies to the nonlinear simulation; the "
                                "linearisation has the power lag eliminated (use engine: "
                                "static with simulate: linearised)", ("plant", "engine"))
    if model.axes == "longitudinal":
        for key in ("turn_rate", "bank"):
            if key in model.model_fields_set:
                raise InputError.single(
                    f"{key} needs the six-degree-of-freedom aircraft (axes: all); the "
                    "longitudinal model flies wings level", ("plant", key))
        try:
            point = trim(model.V_t, model.altitude, math.radians(model.gamma),
                         params=F16Parameters(xcg=model.xcg))
        except InputError as exc:
            for p in exc.problems:
                p.path = ("plant", *(_TRIM_FIELDS.get(str(q), q) for q in p.path))
            raise
        nonlinear = NonlinearPlant("f16", point, model.engine)
        plant = linear_plant(nonlinear, simulated=model.simulate == "nonlinear")
        trim_inputs = {"elevator": point.elevator_deg, "throttle": point.throttle}
    else:
        from ...simulation.nonlinear6 import linear_plant6

        point6 = _six_dof_trim(model)
        nonlinear = NonlinearPlant("f16", point6, model.engine, axes="all")
        plant = linear_plant6(nonlinear, simulated=model.simulate == "nonlinear")
        trim_inputs = {"elevator": point6.elevator_deg, "throttle": point6.throttle,
                       "aileron": point6.aileron_deg, "rudder": point6.rudder_deg}
    return plant, nonlinear if model.simulate == "nonlinear" else None, trim_inputs


def _f16_lateral(model: F16Lateral, where: str = "plant"
                 ) -> tuple[Plant, dict[str, float]]:
    from ...f16.linearise import lateral_plant

    point = _six_dof_trim(model, where)
    return lateral_plant(point), {"aileron": point.aileron_deg, "rudder": point.rudder_deg}


def _plant(model: Any, base_dir: Path) -> Plant:
    if isinstance(model, F16Nonlinear):
        return _f16_nonlinear(model)[0]
    if isinstance(model, F16Lateral):
        return _f16_lateral(model)[0]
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
    close = get_close_matches(name, plant.input_names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise InputError.single(f"unknown input {name!r}{hint}; inputs of this plant: "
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


def _detection(model: DetectModel, plant: Plant, path: FieldPath) -> Detection:
    """The detector's candidates and settings; a detector needs something that can
    fail and something left to reconfigure with."""
    if plant.m < 2:
        raise InputError.single(
            f"the plant has one input ({plant.input_names[0]}): a detector has nothing that "
            "can fail and leave the controller something to reconfigure with", path)
    names = list(plant.input_names) if model.inputs is None else model.inputs
    inputs = tuple(_input(plant, name, (*path, "inputs")) for name in names)
    if len(set(inputs)) != len(inputs):
        raise InputError.single("an input is listed twice", (*path, "inputs"))
    return Detection(false_alarm_rate=float(model.false_alarm_rate),
                     sample_time=float(model.sample_time), inputs=inputs, drive=model.drive)


def _reconfigure(model: ReconfigureModel, plant: Plant,
                 actuators: tuple[Actuator, ...] | None, t_final: float, path: FieldPath
                 ) -> Reconfigure:
    new = None if model.design is None else _own_design(model.design, plant, path)
    if model.detect is not None:
        detect = _detection(model.detect, plant, (*path, "detect"))
        if detect.sample_time > t_final:
            raise InputError.single(f"sample_time {detect.sample_time:g} s is longer than "
                                    f"the run ({t_final:g} s)",
                                    (*path, "detect", "sample_time"))
        return Reconfigure(detection_delay=0.0, design=new, auto=model.auto, detect=detect)
    assert model.detection_delay is not None
    onset = None if actuators is None else failure_onset(actuators)
    if actuators is not None and onset is None:
        raise InputError.single(
            "reconfigure needs an actuator failure in the scenario (an effectiveness other "
            "than 1 or a stuck surface under 'actuators'); there is none", path)
    # "Not before the end" within rounding: a failure at 0.7 s detected 0.2 s later
    # switches at 0.8999999999999999 s, which is the end of a 0.9 s run.
    if onset is not None and reaches(onset + model.detection_delay, t_final):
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
        antiwindup = _antiwindup(c, i)
        out.append(ControllerSpec(name=name, law=c.law, reaching=reach,
                                  filter_cutoff_hz=None if c.output_filter is None
                                  else c.output_filter.cutoff_hz, sample_time=c.sample_time,
                                  design=own, reconfigure=reconf, antiwindup=antiwindup))
    names = [c.name for c in out]
    for i, name in enumerate(names):
        if names.index(name) != i:
            raise InputError.single(f"two controllers are named {name!r}; give each a "
                                    "distinct 'name'", ("controllers", i, "name"))
    assert set(c.law for c in out) <= set(LAWS)
    return tuple(out)


def _antiwindup(c: ControllerModel, i: int) -> AntiWindup | None:
    """The controller's anti-windup; refused where there is no integral to wind up."""
    if c.antiwindup is None:
        return None
    spec = c.antiwindup.to_spec()
    if spec is None:
        return None
    path = ("controllers", i, "antiwindup")
    if c.law == "lqr":
        raise InputError.single(
            "the lqr law has no sliding variable and so no error integral to wind up; "
            "anti-windup applies to pseudo_inverse, squaring and squaring_exact (with a "
            "reaching law)", path)
    if c.reaching is None:
        raise InputError.single(
            f"the {c.law} law without a reaching law has no integral in its command (the "
            "equivalent control u_eq has no integral term; gamma int W e enters only s, "
            "which only the switching term reads): add a reaching law or drop "
            "antiwindup", path)
    if spec.rule == "back_calculation" and c.reaching.function == "sign":
        raise InputError.single(
            "back_calculation needs a boundary layer (reaching function sat or tanh): the "
            "sign law's command has no slope in s to track the delivered input with; use "
            "rule conditional", path)
    return spec


# The book's servos for the F-16 (Stevens & Lewis, section 3.8; issue 25): a first-order
# lag at 20.2 rad/s on each surface, position and rate limits in deg and deg/s (absolute
# positions: the preset turns them into deviations from the plant's trim); the throttle
# only its range 0..1.
F16_SERVO_BANDWIDTH = 20.2  # rad/s
F16_SERVOS: dict[str, tuple[float, float, float | None]] = {
    "elevator": (-25.0, 25.0, 60.0),
    "aileron": (-21.5, 21.5, 80.0),
    "rudder": (-30.0, 30.0, 120.0),
    "throttle": (0.0, 1.0, None),
}
ACTUATOR_PRESETS = ("f16_servos",)
# Limits a hair inside the data range, so that trim + limit does not round past its edge.
_INSIDE = 1.0 - 1e-12


def preset_actuators(name: str, plant: Plant, trim_inputs: dict[str, float] | None
                     ) -> dict[str, ActuatorModel]:
    """The preset's actuator per input of ``plant`` (deviations from the trim whose inputs
    are ``trim_inputs``, book units: surfaces in deg)."""
    assert name == "f16_servos"
    if trim_inputs is None:
        raise InputError.single(
            f"preset {name} fits the F-16 plants (f16_nonlinear, f16_lateral), whose "
            f"inputs are surfaces about a trim; plant {plant.name!r} is not one (give "
            "limits, rate_limit and time_constant per input instead)",
            ("actuators", "preset"))
    out = {}
    for u in plant.input_names:
        lo, hi, rate = F16_SERVOS[u]
        t = trim_inputs[u]
        if u == "throttle":
            out[u] = ActuatorModel(limits=[(lo - t) * _INSIDE, (hi - t) * _INSIDE])
        else:
            out[u] = ActuatorModel(
                limits=[math.radians(lo - t) * _INSIDE, math.radians(hi - t) * _INSIDE],
                rate_limit=math.radians(rate), time_constant=1.0 / F16_SERVO_BANDWIDTH)
    return out


def _with_preset(models: dict[str, ActuatorModel | str], plant: Plant,
                 trim_inputs: dict[str, float] | None) -> dict[str, ActuatorModel]:
    """The actuators with a ``preset`` entry expanded; the fields given per input win."""
    given = {k: v for k, v in models.items() if k != "preset"}
    for name, a in given.items():
        if isinstance(a, str):
            raise InputError.single(
                f"{a} is a preset: give it as 'preset: {a}' under 'actuators', and per "
                "input a mapping of limits, rate_limit, time_constant, ...",
                ("actuators", name))
    preset = models.get("preset")
    if preset is None:
        return given  # type: ignore[return-value]
    if not isinstance(preset, str):
        raise InputError.single(
            "'preset' names a set of actuators (one of: " + ", ".join(ACTUATOR_PRESETS)
            + "), not an input", ("actuators", "preset"))
    base = preset_actuators(preset, plant, trim_inputs)
    out = dict(base)
    for name, a in given.items():
        if name in base:
            assert isinstance(a, ActuatorModel)
            out[name] = base[name].model_copy(
                update={k: getattr(a, k) for k in a.model_fields_set})
        else:
            out[name] = a  # type: ignore[assignment]
    return out


def _actuators(models: dict[str, ActuatorModel | str], plant: Plant, t_final: float,
               input_delay: float = 0.0, trim_inputs: dict[str, float] | None = None
               ) -> tuple[Actuator, ...]:
    models = _with_preset(models, plant, trim_inputs)  # type: ignore[assignment]
    if input_delay >= t_final:
        raise InputError.single(f"input_delay {input_delay} s is not shorter than the run "
                                f"({t_final} s)", ("input_delay",))
    acts = [Actuator(delay=input_delay) for _ in range(plant.m)]
    for name, a in models.items():
        j = _input(plant, name, ("actuators", name))
        eff = a.effectiveness
        scale, onset = (eff, 0.0) if isinstance(eff, float | int) else (eff.scale, eff.onset)
        lower, upper = (-math.inf, math.inf) if a.limits is None else a.limits
        if not lower <= 0.0 <= upper:
            side = "lower" if lower > 0 else "upper"
            raise InputError.single(
                f"limits [{lower:g}, {upper:g}] leave out the trim: the {side} limit is "
                f"{'above' if lower > 0 else 'below'} 0, and the inputs are deviations from "
                "the trim, so the surface could not even hold it; valid limits have lower "
                "<= 0 <= upper", ("actuators", name, "limits"))
        for label, t in (("effectiveness", onset),
                         ("stuck", None if a.stuck is None else a.stuck.onset)):
            if t is not None and t > t_final:
                raise InputError.single(f"onset {t} s is after the end of the run "
                                        f"({t_final} s)", ("actuators", name, label))
        delay = input_delay + a.delay
        if reaches(delay, t_final):  # a sum: 0.1 + 0.2 is not 0.3 in binary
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


# What the numerics resolve (README, "Limits"): a lag much faster than the internal
# step makes the step's matrix exponential lose its digits, and a rate limit that moves
# an actuator by more than this per step is no longer resolved by the mode switching.
MIN_LAG_STEPS = 1e-6
MAX_RATE_PER_STEP = 1e3
# Memory of one controller's run: state samples and the signals read off them.
MAX_RUN_BYTES = 2 ** 30


def _resolvable(actuators: tuple[Actuator, ...], plant: Plant, h: float) -> list[Problem]:
    out = []
    for j, (name, a) in enumerate(zip(plant.input_names, actuators, strict=True)):
        column = float(np.max(np.abs(plant.B[:, j])))
        entry = a.effectiveness * column
        if not math.isfinite(entry) or exceeds(entry, plants.MAX_ENTRY):
            out.append(Problem(
                f"effectiveness {a.effectiveness:g} makes {name} move the plant as a B entry "
                f"of {a.effectiveness * column:.3g}, beyond {plants.MAX_ENTRY:g} (the limit on "
                "plant entries): the numerics do not resolve such a plant",
                ("actuators", name, "effectiveness")))
        if a.time_constant is not None and exceeds(MIN_LAG_STEPS * h, a.time_constant):
            out.append(Problem(
                f"time_constant {a.time_constant:g} s is below {MIN_LAG_STEPS:g} of the "
                f"internal step ({h:g} s): a lag that fast is not resolved (the step's "
                "exponential loses its digits); leave time_constant out for an ideal "
                "actuator", ("actuators", name, "time_constant")))
        if a.rate_limit is not None and exceeds(a.rate_limit * h, MAX_RATE_PER_STEP):
            out.append(Problem(
                f"rate_limit {a.rate_limit:g} per second moves the actuator by up to "
                f"{a.rate_limit * h:g} per internal step ({h:g} s), more than "
                f"{MAX_RATE_PER_STEP:g}: a limit that loose is not resolved; leave "
                "rate_limit out for none, or set a smaller simulation.max_step",
                ("actuators", name, "rate_limit")))
    return out


# Work of one run (README, "Limits"), in internal-step equivalents of a small linear loop:
# each controller's run costs about (1 + (2n + 16)^2 / 32000) such steps per internal
# step (the per-step overhead plus the matrix-vector work of the loop), 2.5 times that on
# the nonlinear F-16 (one model evaluation per step). 5e7 took about a quarter of an hour
# on one core of the shared machine this was measured on (200 carts with a limit, 1e5
# steps: 41 s, 2.2e6 equivalents; 4 carts, 1e5 steps: 2 s; the F-16, 2 x 2e5 steps: 18 s).
MAX_WORK = 5e7
WORK_NONLINEAR = 2.5
# Each delay ring (the input delay, an actuator's or a sensor's) adds about 1.5 of those
# steps per internal step on the stepped path, whatever its length: the 4-cart loop at dt
# 1e-4 with a limit, 2 s, medians of 5 interleaved runs on the loaded 2-core machine:
# 0.65 s without a delay, 1.5 s with a 30 ms input delay, 1.4 s with 0.3 s, 1.8 s with a
# 30 ms sensor delay (issue 31).
WORK_RING = 1.5
MAX_CONTROLLERS = 100
MAX_WINDOWS = 100


def run_work(n: int, steps: int, controllers: int, nonlinear: bool, rings: int = 0) -> float:
    """Work estimate of a run (see :data:`MAX_WORK`); ``rings``: its delay rings
    (:data:`WORK_RING`)."""
    per_step = 1.0 + (2 * n + 16) ** 2 / 32000.0 + WORK_RING * rings
    return controllers * steps * per_step * (WORK_NONLINEAR if nonlinear else 1.0)


def _counts(model: Scenario) -> None:
    """Refuse more controllers or metric windows than the limits before any design."""
    problems = []
    count = len(model.controllers)
    if count > MAX_CONTROLLERS:
        problems.append(Problem(
            f"{count} controllers is more than the limit of {MAX_CONTROLLERS} per scenario "
            "(each is designed and simulated); use a sweep over the controllers' settings",
            ("controllers",)))
    windows = len(model.metrics.windows) + len(model.metrics.metric_windows)
    if windows > MAX_WINDOWS:
        problems.append(Problem(
            f"{windows} metric windows (windows and metric_windows together) is more than "
            f"the limit of {MAX_WINDOWS}", ("metrics",)))
    if problems:
        raise InputError(problems)


def _delay_problems(model: Scenario) -> list[Problem]:
    """Each delay not shorter than the run, at its own field (so that a ``--set`` is
    named): checked before the memory and work estimates."""
    t_final = model.simulation.t_final
    out = []
    if model.input_delay >= t_final:
        out.append(Problem(f"input_delay {model.input_delay!r} s is not shorter than the run "
                           f"({t_final!r} s)", ("input_delay",)))
    for name, a in model.actuators.items():
        if not isinstance(a, ActuatorModel):  # a preset's name (its servos have no delay)
            continue
        delay = model.input_delay + a.delay
        if a.delay > 0 and reaches(delay, t_final):
            out.append(Problem(f"the delay of {name} ({delay!r} s, with input_delay) is not "
                               f"shorter than the run ({t_final!r} s)",
                               ("actuators", name, "delay")))
    for delay, where in _sensor_delay_items(model):  # either form of sensors:
        if delay >= t_final:
            out.append(Problem(f"delay {delay!r} s is not shorter than the run "
                               f"({t_final!r} s)", where))
    return out


def _work(model: Scenario, plant: Plant, settings: SimulationSettings) -> list[Problem]:
    """Refuse a run whose memory estimate exceeds :data:`MAX_RUN_BYTES` or whose work
    estimate exceeds :data:`MAX_WORK`, before anything is computed."""
    sim = model.simulation
    out: list[Problem] = []
    samples = round(sim.t_final / sim.dt) + 1
    try:
        h = settings.internal_step
    except ValueError:  # no common internal step: reported by _settings
        h = sim.dt
    steps = round(sim.t_final / h)
    # z holds the plant, the error integral, exosystem and held states; the metrics read
    # the error, the command and the applied input off it: about (2n + 16) columns. Each
    # delayed signal keeps a ring of its last tau/h samples.
    estimate = samples * (2 * plant.n + 16) * 8 * 2
    rings = [(d, w) for d, w in ((model.input_delay, plant.m),) if d > 0]
    rings += [(model.input_delay + a.delay, 1) for a in model.actuators.values()
              if isinstance(a, ActuatorModel) and a.delay > 0]
    rings += [(d, 1) for d, _ in _sensor_delay_items(model) if d > 0]
    ring_bytes = sum(round(d / h) * w for d, w in rings) * 8
    if estimate + ring_bytes > MAX_RUN_BYTES:
        what = f"a run of {samples:,} samples of {plant.n} states"
        if ring_bytes:
            what += f" with delay rings of {ring_bytes // 8:,} samples (internal step {h:g} s)"
        out.append(Problem(
            f"{what} needs about {(estimate + ring_bytes) / 2 ** 30:.1f} GiB per controller, "
            f"above the {MAX_RUN_BYTES // 2 ** 30} GiB limit; use a larger dt or a shorter "
            "t_final" + (", or shorter delays" if ring_bytes else ""), ("simulation",)))
    count = len(model.controllers)
    nonlinear = isinstance(model.plant, F16Nonlinear) and model.plant.simulate == "nonlinear"
    work = run_work(plant.n, steps, count, nonlinear, len(rings))
    if work > MAX_WORK:
        delayed = f" with {len(rings)} delay ring{'s' if len(rings) != 1 else ''}" if rings else ""
        out.append(Problem(
            f"the run's work estimate is {work:.3g} step equivalents ({count} controller(s) x "
            f"{steps:,} internal steps of {h:g} s x {work / max(count * steps, 1):.3g} for "
            f"{plant.n} states{delayed}{' on the nonlinear F-16' if nonlinear else ''}), "
            "above the "
            f"limit of {MAX_WORK:g} (about a quarter of an hour); use a larger dt or "
            "max_step, delays that are whole multiples of dt, a shorter t_final or fewer "
            "controllers", ("simulation",)))
    return out


def _sensor_delay_items(model: Scenario) -> list[tuple[float, FieldPath]]:
    """Every sensor's delay with its field, in either form of ``sensors:``."""
    if isinstance(model.sensors, list):
        return [(sn.delay, ("sensors", i, "delay")) for i, sn in enumerate(model.sensors)]
    return [(sn.delay, ("sensors", state, "delay")) for state, sn in model.sensors.items()]


def _sensor_delays(model: Scenario, plant: Plant) -> tuple[float, ...]:
    if isinstance(model.sensors, list):
        return ()  # the measured outputs' own delays (Measurement.delays)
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
        if isinstance(a, ActuatorModel) and a.delay > 0:
            out.append((model.input_delay + a.delay, ("actuators", name, "delay")))
    out += [(d, path) for d, path in _sensor_delay_items(model) if d > 0]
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


def _window(value: list[float], t_final: float, dt: float,
            path: FieldPath) -> tuple[float, float]:
    t0, t1 = (float(v) for v in value)
    if not t0 < t1:
        raise InputError.single(f"a window is [t0, t1] with t0 < t1, got {value}", path)
    if t1 > t_final * (1 + 1e-12):
        raise InputError.single(f"window {value} ends after the run ({t_final} s)", path)
    # The metrics integrate over the output samples in the window (metrics._in_window):
    # with fewer than two there is nothing to integrate, and every row would be missing.
    tol = 1e-9 * max(1.0, abs(t1))
    samples = math.floor((t1 + tol) / dt) - math.ceil((t0 - tol) / dt) + 1
    if samples < 2:
        raise InputError.single(
            f"window {value} holds {max(samples, 0)} output sample(s) at dt = {dt:g} s; a "
            "window needs at least two (make it at least dt long)", path)
    return t0, t1


def _metric_settings(model: MetricsModel, t_final: float, dt: float) -> MetricSettings:
    from ...simulation.metrics import METRIC_NAMES, RUN_METRICS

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
        window=None if model.window is None else _window(model.window, t_final, dt,
                                                         ("metrics", "window")),
        windows=tuple((name, _window(w, t_final, dt, ("metrics", "windows", name)))
                      for name, w in model.windows.items()),
        metric_windows=tuple((metric, _window(w, t_final, dt, ("metrics", "metric_windows",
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
    six_dof = plant.airdata.sideslip is not None
    if model.lateral and not six_dof:
        raise InputError.single(
            "the lateral gust v_g acts through the sideslip: it needs the "
            "six-degree-of-freedom F-16 (f16_nonlinear with axes: all)", ("gust", "lateral"))
    if six_dof and model.injection != "plant":
        raise InputError.single(
            "on the six-degree-of-freedom F-16 the gust acts on the aircraft (injection: "
            "plant, through the air-relative airspeed and angles); output injection is "
            "offered on the longitudinal plants", ("gust", "injection"))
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
    return Gust(parameters=params, injection=model.injection, lateral=model.lateral)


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
        refs[i] = _scaled(to_signal(sig), model.reference_scale)
        if refs[i].kind == "step" and refs[i].time > model.simulation.t_final:
            problems.items.append(Problem(f"step time {refs[i].time} s is after the end of "
                                          "the run", ("references", state, "time")))
    return refs


def _scaled(sig: Signal, k: float) -> Signal:
    """``sig`` times ``k`` (its values, not its times or frequency); ``k = 1`` returns it."""
    if k == 1.0:
        return sig
    return dataclasses.replace(sig, amplitude=k * sig.amplitude, offset=k * sig.offset,
                               value=k * sig.value, initial=k * sig.initial)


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
    x0 = x0 * model.reference_scale if model.reference_scale != 1.0 else x0
    # As the integrators judge divergence (SimulationSettings.divergence_bound).
    if exceeds(float(np.max(np.abs(x0), initial=0.0)), model.simulation.divergence_threshold):
        problems.items.append(Problem("initial_state exceeds simulation.divergence_threshold",
                                      ("initial_state",)))
    return x0


def _design_plant(model: Any, plant: Plant, base_dir: Path) -> Plant:
    """The plant the laws are designed on: same states and inputs as ``plant``."""
    try:
        nominal = _plant(model, base_dir)
    except InputError as exc:
        for p in exc.problems:
            if p.path[:1] == ("plant",):
                p.path = ("design_plant", *p.path[1:])
        raise
    for label, a, b in (("states", nominal.state_names, plant.state_names),
                        ("inputs", nominal.input_names, plant.input_names)):
        if a != b:
            raise InputError.single(
                f"the design plant's {label} {list(a)} differ from the simulated plant's "
                f"{list(b)}; both plants need the same states and inputs", ("design_plant",))
    return nominal


def _entry(plant: Plant, target: str, entry: list[str | int], path: tuple[str | int, ...]
           ) -> tuple[int, int]:
    cols = plant.state_names if target == "A" else plant.input_names
    out = []
    for k, (item, names) in enumerate(zip(entry, (plant.state_names, cols), strict=True)):
        if isinstance(item, int) and not isinstance(item, bool):
            if not 0 <= item < len(names):
                raise InputError.single(f"index {item} is out of range 0..{len(names) - 1}",
                                        (*path, k))
            out.append(item)
        elif item in names:
            out.append(names.index(item))
        else:
            close = get_close_matches(str(item), names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            kind = "state" if k == 0 or target == "A" else "input"
            raise InputError.single(f"unknown {kind} {item!r}{hint}; valid: "
                                    f"{', '.join(names)}", (*path, k))
    return out[0], out[1]


# A normal (lognormal) draw is taken to stay within this many standard deviations (of
# its logarithm); beyond, the probability is below 1e-15.
DRAW_SIGMAS = 8.0


def _draw_range(dist: Distribution) -> tuple[float, float]:
    """The values a draw stays within with overwhelming probability: a uniform's bounds,
    a normal's mean +- 8 std, a lognormal's median * exp(+-8 sigma) (0 and inf where
    that underflows or overflows, as the draw itself would)."""
    if dist.kind == "uniform":
        return dist.a, dist.b
    if dist.kind == "normal":
        return dist.a - DRAW_SIGMAS * dist.b, dist.a + DRAW_SIGMAS * dist.b

    def scaled(k: float) -> float:
        # exp underflows to 0 by itself (below about -745.13); above log(max float),
        # about 709.78, it raises, where numpy's draw would give inf
        try:
            return math.exp(math.log(dist.a) + k * DRAW_SIGMAS * dist.b)
        except OverflowError:
            return math.inf

    return scaled(-1.0), scaled(1.0)


def _applied_range(dist: Distribution, mode: str, nominal: np.ndarray) -> tuple[float, float]:
    """The range of ``apply`` of a draw in :func:`_draw_range` to the ``nominal`` values."""
    lo, hi = _draw_range(dist)
    if mode == "value":
        return lo, hi
    n_lo, n_hi = float(np.min(nominal)), float(np.max(nominal))
    if mode == "add":
        return n_lo + lo, n_hi + hi
    with np.errstate(all="ignore"):
        corners = [a * b for a in (n_lo, n_hi) for b in (lo, hi)]
    corners = [0.0 if math.isnan(c) else c for c in corners]  # 0 * inf: a zero entry
    return min(corners), max(corners)


def _lowest(dist: Distribution) -> float:
    """A value the draw stays above with overwhelming probability (normal: 8 std)."""
    return _draw_range(dist)[0]


def _range_message(dist: Distribution) -> str:
    lo, hi = _draw_range(dist)
    if dist.kind == "normal":
        how = f"mean +- {DRAW_SIGMAS:g} std"
    elif dist.kind == "lognormal":
        how = f"median * exp(+-{DRAW_SIGMAS:g} sigma)"
    else:
        how = "its bounds"
    return f"its draws span [{lo:.3g}, {hi:.3g}] ({how})"


def _chain_parameters(model: Scenario) -> ChainParameters | None:
    """The mass-spring-damper chain's physical parameters (``None`` for another plant)."""
    if not isinstance(model.plant, MassSpringDamper):
        return None
    c = model.plant
    return ChainParameters(
        carts=c.carts, actuated=tuple(c.actuated_carts),
        mass=frozen_array(np.broadcast_to(np.asarray(c.mass, float), (c.carts,))),
        stiffness=frozen_array(np.broadcast_to(np.asarray(c.stiffness, float),
                                               (c.carts - 1,))),
        damping=frozen_array(np.broadcast_to(np.asarray(c.damping, float), (c.carts - 1,))))


# The key that names what an uncertain parameter perturbs, per parameter.
_SELECTOR = {"mass": "index", "stiffness": "index", "damping": "index", "A": "entry",
             "B": "entry", "effectiveness": "input"}


def _check_selector(u: UncertainParameterModel, model: Scenario, path: FieldPath) -> str:
    """The selector key of ``u``'s parameter (``index``, ``entry`` or ``input``), after
    checking that ``u`` gives no other and that its parameter applies to the plant."""
    target = u.parameter
    extra = {"index": u.index is not None, "entry": u.entry is not None or
             u.entries is not None, "input": u.input is not None}
    allowed = _SELECTOR[target]
    if target in ("A", "B") and isinstance(model.plant, F16Nonlinear) and (
            model.plant.simulate == "nonlinear"):
        raise InputError.single(
            f"{target} uncertainty perturbs a linear plant; the f16_nonlinear plant is "
            "flown from its equations (perturb them through the trim request, or use "
            "simulate: linearised)", (*path, "parameter"))
    for key, given in extra.items():
        if given and key != allowed:
            raise InputError.single(f"{key} does not apply to parameter {target!r} (it "
                                    f"takes {allowed})", (*path, key))
    return allowed


def _chain_selection(u: UncertainParameterModel, chain: ChainParameters | None,
                     path: FieldPath) -> tuple[list[int], list[str], np.ndarray]:
    """Indices (0-based), labels and nominal values of the carts or links ``u`` draws."""
    target = u.parameter
    if chain is None:
        raise InputError.single(f"{target} uncertainty needs a mass_spring_damper "
                                "plant; for another plant perturb entries of A or B",
                                (*path, "parameter"))
    count = chain.carts if target == "mass" else chain.carts - 1
    word = "cart" if target == "mass" else "link"
    chosen = (list(range(1, count + 1)) if u.index is None else
              [u.index] if isinstance(u.index, int) else list(u.index))
    for k in chosen:
        if not 1 <= k <= count:
            raise InputError.single(f"{word} {k} is not in 1..{count}", (*path, "index"))
    indices = [k - 1 for k in chosen]
    labels = [f"{target}[{word}{k}]" for k in chosen]
    nominal = {"mass": chain.mass, "stiffness": chain.stiffness,
               "damping": chain.damping}[target][indices]
    return indices, labels, nominal


def _matrix_selection(u: UncertainParameterModel, plant: Plant, path: FieldPath
                      ) -> tuple[list[tuple[int, int]], list[str]]:
    """The (row, column) entries of A or B that ``u`` draws, and their labels."""
    target = u.parameter
    items = [u.entry] if u.entry is not None else u.entries
    if items is None:
        raise InputError.single(f"parameter {target!r} needs entry: [row, column] or "
                                "entries: [[row, column], ...]", (*path, "entry"))
    key = "entry" if u.entry is not None else "entries"
    indices = [_entry(plant, target, e, (*path, key) if u.entry is not None
                      else (*path, key, k)) for k, e in enumerate(items)]
    cols = plant.state_names if target == "A" else plant.input_names
    labels = [f"{target}[{plant.state_names[r]},{cols[c]}]" for r, c in indices]
    return indices, labels


def _check_physical(u: UncertainParameterModel, dist: Distribution, nominal: np.ndarray,
                    path: FieldPath) -> tuple[float, float]:
    """The range of the applied values of a chain parameter or an effectiveness, after
    checking that it stays physical (> 0 for a mass, >= 0 otherwise) and resolvable."""
    target = u.parameter
    bound, top = _applied_range(dist, u.mode, nominal)
    strict = target == "mass"
    if bound < 0 or (strict and bound <= 0):
        hint = ("narrow its sigma" if dist.kind == "lognormal" else
                "narrow it, or use a lognormal")
        raise InputError.single(
            f"this distribution can make {target} {'<=' if strict else '<'} 0, which is "
            f"not physical: {_range_message(dist)}, giving {target} down to "
            f"{bound:.3g}; {hint}", (*path, "parameter"))
    if not top <= plants.MAX_ENTRY:
        raise InputError.single(
            f"this distribution can make {target} {top:.3g}, beyond "
            f"{plants.MAX_ENTRY:g}: {_range_message(dist)}; the numerics do not "
            "resolve such a plant (narrow it)", (*path, "parameter"))
    return bound, top


def _check_worst_chain(target: str, indices: list[int], bound: float, top: float,
                       chain: ChainParameters, worst: dict[str, np.ndarray],
                       path: FieldPath) -> None:
    """Fold this parameter's extreme into ``worst`` (lightest masses, stiffest and most
    damped links) and check that the chain there is still a plant the numerics resolve."""
    worst[target][indices] = (np.minimum if target == "mass" else np.maximum)(
        worst[target][indices], bound if target == "mass" else top)
    try:
        with np.errstate(all="ignore"):  # the refusal below says it
            plants.mass_spring_damper(chain.carts, chain.actuated, worst["mass"],
                                      worst["stiffness"], worst["damping"])
    except InputError as exc:
        raise InputError.single(
            f"the draws can give the chain masses down to "
            f"{float(np.min(worst['mass'])):.3g} with stiffness up to "
            f"{float(np.max(worst['stiffness'], initial=0.0)):.3g} and damping up "
            f"to {float(np.max(worst['damping'], initial=0.0)):.3g}: "
            f"{exc.problems[0].message}", (*path, "parameter")) from None


def _check_matrix_range(u: UncertainParameterModel, dist: Distribution, plant: Plant,
                        indices: list[tuple[int, int]], path: FieldPath) -> None:
    """Drawn entries of A or B stay within the limit on plant entries."""
    target = u.parameter
    M = plant.A if target == "A" else plant.B
    entries = np.array([M[r, c] for r, c in indices])
    lo, hi = _applied_range(dist, u.mode, entries)
    big = max(abs(lo), abs(hi))
    if not big <= plants.MAX_ENTRY:
        raise InputError.single(
            f"this distribution can give {target} entries of magnitude {big:.3g}, "
            f"beyond {plants.MAX_ENTRY:g} (the limit on plant entries): "
            f"{_range_message(dist)}; the numerics do not resolve such a plant",
            (*path, "parameter"))


def _check_effectiveness_range(dist: Distribution, plant: Plant, indices: list[int],
                               top: float, path: FieldPath) -> None:
    """A drawn effectiveness does not make an input move the plant as a B entry beyond
    the limit on plant entries."""
    for j in indices:
        column = float(np.max(np.abs(plant.B[:, j])))
        if not column * top <= plants.MAX_ENTRY:
            raise InputError.single(
                f"this distribution can make {plant.input_names[j]}'s effectiveness "
                f"{top:.3g}, so that it moves the plant as a B entry of "
                f"{column * top:.3g}, beyond {plants.MAX_ENTRY:g}: "
                f"{_range_message(dist)}; narrow it", (*path, "parameter"))


def _uncertain_parameter(u: UncertainParameterModel, path: FieldPath, model: Scenario,
                         plant: Plant, chain: ChainParameters | None,
                         worst: dict[str, np.ndarray]) -> UncertainParameter:
    """One entry of ``uncertainty:``, checked, as the numeric spec's parameter."""
    target = u.parameter
    allowed = _check_selector(u, model, path)
    indices: list
    nominal: np.ndarray | None
    if target in ("mass", "stiffness", "damping"):
        indices, labels, nominal = _chain_selection(u, chain, path)
    elif target in ("A", "B"):
        indices, labels = _matrix_selection(u, plant, path)
        nominal = None
    else:
        names = (list(plant.input_names) if u.input is None else
                 [u.input] if isinstance(u.input, str) else list(u.input))
        indices = [_input(plant, n, (*path, "input")) for n in names]
        labels = [f"effectiveness[{n}]" for n in names]
        nominal = np.ones(len(indices))
    if len(set(map(str, indices))) != len(indices):
        raise InputError.single("an index is listed twice", (*path, allowed))
    dist = u.distribution()
    if nominal is not None:
        bound, top = _check_physical(u, dist, nominal, path)
        if chain is not None and target in ("mass", "stiffness", "damping"):
            _check_worst_chain(target, indices, bound, top, chain, worst, path)
        if target == "effectiveness":
            _check_effectiveness_range(dist, plant, indices, top, path)
    else:
        _check_matrix_range(u, dist, plant, indices, path)
    shared_labels = ("+".join(labels),) if u.shared else tuple(labels)
    return UncertainParameter(target=target, indices=tuple(indices), distribution=dist,
                              apply=u.mode, labels=shared_labels, shared=u.shared)


def _uncertainty(model: Scenario, plant: Plant) -> Uncertainty | None:
    if not model.uncertainty:
        return None
    chain = _chain_parameters(model)
    # The chain at the draws' worst corner (lightest masses, stiffest and most damped
    # links) must stay a plant the numerics resolve.
    worst = {} if chain is None else {"mass": np.array(chain.mass), "stiffness":
                                      np.array(chain.stiffness), "damping":
                                      np.array(chain.damping)}
    out = [_uncertain_parameter(u, ("uncertainty", i), model, plant, chain, worst)
           for i, u in enumerate(model.uncertainty)]
    return Uncertainty(parameters=tuple(out), chain=chain)


def _initial_state_problems(nonlinear: NonlinearPlant | None, plant: Plant, x0: np.ndarray
                            ) -> list[Problem]:
    """The F-16's initial state outside its tables' data range (nothing for a linear
    plant)."""
    if nonlinear is None:
        return []
    from ...simulation.nonlinear import initial_exit
    from ...simulation.nonlinear6 import initial_exit6

    outside = (initial_exit6 if nonlinear.axes == "all" else initial_exit)(nonlinear, plant, x0)
    if outside is None:
        return []
    return [Problem(
        f"the initial state is outside the F-16 tables' data range: "
        f"{outside.variable} = {outside.value:.6g} {outside.unit} is beyond "
        f"{outside.bound:g} {outside.unit}".replace("  ", " ").rstrip(),
        ("initial_state",))]


def _noise_sample_problems(disturbances: tuple[Disturbance, ...], t_final: float, h: float
                           ) -> list[Problem]:
    """White-noise sample times longer than the run or not whole internal steps."""
    problems = []
    for i, d in enumerate(disturbances):
        if isinstance(d.source, WhiteNoise):
            if d.source.sample_time > t_final:
                problems.append(Problem(
                    f"sample_time {d.source.sample_time:g} s is longer than the run "
                    f"({t_final:g} s): the noise would be one constant sample",
                    ("disturbances", i, "sample_time")))
            elif not whole_steps(d.source.sample_time, h):
                problems.append(Problem(
                    f"sample_time {d.source.sample_time} s must be a whole multiple of the "
                    f"internal step {h:g} s", ("disturbances", i, "sample_time")))
    return problems


def _controller_sample_problems(models: list[ControllerModel], t_final: float, h: float
                                ) -> list[Problem]:
    """Digital controllers' (and detectors') sample times longer than the run or not
    whole internal steps."""
    problems = []
    for i, c in enumerate(models):
        det = None if c.reconfigure is None else c.reconfigure.detect
        if det is not None and det.sample_time <= t_final and not whole_steps(
                det.sample_time, h):
            problems.append(Problem(
                f"sample_time {det.sample_time} s must be a whole multiple of the internal "
                f"step {h:g} s", ("controllers", i, "reconfigure", "detect", "sample_time")))
        if c.sample_time is not None:
            if c.sample_time > t_final:
                problems.append(Problem(
                    f"sample_time {c.sample_time:g} s is longer than the run "
                    f"({t_final:g} s)", ("controllers", i, "sample_time")))
            elif not whole_steps(c.sample_time, h):
                problems.append(Problem(
                    f"sample_time {c.sample_time} s must be a whole multiple of the internal "
                    f"step {h:g} s (set simulation.max_step to it or a divisor of it)",
                    ("controllers", i, "sample_time")))
    return problems


# --- Sensors and estimators (issue 26) -------------------------------------------------

def _measurement(model: Scenario, plant: Plant, dt: float, t_final: float
                 ) -> Measurement | None:
    """The measured outputs of a list of sensors (``None`` for the mapping form: every
    state measured, as before)."""
    if not isinstance(model.sensors, list):
        return None
    if not model.sensors:
        raise InputError.single("an empty list of sensors measures nothing; list the "
                                "measured outputs, or leave sensors out (every state "
                                "measured)", ("sensors",))
    problems: list[Problem] = []
    rows, names, q, ts, delays = [], [], [], [], []
    for k, sn in enumerate(model.sensors):
        path = ("sensors", k)
        row = np.zeros(plant.n)
        try:
            if sn.state is not None:
                row[_state(plant, sn.state, (*path, "state"))] = 1.0
                label = sn.state
            else:
                assert sn.row is not None
                for state, coef in sn.row.items():
                    row[_state(plant, state, (*path, "row", state))] = coef
                label = f"y{k + 1}"
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        if not np.any(row):
            problems.append(Problem("the row is zero: this sensor measures nothing",
                                    (*path, "row")))
        label = sn.name or label
        if label in names:
            problems.append(Problem(f"two sensors are named {label!r}; give each a "
                                    "distinct name", (*path, "name")))
        if sn.delay >= t_final:
            problems.append(Problem(f"delay {sn.delay} s is not shorter than the run "
                                    f"({t_final} s)", (*path, "delay")))
        rows.append(row)
        names.append(label)
        q.append(0.0 if sn.noise is None else float(sn.noise.intensity))
        sample = dt if sn.noise is None or sn.noise.sample_time is None else \
            sn.noise.sample_time
        if sample > t_final:
            problems.append(Problem(f"sample_time {sample:g} s is longer than the run "
                                    f"({t_final:g} s)", (*path, "noise", "sample_time")))
        ts.append(float(sample))
        delays.append(float(sn.delay))
    if problems:
        raise InputError(problems)
    C = np.array(rows)
    full = (C.shape[0] == plant.n and bool(np.all((C == 0) | (C == 1)))
            and bool(np.all(C.sum(axis=0) == 1)) and bool(np.all(C.sum(axis=1) == 1)))
    return Measurement(C=frozen_array(C), names=tuple(names), noise_intensity=tuple(q),
                       noise_sample_time=tuple(ts), delays=tuple(delays), full_state=full)


def _poles(values: list[float | str], path: FieldPath) -> tuple[complex, ...]:
    out = []
    for k, v in enumerate(values):
        try:
            c = complex(v.replace(" ", "")) if isinstance(v, str) else complex(v)
        except ValueError:
            raise InputError.single(f"{v!r} is not a number (complex poles as '-2+1j')",
                                    (*path, k)) from None
        if not (math.isfinite(c.real) and math.isfinite(c.imag)):
            raise InputError.single(f"pole {v!r} is not finite", (*path, k))
        out.append(c)
    for k, c in enumerate(out):
        if c.imag != 0 and sum(1 for o in out if o == c.conjugate()) != sum(
                1 for o in out if o == c):
            raise InputError.single(f"the complex pole {c} needs its conjugate "
                                    f"{c.conjugate()} too (a real observer)", (*path, k))
    return tuple(out)


def _per(value: float | list[float] | None, size: int, what: str, path: FieldPath
         ) -> tuple[float, ...]:
    if value is None:
        return ()
    if isinstance(value, list):
        if len(value) != size:
            raise InputError.single(f"{len(value)} values for {size} {what}; give one per "
                                    f"{what[:-1]} (or one value for all)", path)
        return tuple(float(v) for v in value)
    return (float(value),) * size


def _estimators(model: Scenario, spec: ScenarioSpec) -> ScenarioSpec:
    """Each controller's estimator parsed and designed once (observability, noise
    model, poles), and the check that a controller measuring fewer than every state
    has one."""
    from ...simulation.estimation import design_estimator, observability_problem
    from ...simulation.runner import disturbance_channels

    problems: list[Problem] = []
    meas = spec.measurement
    p = spec.plant.n if meas is None else meas.p
    controllers = list(spec.controllers)
    channels = None
    for i, (cm, c) in enumerate(zip(model.controllers, controllers, strict=True)):
        det = None if c.reconfigure is None else c.reconfigure.detect
        holds = [ts for ts, q in zip(meas.noise_sample_time, meas.noise_intensity,
                                     strict=True) if q > 0] if meas is not None else []
        holds += [d.source.sample_time for d in spec.disturbances
                  if d.target == "sensor" and isinstance(d.source, WhiteNoise)]
        if det is not None and holds and det.sample_time < max(holds) * (1 - 1e-9):
            problems.append(Problem(
                f"the detector's sample_time {det.sample_time:g} s is shorter than a "
                f"sensor's noise hold ({max(holds):g} s): its likelihood test needs "
                "independent samples; sample at least every noise hold",
                ("controllers", i, "reconfigure", "detect", "sample_time")))
        path = ("controllers", i, "estimator")
        em = cm.estimator
        if em is None:
            if meas is not None and not meas.full_state:
                problems.append(Problem(
                    f"controller {c.name!r} has no estimator, but the sensors measure "
                    f"{', '.join(meas.names)} only (not every state once): add "
                    "estimator: {type: kalman} (or luenberger with poles)",
                    ("controllers", i)))
            continue
        try:
            est = EstimatorSpec(
                kind=em.type,
                poles=() if em.poles is None else _poles(em.poles, (*path, "poles")),
                process_noise=_per(em.process_noise, spec.plant.n, "states",
                                   (*path, "process_noise")),
                measurement_noise=_per(em.measurement_noise, p, "outputs",
                                       (*path, "measurement_noise")))
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        c = controllers[i] = dataclasses.replace(c, estimator=est)
        seen = observability_problem(spec, ("sensors",))
        if seen is not None:
            if seen not in problems:
                problems.append(seen)
            continue
        if channels is None:
            channels = disturbance_channels(spec)
        try:
            design_estimator(dataclasses.replace(spec, controllers=tuple(controllers)), c,
                             channels, path)
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    return dataclasses.replace(spec, controllers=tuple(controllers))


def to_spec(model: Scenario, *, name: str, base_dir: Path) -> ScenarioSpec:
    """Resolve names, build the plant and check everything that needs it (every
    independent problem is collected before raising)."""
    _counts(model)
    nonlinear = None
    trim_inputs: dict[str, float] | None = None  # F-16 plants: for an actuator preset
    if isinstance(model.plant, F16Nonlinear):
        plant, nonlinear, trim_inputs = _f16_nonlinear_trim(model.plant)
    elif isinstance(model.plant, F16Lateral):
        plant, trim_inputs = _f16_lateral(model.plant)
    else:
        plant = _plant(model.plant, base_dir)
    problems = _Problems()
    settings = _settings(model, plant, problems)
    delays = _delay_problems(model)
    if delays:  # before the estimates, whose rings such a delay would make absurd
        raise InputError(problems.items + delays)
    work = _work(model, plant, settings)
    if work:  # refuse before the designs, which cost most of a big plant's validation
        raise InputError(problems.items + work)
    design_plant = None
    if model.design_plant is not None:
        design_plant = problems.attempt(_design_plant, model.design_plant, plant, base_dir)
        if design_plant is None:
            raise InputError(problems.items)
    nominal = design_plant if design_plant is not None else plant
    design, tracked = problems.attempt(_design, model.design, plant, default=(None, ()))
    if design is not None:
        problems.attempt(check_design, nominal, design)
    uncertainty = problems.attempt(_uncertainty, model, plant)
    sim = model.simulation
    refs = _references(model, plant, problems)
    x0 = _initial_state(model, plant, problems)
    problems.items.extend(_initial_state_problems(nonlinear, plant, x0))
    actuators = problems.attempt(_actuators, model.actuators, plant, sim.t_final,
                                 model.input_delay, trim_inputs)
    sensor_delays = problems.attempt(_sensor_delays, model, plant, default=())
    disturbances = problems.attempt(_disturbances, model.disturbances, plant, sim.dt,
                                    sim.t_final, default=())
    h = settings.internal_step
    problems.items.extend(_noise_sample_problems(disturbances, sim.t_final, h))
    measurement = problems.attempt(_measurement, model, plant, sim.dt, sim.t_final)
    if measurement is not None:
        problems.items.extend(
            Problem(f"sample_time {ts} s must be a whole multiple of the internal step "
                    f"{h:g} s", ("sensors", k, "noise", "sample_time"))
            for k, (ts, q) in enumerate(zip(measurement.noise_sample_time,
                                            measurement.noise_intensity, strict=True))
            if q > 0 and not whole_steps(ts, h))
    if actuators is not None:
        problems.items.extend(_resolvable(actuators, plant, h))
    controllers = problems.attempt(_controllers, model.controllers, nominal, actuators,
                                   sim.t_final)
    metrics = problems.attempt(_metric_settings, model.metrics, sim.t_final, sim.dt)
    problems.items.extend(_controller_sample_problems(model.controllers, sim.t_final, h))
    gust = problems.attempt(_gust, model.gust, plant)
    if problems.items:
        raise InputError(problems.items)
    spec = ScenarioSpec(
        name=name, plant=plant, design=design, controllers=controllers,
        references=tuple(refs), x0=frozen_array(x0), actuators=actuators,
        simulation=settings, metrics=metrics, disturbances=disturbances,
        gust=gust, seed=model.seed, tracked=tracked, sensor_delays=sensor_delays,
        design_plant=design_plant, uncertainty=uncertainty,
        realisations=None if model.monte_carlo is None else model.monte_carlo.realisations,
        nonlinear=nonlinear, measurement=measurement)
    if measurement is not None or any(
            c.estimator is not None or (c.reconfigure is not None
                                        and c.reconfigure.detect is not None)
            for c in model.controllers):
        spec = _estimators(model, spec)
    return spec
