"""Sweeps: expansion, validation before running, resume, executors, tables."""

from __future__ import annotations

import math
import os
import textwrap

import pandas as pd
import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.files.config.sweep import load_sweep
from smcsq.studies import sweeps

from .conftest import CONFIGS, small_yaml

runner = CliRunner()

BASE = small_yaml(cart=3, t_final=1.0, name=None, controllers=("pseudo_inverse", "squaring"),
                  velocity_reference=False)


def write_sweep(tmp_path, body, name="sw.yaml"):
    (tmp_path / "base.yaml").write_text(BASE)
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


GRID = """\
name: grid
base: base.yaml
axes:
  - {path: design.gamma, values: [5, 20]}
  - {path: design.Q.weight, label: w, range: {start: 1.0e3, stop: 1.0e9, num: 3, log: true}}
tables: {rows: w}
"""


def test_grid_points_and_names(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, GRID))
    assert len(sweep.points) == 6
    assert sweep.axis_names == ("gamma", "w")
    assert [p.name for p in sweep.points[:3]] == ["gamma-5__w-1000", "gamma-5__w-1e6",
                                                  "gamma-5__w-1e9"]
    assert sweep.points[4].values == {"gamma": 20, "w": 1e6}
    assert sweep.points[4].data["design"]["Q"] == {"track": "cart3_pos", "weight": 1e6}
    assert len({p.id for p in sweep.points}) == 6


def test_zip_points(tmp_path):
    body = """\
    base: base.yaml
    mode: zip
    axes:
      - {path: design.Q.track, label: tracked, values: [cart1_pos, cart2_pos]}
      - {path: design.R.1, values: [1.0, 100.0]}
    """
    sweep = load_sweep(write_sweep(tmp_path, body))
    assert [p.name for p in sweep.points] == ["tracked-cart1_pos__R_1-1",
                                              "tracked-cart2_pos__R_1-100"]
    assert sweep.points[1].data["design"]["R"] == [10.0, 100.0]


def test_ids_ignore_names_but_not_values(tmp_path):
    a = load_sweep(write_sweep(tmp_path, GRID))
    b = load_sweep(write_sweep(tmp_path, GRID.replace("name: grid", "name: other")
                               .replace("label: w", "label: weight")
                               .replace("rows: w", "rows: weight"), "b.yaml"))
    assert [p.id for p in a.points] == [p.id for p in b.points]
    c = load_sweep(write_sweep(tmp_path, GRID.replace("[5, 20]", "[5, 21]"), "c.yaml"))
    assert a.points[0].id == c.points[0].id and a.points[3].id != c.points[3].id


@pytest.mark.parametrize("old, new, text, line", [
    ("path: design.gamma", "path: design.gama", "unknown key 'gama'", 4),
    ("path: design.Q.weight", "path: design.Q.track", "design.Q.track: Input should be a "
     "valid string", 5),
    ("values: [5, 20]", "values: [5, 20]}\n  - {path: references.cart9_pos.type, values: [sine]",
     "unknown state 'cart9_pos'", 5),
    ("path: design.Q.weight", "path: design.R.5", "out of range", 5),
    ("tables: {rows: w}", "tables: {rows: w}\nmode: diagonal", "'grid' or 'zip'", 7),
])
def test_bad_axes_exit_2_before_running(tmp_path, old, new, text, line):
    assert old in GRID
    path = write_sweep(tmp_path, GRID.replace(old, new))
    out = tmp_path / "out"
    result = runner.invoke(app, ["sweep", str(path), "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 2, result.output
    assert text in result.output and f"sw.yaml:{line}:" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def run(path, out, **kwargs):
    import io

    return sweeps.run_sweep(load_sweep(path), out, progress=io.StringIO(), **kwargs)


def test_interrupted_sweep_resumes_without_redoing_points(tmp_path, monkeypatch):
    path = write_sweep(tmp_path, GRID)
    reference = run(path, tmp_path / "ref", executor="serial")
    assert reference.ran == 6 and not reference.failed
    real = sweeps.run_point
    calls = []

    def dies_on_the_fourth(task):
        calls.append(task.name)
        if len(calls) == 4:
            raise KeyboardInterrupt  # the user (or the machine) kills the sweep
        return real(task)

    monkeypatch.setattr(sweeps, "run_point", dies_on_the_fourth)
    with pytest.raises(KeyboardInterrupt):
        run(path, tmp_path / "out", executor="serial")
    finished = calls[:3]
    calls.clear()
    monkeypatch.setattr(sweeps, "run_point", lambda task: (calls.append(task.name),
                                                           real(task))[1])
    resumed = run(path, tmp_path / "out", executor="serial", resume=True)
    assert resumed.skipped == 3 and resumed.ran == 3
    assert not set(calls) & set(finished)
    ref_csv = (tmp_path / "ref" / "grid" / "sweep.csv").read_bytes()
    assert (tmp_path / "out" / "grid" / "sweep.csv").read_bytes() == ref_csv
    for table in ("control_effort", "rms_error", "tracking_accuracy", "diverged"):
        assert ((tmp_path / "out" / "grid" / "tables" / f"{table}.csv").read_bytes()
                == (tmp_path / "ref" / "grid" / "tables" / f"{table}.csv").read_bytes())
    # A resume with nothing left to do runs nothing.
    calls.clear()
    again = run(path, tmp_path / "out", executor="serial", resume=True)
    assert again.ran == 0 and calls == []


def test_changed_point_is_rerun_on_resume(tmp_path):
    path = write_sweep(tmp_path, GRID)
    run(path, tmp_path / "out", executor="serial")
    changed = write_sweep(tmp_path, GRID.replace("[5, 20]", "[5, 21]"), "sw.yaml")
    outcome = run(changed, tmp_path / "out", executor="serial", resume=True)
    assert outcome.skipped == 3 and outcome.ran == 3


def test_a_failing_point_is_recorded_and_the_rest_finish(tmp_path, monkeypatch):
    import smcsq.studies.runs

    real = smcsq.studies.runs.simulate_scenario

    def broken(spec, prepared=None):
        if spec.name == "gamma-20__w-1e6":
            raise RuntimeError("solver exploded")
        return real(spec, prepared)

    monkeypatch.setattr(smcsq.studies.runs, "simulate_scenario", broken)
    path = write_sweep(tmp_path, GRID)
    result = runner.invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                 "--jobs", "1"])
    assert result.exit_code == 1
    failures = pd.read_csv(tmp_path / "o" / "grid" / "failures.csv")
    assert failures["point"].tolist() == ["gamma-20__w-1e6"]
    assert "solver exploded" in failures["error"].iloc[0]
    table = pd.read_csv(tmp_path / "o" / "grid" / "sweep.csv")
    assert table["point"].nunique() == 5


