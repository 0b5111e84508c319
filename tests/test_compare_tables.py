"""smcsq compare on hand-written run folders: windowed state metrics show the tracked
states only (as the unwindowed ones do), other metrics every variable, and a ``|``
inside any value (a label, a controller, a unit, a setting) cannot break a markdown
table."""

from __future__ import annotations

import csv
import io
import json
import re

from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.files.compare import compare, load_runs, render

runner = CliRunner()

STATES = ("cart1_pos", "cart2_pos", "cart3_pos")


def write_run(folder, *, controller="squaring", unit="m", scale=1.0, resolved=None,
              tracked=("cart3_pos",)):
    folder.mkdir(parents=True)
    rows = [["scenario", "controller", "variable", "metric", "value", "unit"]]
    for k, state in enumerate(STATES):
        for metric in ("rms_error", "rms_error@late", "iae@late"):
            rows.append(["s", controller, state, metric, repr(scale * (k + 1)), unit])
    for variable in ("u1", "u2", "total"):
        rows.append(["s", controller, variable, "control_effort@late", repr(scale * 7.0), "N"])
    rows.append(["s", controller, "total", "iae@late", repr(scale * 9.0), "m s"])
    with open(folder / "metrics.csv", "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    (folder / "manifest.json").write_text(json.dumps(
        {"resolved_scenario": resolved or {"design": {"gamma": scale}},
         "tracked_states": list(tracked)}))
    return folder


def test_windowed_state_metrics_show_the_tracked_states(tmp_path):
    a = write_run(tmp_path / "a")
    b = write_run(tmp_path / "b", scale=2.0, tracked=("cart1_pos",))
    comp = compare(load_runs([a, b]), metrics=["rms_error@late", "iae@late",
                                               "control_effort@late", "rms_error"])
    shown = [(v, m) for _, v, m, _ in comp.rows]
    # The states tracked by either run, and the total where it exists; not cart2_pos.
    assert shown == [("cart1_pos", "rms_error@late"), ("cart3_pos", "rms_error@late"),
                     ("cart1_pos", "iae@late"), ("cart3_pos", "iae@late"),
                     ("total", "iae@late"),
                     ("u1", "control_effort@late"), ("u2", "control_effort@late"),
                     ("total", "control_effort@late"),
                     ("cart1_pos", "rms_error"), ("cart3_pos", "rms_error")]
    # And on the command line, as CSV with the ratio to the baseline.
    result = runner.invoke(app, ["compare", str(a), str(b), "--format", "csv", "--baseline",
                                 "a", "-m", "rms_error@late"])
    assert result.exit_code == 0, result.output
    table = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [r["variable"] for r in table] == ["cart1_pos", "cart3_pos"]
    assert [float(r["b / a"]) for r in table] == [2.0, 2.0]


def cells(line):
    """The cells of a markdown table row: split at the pipes that are not escaped."""
    assert line.startswith("| ") and line.endswith(" |"), line
    return re.split(r"(?<!\\)\|", line[2:-2])


def test_a_pipe_inside_a_value_does_not_break_a_markdown_table(tmp_path):
    a = write_run(tmp_path / "x|1", controller="sq|a", unit="m|rad",
                  resolved={"plant": {"path": "left|right.npz"}})
    b = write_run(tmp_path / "y", controller="sq|a", unit="m|rad",
                  resolved={"plant": {"path": "plain.npz"}})
    comp = compare(load_runs([a, b]), metrics=["rms_error@late"], baseline="y")
    text = render(comp, "markdown")
    tables = [block.splitlines() for block in text.split("\n\n") if block.startswith("|")]
    assert len(tables) == 2  # the metrics and the settings that differ
    for table in tables:
        width = len(cells(table[0]))
        assert all(len(cells(line)) == width for line in table if not line.startswith("|-"))
    metrics = tables[0]
    assert cells(metrics[0]) == ["controller ", " variable ", " metric ", " unit ", r" x\|1 ",
                                 " y ", r" x\|1 / y"]
    assert cells(metrics[2]) == [r"sq\|a ", " cart3_pos ", " rms_error@late ", r" m\|rad ",
                                 " 3 ", " 3 ", " 1"]
    assert cells(tables[1][2]) == ["plant.path ", r" left\|right.npz ", " plain.npz"]
    # The CLI writes the same table.
    result = runner.invoke(app, ["compare", str(a), str(b), "--format", "markdown", "-m",
                                 "rms_error@late", "--baseline", "y"])
    assert result.exit_code == 0, result.output
    assert result.stdout == text


