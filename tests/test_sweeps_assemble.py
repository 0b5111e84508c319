"""A sweep's own files, read back against its points' files (studies/sweeps.py assemble,
_plain_rows, _metric_lines, _read_complete, _write_tables): ``sweep.csv`` is every
complete point's ``metrics.csv`` prefixed with the point, ``tables/`` hold the tracked
state's (or the total's) value per point and controller, ``failures.csv`` names every
invalid and failed point, and ``sweep.json`` records the sweep as run. Points written by
something else (quoted cells, CRLF, no unit column) read as smcsq's own; a point folder
whose files no longer match its manifest is incomplete, never read."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import smcsq.studies.runs
from smcsq.cli.commands import app
from smcsq.files.config.sweep import load_sweep
from smcsq.files.results import fmt
from smcsq.studies import sweeps

from .test_sweeps import GRID, write_sweep

FAILING = "gamma-5__w-1e6"
# three valid points (gamma 5), one of which fails when run, and three invalid (gamma -1)
BAD_GRID = GRID.replace("[5, 20]", "[5, -1]")
HEADER = ["point", "point_id", "gamma", "w", "scenario", "controller", "variable", "metric",
          "value", "unit"]


def _csv(path: Path) -> list[list[str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.reader(fh))


def _point_rows(root: Path, sweep, p) -> list[list[str]]:
    """The point's metrics.csv data rows with the point's name, ID and axis values first."""
    rows = _csv(root / "points" / p.name / "metrics.csv")[1:]
    prefix = [fmt(p.name), p.id, *(fmt(p.values[a]) for a in sweep.axis_names)]
    return [prefix + (r if len(r) == 6 else [*r, ""]) for r in rows]


@pytest.fixture(scope="module")
def swept_once(tmp_path_factory):
    """The sweep run once (one point failing when run); each test gets a copy of its
    results folder (``swept``)."""
    base = tmp_path_factory.mktemp("swept")
    real = smcsq.studies.runs.simulate_scenario

    def broken(spec, prepared=None):
        if spec.name == FAILING:
            raise RuntimeError("solver exploded")
        return real(spec, prepared)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(smcsq.studies.runs, "simulate_scenario", broken)
        path = write_sweep(base, BAD_GRID)
        result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(base / "o"),
                                          "--jobs", "1"])
    assert result.exit_code == 1, result.output  # a point failed, three were invalid
    return path, base / "o" / "grid"


@pytest.fixture
def swept(swept_once, tmp_path):
    path, root = swept_once
    copy = tmp_path / "grid"
    shutil.copytree(root, copy, symlinks=True)
    return path, load_sweep(path), copy


def test_sweep_csv_is_every_complete_points_metrics_prefixed(swept):
    _, sweep, root = swept
    table = _csv(root / "sweep.csv")
    assert table[0] == HEADER
    ran = [p for p in sweep.points if p.error is None and p.name != FAILING]
    assert [p.name for p in ran] == ["gamma-5__w-1000", "gamma-5__w-1e9"]
    expected = [row for p in ran for row in _point_rows(root, sweep, p)]
    assert table[1:] == expected
    assert {r[4] for r in table[1:]} == {p.name for p in ran}  # scenario: the point
    assert len(expected) > 20 and all(r[-1] for r in expected)  # every row has its unit


def test_failures_csv_names_invalid_and_failed_points(swept):
    _, sweep, root = swept
    rows = _csv(root / "failures.csv")
    assert rows[0] == ["point", "point_id", "stage", "error"]
    invalid = [p for p in sweep.points if p.error is not None]
    assert len(invalid) == 3
    by_name = {p.name: p for p in sweep.points}
    assert rows[1:4] == [[p.name, p.id, "validation", p.error] for p in invalid]
    assert all("gamma must be > 0" in p.error for p in invalid)
    (name, pid, stage, error), = rows[4:]
    assert (name, pid, stage) == (FAILING, by_name[FAILING].id, "run")
    assert "solver exploded" in error


def test_sweep_json_records_the_sweep_as_run(swept):
    path, sweep, root = swept
    record = json.loads((root / "sweep.json").read_text())
    tables = sorted(f"tables/{m}.csv" for m in {*sweep.model.tables.metrics, "diverged"})
    figures = sorted(f.relative_to(root).as_posix() for f in root.glob("*.png"))
    assert figures  # two axes on a grid: a heat map
    assert record == {
        "sweep": "grid", "source": str(path), "mode": "grid", "overrides": [],
        "axes": [{"label": "gamma", "path": "design.gamma", "values": [5, -1]},
                 {"label": "w", "path": "design.Q.weight", "values": [1e3, 1e6, 1e9]}],
        "points": [{"name": p.name, "id": p.id, "values": p.values,
                    **({"error": p.error} if p.error else {})} for p in sweep.points],
        "invalid_points": [p.name for p in sweep.points if p.error is not None],
        # the failed point has no complete folder
        "incomplete_points": [FAILING],
        "files": ["sweep.csv", "sweep.json", *tables, *figures, "failures.csv"]}
    assert sum("error" in p for p in record["points"]) == 3


def test_tables_hold_the_tracked_state_or_total_per_point_and_controller(swept):
    _, sweep, root = swept
    metrics = sorted({*sweep.model.tables.metrics, "diverged"})
    assert sorted(f.stem for f in (root / "tables").glob("*.csv")) == metrics
    values = {}
    for p in sweep.points:
        if (root / "points" / p.name / "metrics.csv").is_file():
            for _, c, var, m, v, _unit in _csv(root / "points" / p.name / "metrics.csv")[1:]:
                values[(p.name, c, var, m)] = float(v)
    for metric in metrics:
        rows = _csv(root / "tables" / f"{metric}.csv")
        assert rows[0] == ["gamma", "w", "pseudo_inverse", "squaring"]
        assert len(rows) == 1 + len(sweep.points)
        for p, row in zip(sweep.points, rows[1:], strict=True):
            assert row[:2] == [fmt(p.values["gamma"]), fmt(p.values["w"])]
            variable = "total" if metric in sweeps.TOTAL_METRICS else "cart3_pos"
            for c, cell in zip(("pseudo_inverse", "squaring"), row[2:], strict=True):
                want = values.get((p.name, c, variable, metric), math.nan)
                got = float(cell) if cell else math.nan
                assert (math.isnan(want) and math.isnan(got)) or got == want, (metric, p.name)
        # the invalid and the failed points' cells are empty (nan)
        assert sum(not any(r[2:]) or all(c in ("", "nan") for c in r[2:])
                   for r in rows[1:]) == 4


def _rechecksum(folder: Path) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["file_sha256"]["metrics.csv"] = hashlib.sha256(
        (folder / "metrics.csv").read_bytes()).hexdigest()
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _reassemble(path: Path, root: Path) -> list[list[str]]:
    sweeps.assemble(load_sweep(path), root)
    return _csv(root / "sweep.csv")


def test_points_written_by_something_else_read_as_smcsqs_own(swept):
    path, _sweep, root = swept
    before = _csv(root / "sweep.csv")
    tables_before = {f.name: f.read_bytes() for f in (root / "tables").glob("*.csv")}
    quoted, old = (root / "points" / n for n in ("gamma-5__w-1000", "gamma-5__w-1e9"))
    # every cell quoted, CRLF line ends (a spreadsheet's save)
    rows = _csv(quoted / "metrics.csv")
    buf = io.StringIO()
    csv.writer(buf, quoting=csv.QUOTE_ALL, lineterminator="\r\n").writerows(rows)
    (quoted / "metrics.csv").write_text(buf.getvalue(), newline="")
    # a point written before metrics.csv had units: five columns
    rows = _csv(old / "metrics.csv")
    (old / "metrics.csv").write_text("".join(",".join(r[:5]) + "\n" for r in rows))
    for folder in (quoted, old):
        _rechecksum(folder)
    after = _reassemble(path, root)
    assert after[0] == HEADER and len(after) == len(before)
    n_quoted = sum(r[0] == quoted.name for r in before)
    assert after[1:1 + n_quoted] == before[1:1 + n_quoted]  # parsed and written as before
    assert [r[:-1] for r in after[1 + n_quoted:]] == [r[:-1] for r in before[1 + n_quoted:]]
    assert all(r[-1] == "" for r in after[1 + n_quoted:])  # no unit: an empty one
    # the tables read the same numbers
    assert {f.name: f.read_bytes() for f in (root / "tables").glob("*.csv")} == tables_before


@pytest.mark.parametrize("tamper", ["metrics", "manifest_id", "other_file", "no_sums"])
def test_a_point_whose_files_do_not_match_its_manifest_is_incomplete(swept, tamper):
    path, _sweep, root = swept
    folder = root / "points" / "gamma-5__w-1e9"
    manifest = json.loads((folder / "manifest.json").read_text())
    if tamper == "metrics":  # edited after it was written (checksum not updated)
        text = (folder / "metrics.csv").read_text()
        (folder / "metrics.csv").write_text(text.replace(",m\n", ",mm\n", 1))
    elif tamper == "manifest_id":  # another point's folder
        manifest["sweep_point"]["id"] = "0" * 16
        (folder / "manifest.json").write_text(json.dumps(manifest))
    elif tamper == "other_file":  # another file the manifest lists, edited
        manifest["file_sha256"]["timeseries.csv"] = hashlib.sha256(b"t,x\n").hexdigest()
        (folder / "manifest.json").write_text(json.dumps(manifest))
        (folder / "timeseries.csv").write_bytes(b"t,y\n")
    else:
        del manifest["file_sha256"]
        (folder / "manifest.json").write_text(json.dumps(manifest))
    after = _reassemble(path, root)
    assert {r[0] for r in after[1:]} == {"gamma-5__w-1000"}
    record = json.loads((root / "sweep.json").read_text())
    assert record["incomplete_points"] == [FAILING, "gamma-5__w-1e9"]


def test_an_intact_point_is_complete(swept):
    _path, sweep, root = swept
    point = next(p for p in sweep.points if p.name == "gamma-5__w-1e9")
    found = sweeps._read_complete(root / "points" / point.name, point)
    assert found is not None
    manifest, text = found
    assert manifest["sweep_point"]["id"] == point.id
    assert text == (root / "points" / point.name / "metrics.csv").read_text(encoding="utf-8")
    assert sweeps._complete(root / "points" / point.name, point)
    other = next(p for p in sweep.points if p.name == "gamma-5__w-1000")
    assert not sweeps._complete(root / "points" / point.name, other)


def test_the_record_keeps_the_overrides_and_the_name(tmp_path):
    path = write_sweep(tmp_path, GRID.replace("[5, 20]", "[5]").replace(
        "num: 3", "num: 2"))
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                      "--jobs", "1", "--set", "simulation.t_final=0.5",
                                      "--name", "renamed"])
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "o" / "renamed" / "sweep.json").read_text())
    assert record["sweep"] == "renamed"
    assert record["overrides"] == ["simulation.t_final=0.5", "name=renamed"]


@pytest.mark.parametrize("mode, axes, heat", [
    ("zip", 2, False),   # two axes side by side: no grid to map
    ("grid", 1, True),   # one axis: a line per controller
    ("grid", 3, False),  # three axes: no map
])
def test_a_heat_map_only_for_one_axis_or_a_two_axis_grid(tmp_path, mode, axes, heat):
    lines = ["name: hm", "base: base.yaml", f"mode: {mode}", "axes:",
             "  - {path: design.gamma, values: [5, 20]}"]
    if axes >= 2:
        lines.append("  - {path: design.Q.weight, label: w, values: [1.0e3, 1.0e6]}")
    if axes >= 3:
        lines.append("  - {path: simulation.t_final, label: T, values: [0.5, 1.0]}")
    path = write_sweep(tmp_path, "\n".join(lines) + "\n")
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                      "--jobs", "1"])
    assert result.exit_code == 0, result.output
    root = tmp_path / "o" / "hm"
    figures = sorted(f.name for f in root.glob("*.png"))
    record = json.loads((root / "sweep.json").read_text())
    assert bool(figures) is heat
    assert record["files"] == ["sweep.csv", "sweep.json", *figures, "failures.csv"]


# --- the fast path and the parser of a point's metrics.csv ---------------------------

OWN = ("scenario,controller,variable,metric,value,unit\n"
       "p,squaring,cart3_pos,rms_error,0.25,m\n"
       "p,squaring,total,control_effort,12.5,N^2*s\n")


def test_smcsqs_own_rows_are_taken_as_written():
    rows = OWN.split("\n")[1:3]
    assert sweeps._plain_rows(OWN) == rows
    assert sweeps._plain_rows(OWN.rstrip("\n")) == rows  # no final newline
    assert sweeps._plain_rows(OWN.split("\n")[0] + "\n") == []  # a header alone
    assert list(sweeps._metric_lines(OWN)) == [(r, r.split(",")) for r in rows]
    # a cell with a space in it is a cell like any other
    spaced = OWN.replace(",m\n", ",m per s\n")
    assert sweeps._plain_rows(spaced) == [rows[0].replace(",m", ",m per s"), rows[1]]
    # CRLF without a quote: parsed, the CR not kept in the last cell
    assert list(sweeps._metric_lines(OWN.replace("\n", "\r\n"))) == [
        (r, r.split(",")) for r in rows]


@pytest.mark.parametrize("text", [
    OWN.replace("0.25", '"0.25"'),                      # a quoted cell
    OWN.replace("\n", "\r\n"),                          # CRLF
    OWN.replace(",m\n", "\n"),                          # a row without its unit
    "scenario,controller,variable,metric,value\np,squaring,total,iae,1.0\n",  # no units
])
def test_anything_else_is_left_to_the_parser(text):
    assert sweeps._plain_rows(text) is None


def test_the_parser_reads_quotes_crlf_embedded_newlines_and_missing_units():
    rows = list(sweeps._metric_lines(
        'scenario,controller,variable,metric,value,unit\r\n'
        '"p","squaring","cart3_pos","rms_error","0.25","m"\r\n'
        'p,squaring,total,control_effort,12.5,"N^2\nper s"\r\n'))
    assert rows[0] == ("p,squaring,cart3_pos,rms_error,0.25,m",
                       ["p", "squaring", "cart3_pos", "rms_error", "0.25", "m"])
    assert rows[1][1] == ["p", "squaring", "total", "control_effort", "12.5", "N^2\nper s"]
    assert rows[1][0] == 'p,squaring,total,control_effort,12.5,"N^2\nper s"'
    # five columns (written before metrics.csv had units): an empty unit, quoted or not
    assert list(sweeps._metric_lines('a,b,c,d,e\n"p",s,total,iae,1.0\n')) == [
        ("p,s,total,iae,1.0,", ["p", "s", "total", "iae", "1.0", ""])]
    assert list(sweeps._metric_lines("a,b,c,d,e\np,s,total,iae,1.0\n\np,s,x,iae,2.0\n")) == [
        ("p,s,total,iae,1.0,", ["p", "s", "total", "iae", "1.0", ""]),
        ("p,s,x,iae,2.0,", ["p", "s", "x", "iae", "2.0", ""])]  # a blank line skipped


# --- what assemble reads, keeps and cleans --------------------------------------------

@pytest.mark.parametrize("which", ["manifest.json", "metrics.csv"])
def test_a_point_file_linked_from_outside_is_not_read(swept, which):
    path, _, root = swept
    folder = root / "points" / "gamma-5__w-1e9"
    outside = root.parent / f"outside-{which}"
    outside.write_bytes((folder / which).read_bytes())
    (folder / which).unlink()
    (folder / which).symlink_to(outside)
    after = _reassemble(path, root)
    assert {r[0] for r in after[1:]} == {"gamma-5__w-1000"}


def test_a_manifest_over_the_size_cap_or_not_an_object_is_not_read(swept, monkeypatch):
    import smcsq.files.readers as readers

    path, _, root = swept
    folder = root / "points" / "gamma-5__w-1e9"
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps({**manifest, "pad": "x" * 10000}))
    size = (folder / "manifest.json").stat().st_size
    monkeypatch.setattr(readers, "MAX_RESULT_BYTES", size - 1)
    assert {r[0] for r in _reassemble(path, root)[1:]} == {"gamma-5__w-1000"}
    monkeypatch.setattr(readers, "MAX_RESULT_BYTES", size)
    assert {r[0] for r in _reassemble(path, root)[1:]} == {"gamma-5__w-1000",
                                                             "gamma-5__w-1e9"}
    (folder / "manifest.json").write_text("[1, 2]")
    assert {r[0] for r in _reassemble(path, root)[1:]} == {"gamma-5__w-1000"}


def test_an_invalid_point_before_valid_ones_skips_only_itself(tmp_path):
    path = write_sweep(tmp_path, GRID.replace("[5, 20]", "[-1, 5]").replace("num: 3",
                                                                            "num: 2"))
    run = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                   "--jobs", "1"])
    assert run.exit_code == 1, run.output
    table = _csv(tmp_path / "o" / "grid" / "sweep.csv")
    assert sorted({r[0] for r in table[1:]}) == ["gamma-5__w-1000", "gamma-5__w-1e9"]


def test_without_tables_no_table_is_written(tmp_path):
    path = write_sweep(tmp_path, GRID.replace("tables: {rows: w}\n", "").replace(
        "[5, 20]", "[5]").replace("num: 3", "num: 2"))
    run = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                   "--jobs", "1"])
    assert run.exit_code == 0, run.output
    assert not (tmp_path / "o" / "grid" / "tables").exists()


def test_a_sweep_file_kept_at_its_stated_precision_replaced_beyond(tmp_path):
    """A sweep named after a scenario with a stated precision (5e-3 relative): a table
    that differs from the one on disk by less is kept as it was, by more replaced."""
    name = "realistic_flight_path_amplitude"
    path = write_sweep(tmp_path, f"name: {name}\nbase: base.yaml\nmode: zip\naxes:\n"
                       "  - {path: design.gamma, values: [5, 20]}\n"
                       "  - {path: design.Q.weight, label: w, values: [1.0e3, 1.0e6]}\n"
                       "tables: {rows: w}\n")  # zip: no heat map to draw
    run = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o"),
                                   "--jobs", "1"])
    assert run.exit_code == 0, run.output
    root = tmp_path / "o" / name
    targets = [root / "sweep.csv", root / "tables" / "control_effort.csv"]
    fresh = {t: t.read_bytes() for t in targets}

    def perturbed(t: Path, rel: float) -> bytes:
        rows = _csv(t)
        col = -2 if t.name == "sweep.csv" else -1
        i = next(i for i, r in enumerate(rows[1:], 1) if abs(float(r[col])) > 1e-3)
        rows[i][col] = repr(float(rows[i][col]) * (1 + rel))
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(rows)
        return buf.getvalue().encode()

    for rel, kept in ((1e-4, True), (1e-2, False)):
        edited = {t: perturbed(t, rel) for t in targets}
        for t in targets:
            t.write_bytes(edited[t])
        sweeps.assemble(load_sweep(path), root)
        for t in targets:
            assert t.read_bytes() == (edited[t] if kept else fresh[t]), (t.name, rel)


def test_leftovers_of_a_killed_write_are_removed_and_a_failed_write_leaves_none(
        swept, monkeypatch):
    path, _, root = swept
    # a temporary file of sweep.csv and of a table from a process that is gone
    for target in (root / "sweep.csv", root / "tables" / "rms_error.csv"):
        (target.parent / f".{target.name}.tmp-999999999-x").write_text("half")
    sweeps.assemble(load_sweep(path), root)
    assert not list(root.glob(".sweep.csv.tmp-*"))
    assert not list((root / "tables").glob(".rms_error.csv.tmp-*"))
    # a write that fails half-way removes its temporary file
    def fail(*args, **kwargs):
        raise RuntimeError("disk full")

    for target, where in (("_plain_rows", root), ("write_csv", root / "tables")):
        with monkeypatch.context() as m:
            m.setattr(sweeps, target, fail)
            with pytest.raises(RuntimeError, match="disk full"):
                sweeps.assemble(load_sweep(path), root)
        assert not [f for f in where.iterdir() if ".tmp-" in f.name], target


def test_the_temporary_file_of_sweep_csv_is_named_after_it(swept, monkeypatch):
    from smcsq.files import writers

    path, _, root = swept
    names = []
    real = writers.temporary_file

    def spy(target):
        names.append(Path(target).name)
        return real(target)

    monkeypatch.setattr(writers, "temporary_file", spy)
    sweeps.assemble(load_sweep(path), root)
    assert names[0] == "sweep.csv"


@pytest.mark.parametrize("target, what", [("failures.csv", "sweep's table"),
                                          ("sweep.json", "sweep record")])
def test_a_folder_where_a_sweep_file_goes_is_refused_by_name(swept, target, what):
    from smcsq.base.errors import InputError

    path, _, root = swept
    (root / target).unlink()
    (root / target).mkdir()
    with pytest.raises(InputError) as info:
        sweeps.assemble(load_sweep(path), root)
    assert f"so the {what} is not written" in str(info.value)


def test_the_heat_map_is_given_the_points_cells_units_and_first_manifest(swept,
                                                                        monkeypatch):
    path, sweep, root = swept
    seen = {}

    def spy(sweep_, root_, cells, controllers, metric, point_units, manifest, formats):
        seen.update(cells=cells, controllers=controllers, metric=metric,
                    point_units=point_units, manifest=manifest)
        return []

    monkeypatch.setattr(sweeps, "_figure", spy)
    # tables without the effort: the figure's effort panel still gets its cells
    text = path.read_text().replace("tables: {rows: w}", "tables: {rows: w, metrics: "
                                    "[rms_error]}")
    assert text != path.read_text()
    other = root.parent / path.name
    shutil.copy(path.parent / "base.yaml", root.parent / "base.yaml")
    other.write_text(text)
    sweeps.assemble(load_sweep(other), root)
    heat = seen["metric"]
    assert seen["controllers"] == ["pseudo_inverse", "squaring"]
    ran = [p for p in sweep.points if p.error is None and p.name != FAILING]
    first = json.loads((root / "points" / ran[0].name / "manifest.json").read_text())
    assert seen["manifest"] == first and first["tracked_states"] == ["cart3_pos"]
    for p in ran:
        rows = _csv(root / "points" / p.name / "metrics.csv")[1:]
        for c in seen["controllers"]:
            (effort,) = [r for r in rows if r[1:4] == [c, "total", "control_effort"]]
            (tracked,) = [r for r in rows if r[1:4] == [c, "cart3_pos", heat]]
            assert seen["cells"][(p.index, c, "control_effort")] == float(effort[4])
            assert seen["cells"][(p.index, c, heat)] == float(tracked[4])
        assert seen["point_units"][(p.index, "control_effort")] == effort[5]
        assert seen["point_units"][(p.index, heat)] == tracked[5] == "m"


def test_a_point_without_tracked_states_still_gives_its_totals(swept):
    path, _, root = swept
    folder = root / "points" / "gamma-5__w-1e9"
    manifest = json.loads((folder / "manifest.json").read_text())
    del manifest["tracked_states"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    sweeps.assemble(load_sweep(path), root)
    rows = {r[1]: r for r in _csv(root / "tables" / "control_effort.csv")[1:]}
    assert rows[fmt(1e9)][2] != ""  # a total: read without a tracked state
    rms = {r[1]: r for r in _csv(root / "tables" / "rms_error.csv")[1:]}
    assert rms[fmt(1e9)][2:] in (["", ""], ["nan", "nan"])  # no tracked state: none
