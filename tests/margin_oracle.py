"""An independent delay margin, for the tests: the loop broken at the plant input and
evaluated by python-control, the crossings located by scipy.

``L(s) = E Lag(s) F(s) Kx (sI - A)^-1 B`` with ``Lag_j(s) = 1 / (tau_j s + 1)`` (an
actuator's first-order lag of time constant ``tau_j`` seconds) and ``F(s) = wc / (s +
wc)``, ``wc = 2 pi f_c`` (an output filter of cutoff ``f_c`` hertz): the loop with a
uniform input delay ``tau`` is on the stability boundary at ``j w`` where
``exp(-j w tau) lambda_i(L(j w)) = -1`` (design notes, section 10). The margin is the
smallest such ``tau >= 0``: over every crossing of ``|lambda_i(L(j w))| = 1`` on a dense
logarithmic grid, refined by Brent's method.
"""

from __future__ import annotations

import math

import control
import numpy as np
from scipy.optimize import brentq


def loop_system(A, B, Kx, *, lags=None, cutoff_hz=None, effectiveness=None):
    """``L(s)`` as a python-control state-space system (m inputs, m outputs): the plant
    read through ``Kx``, then per input the filter, the lag and the effectiveness."""
    A, B, Kx = (np.asarray(M, dtype=float) for M in (A, B, Kx))
    m = B.shape[1]
    loop = control.ss(A, B, Kx, np.zeros((m, m)))
    factors = []
    for j in range(m):
        g = control.tf([1.0], [1.0])
        if lags is not None and lags[j] is not None:
            g = g * control.tf([1.0], [lags[j], 1.0])
        if cutoff_hz is not None:
            wc = 2.0 * math.pi * cutoff_hz
            g = g * control.tf([wc], [1.0, wc])
        factors.append(control.ss(g))
    e = np.ones(m) if effectiveness is None else np.asarray(effectiveness, dtype=float)
    return control.series(loop, control.append(*factors), control.ss([], [], [], np.diag(e)))


def is_stable(A, B, Kx, **elements) -> bool:
    """Whether the undelayed loop (unit negative feedback around ``L``) is stable."""
    L = loop_system(A, B, Kx, **elements)
    closed = control.feedback(L, np.eye(L.ninputs))
    return bool(np.max(np.real(closed.poles())) < 0)


def delay_margin(A, B, Kx, *, lags=None, cutoff_hz=None, effectiveness=None,
                 w_min=1e-4, w_max=1e6, points=3000):
    """``(tau, w)`` of the first crossing (module docstring); ``(inf, nan)`` if none."""
    system = loop_system(A, B, Kx, lags=lags, cutoff_hz=cutoff_hz,
                         effectiveness=effectiveness)

    def L(s: complex) -> np.ndarray:
        return np.atleast_2d(np.asarray(system(s), dtype=complex))

    def magnitudes(w):
        return np.sort(np.abs(np.linalg.eigvals(L(1j * w))))

    grid = np.geomspace(w_min, w_max, points)
    response = np.asarray(system(1j * grid), dtype=complex).reshape(
        system.noutputs, system.ninputs, grid.size)
    values = np.sort(np.abs(np.linalg.eigvals(np.moveaxis(response, -1, 0))), axis=1) - 1.0
    best = (math.inf, math.nan)
    for i in range(values.shape[1]):
        f = values[:, i]
        for k in np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:])):
            w = brentq(lambda v, i=i: magnitudes(v)[i] - 1.0, grid[k], grid[k + 1],
                       xtol=1e-14, rtol=1e-14)
            lam = np.linalg.eigvals(L(1j * w))
            lam = lam[np.argmin(np.abs(np.abs(lam) - 1.0))]
            tau = ((np.angle(lam) - math.pi) % (2 * math.pi)) / w
            if tau < best[0]:
                best = (float(tau), float(w))
    return best


def siso_delay_margin(A, B, K, *, lag=None, cutoff_hz=None):
    """The same for one input, from python-control's phase margins: the smallest
    ``pm / w_gc`` over every gain crossover."""
    A, B, K = (np.asarray(M, dtype=float) for M in (A, B, K))
    loop = control.ss(A, B, K, 0.0)
    if lag is not None:
        loop = control.series(loop, control.tf([1.0], [lag, 1.0]))
    if cutoff_hz is not None:
        wc = 2.0 * math.pi * cutoff_hz
        loop = control.series(loop, control.tf([wc], [1.0, wc]))
    _, pm, _, _, wgc, _ = control.stability_margins(loop, returnall=True)
    taus = [(math.radians(p) % (2 * math.pi)) / w for p, w in zip(pm, wgc, strict=True)
            if w > 0]
    return min(taus)
