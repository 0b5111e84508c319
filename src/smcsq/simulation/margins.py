"""Delay margin of a law: the smallest uniform input delay that destabilises the loop.

The loop is broken at the plant input (design notes section 10). With the law's state
feedback ``u = -Kx x + feed-forward`` and, between the law's output and the plant, the
loop's actuation chain -- the command filter, the actuators' first-order lags and their
effectiveness ``E`` --

    L(s) = E Lag(s) F(s) Kx (s I - A)^-1 B          (m x m)

and a uniform delay ``tau`` on every input multiplies it by ``exp(-s tau)``. The chain is
not modelled here: it is read off the loop's own blocks (:class:`Chain`,
:func:`smcsq.simulation.blocks.loop.actuation`: the blocks :func:`~smcsq.simulation.blocks.build`
wires, assembled on their own with the law's output as a free input), so a filter's
cutoff or a lag's time constant means here what it means in the simulation. The
delayed loop has a root on the imaginary axis at ``j w`` exactly when
``exp(-j w tau) lambda_i(L(j w)) = -1`` for an eigenvalue ``lambda_i``: ``|lambda_i| = 1``
and ``w tau = arg(lambda_i) - pi (mod 2 pi)``. Every crossing of ``|lambda_i(j w)| = 1``
is bracketed on a logarithmic grid of ``w`` and located by a safeguarded secant
(:func:`smcsq.simulation.engine.secant_crossing`: regula falsi with the Illinois rule,
falling back to bisection) on the sorted eigenvalue magnitudes (each a continuous
function of ``w``); the margin is the smallest non-negative ``tau`` over all crossings,
and ``w`` there is the crossover frequency. A loop that is unstable without delay has
margin 0; a loop whose ``|lambda_i|`` never reach 1 has an infinite margin.

Not included: position and rate limits, the switching term of a reaching law, sensor
and actuator delays already in the scenario, stuck surfaces, and a digital controller's
sampling (its zero-order hold adds about half a sample of delay). The checks against an
independent python-control model of the loop and against simulation (0.9 and 1.1 times
the margin) are in the test suite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.spec import Actuator, Array, ControllerSpec
from .blocks.core import Assembly
from .blocks.loop import actuation
from .engine import secant_crossing

_GRID = 600
_MAX_STATES = 120  # each frequency costs a complex n x n solve


@dataclass(frozen=True)
class DelayMargin:
    """``delay`` (s) and ``frequency`` (rad/s) of the first crossing; ``delay = 0`` for a
    loop unstable without delay (``frequency`` nan), ``inf`` when nothing crosses."""

    delay: float
    frequency: float
    note: str = ""

    def facts(self) -> dict[str, object]:
        return {"delay_s": self.delay, "crossover_rad_s": self.frequency, "note": self.note}


@dataclass(frozen=True)
class Chain:
    """The actuation chain of a loop, from the law's output ``w`` to the plant input
    ``u``, per input ``j``: first-order sections ``x' = a x + b (input)`` in signal order
    (the command filter, the actuator's lag) and the gain ``c`` at the plant input (the
    effectiveness), ``u_j(s) = c_j prod_k b_jk / (s - a_jk) w_j(s)``."""

    sections: tuple[tuple[tuple[float, float], ...], ...]
    gain: Array

    @classmethod
    def of(cls, assembly: Assembly, inp: str = "u_law", out: str = "u_applied") -> Chain:
        """The chain of an assembly whose ``inp`` is a free input
        (:func:`smcsq.simulation.blocks.loop.actuation`), read off its matrices in its
        first segment; a ValueError unless every input has a chain of its own made of
        first-order sections and a gain (what the blocks build: filter, lag,
        effectiveness), without modes or constant terms."""
        if assembly.modal_blocks:
            raise ValueError("the actuation chain has modes (limits, rate limits): the "
                             "delay margin covers its linear elements only")
        M = assembly.matrix(0, None)
        U = assembly.signal(out, 0, ())
        free = [int(np.flatnonzero(row)[0]) for row in assembly.signal(inp, 0, ())]
        driven: dict[int, tuple[int, float, float]] = {}  # source -> (state, a, b)
        for k in sorted(set(range(assembly.size)) - set(free) - {assembly.one}):
            row = M[k].copy()
            row[k] = 0.0
            src = np.flatnonzero(row)
            if src.size != 1 or int(src[0]) in driven:
                raise ValueError("the actuation chain couples its inputs or has constant "
                                 "terms: the delay margin needs a chain per input")
            driven[int(src[0])] = (k, float(M[k, k]), float(M[k, src[0]]))
        sections, gains = [], []
        for j, cur in enumerate(free):
            secs = []
            while cur in driven:
                cur, a, b = driven.pop(cur)
                secs.append((a, b))
            nonzero = np.flatnonzero(U[j])
            if nonzero.size and nonzero.tolist() != [cur]:
                raise ValueError(f"input {j} reaches the plant other than through its "
                                 "chain: the delay margin needs a chain per input")
            sections.append(tuple(secs))
            gains.append(float(U[j, cur]))
        if driven:
            raise ValueError("the actuation chain has states outside the inputs' chains")
        return cls(tuple(sections), np.array(gains))

    def response(self, s: Array) -> Array:
        """``c_j prod_k b_jk / (s - a_jk)`` at the points ``s``: (len(s), m)."""
        g = np.ones((s.size, len(self.sections)), dtype=complex)
        for j, secs in enumerate(self.sections):
            for a, b in secs:
                g[:, j] *= b / (s - a)
        return self.gain * g

    def closed_loop(self, A: Array, B: Array, Kx: Array) -> Array:
        """State matrix of the undelayed loop ``w = -Kx x``: the plant's states, then per
        input its chain's states in signal order."""
        n, _ = B.shape
        extra = sum(len(secs) for secs in self.sections)
        M = np.zeros((n + extra, n + extra))
        M[:n, :n] = A
        k = n
        for j, secs in enumerate(self.sections):
            src_row = np.zeros(n + extra)  # the section's input as a row on the loop state
            src_row[:n] = -Kx[j]
            for a, b in secs:
                M[k] = b * src_row
                M[k, k] += a
                src_row = np.zeros(n + extra)
                src_row[k] = 1.0
                k += 1
            M[:n] += self.gain[j] * np.outer(B[:, j], src_row)
        return M


