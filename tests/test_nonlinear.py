"""Closed loops on the nonlinear F-16 (smcsq.simulation.nonlinear): the gust in the equations, the
integrator against an independent Radau solution, every loop element against the same
run on the linearisation, runs stopped at the edge of the data range, the consistency
with the linear plant at small references, and bad plant requests."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from smcsq.base.errors import InputError
from smcsq.cli.commands import app
from smcsq.f16 import tables
from smcsq.f16.model import F16Parameters, state_derivative, state_derivative_one
from smcsq.f16.trim import trim
from smcsq.files.config import Source, load_scenario, load_yaml, scenario_from_data
from smcsq.simulation import nonlinear
from smcsq.simulation.runner import prepare, run_controller
from smcsq.simulation.scenario import NonlinearPlant
from smcsq.studies.runs import simulate_scenario
from tools.golden import RESULTS

from .conftest import CONFIGS
from .reference_f16 import solve_f16_reference

runner = CliRunner()
G = 32.17

BASE = {
    "name": "nl", "plant": {"model": "f16_nonlinear", "altitude": 500.0},
    "controllers": ["pseudo_inverse", "squaring"],
    "design": {"Q": {"track": "gamma_fp", "weight": 1e9}, "R": [0.01, 1000.0], "gamma": 20.0},
    "references": {"V_t": {"type": "sine", "amplitude": 0.001},
                   "gamma_fp": {"type": "cosine", "amplitude": -0.001},
                   "q": {"type": "sine", "amplitude": 0.001},
                   "theta": {"type": "cosine", "amplitude": -0.001}},
    "initial_state": {"gamma_fp": -0.001, "theta": -0.001},
    "simulation": {"t_final": 2.0, "dt": 0.001},
}


def spec_of(data: dict, simulate: str = "nonlinear", **plant):
    d = copy.deepcopy(data)
    d["plant"] = {**d["plant"], "simulate": simulate, **plant}
    return scenario_from_data(Source(d, "nl.yaml", {})).spec


def scaled(data: dict, amplitude: float) -> dict:
    d = copy.deepcopy(data)
    for sig in d["references"].values():
        sig["amplitude"] = math.copysign(amplitude, sig["amplitude"])
    d["initial_state"] = {"gamma_fp": -amplitude, "theta": -amplitude}
    return d


# --- the gust in the equations --------------------------------------------------------

def test_still_air_is_the_model_without_gust():
    p = F16Parameters(xcg=0.3)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = [rng.uniform(300, 800), rng.uniform(-0.1, 0.6), rng.uniform(-0.3, 0.5),
             rng.uniform(-0.5, 0.5), rng.uniform(0, 40000), rng.uniform(0, 100)]
        u = [rng.uniform(-25, 25), rng.uniform(0, 1)]
        for mode in ("static", "lag"):
            plain = state_derivative_one(x, u, p, mode)
            assert np.array_equal(plain, state_derivative_one(x, u, p, mode, (0.0, 0.0)))
        g = (rng.normal(0, 10), rng.normal(0, 10))
        np.testing.assert_allclose(state_derivative(x, u, p, "lag", gust=g),
                                   state_derivative_one(x, u, p, "lag", g), rtol=1e-12,
                                   atol=1e-12)


def test_a_steady_tailwind_keeps_the_trim():
    # Flying 20 ft/s faster over the ground in a 20 ft/s tailwind: the trim's air data,
    # so the same forces, and the inertial V_t and alpha stay put.
    t = trim(502.0, 500.0, 0.0, params=F16Parameters(xcg=0.3))
    x = np.array(t.x)
    x[0] += 20.0
    xd = state_derivative_one(x, t.u, t.params, "static", (20.0, 0.0))
    np.testing.assert_allclose(xd[[0, 1, 3]], 0.0, atol=1e-12)
    assert abs(state_derivative_one(x, t.u, t.params, "static")[0]) > 0.3  # without the wind


@pytest.mark.parametrize("gamma_deg", [0.0, 3.0])
def test_gust_response_is_the_design_notes_one_plus_the_lift_tilt(gamma_deg):
    # Design notes section 4: xdot += -A[:, V_t] u_g - A[:, theta] w_g / V. With the forces
    # at the air-relative alpha and the kinematics inertial, the vertical gust turns the
    # force vector by w_g / V against the flight path: at the trim (body-axis forces
    # balancing gravity) dV_t/dt gains -g cos(gamma) w_g / V and d gamma_fp/dt gains
    # g sin(gamma) w_g / V^2, terms that A[:, theta] (alpha at fixed gamma) does not hold.
    t = trim(502.0, 500.0, math.radians(gamma_deg), params=F16Parameters(xcg=0.3))
    plant = nonlinear.linear_plant(NonlinearPlant("f16", t))
    G_in = plant.airdata.gust_inputs
    V = t.airspeed
    expected = np.column_stack([-plant.A[:, 0], -plant.A[:, 3] / V])
    expected[0, 1] -= G * math.cos(t.flight_path_angle) / V
    expected[1, 1] += G * math.sin(t.flight_path_angle) / V ** 2
    np.testing.assert_allclose(G_in, expected, rtol=2e-5, atol=1e-9)


# --- the integrator against an independent tight solution ----------------------------

def _against_radau(spec, law: str):
    pr = prepare(spec)
    tr = run_controller(pr, law)[0]
    assert not tr.diverged and tr.path == "nonlinear"
    x_ref, _, _ = solve_f16_reference(spec, law, tr.t)
    scale = np.abs(x_ref).max(axis=0)
    return np.abs(tr.x - x_ref).max(axis=0) / scale, pr.loops[law].integrator


def test_squaring_law_matches_radau():
    # The stiff loop (closed-loop eigenvalue -3.9e4 at h = 1 ms): the elevator jumps by
    # 12 deg within microseconds, across the table's breakpoint at 0 deg.
    err, integ = _against_radau(spec_of(BASE), "squaring")
    assert integ.kinks >= 1
    assert err.max() < 1e-6, err  # measured 2.2e-7 (q)


def test_pseudo_inverse_law_matches_radau_at_larger_references():
    err, integ = _against_radau(spec_of(scaled(BASE, 0.05)), "pseudo_inverse")
    assert integ.relinearisations > 3
    assert err.max() < 2e-6, err  # measured 3.3e-7 (V_t)
    assert err[1:].max() < 1e-7, err  # gamma_fp, q, theta


def test_saturating_loop_matches_radau():
    # 0.05 rad references from rest with the physical stops: the elevator and the
    # throttle saturate and alpha crosses table breakpoints (modes, kinks, re-linearisation).
    d = scaled(BASE, 0.05)
    d["initial_state"] = {}
    d["actuators"] = {"elevator": {"limits": [-0.4024, 0.4702]},
                      "throttle": {"limits": [-0.1494, 0.8505]}}
    d["simulation"]["t_final"] = 1.0
    spec = spec_of(d)
    pr = prepare(spec)
    tr = run_controller(pr, "squaring")[0]
    assert tr.switches >= 4 and pr.loops["squaring"].integrator.kinks >= 4
    x_ref, u_ref, _ = solve_f16_reference(spec, "squaring", tr.t)
    err = np.abs(tr.x - x_ref).max(axis=0) / np.abs(x_ref).max(axis=0)
    assert err.max() < 2e-4, err  # measured 5.2e-5
    np.testing.assert_allclose(tr.u_applied, u_ref, atol=1e-9 + 2e-3 * np.abs(u_ref).max())


@pytest.mark.slow
def test_convergence_orders():
    # Exponential Euler (ETD1) converges at first order in the step, ETD2 (the default)
    # at second order and is far more accurate; 0.1 rad references, pseudo-inverse law.
    spec0 = spec_of(scaled(BASE, 0.1))
    ref = None
    errors = {}
    for order in (1, 2):
        for step in (1e-3, 5e-4):
            spec = dataclasses.replace(spec0, simulation=dataclasses.replace(
                spec0.simulation, max_step=step))
            pr = prepare(spec)
            pr.loops["pseudo_inverse"].integrator.order = order
            tr = run_controller(pr, "pseudo_inverse")[0]
            if ref is None:
                ref, _, _ = solve_f16_reference(spec, "pseudo_inverse", tr.t, rtol=1e-12,
                                                atol=1e-14)
            errors[(order, step)] = (np.abs(tr.x - ref).max(axis=0)
                                     / np.abs(ref).max(axis=0)).max()
    assert 1.7 < errors[(1, 1e-3)] / errors[(1, 5e-4)] < 2.3
    assert errors[(2, 1e-3)] / errors[(2, 5e-4)] > 3.5
    assert errors[(2, 1e-3)] < errors[(1, 1e-3)] / 20
    assert errors[(2, 1e-3)] < 2e-6  # measured 8.4e-7


def test_plant_rows_at_the_trim_are_the_linearisation():
    spec = spec_of(BASE)
    pr = prepare(spec)
    loop = pr.loops["squaring"]
    loop.integrator.reset()  # the linearisation at the trim
    M = loop.assembly.matrix(0, None)
    lin_loop = prepare(spec_of(BASE, "linearised")).loops["squaring"]
    M_lin = lin_loop.assembly.matrix(0, None)
    n = spec.plant.n
    block = loop.integrator.block
    assert block.n_states == n + 1 and block.hidden == ("h",)
    # The plant rows over the loop states the two layouts share (z = [x, h, rest...]).
    rest = np.r_[0:n, n + 1:M.shape[0]]
    np.testing.assert_allclose(M[:n][:, rest], M_lin[:n], rtol=1e-6, atol=1e-9)
    # dh/dt = V sin(gamma): V_t per rad of flight-path angle.
    assert M[n, 1] == pytest.approx(spec.nonlinear.trim.airspeed, rel=1e-6)


# --- every element of the loop, nonlinear against the linearisation ------------------

ELEMENTS = {
    "position_limits": {"actuators": {"elevator": {"limits": [-0.01, 0.01]}},
                        "controllers": ["squaring"]},
    "ideal_rate_limit": {"actuators": {"elevator": {"rate_limit": 2e-4}},
                         "controllers": ["pseudo_inverse"]},
    "ideal_rate_limits_stiff": {"actuators": {"elevator": {"rate_limit": 0.5},
                                              "throttle": {"rate_limit": 0.5}},
                                "controllers": ["squaring"]},
    "servo": {"actuators": {"elevator": {"time_constant": 0.05, "rate_limit": 0.05}},
              "controllers": ["pseudo_inverse"]},
    "lag": {"actuators": {"throttle": {"time_constant": 0.5}}},
    "stuck": {"actuators": {"throttle": {"stuck": {"onset": 0.5}}}},
    "effectiveness": {"actuators": {"throttle": {"effectiveness": {"scale": 0.5,
                                                                   "onset": 0.5}}},
                      "controllers": ["pseudo_inverse"]},
    "input_delay": {"input_delay": 0.2, "controllers": ["pseudo_inverse"]},
    "sensor_delay": {"sensors": {"q": {"delay": 0.05}}, "controllers": ["pseudo_inverse"]},
    "digital": {"controllers": [{"law": "pseudo_inverse", "sample_time": 0.2}]},
    "sat_reaching": {"controllers": [{"law": "squaring", "reaching": {
        "function": "sat", "eta": 1.0, "boundary_layer": 1e-3}}]},
    "sign_reaching": {"controllers": [{"law": "pseudo_inverse", "reaching": {
        "function": "sign", "eta": 0.05}}]},
    "output_filter": {"controllers": [{"law": "pseudo_inverse",
                                       "output_filter": {"cutoff_hz": 0.5}}]},
    "disturbances": {"disturbances": [
        {"name": "d1", "target": "input", "channel": "throttle", "type": "sine",
         "amplitude": 0.01},
        {"name": "d2", "target": "state", "channel": "q", "type": "constant",
         "value": 0.001}]},
    "gust_plant": {"gust": {"altitude": 500.0, "sigma_u": 0.05, "sigma_w": 0.05,
                            "length_u": 945.0, "length_w": 500.0, "injection": "plant"},
                   "seed": 1},
    "gust_output": {"gust": {"altitude": 500.0, "sigma_u": 0.005, "sigma_w": 0.005,
                             "length_u": 945.0, "length_w": 500.0, "injection": "output"},
                    "seed": 1, "controllers": ["pseudo_inverse"]},
    "reconfiguration": {"actuators": {"elevator": {"effectiveness": {"scale": 0.2,
                                                                     "onset": 0.5}}},
                        "controllers": [{"law": "pseudo_inverse", "reconfigure": {
                            "detection_delay": 0.2, "auto": True}}]},
    "reference_step": {"references": {"q": {"type": "step", "time": 0.5, "value": 1e-4}},
                       "initial_state": {}, "controllers": ["pseudo_inverse"]},
}


def _x(spec):
    return simulate_scenario(spec).trajectories


def _signals(tr, states_only: bool):
    """gamma_fp, q, theta and the applied inputs. V_t is left out: the pseudo-inverse law
    holds it to micro-ft/s on the linearisation, where relative differences mean nothing;
    a chattering sign law's inputs are compared through the states only."""
    return tr.x[:, 1:] if states_only else np.column_stack([tr.x[:, 1:], tr.u_applied])


