"""F-16 longitudinal aerodynamic data: the coefficient tables and damping derivatives.

Source: B. L. Stevens and F. L. Lewis, *Aircraft Control and Simulation*, 2nd ed.
(Wiley, 2003; 3rd ed. with E. N. Johnson, 2016), Appendix A (the F-16 model, functions
``CX``, ``CZ``, ``CM`` and ``DAMP``), whose data are taken from NASA TP-1538 (Nguyen et
al., *Simulator Study of Stall/Post-Stall Characteristics of a Fighter Airplane with
Relaxed Longitudinal Static Stability*, 1979). Only the longitudinal entries are kept:
``CX(alpha, el)``, ``CZ(alpha)`` with the elevator term ``-0.19 el / 25``, ``CM(alpha, el)``
and the damping derivatives ``CXq, CZq, Cmq`` against alpha (sideslip zero, so the
``(1 - (beta/57.3)^2)`` factor of ``CZ`` is 1).

Units: alpha and elevator in **degrees** (as in the book's look-ups); coefficients are
dimensionless, the damping derivatives are per unit of ``cbar q / (2 V_t)``.

Grids: alpha from -10 to 45 deg in steps of 5 (12 points), elevator from -24 to 24 deg
in steps of 12 (5 points). The book's stated input ranges are -10 <= alpha <= 45 deg and
-25 <= el <= 25 deg.

Interpolation rule (the book's, e.g. its function ``CX``): ``s = 0.2 alpha``,
``k = int(s)`` clamped to ``[-1, 8]``, ``da = s - k``, neighbour ``l = k + sign(da)``,
value ``A(k) + |da| (A(l) - A(k))``; likewise in elevator with ``s = el / 12`` and the
index clamped to ``[-1, 1]``, and the two one-dimensional interpolations combined
bilinearly. Inside the grid this is plain (bi)linear interpolation; outside it, the index
clamp makes it **linear extrapolation from the end interval**. :func:`cell` states the same
rule in vectorised form (index clipped to the first/last interval, fraction unclipped),
which gives identical values.

Cross-checks made when typing the numbers (all read independently, none copied as code):

* the book's Fortran as transcribed in AlexS12/FlightMechanicsSimulator.jl
  (``lib/f16_fortran/src/f16_aero.f``),
* the Python port in stanleybak/AeroBenchVVPython (``code/aerobench/lowlevel/cx.py``,
  ``cz.py``, ``cm.py``, ``dampp.py``),
* a Modelica transcription (``F16/Aerodynamics.mo``), and for ``CZ`` further ports
  (CasADi, Rust, MATLAB) quoting the table.

Every CX and CM entry agrees between the first two; the Modelica copy has two sign slips
in CX (``+0.063`` at alpha 5, el -24 and ``+0.038`` at alpha -5, el -12, against ``-`` in
the others). CZ: the AeroBench port has ``-0.415`` (alpha 5) and ``-1.355`` (alpha 20),
every other source ``-0.416`` and ``-1.366``; the majority is used. The book prints
``Cmq(-5 deg) = -0.540``, an evident slip for ``-5.40`` (the neighbours are -7.21 and
-5.23; Morelli's correction, used in FlightMechanicsSimulator.jl). The book's value is the
default here (:data:`CMQ`); :data:`CMQ_CORRECTED` holds the corrected column, selected by
``F16Parameters(cmq_corrected=True)``. Neither affects the anchor trim (alpha near 2.3 deg
interpolates between the 0 and 5 deg entries).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

ALPHA_START_DEG = -10.0
ALPHA_STEP_DEG = 5.0
ALPHA_GRID_DEG = ALPHA_START_DEG + ALPHA_STEP_DEG * np.arange(12)
ELEVATOR_START_DEG = -24.0
ELEVATOR_STEP_DEG = 12.0
ELEVATOR_GRID_DEG = ELEVATOR_START_DEG + ELEVATOR_STEP_DEG * np.arange(5)

# Data range the book states for its look-ups (deg).
ALPHA_RANGE_DEG = (-10.0, 45.0)
ELEVATOR_RANGE_DEG = (-25.0, 25.0)


def _table(rows: list[list[float]]) -> Array:
    arr = np.array(rows, dtype=float)
    arr.setflags(write=False)
    return arr


# CX(alpha, el): rows are elevator -24, -12, 0, 12, 24 deg; columns alpha -10 ... 45 deg.
# Stored transposed below as [alpha, elevator].
_CX_BY_ELEVATOR = [
    [-.099, -.081, -.081, -.063, -.025, .044, .097, .113, .145, .167, .174, .166],
    [-.048, -.038, -.040, -.021, .016, .083, .127, .137, .162, .177, .179, .167],
    [-.022, -.020, -.021, -.004, .032, .094, .128, .130, .154, .161, .155, .138],
    [-.040, -.038, -.039, -.025, .006, .062, .087, .085, .100, .110, .104, .091],
    [-.083, -.073, -.076, -.072, -.046, .012, .024, .025, .043, .053, .047, .040],
]
_CM_BY_ELEVATOR = [
    [.205, .168, .186, .196, .213, .251, .245, .238, .252, .231, .198, .192],
    [.081, .077, .107, .110, .110, .141, .127, .119, .133, .108, .081, .093],
    [-.046, -.020, -.009, -.005, -.006, .010, .006, -.001, .014, .000, -.013, .032],
    [-.174, -.145, -.121, -.127, -.129, -.102, -.097, -.113, -.087, -.084, -.069, -.006],
    [-.259, -.202, -.184, -.193, -.199, -.150, -.160, -.167, -.104, -.076, -.041, -.005],
]
CX_TABLE = _table(np.array(_CX_BY_ELEVATOR).T.tolist())
"""``CX`` on ``[alpha index, elevator index]`` (12 x 5)."""
CM_TABLE = _table(np.array(_CM_BY_ELEVATOR).T.tolist())
"""``CM`` on ``[alpha index, elevator index]`` (12 x 5)."""
CZ_ALPHA = _table([.770, .241, -.100, -.416, -.731, -1.053, -1.366, -1.646, -1.917,
                   -2.120, -2.248, -2.229])
"""``CZ`` at zero elevator against alpha (12)."""
CZ_ELEVATOR_PER_DEG = -0.19 / 25.0
"""Elevator term of ``CZ``: ``-0.19 el / 25`` (el in deg)."""

CXQ = _table([-.267, -.110, .308, 1.34, 2.08, 2.91, 2.76, 2.05, 1.50, 1.49, 1.83, 1.21])
CZQ = _table([-8.80, -25.8, -28.9, -31.4, -31.2, -30.7, -27.7, -28.2, -29.0, -29.8,
              -38.3, -35.3])
CMQ = _table([-7.21, -.540, -5.23, -5.26, -6.11, -6.64, -5.69, -6.00, -6.20, -6.40,
              -6.60, -6.00])
"""``Cmq`` as the book prints it (with ``-0.540`` at alpha = -5 deg)."""
CMQ_CORRECTED = _table([-7.21, -5.40, -5.23, -5.26, -6.11, -6.64, -5.69, -6.00, -6.20,
                        -6.40, -6.60, -6.00])
"""``Cmq`` with the alpha = -5 deg entry read as ``-5.40`` (Morelli's correction)."""


def cell(x: ArrayLike, start: float, step: float, count: int) -> tuple[NDArray[np.intp], Array]:
    """Interval index and fraction of ``x`` on the grid ``start + step * arange(count)``.

    The index is clipped to the first and last interval (``0 ... count - 2``) and the
    fraction is not clipped, so values outside the grid extrapolate linearly from the end
    interval: the book's rule (module docstring).
    """
    s = (np.asarray(x, dtype=float) - start) / step
    i = np.minimum(np.maximum(np.floor(s), 0.0), count - 2.0)
    return i.astype(np.intp), s - i


def _lerp_alpha(table: Array, i: NDArray[np.intp], fa: Array) -> Array:
    return table[i] + fa * (table[i + 1] - table[i])


def _bilerp(table: Array, i: NDArray[np.intp], fa: Array, j: NDArray[np.intp], fe: Array
            ) -> Array:
    low = table[i, j] + fa * (table[i + 1, j] - table[i, j])
    high = table[i, j + 1] + fa * (table[i + 1, j + 1] - table[i, j + 1])
    return low + fe * (high - low)


def interp_alpha(table: Array, alpha_deg: ArrayLike) -> Array:
    """A 12-point alpha table at ``alpha_deg`` (book rule, vectorised)."""
    return _lerp_alpha(table, *cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12))


