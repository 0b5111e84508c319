"""smcsq compare through the CLI."""

from __future__ import annotations

import csv
import io
import json
import shutil

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

runner = CliRunner()

BASE = """\
name: {name}
plant: {{model: mass_spring_damper}}
controllers: [pseudo_inverse, squaring]
design:
  Q: {{track: {track}, weight: 1.0e9}}
  R: [10.0, 10.0]
  gamma: {gamma}
references:
  cart1_pos: {{type: sine}}
  cart1_vel: {{type: cosine}}
  cart3_pos: {{type: sine}}
  cart3_vel: {{type: cosine}}
simulation: {{t_final: 2.0, dt: 0.01}}
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    for name, track, gamma in (("a", "cart3_pos", 20.0), ("b", "cart1_pos", 10.0)):
        path = root / f"{name}.yaml"
        path.write_text(BASE.format(name=name, track=track, gamma=gamma))
        assert runner.invoke(app, ["run", str(path), "--out", str(root / "out"), "--no-plots",
                                   "--no-timeseries"]).exit_code == 0
    return root / "out"


def _metrics(folder):
    with open(folder / "metrics.csv", newline="") as fh:
        return {(r["controller"], r["variable"], r["metric"]): float(r["value"])
                for r in csv.DictReader(fh)}


def test_side_by_side_with_ratios_and_setting_differences(runs, tmp_path):
    a, b = _metrics(runs / "a"), _metrics(runs / "b")
    result = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b" / "metrics.csv"),
                                 "--baseline", "a", "--format", "csv", "-m", "rms_error",
                                 "-m", "control_effort", "--plot", str(tmp_path / "c.png")])
    assert result.exit_code == 0, result.output
    table = list(csv.DictReader(io.StringIO(result.stdout)))
    assert table, result.output
    keys = {(r["controller"], r["variable"], r["metric"]) for r in table}
    # State metrics: the tracked states of either run; inputs and total for the effort.
    assert ("squaring", "cart3_pos", "rms_error") in keys
    assert ("squaring", "cart1_pos", "rms_error") in keys
    assert ("squaring", "cart2_pos", "rms_error") not in keys
    assert ("squaring", "total", "control_effort") in keys
    for r in table:
        key = (r["controller"], r["variable"], r["metric"])
        assert float(r["a"]) == a[key] and float(r["b"]) == b[key]
        assert float(r["b / a"]) == pytest.approx(b[key] / a[key], rel=1e-15)
        assert r["unit"] == ("m" if r["metric"] == "rms_error" else "N")
    # Settings that changed, on stderr so stdout stays one CSV table.
    assert "design.Q.track" in result.stderr and "design.gamma" in result.stderr
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def test_markdown_and_console_table(runs):
    md = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"), "--format",
                             "markdown", "-m", "tracking_accuracy"])
    assert md.exit_code == 0
    assert md.stdout.startswith("| controller | variable | metric | unit | a | b |")
    assert "| design.gamma | 20.0 | 10.0 |" in md.stdout
    console = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b")])
    assert console.exit_code == 0 and "design.Q.track" in console.stdout


@pytest.mark.parametrize("args, text", [
    (["nope"], "does not exist"),
    (["."], "no metrics.csv"),
    (["a", "-m", "bogus"], "unknown metric"),
    (["a", "b", "--baseline", "zzz"], "unknown baseline"),
    (["a", "--format", "html"], "table, csv or markdown"),
])
def test_bad_input_exits_2(runs, monkeypatch, args, text):
    monkeypatch.chdir(runs)
    result = runner.invoke(app, ["compare", *args])
    assert result.exit_code == 2
    assert text in result.output


def _read(result):
    return list(csv.DictReader(io.StringIO(result.stdout)))


def test_baseline_positions_count_from_1(runs):
    by_position = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"),
                                      "--baseline", "1", "--format", "csv"])
    by_label = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"),
                                   "--baseline", "a", "--format", "csv"])
    assert by_position.exit_code == 0, by_position.output
    assert by_position.stdout == by_label.stdout and "b / a" in by_position.stdout
    second = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"),
                                 "--baseline", "2", "--format", "csv"])
    assert "a / b" in second.stdout
    for bad in ("0", "3"):
        result = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"),
                                     "--baseline", bad])
        assert result.exit_code == 2 and "position (1 to 2)" in result.output


def test_a_missing_manifest_is_named_and_every_state_shown(runs, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(runs / "b" / "metrics.csv", bare / "metrics.csv")
    result = runner.invoke(app, ["compare", str(runs / "a"), str(bare), "-m", "rms_error"])
    assert result.exit_code == 0, result.output
    assert f"no manifest: bare ({bare / 'manifest.json'})" in result.output.replace("\n", " ")
    # the unknown run may have tracked any state: all of them are shown
    for state in ("cart1_pos", "cart2_pos", "cart3_pos", "cart4_vel"):
        assert state in result.stdout
    assert "the resolved scenarios agree (or a manifest is missing)" not in result.output


def test_settings_not_set_and_null_are_the_same(runs, tmp_path):
    copies = []
    for name, resolved in (("p", {"design": {"gamma": 20.0}, "gust": None}),
                           ("q", {"design": {"gamma": 20.0}})):
        folder = tmp_path / name
        folder.mkdir()
        shutil.copy(runs / "a" / "metrics.csv", folder / "metrics.csv")
        (folder / "manifest.json").write_text(json.dumps({"resolved_scenario": resolved,
                                                          "tracked_states": ["cart3_pos"]}))
        copies.append(str(folder))
    result = runner.invoke(app, ["compare", *copies])
    assert result.exit_code == 0, result.output
    assert "gust" not in result.stdout and "null" not in result.stdout
    assert "settings: the resolved scenarios agree" in result.stdout


def test_three_runs_with_long_labels_stay_within_100_columns(runs, tmp_path):
    folders = []
    for k in range(3):
        folder = tmp_path / f"run_folder_name_nr_{k}"
        shutil.copytree(runs / "a", folder)
        folders.append(str(folder))
    result = runner.invoke(app, ["compare", *folders, "--baseline", "1"])
    assert result.exit_code == 0, result.output
    table = result.stdout.split("\n\n")[0].splitlines()
    assert max(len(line) for line in table) <= 100
    assert table[0].split()[:6] == ["controller", "variable", "metric", "unit", "run", "value"]
    # every run's value is still there, one row each
    assert sum("run_folder_name_nr_2" in line for line in table) > 3
    wide = runner.invoke(app, ["compare", *folders, "--format", "csv"])
    assert len(_read(wide)[0]) == 4 + 3  # CSV stays one column per run


def test_the_plot_is_linear_and_names_the_variable(runs, tmp_path, monkeypatch):
    from smcsq.plots import studies

    figs = []
    monkeypatch.setattr(studies, "save_figure", lambda fig, path, fmt: figs.append(fig))
    result = runner.invoke(app, ["compare", str(runs / "a"), str(runs / "b"), "-m",
                                 "rms_error", "--variable", "cart3_pos", "--plot",
                                 str(tmp_path / "c.png")])
    assert result.exit_code == 0, result.output
    (fig,) = figs
    (ax,) = [a for a in fig.axes if a.get_visible()]
    assert ax.get_yscale() == "linear"
    assert ax.get_ylabel() == "rms_error of cart3_pos [m]"
    assert "linear" in fig._suptitle.get_text()


# --- links: inside the folder given they are followed, leaving it they are refused -------

def _copy_run(src, dst):
    dst.mkdir(parents=True)
    for name in ("metrics.csv", "manifest.json"):
        shutil.copy(src / name, dst / name)
    return dst


def _refused(paths, *words):
    from smcsq.base.errors import InputError
    from smcsq.files.compare import load_runs

    with pytest.raises(InputError) as exc:
        load_runs(paths)
    text = str(exc.value)
    assert all(w in text for w in words), text


@pytest.mark.parametrize("name", ["metrics.csv", "manifest.json"])
def test_a_run_folders_file_linked_outside_it_is_refused(runs, tmp_path, name):
    from smcsq.files.compare import load_runs

    run = _copy_run(runs / "a", tmp_path / "run")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (run / name).rename(elsewhere / name)
    (run / name).symlink_to(elsewhere / name)
    _refused([run], name.split(".")[0] if name == "manifest.json" else "metrics", "outside")
    # linked to a file inside the run folder: followed
    (run / name).unlink()
    (run / "kept").mkdir()
    (elsewhere / name).rename(run / "kept" / name)
    (run / name).symlink_to(run / "kept" / name)
    (loaded,) = load_runs([run])
    assert loaded.label == "run" and loaded.values


def _sweep(runs, root):
    sweep = root / "sw"
    sweep.mkdir(parents=True)
    (sweep / "sweep.json").write_text(json.dumps({"points": [{"name": "p1"}, {"name": "p2"}]}))
    for p, src in (("p1", "a"), ("p2", "b")):
        _copy_run(runs / src, sweep / "points" / p)
    return sweep


def test_a_sweep_follows_links_inside_it_and_refuses_links_leaving_it(runs, tmp_path):
    from smcsq.files.compare import load_runs

    sweep = _sweep(runs, tmp_path)
    # a point's files linked to files elsewhere in the sweep folder (outside the point's
    # own folder): inside the tree given, so followed
    store = sweep / "store"
    store.mkdir()
    for name in ("metrics.csv", "manifest.json"):
        (sweep / "points" / "p1" / name).rename(store / name)
        (sweep / "points" / "p1" / name).symlink_to(store / name)
    loaded = load_runs([sweep])
    assert [r.label for r in loaded] == ["sw/p1", "sw/p2"]
    assert loaded[0].values == load_runs([runs / "a"])[0].values
    # the same files moved outside the sweep: refused, each
    outside = tmp_path / "outside"
    shutil.move(store, outside)
    for name in ("metrics.csv", "manifest.json"):
        link = sweep / "points" / "p1" / name
        link.unlink()
        link.symlink_to(outside / name)
    for name in ("metrics.csv", "manifest.json"):
        other = "manifest.json" if name == "metrics.csv" else "metrics.csv"
        (sweep / "points" / "p1" / other).unlink()
        shutil.copy(runs / "a" / other, sweep / "points" / "p1" / other)
        _refused([sweep], "outside")
        (sweep / "points" / "p1" / other).unlink()
        (sweep / "points" / "p1" / other).symlink_to(outside / other)


def test_a_sweep_record_linked_outside_the_sweep_is_refused(runs, tmp_path):
    sweep = _sweep(runs, tmp_path)
    (sweep / "sweep.json").rename(tmp_path / "sweep.json")
    (sweep / "sweep.json").symlink_to(tmp_path / "sweep.json")
    _refused([sweep], "sweep.json", "outside")