@pytest.mark.parametrize("element", sorted(ELEMENTS))
def test_each_loop_element_acts_on_the_nonlinear_plant(element):
    # At references of 0.001 rad the nonlinear loop is its linearisation to about 0.5 %;
    # the element must change the run by far more than that, and both paths alike.
    d = copy.deepcopy(BASE)
    d["simulation"]["t_final"] = 1.5
    with_element = {**d, **copy.deepcopy(ELEMENTS[element])}
    nl = _x(spec_of(with_element))
    lin = _x(spec_of(with_element, "linearised"))
    laws = [c if isinstance(c, str) else c["law"] for c in with_element["controllers"]]
    plain = _x(spec_of({**d, "controllers": laws}, "linearised"))
    states_only = element == "sign_reaching"
    for (name, a), c in zip(nl.items(), plain.values(), strict=True):
        b = lin[name]
        assert a.path == "nonlinear" and not a.diverged and not b.diverged, name
        sa, sb, sc = (_signals(tr, states_only) for tr in (a, b, c))
        scale = np.abs(sb).max(axis=0)
        gap = (np.abs(sa - sb).max(axis=0) / scale).max()
        effect = (np.abs(sb - sc).max(axis=0) / scale).max()
        assert gap < (5e-2 if element == "ideal_rate_limits_stiff" else 2e-2), (name, gap)
        assert effect > 5 * gap, (name, effect, gap)


