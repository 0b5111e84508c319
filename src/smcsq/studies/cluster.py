"""A ``dask.distributed`` cluster as an executor (``--executor dask --scheduler ADDRESS``):
connecting to its scheduler, and how much work to hand it at once.

Sweeps, Monte Carlo sets and tuning studies send their work to the cluster's workers as
tasks that are plain functions of plain data (a point's scenario, a batch of seeds, a
design and its realisations), so a worker needs nothing but smcsq installed. The scheduler
resubmits the tasks of a worker that dies to the others: what a task computes does not
depend on where it runs, so the results stay the same.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlparse

from ..base.errors import InputError

# How long a client waits for the scheduler to answer its handshake.
CONNECT_TIMEOUT_S = 30


def _option(address: str) -> str:
    return f"--scheduler {address}"


def check_address(address: str) -> tuple[str, int]:
    """``(host, port)`` of ``tcp://HOST:PORT`` (or ``HOST:PORT``); bad input otherwise."""
    url = urlparse(address if "://" in address else f"tcp://{address}")
    try:
        host, port = url.hostname, url.port
    except ValueError:
        host, port = None, None
    if url.scheme not in ("tcp", "tls") or not host or not port:
        raise InputError.single("not a scheduler address of the form tcp://HOST:PORT",
                                file=_option(address))
    return host, port


def reach(address: str) -> None:
    """A scheduler that does not answer is bad input, found before anything is written
    (a client would wait half a minute, then fail in the middle of the work)."""
    host, port = check_address(address)
    try:
        socket.create_connection((host, port), timeout=5).close()
    except OSError as exc:
        raise InputError.single(f"no Dask scheduler answers there ({exc.strerror or exc})",
                                file=_option(address)) from None


@contextlib.contextmanager
def client(address: str) -> Iterator[Any]:
    """A ``dask.distributed.Client`` of the scheduler at ``address``, closed on the way
    out (its futures are then released, so an interrupted command leaves the cluster
    idle)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError.single("the dask executor needs dask.distributed: pip install "
                                "'smcsq[dask]'", file=_option(address)) from None
    reach(address)
    try:
        c = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise InputError.single(f"cannot connect to the Dask scheduler: {exc}",
                                file=_option(address)) from None
    try:
        yield c
    finally:
        with contextlib.suppress(Exception):
            c.close()


def threads(c: Any) -> int:
    """Worker threads the cluster has now (0 while no worker has joined)."""
    try:
        return int(sum(c.nthreads().values()))
    except Exception:  # a scheduler that does not say: one task at a time
        return 0
