"""`smcsq tune`: what may hold a study. Every bad ``--storage`` is bad input (exit 2)
that names the URL without its password and leaves nothing behind; the study folder is
one smcsq wrote for the study or it is refused, and a rerun replaces or removes only the
files the folder's manifest lists. (PostgreSQL servers: tests/test_cluster_postgres.py.)"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app
from smcsq.studies import storage

from .conftest import ROOT
from .test_tune import tune_file

runner = CliRunner()


def tune(*args: str):
    return runner.invoke(app, ["tune", *args])


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def _sqlite_file(path: Path, damage: bool = False) -> None:
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE t (x)")
    con.executemany("INSERT INTO t VALUES (?)", [(i,) for i in range(5000)])
    con.commit()
    con.close()
    if damage:  # a b-tree page overwritten: the header still says SQLite
        data = bytearray(path.read_bytes())
        data[5000:9000] = b"\xff" * 4000
        path.write_bytes(bytes(data))


BAD = {
    "memory": ("sqlite:///:memory:", "in-memory SQLite database"),
    "memory-default": ("sqlite://", "in-memory SQLite database"),
    "memory-uri": ("sqlite:///file::memory:?cache=shared", "in-memory SQLite database"),
    "missing-folder": ("sqlite:///{tmp}/nowhere/study.db", "does not exist"),
    "text-file": ("sqlite:///{tmp}/notes.txt", "is not an SQLite database"),
    "random-bytes": ("sqlite:///{tmp}/random.db", "is not an SQLite database"),
    "damaged": ("sqlite:///{tmp}/damaged.db", "damaged SQLite database"),
    "folder": ("sqlite:///{tmp}", "is a folder"),
    "device": ("sqlite:////dev/null", "is not a regular file"),
    "symlink": ("sqlite:///{tmp}/link.db", "symbolic link"),
    "unknown-dialect": ("foo://bar", "not 'foo'"),
    "mysql": ("mysql://u:pw@127.0.0.1:1/x", "not 'mysql'"),
    "not-a-url": ("not a url", "not a database URL"),
    "other-driver": ("postgresql+psycopg2://u:pw@127.0.0.1:1/x", "driver is not installed"),
    "async-driver": ("postgresql+asyncpg://u:pw@127.0.0.1:1/x", "asynchronous"),
    "no-server": ("postgresql://u:pw@127.0.0.1:{port}/x", "no PostgreSQL server answers"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_a_bad_storage_exits_2_names_it_without_its_password_and_writes_nothing(tmp_path,
                                                                              case):
    if case == "no-server":
        pytest.importorskip("psycopg")
    url, message = BAD[case]
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "random.db").write_bytes(os.urandom(4096))
    _sqlite_file(tmp_path / "damaged.db", damage=True)
    (tmp_path / "real.db").touch()
    (tmp_path / "link.db").symlink_to(tmp_path / "real.db")
    from .servers import free_port

    url = url.format(tmp=tmp_path, port=free_port())
    path = tune_file(tmp_path, trials=2)
    before = _tree(tmp_path)
    result = tune(str(path), "--out", str(tmp_path / "out"), "--storage", url, "--jobs", "1")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert message in result.output, result.output
    assert ":pw@" not in result.output  # the password is never shown
    assert f"--storage {storage.redacted(url)}" in result.output
    assert _tree(tmp_path) == before  # no study folder, no database, no lock, no journal


def test_a_missing_postgresql_driver_says_how_to_install_it(tmp_path):
    """psycopg not importable (sys.modules entry None makes its import fail)."""
    path = tune_file(tmp_path, trials=2)
    code = ("import sys; sys.modules['psycopg'] = None; sys.modules['psycopg2'] = None\n"
            "from smcsq.cli.commands import main; sys.argv = ['smcsq', *sys.argv[1:]]; main()")
    proc = subprocess.run([sys.executable, "-c", code, "tune", str(path), "--out",
                           str(tmp_path / "out"), "--storage",
                           "postgresql://tuner:secret@db.invalid/smcsq"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "--storage postgresql://tuner:***@db.invalid/smcsq" in proc.stderr
    assert "pip install 'smcsq[postgres]'" in proc.stderr and "secret" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_plain_postgresql_urls_open_with_psycopg_3():
    pytest.importorskip("psycopg")
    parsed = storage.parse("postgresql://tuner:secret@dbhost:5433/smcsq")
    assert parsed.url.startswith("postgresql+psycopg://tuner:secret@dbhost:5433/smcsq")
    assert storage.parse("postgres://tuner@dbhost/smcsq").url.startswith(
        "postgresql+psycopg://")
    assert parsed.shown == "postgresql://tuner:***@dbhost:5433/smcsq"


def test_a_read_only_database_is_refused_and_left_as_it_was(tmp_path):
    """A database nobody may write: made immutable where the tests run as root (root
    writes any file whatever its mode), read-only by its mode otherwise."""
    path = tune_file(tmp_path, trials=2)
    db = tmp_path / "ro.db"
    _sqlite_file(db)
    if os.geteuid() == 0:
        if shutil.which("chattr") is None or subprocess.run(
                ["chattr", "+i", str(db)], capture_output=True).returncode != 0:
            pytest.skip("root writes every file, and chattr +i is not available here")
    else:
        os.chmod(db, 0o444)
    try:
        before = db.read_bytes()
        result = tune(str(path), "--out", str(tmp_path / "out"), "--storage",
                      f"sqlite:///{db}", "--jobs", "1")
        assert result.exit_code == 2, result.output
        assert "is read-only" in result.output and "Traceback" not in result.output
        assert db.read_bytes() == before and not (tmp_path / "out").exists()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["ro.db", "small.yaml"]
    finally:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(db)], capture_output=True)
        else:
            os.chmod(db, 0o644)


DIVERGING = """\
name: diverging
base:
  plant: {model: mass_spring_damper}
  controllers: [{law: squaring_exact, name: tuned}]
  design: {Q: {track: cart1_pos, weight: 1.0e+9}, R: [10.0, 10.0], gamma: 20.0}
  references: {cart1_pos: {type: sine}, cart1_vel: {type: cosine}}
  uncertainty: [{parameter: mass, relative: 0.1}]
  simulation: {t_final: 3.0, dt: 0.005}
