"""No comparison on a floating-point boundary: the rule of smcsq.base.thresholds, and the
validations and limits that use it, each tested 1e-6 (relative) either side of its
threshold, on it, and a few ulps from it (as another machine or a decimal input rounds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import smcsq
from smcsq.base.errors import InputError
from smcsq.base.spec import SimulationSettings, whole_steps
from smcsq.base.thresholds import (
    REL_TOL,
    exceeds,
    inversion_rtol,
    reaches,
    shown_beyond,
    whole_ratio,
)
from smcsq.files.config.scenario import SimulationModel

from .conftest import assert_rejected

ULPS_UP, ULPS_DOWN = 1 + 4e-16, 1 - 4e-16  # about two ulps


@pytest.mark.parametrize("limit", [0.05, 1e3, 1e-12, -2.0])
def test_exceeds_and_reaches_treat_a_value_within_rounding_as_the_limit(limit):
    up = np.nextafter(np.nextafter(limit, math.inf), math.inf)
    down = np.nextafter(np.nextafter(limit, -math.inf), -math.inf)
    for v in (limit, up, down):
        assert not exceeds(v, limit) and reaches(v, limit)
    above, below = limit + 1e-6 * abs(limit), limit - 1e-6 * abs(limit)
    assert exceeds(above, limit) and reaches(above, limit)
    assert not exceeds(below, limit) and not reaches(below, limit)
    assert not exceeds(math.nan, limit) and not reaches(math.nan, limit)
    assert exceeds(math.inf, limit) and not exceeds(-math.inf, limit)


def test_whole_ratio_accepts_a_relative_1e_9_and_returns_the_integer():
    assert 0.3 / 0.1 != 3 and whole_ratio(0.3, 0.1) == 3
    assert 0.7 / 0.1 != 7 and whole_ratio(0.7, 0.1) == 7
    assert whole_ratio(0.3 * (1 + 1e-6), 0.1) is None
    assert whole_ratio(0.3 * (1 - 1e-6), 0.1) is None
    assert whole_ratio(0.3 * (1 + 1e-12), 0.1) == 3
    # Relative: at a ratio of 1e7 an ulp of the ratio is 1.9e-9, more than an absolute 1e-9.
    big = np.nextafter(1e7, math.inf)
    assert big - 1e7 > 1e-9 and whole_ratio(big, 1.0) == 10_000_000
    assert whole_ratio(0.04, 0.1) is None and whole_ratio(0.0, 0.1) == 0
    assert whole_ratio(1.0, 0.0) is None and whole_ratio(math.nan, 1.0) is None


def test_inversion_rtol_is_a_hundred_times_the_rounding_of_an_inversion():
    assert inversion_rtol(1.0) == REL_TOL
    assert inversion_rtol(1e8) == pytest.approx(100 * 2.0 ** -52 * 1e8)
    assert inversion_rtol(1e12) > 1e-3


# --- the grid: t_final / dt, the internal step, delays and sample times ---------------

@pytest.mark.parametrize("t_final, dt, ok", [
    (0.3, 0.1, True), (0.7, 0.1, True),          # 2.9999999999999996, 6.999999999999999
    (0.3, 0.1 * (1 + 1e-6), False), (0.3, 0.1 * (1 - 1e-6), False),
    (10.5, 2.1e-6, True),  # 5e6 samples, the limit: 10.5 / 2.1e-6 = 5000000.000000001
    (10.5 + 2.1e-6, 2.1e-6, False),  # 5e6 + 1 samples
])
def test_horizon_is_a_whole_number_of_samples_within_rounding(t_final, dt, ok):
    if ok:
        SimulationModel(t_final=t_final, dt=dt)
    else:
        with pytest.raises(ValueError, match=r"whole multiple|too many"):
            SimulationModel(t_final=t_final, dt=dt)


@pytest.mark.parametrize("factor, k", [(1.0, 3), (ULPS_UP, 3), (ULPS_DOWN, 3),
                                       (1 + 1e-6, 3), (1 - 1e-6, 4)])
def test_internal_step_is_dt_over_the_smallest_k_within_max_step(factor, k):
    # dt / max_step = 3 (within rounding) gives k = 3; 1e-6 less max_step needs k = 4.
    settings = SimulationSettings(t_final=1.0, dt=1e-3, max_step=1e-3 / 3 * factor)
    assert settings.internal_step == 1e-3 / k


@pytest.mark.parametrize("tau, h, ok", [
    (0.3, 0.1, True), (0.3 * ULPS_UP, 0.1, True), (0.3 * (1 + 1e-6), 0.1, False),
    (0.3 * (1 - 1e-6), 0.1, False), (0.05, 0.1, False), (0.1, 0.1, True),
])
def test_a_delay_is_a_whole_number_of_steps_within_rounding(tau, h, ok):
    assert whole_steps(tau, h) == ok


DELAYED = """\
plant: {model: mass_spring_damper}
controllers: [squaring]
design: {Q: {track: cart3_pos}, R: 10.0, gamma: 20.0}
simulation: {t_final: 0.9, dt: 0.001}
"""


def test_a_delay_equal_to_the_run_by_a_decimal_sum_is_refused(tmp_path):
    # 0.7 + 0.2 = 0.8999999999999999 < 0.9: it is the whole run all the same.
    assert 0.7 + 0.2 < 0.9
    assert_rejected(tmp_path, DELAYED + "input_delay: 0.7\nactuators: {u1: {delay: 0.2}}\n",
                    "actuators.u1.delay", "not shorter than the run")
    path = tmp_path / "ok.yaml"
    path.write_text(DELAYED + "input_delay: 0.7\nactuators: {u1: {delay: 0.199}}\n")
    assert smcsq.load(path).spec.actuators[0].delay == pytest.approx(0.899)


FAILURE = """\
plant: {model: thesis_longitudinal}
design: {Q: {track: gamma_fp}, R: [0.01, 1000.0], gamma: 20.0}
simulation: {t_final: 0.9, dt: 0.001}
actuators: {elevator: {effectiveness: {scale: 0.0, onset: 0.7}}}
"""


def test_a_switch_at_the_end_of_the_run_by_a_decimal_sum_is_refused(tmp_path):
    text = FAILURE + ("controllers: [{law: squaring, reconfigure: {detection_delay: 0.2, "
                      "auto: true}}]\n")
    assert_rejected(tmp_path, text, "controllers[0].reconfigure.detection_delay",
                    "not before the end of the run")
    path = tmp_path / "ok.yaml"
    path.write_text(text.replace("detection_delay: 0.2", "detection_delay: 0.1999"))
    assert smcsq.load(path).spec.controllers[0].reconfigure.detection_delay == 0.1999


# --- what the numerics resolve: products of inputs against a limit -------------------

RESOLVED = """\
plant: {model: mass_spring_damper}
controllers: [squaring]
design: {Q: {track: cart3_pos}, R: 10.0, gamma: 20.0}
simulation: {t_final: 0.1, dt: 0.001}
"""


@pytest.mark.parametrize("factor, ok", [(1.0, True), (ULPS_UP, True), (1 + 1e-6, False),
                                        (1 - 1e-6, True)])
def test_rate_limit_per_internal_step_limit(tmp_path, factor, ok):
    # rate_limit * h against MAX_RATE_PER_STEP = 1e3, with h = 1e-3: the limit is 1e6.
    text = RESOLVED + f"actuators: {{u1: {{rate_limit: {1e6 * factor!r}}}}}\n"
    if ok:
        path = tmp_path / "s.yaml"
        path.write_text(text)
        smcsq.load(path)
    else:
        assert_rejected(tmp_path, text, "actuators.u1.rate_limit", "not resolved")


@pytest.mark.parametrize("factor, ok", [(1.0, True), (ULPS_DOWN, True), (1 - 1e-6, False),
                                        (1 + 1e-6, True)])
def test_lag_time_constant_limit(tmp_path, factor, ok):
    # time_constant against MIN_LAG_STEPS * h = 1e-6 * 1e-3.
    text = RESOLVED + f"actuators: {{u1: {{time_constant: {1e-9 * factor!r}}}}}\n"
    if ok:
        path = tmp_path / "s.yaml"
        path.write_text(text)
        smcsq.load(path)
    else:
        assert_rejected(tmp_path, text, "actuators.u1.time_constant", "not resolved")


@pytest.mark.parametrize("factor, ok", [(1.0, True), (ULPS_UP, True), (1 + 1e-6, False),
                                        (1 - 1e-6, True)])
def test_initial_state_against_the_divergence_threshold(tmp_path, factor, ok):
    # Judged as the integrators judge a divergence: within rounding of the threshold is
    # not beyond it (SimulationSettings.divergence_bound).
    text = RESOLVED.replace("dt: 0.001}", "dt: 0.001, divergence_threshold: 0.3}")
    text += f"initial_state: {{cart1_pos: {0.3 * factor!r}}}\n"
    path = tmp_path / "s.yaml"
    path.write_text(text)
    if ok:
        smcsq.load(path)
    else:
        with pytest.raises(InputError, match=r"exceeds simulation\.divergence_threshold"):
            smcsq.load(path)


def test_shown_beyond_gives_six_digits_or_as_many_as_it_takes_to_leave_the_bound():
    # Six significant digits when they already differ from every bound (not repr's 16,
    # not fewer); more when six would read as a bound: the first count whose text
    # differs, exactly the digits given.
    assert shown_beyond(1 / 3, 0.5) == "0.333333"
    assert shown_beyond(2 / 3, 0.0, 1.0) == "0.666667"
    assert shown_beyond(50000.00001, 50000.0) == "50000.00001"
    assert shown_beyond(90.0000001, -90.0, 90.0) == "90.0000001"
    assert shown_beyond(0.1999999999, 0.2, 0.5) == "0.1999999999"  # the lower bound
    # A value on its bound (no count of digits tells them apart) falls back to %g.
    assert shown_beyond(0.2, 0.2) == "0.2"
    # Not finite: as Python writes it.
    assert [shown_beyond(v, 0.0, 1.0) for v in (math.inf, -math.inf, math.nan)] == [
        "inf", "-inf", "nan"]
