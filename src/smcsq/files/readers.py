"""The one door through which smcsq reads a file: scenario, sweep and tune YAML, plant
files, result CSV and JSON (``compare``, ``report``, ``diff``), the manifests a rerun or
``--resume`` looks at.

Whoever wrote the file -- another program, a person, a crash, someone who planted a link
in a shared results folder -- every read goes through the same checks, and every failure
becomes an :class:`~smcsq.base.errors.InputError` naming the file (exit status 2, no
traceback):

* **a regular file only**: a FIFO would block the command forever, a device
  (``/dev/zero``) is endless, a folder is not a file; the type is checked on the
  ``stat`` before anything is opened, and again on the open descriptor (opened
  non-blocking, so a file swapped for a FIFO in between cannot block);
* **symbolic links**: followed for the files a user names (a scenario, a plant file),
  but inside a tree being read (``root``: a results folder given to ``report``,
  ``compare`` or ``diff``, a run or sweep folder a rerun inspects) only where the link
  resolves inside that tree, so that no content from outside it reaches a page, a table
  or a comparison;
* **a size cap checked before reading**, and reading stops one byte past it, so that
  memory stays bounded whatever the file claims: :data:`MAX_RESULT_BYTES` for result
  files, :data:`MAX_YAML_BYTES` for YAML (PyYAML parses about a megabyte a second),
  :data:`MAX_PLANT_FILE_BYTES` for plant files;
* **text**: UTF-8 (the byte and line of the first bad byte named);
* **JSON**: an object where one is expected (told from its first character, before the
  parse), no ``NaN``/``Infinity`` literals (not JSON; smcsq writes non-finite numbers as
  text), no repeated keys, numbers of at most :data:`MAX_NUMBER_DIGITS` characters (Python
  refuses to convert more than 4,300 digits, and a float cannot hold them), at most
  :data:`MAX_JSON_DEPTH` levels of nesting, no lone surrogates (``"\\ud800"`` is valid
  JSON but cannot be written as UTF-8);
* **CSV**: rows as long as the header, no repeated header name (checked in linear time),
  at most :data:`MAX_CSV_COLUMNS` columns and fields of at most 131,072 characters.

Only the standard library is used, so the light commands stay light.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import stat
from collections import Counter
from collections.abc import Iterator
from itertools import accumulate, repeat
from pathlib import Path
from typing import Any

from ..base.errors import InputError

# The largest result file read whole (manifest.json, a run's metrics.csv). A 30 s run's
# manifest is about 100 kB and its metrics.csv about 20 kB.
MAX_RESULT_BYTES = 256 * 2 ** 20
# The largest YAML file (scenario, sweep, tune): PyYAML's parser reads about a megabyte a
# second; the thesis's files are a few kilobytes. A plant too large to write inline goes
# in an .npz or .mat file.
MAX_YAML_BYTES = 2 * 2 ** 20
# A plant file: 400 states (the plant limit) in float64 is 1.3 MB per matrix.
MAX_PLANT_FILE_BYTES = 64 * 2 ** 20
# Characters of one number (JSON here, YAML in smcsq.files.config.yamlio): a float's
# shortest repr has at most 24, a seed 19 digits.
MAX_NUMBER_DIGITS = 100
# Levels of nesting of a JSON file (a manifest nests about 8).
MAX_JSON_DEPTH = 100
# Columns of a CSV file (a 400-state plant's timeseries.csv has about 2,800).
MAX_CSV_COLUMNS = 10_000

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def mode_kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _refuse(message: str, path: Path | str) -> InputError:
    return InputError.single(message, file=str(path))


def inside(path: Path, root: Path) -> bool:
    """``path``, with every link resolved, lies inside ``root`` (resolved too)."""
    try:
        real, top = os.path.realpath(path), os.path.realpath(root)
    except (OSError, ValueError):
        return False
    return real == top or real.startswith(top.rstrip(os.sep) + os.sep)


def check_regular(path: Path | str, *, root: Path | str | None = None,
                  max_bytes: int | None = None, what: str = "file") -> os.stat_result:
    """The ``stat`` of ``path`` if it is a regular file smcsq may read (see the module's
    rules: its type, a link inside ``root``, its size); InputError naming it otherwise."""
    path = Path(path)
    max_bytes = MAX_RESULT_BYTES if max_bytes is None else max_bytes
    try:
        info = os.lstat(path)
        if stat.S_ISLNK(info.st_mode):
            if root is not None and not inside(path, root):
                raise _refuse(f"cannot read {what}: it is a symbolic link to "
                              f"{os.path.realpath(path)}, outside {root}; smcsq reads no "
                              "file outside the folder it was given", path)
            info = os.stat(path)
        elif root is not None and not inside(path, root):  # a linked folder on the way
            raise _refuse(f"cannot read {what}: it lies in a linked folder outside {root} "
                          f"(it resolves to {os.path.realpath(path)})", path)
    except FileNotFoundError:
        raise _refuse(f"cannot read {what}: it does not exist", path) from None
    except OSError as exc:
        raise _refuse(f"cannot read {what}: {exc.strerror or exc}", path) from None
    if not stat.S_ISREG(info.st_mode):
        raise _refuse(f"cannot read {what}: it is {mode_kind(info.st_mode)}, not a regular "
                      "file", path)
    _check_size(info.st_size, max_bytes, path, what)
    return info


def _check_size(size: int, max_bytes: int, path: Path, what: str) -> None:
    if size > max_bytes:
        unit, scale = ("MiB", 2 ** 20) if max_bytes >= 2 ** 20 else ("bytes", 1)
        raise _refuse(f"cannot read {what}: it is {size / scale:,.0f} {unit}, above the "
                      f"{max_bytes / scale:,.0f} {unit} limit", path)


def read_bytes(path: Path | str, *, root: Path | str | None = None,
               max_bytes: int | None = None, what: str = "file") -> bytes:
    """The content of the regular file ``path`` (:func:`check_regular`), never more than
    ``max_bytes`` of it in memory."""
    path = Path(path)
    max_bytes = MAX_RESULT_BYTES if max_bytes is None else max_bytes
    check_regular(path, root=root, max_bytes=max_bytes, what=what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise _refuse(f"cannot read {what}: {exc.strerror or exc}", path) from None
    try:
        info = os.fstat(fd)  # what was opened, which may not be what was checked
        if not stat.S_ISREG(info.st_mode):
            raise _refuse(f"cannot read {what}: it is {mode_kind(info.st_mode)}, not a "
                          "regular file", path)
        _check_size(info.st_size, max_bytes, path, what)
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        _check_size(size, max_bytes, path, what)  # it grew while being read
        return b"".join(chunks)
    except OSError as exc:
        raise _refuse(f"cannot read {what}: {exc.strerror or exc}", path) from None
    finally:
        os.close(fd)


def decode(data: bytes, path: Path | str, what: str = "file") -> str:
    """``data`` as UTF-8 text; InputError naming the byte and line of the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise _refuse(f"cannot read {what}: it is not UTF-8 text ({exc.reason} at byte "
                      f"{exc.start}, line {line})", path) from None


