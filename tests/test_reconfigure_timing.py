"""Reconfiguration: which failure starts the detection delay, what the redesign knows at
the switch (a change at the switch instant is known, one after it is not), and the
closed-loop eigenvalues and delay margin it reports, each against an independent
computation (scipy's Riccati solver, numpy's eigenvalues, tests/margin_oracle.py)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are
from typer.testing import CliRunner

from smcsq.base.errors import InputError
from smcsq.base.spec import Design
from smcsq.cli.commands import app
from smcsq.control.reconfigure import redesign
from smcsq.files.config import Source, scenario_from_data
from smcsq.models.plants import matrix_plant
from smcsq.simulation import runner

from . import margin_oracle as oracle

# The thesis aircraft, inputs [elevator, throttle], a moderate weight so that the gains
# (and margins) are of a size a small change of effectiveness shows in.
BASE = {"name": "r", "plant": {"model": "thesis_longitudinal"},
        "controllers": [{"law": "squaring", "name": "r",
                         "reconfigure": {"detection_delay": 0.5, "auto": True}}],
        "design": {"Q": {"track": "gamma_fp", "weight": 100.0}, "R": [0.01, 1000.0],
                   "gamma": 20.0},
        "simulation": {"t_final": 3.0, "dt": 0.01}}


def spec_of(actuators, delay=0.5):
    data = copy.deepcopy(BASE)
    data["actuators"] = actuators
    data["controllers"][0]["reconfigure"]["detection_delay"] = delay
    return scenario_from_data(Source(data, "r.yaml", {})).spec


def effectiveness(scale, onset):
    return {"effectiveness": {"scale": scale, "onset": onset}}


def lqr_on(spec, e):
    """LQR gain on the believed plant ``B diag(e)`` (inputs with e = 0 removed) with
    ``R' = D^-1 R D^-1``, written for all inputs (a removed one's row 0)."""
    keep = np.flatnonzero(e > 0)
    B = spec.plant.B[:, keep] * e[keep]
    R = spec.design.R[np.ix_(keep, keep)] / np.outer(e[keep], e[keep])
    X = solve_continuous_are(spec.plant.A, B, spec.design.Q, R)
    K = np.zeros((spec.plant.m, spec.plant.n))
    K[keep] = np.linalg.solve(R, B.T @ X)
    return K


def assert_same_gain(K, expected):
    """Row by row to 1e-8 of the row's size (the throttle's row is 1e-7 of the
    elevator's)."""
    K, expected = np.asarray(K), np.asarray(expected)
    for row, ref in zip(K, expected, strict=True):
        np.testing.assert_allclose(row, ref, rtol=0, atol=1e-8 * np.abs(ref).max())


def switch_of(spec):
    prepared = runner.prepare(spec)
    (stage,) = prepared.stages["r"]
    return prepared, stage


@pytest.mark.parametrize("actuators, onset", [
    # The later failure listed first: the earliest onset counts, not the first listed.
    ({"elevator": effectiveness(0.25, 1.5), "throttle": effectiveness(0.5, 1.0)}, 1.0),
    ({"elevator": effectiveness(0.5, 1.0), "throttle": effectiveness(0.25, 1.5)}, 1.0),
    # A stuck surface is a failure too, at its own onset.
    ({"elevator": {"stuck": {"onset": 0.4}}, "throttle": effectiveness(0.5, 1.0)}, 0.4),
    ({"elevator": {"stuck": {"onset": 1.25}}, "throttle": effectiveness(0.5, 0.75)}, 0.75),
    # An "effectiveness" of 1 from some onset changes nothing: not a failure.
    ({"elevator": effectiveness(1.0, 0.2), "throttle": effectiveness(0.5, 1.0)}, 1.0),
])
def test_the_detection_delay_starts_at_the_earliest_failure(actuators, onset):
    spec = spec_of(actuators)
    prepared, stage = switch_of(spec)
    assert stage.start == onset + 0.5
    facts = runner.controller_facts(prepared, "r", margins=False)["reconfiguration"][0]
    assert facts["failure_onset"] == onset and facts["switch_time"] == onset + 0.5
    assert (onset + 0.5, "r: law switched") in prepared.events["r"]


