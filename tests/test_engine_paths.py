"""The engine's fast paths (exact powers, batched linear steps, powered delay rings)
against its one-step-at-a-time path (``stepwise=True``) and against closed forms of
divergence, on small random systems with events, exogenous inputs and delays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq import engine

NX = 3  # dynamic states; then exogenous values, their slopes, delayed value and slope


def system(*, exo: bool, delay: float | None, events=(0.35, 0.5), seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((NX, NX)) - 2.5 * np.eye(NX)
    c = 2 if exo else 0
    n = NX + 2 * c + (2 if delay else 0)
    M = np.zeros((n, n))
    M[:NX, :NX] = A
    val, slope = np.arange(NX, NX + c), np.arange(NX + c, NX + 2 * c)
    if c:
        M[:NX, val] = rng.standard_normal((NX, c))
        M[val, slope] = 1.0  # value' = slope (used by first-order hold channels)
    actions = ()
    if delay:
        dv = NX + 2 * c
        M[:NX, dv] = rng.standard_normal(NX)  # x' also driven by c^T x(t - delay)
        M[dv, dv + 1] = 1.0
        row = np.zeros((1, n))
        row[0, :NX] = rng.standard_normal(NX)
        actions = (engine.DelayLine(rows=lambda seg, mode: row, delay=delay,
                                    value_index=np.array([dv]),
                                    slope_index=np.array([dv + 1])),)
    R = np.eye(n)
    R[0, :2] = [0.5, 0.3]  # the events reset x0 := 0.5 x0 + 0.3 x1
    Ms = [M, M.copy(), M.copy()]
    Ms[1][:NX, :NX] -= np.eye(NX)  # another matrix on each segment
    Ms[2][0, 1] += 1.0
    return engine.HybridSystem(
        n=n, event_times=events, matrix=lambda seg, mode: Ms[seg],
        reset=lambda ev, mode: R, exo_index=val, exo_slope_index=slope,
        exo_foh=np.array([True, False][:c], dtype=bool), actions=actions,
        watch=np.arange(NX))


CASES = {  # name: (exogenous, delay, t_final, dt, step, path)
    "exact": (False, None, 1.0, 0.01, None, "exact"),
    "exact_events_off_and_on_grid": (False, None, 1.0, 0.05, None, "exact"),
    "exact_delayed": (False, 0.03, 1.0, 0.02, 0.01, "exact"),
    "linear": (True, None, 1.0, 0.01, None, "linear"),
    "linear_internal_steps": (True, None, 0.99, 0.03, 0.01, "linear"),
    "linear_delayed": (True, 0.02, 1.0, 0.02, 0.01, "linear"),
    "linear_past_one_chunk": (True, None, 0.9, 1e-4, None, "linear"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_fast_path_equals_stepping(case):
    exo, delay, t_final, dt, step, path = CASES[case]
    sys_ = system(exo=exo, delay=delay)
    rng = np.random.default_rng(7)
    batch = 3
    z0 = rng.standard_normal((batch, sys_.n))
    h = dt if step is None else step
    K = round(t_final / h)
    u = rng.standard_normal((batch, K + 1, 2)) if exo else None
    fast = engine.simulate(sys_, z0, t_final, dt, step=step, exogenous=u)
    assert fast.path == path
    assert fast.z.shape == (batch, round(t_final / dt) + 1, sys_.n)
    for b in range(batch):
        slow = engine.simulate(sys_, z0[b], t_final, dt, step=step, stepwise=True,
                               exogenous=None if u is None else u[b:b + 1])
        assert slow.path == "hybrid"
        scale = np.abs(slow.z[0]).max()
        np.testing.assert_allclose(fast.z[b], slow.z[0], rtol=0, atol=1e-10 * scale)
        np.testing.assert_array_equal(fast.segments, slow.segments)
        assert fast.length[b] == slow.length[0] == fast.z.shape[1]
    # The segments are those of the events (an event on a grid time starts the new one).
    t = np.arange(fast.z.shape[1]) * dt
    np.testing.assert_array_equal(fast.segments, (t >= 0.35 - 1e-12).astype(int)
                                  + (t >= 0.5 - 1e-12))


def unstable(exo: bool):
    """x' = diag(1, 2) x (+ exogenous states that do not drive it)."""
    n = 2 + (2 if exo else 0)
    M = np.zeros((n, n))
    M[0, 0], M[1, 1] = 1.0, 2.0
    if exo:
        M[2, 3] = 1.0
    return engine.HybridSystem(
        n=n, event_times=(), matrix=lambda s, m: M, reset=lambda e, m: np.eye(n),
        exo_index=np.array([2]) if exo else np.zeros(0, dtype=int),
        exo_slope_index=np.array([3]) if exo else np.zeros(0, dtype=int),
        exo_foh=np.array([False]) if exo else np.zeros(0, dtype=bool),
        watch=np.arange(2))


@pytest.mark.parametrize("exo", [False, True], ids=["exact", "linear"])
@pytest.mark.parametrize("stepwise", [False, True], ids=["fast", "stepwise"])
def test_divergence_stops_each_realisation_at_its_crossing(exo, stepwise):
    # Realisation 0: x0 = e^t crosses 5 at ln 5 = 1.609 (x1 = 0.1 e^2t at 1.956);
    # realisation 1: x1 = e^2t crosses 5 at ln(5)/2 = 0.805; realisation 2: x0 = -2 e^t
    # crosses -5 at ln 2.5 = 0.916. The linear path runs them as one batch, each
    # stopping on its own; the exact path (deterministic runs) one at a time.
    dt, thr = 0.01, 5.0
    z0 = np.array([[1.0, 0.1], [0.1, 1.0], [-2.0, 0.0]])
    crossing = [math.log(5), math.log(5) / 2, math.log(2.5)]
    culprit = [0, 1, 0]
    if exo:
        z0 = np.hstack([z0, np.zeros((3, 2))])
    u = np.zeros((3, 301, 1)) if exo else None
    for b in range(3):
        if stepwise or not exo:
            sol = engine.simulate(unstable(exo), z0[b], 3.0, dt, threshold=thr,
                                  stepwise=stepwise,
                                  exogenous=None if u is None else u[b:b + 1])
            assert sol.path == ("hybrid" if stepwise else "exact")
            length, who = sol.length[0], sol.culprit[0]
        else:
            sol = engine.simulate(unstable(exo), z0, 3.0, dt, threshold=thr, exogenous=u)
            length, who = sol.length[b], sol.culprit[b]
        # The first sample past the bound ends the run (it is not part of it).
        assert length == math.floor(crossing[b] / dt) + 1, b
        assert who == culprit[b], b
        assert np.all(np.abs(sol.z[b if sol.z.shape[0] > 1 else 0, :length, :2]) <= thr)
    if exo and not stepwise:
        assert sol.path == "linear"
        assert sol.z.shape[1] == max(math.floor(c / dt) + 1 for c in crossing)


def test_a_run_within_bounds_is_not_cut():
    sol = engine.simulate(unstable(False), np.array([1.0, 0.1]), 1.0, 0.01,
                          threshold=math.e ** 1 + 1e-9)
    assert sol.length[0] == 101 and sol.culprit[0] == -1
