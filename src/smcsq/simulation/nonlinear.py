"""Closed loops on a nonlinear plant: the Stevens & Lewis F-16 flown about its trim.

The scenario's ``plant`` is the linearisation at the trim (the laws are designed on it,
or on the scenario's ``design_plant``). The simulation keeps every block of the loop
(:mod:`smcsq.simulation.blocks`: references, law, switching term, filter, delays, limits, rate
limits, failures, gust channels) and replaces only the plant rows of the loop derivative
by the nonlinear equations about the trim:

.. math::

    \\frac{d}{dt}\\begin{bmatrix} x \\\\ w \\end{bmatrix}
        = T\\, f\\big(v_{trim} + V(seg, mode)\\, z\\big) + (\\text{state disturbances}).

* ``x = [V_t, gamma_fp, q, theta]``: deviations from the trim in smcsq's ordering (what the
  controller measures and what is tracked); ``w``: the plant states the controller does
  not see, the altitude ``h`` and, with the book's power lag (``engine: lag``), the
  engine power. Both are states of :class:`F16PlantBlock`, the first block of ``z``.
* ``v = [V_t, alpha, theta, q, h, pow, elevator, throttle, u_g, w_g]``: the variables of
  the book's equations (:func:`smcsq.f16.model.state_derivative_one`; elevator in deg),
  each a linear map of the loop state in a given segment and mode: ``alpha = alpha_trim +
  theta - gamma_fp``, the inputs from ``u_applied`` (plus matched disturbances), the gust
  from its channels (``injection: plant``; the gust then acts through the air-relative
  airspeed and angle of attack, :mod:`smcsq.f16.model`). ``T`` maps the book's derivative
  onto the block's states (``gamma_fp' = theta' - alpha'``).

Integrator: exponential time differencing on the re-linearised loop
--------------------------------------------------------------------
The loops are stiff: the squaring law designed on the F-16 linearisation has a
closed-loop eigenvalue near ``-3.9e4`` (``-3e6`` with the thesis's B), so an explicit
method at ``h = 1 ms`` is unstable. Every element but the plant is piecewise affine in
``z``, so the loop is split as

.. math::

    \\dot z = M z + D\\, N(z), \\qquad
    N(z) = T\\,\big(f(v) - f(v_0) - J (v - v_0)\big),

``M(seg, mode)`` the loop matrix with the plant rows linearised at a point ``v_0``
(``J`` by forward differences; the constant ``f(v_0)`` through the loop's constant state)
and ``N`` the nonlinear residual, non-zero only in the plant rows (``D`` also carries it
into an ideal rate limiter's state, whose rows differentiate the plant rows). Each
internal step is the second-order exponential Adams-Bashforth step (ETD2, Cox & Matthews
2002, J. Comput. Phys. 176, eq. 22)

.. math::

    z_{k+1} = e^{M h} z_k + h\\,\varphi_1(M h)\\, D\\, N_k
              + h\\,\varphi_2(M h)\\, D\\, (N_k - N_{k-1}),
    \\qquad \varphi_1(X) = \frac{e^X - I}{X}, \\; \varphi_2(X) = \frac{e^X - I - X}{X^2},

exact for the linear part, which carries the stiffness, with the residual extrapolated
linearly over the step: one model evaluation and four matrix-vector products per step
(``e^{Mh}``, ``h phi_1`` and ``h phi_2`` come from one matrix exponential of an augmented
matrix per segment, mode and linearisation). Where the residual is not smooth -- the
first step, after a re-linearisation, an event, a mode switch, a table breakpoint or a
sampled input's jump -- the step is exponential Euler (ETD1, the same without the last
term). When a step starts with a plant variable further than a threshold from ``v_0``
(:class:`Relinearisation`: 2.5 ft/s of airspeed, 0.5 deg of alpha, ...) or in another cell of
a table (a breakpoint crossed within a step is located, and the step split there), the
loop is re-linearised there, which keeps the residual small. Measured against a tight
``solve_ivp(Radau)`` solution of an independent formulation of the loop
(tests/test_nonlinear.py): ETD2 converges at second order in ``h``, ETD1 at first order;
at ``h = 1 ms`` the relative error is 2e-7 to 8e-7 on smooth runs and 5e-5 on a run whose
elevator and throttle saturate (README).

:class:`NonlinearIntegrator` is this step map as a step strategy of the engine's stepped
path (:class:`smcsq.simulation.engine.StepStrategy`); everything else is the engine's
driver, the same as for the hybrid path: the fixed internal step, modes judged at
boundaries and switching instants located within a step (bisection on the guards, along
the step's flow with the residual held), scheduled events and resets splitting a step,
held exogenous inputs (gusts), samplers (sign and tanh terms, digital controllers) and
delay lines at step boundaries, divergence on the watched states.

Data range
----------
A run whose plant variables leave the tables' data range (:data:`smcsq.f16.model.DATA_RANGE`,
the model's own check, :func:`smcsq.f16.model.air_relative_in_range`: airspeed > 0 and
``alpha`` -10 to 45 deg, air-relative with a gust; the elevator -25 to 25 deg; altitude 0
to 50 000 ft, Mach 0 to 1; the throttle 0 to 1, the power tables' range) is stopped at
the step where it does, like a divergence: the trajectory ends there, and the reason
names the variable (the first non-finite one, else the first outside the range in its
order), its value and the bound, e.g. ``left the data range at t = 3.118 s: alpha =
-10.0012 deg < -10 deg``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from scipy.linalg import expm

from ..base.spec import Array
from ..f16 import engine, tables
from ..f16.atmosphere import speed_of_sound_one
from ..f16.model import (
    RAD_TO_DEG,
    air_relative_in_range,
    data_range_violation,
    state_derivative_floats,
)
from ..models.plants import Plant
from .blocks import Assembly, Block, Channel, ClosedLoop, Context
from .blocks.actuation import PositionLimits
from .blocks.control import SatSwitching
from .blocks.plant import PlantBlock
from .blocks.sources import ExogenousInputs
from .engine import HybridSystem, Mode, Solution, bisect_crossing, simulate
from .scenario import NonlinearPlant, ScenarioSpec

VARIABLES = ("V_t", "alpha", "theta", "q", "h", "power", "elevator", "throttle", "u_g", "w_g")
"""The plant variables ``v`` (book units: ft/s, rad, rad, rad/s, ft, percent, deg, 0..1,
ft/s, ft/s)."""
_VT, _ALPHA, _THETA, _Q, _H, _POW, _EL, _THR, _UG, _WG = range(10)
# Forward-difference step per variable: sqrt(eps) * max(|v|, scale).
_FD_SCALES = np.array([1.0, 1.0, 1.0, 1.0, 1000.0, 1.0, 1.0, 0.1, 1.0, 1.0])
_SQRT_EPS = math.sqrt(float(np.finfo(float).eps))


@dataclass(frozen=True)
class Relinearisation:
    """When the loop is re-linearised: a plant variable has moved further than this from
    the point of the last linearisation (air-relative airspeed and alpha when there is a
    gust), or entered another cell of a table (alpha every 5 deg, elevator every 12 deg,
    Mach every 0.2, altitude every 10 000 ft, the throttle gearing's jump at 0.77, the
    throttle commanding military power (0.769941) and the power at military power 50 %:
    the tables interpolate linearly, so their breakpoints are kinks of ``f``, located
    within the step). Inside a cell ``f`` is linear in the elevator, the
    throttle and ``q`` except through products with the other variables, hence their
    looser thresholds; the airspeed enters squared through the dynamic pressure and alpha
    through the tables' cross terms and the trigonometry. ``scale`` multiplies every
    threshold. They bound the residual, which the ETD1 steps and the stiff directions
    see; with ETD2 the error depends on them only weakly (on a smooth run in the tests, a
    factor 3 between 0.25 and 4 times these)."""

    airspeed: float = 2.5  # ft/s
    alpha_deg: float = 0.5
    theta: float = 0.05  # rad
    q: float = 0.125  # rad/s
    altitude: float = 500.0  # ft
    power: float = 5.0  # percent
    elevator_deg: float = 5.0
    throttle: float = 0.25
    scale: float = 1.0

    def thresholds(self) -> tuple[float, ...]:
        k = self.scale
        return (k * self.airspeed, k * self.alpha_deg, k * self.theta, k * self.q,
                k * self.altitude, k * self.power, k * self.elevator_deg, k * self.throttle)


@dataclass(frozen=True)
class EnvelopeExit:
    """Where a run left the tables' data range."""

    time: float
    variable: str
    value: float
    unit: str
    bound: float
    above: bool

    @property
    def reason(self) -> str:
        return self.reason_by(None)

    def reason_by(self, sample: float | None) -> str:
        """The reason, in words; ``sample``: the output sample the run's
        ``divergence_time`` gives (the first one not kept), named first when the crossing
        lies before it, so that the reason and the manifest give the same time."""
        when = f"at t = {self.time:.6g} s"
        if sample is not None and f"{sample:.6g}" != f"{self.time:.6g}":
            when = f"by t = {sample:.6g} s (at t = {self.time:.6g} s)"
        if not math.isfinite(self.value):  # not a comparison with a bound: "nan > inf"
            return f"left the data range {when}: {self.variable} is {self.value} (not finite)"
        rel = ">" if self.above else "<"
        unit = f" {self.unit}" if self.unit else ""
        return (f"left the data range {when}: {self.variable} = "
                f"{self.value:.6g}{unit} {rel} {self.bound:g}{unit}")