# --- the data range ---------------------------------------------------------------------

def test_thesis_references_leave_the_data_range_at_once(tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(CONFIGS / "aircraft_nonlinear_flight_path.yaml"),
                                 "--out", str(out), "--no-plots", "--no-timeseries"])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())  # the notes are wrapped
    assert "squaring 1 2.973e+05 339 2.976e+05 STOPPED" in text
    # by the first output sample after the start (the manifest's divergence_time), at
    # the start itself
    assert ("squaring: stopped: left the data range by t = 0.001 s (at t = 0 s): elevator = "
            "1.70324e+07 deg > 25 deg" in text)
    assert ("pseudo_inverse: stopped: left the data range at t = 0.815 s: throttle = 1.00053 "
            "> 1" in text)
    run = out / "aircraft_nonlinear_flight_path"
    metrics = (run / "metrics.csv").read_text()
    assert "squaring,total,left_data_range,1,1" in metrics
    assert "pseudo_inverse,total,left_data_range,1,1" in metrics
    sim = json.loads((run / "manifest.json").read_text())["controllers"]["pseudo_inverse"][
        "simulation"]
    assert sim["diverged"] and sim["divergence_state"] == "throttle"
    assert sim["divergence_time"] == pytest.approx(0.815)
    assert sim["divergence_reason"].startswith("left the data range at t = 0.815 s")