@pytest.mark.parametrize("delay, known", [
    (0.5, [0.25, 0.5]),     # the elevator's change at 1.5 s is the switch instant: known
    (0.4999, [1.0, 0.5]),   # 0.1 ms before it: not yet
    (0.6, [0.25, 0.5]),     # after it: known
])
def test_a_change_counts_from_its_onset_on(delay, known):
    spec = spec_of({"elevator": effectiveness(0.25, 1.5), "throttle": effectiveness(0.5, 1.0)},
                   delay)
    prepared, stage = switch_of(spec)
    facts = runner.controller_facts(prepared, "r", margins=False)["reconfiguration"][0]
    assert facts["believed_effectiveness"] == known
    assert_same_gain(stage.law.Kx, lqr_on(spec, np.array(known)))


@pytest.mark.parametrize("onset, known", [(1.5, 0.0), (1.5001, 1.0)])
def test_a_surface_stuck_at_the_switch_instant_is_lost_to_the_redesign(onset, known):
    spec = spec_of({"elevator": {"stuck": {"onset": onset}},
                    "throttle": effectiveness(0.5, 1.0)})
    _, stage = switch_of(spec)
    e = np.array([known, 0.5])
    assert_same_gain(stage.law.Kx, lqr_on(spec, e))
    if known == 0.0:
        np.testing.assert_array_equal(stage.law.Kx[0], 0.0)  # nothing asked of it


@pytest.fixture(scope="module")
def two_partial_failures():
    spec = spec_of({"elevator": effectiveness(0.25, 1.5), "throttle": effectiveness(0.5, 1.0)})
    prepared, stage = switch_of(spec)
    return spec, prepared, stage, np.array([0.25, 0.5])


def test_the_redesign_reports_the_eigenvalues_of_the_loop_it_runs(two_partial_failures):
    # After the switch the plant sees B diag(e) u: the loop is A - B diag(e) Kx, with Kx
    # the gain designed on that plant, not A - B Kx.
    spec, prepared, stage, e = two_partial_failures
    K = lqr_on(spec, e)
    A, B = spec.plant.A, spec.plant.B
    expected = np.sort_complex(np.linalg.eigvals(A - B @ np.diag(e) @ K))
    reported = np.sort_complex(np.asarray(stage.law.closed_loop_eigenvalues))
    np.testing.assert_allclose(reported, expected, rtol=1e-8)
    nominal_b = np.sort_complex(np.linalg.eigvals(A - B @ K))
    assert np.abs(nominal_b - expected).max() > 1.0  # the two differ: the test can tell
    facts = runner.controller_facts(prepared, "r", margins=False)["reconfiguration"][0]
    written = np.array([complex(re, im) for re, im in facts["design"][
        "closed_loop_eigenvalues"]])
    np.testing.assert_allclose(written, expected, rtol=1e-8)
    assert facts["design"]["max_real_eigenvalue"] == pytest.approx(expected.real.max(),
                                                                   rel=1e-8)


def test_the_margin_after_the_switch_is_that_of_the_effectiveness_then(two_partial_failures):
    spec, prepared, stage, e = two_partial_failures
    A, B = spec.plant.A, spec.plant.B
    assert oracle.is_stable(A, B, stage.law.Kx, effectiveness=e)
    tau, w = oracle.delay_margin(A, B, stage.law.Kx, effectiveness=e)
    facts = runner.controller_facts(prepared, "r")
    after = facts["reconfiguration"][0]["delay_margin"]
    assert after["delay_s"] == pytest.approx(tau, rel=1e-8)
    assert after["crossover_rad_s"] == pytest.approx(w, rel=1e-8)
    # With the elevator's change ignored the margin would be another (0.032 s, not 0.103).
    other = oracle.delay_margin(A, B, stage.law.Kx, effectiveness=(1.0, 0.5))[0]
    assert abs(other - tau) > 0.5 * tau
    # Before any failure: the nominal law with full effectiveness.
    tau0, _ = oracle.delay_margin(A, B, prepared.designs["r"].Kx)
    assert facts["delay_margin"]["delay_s"] == pytest.approx(tau0, rel=1e-8)


