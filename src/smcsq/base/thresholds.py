"""Comparisons that do not flip on the last bit of a floating-point computation.

A warning threshold or a limit compared with a computed value (a matrix norm, an
eigenvalue, a product or a ratio of inputs) is a boundary. A value that equals its
threshold in exact arithmetic -- ``h eta ||W B G|| = 0.001 * 50 * 1`` against a sliding
band of 0.05, say -- comes out a few ulps either side of it, and which side depends on
the machine: its BLAS kernels, its CPU's vector instructions, the order of a sum, the
binary rounding of decimal inputs (``0.7 + 0.2 < 0.9``). A plain ``>`` then warns on
one machine and not on another.

The rule used in smcsq's warnings, validations and limits: **a value within a relative
:data:`REL_TOL` of a threshold counts as equal to it**, and the comparison's own
strictness decides from there.

* :func:`exceeds` (``value > limit``) is true only for values more than
  ``REL_TOL |limit|`` above the limit: a value on the limit in exact arithmetic never
  exceeds it, on any machine.
* :func:`reaches` (``value >= limit``) is true for values down to ``REL_TOL |limit|``
  below the limit: a value on the limit in exact arithmetic always reaches it.
* :func:`whole_ratio` is ``round(a / b)`` when ``a / b`` is within ``REL_TOL``
  (relative) of that integer, else ``None``: the "whole multiple of the step" checks
  of sample times, delays and horizons, which then use the rounded integer.

``REL_TOL = 1e-9`` is about 4.5e6 ulps: far above the rounding of the quantities
compared this way (a few ulps for products and ratios of inputs, ~1e-12 for the
eigenvalues and trajectories), and far below anything physical (a warning 1e-9 from its
threshold describes the same physics). A value computed through an inversion carries
rounding of about ``eps cond`` instead; its comparisons take the wider slack of
:func:`inversion_rtol`. The tests put their inputs at least 1e-6 (relative) from every
threshold they test, on both sides, and check that a value a few ulps from a threshold
behaves as the threshold itself.
"""

from __future__ import annotations

import math

REL_TOL = 1e-9
_EPS = 2.0 ** -52


def inversion_rtol(condition_number: float) -> float:
    """The slack for a value computed through the inverse of a matrix of this 2-norm
    condition number (``W B G`` with ``G`` an inverse, the condition number itself):
    ``max(REL_TOL, 100 eps cond)``, a hundred times the rounding such a value carries."""
    return max(REL_TOL, 100.0 * _EPS * float(condition_number))


def exceeds(value: float, limit: float, rtol: float = REL_TOL) -> bool:
    """``value > limit`` by more than rounding: ``value - limit > rtol |limit|``.

    NaN exceeds nothing (callers that must treat NaN as out of bounds say so)."""
    return bool(value - limit > rtol * abs(limit))


def reaches(value: float, limit: float, rtol: float = REL_TOL) -> bool:
    """``value >= limit`` within rounding: ``value - limit >= -rtol |limit|``."""
    return bool(value - limit >= -rtol * abs(limit))


def whole_ratio(a: float, b: float, rtol: float = REL_TOL) -> int | None:
    """``k = round(a / b)`` if ``|a / b - k| <= rtol max(1, |a / b|)``, else ``None``.

    For instance ``whole_ratio(0.3, 0.1)`` is 3 although ``0.3 / 0.1`` is
    ``2.9999999999999996``; ``whole_ratio(0.3000003, 0.1)`` is ``None``."""
    r = a / b if b != 0 else math.inf
    if not math.isfinite(r):
        return None
    k = round(r)
    return int(k) if abs(r - k) <= rtol * max(1.0, abs(r)) else None


def shown_beyond(value: float, *bounds: float) -> str:
    """``value`` as a message shows it next to the ``bounds`` it violates: with six
    significant digits, or as many more as it takes not to read as a bound
    (``50000.00001``, not ``50000``: a value rounded onto the bound it violates reads as
    if it were inside the range)."""
    if not math.isfinite(value):
        return repr(value)
    for digits in range(6, 18):
        text = f"{value:.{digits}g}"
        if all(text != f"{b:.{digits}g}" for b in bounds):
            return text
    return f"{value:g}"
