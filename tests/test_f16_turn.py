"""Trims and lateral linearisation of the six-degree-of-freedom F-16 against the book."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.base.errors import InputError
from smcsq.f16 import sixdof
from smcsq.f16.linearise import lateral_plant, linearise, linearise_six_dof
from smcsq.f16.model import F16Parameters
from smcsq.f16.trim import trim
from smcsq.f16.turn import trim_six_dof, turn_constraint

from .test_f16_trim import TABLE_3_6_3, half_unit

# Table 3.6-3, the coordinated-turn column: V_t = 502 ft/s, h = 0, psi' = 0.3 rad/s,
# xcg = 0.30 (quoted identically by FlightMechanicsSimulator.jl, archimedes and
# casadi_f16; casadi_f16 prints p = -0.0155).
TURN_3_6_3 = {"throttle": "0.8499", "elevator_deg": "-6.256", "alpha": "0.2485",
              "phi": "1.367", "theta": "0.05185", "p": "-0.01555", "q": "0.2934",
              "r": "0.06071"}
# The trim program's 7-digit printout of the same turn at xcg = 0.35 (archimedes and
# casadi_f16, identical digits).
TURN_7_DIGIT = {"alpha": "2.392628e-1", "phi": "1.366289", "q": "2.933811e-1",
                "r": "6.084932e-2", "power": "6.412363e1", "throttle": "8.349601e-1",
                "elevator_deg": "-1.481766"}
TURN_7_LATERAL = {"aileron_deg": 9.553108e-2, "rudder_deg": -4.118124e-1, "beta": 5.061803e-4,
                  "theta": 5.000808e-2, "p": -1.499617e-2}


def half_unit_e(printed: str) -> float:
    """Half a unit in the last printed significant digit (also for e-notation)."""
    mantissa, _, exp = printed.partition("e")
    return half_unit(mantissa) * 10.0 ** int(exp or 0)


@pytest.fixture(scope="module")
def turn30() -> object:
    return trim_six_dof(502.0, 0.0, 0.0, 0.3, params=F16Parameters(xcg=0.30))


@pytest.fixture(scope="module")
def turn35() -> object:
    return trim_six_dof(502.0, 0.0, 0.0, 0.3, params=F16Parameters(xcg=0.35))


def test_table_3_6_3_turn_column(turn30):
    for name, printed in TURN_3_6_3.items():
        assert getattr(turn30, name) == pytest.approx(float(printed),
                                                      abs=half_unit_e(printed)), name
    assert turn30.beta == pytest.approx(4.8e-4, abs=5e-6)
    # The book's trimmer stopped early on the tiny lateral controls (module docstring):
    # FlightMechanicsSimulator.jl's tolerances, 5e-5 and 5e-4 deg.
    assert turn30.aileron_deg == pytest.approx(0.09891, abs=5e-5)
    assert turn30.rudder_deg == pytest.approx(-0.4218, abs=5e-4)
    assert turn30.residual < 1e-12


def test_seven_digit_turn(turn35):
    # within 3 units of the 7th digit (the book's single-precision arithmetic)
    for name, printed in TURN_7_DIGIT.items():
        assert getattr(turn35, name) == pytest.approx(float(printed),
                                                      abs=6 * half_unit_e(printed)), name
    # the lateral controls and the sideslip, where the book's trimmer stopped early, and
    # theta and p, which the constraint makes depend on the sideslip
    tolerances = (5e-5, 5e-4, 2e-6, 1e-7, 3e-8)
    for name, value, tol in zip(TURN_7_LATERAL, TURN_7_LATERAL.values(), tolerances,
                                strict=True):
        assert getattr(turn35, name) == pytest.approx(value, abs=tol), name


def test_the_printed_turn_is_an_equilibrium_of_the_model():
    """At the book's printed 7-digit state and controls the model's derivative is zero
    to the printed digits (the book's equations, not only its trimmer)."""
    x = np.zeros(13)
    x[[0, 1, 2, 3, 4, 5, 6, 7, 8, 12]] = [502.0, 2.392628e-1, 5.061803e-4, 1.366289,
                                          5.000808e-2, 2.340769e-1, -1.499617e-2,
                                          2.933811e-1, 6.084932e-2, 6.412363e1]
    u = [8.349601e-1, -1.481766, 9.553108e-2, -4.118124e-1]
    xd = sixdof.state_derivative(x, u, F16Parameters(xcg=0.35))
    assert abs(xd[sixdof.VT]) < 2e-5 and abs(xd[sixdof.ALPHA]) < 1e-7
    assert abs(xd[sixdof.BETA]) < 1e-7
    np.testing.assert_allclose(xd[[sixdof.P, sixdof.Q, sixdof.R]], 0.0, atol=1e-5)
    assert xd[sixdof.PSI] == pytest.approx(0.3, abs=1e-6)
    assert abs(xd[sixdof.POW]) < 1e-4


def test_turn_constraint_gives_the_printed_attitude_and_rates():
    phi, theta, p, q, r = turn_constraint(502.0, 2.392628e-1, 5.061803e-4, 0.3)
    # within 3 units of the 7th digit (the book's single-precision arithmetic)
    for got, printed in zip((phi, theta, p, q, r), ("1.366289", "5.000808e-2",
                                                    "-1.499617e-2", "2.933811e-1",
                                                    "6.084932e-2"), strict=True):
        assert got == pytest.approx(float(printed), abs=6 * half_unit_e(printed))
    # gamma = 0: the general form is the book's simplified one
    for a, b, rate in ((0.2, 0.01, 0.3), (0.05, -0.003, -0.1)):
        G = rate * 502.0 / 32.17
        phi = turn_constraint(502.0, a, b, rate)[0]
        assert math.tan(phi) == pytest.approx(
            G * math.cos(b) / (math.cos(a) - G * math.sin(a) * math.sin(b)), rel=1e-12)


@pytest.mark.parametrize(("rate", "gamma"), [(0.3, 0.0), (0.1, 0.05), (-0.2, -0.03)])
def test_a_turn_is_coordinated_and_steady(rate, gamma):
    """The solved turn: every derivative but psi' and h' zero, psi' the turn rate,
    h' = V_t sin(gamma), the angular velocity vertical, and no lateral specific force in
    body axes (the ball centred), computed from the kinematics alone."""
    t = trim_six_dof(502.0, 1000.0, gamma, rate, params=F16Parameters(xcg=0.35))
    xd = t.xdot
    np.testing.assert_allclose(xd[[0, 1, 2, 3, 4, 6, 7, 8, 12]], 0.0, atol=1e-11)
    assert xd[sixdof.PSI] == pytest.approx(rate, rel=1e-12)
    assert xd[sixdof.H] == pytest.approx(502.0 * math.sin(gamma), rel=1e-9, abs=1e-9)
    omega = np.array([t.p, t.q, t.r])
    vertical = np.array([-math.sin(t.theta), math.sin(t.phi) * math.cos(t.theta),
                         math.cos(t.phi) * math.cos(t.theta)])
    np.testing.assert_allclose(omega, rate * vertical, rtol=1e-12)
    u = 502.0 * math.cos(t.alpha) * math.cos(t.beta)
    w = 502.0 * math.sin(t.alpha) * math.cos(t.beta)
    side_force = t.r * u - t.p * w - 32.17 * math.cos(t.theta) * math.sin(t.phi)
    assert abs(side_force) < 1e-9


def test_a_turn_by_bank_angle():
    t = trim_six_dof(502.0, 500.0, 0.0, bank=math.radians(30.0),
                     params=F16Parameters(xcg=0.30))
    assert t.phi == pytest.approx(math.radians(30.0), abs=1e-12)
    # close to the point-mass turn g tan(phi) / V
    assert t.turn_rate == pytest.approx(32.17 * math.tan(t.phi) / 502.0, rel=2e-3)
    assert t.residual < 1e-12
    # Mirror symmetric but for the engine's gyroscopic moment (its rotor turns one way)
    # and, much less, the control tables (tabulated over signed sideslip, not symmetrised)
    asymmetry = {}
    for he in (160.0, 0.0):
        p = F16Parameters(xcg=0.30, engine_momentum=he)
        right = trim_six_dof(502.0, 500.0, 0.0, bank=math.radians(30.0), params=p)
        left = trim_six_dof(502.0, 500.0, 0.0, bank=math.radians(-30.0), params=p)
        assert left.turn_rate == pytest.approx(-right.turn_rate, rel=1e-6)
        asymmetry[he] = abs(left.rudder_deg + right.rudder_deg) / abs(right.rudder_deg)
    assert 1e-3 < asymmetry[160.0] < 2e-2 and asymmetry[0.0] < 3e-4


@pytest.mark.parametrize(("xcg", "thtl", "el", "alpha"), TABLE_3_6_3)
def test_wings_level_is_the_longitudinal_trim(xcg, thtl, el, alpha):
    t = trim_six_dof(502.0, 0.0, 0.0, params=F16Parameters(xcg=xcg))
    lon = trim(502.0, 0.0, 0.0, params=F16Parameters(xcg=xcg))
    assert (t.throttle, t.elevator_deg, t.alpha) == (lon.throttle, lon.elevator_deg,
                                                     lon.alpha)
    assert (t.aileron_deg, t.rudder_deg, t.beta, t.phi, t.p, t.r) == (0.0,) * 6
    assert t.residual < 1e-12
    assert float(thtl) == pytest.approx(t.throttle, abs=half_unit(thtl))
    assert t.longitudinal().x.tolist() == lon.x.tolist()


@pytest.mark.parametrize(("kwargs", "field", "text"), [
    ({"turn_rate": 0.9}, "turn_rate", "the limit of throttle = 1"),
    ({"turn_rate": 3.0}, "turn_rate", "outside -1 to 1 rad/s"),
    ({"turn_rate": math.nan}, "turn_rate", "outside"),
    ({"bank": math.radians(85.0)}, "bank", "outside -80 to 80 deg"),
    ({"bank": math.radians(70.0), "airspeed": 250.0}, "bank", "no coordinated turn trim"),
])
def test_no_trim_is_an_input_error(kwargs, field, text):
    airspeed = kwargs.pop("airspeed", 502.0)
    with pytest.raises(InputError) as err:
        trim_six_dof(airspeed, 0.0, 0.0, params=F16Parameters(xcg=0.30), **kwargs)
    problem = err.value.problems[0]
    assert problem.path == (field,) and text in problem.message


# Example 3.8-1: the lateral-directional block at 502 ft/s, sea level, xcg 0.30 (quoted by
# archimedes), and its modes.
LATERAL_A_381 = np.array([[-0.32200, 0.064032, 0.038904, -0.99156],
                          [0.0, 0.0, 1.0, 0.039385],
                          [-30.919, 0.0, -3.6730, 0.67425],
                          [9.4724, 0.0, -0.026358, -0.49849]])


def test_example_3_8_1_lateral_block_and_modes():
    t = trim_six_dof(502.0, 0.0, 0.0, params=F16Parameters(xcg=0.30))
    lat = linearise_six_dof(t).lateral()
    assert lat.states == ("beta", "phi", "p", "r") and lat.inputs == ("aileron", "rudder")
    assert lat.input_units == ("rad", "rad")
    np.testing.assert_allclose(lat.A, LATERAL_A_381, rtol=6e-5, atol=1e-9)
    eig = lat.eigenvalues()
    roll, dutch, spiral = eig[0], eig[1:3], eig[3]
    assert roll == pytest.approx(-3.601, abs=5e-4)
    assert dutch[0] == pytest.approx(-0.4399 - 3.220j, abs=5e-4)
    assert spiral == pytest.approx(-0.0128, abs=5e-5)
    # against an independent Jacobian of the reference evaluation: the eigenvalues of
    # the linearisation are the ones of a finite difference of the other formulation
    from .reference_f16_sixdof import f16 as reference

    x0, u0 = np.array(t.x), np.array(t.u)
    idx = [2, 3, 6, 8]
    J = np.zeros((4, 4))
    for j, k in enumerate(idx):
        xp, xm = x0.copy(), x0.copy()
        xp[k] += 1e-6
        xm[k] -= 1e-6
        J[:, j] = (reference(xp, u0, t.params, static=True)[0][idx]
                   - reference(xm, u0, t.params, static=True)[0][idx]) / 2e-6
    np.testing.assert_allclose(lat.A, J, rtol=1e-6, atol=1e-8)
    # the heading on request: psi' = r / cos(theta)
    with_psi = linearise_six_dof(t).lateral(psi=True)
    assert with_psi.A[4, 3] == pytest.approx(1.0 / math.cos(t.theta), rel=1e-9)
    assert np.all(with_psi.A[:, 4] == 0.0)


def test_longitudinal_block_is_todays_linearisation():
    t = trim_six_dof(502.0, 0.0, 0.0, params=F16Parameters(xcg=0.30))
    block = linearise_six_dof(t).longitudinal()
    old = linearise(trim(502.0, 0.0, 0.0, params=F16Parameters(xcg=0.30)))
    np.testing.assert_allclose(block.A, old.A, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(block.B, old.B, rtol=1e-8, atol=1e-9)


def test_lateral_modes_match_a_simulation_of_the_nonlinear_model():
    """The spiral and roll modes of the linearisation seen in the nonlinear model: a
    small roll-rate perturbation, integrated with Radau, decays like the linear block's
    response (the linear model's own exact response, 2 s)."""
    from scipy.integrate import solve_ivp
    from scipy.linalg import expm

    t = trim_six_dof(502.0, 0.0, 0.0, params=F16Parameters(xcg=0.30))
    lat = linearise_six_dof(t).lateral()
    x0, u0 = np.array(t.x), np.array(t.u)
    d0 = np.array([1e-4, 0.0, 1e-3, -1e-4])  # beta, phi, p, r

    def rhs(_: float, y: np.ndarray) -> np.ndarray:
        return sixdof.state_derivative(y, u0, t.params, "static")

    y0 = x0.copy()
    y0[[2, 3, 6, 8]] += d0
    sol = solve_ivp(rhs, (0.0, 2.0), y0, method="Radau", rtol=1e-11, atol=1e-13,
                    t_eval=[0.5, 1.0, 2.0])
    for k, tk in enumerate(sol.t):
        nonlinear = sol.y[[2, 3, 6, 8], k] - x0[[2, 3, 6, 8]]
        linear = expm(lat.A * tk) @ d0
        np.testing.assert_allclose(nonlinear, linear, atol=2e-3 * np.max(np.abs(d0)))


def test_lateral_plant_units_and_description():
    t = trim_six_dof(502.0, 500.0, 0.0, bank=math.radians(30.0),
                     params=F16Parameters(xcg=0.30))
    plant = lateral_plant(t)
    assert plant.state_names == ("beta", "phi", "p", "r")
    assert plant.input_units == ("rad", "rad") and plant.n == 4 and plant.m == 2
    assert "bank 30 deg" in plant.description
    # aileron rolls left wing down, rudder yaws nose left (the tables' signs)
    assert plant.B[2, 0] < 0 and plant.B[3, 1] < 0
