"""What the manifest and ``smcsq design`` say about a controller that estimates its state
and detects a failure itself, beside one told of the failure (runner.controller_facts,
runner.reconfiguration_stages): the facts each kind of controller gets, and only those."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from smcsq.files.config import load_scenario
from smcsq.simulation import runner

from .conftest import assert_rejected

CONFIGS = Path(__file__).parents[1] / "configs"


@pytest.fixture
def prepared(tmp_path):
    # nominal (estimator only), detected (estimator and detector), scheduled (estimator,
    # told 0.5 s after the elevator's failure at 10 s), in that order: a controller after
    # the detecting one still gets its stages.
    text = (CONFIGS / "aircraft_elevator_failure_detected.yaml").read_text()
    path = tmp_path / "detected.yaml"
    path.write_text(text)
    return runner.prepare(load_scenario(path).spec)


def test_detecting_controller_reports_its_bank_and_the_law_per_isolated_input(prepared):
    facts = runner.controller_facts(prepared, "detected", margins=False)
    det = facts["detection"]
    assert det["type"] == "kalman_bank_cusum"
    assert det["candidates"] == ["elevator", "throttle"]
    assert det["sample_time"] == 0.01 and det["false_alarm_rate_per_hour"] == 0.01
    # h = ln(k / (rate T)) with 2 candidates, 0.01 per hour, 10 ms
    assert det["threshold"] == pytest.approx(math.log(2 / (0.01 / 3600 * 0.01)), rel=1e-12)
    stages = prepared.stages["detected"]
    assert [law["input_lost"] for law in det["laws"]] == ["elevator", "throttle"]
    assert [law["design"] for law in det["laws"]] == [st.law.facts() for st in stages]
    # the two redesigns are for different inputs lost, so their gains differ
    assert det["laws"][0]["design"] != det["laws"][1]["design"]
    # its switch is not at a known time: no reconfiguration schedule
    assert "reconfiguration" not in facts
    assert facts["estimator"] == prepared.estimators["detected"].facts()
    assert facts["estimator"]["type"] == "kalman"


def test_told_controller_after_a_detecting_one_reports_its_schedule(prepared):
    facts = runner.controller_facts(prepared, "scheduled", margins=False)
    assert "detection" not in facts
    (stage,) = facts["reconfiguration"]
    assert stage["switch_time"] == pytest.approx(10.5)
    assert stage["failure_onset"] == 10.0 and stage["auto"] is True
    assert stage["believed_effectiveness"] == [0.0, 1.0]
    assert stage["design"] == prepared.stages["scheduled"][0].law.facts()
    assert facts["estimator"] == prepared.estimators["scheduled"].facts()


def test_controller_without_reconfiguration_reports_its_estimator_only(prepared):
    facts = runner.controller_facts(prepared, "nominal", margins=False)
    assert set(facts) == {"estimator"}
    assert facts["estimator"] == prepared.estimators["nominal"].facts()


# An unstable third state driven by the second input only: losing that input leaves it
# unstabilisable, so the detector's redesign for it cannot be made.
TWO_INPUTS = """\
plant:
  model: matrix
  A: [[0.0, 1.0, 0.0], [-4.0, -0.4, 0.0], [0.0, 0.0, 1.0]]
  B: [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
controllers:
  - law: lqr
  - law: lqr
    name: detecting
    reconfigure: {detect: {false_alarm_rate: 0.01}, auto: true}
design: {Q: [10.0, 1.0, 1.0], R: [1.0, 1.0], gamma: 1.0}
disturbances:
  - {name: f, target: state, channel: x2, type: white_noise, intensity: 1.0}
  - {name: f3, target: state, channel: x3, type: white_noise, intensity: 1.0}
  - {name: n, target: sensor, channel: x1, type: white_noise, intensity: 1.0}
  - {name: n2, target: sensor, channel: x2, type: white_noise, intensity: 1.0}
  - {name: n3, target: sensor, channel: x3, type: white_noise, intensity: 1.0}
simulation: {t_final: 1.0, dt: 0.01}
"""


def test_a_detectors_impossible_redesign_names_its_controller(tmp_path):
    assert_rejected(tmp_path, TWO_INPUTS, "controllers[1].reconfigure.auto",
                    "is not possible")
