"""The longitudinal trim's request checks, starting points, solver bookkeeping and refusals
(smcsq.f16.trim), checked where the f16 group's mutation run (mutation/results/f16.json)
found them untold: the bounds of the accepted request, the lift estimate that starts the
solver (against the atmosphere's formula evaluated here), the residual evaluations
counted over the solver's calls, the refusals word for word and the trim's read-only
arrays. (tests/test_f16_mutants.py covers the rest of the group's survivors.)"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import smcsq.f16.trim as trim_module
from smcsq.base.errors import InputError
from smcsq.f16 import atmosphere
from smcsq.f16.model import ALPHA, POW, THETA, VT, F16Parameters, Q, state_derivative_one
from smcsq.f16.trim import _initial_alphas, trim

TABLE_RANGE = ("The condition needs controls or alpha outside the tables' range (throttle "
               "0..1, elevator -25..25 deg, alpha -10..45 deg)")


def _refusal(*args, **kwargs):
    with pytest.raises(InputError) as err:
        trim(*args, **kwargs)
    (problem,) = err.value.problems
    return problem


def _qbar(vt: float, h: float) -> float:
    """The book's ADC: rho = 2.377e-3 (1 - 0.703e-5 h)^4.14, qbar = rho V^2 / 2."""
    return 0.5 * 2.377e-3 * (1.0 - 0.703e-5 * h) ** 4.14 * vt * vt


def _lift_estimate_deg(vt: float, h: float, params: F16Parameters) -> float:
    """The alpha (deg) at which the CZ fit near zero, -CZ = 0.1 + 0.063 alpha_deg,
    carries the weight, limited to the -5..40 deg the starts keep to."""
    cz = params.mass * params.gravity / (_qbar(vt, h) * params.wing_area)
    return min(max((cz - 0.1) / 0.063, -5.0), 40.0)


# ---------------------------------------------------------------- the request's bounds

def test_a_zero_airspeed_is_refused_as_such():
    problem = _refusal(0.0)
    assert problem.path == ("vt",)
    assert problem.message == "V_t must be a finite airspeed > 0 ft/s, got 0.0"


def test_a_small_positive_airspeed_is_too_slow_not_invalid():
    problem = _refusal(0.5)
    assert problem.path == ("vt",)
    assert problem.message.startswith("V_t = 0.5 ft/s is too slow to trim at 0 ft")


def test_the_top_of_the_altitude_range_and_mach_one_are_accepted():
    high = trim(900.0, 50_000.0)               # altitude 0 to 50 000 ft, inclusive
    assert high.altitude == 50_000.0 and high.residual <= 1e-9
    sound = float(atmosphere.speed_of_sound(0.0))
    assert sound == pytest.approx(math.sqrt(1.4 * 1716.3 * 519.0))
    sonic = trim(sound)                        # the thrust tables cover Mach 0 to 1
    assert sonic.mach == 1.0 and sonic.residual <= 1e-9


@pytest.mark.parametrize("gamma, shown", [(math.pi / 2, "90"), (-math.pi / 2, "-90")])
def test_a_vertical_flight_path_is_refused(gamma, shown):
    problem = _refusal(600.0, 0.0, gamma)
    assert problem.path == ("gamma",)
    assert problem.message == ("flight-path angle must be finite and between -90 and 90 "
                               f"deg, got {shown} deg")


def test_a_steep_climb_below_ninety_degrees_trims():
    gamma = 1.2                                # 68.8 deg
    t = trim(300.0, 0.0, gamma)
    assert t.residual <= 1e-9
    assert t.theta == pytest.approx(t.alpha + gamma)
    assert t.xdot[4] == pytest.approx(300.0 * math.sin(gamma))


def test_the_default_altitude_is_sea_level():
    t = trim(502.0)
    assert t.altitude == 0.0 and t.x[4] == 0.0
    assert t.qbar == pytest.approx(_qbar(502.0, 0.0), rel=1e-12)


# ------------------------------------------------------- the solver's starting alphas

LIGHT = F16Parameters(mass=20.0)    # weight / wing area 2.1 lbf/ft^2: estimate below 40 deg
# even where qbar < 1 lbf/ft^2


@pytest.mark.parametrize("vt, h, params", [
    (502.0, 0.0, F16Parameters()),             # 2 deg: the book's trim is 2.1 deg
    (300.0, 20_000.0, F16Parameters(xcg=0.3)),
    (1100.0, 0.0, F16Parameters()),            # below zero (the table reaches -10 deg)
    (900.0, 50_000.0, F16Parameters()),
    (140.0, 0.0, F16Parameters()),             # beyond 40 deg: limited to 40
    (29.0, 0.0, LIGHT),
    (20.0, 0.0, LIGHT),
])
def test_the_first_start_is_the_lift_estimate(vt, h, params):
    starts = _initial_alphas(vt, h, params)
    assert starts[0] == pytest.approx(math.radians(_lift_estimate_deg(vt, h, params)),
                                      rel=1e-12, abs=1e-15)
    # then a spread over the tables' alpha range (-10..45 deg), in rad
    assert len(starts) == 5 and len(set(starts[1:])) == 4
    assert all(math.radians(-10.0) < a < math.radians(45.0) for a in starts)


