"""Files a run writes (design notes section 7): ``manifest.json``, ``metrics.csv``,
``timeseries.csv`` and plots, in a run directory that appears whole or not at all.

Floats are written with Python's shortest round-trip representation, so every
number reads back exactly (``nan``, ``inf`` and ``-inf`` as such).
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import shutil
import uuid
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..models.plants import Plant
from ..simulation.metrics import reference_cache
from ..simulation.runner import (
    Prepared,
    Trajectory,
    controller_facts,
    faulted_eigenvalues,
    trajectory_rows,
)
from ..simulation.scenario import ScenarioSpec
from .units import metric_unit, sliding_units

METRIC_COLUMNS = ("scenario", "controller", "variable", "metric", "value", "unit")
# (scenario, controller, variable, metric, value, unit); ``diverged`` is an int.
MetricRow = tuple[str, str, str, str, float | int, str]


def fmt(value: object) -> str:
    """A CSV cell: shortest round-trip repr for floats, text as is (quoted if needed)."""
    # The two common cases first, without the generic checks (a sweep point's metrics
    # are ~1,200 cells); same text as the general branches below.
    if type(value) is str:
        if "," in value or '"' in value or "\n" in value:
            return '"' + value.replace('"', '""') + '"'
        return value
    if type(value) is float:
        return repr(value)
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    text = str(value)
    if any(c in text for c in ',"\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    """Rows of :func:`fmt` cells; each distinct text is formatted once (a metrics table
    repeats its scenario, controller, variable, metric and unit names on every row)."""
    texts: dict[str, str] = {}
    lines = [",".join(fmt(h) for h in header)]
    for row in rows:
        cells = []
        for value in row:
            kind = type(value)
            if kind is str:
                cell = texts.get(value)  # type: ignore[call-overload]
                if cell is None:
                    cell = texts[value] = fmt(value)  # type: ignore[index]
            elif kind is float:
                cell = repr(value)  # fmt's own text for a float
            else:
                cell = fmt(value)
            cells.append(cell)
        lines.append(",".join(cells))
    lines.append("")
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("\n".join(lines))


_FLAGS = ("diverged", "left_data_range")  # 0/1 facts, written as integers


_UNIT_TABLES: dict[tuple, dict[tuple[str, str], str | None]] = {}


def _unit_table(plant: Plant, sliding: Sequence[str] | None
                ) -> dict[tuple[str, str], str | None]:
    """The units already looked up (:func:`~smcsq.files.units.metric_unit`) for a plant's
    names and units and these sliding units, by (metric, variable): what the unit
    depends on, so every controller of every sweep point shares one table."""
    key = (plant.state_names, plant.state_units, plant.input_names, plant.input_units,
           None if sliding is None else tuple(sliding))
    table = _UNIT_TABLES.get(key)
    if table is None:
        if len(_UNIT_TABLES) >= 64:
            _UNIT_TABLES.clear()
        table = _UNIT_TABLES[key] = {}
    return table


def unit_rows(spec: ScenarioSpec, controller: str,
              rows: Iterable[tuple[str, str, float]], sliding_count: int | None
              ) -> list[tuple[str, str, float | int, str]]:
    """``(variable, metric, value, unit)`` from a controller's metric rows
    (:func:`smcsq.files.units.metric_unit`): a ``total`` whose parts disagree in unit is left
    out, ``diverged`` becomes an integer (0 or 1). ``sliding_count``: the number of
    components of the controller's sliding variable (``None`` without one)."""
    plant = spec.plant
    law = next((c.law for c in spec.controllers if c.name == controller), None)
    sliding = None if sliding_count is None else sliding_units(plant, law, sliding_count)
    out: list[tuple[str, str, float | int, str]] = []
    units = _unit_table(plant, sliding)
    for variable, metric, value in rows:
        key = (metric, variable)
        if key in units:
            unit = units[key]
        else:
            unit = units[key] = metric_unit(metric, variable, plant, sliding)
        if unit is not None:
            out.append((variable, metric, int(value) if metric in _FLAGS else value, unit))
    return out