def margin_actuators(actuators: tuple[Actuator, ...], t: float) -> tuple[Actuator, ...]:
    """The actuators as the delay margin sees them at time ``t``: each one's lag and the
    effectiveness in force at ``t``; no limits, rate limits, delays or stuck surfaces
    (module docstring)."""
    return tuple(Actuator(effectiveness=a.effectiveness if a.effectiveness_onset <= t else 1.0,
                          time_constant=a.time_constant) for a in actuators)


def actuation_chain(m: int, actuators: tuple[Actuator, ...] = (),
                    controller: ControllerSpec | None = None) -> Chain:
    """The chain of :func:`smcsq.simulation.blocks.loop.actuation` for ``m`` inputs: the
    ``controller``'s command filter (None: none) and the ``actuators`` (as
    :func:`margin_actuators` gives them; none: ideal)."""
    actuators = actuators or tuple(Actuator() for _ in range(m))
    return Chain.of(actuation(controller or ControllerSpec("margin", ""), actuators, m))


def loop_gain(A: Array, B: Array, Kx: Array, chain: Chain, w: float | Array) -> Array:
    """``L(j w)`` (module docstring); for an array of ``w``, stacked (len(w), m, m)."""
    n, m = B.shape
    s = 1j * np.atleast_1d(np.asarray(w, dtype=float))
    X = np.linalg.solve(s[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (s.size, n, m)))
    L = chain.response(s)[:, :, None] * (Kx @ X)
    return L if np.ndim(w) else L[0]


def crossings(f: Array) -> Array:
    """Indices ``k`` where ``f`` changes side between ``k`` and ``k + 1``, zero counting
    as the non-negative side: a grid point where ``|lambda_i| - 1`` rounds to exactly
    0 (rather than to +-1e-16, as on another machine) still brackets its crossing once.
    A non-finite value brackets nothing (as before)."""
    f = np.asarray(f)
    side, finite = f >= 0, np.isfinite(f)
    return np.flatnonzero((side[:-1] != side[1:]) & finite[:-1] & finite[1:])


