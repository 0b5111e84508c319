"""The Dryden model's survivor of mutation testing (mutation/results/dryden.json) killed:
a realisation is a function of its standard normals through the *Cholesky* factors of
the filters' covariances (the unique lower-triangular factors with a positive diagonal),
so a seed gives the same gust whichever factorisation would also square to them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov

from smcsq.models.dryden import dryden_parameters, forming_filters, gust_from_normals


def test_a_realisation_uses_the_cholesky_factors_of_the_covariances():
    p = dryden_parameters(altitude=5000.0, airspeed=300.0, intensity="moderate")
    step = 0.05
    Z = np.random.default_rng(7).standard_normal((3, 1, 2))
    _, w = gust_from_normals(p, step, Z.copy())
    A, B, C = forming_filters(p)[1]
    # stationary state covariance of the w filter (A P + P A^T + pi B B^T = 0); its
    # output variance is sigma_w^2 (MIL-F-8785C)
    P = solve_continuous_lyapunov(A, -math.pi * (B @ B.T))
    np.testing.assert_allclose((C @ P @ C.T).item(), p.sigma_w**2, rtol=1e-10)
    x0 = np.linalg.cholesky(P) @ Z[1:3, 0, 0]
    np.testing.assert_allclose(w[0, 0], (C @ x0).item(), rtol=1e-10)
    # one step: x1 = Phi x0 + chol(Qd) z1, Qd = int_0^h e^{As} pi B B^T e^{A^T s} ds
    # (Van Loan)
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A, math.pi * (B @ B.T), A.T
    E = expm(M * step)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    x1 = Phi @ x0 + np.linalg.cholesky(0.5 * (Qd + Qd.T)) @ Z[1:3, 0, 1]
    np.testing.assert_allclose(w[0, 1], (C @ x1).item(), rtol=1e-9)


def test_the_transition_matrix_guard_refuses_more_than_round_off_above_the_diagonal():
    """_lower_triangular: entries above the diagonal up to 1e-12 of the largest |entry|
    (at least 1) are round-off and dropped; more is an internal error, on the first
    superdiagonal as anywhere else."""
    from smcsq.models.dryden import _lower_triangular

    L = np.array([[0.5, 0.0, 0.0], [0.2, 0.4, 0.0], [0.1, 0.3, 0.9]])
    noisy = L.copy()
    noisy[0, 2] = 0.9e-12
    np.testing.assert_array_equal(_lower_triangular(noisy), L)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        bad = L.copy()
        bad[i, j] = 1.5e-12  # above 1e-12 x max(1, 0.9), below twice that
        with pytest.raises(RuntimeError, match="not lower triangular"):
            _lower_triangular(bad)
    big = 1e3 * L
    big[0, 1] = 0.9e-9  # relative to the largest entry, 900
    np.testing.assert_array_equal(_lower_triangular(big), 1e3 * L)
    big[0, 1] = 1.1e-9
    with pytest.raises(RuntimeError):
        _lower_triangular(big)