def test_a_run_stops_where_alpha_leaves_the_tables():
    # 0.05 rad references from rest with the physical stops: the squaring law's bang-bang
    # elevator pitches the aircraft down to alpha = -10 deg, the tables' lower edge.
    d = scaled(BASE, 0.05)
    d["initial_state"] = {}
    d["actuators"] = {"elevator": {"limits": [-0.4024, 0.4702]},
                      "throttle": {"limits": [-0.1494, 0.8505]}}
    d["simulation"]["t_final"] = 4.0
    d["controllers"] = ["squaring"]
    spec = spec_of(d)
    tr = simulate_scenario(spec).trajectories["squaring"]
    assert tr.diverged and tr.divergence_state == "alpha"
    assert "alpha = -10" in tr.divergence_reason and "< -10 deg" in tr.divergence_reason
    t_exit = float(tr.divergence_reason.split("t = ")[1].split(" s")[0])
    assert 3.0 < t_exit <= tr.divergence_time < t_exit + spec.simulation.dt + 1e-12
    alpha = spec.nonlinear.trim.alpha_deg + np.degrees(tr.x[:, 3] - tr.x[:, 1])
    assert alpha.min() >= tables.ALPHA_RANGE_DEG[0]  # the kept samples are inside
    assert alpha[-1] < -9.9


