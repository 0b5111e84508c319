"""Sweep throughput and memory (issue 11).

The 1,000-point sweep of issue 11 -- the cart-3 scenario over 4 tracked states x 25 Q
weights x 10 gammas, 3 laws, metrics only -- through ``smcsq sweep --jobs 2`` (whole
command), with the CPU time the command and its workers spent a point (user + system:
on a shared machine the wall time varies with the load, the CPU time much less). With
``--memory``, also the peak resident memory of a 10,000-point sweep. Prints each figure
beside its target.

Run: ``make bench`` (``BENCH_FULL=1`` adds the memory run) or
``.venv/bin/python benchmarks/bench_sweep.py [--memory]``.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, command, load_probe, report, report_load


def sweep_file(folder: Path, weights: int, gammas: int, tracked: int = 4) -> Path:
    states = ", ".join(f"cart{i}_pos" for i in range(1, tracked + 1))
    n = tracked * weights * gammas
    path = folder / f"bench_{n}.yaml"
    path.write_text(f"""\
name: bench_{n}
base: {ROOT / 'configs' / 'msd_track_cart3.yaml'}
axes:
  - path: design.Q.track
    label: tracked
    values: [{states}]
  - path: design.Q.weight
    label: weight
    range: {{start: 1.0e3, stop: 1.0e11, num: {weights}, log: true}}
  - path: design.gamma
    label: gamma
    range: {{start: 2.0, stop: 50.0, num: {gammas}, log: true}}
""")
    return path


def _children_cpu() -> float:
    """User + system seconds of the finished child processes (and theirs)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = sweep_file(folder, 25, 10)
        out = folder / "out"
        probe = load_probe()
        before = _children_cpu()
        start = time.perf_counter()
        command(["-m", "smcsq", "sweep", str(path), "--jobs", "2", "--out", str(out)])()
        wall = time.perf_counter() - start
        cpu = _children_cpu() - before
        probe = max(probe, load_probe())  # the busier of before and after
        points = sorted((out / "bench_1000" / "points").iterdir())
        print("1,000-point sweep (cart-3: 4 tracked states x 25 Q weights x 10 gammas, "
              "3 laws, metrics only)")
        report("smcsq sweep --jobs 2 (whole command)", f"{wall:.1f} s", "<= 15 s",
               wall <= 15)
        report("  points per second", f"{len(points) / wall:.0f}", "")
        per_point = cpu / len(points) * 1e3
        report("  CPU a point, command and workers (user + system)",
               f"{per_point:.0f} ms", "<= 4 ms (issue 30)", per_point <= 4)
        report_load(probe)
        if "--memory" in sys.argv:
            path = sweep_file(folder, 50, 50)
            start = time.perf_counter()
            command(["-m", "smcsq", "sweep", str(path), "--jobs", "2", "--out",
                     str(folder / "big")])()
            secs = time.perf_counter() - start
            child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
            size = (folder / "big" / "bench_10000" / "sweep.csv").stat().st_size / 2 ** 20
            report("10,000-point sweep, peak RSS of the largest process",
                   f"{child:.0f} MiB", "< 1 GiB", child < 1024)
            report(f"  ({secs:.0f} s, sweep.csv {size:.0f} MiB)", "", "")


if __name__ == "__main__":
    main()
