"""Linearisation of the longitudinal F-16 at a trim, in the book's states and in smcsq's.

Source: Stevens and Lewis, *Aircraft Control and Simulation*, section 3.7 (numerical
linearisation) and Example 3.8-1 (V_t = 502 ft/s, h = 0, xcg = 0.30, steady level flight),
whose A in states ``[V_t, alpha, theta, q]`` is ``smcsq.models.plants.F16_A_PUBLISHED``.

**Engine treatment that reproduces the published matrices.** The published model has four
states and a throttle column in B that acts on ``dV_t/dt`` directly (26.13 ft/s^2 per unit
throttle, ``plants.F16_B``). That is the F-16 with the **power-lag state eliminated**: the
power level sits at its steady state ``pow = tgear(throttle)``, so thrust follows the
throttle through the gearing (``engine_mode="static"`` of
:func:`smcsq.f16.model.state_derivative`). The A matrix is the same whether the power is
held at its trim value or follows the throttle (thrust varies with V_t through Mach in both
cases); only the throttle column differs: with the lag kept as a state
(``power=True``) throttle enters through ``d pow/dt`` (64.94 %/s per unit throttle) and
the V_t row of B is zero. Units: **elevator per rad** in every B returned here (the book's
look-ups use deg; the conversion ``180/pi`` is applied at this boundary, and
:meth:`LinearModel.elevator_per_degree` gives the book's per-deg column), throttle per unit
(0..1), angles rad, V_t ft/s, h ft, power percent.

At the anchor point this reproduces every entry of the published A larger than 1e-3 in
magnitude within 2.5e-5 relative (inside the published five-digit rounding; the mass and
inertia constants that achieve it are in :mod:`smcsq.f16.model`) and the F-16 B of the
design notes within 0.31 % (throttle -> ``gamma_fp``; the elevator column within 0.1 %),
tests/test_f16_linearise.py.

**Step per variable.** Central differences ``(f(x + h e_j) - f(x - h e_j)) / (2 h)`` with
``h_j = eps^(1/3) max(|x_j|, s_j)`` (``eps^(1/3)`` = 6.1e-6, which balances the O(h^2)
truncation against the O(eps/h) rounding error) and typical scales ``s_j``: V_t 1 ft/s,
angles 1 rad, q 1 rad/s, h 1000 ft, power 1 %, elevator 1 deg, throttle 0.1. The steps are
far below the table spacings (5 deg alpha, 12 deg elevator, 0.2 Mach, 10 000 ft, the 50 %
power and 0.77 throttle breaks), so both sides of a difference use the same table cell
unless the trim lies within one step of a grid line; there the result is the mean of the
two one-sided slopes.

Coordinates for smcsq's aircraft plants: ``z = P x`` with
``P = plants.F16_TO_FLIGHT_PATH`` mapping ``[V_t, alpha, theta, q]`` to
``[V_t, gamma_fp, q, theta]`` (``gamma_fp = theta - alpha``), extended by identity rows for
the optional altitude and power states; ``A_z = P A P^-1``, ``B_z = P B``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..base.spec import frozen_array
from ..models.plants import F16_TO_FLIGHT_PATH, AirData, Plant
from .model import (
    ALPHA,
    POW,
    RAD_TO_DEG,
    STATE_UNITS,
    THETA,
    VT,
    EngineMode,
    H,
    Q,
    state_derivative_one,
)
from .trim import TrimPoint

Array = NDArray[np.float64]

EPS_CUBE_ROOT = float(np.finfo(float).eps ** (1.0 / 3.0))
STATE_SCALES = (1.0, 1.0, 1.0, 1.0, 1000.0, 1.0)  # V_t, alpha, theta, q, h, power
INPUT_SCALES = (1.0, 0.1)  # elevator deg, throttle
BOOK_STATES = ("V_t", "alpha", "theta", "q")
FLIGHT_PATH_STATES = ("V_t", "gamma_fp", "q", "theta")
_NAME_INDEX = {"V_t": VT, "alpha": ALPHA, "theta": THETA, "q": Q, "h": H, "power": POW}


def steps(x: Array, u: Array, scale: float = 1.0) -> tuple[Array, Array]:
    """Central-difference steps for the states and inputs (module docstring), times ``scale``."""
    hx = scale * EPS_CUBE_ROOT * np.maximum(np.abs(x), STATE_SCALES)
    hu = scale * EPS_CUBE_ROOT * np.maximum(np.abs(u), INPUT_SCALES)
    return hx, hu


@dataclass(frozen=True)
class LinearModel:
    """``d(dx)/dt = A dx + B du`` about a trim, in the book's state ordering.

    ``states`` are names from ``V_t, alpha, theta, q, h, power``; ``inputs`` are
    ``(elevator, throttle)`` with B's elevator column **per rad**. ``state_steps`` and
    ``input_steps`` are the difference steps used (state units; elevator in deg).
    """

    A: Array
    B: Array
    states: tuple[str, ...]
    state_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    trim: TrimPoint
    engine_mode: EngineMode
    state_steps: Array
    input_steps: Array

    def elevator_per_degree(self) -> Array:
        """B with the elevator column per deg (the book's unit)."""
        B = np.array(self.B)
        B[:, 0] /= RAD_TO_DEG
        return B

    def transform(self) -> Array:
        """``P`` mapping these states to smcsq's ``[V_t, gamma_fp, q, theta, ...]``."""
        n = len(self.states)
        P = np.eye(n)
        P[:4, :4] = F16_TO_FLIGHT_PATH
        return P

    def flight_path(self) -> tuple[Array, Array, tuple[str, ...], tuple[str, ...]]:
        """``(A_z, B_z, state names, state units)`` in ``[V_t, gamma_fp, q, theta, ...]``."""
        P = self.transform()
        names = FLIGHT_PATH_STATES + self.states[4:]
        units = ("ft/s", "rad", "rad/s", "rad", *self.state_units[4:])
        return P @ self.A @ np.linalg.inv(P), P @ self.B, names, units


def jacobians(trim: TrimPoint, engine_mode: EngineMode = "static", step_scale: float = 1.0
              ) -> tuple[Array, Array, Array, Array]:
    """Full 6 x 6 and 6 x 2 Jacobians of the state derivative at ``trim`` (book units,
    elevator per deg) by central differences; returns ``(A, B, state steps, input steps)``.
    With ``engine_mode="static"`` the power column and row are zero (the power state is
    not used)."""
    x0 = np.array(trim.x, dtype=float)
    u0 = np.array(trim.u, dtype=float)
    p = trim.params
    hx, hu = steps(x0, u0, step_scale)
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    for j in range(6):
        if engine_mode == "static" and j == POW:
            continue
        xp, xm = x0.copy(), x0.copy()
        xp[j] += hx[j]
        xm[j] -= hx[j]
        A[:, j] = (state_derivative_one(xp, u0, p, engine_mode)
                   - state_derivative_one(xm, u0, p, engine_mode)) / (2.0 * hx[j])
    for j in range(2):
        up, um = u0.copy(), u0.copy()
        up[j] += hu[j]
        um[j] -= hu[j]
        B[:, j] = (state_derivative_one(x0, up, p, engine_mode)
                   - state_derivative_one(x0, um, p, engine_mode)) / (2.0 * hu[j])
    return A, B, hx, hu


def linearise(trim: TrimPoint, *, power: bool = False, altitude: bool = False,
              step_scale: float = 1.0) -> LinearModel:
    """Linear model about ``trim`` in the book's states ``[V_t, alpha, theta, q]``.

    Parameters
    ----------
    trim
        The trim point (:func:`smcsq.f16.trim.trim`).
    power
        Keep the engine power level as a fifth state (the book's lag; throttle then acts
        on ``d pow/dt`` only). Default ``False``: the lag is eliminated, thrust follows the
        throttle (the treatment that reproduces the published model; module docstring).
    altitude
        Keep the altitude ``h`` as a state (density and thrust vary with it).
    step_scale
        Multiplies every difference step (for convergence checks).
    """
    mode: EngineMode = "lag" if power else "static"
    A6, B6, hx, hu = jacobians(trim, mode, step_scale)
    names = list(BOOK_STATES) + (["h"] if altitude else []) + (["power"] if power else [])
    idx = [_NAME_INDEX[n] for n in names]
    B = B6[idx]
    B[:, 0] *= RAD_TO_DEG  # per deg -> per rad
    A = A6[np.ix_(idx, idx)]
    return LinearModel(A=frozen_array(A), B=frozen_array(B), states=tuple(names),
                       state_units=tuple(STATE_UNITS[i] for i in idx),
                       inputs=("elevator", "throttle"), input_units=("rad", "1"), trim=trim,
                       engine_mode=mode, state_steps=frozen_array(hx[idx]),
                       input_steps=frozen_array(hu))


def trim_linear_plant(trim: TrimPoint, *, power: bool = False, altitude: bool = False,
                      name: str = "f16_trim_linear") -> Plant:
    """The linearisation at ``trim`` as an smcsq :class:`~smcsq.models.plants.Plant`.

    States (deviations from the trim) ``[V_t (ft/s), gamma_fp (rad), q (rad/s),
    theta (rad)]`` plus ``h`` (ft) and ``power`` (percent) when asked; inputs
    ``[elevator (rad), throttle]`` (deviations). Gust injection is described by
    ``airdata`` (V_t, gamma_fp and theta indices, trim airspeed), as for the built-in
    aircraft plants.
    """
    lin = linearise(trim, power=power, altitude=altitude)
    A, B, names, units = lin.flight_path()
    t = trim
    return Plant(
        name=name, A=frozen_array(A), B=frozen_array(B), state_names=names,
        state_units=units, input_names=("elevator", "throttle"), input_units=("rad", "1"),
        airdata=AirData(airspeed=0, flight_path=1, pitch=3, trim_airspeed=t.airspeed),
        description=(
            f"Stevens & Lewis F-16 linearised at V_t = {t.airspeed:g} ft/s, h = "
            f"{t.altitude:g} ft, gamma = {math.degrees(t.flight_path_angle):g} deg, xcg = "
            f"{t.params.xcg:g} (alpha {t.alpha_deg:.4g} deg, elevator "
            f"{t.elevator_deg:.4g} deg, throttle {t.throttle:.4g}); "
            + ("power-lag state kept" if power else "power lag eliminated")
            + "; deviations from trim"))


# --- The six-degree-of-freedom model ------------------------------------------------------

SIX_DOF_STATES = ("V_t", "alpha", "beta", "phi", "theta", "psi", "p", "q", "r", "h", "power")
"""The states of :func:`linearise_six_dof`'s Jacobian (north and east feed nothing back)."""
SIX_DOF_SCALES = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1000.0, 1.0)
SIX_DOF_INPUT_SCALES = (0.1, 1.0, 1.0, 1.0)  # throttle, elevator, aileron, rudder (deg)
LONGITUDINAL_BLOCK = ("V_t", "alpha", "theta", "q")
LATERAL_BLOCK = ("beta", "phi", "p", "r")
LATERAL_INPUTS = ("aileron", "rudder")
_SIX_DOF_UNITS = {"V_t": "ft/s", "alpha": "rad", "beta": "rad", "phi": "rad", "theta": "rad",
                  "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s", "h": "ft",
                  "power": "percent", "gamma_fp": "rad"}
