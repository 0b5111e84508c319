"""Monte Carlo over disturbance realisations and uncertain plants.

Realisation ``i`` uses seed ``realisation_seeds(base, N)[i]`` (``SeedSequence.spawn``),
so each is independent and reproducible on its own with ``smcsq run --seed <seed>``.
Without plant uncertainty, realisations are simulated in batches (the linear path
integrates a whole batch in one loop). With it, each realisation draws its plant from
the same seed (:mod:`smcsq.studies.uncertainty`) and simulates it with the laws designed once on
the nominal plant. Only metrics are kept, so memory does not grow with ``N``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..base.errors import InputError
from ..base.workers import worker_count
from ..files.results import METRIC_COLUMNS, unit_rows
from ..simulation.runner import (
    Prepared,
    design_controllers,
    exogenous_inputs,
    prepare,
    realisation_seeds,
    score_controller,
)
from ..simulation.scenario import ScenarioSpec
from .uncertainty import draw, plant_generator, realise

if TYPE_CHECKING:
    import pandas as pd

BATCH = 16
MC_COLUMNS = ("realisation", "seed", "scenario", "controller", "variable", "metric", "value",
              "unit")
SUMMARY_COLUMNS = ("scenario", "controller", "variable", "metric", "count", "mean", "std",
                   "p05", "p50", "p95", "unit")
DRAW_COLUMNS = ("realisation", "seed", "parameter", "draw", "value")
# Statistics over the realisations in which the controller did not diverge.
AGGREGATES = ("mean", "median", "p95", "worst")
DISTRIBUTION_COLUMNS = ("scenario", "controller", "variable", "metric", "count",
                        "fraction_diverged", *AGGREGATES)
# Run bookkeeping, not performance: no distribution is reported for these.
_BOOKKEEPING = frozenset({"diverged", "simulated_time", "divergence_time"})


@dataclass
class MonteCarlo:
    """Per-realisation metric rows and their summary."""

    spec: ScenarioSpec
    prepared: Prepared
    seeds: list[int]
    rows: list[tuple]
    draws: list[tuple] | None = None  # DRAW_COLUMNS, for an uncertain plant
    _tables: dict = field(default_factory=dict, repr=False, compare=False)

    def frame(self) -> pd.DataFrame:
        """The rows as a table (built once: the summary, distributions, plots and the
        command's report all read it)."""
        if self._tables.get("rows") != len(self.rows):  # rows appended since: rebuild
            import pandas as pd  # only when tables are built: pandas costs 0.5 s to import

            self._tables = {"rows": len(self.rows),
                            "frame": pd.DataFrame(self.rows, columns=list(MC_COLUMNS))}
        return self._tables["frame"]

    def _table(self, name: str, build: Callable[[pd.DataFrame], pd.DataFrame]
               ) -> pd.DataFrame:
        frame = self.frame()
        if name not in self._tables:
            self._tables[name] = build(frame)
        return self._tables[name]

    def summary(self) -> pd.DataFrame:
        return self._table("summary", summarise)

    def distributions(self) -> pd.DataFrame:
        return self._table("distributions", distributions)

    def diverged_counts(self) -> dict[str, int]:
        f = self.frame()
        d = f[(f["variable"] == "total") & (f["metric"] == "diverged")]
        return {str(k): int(v) for k, v in d.groupby("controller")["value"].sum().items()}


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Mean, sample standard deviation and 5/50/95th percentiles per metric."""
    keys = ["scenario", "controller", "variable", "metric", "unit"]
    grouped = frame.groupby(keys, sort=False, dropna=False)["value"]
    out = grouped.agg(count="count", mean="mean", std="std")
    q = grouped.quantile([0.05, 0.5, 0.95]).unstack()
    out["p05"], out["p50"], out["p95"] = q[0.05], q[0.5], q[0.95]
    out["std"] = out["std"].fillna(0.0)
    return out.reset_index()[list(SUMMARY_COLUMNS)]


def aggregate(values: np.ndarray, how: str) -> float:
    """``mean``, ``median``, ``p95`` (linear interpolation between order statistics) or
    ``worst`` (largest) of ``values``; NaN for an empty set. The tuner and the Monte
    Carlo tables share this function, so a tuned objective reads back bit for bit."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return float("nan")
    if how == "mean":
        return float(np.mean(v))
    if how == "median":
        return float(np.median(v))
    if how == "p95":
        with np.errstate(invalid="ignore"):  # inf - inf between two infinite samples
            p = float(np.percentile(v, 95.0))
        if math.isnan(p) and not np.isnan(v).any():
            return _p95_infinite(np.sort(v))
        return p
    if how == "worst":
        return float(np.max(v))
    raise ValueError(f"unknown aggregate {how!r}; valid: {', '.join(AGGREGATES)}")


def _p95_infinite(s: np.ndarray) -> float:
    """The 95th percentile of the sorted ``s`` when an order statistic it interpolates
    between is infinite (a reaching time of a realisation that never reaches the
    surface): numpy's interpolation ``b - (b - a)(1 - t)`` then computes inf - inf and
    gives NaN, where the interpolation is the infinite statistic (both equal: that one;
    ``t = 0``: ``a``). NaN only between -inf and inf."""
    x = 0.95 * (s.size - 1)  # < size - 1: a single value never gets here (no NaN)
    lo = math.floor(x)
    a, b = s[lo], s[lo + 1]
    t = x - lo
    if a == b or t == 0.0:
        return float(a)
    if math.isinf(a) and math.isinf(b):
        return math.nan
    return float(a if math.isinf(a) else b)


def distributions(frame: pd.DataFrame) -> pd.DataFrame:
    """Per controller and metric: how many realisations did not diverge, the fraction
    that did, and the mean, median, p95 and worst (largest) value over those that did
    not (a diverged run's metrics cover only the time before it diverged)."""
    import pandas as pd

    flags = frame[(frame["variable"] == "total") & (frame["metric"] == "diverged")]
    diverged = {(r.controller, r.realisation) for r in flags.itertuples() if r.value > 0}
    counts = flags.groupby("controller", sort=False)["realisation"].nunique()
    out = []
    keys = ["scenario", "controller", "variable", "metric"]
    for key, group in frame.groupby(keys, sort=False):
        if key[3] in _BOOKKEEPING:
            continue
        keep = [(key[1], r) not in diverged for r in group["realisation"]]
        values = group["value"].to_numpy()[np.asarray(keep, dtype=bool)]
        total = int(counts.get(key[1], 0))
        n_div = sum(1 for c, _ in diverged if c == key[1])
        out.append((*key, int(values.size), n_div / total if total else float("nan"),
                    *(aggregate(values, how) for how in AGGREGATES)))
    return pd.DataFrame(out, columns=list(DISTRIBUTION_COLUMNS))


def realisation(spec: ScenarioSpec, designs: tuple, seed: int,
                controllers: list[str] | None = None
                ) -> tuple[list[tuple], np.ndarray, np.ndarray]:
    """Metric rows of one realisation (the plant drawn from ``seed`` when the scenario
    is uncertain, disturbances from ``seed``), simulated with ``designs`` (from
    :func:`~smcsq.simulation.runner.design_controllers` on the nominal plant); also the draws and
    the resulting parameter values."""
    if spec.uncertainty is not None:
        numbers = draw(spec.uncertainty, plant_generator(seed))
        drawn, values = realise(spec, numbers)
    else:
        numbers = values = np.zeros(0)
        drawn = spec
    prepared = prepare(drawn, designs=designs)
    exo = exogenous_inputs(prepared, [seed])
    names = [c.name for c in spec.controllers] if controllers is None else controllers
    rows = [(drawn.name, name, *row) for name in names
            for row in unit_rows(drawn, name, score_controller(prepared, name, [seed], exo)[0],
                                 _sliding_count(prepared, name))]
    return rows, numbers, values


def _sliding_count(prepared: Prepared, name: str) -> int | None:
    """Components of the controller's sliding variable (``None`` without one)."""
    W = prepared.designs[name].W
    return None if W is None else W.shape[0]


def metric_index(rows: list[tuple]) -> dict[tuple[str, str, str], float]:
    """``(controller, variable, metric) -> value`` from metric rows (columns by name)."""
    col = {c: i for i, c in enumerate(METRIC_COLUMNS)}
    ic, iv, im, ix = col["controller"], col["variable"], col["metric"], col["value"]
    return {(r[ic], r[iv], r[im]): r[ix] for r in rows}


def _batches(seeds: list[int], size: int) -> Iterator[tuple[int, list[int]]]:
    for start in range(0, len(seeds), size):
        yield start, seeds[start:start + size]


# Memory of a Monte Carlo's tidy rows, which are held until the tables are written: about
# 190 bytes per row as tuples (measured with tracemalloc on aircraft_gust and a chain) and
# as much again while the table is built. README, "Limits".
MC_BYTES_PER_ROW = 400
MAX_MC_BYTES = 2 ** 30


def _check_rows(done: int, rows: int, count: int) -> None:
    """Refuse, after the first realisations, a set whose rows would exceed
    :data:`MAX_MC_BYTES` (nothing is written before the whole set has run)."""
    per = rows / max(done, 1)
    estimate = per * count * MC_BYTES_PER_ROW
    if estimate > MAX_MC_BYTES:
        raise InputError.single(
            f"{count:,} realisations of {per:.0f} metric rows each need about "
            f"{estimate / 2 ** 30:.1f} GiB, above the {MAX_MC_BYTES // 2 ** 30} GiB limit for a "
            f"Monte Carlo's rows; at most {int(MAX_MC_BYTES / (per * MC_BYTES_PER_ROW)):,} "
            "realisations of this scenario fit", ("monte_carlo", "realisations"))


def _uncertain(spec: ScenarioSpec) -> bool:
    return spec.uncertainty is not None and bool(spec.uncertainty.parameters)


def _run_batch(spec: ScenarioSpec, designs: tuple, prepared: Prepared, start: int,
               chunk: list[int]) -> tuple[list[tuple], list[tuple] | None, int]:
    """Rows (``MC_COLUMNS``), draws (``DRAW_COLUMNS``, uncertain plants) and the number
    of realisations with a diverged controller, of realisations ``start, start + 1, ...``
    with seeds ``chunk``."""
    rows: list[tuple] = []
    diverged = 0
    if _uncertain(spec):
        labels = spec.uncertainty.labels
        draws: list[tuple] = []
        for i, seed in enumerate(chunk, start):
            metric_rows, numbers, values = realisation(spec, designs, seed)
            rows.extend((i, seed, *row) for row in metric_rows)
            draws.extend((i, seed, label, float(d), float(v))
                         for label, d, v in zip(labels, numbers, values, strict=True))
            diverged += any(r[2] == "total" and r[3] == "diverged" and r[4] == 1.0
                            for r in metric_rows)
        return rows, draws, diverged
    exo = exogenous_inputs(prepared, chunk)
    per_controller = {c.name: score_controller(prepared, c.name, chunk, exo)
                      for c in spec.controllers}
    for b, seed in enumerate(chunk):
        hit = False
        for name, scored in per_controller.items():
            for row in unit_rows(spec, name, scored[b], _sliding_count(prepared, name)):
                rows.append((start + b, seed, spec.name, name, *row))
                hit |= row[0] == "total" and row[1] == "diverged" and row[2] == 1.0
        diverged += hit
    return rows, None, diverged


# A pool worker's scenario: designed once per worker (deterministic, so every worker's
# laws equal the parent's bit for bit) -- the loops hold closures and are not pickled.
_WORKER: tuple[ScenarioSpec, tuple, Prepared] | None = None


def _worker_init(spec: ScenarioSpec) -> None:
    global _WORKER
    designs = design_controllers(spec)
    _WORKER = (spec, designs, prepare(spec, designs=designs))


def _worker_batch(start: int, chunk: list[int]) -> tuple[list[tuple], list[tuple] | None, int]:
    assert _WORKER is not None
    return _run_batch(*_WORKER, start, chunk)


def _pooled(spec: ScenarioSpec, batches: list[tuple[int, list[int]]], jobs: int
            ) -> Iterator[tuple[list[tuple], list[tuple] | None, int]]:
    """Each batch's result, in order, from ``jobs`` worker processes; on an interrupt
    the workers are stopped, not waited for."""
    from ..base.workers import abandon, process_pool

    with process_pool(jobs, _worker_init, (spec,)) as pool:
        futures = [pool.submit(_worker_batch, start, chunk) for start, chunk in batches]
        try:
            for future in futures:
                yield future.result()
        except BaseException:
            abandon(pool)
            raise


# A Dask worker's designs, per thread (a worker may run several tasks at once, and a
# scenario's prepared loops are not shared between threads): designed once per worker
# thread and Monte Carlo set, the same bits as the parent's.
_DASK = threading.local()


def _dask_batch(token: str, spec: ScenarioSpec, start: int, chunk: list[int]
                ) -> tuple[list[tuple], list[tuple] | None, int]:
    """One batch on a Dask worker (``token`` names the Monte Carlo set it belongs to)."""
    cache = getattr(_DASK, "entries", None)
    if cache is None or token not in cache:
        designs = design_controllers(spec)
        cache = _DASK.entries = {token: (spec, designs, prepare(spec, designs=designs))}
    return _run_batch(*cache[token], start, chunk)


def _on_dask(spec: ScenarioSpec, batches: list[tuple[int, list[int]]], scheduler: str
             ) -> Iterator[tuple[list[tuple], list[tuple] | None, int]]:
    """Each batch's result, in order, from the cluster at ``scheduler``; a worker that
    dies has its batches computed again elsewhere (the rows do not depend on where)."""
    import uuid

    from .cluster import client

    token = uuid.uuid4().hex
    with client(scheduler) as c:
        shared = c.scatter(spec, broadcast=True)  # sent once, not with every batch
        futures = [c.submit(_dask_batch, token, shared, start, chunk, pure=False)
                   for start, chunk in batches]
        for future, (start, chunk) in zip(futures, batches, strict=True):
            try:
                result = future.result()
            except Exception as exc:
                # The cluster's own failures (its workers kept dying): said, not a
                # traceback; an error of the simulation comes back as itself.
                if type(exc).__module__.split(".")[0] not in ("distributed", "tornado"):
                    raise
                raise InputError.single(
                    f"the cluster could not run realisations {start} to "
                    f"{start + len(chunk) - 1}: {type(exc).__name__}: {exc}; nothing "
                    "written", file=f"--scheduler {scheduler}") from None
            yield result
            future.release()


def run_monte_carlo(spec: ScenarioSpec, count: int, *, batch: int = BATCH,
                    jobs: int | None = None, scheduler: str | None = None,
                    progress: Callable[[int, int], None] | None = None) -> MonteCarlo:
    """Simulate ``count`` realisations of ``spec`` (base seed ``spec.seed``);
    ``progress(realisations, diverged)`` is called after each batch (diverged: how
    many of the batch's realisations had a diverged controller).

    Batches of ``batch`` realisations run in ``jobs`` worker processes (default: one
    per usable core, never more than there are batches:
    :func:`smcsq.base.workers.worker_count`; 1 runs them here), or on the Dask cluster
    whose scheduler is at ``scheduler``. The result does not depend on either: realisation
    ``i`` is simulated from its own seed with the same laws wherever it runs, and the
    rows are kept in realisation order."""
    designs = design_controllers(spec)
    prepared = prepare(spec, designs=designs)
    if count > batch:  # one probe realisation (seed s_0, which spawn(1) and spawn(N) share)
        first = realisation_seeds(spec.seed, 1)
        if _uncertain(spec):
            probe = len(realisation(spec, designs, first[0])[0])
        else:
            exo = exogenous_inputs(prepared, first)
            probe = sum(len(unit_rows(spec, c.name, score_controller(prepared, c.name, first,
                                                                     exo)[0],
                                      _sliding_count(prepared, c.name)))
                        for c in spec.controllers)
        _check_rows(1, probe, count)
    seeds = realisation_seeds(spec.seed, count)
    batches = list(_batches(seeds, batch))
    workers = worker_count(jobs, len(batches))
    if scheduler is not None:
        results = _on_dask(spec, batches, scheduler)
    elif workers > 1:
        results = _pooled(spec, batches, workers)
    else:
        results = (_run_batch(spec, designs, prepared, start, chunk) for start, chunk in batches)
    rows: list[tuple] = []
    draws: list[tuple] | None = [] if _uncertain(spec) else None
    for (_, chunk), (batch_rows, batch_draws, diverged) in zip(batches, results, strict=True):
        rows.extend(batch_rows)
        if draws is not None and batch_draws is not None:
            draws.extend(batch_draws)
        if progress is not None:
            progress(len(chunk), diverged)
    return MonteCarlo(spec=spec, prepared=prepared, seeds=seeds, rows=rows, draws=draws)


def plot_panels(spec: ScenarioSpec) -> list[tuple[str, str, str]]:
    """What the distribution figure shows, ``(variable, metric, label)``: the tracked
    states' RMS and largest error, each input's control effort and the total effort
    (where the inputs' units agree)."""
    plant = spec.plant
    out = []
    for i in spec.tracked:
        name = plant.state_names[i]
        out += [(name, "rms_error", f"RMS error {name}"),
                (name, "max_abs_error", f"max |error| {name}")]
    out += [(u, "control_effort", f"control effort {u}") for u in plant.input_names]
    out.append(("total", "control_effort", "total control effort (eq. 123)"))
    return out


def metric_values(rows: list[tuple], wanted: list[tuple[str, str, str]]
                  ) -> tuple[dict[tuple[str, str, str], np.ndarray], dict[tuple[str, str], str]]:
    """Per (controller, variable, metric) of ``wanted``, the values over the
    realisations (in realisation order), and the unit per (variable, metric)."""
    keys = {(v, m) for v, m, _ in wanted}
    values: dict[tuple[str, str, str], list[float]] = {}
    units: dict[tuple[str, str], str] = {}
    for row in rows:
        _, _, _, controller, variable, metric, value, unit = row
        if (variable, metric) in keys:
            values.setdefault((controller, variable, metric), []).append(float(value))
            units[(variable, metric)] = unit
    return {k: np.asarray(v) for k, v in values.items()}, units