def scenario_metrics(spec: ScenarioSpec, trajectories: dict[str, Trajectory]
                     ) -> list[MetricRow]:
    """Tidy metric rows of every controller of a scenario, each with its unit
    (:func:`unit_rows`)."""
    out: list[MetricRow] = []
    cache = reference_cache(spec.references)  # its statistics, shared by the controllers
    for name, tr in trajectories.items():
        rows = trajectory_rows(spec, tr, cache)
        out += [(spec.name, name, *row)
                for row in unit_rows(spec, name, rows, tr.width("s"))]
    return out


def versions() -> dict[str, str]:
    """Versions of smcsq, Python and every dependency (see :mod:`smcsq.files.provenance`;
    read once per process)."""
    from .provenance import versions as _versions

    return _versions()


_JSON_LEAVES = frozenset({str, int, bool, type(None)})


def _json_safe(value: Any) -> Any:
    kind = type(value)  # exact types first (a manifest has ~700 values); same results
    if kind is float:
        return value if math.isfinite(value) else repr(value)
    if kind in _JSON_LEAVES:
        return value
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def manifest(prepared: Prepared, trajectories: dict[str, Trajectory], resolved: dict[str, Any],
             source: str | None, files: Sequence[str], extra: dict[str, Any] | None = None,
             margins: bool = True, warnings: Sequence[str] | None = None,
             json_safe: bool = True) -> dict[str, Any]:
    """Everything needed to reproduce and interpret a run (no timestamps: identical
    inputs give identical files); ``warnings`` default to the design's."""
    spec = prepared.spec
    controllers = {}
    for c in spec.controllers:
        design = prepared.designs[c.name]
        facts = design.facts()
        faulted = faulted_eigenvalues(spec.plant, design, spec)
        if faulted is not None:
            order = np.lexsort((faulted.imag, faulted.real))
            facts["faulted_closed_loop_eigenvalues"] = [
                [float(e.real), float(e.imag)] for e in faulted[order]]
            facts["faulted_max_real_eigenvalue"] = float(np.max(faulted.real))
        tr = trajectories.get(c.name)
        sim = {} if tr is None else {
            "path": tr.path, "internal_step": tr.step, "mode_switches": tr.switches,
            "diverged": tr.diverged, "divergence_time": tr.divergence_time,
            "divergence_state": tr.divergence_state,
            **({"divergence_reason": tr.divergence_reason} if tr.divergence_reason else
               {"divergence_reason": tr.unresolved}
               if getattr(tr, "unresolved", None) else {})}
        controllers[c.name] = {"law": c.law, "design": facts, "simulation": sim,
                               "reaching": None if c.reaching is None else vars(c.reaching),
                               "filter_cutoff_hz": c.filter_cutoff_hz,
                               **({"antiwindup": vars(c.antiwindup)}
                                  if c.antiwindup is not None else {}),
                               **controller_facts(prepared, c.name, margins)}
    plant = spec.plant
    out = {
        "scenario": spec.name, "source": source, "versions": versions(), "seed": spec.seed,
        "plant": {"name": plant.name, "description": plant.description,
                  "states": list(plant.state_names), "state_units": list(plant.state_units),
                  "inputs": list(plant.input_names), "input_units": list(plant.input_units),
                  "A": plant.A.tolist(), "B": plant.B.tolist()},
        "tracked_states": [plant.state_names[i] for i in spec.tracked],
        "controllers": controllers,
        "warnings": list(prepared.warnings if warnings is None else warnings),
        "files": list(files), "resolved_scenario": resolved,
    }
    if extra:
        out.update(extra)
    if "provenance" not in out:
        from .provenance import plant_file, provenance

        out["provenance"] = provenance({"scenario": source,
                                        "plant": plant_file(resolved, source)})
    # Unconverted for write_json(nonfinite_as_text=True), which converts as it writes.
    return _json_safe(out) if json_safe else out


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def timeseries_columns(plant: Plant, trajectories: dict[str, Trajectory]) -> list[str]:
    n_s = max(t.width("s") or 0 for t in trajectories.values())
    first = next(iter(trajectories.values()))
    filtered = any(not t.same_signal("u_law", "u_cmd") for t in trajectories.values())
    has_output = any(not t.same_signal("y", "x") for t in trajectories.values())
    cols = ["controller", "time [s]"]
    cols += [_label(s, u) for s, u in zip(plant.state_names, plant.state_units, strict=True)]
    if has_output:
        cols += [_label(f"{s}_output", u)
                 for s, u in zip(plant.state_names, plant.state_units, strict=True)]
    cols += [_label(f"{s}_ref", u) for s, u in zip(plant.state_names, plant.state_units,
                                                   strict=True)]
    if filtered:
        cols += [_label(f"{i}_law", u) for i, u in zip(plant.input_names, plant.input_units,
                                                       strict=True)]
    cols += [_label(f"{i}_cmd", u) for i, u in zip(plant.input_names, plant.input_units,
                                                   strict=True)]
    cols += [_label(f"{i}_applied", u) for i, u in zip(plant.input_names, plant.input_units,
                                                       strict=True)]
    cols += [f"s{k + 1}" for k in range(n_s)]
    cols += list(first.channels)
    return cols


