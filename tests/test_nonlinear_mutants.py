"""The longitudinal F-16 loop's view of its plant variables (smcsq.simulation.nonlinear):
the exit from the data range against smcsq.f16.model's named check, its reason in words,
the key and table cells computed here from the tables' steps, the distance to a cell's
edge, the re-linearisation thresholds and the guards' sign test (the mutation survivors
of mutation/results/nonlinear.json)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from smcsq.f16 import model
from smcsq.f16.atmosphere import speed_of_sound_one
from smcsq.simulation import nonlinear
from smcsq.simulation.nonlinear import (
    VARIABLES,
    EnvelopeExit,
    Relinearisation,
    _cell_distance,
    _exit_of,
    _inspect,
    _key_of,
    _nonnegative,
)

from .conftest import inside_draws
from .test_nonlinear import BASE, spec_of

TRIM = dict(V_t=502.0, alpha=0.05, theta=0.05, q=0.0, h=500.0, power=15.0, elevator=-2.0,
            throttle=0.15, u_g=0.0, w_g=0.0)


def _v(**changes) -> list[float]:
    d = {**TRIM, **changes}
    return [float(d[name]) for name in VARIABLES]


def _violation(v):
    vt, alpha, _, _, h, _, el, thr, ug, wg = v
    return model.data_range_violation(vt, alpha, h, el, thr, ug, wg)


def _random(rng):
    changes = {"V_t": rng.uniform(-20.0, 1150.0), "alpha": math.radians(rng.uniform(-14, 50)),
               "theta": rng.uniform(-1, 1), "q": rng.normal(),
               "h": rng.uniform(-2000.0, 52000.0), "power": rng.uniform(0, 100),
               "throttle": rng.uniform(-0.1, 1.1), "elevator": rng.uniform(-28, 28)}
    if rng.uniform() < 0.5:
        changes.update(u_g=rng.normal(0, 30), w_g=rng.normal(0, 30))
    return _v(**changes)


def test_the_exit_is_the_named_checks_first_variable_and_its_bound():
    rng = np.random.default_rng(18)
    named = set()
    for _ in range(3000):
        v = _random(rng)
        stop, key, cells = _inspect(2.5, v)
        vio = _violation(v)
        if vio is None:
            assert stop is None, v
            continue
        assert stop is not None and (key, cells) == ((), ())
        assert stop == _exit_of(2.5, v)
        assert stop.time == 2.5 and stop.variable == vio.variable and stop.unit == vio.unit
        assert stop.value == vio.value
        above = vio.value > vio.high
        assert stop.above is above and stop.bound == (vio.high if above else vio.low)
        named.add(vio.variable)
    assert named == {"V_t", "alpha", "elevator", "h", "mach", "throttle"}


@pytest.mark.parametrize("name", ["theta", "q", "power", "alpha", "elevator", "u_g"])
def test_a_non_finite_variable_is_named_first(name):
    v = _v(**{name: math.nan})
    stop = _inspect(0.5, v)[0]
    assert stop is not None and stop.variable == name and math.isnan(stop.value)
    assert stop.bound == math.inf and stop.above and stop.unit == ""
    assert stop.reason == f"left the data range at t = 0.5 s: {name} is nan (not finite)"


def test_the_reasons_in_words():
    below = EnvelopeExit(3.1181, "alpha", -10.00123, "deg", -10.0, False)
    assert below.reason == "left the data range at t = 3.1181 s: alpha = -10.0012 deg < -10 deg"
    above = EnvelopeExit(0.815, "throttle", 1.000534, "", 1.0, True)
    assert above.reason == "left the data range at t = 0.815 s: throttle = 1.00053 > 1"
    # the output sample first when it differs from the crossing, as the manifest's time
    assert above.reason_by(0.816) == ("left the data range by t = 0.816 s (at t = 0.815 s): "
                                      "throttle = 1.00053 > 1")
    assert above.reason_by(0.815) == above.reason
    assert above.reason_by(0.8150000001) == above.reason  # the same at 6 digits
    inf = EnvelopeExit(0.0, "q", math.inf, "", math.inf, True)
    assert inf.reason_by(0.001) == ("left the data range by t = 0.001 s (at t = 0 s): q is inf "
                                    "(not finite)")


def _cells(v):
    vt, alpha, _, _, h, pw, el, thr, ug, wg = v
    a_deg = math.degrees(alpha - wg / vt)
    mach = (vt - ug) / speed_of_sound_one(h)

    def clamp(k, lo, hi):
        return min(max(k, lo), hi)

    return (clamp(math.floor(a_deg / 5.0), -2, 8), clamp(math.floor(el / 12.0), -2, 1),
            min(math.floor(mach / 0.2), 4), min(math.floor(h / 10000.0), 4), thr > 0.77,
            thr >= 50.0 / 64.94, pw >= 50.0)


def test_inside_the_key_and_cells_are_the_air_relative_variables_and_table_cells():
    for v, key, cells in inside_draws(_inspect, _random, seed=19):
        vt, alpha, theta, q, h, pw, el, thr, ug, wg = v
        np.testing.assert_allclose(key, (vt - ug, math.degrees(alpha - wg / vt), theta, q, h,
                                         pw, el, thr), rtol=1e-13, atol=1e-13)
        assert cells == _cells(v), (v, cells)
        k = _key_of(v)
        np.testing.assert_allclose(k, (math.degrees(alpha - wg / vt), el,
                                       (vt - ug) / speed_of_sound_one(h), h, thr, pw),
                                   rtol=1e-13, atol=1e-13)


def test_cells_at_the_breaks():
    v = _v(alpha=math.radians(12.5), elevator=13.0, throttle=0.78, power=50.0, h=25000.0,
           V_t=700.0)
    stop, _, cells = _inspect(0.0, v)
    assert stop is None
    mach = 700.0 / speed_of_sound_one(25000.0)
    assert cells == (2, 1, math.floor(mach * 5), 2, True, True, True)
    assert _inspect(0.0, _v(throttle=0.7699, power=49.99))[2][4:] == (False, False, False)
    assert _inspect(0.0, _v(throttle=0.770, power=20.0))[2][4:] == (False, True, False)
    # the outermost cells are clamped: beyond them the tables extrapolate
    assert _inspect(0.0, _v(alpha=math.radians(44.0)))[2][0] == 8
    assert _inspect(0.0, _v(alpha=math.radians(-9.9)))[2][0] == -2
    assert _inspect(0.0, _v(elevator=24.9))[2][1] == 1
    assert _inspect(0.0, _v(elevator=-24.9))[2][1] == -2
    assert _inspect(0.0, _v(h=50000.0))[2][3] == 4


def test_the_cell_distance_is_the_nearest_edge():
    v = _v(alpha=math.radians(12.0), elevator=-5.0, throttle=0.3, power=20.0, h=3000.0,
           V_t=600.0)
    cells = _inspect(0.0, v)[2]
    a_deg = 12.0
    mach = 600.0 / speed_of_sound_one(3000.0)
    edges = [a_deg - 10.0, 15.0 - a_deg, -5.0 + 12.0, 0.0 + 5.0, mach - 0.4, 0.6 - mach,
             3000.0, 10000.0 - 3000.0, 0.77 - 0.3, 50.0 / 64.94 - 0.3, 50.0 - 20.0]
    assert _cell_distance(cells, v) == pytest.approx(min(edges), rel=1e-9)
    past = _v(alpha=math.radians(15.5), elevator=-5.0, throttle=0.3, power=20.0, h=3000.0,
              V_t=600.0)
    assert _cell_distance(cells, past) == pytest.approx(15.0 - 15.5, rel=1e-9)
    # on the other side of each break: the distance is to the break from that side
    # (Mach 0.5 at 500 ft: 0.1 from its edges)
    vt = 0.5 * speed_of_sound_one(500.0)
    hot = _v(throttle=0.9, power=80.0, alpha=math.radians(7.0), V_t=vt)
    c = _inspect(0.0, hot)[2]
    assert c[4:] == (True, True, True)
    assert _cell_distance(c, hot) == pytest.approx(min(0.9 - 0.77, 0.9 - 50.0 / 64.94,
                                                       80.0 - 50.0, 2.0, 3.0, 0.1), rel=1e-9)
    # a gust moves alpha's cell air-relative (alpha_air = 7.95 - 3 = 4.95 deg: cell 0,
    # 0.05 deg from its upper edge; in still air 7.95 deg is cell 1)
    gusty = _v(alpha=math.radians(7.95), w_g=vt * math.radians(3.0), V_t=vt, elevator=-6.0)
    c = _inspect(0.0, gusty)[2]
    assert c[0] == 0 and _cell_distance(c, gusty) == pytest.approx(0.05, rel=1e-6)


def test_the_end_cells_have_no_outer_edge():
    vt = 0.5 * speed_of_sound_one(500.0)
    low = _v(alpha=math.radians(-9.0), elevator=-20.0, V_t=vt)
    c = _inspect(0.0, low)[2]
    assert c[:2] == (-2, -2)
    # the lowest alpha and elevator cells extend down: the nearest edges are above
    assert _cell_distance(c, low) == pytest.approx(min(-5.0 + 9.0, -12.0 + 20.0, 0.1),
                                                   rel=1e-9)
    # below the lowest elevator breakpoint (-24 deg) the table extrapolates: no edge
    lowest = _v(alpha=math.radians(-9.0), elevator=-24.5, V_t=vt)
    c = _inspect(0.0, lowest)[2]
    assert c[:2] == (-2, -2)
    assert _cell_distance(c, lowest) == pytest.approx(0.1, rel=1e-9)
    top = _v(alpha=math.radians(44.0), elevator=20.0, V_t=vt)
    c = _inspect(0.0, top)[2]
    assert c[:2] == (8, 1)
    assert _cell_distance(c, top) == pytest.approx(min(44.0 - 40.0, 20.0 - 12.0, 0.1),
                                                   rel=1e-9)


def test_relinearisation_thresholds_and_the_moved_rule():
    rule = Relinearisation()
    assert rule.thresholds() == (2.5, 0.5, 0.05, 0.125, 500.0, 5.0, 5.0, 0.25)
    assert Relinearisation(scale=2.0).thresholds() == (5.0, 1.0, 0.1, 0.25, 1000.0, 10.0,
                                                       10.0, 0.5)
    moved = nonlinear.F16Equations.moved_rule(rule)
    k0 = (500.0, 2.0, 0.05, 0.0, 500.0, 15.0, -2.0, 0.15)
    assert not moved(k0, k0)
    for i, th in enumerate(rule.thresholds()):
        for sign in (1.0, -1.0):
            near = list(k0)
            near[i] += sign * th * 0.999
            assert not moved(tuple(near), k0), (i, sign)
            far = list(k0)
            far[i] += sign * th * 1.001
            assert moved(tuple(far), k0), (i, sign)


@pytest.mark.parametrize("values, ok", [([0.0], True), ([1.0, 2.0], True),
                                         ([1.0, -1e-300], False), ([-1.0], False),
                                         ([1.0, math.nan], False), ([math.nan], False),
                                         ([0.0, 0.0, 3.0], True)])
def test_nonnegative_is_numpys_min_at_least_zero(values, ok):
    assert _nonnegative(values) is ok
    assert bool(np.min(values) >= 0) is ok


def test_the_lag_engine_loop_matches_radau():
    # The book's power lag as a hidden state of the plant block (its Jacobian column,
    # its rows of P and T): the loop against the independent Radau formulation, which
    # integrates the same six book states with the lag.
    from smcsq.simulation.runner import prepare, run_controller

    from .reference_f16 import solve_f16_reference

    d = copy.deepcopy(BASE)
    for sig in d["references"].values():
        sig["amplitude"] = math.copysign(0.02, sig["amplitude"])
    d["initial_state"] = {"gamma_fp": -0.02, "theta": -0.02}
    spec = spec_of(d, engine="lag")
    assert spec.nonlinear.engine == "lag"
    pr = prepare(spec)
    tr = run_controller(pr, "pseudo_inverse")[0]
    assert not tr.diverged and tr.path == "nonlinear"
    x_ref, _, _ = solve_f16_reference(spec, "pseudo_inverse", tr.t)
    err = np.abs(tr.x - x_ref).max(axis=0) / np.abs(x_ref).max(axis=0)
    integ = pr.loops["pseudo_inverse"].integrator
    assert integ.block.hidden == ("h", "power")
    assert nonlinear._POW in integ.equations.columns
    assert err.max() < 2e-6, err


def test_a_state_is_still_in_its_mode_while_every_guard_holds():
    # Position limits are modes of regions: a state inside every guard of its mode is
    # still in it (the engine then skips judging the mode afresh).
    from smcsq.simulation.runner import prepare

    d = copy.deepcopy(BASE)
    # the elevator loses 80 % at 0.5 s and the law is redesigned 0.2 s later: three
    # segments, the command (which the limit's guards read) another in the last
    d["actuators"] = {"elevator": {"limits": [-0.01, 0.01],
                                   "effectiveness": {"scale": 0.2, "onset": 0.5}}}
    d["controllers"] = [{"law": "squaring", "reconfigure": {"detection_delay": 0.2,
                                                            "auto": True}}]
    loop = prepare(spec_of(d)).loops["squaring"]
    integ, a = loop.integrator, loop.assembly
    assert integ.still_in == integ._inside
    z = loop.z0
    assert not np.array_equal(a.guard_rows(0, a.mode_of(0, z, None)),
                              a.guard_rows(2, a.mode_of(2, z, None)))
    rng = np.random.default_rng(5)
    seen = set()
    for seg in (0, 1, 2):
        for _ in range(40):
            z = loop.z0 + rng.normal(0.0, 0.02, loop.z0.size) * (np.arange(loop.z0.size) < 4)
            mode = a.mode_of(seg, z, None)
            G = a.guard_rows(seg, mode)
            assert G.shape[0] >= 1
            for w in (z, z + rng.normal(0.0, 0.05, z.size) * (np.arange(z.size) < 4)):
                expected = bool(np.all(G @ w >= 0.0))
                assert integ._inside(seg, mode, w) is expected
                seen.add(expected)
    assert seen == {True, False}
    # a loop without modal elements: no guards, always inside; a rate limiter's mode has
    # a memory, so the engine judges it afresh
    plain = prepare(spec_of({**BASE, "controllers": ["pseudo_inverse"]})).loops[
        "pseudo_inverse"]
    assert plain.integrator._inside(0, None, plain.z0) is True
    rated = copy.deepcopy(BASE)
    rated["actuators"] = {"elevator": {"rate_limit": 0.5}}
    rated["controllers"] = ["pseudo_inverse"]
    assert prepare(spec_of(rated)).loops["pseudo_inverse"].integrator.still_in is None


def test_finite_rates_whose_sum_overflows_are_inside_not_a_crash():
    """_inspect tests theta + q + pw for finiteness in one go; finite values whose sum
    overflows are still finite (not range-checked), so inside the data range -- before,
    _exit_of's assertion failed on them (no variable outside)."""
    from smcsq.simulation.nonlinear import _inspect

    inside = [500.0, 0.05, 1e308, 1e308, 10000.0, 50.0, 0.0, 0.5, 0.0, 0.0]
    exit_, values, cells = _inspect(0.0, inside)
    assert exit_ is None and values[2:4] == (1e308, 1e308) and cells
    bad = list(inside)
    bad[3] = math.inf
    exit_, values, cells = _inspect(0.0, bad)
    assert exit_ is not None and exit_.variable == "q" and values == () and cells == ()