def write_sweep(folder, points, complete):
    folder.mkdir(parents=True)
    (folder / "sweep.json").write_text(json.dumps({"points": points}))
    for k, name in enumerate(complete):
        write_run(folder / "points" / name, scale=float(k + 1))
    return folder


def test_a_sweep_folder_is_one_run_per_complete_point(tmp_path):
    import pytest

    from smcsq.base.errors import InputError

    sweep = write_sweep(tmp_path / "sw", [{"name": "p1"}, {"name": "p2"}, {"name": "p3"}],
                        complete=["p1", "p3"])
    runs = load_runs([sweep])
    # p2 has no metrics.csv (not run yet): left out; labels are sweep/point.
    assert [(r.label, r.path) for r in runs] == [("sw/p1", sweep / "points" / "p1"),
                                                ("sw/p3", sweep / "points" / "p3")]
    comp = compare(runs, metrics=["rms_error"])
    # The tracked cart3_pos (the third state: 3 x the point's scale 1 and 2).
    assert comp.rows == [("squaring", "cart3_pos", "rms_error", "m")]
    assert [comp.value(r, comp.rows[0]) for r in runs] == [3.0, 6.0]

    def refused(points, text, complete=()):
        folder = tmp_path / f"bad{len(list(tmp_path.iterdir()))}"
        write_sweep(folder, points, complete)
        with pytest.raises(InputError) as info:
            load_runs([folder])
        (p,) = info.value.problems
        return p.message, p.file

    for points in ({"a": 1}, [{"name": 1}], ["p1"], [{"x": "p1"}]):
        message, file = refused(points, "")
        assert message == ("not a sweep record: points must be a list of objects with a "
                           "name") and file.endswith("sweep.json")
    for name in ("", ".", "..", "a/b", "a\\\\b"):
        message, file = refused([{"name": name}], "")
        assert message == (f"not a sweep record: point name {name!r} is not a folder name")
        assert file.endswith("sweep.json")
    message, file = refused([{"name": "p1"}], "", complete=())
    assert message == "the sweep has no complete points" and not file.endswith(".json")
    # A record without points has none; one that is not JSON is named in the message.
    folder = tmp_path / "nopoints"
    folder.mkdir()
    (folder / "sweep.json").write_text("{}")
    with pytest.raises(InputError) as info:
        load_runs([folder])
    assert info.value.problems[0].message == "the sweep has no complete points"
    (folder / "sweep.json").write_text("{not json")
    with pytest.raises(InputError) as info:
        load_runs([folder])
    assert info.value.problems[0].message.startswith("cannot read sweep.json: ")


def test_the_settings_lines_of_agreeing_differing_and_unknown_runs(tmp_path):
    import os

    from smcsq.files.compare import settings_lines

    a, b = write_run(tmp_path / "a"), write_run(tmp_path / "b")
    c = write_run(tmp_path / "c", resolved={"design": {"gamma": 3.0}, "plant": {"carts": 4}})
    e = write_run(tmp_path / "e")
    os.remove(e / "manifest.json")
    missing = (f"no manifest: e ({e / 'manifest.json'}); its settings and tracked states are "
               "not known (every state's rows are shown)")

    def lines(*runs):
        return settings_lines(compare(load_runs(list(runs)), metrics=["rms_error"]))

    assert lines(a, b) == ["settings: the resolved scenarios agree"]
    assert lines(a, b, e) == [
        "settings: the resolved scenarios agree (of the runs with a manifest)", missing]
    assert lines(a, e) == ["settings: not compared (fewer than two runs have a manifest)",
                           missing]
    assert lines(a, b)[1:] == [] and lines(a, c) == [
        "settings that differ (resolved scenarios; - not set, ? no manifest):",
        "  design.gamma  a: 1.0  |  c: 3.0",
        "  plant.carts   a: -  |  c: 4"]
    assert lines(a, c, e)[-1] == missing and lines(a, c, e)[1] == (
        "  design.gamma  a: 1.0  |  c: 3.0  |  e: ?")


