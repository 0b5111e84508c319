"""Command-line conveniences: --version, list, completion, help, colour, the 80-column
summary, validate for sweeps, --dry-run, invalid sweep points, failures.csv, progress,
--no-plots and labelled design matrices."""

from __future__ import annotations

import importlib.util
import json
import re
import textwrap
import tomllib

import pandas as pd
import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.files.config.sweep import load_sweep

from .conftest import CONFIGS, ROOT, small_yaml

runner = CliRunner()
ANSI = re.compile(r"\x1b\[[0-9;]*m")

SMALL = small_yaml(cart=1, t_final=2.0)



def test_version_matches_the_package():
    import smcsq

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"smcsq {version}"
    assert smcsq.__version__ == version


def test_list_shows_the_catalogue():
    from smcsq.control.laws import LAWS
    from smcsq.simulation.metrics import METRIC_NAMES

    result = runner.invoke(app, ["list"])
    assert result.exit_code == 0, result.output
    out = result.output
    for name in ("mass_spring_damper", "thesis_longitudinal", "f16_longitudinal", "matrix",
                 "file", *LAWS, "sign", "sat", "tanh", "sine", "cosine", "constant", "step",
                 "zero", "white_noise", "gust", "actuators.<input>.delay",
                 "controllers[].reconfigure", "delay margins"):
        assert re.search(rf"^\s+{re.escape(name)}\b", out, re.M), name
    assert "stiffness (36.0)" in out and "actuated_carts ([1, 4])" in out
    assert "V_t [ft/s]" in out and "elevator [rad]" in out
    metrics = runner.invoke(app, ["list", "metrics"]).output
    for metric in METRIC_NAMES:
        assert re.search(rf"^\s+{metric}\s+\[", metrics, re.M), metric
    assert re.search(r"iae\s+\[unit of the variable x s\] per state, total: sum over", metrics)
    assert "plants" not in metrics.lower().split("\n")[0]
    bad = runner.invoke(app, ["list", "metric"])
    assert bad.exit_code == 2 and "did you mean 'metrics'" in bad.output


@pytest.mark.parametrize("command", ["run", "validate", "design", "sweep", "list", "diff",
                                     "schema", "trim", None])
def test_help_has_plain_metavars(command):
    result = runner.invoke(app, ([command] if command else []) + ["--help"],
                           terminal_width=120, prog_name="smcsq")
    assert result.exit_code == 0
    for odd in ("<bool>", "<list", "{file", "<int", "<str>", "<path>", "<float", "<dir>",
                "<file>"):
        assert odd not in result.output, (command, odd)
    if command in ("run", "validate"):
        assert "Usage: smcsq " + command + " [OPTIONS] FILE..." in result.output
    if command == "run":
        assert "PATH=VALUE" in result.output and "controllers=[squaring]" in result.output


def test_shell_completion_is_available():
    help_text = runner.invoke(app, ["--help"]).output
    assert "--install-completion" in help_text and "--show-completion" in help_text
    # `--show-completion` is a flag whose shell typer detects from the process tree
    # (shellingham), which varies with how the tests are started: ask for bash directly.
    from typer.completion import get_completion_script

    script = get_completion_script(prog_name="smcsq", complete_var="_SMCSQ_COMPLETE",
                                   shell="bash")
    assert "_smcsq_completion" in script and "_SMCSQ_COMPLETE=complete_bash" in script


def test_summary_fits_80_columns_and_colours_only_on_request(tmp_path, small):
    args = ["run", str(small), "--out", str(tmp_path), "--no-plots", "--no-timeseries"]
    plain = runner.invoke(app, args)
    assert plain.exit_code == 0
    assert "\x1b[" not in plain.output
    lines = plain.output.splitlines()
    # The output folder's own path is the user's (pytest-xdist's is longer): not counted.
    wide = [line for line in lines if len(line.replace(str(tmp_path), "OUT")) > 80]
    assert not wide, wide
    row = next(line for line in lines if line.lstrip().startswith("squaring_exact "))
    assert row.rstrip().endswith("DIVERGED")
    note = " ".join(line.strip() for line in lines[lines.index(row) + 1:])
    assert re.search(r"squaring_exact: diverged at t = [0-9.]+ s in \w+; its metrics cover "
                     r"the run up to then; closed loop unstable", note)
    coloured = runner.invoke(app, args, color=True)
    assert "\x1b[" in coloured.output
    assert ANSI.sub("", coloured.output) == plain.output


