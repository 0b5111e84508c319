"""The F-16 aerodynamic tables against entries read from the book and the book's
interpolation rule (Stevens & Lewis, Aircraft Control and Simulation, Appendix A,
functions CX, CZ, CM and DAMP; data from NASA TP-1538)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16 import tables

# (alpha deg, elevator deg, value) read from the book's data statements.
CX_ENTRIES = [
    (-10, -24, -0.099),  # CX, first entry of the el = -24 row
    (45, -24, 0.166),    # CX, el = -24, last column
    (10, 0, 0.032),      # CX, el = 0 row, alpha = 10
    (20, 12, 0.087),     # CX, el = 12 row, alpha = 20
    (35, 24, 0.053),     # CX, el = 24 row, alpha = 35
    (-5, -12, -0.038),   # CX, el = -12 row, alpha = -5 (a Modelica copy has +0.038)
]
CM_ENTRIES = [
    (-10, -24, 0.205),   # CM, el = -24 row, first column
    (25, -24, 0.238),    # CM, el = -24 row, alpha = 25
    (0, 0, -0.009),      # CM, el = 0 row, alpha = 0
    (45, 0, 0.032),      # CM, el = 0 row, last column
    (15, 12, -0.102),    # CM, el = 12 row, alpha = 15
    (40, 24, -0.041),    # CM, el = 24 row, alpha = 40
]
CZ_ENTRIES = [(-10, 0.770), (5, -0.416), (20, -1.366), (35, -2.120), (45, -2.229)]
DAMP_ENTRIES = [  # (alpha, CXq, CZq, Cmq) from DAMP's rows 1, 4 and 7
    (-10, -0.267, -8.80, -7.21),
    (0, 0.308, -28.9, -5.23),
    (5, 1.34, -31.4, -5.26),
    (30, 1.50, -29.0, -6.20),
    (35, 1.49, -29.8, -6.40),
    (45, 1.21, -35.3, -6.00),
]


@pytest.mark.parametrize(("alpha", "el", "value"), CX_ENTRIES)
def test_cx_grid_entries(alpha, el, value):
    assert float(tables.cx(alpha, el)) == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize(("alpha", "el", "value"), CM_ENTRIES)
def test_cm_grid_entries(alpha, el, value):
    assert float(tables.cm(alpha, el)) == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize(("alpha", "value"), CZ_ENTRIES)
def test_cz_grid_entries_and_elevator_term(alpha, value):
    assert float(tables.cz(alpha, 0.0)) == pytest.approx(value, abs=1e-12)
    # CZ = CZ(alpha) - 0.19 el / 25 at zero sideslip.
    assert float(tables.cz(alpha, 25.0)) == pytest.approx(value - 0.19, abs=1e-12)


@pytest.mark.parametrize(("alpha", "cxq", "czq", "cmq"), DAMP_ENTRIES)
def test_damping_grid_entries(alpha, cxq, czq, cmq):
    got = [float(v) for v in tables.damping(alpha)]
    assert got == pytest.approx([cxq, czq, cmq], abs=1e-12)


def test_cmq_book_value_and_correction_at_minus_five():
    assert float(tables.damping(-5.0)[2]) == pytest.approx(-0.540)
    assert float(tables.damping(-5.0, corrected_cmq=True)[2]) == pytest.approx(-5.40)
    # Elsewhere the two columns are the same.
    a = np.array([-10.0, 0.0, 2.5, 20.0, 45.0])
    np.testing.assert_array_equal(tables.damping(a)[2], tables.damping(a, True)[2])


def test_bilinear_between_grid_points():
    # Cell centre (alpha 2.5, el -6): mean of the four corners
    # CX(0,-12) = -.040, CX(5,-12) = -.021, CX(0,0) = -.021, CX(5,0) = -.004.
    assert float(tables.cx(2.5, -6.0)) == pytest.approx((-.040 - .021 - .021 - .004) / 4)
    # One quarter along alpha on the el = 0 row of CM: -.009 + 0.25 (-.005 + .009).
    assert float(tables.cm(1.25, 0.0)) == pytest.approx(-.009 + 0.25 * 0.004)
    # CZ half-way between alpha 15 (-1.053) and 20 (-1.366).
    assert float(tables.cz(17.5, 0.0)) == pytest.approx((-1.053 - 1.366) / 2)


def test_linear_extrapolation_beyond_the_grid():
    # alpha 50: the last interval's slope continued, -2.229 + (-2.229 + 2.248).
    assert float(tables.cz(50.0, 0.0)) == pytest.approx(-2.210)
    # alpha -12: 0.770 + 0.4 (0.770 - 0.241).
    assert float(tables.cz(-12.0, 0.0)) == pytest.approx(0.770 + 0.4 * 0.529)
    # el 25 (beyond 24) on CX at alpha 0: -.076 + (1/12)(-.076 + .039).
    assert float(tables.cx(0.0, 25.0)) == pytest.approx(-.076 + (-.076 + .039) / 12)


def _book_rule_1d(table, x, x_scale, k_min, k_max, offset):
    """The book's Fortran index rule typed literally: K = INT(S) (toward zero), clamped,
    L = K + INT(SIGN(1.1, DA)), value A(K) + |DA| (A(L) - A(K))."""
    s = x_scale * x
    k = int(s)
    k = max(min(k, k_max), k_min)
    da = s - k
    step = int(math.copysign(1.1, da))
    lo = k + step
    return k + offset, lo + offset, abs(da)


def book_cx(alpha, el):
    k, l, da = _book_rule_1d(None, alpha, 0.2, -1, 8, 2)
    m, n, de = _book_rule_1d(None, el, 1 / 12, -1, 1, 2)
    a = tables.CX_TABLE
    v = a[k, m] + da * (a[l, m] - a[k, m])
    w = a[k, n] + da * (a[l, n] - a[k, n])
    return v + (w - v) * de


def test_vectorised_rule_equals_the_books_index_rule():
    rng = np.random.default_rng(3)
    alpha = rng.uniform(-20.0, 55.0, 400)
    el = rng.uniform(-30.0, 30.0, 400)
    book = np.array([book_cx(a, e) for a, e in zip(alpha, el, strict=True)])
    np.testing.assert_allclose(tables.cx(alpha, el), book, rtol=0, atol=1e-14)


def test_scalar_lookups_match_vectorised():
    rng = np.random.default_rng(4)
    alpha = rng.uniform(-15.0, 50.0, 200)
    el = rng.uniform(-28.0, 28.0, 200)
    for corrected in (False, True):
        sc = tables.ScalarTables(corrected)
        got = np.array([sc.coefficients(a, e) for a, e in zip(alpha, el, strict=True)])
        want = np.column_stack([tables.cx(alpha, el), tables.cz(alpha, el),
                                tables.cm(alpha, el), *tables.damping(alpha, corrected)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_tables_are_read_only():
    with pytest.raises(ValueError):
        tables.CX_TABLE[0, 0] = 1.0
