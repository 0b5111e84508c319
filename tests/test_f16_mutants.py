"""The parts of the F-16 modules (smcsq.f16) that only the six-degree-of-freedom and
nonlinear-loop tests reached: the inertia constants against Euler's equations solved by
numpy, the vectorised gust path, the air-relative range check against the named one,
and the six-degree-of-freedom linearisation against the longitudinal model's (the
mutation survivors of mutation/results/f16.json)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16 import atmosphere
from smcsq.f16.linearise import (
    LATERAL_BLOCK,
    SIX_DOF_STATES,
    lateral_plant,
    linearise,
    linearise_six_dof,
    trim_linear_plant,
)
from smcsq.f16.model import (
    BOOK_INERTIA_CONSTANTS,
    DATA_RANGE,
    RAD_TO_DEG,
    F16Parameters,
    air_relative_in_range,
    data_range_violation,
    state_derivative,
    state_derivative_one,
)
from smcsq.f16.trim import trim
from smcsq.f16.turn import trim_six_dof

P30 = F16Parameters(xcg=0.3)


def _euler_rates(params: F16Parameters, w: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """Body-rate derivatives from I w' = M - w x I w (the inertia matrix inverted by
    numpy; no engine momentum)."""
    inertia = np.array([[params.ixx, 0.0, -params.ixz], [0.0, params.iyy, 0.0],
                        [-params.ixz, 0.0, params.izz]])
    return np.linalg.solve(inertia, moments - np.cross(w, inertia @ w))


def _rates_from_constants(c, w, moments):
    """Stevens & Lewis eq. (1.4-...) in the constants C1 ... C9."""
    p, q, r = w
    L, M, N = moments
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = c
    return np.array([(c1 * r + c2 * p) * q + c3 * L + c4 * N,
                     c5 * p * r - c6 * (p * p - r * r) + c7 * M,
                     (c8 * p - c2 * r) * q + c4 * L + c9 * N])


@pytest.mark.parametrize("inertias", [{}, {"ixx": 12000.0, "iyy": 50000.0, "izz": 70000.0,
                                           "ixz": -1500.0}])
def test_the_tensor_constants_are_eulers_equations(inertias):
    params = F16Parameters(inertia="tensor", **inertias)
    c = params.inertia_constants()
    assert len(c) == 9
    rng = np.random.default_rng(11)
    for _ in range(5):
        w = rng.normal(0.0, 1.0, 3)
        moments = rng.normal(0.0, 1e4, 3)
        np.testing.assert_allclose(_rates_from_constants(c, w, moments),
                                   _euler_rates(params, w, moments), rtol=1e-12, atol=1e-15)


def test_the_book_constants_are_its_printed_ones_with_c7_from_iyy():
    c = F16Parameters(iyy=40000.0).inertia_constants()
    expected = list(BOOK_INERTIA_CONSTANTS)
    expected[6] = 1.0 / 40000.0
    assert c == tuple(expected)
    # the printed digits are the tabulated inertias' constants to 2e-3 (C1: -0.770
    # printed, -0.7712 formed)
    np.testing.assert_allclose(F16Parameters().inertia_constants(),
                               F16Parameters(inertia="tensor").inertia_constants(), rtol=2e-3)


def test_the_vectorised_gust_is_the_scalar_one_and_a_tailwind_keeps_the_trim():
    t = trim(502.0, 500.0, 0.0, params=P30)
    rng = np.random.default_rng(2)
    x = np.array(t.x) + rng.normal(0.0, 1.0, (4, 6)) * [5.0, 0.02, 0.02, 0.05, 50.0, 2.0]
    u = np.array(t.u) + rng.normal(0.0, 1.0, (4, 2)) * [1.0, 0.05]
    g = rng.normal(0.0, 10.0, (4, 2))
    batch = state_derivative(x, u, P30, "lag", gust=g)
    for i in range(4):
        np.testing.assert_allclose(batch[i], state_derivative_one(x[i], u[i], P30, "lag",
                                                                   tuple(g[i])),
                                   rtol=1e-12, atol=1e-12)
    # 20 ft/s faster over the ground in a 20 ft/s tailwind: the trim's air data
    xw = np.array(t.x)
    xw[0] += 20.0
    xd = state_derivative(xw, t.u, P30, "static", gust=[20.0, 0.0])
    np.testing.assert_allclose(xd[[0, 1, 3]], 0.0, atol=1e-9)
    # a vertical gust w_g acts as the angle of attack alpha - w_g / V_t
    w_g = 10.0
    xa = np.array(t.x)
    xa[1] += w_g / xa[0]
    a = state_derivative(xa, t.u, P30, "static", gust=[0.0, w_g])
    assert np.abs(a[[0, 3]]).max() < 1e-9  # the trim's forces and moment


def _points(rng, n):
    lows = [DATA_RANGE[1][2], DATA_RANGE[2][2], DATA_RANGE[3][2], DATA_RANGE[5][2]]
    highs = [DATA_RANGE[1][3], DATA_RANGE[2][3], DATA_RANGE[3][3], DATA_RANGE[5][3]]
    for _ in range(n):
        vt = rng.uniform(-50.0, 1300.0)
        a_deg, el, h, thr = (rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
                             for lo, hi in zip(lows, highs, strict=True))
        u_g, w_g = rng.normal(0.0, 30.0, 2) if rng.uniform() < 0.5 else (0.0, 0.0)
        yield vt, math.radians(a_deg), h, el, thr, u_g, w_g


def test_the_air_relative_range_check_is_the_named_one():
    rng = np.random.default_rng(4)
    inside = outside = 0
    for point in _points(rng, 3000):
        vt, alpha, h, _el, _thr, u_g, w_g = point
        got = air_relative_in_range(*point)
        violation = data_range_violation(*point)
        assert (got is None) == (violation is not None), (point, violation)
        if got is None:
            outside += 1
            continue
        inside += 1
        v_air = vt - u_g
        assert got[0] == pytest.approx(v_air, rel=1e-15)
        assert got[1] == pytest.approx(math.degrees(alpha - w_g / vt), rel=1e-14)
        assert got[2] == pytest.approx(v_air / atmosphere.speed_of_sound_one(h), rel=1e-14)
    assert inside > 300 and outside > 300


def test_the_air_relative_range_includes_its_bounds_and_excludes_non_finite():
    h = 1000.0
    a = atmosphere.speed_of_sound_one(h)
    lo, hi = (math.radians(b) for b in DATA_RANGE[1][2:])
    el_lo, el_hi = DATA_RANGE[2][2:]
    for args in [(500.0, lo, h, el_lo, 0.0), (500.0, hi, h, el_hi, 1.0),
                 (500.0, 0.1, 0.0, 0.0, 0.5), (500.0, 0.1, DATA_RANGE[3][3], 0.0, 0.5),
                 (a * DATA_RANGE[4][3], 0.1, h, 0.0, 0.5)]:
        assert air_relative_in_range(*args) is not None, args
        assert data_range_violation(*args) is None, args
    for args in [(0.0, 0.1, h, 0.0, 0.5), (-1.0, 0.1, h, 0.0, 0.5),
                 (math.nan, 0.1, h, 0.0, 0.5), (500.0, math.nan, h, 0.0, 0.5),
                 (500.0, 0.1, math.nan, 0.0, 0.5), (500.0, 0.1, h, math.nan, 0.5),
                 (500.0, 0.1, h, 0.0, math.nan), (500.0, 0.1, h, 0.0, 0.5, 501.0, 0.0),
                 (a * DATA_RANGE[4][3] * 1.0001, 0.1, h, 0.0, 0.5)]:
        assert air_relative_in_range(*args) is None, args


# --- the six-degree-of-freedom linearisation -------------------------------------------

@pytest.fixture(scope="module")
def level():
    six = trim_six_dof(502.0, 500.0, 0.0, params=P30)
    return six, linearise_six_dof(six)


def test_its_longitudinal_block_is_the_longitudinal_models_linearisation(level):
    six, lin6 = level
    three = linearise(trim(502.0, 500.0, 0.0, params=P30))
    block = lin6.longitudinal()
    assert block.states == three.states == ("V_t", "alpha", "theta", "q")
    assert block.inputs == ("elevator", "throttle") and block.input_units == ("rad", "1")
    scale = np.abs(three.A).max(axis=0)
    np.testing.assert_allclose(block.A, three.A, atol=1e-6 * scale.max())
    np.testing.assert_allclose(block.B, three.B, rtol=1e-6, atol=1e-9)
    # and in the flight-path coordinates of the plant the laws are designed on
    plant = trim_linear_plant(six.longitudinal())
    fp = lin6.block(("V_t", "gamma_fp", "q", "theta"), ("elevator", "throttle"))
    np.testing.assert_allclose(fp.A, plant.A, atol=1e-6 * np.abs(plant.A).max())
    np.testing.assert_allclose(fp.B, plant.B, rtol=1e-6, atol=1e-9)
    assert fp.state_units == ("ft/s", "rad", "rad/s", "rad")


def test_wings_level_the_axes_decouple_and_the_static_engine_has_no_power_state(level):
    _, lin6 = level
    A = np.asarray(lin6.A)
    assert A.shape == (11, 11) and np.asarray(lin6.B).shape == (11, 4)
    lon = [SIX_DOF_STATES.index(s) for s in ("V_t", "alpha", "theta", "q", "h")]
    lat = [SIX_DOF_STATES.index(s) for s in LATERAL_BLOCK]
    # but for the engine rotor's gyroscopic terms: q' = ... + C7 (M - h_eng r) and
    # r' = ... + C9 (N + h_eng q)
    c = P30.inertia_constants()
    iq, ir = SIX_DOF_STATES.index("q"), SIX_DOF_STATES.index("r")
    assert A[iq, ir] == pytest.approx(-c[6] * P30.engine_momentum, rel=1e-6)
    assert A[ir, iq] == pytest.approx(c[8] * P30.engine_momentum, rel=1e-6)
    uncoupled = A.copy()
    uncoupled[iq, ir] = uncoupled[ir, iq] = 0.0
    assert np.abs(uncoupled[np.ix_(lon, lat)]).max() < 1e-6 * np.abs(A).max()
    assert np.abs(uncoupled[np.ix_(lat, lon)]).max() < 1e-6 * np.abs(A).max()
    assert not np.asarray(lin6.A)[-1].any() and not np.asarray(lin6.A)[:, -1].any()
    assert not np.asarray(lin6.B)[-1].any()
    # the surfaces per deg, the throttle per unit: aileron and rudder move the lateral
    # states only, the elevator and throttle the longitudinal ones
    B = np.asarray(lin6.B)
    assert np.abs(B[np.ix_(lat, [0, 1])]).max() < 1e-6 * np.abs(B).max()
    assert np.abs(B[np.ix_(lon, [2, 3])]).max() < 1e-6 * np.abs(B).max()


def test_the_lag_engine_keeps_the_power_state_as_the_longitudinal_models(level):
    six, _ = level
    lin6 = linearise_six_dof(six, engine_mode="lag")
    three = linearise(trim(502.0, 500.0, 0.0, params=P30), power=True, altitude=True)
    idx = [SIX_DOF_STATES.index(s) for s in three.states]
    A6 = np.asarray(lin6.A)[np.ix_(idx, idx)]
    np.testing.assert_allclose(A6, three.A, atol=1e-6 * np.abs(three.A).max())
    B6 = np.asarray(lin6.B)[np.ix_(idx, [1, 0])]  # elevator (per deg), throttle
    B3 = np.array(three.B)
    B3[:, 0] /= RAD_TO_DEG
    np.testing.assert_allclose(B6, B3, rtol=1e-6, atol=1e-9)
    assert np.asarray(lin6.A)[-1, -1] < 0  # the power lag
    assert lin6.engine_mode == "lag"


def test_the_lateral_block_and_plant(level):
    six, lin6 = level
    A, B = np.asarray(lin6.A), np.asarray(lin6.B)
    lat = [SIX_DOF_STATES.index(s) for s in LATERAL_BLOCK]
    block = lin6.lateral()
    np.testing.assert_array_equal(block.A, A[np.ix_(lat, lat)])
    np.testing.assert_allclose(block.B, B[np.ix_(lat, [2, 3])] * RAD_TO_DEG, rtol=1e-15)
    assert block.states == ("beta", "phi", "p", "r") and block.inputs == ("aileron", "rudder")
    assert block.state_units == ("rad", "rad", "rad/s", "rad/s")
    assert block.input_units == ("rad", "rad")
    with_psi = lin6.lateral(psi=True)
    assert with_psi.states[-1] == "psi" and with_psi.A.shape == (5, 5)
    eig = block.eigenvalues()
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(np.linalg.eigvals(
        block.A)), rtol=1e-12)
    assert list(eig.real) == sorted(eig.real)
    plant = lateral_plant(six)
    np.testing.assert_allclose(plant.A, block.A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(plant.B, block.B, rtol=1e-12, atol=1e-15)
    assert plant.state_names == block.states and plant.input_names == block.inputs
    assert "wings level" in plant.description and "V_t = 502 ft/s" in plant.description


def test_dependent_states_are_refused(level):
    _, lin6 = level
    with pytest.raises(ValueError, match="not independent coordinates"):
        lin6.block(("alpha", "theta", "gamma_fp"), ("elevator",))


def test_the_differences_converge(level):
    six, lin6 = level
    finer = linearise_six_dof(six, step_scale=0.25)
    A, Af = np.asarray(lin6.A), np.asarray(finer.A)
    np.testing.assert_allclose(A, Af, atol=1e-5 * np.abs(A).max())
    np.testing.assert_allclose(np.asarray(finer.state_steps), 0.25 * np.asarray(
        lin6.state_steps), rtol=1e-15)


# --- the tables, the engine and the atmosphere ------------------------------------------

def test_the_tables_are_read_only():
    from smcsq.f16 import engine, tables

    for table in (tables.CX_TABLE, tables.CM_TABLE, tables.CZ_ALPHA, tables.CMQ,
                  tables.CMQ_CORRECTED, engine.THRUST_IDLE, engine.THRUST_MILITARY,
                  engine.THRUST_MAXIMUM):
        assert table.dtype == np.float64 and not table.flags.writeable
        with pytest.raises(ValueError):
            table[0] = 0.0
    # the engine's tables are [altitude index, Mach index]: sea level, Mach 0 first
    assert engine.THRUST_IDLE.shape == (6, 6) and engine.THRUST_IDLE[0, 0] == 1060.0
    assert engine.THRUST_IDLE[1, 0] == 670.0 and engine.THRUST_IDLE[0, 1] == 635.0


def test_vectorised_and_scalar_tables_agree_beyond_the_grid():
    from smcsq.f16 import tables

    plain, corrected = tables.ScalarTables(), tables.ScalarTables(True)
    for a in (-14.0, -10.0, -7.5, -5.0, 0.3, 22.5, 44.0, 45.0, 48.0, 55.0):
        for e in (-30.0, -24.0, -13.0, 0.0, 7.0, 24.0, 28.0):
            vec = tables.coefficients(a, e)
            np.testing.assert_allclose([float(v) for v in vec], plain.coefficients(a, e),
                                       rtol=1e-13, atol=1e-15)
            vec_c = tables.coefficients(a, e, True)
            np.testing.assert_allclose([float(v) for v in vec_c], corrected.coefficients(a, e),
                                       rtol=1e-13, atol=1e-15)
            assert float(vec[1]) == pytest.approx(float(tables.cz(a, e)), rel=1e-13, abs=1e-15)
    # the book's Cmq(-5 deg) as printed (-0.540) by default; the corrected -5.40 on request
    assert float(tables.coefficients(-5.0, 0.0)[5]) == -0.540
    assert float(tables.coefficients(-5.0, 0.0, True)[5]) == -5.40
    assert tables.ScalarTables().coefficients(-5.0, 0.0)[5] == -0.540


def test_integer_arguments_are_floats():
    from smcsq.f16 import atmosphere, engine, tables

    assert type(atmosphere.speed_of_sound_one(1000)) is float
    assert atmosphere.speed_of_sound_one(1000) == atmosphere.speed_of_sound_one(1000.0)
    assert type(atmosphere.speed_of_sound_one(np.float32(1000.0))) is float
    for f in (atmosphere.temperature, atmosphere.density, atmosphere.speed_of_sound):
        np.testing.assert_array_equal(f([0, 20000, 40000]), f([0.0, 20000.0, 40000.0]))
    np.testing.assert_array_equal(engine.tgear([0, 1]), engine.tgear([0.0, 1.0]))
    np.testing.assert_array_equal(engine.rtau([0, 30, 60]), engine.rtau([0.0, 30.0, 60.0]))
    np.testing.assert_array_equal(engine.power_rate([10, 60], [30, 70]),
                                  engine.power_rate([10.0, 60.0], [30.0, 70.0]))
    np.testing.assert_array_equal(engine.thrust([20, 70], [0, 10000], [0, 1]),
                                  engine.thrust([20.0, 70.0], [0.0, 10000.0], [0.0, 1.0]))
    for a, e in ((-10, -24), (5, 3), (45, 24)):
        np.testing.assert_array_equal(np.array(tables.coefficients(a, e)),
                                      np.array(tables.coefficients(float(a), float(e))))
        assert float(tables.cz(a, e)) == float(tables.cz(float(a), float(e)))
    x, u = [500, 0, 0, 0, 1000, 50], [-2, 1]
    np.testing.assert_array_equal(state_derivative(x, u, P30, "lag"),
                                  state_derivative(np.array(x, float), np.array(u, float),
                                                   P30, "lag"))
    np.testing.assert_array_equal(state_derivative(x, u, P30, "lag", gust=[3, 1]),
                                  state_derivative(x, u, P30, "lag", gust=[3.0, 1.0]))


def test_the_power_lag_at_its_breakpoints_is_the_books():
    from smcsq.f16 import engine

    # RTAU: 1 up to a gap of 25 %, 0.1 from 50 %, linear between
    assert engine.rtau(25.0) == 1.0 and engine.rtau(50.0) == 0.1
    assert engine.rtau(37.5) == pytest.approx(1.9 - 0.036 * 37.5)
    # PDOT at the military-power switch of the command and of the power (50 %)
    for power, command in ((40.0, 50.0), (50.0, 40.0), (50.0, 60.0), (45.0, 49.0)):
        assert float(engine.power_rate(power, command)) == pytest.approx(
            engine.power_rate_one(power, command), rel=1e-15)
    # command 50 with power 40: the target is 60 %, the gap 20 (rtau 1)
    assert float(engine.power_rate(40.0, 50.0)) == 20.0
    # power 50 with command 40: the target is 40 %, at 5 / s
    assert float(engine.power_rate(50.0, 40.0)) == -50.0


def test_the_cmq_correction_reaches_the_vectorised_equations():
    t = trim(502.0, 500.0, 0.0, params=P30)
    p = F16Parameters(xcg=0.3, cmq_corrected=True)
    x = np.array(t.x)
    x[1] = np.radians(-6.0)  # between -10 and 0 deg, where Cmq(-5) counts
    x[3] = 0.2
    vec = state_derivative(x, t.u, p, "lag")
    np.testing.assert_allclose(vec, state_derivative_one(x, t.u, p, "lag"), rtol=1e-12,
                               atol=1e-12)
    assert abs(vec[3] - state_derivative(x, t.u, P30, "lag")[3]) > 1e-3


# --- the data range ---------------------------------------------------------------------

def test_the_data_range_violation_in_detail():
    assert data_range_violation(0.5, 0.1, 0.0) is None  # still air by default
    v = data_range_violation(0.5, 0.1, 0.0, u_g=1.0)
    assert (v.variable, v.value, v.unit, v.low, v.high) == ("V_t", -0.5, "ft/s", 0.0, math.inf)
    v = data_range_violation(0.0, 0.1, 0.0, u_g=-5.0)  # the inertial airspeed is 0
    assert v.variable == "V_t" and v.value == 5.0
    v = data_range_violation(1.0, 0.1, 0.0, u_g=1.0)  # the air-relative one is 0
    assert v.variable == "V_t" and v.value == 0.0
    assert data_range_violation(500.0, 0.1, 0.0, -25.0, 0.0) is None  # bounds included
    assert data_range_violation(500.0, 0.1, 50000.0, 25.0, 1.0) is None
    v = data_range_violation(500.0, 0.1, 0.0, -25.5)
    assert (v.variable, v.value, v.unit, v.low, v.high) == ("elevator", -25.5, "deg", -25.0,
                                                            25.0)
    # a vertical gust moves the angle of attack the tables see: alpha - w_g / V_t
    v = data_range_violation(500.0, 0.0, 0.0, w_g=100.0)
    assert v.variable == "alpha" and v.value == pytest.approx(math.degrees(-0.2))
    assert data_range_violation(500.0, 0.0, 0.0, w_g=-100.0) is None  # 11.5 deg
    v = data_range_violation(500.0, 0.0, 0.0, w_g=-500.0)
    assert v.variable == "alpha" and v.value == pytest.approx(math.degrees(1.0))


def test_violations_in_words():
    v = data_range_violation(500.0, 0.1, 0.0, -25.5)
    assert str(v) == "elevator = -25.5 deg is outside the data range -25 to 25 deg"
    m = data_range_violation(1300.0, 0.1, 0.0)
    # no unit: no double space (the text ends with the empty unit's space)
    assert "  " not in str(m)
    assert str(m).rstrip() == (f"mach = {1300.0 / atmosphere.speed_of_sound_one(0.0):.6g} is "
                               "outside the data range 0 to 1")
    s = data_range_violation(-1.0, 0.1, 0.0)
    assert str(s) == "V_t = -1 ft/s is outside the data range 0 to inf ft/s"


def test_envelope_violation_reads_one_state_input_and_gust():
    from smcsq.f16.model import envelope_violation

    x = np.array([500.0, 0.1, 0.0, 0.0, 1000.0, 20.0])
    assert envelope_violation(x) is None
    assert envelope_violation(x, [26.0, 0.5]).variable == "elevator"
    assert envelope_violation(x, [0.0, 1.5]).variable == "throttle"
    assert envelope_violation(x, [0.0, 0.5], [0.0, 200.0]).variable == "alpha"
    v = envelope_violation(x, None, [600.0, 0.0])
    assert v.variable == "V_t" and v.value == -100.0
    for bad in ((np.zeros(5), None, None), (x, np.zeros(3), None), (x, None, np.zeros(3)),
                (x, np.zeros((1, 2)), None)):
        with pytest.raises(ValueError, match="one state"):
            envelope_violation(*bad)


def test_inside_envelope_broadcasts_states_inputs_and_gusts():
    from smcsq.f16.model import inside_envelope

    rng = np.random.default_rng(12)
    x = np.column_stack([rng.uniform(-10, 1200, 12), np.radians(rng.uniform(-15, 50, 12)),
                         np.zeros(12), np.zeros(12), rng.uniform(-1000, 52000, 12),
                         np.full(12, 20.0)]).reshape(3, 4, 6)
    u = np.column_stack([rng.uniform(-30, 30, 4), rng.uniform(-0.2, 1.2, 4)])  # (4, 2)
    g = rng.normal(0.0, 40.0, (3, 1, 2))
    got = inside_envelope(x, u, g)
    assert got.shape == (3, 4) and got.dtype == bool
    for i in range(3):
        for j in range(4):
            want = data_range_violation(x[i, j, 0], x[i, j, 1], x[i, j, 4], u[j, 0], u[j, 1],
                                        g[i, 0, 0], g[i, 0, 1]) is None
            assert got[i, j] == want
    no_u = inside_envelope(x)
    assert no_u.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert no_u[i, j] == (data_range_violation(x[i, j, 0], x[i, j, 1],
                                                       x[i, j, 4]) is None)
    assert got.any() and not got.all()
    one = inside_envelope(x[0, 0], u[0], g[0, 0])
    assert one.shape == () and bool(one) == bool(got[0, 0])
    assert inside_envelope([500, 0, 0, 0, 0, 0], [0, 0]).dtype == bool


# --- the longitudinal linearisation -----------------------------------------------------

def test_steps_and_jacobians_defaults():
    from smcsq.f16.linearise import EPS_CUBE_ROOT, INPUT_SCALES, STATE_SCALES, jacobians, steps

    t = trim(502.0, 500.0, 0.0, params=P30)
    x, u = np.array(t.x), np.array(t.u)
    hx, hu = steps(x, u)
    np.testing.assert_array_equal(hx, EPS_CUBE_ROOT * np.maximum(np.abs(x), STATE_SCALES))
    np.testing.assert_array_equal(hu, EPS_CUBE_ROOT * np.maximum(np.abs(u), INPUT_SCALES))
    np.testing.assert_allclose(steps(x, u, 3.0)[1], 3.0 * hu, rtol=1e-15)
    A, B, hx1, hu1 = jacobians(t)
    np.testing.assert_array_equal(hx1, hx)
    np.testing.assert_array_equal(hu1, hu)
    assert not A[:, 5].any() and not A[5].any()  # static engine: no power state
    A2, B2, *_ = jacobians(t, "static", 1.0)
    np.testing.assert_array_equal(A, A2)
    np.testing.assert_array_equal(B, B2)


def test_the_trim_linear_plant_describes_itself():
    t = trim(502.0, 500.0, 0.0, params=P30)
    plant = trim_linear_plant(t)
    assert plant.state_names == ("V_t", "gamma_fp", "q", "theta")
    ad = plant.airdata
    assert (ad.airspeed, ad.flight_path, ad.pitch, ad.trim_airspeed) == (0, 1, 3, 502.0)
    assert plant.description.endswith("; power lag eliminated; deviations from trim")
    full = trim_linear_plant(t, power=True, altitude=True)
    assert full.state_names == ("V_t", "gamma_fp", "q", "theta", "h", "power")
    assert full.state_units == ("ft/s", "rad", "rad/s", "rad", "ft", "percent")
    assert full.description.endswith("; power-lag state kept; deviations from trim")
    alt = trim_linear_plant(t, altitude=True)
    assert alt.state_names == ("V_t", "gamma_fp", "q", "theta", "h")
    assert alt.state_units[-1] == "ft"


def test_the_trim_as_a_dict():
    t = trim(502.0, 500.0, 0.0, params=P30)
    assert t.as_dict() == {
        "V_t_ft_s": 502.0, "altitude_ft": 500.0, "gamma_rad": 0.0, "xcg": 0.3,
        "alpha_rad": t.alpha, "alpha_deg": math.degrees(t.alpha),
        "theta_rad": t.theta, "theta_deg": math.degrees(t.theta),
        "elevator_deg": t.elevator_deg, "elevator_rad": math.radians(t.elevator_deg),
        "throttle": t.throttle, "power_percent": t.power, "mach": t.mach,
        "qbar_lbf_ft2": t.qbar, "residual": t.residual}


# --- the trim's refusals ----------------------------------------------------------------

def _lift_numbers(h, gamma=0.0, params=P30):
    from smcsq.f16 import engine, tables

    cz_max = float(np.abs(tables.CZ_ALPHA).max()) + 0.19  # CZ's table and the elevator's
    thrust = float(engine.THRUST_MAXIMUM.max()) * math.sin(math.radians(45.0))
    weight = params.mass * params.gravity * math.cos(gamma)
    rho = float(atmosphere.density(h))
    v_min = math.sqrt((weight - thrust) / (0.5 * rho * params.wing_area * cz_max))
    return cz_max, thrust, weight, v_min


HEAVY = F16Parameters(xcg=0.3, mass=1.5 / 1.57e-3)


@pytest.mark.parametrize("h, gamma, params", [(0.0, 0.0, P30), (30000.0, 0.0, P30),
                                              (20000.0, 0.3, HEAVY)])
def test_a_speed_too_slow_for_any_lift_is_refused_naming_the_least_speed(h, gamma, params):
    from smcsq.base.errors import InputError

    cz_max, thrust, weight, v_min = _lift_numbers(h, gamma, params)
    vt = 0.9 * v_min
    qbar = 0.5 * float(atmosphere.density(h)) * vt * vt
    with pytest.raises(InputError) as exc:
        trim(vt, h, gamma, params=params)
    (problem,) = exc.value.problems
    assert problem.path == ("vt",)
    assert problem.message == (
        f"V_t = {vt:g} ft/s is too slow to trim at {h:g} ft: the tables' largest normal force "
        f"(|CZ| <= {cz_max:.3g} at {qbar:.3g} lbf/ft^2) and full thrust at alpha 45 deg "
        f"({thrust:.6g} lbf upwards) cannot carry the weight ({weight:.6g} lbf); trims need "
        f"V_t above about {v_min:.3g} ft/s there")
    # just above the least speed the lift check lets it through (the trim may still fail)
    try:
        trim(1.01 * v_min, h, gamma, params=params)
    except InputError as err:
        assert "too slow to trim" not in str(err)


@pytest.mark.parametrize("args, limits", [
    ((50.0, 0.0, 0.0), "elevator = 25 deg, alpha = 45 deg"),
    ((200.0, 30000.0, 0.0), "throttle = 1"),
])
def test_no_trim_names_the_limits_the_solver_stopped_at(args, limits):
    from smcsq.base.errors import InputError

    with pytest.raises(InputError) as exc:
        trim(*args, params=P30)
    message = exc.value.problems[0].message
    vt, h, gamma = args
    assert message.startswith(f"no trim found for V_t = {vt:g} ft/s, h = {h:g} ft, gamma = "
                              f"{math.degrees(gamma):g} deg, xcg = 0.3: residual ")
    assert message.endswith(f"; the solver stopped at the limit of {limits}. The condition "
                            "needs controls or alpha outside the tables' range (throttle "
                            "0..1, elevator -25..25 deg, alpha -10..45 deg)")
    residual = float(message.split("residual ")[1].split(" ")[0])
    assert residual > 1e-9


def test_trims_are_solved_to_the_rounding_level():
    # accepted at |r| <= 1e-9; the solver's tolerances take it to rounding
    for vt, h, gamma, xcg in ((502.0, 0.0, 0.0, 0.3), (502.0, 0.0, 0.0, 0.38),
                              (300.0, 5000.0, 0.1, 0.35), (800.0, 20000.0, -0.05, 0.3),
                              (180.0, 0.0, 0.0, 0.35)):
        t = trim(vt, h, gamma, params=F16Parameters(xcg=xcg))
        assert t.residual < 1e-13, (vt, h, gamma, t.residual)
        assert 0 < t.evaluations < 400
        assert not t.xdot.flags.writeable


def test_the_atmosphere_at_the_tropopause_and_beyond_the_power_law():
    # the temperature is held at 390 R from 35 000 ft up (the formula gives 391.3 there)
    assert float(atmosphere.temperature(35000.0)) == 390.0
    assert atmosphere._air(35000.0)[0] == 390.0
    assert atmosphere._air(34999.0)[0] == pytest.approx(519.0 * (1 - 0.703e-5 * 34999.0))
    # the density's power law: zero where tfac = 0, no real value beyond (nan, not complex)
    h0 = 1.0 / 0.703e-5
    assert 1.0 - 0.703e-5 * h0 == 0.0 and atmosphere._air(h0)[1] == 0.0
    rho = atmosphere._air(150000.0)[1]
    assert isinstance(rho, float) and math.isnan(rho)


def test_the_scalar_engine_and_air_data_are_floats_at_the_breakpoints():
    from smcsq.f16 import engine

    assert engine.rtau_one(25.0) == 1.0 and engine.rtau_one(50.0) == 0.1
    mach, qbar = atmosphere.air_data_one(500, 1000)
    assert type(mach) is float and type(qbar) is float
    assert (mach, qbar) == atmosphere.air_data_one(500.0, 1000.0)
    scalar = engine.ScalarEngine()
    rng = np.random.default_rng(21)
    for _ in range(200):
        p, h, m = rng.uniform(0, 100), rng.uniform(0, 50000), rng.uniform(0, 1)
        assert scalar.thrust(p, h, m) == pytest.approx(float(engine.thrust(p, h, m)),
                                                       rel=1e-12)
    # on the grid's lines and its outer edges
    for p in (0.0, 50.0, 100.0):
        for h in (0.0, 10000.0, 40000.0, 50000.0):
            for m in (0.0, 0.2, 0.8, 1.0):
                assert scalar.thrust(p, h, m) == pytest.approx(float(engine.thrust(p, h, m)),
                                                               rel=1e-12)


def test_the_table_helpers_themselves():
    # module-level tables are built at import; their helpers called directly
    from smcsq.f16 import engine, tables

    t = engine._table([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])  # rows Mach, columns altitude
    assert t.tolist() == [[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]]
    assert t.dtype == np.float64 and not t.flags.writeable and t.flags.owndata
    u = tables._table([[1, 2], [3, 4]])
    assert u.dtype == np.float64 and u.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert not u.flags.writeable


def test_jacobians_steps_scale_and_shapes():
    from smcsq.f16.linearise import jacobians, steps

    t = trim(502.0, 500.0, 0.0, params=P30)
    A, B, hx, hu = jacobians(t, "static", 0.5)
    assert A.shape == (6, 6) and B.shape == (6, 2)
    hx1, hu1 = steps(np.array(t.x), np.array(t.u), 0.5)
    np.testing.assert_array_equal(hx, hx1)
    np.testing.assert_array_equal(hu, hu1)
    A1, *_ = jacobians(t)
    np.testing.assert_allclose(A, A1, rtol=1e-5, atol=1e-9)  # the same to the steps' error


def test_the_lateral_plants_name():
    six = trim_six_dof(502.0, 500.0, 0.0, params=P30)
    assert lateral_plant(six).name == "f16_lateral"
    assert lateral_plant(six, name="x").name == "x"


@pytest.mark.parametrize("field", ["mass", "iyy", "wing_area", "chord", "gravity", "ixx", "izz",
                                   "span"])
def test_physical_parameters_must_be_positive(field):
    from smcsq.base.errors import InputError

    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(InputError) as exc:
            F16Parameters(**{field: bad})
        assert exc.value.problems[0].path == (field,)
        assert exc.value.problems[0].message == f"{field} must be finite and > 0, got {bad!r}"
    F16Parameters(**{field: 0.5}, ixz=0.0)  # small but positive
    F16Parameters(inertia="tensor", **{field: 1e4})


def test_the_inertia_tensor_must_be_positive_definite():
    from smcsq.base.errors import InputError

    for ixx, izz, ixz in ((1.0, 1.0, 1.0), (1.0, 1.0, -2.0), (4.0, 1.0, 2.0)):
        with pytest.raises(InputError) as exc:
            F16Parameters(ixx=ixx, izz=izz, ixz=ixz)
        assert exc.value.problems[0].message == ("the inertia tensor is not positive definite "
                                                 "(ixx izz - ixz^2 <= 0)")
        assert exc.value.problems[0].path == ("ixz",)
    F16Parameters(ixx=1.0, izz=1.0, ixz=0.999)
    F16Parameters(ixx=0.5, izz=0.5, ixz=0.1)  # ixx izz - ixz^2 = 0.24, below 1
    for bad in ("Tensor", "matrix"):
        with pytest.raises(InputError, match="inertia must be 'book' or 'tensor'"):
            F16Parameters(inertia=bad)


def test_the_lateral_plant_of_a_turn_and_with_the_heading():
    level = trim_six_dof(502.0, 500.0, 0.0, params=P30)
    plain = lateral_plant(level)
    assert plain.state_units == ("rad", "rad", "rad/s", "rad/s")
    assert plain.input_units == ("rad", "rad")
    assert plain.description.endswith(", wings level; deviations from trim")
    with_psi = lateral_plant(level, psi=True)
    assert with_psi.state_names == ("beta", "phi", "p", "r", "psi")
    turn = trim_six_dof(502.0, 0.0, 0.0, 0.3, params=P30)
    plant = lateral_plant(turn)
    assert plant.description.endswith(f", turning at 0.3 rad/s, bank "
                                      f"{math.degrees(turn.phi):.4g} deg; deviations from trim")
    assert "wings level" not in plant.description


def test_the_longitudinal_models_inputs_and_steps():
    t = trim(502.0, 500.0, 0.0, params=P30)
    lin = linearise(t)
    assert lin.inputs == ("elevator", "throttle") and lin.input_units == ("rad", "1")
    assert lin.trim is t and lin.engine_mode == "static"
    half = linearise(t, step_scale=0.5)
    np.testing.assert_allclose(half.state_steps, 0.5 * np.asarray(lin.state_steps),
                               rtol=1e-15)
    np.testing.assert_allclose(half.input_steps, 0.5 * np.asarray(lin.input_steps),
                               rtol=1e-15)


def test_the_six_dof_jacobian_entries_and_steps(level):
    # every entry against central differences of sixdof.state_derivative taken here, at
    # a tenth of the steps; the steps as documented, eps^(1/3) max(|x_j|, s_j)
    from smcsq.f16 import sixdof
    from smcsq.f16.linearise import EPS_CUBE_ROOT, SIX_DOF_INPUT_SCALES, SIX_DOF_SCALES

    six, lin6 = level
    assert lin6.trim is six
    x13, u0 = np.array(six.x), np.array(six.u)
    rows = [0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 12]
    np.testing.assert_array_equal(lin6.state_steps, EPS_CUBE_ROOT * np.maximum(
        np.abs(x13[rows]), SIX_DOF_SCALES))
    np.testing.assert_array_equal(lin6.input_steps, EPS_CUBE_ROOT * np.maximum(
        np.abs(u0), SIX_DOF_INPUT_SCALES))

    def f(x, u):
        return sixdof.state_derivative(x, u, six.params, "static")[rows]

    A, B = np.asarray(lin6.A), np.asarray(lin6.B)
    for j, k in enumerate(rows[:-1]):  # the power column is zero with the static engine
        h = 0.1 * lin6.state_steps[j]
        xp, xm = x13.copy(), x13.copy()
        xp[k] += h
        xm[k] -= h
        col = (f(xp, u0) - f(xm, u0)) / (2 * h)
        np.testing.assert_allclose(A[:, j], col, rtol=1e-4, atol=1e-6 * max(1.0, abs(col).max()),
                                   err_msg=str(k))
    for j in range(4):
        h = 0.1 * lin6.input_steps[j]
        up, um = u0.copy(), u0.copy()
        up[j] += h
        um[j] -= h
        col = (f(x13, up) - f(x13, um)) / (2 * h)
        np.testing.assert_allclose(B[:, j], col, rtol=1e-4, atol=1e-6 * max(1.0, abs(col).max()))


def test_a_gust_and_the_broadcast_shape_count_in_inside_envelope():
    from smcsq.f16.model import envelope_violation, inside_envelope

    x = np.array([500.0, 0.1, 0.0, 0.0, 1000.0, 20.0])
    u = np.array([0.0, 0.5])
    calm = inside_envelope(x, u, [0.0, 0.0])
    gusty = inside_envelope(x, u, [[0.0, 0.0], [0.0, 200.0], [600.0, 0.0]])  # (3, 2)
    assert calm.shape == () and bool(calm)
    assert gusty.shape == (3,) and gusty.tolist() == [True, False, False]
    # one state, five inputs: five answers
    us = np.array([[0.0, 0.5], [30.0, 0.5], [0.0, 1.5], [-24.0, 0.0], [0.0, 1.0]])
    assert inside_envelope(x, us).tolist() == [True, False, False, True, True]
    # no gust given: still air (not a gust of 1 ft/s)
    slow = np.array([0.5, 0.1, 0.0, 0.0, 0.0, 0.0])
    assert envelope_violation(slow) is None and bool(inside_envelope(slow))
    assert air_relative_in_range(10.0, 0.1, 0.0, 0.0, 0.5, u_g=10.0) is None  # V_air = 0


def test_the_float_path_defaults_to_the_power_lag():
    from smcsq.f16.model import state_derivative_floats

    x, u = [500.0, 0.05, 0.05, 0.0, 1000.0, 10.0], [-2.0, 0.8]  # power far from its command
    lag = state_derivative_floats(*x, *u, P30)
    assert lag[5] != 0.0
    np.testing.assert_array_equal(lag, state_derivative_floats(*x, *u, P30, "lag"))
    assert state_derivative_floats(*x, *u, P30, "static")[5] == 0.0


def _message_of(*args, **kwargs):
    from smcsq.base.errors import InputError

    try:
        trim(*args, **kwargs)
    except InputError as exc:
        return exc.problems[0].message
    return None


def test_the_requests_bounds_are_where_documented():
    from smcsq.f16 import atmosphere as atm

    assert _message_of(0.0, params=P30) == "V_t must be a finite airspeed > 0 ft/s, got 0.0"
    assert "too slow to trim" in _message_of(0.5, params=P30)  # positive: past the check
    # the altitude's upper bound and Mach 1 are inside the tables' range
    for args in ((900.0, 50000.0), (float(atm.speed_of_sound(20000.0)), 20000.0)):
        message = _message_of(*args, params=P30)
        assert message is None or ("thrust tables" not in message and "Mach" not in message)
    assert _message_of(502.0, 0.0, math.pi / 2, params=P30).startswith(
        "flight-path angle must be finite and between -90 and 90 deg")
    message = _message_of(502.0, 0.0, 1.1, params=P30)  # 63 deg: a request, if no trim
    assert message is None or not message.startswith("flight-path angle")


def test_the_evaluations_are_the_solvers_residual_evaluations(monkeypatch):
    from smcsq.f16 import trim as trim_module

    spent = []
    real = trim_module.least_squares

    def counted(*args, **kwargs):
        sol = real(*args, **kwargs)
        spent.append(sol.nfev)
        return sol

    monkeypatch.setattr(trim_module, "least_squares", counted)
    t = trim(502.0, 500.0, 0.0, params=P30)
    assert spent and t.evaluations == sum(spent)


def test_no_trim_in_a_steep_descent_names_the_angle_in_degrees():
    message = _message_of(502.0, 0.0, -0.9, params=P30)
    assert message.startswith("no trim found for V_t = 502 ft/s, h = 0 ft, gamma = "
                              f"{math.degrees(-0.9):g} deg, xcg = 0.3: residual ")
    assert "; the solver stopped at the limit of throttle = " in message


def test_the_least_speed_with_a_margin_below_one_pound():
    # the weight exceeds the full thrust by 0.5 lbf: v_min = sqrt(0.5 / (qbar_1 S CZ_max))
    from smcsq.f16 import engine, tables

    thrust = float(engine.THRUST_MAXIMUM.max()) * math.sin(math.radians(45.0))
    params = F16Parameters(xcg=0.3, mass=(thrust + 0.5) / 32.17)
    cz_max = float(np.abs(tables.CZ_ALPHA).max()) + 0.19
    v_min = math.sqrt(0.5 / (0.5 * float(atmosphere.density(0.0)) * 300.0 * cz_max))
    message = _message_of(0.5 * v_min, params=params)
    assert message.endswith(f"trims need V_t above about {v_min:.3g} ft/s there")


def test_a_trim_is_at_sea_level_by_default_and_its_derivative_vanishes():
    t = trim(502.0, params=P30)
    assert t.altitude == 0.0 and t.flight_path_angle == 0.0
    # the state derivative at the trim, with the trim's own parameters: all zero but the
    # altitude rate (V_t sin gamma)
    for gamma in (0.0, 0.1):
        t = trim(502.0, 500.0, gamma, params=P30)
        np.testing.assert_allclose(t.xdot[[0, 1, 2, 3, 5]], 0.0, atol=1e-9)
        assert t.xdot[4] == pytest.approx(502.0 * math.sin(gamma), abs=1e-6)
