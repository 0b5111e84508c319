"""Help where a user goes wrong: physics warnings, schema descriptions, suggestions,
plant files, fields of another type, and the README's statements about the laws."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are
from typer.testing import CliRunner

import smcsq
from smcsq.cli.commands import app
from smcsq.files.config import schema
from smcsq.files.config.sweep import SweepModel
from smcsq.simulation import checks
from smcsq.simulation import runner as simulation
from smcsq.simulation.metrics import METRIC_INFO, METRIC_NAMES

from .conftest import CONFIGS, assert_rejected, scenario, shortened

runner = CliRunner()

DOUBLE_INTEGRATOR = """\
plant: {model: matrix, A: [[0, 1], [0, 0]], B: [[0], [1]]}
controllers: [squaring]
design: {Q: [100, 1], R: 1, gamma: 1}
references: {x1: {type: sine}, x2: {type: cosine}}
simulation: {t_final: 2, dt: 0.01}
"""


def load_text(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return smcsq.load(path)


def test_reference_feasibility(tmp_path):
    # x1 = sin t, x2 = cos t is a trajectory of the double integrator (x1' = x2): the
    # needed input u = x2' = -sin t exists. Without the velocity reference it is not:
    # x1' = cos t cannot equal x2_d = 0, and B cannot act in the x1 equation.
    ok = load_text(tmp_path, DOUBLE_INTEGRATOR)
    assert not [w for w in ok.warnings if "not a trajectory" in w]
    assert np.abs(checks.reference_residual(ok.spec)).max() < 1e-12
    bad = load_text(tmp_path, DOUBLE_INTEGRATOR.replace(", x2: {type: cosine}", ""))
    [w] = [w for w in bad.warnings if "not a trajectory" in w]
    assert "in the equations of x1," in w and "by up to 1" in w
    res = checks.reference_residual(bad.spec)
    t = np.linspace(0, 2, res.shape[0])
    np.testing.assert_allclose(res[:, 0], np.cos(t), atol=1e-12)  # (I - BB+) row of x1
    np.testing.assert_allclose(res[:, 1], 0.0, atol=1e-12)


def test_thesis_cart_references_cannot_be_followed_by_the_inner_carts():
    # All four carts moving as sin t leave the springs relaxed: carts 2 and 3 would need
    # an acceleration -sin t that only carts 1 and 4 have forces for.
    spec = scenario("msd_track_cart3")
    res = np.abs(checks.reference_residual(spec)).max(axis=0)
    names = spec.plant.state_names
    assert [names[i] for i in np.flatnonzero(res > 1e-9)] == ["cart2_vel", "cart3_vel"]
    np.testing.assert_allclose(res[[5, 6]], 1.0, atol=1e-5)


def test_gain_warning_threshold_against_an_independent_lqr():
    spec = scenario("aircraft_flight_path")
    prepared = simulation.prepare(spec)
    [w] = [w for w in prepared.warnings if "closed loop has a pole" in w]
    plant, design = spec.plant, spec.design
    X = solve_continuous_are(plant.A, plant.B, design.Q, design.R)
    K = np.linalg.solve(design.R, plant.B.T @ X)
    fastest = np.abs(np.linalg.eigvals(plant.A - plant.B @ K)).max()
    assert fastest > checks.BANDWIDTH_LIMIT
    assert w.startswith("squaring: ") and f"|s| = {fastest:.3g} rad/s" in w
    msd = simulation.prepare(scenario("msd_track_cart3"))
    assert not [w for w in msd.warnings if "closed loop has a pole" in w]


def test_input_peak_warning_is_printed_and_kept(tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(CONFIGS / "aircraft_flight_path_limited.yaml"),
                                 "--out", str(out), "--no-plots", "--set",
                                 "simulation.t_final=2"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "aircraft_flight_path_limited" / "manifest.json").read_text())
    peaks = [w for w in manifest["warnings"] if "peaks at" in w]
    assert peaks and all(" ".join(w.split()[:3]) in " ".join(result.output.split())
                         for w in peaks)
    import pandas as pd

    ts = pd.read_csv(out / "aircraft_flight_path_limited" / "timeseries.csv")
    block = ts[ts.controller == "squaring"]
    peak = block["elevator_cmd [rad]"].abs().max()  # every 10th sample: a lower bound
    [w] = [w for w in peaks if w.startswith("squaring: the command of elevator")]
    stated = float(w.split("peaks at ")[1].split()[0])
    assert stated >= peak * (1 - 1e-3) and stated > 10 * 0.4363


def test_every_schema_field_has_a_description():
    for model in (None, SweepModel):
        doc = json.loads(schema() if model is None else schema(model))
        missing = []
        for owner, body in [("<root>", doc), *doc.get("$defs", {}).items()]:
            for key, prop in body.get("properties", {}).items():
                if not prop.get("description"):
                    missing.append(f"{owner}.{key}")
        assert not missing, missing


@pytest.mark.parametrize("old, new, field, text", [
    ("B: [[0], [1]]}", "B: [[0], [1]], states: [p, v]}", "plant.states",
     "did you mean 'state_names'?"),
    ("x2: {type: cosine}", "x2: {type: step, t: 1}", "references.x2.t",
     "did you mean 'time'?"),
    ("t_final: 2", "tf: 2", "simulation.tf", "did you mean 't_final'?"),
    ("x2: {type: cosine}", "x2: {type: cosine, freq: 2}", "references.x2.freq",
     "did you mean 'frequency'?"),
])
def test_suggestions_for_common_mistakes(tmp_path, old, new, field, text):
    assert old in DOUBLE_INTEGRATOR
    assert_rejected(tmp_path, DOUBLE_INTEGRATOR.replace(old, new), field, text)


def test_plant_file_arrays(tmp_path):
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    text = DOUBLE_INTEGRATOR.replace("{model: matrix, A: [[0, 1], [0, 0]], B: [[0], [1]]}",
                                     "{model: file, path: plant.npz}")
    np.savez(tmp_path / "plant.npz", A=A, B=B, D=np.zeros((1, 1)),
             state_names=np.array(["pos", "vel"]))
    ok = smcsq.load({**__import__("yaml").safe_load(text.replace("x1", "pos")
                                                    .replace("x2", "vel"))},
                    base_dir=tmp_path)
    assert ok.plant.state_names == ("pos", "vel")
    np.savez(tmp_path / "plant.npz", A=A, B=B, state_name=np.array(["pos", "vel"]),
             K=np.ones((1, 2)))
    assert_rejected(tmp_path, text, "plant.path", "array(s) smcsq does not read: 'K', "
                    "'state_name' (did you mean 'state_names'?); it reads A, B, C, D, "
                    "state_names, input_names, state_units, input_units")
    np.savez(tmp_path / "plant.npz", A=A, B=B, D=np.ones((1, 1)))
    assert_rejected(tmp_path, text, "plant.path", "D must be zero")


def test_fields_of_another_type_are_rejected_and_left_out_of_the_manifest(tmp_path):
    base = DOUBLE_INTEGRATOR + ("disturbances:\n  - {name: d, target: input, channel: u1, "
                                "type: sine, amplitude: 0.1}\n")
    assert_rejected(tmp_path, base.replace("amplitude: 0.1", "amplitude: 0.1, value: 3"),
                    "disturbances[0]", "value does not apply to a sine disturbance; it "
                    "reads amplitude, frequency, phase, offset")
    assert_rejected(tmp_path, base.replace("type: sine, amplitude: 0.1",
                                           "type: step, amplitude: 0.1, phase: 1"),
                    "disturbances[0]", "amplitude, phase do not apply to a step")
    reach = DOUBLE_INTEGRATOR.replace("controllers: [squaring]", "controllers: [{law: "
                                      "squaring, reaching: {function: sign, eta: 1, "
                                      "boundary_layer: 0.1}}]")
    assert_rejected(tmp_path, reach, "controllers[0].reaching", "boundary_layer does not "
                    "apply to the sign reaching law")
    sc = load_text(tmp_path, base)
    [d] = sc.resolved()["disturbances"]
    assert set(d) == {"name", "target", "channel", "type", "amplitude", "frequency", "phase",
                      "offset"}
    sign = load_text(tmp_path, DOUBLE_INTEGRATOR.replace(
        "controllers: [squaring]", "controllers: [{law: squaring, reaching: {function: "
        "sign, eta: 1}}]"))
    assert "boundary_layer" not in sign.resolved()["controllers"][0]["reaching"]


def test_metric_info_describes_what_is_written():
    assert tuple(METRIC_INFO) == METRIC_NAMES
    res = smcsq.simulate(CONFIGS / "msd_track_cart1.yaml")
    m = res.metrics
    plant = res.scenario.plant
    for metric, info in METRIC_INFO.items():
        rows = m[m.metric == metric]
        if metric == "divergence_time":
            rows = rows[rows.controller == "squaring_exact"]
        variables = set(rows.variable)
        if metric == "estimation_error_rms":  # controllers with an estimator only
            assert not variables  # (its rows per state: tests/test_estimation.py)
            continue
        # A total row only where METRIC_INFO says how it is formed (and for the
        # cart plant, whose inputs share a unit, the effort totals are all there).
        assert "total" not in variables or info.total is not None, metric
        if metric in ("control_effort", "applied_control_effort", "chattering", "diverged",
                      "simulated_time", "divergence_time", "tracking_accuracy"):
            assert "total" in variables, metric
        expected = {"state": set(plant.state_names), "input": set(plant.input_names),
                    "sliding": {"s1", "s2"}, "run": set()}[info.per]
        assert variables - {"total"} <= expected | {f"s{k}" for k in range(1, 9)}, metric
        assert bool(variables - {"total"}) == (info.per != "run"), metric


def test_exact_law_keeps_s_at_its_initial_value():
    """README: squaring_exact keeps s at s(0) = T xt(0); it does not drive it to zero."""
    spec = shortened(scenario("msd_track_cart3"), 3.0)
    prepared, trajectories = simulation.run(spec)
    tr = trajectories["squaring_exact"]
    T = prepared.designs["squaring_exact"].T
    s0 = T @ (spec.x0 - tr.x_ref[0])  # the error integral starts at 0
    assert np.abs(s0).max() > 0.1
    np.testing.assert_allclose(tr.s, np.broadcast_to(s0, tr.s.shape), rtol=1e-7,
                               atol=1e-9 * np.abs(s0).max())


def test_warnings_of_the_canonical_configs_are_as_the_readme_says():
    """Every aircraft design with the thesis's Q weight 1e9 has a pole above 1e3 rad/s
    (1.7e3 to 3e6), no cart design one above 100 rad/s, and every thesis cart config
    has references the inner carts cannot follow."""
    from smcsq.files.config import load_scenario
    from tools.golden import canonical_configs

    fastest = {}
    weighted = []
    for path in canonical_configs():  # configs/ and configs/realistic/
        spec = load_scenario(path).spec
        prepared = simulation.prepare(spec)
        gains = [w for w in prepared.warnings if "closed loop has a pole" in w]
        for c in spec.controllers:
            name, d = c.name, prepared.designs[c.name]
            pole = float(np.abs(d.closed_loop_eigenvalues).max())
            fastest[(path.stem, name)] = pole
            if (path.stem.startswith("aircraft_") and d.law != "pseudo_inverse"
                    and spec.controller_design(c).Q.max() == 1e9):
                if spec.nonlinear is None:
                    weighted.append(pole)
                elif "throttle_only" in path.stem:  # the F-16's own B (README)
                    assert 700 < pole < 720, (path.stem, pole)
            # No canonical design sits on the threshold: the warning is the same on
            # every machine.
            assert abs(pole / checks.BANDWIDTH_LIMIT - 1.0) > 1e-3, (path.stem, name, pole)
            # the controllers a warning names: "a, b: the closed loop has a pole ..."
            assert any(name in w.split(":")[0].split(", ")
                       for w in gains) == (pole > checks.BANDWIDTH_LIMIT), (path.stem, name)
        if path.stem.startswith("msd_"):
            assert any("not a trajectory" in w for w in prepared.warnings), path.stem
    assert weighted and min(weighted) > 1.7e3 and max(weighted) < 3e6
    assert max(v for (cfg, _), v in fastest.items() if cfg.startswith("msd_")) <= 100.5


# --- thresholds: a margin of 1e-6 either side, and the threshold itself (within a few
# ulps, as another machine rounds it) on the side of "not above" (smcsq.base.thresholds) -----

ON_EITHER_SIDE = [(1 + 1e-6, True), (1 - 1e-6, False), (1.0, False), (1 + 4e-16, False),
                  (1 - 4e-16, False)]


@pytest.mark.parametrize("factor, warns", ON_EITHER_SIDE)
def test_gain_warning_threshold(factor, warns):
    from types import SimpleNamespace

    pole = checks.BANDWIDTH_LIMIT * factor
    design = SimpleNamespace(closed_loop_eigenvalues=np.array([-1.0, -pole]),
                             Kx=np.ones((1, 2)))
    got = checks.gain_warnings(scenario("msd_track_cart3"), {"c": design})
    assert bool(got) == warns


@pytest.mark.parametrize("factor, warns", ON_EITHER_SIDE)
def test_input_peak_warning_threshold(factor, warns):
    from types import SimpleNamespace

    spec = scenario("aircraft_flight_path_limited")  # elevator limits +-0.4363 rad
    assert (spec.actuators[0].lower, spec.actuators[0].upper) == (-0.4363, 0.4363)
    peak = checks.PEAK_FACTOR * 0.4363 * factor
    tr = SimpleNamespace(u_cmd=np.array([[0.0, 0.0], [-peak, 0.1]]))
    assert bool(checks.input_warnings(spec, {"c": tr})) == warns


@pytest.mark.parametrize("factor, warns", [(1 + 1e-4, True), (1 - 1e-4, False), (1.0, False),
                                           (1 + 1e-7, False)])
def test_condition_number_warning_threshold(tmp_path, factor, warns):
    # The pseudo-inverse law inverts B; cond(B) = 1 / b exactly. The computed condition
    # number near 1e8 carries rounding of ~eps 1e8 = 2e-8, so the margin here is 1e-4.
    b = 1e-8 / factor
    text = (f"plant: {{model: matrix, A: [[-2, 0, 0], [0, -2, 0], [0, 0, -2]], "
            f"B: [[1, 0], [0, {b!r}], [0, 0]]}}\n"
            "controllers: [pseudo_inverse]\ndesign: {Q: [1, 1, 1], R: [1, 1], gamma: 1}\n"
            "simulation: {t_final: 1, dt: 0.01}\n")
    spec = load_text(tmp_path, text).spec
    designs, warnings = simulation.design_controllers(spec)
    assert designs["pseudo_inverse"].condition_number == pytest.approx(1e8 * factor,
                                                                       rel=1e-12)
    assert any("condition number" in w for w in warnings) == warns


def test_reference_residual_on_the_output_grid_up_to_2000_instants(tmp_path):
    # t_final 2, dt 0.01: the 201 output instants; t_final 40: 2000 of the 4001.
    bad = load_text(tmp_path, DOUBLE_INTEGRATOR.replace(", x2: {type: cosine}", ""))
    res = checks.reference_residual(bad.spec)
    assert res.shape == (201, 2)
    # Independently: (I - B B^+) (xdot_d - A x_d) with x1_d = sin t, x2_d = 0.
    t = np.linspace(0.0, 2.0, 201)
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    need = np.stack([np.cos(t), np.zeros_like(t)], axis=1) - np.stack(
        [np.sin(t), np.zeros_like(t)], axis=1) @ A.T
    expected = need @ (np.eye(2) - B @ np.linalg.pinv(B)).T
    np.testing.assert_allclose(res, expected, atol=1e-12)
    long = load_text(tmp_path, DOUBLE_INTEGRATOR.replace("t_final: 2", "t_final: 40"))
    assert checks.reference_residual(long.spec).shape == (2000, 2)


def test_reference_warnings_remembered_in_a_sweep_are_those_of_each_point(tmp_path):
    # Inside sharing.shared (a sweep's memo) every point gets the warnings of its own
    # plant, references and horizon, whichever point was checked first. x1_d = x2_d =
    # sin t: the x1 equation needs cos t - sin t, whose largest size on the grid depends
    # on A, the horizon and the step.
    from smcsq.base import sharing

    bad = (DOUBLE_INTEGRATOR.replace("x2: {type: cosine}", "x2: {type: sine}")
           .replace("t_final: 2, dt: 0.01", "t_final: 3, dt: 0.01"))
    variants = {
        "bad": bad,
        "fine": DOUBLE_INTEGRATOR,                                     # other references
        "actuated": bad.replace("B: [[0], [1]]", "B: [[1, 0], [0, 1]]").replace(
            "R: 1,", "R: [1, 1],"),                                     # other B
        "A": bad.replace("A: [[0, 1], [0, 0]]", "A: [[0, 2], [0, 0]]"),
        "names": bad.replace("B: [[0], [1]]}", "B: [[0], [1]], state_names: [p, v]}").replace(
            "{x1: {type: sine}, x2: {type: sine}}", "{p: {type: sine}, v: {type: sine}}"),
        # Another horizon with as many output steps (300) as "bad".
        "horizon": bad.replace("t_final: 3, dt: 0.01", "t_final: 1.5, dt: 0.005"),
        "steps": bad.replace("dt: 0.01", "dt: 0.5"),
    }
    specs = {k: load_text(tmp_path, v, f"{k}.yaml").spec for k, v in variants.items()}
    alone = {k: checks.reference_warnings(s) for k, s in specs.items()}
    assert alone["fine"] == alone["actuated"] == []
    others = [tuple(w) for k, w in alone.items() if k != "bad"]
    assert tuple(alone["bad"]) not in others
    assert len({w for w in others if w}) == 4  # A, names, horizon, steps: each its own
    with sharing.shared(sharing.Memo()):
        for k, s in specs.items():
            assert checks.reference_warnings(s) == alone[k], k
            assert checks.reference_warnings(s) == alone[k], k  # remembered: the same


def _peaks(units, bounds, commands):
    from types import SimpleNamespace

    plant = SimpleNamespace(input_units=units, input_names=[f"u{j + 1}" for j in range(len(units))])
    acts = [SimpleNamespace(limited=np.isfinite(lo) or np.isfinite(hi), lower=lo, upper=hi)
            for lo, hi in bounds]
    spec = SimpleNamespace(plant=plant, actuators=acts)
    return checks.input_warnings(spec, {k: SimpleNamespace(u_cmd=np.asarray(v, dtype=float))
                                        for k, v in commands.items()})


def test_input_peak_warnings_per_input_with_units_and_ratio():
    inf = np.inf
    # u1 without limits and u2 with limits [0, 0] are skipped, not the end of the check;
    # u3's command peaks at 30 (|-30|), 12 times its limit 2.5; u4 in N at 40, 16 times.
    bounds = [(-inf, inf), (0.0, 0.0), (-2.5, 1.0), (-2.5, 2.5)]
    u = [[1e6, 1e6, -30.0, 0.0], [0.0, 0.0, 1.0, 40.0]]
    expected = ["c: the command of u3 peaks at 30, 12 times its limit 2.5: the limits, not "
                "the law, shape this run",
                "c: the command of u4 peaks at 40 N, 16 times its limit 2.5: the limits, not "
                "the law, shape this run"]
    assert _peaks(["", "1", "1", "N"], bounds, {"c": u}) == expected
    # An empty trajectory (nothing commanded) is skipped, the next controller checked;
    # a one-sample trajectory is one.
    assert _peaks(["", "1", "1", "N"], bounds, {"e": np.zeros((0, 4)), "c": u}) == expected
    assert _peaks(["", "1", "1", "N"], bounds, {"c": u[:1]}) == expected[:1]
    # One input without a unit, one sample: its peak, no unit.
    assert _peaks([""], [(-1.0, 1.0)], {"c": [[-20.0]]}) == [
        "c: the command of u1 peaks at 20, 20 times its limit 1: the limits, not the law, "
        "shape this run"]
    # No limited input at all: nothing is read.
    assert _peaks(["m"], [(-inf, inf)], {"c": [[1e9]]}) == []


def test_reference_warnings_are_computed_once_per_plant_references_and_horizon(
        tmp_path, monkeypatch):
    from smcsq.base import sharing

    bad = load_text(tmp_path, DOUBLE_INTEGRATOR.replace(", x2: {type: cosine}", "")).spec
    other = load_text(tmp_path, DOUBLE_INTEGRATOR, "o.yaml").spec
    calls = []
    compute = checks._reference_warnings
    monkeypatch.setattr(checks, "_reference_warnings",
                        lambda spec: calls.append(spec) or compute(spec))
    with sharing.shared(sharing.Memo()):
        first = checks.reference_warnings(bad)
        assert checks.reference_warnings(bad) == first and len(first) == 1
        assert checks.reference_warnings(other) == []
        assert checks.reference_warnings(other) == []
    assert len(calls) == 2  # once per distinct point
    checks.reference_warnings(bad)
    assert len(calls) == 3  # outside a sweep: not remembered


def test_the_thesis_carts_warning_names_the_inner_carts_equations():
    (w,) = checks.reference_warnings(scenario("msd_track_cart3"))
    assert w == ("the references are not a trajectory this plant can follow: xdot_d - A x_d "
                 "leaves the range of B (in the equations of cart2_vel, cart3_vel, by up to 1), "
                 "so no input keeps every state on its reference and an error that does not "
                 "vanish is certain; the design's Q decides where it goes")


@pytest.mark.parametrize("a1, w, offset, a2, warns", [
    # x1_d = a1 sin(w t) + offset, x2_d = a2 cos(w t) on the double integrator: the x1
    # equation misses by |a1 w - a2| (at t = 0), against 1e-9 x max(1, |x_d|, |xdot_d|)
    # x max(1, |A|) (|A| = 1).
    (0.5, 1.0, 0.0, 0.5 - 0.8e-9, False),     # scale 1 (the references are smaller)
    (0.5, 1.0, 0.0, 0.5 - 1.5e-9, True),
    (1.0, 1.0, 100.0, 1.0 - 0.5e-7, False),   # scale 101: |x_d| (x1_d's offset)
    (1.0, 1.0, 100.0, 1.0 - 2e-7, True),
    (1.0, 10.0, 0.0, 10.0 - 0.5e-7, False),   # scale ~100: |xdot_d| (x2_d' = -a2 w sin)
    (1.0, 10.0, 0.0, 10.0 - 2e-7, True),
])
def test_reference_warning_threshold_scales_with_the_references(tmp_path, a1, w, offset, a2,
                                                                warns):
    text = DOUBLE_INTEGRATOR.replace(
        "{x1: {type: sine}, x2: {type: cosine}}",
        f"{{x1: {{type: sine, amplitude: {a1!r}, frequency: {w!r}, offset: {offset!r}}}, "
        f"x2: {{type: cosine, amplitude: {a2!r}, frequency: {w!r}}}}}")
    spec = load_text(tmp_path, text).spec
    worst = float(np.abs(checks.reference_residual(spec)).max())
    assert worst == pytest.approx(abs(a1 * w - a2), rel=1e-6)
    assert bool(checks.reference_warnings(spec)) == warns


def test_gain_warnings_name_the_controllers_sharing_a_design_and_say_what_holds():
    from types import SimpleNamespace

    fast = SimpleNamespace(closed_loop_eigenvalues=np.array([-1.0, -3000.0 + 4000.0j]),
                           Kx=np.array([[1.0, -2.5e4]]))
    slow = SimpleNamespace(closed_loop_eigenvalues=np.array([-1.0, -2.0]), Kx=np.ones((1, 2)))
    got = checks.gain_warnings(scenario("msd_track_cart3"), {"a": fast, "b": slow, "c": fast})
    assert got == [
        "a, c: the closed loop has a pole at |s| = 5e+03 rad/s (above 1000 rad/s; gains up to "
        "2.5e+04): no real actuator or sensor is that fast, so this result holds for an ideal, "
        "delay-free loop only (see the delay margin in smcsq design)"]


def test_reference_warning_rows_and_threshold_with_a_large_a(tmp_path):
    # x1_d = 2 sin t, x2_d = 1e-3 sin t on a chain of three integrators driven at x3: the
    # x1 equation misses by about 2, the x2 equation by 1e-3 -- below 1e-3 of the worst,
    # so not named.
    chain = """\
