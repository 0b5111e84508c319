"""The texts of the scenario, tune and sweep checks that had no test of their own, word
for word: error messages are part of the contract (a user's scripts and notes quote
them), so a refactoring of the checks must leave them alone."""

from __future__ import annotations

import pytest

from smcsq.base.errors import InputError, format_path
from smcsq.files.config import load_scenario
from smcsq.files.config.sweep import load_sweep
from smcsq.files.config.tune import load_tune

MSD = """\
plant: {model: mass_spring_damper}
controllers: [squaring]
design: {Q: {track: cart3_pos, weight: 1.0e+9}, R: [10.0, 10.0], gamma: 20.0}
simulation: {t_final: 1.0, dt: 0.01}
"""

MATRIX = """\
plant: {model: matrix, A: [[0.0, 1.0], [-1.0, -1.0]], B: [[0.0], [1.0e+6]]}
controllers: [lqr]
design: {Q: [1.0, 1.0], R: 1.0, gamma: 1.0}
simulation: {t_final: 1.0, dt: 0.01}
"""

F16 = """\
plant: {model: f16_nonlinear, altitude: 500.0}
controllers: [pseudo_inverse]
design: {Q: {track: gamma_fp, weight: 1.0e+9}, R: [0.01, 1000.0], gamma: 20.0}
simulation: {t_final: 0.1, dt: 0.001}
"""

# (scenario text, field, message)
SCENARIOS = [
    (MSD + "uncertainty:\n  - {parameter: mass, entry: [cart1_pos, cart1_pos], "
     "relative: 0.1}\n", "uncertainty[0].entry",
     "entry does not apply to parameter 'mass' (it takes index)"),
    (MSD + "uncertainty:\n  - {parameter: A, relative: 0.1}\n", "uncertainty[0].entry",
     "parameter 'A' needs entry: [row, column] or entries: [[row, column], ...]"),
    (MSD + "uncertainty:\n  - {parameter: mass, index: 5, relative: 0.1}\n",
     "uncertainty[0].index", "cart 5 is not in 1..4"),
    (MSD + "uncertainty:\n  - {parameter: damping, index: [4], relative: 0.1}\n",
     "uncertainty[0].index", "link 4 is not in 1..3"),
    (MSD + "uncertainty:\n  - {parameter: mass, index: [2, 2], relative: 0.1}\n",
     "uncertainty[0].index", "an index is listed twice"),
    (MSD + "uncertainty:\n  - {parameter: A, entries: [[cart1_pos, cart1_vel], "
     "[0, 4]], relative: 0.1}\n", "uncertainty[0].entry", "an index is listed twice"),
    (MSD + "uncertainty:\n  - {parameter: B, entries: [[cart1_vel, u1], [cart1_vel, "
     "u9]], relative: 0.1}\n", "uncertainty[0].entries[1][1]",
     "unknown input 'u9'; valid: u1, u2"),
    (MSD + "uncertainty:\n  - {parameter: stiffness, uniform: [1.0, 1.0e+13]}\n",
     "uncertainty[0].parameter", "this distribution can make stiffness 1e+13, beyond "
     "1e+12: its draws span [1, 1e+13] (its bounds); the numerics do not resolve such a "
     "plant (narrow it)"),
    (MSD + "uncertainty:\n  - {parameter: damping, uniform: [-0.5, 1.0]}\n",
     "uncertainty[0].parameter", "this distribution can make damping < 0, which is not "
     "physical: its draws span [-0.5, 1] (its bounds), giving damping down to -0.5; narrow "
     "it, or use a lognormal"),
    (MATRIX + "uncertainty:\n  - {parameter: effectiveness, uniform: [0.5, 1.0e+7]}\n",
     "uncertainty[0].parameter", "this distribution can make u1's effectiveness 1e+07, so "
     "that it moves the plant as a B entry of 1e+13, beyond 1e+12: its draws span [0.5, "
     "1e+07] (its bounds); narrow it"),
    (MATRIX + "disturbances:\n  - {name: n, target: state, channel: x1, type: white_noise, "
     "intensity: 1.0, sample_time: 2.0}\n", "disturbances[0].sample_time",
     "sample_time 2 s is longer than the run (1 s): the noise would be one constant sample"),
    (MATRIX + "disturbances:\n  - {name: n, target: state, channel: x1, type: white_noise, "
     "intensity: 1.0, sample_time: 0.015}\n", "disturbances[0].sample_time",
     "sample_time 0.015 s must be a whole multiple of the internal step 0.01 s"),
    (MATRIX.replace("[lqr]", "[{law: lqr, sample_time: 2.0}]"), "controllers[0].sample_time",
     "sample_time 2 s is longer than the run (1 s)"),
    (MATRIX.replace("[lqr]", "[{law: lqr, sample_time: 0.015}]"),
     "controllers[0].sample_time", "sample_time 0.015 s must be a whole multiple of the "
     "internal step 0.01 s (set simulation.max_step to it or a divisor of it)"),
    (F16 + "initial_state: {theta: 1.0}\n", "initial_state",
     "the initial state is outside the F-16 tables' data range: alpha = 59.6056 deg is "
     "beyond 45 deg"),
]

