"""Running sweeps: executors (serial, local process pool, Dask), resume, progress,
and the combined outputs (``sweep.csv``, thesis-layout tables, heat maps).

A local worker installs each point's directory itself (its files never travel
through the pool's pipe); so does a Dask worker that shares the parent's file system (it
sees a probe file the parent made in the points folder), while one elsewhere returns the
files as bytes and the parent writes them: the same function writes all of them, so the
trees are identical. Point directories are the
source of truth: ``sweep.csv`` and the tables are assembled from them, streaming, at
the end (also after ``--resume``), so nothing holds all points' data in memory.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import json
import math
import os
import re
import shutil
import stat
import tempfile
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from ..base.progress import Interrupted, Progress
from ..files.config.sweep import LoadedSweep, Point
from ..files.precision import install, tolerance
from ..files.results import atomic_directory, file_checksums, fmt, write_csv, write_json
from ..files.writers import replace_file

__all__ = ["Interrupted", "Progress", "SweepOutcome", "assemble", "run_sweep"]

POINTS_DIR = "points"
FAILURE_COLUMNS = ("point", "point_id", "stage", "error")
# Metrics whose table entry is the controller's total; the others are read off the
# point's tracked state.
TOTAL_METRICS = frozenset({"control_effort", "applied_control_effort", "chattering",
                           "diverged", "simulated_time", "divergence_time", "steady_rms_s"})


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point (plain data: picklable, small)."""

    index: int
    name: str
    id: str
    data: dict[str, Any]
    base_dir: str
    source: str
    values: dict[str, Any]
    plots: bool
    timeseries: bool
    formats: tuple[str, ...] = ("png",)
    provenance: dict[str, Any] | None = None  # the sweep's, computed once in the parent
    # Where a worker on this machine installs the point itself (the local and serial
    # executors): its files then never travel back to the parent. None: the files come
    # back as bytes and the parent installs them.
    points_dir: str | None = None
    # A Dask worker may be elsewhere: it installs the point itself only if it sees this
    # file, which the parent made in ``points_dir`` (the same file system: this machine,
    # or a folder the cluster shares); otherwise the files come back as bytes.
    probe: str | None = None


@dataclass
class PointResult:
    index: int
    name: str
    id: str
    files: dict[str, bytes] = field(default_factory=dict)
    diverged: list[str] = field(default_factory=list)
    error: str | None = None
    compute_seconds: float = 0.0
    total_seconds: float = 0.0
    installed: bool = False  # the worker wrote the point directory (PointTask.points_dir)


