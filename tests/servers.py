"""Real servers for the cluster tests (marker ``cluster``, ``make test-cluster``): a
throwaway PostgreSQL server and a Dask scheduler with its workers, each a process of its
own on 127.0.0.1, stopped (their process groups killed) however the test ends.

PostgreSQL: Debian's binaries (``/usr/lib/postgresql/<version>/bin``; ``.ci/run``
installs the ``postgresql`` package). ``initdb`` makes a cluster in a temporary folder
with a password for its superuser (scram-sha-256 on TCP, so a wrong password is refused)
and ``postgres`` serves it on a free port of 127.0.0.1 only (its Unix socket in the same
folder). PostgreSQL refuses to run as root, so where the tests run as root both run as
``nobody``, who owns the folder. Without the binaries the tests are skipped with a
message, never passed.

Dask: ``python -m dask scheduler --port 0`` (its address read from its scheduler file)
and ``python -m dask worker ADDRESS`` processes, each with a nanny, one thread, and its
own process group, so that a test can kill a worker (nanny and worker) at once.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PASSWORD = "cluster-test-secret"
USER = "smcsq"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_group(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 10.0) -> None:
    """End ``proc`` and every process of its group (it was started in a session of its
    own): ``sig`` first, SIGKILL if they are still there after ``timeout``."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=timeout)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=timeout)


# --- PostgreSQL --------------------------------------------------------------------------

