"""The throttle's kinks on the nonlinear path (issue 25's defect): the gearing jumps at
0.77 (64.94 x 0.77 = 50.0038 % against 217.38 x 0.77 - 117.38 = 50.0026 %) and the
command reaches military power at 0.769941. A one-sided difference across the jump read
it as a throttle gain of 8e5 %, and a downward crossing of 0.77 in
aircraft_nonlinear_throttle_only_small.yaml made the airspeed jump by 0.03 ft/s in one
step (found against an independent Radau integration)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smcsq.f16 import engine
from smcsq.f16.model import F16Parameters, state_derivative_one
from smcsq.f16.trim import trim
from smcsq.files.config import load_scenario
from smcsq.simulation import nonlinear
from smcsq.simulation.runner import prepare, run_controller
from smcsq.simulation.scenario import NonlinearPlant

from .conftest import CONFIGS


@pytest.fixture(scope="module")
def equations():
    point = trim(502.0, 500.0, 0.0, params=F16Parameters(xcg=0.30))
    return nonlinear.F16Equations(NonlinearPlant("f16", point, "static"), gust=False)


def _throttle_column(equations, thr: float) -> np.ndarray:
    v = np.array([502.0, 0.04, 0.04, 0.0, 500.0, 50.0, -2.0, thr, 0.0, 0.0])
    return equations.linearise(v, equations(v), 1).J[:, nonlinear.VARIABLES.index("throttle")]


@pytest.mark.parametrize("edge", [0.77, 50.0 / 64.94])
def test_the_throttle_gain_is_its_cell_s_on_either_side_of_a_break(equations, edge):
    """Just below a break the column is the slope of the cell below it, just above the
    slope of the cell above; never the jump (or the mean slope) across it."""
    for side in (-1.0, 1.0):
        near = _throttle_column(equations, edge + side * 1e-12)
        inside = _throttle_column(equations, edge + side * 2e-5)
        np.testing.assert_allclose(near, inside, rtol=1e-4, atol=1e-9)
        # dV_t/dt per unit throttle: thrust over mass, tens of ft/s^2 (not 1e5)
        assert 10.0 < near[0] < 200.0


def test_the_break_at_military_command_is_a_cell_of_its_own():
    v = [502.0, 0.04, 0.04, 0.0, 500.0, 50.0, -2.0]
    cells = [nonlinear._inspect(0.0, [*v, thr, 0.0, 0.0])[2][4:]
             for thr in (0.7699, 0.76995, 0.7701)]
    assert len(set(cells)) == 3
    assert engine.tgear_one(0.76995) > 50.0 > engine.tgear_one(0.7699)


def test_airspeed_follows_its_derivative_through_the_throttle_breaks():
    """The squaring law of the throttle-only config crosses 0.77 downwards at 12.64 s: the
    airspeed's increments over each output step are the trapezoidal integral of the
    model's own dV_t/dt along the run (to the thrust's switching between steps)."""
    spec = load_scenario(CONFIGS / "aircraft_nonlinear_throttle_only_small.yaml").spec
    spec = dataclasses.replace(spec, simulation=dataclasses.replace(spec.simulation,
                                                                     t_final=12.9),
                               controllers=tuple(c for c in spec.controllers
                                                 if c.name == "squaring"))
    tr = run_controller(prepare(spec), "squaring")[0]
    t0 = spec.nonlinear.trim
    x, u = tr.x, tr.u_applied
    keep = tr.t >= 12.5
    thr = u[keep, 1] + t0.throttle
    assert thr.max() > 0.77 > thr.min()  # it crosses the breaks in the window
    vdot = []
    for xi, ui in zip(x[keep], u[keep], strict=True):
        book = [t0.airspeed + xi[0], t0.alpha + xi[3] - xi[1], t0.theta + xi[3], xi[2],
                t0.altitude, t0.power]
        vdot.append(state_derivative_one(book, [t0.elevator_deg + np.degrees(ui[0]),
                                                t0.throttle + ui[1]], t0.params, "static")[0])
    vdot = np.array(vdot)
    dv = np.diff(x[keep, 0])
    trapezoid = 0.5 * spec.simulation.dt * (vdot[1:] + vdot[:-1])
    # The defect added 0.018 ft/s in one step; thrust switching inside a step (the law
    # is bang-bang here) costs at most dt |d(dV/dt)| / 2 = 0.004.
    assert np.max(np.abs(dv - trapezoid)) < 5e-3
