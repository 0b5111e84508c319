"""studies.montecarlo piece by piece, on a three-state plant small enough to simulate in
milliseconds: each realisation's rows against the single run of its seed (and of its
drawn plant), the realisation numbers, the count of diverged realisations each batch
reports, the one probe of the memory check, the laws designed once, where the batches
run, and the summary and distribution tables against numpy on hand-made frames (the
mutation survivors of mutation/results/montecarlo.json)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from smcsq.base import workers
from smcsq.base.errors import InputError
from smcsq.files.config import load_scenario
from smcsq.files.results import METRIC_COLUMNS
from smcsq.simulation import runner
from smcsq.studies import montecarlo
from smcsq.studies.montecarlo import (
    AGGREGATES,
    DISTRIBUTION_COLUMNS,
    MC_COLUMNS,
    SUMMARY_COLUMNS,
    MonteCarlo,
    aggregate,
    distributions,
    metric_index,
    metric_values,
    realisation,
    run_monte_carlo,
    summarise,
)
from smcsq.studies.runs import simulate_scenario
from smcsq.studies.uncertainty import draw, plant_generator, realise

# A triple integrator driven by two inputs; squaring's sliding variable has m = 2
# components ("mixed" units), pseudo_inverse's n = 3 (the states' units).
PLANT = """\
plant: {model: matrix, A: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]],
        B: [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]}
controllers: [squaring, pseudo_inverse]
design: {Q: [1.0, 1.0, 1.0], R: 1.0, gamma: 1.0}
"""
# White noise on x1; with |x| bounded by 1.7, of the first 8 realisations (base seed 0)
# 0 diverges under pseudo_inverse only, 1 and 5 under both, the others under neither.
NOISY = ("name: noisy\n" + PLANT + """\
disturbances:
  - {name: push, target: state, channel: x1, type: white_noise, intensity: 1.0,
     sample_time: 0.01}
simulation: {t_final: 1.0, dt: 0.01, divergence_threshold: 1.7}
""")
# An uncertain open-loop pole: of the first 8 drawn plants, 0, 1, 3, 5 and 6 diverge
# (both controllers), 2, 4 and 7 do not.
DRAWN = ("name: drawn\n" + PLANT + """\
initial_state: [0.1, 0.0, 0.0]
uncertainty:
  - {parameter: A, entry: [x1, x1], uniform: [0.0, 20.0]}
