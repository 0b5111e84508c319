"""Hostile and extreme input, second round (issue 10): the surfaces added since the first
round -- the nonlinear F-16's trim request, delays and their internal step, metric
windows, uncertain plants, tune files and the result readers of compare, report and
diff. One test (or parametrised family) per class of problem found."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from smcsq.base.errors import InputError
from smcsq.base.spec import Distribution
from smcsq.cli.commands import app
from smcsq.f16 import atmosphere, engine, tables
from smcsq.f16.model import DEFAULT_PARAMETERS
from smcsq.f16.trim import trim
from smcsq.files.config.scenario import MAX_CONTROLLERS, MAX_WINDOWS, MAX_WORK, _draw_range

from .conftest import assert_rejected

BASE = ("plant: {model: mass_spring_damper}\ncontrollers: [squaring]\n"
        "design: {Q: {track: cart3_pos}, R: 10.0, gamma: 20.0}\n"
        "references: {cart3_pos: {type: sine, amplitude: 1.0, frequency: 1.0}}\n"
        "simulation: {t_final: 0.2, dt: 0.001}\noutput: {plots: false}\n")


def _invoke(args: list[str]):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert "Traceback" not in result.output
    assert not isinstance(result.exception, Exception) or isinstance(
        result.exception, SystemExit), repr(result.exception)
    return result


# --- 1. A trim request too slow to carry the weight ---------------------------------

def _v_min(h: float) -> float:
    """Independent check of the refusal's bound: lift at the tables' largest |CZ| (plus
    the elevator's 0.19) and full thrust at alpha 45 deg equal the weight."""
    p = DEFAULT_PARAMETERS
    rho = 2.0 * atmosphere.air_data_one(1.0, h)[1]
    lift_per_v2 = 0.5 * rho * p.wing_area * (float(np.max(np.abs(tables.CZ_ALPHA))) + 0.19)
    upward_thrust = float(np.max(engine.THRUST_MAXIMUM)) * math.sin(math.radians(45.0))
    return math.sqrt((p.mass * p.gravity - upward_thrust) / lift_per_v2)


@pytest.mark.parametrize("vt", [1e-300, 1e-150, 1.0])
def test_a_trim_too_slow_to_carry_the_weight_is_bad_input(vt):
    # V_t = 1e-300 was a ZeroDivisionError traceback.
    with pytest.raises(InputError, match="too slow to trim") as info:
        trim(vt, 0.0)
    assert info.value.problems[0].path == ("vt",)
    result = _invoke(["trim", "--vt", vt, "--altitude", 0])
    assert result.exit_code == 2 and "too slow to trim" in result.output


def test_the_too_slow_bound_is_the_weight_balance():
    v = _v_min(0.0)
    assert v == pytest.approx(8.64, abs=0.005)  # the README's "about 8.6 ft/s"
    with pytest.raises(InputError, match="too slow"):
        trim(0.99 * v, 0.0)
    with pytest.raises(InputError) as info:  # no trim there either, but not by the bound
        trim(1.01 * v, 0.0)
    assert "too slow" not in str(info.value) and "no trim found" in str(info.value)


def test_a_climb_at_a_vanishing_speed_is_bad_input_not_a_crash():
    # At gamma = 60 deg the thrust alone could carry cos(gamma) of the weight, so the
    # bound does not refuse it; the solver's overflow must not escape.
    with pytest.raises(InputError, match="no trim found"):
        trim(1e-300, 0.0, math.radians(60.0))


def test_a_nonlinear_plant_too_slow_to_trim_names_its_field(tmp_path):
    text = BASE.replace("{model: mass_spring_damper}", "{model: f16_nonlinear, V_t: 1.0e-300}"
                        ).replace("cart3_pos", "gamma_fp")
    assert_rejected(tmp_path, text, "plant.V_t", "too slow to trim", command="validate")


# --- 2. Work and memory estimated before anything runs -------------------------------

def test_a_delay_that_refines_the_internal_step_counts_as_work(tmp_path):
    # A delay of 1.001 ms makes the internal step dt/1000: 2e9 steps over 2000 s, which
    # no cap counted (the step cap applied to max_step only).
    text = BASE.replace("t_final: 0.2", "t_final: 2000.0") + "input_delay: 0.001001\n"
    assert_rejected(tmp_path, text, "simulation", "step equivalents", command="validate")


def test_the_work_estimate_grows_with_the_plant_and_the_controllers(tmp_path):
    # 200 carts with a limit and max_step 1e-4 over 1000 s: 1e7 steps of a 400-state loop
    # (2.2e8 step equivalents).
    text = (BASE.replace("{model: mass_spring_damper}",
                         "{model: mass_spring_damper, carts: 200, actuated_carts: [1, 200]}")
            .replace("{t_final: 0.2, dt: 0.001}", "{t_final: 1000.0, dt: 0.1, max_step: 1.0e-4}")
            + "actuators: {u1: {limits: [-1, 1]}}\n")
    assert_rejected(tmp_path, text, "simulation", f"above the limit of {MAX_WORK:g}",
                    command="validate")
    # The same horizon and step on 4 carts is within it (1.03e7).
    small = text.replace(", carts: 200, actuated_carts: [1, 200]", "")
    path = tmp_path / "small.yaml"
    path.write_text(small)
    assert _invoke(["validate", path]).exit_code == 0


def test_delay_rings_count_in_the_memory_estimate(tmp_path):
    # 200 rings of 1.99e6 samples: 3.2 GB, in a run whose samples need 30 MB.
    sensors = ", ".join(f"cart{i}_pos: {{delay: 199.0}}" for i in range(1, 201))
    text = (BASE.replace("{model: mass_spring_damper}",
                         "{model: mass_spring_damper, carts: 200, actuated_carts: [1, 200]}")
            .replace("{t_final: 0.2, dt: 0.001}", "{t_final: 200.0, dt: 0.1, max_step: 1.0e-4}")
            + f"sensors: {{{sensors}}}\n")
    assert_rejected(tmp_path, text, "simulation", "delay rings", command="validate")


def test_too_many_controllers_or_windows_are_refused_before_any_design(tmp_path):
    many = ", ".join(f"{{law: lqr, name: c{i}}}" for i in range(MAX_CONTROLLERS + 1))
    assert_rejected(tmp_path, BASE.replace("controllers: [squaring]", f"controllers: [{many}]"),
                    "controllers", f"limit of {MAX_CONTROLLERS}", command="validate")
    windows = ", ".join(f"w{i}: [0.0, 0.1]" for i in range(MAX_WINDOWS + 1))
    assert_rejected(tmp_path, BASE + f"metrics: {{windows: {{{windows}}}}}\n", "metrics",
                    f"limit of {MAX_WINDOWS}", command="validate")


# --- 3. A window without samples silently dropped every row --------------------------

@pytest.mark.parametrize("key, value", [
    ("window", "[0.1005, 0.1006]"),        # no sample at all
    ("windows", "{a: [0.1, 0.1005]}"),     # one sample
    ("metric_windows", "{chattering: [0.0501, 0.0509]}"),
])
def test_a_window_needs_two_output_samples(tmp_path, key, value):
    field = "metrics." + key + ("" if key == "window" else "." + value[1:].split(":")[0])
    assert_rejected(tmp_path, BASE + f"metrics: {{{key}: {value}}}\n", field,
                    "a window needs at least two")


def test_a_window_of_two_samples_has_every_row(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text(BASE + "metrics: {windows: {a: [0.1, 0.101]}}\n")
    assert _invoke(["run", path, "--out", tmp_path / "out"]).exit_code == 0
    text = (tmp_path / "out" / "w" / "metrics.csv").read_text()
    assert "cart3_pos,rms_error@a," in text and "total,control_effort@a," in text
    assert ",nan," not in text


# --- 4. Uncertain parameters whose draws leave what the numerics resolve ------------

def test_the_draw_ranges_are_the_documented_ones():
    assert _draw_range(Distribution("uniform", -1.0, 3.0)) == (-1.0, 3.0)
    assert _draw_range(Distribution("normal", 2.0, 0.5)) == (-2.0, 6.0)
    lo, hi = _draw_range(Distribution("lognormal", 2.0, 0.5))
    assert lo == pytest.approx(2.0 * math.exp(-4.0), rel=1e-14)
    assert hi == pytest.approx(2.0 * math.exp(4.0), rel=1e-14)
    assert _draw_range(Distribution("lognormal", 1.0, 1000.0)) == (0.0, math.inf)
    # Exactly where exp over- and underflows (log 1.7e308 = 709.78, exp(-745.13) = 5e-324),
    # as numpy's draw itself: not cut short at 709 and -745.
    lo, hi = _draw_range(Distribution("lognormal", 1.0, 709.5 / 8.0))
    assert hi == pytest.approx(math.exp(709.5), rel=1e-12) and math.isfinite(hi)
    assert lo == pytest.approx(math.exp(-709.5), rel=1e-12)
    lo, hi = _draw_range(Distribution("lognormal", 1.0, 745.1 / 8.0))
    assert hi == math.inf and lo == float(np.exp(-745.1)) > 0.0


def test_a_lognormal_mass_is_accepted_as_the_message_advises(tmp_path):
    # Every lognormal on a mass was refused ("... use a lognormal").
    path = tmp_path / "ln.yaml"
    path.write_text(BASE + "uncertainty: [{parameter: mass, lognormal: {median: 1.0, "
                    "sigma: 0.1}}]\nmonte_carlo: {realisations: 2}\n")
    assert _invoke(["validate", path]).exit_code == 0


@pytest.mark.parametrize("entry, field, message", [
    ("{parameter: mass, lognormal: {median: 1.0, sigma: 1000}}", "uncertainty[0].parameter",
     "narrow its sigma"),
    ("{parameter: mass, uniform: [1.0, 1.0e300]}", "uncertainty[0].parameter", "beyond 1e+12"),
    ("{parameter: mass, lognormal: {median: 1.0e-300, sigma: 1}}", "uncertainty[0].parameter",
     "the draws can give the chain masses down to"),
    ("{parameter: A, entry: [4, 0], uniform: [1.0e300, 1.0e301], apply: add}",
     "uncertainty[0].parameter", "A entries of magnitude 1e+301"),
    ("{parameter: A, entry: [4, 0], normal: {mean: 0, std: 1.0e308}, apply: add}",
     "uncertainty[0].parameter", "magnitude inf"),
    ("{parameter: B, entry: [4, 0], uniform: [-1.0e20, 1.0e20], apply: multiply}",
     "uncertainty[0].parameter", "B entries of magnitude 1e+20"),
    ("{parameter: effectiveness, input: u1, uniform: [1.0e300, 1.0e301]}",
     "uncertainty[0].parameter", "effectiveness 1e+301"),
])
def test_draws_beyond_the_plant_limits_are_refused(tmp_path, entry, field, message):
    # Each of these ran, and "diverged" (a spurious result) or gave a meaningless plant.
    assert_rejected(tmp_path, BASE + f"uncertainty: [{entry}]\nmonte_carlo: "
                    "{realisations: 2}\n", field, message)


def test_an_effectiveness_beyond_the_plant_limits_is_refused(tmp_path):
    # effectiveness 1e300 "diverged" an LQR loop, whose gain margin is infinite.
    assert_rejected(tmp_path, BASE + "actuators: {u1: {effectiveness: 1.0e300}}\n",
                    "actuators.u1.effectiveness", "beyond 1e+12")


# --- 5. Tune files whose validation alone costs minutes ------------------------------

def test_a_tune_choice_too_long_is_refused(tmp_path):
    (tmp_path / "base.yaml").write_text(BASE)
    values = ", ".join(str(i + 1) for i in range(1001))
    (tmp_path / "t.yaml").write_text(
        f"name: t\nbase: base.yaml\nspace:\n  design.gamma: {{choice: [{values}]}}\n"
        "objectives:\n  - minimize: {controller: squaring, variable: cart3_pos, "
        "metric: rms_error}\ntrials: 2\n")
    result = _invoke(["validate", tmp_path / "t.yaml"])
    assert result.exit_code == 2 and "space.design.gamma.choice" in result.output
    assert "at most 1000" in result.output


def test_a_tune_space_too_large_is_refused(tmp_path):
    (tmp_path / "base.yaml").write_text(BASE)
    space = "".join(f"  design.x{i}: {{uniform: [0, 1]}}\n" for i in range(101))
    (tmp_path / "t.yaml").write_text(
        f"name: t\nbase: base.yaml\nspace:\n{space}objectives:\n  - minimize: {{controller: "
        "squaring, variable: cart3_pos, metric: rms_error}\ntrials: 2\n")
    result = _invoke(["validate", tmp_path / "t.yaml"])
    assert result.exit_code == 2 and "field 'space'" in result.output
    assert "at most 100" in result.output


# --- 6. Result files another program left in any state -------------------------------

def test_a_result_file_above_the_size_limit_is_refused(tmp_path, monkeypatch):
    from smcsq.files import readers

    path = tmp_path / "metrics.csv"
    path.write_text("controller,variable,metric,value\n" + "a,b,c,1\n" * 100)
    assert readers.MAX_RESULT_BYTES == 256 * 2 ** 20  # the README's limit
    assert len(list(readers.csv_rows(path))) == 101
    monkeypatch.setattr(readers, "MAX_RESULT_BYTES", 100)
    with pytest.raises(InputError, match="above the 100 bytes limit"):
        list(readers.csv_rows(path))

def _run_folder(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(BASE)
    assert _invoke(["run", path, "--out", tmp_path / "res"]).exit_code == 0
    return tmp_path / "res" / "s"


@pytest.mark.parametrize("name, content, message", [
    ("metrics.csv", b"\xff\xfe\x00garbage", "not UTF-8"),
    ("metrics.csv", b"scenario,controller,variable,metric,value,unit\n"
     + b"a" * 200_000 + b",b,c,d,1,m\n", "field larger than field limit"),
    ("metrics.csv", None, "line 2 has 2 fields"),  # ragged: a row cut short
    ("manifest.json", b"[1, 2, 3]", "holds a list, not an object"),
    ("manifest.json", b'{"a": ' * 100_000 + b"1" + b"}" * 100_000, "nests too deeply"),
    ("manifest.json", b"\xff\xfe", "not UTF-8"),
])
def test_malformed_result_files_are_bad_input_everywhere(tmp_path, name, content, message):
    run = _run_folder(tmp_path)
    if content is None:
        lines = (run / name).read_text().splitlines()
        content = ("\n".join([lines[0], "s,squaring", *lines[1:]]) + "\n").encode()
    (run / name).write_bytes(content)
    # diff reads manifests as objects too (smcsq writes no other JSON)
    commands = [["compare", run], ["report", tmp_path / "res"],
                ["diff", tmp_path / "res", tmp_path / "res"]]
    for args in commands:
        result = _invoke(args)
        assert result.exit_code == 2, (args, result.output)
        assert str(run / name) in result.output.replace("\n", "") or name in result.output
        assert message in result.output, (args, result.output)
    assert not (tmp_path / "res" / "index.html").exists()


def test_compare_refuses_a_value_that_is_not_a_number(tmp_path):
    run = _run_folder(tmp_path)
    lines = (run / "metrics.csv").read_text().splitlines()
    cells = lines[1].split(",")
    cells[4] = "abc"  # the value column
    (run / "metrics.csv").write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n")
    result = _invoke(["compare", run])
    assert result.exit_code == 2 and "not a number" in result.output


def test_compare_reads_no_point_outside_a_sweep(tmp_path):
    sweep = tmp_path / "sw"
    (sweep / "points").mkdir(parents=True)
    (sweep / "sweep.json").write_text(json.dumps({"points": [{"name": "../../elsewhere"}]}))
    result = _invoke(["compare", sweep])
    assert result.exit_code == 2 and "not a folder name" in result.output


def test_report_never_replaces_a_page_it_did_not_write(tmp_path):
    run = _run_folder(tmp_path)
    root = tmp_path / "res"
    # A run named index.html (a valid scenario name) was an IsADirectoryError.
    (root / "index.html").mkdir()
    (root / "index.html" / "metrics.csv").write_bytes((run / "metrics.csv").read_bytes())
    result = _invoke(["report", root])
    assert result.exit_code == 2 and "not a page smcsq report wrote" in result.output
    assert (root / "index.html" / "metrics.csv").is_file()
    # Nor a person's page; but its own page it replaces.
    other = tmp_path / "other"
    other.mkdir()
    (other / "index.html").write_text("<html>mine</html>")
    assert _invoke(["report", other]).exit_code == 2
    assert (other / "index.html").read_text() == "<html>mine</html>"
    (other / "index.html").unlink()
    assert _invoke(["report", other]).exit_code == 0
    assert _invoke(["report", other]).exit_code == 0


# --- 7. A Monte Carlo whose rows would not fit in memory ------------------------------

def test_a_monte_carlo_too_large_for_memory_is_refused_before_it_runs(tmp_path):
    import smcsq
    from smcsq.studies.montecarlo import run_monte_carlo

    path = tmp_path / "mc.yaml"
    path.write_text(BASE.replace("t_final: 0.2", "t_final: 0.01")
                    + "uncertainty: [{parameter: mass, relative: 0.1}]\n")
    rows = len(run_monte_carlo(smcsq.load(path).spec, 3).rows) // 3  # the probe's count
    result = _invoke(["run", path, "--out", tmp_path / "out", "--monte-carlo", 1_000_000])
    assert result.exit_code == 2, result.output
    assert f"1,000,000 realisations of {rows} metric rows each" in result.output
    # the count is the option's, so the option is named (issue 31: it named the file's
    # field, which the file did not have)
    assert result.output.startswith("error: --monte-carlo 1000000: ")
    assert not list((tmp_path / "out").rglob("*"))  # the checked --out folder, empty
    # a count from the file names the file's field
    path.write_text(path.read_text() + "monte_carlo: {realisations: 1000000}\n")
    result = _invoke(["run", path, "--out", tmp_path / "out"])
    assert result.exit_code == 2, result.output
    assert "field 'monte_carlo.realisations'" in result.output and "mc.yaml" in result.output


def test_a_controller_name_longer_than_a_scenario_name_is_refused(tmp_path):
    from smcsq.files.config import load_scenario

    from .conftest import small_yaml

    text = small_yaml().replace("controllers: [pseudo_inverse, squaring, squaring_exact]",
                                "controllers: [{law: squaring, name: " + "c" * 121 + "}]")
    path = tmp_path / "long.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert "controllers" in str(caught.value) and "120" in str(caught.value)
    path.write_text(text.replace("c" * 121, "c" * 120))
    assert load_scenario(path).spec.controllers[0].name == "c" * 120


def test_a_yaml_boolean_is_not_an_index(tmp_path):
    # `entry: [true, 0]` was read as A[1, 0]: lax integers take booleans.
    from .conftest import assert_rejected

    text = """\
name: flagged
plant: {model: matrix, A: [[0.0, 1.0], [0.0, 0.0]], B: [[0.0], [1.0]]}
controllers: [lqr]
design: {Q: [1.0, 1.0], R: 1.0, gamma: 1.0}
uncertainty:
  - {parameter: A, entry: [true, 0], uniform: [0.0, 0.1]}
monte_carlo: {realisations: 2}
simulation: {t_final: 0.1, dt: 0.01}
"""
    assert_rejected(tmp_path, text, "uncertainty[0].entry", "")
    (tmp_path / "ok.yaml").write_text(text.replace("[true, 0]", "[1, 0]"))
    from smcsq.files.config import load_scenario

    assert load_scenario(tmp_path / "ok.yaml").spec.uncertainty