def test_design_prints_the_switch_and_the_margins(tmp_path, two_partial_failures):
    import yaml

    spec, _, stage, e = two_partial_failures
    data = copy.deepcopy(BASE)
    data["actuators"] = {"elevator": effectiveness(0.25, 1.5),
                         "throttle": effectiveness(0.5, 1.0)}
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(data))
    out = CliRunner().invoke(app, ["design", str(path)])
    assert out.exit_code == 0, out.output
    tau, w = oracle.delay_margin(spec.plant.A, spec.plant.B, stage.law.Kx, effectiveness=e)
    assert "r: reconfigures at t = 1.5 s (believed effectiveness [0.25, 0.5])" in out.output
    assert f"r after the switch at t = 1.5 s: {tau * 1e3:.4g} ms at {w:.4g} rad/s" in out.output


def test_the_redesigned_law_is_written_for_every_input():
    # Elevator stuck at 1.5 s (lost), throttle at half strength from 1 s: the squaring
    # law on the believed plant b' = 0.5 B[:, throttle], R' = R_tt / 0.25 (eq. 74, 76):
    # K' by Riccati, T' = b'^T b' K' (A + gamma I)^-1, L' = (b'^T b')^-1 T', G' =
    # (b'^T b')^-1; the lost elevator's rows are zero.
    spec = spec_of({"elevator": {"stuck": {"onset": 1.5}}, "throttle": effectiveness(0.5, 1.0)})
    _, stage = switch_of(spec)
    law = stage.law
    A, gamma = spec.plant.A, spec.design.gamma
    b = 0.5 * spec.plant.B[:, 1:]
    r = spec.design.R[1:, 1:] / 0.25
    K = np.linalg.solve(r, b.T @ solve_continuous_are(A, b, spec.design.Q, r))
    Ag = A + gamma * np.eye(spec.plant.n)
    T = (b.T @ b) @ K @ np.linalg.inv(Ag)
    L = np.linalg.solve(b.T @ b, T)
    G = np.linalg.inv(b.T @ b)
    for name, expected in (("K", K), ("L", L), ("Kx", L @ Ag), ("Fd", gamma * L),
                           ("Fdd", L), ("G", G)):
        M = np.asarray(getattr(law, name))
        assert M.shape[0] == 2, name
        np.testing.assert_array_equal(M[0], 0.0)
        np.testing.assert_allclose(M[1:], expected, rtol=1e-8, err_msg=name)
    # The sliding variable lives on the inputs that act: T and W stay 1 x n.
    np.testing.assert_allclose(law.T, T, rtol=1e-8)
    np.testing.assert_allclose(law.W, T, rtol=1e-8)


def test_an_impossible_redesign_names_the_lost_inputs():
    # Only u2 is left, and it cannot reach the unstable first state.
    plant = matrix_plant(np.array([[1.0, 0.0], [0.0, -1.0]]), np.eye(2))
    design = Design(Q=np.eye(2), R=np.eye(2), gamma=2.0)
    with pytest.raises(InputError) as info:
        redesign(plant, design, "squaring", np.array([0.0, 1.0]))
    message = info.value.problems[0].message
    assert message.startswith("the auto redesign on the believed plant (inputs ['u1'] lost, "
                              "effectiveness [0.0, 1.0]) is not possible: "), message


