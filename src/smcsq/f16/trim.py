"""Trim of the longitudinal F-16: throttle, elevator and angle of attack for a requested
airspeed, altitude, flight-path angle and cg.

Method (Stevens and Lewis, *Aircraft Control and Simulation*, section 3.6, steady
wings-level flight): the unknowns are ``z = [throttle, elevator (deg), alpha (rad)]``; the
state is completed with ``theta = alpha + gamma``, ``q = 0`` and the engine power at the
lag's steady state ``pow = tgear(throttle)``, so ``d theta/dt = 0`` and
``d pow/dt = 0`` hold by construction. The three remaining derivatives are the
residual, scaled to comparable sizes:

    r(z) = [dV_t/dt / g, d alpha/dt (rad/s), dq/dt (rad/s^2)],

three equations in three unknowns, solved by ``scipy.optimize.least_squares`` (trust-region
reflective, bounded by the tables' data range: throttle 0..1, elevator -25..25 deg, alpha
-10..45 deg). The Jacobian of ``r`` is well conditioned at ordinary trims (the elevator
drives ``dq/dt``, alpha ``d alpha/dt`` and throttle ``dV_t/dt``), so the problem is well
posed; a trim is accepted when ``|r|_inf <= tol`` (default 1e-9). The altitude rate
``V_t sin(gamma)`` is not a residual (a steady climb is a trim).

The book's Table 3.6-3 (3rd ed., p. 195) lists the trims at ``V_t = 502`` ft/s, sea
level: throttle 0.1485 / 0.1385 / 0.1325, elevator -1.931 / -0.7588 / -0.0559 deg,
alpha 0.03936 / 0.03691 / 0.03544 rad for ``xcg`` = 0.30 / 0.35 / 0.38 (values as quoted
in the public test suites that check against the table; the 0.35 row also in a second,
independent quote), and Table 3.6-2 (p. 193) the level-flight trims at sea level, xcg 0.35,
over a range of airspeeds. The tests compare :func:`trim` against both: it reproduces every
printed digit of Table 3.6-3 and of the Table 3.6-2 rows checked. Table 3.6-2's 130 ft/s
row has alpha = 45.6 deg, beyond the tables (the book extrapolates); :func:`trim` refuses
such a condition, since its search is bounded by the data range.

Bad requests raise :class:`~smcsq.base.errors.InputError` naming the argument: a condition
outside the tables' envelope (altitude outside 0-50 000 ft, Mach above 1), an ``xcg``
outside the model's range, or a trim that does not converge (the message gives the
residual and which control or alpha ran into its limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..base.errors import InputError
from ..base.thresholds import shown_beyond
from . import atmosphere, engine, tables
from .model import (
    ALPHA,
    DEFAULT_PARAMETERS,
    POW,
    RAD_TO_DEG,
    THETA,
    VT,
    F16Parameters,
    Q,
    state_derivative_one,
)

Array = NDArray[np.float64]

_BOUND_NAMES = ("throttle", "elevator", "alpha")
_BOUND_UNITS = ("", "deg", "deg")


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition (book units; angles in rad unless named ``_deg``).

    ``x`` is the full state ``[V_t, alpha, theta, q, h, pow]`` and ``u`` the input
    ``[elevator deg, throttle]`` at the trim; ``xdot`` is the state derivative there (all
    entries but the altitude rate are the trim residual) and ``residual`` the largest
    scaled residual ``|r|_inf`` (module docstring).
    """

    airspeed: float
    altitude: float
    flight_path_angle: float
    alpha: float
    theta: float
    elevator_deg: float
    throttle: float
    power: float
    mach: float
    qbar: float
    residual: float
    xdot: Array
    params: F16Parameters
    evaluations: int = 0
    x: Array = field(init=False)
    u: Array = field(init=False)

    def __post_init__(self) -> None:
        x = np.array([self.airspeed, self.alpha, self.theta, 0.0, self.altitude, self.power])
        u = np.array([self.elevator_deg, self.throttle])
        for arr in (x, u, self.xdot):
            arr.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", u)

    @property
    def alpha_deg(self) -> float:
        return self.alpha * RAD_TO_DEG

    @property
    def theta_deg(self) -> float:
        return self.theta * RAD_TO_DEG

    @property
    def elevator(self) -> float:
        """Elevator in rad (smcsq's unit)."""
        return self.elevator_deg / RAD_TO_DEG

    def as_dict(self) -> dict[str, float]:
        """Plain numbers for JSON output."""
        return {
            "V_t_ft_s": self.airspeed, "altitude_ft": self.altitude,
            "gamma_rad": self.flight_path_angle, "xcg": self.params.xcg,
            "alpha_rad": self.alpha, "alpha_deg": self.alpha_deg,
            "theta_rad": self.theta, "theta_deg": self.theta_deg,
            "elevator_deg": self.elevator_deg, "elevator_rad": self.elevator,
            "throttle": self.throttle, "power_percent": self.power, "mach": self.mach,
            "qbar_lbf_ft2": self.qbar, "residual": self.residual,
        }


