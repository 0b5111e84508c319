"""Issue 25 in scenario files: the ``f16_servos`` preset, the ``f16_lateral`` plant and the
six-degree-of-freedom ``f16_nonlinear`` (``axes: all``), checked against independent
computations (the book's lateral modes, the six-degree-of-freedom linearisation, a
tight Radau integration of the book's equations written here from
:func:`smcsq.f16.sixdof.state_derivative`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from smcsq.cli import app
from smcsq.control.laws import design_laws
from smcsq.f16 import sixdof
from smcsq.f16.linearise import linearise_six_dof
from smcsq.f16.model import F16Parameters
from smcsq.f16.turn import trim_six_dof
from smcsq.files.config import Source, load_scenario, scenario_from_data
from smcsq.simulation.runner import prepare, run_controller

from .conftest import CONFIGS

runner = CliRunner()

LATERAL = {
    "name": "lat",
    "plant": {"model": "f16_lateral"},
    "controllers": ["squaring"],
    "design": {"Q": {"track": ["phi", "beta"], "weight": 10.0}, "R": [1.0, 1.0],
               "gamma": 2.0},
    "references": {"phi": {"type": "sine", "amplitude": 0.5, "frequency": 0.3}},
    "simulation": {"t_final": 2.0, "dt": 0.01},
}


def spec_of(data: dict):
    return scenario_from_data(Source(data, "t.yaml", {})).spec


# --- the preset -----------------------------------------------------------------------

def test_f16_servos_are_the_books_about_the_trim():
    spec = load_scenario(CONFIGS / "f16_rudder_failure.yaml").spec
    trim = spec.nonlinear.trim
    acts = dict(zip(spec.plant.input_names, spec.actuators, strict=True))
    book = {"elevator": (trim.elevator_deg, 25.0, 60.0), "aileron": (trim.aileron_deg, 21.5, 80.0),
            "rudder": (trim.rudder_deg, 30.0, 120.0)}
    for name, (t, limit, rate) in book.items():
        a = acts[name]
        assert math.degrees(a.lower) + t == pytest.approx(-limit, abs=1e-9)
        assert math.degrees(a.upper) + t == pytest.approx(limit, abs=1e-9)
        assert -limit <= math.degrees(a.lower) + t and math.degrees(a.upper) + t <= limit
        assert a.rate_limit == pytest.approx(math.radians(rate))
        assert a.time_constant == pytest.approx(1.0 / 20.2)
    thr = acts["throttle"]
    assert (thr.lower + trim.throttle, thr.upper + trim.throttle) == pytest.approx((0.0, 1.0))
    assert thr.rate_limit is None and thr.time_constant is None
    # the override keeps the preset's other fields
    assert acts["rudder"].effectiveness == 0.0 and acts["rudder"].effectiveness_onset == 10.0


def test_a_preset_field_is_overridden_per_input():
    data = {**LATERAL, "actuators": {"preset": "f16_servos",
                                     "aileron": {"rate_limit": 0.5, "limits": [-0.1, 0.2]}}}
    ail, rdr = spec_of(data).actuators
    assert (ail.rate_limit, ail.lower, ail.upper) == (0.5, -0.1, 0.2)
    assert ail.time_constant == pytest.approx(1 / 20.2)
    assert rdr.rate_limit == pytest.approx(math.radians(120.0))


BAD = [
    # (change to LATERAL, field, line, text)
    ({"plant": {"model": "mass_spring_damper"}, "design": {"Q": {"track": "cart1_pos"},
      "R": 1.0, "gamma": 1.0}, "references": {}, "actuators": {"preset": "f16_servos"}},
     "actuators.preset", "fits the F-16 plants"),
    ({"actuators": {"aileron": "f16_servos"}}, "actuators.aileron", "preset: f16_servos"),
    ({"plant": {"model": "f16_nonlinear", "axes": "sideways"}}, "plant.axes",
     "'longitudinal' or 'all'"),
    ({"plant": {"model": "f16_nonlinear", "turn_rate": 0.1}}, "plant.turn_rate",
     "axes: all"),
    ({"plant": {"model": "f16_lateral", "turn_rate": 2.0}}, "plant.turn_rate",
     "outside"),
    ({"plant": {"model": "f16_lateral", "V_t": 150.0, "turn_rate": 0.4}}, "plant.turn_rate",
     "no coordinated turn trim"),
    ({"plant": {"model": "f16_nonlinear"}, "design": {"Q": {"track": "phi"},
      "R": [1.0, 1.0], "gamma": 1.0}, "references": {}}, "design.Q.track", "phi"),
]


@pytest.mark.parametrize("change, field, text", BAD)
def test_bad_f16_inputs_exit_2_naming_the_field_and_writing_nothing(tmp_path, change, field,
                                                                     text):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**LATERAL, **change}, sort_keys=False))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "--no-plots"])
    assert result.exit_code == 2, result.output
    assert f"field '{field}" in result.output, result.output
    assert "bad.yaml:" in result.output  # the line
    assert text in result.output and "Traceback" not in result.output
    assert not out.exists() or not any(out.rglob("*"))


# --- the linear lateral plant -----------------------------------------------------------

def test_f16_lateral_is_the_six_dof_linearisation_and_has_the_books_modes():
    spec = spec_of({**LATERAL, "plant": {"model": "f16_lateral", "altitude": 0.0}})
    p = spec.plant
    assert p.state_names == ("beta", "phi", "p", "r") and p.input_names == ("aileron", "rudder")
    point = trim_six_dof(502.0, 0.0, 0.0, params=F16Parameters(xcg=0.30))
    lin = linearise_six_dof(point)
    idx = [2, 3, 6, 8]  # beta, phi, p, r in the linearisation's states (psi 5 dropped)
    np.testing.assert_allclose(p.A, lin.A[np.ix_(idx, idx)], rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.B, lin.B[np.ix_(idx, [2, 3])] * 180 / math.pi, atol=1e-12)
    eig = np.sort_complex(np.linalg.eigvals(p.A))
    # Stevens & Lewis Example 3.8-1: roll -3.601, Dutch roll -0.4399 +- 3.220j, spiral -0.0128
    assert eig[0] == pytest.approx(-3.601, abs=5e-4)
    assert eig[1] == pytest.approx(-0.4399 - 3.220j, abs=5e-4)
    assert eig[3] == pytest.approx(-0.0128, abs=5e-5)


def test_the_four_laws_run_on_the_lateral_plant_unchanged():
    spec = load_scenario(CONFIGS / "f16_lateral_bank.yaml").spec
    assert spec.plant.n == 4 and spec.plant.m == 2
    assert [c.name for c in spec.controllers] == ["pseudo_inverse", "squaring",
                                                  "squaring_exact", "lqr"]
    pr = prepare(spec)
    for c in spec.controllers:
        tr = run_controller(pr, c.name)[0]
        assert not tr.diverged and np.all(np.isfinite(tr.x))
    # The legacy law cannot bank: phi has no input of its own (B's phi row is zero), so
    # pinv(B) annihilates gamma phi_d and the aircraft stays wings level.
    B = spec.plant.B
    assert np.all(B[1] == 0.0)
    tr = run_controller(pr, "pseudo_inverse")[0]
    assert np.max(np.abs(tr.x)) < 1e-12


# --- the six-degree-of-freedom nonlinear plant -----------------------------------------

SIX = {
    "name": "six",
    "plant": {"model": "f16_nonlinear", "V_t": 502.0, "altitude": 10000.0, "axes": "all"},
    "controllers": ["squaring", "lqr"],
    "design": {"Q": {"track": ["phi", "beta"], "weight": 10.0}, "R": [1.0, 1.0, 1.0, 1.0],
               "gamma": 2.0},
    "references": {"phi": {"type": "sine", "amplitude": 0.5, "frequency": 0.3141592653589793}},
    "simulation": {"t_final": 6.0, "dt": 0.01},
}


def _radau_six(spec, law_name, t_eval):
    """The loop written from the book's equations: u = -Kx x + Fd x_d + Fdd xdot_d on
    the deviations [V_t, theta - alpha, q, theta, beta, phi, p, r], no actuators."""
    nl = spec.nonlinear
    trim = nl.trim
    law = design_laws(spec.plant, spec.design, [law_name])[law_name]
    x_trim, u_trim = np.array(trim.x), np.array(trim.u)
    V, A, B, PH, TH, P, Q, R = (sixdof.VT, sixdof.ALPHA, sixdof.BETA, sixdof.PHI,
                                sixdof.THETA, sixdof.P, sixdof.Q, sixdof.R)

    def dev(X):
        d = X - x_trim
        return np.array([d[V], d[TH] - d[A], d[Q], d[TH], d[B], d[PH], d[P], d[R]])

    def f(t, X):
        vals = [s.evaluate(np.asarray(t, dtype=float)) for s in spec.references]
        xd = np.array([v[0] for v in vals])
        xdd = np.array([v[1] for v in vals])
        u = -law.Kx @ dev(X) + law.Fd @ xd + law.Fdd @ xdd  # [el, thr, ail, rdr]
        book = u_trim + np.array([u[1], *np.degrees([u[0], u[2], u[3]])])
        return sixdof.state_derivative(X, book, trim.params, "static")

    sol = solve_ivp(f, (t_eval[0], t_eval[-1]), x_trim.copy(), method="Radau", t_eval=t_eval,
                    rtol=1e-10, atol=1e-12)
    assert sol.status == 0
    return np.array([dev(X) for X in sol.y.T]), sol.y.T


@pytest.mark.parametrize("law", ["squaring", "lqr"])
def test_the_six_dof_run_is_an_independent_radau_integration(law):
    spec = spec_of(SIX)
    tr = run_controller(prepare(spec), law)[0]
    assert tr.path == "nonlinear" and not tr.diverged
    x, _ = _radau_six(spec, law, tr.t)
    scale = np.max(np.abs(x), axis=0) + 1e-9
    err = np.max(np.abs(tr.x - x), axis=0) / scale
    assert np.max(err) < 1e-4, err  # measured 3.4e-5 (squaring, q), 6.9e-6 (lqr)
    assert np.max(np.abs(x[:, 5])) > 0.3  # it banks (phi), so the lateral axes are exercised
    # the turn-coordination constraint's ingredient: the sideslip stays small
    assert np.max(np.abs(x[:, 4])) < 0.01


def test_axes_all_linearisation_is_the_six_dof_blocks():
    spec = spec_of(SIX)
    p = spec.plant
    point = trim_six_dof(502.0, 10000.0, 0.0, params=F16Parameters(xcg=0.30))
    lin = linearise_six_dof(point)
    lat = lin.lateral()
    lon = lin.longitudinal()  # [V_t, alpha, theta, q]
    i = {s: k for k, s in enumerate(p.state_names)}
    li = [i[s] for s in ("beta", "phi", "p", "r")]
    np.testing.assert_allclose(p.A[np.ix_(li, li)], lat.A, atol=1e-12)
    np.testing.assert_allclose(p.B[np.ix_(li, [2, 3])], lat.B, atol=1e-12)
    # Wings level the axes couple only through the engine's angular momentum h_e: its
    # gyroscopic moment gives q' = ... - C7 h_e r, p' = ... + C4 h_e q, r' = ... + C9 h_e q
    # (sixdof module docstring); every other cross entry is zero.
    lo = [i[s] for s in ("V_t", "gamma_fp", "q", "theta")]
    c = point.params.inertia_constants()
    he = point.params.engine_momentum
    gyro = np.zeros((8, 8))
    gyro[i["q"], i["r"]] = -c[6] * he
    gyro[i["p"], i["q"]] = c[3] * he
    gyro[i["r"], i["q"]] = c[8] * he
    np.testing.assert_allclose(p.A[np.ix_(lo, li)], gyro[np.ix_(lo, li)], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(p.A[np.ix_(li, lo)], gyro[np.ix_(li, lo)], rtol=1e-6, atol=1e-9)
    assert abs(gyro[i["q"], i["r"]]) > 1e-3
    # the longitudinal block in the coordinates (V_t, theta - alpha, q, theta)
    Tm = np.array([[1, 0, 0, 0], [0, -1, 1, 0], [0, 0, 0, 1], [0, 0, 1, 0]], dtype=float)
    np.testing.assert_allclose(p.A[np.ix_(lo, lo)], Tm @ lon.A @ np.linalg.inv(Tm),
                               atol=1e-9)


def test_a_lost_rudder_is_not_used_and_the_run_stays_in_the_data_range():
    spec = load_scenario(CONFIGS / "f16_rudder_failure.yaml").spec
    pr = prepare(spec)
    j = spec.plant.input_names.index("rudder")
    for c in spec.controllers:
        tr = run_controller(pr, c.name)[0]
        after = tr.t >= 10.0 + 1e-9
        assert np.all(tr.u_applied[after, j] == 0.0), c.name
        assert not tr.diverged, c.name


# --- the lateral gust and the coordinated turn ----------------------------------------

def test_the_lateral_gust_filter_has_the_dryden_spectrum_and_variance():
    from scipy.integrate import quad
    from scipy.linalg import solve_continuous_lyapunov

    from smcsq.models import dryden

    for spec in ("MIL-F-8785C", "MIL-HDBK-1797"):
        p = dryden.dryden_parameters(altitude=500.0, airspeed=502.0, intensity="moderate",
                                     spec=spec)
        A, B, C = dryden.lateral_filter(p)
        # |H(jw)|^2 of the realisation is the analytic PSD ...
        for w in (0.01, 0.3, 1.0, 7.0):
            H = (C @ np.linalg.solve(1j * w * np.eye(2) - A, B))[0, 0]
            assert abs(H) ** 2 == pytest.approx(float(dryden.lateral_psd(p, w)), rel=1e-12)
        # ... whose integral is sigma_v^2 = sigma_u^2 (the note's 39.18 (ft/s)^2), and the
        # stationary covariance of the filter (noise intensity pi) says the same
        total = quad(lambda w, p=p: float(dryden.lateral_psd(p, w)), 0, np.inf, limit=200)[0]
        assert total == pytest.approx(p.sigma_u ** 2, rel=1e-6)
        P = solve_continuous_lyapunov(A, -math.pi * B @ B.T)
        assert (C @ P @ C.T)[0, 0] == pytest.approx(p.sigma_u ** 2, rel=1e-12)
    assert p.sigma_u == pytest.approx(6.2596, abs=5e-5)


def test_the_turn_config_flies_its_trim_with_the_three_gust_components():
    spec = load_scenario(CONFIGS / "f16_coordinated_turn.yaml").spec
    trim = spec.nonlinear.trim
    assert math.degrees(trim.phi) == pytest.approx(30.0, abs=1e-9)
    # the book's turn-coordination constraint (Stevens & Lewis eq. 3.6-5), computed here:
    # tan(phi) = G cos(beta)/cos(alpha) (a - b^2 + b tan(alpha) sqrt(c (1 - b^2) + G^2
    # sin^2 beta)) / (a^2 - b^2 (1 + c tan^2 alpha)), G = psi' V/g, gamma = 0 (b = 0)
    g = trim.params.gravity
    G = trim.turn_rate * trim.airspeed / g
    al, be = trim.alpha, trim.beta
    a = 1.0 - G * math.tan(al) * math.sin(be)
    c = 1.0 + G * G * math.cos(be) ** 2
    phi = math.atan(G * math.cos(be) / math.cos(al)
                    * (a + 0.0 * math.sqrt(c)) / (a * a))
    assert trim.phi == pytest.approx(phi, abs=1e-9)
    assert trim.residual < 1e-9
    # a steady turn: the body rates are the turn rate's projection (Euler kinematics) and
    # the state derivative is zero but for the heading and the position
    w = trim.turn_rate
    assert (trim.p, trim.q, trim.r) == pytest.approx(
        (-w * math.sin(trim.theta), w * math.sin(trim.phi) * math.cos(trim.theta),
         w * math.cos(trim.phi) * math.cos(trim.theta)), abs=1e-12)
    xd = sixdof.state_derivative(trim.x, trim.u, trim.params, "static")
    assert np.max(np.abs(xd[list(sixdof.REDUCED)])) < 1e-7
    assert xd[sixdof.PSI] == pytest.approx(w, rel=1e-9)
    assert spec.gust.lateral and spec.gust.injection == "plant"
    assert spec.plant.airdata.gust_inputs.shape == (8, 3)
    pr = prepare(spec)
    tr = run_controller(pr, "lqr")[0]
    assert not tr.diverged
    # v_g drives the sideslip: without it the sideslip error is several times smaller
    quiet = prepare(dataclasses.replace(spec, gust=dataclasses.replace(spec.gust,
                                                                         lateral=False)))
    tq = run_controller(quiet, "lqr")[0]
    b = spec.plant.state_names.index("beta")
    assert np.std(tr.x[:, b]) > 2.0 * np.std(tq.x[:, b])


@pytest.mark.parametrize("gust, field, text", [
    ({"lateral": True}, "gust.lateral", "six-degree-of-freedom"),
    ({"injection": "output"}, "gust.injection", "injection: plant"),
])
def test_bad_gusts_exit_2(tmp_path, gust, field, text):
    data = {**SIX, "gust": {"altitude": 10000.0, "intensity": "moderate",
                            "injection": "plant", **gust}}
    if field == "gust.lateral":
        data["plant"] = {"model": "f16_nonlinear", "altitude": 500.0}
        data["design"] = {"Q": {"track": "gamma_fp"}, "R": [1.0, 1.0], "gamma": 1.0}
        data["references"] = {}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert f"field '{field}'" in result.output and text in result.output
    assert "Traceback" not in result.output


# --- physics identities ------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_gyroscopic_moment_is_minus_omega_cross_h_and_does_no_work(seed):
    """With the inertia constants formed from the tensor, the engine's angular momentum
    h = (h_e, 0, 0) changes the body-rate derivatives by exactly I^-1 (-omega x h), computed
    here from the inertia tensor, and that change does no work: omega . I d(omega) = 0
    (the rotational kinetic energy's rate is the aerodynamic moments' alone)."""
    rng = np.random.default_rng(seed)
    p0 = F16Parameters(xcg=0.30, inertia="tensor")
    p1 = dataclasses.replace(p0, engine_momentum=0.0)
    x = np.zeros(13)
    x[[sixdof.VT, sixdof.ALPHA, sixdof.BETA, sixdof.PHI, sixdof.THETA]] = (
        rng.uniform(400, 700), rng.uniform(-0.1, 0.3), rng.uniform(-0.2, 0.2),
        rng.uniform(-1, 1), rng.uniform(-0.5, 0.5))
    x[[sixdof.P, sixdof.Q, sixdof.R]] = rng.uniform(-0.5, 0.5, 3)
    x[sixdof.H], x[sixdof.POW] = 10000.0, 40.0
    u = [0.5, rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-10, 10)]
    d0 = sixdof.state_derivative(x, u, p0, "lag")
    d1 = sixdof.state_derivative(x, u, p1, "lag")
    rates = [sixdof.P, sixdof.Q, sixdof.R]
    dw = d0[rates] - d1[rates]
    inertia = np.array([[p0.ixx, 0, -p0.ixz], [0, p0.iyy, 0], [-p0.ixz, 0, p0.izz]])
    w = x[rates]
    h = np.array([p0.engine_momentum, 0.0, 0.0])
    np.testing.assert_allclose(dw, np.linalg.solve(inertia, -np.cross(w, h)), rtol=1e-10,
                               atol=1e-14)
    assert abs(w @ inertia @ dw) < 1e-12 * np.linalg.norm(inertia @ dw) * np.linalg.norm(w)
    # every other derivative is untouched by h_e
    others = [i for i in range(13) if i not in rates]
    np.testing.assert_array_equal(d0[others], d1[others])


def test_the_translational_energy_rate_is_the_power_of_the_non_gravity_forces():
    """V_t V_t' + g h' = (U X + V Y + W Z)/m with (X, Y, Z) the aerodynamic and thrust
    forces: gravity only trades airspeed for height. The forces are recovered from the
    body-axis accelerations that the model's V_t', alpha', beta' imply, so this checks the
    wind-axis equations and the navigation equation's h' against the body-axis gravity
    terms (three separately written parts of the model)."""
    p = F16Parameters(xcg=0.30)
    g = p.gravity
    rng = np.random.default_rng(5)
    for _ in range(3):
        x = np.zeros(13)
        vt, al, be, ph, th = (rng.uniform(400, 700), rng.uniform(-0.1, 0.3),
                              rng.uniform(-0.2, 0.2), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5))
        x[[sixdof.VT, sixdof.ALPHA, sixdof.BETA, sixdof.PHI, sixdof.THETA]] = vt, al, be, ph, th
        x[[sixdof.P, sixdof.Q, sixdof.R]] = rng.uniform(-0.5, 0.5, 3)
        x[sixdof.H], x[sixdof.POW] = 10000.0, 40.0
        u = [0.5, 1.0, 2.0, -3.0]
        d = sixdof.state_derivative(x, u, p, "lag")
        U = vt * math.cos(al) * math.cos(be)
        V = vt * math.sin(be)
        W = vt * math.sin(al) * math.cos(be)
        # body accelerations from the wind-axis derivatives (the inverse of the model's map)
        vtd, ald, bed = d[sixdof.VT], d[sixdof.ALPHA], d[sixdof.BETA]
        Ud = vtd * math.cos(al) * math.cos(be) - vt * (ald * math.sin(al) * math.cos(be)
                                                        + bed * math.cos(al) * math.sin(be))
        Vd = vtd * math.sin(be) + vt * bed * math.cos(be)
        Wd = vtd * math.sin(al) * math.cos(be) + vt * (ald * math.cos(al) * math.cos(be)
                                                        - bed * math.sin(al) * math.sin(be))
        pp, qq, rr = x[[sixdof.P, sixdof.Q, sixdof.R]]
        # U' = rV - qW - g sin th + X/m, ...: the force per unit mass
        X = Ud - (rr * V - qq * W - g * math.sin(th))
        Y = Vd - (pp * W - rr * U + g * math.cos(th) * math.sin(ph))
        Z = Wd - (qq * U - pp * V + g * math.cos(th) * math.cos(ph))
        lhs = vt * vtd + g * d[sixdof.H]
        assert lhs == pytest.approx(U * X + V * Y + W * Z, rel=1e-9, abs=1e-9)
        # the rotation terms do no work either: U (rV - qW) + V (pW - rU) + W (qU - pV) = 0
        assert U * (rr * V - qq * W) + V * (pp * W - rr * U) + W * (qq * U - pp * V) == \
            pytest.approx(0.0, abs=1e-9)


def test_a_rudder_stuck_at_trim_is_a_lost_rudder_wings_level():
    """The trim's rudder is 0 wings level, so stuck at its trim position (deviation 0) and
    effectiveness 0 apply the same (zero) deviation: the two configs' runs agree."""
    a = prepare(load_scenario(CONFIGS / "f16_rudder_failure.yaml").spec)
    b = prepare(load_scenario(CONFIGS / "f16_rudder_stuck.yaml").spec)
    assert a.spec.nonlinear.trim.rudder_deg == 0.0
    for name in ("squaring", "squaring_reconfigured"):
        ta, tb = run_controller(a, name)[0], run_controller(b, name)[0]
        np.testing.assert_allclose(ta.x, tb.x, rtol=0, atol=1e-9)


