"""Trim of the six-degree-of-freedom F-16: steady wings-level flight, and a steady
coordinated turn at a given turn rate (or bank angle).

Method (Stevens and Lewis, *Aircraft Control and Simulation*, section 3.6). The unknowns
are ``z = [throttle, elevator, alpha, aileron, rudder, beta]`` (deg for the surfaces, rad
for the angles); the rest of the state follows from the book's constraints:

* **turn coordination** (the book's eq. 3.6-7; zero lateral acceleration in the body y
  axis of the wind frame), with ``G = psi' V_t / g``, ``a = 1 - G tan(alpha) sin(beta)``,
  ``b = sin(gamma)/cos(beta)``, ``c = 1 + G^2 cos^2(beta)``::

      tan(phi) = G cos(beta)/cos(alpha) [(a - b^2) + b tan(alpha) sqrt(c (1 - b^2)
                 + G^2 sin^2(beta))] / [a^2 - b^2 (1 + c tan^2(alpha))];

* **rate of climb**, with ``a = cos(alpha) cos(beta)``,
  ``b = sin(phi) sin(beta) + cos(phi) sin(alpha) cos(beta)``::

      tan(theta) = (a b + sin(gamma) sqrt(a^2 - sin^2(gamma) + b^2)) / (a^2 - sin^2(gamma));

* the body rates of a steady turn about the vertical: ``p = -psi' sin(theta)``,
  ``q = psi' sin(phi) cos(theta)``, ``r = psi' cos(phi) cos(theta)``, and the power at the
  lag's steady state ``tgear(throttle)``.

Then ``phi' = theta' = 0`` and ``psi'`` is the turn rate by construction, and the residual
is the six remaining derivatives, scaled as the longitudinal trim's
(:mod:`smcsq.f16.trim`)::

    r(z) = [V_t'/g, alpha', beta' (rad/s), p', q', r' (rad/s^2)],

solved by ``scipy.optimize.least_squares`` (trust-region reflective) within the tables'
data range (throttle 0..1, elevator +-25, aileron +-21.5, rudder +-30 deg, alpha -10 ... 45
deg, beta +-30 deg). With a bank angle instead of a turn rate the turn rate is a seventh
unknown and ``phi - phi_wanted`` a seventh residual. Wings level (turn rate 0) the
solution is the longitudinal trim, exactly: the tables are symmetric in sideslip, so the
lateral unknowns are zero (:func:`trim_six_dof` returns :func:`smcsq.f16.trim.trim`'s
point, its lateral residual checked).

**Against the book** (``tests/test_f16_turn.py``): the coordinated turn of Table 3.6-3
(502 ft/s, sea level, 0.3 rad/s, xcg 0.30) and the 7-digit printout of the same turn at
xcg 0.35 are reproduced to every printed digit in throttle, elevator, alpha, beta, phi,
theta, p, q and r. The aileron and rudder differ in their 4th digit: the book's simplex
trimmer stopped at a finite cost, and at the printed controls the book's own equations
leave angular accelerations of about 1e-5 rad/s^2 that this solution removes. The
pull-up column of the table needs a throttle above 1 (TGEAR extrapolated), outside the
throttle range this trim accepts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..base.errors import InputError
from . import atmosphere, engine, lateral, tables
from .model import DEFAULT_PARAMETERS, RAD_TO_DEG, F16Parameters
from .sixdof import ALPHA, BETA, POW, THETA, VT, H, P, Q, R, state_derivative
from .trim import TrimPoint, trim

Array = NDArray[np.float64]

_NAMES = ("throttle", "elevator", "alpha", "aileron", "rudder", "beta", "turn_rate")
_UNITS = ("", "deg", "deg", "deg", "deg", "deg", "rad/s")
_LOWER = np.array([0.0, tables.ELEVATOR_RANGE_DEG[0], tables.ALPHA_RANGE_DEG[0] / RAD_TO_DEG,
                   lateral.AILERON_RANGE_DEG[0], lateral.RUDDER_RANGE_DEG[0],
                   lateral.BETA_RANGE_DEG[0] / RAD_TO_DEG])
_UPPER = np.array([1.0, tables.ELEVATOR_RANGE_DEG[1], tables.ALPHA_RANGE_DEG[1] / RAD_TO_DEG,
                   lateral.AILERON_RANGE_DEG[1], lateral.RUDDER_RANGE_DEG[1],
                   lateral.BETA_RANGE_DEG[1] / RAD_TO_DEG])
_SCALE = np.array([0.1, 1.0, 0.05, 0.1, 0.1, 1e-3])
MAX_TURN_RATE = 1.0
"""rad/s: no turn above it is looked for (the book's tightest trim is 0.3 rad/s)."""


def turn_constraint(airspeed: float, alpha: float, beta: float, turn_rate: float,
                    gamma: float = 0.0, gravity: float = 32.17
                    ) -> tuple[float, float, float, float, float]:
    """``(phi, theta, p, q, r)`` of a steady coordinated turn (module docstring; rad,
    rad/s) at ``airspeed`` ft/s, ``alpha``, ``beta`` and ``gamma`` rad and ``turn_rate``
    rad/s (positive: to the right)."""
    G = turn_rate * airspeed / gravity
    ta, cb, sb = math.tan(alpha), math.cos(beta), math.sin(beta)
    a = 1.0 - G * ta * sb
    b = math.sin(gamma) / cb
    c = 1.0 + G * G * cb * cb
    tan_phi = (G * cb / math.cos(alpha)) * ((a - b * b) + b * ta * math.sqrt(
        c * (1.0 - b * b) + G * G * sb * sb)) / (a * a - b * b * (1.0 + c * ta * ta))
    phi = math.atan(tan_phi)
    a = math.cos(alpha) * cb
    b = math.sin(phi) * sb + math.cos(phi) * math.sin(alpha) * cb
    sg = math.sin(gamma)
    theta = math.atan((a * b + sg * math.sqrt(a * a - sg * sg + b * b)) / (a * a - sg * sg))
    ct = math.cos(theta)
    return (phi, theta, -turn_rate * math.sin(theta), turn_rate * math.sin(phi) * ct,
            turn_rate * math.cos(phi) * ct)


@dataclass(frozen=True)
class SixDofTrim:
    """A trim of the six-degree-of-freedom model (book units; angles in rad unless named
    ``_deg``). ``x`` holds the 13 states (heading and position 0), ``u`` the controls
    ``[throttle, elevator deg, aileron deg, rudder deg]``, ``xdot`` the derivative there
    and ``residual`` the largest scaled residual (module docstring)."""

    airspeed: float
    altitude: float
    flight_path_angle: float
    turn_rate: float
    alpha: float
    beta: float
    phi: float
    theta: float
    p: float
    q: float
    r: float
    throttle: float
    elevator_deg: float
    aileron_deg: float
    rudder_deg: float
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
        x = np.zeros(13)
        x[[VT, ALPHA, BETA, 3, THETA, P, Q, R, H, POW]] = (
            self.airspeed, self.alpha, self.beta, self.phi, self.theta, self.p, self.q,
            self.r, self.altitude, self.power)
        u = np.array([self.throttle, self.elevator_deg, self.aileron_deg, self.rudder_deg])
        for arr in (x, u, self.xdot):
            arr.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", u)

    @property
    def wings_level(self) -> bool:
        return self.turn_rate == 0.0

    @property
    def bank_deg(self) -> float:
        return self.phi * RAD_TO_DEG

    @property
    def normal_acceleration(self) -> float:
        """The book's ``AN = -qS CZT / (m g)`` (g, body z, positive up) at the trim: with
        the body accelerations zero, ``W' = 0`` gives ``(q U - p V)/g + cos(theta)
        cos(phi)`` (``cos(alpha)`` wings level: the thrust carries the rest)."""
        u = self.airspeed * math.cos(self.alpha) * math.cos(self.beta)
        v = self.airspeed * math.sin(self.beta)
        return ((self.q * u - self.p * v) / self.params.gravity
                + math.cos(self.theta) * math.cos(self.phi))

    def longitudinal(self) -> TrimPoint:
        """The same trim as the longitudinal model's :class:`~smcsq.f16.trim.TrimPoint`
        (wings level only)."""
        if not self.wings_level:
            raise ValueError("a turning trim has no longitudinal counterpart")
        xd = self.xdot
        return TrimPoint(
            airspeed=self.airspeed, altitude=self.altitude,
            flight_path_angle=self.flight_path_angle, alpha=self.alpha, theta=self.theta,
            elevator_deg=self.elevator_deg, throttle=self.throttle, power=self.power,
            mach=self.mach, qbar=self.qbar, residual=self.residual,
            xdot=np.array([xd[VT], xd[ALPHA], xd[THETA], xd[Q], xd[H], xd[POW]]),
            params=self.params, evaluations=self.evaluations)

    def as_dict(self) -> dict[str, float]:
        """Plain numbers for JSON output."""
        return {
            "V_t_ft_s": self.airspeed, "altitude_ft": self.altitude,
            "gamma_rad": self.flight_path_angle, "turn_rate_rad_s": self.turn_rate,
            "xcg": self.params.xcg, "alpha_rad": self.alpha, "beta_rad": self.beta,
            "phi_rad": self.phi, "theta_rad": self.theta, "p_rad_s": self.p,
            "q_rad_s": self.q, "r_rad_s": self.r, "throttle": self.throttle,
            "elevator_deg": self.elevator_deg, "aileron_deg": self.aileron_deg,
            "rudder_deg": self.rudder_deg, "power_percent": self.power, "mach": self.mach,
            "qbar_lbf_ft2": self.qbar, "normal_acceleration_g": self.normal_acceleration,
            "residual": self.residual,
        }


def _state(z: Array, vt: float, h: float, gamma: float, turn_rate: float, g: float
           ) -> tuple[Array, Array, tuple[float, ...]]:
    thtl, el, alpha, ail, rdr, beta = (float(v) for v in z[:6])
    rate = float(z[6]) if z.size > 6 else turn_rate
    phi, theta, p, q, r = turn_constraint(vt, alpha, beta, rate, gamma, g)
    x = np.zeros(13)
    x[[VT, ALPHA, BETA, 3, THETA, P, Q, R, H, POW]] = (vt, alpha, beta, phi, theta, p, q, r,
                                                        h, engine.tgear_one(thtl))
    return x, np.array([thtl, el, ail, rdr]), (phi, rate)


def _residual(z: Array, vt: float, h: float, gamma: float, turn_rate: float,
              params: F16Parameters, bank: float | None) -> Array:
    x, u, (phi, _) = _state(z, vt, h, gamma, turn_rate, params.gravity)
    xd = state_derivative(x, u, params)
    res = [xd[VT] / params.gravity, xd[ALPHA], xd[BETA], xd[P], xd[Q], xd[R]]
    if bank is not None:
        res.append(phi - bank)
    return np.array(res)


def _solve(vt: float, h: float, gamma: float, turn_rate: float, params: F16Parameters,
           bank: float | None, start: TrimPoint, tol: float
           ) -> tuple[Array | None, float, int]:
    lo, hi, scale = _LOWER, _UPPER, _SCALE
    if bank is not None:
        lo, hi = np.r_[lo, -MAX_TURN_RATE], np.r_[hi, MAX_TURN_RATE]
        scale = np.r_[scale, 0.01]
    G = (turn_rate if bank is None else params.gravity * math.tan(bank) / vt) * vt \
        / params.gravity
    n = math.hypot(1.0, G)
    best: tuple[Array | None, float] = (None, math.inf)
    evaluations = 0
    alphas = [start.alpha * n, start.alpha * n * 1.5, 0.1, 0.25, 0.5]
    for alpha0 in alphas:
        z0 = np.r_[min(start.throttle * n, 0.9), start.elevator_deg, alpha0, 0.0, 0.0, 0.0]
        if bank is not None:
            z0 = np.r_[z0, params.gravity * math.tan(bank) / vt]
        z0 = np.clip(z0, lo, hi)
        with np.errstate(all="ignore"):
            try:
                sol = least_squares(_residual, z0, bounds=(lo, hi), method="trf",
                                    args=(vt, h, gamma, turn_rate, params, bank),
                                    x_scale=scale, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                    max_nfev=600)
            except (ValueError, ZeroDivisionError, FloatingPointError):
                continue
        evaluations += sol.nfev
        res = float(np.max(np.abs(sol.fun)))
        if math.isfinite(res) and res < best[1]:
            best = (sol.x, res)
        if res <= tol:
            break
    return best[0], best[1], evaluations


def _no_trim(what: str, path: str, z: Array | None, res: float, tol: float, lo: Array,
             hi: Array) -> InputError:
    why = ""
    if z is not None:
        at = [f"{name} = {v * (RAD_TO_DEG if name in ('alpha', 'beta') else 1.0):.4g} "
              f"{unit}".rstrip() for name, v, unit, a, b in
              zip(_NAMES, z, _UNITS, lo, hi, strict=False)
              if min(abs(v - a), abs(v - b)) <= 1e-6 * max(1.0, abs(b - a))]
        if at:
            why = f"; the solver stopped at the limit of {', '.join(at)}"
    return InputError.single(
        f"no coordinated turn trim for {what}: residual {res:.3g} (> {tol:g}){why}. The "
        "turn needs controls or angles outside the tables' range (throttle 0..1, elevator "
        "-25..25, aileron -21.5..21.5, rudder -30..30 deg, alpha -10..45, beta -30..30 deg)",
        (path,))


def trim_six_dof(airspeed: float, altitude: float = 0.0, flight_path_angle: float = 0.0,
                 turn_rate: float = 0.0, *, bank: float | None = None,
                 params: F16Parameters = DEFAULT_PARAMETERS, tol: float = 1e-9
                 ) -> SixDofTrim:
    """Trim the six-degree-of-freedom F-16 in steady flight (module docstring).

    Parameters
    ----------
    airspeed, altitude, flight_path_angle
        ``V_t`` (ft/s), ``h`` (ft) and ``gamma`` (rad), as :func:`smcsq.f16.trim.trim`.
    turn_rate
        ``psi'`` (rad/s; positive to the right); 0: wings level.
    bank
        Instead of ``turn_rate``: the bank angle ``phi`` (rad) of the turn, whose turn
        rate is then solved for.
    params
        Mass, inertia, geometry, cg and the engine's angular momentum.
    tol
        Largest accepted scaled residual.

    Raises
    ------
    InputError
        Outside the envelope (path ``vt``, ``altitude``, ``gamma``), or no trim within
        ``tol`` inside the tables' range (path ``turn_rate`` or ``bank``).
    """
    vt, h, gamma = float(airspeed), float(altitude), float(flight_path_angle)
    rate = float(turn_rate)
    if bank is not None and rate != 0.0:
        raise InputError.single("give a turn rate or a bank angle, not both", ("bank",))
    path = "turn_rate" if bank is None else "bank"
    value = rate if bank is None else float(bank)
    limit = MAX_TURN_RATE if bank is None else math.radians(80.0)
    if not (math.isfinite(value) and abs(value) <= limit):
        unit = "rad/s" if bank is None else "deg"
        shown = value if bank is None else math.degrees(value)
        shown_limit = limit if bank is None else 80.0
        raise InputError.single(
            f"{path.replace('_', ' ')} {shown:g} {unit} is outside -{shown_limit:g} to "
            f"{shown_limit:g} {unit}", (path,))
    level = trim(vt, h, gamma, params=params, tol=tol)
    if value == 0.0:
        x = np.zeros(13)
        x[[VT, ALPHA, THETA, H, POW]] = level.airspeed, level.alpha, level.theta, \
            level.altitude, level.power
        u = np.array([level.throttle, level.elevator_deg, 0.0, 0.0])
        xd = state_derivative(x, u, params)
        lateral_res = float(np.max(np.abs(xd[[BETA, P, R]])))
        return SixDofTrim(
            airspeed=vt, altitude=h, flight_path_angle=gamma, turn_rate=0.0,
            alpha=level.alpha, beta=0.0, phi=0.0, theta=level.theta, p=0.0, q=0.0, r=0.0,
            throttle=level.throttle, elevator_deg=level.elevator_deg, aileron_deg=0.0,
            rudder_deg=0.0, power=level.power, mach=level.mach, qbar=level.qbar,
            residual=max(level.residual, lateral_res), xdot=xd, params=params,
            evaluations=level.evaluations)
    z, res, evaluations = _solve(vt, h, gamma, rate, params,
                                 None if bank is None else float(bank), level, tol)
    what = (f"V_t = {vt:g} ft/s, h = {h:g} ft, gamma = {gamma * RAD_TO_DEG:g} deg, xcg = "
            f"{params.xcg:g}, " + (f"turn rate {rate:g} rad/s" if bank is None else
                                   f"bank {math.degrees(float(bank)):g} deg"))
    lo = _LOWER if bank is None else np.r_[_LOWER, -MAX_TURN_RATE]
    hi = _UPPER if bank is None else np.r_[_UPPER, MAX_TURN_RATE]
    if z is None or res > tol:
        raise _no_trim(what, path, z, res, tol, lo, hi)
    x, u, (phi, rate) = _state(z, vt, h, gamma, rate, params.gravity)
    xd = state_derivative(x, u, params)
    mach, qbar = atmosphere.air_data_one(vt, h)
    return SixDofTrim(
        airspeed=vt, altitude=h, flight_path_angle=gamma, turn_rate=rate, alpha=x[ALPHA],
        beta=x[BETA], phi=phi, theta=x[THETA], p=x[P], q=x[Q], r=x[R], throttle=u[0],
        elevator_deg=u[1], aileron_deg=u[2], rudder_deg=u[3], power=x[POW], mach=mach,
        qbar=qbar, residual=res, xdot=xd, params=params, evaluations=evaluations)


__all__ = ["MAX_TURN_RATE", "SixDofTrim", "trim_six_dof", "turn_constraint"]
