"""``smcsq report DIR``: static pages listing every run, sweep, Monte Carlo and tune
study under ``DIR``: ``DIR/index.html`` (one row per study, searchable, no images) and
one page per study, ``DIR/_report/<its folder>.html``, with its tables, figures,
warnings and manifest.

Studies are found by their files: a run by ``metrics.csv`` (its ``manifest.json`` adds
the details; the points of a sweep are shown with their sweep), a sweep by
``sweep.json``, ``sweep.csv`` or ``tables/``, a Monte Carlo by ``montecarlo.csv``, a tune
study by ``trials.csv`` or ``study.db``. A study's page and its anchor in the index are
named by its folder (``sweeps/msd_delay``), so they stay the same when other studies
are added; ``_report`` cannot be a study's folder (names start with a letter or digit).
The pages are self-contained: CSS and the search script are inline, figures and files
are linked by relative paths, nothing is fetched from a network. They are rendered from
jinja2 templates with autoescaping, so every name and text from the results is shown as
text.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any
from urllib.parse import quote

from ..base.errors import InputError
from .readers import check_regular, csv_rows, inside, json_object, read_head

FIGURE_SUFFIXES = (".png", ".svg")
#: Rows of a CSV shown on a page (the rest is in the linked file); the tables scroll in
#: their own box.
MAX_ROWS = 500
PAGES = "_report"
KINDS = {"run": ("run", "runs"), "sweep": ("sweep", "sweeps"),
         "montecarlo": ("Monte Carlo study", "Monte Carlo studies"),
         "tune": ("tuning study", "tuning studies")}


def plural(count: int, kind: str) -> str:
    """``1 run``, ``2 runs``, ``2 Monte Carlo studies``."""
    one, many = KINDS.get(kind, (kind, kind + "s"))
    return f"{count} {one if count == 1 else many}"


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    truncated: int = 0
    highlight: set[int] = field(default_factory=set)  # rows shown highlighted
    note: str = ""


@dataclass
class Entry:
    """One study: its row in the index and its page."""

    kind: str  # run | sweep | montecarlo | tune
    name: str
    folder: str  # relative to the report folder
    description: str = ""
    tables: list[tuple[str, Table]] = field(default_factory=list)
    figures: list[tuple[str, Path]] = field(default_factory=list)  # (caption, file)
    files: list[tuple[str, Path]] = field(default_factory=list)  # (name, file)
    warnings: list[str] = field(default_factory=list)
    manifest: str | None = None
    facts: list[tuple[str, str]] = field(default_factory=list)
    controllers: list[str] = field(default_factory=list)
    path: Path = field(default_factory=Path)  # the study's folder

    @property
    def anchor(self) -> str:
        """The study's id in the index and its page's name: its folder."""
        return self.folder if self.folder != "." else "_top"

    @property
    def page(self) -> str:
        """The page, relative to the report folder."""
        return f"{PAGES}/{self.anchor}.html"


def _cell(text: str) -> str:
    """A number at four significant digits (an integer as it is), any other text as
    it is."""
    if text.strip().lstrip("-").isdigit():
        return text
    try:
        v = float(text)
    except ValueError:
        return text
    if math.isnan(v) or math.isinf(v) or not text.strip():
        return text
    return f"{v:.4g}"


def read_table(path: Path, limit: int = MAX_ROWS, root: Path | None = None) -> Table:
    """The first ``limit`` rows of a CSV (and how many more there are); a malformed file,
    or one that is no regular file inside ``root``, raises InputError naming it
    (:func:`smcsq.files.readers.csv_rows`)."""
    rows_in = csv_rows(path, root=root)
    _, header = next(rows_in)
    rows, extra = [], 0
    for _, row in rows_in:
        if len(rows) < limit:
            rows.append([_cell(c) for c in row])
        else:
            extra += 1
    return Table(header, rows, extra)


def _metrics(path: Path, root: Path | None = None
             ) -> dict[tuple[str, str, str], tuple[str, str]]:
    rows = csv_rows(path, what="metrics table", root=root)
    _, header = next(rows)
    col = {name: i for i, name in enumerate(header)}
    if not {"controller", "variable", "metric", "value"} <= set(col):
        raise InputError.single("not a metrics table: the header must name controller, "
                                "variable, metric and value", file=str(path))

    def get(row: list[str], name: str) -> str:
        return row[col[name]] if name in col else ""

    out: dict[tuple[str, str, str], tuple[str, str]] = {}
    for line, r in rows:
        key = (get(r, "controller"), get(r, "variable"), get(r, "metric"))
        if key in out:  # which value would the page show? (compare and diff refuse it)
            raise InputError.single(f"not a metrics table: line {line} repeats the key of an "
                                    f"earlier row ({', '.join(k[:40] for k in key)})",
                                    file=str(path))
        out[key] = (get(r, "value"), get(r, "unit"))
    return out


def run_summary(metrics_csv: Path, manifest: dict[str, Any], root: Path | None = None
                ) -> Table:
    """Per controller: the tracked states' RMS error, each input's and the total
    control effort, and whether it diverged."""
    values = _metrics(metrics_csv, root)
    controllers = list(dict.fromkeys(c for c, _, _ in values))
    tracked = _strings(manifest.get("tracked_states"))
    inputs = _strings(_mapping(manifest.get("plant")).get("inputs"))
    columns = [(s, "rms_error", f"RMS error {s}") for s in tracked]
    columns += [(u, "control_effort", f"effort {u}") for u in inputs]
    columns.append(("total", "control_effort", "effort total"))
    columns = [c for c in columns if any((k, c[0], c[1]) in values for k in controllers)]
    header = ["controller"]
    for var, metric, label in columns:
        unit = next((values[(k, var, metric)][1] for k in controllers
                     if (k, var, metric) in values), "")
        header.append(f"{label} [{unit or '1'}]")
    header.append("diverged at [s]")
    rows = []
    for k in controllers:
        row = [k] + [_cell(values.get((k, var, metric), ("", ""))[0])
                     for var, metric, _ in columns]
        div = values.get((k, "total", "diverged"), ("0", ""))[0]
        row.append(_cell(values.get((k, "total", "divergence_time"), ("", ""))[0])
                   if div not in ("0", "0.0", "") else "no")
        rows.append(row)
    return Table(header, rows)


def monte_carlo_summary(path: Path, manifest: dict[str, Any], root: Path | None = None
                        ) -> Table:
    """Per controller: mean and 95th percentile over the realisations of each tracked
    state's RMS error and of the total control effort, and how many realisations
    diverged (``montecarlo_summary.csv`` has every metric)."""
    rows = csv_rows(path, what="Monte Carlo summary", root=root)
    _, header = next(rows)
    col = {name: i for i, name in enumerate(header)}
    need = {"controller", "variable", "metric", "mean", "p95"}
    if not need <= set(col):
        raise InputError.single("not a Monte Carlo summary: the header must name "
                                f"{', '.join(sorted(need))}", file=str(path))
    stats: dict[tuple[str, str, str], dict[str, str]] = {}
    controllers: list[str] = []
    for _, r in rows:
        key = (r[col["controller"]], r[col["variable"]], r[col["metric"]])
        stats[key] = {k: r[i] for k, i in col.items()}
        if key[0] not in controllers:
            controllers.append(key[0])
    tracked = _strings(manifest.get("tracked_states")) or list(dict.fromkeys(
        v for (_, v, m) in stats if m == "rms_error" and v != "total"))
    columns = [(s, "rms_error", f"RMS error {s}") for s in tracked]
    columns.append(("total", "control_effort", "effort total"))
    columns = [c for c in columns if any((k, c[0], c[1]) in stats for k in controllers)]
    out_header = ["controller"]
    for var, metric, label in columns:
        unit = next((stats[(k, var, metric)].get("unit", "") for k in controllers
                     if (k, var, metric) in stats), "")
        out_header += [f"{label} mean [{unit or '1'}]", f"{label} p95 [{unit or '1'}]"]
    out_header.append("diverged")
    counts = _mapping(_mapping(manifest.get("monte_carlo")).get("diverged"))
    total = _mapping(manifest.get("monte_carlo")).get("realisations")
    out = []
    for k in controllers:
        row = [k]
        for var, metric, _ in columns:
            s = stats.get((k, var, metric), {})
            row += [_cell(s.get("mean", "")), _cell(s.get("p95", ""))]
        n = counts.get(k)
        if n is None:  # the summary's own count: the mean of the 0/1 flag
            s = stats.get((k, "total", "diverged"), {})
            try:
                n = round(float(s.get("mean", "nan")) * float(s.get("count", "nan")))
            except ValueError:
                n = None
        row.append(f"{n} of {total}" if n is not None and total else
                   (str(n) if n is not None else ""))
        out.append(row)
    return Table(out_header, out)


def diverged_text(manifest: dict[str, Any]) -> str:
    """``pseudo_inverse 0 of 50, squaring 3 of 50``."""
    mc = _mapping(manifest.get("monte_carlo"))
    counts = _mapping(mc.get("diverged"))
    total = mc.get("realisations")
    of = f" of {total}" if total else ""
    return ", ".join(f"{name} {n}{of}" for name, n in counts.items()) or "none recorded"


def tune_trials(path: Path, manifest: dict[str, Any], root: Path | None = None) -> Table:
    """``trials.csv`` with each trial's result in words (``feasible``, ``infeasible``:
    a constraint violated, ``failed``) and the chosen trial (``best.yaml``) highlighted."""
    table = read_table(path, root=root)
    col = {name: i for i, name in enumerate(table.header)}
    chosen = _mapping(manifest.get("chosen")).get("number")
    if "state" in col:
        table.header.insert(col["state"] + 1, "result")
        for k, row in enumerate(table.rows):
            state = row[col["state"]]
            feasible = row[col["feasible"]] if "feasible" in col else ""
            if state == "COMPLETE":
                result = ("infeasible" if feasible in ("0", "0.0", "False", "false") else
                          "feasible" if feasible else "complete")
            else:
                result = state.lower()
            number = row[col["number"]] if "number" in col else ""
            if chosen is not None and number == _cell(str(chosen)):
                result += ", best (best.yaml)"
                table.highlight.add(k)
            row.insert(col["state"] + 1, result)
    if chosen is not None:
        table.note = f"best trial: number {chosen} (best.yaml), highlighted"
    return table


def _read_json(path: Path, root: Path) -> dict[str, Any]:
    """The object in ``path``, ``{}`` when there is no such file; a malformed file, or one
    that is no regular file inside ``root``, raises InputError naming it."""
    if not os.path.lexists(path):
        return {}
    return json_object(path, what=path.name, root=root)


def _strings(value: Any) -> list[str]:
    """A manifest's list of names as text (anything else in that field: none)."""
    return [str(v) for v in value] if isinstance(value, list) else []