@pytest.mark.parametrize("vt, h, xcg, alpha_deg", [(502.0, 0.0, 0.35, 2.11),
                                                   (200.0, 0.0, 0.35, 19.7),
                                                   (900.0, 0.0, 0.35, -0.31)])
def test_the_lift_estimate_is_near_the_trim(vt, h, xcg, alpha_deg):
    # the linear fit is good to a few degrees over the ordinary speeds
    params = F16Parameters(xcg=xcg)
    t = trim(vt, h, params=params)
    assert t.alpha_deg == pytest.approx(alpha_deg, abs=0.01)
    assert abs(math.degrees(_initial_alphas(vt, h, params)[0]) - t.alpha_deg) < 2.0


@pytest.fixture
def solver_calls(monkeypatch):
    """Every least-squares solve of the trim: its start, its residual evaluations and
    the |r|_inf it ended at."""
    calls = []
    solve = trim_module.least_squares

    def recorded(fun, x0, **kwargs):
        sol = solve(fun, x0, **kwargs)
        calls.append((np.array(x0, dtype=float), sol.nfev, float(np.max(np.abs(sol.fun)))))
        return sol

    monkeypatch.setattr(trim_module, "least_squares", recorded)
    return calls


@pytest.mark.parametrize("vt, h, gamma", [(502.0, 0.0, 0.0), (150.0, 0.0, 0.0),
                                          (700.0, 40_000.0, 0.1)])
def test_the_solver_starts_from_the_estimate_and_its_evaluations_are_counted(
        solver_calls, vt, h, gamma):
    t = trim(vt, h, gamma)
    assert solver_calls, "the trim ran no solve"
    start = solver_calls[0][0]
    assert start[2] == pytest.approx(math.radians(_lift_estimate_deg(vt, h, t.params)),
                                     rel=1e-12)
    lo = [0.0, -25.0, math.radians(-10.0)]
    hi = [1.0, 25.0, math.radians(45.0)]
    for z0, _, _ in solver_calls:
        assert np.all(z0 >= lo) and np.all(z0 <= hi)
    assert t.evaluations == sum(c[1] for c in solver_calls)
    assert isinstance(t.evaluations, int) and t.evaluations > 0


def test_every_start_is_tried_before_a_refusal(solver_calls):
    problem = _refusal(130.0)
    assert len(solver_calls) == 5
    assert [c[0][2] for c in solver_calls] == pytest.approx(_initial_alphas(
        130.0, 0.0, F16Parameters()))
    assert "alpha = 45 deg" in problem.message



@pytest.mark.parametrize("vt, h, gamma, xcg", [(150.0, 0.0, 0.0, 0.35),
                                               (200.0, 0.0, 0.0, 0.35),
                                               (300.0, 5000.0, 0.1, 0.35),
                                               (800.0, 20_000.0, -0.05, 0.3)])
def test_the_solver_stops_at_the_first_start_within_tol(solver_calls, vt, h, gamma, xcg):
    params = F16Parameters(xcg=xcg)
    # tol = 0: no start is accepted, every one is tried and the best residual reported
    problem = _refusal(vt, h, gamma, params=params, tol=0.0)
    runs = [(nfev, res) for _, nfev, res in solver_calls]
    assert len(runs) == 5
    assert f"residual {min(r for _, r in runs):.3g} (> 0)" in problem.message
    later = [k for k in range(1, 5) if runs[k][1] < runs[0][1]]
    if not later:
        pytest.skip("the first start is already the best here")
    k = min(later, key=lambda i: (runs[i][1], i))
    tol = runs[k][1]                       # accepted at |r| <= tol, so start k is the first
    first = next(i for i in range(5) if runs[i][1] <= tol)
    solver_calls.clear()
    t = trim(vt, h, gamma, params=params, tol=tol)
    assert len(solver_calls) == first + 1
    assert t.residual == runs[first][1] <= tol
    assert t.evaluations == sum(nfev for nfev, _ in runs[:first + 1])


def test_a_trim_converges_in_a_few_evaluations():
    # a well-posed 3 x 3 problem from the lift estimate: a few trust-region steps, not a
    # run to the evaluation limit (400)
    for vt, h in ((502.0, 0.0), (float(atmosphere.speed_of_sound(0.0)), 0.0),
                  (900.0, 50_000.0)):
        assert trim(vt, h).evaluations <= 30

# ------------------------------------------------------------------------ refusals

