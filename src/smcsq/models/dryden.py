"""Dryden continuous-turbulence forming filters for the longitudinal and vertical gust.

Implements the Dryden form of the continuous random turbulence model of MIL-F-8785C
(section 3.7.2) and its MIL-HDBK-1797 restatement, for the two components the
longitudinal aircraft model needs (design.md section 4, thesis section 4.2.3.2):

* ``u_g`` -- longitudinal gust velocity, ft/s, positive **along the flight path**;
* ``w_g`` -- vertical gust velocity, ft/s, positive **down**.

This module produces ``u_g`` and ``w_g``, and for the six-degree-of-freedom aircraft the
lateral ``v_g`` (ft/s, positive toward the right wing; :func:`lateral_filter`). Turning
them into air-relative perturbations (``dV = -u_g``, ``dalpha = -w_g / V``) and
injecting them into a plant or a measurement belongs to the disturbance/simulation
layer.

Conventions
-----------
The forming filters are driven by continuous white noise ``n(t)`` of intensity pi,
``E[n(t) n(t')] = pi * delta(t - t')`` (two-sided PSD pi), so that
``|H(j omega)|^2`` is the one-sided PSD ``Phi(omega)`` of the standard with
``integral_0^inf Phi(omega) d omega = sigma^2``. Sampling uses the exact discretisation
of the filter SDE (matrix exponential and Van Loan's integral of the process noise), so
the samples have the continuous process's statistics at any time step; the
``sqrt(pi/dt) N(0, 1)`` white-noise sequence of design.md is the Euler approximation of
the same model.

For ``u_g`` and ``w_g`` the two specifications differ only in bookkeeping: MIL-HDBK-1797
states the vertical scale length as half the MIL-F-8785C one (``L_w = h/2`` at low
altitude, 875 ft above 2000 ft) and writes ``2 L_w`` in its vertical spectrum and filter,
so the resulting spectra are identical; ``L_u``, the intensities and the longitudinal
filter are the same in both. The same holds for the lateral component ``v_g``: the handbook
states ``L_v = L_u/2`` and writes ``2 L_v`` in its filter (:func:`lateral_filter`).

Altitude bands
--------------
The scale lengths and intensities of :func:`dryden_parameters` (``h`` in ft; the
low-altitude formulas use ``max(h, 10 ft)``):

* ``h < 1000`` (low altitude):
  ``L_u = h / (0.177 + 0.000823 h)^1.2``, ``L_w = h`` (MIL-HDBK-1797: ``L_w = h/2``),
  ``sigma_w = 0.1 W20`` (W20 in ft/s), ``sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4``.
* ``h >= 2000`` (medium/high altitude, isotropic): ``L_u = L_w = 1750 ft``
  (MIL-HDBK-1797: ``L_u = 1750 ft``, ``L_w = 875 ft``) and ``sigma_u = sigma_w`` from
  the probability-of-exceedance figure of MIL-F-8785C (light 1e-2, moderate 1e-3,
  severe 1e-5), linearly interpolated in altitude; the figure ends at 80 000 ft.
* ``1000 <= h < 2000``: every one of ``sigma_u, sigma_w, L_u, L_w`` is interpolated
  linearly in altitude between its low-altitude value at 1000 ft and its
  high-altitude value at 2000 ft.

The two specifications give identical ``u_g`` and ``w_g`` spectra: MIL-HDBK-1797 halves
``L_w`` and doubles it again inside its vertical transfer function.

References
----------
.. [1] MIL-F-8785C, "Military Specification: Flying Qualities of Piloted Airplanes",
   5 November 1980, section 3.7.2 and figures 7 (high-altitude intensity vs. probability
   of exceedance), 10 and 11 (low-altitude scale lengths and intensities).
.. [2] MIL-HDBK-1797, "Department of Defense Handbook: Flying Qualities of Piloted
   Aircraft", 19 December 1997, section 4.9.
.. [3] MathWorks, Aerospace Blockset, "Dryden Wind Turbulence Model (Continuous)" and
   "(Discrete)" reference pages: side-by-side statement of both specifications.
.. [4] C. F. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 395-404, 1978.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError

__all__ = [
    "FT_PER_KNOT",
    "INTENSITY_W20_KNOTS",
    "SPECS",
    "DrydenParameters",
    "dryden_parameters",
    "forming_filters",
    "gust_series",
    "lateral_filter",
    "lateral_gust_from_normals",
    "lateral_psd",
    "psd",
]

FloatArray = NDArray[np.float64]
StateSpace = tuple[FloatArray, FloatArray, FloatArray]

FT_PER_KNOT: float = 1.6878098571011957
"""Feet per second in one knot (1852 m / 3600 s / 0.3048 m)."""

INTENSITY_W20_KNOTS: dict[str, float] = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Wind speed at 20 ft, knots, for the named low-altitude intensities (MIL-F-8785C)."""