def _mapping(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else {}


def _linkable(path: Path, root: Path) -> bool:
    """A file a page may link to: a regular file inside ``root`` (a link leaving it would
    show content from outside the results in the page)."""
    try:
        check_regular(path, root=root)
    except InputError:
        return False
    return True


def _figures(folder: Path, root: Path, order: list[str] | None = None
             ) -> list[tuple[str, Path]]:
    """Pictures of a folder, in the order the run wrote them (then by name)."""
    rank = {name: k for k, name in enumerate(order or [])}
    out = []
    for p in sorted(folder.iterdir(), key=lambda p: (rank.get(p.name, len(rank)), p.name)):
        if p.suffix.lower() in FIGURE_SUFFIXES and _linkable(p, root):
            if p.suffix.lower() == ".svg" and _linkable(p.with_suffix(".png"), root):
                continue  # one picture per figure
            out.append((p.stem.replace("_", " "), p))
    return out


def _files(folder: Path, root: Path, names: tuple[str, ...]) -> list[tuple[str, Path]]:
    return [(n, folder / n) for n in names if _linkable(folder / n, root)]


def _entry(root: Path, folder: Path, kind: str, name: str) -> Entry:
    rel = os.path.relpath(folder, root).replace(os.sep, "/")
    return Entry(kind=kind, name=name, folder=rel, path=folder)


def has_rows(path: Path, root: Path | None = None) -> bool:
    """A CSV file with at least one row below its header."""
    if not os.path.lexists(path):
        return False
    rows = csv_rows(path, root=root)
    next(rows, None)
    return next(rows, None) is not None


def _folder(path: Path, root: Path) -> bool:
    """``path`` is a folder inside ``root``; a link to a folder outside it is bad input
    (its files would be shown on a page), as a linked file is."""
    if path.is_symlink() and not inside(path, root):
        raise InputError.single(f"cannot read the folder: it is a symbolic link to "
                                f"{os.path.realpath(path)}, outside {root}; smcsq reads no "
                                "file outside the folder it was given", file=str(path))
    return path.is_dir()


def discover(root: Path) -> Iterator[tuple[str, Path]]:
    """``(kind, folder)`` of every study under ``root``, in path order; a sweep's
    points, hidden folders (a run being written) and the report's own pages are
    skipped. A run is a folder with ``metrics.csv`` (its ``manifest.json`` adds the
    details), a sweep one with ``sweep.json``, ``sweep.csv`` or ``tables/``."""
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")
                             and not (Path(dirpath) == root and d == PAGES))
        here = Path(dirpath)
        names = set(filenames)
        if "sweep.json" in names or "sweep.csv" in names or _folder(here / "tables", root):
            yield "sweep", here
            dirnames[:] = [d for d in dirnames if d != "points"]
        elif "montecarlo.csv" in names:
            yield "montecarlo", here
        elif "trials.csv" in names or "study.db" in names:
            yield "tune", here
        elif "metrics.csv" in names:  # a golden folder has no manifest
            yield "run", here


