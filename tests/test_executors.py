"""The executor options of sweep, run --monte-carlo and tune: a scheduler that does not
answer, an address that is none, a Dask executor for runs that have nothing to share out,
a Monte Carlo set refused after its first realisation: each is bad input (exit 2) that
names the option and leaves nothing behind, --out included. (The real cluster:
tests/test_cluster_dask.py.)"""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

from .conftest import ROOT
from .servers import free_port
from .test_tune import tune_file

runner = CliRunner()
GUST = str(ROOT / "configs" / "aircraft_gust.yaml")
SWEEP = str(ROOT / "configs" / "sweeps" / "msd_tracked_state.yaml")


def _commands(tmp_path, address: str) -> dict[str, list[str]]:
    out = str(tmp_path / "out" / "deep")
    dask = ["--executor", "dask", "--scheduler", address]
    return {"sweep": ["sweep", SWEEP, "--out", out, *dask],
            "monte-carlo": ["run", GUST, "--monte-carlo", "20", "--out", out, *dask],
            "tune": ["tune", str(tune_file(tmp_path, trials=2)), "--out", out, *dask]}


@pytest.mark.parametrize("command", ["sweep", "monte-carlo", "tune"])
def test_a_scheduler_that_does_not_answer_is_bad_input_and_nothing_is_written(tmp_path,
                                                                            command):
    address = f"tcp://127.0.0.1:{free_port()}"
    result = runner.invoke(app, _commands(tmp_path, address)[command])
    assert result.exit_code == 2, result.output
    assert f"error: --scheduler {address}: no Dask scheduler answers there" in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["host-without-port", "http://host:8786", "tcp://:8786"])
def test_an_address_that_is_none_is_bad_input(tmp_path, address):
    result = runner.invoke(app, _commands(tmp_path, address)["monte-carlo"])
    assert result.exit_code == 2 and "tcp://HOST:PORT" in result.output, result.output
    assert not (tmp_path / "out").exists()


def test_the_executor_options_go_together(tmp_path):
    result = runner.invoke(app, ["run", GUST, "--monte-carlo", "4", "--scheduler",
                                 "tcp://127.0.0.1:1", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "--executor dask" in result.output
    result = runner.invoke(app, ["tune", str(tune_file(tmp_path, trials=2)), "--executor",
                                 "dask", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "--scheduler" in result.output
    assert not (tmp_path / "o").exists()


def test_a_dask_executor_for_single_runs_is_refused(tmp_path):
    """Single runs are simulated here: a cluster would get nothing (it answers: this test
    listens on a port of its own)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        result = runner.invoke(app, ["run", str(ROOT / "configs" / "msd_track_cart3.yaml"),
                                     "--executor", "dask", "--scheduler",
                                     f"tcp://127.0.0.1:{port}", "--out",
                                     str(tmp_path / "o")])
    assert result.exit_code == 2 and "Monte Carlo" in result.output, result.output
    assert not (tmp_path / "o").exists()


def test_a_monte_carlo_refused_after_its_first_realisation_leaves_no_out(tmp_path):
    out = tmp_path / "out" / "new"
    result = runner.invoke(app, ["run", GUST, "--monte-carlo", "1000000000", "--out",
                                 str(out), "--no-plots"])
    assert result.exit_code == 2 and "GiB" in result.output, result.output
    assert not (tmp_path / "out").exists()


def test_a_dask_worker_installs_a_point_only_where_it_sees_the_parents_probe(tmp_path):
    """A worker that shares the parent's file system (it sees the probe file in the
    points folder) writes the point itself; one that does not (elsewhere, or a folder it
    cannot see) returns the same files as bytes for the parent to install."""
    from smcsq.files.config.sweep import load_sweep
    from smcsq.studies import sweeps

    path = tmp_path / "g.yaml"
    path.write_text(f"name: g\nbase: {ROOT / 'configs' / 'msd_track_cart3.yaml'}\n"
                    "axes: [{path: design.gamma, values: [10.0, 20.0]}]\n")
    sweep = load_sweep(path)
    p = sweep.points[0]
    points = tmp_path / "points"
    points.mkdir()
    (points / ".smcsq-shared-1-abc").touch()

    def task(probe: str) -> sweeps.PointTask:
        return sweeps.PointTask(index=p.index, name=p.name, id=p.id, data=p.data,
                                base_dir=str(sweep.base_dir), source=sweep.source.file,
                                values=p.values, plots=False, timeseries=False,
                                provenance={"fixed": True}, points_dir=str(points),
                                probe=probe)

    elsewhere = sweeps.run_point(task(".smcsq-shared-1-not-here"))
    assert elsewhere.error is None and not elsewhere.installed and elsewhere.files
    assert not (points / p.name).exists()
    shared = sweeps.run_point(task(".smcsq-shared-1-abc"))
    assert shared.error is None and shared.installed and shared.files == {}
    assert {f.name: f.read_bytes() for f in (points / p.name).iterdir()} == elsewhere.files