simulation: {t_final: 1.0, dt: 0.01}
""")


@pytest.fixture(scope="module")
def specs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mc")
    out = {}
    for name, text in (("noisy", NOISY), ("drawn", DRAWN)):
        path = folder / f"{name}.yaml"
        path.write_text(text)
        out[name] = load_scenario(path).spec
    return out


def _single(spec, seed: int) -> list[tuple]:
    """The metric rows of the plain single run of ``seed`` (another code path: the
    trajectories are scored one by one, the sliding width read off the trajectory); for
    an uncertain scenario, of the plant drawn from ``seed``."""
    if spec.uncertainty is not None:
        spec, _ = realise(spec, draw(spec.uncertainty, plant_generator(seed)))
    return simulate_scenario(dataclasses.replace(spec, seed=seed)).metrics


def _assert_rows_equal(got: list[tuple], want: list[tuple]) -> None:
    assert [r[:4] + r[5:] for r in got] == [r[:4] + r[5:] for r in want]
    np.testing.assert_allclose([float(r[4]) for r in got], [float(r[4]) for r in want],
                               rtol=1e-9, atol=1e-12)


def _diverged(rows: list[tuple]) -> set[str]:
    """Controllers of ``rows`` (METRIC_COLUMNS) flagged diverged."""
    return {r[1] for r in rows if r[2] == "total" and r[3] == "diverged" and r[4] == 1}


@pytest.mark.parametrize("name", ["noisy", "drawn"])
def test_each_realisation_is_its_seeds_single_run_and_each_batch_counts_its_diverged(
        specs, name):
    spec = specs[name]
    seeds = runner.realisation_seeds(spec.seed, 8)
    single = [_single(spec, s) for s in seeds]
    flagged = [_diverged(rows) for rows in single]
    # what the test has to see: diverged and undiverged realisations (for the noisy
    # one, also one in which only one controller diverged)
    assert 0 < sum(map(bool, flagged)) < 8
    if name == "noisy":
        assert flagged[0] == {"pseudo_inverse"}
    reported: list[tuple[int, int]] = []
    mc = run_monte_carlo(spec, 8, batch=3, jobs=1,
                         progress=lambda n, d: reported.append((n, d)))
    assert mc.seeds == seeds
    # progress(realisations, realisations with a diverged controller) per batch
    assert reported == [(len(b), sum(bool(flagged[i]) for i in b))
                        for b in ([0, 1, 2], [3, 4, 5], [6, 7])]
    # rows in realisation order, each numbered and seeded as its place in the set
    assert [r[0] for r in mc.rows] == sorted(r[0] for r in mc.rows)
    for i, seed in enumerate(seeds):
        mine = [r for r in mc.rows if r[0] == i]
        assert mine and {r[1] for r in mine} == {seed}
        _assert_rows_equal([r[2:] for r in mine], single[i])
    # the sliding variables and their units: pseudo_inverse's n = 3 components in the
    # states' units, squaring's m = 2 "mixed"
    s_units = {(r[3], r[4]): r[7] for r in mc.rows if r[4].startswith("s")}
    assert {v for c, v in s_units if c == "pseudo_inverse"} == {"s1", "s2", "s3"}
    assert {v for c, v in s_units if c == "squaring"} == {"s1", "s2"}
    assert s_units[("squaring", "s1")] == "mixed"
    assert s_units[("pseudo_inverse", "s1")] == spec.plant.state_units[0] != "mixed"
    # the diverged count of each controller
    want = {c.name: sum(c.name in f for f in flagged) for c in spec.controllers}
    assert mc.diverged_counts() == want
    if name == "drawn":  # each realisation's draws, numbered as its rows
        assert [d[0] for d in mc.draws] == list(range(8))
        assert [d[1] for d in mc.draws] == seeds


def test_distributions_exclude_the_diverged_realisations_of_each_controller(specs):
    spec = specs["noisy"]
    mc = run_monte_carlo(spec, 8, batch=3, jobs=1)
    frame = mc.frame()
    dist = mc.distributions()
    assert list(dist.columns) == list(DISTRIBUTION_COLUMNS)
    flags = frame[(frame["variable"] == "total") & (frame["metric"] == "diverged")]
    for c in ("squaring", "pseudo_inverse"):
        bad = set(flags[(flags["controller"] == c) & (flags["value"] == 1)]["realisation"])
        assert 0 < len(bad) < 8
        sel = frame[(frame["controller"] == c) & (frame["variable"] == "x2")
                    & (frame["metric"] == "rms_error")]
        v = sel[~sel["realisation"].isin(bad)]["value"].to_numpy()
        row = dist[(dist["controller"] == c) & (dist["variable"] == "x2")
                   & (dist["metric"] == "rms_error")].iloc[0]
        assert row["count"] == 8 - len(bad) == v.size
        assert row["fraction_diverged"] == len(bad) / 8
        assert row["mean"] == pytest.approx(v.mean(), rel=1e-12)
        assert row["median"] == pytest.approx(np.median(v), rel=1e-12)
        assert row["worst"] == v.max()
    assert not dist["metric"].isin(["diverged", "simulated_time", "divergence_time"]).any()


def test_a_realisation_without_uncertainty_draws_nothing_and_scores_the_named_controllers(
        specs):
    spec = specs["noisy"]
    designs = runner.design_controllers(spec)
    seed = runner.realisation_seeds(spec.seed, 3)[2]
    rows, numbers, values = realisation(spec, designs, seed)
    assert numbers.shape == values.shape == (0,)
    _assert_rows_equal(rows, _single(spec, seed))
    only, _, _ = realisation(spec, designs, seed, ["pseudo_inverse"])
    assert only == [r for r in rows if r[1] == "pseudo_inverse"] and only
    # the rows are METRIC_COLUMNS, as metric_index reads them
    index = metric_index(rows)
    assert len(index) == len(rows)
    for r in rows:
        assert index[(r[1], r[2], r[3])] == r[4]
    col = {c: i for i, c in enumerate(METRIC_COLUMNS)}
    assert (col["controller"], col["variable"], col["metric"], col["value"]) == (1, 2, 3, 4)


def test_metric_index_reads_the_columns_by_name():
    rows = [("sc", "c1", "x1", "rms_error", 0.5, "m"),
            ("sc", "c2", "x1", "rms_error", 0.25, "m"),
            ("sc", "c1", "total", "diverged", 1, "1")]
    assert metric_index(rows) == {("c1", "x1", "rms_error"): 0.5,
                                  ("c2", "x1", "rms_error"): 0.25,
                                  ("c1", "total", "diverged"): 1}


def test_the_laws_are_designed_once_per_set_and_the_probe_is_realisation_0_alone(
        specs, monkeypatch):
    """The module's promise: every realisation is simulated with the laws designed once
    on the nominal plant; a set of more than one batch is checked against the memory
    limit after one probe realisation of seed s_0, a set of one batch is not probed."""
    designed: list[str] = []
    real_design = runner.design_controllers

    def design(spec):
        designed.append(spec.name)
        return real_design(spec)

    monkeypatch.setattr(runner, "design_controllers", design)
    monkeypatch.setattr(montecarlo, "design_controllers", design)
    scored: list[tuple[str, list[int]]] = []
    real_score = runner.score_controller

    def score(prepared, name, seeds, exogenous=None):
        scored.append((name, list(seeds)))
        return real_score(prepared, name, seeds, exogenous)

    monkeypatch.setattr(montecarlo, "score_controller", score)
    names = ["squaring", "pseudo_inverse"]
    for spec in (specs["noisy"], specs["drawn"]):
        s = runner.realisation_seeds(spec.seed, 5)
        for count, batch, probe in ((5, 2, True), (2, 2, False)):
            designed.clear()
            scored.clear()
            run_monte_carlo(spec, count, batch=batch, jobs=1)
            assert designed == [spec.name]
            if spec.uncertainty is None:  # a batch at a time, each controller
                chunks = [s[i:i + batch] for i in range(0, count, batch)]
            else:  # a realisation at a time
                chunks = [[x] for x in s[:count]]
            want = [[(c, chunk) for c in names] for chunk in ([s[:1]] if probe else [])
                    + chunks]
            assert scored == [x for part in want for x in part]


def test_a_set_too_large_for_memory_is_refused_after_the_probe(specs, monkeypatch):
    reported: list[int] = []
    for spec in (specs["noisy"], specs["drawn"]):
        per = len(run_monte_carlo(spec, 1, jobs=1).rows)  # realisation 0's rows
        monkeypatch.setattr(montecarlo, "MAX_MC_BYTES",
                            per * 7 * montecarlo.MC_BYTES_PER_ROW - 1)
        with pytest.raises(InputError, match=f"7 realisations of {per} metric rows each"):
            run_monte_carlo(spec, 7, batch=2, jobs=1, progress=lambda n, d: reported.append(n))
        assert reported == []  # nothing ran but the probe
        monkeypatch.setattr(montecarlo, "MAX_MC_BYTES", per * 7 * montecarlo.MC_BYTES_PER_ROW)
        assert len(run_monte_carlo(spec, 7, batch=2, jobs=1).seeds) == 7  # at the limit


def test_check_rows_estimates_from_the_rows_per_realisation_done():
    limit = montecarlo.MAX_MC_BYTES
    assert (montecarlo.MC_BYTES_PER_ROW, limit) == (400, 2 ** 30)
    fit = limit // (100 * 400)  # 26,843 realisations of 100 rows fit in 1 GiB
    montecarlo._check_rows(1, 100, fit)
    montecarlo._check_rows(4, 400, fit)  # 4 realisations done: 100 rows each
    for done, rows in ((1, 100), (4, 400)):
        with pytest.raises(InputError) as caught:
            montecarlo._check_rows(done, rows, fit + 1)
        text = str(caught.value)
        assert f"{fit + 1:,} realisations of 100 metric rows each need about 1.0 GiB" in text
        assert "above the 1 GiB limit" in text and f"at most {fit:,} realisations" in text


def test_check_rows_refuses_only_above_the_limit(monkeypatch):
    monkeypatch.setattr(montecarlo, "MAX_MC_BYTES", 100 * 1000 * 400)
    montecarlo._check_rows(1, 100, 1000)  # exactly at the limit: it fits
    with pytest.raises(InputError):
        montecarlo._check_rows(1, 100, 1001)


def _serial(spec, batches):
    designs = runner.design_controllers(spec)
    prepared = runner.prepare(spec, designs=designs)
    return (montecarlo._run_batch(spec, designs, prepared, start, chunk)
            for start, chunk in batches)


def test_jobs_choose_between_this_process_and_a_pool(specs, monkeypatch):
    """``jobs=1`` runs the batches here; ``jobs=2`` in a pool of 2 workers (never more
    than there are batches), with the rows of the serial run."""
    spec = specs["noisy"]
    monkeypatch.setattr(workers, "usable_cores", lambda: 4)
    pools: list[int] = []
    real_pooled = montecarlo._pooled

    def pooled(spec_, batches, jobs):
        pools.append(jobs)
        return real_pooled(spec_, batches, jobs)

    monkeypatch.setattr(montecarlo, "_pooled", pooled)
    here = run_monte_carlo(spec, 5, batch=2, jobs=1)
    assert pools == []
    there = run_monte_carlo(spec, 5, batch=2, jobs=2)
    assert pools == [2]
    assert there.rows == here.rows and there.seeds == here.seeds


def test_a_scheduler_sends_the_batches_to_its_cluster(specs, monkeypatch):
    spec = specs["noisy"]
    sent = []

    def on_dask(spec_, batches, scheduler):
        sent.append((spec_, batches, scheduler))
        return _serial(spec_, batches)

    monkeypatch.setattr(montecarlo, "_on_dask", on_dask)
    mc = run_monte_carlo(spec, 5, batch=2, jobs=1, scheduler="tcp://127.0.0.1:8786")
    seeds = runner.realisation_seeds(spec.seed, 5)
    assert sent == [(spec, [(0, seeds[:2]), (2, seeds[2:4]), (4, seeds[4:])],
                     "tcp://127.0.0.1:8786")]
    assert mc.rows == run_monte_carlo(spec, 5, batch=2, jobs=1).rows


# --- the tables, on hand-made rows --------------------------------------------------

def _rows() -> list[tuple]:
    """Three realisations of two controllers, "zeta" listed before "alpha" and x2
    before x1 (neither sorted); zeta diverged in realisation 1, alpha in none; the
    bookkeeping rows come first."""
    out = []
    values = {("zeta", "x2"): [4.0, 100.0, 2.0], ("zeta", "x1"): [1.0, 7.0, 3.0],
              ("alpha", "x2"): [0.5, 0.25, 1.5], ("alpha", "x1"): [9.0, 8.0, 6.0]}
    for r in range(3):
        for c in ("zeta", "alpha"):
            out.append((r, 10 + r, "sc", c, "total", "diverged",
                        int(c == "zeta" and r == 1), "1"))
            out.append((r, 10 + r, "sc", c, "total", "simulated_time", 1.0, "s"))
            for v in ("x2", "x1"):
                out.append((r, 10 + r, "sc", c, v, "rms_error", values[(c, v)][r], "m"))
            out.append((r, 10 + r, "sc", c, "total", "control_effort", 5.0 + r, "N"))
    return out


def _mc(rows) -> MonteCarlo:
    return MonteCarlo(spec=None, prepared=None, seeds=[10, 11, 12], rows=rows)  # type: ignore


def test_summary_per_metric_in_the_order_of_the_rows():
    rows = [*_rows(), (3, 13, "sc", "alpha", "u1", "peak_input", 2.5, "N")]  # one value
    frame = _mc(rows).frame()
    out = summarise(frame)
    assert list(out.columns) == list(SUMMARY_COLUMNS)
    order = list(dict.fromkeys((r[3], r[4], r[5]) for r in rows))
    assert list(zip(out["controller"], out["variable"], out["metric"], strict=True)) == order
    for row in out.itertuples():
        v = np.array([r[6] for r in rows if (r[3], r[4], r[5]) == (row.controller,
                                                                   row.variable, row.metric)],
                     dtype=float)
        assert row.count == v.size and row.mean == pytest.approx(v.mean(), rel=1e-15)
        assert row.std == (pytest.approx(v.std(ddof=1), rel=1e-12) if v.size > 1 else 0.0)
        assert [row.p05, row.p50, row.p95] == pytest.approx(
            np.percentile(v, [5, 50, 95]), rel=1e-12)
    assert out.iloc[-1]["std"] == 0.0  # a single value has no spread (not NaN)


def test_distributions_per_metric_in_the_order_of_the_rows():
    rows = _rows()
    dist = distributions(_mc(rows).frame())
    keys = [k for k in dict.fromkeys((r[3], r[4], r[5]) for r in rows)
            if k[2] not in ("diverged", "simulated_time")]
    assert list(zip(dist["controller"], dist["variable"], dist["metric"], strict=True)) == keys
    zeta = dist[(dist["controller"] == "zeta") & (dist["variable"] == "x2")].iloc[0]
    # realisation 1 (100.0) diverged: over 4.0 and 2.0
    assert zeta["count"] == 2 and zeta["fraction_diverged"] == 1 / 3
    assert [zeta[a] for a in AGGREGATES] == [3.0, 3.0, pytest.approx(3.9), 4.0]
    alpha = dist[(dist["controller"] == "alpha") & (dist["variable"] == "x1")].iloc[0]
    assert alpha["count"] == 3 and alpha["fraction_diverged"] == 0.0
    assert [alpha[a] for a in AGGREGATES] == [pytest.approx(23 / 3), 8.0,
                                               pytest.approx(8.9), 9.0]
    # the per-controller diverged counts read the same flags
    assert _mc(rows).diverged_counts() == {"zeta": 1, "alpha": 0}


def test_distributions_without_diverged_flags_have_no_fraction():
    rows = [r for r in _rows() if r[5] != "diverged"]
    dist = distributions(_mc(rows).frame())
    assert dist["fraction_diverged"].isna().all()
    assert (dist["count"] == 3).all()  # no flag: nothing is left out
    x2 = dist[(dist["controller"] == "zeta") & (dist["variable"] == "x2")].iloc[0]
    assert x2["worst"] == 100.0 and x2["mean"] == pytest.approx(106 / 3)


def test_the_tables_are_built_once_and_again_after_new_rows():
    rows = _rows()
    mc = _mc(rows)
    frame = mc.frame()
    assert mc.frame() is frame and len(frame) == len(rows)
    assert list(frame.columns) == list(MC_COLUMNS)
    summary, dist = mc.summary(), mc.distributions()
    assert mc.summary() is summary and mc.distributions() is dist
    assert mc.frame() is frame
    mc.rows.append((3, 13, "sc", "alpha", "x1", "rms_error", 1.0, "m"))
    assert len(mc.frame()) == len(rows) and mc.frame() is not frame
    assert mc.summary() is not summary


def test_metric_values_collect_each_wanted_metric_in_realisation_order():
    rows = _rows()
    values, units = metric_values(rows, [("x2", "rms_error", "RMS x2"),
                                         ("total", "diverged", "")])
    assert set(values) == {(c, v, m) for c in ("zeta", "alpha")
                           for v, m in (("x2", "rms_error"), ("total", "diverged"))}
    np.testing.assert_array_equal(values[("zeta", "x2", "rms_error")], [4.0, 100.0, 2.0])
    assert values[("zeta", "x2", "rms_error")].dtype == np.float64
    np.testing.assert_array_equal(values[("zeta", "total", "diverged")], [0.0, 1.0, 0.0])
    assert units == {("x2", "rms_error"): "m", ("total", "diverged"): "1"}


# --- aggregate ------------------------------------------------------------------------

def test_aggregate_of_values_with_infinities():
    """A reaching time is infinite in a realisation whose sliding variable never reaches
    the surface: the aggregates are then the order statistics' interpolation with the
    infinite ones (infinite, not NaN), and say nothing on the way."""
    inf = math.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert aggregate(np.array([1.0, inf, inf]), "p95") == inf
        assert aggregate(np.array([inf, inf]), "p95") == inf
        assert aggregate(np.array([1.0, 2.0, inf]), "p95") == inf  # 2 + 0.9 (inf - 2)
        assert aggregate(np.array([1.0] * 19 + [inf]), "p95") == inf  # 1 + 0.05 inf
        assert aggregate(np.array([1.0] * 18 + [inf] * 2), "p95") == inf
        assert aggregate(np.array([inf, 1.0, inf]), "median") == inf
        assert aggregate(np.array([1.0, inf]), "worst") == inf
        assert aggregate(np.array([1.0, inf]), "mean") == inf
    # the finite order statistics are numpy's, bit for bit
    v = np.array([0.3, 0.1, 7.25, 2.0, 5.5])
    assert aggregate(v, "p95") == float(np.percentile(v, 95.0))
    # 21 values: the 95th percentile is the 20th order statistic exactly
    v = np.array([*range(20), inf], dtype=float)
    assert aggregate(v, "p95") == 19.0
    assert aggregate(np.array([-inf] * 11 + [1.0]), "p95") == -inf  # -inf + 0.45 (1 + inf)
    assert math.isnan(aggregate(np.array([-inf, inf]), "p95"))
    assert math.isnan(aggregate(np.array([1.0, math.nan]), "p95"))
    assert math.isnan(aggregate(np.zeros(0), "p95"))
    with pytest.raises(ValueError, match="unknown aggregate 'max'; valid: mean, median"):
        aggregate(v, "max")