def build_entries(root: Path) -> list[Entry]:
    entries = []
    for kind, folder in discover(root):
        if kind == "run":
            manifest = _read_json(folder / "manifest.json", root)
            e = _entry(root, folder, kind, folder.name)
            resolved = _mapping(manifest.get("resolved_scenario"))
            e.description = str(resolved.get("description") or "")
            if manifest.get("scenario") and manifest["scenario"] != folder.name:
                e.facts.append(("scenario", str(manifest["scenario"])))
            plant = _mapping(manifest.get("plant"))
            e.facts += [("plant", str(plant.get("name", ""))),
                        ("tracked", ", ".join(_strings(manifest.get("tracked_states"))))]
            summary = run_summary(folder / "metrics.csv", manifest, root)
            e.tables.append(("summary", summary))
            e.controllers = [row[0] for row in summary.rows]
            diverged = [row[0] for row in summary.rows if row[-1] != "no"]
            if diverged:
                e.facts.append(("diverged", ", ".join(diverged)))
            e.figures = _figures(folder, root, _strings(manifest.get("files")))
            e.files = _files(folder, root, ("metrics.csv", "timeseries.csv", "manifest.json"))
            e.warnings = _strings(manifest.get("warnings"))
            e.manifest = json.dumps(manifest, indent=2) if manifest else None
            if not manifest:
                e.facts = [("manifest", "none in this folder (metrics only)")]
        elif kind == "sweep":
            data = _read_json(folder / "sweep.json", root)
            e = _entry(root, folder, kind, str(data.get("sweep") or folder.name))
            axes = [a for a in data.get("axes") or [] if isinstance(a, dict)]
            e.facts = [("axes", ", ".join(
                f"{a.get('label')} ({len(_strings(a.get('values')))} values)" for a in axes)),
                       ("points", str(len(_strings(data.get("points")))))]
            incomplete = data.get("incomplete_points")
            if incomplete:
                n = len(incomplete) if isinstance(incomplete, list) else 1
                e.warnings.append(f"{n} incomplete point{'s' if n != 1 else ''}")
            tables = folder / "tables"
            for t in sorted(tables.iterdir()) if _folder(tables, root) else []:
                if t.suffix == ".csv":
                    e.tables.append((f"tables/{t.name}", read_table(t, root=root)))
            failures = folder / "failures.csv"
            if has_rows(failures, root):  # always written; a header alone: none failed
                table = read_table(failures, root=root)
                count = len(table.rows) + table.truncated
                e.tables.append(("failures.csv", table))
                verb = "point failed or was" if count == 1 else "points failed or were"
                e.warnings.append(f"{count} {verb} invalid: see failures.csv")
            e.figures = _figures(folder, root)
            e.files = _files(folder, root, ("sweep.csv", "sweep.json", "failures.csv"))
            e.manifest = json.dumps(data, indent=2)
        elif kind == "montecarlo":
            manifest = _read_json(folder / "manifest.json", root)
            e = _entry(root, folder, kind, folder.name)
            mc = _mapping(manifest.get("monte_carlo"))
            e.facts = [("realisations", str(mc.get("realisations", ""))),
                       ("base seed", str(mc.get("base_seed", ""))),
                       ("diverged", diverged_text(manifest))]
            if os.path.lexists(folder / "montecarlo_summary.csv"):
                table = monte_carlo_summary(folder / "montecarlo_summary.csv", manifest, root)
                table.note = "every metric's statistics: montecarlo_summary.csv"
                e.tables.append(("summary per controller", table))
                e.controllers = [row[0] for row in table.rows]
            e.figures = _figures(folder, root)
            e.files = _files(folder, root, ("montecarlo.csv", "montecarlo_summary.csv",
                                      "montecarlo_distributions.csv", "manifest.json"))
            e.warnings = _strings(manifest.get("warnings"))
            e.manifest = json.dumps(manifest, indent=2) if manifest else None
        else:
            e = _entry(root, folder, kind, folder.name)
            manifest = _read_json(folder / "manifest.json", root)
            if os.path.lexists(folder / "trials.csv"):
                table = tune_trials(folder / "trials.csv", manifest, root)
                e.tables.append(("trials.csv", table))
                chosen = _mapping(manifest.get("chosen")).get("number")
                if chosen is not None:
                    e.facts.append(("best trial", f"{chosen} (best.yaml)"))
            e.figures = _figures(folder, root)
            e.files = _files(folder, root, ("trials.csv", "study.db", "best.yaml",
                                      "manifest.json"))
            e.manifest = json.dumps(manifest, indent=2) if manifest else None
        entries.append(e)
    return entries