def test_validate_recognises_sweeps(tmp_path):
    ok = runner.invoke(app, ["validate", str(CONFIGS / "sweeps" / "msd_tracked_state.yaml"),
                             str(CONFIGS / "msd_track_cart3.yaml")])
    assert ok.exit_code == 0, ok.output
    assert "sweep 'msd_tracked_state', 4 points over tracked" in ok.output
    assert "scenario 'msd_track_cart3'" in ok.output
    (tmp_path / "sw.yaml").write_text(textwrap.dedent(f"""\
        base: {CONFIGS / 'aircraft_flight_path.yaml'}
        axes:
          - {{path: design.Q.track, label: tracked, values: [V_t, gamma_fp, q, theta]}}
          - {{path: controllers, values: [[squaring, squaring_exact]]}}
        """).replace("values: [[squaring, squaring_exact]]", "values: [squaring_exact]"
                     ).replace("path: controllers,", "path: controllers.1,"))
    partly = runner.invoke(app, ["validate", str(tmp_path / "sw.yaml")])
    assert partly.exit_code == 1, partly.output
    assert "2 invalid for their values" in partly.output
    assert re.search(r"invalid: tracked-q__controllers_1-squaring_exact: design: T B is "
                     r"numerically singular", partly.output)
    (tmp_path / "bad.yaml").write_text("base: x.yaml\naxes: []\n")
    bad = runner.invoke(app, ["validate", str(tmp_path / "bad.yaml")])
    assert bad.exit_code == 2 and "bad.yaml" in bad.output


