"""Metrics against closed-form values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.base.spec import MetricSettings
from smcsq.simulation import metrics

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


def _trapz(t, y):
    from scipy.integrate import trapezoid

    return trapezoid(y, t, axis=0)


def test_integral_is_the_trapezoidal_rule_on_any_grid():
    rng = np.random.default_rng(3)
    y = rng.standard_normal((50, 3))
    uniform = np.linspace(1.0, 3.0, 50)
    uneven = np.sort(np.concatenate([[1.0, 3.0], rng.uniform(1.0, 3.0, 48)]))
    for t in (uniform, uneven):
        np.testing.assert_allclose(metrics.integral(t, y), _trapz(t, y), rtol=1e-12)
    # One sample: no interval, a zero integral of the right shape; the time mean is then
    # the sample itself.
    one = np.array([2.0])
    np.testing.assert_array_equal(metrics.integral(one, y[:1]), np.zeros(3))
    np.testing.assert_array_equal(metrics.time_mean(one, y[:1]), y[0])
    assert metrics.horizon(one) == 0.0 and metrics.horizon(uniform) == 2.0
    np.testing.assert_array_equal(metrics.chattering(one, y[:1]), np.zeros(3))


def test_controller_rows_against_direct_formulas():
    # Every row of one controller, recomputed from the definitions with scipy's
    # trapezoid (design notes section 6), in the documented order.
    t = np.linspace(0.5, 2.5, 201)
    T = 2.0
    ref = np.column_stack([np.sin(3 * t), np.zeros_like(t), 2 + np.cos(t)])
    y = ref + np.column_stack([0.1 * t, 0.05 * np.sin(t), -0.2 * np.ones_like(t)])
    u_cmd = np.column_stack([np.sin(5 * t), t**2 - 1.0])
    u_app = 0.5 * u_cmd
    s = np.column_stack([np.exp(-3 * (t - 0.5)), 0.3 * np.ones_like(t)])
    settings = MetricSettings(tracking_guard=0.2, sliding_band=0.05, steady_from=0.25)
    rows = metrics.controller_rows(t, y, ref, u_cmd, u_app, s, ("a", "b", "c"), ("u", "v"),
                                   settings, diverged=True, divergence_time=2.6)
    e = y - ref

    def rms(x):
        return np.sqrt(_trapz(t, x**2) / T)

    def accuracy(k):
        mag = np.abs(ref[:, k])
        keep = mag >= 0.2 * mag.max()
        return np.mean(np.abs(e[keep, k]) / mag[keep])

    expected = []
    for k, name in enumerate("abc"):
        expected += [(name, "rms_error", rms(e[:, k])),
                     (name, "iae", _trapz(t, np.abs(e[:, k]))),
                     (name, "max_abs_error", np.abs(e[:, k]).max())]
        if k != 1:  # b's reference is zero: no normalised error, no accuracy
            expected += [(name, "nrms_error", rms(e[:, k]) / rms(ref[:, k])),
                         (name, "tracking_accuracy", accuracy(k))]
    effort = [_trapz(t, np.abs(u_cmd[:, j])) / T for j in range(2)]
    applied = [_trapz(t, np.abs(u_app[:, j])) / T for j in range(2)]
    chat = [np.abs(np.diff(u_cmd[:, j])).sum() / T for j in range(2)]
    for j, name in enumerate("uv"):
        expected += [(name, "control_effort", effort[j]),
                     (name, "applied_control_effort", applied[j]),
                     (name, "chattering", chat[j]), (name, "peak_input", np.abs(u_cmd[:, j]).max())]
    expected += [("total", "control_effort", sum(effort)),
                 ("total", "applied_control_effort", sum(applied)),
                 ("total", "chattering", sum(chat)),
                 ("total", "iae", sum(_trapz(t, np.abs(e[:, k])) for k in range(3))),
                 ("total", "tracking_accuracy", accuracy(0) + accuracy(2))]
    # s1 = e^{-3 (t - 0.5)} enters the band 0.05 at t = 0.5 + ln(20)/3 (first sample after);
    # s2 = 0.3 never does. Steady part: t >= 0.5 + 0.25 T = 1.0.
    late = t >= 1.0 - 1e-12
    enter = t[np.flatnonzero(s[:, 0] > 0.05)[-1] + 1]
    assert enter == pytest.approx(0.5 + math.log(20) / 3, abs=0.01)
    steady = [np.sqrt(_trapz(t[late], s[late, i] ** 2) / (t[late][-1] - t[late][0]))
              for i in range(2)]
    for i, reach in enumerate((enter, math.inf)):
        expected += [(f"s{i + 1}", "reaching_time", reach),
                     (f"s{i + 1}", "steady_rms_s", steady[i]),
                     (f"s{i + 1}", "rms_s", rms(s[:, i]))]
    expected += [("total", "steady_rms_s", math.hypot(*steady)),
                 ("total", "diverged", 1.0), ("total", "simulated_time", T),
                 ("total", "divergence_time", 2.6)]
    assert [r[:2] for r in rows] == [r[:2] for r in expected]
    for got, want in zip(rows, expected, strict=True):
        assert got[2] == pytest.approx(want[2], rel=1e-12, abs=1e-15), got[:2]
        assert type(got[2]) is float
    # Not diverged: no divergence time; no s: no sliding rows.
    rows = metrics.controller_rows(t, y, ref, u_cmd, u_app, None, ("a", "b", "c"), ("u", "v"),
                                   settings, diverged=False, divergence_time=None)
    names = {r[:2] for r in rows}
    assert ("total", "diverged") in names and ("total", "divergence_time") not in names
    assert not any(r[0].startswith("s") for r in rows)
    assert dict(((v, m), x) for v, m, x in rows)[("total", "diverged")] == 0.0


def test_reaching_time_edges():
    t = np.linspace(0.0, 1.0, 11)
    s = np.column_stack([np.where(t < 0.35, 1.0, 0.0),    # leaves the band for good at 0.4
                         np.where(t < 0.95, 0.0, 1.0),    # outside at the last sample
                         np.full_like(t, 0.05)])          # on the band's edge: inside
    np.testing.assert_array_equal(metrics.reaching_time(t, s, 0.05), [0.4, math.inf, 0.0])
    assert metrics.reaching_time(t + 2.0, s[:, 2:], 0.05)[0] == 2.0  # the first time
    nan = np.full((t.size, 1), math.nan)
    assert metrics.reaching_time(t, nan, 0.05)[0] == math.inf  # NaN is not inside


def test_steady_rms_uses_the_last_part_of_the_run():
    t = np.linspace(0.0, 10.0, 1001)
    s = np.where(t < 5.0, 100.0, 2.0)[:, None]
    assert metrics.steady_rms(t, s, 0.5)[0] == pytest.approx(2.0, rel=1e-12)
    assert metrics.steady_rms(t, s, 0.0)[0] == pytest.approx(
        math.sqrt(_trapz(t, s[:, 0] ** 2) / 10.0), rel=1e-12)


@pytest.mark.parametrize("start", [15.0, 1e4, 4e5])
def test_the_steady_part_starts_at_the_sample_on_its_start_within_rounding(start):
    # The sample on the start, an ulp or two below it (as k dt rounds), is the first; an
    # absolute 1e-12 s allowance is below one ulp beyond 4500 s.
    dt = 0.01
    k = round(start / dt)
    t = (np.arange(2 * k + 1) * dt)
    for below in (start, np.nextafter(start, 0.0), np.nextafter(np.nextafter(start, 0.0), 0.0)):
        t[k] = below
        assert metrics._first_from(t, start) == k
    t[k] = start * (1 - 1e-8)  # ten times the allowance: no longer rounding, the next one
    assert metrics._first_from(t, start) == k + 1


def test_tracking_accuracy_guard_is_relative_to_each_peak():
    # Two columns with peaks 1 and 10: the guard 0.5 keeps |x_d| >= 0.5 and >= 5.
    x_ref = np.array([[1.0, 10.0], [0.4, 4.0], [-0.5, -5.0], [0.0, 0.0]])
    x = x_ref + np.array([[0.1, 1.0], [9.0, 9.0], [0.2, 0.5], [3.0, 3.0]])
    np.testing.assert_allclose(metrics.tracking_accuracy(x_ref, x, 0.5),
                               [(0.1 / 1.0 + 0.2 / 0.5) / 2, (1.0 / 10 + 0.5 / 5) / 2],
                               rtol=1e-14)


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


def test_windows_take_the_grid_samples_within_rounding():
    t = np.arange(101) * 0.01  # t[30] = 0.30000000000000004, t[70] = 0.7000000000000001
    np.testing.assert_array_equal(metrics._in_window(t, (0.3, 0.7)), np.arange(30, 71))
    np.testing.assert_array_equal(metrics._in_window(t, (0.0, 1.0)), np.arange(101))
    # The allowance is 1e-9 relative to the window's end (absolute below 1 s).
    assert metrics._in_window(np.array([0.0, 0.5, 1.0 + 1.5e-9]), (0.0, 1.0)).tolist() == [0, 1]
    assert metrics._in_window(np.array([0.0, 50.0, 100.0 + 5e-8]), (0.0, 100.0)).tolist() \
        == [0, 1, 2]
    assert metrics._in_window(np.array([0.0, 50.0, 100.0 + 2e-7]), (0.0, 100.0)).tolist() \
        == [0, 1]


def test_reference_statistics_cache_is_keyed_on_grid_and_guard():
    cache = metrics.reference_cache(("sine and cosine",))

    def ref(t):
        return np.column_stack([np.sin(3 * t) + 0.5, np.cos(t)])

    def same(a, b):
        np.testing.assert_array_equal(a.rms, b.rms)
        np.testing.assert_array_equal(a.weights, b.weights)
        np.testing.assert_array_equal(a.count, b.count)

    t = np.linspace(0.0, 2.0, 201)
    first = metrics._reference(t, ref(t), 0.1, cache)
    same(first, metrics.ReferenceStats(t, ref(t), 0.1))
    assert metrics._reference(t, ref(t), 0.1, cache) is first  # computed once
    # Another guard, grid length, start or end: statistics of their own.
    for t2, guard in ((t, 0.3), (np.linspace(0.0, 2.0, 401), 0.1),
                      (np.linspace(0.5, 2.0, 201), 0.1), (np.linspace(0.0, 3.0, 201), 0.1)):
        got = metrics._reference(t2, ref(t2), guard, cache)
        assert got is not first
        same(got, metrics.ReferenceStats(t2, ref(t2), guard))
    # Batched references (one per realisation) are never shared through the key.
    a, b = ref(t)[None], 2.0 * ref(t)[None]
    same(metrics._reference(t, a, 0.1, cache), metrics.ReferenceStats(t, a, 0.1))
    same(metrics._reference(t, b, 0.1, cache), metrics.ReferenceStats(t, b, 0.1))
    # Bounded: at most 64 grids are kept.
    for k in range(100):
        tk = np.linspace(0.0, 1.0 + k, 11)
        metrics._reference(tk, ref(tk), 0.1, cache)
        assert len(cache["stats"]) <= 64
    # One cache per scenario: another cache of the same references computes afresh.
    other = metrics.reference_cache(("sine and cosine",))
    assert metrics._reference(t, ref(t), 0.1, other) is not first


def test_a_scenario_scores_the_same_whatever_ran_before_it():
    # Statistics shared between scenarios made aircraft_throttle_only's nrms_error differ
    # in the 12th digit after aircraft_flight_path (same references) in one process: the
    # reference read off another loop's exosystem. Its squaring run must score exactly as
    # its own trajectory alone does.
    from smcsq.studies.runs import simulate_scenario

    from .conftest import scenario

    simulate_scenario(scenario("aircraft_flight_path"))
    spec = scenario("aircraft_throttle_only")
    out = simulate_scenario(spec)
    tr = out.trajectories["squaring"]
    from smcsq.simulation.runner import trajectory_rows

    own = trajectory_rows(spec, tr)  # its own reference, no statistics shared
    want = {(v, m): x for v, m, x in own if m in ("nrms_error", "tracking_accuracy")}
    got = {(v, m): x for _, c, v, m, x, _u in out.metrics
           if c == "squaring" and m in ("nrms_error", "tracking_accuracy")}
    assert want and got == want


def test_a_zero_reference_gives_nan_ratios_without_warnings():
    import warnings

    t = np.linspace(0.0, 1.0, 101)
    e = np.column_stack([np.sin(t), 0.1 * np.cos(t)])  # an error where x_ref = 0
    x_ref = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    u = np.ones((t.size, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = metrics._values(t, e, x_ref, u, u, None, MetricSettings())
    assert np.isnan(v["nrms_error"][1]) and np.isnan(v["tracking_accuracy"][1])
    assert v["nrms_error"][0] == pytest.approx(metrics.rms(t, e)[0], rel=1e-12)


def test_uniform_grid_detection():
    assert metrics._uniform(np.arange(101) * 0.01) == pytest.approx(0.01, rel=1e-15)
    assert metrics._uniform(np.linspace(5.0, 6.0, 11)) == pytest.approx(0.1, rel=1e-15)
    assert metrics._uniform(np.array([0.0, 1.5, 2.0, 3.0, 4.0])) is None  # first step
    assert metrics._uniform(np.array([0.0, 1.0, 2.0, 3.0, 4.5])) is None  # last step
    # Within 1e-9 of the step (relative) it is uniform; beyond, not.
    t = np.arange(11) * 1e-3
    close, far = t.copy(), t.copy()
    close[1] += 1e-13
    far[1] += 1e-11
    assert metrics._uniform(close) is not None and metrics._uniform(far) is None
    close, far = t.copy(), t.copy()
    close[-2] -= 1e-13
    far[-2] -= 1e-11
    assert metrics._uniform(close) is not None and metrics._uniform(far) is None


def test_integrals_and_means_on_short_and_uneven_grids():
    from scipy.integrate import trapezoid

    rng = np.random.default_rng(4)
    uneven = np.sort(np.concatenate([[0.0, 0.7], rng.uniform(0.0, 0.7, 30)]))
    for t in (np.array([0.0, 0.5]), np.array([2.0, 2.25, 2.5]), uneven,
              np.linspace(1.0, 1.4, 41)):
        y = rng.standard_normal((2, t.size, 3))  # a batch of two runs, three columns
        T = t[-1] - t[0]
        assert metrics.horizon(t) == pytest.approx(T, rel=1e-15)
        np.testing.assert_allclose(metrics.integral(t, y), trapezoid(y, t, axis=-2),
                                   rtol=1e-12)
        np.testing.assert_allclose(metrics.time_mean(t, y), trapezoid(y, t, axis=-2) / T,
                                   rtol=1e-12)
        np.testing.assert_allclose(metrics.rms(t, y),
                                   np.sqrt(trapezoid(y**2, t, axis=-2) / T), rtol=1e-12)
        np.testing.assert_allclose(metrics.chattering(t, y),
                                   np.abs(np.diff(y, axis=-2)).sum(axis=-2) / T, rtol=1e-12)
    # One sample (or no time): the integral is zero, means and RMS are the sample's.
    for t in (np.array([3.0]), np.array([3.0, 3.0])):
        y = rng.standard_normal((2, t.size, 3))
        assert metrics.horizon(t) == 0.0
        np.testing.assert_array_equal(metrics.time_mean(t, y), y[:, 0])
        np.testing.assert_array_equal(metrics.rms(t, y), np.abs(y[:, 0]))
        np.testing.assert_array_equal(metrics.chattering(t, y), np.zeros((2, 3)))
    y = rng.standard_normal((2, 1, 3))
    np.testing.assert_array_equal(metrics.integral(np.array([3.0]), y), np.zeros((2, 3)))


def test_reaching_time_when_only_the_last_sample_is_inside():
    t = np.linspace(0.0, 1.0, 11)
    s = np.ones((11, 1))
    s[-1] = 0.0
    assert metrics.reaching_time(t, s, 0.1)[0] == 1.0


def test_tracking_accuracy_with_one_defined_sample():
    # Only the sample at the reference's peak passes the guard: the mean is over it alone.
    x_ref = np.array([[0.01], [2.0], [0.0]])
    x = np.array([[0.0], [1.5], [0.3]])
    assert metrics.tracking_accuracy(x_ref, x, 0.5)[0] == pytest.approx(0.25, rel=1e-15)


def test_batched_metrics_are_those_of_each_realisation_alone():
    # A batch of realisations (leading axis) against one reference, and each realisation
    # against its own reference: every metric per realisation, as computed alone.
    from smcsq.base.spec import MetricSettings
    from smcsq.simulation import metrics as m

    rng = np.random.default_rng(8)
    t = np.linspace(0.0, 2.0, 201)
    x_ref = np.stack([np.sin(3 * t), 0.5 + np.cos(t)], axis=-1)  # (N, 2)
    e = rng.standard_normal((3, 201, 2)) * 0.1
    u = rng.standard_normal((3, 201, 2))
    settings = MetricSettings()
    batch = m._values(t, e, x_ref, u, u, None, settings)
    for b in range(3):
        alone = m._values(t, e[b], x_ref, u[b], u[b], None, settings)
        for name, value in alone.items():
            assert batch[name].shape == (3, *np.shape(value)), name
            np.testing.assert_allclose(batch[name][b], value, rtol=1e-12, err_msg=name)
    refs = x_ref[None] * np.array([1.0, 2.0, -0.5])[:, None, None]  # (3, N, 2)
    x = refs + e
    acc = m.tracking_accuracy(refs, x, 0.1)
    for b in range(3):
        np.testing.assert_allclose(acc[b], m.tracking_accuracy(refs[b], x[b], 0.1),
                                   rtol=1e-12)


def test_reference_statistics_of_a_negative_reference_mirror_the_positive_one():
    # max |x_d| is read as max(max x_d, -min x_d): a reference below zero throughout
    # (a descent) has the statistics of its mirror image, and one of zero rows among
    # others is left undefined without disturbing them.
    t = np.linspace(0.0, 2.0, 201)
    up = np.column_stack([1.5 + np.sin(3 * t), np.zeros_like(t), 2.0 + t])
    pos, neg = metrics.ReferenceStats(t, up, 0.3), metrics.ReferenceStats(t, -up, 0.3)
    np.testing.assert_array_equal(neg.weights, pos.weights)
    np.testing.assert_array_equal(neg.count, pos.count)
    np.testing.assert_array_equal(neg.rms, pos.rms)
    assert neg.defined.tolist() == [True, False, True]
    # Column by column, the same as each reference alone (the every-row path).
    for k in (0, 2):
        alone = metrics.ReferenceStats(t, -up[:, k:k + 1], 0.3)
        np.testing.assert_array_equal(alone.weights[0], neg.weights[k])
        assert alone.count[0] == neg.count[k]


def _read_out(t):
    """The signals of test_controller_rows_against_direct_formulas as linear maps of a
    state: z = [y, x_ref, u_cmd, u_applied, s] mixed by an orthogonal matrix Q, each
    signal's rows R Q (so R Q (Q^T z) is the signal)."""
    ref = np.column_stack([np.sin(3 * t), np.zeros_like(t), 2 + np.cos(t)])
    y = ref + np.column_stack([0.1 * t, 0.05 * np.sin(t), -0.2 * np.ones_like(t)])
    u_cmd = np.column_stack([np.sin(5 * t), t**2 - 1.0])
    u_app = 0.5 * u_cmd
    s = np.column_stack([np.exp(-3 * (t - 0.5)), 0.3 * np.ones_like(t)])
    z = np.column_stack([y, ref, u_cmd, u_app, s])
    Q = np.linalg.qr(np.random.default_rng(5).standard_normal((12, 12)))[0]
    pick = np.eye(12)
    rows = {"error": (pick[0:3] - pick[3:6]) @ Q, "u_cmd": pick[6:8] @ Q,
            "u_applied": pick[8:10] @ Q, "s": pick[10:12] @ Q}
    return z @ Q, rows, (y, ref, u_cmd, u_app, s)