def test_run_files_read_with_their_names_in_the_messages(tmp_path):
    import pytest

    from smcsq.base.errors import InputError

    def refused(folder):
        with pytest.raises(InputError) as info:
            load_runs([folder])
        (p,) = info.value.problems
        return p.message

    # A metrics.csv given as a file: its run's path is the file.
    a = write_run(tmp_path / "a")
    (run,) = load_runs([a / "metrics.csv"])
    assert (run.label, run.path) == ("a", a / "metrics.csv")
    # The four required columns without a unit column are a metrics table, units "".
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "metrics.csv").write_text("controller,variable,metric,value\nc,x1,rms_error,2.5\n")
    (run,) = load_runs([plain])
    assert run.values == {("c", "x1", "rms_error"): 2.5}
    assert run.units == {("c", "x1", "rms_error"): ""}
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "metrics.csv").write_text("")
    assert refused(empty).startswith("cannot read metrics table: it is empty")
    bad = write_run(tmp_path / "bad")
    (bad / "manifest.json").write_text("[1, 2]")
    assert refused(bad).startswith("cannot read the manifest: ")
    for manifest in ({"resolved_scenario": [1], "tracked_states": []},
                     {"resolved_scenario": None, "tracked_states": "cart1_pos"}):
        (bad / "manifest.json").write_text(json.dumps(manifest))
        assert refused(bad) == ("not a run manifest: resolved_scenario must be an object and "
                                "tracked_states a list")


def test_a_missing_value_is_shown_as_nan(tmp_path):
    a = write_run(tmp_path / "a")
    b = tmp_path / "b"
    b.mkdir()
    (b / "metrics.csv").write_text("controller,variable,metric,value,unit\n"
                                   "squaring,cart1_pos,rms_error,2.5,m\n")
    text = render(compare(load_runs([a, b]), metrics=["rms_error"]), "table")
    assert re.search(r"cart3_pos .*\bnan\b", text), text


def test_equal_labels_are_told_apart(tmp_path):
    # Two run folders named "r" in different places: labelled by their parent folder; a
    # folder given twice, or two metrics.csv files of the same name: numbered / by path.
    x, y = write_run(tmp_path / "x" / "r"), write_run(tmp_path / "y" / "r")
    z = write_run(tmp_path / "z")
    assert [r.label for r in load_runs([x, y, z])] == ["x/r", "y/r", "z"]
    assert [r.label for r in load_runs([x, x, x])] == ["x/r", "x/r#2", "x/r#3"]
    files = load_runs([x / "metrics.csv", y / "metrics.csv"])
    assert [r.label for r in files] == [str(x / "metrics.csv"), str(y / "metrics.csv")]


def test_unknown_metrics_are_refused_by_name_and_ratios_need_a_finite_nonzero_base(tmp_path):
    import math

    import pytest

    from smcsq.base.errors import InputError
    from smcsq.simulation.metrics import METRIC_NAMES

    a = write_run(tmp_path / "a")
    with pytest.raises(InputError) as info:
        compare(load_runs([a]), metrics=["rms_error", "nosuch", "bad@late"])
    assert [(p.path, p.message) for p in info.value.problems] == [
        (("metric",), f"unknown metric {m!r}; valid: {', '.join(METRIC_NAMES)}")
        for m in ("nosuch", "bad@late")]
    # The ratio to a baseline whose value is 0 or inf (or missing) is nan, not inf or 0.
    base, other = tmp_path / "base", write_run(tmp_path / "o")
    base.mkdir()
    (base / "metrics.csv").write_text(
        "controller,variable,metric,value,unit\n"
        "squaring,cart1_pos,rms_error,0.0,m\nsquaring,cart2_pos,rms_error,inf,m\n")
    comp = compare(load_runs([base, other]), metrics=["rms_error"], baseline="base")
    table = {row[1]: row[4:] for row in comp.table()}
    assert table["cart1_pos"][0] == 0.0 and math.isnan(table["cart1_pos"][2])
    assert math.isinf(table["cart2_pos"][0]) and math.isnan(table["cart2_pos"][2])
    assert math.isnan(table["cart3_pos"][0]) and math.isnan(table["cart3_pos"][2])
    assert table["cart3_pos"][1] == 3.0