# orjson writes the same shortest round-trip digits as ``repr`` (Ryu) and in the same
# notation, except for non-finite values (``null``) and nonzero magnitudes below 1e-4
# (``0.00001`` where ``repr`` writes ``1e-05``). This finite value stands in for those
# while orjson writes the rest: with one digit before the point, sixteen after it and a
# three-digit exponent, its text is part of no other number's but its negative's (data
# holding either goes to ``repr`` whole).
_SENTINEL = 7.777777777777777e+277
_SENTINEL_TEXT = "7.777777777777777e+277"


# Values whose text in each notation a different orjson could write differently: it is
# used only if it writes these exactly as ``repr`` does (checked once a process).
_PROBE = (0.0, -0.0, 1.0, -2.0, 0.1, 1 / 3, 1e-4, 0.00012, 123456.789, 1e15, 1e16, 1e17,
          1.2345678901234567e16, 2.0 ** 53, 2.0 ** 53 + 2, 1e22, 1e100, 1.5e300,
          1.7976931348623157e308, -1.7976931348623157e308, 9007199254740993.0, _SENTINEL)


@functools.cache
def _orjson() -> Any:
    try:
        import orjson
    except ImportError:  # pragma: no cover - orjson is a core dependency
        return None
    text = orjson.dumps(np.array(_PROBE), option=orjson.OPT_SERIALIZE_NUMPY).decode()
    return orjson if text == "[" + ",".join(map(repr, _PROBE)) + "]" else None


def _array_text(data: np.ndarray) -> str | None:
    """orjson's ``[[a,b],[c,d]]`` of a C-contiguous 2-D float64 array with ``repr``'s
    text in every cell, or None where orjson cannot be used (see :func:`format_rows`)."""
    orjson = _orjson()
    if orjson is None:
        return None
    magnitude = np.abs(data)
    if (magnitude == _SENTINEL).any():
        return None
    with np.errstate(invalid="ignore"):
        other = ~(np.isfinite(data) & ((magnitude >= 1e-4) | (data == 0.0)))
    if not other.any():
        return orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY).decode()
    # Each distinct bit pattern once (-0.0 and 0.0 apart, every NaN its own).
    keys, inverse = np.unique(data[other].view(np.uint64), return_inverse=True)
    reprs = np.array(list(map(repr, keys.view(np.float64).tolist())), dtype=object)
    data = data.copy()
    data[other] = _SENTINEL
    pieces = orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY).decode().split(
        _SENTINEL_TEXT)
    merged = [""] * (2 * len(pieces) - 1)
    merged[0::2] = pieces
    merged[1::2] = reprs[inverse.ravel()].tolist()
    return "".join(merged)