@pytest.mark.parametrize("chunk", [7, 50, 64, 10_000])  # 50: a last chunk of one sample
@pytest.mark.parametrize("variant", ["all", "no s", "applied is the command"])
def test_streamed_rows_are_the_rows_of_the_signals(monkeypatch, chunk, variant):
    # Metrics read off the state samples chunk by chunk (chunks of 7 samples: every
    # boundary matters, the steady part and the last sample outside the band start
    # inside a chunk) equal controller_rows of the formed signals, which the test above
    # checks against the definitions.
    monkeypatch.setattr(metrics, "_CHUNK", chunk)
    t = np.linspace(0.5, 2.5, 201)
    z, rows, (y, ref, u_cmd, u_app, s) = _read_out(t)
    if variant == "no s":
        rows["s"], s = None, None
    if variant == "applied is the command":
        rows["u_applied"], u_app = None, u_cmd
    settings = MetricSettings(tracking_guard=0.2, sliding_band=0.05, steady_from=0.25)
    asked = []
    got = metrics.streamed_rows(t, z, rows, lambda: asked.append(1) or ref, ("a", "b", "c"),
                                ("u", "v"), settings, True, 2.6, None)
    want = metrics.controller_rows(t, y, ref, u_cmd, u_app, s, ("a", "b", "c"), ("u", "v"),
                                   settings, diverged=True, divergence_time=2.6)
    assert got is not None and asked == [1]
    assert [r[:2] for r in got] == [r[:2] for r in want]
    for g, w in zip(got, want, strict=True):
        assert g[2] == pytest.approx(w[2], rel=1e-12, abs=1e-14), g[:2]
    # With the reference's statistics cached for this grid, the reference is not read.
    cache = metrics.reference_cache("ref")
    metrics._reference(t, ref, settings.tracking_guard, cache)
    again = metrics.streamed_rows(t, z, rows, lambda: pytest.fail("read the reference"),
                                  ("a", "b", "c"), ("u", "v"), settings, True, 2.6, cache)
    assert again == got


