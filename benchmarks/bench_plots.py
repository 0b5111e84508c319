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


BREAKDOWN = ("build", "ticks", "draw", "of which text", "palette", "encode")


def breakdown() -> tuple[list[tuple[str, float]], list[tuple[str, dict[str, float]]]]:
    """Where a run's figure time goes when the command draws them itself (one core,
    ``SMCSQ_PLOT_PROCESSES=1``), in a fresh process, in CPU seconds: the import, then per
    figure its building (panels, curves, scales, notes: smcsq's code and matplotlib's
    artists; the first figure also makes the Axes and loads the fonts), the ticks and
    grid, matplotlib's drawing into the Agg buffer (text inside it), the 256-colour
    palette and the PNG encoding, as ``smcsq.plots.style.save_figure`` does them; and
    the cyclic garbage collections over it all (the run's figures are drawn without
    them: ``smcsq.plots.run._without_collection``)."""
    import gc

    from smcsq.files.config import load_scenario
    from smcsq.studies.runs import simulate_scenario

    loaded = load_scenario(CONFIG)
    outcome = simulate_scenario(loaded.spec)
    spent = {"gc": 0.0, "since": 0.0}

    def collection(phase: str, _info: dict[str, int]) -> None:
        if phase == "start":
            spent["since"] = time.process_time()
        else:
            spent["gc"] += time.process_time() - spent["since"]

    gc.callbacks.append(collection)
    clock = time.process_time
    start = clock()
    import smcsq.plots.run as run
    from smcsq.plots import agg
    from smcsq.plots.style import controller_styles

    totals = [("import smcsq.plots.run (matplotlib)", clock() - start),
              ("  of which garbage collection", spent["gc"])]
    start = clock()
    with run._without_collection():
        run._canvas(("png",)).panels(8, title="Axes", legend=[("Axes", {})])
    totals.append(("the first figure's 8 Axes and fonts", clock() - start))
    text = [0.0]
    plain = agg.TextCachingRenderer.draw_text

    def timed_text(self: object, *args: object, **kwargs: object) -> None:
        begun = clock()
        plain(self, *args, **kwargs)  # type: ignore[arg-type]
        text[0] += clock() - begun

    agg.TextCachingRenderer.draw_text = timed_text  # type: ignore[method-assign]
    from PIL import Image

    rows = []
    canvas = run._canvas(("png",))
    styles = controller_styles(outcome.trajectories)
    spec, trajectories = loaded.spec, outcome.trajectories
    with tempfile.TemporaryDirectory() as tmp, run._without_collection():
        for stem, make in run.FIGURES:
            text[0] = 0.0
            t0 = clock()
            fig = make(spec, trajectories, canvas, styles)
            if fig is None:
                continue
            t1 = clock()
            canvas.finish()
            t2 = clock()
            fig.canvas.draw()
            t3 = clock()
            w, h = fig.canvas.get_width_height()
            img = Image.frombuffer("RGBA", (w, h), fig.canvas.buffer_rgba(), "raw", "RGBA",
                                   0, 1)
            img = img.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE,
                                              dither=Image.Dither.NONE)
            t4 = clock()
            dpi = round(float(fig.dpi))
            img.save(Path(tmp) / f"{stem}.png", format="png", compress_level=3,
                     dpi=(dpi, dpi))
            t5 = clock()
            rows.append((f"{stem}.png ({w}x{h})",
                         dict(zip(BREAKDOWN, (t1 - t0, t2 - t1, t3 - t2, text[0], t4 - t3,
                                              t5 - t4), strict=True))))
    agg.TextCachingRenderer.draw_text = plain  # type: ignore[method-assign]
    gc.callbacks.remove(collection)
    return totals, rows


def _breakdown_main() -> None:
    totals, rows = breakdown()
    print("CPU seconds, one process, as SMCSQ_PLOT_PROCESSES=1 draws them:")
    for name, secs in totals:
        print(f"  {name:44s} {secs:7.3f}")
    print(f"  {'figure':32s}" + "".join(f"{k:>14s}" for k in BREAKDOWN))
    sums = dict.fromkeys(BREAKDOWN, 0.0)
    for name, parts in rows:
        print(f"  {name:32s}" + "".join(f"{parts[k]:14.3f}" for k in BREAKDOWN))
        for k in BREAKDOWN:
            sums[k] += parts[k]
    print(f"  {'all figures':32s}" + "".join(f"{sums[k]:14.3f}" for k in BREAKDOWN))
    total = sum(secs for name, secs in totals if not name.startswith(" ")) + sum(
        v for k, v in sums.items() if k != "of which text")
    print(f"  total {total:.3f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--old-src", type=Path, default=None,
                        help="another smcsq source tree (its src/) to time alongside")
    parser.add_argument("--breakdown", action="store_true",
                        help="only the CPU breakdown of the figures drawn in one process")
    args = parser.parse_args()
    if args.breakdown:
        _breakdown_main()
        return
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
    print("\nWhere the time goes without the painter (a fresh process, "
          "SMCSQ_PLOT_PROCESSES=1's path):")
    out = subprocess.run([sys.executable, __file__, "--breakdown"], check=True,
                         capture_output=True, text=True, cwd=ROOT)
    print(out.stdout, end="")


if __name__ == "__main__":
    main()