def _inspect(t: float, v: list[float]
             ) -> tuple[EnvelopeExit | None, tuple[float, ...], tuple[int, ...]]:
    """The first plant variable outside the data range (:data:`smcsq.f16.model.DATA_RANGE`,
    with the gust's air-relative values) or None; the variables the re-linearisation
    thresholds apply to, and the table cells they are in (called once or twice per step:
    the common path is kept to plain comparisons)."""
    vt, alpha, theta, q, h, pw, el, thr, ug, wg = v
    air = air_relative_in_range(vt, alpha, h, el, thr, ug, wg)
    if air is None or not (math.isfinite(theta + q + pw)  # one test on the common path;
                           # a sum of finite values can overflow: then each is tested
                           or all(map(math.isfinite, (theta, q, pw)))):
        return _exit_of(t, v), (), ()
    v_air, a_deg, mach = air
    ka = math.floor(a_deg * 0.2)
    ke = math.floor(el / 12.0)
    km = math.floor(mach * 5.0)
    kh = math.floor(h * 1e-4)
    cells = (-2 if ka < -2 else 8 if ka > 8 else ka, -2 if ke < -2 else 1 if ke > 1 else ke,
             4 if km > 4 else km, 4 if kh > 4 else kh, thr > 0.77, 64.94 * thr >= 50.0,
             pw >= 50.0)
    return None, (v_air, a_deg, theta, q, h, pw, el, thr), cells


