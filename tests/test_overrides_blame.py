"""Overrides: with several ``--set`` of one field a problem is blamed on the one whose
value the scenario ends up with (the last that covers the field), and ``--set
list.N=VALUE`` replaces entry N of a list (it neither inserts nor appends)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

import smcsq
from smcsq.base.errors import InputError, Problem
from smcsq.cli.commands import app
from smcsq.files.config.overrides import (
    Override,
    apply_overrides,
    attribute,
    parse_override,
    parse_overrides,
)
from smcsq.files.config.paths import set_path
from smcsq.files.config.scenario import Scenario

from .conftest import small_yaml

runner = CliRunner()

SMALL = small_yaml(cart=3, t_final=1.0)


def validate(small, *sets):
    args = ["validate", str(small)]
    for s in sets:
        args += ["--set", s]
    return runner.invoke(app, args)


@pytest.mark.parametrize("sets, blamed, not_blamed", [
    # Both set gamma: the second value is the one in force, and the one that is bad.
    (("design.gamma=abc", "design.gamma=-2"), "--set design.gamma=-2: field 'design.gamma'",
     "design.gamma=abc"),
    (("design.gamma=5", "design.gamma=-2", "design.R=[1.0, 1.0]"),
     "--set design.gamma=-2: field 'design.gamma': gamma must be > 0", "design.gamma=5"),
    # A later override of the whole mapping replaces the earlier field: it is to blame.
    (("design.gamma=3", "design={Q: {track: cart3_pos}, R: [1.0, 1.0], gamma: -4.0}"),
     "--set design={Q: {track: cart3_pos}, R: [1.0, 1.0], gamma: -4.0}: field "
     "'design.gamma'", "design.gamma=3"),
    # A later override of another field of the mapping does not cover this one.
    (("design.gamma=-1", "design.R=[1.0, 1.0]"), "--set design.gamma=-1: field "
     "'design.gamma'", "--set design.R"),
])
def test_a_problem_is_blamed_on_the_override_in_force(small, sets, blamed, not_blamed):
    result = validate(small, *sets)
    assert result.exit_code == 2, result.output
    assert blamed in result.output, result.output
    assert not_blamed not in result.output, result.output
    assert "small.yaml:" not in result.output


def test_attribute_picks_the_last_override_that_covers_the_path():
    overrides = parse_overrides(["design.gamma=1", "design=2", "design.gamma=3",
                                 "controllers.0=lqr"])
    exc = InputError([Problem("bad gamma", ("design", "gamma"), 7),
                      Problem("bad R", ("design", "R"), 8),
                      Problem("bad law", ("controllers", 0, "law"), 9),
                      Problem("bad name", ("name",), 1)])
    out = attribute(exc, overrides)
    assert [(p.file, p.line) for p in out.problems] == [
        ("--set design.gamma=3", None), ("--set design=2", None),
        ("--set controllers.0=lqr", None), (None, 1)]


def test_setting_a_list_entry_replaces_it(small):
    data = {"controllers": ["pseudo_inverse", "squaring", "squaring_exact"]}
    set_path(data, "controllers.1", "lqr")
    assert data == {"controllers": ["pseudo_inverse", "lqr", "squaring_exact"]}
    set_path(data, "controllers.2", {"law": "squaring", "name": "s2"})
    assert data["controllers"] == ["pseudo_inverse", "lqr", {"law": "squaring", "name": "s2"}]
    nested = {"design": {"R": [10.0, 10.0]}}
    set_path(nested, "design.R.0", 1.0)
    assert nested == {"design": {"R": [1.0, 10.0]}}
    # Through the command line and the API.
    sc = smcsq.load(small, ["controllers.1=lqr", "design.R.1=2.5"])
    assert sc.controllers == ["pseudo_inverse", "lqr", "squaring_exact"]
    assert sc.resolved()["design"]["R"] == [10.0, 2.5]
    assert sc.spec.design.R.tolist() == [[10.0, 0.0], [0.0, 2.5]]
    result = validate(small, "controllers.0=lqr")
    assert result.exit_code == 0, result.output
    assert Override("x", 1, "x=1").label == "--set x=1"


def test_each_problem_of_an_override_is_its_own_and_all_are_reported():
    data = {"plant": {"model": "thesis_longitudinal"}, "controllers": ["squaring"],
            "design": {"Q": [1.0, 1.0, 1.0, 1.0], "R": [1.0, 1.0], "gamma": 2.0}}
    overrides = parse_overrides(["design.gamma=3", "plant.carts=5", "controllers.4=lqr",
                                 "design.R.7=1", "simulation.t_final=2"])
    with pytest.raises(InputError) as info:
        apply_overrides(data, overrides, Scenario, reserved={"design.gamma": "an axis"})
    problems = info.value.problems
    # Each problem is the override's: no field path, no file line, the override's label;
    # every bad override is reported, in order, and the good one is not.
    assert [(p.path, p.line, p.file) for p in problems] == [
        ((), None, "--set design.gamma=3"), ((), None, "--set plant.carts=5"),
        ((), None, "--set controllers.4=lqr"), ((), None, "--set design.R.7=1")]
    assert str(info.value).splitlines() == [
        "--set design.gamma=3: an axis",
        "--set plant.carts=5: plant: unknown key 'carts'; valid keys: model",
        "--set controllers.4=lqr: controllers has 1 entries; index 4 is out of range (0 to 0)",
        "--set design.R.7=1: design.R has 2 entries; index 7 is out of range (0 to 1)"]


def test_applying_overrides_copies_the_data_and_the_values():
    data = {"design": {"Q": [1.0, 1.0], "R": [1.0], "gamma": 2.0}, "plant": {"A": [[0.0]]}}
    (override,) = parse_overrides(["design={Q: [1.0, 1.0], R: [3.0, 4.0], gamma: 2.0}"])
    out = apply_overrides(data, [override], Scenario)
    out["design"]["R"][0] = 99.0
    out["plant"]["A"][0][0] = 99.0
    assert data == {"design": {"Q": [1.0, 1.0], "R": [1.0], "gamma": 2.0},
                    "plant": {"A": [[0.0]]}}
    assert override.value == {"Q": [1.0, 1.0], "R": [3.0, 4.0], "gamma": 2.0}


def test_parsing_overrides():
    (o,) = parse_overrides(["description=a=b"])  # only the first = separates
    assert (o.path, o.value, o.label) == ("description", "a=b", "--set description=a=b")
    (o,) = parse_overrides(["description="])
    assert o.value is None
    # A value of blanks only (a tab among them, which YAML itself would refuse as the
    # start of a token) is as empty: null.
    for blank in (" ", "\t", " \t "):
        (o,) = parse_overrides([f"description={blank}"])
        assert o.value is None and o.text == f"description={blank}"
    with pytest.raises(InputError) as info:
        parse_overrides(["controllers=[squaring", "design", "a=b: c: d", "name=\x07"])
    assert [p.file for p in info.value.problems] == [
        "--set controllers=[squaring", "--set", "--set a=b: c: d", "--set name=\x07"]
    messages = [p.message for p in info.value.problems]
    hint = "; quote strings that contain ': ' or start with [ or {"
    assert messages[0] == ("the value is not valid YAML (expected ',' or ']', but got "
                           "'<stream end>')" + hint)
    assert messages[2] == "the value is not valid YAML (mapping values are not allowed here)" + hint
    # A control character is refused by the one reader before YAML sees it, at its column.
    assert messages[3] == ("column 1: a control character (U+0007) is not allowed in a YAML "
                           "file (only printable text, tabs and line breaks)")


def test_api_overrides_with_a_bad_path_are_refused(small):
    with pytest.raises(InputError) as info:
        smcsq.load(small, {"design..gamma": 1.0})
    (problem,) = info.value.problems
    assert problem.file == "overrides" and problem.message.startswith(
        "'design..gamma' is not a field path")


def test_the_option_of_an_override_is_kept_for_its_label():
    """parse_override(text, option): the option the PATH=VALUE came with names it in its
    own problems and in the Override, whose label later problems are blamed on."""
    o = parse_override("design.gamma=30", "--vary")
    assert (o.path, o.value, o.option, o.label) == ("design.gamma", 30, "--vary",
                                                   "--vary design.gamma=30")
    with pytest.raises(InputError) as info:
        parse_override("controllers=[squaring", "--vary")
    assert info.value.problems[0].file == "--vary controllers=[squaring"


def test_a_long_override_is_cut_in_messages():
    """An override of up to 200 characters is shown whole; a longer one as its first
    120 characters and its length (a 4,400-digit value would fill the terminal)."""
    def label(text):
        with pytest.raises(InputError) as info:
            parse_overrides([text])
        return info.value.problems[0].file

    bad = "controllers=["  # not valid YAML however long
    whole = bad + "a" * (200 - len(bad))
    assert len(whole) == 200 and label(whole) == f"--set {whole}"
    cut = whole + "b"
    assert label(cut) == f"--set {cut[:120]}...(201 characters)"
    long = "design..gamma=" + "7" * 4400  # the path refused, the same label
    assert label(long) == f"--set {long[:120]}...(4,414 characters)"
