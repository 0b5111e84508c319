"""The six-degree-of-freedom F-16: all 13 states, all four controls.

Source: Stevens, Lewis and Johnson, *Aircraft Control and Simulation*, 3rd ed. (2016),
section 3.5 (the subroutine ``F16``) and Appendix A; data from NASA TP-1538. Flat,
non-rotating Earth; body axes x forward, y right, z down.

States (book order, book units): ``x = [V_t (ft/s), alpha, beta, phi, theta, psi (rad),
p, q, r (rad/s), north, east, h (ft), pow (percent)]`` (:data:`VT` ... :data:`POW`).
Inputs: ``u = [throttle (0..1), elevator, aileron, rudder (deg)]`` -- **the surfaces are in
degrees at this boundary**, as in the book's look-ups. Positive elevator is trailing edge
down (nose down), positive aileron rolls left wing down, positive rudder yaws nose left
(the tables' signs; :mod:`smcsq.f16.lateral`).

The equations, with ``U = V_t cos(alpha) cos(beta)``, ``V = V_t sin(beta)``,
``W = V_t sin(alpha) cos(beta)``, ``qS = qbar S``, ``b2v = b / (2 V_t)``,
``c_q = cbar q / (2 V_t)``:

* coefficients: ``CXT = CX(alpha, el) + c_q CXq``;
  ``CYT = CY(beta, ail, rdr) + b2v (CYr r + CYp p)``;
  ``CZT = CZ(alpha) (1 - (beta/57.3)^2) - 0.19 el/25 + c_q CZq``;
  ``CLT = CL(alpha, beta) + DLDA ail/20 + DLDR rdr/30 + b2v (Clr r + Clp p)``;
  ``CMT = CM(alpha, el) + c_q Cmq + CZT (xcg_ref - xcg)``;
  ``CNT = CN(alpha, beta) + DNDA ail/20 + DNDR rdr/30 + b2v (Cnr r + Cnp p)
  - CYT (xcg_ref - xcg) cbar / b`` (the cg transfers use the damped CZT and CYT, as the
  book's code does);
* forces: ``U' = r V - q W - g sin(theta) + (qS CXT + T)/m``,
  ``V' = p W - r U + g cos(theta) sin(phi) + qS CYT/m``,
  ``W' = q U - p V + g cos(theta) cos(phi) + qS CZT/m``, and
  ``V_t' = (U U' + V V' + W W')/V_t``, ``alpha' = (U W' - W U')/(U^2 + W^2)``,
  ``beta' = (V_t V' - V V_t') cos(beta)/(U^2 + W^2)``;
* kinematics (3-2-1 Euler angles): ``phi' = p + tan(theta) (q sin(phi) + r cos(phi))``,
  ``theta' = q cos(phi) - r sin(phi)``, ``psi' = (q sin(phi) + r cos(phi))/cos(theta)``;
* moments, with the engine's angular momentum ``h_e`` about body x (its gyroscopic
  moment ``-omega x h = (0, -r h_e, q h_e)``):
  ``p' = (C2 p + C1 r + C4 h_e) q + qS b (C3 CLT + C4 CNT)``,
  ``q' = (C5 p - C7 h_e) r + C6 (r^2 - p^2) + qS cbar C7 CMT``,
  ``r' = (C8 p - C2 r + C9 h_e) q + qS b (C4 CLT + C9 CNT)``
  (``C1 ... C9``: :meth:`smcsq.f16.model.F16Parameters.inertia_constants`);
* navigation: the body velocity rotated into north, east and up (``h' = U sin(theta) -
  V sin(phi) cos(theta) - W cos(phi) cos(theta)``); power: ``PDOT`` of
  :mod:`smcsq.f16.engine`.

**The longitudinal model is a special case.** With ``beta = phi = psi = p = r = 0``, the
aileron and rudder at zero and ``engine_momentum = 0``, every lateral derivative is zero
and the longitudinal ones are :func:`smcsq.f16.model.state_derivative`'s to rounding
(``tests/test_f16_sixdof.py``: 1e-12). Kept (the default, 160 slug ft^2/s), the
gyroscopic term couples the axes: a pitch rate drives roll and yaw (``C4 h_e q =
2.6e-4 q`` and ``C9 h_e q = 2.5e-3 q`` rad/s^2), a yaw rate pitch (``-C7 h_e r =
-2.9e-3 r``); wings-level trims (q = r = 0) are unchanged.

**Wind.** A gust ``(u_g, v_g, w_g)`` (ft/s) is given in the heading-aligned local-level
frame: ``u_g`` along the flight path, ``v_g`` to the right, ``w_g`` down (MIL-F-8785C's
components; :mod:`smcsq.models.dryden`). It acts through the air-relative airspeed and
angles, to first order in the gust and rotated into the aircraft's plane by the bank
angle: ``V_air = V_t - u_g``, ``alpha_air = alpha - (w_g cos(phi) - v_g sin(phi))/V_t``,
``beta_air = beta - (v_g cos(phi) + w_g sin(phi))/V_t``. The look-ups, the dynamic
pressure, the damping terms and the Mach number use these; the kinematics use the
inertial velocity. Wings level and with ``v_g = 0`` this is the longitudinal model's
convention (:mod:`smcsq.f16.model`). The rotational gusts ``p_g, q_g, r_g`` are not
modelled (see the documentation's six-degree-of-freedom page).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import atmosphere, engine, lateral, tables
from .model import DEFAULT_PARAMETERS, RAD_TO_DEG, EngineMode, F16Parameters, Violation

Array = NDArray[np.float64]

VT, ALPHA, BETA, PHI, THETA, PSI, P, Q, R, NORTH, EAST, H, POW = range(13)
STATE_NAMES = ("V_t", "alpha", "beta", "phi", "theta", "psi", "p", "q", "r", "north",
               "east", "h", "power")
STATE_UNITS = ("ft/s", "rad", "rad", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s", "ft",
               "ft", "ft", "percent")
THROTTLE, ELEVATOR, AILERON, RUDDER = range(4)
INPUT_NAMES = ("throttle", "elevator", "aileron", "rudder")
INPUT_UNITS = ("1", "deg", "deg", "deg")

Derivative = Callable[..., tuple[float, ...]]
"""``f(vt, alpha, beta, phi, theta, p, q, r, h, pw, thtl, el, ail, rdr, u_g, v_g, w_g)``:
the ten derivatives ``(V_t', alpha', beta', phi', theta', p', q', r', h', pow')`` (the
states the dynamics depend on; heading and position do not feed back)."""
REDUCED = (VT, ALPHA, BETA, PHI, THETA, P, Q, R, H, POW)
"""The book states :data:`Derivative` returns, in its order."""


def derivative_function(params: F16Parameters = DEFAULT_PARAMETERS,
                        engine_mode: EngineMode = "lag",
                        lateral_tables: lateral.ScalarLateral | None = None) -> Derivative:
    """The state derivative of the module docstring as a function of plain floats, its
    constants precomputed and held in its closure (the nonlinear integrator calls it once
    per step; see :data:`Derivative` for the arguments and the result).
    ``lateral_tables``: other lateral data (default the book's), for the tests that show
    which data the book's check case accepts."""
    if engine_mode not in ("lag", "static"):
        raise ValueError(f"engine_mode must be 'lag' or 'static', got {engine_mode!r}")
    static = engine_mode == "static"
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = params.inertia_constants()
    he = params.engine_momentum
    c4he, c7he, c9he = c4 * he, c7 * he, c9 * he
    g = params.gravity
    inv_m = 1.0 / params.mass
    area, cbar, span = params.wing_area, params.chord, params.span
    dx = params.xcg_reference - params.xcg
    dx_cn = dx * cbar / span
    longitudinal = tables.ScalarTables(params.cmq_corrected).coefficients
    lat = lateral_tables or lateral.ScalarLateral()
    lat_coefficients, lat_damping = lat.coefficients, lat.damping_at
    thrust_of = engine.ScalarEngine().thrust
    air_data, tgear, power_rate = atmosphere.air_data_one, engine.tgear_one, \
        engine.power_rate_one
    cos, sin, floor = math.cos, math.sin, math.floor
    cz_el = tables.CZ_ELEVATOR_PER_DEG
    a0, astep = tables.ALPHA_START_DEG, tables.ALPHA_STEP_DEG
    kbeta = 1.0 / lateral.CZ_BETA_CONSTANT_DEG

    def f(vt: float, alpha: float, beta: float, phi: float, theta: float, p: float,
          q: float, r: float, h: float, pw: float, thtl: float, el: float, ail: float,
          rdr: float, ug: float = 0.0, vg: float = 0.0, wg: float = 0.0
          ) -> tuple[float, ...]:
        sph, cph = sin(phi), cos(phi)
        if ug or vg or wg:
            v_air = vt - ug
            a_air = alpha - (wg * cph - vg * sph) / vt
            b_air = beta - (vg * cph + wg * sph) / vt
        else:
            v_air, a_air, b_air = vt, alpha, beta
        mach, qbar = air_data(v_air, h)
        cpow = tgear(thtl)
        if static:
            power, pdot = cpow, 0.0
        else:
            power, pdot = pw, power_rate(pw, cpow)
        thrust = thrust_of(power, h, mach)
        a_deg, b_deg = a_air * RAD_TO_DEG, b_air * RAD_TO_DEG
        cx, cz, cm, cxq, czq, cmq = longitudinal(a_deg, el)
        s = (a_deg - a0) / astep
        i = floor(s)
        i = 0 if i < 0 else (10 if i > 10 else i)
        fa = s - i
        cy, cl, cn = lat_coefficients(i, fa, b_deg, ail, rdr)
        cyr, cyp, clr, clp, cnr, cnp = lat_damping(i, fa)
        tvt = 0.5 / v_air
        b2v = span * tvt
        cq = cbar * q * tvt
        bfac = b_deg * kbeta
        cxt = cx + cq * cxq
        cyt = cy + b2v * (cyr * r + cyp * p)
        czt = cz - bfac * bfac * (cz - cz_el * el) + cq * czq
        clt = cl + b2v * (clr * r + clp * p)
        cmt = cm + cq * cmq + czt * dx
        cnt = cn + b2v * (cnr * r + cnp * p) - cyt * dx_cn

        ca, sa = cos(alpha), sin(alpha)
        cb, sb = cos(beta), sin(beta)
        ct, st = cos(theta), sin(theta)
        ub, vb, wb = vt * ca * cb, vt * sb, vt * sa * cb
        qs = qbar * area
        qsb = qs * span
        gct = g * ct
        udot = r * vb - q * wb - g * st + (qs * cxt + thrust) * inv_m
        vdot = p * wb - r * ub + gct * sph + qs * cyt * inv_m
        wdot = q * ub - p * vb + gct * cph + qs * czt * inv_m
        dum = ub * ub + wb * wb
        vtdot = (ub * udot + vb * vdot + wb * wdot) / vt
        qsr = q * sph + r * cph
        return (vtdot, (ub * wdot - wb * udot) / dum, (vt * vdot - vb * vtdot) * cb / dum,
                p + st / ct * qsr, q * cph - r * sph,
                (c2 * p + c1 * r + c4he) * q + qsb * (c3 * clt + c4 * cnt),
                (c5 * p - c7he) * r + c6 * (r * r - p * p) + qs * cbar * c7 * cmt,
                (c8 * p - c2 * r + c9he) * q + qsb * (c4 * clt + c9 * cnt),
                ub * st - vb * sph * ct - wb * cph * ct, pdot)

    return f


_FUNCTIONS: dict[tuple[F16Parameters, str], Derivative] = {}


def _function(params: F16Parameters, engine_mode: EngineMode) -> Derivative:
    key = (params, engine_mode)
    fn = _FUNCTIONS.get(key)
    if fn is None:
        fn = _FUNCTIONS[key] = derivative_function(params, engine_mode)
    return fn


def state_derivative(x: ArrayLike, u: ArrayLike, params: F16Parameters = DEFAULT_PARAMETERS,
                     engine_mode: EngineMode = "lag", gust: ArrayLike | None = None
                     ) -> Array:
    """``xdot = f(x, u)`` of one state (module docstring), all 13 components.

    Parameters
    ----------
    x
        The 13 states ``[V_t, alpha, beta, phi, theta, psi, p, q, r, north, east, h,
        pow]`` (ft/s, rad, rad/s, ft, percent).
    u
        ``[throttle, elevator deg, aileron deg, rudder deg]``.
    params
        Mass, inertia, geometry, cg and the engine's angular momentum.
    engine_mode
        ``"lag"``: the power is the state ``x[12]``; ``"static"``: the power is
        ``tgear(throttle)`` at once, and its derivative 0.
    gust
        ``[u_g, v_g, w_g]`` ft/s (module docstring) or None (still air).

    Returns
    -------
    numpy.ndarray
        The 13 derivatives. No range check is made (see :data:`DATA_RANGE`).
    """
    vt, al, be, ph, th, psi, p, q, r, _, _, h, pw = (float(v) for v in np.asarray(x).ravel())
    thtl, el, ail, rdr = (float(v) for v in np.asarray(u).ravel())
    ug, vg, wg = (0.0, 0.0, 0.0) if gust is None else (float(v) for v in
                                                        np.asarray(gust).ravel())
    d = _function(params, engine_mode)(vt, al, be, ph, th, p, q, r, h, pw, thtl, el, ail,
                                       rdr, ug, vg, wg)
    sph, cph, sth, cth = math.sin(ph), math.cos(ph), math.sin(th), math.cos(th)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    ub = vt * math.cos(al) * math.cos(be)
    vb = vt * math.sin(be)
    wb = vt * math.sin(al) * math.cos(be)
    north = (ub * cth * cpsi + vb * (sph * sth * cpsi - cph * spsi)
             + wb * (cph * sth * cpsi + sph * spsi))
    east = (ub * cth * spsi + vb * (sph * sth * spsi + cph * cpsi)
            + wb * (cph * sth * spsi - sph * cpsi))
    psidot = (q * sph + r * cph) / cth
    out = np.empty(13)
    out[list(REDUCED)] = d
    out[PSI], out[NORTH], out[EAST] = psidot, north, east
    return out


DATA_RANGE: tuple[tuple[str, str, float, float], ...] = (
    ("V_t", "ft/s", 0.0, math.inf),
    ("alpha", "deg", *tables.ALPHA_RANGE_DEG),
    ("beta", "deg", *lateral.BETA_RANGE_DEG),
    ("elevator", "deg", *tables.ELEVATOR_RANGE_DEG),
    ("aileron", "deg", *lateral.AILERON_RANGE_DEG),
    ("rudder", "deg", *lateral.RUDDER_RANGE_DEG),
    ("h", "ft", *engine.ALTITUDE_RANGE_FT),
    ("mach", "", *engine.MACH_RANGE),
    ("throttle", "", 0.0, 1.0),
)
"""The data range of the six-degree-of-freedom model, ``(variable, unit, low, high)``, in
the order a check names the first variable outside it: :data:`smcsq.f16.model.DATA_RANGE`
with the sideslip (the tables' -30 ... 30 deg), the aileron (its servo's 21.5 deg) and the
rudder (30 deg); air-relative values with a gust (module docstring)."""


def air_relative(vt: float, alpha: float, beta: float, phi: float, ug: float, vg: float,
                 wg: float) -> tuple[float, float, float]:
    """``(V_air ft/s, alpha_air deg, beta_air deg)`` (module docstring)."""
    sph, cph = math.sin(phi), math.cos(phi)
    return (vt - ug, (alpha - (wg * cph - vg * sph) / vt) * RAD_TO_DEG,
            (beta - (vg * cph + wg * sph) / vt) * RAD_TO_DEG)


def data_range_violation(vt: float, alpha: float, beta: float, phi: float, h: float,
                         throttle: float | None = None, elevator: float | None = None,
                         aileron: float | None = None, rudder: float | None = None,
                         ug: float = 0.0, vg: float = 0.0, wg: float = 0.0
                         ) -> Violation | None:
    """The first variable of one point outside :data:`DATA_RANGE`, in its order, or None
    (an input given as None is not checked). Book units: angles in rad, surfaces in
    deg; the gust in ft/s."""
    name, unit, low, high = DATA_RANGE[0]
    if not (vt > 0.0 and vt - ug > 0.0):
        return Violation(name, float(vt - ug), unit, low, high)
    v_air, a_deg, b_deg = air_relative(vt, alpha, beta, phi, ug, vg, wg)
    values = (a_deg, b_deg, elevator, aileron, rudder, h,
              v_air / atmosphere.speed_of_sound_one(float(h)), throttle)
    for (name, unit, low, high), value in zip(DATA_RANGE[1:], values, strict=True):
        if value is not None and not low <= value <= high:
            return Violation(name, float(value), unit, low, high)
    return None


def envelope_violation(x: ArrayLike, u: ArrayLike | None = None,
                       gust: ArrayLike | None = None) -> Violation | None:
    """:func:`data_range_violation` of one 13-state ``x`` (and input ``u``, gust
    ``[u_g, v_g, w_g]``)."""
    xx = np.asarray(x, dtype=float)
    if xx.shape != (13,):
        raise ValueError("envelope_violation takes one 13-state x")
    uu = (None,) * 4 if u is None else tuple(float(v) for v in np.asarray(u, dtype=float))
    gg = (0.0, 0.0, 0.0) if gust is None else tuple(float(v) for v in np.asarray(gust))
    return data_range_violation(float(xx[VT]), float(xx[ALPHA]), float(xx[BETA]),
                                float(xx[PHI]), float(xx[H]), *uu, *gg)


def longitudinal_state(x6: ArrayLike) -> Array:
    """The longitudinal model's six states ``[V_t, alpha, theta, q, h, pow]`` of a
    13-state ``x`` (:mod:`smcsq.f16.model`)."""
    x = np.asarray(x6, dtype=float)
    return x[[VT, ALPHA, THETA, Q, H, POW]].copy()


def full_state(x_longitudinal: ArrayLike) -> Array:
    """The 13 states of a longitudinal state ``[V_t, alpha, theta, q, h, pow]`` (the
    lateral ones, heading and position zero)."""
    x = np.asarray(x_longitudinal, dtype=float)
    out = np.zeros(13)
    out[[VT, ALPHA, THETA, Q, H, POW]] = x
    return out


__all__ = ["DATA_RANGE", "INPUT_NAMES", "INPUT_UNITS", "REDUCED", "STATE_NAMES",
           "STATE_UNITS", "Violation", "data_range_violation", "derivative_function",
           "envelope_violation", "full_state", "longitudinal_state", "state_derivative"]