@functools.cache
def _scratch() -> str | None:
    """Where a worker renders a point before handing its bytes back: a memory file system
    (``/dev/shm``) when there is one, else the default temporary folder. Creating and
    removing the scratch folders on a disk cost 8 ms a point here, on tmpfs 0.15 ms."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


def run_point(task: PointTask) -> PointResult:
    """Validate, simulate and render one point into bytes (runs in a worker)."""
    from ..base import sharing
    from ..files.config import Source, scenario_from_data
    from ..files.config.sweep import scenario_key
    from ..simulation.runner import prepare
    from .runs import fill_run, simulate_scenario, write_run

    start = time.perf_counter()
    result = PointResult(task.index, task.name, task.id)
    try:
        # The sweep's validation of this very point, when this process has it (a
        # forked worker, the serial executor): the same scenario and designs.
        memo = sharing.active()
        known = None if memo is None else memo.get(
            "scenario", scenario_key(task.data, task.base_dir, task.source, task.name))
        if known is not None:
            loaded, designs = known
            outcome = simulate_scenario(loaded.spec, prepare(loaded.spec, designs))
        else:
            loaded = scenario_from_data(Source(data=task.data, file=task.source),
                                        base_dir=Path(task.base_dir), name=task.name)
            outcome = simulate_scenario(loaded.spec)
        result.compute_seconds = time.perf_counter() - start
        result.diverged = outcome.diverged
        options = {"resolved": loaded.resolved(), "source": task.source, "plots": task.plots,
                   "timeseries": task.timeseries, "stride": loaded.output.timeseries_stride,
                   "formats": task.formats,
                   "extra_manifest": {"sweep_point": {"id": task.id, "index": task.index,
                                                      "values": task.values},
                                      **({"provenance": task.provenance}
                                         if task.provenance is not None else {})},
                   "margins": False}  # ~20 ms a law: `smcsq design` reports them
        if task.points_dir is not None and (task.probe is None or os.path.exists(
                os.path.join(task.points_dir, task.probe))):  # straight into its folder
            try:
                _install_point(Path(task.points_dir), task.name,
                               lambda folder: fill_run(outcome, folder, **options))
                result.installed = True
            except OSError:
                if task.probe is None:  # a local worker: its parent could not either
                    raise
                # A Dask worker that sees the folder but may not write it (another user):
                # the parent writes the point.
        if not result.installed:
            with tempfile.TemporaryDirectory(prefix="smcsq-point-", dir=_scratch()) as tmp:
                target = Path(tmp) / "point"
                write_run(outcome, target, **options)
                result.files = {p.name: p.read_bytes() for p in sorted(target.iterdir())}
    except Exception:  # one failing point must not stop the sweep; its error is recorded
        result.error = traceback.format_exc(limit=8)
    result.total_seconds = time.perf_counter() - start
    return result


def run_batch(tasks: list[PointTask]) -> list[PointResult]:
    """Several points per task, so each task does real work; the points share their
    LQR solutions where their plant, Q and R are the same, and other results of the
    inputs they have in common (:mod:`smcsq.base.sharing`: each result is what the point
    alone gives)."""
    from ..base import sharing

    with sharing.shared(sharing.SWEEPS):
        return [run_point(t) for t in tasks]


def _batches(tasks: list[PointTask], size: int, workers: int = 0) -> list[list[PointTask]]:
    """Consecutive points, ``size`` a batch; with ``workers`` (the default batch size),
    the batches shrink towards the end (to a quarter of what is left per worker), so
    that no worker is left with a long last batch while the others idle."""
    out = []
    i = 0
    while i < len(tasks):
        n = size if not workers else max(1, min(size, (len(tasks) - i) // (4 * workers)))
        out.append(tasks[i:i + n])
        i += n
    return out


def execute_serial(tasks: list[PointTask], **_: Any) -> Iterator[PointResult]:
    for task in tasks:
        yield run_batch([task])[0]


def _abandon(pool: ProcessPoolExecutor) -> None:
    from ..base.workers import abandon

    abandon(pool)


def execute_local(tasks: list[PointTask], *, jobs: int, batch: int, guided: bool = False,
                  **_: Any) -> Iterator[PointResult]:
    """A process pool with a bounded number of batches in flight; on an interrupt the
    workers are stopped, not waited for. ``guided``: see :func:`_batches`."""
    from ..base.workers import process_pool

    batches = _batches(tasks, batch, jobs if guided else 0)
    in_flight: set[Future] = set()
    # The shared factory: workers ignore Ctrl-C, end with the parent, stop cleanly on
    # SIGTERM, and are forked on Linux (they start with the designs validated here).
    with process_pool(jobs) as pool:
        pending = iter(batches)
        try:
            for b in pending:
                in_flight.add(pool.submit(run_batch, b))
                if len(in_flight) >= 4 * jobs:
                    done, in_flight = wait(in_flight, return_when=FIRST_COMPLETED)
                    for f in done:
                        yield from f.result()
            while in_flight:
                done, in_flight = wait(in_flight, return_when=FIRST_COMPLETED)
                for f in done:
                    yield from f.result()
        except BaseException:
            _abandon(pool)
            raise


def execute_dask(tasks: list[PointTask], *, scheduler: str, batch: int, guided: bool = False,
                 **_: Any) -> Iterator[PointResult]:
    """The same batches on a ``dask.distributed`` cluster (``pip install smcsq[dask]``).
    A worker that dies loses the batches it held; the scheduler computes them again on
    another worker, and a point's files do not depend on which worker made them."""
    from .cluster import client, threads

    with client(scheduler) as c:
        from dask.distributed import as_completed

        workers = threads(c) if guided else 0
        batches = {c.submit(run_batch, b, pure=False): b
                   for b in _batches(tasks, batch, workers)}
        for future in as_completed(list(batches)):
            try:
                results = future.result()
            except Exception as exc:  # e.g. its workers kept dying (dask's KilledWorker)
                message = f"the cluster could not run this point: {type(exc).__name__}: {exc}"
                results = [PointResult(t.index, t.name, t.id, error=message)
                           for t in batches[future]]
            yield from results
            future.release()  # its points are installed: the cluster may forget them