def _environment() -> Any:
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    env = Environment(loader=PackageLoader("smcsq.files", "templates"),
                      autoescape=select_autoescape(default=True, default_for_string=True),
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                      keep_trailing_newline=True)
    return env


def _link(page_dir: Path, target: Path) -> str:
    return quote(os.path.relpath(target, page_dir).replace(os.sep, "/"))


def render_index(root: Path, entries: list[Entry]) -> str:
    counts: dict[str, int] = {}
    for e in entries:
        counts[e.kind] = counts.get(e.kind, 0) + 1
    return _environment().get_template("index.html").render(
        title=f"smcsq results: {root.name}", entries=entries,
        counts=[plural(counts[kind], kind) for kind in KINDS if kind in counts],
        href=lambda e: quote(e.page), folder=lambda e: _link(root, e.path) + "/")


def render_page(root: Path, e: Entry) -> str:
    page_dir = (root / e.page).parent
    return _environment().get_template("page.html").render(
        title=f"{e.name} ({KINDS.get(e.kind, (e.kind,))[0]})", e=e,
        index=_link(page_dir, root / "index.html") + "#" + quote(e.anchor),
        folder=_link(page_dir, e.path) + "/",
        files=[(n, _link(page_dir, p)) for n, p in e.files],
        figures=[(c, _link(page_dir, p)) for c, p in e.figures])


