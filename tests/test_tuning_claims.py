"""The numbers of docs/uncertainty.md, "What the tuning found", from the two committed
tune studies run again (about six minutes of CPU, hence ``slow``; `make test-slow`).

The studies are deterministic (fixed sampler and realisation seeds, one process), so
every figure the page states is read back from their ``trials.csv`` and
``importance.csv`` here: the thesis design's values, the counts of infeasible trials,
the best trial, the competitors' margins, the importances, the per-band optimum of gamma
and the ends of the aircraft's Pareto front.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

from .conftest import ROOT

pytestmark = pytest.mark.slow

PAGE = ROOT / "docs" / "uncertainty.md"


@pytest.fixture(scope="module")
def section() -> str:
    text = PAGE.read_text()
    start = text.index("### What the tuning found")
    return " ".join(text[start:].split())  # one line: phrases may wrap anywhere


@pytest.fixture(scope="module")
def studies(tmp_path_factory) -> dict[str, tuple[pd.DataFrame, pd.DataFrame, str]]:
    out = tmp_path_factory.mktemp("tune")
    found = {}
    for name in ("msd_cart3", "aircraft_flight_path"):
        result = CliRunner().invoke(app, ["tune", str(ROOT / "configs" / "tune" / f"{name}.yaml"),
                         "--out", str(out), "--jobs", "1", "--no-plots"])
        assert result.exit_code == 0, result.output
        found[name] = (pd.read_csv(out / name / "trials.csv"),
                       pd.read_csv(out / name / "importance.csv"),
                       (out / name / "best.yaml").read_text())
    return found


def importance(table: pd.DataFrame, objective: str, parameter: str) -> float:
    row = table[(table["objective"] == objective) & (table["parameter"] == parameter)]
    return float(row["importance"].iloc[0])


def test_the_chain_study_is_as_the_page_says(section, studies):
    trials, imp, _ = studies["msd_cart3"]
    err = "objective:squaring/cart3_pos/rms_error/p95"
    eff = "constraint:squaring/total/control_effort/p95"
    base = trials[trials["number"] == 0].iloc[0]
    assert f"p95 RMS error of {base[err]:.5f} m at a p95 effort of {base[eff]:.3f}" in section
    infeasible = int((trials["feasible"] == 0).sum())
    assert f"{len(trials)} TPE trials, {infeasible} needed more effort" in section
    assert f"none of the {len(trials) - infeasible} others beat the thesis design" in section
    feasible = trials[trials["feasible"] == 1].sort_values(err)
    assert int(feasible["number"].iloc[0]) == 0  # "the best feasible trial is ... trial 0"
    worse = feasible[err].iloc[1:3].to_numpy() / feasible[err].iloc[0] - 1
    assert "5\u20136 % worse" in section and np.all((worse > 0.045) & (worse < 0.065)), worse
    objective = "squaring/cart3_pos/rms_error/p95"
    for label, parameter in (("Q weight", "design.Q.weight"),
                             ("R of u2 (the force on cart 4)", "design.R.1"),
                             ("gamma", "design.gamma"), ("R of u1", "design.R.0")):
        assert f"{label} {importance(imp, objective, parameter):.2f}" in section, label
    gamma = trials["param:design.gamma"]
    bands = {"below 5": (0, 5), "between 5 and 10": (5, 10),
             "between 10 and 40": (10, 40), "above 40": (40, np.inf)}
    for words, (lo, hi) in bands.items():
        best = feasible[err][(gamma[feasible.index] >= lo) & (gamma[feasible.index] < hi)]
        shown = re.search(rf"(\d\.\d+) m (?:with gamma )?{words}", section)
        assert shown, words
        assert float(shown.group(1)) == pytest.approx(best.min(), rel=0.06), words


def test_the_aircraft_study_is_as_the_page_says(section, studies):
    trials, imp, best_yaml = studies["aircraft_flight_path"]
    err = "objective:squaring/gamma_fp/rms_error/mean"
    eff = "objective:squaring/total/control_effort/mean"
    base = trials[trials["number"] == 0].iloc[0]
    assert f"gives {base[err]:.4f} rad at an effort of {base[eff]:.1f}" in section
    points = trials[[err, eff]].to_numpy()
    front = [i for i, p in enumerate(points)
             if not any((q <= p).all() and (q < p).any() for q in points)]
    assert 0 in list(trials.index[front])  # "it is itself on the Pareto front"
    ends = trials.iloc[front].sort_values(err)
    lo, hi = ends.iloc[0], ends.iloc[-1]
    assert (f"runs from {lo[err]:.4f} rad at an effort of {lo[eff]:.0f} to "
            f"{hi[err]:.3f} rad at {hi[eff]:.2f}") in section
    # best.yaml is the point closest to the utopia point; the page names its parameters.
    number = int(re.search(r"closest to the utopia point, trial (\d+)", best_yaml).group(1))
    best = trials[trials["number"] == number].iloc[0]
    assert f"gamma = {best['param:design.gamma']:.0f}, weight {best['param:design.Q.weight']:.2g}" \
        .replace("e+08", "e8") in section
    assert f"flight-path error of {best[err]:.5f} rad" in section
    assert f"{base[err] / best[err]:.1f}\u00d7 lower than the thesis design's" in section
    assert f"for {best[eff] / base[eff]:.2f}\u00d7 its effort" in section
    objective, effort = "squaring/gamma_fp/rms_error/mean", "squaring/total/control_effort/mean"
    assert f"importance {importance(imp, objective, 'design.gamma'):.2f} for the error" \
        in section
    assert f"importance {importance(imp, effort, 'design.Q.weight'):.2f} for the effort" \
        in section
    small = [importance(imp, o, p) for o in (objective, effort)
             for p in ("design.R.0", "design.R.1")]
    assert "importances 0.03 to 0.12" in section
    assert round(min(small), 2) == 0.03 and round(max(small), 2) == 0.12