def _state(z: Array, vt: float, h: float, gamma: float) -> tuple[list[float], list[float]]:
    thtl, el, alpha = float(z[0]), float(z[1]), float(z[2])
    return ([vt, alpha, alpha + gamma, 0.0, h, engine.tgear_one(thtl)], [el, thtl])


def _residual(z: Array, vt: float, h: float, gamma: float, params: F16Parameters) -> Array:
    x, u = _state(z, vt, h, gamma)
    xd = state_derivative_one(x, u, params)
    return np.array([xd[VT] / params.gravity, xd[ALPHA], xd[Q]])


def _check_request(vt: float, altitude: float, gamma: float) -> None:
    if not (math.isfinite(vt) and vt > 0):
        raise InputError.single(f"V_t must be a finite airspeed > 0 ft/s, got {vt!r}", ("vt",))
    lo, hi = engine.ALTITUDE_RANGE_FT
    if not (math.isfinite(altitude) and lo <= altitude <= hi):
        raise InputError.single(
            f"altitude {shown_beyond(altitude, lo, hi)} ft is outside the thrust tables' "
            f"range {lo:g} to "
            f"{hi:g} ft", ("altitude",))
    mach = vt / float(atmosphere.speed_of_sound(altitude))
    if mach > engine.MACH_RANGE[1]:
        raise InputError.single(
            f"V_t = {vt:g} ft/s is Mach {mach:.4g} at {altitude:g} ft; the thrust tables "
            f"cover Mach 0 to {engine.MACH_RANGE[1]:g}", ("vt",))
    if not (math.isfinite(gamma) and abs(gamma) < math.pi / 2):
        raise InputError.single(
            f"flight-path angle must be finite and between -90 and 90 deg, got "
            f"{shown_beyond(gamma * RAD_TO_DEG, -90.0, 90.0)} deg", ("gamma",))


def _check_lift(vt: float, h: float, gamma: float, params: F16Parameters) -> None:
    """Refuse a speed at which no point of the tables can carry the weight: the largest
    normal force the aerodynamic tables give (``|CZ|`` at most its table's largest value
    plus the elevator's 0.19) and the engine's largest thrust at the tables' largest
    alpha (``T sin 45 deg``) together fall short of ``m g cos(gamma)``. Such a request
    (``V_t = 1e-300``) otherwise underflows the dynamic pressure and the solver's
    scaling."""
    qbar = atmosphere.air_data_one(vt, h)[1]
    cz_max = float(np.max(np.abs(tables.CZ_ALPHA))) + 0.19
    thrust_max = float(np.max(engine.THRUST_MAXIMUM)) * math.sin(
        tables.ALPHA_RANGE_DEG[1] / RAD_TO_DEG)
    capacity = qbar * params.wing_area * cz_max + thrust_max
    weight = params.mass * params.gravity * math.cos(gamma)
    if capacity < weight:
        v_min = math.sqrt(max(weight - thrust_max, 0.0) / (
            0.5 * params.wing_area * cz_max * (2.0 * atmosphere.air_data_one(1.0, h)[1])))
        raise InputError.single(
            f"V_t = {vt:g} ft/s is too slow to trim at {h:g} ft: the tables' largest normal "
            f"force (|CZ| <= {cz_max:.3g} at {qbar:.3g} lbf/ft^2) and full thrust at "
            f"alpha 45 deg ({thrust_max:.6g} lbf upwards) cannot carry the weight "
            f"({weight:.6g} lbf); trims need V_t above about {v_min:.3g} ft/s there", ("vt",))


def _initial_alphas(vt: float, h: float, params: F16Parameters) -> list[float]:
    """Starting angles of attack (rad): a lift estimate from the CZ slope near zero
    (about -0.063 per deg), then a spread over the table."""
    qbar = float(atmosphere.air_data(vt, h)[1])
    with np.errstate(all="ignore"):
        cz_needed = params.mass * params.gravity / (qbar * params.wing_area) if qbar > 0 \
            else math.inf
    estimate = (cz_needed - 0.1) / 0.063 if math.isfinite(cz_needed) else 40.0
    starts = [min(max(estimate, -5.0), 40.0), 5.0, 15.0, 30.0, -5.0]
    return [a / RAD_TO_DEG for a in starts]


