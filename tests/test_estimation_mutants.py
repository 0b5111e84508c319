"""The estimator and detector designs called directly (smcsq.control.estimation,
smcsq.control.detection) against independent computations: the discretisation by
quadrature, the Kalman gains of python-control's lqe and dlqe, pole placement, the
unobservable modes of a plant built for it, the CUSUM threshold and the likelihood
ratios of scipy's normal densities (the mutation survivors of
mutation/results/estimation.json)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm
from scipy.stats import multivariate_normal

from smcsq.base.errors import InputError
from smcsq.control import detection, estimation
from smcsq.control.estimation import NoiseModel

A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 1.0], [0.0, 0.0, -4.0]])
B = np.array([[0.0, 0.0], [1.0, 0.5], [0.0, 1.0]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
G = np.array([[0.0], [1.0], [0.5]])
QW = np.array([[0.7]])
RV = np.diag([0.01, 0.04])
T = 0.05


def _model(rd=True, readout=None, sources=()):
    return NoiseModel(A=A, B=B, G=G, Qw=QW, C=C, Rv=RV, Rd=RV / T if rd else None,
                      readout=np.eye(3)[:2] if readout is None else readout, n=3,
                      sources=sources)


def test_the_discretisation_is_the_integrals():
    Qc = G @ QW @ G.T
    Ad, Bd, Qd = estimation.discretise(A, B, Qc, T)
    np.testing.assert_allclose(Ad, expm(A * T), rtol=1e-13, atol=1e-15)
    Bq, _ = quad_vec(lambda s: expm(A * s) @ B, 0.0, T, epsabs=1e-14, epsrel=1e-12)
    np.testing.assert_allclose(Bd, Bq, rtol=1e-10, atol=1e-14)
    Qq, _ = quad_vec(lambda s: expm(A * s) @ Qc @ expm(A.T * s), 0.0, T, epsabs=1e-15,
                     epsrel=1e-12)
    np.testing.assert_allclose(Qd, Qq, rtol=1e-9, atol=1e-15)
    assert np.array_equal(Qd, Qd.T)


def test_the_continuous_kalman_filter_is_lqe():
    design = estimation.kalman(_model(rd=False, sources=("gust",)))
    L, P, E = control.lqe(A, G, C, QW, RV)
    np.testing.assert_allclose(design.L, L, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(design.P, P, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(design.poles), np.sort_complex(E), rtol=1e-9)
    assert design.kind == "kalman" and design.sample_time is None and design.Ad is None
    assert design.sources == ("gust",) and design.size == 3
    facts = design.facts()
    assert facts["time"] == "continuous" and "sample_time" not in facts
    assert facts["noise_sources"] == ["gust"]
    np.testing.assert_allclose(facts["error_covariance_diagonal"], np.diag(P)[:2], rtol=1e-9)


def test_the_digital_kalman_filter_is_dlqe_on_the_exact_discretisation():
    model = _model()
    design = estimation.kalman(model, T)
    Ad, Bd, Qd = estimation.discretise(A, B, G @ QW @ G.T, T)
    L, P, E = control.dlqe(Ad, np.eye(3), C, Qd, RV / T)
    # dlqe's L is the predictor's, Ad P C^T S^-1
    np.testing.assert_allclose(design.L, L, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(design.P, P, rtol=1e-9, atol=1e-14)
    S = C @ P @ C.T + RV / T
    np.testing.assert_allclose(design.L, Ad @ P @ C.T @ np.linalg.inv(S), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(design.poles),
                               np.sort_complex(np.linalg.eigvals(Ad - L @ C)), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(design.poles), np.sort_complex(E), rtol=1e-8)
    assert np.abs(design.poles).max() < 1
    np.testing.assert_array_equal(design.Ad, Ad)
    np.testing.assert_array_equal(design.Bd, Bd)
    facts = design.facts()
    assert facts["time"] == "discrete" and facts["sample_time"] == T
    assert facts["states"] == 3 and facts["type"] == "kalman" and "noise_sources" not in facts
    assert np.allclose(facts["gain"], design.L)
    poles = facts["poles"]
    assert poles == sorted(poles)  # by real part, then imaginary part
    assert len(poles) == 3 and all(len(p) == 2 for p in poles)


def test_a_kalman_filter_without_a_steady_state_is_bad_input():
    # an unstable mode neither the noise reaches nor the sensors see
    model = NoiseModel(A=np.diag([1.0, -1.0]), B=np.eye(2), G=np.array([[0.0], [1.0]]),
                       Qw=np.eye(1), C=np.array([[0.0, 1.0]]), Rv=np.eye(1), Rd=None,
                       readout=np.eye(2), n=2)
    with pytest.raises(InputError) as exc:
        estimation.kalman(model, path=("controllers", 0, "estimator"))
    (problem,) = exc.value.problems
    assert problem.path == ("controllers", 0, "estimator")
    assert problem.message.startswith("the Kalman filter has no stabilising steady state (")
    assert problem.message.endswith("); the noise must reach every unstable mode and the "
                                    "sensors must see it")


def test_the_luenberger_observer_places_its_poles():
    poles = (-5.0, -6.0 + 2.0j, -6.0 - 2.0j)
    design = estimation.luenberger(A, B, C, poles)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - design.L @ C)),
                               np.sort_complex(poles), rtol=1e-9)
    assert design.kind == "luenberger" and design.Ad is None and design.sample_time is None
    assert design.Bd is None
    np.testing.assert_array_equal(design.readout, np.eye(3))
    digital = estimation.luenberger(A, B, C, poles, T)
    Ad = expm(A * T)
    np.testing.assert_allclose(digital.Ad, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ad - digital.L @ C)),
                               np.sort_complex(np.exp(np.array(poles) * T)), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(digital.poles),
                               np.sort_complex(np.exp(np.array(poles) * T)), rtol=1e-9)
    assert digital.sample_time == T
    np.testing.assert_allclose(digital.Bd, estimation.discretise(A, B, np.zeros((3, 3)), T)[1],
                               rtol=1e-12, atol=1e-15)


def test_a_luenberger_observer_needs_one_pole_per_state():
    with pytest.raises(InputError) as exc:
        estimation.luenberger(A, B, C, (-1.0, -2.0), path=("x",))
    (problem,) = exc.value.problems
    assert problem.message == ("a Luenberger observer of this plant needs 3 poles (one per "
                               "state), got 2")
    assert problem.path == ("x",)


def test_poles_the_sensors_cannot_reach_are_refused():
    # the third state is not seen: its eigenvalue (-4) cannot be moved
    C1 = np.array([[1.0, 0.0, 0.0]])
    A1 = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 0.0], [0.0, 0.0, -4.0]])
    with pytest.raises(InputError) as exc:
        estimation.luenberger(A1, B, C1, (-5.0, -6.0, -7.0))
    assert exc.value.problems[0].path == ("estimator", "poles")
    assert estimation.unobservable_modes(A1, C1) == [pytest.approx(-4.0)]


def test_unobservable_modes():
    assert estimation.unobservable_modes(A, C) == []
    # two identical decoupled modes and one sensor of their sum: one is unobservable
    A2 = np.diag([-1.0, -1.0, -3.0])
    C2 = np.array([[1.0, 1.0, 1.0]])
    modes = estimation.unobservable_modes(A2, C2)
    assert modes == [pytest.approx(-1.0), pytest.approx(-1.0)]
    # the test does not depend on the scale of the sensors' rows
    assert estimation.unobservable_modes(A2, 1e-8 * C2) == modes
    assert estimation.unobservable_modes(1e3 * A, C) == []
    assert estimation.unobservable_modes(np.diag([2.0, -1.0]), np.array([[0.0, 1.0]])) == [
        pytest.approx(2.0)]


# --- the detector ---------------------------------------------------------------------------

@pytest.mark.parametrize("rate, T_, k", [(1.0, 0.01, 2), (0.1, 0.05, 1), (36.0, 0.2, 4)])
def test_the_threshold_is_log_k_over_rate_times_T(rate, T_, k):
    assert detection.threshold(rate, T_, k) == pytest.approx(math.log(k / (rate / 3600 * T_)),
                                                             rel=1e-15)


def test_the_detector_bank_is_a_dlqe_per_hypothesis():
    model = _model()
    d = detection.design_detector(model, (0, 1), T, 2.0)
    Ad, _, Qd = estimation.discretise(A, B, G @ QW @ G.T, T)
    L, P, _ = control.dlqe(Ad, np.eye(3), C, Qd, RV / T)
    S = C @ P @ C.T + RV / T
    assert len(d.B) == len(d.gains) == len(d.S_inv) == len(d.log_det) == 3
    np.testing.assert_array_equal(d.B[0], B)
    for i, j in enumerate((0, 1), start=1):
        expected = B.copy()
        expected[:, j] = 0.0
        np.testing.assert_array_equal(d.B[i], expected)
    for i in range(3):  # the noise does not depend on B: the same filter gain
        # P C^T S^-1, the update of the prior (dlqe's predictor gain without its Ad)
        np.testing.assert_allclose(d.gains[i], np.linalg.solve(Ad, L), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(d.gains[i], P @ C.T @ np.linalg.inv(S), rtol=1e-9)
        np.testing.assert_allclose(d.S_inv[i], np.linalg.inv(S), rtol=1e-9)
        assert np.array_equal(d.S_inv[i], d.S_inv[i].T)
        assert d.log_det[i] == pytest.approx(math.log(np.linalg.det(S)), rel=1e-12)
    assert d.threshold == pytest.approx(math.log(2 / (2.0 / 3600 * T)))
    assert (d.candidates, d.sample_time, d.false_alarm_rate, d.n, d.size) == ((0, 1), T, 2.0,
                                                                            3, 3)
    np.testing.assert_array_equal(d.A, A)
    np.testing.assert_array_equal(d.C, C)
    assert d.facts(("elevator", "throttle")) == {
        "type": "kalman_bank_cusum", "sample_time": T, "false_alarm_rate_per_hour": 2.0,
        "threshold": d.threshold, "candidates": ["elevator", "throttle"]}


def test_a_detector_without_a_steady_state_is_bad_input():
    model = NoiseModel(A=np.diag([1.0, -1.0]), B=np.eye(2), G=np.array([[0.0], [1.0]]),
                       Qw=np.eye(1), C=np.array([[0.0, 1.0]]), Rv=np.eye(1),
                       Rd=np.eye(1) / T, readout=np.eye(2), n=2)
    with pytest.raises(InputError) as exc:
        detection.design_detector(model, (0,), T, 1.0, path=("detector",))
    (problem,) = exc.value.problems
    assert problem.path == ("detector",)
    assert problem.message.startswith("the detector's Kalman filter has no stabilising "
                                      "steady state (")


def test_the_likelihood_ratios_are_those_of_the_normal_densities():
    d = detection.design_detector(_model(), (0, 1), T, 2.0)
    S = np.linalg.inv(d.S_inv[0])
    rng = np.random.default_rng(3)
    nus = [rng.normal(size=2) for _ in range(3)]
    z = detection.log_likelihood_ratios(d, nus)
    base = multivariate_normal(np.zeros(2), S).logpdf(nus[0])
    # the log-densities up to their common constant (2 pi) cancel in the ratio
    expected = [multivariate_normal(np.zeros(2), np.linalg.inv(d.S_inv[i])).logpdf(nus[i])
                - base for i in (1, 2)]
    np.testing.assert_allclose(z, expected, rtol=1e-10, atol=1e-12)
    # a batch of b innovations: (k, b)
    batch = [np.column_stack([nu, 2 * nu, -nu]) for nu in nus]
    zb = detection.log_likelihood_ratios(d, batch)
    assert zb.shape == (2, 3)
    np.testing.assert_allclose(zb[:, 0], z, rtol=1e-12)
    for col, scale in ((1, 2.0), (2, -1.0)):
        np.testing.assert_allclose(zb[:, col], detection.log_likelihood_ratios(
            d, [scale * nu for nu in nus]), rtol=1e-12)


def test_poles_placed_inaccurately_are_refused():
    # two nearly equal modes seen only through their sum: the placement is ill conditioned
    A1 = np.diag([-1.0, -1.0 - 1e-7])
    with pytest.raises(InputError) as exc:
        estimation.luenberger(A1, np.eye(2), np.array([[1.0, 1.0]]), (-5.0, -6.0))
    (problem,) = exc.value.problems
    assert problem.message.startswith("the poles cannot be placed accurately from these sensors "
                                      "(got [")
    assert problem.message.endswith("); choose poles nearer the plant's or measure more states")


def test_the_likelihood_ratio_counts_each_hypothesis_own_covariance():
    # z_j = log N(nu_j; 0, S_j) - log N(nu_0; 0, S_0) with S_j != S_0 (a design whose
    # hypotheses have different innovation covariances)
    import dataclasses

    d = detection.design_detector(_model(), (0,), T, 2.0)
    S0 = np.linalg.inv(d.S_inv[0])
    S1 = 3.0 * S0 + np.diag([0.5, 0.1])
    d = dataclasses.replace(d, S_inv=(d.S_inv[0], np.linalg.inv(S1)),
                            log_det=(d.log_det[0], float(np.linalg.slogdet(S1)[1])))
    rng = np.random.default_rng(8)
    nu0, nu1 = rng.normal(size=2), rng.normal(size=2)
    z = detection.log_likelihood_ratios(d, [nu0, nu1])
    expected = (multivariate_normal(np.zeros(2), S1).logpdf(nu1)
                - multivariate_normal(np.zeros(2), S0).logpdf(nu0))
    assert z.shape == (1,) and z[0] == pytest.approx(expected, rel=1e-10)