# --- the documentation page states the committed results ---------------------------------

def _golden(name: str) -> dict:
    import csv

    with open(CONFIGS.parent / "results" / name / "metrics.csv", encoding="utf-8") as fh:
        return {(r["controller"], r["variable"], r["metric"]): float(r["value"])
                for r in csv.DictReader(fh)}


def _agrees(value: float, printed: str) -> bool:
    digits = printed.replace("-", "").split("e")[0].replace(".", "").lstrip("0")
    return f"{value:.{max(len(digits), 1)}g}" == f"{float(printed):.{max(len(digits), 1)}g}"


def test_the_aircraft_page_states_the_committed_results():
    import re

    page = (CONFIGS.parent / "docs" / "aircraft.md").read_text(encoding="utf-8")
    sections = {"f16_lateral_bank": "## The lateral bank", "f16_rudder_failure":
                "## The rudder failure", "f16_coordinated_turn": "## The coordinated turn"}
    checked = 0
    for name, head in sections.items():
        part = page.split(head, 1)[1].split("\n## ", 1)[0]
        g = _golden(name)
        for row in re.findall(r"^\| (\w+) \| (.+) \|$", part, re.MULTILINE):
            law, cells = row[0], [c.strip() for c in row[1].split("|")]
            if law in ("law", "controller") or set(cells[0]) <= {"-"}:
                continue
            metrics = ([("phi", "max_abs_error@after_failure"),
                        ("beta", "max_abs_error@after_failure")] if name == "f16_rudder_failure"
                       else [("phi", "rms_error"), ("beta", "rms_error")])
            if name == "f16_rudder_failure":
                metrics = [metrics[1], metrics[0], ("beta", "rms_error")]
            for (var, metric), cell in zip(metrics, cells, strict=True):
                number = cell.split(" ")[0]
                value = g[(law, var, metric)]
                assert _agrees(value, number) or (value < 1e-12 and float(number) < 1e-12), \
                    (name, law, var, metric, value, cell)
                checked += 1
            assert g[(law, "total", "diverged")] == 0.0
    assert checked == 4 * 2 + 4 * 3 + 4 * 2


