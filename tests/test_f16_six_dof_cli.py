"""``smcsq trim --turn-rate``: the six-degree-of-freedom trim through the command line."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

from .test_f16_turn import LATERAL_A_381

runner = CliRunner()


def test_turn_table_output():
    result = runner.invoke(app, ["trim", "--vt", "502", "--altitude", "0", "--xcg", "0.30",
                                 "--turn-rate", "0.3"])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "steady coordinated turn" in out
    values = {m[1]: float(m[2]) for m in re.finditer(r"^  (\w+) +(-?[\d.]+(?:e-?\d+)?)",
                                                     out, re.M)}
    # Table 3.6-3's turn column
    assert values["throttle"] == pytest.approx(0.8499, abs=5e-5)
    assert values["elevator"] == pytest.approx(-6.256, abs=5e-4)
    assert values["alpha"] == pytest.approx(0.2485, abs=5e-5)
    assert values["phi"] == pytest.approx(1.367, abs=5e-4)
    assert values["residual"] < 1e-12
    assert "lateral-directional, d/dt [beta, phi, p, r]" in out and "(Dutch roll)" in out
    assert "aileron/rad" in out and "the axes are coupled" in out


def test_wings_level_json_has_the_lateral_modes():
    result = runner.invoke(app, ["trim", "--vt", "502", "--altitude", "0", "--xcg", "0.30",
                                 "--turn-rate", "0", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["trim"]["turn_rate_rad_s"] == 0.0 and data["trim"]["aileron_deg"] == 0.0
    lat = data["linear"]["lateral"]
    assert lat["states"] == ["beta", "phi", "p", "r"] and lat["input_units"] == ["rad", "rad"]
    np.testing.assert_allclose(lat["A"], LATERAL_A_381, rtol=6e-5, atol=1e-9)
    eig = sorted((complex(*e) for e in lat["eigenvalues"]), key=lambda e: e.real)
    assert eig[0] == pytest.approx(-3.601, abs=5e-4)
    assert data["linear"]["longitudinal"]["states"] == ["V_t", "alpha", "theta", "q"]


@pytest.mark.parametrize("rate", ["0.9", "5", "nan"])
def test_a_turn_rate_without_a_trim_exits_2(rate):
    result = runner.invoke(app, ["trim", "--vt", "502", "--altitude", "0", "--turn-rate",
                                 rate])
    assert result.exit_code == 2
    assert "error: --turn-rate:" in result.output
