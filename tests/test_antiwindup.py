"""Anti-windup of the error integral (smcsq.simulation.blocks.antiwindup): the rules
against an independent integration, windup and recovery, the default that changes
nothing, bad input, and the way through run, design, sweep and tune."""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from smcsq.base.spec import AntiWindup
from smcsq.cli.commands import app
from smcsq.files.config import load_scenario
from smcsq.simulation import runner as simulation

from .conftest import assert_rejected

runner = CliRunner()
GAMMA = 2.0
LIMIT = 0.5

# A double integrator with damping (n = 2, m = 1), a unit step on x1 and a position limit
# of 0.5 that the law's first command (11) overshoots 22 times: the error integral winds
# up for the three seconds the input sits on its limit.
SCENARIO = """\
name: aw
plant: {{model: matrix, A: [[0, 1], [0, -1]], B: [[0], [1]]}}
controllers:
  - {{law: squaring, reaching: {{function: sat, eta: 1.0, boundary_layer: 1.0}}, name: none}}
  - {{law: squaring, reaching: {{function: sat, eta: 1.0, boundary_layer: 1.0}}, name: cond,
     antiwindup: conditional}}
  - {{law: squaring, reaching: {{function: sat, eta: 1.0, boundary_layer: 1.0}}, name: back,
     antiwindup: {{rule: back_calculation, gain: {gain}}}}}
design: {{Q: [100, 1], R: 1, gamma: {gamma}}}
references:
  x1: {{type: step, time: {step}, value: 1.0}}
actuators:
  u1: {{limits: [-{limit}, {limit}]}}
simulation: {{t_final: {t_final}, dt: 0.005}}
"""


def scenario_text(gain=2.0, step=0.5, t_final=15.0):
    return SCENARIO.format(gain=gain, gamma=GAMMA, step=step, limit=LIMIT, t_final=t_final)


@pytest.fixture(scope="module")
def windup(tmp_path_factory):
    path = tmp_path_factory.mktemp("aw") / "aw.yaml"
    path.write_text(scenario_text())
    spec = load_scenario(path).spec
    return spec, *simulation.run(spec)


def integral(prepared, tr, name):
    """xi = (s - W e) / gamma, read off the recorded sliding variable."""
    d = prepared.designs[name]
    return (tr.s - (tr.x - tr.x_ref) @ np.asarray(d.W).T) / GAMMA


def test_conditional_integral_stops_while_saturated_and_runs_on_without(windup):
    _spec, prepared, trs = windup
    for name in ("none", "cond"):
        tr = trs[name]
        xi = integral(prepared, tr, name)[:, 0]
        saturated = np.abs(tr.u_cmd[:, 0]) > LIMIT * (1 + 1e-9)
        # the first saturated stretch: from the step to the first sample within limits
        start = np.argmax(saturated)
        stop = start + np.argmax(~saturated[start:])
        assert tr.t[stop] - tr.t[start] > 2.0  # three seconds on the limit
        drift = np.abs(xi[start:stop] - xi[start]).max()
        if name == "cond":
            assert drift < 1e-12
        else:  # xi' = W e with |W e| >= 1.3 there: it winds up by several units
            assert drift > 5.0


def test_recovery_overshoot_falls_with_antiwindup(windup):
    _spec, _prepared, trs = windup
    overshoot = {n: trs[n].x[:, 0].max() - 1.0 for n in trs}
    late = {n: np.abs(trs[n].x[trs[n].t >= 10.0, 0] - 1.0).max() for n in trs}
    # Without anti-windup the wound-up integral holds x1 at 1.1 for ten seconds (the
    # switching term's full push balances the state feedback); with either rule it settles.
    assert overshoot["none"] > 0.1 and late["none"] > 0.09
    assert overshoot["cond"] < 0.8 * overshoot["none"]
    assert overshoot["back"] < 0.1 * overshoot["none"]
    assert late["cond"] < 0.1 * late["none"] and late["back"] < 0.1 * late["none"]


def one_rule(tmp_path, text, rule):
    """The scenario ``text`` run with its controller of ``rule`` alone: the controller's
    name, the prepared run, its trajectory and (A, B, Kx, Fd, W, G) as arrays."""
    path = tmp_path / "aw.yaml"
    path.write_text(text)
    spec = load_scenario(path).spec
    name = "back" if rule == "back_calculation" else "cond"
    spec = dataclasses.replace(spec, controllers=tuple(
        c for c in spec.controllers if c.name == name))
    prepared, trs = simulation.run(spec)
    d = prepared.designs[name]
    mats = tuple(np.asarray(m) for m in (spec.plant.A, spec.plant.B, d.Kx, d.Fd, d.W, d.G))
    return name, prepared, trs[name], mats


