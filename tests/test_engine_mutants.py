"""The engine's contracts that its mutation run (mutation/results/engine.json) found
unchecked: what the stepped driver tells a step strategy and does with its answers
(``made_jump``, ``still_in``, a shortened sub-step, a stop and where it cuts the run),
a batch of stepped runs, a switch on the last bit of a step, the bound of a divergence
check that may skip its search, the exact path without watched states, the linear
path's check after an event step, and the crossing searches' documented iterations.

Every run is checked against a closed form (piecewise exponentials, ``expm``) or a
count the documentation states."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.linalg import expm

from smcsq.simulation import engine

# --- a loop with every kind of boundary jump --------------------------------------------
# z = [x, u, one, w, u']: x' = -x + sat(u) (limit 1), u an exogenous input held zero-order,
# one = 1, w = x sampled every PERIOD (a sampler). The mode is the saturation's region
# of u, which only the held input moves (no guard: nothing crosses inside a step). An
# event at EVENT halves x. (u' is the held input's slope, zero for a zero-order hold.)

H, DT, PERIOD, EVENT, T_FINAL = 0.1, 0.2, 0.3, 0.45, 1.2
U_STEPS = {0: 0.5, 2: 2.0, 7: -3.0, 10: 0.25}  # u from internal step k on


def _u_of_step(k: int) -> float:
    return U_STEPS[max(s for s in U_STEPS if s <= k)]


def _sat(u: float) -> float:
    return max(-1.0, min(1.0, u))


def _mode(u: float) -> int:
    return -1 if u < -1.0 else (1 if u > 1.0 else 0)


def jump_loop() -> engine.HybridSystem:
    def matrix(seg, mode):
        M = np.zeros((5, 5))
        M[0, 0] = -1.0
        if mode == 0:
            M[0, 1] = 1.0
        else:
            M[0, 2] = float(mode)
        return M

    def reset(e, mode):
        R = np.eye(5)
        R[0, 0] = 0.5
        return R

    sampler = engine.Sampler(index=np.array([3]), fn=lambda seg, mode, z: z[[0]],
                             period=PERIOD)
    return engine.HybridSystem(
        n=5, event_times=(EVENT,), matrix=matrix, reset=reset,
        mode_of=lambda seg, z, prev: _mode(z[1]), exo_index=np.array([1]),
        exo_slope_index=np.array([4]), exo_foh=np.array([False]), actions=(sampler,),
        watch=np.array([0, 2]))


def jump_inputs() -> np.ndarray:
    K = round(T_FINAL / H)
    return np.array([_u_of_step(k) for k in range(K + 1)])[None, :, None]


def jump_closed_form() -> tuple[np.ndarray, np.ndarray, list[int]]:
    """x and w at the output times and the mode per output sample, from the piecewise
    exponential x(t) = s + (x0 - s) exp(-(t - t0)) with s = sat(u) constant between the
    internal steps and the event."""
    K = round(T_FINAL / H)
    ratio = round(DT / H)
    every = round(PERIOD / H)
    x = w = 0.0
    xs, ws, modes = [x], [w], [_mode(_u_of_step(0))]
    for k in range(K):
        s = _sat(_u_of_step(k))
        t0, t1 = k * H, (k + 1) * H
        if t0 < EVENT < t1:
            x = s + (x - s) * math.exp(-(EVENT - t0))
            x = 0.5 * x
            x = s + (x - s) * math.exp(-(t1 - EVENT))
        else:
            x = s + (x - s) * math.exp(-H)
        if (k + 1) % every == 0:
            w = x
        if (k + 1) % ratio == 0:
            xs.append(x)
            ws.append(w)
            modes.append(_mode(_u_of_step(k + 1)))
    return np.array(xs), np.array(ws), modes


@dataclass
class Exit:
    """A stop of a step strategy (engine.Stop)."""

    time: float

    @property
    def reason(self) -> str:
        return f"left its domain at {self.time} s"


class Recording(engine.ExponentialStep):
    """The exact step, recording what the driver tells it; optionally it ends sub-steps
    early at ``kinks``, stops the run at ``stop_at`` (step) or at the end (finish), and
    answers ``still_in`` (False: judge afresh)."""

    def __init__(self, system, *, kinks=(), stop_at=None, finish_stop=False,
                 still=False):
        super().__init__(system)
        self.matrix = system.matrix
        self.kinks, self.stop_at, self.finish_stop = kinks, stop_at, finish_stop
        self.calls: list[tuple[int, object, float, float, object]] = []
        self.began = self.started = self.finished = None
        self.asked: list[tuple[object, object, object]] = []
        if still:
            self.still_in = self._still_in

    def _still_in(self, seg, mode, z):
        self.asked.append((seg, mode, None if z is None else np.array(z)))
        return False

    def begin(self, system, h, mutable):
        self.began = (system, h, mutable)
        super().begin(system, h, mutable)

    def start(self, seg, mode, z):
        self.started = (seg, mode, None if z is None else np.array(z))

    def step(self, seg, mode, z, t, t_stop, made_jump):
        self.calls.append((seg, mode, t, t_stop, made_jump))
        if len(self.calls) > 10_000:
            raise RuntimeError("the driver does not advance")
        if self.stop_at is not None and t >= self.stop_at - 1e-12:
            self.stopped = Exit(t)
            return None
        for kink in self.kinks:
            if t + 1e-9 < kink < t_stop - 1e-9:
                tau = kink - t
                return expm(self.matrix(seg, mode) * tau) @ z, False, tau, True
        return super().step(seg, mode, z, t, t_stop, made_jump)

    def finish(self, seg, mode, z, t):
        self.finished = (seg, mode, None if z is None else np.array(z), t)
        return Exit(t) if self.finish_stop else None


def run_jump_loop(strategy=None, watch=None, threshold=math.inf, **kw):
    system = jump_loop()
    if watch is not None:
        system.watch = np.array(watch)
    strategy = strategy or Recording(system, **kw)
    sol = engine.simulate(system, np.array([0.0, 0.0, 1.0, 0.0, 0.0]), T_FINAL, DT, step=H,
                          exogenous=jump_inputs(), threshold=threshold,
                          strategy=strategy)
    return system, strategy, sol


def _expected_jumps(calls) -> list[bool]:
    """made_jump by the contract: the first sub-step, after an event, after a boundary
    at which the sampler fired or the mode changed; not otherwise."""
    every = round(PERIOD / H)
    out = []
    for i, (_, mode, t, _, _) in enumerate(calls):
        if i == 0:
            out.append(True)
            continue
        k = round(t / H)
        on_boundary = abs(t - k * H) < 1e-12
        fired = on_boundary and k % every == 0
        changed = mode != calls[i - 1][1]
        out.append(bool(abs(t - EVENT) < 1e-12 or fired or changed))
    return out


def test_the_driver_tells_the_strategy_every_jump_and_nothing_else():
    system, rec, sol = run_jump_loop()
    x, w, modes = jump_closed_form()
    np.testing.assert_allclose(sol.z[0, :, 0], x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sol.z[0, :, 3], w, rtol=0, atol=1e-13)
    assert sol.modes == modes
    assert sol.stopped == [None]
    jumps = [c[4] for c in rec.calls]
    assert all(j is True or j is False for j in jumps), set(map(type, jumps))
    assert jumps == _expected_jumps(rec.calls)
    # Jumps of all three kinds happened, and plain steps too.
    assert sum(jumps) >= 6 and not all(jumps)
    # begin: this system, its step, and boundary actions that move the state;
    # start: the initial state after its boundary actions and mode judgement.
    assert rec.began[0] is system and rec.began[1] == H and rec.began[2] is True
    seg, mode, z = rec.started
    assert seg == 0 and mode == 0
    np.testing.assert_array_equal(z, [0.0, 0.5, 1.0, 0.0, 0.0])
    # finish: the last segment, mode and state, at t_final.
    seg, mode, z, t = rec.finished
    assert seg == 1 and mode == modes[-1] and t == pytest.approx(T_FINAL, abs=1e-12)
    np.testing.assert_array_equal(z, sol.z[0, -1])


def test_a_loop_without_boundary_actions_is_not_mutable():
    M = np.array([[-1.0]])
    system = engine.HybridSystem(n=1, event_times=(), matrix=lambda s, m: M,
                                 reset=lambda e, m: np.eye(1))
    rec = Recording(system)
    sol = engine.simulate(system, np.array([1.0]), 1.0, 0.1, strategy=rec)
    assert rec.began == (system, 0.1, False)
    np.testing.assert_allclose(sol.z[0, :, 0], np.exp(-np.arange(11) * 0.1), rtol=1e-14)


def test_still_in_is_asked_at_every_boundary_and_its_no_rejudges_the_mode():
    _, rec, sol = run_jump_loop(still=True)
    x, _, modes = jump_closed_form()
    assert sol.modes == modes
    np.testing.assert_allclose(sol.z[0, :, 0], x, rtol=0, atol=1e-13)
    K = round(T_FINAL / H)
    assert len(rec.asked) == K
    for k, (seg, mode, z) in enumerate(rec.asked, start=1):
        assert seg == (0 if k * H < EVENT else 1)
        # the mode in force over the step just taken, the state after the boundary
        assert mode == _mode(_u_of_step(k - 1))
        assert z is not None and z[1] == _u_of_step(k)


def test_a_shortened_sub_step_continues_from_where_it_ended():
    _, rec, sol = run_jump_loop(kinks=(0.13, 0.47, 0.91))
    x, w, _ = jump_closed_form()
    np.testing.assert_allclose(sol.z[0, :, 0], x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sol.z[0, :, 3], w, rtol=0, atol=1e-13)
    starts = [c[2] for c in rec.calls]
    for kink in (0.13, 0.47, 0.91):
        assert any(abs(t - kink) < 1e-12 for t in starts)


@pytest.mark.parametrize("stop_at, length", [
    (0.0, 1),  # stopped before its first step: the initial sample is kept
    (0.3, 2),  # between output samples: the last recorded one (0.2 s) is kept
    (0.4, 2),  # on an output sample: it is not kept
    (EVENT, 3),  # at the event inside an output step: 0.4 s is kept
])
def test_a_strategy_stop_keeps_the_samples_before_it(stop_at, length):
    _, rec, sol = run_jump_loop(stop_at=stop_at)
    x, _, _ = jump_closed_form()
    assert sol.length.tolist() == [length]
    assert isinstance(sol.length[0], np.integer)
    assert sol.z.shape == (1, length, 5)
    stop = sol.stopped[0]
    assert isinstance(stop, Exit) and stop.time == pytest.approx(stop_at, abs=1e-12)
    np.testing.assert_allclose(sol.z[0, :, 0], x[:length], rtol=0, atol=1e-13)
    assert rec.finished is None


def test_a_stop_at_the_finish_drops_the_last_sample():
    _, _, sol = run_jump_loop(finish_stop=True)
    N = round(T_FINAL / DT) + 1
    assert sol.length.tolist() == [N - 1]
    assert sol.stopped[0].time == pytest.approx(T_FINAL, abs=1e-12)


def test_a_state_on_the_bound_does_not_diverge_on_the_stepped_path():
    _, _, sol = run_jump_loop(threshold=1.0)  # the watched constant 1 sits on it
    assert sol.length.tolist() == [round(T_FINAL / DT) + 1]


def test_a_diverged_run_is_not_asked_whether_it_finished():
    _, rec, sol = run_jump_loop(finish_stop=True, threshold=0.25, watch=[0])
    x, _, _ = jump_closed_form()
    first = int(np.flatnonzero(np.abs(x) > 0.25)[0])
    assert sol.length.tolist() == [first] and sol.stopped == [None]
    assert rec.finished is None


# --- a batch of stepped runs -------------------------------------------------------------

@pytest.mark.parametrize("batch", [2, 3])
def test_a_batch_of_stepped_runs_is_each_run_alone_padded_with_zeros(batch):
    """Realisations x0 = 0, 0.3 (and 0.02) of the jump loop through one strategy: the
    second diverges first (|x| > 0.27), the third later; each row equals its run alone
    and the closed form, zeros past its length."""
    system = jump_loop()
    system.watch = np.array([0])
    z0 = np.zeros((batch, 5))
    z0[:, 2] = 1.0
    z0[:, 0] = [0.0, 0.3, 0.02][:batch]
    u = np.repeat(jump_inputs(), batch, axis=0)
    rec = Recording(system)
    sol = engine.simulate(system, z0, T_FINAL, DT, step=H, exogenous=u, threshold=0.27,
                          strategy=rec)
    alone = [engine.simulate(system, z0[b], T_FINAL, DT, step=H, exogenous=u[b:b + 1],
                             threshold=0.27, strategy=Recording(system)) for b in range(batch)]
    lengths = [int(a.length[0]) for a in alone]
    # |x| first beyond 0.27: never, at 0.2 s (sample 1), at 0.6 s (sample 3)
    assert sol.length.tolist() == lengths == [7, 1, 3][:batch]
    N = max(lengths)
    assert sol.z.shape == (batch, N, 5)
    assert sol.modes is None  # one realisation only
    assert sol.stopped == [None] * batch
    np.testing.assert_array_equal(sol.segments, alone[0].segments)
    x0, _, _ = jump_closed_form()
    for b in range(batch):
        L = lengths[b]
        np.testing.assert_array_equal(sol.z[b, :L], alone[b].z[0])
        np.testing.assert_array_equal(sol.z[b, L:], 0.0)
        # x is linear in x0: the closed form plus x0 times its own decay and halving
        t = np.arange(N) * DT
        decay = np.exp(-t) * np.where(t > EVENT, 0.5, 1.0)
        np.testing.assert_allclose(sol.z[b, :L, 0], (x0 + z0[b, 0] * decay[:len(x0)])[:L],
                                   rtol=0, atol=1e-13)
    single = engine.simulate(system, z0[:1], T_FINAL, DT, step=H, exogenous=u[:1],
                             strategy=Recording(system))
    assert single.modes == jump_closed_form()[2]


# --- a switch on the last bit of a step --------------------------------------------------

def _ramp(c: float) -> engine.HybridSystem:
    """z = [x, one]: x' = 1 while x <= c, x' = 2 beyond it (guard c - x, then x - c)."""
    def matrix(seg, mode):
        return np.array([[0.0, 1.0 + mode], [0.0, 0.0]])

    return engine.HybridSystem(
        n=2, event_times=(), matrix=matrix, reset=lambda e, m: np.eye(2),
        mode_of=lambda seg, z, prev: 0 if z[0] <= c else 1,
        guard=lambda seg, mode, z: (c - z[0]) if mode == 0 else (z[0] - c))


@pytest.mark.parametrize("c", [0.5, 0.5 - 2e-13], ids=["on_the_boundary", "inside_tol"])
def test_a_switch_at_the_end_of_a_step(c):
    """x reaches c at (or within the switch tolerance before) the end of the first
    step: one switch, and x(1) = c + 2 (1 - c)."""
    sol = engine.simulate(_ramp(c), np.array([0.0, 1.0]), 1.0, 0.5)
    assert sol.switches == 1
    np.testing.assert_allclose(sol.z[0, :, 0], [0.0, 0.5, c + 2 * (1 - c)], rtol=0,
                               atol=1e-12)
    assert sol.modes == [0, 0 if c == 0.5 else 1, 1]


def test_a_located_switch_is_a_jump_for_the_strategy():
    system = _ramp(0.3)
    rec = Recording(system)
    sol = engine.simulate(system, np.array([0.0, 1.0]), 1.0, 0.5, strategy=rec)
    np.testing.assert_allclose(sol.z[0, :, 0], [0.0, 0.3 + 2 * 0.2, 0.3 + 2 * 0.7],
                               rtol=0, atol=1e-12)
    assert sol.switches == 1
    starts = [c[2] for c in rec.calls]
    assert starts[0] == 0.0 and starts[1] == pytest.approx(0.3, abs=1e-12)
    assert starts[2:] == [0.5]
    assert [c[4] for c in rec.calls] == [True, True, False]


# --- the divergence check of the exact path ----------------------------------------------

def _growth(n_out: int, x0=(1.0,), watch=(0,)) -> tuple[engine.HybridSystem, np.ndarray]:
    """x' = x on n_out samples 0.01 apart (powers in blocks of 8 for 64 samples, stepped
    for 12), and the closed form exp(t) x0 per realisation."""
    M = np.array([[1.0]])
    system = engine.HybridSystem(n=1, event_times=(), matrix=lambda s, m: M,
                                 reset=lambda e, m: np.eye(1), watch=np.array(watch, int))
    t = np.arange(n_out) * 0.01
    return system, np.exp(t)[None, :] * np.array(x0)[:, None]


def test_a_sample_just_beyond_a_tight_bound_is_caught():
    """64 samples in 8 blocks of 8, every block start inside the bound and only the last
    sample beyond it, by 5e-7 of itself: the bound on a block's samples (largest start
    times the largest row sum of the powers, exact here) must keep its margin for
    rounding above the samples, not below."""
    assert engine._plan(1, 64, 1)[1] == 8
    system, x = _growth(64)
    threshold = x[0, -1] / (1 + 5e-7)
    sol = engine.simulate(system, np.array([1.0]), 0.63, 0.01, threshold=threshold)
    assert sol.length.tolist() == [63]
    np.testing.assert_allclose(sol.z[0, :, 0], x[0, :63], rtol=1e-13)


def test_a_divergence_at_the_last_block_start_alone():
    system, x = _growth(64)
    threshold = x[0, 56] / (1 + 1e-9)  # block start 7 (sample 56) is the first beyond
    sol = engine.simulate(system, np.array([1.0]), 0.63, 0.01, threshold=threshold)
    assert sol.length.tolist() == [56] and sol.culprit.tolist() == [0]
    np.testing.assert_allclose(sol.z[0, :, 0], x[0, :56], rtol=1e-13)


def test_a_stepped_batch_of_powers_diverging_midway():
    """12 samples (stepped, one per block), two realisations: the run stops for both at
    the first sample where either leaves the bound (sample 5 of the larger)."""
    assert engine._plan(1, 12, 1)[1] == 1
    system, x = _growth(12, x0=(2.0, 1.0))
    threshold = 0.5 * (x[0, 4] + x[0, 5])
    sol = engine.simulate(system, np.array([[2.0], [1.0]]), 0.11, 0.01, threshold=threshold)
    assert sol.length.tolist() == [5, 5]
    np.testing.assert_allclose(sol.z[:, :, 0], x[:, :5], rtol=1e-13)


def test_the_exact_path_without_watched_states_never_diverges():
    system, x = _growth(64, watch=())
    sol = engine.simulate(system, np.array([1.0]), 0.63, 0.01, threshold=1.1)
    assert sol.length.tolist() == [64]
    np.testing.assert_allclose(sol.z[0, :, 0], x[0], rtol=1e-13)


def test_a_watched_constant_on_the_bound_does_not_stop_the_exact_path():
    """z = [x, one], x' = -x: the watched one equals the bound at every block start."""
    M = np.array([[-1.0, 0.0], [0.0, 0.0]])
    system = engine.HybridSystem(n=2, event_times=(), matrix=lambda s, m: M,
                                 reset=lambda e, m: np.eye(2), watch=np.array([1]))
    sol = engine.simulate(system, np.array([1.0, 1.0]), 0.63, 0.01, threshold=1.0)
    assert sol.length.tolist() == [64]
    t = np.arange(64) * 0.01
    np.testing.assert_allclose(sol.z[0], np.stack([np.exp(-t), np.ones(64)], axis=1),
                               rtol=1e-13)