EXECUTORS: dict[str, Callable[..., Iterator[PointResult]]] = {
    "serial": execute_serial, "local": execute_local, "dask": execute_dask}


def _loads(data: bytes) -> Any:
    """JSON through orjson (a 1,000-point sweep's manifests: 0.28 -> 0.05 s), json
    where it is missing; either raises a ValueError for what is not JSON (orjson also
    for NaN literals, which smcsq never writes: such a point is recomputed)."""
    try:
        import orjson
    except ImportError:  # pragma: no cover - orjson is a core dependency
        return json.loads(data)
    return orjson.loads(data)


def _read_complete(folder: Path, point: Point) -> tuple[dict[str, Any], str] | None:
    """A point directory's manifest and ``metrics.csv`` text if the directory is
    complete (it appears atomically), holds this point and every file is as written
    (a truncated or edited metrics.csv is recomputed); None otherwise. Each file is
    read once."""
    import hashlib

    from ..base.errors import InputError
    from ..files.readers import MAX_RESULT_BYTES, read_bytes

    if not _real_folder(folder):  # a link or a file where the point was: recomputed
        return None
    try:  # regular files inside the point's folder, size-capped (no FIFO waited for)
        data = _loads(read_bytes(folder / "manifest.json", root=folder,
                                 max_bytes=MAX_RESULT_BYTES))
        metrics = read_bytes(folder / "metrics.csv", root=folder)
    except (InputError, OSError, ValueError, RecursionError):
        return None
    entry = data.get("sweep_point") if isinstance(data, dict) else None
    if not isinstance(entry, dict) or entry.get("id") != point.id:
        return None  # not this point's, or an edited manifest: recomputed
    sums = data.get("file_sha256")
    if not isinstance(sums, dict) or "metrics.csv" not in sums:
        return None
    try:
        others = file_checksums(folder, [n for n in sums if n != "metrics.csv"])
    except (InputError, OSError):  # a listed file gone, or one that is not the point's
        return None
    if others != {n: v for n, v in sums.items() if n != "metrics.csv"} or (
            hashlib.sha256(metrics).hexdigest() != sums["metrics.csv"]):
        return None
    try:
        return data, metrics.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _real_folder(path: Path) -> bool:
    """``path`` is a folder itself, not a link to one."""
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


def check_sweep_folder(root: Path, points: Iterable[Point]) -> None:
    """Before any point runs: the sweep's folder, its ``points`` folder and the files
    the sweep writes there are what a sweep writes (no link, no FIFO or folder where a
    table goes), and no point folder to be replaced holds files smcsq did not write
    there. Raises InputError naming every problem (nothing has been written)."""
    from ..base.errors import InputError
    from ..files.results import foreign_entries
    from ..files.writers import check_target

    problems: list[InputError] = []
    for path in (root, root / POINTS_DIR, root / "tables"):
        if os.path.islink(path):
            problems.append(InputError.single(
                "is a symbolic link; a sweep writes into folders of its own, never through "
                "a link: remove the link, or choose another --out or --name", file=str(path)))
        elif os.path.lexists(path) and not path.is_dir():
            problems.append(InputError.single(
                "exists and is not a folder, so the sweep cannot write there: move it "
                "away, or choose another --out or --name", file=str(path)))
    if problems:
        raise InputError.merge(problems)
    for name in ("sweep.csv", "sweep.json", "failures.csv"):
        try:
            check_target(root / name, "sweep's table")
        except InputError as exc:
            problems.append(exc)
    for p in points:
        folder = root / POINTS_DIR / p.name
        if not _real_folder(folder):
            continue  # absent, or a link or file where the point was: replaced (the link
            # is removed, not followed)
        try:
            foreign = foreign_entries(folder, figures=True)
        except OSError as exc:
            foreign = [f"(unreadable: {exc.strerror})"]
        if foreign:
            problems.append(InputError.single(
                f"holds {', '.join(foreign[:8])}{' ...' if len(foreign) > 8 else ''}, which "
                "smcsq did not write there (the point's manifest does not list it); "
                "rerunning the point replaces its folder whole and would delete it: move it "
                "away (--resume keeps complete points as they are)", file=str(folder)))
        if len(problems) >= 20:
            break
    if problems:
        raise InputError.merge(problems)


