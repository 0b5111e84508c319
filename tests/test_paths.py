"""Dotted field paths (smcsq.files.config.paths): the path setter's results and messages,
the check of a path against the scenario schema -- the member of a tagged union chosen
by the document it will be set in -- and the "did you mean" suggestions, word for word."""

from __future__ import annotations

import pytest

from smcsq.files.config.paths import check_path, set_path, suggest, unknown_key
from smcsq.files.config.scenario import Scenario

AIRCRAFT = {"plant": {"model": "thesis_longitudinal"},
            "references": {"q": {"type": "constant", "value": 1.0}},
            "controllers": [{"law": "squaring"}]}
CHAIN = {"plant": {"model": "mass_spring_damper"}, "controllers": ["squaring"]}


@pytest.mark.parametrize("data, path, expected", [
    # The plant's model picks the union member: an aircraft has no carts, a chain has.
    (AIRCRAFT, "plant.carts", (1, "plant: unknown key 'carts'; valid keys: model")),
    (CHAIN, "plant.carts", None),
    (AIRCRAFT, "references.q.amplitude",
     (2, "references.q: unknown key 'amplitude'; valid keys: type, value")),
    (AIRCRAFT, "references.q.value", None),
    (AIRCRAFT, "references.0", (1, "references is a mapping; use a key, not the index 0")),
    (AIRCRAFT, "design.0", (1, "design is a mapping; use a key, not the index 0")),
    (AIRCRAFT, "controllers.name",
     (1, "controllers is a list; index it with a number, not 'name'")),
    (AIRCRAFT, "design.R.0.x", (3, "design.R.0 is a list; index it with a number, not 'x'")),
    (AIRCRAFT, "controllers.0.name", None),
    (AIRCRAFT, "controllers.1.reaching.eta", None),  # past the list's end: set_path says
    (AIRCRAFT, "controllers.0.reaching.etta",
     (3, "controllers.0.reaching: unknown key 'etta' (did you mean 'eta'?); valid keys: "
         "boundary_layer, eta, function")),
    (AIRCRAFT, "design.Q.trak", (2, "design.Q: unknown key 'trak' (did you mean 'track'?); "
                                    "valid keys: base, track, weight")),
    (AIRCRAFT, "design.gamma.0", (2, "design.gamma is a number; it has no field '0'")),
    (AIRCRAFT, "design.gamma.x", (2, "design.gamma is a number; it has no field 'x'")),
    (CHAIN, "plant.carts.x", (2, "plant.carts is an integer; it has no field 'x'")),
    (AIRCRAFT, "name.x", (1, "name is a string; it has no field 'x'")),
    (AIRCRAFT, "gust.enabled.x", (2, "gust.enabled is true or false; it has no field 'x'")),
    (AIRCRAFT, "gust.injection.x", (2, "gust.injection is a value; it has no field 'x'")),
    (AIRCRAFT, "desing.gamma", (0, "the scenario: " + unknown_key("desing", sorted(
        Scenario.model_fields)))),
])
def test_check_path(data, path, expected):
    assert check_path(Scenario, path, data) == expected


@pytest.mark.parametrize("key, allowed, expected", [
    ("tf", ["dt", "t_final"], "t_final"),        # a synonym of another tool
    ("TF", ["dt", "t_final"], "t_final"),        # in any case
    ("tf", ["dt", "max_step"], None),            # a synonym not valid here: nothing
    ("gama", ["gamma", "design"], "gamma"),      # close in spelling
    ("GAMMA", ["gamma", "design"], "gamma"),     # the same but for case
    ("zzz", ["gamma", "design"], None),
])
def test_suggest(key, allowed, expected):
    assert suggest(key, allowed) == expected


def test_unknown_key_messages():
    assert unknown_key("gama", ["gamma", "R"]) == ("unknown key 'gama' (did you mean "
                                                    "'gamma'?); valid keys: R, gamma")
    assert unknown_key("zzz", ["gamma", "R"]) == "unknown key 'zzz'; valid keys: R, gamma"


def test_set_path_sets_through_mappings_and_lists():
    data = {"controllers": [{"law": "lqr"}, {"law": "squaring"}], "design": None}
    set_path(data, "controllers.1.name", "s")
    set_path(data, "design.R.x", 1.0)  # a missing (or null) mapping is created
    assert data == {"controllers": [{"law": "lqr"}, {"law": "squaring", "name": "s"}],
                    "design": {"R": {"x": 1.0}}}


@pytest.mark.parametrize("data, path, message", [
    ({"a": {"b": [1]}}, "a.b.1", "a.b has 1 entries; index 1 is out of range (0 to 0)"),
    ({"a": {"b": [1]}}, "a.b.x", "a.b is a list; index it with a number, not 'x'"),
    ({"a": {"b": 3}}, "a.b.c", "a.b is a value (3), not a mapping or list"),
    ({"a": [[1, 2]]}, "a.0.2", "a.0 has 2 entries; index 2 is out of range (0 to 1)"),
])
def test_set_path_messages(data, path, message):
    with pytest.raises(ValueError) as info:
        set_path(data, path, 0)
    assert str(info.value) == message
    with pytest.raises(ValueError, match=r"^<scenario> is a value"):
        set_path(5, "a", 0)  # type: ignore[arg-type]