def _checked(data: np.ndarray) -> np.ndarray | None:
    data = np.asarray(data)
    if data.ndim != 2:
        raise ValueError(f"takes a 2-D array, not {data.ndim}-D")
    if data.dtype != np.float64 or data.size == 0:
        return None
    return np.ascontiguousarray(data)


def format_rows(data: np.ndarray) -> list[str]:
    """The rows of a 2-D float array as CSV text: byte for byte
    ``",".join(map(repr, row))`` for each row of ``data.tolist()`` (shortest round-trip
    repr, ``nan``/``inf``/``-inf``, ``-0.0`` kept).

    ``repr`` costs about a microsecond a number and dominated writing a time series.
    orjson writes the values whose text is the same as ``repr``'s, twenty times
    faster; the others (``_SENTINEL``'s comment) go to ``repr`` (each distinct one
    once) and are put in the sentinel's places. ``tests/test_results_format.py``
    compares the two on random bit patterns, every exponent and the edge cases. Without
    orjson, with one that writes ``_PROBE`` differently, or with the sentinel in the
    data, every value goes to ``repr``.
    """
    checked = _checked(data)
    text = None if checked is None else _array_text(checked)
    if text is None:
        return [",".join(map(repr, row)) for row in np.asarray(data).tolist()]
    return text[2:-2].split("],[")


def format_block(data: np.ndarray, prefix: str) -> str:
    """``"".join(prefix + row + "\\n" for row in format_rows(data))``, without the
    list of rows."""
    checked = _checked(data)
    text = None if checked is None else _array_text(checked)
    if text is None:
        return "".join(prefix + row + "\n" for row in format_rows(data))
    return prefix + text[2:-2].replace("],[", "\n" + prefix) + "\n"


def write_timeseries(path: Path, plant: Plant, trajectories: dict[str, Trajectory],
                     stride: int = 1) -> None:
    """One block of rows per controller; the last sample is always included."""
    n_s = max((0 if t.s is None else t.s.shape[1]) for t in trajectories.values())
    filtered = any(not t.same_signal("u_law", "u_cmd") for t in trajectories.values())
    has_output = any(not t.same_signal("y", "x") for t in trajectories.values())
    header = ",".join(fmt(c) for c in timeseries_columns(plant, trajectories)) + "\n"
    tables = []
    for tr in trajectories.values():
        idx = np.arange(0, tr.t.size, stride)
        if idx.size and idx[-1] != tr.t.size - 1:
            idx = np.append(idx, tr.t.size - 1)
        sub = tr.at(idx)  # signals read off the written samples only
        blocks = [sub.t[:, None], sub.x]
        if has_output:
            blocks.append(sub.y)
        blocks.append(sub.x_ref)
        if filtered:
            blocks.append(sub.u_law)
        blocks += [sub.u_cmd, sub.u_applied]
        s = np.full((idx.size, n_s), np.nan)
        if sub.s is not None:
            s[:, : sub.s.shape[1]] = sub.s
        blocks.append(s)
        blocks += [ch[:, None] for ch in sub.channels.values()]
        tables.append(np.hstack(blocks))
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(header)
        for name, table in zip(trajectories, tables, strict=True):
            fh.write(format_block(table, fmt(name) + ",") if table.shape[0] else "\n")


def write_json(path: Path, data: dict[str, Any], *, nonfinite_as_text: bool = False) -> None:
    """``data`` as :func:`dumps_json` writes it; ``nonfinite_as_text``: converted as
    a manifest is (non-finite floats as their text, tuples as lists: the text of
    ``dumps_json(_json_safe(data))``) in the same pass."""
    text = dumps_json(data, nonfinite_as_text=nonfinite_as_text)
    path.write_text(text + "\n", encoding="utf-8")