def interp_alpha_elevator(table: Array, alpha_deg: ArrayLike, elevator_deg: ArrayLike
                          ) -> Array:
    """A 12 x 5 ``[alpha, elevator]`` table at the given points (book rule, bilinear)."""
    i, fa = cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12)
    j, fe = cell(elevator_deg, ELEVATOR_START_DEG, ELEVATOR_STEP_DEG, 5)
    i, j, fa, fe = np.broadcast_arrays(i, j, fa, fe)
    return _bilerp(table, i, fa, j, fe)


def coefficients(alpha_deg: ArrayLike, elevator_deg: ArrayLike, corrected_cmq: bool = False
                 ) -> tuple[Array, Array, Array, Array, Array, Array]:
    """``(CX, CZ, CM, CXq, CZq, Cmq)`` at once (one cell look-up per grid; vectorised)."""
    el = np.asarray(elevator_deg, dtype=float)
    i, fa = cell(alpha_deg, ALPHA_START_DEG, ALPHA_STEP_DEG, 12)
    j, fe = cell(el, ELEVATOR_START_DEG, ELEVATOR_STEP_DEG, 5)
    ib, jb, fab, feb = np.broadcast_arrays(i, j, fa, fe)
    return (_bilerp(CX_TABLE, ib, fab, jb, feb),
            _lerp_alpha(CZ_ALPHA, i, fa) + CZ_ELEVATOR_PER_DEG * el,
            _bilerp(CM_TABLE, ib, fab, jb, feb),
            _lerp_alpha(CXQ, i, fa), _lerp_alpha(CZQ, i, fa),
            _lerp_alpha(CMQ_CORRECTED if corrected_cmq else CMQ, i, fa))


