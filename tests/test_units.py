"""The unit column of metrics.csv and the rule for totals (smcsq.files.units)."""

from __future__ import annotations

import csv

from smcsq.files.results import scenario_metrics
from smcsq.files.units import metric_unit, total_unit
from smcsq.models import plants
from smcsq.studies.runs import simulate_scenario

from .conftest import scenario, shortened


def test_units_of_state_input_and_time_metrics():
    msd = plants.mass_spring_damper()
    assert metric_unit("rms_error", "cart3_pos", msd) == "m"
    assert metric_unit("iae", "cart3_pos", msd) == "m*s"
    assert metric_unit("iae", "cart3_vel", msd) == "m"  # int of m/s dt
    assert metric_unit("nrms_error", "cart3_vel", msd) == "1"
    assert metric_unit("control_effort", "u1", msd) == "N"
    assert metric_unit("chattering", "u2", msd) == "N/s"
    assert metric_unit("reaching_time", "s1", msd) == "s"
    assert metric_unit("diverged", "total", msd) == "1"
    assert metric_unit("divergence_time", "total", msd) == "s"


def test_totals_only_where_units_agree():
    msd = plants.mass_spring_damper()
    air = plants.longitudinal_aircraft("thesis_longitudinal")
    assert metric_unit("control_effort", "total", msd) == "N"
    assert metric_unit("iae", "total", msd) is None  # m*s and m
    # Radians are dimensionless: elevator [rad] + throttle [1] is eq. 123's sum.
    assert air.input_units == ("rad", "1")
    assert metric_unit("control_effort", "total", air) == "1"
    assert metric_unit("iae", "total", air) is None  # ft, s, 1, s
    assert metric_unit("steady_rms_s", "total", msd, ["mixed", "mixed"]) is None
    assert total_unit(["m", "m"]) == "m" and total_unit(["m", "N"]) is None


def test_every_written_row_has_its_unit_and_no_mixed_total():
    spec = shortened(scenario("aircraft_flight_path"), 2.0)
    rows = scenario_metrics(spec, simulate_scenario(spec).trajectories)
    by_key = {(c, v, m): (val, u) for _, c, v, m, val, u in rows}
    assert all(isinstance(u, str) for *_, u in rows)
    assert ("squaring", "total", "iae") not in by_key
    assert by_key[("squaring", "gamma_fp", "rms_error")][1] == "rad"
    assert by_key[("squaring", "V_t", "iae")][1] == "ft"
    assert by_key[("squaring", "s1", "rms_s")][1] == "mixed"  # s = T(...) mixes states
    assert by_key[("pseudo_inverse", "s1", "rms_s")][1] == "ft/s"  # s1 = x~1 + ...
    total, unit = by_key[("squaring", "total", "control_effort")]
    parts = by_key[("squaring", "elevator", "control_effort")][0] + by_key[
        ("squaring", "throttle", "control_effort")][0]
    assert unit == "1" and abs(total - parts) <= 1e-12 * abs(parts)
    assert by_key[("squaring", "total", "diverged")] == (0, "1")
    assert isinstance(by_key[("squaring", "total", "diverged")][0], int)


