"""An independent evaluation of the six-degree-of-freedom F-16, for the tests.

Written from the book's F16 subroutine in its "XPQ" form (the inertia combinations GAM,
XPQ, XQR, ZPQ, YPR of the book's Fortran), with the lateral tables read by the book's
own integer index arithmetic (Fortran ``INT`` truncates toward zero; neighbour on the
side of the fraction), not by smcsq's look-ups; only the table *data* and the engine and
atmosphere functions (tested on their own) are the package's. Adapted from the research
note's ``check_case.py`` (issue 25).
"""

from __future__ import annotations

import math

import numpy as np

from smcsq.f16 import atmosphere, engine, lateral, tables
from smcsq.f16.model import F16Parameters


def _alpha_cell(alpha_deg: float) -> tuple[int, int, float]:
    s = 0.2 * alpha_deg
    k = int(s)
    k = -1 if k <= -2 else (8 if k >= 9 else k)
    da = s - k
    return k + 2, k + (1 if da >= 0.0 else -1) + 2, da


def book_odd(table: np.ndarray, alpha_deg: float, beta_deg: float) -> float:
    """``CL``/``CN``: the book's arithmetic (|beta| grid, result times sign(beta))."""
    k, l, da = _alpha_cell(alpha_deg)
    s = 0.2 * abs(beta_deg)
    m = int(s)
    m = 1 if m == 0 else (5 if m >= 6 else m)
    db = s - m
    n = m + (1 if db >= 0.0 else -1)
    v = table[k, m] + abs(da) * (table[l, m] - table[k, m])
    w = table[k, n] + abs(da) * (table[l, n] - table[k, n])
    return (v + (w - v) * abs(db)) * math.copysign(1.0, beta_deg)


def book_control(table: np.ndarray, alpha_deg: float, beta_deg: float) -> float:
    """``DLDA`` ... ``DNDR``: the book's arithmetic on the signed-beta grid."""
    k, l, da = _alpha_cell(alpha_deg)
    s = 0.1 * beta_deg
    m = int(s)
    m = -2 if m <= -3 else (2 if m >= 3 else m)
    db = s - m
    n = m + (1 if db >= 0.0 else -1)
    m, n = m + 3, n + 3
    v = table[k, m] + abs(da) * (table[l, m] - table[k, m])
    w = table[k, n] + abs(da) * (table[l, n] - table[k, n])
    return v + (w - v) * abs(db)


def book_alpha(column: np.ndarray, alpha_deg: float) -> float:
    k, l, da = _alpha_cell(alpha_deg)
    return column[k] + abs(da) * (column[l] - column[k])


