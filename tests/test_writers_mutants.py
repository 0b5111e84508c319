"""The writer rule (smcsq.files.writers) function by function: the temporary's name and
mode, exclusive creation beside the target, the refusal of what is not a file, the
cleanup on failure, the leftovers of dead writers only, and the exact messages (the
mutation survivors of mutation/results/writers.json)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from smcsq.base.errors import InputError
from smcsq.files import writers


def _ordinary() -> int:
    """0666 less the process's umask, read here independently of the module."""
    mask = os.umask(0o077)
    os.umask(mask)
    return 0o666 & ~mask


def _dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _message(exc: pytest.ExceptionInfo) -> tuple[str, str | None]:
    (problem,) = exc.value.problems
    return problem.message, exc.value.file


def test_the_umask_is_the_processes_and_is_left_as_it_was():
    before = os.umask(0o022)
    os.umask(before)
    assert writers._umask() == before == writers.UMASK
    after = os.umask(0o022)
    os.umask(after)
    assert after == before


def test_make_ordinary_gives_0666_less_the_umask(tmp_path):
    fd = os.open(tmp_path / "f", os.O_CREAT | os.O_WRONLY, 0o600)
    try:
        os.fchmod(fd, 0o000)
        writers.make_ordinary(fd)
        assert stat.S_IMODE(os.fstat(fd).st_mode) == _ordinary()
    finally:
        os.close(fd)


def test_the_temporary_name_is_hidden_with_the_process_id():
    assert writers.temporary_name(Path("/x/y/sweep.csv")) == f".sweep.csv.tmp-{os.getpid()}-"


def test_alive_tells_a_running_process_from_an_exited_one(monkeypatch):
    assert writers.alive(os.getpid()) is True
    assert writers.alive(_dead_pid()) is False

    def denied(pid, sig):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(writers.os, "kill", denied)  # another user's process
    assert writers.alive(12345) is True


def test_clean_leftovers_removes_only_dead_writers_temporaries(tmp_path):
    target = tmp_path / "sweep.csv"
    target.write_text("kept")
    dead, me = _dead_pid(), os.getpid()
    leftover = tmp_path / f".sweep.csv.tmp-{dead}-abc"
    leftover.write_text("half")
    mine = tmp_path / f".sweep.csv.tmp-{me}-abc"  # this writer's own, in use
    mine.write_text("in use")
    other_name = tmp_path / f".other.csv.tmp-{dead}-abc"  # another file's
    other_name.write_text("x")
    not_pid = tmp_path / ".sweep.csv.tmp-12ab-x"  # no process id
    not_pid.write_text("x")
    folder = tmp_path / f".sweep.csv.tmp-{dead}-dir"  # not a file
    folder.mkdir()
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("the link's target")
    link = tmp_path / f".sweep.csv.tmp-{dead}-link"
    link.symlink_to(elsewhere)
    writers.clean_leftovers(target)
    assert not leftover.exists()
    assert not os.path.lexists(link) and elsewhere.read_text() == "the link's target"
    assert mine.exists() and other_name.exists() and not_pid.exists() and folder.is_dir()
    assert target.read_text() == "kept"


