"""smcsq report's pieces called directly (smcsq.files.report): the cells, the summary tables
of a run, a Monte Carlo set and a tune study, the figures and files a page links, which
folders are studies, the facts and warnings of an entry, and the refusals of what is not
the report's to replace (the mutation survivors of mutation/results/report.json)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from smcsq.base.errors import InputError
from smcsq.files import report


def _message(exc: pytest.ExceptionInfo) -> tuple[str, str | None]:
    (problem,) = exc.value.problems
    return problem.message, exc.value.file


@pytest.mark.parametrize("text, shown", [
    ("12", "12"), ("-12", "-12"), (" 7", " 7"), ("3.14159265", "3.142"),
    ("-0.000123456", "-0.0001235"),
    ("1e-3", "0.001"), ("123456789.0", "1.235e+08"), ("nan", "nan"), ("inf", "inf"),
    ("-inf", "-inf"), ("", ""), ("abc", "abc"), ("1.5 m", "1.5 m"), ("0.5", "0.5")])
def test_a_cell_is_a_number_at_four_digits_or_the_text(text, shown):
    assert report._cell(text) == shown


def test_plural():
    assert report.plural(1, "run") == "1 run"
    assert report.plural(2, "run") == "2 runs"
    assert report.plural(0, "montecarlo") == "0 Monte Carlo studies"
    assert report.plural(1, "montecarlo") == "1 Monte Carlo study"
    assert report.plural(3, "tune") == "3 tuning studies"
    assert report.plural(2, "widget") == "2 widgets"


def test_read_table_keeps_the_first_rows_and_counts_the_rest(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("a,b\n" + "".join(f"{k},{k / 3}\n" for k in range(7)))
    table = report.read_table(path, limit=3)
    assert table.header == ["a", "b"]
    assert table.rows == [["0", "0"], ["1", "0.3333"], ["2", "0.6667"]]
    assert table.truncated == 4
    whole = report.read_table(path)
    assert len(whole.rows) == 7 and whole.truncated == 0


METRICS = ("scenario,controller,variable,metric,value,unit\n"
           "s,pinv,x1,rms_error,0.123456,m\n"
           "s,pinv,u1,control_effort,2.5,N^2*s\n"
           "s,pinv,total,control_effort,2.5,N^2*s\n"
           "s,pinv,total,diverged,0,1\n"
           "s,sq,x1,rms_error,1e-5,m\n"
           "s,sq,total,control_effort,9,N^2*s\n"
           "s,sq,total,diverged,1,1\n"
           "s,sq,total,divergence_time,0.753,s\n")


def test_a_run_summary_per_controller(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text(METRICS)
    manifest = {"tracked_states": ["x1", "x2"], "plant": {"inputs": ["u1", "u2"]}}
    table = report.run_summary(path, manifest)
    # x2 and u2 have no rows: no columns
    assert table.header == ["controller", "RMS error x1 [m]", "effort u1 [N^2*s]",
                            "effort total [N^2*s]", "diverged at [s]"]
    assert table.rows == [["pinv", "0.1235", "2.5", "2.5", "no"],
                          ["sq", "1e-05", "", "9", "0.753"]]
    # without a manifest: the total effort and divergence only
    bare = report.run_summary(path, {})
    assert bare.header == ["controller", "effort total [N^2*s]", "diverged at [s]"]


def test_a_unitless_metric_shows_unit_one_and_a_missing_divergence_time_is_blank(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("controller,variable,metric,value\nk,total,control_effort,1\n"
                    "k,total,diverged,1.0\n")
    table = report.run_summary(path, {})
    assert table.header == ["controller", "effort total [1]", "diverged at [s]"]
    assert table.rows == [["k", "1", ""]]


def test_metrics_tables_are_checked(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("controller,variable,value\nk,x,1\n")
    with pytest.raises(InputError) as exc:
        report.run_summary(path, {})
    assert _message(exc) == ("not a metrics table: the header must name controller, variable, "
                             "metric and value", str(path))
    path.write_text("controller,variable,metric,value\nk,x,iae,1\nk,x,iae,2\n")
    with pytest.raises(InputError) as exc:
        report.run_summary(path, {})
    assert _message(exc)[0] == ("not a metrics table: line 3 repeats the key of an earlier row "
                                "(k, x, iae)")


SUMMARY = ("scenario,controller,variable,metric,count,mean,std,p05,p50,p95,unit\n"
           "s,a,x1,rms_error,4,0.25,0,0.2,0.25,0.31234,m\n"
           "s,a,x9,rms_error,4,7,0,7,7,7,m\n"
           "s,a,total,control_effort,4,3.5,0,3,3.5,4,N\n"
           "s,a,total,diverged,4,0.25,0,0,0,1,1\n"
           "s,b,x1,rms_error,4,0.5,0,0.5,0.5,0.5,m\n"
           "s,b,total,diverged,4,x,0,0,0,1,1\n")


def test_a_monte_carlo_summary_per_controller(tmp_path):
    path = tmp_path / "montecarlo_summary.csv"
    path.write_text(SUMMARY)
    manifest = {"tracked_states": ["x1"],
                "monte_carlo": {"realisations": 4, "diverged": {"a": 2}}}
    table = report.monte_carlo_summary(path, manifest)
    assert table.header == ["controller", "RMS error x1 mean [m]", "RMS error x1 p95 [m]",
                            "effort total mean [N]", "effort total p95 [N]", "diverged"]
    # a: the manifest's count; b: the summary's mean of the flag is not a number
    assert table.rows == [["a", "0.25", "0.3123", "3.5", "4", "2 of 4"],
                          ["b", "0.5", "0.5", "", "", ""]]
    # without the manifest's counts: the mean of the 0/1 flag times the count
    table = report.monte_carlo_summary(path, {"tracked_states": ["x1"],
                                              "monte_carlo": {"realisations": 4}})
    assert table.rows[0][-1] == "1 of 4"
    # nor the number of realisations: the count alone
    table = report.monte_carlo_summary(path, {"tracked_states": ["x1"]})
    assert table.rows[0][-1] == "1"
    # no tracked states in the manifest: every state with an RMS error, in file order
    table = report.monte_carlo_summary(path, {})
    assert table.header[1:5] == ["RMS error x1 mean [m]", "RMS error x1 p95 [m]",
                                 "RMS error x9 mean [m]", "RMS error x9 p95 [m]"]


def test_a_monte_carlo_summary_needs_its_columns(tmp_path):
    path = tmp_path / "montecarlo_summary.csv"
    path.write_text("controller,variable,metric,mean\na,x,iae,1\n")
    with pytest.raises(InputError) as exc:
        report.monte_carlo_summary(path, {})
    assert _message(exc) == ("not a Monte Carlo summary: the header must name controller, "
                             "mean, metric, p95, variable", str(path))


def test_diverged_text():
    assert report.diverged_text({"monte_carlo": {"realisations": 50, "diverged": {
        "pinv": 0, "sq": 3}}}) == "pinv 0 of 50, sq 3 of 50"
    assert report.diverged_text({"monte_carlo": {"diverged": {"sq": 3}}}) == "sq 3"
    assert report.diverged_text({}) == "none recorded"
    assert report.diverged_text({"monte_carlo": [1]}) == "none recorded"


def test_tune_trials_in_words_with_the_best_highlighted(tmp_path):
    path = tmp_path / "trials.csv"
    path.write_text("number,value,state,feasible\n0,1.5,COMPLETE,0\n1,1.2,COMPLETE,1\n"
                    "2,1.1,COMPLETE,False\n3,,FAIL,\n4,1.0,RUNNING,\n5,2,COMPLETE,\n"
                    "6,2,COMPLETE,false\n7,2,COMPLETE,0.0\n")
    table = report.tune_trials(path, {"chosen": {"number": 1}})
    assert table.header == ["number", "value", "state", "result", "feasible"]
    assert [row[3] for row in table.rows] == [
        "infeasible", "feasible, best (best.yaml)", "infeasible", "fail", "running",
        "complete", "infeasible", "infeasible"]
    assert table.highlight == {1}
    assert table.note == "best trial: number 1 (best.yaml), highlighted"
    plain = report.tune_trials(path, {})
    assert plain.highlight == set() and plain.note == ""
    assert [row[3] for row in plain.rows][:2] == ["infeasible", "feasible"]
    path.write_text("number,value\n0,1\n")  # no state column: as it is
    table = report.tune_trials(path, {"chosen": {"number": 0}})
    assert table.header == ["number", "value"] and table.highlight == set()
    assert table.note == "best trial: number 0 (best.yaml), highlighted"


def test_strings_and_mappings():
    assert report._strings(["a", 1]) == ["a", "1"]
    assert report._strings("ab") == [] and report._strings(None) == []
    assert report._mapping({"a": 1}) == {"a": 1}
    assert report._mapping([1]) == {} and report._mapping(None) == {}


def test_figures_in_the_runs_order_one_picture_each(tmp_path):
    root = tmp_path
    for name in ("b_plot.png", "a_plot.png", "c.svg", "c.png", "d.svg", "notes.txt",
                 "E.PNG"):
        (root / name).write_bytes(b"x")
    os.symlink("/etc/hostname", root / "z_outside.png")  # leaves the folder: not linked
    figures = report._figures(root, root, ["b_plot.png"])
    assert figures == [("b plot", root / "b_plot.png"), ("E", root / "E.PNG"),
                       ("a plot", root / "a_plot.png"), ("c", root / "c.png"),
                       ("d", root / "d.svg")]
    assert report._files(root, root, ("c.png", "missing.csv", "z_outside.png")) == [
        ("c.png", root / "c.png")]


def test_has_rows(tmp_path):
    assert not report.has_rows(tmp_path / "missing.csv")
    (tmp_path / "h.csv").write_text("a,b\n")
    assert not report.has_rows(tmp_path / "h.csv")
    (tmp_path / "r.csv").write_text("a,b\n1,2\n")
    assert report.has_rows(tmp_path / "r.csv")


def test_which_folders_are_studies(tmp_path):
    root = tmp_path
    for folder, name in (("run", "metrics.csv"), ("sw1", "sweep.json"), ("sw2", "sweep.csv"),
                         ("mc", "montecarlo.csv"), ("t1", "trials.csv"), ("t2", "study.db"),
                         ("sw1/points/p1", "metrics.csv"), (".hidden", "metrics.csv"),
                         ("_report", "metrics.csv"), ("deep/er", "metrics.csv"),
                         ("mc2", "montecarlo.csv"), ("mc2/sub", "metrics.csv")):
        (root / folder).mkdir(parents=True, exist_ok=True)
        (root / folder / name).write_text("x\n")
    (root / "sw3" / "tables").mkdir(parents=True)
    found = [(kind, str(p.relative_to(root))) for kind, p in report.discover(root)]
    assert found == [("run", "deep/er"), ("montecarlo", "mc"), ("montecarlo", "mc2"),
                     ("run", "mc2/sub"), ("run", "run"), ("sweep", "sw1"), ("sweep", "sw2"),
                     ("sweep", "sw3"), ("tune", "t1"), ("tune", "t2")]


def test_a_linked_folder_outside_is_refused(tmp_path):
    root = tmp_path / "res"
    (root / "sw").mkdir(parents=True)
    (root / "sw" / "sweep.json").write_text("{}")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (root / "sw" / "tables").symlink_to(outside)
    with pytest.raises(InputError) as exc:
        report.build_entries(root)  # the sweep's tables
    message, file = _message(exc)
    assert file == str(root / "sw" / "tables")
    assert message == (f"cannot read the folder: it is a symbolic link to {outside}, outside "
                       f"{root}; smcsq reads no file outside the folder it was given")
    (root / "sw" / "sweep.json").unlink()
    with pytest.raises(InputError) as exc:
        list(report.discover(root))  # is it a sweep?
    assert _message(exc)[1] == str(root / "sw" / "tables")
    inside = root / "inner"
    inside.mkdir()
    (root / "sw" / "tables").unlink()
    (root / "sw" / "tables").symlink_to(inside)
    assert report._folder(root / "sw" / "tables", root)  # a link inside: a folder
    assert not report._folder(root / "sw" / "sweep.json", root)


def _entries(root):
    return {e.folder: e for e in report.build_entries(root)}


def test_entries_facts_and_warnings(tmp_path):
    root = tmp_path
    run = root / "r1"
    run.mkdir()
    (run / "metrics.csv").write_text(METRICS)
    (run / "manifest.json").write_text(json.dumps({
        "scenario": "other_name", "plant": {"name": "msd", "inputs": ["u1"]},
        "tracked_states": ["x1"], "warnings": ["w1"],
        "resolved_scenario": {"description": "a test"}}))
    bare = root / "golden"
    bare.mkdir()
    (bare / "metrics.csv").write_text(METRICS.replace("s,sq,total,diverged,1,1\n", ""))
    sweep = root / "sw"
    (sweep / "tables").mkdir(parents=True)
    (sweep / "sweep.json").write_text(json.dumps({
        "sweep": "grid", "axes": [{"label": "k", "values": [1, 2, 3]}, "junk"],
        "points": ["p1", "p2"], "incomplete_points": ["p2"]}))
    (sweep / "tables" / "iae.csv").write_text("k,v\n1,2\n")
    (sweep / "tables" / "notes.txt").write_text("x")
    (sweep / "failures.csv").write_text("point,error\np1,boom\np2,bang\n")
    sweep2 = root / "sw2"
    sweep2.mkdir()
    (sweep2 / "sweep.json").write_text(json.dumps({"incomplete_points": 5}))
    mc = root / "mc"
    mc.mkdir()
    (mc / "montecarlo.csv").write_text("x\n")
    (mc / "manifest.json").write_text(json.dumps({"monte_carlo": {
        "realisations": 4, "base_seed": 7, "diverged": {"a": 1}}}))
    tune = root / "tu"
    tune.mkdir()
    (tune / "trials.csv").write_text("number,state\n0,COMPLETE\n")
    (tune / "manifest.json").write_text(json.dumps({"chosen": {"number": 0}}))
    e = _entries(root)
    r1 = e["r1"]
    assert (r1.kind, r1.name, r1.description) == ("run", "r1", "a test")
    assert r1.facts == [("scenario", "other_name"), ("plant", "msd"), ("tracked", "x1"),
                        ("diverged", "sq")]
    assert r1.controllers == ["pinv", "sq"] and r1.warnings == ["w1"]
    assert [n for n, _ in r1.files] == ["metrics.csv", "manifest.json"]
    assert json.loads(r1.manifest)["scenario"] == "other_name"
    golden = e["golden"]
    assert golden.facts == [("manifest", "none in this folder (metrics only)")]
    assert golden.manifest is None
    sw = e["sw"]
    assert sw.name == "grid"
    assert sw.facts == [("axes", "k (3 values)"), ("points", "2")]
    assert sw.warnings == ["1 incomplete point", "2 points failed or were invalid: see "
                                                 "failures.csv"]
    assert [name for name, _ in sw.tables] == ["tables/iae.csv", "failures.csv"]
    sw2 = e["sw2"]
    assert sw2.name == "sw2" and sw2.warnings == ["1 incomplete point"]
    assert sw2.facts == [("axes", ""), ("points", "0")]
    m = e["mc"]
    assert m.facts == [("realisations", "4"), ("base seed", "7"), ("diverged", "a 1 of 4")]
    assert m.tables == [] and m.manifest is not None
    tu = e["tu"]
    assert tu.facts == [("best trial", "0 (best.yaml)")]
    assert [name for name, _ in tu.tables] == ["trials.csv"]


def test_one_failed_point_is_said_in_the_singular(tmp_path):
    sweep = tmp_path / "sw"
    sweep.mkdir()
    (sweep / "sweep.json").write_text(json.dumps({"incomplete_points": ["a", "b"]}))
    (sweep / "failures.csv").write_text("point,error\np1,boom\n")
    (e,) = report.build_entries(tmp_path)
    assert e.warnings == ["2 incomplete points", "1 point failed or was invalid: see "
                                                 "failures.csv"]


def test_anchor_and_page_of_the_top_folder():
    e = report.Entry(kind="run", name="x", folder=".")
    assert e.anchor == "_top" and e.page == "_report/_top.html"
    e = report.Entry(kind="run", name="x", folder="a/b")
    assert e.anchor == "a/b" and e.page == "_report/a/b.html"


def test_render_is_the_index(tmp_path):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "metrics.csv").write_text(METRICS)
    entries = report.build_entries(tmp_path)
    assert report.render(tmp_path, entries) == report.render_index(tmp_path, entries)
    assert "1 run" in report.render(tmp_path, entries)


def test_only_pages_the_report_wrote_are_replaced(tmp_path):
    page = tmp_path / "index.html"
    page.write_text("<html>someone's page</html>")
    with pytest.raises(InputError) as exc:
        report._check_replaceable(page)
    assert _message(exc) == ("is not a page smcsq report wrote, so it is not replaced; move it "
                             "away or report on another folder", str(page))
    page.write_text(f"<html>{report.GENERATOR}</html>")
    report._check_replaceable(page)
    page.write_text("<html><title>smcsq results: old</title></html>")  # before the tag
    report._check_replaceable(page)
    report._check_replaceable(tmp_path / "missing.html")
    os.mkfifo(tmp_path / "fifo.html")
    with pytest.raises(InputError):
        report._check_replaceable(tmp_path / "fifo.html")  # not waited for, not replaced
    link = tmp_path / "link.html"
    link.symlink_to(page)
    assert not report._ours(link)


def test_the_page_folders_are_made_one_by_one_never_through_a_link(tmp_path):
    root = tmp_path
    report._page_folder(root, root / "_report" / "a" / "b" / "c.html")
    assert (root / "_report" / "a" / "b").is_dir()
    (root / "_report" / "x").write_text("a file")
    with pytest.raises(InputError) as exc:
        report._page_folder(root, root / "_report" / "x" / "p.html")
    assert _message(exc) == ("is not a folder of the report's pages (a link or a file), so "
                             "nothing is written into it; move it away",
                             str(root / "_report" / "x"))
    (root / "_report" / "l").symlink_to(tmp_path / "_report" / "a")
    with pytest.raises(InputError) as exc:
        report._page_folder(root, root / "_report" / "l" / "p.html")
    assert _message(exc)[1] == str(root / "_report" / "l")


def test_stale_pages_go_with_their_empty_folders_the_rest_stays(tmp_path):
    root = tmp_path
    pages = root / "_report"
    (pages / "a" / "b").mkdir(parents=True)
    (pages / "c").mkdir()
    ours = f"<html>{report.GENERATOR}</html>"
    (pages / "a" / "b" / "old.html").write_text(ours)
    (pages / "a" / "keep.html").write_text(ours)
    (pages / "c" / "mine.html").write_text("a person's page")
    (pages / "c" / "old.txt").write_text(ours)
    report._remove_stale(root, {pages / "a" / "keep.html"})
    assert not (pages / "a" / "b").exists()
    assert (pages / "a" / "keep.html").exists()
    assert (pages / "c" / "mine.html").exists() and (pages / "c" / "old.txt").exists()
    assert pages.is_dir()
    report._remove_stale(root, set())  # all ours gone: the top folder stays
    assert pages.is_dir() and not (pages / "a").exists()
    report._remove_stale(tmp_path / "none", set())  # nothing there: nothing to do


def test_stale_pages_are_not_looked_for_through_a_link(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "old.html").write_text(f"<html>{report.GENERATOR}</html>")
    root = tmp_path / "res"
    root.mkdir()
    (root / "_report").symlink_to(elsewhere)
    report._remove_stale(root, set())
    assert (elsewhere / "old.html").exists()


def test_write_report_refusals(tmp_path):
    with pytest.raises(InputError) as exc:
        report.write_report(tmp_path / "nope")
    assert _message(exc)[0] == "is not a folder (give the results folder to report on)"
    (tmp_path / "_report").write_text("a file")
    with pytest.raises(InputError) as exc:
        report.write_report(tmp_path)
    assert _message(exc) == ("is not the report's folder of pages, so it is not written "
                             "into; move it away", str(tmp_path / "_report"))
    (tmp_path / "_report").unlink()
    (tmp_path / "_report").symlink_to(tmp_path)
    with pytest.raises(InputError):
        report.write_report(tmp_path)
    assert not (tmp_path / "index.html").exists()


def test_write_report_writes_the_index_and_a_page_per_study(tmp_path):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "metrics.csv").write_text(METRICS)
    target, n = report.write_report(tmp_path)
    assert target == tmp_path / "index.html" and n == 1
    assert report._ours(target) and report._ours(tmp_path / "_report" / "r.html")
    stale = tmp_path / "_report" / "gone.html"
    stale.write_text(f"<html>{report.GENERATOR}</html>")
    assert report.write_report(tmp_path) == (target, 1)
    assert not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["_report", "index.html", "r"]


def test_write_report_refuses_text_utf8_cannot_hold(tmp_path):
    # a folder name that is not UTF-8 (byte 0x80) reads as a lone surrogate
    os.mkdir(os.fsencode(tmp_path) + b"/r\x80")
    run = tmp_path / "r\udc80"
    (run / "metrics.csv").write_text(METRICS)
    with pytest.raises(InputError) as exc:
        report.write_report(tmp_path)
    message, file = _message(exc)
    assert message == ("cannot write the page: its text holds '\\udc80', which UTF-8 cannot "
                       "hold")
    assert file == str(tmp_path / "_report" / "r\udc80.html")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r\udc80"]  # nothing written


def test_a_top_folder_study(tmp_path):
    (tmp_path / "metrics.csv").write_text(METRICS)
    target, n = report.write_report(tmp_path)
    assert n == 1 and (tmp_path / "_report" / "_top.html").is_file()
    assert Path(target).read_text().count('<tr class="study"') == 1
