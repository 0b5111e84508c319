"""The actuator blocks with several inputs at once and the ideal rate limiter's modes,
against closed-form responses (blocks/actuation.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from smcsq.base.spec import Actuator, ControllerSpec, Signal, frozen_array
from smcsq.control.laws import LawDesign
from smcsq.models.plants import matrix_plant
from smcsq.simulation.blocks.actuation import RateLag, Stuck
from smcsq.simulation.blocks.core import Assembly
from smcsq.simulation.blocks.loop import build
from smcsq.simulation.blocks.sources import Exosystem
from smcsq.simulation.engine import simulate

from .actuators import response


def _open_loop(actuators, commands, t_final, dt):
    """u_cmd = the commands (fed through, no feedback) into the actuators; returns the
    times and u_applied (samples, inputs)."""
    m = len(actuators)
    zero, eye = frozen_array(np.zeros((m, m))), frozen_array(np.eye(m))
    law = LawDesign(law="open_loop", Kx=zero, Fd=eye, Fdd=zero, L=None, W=None, G=None,
                    inverted=eye, condition_number=1.0,
                    closed_loop_eigenvalues=np.zeros(m, dtype=complex))
    plant = matrix_plant(np.zeros((m, m)), np.eye(m))
    loop = build(plant, law, ControllerSpec("open_loop", "open_loop"), commands,
                 np.zeros(m), actuators)
    sol = simulate(loop.system, loop.z0, t_final, dt)
    modes = sol.modes if sol.modes is not None else [None] * sol.z.shape[1]
    app = np.array([loop.rows(int(sol.segments[k]), modes[k])["u_applied"] @ sol.z[0, k]
                    for k in range(sol.z.shape[1])])
    return np.arange(sol.z.shape[1]) * dt, app


def test_a_servo_and_an_ideal_rate_limiter_side_by_side():
    # Input 0: lag 0.1 s clipped to 2/s on a unit step (ramp to 0.8 at 0.4 s, then the
    # lag); input 1: ideal limiter at 1/s on a step of 0.5 (ramp to it at 0.5 s, hold).
    acts = (Actuator(time_constant=0.1, rate_limit=2.0), Actuator(rate_limit=1.0))
    t, app = _open_loop(acts, (Signal("step", value=1.0), Signal("step", value=0.5)),
                        1.0, 0.01)
    servo = np.where(t <= 0.4, 2.0 * t, 1.0 - 0.2 * np.exp(-(t - 0.4) / 0.1))
    np.testing.assert_allclose(app[:, 0], servo, atol=1e-9)
    np.testing.assert_allclose(app[:, 1], np.minimum(t, 0.5), atol=1e-9)


def test_surfaces_stuck_from_the_start_hold_their_positions():
    # Two surfaces stuck at t = 0: at their positions (-0.2, 0.3), or at trim (0).
    acts = (Actuator(stuck_onset=0.0, stuck_position=-0.2), Actuator(),
            Actuator(stuck_onset=0.0, stuck_position=0.3), Actuator(stuck_onset=0.0))
    cmds = tuple(Signal("sine", amplitude=1.0, frequency=1.0 + j) for j in range(4))
    t, app = _open_loop(acts, cmds, 1.0, 0.01)
    np.testing.assert_allclose(app[:, 0], -0.2, atol=0)
    np.testing.assert_allclose(app[:, 1], np.sin(2.0 * t), atol=1e-12)
    np.testing.assert_allclose(app[:, 2], 0.3, atol=0)
    np.testing.assert_allclose(app[:, 3], 0.0, atol=0)


def test_a_surface_stuck_later_at_a_given_position():
    sig = Signal("sine", amplitude=1.0, frequency=3.0)
    t, _, app = response(Actuator(stuck_onset=0.45, stuck_position=0.25), sig, 1.0, 0.01)
    np.testing.assert_allclose(app, np.where(t < 0.45, np.sin(3 * t), 0.25), atol=1e-12)


def test_stuck_block_defaults_and_rows():
    acts = (Actuator(stuck_onset=0.2), Actuator(), Actuator(stuck_onset=0.0,
                                                            stuck_position=0.7))
    stuck = Stuck(acts)
    assert stuck.reads == ("delta",) and stuck.writes == ("u_stuck",)
    assert stuck.n_states == 2 and stuck.events() == (0.2,)
    ref = Exosystem((Signal("sine", amplitude=1.0, frequency=1.0),
                     Signal("constant", offset=2.0), Signal("constant", offset=3.0)), ())
    asm = Assembly([ref, RateLag((Actuator(), Actuator(), Actuator()), "x_ref"), stuck])
    z = asm.initial()
    assert list(z[stuck.states]) == [0.0, 0.7]
    U0 = asm.signal("u_stuck", 0, ())
    xr = asm.signal("x_ref", 0, ())
    np.testing.assert_array_equal(U0[:2], xr[:2])  # input 0 sticks only at 0.2
    np.testing.assert_array_equal(U0[2], np.eye(asm.size)[stuck.offset + 1])
    U1 = asm.signal("u_stuck", 1, ())
    np.testing.assert_array_equal(U1[0], np.eye(asm.size)[stuck.offset])


def test_an_ideal_limiter_ramps_to_a_moving_command_then_tracks_it_above_one():
    # c(t) = 1.5 + 0.5 sin 2t moves at up to 1/s; a 10/s limiter ramps from 0 until
    # 10 t = c(t), then follows c exactly (the command is far from 0: the gap tolerance
    # is relative to it).
    c = lambda t: 1.5 + 0.5 * np.sin(2 * t)  # noqa: E731
    t_meet = brentq(lambda t: 10 * t - c(t), 0.0, 1.0, xtol=1e-14)
    t, cmd, app = response(Actuator(rate_limit=10.0),
                           Signal("sine", amplitude=0.5, frequency=2.0, offset=1.5), 2.0,
                           0.01)
    np.testing.assert_allclose(cmd, c(t), atol=1e-12)
    np.testing.assert_allclose(app, np.where(t <= t_meet, 10 * t, c(t)), atol=1e-9)
    assert 0.1 < t_meet < 0.2 and math.isclose(app[-1], c(2.0), abs_tol=1e-9)


def test_an_ideal_limiter_ramping_up_ramps_down_when_the_command_steps_below_it():
    # Command 1 until 0.3, then 0; limit 2/s: up to 0.6 at 0.3, then down to 0 at 0.6.
    t, _, app = response(Actuator(rate_limit=2.0),
                         Signal("step", time=0.3, value=0.0, initial=1.0), 0.8, 0.01)
    expected = np.where(t <= 0.3, 2.0 * t, np.maximum(0.6 - 2.0 * (t - 0.3), 0.0))
    np.testing.assert_allclose(app, expected, atol=1e-9)


def test_a_tracking_ideal_limiter_ramps_down_after_a_step_down_of_its_command():
    # Command 0.5, then -0.5 from t = 0.5; limit 2/s: up to 0.5 at 0.25 s, tracks, then
    # ramps down from 0.5 at 0.5 s to -0.5 at 1.0 s (a jump to minus the position).
    t, _, app = response(Actuator(rate_limit=2.0),
                         Signal("step", time=0.5, value=-0.5, initial=0.5), 1.5, 0.01)
    expected = np.where(t <= 0.5, np.minimum(2.0 * t, 0.5),
                        np.maximum(0.5 - 2.0 * (t - 0.5), -0.5))
    np.testing.assert_allclose(app, expected, atol=1e-9)
    # Two located switches (caught up at 0.25 s and at 1.0 s); the step at 0.5 s is an
    # event, after which the limiter ramps down at once (no ramp the wrong way first).
    from .actuators import _feedthrough_law

    loop = build(matrix_plant([[0.0]], [[1.0]]), _feedthrough_law(),
                 ControllerSpec("open_loop", "open_loop"),
                 (Signal("step", time=0.5, value=-0.5, initial=0.5),), np.zeros(1),
                 (Actuator(rate_limit=2.0),))
    assert simulate(loop.system, loop.z0, 1.5, 0.01).switches == 2


def test_an_ideal_limiter_catching_a_slower_command_switches_once():
    # 1.5 + 0.5 sin 2t (|rate| <= 1) from 0 at 10/s: one ramp, caught once, then it
    # tracks: exactly one located switch (no chattering between ramp and track).
    act = Actuator(rate_limit=10.0)
    _, _, loop_app = response(act, Signal("sine", amplitude=0.5, frequency=2.0, offset=1.5),
                              2.0, 0.01)
    from .actuators import _feedthrough_law

    plant = matrix_plant([[0.0]], [[1.0]])
    loop = build(plant, _feedthrough_law(), ControllerSpec("open_loop", "open_loop"),
                 (Signal("sine", amplitude=0.5, frequency=2.0, offset=1.5),), np.zeros(1),
                 (act,))
    sol = simulate(loop.system, loop.z0, 2.0, 0.01)
    assert sol.path == "hybrid" and sol.switches == 1
    assert loop_app[-1] == pytest.approx(1.5 + 0.5 * math.sin(4.0), abs=1e-9)


def test_two_ideal_limiters_on_fast_commands_ramp_each_on_its_own():
    # 2 sin t and -2 sin t move at up to 2/s; at 1/s both limiters ramp from the start
    # (t, -t) until t = 2 sin t (test_actuators: t_meet), then track.
    acts = (Actuator(rate_limit=1.0), Actuator(rate_limit=1.0))
    t, app = _open_loop(acts, (Signal("sine", amplitude=2.0, frequency=1.0),
                               Signal("sine", amplitude=-2.0, frequency=1.0)), 2.0, 0.001)
    t_meet = 1.8954942670339809
    single = np.where(t <= t_meet, t, 2 * np.sin(t))
    np.testing.assert_allclose(app[:, 0], single, atol=1e-9)
    np.testing.assert_allclose(app[:, 1], -single, atol=1e-9)


def test_two_limiters_switch_at_their_own_instants():
    # Every input's guard is watched: ideal limiters at 1/s on 2 sin t and -1.8 sin t
    # catch their commands at t = 2 sin t (1.895) and t = 1.8 sin t (1.765), then track
    # (|2 cos t|, |1.8 cos t| <= 1 until 2.09 and 2.16); servos (0.1 s, 2/s) and
    # (0.2 s, 1/s) on unit steps leave their ramps at 0.4 s and 0.8 s.
    acts = (Actuator(rate_limit=1.0), Actuator(rate_limit=1.0))
    t, app = _open_loop(acts, (Signal("sine", amplitude=2.0, frequency=1.0),
                               Signal("sine", amplitude=-1.8, frequency=1.0)), 2.05, 0.001)
    meet0 = brentq(lambda s: s - 2 * math.sin(s), 1.0, 2.5, xtol=1e-15)
    meet1 = brentq(lambda s: s - 1.8 * math.sin(s), 1.0, 2.5, xtol=1e-15)
    assert abs(meet0 - meet1) > 0.1
    np.testing.assert_allclose(app[:, 0], np.where(t <= meet0, t, 2 * np.sin(t)),
                               atol=1e-9)
    np.testing.assert_allclose(app[:, 1], np.where(t <= meet1, -t, -1.8 * np.sin(t)),
                               atol=1e-9)
    servos = (Actuator(time_constant=0.1, rate_limit=2.0),
              Actuator(time_constant=0.2, rate_limit=1.0))
    t, app = _open_loop(servos, (Signal("step", value=1.0),) * 2, 1.5, 0.001)
    np.testing.assert_allclose(
        app[:, 0], np.where(t <= 0.4, 2.0 * t, 1.0 - 0.2 * np.exp(-(t - 0.4) / 0.1)),
        atol=1e-9)
    np.testing.assert_allclose(
        app[:, 1], np.where(t <= 0.8, t, 1.0 - 0.2 * np.exp(-(t - 0.8) / 0.2)), atol=1e-9)


def test_rate_lag_reads_the_limited_command_by_default():
    lag = RateLag((Actuator(time_constant=0.1),))
    assert lag.reads == ("u_pos", "one") and lag.writes == ("delta",)


def test_an_effectiveness_change_that_never_comes_is_no_event():
    act = Actuator(effectiveness=0.5, effectiveness_onset=math.inf)
    from smcsq.simulation.blocks.actuation import Effectiveness

    assert Effectiveness((act,), "u").events() == ()
    _, cmd, app = response(act, Signal("sine", amplitude=1.0, frequency=1.0), 1.0, 0.01)
    np.testing.assert_array_equal(app, cmd)


@pytest.mark.parametrize("previous, offset, mode", [
    (None, 0.0, 0),  # judged afresh at the command: tracking
    (None, 5e-7, -1),  # judged afresh above the command (a jump): ramp down
    ((1,), 5e-7, 0),  # ramping up, just past the command (round-off): caught up
    ((-1,), -5e-7, 0),  # ramping down, just past it: caught up
    ((1,), -5e-7, 1),  # ramping up, still (just) below the command: ramping on
    ((-1,), 5e-7, -1),  # ramping down, still (just) above it: ramping on
    ((1,), 0.5, -1),  # ramping up, the command stepped far below: ramp down
    ((-1,), -0.5, 1),  # ramping down, the command stepped far above: ramp up
    ((0,), 5e-7, -1),  # tracking, the command jumped below: ramp down
    ((0,), 5e-10, 0),  # tracking within round-off of it: tracking on
])
def test_an_ideal_limiter_judges_its_mode_from_the_previous_one(previous, offset, mode):
    # The state of an ideal rate limiter on the command x_ref = 1 sits `offset` above it.
    ref = Exosystem((Signal("constant", offset=1.0),), ())
    lag = RateLag((Actuator(rate_limit=2.0),), "x_ref")
    asm = Assembly([ref, lag])
    z = np.array([1.0, 1.0 + offset])
    assert asm.mode_of(0, z, None if previous is None else (previous,)) == ((mode,),)


def test_an_ideal_limiter_below_one_ramps_up_after_a_command_rising_faster():
    # c(t) = 0.9 sin t rises at 0.9/s from 0, faster than a 0.6/s limiter (both rates
    # below 1): the limiter ramps up at its limit, 0.6 t, until it meets the command.
    t_meet = brentq(lambda t: 0.6 * t - 0.9 * np.sin(t), 0.5, 2.0, xtol=1e-14)
    t, cmd, app = response(Actuator(rate_limit=0.6), Signal("sine", amplitude=0.9,
                                                            frequency=1.0), 1.0, 0.01)
    np.testing.assert_allclose(cmd, 0.9 * np.sin(t), atol=1e-12)
    assert t_meet > 1.0
    np.testing.assert_allclose(app, 0.6 * t, atol=1e-9)
