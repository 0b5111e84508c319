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

from .results import unit_rows
from .simulation import Prepared, exogenous_inputs, prepare, realisation_seeds, score_controller
from .spec import ScenarioSpec

if TYPE_CHECKING:
    import pandas as pd

BATCH = 16
MC_COLUMNS = ("realisation", "seed", "scenario", "controller", "variable", "metric", "value",
              "unit")
SUMMARY_COLUMNS = ("scenario", "controller", "variable", "metric", "count", "mean", "std",
                   "p05", "p50", "p95", "unit")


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
    keys = ["scenario", "controller", "variable", "metric", "unit"]
    grouped = frame.groupby(keys, sort=False, dropna=False)["value"]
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
    sliding = {c.name: None if prepared.designs[c.name].W is None
               else prepared.designs[c.name].W.shape[0] for c in spec.controllers}
    rows: list[tuple] = []
    for start, chunk in _batches(seeds, batch):
        exo = exogenous_inputs(prepared, chunk)
        per_controller = {c.name: score_controller(prepared, c.name, chunk, exo)
                          for c in spec.controllers}
        for b, seed in enumerate(chunk):
            for name, scored in per_controller.items():
                for row in unit_rows(spec, name, scored[b], sliding[name]):
                    rows.append((start + b, seed, spec.name, name, *row))
    return MonteCarlo(spec=spec, prepared=prepared, seeds=seeds, rows=rows)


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
