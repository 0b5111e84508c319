"""Closed loops on the six-degree-of-freedom F-16 (``f16_nonlinear`` with ``axes: all``).

The same integrator as the longitudinal plant (:mod:`smcsq.simulation.nonlinear`:
exponential time differencing on the re-linearised loop, table breakpoints located within
a step, the run stopped where it leaves the data range); only the plant's variables, its
equations and its table cells differ:

* the loop's plant states ``x = [V_t, gamma_fp, q, theta, beta, phi, p, r]``, deviations
  from the trim (``gamma_fp`` is the coordinate ``theta - alpha``, the flight-path angle
  wings level), and the hidden ``h`` (and ``power`` with ``engine: lag``); the heading
  and the position do not feed back and are not integrated;
* the variables ``v = [V_t, alpha, beta, phi, theta, p, q, r, h, pow, throttle, elevator,
  aileron, rudder, u_g, v_g, w_g]`` (book units, surfaces in deg), the arguments of
  :func:`smcsq.f16.sixdof.derivative_function`, whose ten derivatives are mapped back
  onto the block's states;
* the kinks of ``f``: alpha every 5 deg, beta every 5 deg (the rolling and yawing moment
  tables, on ``|beta|``; the control tables every 10 deg), the elevator every 12 deg,
  Mach every 0.2, altitude every 10 000 ft and the throttle's and power's breaks; the
  aileron and rudder enter linearly;
* the data range :data:`smcsq.f16.sixdof.DATA_RANGE` (with the sideslip, the aileron and
  the rudder).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..base.spec import Array, frozen_array
from ..f16 import engine, lateral, sixdof, tables
from ..f16.atmosphere import speed_of_sound_one
from ..f16.model import RAD_TO_DEG
from ..models.plants import AirData, Plant
from .blocks import ClosedLoop, Context
from .nonlinear import (
    _BREAKS,
    EnvelopeExit,
    F16PlantBlock,
    Linearisation,
    Relinearisation,
    closed_loop,
    one_sided_linearisation,
)
from .scenario import NonlinearPlant, ScenarioSpec

VARIABLES6 = ("V_t", "alpha", "beta", "phi", "theta", "p", "q", "r", "h", "power",
              "throttle", "elevator", "aileron", "rudder", "u_g", "v_g", "w_g")
(_VT, _ALPHA, _BETA, _PHI, _THETA, _P, _Q, _R, _H, _POW, _THR, _EL, _AIL, _RDR, _UG, _VG,
 _WG) = range(17)
STATES6 = ("V_t", "gamma_fp", "q", "theta", "beta", "phi", "p", "r")
"""The loop's plant states of the six-degree-of-freedom plant (deviations)."""
STATE_UNITS6 = ("ft/s", "rad", "rad/s", "rad", "rad", "rad", "rad/s", "rad/s")
INPUTS6 = ("elevator", "throttle", "aileron", "rudder")
_FD_SCALES6 = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1000.0, 1.0, 0.1, 1.0, 1.0,
                        1.0, 1.0, 1.0, 1.0])
# Lateral thresholds of the re-linearisation, besides Relinearisation's longitudinal ones
# (beta as alpha; phi as theta; p and r as q; the aileron and rudder, which enter linearly
# inside a cell, as the elevator).
_LATERAL = (0.5, 0.05, 0.125, 0.125, 5.0, 5.0)

_RANGE = {name: (lo, hi) for name, _, lo, hi in sixdof.DATA_RANGE}
_A_LO, _A_HI = _RANGE["alpha"]
_B_LO, _B_HI = _RANGE["beta"]
_E_LO, _E_HI = _RANGE["elevator"]
_AI_LO, _AI_HI = _RANGE["aileron"]
_R_LO, _R_HI = _RANGE["rudder"]
_H_LO, _H_HI = _RANGE["h"]
_M_LO, _M_HI = _RANGE["mach"]
_GRIDS6 = ((tables.ALPHA_STEP_DEG, -2, 8), (lateral.ABS_BETA_STEP_DEG, -6, 5),
           (tables.ELEVATOR_STEP_DEG, -2, 1), (engine.MACH_STEP, 0, 4),
           (engine.ALTITUDE_STEP_FT, 0, 4))


