"""Where a tuning study lives, and how several processes share it without overshooting.

**Storages.** A study is kept in optuna's relational storage: an SQLite file (the
default, ``OUT/<name>/study.db``, or ``--storage sqlite:///PATH``) or a PostgreSQL
database (``--storage postgresql://USER@HOST[:PORT]/DB``). A plain ``postgresql://`` (or
``postgres://``) URL is opened with psycopg 3 (``postgresql+psycopg://``, what
``smcsq[postgres]`` installs), whichever default driver the installed SQLAlchemy has; a
URL that names its driver (``postgresql+psycopg2://``) keeps it. Every URL is checked
before anything is written (:func:`parse`, :func:`probe`): an in-memory SQLite database
(each connection of the pool would see its own, empty one), a missing folder, a file that
is not an SQLite database, a driver that is not installed, a server that does not answer,
credentials it refuses and a database it does not have are each bad input, reported
with the URL (its password hidden).

**Claiming a trial.** Optuna's ``optimize(n_trials=...)`` lets every process check the
count on its own, so processes sharing a study end up to one trial each over the target.
Here a process claims each trial inside a lock that every process of the study takes
(:class:`ClaimLock`): under the lock it fails the trials of dead processes, counts the
finished trials and the running ones, and creates its trial (``ask``) only if they are
fewer than the target, with its first heartbeat and its owner recorded before the lock
is released. No two processes are ever between "count" and "ask" at once, and a running
trial is counted until it finishes or is failed, so the study never holds more than the
target. On PostgreSQL the lock is a session advisory lock (``pg_advisory_lock``) keyed
by the study's name, on a connection of its own; on SQLite, an exclusive ``flock`` of a
file beside the database (``study.db.lock``; SQLite's own locks cannot be held across
optuna's connections without blocking them). Both are released by the operating system
or the server when a process dies.

**Lost trials.** Each running trial records a heartbeat every :data:`HEARTBEAT_S`
seconds (optuna's heartbeat) and its owner (host, boot, process id and start time). A
trial whose owner is a dead process of this machine is failed at the next claim; one
whose heartbeat is older than :data:`GRACE_S` seconds (a process on another machine, or
one that stopped sending) is failed by optuna's ``fail_stale_trials``. Either way its
parameters are queued again (optuna's ``RetryHeartbeatStaleTrialCallback``, at most
:data:`MAX_RETRY` times) and the next claim runs them, so the trial is re-queued: a
lost trial never counts, and the study still ends with exactly its target.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import socket
import sqlite3
import stat
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..base.errors import InputError

if TYPE_CHECKING:
    import optuna

# Seconds between a running trial's heartbeats, and the age of its last one after which
# another process fails it (optuna's defaults leave the grace period at twice the
# interval; a minute survives a loaded machine or a stalled network for a while).
HEARTBEAT_S = 10
GRACE_S = 60
# How often a lost trial's parameters are queued again before a fresh trial replaces it
# (a design that kills its worker each time must not stop the study).
MAX_RETRY = 2
# Seconds to wait for a PostgreSQL server's answer when connecting.
CONNECT_TIMEOUT_S = 10
OWNER_ATTR = "smcsq:worker"
SQLITE_HEADER = b"SQLite format 3\x00"
POSTGRES_DRIVER = "postgresql+psycopg"


@dataclass(frozen=True)
class StorageUrl:
    """A checked storage URL: what the user gave, what SQLAlchemy is given, and (SQLite)
    the database file."""

    given: str
    url: str
    backend: str  # "sqlite" or "postgresql"
    path: Path | None = None
    label: str | None = None  # how messages name it (default: --storage URL)

    @property
    def shown(self) -> str:
        return redacted(self.given)

    def error(self, message: str) -> InputError:
        return InputError.single(message, file=self.label or f"--storage {self.shown}")

    @property
    def exists(self) -> bool:
        """The storage is there already (a server database; an SQLite file on disk)."""
        return self.path is None or os.path.lexists(self.path)

    @property
    def lock_path(self) -> Path | None:
        return None if self.path is None else self.path.with_name(self.path.name + ".lock")


def redacted(url: str) -> str:
    """``url`` with its password hidden (for messages, the console and the manifest)."""
    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception:  # not a URL SQLAlchemy reads: hide whatever sits before an '@'
        return re.sub(r"(://[^/:@]*):[^/@]*@", r"\1:***@", url)
    return url if parsed.password is None else parsed.render_as_string(hide_password=True)


def _error(url: str, message: str) -> InputError:
    return InputError.single(message, file=f"--storage {redacted(url)}")


def parse(url: str, *, default: bool = False) -> StorageUrl:
    """Check ``url`` without connecting: a URL, a backend smcsq can share a study on, a
    driver that is installed, and for SQLite a file (or a folder to create it in) that can
    hold a study. ``default``: the study folder's own ``study.db``, whose folder may not
    exist yet."""
    from sqlalchemy.engine import make_url

    try:
        parsed = make_url(url)
    except Exception:
        raise _error(url, "not a database URL; use sqlite:///PATH or "
                          "postgresql://USER@HOST[:PORT]/DATABASE") from None
    backend = parsed.get_backend_name()
    if backend == "postgres" and parsed.drivername == "postgres":
        backend = "postgresql"
    if backend == "sqlite":
        return _sqlite(url, parsed, default)
    if backend != "postgresql":
        raise _error(url, f"smcsq keeps studies in SQLite or PostgreSQL, not {backend!r}: "
                          "processes that share a study claim their trials under a lock "
                          "that these two provide (see docs/cluster.md)")
    if parsed.drivername in ("postgresql", "postgres"):
        parsed = parsed.set(drivername=POSTGRES_DRIVER)
    try:
        dialect = parsed.get_dialect()
    except Exception:
        raise _error(url, f"SQLAlchemy has no PostgreSQL driver {parsed.drivername!r}") from None
    if getattr(dialect, "is_async", False):
        raise _error(url, f"{parsed.drivername} is an asynchronous driver; use "
                          "postgresql:// (psycopg 3)")
    try:
        dialect.import_dbapi()
    except ImportError as exc:
        hint = ("pip install 'smcsq[postgres]'" if parsed.drivername == POSTGRES_DRIVER
                else f"install the driver {parsed.drivername.split('+')[-1]}")
        raise _error(url, f"the PostgreSQL driver is not installed ({exc}): {hint}") from None
    if not parsed.database:
        raise _error(url, "the URL names no database (postgresql://USER@HOST/DATABASE)")
    return StorageUrl(given=url, url=parsed.render_as_string(hide_password=False),
                      backend="postgresql")


def _sqlite(url: str, parsed: Any, default: bool) -> StorageUrl:
    database = parsed.database or ""
    memory = (database in ("", ":memory:") or database.startswith("file::memory:")
              or "mode=memory" in database or parsed.query.get("mode") == "memory")
    if memory:
        raise _error(url, "an in-memory SQLite database cannot hold a study: each of "
                          "the storage's connections (the heartbeat's too) would see its "
                          "own, empty database; give a file, sqlite:///PATH")
    if database.startswith("file:") or parsed.query:
        raise _error(url, "give the SQLite database as a plain file, sqlite:///PATH "
                          "(no URI filename or query)")
    path = Path(database).absolute()
    folder = path.parent
    if not default:
        try:
            info = os.stat(folder)
        except OSError:
            raise _error(url, f"the folder {folder} does not exist") from None
        if not stat.S_ISDIR(info.st_mode):
            raise _error(url, f"{folder} is not a folder")
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return StorageUrl(given=url, url=f"sqlite:///{path}", backend="sqlite", path=path)
    except OSError as exc:
        raise _error(url, f"cannot read {path}: {exc.strerror}") from None
    if stat.S_ISLNK(info.st_mode):
        raise _error(url, f"{path} is a symbolic link; give the database file itself")
    if stat.S_ISDIR(info.st_mode):
        raise _error(url, f"{path} is a folder; give the database file (sqlite:///PATH)")
    if not stat.S_ISREG(info.st_mode):
        raise _error(url, f"{path} is not a regular file")
    # SQLite writes the database and, beside it, its journal or write-ahead log.
    if not (os.access(path, os.R_OK | os.W_OK) and os.access(folder, os.W_OK | os.X_OK)):
        raise _error(url, f"{path} is read-only (the database and its folder must be "
                          "writable: SQLite keeps its write-ahead log beside it)")
    if info.st_size:
        try:
            with open(path, "rb") as fh:
                header = fh.read(len(SQLITE_HEADER))
        except OSError as exc:
            raise _error(url, f"cannot read {path}: {exc.strerror}") from None
        if header != SQLITE_HEADER:
            raise _error(url, f"{path} is not an SQLite database")
        _check_sqlite(url, path)
    return StorageUrl(given=url, url=f"sqlite:///{path}", backend="sqlite", path=path)


def _check_sqlite(url: str, path: Path) -> None:
    """Read an existing database's schema through a read-only connection: a damaged
    file is refused before optuna (which would write) opens it."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=120)
        try:
            con.execute("SELECT count(*) FROM sqlite_master").fetchone()
            verdict = con.execute("PRAGMA quick_check(1)").fetchone()
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise _error(url, f"{path} is not a usable SQLite database ({exc})") from None
    if not verdict or verdict[0] != "ok":
        found = verdict[0] if verdict else "no answer"
        raise _error(url, f"{path} is a damaged SQLite database ({found})")


