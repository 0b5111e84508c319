"""The numbers behind the scenario checks (smcsq.files.config.scenario), each at its
boundary: the memory and work estimates (README, "Limits"), the delay rings, the ranges a
draw can reach (with a lognormal's underflow and overflow), the worst corner of a drawn
chain, metric windows on the output grid, and the tracked states read off Q."""

from __future__ import annotations

import pytest

from smcsq.base.errors import InputError
from smcsq.files.config import Source, scenario_from_data
from smcsq.files.config.scenario import MAX_RUN_BYTES, WORK_NONLINEAR, run_work

MSD = {"plant": {"model": "mass_spring_damper"}, "controllers": ["lqr"],
       "design": {"Q": {"track": "cart3_pos"}, "R": [1.0, 1.0], "gamma": 1.0},
       "simulation": {"t_final": 1.0, "dt": 0.001}}


def spec(**changes):
    data = {**MSD, **changes}
    return scenario_from_data(Source(data, "s.yaml", {})).spec


def problems(**changes):
    with pytest.raises(InputError) as info:
        spec(**changes)
    return [(".".join(map(str, p.path)), p.message) for p in info.value.problems]


def test_the_work_estimate_is_the_stated_formula():
    # Per controller and internal step 1 + (2n + 16)^2 / 32000 step equivalents, 2.5
    # times that on the nonlinear F-16.
    for n, steps, controllers in ((4, 1000, 1), (8, 12345, 3), (400, 7, 2)):
        per = 1.0 + (2 * n + 16) ** 2 / 32000.0
        assert run_work(n, steps, controllers, False) == pytest.approx(
            controllers * steps * per, rel=1e-15)
        assert run_work(n, steps, controllers, True) == pytest.approx(
            WORK_NONLINEAR * controllers * steps * per, rel=1e-15)
    assert WORK_NONLINEAR == 2.5


# A 2-cart chain (n = 4): samples x (2n + 16) x 8 x 2 = 384 bytes per output sample; with
# 2,796,202 samples 256 bytes below the 1 GiB limit, with one more sample 128 above.
UNDER = 2_796_202 - 1  # t_final / dt


def sized(samples_minus_one=UNDER, **changes):
    data = {**MSD, "plant": {"model": "mass_spring_damper", "carts": 2,
                             "actuated_carts": [1, 2]},
            "design": {"Q": [1.0, 1.0, 1.0, 1.0], "R": [1.0, 1.0], "gamma": 1.0},
            "simulation": {"t_final": samples_minus_one * 0.001, "dt": 0.001}, **changes}
    return data


@pytest.mark.parametrize("changes, refused", [
    ({}, False),
    ({"samples_minus_one": UNDER + 1}, True),
    # Delay rings: (delay / h) samples x (inputs for the input delay, 1 per actuator or
    # sensor) x 8 bytes; 32 samples fill the 256 bytes to the limit exactly.
    ({"input_delay": 0.016}, False),                          # 16 x 2 inputs
    # An actuator without a delay of its own adds no ring to the input delay's.
    ({"input_delay": 0.016, "actuators": {"u1": {"limits": [-1.0, 1.0]}}}, False),
    ({"input_delay": 0.017}, True),
    ({"actuators": {"u1": {"delay": 0.032}}}, False),
    ({"actuators": {"u1": {"delay": 0.033}}}, True),
    ({"input_delay": 0.008, "actuators": {"u2": {"delay": 0.008}}}, False),  # 16 + 16
    ({"input_delay": 0.008, "actuators": {"u2": {"delay": 0.009}}}, True),
    ({"sensors": {"cart1_pos": {"delay": 0.032}}}, False),
    ({"sensors": {"cart1_pos": {"delay": 0.016}, "cart2_vel": {"delay": 0.017}}}, True),
])
def test_the_memory_estimate_at_the_limit(changes, refused):
    changes = dict(changes)  # not the parameter itself: a second run must see it whole
    samples_minus_one = changes.pop("samples_minus_one", UNDER)
    data = sized(samples_minus_one, **changes)
    estimate = (UNDER + 1) * 24 * 8 * 2
    assert estimate == MAX_RUN_BYTES - 256
    if not refused:
        scenario_from_data(Source(data, "s.yaml", {}))
        return
    with pytest.raises(InputError) as info:
        scenario_from_data(Source(data, "s.yaml", {}))
    (p,) = info.value.problems
    assert p.path == ("simulation",)
    assert "GiB per controller, above the 1 GiB limit" in p.message


