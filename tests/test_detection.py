"""Failure detection and isolation (issue 26, part 2): the Kalman filter bank, its
CUSUM test and threshold, the switch it triggers, and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.stats import multivariate_normal

from smcsq.control.detection import log_likelihood_ratios, threshold
from smcsq.control.estimation import discretise
from smcsq.files.config import load_scenario
from smcsq.simulation import runner

from .conftest import assert_rejected

CONFIGS = Path(__file__).parents[1] / "configs"


def _spec(tmp_path: Path, name: str, t_final: float, seed: int | None = None, **replace):
    text = (CONFIGS / f"{name}.yaml").read_text().replace("t_final: 30.0",
                                                           f"t_final: {t_final}")
    if seed is not None:
        text = text.replace("seed: 1\n", f"seed: {seed}\n")
    if t_final < 30.0:  # no windows past the end
        text = text.replace("    after_failure: [10.0, 30.0]\n", "").replace(
            "    after_switch: [12.0, 30.0]\n", "")
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return load_scenario(path).spec


def test_threshold_is_the_union_bound_of_lordens():
    # h = ln(k / (rate T)): 2 candidates, 0.01 per hour, 10 ms.
    assert threshold(0.01, 0.01, 2) == pytest.approx(math.log(2 / (0.01 / 3600 * 0.01)))


def test_log_likelihood_ratios_are_gaussian_log_densities(tmp_path):
    spec = _spec(tmp_path, "aircraft_elevator_failure_detected", 11.0)
    det = runner.prepare(spec).detectors["detected"]
    rng = np.random.default_rng(0)
    nus = [rng.standard_normal(4) * 0.01 for _ in range(3)]
    z = log_likelihood_ratios(det, nus)
    dens = [multivariate_normal(np.zeros(4), np.linalg.inv(det.S_inv[i])).logpdf(nus[i])
            for i in range(3)]
    np.testing.assert_allclose(z, [dens[1] - dens[0], dens[2] - dens[0]], rtol=1e-9)


def test_bank_gains_are_dlqe_on_each_hypothesis(tmp_path):
    """Each filter's measurement-update gain is K = P C^T (C P C^T + R)^-1 with P the
    prior covariance of python-control's dlqe on that hypothesis's model."""
    spec = _spec(tmp_path, "aircraft_elevator_failure_detected", 11.0)
    prepared = runner.prepare(spec)
    det = prepared.detectors["detected"]
    from smcsq.simulation.estimation import noise_model

    c = spec.controllers[1]
    model = noise_model(spec, c, prepared.channels, sample_time=0.01)
    assert det.candidates == (0, 1)
    for i, lost in enumerate((None, 0, 1)):
        B = np.array(model.B)
        if lost is not None:
            B[:, lost] = 0.0
        np.testing.assert_array_equal(det.B[i], B)
        Ad, _, Qd = discretise(model.A, B, model.G @ model.Qw @ model.G.T, 0.01)
        _, P, _ = control.dlqe(Ad, np.eye(Ad.shape[0]), model.C, Qd, model.Rd)
        S = model.C @ P @ model.C.T + model.Rd
        np.testing.assert_allclose(det.gains[i], P @ model.C.T @ np.linalg.inv(S),
                                   rtol=1e-7, atol=1e-12)


def _rows(spec, name):
    prepared, trs = runner.run(spec)
    tr = trs[name]
    return prepared, tr, {(v, m): x for v, m, x in runner.trajectory_rows(spec, tr)}


def test_detects_and_isolates_the_lost_elevator_and_switches(tmp_path):
    spec = _spec(tmp_path, "aircraft_elevator_failure_detected", 14.0)
    _, tr, rows = _rows(spec, "detected")
    assert rows[("total", "isolated_input")] == 1.0  # the elevator
    assert rows[("total", "false_alarm")] == 0.0
    assert rows[("total", "missed_detection")] == 0.0
    t_alarm = rows[("total", "alarm_time")]
    assert 10.0 < t_alarm < 14.0
    assert rows[("total", "detection_time")] == pytest.approx(t_alarm - 10.0)
    # From the alarm on, the law is the auto redesign without the elevator: the
    # elevator is commanded 0; before it, the nominal law commands it.
    after = tr.t > t_alarm + 1e-9
    assert np.all(tr.u_cmd[after, 0] == 0.0)
    assert np.max(np.abs(tr.u_cmd[tr.t < 10.0, 0])) > 0.1
    # Bumpless: the new law starts on its sliding surface.
    k = int(np.flatnonzero(after)[0])
    assert np.max(np.abs(tr.s[k])) < 1e-6 * max(1.0, float(np.max(np.abs(tr.s))))


def test_no_alarm_without_a_failure(tmp_path):
    for seed in (1, 2):
        spec = _spec(tmp_path, "aircraft_elevator_failure_detected_twin", 10.0, seed=seed)
        _, tr, rows = _rows(spec, "detected")
        assert rows[("total", "isolated_input")] == 0.0
        assert rows[("total", "false_alarm")] == 0.0
        assert ("total", "missed_detection") not in rows
        assert ("total", "alarm_time") not in rows
        # The CUSUM statistics stayed well below the threshold.
        h = runner.prepare(spec).detectors["detected"].threshold
        assert float(np.max(tr.readout.signal("cusum"))) < 0.8 * h


def test_a_low_threshold_raises_false_alarms_as_counted(tmp_path):
    """An absurd false-alarm rate (a threshold near 0) alarms without a failure: the
    run counts it as a false alarm."""
    spec = _spec(tmp_path, "aircraft_elevator_failure_detected_twin", 3.0,
                 **{"false_alarm_rate: 0.01": "false_alarm_rate: 1.0e+9"})
    _, _, rows = _rows(spec, "detected")
    assert rows[("total", "false_alarm")] == 1.0
    assert rows[("total", "isolated_input")] in (1.0, 2.0)


# --- bad input ----------------------------------------------------------------------

ONE_INPUT = """\
plant:
  model: matrix
  A: [[0.0, 1.0], [-4.0, -0.4]]
  B: [[0.0], [1.0]]