@pytest.mark.parametrize("rule", ["back_calculation", "conditional"])
def test_rules_match_an_independent_integration(tmp_path, rule):
    """The loop integrated by scipy from its equations: u = clip(u_eq + u_sw), and
    xi' = W e (conditional: 0 while clipped) - k (w / (eta gamma)) G^+ (u - u_cmd)."""
    name, prepared, tr, (A, B, Kx, Fd, W, G) = one_rule(
        tmp_path, scenario_text(gain=1.5, step=0.0, t_final=6.0), rule)
    eta, width, k = 1.0, 1.0, 1.5
    xd = np.array([1.0, 0.0])

    def f(t, z):
        x, xi = z[:2], z[2:]
        e = x - xd
        s = W @ e + GAMMA * xi
        u_cmd = -Kx @ x + Fd @ xd - eta * G @ np.clip(s / width, -1.0, 1.0)
        u = np.clip(u_cmd, -LIMIT, LIMIT)
        if rule == "conditional":
            dxi = np.zeros(1) if np.any(u != u_cmd) else W @ e
        else:
            dxi = W @ e - k * width / (eta * GAMMA) * np.linalg.pinv(G) @ (u - u_cmd)
        return np.concatenate([A @ x + B @ u, dxi])

    t = tr.t[::20]
    ref = solve_ivp(f, (0.0, t[-1]), np.zeros(3), t_eval=t, method="LSODA", rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    assert ref.success
    xi = integral(prepared, tr, name)[::20, 0]
    assert np.abs(xi).max() > 0.1
    np.testing.assert_allclose(xi, ref.y[2], atol=2e-6 * np.abs(xi).max())
    np.testing.assert_allclose(tr.x[::20], ref.y[:2].T, atol=2e-6)


def test_none_is_the_thesis_loop_bit_for_bit(windup):
    spec, _prepared, trs = windup
    plain = dataclasses.replace(spec, controllers=(spec.controllers[0],))
    explicit = dataclasses.replace(spec, controllers=(dataclasses.replace(
        spec.controllers[0], antiwindup=None),))
    a = simulation.run(plain)[1]["none"]
    b = simulation.run(explicit)[1]["none"]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.s, trs["none"].s)
    # the block with the rule "none" (a spec made in Python, which keeps it): xi' = W e
    built = dataclasses.replace(spec, controllers=(dataclasses.replace(
        spec.controllers[0], antiwindup=AntiWindup("none", 1.0)),))
    c_run = simulation.run(built)[1]["none"]
    assert np.abs(a.u_cmd).max() > LIMIT  # saturated, so a shortfall term would show
    np.testing.assert_allclose(c_run.x, a.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c_run.s, a.s, rtol=0, atol=1e-12)
    path_none = load_scenario_text(scenario_text().replace(
        "name: none}}", "name: none, antiwindup: none}}"))
    c = path_none.spec.controllers[0]
    assert c.antiwindup is None  # "none" builds the loop without the block


def load_scenario_text(text, tmp=None):
    import tempfile
    from pathlib import Path

    folder = Path(tempfile.mkdtemp() if tmp is None else tmp)
    (folder / "s.yaml").write_text(text)
    return load_scenario(folder / "s.yaml")


def test_antiwindup_is_in_the_spec():
    loaded = load_scenario_text(scenario_text(gain=0.25))
    by = {c.name: c.antiwindup for c in loaded.spec.controllers}
    assert by == {"none": None, "cond": AntiWindup("conditional", 1.0),
                  "back": AntiWindup("back_calculation", 0.25)}


GOOD = """\
plant: {model: matrix, A: [[0, 1], [0, -1]], B: [[0], [1]]}
controllers:
  - {law: squaring, reaching: {function: sat, eta: 1.0, boundary_layer: 1.0},
     antiwindup: conditional}
design: {Q: [100, 1], R: 1, gamma: 2}
references: {x1: {type: step, value: 1.0}}
actuators: {u1: {limits: [-0.5, 0.5]}}
simulation: {t_final: 1, dt: 0.1}
"""

