"""Sweeps, Monte Carlo sets and tuning trials on a real Dask cluster: a ``dask
scheduler`` and ``dask worker`` processes on 127.0.0.1 (tests/servers.py), driven by the
``smcsq`` command line as a user runs it. The results are byte-identical to a serial run;
a worker killed in the middle of a sweep is survived (the scheduler runs its points
again elsewhere); a sweep whose client is killed resumes. Marker ``cluster``:
``make test-cluster``."""

from __future__ import annotations

import filecmp
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import servers
from .conftest import ROOT

pytestmark = pytest.mark.cluster

SWEEP = """\
name: {name}
base: {base}
axes:
  - {{path: design.gamma, range: {{start: 5.0, stop: 40.0, num: {num}}}}}
  - {{path: design.Q.weight, values: [1.0e+8, 1.0e+9]}}
"""

UNCERTAIN = """\
name: uncertain
plant: {model: mass_spring_damper}
controllers: [pseudo_inverse, squaring]
design:
  Q: {track: cart3_pos, weight: 1.0e+9}
  R: [10.0, 10.0]
  gamma: 20.0
references:
  cart3_pos: {type: sine}
  cart3_vel: {type: cosine}
uncertainty:
  - {parameter: mass, relative: 0.2}
  - {parameter: stiffness, index: [1, 3], relative: 0.1}
seed: 11
simulation: {t_final: 4.0, dt: 0.002}
"""


def smcsq(*args: str, cwd: Path = ROOT, timeout: float = 600) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "smcsq", *args], cwd=cwd, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(ROOT / "src"), "NO_COLOR": "1"},
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, f"{shlex.join(args)}\n{proc.stdout}\n{proc.stderr}"
    return proc


def popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "smcsq", *args], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with servers.dask_cluster(tmp_path_factory.mktemp("dask")) as c:
        yield c


def sweep_file(folder: Path, name: str = "grid", num: int = 6) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(SWEEP.format(name=name, num=num,
                                 base=ROOT / "configs" / "msd_track_cart3.yaml"))
    return path


def assert_same_sweep(a: Path, b: Path) -> None:
    """Byte for byte: the combined tables, the failures, the sweep record, and every
    point's metrics (the points' manifests hold each run's own timings)."""
    names = ["sweep.csv", "failures.csv", "sweep.json",
             *(f"tables/{p.name}" for p in sorted((a / "tables").glob("*.csv")))]
    points = sorted(p.name for p in (a / "points").iterdir() if not p.name.startswith("."))
    assert points == sorted(p.name for p in (b / "points").iterdir()
                            if not p.name.startswith("."))
    names += [f"points/{p}/metrics.csv" for p in points]
    match, mismatch, errors = filecmp.cmpfiles(a, b, names, shallow=False)
    assert not mismatch and not errors, (mismatch, errors)
    assert len(match) == len(names) > 3


def readme_line(marker: str) -> list[str]:
    """The README's command line that holds ``marker``, split into words."""
    lines = [line for line in (ROOT / "README.md").read_text().splitlines()
             if marker in line and line.lstrip().startswith("smcsq ")]
    assert len(lines) == 1, lines
    return shlex.split(lines[0], comments=True)


def test_the_readme_sweep_on_a_cluster_is_byte_identical_to_a_serial_run(cluster, tmp_path):
    """The README's line as written, SWEEP.yaml and the scheduler's host and port
    substituted, run from a folder of its own (so it writes results/sweeps/ there)."""
    path = sweep_file(tmp_path)
    words = [{"SWEEP.yaml": str(path), "tcp://host:8786": cluster.address}.get(w, w)
             for w in readme_line("--executor dask --scheduler tcp://host:8786")]
    assert words[:2] == ["smcsq", "sweep"] and cluster.address in words
    work = tmp_path / "work"
    work.mkdir()
    done = smcsq(*words[1:], cwd=work)
    assert "executor dask" in done.stderr
    smcsq("sweep", str(path), "--jobs", "1", "--out", str(tmp_path / "serial"))
    assert_same_sweep(work / "results" / "sweeps" / "grid", tmp_path / "serial" / "grid")


@pytest.mark.parametrize("scenario", ["aircraft_gust", "uncertain"])
def test_a_monte_carlo_on_a_cluster_is_byte_identical_to_a_serial_one(cluster, tmp_path,
                                                                     scenario):
    """40 realisations (three batches) of a gust, and of drawn plants."""
    if scenario == "uncertain":
        path = tmp_path / "uncertain.yaml"
        path.write_text(UNCERTAIN)
        extra: list[str] = []
    else:
        path = ROOT / "configs" / "aircraft_gust.yaml"
        extra = ["--set", "simulation.t_final=3.0"]
    common = [str(path), "--monte-carlo", "40", "--no-plots", *extra]
    smcsq("run", *common, "--executor", "dask", "--scheduler", cluster.address, "--out",
          str(tmp_path / "dask"))
    smcsq("run", *common, "--jobs", "1", "--out", str(tmp_path / "serial"))
    folder = f"{scenario}_montecarlo"
    names = ["montecarlo.csv", "montecarlo_summary.csv", "montecarlo_distributions.csv"]
    names += ["plants.csv"] if scenario == "uncertain" else []
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "dask" / folder,
                                               tmp_path / "serial" / folder, names,
                                               shallow=False)
    assert match == names, (mismatch, errors)


