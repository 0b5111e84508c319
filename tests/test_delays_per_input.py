"""Delays on some inputs only, the undelayed ones first in the input vector: on the grid
each delayed input is its own command ``d`` samples earlier, each undelayed one is its
command, and the trajectory is the method of steps' with only those inputs delayed."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcsq.files.config import Source, scenario_from_data
from smcsq.simulation import runner

BASE = {"name": "d", "plant": {"model": "mass_spring_damper"},
        "controllers": ["pseudo_inverse"],
        "design": {"Q": {"track": "cart3_pos", "weight": 1.0e9}, "R": [10.0, 10.0],
                   "gamma": 20.0},
        "references": {"cart3_pos": {"type": "sine"}, "cart3_vel": {"type": "cosine"}},
        "initial_state": {"cart1_pos": 0.1},
        "simulation": {"t_final": 1.0, "dt": 0.001}}


def run(actuators):
    data = copy.deepcopy(BASE)
    data["actuators"] = actuators
    spec = scenario_from_data(Source(data, "d.yaml", {})).spec
    prepared, trs = runner.run(spec)
    return spec, prepared.designs["pseudo_inverse"], trs["pseudo_inverse"]


def method_of_steps(spec, law, delays, t_eval):
    """xdot = A x + sum_j B_j u_j(t - tau_j), u = -Kx x + Fd x_d + Fdd xdot_d, u(t < 0) =
    u(0), in pieces of the shortest delay with DOP853's dense output."""
    A, B = spec.plant.A, spec.plant.B

    def u_of(t, x):
        xd = np.array([s.evaluate(np.asarray(t))[0] for s in spec.references])
        xdd = np.array([s.evaluate(np.asarray(t))[1] for s in spec.references])
        return -law.Kx @ x + law.Fd @ xd + law.Fdd @ xdd

    u0 = u_of(0.0, spec.x0)
    step = min(d for d in delays if d > 0)
    pieces = []

    def x_at(t):
        for p in reversed(pieces):
            if p.t[0] <= t:
                return p.sol(t)
        return spec.x0

    t0, x = 0.0, spec.x0.copy()
    while t0 < t_eval[-1] - 1e-12:
        t1 = min(t0 + step, t_eval[-1])

        def f(t, x):
            u = np.empty(len(delays))
            for j, tau in enumerate(delays):
                if tau == 0:
                    u[j] = u_of(t, x)[j]
                else:
                    u[j] = u0[j] if t - tau <= 0 else u_of(t - tau, x_at(t - tau))[j]
            return A @ x + B @ u

        sol = solve_ivp(f, (t0, t1), x, method="DOP853", rtol=1e-11, atol=1e-12,
                        dense_output=True)
        pieces.append(sol)
        x, t0 = sol.y[:, -1], t1
    return np.array([x_at(t) for t in t_eval])


@pytest.mark.parametrize("delays", [(0.0, 0.02), (0.01, 0.0), (0.005, 0.02)])
def test_each_input_is_delayed_by_its_own_delay(delays):
    actuators = {name: {"delay": tau} for name, tau in zip(("u1", "u2"), delays,
                                                              strict=True) if tau > 0}
    spec, law, tr = run(actuators)
    for j, tau in enumerate(delays):
        d = round(tau / 1e-3)
        if d == 0:
            np.testing.assert_array_equal(tr.u_applied[:, j], tr.u_cmd[:, j])
            continue
        np.testing.assert_array_equal(tr.u_applied[:d + 1, j], tr.u_cmd[0, j])
        scale = np.abs(tr.u_cmd[:, j]).max()
        assert np.abs(tr.u_applied[d:, j] - tr.u_cmd[:-d, j]).max() <= 1e-12 * scale
    t_eval = np.arange(0.0, 1.0 + 1e-9, 0.05)
    exact = method_of_steps(spec, law, delays, t_eval)
    idx = np.round(t_eval / 1e-3).astype(int)
    # First-order hold between exact samples: O(h^2) (about 1e-6 here on states of 0.1).
    assert np.abs(tr.x[idx] - exact).max() <= 2e-5 * np.abs(exact).max()
