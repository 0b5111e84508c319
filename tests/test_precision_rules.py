"""The comparison behind kept result files (smcsq.files.precision), rule by rule on small
hand-written tables: how rows are keyed (the value column of a tidy table, else the
columns that are not all numbers, with a counter among equal keys), what each kind of
difference is reported as, the limit on the report, and when a previous file is kept."""

from __future__ import annotations

import os
from types import SimpleNamespace

import pytest

from smcsq.files.precision import (
    ATOL,
    RTOL,
    SWITCHING_ATOL,
    SWITCHING_RTOL,
    changed_cells,
    install,
    keep_if_unchanged,
    metrics_tolerance,
    switching_controllers,
    tolerance_for,
)

EXACT = (0.0, 0.0)


def tables(tmp_path, a, b):
    pa, pb = tmp_path / "previous.csv", tmp_path / "new.csv"
    pa.write_bytes(a.encode())
    pb.write_bytes(b.encode())
    return pa, pb


def test_headers_and_empty_files(tmp_path):
    assert changed_cells(*tables(tmp_path, "", "a,b\n"), EXACT) == ["header [] -> ['a', 'b']"]
    assert changed_cells(*tables(tmp_path, "a,b\n", ""), EXACT) == ["header ['a', 'b'] -> []"]
    assert changed_cells(*tables(tmp_path, "a,b\n1,2\n", "a,c\n1,2\n"), EXACT) == [
        "header ['a', 'b'] -> ['a', 'c']"]


def test_rows_with_equal_keys_meet_in_order(tmp_path):
    # A time series: the i-th row of controller x meets the i-th; the third differs.
    head = "controller,t,y\n"
    a = head + "x,0.0,1.0\nx,0.1,2.0\nx,0.2,3.0\n"
    b = head + "x,0.0,1.0\nx,0.1,2.0\nx,0.2,3.5\n"
    assert changed_cells(*tables(tmp_path, a, b), EXACT) == ["row ['x'], y: 3.0 -> 3.5"]
    assert changed_cells(*tables(tmp_path, a, a), EXACT) == []
    # A difference in an earlier row of the series is found too (each row is compared,
    # not only the last of its key).
    c = head + "x,0.0,1.5\nx,0.1,2.0\nx,0.2,3.0\n"
    assert changed_cells(*tables(tmp_path, a, c), EXACT) == ["row ['x'], y: 1.0 -> 1.5"]


def test_a_tidy_tables_numeric_keys_stay_keys(tmp_path):
    # With a value column only it is compared: a realisation number is part of the key.
    head = "realisation,controller,metric,value\n"
    a, b = head + "1,x,rms,0.5\n", head + "2,x,rms,0.5\n"
    assert sorted(changed_cells(*tables(tmp_path, a, b), EXACT)) == [
        "row ['1', 'x', 'rms'] only in previous.csv", "row ['2', 'x', 'rms'] only in new.csv"]


def test_a_column_with_one_text_cell_is_a_key(tmp_path):
    # Column k holds a text in its first row: it is a key column, not a number.
    head = "k,v\n"
    a, b = head + "first,1\n2,1\n3,1\n", head + "first,1\n2,1\n4,1\n"
    assert sorted(changed_cells(*tables(tmp_path, a, b), EXACT)) == [
        "row ['3'] only in previous.csv", "row ['4'] only in new.csv"]


def test_ragged_rows_and_every_difference_is_reported(tmp_path):
    head = "name,kind,v\n"
    a = head + "p,a,1\nq,a,1\nr,a,1\ns,a,1\nt,a,1\n"
    b = head + "p,a,2\nq,a\nr,a,2\nt,a,2\nu,a,1\n"
    out = changed_cells(*tables(tmp_path, a, b), EXACT)
    assert sorted(out) == sorted([
        "row ['s', 'a'] only in previous.csv", "row ['u', 'a'] only in new.csv",
        "row ['p', 'a'], v: 1 -> 2", "row ['q', 'a']: 3 cells -> 2 cells",
        "row ['r', 'a'], v: 1 -> 2", "row ['t', 'a'], v: 1 -> 2"])
    # A short row in the previous file: its column is no number column, so a key.
    a = head + "p,a,1\nq,a\n"
    assert sorted(changed_cells(*tables(tmp_path, a, head + "p,a,1\nq,a,1\n"), EXACT)) == [
        "row ['q', 'a', '1'] only in new.csv", "row ['q', 'a'] only in previous.csv"]


def test_a_row_left_out_of_the_comparison_does_not_stop_it(tmp_path):
    head = "scenario,controller,variable,metric,value,unit\n"
    a = head + "s,sign,x,chattering,1.0,N/s\ns,lqr,x,rms_error,1.0,m\n"
    b = head + "s,sign,x,chattering,9.0,N/s\ns,lqr,x,rms_error,2.0,m\n"
    rule = metrics_tolerance("s", switching={"sign"})
    assert changed_cells(*tables(tmp_path, a, b), rule) == [
        "row ['s', 'lqr', 'x', 'rms_error', 'm'], value: 1.0 -> 2.0"]


def test_a_cell_with_a_line_break_is_compared_as_written(tmp_path):
    a = 'k,v\n"x\r\ny",1\n'
    b = 'k,v\n"x\ny",1\n'
    assert sorted(changed_cells(*tables(tmp_path, a, b), EXACT)) == [
        "row ['x\\ny'] only in new.csv", "row ['x\\r\\ny'] only in previous.csv"]