_SIX_DOF_INPUTS = ("throttle", "elevator", "aileron", "rudder")


@dataclass(frozen=True)
class LinearBlock:
    """A block ``d(dx)/dt = A dx + B du`` of the six-degree-of-freedom linearisation:
    the named states and inputs (deviations from the trim; surfaces **per rad**)."""

    A: Array
    B: Array
    states: tuple[str, ...]
    state_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]

    def eigenvalues(self) -> Array:
        """The eigenvalues of A, sorted by real part, then imaginary part."""
        eig = np.linalg.eigvals(self.A)
        return eig[np.lexsort((eig.imag, eig.real))]


@dataclass(frozen=True)
class SixDofLinearModel:
    """The Jacobians of the six-degree-of-freedom derivative at a trim (book units,
    surfaces per deg): ``A`` over :data:`SIX_DOF_STATES`, ``B`` over ``[throttle,
    elevator, aileron, rudder]``; the power row and column are zero with the lag
    eliminated (``engine_mode="static"``, the default, as :func:`linearise`)."""

    A: Array
    B: Array
    trim: object
    engine_mode: EngineMode
    state_steps: Array
    input_steps: Array

    def block(self, states: tuple[str, ...], inputs: tuple[str, ...]) -> LinearBlock:
        """The rows and columns of ``states`` (names of :data:`SIX_DOF_STATES`, or
        ``gamma_fp`` for ``theta - alpha``) and ``inputs``, the surfaces per rad."""
        book = [s for s in SIX_DOF_STATES]
        P = np.zeros((len(states), len(book)))
        for i, name in enumerate(states):
            if name == "gamma_fp":
                P[i, book.index("theta")], P[i, book.index("alpha")] = 1.0, -1.0
            else:
                P[i, book.index(name)] = 1.0
        if np.linalg.matrix_rank(P) < len(states):
            raise ValueError(f"the states {states} are not independent coordinates")
        # A state set smaller than the book's: the coordinates are exact only when the
        # dropped states do not feed back (rows of P span the chosen ones).
        Pinv = np.linalg.pinv(P)
        cols = [_SIX_DOF_INPUTS.index(u) for u in inputs]
        B = self.B[:, cols].copy()
        for k, u in enumerate(inputs):
            if u != "throttle":
                B[:, k] *= RAD_TO_DEG
        return LinearBlock(A=frozen_array(P @ self.A @ Pinv), B=frozen_array(P @ B),
                           states=tuple(states),
                           state_units=tuple(_SIX_DOF_UNITS[s] for s in states),
                           inputs=tuple(inputs),
                           input_units=tuple("1" if u == "throttle" else "rad"
                                             for u in inputs))

    def longitudinal(self) -> LinearBlock:
        """``[V_t, alpha, theta, q]`` with ``[elevator, throttle]`` (the book's ordering,
        as :func:`linearise`)."""
        return self.block(LONGITUDINAL_BLOCK, ("elevator", "throttle"))

    def lateral(self, psi: bool = False) -> LinearBlock:
        """``[beta, phi, p, r]`` (and ``psi`` when asked) with ``[aileron, rudder]``."""
        return self.block(LATERAL_BLOCK + (("psi",) if psi else ()), LATERAL_INPUTS)