class _NotPlainError(Exception):
    """A value :func:`dumps_json` leaves to the json module."""


# Text orjson writes as json.dumps(ensure_ascii=True) does: printable ASCII, newlines
# and tabs (both escape those two alike; checked by the probe).
_PLAIN_TEXT = re.compile(r"[\x20-\x7e\n\t]*")


def _plain(value: Any, fragment: Any, text: bool = False) -> Any:
    """``value`` for orjson to write as ``json.dumps`` would: tuples as lists, nonzero
    floats below 1e-4 as their ``repr`` (orjson writes ``0.00001`` and ``1e-7`` where
    json writes ``1e-05`` and ``1e-07``); :class:`_NotPlainError` for anything json writes
    in a way of its own (non-ASCII or control text, non-string keys, subclasses such as
    NumPy scalars, non-finite floats, which json refuses)."""
    kind = type(value)
    if kind is float:
        if value != 0.0 and abs(value) < 1e-4:
            return fragment(repr(value).encode())
        if not math.isfinite(value):
            if text:  # as _json_safe writes it
                return repr(value)
            raise _NotPlainError
        return value
    if kind is str:
        if _PLAIN_TEXT.fullmatch(value) is None:
            raise _NotPlainError
        return value
    if kind is int or kind is bool or value is None:
        return value
    if kind is dict:
        out = {}
        for key, item in value.items():
            if type(key) is not str or _PLAIN_TEXT.fullmatch(key) is None:
                raise _NotPlainError
            out[key] = _plain(item, fragment, text)
        return out
    if kind is list or kind is tuple:
        return [_plain(item, fragment, text) for item in value]
    raise _NotPlainError


_JSON_PROBE = {"a": {}, "b": [], "c": [1, -2, 2 ** 63, True, False, None, "x\ny\t\"\\/"],
               "d": {"e": [[], {}], "f": list(_PROBE)}, "g": (0.5, 1e-05, -1.5e-07, 1e-300),
               "h": [{"i": 0.0001}]}


@functools.cache
def _orjson_json() -> Any:
    """orjson, if it writes the probe exactly as ``json.dumps(indent=2)`` does (checked
    once a process), else None."""
    orjson = _orjson()
    if orjson is None or not hasattr(orjson, "Fragment"):
        return None
    try:
        text = orjson.dumps(_plain(_JSON_PROBE, orjson.Fragment),
                            option=orjson.OPT_INDENT_2).decode()
    except (TypeError, _NotPlainError):
        return None
    return orjson if text == json.dumps(_JSON_PROBE, indent=2, allow_nan=False) else None


def dumps_json(data: Any, *, nonfinite_as_text: bool = False) -> str:
    """``json.dumps(data, indent=2, allow_nan=False)``, byte for byte: through orjson
    where it writes the same text (a point's manifest: 1.1 ms -> 0.3 ms), else (or if
    orjson refuses the data, an integer beyond 64 bits say) through json, which also
    raises for what JSON cannot hold. ``nonfinite_as_text``: the text of
    ``dumps_json(_json_safe(data))`` (a manifest's conversion), in one pass."""
    orjson = _orjson_json()
    if orjson is not None:
        try:
            return orjson.dumps(_plain(data, orjson.Fragment, nonfinite_as_text),
                                option=orjson.OPT_INDENT_2).decode()
        except (_NotPlainError, TypeError):  # orjson.JSONEncodeError is a TypeError
            pass
    if nonfinite_as_text:
        data = _json_safe(data)
    return json.dumps(data, indent=2, allow_nan=False)


