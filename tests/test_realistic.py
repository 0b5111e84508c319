"""configs/realistic/ (issue 27): the thesis's aircraft scenarios at realistic amplitudes
with the surfaces' real limits, and reference_scale, the field the amplitude sweeps use."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16.model import F16Parameters
from smcsq.f16.trim import trim
from smcsq.files.config import load_scenario

from .conftest import CONFIGS

REALISTIC = sorted((CONFIGS / "realistic").glob("*.yaml"))
THREE_DEG = math.radians(3.0)


def test_every_thesis_aircraft_scenario_has_a_realistic_twin():
    names = {p.stem for p in REALISTIC}
    for case in ("flight_path", "throttle_only", "gust", "elevator_failure"):
        assert f"realistic_{case}" in names and f"realistic_nonlinear_{case}" in names
    # tracking of each state: the tracked-state sweeps over both plants
    for plant in ("", "_nonlinear"):
        assert (CONFIGS / "sweeps" / "realistic" / f"realistic{plant}_tracked_state.yaml").exists()


@pytest.mark.parametrize("path", REALISTIC, ids=lambda p: p.stem)
def test_realistic_amplitudes_and_the_books_servos(path):
    spec = load_scenario(path).spec
    names = spec.plant.state_names
    refs = dict(zip(names, spec.references, strict=True))
    # 3 deg of flight path and pitch, 3 deg/s of pitch rate (q_d = d theta_d / dt at
    # 1 rad/s), 3 ft/s of airspeed
    for state in ("gamma_fp", "q", "theta"):
        assert abs(refs[state].amplitude) == pytest.approx(THREE_DEG, rel=1e-4)
    assert refs["V_t"].amplitude == 3.0
    el, th = spec.actuators
    # Stevens & Lewis's servo: 20.2 rad/s lag, 60 deg/s, +-25 deg
    assert el.time_constant == pytest.approx(1 / 20.2, rel=1e-3)
    assert el.rate_limit == pytest.approx(math.radians(60.0), rel=1e-4)
    if spec.nonlinear is None:
        assert el.lower == -el.upper == pytest.approx(-math.radians(25.0), rel=1e-4)
        trim_throttle = 0.149416  # the nonlinear configs' trim (502 ft/s, 500 ft)
    else:
        point = spec.nonlinear.trim
        assert el.lower == pytest.approx(math.radians(-25.0 - point.elevator_deg), abs=1e-5)
        assert el.upper == pytest.approx(math.radians(25.0 - point.elevator_deg), abs=1e-5)
        trim_throttle = point.throttle
    # the throttle 0..1 as a deviation from its trim
    assert th.lower == pytest.approx(-trim_throttle, abs=1e-5)
    assert th.upper == pytest.approx(1.0 - trim_throttle, abs=1e-5)


def test_the_trim_behind_the_stops():
    point = trim(502.0, 500.0, 0.0, params=F16Parameters(xcg=0.30))  # the configs' xcg
    assert point.elevator_deg == pytest.approx(-1.94352, abs=1e-5)
    assert point.throttle == pytest.approx(0.149416, abs=1e-6)


def test_reference_scale_scales_the_references_and_the_initial_state(tmp_path):
    base = (CONFIGS / "realistic" / "realistic_flight_path.yaml").read_text()
    one = load_scenario(CONFIGS / "realistic" / "realistic_flight_path.yaml").spec
    path = tmp_path / "s.yaml"
    path.write_text(base + "reference_scale: 19.099\n")
    big = load_scenario(path).spec
    t = np.linspace(0.0, 5.0, 11)
    for a, b in zip(one.references, big.references, strict=True):
        np.testing.assert_allclose(b.evaluate(t)[0], 19.099 * a.evaluate(t)[0], rtol=1e-15)
        np.testing.assert_allclose(b.evaluate(t)[1], 19.099 * a.evaluate(t)[1], rtol=1e-15)
    np.testing.assert_allclose(big.x0, 19.099 * one.x0, rtol=1e-15)
    assert abs(big.references[1].amplitude) == pytest.approx(1.0, rel=1e-4)  # the thesis's
    path.write_text(base + "reference_scale: 1.0\n")
    same = load_scenario(path).spec
    assert same.references == one.references and np.array_equal(same.x0, one.x0)
    path.write_text(base + "reference_scale: 0\n")
    with pytest.raises(Exception, match="reference_scale"):
        load_scenario(path)
