"""What the plant constructors make of their input (smcsq.models.plants): every check of
matrix_plant with the field it names and its text, the defaults, the conversion of
python-control systems, a plant written back as a scenario entry, and the labels and
edges of the chain and the aircraft."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from smcsq.base.errors import InputError
from smcsq.models import plants

EYE2, B2 = np.eye(2), [[0.0], [1.0]]


def refused(call, field, message):
    with pytest.raises(InputError) as info:
        call()
    (p,) = info.value.problems
    assert (".".join(map(str, p.path)), p.message) == (field, message)


@pytest.mark.parametrize("kwargs, field, message", [
    ({"A": [[1.0, 2.0]], "B": [[1.0]]}, "plant.A",
     "A must be a non-empty square matrix, got shape (1, 2)"),
    ({"A": np.zeros((0, 0)), "B": np.zeros((0, 1))}, "plant.A",
     "A must be a non-empty square matrix, got shape (0, 0)"),
    ({"A": [1.0, 2.0], "B": [[1.0]]}, "plant.A",
     "A must be a non-empty square matrix, got shape (2,)"),
    ({"A": EYE2, "B": [[1.0], [1.0], [1.0]]}, "plant.B",
     "B must have 2 rows (one per state) and at least one column, got shape (3, 1)"),
    ({"A": EYE2, "B": np.zeros((2, 0))}, "plant.B",
     "B must have 2 rows (one per state) and at least one column, got shape (2, 0)"),
    ({"A": np.eye(401), "B": np.ones((401, 1))}, "plant.A",
     "the plant has 401 states; at most 400 are supported (the LQR design and the "
     "stabilisability checks take minutes beyond)"),
    ({"A": EYE2, "B": np.ones((2, 3))}, "plant.B",
     "B has 3 columns for 2 states: at most as many inputs as states"),
    ({"A": [[np.nan, 0.0], [0.0, 1.0]], "B": B2}, "plant.A", "A has non-finite entries"),
    ({"A": EYE2, "B": [[np.inf], [1.0]]}, "plant.B", "B has non-finite entries"),
    ({"A": [[2e12, 0.0], [0.0, 1.0]], "B": B2}, "plant.A",
     "A has an entry of magnitude 2e+12, beyond 1e+12: the design's matrix functions do "
     "not resolve such a plant (rescale its units)"),
    ({"A": EYE2, "B": [[0.0], [-2e12]]}, "plant.B",
     "B has an entry of magnitude 2e+12, beyond 1e+12: the design's matrix functions do "
     "not resolve such a plant (rescale its units)"),
    ({"A": EYE2, "B": B2, "C": [[1.0, 0.0, 0.0]]}, "plant.C",
     "C must be a finite matrix with 2 columns, got shape (1, 3)"),
    ({"A": EYE2, "B": B2, "C": [1.0, 0.0]}, "plant.C",
     "C must be a finite matrix with 2 columns, got shape (2,)"),
    ({"A": EYE2, "B": B2, "C": [[np.nan, 0.0]]}, "plant.C",
     "C must be a finite matrix with 2 columns, got shape (1, 2)"),
    ({"A": EYE2, "B": B2, "state_names": ["a"]}, "plant.state_names",
     "state_names needs 2 entries, got 1"),
    ({"A": EYE2, "B": B2, "input_names": ["a", "b"]}, "plant.input_names",
     "input_names needs 1 entries, got 2"),
    ({"A": EYE2, "B": B2, "state_units": ["m"]}, "plant.state_units",
     "state_units needs 2 entries, got 1"),
    ({"A": EYE2, "B": B2, "input_units": []}, "plant.input_units",
     "input_units needs 1 entries, got 0"),
    ({"A": EYE2, "B": B2, "state_names": ["a", "a"]}, "plant.state_names",
     "state_names must be unique, got ['a', 'a']"),
    ({"A": EYE2, "B": np.eye(2), "input_names": ["u", "u"]}, "plant.input_names",
     "input_names must be unique, got ['u', 'u']"),
    ({"A": EYE2, "B": B2, "state_names": ["total", "s12"]}, "plant.state_names",
     "state_names ['total', 's12'] are not usable: names start with a letter and hold "
     "letters, digits and _ (they are keys of dotted paths); 'total' and s1, s2, .. are "
     "the metrics' own variables (summed rows, sliding variable)"),
    ({"A": EYE2, "B": B2, "input_names": ["1u"]}, "plant.input_names",
     "input_names ['1u'] are not usable: names start with a letter and hold letters, "
     "digits and _ (they are keys of dotted paths); 'total' and s1, s2, .. are the "
     "metrics' own variables (summed rows, sliding variable)"),
    ({"A": EYE2, "B": B2, "state_names": ["x", "u1"]}, "plant.input_names",
     "a state and an input share the name(s) ['u1']: metrics would mix them"),
    ({"A": EYE2, "B": B2, "airdata": {"airspeed": "x1", "flight_path": "x2", "pitch": "x2"}},
     "plant.trim_airspeed", "airdata needs trim_airspeed > 0 (ft/s)"),
    ({"A": EYE2, "B": B2, "airdata": {"airspeed": "x1", "flight_path": "x2", "pitch": "x2"},
      "trim_airspeed": 0.0}, "plant.trim_airspeed", "airdata needs trim_airspeed > 0 (ft/s)"),
    ({"A": "abc", "B": B2}, "plant.A", "A must hold real numbers, got <U3 data ('U')"),
    ({"A": EYE2, "B": [[1j], [0.0]]}, "plant.B", "B has complex entries; a plant is real"),
    ({"A": EYE2, "B": B2, "C": [[0.0, 2j]]}, "plant.C", "C has complex entries; a plant is real"),
    ({"A": EYE2, "B": B2, "C": [["a", "b"]]}, "plant.C",
     "C must hold real numbers, got <U1 data ('U')"),
])
def test_matrix_plant_refuses_with_field_and_text(kwargs, field, message):
    refused(lambda: plants.matrix_plant(**kwargs), field, message)


def test_airdata_naming_a_missing_state_is_refused():
    with pytest.raises(InputError) as info:
        plants.matrix_plant(EYE2, B2, trim_airspeed=500.0, airdata={
            "airspeed": "x1", "flight_path": "x2", "pitch": "x9"})
    (p,) = info.value.problems
    assert p.path == ("plant", "airdata")
    assert p.message.startswith("airdata names a state that does not exist (")
    assert p.message.endswith("); states: ['x1', 'x2']")


def test_matrix_plant_accepts_the_edges_and_fills_the_defaults():
    # Entries of exactly 1e12 and as many inputs as states are allowed; a 1-D B is a
    # column; integer, boolean and complex-with-zero-imaginary matrices are real ones.
    p = plants.matrix_plant([[1e12, 0], [0, True]], np.array([1 + 0j, 2 + 0j]))
    assert p.A.dtype == p.B.dtype == np.float64
    assert p.A.tolist() == [[1e12, 0.0], [0.0, 1.0]] and p.B.tolist() == [[1.0], [2.0]]
    assert (p.name, p.state_names, p.input_names, p.state_units, p.input_units) == (
        "inline", ("x1", "x2"), ("u1",), ("", ""), ("",))
    assert p.C is None and p.airdata is None
    square = plants.matrix_plant(EYE2, np.eye(2), C=[[1, 0]], name="sq")
    assert square.m == 2 and square.C.tolist() == [[1.0, 0.0]] and square.name == "sq"
    assert plants.matrix_plant([[0.0]], [[1.0]]).n == 1  # one state is a plant too
    # The largest plant supported: 400 states (the 200-cart chain).
    assert plants.matrix_plant(np.eye(400), np.ones((400, 1))).n == 400
    air = plants.matrix_plant(np.eye(3), np.ones((3, 1)), state_names=["V", "g", "th"],
                              airdata={"airspeed": "V", "flight_path": "g", "pitch": "th"},
                              trim_airspeed=0.5)
    assert air.airdata == plants.AirData(0, 1, 2, 0.5)


def test_a_plant_written_as_a_scenario_entry_reads_back_the_same():
    p = plants.matrix_plant(np.eye(3), np.ones((3, 1)), C=np.eye(3)[:1],
                            state_names=["V", "g", "th"], state_units=["ft/s", "rad", "rad"],
                            input_names=["e"], input_units=["rad"],
                            airdata={"airspeed": "V", "flight_path": "g", "pitch": "th"},
                            trim_airspeed=502.0)
    data = p.to_data()
    assert data == {"model": "matrix", "A": np.eye(3).tolist(), "B": [[1.0]] * 3,
                    "state_names": ["V", "g", "th"], "input_names": ["e"],
                    "state_units": ["ft/s", "rad", "rad"], "input_units": ["rad"],
                    "C": [[1.0, 0.0, 0.0]],
                    "airdata": {"airspeed": "V", "flight_path": "g", "pitch": "th"},
                    "trim_airspeed": 502.0}
    back = plants.matrix_plant(**{k: v for k, v in data.items() if k != "model"})
    assert back.to_data() == data
    plain = plants.matrix_plant(EYE2, B2).to_data()
    assert "C" not in plain and "airdata" not in plain and "trim_airspeed" not in plain


def test_state_space_systems_become_plants():
    import control

    sys = control.ss(EYE2, B2, [[1.0, 0.0]], 0.0, states=["p", "v"], inputs=["f"])
    p = plants.Plant.from_ss(sys, state_units=["m", "m/s"], input_units=["N"], name="cart")
    assert (p.name, p.state_names, p.input_names, p.state_units, p.input_units) == (
        "cart", ("p", "v"), ("f",), ("m", "m/s"), ("N",))
    assert p.C.tolist() == [[1.0, 0.0]]
    # python-control's default labels become smcsq's; given names win over the system's.
    p = plants.from_state_space(control.ss(EYE2, B2, np.zeros((0, 2)), np.zeros((0, 1))))
    assert (p.name, p.state_names, p.input_names, p.C) == ("state_space", ("x1", "x2"),
                                                            ("u1",), None)
    p = plants.Plant.from_ss(sys, state_names=["a", "b"], input_names=["c"])
    assert (p.state_names, p.input_names, p.name) == (("a", "b"), ("c",), "state_space")
    # Any object with A and B does; without labels or C the defaults.
    p = plants.from_state_space(SimpleNamespace(A=EYE2, B=B2))
    assert (p.state_names, p.input_names, p.C) == (("x1", "x2"), ("u1",), None)
    p = plants.from_state_space(SimpleNamespace(A=EYE2, B=B2, dt=None, D=np.zeros((1, 1)),
                                                C=[[0.0, 1.0]]))
    assert p.C.tolist() == [[0.0, 1.0]]
    refused(lambda: plants.from_state_space(SimpleNamespace(A=EYE2)), "plant",
            "a plant needs matrices A and B; SimpleNamespace has no B")
    refused(lambda: plants.from_state_space(control.ss(EYE2, B2, np.eye(2), 0.0, dt=0.1)),
            "plant", "the system is discrete-time (dt = 0.1); smcsq needs a continuous-time "
                     "plant (control.d2c, or build it with dt=0)")
    refused(lambda: plants.from_state_space(SimpleNamespace(A=EYE2, B=B2, dt=True)),
            "plant", "the system is discrete-time (dt = True); smcsq needs a continuous-time "
                     "plant (control.d2c, or build it with dt=0)")
    refused(lambda: plants.from_state_space(SimpleNamespace(A=EYE2, B=B2, D=[[1]])),
            "plant", "D must be zero: the laws are state feedback on xdot = A x + B u, "
                     "where a feed-through has no place")
    p = plants.from_state_space(SimpleNamespace(A=EYE2, B=B2, dt=False, D=[[0]]))
    assert p.n == 2


def test_chain_labels_and_edges():
    p = plants.mass_spring_damper(carts=2, actuated=[2], mass=[1.0, 2.0], stiffness=1e12)
    assert p.name == "mass_spring_damper"
    assert p.state_names == ("cart1_pos", "cart2_pos", "cart1_vel", "cart2_vel")
    assert p.state_units == ("m", "m", "m/s", "m/s")
    assert (p.input_names, p.input_units) == (("u1",), ("N",))
    assert p.description == "2-cart mass-spring-damper, forces on carts [2]"
    assert np.abs(p.A).max() == 1e12  # exactly at the limit: accepted
    assert p.B.tolist() == [[0.0], [0.0], [0.0], [0.5]]
    q = plants.mass_spring_damper(carts=3, actuated=[3, 1], stiffness=[0.0, 1.0],
                                  damping=0.0)
    assert q.input_names == ("u1", "u2") and q.B[5, 0] == 1.0 and q.B[3, 1] == 1.0
    assert q.A[3, 0] == 0.0 and q.A[4, 1] == -1.0  # a zero stiffness: a cut link
    for kwargs, field, message in [
        ({"carts": 1}, "plant.carts", "carts must be >= 2, got 1"),
        ({"mass": 0.0}, "plant.mass", "every mass must be > 0, got [0.0, 0.0, 0.0, 0.0]"),
        ({"mass": [1.0, 2.0]}, "plant.mass", "mass needs one value or a list of 4, got 2"),
        ({"stiffness": -1.0}, "plant.stiffness",
         "stiffness must be finite and >= 0, got [-1.0, -1.0, -1.0]"),
        ({"damping": [0.1, np.inf, 0.1]}, "plant.damping",
         "damping must be finite and >= 0, got [0.1, inf, 0.1]"),
        ({"stiffness": 2e12, "carts": 2, "actuated": [1]}, "plant.mass",
         "mass, stiffness and damping give A an entry of magnitude 2e+12, beyond 1e+12: the "
         "design's matrix functions do not resolve such a plant (rescale the units)"),
    ]:
        refused(lambda kwargs=kwargs: plants.mass_spring_damper(**kwargs), field, message)


def test_aircraft_labels():
    for variant, source in (("thesis_longitudinal", "thesis eq. 133"),
                            ("f16_longitudinal", "F-16 tables")):
        p = plants.longitudinal_aircraft(variant)
        assert p.name == variant
        assert p.description == ("Stevens & Lewis F-16 A (502 ft/s, sea level) in [V_t, "
                                 f"gamma_fp, q, theta] with B from {source}")
        assert p.airdata == plants.AirData(0, 1, 3, 502.0)
        assert (p.state_names, p.state_units, p.input_names, p.input_units) == (
            ("V_t", "gamma_fp", "q", "theta"), ("ft/s", "rad", "rad/s", "rad"),
            ("elevator", "throttle"), ("rad", "1"))
    # Without a variant, the thesis's aircraft.
    default, thesis = plants.longitudinal_aircraft(), plants.longitudinal_aircraft(
        "thesis_longitudinal")
    assert default.name == "thesis_longitudinal"
    assert np.array_equal(default.B, thesis.B) and np.array_equal(default.A, thesis.A)
    refused(lambda: plants.longitudinal_aircraft("f15"), "plant.model",
            "unknown aircraft variant 'f15'; valid: thesis_longitudinal, f16_longitudinal")
