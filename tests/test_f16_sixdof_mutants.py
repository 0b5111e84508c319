"""The six-degree-of-freedom F-16's data range, state maps and trim read-outs
(smcsq.f16.sixdof, smcsq.f16.turn) against independent computations: the first variable
outside the range found by brute force, the normal acceleration from the turn's
centripetal acceleration in the local-level frame; the lateral look-ups
(smcsq.f16.lateral) against the book's printed entries and its own index arithmetic
(tests/reference_f16_sixdof.py); the helpers that build the tables at import, called
directly (the mutation survivors of mutation/results/f16_sixdof.json)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.base.errors import InputError
from smcsq.f16 import atmosphere, lateral, model, sixdof
from smcsq.f16.model import F16Parameters
from smcsq.f16.turn import trim_six_dof

from .reference_f16_sixdof import book_odd  # the book's own index arithmetic

P30 = F16Parameters(xcg=0.3)


def _first_outside(vt, alpha, beta, phi, h, thr, el, ail, rdr, ug, vg, wg):
    """The first (name, value) outside sixdof.DATA_RANGE, computed here."""
    if not (vt > 0 and vt - ug > 0):
        return "V_t", vt - ug
    sph, cph = math.sin(phi), math.cos(phi)
    v_air = vt - ug
    a_deg = math.degrees(alpha - (wg * cph - vg * sph) / vt)
    b_deg = math.degrees(beta - (vg * cph + wg * sph) / vt)
    mach = v_air / atmosphere.speed_of_sound_one(h)
    bounds = {"alpha": (-10, 45), "beta": (-30, 30), "elevator": (-25, 25),
              "aileron": (-21.5, 21.5), "rudder": (-30, 30), "h": (0, 50000),
              "mach": (0, 1), "throttle": (0, 1)}
    values = {"alpha": a_deg, "beta": b_deg, "elevator": el, "aileron": ail, "rudder": rdr,
              "h": h, "mach": mach, "throttle": thr}
    for name, (lo, hi) in bounds.items():
        v = values[name]
        if v is not None and not lo <= v <= hi:
            return name, v
    return None


def test_the_data_range_is_the_tables_in_order():
    assert [(n, lo, hi) for n, _, lo, hi in sixdof.DATA_RANGE] == [
        ("V_t", 0.0, math.inf), ("alpha", -10.0, 45.0), ("beta", -30.0, 30.0),
        ("elevator", -25.0, 25.0), ("aileron", -21.5, 21.5), ("rudder", -30.0, 30.0),
        ("h", 0.0, 50000.0), ("mach", 0.0, 1.0), ("throttle", 0.0, 1.0)]


def test_the_first_variable_outside_is_found_in_order():
    rng = np.random.default_rng(6)
    seen = set()
    for _ in range(4000):
        vt = rng.uniform(-30.0, 1200.0)
        alpha, beta = math.radians(rng.uniform(-14, 50)), math.radians(rng.uniform(-35, 35))
        phi = rng.uniform(-1.5, 1.5)
        h = rng.uniform(-3000.0, 53000.0)
        thr, el = rng.uniform(-0.1, 1.1), rng.uniform(-28, 28)
        ail, rdr = rng.uniform(-24, 24), rng.uniform(-33, 33)
        ug, vg, wg = rng.normal(0.0, 40.0, 3) if rng.uniform() < 0.5 else (0.0, 0.0, 0.0)
        args = (vt, alpha, beta, phi, h, thr, el, ail, rdr, ug, vg, wg)
        got = sixdof.data_range_violation(*args)
        want = _first_outside(*args)
        if want is None:
            assert got is None, args
            seen.add(None)
            continue
        assert got is not None and got.variable == want[0], (args, got, want)
        assert got.value == pytest.approx(want[1], rel=1e-12, abs=1e-12)
        lo, hi = next((lo, hi) for n, _, lo, hi in sixdof.DATA_RANGE if n == want[0])
        assert (got.low, got.high) == (lo, hi)
        seen.add(want[0])
    assert seen == {None, "V_t", "alpha", "beta", "elevator", "aileron", "rudder", "h",
                    "mach", "throttle"}


def test_inputs_not_given_are_not_checked_and_bounds_are_inside():
    h = 0.0
    assert sixdof.data_range_violation(500.0, 0.1, 0.0, 0.0, h) is None
    assert sixdof.data_range_violation(500.0, 0.1, 0.0, 0.0, h, 2.0) is not None
    edge = (500.0, math.radians(45.0), math.radians(-30.0), 0.0, 50000.0, 1.0, -25.0, 21.5,
            30.0)
    assert sixdof.data_range_violation(*edge) is None
    v = sixdof.data_range_violation(500.0, 0.1, 0.0, 0.0, h, 0.5, 0.0, 0.0, 0.0, 501.0)
    assert v is not None and v.variable == "V_t" and v.value == pytest.approx(-1.0)
    v = sixdof.data_range_violation(-5.0, 0.1, 0.0, 0.0, h)
    assert v is not None and v.variable == "V_t" and v.value == -5.0


def test_envelope_violation_reads_the_13_states_input_and_gust():
    x = np.zeros(13)
    x[[sixdof.VT, sixdof.ALPHA, sixdof.BETA, sixdof.PHI, sixdof.H]] = 500.0, 0.1, 0.05, \
        0.3, 1000.0
    x[sixdof.THETA], x[sixdof.Q], x[sixdof.POW] = 5.0, 9.0, 500.0  # not range variables
    assert sixdof.envelope_violation(x) is None
    u = [0.5, 0.0, 0.0, 31.0]
    v = sixdof.envelope_violation(x, u)
    assert v.variable == "rudder" and v.value == 31.0
    v = sixdof.envelope_violation(x, [0.5, 0.0, 0.0, 0.0], [0.0, 0.0, 500.0 * 0.6])
    want = _first_outside(500.0, 0.1, 0.05, 0.3, 1000.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 300.0)
    assert v.variable == want[0] == "alpha" and v.value == pytest.approx(want[1], rel=1e-12)
    v = sixdof.envelope_violation(x, None, [0.0, 500.0 * 0.7, 0.0])
    assert v.variable == "beta"
    with pytest.raises(ValueError, match="one 13-state x"):
        sixdof.envelope_violation(np.zeros(6))


def test_longitudinal_and_full_states_are_inverse_maps():
    x6 = np.array([502.0, 0.04, 0.05, 0.01, 500.0, 20.0])
    x13 = sixdof.full_state(x6)
    assert x13.shape == (13,)
    assert list(np.flatnonzero(x13)) == [sixdof.VT, sixdof.ALPHA, sixdof.THETA, sixdof.Q,
                                         sixdof.H, sixdof.POW]
    np.testing.assert_array_equal(sixdof.longitudinal_state(x13), x6)
    out = sixdof.longitudinal_state(x13)
    out[0] = 0.0
    assert x13[0] == 502.0  # a copy
    # with the lateral states at zero and no rotor, the longitudinal model's derivative
    p0 = F16Parameters(xcg=0.3, engine_momentum=0.0)
    xd = sixdof.state_derivative(x13, [0.2, -2.0, 0.0, 0.0], p0)  # throttle, elevator
    np.testing.assert_allclose(sixdof.longitudinal_state(xd),
                               model.state_derivative_one(x6, [-2.0, 0.2], p0), rtol=1e-12,
                               atol=1e-12)


def test_an_unknown_engine_mode_is_refused():
    with pytest.raises(ValueError, match="engine_mode must be 'lag' or 'static', got 'x'"):
        sixdof.derivative_function(P30, "x")


# --- the trims' read-outs ---------------------------------------------------------------

def _normal_acceleration(t) -> float:
    """-(specific force) . z_body / g from the turn's kinematics: the local-level
    acceleration omega x v of a steady turn (omega = turn rate about the down axis),
    gravity down; the thrust acts along body x, so the body-z specific force is the
    aerodynamic -qS CZT / m."""
    ph, th = t.phi, t.theta
    cph, sph, cth, sth = math.cos(ph), math.sin(ph), math.cos(th), math.sin(th)
    # body -> local level (psi = 0), 3-2-1 Euler angles
    R = np.array([[cth, sph * sth, cph * sth], [0.0, cph, -sph], [-sth, sph * cth, cph * cth]])
    vb = t.airspeed * np.array([math.cos(t.alpha) * math.cos(t.beta), math.sin(t.beta),
                                math.sin(t.alpha) * math.cos(t.beta)])
    v = R @ vb
    a = np.cross([0.0, 0.0, t.turn_rate], v)
    g = t.params.gravity
    specific = a - np.array([0.0, 0.0, g])
    return float(-(specific @ R[:, 2]) / g)


@pytest.fixture(scope="module")
def turning():
    return trim_six_dof(502.0, 0.0, 0.0, 0.3, params=P30)


def test_the_normal_acceleration_of_a_turn_is_its_kinematics(turning):
    t = turning
    assert t.normal_acceleration == pytest.approx(_normal_acceleration(t), rel=1e-8)
    assert t.normal_acceleration > 4.0  # Table 3.6-3's turn pulls over 4 g
    assert t.bank_deg == math.degrees(t.phi)
    assert t.bank_deg == pytest.approx(78.3, abs=0.1)  # phi = 1.367 rad


def test_the_normal_acceleration_wings_level_is_cos_theta():
    t = trim_six_dof(502.0, 0.0, math.radians(3.0), params=P30)
    assert t.wings_level and t.bank_deg == 0.0
    assert t.normal_acceleration == pytest.approx(math.cos(t.theta), rel=1e-15)
    assert t.normal_acceleration == pytest.approx(_normal_acceleration(t), rel=1e-8)


def test_a_turning_trim_has_no_longitudinal_counterpart(turning):
    assert not turning.wings_level
    with pytest.raises(ValueError, match="a turning trim has no longitudinal counterpart"):
        turning.longitudinal()


def test_as_dict_holds_the_trim(turning):
    t = turning
    d = t.as_dict()
    assert d == {
        "V_t_ft_s": 502.0, "altitude_ft": 0.0, "gamma_rad": 0.0, "turn_rate_rad_s": 0.3,
        "xcg": 0.3, "alpha_rad": t.alpha, "beta_rad": t.beta, "phi_rad": t.phi,
        "theta_rad": t.theta, "p_rad_s": t.p, "q_rad_s": t.q, "r_rad_s": t.r,
        "throttle": t.throttle, "elevator_deg": t.elevator_deg,
        "aileron_deg": t.aileron_deg, "rudder_deg": t.rudder_deg,
        "power_percent": t.power, "mach": t.mach, "qbar_lbf_ft2": t.qbar,
        "normal_acceleration_g": t.normal_acceleration, "residual": t.residual}
    # the 13 states and the controls in their places
    assert t.x[sixdof.PHI] == t.phi and t.x[sixdof.R] == t.r and t.x[sixdof.POW] == t.power
    np.testing.assert_array_equal(t.u, [t.throttle, t.elevator_deg, t.aileron_deg,
                                        t.rudder_deg])


def test_a_turn_rate_and_a_bank_together_are_refused():
    with pytest.raises(InputError) as exc:
        trim_six_dof(502.0, 0.0, 0.0, 0.3, bank=0.5, params=P30)
    (problem,) = exc.value.problems
    assert problem.message == "give a turn rate or a bank angle, not both"
    assert problem.path == ("bank",)


# --- the lateral tables' helpers and look-ups (smcsq.f16.lateral) -----------------------

def test_the_lateral_table_helpers_themselves():
    # the module-level tables are built at import; their helpers called directly
    t = lateral._table([[1, 2, 3], [4, 5, 6]])  # rows as printed: one per beta
    assert t.dtype == np.float64 and t.tolist() == [[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]]
    assert not t.flags.writeable and t.flags.owndata  # stored [alpha, beta], a copy
    c = lateral._column([1, 2, 3])
    assert c.dtype == np.float64 and c.tolist() == [1.0, 2.0, 3.0]
    assert not c.flags.writeable
    for table in (lateral.CL_TABLE, lateral.CN_TABLE, lateral.DLDA_TABLE, lateral.DNDR_TABLE):
        assert table.shape == (12, 7) and not table.flags.writeable
    for column in lateral.LATERAL_DAMPING:
        assert column.shape == (12,) and not column.flags.writeable


def test_cl_and_cn_at_small_sideslip_are_the_books_interpolation():
    # between the |beta| = 0 row (zero) and the 5 deg row; at alpha = 0 the book prints
    # CL(0, 5) = -0.008 and CN(0, 5) = 0.018 (the same in AeroBenchVVPython's listing)
    for beta in (0.5, 0.9, 1.0, 2.5):
        assert float(lateral.cl(0.0, beta)) == pytest.approx(-0.008 * beta / 5.0, rel=1e-12)
        assert float(lateral.cl(0.0, -beta)) == pytest.approx(0.008 * beta / 5.0, rel=1e-12)
        assert float(lateral.cn(0.0, beta)) == pytest.approx(0.018 * beta / 5.0, rel=1e-12)
        assert float(lateral.cn(0.0, -beta)) == pytest.approx(-0.018 * beta / 5.0, rel=1e-12)
    rng = np.random.default_rng(36)
    alphas = rng.uniform(-12.0, 47.0, 40)
    betas = np.concatenate([rng.uniform(-1.0, 1.0, 20), rng.uniform(-33.0, 33.0, 20)])
    for table in (lateral.CL_TABLE, lateral.CN_TABLE):
        got = lateral.odd_in_beta(table, alphas, betas)
        want = [book_odd(table, a, b) for a, b in zip(alphas, betas, strict=True)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_odd_in_beta_at_zero_sideslip_is_the_books_sign():
    # the book's CL = DUM * SIGN(1.0, BETA): Fortran's SIGN(1.0, 0.0) is +1, so the
    # beta = 0 row is read as it stands (a table with a non-zero row shows it)
    table = np.arange(1.0, 85.0).reshape(12, 7)
    alphas = np.array([-10.0, -2.5, 0.0, 12.0, 45.0])
    got = lateral.odd_in_beta(table, alphas, 0.0)
    np.testing.assert_allclose(got, [book_odd(table, a, 0.0) for a in alphas], rtol=1e-14)
    assert np.all(got > 0.0)
    # with the book's tables (zero row) CL and CN at beta = 0 are +0.0, not -0.0
    assert not np.any(np.signbit(lateral.cl(alphas, 0.0)))
    assert not np.any(np.signbit(lateral.cn(alphas, 0.0)))


def test_odd_in_beta_is_odd_for_any_integer_sideslip():
    # read at |beta| of the value, not of a fixed-width integer (np.abs(int8(-128)) wraps)
    for b in (np.int8(-128), np.int16(-7), np.int64(-3)):
        assert float(lateral.cl(10.0, b)) == -float(lateral.cl(10.0, -float(b)))
        assert float(lateral.cn(10.0, b)) == -float(lateral.cn(10.0, -float(b)))


def test_side_force_and_control_sums_are_in_double_precision():
    # a float32 argument is the number it holds: the look-ups compute in float64 (the
    # book's CY = -0.02 beta + 0.021 ail/20 + 0.086 rdr/30, AeroBenchVVPython's too)
    values = (7.3, 11.7, -3.1, 0.35, -19.9, 23.3)
    for b, ail, rdr in zip(values, values[1:] + values[:1], values[2:] + values[:2],
                           strict=True):
        b32, a32, r32 = np.float32(b), np.float32(ail), np.float32(rdr)
        bb, aa, rr = float(b32), float(a32), float(r32)
        got = lateral.cy(b32, a32, r32)
        assert got.dtype == np.float64
        assert float(got) == -0.02 * bb + 0.021 * aa / 20.0 + 0.086 * rr / 30.0
        for alpha in (-7.0, 12.5, 33.0):
            got = lateral.coefficients(alpha, bb, a32, r32)
            want = lateral.coefficients(alpha, bb, aa, rr)
            for g, w in zip(got, want, strict=True):
                assert g.dtype == np.float64 and float(g) == float(w)


# --- the data range without a gust, its units, and the state maps' dtype -----------------

def test_without_a_gust_the_angles_are_the_states_own():
    # no gust given: alpha_air = alpha, beta_air = beta, V_air = V_t (the edges are inside)
    a_lo, b_hi = math.radians(-10.0), math.radians(30.0)
    assert sixdof.data_range_violation(500.0, a_lo, b_hi, 0.0, 0.0) is None
    assert sixdof.data_range_violation(500.0, 0.1, -b_hi, 0.7, 0.0) is None
    v = sixdof.data_range_violation(500.0, math.radians(50.0), 0.0, 0.4, 0.0)
    assert v.variable == "alpha" and v.value == pytest.approx(50.0, rel=1e-14)
    v = sixdof.data_range_violation(500.0, 0.1, math.radians(-35.0), 0.4, 0.0)
    assert v.variable == "beta" and v.value == pytest.approx(-35.0, rel=1e-14)
    x = np.zeros(13)
    x[[sixdof.VT, sixdof.ALPHA, sixdof.BETA, sixdof.PHI]] = 500.0, a_lo, b_hi, 0.6
    assert sixdof.envelope_violation(x) is None
    x[sixdof.BETA] = -b_hi
    assert sixdof.envelope_violation(x) is None
    x[sixdof.ALPHA] = math.radians(46.0)
    v = sixdof.envelope_violation(x)
    assert v.variable == "alpha" and v.value == pytest.approx(46.0, rel=1e-14)
    x[sixdof.ALPHA], x[sixdof.BETA] = 0.1, math.radians(31.0)
    v = sixdof.envelope_violation(x)
    assert v.variable == "beta" and v.value == pytest.approx(31.0, rel=1e-14)
    x[sixdof.BETA], x[sixdof.VT], x[sixdof.H] = 0.0, 1200.0, 1000.0
    v = sixdof.envelope_violation(x)
    mach = 1200.0 / math.sqrt(1.4 * 1716.3 * 519.0 * (1.0 - 0.703e-5 * 1000.0))
    assert v.variable == "mach" and v.value == pytest.approx(mach, rel=1e-12)


def test_no_airspeed_or_no_speed_is_outside_the_range():
    # V_air = V_t - u_g = 0: outside (the range is V_air > 0), not checked further
    v = sixdof.data_range_violation(100.0, 0.1, 0.0, 0.0, 0.0, ug=100.0)
    assert v is not None and v.variable == "V_t" and v.value == 0.0
    # V_t = 0 with a head gust (V_air > 0): still outside, reported, no ZeroDivisionError
    v = sixdof.data_range_violation(0.0, 0.1, 0.0, 0.0, 0.0, ug=-10.0)
    assert v is not None and v.variable == "V_t"


def test_violations_carry_their_units():
    v = sixdof.data_range_violation(-5.0, 0.1, 0.0, 0.0, 0.0)
    assert (v.unit, str(v)) == ("ft/s", "V_t = -5 ft/s is outside the data range 0 to inf ft/s")
    units = {n: u for n, u, _, _ in sixdof.DATA_RANGE}
    assert units == {"V_t": "ft/s", "alpha": "deg", "beta": "deg", "elevator": "deg",
                     "aileron": "deg", "rudder": "deg", "h": "ft", "mach": "", "throttle": ""}
    v = sixdof.data_range_violation(500.0, 0.1, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, -31.0)
    assert (v.variable, v.unit) == ("rudder", "deg")
    assert str(v) == "rudder = -31 deg is outside the data range -30 to 30 deg"
    v = sixdof.data_range_violation(500.0, 0.1, 0.0, 0.0, 60000.0)
    assert (v.variable, v.unit) == ("h", "ft")


def test_the_longitudinal_state_is_float_whatever_the_input():
    x13 = np.arange(13)  # integers (or float32) in: the model's float64 states out
    out = sixdof.longitudinal_state(x13)
    assert out.dtype == np.float64 and out.tolist() == [0.0, 1.0, 4.0, 7.0, 11.0, 12.0]
    out = sixdof.longitudinal_state(np.full(13, 0.1, dtype=np.float32))
    assert out.dtype == np.float64 and out[0] == float(np.float32(0.1))
    assert sixdof.full_state([1, 2, 3, 4, 5, 6]).dtype == np.float64