def probe(storage: StorageUrl) -> None:
    """Connect once to a server database and say, as bad input, why that fails: no server
    answers, it refuses the credentials, it has no such database."""
    if storage.backend != "postgresql":
        return
    from sqlalchemy import create_engine, text
    from sqlalchemy.pool import NullPool

    engine = create_engine(storage.url, poolclass=NullPool,
                           connect_args={"connect_timeout": CONNECT_TIMEOUT_S})
    try:
        with engine.connect() as con:
            con.execute(text("SELECT 1"))
    except Exception as exc:
        raise storage.error(connect_problem(exc)) from None
    finally:
        engine.dispose()


_REFUSED = ("password authentication failed", "no password supplied", "authentication failed",
            "pg_hba.conf")
_NO_SERVER = ("connection refused", "timeout expired", "could not translate host name",
              "name or service not known", "no route to host", "network is unreachable",
              "could not connect", "connection timed out", "no such file or directory",
              "server closed the connection")


def connect_problem(exc: BaseException) -> str:
    """What a failed connection to PostgreSQL means, in words, with the driver's own."""
    raw = str(getattr(exc, "orig", None) or exc).strip()
    detail = " ".join(raw.split())
    low = raw.lower()
    database = re.search(r'database "([^"]*)" does not exist', raw)
    if database:
        return (f"the server has no database {database.group(1)!r}: create it first "
                f"(createdb {database.group(1)})")
    role = re.search(r'role "([^"]*)" does not exist', raw)
    if role or any(k in low for k in _REFUSED):
        return ("the server refused the credentials: check the user and the password "
                f"(PGPASSWORD, or ~/.pgpass) [{detail}]")
    if any(k in low for k in _NO_SERVER):
        return f"no PostgreSQL server answers there [{detail}]"
    return f"cannot connect [{type(exc).__name__}: {detail}]"


