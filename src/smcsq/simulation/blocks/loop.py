"""The standard closed loop of one controller, wired from blocks (signal flow in
:mod:`smcsq.simulation.blocks`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...base.spec import Actuator, Array, ControllerSpec, Measurement, Signal
from ...control.estimation import EstimatorDesign
from ...control.laws import LawDesign
from ...models.plants import Plant
from ..engine import HybridSystem, Mode, Solution
from .actuation import Effectiveness, PositionLimits, RateLag, Stuck
from .antiwindup import AntiWindup
from .control import (
    Alias,
    DigitalController,
    EquivalentControl,
    HeldSwitching,
    LawSwitch,
    OutputFilter,
    SatSwitching,
    SlidingVariable,
    Sum,
)
from .core import Assembly, Block
from .delay import Delay
from .estimation import (
    DetectedLawSwitch,
    DetectorBank,
    DiscreteEstimator,
    Estimator,
    EstimatorUpdate,
    FullState,
)
from .estimation import (
    Measurement as MeasurementBlock,
)
from .plant import PlantBlock
from .sources import Channel, ExogenousInputs, Exosystem, FreeInput, Routing


@dataclass(frozen=True)
class LawStage:
    """A law acting from ``start`` (0 for the first; later ones after a
    reconfiguration), with its sliding-surface constant."""

    start: float
    law: LawDesign
    gamma: float


@dataclass
class ClosedLoop:
    """A closed loop ready to simulate, plus the maps that read signals off ``z``."""

    plant: Plant
    law: LawDesign
    controller: ControllerSpec
    assembly: Assembly
    system: HybridSystem
    z0: Array
    channels: tuple[Channel, ...]
    rows: Callable[[int, Mode], dict[str, Array]]
    stages: tuple[LawStage, ...] = ()
    warnings: list[str] = field(default_factory=list)
    # Integrates ``system`` like :func:`smcsq.simulation.engine.simulate` (None: that function);
    # a nonlinear plant brings its own (:mod:`smcsq.simulation.nonlinear`).
    integrator: Callable[..., Solution] | None = None

    @property
    def size(self) -> int:
        return self.assembly.size


def _law_blocks(stage: LawStage, controller: ControllerSpec, m: int, measure: str,
                tag: str) -> list[Block]:
    """Sliding variable, equivalent control and switching term (or digital sampling)
    of one law, writing ``s<tag>`` and ``u_law<tag>``."""
    law, reach = stage.law, controller.reaching
    if reach is not None and reach.eta == 0:
        reach = None  # no switching term: the equivalent control, bit for bit
    if reach is not None and (law.W is None or law.G is None):
        raise ValueError(f"law {law.law!r} has no sliding variable for a reaching law")
    s, u_eq, u_sw, u_law = (f"{base}{tag}" for base in ("s", "u_eq", "u_sw", "u_law"))
    blocks: list[Block] = []
    if law.W is not None:
        rate = f"xi_rate{tag}" if controller.antiwindup is not None else None
        blocks.append(SlidingVariable(law.W, stage.gamma, measure, s, stage.start, rate))
    blocks.append(EquivalentControl(law.Kx, law.Fd, law.Fdd, measure, u_eq))
    if controller.sample_time is not None:
        blocks.append(DigitalController(
            m, controller.sample_time, u_eq, None if reach is None else s, law.G,
            0.0 if reach is None else reach.eta, 1.0 if reach is None else reach.width,
            None if reach is None else reach.function, u_law))
    elif reach is None:
        blocks.append(Alias(u_eq, u_law))
    else:
        assert law.G is not None
        kind = SatSwitching if reach.function == "sat" else HeldSwitching
        extra = () if reach.function == "sat" else (reach.function,)
        blocks += [kind(law.G, reach.eta, reach.width, *extra, s=s, out=u_sw),  # type: ignore[arg-type]
                   Sum(u_eq, u_sw, u_law)]
    return blocks


def _controller_blocks(stages: tuple[LawStage, ...], controller: ControllerSpec, m: int,
                       measure: str, detector: object | None = None,
                       detector_measure: str = "", x0: Array | None = None,
                       detector_drive: str = "u_cmd") -> list[Block]:
    """Every law stage, the switch between them, and the output filter: ``u_cmd``.
    With a ``detector`` (a :class:`~smcsq.control.detection.DetectorDesign`) the
    stages after the first are the laws for each candidate input lost, and the
    detector's alarm switches to one of them."""
    blocks: list[Block] = []
    if detector is not None:
        pending = []
        for k, stage in enumerate(stages):
            law_blocks = _law_blocks(stage, controller, m, measure, f"#{k}")
            blocks += law_blocks
            if k:
                pending.append(next((b for b in law_blocks if isinstance(b, SlidingVariable)),
                                    None))
        assert x0 is not None
        blocks.append(DetectorBank(detector, detector_measure, x0, tuple(pending),
                                   command=detector_drive))
        names = ("u_law", "s") if all(st.law.W is not None for st in stages) else ("u_law",)
        blocks.append(DetectedLawSwitch(len(stages), names,
                                        detector.candidates))  # type: ignore[attr-defined]
        return blocks + _command_blocks(controller, m)
    if len(stages) == 1:
        blocks += _law_blocks(stages[0], controller, m, measure, "")
    else:
        for k, stage in enumerate(stages):
            blocks += _law_blocks(stage, controller, m, measure, f"#{k}")
        names = ("u_law", "s") if all(st.law.W is not None for st in stages) else ("u_law",)
        blocks.append(LawSwitch(tuple(st.start for st in stages), names))
    return blocks + _command_blocks(controller, m)


