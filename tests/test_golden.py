"""Regenerate every canonical scenario and diff against the committed results/.

Golden files catch change; they do not prove correctness (the other tests do). After
an intended change, ``make golden`` rewrites them and the diff is reviewed.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from smcsq.files.config import load_scenario
from smcsq.files.precision import TOLERANCES, changed_cells, tolerance
from smcsq.files.results import METRIC_COLUMNS, write_csv
from smcsq.studies.runs import simulate_scenario
from tools import golden


def test_committed_metrics_are_reproduced(tmp_path):
    failures = []
    for run_dir in golden.generate(tmp_path):
        committed = golden.RESULTS / run_dir.name / "metrics.csv"
        assert committed.exists(), f"no golden metrics for {run_dir.name}: run `make golden`"
        switching = golden.switching_controllers(run_dir.name)
        changed = golden.compare(committed, run_dir / "metrics.csv", switching)
        if changed:
            failures.append("\n".join([f"{committed}:", *changed]))
    assert not failures, "\n".join(failures)


def test_invariant_comparison_catches_a_real_change(tmp_path):
    # A sign-law row off by 10 % fails even the loose comparison; 1 % passes it.
    committed = golden.RESULTS / "msd_matched_disturbance_reaching" / "metrics.csv"
    text = committed.read_text().splitlines()
    row = next(i for i, line in enumerate(text)
               if ",squaring_exact_sign,cart3_pos,rms_error," in line)
    for factor, expect_same in ((1.01, True), (1.1, False)):
        lines = list(text)
        head, value, unit = lines[row].rsplit(",", 2)
        lines[row] = f"{head},{float(value) * factor!r},{unit}"
        changed = tmp_path / f"m{factor}.csv"
        changed.write_text("\n".join(lines) + "\n")
        diffs = golden.compare(committed, changed, {"squaring_exact_sign",
                                                    "squaring_exact_sign_filtered"})
        assert (not diffs) is expect_same


def test_every_canonical_config_has_golden_metrics():
    names = {p.stem for p in golden.canonical_configs()}
    committed = {p.parent.name for p in golden.RESULTS.glob("*/metrics.csv")}
    assert names <= committed, f"run `make golden` for {sorted(names - committed)}"


def test_committed_sweep_tables_are_reproduced(tmp_path):
    failures = []
    for sweep_dir in golden.generate_sweeps(tmp_path):
        for generated in golden.golden_sweep_files(sweep_dir):
            committed = golden.SWEEP_RESULTS / sweep_dir.name / generated.relative_to(sweep_dir)
            assert committed.exists(), f"no golden {committed}: run `make golden`"
            changed = changed_cells(committed, generated, tolerance(sweep_dir.name))
            if changed:
                failures.append("\n".join([f"{committed}:", *changed[:10]]))
    assert not failures, "\n".join(failures)


def test_every_golden_file_has_a_justified_tolerance():
    # A new canonical scenario or sweep needs its entry in precision.TOLERANCES (measured
    # with benchmarks/golden_tolerances.py); entries of removed files go too.
    # (the realistic sweeps too: make reproduce runs them, their tables are committed)
    names = {p.stem for p in golden.canonical_configs()} | {
        p.stem for p in golden.canonical_sweeps()} | {
        p.stem for p in (golden.CONFIGS / "sweeps" / "realistic").glob("*.yaml")}
    assert names == set(TOLERANCES)
    # Three files may be looser: a chattering law's 7e-5 of rounding, and the two
    # realistic sweeps whose points beyond the surfaces' authority ride the stops
    # (6.4e-4 and 9.8e-5 across CPUs; precision.py).
    loose = {name for name, r in TOLERANCES.items() if r > 1e-5}
    assert loose <= {"aircraft_nonlinear_gust_small", "realistic_flight_path_amplitude",
                     "realistic_elevator_failure_amplitude"}
    assert TOLERANCES["aircraft_nonlinear_gust_small"] <= 1e-4
    assert all(TOLERANCES[n] <= 5e-3 for n in loose)
    assert all(r >= 1e-10 for r in TOLERANCES.values())


def _metrics_of(spec, tmp_path, rows=None):
    path = tmp_path / spec.name / "metrics.csv"
    path.parent.mkdir(parents=True)
    write_csv(path, METRIC_COLUMNS, rows if rows is not None else simulate_scenario(spec).metrics)
    return path


# One file per tolerance class (precision.TOLERANCES): the largest rounding spread of its
# class, or its largest gains.
CLASSES = ["msd_track_cart3", "msd_track_cart1", "aircraft_flight_path", "aircraft_track_q",
           "aircraft_track_V_t"]


@pytest.mark.parametrize("name", CLASSES)
def test_tolerance_catches_a_1e6_change_of_the_gains(tmp_path, name):
    """Not so loose that it hides a real change: every gain 1e-6 (relative) off fails."""
    spec = load_scenario(golden.CONFIGS / f"{name}.yaml").spec
    changed = _metrics_of(golden.gains_changed(spec, 1e-6), tmp_path)
    committed = golden.RESULTS / name / "metrics.csv"
    diffs = golden.compare(committed, changed, golden.switching_controllers(name))
    assert diffs and all(", value:" in d for d in diffs)  # values, not layout


@pytest.mark.parametrize("name", CLASSES)
def test_tolerance_passes_the_same_run_summed_in_another_order(tmp_path, name):
    """Not so tight that summation order fails it: the states and inputs renumbered (every
    product, solve and Riccati step sums in another order) pass the comparison."""
    spec = load_scenario(golden.CONFIGS / f"{name}.yaml").spec
    rng = np.random.default_rng(sum(map(ord, name)))
    states = list(range(spec.plant.n))
    while states == sorted(states):
        states = [int(i) for i in rng.permutation(spec.plant.n)]
    inputs = list(range(spec.plant.m))[::-1]
    other = golden.permuted(spec, states, inputs)
    assert other.plant.state_names != spec.plant.state_names
    rows = golden.unpermute_rows(simulate_scenario(other).metrics, spec, states, inputs)
    generated = _metrics_of(other, tmp_path, rows)
    committed = golden.RESULTS / name / "metrics.csv"
    diffs = golden.compare(committed, generated, golden.switching_controllers(name))
    assert not diffs, "\n".join(diffs[:5])


def test_tolerance_passes_with_other_blas_threads(tmp_path):
    # smcsq pins OPENBLAS_NUM_THREADS=1 unless set: a run with 2 threads (and MKL/OMP
    # alike) in a fresh process matches the committed file.
    name = "aircraft_track_theta"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="2", OMP_NUM_THREADS="2",
               MKL_NUM_THREADS="2")
    code = ("import sys; from pathlib import Path; from tools import golden; "
            "golden.generate(Path(sys.argv[1]), [golden.CONFIGS / (sys.argv[2] + '.yaml')])")
    subprocess.run([sys.executable, "-c", code, str(tmp_path), name], env=env, check=True,
                   cwd=golden.ROOT)  # tools/ is a folder of the repository
    committed = golden.RESULTS / name / "metrics.csv"
    assert not golden.compare(committed, tmp_path / name / "metrics.csv", set())
