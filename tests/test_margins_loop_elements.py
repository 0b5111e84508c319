"""Delay margins with an actuator lag, an output filter and a partial effectiveness in
the loop, through what a user sees (``simulate(...).design[c]`` and ``smcsq design``),
against an independent oracle (tests/margin_oracle.py: the loop transfer built and
evaluated by python-control, its crossings found by Brent's method; for one input also
python-control's own phase margins). The lag's pole is ``1 / time_constant`` and the
filter's ``2 pi cutoff_hz`` rad/s: the cases are chosen so that either unit mistake
moves the margin by a factor of more than 2."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import smcsq
from smcsq.cli.commands import app
from smcsq.models.plants import mass_spring_damper

from . import margin_oracle as oracle

A2 = [[0.0, 1.0], [-2.0, -0.5]]
B2 = [[0.0], [1.0]]


def one_input(lag, cutoff_hz, Q, R):
    """A damped oscillator with one input, an LQR law, and the given loop elements."""
    controller = {"law": "lqr", "name": "c"}
    if cutoff_hz is not None:
        controller["output_filter"] = {"cutoff_hz": cutoff_hz}
    data = {"name": "margin", "plant": {"model": "matrix", "A": A2, "B": B2},
            "controllers": [controller], "design": {"Q": list(Q), "R": R, "gamma": 1.0},
            "simulation": {"t_final": 0.05, "dt": 0.01}}
    if lag is not None:
        data["actuators"] = {"u1": {"time_constant": lag}}
    return data


@pytest.mark.parametrize("lag, cutoff_hz, Q, R", [
    (0.05, None, (100.0, 1.0), 0.01),   # 40.4 ms; with the pole at 0.05 rad/s: 2.66 s
    (None, 2.0, (100.0, 1.0), 0.01),    # 29.7 ms; with the pole at 2 rad/s: 0.89 s
    (0.05, 2.0, (10.0, 1.0), 0.1),      # 149 ms; either mistake: 9.1 s or 24 ms
])
def test_a_single_input_margin_is_the_phase_margin_over_the_crossover(lag, cutoff_hz, Q, R):
    design = smcsq.simulate(one_input(lag, cutoff_hz, Q, R)).design["c"]
    assert oracle.is_stable(A2, B2, design.Kx, lags=(lag,), cutoff_hz=cutoff_hz)
    expected = oracle.siso_delay_margin(A2, B2, design.Kx, lag=lag, cutoff_hz=cutoff_hz)
    tau, w = oracle.delay_margin(A2, B2, design.Kx, lags=(lag,), cutoff_hz=cutoff_hz)
    assert tau == pytest.approx(expected, rel=1e-9)  # the two oracles agree
    assert design.delay_margin == pytest.approx(expected, rel=1e-8)
    assert design.crossover == pytest.approx(w, rel=1e-8)
    # The elements matter here: without them the margin is another.
    bare = oracle.siso_delay_margin(A2, B2, design.Kx)
    assert abs(bare - expected) > 0.2 * expected


MSD = """\
name: msd_margin
plant: {model: mass_spring_damper}
controllers: [{law: lqr, name: c, output_filter: {cutoff_hz: 3.0}}]
design: {Q: {track: cart3_pos, weight: 100.0}, R: [1.0, 1.0], gamma: 1.0}
actuators:
  u1: {time_constant: 0.05, effectiveness: 0.5}
  u2: {time_constant: 0.2}
simulation: {t_final: 0.05, dt: 0.01}
"""


@pytest.fixture(scope="module")
def msd_design(tmp_path_factory):
    path = tmp_path_factory.mktemp("margin") / "msd_margin.yaml"
    path.write_text(MSD)
    return path, smcsq.simulate(path).design["c"]


def test_a_two_input_margin_with_different_lags_a_filter_and_a_weak_input(msd_design):
    # Each input has its own lag (0.05 s and 0.2 s), both the 3 Hz filter, u1 acts at half
    # strength: L = E Lag F Kx (sI - A)^-1 B, 2 x 2.
    _, design = msd_design
    plant = mass_spring_damper()
    elements = {"lags": (0.05, 0.2), "cutoff_hz": 3.0, "effectiveness": (0.5, 1.0)}
    assert oracle.is_stable(plant.A, plant.B, design.Kx, **elements)
    tau, w = oracle.delay_margin(plant.A, plant.B, design.Kx, **elements)
    assert design.delay_margin == pytest.approx(tau, rel=1e-8)
    assert design.crossover == pytest.approx(w, rel=1e-8)
    # Each element, dropped or in the wrong units, changes the margin by more than the
    # tolerance above (so each is tested): the lags swapped between the inputs, the
    # poles at the time constants, the cutoff in rad/s, full effectiveness.
    for changed in ({"lags": (0.2, 0.05)}, {"lags": (20.0, 5.0)},
                    {"cutoff_hz": 3.0 / (2 * np.pi)}, {"effectiveness": (1.0, 1.0)}):
        other = oracle.delay_margin(plant.A, plant.B, design.Kx, **{**elements, **changed})
        assert abs(other[0] - tau) > 1e-3 * tau, changed


def test_design_prints_the_margin_with_the_loop_elements(msd_design):
    path, design = msd_design
    out = CliRunner().invoke(app, ["design", str(path)])
    assert out.exit_code == 0, out.output
    plant = mass_spring_damper()
    tau, w = oracle.delay_margin(plant.A, plant.B, design.Kx, lags=(0.05, 0.2),
                                 cutoff_hz=3.0, effectiveness=(0.5, 1.0))
    assert f"c: {tau * 1e3:.4g} ms at {w:.4g} rad/s" in out.output