def read_text(path: Path | str, *, root: Path | str | None = None,
              max_bytes: int | None = None, what: str = "file") -> str:
    """The UTF-8 text of the regular file ``path`` (:func:`read_bytes`)."""
    return decode(read_bytes(path, root=root, max_bytes=max_bytes, what=what), path, what)


def read_head(path: Path | str, size: int) -> str | None:
    """The first ``size`` bytes of ``path`` as text (bad bytes replaced), or None if it
    is not a regular file (a link is not followed, a FIFO not waited for)."""
    flags = (os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0)
             | getattr(os, "O_CLOEXEC", 0))
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        return os.read(fd, size).decode("utf-8", errors="replace")
    except OSError:
        return None
    finally:
        os.close(fd)


# --- JSON ------------------------------------------------------------------------------

class _RefusedError(ValueError):
    """What the strict JSON rules refuse (raised inside the parser's hooks)."""


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        counts = Counter(k for k, _ in pairs)
        key = next(k for k, _ in pairs if counts[k] > 1)
        raise _RefusedError(f"it repeats the key {key[:60]!r} in one object (JSON readers "
                       "disagree on which value counts)")
    return out


def _constant(name: str) -> Any:
    raise _RefusedError(f"it holds {name}, which is not JSON (smcsq writes a non-finite number "
                   "as text: \"nan\", \"inf\")")


_FIRST = {"[": "a list", '"': "a string", "t": "a boolean", "f": "a boolean", "n": "null"}
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_BRACKETS = str.maketrans({c: None for c in map(chr, range(128)) if c not in "{}[]"})
_DEPTH_STEP = {"{": 1, "[": 1, "}": -1, "]": -1}
_LONG_NUMBER = re.compile(r"[-+0-9.eE]{" + str(MAX_NUMBER_DIGITS + 1) + ",}")
_SURROGATE = re.compile(r"\\u[dD][89a-fA-F]")


def _depth(bare: str) -> int:
    """The deepest nesting of valid JSON whose strings were taken out (``bare``)."""
    if bare.count("{") + bare.count("[") <= MAX_JSON_DEPTH:
        return 0  # too few brackets to nest that deep
    brackets = bare.translate(_BRACKETS)
    return max(accumulate(map(_DEPTH_STEP.get, brackets, repeat(0))), default=0)