MINUS = "\N{MINUS SIGN}"


def test_the_aircraft_page_states_the_modes_and_the_gyroscopic_effect():
    page = (CONFIGS.parent / "docs" / "aircraft.md").read_text(encoding="utf-8")
    point = trim_six_dof(502.0, 10000.0, 0.0, params=F16Parameters(xcg=0.30))
    eig = linearise_six_dof(point).lateral().eigenvalues()
    roll, dutch, spiral = eig[0], eig[2], eig[3]
    assert (f"| 10 000 ft (this page's configs) | {roll.real:.4g} | {dutch.real:.4g} ± "
            f"{abs(dutch.imag):.4g}j | {spiral.real:.3g} |").replace("-", MINUS) in page
    both = []
    for he in (160.0, 0.0):
        p = F16Parameters(xcg=0.30, engine_momentum=he)
        t = trim_six_dof(502.0, 0.0, 0.0, 0.3, params=p)
        both.append(t)
        assert f"{t.rudder_deg:.4f}°".replace("-", MINUS) in page
        assert f"{t.aileron_deg:.4f}°" in page
        assert f"{t.beta * 1e4:.2f}e-4 rad" in page
        wl = trim_six_dof(502.0, 10000.0, 0.0, params=p)
        both.append(np.sort_complex(np.linalg.eigvals(linearise_six_dof(wl).block(
            ("V_t", "alpha", "theta", "q", "beta", "phi", "p", "r"),
            ("elevator", "throttle", "aileron", "rudder")).A)))
    shift = float(np.max(np.abs(both[1] - both[3])))
    assert f"at most {shift:.2g} rad/s".replace("e-06", "e-6") in page


def test_design_and_sweep_work_on_the_new_plants(tmp_path):
    result = runner.invoke(app, ["design", str(CONFIGS / "f16_lateral_bank.yaml")])
    assert result.exit_code == 0, result.output
    assert "states: beta, phi, p, r; inputs: aileron, rudder" in result.output
    sweep = tmp_path / "sw.yaml"
    base = yaml.safe_load((CONFIGS / "f16_rudder_failure.yaml").read_text())
    base["simulation"]["t_final"] = 12.0
    base["metrics"]["windows"]["after_failure"] = [10.0, 12.0]
    sweep.write_text(yaml.safe_dump({
        "name": "f16_sw", "base": base,
        "axes": [{"path": "design.Q.track", "label": "tracked", "values": ["phi", "beta"]}],
        "tables": {"rows": "tracked"}}, sort_keys=False))
    result = runner.invoke(app, ["sweep", str(sweep), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "f16_sw" / "sweep.csv").is_file()
