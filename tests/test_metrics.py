"""Metrics against closed-form values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq import metrics
from smcsq.spec import MetricSettings

T = np.linspace(0.0, 4 * math.pi, 400001)


def test_rms_of_a_sine_over_whole_periods():
    y = 3.0 * np.sin(T)[:, None]
    assert metrics.rms(T, y)[0] == pytest.approx(3.0 / math.sqrt(2.0), rel=1e-9)


def test_control_effort_is_the_time_average_of_abs_u():
    u = np.column_stack([2.0 * np.sin(T), np.full_like(T, -0.5)])
    np.testing.assert_allclose(metrics.control_effort(T, u), [4.0 / math.pi, 0.5], rtol=1e-9)


def test_effort_uses_the_time_vector_not_unit_spacing():
    # MATLAB's trapz(y) without t (the thesis's eq. 124) would scale with 1/dt.
    t = np.linspace(0.0, 2.0, 2001)
    u = np.ones((t.size, 1))
    assert metrics.control_effort(t, u)[0] == pytest.approx(1.0, rel=1e-14)


def test_chattering_index():
    t = np.linspace(0.0, 10.0, 10001)
    assert metrics.chattering(t, np.full((t.size, 1), 3.0))[0] == 0.0
    # A square wave of amplitude A and frequency f jumps by 2A, 2f times a second:
    # with the phase below, 40 jumps in (0, 10], so the index is 2A * 2f.
    A, f = 1.5, 2.0
    square = A * np.sign(np.sin(2 * math.pi * f * t + 1e-3))
    assert np.count_nonzero(np.diff(square)) == 40
    expected = (2 * A) * (2 * f)
    assert metrics.chattering(t, square[:, None])[0] == pytest.approx(expected, rel=1e-12)


def test_tracking_accuracy_guard_and_definition():
    x_ref = np.sin(T)[:, None]
    x = 0.9 * x_ref  # 10 % relative error everywhere
    assert metrics.tracking_accuracy(x_ref, x, 0.1)[0] == pytest.approx(0.1, rel=1e-12)
    # Undefined for an identically zero reference.
    assert math.isnan(metrics.tracking_accuracy(np.zeros((5, 1)), np.ones((5, 1)), 0.1)[0])
    # Near-zero-crossing samples are excluded: an offset error that would blow up
    # the ratio there stays bounded by 1 / guard.
    acc = metrics.tracking_accuracy(x_ref, x_ref + 0.01, 0.1)[0]
    assert acc < 0.01 / 0.1


def test_reaching_time_and_steady_rms():
    t = np.linspace(0.0, 10.0, 1001)
    s = np.exp(-t)[:, None]
    # |s| <= 0.01 from t = ln(100) on.
    assert metrics.reaching_time(t, s, 0.01)[0] == pytest.approx(math.log(100), abs=0.01)
    assert metrics.reaching_time(t, np.ones((t.size, 1)), 0.01)[0] == math.inf
    assert metrics.reaching_time(t, np.zeros((t.size, 1)), 0.01)[0] == 0.0
    steady = metrics.steady_rms(t, 2.0 * np.sin(2 * math.pi * t)[:, None], 0.5)[0]
    assert steady == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-6)


def test_controller_rows_layout():
    t = np.linspace(0.0, 1.0, 101)
    y = np.column_stack([t, np.zeros_like(t)])
    ref = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    u = np.ones((t.size, 1))
    rows = metrics.controller_rows(t, y, ref, u, 0.5 * u, None, ("a", "b"), ("u",),
                                   MetricSettings(), diverged=False, divergence_time=None)
    table = {(v, m): val for v, m, val in rows}
    assert table[("a", "rms_error")] == pytest.approx(math.sqrt(1 / 3), rel=1e-4)
    assert table[("a", "iae")] == pytest.approx(0.5, rel=1e-12)
    assert table[("b", "rms_error")] == 0.0
    assert ("b", "tracking_accuracy") not in table  # undefined: reference is zero
    assert table[("u", "control_effort")] == 1.0
    assert table[("u", "applied_control_effort")] == 0.5
    assert table[("total", "diverged")] == 0.0
    assert ("total", "divergence_time") not in table


def test_batch_rows_equal_each_runs_own_rows():
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 3.0, 301)
    x_ref = np.column_stack([np.sin(t), np.cos(t), np.zeros_like(t)])
    e = rng.standard_normal((4, t.size, 3)) * 0.1
    u = rng.standard_normal((4, t.size, 2))
    ua = 0.5 * u
    s = rng.standard_normal((4, t.size, 2)) * 0.02
    settings = MetricSettings(windows=(("late", (1.0, 3.0)),),
                              metric_windows=(("chattering", (0.5, 2.0)),))
    names, inputs = ("a", "b", "c"), ("u1", "u2")
    batched = metrics.batch_rows(t, e, x_ref, u, ua, s, names, inputs, settings)
    for b in range(4):
        one = metrics.run_rows(t, x_ref + e[b], x_ref, u[b], ua[b], s[b], names, inputs,
                               settings, False, None)
        assert [r[:2] for r in batched[b]] == [r[:2] for r in one]
        np.testing.assert_allclose([r[2] for r in batched[b]], [r[2] for r in one],
                                   rtol=1e-12, atol=1e-15)