def _lone_surrogate(data: Any) -> str | None:
    """The first string (or key) of ``data`` that UTF-8 cannot hold, or None."""
    stack = [data]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
        elif isinstance(item, str) and not item.isascii():
            try:
                item.encode("utf-8")
            except UnicodeEncodeError:
                return item
    return None


def loads_strict(text: str, path: Path | str, what: str = "JSON") -> dict[str, Any]:
    """The JSON object of ``text`` under the strict rules of this module."""
    start = text.lstrip(" \t\r\n")[:1]
    if start != "{":
        kind = _FIRST.get(start, "a number" if start[:1] in "-0123456789" and start
                          else "nothing" if not start else "no JSON")
        raise _refuse(f"cannot read {what}: it holds {kind}, not an object ({{...}})", path)
    # Numbers are measured before the parse (Python refuses to convert an integer of more
    # than 4,300 digits with an error of its own).
    bare = _STRING.sub("", text)
    long = _LONG_NUMBER.search(bare)
    if long is not None:
        raise _refuse(f"cannot read {what}: it holds a number of {len(long.group()):,} "
                      f"characters (at most {MAX_NUMBER_DIGITS})", path)
    try:
        data = json.loads(text, object_pairs_hook=_pairs, parse_constant=_constant)
    except RecursionError:
        raise _refuse(f"cannot read {what}: it nests too deeply to parse", path) from None
    except _RefusedError as exc:
        raise _refuse(f"cannot read {what}: {exc}", path) from None
    except ValueError as exc:
        raise _refuse(f"cannot read {what}: {exc}", path) from None
    depth = _depth(bare)
    if depth > MAX_JSON_DEPTH:
        raise _refuse(f"cannot read {what}: it nests too deeply ({depth} levels; at most "
                      f"{MAX_JSON_DEPTH})", path)
    if _SURROGATE.search(text):
        bad = _lone_surrogate(data)
        if bad is not None:
            code = next(f"U+{ord(c):04X}" for c in bad if 0xD800 <= ord(c) <= 0xDFFF)
            raise _refuse(f"cannot read {what}: it holds a lone surrogate ({code}), which "
                          "is no character and cannot be written as UTF-8", path)
    return data


def json_object(path: Path | str, *, what: str = "JSON", root: Path | str | None = None,
                max_bytes: int | None = None) -> dict[str, Any]:
    """The JSON object in ``path`` (:func:`read_text`, :func:`loads_strict`)."""
    return loads_strict(read_text(path, root=root, max_bytes=max_bytes, what=what), path, what)


# --- CSV -------------------------------------------------------------------------------

def csv_rows(path: Path | str, *, what: str = "result CSV", root: Path | str | None = None,
             text: str | None = None) -> Iterator[tuple[int, list[str]]]:
    """``(line, row)`` of every row of ``path`` (or of ``text`` read from it), the header
    first (line 1). Ragged rows, a repeated header name, too many columns, undecodable
    text and oversized fields raise InputError."""
    path = Path(path)
    if text is None:
        text = read_text(path, root=root, what=what)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader, None)
        if header is None:
            raise _refuse(f"cannot read {what}: it is empty (no header)", path)
        if len(header) > MAX_CSV_COLUMNS:
            raise _refuse(f"cannot read {what}: its header has {len(header):,} columns "
                          f"(at most {MAX_CSV_COLUMNS:,})", path)
        counts = Counter(header)
        if len(counts) != len(header):
            dup = sorted(h for h, n in counts.items() if n > 1)
            shown = [h[:40] for h in dup[:10]] + (["..."] if len(dup) > 10 else [])
            raise _refuse(f"cannot read {what}: the header repeats {shown}", path)
        yield 1, header
        for line, row in enumerate(reader, start=2):
            if len(row) != len(header):
                raise _refuse(f"cannot read {what}: line {line} has {len(row)} fields, the "
                              f"header {len(header)}", path)
            yield line, row
    except csv.Error as exc:
        raise _refuse(f"cannot read {what}: {exc}", path) from None


__all__ = [
    "MAX_CSV_COLUMNS",
    "MAX_JSON_DEPTH",
    "MAX_NUMBER_DIGITS",
    "MAX_PLANT_FILE_BYTES",
    "MAX_RESULT_BYTES",
    "MAX_YAML_BYTES",
    "check_regular",
    "csv_rows",
    "decode",
    "json_object",
    "loads_strict",
    "mode_kind",
    "read_bytes",
    "read_head",
    "read_text",
]