def f16(x, u, p: F16Parameters, *, cl_table: np.ndarray = lateral.CL_TABLE,
        hx: float | None = None, xpq: bool = False, static: bool = False,
        gust: tuple[float, float, float] = (0.0, 0.0, 0.0)
        ) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The 13 derivatives and the body accelerations ``(U', V', W')``. ``xpq``: the
    inertia combinations formed from ``p.ixx, p.iyy, p.izz, p.ixz`` (else the book's
    printed C1 ... C9 with C7 = 1/iyy). ``gust``: ``(u_g, v_g, w_g)`` in the local-level
    frame, turned by the bank into the aircraft's lateral and normal directions and
    applied to first order (smcsq.f16.sixdof's convention)."""
    vt, al, be, phi, th, psi, pp, q, r, _, _, h, pw = map(float, x)
    thtl, el, ail, rdr = map(float, u)
    hx = p.engine_momentum if hx is None else hx
    lateral_gust, normal_gust = np.array([[math.cos(phi), math.sin(phi)],
                                          [-math.sin(phi), math.cos(phi)]]) @ gust[1:]
    v_air = vt - gust[0]
    alpha = math.degrees(al - normal_gust / vt)
    beta = math.degrees(be - lateral_gust / vt)
    mach, qbar = atmosphere.air_data_one(v_air, h)
    cpow = engine.tgear_one(thtl)
    if static:
        pw, pdot = cpow, 0.0
    else:
        pdot = engine.power_rate_one(pw, cpow)
    thrust = float(engine.thrust(pw, h, mach))
    cxt = float(tables.cx(alpha, el))
    czt = book_alpha(tables.CZ_ALPHA, alpha) * (1 - (beta / 57.3) ** 2) - 0.19 * el / 25.0
    cmt = float(tables.cm(alpha, el))
    cyt = -0.02 * beta + 0.021 * ail / 20.0 + 0.086 * rdr / 30.0
    dail, drdr = ail / 20.0, rdr / 30.0
    clt = (book_odd(cl_table, alpha, beta) + book_control(lateral.DLDA_TABLE, alpha, beta)
           * dail + book_control(lateral.DLDR_TABLE, alpha, beta) * drdr)
    cnt = (book_odd(lateral.CN_TABLE, alpha, beta) + book_control(lateral.DNDA_TABLE, alpha,
                                                                  beta) * dail
           + book_control(lateral.DNDR_TABLE, alpha, beta) * drdr)
    cbta = math.cos(be)
    ub, vb, wb = vt * math.cos(al) * cbta, vt * math.sin(be), vt * math.sin(al) * cbta
    tvt = 0.5 / v_air
    b2v, cq = p.span * tvt, p.chord * q * tvt
    cmq = tables.CMQ_CORRECTED if p.cmq_corrected else tables.CMQ
    d = [book_alpha(c, alpha) for c in (tables.CXQ, lateral.CYR, lateral.CYP, tables.CZQ,
                                        lateral.CLR, lateral.CLP, cmq, lateral.CNR,
                                        lateral.CNP)]
    cxt += cq * d[0]
    cyt += b2v * (d[1] * r + d[2] * pp)
    czt += cq * d[3]
    clt += b2v * (d[4] * r + d[5] * pp)
    cmt += cq * d[6] + czt * (p.xcg_reference - p.xcg)
    cnt += b2v * (d[7] * r + d[8] * pp) - cyt * (p.xcg_reference - p.xcg) * p.chord / p.span
    sth, cth, sph, cph = math.sin(th), math.cos(th), math.sin(phi), math.cos(phi)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    qs = qbar * p.wing_area
    qsb = qs * p.span
    rmqs = qs / p.mass
    gcth = p.gravity * cth
    udot = r * vb - q * wb - p.gravity * sth + (qs * cxt + thrust) / p.mass
    vdot = pp * wb - r * ub + gcth * sph + rmqs * cyt
    wdot = q * ub - pp * vb + gcth * cph + rmqs * czt
    dum = ub * ub + wb * wb
    vtdot = (ub * udot + vb * vdot + wb * wdot) / vt
    roll, pitch, yaw = qsb * clt, qs * p.chord * cmt, qsb * cnt
    if xpq:
        axx, ayy, azz, axz = p.ixx, p.iyy, p.izz, p.ixz
        gam = axx * azz - axz ** 2
        xpq_ = axz * (axx - ayy + azz)
        xqr = azz * (azz - ayy) + axz ** 2
        zpq = (axx - ayy) * axx + axz ** 2
        ypr = azz - axx
        pd = (xpq_ * pp * q - xqr * q * r + azz * roll + axz * (yaw + q * hx)) / gam
        qd = (ypr * pp * r - axz * (pp * pp - r * r) + pitch - r * hx) / ayy
        rd = (zpq * pp * q - xpq_ * q * r + axz * roll + axx * (yaw + q * hx)) / gam
    else:
        c1, c2, c3, c4, c5, c6, _, c8, c9 = (-.770, .02755, 1.055e-4, 1.642e-6, .9604,
                                             1.759e-2, 0.0, -.7336, 1.587e-5)
        c7 = 1.0 / p.iyy
        pd = (c2 * pp + c1 * r + c4 * hx) * q + qsb * (c3 * clt + c4 * cnt)
        qd = (c5 * pp - c7 * hx) * r + c6 * (r * r - pp * pp) + qs * p.chord * c7 * cmt
        rd = (c8 * pp - c2 * r + c9 * hx) * q + qsb * (c4 * clt + c9 * cnt)
    t1, t2, t3 = sph * cpsi, cph * sth, sph * spsi
    s1, s2 = cth * cpsi, cth * spsi
    s3, s4 = t1 * sth - cph * spsi, t3 * sth + cph * cpsi
    s5, s6, s7, s8 = sph * cth, t2 * cpsi + t3, t2 * spsi - t1, cph * cth
    xd = np.array([vtdot, (ub * wdot - wb * udot) / dum, (vt * vdot - vb * vtdot) * cbta / dum,
                   pp + (sth / cth) * (q * sph + r * cph), q * cph - r * sph,
                   (q * sph + r * cph) / cth, pd, qd, rd,
                   ub * s1 + vb * s3 + wb * s6, ub * s2 + vb * s4 + wb * s7,
                   ub * sth - vb * s5 - wb * s8, pdot])
    return xd, (udot, vdot, wdot)