def test_local_pool_matches_serial(tmp_path):
    path = write_sweep(tmp_path, GRID)
    run(path, tmp_path / "serial", executor="serial")
    run(path, tmp_path / "pool", executor="local", jobs=2, batch=2)
    assert ((tmp_path / "pool" / "grid" / "sweep.csv").read_bytes()
            == (tmp_path / "serial" / "grid" / "sweep.csv").read_bytes())


def test_dask_executor_matches_local(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path = write_sweep(tmp_path, GRID)
    run(path, tmp_path / "local", executor="local", jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=":0") as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        outcome = run(path, tmp_path / "dask", executor="dask",
                      scheduler=cluster.scheduler_address, batch=2)
    assert outcome.ran == 6 and not outcome.failed
    assert ((tmp_path / "dask" / "grid" / "sweep.csv").read_bytes()
            == (tmp_path / "local" / "grid" / "sweep.csv").read_bytes())


def test_dask_without_scheduler_is_a_usage_error(tmp_path):
    path = write_sweep(tmp_path, GRID)
    result = runner.invoke(app, ["sweep", str(path), "--executor", "dask"])
    assert result.exit_code == 2 and "--scheduler" in result.output


def test_msd_tracked_state_tables(tmp_path):
    result = runner.invoke(app, ["sweep", str(CONFIGS / "sweeps" / "msd_tracked_state.yaml"),
                                 "--out", str(tmp_path), "--jobs", "2"])
    assert result.exit_code == 0, result.output
    tables = tmp_path / "msd_tracked_state" / "tables"
    effort = pd.read_csv(tables / "control_effort.csv", index_col="tracked")
    assert list(effort.index) == ["cart1_pos", "cart2_pos", "cart3_pos", "cart4_pos"]
    assert list(effort.columns) == ["pseudo_inverse", "squaring", "squaring_exact"]
    # The thesis's own observation: the pseudo-inverse effort does not change.
    assert effort["pseudo_inverse"].nunique() == 1
    assert effort["squaring"].nunique() > 1
    diverged = pd.read_csv(tables / "diverged.csv", index_col="tracked")
    assert diverged["squaring_exact"].tolist() == [1.0, 0.0, 0.0, 1.0]
    # Diverged runs are not tabulated as if they had finished.
    assert effort["squaring_exact"].isna().tolist() == [True, False, False, True]
    rms = pd.read_csv(tables / "rms_error.csv", index_col="tracked")
    assert (rms["squaring"] * 10 <= rms["pseudo_inverse"]).all()


def test_heatmap_for_a_2d_grid(tmp_path):
    path = write_sweep(tmp_path, GRID)
    run(path, tmp_path / "o", executor="serial")
    png = tmp_path / "o" / "grid" / "heatmap_rms_error.png"
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 5000


@pytest.mark.parametrize("extra, field, text", [
    ("tables: {rows: nope}", "tables.rows", "names no axis"),
    ("heatmap_metric: nope", "heatmap_metric", "unknown metric"),
])
def test_sweep_outputs_must_name_axes_and_metrics(tmp_path, extra, field, text):
    body = GRID.replace("tables: {rows: w}", extra)
    result = runner.invoke(app, ["sweep", str(write_sweep(tmp_path, body)), "--out",
                                 str(tmp_path / "o")])
    assert result.exit_code == 2 and f"field '{field}'" in result.output and text in result.output


def test_design_failure_of_every_point_stops_a_sweep_before_it_runs(tmp_path):
    body = """\
    base: base.yaml
    axes:
      - {path: controllers.1, values: [squaring_exact]}
      - {path: design.R, values: [1.0e-300]}
    """
    result = runner.invoke(app, ["sweep", str(write_sweep(tmp_path, body)), "--out",
                                 str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert not (tmp_path / "o").exists()


# --- Point IDs ---------------------------------------------------------------------------

ID_BASE = {
    "name": "base", "description": "a point",
    "plant": {"model": "mass_spring_damper"},
    "controllers": ["pseudo_inverse", "squaring"],
    "design": {"Q": {"track": "cart3_pos", "weight": 1.0e9}, "R": [10.0, 10.0], "gamma": 20.0},
    "references": {"cart3_pos": {"type": "sine", "amplitude": 1.0}},
    "simulation": {"t_final": 1.0, "dt": 0.01},
    "seed": 1,
}


def _id_of(data, tmp_path):
    from smcsq.files.config import Source, scenario_from_data
    from smcsq.files.config.sweep import point_id

    loaded = scenario_from_data(Source(data=data, file=str(tmp_path / "p.yaml")),
                                base_dir=tmp_path)
    return point_id(loaded.identity())


# Every field whose change changes the results (one per part of the scenario).
RESULT_CHANGES = [
    ("seed", 2),
    ("design.gamma", 21.0),
    ("design.Q.weight", 1.0e8),
    ("design.Q.track", "cart2_pos"),
    ("design.R.1", 11.0),
    ("references.cart3_pos.amplitude", 1.5),
    ("references.cart3_pos.type", "cosine"),
    ("plant.stiffness", 35.0),
    ("plant.actuated_carts", [1, 3]),
    ("controllers", ["pseudo_inverse"]),
    ("simulation.t_final", 2.0),
    ("simulation.dt", 0.005),
    ("initial_state", {"cart2_vel": 0.1}),
    ("actuators", {"u1": {"effectiveness": 0.5}}),
    ("metrics.tracking_guard", 0.2),
    ("disturbances", [{"name": "d", "target": "input", "channel": "u1", "type": "sine",
                       "amplitude": 1.0, "frequency": 2.0}]),
]


def _changed(path, value):
    import copy

    from smcsq.files.config.sweep import set_path

    data = copy.deepcopy(ID_BASE)
    set_path(data, path, value)
    return data


@pytest.mark.parametrize("path, value", RESULT_CHANGES, ids=[c[0] for c in RESULT_CHANGES])
def test_point_id_changes_with_every_field_that_changes_results(tmp_path, path, value):
    """Guards against a point-ID hash that ignores a field (the seed, say): --resume would
    then skip a point whose results are stale."""
    assert _id_of(_changed(path, value), tmp_path) != _id_of(ID_BASE, tmp_path)


def test_point_ids_are_distinct_across_all_changes(tmp_path):
    ids = [_id_of(_changed(p, v), tmp_path) for p, v in RESULT_CHANGES]
    assert len(set(ids)) == len(ids)
    assert all(len(i) == 16 and int(i, 16) >= 0 for i in ids)


def test_point_id_ignores_names_description_and_spelled_out_defaults(tmp_path):
    base = _id_of(ID_BASE, tmp_path)
    assert _id_of(_changed("name", "renamed"), tmp_path) == base
    assert _id_of(_changed("description", "another text"), tmp_path) == base
    # The same experiment written with a default spelled out is the same point.
    assert _id_of(_changed("simulation.max_step", None), tmp_path) == base
    assert _id_of(_changed("references.cart3_pos.frequency", 1.0), tmp_path) == base


def test_point_id_is_a_hash_of_the_identity_and_the_version(monkeypatch):
    import hashlib
    import json

    import smcsq
    from smcsq.base import version
    from smcsq.files.config.sweep import point_id

    identity = {"name": "x", "description": "d", "seed": 3, "design": {"gamma": 2.5}}
    # Independent restatement: sha256 of the sorted compact JSON without the names,
    # with the version added, first 16 hex digits.
    content = {"seed": 3, "design": {"gamma": 2.5}, "smcsq_version": smcsq.__version__}
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    assert point_id(identity) == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert identity == {"name": "x", "description": "d", "seed": 3,
                        "design": {"gamma": 2.5}}  # not modified
    # Unbounded limits are part of a scenario: infinities hash (as JSON's Infinity).
    unbounded = {"seed": 3, "actuators": {"u1": {"rate_limit": math.inf}}}
    text = ('{"actuators":{"u1":{"rate_limit":Infinity}},"seed":3,"smcsq_version":'
            f'"{smcsq.__version__}"}}')
    assert point_id(unbounded) == hashlib.sha256(text.encode()).hexdigest()[:16]
    before = point_id(identity)
    monkeypatch.setattr(version, "__version__", "99.0")
    assert point_id(identity) != before


# Folder names of sweep points, typed by hand: floats as integers while exact and below
# 1e6, else 6 significant digits with a bare exponent ("1e6", "2.5e-7").
FORMATTED = [
    (True, "true"), (False, "false"), (5.0, "5"), (-3.0, "-3"), (0.0, "0"),
    (999999.0, "999999"), (1e6, "1e6"), (-1e6, "-1e6"), (1e9, "1e9"), (2.5e10, "2.5e10"),
    (1e100, "1e100"), (1234567.0, "1.23457e6"), (0.1, "0.1"), (1e-5, "1e-5"),
    (1.5e-7, "1.5e-7"), (-2.5e-5, "-2.5e-5"), (1.23e-12, "1.23e-12"), (7, "7"),
    (10**7, "10000000"), ("cart1_pos", "cart1_pos"),
]


@pytest.mark.parametrize("value, text", FORMATTED, ids=[t for _, t in FORMATTED])
def test_point_name_formats_each_value(value, text):
    from smcsq.files.config.sweep import point_name

    assert point_name({"k": value}) == f"k-{text}"


def test_point_name_joins_axes_sanitises_and_hashes_long_names():
    import hashlib
    import json

    from smcsq.files.config.sweep import point_name

    assert point_name({"gamma": 20.0, "w": 1e9}) == "gamma-20__w-1e9"
    assert point_name({"p": "a/b c+d.e", "q": "x:y"}) == "p-a_b_c+d.e__q-x_y"
    # Up to 100 characters the name is kept; beyond, 88 of them and a hash of the
    # values (keys sorted, so the hash does not depend on the axes' order).
    assert point_name({"k": "a" * 98}) == "k-" + "a" * 98
    digest = hashlib.sha256(json.dumps({"k": "a" * 99}).encode()).hexdigest()
    assert point_name({"k": "a" * 99}) == "k-" + "a" * 86 + "__" + digest[:10]
    values = {"z": "a" * 60, "b": "c" * 40}
    digest = hashlib.sha256(json.dumps({"b": "c" * 40, "z": "a" * 60}).encode()).hexdigest()
    name = point_name(values)
    assert name == ("z-" + "a" * 60 + "__b-" + "c" * 40)[:88] + "__" + digest[:10]
    assert len(name) == 100


# --- Speed work of issue 11: what it must not change ---------------------------------

GAMMAS = """\
name: gammas
base: base.yaml
axes:
  - {path: design.Q.weight, label: w, values: [1.0e6, 1.0e9]}
  - {path: design.gamma, values: [5, 20, 40]}
"""


def _fresh_memo(monkeypatch):
    from smcsq.base import sharing

    memo = sharing.Memo()
    monkeypatch.setattr(sharing, "SWEEPS", memo)
    return memo


def test_a_point_alone_equals_the_point_after_others(tmp_path, monkeypatch):
    """Points share the LQR solution of their (A, B, Q, R): each point's files must be
    what running it alone, without any memo, gives -- byte for byte."""
    memo = _fresh_memo(monkeypatch)
    path = write_sweep(tmp_path, GAMMAS)
    sweep = load_sweep(path)
    assert memo.count("lqr") == 2  # two (Q, R) for six points
    assert memo.count("checked") == 2
    assert memo.count("scenario") == 6  # what the serial executor (or a fork) takes
    run(path, tmp_path / "o", executor="serial", batch=6)  # (validates it again)
    assert memo.count("scenario") == 6
    for p in sweep.points:
        task = sweeps.PointTask(index=p.index, name=p.name, id=p.id, data=p.data,
                                base_dir=str(sweep.base_dir), source=sweep.source.file,
                                values=p.values, plots=False, timeseries=False,
                                provenance={"fixed": True})
        alone = sweeps.run_point(task)  # outside sharing.shared: from scratch
        assert alone.error is None
        folder = tmp_path / "o" / "gammas" / "points" / p.name
        assert alone.files["metrics.csv"] == (folder / "metrics.csv").read_bytes()


def test_a_worker_takes_the_validated_point_only_for_that_exact_point(tmp_path, monkeypatch):
    import smcsq.files.config
    from smcsq.files.config.sweep import scenario_key

    memo = _fresh_memo(monkeypatch)
    sweep = load_sweep(write_sweep(tmp_path, GAMMAS))
    p = sweep.points[0]
    validations = []
    real = smcsq.files.config.scenario_from_data
    monkeypatch.setattr(smcsq.files.config, "scenario_from_data",
                        lambda *a, **k: (validations.append(1), real(*a, **k))[1])

    def task(data):
        return sweeps.PointTask(index=p.index, name=p.name, id=p.id, data=data,
                                base_dir=str(sweep.base_dir), source=sweep.source.file,
                                values=p.values, plots=False, timeseries=False,
                                provenance={"fixed": True})

    kept = sweeps.run_batch([task(p.data)])[0]
    assert kept.error is None and validations == []  # taken from the sweep's validation
    changed = {**p.data, "design": {**p.data["design"], "gamma": 5.000000000000001}}
    assert memo.get("scenario", scenario_key(changed, sweep.base_dir, sweep.source.file,
                                             p.name)) is None
    other = sweeps.run_batch([task(changed)])[0]
    assert other.error is None and validations == [1]  # another point: validated afresh
    assert other.files["metrics.csv"] != kept.files["metrics.csv"]
    # The next sweep loaded drops the previous one's points.
    load_sweep(write_sweep(tmp_path, GAMMAS.replace("[5, 20, 40]", "[6]"), "other.yaml"))
    assert memo.count("scenario") == 2


def test_the_memo_is_used_inside_sharing_shared_only(monkeypatch):
    import numpy as np
    import scipy.linalg

    from smcsq.base import sharing
    from smcsq.base.spec import Design
    from smcsq.control import laws as controllers
    from smcsq.models.plants import mass_spring_damper

    plant = mass_spring_damper()
    d = Design(Q=np.diag([1.0, 0, 1e9, 0, 0, 0, 0, 0]), R=10.0 * np.eye(2), gamma=5.0)
    memo = sharing.Memo()
    with sharing.shared(memo):
        K = controllers.lqr_gain(plant, d)
    assert memo.count("lqr") == 1

    def fails(*args):
        raise np.linalg.LinAlgError("no convergence")

    monkeypatch.setattr(scipy.linalg, "solve_continuous_are", fails)
    with sharing.shared(memo):  # remembered: the solver is not called
        np.testing.assert_array_equal(controllers.lqr_gain(plant, d), K)
    with pytest.raises(controllers.InputError, match="no convergence"):
        controllers.lqr_gain(plant, d)  # outside: solved afresh (and here it fails)


def test_lqr_memo_returns_the_riccati_solution_of_those_exact_matrices():
    import numpy as np
    from scipy.linalg import solve_continuous_are

    from smcsq.base import sharing
    from smcsq.base.spec import Design
    from smcsq.control import laws as controllers
    from smcsq.models.plants import mass_spring_damper

    plant = mass_spring_damper()
    Q = np.diag([1.0, 0, 1e9, 0, 0, 0, 0, 0])
    R = 10.0 * np.eye(2)
    with sharing.shared(sharing.Memo()):
        first = controllers.lqr_gain(plant, Design(Q=Q, R=R, gamma=5.0))
        again = controllers.lqr_gain(plant, Design(Q=Q, R=R, gamma=40.0))  # remembered
        X = solve_continuous_are(plant.A, plant.B, Q, R)  # independent: scipy directly
        np.testing.assert_array_equal(first, np.linalg.solve(R, plant.B.T @ X))
        np.testing.assert_array_equal(again, first)
        again[0, 0] = 123.0  # a caller's copy: the memo is not changed through it
        np.testing.assert_array_equal(
            controllers.lqr_gain(plant, Design(Q=Q, R=R, gamma=5.0)), first)
        # A Q that differs in the last bit is another problem, solved afresh.
        Q2 = Q.copy()
        Q2[2, 2] = np.nextafter(1e9, 2e9)
        X2 = solve_continuous_are(plant.A, plant.B, Q2, R)
        np.testing.assert_array_equal(
            controllers.lqr_gain(plant, Design(Q=Q2, R=R, gamma=5.0)),
            np.linalg.solve(R, plant.B.T @ X2))


def test_design_checks_remembered_for_q_and_r_still_check_gamma():
    import numpy as np

    from smcsq.base import sharing
    from smcsq.base.errors import InputError
    from smcsq.base.spec import Design
    from smcsq.control import laws as controllers
    from smcsq.models.plants import Plant

    # Eigenvalues -3 and -1: gamma = 3 makes A + gamma I singular, gamma = 2 does not.
    plant = Plant("diag", np.diag([-3.0, -1.0]), np.array([[1.0], [1.0]]), ("a", "b"),
                  ("", ""), ("u",), ("",))
    Q, R = np.eye(2), np.eye(1)
    memo = sharing.Memo()
    with sharing.shared(memo):
        controllers.check_design(plant, Design(Q=Q, R=R, gamma=2.0))
        assert memo.count("checked") == 1  # remembered for (A, B, Q, R)
        for gamma, text in ((3.0, "A \\+ gamma I is singular"),
                            (-1.0, "gamma must be > 0"), (0.0, "gamma must be > 0")):
            with pytest.raises(InputError, match=text):
                controllers.check_design(plant, Design(Q=Q, R=R, gamma=gamma))
        # A failing design is not remembered: it fails again, with the same message.
        for _ in range(2):
            with pytest.raises(InputError, match="positive semi-definite"):
                controllers.check_design(plant, Design(Q=-Q, R=R, gamma=2.0))
        assert memo.count("checked") == 1
    # Without the memo, the same verdict.
    with pytest.raises(InputError, match="A \\+ gamma I is singular"):
        controllers.check_design(plant, Design(Q=Q, R=R, gamma=3.0))


def test_reference_warnings_remembered_for_the_exact_references(tmp_path):
    import dataclasses

    from smcsq.base import sharing
    from smcsq.base.spec import Signal
    from smcsq.files.config import load_scenario
    from smcsq.simulation.checks import reference_warnings

    (tmp_path / "s.yaml").write_text(BASE)
    spec = load_scenario(tmp_path / "s.yaml").spec
    alone = reference_warnings(spec)
    # sin t on cart 3's position without its velocity: not a trajectory of the plant.
    assert len(alone) == 1 and "not a trajectory this plant can follow" in alone[0]
    memo = sharing.Memo()
    with sharing.shared(memo):
        assert reference_warnings(spec) == alone
        assert reference_warnings(spec) == alone and memo.count("reference_warnings") == 1
        # Other references: computed afresh (none at all: no warning).
        zero = dataclasses.replace(spec, references=tuple(Signal() for _ in spec.references))
        assert reference_warnings(zero) == [] == reference_warnings(zero)
        assert memo.count("reference_warnings") == 2
        # A reference that differs in the last bit of its frequency is another input.
        i = next(k for k, r in enumerate(spec.references) if r.kind == "sine")
        refs = list(spec.references)
        refs[i] = dataclasses.replace(refs[i], frequency=1.0 + 2 ** -52)
        assert reference_warnings(dataclasses.replace(spec, references=tuple(refs)))
        assert memo.count("reference_warnings") == 3


def test_exact_keys_tell_every_bit_apart():
    import numpy as np

    from smcsq.base.sharing import exact_key

    a = np.eye(2)
    assert exact_key(a, 1.0) == exact_key(a.copy(), 1.0)
    assert exact_key(a, 0.0) != exact_key(a, -0.0)
    assert exact_key(a, 1.0) != exact_key(a, np.nextafter(1.0, 2.0))
    assert exact_key(a) != exact_key(a.astype(np.float32))  # dtype
    assert exact_key(np.zeros(4)) != exact_key(np.zeros((2, 2)))  # shape
    assert exact_key(np.arange(2.0), np.arange(1.0)) != exact_key(np.arange(1.0),
                                                                   np.arange(2.0))


def test_metric_rows_are_copied_as_the_csv_module_reads_them():
    import csv
    import io

    from smcsq.files.results import METRIC_COLUMNS, fmt

    rows = [("s", "squaring", "cart3_pos", "rms_error", 0.1 + 0.2, "m"),
            ("s", "squaring", "total", "diverged", 1, ""),
            ("s", "squaring", "total", "control_effort", float("nan"), "N^2 s")]
    text = "".join(",".join(fmt(v) for v in r) + "\n" for r in [METRIC_COLUMNS, *rows])
    got = list(sweeps._metric_lines(text))
    assert [line for line, _ in got] == [",".join(fmt(v) for v in r) for r in rows]
    assert [row for _, row in got] == [next(csv.reader([line])) for line, _ in got]
    # A cell with a comma or a quote (quoted in the file) goes through the csv module.
    quoted = text + 's,"a, ""b""",total,chattering,0.5,\n'
    line, row = list(sweeps._metric_lines(quoted))[-1]
    assert row == ["s", 'a, "b"', "total", "chattering", "0.5", ""]
    assert line == 's,"a, ""b""",total,chattering,0.5,'
    assert next(csv.reader(io.StringIO(line))) == row
    # A row of a point written before metrics.csv had units gets an empty unit.
    old = "scenario,controller,variable,metric,value\ns,lqr,total,diverged,0\n"
    assert list(sweeps._metric_lines(old)) == [("s,lqr,total,diverged,0,",
                                                ["s", "lqr", "total", "diverged", "0", ""])]


def test_point_directories_appear_whole_and_leftovers_of_dead_writers_go(tmp_path):
    import os
    import subprocess
    import sys

    points = tmp_path / "points"
    points.mkdir()
    sweeps._install_point(points, "a", {"metrics.csv": b"1", "manifest.json": b"{}"})
    assert sorted(p.name for p in points.iterdir()) == ["a"]
    assert (points / "a" / "metrics.csv").read_bytes() == b"1"
    # An existing point directory (a rerun point) is replaced whole.
    (points / "a" / "stale.png").write_bytes(b"old")
    sweeps._install_point(points, "a", {"metrics.csv": b"2"})
    assert sorted(p.name for p in (points / "a").iterdir()) == ["metrics.csv"]
    assert (points / "a" / "metrics.csv").read_bytes() == b"2"
    assert sorted(p.name for p in points.iterdir()) == ["a"]
    # Leftovers: of a dead writer (removed), of a live one (kept), an old copy (removed).
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    for name in (f".b.tmp-{dead}-0a1b2c3d", f".c.tmp-{os.getpid()}-0a1b2c3d",
                 ".a.old-123-0a1b2c3d-0", "d"):
        (points / name).mkdir()
    sweeps._clean_leftovers(points)
    assert sorted(p.name for p in points.iterdir()) == [f".c.tmp-{os.getpid()}-0a1b2c3d",
                                                        "a", "d"]


def test_default_batches_shrink_towards_the_end_and_keep_the_order():
    tasks = list(range(1000))
    guided = sweeps._batches(tasks, 16, workers=2)
    assert [t for b in guided for t in b] == tasks
    sizes = [len(b) for b in guided]
    assert max(sizes) == 16 and sizes[-8:] == [1] * 8
    assert sizes == sorted(sizes, reverse=True)
    # Each batch is a quarter of what is left per worker (rounded down; 16 at most, 1
    # at least).
    done = 0
    for n in sizes:
        assert n == max(1, min(16, (1000 - done) // 8))
        done += n
    fixed = sweeps._batches(list(range(10)), 3)  # --batch 3: as given
    assert [len(b) for b in fixed] == [3, 3, 3, 1]


def test_a_committed_sweep_folder_is_replaced_by_make_sweep(tmp_path):
    # A fresh clone holds only results/sweeps/<name>/sweep.csv and tables/ (no
    # sweep.json, no points/): `make sweep` must rerun into it, not refuse it, and
    # reproduce the committed tables; anything else in such a folder is still refused.
    import shutil

    from tools import golden

    from .conftest import ROOT

    committed = ROOT / "results" / "sweeps" / "msd_tracked_state"

    def copy_committed(dest):  # what a fresh clone holds (not a local run's points/)
        for path in golden.golden_sweep_files(committed):
            (dest / path.relative_to(committed)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest / path.relative_to(committed))

    out = tmp_path / "results"
    copy_committed(out / "msd_tracked_state")
    result = runner.invoke(app, ["sweep", str(CONFIGS / "sweeps" / "msd_tracked_state.yaml"),
                                 "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    for table in sorted((committed / "tables").iterdir()):
        got = pd.read_csv(out / "msd_tracked_state" / "tables" / table.name)
        pd.testing.assert_frame_equal(got, pd.read_csv(table), rtol=1e-9)
    other = tmp_path / "other"
    copy_committed(other / "msd_tracked_state")
    (other / "msd_tracked_state" / "notes.txt").write_text("mine")
    result = runner.invoke(app, ["sweep", str(CONFIGS / "sweeps" / "msd_tracked_state.yaml"),
                                 "--out", str(other), "--jobs", "1"])
    assert result.exit_code == 2 and "does not hold a sweep" in result.output
    assert (other / "msd_tracked_state" / "notes.txt").read_text() == "mine"


def test_a_local_worker_installs_its_point_itself(tmp_path):
    # The local and serial executors' workers write the point directory (the same
    # bytes the parent would write from a Dask worker's files): nothing comes back.
    sweep = load_sweep(write_sweep(tmp_path, GAMMAS))
    p = sweep.points[0]

    def task(points_dir):
        return sweeps.PointTask(index=p.index, name=p.name, id=p.id, data=p.data,
                                base_dir=str(sweep.base_dir), source=sweep.source.file,
                                values=p.values, plots=False, timeseries=False,
                                provenance={"fixed": True}, points_dir=points_dir)

    returned = sweeps.run_point(task(None))
    points = tmp_path / "points"
    points.mkdir()
    installed = sweeps.run_point(task(str(points)))
    assert returned.error is None and installed.error is None
    assert not returned.installed and installed.installed and installed.files == {}
    folder = points / p.name
    assert {f.name: f.read_bytes() for f in folder.iterdir()} == returned.files
    assert sorted(x.name for x in points.iterdir()) == [p.name]  # no hidden leftovers


MIXED = """\
name: mixed
base: base.yaml
axes:
  - {path: design.R, label: R, values: [10.0, 1.0e-300, 1.0]}
  - {path: design.gamma, values: [5, 20, 40]}
"""


def test_points_validated_in_forked_processes_equal_those_validated_here(tmp_path,
                                                                       monkeypatch):
    # A large sweep's points are validated in forked processes, chunk by chunk; the
    # points (names, IDs, data, errors), the validated scenarios kept for the workers
    # and a problem every point has must be those of validating here.
    from smcsq.base import sharing
    from smcsq.base.errors import InputError
    from smcsq.files.config import sweep as sweep_config

    path = write_sweep(tmp_path, MIXED)
    monkeypatch.setattr(sweep_config, "PARALLEL_VALIDATION_FROM", 10 ** 9)
    here = load_sweep(path)
    kept_here = dict(sharing.SWEEPS.kinds["scenario"])
    pids = tmp_path / "pids"
    real = sweep_config._validate_point

    def validate(*args):
        with open(pids, "a") as fh:
            fh.write(f"{os.getpid()}\n")
        return real(*args)

    monkeypatch.setattr(sweep_config, "_validate_point", validate)
    monkeypatch.setattr(sweep_config, "PARALLEL_VALIDATION_FROM", 2)
    monkeypatch.setattr(sweep_config, "_CHUNK_POINTS", 2)
    monkeypatch.setattr(sweep_config, "_validators", lambda: 2)
    there = load_sweep(path)
    who = pids.read_text().split()
    assert len(who) == 9 and str(os.getpid()) not in who  # all in forked validators
    assert there.points == here.points and len(there.invalid_points) == 3
    kept = sharing.SWEEPS.kinds["scenario"]
    assert kept.keys() == kept_here.keys() and len(kept) == 6
    for key, (loaded, (designs, warnings)) in kept.items():  # the same, bit for bit
        other, (other_designs, other_warnings) = kept_here[key]
        assert loaded.identity() == other.identity() and warnings == other_warnings
        assert designs.keys() == other_designs.keys()
        for name, design in designs.items():
            for field in ("Kx", "Fd", "Fdd", "L", "W", "G", "inverted"):
                a, b = getattr(design, field), getattr(other_designs[name], field)
                assert (a is None and b is None) or (a.tobytes() == b.tobytes()), field
    # A problem every point has stops the sweep, as validated here.
    bad = write_sweep(tmp_path, MIXED.replace("[10.0, 1.0e-300, 1.0]", "[-1.0, -2.0]"),
                      name="bad.yaml")
    with pytest.raises(InputError) as forked_error:
        load_sweep(bad)
    monkeypatch.setattr(sweep_config, "PARALLEL_VALIDATION_FROM", 10 ** 9)
    with pytest.raises(InputError) as here_error:
        load_sweep(bad)
    assert str(forked_error.value) == str(here_error.value)
    assert "every point: design.R" in str(here_error.value)


def test_every_committed_sweep_folder_is_one_make_sweep_may_replace(tmp_path):
    # What git holds of each results/sweeps/<name>/ (a fresh clone's folder) must be
    # taken for a sweep's, or `make reproduce` refuses it on a fresh clone (it did, once
    # the realistic sweeps' map.csv was committed beside their tables).
    import shutil
    import subprocess

    from smcsq.cli.commands import _golden_sweep

    from .conftest import ROOT

    listed = subprocess.run(["git", "ls-files", "results/sweeps"], cwd=ROOT, text=True,
                            capture_output=True, check=True).stdout.split()
    if not listed:
        pytest.skip("not a git checkout")
    folders: dict[str, list[str]] = {}
    for path in listed:
        parts = path.split("/")
        if len(parts) > 3:
            folders.setdefault(parts[2], []).append(path)
    assert len(folders) >= 10
    for name, paths in folders.items():
        for path in paths:
            dest = tmp_path / path
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(ROOT / path, dest)
        assert _golden_sweep(tmp_path / "results" / "sweeps" / name), (name, paths)