def delay_margin(A: Array, B: Array, Kx: Array, *, chain: Chain | None = None,
                 effectiveness: Array | None = None, cutoff_hz: float | None = None,
                 lags: tuple[float | None, ...] = ()) -> DelayMargin:
    """The delay margin of ``w = -Kx x`` on ``xdot = A x + B u`` through the actuation
    ``chain`` from ``w`` to ``u`` (module docstring). Without ``chain``: the chain the
    blocks build for a command filter of cutoff ``cutoff_hz`` (Hz), actuators with the
    first-order lags ``lags`` (time constants, s; None: none) and the ``effectiveness``
    (:func:`actuation_chain`)."""
    A, B, Kx = (np.asarray(M, dtype=float) for M in (A, B, Kx))
    n, m = B.shape
    if chain is None:
        e = np.ones(m) if effectiveness is None else np.asarray(effectiveness, dtype=float)
        lag = lags or (None,) * m
        chain = actuation_chain(m, tuple(Actuator(effectiveness=float(e[j]),
                                                  time_constant=lag[j]) for j in range(m)),
                                ControllerSpec("margin", "", filter_cutoff_hz=cutoff_hz))
    if n > _MAX_STATES:
        return DelayMargin(math.nan, math.nan, f"not computed for more than {_MAX_STATES} "
                                               "states")
    eig = np.linalg.eigvals(chain.closed_loop(A, B, Kx))
    scale = max(1.0, float(np.abs(eig).max()))
    worst = float(eig.real.max())
    if worst > 1e-9 * scale:
        return DelayMargin(0.0, math.nan, "the loop is unstable without delay")
    # Modes on the imaginary axis (an unactuated free translation, say) stay there with
    # any delay; the margin is then that of the other modes.
    note = ("marginally stable without delay (modes on the imaginary axis stay there)"
            if worst > -1e-9 * scale else "")
    return _first_crossing(A, B, Kx, chain, note)


def _first_crossing(A: Array, B: Array, Kx: Array, chain: Chain, note: str) -> DelayMargin:
    """The smallest delay over every crossing of ``|lambda_i(L(j w))| = 1`` (module
    docstring) of a loop stable without delay."""
    m = B.shape[1]
    e = chain.gain
    norm_A = np.linalg.norm(A, 2)
    w_top = 10.0 * (1.0 + norm_A + np.linalg.norm(e[:, None] * (Kx @ B), 2))
    w_lo = 1e-6 * w_top
    # Above |A| + |E Kx| |B|, |lambda_i(L(jw))| <= |E Kx| |B| / (w - |A|) < 1 (sections
    # of gain <= 1, as the blocks' filter and lags): no crossing lies beyond w_bound.
    # (|E Kx B| alone bounds nothing: it is 0 for a law on a double integrator.)
    w_bound = 10.0 * (1.0 + norm_A + np.linalg.norm(e[:, None] * Kx, 2) * np.linalg.norm(B, 2))
    if w_bound <= w_top:
        grid = np.geomspace(w_lo, w_top, _GRID)
    else:  # as dense per decade as the 6 decades of _GRID points
        grid = np.geomspace(w_lo, w_bound,
                            math.ceil(_GRID * math.log10(w_bound / w_lo) / 6.0))

    def mags(w: float) -> Array:
        return np.sort(np.abs(np.linalg.eigvals(loop_gain(A, B, Kx, chain, w))))

    values = np.sort(np.abs(np.linalg.eigvals(loop_gain(A, B, Kx, chain, grid))),
                     axis=1) - 1.0
    best = DelayMargin(math.inf, math.nan,
                       note or "the eigenvalues of L(jw) never reach magnitude 1")
    for i in range(m):
        f = values[:, i]
        for k in crossings(f):
            sign = 1.0 if f[k] >= 0 else -1.0  # secant_crossing wants g(lo) >= 0 > g(hi)
            w = secant_crossing(lambda v, i=i, sign=sign: sign * (mags(v)[i] - 1.0),
                                grid[k], grid[k + 1], sign * f[k], sign * f[k + 1],
                                1e-13 * grid[k])
            lam = np.linalg.eigvals(loop_gain(A, B, Kx, chain, w))
            lam = lam[np.argmin(np.abs(np.abs(lam) - 1.0))]
            tau = ((np.angle(lam) - math.pi) % (2 * math.pi)) / w
            if tau < best.delay:
                best = DelayMargin(float(tau), float(w), note)
    return best


def loop_delay_margin(A: Array, B: Array, Kx: Array, controller: ControllerSpec,
                      actuators: tuple[Actuator, ...], t: float = 0.0) -> DelayMargin:
    """The delay margin of a scenario's loop for the law ``Kx`` acting at time ``t``:
    its actuation chain as :func:`smcsq.simulation.blocks.loop.actuation` wires it for
    ``controller``, with :func:`margin_actuators` at ``t``."""
    chain = actuation_chain(B.shape[1], margin_actuators(actuators, t), controller)
    return delay_margin(A, B, Kx, chain=chain)