BAD = [
    ("law: squaring, reaching: {function: sat, eta: 1.0, boundary_layer: 1.0}", "law: lqr",
     "controllers[0].antiwindup", "no error integral"),
    ("law: squaring, reaching: {function: sat, eta: 1.0, boundary_layer: 1.0}",
     "law: squaring", "controllers[0].antiwindup", "add a reaching law"),
    ("{function: sat, eta: 1.0, boundary_layer: 1.0},\n     antiwindup: conditional",
     "{function: sign, eta: 1.0}, antiwindup: back_calculation",
     "controllers[0].antiwindup", "needs a boundary layer"),
    ("antiwindup: conditional", "antiwindup: {rule: conditional, gain: 2}",
     "controllers[0].antiwindup", "back_calculation rule only"),
    ("antiwindup: conditional", "antiwindup: clamp", "controllers[0].antiwindup",
     "back_calculation"),
    ("limits: [-0.5, 0.5]", "limits: [0.1, 0.5]", "actuators.u1.limits", "leave out the trim"),
    ("limits: [-0.5, 0.5]", "limits: [-0.5, -0.1]", "actuators.u1.limits",
     "upper limit is below 0"),
]


@pytest.mark.parametrize("old, new, field, message", BAD)
def test_bad_antiwindup_and_limits_exit_2_naming_the_field(tmp_path, old, new, field,
                                                           message):
    assert old in GOOD
    assert_rejected(tmp_path, GOOD.replace(old, new), field, message)