def test_tuning_trials_scored_on_a_cluster_equal_the_local_ones(cluster, tmp_path):
    from .test_tune import trials_table, tune_file

    path = tune_file(tmp_path, trials=4)
    smcsq("tune", str(path), "--executor", "dask", "--scheduler", cluster.address,
          "--out", str(tmp_path / "dask"), "--no-plots")
    smcsq("tune", str(path), "--jobs", "1", "--out", str(tmp_path / "local"), "--no-plots")
    assert trials_table(tmp_path / "dask" / "small").equals(
        trials_table(tmp_path / "local" / "small"))
    assert (tmp_path / "dask" / "small" / "best.yaml").read_bytes() == (
        tmp_path / "local" / "small" / "best.yaml").read_bytes()


def _points(root: Path) -> list[str]:
    folder = root / "points"
    return [p.name for p in folder.iterdir() if not p.name.startswith(".")] if (
        folder.is_dir()) else []


def _wait_points(root: Path, proc: subprocess.Popen, at_least: int = 1) -> None:
    deadline = time.monotonic() + 300
    while len(_points(root)) < at_least:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no point was installed"
        time.sleep(0.05)


LONG = ["--set", "simulation.t_final=30.0", "--batch", "1"]


def kill_busy_worker(cluster: servers.DaskCluster, attempts: int = 500) -> int:
    """Kill (SIGKILL, nanny and worker) a worker while it holds tasks, for certain: a
    worker seen holding some is frozen (SIGSTOP), checked to hold them still, then
    killed; one that finished them meanwhile goes on and the next is looked for. The
    number of tasks it held."""
    from dask.distributed import Client

    names = [f"w{i}" for i in range(len(cluster.workers))]
    with Client(cluster.address, timeout=30, set_as_default=False) as client:
        for _ in range(attempts):
            info = client.scheduler_info()["workers"]
            busy = [w for w, tasks in client.processing().items() if tasks and w in info]
            if not busy:
                time.sleep(0.01)
                continue
            group = cluster.workers[names.index(info[busy[0]]["name"])].pid
            os.killpg(group, signal.SIGSTOP)
            held = len(client.processing().get(busy[0], ()))
            if held:
                os.killpg(group, signal.SIGKILL)
                return held
            os.killpg(group, signal.SIGCONT)
    raise AssertionError("no worker was caught holding a task")


def test_a_worker_killed_in_the_middle_of_a_sweep_is_survived(tmp_path):
    """One of two workers (its nanny and its worker process) killed with SIGKILL while
    it holds points: the scheduler gives them to the other, and the sweep ends as a
    serial run does."""
    path = sweep_file(tmp_path, "killed", num=24)  # 48 points
    smcsq("sweep", str(path), "--jobs", "1", "--out", str(tmp_path / "serial"), *LONG)
    with servers.dask_cluster(tmp_path / "cluster") as c:
        proc = popen("sweep", str(path), "--executor", "dask", "--scheduler", c.address,
                     "--out", str(tmp_path / "dask"), *LONG)
        try:
            _wait_points(tmp_path / "dask" / "killed", proc)
            held = kill_busy_worker(c)
            _, err = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        assert proc.returncode == 0, err
    assert held >= 1  # it was killed while it held points
    assert len(_points(tmp_path / "dask" / "killed")) == 48
    assert_same_sweep(tmp_path / "dask" / "killed", tmp_path / "serial" / "killed")


def test_a_sweep_whose_client_is_killed_resumes_to_the_same_result(cluster, tmp_path):
    path = sweep_file(tmp_path, "client", num=24)
    smcsq("sweep", str(path), "--jobs", "1", "--out", str(tmp_path / "serial"), *LONG)
    proc = popen("sweep", str(path), "--executor", "dask", "--scheduler", cluster.address,
                 "--out", str(tmp_path / "dask"), *LONG)
    try:
        _wait_points(tmp_path / "dask" / "client", proc, at_least=3)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    done = len(_points(tmp_path / "dask" / "client"))
    assert 3 <= done < 48, done
    resumed = smcsq("sweep", str(path), "--executor", "dask", "--scheduler", cluster.address,
                    "--out", str(tmp_path / "dask"), "--resume", *LONG)
    skipped = int(resumed.stdout.split("skipped ")[1].split()[0])
    assert skipped >= done  # the points installed before the kill were not run again
    assert_same_sweep(tmp_path / "dask" / "client", tmp_path / "serial" / "client")


def test_a_trial_the_cluster_loses_is_queued_again_and_the_study_still_ends_exactly(
        tmp_path):
    """A scheduler that gives up on a task at its first lost worker (dask's
    allowed-failures 0: a KilledWorker at once): the trial whose realisations a killed
    worker held is failed without an error and its parameters run again on the other
    worker; the study ends with exactly its trials."""
    from .test_tune_sharing import SLOW, check_exact, load, owned_running

    path = tmp_path / "slow.yaml"
    path.write_text(SLOW.replace("{trials}", "4").replace("realisations: 4",
                                                          "realisations: 8"))
    env = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    out = tmp_path / "out"
    url = f"sqlite:///{out / 'slow' / 'study.db'}"
    with servers.dask_cluster(tmp_path / "cluster", scheduler_env=env) as c:
        proc = subprocess.Popen(
            [sys.executable, "-m", "smcsq", "tune", str(path), "--executor", "dask",
             "--scheduler", c.address, "--out", str(out), "--no-plots"], cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT / "src")}, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            owned_running(url, "slow", proc.pid, proc=proc)
            assert kill_busy_worker(c) >= 1
            _, err = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    study = load(url, "slow")
    check_exact(study, 4)
    lost = [t for t in study.trials if t.state.name == "FAIL"]
    assert len(lost) == 1 and "error" not in lost[0].user_attrs
    again = [t for t in study.trials if t.system_attrs.get("failed_trial") == lost[0].number]
    assert len(again) == 1 and again[0].state.name == "COMPLETE"
