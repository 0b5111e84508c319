"""The six-degree-of-freedom loop's view of its plant variables (smcsq.simulation.nonlinear6):
the exit from the data range against smcsq.f16.sixdof's named check, the key and table
cells computed here from the tables' steps, and the distance to a cell's edge (the
mutation survivors of mutation/results/nonlinear6.json)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsq.f16 import sixdof
from smcsq.f16.atmosphere import speed_of_sound_one
from smcsq.f16.model import RAD_TO_DEG
from smcsq.simulation import nonlinear6
from smcsq.simulation.nonlinear import Relinearisation
from smcsq.simulation.nonlinear6 import VARIABLES6, cell_distance6, inspect6

from .conftest import inside_draws

TRIM = dict(V_t=502.0, alpha=0.05, beta=0.0, phi=0.0, theta=0.05, p=0.0, q=0.0, r=0.0,
            h=500.0, power=15.0, throttle=0.15, elevator=-2.0, aileron=0.0, rudder=0.0,
            u_g=0.0, v_g=0.0, w_g=0.0)


def _v(**changes) -> list[float]:
    d = {**TRIM, **changes}
    return [float(d[name]) for name in VARIABLES6]


def _air(v):
    vt, alpha, beta, phi = v[0], v[1], v[2], v[3]
    ug, vg, wg = v[14:]
    sph, cph = math.sin(phi), math.cos(phi)
    return (vt - ug, math.degrees(alpha - (wg * cph - vg * sph) / vt),
            math.degrees(beta - (vg * cph + wg * sph) / vt))


def _violation(v):
    vt, alpha, beta, phi, _, _, _, _, h, _, thr, el, ail, rdr, ug, vg, wg = v
    return sixdof.data_range_violation(vt, alpha, beta, phi, h, thr, el, ail, rdr, ug, vg, wg)


def _random(rng):
    changes = {"V_t": rng.uniform(-20.0, 1150.0), "alpha": math.radians(rng.uniform(-14, 50)),
               "beta": math.radians(rng.uniform(-34, 34)), "phi": rng.uniform(-1.4, 1.4),
               "theta": rng.uniform(-1, 1), "p": rng.normal(), "q": rng.normal(),
               "r": rng.normal(), "h": rng.uniform(-2000.0, 52000.0),
               "power": rng.uniform(0, 100), "throttle": rng.uniform(-0.1, 1.1),
               "elevator": rng.uniform(-28, 28), "aileron": rng.uniform(-24, 24),
               "rudder": rng.uniform(-33, 33)}
    if rng.uniform() < 0.5:
        changes.update(u_g=rng.normal(0, 30), v_g=rng.normal(0, 30), w_g=rng.normal(0, 30))
    return _v(**changes)


def test_the_exit_is_the_named_checks_first_variable_and_its_bound():
    rng = np.random.default_rng(8)
    named = set()
    for _ in range(3000):
        v = _random(rng)
        stop, key, cells = inspect6(1.25, v)
        vio = _violation(v)
        if vio is None:
            assert stop is None, v
            continue
        assert stop is not None and (key, cells) == ((), ())
        assert stop.time == 1.25 and stop.variable == vio.variable and stop.unit == vio.unit
        assert stop.value == vio.value
        above = vio.value > vio.high
        assert stop.above is above and stop.bound == (vio.high if above else vio.low)
        named.add(vio.variable)
    assert named == {"V_t", "alpha", "beta", "elevator", "aileron", "rudder", "h", "mach",
                     "throttle"}


@pytest.mark.parametrize("name", ["theta", "p", "q", "r", "power", "phi", "alpha",
                                  "elevator"])
def test_a_non_finite_variable_is_named_first(name):
    v = _v(**{name: math.nan})
    stop = inspect6(0.5, v)[0]
    assert stop is not None and stop.variable == name and math.isnan(stop.value)
    assert stop.bound == math.inf and stop.above and stop.unit == ""
    assert "not finite" in stop.reason


def test_an_infinite_rate_is_an_exit_named_by_it():
    stop = inspect6(0.0, _v(q=math.inf))[0]
    assert stop is not None and stop.variable == "q" and stop.value == math.inf


def _cells(v):
    v_air, a_deg, b_deg = _air(v)
    h, pw, thr, el = v[8], v[9], v[10], v[11]
    mach = v_air / speed_of_sound_one(h)

    def clamp(k, lo, hi):
        return min(max(k, lo), hi)

    return (clamp(math.floor(a_deg / 5.0), -2, 8), clamp(math.floor(b_deg / 5.0), -6, 5),
            clamp(math.floor(el / 12.0), -2, 1), min(math.floor(mach / 0.2), 4),
            min(math.floor(h / 10000.0), 4), thr > 0.77, thr >= 50.0 / 64.94, pw >= 50.0)


def test_inside_the_key_and_cells_are_the_air_relative_variables_and_table_cells():
    for v, key, cells in inside_draws(inspect6, _random, seed=9):
        v_air, a_deg, b_deg = _air(v)
        phi, theta, p, q, r, h, pw, thr, el, ail, rdr = v[3:14]
        np.testing.assert_allclose(key, (v_air, a_deg, theta, q, h, pw, el, thr, b_deg, phi,
                                         p, r, ail, rdr), rtol=1e-13, atol=1e-13)
        want = _cells(v)
        assert cells[:5] == want[:5] and cells[5:7] == want[5:7] and cells[7] == want[7], (
            v, cells, want)


def test_cells_of_still_air_and_at_the_breaks():
    # still air: the body's angles in deg; the throttle's and the power's breaks
    v = _v(alpha=math.radians(12.5), beta=math.radians(-7.5), elevator=13.0, throttle=0.78,
           power=50.0, h=25000.0, V_t=700.0)
    stop, key, cells = inspect6(0.0, v)
    assert stop is None
    assert key[1] == pytest.approx(12.5) and key[8] == pytest.approx(-7.5)
    mach = 700.0 / speed_of_sound_one(25000.0)
    assert cells == (2, -2, 1, math.floor(mach * 5), 2, True, True, True)
    cells2 = inspect6(0.0, _v(throttle=0.7699, power=49.99))[2]
    assert cells2[5:] == (False, False, False)
    assert inspect6(0.0, _v(throttle=0.770, power=20.0))[2][5:] == (False, True, False)


def test_the_cell_distance_is_the_nearest_edge():
    v = _v(alpha=math.radians(12.0), beta=math.radians(-6.0), elevator=-5.0, throttle=0.3,
           power=20.0, h=3000.0, V_t=600.0)
    cells = inspect6(0.0, v)[2]
    _, a_deg, b_deg = _air(v)
    mach = 600.0 / speed_of_sound_one(3000.0)
    edges = [a_deg - 10.0, 15.0 - a_deg, b_deg + 10.0, -5.0 - b_deg, -5.0 + 12.0, 0.0 + 5.0,
             mach - 0.4, 0.6 - mach, 3000.0, 10000.0 - 3000.0, 0.77 - 0.3,
             50.0 / 64.94 - 0.3, 50.0 - 20.0]
    assert cell_distance6(cells, v) == pytest.approx(min(edges), rel=1e-9)
    # leaving the alpha cell: negative by how far past the edge
    past = _v(alpha=math.radians(15.5), beta=math.radians(-6.0), elevator=-5.0,
              throttle=0.3, power=20.0, h=3000.0, V_t=600.0)
    assert cell_distance6(cells, past) == pytest.approx(15.0 - 15.5, rel=1e-9)
    # the end cells extrapolate: no edge below alpha's lowest cell or above its highest
    low = _v(alpha=math.radians(-9.0), beta=math.radians(2.0))
    c_low = inspect6(0.0, low)[2]
    assert c_low[0] == -2
    assert cell_distance6(c_low, low) > 0


def test_a_gust_moves_the_cells_air_relative():
    v = _v(alpha=math.radians(4.0), phi=0.4, w_g=30.0, v_g=-20.0)
    _, a_deg, b_deg = _air(v)
    stop, key, cells = inspect6(0.0, v)
    assert stop is None and key[1] == pytest.approx(a_deg) and key[8] == pytest.approx(b_deg)
    assert cells[0] == math.floor(a_deg / 5.0) and cells[1] == math.floor(b_deg / 5.0)
    assert cell_distance6(cells, v) >= 0


def test_the_lag_engine_differentiates_the_power_and_the_gust_columns():
    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    trim = trim_six_dof(502.0, 500.0)
    static = nonlinear6.SixDofEquations(NonlinearPlant("f16", trim, "static", axes="all"),
                                        gust=False)
    lag = nonlinear6.SixDofEquations(NonlinearPlant("f16", trim, "lag", axes="all"),
                                     gust=True)
    idx = {n: i for i, n in enumerate(VARIABLES6)}
    assert idx["power"] not in static.columns and idx["power"] in lag.columns
    assert not {idx["u_g"], idx["v_g"], idx["w_g"]} & set(static.columns)
    assert {idx["u_g"], idx["v_g"], idx["w_g"]} <= set(lag.columns)
    assert list(lag.columns) == sorted(lag.columns)
    plant = nonlinear6.linear_plant6(NonlinearPlant("f16", trim, "lag", axes="all"))
    block = nonlinear6.SixDofPlantBlock(plant, NonlinearPlant("f16", trim, "lag", axes="all"),
                                        ())
    assert block.hidden == ("h", "power") and block.n_states == len(plant.state_names) + 2
    ih = block.n
    assert block.P[idx["power"], ih + 1] == 1.0 and block.T[ih + 1, idx["power"]] == 1.0
    assert block.P[idx["h"], ih] == 1.0 and block.T[ih, idx["h"]] == 1.0


# --- when the six-degree-of-freedom loop re-linearises ----------------------------------

def _thresholds6(rule: Relinearisation) -> tuple[float, ...]:
    """The threshold of each field of inspect6's key ``(V_air, alpha_air deg, theta, q, h,
    pow, elevator, throttle, beta_air deg, phi, p, r, aileron, rudder)``: the rule's own
    longitudinal ones, and the lateral ones as the default rule's like variables (beta as
    alpha, phi as theta, p and r as q, aileron and rudder as the elevator), all scaled."""
    d, k = Relinearisation(), rule.scale
    return (k * rule.airspeed, k * rule.alpha_deg, k * rule.theta, k * rule.q,
            k * rule.altitude, k * rule.power, k * rule.elevator_deg, k * rule.throttle,
            k * d.alpha_deg, k * d.theta, k * d.q, k * d.q, k * d.elevator_deg,
            k * d.elevator_deg)


# every threshold different (but p and r, aileron and rudder: equal by construction)
RULE6 = Relinearisation(airspeed=0.75, alpha_deg=0.0625, theta=0.03125, q=0.1875,
                        altitude=16.0, power=0.4375, elevator_deg=0.28125, throttle=0.015625,
                        scale=20.0)


@pytest.mark.parametrize("rule", [Relinearisation(), RULE6], ids=["default", "custom"])
def test_the_loop_relinearises_when_one_variable_moved_past_its_threshold(rule):
    moved = nonlinear6.SixDofEquations.moved_rule(rule)
    th = _thresholds6(rule)
    assert th[8:] == tuple(rule.scale * x for x in (0.5, 0.05, 0.125, 0.125, 5.0, 5.0))
    # a point far from zero, every field different: no move is no move
    far = tuple(1000.0 * (i + 1) for i in range(14))
    assert not moved(far, far)
    # each field alone, from k0 = th (so the distances below are exact): at its
    # threshold either way not moved, one ulp further moved
    for i in range(14):
        k0 = list(th)
        for at, past in ((2.0 * th[i], math.nextafter(2.0 * th[i], math.inf)),
                         (0.0, -math.ulp(th[i]))):
            key = list(k0)
            key[i] = at
            assert abs(key[i] - k0[i]) == th[i]
            assert not moved(tuple(key), tuple(k0)), (i, at)
            key[i] = past
            assert moved(tuple(key), tuple(k0)), (i, past)
        # and a move of a tenth of the threshold in every field at once is no move
        key = [x + 0.1 * t for x, t in zip(far, th, strict=True)]
        assert not moved(tuple(key), far)


def test_the_cell_distance_of_a_banked_aircraft_in_a_gust_is_air_relative():
    # wings not level: the gust's w_g and v_g rotate into alpha and beta by the bank
    # (alpha_air 0.03 deg above its cell's edge, the nearest of all; Mach 0.5, mid-cell)
    phi, ug, vg, wg = 0.9, 10.0, -15.0, 25.0
    vt = ug + 0.5 * speed_of_sound_one(3000.0)
    alpha = math.radians(5.03) + (wg * math.cos(phi) - vg * math.sin(phi)) / vt
    v = _v(alpha=alpha, beta=math.radians(3.0), phi=phi, w_g=wg, v_g=vg, u_g=ug,
           elevator=-4.0, throttle=0.0, power=20.0, h=3000.0, V_t=vt)
    v_air, a_deg, b_deg = _air(v)
    assert a_deg == pytest.approx(5.03, abs=1e-9)
    stop, _, cells = inspect6(0.0, v)
    assert stop is None and cells[:2] == (math.floor(a_deg / 5.0), math.floor(b_deg / 5.0))
    mach = v_air / speed_of_sound_one(3000.0)
    ka, kb = cells[:2]
    edges = [a_deg - 5.0 * ka, 5.0 * (ka + 1) - a_deg, b_deg - 5.0 * kb, 5.0 * (kb + 1) - b_deg,
             -4.0 + 12.0, 0.0 + 4.0, mach - 0.2 * cells[3], 0.2 * (cells[3] + 1) - mach,
             10000.0 - 3000.0, 0.77, 50.0 / 64.94, 50.0 - 20.0]  # h: cell 0
    assert cells[4] == 0 and cell_distance6(cells, v) == pytest.approx(min(edges), rel=1e-9)
    assert cell_distance6(cells, v) == pytest.approx(0.03, abs=1e-9)


class _Ctx:
    """The two signals and the size SixDofPlantBlock._variable_rows reads."""

    def __init__(self, size: int, signals: dict[str, np.ndarray]):
        self.size, self._signals = size, signals
        self.seg, self.modes = 0, ()

    def signal(self, name: str) -> np.ndarray:
        return self._signals[name]


def test_the_gust_channels_and_input_disturbances_enter_the_variables():
    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    nl = NonlinearPlant("f16", trim_six_dof(502.0, 500.0), "static", axes="all")
    plant = nonlinear6.linear_plant6(nl)
    aileron = plant.input_names.index("aileron")
    routes = (("u_g", 0), ("input", aileron), ("w_g", 0), ("v_g", 0))
    block = nonlinear6.SixDofPlantBlock(plant, nl, routes)
    size = block.n_states + 3
    rng = np.random.default_rng(12)
    U = rng.normal(size=(4, size))
    CH = rng.normal(size=(4, size))
    rows = block._variable_rows(_Ctx(size, {"u_applied": U, "channels": CH}))
    idx = {n: i for i, n in enumerate(VARIABLES6)}
    np.testing.assert_array_equal(rows[idx["u_g"]], CH[0])
    np.testing.assert_array_equal(rows[idx["w_g"]], CH[2])
    np.testing.assert_array_equal(rows[idx["v_g"]], CH[3])
    np.testing.assert_allclose(rows[idx["aileron"]], np.degrees(U[aileron] + CH[1]),
                               rtol=1e-15)
    for name in ("elevator", "rudder"):
        i = plant.input_names.index(name)
        np.testing.assert_allclose(rows[idx[name]], np.degrees(U[i]), rtol=1e-15)
    np.testing.assert_array_equal(rows[idx["throttle"]], U[plant.input_names.index("throttle")])


def test_closed_loop6_passes_the_relinearisation_rule_on(monkeypatch):
    seen = {}

    def fake(loop, spec, relinearisation, **kw):
        seen.update(loop=loop, spec=spec, rule=relinearisation, **kw)
        return "loop"

    monkeypatch.setattr(nonlinear6, "closed_loop", fake)
    rule = Relinearisation(scale=0.5)
    assert nonlinear6.closed_loop6("L", "S", rule) == "loop"
    assert seen == {"loop": "L", "spec": "S", "rule": rule,
                    "block_type": nonlinear6.SixDofPlantBlock,
                    "equations_type": nonlinear6.SixDofEquations}
    nonlinear6.closed_loop6("L", "S")
    assert seen["rule"] is None


def _nearest_kinks(x: float, kinks) -> float:
    """Distance from ``x`` to the nearest kink at or below it and above it (none: no
    edge on that side)."""
    below = max((k for k in kinks if k <= x), default=None)
    above = min((k for k in kinks if k > x), default=None)
    return min(x - below if below is not None else math.inf,
               above - x if above is not None else math.inf)


def test_the_cell_distance_is_the_distance_to_the_nearest_kinks():
    # the kinks inside the data range, from the tables' grids: alpha -5 ... 40 (the ends
    # -10 and 45 are the range's, extrapolated beyond), beta every 5 from -25 to 25, the
    # elevator at -12, 0, 12, Mach at 0.2 ... 0.8, h at 10 000 ... 40 000 ft; the throttle
    # at 0.77 and at military power (50 / 64.94), the power at 50 %
    kinks = (range(-5, 41, 5), range(-25, 26, 5), (-12, 0, 12), (0.2, 0.4, 0.6, 0.8),
             range(10000, 40001, 10000))
    for v, _, cells in inside_draws(inspect6, _random, seed=10):
        v_air, a_deg, b_deg = _air(v)
        x = (a_deg, b_deg, v[11], v_air / speed_of_sound_one(v[8]), v[8])
        want = [_nearest_kinks(xi, k) for xi, k in zip(x, kinks, strict=True)]
        thr, pw = v[10], v[9]
        want += [abs(thr - 0.77), abs(thr - 50.0 / 64.94), abs(pw - 50.0)]
        assert cell_distance6(cells, v) == pytest.approx(min(want), rel=1e-9, abs=1e-12), v
    # and at the ends of each grid, just inside the data range: no edge there
    for changes in ({"alpha": math.radians(-9.99)}, {"alpha": math.radians(44.99)},
                    {"beta": math.radians(-29.99)}, {"beta": math.radians(29.99)},
                    {"elevator": -24.99}, {"elevator": 24.99}, {"V_t": 11.0},
                    {"V_t": 1100.0, "h": 2000.0}, {"h": 10.0}, {"h": 49990.0}):
        v = _v(**changes)
        stop, _, cells = inspect6(0.0, v)
        assert stop is None, changes
        v_air, a_deg, b_deg = _air(v)
        x = (a_deg, b_deg, v[11], v_air / speed_of_sound_one(v[8]), v[8])
        want = [_nearest_kinks(xi, k) for xi, k in zip(x, kinks, strict=True)]
        want += [abs(v[10] - 0.77), abs(v[10] - 50.0 / 64.94), abs(v[9] - 50.0)]
        assert cell_distance6(cells, v) == pytest.approx(min(want), rel=1e-9), changes


def test_the_initial_exit_is_of_the_trim_moved_by_the_initial_deviations_in_still_air():
    from types import SimpleNamespace

    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    trim = trim_six_dof(502.0, 500.0)
    nl = NonlinearPlant("f16", trim, "static", axes="all")
    plant = SimpleNamespace(state_names=nonlinear6.STATES6)

    def x0(**dev):
        return np.array([dev.get(name, 0.0) for name in nonlinear6.STATES6])

    assert nonlinear6.initial_exit6(nl, plant, x0()) is None
    # alpha = alpha_trim + (theta - gamma_fp) deviations
    stop = nonlinear6.initial_exit6(nl, plant, x0(theta=math.radians(47.0),
                                                  gamma_fp=math.radians(-3.0)))
    assert stop.variable == "alpha" and stop.above and stop.bound == 45.0
    assert stop.time == 0.0  # the initial state: at t = 0
    assert stop.value == pytest.approx(math.degrees(trim.alpha) + 50.0, rel=1e-12)
    stop = nonlinear6.initial_exit6(nl, plant, x0(beta=math.radians(-35.0), phi=0.3))
    assert stop.variable == "beta" and not stop.above and stop.bound == -30.0
    assert stop.value == pytest.approx(math.degrees(trim.beta) - 35.0, rel=1e-12)
    stop = nonlinear6.initial_exit6(nl, plant, x0(V_t=700.0))
    assert stop.variable == "mach" and stop.above
    assert stop.value == pytest.approx(1202.0 / speed_of_sound_one(500.0), rel=1e-12)


def test_the_equations_count_their_evaluations():
    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    trim = trim_six_dof(502.0, 500.0)
    eq = nonlinear6.SixDofEquations(NonlinearPlant("f16", trim, "static", axes="all"),
                                    gust=False)
    assert eq.evaluations == 0
    v = np.array([*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u, 0.0, 0.0, 0.0])
    f0 = eq(v)
    assert eq.evaluations == 1 and f0.shape == (10,)
    eq(v)
    assert eq.evaluations == 2
    eq.linearise(v, f0, 0)
    assert eq.evaluations == 2 + len(eq.columns)  # one-sided: one more per column


# --- the linearisation the laws are designed on -----------------------------------------

def _gust_response(trim) -> np.ndarray:
    """d(plant-state derivative)/d[u_g, w_g, v_g] at the trim by central differences of
    smcsq.f16.sixdof's derivative (static engine), on the states V_t, gamma_fp = theta -
    alpha, q, theta, beta, phi, p, r."""
    f = sixdof.derivative_function(trim.params, "static")
    v = [*np.asarray(trim.x)[list(sixdof.REDUCED)], *trim.u]
    h = 1e-3
    cols = []
    for g in (0, 2, 1):  # u_g, w_g, v_g among f's (u_g, v_g, w_g)
        gp, gm = [0.0] * 3, [0.0] * 3
        gp[g], gm[g] = h, -h
        d = (np.array(f(*v, *gp)) - np.array(f(*v, *gm))) / (2 * h)
        vt, al, be, ph, th, p, q, r = d[:8]
        cols.append([vt, th - al, q, th, be, ph, p, r])
    return np.array(cols).T


def test_the_linear_plant_names_its_variables_and_its_gust_response():
    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    trim = trim_six_dof(502.0, 500.0)
    nl = NonlinearPlant("f16", trim, "static", axes="all")
    plant = nonlinear6.linear_plant6(nl)
    assert plant.name == "f16_nonlinear"
    assert plant.state_names == nonlinear6.STATES6 and plant.input_names == nonlinear6.INPUTS6
    assert plant.state_units == ("ft/s", "rad", "rad/s", "rad", "rad", "rad", "rad/s", "rad/s")
    assert plant.input_units == ("rad", "1", "rad", "rad")
    ad = plant.airdata
    names = nonlinear6.STATES6
    assert (ad.airspeed, ad.flight_path, ad.pitch, ad.sideslip) == (
        names.index("V_t"), names.index("gamma_fp"), names.index("theta"),
        names.index("beta"))
    assert ad.trim_airspeed == 502.0
    want = _gust_response(trim)
    assert ad.gust_inputs.shape == (8, 3)
    np.testing.assert_allclose(ad.gust_inputs, want, rtol=1e-5, atol=1e-9)
    assert plant.description == (
        "Stevens & Lewis F-16, six degrees of freedom, linearised at V_t = 502 ft/s, h = 500 "
        "ft, gamma = 0 deg, xcg = 0.35, wings level; deviations from trim (gamma_fp = theta "
        "- alpha); nonlinear six-degree-of-freedom equations simulated about the trim "
        "(engine static); the laws are designed on this linearisation")
    linear = nonlinear6.linear_plant6(nl, simulated=False)
    assert linear.description.endswith(
        "(gamma_fp = theta - alpha); this linearisation simulated (simulate: linearised)")


def test_the_linear_plant_of_a_turn_says_so():
    from smcsq.f16.model import F16Parameters
    from smcsq.f16.turn import trim_six_dof
    from smcsq.simulation.scenario import NonlinearPlant

    trim = trim_six_dof(502.0, 0.0, 0.0, 0.3, params=F16Parameters(xcg=0.3))
    plant = nonlinear6.linear_plant6(NonlinearPlant("f16", trim, "static", axes="all"))
    bank = f"{math.degrees(trim.phi):.4g}"
    assert (f"xcg = 0.3, turning at 0.3 rad/s, bank {bank} deg; deviations from trim"
            in plant.description)


def test_finite_rates_whose_sum_overflows_are_inside_not_a_crash():
    # phi, theta, p, q, r and the power are not range variables: finite is inside, even
    # when their sum overflows (this raised AssertionError: inspect6 said outside, the
    # named check found nothing outside); a non-finite one is still named
    v = _v(p=1e308, q=1e308)
    stop, key, cells = inspect6(0.0, v)
    assert stop is None and key[3] == 1e308 and key[10] == 1e308 and cells
    stop = inspect6(0.0, _v(p=1e308, q=1e308, r=math.inf))[0]
    assert stop is not None and stop.variable == "r" and stop.value == math.inf


def test_every_bound_of_the_data_range_is_inside():
    def exactly(target_deg: float) -> float:
        """A radian value whose degrees are exactly target_deg."""
        x = target_deg / RAD_TO_DEG
        for _ in range(8):
            if x * RAD_TO_DEG == target_deg:
                return x
            x = math.nextafter(x, math.inf if x * RAD_TO_DEG < target_deg else -math.inf)
        raise AssertionError(target_deg)

    a_sound = speed_of_sound_one(500.0)
    for changes in ({"alpha": exactly(-10.0)}, {"alpha": exactly(45.0)},
                    # (no float x has x * 180/pi == +-30.0 exactly: beta_air never
                    # equals its bounds)
                    {"elevator": -25.0}, {"elevator": 25.0}, {"aileron": -21.5},
                    {"aileron": 21.5}, {"rudder": -30.0}, {"rudder": 30.0}, {"h": 0.0},
                    {"h": 50000.0, "V_t": 400.0}, {"throttle": 0.0}, {"throttle": 1.0},
                    {"V_t": a_sound},  # Mach 1 exactly
                    {"V_t": 5e-324}):  # Mach 0: the airspeed's quotient underflows
        v = _v(**changes)
        assert _violation(v) is None, changes
        stop, _, cells = inspect6(0.0, v)
        assert stop is None and len(cells) == 8, changes
    # at the upper ends the cells are the last ones (alpha 45 deg: floor 9, clamped to 8)
    top = _v(alpha=exactly(45.0), elevator=25.0, h=50000.0, V_t=speed_of_sound_one(50000.0))
    assert inspect6(0.0, top)[2][:5] == (8, 0, 1, 4, 4)
    assert inspect6(0.0, _v(elevator=-25.0))[2][2] == -2
    # the throttle commanding military power exactly (64.94 thr = 50.0 to the bit) is on
    # the military side of that break
    assert 64.94 * (50.0 / 64.94) == 50.0
    assert inspect6(0.0, _v(throttle=50.0 / 64.94))[2][5:7] == (False, True)
    # just outside each: the named check's variable
    for changes, name in (({"alpha": math.nextafter(exactly(45.0), 1.0)}, "alpha"),
                          ({"h": math.nextafter(0.0, -1.0)}, "h"),
                          ({"throttle": math.nextafter(1.0, 2.0)}, "throttle"),
                          ({"V_t": math.nextafter(a_sound, 2e3)}, "mach")):
        stop = inspect6(0.0, _v(**changes))[0]
        assert stop is not None and stop.variable == name, changes


def test_no_speed_or_no_airspeed_is_an_exit():
    for changes in ({"V_t": 0.0, "u_g": -10.0}, {"V_t": -5.0, "u_g": -10.0},
                    {"V_t": 100.0, "u_g": 100.0}, {"V_t": -1.0}):
        stop = inspect6(0.0, _v(**changes))[0]
        assert stop is not None and stop.variable == "V_t", changes


@pytest.mark.parametrize("gust", ["u_g", "v_g", "w_g"])
def test_each_gust_component_alone_acts_air_relative(gust):
    v = _v(phi=0.4, **{gust: 12.0})
    v_air, a_deg, b_deg = _air(v)
    stop, key, _ = inspect6(0.0, v)
    assert stop is None
    assert key[0] == pytest.approx(v_air, rel=1e-15) and key[1] == pytest.approx(a_deg, rel=1e-13)
    assert key[8] == pytest.approx(b_deg, rel=1e-13, abs=1e-15)
