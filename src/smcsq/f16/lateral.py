"""F-16 lateral-directional aerodynamic data: the rolling- and yawing-moment tables, the
aileron and rudder tables, the side force and the lateral damping derivatives.

Source: Stevens, Lewis and Johnson, *Aircraft Control and Simulation*, 3rd ed. (2016),
Appendix A (functions ``CL``, ``CN``, ``CY``, ``DLDA``, ``DLDR``, ``DNDA``, ``DNDR`` and the
six lateral columns of ``DAMP``), data from NASA TP-1538 (1979). **Where public listings
of the data disagree with the book, the book's printed value is used** (below).

Units: alpha, beta, aileron and rudder in **degrees** at every look-up; the coefficients
are body-axis and dimensionless, the moments about the reference cg ``0.35 cbar``; the
damping derivatives are per unit of ``b p / (2 V_t)`` and ``b r / (2 V_t)``; the control
tables are per *normalised* deflection, ``ail / 20`` and ``rdr / 30`` (the aileron is
normalised by 20 deg although its servo stops at 21.5 deg, as in the book).

Signs (the book's, kept as printed): positive sideslip is wind from the right;
``dCY/dbeta = -0.02`` per deg; ``CN`` grows with beta for alpha up to 30 deg (weathercock
stable); positive aileron gives ``DLDA < 0`` (left wing down) and positive rudder
``DNDR < 0`` (nose left), ``DLDR > 0`` and a positive side force (trailing edge left).

Grids: alpha -10 ... 45 deg in steps of 5 for every table. ``CL`` and ``CN`` are tabulated
against ``|beta|`` = 0 ... 30 deg in steps of 5 and are **odd in beta** (read at ``|beta|``,
times the sign of beta; the beta = 0 row is zero); the four control tables against signed
beta = -30 ... 30 deg in steps of 10 (no symmetry). The interpolation rule is the book's
(:mod:`smcsq.f16.tables`): bilinear inside the grid, linear extrapolation from the end
interval outside it. The book's control-table index clamp ``IF (M .EQ. -3) M = -2``
would index outside the table for beta <= -40 deg; the clamp here is the intended one
(any beta), which agrees with the book wherever the book's is defined.

Side force: ``CY = -0.02 beta + 0.021 ail/20 + 0.086 rdr/30`` (no table). Sideslip in the
longitudinal coefficients: ``CZ`` has the factor ``1 - (beta/57.3)^2`` on its alpha part
only (:data:`CZ_BETA_CONSTANT_DEG`; the book's 57.3, not 180/pi); ``CX`` and ``CM`` take no
beta.

Book against public listings (each entry checked; entry = (alpha, beta) in deg). The
numbers were typed from the book's Appendix A and read against the book's Fortran as
transcribed in AlexS12/FlightMechanicsSimulator.jl, the AeroBenchVVPython port, the
University of Minnesota "lofi" F-16 and a Modelica transcription:

* ``CL``: AeroBenchVVPython's table differs at 18 entries, the alpha = 15, 20 and 25 deg
  columns of every non-zero row (e.g. -0.022, -0.022, -0.021 at |beta| = 5 where the book
  prints -0.019, -0.020, -0.020); FlightMechanicsSimulator.jl keeps that variant as a
  comment labelled "Morelli". The book's values are used. The book's own check case of
  the equations of motion (Table 3.5-2, alpha = 28.6 deg, |beta| = 11.5 deg, which reads
  the 25 deg column) decides for them: with the AeroBench table dp/dt and dr/dt miss the
  printed values by 2e4 and 3e4 units of their last digit (``tests/test_f16_sixdof.py``).
* ``DLDR(30, -10) = -0.002`` as the book prints it (the "Morelli" variant has 0.000,
  which the check case also rejects).
* ``DNDA(35, -20) = 0.015`` as the book prints it; AeroBenchVVPython and the UMN model
  have 0.016. The check case does not read this entry.
* ``CYp(45) = -2.27`` as printed; FlightMechanicsSimulator.jl uses -0.227 (it matters only
  above alpha = 40 deg).
* ``CXq(-5) = -0.110`` (the UMN model has +0.110) and ``Cmq(-5) = -0.540`` are the
  longitudinal columns of :mod:`smcsq.f16.tables` (unchanged; see there).
* The book's text prints ``CL = DUM + SIGN(1.0, BETA)`` in one listing; every code listing
  has ``*`` (``+`` would make ``CL(alpha, 0) = 1``): a typesetting slip, read as ``*``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .tables import ALPHA_START_DEG, ALPHA_STEP_DEG, cell

Array = NDArray[np.float64]

ABS_BETA_STEP_DEG = 5.0
BETA_START_DEG = -30.0
BETA_STEP_DEG = 10.0
BETA_RANGE_DEG = (-30.0, 30.0)
AILERON_RANGE_DEG = (-21.5, 21.5)
RUDDER_RANGE_DEG = (-30.0, 30.0)
AILERON_NORM_DEG = 20.0
RUDDER_NORM_DEG = 30.0
CZ_BETA_CONSTANT_DEG = 57.3
CY_PER_BETA_DEG = -0.02
CY_PER_AILERON = 0.021  # per unit ail/20
CY_PER_RUDDER = 0.086  # per unit rdr/30


def _table(rows_by_beta: list[list[float]]) -> Array:
    """Rows as printed (one per beta, 12 alpha values) -> stored ``[alpha, beta]``."""
    arr = np.array(rows_by_beta, dtype=float).T.copy()
    arr.setflags(write=False)
    return arr


# CL, CN: rows |beta| = 0, 5, ..., 30 deg; columns alpha -10 ... 45 deg.
CL_TABLE = _table([
    [0.0] * 12,
    [-.001, -.004, -.008, -.012, -.016, -.019, -.020, -.020, -.015, -.008, -.013, -.015],
    [-.003, -.009, -.017, -.024, -.030, -.034, -.040, -.037, -.016, -.002, -.010, -.019],
    [-.001, -.010, -.020, -.030, -.039, -.044, -.050, -.049, -.023, -.006, -.014, -.027],
    [.000, -.010, -.022, -.034, -.047, -.046, -.059, -.061, -.033, -.036, -.035, -.035],
    [.007, -.010, -.023, -.034, -.049, -.046, -.068, -.071, -.060, -.058, -.062, -.059],
    [.009, -.011, -.023, -.037, -.050, -.047, -.074, -.079, -.091, -.076, -.077, -.076],
])
"""``CL`` on ``[alpha index, |beta| index]`` (12 x 7), the book's values."""
CL_TABLE_AEROBENCH = _table([
    [0.0] * 12,
    [-.001, -.004, -.008, -.012, -.016, -.022, -.022, -.021, -.015, -.008, -.013, -.015],
    [-.003, -.009, -.017, -.024, -.030, -.041, -.045, -.040, -.016, -.002, -.010, -.019],
    [-.001, -.010, -.020, -.030, -.039, -.054, -.057, -.054, -.023, -.006, -.014, -.027],
    [.000, -.010, -.022, -.034, -.047, -.060, -.069, -.067, -.033, -.036, -.035, -.035],
    [.007, -.010, -.023, -.034, -.049, -.063, -.081, -.079, -.060, -.058, -.062, -.059],
    [.009, -.011, -.023, -.037, -.050, -.068, -.089, -.088, -.091, -.076, -.077, -.076],
])
"""The AeroBenchVVPython ``CL`` (not the book's; kept to show that the book's check case
rejects it)."""
CN_TABLE = _table([
    [0.0] * 12,
    [.018, .019, .018, .019, .019, .018, .013, .007, .004, -.014, -.017, -.033],
    [.038, .042, .042, .042, .043, .039, .030, .017, .004, -.035, -.047, -.057],
    [.056, .057, .059, .058, .058, .053, .032, .012, .002, -.046, -.071, -.073],
    [.064, .077, .076, .074, .073, .057, .029, .007, .012, -.034, -.065, -.041],
    [.074, .086, .093, .089, .080, .062, .049, .022, .028, -.012, -.002, -.013],
    [.079, .090, .106, .106, .096, .080, .068, .030, .064, .015, .011, -.001],
])
"""``CN`` on ``[alpha index, |beta| index]`` (12 x 7)."""