# --- the linear path ---------------------------------------------------------------------

def _held_growth(event: float, scale: float) -> engine.HybridSystem:
    """z = [x, u, u', y]: x' = x + u with u held (first-order), y' = -y; an event scales x."""
    M = np.zeros((4, 4))
    M[0, 0], M[0, 1], M[1, 2], M[3, 3] = 1.0, 1.0, 1.0, -1.0
    R = np.diag([scale, 1.0, 1.0, 1.0])
    return engine.HybridSystem(n=4, event_times=(event,), matrix=lambda s, m: M,
                               reset=lambda e, m: R, exo_index=np.array([1]),
                               exo_slope_index=np.array([2]), exo_foh=np.array([True]),
                               watch=np.array([0]))


def test_the_linear_path_checks_the_sample_after_an_event_step():
    """x' = x from 1 (u = 0), multiplied by 100 at 0.205 s: the first sample beyond 50 is
    the one that ends the event's step (0.21 s). The run is long (its output array is
    fresh memory), so a check of a sample not yet computed would see zeros."""
    t_final, dt = 11000.0, 0.01
    K = round(t_final / dt)
    system = _held_growth(0.205, 100.0)
    sol = engine.simulate(system, np.array([1.0, 0.0, 0.0, 1.0]), t_final, dt,
                          exogenous=np.zeros((1, K + 1, 1)), threshold=50.0)
    assert sol.path == "linear"
    assert sol.length.tolist() == [21]
    t = np.arange(21) * dt
    np.testing.assert_allclose(sol.z[0, :, 0], np.exp(t), rtol=1e-13)