def _nonnegative(values: list[float]) -> bool:
    """Whether every one of (at least one) ``values`` is >= 0, none NaN: numpy's
    ``min() >= 0``, in plain floats (a few guards cost a tenth of numpy's reduction)."""
    total = sum(values)
    return min(values) >= 0.0 and total == total


def _exit_of(t: float, v: list[float]) -> EnvelopeExit:
    """Which variable of ``v`` (outside the data range) stops the run: the first that is
    not finite, else the first outside :data:`smcsq.f16.model.DATA_RANGE`, in its order
    (V_t, alpha, elevator, h, Mach, throttle)."""
    vt, alpha, _, _, h, _, el, thr, ug, wg = v
    bad = next((i for i, x in enumerate(v) if not math.isfinite(x)), None)
    if bad is not None:
        return EnvelopeExit(t, VARIABLES[bad], v[bad], "", math.inf, True)
    violation = data_range_violation(vt, alpha, h, el, thr, ug, wg)
    assert violation is not None, "inside the data range"
    above = violation.value > violation.high
    return EnvelopeExit(t, violation.variable, violation.value, violation.unit,
                        violation.high if above else violation.low, above)


# Table grids whose breakpoints are kinks of f: (step, lowest and highest interval index);
# the end intervals extrapolate, so their outer edges are not kinks.
_GRIDS = ((tables.ALPHA_STEP_DEG, -2, 8), (tables.ELEVATOR_STEP_DEG, -2, 1),
          (engine.MACH_STEP, 0, 4), (engine.ALTITUDE_STEP_FT, 0, 4))
_THROTTLE_MILITARY = engine.MILITARY_POWER / 64.94
"""The throttle at which the gearing's lower branch commands military power (50 %,
0.769941): with the static engine the thrust law switches there, with the lag the power
rate's target does; both jump or kink."""
# The kinks of f in the throttle and the power (cells[4:] of _inspect): the gearing's jump
# at 0.77 (64.94 x 0.77 = 50.0038 against 217.38 x 0.77 - 117.38 = 50.0026 %), the command
# reaching military power, and the power state at military power (the lag's rate and the
# thrust law switch there).
_BREAKS = ((4, 0.77), (4, _THROTTLE_MILITARY), (5, engine.MILITARY_POWER))


def _key_of(v: list[float]) -> tuple[float, float, float, float, float, float]:
    """alpha_air (deg), elevator, Mach, h, throttle, power of the variables ``v``."""
    vt, alpha, _, _, h, pw, el, thr, ug, wg = v
    return ((alpha - wg / vt) * RAD_TO_DEG, el, (vt - ug) / speed_of_sound_one(h), h, thr,
            pw)


def _cell_distance(cells: tuple[int, ...], v: list[float]) -> float:
    """How far ``v`` is inside ``cells`` (>= 0 inside, < 0 outside; mixed units, for
    locating the first exit)."""
    x = _key_of(v)
    best = math.inf
    for i, (step, lo, hi) in enumerate(_GRIDS):
        k = cells[i]
        if k > lo:
            best = min(best, x[i] - k * step)
        if k < hi:
            best = min(best, (k + 1) * step - x[i])
    for side, (i, brk) in zip(cells[4:], _BREAKS, strict=True):
        val = x[i]
        # side True: thr > 0.77, command >= 50 % (thr >= 0.769941), pw >= 50
        best = min(best, (val - brk) if side else (brk - val))
    return best


@dataclass(frozen=True)
class Linearisation:
    """``f(v) ~ f0 + J (v - v0)`` (book units)."""

    v0: Array
    f0: Array
    J: Array
    version: int


class F16Equations:
    """The book's state derivative as a function of the plant variables ``v``, and its
    Jacobian by forward differences."""

    def __init__(self, nonlinear: NonlinearPlant, gust: bool):
        self.params = nonlinear.trim.params
        self.engine = nonlinear.engine
        self.gust = gust
        cols = [_VT, _ALPHA, _THETA, _Q, _H, _EL, _THR]
        if self.engine == "lag":
            cols.append(_POW)
        if gust:
            cols += [_UG, _WG]
        self.columns = tuple(sorted(cols))
        self.evaluations = 0

    n_variables = len(VARIABLES)
    inspect = staticmethod(_inspect)
    cell_distance = staticmethod(_cell_distance)

    @staticmethod
    def moved_rule(rule: Relinearisation) -> Callable[[tuple, tuple], bool]:
        """``moved(key, key0)``: whether a plant variable (:func:`_inspect`'s key) moved
        further than ``rule``'s threshold from the linearisation's."""
        th = rule.thresholds()

        def moved(key: tuple, k0: tuple) -> bool:
            return (abs(key[0] - k0[0]) > th[0] or abs(key[1] - k0[1]) > th[1]
                    or abs(key[6] - k0[6]) > th[6] or abs(key[2] - k0[2]) > th[2]
                    or abs(key[3] - k0[3]) > th[3] or abs(key[4] - k0[4]) > th[4]
                    or abs(key[5] - k0[5]) > th[5] or abs(key[7] - k0[7]) > th[7])

        return moved

    def __call__(self, v: Array) -> Array:
        self.evaluations += 1
        vt, alpha, theta, q, h, pw, el, thr, ug, wg = v.tolist()
        return state_derivative_floats(vt, alpha, theta, q, h, pw, el, thr, self.params,
                                       self.engine, (ug, wg) if self.gust else None)

    def linearise(self, v: Array, f0: Array, version: int) -> Linearisation:
        """Forward differences, or backward ones where the forward step would leave the
        table cell (or the side of a throttle or power break) that ``v`` is in: a
        one-sided difference must not straddle a kink, let alone the gearing's jump at
        throttle 0.77 (its 0.0012 % of power over a step of 1.5e-9 would read as a
        throttle gain of 8e5 %)."""
        return one_sided_linearisation(self, _inspect, v, f0, version, self.columns,
                                       _FD_SCALES, (6, 10))