SPECS = ("MIL-F-8785C", "MIL-HDBK-1797")
"""Accepted values of ``spec``."""

LOW_ALTITUDE_FT = 1000.0
"""Below this altitude the low-altitude (boundary-layer) rules apply."""

HIGH_ALTITUDE_FT = 2000.0
"""From this altitude up the medium/high-altitude (isotropic) rules apply."""

MIN_ALTITUDE_FT = 10.0
"""The low-altitude formulas are evaluated at ``max(h, 10 ft)``."""

HIGH_ALTITUDE_SCALE_FT = 1750.0
"""MIL-F-8785C medium/high-altitude scale length ``L_u = L_w``, ft."""

# MIL-F-8785C figure 7 (repeated in MIL-HDBK-1797): turbulence intensity (ft/s) against
# altitude (ft) for probabilities of exceedance 1e-2 (light), 1e-3 (moderate) and
# 1e-5 (severe). The figure is a graph; these are the usual digitised values, the same
# ones JSBSim (FGWinds.cpp, "Figure 7 from p. 49 of MIL-F-8785C") and the MathWorks
# blocks tabulate. Linear interpolation in altitude between rows.
_EXCEEDANCE_ALTITUDE_FT: tuple[float, ...] = (
    500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0,
    35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0,
)
_EXCEEDANCE_SIGMA_FTPS: dict[str, tuple[float, ...]] = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}
_MAX_TABLE_ALTITUDE_FT = _EXCEEDANCE_ALTITUDE_FT[-1]

# Steps longer than this many filter time constants use Q_d = P - Phi P Phi^T instead of
# Van Loan's block exponential (see _discretise).
_VAN_LOAN_MAX_EXPONENT = 1.0


def _names(options: Iterable[str]) -> str:
    return ", ".join(repr(o) for o in options)


def _real(name: str, value: Any, *, unit: str, minimum: float, strict: bool) -> float:
    """Convert ``value`` to a finite float ``>= minimum`` (``> minimum`` if ``strict``)."""
    rel = ">" if strict else ">="
    want = f"{name} must be a finite number {rel} {minimum:g} {unit}".rstrip()
    if isinstance(value, bool):
        raise InputError.single(f"{want}, got {value!r}", path=(name,))
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError.single(f"{want}, got {value!r}", path=(name,)) from None
    if not math.isfinite(x) or x < minimum or (strict and x == minimum):
        raise InputError.single(f"{want}, got {value!r}", path=(name,))
    return x


def _check_spec(spec: object) -> str:
    if spec not in SPECS:
        raise InputError.single(
            f"spec must be one of {_names(SPECS)}, got {spec!r}", path=("spec",))
    return str(spec)


@dataclass(frozen=True)
class DrydenParameters:
    """Resolved Dryden turbulence parameters for one flight condition.

    Build it with :func:`dryden_parameters`, which applies the specification's altitude
    rules; constructing it directly is allowed and validates every field.

    Parameters
    ----------
    airspeed
        True airspeed ``V``, ft/s, > 0.
    altitude
        Altitude above ground ``h``, ft, >= 0, as given (the low-altitude formulas use
        ``max(h, 10 ft)``; the stored value is not clipped).
    sigma_u, sigma_w
        RMS gust intensities of ``u_g`` and ``w_g``, ft/s, >= 0.
    length_u, length_w
        Scale lengths, ft, > 0, *as they enter the transfer functions of* ``spec``.
        For MIL-HDBK-1797 ``length_w`` is half the MIL-F-8785C value and the handbook's
        vertical filter uses ``2 length_w`` (see :func:`forming_filters`).
    spec
        ``"MIL-F-8785C"`` or ``"MIL-HDBK-1797"``; selects the transfer-function form.

    Raises
    ------
    InputError
        A field is out of range; the path is the field name.
    """

    airspeed: float
    altitude: float
    sigma_u: float
    sigma_w: float
    length_u: float
    length_w: float
    spec: str

    def __post_init__(self) -> None:
        checks = (
            ("airspeed", "ft/s", 0.0, True),
            ("altitude", "ft", 0.0, False),
            ("sigma_u", "ft/s", 0.0, False),
            ("sigma_w", "ft/s", 0.0, False),
            ("length_u", "ft", 0.0, True),
            ("length_w", "ft", 0.0, True),
        )
        for name, unit, minimum, strict in checks:
            value = _real(name, getattr(self, name), unit=unit, minimum=minimum,
                          strict=strict)
            object.__setattr__(self, name, value)
        _check_spec(self.spec)