def test_the_faulted_eigenvalues_are_those_of_the_nominal_law_on_the_failed_plant(
        two_partial_failures):
    # The design facts' "faulted" eigenvalues: the nominal law Kx with the effectiveness
    # in force at the end of the run, A - B diag(e) Kx; none when nothing changes.
    spec, prepared, _, e = two_partial_failures
    A, B, K = spec.plant.A, spec.plant.B, prepared.designs["r"].Kx
    got = np.sort_complex(runner.faulted_eigenvalues(spec.plant, prepared.designs["r"], spec))
    expected = np.sort_complex(np.linalg.eigvals(A - B @ np.diag(e) @ K))
    np.testing.assert_allclose(got, expected, rtol=1e-10)
    assert np.abs(np.sort_complex(np.linalg.eigvals(A - B @ K)) - expected).max() > 1e-3
    nominal = scenario_from_data(Source({k: v for k, v in BASE.items() if k != "controllers"}
                                        | {"controllers": ["squaring"]}, "n.yaml", {})).spec
    law = runner.prepare(nominal).designs["squaring"]
    assert runner.faulted_eigenvalues(nominal.plant, law, nominal) is None


def test_the_switch_facts_say_how_it_was_designed_and_margins_only_when_asked(
        two_partial_failures):
    _, prepared, _, _ = two_partial_failures
    (stage,) = runner.controller_facts(prepared, "r", margins=False)["reconfiguration"]
    assert stage["auto"] is True and stage["gamma"] == 20.0
    assert "delay_margin" not in stage
    assert "delay_margin" not in runner.controller_facts(prepared, "r", margins=False)
    (stage,) = runner.controller_facts(prepared, "r")["reconfiguration"]
    assert "delay_margin" in stage


def test_the_margin_before_the_switch_is_that_of_the_nominal_loop():
    # An elevator failure at 0.8 s (before 1 s): the margin of the law in force from t = 0
    # is that of the nominal loop, not of the failed one.
    spec = spec_of({"elevator": effectiveness(0.25, 0.8)})
    prepared, _ = switch_of(spec)
    A, B, K = spec.plant.A, spec.plant.B, prepared.designs["r"].Kx
    tau0, _ = oracle.delay_margin(A, B, K)
    failed, _ = oracle.delay_margin(A, B, K, effectiveness=(0.25, 1.0))
    assert abs(failed - tau0) > 0.1 * tau0  # the test can tell them apart
    facts = runner.controller_facts(prepared, "r")
    assert facts["delay_margin"]["delay_s"] == pytest.approx(tau0, rel=1e-8)


def test_a_given_redesign_is_the_law_of_that_design_on_the_nominal_plant():
    # auto: false with a design of its own: after the switch the squaring law of that
    # design (its Q, R and gamma) on the nominal plant, whatever failed.
    data = copy.deepcopy(BASE)
    data["actuators"] = {"elevator": effectiveness(0.25, 1.0)}
    new = {"Q": {"track": "gamma_fp", "weight": 400.0}, "R": [0.1, 1000.0], "gamma": 5.0}
    data["controllers"][0]["reconfigure"] = {"detection_delay": 0.5, "auto": False,
                                             "design": new}
    spec = scenario_from_data(Source(data, "g.yaml", {})).spec
    prepared, stage = switch_of(spec)
    assert stage.start == pytest.approx(1.5) and stage.gamma == 5.0
    Q = np.diag([1.0, 400.0, 1.0, 1.0])
    R = np.diag([0.1, 1000.0])
    X = solve_continuous_are(spec.plant.A, spec.plant.B, Q, R)
    assert_same_gain(stage.law.Kx, np.linalg.solve(R, spec.plant.B.T @ X))
    (facts,) = runner.controller_facts(prepared, "r", margins=False)["reconfiguration"]
    assert facts["auto"] is False and facts["gamma"] == 5.0


def test_the_failure_events_of_the_figures_in_time_order():
    spec = spec_of({"elevator": effectiveness(0.25, 1.5), "throttle": effectiveness(0.5, 1.0)})
    assert runner.failure_events(spec) == ((1.0, "throttle effectiveness 0.5"),
                                           (1.5, "elevator effectiveness 0.25"))
    nominal = scenario_from_data(Source({k: v for k, v in BASE.items() if k != "controllers"}
                                        | {"controllers": ["squaring"],
                                           "actuators": {"elevator": {"limits": [-1, 1]}}},
                                        "n.yaml", {})).spec
    assert runner.failure_events(nominal) == ()
