"""The six-degree-of-freedom F-16 against the book's check case, an independent
evaluation, the longitudinal model and the rigid-body identities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16 import engine, lateral, sixdof
from smcsq.f16.model import F16Parameters, state_derivative_one

from .reference_f16_sixdof import f16 as reference

# Stevens, Lewis & Johnson, Table 3.5-2: the check case of the F16 subroutine (xcg 0.4;
# angles in rad). Quoted with identical digits by FlightMechanicsSimulator.jl,
# PineTreeLabs/archimedes and jgoppert/casadi_f16.
X_352 = [500.0, 0.5, -0.2, -1.0, 1.0, -1.0, 0.7, -0.8, 0.9, 1000.0, 900.0, 10000.0, 90.0]
U_352 = [0.9, 20.0, -15.0, -20.0]
XD_352 = ["-75.23724", "-0.8813491", "-0.4759990", "2.505734", "0.3250820", "2.145926",
          "12.62679", "0.9649671", "0.5809759", "342.4439", "-266.7707", "248.1241",
          "-58.68999"]
# The same case's body accelerations (U', V', W') as archimedes quotes them (4 decimals).
UVW_352 = (100.8536, -218.3080, -437.0399)
P_352 = F16Parameters(xcg=0.4)


def last_digit(printed: str) -> float:
    """One unit in the last printed digit (7 significant digits)."""
    digits = printed.lstrip("-").replace(".", "").lstrip("0")
    value = abs(float(printed))
    return 10.0 ** (math.floor(math.log10(value)) - (len(digits) - 1))


def test_table_3_5_2_every_component():
    xd = sixdof.state_derivative(X_352, U_352, P_352)
    # The book's Fortran is single precision: +-2 units of the 7th digit is its rounding.
    for name, got, printed in zip(sixdof.STATE_NAMES, xd, XD_352, strict=True):
        assert abs(got - float(printed)) <= 3 * last_digit(printed), name
        assert got == pytest.approx(float(printed), rel=2e-6), name


def test_table_3_5_2_body_accelerations():
    xd = sixdof.state_derivative(X_352, U_352, P_352)
    vt, a, b = X_352[0], X_352[1], X_352[2]
    vtd, ad, bd = xd[0], xd[1], xd[2]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    # d/dt of U = V cos a cos b, V = V sin b, W = V sin a cos b
    udot = vtd * ca * cb - vt * sa * cb * ad - vt * ca * sb * bd
    vdot = vtd * sb + vt * cb * bd
    wdot = vtd * sa * cb + vt * ca * cb * ad - vt * sa * sb * bd
    np.testing.assert_allclose((udot, vdot, wdot), UVW_352, atol=6e-5)


@pytest.mark.parametrize(("change", "worst"), [
    ("aerobench_cl", 1e4), ("no_engine_momentum", 1e4), ("tensor_inertias", 300.0),
    ("mass_weight_over_g", 1e3)])
def test_the_check_case_rejects_the_alternatives(change, worst):
    """The book's printed case decides between the public listings (module docs)."""
    params, tables_ = P_352, None
    if change == "aerobench_cl":
        tables_ = lateral.ScalarLateral(lateral.CL_TABLE_AEROBENCH)
    elif change == "no_engine_momentum":
        params = F16Parameters(xcg=0.4, engine_momentum=0.0)
    elif change == "tensor_inertias":
        params = F16Parameters(xcg=0.4, iyy=55_814.0, inertia="tensor")
    else:
        params = F16Parameters(xcg=0.4, mass=20_500.0 / 32.17)
    f = sixdof.derivative_function(params, "lag", tables_)
    x = X_352
    d = f(x[0], x[1], x[2], x[3], x[4], x[6], x[7], x[8], x[11], x[12], *U_352)
    printed = [XD_352[i] for i in sixdof.REDUCED]
    err = max(abs(v - float(s)) / last_digit(s) for v, s in zip(d, printed, strict=True))
    assert err > worst


def random_states(rng: np.random.Generator, n: int) -> list[tuple[list[float], list[float]]]:
    out = []
    for _ in range(n):
        x = [rng.uniform(200, 900), rng.uniform(-0.2, 0.8), rng.uniform(-0.6, 0.6),
             rng.uniform(-3, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3),
             rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-1, 1),
             rng.uniform(-1e4, 1e4), rng.uniform(-1e4, 1e4), rng.uniform(0, 45_000),
             rng.uniform(0, 100)]
        u = [rng.uniform(0, 1), rng.uniform(-25, 25), rng.uniform(-21.5, 21.5),
             rng.uniform(-30, 30)]
        out.append((x, u))
    return out