def open_storage(storage: StorageUrl) -> optuna.storages.RDBStorage:
    """Optuna's storage on ``storage``, with heartbeats, lost trials re-queued, and the
    tables created if they are missing (call it under :class:`ClaimLock`: processes
    starting together would otherwise race to create them)."""
    import optuna
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    kwargs: dict[str, Any] = {}
    if storage.backend == "sqlite":
        # Several processes may write one SQLite file: wait for the lock, do not fail.
        kwargs["connect_args"] = {"timeout": 120}
        _tune_sqlite()
    else:
        kwargs["connect_args"] = {"connect_timeout": CONNECT_TIMEOUT_S}
        kwargs["pool_pre_ping"] = True
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # heartbeats and the retry are "experimental"
            return optuna.storages.RDBStorage(
                storage.url, engine_kwargs=kwargs, heartbeat_interval=HEARTBEAT_S,
                grace_period=GRACE_S,
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                    max_retry=MAX_RETRY))
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        message = (connect_problem(exc) if storage.backend == "postgresql" else
                   f"cannot open the study storage: {type(exc).__name__}: {first}")
        raise storage.error(message) from None


_SQLITE_TUNED = False


def _tune_sqlite() -> None:
    """Write-ahead logging with ``synchronous=NORMAL`` on every SQLite connection: a
    commit no longer waits for the disk (schema creation 4 s -> 0.5 s, a trial's records
    0.2 s -> 0.04 s here), readers do not block the writer, and a crashed process cannot
    corrupt the file (only a power cut can lose the last commits). SQLite on a local
    disk only; a study shared between machines belongs in PostgreSQL."""
    global _SQLITE_TUNED
    if _SQLITE_TUNED:
        return
    from sqlalchemy import event
    from sqlalchemy.engine import Engine

    @event.listens_for(Engine, "connect")
    def _pragmas(connection: Any, _record: Any) -> None:
        if isinstance(connection, sqlite3.Connection):
            cursor = connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA synchronous=NORMAL")
            cursor.close()

    _SQLITE_TUNED = True