# kept for callers of the one-page report
def render(root: Path, entries: list[Entry]) -> str:
    return render_index(root, entries)


GENERATOR = '<meta name="generator" content="smcsq report">'


def _ours(path: Path) -> bool:
    """``path`` is a regular file that ``smcsq report`` wrote (its generator tag, or the
    title of the pages written before the tag was added); a link or a FIFO is not (and
    is neither followed nor waited for)."""
    head = read_head(path, 4096)
    return head is not None and (GENERATOR in head or "<title>smcsq results: " in head)


def _check_replaceable(path: Path) -> None:
    """Never replace what another command (a run named index.html) or a person put
    there: only a page this command wrote, or nothing."""
    if os.path.lexists(path) and not _ours(path):
        raise InputError.single(
            "is not a page smcsq report wrote, so it is not replaced; move it away or "
            "report on another folder", file=str(path))


def _page_folder(root: Path, page: Path) -> None:
    """Create the folders of ``page`` under ``root/_report`` one by one, none of them a
    link (a planted link would lead the page outside DIR)."""
    here = root
    for part in page.parent.relative_to(root).parts:
        here = here / part
        if here.is_symlink() or (os.path.lexists(here) and not here.is_dir()):
            raise InputError.single("is not a folder of the report's pages (a link or a "
                                    "file), so nothing is written into it; move it away",
                                    file=str(here))
        try:
            here.mkdir(exist_ok=True)
        except OSError as exc:
            raise InputError.single(f"cannot create the folder: {exc.strerror or exc}",
                                    file=str(here)) from None