def file_checksums(folder: Path, names: Sequence[str]) -> dict[str, str]:
    """sha256 of each named file of ``folder`` (a point of a resumed sweep is complete
    only if its files still match). Each name must be a plain entry of ``folder`` and a
    regular file there (:mod:`smcsq.files.readers`): a manifest edited to list
    ``/dev/zero`` or ``../x`` raises InputError rather than reading it."""
    import hashlib

    from ..base.errors import InputError
    from .readers import read_bytes

    out = {}
    for name in names:
        if not isinstance(name, str) or name in ("", ".", "..") or "/" in name or "\\" in name:
            raise InputError.single(f"not a file of this folder: {str(name)[:80]!r}",
                                    file=str(folder))
        out[name] = hashlib.sha256(read_bytes(folder / name, root=folder)).hexdigest()
    return out


_RUN_FILES = frozenset({"metrics.csv", "timeseries.csv", "manifest.json"})
_FIGURE_SUFFIXES = ("png", "pdf", "svg")


def _manifest(folder: Path) -> dict[str, Any] | None:
    """``folder/manifest.json`` read through the one reader (a regular file inside the
    folder, size-capped, strict JSON), None if it is not that."""
    from ..base.errors import InputError
    from .readers import json_object

    try:
        return json_object(folder / "manifest.json", what="the manifest", root=folder)
    except InputError:
        return None


def folder_kind(folder: Path) -> str | None:
    """What an existing results folder holds: ``run``, ``montecarlo`` (from its
    manifest), ``empty``, or None for anything else (a sweep tree, a tune study, a link,
    files smcsq did not write)."""
    if os.path.islink(folder) or not folder.is_dir():
        return "empty" if not os.path.lexists(folder) else None
    try:
        entries = [p.name for p in folder.iterdir()]
    except OSError:
        return None
    if not entries:
        return "empty"
    if "manifest.json" not in entries and "metrics.csv" in entries and all(
            name in _RUN_FILES or name.rsplit(".", 1)[-1] in _FIGURE_SUFFIXES
            for name in entries):
        return "run"  # a committed golden run keeps only its metrics.csv (results/)
    if "manifest.json" not in entries or "sweep.json" in entries:
        return None
    data = _manifest(folder)
    if data is None or "scenario" not in data:
        return None
    return str(data.get("kind", "montecarlo" if "monte_carlo" in data else "run"))


def foreign_entries(folder: Path, figures: bool = False) -> list[str]:
    """The entries of a run or Monte Carlo ``folder`` that smcsq did not write there:
    anything its own manifest's ``files`` does not list (a folder never is listed), or,
    for a golden folder without a (readable) manifest, anything but ``metrics.csv``,
    ``timeseries.csv`` and ``manifest.json`` (``figures``: and figure files, a sweep point
    whose manifest was damaged). A rerun replaces the folder whole, so these would be deleted."""
    data = _manifest(folder) if os.path.lexists(folder / "manifest.json") else None
    listed = data.get("files") if data is not None else None
    if isinstance(listed, list) and all(isinstance(n, str) for n in listed):
        allowed = {*listed, "manifest.json"}
    else:
        allowed = set(_RUN_FILES)  # (a manifest that is unreadable is still the run's)
    out = []
    with os.scandir(folder) as it:
        for entry in it:
            if figures and data is None and entry.name.rsplit(".", 1)[-1] in _FIGURE_SUFFIXES:
                continue
            if entry.name not in allowed or entry.is_dir(follow_symlinks=False):
                out.append(entry.name + ("/" if entry.is_dir(follow_symlinks=False) else ""))
    return sorted(out)