controllers:
  - law: lqr
    reconfigure: {detect: {false_alarm_rate: 0.01}, auto: true}
design: {Q: [10.0, 1.0], R: 1.0, gamma: 1.0}
disturbances:
  - {name: f, target: state, channel: x2, type: white_noise, intensity: 1.0}
  - {name: n, target: sensor, channel: x1, type: white_noise, intensity: 1.0}
  - {name: n2, target: sensor, channel: x2, type: white_noise, intensity: 1.0}
simulation: {t_final: 1.0, dt: 0.01}
"""


def test_a_detector_with_nothing_that_can_fail_exits_2(tmp_path):
    assert_rejected(tmp_path, ONE_INPUT, "controllers[0].reconfigure.detect",
                    "nothing that can fail")


def test_detect_and_detection_delay_together_exit_2(tmp_path):
    text = (CONFIGS / "aircraft_elevator_failure_detected.yaml").read_text().replace(
        "{detect: {false_alarm_rate: 0.01, sample_time: 0.01}, auto: true}",
        "{detect: {false_alarm_rate: 0.01}, detection_delay: 0.5, auto: true}")
    assert_rejected(tmp_path, text, "controllers[1].reconfigure", "not both")


def test_a_detector_driven_by_anything_but_command_or_surfaces_exits_2(tmp_path):
    text = (CONFIGS / "f16_rudder_failure_detected.yaml").read_text().replace(
        "drive: surfaces", "drive: servos")
    assert_rejected(tmp_path, text, "controllers[1].reconfigure.detect.drive",
                    "'command' or 'surfaces'")


def test_detector_without_noise_model_exits_2(tmp_path):
    text = (CONFIGS / "aircraft_elevator_failure_detected.yaml").read_text()
    text = text.replace("gust:\n  altitude: 500.0        # ft\n", "gust:\n  enabled: false\n"
                        "  altitude: 500.0        # ft\n")
    text = text.replace("    estimator: {type: kalman}\n    reconfigure: {detect",
                        "    reconfigure: {detect").replace(
        "  - {law: squaring, name: nominal, estimator: {type: kalman}}\n", "").replace(
        "  - law: squaring\n    name: scheduled\n    estimator: {type: kalman}\n"
        "    reconfigure: {detection_delay: 0.5, auto: true}\n", "")
    text = text.replace("  - {state: V_t, noise: {intensity: 1.0e-2, sample_time: 0.01}}\n"
                        "  - {state: gamma_fp, noise: {intensity: 3.0e-8, sample_time: 0.01}}"
                        "\n  - {state: q, noise: {intensity: 3.0e-8, sample_time: 0.01}}\n"
                        "  - {state: theta, noise: {intensity: 3.0e-8, sample_time: 0.01}}\n",
                        "  - {state: V_t}\n  - {state: gamma_fp}\n  - {state: q}\n"
                        "  - {state: theta}\n")
    assert_rejected(tmp_path, text, "controllers[0].reconfigure.detect",
                    "the failure detector needs a process-noise model")


def test_detector_faster_than_the_noise_hold_exits_2(tmp_path):
    text = (CONFIGS / "aircraft_elevator_failure_detected.yaml").read_text().replace(
        "{detect: {false_alarm_rate: 0.01, sample_time: 0.01}", "{detect: {false_alarm_rate: "
        "0.01, sample_time: 0.005}")
    assert_rejected(tmp_path, text, "controllers[1].reconfigure.detect.sample_time",
                    "shorter than a sensor's noise hold")


def test_design_prints_the_detector_and_its_threshold(tmp_path):
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    result = CliRunner().invoke(app, ["design", str(CONFIGS / "aircraft_elevator_failure_"
                                                    "detected.yaml")])
    assert result.exit_code == 0, result.output
    h = math.log(2 / (0.01 / 3600 * 0.01))
    assert (f"detected: failure detector: 3 Kalman filters (nominal; elevator, throttle "
            f"lost), CUSUM every 0.01 s, threshold h = {h:.4g}") in result.output


DIGITAL_DETECTED = """\
  - law: squaring
    name: detected_digital
    sample_time: 0.01
    estimator: {type: kalman}
    reconfigure: {detect: {false_alarm_rate: 0.01, sample_time: 0.01}, auto: true}