def test_reference_beyond_authority_warns_naming_the_field(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(GOOD.replace("value: 1.0", "value: 0.001"))
    quiet = simulation.prepare(load_scenario(path).spec).warnings
    assert not any("authority" in w for w in quiet)
    # x1 = 1 at rest needs no input (A x_d = 0); sin 2t does: x1'' + x1' = u gives
    # u = -4 sin 2t + 2 cos 2t, |u| <= sqrt(20) = 4.47, which the pseudo-inverse law
    # commands at zero error (its u_eq there is B^+ (xdot_d - A x_d)).
    text = GOOD.replace("{type: step, value: 1.0}",
                        "{type: sine, amplitude: 1.0, frequency: 2.0}, "
                        "x2: {type: cosine, amplitude: 2.0, frequency: 2.0}")
    text = text.replace("simulation: {t_final: 1,", "simulation: {t_final: 4,")
    path.write_text(text.replace("""controllers:
  - {law: squaring, reaching: {function: sat, eta: 1.0, boundary_layer: 1.0},
     antiwindup: conditional}""", "controllers: [pseudo_inverse]"))
    loud = simulation.prepare(load_scenario(path).spec).warnings
    hits = [w for w in loud if "authority" in w]
    assert len(hits) == 1 and "references.x2" in hits[0] and "[-0.5, 0.5]" in hits[0]
    assert "-4.47 to 4.47" in hits[0]


def test_antiwindup_through_run_design_sweep_and_tune(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text(scenario_text(t_final=3.0).replace("name: aw\n", ""))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(base), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    import json

    manifest = json.loads((out / "base" / "manifest.json").read_text())["controllers"]
    assert manifest["back"]["antiwindup"] == {"rule": "back_calculation", "gain": 2.0}
    assert "antiwindup" not in manifest["none"]  # the thesis's manifest, as before
    result = runner.invoke(app, ["design", str(base)])
    assert result.exit_code == 0, result.output
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(textwrap.dedent("""\
        name: awsweep
        base: base.yaml
        axes:
          - {path: controllers.2.antiwindup.gain, label: k, values: [0.5, 2.0]}
        tables: {rows: k}
        """))
    result = runner.invoke(app, ["sweep", str(sweep), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    import pandas as pd

    table = pd.read_csv(out / "awsweep" / "sweep.csv")
    back = table[(table.controller == "back") & (table.variable == "x1")
                 & (table.metric == "rms_error")]
    none = table[(table.controller == "none") & (table.variable == "x1")
                 & (table.metric == "rms_error")]
    assert len(set(back.value.round(12))) == 2  # the gain reaches the loop
    assert len(set(none.value.round(12))) == 1  # and only the controller that has it
    study = tmp_path / "tu.yaml"
    study.write_text(textwrap.dedent("""\
        name: awtune
        base: base.yaml
        space:
          controllers.2.antiwindup.gain: {log_uniform: [0.1, 10.0]}
        objectives:
          - minimize: {controller: back, variable: x1, metric: rms_error}
        seed: 1
        trials: 3
        """))
    result = runner.invoke(app, ["tune", str(study), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("extra", ["sample_time: 0.01", "output_filter: {cutoff_hz: 5.0}"])
def test_conditional_holds_through_a_digital_controller_and_a_filter(tmp_path, extra):
    """The rule reads the limiter's input whatever produced it: a held digital command
    or a filtered one; a transport delay and a servo rate limit are in the loop too."""
    text = scenario_text(t_final=4.0).replace(
        "antiwindup: conditional}}", f"antiwindup: conditional, {extra}}}")
    text = text.replace("u1: {limits: [-0.5, 0.5]}",
                        "u1: {limits: [-0.5, 0.5], rate_limit: 20.0, delay: 0.02}")
    spec = load_scenario_text(text, tmp_path).spec
    spec = dataclasses.replace(spec, controllers=(spec.controllers[1],))
    prepared, trs = simulation.run(spec)
    tr = trs["cond"]
    assert not tr.diverged
    xi = integral(prepared, tr, "cond")[:, 0]
    beyond = np.abs(tr.u_cmd[:, 0]) > 0.6  # well beyond the limit (the delay shifts it)
    start = np.argmax(beyond)
    stop = start + np.argmax(~beyond[start:])
    assert tr.t[stop] - tr.t[start] > 1.0
    assert np.abs(np.diff(xi[start + 5:stop - 5])).max() < 1e-12


RATE_SCENARIO = SCENARIO.replace("u1: {{limits: [-{limit}, {limit}]}}",
                                 "u1: {{limits: [-{limit}, {limit}], rate_limit: {rate}, "
                                 "time_constant: {tau}}}").replace(
    "boundary_layer: 1.0", "boundary_layer: {width}")


@pytest.mark.parametrize(("rule", "width", "limited"), [
    ("back_calculation", 1.0, True), ("conditional", 1.0, True),
    # a wide layer: the switching term's slope eta gamma / w = 0.5, below 1
    ("back_calculation", 4.0, True),
    # a servo without position limits: only its ramps fall short
    ("back_calculation", 1.0, False), ("conditional", 1.0, False)])
def test_rules_with_a_rate_limited_servo_match_an_independent_integration(tmp_path, rule,
                                                                          width, limited):
    """A servo after the position limit: delta' = clip((u_pos - delta) / tau, -R, R).
    While it ramps at R, what is delivered is delta (position limit or not); else, beyond
    the limit, the limit; else nothing falls short. The loop integrated by scipy from
    those equations: conditional holds xi while either is so, back-calculation feeds
    back k (w / (eta gamma)) G^+ (delivered - u_cmd)."""
    tau, rate, k = 0.05, 0.4, 1.5
    text = RATE_SCENARIO.format(gain=k, gamma=GAMMA, step=0.0, limit=LIMIT, t_final=6.0,
                                rate=rate, tau=tau, width=width)
    bound = LIMIT if limited else np.inf
    if not limited:
        text = text.replace(f"limits: [-{LIMIT}, {LIMIT}], ", "")
    name, prepared, tr, (A, B, Kx, Fd, W, G) = one_rule(tmp_path, text, rule)
    eta = 1.0
    xd = np.array([1.0, 0.0])

    def parts(z):
        x, delta, xi = z[:2], z[2:3], z[3:]
        e = x - xd
        s = W @ e + GAMMA * xi
        u_cmd = -Kx @ x + Fd @ xd - eta * G @ np.clip(s / width, -1.0, 1.0)
        u_pos = np.clip(u_cmd, -bound, bound)
        pull = (u_pos - delta) / tau
        ramping = np.abs(pull) > rate
        beyond = u_pos != u_cmd
        short = np.where(ramping, delta - u_cmd, np.where(beyond, u_pos - u_cmd, 0.0))
        return x, e, delta, np.clip(pull, -rate, rate), ramping | beyond, short

    def f(t, z):
        x, e, delta, ddelta, falls_short, short = parts(z)
        if rule == "conditional":
            dxi = np.zeros(1) if falls_short.any() else W @ e
        else:
            dxi = W @ e - k * width / (eta * GAMMA) * np.linalg.pinv(G) @ short
        return np.concatenate([A @ x + B @ delta, ddelta, dxi])

    t = tr.t[::20]
    ref = solve_ivp(f, (0.0, t[-1]), np.zeros(4), t_eval=t, method="LSODA", rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    assert ref.success
    ramps = np.array([parts(z)[-2][0] and abs(z[2]) < bound for z in ref.y.T])
    assert ramps.sum() > 10  # the servo ramps for a while inside its limits
    xi = integral(prepared, tr, name)[::20, 0]
    # conditional holds xi near 5e-3 (it runs only between the short stretches),
    # back-calculation lets it reach about 3; both agree with scipy to ~1e-9 or better
    assert np.abs(xi).max() > 1e-3
    np.testing.assert_allclose(tr.x[::20], ref.y[:2].T, rtol=0, atol=1e-8)
    np.testing.assert_allclose(xi, ref.y[3], rtol=0, atol=1e-8 * max(1.0, np.abs(xi).max()))


@pytest.mark.parametrize("gamma, b", [(GAMMA, 1.0), (0.5, 2.0)])
def test_back_calculation_through_a_servo_at_its_rate_limit_matches_an_independent_integration(
        tmp_path, gamma, b):
    """A servo (time constant 0.1 s, rate limit 1/s) behind the position limit: while it
    ramps the shortfall is the servo's output minus the command (the limit's shortfall
    does not count twice); once it no longer ramps, the limit's alone. Integrated by scipy
    from the equations: delta' = clip((clip(u_cmd) - delta) / tau, -r, r), the plant
    driven by delta."""
    # (gamma 0.5, B = 2: the tracking gain eta gamma / w below 1 and G^+ not 1)
    tau, rate, k = 0.1, 1.0, 1.5
    text = SCENARIO.format(gain=k, gamma=gamma, step=0.0, limit=LIMIT, t_final=4.0).replace(
        "u1: {limits: [-0.5, 0.5]}",
        f"u1: {{limits: [-0.5, 0.5], time_constant: {tau}, rate_limit: {rate}}}").replace(
        "B: [[0], [1]]", f"B: [[0], [{b}]]")
    spec = load_scenario_text(text, tmp_path).spec
    spec = dataclasses.replace(spec, controllers=tuple(
        c for c in spec.controllers if c.name == "back"))
    prepared, trs = simulation.run(spec)
    tr, d = trs["back"], prepared.designs["back"]
    A, B = np.asarray(spec.plant.A), np.asarray(spec.plant.B)
    Kx, Fd, W, G = (np.asarray(m) for m in (d.Kx, d.Fd, d.W, d.G))
    eta, width = 1.0, 1.0
    xd = np.array([1.0, 0.0])
    phases = set()

    def f(t, z):
        x, delta, xi = z[:2], z[2:3], z[3:]
        e = x - xd
        s = W @ e + gamma * xi
        u_cmd = -Kx @ x + Fd @ xd - eta * G @ np.clip(s / width, -1.0, 1.0)
        u_pos = np.clip(u_cmd, -LIMIT, LIMIT)
        slope = (u_pos - delta) / tau
        ramping = np.abs(slope) > rate
        short = np.where(ramping, delta - u_cmd, u_pos - u_cmd)
        phases.add((bool(ramping[0]), bool(u_pos[0] != u_cmd[0])))
        dxi = W @ e - k * width / (eta * gamma) * np.linalg.pinv(G) @ short
        return np.concatenate([A @ x + B @ delta, np.clip(slope, -rate, rate), dxi])

    t = tr.t[::20]
    ref = solve_ivp(f, (0.0, t[-1]), np.zeros(4), t_eval=t, method="LSODA", rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    assert ref.success
    # every case of the rule is met: ramping beyond the limit, ramping within it, and
    # at the limit without ramping
    assert {(True, True), (True, False), (False, True)} <= phases
    xi = ((tr.s - (tr.x - tr.x_ref) @ np.asarray(d.W).T) / gamma)[::20, 0]
    assert np.abs(xi).max() > 0.1
    np.testing.assert_allclose(xi, ref.y[3], atol=1e-5 * np.abs(xi).max())
    np.testing.assert_allclose(tr.x[::20], ref.y[:2].T, atol=1e-5)


def test_back_calculation_without_a_switching_term_is_the_plain_integral(tmp_path):
    # eta = 0: the switching term never acts, so s does not reach the command and the
    # back-calculation has nothing to act through: xi' = W e, as without anti-windup
    base = scenario_text(t_final=2.0).replace("eta: 1.0", "eta: 0.0")
    spec = load_scenario_text(base, tmp_path).spec
    prepared, trs = simulation.run(spec)
    xi_back = integral(prepared, trs["back"], "back")
    xi_none = integral(prepared, trs["none"], "none")
    np.testing.assert_allclose(xi_back, xi_none, rtol=1e-12, atol=1e-12)
    assert np.abs(xi_none).max() > 0.1