def _solve(vt: float, h: float, gamma: float, params: F16Parameters, tol: float,
           lo: Array, hi: Array) -> tuple[tuple[Array, float] | None, int]:
    """The best ``(z, residual)`` of the trim's least-squares problem from each starting
    alpha in turn (stopping at the first within ``tol``), None if none was finite, and
    the residual evaluations spent."""
    best = None
    evaluations = 0
    for alpha0 in _initial_alphas(vt, h, params):
        z0 = np.clip(np.array([0.3, 0.0, alpha0]), lo, hi)
        # A speed so small that the residual's scaling overflows (V_t = 1e-200 at a
        # steep climb, where _check_lift cannot refuse it) is a failed start, not a crash.
        with np.errstate(all="ignore"):
            try:
                sol = least_squares(_residual, z0, bounds=(lo, hi),
                                    args=(vt, h, gamma, params), method="trf",
                                    x_scale=np.array([0.1, 1.0, 0.05]),
                                    xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
            except (ValueError, ZeroDivisionError, FloatingPointError):
                continue
        evaluations += sol.nfev
        res = float(np.max(np.abs(sol.fun)))
        if not math.isfinite(res):
            continue
        if best is None or res < best[1]:
            best = (sol.x, res)
        if res <= tol:
            break
    return best, evaluations


def _no_trim(vt: float, h: float, gamma: float, params: F16Parameters, tol: float, z: Array,
             res: float, lo: Array, hi: Array) -> InputError:
    """The error for a best residual ``res`` above ``tol`` at ``z``, naming the bounds the
    solver stopped at."""
    at_bound = [f"{name} = {v * (RAD_TO_DEG if name == 'alpha' else 1.0):.4g} {unit}"
                .rstrip() for name, v, unit, a, b in
                zip(_BOUND_NAMES, z, _BOUND_UNITS, lo, hi, strict=True)
                if min(abs(v - a), abs(v - b)) <= 1e-6 * max(1.0, abs(b - a))]
    why = f"; the solver stopped at the limit of {', '.join(at_bound)}" if at_bound else ""
    return InputError.single(
        f"no trim found for V_t = {vt:g} ft/s, h = {h:g} ft, gamma = "
        f"{gamma * RAD_TO_DEG:g} deg, xcg = {params.xcg:g}: residual {res:.3g} "
        f"(> {tol:g}){why}. The condition needs controls or alpha outside the tables' "
        "range (throttle 0..1, elevator -25..25 deg, alpha -10..45 deg)")


def trim(airspeed: float, altitude: float = 0.0, flight_path_angle: float = 0.0, *,
         params: F16Parameters = DEFAULT_PARAMETERS, tol: float = 1e-9) -> TrimPoint:
    """Trim the longitudinal F-16 for steady wings-level flight.

    Parameters
    ----------
    airspeed
        True airspeed ``V_t`` (ft/s).
    altitude
        Altitude ``h`` (ft), 0 to 50 000.
    flight_path_angle
        ``gamma`` (rad); ``theta = alpha + gamma``.
    params
        Mass, geometry and ``xcg``.
    tol
        Largest accepted scaled residual ``|r|_inf`` (module docstring).

    Returns
    -------
    TrimPoint

    Raises
    ------
    InputError
        Outside the envelope, or no trim within ``tol`` inside the tables' range.
    """
    vt, h, gamma = float(airspeed), float(altitude), float(flight_path_angle)
    _check_request(vt, h, gamma)
    _check_lift(vt, h, gamma, params)
    lo = np.array([0.0, tables.ELEVATOR_RANGE_DEG[0], tables.ALPHA_RANGE_DEG[0] / RAD_TO_DEG])
    hi = np.array([1.0, tables.ELEVATOR_RANGE_DEG[1], tables.ALPHA_RANGE_DEG[1] / RAD_TO_DEG])
    best, evaluations = _solve(vt, h, gamma, params, tol, lo, hi)
    if best is None:
        raise InputError.single(
            f"no trim found for V_t = {vt:g} ft/s, h = {h:g} ft, gamma = "
            f"{gamma * RAD_TO_DEG:g} deg, xcg = {params.xcg:g}: the trim equations are not "
            "finite at any starting point (the airspeed is too small to resolve)", ("vt",))
    z, res = best
    if res > tol:
        raise _no_trim(vt, h, gamma, params, tol, z, res, lo, hi)
    x, u = _state(z, vt, h, gamma)
    xdot = state_derivative_one(x, u, params)
    mach, qbar = atmosphere.air_data_one(vt, h)
    return TrimPoint(airspeed=vt, altitude=h, flight_path_angle=gamma, alpha=x[ALPHA],
                     theta=x[THETA], elevator_deg=u[0], throttle=u[1], power=x[POW],
                     mach=mach, qbar=qbar, residual=res, xdot=xdot, params=params,
                     evaluations=evaluations)


__all__ = ["TrimPoint", "trim"]
