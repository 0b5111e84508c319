"""Running sweeps: executors (serial, local process pool, Dask), resume, progress,
and the combined outputs (``sweep.csv``, thesis-layout tables, heat maps).

Workers return each point's files as bytes and the parent writes them, so a local
pool and a remote Dask cluster produce identical trees. Point directories are the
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
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from .config.sweep import LoadedSweep, Point
from .progress import Interrupted, Progress
from .results import atomic_directory, file_checksums, fmt, write_csv, write_json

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


@functools.cache
def _scratch() -> str | None:
    """Where a worker renders a point before handing its bytes back: a memory file system
    (``/dev/shm``) when there is one, else the default temporary folder. Creating and
    removing the scratch folders on a disk cost 8 ms a point here, on tmpfs 0.15 ms."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


def run_point(task: PointTask) -> PointResult:
    """Validate, simulate and render one point into bytes (runs in a worker)."""
    from .config import Source, scenario_from_data
    from .runs import simulate_scenario, write_run

    start = time.perf_counter()
    result = PointResult(task.index, task.name, task.id)
    try:
        loaded = scenario_from_data(Source(data=task.data, file=task.source),
                                    base_dir=Path(task.base_dir), name=task.name)
        outcome = simulate_scenario(loaded.spec)
        result.compute_seconds = time.perf_counter() - start
        result.diverged = outcome.diverged
        with tempfile.TemporaryDirectory(prefix="smcsq-point-", dir=_scratch()) as tmp:
            target = Path(tmp) / "point"
            write_run(outcome, target, resolved=loaded.resolved(), source=task.source,
                      plots=task.plots, timeseries=task.timeseries,
                      stride=loaded.output.timeseries_stride, formats=task.formats,
                      extra_manifest={"sweep_point": {"id": task.id, "index": task.index,
                                                      "values": task.values},
                                      **({"provenance": task.provenance}
                                         if task.provenance is not None else {})},
                      margins=False)  # ~20 ms a law: `smcsq design` reports them
            result.files = {p.name: p.read_bytes() for p in sorted(target.iterdir())}
    except Exception:  # one failing point must not stop the sweep; its error is recorded
        result.error = traceback.format_exc(limit=8)
    result.total_seconds = time.perf_counter() - start
    return result


def run_batch(tasks: list[PointTask]) -> list[PointResult]:
    """Several points per task, so each task does real work."""
    return [run_point(t) for t in tasks]


def _batches(tasks: list[PointTask], size: int) -> list[list[PointTask]]:
    return [tasks[i:i + size] for i in range(0, len(tasks), size)]


def execute_serial(tasks: list[PointTask], **_: Any) -> Iterator[PointResult]:
    for task in tasks:
        yield run_point(task)


def _worker_init() -> None:
    """In each pool worker: :func:`smcsq.workers.init_worker` (Ctrl-C is the parent's,
    a worker ends with its parent, SIGTERM never leaves half a result in the pipe)."""
    from .workers import init_worker

    init_worker()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    from .workers import stop_workers

    stop_workers(pool)


