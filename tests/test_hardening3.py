"""Hostile input, faults and kills, third round (issue 31): the newer surfaces (tune,
report, compare, diff, trim, delays, overrides). One test (or parametrised family) per
class of problem found; the generated cases are in test_hostile_properties.py."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

from .conftest import sigint_default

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


# --- 1. Data loss: a folder is replaced only of what smcsq wrote -------------------------

SWEEP = ("name: sw\nbase: s.yaml\n"
         "axes: [{label: gamma, path: design.gamma, values: [10.0, 20.0]}]\n"
         "tables: {rows: gamma, metrics: [rms_error]}\n")


def _sweep(tmp_path: Path, *extra: object) -> Path:
    (tmp_path / "s.yaml").write_text(BASE)
    (tmp_path / "sw.yaml").write_text(SWEEP)
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1,
                      *extra])
    assert result.exit_code == 0, result.output
    return tmp_path / "res" / "sw"


@pytest.mark.parametrize("planted", ["notes.txt", "analysis/nb.ipynb", "my_sketch.png"])
def test_a_rerun_refuses_to_delete_files_it_did_not_write(tmp_path, planted):
    run = _run_folder(tmp_path)
    (run / planted).parent.mkdir(exist_ok=True)
    (run / planted).write_text("mine")
    before = _tree(run)
    result = _invoke(["run", tmp_path / "s.yaml", "--out", tmp_path / "res"])
    assert result.exit_code == 2, result.output
    assert planted.split("/")[0] in result.output and "did not write" in result.output
    assert _tree(run) == before  # refused before anything ran
    # a golden folder (metrics.csv alone, no manifest) with a picture of the user's
    for name in list(before):
        if name != "metrics.csv" and not name.startswith(planted.split("/")[0]):
            (run / name).unlink()
    assert _invoke(["run", tmp_path / "s.yaml", "--out", tmp_path / "res"]).exit_code == 2
    (run / planted).unlink()
    if "/" in planted:
        (run / planted).parent.rmdir()
    assert _invoke(["run", tmp_path / "s.yaml", "--out", tmp_path / "res"]).exit_code == 0


def test_a_monte_carlo_rerun_keeps_the_users_files(tmp_path):
    (tmp_path / "s.yaml").write_text(BASE + "uncertainty: [{parameter: mass, relative: 0.2}]\n")
    args = ["run", tmp_path / "s.yaml", "--monte-carlo", 2, "--out", tmp_path / "res",
            "--jobs", 1]
    assert _invoke(args).exit_code == 0
    (folder,) = (tmp_path / "res").iterdir()
    (folder / "notes.txt").write_text("mine")
    result = _invoke(args)
    assert result.exit_code == 2 and "notes.txt" in result.output
    assert (folder / "notes.txt").read_text() == "mine"


def test_a_sweep_rerun_refuses_to_delete_a_points_user_files(tmp_path):
    root = _sweep(tmp_path)
    point = next((root / "points").iterdir())
    (point / "notes.txt").write_text("mine")
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1])
    assert result.exit_code == 2 and "notes.txt" in result.output
    assert (point / "notes.txt").read_text() == "mine"
    # --resume keeps complete points as they are, user files included
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1,
                      "--resume"])
    assert result.exit_code == 0 and (point / "notes.txt").read_text() == "mine"


# --- 2 and 3. A sweep's own files: never written through a link; damage recomputed -------

@pytest.mark.parametrize("planted", ["failures.csv", "sweep.json", "sweep.csv",
                                     ".sweep.csv.tmp", "tables/rms_error.csv"])
def test_a_sweep_never_writes_through_a_planted_link(tmp_path, planted):
    root = _sweep(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("original")
    target = root / planted
    target.parent.mkdir(exist_ok=True)
    if os.path.lexists(target):
        target.unlink()
    target.symlink_to(victim)
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1,
                      "--resume"])
    assert result.exit_code == 0, result.output
    assert victim.read_text() == "original"
    assert not target.is_symlink() or planted == ".sweep.csv.tmp"


@pytest.mark.parametrize("damage", ["file", "link", "link-outside"])
def test_a_damaged_sweep_point_is_recomputed_cleanly(tmp_path, damage):
    root = _sweep(tmp_path)
    point = sorted((root / "points").iterdir())[0]
    moved = tmp_path / "moved"
    os.rename(point, moved)
    if damage == "file":
        point.write_text("x")
    else:  # a link to a complete point: not read as the point (it may lie anywhere)
        point.symlink_to(moved if damage == "link-outside" else root / "points")
    before = _tree(moved)
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1,
                      "--resume"])
    assert result.exit_code == 0, result.output
    assert "ran 1, skipped 1" in result.output
    assert point.is_dir() and not point.is_symlink()
    assert (root / "failures.csv").read_text().count("\n") == 1  # the header alone
    assert _tree(moved) == before  # the link was removed, not followed


@pytest.mark.parametrize("planted", ["points", "tables", "sweep.json", "failures.csv"])
def test_a_sweep_refuses_a_folder_or_link_where_its_own_goes(tmp_path, planted):
    root = _sweep(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    target = root / planted
    if target.is_dir():
        os.rename(target, tmp_path / "gone")
        target.symlink_to(outside)
    else:
        target.unlink()
        target.mkdir()
    result = _invoke(["sweep", tmp_path / "sw.yaml", "--out", tmp_path / "res", "--jobs", 1])
    assert result.exit_code == 2, result.output
    assert planted in result.output
    assert not any(outside.iterdir())


def test_compare_finds_each_differing_setting_among_many(tmp_path):
    # 40,000 resolved settings took 10 s (a list-membership test per key): now a dict.
    from smcsq.files.compare import Run, setting_differences

    def resolved(changed: int) -> dict:
        return {"design": {f"k{i}": (i if i != changed else -1) for i in range(20_000)},
                "plant": {"rows": [[i, i + 1] for i in range(10_000)]}, "empty": [],
                "flag": True if changed else 1}

    runs = [Run(label=str(k), path=Path(str(k)), resolved=resolved(k)) for k in (0, 7)]
    found = dict(setting_differences(runs))
    # k0 and k7 changed, and true is not 1 (the values differ in type)
    assert sorted(found) == ["design.k0", "design.k7", "flag"]
    assert found["design.k7"] == ["7", "-1"]


def test_an_empty_out_is_bad_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(BASE)
    for command in (["run", "s.yaml"], ["sweep", "s.yaml"], ["tune", "s.yaml"]):
        result = _invoke([*command, "--out", ""])
        assert result.exit_code == 2 and "empty path" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


# --- 3. No NaN reported as a finished result ---------------------------------------------

@pytest.mark.parametrize("setting, field", [
    ("references.cart3_pos={type: sine, amplitude: 1.0, frequency: 1.0, offset: 1e200}",
     "references.cart3_pos.offset"),
    ("references.cart3_pos={type: constant, value: 1e305}", "references.cart3_pos.value"),
    ("references.cart3_pos={type: step, time: 0.1, value: 1e300}",
     "references.cart3_pos.value"),
    ("references.cart3_pos.amplitude=1e155", "references.cart3_pos.amplitude"),
    ("references.cart3_pos.amplitude=-1.0000001e12", "references.cart3_pos.amplitude"),
    ("disturbances=[{name: n, target: sensor, channel: cart3_pos, type: white_noise, "
     "intensity: 1e308, sample_time: 0.01}]", "disturbances[0].intensity"),
    ("disturbances=[{name: n, target: input, channel: u1, type: sine, amplitude: 1e20}]",
     "disturbances[0].amplitude"),
    ("initial_state={cart3_pos: 1e300}", "initial_state.cart3_pos"),
    ("controllers=[{law: squaring, reaching: {function: sat, eta: 1e308, "
     "boundary_layer: 0.1}}]", "controllers[0].reaching.eta"),
])
def test_a_value_beyond_what_the_loop_resolves_is_bad_input(tmp_path, setting, field):
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    result = _invoke(["run", path, "--out", tmp_path / "res", "-s", setting])
    assert result.exit_code == 2, result.output
    assert f"field '{field}'" in result.output and "beyond 1e+12" in result.output
    assert f"--set {setting}" in result.output
    assert not (tmp_path / "res").exists()


def test_a_reference_at_the_limit_is_resolved_exactly(tmp_path):
    # pseudo_inverse applies no input on the 4-cart chain with carts 1 and 4 actuated
    # (cases of findings 3.04/3.05): its error is the reference itself, so its largest
    # error is the largest sample of A sin(t), computed here independently.
    import numpy as np

    path = tmp_path / "s.yaml"
    path.write_text(BASE.replace("[squaring]", "[pseudo_inverse]"))
    amplitude = 1e12
    result = _invoke(["run", path, "--out", tmp_path / "res", "-s",
                      f"references.cart3_pos.amplitude={amplitude}"])
    assert result.exit_code == 0, result.output
    rows = (tmp_path / "res" / "s" / "metrics.csv").read_text().splitlines()
    value = next(float(r.split(",")[4]) for r in rows
                 if ",pseudo_inverse,cart3_pos,max_abs_error," in r)
    t = np.arange(201) * 0.001
    assert value == pytest.approx(float(np.max(np.abs(amplitude * np.sin(t)))), rel=1e-9)


def test_a_boundary_layer_narrower_than_the_numerics_resolve_is_bad_input(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    setting = ("controllers=[{law: squaring, reaching: {function: tanh, eta: 1.0, "
               "boundary_layer: 1e-310}}]")
    result = _invoke(["validate", path, "-s", setting])
    assert result.exit_code == 2 and "1e-310 is narrower than 1e-12" in result.output
    assert "use function: sign" in result.output


@pytest.mark.parametrize("t_final", ["1e-310", "5e-324", "1e-13"])
def test_a_run_shorter_than_one_step_is_bad_input(tmp_path, t_final):
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    result = _invoke(["run", path, "--out", tmp_path / "res", "-s",
                      f"simulation.t_final={t_final}"])
    assert result.exit_code == 2 and "shorter than one step" in result.output, result.output
    assert not (tmp_path / "res").exists()


def test_a_nan_metric_of_a_run_that_passed_the_divergence_check_is_a_divergence():
    # The safety net under the limits above: whatever makes a metric NaN, the run is
    # reported diverged, at the first sample where a signal is not finite, with a reason.
    import types

    import numpy as np

    from smcsq.simulation.runner import _unresolved

    t = np.arange(6) * 0.1
    x_ref = np.ones((6, 2))
    x_ref[3:, 1] = np.nan
    tr = types.SimpleNamespace(t=t, x_ref=x_ref, y=np.zeros((6, 2)), u_cmd=np.zeros((6, 1)),
                               u_applied=np.zeros((6, 1)), s=None, diverged=False,
                               divergence_time=None, unresolved=None)
    rows = [("cart3_pos", "rms_error", float("nan")), ("s1", "reaching_time", float("inf")),
            ("total", "diverged", 0.0), ("total", "simulated_time", 0.5)]
    out = _unresolved(tr, rows)
    assert tr.diverged and tr.divergence_time == pytest.approx(0.3)
    assert "rms_error of cart3_pos is not finite" in tr.unresolved
    assert ("total", "diverged", 1.0) in out and ("total", "divergence_time", t[3]) in out
    # a reaching time never reached (inf) is a finished result
    tr.diverged = False
    assert _unresolved(tr, rows[1:]) == rows[1:] and not tr.diverged


# --- 9. Messages: the value as given, the field (and the --set) it came from --------------

@pytest.mark.parametrize("args, shown", [
    (["--vt", 502, "--altitude", "50000.00001"], "altitude 50000.00001 ft is outside"),
    (["--vt", 502, "--altitude", 0, "--xcg", "0.5000001"], "xcg = 0.5000001 is outside"),
    (["--vt", 502, "--altitude", 0, "--xcg", "0.1999999"], "xcg = 0.1999999 is outside"),
    (["--vt", 502, "--altitude", 0, "--gamma", "90.0000001"], "got 90.0000001 deg"),
    (["--vt", 502, "--altitude", "-7"], "altitude -7 ft is outside"),
])
def test_a_trim_value_is_shown_as_given_not_rounded_onto_its_bound(args, shown):
    result = _invoke(["trim", *args])
    assert result.exit_code == 2 and shown in result.output, result.output


def test_shown_beyond_never_reads_as_a_bound():
    from smcsq.base.thresholds import shown_beyond

    for bound in (0.2, 0.5, 50000.0, 90.0, -90.0, 1e-9):
        for value in (bound * (1 + 1e-7), bound * (1 - 1e-12), bound + 1e-3):
            text = shown_beyond(value, bound)
            assert float(text) != bound and (float(text) > bound) == (value > bound)


@pytest.mark.parametrize("setting, field", [
    ("input_delay=2e7", "input_delay"), ("input_delay=1e300", "input_delay"),
    ("sensors.cart3_pos.delay=2e7", "sensors.cart3_pos.delay"),
    ("actuators.u1.delay=2.0", "actuators.u1.delay"),
])
def test_a_delay_longer_than_the_run_is_named_as_such(tmp_path, setting, field):
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    result = _invoke(["validate", path, "-s", setting])
    assert result.exit_code == 2
    assert f"--set {setting}" in result.output and f"field '{field}'" in result.output
    assert "not shorter than the run" in result.output and "GiB" not in result.output
    assert len(result.output) < 400


def test_the_work_estimate_counts_the_delay_rings(tmp_path):
    from smcsq.files.config.scenario import WORK_RING, run_work

    assert run_work(8, 1000, 1, False, 2) - run_work(8, 1000, 1, False) == pytest.approx(
        2 * WORK_RING * 1000)
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    many = ",".join(["squaring"] * 10)
    common = ["validate", path, "-s", "simulation.dt=0.00001", "-s", "simulation.t_final=50.0",
              "-s", f"controllers=[{many}]"]
    plain = _invoke([*common])
    delayed = _invoke([*common, "-s", "input_delay=0.03", "-s", "sensors.cart3_pos.delay=0.01"])
    assert plain.exit_code == delayed.exit_code == 2
    estimate = [float(r.output.split("work estimate is ")[1].split()[0])
                for r in (plain, delayed)]
    assert estimate[1] > estimate[0] and "2 delay rings" in delayed.output


# --- 5, 7, 9. Tune files, options and stderr -----------------------------------------------

TUNE = ("name: t\nbase: s.yaml\nspace:\n  design.gamma: {log_uniform: [1.0, 200.0]}\n"
        "objectives:\n  - minimize: {controller: squaring, variable: cart3_pos, "
        "metric: rms_error}\nsampler: random\nseed: 1\ntrials: 3\n")


@pytest.mark.parametrize("option", [["--set", "design.gama=3"], ["--name", "x"]])
def test_an_override_given_with_a_tune_file_is_bad_input(tmp_path, option):
    (tmp_path / "s.yaml").write_text(BASE)
    (tmp_path / "t.yaml").write_text(TUNE)
    assert _invoke(["validate", tmp_path / "t.yaml"]).exit_code == 0
    result = _invoke(["validate", tmp_path / "t.yaml", *option])
    assert result.exit_code == 2 and f"{option[0]} does not apply to a tune file" in result.output


def test_a_tune_space_too_long_to_validate_is_refused_before_the_first_value(tmp_path):
    from smcsq.files.config.tune import MAX_CHOICES, MAX_PROBES

    (tmp_path / "s.yaml").write_text(BASE)
    choices = ", ".join(str(10.0 + k) for k in range(MAX_CHOICES))
    space = "".join(f"  {p}: {{choice: [{choices}]}}\n"
                    for p in ("design.gamma", "design.Q.weight"))
    (tmp_path / "t.yaml").write_text(TUNE.replace(
        "  design.gamma: {log_uniform: [1.0, 200.0]}\n", space))
    from smcsq.files.config import tune as tune_config

    built = []
    original = tune_config._probe_space
    tune_config._probe_space = lambda *a: built.append(1) or original(*a)
    try:
        result = _invoke(["validate", tmp_path / "t.yaml"])
    finally:
        tune_config._probe_space = original
    assert result.exit_code == 2 and f"more than the limit of {MAX_PROBES:,}" in result.output
    assert "2,000 values to validate" in result.output and "t.yaml:3" in result.output
    assert not built  # refused before the first scenario is built


def test_a_monte_carlo_count_too_large_names_the_option(tmp_path):
    (tmp_path / "s.yaml").write_text(BASE + "uncertainty: [{parameter: mass, relative: 0.2}]\n")
    result = _invoke(["run", tmp_path / "s.yaml", "--monte-carlo", 1_000_000_000, "--out",
                      tmp_path / "res", "--jobs", 1])
    assert result.exit_code == 2
    assert result.output.startswith("error: --monte-carlo 1000000000: ")
    assert "monte_carlo.realisations" not in result.output
    assert not (tmp_path / "res").exists()


def test_floating_point_warnings_never_reach_stderr(tmp_path):
    # Whatever overflows inside numpy, scipy or smcsq, the command's own checks report it;
    # a RuntimeWarning with a source path is not printed.
    script = textwrap.dedent("""
        import sys, numpy as np
        from smcsq.cli import commands
        def noisy():
            exec("np.array([1e308]) * 10; np.log(np.array([-1.0]))",
                 {"__name__": "smcsq.simulation.fake", "np": np})
            print("done")
        commands.app = noisy
        commands.main()
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and "done" in result.stdout, result.stderr
    assert "RuntimeWarning" not in result.stderr