@pytest.mark.parametrize("step", [0.01, 0.005, 0.0025])
def test_the_linear_path_with_a_ramp_at_every_step_ratio(step):
    """u = t (first-order hold, exact), x' = x + u from 0: x = e^t - 1 - t; an event at
    0.3 s scales x by 1 (a split step, nothing else)."""
    t_final, dt = 1.0, 0.01
    K = round(t_final / step)
    system = _held_growth(0.3, 1.0)
    u = (np.arange(K + 1) * step)[None, :, None]
    sol = engine.simulate(system, np.array([0.0, 0.0, 0.0, 1.0]), t_final, dt, step=step,
                          exogenous=u)
    t = np.arange(101) * dt
    np.testing.assert_allclose(sol.z[0, :, 0], np.exp(t) - 1 - t, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sol.z[0, :, 3], np.exp(-t), rtol=1e-13)
    np.testing.assert_array_equal(sol.segments, (t >= 0.3 - 1e-12).astype(int))


# --- the crossing searches ---------------------------------------------------------------

def test_bisection_halves_at_most_100_times_and_stops_at_a_width_of_tol():
    calls = []

    def g(t):
        calls.append(t)
        return 1.0 / 3.0 - t

    x = engine.bisect_crossing(g, 0.0, 1.0, 0.0)  # tol 0: the cap of 100 halvings
    assert len(calls) == 100 and g(x) < 0
    calls.clear()
    x = engine.bisect_crossing(g, 0.0, 1.0, 2.0 ** -10)  # a width of exactly tol stops
    assert len(calls) == 10 and 1.0 / 3.0 < x <= 1.0 / 3.0 + 2.0 ** -10