# Control tables: rows beta = -30, -20, ..., 30 deg; columns alpha -10 ... 45 deg.
DLDA_TABLE = _table([
    [-.041, -.052, -.053, -.056, -.050, -.056, -.082, -.059, -.042, -.038, -.027, -.017],
    [-.041, -.053, -.053, -.053, -.050, -.051, -.066, -.043, -.038, -.027, -.023, -.016],
    [-.042, -.053, -.052, -.051, -.049, -.049, -.043, -.035, -.026, -.016, -.018, -.014],
    [-.040, -.052, -.051, -.052, -.048, -.048, -.042, -.037, -.031, -.026, -.017, -.012],
    [-.043, -.049, -.048, -.049, -.043, -.042, -.042, -.036, -.025, -.021, -.016, -.011],
    [-.044, -.048, -.048, -.047, -.042, -.041, -.020, -.028, -.013, -.014, -.011, -.010],
    [-.043, -.049, -.047, -.045, -.042, -.037, -.003, -.013, -.010, -.003, -.007, -.008],
])
"""Rolling moment per unit ``ail/20`` on ``[alpha index, beta index]`` (12 x 7)."""
DLDR_TABLE = _table([
    [.005, .017, .014, .010, -.005, .009, .019, .005, .000, -.005, -.011, .008],
    [.007, .016, .014, .014, .013, .009, .012, .005, .000, .004, .009, .007],
    [.013, .013, .011, .012, .011, .009, .008, .005, -.002, .005, .003, .005],
    [.018, .015, .015, .014, .014, .014, .014, .015, .013, .011, .006, .001],
    [.015, .014, .013, .013, .012, .011, .011, .010, .008, .008, .007, .003],
    [.021, .011, .010, .011, .010, .009, .008, .010, .006, .005, .000, .001],
    [.023, .010, .011, .011, .011, .010, .008, .010, .006, .014, .020, .000],
])
"""Rolling moment per unit ``rdr/30`` (12 x 7)."""
DNDA_TABLE = _table([
    [.001, -.027, -.017, -.013, -.012, -.016, .001, .017, .011, .017, .008, .016],
    [.002, -.014, -.016, -.016, -.014, -.019, -.021, .002, .012, .015, .015, .011],
    [-.006, -.008, -.006, -.006, -.005, -.008, -.005, .007, .004, .007, .006, .006],
    [-.011, -.011, -.010, -.009, -.008, -.006, .000, .004, .007, .010, .004, .010],
    [-.015, -.015, -.014, -.012, -.011, -.008, -.002, .002, .006, .012, .011, .011],
    [-.024, -.010, -.004, -.002, -.001, .003, .014, .006, -.001, .004, .004, .006],
    [-.022, .002, -.003, -.005, -.003, -.001, -.009, -.009, -.001, .003, -.002, .001],
])
"""Yawing moment per unit ``ail/20`` (12 x 7); (35, -20) is the book's 0.015."""
DNDR_TABLE = _table([
    [-.018, -.052, -.052, -.052, -.054, -.049, -.059, -.051, -.030, -.037, -.026, -.013],
    [-.028, -.051, -.043, -.046, -.045, -.049, -.057, -.052, -.030, -.033, -.030, -.008],
    [-.037, -.041, -.038, -.040, -.040, -.038, -.037, -.030, -.027, -.024, -.019, -.013],
    [-.048, -.045, -.045, -.045, -.044, -.045, -.047, -.048, -.049, -.045, -.033, -.016],
    [-.043, -.044, -.041, -.041, -.040, -.038, -.034, -.035, -.035, -.029, -.022, -.009],
    [-.052, -.034, -.036, -.036, -.035, -.028, -.024, -.023, -.020, -.016, -.010, -.014],
    [-.062, -.034, -.027, -.028, -.027, -.027, -.023, -.023, -.019, -.009, -.025, -.010],
])
"""Yawing moment per unit ``rdr/30`` (12 x 7)."""