def execute_local(tasks: list[PointTask], *, jobs: int, batch: int, **_: Any
                  ) -> Iterator[PointResult]:
    """A process pool with a bounded number of batches in flight; on an interrupt the
    workers are stopped, not waited for."""
    batches = _batches(tasks, batch)
    in_flight: set[Future] = set()
    with ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init) as pool:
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
            for f in in_flight:
                f.cancel()
            _stop_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def execute_dask(tasks: list[PointTask], *, scheduler: str, batch: int, **_: Any
                 ) -> Iterator[PointResult]:
    """The same batches on a ``dask.distributed`` cluster (``pip install smcsq[dask]``)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        from .errors import InputError

        raise InputError.single("the dask executor needs dask.distributed: pip install "
                                "'smcsq[dask]'", ("executor",)) from None
    with Client(scheduler) as client:
        futures = [client.submit(run_batch, b, pure=False) for b in _batches(tasks, batch)]
        for future in as_completed(futures):
            yield from future.result()


EXECUTORS: dict[str, Callable[..., Iterator[PointResult]]] = {
    "serial": execute_serial, "local": execute_local, "dask": execute_dask}


def _complete(folder: Path, point: Point) -> bool:
    """A point directory is complete (it appears atomically) and holds this point."""
    manifest = folder / "manifest.json"
    if not manifest.is_file() or not (folder / "metrics.csv").is_file():
        return False
    try:
        data = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(data, dict) or data.get("sweep_point", {}).get("id") != point.id:
        return False
    # Every file as written (a truncated or edited metrics.csv is recomputed).
    sums = data.get("file_sha256")
    if not isinstance(sums, dict) or "metrics.csv" not in sums:
        return False
    try:
        return file_checksums(folder, list(sums)) == sums
    except OSError:
        return False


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
    from .provenance import plant_file, provenance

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
    from .config.yamlio import load_yaml
    from .errors import InputError
    from .provenance import plant_file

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
    raises :class:`~smcsq.progress.Interrupted` (``--resume`` continues)."""
    root = out / sweep.name
    points_dir = root / POINTS_DIR
    points_dir.mkdir(parents=True, exist_ok=True)
    plots = sweep.model.output.plots if plots is None else plots
    timeseries = sweep.model.output.timeseries if timeseries is None else timeseries
    valid = sweep.valid_points
    invalid = [(p.name, p.error or "") for p in sweep.invalid_points]
    todo = [p for p in valid if not (resume and _complete(points_dir / p.name, p))]
    skipped = len(valid) - len(todo)
    prov = sweep_provenance(sweep, {"plots": plots, "timeseries": timeseries,
                                    "resume": resume, "format": list(formats)})
    tasks = [PointTask(index=p.index, name=p.name, id=p.id, data=p.data,
                       base_dir=str(sweep.base_dir), source=sweep.source.file, values=p.values,
                       plots=plots, timeseries=timeseries, formats=formats, provenance=prov)
             for p in todo]
    if batch is None:
        workers = jobs if executor != "serial" else 1
        batch = max(1, min(16, len(tasks) // (8 * max(1, workers)) or 1))
    start = time.perf_counter()
    bar = Progress(len(tasks), progress, skipped)
    failed: list[tuple[str, str]] = []
    diverged = 0
    compute = 0.0
    run = EXECUTORS[executor]
    interrupted = False
    try:
        for result in run(tasks, jobs=jobs, batch=batch, scheduler=scheduler):
            if result.error is not None:
                failed.append((result.name, result.error))
            else:
                files = result.files
                atomic_directory(points_dir / result.name,
                                 lambda folder, files=files: _write_files(folder, files))
                diverged += bool(result.diverged)
                compute += result.compute_seconds
            bar.update(result.error is not None, bool(result.diverged))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    if interrupted:
        # The tables of what is finished (sweep.json lists the rest as incomplete).
        with contextlib.suppress(KeyboardInterrupt):
            assemble(sweep, root, failed, formats=formats)
        raise Interrupted(skipped + bar.done - len(failed), len(valid), "points",
                          "rerun with --resume")
    assemble(sweep, root, failed, formats=formats)
    return SweepOutcome(directory=root, ran=len(tasks), skipped=skipped, failed=failed,
                        diverged_points=diverged, seconds=time.perf_counter() - start,
                        compute_seconds=compute, invalid=invalid)


def _write_files(folder: Path, files: dict[str, bytes]) -> None:
    for name, content in files.items():
        (folder / name).write_bytes(content)


def _point_rows(path: Path) -> Iterator[list[str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        next(reader, None)
        yield from reader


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
    units: dict[str, str] = {}  # metric -> unit of the tabulated variable
    controllers: list[str] = []
    missing: list[str] = []
    files = ["sweep.csv", "sweep.json"]
    header = ["point", "point_id", *axes, "scenario", "controller", "variable", "metric",
              "value", "unit"]
    tmp = root / ".sweep.csv.tmp"
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for p in sweep.points:
            folder = points_dir / p.name
            if p.error is not None:
                continue
            if not _complete(folder, p):
                missing.append(p.name)
                continue
            tracked = json.loads((folder / "manifest.json").read_text()).get("tracked_states")
            tracked_state = tracked[0] if tracked else None
            prefix = ",".join([fmt(p.name), p.id, *(fmt(p.values[a]) for a in axes)]) + ","
            for row in _point_rows(folder / "metrics.csv"):
                if len(row) == 5:  # a point written before metrics.csv had units
                    row = [*row, ""]
                fh.write(prefix + ",".join(fmt(c) for c in row) + "\n")
                _, controller, variable, metric, value, unit = row[:6]
                if controller not in controllers:
                    controllers.append(controller)
                if metric in wanted_all:
                    key_variable = "total" if metric in TOTAL_METRICS else tracked_state
                    if variable == key_variable:
                        cells[(p.index, controller, metric)] = float(value)
                        units.setdefault(metric, unit)
    os.replace(tmp, root / "sweep.csv")
    if sweep.model.tables is not None and table_axis is not None:
        files += _write_tables(sweep, root, cells, controllers, table_axis,
                               sorted(wanted | {"diverged"}))
    if len(axes) == 2 and sweep.model.mode == "grid" and controllers:
        files += _heatmap(sweep, root, cells, controllers, heat, units.get(heat, ""), formats)
    # Always written (a header alone: nothing failed), so a script can read it.
    by_name = {p.name: p for p in sweep.points}
    rows = [(p.name, p.id, "validation", p.error) for p in sweep.invalid_points]
    rows += [(name, by_name[name].id if name in by_name else "", "run", error)
             for name, error in failed or []]
    write_csv(root / "failures.csv", FAILURE_COLUMNS, rows)
    files.append("failures.csv")
    write_json(root / "sweep.json", {
        "sweep": sweep.name, "source": sweep.source.file, "mode": sweep.model.mode,
        "overrides": [o.text if o.option != "--name" else f"name={o.text}"
                      for o in sweep.overrides],
        "axes": [{"label": a.name, "path": a.path, "values": a.resolved_values()}
                 for a in sweep.model.axes],
        "points": [{"name": p.name, "id": p.id, "values": p.values,
                    **({"error": p.error} if p.error is not None else {})}
                   for p in sweep.points],
        "invalid_points": [p.name for p in sweep.invalid_points],
        "incomplete_points": missing, "files": files})
    return files


def _heatmap(sweep: LoadedSweep, root: Path, cells: dict, controllers: list[str],
             metric: str, unit: str, formats: tuple[str, ...]) -> list[str]:
    import numpy as np

    from .plots import write_heatmap

    x_name, y_name = sweep.axis_names
    xs = list(dict.fromkeys(p.values[x_name] for p in sweep.points))
    ys = list(dict.fromkeys(p.values[y_name] for p in sweep.points))
    grids = {}
    for c in controllers:
        grid = np.full((len(ys), len(xs)), np.nan)
        for p in sweep.points:
            if not cells.get((p.index, c, "diverged")):
                grid[ys.index(p.values[y_name]), xs.index(p.values[x_name])] = cells.get(
                    (p.index, c, metric), np.nan)
        grids[c] = grid
    variable = "total" if metric in TOTAL_METRICS else "tracked state"
    return write_heatmap(f"{sweep.name}: {metric} of the {variable}; blank: diverged", x_name,
                         xs, y_name, ys, grids, root, f"heatmap_{metric}", metric=metric,
                         unit=unit, formats=formats)


def _write_tables(sweep: LoadedSweep, root: Path, cells: dict, controllers: list[str],
                  rows_axis: str, metrics: Iterable[str]) -> list[str]:
    """Thesis layout: one row per point (the rows axis last among the axis columns),
    one column per controller."""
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
        write_csv(tables / f"{metric}.csv", header, rows)
        written.append(f"tables/{metric}.csv")
    return written