def linearise_six_dof(trim: object, *, engine_mode: EngineMode = "static",
                      step_scale: float = 1.0) -> SixDofLinearModel:
    """Central-difference Jacobians of :func:`smcsq.f16.sixdof.state_derivative` at a
    :class:`smcsq.f16.turn.SixDofTrim` (steps as :func:`steps`: ``eps^(1/3)
    max(|x_j|, s_j)``; ``step_scale`` multiplies them)."""
    from .sixdof import state_derivative as derivative6

    x13 = np.array(trim.x, dtype=float)  # type: ignore[attr-defined]
    u0 = np.array(trim.u, dtype=float)  # type: ignore[attr-defined]
    p = trim.params  # type: ignore[attr-defined]
    index = [0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 12]  # SIX_DOF_STATES in the 13 states
    x0 = x13[index]
    hx = step_scale * EPS_CUBE_ROOT * np.maximum(np.abs(x0), SIX_DOF_SCALES)
    hu = step_scale * EPS_CUBE_ROOT * np.maximum(np.abs(u0), SIX_DOF_INPUT_SCALES)
    n = len(index)
    A = np.zeros((n, n))
    B = np.zeros((n, 4))

    def f(x: Array, u: Array) -> Array:
        return derivative6(x, u, p, engine_mode)[index]

    for j, k in enumerate(index):
        if engine_mode == "static" and k == 12:
            continue
        xp, xm = x13.copy(), x13.copy()
        xp[k] += hx[j]
        xm[k] -= hx[j]
        A[:, j] = (f(xp, u0) - f(xm, u0)) / (2.0 * hx[j])
    for j in range(4):
        up, um = u0.copy(), u0.copy()
        up[j] += hu[j]
        um[j] -= hu[j]
        B[:, j] = (f(x13, up) - f(x13, um)) / (2.0 * hu[j])
    if engine_mode == "static":
        A[-1] = 0.0
        B[-1] = 0.0
    return SixDofLinearModel(A=frozen_array(A), B=frozen_array(B), trim=trim,
                             engine_mode=engine_mode, state_steps=frozen_array(hx),
                             input_steps=frozen_array(hu))