"""


def test_a_digital_controller_detects_and_its_estimator_sees_the_switched_command(tmp_path):
    """A digital controller (100 Hz, a discrete Kalman predictor) with the detector:
    the second input of msd_kalman lost at 5 s is isolated, its command is 0 from the
    alarm on, and at every sample across the alarm the predictor took the command of
    the law then acting: x_e[k+1] = Ad x_e[k] + Bd u[k] + L (y[k] - C x_e[k])."""
    text = (CONFIGS / "msd_kalman.yaml").read_text()
    start = text.index("controllers:\n") + len("controllers:\n")
    end = text.index("design:\n")
    text = (text[:start] + DIGITAL_DETECTED + text[end:]).replace(
        "t_final: 30.0", "t_final: 8.0").replace(
        "seed: 7\n", "seed: 7\nactuators:\n  u2: {effectiveness: {scale: 0.0, onset: 5.0}}\n")
    path = tmp_path / "msd_detected_digital.yaml"
    path.write_text(text)
    spec = load_scenario(path).spec
    prepared, tr, rows = _rows(spec, "detected_digital")
    assert rows[("total", "isolated_input")] == 2.0  # u2
    assert rows[("total", "false_alarm")] == 0.0
    t_alarm = rows[("total", "alarm_time")]
    assert 5.0 < t_alarm < 7.0
    assert round(t_alarm / 0.01) * 0.01 == pytest.approx(t_alarm, abs=1e-12)  # a sample
    after = tr.t >= t_alarm - 1e-9
    assert np.all(tr.u_cmd[after, 1] == 0.0)
    assert np.max(np.abs(tr.u_cmd[tr.t < 5.0, 1])) > 0.1
    est = prepared.estimators["detected_digital"]
    x_e = tr.readout.signal("x_hat")  # the msd model has no forming filters: x_e
    y = tr.readout.signal("y_sens")
    k_alarm = round(t_alarm / 0.01)
    for k in range(k_alarm - 3, k_alarm + 4):
        i, j = 10 * k, 10 * (k - 1)  # samples at t_k and t_(k-1) (right limits)
        predicted = (est.Ad @ x_e[j] + est.Bd @ tr.u_cmd[i]
                     + est.L @ (y[i] - est.C @ x_e[j]))
        np.testing.assert_allclose(x_e[i], predicted, rtol=1e-9, atol=1e-12)


def _sixdof(tmp_path: Path, name: str, t_final: float, **replace):
    """``name`` with only the detected controller, cut at ``t_final``."""
    text = (CONFIGS / f"{name}.yaml").read_text()
    start = text.index("\ncontrollers:\n") + len("\ncontrollers:\n")
    end = text.index("\ndesign:\n") + 1
    lines = text[start:end].split("  - law: squaring\n")
    detected = next(block for block in lines if "name: detected" in block)
    text = text[:start] + "  - law: squaring\n" + detected + text[end:]
    text = text.replace("t_final: 30.0", f"t_final: {t_final}").replace(
        "    after_failure: [10.0, 30.0]\n", "")
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return load_scenario(path).spec


@pytest.mark.slow  # 15 s of the six-degree-of-freedom aircraft; the golden test runs 30 s
def test_the_six_dof_f16_detects_and_isolates_its_lost_rudder(tmp_path):
    spec = _sixdof(tmp_path, "f16_rudder_failure_detected", 15.0)
    _, tr, rows = _rows(spec, "detected")
    assert rows[("total", "isolated_input")] == 4.0  # the rudder
    assert rows[("total", "false_alarm")] == 0.0
    assert 10.0 < rows[("total", "alarm_time")] < 15.0
    assert rows[("total", "diverged")] == 0.0
    after = tr.t > rows[("total", "alarm_time")] + 1e-9
    assert np.all(tr.u_cmd[after, 3] == 0.0)  # the redesign leaves the rudder alone


def test_a_bank_driven_by_the_command_takes_the_servos_for_a_failure(tmp_path):
    """Why the six-degree-of-freedom config drives its bank with the surfaces' positions:
    driven by the command instead, the filters do not know the servos' lags and limits,
    and the lost-rudder hypothesis explains the aircraft better than the nominal one with
    nothing failed (the no-failure twin alarms); with the positions it does not."""
    twin = "f16_rudder_failure_detected_twin"
    spec = _sixdof(tmp_path, twin, 5.0, **{"drive: surfaces": "drive: command"})
    _, _, rows = _rows(spec, "detected")
    assert rows[("total", "false_alarm")] == 1.0
    spec = _sixdof(tmp_path, twin, 5.0)
    _, _, rows = _rows(spec, "detected")
    assert rows[("total", "false_alarm")] == 0.0