def test_the_report_stops_at_the_limit(tmp_path):
    head = "k,v\n"
    a = head + "".join(f"r{i},1\n" for i in range(30))
    b = head + "".join(f"r{i},2\n" for i in range(30))
    pa, pb = tables(tmp_path, a, b)
    assert len(changed_cells(pa, pb, EXACT)) == 20
    assert len(changed_cells(pa, pb, EXACT, limit=3)) == 3


def test_a_previous_file_is_kept_only_when_it_is_a_readable_agreeing_file(tmp_path):
    head = "k,v\n"
    same, other = head + "a,1.0\n", head + "a,2.0\n"
    prev, new = tables(tmp_path, same, same)
    assert keep_if_unchanged(new, prev, EXACT)
    assert not keep_if_unchanged(new, tmp_path / "missing.csv", EXACT)
    link = tmp_path / "link.csv"
    os.symlink(prev, link)
    assert not keep_if_unchanged(new, link, EXACT)  # a symlink is not used
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"k,v\n\xff\xfe,1\n")
    assert not keep_if_unchanged(new, bad, EXACT)
    # install: an agreeing file stays (and the new one goes), a changed one is replaced.
    tmp = tmp_path / "tmp.csv"
    tmp.write_text(same)
    dest = tmp_path / "dest.csv"
    dest.write_bytes(b"k,v\r\na,1.0\r\n")  # the same table in other bytes: kept
    install(tmp, dest, EXACT)
    assert not tmp.exists() and dest.read_bytes() == b"k,v\r\na,1.0\r\n"
    tmp.write_text(other)
    install(tmp, dest, EXACT)
    assert not tmp.exists() and dest.read_text() == other


def test_which_rows_and_controllers_are_loose():
    rule = metrics_tolerance("unknown_scenario", switching={"sign"})
    assert rule(["s", "sign", "x", "rms_error", "1.0"]) == (SWITCHING_RTOL, SWITCHING_ATOL)
    assert rule(["s", "sign", "x", "rms_error"]) == (SWITCHING_RTOL, SWITCHING_ATOL)
    assert rule(["s", "sign", "x", "chattering", "1.0"]) is None
    assert rule(["s", "sign", "x"]) == (RTOL, ATOL)  # too short to name a metric
    assert rule(["s", "lqr", "x", "chattering", "1.0"]) == (RTOL, ATOL)

    def controller(name, function=None, eta=1.0):
        reaching = None if function is None else SimpleNamespace(function=function, eta=eta)
        return SimpleNamespace(name=name, reaching=reaching)

    assert switching_controllers([
        controller("a", "sign", 0.5), controller("b", "sat"), controller("c", "sign", 0.0),
        controller("d"), controller("e", "tanh", 2.0), controller("f", "sign", 2.0)]) == {
        "a", "f"}


@pytest.mark.parametrize("path", ["metrics.csv", "x/metrics.csv", "x/y/metrics.csv"])
def test_an_unknown_folder_has_the_default_precision(path):
    assert tolerance_for(path) == (RTOL, ATOL)


def test_the_files_are_read_as_utf_8_under_an_ascii_locale(tmp_path):
    # The writers write UTF-8, and a matrix plant's units may be any text ("°/s"): the
    # comparison reads UTF-8 under an ASCII locale too (C without the UTF-8 coercion of
    # PEP 538/540, where open's default encoding is ASCII), in a fresh interpreter.
    import subprocess
    import sys
    from pathlib import Path

    head = "scenario,controller,variable,metric,unit,value\n"
    pa, pb = tables(tmp_path, head + "s,lqr,q,rms_error,°/s,1.0\n",
                    head + "s,lqr,q,rms_error,°/s,2.0\n")
    import smcsq
    from smcsq.files.precision import changed_cells

    # here first (the same report under this process's locale; and mutation testing maps
    # the functions this test reaches in its own process only)
    expected = ["row ['s', 'lqr', 'q', 'rms_error', '°/s'], value: 1.0 -> 2.0"]
    assert changed_cells(pa, pb, (0.0, 0.0)) == expected
    # the smcsq this test imported (under mutation testing, the mutated copy, whose
    # active mutant the child inherits through the environment)
    src = Path(smcsq.__file__).resolve().parents[1]
    code = ("import sys, locale; from pathlib import Path; "
            "from smcsq.files.precision import changed_cells; "
            "print(locale.getpreferredencoding(False)); "
            "print(changed_cells(Path(sys.argv[1]), Path(sys.argv[2]), (0.0, 0.0)))")
    env = {**os.environ, "LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0",
           "PYTHONIOENCODING": "utf-8",  # its report printed (open's default untouched)
           "PYTHONPATH": os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", code, str(pa), str(pb)], env=env,
                         capture_output=True, text=True, encoding="utf-8", timeout=60)
    assert run.returncode == 0, run.stderr
    encoding, report = run.stdout.splitlines()
    assert encoding.lower() in ("ansi_x3.4-1968", "ascii")  # the locale is not UTF-8
    assert report == "[\"row ['s', 'lqr', 'q', 'rms_error', '°/s'], value: 1.0 -> 2.0\"]"