def test_clean_leftovers_keeps_a_live_writers_temporary(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        live = tmp_path / f".page.html.tmp-{proc.pid}-q"
        live.write_text("being written")
        writers.clean_leftovers(tmp_path / "page.html")
        assert live.exists()
    finally:
        proc.kill()
        proc.wait()


def test_clean_leftovers_of_a_missing_folder_is_nothing(tmp_path):
    writers.clean_leftovers(tmp_path / "missing" / "sweep.csv")  # no error


def test_removed_on_error_removes_the_temporary_and_reraises(tmp_path):
    tmp = tmp_path / "t"
    tmp.write_text("x")
    with pytest.raises(KeyboardInterrupt), writers.removed_on_error(tmp):
        raise KeyboardInterrupt
    assert not tmp.exists()
    tmp.write_text("x")
    with pytest.raises(ValueError, match="boom"), writers.removed_on_error(tmp):
        raise ValueError("boom")
    assert not tmp.exists()
    with pytest.raises(ValueError, match="again"), writers.removed_on_error(tmp):
        raise ValueError("again")  # already gone: the original error, not an OSError
    tmp.write_text("x")
    with writers.removed_on_error(tmp):
        pass
    assert tmp.read_text() == "x"


def test_temporary_file_is_new_empty_ordinary_and_beside_the_target(tmp_path):
    target = tmp_path / "sweep.csv"
    fd, tmp = writers.temporary_file(target)
    try:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(writers.temporary_name(target))
        assert tmp.read_bytes() == b""
        assert stat.S_IMODE(os.fstat(fd).st_mode) == _ordinary()
        os.write(fd, b"abc")
    finally:
        os.close(fd)
    assert tmp.read_bytes() == b"abc" and not target.exists()


def test_temporary_file_refuses_a_folder_at_the_target(tmp_path):
    (tmp_path / "sweep.csv").mkdir()
    with pytest.raises(InputError) as exc:
        writers.temporary_file(tmp_path / "sweep.csv")
    assert _message(exc) == ("is a folder, not a file smcsq wrote, so the file is not written "
                             "there; move it away", str(tmp_path / "sweep.csv"))
    assert os.listdir(tmp_path) == ["sweep.csv"]


def test_check_target_accepts_nothing_a_file_or_a_link(tmp_path):
    writers.check_target(tmp_path / "missing")
    (tmp_path / "f").write_text("x")
    writers.check_target(tmp_path / "f")
    (tmp_path / "l").symlink_to(tmp_path / "nowhere")
    writers.check_target(tmp_path / "l")
    (tmp_path / "d").mkdir()
    (tmp_path / "dl").symlink_to(tmp_path / "d")  # a link to a folder: a link, replaced
    writers.check_target(tmp_path / "dl")


def test_check_target_refuses_a_fifo_naming_it_and_what(tmp_path):
    fifo = tmp_path / "index.html"
    os.mkfifo(fifo)
    with pytest.raises(InputError) as exc:
        writers.check_target(fifo, "page")
    assert _message(exc) == ("is a FIFO (named pipe), not a file smcsq wrote, so the page is "
                             "not written there; move it away", str(fifo))


def test_check_target_turns_an_unreadable_path_into_an_input_error(tmp_path):
    (tmp_path / "plain").write_text("x")
    bad = tmp_path / "plain" / "below"  # a file's "child": ENOTDIR
    with pytest.raises(InputError) as exc:
        writers.check_target(bad, "sweep's table")
    assert _message(exc) == ("cannot write the sweep's table: Not a directory", str(bad))


def test_replace_file_puts_what_write_wrote_in_place(tmp_path):
    target = tmp_path / "plot.png"
    target.write_text("old")
    seen = []

    def write(tmp: Path) -> None:
        seen.append(tmp)
        assert tmp.parent == tmp_path and tmp.name.startswith(writers.temporary_name(target))
        assert tmp.name.endswith(".png") and tmp.read_bytes() == b""
        assert stat.S_IMODE(tmp.stat().st_mode) == _ordinary()
        tmp.write_text("new")

    writers.replace_file(target, write, suffix=".png")
    assert target.read_text() == "new" and not seen[0].exists()
    assert stat.S_IMODE(target.stat().st_mode) == _ordinary()
    assert os.listdir(tmp_path) == ["plot.png"]


def test_replace_file_failures_leave_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "failures.csv"
    target.write_text("old")

    def fails(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(InputError) as exc:
        writers.replace_file(target, fails, what="failure table")
    assert _message(exc) == ("cannot write the failure table: No space left on device",
                             str(target))
    assert os.listdir(tmp_path) == ["failures.csv"] and target.read_text() == "old"

    def interrupted(tmp: Path) -> None:
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        writers.replace_file(target, interrupted)
    assert os.listdir(tmp_path) == ["failures.csv"] and target.read_text() == "old"


def test_an_oserror_without_strerror_is_named_by_its_text(tmp_path):
    def fails(tmp: Path) -> None:
        raise OSError("the disk went away")

    with pytest.raises(InputError) as exc:
        writers.replace_file(tmp_path / "x.csv", fails)
    assert _message(exc)[0] == "cannot write the file: the disk went away"
    assert os.listdir(tmp_path) == []


def test_write_bytes_replaces_a_planted_link_never_writing_through(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    target = tmp_path / "index.html"
    target.symlink_to(victim)
    writers.write_bytes(target, b"<html/>")
    assert not target.is_symlink() and target.read_bytes() == b"<html/>"
    assert victim.read_text() == "precious"
    assert stat.S_IMODE(target.stat().st_mode) == _ordinary()
    assert sorted(os.listdir(tmp_path)) == ["index.html", "victim"]


def test_write_bytes_refuses_a_folder_naming_what(tmp_path):
    (tmp_path / "index.html").mkdir()
    with pytest.raises(InputError) as exc:
        writers.write_bytes(tmp_path / "index.html", b"x", what="page")
    assert _message(exc)[0] == ("is a folder, not a file smcsq wrote, so the page is not "
                                "written there; move it away")
    assert os.listdir(tmp_path) == ["index.html"]


def test_write_text_is_utf8(tmp_path):
    writers.write_text(tmp_path / "a.md", "gamma \u03b3, 1\u00a0ms\n")
    assert (tmp_path / "a.md").read_bytes() == "gamma \u03b3, 1\u00a0ms\n".encode()


def test_write_text_refuses_a_lone_surrogate_before_writing(tmp_path):
    target = tmp_path / "a.md"
    target.write_text("old")
    with pytest.raises(InputError) as exc:
        writers.write_text(target, "ok \udc80 no", what="page")
    assert _message(exc) == ("cannot write the page: its text holds '\\udc80', which UTF-8 "
                             "cannot hold", str(target))
    assert os.listdir(tmp_path) == ["a.md"] and target.read_text() == "old"


def test_the_default_what_is_file_and_write_text_passes_its_own(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError) as exc:
        writers.write_bytes(tmp_path / "d", b"x")
    assert "so the file is not written there" in _message(exc)[0]
    with pytest.raises(InputError) as exc:
        writers.write_text(tmp_path / "d", "x")
    assert "so the file is not written there" in _message(exc)[0]
    with pytest.raises(InputError) as exc:
        writers.write_text(tmp_path / "d", "x", what="page")
    assert "so the page is not written there" in _message(exc)[0]
    with pytest.raises(InputError) as exc:
        writers.write_text(tmp_path / "a.md", "\udc80")
    assert _message(exc)[0].startswith("cannot write the file: its text holds")


def test_the_temporary_has_no_suffix_unless_asked(tmp_path):
    names = []
    writers.replace_file(tmp_path / "t.csv", lambda tmp: (names.append(tmp.name),
                                                          tmp.write_text("x")))
    prefix = writers.temporary_name(tmp_path / "t.csv")
    assert names[0].startswith(prefix) and len(names[0]) == len(prefix) + 8


def test_a_write_that_removed_its_temporary_still_fails_cleanly(tmp_path):
    def gone(tmp: Path) -> None:
        os.unlink(tmp)
        raise OSError(5, "Input/output error")

    with pytest.raises(InputError) as exc:
        writers.replace_file(tmp_path / "t.csv", gone)
    assert _message(exc)[0] == "cannot write the file: Input/output error"


def test_clean_leftovers_reads_the_pid_before_the_first_dash_and_survives_races(
        tmp_path, monkeypatch):
    dead = _dead_pid()
    odd = tmp_path / f".t.csv.tmp-{dead}-ab-cd"  # a random part with a dash
    odd.write_text("x")
    writers.clean_leftovers(tmp_path / "t.csv")
    assert not odd.exists()
    gone = tmp_path / f".t.csv.tmp-{dead}-zz"
    gone.write_text("x")

    def vanished(path):
        raise FileNotFoundError(2, "No such file or directory")

    monkeypatch.setattr(writers.os, "unlink", vanished)  # removed meanwhile by another
    writers.clean_leftovers(tmp_path / "t.csv")  # no error