plant: {model: matrix, A: [[0, 1, 0], [0, 0, 1], [0, 0, 0]], B: [[0], [0], [1]]}
controllers: [squaring]
design: {Q: [100, 1, 1], R: 1, gamma: 1}
references: {x1: {type: sine, amplitude: 2.0}, x2: {type: sine, amplitude: 0.001}}
simulation: {t_final: 2, dt: 0.01}
"""
    spec = load_text(tmp_path, chain).spec
    res = np.abs(checks.reference_residual(spec)).max(axis=0)
    assert 1e-3 * res[0] > res[1] > 0
    (w,) = checks.reference_warnings(spec)
    assert w == ("the references are not a trajectory this plant can follow: xdot_d - A x_d "
                 f"leaves the range of B (in the equations of x1, by up to {res[0]:.3g}), so no "
                 "input keeps every state on its reference and an error that does not vanish "
                 "is certain; the design's Q decides where it goes")
    # |A| scales the threshold: a22 = -50 makes 1e-9 x 101 x 50 = 5.05e-6 the slack.
    near = DOUBLE_INTEGRATOR.replace("A: [[0, 1], [0, 0]]", "A: [[0, 1], [0, -50]]").replace(
        "{x1: {type: sine}, x2: {type: cosine}}",
        "{x1: {type: sine, offset: 100.0}, x2: {type: cosine, amplitude: %r}}")
    assert not checks.reference_warnings(load_text(tmp_path, near % (1 - 2e-6)).spec)
    assert checks.reference_warnings(load_text(tmp_path, near % (1 - 1e-5)).spec)


# Three independent loops: x2' = -x1 - 0.5 x2 + u1 (N), x4' = -x3 + u2 ("1"), x6' = u3
# (no unit); position limits on every input.
AUTHORITY = """\
plant:
  model: matrix
  A: [[0, 1, 0, 0, 0, 0], [-1, -0.5, 0, 0, 0, 0], [0, 0, 0, 1, 0, 0], [0, 0, -1, 0, 0, 0],
      [0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 0, 0]]
  B: [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0], [0, 0, 1]]
  input_units: [N, "1", ""]