def _low_altitude_lengths(h: float, spec: str) -> tuple[float, float]:
    """``(L_u, L_w)`` in ft below 1000 ft (MIL-F-8785C fig. 10; HDBK-1797 halves L_w)."""
    h = max(h, MIN_ALTITUDE_FT)
    length_u = h / (0.177 + 0.000823 * h) ** 1.2
    length_w = h if spec == "MIL-F-8785C" else 0.5 * h
    return length_u, length_w


def _high_altitude_lengths(spec: str) -> tuple[float, float]:
    """``(L_u, L_w)`` in ft from 2000 ft up (HDBK-1797: ``L_u = 2 L_w = 1750 ft``)."""
    if spec == "MIL-F-8785C":
        return HIGH_ALTITUDE_SCALE_FT, HIGH_ALTITUDE_SCALE_FT
    return HIGH_ALTITUDE_SCALE_FT, 0.5 * HIGH_ALTITUDE_SCALE_FT


def _low_altitude_sigmas(h: float, w20_ftps: float) -> tuple[float, float]:
    """``(sigma_u, sigma_w)`` in ft/s below 1000 ft (MIL-F-8785C fig. 11)."""
    h = max(h, MIN_ALTITUDE_FT)
    sigma_w = 0.1 * w20_ftps
    sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    return sigma_u, sigma_w


def _high_altitude_sigma(h: float, intensity: str) -> float:
    """Isotropic ``sigma_u = sigma_w`` in ft/s from the exceedance table."""
    return float(np.interp(h, _EXCEEDANCE_ALTITUDE_FT, _EXCEEDANCE_SIGMA_FTPS[intensity]))


def dryden_parameters(*, altitude: float, airspeed: float, intensity: str | None = None,
                      w20: float | None = None, sigma_u: float | None = None,
                      sigma_w: float | None = None, length_u: float | None = None,
                      length_w: float | None = None, spec: str = "MIL-F-8785C",
                      ) -> DrydenParameters:
    """Dryden scale lengths and intensities by the rules of MIL-F-8785C or MIL-HDBK-1797
    (the altitude bands of the module docstring).

    Parameters
    ----------
    altitude
        Altitude above ground, ft, >= 0.
    airspeed
        True airspeed, ft/s, > 0.
    intensity
        ``"light"``, ``"moderate"`` or ``"severe"``: W20 = 15, 30, 45 kt at low altitude
        and the 1e-2, 1e-3, 1e-5 exceedance curve at medium/high altitude.
    w20
        Wind speed at 20 ft, knots, >= 0; sets the low-altitude intensities (and takes
        precedence over the W20 of ``intensity`` there). It does not determine the
        medium/high-altitude intensity, so at or above 1000 ft ``intensity`` (or both
        sigmas) must be given too.
    sigma_u, sigma_w
        Explicit RMS intensities, ft/s, >= 0; override the computed ones. With both
        given, ``intensity`` and ``w20`` are optional.
    length_u, length_w
        Explicit scale lengths, ft, > 0, in the convention of ``spec``; override the
        computed ones.
    spec
        ``"MIL-F-8785C"`` (default) or ``"MIL-HDBK-1797"``.

    Returns
    -------
    DrydenParameters

    Raises
    ------
    InputError
        A value is out of range, a name is unknown, or the intensities are not
        determined; the path is the offending keyword, e.g. ``("altitude",)``.
    """
    h = _real("altitude", altitude, unit="ft", minimum=0.0, strict=False)
    V = _real("airspeed", airspeed, unit="ft/s", minimum=0.0, strict=True)
    spec = _check_spec(spec)
    if intensity is not None and intensity not in INTENSITY_W20_KNOTS:
        raise InputError.single(
            f"intensity must be one of {_names(INTENSITY_W20_KNOTS)}, got {intensity!r}",
            path=("intensity",))
    w20_kt = None if w20 is None else _real("w20", w20, unit="kt", minimum=0.0,
                                            strict=False)
    given = _overrides(sigma_u, sigma_w, length_u, length_w)
    # The rules' intensities are needed (and must be determined) unless both are given.
    rule = ((None, None) if given["sigma_u"] is not None and given["sigma_w"] is not None
            else _rule_sigmas(h, intensity, w20_kt))
    values = dict(zip(("sigma_u", "sigma_w", "length_u", "length_w"),
                      (*rule, *_rule_lengths(h, spec)), strict=True))
    values.update({k: v for k, v in given.items() if v is not None})
    return DrydenParameters(airspeed=V, altitude=h, spec=spec, **values)  # type: ignore[arg-type]


