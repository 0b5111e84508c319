"""What a tune file becomes (smcsq.files.config.tune): dimensions and their probes, the
targets with their aggregates and units, within_limits' bounds, the default sampler, the
base scenario's values at the space's paths, dotted-path reads, the blame of a bad `set`
and the scenario a chosen trial is written as."""

from __future__ import annotations

import numpy as np
import pytest

from smcsq.files.config.tune import (
    SpaceDim,
    _blame_set,
    _unit,
    _variable_metrics,
    get_path,
    load_tune,
)

from .conftest import scenario

TUNE = """\
name: t
base:
  plant: {{model: mass_spring_damper}}
  controllers: [pseudo_inverse, squaring]
  design:
    Q: {{track: cart3_pos, weight: 1.0e+9}}
    R: [10.0, 10.0]
    gamma: 20.0
  references:
    cart3_pos: {{type: sine}}
    cart3_vel: {{type: cosine}}
  actuators: {{u1: {{limits: [-3.0, 10.0]}}, u2: {{limits: [-8.0, 6.0]}}}}
  simulation: {{t_final: 0.2, dt: 0.01}}
{extra}space:
{space}objectives:
{objectives}constraints:
{constraints}trials: 1
"""
SPACE = ("  design.gamma: {log_uniform: [5.0, 50.0]}\n"
         "  design.Q.weight: {uniform: [1.0, 2.0e+9]}\n"
         "  simulation.dt: {choice: [0.01, 0.02]}\n"
         "  design.R.0: {int: [1, 20]}\n")
MIN = "  - minimize: {controller: squaring, variable: cart3_pos, metric: rms_error}\n"


def load(tmp_path, *, space=SPACE, objectives=MIN, constraints="", extra=""):
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "t.yaml"
    path.write_text(TUNE.format(space=space, objectives=objectives, extra=extra,
                                constraints=constraints or "  []\n"))
    return load_tune(path)


def test_dimensions_targets_and_sampler(tmp_path):
    tune = load(tmp_path, objectives=MIN + (
        "  - maximize: {controller: pseudo_inverse, variable: u2, metric: chattering, "
        "aggregate: worst}\n"), constraints=(
        "  - {controller: squaring, within_limits: true}\n"
        "  - {controller: squaring, variable: total, metric: control_effort, min: 0.5, "
        "aggregate: median}\n"), extra="robust: {aggregate: p95}\n")
    assert [(d.path, d.kind, d.low, d.high, d.choices) for d in tune.dims] == [
        ("design.gamma", "log_uniform", 5.0, 50.0, ()),
        ("design.Q.weight", "uniform", 1.0, 2.0e9, ()),
        ("simulation.dt", "choice", None, None, (0.01, 0.02)),
        ("design.R.0", "int", 1, 20, ())]
    assert [d.probes() for d in tune.dims] == [[5.0, 50.0], [1.0, 2e9], [0.01, 0.02], [1, 20]]
    assert all(isinstance(v, int) for v in tune.dims[3].probes())
    assert [(t.key, t.aggregate, t.direction, t.unit) for t in tune.objectives] == [
        (("squaring", "cart3_pos", "rms_error"), "p95", "minimize", "m"),
        (("pseudo_inverse", "u2", "chattering"), "worst", "maximize", "N/s")]
    # within_limits: |command| below the nearer limit of each limited input.
    assert [(t.key, t.bound_kind, t.bound, t.aggregate, t.unit) for t in tune.constraints] == [
        (("squaring", "u1", "peak_input"), "max", 3.0, "worst", "N"),
        (("squaring", "u2", "peak_input"), "max", 6.0, "worst", "N"),
        (("squaring", "total", "control_effort"), "min", 0.5, "median", "N")]
    assert [t.bound_text() for t in tune.constraints] == [
        "squaring/u1/peak_input/worst <= 3", "squaring/u2/peak_input/worst <= 6",
        "squaring/total/control_effort/median >= 0.5"]
    assert tune.controllers == ("pseudo_inverse", "squaring")
    assert (tune.sampler, tune.sampler_options) == ("nsga2", {})  # two objectives
    one = load(tmp_path / "one", objectives=MIN.replace("squaring", "pseudo_inverse"))
    assert (one.sampler, one.controllers) == ("tpe", ("pseudo_inverse",))
    opts = load(tmp_path / "two", extra="sampler: {type: tpe, n_startup_trials: 3}\n")
    assert (opts.sampler, opts.sampler_options) == ("tpe", {"n_startup_trials": 3})