def one_sided_linearisation(f: Callable[[Array], Array], inspect: Callable, v: Array,
                            f0: Array, version: int, columns: Sequence[int],
                            scales: Array, shape: tuple[int, int]) -> Linearisation:
    """The Jacobian of ``f`` at ``v`` in ``columns``: forward differences, backward where
    the forward step leaves the kink cell ``inspect(0, v)[2]`` that ``v`` is in."""
    J = np.zeros(shape)
    cells = inspect(0.0, v.tolist())[2]
    for j in columns:
        step = _SQRT_EPS * max(abs(float(v[j])), float(scales[j]))
        vp = v.copy()
        vp[j] += step
        if inspect(0.0, vp.tolist())[2] == cells:
            J[:, j] = (f(vp) - f0) / step
        else:
            vp[j] = v[j] - step
            J[:, j] = (f0 - f(vp)) / step
    return Linearisation(v0=v.copy(), f0=f0.copy(), J=J, version=version)


def _routes(spec: ScenarioSpec, channels: tuple[Channel, ...]
            ) -> tuple[tuple[str, int], ...]:
    """What each disturbance channel does to the nonlinear plant: ``("u_g" | "w_g", -1)``
    (a gust injected into the plant), ``("input", j)`` (added to input j),
    ``("state", i)`` (added to the derivative of state i) or ``("none", -1)``."""
    out: list[tuple[str, int]] = []
    n_gust = 0
    if spec.gust is not None:
        names = [c.name for c in channels if c.name in ("u_g", "v_g", "w_g")]
        n_gust = len(names)
        kind = spec.gust.injection == "plant"
        out += [(c, -1) if kind else ("none", -1) for c in names]
    for d in spec.disturbances:
        out.append((d.target, d.index) if d.target in ("input", "state") else ("none", -1))
    meas = spec.measurement
    if meas is not None:  # the sensors' own noise enters the measurement, not the plant
        out += [("none", -1) for q in meas.noise_intensity if q > 0]
    if len(out) != len(channels) or any(c.name not in ("u_g", "v_g", "w_g") for c in
                                        channels[:n_gust]):
        raise ValueError("disturbance channels do not match the scenario")
    return tuple(out)


class F16PlantBlock(PlantBlock):
    """The nonlinear F-16 about its trim (module docstring): states ``x`` (the first
    ``plant.n``, what the loop reads) and the hidden ``h`` (and ``power``); derivative rows
    from the current :class:`Linearisation` (set by :class:`NonlinearIntegrator`)."""

    writes = ("x",)

    def __init__(self, plant: Plant, nonlinear: NonlinearPlant,
                 routes: tuple[tuple[str, int], ...]):
        self._states(plant, nonlinear, routes)
        trim = nonlinear.trim
        self.v_trim = np.array([*trim.x, *trim.u, 0.0, 0.0])
        names = plant.state_names
        iv, ig, iq, ith = (names.index(s) for s in ("V_t", "gamma_fp", "q", "theta"))
        self.elevator = plant.input_names.index("elevator")
        self.throttle = plant.input_names.index("throttle")
        n_s = self.n_states
        ih = self.n
        P = np.zeros((6, n_s))  # block states -> book deviations
        P[_VT, iv] = 1.0
        P[_ALPHA, ith], P[_ALPHA, ig] = 1.0, -1.0
        P[_THETA, ith] = 1.0
        P[_Q, iq] = 1.0
        P[_H, ih] = 1.0
        T = np.zeros((n_s, 6))  # book derivative -> block-state derivative
        T[iv, _VT] = 1.0
        T[ig, _THETA], T[ig, _ALPHA] = 1.0, -1.0
        T[iq, _Q] = 1.0
        T[ith, _THETA] = 1.0
        T[ih, _H] = 1.0
        if nonlinear.engine == "lag":
            P[_POW, ih + 1] = 1.0
            T[ih + 1, _POW] = 1.0
        self.P, self.T = P, T

    def _states(self, plant: Plant, nonlinear: NonlinearPlant,
                routes: tuple[tuple[str, int], ...]) -> None:
        """The block's states (the plant's, then ``h`` and with the engine lag ``power``)
        and its disturbance routes; no linearisation yet."""
        self.A, self.B = plant.A, plant.B
        self.n = plant.n
        self.hidden = ("h", "power") if nonlinear.engine == "lag" else ("h",)
        self.n_states = self.n + len(self.hidden)
        self.routes = routes
        self.lin: Linearisation | None = None
        self._variables: dict[tuple, Array] = {}

    def _applied(self, ctx: Context, rows: Array, gusts: dict[str, int]) -> Array:
        """The applied inputs with their input disturbances added; the gust channels of
        ``gusts`` (kind -> row) written into ``rows``."""
        U = ctx.signal("u_applied").copy()
        CH = ctx.signal("channels")
        for i, (kind, j) in enumerate(self.routes):
            if kind == "input":
                U[j] = U[j] + CH[i]
            elif kind in gusts:
                rows[gusts[kind]] = CH[i]
        return U

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {"x": self.identity(ctx)[:self.n]}

    def variables(self, ctx: Context) -> Array:
        """Rows of ``v - v_trim`` (10, Z) in the context's segment and mode."""
        key = (ctx.seg, ctx.modes)
        rows = self._variables.get(key)
        if rows is None:
            rows = self._variables[key] = self._variable_rows(ctx)
        return rows

    def _variable_rows(self, ctx: Context) -> Array:
        rows = np.zeros((10, ctx.size))
        rows[:6] = self.P @ self.identity(ctx)
        U = self._applied(ctx, rows, {"u_g": _UG, "w_g": _WG})
        rows[_EL] = U[self.elevator] * RAD_TO_DEG
        rows[_THR] = U[self.throttle]
        return rows

    def derivative(self, ctx: Context) -> Array:
        lin = self.lin
        assert lin is not None, "the plant block needs a linearisation"
        rows6 = lin.J @ self.variables(ctx)
        rows6 += np.outer(lin.f0 + lin.J @ (self.v_trim - lin.v0), ctx.constant(1.0))
        rows = self.T @ rows6
        CH = ctx.signal("channels")
        for i, (kind, j) in enumerate(self.routes):
            if kind == "state":
                rows[j] += CH[i]
        return rows


