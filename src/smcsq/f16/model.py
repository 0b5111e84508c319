"""The nonlinear F-16 restricted to the longitudinal axis: parameters, state derivative
and the tables' data range.

Source: Stevens and Lewis, *Aircraft Control and Simulation*, 2nd ed. (2003) / 3rd ed.
(2016), section 3.5 and Appendix A: the six-degree-of-freedom F-16 subroutine with
sideslip, roll, yaw and their rates set to zero (wings level, no sideslip). What remains,
with ``u = V_t cos(alpha)``, ``w = V_t sin(alpha)``, ``qS = qbar S``:

.. math::

    \\dot u &= -q w - g \\sin\\theta + (qS\\, C_X + T) / m, \\qquad
    \\dot w = q u + g \\cos\\theta + qS\\, C_Z / m, \\\\
    \\dot V_t &= (u \\dot u + w \\dot w) / V_t, \\qquad
    \\dot\\alpha = (u \\dot w - w \\dot u) / V_t^2, \\qquad \\dot\\theta = q, \\\\
    \\dot q &= qS\\, \\bar c\\, C_m / I_{yy}, \\qquad
    \\dot h = u \\sin\\theta - w \\cos\\theta, \\qquad
    \\dot{pow} = \\text{PDOT}(pow, \\text{TGEAR}(thtl)),

with the coefficients built up as in the book: ``C_X = CX(alpha, el) + c_q CXq``,
``C_Z = CZ(alpha, el) + c_q CZq``, ``C_m = CM(alpha, el) + c_q Cmq + C_Z (xcg_ref - xcg)``
and ``c_q = cbar q / (2 V_t)`` (the cg transfer uses the damped ``C_Z``, as the book's code
does). The engine's angular momentum only couples through roll and yaw rates, so it drops
out here.

**Wind (gusts).** With a gust ``(u_g, w_g)`` (ft/s; ``u_g`` positive along the flight
path, ``w_g`` positive down, as :mod:`smcsq.models.dryden`) the states stay the *inertial*
airspeed and angle of attack; the aerodynamic look-ups, the dynamic pressure, the damping
term ``c_q`` and the Mach number of the thrust look-up use the air-relative values
``V_air = V_t - u_g`` and ``alpha_air = alpha - w_g / V_t`` (design notes section 4),
while the kinematics (``u, w``, the projection onto ``V_t`` and ``alpha``, gravity and
``h``) use the inertial ones. The body-axis force coefficients then act on the inertial
velocity, so the tilt of the lift by a vertical gust is part of the equations. An aircraft
whose inertial velocity exceeds the trim by a steady tailwind ``u_g`` has the trim's air
data and is in equilibrium (a test checks it).

States ``x`` (book units, no SI): ``[V_t (ft/s), alpha (rad), theta (rad), q (rad/s),
h (ft), pow (percent)]`` (indices :data:`VT` ... :data:`POW`). Inputs ``u``:
``[elevator (deg), throttle (0..1)]`` -- **the elevator is in degrees at this boundary**
(the book's table unit; positive trailing edge down, which pitches the nose down). The
linear models of :mod:`smcsq.f16.linearise` convert it to radians, the unit of smcsq's
aircraft plants.

Mass properties (book, from NASA TP-1538), taken as the book's program writes them:
``1/m = 1.57e-3`` 1/slug (weight about 20 500 lbf, ``m = 636.9`` slug) and
``1/I_yy = 1.792e-5`` 1/(slug ft^2) (its inertia constant ``C7``; the tabulated
``I_yy = 55 814`` slug ft^2 differs by 0.02 %). With these constants the linearisation
reproduces the published Example 3.8-1 matrix's ``dq/dt`` row to 2e-5 relative; with
55 814 that row would be 1.9e-4 off. Geometry: ``S = 300`` ft^2, ``cbar = 11.32`` ft,
reference cg ``0.35 cbar``; ``g = 32.17`` ft/s^2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError
from ..base.thresholds import shown_beyond
from . import atmosphere, engine, tables

Array = NDArray[np.float64]
EngineMode = Literal["lag", "static"]

VT, ALPHA, THETA, Q, H, POW = range(6)
STATE_NAMES = ("V_t", "alpha", "theta", "q", "h", "power")
STATE_UNITS = ("ft/s", "rad", "rad", "rad/s", "ft", "percent")
ELEVATOR, THROTTLE = range(2)
INPUT_NAMES = ("elevator", "throttle")
INPUT_UNITS = ("deg", "1")

RAD_TO_DEG = 180.0 / math.pi
XCG_RANGE = (0.20, 0.50)
"""Accepted centre-of-gravity positions (fraction of cbar). smcsq's choice: a margin
around the book's trimmed cases (0.30-0.38 cbar, reference 0.35); the model moves the
cg only through ``C_Z (xcg_ref - xcg)``, which is not meant for large shifts."""


@dataclass(frozen=True)
class F16Parameters:
    """Mass, geometry and cg of the F-16 model (book units).

    Parameters
    ----------
    xcg
        Centre of gravity as a fraction of the mean aerodynamic chord (book nominal 0.35;
        Example 3.8-1 uses 0.30). Must lie in :data:`XCG_RANGE`.
    mass
        Mass (slug); default ``1 / 1.57e-3`` as in the book's program.
    iyy
        Pitch moment of inertia (slug ft^2); default ``1 / 1.792e-5`` as in the book's
        program.
    wing_area, chord
        Reference area ``S`` (ft^2) and mean aerodynamic chord ``cbar`` (ft).
    xcg_reference
        cg position the moment data refer to (fraction of cbar).
    gravity
        Gravitational acceleration (ft/s^2).
    cmq_corrected
        Use ``Cmq(-5 deg) = -5.40`` instead of the book's printed ``-0.540``
        (see :mod:`smcsq.f16.tables`).
    ixx, izz, ixz
        Roll and yaw moments of inertia and the product of inertia (slug ft^2; the book's
        9 496, 63 100 and 982), for the six-degree-of-freedom model
        (:mod:`smcsq.f16.sixdof`).
    span
        Wing span ``b`` (ft).
    engine_momentum
        Angular momentum of the engine's rotor about body x (slug ft^2/s; the book's 160,
        "assumed fixed"). 0 removes its gyroscopic coupling.
    inertia
        ``"book"``: the body-rate equations use the constants ``C1 ... C9`` as the book's
        program prints them (:data:`BOOK_INERTIA_CONSTANTS`, with ``C7 = 1/iyy``), which
        are what its check case and matrices were computed with; ``"tensor"``: the
        constants formed from ``ixx, iyy, izz, ixz``.
    """

    xcg: float = 0.35
    mass: float = 1.0 / 1.57e-3
    iyy: float = 1.0 / 1.792e-5
    wing_area: float = 300.0
    chord: float = 11.32
    xcg_reference: float = 0.35
    gravity: float = 32.17
    cmq_corrected: bool = False
    ixx: float = 9496.0
    izz: float = 63100.0
    ixz: float = 982.0
    span: float = 30.0
    engine_momentum: float = 160.0
    inertia: Literal["book", "tensor"] = "book"

    def __post_init__(self) -> None:
        lo, hi = XCG_RANGE
        if not (math.isfinite(self.xcg) and lo <= self.xcg <= hi):
            raise InputError.single(
                f"xcg = {shown_beyond(self.xcg, lo, hi)} is outside the model's range "
                f"{lo:g} to {hi:g} "
                "(fraction of the mean aerodynamic chord; the book's nominal is 0.35)",
                ("xcg",))
        for name in ("mass", "iyy", "wing_area", "chord", "gravity", "ixx", "izz", "span"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError.single(f"{name} must be finite and > 0, got {value!r}",
                                        (name,))
        for name in ("ixz", "engine_momentum"):
            if not math.isfinite(getattr(self, name)):
                raise InputError.single(f"{name} must be finite, got "
                                        f"{getattr(self, name)!r}", (name,))
        if self.inertia not in ("book", "tensor"):
            raise InputError.single(f"inertia must be 'book' or 'tensor', got "
                                    f"{self.inertia!r}", ("inertia",))
        if self.ixx * self.izz - self.ixz ** 2 <= 0.0:
            raise InputError.single("the inertia tensor is not positive definite "
                                    "(ixx izz - ixz^2 <= 0)", ("ixz",))

    def inertia_constants(self) -> tuple[float, ...]:
        """``C1 ... C9`` of the body-rate equations (Stevens & Lewis section 1.4; module
        :mod:`smcsq.f16.sixdof`): the book program's printed values with ``C7 = 1/iyy``
        (``inertia="book"``), or formed from the inertias with ``G = ixx izz - ixz^2``:
        ``C1 = ((iyy - izz) izz - ixz^2)/G``, ``C2 = (ixx - iyy + izz) ixz/G``,
        ``C3 = izz/G``, ``C4 = ixz/G``, ``C5 = (izz - ixx)/iyy``, ``C6 = ixz/iyy``,
        ``C7 = 1/iyy``, ``C8 = (ixx (ixx - iyy) + ixz^2)/G``, ``C9 = ixx/G``."""
        if self.inertia == "book":
            c = list(BOOK_INERTIA_CONSTANTS)
            c[6] = 1.0 / self.iyy
            return tuple(c)
        ixx, iyy, izz, ixz = self.ixx, self.iyy, self.izz, self.ixz
        g = ixx * izz - ixz * ixz
        return (((iyy - izz) * izz - ixz * ixz) / g, (ixx - iyy + izz) * ixz / g, izz / g,
                ixz / g, (izz - ixx) / iyy, ixz / iyy, 1.0 / iyy,
                (ixx * (ixx - iyy) + ixz * ixz) / g, ixx / g)


BOOK_INERTIA_CONSTANTS = (-0.770, 0.02755, 1.055e-4, 1.642e-6, 0.9604, 1.759e-2, 1.792e-5,
                          -0.7336, 1.587e-5)
"""``C1 ... C9`` as the book's F-16 program prints them (2nd edition; AeroBenchVVPython
quotes the same digits). Formed from the tabulated inertias they differ by up to 3e-4
relative (``C4``); the book's check case of the equations (Table 3.5-2) is reproduced to
its seventh digit only with these (``tests/test_f16_sixdof.py``)."""


DEFAULT_PARAMETERS = F16Parameters()
_SCALAR_TABLES = {False: tables.ScalarTables(False), True: tables.ScalarTables(True)}
_SCALAR_ENGINE = engine.ScalarEngine()


class _Ops(NamedTuple):
    """What :func:`_equations` computes with: numpy's functions for arrays, or their
    plain-float counterparts for one state (numpy's per-call cost would dominate it)."""

    air_data: Callable[[Any, Any], tuple[Any, Any]]
    tgear: Callable[[Any], Any]
    power_rate: Callable[[Any, Any], Any]
    thrust: Callable[[Any, Any, Any], Any]
    cos: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    zeros_like: Callable[[Any], Any]


_ARRAY_OPS = _Ops(atmosphere.air_data, engine.tgear, engine.power_rate, engine.thrust, np.cos,
                  np.sin, np.zeros_like)
_FLOAT_OPS = _Ops(atmosphere.air_data_one, engine.tgear_one, engine.power_rate_one,
                  _SCALAR_ENGINE.thrust, math.cos, math.sin, lambda _: 0.0)


def _equations(vt: Any, alpha: Any, theta: Any, q: Any, h: Any, pw: Any, el: Any,
               thtl: Any, v_air: Any, alpha_air: Any, p: F16Parameters,
               engine_mode: EngineMode, ops: _Ops,
               coefficients: Callable[[Any, Any], tuple[Any, ...]]) -> tuple[Any, ...]:
    """The module docstring's equations, once for both paths: ``(V_t', alpha', theta',
    q', h', pow')`` from the states, the inputs and the air-relative airspeed and angle of
    attack (floats with :data:`_FLOAT_OPS`, arrays with :data:`_ARRAY_OPS`; the same
    operations in the same order, so the two paths agree to the last bit where numpy's
    functions and libm's do)."""
    air_data, tgear, power_rate, thrust_of, cos, sin, zeros_like = ops
    mach, qbar = air_data(v_air, h)
    cpow = tgear(thtl)
    if engine_mode == "static":
        power, pdot = cpow, zeros_like(cpow)
    elif engine_mode == "lag":
        power, pdot = pw, power_rate(pw, cpow)
    else:
        raise ValueError(f"engine_mode must be 'lag' or 'static', got {engine_mode!r}")
    thrust = thrust_of(power, h, mach)

    cx, cz, cm, cxq, czq, cmq = coefficients(alpha_air * RAD_TO_DEG, el)
    cq = p.chord * q / (2.0 * v_air)
    cxt = cx + cq * cxq
    czt = cz + cq * czq
    cmt = cm + cq * cmq + czt * (p.xcg_reference - p.xcg)

    ca, sa = cos(alpha), sin(alpha)
    ct, st = cos(theta), sin(theta)
    ub, wb = vt * ca, vt * sa
    qs = qbar * p.wing_area
    udot = -q * wb - p.gravity * st + (qs * cxt + thrust) / p.mass
    wdot = q * ub + p.gravity * ct + qs * czt / p.mass
    return ((ub * udot + wb * wdot) / vt, (ub * wdot - wb * udot) / (vt * vt), q,
            qs * p.chord * cmt / p.iyy, ub * st - wb * ct, pdot)


def state_derivative(x: ArrayLike, u: ArrayLike, params: F16Parameters = DEFAULT_PARAMETERS,
                     engine_mode: EngineMode = "lag", gust: ArrayLike | None = None) -> Array:
    """Vectorised state derivative ``xdot = f(x, u)`` (module docstring equations).

    Parameters
    ----------
    x
        States, shape ``(..., 6)``: ``[V_t ft/s, alpha rad, theta rad, q rad/s, h ft,
        pow percent]``.
    u
        Inputs, shape ``(..., 2)`` broadcastable against ``x``: ``[elevator deg,
        throttle 0..1]``.
    params
        Mass, geometry and cg.
    engine_mode
        ``"lag"``: the power level is the state ``x[..., 5]`` and follows the book's lag.
        ``"static"``: the power level is ``tgear(throttle)`` at once (the lag's steady
        state); ``x[..., 5]`` is ignored and its derivative is 0.
    gust
        Optional gust ``(..., 2)``: ``[u_g, w_g]`` ft/s (module docstring); ``None``: still
        air.

    Returns
    -------
    numpy.ndarray
        ``xdot``, shape ``broadcast(x, u)[..., 6]``. No range check is made: outside the
        tables the book's rule extrapolates (see :data:`DATA_RANGE`).
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    vt, alpha, theta, q, h, pw = np.moveaxis(x, -1, 0)
    el, thtl = np.moveaxis(u, -1, 0)
    if gust is None:
        v_air, alpha_air = vt, alpha
    else:
        u_g, w_g = np.moveaxis(np.asarray(gust, dtype=float), -1, 0)
        v_air, alpha_air = vt - u_g, alpha - w_g / vt
    cmq = params.cmq_corrected
    rates = _equations(vt, alpha, theta, q, h, pw, el, thtl, v_air, alpha_air, params,
                       engine_mode, _ARRAY_OPS,
                       lambda a, e: tables.coefficients(a, e, cmq))
    return np.stack(np.broadcast_arrays(*rates), axis=-1)


def state_derivative_one(x: ArrayLike, u: ArrayLike,
                         params: F16Parameters = DEFAULT_PARAMETERS,
                         engine_mode: EngineMode = "lag",
                         gust: tuple[float, float] | None = None) -> Array:
    """:func:`state_derivative` for one state, in plain floats: the path for an ODE
    integrator. On the development machine it takes about 13 us against about 0.4 ms for
    the vectorised path on one state (numpy's per-call cost dominates there; a batch of
    1000 states takes about 1.7 ms). Same equations (:func:`_equations`).

    ``x`` is a length-6 sequence, ``u`` a length-2 sequence (``[elevator deg,
    throttle]``), ``gust`` an optional ``(u_g, w_g)`` in ft/s; returns a length-6 array.
    """
    vt, alpha, theta, q, h, pw = x.tolist() if isinstance(x, np.ndarray) else map(float, x)
    el, thtl = u.tolist() if isinstance(u, np.ndarray) else map(float, u)  # type: ignore[union-attr]
    return state_derivative_floats(vt, alpha, theta, q, h, pw, el, thtl, params, engine_mode,
                                   gust)


def state_derivative_floats(vt: float, alpha: float, theta: float, q: float, h: float,
                            pw: float, el: float, thtl: float,
                            params: F16Parameters = DEFAULT_PARAMETERS,
                            engine_mode: EngineMode = "lag",
                            gust: tuple[float, float] | None = None) -> Array:
    """:func:`state_derivative_one` of a state and input given as Python floats, one
    argument each (no conversion: the nonlinear integrator calls it every step)."""
    if gust is None:
        v_air, alpha_air = vt, alpha
    else:
        v_air, alpha_air = vt - gust[0], alpha - gust[1] / vt
    return np.array(_equations(vt, alpha, theta, q, h, pw, el, thtl, v_air, alpha_air, params,
                               engine_mode, _FLOAT_OPS,
                               _SCALAR_TABLES[params.cmq_corrected].coefficients))


@dataclass(frozen=True)
class Violation:
    """A variable outside the tables' data range: its name, value, unit and bounds."""

    variable: str
    value: float
    unit: str
    low: float
    high: float

    def __str__(self) -> str:
        return (f"{self.variable} = {self.value:.6g} {self.unit} is outside the data range "
                f"{self.low:g} to {self.high:g} {self.unit}").replace("  ", " ")


DATA_RANGE: tuple[tuple[str, str, float, float], ...] = (
    ("V_t", "ft/s", 0.0, math.inf),
    ("alpha", "deg", *tables.ALPHA_RANGE_DEG),
    ("elevator", "deg", *tables.ELEVATOR_RANGE_DEG),
    ("h", "ft", *engine.ALTITUDE_RANGE_FT),
    ("mach", "", *engine.MACH_RANGE),
    ("throttle", "", 0.0, 1.0),
)
"""The tables' data range, ``(variable, unit, low, high)`` in the order a check names
the first variable outside it: the air-relative airspeed (``> 0``, the only open bound)
and angle of attack, the elevator (the aerodynamic tables), the altitude and the Mach
number of the air-relative airspeed (the thrust tables), the throttle (the power
tables' range). Air-relative: with a gust ``(u_g, w_g)``, ``V_t - u_g`` and
``alpha - w_g / V_t``, the values the tables are looked up at (module docstring)."""

_ALPHA_LO, _ALPHA_HI = DATA_RANGE[1][2:]
_EL_LO, _EL_HI = DATA_RANGE[2][2:]
_H_LO, _H_HI = DATA_RANGE[3][2:]
_MACH_LO, _MACH_HI = DATA_RANGE[4][2:]
_THR_LO, _THR_HI = DATA_RANGE[5][2:]


def air_relative_in_range(vt: float, alpha: float, h: float, elevator: float,
                          throttle: float, u_g: float = 0.0, w_g: float = 0.0
                          ) -> tuple[float, float, float] | None:
    """The air-relative airspeed (ft/s), angle of attack (deg) and Mach number of one
    point when it lies inside :data:`DATA_RANGE`, else None (:func:`data_range_violation`
    names the variable). Book units (``alpha`` in rad, the elevator in deg), the gust
    ``(u_g, w_g)`` in ft/s; plain floats and comparisons: the nonlinear integrator checks
    every step with it. Non-finite values are outside."""
    if not vt > 0.0:
        return None
    v_air = vt - u_g
    a_deg = (alpha - w_g / vt) * RAD_TO_DEG
    if not (v_air > 0.0 and _ALPHA_LO <= a_deg <= _ALPHA_HI and _EL_LO <= elevator <= _EL_HI
            and _H_LO <= h <= _H_HI and _THR_LO <= throttle <= _THR_HI):
        return None
    mach = v_air / atmosphere.speed_of_sound_one(h)
    return (v_air, a_deg, mach) if _MACH_LO <= mach <= _MACH_HI else None


def data_range_violation(vt: float, alpha: float, h: float, elevator: float | None = None,
                         throttle: float | None = None, u_g: float = 0.0, w_g: float = 0.0
                         ) -> Violation | None:
    """The first variable of one point (as :func:`air_relative_in_range`) outside
    :data:`DATA_RANGE`, in its order, or None when inside (``elevator`` or ``throttle``
    None: not checked). The airspeed is outside unless both the inertial and the
    air-relative one are positive; its value is the air-relative one."""
    v_air = vt - u_g
    name, unit, low, high = DATA_RANGE[0]
    if not (vt > 0.0 and v_air > 0.0):
        return Violation(name, float(v_air), unit, low, high)
    values = ((alpha - w_g / vt) * RAD_TO_DEG, elevator, h,
              v_air / atmosphere.speed_of_sound_one(h), throttle)
    for (name, unit, low, high), value in zip(DATA_RANGE[1:], values, strict=True):
        if value is not None and not low <= value <= high:
            return Violation(name, float(value), unit, low, high)
    return None


def _point(x: Array, u: Array | None, gust: Array | None
           ) -> tuple[float, float, float, float | None, float | None, float, float]:
    """The arguments of :func:`data_range_violation` for one state, input and gust."""
    el, thr = (None, None) if u is None else (float(u[ELEVATOR]), float(u[THROTTLE]))
    u_g, w_g = (0.0, 0.0) if gust is None else (float(gust[0]), float(gust[1]))
    return float(x[VT]), float(x[ALPHA]), float(x[H]), el, thr, u_g, w_g


def inside_envelope(x: ArrayLike, u: ArrayLike | None = None,
                    gust: ArrayLike | None = None) -> NDArray[np.bool_]:
    """Whether each state (and input, with an optional gust ``[u_g, w_g]`` ft/s) lies
    inside the tables' data range, :data:`DATA_RANGE` (elementwise over the leading
    axes; each point checked by :func:`data_range_violation`)."""
    x = np.asarray(x, dtype=float)
    uu = None if u is None else np.asarray(u, dtype=float)
    gg = None if gust is None else np.asarray(gust, dtype=float)
    shape = np.broadcast_shapes(x.shape[:-1], *(() if a is None else a.shape[:-1]
                                                for a in (uu, gg)))
    xs = np.broadcast_to(x, (*shape, 6)).reshape(-1, 6)
    us = None if uu is None else np.broadcast_to(uu, (*shape, 2)).reshape(-1, 2)
    gs = None if gg is None else np.broadcast_to(gg, (*shape, 2)).reshape(-1, 2)
    ok = [data_range_violation(*_point(xs[i], None if us is None else us[i],
                                       None if gs is None else gs[i])) is None
          for i in range(xs.shape[0])]
    return np.array(ok, dtype=bool).reshape(shape)


def envelope_violation(x: ArrayLike, u: ArrayLike | None = None,
                       gust: ArrayLike | None = None) -> Violation | None:
    """The first variable of one state (and input, and gust ``[u_g, w_g]`` ft/s) that is
    outside the data range, in the order of :data:`DATA_RANGE` (``V_t, alpha, elevator,
    h, mach, throttle``; the elevator and throttle only with ``u``), or ``None`` when
    inside: :func:`data_range_violation`, the check the nonlinear integrator makes."""
    x = np.asarray(x, dtype=float)
    uu = None if u is None else np.asarray(u, dtype=float)
    gg = None if gust is None else np.asarray(gust, dtype=float)
    if x.shape != (6,) or (uu is not None and uu.shape != (2,)) or (
            gg is not None and gg.shape != (2,)):
        raise ValueError("envelope_violation takes one state (6,), one input (2,) and one "
                         "gust (2,)")
    return data_range_violation(*_point(x, uu, gg))