def _command_blocks(controller: ControllerSpec, m: int) -> list[Block]:
    """The output filter, or its absence: ``u_law`` to ``u_cmd``."""
    if controller.filter_cutoff_hz is not None:
        return [OutputFilter(m, controller.filter_cutoff_hz)]
    return [Alias("u_law", "u_cmd")]


def _actuator_blocks(actuators: tuple[Actuator, ...], zoh_delay: bool) -> list[Block]:
    """Delays, limits, rate limits and lags, stuck surfaces, effectiveness:
    ``u_cmd`` to ``u_applied``."""
    blocks: list[Block] = []
    current = "u_cmd"
    if any(a.delay > 0 for a in actuators):
        blocks.append(Delay(current, "u_delayed", tuple(a.delay for a in actuators),
                            foh=not zoh_delay))
        current = "u_delayed"
    if any(a.limited for a in actuators):
        blocks.append(PositionLimits(actuators, current))
        current = "u_pos"
    if any(a.time_constant is not None or a.rate_limit is not None for a in actuators):
        blocks.append(RateLag(actuators, current))
        current = "delta"
    if any(a.stuck_onset is not None for a in actuators):
        blocks.append(Stuck(actuators, current))
        current = "u_stuck"
    blocks.append(Effectiveness(actuators, current))
    return blocks


def _antiwindup_blocks(stages: tuple[LawStage, ...], controller: ControllerSpec,
                       actuation: list[Block], measure: str) -> list[Block]:
    """One :class:`AntiWindup` per law stage with a sliding variable, reading the
    limits and servos of ``actuation``: ``xi_rate<tag>``."""
    aw = controller.antiwindup
    if aw is None:
        return []
    limits = next((b for b in actuation if isinstance(b, PositionLimits)), None)
    rates = next((b for b in actuation if isinstance(b, RateLag)), None)
    first = limits if limits is not None else rates
    command = first.reads[0] if first is not None else "u_cmd"
    tags = [""] if len(stages) == 1 else [f"#{k}" for k in range(len(stages))]
    reach = controller.reaching
    slope = 0.0 if reach is None else reach.eta / reach.width
    return [AntiWindup(st.law.W, st.law.G, slope * st.gamma, aw, measure, command, limits,
                       rates, f"xi_rate{tag}")
            for st, tag in zip(stages, tags, strict=True)
            if st.law.W is not None and st.law.G is not None]


def _zoh_delay(controller: ControllerSpec) -> bool:
    """An input delay holds zero-order when what it delays is piecewise constant on the
    grid: a digital controller's output, not filtered."""
    return controller.sample_time is not None and controller.filter_cutoff_hz is None


def actuation(controller: ControllerSpec, actuators: tuple[Actuator, ...], m: int
              ) -> Assembly:
    """The part of :func:`build`'s loop from the law's output ``u_law`` to the plant input
    ``u_applied`` -- the command filter and the actuators, the same blocks wired the same
    way -- assembled on its own with ``u_law`` a free input (:class:`FreeInput`): its
    matrices are the chain's own coefficients (units converted where the blocks convert
    them), which the delay margin reads (:mod:`smcsq.simulation.margins`)."""
    blocks = [Exosystem((), ()), FreeInput("u_law", m), *_command_blocks(controller, m),
              *_actuator_blocks(actuators, zoh_delay=_zoh_delay(controller))]
    return Assembly(blocks)


_LEGACY_STATE_ORDER = (PlantBlock, SlidingVariable, Exosystem, ExogenousInputs,
                       (HeldSwitching, DigitalController), OutputFilter, RateLag, Stuck)


