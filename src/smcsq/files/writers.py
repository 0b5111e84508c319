"""The one way smcsq puts a file in place in a folder it shares with others: a results
folder, a sweep's root, a report's pages.

* A file is written under a temporary name created exclusively (``O_CREAT | O_EXCL``,
  a unique name per writer: no planted link or file can stand in for it, and two writers
  never share one), then renamed onto its name: readers see the old file or the new one,
  never half of one, and a planted symbolic link at the name is replaced, never written
  through.
* Whatever is at the name and is not a regular file or a link (a folder, a FIFO, a
  device) is refused, naming it: it is not smcsq's to replace.
* The temporary file is removed on any failure, and every ``OSError`` becomes an
  :class:`~smcsq.base.errors.InputError` naming the path (exit status 2).

Standard library only: ``compare`` and ``report`` use it and stay light.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from ..base.errors import InputError

__all__ = ["UMASK", "alive", "check_target", "clean_leftovers", "make_ordinary",
           "removed_on_error", "replace_file", "temporary_file", "temporary_name",
           "write_bytes", "write_text"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process's umask, read once: a temporary file is created 0600 (``mkstemp``), and
#: the file put in place from it gets the mode a plain ``open`` would have given it.
UMASK = _umask()


def make_ordinary(fd: int) -> None:
    """Give the temporary file ``fd`` the mode of a file created the ordinary way
    (0666 less the umask), not ``mkstemp``'s 0600: results are shared."""
    os.fchmod(fd, 0o666 & ~UMASK)


def temporary_name(path: Path) -> str:
    """The prefix of ``path``'s temporary files: hidden, with the writer's process id
    (``.sweep.csv.tmp-<pid>-``), so that leftovers of a killed writer can be told apart."""
    return f".{path.name}.tmp-{os.getpid()}-"


def alive(pid: int) -> bool:
    """A process ``pid`` exists (perhaps another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(path: Path) -> None:
    """Remove the temporary files of ``path`` that writers killed before their rename
    left (``.<name>.tmp-<pid>-*`` of a process that is gone; regular files only, a link
    of that name is removed as a link)."""
    path = Path(path)
    prefix = f".{path.name}.tmp-"
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        pid = entry.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not alive(int(pid)):
            with contextlib.suppress(OSError):
                if entry.is_symlink() or entry.is_file(follow_symlinks=False):
                    os.unlink(entry.path)


@contextlib.contextmanager
def removed_on_error(tmp: Path) -> Iterator[None]:
    """Remove the temporary file ``tmp`` if the block raises (an interrupt included)."""
    try:
        yield
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def temporary_file(path: Path) -> tuple[int, Path]:
    """A new, empty temporary file beside ``path`` (exclusive creation under a unique
    name: nothing planted can stand in for it) and its open descriptor."""
    check_target(Path(path))
    fd, tmp = tempfile.mkstemp(prefix=temporary_name(Path(path)), dir=Path(path).parent)
    make_ordinary(fd)
    return fd, Path(tmp)


def check_target(path: Path, what: str = "file") -> None:
    """Refuse to put a file at ``path`` when what is there is not a regular file or a
    link (a folder, a FIFO, a device): it is not a file smcsq wrote."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError.single(f"cannot write the {what}: {exc.strerror or exc}",
                                file=str(path)) from None
    if not (stat.S_ISREG(info.st_mode) or stat.S_ISLNK(info.st_mode)):
        from .readers import mode_kind

        raise InputError.single(
            f"is {mode_kind(info.st_mode)}, not a file smcsq wrote, so the {what} is not written "
            "there; move it away", file=str(path))


def replace_file(path: Path, write: Callable[[Path], None], *, what: str = "file",
                 suffix: str = "") -> None:
    """Put the file ``write(tmp)`` writes at ``path`` (see the module's rules); ``suffix``
    of the temporary file (a figure writer picks the format from it)."""

    def fill(fd: int, tmp: Path) -> None:
        try:
            make_ordinary(fd)
        finally:
            os.close(fd)
        write(tmp)

    _through_temporary(Path(path), fill, what, suffix)


def write_bytes(path: Path, data: bytes, *, what: str = "file") -> None:
    """Put ``data`` at ``path``, written through the temporary file's own descriptor."""

    def fill(fd: int, _tmp: Path) -> None:
        with os.fdopen(fd, "wb") as fh:
            make_ordinary(fd)
            fh.write(data)

    _through_temporary(Path(path), fill, what, "")


def _through_temporary(path: Path, fill: Callable[[int, Path], None], what: str,
                       suffix: str) -> None:
    """Check ``path``, create an exclusive temporary beside it, ``fill(fd, tmp)`` it (fill
    closes ``fd``), and move it onto ``path``; the temporary is removed on any failure."""
    check_target(path, what)
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_name(path), suffix=suffix, dir=path.parent)
        fill(fd, Path(tmp))
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise InputError.single(f"cannot write the {what}: {exc.strerror or exc}",
                                file=str(path)) from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def write_text(path: Path, text: str, *, what: str = "file") -> None:
    """Put the UTF-8 ``text`` at ``path`` (text that UTF-8 cannot hold, such as a lone
    surrogate, is an InputError before anything is written)."""
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InputError.single(f"cannot write the {what}: its text holds {exc.object[exc.start]!r}"
                                ", which UTF-8 cannot hold", file=str(path)) from None
    write_bytes(path, data, what=what)