def test_the_memory_refusal_states_its_numbers():
    # 4,500,000 samples x 24 columns x 8 bytes x 2 = 1.609 GiB with the rings: the input
    # delay's 5 samples for each of the 2 inputs, u2's ring of the input delay plus its
    # own (8 samples), the sensor's 2.
    data = sized(4_499_999, input_delay=0.005, actuators={"u2": {"delay": 0.003}},
                 sensors={"cart1_pos": {"delay": 0.002}})
    with pytest.raises(InputError) as info:
        scenario_from_data(Source(data, "s.yaml", {}))
    (p,) = info.value.problems
    rings = 5 * 2 + 8 + 2
    gib = (4_500_000 * 24 * 8 * 2 + rings * 8) / 2 ** 30
    assert (p.path, p.message) == (("simulation",), (
        f"a run of 4,500,000 samples of 4 states with delay rings of {rings} samples "
        f"(internal step 0.001 s) needs about {gib:.1f} GiB per controller, above the 1 GiB "
        "limit; use a larger dt or a shorter t_final, or shorter delays"))
    assert f"{gib:.1f}" == "1.6"
    # Without delays the message names no rings and suggests no shorter delays.
    with pytest.raises(InputError) as info:
        scenario_from_data(Source(sized(UNDER + 1), "s.yaml", {}))
    assert info.value.problems[0].message == (
        "a run of 2,796,203 samples of 4 states needs about 1.0 GiB per controller, above "
        "the 1 GiB limit; use a larger dt or a shorter t_final")


def test_a_window_on_the_output_grid():
    def windows(*spans, t_final=1.0, dt=0.1):
        return problems(simulation={"t_final": t_final, "dt": dt},
                        metrics={"windows": {f"w{k}": list(s) for k, s in enumerate(spans)}})

    assert windows([0.5, 0.5]) == [("metrics.windows.w0",
                                    "a window is [t0, t1] with t0 < t1, got [0.5, 0.5]")]
    assert windows([0.5, 1.5]) == [("metrics.windows.w0",
                                    "window [0.5, 1.5] ends after the run (1.0 s)")]
    # The end of the run and a few ulps beyond it are in; a window one dt long holds two
    # samples, one that starts 1.5e-9 after a sample (beyond the 1e-9 slack) one only.
    spec(simulation={"t_final": 1.0, "dt": 0.1},
         metrics={"windows": {"a": [0.5, 1.0], "b": [0.2, 1.0 + 1e-13], "c": [0.5, 0.6]}})
    # The slack is 1e-12 of t_final: an end exactly that far beyond is in, one twice as far
    # is after the run.
    spec(simulation={"t_final": 1.0, "dt": 0.1},
         metrics={"windows": {"edge": [0.5, 1.0 * (1 + 1e-12)]}})
    assert windows([0.5, 1.0 * (1 + 2e-12)]) == [(
        "metrics.windows.w0", f"window [0.5, {1.0 * (1 + 2e-12)}] ends after the run (1.0 s)")]
    assert windows([0.5000000015, 0.6]) == [(
        "metrics.windows.w0", "window [0.5000000015, 0.6] holds 1 output sample(s) at dt = "
                              "0.1 s; a window needs at least two (make it at least dt long)")]
    # At t = 20 the slack is 1e-9 x 20: a start 1e-8 after a sample is still on it.
    spec(simulation={"t_final": 20.0, "dt": 0.1},
         metrics={"windows": {"late": [19.90000001, 20.0]}})