@pytest.mark.parametrize("xcg", [0.25, 0.35, 0.45])
def test_against_an_independent_evaluation(xcg):
    p = F16Parameters(xcg=xcg)
    for x, u in random_states(np.random.default_rng(int(xcg * 100)), 60):
        got = sixdof.state_derivative(x, u, p)
        want, _ = reference(x, u, p)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11 * np.max(np.abs(want)))


def test_inertia_tensor_form_is_the_xpq_form():
    p = F16Parameters(xcg=0.3, inertia="tensor", iyy=55_814.0)
    for x, u in random_states(np.random.default_rng(7), 30):
        np.testing.assert_allclose(sixdof.state_derivative(x, u, p),
                                   reference(x, u, p, xpq=True)[0], rtol=1e-11, atol=1e-9)


def test_static_engine_mode():
    p = F16Parameters(xcg=0.3)
    for x, u in random_states(np.random.default_rng(8), 20):
        got = sixdof.state_derivative(x, u, p, "static")
        np.testing.assert_allclose(got, reference(x, u, p, static=True)[0], rtol=1e-11,
                                   atol=1e-9)
        assert got[sixdof.POW] == 0.0


def test_longitudinal_special_case():
    """HX = 0, lateral states and surfaces zero: the longitudinal model to 1e-12."""
    p6 = F16Parameters(xcg=0.30, engine_momentum=0.0)
    p = F16Parameters(xcg=0.30)
    rng = np.random.default_rng(3)
    for _ in range(200):
        vt, al, th = rng.uniform(200, 900), rng.uniform(-0.15, 0.7), rng.uniform(-0.5, 0.8)
        q, h, pw = rng.uniform(-0.5, 0.5), rng.uniform(0, 40_000), rng.uniform(5, 95)
        el, thtl = rng.uniform(-25, 25), rng.uniform(0, 1)
        x = [vt, al, 0.0, 0.0, th, 0.0, 0.0, q, 0.0, 0.0, 0.0, h, pw]
        for mode in ("lag", "static"):
            xd = sixdof.state_derivative(x, [thtl, el, 0.0, 0.0], p6, mode)
            ref = state_derivative_one([vt, al, th, q, h, pw], [el, thtl], p, mode)
            mine = xd[[sixdof.VT, sixdof.ALPHA, sixdof.THETA, sixdof.Q, sixdof.H,
                       sixdof.POW]]
            np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12)
            assert np.all(xd[[sixdof.BETA, sixdof.PHI, sixdof.PSI, sixdof.P, sixdof.R,
                              sixdof.EAST]] == 0.0)


def test_longitudinal_special_case_with_a_gust():
    """Wings level and v_g = 0, the gust convention is the longitudinal model's."""
    p6 = F16Parameters(xcg=0.30, engine_momentum=0.0)
    p = F16Parameters(xcg=0.30)
    x = [502.0, 0.05, 0.0, 0.0, 0.06, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 500.0, 20.0]
    xd = sixdof.state_derivative(x, [0.2, -2.0, 0.0, 0.0], p6, gust=[3.0, 0.0, -4.0])
    ref = state_derivative_one([502.0, 0.05, 0.06, 0.1, 500.0, 20.0], [-2.0, 0.2], p,
                               gust=(3.0, -4.0))
    np.testing.assert_allclose(xd[[0, 1, 4, 7, 11, 12]], ref, rtol=1e-12, atol=1e-12)


def test_gust_against_the_independent_evaluation():
    p = F16Parameters(xcg=0.35)
    rng = np.random.default_rng(12)
    for x, u in random_states(rng, 30):
        gust = tuple(rng.uniform(-20, 20, 3))
        np.testing.assert_allclose(sixdof.state_derivative(x, u, p, gust=gust),
                                   reference(x, u, p, gust=gust)[0], rtol=1e-11, atol=1e-9)


def test_gust_turns_with_the_bank():
    """Banked 90 deg, a vertical gust is seen as sideslip and a side gust as alpha."""
    v, a, b = sixdof.air_relative(500.0, 0.1, 0.02, math.pi / 2, 0.0, 0.0, -5.0)
    assert (v, a) == (500.0, pytest.approx(math.degrees(0.1)))
    assert b == pytest.approx(math.degrees(0.02 + 5.0 / 500.0))
    v, a, b = sixdof.air_relative(500.0, 0.1, 0.02, math.pi / 2, 0.0, 5.0, 0.0)
    assert a == pytest.approx(math.degrees(0.1 + 5.0 / 500.0))
    assert b == pytest.approx(math.degrees(0.02))