space:
  design.gamma: {uniform: [10.0, 30.0]}
objectives:
  - minimize: {controller: tuned, variable: cart1_pos, metric: rms_error}
constraints:
  - {controller: tuned, variable: total, metric: control_effort, max: base}
robust: {realisations: 2}
sampler: random
trials: 2
"""


def test_a_storage_file_that_does_not_exist_yet_is_made_only_when_the_study_starts(tmp_path):
    """A valid --storage path: nothing is created when the study is refused after the
    base design ran (a constraint with no base value: the exact law tracking cart 1
    diverges on every realisation), and the study is made when the run goes ahead."""
    bad = tmp_path / "diverging.yaml"
    bad.write_text(DIVERGING)
    db = tmp_path / "shared.db"
    before = _tree(tmp_path)
    result = tune(str(bad), "--out", str(tmp_path / "out"), "--storage", f"sqlite:///{db}",
                  "--jobs", "1", "--no-plots")
    assert result.exit_code == 2 and "has no base value" in result.output, result.output
    assert _tree(tmp_path) == before
    path = tune_file(tmp_path, trials=2)
    result = tune(str(path), "--out", str(tmp_path / "out"), "--storage", f"sqlite:///{db}",
                  "--jobs", "1", "--no-plots")
    assert result.exit_code == 0, result.output
    assert db.is_file() and (tmp_path / "shared.db.lock").is_file()
    assert not (tmp_path / "out" / "small" / "study.db").exists()
    manifest = json.loads((tmp_path / "out" / "small" / "manifest.json").read_text())
    assert manifest["storage"] == f"sqlite:///{db}"


def test_a_study_refused_after_its_base_design_leaves_no_folder(tmp_path):
    bad = tmp_path / "diverging.yaml"
    bad.write_text(DIVERGING)
    result = tune(str(bad), "--out", str(tmp_path / "out" / "deep"), "--jobs", "1")
    assert result.exit_code == 2 and "has no base value" in result.output, result.output
    assert not (tmp_path / "out").exists()


# --- The study folder ----------------------------------------------------------------

def _run_folder(tmp_path: Path, out: Path) -> Path:
    from .conftest import small_yaml

    scenario = tmp_path / "small_run.yaml"
    scenario.write_text(small_yaml(cart=3, t_final=0.5, name="small"))
    result = runner.invoke(app, ["run", str(scenario), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    return out / "small"


@pytest.mark.parametrize("what", ["run", "user-best", "user-trials", "symlink", "file",
                                  "foreign-pareto"])
def test_a_folder_the_study_did_not_write_is_refused_untouched(tmp_path, what):
    path = tune_file(tmp_path, trials=2)
    out = tmp_path / "out"
    folder = out / "small"
    if what == "run":
        _run_folder(tmp_path, out)
    elif what in ("user-best", "user-trials"):
        folder.mkdir(parents=True)
        (folder / ("best.yaml" if what == "user-best" else "trials.csv")).write_text("mine\n")
    elif what == "symlink":
        (tmp_path / "elsewhere").mkdir()
        out.mkdir()
        folder.symlink_to(tmp_path / "elsewhere")
    elif what == "file":
        out.mkdir()
        folder.write_text("a file\n")
    else:  # a study folder whose pareto/ holds a file named like the study's own
        assert tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots").exit_code == 0
        (folder / "pareto").mkdir(exist_ok=True)
        (folder / "pareto" / "trial-00099.yaml").write_text("copied in\n")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots",
                  *(["--resume"] if what == "foreign-pareto" else []))
    assert result.exit_code == 2, result.output
    assert "choose another --out" in result.output and "Traceback" not in result.output
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before
    if what == "symlink":
        assert list((tmp_path / "elsewhere").iterdir()) == []


def test_a_rerun_keeps_the_users_files_and_replaces_only_its_own(tmp_path):
    more = "  - minimize: {controller: squaring, variable: total, metric: control_effort}\n"
    path = tune_file(tmp_path, "front", trials=6, more=more,
                     sampler="{type: nsga2, population_size: 4}")
    path.write_text(path.read_text().replace(
        "constraints:\n  - {controller: squaring, variable: total, metric: control_effort, "
        "max: base}\n", ""))
    out = tmp_path / "out"
    assert tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots").exit_code == 0
    folder = out / "front"
    manifest = json.loads((folder / "manifest.json").read_text())
    listed = [f for f in manifest["files"] if f.startswith("pareto/")]
    assert listed and sorted(listed) == sorted(f"pareto/{p.name}"
                                               for p in (folder / "pareto").iterdir())
    (folder / "notes.txt").write_text("my notes\n")
    (folder / "pareto" / "my_notes.txt").write_text("about the front\n")
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots", "--resume",
                  "--trials", "9")
    assert result.exit_code == 0, result.output
    assert (folder / "notes.txt").read_text() == "my notes\n"
    assert (folder / "pareto" / "my_notes.txt").read_text() == "about the front\n"
    manifest = json.loads((folder / "manifest.json").read_text())
    listed = sorted(f for f in manifest["files"] if f.startswith("pareto/"))
    mine = sorted(f"pareto/{p.name}" for p in (folder / "pareto").iterdir()
                  if p.name != "my_notes.txt")
    assert listed == mine == sorted(f"pareto/trial-{p['number']:05d}.yaml"
                                    for p in manifest["pareto"])
    assert not [p for p in folder.iterdir() if p.name.startswith(".tmp-")]


def test_a_study_with_no_feasible_trial_removes_only_its_own_stale_best_yaml(tmp_path):
    path = tune_file(tmp_path, trials=2)
    out = tmp_path / "out"
    assert tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots").exit_code == 0
    best = out / "small" / "best.yaml"
    assert best.is_file()
    infeasible = path.read_text().replace("max: base}", "max: 0.0}")
    path.write_text(infeasible)
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots", "--overwrite")
    assert result.exit_code == 0, result.output
    assert "no feasible trial" in result.output
    assert not best.exists()  # the study's own, listed in its manifest: stale, removed
    manifest = json.loads((out / "small" / "manifest.json").read_text())
    assert "best.yaml" not in manifest["files"]
    # A best.yaml the study did not write is never removed: the folder is refused.
    best.write_text("the user's own design\n")
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots", "--resume")
    assert result.exit_code == 2 and "best.yaml" in result.output
    assert best.read_text() == "the user's own design\n"


def test_a_folder_killed_before_its_first_outputs_is_resumed(tmp_path):
    """Only the study's database is there (the process was killed during its first
    trials): it is the study's folder, and --resume continues it."""
    path = tune_file(tmp_path, trials=3)
    out = tmp_path / "out"
    assert tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots",
                "--trials", "1").exit_code == 0
    folder = out / "small"
    for entry in folder.iterdir():
        if entry.name not in ("study.db", "study.db.lock", "study.db-wal", "study.db-shm"):
            entry.unlink()
    (folder / ".tmp-999999999-abcd-best.yaml").write_text("half written\n")
    result = tune(str(path), "--out", str(out), "--jobs", "1", "--no-plots", "--resume")
    assert result.exit_code == 0, result.output
    assert not (folder / ".tmp-999999999-abcd-best.yaml").exists()  # a dead writer's
    import pandas as pd

    assert len(pd.read_csv(folder / "trials.csv")) == 3


def test_a_study_database_that_is_a_link_is_refused_and_its_target_untouched(tmp_path):
    path = tune_file(tmp_path, trials=2)
    outside = tmp_path / "outside.db"
    outside.write_bytes(b"")
    folder = tmp_path / "out" / "small"
    folder.mkdir(parents=True)
    (folder / "study.db").symlink_to(outside)
    result = tune(str(path), "--out", str(tmp_path / "out"), "--jobs", "1")
    assert result.exit_code == 2, result.output
    assert f"error: {folder}:" in result.output and "symbolic link" in result.output
    assert outside.read_bytes() == b"" and sorted(os.listdir(folder)) == ["study.db"]