def _column(values: list[float]) -> Array:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


# The six lateral columns of DAMP against alpha -10 ... 45 deg.
CYR = _column([.882, .852, .876, .958, .962, .974, .819, .483, .590, 1.21, -.493, -1.04])
CYP = _column([-.108, -.108, -.188, .110, .258, .226, .344, .362, .611, .529, .298, -2.27])
CLR = _column([-.126, -.026, .063, .113, .208, .230, .319, .437, .680, .100, .447, -.330])
CLP = _column([-.360, -.359, -.443, -.420, -.383, -.375, -.329, -.294, -.230, -.210, -.120,
               -.100])
CNR = _column([-.380, -.363, -.378, -.386, -.370, -.453, -.550, -.582, -.595, -.637, -1.02,
               -.840])
CNP = _column([.061, .052, .052, -.012, -.013, -.024, .050, .150, .130, .158, .240, .150])
LATERAL_DAMPING = (CYR, CYP, CLR, CLP, CNR, CNP)
LATERAL_DAMPING_NAMES = ("CYr", "CYp", "Clr", "Clp", "Cnr", "Cnp")


def _bilerp(table: Array, i: NDArray[np.intp], fa: Array, j: NDArray[np.intp], fb: Array
            ) -> Array:
    i, fa, j, fb = np.broadcast_arrays(i, fa, j, fb)
    lo = table[i, j] + fa * (table[i + 1, j] - table[i, j])
    hi = table[i, j + 1] + fa * (table[i + 1, j + 1] - table[i, j + 1])
    return lo + fb * (hi - lo)


