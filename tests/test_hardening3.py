"""Hostile input, faults and kills, third round (issue 31): the newer surfaces (tune,
report, compare, diff, trim, delays, overrides). One test (or parametrised family) per
class of problem found; the generated cases are in test_hostile_properties.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

BASE = ("plant: {model: mass_spring_damper}\ncontrollers: [squaring]\n"
        "design: {Q: {track: cart3_pos}, R: 10.0, gamma: 20.0}\n"
        "references: {cart3_pos: {type: sine, amplitude: 1.0, frequency: 1.0}}\n"
        "simulation: {t_final: 0.2, dt: 0.001}\noutput: {plots: false}\n")


def _invoke(args: list[object]):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert "Traceback" not in result.output
    assert not isinstance(result.exception, Exception) or isinstance(
        result.exception, SystemExit), repr(result.exception)
    return result


def _run_folder(tmp_path: Path, name: str = "s") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(BASE)
    assert _invoke(["run", path, "--out", tmp_path / "res"]).exit_code == 0
    return tmp_path / "res" / name


def _tree(root: Path) -> dict[str, bytes | str]:
    """Every entry under ``root``: a file's bytes, a link's target."""
    out: dict[str, bytes | str] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_file():
                out[rel] = p.read_bytes()
    return out


# --- 2. Files outside the tree ----------------------------------------------------------

@pytest.mark.parametrize("planted", ["metrics.csv", "manifest.json", "tables"])
def test_report_shows_nothing_from_outside_its_folder(tmp_path, planted):
    run = _run_folder(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = "LEAKED_FROM_OUTSIDE"
    if planted == "metrics.csv":
        text = (run / "metrics.csv").read_text().replace("squaring", secret)
        (outside / "metrics.csv").write_text(text)
    elif planted == "manifest.json":
        (outside / "manifest.json").write_text(json.dumps({"note": secret}))
    else:
        (outside / "rms_error.csv").write_text(f"gamma,{secret}\n1,2\n")
        (run.parent / "sw").mkdir()
        (run.parent / "sw" / "sweep.csv").write_text("point\n")
        run = run.parent / "sw"
    target = run / planted
    if target.exists():
        target.unlink()
    target.symlink_to(outside / planted if planted != "tables" else outside)
    result = _invoke(["report", tmp_path / "res"])
    assert result.exit_code == 2, result.output
    assert "outside" in result.output and planted in result.output
    for page in (tmp_path / "res").rglob("*.html"):
        assert secret not in page.read_text()
    assert not (tmp_path / "res" / "index.html").exists()  # nothing written on exit 2


def test_report_never_writes_through_a_planted_link(tmp_path):
    _run_folder(tmp_path)
    root = tmp_path / "res"
    victim = tmp_path / "victim.txt"
    victim.write_text("original")
    for name in (".index.html.tmp", f".index.html.tmp-{os.getpid()}-x"):
        (root / name).symlink_to(victim)
    assert _invoke(["report", root]).exit_code == 0
    assert victim.read_text() == "original"
    assert not (root / "index.html").is_symlink()
    # a link in the place of the page itself is not a page smcsq wrote
    (root / "index.html").unlink()
    (root / "index.html").symlink_to(victim)
    result = _invoke(["report", root])
    assert result.exit_code == 2 and "not a page smcsq report wrote" in result.output
    assert victim.read_text() == "original"


_STALL = textwrap.dedent("""
    import os, sys, time
    from smcsq.files import writers

    def stalled(fd, mode):  # write half of the page, say so, wait to be killed
        class Half:
            def __enter__(self):
                return self
            def __exit__(self, *a):
                return False
            def write(self, data):
                os.write(fd, data[: len(data) // 2])
                open(sys.argv[2], "w").close()
                time.sleep(60)
        return Half()

    writers.os.fdopen = stalled
    from smcsq.cli.commands import app
    app(["report", sys.argv[1]])
""")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_report_killed_mid_write_leaves_the_old_page_whole(tmp_path, sig):
    _run_folder(tmp_path)
    root = tmp_path / "res"
    assert _invoke(["report", root]).exit_code == 0
    before = _tree(root)
    flag = tmp_path / "writing"
    proc = subprocess.Popen([sys.executable, "-c", _STALL, str(root), str(flag)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not flag.exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        proc.send_signal(sig)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    after = _tree(root)
    leftovers = [k for k in after if k not in before]
    assert all(Path(k).name.startswith(".") and ".tmp-" in k for k in leftovers)
    assert {k: v for k, v in after.items() if k in before} == before  # old pages whole
    # the next report removes the dead writer's temporary file and writes every page
    assert _invoke(["report", root]).exit_code == 0
    assert sorted(_tree(root)) == sorted(before)
    assert (root / "index.html").read_text().rstrip().endswith("</html>")