# --- consistency with the linear plant --------------------------------------------------

ERROR_METRICS = ("rms_error", "iae", "max_abs_error")


def _metrics(spec):
    out = simulate_scenario(spec)
    return {(c, v, m): val for _, c, v, m, val, _unit in out.metrics}, out


def test_small_references_agree_with_the_linearisation_within_1_percent():
    # aircraft_nonlinear_flight_path_small.yaml: the thesis's references times 0.001.
    src = load_yaml(CONFIGS / "aircraft_nonlinear_flight_path_small.yaml")
    runs = {}
    for sim in ("nonlinear", "linearised"):
        data = copy.deepcopy(src.data)
        data["plant"]["simulate"] = sim
        runs[sim] = _metrics(scenario_from_data(Source(data, src.file, {})).spec)
    (nl, out), (lin, _) = runs["nonlinear"], runs["linearised"]
    spec = out.spec
    alpha = [spec.nonlinear.trim.alpha_deg + np.degrees(tr.x[:, 3] - tr.x[:, 1])
             for tr in out.trajectories.values()]
    assert min(a.min() for a in alpha) == pytest.approx(2.26, abs=0.005)
    assert max(a.max() for a in alpha) == pytest.approx(2.36, abs=0.005)
    checked = 0
    for c in ("pseudo_inverse", "squaring"):
        tr = out.trajectories[c]
        assert not tr.diverged
        for i, state in enumerate(out.spec.plant.state_names):
            ref = np.abs(tr.x_ref[:, i])
            own = {"rms_error": float(np.sqrt(np.mean(ref ** 2))),
                   "iae": float(np.sum(ref) * out.spec.simulation.dt), "max_abs_error":
                   float(ref.max())}
            for metric in ERROR_METRICS:
                a, b = nl[(c, state, metric)], lin[(c, state, metric)]
                if (c, state) == ("pseudo_inverse", "V_t"):
                    # The linear run tracks V_t exactly (RMS error 4e-8 ft/s); the
                    # nonlinear one to 1.3 % of the reference's size at most.
                    assert b < 1e-4 * own[metric] and a < 0.015 * own[metric], (metric, a, b)
                else:
                    assert abs(a - b) <= 0.01 * abs(b), (c, state, metric, a, b)
                checked += 1
        for metric in ERROR_METRICS:  # the tracked state, plainly relative
            a, b = nl[(c, "gamma_fp", metric)], lin[(c, "gamma_fp", metric)]
            assert abs(a - b) <= 0.01 * abs(b)
    assert checked == 24


