"""Control laws: the thesis's printed T, the LQR-plus-feed-forward identity,
stability facts and design-condition checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from smcsq import controllers, plants
from smcsq.errors import InputError
from smcsq.spec import Design

from .conftest import random_plant

THESIS_T = np.array([
    [0.6738, -1.3278, -1.0004, -0.8526, 0.1536, 0.0422, -0.2322, 0.0833],
    [0.5329, 34.9241, 429.1039, 35.4328, -0.0169, 0.6982, 18.8197, 0.6807]])


def msd_design(cart: int) -> Design:
    Q = np.eye(8)
    Q[cart - 1, cart - 1] = 1e9
    return Design(Q=Q, R=10 * np.eye(2), gamma=20.0)


def test_T_reproduces_thesis_eq_121(msd):
    laws = controllers.design_laws(msd, msd_design(3), ["squaring"])
    T = laws["squaring"].T
    # Equal to the thesis's four printed decimals.
    np.testing.assert_array_equal(np.round(T, 4), THESIS_T)
    # And T B is the matrix the design notes quote (fact 3).
    np.testing.assert_allclose(T @ msd.B, [[0.1536, 0.0833], [-0.0169, 0.6807]], atol=5e-5)


@pytest.mark.parametrize("cart", [1, 3])
def test_lqr_gain_matches_python_control(msd, cart):
    import control

    d = msd_design(cart)
    K = controllers.lqr_gain(msd, d)
    K_ref, _, closed_loop = control.lqr(msd.A, msd.B, d.Q, d.R)
    np.testing.assert_allclose(K, K_ref, rtol=1e-10, atol=0)
    # And the gain stabilises: the closed loop's eigenvalues are python-control's.
    eig = np.sort_complex(np.linalg.eigvals(msd.A - msd.B @ K))
    np.testing.assert_allclose(eig, np.sort_complex(closed_loop), rtol=1e-8)
    assert eig.real.max() < 0


def test_lqr_gain_solves_the_riccati_equation(msd):
    # K = R^-1 B^T X with X the stabilising solution of A^T X + X A - X B R^-1 B^T X + Q = 0.
    d = msd_design(3)
    K = controllers.lqr_gain(msd, d)
    X = solve_continuous_are(msd.A, msd.B, d.Q, d.R)
    A, B = msd.A, msd.B
    residual = A.T @ X + X @ A - X @ B @ np.linalg.solve(d.R, B.T @ X) + d.Q
    assert np.abs(residual).max() < 1e-6 * np.abs(d.Q).max()
    np.testing.assert_allclose(K, np.linalg.solve(d.R, B.T @ X), rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_thesis_law_is_lqr_plus_feedforward(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 2 + seed % 2
    plant = random_plant(rng, n, m)
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    Q[0, 0] = 1e4
    design = Design(Q=Q, R=np.diag(rng.uniform(0.5, 5.0, m)), gamma=3.0 + seed)
    law = controllers.design_laws(plant, design, ["squaring"])["squaring"]
    K = controllers.lqr_gain(plant, design)
    g = design.gamma
    Ag = plant.A + g * np.eye(n)
    for _ in range(5):
        x, xd, xdd = rng.standard_normal((3, n))
        u_thesis = -np.linalg.solve(plant.B.T @ plant.B, law.T) @ (Ag @ x - g * xd - xdd)
        u_identity = -K @ x + K @ np.linalg.solve(Ag, g * xd + xdd)
        u_affine = -law.Kx @ x + law.Fd @ xd + law.Fdd @ xdd
        scale = np.abs(u_identity).max()
        np.testing.assert_allclose(u_thesis, u_identity, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(u_affine, u_identity, rtol=0, atol=1e-10 * scale)
    # Hence its closed loop is the LQR one.
    np.testing.assert_allclose(np.sort_complex(law.closed_loop_eigenvalues),
                               np.sort_complex(np.linalg.eigvals(plant.A - plant.B @ K)),
                               rtol=1e-8)


@pytest.mark.parametrize("cart, exact_stable", [(1, False), (2, True), (3, True), (4, False)])
def test_stability_facts(msd, cart, exact_stable):
    laws = controllers.design_laws(msd, msd_design(cart), ["squaring", "squaring_exact"])
    assert laws["squaring"].stability == "stable"
    exact = laws["squaring_exact"]
    assert exact.stable is exact_stable
    if not exact_stable:
        # Design notes, fact 2: an eigenvalue near +27.7.
        assert np.max(exact.closed_loop_eigenvalues.real) == pytest.approx(27.7, abs=0.1)


def test_exact_law_makes_s_invariant_thesis_law_does_not(msd):
    laws = controllers.design_laws(msd, msd_design(3), ["squaring", "squaring_exact"])
    exact, thesis = laws["squaring_exact"], laws["squaring"]
    # sdot = T (xdot - xdot_d + g xt) = (T - T B L) w: zero for the exact law only.
    np.testing.assert_allclose(exact.T @ msd.B @ exact.L, exact.T, atol=1e-9)
    gap = thesis.T - thesis.T @ msd.B @ thesis.L
    assert np.linalg.norm(gap) > 1.0


def test_pseudo_inverse_law(msd):
    d = msd_design(3)
    law = controllers.design_laws(msd, d, ["pseudo_inverse"])["pseudo_inverse"]
    Bp = np.linalg.pinv(msd.B)
    np.testing.assert_allclose(law.Kx, Bp @ (msd.A + 20 * np.eye(8)), rtol=1e-14)
    np.testing.assert_allclose(law.W, np.eye(8))
    # Only the actuated velocities are driven: the unactuated directions keep A's
    # dynamics, so the double zero of free translation remains (marginal).
    assert law.stability == "marginal"


def test_lqr_tracker(msd):
    d = msd_design(3)
    law = controllers.design_laws(msd, d, ["lqr"])["lqr"]
    K = controllers.lqr_gain(msd, d)
    np.testing.assert_allclose(law.Kx, K)
    np.testing.assert_allclose(law.Fd, K)
    assert law.W is None and law.stable


def test_single_input_is_schkoda_special_case():
    plant = plants.matrix_plant([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]])
    design = Design(Q=np.diag([100.0, 1.0]), R=np.eye(1), gamma=5.0)
    laws = controllers.design_laws(plant, design, list(controllers.LAWS))
    sq = laws["squaring"]
    assert sq.T.shape == (1, 2) and sq.L.shape == (1, 2)
    # m = 1: B^T B is a scalar, and the thesis law is the LQR law plus feed-forward.
    np.testing.assert_allclose(sq.Kx, controllers.lqr_gain(plant, design), rtol=1e-10)
    assert all(law.Kx.shape == (1, 2) for law in laws.values())


@pytest.mark.parametrize("Q, R, gamma, field, text", [
    (np.diag([1, -1.0]), np.eye(1), 1.0, ("design", "Q"), "positive semi-definite"),
    (np.array([[1, 0.5], [0, 1.0]]), np.eye(1), 1.0, ("design", "Q"), "symmetric"),
    (np.eye(2), np.zeros((1, 1)), 1.0, ("design", "R"), "positive definite"),
    (np.eye(2), np.eye(1), 0.0, ("design", "gamma"), "> 0"),
    (np.eye(3), np.eye(1), 1.0, ("design", "Q"), "2x2"),
])
def test_design_checks(Q, R, gamma, field, text):
    plant = plants.matrix_plant([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    with pytest.raises(InputError, match=text) as info:
        controllers.check_design(plant, Design(Q=Q, R=R, gamma=gamma))
    assert info.value.problems[0].path == field


def test_design_checks_plant_conditions():
    ok = Design(Q=np.eye(2), R=np.eye(1), gamma=1.0)
    singular = plants.matrix_plant([[-1.0, 1.0], [0.0, -2.0]], [[0.0], [1.0]])
    with pytest.raises(InputError, match="singular") as info:
        controllers.check_design(singular, ok)
    assert info.value.problems[0].path == ("design", "gamma")
    rank = plants.matrix_plant(np.eye(2), [[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(InputError, match="full column rank"):
        controllers.check_design(rank, Design(Q=np.eye(2), R=np.eye(2), gamma=3.0))
    unstab = plants.matrix_plant(np.eye(2), [[1.0], [0.0]])
    with pytest.raises(InputError, match="not stabilisable"):
        controllers.check_design(unstab, Design(Q=np.eye(2), R=np.eye(1), gamma=3.0))
    # Stabilisable though not controllable: a stable unreachable mode is fine.
    fine = plants.matrix_plant([[1.0, 0.0], [0.0, -1.0]], [[1.0], [0.0]])
    controllers.check_design(fine, Design(Q=np.eye(2), R=np.eye(1), gamma=3.0))


def test_unweighted_mode_on_axis_is_rejected():
    # A double integrator with Q weighting neither state: the LQR problem is ill-posed.
    plant = plants.matrix_plant([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    with pytest.raises(InputError, match="imaginary axis"):
        controllers.check_design(plant, Design(Q=np.zeros((2, 2)), R=np.eye(1), gamma=1.0))


def test_classify_stability():
    assert controllers.classify_stability(np.array([-1.0, -2 + 1j])) == "stable"
    assert controllers.classify_stability(np.array([-1.0, 0.0])) == "marginal"
    assert controllers.classify_stability(np.array([-1.0, 1e-3])) == "unstable"


def test_aircraft_pseudo_inverse_loses_elevator_unstable(aircraft):
    # With the elevator gone, pinv's closed loop has a real eigenvalue near +2.03.
    Q = np.eye(4)
    Q[1, 1] = 1e9
    d = Design(Q=Q, R=np.diag([1000.0, 0.01]), gamma=20.0)
    law = controllers.design_laws(aircraft, d, ["pseudo_inverse"])["pseudo_inverse"]
    Be = aircraft.B @ np.diag([0.0, 1.0])
    assert np.max(np.linalg.eigvals(aircraft.A - Be @ law.Kx).real) == pytest.approx(2.03,
                                                                                      abs=0.01)
