"""The Riccati solver of large plants (smcsq.control.riccati): the sign-function path
against scipy's QZ solver and python-control, its certificate (residual and closed-loop
stability) and its fallback; small plants stay on scipy's path bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.linalg import solve_continuous_are

from smcsq.base.spec import Design
from smcsq.control import laws, riccati
from smcsq.models import plants

from .conftest import random_plant


def residual(A, B, Q, R, X):
    """Relative CARE residual, computed here independently of the module."""
    res = A.T @ X + X @ A - X @ B @ np.linalg.solve(R, B.T @ X) + Q
    return np.linalg.norm(res, 1) / np.linalg.norm(X, 1)


def weights(rng, n, m):
    M = rng.standard_normal((n, n))
    Q = M @ M.T / n + 0.1 * np.eye(n)
    N = rng.standard_normal((m, m))
    return Q, N @ N.T + 0.5 * np.eye(m)


def cart_problem(N, cart=3):
    plant = plants.mass_spring_damper(N, [1, N])
    Q = np.eye(2 * N)
    Q[cart - 1, cart - 1] = 1e9
    return plant.A, plant.B, Q, 10 * np.eye(2)


def check_against_scipy(A, B, Q, R, X, rtol=1e-8):
    X_ref = solve_continuous_are(A, B, Q, R)
    assert np.linalg.norm(X - X_ref, 1) <= rtol * np.linalg.norm(X_ref, 1)
    # at least as accurate as scipy's own answer (to a rounding margin)
    assert residual(A, B, Q, R, X) <= max(10 * residual(A, B, Q, R, X_ref), 1e-12)
    assert np.array_equal(X, X.T)
    # the stabilising solution: A - B R^-1 B^T X is Hurwitz, X is positive semi-definite
    K = np.linalg.solve(R, B.T @ X)
    assert np.linalg.eigvals(A - B @ K).real.max() < 0
    assert np.linalg.eigvalsh(X).min() > -1e-10 * np.linalg.norm(X, 2)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n,m", [(3, 1), (12, 2), (40, 5)])
def test_sign_path_matches_scipy_on_random_plants(seed, n, m):
    rng = np.random.default_rng(100 * n + seed)
    plant = random_plant(rng, n, m)  # unstable in general
    Q, R = weights(rng, n, m)
    X = riccati.sign_care(plant.A, plant.B, Q, R)
    assert X is not None
    check_against_scipy(plant.A, plant.B, Q, R, X)


@pytest.mark.parametrize("N", [50, 64])
def test_auto_path_of_large_cart_chains_matches_scipy(N):
    # 100 and 128 states (the fast path), with the 1e9 tracking weight of the thesis.
    A, B, Q, R = cart_problem(N)
    assert A.shape[0] >= riccati.FAST_FROM
    X = riccati.solve_care(A, B, Q, R)
    check_against_scipy(A, B, Q, R, X)


def test_large_lqr_gain_matches_python_control():
    import control

    rng = np.random.default_rng(7)
    n, m = riccati.FAST_FROM + 10, 3
    plant = random_plant(rng, n, m)
    Q, R = weights(rng, n, m)
    K = laws.lqr_gain(plant, Design(Q=Q, R=R, gamma=1.0))
    K_ref, _, closed_loop = control.lqr(plant.A, plant.B, Q, R)
    np.testing.assert_allclose(K, K_ref, rtol=1e-7, atol=1e-9 * np.abs(K_ref).max())
    eig = np.sort_complex(np.linalg.eigvals(plant.A - plant.B @ K))
    np.testing.assert_allclose(eig, np.sort_complex(closed_loop), rtol=1e-7, atol=1e-9)


def test_small_plants_stay_on_scipys_path_bit_for_bit():
    # every committed scenario has at most 12 states: its gains must not change by a bit
    A, B, Q, R = cart_problem(4)
    assert np.array_equal(riccati.solve_care(A, B, Q, R), solve_continuous_are(A, B, Q, R))
    A, B, Q, R = cart_problem((riccati.FAST_FROM - 1) // 2)
    assert np.array_equal(riccati.solve_care(A, B, Q, R), solve_continuous_are(A, B, Q, R))


def test_an_unstabilisable_plant_is_not_certified():
    # mode 2 is unstable and unreachable: no stabilising solution exists, and the sign
    # path must not return a solution of the equation that leaves it unstable
    A = np.diag([1.0, 2.0])
    B = np.array([[1.0], [0.0]])
    assert riccati.sign_care(A, B, np.eye(2), np.eye(1)) is None


def test_what_the_fast_path_cannot_certify_goes_to_scipy(monkeypatch):
    A, B, Q, R = cart_problem(50)
    calls = []
    real = scipy.linalg.solve_continuous_are

    def counted(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(scipy.linalg, "solve_continuous_are", counted)
    monkeypatch.setattr(riccati, "sign_care", lambda *a: None)
    X = riccati.solve_care(A, B, Q, R)
    assert calls == [1]
    assert residual(A, B, Q, R, X) < 1e-9


def test_the_certificate_rejects_a_loose_residual(monkeypatch):
    # with an acceptance bound below what rounding allows nothing is certified
    A, B, Q, R = cart_problem(3)
    monkeypatch.setattr(riccati, "ACCEPT", 0.0)
    assert riccati.sign_care(A, B, Q, R) is None


def test_unknown_method_is_refused():
    A, B, Q, R = cart_problem(2)
    with pytest.raises(ValueError, match="unknown Riccati method"):
        riccati.solve_care(A, B, Q, R, method="qr")


@pytest.mark.parametrize("cart", [1, 8, 15])
def test_sign_path_with_inputs_weighted_four_decades_apart(cart):
    A, B, Q, _ = cart_problem(15, cart=cart)
    R = np.diag([1e-2, 1e2])
    X = riccati.sign_care(A, B, Q, R)
    assert X is not None
    check_against_scipy(A, B, Q, R, X, rtol=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_an_ill_conditioned_problem_is_left_to_scipy(seed):
    # Q of rank one on a random (unstable) plant: X has condition ~1e18 and no method
    # gets the residual below ~1e-8 (scipy: 4.5e-8 for seed 0, the sign path 3.7e-8,
    # Newton-Kleinman no better); the sign path does not certify that (ACCEPT), and the
    # answer is scipy's, bit for bit
    rng = np.random.default_rng(seed)
    n, m = 30, 2
    plant = random_plant(rng, n, m)
    c = rng.standard_normal((1, n))
    Q = c.T @ c
    R = np.diag([1e-2, 1e2])
    assert riccati.sign_care(plant.A, plant.B, Q, R) is None
    assert np.array_equal(riccati.solve_care(plant.A, plant.B, Q, R, method="sign"),
                          solve_continuous_are(plant.A, plant.B, Q, R))


def test_lqr_of_a_chain_of_carts_tracking_its_middle():
    # the thesis's chain scaled up: 120 carts, cart 60 tracked at weight 1e9
    A, B, Q, R = cart_problem(60, cart=60)
    K = laws.lqr_gain(plants.matrix_plant(A, B), Design(Q=Q, R=R, gamma=20.0))
    X_ref = solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ X_ref), rtol=1e-7,
                               atol=1e-9 * np.abs(K).max())


def test_the_scaled_inverse_step_is_the_inverse_and_the_determinant_scale():
    Z = np.array([[2.0, 1.0, 0.0], [0.5, 3.0, 1.0], [0.0, -1.0, 4.0]])
    Zi, c = riccati._scaled_inverse_step(Z, True)
    np.testing.assert_allclose(Zi, np.linalg.inv(Z), rtol=1e-14, atol=1e-15)
    assert c == pytest.approx(abs(np.linalg.det(Z)) ** (-1 / 3), rel=1e-14)
    Zi1, c1 = riccati._scaled_inverse_step(Z, False)
    assert c1 == 1.0 and np.array_equal(Zi1, Zi)


@pytest.mark.parametrize("Z", [np.zeros((2, 2)), np.array([[1.0, 2.0], [2.0, 4.0]]),
                               np.array([[1.0, np.nan], [0.0, 1.0]]),
                               np.array([[np.inf, 0.0], [0.0, 1.0]])])
def test_a_singular_or_not_finite_step_is_none(Z):
    assert riccati._scaled_inverse_step(Z, True) is None


def test_the_lyapunov_sign_iteration_solves_the_lyapunov_equation():
    rng = np.random.default_rng(5)
    n = 6
    Ak = rng.standard_normal((n, n)) - 4.0 * np.eye(n)
    assert np.linalg.eigvals(Ak).real.max() < 0
    M = rng.standard_normal((n, n))
    C = M @ M.T
    E, stable = riccati._lyapunov_sign(Ak, C)
    assert stable is True
    np.testing.assert_allclose(Ak.T @ E + E @ Ak + C, 0.0, atol=1e-10 * np.abs(C).max())
    np.testing.assert_allclose(E, scipy.linalg.solve_continuous_lyapunov(Ak.T, -C),
                               rtol=1e-9, atol=1e-12)


def test_the_lyapunov_sign_iteration_tells_an_unstable_or_singular_matrix():
    E, stable = riccati._lyapunov_sign(np.diag([1.0, -2.0]), np.eye(2))
    assert stable is False and E is not None  # the sign is diag(1, -1), not -I
    assert riccati._lyapunov_sign(np.zeros((2, 2)), np.eye(2)) == (None, False)


def test_a_singular_input_weight_or_an_undamped_hamiltonian_is_not_certified():
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    assert riccati.sign_care(A, B, np.eye(2), np.zeros((1, 1))) is None  # R singular
    # Q = 0 on an undamped oscillator: the Hamiltonian has eigenvalues +-i, no sign
    assert riccati.sign_care(A, B, np.zeros((2, 2)), np.eye(1)) is None


def test_the_relative_residual_is_the_one_norm_ratio():
    A, B, Q, R = cart_problem(3)
    X = solve_continuous_are(A, B, Q, R)
    G = B @ np.linalg.solve(R, B.T)
    X1 = X + 1e-3 * np.eye(X.shape[0])
    res = A.T @ X1 + X1 @ A - X1 @ G @ X1 + Q
    assert riccati.relative_residual(A, G, Q, X1) == pytest.approx(
        np.linalg.norm(res, 1) / np.linalg.norm(X1, 1), rel=1e-12)
    # X = 0: the residual is Q, over the smallest positive float rather than 0
    Q0 = 0.5 * np.eye(X.shape[0])
    assert riccati.relative_residual(A, G, Q0, np.zeros_like(X)) == pytest.approx(
        0.5 / np.finfo(float).tiny, rel=1e-12)


def test_the_certificate_always_includes_the_closed_loop_stability(monkeypatch):
    # however small the sign-function residual, X is accepted only with the Lyapunov
    # iteration's verdict that A - G X is stable
    A, B, Q, R = cart_problem(3)
    calls = []

    def unstable(Ak, C):
        calls.append(1)
        return np.zeros_like(C), False

    monkeypatch.setattr(riccati, "_lyapunov_sign", unstable)
    assert riccati.sign_care(A, B, Q, R) is None
    assert calls


def test_the_sign_path_raises_no_floating_point_warning():
    import warnings

    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    rng = np.random.default_rng(0)
    plant = random_plant(rng, 30, 2)
    c = rng.standard_normal((1, 30))
    with warnings.catch_warnings(), np.errstate(all="warn"):
        warnings.simplefilter("error")
        assert riccati.sign_care(A, B, np.zeros((2, 2)), np.eye(1)) is None
        assert riccati.sign_care(A, B, np.eye(2), np.zeros((1, 1))) is None
        riccati.sign_care(plant.A, plant.B, c.T @ c, np.diag([1e-2, 1e2]))
        riccati._scaled_inverse_step(np.zeros((2, 2)), True)


def test_which_path_solve_care_takes(monkeypatch):
    # scipy below FAST_FROM states (or asked for), the sign path from FAST_FROM on, and
    # its answer is the one returned
    calls = []
    sentinel = np.full((2, 2), 7.0)

    def spy(A, B, Q, R):
        calls.append((A.shape[0], R))
        return sentinel

    monkeypatch.setattr(riccati, "sign_care", spy)
    A, B, Q, R = cart_problem(riccati.FAST_FROM // 2)  # exactly FAST_FROM states
    assert A.shape[0] == riccati.FAST_FROM
    assert riccati.solve_care(A, B, Q, R) is sentinel
    assert calls == [(riccati.FAST_FROM, R)]
    assert riccati.solve_care(A, B, Q, R, method="sign") is sentinel
    assert np.array_equal(riccati.solve_care(A, B, Q, R, method="scipy"),
                          solve_continuous_are(A, B, Q, R))
    small = cart_problem(3)
    assert np.array_equal(riccati.solve_care(*small), solve_continuous_are(*small))
    assert len(calls) == 2