def _documented_secant(g, lo, hi, g_lo, g_hi, tol):
    """secant_crossing as its docstring states it, written out independently: regula
    falsi through the bracket's ends, kept tol/2 inside it; the Illinois rule (the value
    at an end that survives a second time in a row is halved); a bisection step instead
    after three steps that left the bracket wider than half its width at its last
    halving, or when the secant is undefined; stop at a width of tol. Returns the points
    evaluated and the result."""
    points = []
    kept = None  # the end kept by the last step
    last_halving, since = hi - lo, 0
    while hi - lo > tol and len(points) < 200:
        slope_ok = g_lo - g_hi > 0 and math.isfinite(g_lo - g_hi)
        if since >= 3 or not slope_ok:
            x = 0.5 * (lo + hi)
        else:
            x = hi + g_hi * (hi - lo) / (g_lo - g_hi)
            x = min(max(x, lo + 0.5 * tol), hi - 0.5 * tol)
            if not lo < x < hi:
                x = 0.5 * (lo + hi)
        gx = g(x)
        points.append(x)
        if gx >= 0:
            lo, g_lo = x, gx
            if kept == "hi":
                g_hi *= 0.5
            kept = "hi"
        else:
            hi, g_hi = x, gx
            if kept == "lo":
                g_lo *= 0.5
            kept = "lo"
        since += 1
        if hi - lo <= 0.5 * last_halving:
            last_halving, since = hi - lo, 0
    return points, hi