def test_streamed_rows_leave_windows_and_uneven_grids_to_the_signals():
    t = np.linspace(0.5, 2.5, 201)
    z, rows, _ = _read_out(t)
    names = (("a", "b", "c"), ("u", "v"))
    for settings in (MetricSettings(window=(1.0, 2.0)),
                     MetricSettings(windows=(("late", (1.0, 2.5)),)),
                     MetricSettings(metric_windows=(("iae", (1.0, 2.0)),))):
        assert metrics.streamed_rows(t, z, rows, lambda: None, *names, settings, False,
                                     None, None) is None
    uneven = t ** 2
    assert metrics.streamed_rows(uneven, z, rows, lambda: None, *names, MetricSettings(),
                                 False, None, None) is None
    assert metrics.streamed_rows(t[:1], z[:1], rows, lambda: None, *names,
                                 MetricSettings(), False, None, None) is None


@pytest.mark.parametrize("name", ["msd_track_cart1", "msd_input_delay", "aircraft_gust"])
def test_a_runs_metrics_off_its_states_are_those_of_its_signals(monkeypatch, name):
    # The scenario path (simulation.trajectory_rows): metrics read off the states
    # chunk by chunk, against run_rows of the formed signals. Diverged runs, an applied
    # input that is not the command (a delayed input), a law without s, a gust.
    from smcsq.simulation import runner as simulation

    from .conftest import scenario, shortened

    spec = shortened(scenario(name), 12.0)
    prepared = simulation.prepare(spec)
    streamed = []
    original = metrics.streamed_values
    monkeypatch.setattr(metrics, "streamed_values",
                        lambda *a: streamed.append(1) or original(*a))
    for c in spec.controllers:
        tr = simulation.run_controller(prepared, c.name)[0]
        got = simulation.trajectory_rows(spec, tr)
        want = metrics.run_rows(tr.t, tr.y, tr.x_ref, tr.u_cmd, tr.u_applied, tr.s,
                                spec.plant.state_names, spec.plant.input_names,
                                spec.metrics, tr.diverged, tr.divergence_time)
        assert [r[:2] for r in got] == [r[:2] for r in want]
        for g, w in zip(got, want, strict=True):
            assert g[2] == pytest.approx(w[2], rel=1e-12, abs=1e-13), (c.name, g[:2])
    assert len(streamed) == len(spec.controllers)


