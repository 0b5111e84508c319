"""The nonlinear F-16's data range is judged air-relative: a vertical gust that takes the
angle of attack the tables see (``alpha - w_g / V_t``) below -10 deg stops the run there,
although the body's alpha never leaves 2..5 deg."""

from __future__ import annotations

import numpy as np
import pytest

from smcsq.f16 import tables
from smcsq.files.config import Source, scenario_from_data
from smcsq.studies.runs import simulate_scenario

SCENARIO = {
    "name": "gusty", "plant": {"model": "f16_nonlinear", "altitude": 500.0},
    "controllers": ["pseudo_inverse"],
    "design": {"Q": {"track": "gamma_fp", "weight": 1e9}, "R": [0.01, 1000.0], "gamma": 20.0},
    "references": {"V_t": {"type": "sine", "amplitude": 0.001},
                   "gamma_fp": {"type": "cosine", "amplitude": -0.001},
                   "q": {"type": "sine", "amplitude": 0.001},
                   "theta": {"type": "cosine", "amplitude": -0.001}},
    "initial_state": {"gamma_fp": -0.001, "theta": -0.001},
    # The physical stops, so that the throttle does not leave its range first.
    "actuators": {"elevator": {"limits": [-0.40241, 0.47025]},
                  "throttle": {"limits": [-0.14941, 0.85058]}},
    # A violent vertical gust (sigma_w 100 ft/s): w_g / V_t reaches 0.2 rad.
    "gust": {"altitude": 500.0, "sigma_u": 1.0, "sigma_w": 100.0, "length_u": 945.0,
             "length_w": 500.0, "injection": "plant"},
    "seed": 1,
    "simulation": {"t_final": 1.0, "dt": 0.001},
}


def test_a_gust_that_takes_the_air_relative_alpha_out_of_the_tables_stops_the_run():
    spec = scenario_from_data(Source(SCENARIO, "gusty.yaml", {})).spec
    tr = simulate_scenario(spec).trajectories["pseudo_inverse"]
    assert tr.path == "nonlinear"
    assert tr.diverged and tr.divergence_state == "alpha", tr.divergence_reason
    assert "< -10 deg" in tr.divergence_reason
    t_exit = float(tr.divergence_reason.split("t = ")[1].split(" s")[0])
    assert t_exit < 0.5
    # The alpha the tables see, from the recorded state (deviations from the trim, rad)
    # and gust (ft/s): alpha = alpha_trim + theta - gamma_fp - w_g / V_t.
    trim = spec.nonlinear.trim
    v_t = trim.airspeed + tr.x[:, 0]
    body = trim.alpha_deg + np.degrees(tr.x[:, 3] - tr.x[:, 1])
    air = body - np.degrees(tr.channels["w_g"] / v_t)
    low = tables.ALPHA_RANGE_DEG[0]
    assert body.min() > 2.0 and body.max() < 5.0  # the body's alpha: far inside
    assert air.min() >= low  # every kept sample is inside, air-relative
    assert air[-1] == pytest.approx(low, abs=0.5)  # and the last one at the edge
    assert tr.t[-1] <= t_exit < tr.t[-1] + spec.simulation.dt + 1e-12
