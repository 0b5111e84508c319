"""Issue 25 in scenario files: the ``f16_servos`` preset, the ``f16_lateral`` plant and the
six-degree-of-freedom ``f16_nonlinear`` (``axes: all``), checked against independent
computations (the book's lateral modes, the six-degree-of-freedom linearisation, a
tight Radau integration of the book's equations written here from
:func:`smcsq.f16.sixdof.state_derivative`)."""

from __future__ import annotations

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
    ({"plant": {"model": "f16_nonlinear", "axes": "sideways"}}, "plant", "all"),
    ({"plant": {"model": "f16_nonlinear", "turn_rate": 0.1}}, "plant.turn_rate",
     "axes: all"),
    ({"plant": {"model": "f16_lateral", "turn_rate": 2.0}}, "plant.turn_rate",
     "outside"),
    ({"plant": {"model": "f16_lateral", "V_t": 150.0, "turn_rate": 0.4}}, "plant",
     "no"),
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
    assert np.max(err) < 2e-4, err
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
