"""Processes sharing a study, and processes that die: the claim of a trial under the
study's lock (never more trials than the target), lost trials failed and queued again,
``tune`` killed with SIGKILL or stopped with SIGINT mid-trial and resumed, its pool
workers ending with it, and the ``--jobs`` rule. SQLite here; PostgreSQL and Dask with
real servers in tests/test_cluster_*.py."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

from smcsq.base import workers
from smcsq.studies import storage

from .conftest import ROOT
from .test_tune import tune_file

# The tests that build trials by hand use ask/tell, which optuna says goes with optimize().
pytestmark = pytest.mark.filterwarnings("ignore:Heartbeat of storage")

# Trials of about a quarter of a second (rate and position limits put the runs on the
# stepped path): long enough to be caught running.
SLOW = """\
name: slow
base:
  plant: {model: mass_spring_damper}
  controllers: [squaring]
  design:
    Q: {track: cart3_pos, weight: 1.0e+9}
    R: [10.0, 10.0]
    gamma: 20.0
  references:
    cart3_pos: {type: sine}
  uncertainty:
    - {parameter: mass, relative: 0.2}
  actuators:
    u1: {limits: [-2.0, 2.0], rate_limit: 20.0}
    u2: {limits: [-2.0, 2.0], rate_limit: 20.0}
  seed: 4
  simulation: {t_final: 8.0, dt: 0.001}
space:
  design.gamma: {log_uniform: [5.0, 100.0]}
objectives:
  - minimize: {controller: squaring, variable: cart3_pos, metric: rms_error}
robust: {realisations: 4, aggregate: mean}
sampler: random
seed: 1
trials: {trials}
"""


# Four trials, not two: on an idle machine two of them could end before a poll of the
# study saw one running (a SIGINT test failed so, the process done in 1.2 s).
TRIALS = 4


def slow_file(folder: Path, trials: int) -> Path:
    path = folder / "slow.yaml"
    path.write_text(SLOW.replace("{trials}", str(trials)))
    return path


def smcsq(*args: str, env: dict | None = None, cwd: Path = ROOT) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "smcsq", *args], cwd=cwd,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src"),
                                 **(env or {})},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def load(url: str, name: str):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    return optuna.load_study(study_name=name, storage=url)


def owned_running(url: str, name: str, pid: int, timeout: float = 120.0,
                  proc: subprocess.Popen | None = None) -> int:
    """Wait until process ``pid`` runs a trial of the study; that trial's number."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended first: {proc.communicate()}")
        try:
            # Under the study's claim lock, as smcsq opens it: a bare load_study racing
            # the tune process to create the tables fails it (an IntegrityError on
            # alembic_version, seen once in four runs).
            with storage.ClaimLock(storage.parse(url), name):
                trials = load(url, name).get_trials(deepcopy=False)
            for t in trials:
                owner = t.system_attrs.get(storage.OWNER_ATTR) or {}
                if t.state.name == "RUNNING" and owner.get("pid") == pid:
                    return t.number
        except Exception:  # the study is being created
            pass
        time.sleep(0.02)
    raise AssertionError("no trial of that process was seen running")


def signal_mid_trial(url: str, name: str, proc: subprocess.Popen, sig: int
                     ) -> tuple[int, list[int]]:
    """Send ``sig`` to ``proc`` while it runs a trial, for certain: once one of its trials
    is seen running, the process is frozen (SIGSTOP), the trial checked to be running
    still (else it finished meanwhile: the process goes on and the next one is waited
    for), and the signal sent before the process continues. The trial's number, and the
    process's children (its pool workers) at that moment."""
    for _ in range(100):
        number = owned_running(url, name, proc.pid, proc=proc)
        os.kill(proc.pid, signal.SIGSTOP)
        try:
            if load(url, name).trials[number].state.name == "RUNNING":
                children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
                os.kill(proc.pid, sig)
                return number, children
        finally:
            os.kill(proc.pid, signal.SIGCONT)
    raise AssertionError("no trial of the process was caught running")