@pytest.mark.parametrize("g, lo, hi", [
    (lambda t: 0.5 - t ** 10, 0.0, 1.0),
    (lambda t: 2.0 - math.exp(t), 0.0, 5.0),
    (lambda t: 2.0 - math.exp(t), 0.25, 5.0),  # lo > 0: the width is hi - lo
    (lambda t: math.cos(t), 1.0, 3.0),
    (lambda t: math.expm1(-40.0 * t) + 0.5, 0.0, 1.0),
    (lambda t: 1.0 if t < 0.7 else -1.0, 0.0, 2.0),
    (lambda t: abs(t - 0.3) - 0.1 if t < 0.3 else 0.2 - t, 0.0, 1.0),
    (lambda t: 0.23 * (1.0 - t / 2.3e-4) if t < 5e-4 else -1.2e219, 0.0, 5.48e-4),
    (lambda t: 1e-3 - t, 0.0, 1.0),  # the secant point within tol / 2 of lo: kept inside
    (lambda t: 1.0 - 1e-3 - t, 0.0, 1.0),  # .. and of hi
    (lambda t: (0.4 - t) ** 3, 0.0, 1.0),  # a flat crossing: the Illinois rule acts
    (lambda t: 0.5 - t ** 10, 0.5, 1.5),  # a slow first step from lo > 0
    # Infinite values: no secant (bisection, exact halvings), or one only once lo moved.
    (lambda t: math.inf if t < 0.3 else -math.inf, 0.0, 1.0),
    (lambda t: math.inf if t < 0.3 else 0.3 - t, 0.0, 1.0),
    (lambda t: math.inf if t <= 0.0 else 0.5 - t ** 10, 0.0, 1.0),
    (lambda t: (0.4 - t) ** 3 if t < 0.9 else -math.inf, 0.0, 1.0),  # halved exactly
], ids=["t^10", "exp", "exp_from_0.25", "cos", "fast_decay", "jump", "kinks", "overflow",
        "near_lo", "near_hi", "cubic", "slow_from_0.5", "inf_both", "inf_then_linear",
        "inf_at_lo", "cubic_to_inf"])