class LinearisedAssembly(Assembly):
    """An assembly whose plant rows follow the current linearisation: after each
    re-linearisation the loop matrices are rebuilt from the previous ones by replacing the
    plant rows and the rows that differentiate them (ideal rate limiters), and the guards
    (which may read them) are recomputed."""

    def __init__(self, blocks: Sequence[Block], plant: F16PlantBlock, **kwargs: object):
        super().__init__(blocks, **kwargs)  # type: ignore[arg-type]
        self.plant = plant
        self._previous: dict[tuple[int, Mode], Array] = {}

    def relinearised(self) -> None:
        self._previous.update(self._matrices)
        self._matrices.clear()
        self._guards.clear()

    def matrix(self, seg: int, mode: Mode) -> Array:
        key = (seg, mode)
        M = self._matrices.get(key)
        if M is not None:
            return M
        old = self._previous.get(key)
        if old is None:
            return super().matrix(seg, mode)
        ctx = Context(self, seg, self._full(mode))
        M = old.copy()
        M[self.plant.states] = self.plant.derivative(ctx)
        for b in self.blocks:  # as Assembly.matrix: deferred rows read the rows above
            if b.n_states:
                for d in b.deferred(ctx):
                    M[b.offset + d.index] = d.row @ M
        self._matrices[key] = M
        return M


@dataclass
class _ModeData:
    """Per segment and mode: the variables' rows and the residual's input map; under the
    current linearisation also the step maps."""

    V: Array  # (10, Z): v = V @ z (v_trim through the constant state)
    D: Array  # (Z, n_s): where the plant rows' residual enters
    version: int = -1
    M: Array | None = None
    J: Array | None = None  # the linearisation's Jacobian (book units)
    G: Array | None = None  # guard rows (None: no modal element)
    # One regular step as one product, stacked with the variables and the guards at its
    # end: [z_{k+1}; v_{k+1}; G z_{k+1}] = W @ [z_k; f_k; p_{k-1}] with p = f - J v
    # (module docstring: ETD2; p_{k-1} = p_k gives ETD1), the linearisation's constant
    # folded in through the constant state.
    W: Array | None = None
    n_guards: int = 0


StepMap = Callable[[int, Mode, Array, float, float, bool],
                   tuple[Array, bool, float, bool] | None]
LocateMap = Callable[[int, Mode, Array, float, float, Array], tuple[float, Array]]


def _not_begun(*args: object) -> NoReturn:
    raise RuntimeError("NonlinearIntegrator: begin() a run before stepping it")


