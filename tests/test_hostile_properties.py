"""Generated hostile input for every command that reads a file (issue 31): damaged result
trees for ``report``, ``compare`` and ``diff``, tune files, ``--set`` values, run
settings and trim arguments. Each asserts the contract of docs/outputs.md: exit 0, 1 or 2
and never a traceback; nothing outside ``--out``/DIR touched (no link followed for a
write); nothing written on exit 2; no NaN reported as a finished result.

The default profile keeps these quick (a handful of examples each, no deadline); the
``slow`` marker's twins run many more (``make test-slow``)."""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from smcsq.cli.commands import app

QUICK = settings(max_examples=12, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow,
                                        HealthCheck.function_scoped_fixture])
HEAVY = settings(max_examples=150, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow,
                                        HealthCheck.function_scoped_fixture])

BASE = ("plant: {model: mass_spring_damper}\ncontrollers: [squaring, pseudo_inverse]\n"
        "design: {Q: {track: cart3_pos}, R: 10.0, gamma: 20.0}\n"
        "references: {cart3_pos: {type: sine, amplitude: 1.0, frequency: 1.0}}\n"
        "simulation: {t_final: 0.1, dt: 0.001}\noutput: {plots: false}\n")
SWEEP = ("name: sw\nbase: s.yaml\n"
         "axes: [{label: gamma, path: design.gamma, values: [10.0, 20.0]}]\n"
         "tables: {rows: gamma, metrics: [rms_error]}\n")


def _invoke(args: list[object]):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert "Traceback" not in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        repr(result.exception), result.output)
    return result


def snapshot(root: Path) -> dict[str, object]:
    """Every entry under ``root`` (links not followed): a file's bytes, a link's target,
    a FIFO's or folder's kind."""
    out: dict[str, object] = {}
    if not os.path.lexists(root):
        return out
    for dirpath, dirnames, filenames in os.walk(root):
        for name in sorted(dirnames + filenames):
            p = Path(dirpath) / name
            info = os.lstat(p)
            rel = str(p.relative_to(root))
            if stat.S_ISLNK(info.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISREG(info.st_mode):
                out[rel] = p.read_bytes()
            else:
                out[rel] = ("kind", stat.S_IFMT(info.st_mode))
    return out


@pytest.fixture(scope="module")
def trees(tmp_path_factory) -> Path:
    """A results folder holding a run and a sweep, made once."""
    top = tmp_path_factory.mktemp("trees")
    (top / "s.yaml").write_text(BASE)
    (top / "sw.yaml").write_text(SWEEP)
    assert _invoke(["run", top / "s.yaml", "--out", top / "res"]).exit_code == 0
    assert _invoke(["sweep", top / "sw.yaml", "--out", top / "res", "--jobs", 1]
                   ).exit_code == 0
    return top / "res"


# --- damaged result trees -------------------------------------------------------------

json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30),
                      st.floats(allow_nan=False, allow_infinity=False),
                      st.text(max_size=20))
json_value = st.recursive(json_leaf, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.sampled_from(["scenario", "kind", "files", "controllers", "plant", "resolved_scenario",
                     "tracked_states", "sweep_point", "points", "x"]), inner, max_size=4),
    max_leaves=12)
RAW_JSON = [b'{"a": 1, "a": 2}', b'{"x": NaN}', b"[1, 2, 3]", b'{"s": "\\ud800"}',
            b'{"n": ' + b"9" * 5000 + b"}", b'{"a": ' * 200 + b"1" + b"}" * 200, b"",
            b"\xff\xfe\x00", b'{"files": ["../../outside.txt", "/dev/zero"]}']
RAW_CSV = [b"a,a,b\n1,2,3\n", b"controller,variable,metric,value\nx,y,z\n",
           b"controller,variable,metric,value\nx,y,z,1\nx,y,z,2\n",
           b"controller,variable,metric,value\nx,y,z,not-a-number\n",
           b",".join(b"c%d" % i for i in range(3000)) + b"\n", b"\r\r\n\x00", b""]

ACTIONS = ["bytes", "json", "raw_json", "raw_csv", "truncate", "link_out", "link_dir_out",
           "fifo", "dir", "delete", "plant_tmp_link", "plant_page_link"]