def _overrides(sigma_u: float | None, sigma_w: float | None, length_u: float | None,
               length_w: float | None) -> dict[str, float | None]:
    """The explicit intensities (>= 0) and scale lengths (> 0) of
    :func:`dryden_parameters`, checked (None: not given)."""
    return {
        name: None if value is None else _real(name, value, unit=unit, minimum=0.0,
                                               strict=strict)
        for name, value, unit, strict in (
            ("sigma_u", sigma_u, "ft/s", False), ("sigma_w", sigma_w, "ft/s", False),
            ("length_u", length_u, "ft", True), ("length_w", length_w, "ft", True))
    }


def _rule_lengths(h: float, spec: str) -> tuple[float, float]:
    """``(L_u, L_w)`` in ft by the altitude bands of :func:`dryden_parameters`."""
    if h < LOW_ALTITUDE_FT:
        return _low_altitude_lengths(h, spec)
    if h >= HIGH_ALTITUDE_FT:
        return _high_altitude_lengths(spec)
    frac = (h - LOW_ALTITUDE_FT) / (HIGH_ALTITUDE_FT - LOW_ALTITUDE_FT)
    lo = _low_altitude_lengths(LOW_ALTITUDE_FT, spec)
    hi = _high_altitude_lengths(spec)
    return lo[0] + frac * (hi[0] - lo[0]), lo[1] + frac * (hi[1] - lo[1])


def _rule_sigmas(h: float, intensity: str | None, w20_kt: float | None
                 ) -> tuple[float, float]:
    """``(sigma_u, sigma_w)`` by the altitude rules, or an InputError saying what is missing."""
    if intensity is None and w20_kt is None:
        raise InputError.single(
            "the gust intensity is not determined: give intensity (one of "
            f"{_names(INTENSITY_W20_KNOTS)}), w20 (knots), or both sigma_u and sigma_w",
            path=("intensity",))
    if h >= LOW_ALTITUDE_FT:
        if intensity is None:
            raise InputError.single(
                f"at altitude {h:g} ft (>= {LOW_ALTITUDE_FT:g} ft) the intensity comes from "
                "the probability-of-exceedance table, which w20 does not select: give "
                f"intensity (one of {_names(INTENSITY_W20_KNOTS)}) or both sigma_u and "
                "sigma_w", path=("intensity",))
        if h > _MAX_TABLE_ALTITUDE_FT:
            raise InputError.single(
                f"altitude must be <= {_MAX_TABLE_ALTITUDE_FT:g} ft for the MIL-F-8785C "
                f"exceedance table, got {h:g}; above it give sigma_u and sigma_w",
                path=("altitude",))
    if w20_kt is None:
        w20_kt = INTENSITY_W20_KNOTS[str(intensity)]
    w20_ftps = FT_PER_KNOT * w20_kt
    if h < LOW_ALTITUDE_FT:
        return _low_altitude_sigmas(h, w20_ftps)
    high = _high_altitude_sigma(max(h, HIGH_ALTITUDE_FT), str(intensity))
    if h >= HIGH_ALTITUDE_FT:
        return high, high
    frac = (h - LOW_ALTITUDE_FT) / (HIGH_ALTITUDE_FT - LOW_ALTITUDE_FT)
    lo_u, lo_w = _low_altitude_sigmas(LOW_ALTITUDE_FT, w20_ftps)
    return lo_u + frac * (high - lo_u), lo_w + frac * (high - lo_w)