def _state_order(blocks: list[Block]) -> list[Block]:
    """States laid out as the first-round assembly did (plant, error integral,
    exosystem, held inputs, held switching terms, filter, actuators, stuck positions),
    so that results are bit-identical; later elements follow in signal order."""
    first: list[Block] = []
    for kind in _LEGACY_STATE_ORDER:
        match = next((b for b in blocks if isinstance(b, kind) and b not in first), None)
        if match is not None:
            first.append(match)
    return first + [b for b in blocks if b not in first]


def _sensing_blocks(plant: Plant, x0: Array, random: tuple[Channel, ...],
                    sensor_delays: tuple[float, ...], measurement: Measurement | None,
                    estimator: EstimatorDesign | None
                    ) -> tuple[list[Block], list[Block], str, str]:
    """What the controller sees: the sensors' rows and noise, their delays, and the
    estimator (or the full state rebuilt from a complete sensor set). The blocks, the
    discrete estimator's update blocks (they follow the controller's), the signal the law
    feeds back, and what the sensors deliver after their delays (the detector's input)."""
    blocks: list[Block] = []
    measure = "y_meas"
    if measurement is not None:
        noise_names = [c.name for c in random]
        noise = tuple((i, noise_names.index(f"{name}_noise"))
                      for i, name in enumerate(measurement.names)
                      if measurement.noise_intensity[i] > 0)
        blocks.append(MeasurementBlock(measurement.C, noise))
        measure = "y_sens"
        sensor_delays = measurement.delays
    if any(t > 0 for t in sensor_delays):
        blocks.append(Delay(measure, "y_ctrl", sensor_delays, foh=True))
        measure = "y_ctrl"
    update: list[Block] = []
    sensed = measure
    if estimator is not None:
        kind = Estimator if estimator.sample_time is None else DiscreteEstimator
        est = kind(estimator, measure, plant.n, x0)
        blocks.append(est)
        if isinstance(est, DiscreteEstimator):
            update.append(EstimatorUpdate(est))
        measure = "y_hat"
    elif measurement is not None:
        blocks.append(FullState(measurement.C, measure))
        measure = "y_full"
    return blocks, update, measure, sensed


def build(plant: Plant, law: LawDesign, controller: ControllerSpec,
          references: tuple[Signal, ...], x0: Array, actuators: tuple[Actuator, ...],
          channels: tuple[Channel, ...] = (), gamma: float = 1.0, *,
          sensor_delays: tuple[float, ...] = (),
          later_laws: tuple[LawStage, ...] = (),
          measurement: Measurement | None = None,
          estimator: EstimatorDesign | None = None,
          detector: object | None = None) -> ClosedLoop:
    """Build the closed loop of one controller (signal flow in :mod:`smcsq.simulation.blocks`).

    ``sensor_delays`` (one per state, 0: none) delay what the controller measures;
    ``later_laws`` replace the law from their start times (reconfiguration).
    ``measurement`` (the sensors' rows, their noise and delays) and ``estimator``
    (:mod:`smcsq.simulation.blocks.estimation`): the law feeds back the estimate.
    """
    random = tuple(c for c in channels if c.signal is None)
    exo_in = ExogenousInputs(tuple(c.foh for c in random))
    blocks: list[Block] = [
        PlantBlock(plant),
        Exosystem(references, tuple(c.signal for c in channels if c.signal is not None)),
        exo_in, Routing(channels, plant.n)]
    measured, update, measure, sensed = _sensing_blocks(
        plant, x0, random, sensor_delays, measurement, estimator)
    blocks += measured
    stages = (LawStage(0.0, law, gamma), *later_laws)
    acting = _actuator_blocks(actuators, zoh_delay=_zoh_delay(controller))
    detect = None if controller.reconfigure is None else controller.reconfigure.detect
    # the surfaces' positions: what enters the effectiveness (the last actuator block)
    drive = acting[-1].reads[0] if detect is not None and detect.drive == "surfaces" \
        else "u_cmd"
    blocks += _controller_blocks(stages, controller, plant.m, measure, detector, sensed, x0,
                                 drive)
    blocks += update
    blocks += acting
    blocks += _antiwindup_blocks(stages, controller, acting, measure)
    assembly = Assembly(blocks, state_order=_state_order(blocks))
    system = assembly.system(watch=np.arange(plant.n), exo_index=exo_in.value_index,
                             exo_slope_index=exo_in.slope_index,
                             exo_foh=np.array(exo_in.foh, dtype=bool))
    z0 = assembly.initial()
    z0[:plant.n] = x0
    modal = bool(assembly.modal_blocks)
    return ClosedLoop(plant=plant, law=law, controller=controller, assembly=assembly,
                      system=system, z0=z0, channels=channels,
                      rows=lambda seg, mode: assembly.signals(seg, mode if modal else None),
                      stages=stages)