@pytest.mark.parametrize("tol", [1e-12, 1e-3, 2.0 ** -6])
def test_secant_crossing_is_the_documented_iteration(g, lo, hi, tol):
    calls = []

    def counted(t):
        calls.append(t)
        return g(t)

    tol = tol * max(1.0, hi)
    x = engine.secant_crossing(counted, lo, hi, g(lo), g(hi), tol)
    points, ref = _documented_secant(g, lo, hi, g(lo), g(hi), tol)
    assert calls == points
    assert x == ref and g(x) < 0


@pytest.mark.parametrize("g, lo, hi, root", [
    (lambda t: 1e-30 - (t - 1.0), 1.0, 2.0, 1.0),  # the secant point rounds onto lo
    (lambda t: (2.0 - t) - 1e-30, 1.0, 2.0, 2.0),  # .. onto hi
], ids=["onto_lo", "onto_hi"])
def test_secant_crossing_with_a_tol_below_the_floats_resolution(g, lo, hi, root):
    """tol / 2 inside the bracket rounds onto its ends: the point falls back to the
    midpoint, and the search ends after its 200 evaluations at the best the floats
    allow."""
    calls = []

    def counted(t):
        calls.append(t)
        return g(t)

    x = engine.secant_crossing(counted, lo, hi, g(lo), g(hi), 1e-16)
    points, ref = _documented_secant(g, lo, hi, g(lo), g(hi), 1e-16)
    assert calls == points and len(calls) == 200
    assert x == ref and g(x) < 0 and abs(x - root) < 1e-15  # the root to the floats