class NonlinearIntegrator:
    """The step map of a loop on the nonlinear plant (module docstring), an
    :class:`smcsq.simulation.engine.StepStrategy`: the engine's stepped path drives it,
    and calling it is calling :func:`smcsq.simulation.engine.simulate` with it. The
    :class:`~smcsq.simulation.engine.Solution`'s ``stopped`` entries name a realisation's
    exit from the data range."""

    path = "nonlinear"

    def __init__(self, assembly: LinearisedAssembly, block: F16PlantBlock,
                 equations: F16Equations, relinearisation: Relinearisation | None = None):
        self.assembly = assembly
        self.block = block
        self.equations = equations
        self.rule = relinearisation or Relinearisation()
        self.order = 2  # ETD2 where the residual is smooth; 1: exponential Euler throughout
        self.one = assembly.one
        self.relinearisations = 0
        self.kinks = 0
        self.stopped: EnvelopeExit | None = None
        self._version = 0
        self._data: dict[tuple[int, Mode], _ModeData] = {}
        self._h = 0.0
        # Set per run by begin() (see _step_maps).
        self.step: StepMap = _not_begun
        self.locate: LocateMap = _not_begun

    # --- linearisation and step maps ----------------------------------------------------
    def reset(self) -> None:
        """Back to the linearisation at the trim (version 0)."""
        v = self.block.v_trim
        self._version = 0
        self.block.lin = self.equations.linearise(v, self.equations(v), 0)
        self.assembly.relinearised()
        self._data.clear()
        self.relinearisations = 0
        self.kinks = 0

    def _relinearise(self, v: Array, f0: Array) -> None:
        self._version += 1
        self.block.lin = self.equations.linearise(v, f0, self._version)
        self.assembly.relinearised()
        self.relinearisations += 1
        lin = self.block.lin
        _, self._key0, self._cells0 = self.equations.inspect(0.0, lin.v0.tolist())

    def _mode_data(self, seg: int, mode: Mode) -> _ModeData:
        key = (seg, mode)
        d = self._data.get(key)
        if d is None:
            a = self.assembly
            ctx = Context(a, seg, () if mode is None else mode)  # type: ignore[arg-type]
            D = np.zeros((a.size, self.block.n_states))
            D[self.block.states] = np.eye(self.block.n_states)
            for b in a.blocks:  # ideal rate limiters differentiate the plant rows
                if b.n_states:
                    for dd in b.deferred(ctx):
                        D[b.offset + dd.index] = dd.row @ D
            V = self.block.variables(ctx).copy()
            V[:, self.one] += self.block.v_trim
            d = self._data[key] = _ModeData(V=V, D=D)
        lin = self.block.lin
        assert lin is not None
        if d.version != lin.version:
            M = self.assembly.matrix(seg, mode)
            Z, ns = M.shape[0], d.D.shape[1]
            h = self._h
            # [[M h, D h, 0], [0, 0, I], [0, 0, 0]] -> e^{Mh}, h phi1(Mh) D, h phi2(Mh) D
            aug = np.zeros((Z + 2 * ns, Z + 2 * ns))
            aug[:Z, :Z] = M * h
            aug[:Z, Z:Z + ns] = d.D * h
            aug[Z:Z + ns, Z + ns:] = np.eye(ns)
            # A mode may be violently unstable (an unsaturated high-gain input whose partner
            # has failed: eigenvalues near +1e6/s); its step map overflows, which the
            # guard test below reads as a crossing (the mode lasts microseconds).
            with np.errstate(over="ignore", invalid="ignore"):
                F = expm(aug)
                P1T = F[:Z, Z:Z + ns] @ self.block.T
                P2T = F[:Z, Z + ns:] @ self.block.T
                # z_{k+1} = e^{Mh} z + P1T (f - f0 - J (v - v0)) + P2T (p_k - p_{k-1}),
                # v = V z, p = f - J v.
                E = F[:Z, :Z] - (P1T + P2T) @ (lin.J @ d.V)
                E[:, self.one] += P1T @ (lin.J @ lin.v0 - lin.f0)
                G = (self.assembly.guard_rows(seg, mode) if self.assembly.modal_blocks
                     else np.zeros((0, Z)))
                step = np.hstack([E, P1T + P2T, -P2T])
                d.W = np.vstack([step, d.V @ step, G @ step])
            d.n_guards = G.shape[0]
            d.M = M
            d.J = lin.J
            d.G = G if self.assembly.modal_blocks else None
            d.version = lin.version
        return d

    def _residual(self, d: _ModeData, z: Array, f: Array) -> Array:
        """The residual in the block's state derivatives at ``z`` (``f`` = f(v(z)))."""
        lin = self.block.lin
        assert lin is not None
        return self.block.T @ (f - lin.f0 - lin.J @ (d.V @ z - lin.v0))

    def _forced(self, d: _ModeData, N: Array) -> Array:
        """The loop matrix with the residual ``N`` held, through the constant state."""
        assert d.M is not None
        Mf = d.M.copy()
        Mf[:, self.one] += d.D @ N
        return Mf

    def _flow(self, d: _ModeData, N: Array, z: Array, tau: float) -> Array:
        """``z(tau)`` with the residual ``N`` held (a partial step)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return expm(self._forced(d, N) * tau) @ z

    def _kink(self, d: _ModeData, N: Array, z: Array, cells: tuple[int, ...], tau: float,
              h: float) -> tuple[float, Array] | None:
        """A table breakpoint (a kink of ``f``) crossed within the sub-step from ``z`` of
        length ``tau`` (its end in another cell than ``cells``): the offset just past it
        and the state there, where the sub-step ends (the next one starts with a
        linearisation in the new cell); None when the end is back in ``cells``."""
        Mf = self._forced(d, N)
        V = d.V

        distance = self.equations.cell_distance

        def g_cell(s: float) -> float:
            return distance(cells, (V @ (expm(Mf * s) @ z)).tolist())

        if g_cell(tau) < 0:
            s_c = bisect_crossing(g_cell, 0.0, tau, 1e-5 * h)
            if s_c < tau:
                self.kinks += 1
                return s_c, expm(Mf * s_c) @ z
        return None

    def _inside(self, seg: int, mode: Mode, z: Array) -> bool:
        """Whether ``z`` satisfies every guard of ``(seg, mode)``."""
        G = self.assembly.guard_rows(seg, mode)
        return not G.shape[0] or _nonnegative((G @ z).tolist())

    # --- the engine's stepped path with this step map (engine.StepStrategy) ----------------
    def __call__(self, system: HybridSystem, z0: Array, t_final: float, dt: float, *,
                 step: float | None = None, exogenous: Array | None = None,
                 threshold: float = math.inf, stepwise: bool = False) -> Solution:
        """:func:`smcsq.simulation.engine.simulate` with this integrator's step map."""
        return simulate(system, z0, t_final, dt, step=step, exogenous=exogenous,
                        threshold=threshold, strategy=self)

    def begin(self, system: HybridSystem, h: float, mutable: bool) -> None:
        # The trim's linearisation first (a mode judgement may read the loop matrix);
        # start() then linearises at the initial state.
        self._h = h
        self.reset()
        self.stopped = None
        self.step, self.locate = self._step_maps(system.guard, h, mutable)

    def start(self, seg: int, mode: Mode, z: Array) -> None:
        d = self._mode_data(seg, mode)
        v = d.V @ z
        self._relinearise(v, self.equations(v))

    @property
    def still_in(self) -> Callable[[int, Mode, Array], bool] | None:
        """Limits and boundary layers are modes of regions: a state inside every guard of
        its mode is still in it (a rate limiter's mode also has a memory)."""
        regional = all(isinstance(b, PositionLimits | SatSwitching)
                       for b in self.assembly.modal_blocks)
        return self._inside if regional else None

    def _step_maps(self, guard: Callable[[int, Mode, Array], float] | None, h: float,
                   mutable: bool) -> tuple[StepMap, LocateMap]:
        """The run's ``step`` and ``locate`` (:class:`smcsq.simulation.engine.StepStrategy`).

        Closures sharing the run's state in their cells -- the mode data in use and its
        key, the derivative and residual at the start of the sub-step (for ``locate``),
        the variables and their inspection at the end of the last sub-step (reused by the
        next when it starts there), and (p, linearisation) at the start of the last
        regular step (ETD2): ``step`` runs once per internal step, and reading these off
        the instance instead cost 3 % of a run. ``mutable``: boundary actions change z in
        place, so the end of a step cannot be reused at the start of the next."""
        etd2 = self.order == 2
        equations, mode_data, residual = self.equations, self._mode_data, self._residual
        inspect, moved = equations.inspect, equations.moved_rule(self.rule)
        nv = equations.n_variables
        d: _ModeData | None = None
        d_key: tuple[int, Mode] | None = None
        f: Array | None = None
        N: Array | None = None
        pending: tuple | None = None
        last: tuple[Array, int] | None = None

        def step(seg: int, mode: Mode, z: Array, t: float, t_stop: float,
                 made_jump: bool) -> tuple[Array, bool, float, bool] | None:
            """ETD2 (ETD1 after ``made_jump``) from ``z`` at ``t`` to ``t_stop``, ended
            early at a table breakpoint (module docstring); None where the variables at
            ``t`` are outside the data range."""
            nonlocal d, d_key, f, N, pending, last
            if d_key != (seg, mode) or d.version != self._version:  # type: ignore[union-attr]
                d = mode_data(seg, mode)
                d_key = (seg, mode)
            if (not made_jump and pending is not None and pending[0] is z
                    and pending[1] == seg and pending[2] == mode):
                v, stop, key, cells = pending[3:]
            else:
                v = d.V @ z  # type: ignore[union-attr]
                stop, key, cells = inspect(t, v.tolist())
            pending = None
            if stop is not None:
                self.stopped = stop
                return None
            f = equations(v)
            # moved past a threshold since linearised?
            if cells != self._cells0 or moved(key, self._key0):
                self._relinearise(v, f)
                d = mode_data(seg, mode)
            n = z.size
            tau = t_stop - t
            N = None
            p = f - d.J @ v  # type: ignore[operator, union-attr]
            regular = abs(tau - h) <= 1e-9 * h  # (k + 1) h - k h is h up to rounding
            if regular:
                # ETD2 with the residual's change over the last step (ETD1 after a
                # discontinuity: p_{k-1} = p_k)
                previous = last[0] if (etd2 and not made_jump and last is not None
                                       and last[1] == self._version) else p
                y = d.W @ np.concatenate((z, f, previous))  # type: ignore[operator, union-attr]
                z_new, v_new = y[:n], y[n:n + nv]
                crossed = d.n_guards and not _nonnegative(y[n + nv:].tolist())
            else:  # a partial step (after a switch or at an event): ETD1 over tau
                N = residual(d, z, f)  # type: ignore[arg-type]
                z_new = self._flow(d, N, z, tau)  # type: ignore[arg-type]
                v_new = d.V @ z_new  # type: ignore[union-attr]
                crossed = d.n_guards and not _nonnegative((d.G @ z_new).tolist())  # type: ignore[operator, union-attr]
            kinked = False
            end = inspect(t_stop, v_new.tolist())
            if end[0] is None and end[2] != cells:
                N = residual(d, z, f) if N is None else N  # type: ignore[arg-type]
                kink = self._kink(d, N, z, cells, tau, h)  # type: ignore[arg-type]
                if kink is not None:
                    tau, z_new, kinked = *kink, True
                    crossed = d.n_guards and not _nonnegative((d.G @ z_new).tolist())  # type: ignore[operator, union-attr]
            last = (p, self._version) if regular and not kinked else None
            if not kinked and not mutable:
                pending = (z_new, seg, mode, v_new, *end)
            return z_new, crossed, tau, kinked  # type: ignore[return-value]

        def locate(seg: int, mode: Mode, z: Array, tau: float, tol: float, z_new: Array
                   ) -> tuple[float, Array]:
            """The switch along the sub-step's flow with the residual held."""
            assert guard is not None and d is not None and f is not None
            Mf = self._forced(d, residual(d, z, f) if N is None else N)

            def g_at(s: float) -> float:
                with np.errstate(over="ignore", invalid="ignore"):
                    g = guard(seg, mode, expm(Mf * s) @ z)
                return g if math.isfinite(g) else -math.inf  # the step map overflowed

            s_star = bisect_crossing(g_at, 0.0, tau, tol)
            return s_star, (expm(Mf * s_star) @ z if s_star < tau else z_new)

        return step, locate

    def finish(self, seg: int, mode: Mode, z: Array, t: float) -> EnvelopeExit | None:
        return self.equations.inspect(t, (self._mode_data(seg, mode).V @ z).tolist())[0]