def test_small_configs_stops_are_the_tables_range():
    for name in ("flight_path", "throttle_only", "gust"):
        spec = load_scenario(CONFIGS / f"aircraft_nonlinear_{name}_small.yaml").spec
        t = spec.nonlinear.trim
        el, thr = spec.actuators
        lo, hi = tables.ELEVATOR_RANGE_DEG
        assert math.degrees(el.lower) + t.elevator_deg == pytest.approx(lo, abs=1e-3)
        assert math.degrees(el.upper) + t.elevator_deg == pytest.approx(hi, abs=1e-3)
        assert lo < math.degrees(el.lower) + t.elevator_deg
        assert math.degrees(el.upper) + t.elevator_deg < hi
        assert 0.0 < thr.lower + t.throttle < 1e-4 and 1.0 - 1e-4 < thr.upper + t.throttle < 1


# --- the plant in scenario files ----------------------------------------------------------

GOOD = """\
name: bad
plant:
  model: f16_nonlinear
  V_t: 502.0
  altitude: 500.0
  gamma: 0.0
  xcg: 0.30
controllers: [squaring]
design:
  Q: {track: gamma_fp, weight: 1.0e9}
  R: [0.01, 1000.0]
  gamma: 20.0
simulation: {t_final: 1.0, dt: 0.001}
"""


@pytest.mark.parametrize("old, new, field, line, text", [
    ("altitude: 500.0", "altitude: 60000.0", "plant.altitude", 5, "outside the thrust"),
    ("xcg: 0.30", "xcg: 0.6", "plant.xcg", 7, "outside the model's range 0.2 to 0.5"),
    ("V_t: 502.0", "V_t: 1200.0", "plant.V_t", 4, "Mach 1.07"),
    ("V_t: 502.0", "V_t: 100.0", "plant", 2, "no trim found"),
    ("V_t: 502.0", "V_t: -5.0", "plant.V_t", 4, "greater than 0"),
    ("xcg: 0.30", "xcg: 0.30\n  engine: lag\n  simulate: linearised", "plant.engine", 8,
     "power lag eliminated"),
    ("simulation:", "initial_state: {gamma_fp: 1.0}\nsimulation:", "initial_state", 13,
     "alpha = -54.986 deg is beyond -10 deg"),
])
def test_bad_plant_requests_exit_2_naming_the_field(tmp_path, old, new, field, line, text):
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace(old, new))
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert f"bad.yaml:{line}: field '{field}'" in result.output, result.output
    assert text in result.output and "Traceback" not in result.output


def test_defaults_are_the_books_example():
    spec = scenario_from_data(Source({**{k: v for k, v in BASE.items() if k != "plant"},
                                      "plant": {"model": "f16_nonlinear"}}, "x.yaml", {})).spec
    t = spec.nonlinear.trim
    assert (t.airspeed, t.altitude, t.flight_path_angle, t.params.xcg) == (502.0, 0.0, 0.0,
                                                                            0.3)
    assert spec.nonlinear.engine == "static"
    assert spec.plant.name == "f16_nonlinear" and spec.plant.state_names == (
        "V_t", "gamma_fp", "q", "theta")
    # Table 3.6-3's xcg 0.30 row.
    assert t.throttle == pytest.approx(0.1485, abs=5e-5)
    assert t.elevator_deg == pytest.approx(-1.931, abs=5e-4)


def test_trim_errors_are_input_errors_with_plant_paths():
    with pytest.raises(InputError) as exc:
        spec_of(BASE, altitude=-10.0)
    assert exc.value.problems[0].path == ("plant", "altitude")


# --- the README's linear-against-nonlinear tables ---------------------------------------

def printed(value: float, text: str) -> bool:
    """``value`` rounds to ``text`` at the digits printed ("0.0169", "4.618e-4")."""
    mantissa, _, exponent = text.partition("e")
    decimals = len(mantissa.partition(".")[2])
    scale = 10.0 ** int(exponent or 0)
    return abs(value - float(text)) <= 0.5 * 10.0 ** -decimals * scale * (1 + 1e-9)