# --- The claim lock --------------------------------------------------------------------

def lock_key(study: str) -> int:
    """The advisory-lock key of a study: 64 bits of a hash of its name (signed, as
    PostgreSQL's bigint)."""
    digest = hashlib.sha256(f"smcsq tune claim {study}".encode()).digest()
    return int.from_bytes(digest[:8], "big", signed=True)


class ClaimLock:
    """The lock every process of one study takes to create the study and to claim a
    trial (see the module's docstring). Reentrant within a process; ``close`` releases
    what it holds."""

    def __init__(self, storage: StorageUrl, study: str):
        self.storage = storage
        self.key = lock_key(study)
        self._fd: int | None = None
        self._engine: Any = None
        self._con: Any = None
        self._depth = 0
        self._mutex = threading.RLock()

    def _acquire(self) -> None:
        if self.storage.backend == "sqlite":
            import fcntl

            if self._fd is None:
                path = self.storage.lock_path
                assert path is not None
                flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
                try:
                    self._fd = os.open(path, flags, 0o644)
                except OSError as exc:
                    raise self.storage.error(f"cannot open the study's lock file {path}: "
                                             f"{exc.strerror}") from None
            fcntl.flock(self._fd, fcntl.LOCK_EX)
            return
        from sqlalchemy import create_engine, text
        from sqlalchemy.pool import NullPool

        if self._con is None:
            self._engine = create_engine(self.storage.url, poolclass=NullPool,
                                         connect_args={"connect_timeout": CONNECT_TIMEOUT_S})
            try:
                self._con = self._engine.connect()
            except Exception as exc:
                raise self.storage.error(connect_problem(exc)) from None
        self._con.execute(text("SELECT pg_advisory_lock(:k)"), {"k": self.key})
        self._con.commit()  # the lock is the session's: no transaction stays open

    def _release(self) -> None:
        if self.storage.backend == "sqlite":
            import fcntl

            if self._fd is not None:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            return
        from sqlalchemy import text

        if self._con is not None:
            self._con.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": self.key})
            self._con.commit()

    def __enter__(self) -> ClaimLock:
        self._mutex.acquire()
        try:
            if self._depth == 0:
                self._acquire()
            self._depth += 1
        except BaseException:
            self._mutex.release()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self._depth -= 1
            if self._depth == 0:
                self._release()
        finally:
            self._mutex.release()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self._fd is not None:
                os.close(self._fd)
        self._fd = None
        with contextlib.suppress(Exception):
            if self._con is not None:
                self._con.close()
            if self._engine is not None:
                self._engine.dispose()
        self._con = self._engine = None