@pytest.mark.parametrize("chunk", [1, 3, 10_000])
@pytest.mark.parametrize("steady_from", [0.5, 0.9, 1.0])
def test_streamed_rows_at_the_edges(monkeypatch, chunk, steady_from):
    # The edges of each metric, off the states and from the formed signals alike: s1
    # never leaves the band (reaching time t0), s2 only at the first sample (t1), s3 at
    # the last (inf); a reference defined at one sample only (a mean over one); a steady
    # part of two samples (steady_from = 0.9: the trapezoid over one step) and of one
    # (steady_from = 1); chunks of one sample.
    monkeypatch.setattr(metrics, "_CHUNK", chunk)
    t = np.linspace(2.0, 3.0, 11)
    ref = np.column_stack([np.where(np.arange(11) == 4, 2.0, 0.0), np.cos(t)])
    y = ref + np.column_stack([0.1 * t, -0.2 + 0.0 * t])
    u = np.column_stack([np.sin(7 * t), -t])
    s = np.column_stack([0.001 * t, np.where(np.arange(11) == 0, 1.0, 0.0),
                         np.where(np.arange(11) == 10, -1.0, 0.0)])
    z = np.column_stack([y, ref, u, s])
    pick = np.eye(z.shape[1])
    rows = {"error": pick[0:2] - pick[2:4], "u_cmd": pick[4:6], "u_applied": None,
            "s": pick[6:9]}
    settings = MetricSettings(tracking_guard=0.5, sliding_band=0.01, steady_from=steady_from)
    got = metrics.streamed_rows(t, z, rows, lambda: ref, ("a", "b"), ("u", "v"), settings,
                                False, None, None)
    want = metrics.controller_rows(t, y, ref, u, u, s, ("a", "b"), ("u", "v"), settings,
                                   diverged=False, divergence_time=None)
    assert got is not None and [r[:2] for r in got] == [r[:2] for r in want]
    for g, w in zip(got, want, strict=True):
        assert g[2] == pytest.approx(w[2], rel=1e-12, abs=1e-14), g[:2]
    values = {r[:2]: r[2] for r in got}
    assert values[("s1", "reaching_time")] == 2.0
    assert values[("s2", "reaching_time")] == pytest.approx(2.1)
    assert values[("s3", "reaching_time")] == math.inf
    assert values[("a", "tracking_accuracy")] == pytest.approx(abs(0.1 * t[4]) / 2.0)
    if steady_from == 0.9:
        # The trapezoidal mean square over the one step t9 .. t10: (s9^2 + s10^2) / 2.
        assert values[("s1", "steady_rms_s")] == pytest.approx(
            math.sqrt(((0.001 * t[9]) ** 2 + (0.001 * t[10]) ** 2) / 2), rel=1e-12)
        assert values[("s3", "steady_rms_s")] == pytest.approx(math.sqrt(0.5), rel=1e-12)
    if steady_from == 1.0:
        assert values[("s3", "steady_rms_s")] == 1.0  # the last sample alone