def _golden(name: str) -> dict:
    rows = (RESULTS / name / "metrics.csv").read_text().splitlines()[1:]
    out = {}
    for row in rows:
        _, c, v, m, val, _unit = row.split(",")
        out[(c, v, m)] = float(val)
    return out


def _linearised(name: str):
    src = load_yaml(CONFIGS / f"{name}.yaml")
    data = copy.deepcopy(src.data)
    data["plant"]["simulate"] = "linearised"
    spec = scenario_from_data(Source(data, src.file, {})).spec
    out = simulate_scenario(spec)
    return spec, out, {(c, v, m): val for _, c, v, m, val, _unit in out.metrics}


def _implied_alpha(spec, tr) -> tuple[float, float]:
    a = spec.nonlinear.trim.alpha_deg if spec.nonlinear else None
    if a is None:  # a linearised run: the trim from the plant's own request
        a = trim(502.0, 500.0, 0.0, params=F16Parameters(xcg=0.3)).alpha_deg
    alpha = a + np.degrees(tr.x[:, 3] - tr.x[:, 1])
    return float(alpha.min()), float(alpha.max())


THESIS_TABLE = {
    # (config, law): (linearised RMS gamma error, nonlinear stop (variable, time) or None)
    ("aircraft_nonlinear_flight_path", "pseudo_inverse"): ("1.227", ("throttle", 0.815)),
    ("aircraft_nonlinear_flight_path", "squaring"): ("0.0921", ("elevator", 0.001)),
    ("aircraft_nonlinear_throttle_only", "pseudo_inverse"): ("0.7051", None),
    ("aircraft_nonlinear_throttle_only", "squaring"): ("0.0169", ("throttle", 0.001)),
    ("aircraft_nonlinear_gust", "pseudo_inverse"): ("1.225", ("throttle", 0.816)),
    ("aircraft_nonlinear_gust", "squaring"): ("0.0922", ("elevator", 0.001)),
}


def test_readme_thesis_reference_table():
    for name in ("aircraft_nonlinear_flight_path", "aircraft_nonlinear_throttle_only",
                 "aircraft_nonlinear_gust"):
        spec, out, lin = _linearised(name)
        nl = _golden(name)
        for law in ("pseudo_inverse", "squaring"):
            rms, stop = THESIS_TABLE[(name, law)]
            assert printed(lin[(law, "gamma_fp", "rms_error")], rms)
            assert not out.trajectories[law].diverged
            if stop is None:
                assert nl[(law, "total", "diverged")] == 0.0
                assert nl[(law, "gamma_fp", "rms_error")] == pytest.approx(
                    lin[(law, "gamma_fp", "rms_error")], rel=2e-5)
            else:
                variable, when = stop
                assert nl[(law, "total", "diverged")] == 1.0
                assert nl[(law, "total", "left_data_range")] == 1.0
                assert nl[(law, "total", "divergence_time")] == pytest.approx(when)
                # which variable left (the manifests are not committed); the run stops
                # within a second (the whole horizon: the gust record depends on it)
                spec1 = load_scenario(CONFIGS / f"{name}.yaml").spec
                spec1 = dataclasses.replace(spec1, controllers=tuple(
                    c for c in spec1.controllers if c.name == law))
                tr = simulate_scenario(spec1).trajectories[law]
                assert tr.divergence_state == variable
                assert tr.divergence_time == pytest.approx(when)
    # The flight-path rows' implied alpha, throttle and elevator on the linearisation.
    spec, out, _ = _linearised("aircraft_nonlinear_flight_path")
    t = trim(502.0, 500.0, 0.0, params=F16Parameters(xcg=0.3))
    pinv, sq = out.trajectories["pseudo_inverse"], out.trajectories["squaring"]
    assert _implied_alpha(spec, pinv) == pytest.approx((-34.8, 43.1), abs=0.05)
    assert _implied_alpha(spec, sq) == pytest.approx((-158, 50.6), abs=0.5)
    assert (pinv.u_applied[:, 1] + t.throttle).max() == pytest.approx(2.94, abs=0.005)
    assert np.degrees(sq.u_applied[:, 0]).max() + t.elevator_deg == pytest.approx(1.70e7,
                                                                                  rel=3e-3)
    gain = prepare(spec).designs["squaring"].Kx[0, spec.plant.state_index("gamma_fp")]
    assert gain == pytest.approx(-2.545e5, rel=1e-3)  # rad of elevator per rad of error


