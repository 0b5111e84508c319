"""Tune constraints: the sign of a violation for ``max`` and ``min`` bounds (``<= 0``
feasible, as optuna reads it), and bounds written as a multiple of the base design's
own value -- through the tune file, the scoring and a one-trial study, against the base
scenario simulated on its own."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import optuna
import pytest
from typer.testing import CliRunner

from smcsq.base.thresholds import REL_TOL
from smcsq.cli.commands import app
from smcsq.files.config.tune import load_tune
from smcsq.studies.runs import simulate_scenario
from smcsq.studies.tune import (
    Evaluation,
    _constraints,
    bounds,
    feasible,
    pareto_front,
    recorded,
    score,
    session_seed,
    utopia_closest,
)

TUNE = """\
name: bounds
base:
  plant: {{model: mass_spring_damper}}
  controllers: [squaring]
  design:
    Q: {{track: cart3_pos, weight: 1.0e+9}}
    R: [10.0, 10.0]
    gamma: 20.0
  references:
    cart3_pos: {{type: sine}}
    cart3_vel: {{type: cosine}}
  simulation: {{t_final: 0.2, dt: 0.01}}
space:
  design.gamma: {{log_uniform: [5.0, 50.0]}}
objectives:
  - minimize: {{controller: squaring, variable: cart3_pos, metric: rms_error}}
constraints:
{constraints}trials: 1
"""

EFFORT = "{controller: squaring, variable: total, metric: control_effort"
ERROR = "{controller: squaring, variable: cart3_pos, metric: max_abs_error"


def tune_file(tmp_path, *constraints):
    path = tmp_path / "bounds.yaml"
    path.write_text(TUNE.format(constraints="".join(f"  - {c}\n" for c in constraints)))
    return path


def evaluation(tune, value):
    """One realisation in which every constraint's metric has ``value``."""
    row = {t.key: value for t in tune.constraints}
    row[("squaring", "total", "diverged")] = 0.0
    row[("squaring", "cart3_pos", "rms_error")] = 1.0
    return Evaluation([row])


def test_a_violation_is_positive_beyond_a_max_and_below_a_min(tmp_path):
    tune = load_tune(tune_file(tmp_path, EFFORT + ", max: 2.0}", ERROR + ", min: 0.5}"))
    assert [(t.bound_kind, t.bound) for t in tune.constraints] == [("max", 2.0), ("min", 0.5)]
    limits = bounds(tune, {})
    assert limits == [2.0, 0.5]
    for value, expected in ((1.0, [-1.0, -0.5]), (3.0, [1.0, -2.5]), (0.2, [-1.8, 0.3])):
        result = score(tune, evaluation(tune, value), limits)
        # value - bound for a max, bound - value for a min, less the rounding slack; the
        # last entry is the diverged fraction (never diverge).
        slack = [REL_TOL * 2.0, REL_TOL * 0.5]
        assert result["constraints"] == pytest.approx(
            [e - s for e, s in zip(expected, slack, strict=True)] + [0.0], rel=1e-12,
            abs=1e-15)
        assert result["feasible"] == (0.5 <= value <= 2.0)
    # A metric no realisation produced violates its constraint.
    row = {("squaring", "total", "diverged"): 0.0,
           ("squaring", "cart3_pos", "rms_error"): 1.0}
    assert score(tune, Evaluation([row]), limits)["constraints"][:2] == [math.inf] * 2


def test_a_base_bound_is_the_base_value_times_its_factor(tmp_path):
    tune = load_tune(tune_file(tmp_path, EFFORT + ", max: base, base_factor: 1.5}",
                               ERROR + ", min: base, base_factor: 0.25}",
                               EFFORT + ", max: base}"))
    assert [(t.bound_kind, t.bound, t.base_factor) for t in tune.constraints] == [
        ("max", None, 1.5), ("min", None, 0.25), ("max", None, 1.0)]
    assert [t.bound_text().split(" ", 1)[1] for t in tune.constraints] == [
        "<= 1.5 x base", ">= 0.25 x base", "<= base"]
    base = {tune.constraints[0].label: 4.0, tune.constraints[1].label: 2.0}
    assert bounds(tune, base) == [6.0, 0.5, 4.0]


def test_a_study_scores_its_base_trial_against_multiples_of_the_base(tmp_path):
    # The first trial is the base design itself: 1.5 x its effort bounds it from above
    # (met), 0.5 x from above (violated by half the base value), 0.5 x its max error
    # from below (met).
    path = tune_file(tmp_path, EFFORT + ", max: base, base_factor: 1.5}",
                     EFFORT + ", max: base, base_factor: 0.5}",
                     ERROR + ", min: base, base_factor: 0.5}")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["tune", str(path), "--out", str(out), "--no-plots",
                                      "--jobs", "1"])
    assert result.exit_code == 0, result.output
    tune = load_tune(path)
    metrics = {(c, v, m): val for _, c, v, m, val, _ in
               simulate_scenario(tune.base_spec).metrics}
    effort = metrics[("squaring", "total", "control_effort")]
    error = metrics[("squaring", "cart3_pos", "max_abs_error")]
    manifest = json.loads((out / "bounds" / "manifest.json").read_text())
    written = [c["bound"] for c in manifest["constraints"][:3]]
    assert written == pytest.approx([1.5 * effort, 0.5 * effort, 0.5 * error], rel=1e-12)
    study = optuna.load_study(study_name="bounds",
                              storage=f"sqlite:///{out / 'bounds' / 'study.db'}")
    (trial,) = study.trials
    assert trial.user_attrs.get("base_design") is True
    got = recorded(trial)["constraints"]  # the batched record (issue 30)
    assert got[:3] == pytest.approx([-0.5 * effort, 0.5 * effort, -0.5 * error], rel=1e-6)
    assert got[3] == 0.0
    assert "0,COMPLETE" in (out / "bounds" / "trials.csv").read_text()
    rows = (out / "bounds" / "trials.csv").read_text().splitlines()
    header, first = rows[0].split(","), rows[1].split(",")
    assert first[header.index("feasible")] == "0"