@st.composite
def damage(draw, names: list[str]):
    count = draw(st.integers(1, 3))
    out = []
    for _ in range(count):
        action = draw(st.sampled_from(ACTIONS))
        name = draw(st.sampled_from(names))
        payload: object = None
        if action == "bytes":
            payload = draw(st.binary(max_size=300))
        elif action == "json":
            payload = json.dumps(draw(json_value)).encode()
        elif action == "raw_json":
            payload = draw(st.sampled_from(RAW_JSON))
        elif action == "raw_csv":
            payload = draw(st.sampled_from(RAW_CSV))
        elif action == "truncate":
            payload = draw(st.floats(0, 1))
        out.append((action, name, payload))
    return out


def _inside_real_folders(root: Path, target: Path) -> bool:
    """Every folder between ``root`` and ``target`` is a folder, not a link (a step never
    damages anything through a link an earlier step planted)."""
    here = root
    for part in target.relative_to(root).parts[:-1]:
        here = here / part
        if here.is_symlink() or not here.is_dir():
            return False
    return True


def _apply(root: Path, outside: Path, steps) -> None:
    for action, name, payload in steps:
        target = root / name
        if not _inside_real_folders(root, target):
            continue
        if action == "plant_tmp_link":
            target = target.parent / f".{target.name}.tmp"
            if not os.path.lexists(target):
                target.symlink_to(outside / "victim.txt")
            continue
        if action == "plant_page_link":
            if not os.path.lexists(root / "index.html"):
                (root / "index.html").symlink_to(outside / "victim.txt")
            continue
        if not os.path.lexists(target) and action not in ("fifo", "dir"):
            continue
        if action == "truncate":
            if target.is_file() and not target.is_symlink():
                data = target.read_bytes()
                target.write_bytes(data[: int(len(data) * payload)])
            continue
        if isinstance(payload, bytes):
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif os.path.lexists(target):
                target.unlink()
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(payload)
            continue
        if os.path.lexists(target):
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()
        if action == "link_out":
            target.symlink_to(outside / "victim.txt")
        elif action == "link_dir_out":
            target.symlink_to(outside / "folder", target_is_directory=True)
        elif action == "fifo":
            target.parent.mkdir(parents=True, exist_ok=True)
            os.mkfifo(target)
        elif action == "dir":
            target.mkdir(parents=True)


def _damaged_copy(trees: Path, tmp: Path, steps) -> tuple[Path, Path]:
    root, outside = tmp / "res", tmp / "outside"
    if root.exists():
        shutil.rmtree(root)
    if outside.exists():
        shutil.rmtree(outside)
    shutil.copytree(trees, root, symlinks=True)
    (outside / "folder").mkdir(parents=True)
    (outside / "victim.txt").write_text("original,LEAKED_VALUE\n")
    (outside / "folder" / "rms_error.csv").write_text("gamma,LEAKED_VALUE\n1,2\n")
    _apply(root, outside, steps)
    return root, outside


def _names(trees: Path) -> list[str]:
    return sorted(k for k in snapshot(trees) if not k.startswith("_report"))


def _check_report(trees: Path, tmp: Path, steps) -> None:
    root, outside = _damaged_copy(trees, tmp, steps)
    before, before_out = snapshot(root), snapshot(outside)
    result = _invoke(["report", root])
    assert result.exit_code in (0, 2), result.output
    assert snapshot(outside) == before_out  # nothing outside DIR touched
    after = snapshot(root)
    if result.exit_code == 2:
        assert after == before, result.output  # nothing written on exit 2
        return
    changed = {k for k in set(after) | set(before) if after.get(k) != before.get(k)}
    assert all(k == "index.html" or k.startswith("_report") for k in changed), changed
    for k in changed:
        if isinstance(after.get(k), bytes):
            assert b"LEAKED_VALUE" not in after[k]  # no content from outside DIR shown


def _check_read_only(trees: Path, tmp: Path, steps, command: list[str]) -> None:
    root, outside = _damaged_copy(trees, tmp, steps)
    before, before_out = snapshot(root), snapshot(outside)
    args = [a.replace("ROOT", str(root)) for a in command]
    result = _invoke(args)
    assert result.exit_code in (0, 1, 2), result.output
    assert snapshot(root) == before and snapshot(outside) == before_out
    assert "LEAKED_VALUE" not in result.output


def test_report_on_damaged_trees(trees, tmp_path):
    @QUICK
    @given(damage(_names(trees)))
    def check(steps):
        _check_report(trees, tmp_path, steps)

    check()


@pytest.mark.slow
def test_report_on_damaged_trees_many(trees, tmp_path):
    @HEAVY
    @given(damage(_names(trees)))
    def check(steps):
        _check_report(trees, tmp_path, steps)

    check()


@pytest.mark.parametrize("command", [["compare", "ROOT/s", "ROOT/sw"],
                                     ["diff", "ROOT/s", "ROOT/sw/points/gamma-10"],
                                     ["diff", "ROOT", "ROOT"]])