def test_a_sea_level_trim_leaves_the_altitude_range_on_the_first_descent():
    src = load_yaml(CONFIGS / "aircraft_nonlinear_flight_path.yaml")
    data = copy.deepcopy(src.data)
    data["plant"]["altitude"] = 0.0
    data["controllers"] = ["pseudo_inverse"]
    tr = simulate_scenario(scenario_from_data(Source(data, src.file, {})).spec
                           ).trajectories["pseudo_inverse"]
    assert tr.divergence_state == "h" and tr.divergence_time == pytest.approx(0.001)


SMALL_TABLE = {
    # (config, law): (linearised, nonlinear) RMS gamma error, their difference in %
    ("aircraft_nonlinear_flight_path_small", "pseudo_inverse"): ("4.618e-4", "4.615e-4", "0.08"),
    ("aircraft_nonlinear_flight_path_small", "squaring"): ("6.106e-5", "6.097e-5", "0.16"),
    ("aircraft_nonlinear_throttle_only_small", "pseudo_inverse"): ("1.273e-3", "1.192e-3", "6.4"),
    ("aircraft_nonlinear_throttle_only_small", "squaring"): ("5.042e-4", "5.056e-4", "0.29"),
    ("aircraft_nonlinear_gust_small", "pseudo_inverse"): ("6.138e-3", "6.167e-3", "0.47"),
    ("aircraft_nonlinear_gust_small", "squaring"): ("1.3669e-3", "1.3724e-3", "0.40"),
}


@pytest.mark.slow
def test_readme_small_reference_table():
    for name in ("aircraft_nonlinear_flight_path_small", "aircraft_nonlinear_throttle_only_small",
                 "aircraft_nonlinear_gust_small"):
        _, out, lin = _linearised(name)
        nl = _golden(name)
        for law in ("pseudo_inverse", "squaring"):
            a, b, pct = SMALL_TABLE[(name, law)]
            x, y = lin[(law, "gamma_fp", "rms_error")], nl[(law, "gamma_fp", "rms_error")]
            assert printed(x, a) and printed(y, b) and printed(100 * abs(y - x) / x, pct)
            assert nl[(law, "total", "diverged")] == 0.0 and not out.trajectories[law].diverged
    spec = load_scenario(CONFIGS / "aircraft_nonlinear_gust_small.yaml").spec
    trs = simulate_scenario(spec).trajectories
    lo = min(_implied_alpha(spec, tr)[0] for tr in trs.values())
    hi = max(_implied_alpha(spec, tr)[1] for tr in trs.values())
    assert (lo, hi) == pytest.approx((1.14, 3.51), abs=0.005)


def test_a_b_uncertainty_is_refused_on_the_nonlinear_plant(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD + "uncertainty:\n  - {parameter: A, entry: [V_t, V_t], relative: 0.1}\n")
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "field 'uncertainty[0].parameter'" in result.output
    assert "perturbs a linear plant" in result.output


def test_laws_designed_on_a_named_plant_fly_the_nonlinear_aircraft():
    d = copy.deepcopy(BASE)
    d["design_plant"] = {"model": "f16_longitudinal"}
    d["controllers"] = ["pseudo_inverse"]
    spec = spec_of(d)
    assert spec.nominal_plant.name != spec.plant.name
    pr = prepare(spec)
    tr = run_controller(pr, "pseudo_inverse")[0]
    assert tr.path == "nonlinear" and not tr.diverged
    # the law is the one designed on f16_longitudinal (sea level), not on the 500 ft trim
    own = prepare(spec_of({**BASE, "controllers": ["pseudo_inverse"]})).designs
    assert not np.allclose(pr.designs["pseudo_inverse"].Kx, own["pseudo_inverse"].Kx)
