"""The parts of a tune file's loading (smcsq.files.config.tune) that mutation testing
found unchecked: a space dimension inside another (the problem, its field and line, and
that the space is then not probed), every bad constraint reported and within_limits
after another constraint, the line of a within_limits without limited inputs, the nsga2
population size, the units of unitless variables, and the base values a dimension takes
exactly at its bounds, between integers or as text among its choices."""

from __future__ import annotations

import dataclasses

import pytest

from smcsq.base.errors import InputError, Problem
from smcsq.files.config.tune import SpaceDim, _dimensions, _read_tune, _unit, load_tune
from smcsq.models import plants

from .conftest import scenario
from .test_tune_file import MIN, SPACE, TUNE, load


def _line_of(text: str, needle: str) -> int:
    """1-based line of the first line of ``text`` containing ``needle``."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_a_dimension_inside_another_is_one_problem_at_its_own_line(tmp_path):
    space = "  design.R: {choice: [1.0]}\n  design.gamma: {uniform: [5.0, 50.0]}\n" \
            "  design.R.0: {int: [1, 20]}\n"
    text = TUNE.format(space=space, objectives=MIN, extra="", constraints="  []\n")
    (tmp_path / "t.yaml").write_text(text)
    source, model, _ = _read_tune(tmp_path / "t.yaml")
    problems: list[Problem] = []
    dims, overlap = _dimensions(model, source, problems)
    assert [d.path for d in dims] == ["design.R", "design.gamma", "design.R.0"]
    assert overlap is True
    assert problems == [Problem(
        "'design.R.0' lies inside 'design.R'; a value can be searched at one of them only",
        ("space", "design.R.0"), _line_of(text, "design.R.0:"))]
    # load_tune reports it alone: the space is not probed while one value has two paths.
    with pytest.raises(InputError) as err:
        load_tune(tmp_path / "t.yaml")
    assert err.value.problems == problems


def test_dimensions_side_by_side_do_not_overlap(tmp_path):
    # design.R.0 and design.R.1 share a prefix, neither lies inside the other.
    space = SPACE + "  design.R.1: {int: [1, 20]}\n"
    text = TUNE.format(space=space, objectives=MIN, extra="", constraints="  []\n")
    (tmp_path / "t.yaml").write_text(text)
    source, model, _ = _read_tune(tmp_path / "t.yaml")
    problems: list[Problem] = []
    dims, overlap = _dimensions(model, source, problems)
    assert len(dims) == 5 and overlap is False and problems == []


def test_every_bad_constraint_is_reported(tmp_path):
    bad = ("  - {controller: nope, variable: u1, metric: peak_input, max: 1.0}\n"
           "  - {controller: squaring, variable: u1, metric: rms_error, max: 1.0}\n")
    with pytest.raises(InputError) as err:
        load(tmp_path, constraints=bad)
    assert [p.path for p in err.value.problems if p.path[0] == "constraints"] == [
        ("constraints", 0, "controller"), ("constraints", 1, "metric")]


def test_within_limits_after_another_constraint_keeps_both(tmp_path):
    tune = load(tmp_path, constraints=(
        "  - {controller: squaring, variable: total, metric: control_effort, max: 9.0}\n"
        "  - {controller: squaring, within_limits: true}\n"))
    assert [(t.key, t.bound_kind, t.bound) for t in tune.constraints] == [
        (("squaring", "total", "control_effort"), "max", 9.0),
        (("squaring", "u1", "peak_input"), "max", 3.0),
        (("squaring", "u2", "peak_input"), "max", 6.0)]


def test_within_limits_without_limited_inputs_names_its_own_line(tmp_path):
    text = TUNE.format(space=SPACE, objectives=MIN, extra="", constraints=(
        "  - controller: squaring\n    within_limits: true\n")).replace(
        "  actuators: {u1: {limits: [-3.0, 10.0]}, u2: {limits: [-8.0, 6.0]}}\n", "")
    (tmp_path / "t.yaml").write_text(text)
    with pytest.raises(InputError) as err:
        load_tune(tmp_path / "t.yaml")
    assert [(p.message, p.path, p.line) for p in err.value.problems] == [
        ("within_limits: no input of the base scenario has position limits",
         ("constraints", 0, "within_limits"), _line_of(text, "within_limits: true"))]
    assert _line_of(text, "within_limits: true") != _line_of(text, "- controller: squaring")


def test_the_nsga2_population_size_reaches_the_sampler(tmp_path):
    tune = load(tmp_path, extra="sampler: {type: nsga2, population_size: 12}\n")
    assert (tune.sampler, tune.sampler_options) == ("nsga2", {"population_size": 12})


def test_the_units_of_unitless_states_and_inputs():
    # A matrix plant names no units: iae is in seconds, chattering per second.
    msd = scenario("msd_track_cart3")
    spec = dataclasses.replace(msd, plant=plants.matrix_plant([[0.0, 1.0], [-1.0, -1.0]],
                                                              [[0.0], [1.0]]))
    assert _unit(spec, "x1", "iae") == "s"
    assert _unit(spec, "x1", "rms_error") == ""
    assert _unit(spec, "u1", "chattering") == "1/s"
    assert _unit(spec, "total", "chattering") == "1/s"
    assert _unit(spec, "u1", "peak_input") == ""


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    return load(tmp_path_factory.mktemp("base"))


@pytest.mark.parametrize("dim, value, expected", [
    (SpaceDim("p", "uniform", 1.0, 2.0), 1, 1.0),        # at the lower bound, an int
    (SpaceDim("p", "log_uniform", 1.0, 2.0), 2.0, 2.0),  # at the upper bound
    (SpaceDim("p", "uniform", 1.0, 2.0), 1.5, 1.5),      # not an integer: fine for a float
    (SpaceDim("p", "int", 1, 20), 20, 20),
    (SpaceDim("p", "int", 1, 20), 2.5, None),            # between integers
    (SpaceDim("p", "int", 1, 20), 0, None),
    (SpaceDim("p", "uniform", 1.0, 2.0), 2.5, None),
    (SpaceDim("p", "choice", choices=("sine", "cosine")), "sine", "sine"),  # text, kept
    (SpaceDim("p", "choice", choices=(1, 2)), 2, 2),
])
def test_the_base_value_of_a_dimension(loaded, dim, value, expected):
    tune = dataclasses.replace(loaded, dims=(dim,), base_data={"p": value})
    params = tune.base_params()
    if expected is None:
        assert params is None
    else:
        assert params == {"p": expected}
        assert type(params["p"]) is type(expected)
