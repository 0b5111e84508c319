"""The read-out of a run's signals from its state samples (simulation/trajectory.py), on
hand-made read-outs: every signal is checked against the state samples times the
read-out rows of each sample's (segment, mode) group, multiplied out here with numpy.
Written for the survivors of the mutation group `trajectory` (mutation/groups.toml)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from smcsq.simulation.trajectory import Readout, Trajectory, _apply

N, Z = 12, 5
KEYS = [(0, "a"), (0, "b"), (1, "a")]
CODES = np.array([0, 0, 1, 1, 1, 0, 2, 2, 2, 2, 1, 0])  # the group of each sample


def _maps(seed: int = 0) -> dict[tuple, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    maps = {}
    for key in KEYS:
        x = rng.standard_normal((3, Z))
        maps[key] = {"x": x, "y": x.copy(),  # y is x (no output disturbance), another array
                     "x_ref": rng.standard_normal((3, Z)),
                     "u_cmd": rng.standard_normal((2, Z)),
                     "u_applied": rng.standard_normal((2, Z)),
                     "channels": rng.standard_normal((2, Z)),
                     "empty": np.zeros((0, Z))}
    return maps


def _run(groups: str = "three", seed: int = 0) -> tuple[Trajectory, np.ndarray, dict]:
    rng = np.random.default_rng(seed + 100)
    z = rng.standard_normal((N, Z))
    maps = _maps(seed)
    if groups == "three":
        g = [(key, np.flatnonzero(np.equal(CODES, code))) for code, key in enumerate(KEYS)]
    elif groups == "two":  # groups 0 and 2 only
        z = z[CODES != 1]
        g = [(KEYS[0], np.flatnonzero(CODES[CODES != 1] == 0)),
             (KEYS[2], np.flatnonzero(CODES[CODES != 1] == 2))]
    else:
        g = [(KEYS[0], None)]

    def rows(segment, mode):  # a closure, as the loop's: not picklable itself
        return maps[(segment, mode)]

    t = np.linspace(0.0, 1.1, z.shape[0])
    tr = Trajectory("smc", t, Readout(z, g, rows), diverged=True, divergence_time=1.15,
                    path="smc", step=0.1, switches=3, divergence_state="x2",
                    events=((0.5, "failure"),), channel_names=("w_g", "v_g"),
                    alpha_airspeed=250.0, divergence_reason="left the data range",
                    channel_units=("m/s", "m/s"))
    return tr, z, maps


def _by_hand(z, maps, name, minus=None, codes=CODES, one_group=False):
    """Each sample's state times its group's rows (minus ``minus``'s), sample by sample."""
    out = []
    for n in range(z.shape[0]):
        key = KEYS[0] if one_group else KEYS[codes[n]]
        r = maps[key][name] - (maps[key][minus] if minus else 0.0)
        out.append(r @ z[n])
    return np.array(out)


SIGNALS = ("x", "y", "x_ref", "u_cmd", "u_applied")


@pytest.mark.parametrize("groups", ["three", "one"])
def test_each_signal_is_its_groups_rows_times_the_state(groups):
    tr, z, maps = _run(groups)
    one = groups == "one"
    for name in SIGNALS:
        got = getattr(tr, name)
        assert got.shape == (N, maps[KEYS[0]][name].shape[0])
        np.testing.assert_allclose(got, _by_hand(z, maps, name, one_group=one), rtol=1e-12,
                                   atol=1e-12)
    want = _by_hand(z, maps, "y", "x_ref", one_group=one)
    np.testing.assert_allclose(tr.error, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.readout.signal("y", "x_ref"), want, rtol=1e-12, atol=1e-12)
    assert tr.s is None and tr.readout.signal("s") is None  # no group has s
    ch = _by_hand(z, maps, "channels", one_group=one)
    assert tr.channels.keys() == {"w_g", "v_g", "alpha_g"}
    np.testing.assert_allclose(tr.channels["w_g"], ch[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.channels["alpha_g"], ch[:, 0] / 250.0, rtol=1e-12,
                               atol=1e-12)
    assert tr.readout.signal("empty").shape == (N, 0)


def test_error_and_y_are_cached_apart_in_either_order():
    for first in ("y", "error"):
        tr, z, maps = _run()
        getattr(tr, first)
        np.testing.assert_allclose(tr.error, _by_hand(z, maps, "y", "x_ref"), atol=1e-12)
        np.testing.assert_allclose(tr.y, _by_hand(z, maps, "y"), atol=1e-12)


def test_a_signal_of_a_known_map_is_not_computed_again():
    # y's rows equal x's (other arrays): one product, the same values object.
    tr, _, _ = _run()
    x = tr.readout.signal("x")
    assert tr.readout.signal("x") is x
    assert tr.readout.signal("y") is x
    assert len(tr.readout._done) == 1
    assert tr.readout.signal("x_ref") is not x and len(tr.readout._done) == 2


def test_same_signal_compares_the_maps():
    tr, _, _ = _run()
    assert tr.same_signal("x", "y")
    assert not tr.same_signal("x", "x_ref")  # same shape, other values
    assert not tr.same_signal("x", "u_cmd")  # other shape
    assert tr.same_signal("s", "s")  # both absent
    assert not tr.same_signal("s", "x") and not tr.same_signal("x", "s")
    assert tr.width("x") == 3 and tr.width("u_cmd") == 2 and tr.width("s") is None


def test_a_trajectory_keeps_what_it_is_given():
    tr, _, _ = _run()
    assert (tr.controller, tr.diverged, tr.divergence_time, tr.path, tr.step) == (
        "smc", True, 1.15, "smc", 0.1)
    assert (tr.switches, tr.divergence_state, tr.events, tr.channel_names) == (
        3, "x2", ((0.5, "failure"),), ("w_g", "v_g"))
    assert (tr.channel_units, tr.alpha_airspeed, tr.divergence_reason) == (
        ("m/s", "m/s"), 250.0, "left the data range")
    assert tr.unresolved is None
    plain = Trajectory("lqr", tr.t, tr.readout, diverged=False, divergence_time=None,
                       path="lqr", step=0.1)
    assert plain.switches == 0 and plain.events == () and plain.channel_units == ()


@pytest.mark.parametrize("index", [
    [0, 2, 3, 7, 11],  # all three groups
    [0, 1, 5, 11],  # group 0 only
    [2, 3, 6, 8],  # groups 1 and 2
    [6, 9],  # group 2 only
    [1, 4, 10, 11],  # groups 0 and 1
])
@pytest.mark.parametrize("groups", ["three", "one"])
def test_at_reads_the_signals_of_the_chosen_samples(index, groups):
    tr, z, maps = _run(groups)
    index = np.array(index)
    sub = tr.at(index)
    one = groups == "one"
    np.testing.assert_array_equal(sub.t, tr.t[index])
    np.testing.assert_array_equal(sub.readout.z, z[index])
    for name in SIGNALS:
        want = _by_hand(z[index], maps, name, codes=CODES[index], one_group=one)
        np.testing.assert_allclose(getattr(sub, name), want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(getattr(sub, name), getattr(tr, name)[index],
                                   rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sub.error, tr.error[index], rtol=1e-12, atol=1e-12)
    # Only the groups the samples fall into are read; a lone one reads all samples.
    touched = [KEYS[c] for c in sorted(set(CODES[index]))] if not one else [KEYS[0]]
    assert [k for k, _ in sub.readout.groups] == touched
    if len(touched) == 1:
        assert sub.readout.groups[0][1] is None
    else:
        for k, g in sub.readout.groups:
            np.testing.assert_array_equal(g, np.flatnonzero(CODES[index] == KEYS.index(k)))
    # The run's facts travel with it.
    for attr in ("controller", "diverged", "divergence_time", "path", "step", "switches",
                 "divergence_state", "events", "channel_names", "channel_units",
                 "alpha_airspeed"):
        assert getattr(sub, attr) == getattr(tr, attr), attr
    assert sub.channels.keys() == tr.channels.keys()
    np.testing.assert_allclose(sub.channels["alpha_g"], tr.channels["alpha_g"][index],
                               rtol=1e-12, atol=1e-12)


def test_a_pickled_readout_reads_the_same_signals():
    tr, z, maps = _run()
    x = tr.x  # computed before: travels with the copy
    copy = pickle.loads(pickle.dumps(tr))
    np.testing.assert_array_equal(copy.x, x)
    assert len(copy.readout._done) == 1
    np.testing.assert_allclose(copy.u_cmd, _by_hand(z, maps, "u_cmd"), atol=1e-12)
    assert copy.readout.rows(1, "a")["x_ref"].tolist() == maps[(1, "a")]["x_ref"].tolist()


def test_prefetch_computes_the_wanted_signals_with_one_stacked_product():
    tr, z, maps = _run()
    assert tr.x_ref is not None  # known already: not fetched again
    tr.prefetch(("s", "error", "empty", "x", "y", "x_ref", "u_cmd"))
    done = tr.readout._done
    # x_ref, then error, x (y is the same map), u_cmd; s is absent, "empty" has no rows.
    assert [v.shape[1] for _, v in done] == [3, 3, 3, 2]
    stacked = done[1][1].base
    assert stacked is not None and all(v.base is stacked for _, v in done[1:])
    assert stacked.shape == (8, N)  # time-last: one block of rows per signal
    before = len(done)
    for name, minus in (("y", "x_ref"), ("x", None), ("y", None), ("u_cmd", None)):
        got = tr.readout.signal(name, minus)
        np.testing.assert_allclose(got, _by_hand(z, maps, name, minus), rtol=1e-12,
                                   atol=1e-12)
    assert len(done) == before  # every one was known
    np.testing.assert_allclose(tr.error, _by_hand(z, maps, "y", "x_ref"), atol=1e-12)


def test_prefetch_of_fewer_than_two_new_signals_computes_nothing():
    tr, _, _ = _run()
    tr.prefetch(("x", "y", "s"))  # one new map (y is x)
    assert tr.readout._done == []
    assert tr.x is not None
    tr.prefetch(("x", "u_cmd"))
    assert len(tr.readout._done) == 1
    tr, _, _ = _run()
    assert tr.error is not None
    tr.prefetch(("error", "u_cmd"))  # error is cached by the trajectory already
    assert len(tr.readout._done) == 1


def test_prefetch_stacks_the_one_group_read_out_as_a_product():
    # One group and at least _GATHER_FROM states: stacked picking rows are still
    # multiplied (gather=False), so a -0.0 state reads +0.0, where a single signal
    # read by gather keeps its sign.
    z = np.arange(1.0, 64.0 * 4 + 1).reshape(4, 64)
    z[1, 3] = -0.0
    pick = np.zeros((2, 64))
    pick[[0, 1], [3, 5]] = 1.0
    other = np.zeros((1, 64))
    other[0, 7] = 1.0
    maps = {"a": pick, "b": other}
    ro = Readout(z, [((0, "m"), None)], lambda s, m: maps)
    ro.prefetch([("a", None), ("b", None)])
    a = ro.signal("a")
    np.testing.assert_array_equal(a, z[:, [3, 5]])
    assert a[1, 0] == 0.0 and not np.signbit(a[1, 0])
    alone = Readout(z, [((0, "m"), None)], lambda s, m: maps).signal("a")
    assert np.signbit(alone[1, 0])


def _picking(states: int, weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(states)
    z = rng.standard_normal((20, states))
    z[4, 0] = -0.0
    rows = np.zeros((3, states))
    rows[[0, 1, 2], [0, 2, states - 1]] = weight
    return z, rows


@pytest.mark.parametrize("states", [64, 100])
def test_picking_rows_from_64_states_are_a_gather_keeping_signs(states):
    z, rows = _picking(states)
    for out in (_apply(rows, z), _apply(rows, z, True)):
        assert out.shape == (20, 3)
        assert np.array_equal(out.view(np.int64), z[:, [0, 2, states - 1]].view(np.int64))
        assert np.signbit(out[4, 0])
    ro = Readout(z, [((0, "m"), None)], lambda s, m: {"p": rows})
    assert np.signbit(ro.signal("p")[4, 0])
    groups = [((0, "m"), np.arange(0, 20, 2)), ((1, "m"), np.arange(1, 20, 2))]
    ro = Readout(z, groups, lambda s, m: {"p": rows})
    got = ro.signal("p")
    assert np.array_equal(got.view(np.int64), z[:, [0, 2, states - 1]].view(np.int64))
    by_product = _apply(rows, z, gather=False)
    assert by_product[4, 0] == 0.0 and not np.signbit(by_product[4, 0])
    one = _apply(rows[:1], z)
    assert one.shape == (20, 1) and np.signbit(one[4, 0])


@pytest.mark.parametrize("states", [13, 63])
def test_picking_rows_below_64_states_are_a_product(states):
    z, rows = _picking(states)
    out = _apply(rows, z)
    np.testing.assert_array_equal(out, z[:, [0, 2, states - 1]])
    assert out[4, 0] == 0.0 and not np.signbit(out[4, 0])
    ro = Readout(z, [((0, "m"), None)], lambda s, m: {"p": rows})
    assert not np.signbit(ro.signal("p")[4, 0])


@pytest.mark.parametrize("states", [13, 64, 100])
def test_rows_that_weigh_or_sum_states_are_multiplied(states):
    z, rows = _picking(states, weight=2.0)
    np.testing.assert_allclose(_apply(rows, z), 2.0 * z[:, [0, 2, states - 1]], rtol=1e-15)
    both = np.zeros((2, states))
    both[0, [0, 1]] = 1.0  # x0 + x1
    both[1, 3] = 1.0
    np.testing.assert_allclose(_apply(both, z), np.column_stack([z[:, 0] + z[:, 1], z[:, 3]]),
                               rtol=1e-14, atol=1e-15)
    mixed = np.zeros((2, states))
    mixed[0, 0] = 1.0
    mixed[1, 1] = -1.0
    np.testing.assert_allclose(_apply(mixed, z), np.column_stack([z[:, 0], -z[:, 1]]),
                               rtol=1e-15)
    assert _apply(np.zeros((0, states)), z).shape == (20, 0)


@pytest.mark.parametrize("index", [[0, 1, 3], [5, 7], [0, 1, 7], [3, 4]])
def test_at_of_two_groups_reads_only_the_touched_ones(index):
    tr, z, maps = _run("two")
    codes = CODES[CODES != 1]
    index = np.array(index)
    sub = tr.at(index)
    for name in SIGNALS:
        want = _by_hand(z[index], maps, name, codes=codes[index])
        np.testing.assert_allclose(getattr(sub, name), want, rtol=1e-12, atol=1e-12)
    touched = sorted(set(codes[index]))
    assert [k for k, _ in sub.readout.groups] == [KEYS[c] for c in touched]
    if len(touched) == 1:
        assert sub.readout.groups[0][1] is None


def test_prefetch_of_several_groups_is_a_product_too():
    # The same as for one group, with the samples split between two groups.
    z = np.arange(1.0, 64.0 * 4 + 1).reshape(4, 64)
    z[1, 3] = -0.0
    pick = np.zeros((2, 64))
    pick[[0, 1], [3, 5]] = 1.0
    other = np.zeros((1, 64))
    other[0, 7] = 1.0
    maps = {"a": pick, "b": other}
    groups = [((0, "m"), np.array([0, 2])), ((1, "m"), np.array([1, 3]))]
    ro = Readout(z, groups, lambda s, m: maps)
    ro.prefetch([("a", None), ("b", None)])
    a = ro.signal("a")
    np.testing.assert_array_equal(a, z[:, [3, 5]])
    np.testing.assert_array_equal(ro.signal("b"), z[:, [7]])
    assert a[1, 0] == 0.0 and not np.signbit(a[1, 0])
    alone = Readout(z, groups, lambda s, m: maps).signal("a")
    assert np.signbit(alone[1, 0])
