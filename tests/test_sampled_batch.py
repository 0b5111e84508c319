"""The sampled-mode batch path (engine._sampled_batch): a batch of realisations whose
modes change only where a sampler fires is stepped together. Checked against the
closed form of a scalar switched loop, against the one-realisation stepped path, and,
for the failure detector, against the metrics of realisations simulated one by one."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from smcsq.files.config import load_scenario
from smcsq.simulation import runner
from smcsq.simulation.engine import HybridSystem, Sampler, simulate

CONFIGS = Path(__file__).parents[1] / "configs"
RATES = {0: 1.0, 1: -0.5}  # x' = a(mode) x: growth until the flag, decay after
LEVEL, PERIOD, EVENT = 2.0, 0.01, 0.5  # the flag's level, its sampler's period, an event


def _system(event_gain: float = 1.0) -> HybridSystem:
    """``z = (x, flag)``; the flag is set (sticky) at the first sample with x > LEVEL and
    is the mode; at t = EVENT a reset multiplies x by ``event_gain``."""

    def matrix(seg: int, mode: object) -> np.ndarray:
        return np.array([[RATES[int(mode)], 0.0], [0.0, 0.0]])

    def reset(seg: int, mode: object) -> np.ndarray:
        return np.diag([event_gain, 1.0])

    def flag(seg: int, mode: object, z: np.ndarray) -> np.ndarray:
        return np.maximum(z[1:2], (z[0:1] > LEVEL).astype(float))

    return HybridSystem(
        n=2, event_times=(EVENT,), matrix=matrix, reset=reset,
        mode_of=lambda seg, z, prev: round(float(z[1])),
        actions=(Sampler(np.array([1]), flag, PERIOD, batched=True),),
        watch=np.array([0]), mode_rows=lambda seg: np.array([[0.0, 1.0]]))


def _closed_form(x0: float, t: np.ndarray, gain: float) -> np.ndarray:
    """x(t) of :func:`_system`, sample by sample: the flag is judged at every sample
    (after the event's reset where they coincide); between samples x = x_k e^(a t)."""
    x, flagged = x0, x0 > LEVEL
    knots = [(0.0, x, flagged)]
    for k in range(1, round(t[-1] / PERIOD) + 1):
        x *= math.exp(RATES[int(flagged)] * PERIOD)
        if abs(k * PERIOD - EVENT) < 1e-12:
            x *= gain
        flagged = flagged or x > LEVEL
        knots.append((k * PERIOD, x, flagged))
    out = np.empty_like(t)
    for i, ti in enumerate(t):
        tk, xk, fk = knots[math.floor(ti / PERIOD + 1e-9)]
        out[i] = xk * math.exp(RATES[int(fk)] * (ti - tk))
    return out


def test_batch_equals_closed_form_and_the_one_realisation_path():
    system = _system(event_gain=1.5)
    x0 = np.array([0.1, 0.5, 1.0, 1.9, 3.0])  # flags at different samples (or at once)
    z0 = np.stack([x0, np.zeros_like(x0)], axis=1)
    assert system.sampled_batch
    sol = simulate(system, z0, 3.0, 0.001)
    assert sol.mode_codes is not None and sol.path == "hybrid"
    t = np.arange(3001) * 0.001
    for b, x in enumerate(x0):
        np.testing.assert_allclose(sol.z[b, :, 0], _closed_form(x, t, 1.5), rtol=1e-10)
        one = simulate(system, z0[b], 3.0, 0.001)
        np.testing.assert_allclose(sol.z[b], one.z[0], rtol=1e-12, atol=1e-14)
        assert [sol.mode_keys[c] for c in sol.mode_codes[b]] == list(one.modes)
    # The flags came at different times: more than one mode was present at once.
    assert len({tuple(sol.mode_codes[:, i]) for i in range(0, 3001, 50)}) > 2


def test_a_diverged_realisation_stops_where_the_bound_is_crossed_the_others_run_on():
    system = _system()
    z0 = np.array([[1.0, 0.0], [-3.0, 0.0]])  # -3 e^t never passes LEVEL: it grows
    sol = simulate(system, z0, 4.0, 0.001, threshold=50.0)
    # |x| > 50 first at t = ln(50 / 3); the run keeps the samples before it.
    assert sol.length[1] == math.ceil(math.log(50.0 / 3.0) / 0.001)
    assert sol.length[0] == 4001 and sol.culprit[1] == 0 and sol.culprit[0] == -1
    assert np.all(np.isfinite(sol.z[0]))
    one = simulate(system, z0[1], 4.0, 0.001, threshold=50.0)
    assert one.length[0] == sol.length[1]


def test_a_sampler_that_needs_one_realisation_keeps_the_batch_apart():
    system = _system()
    a = system.actions[0]
    system.actions = (Sampler(a.index, a.fn, a.period, batched=False),)
    assert not system.sampled_batch
    with pytest.raises(ValueError, match="one realisation at a time"):
        simulate(system, np.zeros((2, 2)), 1.0, 0.001)


def _detector_spec(tmp_path: Path, name: str, t_final: float):
    text = (CONFIGS / f"{name}.yaml").read_text().replace("t_final: 30.0",
                                                           f"t_final: {t_final}")
    text = text.replace("    after_failure: [10.0, 30.0]\n", "").replace(
        "    after_switch: [12.0, 30.0]\n", "")
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return load_scenario(path).spec


@pytest.mark.parametrize("name", ["aircraft_elevator_failure_detected",
                                  "aircraft_elevator_failure_detected_twin"])
def test_detector_monte_carlo_batch_scores_as_one_run_at_a_time(tmp_path, name):
    """The detector's loop in a Monte Carlo batch: every realisation's metrics (alarm
    time, isolated input, tracking) equal those of the same seed simulated alone."""
    spec = _detector_spec(tmp_path, name, 12.0)
    prepared = runner.prepare(spec)
    loop = prepared.loops["detected"]
    assert loop.system.sampled_batch
    seeds = [3, 4, 5]
    exo = runner.exogenous_inputs(prepared, seeds)
    batch = runner.score_controller(prepared, "detected", seeds, exo)
    for b in range(len(seeds)):
        sol = simulate(loop.system, loop.z0, spec.simulation.t_final, spec.simulation.dt,
                       step=prepared.step, exogenous=exo[b:b + 1],
                       threshold=spec.simulation.divergence_bound)
        times = np.arange(spec.simulation.n_steps + 1) * spec.simulation.dt
        alone = runner.trajectory_rows(spec, runner._trajectory(
            loop, "detected", sol, 0, times, spec, prepared.events.get("detected", ())))
        got = {(v, m): x for v, m, x in batch[b]}
        want = {(v, m): x for v, m, x in alone}
        assert got.keys() == want.keys()
        # The states agree to about 1e-12 relative; a metric of a difference of states
        # (the estimation error of V_t ~ 500 ft/s) thus to about 1e-9 absolute.
        for key, value in want.items():
            assert got[key] == pytest.approx(value, rel=1e-8, abs=1e-8), key
        for key in [k for k in want if k[0] == "total" and "alarm" in k[1]]:
            assert got[key] == want[key], key  # the same sample, not merely close
        if name.endswith("detected"):
            assert got[("total", "isolated_input")] == 1.0
            assert 10.0 < got[("total", "alarm_time")] < 12.0
        else:
            assert got[("total", "isolated_input")] == 0.0


def test_solutions_held_at_once_never_share_the_reused_memory():
    """The engine reuses the memory of a batch's states once nothing refers to it
    (engine._reusable): two solutions held at once are distinct, and a third after the
    first is dropped is computed afresh, not left over."""
    system = _system()
    z0 = np.array([[0.5, 0.0], [1.0, 0.0]])
    first = simulate(system, z0, 1.0, 0.001)
    kept = first.z.copy()
    second = simulate(system, 2.0 * z0, 1.0, 0.001)
    assert not np.shares_memory(first.z, second.z)
    np.testing.assert_array_equal(first.z, kept)  # not overwritten by the second run
    del first
    third = simulate(system, z0, 1.0, 0.001)
    np.testing.assert_array_equal(third.z, kept)
    np.testing.assert_allclose(second.z[:, :, 0], _closed_form_pair(2.0 * z0), rtol=1e-10)


def _closed_form_pair(z0: np.ndarray) -> np.ndarray:
    t = np.arange(1001) * 0.001
    return np.stack([_closed_form(float(x), t, 1.0) for x in z0[:, 0]])


def _rich_system(event: float, flag_period: float = 0.02,
                 s2_period: float = 0.03) -> HybridSystem:
    """``z = (x, flag, s2, w, wdot)``: x' = a(mode) x + w - 0.1 s2 with w a first-order
    hold exogenous input (slope wdot); the flag (the mode) set at the first sample of
    period ``flag_period`` with x > LEVEL; s2 = x + flag sampled every ``s2_period``;
    at ``event`` a reset triples x."""
    def matrix(seg: int, mode: object) -> np.ndarray:
        M = np.zeros((5, 5))
        M[0, 0], M[0, 3], M[0, 2], M[3, 4] = RATES[int(mode)], 1.0, -0.1, 1.0
        return M

    def flag(seg: int, mode: object, z: np.ndarray) -> np.ndarray:
        return np.maximum(z[1:2], (z[0:1] > LEVEL).astype(float))

    def s2(seg: int, mode: object, z: np.ndarray) -> np.ndarray:
        return z[0:1] + z[1:2]

    return HybridSystem(
        n=5, event_times=(event,), matrix=matrix,
        reset=lambda seg, mode: np.diag([3.0, 1.0, 1.0, 1.0, 1.0]),
        mode_of=lambda seg, z, prev: round(float(z[1])),
        exo_index=np.array([3]), exo_slope_index=np.array([4]),
        exo_foh=np.array([True]),
        actions=(Sampler(np.array([1]), flag, flag_period, batched=True),
                 Sampler(np.array([2]), s2, s2_period, batched=True)),
        watch=np.array([0]), mode_rows=lambda seg: np.array([[0.0, 1.0, 0.0, 0.0, 0.0]]))


def _agree_with_one_at_a_time(system: HybridSystem, t_final: float, dt: float,
                              step: float) -> None:
    rng = np.random.default_rng(3)
    K = round(t_final / step)
    x0 = np.array([0.1, 0.4, 0.9, 1.6])
    z0 = np.zeros((x0.size, 5))
    z0[:, 0] = x0
    exo = 0.05 * rng.standard_normal((x0.size, K + 1, 1))
    together = simulate(system, z0, t_final, dt, step=step, exogenous=exo)
    for b in range(x0.size):
        alone = simulate(system, z0[b], t_final, dt, step=step, exogenous=exo[b:b + 1])
        assert together.length[b] == alone.length[0]
        np.testing.assert_allclose(together.z[b], alone.z[0], rtol=1e-11, atol=1e-13)
        assert [together.mode_keys[c] for c in together.mode_codes[b]] == list(alone.modes)
        np.testing.assert_array_equal(together.segments, alone.segments)


@pytest.mark.parametrize("event", [0.5 - 2e-11, 0.5 + 2e-11, 0.5 - 5e-12, 0.5003])
def test_an_event_just_before_at_or_inside_a_step_is_applied_as_one_at_a_time(event):
    """An event within tol_t before a boundary (0.5 - 2e-11 at t_final 30: not snapped,
    inside the 3e-11 window), just after one, within the snap distance, and inside a
    step: the reset falls in the same step as on the one-realisation path."""
    _agree_with_one_at_a_time(_rich_system(event), 30.0, 0.01, 0.01)


def test_two_samplers_off_the_output_grid_and_a_decimated_output_agree():
    # periods 0.004 and 0.007 s on a 1 ms step, output every 5 ms
    _agree_with_one_at_a_time(_rich_system(0.2503, 0.004, 0.007), 2.0, 0.005, 0.001)


def test_a_long_sampler_period_is_taken_in_bounded_blocks():
    """A sampler period of 400 steps: the blocks stay at most _MAX_BLOCK steps long (the
    held inputs' map of a block grows as its square) and the states still agree."""
    from smcsq.simulation import engine

    system = _rich_system(0.7, flag_period=0.4, s2_period=0.4)
    _agree_with_one_at_a_time(system, 4.0, 0.001, 0.001)
    runner_ = engine._SampledBatch(system, system.event_times, np.zeros((2, 5)),
                                   np.arange(4001) * 0.001, 0.001, 1,
                                   np.zeros((2, 4001, 1)), math.inf)
    runner_.run()
    assert max(L for _, _, L in runner_.blocks) <= engine._MAX_BLOCK
