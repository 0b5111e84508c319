"""Control laws: the Moore-Penrose pseudo-inverse law, the squaring-transform laws
(thesis variant and exact variant) and a plain LQR tracker, behind one interface.

Every law is written as the affine state feedback

    u_eq = -Kx x + Fd x_d + Fdd xdot_d,

plus, for the sliding-mode laws, a sliding variable ``s = W (xt + gamma int xt)``
and a left inverse ``G`` through which an optional switching term acts
(``u_sw = -G eta phi(s / width)``). A law is one class in :data:`LAWS`.

References
----------
Thesis eq. 55 (surface), 68 (exact law), 74 (T), 76/122/128 (thesis law),
115/127 (pseudo-inverse law); design notes section 1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..base import sharing
from ..base.errors import InputError
from ..base.spec import Array, Design, frozen_array
from ..models.plants import Plant

# A real part within this (relative) distance of zero counts as on the imaginary axis.
_AXIS_TOL = 1e-9


def _axis_distance(eigenvalues: Array) -> Array:
    """Real parts relative to each eigenvalue's own size (a fast mode at -1e10 must not
    make a slow one at -1 look like it sits on the imaginary axis)."""
    eig = np.asarray(eigenvalues)
    return eig.real / np.maximum(1.0, np.abs(eig))


def classify_stability(eigenvalues: Array) -> str:
    """``stable`` (Hurwitz), ``marginal`` (largest real part ~ 0) or ``unstable``."""
    eig = np.asarray(eigenvalues)
    worst = float(np.max(_axis_distance(eig))) if eig.size else -np.inf
    if worst < -_AXIS_TOL:
        return "stable"
    if worst <= _AXIS_TOL:
        return "marginal"
    return "unstable"


@dataclass(frozen=True)
class LawDesign:
    """The designed controller and its design facts (for the manifest).

    Attributes
    ----------
    law
        Registry name of the law.
    Kx, Fd, Fdd
        ``u_eq = -Kx x + Fd x_d + Fdd xdot_d``, each (m, n).
    L
        The law matrix: ``u_eq = -L [(A + gamma I) x - gamma x_d - xdot_d]`` (m, n);
        ``None`` for the LQR tracker, which is not of that form.
    W
        Sliding map, ``s = W (xt + gamma int xt)``: (m, n) for the squaring laws, the
        identity (n, n) for the pseudo-inverse law, ``None`` for LQR.
    G
        Left inverse for the switching term (m, rows of W).
    inverted
        The matrix the law inverts (``B^T B``, ``T B`` or ``B``).
    condition_number
        Its 2-norm condition number.
    closed_loop_eigenvalues
        Eigenvalues of ``A - B Kx`` (nominal actuators).
    """

    law: str
    Kx: Array
    Fd: Array
    Fdd: Array
    L: Array | None
    W: Array | None
    G: Array | None
    inverted: Array
    condition_number: float
    closed_loop_eigenvalues: Array
    K: Array | None = None
    T: Array | None = None

    @property
    def stability(self) -> str:
        return classify_stability(self.closed_loop_eigenvalues)

    @property
    def stable(self) -> bool:
        return self.stability == "stable"

    def facts(self) -> dict[str, object]:
        """JSON-ready design facts."""
        def mat(a: Array | None) -> list[list[float]] | None:
            return None if a is None else np.asarray(a).tolist()

        eig = self.closed_loop_eigenvalues
        order = np.lexsort((eig.imag, eig.real))
        return {
            "law": self.law, "K": mat(self.K), "T": mat(self.T), "law_matrix": mat(self.L),
            "Kx": mat(self.Kx), "left_inverse": mat(self.G),
            "inverted_matrix": mat(self.inverted),
            "condition_number": float(self.condition_number),
            "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in eig[order]],
            "max_real_eigenvalue": float(np.max(eig.real)),
            "stability": self.stability, "stable": self.stable,
        }


def _pbh_uncontrollable(A: Array, B: Array, eigenvalues: Array | None = None
                        ) -> list[complex]:
    """Eigenvalues of A with Re >= 0 that B cannot reach (PBH test); ``eigenvalues``:
    those of A, when the caller has them."""
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A) if eigenvalues is None else eigenvalues:
        if _axis_distance(np.array([lam]))[0] < -_AXIS_TOL:
            continue  # a stable mode needs no input
        M = np.hstack([A - lam * np.eye(n), B])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[n - 1] <= 1e-9 * max(1.0, sv[0]):
            bad.append(complex(lam))
    return bad


def check_design(plant: Plant, design: Design) -> None:
    """Reject designs the laws cannot be built for, naming the field at fault."""
    A, B, n, m = plant.A, plant.B, plant.n, plant.m
    Q, R, gamma = design.Q, design.R, design.gamma
    memo = sharing.active()  # inside a sweep: what passed for these A, B, Q, R
    key = sharing.exact_key(A, B, Q, R) if memo is not None else b""
    if memo is not None and memo.get("checked", key):  # only gamma's checks are left
        _check_gamma(A, gamma)
        return
    if Q.shape != (n, n):
        raise InputError.single(f"Q must be {n}x{n} (one row per state), got {Q.shape}",
                                ("design", "Q"))
    if R.shape != (m, m):
        raise InputError.single(f"R must be {m}x{m} (one row per input), got {R.shape}",
                                ("design", "R"))
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=0.0):
        raise InputError.single("Q must be symmetric", ("design", "Q"))
    if np.linalg.eigvalsh(Q).min() < -1e-12 * max(1.0, np.abs(Q).max()):
        raise InputError.single("Q must be positive semi-definite (an eigenvalue is negative)",
                                ("design", "Q"))
    if not np.allclose(R, R.T, rtol=1e-12, atol=0.0):
        raise InputError.single("R must be symmetric", ("design", "R"))
    # Positive definite beyond rounding: the eigenvalues of an R that is singular in exact
    # arithmetic ([[1, 1], [1, 1]]) come out as +-1e-17 depending on the machine.
    lam_r = np.linalg.eigvalsh(R)
    if not lam_r.min() > 1e-12 * np.abs(lam_r).max():
        raise InputError.single("R must be positive definite (every eigenvalue > 0)",
                                ("design", "R"))
    if not gamma > 0:
        raise InputError.single(f"gamma must be > 0, got {gamma}", ("design", "gamma"))
    sv_b = np.linalg.svd(B, compute_uv=False)
    if m > n or sv_b[-1] <= 1e-12 * max(1.0, sv_b[0]):
        raise InputError.single(
            f"B must have full column rank {m} (independent inputs); its singular values "
            f"are {np.round(sv_b, 12).tolist()}", ("plant",))
    _check_gamma(A, gamma)
    eig_a = np.linalg.eigvals(A)  # once for both tests (0.1-0.3 s for 400 states)
    bad = sorted({complex(round(b.real, 6), round(b.imag, 6)) for b in
                  _pbh_uncontrollable(A, B, eig_a)}, key=lambda c: (c.real, c.imag))
    if bad:
        raise InputError.single(
            "(A, B) is not stabilisable: the inputs cannot move the mode(s) at "
            f"{bad}, so the LQR "
            "problem has no stabilising solution", ("plant",))
    # LQR also needs no unobservable mode of (Q, A) on the imaginary axis. Observability
    # does not depend on the scale of Q, so Q^(1/2) is brought to the scale of A first
    # (a weight of 1e300 must not make every other column look negligible).
    Qh = _psd_sqrt(Q)
    Qh = Qh * (max(1.0, np.linalg.norm(A, 2)) / max(np.linalg.norm(Qh, 2), 1e-300))
    for lam in eig_a:
        if abs(lam.real) > _AXIS_TOL * max(1.0, abs(lam)):
            continue
        M = np.vstack([A - lam * np.eye(n), Qh])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-9 * max(1.0, sv[0]):
            raise InputError.single(
                f"the mode at {complex(round(lam.real, 6), round(lam.imag, 6))} sits on the "
                "imaginary axis and Q does not weight it; the LQR problem is ill-posed "
                "(put weight on that state)", ("design", "Q"))
    if memo is not None:
        memo.put("checked", key, True)


def _check_gamma(A: Array, gamma: float) -> None:
    """The checks of :func:`check_design` that involve gamma."""
    if not gamma > 0:
        raise InputError.single(f"gamma must be > 0, got {gamma}", ("design", "gamma"))
    sv_ag = np.linalg.svd(A + gamma * np.eye(A.shape[0]), compute_uv=False)
    if sv_ag[-1] <= 1e-12 * max(1.0, sv_ag[0]):
        raise InputError.single(
            f"A + gamma I is singular (A has an eigenvalue at -gamma = {-gamma}); choose "
            "another gamma", ("design", "gamma"))


def _psd_sqrt(Q: Array) -> Array:
    w, V = np.linalg.eigh(Q)
    return (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T


def lqr_gain(plant: Plant, design: Design) -> Array:
    """Continuous LQR gain ``K`` (``u = -K x``): ``K = R^-1 B^T X`` with ``X`` the
    stabilising solution of the algebraic Riccati equation.

    Below :data:`~smcsq.control.riccati.FAST_FROM` states these are the same two calls
    python-control's ``lqr`` makes without slycot (its ``care(method="scipy")``), so the
    gains agree bit for bit; the test suite checks them against ``control.lqr``. Larger
    plants use the certified sign-function solver of :mod:`smcsq.control.riccati`
    (5-7x faster for 400 states, residual at the rounding level). python-control itself
    is not imported here: it pulls in ``scipy.signal`` and ``matplotlib`` and would cost
    every run a second.
    """
    from .riccati import solve_care

    A, B, Q, R = (np.asarray(M, dtype=float) for M in (plant.A, plant.B, design.Q, design.R))
    memo = sharing.active()  # inside a sweep: points sharing A, B, Q, R share K
    key = sharing.exact_key(A, B, Q, R) if memo is not None else b""
    known = memo.get("lqr", key) if memo is not None else None
    if known is not None:
        return known.copy()
    try:
        X = solve_care(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ X)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError.single(f"the LQR problem could not be solved: {exc}",
                                ("design",)) from None
    if not np.all(np.isfinite(K)):
        raise InputError.single("the LQR problem could not be solved: the Riccati solution "
                                "is not finite", ("design",))
    if memo is not None:
        memo.put("lqr", key, K.copy())
    return K


def squaring_matrix(plant: Plant, design: Design, K: Array) -> Array:
    """``T = (B^T B) K (A + gamma I)^-1`` (thesis eq. 74 with ``T* = B^T``)."""
    A, B, g = plant.A, plant.B, design.gamma
    Ag = A + g * np.eye(plant.n)
    # T Ag = B^T B K  ->  solve from the right.
    return np.linalg.solve(Ag.T, (B.T @ B @ K).T).T


class Law:
    """Interface of a control law: build a :class:`LawDesign` for a plant."""

    name: ClassVar[str]
    needs_lqr: ClassVar[bool] = True

    def build(self, plant: Plant, design: Design, K: Array | None) -> LawDesign:
        raise NotImplementedError


def _inverse_law(law: str, plant: Plant, design: Design, L: Array, W: Array, G: Array,
                 inverted: Array, K: Array | None, T: Array | None) -> LawDesign:
    """The common shape ``u = -L [(A + gamma I) x - gamma x_d - xdot_d]``."""
    A, B, g = plant.A, plant.B, design.gamma
    Kx = L @ (A + g * np.eye(plant.n))
    return LawDesign(
        law=law, Kx=frozen_array(Kx), Fd=frozen_array(g * L), Fdd=frozen_array(L),
        L=frozen_array(L), W=frozen_array(W), G=frozen_array(G),
        inverted=frozen_array(inverted), condition_number=float(np.linalg.cond(inverted)),
        closed_loop_eigenvalues=np.linalg.eigvals(A - B @ Kx),
        K=None if K is None else frozen_array(K), T=None if T is None else frozen_array(T))


class PseudoInverse(Law):
    """Legacy law, eq. 115/127: ``u = -pinv(B) [(A + gamma I) x - gamma x_d - xdot_d]``."""

    name = "pseudo_inverse"
    needs_lqr = False

    def build(self, plant: Plant, design: Design, K: Array | None) -> LawDesign:
        Bp = np.linalg.pinv(plant.B)
        return _inverse_law(self.name, plant, design, Bp, np.eye(plant.n), Bp, plant.B,
                            None, None)


class Squaring(Law):
    """Thesis law, eq. 76/122/128: ``u = -(B^T B)^-1 T [(A + gamma I) x - gamma x_d - xdot_d]``.

    It equals ``-K x + K (A + gamma I)^-1 (gamma x_d + xdot_d)``: LQR state feedback
    plus a feed-forward, so ``A - B K`` is its closed loop.
    """

    name = "squaring"

    def build(self, plant: Plant, design: Design, K: Array | None) -> LawDesign:
        assert K is not None
        T = squaring_matrix(plant, design, K)
        BtB = plant.B.T @ plant.B
        L = np.linalg.solve(BtB, T)
        return _inverse_law(self.name, plant, design, L, T, np.linalg.inv(BtB), BtB, K, T)


class SquaringExact(Law):
    """Derived law, eq. 68: ``u = -(T B)^-1 T [(A + gamma I) x - gamma x_d - xdot_d]``.

    Makes ``s = T xt + gamma int T xt`` invariant but leaves n - m zero dynamics free,
    which can be unstable (design notes section 1, fact 2).
    """

    name = "squaring_exact"

    def build(self, plant: Plant, design: Design, K: Array | None) -> LawDesign:
        assert K is not None
        T = squaring_matrix(plant, design, K)
        TB = T @ plant.B
        sv = np.linalg.svd(TB, compute_uv=False)
        if sv[-1] <= 1e-12 * sv[0]:
            raise InputError.single(
                f"T B is numerically singular (condition number {sv[0] / sv[-1]:.3g}), so the "
                "exact squaring law (TB)^-1 T does not exist for this design; drop "
                "squaring_exact or change Q, R or gamma", ("design",))
        L = np.linalg.solve(TB, T)
        return _inverse_law(self.name, plant, design, L, T, np.linalg.inv(TB), TB, K, T)


class LQRTracker(Law):
    """Plain LQR tracker ``u = -K (x - x_d)``: the baseline without feed-forward."""

    name = "lqr"

    def build(self, plant: Plant, design: Design, K: Array | None) -> LawDesign:
        assert K is not None
        zero = np.zeros_like(K)
        return LawDesign(
            law=self.name, Kx=frozen_array(K), Fd=frozen_array(K), Fdd=frozen_array(zero),
            L=None, W=None, G=None, inverted=frozen_array(design.R),
            condition_number=float(np.linalg.cond(design.R)),
            closed_loop_eigenvalues=np.linalg.eigvals(plant.A - plant.B @ K),
            K=frozen_array(K), T=None)


LAWS: dict[str, Law] = {law.name: law for law in
                        (PseudoInverse(), Squaring(), SquaringExact(), LQRTracker())}


def design_laws(plant: Plant, design: Design, laws: Iterable[str]) -> dict[str, LawDesign]:
    """Design every requested law once, sharing one LQR solution."""
    laws = list(dict.fromkeys(laws))
    unknown = [name for name in laws if name not in LAWS]
    if unknown:
        raise InputError.single(f"unknown law(s) {unknown}; valid: {list(LAWS)}",
                                ("controllers",))
    check_design(plant, design)
    K = lqr_gain(plant, design) if any(LAWS[n].needs_lqr for n in laws) else None
    try:
        return {name: LAWS[name].build(plant, design, K) for name in laws}
    except np.linalg.LinAlgError as exc:
        raise InputError.single(f"the laws cannot be built for this design ({exc}); "
                                "change Q, R or gamma", ("design",)) from None
