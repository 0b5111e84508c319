"""Gusts in the loop, seeds and Monte Carlo (thesis 4.2.3.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from smcsq import simulation
from smcsq.cli import app
from smcsq.controllers import design_laws
from smcsq.metrics import rms
from smcsq.montecarlo import run_monte_carlo
from smcsq.spec import Gust

from .conftest import CONFIGS, assert_rejected, scenario, shortened

runner = CliRunner()


def run_metrics(tmp_path, *args):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(CONFIGS / "aircraft_gust.yaml"), "--out",
                                 str(out), "--no-plots", *args])
    assert result.exit_code == 0, result.output
    return out / "aircraft_gust"


def test_same_seed_gives_byte_identical_files_and_other_seed_another_gust(tmp_path):
    a = run_metrics(tmp_path / "a")
    b = run_metrics(tmp_path / "b")
    for name in ("metrics.csv", "timeseries.csv", "manifest.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    c = run_metrics(tmp_path / "c", "--seed", "7")
    ts_a = pd.read_csv(a / "timeseries.csv")
    ts_c = pd.read_csv(c / "timeseries.csv")
    assert not np.allclose(ts_a["u_g"], ts_c["u_g"])
    assert (a / "metrics.csv").read_bytes() != (c / "metrics.csv").read_bytes()
    assert '"seed": 7' in (c / "manifest.json").read_text()


def test_gust_off_equals_gust_free_scenario_exactly():
    gust = scenario("aircraft_gust")
    plain = scenario("aircraft_flight_path")
    off = dataclasses.replace(gust, gust=None)
    assert off.simulation == plain.simulation and off.controllers == plain.controllers
    _, a = simulation.run(off)
    _, b = simulation.run(plain)
    for name in a:
        np.testing.assert_array_equal(a[name].x, b[name].x)
        np.testing.assert_array_equal(a[name].u_cmd, b[name].u_cmd)


def test_disabled_gust_in_the_file_is_off(tmp_path):
    text = (CONFIGS / "aircraft_gust.yaml").read_text().replace(
        "  altitude: 500.0", "  enabled: false\n  altitude: 500.0")
    path = tmp_path / "off.yaml"
    path.write_text(text)
    from smcsq.config import load_scenario

    assert load_scenario(path).spec.gust is None


def test_output_injection_disturbs_what_is_tracked_and_measured():
    spec = shortened(scenario("aircraft_gust"), 5.0)
    _, trajectories = simulation.run(spec)
    tr = trajectories["squaring"]
    V = spec.plant.airdata.trim_airspeed
    np.testing.assert_allclose(tr.y[:, 0] - tr.x[:, 0], -tr.channels["u_g"], atol=1e-12)
    np.testing.assert_allclose(tr.y[:, 1] - tr.x[:, 1], tr.channels["w_g"] / V, atol=1e-15)
    np.testing.assert_array_equal(tr.y[:, 2:], tr.x[:, 2:])
    np.testing.assert_allclose(tr.channels["alpha_g"], tr.channels["w_g"] / V)


@pytest.mark.parametrize("injection", [pytest.param("output", marks=pytest.mark.slow),
                                       "plant"])
def test_gust_loop_matches_radau_with_the_same_gust(injection):
    # (The output case feeds the rough gust through gains ~3e5: Radau needs ~10 s.)
    horizon = 1.0
    spec = shortened(scenario("aircraft_gust"), horizon)
    spec = dataclasses.replace(spec, gust=Gust(spec.gust.parameters, injection))
    _, trajectories = simulation.run(spec)
    tr = trajectories["squaring"]
    law = design_laws(spec.plant, spec.design, ["squaring"])["squaring"]
    A, B = spec.plant.A, spec.plant.B
    V = spec.plant.airdata.trim_airspeed
    t = tr.t
    u_g, w_g = tr.channels["u_g"], tr.channels["w_g"]

    def gusts(s):  # first-order hold between samples, as the simulator does
        return np.interp(s, t, u_g), np.interp(s, t, w_g)

    def f(s, x):
        ug, wg = gusts(s)
        xd = np.array([np.sin(s), -np.cos(s), np.sin(s), -np.cos(s)])
        xdd = np.array([np.cos(s), np.sin(s), np.cos(s), np.sin(s)])
        y = x.copy()
        dx = np.zeros(4)
        if injection == "output":
            y[0] -= ug
            y[1] += wg / V
        else:
            dx = -A[:, 0] * ug - A[:, 3] * wg / V
        u = -law.Kx @ y + law.Fd @ xd + law.Fdd @ xdd
        return A @ x + B @ u + dx

    sol = solve_ivp(f, (0, horizon), np.zeros(4), method="Radau", t_eval=t[::10], rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    # V_t reaches ~10 ft/s: 1e-6 relative to the state scale.
    assert np.abs(sol.y.T - tr.x[::10]).max() < 1e-6 * max(1.0, np.abs(tr.x).max())


def test_monte_carlo_squaring_beats_pseudo_inverse_over_20_seeds():
    spec = scenario("aircraft_gust")
    mc = run_monte_carlo(spec, 20)
    frame = mc.frame()
    sel = frame[(frame["variable"] == "gamma_fp") & (frame["metric"] == "rms_error")]
    means = sel.groupby("controller")["value"].mean()
    assert means["squaring"] < means["pseudo_inverse"]
    assert sel["seed"].nunique() == 20 and sorted(sel["realisation"].unique()) == list(range(20))


def test_each_realisation_is_reproducible_alone():
    spec = shortened(scenario("aircraft_gust"), 2.0)
    mc = run_monte_carlo(spec, 5, batch=3)
    seed = mc.seeds[4]
    _, single = simulation.run(dataclasses.replace(spec, seed=seed))
    frame = mc.frame()
    row = frame[(frame["realisation"] == 4) & (frame["controller"] == "squaring")
                & (frame["variable"] == "gamma_fp") & (frame["metric"] == "rms_error")]
    tr = single["squaring"]
    assert row["value"].iloc[0] == pytest.approx(rms(tr.t, tr.error)[1], rel=1e-12)
    # Realisations differ from each other.
    values = frame[(frame["controller"] == "squaring") & (frame["variable"] == "V_t")
                   & (frame["metric"] == "rms_error")]["value"]
    assert values.nunique() == 5


def test_monte_carlo_command_writes_tables_and_plot(tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(CONFIGS / "aircraft_gust.yaml"), "--out",
                                 str(out), "--monte-carlo", "4", "--seed", "3"])
    assert result.exit_code == 0, result.output
    d = out / "aircraft_gust_montecarlo"
    table = pd.read_csv(d / "montecarlo.csv")
    assert list(table.columns[:2]) == ["realisation", "seed"]
    assert table["realisation"].nunique() == 4
    summary = pd.read_csv(d / "montecarlo_summary.csv")
    assert {"mean", "std", "p05", "p95"} <= set(summary.columns)
    row = summary[(summary.controller == "squaring") & (summary.variable == "gamma_fp")
                  & (summary.metric == "rms_error")].iloc[0]
    vals = table[(table.controller == "squaring") & (table.variable == "gamma_fp")
                 & (table.metric == "rms_error")]["value"]
    assert row["mean"] == pytest.approx(vals.mean()) and row["std"] == pytest.approx(vals.std())
    assert (d / "montecarlo.png").stat().st_size > 10_000
    assert "squaring" in result.output and "/4" in result.output


def test_monte_carlo_of_a_deterministic_scenario_is_refused(tmp_path):
    result = runner.invoke(app, ["run", str(CONFIGS / "msd_track_cart3.yaml"), "--out",
                                 str(tmp_path / "o"), "--monte-carlo", "3"])
    assert result.exit_code == 2 and "random disturbance" in result.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("old, new, field, text", [
    ("altitude: 500.0", "altitude: -5.0", "gust.altitude", ">= 0"),
    ("intensity: moderate", "intensity: stormy", "gust.intensity", "moderate"),
    ("spec: MIL-F-8785C", "spec: MIL-X", "gust.spec", "MIL-HDBK-1797"),
    ("altitude: 500.0", "altitude: 500.0\n  airspeed: -3", "gust.airspeed", "> 0"),
    ("injection: output", "injection: cabin", "gust.injection", "'plant'"),
])
def test_bad_gust_parameters_exit_2(tmp_path, old, new, field, text):
    source = (CONFIGS / "aircraft_gust.yaml").read_text()
    assert old in source
    assert_rejected(tmp_path, source.replace(old, new), field, text)


def test_gust_needs_an_aircraft(tmp_path):
    source = (CONFIGS / "msd_track_cart3.yaml").read_text()
    assert_rejected(tmp_path, source + "gust: {altitude: 500, intensity: moderate}\n", "gust",
                    "gusts need an aircraft plant", command="validate")


def test_batched_monte_carlo_scoring_equals_scoring_each_run():
    # The Monte Carlo path scores full-length realisations together; a diverging one
    # (a tiny divergence threshold) is scored alone. Both must equal the one-run path.
    import dataclasses

    from smcsq.metrics import run_rows

    spec = scenario("aircraft_gust")
    sim = dataclasses.replace(spec.simulation, t_final=2.0)
    spec = dataclasses.replace(spec, simulation=sim)
    prepared = simulation.prepare(spec)
    seeds = simulation.realisation_seeds(3, 4)
    exo = simulation.exogenous_inputs(prepared, seeds)
    for c in spec.controllers:
        scored = simulation.score_controller(prepared, c.name, seeds, exo)
        for b, tr in enumerate(simulation.run_controller(prepared, c.name, seeds, exo)):
            one = run_rows(tr.t, tr.y, tr.x_ref, tr.u_cmd, tr.u_applied, tr.s,
                           spec.plant.state_names, spec.plant.input_names, spec.metrics,
                           tr.diverged, tr.divergence_time)
            assert [r[:2] for r in scored[b]] == [r[:2] for r in one]
            np.testing.assert_allclose([r[2] for r in scored[b]], [r[2] for r in one],
                                       rtol=1e-10, atol=1e-13)
    # A divergence threshold between the realisations' peaks makes some of them stop
    # early: those are scored one by one, the rest together.
    peaks = sorted(np.abs(tr.x).max() for tr in simulation.run_controller(
        prepared, "pseudo_inverse", seeds, exo))
    low = dataclasses.replace(spec, simulation=dataclasses.replace(
        sim, divergence_threshold=0.5 * (peaks[1] + peaks[2])))
    prepared = simulation.prepare(low)
    scored = simulation.score_controller(prepared, "pseudo_inverse", seeds, exo)
    trs = simulation.run_controller(prepared, "pseudo_inverse", seeds, exo)
    assert sum(tr.diverged for tr in trs) == 2
    for b, tr in enumerate(trs):
        one = run_rows(tr.t, tr.y, tr.x_ref, tr.u_cmd, tr.u_applied, tr.s,
                       spec.plant.state_names, spec.plant.input_names, low.metrics,
                       tr.diverged, tr.divergence_time)
        assert [r[:2] for r in scored[b]] == [r[:2] for r in one]
        np.testing.assert_allclose([r[2] for r in scored[b]], [r[2] for r in one],
                                   rtol=1e-10, atol=1e-13)
