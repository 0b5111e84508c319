"""``smcsq compare``: chosen metrics of several runs side by side, ratios to a baseline
run, and the settings in which the runs' resolved scenarios differ.

A *run* is a run folder (``metrics.csv`` and ``manifest.json``), a ``metrics.csv``
file (its folder's manifest is used when present), or a sweep folder (``sweep.json``),
which stands for each of its points (``<sweep>/<point>``). Plain ``csv`` reading: no
pandas, so the command starts fast.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..base.errors import InputError, Problem
from ..simulation.metrics import METRIC_NAMES
from .readers import csv_rows, json_object

Key = tuple[str, str, str]  # (controller, variable, metric)
STATE_METRICS = frozenset({"rms_error", "iae", "max_abs_error", "nrms_error",
                           "tracking_accuracy"})
IGNORED_SETTINGS = frozenset({"name", "description"})


@dataclass
class Run:
    """One run's metrics (value and unit per key) and resolved scenario."""

    label: str
    path: Path
    values: dict[Key, float] = field(default_factory=dict)
    units: dict[Key, str] = field(default_factory=dict)
    resolved: dict[str, Any] | None = None
    tracked: list[str] = field(default_factory=list)
    controllers: list[str] = field(default_factory=list)
    manifest: Path | None = None  # where it was read from; None: the run has none


def _read_metrics(path: Path, run: Run, root: Path | None = None) -> None:
    rows = csv_rows(path, what="metrics table", root=root)
    _, header = next(rows)
    if not {"controller", "variable", "metric", "value"} <= set(header):
        raise InputError.single("not a metrics table: the header must name "
                                "controller, variable, metric and value", file=str(path))
    col = {name: i for i, name in enumerate(header)}
    first: dict[Key, int] = {}
    for line, row in rows:
        key = (row[col["controller"]], row[col["variable"]], row[col["metric"]])
        if key in first:  # which one is meant? (diff refuses it too)
            raise InputError.single(
                f"not a metrics table: line {line} repeats the row of line {first[key]} "
                f"(controller {key[0][:40]!r}, variable {key[1][:40]!r}, metric "
                f"{key[2][:40]!r}); a metrics table has one row per key", file=str(path))
        first[key] = line
        try:
            run.values[key] = float(row[col["value"]])
        except ValueError:
            raise InputError.single(
                f"not a metrics table: line {line} has the value {row[col['value']][:40]!r}, "
                "not a number", file=str(path)) from None
        run.units[key] = row[col["unit"]] if "unit" in col else ""
    run.controllers = list(dict.fromkeys(k[0] for k in first))


def _read_manifest(folder: Path, run: Run, root: Path | None = None) -> None:
    manifest = folder / "manifest.json"
    if not os.path.lexists(manifest):
        return
    data = json_object(manifest, what="the manifest", root=root if root is not None else folder)
    resolved = data.get("resolved_scenario")
    tracked = data.get("tracked_states") or []
    if not (resolved is None or isinstance(resolved, dict)) or not isinstance(tracked, list):
        raise InputError.single("not a run manifest: resolved_scenario must be an object "
                                "and tracked_states a list", file=str(manifest))
    run.resolved = resolved
    run.tracked = [str(t) for t in tracked]
    run.manifest = manifest


def load_runs(paths: Sequence[Path]) -> list[Run]:
    """Every run named by ``paths`` (a sweep folder gives one run per point). Files are
    read through :mod:`smcsq.files.readers`: inside a folder given, only regular files,
    and links only where they stay inside it."""
    runs: list[Run] = []
    problems: list[InputError] = []
    for p in paths:
        p = Path(p)
        try:
            if not os.path.lexists(p):
                raise InputError.single("does not exist (give a run folder, a sweep folder "
                                        "or a metrics.csv file)", file=str(p))
            if not p.is_dir():  # a file named on the command line (a link is followed)
                run = Run(label=p.parent.name or p.stem, path=p)
                _read_metrics(p, run)
                _read_manifest(p.parent, run)
                runs.append(run)
            elif os.path.lexists(p / "metrics.csv"):
                run = Run(label=p.name, path=p)
                _read_metrics(p / "metrics.csv", run, root=p)
                _read_manifest(p, run)
                runs.append(run)
            elif os.path.lexists(p / "sweep.json"):
                runs.extend(_sweep_runs(p))
            else:
                raise InputError.single("no metrics.csv here (nor sweep.json): not a run "
                                        "or sweep folder", file=str(p))
        except InputError as exc:
            problems.append(exc)
    if problems:
        raise InputError.merge(problems)
    _unique_labels(runs)
    return runs


