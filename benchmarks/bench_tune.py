"""Tuning speed (issue 12): a 100-trial tune of configs/tune/msd_cart3.yaml with 20
drawn plants per trial (2,000 simulations of 30 s at 1 ms), through the command line
with --jobs 2. Target: within 120 s on 2 cores. Prints figures only (wall time, the CPU
time of the process and its workers, and the machine's load, since other work on the
machine slows a wall-clock figure), plus the study's result against the base design.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_tune.py [TRIALS]``.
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


def main() -> None:
    trials = sys.argv[1] if len(sys.argv) > 1 else "100"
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
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    sims = int(trials) * manifest["monte_carlo"]["realisations"]
    print(f"msd_cart3 tune: {trials} trials x {manifest['monte_carlo']['realisations']} plants "
          f"= {sims} simulations (30 s at 1 ms), --jobs 2")
    print(f"  wall {wall:.1f} s (target < 120 s on 2 cores); CPU {cpu:.1f} s "
          f"({1e3 * cpu / sims:.0f} ms per simulation); load average before "
          f"{load_before:.1f}, after {os.getloadavg()[0]:.1f}")
    print("  " + "\n  ".join(done.stdout.strip().splitlines()))


if __name__ == "__main__":
    main()