TUNE = """\
name: {name}
base:
  plant: {{model: mass_spring_damper}}
  controllers: [squaring]
  design: {{Q: {{track: cart3_pos, weight: 1.0e+9}}, R: [10.0, 10.0], gamma: 20.0}}
  simulation: {{t_final: 0.5, dt: 0.01}}
{set}space:
  {space}: {{log_uniform: [5.0, 50.0]}}
  design.R.0: {{log_uniform: [1.0, 100.0]}}
objectives:
  - minimize: {{controller: squaring, variable: cart3_pos, metric: rms_error}}
trials: 2
"""

TUNES = [
    (TUNE.format(name="t", set="", space="design.gamma").replace("name: t\n", ""),
     "name", "study name 'a b' (from the file name) is not usable as a folder; set 'name:'"),
    (TUNE.format(name="t", set="set: {design.gamma: -1.0}\n", space="design.Q.weight"),
     "set.design.gamma", "after set: design.gamma: gamma must be > 0, got -1.0"),
    (TUNE.format(name="t", set="", space="design.R").replace(
        "log_uniform: [5.0, 50.0]", "choice: [1.0]"), "space.design.R.0",
     "'design.R.0' lies inside 'design.R'; a value can be searched at one of them only"),
    ("- just a list\n", "<root>", "a tune file must be a mapping"),
]

SWEEP = """\
name: w
base:
  plant: {{model: mass_spring_damper}}
  controllers: [squaring]
  design: {{Q: {{track: cart3_pos, weight: 1.0e+9}}, R: [10.0, 10.0], gamma: 20.0}}
  simulation: {{t_final: 0.5, dt: 0.01}}
{rest}"""

SWEEPS = [
    (SWEEP.format(rest="axes:\n  - {path: design.gamma, values: [1.0, 2.0]}\n"
                       "  - {path: design.gamma, values: [3.0]}\n"), "axes",
     "axis labels repeat: ['gamma', 'gamma']; give each a distinct 'label'"),
    (SWEEP.format(rest="mode: zip\naxes:\n  - {path: design.gamma, values: [1.0, 2.0]}\n"
                       "  - {path: design.R.0, values: [3.0]}\n"), "axes",
     "zip sweeps need axes of equal length, got [2, 1]"),
    (SWEEP.format(rest="axes:\n  - {path: design.gamma, values: [1.0, 1.0]}\n"), "axes",
     "points 0 and 1 have the same name 'gamma-1'; values must differ per axis"),
    ("7\n", "<root>", "a sweep file must be a mapping"),
]


def _problems(loader, tmp_path, text, file="bad.yaml"):
    path = tmp_path / file
    path.write_text(text)
    with pytest.raises(InputError) as info:
        loader(path)
    return [(format_path(p.path), p.message) for p in info.value.problems]


def _assert_named(problems, field, message):
    assert (field, message) in problems, problems


@pytest.mark.parametrize("text, field, message", SCENARIOS)
def test_scenario_checks_say_what_and_where(tmp_path, text, field, message):
    _assert_named(_problems(load_scenario, tmp_path, text), field, message)


@pytest.mark.parametrize("text, field, message", TUNES)
def test_tune_checks_say_what_and_where(tmp_path, text, field, message):
    # A tune file without a name is named after its file (here one with a space).
    file = "bad.yaml" if text.startswith(("name:", "-")) else "a b.yaml"
    _assert_named(_problems(load_tune, tmp_path, text, file), field, message)


@pytest.mark.parametrize("text, field, message", SWEEPS)
def test_sweep_checks_say_what_and_where(tmp_path, text, field, message):
    _assert_named(_problems(load_sweep, tmp_path, text), field, message)