def test_a_baseline_by_path_and_unknown_controllers(tmp_path):
    import pytest

    from smcsq.base.errors import InputError

    a, b = write_run(tmp_path / "a"), write_run(tmp_path / "b", scale=2.0)
    runs = load_runs([a, b])
    assert compare(runs, metrics=["rms_error"], baseline=str(b)).baseline == 1
    # Written another way (a trailing /.), the path is still that run's.
    assert compare(runs, metrics=["rms_error"], baseline=f"{b}/.").baseline == 1
    assert compare(runs, metrics=["rms_error"], baseline="a").baseline == 0
    with pytest.raises(InputError) as info:
        compare(runs, metrics=["rms_error"], controllers=["squaring", "nosuch"])
    assert [(p.path, p.message) for p in info.value.problems] == [
        (("controller",), "unknown controller nosuch; the runs have squaring")]


def test_chosen_controllers_flattened_settings_and_ignored_ones(tmp_path):
    from smcsq.files.compare import flatten, setting_differences

    a = write_run(tmp_path / "a")
    b = tmp_path / "b"
    b.mkdir()
    (b / "metrics.csv").write_text("controller,variable,metric,value,unit\n"
                                   "lqr,cart1_pos,rms_error,4.0,m\n")
    runs = load_runs([a, b])
    # Only the chosen controller's rows; a variable it lacks (cart3_pos) is no row.
    assert compare(runs, metrics=["rms_error"], controllers=["lqr"]).rows == [
        ("lqr", "cart1_pos", "rms_error", "m")]
    assert {r[0] for r in compare(runs, metrics=["rms_error"], variables=["cart1_pos",
                                                                         "cart3_pos"]).rows
            } == {"squaring", "lqr"}
    # Nested settings as dotted paths, list entries by position, an empty list kept.
    assert flatten({"a": [1, {"b": 2}], "cc": [], "d": {"e": None}}) == {
        "a.0": 1, "a.1.b": 2, "cc": [], "d.e": None}
    # name and description are not settings; a run whose manifest has no resolved
    # scenario is unknown ("?"), not a run without settings.
    x = write_run(tmp_path / "x", resolved={"name": "x", "description": "one", "gamma": 1})
    y = write_run(tmp_path / "y", resolved={"name": "y", "description": "two", "gamma": 1})
    assert setting_differences(load_runs([x, y])) == []
    z = write_run(tmp_path / "z", resolved={"gamma": 2})
    (z / "manifest.json").write_text(json.dumps({"tracked_states": ["cart3_pos"]}))
    assert setting_differences(load_runs([x, y, z])) == []
    w = write_run(tmp_path / "w", resolved={"gamma": 3})
    assert setting_differences(load_runs([x, z, w])) == [("gamma", ["1", "?", "3"])]


def test_render_marks_diverged_runs_and_writes_plain_csv(tmp_path):
    from smcsq.files.compare import setting_differences

    a = write_run(tmp_path / "a")
    d = write_run(tmp_path / "d", scale=2.0)
    with open(d / "metrics.csv", "a") as fh:
        fh.write("s,squaring,total,diverged,1,\n")
    comp = compare(load_runs([a, d]), metrics=["rms_error"])
    text = render(comp, "table")
    assert re.search(r"cart3_pos +rms_error +m +3 +6 \*", text), text
    assert "* diverged: metrics cover the run up to the divergence" in text
    plain = render(compare(load_runs([a, a]), metrics=["rms_error"]), "table")
    assert "*" not in plain
    assert render(comp, "csv") == (
        "controller,variable,metric,unit,a,d\nsquaring,cart3_pos,rms_error,m,3.0,6.0\n")
    # Text settings are shown as written, other values as JSON.
    x = write_run(tmp_path / "x", resolved={"law": "lqr", "gains": [1, 2]})
    y = write_run(tmp_path / "y", resolved={"law": "squaring", "gains": [1, 3]})
    assert setting_differences(load_runs([x, y])) == [("law", ["lqr", "squaring"]),
                                                      ("gains.1", ["2", "3"])]