def _sweep_runs(folder: Path) -> list[Run]:
    data = json_object(folder / "sweep.json", what="sweep.json", root=folder)
    points = data.get("points", [])
    if not isinstance(points, list) or not all(
            isinstance(p, dict) and isinstance(p.get("name"), str) for p in points):
        raise InputError.single("not a sweep record: points must be a list of objects with "
                                "a name", file=str(folder / "sweep.json"))
    out = []
    for point in points:
        name = point["name"]
        if not name or name in (".", "..") or "/" in name or "\\" in name:
            raise InputError.single(f"not a sweep record: point name {name[:60]!r} is not a "
                                    "folder name", file=str(folder / "sweep.json"))
        pdir = folder / "points" / name
        if not os.path.lexists(pdir / "metrics.csv"):
            continue
        run = Run(label=f"{folder.name}/{point.get('name')}", path=pdir)
        _read_metrics(pdir / "metrics.csv", run, root=folder)
        _read_manifest(pdir, run, root=folder)
        out.append(run)
    if not out:
        raise InputError.single("the sweep has no complete points", file=str(folder))
    return out


def _unique_labels(runs: list[Run]) -> None:
    seen: dict[str, int] = {}
    for r in runs:
        seen[r.label] = seen.get(r.label, 0) + 1
    for r in runs:
        if seen[r.label] > 1:
            r.label = f"{r.path.parent.name}/{r.label}" if r.path.is_dir() else str(r.path)
    counts: dict[str, int] = {}
    for r in runs:  # still equal (same folder given twice): number them
        counts[r.label] = counts.get(r.label, 0) + 1
        if counts[r.label] > 1:
            r.label = f"{r.label}#{counts[r.label]}"


@dataclass
class Comparison:
    runs: list[Run]
    rows: list[tuple[str, str, str, str]]  # (controller, variable, metric, unit)
    baseline: int | None
    settings: list[tuple[str, list[str]]]  # (dotted path, value per run)

    def value(self, run: Run, row: tuple[str, str, str, str]) -> float:
        return run.values.get(row[:3], math.nan)

    def header(self) -> list[str]:
        cols = ["controller", "variable", "metric", "unit", *(r.label for r in self.runs)]
        if self.baseline is not None:
            base = self.runs[self.baseline].label
            cols += [f"{r.label} / {base}" for k, r in enumerate(self.runs)
                     if k != self.baseline]
        return cols

    def table(self) -> list[list[object]]:
        out = []
        for row in self.rows:
            vals = [self.value(r, row) for r in self.runs]
            line: list[object] = [*row, *vals]
            if self.baseline is not None:
                b = vals[self.baseline]
                line += [(v / b if b != 0 and math.isfinite(b) else math.nan)
                         for k, v in enumerate(vals) if k != self.baseline]
            out.append(line)
        return out


def compare(runs: list[Run], *, metrics: Sequence[str], variables: Sequence[str] = (),
            controllers: Sequence[str] = (), baseline: str | None = None) -> Comparison:
    """Rows of ``metrics`` per controller and variable present in any run.

    Without ``variables``, a state metric shows the tracked states (from the manifests)
    and the ``total``; other metrics every variable that has them.
    """
    problems = [Problem(f"unknown metric {m!r}; valid: {', '.join(METRIC_NAMES)}", ("metric",))
                for m in metrics if m.split("@", 1)[0] not in METRIC_NAMES]
    if problems:
        raise InputError(problems)
    base_index = None
    if baseline is not None:
        labels = [r.label for r in runs]
        paths = [str(r.path) for r in runs]
        if baseline in labels:
            base_index = labels.index(baseline)
        elif baseline in paths or str(Path(baseline)) in paths:
            base_index = paths.index(str(Path(baseline)))
        elif baseline.isdigit() and 1 <= int(baseline) <= len(runs):
            base_index = int(baseline) - 1  # positions count from 1, in the order given
        else:
            raise InputError.single(f"unknown baseline {baseline!r}; give a run's label "
                                    f"({', '.join(labels)}), its path or its position "
                                    f"(1 to {len(runs)})", path=("baseline",))
    order: list[str] = []
    for r in runs:
        order += [c for c in r.controllers if c not in order]
    if controllers:
        missing = [c for c in controllers if c not in order]
        if missing:
            raise InputError.single(f"unknown controller {', '.join(missing)}; the runs have "
                                    f"{', '.join(order)}", path=("controller",))
        order = [c for c in order if c in controllers]
    # A run without a manifest does not say what it tracked: then every state is shown.
    tracked = [s for r in runs for s in r.tracked] if all(r.manifest for r in runs) else []
    rows: list[tuple[str, str, str, str]] = []
    for metric in metrics:
        found = list(dict.fromkeys(v for r in runs for (_, v, m) in r.values if m == metric))
        if variables:
            chosen = [v for v in variables if v in found]
        elif metric.split("@", 1)[0] in STATE_METRICS and tracked:
            chosen = [v for v in found if v in tracked or v == "total"]
        else:
            chosen = found
        for c in order:
            for v in chosen:
                unit = next((r.units[(c, v, metric)] for r in runs
                             if (c, v, metric) in r.units), None)
                if unit is not None:
                    rows.append((c, v, metric, unit))
    if not rows:
        raise InputError.single("none of the runs has these metrics for these variables "
                                "and controllers", path=("metric",))
    return Comparison(runs, rows, base_index, setting_differences(runs))


def flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """``{"design.gamma": 20.0, "controllers.0.law": ...}`` from nested data (an empty
    list is a value of its own; an iterative walk, linear in the size of ``data``)."""
    out: dict[str, Any] = {}
    stack = [(prefix, data)]
    while stack:
        where, item = stack.pop()
        if isinstance(item, dict) and item:
            stack.extend((f"{where}{k}.", v) for k, v in reversed(item.items()))
        elif isinstance(item, list) and item:
            stack.extend((f"{where}{i}.", v) for i, v in reversed(list(enumerate(item))))
        elif isinstance(item, list):
            out[where[:-1]] = []
        elif not isinstance(item, dict):
            out[where[:-1]] = item
    return out


def setting_differences(runs: list[Run]) -> list[tuple[str, list[str]]]:
    """Dotted settings whose values differ between the runs' resolved scenarios (linear
    in the number of settings: their union is a dict, each value is written once)."""
    flat = [flatten(r.resolved) if r.resolved else None for r in runs]
    known = [f for f in flat if f is not None]
    if len(known) < 2:
        return []
    paths: dict[str, None] = {}
    for f in known:
        paths.update(dict.fromkeys(f))
    out = []
    for p in paths:
        if p.split(".")[0] in IGNORED_SETTINGS:
            continue
        # A setting one scenario does not have and one it sets to null are the same: not
        # set. A run without a manifest is left out (its settings are not known).
        vals = [None if f is None else f.get(p) for f in flat]
        known_vals = [v for v, f in zip(vals, flat, strict=True) if f is not None]
        first = known_vals[0]
        if all(type(v) is type(first) and v == first for v in known_vals[1:]):
            continue
        if len({json.dumps(v, sort_keys=True) for v in known_vals}) > 1:
            out.append((p, ["?" if f is None else "-" if v is None else _show(v)
                            for v, f in zip(vals, flat, strict=True)]))
    return out


def _show(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, str) else value