# --- Owners of running trials ------------------------------------------------------------

def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


def _stat(pid: int) -> list[str]:
    """The fields of ``/proc/<pid>/stat`` after the command name (Linux; [] elsewhere)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()
    except OSError:
        return []


def _start_ticks(pid: int) -> str:
    """A process's start time (clock ticks after boot, Linux), "" where unknown: with the
    pid it names one process, even after the pid is reused."""
    fields = _stat(pid)
    return fields[19] if len(fields) > 19 else ""


def owner() -> dict[str, Any]:
    """This process, as a running trial's owner."""
    pid = os.getpid()
    return {"host": socket.gethostname(), "boot": _boot_id(), "pid": pid,
            "start": _start_ticks(pid)}


def owner_dead(record: Any) -> bool:
    """The trial's owner is a process of this machine (same host name and boot) that is
    no longer running; False for a process elsewhere (its heartbeat says)."""
    if not isinstance(record, dict) or record.get("host") != socket.gethostname():
        return False
    if record.get("boot") != _boot_id() or not isinstance(record.get("pid"), int):
        return False
    pid = record["pid"]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass
    fields = _stat(pid)
    if fields and fields[0] in ("Z", "X"):  # killed, not yet reaped by its parent
        return True
    start = record.get("start") or ""
    return bool(start) and _start_ticks(pid) not in ("", start)


def fail_lost_trials(study: optuna.Study) -> list[int]:
    """Fail the running trials whose process is gone (a dead owner here, or a heartbeat
    older than the grace period) and queue their parameters again; the numbers of the
    trials failed by this call. Call it under the claim lock."""
    import optuna
    from optuna.exceptions import UpdateFinishedTrialError
    from optuna.trial import TrialState

    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    if not running:  # nothing can be lost (the common case of one process)
        return []
    storage = study._storage
    callback = getattr(_rdb(storage), "heartbeat_stale_trial_callback", None)
    failed = []
    for t in running:
        if owner_dead(t.system_attrs.get(OWNER_ATTR)):
            try:
                if storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL):
                    failed.append(t.number)
                    if callback is not None:
                        callback(study, storage.get_trial(t._trial_id))
            except UpdateFinishedTrialError:
                pass  # finished (or failed by another process) meanwhile
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        optuna.storages.fail_stale_trials(study)
    numbers = {t.number for t in running} - set(failed)
    stale = [t.number for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
             if t.number in numbers and "error" not in t.user_attrs
             and not t.user_attrs.get("interrupted")]
    return failed + sorted(stale)


def requeue(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
    """Queue a failed trial's parameters again, as for a lost trial (call it under the
    claim lock)."""
    callback = getattr(_rdb(study._storage), "heartbeat_stale_trial_callback", None)
    if callback is not None:
        callback(study, study._storage.get_trial(trial._trial_id))


def _rdb(storage: Any) -> Any:
    """The RDBStorage under optuna's cache (``create_study`` wraps it)."""
    return getattr(storage, "_backend", storage)


class Heartbeat:
    """Records a running trial's heartbeat every :data:`HEARTBEAT_S` seconds, in a thread,
    while the trial runs (the first one is recorded when it is claimed)."""

    def __init__(self, storage: Any, trial_id: int):
        self.storage = _rdb(storage)
        self.trial_id = trial_id
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            # A database that is away for a moment: the next beat tries again (the grace
            # period is six beats).
            with contextlib.suppress(Exception):
                self.storage.record_heartbeat(self.trial_id)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


@contextlib.contextmanager
def opened(storage: StorageUrl, study: str) -> Iterator[tuple[Any, ClaimLock]]:
    """The storage and the claim lock of ``study``, the storage created under the lock."""
    lock = ClaimLock(storage, study)
    try:
        with lock:
            rdb = open_storage(storage)
        yield rdb, lock
    finally:
        lock.close()
