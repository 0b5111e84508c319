"""smcsq.files.diff piece by piece: the JSON walk (every field counted, each difference's
line word for word, records matched by key, numbers within tolerance, booleans never
numbers), the field paths and shortened values, the pandas parser flag, the cells of
text columns and the summaries; diff_frames' tidy tables (a value column on either side),
its line budget and counts, NaN and ambiguous keys, empty tables and int64 extremes (the
mutation survivors of mutation/results/diff.json)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from smcsq.base.errors import InputError
from smcsq.files import diff
from smcsq.files.diff import FileDiff, _JsonDiff, _same_leaf, diff_frames, diff_json


def _walk(a, b, rtol=1e-9, atol=0.0, max_lines=1000) -> _JsonDiff:
    w = _JsonDiff("m.json", rtol, atol, max_lines)
    w.walk(a, b)
    return w


def _lines(w: _JsonDiff) -> list[str]:
    return [line.removeprefix("m.json: ") for line in w.lines]


# --- leaves and paths ---------------------------------------------------------------------

@pytest.mark.parametrize("x, y, same", [
    (True, True, True), (False, False, True), (True, False, False), (True, 1, False),
    (1, True, False), (0, False, False), (1.0, True, False),
    (1, 1, True), (1, 1.0, True), (1.0, 1.0 + 1e-12, True), (1.0, 1.0 + 1e-6, False),
    (10 ** 400, 10 ** 400, True), (10 ** 400, 10 ** 400 + 1, False), (10 ** 400, 1.0, False),
    (1.0, 10 ** 400, False),
    (math.inf, math.inf, True), (math.inf, -math.inf, False), (-math.inf, -math.inf, True),
    (math.inf, 1e308, False), (1e308, math.inf, False),
    (math.nan, math.nan, True), (math.nan, 1.0, False), (1.0, math.nan, False),
    (math.nan, math.inf, False),
    ("a", "a", True), ("a", "b", False), ("1", 1, False), (None, None, True), (None, 0, False),
    (0, None, False), ([1], [1], True), ({"a": 1}, {"a": 1}, True),
])
def test_same_leaf(x, y, same):
    assert _same_leaf(x, y, 1e-9, 0.0) is same


def test_same_leaf_tolerance_is_relative_to_the_reference_plus_absolute():
    assert _same_leaf(100.0, 100.5, 0.005, 0.0)  # |d| = 0.5 <= 0.005 * 100
    assert not _same_leaf(100.0, 100.6, 0.005, 0.0)
    assert not _same_leaf(0.0, 1e-3, 0.5, 0.0)  # relative to a, which is 0
    assert _same_leaf(0.0, 1e-3, 0.0, 1e-3)
    assert not _same_leaf(0.0, 1.1e-3, 0.0, 1e-3)
    assert _same_leaf(-100.0, -100.5, 0.005, 0.0)  # |a|, not a


def test_where_key_part_and_short():
    assert diff._where(()) == "<root>"
    assert diff._where((".a", "[0]", ".b")) == "a[0].b"
    assert diff._where((".Xa", ".X")) == "Xa.X"  # only the leading dot goes
    assert diff._where(("[0]",)) == "[0]"
    assert diff._key_part("gamma_2") == ".gamma_2"
    assert diff._key_part("a.b") == '["a.b"]'
    assert diff._key_part("x[0]") == '["x[0]"]'
    assert diff._key_part("2x") == '["2x"]'
    assert diff._key_part("") == '[""]'
    assert diff._short(1.5) == "1.5" and diff._short("s") == "'s'" and diff._short(None) == "None"
    assert diff._short({"a": [1, 2]}) == '{"a": [1, 2]}'
    assert diff._short([True, None]) == "[true, null]"
    long = "x" * 100
    assert diff._short(long) == "'" + "x" * 76 + "..."
    assert len(diff._short(long)) == 80
    assert diff._short("y" * 78) == "'" + "y" * 78 + "'"  # 80 characters: kept whole
    assert diff._short(list(range(40))) == json.dumps(list(range(40)))[:77] + "..."


def test_leaves_in_key_order():
    value = {"b": [1, {"c": 2, "a": []}], "a": {}, "c": [3, 4, 5]}
    leaves = list(diff._leaves(value, (".top",)))
    assert leaves == [((".top", ".a"), {}), ((".top", ".b", "[0]"), 1),
                      ((".top", ".b", "[1]", ".a"), []), ((".top", ".b", "[1]", ".c"), 2),
                      ((".top", ".c", "[0]"), 3), ((".top", ".c", "[1]"), 4),
                      ((".top", ".c", "[2]"), 5)]
    assert list(diff._leaves(7, ())) == [((), 7)]


@pytest.mark.parametrize("items, key", [
    ([{"name": "a"}, {"name": "b"}], "name"),
    ([{"name": "a", "id": 1}, {"name": "a", "id": 2}], "id"),  # names repeat: next key
    ([{"name": True}, {"name": False}], None),  # booleans are no keys
    ([{"controller": 1}, {"controller": 2}], "controller"),
    ([{"label": "x", "name": 1.5}, {"label": "y", "name": 2.5}], "label"),  # floats no keys
    ([{"path": "p"}, {"x": 1}], None),  # not every record has it
    ([{"name": "a"}, 3], None), ([], None), ([1, 2], None),
    ([{"name": "a"}, {"name": "a"}], None),
    ([{"path": "a"}, {"path": "b"}], "path"),
])
def test_record_key(items, key):
    assert diff.record_key(items) == key


# --- the walk ------------------------------------------------------------------------------

def test_the_walk_counts_every_field_and_words_each_difference():
    a = {"seed": 1, "gamma": 20.0, "flag": True, "name": "x", "only_a": {"p": 1, "q": [1, 2]},
         "nested": {"k": [1.0, 2.0, 3.0], "m": {"deep": "s"}}, "empty": {}, "none": None,
         "versions": {"numpy": "1"}}
    b = {"seed": 2, "gamma": 20.0 + 1e-12, "flag": 1, "name": "x", "only_b": [True],
         "nested": {"k": [1.0, 2.5, 3.0], "m": {"deep": "t"}}, "empty": [], "none": None,
         "versions": {"numpy": "2"}}
    w = _walk(a, b)
    assert _lines(w) == [
        "empty: {} -> []",
        "flag: True -> 1",
        "nested.k[1]: 2.0 -> 2.5",
        "nested.m.deep: 's' -> 't'",
        "missing field only_a.p (in A only)",
        "missing field only_a.q[0] (in A only)",
        "missing field only_a.q[1] (in A only)",
        "extra field only_b[0] (in B only)",
        "seed: 1 -> 2",
    ]
    # fields: empty, flag, gamma, name, nested.k (3), nested.m.deep, none, only_a (3),
    # only_b (1), seed; versions is provenance
    assert w.fields == 14
    assert (w.changed, w.missing, w.extra) == (5, 3, 1)


def test_an_empty_object_or_list_is_a_field_of_its_own():
    w = _walk({"a": {}, "b": [], "c": {}}, {"a": {}, "b": [], "c": {"x": 1}})
    assert w.fields == 3 and _lines(w) == ["extra field c.x (in B only)"]
    w = _walk({"a": []}, {"a": [1]})
    assert (w.changed, w.extra) == (0, 1) and _lines(w) == ["extra field a[0] (in B only)"]
    w = _walk({"a": [{"x": 1}]}, {"a": []})
    assert (w.fields, w.missing) == (1, 1) and _lines(w) == ["missing field a[0].x (in A only)"]
    w = _walk({"a": 1}, {"a": {"b": 1}})
    assert _lines(w) == ['a: 1 -> {"b": 1}']
    w = _walk({"a": [1]}, {"a": {"b": 1}})
    assert _lines(w) == ['a: [1] -> {"b": 1}'] and w.fields == 1


def test_vectors_are_compared_element_by_element_within_tolerance():
    w = _walk({"K": [[1.0, 2.0], [3.0, 4.0]]}, {"K": [[1.0, 2.0 + 1e-12], [3.5, 4.0]]})
    assert _lines(w) == ["K[1][0]: 3.0 -> 3.5"] and w.fields == 4 and w.changed == 1
    w = _walk({"v": [1, True, "a", None]}, {"v": [1, 1, "b", None]})
    assert _lines(w) == ["v[1]: True -> 1", "v[2]: 'a' -> 'b'"]
    assert w.fields == 4
    # lists of unequal length: by position, then the rest
    w = _walk({"v": [1, 2, 3]}, {"v": [1, 5]})
    assert _lines(w) == ["v[1]: 2 -> 5", "missing field v[2] (in A only)"]
    assert (w.fields, w.changed, w.missing, w.extra) == (3, 1, 1, 0)
    w = _walk({"v": [1]}, {"v": [1, [2, 3]]})
    assert _lines(w) == ["extra field v[1][0] (in B only)", "extra field v[1][1] (in B only)"]
    assert (w.fields, w.extra) == (3, 2)


def test_records_are_matched_by_key_in_key_order():
    a = {"c": [{"name": "b", "v": 1}, {"name": "a", "v": 2}, {"name": "c", "v": 3}]}
    b = {"c": [{"name": "a", "v": 2}, {"name": "d", "v": 9}, {"name": "b", "v": 5}]}
    w = _walk(a, b)
    assert _lines(w) == ["c[name=b].v: 1 -> 5",
                         "missing field c[name=c].name (in A only)",
                         "missing field c[name=c].v (in A only)",
                         "extra field c[name=d].name (in B only)",
                         "extra field c[name=d].v (in B only)"]
    assert (w.fields, w.changed, w.missing, w.extra) == (8, 1, 2, 2)
    # one side empty: the other's records by their key
    w = _walk({"c": []}, {"c": [{"id": 2, "v": 1}, {"id": 1, "v": 0}]})
    assert _lines(w) == ["extra field c[id=1].id (in B only)",
                         "extra field c[id=1].v (in B only)",
                         "extra field c[id=2].id (in B only)",
                         "extra field c[id=2].v (in B only)"]
    w = _walk({"c": [{"id": 1}]}, {"c": []})
    assert _lines(w) == ["missing field c[id=1].id (in A only)"]


def test_records_keyed_differently_on_the_two_sides_keep_their_positions():
    a = {"c": [{"name": "x", "id": 1}, {"name": "y", "id": 2}]}
    b = {"c": [{"name": "x", "id": 1}, {"name": "x", "id": 3}]}  # names repeat in B
    w = _walk(a, b)
    assert _lines(w) == ["c[1].id: 2 -> 3", "c[1].name: 'y' -> 'x'"]
    a = {"c": [{"name": "x"}, {"name": "y"}]}
    b = {"c": [{"id": 1}, {"id": 2}]}
    w = _walk(a, b)
    assert _lines(w) == ["extra field c[0].id (in B only)",
                         "missing field c[0].name (in A only)",
                         "extra field c[1].id (in B only)",
                         "missing field c[1].name (in A only)"]


def test_integer_and_text_keys_sort_apart():
    a = {"c": [{"id": 2, "v": 0}, {"id": "a", "v": 0}, {"id": 1, "v": 0}]}
    b = {"c": [{"id": 1, "v": 0}, {"id": "a", "v": 1}, {"id": 2, "v": 1}]}
    assert _lines(_walk(a, b)) == ["c[id=2].v: 0 -> 1", "c[id=a].v: 0 -> 1"]


def test_only_top_level_provenance_is_ignored():
    w = _walk({"versions": 1, "git": "a", "plant": {"inputs": ["u1"]}},
              {"versions": 2, "git": "b", "plant": {"inputs": ["u2"]}})
    assert _lines(w) == ["plant.inputs[0]: 'u1' -> 'u2'"] and w.fields == 1
    w = _walk({"command": "x"}, {"python": "3"})
    assert w.fields == 1 and not w.lines  # two empty objects: one field, the same


def test_lines_are_capped_but_counts_complete():
    a = {f"k{i:02d}": i for i in range(30)}
    b = {f"k{i:02d}": i + 1 for i in range(30)}
    w = _walk(a, b, max_lines=4)
    assert len(w.lines) == 4 and w.changed == 30 and w.fields == 30
    assert _lines(w)[0] == "k00: 0 -> 1"
    w = _walk({"v": list(range(10))}, {"v": [x + 1 for x in range(10)]}, max_lines=3)
    assert len(w.lines) == 3 and w.changed == 10
    w = _walk({"a": [1, 2, 3, 4]}, {}, max_lines=2)
    assert len(w.lines) == 2 and w.missing == 4
    w = _walk({}, {"a": [1, 2, 3]}, max_lines=0)
    assert w.lines == [] and w.extra == 3


def test_diff_json_files(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"x": 1.0, "y": [1, 2]}))
    b.write_text(json.dumps({"x": 1.05, "y": [1, 2], "z": 0}))
    d = diff_json(a, b, rtol=0.1, atol=0.0, name="m.json")
    assert d.same is False and d.unit == "fields"
    assert (d.n_rows_compared, d.n_differences, d.n_changed_cells, d.n_missing_rows,
            d.n_extra_rows) == (4, 1, 0, 0, 1)
    assert d.differences == ("m.json: extra field z (in B only)",)
    d = diff_json(a, b, rtol=0.01, atol=0.0, name="m.json", max_lines=-5)
    assert d.differences == () and d.n_differences == 2 and d.n_changed_cells == 1
    a.write_text("[1]")
    with pytest.raises(InputError):
        diff_json(a, b, rtol=0.0, atol=0.0, name="m.json")


# --- summaries -----------------------------------------------------------------------------

def test_file_summaries_in_words():
    same = FileDiff("t.csv", (), 5, 0)
    assert same.same and same.summary() == "t.csv: identical (5 rows compared)"
    assert FileDiff("m.json", (), 3, 0, unit="fields").summary() == (
        "m.json: identical (3 fields compared)")
    one = FileDiff("t.csv", ("x",), 5, 1, n_changed_cells=1)
    assert one.summary() == ("t.csv: 1 difference in 5 matched rows (changed cells 1, missing "
                             "rows 0, extra rows 0)")
    many = FileDiff("t.csv", (), 5, 7, n_changed_cells=2, n_missing_rows=1, n_extra_rows=1)
    assert many.summary() == ("t.csv: 7 differences in 5 matched rows (changed cells 2, "
                              "missing rows 1, extra rows 1, column/key problems 3)")
    fields = FileDiff("m.json", (), 9, 4, 1, 2, 1, unit="fields")
    assert fields.summary() == ("m.json: 4 differences in 9 fields (changed 1, missing 2, "
                                "extra 1)")


def test_report_rendering():
    a = FileDiff("a.csv", (), 3, 0)
    j = FileDiff("m.json", (), 2, 0, unit="fields")
    assert diff.DiffReport((a,)).render() == "identical: 1 file, 3 rows compared"
    assert diff.DiffReport((a, j)).render() == ("identical: 2 files, 3 rows and 2 fields "
                                                "compared")
    assert diff.DiffReport(()).render() == "identical: 0 files, 0 rows compared"
    bad = FileDiff("b.csv", ("b.csv: x", "b.csv: y", "b.csv: z"), 4, 5, n_changed_cells=5)
    text = diff.DiffReport((a, bad), ("gone.csv",), ("new.csv",)).render(max_lines=2)
    assert text.splitlines() == [
        "b.csv: 5 differences in 4 matched rows (changed cells 5, missing rows 0, extra rows 0)",
        "  b.csv: x", "  b.csv: y", "  ... 3 more differences not shown",
        "missing file (in A only): gone.csv", "extra file (in B only): new.csv",
        "DIFFERENT: 1 of 2 compared files differ, 1 missing, 1 extra files (7 rows compared)"]
    assert "  b.csv: x" not in diff.DiffReport((bad,)).render(max_lines=-1)
    assert not diff.DiffReport((a,), ("x",)).same and not diff.DiffReport((a,), (), ("x",)).same


# --- tables --------------------------------------------------------------------------------

@pytest.mark.parametrize("version, flag", [("2.2.3", True), ("3.0.1", True), ("3.1.0", False),
                                           ("3.10.2", False), ("4.0.0", False),
                                           ("1.5", True), ("dev", True), ("3.x", True)])
def test_the_round_trip_flag_follows_the_pandas_version(monkeypatch, version, flag):
    monkeypatch.setattr(pd, "__version__", version)
    assert diff._needs_round_trip_flag() is flag


def test_a_word_against_a_missing_number_is_a_difference():
    # a tidy table whose values read as numbers in A and as text in B
    a = pd.DataFrame({"k": ["x", "y", "z"], "value": [1.0, math.nan, math.nan]})
    b = pd.DataFrame({"k": ["x", "y", "z"], "value": ["1.0", "oops", ""]})
    d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv")
    assert d.n_changed_cells == 1 and d.differences == ("t.csv: k=y: nan -> 'oops'",)


def test_text_cells_with_missing_values():
    a = pd.DataFrame({"k": ["x", "y", "z", "w"],
                      "value": pd.Series(["a", None, None, math.nan], dtype=object)})
    b = pd.DataFrame({"k": ["x", "y", "z", "w"],
                      "value": pd.Series(["a", None, "c", None], dtype=object)})
    d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv")
    assert d.n_changed_cells == 1  # missing equals missing (None or NaN), not a text
    assert d.differences == ("t.csv: k=z: None -> 'c'",)


def test_rows_missing_from_a_tidy_table_show_their_values_as_numbers():
    a = pd.DataFrame({"metric": ["a", "b"], "value": np.array([3, 4], dtype=np.int64)})
    b = pd.DataFrame({"metric": ["a"], "value": np.array([3], dtype=np.int64)})
    d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv")
    assert d.differences == ("t.csv: missing row metric=b (value=4)",)
    d = diff_frames(b, a, rtol=0.0, atol=0.0, name="t.csv")
    assert d.differences == ("t.csv: extra row metric=b (value=4)",)
    flags = pd.DataFrame({"metric": ["a", "b"], "value": np.array([True, False])})
    d = diff_frames(flags, flags.iloc[:1], rtol=0.0, atol=0.0, name="t.csv")
    assert d.differences == ("t.csv: missing row metric=b (value=False)",)


def test_integer_changes_are_shown_as_integers():
    a = pd.DataFrame({"k": ["x"], "v": np.array([3], dtype=np.int64)})
    b = pd.DataFrame({"k": ["x"], "v": np.array([5], dtype=np.int64)})
    d = diff_frames(a, b, rtol=0.0, atol=0.0, name="")
    assert d.differences == ("k=x #0 column v: 3 -> 5 (abs 2.0e+00, rel 6.7e-01)",)
    z = pd.DataFrame({"k": ["x"], "v": np.array([0], dtype=np.int64)})
    assert diff_frames(z, b, rtol=0.0, atol=0.0).differences == (
        "k=x #0 column v: 0 -> 5 (abs 5.0e+00)",)


def test_a_missing_key_cell_is_named_as_missing():
    for missing in (None, pd.NA):
        k = pd.Series(["x", missing], dtype=object)
        a = pd.DataFrame({"k": k, "v": [1.0, 2.0]})
        b = pd.DataFrame({"k": k, "v": [1.0, 3.0]})
        d = diff_frames(a, b, rtol=0.0, atol=0.0)
        assert d.differences == ("k=<missing> #0 column v: 2.0000 -> 3.0000 (abs 1.0e+00, "
                                 "rel 5.0e-01)",)


def test_a_bool_column_is_not_numbers():
    a = pd.DataFrame({"k": ["x"], "v": [True]})
    assert diff._kind(a["v"]) == "bool" and diff._kind(a["k"]) == "text"
    assert diff._kind(pd.Series([1.0])) == "number" and diff._kind(pd.Series([1j])) == "text"


def test_duplicated_columns_are_refused_naming_the_side():
    a = pd.DataFrame([[1, 2, 3]], columns=["x", "x", "y"])
    with pytest.raises(InputError) as exc:
        diff_frames(a, a.iloc[:, 1:], rtol=0.0, atol=0.0, name="t.csv")
    assert str(exc.value) == "t.csv: duplicated column names in A: x"
    with pytest.raises(InputError) as exc:
        diff_frames(a.iloc[:, 1:], a, rtol=0.0, atol=0.0)
    assert exc.value.problems[0].message == "duplicated column names in B: x"


@pytest.mark.parametrize("value", ["abc", None, [1], -1.0, math.inf, math.nan])
def test_a_tolerance_must_be_a_finite_number_at_least_zero(value):
    with pytest.raises(InputError) as exc:
        diff._check_tolerance("rtol", value)
    (problem,) = exc.value.problems
    assert problem.path == ("rtol",) and problem.message.startswith(
        "tolerance must be a finite number >= 0, got ")
    assert diff._check_tolerance("atol", "0.5") == 0.5
    assert diff._check_tolerance("atol", 0) == 0.0


def test_a_tree_that_cannot_be_listed_is_bad_input(tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x.csv").write_text("v\n1\n")

    def walk(root, onerror=None):
        onerror(PermissionError(13, "Permission denied", str(root)))
        return iter(())

    monkeypatch.setattr(diff.os, "walk", walk)
    with pytest.raises(InputError) as exc:
        diff.diff_results(a, b)
    assert str(exc.value) == f"{a}: cannot list files: Permission denied"


def test_linked_folders_are_listed_by_name_not_followed(tmp_path):
    root = tmp_path / "r"
    (root / "sub").mkdir(parents=True)
    (root / "sub" / "m.csv").write_text("v\n1\n")
    (root / "link").symlink_to(root / "sub")
    (root / ".hidden_link").symlink_to(root / "sub")
    found = diff._result_files(root, (), ())
    assert list(found) == ["link", "sub/m.csv"]
    assert list(diff._result_files(root, ("*.csv",), ())) == ["sub/m.csv"]
    assert list(diff._result_files(root, (), ("m.csv",))) == ["link"]
    assert list(diff._result_files(root, ("sub/*",), ())) == ["sub/m.csv"]
    assert list(diff._result_files(root, (), ("sub/*",))) == ["link"]


def test_two_trees_compare_their_csv_and_json_and_list_the_rest(tmp_path: Path):
    for side, value in (("a", 1.0), ("b", 2.0)):
        root = tmp_path / side
        root.mkdir()
        (root / "t.CSV").write_text(f"v\n{value}\n")
        (root / "m.JSON").write_text(json.dumps({"v": value}))
        (root / "fig.png").write_bytes(b"png")
    report = diff.diff_results(tmp_path / "a", tmp_path / "b", rtol=0.0, atol=0.0)
    assert [f.path for f in report.files] == ["m.JSON", "t.CSV"]
    assert [f.unit for f in report.files] == ["fields", "rows"]
    assert all(not f.same for f in report.files)
    assert not report.missing_files and not report.extra_files


# --- reading -------------------------------------------------------------------------------

def test_an_unreadable_result_csv_is_named_as_such(tmp_path):
    with pytest.raises(InputError) as exc:
        diff.read_result_csv(tmp_path / "gone.csv")
    assert str(exc.value) == f"{tmp_path / 'gone.csv'}: cannot read result CSV: it does not exist"


def test_booleans_and_text_with_blanks_stay_the_text_the_file_holds(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("flag,name,n,mixed\nTrue,a,1,True\nFalse,,2,\nTrue,NA,3,False\n")
    frame = diff.read_result_csv(path)
    assert frame["flag"].tolist() == ["True", "False", "True"]
    assert frame["name"].tolist() == ["a", "", "NA"]
    assert frame["mixed"].tolist() == ["True", "", "False"]
    assert frame["n"].tolist() == [1, 2, 3] and diff._kind(frame["n"]) == "number"


def test_the_parser_is_given_the_round_trip_flag(tmp_path, monkeypatch):
    # pandas < 3.1 parses floats exactly only with float_precision="round_trip"
    seen = []
    real = pd.read_csv

    def read_csv(*args, **kwargs):
        seen.append(kwargs.get("float_precision"))
        kwargs.pop("float_precision", None)
        return real(*args, **kwargs)

    monkeypatch.setattr(diff, "_READ_KW", {"float_precision": "round_trip"})
    monkeypatch.setattr(diff.pd, "read_csv", read_csv)
    (tmp_path / "t.csv").write_text("v\n0.1\n")
    diff.read_result_csv(tmp_path / "t.csv")
    assert seen[0] == "round_trip"


def test_a_long_column_is_typed_from_the_whole_file(tmp_path):
    # numbers for more than one of the parser's chunks, then a word: one text column,
    # not a mix of floats and strings
    n = 300_000
    path = tmp_path / "t.csv"
    path.write_text("k,v\n" + "a,1.5\n" * n + "a,word\n")
    frame = diff.read_result_csv(path)
    values = frame["v"]
    assert diff._kind(values) == "text"
    assert {type(x) for x in values} == {str}


def test_links_leaving_a_tree_are_refused(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "t.csv").write_text("v\n1\n")
    (tmp_path / "outside.csv").write_text("v\n1\n")
    (b / "t.csv").symlink_to(tmp_path / "outside.csv")
    with pytest.raises(InputError) as exc:
        diff.diff_results(a, b)
    assert exc.value.problems[0].file == str(b / "t.csv") or str(b / "t.csv") in str(exc.value)
    # a link inside the tree is read
    (b / "t.csv").unlink()
    (b / "real.csv").write_text("v\n1\n")
    (b / "t.csv").symlink_to(b / "real.csv")
    report = diff.diff_results(a, b)
    assert [f.path for f in report.files] == ["t.csv"] and report.files[0].same


def test_repeated_keys_are_refused_naming_the_first_and_counting_all(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("controller,metric,value\na,x,1\nb,y,2\na,x,3\nb,y,4\nc,z,5\n")
    with pytest.raises(InputError) as exc:
        diff.diff_results(path, path)
    assert exc.value.problems[0].message == (
        "cannot read result CSV: 4 rows share their keys (e.g. controller=a metric=x); a "
        "tidy table has one row per key")


def test_numbers_of_mixed_types_and_the_seventeenth_digit():
    assert diff._format_numbers(np.int64(3), 5.5) == "3.0000 -> 5.5000 (abs 2.5e+00, rel 8.3e-01)"
    assert diff._format_numbers(2.5, np.int64(3)) == "2.5000 -> 3.0000 (abs 5.0e-01, rel 2.0e-01)"
    x = 0.1
    y = float(np.nextafter(0.1, 1.0))
    assert diff._format_numbers(x, y) == ("0.10000000000000001 -> 0.10000000000000002 "
                                          "(abs 1.4e-17, rel 1.4e-16)")
    assert diff._format_numbers(1.0, 2.0) == "1.0000 -> 2.0000 (abs 1.0e+00, rel 1.0e+00)"
    # they differ in the 4th digit (1.234 against 1.235): one more shown
    assert diff._format_numbers(1.2345, 1.2346) == ("1.2345 -> 1.2346 (abs 1.0e-04, rel "
                                                    "8.1e-05)")
    assert diff._format_numbers(1.0000001, 1.0000002) == ("1.00000010 -> 1.00000020 (abs "
                                                          "1.0e-07, rel 1.0e-07)")
    assert diff._format_numbers(math.inf, 1.0) == "inf -> 1.0"
    assert diff._format_numbers(1.0, math.nan) == "1.0 -> nan"
    assert diff._format_numbers(0.0, 1.0) == "0.0000 -> 1.0000 (abs 1.0e+00)"
    assert diff._format_numbers(1e308, -1e308) == ("1.0000e+308 -> -1.0000e+308 (abs inf)")


def test_comparing_infinities_and_huge_numbers_raises_no_floating_point_warning():
    # smcsq writes no floating-point warning to stderr: inf - inf (invalid) and
    # 1e308 - -1e308 (overflow) are compared silently, whatever numpy's error state
    import warnings

    a = pd.DataFrame({"k": ["x", "y", "z", "w"], "v": [math.inf, 1e308, math.nan, -math.inf]})
    b = pd.DataFrame({"k": ["x", "y", "z", "w"], "v": [math.inf, -1e308, math.nan, math.inf]})
    with warnings.catch_warnings(), np.errstate(all="warn"):
        warnings.simplefilter("error")
        d = diff_frames(a, b, rtol=1e-9, atol=0.0)
    assert d.n_changed_cells == 2


def test_json_files_are_read_as_json_objects_inside_their_trees(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text("[1]")
    b.write_text("{}")
    for x, y in ((a, b), (b, a)):
        with pytest.raises(InputError) as exc:
            diff_json(x, y, rtol=0.0, atol=0.0, name="m.json")
        assert str(exc.value) == (f"{a}: cannot read JSON: it holds a list, not an object "
                                  "({...})")
    # a manifest linked from outside either tree is refused
    for side in ("a", "b"):
        ta, tb = tmp_path / f"{side}1" / "A", tmp_path / f"{side}1" / "B"
        ta.mkdir(parents=True)
        tb.mkdir()
        (tmp_path / f"{side}1" / "outside.json").write_text('{"v": 1}')
        for t in (ta, tb):
            if t.name.lower() == side:
                (t / "m.json").symlink_to(tmp_path / f"{side}1" / "outside.json")
            else:
                (t / "m.json").write_text('{"v": 1}')
        with pytest.raises(InputError) as exc:
            diff.diff_results(ta, tb)
        assert "outside" in str(exc.value) or "link" in str(exc.value), str(exc.value)


def test_a_missing_cell_against_a_value_is_a_difference_whatever_the_missing_marker():
    for missing in (None, math.nan, pd.NA):
        a = pd.DataFrame({"k": ["x", "y"], "value": pd.Series(["a", missing], dtype=object)})
        b = pd.DataFrame({"k": ["x", "y"], "value": pd.Series(["a", "c"], dtype=object)})
        for x, y in ((a, b), (b, a)):
            d = diff_frames(x, y, rtol=0.0, atol=0.0)
            assert d.n_changed_cells == 1 and d.n_differences == 1


def test_a_value_of_81_characters_is_shortened():
    assert diff._short("y" * 79) == "'" + "y" * 76 + "..."
    assert len(diff._short("y" * 79)) == 80


# --- diff_results -------------------------------------------------------------------------

def _pair(tmp_path, a_value, b_value, name="t.csv"):
    a, b = tmp_path / "A", tmp_path / "B"
    for root, v in ((a, a_value), (b, b_value)):
        root.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(f"k,v\nx,{v!r}\n")
    return a, b


def test_missing_paths_and_a_file_against_a_folder_are_named(tmp_path):
    (tmp_path / "f.csv").write_text("v\n1\n")
    (tmp_path / "d").mkdir()
    for a, b, text, file in (
            (tmp_path / "no", tmp_path / "f.csv", "reference (A) does not exist", "no"),
            (tmp_path / "f.csv", tmp_path / "no", "candidate (B) does not exist", "no"),
            (tmp_path / "f.csv", tmp_path / "d", "cannot compare a file with a directory "
             f"({tmp_path / 'd'} is a directory); give two directories or two CSV files",
             "f.csv"),
            (tmp_path / "d", tmp_path / "f.csv", "cannot compare a file with a directory "
             f"({tmp_path / 'd'} is a directory); give two directories or two CSV files",
             "f.csv")):
        with pytest.raises(InputError) as exc:
            diff.diff_results(a, b)
        assert str(exc.value) == f"{tmp_path / file}: {text}"


def test_a_fifo_given_as_a_file_is_refused_as_a_result_csv(tmp_path):
    import os

    (tmp_path / "f.csv").write_text("v\n1\n")
    os.mkfifo(tmp_path / "p.csv")
    for a, b in ((tmp_path / "p.csv", tmp_path / "f.csv"), (tmp_path / "f.csv",
                                                              tmp_path / "p.csv")):
        with pytest.raises(InputError) as exc:
            diff.diff_results(a, b)
        assert str(exc.value).startswith(f"{tmp_path / 'p.csv'}: cannot read result CSV: ")


def test_the_tolerances_given_and_the_stated_ones(tmp_path):
    # the stated precision of an unknown scenario's folder: rtol 1e-7, atol 1e-9
    a, b = _pair(tmp_path, 1.0, 1.0 + 5e-8)
    assert diff.diff_results(a, b).same  # within the stated rtol
    assert not diff.diff_results(a, b, rtol=1e-8).same  # rtol given, atol stated (1e-9)
    assert diff.diff_results(a, b, rtol=0.0, atol=1e-7).same  # both given
    assert not diff.diff_results(a, b, atol=0.0, rtol=0.0).same
    a2, b2 = _pair(tmp_path / "z", 0.0, 5e-10)
    assert diff.diff_results(a2, b2).same  # the stated atol (1e-9) at zero
    assert not diff.diff_results(a2, b2, atol=1e-10).same  # atol given, rtol stated
    assert diff.diff_results(a2 / "t.csv", b2 / "t.csv").same
    assert not diff.diff_results(a2 / "t.csv", b2 / "t.csv", atol=1e-10).same


def test_max_lines_reaches_every_file(tmp_path):
    a, b = tmp_path / "A", tmp_path / "B"
    a.mkdir()
    b.mkdir()
    for root, v in ((a, 1.0), (b, 2.0)):
        (root / "t.csv").write_text("k,v\n" + "".join(f"x{i},{v}\n" for i in range(5)))
        (root / "m.json").write_text(json.dumps({f"k{i}": v for i in range(5)}))
    report = diff.diff_results(a, b, max_lines=2)
    assert [len(f.differences) for f in report.files] == [2, 2]
    assert [f.n_differences for f in report.files] == [5, 5]
    single = diff.diff_results(a / "t.csv", b / "t.csv", max_lines=1)
    assert len(single.files[0].differences) == 1 and single.files[0].n_differences == 5


def test_a_file_missing_from_b_does_not_stop_the_comparison(tmp_path):
    a, b = tmp_path / "A", tmp_path / "B"
    a.mkdir()
    b.mkdir()
    (a / "a_gone.csv").write_text("v\n1\n")
    (a / "b.json").write_text('{"v": 1}')
    (b / "b.json").write_text('{"v": 2}')
    (a / "c.csv").write_text("v\n1\n")
    (b / "c.csv").write_text("v\n2\n")
    report = diff.diff_results(a, b)
    assert [f.path for f in report.files] == ["b.json", "c.csv"]
    assert report.missing_files == ("a_gone.csv",)
    assert not any(f.same for f in report.files)


def test_a_csv_linked_from_outside_the_reference_is_refused(tmp_path):
    a, b = tmp_path / "A", tmp_path / "B"
    a.mkdir()
    b.mkdir()
    (tmp_path / "outside.csv").write_text("v\n1\n")
    (a / "t.csv").symlink_to(tmp_path / "outside.csv")
    (b / "t.csv").write_text("v\n1\n")
    with pytest.raises(InputError) as exc:
        diff.diff_results(a, b)
    assert "outside" in str(exc.value) and str(a / "t.csv") in str(exc.value)


def test_only_keeps_every_matching_file(tmp_path):
    for name in ("a.txt", "b.csv", "c.txt", "d.csv", "e.png"):
        (tmp_path / name).write_text("v\n1\n")
    assert list(diff._result_files(tmp_path, ("*.csv",), ())) == ["b.csv", "d.csv"]
    assert list(diff._result_files(tmp_path, (), ("*.txt",))) == ["b.csv", "d.csv", "e.png"]


def test_the_report_shows_fifty_lines_per_file_by_default():
    lines = tuple(f"t.csv: line {i}" for i in range(60))
    report = diff.DiffReport((FileDiff("t.csv", lines, 60, 60, n_changed_cells=60),))
    shown = report.render().splitlines()
    assert shown[1:51] == [f"  {line}" for line in lines[:50]]
    assert shown[51] == "  ... 10 more differences not shown"


def test_json_counts_with_missing_fields(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"x": 1, "y": 2, "z": [1, 2]}))
    b.write_text(json.dumps({"x": 5, "w": 0}))
    d = diff_json(a, b, rtol=0.0, atol=0.0, name="m.json")
    assert (d.n_changed_cells, d.n_missing_rows, d.n_extra_rows) == (1, 3, 1)
    assert d.n_differences == 5 and d.n_rows_compared == 5


def test_ignore_drops_only_the_matching_files(tmp_path):
    names = [f"{i:02d}.{'txt' if i % 3 == 0 else 'csv'}" for i in range(30)]
    for name in names:
        (tmp_path / name).write_text("v\n1\n")
    kept = [n for n in sorted(names) if not n.endswith(".txt")]
    assert list(diff._result_files(tmp_path, (), ("*.txt",))) == kept
    assert list(diff._result_files(tmp_path, ("*.csv",), ())) == kept


def test_numbers_that_differ_in_the_first_digit_only_after_rounding():
    # 1.4999 and 1.5001 round apart at one digit, together at two to four: five digits
    # (the first differing precision, 1, plus one, at least five) show them
    assert diff._format_numbers(1.4999, 1.5001) == ("1.4999 -> 1.5001 (abs 2.0e-04, rel "
                                                    "1.3e-04)")


def test_no_more_line_when_every_difference_is_shown():
    lines = tuple(f"t.csv: line {i}" for i in range(3))
    report = diff.DiffReport((FileDiff("t.csv", lines, 3, 3, n_changed_cells=3),))
    assert "more differences not shown" not in report.render(max_lines=3)
    assert "  ... 1 more differences not shown" in report.render(max_lines=2)


# --- diff_frames: which table is tidy, the line budget, the counts, keys ----------------

def _frames(**columns):
    return pd.DataFrame(columns)


def test_a_table_is_tidy_when_either_side_has_a_value_column():
    # every other common column is then a key (numbers too), rows matched by key, no #n
    with_value = _frames(scenario=["s1", "s2"], t=np.array([0, 1]), value=[1.0, 2.0])
    without = _frames(scenario=["s1", "s2"], t=np.array([0, 2]))
    for a, b, column in ((with_value, without, "missing column 'value' (in A only)"),
                         (without, with_value, "extra column 'value' (in B only)")):
        d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv")
        t_a, t_b = a["t"].iat[1], b["t"].iat[1]
        assert d.differences == (f"t.csv: {column}", f"t.csv: missing row scenario=s2 t={t_a}",
                                 f"t.csv: extra row scenario=s2 t={t_b}")
        assert (d.n_differences, d.n_missing_rows, d.n_extra_rows, d.n_rows_compared) == (
            3, 1, 1, 1)


def test_the_line_budget_is_max_lines_and_the_counts_are_complete():
    a = _frames(k=list("abcde"), v=[1.0, 2.0, 3.0, 4.0, 5.0])
    b = _frames(k=list("abcde"), v=[1.5, 2.5, 3.5, 4.5, 5.5])
    for max_lines in (0, 1, 2, 4):
        d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv", max_lines=max_lines)
        assert len(d.differences) == max_lines and d.n_differences == 5
    d = diff_frames(a, b, rtol=0.0, atol=0.0, name="t.csv", max_lines=2)
    assert d.differences == ("t.csv: k=a #0 column v: 1.0000 -> 1.5000 (abs 5.0e-01, "
                             "rel 5.0e-01)",
                             "t.csv: k=b #0 column v: 2.0000 -> 2.5000 (abs 5.0e-01, "
                             "rel 2.5e-01)")
    # the budget also caps the column and ambiguous-key lines
    c = _frames(k=["x", "x"], p=[1.0, 2.0], q=[1.0, 2.0], value=[1.0, 2.0])
    d = diff_frames(c, c[["k", "value"]], rtol=0.0, atol=0.0, max_lines=1)
    assert d.differences == ("missing column 'p' (in A only)",) and d.n_differences == 4


def test_every_missing_column_missing_row_and_ambiguous_key_is_counted():
    a = _frames(k=["x", "y", "z"], p=[1.0, 2.0, 3.0], q=[1.0, 2.0, 3.0], value=[1.0, 2.0, 3.0])
    b = _frames(k=["x", "y"], value=[1.0, 2.0])
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    # two missing columns; keys k, so z is missing
    assert d.differences == ("missing column 'p' (in A only)", "missing column 'q' (in A only)",
                             "missing row k=z (value=3.0)")
    assert (d.n_differences, d.n_missing_rows, d.n_rows_compared) == (3, 1, 2)
    # ambiguous keys on both sides, after a missing column: each counted
    a = _frames(k=["x", "x", "y", "y", "y"], p=np.arange(5.0), value=np.arange(5.0))
    b = _frames(k=["x", "x", "y"], value=[0.0, 1.0, 2.0])
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    assert d.differences[:4] == ("missing column 'p' (in A only)",
                                 "ambiguous key k=x: 2 rows in A", "ambiguous key k=y: 3 rows in A",
                                 "ambiguous key k=x: 2 rows in B")
    assert d.n_differences == 1 + 2 + 1 + 2  # column, ambiguous (A 2, B 1), 2 rows of y missing
    assert d.n_missing_rows == 2 and d.n_changed_cells == 0


def test_a_missing_number_in_a_key_column_is_a_key_of_its_own():
    # a sweep axis with a blank cell (NaN): the rows still match by key
    a = _frames(metric=["m", "m", "m"], gain=[1.0, math.nan, 2.0], value=[1.0, 2.0, 3.0])
    b = _frames(metric=["m", "m", "m"], gain=[2.0, 1.0, math.nan], value=[3.0, 1.0, 2.5])
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    assert d.n_rows_compared == 3 and d.differences == (
        "metric=m gain=nan: 2.0000 -> 2.5000 (abs 5.0e-01, rel 2.5e-01)",)


def test_empty_tables_compare():
    header = _frames(metric=pd.Series([], dtype=object), value=pd.Series([], dtype=float))
    one = _frames(metric=["m"], value=[1.0])
    d = diff_frames(header, header, rtol=0.0, atol=0.0)
    assert d.same and d.n_rows_compared == 0
    d = diff_frames(header, one, rtol=0.0, atol=0.0)
    assert d.differences == ("extra row metric=m (value=1.0)",) and d.n_extra_rows == 1
    d = diff_frames(one, header, rtol=0.0, atol=0.0)
    assert d.differences == ("missing row metric=m (value=1.0)",) and d.n_missing_rows == 1
    plain = _frames(x=[1.0, 2.0])
    d = diff_frames(plain.iloc[:0], plain, rtol=0.0, atol=0.0)
    assert d.differences == ("extra row row 0", "extra row row 1")


def test_ambiguous_keys_are_named_once_per_key_and_side():
    a = _frames(k=["x", "y", "x", "x"], value=[1.0, 2.0, 3.0, 4.0])
    b = _frames(k=["x", "y", "y"], value=[1.0, 2.0, 2.0])
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    assert d.differences[:2] == ("ambiguous key k=x: 3 rows in A",
                                 "ambiguous key k=y: 2 rows in B")
    # two ambiguous keys; x #1 and x #2 missing, y #1 extra
    assert (d.n_differences, d.n_missing_rows, d.n_extra_rows) == (5, 2, 1)


def test_integers_far_apart_are_never_equal():
    # int64 columns compared as numbers (float64): no wrap-around of a - b
    big = np.array([9_000_000_000_000_000_000], dtype=np.int64)
    a, b = _frames(k=["x"], v=big), _frames(k=["x"], v=-big)
    d = diff_frames(a, b, rtol=0.1, atol=0.0)
    assert d.n_changed_cells == 1
    assert d.differences == ("k=x #0 column v: 9000000000000000000 -> -9000000000000000000 "
                             "(abs 1.8e+19, rel 2.0e+00)",)
    assert diff_frames(a, a, rtol=0.0, atol=0.0).same