def test_compare_and_diff_on_damaged_trees(trees, tmp_path, command):
    @QUICK
    @given(damage(_names(trees)))
    def check(steps):
        _check_read_only(trees, tmp_path, steps, command)

    check()


# --- tune files -------------------------------------------------------------------------

hostile_number = st.one_of(
    st.floats(), st.integers(-10 ** 40, 10 ** 40), st.booleans(), st.none(),
    st.sampled_from([5e-324, 1e-310, 1e308, -0.0, 2 ** 63, "1" * 4400, ".nan", ".inf", "x"]))
dimension = st.one_of(
    st.fixed_dictionaries({"uniform": st.lists(hostile_number, min_size=0, max_size=3)}),
    st.fixed_dictionaries({"log_uniform": st.lists(hostile_number, min_size=2, max_size=2)}),
    st.fixed_dictionaries({"int": st.lists(hostile_number, min_size=2, max_size=2)}),
    st.fixed_dictionaries({"choice": st.lists(hostile_number, min_size=0, max_size=5)}),
    st.dictionaries(st.text(max_size=8), hostile_number, max_size=2))
PATHS = ["design.gamma", "design.R", "design.Q.weight", "seed", "simulation.dt",
         "controllers.0.law", "references.cart3_pos.amplitude", "nonsense.path",
         "controllers.99999999999999999999.law", "design..gamma", ""]
tune_file = st.fixed_dictionaries(
    {"name": st.sampled_from(["t", "bad name/../x", "", "t" * 200]),
     "base": st.sampled_from(["s.yaml", "/dev/zero", ".", "missing.yaml", "s.yaml"]),
     "space": st.dictionaries(st.sampled_from(PATHS), dimension, max_size=3),
     "objectives": st.lists(st.fixed_dictionaries({"minimize": st.fixed_dictionaries({
         "controller": st.sampled_from(["squaring", "nobody"]),
         "variable": st.sampled_from(["cart3_pos", "total", "x"]),
         "metric": st.sampled_from(["rms_error", "control_effort", "nope"])})}),
         max_size=2),
     "trials": hostile_number, "seed": hostile_number},
    optional={"sampler": st.sampled_from(["random", "tpe", "nsga2", "bogus"]),
              "set": st.dictionaries(st.sampled_from(PATHS), hostile_number, max_size=2)})
INJECT = ["\x00", "\x07", "\x1b", "\x7f", "\ud800", "\ufeff", "9" * 4400, "&a [*a]",
          "!!python/object:os.system"]


def _check_tune_file(tmp: Path, data: dict, inject: str | None, at: float) -> None:
    import yaml

    (tmp / "s.yaml").write_text(BASE)
    text = yaml.safe_dump(data, allow_unicode=True)
    if inject is not None:
        cut = int(len(text) * at)
        text = text[:cut] + inject + text[cut:]
    path = tmp / "t.yaml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    before = snapshot(tmp)
    result = _invoke(["validate", path])
    assert result.exit_code in (0, 2), result.output
    assert snapshot(tmp) == before


@QUICK
@given(data=tune_file, inject=st.none() | st.sampled_from(INJECT), at=st.floats(0, 1))
def test_hostile_tune_files_are_ok_or_bad_input(tmp_path_factory, data, inject, at):
    _check_tune_file(tmp_path_factory.mktemp("tune"), data, inject, at)


@pytest.mark.slow
@HEAVY
@given(data=tune_file, inject=st.none() | st.sampled_from(INJECT), at=st.floats(0, 1))
def test_hostile_tune_files_are_ok_or_bad_input_many(tmp_path_factory, data, inject, at):
    _check_tune_file(tmp_path_factory.mktemp("tune"), data, inject, at)


# --- --set values -----------------------------------------------------------------------

SET_PATHS = [*PATHS, "input_delay", "sensors.cart3_pos.delay", "actuators.u1.delay",
             "initial_state", "references.cart3_pos", "disturbances", "plant.carts",
             "metrics.window", "simulation.t_final", "output.timeseries_stride",
             "monte_carlo.realisations", "plant.actuated_carts"]
set_value = st.one_of(
    hostile_number.map(lambda v: json.dumps(v) if not isinstance(v, str) else v),
    st.text(max_size=30),
    st.sampled_from(["{type: constant, value: 1e305}", "[true, 4]", "{a: [1, {b: .nan}]}",
                     "[1e-310, 1e300]", "{cart3_pos: 1e300}", "&a [*a, *a]", "2e7", "''",
                     "{type: sine, amplitude: 1e155}", "[{name: n, target: sensor, channel: "
                     "cart3_pos, type: white_noise, intensity: 1e308, sample_time: 0.01}]"]))