def test_base_values_at_the_space_and_the_chosen_scenario(tmp_path):
    tune = load(tmp_path)
    # design.Q.weight is read as a number although YAML 1.1 reads 1.0e+9 as one anyway.
    assert tune.base_params() == {"design.gamma": 20.0, "design.Q.weight": 1e9,
                                  "simulation.dt": 0.01, "design.R.0": 10}
    assert isinstance(tune.base_params()["design.R.0"], int)
    outside = load(tmp_path, space="  design.gamma: {uniform: [30.0, 50.0]}\n")
    assert outside.base_params() is None
    not_a_choice = load(tmp_path, space="  simulation.dt: {choice: [0.02, 0.05]}\n")
    assert not_a_choice.base_params() is None
    missing = load(tmp_path, space="  design.Q.base: {uniform: [0.5, 2.0]}\n")
    assert missing.base_params() is None  # the base gives no value there
    text = load(tmp_path, extra="set: {design.Q.weight: 1.0e9}\n",
                space="  design.Q.weight: {uniform: [1.0, 2.0e+9]}\n")
    assert text.base_params() == {"design.Q.weight": 1e9}  # '1.0e9' (text) as a number
    params = {"design.gamma": 7.5, "design.R.0": 3}
    data = tune.scenario_data(params)
    assert data["design"]["gamma"] == 7.5 and data["design"]["R"] == [3, 10.0]
    assert tune.base_data["design"]["gamma"] == 20.0  # a copy
    best = tune.best_data(params, "chosen")
    assert best["name"] == "chosen" and best["seed"] == tune.robust_seed
    assert "monte_carlo" not in best and best["design"]["gamma"] == 7.5


def test_the_chosen_scenario_of_an_uncertain_base_holds_its_monte_carlo_set(tmp_path):
    np.savez(tmp_path / "p.npz", A=[[0.0, 1.0], [-1.0, -1.0]], B=[[0.0], [1.0]])
    text = ("name: u\nbase:\n  plant: {model: file, path: p.npz}\n  controllers: [lqr]\n"
            "  design: {Q: [1.0, 1.0], R: 1.0, gamma: 1.0}\n"
            "  uncertainty: [{parameter: A, entry: [x2, x1], relative: 0.1}]\n"
            "  monte_carlo: {realisations: 9}\n"
            "  simulation: {t_final: 0.2, dt: 0.01}\n"
            "space: {design.gamma: {uniform: [0.5, 2.0]}}\n"
            "objectives: [{minimize: {controller: lqr, variable: x1, metric: rms_error}}]\n"
            "robust: {realisations: 3, seed: 17}\n")
    (tmp_path / "u.yaml").write_text(text)
    tune = load_tune(tmp_path / "u.yaml")
    best = tune.best_data({"design.gamma": 1.5}, "pick")
    assert best["monte_carlo"] == {"realisations": 3} and best["seed"] == 17
    assert best["plant"]["path"] == str((tmp_path / "p.npz").resolve())
    assert tune.base_data["plant"]["path"] == "p.npz"


@pytest.mark.parametrize("data, path, value", [
    ({"a": {"b": [1, {"c": 2}]}}, "a.b.1.c", 2),
    ({"a": {"b": [1, 2]}}, "a.b.0", 1),
    ({"a": {"b": [1, 2]}}, "a.b.2", None),
    ({"a": {"b": [1, 2]}}, "a.b.x", None),
    ({"a": {"b": 3}}, "a.b.c", None),
    ({"a": 1}, "z", None),
])
def test_get_path(data, path, value):
    assert get_path(data, path) == value


