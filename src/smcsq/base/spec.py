"""Frozen numeric types of a scenario's parts: what the numerical layers see.

Signals, designs, controllers, actuators, disturbances, simulation and metric settings,
uncertain parameters. The config layer validates a scenario file once and turns it into
a :class:`~smcsq.simulation.scenario.ScenarioSpec` built of these, of the
:class:`~smcsq.models.plants.Plant` and of the models' own parameters; nothing that
reads them knows about YAML or pydantic. Arrays are float64 and are made read-only at
construction. This module imports nothing of smcsq.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .thresholds import REL_TOL, whole_ratio

Array = NDArray[np.float64]

LAW_NAMES = ("pseudo_inverse", "squaring", "squaring_exact", "lqr")
ReachingFunction = Literal["sign", "sat", "tanh"]


def frozen_array(value: object, ndim: int | None = None) -> Array:
    """Return a read-only float64 copy of ``value`` (optionally checking its rank)."""
    arr = np.array(value, dtype=float)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"expected a {ndim}-D array, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Signal:
    """One reference (or disturbance) signal with its analytic derivative.

    ``kind`` is one of ``zero``, ``constant`` (``offset``), ``sine`` / ``cosine``
    (``amplitude * sin(frequency t + phase) + offset``, frequency in rad/s) and
    ``step`` (``initial`` before ``time``, ``value`` from ``time`` on; its derivative
    is taken as zero, i.e. the Dirac impulse at the jump is not fed forward).
    """

    kind: Literal["zero", "constant", "sine", "cosine", "step"] = "zero"
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    offset: float = 0.0
    time: float = 0.0
    value: float = 0.0
    initial: float = 0.0

    def evaluate(self, t: Array) -> tuple[Array, Array]:
        """Value and time derivative at times ``t`` (used by tests and reference solvers)."""
        t = np.asarray(t, dtype=float)
        w, a, p = self.frequency, self.amplitude, self.phase
        if self.kind == "sine":
            return a * np.sin(w * t + p) + self.offset, a * w * np.cos(w * t + p)
        if self.kind == "cosine":
            return a * np.cos(w * t + p) + self.offset, -a * w * np.sin(w * t + p)
        if self.kind == "constant":
            return np.full_like(t, self.offset), np.zeros_like(t)
        if self.kind == "step":
            return np.where(t >= self.time, self.value, self.initial), np.zeros_like(t)
        return np.zeros_like(t), np.zeros_like(t)

    @property
    def is_zero(self) -> bool:
        if self.kind == "zero":
            return True
        if self.kind == "constant":
            return self.offset == 0.0
        if self.kind in ("sine", "cosine"):
            return self.amplitude == 0.0 and self.offset == 0.0
        return self.value == 0.0 and self.initial == 0.0


@dataclass(frozen=True)
class Design:
    """LQR weights and the sliding-surface constant (design notes section 1)."""

    Q: Array
    R: Array
    gamma: float


@dataclass(frozen=True)
class Reaching:
    """Switching term ``u_sw = -G eta phi(s / width)`` (design notes section 1)."""

    function: ReachingFunction
    eta: float
    width: float = 1.0


AntiWindupRule = Literal["none", "conditional", "back_calculation"]


@dataclass(frozen=True)
class AntiWindup:
    """What the sliding variable's error integral ``xi' = W e`` does while the surfaces
    do not deliver the command (:mod:`smcsq.simulation.blocks.antiwindup` states the
    rule): ``none`` integrates on, ``conditional`` stops, ``back_calculation`` is driven
    back by ``gain`` times the shortfall (``gain = 1``: ``s`` moves as if it had been
    delivered)."""

    rule: AntiWindupRule = "none"
    gain: float = 1.0


@dataclass(frozen=True)
class Reconfigure:
    """Redesign after an actuator failure is detected (thesis section 5.2).

    ``detection_delay`` seconds after the first failure's onset the law switches to a
    new design: ``design`` (new Q, R, gamma on the nominal plant) or, with ``auto``, a
    redesign on the plant the controller then believes in (see
    :mod:`smcsq.control.reconfigure`).
    """

    detection_delay: float
    design: Design | None = None
    auto: bool = False
    # Detected from the controller's own signals instead of after ``detection_delay``.
    detect: Detection | None = None


@dataclass(frozen=True)
class Detection:
    """Failure detection and isolation (issue 26): a bank of Kalman filters, one per
    candidate input lost, and a CUSUM test on their likelihoods every ``sample_time``,
    with the threshold set from ``false_alarm_rate`` (alarms per hour of flight without
    a failure; :mod:`smcsq.control.detection`). ``inputs``: the candidates (0-based).
    ``drive``: what the filters take as the input, the command or the surfaces'
    positions."""

    false_alarm_rate: float
    sample_time: float
    inputs: tuple[int, ...]
    drive: str = "command"  # or "surfaces": the positions entering the effectiveness


@dataclass(frozen=True)
class ControllerSpec:
    """One controller to compare: a law plus optional reaching law and output filter.

    ``sample_time`` makes it a digital controller: the law (and its switching term) is
    evaluated every ``sample_time`` seconds and held (zero-order hold); otherwise the
    control law acts in continuous time, as in the thesis's Simulink model.
    """

    name: str
    law: str
    reaching: Reaching | None = None
    filter_cutoff_hz: float | None = None
    sample_time: float | None = None
    design: Design | None = None  # this controller's own Q, R, gamma (default: the scenario's)
    reconfigure: Reconfigure | None = None
    antiwindup: AntiWindup | None = None  # None: the integral runs on (rule "none")
    estimator: EstimatorSpec | None = None  # None: the law feeds back what is measured


@dataclass(frozen=True)
class Actuator:
    """Actuator between controller and plant, for one input (the controller is not told).

    The chain is: command -> position limits ``[lower, upper]`` -> rate limit and/or
    first-order lag -> effectiveness scale (from ``effectiveness_onset``) or a stuck
    surface (from ``stuck_onset``) -> plant. With both a lag and a rate limit the
    lag's rate is clipped (a servo); a rate limit alone is the ideal rate limiter.
    """

    effectiveness: float = 1.0
    effectiveness_onset: float = 0.0
    stuck_onset: float | None = None
    stuck_position: float | None = None
    lower: float = -math.inf
    upper: float = math.inf
    rate_limit: float | None = None
    time_constant: float | None = None
    delay: float = 0.0  # s, transport delay between controller and actuator

    @property
    def limited(self) -> bool:
        return math.isfinite(self.lower) or math.isfinite(self.upper)

    @property
    def nominal(self) -> bool:
        return (self.effectiveness == 1.0 and self.stuck_onset is None and not self.limited
                and self.rate_limit is None and self.time_constant is None
                and self.delay == 0.0)


@dataclass(frozen=True)
class Sinusoid:
    """A deterministic sinusoidal (or constant) disturbance channel."""

    signal: Signal


@dataclass(frozen=True)
class WhiteNoise:
    """Band-limited white noise: samples ``sqrt(intensity / sample_time) N(0, 1)`` held."""

    intensity: float
    sample_time: float


@dataclass(frozen=True)
class Disturbance:
    """A disturbance added to an input (matched), a state derivative (unmatched) or a
    measurement (sensor noise)."""

    name: str
    target: Literal["input", "state", "sensor"]
    index: int
    source: Sinusoid | WhiteNoise


@dataclass(frozen=True)
class SimulationSettings:
    """Horizon and steps.

    ``dt`` is the output sample step: metrics integrate on this grid. ``max_step``
    bounds the internal step of the fixed-step (nonlinear) path; the exact path for
    linear closed loops does not need it.
    """

    t_final: float = 30.0
    dt: float = 1e-3
    max_step: float | None = None
    divergence_threshold: float = 1e6
    delays: tuple[float, ...] = ()  # transport delays: whole multiples of the internal step

    @property
    def n_steps(self) -> int:
        return round(self.t_final / self.dt)

    @property
    def divergence_bound(self) -> float:
        """The bound the integrators compare ``|x|`` with: ``divergence_threshold``
        widened by :data:`smcsq.base.thresholds.REL_TOL`, so that a state that settles on the
        threshold (within rounding) does not diverge on one machine and not on another."""
        return self.divergence_threshold * (1.0 + REL_TOL)

    @property
    def internal_step(self) -> float:
        """``dt / k`` for the smallest ``k`` with ``dt / k <= max_step`` that makes every
        delay a whole number of steps (at most :data:`MAX_STEP_DIVISOR`); without delays
        ``dt`` or the largest divisor of ``dt`` not above ``max_step``."""
        k0 = 1
        if self.max_step is not None and self.max_step < self.dt:
            # A ratio within rounding of an integer (1e-3 / (1e-3 / 3)) is that integer;
            # the slack is relative, as the ratio can be up to 2e7.
            ratio = self.dt / self.max_step
            k0 = whole_ratio(self.dt, self.max_step) or math.ceil(ratio)
        if not self.delays:
            return self.dt if k0 == 1 else self.dt / k0
        for k in range(k0, MAX_STEP_DIVISOR + 1):
            h = self.dt if k == 1 else self.dt / k
            if all(whole_steps(tau, h) for tau in self.delays):
                return h
        raise ValueError(f"no internal step dt/k (k <= {MAX_STEP_DIVISOR}) divides the "
                         f"delays {list(self.delays)}")


MAX_STEP_DIVISOR = 1000


def whole_steps(tau: float, h: float) -> bool:
    """``tau`` is a whole number (>= 1) of steps ``h``: ``tau / h`` within a relative
    1e-9 of an integer (:func:`smcsq.base.thresholds.whole_ratio`), so that 0.3 s is three
    steps of 0.1 s although ``0.3 / 0.1`` is 2.9999999999999996."""
    d = whole_ratio(tau, h)
    return d is not None and d >= 1


@dataclass(frozen=True)
class MetricSettings:
    """Options of the metrics (design notes section 6)."""

    tracking_guard: float = 0.1
    sliding_band: float = 1e-2
    steady_from: float = 0.5
    # [t0, t1] every metric is computed over (None: the whole run)
    window: tuple[float, float] | None = None
    # extra named windows: metric rows "<metric>@<name>"
    windows: tuple[tuple[str, tuple[float, float]], ...] = ()
    # one metric over its own window (instead of ``window``)
    metric_windows: tuple[tuple[str, tuple[float, float]], ...] = ()


@dataclass(frozen=True)
class Distribution:
    """A scalar distribution of an uncertain parameter.

    ``uniform``: ``a`` lower and ``b`` upper bound; ``normal``: mean ``a`` and standard
    deviation ``b``; ``lognormal``: median ``a`` and ``b`` the standard deviation of the
    natural logarithm (``ln X ~ N(ln a, b^2)``).
    """

    kind: Literal["uniform", "normal", "lognormal"]
    a: float
    b: float

    def sample(self, rng: np.random.Generator, size: int) -> Array:
        """``size`` independent draws (a zero-width distribution returns ``a`` exactly)."""
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, size)
        if self.kind == "normal":
            return rng.normal(self.a, self.b, size)
        return self.a * np.exp(rng.normal(0.0, self.b, size))


UncertainTarget = Literal["mass", "stiffness", "damping", "A", "B", "effectiveness"]


@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain parameter family of the simulated plant.

    ``indices`` are 0-based: carts (``mass``), links (``stiffness``, ``damping``),
    ``(row, column)`` pairs (``A``, ``B``) or inputs (``effectiveness``). Each index gets
    its own draw, or one draw for all when ``shared``. ``apply`` says what a draw ``d``
    does to the nominal value ``v``: ``value`` (``d``), ``add`` (``v + d``) or
    ``multiply`` (``v d``). ``labels`` name each draw (one label when shared).
    """

    target: UncertainTarget
    indices: tuple
    distribution: Distribution
    apply: Literal["value", "add", "multiply"]
    labels: tuple[str, ...]
    shared: bool = False

    @property
    def draws(self) -> int:
        return 1 if self.shared else len(self.indices)