def check_replaceable(target: Path, kind: str) -> None:
    """Refuse to replace ``target`` unless it is absent, empty or a folder of the same
    ``kind`` that holds only what smcsq wrote there (see :func:`foreign_entries`): one
    command must never delete another command's results, nor a person's files."""
    from ..base.errors import InputError

    target = Path(target)
    if os.path.islink(target):
        raise InputError.single(
            f"{target} is a symbolic link; a {kind} replaces its folder whole, and does not "
            "do so through a link: give the folder itself as --out, or remove the link",
            file=str(target))
    found = folder_kind(target)
    if found not in ("empty", kind):
        what = "files smcsq did not write as a " + kind if found is None else f"a {found}"
        raise InputError.single(
            f"{target} exists and holds {what}; writing the {kind} there would delete it: "
            "choose another --out or --name", file=str(target))
    if found == kind:
        try:
            foreign = foreign_entries(target)
        except OSError as exc:
            raise InputError.single(f"cannot read the folder: {exc.strerror or exc}",
                                    file=str(target)) from None
        if foreign:
            shown = ", ".join(foreign[:8]) + (f" and {len(foreign) - 8} more"
                                              if len(foreign) > 8 else "")
            raise InputError.single(
                f"{target} holds {shown}, which smcsq did not write there (its manifest "
                f"does not list {'it' if len(foreign) == 1 else 'them'}); writing the "
                f"{kind} replaces the folder whole and would delete "
                f"{'it' if len(foreign) == 1 else 'them'}: move "
                f"{'it' if len(foreign) == 1 else 'them'} away, or choose another --out "
                "or --name", file=str(target))


def atomic_directory(target: Path, fill: Callable[[Path], None],
                     kind: str | None = None) -> None:
    """Create ``target`` by filling a hidden sibling and renaming it into place; an
    existing ``target`` (of the same ``kind``, see :func:`check_replaceable`) is replaced
    only once the new one is complete, atomically where
    the system can exchange two directories (Linux ``renameat2``). Several writers of one
    target may race: each succeeds and the last one wins. Leftovers of writers that were
    killed (hidden ``.<name>.tmp-<pid>-*`` of dead processes, ``.<name>.old-*``) are
    removed."""
    target = Path(target)
    if target.name in ("", ".", "..") or target.name.startswith("."):
        raise ValueError(f"refusing to replace {target}: not a plain directory name")
    if kind is not None:
        check_replaceable(target, kind)
    target.parent.mkdir(parents=True, exist_ok=True)
    _clean_leftovers(target)
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp = target.parent / f".{target.name}.tmp-{tag}"
    tmp.mkdir()
    try:
        fill(tmp)
        _install(tmp, target, tag)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system cannot."""
    import ctypes
    import errno

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.EPERM):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _install(tmp: Path, target: Path, tag: str) -> None:
    """Rename the complete ``tmp`` onto ``target`` (which another writer may be
    installing at the same moment: retry until ours is in place)."""
    import errno

    for attempt in range(1000):
        try:
            tmp.rename(target)  # no target yet
            return
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
        try:
            if _exchange(tmp, target):
                shutil.rmtree(tmp, ignore_errors=True)  # the previous target
                return
        except FileNotFoundError:
            continue  # the target moved in between: try again
        old = target.parent / f".{target.name}.old-{tag}-{attempt}"
        try:
            target.rename(old)
        except FileNotFoundError:
            continue
        try:
            tmp.rename(target)
        except OSError:
            continue  # another writer got there first; ours goes in next round
        finally:
            shutil.rmtree(old, ignore_errors=True)
        return
    raise OSError(f"could not install {target}: too many concurrent writers")


def _clean_leftovers(target: Path) -> None:
    """Remove hidden siblings of ``target`` left by writers that did not finish."""
    prefix_tmp, prefix_old = f".{target.name}.tmp-", f".{target.name}.old-"
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return
    for entry in entries:
        name = entry.name
        if name.startswith(prefix_old):
            shutil.rmtree(entry, ignore_errors=True)
        elif name.startswith(prefix_tmp):
            pid = name[len(prefix_tmp):].split("-", 1)[0]
            if pid.isdigit() and not _alive(int(pid)):
                shutil.rmtree(entry, ignore_errors=True)


def _alive(pid: int) -> bool:
    from .writers import alive

    return alive(pid)
