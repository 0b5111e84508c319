"""The standard atmosphere of the Stevens & Lewis F-16 model (their ``ADC`` routine).

Source: Stevens and Lewis, *Aircraft Control and Simulation*, 2nd ed. (2003) / 3rd ed.
(2016), the air-data computer subroutine ``ADC`` of the F-16 model (Appendix A):

* ``tfac = 1 - 0.703e-5 h`` (h in ft),
* temperature ``T = 519 tfac`` degrees Rankine, held at 390 R from 35 000 ft up,
* density ``rho = 2.377e-3 tfac^4.14`` slug/ft^3 (the same power law at every altitude;
  only the temperature is held above the tropopause, as in the book),
* speed of sound ``a = sqrt(1.4 * 1716.3 T)`` ft/s, Mach ``V_t / a``,
* dynamic pressure ``qbar = rho V_t^2 / 2`` lbf/ft^2.

It is a fit to the 1976 US Standard Atmosphere (sea-level density 2.3769e-3 slug/ft^3,
temperature 518.67 R). Against the standard (computed in the tests from its defining
constants) the density is within 0.2 %, the temperature within 0.7 % and the speed of sound
within 0.4 % up to 34 000 ft; above the tropopause the temperature is right (390 R) but
the density, still ``tfac^4.14``, lies 3.2 % above the standard at 40 000 ft and 8.7 % at
50 000 ft. That is the book's model and is kept.
Cross-checked against the ``ADC`` routine in AlexS12/FlightMechanicsSimulator.jl
(``adc.f``) and the AeroBenchVVPython / archimedes ports (same constants in each).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

SEA_LEVEL_DENSITY = 2.377e-3  # slug/ft^3
TROPOPAUSE_FT = 35_000.0


def temperature(altitude: ArrayLike) -> Array:
    """Air temperature (degrees Rankine) at ``altitude`` (ft)."""
    h = np.asarray(altitude, dtype=float)
    return np.where(h >= TROPOPAUSE_FT, 390.0, 519.0 * (1.0 - 0.703e-5 * h))


def density(altitude: ArrayLike) -> Array:
    """Air density (slug/ft^3) at ``altitude`` (ft)."""
    h = np.asarray(altitude, dtype=float)
    return SEA_LEVEL_DENSITY * (1.0 - 0.703e-5 * h) ** 4.14


def speed_of_sound(altitude: ArrayLike) -> Array:
    """Speed of sound (ft/s) at ``altitude`` (ft)."""
    return np.sqrt(1.4 * 1716.3 * temperature(altitude))


def air_data(airspeed: ArrayLike, altitude: ArrayLike) -> tuple[Array, Array]:
    """Mach number and dynamic pressure (lbf/ft^2) for true airspeed (ft/s) and altitude (ft)."""
    v = np.asarray(airspeed, dtype=float)
    return v / speed_of_sound(altitude), 0.5 * density(altitude) * v * v


def air_data_one(airspeed: float, altitude: float) -> tuple[float, float]:
    """:func:`air_data` for one point (no numpy overhead)."""
    tfac = 1.0 - 0.703e-5 * altitude
    temp = 390.0 if altitude >= TROPOPAUSE_FT else 519.0 * tfac
    rho = SEA_LEVEL_DENSITY * tfac ** 4.14
    return airspeed / math.sqrt(1.4 * 1716.3 * temp), 0.5 * rho * airspeed * airspeed
