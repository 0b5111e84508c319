"""The F-16 engine: thrust tables, throttle gearing and the power-lag rule (Stevens &
Lewis, Appendix A, functions THRUST, TGEAR, PDOT, RTAU)."""

from __future__ import annotations

import numpy as np
import pytest

from smcsq.f16 import engine

# (altitude ft, Mach, idle, military, maximum) read from the book's THRUST data.
THRUST_ENTRIES = [
    (0, 0.0, 1060.0, 12680.0, 20000.0),
    (10000, 0.6, -710.0, 9839.0, 18910.0),   # the idle entry AeroBench has as -170
    (30000, 0.8, -247.0, 5320.0, 11115.0),
    (50000, 1.0, 700.0, 2310.0, 5057.0),
    (20000, 0.4, 345.0, 6610.0, 12250.0),
]


@pytest.mark.parametrize(("h", "mach", "idle", "mil", "mx"), THRUST_ENTRIES)
def test_thrust_grid_entries(h, mach, idle, mil, mx):
    assert float(engine.thrust(0.0, h, mach)) == pytest.approx(idle)
    assert float(engine.thrust(50.0, h, mach)) == pytest.approx(mil)
    assert float(engine.thrust(100.0, h, mach)) == pytest.approx(mx)
    # Between idle and military, and between military and maximum, linear in power.
    assert float(engine.thrust(25.0, h, mach)) == pytest.approx((idle + mil) / 2)
    assert float(engine.thrust(75.0, h, mach)) == pytest.approx((mil + mx) / 2)


def test_thrust_bilinear_in_altitude_and_mach_and_extrapolation():
    # Centre of the (0..10k ft, Mach 0.2..0.4) cell at military power.
    assert float(engine.thrust(50.0, 5000.0, 0.3)) == pytest.approx(
        (12680.0 + 9150.0 + 12610.0 + 9312.0) / 4)
    # Above 50 000 ft: the last altitude interval continued (Mach 0: 2450 -> 1400).
    assert float(engine.thrust(50.0, 55000.0, 0.0)) == pytest.approx(1400.0 - 0.5 * 1050.0)
    # Beyond Mach 1 at sea level, military: 11680 + 0.5 (11680 - 12390).
    assert float(engine.thrust(50.0, 0.0, 1.1)) == pytest.approx(11680.0 - 0.5 * 710.0)


def test_scalar_thrust_matches_vectorised():
    rng = np.random.default_rng(5)
    p = rng.uniform(0, 100, 300)
    h = rng.uniform(-1000, 55000, 300)
    m = rng.uniform(0, 1.1, 300)
    sc = engine.ScalarEngine()
    got = [sc.thrust(a, b, c) for a, b, c in zip(p, h, m, strict=True)]
    np.testing.assert_allclose(got, engine.thrust(p, h, m), rtol=1e-14, atol=1e-9)


def test_throttle_gearing():
    assert float(engine.tgear(0.0)) == 0.0
    assert float(engine.tgear(0.5)) == pytest.approx(32.47)
    assert float(engine.tgear(0.77)) == pytest.approx(64.94 * 0.77)   # military, ~50 %
    assert float(engine.tgear(1.0)) == pytest.approx(100.0)
    # The two branches meet at 0.77 to within 1.2e-3 %.
    assert abs((217.38 * 0.77 - 117.38) - 64.94 * 0.77) < 1.2e-3
    for t in (0.0, 0.3, 0.77, 0.9, 1.0):
        assert engine.tgear_one(t) == pytest.approx(float(engine.tgear(t)))


def test_rtau_rule():
    assert float(engine.rtau(10.0)) == 1.0
    assert float(engine.rtau(25.0)) == 1.0
    assert float(engine.rtau(37.5)) == pytest.approx(1.9 - 0.036 * 37.5)
    assert float(engine.rtau(50.0)) == pytest.approx(0.1)
    assert float(engine.rtau(80.0)) == pytest.approx(0.1)
    # Continuous at both breaks (the ramp meets the constant pieces).
    assert float(engine.rtau(25.0 + 1e-9)) == pytest.approx(1.0, abs=1e-9)
    assert float(engine.rtau(50.0 - 1e-9)) == pytest.approx(0.1, abs=1e-9)


@pytest.mark.parametrize(("power", "command", "rate"), [
    (10.0, 20.0, 1.0 * 10.0),                      # both below 50: target = command, rtau 1
    (20.0, 49.0, (1.9 - 0.036 * 29.0) * 29.0),     # gap 29 %: rtau from the ramp
    (10.0, 60.0, 0.1 * 50.0),                      # crossing up: target 60, gap 50 -> 0.1
    (40.0, 90.0, 1.0 * 20.0),                      # crossing up: target 60, gap 20 -> 1
    (60.0, 20.0, 5.0 * (40.0 - 60.0)),             # crossing down: target 40, rtau 5
    (60.0, 80.0, 5.0 * 20.0),                      # both above 50: rtau 5
    (30.0, 10.0, 1.0 * -20.0),                     # decreasing below 50
])
def test_power_lag_cases(power, command, rate):
    assert float(engine.power_rate(power, command)) == pytest.approx(rate)
    assert engine.power_rate_one(power, command) == pytest.approx(rate)


def test_power_lag_steady_state_is_the_gearing():
    t = np.linspace(0.0, 1.0, 41)
    np.testing.assert_array_equal(engine.power_rate(engine.tgear(t), engine.tgear(t)), 0.0)