def postgres_bin() -> Path | None:
    """The folder of Debian's PostgreSQL server binaries (the newest version), if any."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/postgres"),
                   key=lambda p: int(Path(p).parts[-3]) if Path(p).parts[-3].isdigit() else 0)
    if found:
        return Path(found[-1]).parent
    which = shutil.which("postgres")
    return Path(which).parent if which and shutil.which("initdb") else None


@dataclass
class Postgres:
    """A running throwaway server: ``url(db)`` names a database on it."""

    port: int
    folder: Path
    proc: subprocess.Popen
    log: Path
    databases: list[str] = field(default_factory=list)

    def url(self, database: str = "postgres", *, password: str | None = PASSWORD,
            user: str = USER) -> str:
        secret = f":{password}" if password is not None else ""
        return f"postgresql://{user}{secret}@127.0.0.1:{self.port}/{database}"

    def create_database(self, name: str) -> str:
        import psycopg

        with psycopg.connect(self.url(), autocommit=True, connect_timeout=10) as con:
            con.execute(f'CREATE DATABASE "{name}"')
        self.databases.append(name)
        return name

    def log_text(self) -> str:
        try:
            return self.log.read_text(errors="replace")[-4000:]
        except OSError:
            return ""


def _as_server_user() -> dict:
    """``subprocess`` arguments that run a command as ``nobody`` when we are root
    (PostgreSQL will not run as root), else as ourselves."""
    if os.geteuid() != 0:
        return {}
    nobody = pwd.getpwnam("nobody")
    return {"user": nobody.pw_uid, "group": nobody.pw_gid, "extra_groups": []}


def _chown_tree(path: Path, uid: int, gid: int) -> None:
    os.chown(path, uid, gid)
    for base, dirs, files in os.walk(path):
        for name in dirs + files:
            os.chown(os.path.join(base, name), uid, gid)


@contextlib.contextmanager
def postgres_server() -> Iterator[Postgres]:
    """A fresh PostgreSQL cluster served on 127.0.0.1 for the duration of the block."""
    binaries = postgres_bin()
    if binaries is None or not (binaries / "initdb").exists():
        pytest.skip("PostgreSQL server binaries (initdb, postgres) not found: "
                    "apt-get install postgresql")
    try:
        import psycopg  # noqa: F401
    except ImportError:
        pytest.skip("psycopg is not installed: pip install 'smcsq[postgres]'")
    who = _as_server_user()
    # Not under pytest's tmp_path: it is private to root, and the server runs as nobody.
    folder = Path(tempfile.mkdtemp(prefix="smcsq-pg-"))
    proc = None
    try:
        (folder / "pw").write_text(PASSWORD + "\n")
        if who:
            _chown_tree(folder, who["user"], who["group"])
        os.chmod(folder, 0o700)
        init = subprocess.run(
            [str(binaries / "initdb"), "-D", str(folder / "data"), "-U", USER,
             f"--pwfile={folder / 'pw'}", "--auth=scram-sha-256", "-E", "UTF8",
             "--locale=C", "--no-sync"], capture_output=True, text=True, timeout=120,
            cwd=folder, **who)
        if init.returncode != 0:
            raise RuntimeError(f"initdb failed:\n{init.stdout}\n{init.stderr}")
        port = free_port()
        log = folder / "server.log"
        with open(log, "w") as fh:
            if who:
                os.chown(log, who["user"], who["group"])
            proc = subprocess.Popen(
                [str(binaries / "postgres"), "-D", str(folder / "data"), "-p", str(port),
                 "-c", "listen_addresses=127.0.0.1", "-c", f"unix_socket_directories={folder}",
                 "-c", "fsync=off", "-c", "synchronous_commit=off",
                 "-c", "full_page_writes=off", "-c", "max_connections=100"],
                stdout=fh, stderr=subprocess.STDOUT, cwd=folder, start_new_session=True,
                **who)
        server = Postgres(port=port, folder=folder, proc=proc, log=log)
        _wait_ready(server)
        yield server
    finally:
        if proc is not None:
            stop_group(proc, signal.SIGINT)  # "fast shutdown": ends every session
        shutil.rmtree(folder, ignore_errors=True)


def _wait_ready(server: Postgres, timeout: float = 60.0) -> None:
    import psycopg

    deadline = time.monotonic() + timeout
    while True:
        if server.proc.poll() is not None:
            raise RuntimeError(f"postgres exited {server.proc.returncode}:\n"
                               f"{server.log_text()}")
        try:
            with psycopg.connect(server.url(), connect_timeout=2):
                return
        except psycopg.OperationalError:
            if time.monotonic() > deadline:
                raise RuntimeError(f"postgres did not answer:\n{server.log_text()}") from None
            time.sleep(0.1)


# --- Dask --------------------------------------------------------------------------------

@dataclass
class DaskCluster:
    address: str
    folder: Path
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)

    def host_port(self) -> str:
        return self.address.split("://", 1)[1]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT / "src"), "DASK_DISTRIBUTED__LOGGING__"
            "DISTRIBUTED": "error"}


def start_worker(cluster: DaskCluster, name: str) -> subprocess.Popen:
    log = open(cluster.folder / f"{name}.log", "w")  # noqa: SIM115 (the process keeps it)
    proc = subprocess.Popen(
        [sys.executable, "-m", "dask", "worker", cluster.address, "--name", name,
         "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard",
         "--local-directory", str(cluster.folder / name), "--death-timeout", "60"],
        stdout=log, stderr=subprocess.STDOUT, cwd=cluster.folder, env=_env(),
        start_new_session=True)
    log.close()
    cluster.workers.append(proc)
    return proc


def wait_for_workers(cluster: DaskCluster, count: int, timeout: float = 120.0) -> None:
    from dask.distributed import Client

    with Client(cluster.address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(count, timeout=timeout)


@contextlib.contextmanager
def dask_cluster(folder: Path, workers: int = 2,
                 scheduler_env: dict[str, str] | None = None) -> Iterator[DaskCluster]:
    """A scheduler on a free port of 127.0.0.1 (its environment updated with
    ``scheduler_env``: dask reads its settings from ``DASK_...`` variables) and
    ``workers`` worker processes."""
    pytest.importorskip("dask.distributed")
    folder.mkdir(parents=True, exist_ok=True)
    info = folder / "scheduler.json"
    log = open(folder / "scheduler.log", "w")  # noqa: SIM115
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
         "--no-dashboard", "--scheduler-file", str(info)],
        stdout=log, stderr=subprocess.STDOUT, cwd=folder, env={**_env(), **(scheduler_env or {})},
        start_new_session=True)
    log.close()
    cluster = None
    try:
        deadline = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            assert scheduler.poll() is None, (folder / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler wrote no address"
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        cluster = DaskCluster(address=address, folder=folder, scheduler=scheduler)
        for i in range(workers):
            start_worker(cluster, f"w{i}")
        wait_for_workers(cluster, workers)
        yield cluster
    finally:
        for proc in (cluster.workers if cluster is not None else []):
            stop_group(proc)
        stop_group(scheduler)
