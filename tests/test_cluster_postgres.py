"""Tuning studies shared through a real PostgreSQL server (tests/servers.py: a throwaway
cluster made with initdb in a temporary folder, served on a free port of 127.0.0.1, as
``nobody`` where the tests run as root). Several ``smcsq tune --resume`` processes share
one study and end with exactly its number of trials, none lost and none run twice, even
when one of them is killed with SIGKILL in the middle of a trial; what the server refuses
is bad input that names the URL without its password. Skipped, with the reason, where the
server binaries are missing. Marker ``cluster``: ``make test-cluster``."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from . import servers
from .conftest import ROOT
from .test_tune_sharing import SLOW, check_exact, gone, load, signal_mid_trial

pytestmark = pytest.mark.cluster


@pytest.fixture(scope="module")
def postgres():
    with servers.postgres_server() as server:
        yield server


@pytest.fixture
def database(postgres, request):
    """A database of its own for each test (named after it)."""
    name = "t_" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:50].lower()
    return postgres.create_database(name)


def env() -> dict[str, str]:
    """The password the way a user keeps it off the command line (libpq's PGPASSWORD)."""
    return {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NO_COLOR": "1",
            "PGPASSWORD": servers.PASSWORD}


def tune(*args: str, cwd: Path = ROOT, extra_env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "smcsq", "tune", *args], cwd=cwd,
                            env={**env(), **(extra_env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float = 600) -> tuple[str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return out, err


def slow(folder: Path, trials: int) -> Path:
    path = folder / "slow.yaml"
    path.write_text(SLOW.replace("{trials}", str(trials)))
    return path


def test_three_workers_share_a_study_and_one_killed_mid_trial_is_made_up(postgres, database,
                                                                       tmp_path):
    """Three processes (each as if on a machine of its own: its own folder) join a new
    study of 10 trials; one, with two pool workers, is killed with SIGKILL while it runs a
    trial. The other two fail that trial at their next claim, run its parameters again,
    and the study ends with exactly 10 complete trials; their trials.csv and best.yaml
    agree byte for byte."""
    path = slow(tmp_path, trials=10)
    url = postgres.url(database, password=None)  # the password comes from PGPASSWORD
    procs = [tune(str(path), "--storage", url, "--resume", "--seed", str(k), "--out",
                  str(tmp_path / f"machine{k}"), "--no-plots", "--jobs", jobs)
             for k, jobs in ((0, "1"), (1, "1"), (2, "2"))]
    victim = procs[2]
    try:
        lost, children = signal_mid_trial(postgres.url(database), "slow", victim,
                                          signal.SIGKILL)
        victim.wait(timeout=30)
        outputs = [finish(p) for p in procs[:2]]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    for p, (_, err) in zip(procs[:2], outputs, strict=True):
        assert p.returncode == 0, err
    assert gone(children, within=10.0)
    study = load(postgres.url(database), "slow")
    check_exact(study, 10)
    trials = study.trials
    assert trials[lost].state.name == "FAIL"
    again = [t for t in trials if t.system_attrs.get("failed_trial") == lost]
    assert len(again) == 1 and again[0].state.name == "COMPLETE"
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert len({t.params["design.gamma"] for t in complete}) == 10  # none run twice
    assert sum(bool(t.user_attrs.get("base_design")) for t in complete) == 1
    a, b = (tmp_path / f"machine{k}" / "slow" for k in (0, 1))
    for name in ("trials.csv", "best.yaml"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert b"lost: its process stopped" in (a / "trials.csv").read_bytes()
    for folder in (a, b):  # nothing of the study's database in a server study's folder
        assert not (folder / "study.db").exists()
    manifest = (a / "manifest.json").read_text()
    assert servers.PASSWORD not in manifest and f"127.0.0.1:{postgres.port}" in manifest


def test_the_readme_line_joins_a_study_as_written(postgres, tmp_path):
    """`smcsq tune TUNE.yaml --storage postgresql://user@host/smcsq --resume --seed 2`
    with the tune file, the user and the server's host and port substituted, from a folder
    of its own: it writes results/tune/<name>/ there. Run twice, it joins (and ends) the
    study it made."""
    from .test_cluster_dask import readme_line
    from .test_tune import tune_file

    if "smcsq" not in postgres.databases:
        postgres.create_database("smcsq")
    path = tune_file(tmp_path, "readme", trials=3)
    words = readme_line("--storage postgresql://user@host/smcsq")
    host = f"127.0.0.1:{postgres.port}"
    words = [{"TUNE.yaml": str(path)}.get(w, w.replace("user@host", f"{servers.USER}@{host}"))
             for w in words]
    assert words[:2] == ["smcsq", "tune"] and f"{servers.USER}@{host}/smcsq" in shlex.join(words)
    for _ in range(2):
        proc = tune(*words[2:], cwd=tmp_path)
        _, err = finish(proc)
        assert proc.returncode == 0, err
    study = load(postgres.url("smcsq"), "readme")
    assert [t.state.name for t in study.trials] == ["COMPLETE"] * 3
    assert (tmp_path / "results" / "tune" / "readme" / "best.yaml").is_file()


@pytest.mark.parametrize("case", ["wrong-password", "no-password", "unknown-user",
                                  "missing-database", "no-server"])
def test_what_the_server_refuses_is_bad_input_naming_the_url_without_its_password(
        postgres, tmp_path, case):
    from .test_tune import tune_file

    path = tune_file(tmp_path, trials=2)
    urls = {"wrong-password": postgres.url("postgres", password="not-it"),
            "no-password": postgres.url("postgres", password=None),
            "unknown-user": postgres.url("postgres", user="mallory", password="pw"),
            "missing-database": postgres.url("no_such_db"),
            "no-server": f"postgresql://smcsq:pw@127.0.0.1:{servers.free_port()}/x"}
    expected = {"wrong-password": "refused the credentials",
                "no-password": "refused the credentials",
                "unknown-user": "refused the credentials",
                "missing-database": "has no database 'no_such_db'",
                "no-server": "no PostgreSQL server answers"}
    extra = {"PGPASSWORD": "", "PGPASSFILE": str(tmp_path / "none")}
    proc = tune(str(path), "--storage", urls[case], "--out", str(tmp_path / "out"),
                extra_env=extra)
    _, err = finish(proc, timeout=120)
    assert proc.returncode == 2, err
    assert expected[case] in err, err
    assert "Traceback" not in err
    shown = urls[case].replace(":not-it@", ":***@").replace(":pw@", ":***@").replace(
        f":{servers.PASSWORD}@", ":***@")
    assert f"error: --storage {shown}:" in err, err
    for secret in ("not-it", servers.PASSWORD, ":pw@"):
        assert secret not in err
    assert not (tmp_path / "out").exists()
