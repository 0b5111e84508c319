"""`smcsq tune`: studies, outputs, reproduction of best.yaml, resume, sharing, Ctrl-C,
failed trials and bad tune files. Short horizons and few trials keep this fast."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.studies import storage
from smcsq.studies.tune import pareto_front, utopia_closest

from .conftest import ROOT, sigint_default

runner = CliRunner()

BASE = """\
  plant: {model: mass_spring_damper}
  controllers: [pseudo_inverse, squaring]
  design:
    Q: {track: cart3_pos, weight: 1.0e+9}
    R: [10.0, 10.0]
    gamma: 20.0
  references:
    cart3_pos: {type: sine}
    cart3_vel: {type: cosine}
  uncertainty:
    - {parameter: mass, relative: 0.2}
  seed: 4
  simulation: {t_final: 1.0, dt: 0.002}
"""

TUNE = """\
name: {name}
base:
{base}space:
  design.gamma: {{log_uniform: [5.0, 100.0]}}
  design.R.0: {{log_uniform: [0.1, 100.0]}}
objectives:
  - minimize: {{controller: squaring, variable: cart3_pos, metric: rms_error}}
{more}constraints:
  - {{controller: squaring, variable: total, metric: control_effort, max: base}}
robust: {{realisations: 3, aggregate: p95}}
sampler: {sampler}
seed: 5
trials: {trials}
"""


def tune_file(tmp_path: Path, name: str = "small", *, trials: int = 5, sampler: str = "tpe",
              more: str = "") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(TUNE.format(name=name, base=BASE, trials=trials, sampler=sampler,
                                more=more))
    return path


def tune(*args: str) -> object:
    result = runner.invoke(app, ["tune", *args])
    assert result.exit_code == 0, result.output
    return result


def trials_table(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "trials.csv").drop(columns=["duration_s"])


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    path = tune_file(tmp)
    out = tmp / "out"
    result = tune(str(path), "--out", str(out), "--jobs", "1")
    return path, out / "small", result.output


def test_a_study_writes_its_outputs(study):
    _, folder, output = study
    for name in ("study.db", "trials.csv", "best.yaml", "history.png", "parameters.png",
                 "importance.csv", "importance.png", "manifest.json"):
        assert (folder / name).stat().st_size > 0, name
    assert (folder / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    trials = pd.read_csv(folder / "trials.csv")
    assert len(trials) == 5 and (trials["state"] == "COMPLETE").all()
    assert {"param:design.gamma", "param:design.R.0",
            "objective:squaring/cart3_pos/rms_error/p95",
            "constraint:squaring/total/control_effort/p95", "diverged:squaring", "feasible",
            "duration_s", "error"} <= set(trials.columns)
    # The first trial is the base design itself (start_from_base), and it meets its own
    # "no worse than the base" constraint.
    assert trials.loc[0, "param:design.gamma"] == 20.0 and trials.loc[0, "param:design.R.0"] == 10
    assert trials.loc[0, "feasible"] == 1
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["monte_carlo"]["realisations"] == 3
    assert len(manifest["monte_carlo"]["seeds"]) == 3
    assert manifest["trials"]["by_state"] == {"COMPLETE": 5}
    assert "optuna" in manifest["versions"]
    base = manifest["base_design"]["squaring/cart3_pos/rms_error/p95"]
    assert trials.loc[0, "objective:squaring/cart3_pos/rms_error/p95"] == base
    # The console compares the chosen design with the base scenario's own.
    assert "tuned" in output and "base" in output and "best: trial" in output
    # The best trial is the feasible one with the smallest objective.
    feasible = trials[trials["feasible"] == 1]
    best = feasible.loc[feasible["objective:squaring/cart3_pos/rms_error/p95"].idxmin()]
    assert manifest["chosen"]["number"] == int(best["number"])


def test_best_yaml_reproduces_the_objective(study, tmp_path):
    _, folder, _ = study
    manifest = json.loads((folder / "manifest.json").read_text())
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(folder / "best.yaml"), "--out", str(out),
                                 "--no-plots"])
    assert result.exit_code == 0, result.output
    dist = pd.read_csv(out / "small_best_montecarlo" / "montecarlo_distributions.csv")
    row = dist[(dist["controller"] == "squaring") & (dist["variable"] == "cart3_pos")
               & (dist["metric"] == "rms_error")].iloc[0]
    assert row["p95"] == pytest.approx(manifest["chosen"]["values"][0], rel=1e-9, abs=0)
    # All controllers of the base scenario are in the file; the study simulated one.
    assert set(dist["controller"]) == {"pseudo_inverse", "squaring"}


def test_same_seed_gives_the_same_trials_whatever_the_jobs(study, tmp_path):
    path, folder, _ = study
    reference = trials_table(folder)
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}"
        tune(str(path), "--out", str(out), "--jobs", jobs, "--no-plots")
        assert trials_table(out / "small").equals(reference), jobs


def test_resume_continues_and_an_existing_study_needs_it(tmp_path):
    path = tune_file(tmp_path, "resumed", trials=3)
    out = tmp_path / "out"
    tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots")
    first = trials_table(out / "resumed")
    result = runner.invoke(app, ["tune", str(path), "--out", str(out), "--no-plots"])
    assert result.exit_code == 2 and "--resume" in result.output
    tune(str(path), "--out", str(out), "--resume", "--trials", "5", "--jobs", "1",
         "--no-plots")
    both = trials_table(out / "resumed")
    assert len(both) == 5 and both.iloc[:3].equals(first)
    # The resumed session does not repeat the first proposals.
    assert len(set(both["param:design.gamma"])) == 5
    # A changed tune file cannot resume the study.
    path.write_text(path.read_text().replace("[5.0, 100.0]", "[5.0, 90.0]"))
    result = runner.invoke(app, ["tune", str(path), "--out", str(out), "--resume"])
    assert result.exit_code == 2 and "different tune file" in result.output


def _smcsq(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.Popen([sys.executable, "-m", "smcsq", *args], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)


def _load(folder: Path, name: str):
    """The study, opened under its claim lock as smcsq opens it: a bare load_study while a
    tune process creates the tables races it to stamp the schema (IntegrityError on
    alembic_version, in the polling loop of the Ctrl-C test)."""
    import optuna

    url = f"sqlite:///{folder / 'study.db'}"
    with storage.ClaimLock(storage.parse(url), name):
        return optuna.load_study(study_name=name, storage=url)


def test_two_processes_share_one_sqlite_study(tmp_path):
    path = tune_file(tmp_path, "shared", trials=8)
    out = tmp_path / "out"
    procs = [_smcsq("tune", str(path), "--out", str(out), "--resume", "--seed", str(s),
                    "--jobs", "1", "--no-plots") for s in (1, 2)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    study = _load(out / "shared", "shared")
    states = [t.state.name for t in study.trials]
    # Each process stops once the study holds 8 trials: at most one extra in flight.
    assert 8 <= len(states) <= 9 and set(states) == {"COMPLETE"}
    gammas = [t.params["design.gamma"] for t in study.trials]
    assert len(set(gammas)) >= len(gammas) - 1  # only the enqueued base design may repeat
    assert len(pd.read_csv(out / "shared" / "trials.csv")) == len(states)


def test_ctrl_c_leaves_a_consistent_study_that_resume_continues(tmp_path):
    path = tune_file(tmp_path, "stopped", trials=400)
    out = tmp_path / "out"
    proc = _smcsq("tune", str(path), "--out", str(out), "--jobs", "1", "--no-plots")
    db = out / "stopped" / "study.db"
    deadline = time.time() + 60
    while time.time() < deadline:
        time.sleep(0.3)
        if db.exists():
            try:
                if sum(t.state.name == "COMPLETE" for t in _load(out / "stopped",
                                                                 "stopped").trials) >= 3:
                    break
            except Exception:  # the study is being created
                continue
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err
    study = _load(out / "stopped", "stopped")
    states = [t.state.name for t in study.trials]
    assert "RUNNING" not in states
    failed = [t for t in study.trials if t.state.name == "FAIL"]
    assert all(t.user_attrs.get("interrupted") for t in failed) and len(failed) <= 1
    done = states.count("COMPLETE")
    assert (out / "stopped" / "trials.csv").is_file()  # outputs of the trials so far
    tune(str(path), "--out", str(out), "--resume", "--trials", str(done + 2), "--jobs", "1",
         "--no-plots")
    study = _load(out / "stopped", "stopped")
    assert [t.state.name for t in study.trials].count("COMPLETE") == done + 2


def test_failed_trials_are_recorded_with_their_error(tmp_path):
    text = """\