@dataclass(frozen=True)
class ChainParameters:
    """Nominal physical parameters of a mass-spring-damper plant (to rebuild a drawn one)."""

    carts: int
    actuated: tuple[int, ...]
    mass: Array
    stiffness: Array
    damping: Array


@dataclass(frozen=True)
class Uncertainty:
    """Uncertain parameters of the simulated plant; controllers are designed on the
    nominal plant and every Monte Carlo realisation simulates a drawn one."""

    parameters: tuple[UncertainParameter, ...]
    chain: ChainParameters | None = None

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(label for p in self.parameters for label in p.labels)


@dataclass(frozen=True)
class Measurement:
    """What the controllers measure, when ``sensors:`` lists the measured outputs
    (issue 26): ``y_sens = C y_meas + noise``, ``C`` (p, n) in the plant's states.

    ``noise_intensity[i]`` (PSD, units^2 s; 0: none) and ``noise_sample_time[i]`` (s)
    make each row's band-limited white noise: samples ``sqrt(intensity / sample_time)
    N(0, 1)`` held for ``sample_time``; ``delays[i]`` (s; 0: none) delays the row.
    ``full_state``: the rows are the plant's states, each once (then a controller
    without an estimator may feed them back).
    """

    C: Array
    names: tuple[str, ...]
    noise_intensity: tuple[float, ...]
    noise_sample_time: tuple[float, ...]
    delays: tuple[float, ...]
    full_state: bool = False

    @property
    def p(self) -> int:
        return int(self.C.shape[0])


@dataclass(frozen=True)
class EstimatorSpec:
    """A controller's state estimator (issue 26).

    ``kind``: ``kalman`` (the steady-state Kalman filter on the design plant; process
    noise from the scenario's disturbance models plus ``process_noise``, measurement
    noise from the sensors plus ``measurement_noise``) or ``luenberger`` (``poles``:
    the eigenvalues of ``A - L C``, in the s-plane; a digital controller's are mapped
    to ``exp(s T)``).
    """

    kind: Literal["kalman", "luenberger"]
    poles: tuple[complex, ...] = ()
    process_noise: tuple[float, ...] = ()  # PSD per state (units^2/s^2 s), G = I
    measurement_noise: tuple[float, ...] = ()  # PSD per measured output (units^2 s)
