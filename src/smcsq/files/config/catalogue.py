"""What a scenario can use (``smcsq list``): plants with their parameters, laws,
reaching functions, reference and disturbance types, actuator effects and metrics
with their units. Read off the schema and the registries, so it cannot drift from
what the validator accepts.
"""

from __future__ import annotations

from typing import Any, get_args

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from ...control.laws import LAWS
from ...models import plants
from ...simulation.metrics import METRIC_INFO
from .scenario import (
    DISTURBANCE_FIELDS,
    ActuatorModel,
    Aircraft,
    Constant,
    DisturbanceModel,
    F16Lateral,
    F16Nonlinear,
    FilePlant,
    GustModel,
    Harmonic,
    InlinePlant,
    MassSpringDamper,
    ReachingModel,
    ReconfigureModel,
    SensorModel,
    Step,
    Zero,
)

Entry = tuple[str, str]
TOPICS = ("plants", "laws", "reaching", "references", "disturbances", "actuators",
          "metrics")


def _doc(obj: Any) -> str:
    """A docstring as one line of plain text (no reST backquotes)."""
    return " ".join((getattr(obj, "__doc__", None) or "").split()).replace("``", "")


def _default(field: Any) -> str:
    if field.default_factory is not None:
        return repr(field.default_factory())
    if field.default is PydanticUndefined:
        return "required"
    return "none" if field.default is None else repr(field.default)


def _fields(model: type[BaseModel], skip: tuple[str, ...] = ("model", "type")) -> str:
    parts = []
    for name, f in model.model_fields.items():
        if name in skip:
            continue
        key = f.alias or name
        parts.append(f"{key} ({_default(f)}): {f.description or ''}".rstrip(": "))
    return "; ".join(parts)


def _plants() -> list[Entry]:
    msd = plants.mass_spring_damper()
    out = [("mass_spring_damper",
            f"{_doc(MassSpringDamper)} States cart<i>_pos [m], cart<i>_vel [m/s]; inputs "
            f"u1.. [N] (default {msd.n} states, {msd.m} inputs). Parameters: "
            + _fields(MassSpringDamper))]
    for variant in get_args(Aircraft.model_fields["model"].annotation):
        p = plants.longitudinal_aircraft(variant)
        states = ", ".join(f"{s} [{u}]" for s, u in zip(p.state_names, p.state_units,
                                                         strict=True))
        inputs = ", ".join(f"{s} [{u}]" for s, u in zip(p.input_names, p.input_units,
                                                         strict=True))
        out.append((variant, f"{p.description}. States {states}; inputs {inputs}. "
                             "No parameters."))
    out.append(("matrix", f"{_doc(InlinePlant)} Parameters: " + _fields(InlinePlant)))
    out.append(("file", f"{_doc(FilePlant)} Parameters: " + _fields(FilePlant)))
    out.append(("f16_nonlinear", f"{_doc(F16Nonlinear)} States V_t [ft/s], gamma_fp "
                "[rad], q [rad/s], theta [rad] (deviations from the trim; with axes: all "
                "also beta, phi [rad], p, r [rad/s]); inputs elevator [rad], throttle [1] "
                "(axes: all: also aileron, rudder [rad]). Parameters: "
                + _fields(F16Nonlinear)))
    out.append(("f16_lateral", f"{_doc(F16Lateral)} Parameters: " + _fields(F16Lateral)))
    return out


def _laws() -> list[Entry]:
    return [(name, _doc(law.__class__)) for name, law in LAWS.items()]


def _reaching() -> list[Entry]:
    descriptions = {
        "sign": "phi(s) = sign(s), held over each internal step (switching at 1/h); "
                "smcsq warns when h eta |W B G| exceeds the sliding band",
        "sat": "phi(s) = sat(s / boundary_layer): linear inside the layer, exact at any "
               "step",
        "tanh": "phi(s) = tanh(s / boundary_layer), held over each internal step",
    }
    out = [(f, descriptions.get(f, "")) for f in
           get_args(ReachingModel.model_fields["function"].annotation)]
    out.append(("fields", _fields(ReachingModel, skip=())))
    out.append(("output_filter", "first-order low-pass on the command: cutoff_hz"))
    out.append(("sample_time", "digital controller: law evaluated every sample_time s and "
                               "held"))
    out.append(("antiwindup", "of the error integral while the surfaces fall short: none "
                              "(default), conditional (it stops), {rule: back_calculation, "
                              "gain: 1/s} (driven back); needs a reaching law"))
    return out


def _references() -> list[Entry]:
    out = []
    for model in (Zero, Constant, Harmonic, Step):
        for kind in get_args(model.model_fields["type"].annotation):
            out.append((kind, f"{_doc(model)} " + (_fields(model) or "no parameters")))
    return out


def _disturbances() -> list[Entry]:
    targets = get_args(DisturbanceModel.model_fields["target"].annotation)
    out = [("targets", f"{', '.join(targets)}: "
                       + (DisturbanceModel.model_fields["target"].description or ""))]
    fields = DisturbanceModel.model_fields
    for kind, names in DISTURBANCE_FIELDS.items():
        out.append((kind, "; ".join(f"{n} ({_default(fields[n])}): {fields[n].description}"
                                    for n in names)))
    out.append(("gust", f"{_doc(GustModel)} Aircraft plants (or a matrix plant with "
                        "airdata). " + _fields(GustModel)))
    return out


def _actuators() -> list[Entry]:
    out = [(f"actuators.<input>.{f.alias or n}", f.description or "")
           for n, f in ActuatorModel.model_fields.items()]
    out.append(("input_delay", "transport delay of every input, s"))
    out.append(("sensors.<state>.delay", SensorModel.model_fields["delay"].description or ""))
    out.append(("controllers[].reconfigure", _doc(ReconfigureModel) + " Fields: "
                + _fields(ReconfigureModel, skip=())))
    out.append(("delay margins", "smcsq design and the manifest give, per law, the smallest "
                                 "uniform input delay that destabilises the loop"))
    return out


_UNITS = {"x": "unit of the variable", "x*s": "unit of the variable x s",
          "x/s": "unit of the variable per s", "1": "dimensionless", "s": "s"}


def _metrics() -> list[Entry]:
    out = []
    for name, info in METRIC_INFO.items():
        rows = {"state": "per state", "input": "per input", "sliding": "per s1..sk",
                "run": "total only"}[info.per]
        total = f", total: {info.total}" if info.total and info.per != "run" else ""
        out.append((name, f"[{_UNITS[info.unit]}] {rows}{total}. {info.description}"))
    out.append(("<metric>@<window>", "every windowed metric again over metrics.windows"))
    return out


_BUILDERS = {"plants": _plants, "laws": _laws, "reaching": _reaching,
             "references": _references, "disturbances": _disturbances,
             "actuators": _actuators, "metrics": _metrics}
_TITLES = {"plants": "Plants (plant.model)", "laws": "Control laws (controllers[].law)",
           "reaching": "Reaching functions (controllers[].reaching.function)",
           "references": "Reference types (references.<state>.type)",
           "disturbances": "Disturbances (disturbances[], gust)",
           "actuators": "Actuators, delays and reconfiguration",
           "metrics": "Metrics (metrics.csv: metric [unit] rows)"}


def catalogue(topics: tuple[str, ...] = TOPICS) -> list[tuple[str, list[Entry]]]:
    """``(title, [(name, description)])`` per topic."""
    return [(_TITLES[t], _BUILDERS[t]()) for t in topics]