def test_the_streamed_shortcut_declines_a_run_shorter_than_two_samples():
    # One sample (a run that diverged at once) or none: no step, so no shortcut (None),
    # before anything is read.
    from smcsq.simulation import metrics

    for t in (np.array([0.0]), np.zeros(0)):
        assert metrics.streamed_values(t, np.zeros((t.size, 3)), {}, None, None) is None


def test_a_subnormal_reference_counts_as_zero_without_an_overflow():
    """A reference of peak 1e-310 (its guard threshold subnormal, 1 / threshold beyond
    the float range) has no tracking accuracy, as an identically zero one, and no
    RuntimeWarning is raised on the way; the other state's number is untouched."""
    import warnings

    from smcsq.simulation.metrics import tracking_accuracy

    t = np.linspace(0.0, 1.0, 101)
    x = np.stack([0.5 * np.sin(t), np.zeros_like(t)], axis=1)
    tiny = np.stack([np.sin(t), 1e-310 * np.sin(3 * t)], axis=1)
    zero = np.stack([np.sin(t), np.zeros_like(t)], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = tracking_accuracy(tiny, x, 0.01)
    want = tracking_accuracy(zero, x, 0.01)
    assert np.isnan(got[1]) and np.isnan(want[1])
    assert got[0] == pytest.approx(0.5) and got[0] == want[0]


def test_a_guard_threshold_of_the_smallest_normal_float_is_still_defined():
    """The rule is ``guard * max|x_d| < tiny`` counts as zero: at exactly the smallest
    normal float (peak 2 tiny, guard 0.5, both exact in binary) 1 / threshold = 2**1022
    is finite, so eq. 125 is defined -- x = 0 is a relative error of 1 at every sample;
    half that peak is below the rule and gives NaN."""
    import warnings

    from smcsq.simulation.metrics import tracking_accuracy

    tiny = np.finfo(float).tiny
    x_ref = np.array([[2 * tiny, 1.0], [-2 * tiny, 2.0], [tiny, 1.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = tracking_accuracy(x_ref, np.zeros_like(x_ref), 0.5)
        below = tracking_accuracy(x_ref / 2, np.zeros_like(x_ref), 0.5)
    # Column 0: |x_d| >= 0.5 * 2 tiny at every sample; column 1: an ordinary reference.
    assert got.tolist() == [1.0, 1.0]
    assert np.isnan(below[0]) and below[1] == 1.0
