"""The digital estimator's and the failure detector's samples, one at a time
(blocks/estimation.py EstimatorUpdate and DetectorBank actions): what they compute from the
loop's state, against the recursions written out with numpy.

- The digital Kalman predictor ``x_e <- Ad x_e + Bd u_cmd + L (y - C x_e)`` reads the
  command of the law acting in the sample's segment: after a told reconfiguration, the
  redesigned law's held output.
- The detector bank's CUSUM ``g <- max(0, g + z)`` (Page's test, floor zero) alarms on a
  realisation whose own statistic crosses the threshold, not on another's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from smcsq.control.detection import log_likelihood_ratios
from smcsq.files.config import load_scenario
from smcsq.simulation import runner
from smcsq.simulation.blocks.estimation import DetectorBank, EstimatorUpdate

CONFIGS = Path(__file__).parents[1] / "configs"

# msd_kalman's digital controller, and the same controller told 0.5 s after input 1
# loses half its effectiveness at 1 s (its law switches at 1.5 s).
TOLD = ("  - {law: squaring, name: told, sample_time: 0.01, estimator: {type: kalman},\n"
        "     reconfigure: {detection_delay: 0.5, auto: true}}\n")


def _prepared(tmp_path: Path, name: str, edit) -> runner.Prepared:
    text = edit((CONFIGS / f"{name}.yaml").read_text())
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return runner.prepare(load_scenario(path).spec)


def _only(blocks, kind):
    (block,) = [b for b in blocks if isinstance(b, kind)]
    return block


@pytest.fixture
def told(tmp_path):
    def edit(text: str) -> str:
        anchor = "estimator: {type: kalman}}\n"
        at = text.rindex(anchor) + len(anchor)
        return (text[:at] + TOLD + text[at:]).replace("t_final: 30.0", "t_final: 3.0") + (
            "actuators:\n  u1: {effectiveness: {scale: 0.5, onset: 1.0}}\n")
    return _prepared(tmp_path, "msd_kalman", edit)


def test_the_digital_predictor_reads_the_command_of_the_law_acting_in_its_segment(told):
    loop = told.loops["told"]
    a = loop.assembly
    assert a.segment_starts == (0.0, 1.0, 1.5)
    upd = _only(a.blocks, EstimatorUpdate)
    (sampler,) = upd.actions(a)
    est, d = upd.estimator, upd.estimator.design
    rng = np.random.default_rng(3)
    z = rng.standard_normal(a.size)
    x = z[est.offset:est.offset + est.n_states]
    y = a.signal(est.reads[0], 0, ()) @ z  # the sensors' rows
    held = {k: a.signal(f"u_law#{k}", 0, ()) @ z for k in (0, 1)}
    assert not np.allclose(held[0], held[1])  # two different held outputs
    for seg, k in ((0, 0), (1, 0), (2, 1)):
        expected = d.Ad @ x + d.Bd @ held[k] + d.L @ (y - d.C @ x)
        np.testing.assert_allclose(sampler.fn(seg, None, z), expected, rtol=1e-12,
                                   atol=1e-12)


@pytest.fixture
def detected(tmp_path):
    return _prepared(tmp_path, "aircraft_elevator_failure_detected",
                     lambda t: t.replace("t_final: 30.0", "t_final: 11.0")
                     .replace("    after_failure: [10.0, 30.0]\n", "")
                     .replace("    after_switch: [12.0, 30.0]\n", ""))


def _bank(prepared):
    a = prepared.loops["detected"].assembly
    bank = _only(a.blocks, DetectorBank)
    (sampler,) = bank.actions(a)
    return a, bank, sampler


def _with_cusum(z: np.ndarray, bank: DetectorBank, g) -> np.ndarray:
    z = z.copy()
    n_f = (bank.k + 1) * bank.ne
    z[bank.offset + n_f:bank.offset + n_f + bank.k] = g
    z[bank.flag_index] = 0.0
    return z


def test_the_cusum_is_pages_recursion_with_floor_zero(detected):
    a, bank, sampler = _bank(detected)
    d, k, ne = bank.design, bank.k, bank.ne
    n_f = (k + 1) * ne
    z = _with_cusum(detected.loops["detected"].z0, bank, 0.0)
    # the failure hypotheses' filters off the measurement, the nominal one on it: their
    # likelihood ratios are negative
    rng = np.random.default_rng(5)
    z[bank.offset + ne:bank.offset + n_f] += 0.05 * rng.standard_normal(n_f - ne)
    # the filters' innovations and their likelihood ratios, written out
    y = a.signal(bank.measure, 0, ()) @ z
    nus = [y - d.C @ z[bank.offset + i * ne:bank.offset + (i + 1) * ne] for i in range(k + 1)]
    llr = log_likelihood_ratios(d, nus)
    for g0 in (np.zeros(k), np.full(k, 0.25), np.full(k, 3.0)):
        out = sampler.fn(0, None, _with_cusum(z, bank, g0))
        g = out[n_f:n_f + k]
        np.testing.assert_allclose(g, np.maximum(0.0, g0 + llr), rtol=1e-12, atol=1e-14)
        assert out[-1] == 0.0  # far below the threshold: no alarm
    # where a statistic would go negative it stays at zero, not above
    assert np.any(llr < 0.0)
    g = sampler.fn(0, None, _with_cusum(z, bank, np.zeros(k)))[n_f:n_f + k]
    assert np.min(g) == 0.0


def test_one_realisations_alarm_is_its_own(detected):
    """A batch of three states: only the one whose elevator statistic is above the
    threshold alarms, isolating the elevator (flag 1); the others stay live."""
    _, bank, sampler = _bank(detected)
    d, k, ne = bank.design, bank.k, bank.ne
    n_f = (k + 1) * ne
    z0 = detected.loops["detected"].z0
    h = d.threshold
    cols = [_with_cusum(z0, bank, [h + 50.0, 0.0]), _with_cusum(z0, bank, [0.0, 0.0]),
            _with_cusum(z0, bank, [1.0, 2.0])]
    Z = np.stack(cols, axis=1)
    out = sampler.fn(0, None, Z.copy())
    flags = out[n_f + k]
    assert flags.tolist() == [d.candidates[0] + 1.0, 0.0, 0.0]
    for j, col in enumerate(cols):  # the batch is its columns, one at a time
        np.testing.assert_allclose(out[:, j], sampler.fn(0, None, col.copy()), rtol=1e-12,
                                   atol=1e-12)



def test_a_digital_detecting_laws_predictor_follows_the_alarm(tmp_path):
    """The detecting controller made digital (10 ms, so its Kalman predictor is digital
    too) with the throttle's position limited: the command the predictor uses depends on
    the mode (the detector's flag), judged afresh at the sample with the limits' modes --
    the nominal law's held output before an alarm, the elevator-lost law's after."""
    def edit(text: str) -> str:
        return (text.replace("    name: detected\n", "    name: detected\n    sample_time: 0.01\n")
                .replace("  elevator: {effectiveness: {scale: 0.0, onset: 10.0}}\n",
                         "  elevator: {effectiveness: {scale: 0.0, onset: 10.0}}\n"
                         "  throttle: {limits: [-0.14, 0.86]}\n")
                .replace("t_final: 30.0", "t_final: 11.0")
                .replace("    after_failure: [10.0, 30.0]\n", "")
                .replace("    after_switch: [12.0, 30.0]\n", ""))
    prepared = _prepared(tmp_path, "aircraft_elevator_failure_detected", edit)
    a = prepared.loops["detected"].assembly
    assert {type(b).__name__ for b in a.modal_blocks} == {"DetectedLawSwitch",
                                                          "PositionLimits"}
    bank = _only(a.blocks, DetectorBank)
    upd = _only(a.blocks, EstimatorUpdate)
    (sampler,) = upd.actions(a)
    est, d = upd.estimator, upd.estimator.design
    rng = np.random.default_rng(11)
    z = prepared.loops["detected"].z0 + 0.01 * rng.standard_normal(a.size)
    x = z[est.offset:est.offset + est.n_states]
    y = a.signal(est.reads[0], 0, ()) @ z
    for flag, law in ((0.0, 0), (float(bank.design.candidates[0] + 1), 1)):
        z[bank.flag_index] = flag
        u = a.signal(f"u_law#{law}", 0, ()) @ z  # the chosen law's held output
        expected = d.Ad @ x + d.Bd @ u + d.L @ (y - d.C @ x)
        for seg in (0, 1):  # before and after the failure's onset
            np.testing.assert_allclose(sampler.fn(seg, None, z), expected, rtol=1e-12,
                                       atol=1e-12)