def test_the_console_table_layout_and_its_long_form_beyond_100_characters(tmp_path):
    a, b = write_run(tmp_path / "run_a"), write_run(tmp_path / "run_b", scale=2.0)
    # Keys left-aligned, numbers right-aligned under their headers, two spaces apart.
    assert render(compare(load_runs([a, b]), metrics=["rms_error"], baseline="run_a"),
                  "table").splitlines()[:2] == [
        "controller  variable   metric     unit  run_a  run_b  run_b / run_a",
        "squaring    cart3_pos  rms_error  m         3      6              2"]
    # Side by side up to 100 characters (4 key columns of 10 + 9 + 9 + 4, two runs of 29,
    # 5 gaps of 2), one character more and the table is written one row per run.
    x, y, z = (write_run(tmp_path / (c * n), scale=2.0) for c, n in (("x", 29), ("y", 29),
                                                                      ("z", 30)))
    wide = render(compare(load_runs([x, y]), metrics=["rms_error"]), "table").splitlines()
    assert len(wide[0]) == 100 and wide[0].endswith("x" * 29 + "  " + "y" * 29)
    long = render(compare(load_runs([x, z]), metrics=["rms_error"], baseline="1"),
                  "table").splitlines()
    assert long[:4] == [
        "controller  variable   metric     unit  " + "run".ljust(30) + "  value  / baseline",
        "squaring    cart3_pos  rms_error  m     " + "x" * 29 + "       6            ",
        " " * 40 + "z" * 30 + "      6           1",
        "baseline: " + "x" * 29]
    md = render(compare(load_runs([x, z]), metrics=["rms_error"]), "markdown").splitlines()
    assert md[:2] == ["| controller | variable | metric | unit | run | value |",
                      "| --- | --- | --- | --- | --- | ---: |"]


def test_the_whole_markdown_and_console_output_of_three_runs(tmp_path):
    import os

    a, b, e = write_run(tmp_path / "a"), write_run(tmp_path / "b", scale=2.0), write_run(
        tmp_path / "e")
    os.remove(e / "manifest.json")  # its tracked states unknown: every state is shown
    with open(b / "metrics.csv", "a") as fh:
        fh.write("s,squaring,total,diverged,1,\n")
    comp = compare(load_runs([a, b, e]), metrics=["rms_error"])
    missing = (f"no manifest: e ({e / 'manifest.json'}); its settings and tracked states are "
               "not known (every state's rows are shown)")
    note = "* diverged: metrics cover the run up to the divergence"
    assert render(comp, "markdown") == "\n".join([
        "| controller | variable | metric | unit | a | b | e |",
        "| --- | --- | --- | --- | ---: | ---: | ---: |",
        "| squaring | cart1_pos | rms_error | m | 1 | 2 * | 1 |",
        "| squaring | cart2_pos | rms_error | m | 2 | 4 * | 2 |",
        "| squaring | cart3_pos | rms_error | m | 3 | 6 * | 3 |",
        "", note, "", "Settings that differ:", "",
        "| setting | a | b | e |", "| --- | --- | --- | --- |",
        "| design.gamma | 1.0 | 2.0 | ? |", "", missing]) + "\n"
    assert render(comp, "table") == "\n".join([
        "controller  variable   metric     unit  a    b  e",
        "squaring    cart1_pos  rms_error  m     1  2 *  1",
        "squaring    cart2_pos  rms_error  m     2  4 *  2",
        "squaring    cart3_pos  rms_error  m     3  6 *  3",
        note, "",
        "settings that differ (resolved scenarios; - not set, ? no manifest):",
        "  design.gamma  a: 1.0  |  b: 2.0  |  e: ?", missing]) + "\n"


def test_the_first_run_column_is_right_aligned_and_a_plain_markdown_table_ends_there(
        tmp_path):
    a, b = write_run(tmp_path / "a"), write_run(tmp_path / "b", scale=2.0)
    with open(b / "metrics.csv", "a") as fh:
        fh.write("s,squaring,total,diverged,1,\n")
    text = render(compare(load_runs([b, a]), metrics=["rms_error"]), "table")
    assert text.splitlines()[:2] == ["controller  variable   metric     unit    b  a",
                                     "squaring    cart3_pos  rms_error  m     6 *  3"]
    same = write_run(tmp_path / "c")
    assert render(compare(load_runs([a, same]), metrics=["rms_error"]), "markdown") == (
        "| controller | variable | metric | unit | a | c |\n"
        "| --- | --- | --- | --- | ---: | ---: |\n"
        "| squaring | cart3_pos | rms_error | m | 3 | 3 |\n")
