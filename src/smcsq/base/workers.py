"""Worker processes of a local pool (sweep points, Monte Carlo batches, a tuning
trial's realisations): how many there are, how they start and how they are stopped.

**How many.** :func:`worker_count` is the one rule every pool follows: the ``--jobs``
asked for (default: the usable cores), but never more than there are tasks to share out
nor more than the cores this process may run on (``os.sched_getaffinity``, which a
container or ``taskset`` restricts; ``os.cpu_count`` where the platform has no
affinity). A pool of more processes than cores only adds their start-up and memory.

**How they start.** :func:`process_pool` is the one factory: forked workers on Linux (a
fork starts in milliseconds with the parent's modules imported), each running
:func:`init_worker` before the pool's own initializer.

Ctrl-C is the parent's to handle -- a terminal sends SIGINT to the whole process
group, and a worker printing its own ``KeyboardInterrupt`` traceback is what users saw
-- so workers ignore it; a worker ends when its parent does. On an interrupt the parent
stops the workers with SIGTERM rather than waiting for their current batch. A worker
killed while it was writing a result into the pool's result pipe would leave half a
message there, and the pool's manager thread in the parent would wait for the rest of
it forever (``shutdown`` then hangs: seen as a sweep that never exited after Ctrl-C,
once in a few tries on a loaded machine). So SIGTERM ends a worker at once unless it
is sending, and right after the send otherwise.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

_SEND = frozenset({"_send_bytes", "send_bytes", "_send", "send"})


def _sending(main: int) -> bool:
    """The main thread is inside a ``multiprocessing.connection`` send."""
    frame = sys._current_frames().get(main)
    while frame is not None:
        code = frame.f_code
        if code.co_name in _SEND and code.co_filename.endswith(
                os.path.join("multiprocessing", "connection.py")):
            return True
        frame = frame.f_back
    return False


def _on_sigterm(signum: int, frame: object) -> None:
    main = threading.main_thread().ident
    assert main is not None
    if not _sending(main):
        os._exit(1)

    def after_send() -> None:  # the write loop releases the GIL, so this thread runs
        while _sending(main):
            time.sleep(0.002)
        os._exit(1)

    threading.Thread(target=after_send, daemon=True).start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:  # the parent is gone: nobody wants our results
            os._exit(1)


def init_worker() -> None:
    """In each pool worker (the pool's ``initializer``, or called by one)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity on this platform
        return max(1, os.cpu_count() or 1)


def worker_count(requested: int | None, tasks: int) -> int:
    """Processes for ``tasks`` units of work: ``min(requested, tasks, usable cores)``,
    ``requested`` defaulting to the usable cores, and at least 1."""
    cores = usable_cores()
    return max(1, min(requested or cores, tasks, cores))


def start_method() -> Any:
    """Fork the workers on Linux (Python 3.14 makes ``forkserver`` the default there):
    a forked worker starts in milliseconds with the parent's modules already imported
    (and, for a sweep, the designs it validated, :data:`smcsq.base.sharing.SWEEPS`),
    where a fresh interpreter imports smcsq again (about 1.5 s a worker). Elsewhere the
    platform's default."""
    import multiprocessing

    if sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return None


def _initialise(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    init_worker()
    if initializer is not None:
        initializer(*initargs)


def process_pool(jobs: int, initializer: Callable[..., None] | None = None,
                 initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of ``jobs`` workers (see :func:`worker_count`) that leave Ctrl-C to the
    parent, end when it does and stop cleanly on SIGTERM (:func:`init_worker`), then run
    ``initializer(*initargs)``."""
    return ProcessPoolExecutor(max_workers=jobs, initializer=_initialise,
                               initargs=(initializer, initargs), mp_context=start_method())


def abandon(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool`` now (an interrupt, an error): its pending tasks are cancelled by
    the pool itself, the workers ended at once (SIGTERM, :func:`_on_sigterm`), the
    pool shut down.
    Cancelling pending futures from outside instead leaves them among the pool's work
    items, and once the workers are gone Python 3.11's manager thread fails on them
    with ``InvalidStateError`` (a traceback on stderr). ``shutdown`` forgets the
    worker processes at once, so they are taken first."""
    workers = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        with contextlib.suppress(OSError, AttributeError):
            proc.terminate()
    if manager is not None:
        manager.join()
