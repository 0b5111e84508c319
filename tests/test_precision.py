"""The stated precision of metric files and the rule that keeps a rerun from rewriting a
file that did not change at that precision (smcsq.files.precision)."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.files.precision import (
    ATOL,
    TOLERANCES,
    cells_agree,
    changed_cells,
    keep_if_unchanged,
    metrics_tolerance,
    tolerance,
    tolerance_for,
)
from tools import golden

runner = CliRunner()


def _scaled(path, out, factor, row=None):
    """A copy of metrics.csv ``path`` with every value (or the one on line ``row``)
    multiplied by ``factor``."""
    lines = path.read_text().splitlines()
    for i in range(1, len(lines)):
        if row is not None and i != row:
            continue
        head, value, unit = lines[i].rsplit(",", 2)
        lines[i] = f"{head},{float(value) * factor!r},{unit}"
    out.write_text("\n".join(lines) + "\n")
    return out


def test_cells_agree_is_the_stated_formula():
    # |a - b| <= atol + rtol |a|, with a the previous value: at the bound agrees (these
    # numbers are exact in binary, so the bound itself is exact).
    assert cells_agree("1.0", "1.5", 0.5, 0.0)
    assert not cells_agree("1.0", "1.5000001", 0.5, 0.0)
    assert cells_agree("0.0", "1e-10", 0.0, 1e-10)
    # rtol is relative to the previous value (the first): 1 <= 0.6 * 2, not 1 <= 0.6 * 1.
    assert cells_agree("2.0", "1.0", 0.6, 0.0) and not cells_agree("1.0", "2.0", 0.6, 0.0)
    assert cells_agree("nan", "nan", 0, 0) and not cells_agree("nan", "1", 1e9, 1e9)
    assert cells_agree("inf", "inf", 0, 0) and not cells_agree("inf", "-inf", 1e9, 1e9)
    assert not cells_agree("inf", "1e308", 1.0, 0)
    assert cells_agree("ok", "ok", 0, 0) and not cells_agree("ok", "ko", 1, 1)
    assert not cells_agree("1", "one", 1, 1)


def test_rows_are_matched_by_their_text_not_their_position(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("scenario,controller,variable,metric,value,unit\n"
                 "s,x,q,rms_error,1.0,rad\ns,y,q,rms_error,2.0,rad\n")
    b.write_text("scenario,controller,variable,metric,value,unit\n"
                 "s,y,q,rms_error,2.0,rad\ns,x,q,rms_error,1.0,rad\n")
    assert changed_cells(a, b, (0.0, 0.0)) == []
    b.write_text("scenario,controller,variable,metric,value,unit\n"
                 "s,y,q,rms_error,2.0,rad\ns,x,q,iae,1.0,rad\n")
    changed = changed_cells(a, b, (1.0, 1.0))
    assert len(changed) == 2 and all("only in" in c for c in changed)
    b.write_text("scenario,controller,variable,metric,value,unit\n"
                 "s,x,q,rms_error,1.0,rad\ns,y,q,rms_error,2.0,rad\ns,y,q,iae,1,rad\n")
    assert changed_cells(a, b, (1.0, 1.0)) == ["row ['s', 'y', 'q', 'iae', 'rad'] only in b.csv"]


def test_a_table_without_a_value_column_is_keyed_by_its_text_columns(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("tracked,squaring,pseudo_inverse\ncart1_pos,1.0,nan\ncart2_pos,3.0,4.0\n")
    b.write_text("tracked,squaring,pseudo_inverse\ncart2_pos,3.0,4.0\ncart1_pos,1.0,nan\n")
    assert changed_cells(a, b, (0.0, 0.0)) == []
    b.write_text("tracked,squaring,pseudo_inverse\ncart1_pos,1.0,5.0\ncart2_pos,3.0,4.0\n")
    assert changed_cells(a, b, (1.0, 1.0)) == ["row ['cart1_pos'], pseudo_inverse: nan -> 5.0"]


def test_sign_law_rows_are_compared_on_invariants_only():
    rule = metrics_tolerance("msd_track_cart3", {"sgn"})
    assert rule(["msd_track_cart3", "sgn", "total", "chattering", "1", "N/s"]) is None
    assert rule(["msd_track_cart3", "sgn", "total", "rms_s", "1", ""]) == (0.05, 1e-4)
    assert rule(["msd_track_cart3", "lqr", "total", "chattering", "1", ""]) == (1e-8, ATOL)


def test_tolerance_for_finds_the_scenario_from_the_path(tmp_path):
    assert tolerance_for(tmp_path / "aircraft_track_V_t" / "metrics.csv") == (1e-5, ATOL)
    assert tolerance_for(tmp_path / "msd_q_weight_gamma" / "tables" / "x.csv") == (1e-6, ATOL)
    assert tolerance_for(tmp_path / "msd_delay" / "points" / "p1" / "metrics.csv") == (
        TOLERANCES["msd_delay"], ATOL)
    assert tolerance_for(tmp_path / "mine" / "metrics.csv") == tolerance("mine") == (1e-7, ATOL)


@pytest.mark.parametrize("name", ["aircraft_track_V_t", "msd_track_cart3"])
def test_keep_is_the_golden_comparison(tmp_path, name):
    """A rerun keeps a committed file exactly when the golden test calls it unchanged."""
    committed = golden.RESULTS / name / "metrics.csv"
    rtol = tolerance(name)[0]
    for factor, same in ((1 + 0.4 * rtol, True), (1 - 0.4 * rtol, True),
                         (1 + 3 * rtol, False)):
        new = _scaled(committed, tmp_path / "new.csv", factor)
        assert (not golden.compare(committed, new, set())) is same
        before = new.read_bytes()
        assert keep_if_unchanged(new, committed, metrics_tolerance(name)) is same
        assert new.read_bytes() == (committed.read_bytes() if same else before)


def _run(target_root, config, *args):
    result = runner.invoke(app, ["run", f"configs/{config}.yaml", "--out", str(target_root),
                                 "--no-plots", *args])
    assert result.exit_code == 0, result.output
    return target_root / config


@pytest.mark.parametrize("config", ["aircraft_throttle_only", "msd_track_cart3"])
def test_a_rerun_leaves_a_file_that_agrees_at_the_stated_precision(tmp_path, config,
                                                                   monkeypatch):
    """`make run` and the everyday command on a fresh clone: the committed metrics (written
    on another machine, so not bit-identical to this one's) are left byte for byte, and
    the manifest's checksum is that of the file kept."""
    monkeypatch.chdir(golden.ROOT)
    committed = golden.RESULTS / config / "metrics.csv"
    target = tmp_path / config
    target.mkdir()
    # The committed file, and a copy moved within the precision: both kept as they are.
    rtol = tolerance(config)[0]
    for text in (committed.read_bytes(),
                 _scaled(committed, tmp_path / "m.csv", 1 + 0.5 * rtol).read_bytes()):
        (target / "metrics.csv").write_bytes(text)
        folder = _run(tmp_path, config)
        assert (folder / "metrics.csv").read_bytes() == text
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["file_sha256"]["metrics.csv"] == hashlib.sha256(text).hexdigest()
        assert f"rtol {rtol:g}" in manifest["metrics_kept"]


def test_a_real_change_rewrites_the_file(tmp_path, monkeypatch):
    monkeypatch.chdir(golden.ROOT)
    config = "msd_track_cart3"
    committed = golden.RESULTS / config / "metrics.csv"
    fresh = _run(tmp_path / "fresh", config) / "metrics.csv"
    target = tmp_path / "old" / config
    target.mkdir(parents=True)
    # One value (of order 1, so beyond the absolute floor too) moved by 3x the stated
    # precision: the whole file is the fresh run's.
    row = next(i for i, line in enumerate(committed.read_text().splitlines())
               if ",squaring,total,control_effort," in line)
    _scaled(committed, target / "metrics.csv", 1 + 3 * tolerance(config)[0], row=row)
    folder = _run(tmp_path / "old", config)
    assert (folder / "metrics.csv").read_bytes() == fresh.read_bytes()
    assert "metrics_kept" not in json.loads((folder / "manifest.json").read_text())
    # A changed scenario (another gamma) under the same name is a real change too.
    shutil.copyfile(committed, folder / "metrics.csv")
    folder = _run(tmp_path / "old", config, "--set", "design.gamma=21")
    assert changed_cells(committed, folder / "metrics.csv", metrics_tolerance(config))


def test_a_sweep_keeps_its_committed_tables(tmp_path, monkeypatch):
    monkeypatch.chdir(golden.ROOT)
    name = "msd_tracked_state"
    committed = {}
    for path in golden.golden_sweep_files(golden.SWEEP_RESULTS / name):
        rel = path.relative_to(golden.SWEEP_RESULTS)
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, tmp_path / rel)
        committed[rel] = path.read_bytes()
    assert len(committed) == 5  # sweep.csv and four tables
    result = runner.invoke(app, ["sweep", f"configs/sweeps/{name}.yaml", "--out",
                                 str(tmp_path), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    for rel, text in committed.items():
        assert (tmp_path / rel).read_bytes() == text, rel
    assert not list((tmp_path / name / "tables").glob(".*"))  # no temporary left


def test_diff_compares_at_the_stated_precision_by_default(tmp_path):
    """`smcsq diff results <fresh run> --only metrics.csv`: every committed file moved by
    half its stated precision (more than another machine's rounding) compares equal by
    default, and differs at a uniform tolerance tighter than that."""
    committed = tmp_path / "committed"
    moved = tmp_path / "moved"
    for path in sorted(golden.RESULTS.glob("*/metrics.csv")):
        name = path.parent.name
        for root, factor in ((committed, 1.0), (moved, 1 + 0.5 * tolerance(name)[0])):
            (root / name).mkdir(parents=True)
            _scaled(path, root / name / "metrics.csv", factor)
    sweeps = {path.stem for path in (golden.CONFIGS / "sweeps").rglob("*.yaml")}
    assert len(list(moved.glob("*/metrics.csv"))) == len(
        set(TOLERANCES) - sweeps)  # the sweeps have tables, not metrics.csv
    same = runner.invoke(app, ["diff", str(committed), str(moved), "--only", "metrics.csv"])
    assert same.exit_code == 0, same.output
    tight = runner.invoke(app, ["diff", str(committed), str(moved), "--rtol", "1e-9"])
    assert tight.exit_code == 1
    one = "aircraft_track_V_t/metrics.csv"
    assert runner.invoke(app, ["diff", str(committed / one), str(moved / one)]).exit_code == 0
    assert runner.invoke(app, ["diff", str(committed / one), str(moved / one), "--rtol",
                               "1e-6"]).exit_code == 1