def odd_in_beta(table: Array, alpha_deg: ArrayLike, beta_deg: ArrayLike) -> Array:
    """A ``[alpha, |beta|]`` table (``CL``, ``CN``) at signed beta: read at ``|beta|``,
    times the sign of beta (vectorised)."""
    b = np.asarray(beta_deg, dtype=float)
    i, fa = cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12)
    j, fb = cell(np.abs(b), 0.0, ABS_BETA_STEP_DEG, 7)
    return _bilerp(table, i, fa, j, fb) * np.where(b < 0.0, -1.0, 1.0)


def signed_beta(table: Array, alpha_deg: ArrayLike, beta_deg: ArrayLike) -> Array:
    """A ``[alpha, beta]`` control table on beta = -30 ... 30 deg (vectorised)."""
    i, fa = cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12)
    j, fb = cell(beta_deg, BETA_START_DEG, BETA_STEP_DEG, 7)
    return _bilerp(table, i, fa, j, fb)


def cy(beta_deg: ArrayLike, aileron_deg: ArrayLike, rudder_deg: ArrayLike) -> Array:
    """Side-force coefficient ``CY(beta, ail, rdr)`` (book function ``CY``; deg in)."""
    return (CY_PER_BETA_DEG * np.asarray(beta_deg, dtype=float)
            + CY_PER_AILERON * np.asarray(aileron_deg, dtype=float) / AILERON_NORM_DEG
            + CY_PER_RUDDER * np.asarray(rudder_deg, dtype=float) / RUDDER_NORM_DEG)


def cl(alpha_deg: ArrayLike, beta_deg: ArrayLike) -> Array:
    """Rolling-moment coefficient ``CL(alpha, beta)``, controls neutral."""
    return odd_in_beta(CL_TABLE, alpha_deg, beta_deg)


def cn(alpha_deg: ArrayLike, beta_deg: ArrayLike) -> Array:
    """Yawing-moment coefficient ``CN(alpha, beta)``, controls neutral."""
    return odd_in_beta(CN_TABLE, alpha_deg, beta_deg)


def lateral_damping(alpha_deg: ArrayLike) -> tuple[Array, ...]:
    """``(CYr, CYp, Clr, Clp, Cnr, Cnp)`` at ``alpha_deg`` (book ``DAMP``, lateral part)."""
    i, fa = cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12)
    return tuple(t[i] + fa * (t[i + 1] - t[i]) for t in LATERAL_DAMPING)