def _exit6(t: float, v: list[float]) -> EnvelopeExit:
    vt, alpha, beta, phi, _, _, _, _, h, _, thr, el, ail, rdr, ug, vg, wg = v
    bad = next((i for i, x in enumerate(v) if not math.isfinite(x)), None)
    if bad is not None:
        return EnvelopeExit(t, VARIABLES6[bad], v[bad], "", math.inf, True)
    vio = sixdof.data_range_violation(vt, alpha, beta, phi, h, thr, el, ail, rdr, ug, vg, wg)
    assert vio is not None, "inside the data range"
    above = vio.value > vio.high
    return EnvelopeExit(t, vio.variable, vio.value, vio.unit, vio.high if above else vio.low,
                        above)


def inspect6(t: float, v: list[float]
             ) -> tuple[EnvelopeExit | None, tuple[float, ...], tuple[int, ...]]:
    """As :func:`smcsq.simulation.nonlinear._inspect` for the 17 variables: the exit from
    the data range (or None), the key the thresholds apply to ``(V_air, alpha_air deg,
    theta, q, h, pow, elevator, throttle, beta_air deg, phi, p, r, aileron, rudder)`` and
    the cells."""
    vt, alpha, beta, phi, theta, p, q, r, h, pw, thr, el, ail, rdr, ug, vg, wg = v
    if not (vt > 0.0 and vt - ug > 0.0):
        return _exit6(t, v), (), ()
    if ug or vg or wg:
        sph, cph = math.sin(phi), math.cos(phi)
        v_air = vt - ug
        a_deg = (alpha - (wg * cph - vg * sph) / vt) * RAD_TO_DEG
        b_deg = (beta - (vg * cph + wg * sph) / vt) * RAD_TO_DEG
    else:
        v_air, a_deg, b_deg = vt, alpha * RAD_TO_DEG, beta * RAD_TO_DEG
    if not (_H_LO <= h <= _H_HI):
        return _exit6(t, v), (), ()
    mach = v_air / speed_of_sound_one(h)
    if not (_A_LO <= a_deg <= _A_HI and _B_LO <= b_deg <= _B_HI and _E_LO <= el <= _E_HI
            and _AI_LO <= ail <= _AI_HI and _R_LO <= rdr <= _R_HI and _M_LO <= mach <= _M_HI
            and 0.0 <= thr <= 1.0
            and (math.isfinite(phi + theta + p + q + r + pw)  # one test on the common path;
                 # a sum of finite values can overflow: then each of them is tested
                 or all(map(math.isfinite, (phi, theta, p, q, r, pw))))):
        return _exit6(t, v), (), ()
    ka = math.floor(a_deg * 0.2)
    kb = math.floor(b_deg * 0.2)
    ke = math.floor(el / 12.0)
    km = math.floor(mach * 5.0)
    kh = math.floor(h * 1e-4)
    cells = (-2 if ka < -2 else 8 if ka > 8 else ka, -6 if kb < -6 else 5 if kb > 5 else kb,
             -2 if ke < -2 else 1 if ke > 1 else ke, 4 if km > 4 else km,
             4 if kh > 4 else kh, thr > 0.77, 64.94 * thr >= 50.0, pw >= 50.0)
    return None, (v_air, a_deg, theta, q, h, pw, el, thr, b_deg, phi, p, r, ail, rdr), cells


def cell_distance6(cells: tuple[int, ...], v: list[float]) -> float:
    """How far ``v`` is inside ``cells`` (>= 0 inside; mixed units)."""
    vt, alpha, beta, phi, _, _, _, _, h, pw, thr, el, _, _, ug, vg, wg = v
    sph, cph = math.sin(phi), math.cos(phi)
    a_deg = (alpha - (wg * cph - vg * sph) / vt) * RAD_TO_DEG
    b_deg = (beta - (vg * cph + wg * sph) / vt) * RAD_TO_DEG
    x = (a_deg, b_deg, el, (vt - ug) / speed_of_sound_one(h), h)
    best = math.inf
    for i, (step, lo, hi) in enumerate(_GRIDS6):
        k = cells[i]
        if k > lo:
            best = min(best, x[i] - k * step)
        if k < hi:
            best = min(best, (k + 1) * step - x[i])
    for side, (i, brk) in zip(cells[5:], _BREAKS, strict=True):
        val = thr if i == 4 else pw
        best = min(best, (val - brk) if side else (brk - val))
    return best


