"""Numerical comparison of result files and result trees.

Used by ``smcsq diff A B`` and by the tests that compare regenerated results against
the committed golden ones (design notes, section 7). ``A`` is always the reference.

Rows of the two tables are matched by keys, not by position:

* a table with a column named ``value`` is *tidy*: every other column is a key
  (``scenario,controller,variable,metric`` and any sweep axis columns);
* otherwise the keys are the text columns plus an occurrence counter within equal key
  values, so row ``i`` of controller ``X`` in a time series is matched with row ``i`` of
  controller ``X``; a table without text columns is matched by row position.

Numbers are equal when ``|a - b| <= atol + rtol * |a|``; NaN equals NaN and an
infinity equals an infinity of the same sign. Everything else must be equal exactly.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from ..base.errors import InputError
from .precision import tolerance_for

__all__ = ["DiffReport", "FileDiff", "diff_frames", "diff_results", "read_result_csv"]

Kind = Literal["number", "bool", "text"]

#: Tokens read as NaN. Deliberately short: pandas' default list would turn text such as
#: ``NA`` or ``None`` into missing values. ``""`` is what ``DataFrame.to_csv`` writes
#: for NaN.
_NAN_TOKENS = ["", "nan", "NaN", "NAN", "-nan", "-NaN"]

#: Default cap on the difference lines a :class:`FileDiff` keeps (the count is exact).
DEFAULT_MAX_LINES = 1000


def _needs_round_trip_flag() -> bool:
    # pandas < 3.1 parses floats exactly only with float_precision="round_trip"; from 3.1
    # every mode uses the exact fast_float parser and the argument is deprecated.
    try:
        major, minor = (int(part) for part in pd.__version__.split(".")[:2])
    except ValueError:
        return True
    return (major, minor) < (3, 1)


_READ_KW: dict[str, Any] = {"float_precision": "round_trip"} if _needs_round_trip_flag() else {}


@dataclass(frozen=True)
class FileDiff:
    """Differences between one pair of tables.

    Attributes
    ----------
    path
        Relative path of the CSV inside the trees (or the file name).
    differences
        Human-readable lines, one per differing cell, row, column or ambiguous key,
        truncated to the ``max_lines`` given to :func:`diff_frames`.
    n_rows_compared
        Number of rows matched between the two tables.
    n_differences
        Total number of differences (not truncated).
    n_changed_cells, n_missing_rows, n_extra_rows
        Breakdown of ``n_differences``; the rest are column and ambiguous-key lines.
    unit
        What was compared: ``"rows"`` of a table, or ``"fields"`` of a JSON file (whose
        differences are all changed, missing or extra fields).
    """

    path: str
    differences: tuple[str, ...]
    n_rows_compared: int
    n_differences: int
    n_changed_cells: int = 0
    n_missing_rows: int = 0
    n_extra_rows: int = 0
    unit: str = "rows"

    @property
    def same(self) -> bool:
        """Whether the two tables agree within tolerance."""
        return self.n_differences == 0

    def summary(self) -> str:
        """One line: how many differences of which sort, and rows (or fields) compared."""
        if self.same:
            return f"{self.path}: identical ({self.n_rows_compared} {self.unit} compared)"
        many = f"{self.n_differences} difference{'s' if self.n_differences != 1 else ''}"
        if self.unit == "fields":
            return (f"{self.path}: {many} in "
                    f"{self.n_rows_compared} fields (changed {self.n_changed_cells}, "
                    f"missing {self.n_missing_rows}, extra {self.n_extra_rows})")
        n_other = (self.n_differences - self.n_changed_cells - self.n_missing_rows
                   - self.n_extra_rows)
        parts = [f"changed cells {self.n_changed_cells}", f"missing rows {self.n_missing_rows}",
                 f"extra rows {self.n_extra_rows}"]
        if n_other:
            parts.append(f"column/key problems {n_other}")
        return (f"{self.path}: {many} in {self.n_rows_compared} "
                f"matched rows ({', '.join(parts)})")


@dataclass(frozen=True)
class DiffReport:
    """Result of comparing two result trees (or two CSV files).

    Attributes
    ----------
    files
        One entry per file present in both trees, identical ones included.
    missing_files
        Relative paths present in ``A`` (the reference) but not in ``B``.
    extra_files
        Relative paths present in ``B`` but not in ``A``.
    """

    files: tuple[FileDiff, ...]
    missing_files: tuple[str, ...] = ()
    extra_files: tuple[str, ...] = ()

    @property
    def same(self) -> bool:
        """Whether both trees hold the same files with equal contents."""
        return (not self.missing_files and not self.extra_files
                and all(f.same for f in self.files))

    def render(self, max_lines: int = 50) -> str:
        """Text for the console.

        Parameters
        ----------
        max_lines
            Most difference lines shown per file; the counts are always complete.

        Returns
        -------
        str
            Per differing file a count line and its first ``max_lines`` differences,
            then missing and extra files and a summary line.
        """
        n_rows = sum(f.n_rows_compared for f in self.files if f.unit == "rows")
        n_fields = sum(f.n_rows_compared for f in self.files if f.unit == "fields")
        counted = f"{n_rows} rows" + (f" and {n_fields} fields" if n_fields else "")
        if self.same:
            files = f"{len(self.files)} file{'s' if len(self.files) != 1 else ''}"
            return f"identical: {files}, {counted} compared"
        out: list[str] = []
        differing = [f for f in self.files if not f.same]
        for f in differing:
            out.append(f.summary())
            shown = f.differences[:max(max_lines, 0)]
            out.extend(f"  {line}" for line in shown)
            if f.n_differences > len(shown):
                out.append(f"  ... {f.n_differences - len(shown)} more differences not shown")
        out.extend(f"missing file (in A only): {p}" for p in self.missing_files)
        out.extend(f"extra file (in B only): {p}" for p in self.extra_files)
        out.append(f"DIFFERENT: {len(differing)} of {len(self.files)} compared files differ, "
                   f"{len(self.missing_files)} missing, {len(self.extra_files)} extra files "
                   f"({counted} compared)")
        return "\n".join(out)


# ---------------------------------------------------------------------------------------
# Reading


def read_result_csv(path: str | Path, text: str | None = None) -> pd.DataFrame:
    """Read a result CSV so that every float comes back bit for bit.

    Parameters
    ----------
    path
        The CSV file (named in messages).
    text
        Its content, already read (:func:`smcsq.files.readers.read_text`); default: read
        ``path`` through the same reader.

    Returns
    -------
    pandas.DataFrame
        Numeric columns as ``int64``/``float64`` (``""``, ``nan``, ``inf``, ``-inf`` in a
        numeric column are floats); every other column keeps its text exactly, so ``""``
        or ``"NA"`` in a text column stays a string, and ``True`` stays the text it is (a
        boolean is not the number 1).

    Raises
    ------
    InputError
        When the file cannot be read or parsed as CSV.
    """
    from .readers import read_text

    path = Path(path)
    if text is None:
        text = read_text(path, what="result CSV")
    try:
        # low_memory=False: infer each column's type from the whole file, not per chunk,
        # so a large column never comes back as a mix of floats and strings.
        frame = pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=_NAN_TOKENS,
                            low_memory=False, **_READ_KW)
        # A text column's missing values were written as "" or "nan", and pandas reads
        # True/False as booleans: read those columns again as plain strings so they
        # stay what the file says.
        as_text = [i for i in range(frame.shape[1])
                   if _kind(frame.iloc[:, i]) == "bool" or (
                       _kind(frame.iloc[:, i]) != "number" and frame.iloc[:, i].isna().any())]
        if as_text:
            raw = pd.read_csv(io.StringIO(text), usecols=as_text, dtype=str,
                              keep_default_na=False)
            for j, i in enumerate(as_text):
                frame.isetitem(i, raw.iloc[:, j])
    except (OSError, ValueError) as exc:  # parser and decoding errors are ValueErrors
        raise InputError.single(f"cannot read result CSV: {exc}", file=str(path)) from exc
    return frame


# ---------------------------------------------------------------------------------------
# Comparing


def _check_tolerance(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise InputError.single(f"tolerance must be a finite number >= 0, got {value!r}",
                                path=(name,))
    return value


def _kind(column: pd.Series) -> Kind:
    dtype = column.dtype
    if pd.api.types.is_bool_dtype(dtype):
        return "bool"
    if pd.api.types.is_numeric_dtype(dtype) and not pd.api.types.is_complex_dtype(dtype):
        return "number"
    return "text"


def _as_float(column: pd.Series) -> np.ndarray:
    return column.to_numpy(dtype=np.float64, na_value=np.nan)


def _coerce_numbers(column: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """Column as floats, and where it holds something that is not a number."""
    if _kind(column) == "number":
        return _as_float(column), np.zeros(len(column), dtype=bool)
    numbers = pd.to_numeric(column.astype(object), errors="coerce")
    values = _as_float(pd.Series(numbers))
    text = column.astype(object)
    bad = np.isnan(values) & ~text.isna().to_numpy() & ~text.isin(_NAN_TOKENS).to_numpy()
    return values, bad


def _harmonise_keys(a: pd.Series, b: pd.Series) -> tuple[pd.Series, pd.Series]:
    """Give a key column the same type on both sides so that equal keys compare equal."""
    # Numbers need nothing: int64 and float64 keys meet as float64 when concatenated.
    if _kind(a) != _kind(b):
        return a.astype(object).astype(str), b.astype(object).astype(str)
    return a, b


def _cumcount(codes: np.ndarray) -> np.ndarray:
    """Occurrence number of each entry among the entries with the same code."""
    order = np.argsort(codes, kind="stable")
    ranked = codes[order]
    idx = np.arange(codes.size)
    starts = np.ones(codes.size, dtype=bool)
    starts[1:] = ranked[1:] != ranked[:-1]
    group_start = np.maximum.accumulate(np.where(starts, idx, 0))
    occ = np.empty_like(idx)
    occ[order] = idx - group_start
    return occ


def _format_key(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if value is None or value is pd.NA:
        return "<missing>"
    return str(value)


def _format_scalar(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, np.integer | np.bool_):
        return repr(value.item())
    return repr(value)


def _format_numbers(x: Any, y: Any) -> str:
    """``x -> y`` with just enough significant digits to show where they differ."""
    if isinstance(x, np.integer | int) and isinstance(y, np.integer | int):
        text = f"{int(x)} -> {int(y)}"
    else:
        fx, fy = float(x), float(y)
        if not (math.isfinite(fx) and math.isfinite(fy)):
            return f"{fx!r} -> {fy!r}"
        digits = 17
        for p in range(1, 18):
            if f"{fx:.{p}g}" != f"{fy:.{p}g}":
                digits = p
                break
        digits = min(max(digits + 1, 5), 17)
        text = f"{fx:#.{digits}g} -> {fy:#.{digits}g}"
    fx, fy = float(x), float(y)
    delta = abs(fy - fx)
    if fx != 0.0 and math.isfinite(delta):
        return f"{text} (abs {delta:.1e}, rel {delta / abs(fx):.1e})"
    return f"{text} (abs {delta:.1e})"


def _numbers_equal(va: np.ndarray, vb: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    with np.errstate(invalid="ignore", over="ignore"):
        close = np.abs(va - vb) <= atol + rtol * np.abs(va)
    finite = np.isfinite(va) & np.isfinite(vb)
    same_inf = np.isinf(va) & (va == vb)
    both_nan = np.isnan(va) & np.isnan(vb)
    return (finite & close) | same_inf | both_nan


def _objects_equal(va: np.ndarray, vb: np.ndarray) -> np.ndarray:
    na_a = np.asarray(pd.isna(va), dtype=bool)
    na_b = np.asarray(pd.isna(vb), dtype=bool)
    eq = na_a & na_b
    both = ~na_a & ~na_b
    eq[both] = np.asarray(va[both] == vb[both], dtype=bool)
    return eq


@dataclass
class _Side:
    """One table prepared for matching: its key codes and occurrence numbers."""

    frame: pd.DataFrame
    code: np.ndarray
    occ: np.ndarray


class _Labeller:
    """Turns a row position into ``scenario=... controller=...`` text, lazily."""

    def __init__(self, keys: Sequence[str], occurrence: bool, positional: bool,
                 ambiguous: set[int]) -> None:
        self.keys = list(keys)
        self.occurrence = occurrence
        self.positional = positional
        self.ambiguous = ambiguous

    def __call__(self, side: _Side, i: int) -> str:
        if self.positional:
            return f"row {int(side.occ[i])}"
        parts = [f"{k}={_format_key(side.frame[k].iat[i])}" for k in self.keys]
        if self.occurrence or int(side.code[i]) in self.ambiguous:
            parts.append(f"#{int(side.occ[i])}")
        return " ".join(parts) if parts else f"row {i}"


def diff_frames(a: pd.DataFrame, b: pd.DataFrame, *, rtol: float, atol: float, name: str = "",
                max_lines: int = DEFAULT_MAX_LINES) -> FileDiff:
    """Compare two result tables; ``a`` is the reference.

    Parameters
    ----------
    a, b
        Reference and candidate table, as read by :func:`read_result_csv`.
    rtol, atol
        Numbers are equal when ``|a - b| <= atol + rtol * |a|``.
    name
        Path shown in the report and at the start of every difference line.
    max_lines
        Most difference lines formatted; ``n_differences`` counts them all.

    Returns
    -------
    FileDiff
        The differences, in reference row order (extra rows last).

    Raises
    ------
    InputError
        For a negative or non-finite tolerance or duplicated column names.
    """
    rtol = _check_tolerance("rtol", rtol)
    atol = _check_tolerance("atol", atol)
    for label, frame in (("A", a), ("B", b)):
        if not frame.columns.is_unique:
            dup = sorted({str(c) for c in frame.columns[frame.columns.duplicated()]})
            raise InputError.single(f"duplicated column names in {label}: {', '.join(dup)}",
                                    file=name or None)
    prefix = f"{name}: " if name else ""
    budget = max(int(max_lines), 0)
    lines: list[str] = []
    n_other = 0

    def emit(text: str) -> None:
        if len(lines) < budget:
            lines.append(prefix + text)

    b_columns = set(b.columns)
    a_columns = set(a.columns)
    common = [c for c in a.columns if c in b_columns]
    for c in a.columns:
        if c not in b_columns:
            n_other += 1
            emit(f"missing column {str(c)!r} (in A only)")
    for c in b.columns:
        if c not in a_columns:
            n_other += 1
            emit(f"extra column {str(c)!r} (in B only)")

    tidy = "value" in a_columns or "value" in b_columns
    if tidy:
        keys = [c for c in common if c != "value"]
    else:
        keys = [c for c in common if "text" in (_kind(a[c]), _kind(b[c]))]
    values = [c for c in common if c not in keys]

    # Integer code per distinct key tuple, shared by both sides, then an occurrence
    # counter: the pair (code, occurrence) identifies a row uniquely on each side.
    n_a = len(a)
    if keys:
        pairs = [_harmonise_keys(a[k].reset_index(drop=True), b[k].reset_index(drop=True))
                 for k in keys]
        both = pd.concat([pd.DataFrame({k: p[0] for k, p in zip(keys, pairs, strict=True)}),
                          pd.DataFrame({k: p[1] for k, p in zip(keys, pairs, strict=True)})],
                         ignore_index=True)
        codes = both.groupby(keys, sort=False, dropna=False).ngroup().to_numpy(np.int64)
    else:
        codes = np.zeros(n_a + len(b), dtype=np.int64)
    side_a = _Side(a, codes[:n_a], _cumcount(codes[:n_a]))
    side_b = _Side(b, codes[n_a:], _cumcount(codes[n_a:]))

    ambiguous: set[int] = set()
    if tidy and keys:
        for label, side in (("A", side_a), ("B", side_b)):
            counts = np.bincount(side.code, minlength=int(codes.max(initial=-1)) + 1)
            dup_codes = np.flatnonzero(counts > 1)
            ambiguous.update(int(c) for c in dup_codes)
            n_other += dup_codes.size
            if len(lines) < budget and dup_codes.size:
                first = np.flatnonzero((side.occ == 1) & np.isin(side.code, dup_codes))
                for i in first[:budget - len(lines)]:
                    what = _Labeller(keys, False, False, set())(side, int(i))
                    emit(f"ambiguous key {what}: {counts[side.code[i]]} rows in {label}")
    labeller = _Labeller(keys, occurrence=not tidy, positional=not keys, ambiguous=ambiguous)

    width = int(max(side_a.occ.max(initial=0), side_b.occ.max(initial=0))) + 1
    full_a = side_a.code * width + side_a.occ
    full_b = side_b.code * width + side_b.occ
    _, ia, ib = np.intersect1d(full_a, full_b, assume_unique=True, return_indices=True)
    order = np.argsort(ia, kind="stable")
    ia, ib = ia[order], ib[order]
    matched_a = np.zeros(n_a, dtype=bool)
    matched_a[ia] = True
    matched_b = np.zeros(len(b), dtype=bool)
    matched_b[ib] = True
    missing = np.flatnonzero(~matched_a)
    extra = np.flatnonzero(~matched_b)

    # Differing cells per value column, as positions into the matched pairs.
    cell_hits: list[np.ndarray] = []
    raw_columns: list[tuple[np.ndarray, np.ndarray, bool]] = []
    for c in values:
        kind_a, kind_b = _kind(a[c]), _kind(b[c])
        if kind_a == kind_b == "number":
            raw_a, raw_b = a[c].to_numpy()[ia], b[c].to_numpy()[ib]
            eq = _numbers_equal(_as_float(a[c])[ia], _as_float(b[c])[ib], rtol, atol)
            numeric = True
        else:
            raw_a, raw_b = a[c].to_numpy(dtype=object)[ia], b[c].to_numpy(dtype=object)[ib]
            if {kind_a, kind_b} == {"number", "text"}:
                # A column that reads as numbers on one side only (a stray word on the
                # other): compare the cells that are numbers on both sides numerically.
                num_a, bad_a = _coerce_numbers(a[c])
                num_b, bad_b = _coerce_numbers(b[c])
                eq = (_numbers_equal(num_a[ia], num_b[ib], rtol, atol)
                      & ~bad_a[ia] & ~bad_b[ib])
            else:
                eq = _objects_equal(raw_a, raw_b)
            numeric = False
        cell_hits.append(np.flatnonzero(~eq))
        raw_columns.append((raw_a, raw_b, numeric))
    n_cells = int(sum(h.size for h in cell_hits))

    # Format only the first lines, in reference row order: cell differences and missing
    # rows interleaved, then extra rows in candidate order.
    room = budget - len(lines)
    if room > 0 and (n_cells or missing.size):
        rows = [ia[h[:room]] for h in cell_hits] + [missing[:room]]
        cols = [np.full(min(h.size, room), j) for j, h in enumerate(cell_hits)]
        cols.append(np.full(min(missing.size, room), -1))
        hit = [h[:room] for h in cell_hits] + [np.zeros(min(missing.size, room), np.int64)]
        row_all, col_all, hit_all = np.concatenate(rows), np.concatenate(cols), np.concatenate(hit)
        pick = np.lexsort((col_all, row_all))[:room]
        for row, j, h in zip(row_all[pick], col_all[pick], hit_all[pick], strict=True):
            where = labeller(side_a, int(row))
            if j < 0:
                detail = ""
                if tidy and values:
                    detail = " (" + ", ".join(f"{c}={_format_scalar(a[c].iat[row])}"
                                              for c in values) + ")"
                emit(f"missing row {where}{detail}")
                continue
            raw_a, raw_b, numeric = raw_columns[j]
            column = "" if tidy else f" column {values[j]}"
            change = (_format_numbers(raw_a[h], raw_b[h]) if numeric
                      else f"{_format_scalar(raw_a[h])} -> {_format_scalar(raw_b[h])}")
            emit(f"{where}{column}: {change}")
    for i in extra[:max(budget - len(lines), 0)]:
        detail = ""
        if tidy and values:
            detail = " (" + ", ".join(f"{c}={_format_scalar(b[c].iat[i])}" for c in values) + ")"
        emit(f"extra row {labeller(side_b, int(i))}{detail}")

    return FileDiff(
        path=name,
        differences=tuple(lines),
        n_rows_compared=int(ia.size),
        n_differences=n_other + n_cells + int(missing.size) + int(extra.size),
        n_changed_cells=n_cells,
        n_missing_rows=int(missing.size),
        n_extra_rows=int(extra.size),
    )


# Manifest fields that legitimately differ between two runs of the same experiment:
# where and with what it ran, and checksums of files that are compared themselves. Each
# is left out where a manifest (or sweep.json) has it: at the top level only, so that a
# plant's ``inputs`` or a resolved scenario's ``source`` deeper down is compared.
IGNORED_JSON_KEYS = frozenset({
    "versions", "source", "platform", "git", "command", "command_line", "argv",
    "provenance", "input_files", "input_sha256", "inputs", "file_sha256", "python",
    "metrics_kept",
})


def _result_files(root: Path, only: Sequence[str], ignore: Sequence[str]) -> dict[str, Path]:
    """Entries under ``root`` that are not folders (hidden ones skipped; linked folders
    not followed, listed by name), by relative POSIX path, kept if they match one of
    ``only`` (default: all) and none of ``ignore``."""
    from fnmatch import fnmatch

    found: list[Path] = []

    def fail(exc: OSError) -> None:
        raise InputError.single(f"cannot list files: {exc.strerror or exc}",
                                file=str(exc.filename or root))

    for dirpath, dirnames, filenames in os.walk(root, onerror=fail):
        here = Path(dirpath)
        linked = [d for d in dirnames if (here / d).is_symlink()]
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in linked)
        found += [here / f for f in filenames if not f.startswith(".")]
        found += [here / d for d in linked if not d.startswith(".")]
    out: dict[str, Path] = {}
    for p in found:
        rel = p.relative_to(root)
        name = rel.as_posix()
        if only and not any(fnmatch(name, g) or fnmatch(rel.name, g) for g in only):
            continue
        if any(fnmatch(name, g) or fnmatch(rel.name, g) for g in ignore):
            continue
        out[name] = p
    return dict(sorted(out.items()))


def check_table(path: Path, root: Path | None = None) -> str:
    """The text of a CSV, refused if its rows are ragged or its header repeats a name
    (pandas would fill or rename them silently), if it is not UTF-8, has an oversized
    field or too many columns, or is not a regular file inside ``root``
    (:mod:`smcsq.files.readers`)."""
    from .readers import csv_rows, read_text

    text = read_text(path, root=root, what="result CSV")
    for _ in csv_rows(path, text=text):
        pass
    return text


def _read_checked(path: Path, root: Path | None = None) -> pd.DataFrame:
    frame = read_result_csv(path, check_table(path, root))
    if "value" in frame.columns:
        keys = [c for c in frame.columns if c != "value"]
        dup = frame.duplicated(subset=keys, keep=False)
        if dup.any():
            first = frame[dup].iloc[0]
            what = " ".join(f"{k}={first[k]}" for k in keys)
            raise InputError.single(f"cannot read result CSV: {int(dup.sum())} rows share "
                                    f"their keys (e.g. {what}); a tidy table has one row "
                                    "per key", file=str(path))
    return frame


#: Fields that identify a record in a list of records (the first that every record
#: has, with a different value in each): such a list is compared record by record by
#: that key (``controllers[name=squaring].K``), not by position, so a record moved or
#: inserted is not a difference of every record after it.
RECORD_KEYS = ("name", "controller", "id", "label", "path")


def record_key(items: list[Any]) -> str | None:
    """The field that identifies the records of ``items``, or None (not records)."""
    if not items or not all(isinstance(v, dict) for v in items):
        return None
    for key in RECORD_KEYS:
        values = [v.get(key) for v in items]
        if all(isinstance(x, str | int) and not isinstance(x, bool) for x in values) and (
                len(set(values)) == len(values)):
            return key
    return None


_PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _where(path: tuple[str, ...]) -> str:
    return "".join(path).lstrip(".") or "<root>"


def _key_part(key: str) -> str:
    """A key in a shown path: ``.gamma``, or ``["a.b"]`` for one a dot or bracket in it
    would make ambiguous."""
    return f".{key}" if _PLAIN_KEY.fullmatch(key) else f"[{json.dumps(key)}]"


def _short(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, dict | list) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _leaves(value: Any, path: tuple[str, ...]) -> Iterator[tuple[tuple[str, ...], Any]]:
    """The fields of ``value`` in key order (an empty list or object is a field of its
    own)."""
    stack = [(path, value)]
    while stack:
        where, item = stack.pop()
        if isinstance(item, dict) and item:
            stack.extend(((*where, _key_part(k)), item[k]) for k in sorted(item, reverse=True))
        elif isinstance(item, list) and item:
            stack.extend(((*where, f"[{i}]"), item[i]) for i in range(len(item) - 1, -1, -1))
        else:
            yield where, item


def _same_leaf(x: Any, y: Any, rtol: float, atol: float) -> bool:
    """Two fields agree: booleans only with booleans (``true`` is not ``1``), numbers
    within tolerance as :func:`_numbers_equal` compares them (integers of any length
    without overflow), anything else equal in type and value."""
    tx, ty = type(x), type(y)
    if tx is bool or ty is bool:
        return tx is ty and x == y
    if tx in (int, float) and ty in (int, float):
        if x == y:  # exact, whatever the integers' size
            return True
        try:
            fx, fy = float(x), float(y)
        except OverflowError:
            return False
        if math.isinf(fx) or math.isinf(fy) or fx != fx or fy != fy:
            return fx == fy or (fx != fx and fy != fy)
        return abs(fx - fy) <= atol + rtol * abs(fx)
    return tx is ty and x == y


class _JsonDiff:
    """The walk of two JSON documents side by side (iterative: no recursion limit, no
    flattened copy of either): counts the fields, keeps the first lines."""

    def __init__(self, name: str, rtol: float, atol: float, max_lines: int):
        self.name, self.rtol, self.atol, self.max_lines = name, rtol, atol, max_lines
        self.lines: list[str] = []
        self.fields = self.changed = self.missing = self.extra = 0

    def _emit(self, text: str) -> None:
        if len(self.lines) < self.max_lines:
            self.lines.append(f"{self.name}: {text}")

    def one_side(self, value: Any, path: tuple[str, ...], side: str) -> None:
        for where, _ in _leaves(value, path):
            self.fields += 1
            if side == "A":
                self.missing += 1
                self._emit(f"missing field {_where(where)} (in A only)")
            else:
                self.extra += 1
                self._emit(f"extra field {_where(where)} (in B only)")

    def walk(self, a: dict[str, Any], b: dict[str, Any]) -> None:
        a = {k: v for k, v in a.items() if k not in IGNORED_JSON_KEYS}
        b = {k: v for k, v in b.items() if k not in IGNORED_JSON_KEYS}
        # Tasks in the order their lines appear: a pair to compare, or a value that one
        # side has alone ("A", "B"); children are pushed in reverse.
        stack: list[tuple[str, tuple[str, ...], Any, Any]] = [("pair", (), a, b)]
        while stack:
            task, path, x, y = stack.pop()
            if task != "pair":
                self.one_side(x, path, task)
            elif isinstance(x, dict) and isinstance(y, dict) and (x or y):
                stack.extend(
                    ("pair", (*path, _key_part(k)), x[k], y[k]) if k in x and k in y else
                    ("A", (*path, _key_part(k)), x[k], None) if k in x else
                    ("B", (*path, _key_part(k)), y[k], None)
                    for k in sorted(x.keys() | y.keys(), reverse=True))
            elif isinstance(x, list) and isinstance(y, list) and (x or y):
                if len(x) == len(y) and not any(isinstance(v, dict | list) for v in x) and \
                        not any(isinstance(v, dict | list) for v in y):
                    self._scalars(path, x, y)  # a vector or a matrix row: no tasks
                else:
                    stack.extend(reversed(self._pairs(path, x, y)))
            else:
                self.fields += 1
                same = (type(x) is type(y) and not x and not y
                        if isinstance(x, dict | list) or isinstance(y, dict | list)
                        else _same_leaf(x, y, self.rtol, self.atol))
                if not same:
                    self.changed += 1
                    self._emit(f"{_where(path)}: {_short(x)} -> {_short(y)}")

    def _scalars(self, path: tuple[str, ...], x: list[Any], y: list[Any]) -> None:
        self.fields += len(x)
        rtol, atol = self.rtol, self.atol
        for i, (u, v) in enumerate(zip(x, y, strict=True)):
            if not _same_leaf(u, v, rtol, atol):
                self.changed += 1
                self._emit(f"{_where((*path, f'[{i}]'))}: {_short(u)} -> {_short(v)}")

    @staticmethod
    def _pairs(path: tuple[str, ...], x: list[Any], y: list[Any]
               ) -> list[tuple[str, tuple[str, ...], Any, Any]]:
        """The tasks of two lists, in order: entries matched by record key where both
        are lists of records with the same key (sorted by it), else by position."""
        key = record_key(x) if x else record_key(y)
        if key is not None and (not x or record_key(x) == key) and (
                not y or record_key(y) == key):
            xs, ys = {r[key]: r for r in x}, {r[key]: r for r in y}
            order = sorted(xs.keys() | ys.keys(), key=lambda k: (str(type(k)), k))
            return [("pair" if k in xs and k in ys else "A" if k in xs else "B",
                     (*path, f"[{key}={k}]"), xs[k] if k in xs else ys[k], ys.get(k))
                    for k in order]
        n = min(len(x), len(y))
        return ([("pair", (*path, f"[{i}]"), x[i], y[i]) for i in range(n)]
                + [("A", (*path, f"[{i}]"), x[i], None) for i in range(n, len(x))]
                + [("B", (*path, f"[{i}]"), y[i], None) for i in range(n, len(y))])


def diff_json(a: Path, b: Path, *, rtol: float, atol: float, name: str,
              max_lines: int = DEFAULT_MAX_LINES, root_a: Path | None = None,
              root_b: Path | None = None) -> FileDiff:
    """Two JSON files (manifests): every field compared, numbers within tolerance; the
    top-level fields of :data:`IGNORED_JSON_KEYS` skipped; lists of records matched by
    their key (:func:`record_key`), other lists by position. Each file is read by
    :func:`smcsq.files.readers.json_object` (an object, strict JSON, inside its tree)."""
    from .readers import json_object

    data_a = json_object(a, what="JSON", root=root_a)
    data_b = json_object(b, what="JSON", root=root_b)
    walk = _JsonDiff(name, rtol, atol, max(int(max_lines), 0))
    walk.walk(data_a, data_b)
    n = walk.changed + walk.missing + walk.extra
    return FileDiff(path=name, differences=tuple(walk.lines), n_rows_compared=walk.fields,
                    n_differences=n, n_changed_cells=walk.changed,
                    n_missing_rows=walk.missing, n_extra_rows=walk.extra, unit="fields")


def diff_results(a: str | Path, b: str | Path, *, rtol: float | None = None,
                 atol: float | None = None,
                 only: Sequence[str] = (), ignore: Sequence[str] = (),
                 max_lines: int = DEFAULT_MAX_LINES) -> DiffReport:
    """Compare two result trees, or two CSV files, numerically.

    In trees every file counts: CSV tables are compared value by value, JSON files
    (manifests, sweep.json) field by field without :data:`IGNORED_JSON_KEYS`, and any
    other file (figures) for its presence only; a file on one side only is a
    difference.

    Parameters
    ----------
    a
        Reference: a results directory or one CSV file.
    b
        Candidate, of the same sort as ``a``.
    rtol, atol
        Numbers are equal when ``|a - b| <= atol + rtol * |a|`` (``a`` the reference).
        Either left out (None): each file's scenario's stated precision
        (:func:`smcsq.files.precision.tolerance_for`, found from the reference's path), so a
        fresh run of a committed scenario on another machine compares equal.
    only, ignore
        Glob patterns on the relative path or the file name: compare only the files
        matching one of ``only`` (default: all), none of ``ignore``. Files and
        directories whose name starts with ``.`` are skipped.
    max_lines
        Most difference lines kept per file (counts are always complete).

    Returns
    -------
    DiffReport
        ``report.same`` tells whether the trees agree; ``report.render()`` explains.

    Raises
    ------
    InputError
        For a path that does not exist, a file compared with a directory, a malformed
        CSV (ragged rows, a repeated header, repeated keys) or JSON, or a negative
        tolerance.
    """
    rtol = None if rtol is None else _check_tolerance("rtol", rtol)
    atol = None if atol is None else _check_tolerance("atol", atol)

    def tolerances(path: Path) -> tuple[float, float]:
        stated = tolerance_for(path.resolve())
        return (stated[0] if rtol is None else rtol, stated[1] if atol is None else atol)

    from .readers import check_regular

    a, b = Path(a), Path(b)
    for role, p in (("reference (A)", a), ("candidate (B)", b)):
        if not os.path.lexists(p):
            raise InputError.single(f"{role} does not exist", file=str(p))
    if a.is_dir() != b.is_dir():
        file_side, dir_side = (a, b) if b.is_dir() else (b, a)
        raise InputError.single(
            f"cannot compare a file with a directory ({dir_side} is a directory); "
            "give two directories or two CSV files", file=str(file_side))

    if not a.is_dir():
        for p in (a, b):  # a FIFO or /dev/zero: refused before anything is read
            check_regular(p, what="result CSV")
        frame_a, frame_b = _read_checked(a), _read_checked(b)
        r, t = tolerances(a)
        return DiffReport(files=(diff_frames(frame_a, frame_b, rtol=r, atol=t,
                                             name=a.name, max_lines=max_lines),))

    files_a, files_b = _result_files(a, only, ignore), _result_files(b, only, ignore)
    diffs = []
    for rel, path_a in files_a.items():
        if rel not in files_b:
            continue
        suffix = path_a.suffix.lower()
        r, t = tolerances(path_a)
        if suffix == ".csv":
            diffs.append(diff_frames(_read_checked(path_a, a), _read_checked(files_b[rel], b),
                                     rtol=r, atol=t, name=rel, max_lines=max_lines))
        elif suffix == ".json":
            diffs.append(diff_json(path_a, files_b[rel], rtol=r, atol=t, name=rel,
                                   max_lines=max_lines, root_a=a, root_b=b))
    return DiffReport(
        files=tuple(diffs),
        missing_files=tuple(rel for rel in files_a if rel not in files_b),
        extra_files=tuple(rel for rel in files_b if rel not in files_a),
    )