def gone(pids: list[int], within: float) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        if not any(psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"
                   for p in pids):
            return True
        time.sleep(0.1)
    return False


def check_exact(study, target: int) -> None:
    """The study holds exactly ``target`` finished trials, nothing running or queued, and
    every failure is a lost trial whose parameters ran again."""
    states = [t.state.name for t in study.trials]
    assert states.count("COMPLETE") == target, states
    assert "RUNNING" not in states and "WAITING" not in states, states
    retried = {t.system_attrs.get("failed_trial") for t in study.trials
               if t.state.name == "COMPLETE"}
    for t in study.trials:
        if t.state.name == "FAIL":
            assert "error" not in t.user_attrs
            assert t.number in retried or t.user_attrs.get("interrupted"), t.number


# --- Claims ------------------------------------------------------------------------------

def test_processes_sharing_a_sqlite_study_end_with_exactly_its_trials(tmp_path):
    """Three processes start at once on a new study of 7 trials: optuna's own loop ends
    with up to two extra; the claim cannot, and the base design is queued once."""
    path = tune_file(tmp_path, "shared", trials=7)
    out = tmp_path / "out"
    procs = [smcsq("tune", str(path), "--out", str(out), "--resume", "--seed", str(s),
                   "--jobs", "1", "--no-plots") for s in (1, 2, 3)]
    outputs = [p.communicate(timeout=300) for p in procs]
    for p, (_, err) in zip(procs, outputs, strict=True):
        assert p.returncode == 0, err
    study = load(f"sqlite:///{out / 'shared' / 'study.db'}", "shared")
    assert [t.state.name for t in study.trials] == ["COMPLETE"] * 7
    assert sum(bool(t.user_attrs.get("base_design")) for t in study.trials) == 1
    params = [tuple(sorted(t.params.items())) for t in study.trials]
    assert len(set(params)) == 7  # none run twice
    owners = {t.system_attrs[storage.OWNER_ATTR]["pid"] for t in study.trials}
    assert owners <= {p.pid for p in procs}
    assert len(pd.read_csv(out / "shared" / "trials.csv")) == 7


def test_the_claim_lock_excludes_every_other_process(tmp_path):
    """While one process holds a study's lock, another cannot take it (SQLite: flock of
    the file beside the database)."""
    where = storage.parse(f"sqlite:///{tmp_path / 'study.db'}")
    lock = storage.ClaimLock(where, "s")
    code = ("import fcntl, os, sys\n"
            "fd = os.open(sys.argv[1], os.O_RDWR)\n"
            "try:\n    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)\nexcept OSError:\n"
            "    sys.exit(3)\nsys.exit(0)\n")
    try:
        with lock:
            held = subprocess.run([sys.executable, "-c", code, str(where.lock_path)])
        free = subprocess.run([sys.executable, "-c", code, str(where.lock_path)])
    finally:
        lock.close()
    assert held.returncode == 3 and free.returncode == 0


def _study_with_running_trial(tmp_path: Path, owner: dict):
    """A study whose trial 1 is RUNNING, owned by ``owner``, with a heartbeat."""
    import optuna

    where = storage.parse(f"sqlite:///{tmp_path / 'study.db'}")
    rdb = storage.open_storage(where)
    study = optuna.create_study(storage=rdb, study_name="s")
    study.enqueue_trial({"x": 0.25})
    first = study.ask()
    first.suggest_float("x", 0.0, 1.0)
    study.tell(first, 1.0)
    trial = study.ask()
    trial.suggest_float("x", 0.0, 1.0)
    rdb.record_heartbeat(trial._trial_id)
    study._storage.set_trial_system_attr(trial._trial_id, storage.OWNER_ATTR, owner)
    return study, rdb, trial