def _cell(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


#: The widest console or markdown table laid out side by side (one column per run);
#: a wider one is written in long form (one row per run).
MAX_WIDTH = 100


def _diverged(comp: Comparison, run: Run, row: tuple[str, str, str, str]) -> bool:
    return run.values.get((row[0], "total", "diverged"), 0) == 1


def _long(comp: Comparison) -> tuple[list[str], list[list[str]]]:
    """The table in long form: ``controller, variable, metric, unit, run, value`` (and
    the ratio to the baseline), the keys written once per group."""
    header = ["controller", "variable", "metric", "unit", "run", "value"]
    if comp.baseline is not None:
        header.append("/ baseline")  # (named under the table)
    out = []
    for row in comp.rows:
        base = comp.value(comp.runs[comp.baseline], row) if comp.baseline is not None else None
        for k, r in enumerate(comp.runs):
            v = comp.value(r, row)
            line = [*(row if k == 0 else ("", "", "", "")), r.label,
                    _cell(v) + (" *" if _diverged(comp, r, row) else "")]
            if base is not None:
                line.append("" if k == comp.baseline else _cell(
                    v / base if base != 0 and math.isfinite(base) else math.nan))
            out.append(line)
    return header, out


def render(comp: Comparison, fmt: str) -> str:
    """The table (and the setting differences) as ``table``, ``csv`` or ``markdown``.

    CSV is always one column per run. The console and markdown tables are too, unless
    that is wider than :data:`MAX_WIDTH` characters (long run labels, many runs): then
    they are in long form, one row per run."""
    header, body = comp.header(), comp.table()
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for line in body:
            w.writerow([repr(v) if isinstance(v, float) else v for v in line])
        return buf.getvalue()
    cells = [[_cell(v) for v in line] for line in body]
    flagged = False
    for line, row in zip(cells, comp.rows, strict=True):
        for k, r in enumerate(comp.runs):
            if _diverged(comp, r, row):
                line[4 + k] += " *"
                flagged = True
    widths = [max(len(h), *(len(line[k]) for line in cells)) for k, h in enumerate(header)]
    if sum(widths) + 2 * (len(widths) - 1) > MAX_WIDTH:
        header, cells = _long(comp)
        widths = [max(len(h), *(len(line[k]) for line in cells)) for k, h in enumerate(header)]
    keys = 5 if header[4] == "run" else 4  # left-aligned columns
    note = ["* diverged: metrics cover the run up to the divergence"] if flagged else []
    if keys == 5 and comp.baseline is not None:
        note.append(f"baseline: {comp.runs[comp.baseline].label}")
    if fmt == "markdown":
        out = ["| " + " | ".join(_md(h) for h in header) + " |",
               "|" + "|".join(" --- " if k < keys else " ---: " for k in range(len(header)))
               + "|"]
        out += ["| " + " | ".join(_md(c) for c in line) + " |" for line in cells]
        out += ["", *note] if note else []
        if comp.settings:
            out += ["", "Settings that differ:", "",
                    "| setting | " + " | ".join(_md(r.label) for r in comp.runs) + " |",
                    "|" + " --- |" * (len(comp.runs) + 1)]
            out += ["| " + " | ".join(_md(x) for x in (p, *vals)) + " |"
                    for p, vals in comp.settings]
        missing = _no_manifest(comp)
        if missing:
            out += ["", missing]
        return "\n".join(out) + "\n"
    out = ["  ".join(h.ljust(widths[k]) if k < keys else h.rjust(widths[k])
                     for k, h in enumerate(header))]
    out += ["  ".join(c.ljust(widths[k]) if k < keys else c.rjust(widths[k])
                      for k, c in enumerate(line)) for line in cells]
    out += [*note, ""]
    out += settings_lines(comp)
    return "\n".join(out) + "\n"


def _no_manifest(comp: Comparison) -> str:
    """Which runs have no manifest (so no known settings or tracked states)."""
    missing = [r for r in comp.runs if r.manifest is None]
    if not missing:
        return ""
    folders = [r.path if r.path.is_dir() else r.path.parent for r in missing]
    where = ", ".join(f"{r.label} ({folder / 'manifest.json'})"
                      for r, folder in zip(missing, folders, strict=True))
    whose = "its" if len(missing) == 1 else "their"
    return (f"no manifest: {where}; {whose} settings and tracked states are not known "
            "(every state's rows are shown)")


def settings_lines(comp: Comparison) -> list[str]:
    missing = _no_manifest(comp)
    known = [r for r in comp.runs if r.manifest is not None]
    if not comp.settings:
        if len(known) >= 2:
            head = "settings: the resolved scenarios agree"
            head += " (of the runs with a manifest)" if missing else ""
        else:
            head = "settings: not compared (fewer than two runs have a manifest)"
        return [head, *([missing] if missing else [])]
    out = ["settings that differ (resolved scenarios; - not set, ? no manifest):"]
    width = max(len(p) for p, _ in comp.settings)
    for p, vals in comp.settings:
        out.append(f"  {p.ljust(width)}  " + "  |  ".join(
            f"{r.label}: {v}" for r, v in zip(comp.runs, vals, strict=True)))
    return out + ([missing] if missing else [])


def _md(text: object) -> str:
    return str(text).replace("|", "\\|")


def plot(comp: Comparison, metric: str, path: Path) -> None:
    """Bars of ``metric`` per run, one series per controller and variable, on a linear
    axis (a panel per unit); a diverged run's value is an ``x``, as a missing one."""
    from ..plots import write_compare_plot

    series: dict[str, list[float]] = {}
    units: dict[str, str] = {}
    variables = list(dict.fromkeys(r[1] for r in comp.rows if r[2] == metric))
    for row in comp.rows:
        if row[2] != metric:
            continue
        label = f"{row[0]} {row[1]}"  # the variable in the label: the axis names it
        # a diverged run's metrics cover only the time before: drawn as missing (x)
        series[label] = [math.nan if _diverged(comp, r, row) else comp.value(r, row)
                         for r in comp.runs]
        units[label] = row[3]
    what = f"{metric} of {variables[0]}" if len(variables) == 1 else metric
    from .writers import replace_file

    replace_file(path, lambda tmp: write_compare_plot(
        f"{metric} across runs (linear scale)", [r.label for r in comp.runs], series, what,
        tmp, units=units, metric=metric), what="figure", suffix=path.suffix)
