"""Where a draw lands and what is checked: entries of A and B at their (row, column),
the physical checks on the value applied to the chain (not the raw draw), and the
parameter values recorded for each realisation -- against the nominal plant and the
chain's closed form (cart i's acceleration row: k/m_i, b/m_i)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smcsq.base.errors import InputError
from smcsq.base.spec import Distribution, UncertainParameter
from smcsq.files.config import Source, scenario_from_data
from smcsq.studies import uncertainty

MSD = {"name": "u", "plant": {"model": "mass_spring_damper"},
       "controllers": ["squaring"],
       "design": {"Q": {"track": "cart3_pos", "weight": 1.0e9}, "R": [10.0, 10.0],
                  "gamma": 20.0},
       "simulation": {"t_final": 1.0, "dt": 0.01}}


def spec_with(*parameters):
    return scenario_from_data(Source({**MSD, "uncertainty": list(parameters)}, "u.yaml",
                                     {})).spec


def realised(spec, seed=3):
    draws = uncertainty.draw(spec.uncertainty, uncertainty.plant_generator(seed))
    drawn, values = uncertainty.realise(spec, draws)
    return draws, drawn, values


def only_changed(matrix, nominal, where):
    """The entries of ``matrix`` that differ from ``nominal`` are exactly ``where``."""
    changed = {tuple(int(i) for i in ij) for ij in np.argwhere(matrix != nominal)}
    assert changed == set(where), changed


def test_entries_of_a_and_b_land_at_their_row_and_column():
    # cart2_vel is state 5, cart1_pos state 0: A[5, 0] = k/m2 = 36, and A[0, 5] = 0 is
    # its transpose; cart4_vel is state 7 and u2 input 1: B[7, 1] = 1/m4 = 1.
    spec = spec_with(
        {"parameter": "A", "entry": ["cart2_vel", "cart1_pos"], "uniform": [1.0, 2.0],
         "apply": "add"},
        {"parameter": "B", "entry": ["cart4_vel", "u2"], "uniform": [0.5, 0.9],
         "apply": "multiply"},
        {"parameter": "A", "entries": [[1, 6], ["cart3_vel", "cart4_vel"]],
         "uniform": [-3.0, -2.0], "apply": "value"})
    A0, B0 = spec.plant.A, spec.plant.B
    assert A0[5, 0] == 36.0 and A0[0, 5] == 0.0 and B0[7, 1] == 1.0
    draws, drawn, values = realised(spec)
    A, B = drawn.plant.A, drawn.plant.B
    assert A[5, 0] == 36.0 + draws[0]
    assert B[7, 1] == draws[1]
    assert A[1, 6] == draws[2] and A[6, 7] == draws[3]
    only_changed(A, A0, {(5, 0), (1, 6), (6, 7)})
    only_changed(B, B0, {(7, 1)})
    assert values.tolist() == [A[5, 0], B[7, 1], A[1, 6], A[6, 7]]
    assert spec.uncertainty.labels == ("A[cart2_vel,cart1_pos]", "B[cart4_vel,u2]",
                                       "A[cart2_pos,cart3_vel]", "A[cart3_vel,cart4_vel]")


def test_a_b_entry_on_a_column_of_its_own_is_not_taken_for_an_a_entry():
    # B is 8 x 2: an entry in its second column must not be read as A[?, 1].
    spec = spec_with({"parameter": "B", "entry": ["cart1_vel", "u2"], "uniform": [0.2, 0.3],
                      "apply": "add"})
    draws, drawn, _ = realised(spec)
    only_changed(drawn.plant.B, spec.plant.B, {(4, 1)})
    assert drawn.plant.B[4, 1] == draws[0]  # 0 nominal: cart 1 has no u2
    np.testing.assert_array_equal(drawn.plant.A, spec.plant.A)


def test_the_physical_check_looks_at_the_value_applied_not_the_draw():
    # A draw of about -0.3 kg added to cart 2's 1 kg leaves 0.7 kg: physical, accepted,
    # although the draw itself is negative; likewise an effectiveness of 1 - 0.3.
    spec = spec_with(
        {"parameter": "mass", "index": 2, "normal": {"mean": -0.3, "std": 0.01},
         "apply": "add"},
        {"parameter": "effectiveness", "input": "u1", "normal": {"mean": -0.3, "std": 0.01},
         "apply": "add"})
    draws, drawn, values = realised(spec)
    assert np.all(draws < 0)
    m2 = 1.0 + draws[0]
    assert values[0] == m2 and values[1] == 1.0 + draws[1]
    # Cart 2 hangs between links 1 and 2 (36 N/m, 0.6 N s/m each).
    A = drawn.plant.A
    assert A[5, 0] == pytest.approx(36.0 / m2, rel=1e-12)
    assert A[5, 1] == pytest.approx(-72.0 / m2, rel=1e-12)
    assert A[5, 5] == pytest.approx(-1.2 / m2, rel=1e-12)
    assert drawn.actuators[0].effectiveness == 1.0 + draws[1]
    assert drawn.actuators[1] == spec.actuators[1]


@pytest.mark.parametrize("target, index, nominal, apply, low, high", [
    ("mass", (1,), 1.0, "add", -1.5, -1.2),          # 1 + d < 0
    ("mass", (1,), 1.0, "add", -1.0, -1.0),          # 1 + d = 0: a mass must be > 0
    ("stiffness", (0,), 36.0, "add", -40.0, -37.0),  # 36 + d < 0
    ("damping", (0,), 0.6, "multiply", -2.0, -1.0),  # 0.6 d < 0
    ("effectiveness", (0,), 1.0, "add", -1.5, -1.2),
])
def test_a_draw_that_makes_the_applied_value_unphysical_is_refused(target, index, nominal,
                                                                   apply, low, high):
    # The scenario check refuses such distributions before a run; realise checks each
    # draw itself as well (here a parameter built past the scenario check).
    spec = spec_with({"parameter": "mass", "relative": 0.0})
    p = UncertainParameter(target=target, indices=index, distribution=Distribution(
        "uniform", low, high), apply=apply, labels=("x",))
    spec = dataclasses.replace(spec, uncertainty=dataclasses.replace(spec.uncertainty,
                                                                     parameters=(p,)))
    with pytest.raises(InputError, match=f"a draw gave {target} .*which is not physical"):
        uncertainty.realise(spec, np.array([low]))


def test_a_monte_carlo_records_each_realisations_applied_values(tmp_path):
    from smcsq.studies.montecarlo import run_monte_carlo

    spec = spec_with({"parameter": "A", "entry": ["cart2_vel", "cart1_pos"],
                      "uniform": [1.0, 2.0], "apply": "add"},
                     {"parameter": "mass", "index": 4, "uniform": [-0.2, -0.1],
                      "apply": "add"})
    spec = dataclasses.replace(spec, simulation=dataclasses.replace(spec.simulation,
                                                                    t_final=0.2))
    mc = run_monte_carlo(dataclasses.replace(spec, seed=5), 2, jobs=1)
    assert len(mc.draws) == 4  # 2 realisations x 2 parameters
    for realisation, seed, parameter, draw, value in mc.draws:
        draws = uncertainty.draw(spec.uncertainty, uncertainty.plant_generator(seed))
        k = spec.uncertainty.labels.index(parameter)
        assert draw == draws[k]
        assert value == (36.0 + draws[0] if k == 0 else 1.0 + draws[1]), (realisation,
                                                                         parameter)


def test_a_parameter_at_its_inclusive_bound_is_physical():
    # A stiffness, a damping and an effectiveness of exactly 0 are physical (a cut link, a
    # lost surface); a mass of 0 is not (test above).
    for target, index in (("stiffness", (1,)), ("damping", (2,)), ("effectiveness", (1,))):
        spec = spec_with({"parameter": "mass", "relative": 0.0})
        p = UncertainParameter(target=target, indices=index, distribution=Distribution(
            "uniform", 0.0, 0.0), apply="value", labels=("x",))
        spec = dataclasses.replace(spec, uncertainty=dataclasses.replace(spec.uncertainty,
                                                                         parameters=(p,)))
        _, values = uncertainty.realise(spec, np.array([0.0]))
        assert values.tolist() == [0.0], target


def test_each_index_of_a_parameter_gets_its_own_draw():
    spec = spec_with({"parameter": "mass", "index": [1, 3], "uniform": [0.5, 0.9]},
                     {"parameter": "stiffness", "index": [1, 3], "uniform": [10.0, 20.0],
                      "apply": "value"})
    draws, drawn, values = realised(spec)
    m1, m3, k1, k3 = draws
    assert m1 != m3 and k1 != k3
    A = drawn.plant.A
    assert A[4, 0] == pytest.approx(-k1 / m1, rel=1e-12)          # cart 1: link 1
    assert A[6, 2] == pytest.approx(-(36.0 + k3) / m3, rel=1e-12)  # cart 3: links 2, 3
    assert A[7, 3] == pytest.approx(-k3, rel=1e-12)                # cart 4 (1 kg): link 3
    assert values.tolist() == [m1, m3, k1, k3]


def test_a_shared_draw_sets_every_index_to_the_same_value():
    spec = spec_with(
        {"parameter": "mass", "index": [1, 3], "uniform": [0.5, 0.9], "shared": True},
        {"parameter": "A", "entries": [["cart2_vel", "cart1_pos"], ["cart3_vel", "cart4_pos"]],
         "uniform": [1.0, 2.0], "apply": "add", "shared": True},
        {"parameter": "effectiveness", "uniform": [0.3, 0.6], "shared": True})
    assert spec.uncertainty.labels == ("mass[cart1]+mass[cart3]",
                                       "A[cart2_vel,cart1_pos]+A[cart3_vel,cart4_pos]",
                                       "effectiveness[u1]+effectiveness[u2]")
    draws, drawn, values = realised(spec)
    assert draws.size == 3
    m, a, e = draws
    A = drawn.plant.A
    # Cart 1 (one link) and cart 3 (two links) of mass m; A[6, 3] = k/m3 is shifted by a.
    assert A[4, 0] == pytest.approx(-36.0 / m, rel=1e-12)
    assert A[6, 2] == pytest.approx(-72.0 / m, rel=1e-12)
    assert A[5, 0] == 36.0 + a and A[6, 3] == pytest.approx(36.0 / m + a, rel=1e-12)
    assert [act.effectiveness for act in drawn.actuators] == [e, e]
    assert values.tolist() == [m, A[5, 0], e]


@pytest.mark.parametrize("target, index, rows", [
    # Link 2 joins carts 2 and 3: their rows 5 and 6 in the position (stiffness) or the
    # velocity (damping) columns 1 and 2 change, nothing else.
    ("stiffness", 2, {(5, 1), (5, 2), (6, 1), (6, 2)}),
    ("damping", 2, {(5, 5), (5, 6), (6, 5), (6, 6)}),
])
def test_a_drawn_link_alone_rebuilds_the_chain(target, index, rows):
    spec = spec_with({"parameter": target, "index": index, "uniform": [0.1, 0.2],
                      "apply": "value"})
    draws, drawn, _ = realised(spec)
    only_changed(drawn.plant.A, spec.plant.A, rows)
    v, (k, b) = draws[0], (36.0, 0.6)
    off = (5, 2) if target == "stiffness" else (5, 6)
    diag = (5, 1) if target == "stiffness" else (5, 5)
    nominal = k if target == "stiffness" else b
    assert drawn.plant.A[off] == pytest.approx(v, rel=1e-12)  # between carts 2 and 3, 1 kg
    assert drawn.plant.A[diag] == pytest.approx(-(nominal + v), rel=1e-12)


def test_a_matrix_entry_of_a_plant_that_is_no_chain():
    data = {"name": "air", "plant": {"model": "thesis_longitudinal"},
            "controllers": ["squaring"],
            "design": {"Q": {"track": "gamma_fp"}, "R": [0.01, 1000.0], "gamma": 20.0},
            "uncertainty": [{"parameter": "A", "entry": ["q", "theta"], "uniform": [1.0, 2.0],
                             "apply": "multiply"}],
            "simulation": {"t_final": 1.0, "dt": 0.01}}
    spec = scenario_from_data(Source(data, "air.yaml", {})).spec
    draws, drawn, _ = realised(spec)
    only_changed(drawn.plant.A, spec.plant.A, {(2, 3)})
    assert drawn.plant.A[2, 3] == spec.plant.A[2, 3] * draws[0]


def test_the_drawn_plant_is_frozen_and_no_uncertainty_changes_nothing():
    spec = spec_with({"parameter": "mass", "relative": 0.1})
    _, drawn, _ = realised(spec)
    for M in (drawn.plant.A, drawn.plant.B):
        assert M.dtype == np.float64 and not M.flags.writeable
    exact = dataclasses.replace(spec, uncertainty=None)
    same, values = uncertainty.realise(exact, np.zeros(0))
    assert same is exact and values.shape == (0,)
    empty = dataclasses.replace(spec.uncertainty, parameters=())
    assert uncertainty.draw(empty, uncertainty.plant_generator(1)).shape == (0,)
    same, values = uncertainty.realise(dataclasses.replace(spec, uncertainty=empty),
                                       np.zeros(0))
    assert same.uncertainty is empty and values.shape == (0,)


def test_the_plant_stream_is_the_first_child_of_the_realisation_seed():
    # Module docstring: PCG64(SeedSequence(s, spawn_key=(0,))), i.e. the first spawned
    # child of SeedSequence(s), and not the disturbance stream PCG64(s).
    for seed in (0, 7, 2**62 + 5):
        child = np.random.SeedSequence(seed).spawn(1)[0]
        expected = np.random.Generator(np.random.PCG64(child)).uniform(size=4)
        got = uncertainty.plant_generator(seed).uniform(size=4)
        np.testing.assert_array_equal(got, expected)
        disturbances = np.random.Generator(np.random.PCG64(seed)).uniform(size=4)
        assert not np.array_equal(got, disturbances)
