"""Start-up and plotting cost of ``smcsq run`` (issue 11: "the same with plots").

This is where ``make bench`` measures both start-up targets (``bench_simulation.py
startup`` adds a breakdown). Paired rounds, in one process: each round times, as
separate processes and in a shuffled order,

* the baseline ``python -c "import numpy, scipy.linalg, yaml, pydantic, typer"``,
* ``smcsq run configs/msd_track_cart3.yaml --no-plots``,
* ``smcsq run configs/msd_track_cart3.yaml`` (plots and time series, the default),

and the medians are printed beside the targets, as absolute times and as ratios to the
baseline measured in the same rounds (the targets were set where the baseline took
0.31 s: no plots <= 2x, with plots <= 1.2 s, i.e. 3.87x). Then, in this process, the
CPU time of the matplotlib import, of the warm-up figure and of each figure of the run
after it: the work of ``smcsq run``'s painter process (smcsq.plots.painter), which imports and
warms up while the command validates and simulates.

Wall and CPU time (user + system of the process and its children) are both shown.
smcsq's bytecode is compiled first (``common.compile_sources``), as after any first run.
``--old-src DIR`` adds a fourth command: the same run with another source tree on
``PYTHONPATH`` (``git archive main src | tar -x -C DIR``), for before/after figures.
Prints figures only; asserts nothing.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_plots.py [--rounds N]``.
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "msd_track_cart3.yaml"
BASELINE = "import numpy, scipy.linalg, yaml, pydantic, typer"
TARGET_BASELINE = 0.31  # s, where issue 11's targets were measured
TARGET_PLOTS = 1.2  # s there


def wall(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system, children included) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    secs = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return secs, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def figure_costs() -> list[tuple[str, float]]:
    """CPU seconds of each figure of the cart-3 run as the painter process draws them
    (smcsq.plots.painter: after the import and a warm-up figure), plus those two."""
    from smcsq.files.config import load_scenario
    from smcsq.studies.runs import simulate_scenario

    loaded = load_scenario(CONFIG)
    outcome = simulate_scenario(loaded.spec)
    start = time.process_time()
    from smcsq.plots.run import _canvas, run_figures, warm_up

    out = [("import smcsq.plots (matplotlib)", time.process_time() - start)]
    start = time.process_time()
    warm_up(("png",))
    out.append(("warm-up figure", time.process_time() - start))
    canvas = _canvas(("png",))
    with tempfile.TemporaryDirectory() as tmp:
        start = time.process_time()
        for stem, fig in run_figures(loaded.spec, outcome.trajectories, canvas):
            canvas.save(fig, Path(tmp), stem)
            now = time.process_time()
            out.append((f"{stem}.png", now - start))
            start = now
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--old-src", type=Path, default=None,
                        help="another smcsq source tree (its src/) to time alongside")
    args = parser.parse_args()
    from common import compile_sources

    compile_sources()  # as after a first run (see common.compile_sources)
    if args.old_src is not None:
        import compileall

        compileall.compile_dir(args.old_src / "src", quiet=1)
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        commands = {
            "baseline import": ([py, "-c", BASELINE], None),
            "run --no-plots": ([py, "-m", "smcsq", "run", str(CONFIG), "--out",
                                f"{tmp}/a", "--no-plots"], None),
            "run with plots": ([py, "-m", "smcsq", "run", str(CONFIG), "--out", f"{tmp}/b"],
                               None),
            # issue 30: the figures on one core, without the painter process
            "plots, one process": ([py, "-m", "smcsq", "run", str(CONFIG), "--out",
                                    f"{tmp}/d"], {**os.environ, "SMCSQ_PLOT_PROCESSES": "1"}),
        }
        if args.old_src is not None:
            env = {**os.environ, "PYTHONPATH": str(args.old_src / "src")}
            commands["run with plots (old src)"] = (
                [py, "-m", "smcsq", "run", str(CONFIG), "--out", f"{tmp}/c"], env)
        for cmd, env in commands.values():  # warm the file cache
            wall(cmd, env)
        times: dict[str, list[float]] = {k: [] for k in commands}
        cpu: dict[str, list[float]] = {k: [] for k in commands}
        rng = random.Random(0)
        for _ in range(args.rounds):
            order = list(commands)
            rng.shuffle(order)
            for key in order:
                cmd, env = commands[key]
                w, c = wall(cmd, env)
                times[key].append(w)
                cpu[key].append(c)
    base = statistics.median(times["baseline import"])
    print(f"smcsq run {CONFIG.relative_to(ROOT)}: medians of {args.rounds} paired rounds "
          "(wall, separate processes)")
    cpu_base = statistics.median(cpu["baseline import"])
    print(f"  {'command':28s} {'median [s]':>10s} {'x baseline':>11s} {'CPU [s]':>8s} "
          f"{'CPU x':>6s}   target")
    targets = {"baseline import": "",
               "run --no-plots": f"<= 2.0x ({2 * TARGET_BASELINE:.2f} s at a "
                                 f"{TARGET_BASELINE} s baseline)",
               "run with plots": f"<= {TARGET_PLOTS / TARGET_BASELINE:.2f}x ({TARGET_PLOTS} s at "
                                 f"a {TARGET_BASELINE} s baseline)",
               "plots, one process": "<= 1.5x the run --no-plots (issue 30)",
               "run with plots (old src)": "(before)"}
    limits = {"run --no-plots": 2.0, "run with plots": TARGET_PLOTS / TARGET_BASELINE,
              "plots, one process": 1.5 * statistics.median(times["run --no-plots"]) / base}
    for key, values in times.items():
        med = statistics.median(values)
        c = statistics.median(cpu[key])
        verdict = "" if key not in limits else (
            "  [meets target]" if med / base <= limits[key] else "  [MISSES target]")
        print(f"  {key:28s} {med:10.3f} {med / base:10.2f}x {c:8.3f} {c / cpu_base:5.2f}x   "
              f"{targets[key]}{verdict}")
    plots = statistics.median(times["run with plots"])
    noplots = statistics.median(times["run --no-plots"])
    single = statistics.median(times["plots, one process"])
    print(f"  plots add {plots - noplots:.3f} s (median difference of the runs)")
    from common import report

    report("smcsq run msd_track_cart3 --no-plots (whole process)",
           f"{noplots:.2f} s = {noplots / base:.2f}x", "<= 2x the baseline import",
           noplots / base <= 2.0)
    report("  the same run with its figures (painter process)",
           f"{plots:.2f} s = {plots / base:.2f}x",
           f"<= {TARGET_PLOTS / TARGET_BASELINE:.2f}x the baseline import",
           plots / base <= TARGET_PLOTS / TARGET_BASELINE)
    report("  with its figures, SMCSQ_PLOT_PROCESSES=1, vs --no-plots",
           f"{single / noplots:.2f}x", "<= 1.5x", single / noplots <= 1.5)
    print("  (wall is what the targets are about; CPU counts the work of all processes, "
          "forked ones included, and is less sensitive to a busy machine)")
    print("\nCPU time per figure as the painter draws them (in this process; the painter "
          "imports and warms up while the command simulates, then shares the figures with "
          "a forked child):")
    for name, secs in figure_costs():
        print(f"  {name:34s} {secs:7.3f} s")


if __name__ == "__main__":
    main()