def _vertical_time_constant(p: DrydenParameters) -> float:
    """``T_w`` in s such that the vertical filter is the MIL-F-8785C form in ``T_w``."""
    length = p.length_w if p.spec == "MIL-F-8785C" else 2.0 * p.length_w
    return length / p.airspeed


def forming_filters(p: DrydenParameters) -> tuple[StateSpace, StateSpace]:
    """Continuous-time state-space forming filters for ``u_g`` and ``w_g``.

    MIL-F-8785C::

        H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
        H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) (L_w/V) s) / (1 + (L_w/V) s)^2

    MIL-HDBK-1797 (same ``H_u``)::

        H_w(s) = sigma_w sqrt(2 L_w / (pi V)) (1 + 2 sqrt(3) (L_w/V) s) / (1 + 2 (L_w/V) s)^2

    Each is driven by white noise of intensity pi, ``E[n(t) n(t')] = pi delta(t - t')``,
    and then ``|H(j omega)|^2`` is the one-sided PSD of :func:`psd`. With
    ``T = L_w/V`` (HDBK: ``2 L_w/V``) and ``a = 1/T`` the vertical filter is realised as
    a cascade of two unit-gain first-order lags, ``x1 = n a/(s+a)``, ``x2 = x1 a/(s+a)``,
    read out as ``K (sqrt(3) x1 + (1 - sqrt(3)) x2)`` (partial fractions of
    ``(1 + sqrt(3) T s)/(1 + T s)^2``). Every ``A`` is lower triangular and Hurwitz.

    Parameters
    ----------
    p
        Turbulence parameters.

    Returns
    -------
    ((A_u, B_u, C_u), (A_w, B_w, C_w))
        Float arrays of shapes ``(n, n)``, ``(n, 1)``, ``(1, n)`` with ``n = 1`` for
        ``u`` and ``n = 2`` for ``w``; no feedthrough. Output in ft/s, time in s.
    """
    a_u = p.airspeed / p.length_u
    gain_u = p.sigma_u * math.sqrt(2.0 * p.length_u / (math.pi * p.airspeed))
    filt_u = (np.array([[-a_u]]), np.array([[a_u]]), np.array([[gain_u]]))

    T_w = _vertical_time_constant(p)
    a_w = 1.0 / T_w
    gain_w = p.sigma_w * math.sqrt(T_w / math.pi)
    root3 = math.sqrt(3.0)
    filt_w = (
        np.array([[-a_w, 0.0], [a_w, -a_w]]),
        np.array([[a_w], [0.0]]),
        np.array([[gain_w * root3, gain_w * (1.0 - root3)]]),
    )
    return filt_u, filt_w


def lateral_filter(p: DrydenParameters) -> StateSpace:
    """The forming filter of the lateral gust ``v_g`` (ft/s, positive toward the right
    wing), MIL-F-8785C's Dryden form, the vertical one's with the longitudinal scale and
    intensity::

        H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2,
        sigma_v = sigma_u, L_v = L_u.

    MIL-HDBK-1797 halves ``L_v`` and writes its filter with ``2 L_v`` (as for ``w_g``), so
    the two specifications give this same filter. Realised as the vertical filter (a
    cascade of two unit-gain lags, :func:`forming_filters`); driven by its own white noise
    of intensity pi."""
    T_v = p.length_u / p.airspeed
    a_v = 1.0 / T_v
    gain = p.sigma_u * math.sqrt(T_v / math.pi)
    root3 = math.sqrt(3.0)
    return (np.array([[-a_v, 0.0], [a_v, -a_v]]), np.array([[a_v], [0.0]]),
            np.array([[gain * root3, gain * (1.0 - root3)]]))


def lateral_psd(p: DrydenParameters, omega: ArrayLike) -> FloatArray:
    """The one-sided PSD of ``v_g`` (the convention of :func:`psd`)::

        Phi_v = sigma_u^2 (L_u / (pi V)) (1 + 3 (L_u omega / V)^2) / (1 + (L_u omega / V)^2)^2
    """
    w = _frequencies(omega)
    T_v = p.length_u / p.airspeed
    x = T_v * w
    return p.sigma_u**2 * T_v / math.pi * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2


def lateral_gust_from_normals(p: DrydenParameters, step: float, Z: FloatArray,
                              stationary: bool = True) -> FloatArray:
    """Samples of ``v_g`` at ``step`` from the standard normals ``Z`` (2, batch, N + 1),
    discretised exactly as :func:`gust_series`."""
    A, B, C = lateral_filter(p)
    return _simulate(A, B, C, step, Z, stationary)