def test_a_problem_after_set_is_blamed_on_the_key_that_set_it():
    keys = ["design.gamma", "design.R", "simulation"]
    assert _blame_set(("design", "gamma"), keys) == ("set", "design.gamma")
    assert _blame_set(("design", "R", 0), keys) == ("set", "design.R")   # inside it
    assert _blame_set(("simulation", "dt"), keys) == ("set", "simulation")
    assert _blame_set(("design",), keys) == ("set", "design.gamma")       # holding it
    assert _blame_set(("plant",), keys) == ("set",)
    assert _blame_set(("design", "Q"), ["design.Qx"]) == ("set",)


def test_the_metrics_and_units_of_a_target():
    msd, air = scenario("msd_track_cart3"), scenario("aircraft_throttle_only")
    assert _variable_metrics(msd, "cart3_pos")[0] == "rms_error"
    assert "chattering" in _variable_metrics(msd, "u1")
    assert "steady_rms_s" in _variable_metrics(msd, "total")
    assert _variable_metrics(msd, "s12") == ("reaching_time", "steady_rms_s", "rms_s")
    assert _variable_metrics(msd, "s0x") is None and _variable_metrics(msd, "x") is None
    for spec, variable, metric, unit in [
        (msd, "cart3_pos", "iae", "m s"), (msd, "cart3_vel", "iae", "m/s s"),
        (msd, "cart3_pos", "nrms_error", ""), (msd, "cart3_pos", "tracking_accuracy", ""),
        (msd, "cart3_pos", "rms_error", "m"), (msd, "u1", "chattering", "N/s"),
        (msd, "u1", "control_effort", "N"), (msd, "total", "control_effort", "N"),
        (msd, "total", "chattering", "N/s"), (msd, "s1", "reaching_time", "s"),
        (msd, "total", "iae", ""), (msd, "s1", "rms_s", ""),
        (air, "throttle", "chattering", "1/s"), (air, "elevator", "peak_input", "rad"),
        (air, "total", "control_effort", ""), (air, "q", "iae", "rad/s s"),
        (air, "theta", "iae", "rad s"),
    ]:
        assert _unit(spec, variable, metric) == unit, (variable, metric)
    plain = SpaceDim("x", "uniform", 1, 2)
    assert plain.probes() == [1.0, 2.0] and all(isinstance(v, float) for v in plain.probes())


def test_the_chosen_scenario_of_a_certain_base_drops_its_monte_carlo_set(tmp_path):
    # A base without uncertainty runs once: a monte_carlo block it carries is left out,
    # and every plant file it names (plant and design_plant) becomes an absolute path, so
    # best.yaml runs from anywhere.
    np.savez(tmp_path / "p.npz", A=[[0.0, 1.0], [-1.0, -1.0]], B=[[0.0], [1.0]])
    np.savez(tmp_path / "d.npz", A=[[0.0, 1.0], [-1.2, -1.0]], B=[[0.0], [1.0]])
    text = ("name: c\nbase:\n  plant: {model: file, path: p.npz}\n"
            "  design_plant: {model: file, path: d.npz}\n  controllers: [lqr]\n"
            "  design: {Q: [1.0, 1.0], R: 1.0, gamma: 1.0}\n"
            "  monte_carlo: {realisations: 9}\n"
            "  simulation: {t_final: 0.2, dt: 0.01}\n"
            "space: {design.gamma: {uniform: [0.5, 2.0]}}\n"
            "objectives: [{minimize: {controller: lqr, variable: x1, metric: rms_error}}]\n")
    (tmp_path / "c.yaml").write_text(text)
    tune = load_tune(tmp_path / "c.yaml")
    best = tune.best_data({"design.gamma": 1.5}, "pick")
    assert "monte_carlo" not in best and "monte_carlo" in tune.base_data
    assert best["plant"] == {"model": "file", "path": str((tmp_path / "p.npz").resolve())}
    assert best["design_plant"] == {"model": "file",
                                    "path": str((tmp_path / "d.npz").resolve())}
    # An absolute path is kept as written (not even resolved).
    (tmp_path / "sub").mkdir()
    absolute = str(tmp_path / "sub" / ".." / "p.npz")
    (tmp_path / "a.yaml").write_text(text.replace("path: p.npz", f"path: '{absolute}'"))
    assert load_tune(tmp_path / "a.yaml").best_data({}, "x")["plant"]["path"] == absolute