def _remove_stale(root: Path, keep: set[Path]) -> None:
    """Pages of studies that are gone (only pages this command wrote)."""
    pages = root / PAGES
    if not pages.is_dir() or pages.is_symlink():
        return
    for dirpath, _, filenames in os.walk(pages, topdown=False):
        here = Path(dirpath)
        for name in filenames:
            p = here / name
            if p.suffix == ".html" and p not in keep and _ours(p):
                p.unlink()
        if here != pages and not any(here.iterdir()):
            here.rmdir()


def write_report(root: Path) -> tuple[Path, int]:
    """Write ``root/index.html`` and a page per study under ``root/_report/``; returns
    the index's path and the number of studies listed.

    Every file under ``root`` is read (:mod:`smcsq.files.readers`: regular files, links
    only inside ``root``) and every page rendered and checked before the first one is
    written; each page is then put in place whole (:mod:`smcsq.files.writers`), so a
    reader -- or a kill -- sees the old page or the new one, never half of one."""
    from .writers import clean_leftovers, write_bytes

    root = Path(root)
    if not root.is_dir():
        raise InputError.single("is not a folder (give the results folder to report on)",
                                file=str(root))
    target = root / "index.html"
    _check_replaceable(target)
    pages = root / PAGES
    if pages.is_symlink() or (os.path.lexists(pages) and not pages.is_dir()):
        raise InputError.single("is not the report's folder of pages, so it is not "
                                "written into; move it away", file=str(pages))
    entries = build_entries(root)
    pages: list[tuple[Path, Callable[[], str]]] = [
        (root / e.page, partial(render_page, root, e)) for e in entries]
    pages.append((target, partial(render_index, root, entries)))
    encoded = []
    for path, render in pages:
        _check_replaceable(path)
        try:
            # a folder name that is not UTF-8 (read as lone surrogates) fails here: in the
            # page's text, or where a link to it is URL-quoted
            encoded.append((path, render().encode("utf-8")))
        except UnicodeEncodeError as exc:
            raise InputError.single(f"cannot write the page: its text holds "
                                    f"{exc.object[exc.start]!r}, which UTF-8 cannot hold",
                                    file=str(path)) from None
    for path, data in encoded:
        _page_folder(root, path)
        clean_leftovers(path)  # of a report killed before its rename
        write_bytes(path, data, what="page")
    _remove_stale(root, {path for path, _ in encoded[:-1]})
    return target, len(entries)