def cx(alpha_deg: ArrayLike, elevator_deg: ArrayLike) -> Array:
    """X-body-axis force coefficient ``CX(alpha, el)`` (book function ``CX``)."""
    return interp_alpha_elevator(CX_TABLE, alpha_deg, elevator_deg)


def cz(alpha_deg: ArrayLike, elevator_deg: ArrayLike) -> Array:
    """Z-body-axis force coefficient at zero sideslip: ``CZ(alpha) - 0.19 el / 25``."""
    return interp_alpha(CZ_ALPHA, alpha_deg) + CZ_ELEVATOR_PER_DEG * np.asarray(
        elevator_deg, dtype=float)


def cm(alpha_deg: ArrayLike, elevator_deg: ArrayLike) -> Array:
    """Pitching-moment coefficient ``CM(alpha, el)`` about the reference cg 0.35 cbar."""
    return interp_alpha_elevator(CM_TABLE, alpha_deg, elevator_deg)


def damping(alpha_deg: ArrayLike, corrected_cmq: bool = False) -> tuple[Array, Array, Array]:
    """Longitudinal damping derivatives ``(CXq, CZq, Cmq)`` at ``alpha_deg`` (book ``DAMP``)."""
    return (interp_alpha(CXQ, alpha_deg), interp_alpha(CZQ, alpha_deg),
            interp_alpha(CMQ_CORRECTED if corrected_cmq else CMQ, alpha_deg))


class ScalarTables:
    """The same tables as nested tuples of floats, with look-ups for one point.

    A single state-derivative evaluation makes a dozen look-ups; numpy's per-call
    overhead would dominate them, so the single-state path uses these (identical rule,
    cross-checked against the vectorised functions in the tests).
    """

    def __init__(self, corrected_cmq: bool = False) -> None:
        self.cx = tuple(tuple(float(v) for v in row) for row in CX_TABLE)
        self.cm = tuple(tuple(float(v) for v in row) for row in CM_TABLE)
        self.cz = tuple(float(v) for v in CZ_ALPHA)
        self.cxq = tuple(float(v) for v in CXQ)
        self.czq = tuple(float(v) for v in CZQ)
        self.cmq = tuple(float(v) for v in (CMQ_CORRECTED if corrected_cmq else CMQ))

    def coefficients(self, alpha_deg: float, elevator_deg: float
                     ) -> tuple[float, float, float, float, float, float]:
        """``(CX, CZ, CM, CXq, CZq, Cmq)`` at one ``(alpha, el)`` point (deg)."""
        s = (alpha_deg - ALPHA_START_DEG) / ALPHA_STEP_DEG
        i = math.floor(s)
        i = 0 if i < 0 else (10 if i > 10 else i)
        fa = s - i
        s = (elevator_deg - ELEVATOR_START_DEG) / ELEVATOR_STEP_DEG
        j = math.floor(s)
        j = 0 if j < 0 else (3 if j > 3 else j)
        fe = s - j
        r0, r1 = self.cx[i], self.cx[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        cx = lo + fe * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo)
        r0, r1 = self.cm[i], self.cm[i + 1]
        lo = r0[j] + fa * (r1[j] - r0[j])
        cm = lo + fe * (r0[j + 1] + fa * (r1[j + 1] - r0[j + 1]) - lo)
        t = self.cz
        cz = t[i] + fa * (t[i + 1] - t[i]) + CZ_ELEVATOR_PER_DEG * elevator_deg
        t = self.cxq
        cxq = t[i] + fa * (t[i + 1] - t[i])
        t = self.czq
        czq = t[i] + fa * (t[i + 1] - t[i])
        t = self.cmq
        return cx, cz, cm, cxq, czq, t[i] + fa * (t[i + 1] - t[i])
