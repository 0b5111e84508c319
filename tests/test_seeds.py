"""Seeds: Monte Carlo realisation seeds and the random inputs they draw, against
derivations written here from numpy's documented SeedSequence and Generator semantics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smcsq.base.spec import Disturbance, Signal, Sinusoid, WhiteNoise
from smcsq.models import dryden
from smcsq.simulation import runner as simulation
from smcsq.simulation.metrics import rms
from smcsq.studies.montecarlo import run_monte_carlo

from .conftest import scenario, shortened


def expected_seeds(seed: int, count: int) -> list[int]:
    """Realisation ``i`` is the ``i``-th child of ``SeedSequence(seed)``: the sequence with
    spawn key ``(i,)`` (numpy's definition of ``spawn``), its first 64-bit word shifted
    right by one (a non-negative 63-bit integer, a valid ``--seed``)."""
    return [int(np.random.SeedSequence(seed, spawn_key=(i,)).generate_state(1, np.uint64)[0])
            >> 1 for i in range(count)]


@pytest.mark.parametrize("seed, count", [(0, 1), (1, 5), (2**40 + 3, 17)])
def test_realisation_seeds_are_the_spawned_children_in_order(seed, count):
    """Guards against spawning the realisations in another order (e.g. reversed), which
    no test noticed before."""
    seeds = simulation.realisation_seeds(seed, count)
    assert seeds == expected_seeds(seed, count)
    assert all(0 <= s < 2**63 for s in seeds) and len(set(seeds)) == count
    # Realisation i does not depend on how many are drawn: a longer study extends a shorter.
    assert simulation.realisation_seeds(seed, count + 3)[:count] == seeds


def test_monte_carlo_realisation_i_uses_the_ith_child_seed():
    """Guards against Monte Carlo pairing realisations with seeds in another order."""
    spec = shortened(scenario("aircraft_gust"), 0.5)
    mc = run_monte_carlo(spec, 3, batch=2)
    seeds = expected_seeds(spec.seed, 3)
    assert mc.seeds == seeds
    frame = mc.frame()
    for r in (0, 2):  # one realisation in each batch
        rows = frame[frame["realisation"] == r]
        assert set(rows["seed"]) == {seeds[r]}
        _, single = simulation.run(dataclasses.replace(spec, seed=seeds[r]))
        tr = single["squaring"]
        value = rows[(rows["controller"] == "squaring") & (rows["variable"] == "gamma_fp")
                     & (rows["metric"] == "rms_error")]["value"].iloc[0]
        assert value == pytest.approx(rms(tr.t, tr.error)[1], rel=1e-12)


def test_exogenous_inputs_draw_gust_then_noises_in_file_order():
    """Each realisation's random inputs come from ``Generator(PCG64(seed))`` in a fixed
    order: the Dryden gust, then each white noise in file order (sinusoids draw nothing),
    each noise sample ``sqrt(intensity / sample_time) N(0, 1)`` held over its sample time.
    """
    base = shortened(scenario("aircraft_gust"), 0.05)
    disturbances = (
        Disturbance("n1", "input", 0, WhiteNoise(intensity=0.02, sample_time=0.001)),
        Disturbance("s", "input", 1, Sinusoid(Signal("sine", amplitude=1.0, frequency=2.0))),
        Disturbance("n2", "sensor", 0, WhiteNoise(intensity=1.0, sample_time=0.005)),
    )
    spec = dataclasses.replace(base, disturbances=disturbances)
    prepared = simulation.prepare(spec)
    h = prepared.step
    K = round(spec.simulation.t_final / h)
    assert K == 50
    seeds = [3, 2**62 + 5]
    exo = simulation.exogenous_inputs(prepared, seeds)
    assert exo.shape == (2, K + 1, 4)  # u_g, w_g, n1, n2
    for b, seed in enumerate(seeds):
        rng = np.random.Generator(np.random.PCG64(seed))
        u_g, w_g = dryden.gust_series(spec.gust.parameters, K, h, rng)
        n1 = rng.standard_normal(K + 1) * math.sqrt(0.02 / 0.001)
        n2 = np.repeat(rng.standard_normal(K // 5 + 1) * math.sqrt(1.0 / 0.005), 5)[:K + 1]
        np.testing.assert_array_equal(exo[b, :, 0], u_g)
        np.testing.assert_array_equal(exo[b, :, 1], w_g)
        np.testing.assert_allclose(exo[b, :, 2], n1, rtol=1e-15, atol=0)
        np.testing.assert_allclose(exo[b, :, 3], n2, rtol=1e-15, atol=0)


def test_exogenous_inputs_hold_a_noise_that_does_not_divide_the_horizon():
    # 7 internal steps per sample over 50 steps: 8 samples, the last one held 1 step.
    base = shortened(scenario("msd_track_cart3"), 0.05)
    noise = Disturbance("n", "input", 0, WhiteNoise(intensity=1.0, sample_time=0.007))
    spec = dataclasses.replace(base, disturbances=(noise,))
    exo = simulation.exogenous_inputs(simulation.prepare(spec), [11])
    samples = np.random.Generator(np.random.PCG64(11)).standard_normal(8) * math.sqrt(
        1.0 / 0.007)
    np.testing.assert_allclose(exo[0, :, 0], np.repeat(samples, 7)[:51], rtol=1e-15, atol=0)


def test_deterministic_scenarios_draw_nothing():
    prepared = simulation.prepare(shortened(scenario("msd_track_cart3"), 0.1))
    assert simulation.exogenous_inputs(prepared, [1, 2]) is None


def test_exogenous_inputs_lateral_gust_then_noises_then_sensor_noise():
    """The whole draw order of a six-degree-of-freedom realisation: the gust's five
    normals per sample (three longitudinal, then two for the lateral ``v_g``), then each
    white noise in file order, then each sensor's own noise in the order of its states --
    a sensor without noise (intensity 0) draws nothing and has no column. Every noise
    sample is ``sqrt(intensity / sample_time) N(0, 1)``, held over its sample time (a hold
    that does not divide the horizon keeps its last sample for the steps left)."""
    base = shortened(scenario("f16_rudder_failure_detected"), 0.1)
    gust = dataclasses.replace(base.gust, lateral=True)
    meas = base.measurement
    n = len(meas.names)
    intensity = (0.5, 0.0, 2.0e-4, 0.0, 3.0, 0.0, 0.0, 7.0e-6)
    sample_time = (0.01, 0.02, 0.03, 0.01, 0.07, 0.01, 0.01, 0.04)
    assert len(intensity) == len(sample_time) == n
    meas = dataclasses.replace(meas, noise_intensity=intensity, noise_sample_time=sample_time)
    noise = Disturbance("n1", "input", 0, WhiteNoise(intensity=0.02, sample_time=0.02))
    # the filters' own measurement-noise intensities, since some sensors have none
    controllers = tuple(dataclasses.replace(
        c, estimator=dataclasses.replace(c.estimator, measurement_noise=(1.0e-4,) * n))
        for c in base.controllers)
    spec = dataclasses.replace(base, gust=gust, measurement=meas, disturbances=(noise,),
                               controllers=controllers)
    prepared = simulation.prepare(spec)
    h = prepared.step
    K = round(spec.simulation.t_final / h)
    assert (h, K) == (0.01, 10)
    seeds = [5, 2**61 + 3]
    exo = simulation.exogenous_inputs(prepared, seeds)
    noisy = [(q, ts) for q, ts in zip(intensity, sample_time, strict=True) if q > 0]
    assert exo.shape == (2, K + 1, 3 + 1 + len(noisy))  # u_g, w_g, v_g, n1, 4 sensors

    def held(rng: np.random.Generator, q: float, ts: float) -> np.ndarray:
        per = round(ts / h)
        values = rng.standard_normal(K // per + 1) * math.sqrt(q / ts)
        return np.repeat(values, per)[:K + 1]

    p = spec.gust.parameters
    for b, seed in enumerate(seeds):
        rng = np.random.Generator(np.random.PCG64(seed))
        Z = rng.standard_normal((5, 1, K + 1))
        u_g, w_g = dryden.gust_from_normals(p, h, Z[:3].copy())
        v_g = dryden.lateral_gust_from_normals(p, h, Z[3:].copy())
        np.testing.assert_array_equal(exo[b, :, 0], u_g[0])
        np.testing.assert_array_equal(exo[b, :, 1], w_g[0])
        np.testing.assert_array_equal(exo[b, :, 2], v_g[0])
        assert np.std(exo[b, :, 2]) > 0  # the lateral gust is there
        np.testing.assert_allclose(exo[b, :, 3], held(rng, 0.02, 0.02), rtol=1e-15, atol=0)
        for col, (q, ts) in enumerate(noisy, start=4):
            np.testing.assert_allclose(exo[b, :, col], held(rng, q, ts), rtol=1e-15, atol=0)


def test_a_lateral_gust_alone_draws_its_normals_per_realisation():
    """Without other noises: realisation b's v_g is the lateral filter on the 4th and
    5th of its own generator's normals, whatever the other realisations draw."""
    base = shortened(scenario("f16_coordinated_turn"), 0.1)
    spec = base if base.gust.lateral else dataclasses.replace(
        base, gust=dataclasses.replace(base.gust, lateral=True))
    prepared = simulation.prepare(spec)
    h = prepared.step
    K = round(spec.simulation.t_final / h)
    one = simulation.exogenous_inputs(prepared, [9])
    two = simulation.exogenous_inputs(prepared, [4, 9])
    assert one.shape == (1, K + 1, 3)
    np.testing.assert_array_equal(two[1], one[0])
    Z = np.random.Generator(np.random.PCG64(9)).standard_normal((5, 1, K + 1))
    v_g = dryden.lateral_gust_from_normals(spec.gust.parameters, h, Z[3:].copy())
    np.testing.assert_array_equal(one[0, :, 2], v_g[0])
