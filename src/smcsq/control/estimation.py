"""State estimators for a controller that sees only its sensors (issue 26).

The estimator's model is the controller's design plant, possibly augmented with the
forming filters of the disturbances it knows (the Dryden gust filters)::

    x_e' = A_e x_e + B_e u + G w,     E[w w^T] = Q_w delta   (process noise, PSD)
    y    = C_e x_e + v,               E[v v^T] = R_v delta   (measurement noise, PSD)

* ``kalman``, continuous: the steady-state Kalman-Bucy filter, ``P`` from the filter
  Riccati equation ``A P + P A^T - P C^T R_v^-1 C P + G Q_w G^T = 0`` and
  ``L = P C^T R_v^-1`` (python-control's ``lqe``); ``P`` is the stationary covariance
  of the estimation error.
* ``kalman``, digital (a controller sampled every ``T``): the model discretised exactly
  at ``T`` (zero-order hold on ``u``; ``Q_d`` the exact covariance of the integrated
  process noise, Van Loan), measurement variance ``R_d`` per sample, and the
  steady-state predictor of python-control's ``dlqe``,
  ``x[k+1] = A_d x[k] + B_d u[k] + L (y[k] - C x[k])``, ``L = A_d P C^T (C P C^T +
  R_d)^-1``; ``P`` (discrete Riccati) is the error covariance at the sampling instants.
* ``luenberger``: ``L`` places the eigenvalues of ``A - L C`` (of ``A_d - L C`` at the
  poles ``exp(s T)`` for a digital controller) on the poles asked for.

``readout`` maps the estimator's states to what the law feeds back: the estimate of
the tracked output ``y = x + (output disturbances)``, the estimate of ``x`` when no
disturbance is added to the output.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.spec import Array, frozen_array

# A mode is unobservable when the smallest singular value of [A - lambda I; C] is below
# this fraction of the largest (PBH test, the sensors' rows scaled to the size of A).
_PBH_TOL = 1e-9


@dataclass(frozen=True)
class NoiseModel:
    """The estimator's model and noise intensities (module docstring). ``n`` is the
    plant's state count (the first ``n`` model states are the plant's); ``sources``
    name where each part of the noise came from (for ``smcsq design``)."""

    A: Array
    B: Array
    G: Array
    Qw: Array
    C: Array
    Rv: Array
    Rd: Array | None
    readout: Array
    n: int
    sources: tuple[str, ...] = ()


@dataclass(frozen=True)
class EstimatorDesign:
    """A designed estimator: ``x_e' = A x_e + B u + L (y - C x_e)`` (continuous) or the
    predictor ``x_e[k+1] = Ad x_e[k] + Bd u[k] + L (y[k] - C x_e[k])`` every
    ``sample_time`` (digital)."""

    kind: str
    L: Array
    A: Array
    B: Array
    C: Array
    readout: Array
    poles: Array
    P: Array | None = None
    sample_time: float | None = None
    Ad: Array | None = None
    Bd: Array | None = None
    sources: tuple[str, ...] = ()

    @property
    def size(self) -> int:
        return int(self.A.shape[0])

    def facts(self) -> dict[str, object]:
        """JSON-ready facts (manifest, ``smcsq design``)."""
        order = np.lexsort((self.poles.imag, self.poles.real))
        out: dict[str, object] = {
            "type": self.kind, "states": self.size,
            "time": "discrete" if self.sample_time is not None else "continuous",
            "gain": np.asarray(self.L).tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles[order]],
        }
        if self.sample_time is not None:
            out["sample_time"] = self.sample_time
        if self.P is not None:
            out["error_covariance_diagonal"] = np.diag(self.P)[:self.readout.shape[0]].tolist()
        if self.sources:
            out["noise_sources"] = list(self.sources)
        return out


def unobservable_modes(A: Array, C: Array) -> list[complex]:
    """Eigenvalues of ``A`` whose modes the rows of ``C`` do not see (PBH test)."""
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A, 2)))
    Cs = C * (scale / max(float(np.linalg.norm(C, 2)), 1e-300))
    bad = []
    for lam in np.linalg.eigvals(A):
        sv = np.linalg.svd(np.vstack([A - lam * np.eye(n), Cs]), compute_uv=False)
        if sv[n - 1] <= _PBH_TOL * max(1.0, sv[0]):
            bad.append(complex(lam))
    return bad


def discretise(A: Array, B: Array, Qc: Array, T: float) -> tuple[Array, Array, Array]:
    """``(Ad, Bd, Qd)``: the exact zero-order-hold discretisation of ``x' = A x + B u
    + w`` at ``T``, ``Qd = int_0^T exp(A s) Qc exp(A^T s) ds`` (Van Loan)."""
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    F = expm(M * T)
    Ad, Bd = F[:n, :n], F[:n, n:]
    V = np.zeros((2 * n, 2 * n))
    V[:n, :n], V[:n, n:], V[n:, n:] = -A, Qc, A.T
    E = expm(V * T)
    Qd = E[n:, n:].T @ E[:n, n:]
    return Ad, Bd, 0.5 * (Qd + Qd.T)


def kalman(model: NoiseModel, sample_time: float | None = None,
           path: tuple = ("estimator",)) -> EstimatorDesign:
    """The steady-state Kalman filter of ``model`` (module docstring);
    :class:`InputError` at ``path`` when the filter Riccati equation has no stabilising
    solution."""
    try:
        return _kalman(model, sample_time)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError.single(
            f"the Kalman filter has no stabilising steady state ({exc}); the noise must "
            "reach every unstable mode and the sensors must see it", path) from None


def _kalman(model: NoiseModel, sample_time: float | None) -> EstimatorDesign:
    from scipy.linalg import solve_continuous_are, solve_discrete_are

    A, B, C, G = model.A, model.B, model.C, model.G
    Qc = G @ model.Qw @ G.T
    if sample_time is None:
        P = solve_continuous_are(A.T, C.T, Qc, model.Rv)
        P = 0.5 * (P + P.T)
        L = np.linalg.solve(model.Rv, C @ P).T
        return EstimatorDesign("kalman", frozen_array(L), A, B, C, model.readout,
                               np.linalg.eigvals(A - L @ C), P=frozen_array(P),
                               sources=model.sources)
    assert model.Rd is not None
    Ad, Bd, Qd = discretise(A, B, Qc, sample_time)
    P = solve_discrete_are(Ad.T, C.T, Qd, model.Rd)
    P = 0.5 * (P + P.T)
    L = Ad @ P @ C.T @ np.linalg.inv(C @ P @ C.T + model.Rd)
    return EstimatorDesign("kalman", frozen_array(L), A, B, C, model.readout,
                           np.linalg.eigvals(Ad - L @ C), P=frozen_array(P),
                           sample_time=sample_time, Ad=frozen_array(Ad), Bd=frozen_array(Bd),
                           sources=model.sources)


def luenberger(A: Array, B: Array, C: Array, poles: tuple[complex, ...],
               sample_time: float | None = None, path: tuple = ("estimator", "poles")
               ) -> EstimatorDesign:
    """The observer with the eigenvalues of ``A - L C`` at ``poles`` (s-plane; for a
    digital controller the predictor's at ``exp(poles T)``)."""
    from scipy.signal import place_poles

    n = A.shape[0]
    wanted = np.asarray(poles, dtype=complex)
    if wanted.size != n:
        raise InputError.single(f"a Luenberger observer of this plant needs {n} poles (one "
                                f"per state), got {wanted.size}", path)
    if sample_time is not None:
        Ad, Bd, _ = discretise(A, B, np.zeros((n, n)), sample_time)
        target, M = np.exp(wanted * sample_time), Ad
    else:
        Ad = Bd = None
        target, M = wanted, A
    try:
        with warnings.catch_warnings():  # YT's robustness iterations: the poles still hold
            warnings.simplefilter("ignore", UserWarning)
            L = place_poles(M.T, C.T, target, method="YT").gain_matrix.T
    except ValueError as exc:
        raise InputError.single(f"the poles cannot be placed: {exc}", path) from None
    eig = np.linalg.eigvals(M - L @ C)
    got, want = np.sort_complex(eig), np.sort_complex(target)
    if not np.allclose(got, want, rtol=1e-6, atol=1e-9):
        raise InputError.single(
            f"the poles cannot be placed accurately from these sensors (got "
            f"{np.round(got, 6).tolist()}); choose poles nearer the plant's or measure "
            "more states", path)
    return EstimatorDesign("luenberger", frozen_array(L), A, B, C, np.eye(n), eig,
                           sample_time=sample_time,
                           Ad=None if Ad is None else frozen_array(Ad),
                           Bd=None if Bd is None else frozen_array(Bd))
