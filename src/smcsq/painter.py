"""A process that draws ``smcsq run``'s figures, forked when the command starts so that
importing matplotlib overlaps the work that comes first.

``smcsq run`` spends about 0.5 s of CPU importing matplotlib and setting up its first
figure, and it used to do so after the simulation, in series with everything else
(``benchmarks/bench_plots.py``). A :class:`Painter` is forked by the console entry
(:mod:`smcsq.__main__`, for ``smcsq run`` and ``python -m smcsq run``) before anything
else is imported, when the command line asks for figures. It imports
:mod:`smcsq.plots` and draws a throw-away figure (the Axes, fonts and caches every
later figure reuses) while the command validates, designs and simulates, then waits.
Each run sends it the scenario and its trajectories (pickled through a pipe: the state
samples and the small read-out maps, :class:`smcsq.trajectory.Readout`); it draws the
figures into the run's (temporary) folder, sharing them with a child forked from its
warm state, and answers with the file names while the command writes the time series.

Nothing depends on it for correctness: the figures are the same bytes whichever
process draws them (tested), and whenever the painter is missing -- no ``fork``, one
core, a multi-threaded process, matplotlib already imported, ``SMCSQ_PLOT_PROCESSES=1``,
a command not started from the console entry (typer's CliRunner, the API), a run too
large to be worth sending, or a painter that died or failed -- the command draws them
itself. The painter has its own process group and ignores SIGINT (Ctrl-C is the
command's to handle); the command kills the group when it ends, and a painter whose
command has gone ends at the end of its pipe.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import threading
from pathlib import Path
from typing import Any

# Above this many bytes of state samples a run is drawn by the command itself: sending
# them would double the memory for a saving of a fraction of a second.
MAX_SENT = 256 * 2 ** 20


def possible() -> bool:
    """A painter can be forked here and would save time."""
    return (hasattr(os, "fork") and (os.cpu_count() or 1) > 1
            and threading.active_count() == 1 and "matplotlib" not in sys.modules
            and os.environ.get("SMCSQ_PLOT_PROCESSES", "2") != "1")


class Painter:
    """The command's side of a painter process (see the module docstring)."""

    def __init__(self, pid: int, jobs: Any, replies: Any) -> None:
        self.pid, self._jobs, self._replies = pid, jobs, replies

    @classmethod
    def start(cls) -> Painter | None:
        """Fork a painter; None if :func:`possible` is not."""
        if not possible():
            return None
        import numpy  # noqa: F401  (both processes need it: imported once, before the fork)

        job_r, job_w = os.pipe()
        reply_r, reply_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # never returns into the command's code
            try:
                os.close(job_w)
                os.close(reply_r)
                _serve(job_r, reply_w)
            finally:
                os._exit(1)
        os.close(job_r)
        os.close(reply_w)
        with contextlib.suppress(OSError):  # also done by the child; whichever is first
            os.setpgid(pid, pid)
        return cls(pid, os.fdopen(job_w, "wb"), os.fdopen(reply_r, "rb"))

    @property
    def alive(self) -> bool:
        return self._jobs is not None

    def submit(self, spec: Any, trajectories: dict[str, Any], folder: Path,
               formats: tuple[str, ...]) -> bool:
        """Ask for the figures of one run in ``folder`` in ``formats``; False (and the
        painter is stopped if it was the pipe) if it cannot take them: the run is then
        drawn by the caller."""
        if not self.alive:
            return False
        if sum(tr.readout.z.nbytes for tr in trajectories.values()) > MAX_SENT:
            return False
        try:
            pickle.dump((spec, trajectories, folder, formats), self._jobs, protocol=5)
            self._jobs.flush()
        except (OSError, pickle.PicklingError, AttributeError, TypeError):
            self.stop()
            return False
        return True

    def collect(self) -> list[str] | None:
        """The names of the files written for the last :meth:`submit`, or None if the
        painter failed (it is then stopped)."""
        try:
            names = pickle.load(self._replies)
        except Exception:  # a painter that died mid-answer: whatever the stream holds
            names = None
        if names is None:
            self.stop()
        return names

    def stop(self) -> None:
        """Kill the painter and any child drawing for it; reap it. Idempotent."""
        if not self.alive:
            return
        for f in (self._jobs, self._replies):
            with contextlib.suppress(OSError):
                f.close()
        self._jobs = self._replies = None
        with contextlib.suppress(OSError):
            os.killpg(self.pid, signal.SIGKILL)
        with contextlib.suppress(OSError):
            os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)


_EARLY: Painter | None = None


def start_early(argv: list[str]) -> None:
    """Fork a painter now if ``argv`` (the command line without the program) is a
    ``run`` that will draw figures: not ``--no-plots``, ``--monte-carlo`` or help.
    A scenario that turns its figures off (``output.plots``) leaves it unused."""
    global _EARLY
    skip = {"--no-plots", "--monte-carlo", "--help", "-h"}
    if argv[:1] == ["run"] and not any(a.split("=")[0] in skip for a in argv):
        _EARLY = Painter.start()


def claim(wanted: bool) -> Painter | None:
    """For the ``run`` command: the painter forked at start-up, if there is one and
    ``wanted`` (else it is stopped). None when the command was not started by the
    console entry (typer's CliRunner, the API): those draw in their own process."""
    global _EARLY
    painter, _EARLY = _EARLY, None
    if not wanted and painter is not None:
        painter.stop()
        return None
    return painter


def stop_early() -> None:
    """Stop a start-up painter no command claimed (the command line was not what it
    looked like: a parse error, say)."""
    global _EARLY
    if _EARLY is not None:
        _EARLY.stop()
        _EARLY = None


def _serve(job_fd: int, reply_fd: int) -> None:
    """The painter: import the figures and warm them up, then draw each job until the
    pipe ends."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)
        with os.fdopen(job_fd, "rb") as jobs, os.fdopen(reply_fd, "wb") as replies:
            from .plots.run import warm_up, write_plots

            warm_up(("png",))
            while True:
                try:
                    spec, trajectories, folder, formats = pickle.load(jobs)
                except EOFError:
                    break
                try:
                    names = write_plots(spec, trajectories, folder, formats, parallel=True)
                except Exception:  # the command draws them itself and reports the error
                    names = None
                pickle.dump(names, replies)
                replies.flush()
        code = 0
    finally:
        os._exit(code)