def test_the_tracked_states_read_off_q():
    assert spec().tracked == (2,)
    assert spec(design={**MSD["design"], "Q": {"track": ["cart1_pos", "cart3_pos"]}}
                ).tracked == (0, 2)
    diag = {**MSD["design"], "Q": [1.0, 1.0, 9.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    assert spec(design=diag).tracked == (2,)
    two = {**MSD["design"], "Q": [9.0, 9.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    assert spec(design=two).tracked == ()  # two largest: no single tracked state
    one_state = {"plant": {"model": "matrix", "A": [[-1.0]], "B": [[1.0]]},
                 "controllers": ["lqr"], "design": {"Q": [5.0], "R": 1.0, "gamma": 2.0},
                 "simulation": {"t_final": 1.0, "dt": 0.01}}
    assert scenario_from_data(Source(one_state, "o.yaml", {})).spec.tracked == ()
    assert problems(design={**MSD["design"], "Q": [1.0, 2.0, 3.0]}) == [
        ("design.Q", "Q as a diagonal list needs 8 entries, got 3")]


def drawn(*parameters, plant=None):
    return dict(uncertainty=list(parameters), **({"plant": plant} if plant else {}))


def test_draw_ranges_at_the_limits_of_the_entries():
    two = {"model": "mass_spring_damper", "carts": 2, "actuated_carts": [1]}
    # Exactly at the limit of 1e12 is allowed: a stiffness, an A entry, a B entry.
    spec(**drawn({"parameter": "stiffness", "uniform": [1.0, 1.0e12]}, plant=two),
         design={"Q": [1.0, 1.0, 1.0, 1.0], "R": 1.0, "gamma": 1.0})
    spec(**drawn({"parameter": "A", "entry": ["cart1_pos", "cart1_pos"],
                  "uniform": [0.0, 1.0e12], "apply": "add"}))
    spec(**drawn({"parameter": "effectiveness", "input": "u1", "uniform": [0.5, 1.0e12]}))
    # A stiffness down to exactly 0 (a cut link) is physical; a mass down to 0 is not.
    spec(**drawn({"parameter": "stiffness", "uniform": [0.0, 1.0], "apply": "value"}))
    assert problems(**drawn({"parameter": "mass", "uniform": [-1.2, -0.5],
                             "apply": "add"})) == [(
        "uncertainty.0.parameter", "this distribution can make mass <= 0, which is not "
        "physical: its draws span [-1.2, -0.5] (its bounds), giving mass down to -0.2; "
        "narrow it, or use a lognormal")]
    assert problems(**drawn({"parameter": "stiffness", "uniform": [0.0, 2.0e12],
                             "apply": "add"})) == [(
        "uncertainty.0.parameter", "this distribution can make stiffness 2e+12, beyond "
        "1e+12: its draws span [0, 2e+12] (its bounds); the numerics do not resolve such "
        "a plant (narrow it)")]
    # A zero entry times an unbounded lognormal stays zero (0 x inf is not nan here).
    spec(**drawn({"parameter": "A", "entry": ["cart1_pos", "cart1_pos"],
                  "lognormal": {"median": 1.0, "sigma": 100.0}, "apply": "multiply"}))


@pytest.mark.parametrize("sigma, low, high", [
    (745.5 / 8, "0", "inf"),            # exp(-745.5) underflows, exp(745.5) overflows
    (745.0 / 8, "4.94e-324", "inf"),    # exp(-745) is the smallest subnormal
    (709.0 / 8, "1.22e-308", "8.22e+307"),
    (709.5 / 8, "7.38e-309", "1.35e+308"),  # still finite: exp overflows above 709.78
    (709.9 / 8, "4.95e-309", "inf"),
])
def test_a_lognormals_range_underflows_and_overflows_as_the_draw_would(sigma, low, high):
    assert problems(**drawn({"parameter": "damping", "apply": "value",
                             "lognormal": {"median": 1.0, "sigma": sigma}})) == [(
        "uncertainty.0.parameter",
        f"this distribution can make damping {high}, beyond 1e+12: its draws span [{low}, "
        f"{high}] (median * exp(+-8 sigma)); the numerics do not resolve such a plant "
        "(narrow it)")]


def test_a_lognormal_mass_that_can_underflow_to_zero_is_refused():
    assert problems(**drawn({"parameter": "mass", "apply": "value",
                             "lognormal": {"median": 1.0, "sigma": 745.5 / 8}})) == [(
        "uncertainty.0.parameter", "this distribution can make mass <= 0, which is not "
        "physical: its draws span [0, inf] (median * exp(+-8 sigma)), giving mass down to 0; "
        "narrow its sigma")]


def test_the_worst_corner_of_a_drawn_chain():
    # Masses down to 0.1 kg with links up to 1e11 N/m: A reaches 2e12 there (cart 2
    # between two links), beyond the limit, although each range alone is fine.
    ps = [{"parameter": "mass", "uniform": [0.1, 1.0]},
          {"parameter": "stiffness", "uniform": [1.0, 1.0e11]}]
    assert problems(**drawn(*ps)) == [(
        "uncertainty.1.parameter", "the draws can give the chain masses down to 0.1 with "
        "stiffness up to 1e+11 and damping up to 0.6: mass, stiffness and damping give A an "
        "entry of magnitude 2e+12, beyond 1e+12: the design's matrix functions do not "
        "resolve such a plant (rescale the units)")]
    # Dampings up to 1e11 as well: the same corner, now through the damping.
    ds = [{"parameter": "mass", "uniform": [0.1, 1.0]},
          {"parameter": "damping", "uniform": [0.0, 1.0e11]}]
    ((field, message),) = problems(**drawn(*ds))
    assert field == "uncertainty.1.parameter" and message.startswith(
        "the draws can give the chain masses down to 0.1 with stiffness up to 36 and "
        "damping up to 1e+11: ")
    # Heavier carts make the same links fine.
    spec(**drawn({"parameter": "mass", "uniform": [0.5, 1.0]},
                 {"parameter": "stiffness", "uniform": [1.0, 1.0e11]}))


@pytest.mark.parametrize("actuator, field, message", [
    ({"effectiveness": 1.0e7}, "actuators.u1.effectiveness",
     "effectiveness 1e+07 makes u1 move the plant as a B entry of 1e+13, beyond 1e+12 (the "
     "limit on plant entries): the numerics do not resolve such a plant"),
    ({"time_constant": 1.0e-10}, "actuators.u1.time_constant",
     "time_constant 1e-10 s is below 1e-06 of the internal step (0.001 s): a lag that fast is "
     "not resolved (the step's exponential loses its digits); leave time_constant out for "
     "an ideal actuator"),
    ({"rate_limit": 2.0e6}, "actuators.u1.rate_limit",
     "rate_limit 2e+06 per second moves the actuator by up to 2000 per internal step (0.001 "
     "s), more than 1000: a limit that loose is not resolved; leave rate_limit out for none, or "
     "set a smaller simulation.max_step"),
])
def test_actuators_the_numerics_do_not_resolve(actuator, field, message):
    plant = {"model": "matrix", "A": [[0.0, 1.0], [0.0, 0.0]], "B": [[0.0], [1.0e6]]}
    data = {**MSD, "plant": plant, "design": {"Q": [1.0, 1.0], "R": 1.0, "gamma": 1.0},
            "actuators": {"u1": actuator}}
    with pytest.raises(InputError) as info:
        scenario_from_data(Source(data, "s.yaml", {}))
    assert [(".".join(map(str, p.path)), p.message) for p in info.value.problems] == [
        (field, message)]


def test_a_sweep_range_is_rounded_inside_and_exact_at_its_ends():
    from smcsq.files.config.sweep import RANGE_DIGITS, Range

    assert RANGE_DIGITS == 12
    # The middle value rounded to 12 significant digits; the ends as written, though
    # they carry 16.
    a, b = 0.1234567890123456, 0.9876543210987654
    assert Range(start=a, stop=b, num=3).values() == [a, float(f"{(a + b) / 2:.12g}"), b]
    # Linear: 0.1 .. 0.7 in steps of 0.1 without linspace's 0.30000000000000004.
    assert Range(start=0.1, stop=0.7, num=7).values() == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    assert Range(start=0.0, stop=1.0, num=5).values() == [0.0, 0.25, 0.5, 0.75, 1.0]
    # Logarithmic: decades.
    assert Range(start=1.0, stop=1000.0, num=4, log=True).values() == [1.0, 10.0, 100.0,
                                                                       1000.0]
    assert Range(start=1e-3, stop=1e3, num=7, log=True).values() == [
        1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3]
    # One value is the start; two are the ends.
    assert Range(start=5.0, stop=9.0, num=1).values() == [5.0]
    assert Range(start=5.0, stop=9.0, num=2).values() == [5.0, 9.0]
    assert Range(start=a, stop=b, num=2).values() == [a, b]


def test_the_worst_chain_is_judged_without_numpy_warnings():
    # Masses down to 1e-307 kg under the 36 N/m links: k / m overflows; the check refuses
    # the chain with its message, and no RuntimeWarning reaches the user.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ((field, message),) = problems(**drawn({"parameter": "mass",
                                                "uniform": [1e-307, 1.0]}))
    assert field == "uncertainty.0.parameter" and message == (
        "the draws can give the chain masses down to 1e-307 with stiffness up to 36 and "
        "damping up to 0.6: mass, stiffness and damping give A an entry of magnitude inf, "
        "beyond 1e+12: the design's matrix functions do not resolve such a plant (rescale "
        "the units)")


def test_a_zero_link_times_any_lognormal_stays_zero_in_the_worst_chain():
    # Links of stiffness and damping 0 (free carts) multiplied by a lognormal that reaches
    # inf stay 0 (0 x inf is a zero entry), so even very light carts give A no large entry.
    free = {"model": "mass_spring_damper", "carts": 2, "actuated_carts": [1, 2],
            "stiffness": 0.0, "damping": 0.0}
    spec(**drawn({"parameter": "mass", "uniform": [1e-13, 1.0]},
                 {"parameter": "stiffness", "apply": "multiply",
                  "lognormal": {"median": 1.0, "sigma": 100.0}}, plant=free),
         design={"Q": [1.0, 1.0, 1.0, 1.0], "R": [1.0, 1.0], "gamma": 1.0})


def test_rings_far_larger_than_the_samples_are_added_to_them():
    # 200 sensor rings of 199 s / 1e-4 s = 1,990,000 samples each (3.18e9 bytes) beside
    # 2,001 samples of 816 columns (2.6e7 bytes): about 3.0 GiB.
    data = {**MSD, "plant": {"model": "mass_spring_damper", "carts": 200,
                             "actuated_carts": [1, 200]},
            "simulation": {"t_final": 200.0, "dt": 0.1, "max_step": 1.0e-4},
            "sensors": {f"cart{i}_pos": {"delay": 199.0} for i in range(1, 201)}}
    with pytest.raises(InputError) as info:
        scenario_from_data(Source(data, "s.yaml", {}))
    rings = 200 * 1_990_000
    gib = (2001 * (2 * 400 + 16) * 8 * 2 + rings * 8) / 2 ** 30
    assert f"{gib:.1f}" == "3.0"
    messages = [p.message for p in info.value.problems]
    assert messages[0] == (
        f"a run of 2,001 samples of 400 states with delay rings of {rings:,} samples "
        f"(internal step 0.0001 s) needs about {gib:.1f} GiB per controller, above the 1 GiB "
        "limit; use a larger dt or a shorter t_final, or shorter delays")
    # and the rings' cost per step puts the work over its limit too (1.5 a ring a step)
    assert len(messages) == 2 and messages[1].startswith("the run's work estimate is ")


def test_the_nonlinear_f16_counts_two_and_a_half_times_the_work():
    # 2e7 internal steps of the 4-state loop: 2.04e7 step equivalents linearised, within
    # the limit of 5e7; 2.5 times that on the nonlinear F-16, beyond it.
    f16 = {"plant": {"model": "f16_nonlinear", "V_t": 502.0, "altitude": 500.0,
                     "gamma": 0.0, "xcg": 0.30, "engine": "static"},
           "controllers": ["pseudo_inverse"],
           "design": {"Q": {"track": "gamma_fp", "weight": 1.0e9}, "R": [0.01, 1000.0],
                      "gamma": 20.0},
           "simulation": {"t_final": 2000.0, "dt": 0.01, "max_step": 1.0e-4}}
    work = run_work(4, 20_000_000, 1, True)
    assert work == pytest.approx(2.5 * 2e7 * (1 + 24 ** 2 / 32000), rel=1e-12)
    with pytest.raises(InputError) as info:
        scenario_from_data(Source({**f16, "plant": {**f16["plant"], "simulate": "nonlinear"}},
                                  "f.yaml", {}))
    assert [(p.path, p.message) for p in info.value.problems] == [(("simulation",), (
        f"the run's work estimate is {work:.3g} step equivalents (1 controller(s) x "
        f"20,000,000 internal steps of 0.0001 s x {work / 2e7:.3g} for 4 states on the "
        "nonlinear F-16), above the limit of 5e+07 (about a quarter of an hour); use a "
        "larger dt or max_step, delays that are whole multiples of dt, a shorter t_final or "
        "fewer controllers"))]
    scenario_from_data(Source({**f16, "plant": {**f16["plant"], "simulate": "linearised"}},
                              "f.yaml", {}))


def test_the_simulation_settings_carry_the_file_s_values_and_delays():
    sim = {"t_final": 1.0, "dt": 0.001, "max_step": 5.0e-4, "divergence_threshold": 123.0}
    settings = spec(simulation=sim).simulation
    assert (settings.t_final, settings.dt, settings.max_step,
            settings.divergence_threshold, settings.delays) == (1.0, 0.001, 5.0e-4, 123.0, ())
    delayed = spec(simulation=sim, input_delay=0.002,
                   sensors={"cart1_pos": {"delay": 0.003}}).simulation
    assert (delayed.divergence_threshold, delayed.delays) == (123.0, (0.002, 0.003))
    # A sensor of delay 0 has none: accepted (0 is no whole number >= 1 of any step, so
    # taken in as a delay it would be refused), and the run keeps the plain step.
    undelayed = spec(simulation=sim, sensors={"cart1_pos": {"delay": 0.0}}).simulation
    assert (undelayed.delays, undelayed.internal_step) == ((), 5.0e-4)


@pytest.mark.parametrize("changes, field", [
    ({"input_delay": 1.5e-7}, "input_delay"),
    ({"actuators": {"u2": {"delay": 1.5e-7}}}, "actuators.u2.delay"),
    # A sensor's delay below a second is one too; the one that fits is not blamed.
    ({"sensors": {"cart1_pos": {"delay": 0.0015}, "cart2_pos": {"delay": 1.5e-7}}},
     "sensors.cart2_pos.delay"),
])
def test_a_delay_no_internal_step_divides_is_blamed_on_its_field(changes, field):
    # No dt / k with k <= 1000 (down to 1e-6 s) divides 1.5e-7 s.
    assert problems(**changes) == [(field, (
        "delay 1.5e-07 s is not a whole number of internal steps: the internal step is dt/k "
        "(dt = 0.001 s, k <= 1000); choose delays that are whole multiples of one such "
        "step"))]


def test_delays_with_no_common_internal_step_are_blamed_once():
    # 1/31 and 1/37 of dt are each dt/k-whole (k = 31, 37), together they need k = 1147,
    # beyond 1000: one problem, on the first delay's field, naming both.
    a, b = 0.001 / 31, 0.001 / 37
    assert problems(input_delay=a, sensors={"cart1_pos": {"delay": b}}) == [(
        "input_delay", f"the delays {sorted([a, b])} have no common internal step: the "
        "internal step is dt/k (dt = 0.001 s, k <= 1000); choose delays that are whole "
        "multiples of one such step")]
    # With max_step the rule says so.
    assert problems(input_delay=1.5e-7,
                    simulation={"t_final": 1.0, "dt": 0.001, "max_step": 2.5e-4}) == [(
        "input_delay", "delay 1.5e-07 s is not a whole number of internal steps: the internal "
        "step is dt/k (dt = 0.001 s, k <= 1000, dt/k <= max_step = 0.00025 s); choose delays "
        "that are whole multiples of one such step")]


def test_the_work_refusal_on_a_linear_plant_states_its_numbers():
    # 3 controllers x 2e7 internal steps x 1.032 (8 states): 6.19e7, beyond 5e7.
    work = run_work(8, 20_000_000, 3, False)
    assert work == pytest.approx(3 * 2e7 * (1 + 32 ** 2 / 32000), rel=1e-12)
    assert problems(controllers=["lqr", "pseudo_inverse", "squaring"],
                    simulation={"t_final": 2000.0, "dt": 0.1, "max_step": 1.0e-4}) == [(
        "simulation", f"the run's work estimate is {work:.3g} step equivalents (3 controller(s) "
        f"x 20,000,000 internal steps of 0.0001 s x {work / 6e7:.3g} for 8 states), above the "
        "limit of 5e+07 (about a quarter of an hour); use a larger dt or max_step, delays that "
        "are whole multiples of dt, a shorter t_final or fewer controllers")]


# The linear refusal above (3 controllers x 2e7 internal steps of 1e-4 s, 8 states) with
# delay rings of 1e-3 s, each 1.5 more step equivalents a step.
LONG = {"controllers": ["lqr", "pseudo_inverse", "squaring"],
        "simulation": {"t_final": 2000.0, "dt": 0.1, "max_step": 1.0e-4}}


@pytest.mark.parametrize("changes, rings", [
    ({"input_delay": 0.001}, 1),  # one ring however many inputs it delays
    ({"input_delay": 0.001, "sensors": {"cart1_pos": {"delay": 0.001}}}, 2),
    ({"actuators": {"u1": {"delay": 0.001}}, "sensors": {"cart1_pos": {"delay": 0.001},
                                                        "cart2_pos": {"delay": 0.002}}}, 3),
    # a sensor of delay 0 keeps no ring
    ({"sensors": {"cart1_pos": {"delay": 0.0}}}, 0),
])
def test_the_work_refusal_counts_the_delay_rings(changes, rings):
    work = run_work(8, 20_000_000, 3, False, rings)
    assert work == pytest.approx(3 * 2e7 * (1 + 32 ** 2 / 32000 + 1.5 * rings), rel=1e-12)
    delayed = {0: "", 1: " with 1 delay ring"}.get(rings, f" with {rings} delay rings")
    assert problems(**LONG, **changes) == [(
        "simulation", f"the run's work estimate is {work:.3g} step equivalents (3 controller(s) "
        f"x 20,000,000 internal steps of 0.0001 s x {work / 6e7:.3g} for 8 states{delayed}), "
        "above the limit of 5e+07 (about a quarter of an hour); use a larger dt or max_step, "
        "delays that are whole multiples of dt, a shorter t_final or fewer controllers")]


def test_a_work_estimate_of_exactly_the_limit_is_accepted():
    # "At most 5e7 step equivalents" (README, "Limits"): a 146-cart chain (n = 292, so
    # (2n + 16)^2 / 32000 = 11.25) with 96 sensor rings costs 1 + 11.25 + 144 = 156.25 a
    # step, every term exact in binary; 320,000 internal steps of 1 ms make 5e7 exactly.
    # One ring more is 1.5 x 320,000 above it.
    # (Q tracks a state the chain lacks: the one problem left once the estimates pass,
    # and it spares the 292-state design check, most of the validation's time.)
    def data(sensors):
        return {"plant": {"model": "mass_spring_damper", "carts": 146,
                          "actuated_carts": [1, 146]},
                "design": {"Q": {"track": "cart147_pos"}, "R": [1.0, 1.0], "gamma": 1.0},
                "simulation": {"t_final": 320.0, "dt": 1.0, "max_step": 0.001},
                "sensors": {f"cart{i}_pos": {"delay": 0.001} for i in range(1, sensors + 1)}}

    assert run_work(292, 320_000, 1, False, 96) == 5e7
    ((field, message),) = problems(**data(96))
    assert field == "design.Q.track" and message.startswith("unknown state 'cart147_pos'")
    work = run_work(292, 320_000, 1, False, 97)
    assert work == 5e7 + 1.5 * 320_000
    (problem,) = problems(**data(97))
    assert problem[1].startswith(
        f"the run's work estimate is {work:.3g} step equivalents (1 controller(s) x 320,000 "
        "internal steps of 0.001 s x 158 for 292 states with 97 delay rings), above")