def test_committed_golden_metrics_carry_units():
    from .conftest import ROOT

    with open(ROOT / "results" / "msd_track_cart3" / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(r["unit"] for r in rows)
    assert {r["unit"] for r in rows if r["metric"] == "rms_error"} == {"m", "m/s"}
    assert not [r for r in rows if r["variable"] == "total" and r["metric"] == "iae"]


def test_units_looked_up_once_are_those_of_each_plant():
    # unit_rows keeps the units it looked up per plant (names and units) and sliding
    # units: two plants with the same names but other units get their own.
    import dataclasses

    from smcsq.files.results import unit_rows

    spec = shortened(scenario("msd_track_cart3"), 1.0)
    rows = [("cart1_pos", "iae", 1.0), ("u1", "chattering", 2.0), ("total", "iae", 3.0),
            ("s1", "rms_s", 4.0)]
    metres = unit_rows(spec, "squaring", rows, 2)
    feet = dataclasses.replace(spec.plant, state_units=tuple(
        u.replace("m", "ft") for u in spec.plant.state_units))
    other = unit_rows(dataclasses.replace(spec, plant=feet), "squaring", rows, 2)
    for (v, m, _, unit), (_, _, _, unit_ft) in zip(metres, other, strict=True):
        assert unit == metric_unit(m, v, spec.plant, ["mixed", "mixed"])
        assert unit_ft == metric_unit(m, v, feet, ["mixed", "mixed"])
    assert dict((r[:2], r[3]) for r in metres)[("cart1_pos", "iae")] == "m*s"
    assert dict((r[:2], r[3]) for r in other)[("cart1_pos", "iae")] == "ft*s"


def test_unit_rules_one_by_one():
    from smcsq.files.units import rate, sliding_units, time_integral

    assert [time_integral(u) for u in ("", "mixed", "1", "m/s", "1/s", "m")] == [
        "", "mixed", "s", "m", "1", "m*s"]
    assert [rate(u) for u in ("", "mixed", "1", "N")] == ["", "mixed", "1/s", "N/s"]
    # Radians count as dimensionless; a unit the plant did not give makes no total.
    assert total_unit(["rad*s", "s"]) == "s" and total_unit(["s", "1*s"]) == "s"
    assert total_unit(["rad", "1"]) == "1" and total_unit(["m*rad", "m"]) == "m"
    assert total_unit(["", "1"]) is None and total_unit(["", ""]) == ""
    assert total_unit([]) is None and total_unit(["m", "mixed"]) is None
    assert total_unit(["N", "N", "N"]) == "N" and total_unit(["m"]) == "m"
    assert total_unit(["s*rad", "s"]) == "s"
    # Even a unit written as "*1" (which reads as no unit at all once the factor 1 is
    # dropped) does not agree with one the plant did not give.
    assert total_unit(["*1", ""]) is None
    msd = plants.mass_spring_damper()
    assert sliding_units(msd, "pseudo_inverse", 8) == list(msd.state_units)
    assert sliding_units(msd, "squaring", 8) == ["mixed"] * 8
    assert sliding_units(msd, "pseudo_inverse", 2) == ["mixed"] * 2


def test_units_of_windowed_total_and_sliding_metrics():
    msd = plants.mass_spring_damper()
    air = plants.longitudinal_aircraft("thesis_longitudinal")
    # A windowed metric has the unit of its metric, whatever the window's name.
    assert metric_unit("rms_error@after@failure", "cart3_pos", msd) == "m"
    assert metric_unit("chattering@late", "total", msd) == "N/s"
    assert metric_unit("left_data_range", "total", msd) == "1"
    assert metric_unit("iae", "total", plants.matrix_plant([[0.0, 1.0], [0.0, 0.0]],
                                                            [[0.0], [1.0]])) == ""
    assert metric_unit("iae", "cart1_vel", msd) == "m"
    assert metric_unit("chattering", "total", air) == "1/s"
    assert metric_unit("tracking_accuracy", "total", msd) == "1"
    assert metric_unit("nrms_error", "cart1_pos", msd) == "1"
    assert metric_unit("peak_input", "u1", msd) == "N"
    assert metric_unit("rms_s", "total", msd, ["m", "m"]) == "m"
    assert metric_unit("rms_s", "total", msd) is None  # default: mixed
    assert metric_unit("bogus", "total", msd) is None
    units = ["m", "m/s"]
    assert [metric_unit("rms_s", f"s{k}", msd, units) for k in (1, 2, 3)] == [
        "m", "m/s", "mixed"]
    assert metric_unit("steady_rms_s", "s1", msd) == "mixed"
    assert metric_unit("rms_s", "s0", msd, units) == "mixed"
    assert metric_unit("rms_s", "sx", msd, units) == ""
    assert metric_unit("rms_error", "s1", msd, units) == ""
    assert metric_unit("rms_error", "u1", msd) == ""
    assert metric_unit("rms_s", "u1", msd, units) == ""  # an input is no component


def test_every_run_metric_has_the_unit_of_the_metric_table():
    # The facts of a run (its total row; left_data_range's variable is the state that
    # left the data) have the unit METRIC_INFO states for them -- "1" for the flags and
    # the detector's isolated input, "s" for the times -- on any plant.
    from smcsq.simulation.metrics import METRIC_INFO, RUN_METRICS

    assert {METRIC_INFO[m].per for m in RUN_METRICS} == {"run"}
    air = plants.longitudinal_aircraft("thesis_longitudinal")
    for plant in (plants.mass_spring_damper(), air):
        for m in RUN_METRICS:
            assert metric_unit(m, "total", plant) == METRIC_INFO[m].unit, m
    assert [METRIC_INFO[m].unit for m in ("isolated_input", "false_alarm",
                                          "missed_detection")] == ["1", "1", "1"]
    assert metric_unit("left_data_range", "V_t", air) == "1"  # not V_t's ft/s