class SixDofEquations:
    """The six-degree-of-freedom derivative (:func:`smcsq.f16.sixdof.derivative_function`)
    of the variables ``v``, its Jacobian by one-sided differences that do not straddle a
    kink, and its data range and cells (the interface
    :class:`smcsq.simulation.nonlinear.NonlinearIntegrator` uses)."""

    n_variables = len(VARIABLES6)
    inspect = staticmethod(inspect6)
    cell_distance = staticmethod(cell_distance6)

    def __init__(self, nonlinear: NonlinearPlant, gust: bool):
        self.params = nonlinear.trim.params
        self.engine = nonlinear.engine
        self.gust = gust
        self._f = sixdof.derivative_function(self.params, self.engine)
        cols = [_VT, _ALPHA, _BETA, _PHI, _THETA, _P, _Q, _R, _H, _THR, _EL, _AIL, _RDR]
        if self.engine == "lag":
            cols.append(_POW)
        if gust:
            cols += [_UG, _VG, _WG]
        self.columns = tuple(sorted(cols))
        self.evaluations = 0

    @staticmethod
    def moved_rule(rule: Relinearisation) -> Callable[[tuple, tuple], bool]:
        th = (*rule.thresholds(), *(rule.scale * x for x in _LATERAL))

        def moved(key: tuple, k0: tuple) -> bool:
            return (abs(key[0] - k0[0]) > th[0] or abs(key[1] - k0[1]) > th[1]
                    or abs(key[8] - k0[8]) > th[8] or abs(key[9] - k0[9]) > th[9]
                    or abs(key[2] - k0[2]) > th[2] or abs(key[3] - k0[3]) > th[3]
                    or abs(key[10] - k0[10]) > th[10] or abs(key[11] - k0[11]) > th[11]
                    or abs(key[6] - k0[6]) > th[6] or abs(key[4] - k0[4]) > th[4]
                    or abs(key[5] - k0[5]) > th[5] or abs(key[7] - k0[7]) > th[7]
                    or abs(key[12] - k0[12]) > th[12] or abs(key[13] - k0[13]) > th[13])

        return moved

    def __call__(self, v: Array) -> Array:
        self.evaluations += 1
        return np.array(self._f(*v.tolist()))

    def linearise(self, v: Array, f0: Array, version: int) -> Linearisation:
        return one_sided_linearisation(self, inspect6, v, f0, version, self.columns,
                                       _FD_SCALES6, (10, 17))


class SixDofPlantBlock(F16PlantBlock):
    """The six-degree-of-freedom F-16 about its trim: states ``x`` (:data:`STATES6`, in
    the plant's order) and the hidden ``h`` (and ``power``)."""

    writes = ("x",)

    def __init__(self, plant: Plant, nonlinear: NonlinearPlant,
                 routes: tuple[tuple[str, int], ...]):
        self._states(plant, nonlinear, routes)
        trim = nonlinear.trim
        self.v_trim = np.array([*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u,
                                0.0, 0.0, 0.0])
        names = plant.state_names
        idx = {s: names.index(s) for s in STATES6}
        self.inputs = {u: plant.input_names.index(u) for u in INPUTS6}
        n_s = self.n_states
        ih = self.n
        P = np.zeros((10, n_s))  # block states -> book deviations (REDUCED order)
        T = np.zeros((n_s, 10))  # book derivative -> block-state derivative
        for book, name in ((_VT, "V_t"), (_BETA, "beta"), (_PHI, "phi"), (_THETA, "theta"),
                           (_P, "p"), (_Q, "q"), (_R, "r")):
            P[book, idx[name]] = 1.0
            T[idx[name], book] = 1.0
        P[_ALPHA, idx["theta"]], P[_ALPHA, idx["gamma_fp"]] = 1.0, -1.0
        T[idx["gamma_fp"], _THETA], T[idx["gamma_fp"], _ALPHA] = 1.0, -1.0
        P[_H, ih] = 1.0
        T[ih, _H] = 1.0
        if nonlinear.engine == "lag":
            P[_POW, ih + 1] = 1.0
            T[ih + 1, _POW] = 1.0
        self.P, self.T = P, T

    def _variable_rows(self, ctx: Context) -> Array:
        rows = np.zeros((17, ctx.size))
        rows[:10] = self.P @ self.identity(ctx)
        U = self._applied(ctx, rows, {"u_g": _UG, "v_g": _VG, "w_g": _WG})
        rows[_THR] = U[self.inputs["throttle"]]
        for name, row in (("elevator", _EL), ("aileron", _AIL), ("rudder", _RDR)):
            rows[row] = U[self.inputs[name]] * RAD_TO_DEG
        return rows


