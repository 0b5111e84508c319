"""The Dask path of a sweep against the local pool (issue 29).

The 1,000-point sweep of ``bench_sweep.py`` (the cart-3 scenario over 4 tracked states x
25 Q weights x 10 gammas, 3 laws, metrics only) through the whole command, twice in turn:
``smcsq sweep --jobs 2`` and ``smcsq sweep --executor dask --scheduler ADDRESS`` on a local
cluster of two worker processes with one thread each (``distributed.LocalCluster``,
started before the timing and warmed by a one-point sweep, as a cluster is after its
first use). Prints the ratio (target: within 1.5x) and the overhead of the Dask path per
point: the difference of the two wall times over the points (both use two processes on
the same two cores). One pair of runs (about 70 s); ``--repeat N``: the medians of N.

Run: ``make bench`` (``BENCH_FULL=1``: three pairs) or
``.venv/bin/python benchmarks/bench_cluster.py [--repeat N]``.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from bench_sweep import sweep_file
from common import ROOT, command, load_probe, paired, report, report_load


def main() -> None:
    from dask.distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp, LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
            host="127.0.0.1") as cluster:
        folder = Path(tmp)
        address = cluster.scheduler_address
        path = sweep_file(folder, 25, 10)
        warm = folder / "warm.yaml"
        warm.write_text(f"name: warm\nbase: {ROOT / 'configs' / 'msd_track_cart3.yaml'}\n"
                        "axes: [{path: design.gamma, values: [10.0, 20.0]}]\n")
        command(["-m", "smcsq", "sweep", str(warm), "--executor", "dask", "--scheduler",
                 address, "--out", str(folder / "warm")])()
        local_out, dask_out = folder / "local", folder / "dask"
        run_local = command(["-m", "smcsq", "sweep", str(path), "--jobs", "2", "--out",
                             str(local_out)])
        run_dask = command(["-m", "smcsq", "sweep", str(path), "--executor", "dask",
                            "--scheduler", address, "--out", str(dask_out)])

        def fresh(run, out: Path):
            def go() -> None:
                shutil.rmtree(out, ignore_errors=True)
                run()
            return go

        repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 1
        probe = load_probe()
        local, dask = paired([fresh(run_local, local_out), fresh(run_dask, dask_out)],
                             repeat=repeat)
        probe = max(probe, load_probe())
        same = (local_out / "bench_1000" / "sweep.csv").read_bytes() == (
            dask_out / "bench_1000" / "sweep.csv").read_bytes()
        print("1,000-point sweep on a local two-worker Dask cluster against --jobs 2 "
              f"(whole command, median of {repeat})")
        report("smcsq sweep --jobs 2", f"{local:.1f} s", "")
        report("smcsq sweep --executor dask (2 workers x 1 thread)", f"{dask:.1f} s", "")
        report("  Dask / --jobs 2", f"{dask / local:.2f}x", "<= 1.5x", dask <= 1.5 * local)
        report("  overhead of the Dask path a point", f"{(dask - local) / 1000 * 1e3:.1f} ms",
               "")
        report("  sweep.csv identical", "yes" if same else "NO", "yes", same)
        report_load(probe)


if __name__ == "__main__":
    main()
