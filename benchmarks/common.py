"""Shared helpers of the benchmarks: paired timing, medians, figures beside targets.

The machine is shared and noisy, so every comparison times its candidates alternately
in one process (paired runs) and reports medians; smcsq is imported before numpy so
that the one-thread BLAS setting the command line uses is in force here too.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import smcsq  # noqa: E402, F401  (BLAS threads before numpy loads)


def paired(fns: Sequence[Callable[[], object]], repeat: int = 5) -> list[float]:
    """Median wall time of each function, timed in turn ``repeat`` times."""
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            times[i].append(time.perf_counter() - start)
    return [statistics.median(t) for t in times]


def command(args: Sequence[str]) -> Callable[[], None]:
    """A function that runs a command (the benchmark's own Python) and checks it."""
    def run() -> None:
        subprocess.run([sys.executable, *args], check=True, capture_output=True,
                       cwd=ROOT)
    return run


BASELINE_IMPORT = ["-c", "import numpy, scipy.linalg, yaml, pydantic, typer"]


def compile_sources() -> None:
    """Byte-compile smcsq's sources (``__pycache__``, as Python does on a first run)
    before start-up is timed. The baseline's packages were compiled when pip installed
    them; smcsq is installed editable, so where ``PYTHONDONTWRITEBYTECODE`` is set (as
    in some sandboxes and CI images) every run would compile its 50 modules again,
    about 0.3 s that no installed copy pays."""
    import compileall

    compileall.compile_dir(ROOT / "src" / "smcsq", quiet=1)


# CPU seconds of load_probe()'s loop on the idle development machine: the same loop of
# 20 million additions took 1.79 s there on 2026-12-15 (and up to 3.6 s when the shared
# machine was busy); this one is a quarter of it.
IDLE_PROBE = 0.45
_PROBE = compile("total = 0\nfor i in range(5_000_000):\n    total += i\n", "probe", "exec")


def load_probe() -> float:
    """CPU seconds of a fixed pure-Python loop (5 million additions at module level):
    how busy the shared machine is right now, next to :data:`IDLE_PROBE` -- a wall-clock
    target measured while this reads twice the idle figure says little about the code."""
    start = time.process_time()
    exec(_PROBE, {})  # a fixed loop of our own
    return time.process_time() - start


def report_load(probe: float) -> None:
    report("machine load: reference loop (idle machine: "
           f"{IDLE_PROBE:.2f} s)", f"{probe:.2f} s = {probe / IDLE_PROBE:.1f}x idle", "")


# ``benchmarks/run_all.py`` (``make bench``) sets this to a file: every reported figure is
# also appended there as one JSON line, from which it builds its one table.
RECORD_ENV = "SMCSQ_BENCH_RECORD"


def report(what: str, figure: str, target: str, ok: bool | None = None) -> None:
    """Print one figure beside its target (and its verdict, when ``ok`` is known), and
    record it for ``make bench``'s table when :data:`RECORD_ENV` names a file."""
    mark = "" if ok is None else ("  [meets target]" if ok else "  [MISSES target]")
    print(f"  {what:58s} {figure:>22s}   target {target}{mark}")
    record = os.environ.get(RECORD_ENV)
    if record and figure.strip():
        with open(record, "a", encoding="utf-8") as f:
            f.write(json.dumps({"bench": Path(sys.argv[0]).stem, "what": what.strip(),
                                "figure": figure.strip(), "target": target.strip(),
                                "ok": None if ok is None else bool(ok)}) + "\n")