def test_validate_tune_file_hook(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("base: x.yaml\nspace: {design.gamma: {uniform: [1, 2]}}\n")
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    if importlib.util.find_spec("smcsq.files.config.tune") is None:
        assert "this is a tune file" in result.output


GRID = """\
name: grid
base: base.yaml
axes:
  - {path: design.gamma, values: [5, 20]}
  - {path: design.R, values: [10.0, 1.0e-300]}
"""
BASE = SMALL.replace("name: small\n", "").replace("[pseudo_inverse, squaring, squaring_exact]",
                                                  "[pseudo_inverse, squaring]")


def write_sweep(tmp_path, text=GRID):
    (tmp_path / "base.yaml").write_text(BASE)
    path = tmp_path / "sw.yaml"
    path.write_text(text)
    return path


def test_dry_run_lists_points_and_writes_nothing(tmp_path):
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    result = runner.invoke(app, ["sweep", str(path), "--dry-run", "--out", str(out)])
    assert result.exit_code == 1, result.output  # two points are invalid
    assert not out.exists()
    sweep = load_sweep(path)
    for p in sweep.points:
        line = next(line for line in result.output.splitlines() if f" {p.name} " in line)
        assert p.id in line and str(p.index) in line
        assert ("invalid: design: the LQR problem" in line) == (p.error is not None)
    assert [p.name for p in sweep.invalid_points] == ["gamma-5__R-1e-300",
                                                      "gamma-20__R-1e-300"]
    clean = write_sweep(tmp_path, GRID.replace(", 1.0e-300]", "]"))
    result = runner.invoke(app, ["sweep", str(clean), "--dry-run"])
    assert result.exit_code == 0 and result.output.count(" ok") == 2


def test_invalid_points_are_recorded_and_the_valid_ones_run(tmp_path):
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    result = runner.invoke(app, ["sweep", str(path), "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 1, result.output
    root = out / "grid"
    failures = pd.read_csv(root / "failures.csv")
    assert list(failures.columns) == ["point", "point_id", "stage", "error"]
    assert failures["point"].tolist() == ["gamma-5__R-1e-300", "gamma-20__R-1e-300"]
    assert (failures["stage"] == "validation").all()
    assert failures["error"].str.contains("LQR problem could not be solved").all()
    assert sorted(p.name for p in (root / "points").iterdir()) == ["gamma-20__R-10",
                                                                   "gamma-5__R-10"]
    info = json.loads((root / "sweep.json").read_text())
    assert "failures.csv" in info["files"]
    assert info["invalid_points"] == failures["point"].tolist()
    assert info["incomplete_points"] == []
    assert [p.get("error") is not None for p in info["points"]] == [False, True, False, True]
    swept = pd.read_csv(root / "sweep.csv")
    assert sorted(swept["point"].unique()) == ["gamma-20__R-10", "gamma-5__R-10"]
    assert "invalid: gamma-5__R-1e-300" in result.output


def test_failures_csv_is_always_written(tmp_path):
    path = write_sweep(tmp_path, GRID.replace(", 1.0e-300]", "]"))
    out = tmp_path / "out"
    result = runner.invoke(app, ["sweep", str(path), "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert (out / "grid" / "failures.csv").read_text() == "point,point_id,stage,error\n"
    assert "failures.csv" in json.loads((out / "grid" / "sweep.json").read_text())["files"]


@pytest.mark.parametrize("axis, text", [
    ("design.gama", "path 'design.gama': design: unknown key 'gama' (did you mean "
                    "'gamma'?)"),
    ("design.Q.trak", "path 'design.Q.trak': design.Q: unknown key 'trak' (did you mean "
                      "'track'?)"),
    ("simulation.tf", "unknown key 'tf' (did you mean 't_final'?)"),
    ("actuators.u9.effectiveness", "every point: actuators.u9: unknown input 'u9'"),
])
def test_axis_path_typo_is_reported_once(tmp_path, axis, text):
    path = write_sweep(tmp_path, GRID.replace("path: design.gamma", f"path: {axis}"))
    result = runner.invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert result.output.count(text) == 1, result.output
    assert len(result.output.strip().splitlines()) == 1
    assert "sw.yaml:4:" in result.output
    assert not (tmp_path / "o").exists()


def test_monte_carlo_progress_and_overrides_in_the_manifest(tmp_path):
    result = runner.invoke(app, ["run", str(CONFIGS / "aircraft_gust.yaml"), "--monte-carlo",
                                 "20", "--out", str(tmp_path), "--no-plots", "--set",
                                 "simulation.t_final=0.5"])
    assert result.exit_code == 0, result.output
    assert re.search(r"\[20/20\] 100\.0%  diverged \d+  [0-9.]+ runs/s", result.output)
    manifest = json.loads((tmp_path / "aircraft_gust_montecarlo" / "manifest.json")
                          .read_text())
    assert manifest["overrides"] == ["simulation.t_final=0.5"]
    assert manifest["monte_carlo"]["realisations"] == 20


def test_no_plots_says_that_the_previous_plots_are_replaced(tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text("plant: {model: matrix, A: [[0, 1], [0, 0]], B: [[0], [1]]}\n"
                     "controllers: [squaring]\ndesign: {Q: [1, 1], R: 1, gamma: 1}\n"
                     "references: {x1: {type: sine}}\nsimulation: {t_final: 1, dt: 0.01}\n")
    args = ["run", str(small), "--out", str(tmp_path), "--no-timeseries"]
    assert runner.invoke(app, args).exit_code == 0
    pngs = sorted((tmp_path / "small").glob("*.png"))
    assert pngs
    result = runner.invoke(app, [*args, "--no-plots"])
    assert result.exit_code == 0
    assert f"the previous run's {len(pngs)} plots in {tmp_path / 'small'} were replaced" in (
        result.output)
    assert not list((tmp_path / "small").glob("*.png"))
    again = runner.invoke(app, [*args, "--no-plots"])
    assert "previous run's" not in again.output  # nothing left to replace


def test_design_labels_rows_and_columns():
    result = runner.invoke(app, ["design", str(CONFIGS / "msd_track_cart3.yaml")])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    start = lines.index("T (squaring matrix, eq. 74):")
    header, s1, s2 = lines[start + 1: start + 4]
    assert header.split() == ["cart1_pos", "cart2_pos", "cart3_pos", "cart4_pos",
                              "cart1_vel", "cart2_vel", "cart3_vel", "cart4_vel"]
    assert s1.split()[0] == "s1" and s2.split()[:4] == ["s2", "0.5329", "34.9241",
                                                        "429.1039"]
    k = lines.index("K (LQR gain, u = -K x):")
    assert lines[k + 2].split()[0] == "u1" and lines[k + 3].split()[0] == "u2"
    inv = next(i for i, line in enumerate(lines) if line.startswith("inverted matrix B "))
    assert lines[inv + 1].split() == ["u1", "u2"] and lines[inv + 2].split()[0] == "cart1_pos"
