"""Failure detection and isolation from the controller's own signals (issue 26, part 2).

The detector is a bank of Kalman filters and a CUSUM test on their likelihoods:

* hypothesis ``H_0``: every input acts; ``H_j``: input ``j`` is lost (the design
  plant's ``B`` with column ``j`` zeroed), one per candidate input;
* one continuous-discrete Kalman filter per hypothesis, on the estimator's model (the
  design plant, augmented with the gust forming filters where gusts are on): between
  samples it predicts exactly, ``x_j' = A x_j + B_j u_cmd`` (the command as it is, no
  hold assumed); every ``T`` seconds it takes the measurement,
  ``nu_j = y - C x_j``, ``x_j <- x_j + K_j nu_j``, with the steady-state gain
  ``K_j = P_j C^T S_j^-1``, ``S_j = C P_j C^T + R_d`` and ``P_j`` the prior covariance
  of the discrete Riccati equation (python-control's ``dlqe`` on the model
  discretised at ``T``);
* each filter's innovations give the log-likelihood of the measurements under its
  hypothesis (the prediction-error decomposition), and the CUSUM statistic of
  ``H_j`` against ``H_0`` is ``g_j <- max(0, g_j + z_j)`` with the log-likelihood ratio
  ``z_j = log N(nu_j; 0, S_j) - log N(nu_0; 0, S_0)``;
* the alarm: the first sample with ``max_j g_j >= h``, isolating the ``j`` of the
  largest statistic; the controller then switches to the law designed for that input
  lost (``reconfigure``'s ``auto`` rule, or its ``design``) and stays with it.

The threshold comes from the false-alarm rate asked for, not from the scenario: under
``H_0`` each ``exp(z_j)`` is a ratio of two predictive densities of the same sample
(mean 1 given the past). The Shiryaev-Roberts statistic ``R_n = (1 + R_{n-1})
exp(z_n)`` is at least ``exp(g_n)`` whenever ``g_n > 0`` and ``R_n - n`` is a
martingale, so the CUSUM alarms no sooner than ``R`` crosses ``exp(h)``, which takes
at least ``exp(h)`` samples on average (Lorden 1971, Pollak 1987): one CUSUM's false
alarms come at most once per ``exp(h)`` samples. With ``k`` candidates in parallel the
union of their rates asks ``k exp(-h) <= rate T``::

    h = ln(k / (rate T))        (rate in alarms per second, T the detector's period)

The bound holds where the model is the plant (the design plant simulated, the noise
as modelled); the Monte Carlo of configs/aircraft_elevator_failure_detected.yaml's
no-failure twin measures the rate the simulation actually shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.spec import Array, frozen_array
from .estimation import NoiseModel, discretise


@dataclass(frozen=True)
class DetectorDesign:
    """The filter bank and its threshold (module docstring). Index 0 of ``gains``,
    ``S_inv``, ``log_det`` and ``B`` is ``H_0``; ``candidates[i]`` is the input of
    hypothesis ``i + 1``."""

    A: Array
    B: tuple[Array, ...]
    C: Array
    gains: tuple[Array, ...]
    S_inv: tuple[Array, ...]
    log_det: tuple[float, ...]
    candidates: tuple[int, ...]
    threshold: float
    sample_time: float
    false_alarm_rate: float  # alarms per hour
    n: int  # the plant's states (the first of each filter's)

    @property
    def size(self) -> int:
        return int(self.A.shape[0])

    def facts(self, input_names: tuple[str, ...]) -> dict[str, object]:
        return {"type": "kalman_bank_cusum", "sample_time": self.sample_time,
                "false_alarm_rate_per_hour": self.false_alarm_rate,
                "threshold": self.threshold,
                "candidates": [input_names[j] for j in self.candidates]}


def threshold(false_alarm_rate: float, sample_time: float, candidates: int) -> float:
    """``h = ln(k / (rate T))`` with the rate in alarms per hour (module docstring)."""
    per_sample = false_alarm_rate / 3600.0 * sample_time
    return math.log(candidates / per_sample)


def design_detector(model: NoiseModel, candidates: tuple[int, ...], sample_time: float,
                    false_alarm_rate: float, path: tuple = ()) -> DetectorDesign:
    """The bank of filters of ``model`` (its noise as for the controller's Kalman
    filter, ``model.Rd`` at ``sample_time``) for the inputs ``candidates``."""
    from scipy.linalg import solve_discrete_are

    assert model.Rd is not None
    A, C, Rd = model.A, model.C, model.Rd
    Qc = model.G @ model.Qw @ model.G.T
    Bs, gains, S_inv, log_det = [], [], [], []
    for j in (None, *candidates):
        B = np.array(model.B)
        if j is not None:
            B[:, j] = 0.0
        Ad, _, Qd = discretise(A, B, Qc, sample_time)
        try:
            P = solve_discrete_are(Ad.T, C.T, Qd, Rd)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError.single(f"the detector's Kalman filter has no stabilising "
                                    f"steady state ({exc})", path) from None
        P = 0.5 * (P + P.T)
        S = C @ P @ C.T + Rd
        Si = np.linalg.inv(S)
        Bs.append(frozen_array(B))
        gains.append(frozen_array(P @ C.T @ Si))
        S_inv.append(frozen_array(0.5 * (Si + Si.T)))
        log_det.append(float(np.linalg.slogdet(S)[1]))
    return DetectorDesign(A=model.A, B=tuple(Bs), C=C, gains=tuple(gains),
                          S_inv=tuple(S_inv), log_det=tuple(log_det), candidates=candidates,
                          threshold=threshold(false_alarm_rate, sample_time, len(candidates)),
                          sample_time=sample_time, false_alarm_rate=false_alarm_rate,
                          n=model.n)


def log_likelihood_ratios(design: DetectorDesign, innovations: list[Array]) -> Array:
    """``z_j`` of each candidate from the filters' innovations (``innovations[0]``:
    ``H_0``'s), each (p,) or a batch (p, b) of them; (k,) or (k, b)."""
    def ll(i: int) -> Array:
        nu = innovations[i]
        return -0.5 * (np.einsum("i...,ij,j...->...", nu, design.S_inv[i], nu)
                       + design.log_det[i])

    base = ll(0)
    return np.array([ll(i) - base for i in range(1, len(innovations))])
