"""The continuous algebraic Riccati equation ``A^T X + X A - X B R^-1 B^T X + Q = 0``.

Below :data:`FAST_FROM` states smcsq solves it exactly as python-control's ``lqr`` does
without slycot (``scipy.linalg.solve_continuous_are``, a QZ decomposition of the
``2n + m`` extended Hamiltonian pencil), so the gains of every committed scenario are
the same to the last bit. From :data:`FAST_FROM` states on (a chain of 50 carts or
more), where that QZ step costs seconds (9.9 s for 400 states on the loaded development
machine), it solves the equation by

1. the scaled Newton iteration for the matrix sign function of the Hamiltonian
   ``H = [[A, -G], [-Q, -A^T]]`` (``G = B R^-1 B^T``; one ``2n x 2n`` LU inverse per
   step, determinant scaling until the iteration settles; Roberts 1971, Byers 1987), whose
   stable invariant subspace gives ``X`` by one least-squares solve;
2. Newton-Kleinman refinement: the correction ``E`` of ``X`` solves the Lyapunov equation
   ``Ak^T E + E Ak + Res(X) = 0`` with the closed loop ``Ak = A - G X``, itself solved by
   the sign iteration of ``Ak`` (``n x n`` inverses); one or two steps take the residual
   from about 1e-8 to the rounding level (about 1e-12 relative for 400 carts, below
   scipy's 2e-11).

The fast path accepts its answer only when it is certified: the relative residual
``||Res(X)||_1 / ||X||_1`` is below :data:`ACCEPT` and the Lyapunov sign iteration of the
closed loop converged to ``-I`` (every closed-loop eigenvalue in the open left
half-plane), which makes ``X`` the stabilising solution. Anything else (no convergence,
a singular step, a residual above the bound) falls back to scipy, so the result is never
worse than scipy's. The bound is absolute, so an ill-conditioned problem whose rounding
floor lies above it (a random unstable plant with a rank-one Q: ``X`` of condition 1e18,
residual 4e-8 from scipy and the sign path alike) is solved by scipy, correctly but
without the speed-up. SLICOT (slycot's ``sb02md``/``sb02od``) was measured too and
rejected: ``sb02md`` unscaled missed the 400-state cart chain's residual by 1e-2 and
``sb02od`` was only 1.3x faster than scipy (``benchmarks/bench_riccati.py``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

# From this many states on the sign-function path is used (its crossover with scipy's
# QZ is near 40 states on the development machine; 100 keeps every committed scenario --
# at most 12 states -- and every catalogue plant on scipy's path, bit for bit).
FAST_FROM = 100
# The relative residual the fast path must reach to be accepted.
ACCEPT = 1e-10
_SIGN_TOL = 1e-10
_LYAP_TOL = 1e-10
# Newton-Kleinman stops at this relative residual (scipy's own is about 2e-11).
_REFINED = 1e-12
_MAXIT = 60


def solve_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
               method: str = "auto") -> np.ndarray:
    """The stabilising solution ``X``; ``method`` is ``"auto"`` (scipy below
    :data:`FAST_FROM` states, else the sign function with fallback to scipy),
    ``"scipy"`` or ``"sign"`` (the fast path at any size, still with the fallback)."""
    n = A.shape[0]
    if method == "scipy" or (method == "auto" and n < FAST_FROM):
        return scipy.linalg.solve_continuous_are(A, B, Q, R)
    if method not in ("auto", "sign"):
        raise ValueError(f"unknown Riccati method {method!r}")
    X = sign_care(A, B, Q, R)
    if X is None:
        return scipy.linalg.solve_continuous_are(A, B, Q, R)
    return X


def relative_residual(A: np.ndarray, G: np.ndarray, Q: np.ndarray, X: np.ndarray) -> float:
    """``||A^T X + X A - X G X + Q||_1 / ||X||_1`` (``G = B R^-1 B^T``)."""
    res = _residual(A, G, Q, X)
    return float(np.linalg.norm(res, 1) / max(np.linalg.norm(X, 1), np.finfo(float).tiny))


def _residual(A: np.ndarray, G: np.ndarray, Q: np.ndarray, X: np.ndarray) -> np.ndarray:
    AX = A.T @ X
    res = AX + AX.T - X @ G @ X + Q
    return 0.5 * (res + res.T)


def _scaled_inverse_step(Z: np.ndarray, scale: bool) -> tuple[np.ndarray, float] | None:
    """``Z^-1`` (LAPACK ``getrf``, then ``getrs`` on the identity: twice as fast here
    as ``getri``) and the determinant scale
    ``|det Z|^(-1/N)`` (1 when not scaling); None when ``Z`` is singular or not finite."""
    lu, piv, info = lapack.dgetrf(Z)
    if info != 0 or not np.all(np.isfinite(lu)):
        return None
    diag = np.abs(np.diag(lu))
    c = float(np.exp(-np.mean(np.log(diag)))) if scale else 1.0
    Zi, info = lapack.dgetrs(lu, piv, np.eye(Z.shape[0]))
    if info != 0:
        return None
    return Zi, c


def sign_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray,
              R: np.ndarray) -> np.ndarray | None:
    """The fast path (module docstring); None when it cannot certify its answer."""
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))
    n = A.shape[0]
    with np.errstate(all="ignore"):
        try:
            G = B @ np.linalg.solve(R, B.T)
        except np.linalg.LinAlgError:
            return None
        G = 0.5 * (G + G.T)
        Z = np.block([[A, -G], [-Q, -A.T]])
        scale = True
        for _ in range(_MAXIT):
            step = _scaled_inverse_step(Z, scale)
            if step is None:
                return None
            Zi, c = step
            Zn = 0.5 * (c * Z + Zi / c)
            change = np.linalg.norm(Zn - Z, 1) / np.linalg.norm(Zn, 1)
            Z = Zn
            if not np.isfinite(change):
                return None
            if change < 1e-2:  # quadratic convergence from here: scaling only slows it
                scale = False
            if change < _SIGN_TOL:
                break
        else:
            return None
        # The stable subspace of H is the null space of sign(H) + I:
        # [W12; W22 + I] X = -[W11 + I; W21].
        eye = np.eye(n)
        M = np.vstack([Z[:n, n:], Z[n:, n:] + eye])
        rhs = -np.vstack([Z[:n, :n] + eye, Z[n:, :n]])
        X, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        X = 0.5 * (X + X.T)
        if not np.all(np.isfinite(X)):
            return None
        stable = False
        for _ in range(3):  # Newton-Kleinman corrections
            res = _residual(A, G, Q, X)
            if stable and np.linalg.norm(res, 1) <= _REFINED * np.linalg.norm(X, 1):
                break
            E, stable = _lyapunov_sign(A - G @ X, res)
            if E is None:
                return None
            X = X + E
            X = 0.5 * (X + X.T)
        if not stable or not np.all(np.isfinite(X)):
            return None
        if relative_residual(A, G, Q, X) > ACCEPT:
            return None
    return X


def _lyapunov_sign(Ak: np.ndarray, C: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """``E`` with ``Ak^T E + E Ak + C = 0`` by the sign iteration of ``Ak`` (Roberts):
    ``A <- (cA + A^-1/c)/2``, ``C <- (cC + A^-T C A^-1/c)/2``, ``E = C_inf / 2``; and
    whether ``Ak`` was stable (the iteration's limit is ``-I``)."""
    n = Ak.shape[0]
    Aj, Cj = Ak.copy(), C.copy()
    scale = True
    for _ in range(_MAXIT):
        step = _scaled_inverse_step(Aj, scale)
        if step is None:
            return None, False
        Ai, c = step
        An = 0.5 * (c * Aj + Ai / c)
        Cn = 0.5 * (c * Cj + (Ai.T @ Cj @ Ai) / c)
        change = np.linalg.norm(An - Aj, 1) / np.linalg.norm(An, 1)
        Aj, Cj = An, 0.5 * (Cn + Cn.T)
        if not np.isfinite(change):
            return None, False
        if change < 1e-2:
            scale = False
        if change < _LYAP_TOL:
            break
    else:
        return None, False
    stable = bool(np.linalg.norm(Aj + np.eye(n), 1) <= 1e-8)
    return 0.5 * Cj, stable


__all__ = ["ACCEPT", "FAST_FROM", "relative_residual", "sign_care", "solve_care"]