def linear_plant6(nonlinear: NonlinearPlant, *, simulated: bool = True) -> Plant:
    """The six-degree-of-freedom linearisation at the trim over :data:`STATES6` and
    :data:`INPUTS6` (surfaces per rad, power lag eliminated): the plant the laws are
    designed on."""
    from ..f16.linearise import linearise_six_dof

    trim = nonlinear.trim
    block = linearise_six_dof(trim).block(STATES6, INPUTS6)
    what = ("wings level" if trim.turn_rate == 0.0
            else f"turning at {trim.turn_rate:.6g} rad/s, bank {math.degrees(trim.phi):.4g} "
                 "deg")
    sim = ("nonlinear six-degree-of-freedom equations simulated about the trim (engine "
           f"{nonlinear.engine}); the laws are designed on this linearisation"
           if simulated else "this linearisation simulated (simulate: linearised)")
    eq = SixDofEquations(nonlinear, gust=True)
    v = np.array([*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u, 0.0, 0.0, 0.0])
    J = eq.linearise(v, eq(v), 0).J
    base = Plant(name="f16_nonlinear", A=block.A, B=block.B, state_names=STATES6,
                 state_units=STATE_UNITS6, input_names=INPUTS6,
                 input_units=("rad", "1", "rad", "rad"))
    T = SixDofPlantBlock(base, NonlinearPlant("f16", trim, "static", axes="all"), ()).T
    G = frozen_array((T @ J[:, [_UG, _WG, _VG]])[:len(STATES6)])
    airdata = AirData(airspeed=0, flight_path=1, pitch=3, trim_airspeed=trim.airspeed,
                      gust_inputs=G, sideslip=4)
    return Plant(
        name="f16_nonlinear", A=frozen_array(block.A), B=frozen_array(block.B),
        airdata=airdata,
        state_names=STATES6, state_units=STATE_UNITS6, input_names=INPUTS6,
        input_units=("rad", "1", "rad", "rad"),
        description=(f"Stevens & Lewis F-16, six degrees of freedom, linearised at V_t = "
                     f"{trim.airspeed:g} ft/s, h = {trim.altitude:g} ft, gamma = "
                     f"{math.degrees(trim.flight_path_angle):g} deg, xcg = "
                     f"{trim.params.xcg:g}, {what}; deviations from trim "
                     "(gamma_fp = theta - alpha); " + sim))


def initial_exit6(nonlinear: NonlinearPlant, plant: Plant, x0: Array) -> EnvelopeExit | None:
    """Whether the initial state ``x0`` (deviations) is outside the data range."""
    trim = nonlinear.trim
    v = [*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u, 0.0, 0.0, 0.0]
    idx = {name: i for i, name in enumerate(plant.state_names)}
    for book, name in ((_VT, "V_t"), (_BETA, "beta"), (_PHI, "phi"), (_THETA, "theta"),
                       (_P, "p"), (_Q, "q"), (_R, "r")):
        v[book] += float(x0[idx[name]])
    v[_ALPHA] += float(x0[idx["theta"]] - x0[idx["gamma_fp"]])
    return inspect6(0.0, v)[0]


def closed_loop6(loop: ClosedLoop, spec: ScenarioSpec,
                 relinearisation: Relinearisation | None = None) -> ClosedLoop:
    """:func:`smcsq.simulation.nonlinear.closed_loop` with the six-degree-of-freedom
    aircraft as its plant."""
    return closed_loop(loop, spec, relinearisation, block_type=SixDofPlantBlock,
                       equations_type=SixDofEquations)  # type: ignore[arg-type]


__all__ = ["INPUTS6", "STATES6", "VARIABLES6", "SixDofEquations", "SixDofPlantBlock",
           "cell_distance6", "closed_loop6", "initial_exit6", "inspect6", "linear_plant6"]
