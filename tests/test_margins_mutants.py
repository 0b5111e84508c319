"""The delay margin's survivors of mutation testing (mutation/results/margins.json) killed:
the notes and fields of each outcome, the stability thresholds at their exact ends, the
state limit, the frequency grid's ends (and a crossover above the old upper end: a real
bug), the eigenvalue a crossing is read from, the default actuation chain, the closed
loop of several sections per input and Chain.of's refusals -- each against a closed form
or python-control (tests/margin_oracle.py)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from smcsq.base.spec import Actuator, ControllerSpec
from smcsq.simulation import margins
from smcsq.simulation.blocks.control import OutputFilter
from smcsq.simulation.blocks.core import Assembly, Block
from smcsq.simulation.blocks.sources import Exosystem, FreeInput
from smcsq.simulation.margins import (
    Chain,
    actuation_chain,
    crossings,
    delay_margin,
    loop_delay_margin,
)

from .margin_oracle import siso_delay_margin

NEVER = "the eigenvalues of L(jw) never reach magnitude 1"
UNSTABLE = "the loop is unstable without delay"
MARGINAL = "marginally stable without delay (modes on the imaginary axis stay there)"


def _integrator(k):
    """L(s) = k / s: crossover k rad/s, phase margin pi/2, delay margin pi / (2 k)."""
    return np.array([[0.0]]), np.array([[1.0]]), np.array([[k]])


def test_a_loop_that_never_crosses_has_an_infinite_margin_and_says_why():
    # L = 0.5 / (s + 1): |L| <= 0.5.
    got = delay_margin([[-1.0]], [[1.0]], [[0.5]])
    assert got.delay == math.inf
    assert math.isnan(got.frequency)
    assert got.note == NEVER


def test_an_unstable_loop_has_margin_zero_and_says_why():
    got = delay_margin([[1.0]], [[1.0]], [[0.5]])  # closed-loop pole +0.5
    assert got.delay == 0.0
    assert math.isnan(got.frequency)
    assert got.note == UNSTABLE


def test_a_stable_loop_that_crosses_has_no_note():
    got = delay_margin(*_integrator(2.0))
    assert got.delay == pytest.approx(math.pi / 4, rel=1e-12)
    assert got.frequency == pytest.approx(2.0, rel=1e-12)
    assert got.note == ""


def test_a_marginally_stable_loop_that_crosses_keeps_its_note():
    # An unactuated free mode (closed-loop pole 0) beside L = 2 / s.
    A = np.zeros((2, 2))
    B = np.array([[1.0], [0.0]])
    got = delay_margin(A, B, [[2.0, 0.0]])
    assert got.delay == pytest.approx(math.pi / 4, rel=1e-12)
    assert got.frequency == pytest.approx(2.0, rel=1e-12)
    assert got.note == MARGINAL


@pytest.mark.parametrize("poles, note", [
    # exactly at the ends: 1e-9 is not unstable, -1e-9 is not marginal (scale 1)
    ((1e-9,), MARGINAL),
    ((-1e-9,), NEVER),
    # scale = max(1, |eig|): 1.5e-9 with |eig| <= 1 is unstable ...
    ((1.5e-9, -0.5), UNSTABLE),
    # ... and the thresholds grow with |eig| = 10
    ((5e-9, -10.0), MARGINAL),
    ((-5e-9, -10.0), MARGINAL),
    ((-2e-8, -10.0), NEVER),
])
def test_the_stability_thresholds_are_relative_to_the_largest_pole(poles, note):
    n = len(poles)
    got = delay_margin(np.diag(poles), np.eye(n), np.zeros((n, n)))  # L = 0
    assert got.note == note
    assert got.delay == (0.0 if note == UNSTABLE else math.inf)


def test_the_state_limit(monkeypatch):
    monkeypatch.setattr(margins, "_MAX_STATES", 2)
    A, B, K = -np.eye(2), np.eye(2), 2.0 * np.eye(2)  # L = 2 / (s + 1) per input
    at_limit = delay_margin(A, B, K)
    # crossover sqrt(3), phase -60 degrees: tau = (2 pi / 3) / sqrt(3)
    assert at_limit.delay == pytest.approx(2 * math.pi / 3 / math.sqrt(3), rel=1e-10)
    above = delay_margin(-np.eye(3), np.eye(3), 2.0 * np.eye(3))
    assert math.isnan(above.delay) and math.isnan(above.frequency)
    assert above.note == "not computed for more than 2 states"


def test_a_non_finite_value_brackets_nothing():
    assert crossings(np.array([1.0, -1.0, np.nan, 1.0])).tolist() == [0]
    assert crossings(np.array([1.0, np.inf, -1.0, 1.0])).tolist() == [2]


@pytest.mark.parametrize("k", [1.05e-5, 1.5e-5])
def test_a_crossover_just_above_the_grid_start_is_found(k):
    # A = 0, |Kx B| = k: the grid starts at 1e-5 (1 + k) rad/s, just below k.
    got = delay_margin(*_integrator(k))
    assert got.frequency == pytest.approx(k, rel=1e-9)
    assert got.delay == pytest.approx(math.pi / (2 * k), rel=1e-9)


def test_the_grid_start_uses_spectral_norms():
    # Input 0: L = 16 / (s + 0.1), crossover ~16 rad/s; inputs 1-3: 5e5 / (s + 1e6),
    # never crossing. The grid starts at 1e-5 (1 + |A|_2 + |E Kx B|_2) = 15.00001 rad/s;
    # with Frobenius norms it would start above the crossover.
    a = 1e6
    A = np.diag([-0.1, -a, -a, -a])
    K = np.diag([16.0, a / 2, a / 2, a / 2])
    got = delay_margin(A, np.eye(4), K)
    tau = siso_delay_margin([[-0.1]], [[1.0]], [[16.0]])
    assert got.frequency == pytest.approx(math.sqrt(16.0**2 - 0.01), rel=1e-9)
    assert got.delay == pytest.approx(tau, rel=1e-9)


@pytest.mark.parametrize("A, B, K", [
    # L = 100 / s: crossover 100 rad/s, above 10 (1 + |A| + 2)
    (*_integrator(100.0),),
    # a lightly damped mode at 1000 rad/s with a peak of |L| = 5 and Kx B = 0
    ([[0.0, 1.0], [-1e6, -20.0]], [[0.0], [1.0]], [[1e5, 0.0]]),
    # a double integrator under a PD law with little damping: Kx B = 0.01 but
    # L = (0.01 s + 1e4) / s^2 crosses at 100 rad/s with a margin of 1e-6 s
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1e4, 0.01]]),
])
def test_high_crossovers_are_found(A, B, K):
    got = delay_margin(A, B, K)
    assert got.delay == pytest.approx(siso_delay_margin(A, B, K), rel=1e-7)


def test_the_crossing_eigenvalue_is_the_one_of_magnitude_one():
    # Two decoupled inputs: L1 = 1 / (s (s + 0.1)) crosses near 1 rad/s with ~6 degrees
    # of phase margin; L2 = 2.5 / (s + 0.5) has |L2| ~ 2.2 there and crosses at 2.45.
    A = np.array([[0.0, 1.0, 0.0], [0.0, -0.1, 0.0], [0.0, 0.0, -0.5]])
    B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    K = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.5]])
    tau1 = siso_delay_margin(A[:2, :2], B[:2, :1], K[:1, :2])
    tau2 = siso_delay_margin(A[2:, 2:], B[2:, 1:], K[1:, 2:])
    assert tau1 < tau2
    assert delay_margin(A, B, K).delay == pytest.approx(tau1, rel=1e-9)


def test_the_default_chain_is_ideal():
    chain = actuation_chain(2)
    assert chain.sections == ((), ())
    assert chain.gain.tolist() == [1.0, 1.0]


def test_the_loop_margin_defaults_to_time_zero():
    # effectiveness 0.5 from t = 0.5 s: at t = 0 the loop is L = 2 / s (tau pi / 4)
    A, B, K = _integrator(2.0)
    acts = (Actuator(effectiveness=0.5, effectiveness_onset=0.5),)
    got = loop_delay_margin(A, B, K, ControllerSpec("c", "squaring"), acts)
    assert got.delay == pytest.approx(math.pi / 4, rel=1e-12)
    later = loop_delay_margin(A, B, K, ControllerSpec("c", "squaring"), acts, t=1.0)
    assert later.delay == pytest.approx(math.pi / 2, rel=1e-12)


def test_the_closed_loop_of_several_sections_per_input():
    # Input 0 through two sections, input 1 through one, against python-control.
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[0.0, 1.0], [1.0, 0.5]])
    K = np.array([[1.5, 0.4], [0.3, 2.0]])
    chain = Chain((((-4.0, 4.0), (-7.0, 3.0)), ((-5.0, 5.0),)), np.array([0.8, 1.2]))
    per_input = [control.ss(0.8 * control.tf([4.0], [1.0, 4.0]) * control.tf([3.0], [1.0, 7.0])),
                 control.ss(1.2 * control.tf([5.0], [1.0, 5.0]))]
    L = control.series(control.append(*per_input), control.ss(A, B, K, np.zeros((2, 2))))
    want = np.sort_complex(control.feedback(L, np.eye(2)).poles())
    got = np.sort_complex(np.linalg.eigvals(chain.closed_loop(A, B, K)))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


class _Mix(Block):
    """A stateless block ``out = mix @ inp``: a chain that couples its inputs."""

    def __init__(self, mix, inp: str, out: str):
        self.mix = np.asarray(mix, dtype=float)
        self.reads, self.writes = (inp,), (out,)

    def outputs(self, ctx):
        return {self.writes[0]: self.mix @ ctx.signal(self.reads[0])}


_COUPLED = [[1.0, 1.0], [0.0, 1.0]]  # input 0 also reads input 1, input 1 only itself


def test_a_chain_whose_section_reads_two_inputs_is_refused():
    blocks = [Exosystem((), ()), FreeInput("u_law", 2), _Mix(_COUPLED, "u_law", "u_mix"),
              OutputFilter(2, 5.0, inp="u_mix", out="u_applied")]
    with pytest.raises(ValueError, match="couples its inputs"):
        Chain.of(Assembly(blocks))


def test_a_chain_that_mixes_after_its_sections_is_refused():
    blocks = [Exosystem((), ()), FreeInput("u_law", 2),
              OutputFilter(2, 5.0, inp="u_law", out="u_f"), _Mix(_COUPLED, "u_f", "u_applied")]
    with pytest.raises(ValueError, match="input 0 reaches the plant other than through its"):
        Chain.of(Assembly(blocks))