def test_a_trial_whose_process_died_here_is_failed_and_queued_again_at_once(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    owner = {**storage.owner(), "pid": dead.pid}
    study, _, trial = _study_with_running_trial(tmp_path, owner)
    assert storage.fail_lost_trials(study) == [trial.number]
    states = {t.number: t.state.name for t in study.trials}
    assert states == {0: "COMPLETE", 1: "FAIL", 2: "WAITING"}
    queued = study.trials[2]
    assert queued.params == study.trials[1].params
    assert queued.system_attrs["failed_trial"] == 1
    assert storage.fail_lost_trials(study) == []  # nothing else is lost


def test_a_live_owner_and_a_recent_heartbeat_keep_their_trial(tmp_path):
    study, _, trial = _study_with_running_trial(tmp_path, storage.owner())
    other = {"host": "another-machine", "boot": "x", "pid": 1, "start": "1"}
    assert storage.fail_lost_trials(study) == []
    study._storage.set_trial_system_attr(trial._trial_id, storage.OWNER_ATTR, other)
    assert storage.fail_lost_trials(study) == []  # elsewhere: its heartbeat is recent
    assert study.trials[1].state.name == "RUNNING"


def test_a_trial_elsewhere_whose_heartbeat_stopped_is_failed_after_the_grace_period(
        tmp_path):
    """A process on another machine: only its heartbeat tells. Its last one is set back
    by more than the grace period, as if it had stopped a minute ago."""
    from sqlalchemy import create_engine, text

    other = {"host": "another-machine", "boot": "x", "pid": 1, "start": "1"}
    study, _, trial = _study_with_running_trial(tmp_path, other)
    engine = create_engine(f"sqlite:///{tmp_path / 'study.db'}")
    with engine.begin() as con:
        con.execute(text("UPDATE trial_heartbeats SET heartbeat = datetime(heartbeat, "
                         f"'-{storage.GRACE_S + 5} seconds') WHERE trial_id = :t"),
                    {"t": trial._trial_id})
    engine.dispose()
    assert storage.fail_lost_trials(study) == [trial.number]
    assert [t.state.name for t in study.trials] == ["COMPLETE", "FAIL", "WAITING"]
    assert study.trials[2].params == study.trials[1].params


# --- Kills and interrupts ------------------------------------------------------------------

@pytest.mark.parametrize("jobs", ["1", "2"])
def test_tune_killed_mid_trial_leaves_it_lost_and_resume_finishes_the_study(tmp_path, jobs):
    path = slow_file(tmp_path, trials=TRIALS)
    out = tmp_path / "out"
    url = f"sqlite:///{out / 'slow' / 'study.db'}"
    proc = smcsq("tune", str(path), "--out", str(out), "--jobs", jobs, "--no-plots")
    try:
        killed, children = signal_mid_trial(url, "slow", proc, signal.SIGKILL)
        assert len(children) == (2 if jobs == "2" else 0)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert gone(children, within=10.0), "the pool workers outlived their parent"
    resumed = smcsq("tune", str(path), "--out", str(out), "--jobs", jobs, "--no-plots",
                    "--resume")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    study = load(url, "slow")
    check_exact(study, TRIALS)
    lost = study.trials[killed]
    assert lost.state.name == "FAIL"
    again = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed]
    assert len(again) == 1 and again[0].state.name == "COMPLETE"
    assert again[0].params.items() >= lost.params.items()  # what it had drawn, queued again
    table = pd.read_csv(out / "slow" / "trials.csv", keep_default_na=False)
    assert "RUNNING" not in set(table["state"])
    row = table[table["number"] == killed].iloc[0]
    assert row["state"] == "FAIL" and row["error"].startswith("lost:")
    assert f"queued again as trial {again[0].number}" in row["error"]


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_tune_interrupted_mid_trial_finishes_it_and_resume_finishes_the_study(tmp_path,
                                                                             jobs):
    path = slow_file(tmp_path, trials=TRIALS)
    out = tmp_path / "out"
    url = f"sqlite:///{out / 'slow' / 'study.db'}"
    proc = smcsq("tune", str(path), "--out", str(out), "--jobs", jobs, "--no-plots")
    try:
        running, children = signal_mid_trial(url, "slow", proc, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "--resume" in err and f"--out {out}" in err and "Traceback" not in err
    assert gone(children, within=10.0)
    study = load(url, "slow")
    assert study.trials[running].state.name == "COMPLETE"  # the running trial was finished
    assert "RUNNING" not in [t.state.name for t in study.trials]
    resumed = smcsq("tune", str(path), "--out", str(out), "--jobs", jobs, "--no-plots",
                    "--resume")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    check_exact(load(url, "slow"), TRIALS)


def test_sigterm_stops_tune_at_once_and_records_the_running_trial(tmp_path):
    path = slow_file(tmp_path, trials=TRIALS)
    out = tmp_path / "out"
    url = f"sqlite:///{out / 'slow' / 'study.db'}"
    proc = smcsq("tune", str(path), "--out", str(out), "--jobs", "2", "--no-plots")
    try:
        running, children = signal_mid_trial(url, "slow", proc, signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert gone(children, within=10.0)
    trial = load(url, "slow").trials[running]
    assert trial.state.name == "FAIL" and trial.user_attrs.get("interrupted")
    assert (out / "slow" / "trials.csv").is_file()


# --- How many processes --------------------------------------------------------------------

def test_the_jobs_rule_caps_by_the_tasks_and_the_usable_cores(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2})
    assert workers.usable_cores() == 3
    assert workers.worker_count(200, 12) == 3
    assert workers.worker_count(2, 12) == 2
    assert workers.worker_count(None, 12) == 3
    assert workers.worker_count(None, 1) == 1
    assert workers.worker_count(100000, 0) == 1


@pytest.fixture
def pools(monkeypatch):
    """The sizes of the pools smcsq starts (the shared factory, wrapped)."""
    sizes: list[int] = []
    real = workers.process_pool

    def recording(jobs, *args, **kwargs):
        sizes.append(jobs)
        return real(jobs, *args, **kwargs)

    monkeypatch.setattr(workers, "process_pool", recording)
    return sizes


def test_a_sweep_tune_and_monte_carlo_start_no_more_workers_than_the_rule(tmp_path, pools):
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    from .conftest import small_yaml

    cores = workers.usable_cores()
    runner = CliRunner()
    base = tmp_path / "base.yaml"
    base.write_text(small_yaml(cart=3, t_final=0.3, name="base"))
    sweep = tmp_path / "three.yaml"
    sweep.write_text(f"name: three\nbase: {base}\naxes:\n"
                     "  - {path: design.gamma, values: [10.0, 20.0, 30.0]}\n")
    result = runner.invoke(app, ["sweep", str(sweep), "--out", str(tmp_path / "s"),
                                 "--jobs", "200"])
    assert result.exit_code == 0, result.output
    assert pools == [min(3, cores)] or (cores == 1 and pools == [])
    pools.clear()
    path = tune_file(tmp_path, trials=2)  # 3 realisations a trial
    result = runner.invoke(app, ["tune", str(path), "--out", str(tmp_path / "t"), "--jobs",
                                 "100000", "--no-plots"])
    assert result.exit_code == 0, result.output
    assert pools == ([min(3, cores)] if cores > 1 else [])
    pools.clear()
    result = runner.invoke(app, ["run", str(ROOT / "configs" / "aircraft_gust.yaml"),
                                 "--monte-carlo", "20", "--jobs", "64", "--no-plots",
                                 "--out", str(tmp_path / "m"),
                                 "--set", "simulation.t_final=0.5"])
    assert result.exit_code == 0, result.output
    assert pools == ([min(2, cores)] if cores > 1 else [])  # 20 realisations: 2 batches
