"""Monte Carlo over disturbance realisations.

Realisation ``i`` uses seed ``realisation_seeds(base, N)[i]`` (``SeedSequence.spawn``),
so each is independent and reproducible on its own with ``smcsq run --seed <seed>``.
Realisations are simulated in batches (the linear path integrates a whole batch in one
loop); only metrics are kept, so memory does not grow with ``N``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .simulation import Prepared, exogenous_inputs, prepare, realisation_seeds, score_controller
from .spec import ScenarioSpec

if TYPE_CHECKING:
    import pandas as pd

BATCH = 16
MC_COLUMNS = ("realisation", "seed", "scenario", "controller", "variable", "metric", "value")
SUMMARY_COLUMNS = ("scenario", "controller", "variable", "metric", "count", "mean", "std",
                   "p05", "p50", "p95")


@dataclass
class MonteCarlo:
    """Per-realisation metric rows and their summary."""

    spec: ScenarioSpec
    prepared: Prepared
    seeds: list[int]
    rows: list[tuple]

    def frame(self) -> pd.DataFrame:
        import pandas as pd  # only when tables are built: pandas costs 0.5 s to import

        return pd.DataFrame(self.rows, columns=list(MC_COLUMNS))

    def summary(self) -> pd.DataFrame:
        return summarise(self.frame())

    def diverged_counts(self) -> dict[str, int]:
        f = self.frame()
        d = f[(f["variable"] == "total") & (f["metric"] == "diverged")]
        return {str(k): int(v) for k, v in d.groupby("controller")["value"].sum().items()}


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Mean, sample standard deviation and 5/50/95th percentiles per metric."""
    keys = ["scenario", "controller", "variable", "metric"]
    grouped = frame.groupby(keys, sort=False)["value"]
    out = grouped.agg(count="count", mean="mean", std="std")
    q = grouped.quantile([0.05, 0.5, 0.95]).unstack()
    out["p05"], out["p50"], out["p95"] = q[0.05], q[0.5], q[0.95]
    out["std"] = out["std"].fillna(0.0)
    return out.reset_index()[list(SUMMARY_COLUMNS)]


def _batches(seeds: list[int], size: int) -> Iterator[tuple[int, list[int]]]:
    for start in range(0, len(seeds), size):
        yield start, seeds[start:start + size]


def run_monte_carlo(spec: ScenarioSpec, count: int, *, batch: int = BATCH) -> MonteCarlo:
    """Simulate ``count`` realisations of ``spec`` (base seed ``spec.seed``)."""
    prepared = prepare(spec)
    seeds = realisation_seeds(spec.seed, count)
    rows: list[tuple] = []
    for start, chunk in _batches(seeds, batch):
        exo = exogenous_inputs(prepared, chunk)
        per_controller = {c.name: score_controller(prepared, c.name, chunk, exo)
                          for c in spec.controllers}
        for b, seed in enumerate(chunk):
            for name, scored in per_controller.items():
                for row in scored[b]:
                    rows.append((start + b, seed, spec.name, name, *row))
    return MonteCarlo(spec=spec, prepared=prepared, seeds=seeds, rows=rows)


def tracked_metric_values(frame: pd.DataFrame, spec: ScenarioSpec) -> dict[str, np.ndarray]:
    """Per controller, the tracked states' RMS error and the total effort (for plots)."""
    out: dict[str, np.ndarray] = {}
    names = [spec.plant.state_names[i] for i in spec.tracked]
    for controller, group in frame.groupby("controller", sort=False):
        cols = []
        for name in names:
            sel = group[(group["variable"] == name) & (group["metric"] == "rms_error")]
            cols.append(sel["value"].to_numpy())
        sel = group[(group["variable"] == "total") & (group["metric"] == "control_effort")]
        cols.append(sel["value"].to_numpy())
        out[str(controller)] = np.column_stack(cols)
    return out