def test_table_3_6_2s_130_ft_s_row_is_beyond_the_tables():
    # The book's row has alpha = 45.6 deg (extrapolated); the search stops at 45 deg.
    problem = _refusal(130.0)
    assert problem.path == ()
    assert problem.message.startswith("no trim found for V_t = 130 ft/s, h = 0 ft, gamma = 0 "
                                      "deg, xcg = 0.35: residual ")
    assert problem.message.endswith(
        "; the solver stopped at the limit of alpha = 45 deg. " + TABLE_RANGE)


def test_the_lower_elevator_limit_is_named():
    problem = _refusal(150.0, params=F16Parameters(xcg=0.2))
    assert problem.message.startswith("no trim found for V_t = 150 ft/s, h = 0 ft, gamma = 0 "
                                      "deg, xcg = 0.2: residual ")
    assert problem.message.endswith(
        "; the solver stopped at the limit of elevator = -25 deg. " + TABLE_RANGE)


def test_a_refusal_away_from_the_limits_names_none_and_gives_gamma_in_degrees():
    gamma = -0.8
    problem = _refusal(150.0, 0.0, gamma, params=F16Parameters(xcg=0.45))
    assert problem.path == ()
    head = (f"no trim found for V_t = 150 ft/s, h = 0 ft, gamma = {math.degrees(gamma):g} "
            "deg, xcg = 0.45: residual ")
    assert head == ("no trim found for V_t = 150 ft/s, h = 0 ft, gamma = -45.8366 deg, "
                    "xcg = 0.45: residual ")
    assert problem.message.startswith(head)
    residual, tail = problem.message[len(head):].split(" ", 1)
    assert float(residual) > 1e-9
    assert tail == "(> 1e-09). " + TABLE_RANGE


def test_a_climb_refused_at_full_throttle_gives_gamma_in_degrees():
    problem = _refusal(600.0, 30_000.0, math.radians(30.0))
    assert problem.message.startswith("no trim found for V_t = 600 ft/s, h = 30000 ft, "
                                      "gamma = 30 deg, xcg = 0.35: residual ")
    assert "; the solver stopped at the limit of throttle = 1" in problem.message



def test_a_weight_just_above_full_thrust_needs_only_a_little_lift():
    # full thrust at alpha 45 deg carries all but half a pound: the least speed is where
    # qbar S |CZ|max carries that half pound
    thrust = 28_886.0 * math.sin(math.radians(45.0))       # engine.THRUST_MAXIMUM's largest
    cz_max = 2.248 + 0.19                                  # CZ's largest |value| + elevator
    params = F16Parameters(mass=(thrust + 0.5) / 32.17)
    weight = params.mass * params.gravity
    assert weight - thrust == pytest.approx(0.5)
    v_min = math.sqrt((weight - thrust) / (0.5 * 2.377e-3 * params.wing_area * cz_max))
    problem = _refusal(0.1, params=params)
    assert problem.path == ("vt",)
    assert problem.message.endswith(f"cannot carry the weight ({weight:.6g} lbf); trims need "
                                    f"V_t above about {v_min:.3g} ft/s there")

@pytest.mark.parametrize("params", [
    F16Parameters(),
    # numpy scalars are floats too; their arithmetic obeys numpy's error state
    F16Parameters(mass=np.float64(1.0 / 1.57e-3), wing_area=np.float64(300.0),
                  gravity=np.float64(32.17)),
])
@pytest.mark.parametrize("vt", [1e-155, 1e-200])
def test_an_unresolvable_airspeed_is_refused_without_a_warning(params, vt):
    # a steep climb, so the lift check lets it through; qbar underflows to or near zero
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        problem = _refusal(vt, 0.0, 1.5, params=params)
    assert problem.path == ("vt",)
    assert problem.message == (
        f"no trim found for V_t = {vt:g} ft/s, h = 0 ft, gamma = {math.degrees(1.5):g} deg, "
        "xcg = 0.35: the trim equations are not finite at any starting point (the airspeed "
        "is too small to resolve)")


# ------------------------------------------------------------------- the trim point

def test_the_trim_points_derivative_is_taken_with_its_parameters():
    params = F16Parameters(xcg=0.3, mass=600.0)
    t = trim(502.0, 0.0, 0.0, params=params)
    np.testing.assert_array_equal(t.xdot, state_derivative_one(t.x, t.u, params))
    np.testing.assert_allclose(t.xdot[[VT, ALPHA, THETA, Q, POW]], 0.0, atol=1e-9)
    # the same controls with the default parameters are not a trim
    other = state_derivative_one(t.x, t.u, F16Parameters())
    assert np.max(np.abs(other[[VT, ALPHA, Q]])) > 1e-3


def test_the_trim_points_arrays_are_read_only():
    t = trim(502.0)
    for arr in (t.x, t.u, t.xdot):
        assert not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0
