"""Killing smcsq at random moments: no orphan process, no visible partial result, and
``--resume`` ends byte-identical to an uninterrupted sweep."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from .conftest import ROOT

SWEEP = """\
name: killed
base: {base}
# 144 points: a quiet machine runs 48 in about a second, and a SIGTERM 0.3 s after the
# first point could find all 48 done ("killed part-way" then fails)
axes: [{{path: design.gamma, range: {{start: 5.0, stop: 40.0, num: 144}}}}]
"""


def _sweep(path: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "smcsq", "sweep", str(path), "--out", str(out), "--jobs", "2",
         "--set", "simulation.t_final=30.0", "--batch", "1", *extra],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)


def _gone(pids: list[int], within: float) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        if not any(psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"
                   for p in pids):
            return True
        time.sleep(0.1)
    return False


def _complete_points(root: Path) -> list[str]:
    points = root / "points"
    names = [p.name for p in points.iterdir() if not p.name.startswith(".")] if (
        points.is_dir()) else []
    for name in names:  # every visible point folder is whole
        assert (points / name / "manifest.json").is_file()
        assert (points / name / "metrics.csv").is_file()
    return names


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_sweep_leaves_no_orphans_and_resumes_identically(tmp_path, how):
    path = tmp_path / "killed.yaml"
    path.write_text(SWEEP.format(base=ROOT / "configs" / "msd_track_cart3.yaml"))
    reference = tmp_path / "reference"
    assert _sweep(path, reference).wait(timeout=300) == 0
    out = tmp_path / "out"
    proc = _sweep(path, out)
    points = out / "killed" / "points"
    deadline = time.monotonic() + 120
    while not (points.is_dir() and any(not p.name.startswith(".") for p in points.iterdir())):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    time.sleep(random.Random(int(how)).uniform(0.0, 0.3))  # a random, reproducible moment
    children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    assert proc.poll() is None and children, "the sweep ended before it could be killed"
    os.kill(proc.pid, how)
    proc.wait(timeout=30)
    assert _gone(children, within=10.0), "pool workers outlived their parent"
    done = _complete_points(out / "killed")
    assert 1 <= len(done) < 144  # killed part-way
    assert _sweep(path, out, "--resume").wait(timeout=300) == 0
    assert (out / "killed" / "sweep.csv").read_bytes() == (
        reference / "killed" / "sweep.csv").read_bytes()
    assert sorted(_complete_points(out / "killed")) == sorted(
        _complete_points(reference / "killed"))


def test_a_killed_run_leaves_its_folder_whole_or_absent(tmp_path):
    out = tmp_path / "out"
    for moment in (0.5, 1.5, 2.5):
        proc = subprocess.Popen([sys.executable, "-m", "smcsq", "run",
                                 "configs/msd_track_cart3.yaml", "--out", str(out)],
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(moment)
        proc.kill()
        proc.wait(timeout=30)
        target = out / "msd_track_cart3"
        if target.exists():
            import json

            manifest = json.loads((target / "manifest.json").read_text())
            for name in manifest["files"]:
                assert (target / name).is_file(), name
        visible = [p.name for p in out.iterdir() if not p.name.startswith(".")] if (
            out.exists()) else []
        assert visible in ([], ["msd_track_cart3"])