@pytest.mark.parametrize("t_final", [0.5, 4.0])
def test_a_switch_is_located_to_1e_12_of_the_runs_time_scale(t_final):
    """The switch search halves the step down to tol = 1e-12 max(1, t_final) s: as many
    guard evaluations as that takes, and the located time within tol after the crossing."""
    c = 0.3
    system = _ramp(c)
    guard = system.guard
    seen = []

    def counted(seg, mode, z):
        seen.append(float(z[0]))
        return guard(seg, mode, z)

    system.guard = counted
    rec = Recording(system)
    sol = engine.simulate(system, np.array([0.0, 1.0]), t_final, 0.5, strategy=rec)
    tol = 1e-12 * max(1.0, t_final)
    # one evaluation at the end of each sub-step, the rest are the halvings of [0, 0.5]
    halvings = len(seen) - len(rec.calls)
    assert halvings == math.ceil(math.log2(0.5 / tol))
    t_switch = rec.calls[1][2]
    assert c < t_switch <= c + tol
    np.testing.assert_allclose(sol.z[0, -1, 0], c + 2 * (t_final - c), rtol=0, atol=4 * tol)


# --- a sub-step a hair shorter than the step ---------------------------------------------

@pytest.mark.parametrize("stepwise", [True, False], ids=["stepped", "linear"])
def test_a_sub_step_just_short_of_a_step_is_not_taken_as_the_step(stepwise):
    """x' = 1000 x, doubled by an event 5e-12 s after a boundary of the 1e-4 s grid (too
    far from it to be snapped onto it): the sub-step after the event is 5e-12 s short of
    a step, and taken as a whole step it would make x 5e-9 of itself too large."""
    h, a = 1e-4, 1000.0
    te = 10 * h + 5e-12
    M = np.zeros((3, 3))
    M[0, 0], M[1, 2] = a, 1.0
    R = np.diag([2.0, 1.0, 1.0])
    system = engine.HybridSystem(n=3, event_times=(te,), matrix=lambda s, m: M,
                                 reset=lambda e, m: R, exo_index=np.array([1]),
                                 exo_slope_index=np.array([2]), exo_foh=np.array([True]))
    K = 20
    sol = engine.simulate(system, np.array([1.0, 0.0, 0.0]), K * h, h,
                          exogenous=np.zeros((1, K + 1, 1)), stepwise=stepwise)
    assert sol.path == ("hybrid" if stepwise else "linear")
    t = np.arange(K + 1) * h
    np.testing.assert_allclose(sol.z[0, :, 0], np.exp(a * t) * np.where(t > te, 2.0, 1.0),
                               rtol=1e-12)
