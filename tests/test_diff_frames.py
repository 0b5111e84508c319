"""diff_frames line by line: every kind of difference of a tidy table (columns on one
side, keys repeated on either side, a changed cell, missing and extra rows) reported word
for word in reference row order, the first ``max_lines`` of them for every limit while the
counts stay whole, which tables are tidy, missing key cells matched as keys, and empty
tables (the mutation survivors of files/diff.py's diff_frames)."""

from __future__ import annotations

import pandas as pd
import pytest

from smcsq.files.diff import diff_frames

A = pd.DataFrame({"controller": ["p", "p", "s", "s", "s", "q"],
                  "metric": ["rms", "iae", "rms", "rms", "iae", "rms"],
                  "value": [1.0, 2.0, 3.0, 3.5, 4.0, 9.0],
                  "only_a": [0] * 6, "only_a2": [1] * 6})
B = pd.DataFrame({"controller": ["p", "p", "p", "s", "s", "r"],
                  "metric": ["rms", "iae", "iae", "rms", "iae", "rms"],
                  "value": [1.0, 2.5, 2.0, 3.0, 4.0, 7.0], "only_b": [1] * 6})
# Worked out by hand: two columns only in A, one only in B; (s, rms) twice in A and
# (p, iae) twice in B (ambiguous: their rows are labelled with the occurrence); rows
# matched by (key, occurrence): (p, iae) #0 differs (2.0 -> 2.5), (s, rms) #1 and (q, rms)
# have no partner in B, (p, iae) #1 and (r, rms) none in A.
EXPECTED = [
    "missing column 'only_a' (in A only)",
    "missing column 'only_a2' (in A only)",
    "extra column 'only_b' (in B only)",
    "ambiguous key controller=s metric=rms: 2 rows in A",
    "ambiguous key controller=p metric=iae: 2 rows in B",
    "controller=p metric=iae #0: 2.0000 -> 2.5000 (abs 5.0e-01, rel 2.5e-01)",
    "missing row controller=s metric=rms #1 (value=3.5)",
    "missing row controller=q metric=rms (value=9.0)",
    "extra row controller=p metric=iae #1 (value=2.0)",
    "extra row controller=r metric=rms (value=7.0)",
]


def test_every_difference_of_a_tidy_table_word_for_word():
    d = diff_frames(A, B, rtol=1e-9, atol=0.0, name="t.csv")
    assert list(d.differences) == [f"t.csv: {line}" for line in EXPECTED]
    assert (d.n_differences, d.n_changed_cells, d.n_missing_rows, d.n_extra_rows,
            d.n_rows_compared) == (10, 1, 2, 2, 4)
    assert d.summary() == ("t.csv: 10 differences in 4 matched rows (changed cells 1, "
                           "missing rows 2, extra rows 2, column/key problems 5)")


@pytest.mark.parametrize("max_lines", range(len(EXPECTED) + 2))
def test_the_first_max_lines_differences_and_all_the_counts(max_lines):
    d = diff_frames(A, B, rtol=1e-9, atol=0.0, max_lines=max_lines)
    assert list(d.differences) == EXPECTED[:max_lines]
    assert d.n_differences == 10 and d.n_missing_rows == 2 and d.n_extra_rows == 2


def test_negative_max_lines_formats_nothing():
    d = diff_frames(A, B, rtol=1e-9, atol=0.0, max_lines=-3)
    assert d.differences == () and d.n_differences == 10


@pytest.mark.parametrize("side", ["a", "b"])
def test_a_value_column_on_one_side_makes_the_table_tidy(side):
    """With ``value`` on one side only, the table is still tidy: every common column is
    a key, so a changed ``x`` is a row missing and a row extra, not a changed cell."""
    a = pd.DataFrame({"controller": ["p", "s"], "x": [1.0, 2.0]})
    b = pd.DataFrame({"controller": ["p", "s"], "x": [1.0, 2.5]})
    if side == "a":
        a["value"] = [0.0, 0.0]
    else:
        b["value"] = [0.0, 0.0]
    d = diff_frames(a, b, rtol=1e-9, atol=0.0)
    where = "missing column 'value' (in A only)" if side == "a" else \
        "extra column 'value' (in B only)"
    assert list(d.differences) == [where, "missing row controller=s x=2.0",
                                   "extra row controller=s x=2.5"]
    assert (d.n_changed_cells, d.n_missing_rows, d.n_extra_rows) == (0, 1, 1)


def test_without_a_value_column_numbers_are_compared_as_cells():
    a = pd.DataFrame({"controller": ["p", "s"], "x": [1.0, 2.0]})
    b = pd.DataFrame({"controller": ["p", "s"], "x": [1.0, 2.5]})
    d = diff_frames(a, b, rtol=1e-9, atol=0.0)
    assert list(d.differences) == [
        "controller=s #0 column x: 2.0000 -> 2.5000 (abs 5.0e-01, rel 2.5e-01)"]


def test_missing_key_cells_are_a_key_like_any_other():
    a = pd.DataFrame({"controller": ["p", None, "s"], "metric": ["rms", "rms", None],
                      "value": [1.0, 2.0, 3.0]})
    b = a.copy()
    assert diff_frames(a, b, rtol=0.0, atol=0.0).same
    b.loc[1, "value"] = 2.5
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    (line,) = d.differences  # the row with the missing controller, matched by its key
    assert line.startswith("controller=") and line.endswith(
        " metric=rms: 2.0000 -> 2.5000 (abs 5.0e-01, rel 2.5e-01)")
    assert d.n_rows_compared == 3


@pytest.mark.parametrize("empty", ["a", "b", "both"])
def test_empty_tables(empty):
    full = pd.DataFrame({"controller": ["p"], "metric": ["rms"], "value": [1.0]})
    a = full.iloc[:0] if empty in ("a", "both") else full
    b = full.iloc[:0] if empty in ("b", "both") else full
    d = diff_frames(a, b, rtol=0.0, atol=0.0)
    expected = {"a": ["extra row controller=p metric=rms (value=1.0)"],
                "b": ["missing row controller=p metric=rms (value=1.0)"], "both": []}[empty]
    assert list(d.differences) == expected
    assert d.n_differences == len(expected) and d.n_rows_compared == 0


def test_a_key_three_times_is_one_ambiguous_line():
    a = pd.DataFrame({"controller": ["p", "p", "p"], "value": [1.0, 2.0, 3.0]})
    d = diff_frames(a, a.copy(), rtol=0.0, atol=0.0)
    assert list(d.differences) == ["ambiguous key controller=p: 3 rows in A",
                                   "ambiguous key controller=p: 3 rows in B"]
    assert d.n_differences == 2 and d.n_rows_compared == 3