controllers: [pseudo_inverse]
design: {Q: [1, 1, 1, 1, 1, 1], R: [1, 1, 1], gamma: 1}
references:
  x1: {type: constant, value: 0.9}
  x2: {type: sine}
  x3: {type: constant, value: -0.8}
  x6: {type: sine}
actuators: {u1: {limits: [-1, 1.95]}, u2: {limits: [-1, 2]}, u3: {limits: [-0.5, 0.8]}}
simulation: {t_final: 2, dt: 0.01}
"""


def _authority(tmp_path, overrides=None, designs=None):
    path = tmp_path / "authority.yaml"
    path.write_text(AUTHORITY)
    spec = smcsq.load(path, overrides).spec
    if designs is None:
        designs = simulation.design_controllers(spec)[0]
    return spec, checks.authority_warnings(spec, designs)


def _authority_text(name, state, u, lo, hi, unit, law="pseudo_inverse"):
    return (f"{law}: references.{state}: at zero tracking error this law commands {name} "
            f"from {lo:.3g} to {hi:.3g}{unit}, beyond its limits [{u[0]:g}, {u[1]:g}]: the "
            "references ask more than the surface's authority (this one most), so they "
            "cannot be tracked")


def test_authority_warnings_are_the_least_squares_inputs_beyond_the_limits(tmp_path):
    # For the pseudo-inverse law the command at zero tracking error is the least-squares
    # input pinv(B) (xdot_d - A x_d) (module docstring): here u1 = x2' + x1 + 0.5 x2 =
    # 0.9 + 0.5 sin t + cos t, u2 = x4' + x3 = -0.8 (x4_d = 0) and u3 = x6' = cos t, on
    # the check's grid (t_final / dt + 1 = 201 instants of [0, 2]):
    t = np.linspace(0.0, 2.0, 201)
    u1, u3 = 0.9 + 0.5 * np.sin(t) + np.cos(t), np.cos(t)
    spec, got = _authority(tmp_path)
    B, A = spec.plant.B, spec.plant.A
    x_d = np.column_stack([0.9 + 0 * t, np.sin(t), -0.8 + 0 * t, 0 * t, 0 * t, np.sin(t)])
    xdot_d = np.column_stack([0 * t, np.cos(t), 0 * t, 0 * t, 0 * t, np.cos(t)])
    u = (xdot_d - x_d @ A.T) @ np.linalg.pinv(B).T
    np.testing.assert_allclose(u, np.column_stack([u1, -0.8 + 0 * t, u3]), atol=1e-12)
    # u1 leaves 1.95 only near t = atan(0.5) (not at t = 0: 1.9), where x2_d's share
    # |0.5 x2 + x2'| = 1.12 beats x1_d's 0.9; u2 = -0.8 stays inside [-1, 2]; u3 leaves
    # 0.8 at t = 0, all of it x6_d's derivative.
    assert u1[0] < 1.95 < u1.max()
    assert got == [_authority_text("u1", "x2", (-1, 1.95), u1.min(), u1.max(), " N"),
                   _authority_text("u3", "x6", (-0.5, 0.8), u3.min(), u3.max(), "")]


def test_authority_warnings_per_input_below_the_lower_limit_with_units(tmp_path):
    # x3_d = -1.3: u2 = -1.3, below its lower limit -1 only (far from the upper 2), the
    # share all x3_d's; its unit "1" is not shown. u1 inside [-10, 10] (and >= 0): no
    # warning, and the inputs after it are still checked.
    over = {"references.x3": {"type": "constant", "value": -1.3},
            "actuators.u1.limits": [-10, 10]}
    _, got = _authority(tmp_path, over)
    t = np.linspace(0.0, 2.0, 201)
    assert got == [_authority_text("u2", "x3", (-1, 2), -1.3, -1.3, ""),
                   _authority_text("u3", "x6", (-0.5, 0.8), np.cos(t).min(), 1.0, "")]


def test_authority_warnings_skip_a_controller_without_a_design(tmp_path):
    # Only the designs given are checked: the first controller has none here.
    over = {"controllers": ["lqr", "pseudo_inverse"]}
    path = tmp_path / "authority.yaml"
    path.write_text(AUTHORITY)
    spec = smcsq.load(path, over).spec
    designs = simulation.design_controllers(spec)[0]
    got = checks.authority_warnings(spec, {"pseudo_inverse": designs["pseudo_inverse"]})
    assert [w.split(":")[:2] for w in got] == [["pseudo_inverse", " references.x2"],
                                               ["pseudo_inverse", " references.x6"]]
    assert checks.authority_warnings(spec, {}) == []


@pytest.mark.parametrize("lo, hi, value, warns", [
    # A command within 1e-9 x max(1, |lower|, |upper|) beyond its limit is on it (module
    # docstring, "more than"): no warning; beyond that allowance one.
    (-1.0, 1.0, 1.0 + 0.5e-9, False),
    (-1.0, 1.0, 1.0 + 1.5e-9, True),
    (-0.5, 0.5, 0.5 + 0.7e-9, False),      # limits below 1: the allowance is 1e-9
    (-0.5, 0.5, 0.5 + 1.5e-9, True),
    (-100.0, 100.0, 100.0 + 1e-8, False),  # the allowance is 1e-7
    (-100.0, 100.0, 100.0 + 2e-7, True),
    (-100.0, 0.5, 0.5 + 1e-8, False),      # the larger limit sets it, the lower here
    (-0.5, 100.0, 100.0 + 1e-8, False),
    (-1.0, 0.0, 1e-9, False),              # exactly the allowance: on the limit
    (-1.0, 0.0, 2e-9, True),
])
def test_authority_warning_threshold(tmp_path, lo, hi, value, warns):
    # u1 = x1_d (constant; x2_d = 0), the only limited input.
    over = {"references": {"x1": {"type": "constant", "value": value}},
            "actuators": {"u1": {"limits": [lo, hi]}}}
    _, got = _authority(tmp_path, over)
    assert len(got) == int(warns)


CHAIN = """\
plant: {model: matrix, A: [[0, 1, 0], [0, 0, 1], [0, 0, 0]], B: [[0], [0], [1]]}
controllers: [squaring]
design: {Q: [100, 1, 1], R: 1, gamma: 1}
references: {x2: {type: constant, value: %r}, x3: {type: constant, value: %r}}
simulation: {t_final: 2, dt: 0.01}
"""


def test_reference_warning_edges_are_exact(tmp_path):
    # Constant references on a chain of integrators driven at x3: the residual is
    # -A x_d off the range of B, [x2_d, x3_d, 0] up to sign, in exact arithmetic
    # (products with 0 and 1, B a unit column). A residual of exactly 1e-9 x scale
    # (scale 1: references and A no larger than 1) is on the threshold, no warning;
    # twice that warns.
    at = load_text(tmp_path, CHAIN % (1e-9, 0.0)).spec
    assert np.abs(checks.reference_residual(at)).max() == 1e-9
    assert checks.reference_warnings(at) == []
    assert checks.reference_warnings(load_text(tmp_path, CHAIN % (2e-9, 0.0)).spec)
    # A row whose residual is exactly 1e-3 of the worst is not named; more than that is.
    (w,) = checks.reference_warnings(load_text(tmp_path, CHAIN % (2.0, 0.002)).spec)
    assert "(in the equations of x1, by up to 2)" in w
    (w,) = checks.reference_warnings(load_text(tmp_path, CHAIN % (2.0, 0.0021)).spec)
    assert "(in the equations of x1, x2, by up to 2)" in w