name: laws
base:
  plant: {model: mass_spring_damper}
  controllers: [{law: squaring, name: tuned}]
  design: {Q: {track: cart1_pos, weight: 1.0e+9}, R: [10.0, 10.0], gamma: 20.0}
  references: {cart1_pos: {type: sine}, cart1_vel: {type: cosine}}
  simulation: {t_final: 3.0, dt: 0.005}
space:
  controllers.0.law: {choice: [squaring, squaring_exact]}
  design.gamma: {uniform: [10.0, 30.0]}
objectives:
  - minimize: {controller: tuned, variable: cart1_pos, metric: rms_error}
sampler: random
seed: 3
trials: 8
"""
    path = tmp_path / "laws.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots")
    trials = pd.read_csv(out / "laws" / "trials.csv", keep_default_na=False)
    exact = trials[trials["param:controllers.0.law"] == "squaring_exact"]
    # The exact law tracking cart 1 is unstable (+11.6 at gamma 10 to +51.9 at 30): every
    # run diverges within 3 s, so the trial has no objective value and fails with that
    # reason.
    assert len(exact) > 0 and (exact["state"] == "FAIL").all()
    assert exact["error"].str.contains("diverged").all()
    good = trials[trials["param:controllers.0.law"] == "squaring"]
    assert (good["state"] == "COMPLETE").all() and (good["error"] == "").all()
    assert "fail" in result.output
    # A deterministic base: best.yaml is a single run whose metrics.csv holds the objective.
    manifest = json.loads((out / "laws" / "manifest.json").read_text())
    assert "monte_carlo" not in (out / "laws" / "best.yaml").read_text()
    run = runner.invoke(app, ["run", str(out / "laws" / "best.yaml"), "--out",
                              str(tmp_path / "run"), "--no-plots", "--no-timeseries"])
    assert run.exit_code == 0, run.output
    metrics = pd.read_csv(tmp_path / "run" / "laws_best" / "metrics.csv")
    value = metrics.query("controller == 'tuned' and variable == 'cart1_pos' and "
                          "metric == 'rms_error'")["value"].iloc[0]
    assert value == pytest.approx(manifest["chosen"]["values"][0], rel=1e-9, abs=0)


def test_two_objectives_give_a_pareto_front(tmp_path):
    more = "  - minimize: {controller: squaring, variable: total, metric: control_effort}\n"
    path = tune_file(tmp_path, "front", trials=8, more=more,
                     sampler="{type: nsga2, population_size: 4}")
    path.write_text(path.read_text().replace(
        "constraints:\n  - {controller: squaring, variable: total, metric: control_effort, "
        "max: base}\n", ""))
    out = tmp_path / "out"
    tune(str(path), "--out", str(out), "--jobs", "1")
    folder = out / "front"
    assert (folder / "pareto.png").stat().st_size > 0 and (folder / "best.yaml").is_file()
    manifest = json.loads((folder / "manifest.json").read_text())
    front = manifest["pareto"]
    files = sorted(p.name for p in (folder / "pareto").iterdir())
    assert files == [f"trial-{p['number']:05d}.yaml" for p in sorted(front, key=lambda p:
                                                                      p["number"])]
    values = np.array([p["values"] for p in front])
    assert np.all(pareto_front(values, ["minimize", "minimize"]))
    assert manifest["chosen"]["number"] in {p["number"] for p in front}


def test_pareto_front_and_utopia_point_against_brute_force():
    rng = np.random.default_rng(1)
    v = rng.random((40, 2))
    mask = pareto_front(v, ["minimize", "minimize"])
    for i in range(40):
        dominated = any(np.all(v[j] <= v[i]) and np.any(v[j] < v[i]) for j in range(40))
        assert mask[i] == (not dominated)
    # Maximising the second objective is minimising its negative.
    assert np.array_equal(pareto_front(v * [1, -1], ["minimize", "maximize"]), mask)
    pts = np.array([[0.0, 10.0], [4.0, 4.0], [10.0, 0.0], [5.0, 6.0]])
    assert utopia_closest(pts, ["minimize", "minimize"]) == 1
    assert math.isclose(np.hypot(0.4, 0.4), np.min(np.hypot(*(pts / 10).T)))


BAD = [
    ("space:\n  design.gammma: {log_uniform: [1.0, 10.0]}\n", "space.design.gammma",
     "unknown key 'gammma'", "gammma"),
    ("space: {}\n", "space", "at least 1", "space: {}"),
    ("space:\n  design.gamma: {log_uniform: [-1.0, 10.0]}\n", "space.design.gamma",
     "log_uniform needs low > 0", "-1.0"),
    ("space:\n  design.R.5: {log_uniform: [1.0, 10.0]}\n", "space.design.R.5",
     "out of range", "R.5"),
]


@pytest.mark.parametrize("space, field, message, marker", BAD)
def test_bad_spaces_exit_2_with_field_and_line(tmp_path, space, field, message, marker):
    text = TUNE.format(name="bad", base=BASE, trials=3, sampler="tpe", more="")
    start = text.index("space:")
    end = text.index("objectives:")
    _rejected(tmp_path, text[:start] + space + text[end:], field, message, marker)


@pytest.mark.parametrize("old, new, field, message", [  # the line is that of `new`
    ("metric: rms_error}", "metric: rms_eror}", "objectives[0].minimize.metric",
     "no metric 'rms_eror'"),
    ("metric: control_effort, max", "metric: control_effrt, max", "constraints[0].metric",
     "no metric 'control_effrt'"),
    ("{controller: squaring, variable: cart3_pos", "{controller: squarin, variable: cart3_pos",
     "objectives[0].minimize.controller", "controller 'squarin' is not in the base"),
    ("variable: cart3_pos", "variable: cart9_pos", "objectives[0].minimize.variable",
     "unknown variable 'cart9_pos'"),
])
def test_bad_objectives_and_constraints_exit_2(tmp_path, old, new, field, message):
    text = TUNE.format(name="bad", base=BASE, trials=3, sampler="tpe", more="")
    assert old in text
    _rejected(tmp_path, text.replace(old, new), field, message, new)


def _rejected(tmp_path: Path, text: str, field: str, message: str, marker: str) -> None:
    """Exit 2, naming the field and the YAML line holding ``marker``; no traceback, no
    output folder."""
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    result = runner.invoke(app, ["tune", str(path), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert f"field '{field}" in result.output and message in result.output, result.output
    line = next(i + 1 for i, ln in enumerate(text.splitlines()) if marker in ln)
    assert f"bad.yaml:{line}: field '{field}" in result.output, result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_the_shipped_tune_configs_load(tmp_path):
    from smcsq.files.config.tune import load_tune

    msd = load_tune(ROOT / "configs" / "tune" / "msd_cart3.yaml")
    assert msd.realisations == 20 and msd.sampler == "tpe" and msd.controllers == ("squaring",)
    assert msd.base_params() == {"design.gamma": 20.0, "design.Q.weight": 1e9,
                                 "design.R.0": 10.0, "design.R.1": 10.0}
    assert msd.constraints[0].bound is None  # the thesis design's own effort
    air = load_tune(ROOT / "configs" / "tune" / "aircraft_flight_path.yaml")
    assert air.sampler == "nsga2" and len(air.objectives) == 2
    assert air.base_spec.gust is not None and len(air.base_spec.uncertainty.labels) == 7
    result = runner.invoke(app, ["schema", "--tune"])
    assert result.exit_code == 0 and '"space"' in result.output


def test_within_limits_constrains_each_limited_input(tmp_path):
    from smcsq.files.config.tune import load_tune

    text = TUNE.format(name="limits", base=BASE + "  actuators: {u2: {limits: [-8.0, 6.0]}}\n",
                       trials=3, sampler="tpe", more="")
    text = text.replace("constraints:\n", "constraints:\n  - {controller: squaring, "
                        "within_limits: true}\n")
    path = tmp_path / "limits.yaml"
    path.write_text(text)
    tune = load_tune(path)
    peak = [t for t in tune.constraints if t.metric == "peak_input"]
    assert [(t.variable, t.bound, t.aggregate, t.bound_kind) for t in peak] == [
        ("u2", 6.0, "worst", "max")]  # the nearer limit: |command| <= 6 keeps it in [-8, 6]
    # Without limits the constraint means nothing: exit 2 at its line.
    _rejected(tmp_path, text.replace("  actuators: {u2: {limits: [-8.0, 6.0]}}\n", ""),
              "constraints[0].within_limits", "no input of the base scenario has position "
              "limits", "within_limits: true")


@pytest.mark.parametrize("kind, factor, feasible", [
    ("max", 1.0, True), ("max", 1 + 4e-16, True), ("max", 1 + 1e-6, False),
    ("max", 1 - 1e-6, True), ("min", 1 - 4e-16, True), ("min", 1 - 1e-6, False),
    ("min", 1 + 1e-6, True)])
def test_a_constraint_met_within_rounding_is_feasible(kind, factor, feasible):
    # A "max: base" bound is the base design's own metric: evaluated again, it may round
    # a few ulps either side of itself; that is on the bound, not beyond it.
    from types import SimpleNamespace

    from smcsq.studies.tune import score

    con = SimpleNamespace(label="c", bound_kind=kind)
    tune_ = SimpleNamespace(objectives=(), constraints=(con,), controllers=("squaring",))
    ev = SimpleNamespace(aggregate=lambda t: 0.37 * factor, fraction_diverged=lambda c: 0.0)
    assert score(tune_, ev, [0.37])["feasible"] == feasible
