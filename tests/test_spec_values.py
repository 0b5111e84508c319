"""The numbers of smcsq.base: reference signals against their closed forms (and their
derivatives against central differences), the uncertain parameters' draws as the
documented transformations of numpy's streams (the seed contract of plants.csv),
frozen arrays, and the comparisons at a threshold exactly on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.base.spec import Distribution, Signal, frozen_array, whole_steps
from smcsq.base.thresholds import exceeds, reaches, whole_ratio

T = np.array([0.0, 0.3, 1.1, 2.5, 7.0])
A, W, P, C = 2.0, 3.0, 0.5, 0.7  # amplitude, rad/s, rad, offset


@pytest.mark.parametrize("kind, value, slope", [
    ("sine", lambda t: A * math.sin(W * t + P) + C, lambda t: A * W * math.cos(W * t + P)),
    ("cosine", lambda t: A * math.cos(W * t + P) + C, lambda t: -A * W * math.sin(W * t + P)),
])
def test_a_harmonic_reference_and_its_derivative(kind, value, slope):
    s = Signal(kind, amplitude=A, frequency=W, phase=P, offset=C)
    x, xdot = s.evaluate(T)
    np.testing.assert_allclose(x, [value(t) for t in T], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(xdot, [slope(t) for t in T], rtol=1e-14, atol=1e-14)
    h = 1e-5  # the derivative is the value's: central differences, error ~ h^2 A W^3
    central = (s.evaluate(T + h)[0] - s.evaluate(T - h)[0]) / (2 * h)
    np.testing.assert_allclose(xdot, central, atol=1e-8)


def test_constant_step_and_zero_references():
    t = np.array([0, 1, 2, 3])  # integer times: the values are still floats
    x, xdot = Signal("constant", offset=C).evaluate(t)
    assert x.tolist() == [C] * 4 and xdot.tolist() == [0.0] * 4
    x, xdot = Signal("step", time=2.0, value=1.5, initial=-0.5).evaluate(t)
    assert x.tolist() == [-0.5, -0.5, 1.5, 1.5]  # the value from the step's time on
    assert xdot.tolist() == [0.0] * 4
    x, xdot = Signal("zero").evaluate(t)
    assert x.dtype == xdot.dtype == np.float64 and not x.any() and not xdot.any()
    x, xdot = Signal("step", time=0.5, value=2.0).evaluate(0.5)
    assert np.ndim(x) == 0 and float(x) == 2.0 and float(xdot) == 0.0


@pytest.mark.parametrize("kind, a, b, numpy_stream", [
    ("uniform", -1.0, 3.0, lambda g, n: g.uniform(-1.0, 3.0, n)),
    ("normal", 5.0, 0.5, lambda g, n: g.normal(5.0, 0.5, n)),
    ("lognormal", 2.0, 0.3, lambda g, n: 2.0 * np.exp(g.normal(0.0, 0.3, n))),
])
def test_draws_are_the_documented_transformations_of_numpys_streams(kind, a, b,
                                                                    numpy_stream):
    n = 4000
    draws = Distribution(kind, a, b).sample(np.random.default_rng(11), n)
    np.testing.assert_array_equal(draws, numpy_stream(np.random.default_rng(11), n))
    # And their moments are the distribution's (within 4 standard errors).
    if kind == "uniform":
        assert draws.min() >= a and draws.max() < b
        mean, var = (a + b) / 2, (b - a) ** 2 / 12
    elif kind == "normal":
        mean, var = a, b ** 2
    else:
        draws = np.log(draws)  # ln X ~ N(ln a, b^2): median a
        mean, var = math.log(a), b ** 2
    assert abs(draws.mean() - mean) < 4 * math.sqrt(var / n)
    assert abs(draws.var() / var - 1.0) < 4 * math.sqrt(2.0 / n)


def test_frozen_arrays_are_read_only_float_copies():
    source = [[1, 2], [3, 4]]
    arr = frozen_array(source, ndim=2)
    assert arr.dtype == np.float64 and not arr.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        arr[0, 0] = 5.0
    base = np.arange(3.0)
    copy = frozen_array(base)
    base[0] = 9.0
    assert copy[0] == 0.0
    with pytest.raises(ValueError, match=r"expected a 1-D array, got shape \(2, 2\)"):
        frozen_array(source, ndim=1)


def test_comparisons_exactly_on_the_slack():
    # Binary-exact cases: the difference equals rtol |limit| to the last bit.
    assert not exceeds(1.5, 1.0, rtol=0.5) and exceeds(1.5 + 2 ** -50, 1.0, rtol=0.5)
    assert reaches(0.5, 1.0, rtol=0.5) and not reaches(0.5 - 2 ** -50, 1.0, rtol=0.5)
    assert whole_ratio(0.5, 1.0, rtol=0.5) == 0       # |0.5 - 0| = 0.5 max(1, 0.5)
    assert whole_ratio(1.3, 1.0, rtol=0.2) is None    # 0.3 > 0.2 max(1, 1.3) = 0.26
    assert whole_ratio(2.9, 1.0, rtol=0.05) == 3      # 0.1 <= 0.05 x 2.9 = 0.145
    assert whole_steps(0.3, 0.1) and not whole_steps(0.05, 0.1)  # at least one step
