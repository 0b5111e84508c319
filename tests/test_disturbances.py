"""Generic disturbances for any plant: sinusoids and band-limited white noise on
inputs (matched), states (unmatched) and sensors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcsq import simulation
from smcsq.controllers import design_laws
from smcsq.spec import Disturbance, Signal, Sinusoid, WhiteNoise

from .conftest import scenario, shortened


def msd_with(*disturbances, t_final=5.0):
    spec = shortened(scenario("msd_track_cart3"), t_final)
    return dataclasses.replace(spec, disturbances=tuple(disturbances))


def test_matched_sinusoid_matches_radau():
    d = Disturbance("push", "input", 0, Sinusoid(Signal("sine", amplitude=2.0, frequency=3.0,
                                                        phase=0.4)))
    spec = msd_with(d)
    _, trajectories = simulation.run(spec)
    tr = trajectories["squaring"]
    assert tr.path == "exact"  # deterministic disturbances are exosystem states
    np.testing.assert_allclose(tr.channels["push"], 2.0 * np.sin(3.0 * tr.t + 0.4), atol=1e-9)
    law = design_laws(spec.plant, spec.design, ["squaring"])["squaring"]
    A, B = spec.plant.A, spec.plant.B

    def f(t, x):
        xd = np.r_[np.full(4, np.sin(t)), np.full(4, np.cos(t))]
        xdd = np.r_[np.full(4, np.cos(t)), np.full(4, -np.sin(t))]
        u = -law.Kx @ x + law.Fd @ xd + law.Fdd @ xdd
        u[0] += 2.0 * math.sin(3.0 * t + 0.4)
        return A @ x + B @ u

    sol = solve_ivp(f, (0, 5.0), np.zeros(8), method="Radau", t_eval=tr.t[::10], rtol=1e-10,
                    atol=1e-12)
    assert np.abs(sol.y.T - tr.x[::10]).max() < 1e-6
    # Applied input does not include the disturbance: it is what the actuator delivers.
    np.testing.assert_array_equal(tr.u_applied, tr.u_cmd)


def test_unmatched_step_disturbance_enters_the_state_equation():
    d = Disturbance("shove", "state", 6, Sinusoid(Signal("step", time=1.0, value=0.5)))
    spec = msd_with(d)
    plain = simulation.run(msd_with())[1]["squaring"]
    tr = simulation.run(spec)[1]["squaring"]
    before = tr.t < 1.0
    np.testing.assert_allclose(tr.x[before], plain.x[before], rtol=0, atol=1e-11)
    assert np.abs(tr.x[~before] - plain.x[~before]).max() > 1e-4


def test_white_noise_is_held_with_the_right_intensity():
    noise = Disturbance("n", "input", 1, WhiteNoise(intensity=0.02, sample_time=0.01))
    spec = msd_with(noise, t_final=200.0)
    spec = dataclasses.replace(spec, simulation=dataclasses.replace(spec.simulation, dt=0.01),
                               controllers=spec.controllers[1:2])
    prepared = simulation.prepare(spec)
    exo = simulation.exogenous_inputs(prepared, [spec.seed])
    samples = exo[0, :, 0]
    # Variance intensity / sample_time; its sample estimate has relative std sqrt(2/N).
    n = samples.size
    var = 0.02 / 0.01
    assert abs(samples.var() / var - 1) < 5 * math.sqrt(2 / n)
    # Held over 5 internal steps when the sample time is 5 dt.
    coarse = dataclasses.replace(spec, disturbances=(dataclasses.replace(
        noise, source=WhiteNoise(0.02, 0.05)),))
    exo = simulation.exogenous_inputs(simulation.prepare(coarse), [1])[0, :, 0]
    assert np.all(exo[:5] == exo[0]) and exo[5] != exo[4]


def test_sensor_noise_reaches_the_controller_not_the_output():
    noise = Disturbance("n", "sensor", 2, WhiteNoise(intensity=1e-8, sample_time=0.001))
    tr = simulation.run(msd_with(noise, t_final=2.0))[1]["squaring"]
    np.testing.assert_array_equal(tr.y, tr.x)  # tracked output is the true state
    plain = simulation.run(msd_with(t_final=2.0))[1]["squaring"]
    assert np.abs(tr.u_cmd - plain.u_cmd).max() > 1e-3  # the controller felt it


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_is_seeded(seed):
    noise = Disturbance("n", "input", 0, WhiteNoise(intensity=1.0, sample_time=0.001))
    spec = dataclasses.replace(msd_with(noise, t_final=1.0), seed=seed)
    a = simulation.run(spec)[1]["squaring"]
    b = simulation.run(spec)[1]["squaring"]
    np.testing.assert_array_equal(a.x, b.x)
    other = simulation.run(dataclasses.replace(spec, seed=seed + 10))[1]["squaring"]
    assert not np.array_equal(a.x, other.x)
