"""Regenerate every canonical scenario and diff against the committed results/.

Golden files catch change; they do not prove correctness (the other tests do). After
an intended change, ``make golden`` rewrites them and the diff is reviewed.
"""

from __future__ import annotations

from smcsq import golden
from smcsq.diff import diff_results


def test_committed_metrics_are_reproduced(tmp_path):
    failures = []
    for run_dir in golden.generate(tmp_path):
        committed = golden.RESULTS / run_dir.name / "metrics.csv"
        assert committed.exists(), f"no golden metrics for {run_dir.name}: run `make golden`"
        switching = golden.switching_controllers(run_dir.name)
        for diff in golden.compare(committed, run_dir / "metrics.csv", switching):
            failures.append("\n".join([diff.summary(), *diff.differences[:20]]))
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
            report = diff_results(committed, generated, rtol=golden.RTOL, atol=golden.ATOL)
            if not report.same:
                failures.append(report.render(max_lines=10))
    assert not failures, "\n".join(failures)