def _complete(folder: Path, point: Point) -> bool:
    """A point directory is complete and holds this point (see :func:`_read_complete`)."""
    return _read_complete(folder, point) is not None


@dataclass
class SweepOutcome:
    """What a sweep did: ``failed`` are the points that raised while running,
    ``invalid`` those whose values made an invalid scenario (never run); both are in
    ``failures.csv``."""

    directory: Path
    ran: int
    skipped: int
    failed: list[tuple[str, str]]
    diverged_points: int
    seconds: float
    compute_seconds: float
    invalid: list[tuple[str, str]] = field(default_factory=list)


def sweep_provenance(sweep: LoadedSweep, overrides: dict[str, Any]) -> dict[str, Any]:
    """The provenance every point's manifest records: the sweep file, its base scenario
    (and plant file), git facts and versions, looked up once here, in the parent."""
    from ..files.provenance import plant_file, provenance

    base = sweep.model.base
    base_path = None
    if isinstance(base, str):
        base_path = Path(base)
        if not base_path.is_absolute():
            base_path = Path(sweep.source.file).parent / base_path
    plant = None
    if isinstance(base, dict):
        plant = plant_file(base, sweep.source.file)
    elif base_path is not None:
        plant = _base_plant(base_path)
    return provenance({"sweep": sweep.source.file, "base_scenario": base_path,
                       "plant": plant}, overrides=overrides)


def _base_plant(base_path: Path) -> Path | None:
    from ..base.errors import InputError
    from ..files.config.yamlio import load_yaml
    from ..files.provenance import plant_file

    try:
        data = load_yaml(base_path).data
    except (InputError, OSError):
        return None
    return plant_file(data, str(base_path)) if isinstance(data, dict) else None