def test_engine_momentum_couples_the_axes():
    """The gyroscopic moment -omega x h: C4 h q and C9 h q in roll and yaw, -C7 h r in
    pitch, nothing else."""
    x = [502.0, 0.05, 0.02, 0.3, 0.05, 0.0, 0.1, 0.2, -0.15, 0.0, 0.0, 0.0, 20.0]
    u = [0.2, -2.0, 1.0, -1.0]
    with_h = sixdof.state_derivative(x, u, F16Parameters(xcg=0.3))
    without = sixdof.state_derivative(x, u, F16Parameters(xcg=0.3, engine_momentum=0.0))
    c = F16Parameters().inertia_constants()
    diff = with_h - without
    np.testing.assert_allclose(diff[[sixdof.P, sixdof.Q, sixdof.R]],
                               [c[3] * 160 * 0.2, -c[6] * 160 * -0.15, c[8] * 160 * 0.2],
                               rtol=1e-9)
    assert np.all(np.delete(diff, [sixdof.P, sixdof.Q, sixdof.R]) == 0.0)


def test_rigid_body_identities_without_aerodynamics():
    """Wing area 1e-30 ft^2: no aerodynamic force or moment. Then, with consistent
    inertias, the rotational kinetic energy and |I omega + h_e| are constant (torque-free
    body with a rotor), and d/dt (m V^2/2 + m g h) is the thrust's power T U."""
    p = F16Parameters(xcg=0.35, wing_area=1e-30, inertia="tensor", iyy=55_814.0)
    I = np.array([[p.ixx, 0, -p.ixz], [0, p.iyy, 0], [-p.ixz, 0, p.izz]])
    he = np.array([p.engine_momentum, 0.0, 0.0])
    for x, u in random_states(np.random.default_rng(11), 20):
        xd = sixdof.state_derivative(x, u, p)
        w = np.array(x[6:9])
        wd = xd[6:9]
        H = I @ w + he
        assert abs(w @ I @ wd) <= 1e-10 * abs(w @ I @ w)
        assert abs(H @ (I @ wd)) <= 1e-10 * (H @ H)
        vt, al, be, h = x[0], x[1], x[2], x[11]
        thrust = float(engine.thrust(x[12], h, vt / float(
            np.sqrt(1.4 * 1716.3 * (390.0 if h >= 35_000 else 519.0 * (1 - 0.703e-5 * h))))))
        power = thrust * vt * math.cos(al) * math.cos(be)
        assert p.mass * vt * xd[0] + p.mass * p.gravity * xd[sixdof.H] == pytest.approx(
            power, rel=1e-9, abs=1e-6)


def test_scalar_lateral_lookups_are_the_vectorised_ones():
    rng = np.random.default_rng(5)
    tab = lateral.ScalarLateral()
    for a, b, ail, rdr in zip(rng.uniform(-14, 49, 300), rng.uniform(-38, 38, 300),
                              rng.uniform(-25, 25, 300), rng.uniform(-32, 32, 300),
                              strict=True):
        s = (a + 10.0) / 5.0
        i = min(max(math.floor(s), 0), 10)
        got = tab.coefficients(i, s - i, b, ail, rdr)
        want = [float(v) for v in lateral.coefficients(a, b, ail, rdr)]
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(tab.damping_at(i, s - i),
                                   [float(v) for v in lateral.lateral_damping(a)],
                                   rtol=1e-14, atol=1e-15)


def test_lateral_tables_read_as_printed():
    a = np.arange(-10.0, 46.0, 5.0)
    assert np.all(lateral.cl(a, 0.0) == 0.0) and np.all(lateral.cn(a, 0.0) == 0.0)
    np.testing.assert_array_equal(lateral.cl(a, 12.3), -lateral.cl(a, -12.3))
    np.testing.assert_array_equal(lateral.cn(a, 7.0), -lateral.cn(a, -7.0))
    # the entries where public listings disagree: the book's values
    assert lateral.cl(25.0, 10.0) == -0.037 and lateral.cl(25.0, -10.0) == 0.037
    assert lateral.signed_beta(lateral.DNDA_TABLE, 35.0, -20.0) == 0.015
    assert lateral.signed_beta(lateral.DLDR_TABLE, 30.0, -10.0) == -0.002
    assert lateral.lateral_damping(45.0)[1] == -2.27  # CYp
    assert float(lateral.cy(1.0, 20.0, 30.0)) == pytest.approx(-0.02 + 0.021 + 0.086)