def test_a_diverging_controller_makes_a_trial_infeasible(tmp_path):
    tune = load_tune(tune_file(tmp_path, EFFORT + ", max: 2.0}"))
    rows = []
    for diverged in (0.0, 1.0, 0.0, 0.0):
        row = {t.key: 1.0 for t in tune.constraints}
        row[("squaring", "total", "diverged")] = diverged
        row[("squaring", "cart3_pos", "rms_error")] = 1.0
        rows.append(row)
    result = score(tune, Evaluation(rows), [2.0])
    assert result["diverged"] == {"squaring": 0.25}
    assert result["constraints"][-1] == 0.25 and not result["feasible"]


def test_the_diverged_fraction_of_no_realisation_is_nan_and_silent():
    # np.mean of nothing is NaN too, but with a RuntimeWarning ("Mean of empty slice").
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isnan(Evaluation([]).fraction_diverged("squaring"))
        rows = [{("squaring", "total", "diverged"): d} for d in (1.0, 0.0, 0.0, 1.0, 1.0)]
        assert Evaluation(rows).fraction_diverged("squaring") == 0.6
        # a controller without the flag in a row: NaN there, never counted diverged
        assert Evaluation(rows).fraction_diverged("other") == 0.0


def test_a_trial_is_feasible_when_no_violation_is_positive():
    assert feasible(SimpleNamespace(user_attrs={"constraints": [-1.0, 0.0]}))
    assert not feasible(SimpleNamespace(user_attrs={"constraints": [-1.0, 0.5]}))
    # The same in the batched record of issue 30 (the form above is a study's before it).
    assert feasible(SimpleNamespace(user_attrs={"result": {"constraints": [-1.0, 0.0]}}))
    assert not feasible(SimpleNamespace(user_attrs={"result": {"constraints": [0.0, 0.5]}}))
    # A trial that stored no violations (it failed) is not feasible.
    assert _constraints(SimpleNamespace(user_attrs={})) == [math.inf]
    assert not feasible(SimpleNamespace(user_attrs={}))


def test_a_sessions_sampler_seed():
    # The study's seed for a new study; joined or resumed, the rule the manifest states:
    # SeedSequence([seed, trials already in the study]).generate_state(1)[0].
    assert session_seed(5, 0) == 5
    for existing in (1, 2, 40):
        expected = int(np.random.SeedSequence([5, existing]).generate_state(1)[0])
        assert session_seed(5, existing) == expected
    assert len({session_seed(5, k) for k in (1, 2, 3)}) == 3


def _utopia_brute_force(values, directions):
    v = np.array(values, dtype=float)
    for j, d in enumerate(directions):
        if d == "maximize":
            v[:, j] = -v[:, j]
    best = None
    for i, row in enumerate(v):
        total = 0.0
        for j in range(v.shape[1]):
            lo, hi = v[:, j].min(), v[:, j].max()
            total += ((row[j] - lo) / (hi - lo if hi > lo else 1.0)) ** 2
        if best is None or total < best[0]:
            best = (total, i)
    return best[1]


def test_the_front_and_the_utopia_point_with_ties_scales_and_maximised_objectives():
    # (1, 2) dominates (1, 3): equal in one objective, better in the other.
    pts = np.array([[1.0, 2.0], [1.0, 3.0], [0.0, 5.0], [2.0, 1.0]])
    assert pareto_front(pts, ["minimize", "minimize"]).tolist() == [True, False, True, True]
    rng = np.random.default_rng(3)
    for trial in range(30):
        v = rng.random((12, 3)) * [1.0, 100.0, 1e-3]  # objectives of different scales
        if trial % 3 == 0:
            v[:, 2] = 7.0  # a constant objective
        directions = [("minimize", "maximize")[k] for k in rng.integers(0, 2, 3)]
        assert utopia_closest(v, directions) == _utopia_brute_force(v, directions)
    # Squared distances, each objective already on [0, 1]: (0.6, 0.6) is nearer than the
    # corners (0.72 < 1; not so for plain sums), (0.9, 0.2) nearer than (0.7, 0.7)
    # (0.85 < 0.98; not so for cubes).
    assert utopia_closest(np.array([[0.6, 0.6], [1.0, 0.0], [0.0, 1.0]]),
                          ["minimize", "minimize"]) == 0
    assert utopia_closest(np.array([[0.7, 0.7], [0.9, 0.2], [0.0, 1.0], [1.0, 0.0]]),
                          ["minimize", "minimize"]) == 1
