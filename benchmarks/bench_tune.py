"""Tuning speed (issue 12): a 100-trial tune of configs/tune/msd_cart3.yaml with 20
drawn plants per trial (2,000 simulations of 30 s at 1 ms), through the command line
with --jobs 2. Target: within 120 s on 2 cores. Prints figures only (wall time, the CPU
time of the process and its workers, and the machine's load, since other work on the
machine slows a wall-clock figure), plus the study's result against the base design.

With ``--aircraft`` (``BENCH_FULL=1 make bench``) it also runs the two-objective study
configs/tune/aircraft_flight_path.yaml and prints its Pareto front; the README's tuning
results are these printouts.

With ``--share`` (what ``make bench`` runs) it measures only optuna's share of a study
(issue 30's target: below 10 %): a 20-trial tune of the same file with ``--jobs 1`` under
cProfile, and the time spent inside optuna, SQLAlchemy, alembic and sqlite3 against the
whole command. cProfile slows pure-Python code (optuna's and SQLAlchemy's) more than the
numpy-bound simulation, so the share it finds is, if anything, too high.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_tune.py [TRIALS] [--aircraft]
[--share]``.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _importances(folder: Path) -> str:
    path = folder / "importance.csv"
    if not path.is_file():
        return "  (no importances)"
    rows = [line.split(",") for line in path.read_text().splitlines()[1:]]
    return "\n".join(f"  importance {obj}: {param} {float(v):.3f}" for obj, param, v in rows)


def _gamma_bands(path: Path) -> str:
    """The best feasible trials, and the best feasible objective per band of gamma."""
    import csv

    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["feasible"] == "1"]
    key = next(k for k in rows[0] if k.startswith("objective:")) if rows else ""
    rows.sort(key=lambda r: float(r[key]))
    lines = ["  best feasible trials (gamma, weight, R0, R1 -> objective):"]
    for r in rows[:4]:
        lines.append(f"    {r['number']:>3}: {float(r['param:design.gamma']):.4g}, "
                     f"{float(r['param:design.Q.weight']):.3g}, "
                     f"{float(r['param:design.R.0']):.4g}, {float(r['param:design.R.1']):.4g}"
                     f" -> {float(r[key]):.5g}")
    for lo, hi in ((1, 5), (5, 10), (10, 40), (40, 200)):
        band = [float(r[key]) for r in rows if lo <= float(r["param:design.gamma"]) < hi]
        best = f"{min(band):.5g}" if band else "-"
        lines.append(f"  gamma in [{lo}, {hi}): {len(band)} feasible trials, best {best}")
    return "\n".join(lines)


def aircraft() -> None:
    config = ROOT / "configs" / "tune" / "aircraft_flight_path.yaml"
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "smcsq", "tune", str(config), "--out", out,
                               "--jobs", "2", "--no-plots"], check=True, capture_output=True,
                              text=True)
        wall = time.perf_counter() - start
        folder = Path(out) / "aircraft_flight_path"
        manifest = json.loads((folder / "manifest.json").read_text())
        imp = _importances(folder)
    print(f"aircraft_flight_path tune: {manifest['trials']['by_state']} trials, "
          f"{manifest['monte_carlo']['realisations']} realisations each, wall {wall:.1f} s")
    print("  " + "\n  ".join(done.stdout.strip().splitlines()))
    base = [o["base"] for o in manifest["objectives"]]
    print(f"  base design: {base[0]:.5g} rad mean RMS gamma_fp error, effort {base[1]:.5g}")
    print("  Pareto front (trial: mean RMS gamma_fp error [rad], mean total effort):")
    for p in sorted(manifest["pareto"], key=lambda p: p["values"][0]):
        print(f"    {p['number']:3d}: {p['values'][0]:.5g}, {p['values'][1]:.5g}")
    print(imp)


_BOOKKEEPING = ("/optuna/", "/sqlalchemy/", "/alembic/", "sqlite3")


def optuna_share(trials: str = "20") -> None:
    import pstats

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from common import report

    config = ROOT / "configs" / "tune" / "msd_cart3.yaml"
    with tempfile.TemporaryDirectory() as out:
        prof = Path(out) / "tune.prof"
        subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "smcsq",
                        "tune", str(config), "--out", out, "--trials", trials, "--jobs",
                        "1", "--no-plots"], check=True, capture_output=True, text=True,
                       cwd=ROOT)
        stats = pstats.Stats(str(prof)).stats  # type: ignore[attr-defined]
    # stats: (file, line, function) -> (calls, primitive calls, own time, cumulative, callers)
    total = sum(v[2] for v in stats.values())
    inside = sum(v[2] for (file, _, name), v in stats.items()
                 if any(b in file or b in name for b in _BOOKKEEPING))
    share = inside / total if total else float("nan")
    print(f"msd_cart3 tune, {trials} trials, --jobs 1, under cProfile")
    report("tune: optuna's share of a study (optuna, SQLAlchemy, sqlite3)",
           f"{100 * share:.0f} % of {total:.1f} s", "< 10 % (issue 30)", share < 0.10)


def main() -> None:
    if "--share" in sys.argv:
        optuna_share()
        return
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    trials = args[0] if args else "100"
    config = ROOT / "configs" / "tune" / "msd_cart3.yaml"
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        done = subprocess.run([sys.executable, "-m", "smcsq", "tune", str(config), "--out", out,
                               "--trials", trials, "--jobs", "2", "--no-plots"], check=True,
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        manifest = json.loads((Path(out) / "msd_cart3" / "manifest.json").read_text())
        imp = _importances(Path(out) / "msd_cart3")
        bands = _gamma_bands(Path(out) / "msd_cart3" / "trials.csv")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    sims = int(trials) * manifest["monte_carlo"]["realisations"]
    print(f"msd_cart3 tune: {trials} trials x {manifest['monte_carlo']['realisations']} plants "
          f"= {sims} simulations (30 s at 1 ms), --jobs 2")
    print(f"  wall {wall:.1f} s (target < 120 s on 2 cores); CPU {cpu:.1f} s "
          f"({1e3 * cpu / sims:.0f} ms per simulation, sampler and storage included), so "
          f"{cpu / 2:.0f} s on two idle cores kept busy; load average before "
          f"{load_before:.1f}, after {os.getloadavg()[0]:.1f} (other work slows the wall time)")
    print("  " + "\n  ".join(done.stdout.strip().splitlines()))
    print(imp)
    print(bands)
    if "--aircraft" in sys.argv:
        aircraft()


if __name__ == "__main__":
    main()
