"""State estimation (issue 26): sensors that measure some states, Kalman and Luenberger
estimators as blocks of the loop, checked against python-control, the Riccati
solution's error covariance and the separation principle."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest

from smcsq.control.estimation import discretise
from smcsq.files.config import load_scenario
from smcsq.simulation import runner

from .conftest import assert_rejected

# A lightly damped oscillator, position measured, a white force on the velocity.
OSCILLATOR = """\
name: oscillator
plant:
  model: matrix
  A: [[0.0, 1.0], [-4.0, -0.4]]
  B: [[0.0], [1.0]]
  state_names: [pos, vel]
controllers:
  - {{law: lqr, name: kf, estimator: {{type: kalman}}{digital}}}
design: {{Q: [10.0, 1.0], R: 1.0, gamma: 1.0}}
sensors:
  - {{state: pos, noise: {{intensity: {r}, sample_time: {ts}}}}}
disturbances:
  - {{name: force, target: state, channel: vel, type: white_noise, intensity: {q},
     sample_time: {h}}}
seed: {seed}
simulation: {{t_final: {t_final}, dt: {h}}}
"""


def _load(tmp_path: Path, text: str):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_scenario(path).spec


def _oscillator(tmp_path: Path, *, digital: float | None = None, t_final: float = 10.0,
                h: float = 0.005, q: float = 1.0, r: float = 1e-3, ts: float | None = None,
                seed: int = 3):
    text = OSCILLATOR.format(digital="" if digital is None else f", sample_time: {digital}",
                             q=q, r=r, ts=ts or h, h=h, t_final=t_final, seed=seed)
    return _load(tmp_path, text)


A = np.array([[0.0, 1.0], [-4.0, -0.4]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])


def test_kalman_gain_is_python_controls_lqe(tmp_path):
    spec = _oscillator(tmp_path)
    est = runner.prepare(spec).estimators["kf"]
    L, P, E = control.lqe(A, np.array([[0.0], [1.0]]), C, [[1.0]], [[1e-3]])
    np.testing.assert_allclose(est.L, L, rtol=1e-9)
    np.testing.assert_allclose(est.P, P, rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(E), rtol=1e-9)


def test_digital_kalman_gain_is_python_controls_dlqe(tmp_path):
    T = 0.02
    spec = _oscillator(tmp_path, digital=T, ts=T)
    est = runner.prepare(spec).estimators["kf"]
    # Independently: the exact discretisation (scipy's expm of the augmented matrix,
    # Van Loan for the noise) handed to python-control's dlqe.
    from scipy.linalg import expm

    F = expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Ad, Bd = F[:2, :2], F[:2, 2:]
    _, _, Qd = discretise(A, B, np.diag([0.0, 1.0]), T)
    L, P, E = control.dlqe(Ad, np.eye(2), C, Qd, [[1e-3 / T]])
    np.testing.assert_allclose(est.Ad, Ad, rtol=1e-12)
    np.testing.assert_allclose(est.Bd, Bd, rtol=1e-12)
    np.testing.assert_allclose(est.L, L, rtol=1e-9)
    np.testing.assert_allclose(est.P, P, rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(E), rtol=1e-9)


def test_van_loan_noise_covariance_against_quadrature():
    """Qd = int_0^T e^{As} Qc e^{A^T s} ds, by a fine trapezoid rule."""
    from scipy.linalg import expm

    T = 0.3
    Qc = np.diag([0.0, 2.0])
    s = np.linspace(0.0, T, 3001)
    vals = np.array([expm(A * x) @ Qc @ expm(A * x).T for x in s])
    Qd_quad = np.trapezoid(vals, s, axis=0)
    np.testing.assert_allclose(discretise(A, B, Qc, T)[2], Qd_quad, rtol=1e-6, atol=1e-12)


def _error_covariance(spec, name: str, skip: float = 5.0):
    prepared, trs = runner.run(spec)
    tr = trs[name]
    e = tr.readout.signal("x", "x_hat")
    keep = tr.t >= skip
    return e[keep], tr, prepared.estimators[name]


def test_error_covariance_matches_riccati(tmp_path):
    """A long noisy run: the sample covariance of x - x_hat is within 10 % of P."""
    spec = _oscillator(tmp_path, t_final=400.0)
    e, _, est = _error_covariance(spec, "kf")
    S = np.cov(e.T)
    np.testing.assert_allclose(np.diag(S), np.diag(est.P), rtol=0.10)
    # And the estimate is far better than the measurement (the noise's std is 0.45).
    assert np.sqrt(S[0, 0]) < 0.2


def test_digital_error_covariance_matches_riccati(tmp_path):
    """The digital predictor: at the sampling instants the error covariance is the
    discrete Riccati solution."""
    T = 0.02
    spec = _oscillator(tmp_path, digital=T, ts=T, t_final=400.0)
    prepared, trs = runner.run(spec)
    tr = trs["kf"]
    est = prepared.estimators["kf"]
    x, x_hat = tr.x, tr.readout.signal("x_hat")
    # The prior x(k T) - x_e[k]: a sample at k T is recorded after that instant's update
    # (x_e[k + 1]); the one just before it still holds x_e[k].
    k = np.arange(round(5.0 / 0.005), tr.t.size, round(T / 0.005))
    S = np.cov((x[k] - x_hat[k - 1]).T)
    np.testing.assert_allclose(np.diag(S), np.diag(est.P), rtol=0.10)


def test_separation_principle(tmp_path):
    """The assembled loop's eigenvalues are those of A - B K and of A - L C (and the
    zeros of the exosystem and held inputs)."""
    spec = _oscillator(tmp_path)
    prepared = runner.prepare(spec)
    loop = prepared.loops["kf"]
    est = prepared.estimators["kf"]
    law = prepared.designs["kf"]
    M = loop.assembly.matrix(0, None)
    eig = np.linalg.eigvals(M)
    expected = np.concatenate([np.linalg.eigvals(A - B @ law.Kx), np.linalg.eigvals(A - est.L @ C)])
    for lam in expected:
        assert np.min(np.abs(eig - lam)) < 1e-9 * max(1.0, abs(lam)), (lam, eig)
    rest = list(eig)
    for lam in expected:
        rest.pop(int(np.argmin(np.abs(np.array(rest) - lam))))
    np.testing.assert_allclose(rest, 0.0, atol=1e-12)


def test_luenberger_places_its_poles(tmp_path):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace("{type: kalman}",
                                             "{type: luenberger, poles: ['-3+2j', '-3-2j']}")
    spec = _load(tmp_path, text)
    prepared = runner.prepare(spec)
    est = prepared.estimators["kf"]
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - est.L @ C)),
                               [-3 - 2j, -3 + 2j], atol=1e-9)
    M = prepared.loops["kf"].assembly.matrix(0, None)
    eig = np.linalg.eigvals(M)
    for lam in (-3 + 2j, -3 - 2j):
        assert np.min(np.abs(eig - lam)) < 1e-9


def test_noise_free_estimator_follows_the_state_exactly(tmp_path):
    """With the estimate started at the true initial state and no noise on the
    plant's side, x_hat = x throughout (the estimator's model is the plant)."""
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=5.0,
                             seed=1).replace(
        "disturbances:\n  - {name: force, target: state, channel: vel, type: white_noise, "
        "intensity: 1.0,\n     sample_time: 0.01}\n", "initial_state: {pos: 1.0}\n"
    ).replace("{type: kalman}", "{type: kalman, process_noise: [0.0, 1.0]}").replace(
        "{state: pos, noise: {intensity: 0.001, sample_time: 0.01}}",
        "{state: pos}").replace("estimator: {type: kalman, process_noise: [0.0, 1.0]}",
                                "estimator: {type: kalman, process_noise: [0.0, 1.0], "
                                "measurement_noise: 0.001}")
    spec = _load(tmp_path, text)
    _, trs = runner.run(spec)
    tr = trs["kf"]
    e = tr.readout.signal("x", "x_hat")
    assert np.max(np.abs(tr.x[:, 0])) > 0.5
    assert np.max(np.abs(e)) < 1e-10


# --- bad input ----------------------------------------------------------------------

def test_fewer_sensors_without_estimator_exits_2(tmp_path):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace(", estimator: {type: kalman}", "")
    assert_rejected(tmp_path, text, "controllers[0]", "has no estimator")


def test_unobservable_sensors_exit_2(tmp_path):
    # Measuring only the velocity of a free mass leaves the position unobservable.
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace("[-4.0, -0.4]", "[0.0, -0.4]").replace(
        "{state: pos,", "{state: vel,")
    assert_rejected(tmp_path, text, "sensors", "do not observe the mode")


def test_estimator_without_noise_model_exits_2(tmp_path):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace(
        "disturbances:\n  - {name: force, target: state, channel: vel, type: white_noise, "
        "intensity: 1.0,\n     sample_time: 0.01}\n", "")
    assert_rejected(tmp_path, text, "controllers[0].estimator", "needs a process-noise model")


def test_estimator_without_measurement_noise_exits_2(tmp_path):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace(
        "{state: pos, noise: {intensity: 0.001, sample_time: 0.01}}", "{state: pos}")
    assert_rejected(tmp_path, text, "controllers[0].estimator", "pos has none")


@pytest.mark.parametrize("poles, message", [
    ("[-3.0]", "needs 2 poles"),
    ("['-3+2j', -4.0]", "needs its conjugate"),
    ("['abc', -4.0]", "is not a number"),
])
def test_bad_luenberger_poles_exit_2(tmp_path, poles, message):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace("{type: kalman}",
                                             f"{{type: luenberger, poles: {poles}}}")
    assert_rejected(tmp_path, text, "controllers[0].estimator.poles", message)


# --- metrics, Monte Carlo, design -----------------------------------------------------

def test_estimation_error_rms_metric(tmp_path):
    """The metric row is the RMS (trapezoid over the output grid) of x - x_hat, and the
    batched Monte Carlo path gives the same numbers as a run of the same seed."""
    spec = _oscillator(tmp_path, t_final=20.0)
    prepared, trs = runner.run(spec)
    tr = trs["kf"]
    e = tr.x - tr.readout.signal("x_hat")
    expected = np.sqrt(np.trapezoid(e ** 2, tr.t, axis=0) / tr.t[-1])
    rows = {(v, m): x for v, m, x in runner.trajectory_rows(spec, tr)}
    for i, name in enumerate(("pos", "vel")):
        assert rows[(name, "estimation_error_rms")] == pytest.approx(expected[i], rel=1e-12)
    batch = runner.score_controller(prepared, "kf", [spec.seed, spec.seed + 1])
    again = {(v, m): x for v, m, x in batch[0]}
    for key, value in rows.items():
        assert again[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    other = {(v, m): x for v, m, x in batch[1]}
    assert other[("pos", "estimation_error_rms")] != rows[("pos", "estimation_error_rms")]


def test_full_state_controllers_have_no_estimation_rows(tmp_path):
    text = OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.01, h=0.01, t_final=2.0,
                             seed=1).replace(", estimator: {type: kalman}", "").replace(
        "  - {state: pos, noise: {intensity: 0.001, sample_time: 0.01}}",
        "  - {state: vel}\n  - {state: pos, noise: {intensity: 0.001, sample_time: 0.01}}")
    spec = _load(tmp_path, text)
    assert spec.measurement is not None and spec.measurement.full_state
    _, trs = runner.run(spec)
    tr = trs["kf"]
    rows = runner.trajectory_rows(spec, tr)
    assert not [r for r in rows if r[1] == "estimation_error_rms"]
    # The law reads the sensors put back in state order: pos with its noise, vel exact.
    y = tr.readout.signal("y_full")
    np.testing.assert_array_equal(y[:, 1], tr.x[:, 1])
    assert 0.0 < np.std(y[:, 0] - tr.x[:, 0]) < 1.0


def test_design_prints_the_estimator_gain_and_poles(tmp_path):
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    path = tmp_path / "s.yaml"
    path.write_text(OSCILLATOR.format(digital="", q=1.0, r=1e-3, ts=0.005, h=0.005,
                                      t_final=2.0, seed=1))
    result = CliRunner().invoke(app, ["design", str(path)])
    assert result.exit_code == 0, result.output
    L, _, E = control.lqe(A, np.array([[0.0], [1.0]]), C, [[1.0]], [[1e-3]])
    assert "kf: kalman, continuous, 2 states" in result.output
    assert "estimator gain L:" in result.output
    assert f"{L[0, 0]:.4f}" in result.output
    assert f"{E[0].real:.4f}"[:6] in result.output


def test_canonical_config_runs_monte_carlo(tmp_path):
    """configs/msd_kalman.yaml through run --monte-carlo (a short horizon)."""
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    text = (Path(__file__).parents[1] / "configs" / "msd_kalman.yaml").read_text()
    path = tmp_path / "k.yaml"
    path.write_text(text.replace("t_final: 30.0", "t_final: 2.0"))
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(out),
                                      "--monte-carlo", "4"])
    assert result.exit_code == 0, result.output
    csv = (out / "msd_kalman_montecarlo" / "montecarlo.csv").read_text()
    assert "estimation_error_rms" in csv