def run_sweep(sweep: LoadedSweep, out: Path, *, executor: str = "local", jobs: int = 1,
              scheduler: str | None = None, resume: bool = False, plots: bool | None = None,
              timeseries: bool | None = None, batch: int | None = None,
              progress: TextIO | None = None, formats: tuple[str, ...] = ("png",)
              ) -> SweepOutcome:
    """Run every (unfinished) valid point of ``sweep`` into ``out/<sweep name>/``; the
    invalid points go to ``failures.csv`` with their message.

    Ctrl-C stops the workers, writes the tables of the points finished so far and
    raises :class:`~smcsq.base.progress.Interrupted` (``--resume`` continues)."""
    root = out / sweep.name
    points_dir = root / POINTS_DIR
    check_sweep_folder(root, ())
    plots = sweep.model.output.plots if plots is None else plots
    timeseries = sweep.model.output.timeseries if timeseries is None else timeseries
    valid = sweep.valid_points
    invalid = [(p.name, p.error or "") for p in sweep.invalid_points]
    todo = [p for p in valid if not (resume and _complete(points_dir / p.name, p))]
    check_sweep_folder(root, todo)
    points_dir.mkdir(parents=True, exist_ok=True)
    _clean_leftovers(points_dir)
    skipped = len(valid) - len(todo)
    prov = sweep_provenance(sweep, {"plots": plots, "timeseries": timeseries,
                                    "resume": resume, "format": list(formats)})
    probe = None
    if executor == "dask":  # workers that see this file share our file system
        probe = f"{_PROBE}{os.getpid()}-{uuid.uuid4().hex}"
        (points_dir / probe).touch()
    tasks = [PointTask(index=p.index, name=p.name, id=p.id, data=p.data,
                       base_dir=str(sweep.base_dir), source=sweep.source.file, values=p.values,
                       plots=plots, timeseries=timeseries, formats=formats, provenance=prov,
                       points_dir=str(points_dir), probe=probe)
             for p in todo]
    if executor == "local":
        from ..base.workers import worker_count

        jobs = worker_count(jobs, len(tasks))
    guided = batch is None
    if batch is None:
        workers = jobs if executor != "serial" else 1
        batch = max(1, min(16, len(tasks) // (8 * max(1, workers)) or 1))
    start = time.perf_counter()
    bar = Progress(len(tasks), progress, skipped)
    failed: list[tuple[str, str]] = []
    diverged = 0
    compute = 0.0
    results = EXECUTORS[executor](tasks, jobs=jobs, batch=batch, scheduler=scheduler,
                                  guided=guided)
    interrupted = False
    try:
        for result in results:
            if result.error is not None:
                failed.append((result.name, result.error))
            else:
                if not result.installed:
                    _install_point(points_dir, result.name, result.files)
                diverged += bool(result.diverged)
                compute += result.compute_seconds
            bar.update(result.error is not None, bool(result.diverged))
    except KeyboardInterrupt:
        interrupted = True
        # An interrupt outside the executor (writing a result, the progress line) leaves
        # it suspended with its workers running: stop them before counting the points.
        with contextlib.suppress(KeyboardInterrupt):
            results.close()
    finally:
        bar.close()
        if probe is not None:
            with contextlib.suppress(OSError):
                (points_dir / probe).unlink()
    if interrupted:
        # The tables of what is finished (sweep.json lists the rest as incomplete).
        with contextlib.suppress(KeyboardInterrupt):
            assemble(sweep, root, failed, formats=formats)
        # Counted on disk: the workers install their points, some after the parent
        # stopped reading their results.
        complete = sum(_complete(points_dir / p.name, p) for p in valid)
        raise Interrupted(complete, len(valid), "points", "rerun with --resume")
    assemble(sweep, root, failed, formats=formats)
    return SweepOutcome(directory=root, ran=len(tasks), skipped=skipped, failed=failed,
                        diverged_points=diverged, seconds=time.perf_counter() - start,
                        compute_seconds=compute, invalid=invalid)


def _write_files(folder: Path, files: dict[str, bytes]) -> None:
    for name, content in files.items():
        (folder / name).write_bytes(content)


# Hidden folders a point is filled in, named as smcsq.files.results.atomic_directory names
# them (".<point>.tmp-<pid>-<tag>"), so either cleans the other's leftovers.
_LEFTOVER = re.compile(r"^\..+\.(tmp-(\d+)-[0-9a-f]+|old-.+)$")


_PROBE = ".smcsq-shared-"  # then the parent's pid and a random tag


def _clean_leftovers(points_dir: Path) -> None:
    """Remove the hidden folders of point writers that did not finish (a killed sweep),
    and the probe files of sweeps that were killed, once per sweep: one listing of the
    points folder rather than one a point."""
    with contextlib.suppress(OSError):
        for entry in os.scandir(points_dir):
            if entry.name.startswith(_PROBE):
                pid = entry.name[len(_PROBE):].split("-", 1)[0]
                if pid.isdigit() and not _alive(int(pid)):
                    with contextlib.suppress(OSError):
                        os.unlink(entry.path)
                continue
            match = _LEFTOVER.match(entry.name)
            if match is None:
                continue
            pid = match.group(2)
            if pid is None or not _alive(int(pid)):
                shutil.rmtree(entry.path, ignore_errors=True)


def _alive(pid: int) -> bool:
    from ..files.results import _alive as alive  # one liveness check for every leftover scan

    return alive(pid)


def _install_point(points_dir: Path, name: str,
                   files: dict[str, bytes] | Callable[[Path], None]) -> None:
    """Write a point's directory so that it appears whole or not at all: filled under
    a hidden name and renamed into place. A directory already there (a point rerun
    because it changed or was incomplete) is replaced by
    :func:`~smcsq.files.results.atomic_directory`; a new one needs a single rename, without
    the scan of the points folder for leftovers that ``atomic_directory`` makes on each
    call (done once per sweep instead: with 1,000 points that scan cost more than the
    writing)."""
    target = points_dir / name

    def fill(folder: Path) -> None:
        if callable(files):  # writes the files itself (a local worker)
            files(folder)
        else:
            _write_files(folder, files)

    if os.path.lexists(target) and not _real_folder(target):
        os.unlink(target)  # a link or a file where the point was (the link not followed)
    if not os.path.lexists(target):
        tmp = points_dir / f".{name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        os.mkdir(tmp)
        try:
            fill(tmp)
            os.rename(tmp, target)  # fails if a directory with files appeared meanwhile
            return
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    atomic_directory(target, fill)


def _plain_rows(text: str) -> list[str] | None:
    """The data rows of a point's ``metrics.csv`` as written, when every row has its six
    unquoted cells (smcsq's own files); None otherwise (see :func:`_metric_lines`)."""
    if '"' in text or "\r" in text:
        return None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    # Unquoted, no cell holds a comma: five commas a line (header included) is six
    # cells on every line unless the file was edited, and then its checksum failed.
    if lines and text.count(",") == 5 * len(lines) and lines[0].count(",") == 5:
        return lines[1:]
    return None


def _metric_lines(text: str) -> Iterator[tuple[str, list[str]]]:
    """Each data row of a point's ``metrics.csv`` as its CSV text (the cells as
    :func:`~smcsq.files.results.fmt` writes them) and its cells; a row of a point written
    before metrics.csv had units gets an empty unit. Rows without quotes (all of
    smcsq's own) are taken as written, the others are parsed and re-formatted."""
    if '"' in text or "\r" in text:
        rows = csv.reader(text.splitlines(keepends=True))
        next(rows, None)
        for row in rows:
            if len(row) == 5:
                row = [*row, ""]
            yield ",".join(fmt(c) for c in row), row
        return
    for line in text.split("\n")[1:]:
        if not line:
            continue
        row = line.split(",")
        if len(row) == 5:
            row.append("")
            line += ","
        yield line, row


def assemble(sweep: LoadedSweep, root: Path, failed: list[tuple[str, str]] | None = None,
             formats: tuple[str, ...] = ("png",)) -> list[str]:
    """Write ``sweep.csv``, ``tables/*.csv``, heat maps, ``failures.csv`` and
    ``sweep.json`` from the point directories (in point order)."""
    points_dir = root / POINTS_DIR
    axes = list(sweep.axis_names)
    table_axis = sweep.table_axis()
    wanted = set(sweep.model.tables.metrics) if sweep.model.tables else set()
    heat = sweep.model.heatmap_metric
    wanted_all = wanted | {heat, "control_effort", "diverged"}
    cells: dict[tuple[int, str, str], float] = {}  # (point, controller, metric) -> value
    point_units: dict[tuple[int, str], str] = {}  # (point, metric) -> its unit there
    first_manifest: dict = {}  # the plant's names and units, for the figures' labels
    controllers: list[str] = []
    missing: list[str] = []
    files = ["sweep.csv", "sweep.json"]
    header = ["point", "point_id", *axes, "scenario", "controller", "variable", "metric",
              "value", "unit"]
    from ..files.writers import clean_leftovers, removed_on_error, temporary_file

    clean_leftovers(root / "sweep.csv")  # of a sweep killed while writing it
    fd, tmp = temporary_file(root / "sweep.csv")
    with removed_on_error(tmp):
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(header) + "\n")
            for p in sweep.points:
                if p.error is not None:
                    continue
                found = _read_complete(points_dir / p.name, p)
                if found is None:
                    missing.append(p.name)
                    continue
                manifest, text = found
                first_manifest = first_manifest or manifest
                tracked = manifest.get("tracked_states")
                tracked_state = tracked[0] if tracked else None
                prefix = ",".join([fmt(p.name), p.id, *(fmt(p.values[a]) for a in axes)]) + ","
                plain = _plain_rows(text)
                if plain is not None:  # smcsq's own rows, taken as written
                    if plain:
                        fh.write(prefix + ("\n" + prefix).join(plain) + "\n")
                    rows: Iterable[list[str]] = (line.split(",") for line in plain)
                else:
                    lines = []
                    rows = []
                    for line, row in _metric_lines(text):
                        lines.append(prefix + line + "\n")
                        rows.append(row)
                    fh.write("".join(lines))
                for row in rows:
                    _, controller, variable, metric, value, unit = row[:6]
                    if controller not in controllers:
                        controllers.append(controller)
                    if metric in wanted_all:
                        key_variable = "total" if metric in TOTAL_METRICS else tracked_state
                        if variable == key_variable:
                            cells[(p.index, controller, metric)] = float(value)
                            point_units[(p.index, metric)] = unit
        install(tmp, root / "sweep.csv", tolerance(sweep.name))
    if sweep.model.tables is not None and table_axis is not None:
        files += _write_tables(sweep, root, cells, controllers, table_axis,
                               sorted(wanted | {"diverged"}))
    if controllers and (len(axes) == 1 or (len(axes) == 2 and sweep.model.mode == "grid")):
        files += _figure(sweep, root, cells, controllers, heat, point_units, first_manifest,
                         formats)
    # Always written (a header alone: nothing failed), so a script can read it.
    by_name = {p.name: p for p in sweep.points}
    rows = [(p.name, p.id, "validation", p.error) for p in sweep.invalid_points]
    rows += [(name, by_name[name].id if name in by_name else "", "run", error)
             for name, error in failed or []]
    replace_file(root / "failures.csv", lambda tmp: write_csv(tmp, FAILURE_COLUMNS, rows),
                 what="sweep's table")
    files.append("failures.csv")
    record = {
        "sweep": sweep.name, "source": sweep.source.file, "mode": sweep.model.mode,
        "overrides": [o.text if o.option != "--name" else f"name={o.text}"
                      for o in sweep.overrides],
        "axes": [{"label": a.name, "path": a.path, "values": a.resolved_values()}
                 for a in sweep.model.axes],
        "points": [{"name": p.name, "id": p.id, "values": p.values,
                    **({"error": p.error} if p.error is not None else {})}
                   for p in sweep.points],
        "invalid_points": [p.name for p in sweep.invalid_points],
        "incomplete_points": missing, "files": files}
    replace_file(root / "sweep.json", lambda tmp: write_json(tmp, record), what="sweep record")
    return files


def _figure(sweep: LoadedSweep, root: Path, cells: dict, controllers: list[str],
            metric: str, point_units: dict[tuple[int, str], str], manifest: dict,
            formats: tuple[str, ...]) -> list[str]:
    """``heatmap_<metric>`` for a 2-D grid, ``sweep_<metric>`` (the metric and the total
    control effort against the swept value) for one axis; diverged points marked, axes
    labelled with their settings' units, the base scenario's values marked."""
    import numpy as np

    from ..files.config.paths import path_keys
    from ..files.config.sweep import load_base
    from ..plots.labels import Names, parameter_label
    from ..plots.studies import write_heatmap, write_sweep_plot

    plant = manifest.get("plant") or {}
    names = Names(plant.get("states") or (), plant.get("state_units") or (),
                  plant.get("inputs") or (), plant.get("input_units") or (),
                  manifest.get("tracked_states") or ())
    try:  # the base scenario's value of each axis: the design point
        data: Any = load_base(sweep.model.base, sweep.source, Path(sweep.source.file).parent)[0]
    except Exception:
        data = {}
    base = {}
    for a in sweep.model.axes:
        node = data
        for key in path_keys(a.path):
            node = node[key] if isinstance(node, dict | list) and (
                key in node if isinstance(node, dict) else -len(node) <= key < len(node)) else None
        base[a.name] = node if isinstance(node, int | float | str) else None
    labels = {a.name: parameter_label(a.path, names) for a in sweep.model.axes}
    axis_values = [list(dict.fromkeys(p.values[n] for p in sweep.points)) for n in sweep.axis_names]
    variable = "total" if metric in TOTAL_METRICS else "tracked state"

    def value(p: Point, c: str, m: str) -> float:
        return math.nan if cells.get((p.index, c, "diverged")) else cells.get((p.index, c, m),
                                                                               math.nan)

    def grid(c: str, get: Callable[[Point], float]) -> Any:
        out = np.full([len(v) for v in axis_values][::-1], np.nan)
        for p in sweep.points:
            at = tuple(v.index(p.values[n]) for v, n in zip(axis_values, sweep.axis_names,
                                                             strict=True))[::-1]
            out[at] = get(p)
        return out

    diverged = {c: grid(c, lambda p, c=c: float(bool(cells.get((p.index, c, "diverged")))))
                > 0 for c in controllers}
    shown = ", ".join(f"{n} {base[n]:.3g}" if isinstance(base[n], float) else f"{n} {base[n]}"
                      for n in sweep.axis_names if base[n] is not None)
    design_label = f"base scenario ({shown})"
    if len(sweep.axis_names) == 2:
        x_name, y_name = sweep.axis_names
        unit = next((u for (_, m), u in point_units.items() if m == metric), "")
        return write_heatmap(
            f"{sweep.name}: {metric} of the {variable}", labels[x_name], axis_values[0],
            labels[y_name], axis_values[1],
            {c: grid(c, lambda p, c=c: value(p, c, metric)) for c in controllers}, root,
            f"heatmap_{metric}", metric=metric, unit=unit, formats=formats,
            diverged=diverged, design=(base[x_name], base[y_name]), design_label=design_label)
    (x_name,) = sweep.axis_names
    panels = []
    for m in dict.fromkeys([metric, "control_effort"]):
        what = "total" if m in TOTAL_METRICS else "tracked"
        found = [point_units.get((p.index, m)) for p in sweep.points]
        for unit in dict.fromkeys(u for u in found if u is not None):  # one panel per unit
            series = {c: grid(c, lambda p, c=c, m=m, unit=unit: value(p, c, m)
                              if point_units.get((p.index, m)) == unit else math.nan)
                      for c in controllers}
            label = f"total {m}" if what == "total" else f"{m} of the tracked state"
            panels.append((f"{label} [{unit or '1'}]", series))
    return write_sweep_plot(f"{sweep.name}: {metric} and control effort against {x_name}",
                            labels[x_name], axis_values[0], panels, diverged, root,
                            f"sweep_{metric}", formats=formats, design=base[x_name],
                            design_label=design_label)


def _write_tables(sweep: LoadedSweep, root: Path, cells: dict, controllers: list[str],
                  rows_axis: str, metrics: Iterable[str]) -> list[str]:
    """Thesis layout: one row per point (the rows axis last among the axis columns),
    one column per controller."""
    from ..files.writers import clean_leftovers, removed_on_error, temporary_file

    tables = root / "tables"
    tables.mkdir(exist_ok=True)
    others = [a for a in sweep.axis_names if a != rows_axis]
    written = []
    for metric in metrics:
        header = [*others, rows_axis, *controllers]
        rows = []
        for p in sweep.points:
            # A diverged run's metrics cover only the time before divergence: the table
            # shows nan there (diverged.csv says which; sweep.csv has the numbers).
            rows.append([*(p.values[a] for a in others), p.values[rows_axis],
                         *(cells.get((p.index, c, metric), math.nan)
                           if metric == "diverged" or not cells.get((p.index, c, "diverged"))
                           else math.nan for c in controllers)])
        clean_leftovers(tables / f"{metric}.csv")
        fd, tmp = temporary_file(tables / f"{metric}.csv")
        os.close(fd)
        with removed_on_error(tmp):
            write_csv(tmp, header, rows)
            install(tmp, tables / f"{metric}.csv", tolerance(sweep.name))
        written.append(f"tables/{metric}.csv")
    return written
