"""The book's atmosphere (ADC) against the 1976 US Standard Atmosphere, computed here from
the standard's defining constants (not from the code under test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16 import atmosphere

FT = 0.3048
SLUG_PER_FT3 = 515.378818  # kg/m^3
R_AIR = 287.05287          # J/(kg K)
G0 = 9.80665
EARTH_RADIUS = 6_356_766.0  # m (for geopotential altitude)


def standard_atmosphere(h_ft: float) -> tuple[float, float, float]:
    """(temperature R, density slug/ft^3, speed of sound ft/s) of US Std 1976 below 20 km."""
    z = h_ft * FT
    h = EARTH_RADIUS * z / (EARTH_RADIUS + z)  # geopotential
    if h <= 11_000.0:
        T = 288.15 - 0.0065 * h
        p = 101_325.0 * (T / 288.15) ** (G0 / (0.0065 * R_AIR))
    else:
        T = 216.65
        p11 = 101_325.0 * (T / 288.15) ** (G0 / (0.0065 * R_AIR))
        p = p11 * math.exp(-G0 * (h - 11_000.0) / (R_AIR * T))
    rho = p / (R_AIR * T)
    return T * 1.8, rho / SLUG_PER_FT3, math.sqrt(1.4 * R_AIR * T) / FT


def test_sea_level_values():
    temp, rho, a = standard_atmosphere(0.0)
    assert temp == pytest.approx(518.67) and rho == pytest.approx(2.3769e-3, rel=1e-4)
    assert float(atmosphere.density(0.0)) == 2.377e-3
    assert float(atmosphere.temperature(0.0)) == 519.0
    assert float(atmosphere.speed_of_sound(0.0)) == pytest.approx(math.sqrt(1.4 * 1716.3 * 519))
    assert float(atmosphere.speed_of_sound(0.0)) == pytest.approx(a, rel=5e-4)


@pytest.mark.parametrize("h", [0.0, 5000.0, 10000.0, 20000.0, 30000.0, 34000.0])
def test_troposphere_within_a_fraction_of_a_percent(h):
    T, rho, a = standard_atmosphere(h)
    assert float(atmosphere.density(h)) == pytest.approx(rho, rel=2e-3)
    assert float(atmosphere.temperature(h)) == pytest.approx(T, rel=7e-3)
    assert float(atmosphere.speed_of_sound(h)) == pytest.approx(a, rel=4e-3)


@pytest.mark.parametrize(("h", "density_excess"), [(40000.0, 0.032), (50000.0, 0.087)])
def test_above_the_tropopause_temperature_held_density_power_law_kept(h, density_excess):
    # The book holds T = 390 R (standard 389.97 R) but keeps tfac^4.14 for the density,
    # which then lies above the standard by the documented 3.2 % (40 kft) / 8.7 % (50 kft).
    T, rho, _ = standard_atmosphere(h)
    assert float(atmosphere.temperature(h)) == 390.0
    assert float(atmosphere.temperature(h)) == pytest.approx(T, rel=2e-4)
    assert float(atmosphere.density(h)) / rho - 1 == pytest.approx(density_excess, abs=3e-3)


def test_air_data_mach_and_dynamic_pressure():
    mach, qbar = atmosphere.air_data(502.0, 0.0)
    assert float(qbar) == pytest.approx(0.5 * 2.377e-3 * 502.0**2)
    assert float(qbar) == pytest.approx(299.5, abs=0.05)  # the book's "qbar = 300 psf"
    assert float(mach) == pytest.approx(502.0 / math.sqrt(1.4 * 1716.3 * 519.0))
    rng = np.random.default_rng(1)
    v, h = rng.uniform(100, 1000, 50), rng.uniform(0, 50000, 50)
    got = np.array([atmosphere.air_data_one(a, b) for a, b in zip(v, h, strict=True)])
    np.testing.assert_allclose(got, np.column_stack(atmosphere.air_data(v, h)), rtol=1e-14)
