"""The one writer rule (smcsq.files.writers) in detail: the temporary file beside its
target, under the writer's name and with its suffix; what a refusal or a failure names;
UTF-8 text; the umask read back unchanged; which leftovers are removed. Written for the
survivors of the mutation group `writers` (mutation/groups.toml), beside
test_writers_mutants.py (the two were written at once)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from smcsq.base.errors import InputError
from smcsq.files import writers


def _recording(monkeypatch):
    """os.replace recording its source, then doing its work."""
    seen = []
    real = os.replace

    def replace(src, dst):
        seen.append((os.fspath(src), os.fspath(dst)))
        return real(src, dst)

    monkeypatch.setattr(writers.os, "replace", replace)
    return seen


def test_replace_file_writes_through_a_temporary_beside_it_with_its_suffix(tmp_path,
                                                                         monkeypatch):
    seen = _recording(monkeypatch)
    target = tmp_path / "fig.png"
    written = []

    def write(tmp):
        written.append(tmp)
        tmp.write_bytes(b"png")

    writers.replace_file(target, write, suffix=".png")
    (tmp,) = written
    assert tmp.parent == target.parent
    assert tmp.name.startswith(f".fig.png.tmp-{os.getpid()}-") and tmp.name.endswith(".png")
    assert seen == [(str(tmp), str(target))] and target.read_bytes() == b"png"
    writers.replace_file(target, lambda t: written.append(t) or t.write_bytes(b"2"))
    prefix = f".fig.png.tmp-{os.getpid()}-"
    assert written[-1].name.startswith(prefix)
    # mkstemp's random part alone (8 characters of a-z, 0-9 and _), no suffix
    assert len(written[-1].name) == len(prefix) + 8 and "." not in written[-1].name[len(prefix):]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]


def test_write_bytes_and_text_go_through_a_temporary_beside_them(tmp_path, monkeypatch):
    seen = _recording(monkeypatch)
    target = tmp_path / "page.html"
    writers.write_text(target, "°/s and ü")
    assert target.read_bytes() == "°/s and ü".encode()  # UTF-8 whatever the locale
    ((src, dst),) = seen
    assert dst == str(target) and os.path.dirname(src) == str(tmp_path)
    name = os.path.basename(src)
    prefix = f".page.html.tmp-{os.getpid()}-"
    assert name.startswith(prefix) and len(name) == len(prefix) + 8  # no suffix


def test_temporary_file_is_beside_its_target_under_the_writers_name(tmp_path):
    target = tmp_path / "sweep.csv"
    fd, tmp = writers.temporary_file(target)
    try:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(f".sweep.csv.tmp-{os.getpid()}-")
        assert (os.stat(tmp).st_mode & 0o777) == 0o666 & ~writers.UMASK
    finally:
        os.close(fd)
        tmp.unlink()


@pytest.mark.parametrize(("call", "what"), [
    (lambda p: writers.write_bytes(p, b"x"), "file"),
    (lambda p: writers.write_bytes(p, b"x", what="sweep table"), "sweep table"),
    (lambda p: writers.write_text(p, "x"), "file"),
    (lambda p: writers.write_text(p, "x", what="report page"), "report page"),
    (lambda p: writers.replace_file(p, lambda t: t.write_bytes(b"x")), "file"),
    (lambda p: writers.replace_file(p, lambda t: t.write_bytes(b"x"), what="figure"),
     "figure"),
    (lambda p: writers.check_target(p), "file"),
    (lambda p: writers.check_target(p, "manifest"), "manifest")])
def test_a_folder_at_the_name_is_refused_naming_what_was_to_be_written(tmp_path, call, what):
    target = tmp_path / "out"
    target.mkdir()
    with pytest.raises(InputError) as exc:
        call(target)
    assert f"so the {what} is not written there" in str(exc.value)
    assert str(target) in str(exc.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary left


def test_a_failed_write_names_what_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "fig.png"

    def fails(tmp):
        raise OSError(28, "No space left on device")

    with pytest.raises(InputError) as exc:
        writers.replace_file(target, fails, what="figure")
    assert "cannot write the figure: No space left on device" in str(exc.value)
    assert list(tmp_path.iterdir()) == []

    def removes_then_fails(tmp):  # the temporary already gone when it is cleaned up
        tmp.unlink()
        raise OSError(5, "Input/output error")

    with pytest.raises(InputError) as exc:
        writers.replace_file(target, removes_then_fails)
    assert "cannot write the file: Input/output error" in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_text_that_utf8_cannot_hold_names_what_and_writes_nothing(tmp_path):
    with pytest.raises(InputError) as exc:
        writers.write_text(tmp_path / "p.html", "a\udcff", what="report page")
    assert "cannot write the report page" in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_the_umask_is_read_and_left_as_it_was():
    before = os.umask(0o027)
    try:
        assert writers._umask() == 0o027
        assert os.umask(0o027) == 0o027  # unchanged by the read
    finally:
        os.umask(before)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_alive():
    assert writers.alive(os.getpid())
    assert not writers.alive(_dead_pid())


def test_leftovers_of_gone_writers_are_removed_and_nothing_else(tmp_path):
    target = tmp_path / "sweep.csv"
    dead, me = _dead_pid(), os.getpid()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        gone = [f".sweep.csv.tmp-{dead}-abc", f".sweep.csv.tmp-{dead}-a-b.png"]
        kept = [f".sweep.csv.tmp-{me}-abc", f".sweep.csv.tmp-{live.pid}-abc",
                ".sweep.csv.tmp-x1-abc", ".sweep.csv.tmp--abc", ".other.csv.tmp-1-abc",
                *(f"a{k}.csv" for k in range(30))]  # many other names, in any order
        for name in gone + kept:
            (tmp_path / name).write_text("x")
        (tmp_path / f".sweep.csv.tmp-{dead}-dir").mkdir()  # a folder is not removed
        writers.clean_leftovers(target)
        left = {p.name for p in tmp_path.iterdir()}
        assert left == set(kept) | {f".sweep.csv.tmp-{dead}-dir"}
    finally:
        live.kill()
        live.wait()