def coefficients(alpha_deg: ArrayLike, beta_deg: ArrayLike, aileron_deg: ArrayLike,
                 rudder_deg: ArrayLike) -> tuple[Array, Array, Array]:
    """``(CY, CL, CN)`` before damping and the cg transfer, as the book builds them:
    ``CL + DLDA ail/20 + DLDR rdr/30`` and ``CN + DNDA ail/20 + DNDR rdr/30``."""
    da = np.asarray(aileron_deg, dtype=float) / AILERON_NORM_DEG
    dr = np.asarray(rudder_deg, dtype=float) / RUDDER_NORM_DEG
    return (cy(beta_deg, aileron_deg, rudder_deg),
            cl(alpha_deg, beta_deg) + signed_beta(DLDA_TABLE, alpha_deg, beta_deg) * da
            + signed_beta(DLDR_TABLE, alpha_deg, beta_deg) * dr,
            cn(alpha_deg, beta_deg) + signed_beta(DNDA_TABLE, alpha_deg, beta_deg) * da
            + signed_beta(DNDR_TABLE, alpha_deg, beta_deg) * dr)


def _rows(table: Array) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in table)


class ScalarLateral:
    """The same tables as tuples of floats, with the look-ups of one point in plain
    arithmetic (the single-state path: numpy's per-call cost would dominate it). Same
    rule as the vectorised functions (checked against them in the tests)."""

    def __init__(self, cl_table: Array = CL_TABLE) -> None:
        self.cl = _rows(cl_table)
        self.cn = _rows(CN_TABLE)
        self.dlda = _rows(DLDA_TABLE)
        self.dldr = _rows(DLDR_TABLE)
        self.dnda = _rows(DNDA_TABLE)
        self.dndr = _rows(DNDR_TABLE)
        self.damping = tuple(tuple(float(v) for v in col) for col in LATERAL_DAMPING)

    def coefficients(self, i: int, fa: float, beta_deg: float, aileron_deg: float,
                     rudder_deg: float) -> tuple[float, float, float]:
        """``(CY, CL, CN)`` at the alpha cell ``(i, fa)`` (as
        :meth:`smcsq.f16.tables.ScalarTables.coefficients` finds it) and one beta."""
        b = beta_deg if beta_deg >= 0.0 else -beta_deg
        s = b * 0.2  # / ABS_BETA_STEP_DEG (5)
        j = int(s)  # floor: s >= 0
        j = 5 if j > 5 else j
        fb = s - j
        r0, r1 = self.cl[i], self.cl[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_l = lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo)
        r0, r1 = self.cn[i], self.cn[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_n = lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo)
        if beta_deg < 0.0:
            c_l, c_n = -c_l, -c_n
        s = (beta_deg - BETA_START_DEG) / BETA_STEP_DEG
        j = math.floor(s)
        j = 0 if j < 0 else (5 if j > 5 else j)
        fb = s - j
        da = aileron_deg / AILERON_NORM_DEG
        dr = rudder_deg / RUDDER_NORM_DEG
        r0, r1 = self.dlda[i], self.dlda[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_l += da * (lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo))
        r0, r1 = self.dldr[i], self.dldr[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_l += dr * (lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo))
        r0, r1 = self.dnda[i], self.dnda[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_n += da * (lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo))
        r0, r1 = self.dndr[i], self.dndr[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        c_n += dr * (lo + fb * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo))
        c_y = (CY_PER_BETA_DEG * beta_deg + CY_PER_AILERON * da + CY_PER_RUDDER * dr)
        return c_y, c_l, c_n

    def damping_at(self, i: int, fa: float) -> tuple[float, ...]:
        """``(CYr, CYp, Clr, Clp, Cnr, Cnp)`` at the alpha cell ``(i, fa)`` (unrolled: a
        generator over the six columns cost 1.5 us of the 16 us derivative)."""
        a, b, c, d, e, f = self.damping
        k = i + 1
        return (a[i] + fa * (a[k] - a[i]), b[i] + fa * (b[k] - b[i]), c[i] + fa * (c[k] - c[i]),
                d[i] + fa * (d[k] - d[i]), e[i] + fa * (e[k] - e[i]), f[i] + fa * (f[k] - f[i]))
