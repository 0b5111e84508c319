"""The closed loop's wiring where the loop group's mutation run found it untested
(mutation/results/loop.json): anti-windup on a reconfigured loop against an independent
integration, the actuation chain the delay margin reads against the one build wires,
the layout of the loop state, and the events an assembly keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcsq.base.spec import (
    Actuator,
    AntiWindup,
    ControllerSpec,
    Design,
    Reaching,
    Signal,
    frozen_array,
)
from smcsq.control.laws import LawDesign, design_laws
from smcsq.models.plants import matrix_plant
from smcsq.simulation.blocks.core import Assembly, Block
from smcsq.simulation.blocks.loop import LawStage, actuation, build
from smcsq.simulation.blocks.sources import Channel, Exosystem, FreeInput
from smcsq.simulation.engine import simulate
from smcsq.simulation.margins import Chain


def _law(n: int, m: int, rng: np.random.Generator) -> LawDesign:
    M = lambda r, c: frozen_array(rng.standard_normal((r, c)))  # noqa: E731
    return LawDesign(law="squaring", Kx=M(m, n), Fd=M(m, n), Fdd=M(m, n), L=M(m, n),
                     W=M(m, n), G=M(m, m), inverted=M(m, m), condition_number=1.0,
                     closed_loop_eigenvalues=np.zeros(n, dtype=complex))


# --- anti-windup on a reconfigured loop -------------------------------------------------

LIMIT, T_SWITCH, ETA, WIDTH, GAIN = 0.5, 1.0, 0.8, 0.5, 1.5


def test_antiwindup_of_a_reconfigured_loop_matches_an_independent_integration():
    """Law 0 (gamma 2) until 1 s, then law 1 (another design, gamma 3) starting on its
    surface; each law's integral has its own back-calculation
    ``xi_k' = W_k e - k (w / (eta gamma_k)) G_k^+ (u - u_cmd)``; the input is clipped
    at 0.5 (and the first command, about 11, is far beyond it)."""
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    plant = matrix_plant(A, B)
    g0, g1 = 2.0, 3.0
    law0 = design_laws(plant, Design(Q=np.diag([100.0, 1.0]), R=np.eye(1), gamma=g0),
                       ["squaring"])["squaring"]
    law1 = design_laws(plant, Design(Q=np.diag([30.0, 3.0]), R=np.eye(1), gamma=g1),
                       ["squaring"])["squaring"]
    ctrl = ControllerSpec("c", "squaring", reaching=Reaching("sat", ETA, WIDTH),
                          antiwindup=AntiWindup("back_calculation", GAIN))
    loop = build(plant, law0, ctrl, (Signal("constant", offset=1.0), Signal("zero")),
                 np.zeros(2), (Actuator(lower=-LIMIT, upper=LIMIT),), gamma=g0,
                 later_laws=(LawStage(T_SWITCH, law1, g1),))
    assert loop.system.event_times == (T_SWITCH,)
    dt, t_final = 0.005, 5.0
    sol = simulate(loop.system, loop.z0, t_final, dt)
    t = np.arange(sol.z.shape[1]) * dt
    modes = sol.modes if sol.modes is not None else [None] * t.size
    s = np.array([loop.rows(int(sol.segments[k]), modes[k])["s"] @ sol.z[0, k]
                  for k in range(t.size)])[:, 0]
    x = sol.z[0, :, :2]

    xd = np.array([1.0, 0.0])
    laws = [(np.asarray(d.Kx), np.asarray(d.Fd), np.asarray(d.W), np.asarray(d.G), g)
            for d, g in ((law0, g0), (law1, g1))]

    def f(active):
        Kx, Fd, W, G, gamma = laws[active]

        def rhs(_t, z):
            x, xi = z[:2], z[2:]
            e = x - xd
            s = W @ e + gamma * xi
            u_cmd = -Kx @ x + Fd @ xd - ETA * G @ np.clip(s / WIDTH, -1.0, 1.0)
            u = np.clip(u_cmd, -LIMIT, LIMIT)
            dxi = W @ e - GAIN * WIDTH / (ETA * gamma) * np.linalg.pinv(G) @ (u - u_cmd)
            return np.concatenate([A @ x + B @ u, dxi])
        return rhs

    opts = dict(method="LSODA", rtol=1e-10, atol=1e-12, max_step=1e-3)
    before, after = t[t <= T_SWITCH], t[t >= T_SWITCH]
    one = solve_ivp(f(0), (0.0, T_SWITCH), np.zeros(3), t_eval=before, **opts)
    x1 = one.y[:2, -1]
    xi1 = -(laws[1][2] @ (x1 - xd)) / g1  # law 1 starts on its surface: s_1 = 0
    two = solve_ivp(f(1), (T_SWITCH, t_final), np.concatenate([x1, xi1]), t_eval=after,
                    **opts)
    assert one.success and two.success
    ref_x = np.concatenate([one.y[:2].T, two.y[:2, 1:].T])
    W0, W1 = laws[0][2], laws[1][2]
    # samples are right limits: at the switch, law 1's s (0 there)
    ref_s = np.concatenate([(W0 @ (one.y[:2] - xd[:, None]) + g0 * one.y[2:])[:, :-1],
                            W1 @ (two.y[:2] - xd[:, None]) + g1 * two.y[2:]], axis=1)[0]
    assert abs(ref_s[before.size - 1]) < 1e-14
    # the limit is active before and after the switch: the back-calculation matters
    u_cmd = np.array([loop.rows(int(sol.segments[k]), modes[k])["u_cmd"] @ sol.z[0, k]
                      for k in range(t.size)])[:, 0]
    assert np.any(np.abs(u_cmd[t < T_SWITCH]) > LIMIT)
    assert np.any(np.abs(u_cmd[(t > T_SWITCH) & (t < T_SWITCH + 0.5)]) > LIMIT)
    np.testing.assert_allclose(x, ref_x, atol=2e-6)
    np.testing.assert_allclose(s, ref_s, atol=2e-6 * np.abs(ref_s).max())


@pytest.mark.parametrize("rule", ["conditional", "back_calculation"])
def test_antiwindup_without_a_reaching_law(rule):
    """No switching term (build's Python API; a scenario asks for one): the command is
    u_eq, which does not read s, and xi only enters the recorded s. Conditional stops xi
    while the input is clipped; back-calculation has no slope of the command in s to
    track the delivered input with, so xi' = W e as without anti-windup."""
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    plant = matrix_plant(A, B)
    gamma = 2.0
    law = design_laws(plant, Design(Q=np.diag([100.0, 1.0]), R=np.eye(1), gamma=gamma),
                      ["squaring"])["squaring"]
    ctrl = ControllerSpec("c", "squaring", antiwindup=AntiWindup(rule, 1.5))
    loop = build(plant, law, ctrl, (Signal("constant", offset=1.0), Signal("zero")),
                 np.zeros(2), (Actuator(lower=-LIMIT, upper=LIMIT),), gamma=gamma)
    dt, t_final = 0.005, 4.0
    sol = simulate(loop.system, loop.z0, t_final, dt)
    t = np.arange(sol.z.shape[1]) * dt
    modes = sol.modes if sol.modes is not None else [None] * t.size
    s = np.array([loop.rows(int(sol.segments[k]), modes[k])["s"] @ sol.z[0, k]
                  for k in range(t.size)])[:, 0]
    Kx, Fd, W = (np.asarray(m) for m in (law.Kx, law.Fd, law.W))
    xd = np.array([1.0, 0.0])

    def rhs(_t, z):
        x = z[:2]
        u_cmd = -Kx @ x + Fd @ xd
        u = np.clip(u_cmd, -LIMIT, LIMIT)
        frozen = rule == "conditional" and np.any(u != u_cmd)
        return np.concatenate([A @ x + B @ u, np.zeros(1) if frozen else W @ (x - xd)])

    ref = solve_ivp(rhs, (0.0, t_final), np.zeros(3), t_eval=t, method="LSODA",
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    assert ref.success
    clipped = np.abs(-(sol.z[0, :, :2] @ Kx.T) + Fd @ xd)[:, 0] > LIMIT
    assert clipped[:100].all()  # the first half second on the limit
    ref_s = (W @ (ref.y[:2] - xd[:, None]) + gamma * ref.y[2:])[0]
    np.testing.assert_allclose(sol.z[0, :, :2], ref.y[:2].T, atol=2e-6)
    np.testing.assert_allclose(s, ref_s, atol=2e-6 * np.abs(ref_s).max())


@pytest.mark.parametrize("rule", ["conditional", "back_calculation"])
def test_antiwindup_of_a_servo_at_its_rate_limit(rule):
    """No position limit: a servo (lag 0.1 s, 1/s) that ramps at its rate limit falls
    short by delta - u_cmd, and the rule acts on that; against an independent
    integration of x, delta and xi."""
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    plant = matrix_plant(A, B)
    gamma, tau, rate = 2.0, 0.1, 1.0
    law = design_laws(plant, Design(Q=np.diag([100.0, 1.0]), R=np.eye(1), gamma=gamma),
                      ["squaring"])["squaring"]
    ctrl = ControllerSpec("c", "squaring", reaching=Reaching("sat", ETA, WIDTH),
                          antiwindup=AntiWindup(rule, GAIN))
    loop = build(plant, law, ctrl, (Signal("constant", offset=1.0), Signal("zero")),
                 np.zeros(2), (Actuator(time_constant=tau, rate_limit=rate),), gamma=gamma)
    dt, t_final = 0.005, 4.0
    sol = simulate(loop.system, loop.z0, t_final, dt)
    t = np.arange(sol.z.shape[1]) * dt
    modes = sol.modes if sol.modes is not None else [None] * t.size
    rows = [loop.rows(int(sol.segments[k]), modes[k]) for k in range(t.size)]
    s = np.array([r["s"] @ z for r, z in zip(rows, sol.z[0], strict=True)])[:, 0]
    delta = np.array([r["u_applied"] @ z for r, z in zip(rows, sol.z[0], strict=True)])[:, 0]
    Kx, Fd, W, G = (np.asarray(m) for m in (law.Kx, law.Fd, law.W, law.G))
    xd = np.array([1.0, 0.0])

    def rhs(_t, z):
        x, d, xi = z[:2], z[2:3], z[3:]
        e = x - xd
        v = -Kx @ x + Fd @ xd - ETA * G @ np.clip((W @ e + gamma * xi) / WIDTH, -1.0, 1.0)
        ramping = np.abs(v - d) / tau > rate
        dd = np.clip((v - d) / tau, -rate, rate)
        short = np.where(ramping, d - v, 0.0)
        if rule == "conditional":
            dxi = np.zeros(1) if ramping.any() else W @ e
        else:
            dxi = W @ e - GAIN * WIDTH / (ETA * gamma) * np.linalg.pinv(G) @ short
        return np.concatenate([A @ x + B @ d, dd, dxi])

    ref = solve_ivp(rhs, (0.0, t_final), np.zeros(4), t_eval=t, method="LSODA",
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    assert ref.success
    ramps = np.abs(np.diff(ref.y[2])) / dt > 0.999 * rate
    assert ramps[:100].all()  # the first half second at the rate limit
    ref_s = (W @ (ref.y[:2] - xd[:, None]) + gamma * ref.y[3:])[0]
    np.testing.assert_allclose(delta, ref.y[2], atol=2e-6)
    np.testing.assert_allclose(sol.z[0, :, :2], ref.y[:2].T, atol=2e-6)
    np.testing.assert_allclose(s, ref_s, atol=2e-6 * np.abs(ref_s).max())


# --- the actuation chain the delay margin reads -----------------------------------------

def _signature(blocks):
    return [(type(b).__name__, b.reads, b.writes, b.n_states, getattr(b, "foh", None))
            for b in blocks]


@pytest.mark.parametrize("controller", [
    ControllerSpec("c", "squaring", filter_cutoff_hz=5.0),
    ControllerSpec("c", "squaring", sample_time=0.02),
    ControllerSpec("c", "squaring", sample_time=0.02, filter_cutoff_hz=5.0),
], ids=["filter", "digital", "digital-filter"])
def test_actuation_is_the_chain_that_build_wires(controller):
    # actuation()'s promise: the blocks of build()'s loop from u_law to u_applied, wired
    # the same way -- a digital command's delay held zero-order, a filtered one first-order.
    rng = np.random.default_rng(21)
    plant = matrix_plant(rng.standard_normal((3, 3)), rng.standard_normal((3, 2)))
    acts = (Actuator(delay=0.02, time_constant=0.05),
            Actuator(effectiveness=0.5, lower=-1.0, upper=1.0))
    loop = build(plant, _law(3, 2, rng), controller, (Signal("zero"),) * 3, np.zeros(3),
                 acts)
    blocks = loop.assembly.blocks
    start = next(k for k, b in enumerate(blocks) if "u_cmd" in b.writes)
    part = actuation(controller, acts, 2)
    assert _signature(part.blocks[2:]) == _signature(blocks[start:])
    delay = next(b for b in part.blocks if type(b).__name__ == "Delay")
    assert delay.foh == (controller.sample_time is None or
                         controller.filter_cutoff_hz is not None)


def test_the_chain_of_a_filter_and_a_lag_is_their_transfer_functions():
    # u_j(s) = E_j wc / (s + wc) * (1 / tau_j) / (s + 1 / tau_j) w_j(s), wc = 2 pi 5 Hz.
    ctrl = ControllerSpec("c", "squaring", filter_cutoff_hz=5.0)
    chain = Chain.of(actuation(ctrl, (Actuator(time_constant=0.05),
                                      Actuator(effectiveness=0.5)), 2))
    s = 1j * np.array([0.3, 7.0, 31.4, 200.0])
    wc = 2 * math.pi * 5.0
    filt = wc / (s + wc)
    expected = np.column_stack([filt * (1 / 0.05) / (s + 1 / 0.05), 0.5 * filt])
    np.testing.assert_allclose(chain.response(s), expected, rtol=1e-13)


# --- the loop state's layout ------------------------------------------------------------

def test_an_assembly_lays_out_its_states_in_the_given_order():
    exo = Exosystem((Signal("sine", amplitude=1.0, frequency=1.0),), ())  # 3 states
    a, b = FreeInput("a", 2), FreeInput("b", 4)
    asm = Assembly([exo, a, b], state_order=[b, exo, a])
    assert (b.offset, exo.offset, a.offset, asm.size) == (0, 4, 7, 9)
    assert asm.one == 4  # the exosystem's constant state
    rows = asm.signals(0, None)["a"]
    np.testing.assert_array_equal(rows, np.eye(9)[7:9])
    z = asm.initial()
    np.testing.assert_array_equal(z, [0, 0, 0, 0, 1, 0, 1, 0, 0])  # 1, sin 0, cos 0


def test_the_loop_state_is_laid_out_plant_integral_exosystem_held_filter_servo_stuck():
    # build()'s layout of z (what Solution.z and ClosedLoop.z0 hold): the first-round
    # order -- plant, error integral, exosystem, held inputs, held switching term,
    # filter, servo, stuck position -- and then the later elements (the sensor's and
    # the actuator's delays) in signal order; each block's states contiguous.
    rng = np.random.default_rng(22)
    plant = matrix_plant(rng.standard_normal((3, 3)), rng.standard_normal((3, 2)))
    ctrl = ControllerSpec("c", "squaring", reaching=Reaching("tanh", 0.5, 0.3),
                          filter_cutoff_hz=5.0)
    acts = (Actuator(delay=0.02, time_constant=0.1, stuck_onset=0.5), Actuator())
    noise = Channel("w", *rng.standard_normal((3, 3)))
    refs = (Signal("sine", amplitude=1.0, frequency=2.0), Signal("zero"), Signal("zero"))
    x0 = np.array([0.1, -0.2, 0.3])
    loop = build(plant, _law(3, 2, rng), ctrl, refs, x0, acts, (noise,),
                 sensor_delays=(0.0, 0.01, 0.0))
    laid = sorted((b for b in loop.assembly.blocks if b.n_states), key=lambda b: b.offset)
    assert [(type(b).__name__, b.reads[:1]) for b in laid] == [
        ("PlantBlock", ()), ("SlidingVariable", ("y_ctrl",)), ("Exosystem", ()),
        ("ExogenousInputs", ()), ("HeldSwitching", ("s",)), ("OutputFilter", ("u_law",)),
        ("RateLag", ("u_delayed",)), ("Stuck", ("delta",)), ("Delay", ("y_meas",)),
        ("Delay", ("u_cmd",))]
    ends = np.cumsum([0] + [b.n_states for b in laid])
    assert [b.offset for b in laid] == ends[:-1].tolist() and ends[-1] == loop.size
    np.testing.assert_array_equal(loop.z0[:3], x0)
    sv = laid[1]
    assert loop.z0[3:3 + sv.n_states].tolist() == [0.0, 0.0]  # the integral starts at 0
    assert loop.z0[laid[2].offset] == 1.0 == loop.z0[loop.assembly.one]


# --- events -------------------------------------------------------------------------------

class _Ticks(Block):
    """A block with a state that each of its events sets to 5."""

    n_states = 1

    def events(self) -> tuple[float, ...]:
        return (0.0, 0.3)

    def reset(self, ctx, time, R):
        R[self.offset] = 5.0 * ctx.constant(1.0)


def test_an_event_at_the_start_is_no_event():
    # The assembly schedules only events after t = 0: an event "at 0" is the initial state.
    ticks = _Ticks()
    asm = Assembly([Exosystem((), ()), ticks])
    assert asm.event_times == (0.3,) and asm.segment_starts == (0.0, 0.3)
    system = asm.system(watch=np.arange(0))
    sol = simulate(system, asm.initial(), 0.5, 0.1)
    np.testing.assert_array_equal(sol.z[0, :, ticks.offset], [0, 0, 0, 5, 5, 5])