def _frequencies(omega: ArrayLike) -> FloatArray:
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise InputError.single(
            "omega must be an array of finite frequencies >= 0 rad/s", path=("omega",)
        ) from None
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        bad = w[~(np.isfinite(w) & (w >= 0.0))].ravel()[0]
        raise InputError.single(
            f"omega must be finite and >= 0 rad/s, got {bad!r}", path=("omega",))
    return w


def psd(p: DrydenParameters, omega: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Analytic one-sided power spectral densities of ``u_g`` and ``w_g``.

    Convention: ``Phi`` is one-sided in the circular frequency ``omega`` (rad/s),
    ``integral_0^inf Phi(omega) d omega = sigma^2`` (ft/s)^2; that is,
    ``Phi(omega) = S(omega) / pi`` with ``S`` the two-sided Wiener-Khinchin density
    ``integral R(tau) exp(-j omega tau) d tau``. MIL-F-8785C::

        Phi_u = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
        Phi_w = sigma_w^2 (L_w / (pi V)) (1 + 3 (L_w omega / V)^2) / (1 + (L_w omega / V)^2)^2

    MIL-HDBK-1797 (same ``Phi_u``)::

        Phi_w = sigma_w^2 (2 L_w / (pi V)) (1 + 12 (L_w omega / V)^2) / (1 + 4 (L_w omega / V)^2)^2

    Parameters
    ----------
    p
        Turbulence parameters.
    omega
        Frequencies, rad/s, finite and >= 0, any shape.

    Returns
    -------
    (Phi_u, Phi_w)
        Arrays shaped like ``omega``, (ft/s)^2 per rad/s.

    Raises
    ------
    InputError
        ``omega`` is negative or not finite (path ``("omega",)``).
    """
    w = _frequencies(omega)
    x_u = p.length_u * w / p.airspeed
    phi_u = p.sigma_u**2 * 2.0 * p.length_u / (math.pi * p.airspeed) / (1.0 + x_u**2)
    T_w = _vertical_time_constant(p)
    x_w = T_w * w
    phi_w = p.sigma_w**2 * T_w / math.pi * (1.0 + 3.0 * x_w**2) / (1.0 + x_w**2) ** 2
    return phi_u, phi_w


def _stationary_covariance(A: FloatArray, B: FloatArray) -> FloatArray:
    """``P`` with ``A P + P A^T + pi B B^T = 0``: the filter state's stationary covariance."""
    # Not at import: smcsq.simulation.scenario imports this module.
    from scipy.linalg import solve_continuous_lyapunov

    P = solve_continuous_lyapunov(A, -np.pi * (B @ B.T))
    return 0.5 * (P + P.T)


def _discretise(A: FloatArray, B: FloatArray, step: float) -> tuple[FloatArray, FloatArray]:
    """Exact discretisation of ``dx = A x dt + B dW``, ``E[dW^2] = pi dt``, at ``step``.

    Returns ``(Phi, Q_d)``: ``x_{k+1} = Phi x_k + e_k``, ``e_k ~ N(0, Q_d)``, with
    ``Phi = exp(A h)`` and ``Q_d = integral_0^h exp(A s) pi B B^T exp(A^T s) ds`` from Van
    Loan's block exponential ``exp([[-A, pi B B^T], [0, A^T]] h)``. That block contains
    ``exp(-A h)``, whose growth costs accuracy once a step spans more than about one
    filter time constant; from there on the equivalent identity ``Q_d = P - Phi P Phi^T``
    (``P`` stationary) is used, which is accurate exactly there (``Phi P Phi^T`` is then
    small against ``P``, so nothing cancels).
    """
    from scipy.linalg import expm  # not at import: smcsq.simulation.scenario imports this module

    n = A.shape[0]
    Qc = np.pi * (B @ B.T)
    if step * float(np.max(np.abs(np.linalg.eigvals(A)))) <= _VAN_LOAN_MAX_EXPONENT:
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = -A
        M[:n, n:] = Qc
        M[n:, n:] = A.T
        F = expm(M * step)
        Phi = F[n:, n:].T
        Qd = Phi @ F[:n, n:]
    else:
        Phi = expm(A * step)
        P = _stationary_covariance(A, B)
        Qd = P - Phi @ P @ Phi.T
    return Phi, 0.5 * (Qd + Qd.T)


def _factor(Q: FloatArray) -> FloatArray:
    """Lower-triangular ``G`` with ``G G^T = Q`` for symmetric positive *semi*-definite ``Q``.

    Cholesky when ``Q`` is numerically positive definite. Otherwise (tiny steps make the
    ``w`` filter's ``Q_d`` nearly singular, a zero-variance filter makes it zero) the
    eigen-decomposition with round-off negative eigenvalues clipped to zero gives a
    square root ``S``, and the QR factorisation ``S^T = O R`` turns it into the
    triangular ``G = R^T`` (``G G^T = S O O^T S^T = S S^T``).
    """
    try:
        return np.linalg.cholesky(Q)
    except np.linalg.LinAlgError:
        lam, V = np.linalg.eigh(Q)
        S = V * np.sqrt(np.clip(lam, 0.0, None))
        return np.linalg.qr(S.T, mode="r").T


def _lower_triangular(Phi: FloatArray) -> FloatArray:
    """``Phi`` with round-off above the diagonal removed, after checking it is round-off."""
    if np.any(np.abs(np.triu(Phi, 1)) > 1e-12 * max(1.0, float(np.max(np.abs(Phi))))):
        raise RuntimeError("internal error: forming-filter transition matrix is not "
                           "lower triangular")
    return np.tril(Phi)


def _simulate(A: FloatArray, B: FloatArray, C: FloatArray, step: float,
              Z: FloatArray, stationary: bool) -> FloatArray:
    """Output samples ``y_0 .. y_N`` (batch, N+1) of one filter; ``Z`` is (n, batch, N+1).

    ``Z`` holds standard normals and is used as workspace (overwritten): ``Z[:, :, 0]``
    draws the initial state (used only if ``stationary``), ``Z[:, :, 1:]`` the process
    noise ``e_k = G z_k``. ``Phi`` and ``G`` are lower triangular, so state ``i`` obeys the
    scalar recursion ``x_i[k+1] = Phi_ii x_i[k] + d_i[k]`` with
    ``d_i[k] = sum_{j<=i} G_ij z_j[k] + sum_{j<i} Phi_ij x_j[k]``, which
    :func:`first_order_recursion` runs exactly (in blocks, no Python loop over steps) for
    the whole batch at once; feeding it ``[x_i[0], d_i[0], d_i[1], ...]`` from rest returns
    ``x_i[0..N]``.
    """
    n = A.shape[0]
    Phi, Qd = _discretise(A, B, step)
    Phi = _lower_triangular(Phi)
    G = _factor(Qd)
    if stationary:
        Z[:, :, 0] = _factor(_stationary_covariance(A, B)) @ Z[:, :, 0]
    else:
        Z[:, :, 0] = 0.0
    tmp = np.empty(Z.shape[1:])  # not touched (so not paged in) when n == 1
    # e = G z in place, last row first so that every z_j (j < i) is still unmixed.
    for i in reversed(range(n)):
        Z[i, :, 1:] *= G[i, i]
        for j in range(i):
            np.multiply(Z[j, :, 1:], G[i, j], out=tmp[:, 1:])
            Z[i, :, 1:] += tmp[:, 1:]
    states: list[FloatArray] = []
    for i in range(n):
        for j in range(i):
            np.multiply(states[j][:, :-1], Phi[i, j], out=tmp[:, 1:])
            Z[i, :, 1:] += tmp[:, 1:]
        states.append(first_order_recursion(Phi[i, i], Z[i]))
    # All recursions have run, so the states can be scaled and summed in place.
    y = states[0]
    y *= C[0, 0]
    for i in range(1, n):
        states[i] *= C[0, i]
        y += states[i]
    return y


_RECURSION_BLOCK = 64


def first_order_recursion(a: float, d: FloatArray) -> FloatArray:
    """``y[k] = a y[k-1] + d[k]`` along the last axis from rest (``y[0] = d[0]``): what
    ``scipy.signal.lfilter([1], [1, -a], d)`` computes, without importing
    ``scipy.signal`` (a second of start-up).

    In blocks of ``b`` samples, ``y[k0+j] = a^(j+1) y[k0-1] + sum_(l<=j) a^(j-l) d[k0+l]``:
    one product with the ``b x b`` Toeplitz matrix of powers of ``a`` for every block,
    then the carries block by block. ``|a| < 1`` (a stable filter) keeps every power
    bounded.
    """
    d = np.asarray(d, dtype=float)
    n = d.shape[-1]
    b = min(_RECURSION_BLOCK, n)
    nb = -(-n // b)
    lead = d.shape[:-1]
    D = np.zeros((*lead, nb * b))
    D[..., :n] = d
    D = D.reshape(*lead, nb, b)
    j = np.arange(b)
    lag = j[:, None] - j[None, :]
    T = np.where(lag >= 0, a ** np.maximum(lag, 0), 0.0)  # T[j, l] = a^(j-l), l <= j
    Y = D @ T.T  # every block from rest
    growth = a ** (j + 1)
    carry = np.zeros(lead)
    for i in range(nb):
        Y[..., i, :] += carry[..., None] * growth
        carry = Y[..., i, -1]
    return Y.reshape(*lead, nb * b)[..., :n]


def gust_series(p: DrydenParameters, n_steps: int, step: float, rng: np.random.Generator,
                batch: int | None = None, stationary: bool = True,
                ) -> tuple[FloatArray, FloatArray]:
    """Sampled Dryden gusts ``u_g(t_k)``, ``w_g(t_k)``, ``t_k = k step``, ``k = 0..n_steps``.

    The forming filters of :func:`forming_filters` are discretised exactly at ``step``
    (``Phi = exp(A h)``, process-noise covariance by Van Loan's method, factored by
    Cholesky with a semi-definite-safe eigen-decomposition fallback), so the samples are
    samples of the continuous process: variance, autocorrelation ``R(k h)`` and the
    (aliased) spectrum do not depend on ``step``, and nothing is assumed about ``step``
    relative to the filter time constants (``L_w / V`` is 0.02 s at 10 ft and 500 ft/s).

    All normal variates of the call come from a single ``rng.standard_normal`` draw of
    shape ``(3, batch, n_steps + 1)`` (``u`` uses row 0, ``w`` rows 1-2; column 0 holds
    the initial state), so the same generator state gives the same output.

    Parameters
    ----------
    p
        Turbulence parameters.
    n_steps
        Number of steps, >= 1; ``n_steps + 1`` samples are returned.
    step
        Sample interval, s, > 0.
    rng
        Random generator; advanced by the draw.
    batch
        Number of independent realisations; ``None`` returns one, as 1-D arrays.
    stationary
        ``True`` draws the initial filter state from the stationary distribution (the
        record is stationary from ``t = 0``); ``False`` starts the filters at rest, so
        ``u_g(0) = w_g(0) = 0`` and the variance builds up over a few ``L/V``.

    Returns
    -------
    (u_g, w_g)
        ft/s; shape ``(n_steps + 1,)``, or ``(batch, n_steps + 1)`` if ``batch`` is given.

    Raises
    ------
    InputError
        ``n_steps``, ``step`` or ``batch`` is out of range (path is the argument name).
    TypeError
        ``p`` is not a :class:`DrydenParameters` or ``rng`` not a ``numpy`` Generator.
    """
    if not isinstance(p, DrydenParameters):
        raise TypeError(f"p must be a DrydenParameters, got {type(p).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n_steps = _count("n_steps", n_steps)
    h = _real("step", step, unit="s", minimum=0.0, strict=True)
    n_batch = 1 if batch is None else _count("batch", batch)

    u, w = gust_from_normals(p, h, rng.standard_normal((3, n_batch, n_steps + 1)),
                             stationary)
    if batch is None:
        return u[0], w[0]
    return u, w


def gust_from_normals(p: DrydenParameters, step: float, Z: FloatArray,
                      stationary: bool = True) -> tuple[FloatArray, FloatArray]:
    """The samples of :func:`gust_series` from its standard normals ``Z`` (3, batch,
    N + 1) (used as workspace): realisations drawn from their own generators can be
    filtered together."""
    (A_u, B_u, C_u), (A_w, B_w, C_w) = forming_filters(p)
    u = _simulate(A_u, B_u, C_u, step, Z[0:1], stationary)
    w = _simulate(A_w, B_w, C_w, step, Z[1:3], stationary)
    return u, w


def _count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError.single(f"{name} must be an integer >= 1, got {value!r}",
                                path=(name,))
    return int(value)
