"""Sweeps: expansion, validation before running, resume, executors, tables."""

from __future__ import annotations

import textwrap

import pandas as pd
import pytest
from typer.testing import CliRunner

from smcsq import sweeps
from smcsq.cli import app
from smcsq.config.sweep import load_sweep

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
    import smcsq.runs

    real = smcsq.runs.simulate_scenario

    def broken(spec, prepared=None):
        if spec.name == "gamma-20__w-1e6":
            raise RuntimeError("solver exploded")
        return real(spec, prepared)

    monkeypatch.setattr(smcsq.runs, "simulate_scenario", broken)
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
    from smcsq.config import Source, scenario_from_data
    from smcsq.config.sweep import point_id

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

    from smcsq.config.sweep import set_path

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
    from smcsq.config.sweep import point_id

    identity = {"name": "x", "description": "d", "seed": 3, "design": {"gamma": 2.5}}
    # Independent restatement: sha256 of the sorted compact JSON without the names,
    # with the version added, first 16 hex digits.
    content = {"seed": 3, "design": {"gamma": 2.5}, "smcsq_version": smcsq.__version__}
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    assert point_id(identity) == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert identity == {"name": "x", "description": "d", "seed": 3,
                        "design": {"gamma": 2.5}}  # not modified
    before = point_id(identity)
    monkeypatch.setattr(smcsq, "__version__", "99.0")
    assert point_id(identity) != before
