"""The frozen scenario: everything the simulation core needs for one scenario.

The config layer (:mod:`smcsq.files.config`) validates a scenario file once and turns
it into a :class:`ScenarioSpec`; the simulation, the studies and the files see only
that. It is built of the types of :mod:`smcsq.base.spec`, the
:class:`~smcsq.models.plants.Plant`, the Dryden parameters of a gust and, for the
nonlinear F-16, its trim point -- so it sits above the models.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from ..base.spec import (
    Actuator,
    Array,
    ControllerSpec,
    Design,
    Disturbance,
    MetricSettings,
    Signal,
    SimulationSettings,
    Uncertainty,
    WhiteNoise,
)
from ..models.dryden import DrydenParameters
from ..models.plants import Plant

if TYPE_CHECKING:  # only a type here; f16.trim imports scipy.optimize, which a run without
    from ..f16.trim import TrimPoint  # the F-16 never needs (test_results_format.py)


@dataclass(frozen=True)
class NonlinearPlant:
    """A nonlinear plant simulated in place of :attr:`ScenarioSpec.plant`, which is then
    its linearisation at the trim (states and inputs: deviations from the trim).

    ``model`` names the equations (``"f16"``: :mod:`smcsq.f16`, Stevens & Lewis);
    ``trim`` is the :class:`~smcsq.f16.trim.TrimPoint`; ``engine`` the engine treatment
    (``"static"``: thrust follows the throttle, the power lag eliminated as in the
    linearisation; ``"lag"``: the book's power lag as a state the controller does not
    see); ``axes`` the longitudinal model or the six-degree-of-freedom one (``"all"``,
    :mod:`smcsq.simulation.nonlinear6`, ``trim`` a :class:`~smcsq.f16.turn.SixDofTrim`).
    See :mod:`smcsq.simulation.nonlinear`.
    """

    model: Literal["f16"]
    trim: TrimPoint  # a smcsq.f16.turn.SixDofTrim with axes "all"
    engine: Literal["static", "lag"] = "static"
    axes: Literal["longitudinal", "all"] = "longitudinal"


@dataclass(frozen=True)
class Gust:
    """Dryden turbulence acting on an aircraft plant (design notes section 4)."""

    parameters: DrydenParameters
    injection: Literal["output", "plant"]
    # The lateral component v_g too (a plant with a sideslip state: the
    # six-degree-of-freedom F-16); its channel follows u_g and w_g.
    lateral: bool = False


@dataclass(frozen=True)
class ScenarioSpec:
    """Everything the simulation core needs for one scenario."""

    name: str
    plant: Plant
    design: Design
    controllers: tuple[ControllerSpec, ...]
    references: tuple[Signal, ...]
    x0: Array
    actuators: tuple[Actuator, ...]
    simulation: SimulationSettings
    metrics: MetricSettings = field(default_factory=MetricSettings)
    disturbances: tuple[Disturbance, ...] = ()
    gust: Gust | None = None
    seed: int = 0
    tracked: tuple[int, ...] = ()
    # The plant the controllers are designed on; ``None``: the simulated ``plant`` itself.
    design_plant: Plant | None = None
    # Transport delay of each measured state (s; empty or 0: none).
    sensor_delays: tuple[float, ...] = ()
    # Uncertain plant parameters (drawn per Monte Carlo realisation); None: exact plant.
    uncertainty: Uncertainty | None = None
    # Realisations ``smcsq run`` simulates by default (None: a single run).
    realisations: int | None = None
    # Simulated in place of ``plant`` (then its linearisation); ``None``: ``plant`` itself.
    nonlinear: NonlinearPlant | None = None

    @property
    def nominal_plant(self) -> Plant:
        """The plant the laws are designed on (``design_plant`` or ``plant``)."""
        return self.design_plant if self.design_plant is not None else self.plant

    def controller_design(self, controller: ControllerSpec) -> Design:
        """The Q, R and gamma of ``controller`` (its own, else the scenario's)."""
        return controller.design if controller.design is not None else self.design

    @property
    def stochastic(self) -> bool:
        return self.gust is not None or any(
            isinstance(d.source, WhiteNoise) for d in self.disturbances)

    @property
    def uncertain(self) -> bool:
        """Realisations differ: random disturbances or uncertain plant parameters."""
        return self.stochastic or (self.uncertainty is not None
                                   and bool(self.uncertainty.parameters))