def test_a_nonlinear_stop_gives_one_time(tmp_path):
    config = Path(__file__).parent.parent / "configs" / "aircraft_nonlinear_flight_path_small.yaml"
    result = _invoke(["run", config, "--out", tmp_path / "res", "--name", "nl", "--no-plots",
                      "-s", "simulation.t_final=0.1", "-s", "initial_state={gamma_fp: 0.05}",
                      "-s", "actuators={}"])
    assert result.exit_code in (0, 1), result.output
    manifest = json.loads((tmp_path / "res" / "nl" / "manifest.json").read_text())
    stopped = [c["simulation"] for c in manifest["controllers"].values()
               if c["simulation"].get("divergence_reason")]
    assert stopped
    for sim in stopped:
        first = sim["divergence_reason"].split("t = ", 1)[1].split(" s", 1)[0]
        assert float(first) == pytest.approx(sim["divergence_time"], abs=1e-12)


# --- 8. Written on error: a tune stopped before its first trial leaves nothing -----------

_STALL_STUDY = textwrap.dedent("""
    import sys, time
    from smcsq.studies import tune

    original, flag = tune.create_study, sys.argv[3]
    def stalled(*args, **kwargs):  # the study is being created: say so, wait for a signal
        out = original(*args, **kwargs)
        open(flag, "w").close()
        time.sleep(60)
        return out
    tune.create_study = stalled
    from smcsq.cli.commands import main
    sys.argv = ["smcsq", "tune", sys.argv[1], "--out", sys.argv[2], "--no-plots",
                "--jobs", "1"]
    main()
""")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_tune_stopped_before_its_first_trial_leaves_nothing(tmp_path, sig):
    (tmp_path / "s.yaml").write_text(BASE)
    (tmp_path / "t.yaml").write_text(TUNE)
    flag, out = tmp_path / "creating", tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", _STALL_STUDY, str(tmp_path / "t.yaml"),
                             str(out), str(flag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
    try:
        deadline = time.monotonic() + 120
        while not flag.exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "nothing written" in err and "Traceback" not in err
    assert not out.exists()  # the study database it had created is gone with its folder


def test_files_put_in_place_have_the_ordinary_mode(tmp_path):
    # mkstemp creates 0600: a report page, sweep.csv or tune's trials.csv written through
    # it was unreadable to the rest of a group sharing the results.
    from smcsq.files.writers import UMASK

    root = _sweep(tmp_path)
    assert _invoke(["report", tmp_path / "res"]).exit_code == 0
    for path in (root / "sweep.csv", root / "failures.csv", root / "sweep.json",
                 root / "tables" / "rms_error.csv", tmp_path / "res" / "index.html"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~UMASK, path


def test_a_nan_metric_on_the_batched_monte_carlo_path_is_scored_alone(tmp_path, monkeypatch):
    # The realisations that run to the end are scored together (metrics.batch_rows); one
    # whose metrics come out NaN there is scored again alone, through trajectory_rows,
    # where a NaN that remains is a divergence with a reason (the test above).
    from smcsq.files.config import load_scenario
    from smcsq.simulation import metrics, runner

    path = tmp_path / "s.yaml"
    path.write_text(BASE + "disturbances: [{name: n, target: sensor, channel: cart3_pos, "
                    "type: white_noise, intensity: 1e-6, sample_time: 0.01}]\n")
    prepared = runner.prepare(load_scenario(path).spec)
    clean = runner.score_controller(prepared, "squaring", [1, 2, 3])
    original, real_rows, alone = metrics.batch_rows, runner.trajectory_rows, []

    def poisoned(*args, **kwargs):
        out = original(*args, **kwargs)
        out[1] = [(v, m, float("nan") if m == "rms_error" else x) for v, m, x in out[1]]
        return out

    def traced(spec, tr, cache=None):
        alone.append(tr)
        return real_rows(spec, tr, cache)

    monkeypatch.setattr(metrics, "batch_rows", poisoned)
    monkeypatch.setattr(runner, "trajectory_rows", traced)
    rows = runner.score_controller(prepared, "squaring", [1, 2, 3])
    assert len(alone) == 1  # the poisoned realisation only
    assert rows[0] == clean[0] and rows[2] == clean[2]
    again = dict(((v, m), x) for v, m, x in rows[1])
    assert again[("cart3_pos", "rms_error")] == pytest.approx(
        dict(((v, m), x) for v, m, x in clean[1])[("cart3_pos", "rms_error")], rel=1e-9)