def closed_loop(loop: ClosedLoop, spec: ScenarioSpec,
                relinearisation: Relinearisation | None = None, *,
                block_type: type[F16PlantBlock] = F16PlantBlock,
                equations_type: Callable[[NonlinearPlant, bool], F16Equations] = F16Equations
                ) -> ClosedLoop:
    """The loop ``loop`` (built by :func:`smcsq.simulation.blocks.build` on the linearisation) with
    its plant block replaced by the nonlinear F-16 of ``spec.nonlinear`` (``block_type``
    and ``equations_type``: the six-degree-of-freedom aircraft's,
    :func:`smcsq.simulation.nonlinear6.closed_loop6`)."""
    nonlinear = spec.nonlinear
    if nonlinear is None:
        raise ValueError("the scenario has no nonlinear plant")
    old = loop.assembly
    linear = next(b for b in old.blocks if type(b) is PlantBlock)
    gust = spec.gust is not None and spec.gust.injection == "plant"
    block = block_type(spec.plant, nonlinear, _routes(spec, loop.channels))
    equations = equations_type(nonlinear, gust)
    swap: Callable[[object], object] = lambda b: block if b is linear else b  # noqa: E731
    order = [swap(b) for b in sorted(old.blocks, key=lambda b: b.offset)]
    blocks = [swap(b) for b in old.blocks]
    assembly = LinearisedAssembly(blocks, block, state_order=order)  # type: ignore[arg-type]
    exo = next(b for b in blocks if isinstance(b, ExogenousInputs))
    system = assembly.system(watch=np.arange(spec.plant.n), exo_index=exo.value_index,
                             exo_slope_index=exo.slope_index,
                             exo_foh=np.array(exo.foh, dtype=bool))
    z0 = assembly.initial()
    z0[:spec.plant.n] = spec.x0
    integrator = NonlinearIntegrator(assembly, block, equations, relinearisation)
    integrator.reset()
    modal = bool(assembly.modal_blocks)
    return dataclasses.replace(
        loop, assembly=assembly, system=system, z0=z0,
        rows=lambda seg, mode: assembly.signals(seg, mode if modal else None),
        integrator=integrator)