@QUICK
@given(path=st.sampled_from(SET_PATHS), value=set_value)
def test_hostile_set_values_are_ok_or_bad_input(tmp_path_factory, path, value):
    tmp = tmp_path_factory.mktemp("set")
    (tmp / "s.yaml").write_text(BASE)
    result = _invoke(["validate", tmp / "s.yaml", "-s", f"{path}={value}"])
    assert result.exit_code in (0, 2), result.output
    if result.exit_code == 2 and "--set" in result.output:
        assert f"--set {path}=" in result.output  # the --set it came from is named


# --- runs: no NaN reported as a finished result -------------------------------------------

def _metrics_contract(run: Path) -> None:
    import csv

    rows = list(csv.DictReader((run / "metrics.csv").open()))
    diverged = {r["controller"] for r in rows if r["metric"] == "diverged" and r["value"] == "1"}
    for r in rows:
        if r["controller"] in diverged:
            continue
        value = float(r["value"])
        assert not math.isnan(value), r
        assert math.isfinite(value) or r["metric"].startswith("reaching_time"), r


loop_value = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                       st.sampled_from([1e12, -1e12, 1.0000001e12, 5e-324, 1e-310, 1e155]))
RUN_SETTINGS = ["references.cart3_pos.amplitude={v}", "references.cart3_pos.offset={v}",
                "references.cart3_pos={{type: constant, value: {v}}}",
                "initial_state={{cart3_pos: {v}}}",
                "disturbances=[{{name: d, target: input, channel: u1, type: constant, "
                "value: {v}}}]",
                "controllers=[{{law: squaring, reaching: {{function: sat, eta: {v}, "
                "boundary_layer: 0.01}}}}]"]


def _check_run(tmp: Path, template: str, value: float) -> None:
    (tmp / "s.yaml").write_text(BASE)
    out = tmp / "out"
    result = _invoke(["run", tmp / "s.yaml", "--out", out, "-s", template.format(v=repr(value))])
    assert result.exit_code in (0, 1, 2), result.output
    assert "RuntimeWarning" not in result.output
    if result.exit_code == 2:
        assert not out.exists()
    else:
        _metrics_contract(out / "s")
        for line in result.output.splitlines():  # the console never says ok next to nan
            assert not (line.rstrip().endswith(" ok") and " nan " in f" {line} "), line


@QUICK
@given(template=st.sampled_from(RUN_SETTINGS), value=loop_value)
def test_a_run_never_reports_nan_as_a_finished_result(tmp_path_factory, template, value):
    _check_run(tmp_path_factory.mktemp("run"), template, value)


@pytest.mark.slow
@HEAVY
@given(template=st.sampled_from(RUN_SETTINGS), value=loop_value)
def test_a_run_never_reports_nan_as_a_finished_result_many(tmp_path_factory, template, value):
    _check_run(tmp_path_factory.mktemp("run"), template, value)


# --- trim arguments -----------------------------------------------------------------------

def _near(bound: float) -> st.SearchStrategy[float]:
    return st.sampled_from([bound, math.nextafter(bound, math.inf),
                            math.nextafter(bound, -math.inf), bound * (1 + 1e-7),
                            bound * (1 - 1e-7)])


trim_float = st.one_of(st.floats(), _near(0.0), _near(50000.0), _near(90.0), _near(-90.0),
                       _near(0.2), _near(0.5), st.sampled_from([5e-324, 1e300, -1e300]))


@QUICK
@given(vt=st.one_of(st.floats(100, 900), trim_float), altitude=trim_float,
       gamma=st.one_of(st.floats(-10, 10), trim_float),
       xcg=st.one_of(st.floats(0.2, 0.5), trim_float))
def test_hostile_trim_arguments_are_a_trim_or_bad_input(vt, altitude, gamma, xcg):
    result = _invoke(["trim", "--vt", repr(vt), "--altitude", repr(altitude),
                      "--gamma", repr(gamma), "--xcg", repr(xcg)])
    assert result.exit_code in (0, 2), result.output
    for bound in ("50000 ft is outside", "xcg = 0.5 is outside", "xcg = 0.2 is outside",
                  "got 90 deg", "got -90 deg"):
        # a value is never rounded onto the bound it violates
        assert bound not in result.output or (
            "50000 ft" in bound and altitude == 50000.0), result.output