def lateral_plant(trim: object, *, psi: bool = False, name: str = "f16_lateral") -> Plant:
    """The lateral-directional block at ``trim`` (a :class:`smcsq.f16.turn.SixDofTrim`) as
    an smcsq :class:`~smcsq.models.plants.Plant`: states (deviations) ``[beta, phi, p, r]``
    (rad, rad/s; ``psi`` too when asked), inputs ``[aileron, rudder]`` (rad). At a turning
    trim the axes are coupled; this block leaves the longitudinal states at their trim."""
    block = linearise_six_dof(trim).lateral(psi)
    t = trim
    what = ("wings level" if t.turn_rate == 0.0  # type: ignore[attr-defined]
            else f"turning at {t.turn_rate:.6g} rad/s, bank "  # type: ignore[attr-defined]
                 f"{math.degrees(t.phi):.4g} deg")  # type: ignore[attr-defined]
    return Plant(
        name=name, A=block.A, B=block.B, state_names=block.states,
        state_units=block.state_units, input_names=block.inputs,
        input_units=block.input_units,
        description=(
            f"Stevens & Lewis F-16, lateral-directional block of the six-degree-of-freedom "
            f"model linearised at V_t = {t.airspeed:g} ft/s, h = "  # type: ignore[attr-defined]
            f"{t.altitude:g} ft, xcg = {t.params.xcg:g}, {what}; "  # type: ignore[attr-defined]
            "deviations from trim"))