def linear_plant(nonlinear: NonlinearPlant, *, simulated: bool = True) -> Plant:
    """The linearisation at the trim in smcsq's ordering (the plant the laws are designed
    on; :func:`smcsq.f16.linearise.trim_linear_plant`, power lag eliminated), with the
    model's own first-order gust response for ``injection: plant``
    (:attr:`smcsq.models.plants.AirData.gust_inputs`). ``simulated`` says in the description
    whether the nonlinear equations or this linearisation are flown."""
    from ..f16.linearise import trim_linear_plant

    trim = nonlinear.trim
    base = trim_linear_plant(trim, name="f16_nonlinear")
    eq = F16Equations(nonlinear, gust=True)
    v = np.array([*trim.x, *trim.u, 0.0, 0.0])
    J = eq.linearise(v, eq(v), 0).J
    block = F16PlantBlock(base, NonlinearPlant("f16", trim, "static"), ())
    G = (block.T @ J[:, [_UG, _WG]])[:base.n]
    assert base.airdata is not None
    airdata = dataclasses.replace(base.airdata, gust_inputs=G)
    G.setflags(write=False)
    what = ("nonlinear equations simulated about the trim (engine "
            f"{nonlinear.engine}); the laws are designed on this linearisation"
            if simulated else "this linearisation simulated (simulate: linearised)")
    return dataclasses.replace(base, airdata=airdata,
                               description=f"{base.description}; {what}")


def initial_exit(nonlinear: NonlinearPlant, plant: Plant, x0: Array) -> EnvelopeExit | None:
    """Whether the initial state ``x0`` (deviations) is outside the data range (with the
    trim's inputs and no gust)."""
    v = np.array([*nonlinear.trim.x, *nonlinear.trim.u, 0.0, 0.0])
    idx = {name: i for i, name in enumerate(plant.state_names)}
    v[_VT] += x0[idx["V_t"]]
    v[_ALPHA] += x0[idx["theta"]] - x0[idx["gamma_fp"]]
    v[_THETA] += x0[idx["theta"]]
    v[_Q] += x0[idx["q"]]
    return _inspect(0.0, v.tolist())[0]


__all__ = ["VARIABLES", "EnvelopeExit", "F16Equations", "F16PlantBlock", "Linearisation",
           "LinearisedAssembly", "NonlinearIntegrator", "Relinearisation", "closed_loop",
           "initial_exit", "linear_plant"]
