"""Anti-windup of the sliding variable's error integral.

The sliding variable of a law is ``s = W e + gamma xi`` with the error integral
``xi' = W e`` (:class:`~smcsq.simulation.blocks.control.SlidingVariable`). While the
surfaces cannot deliver the command -- a command beyond a position limit, or a servo
that ramps at its rate limit -- ``e`` stays large and ``xi`` winds up, exactly as a PI
controller's integral does; once the surfaces can follow again, the switching term
(the only place ``s`` enters the command) drives ``s`` back to zero, and that needs
an overshoot of ``e`` that unwinds ``xi``.

The *shortfall* of input ``j`` is what the surfaces deliver minus what was commanded,
``d_j = delivered_j - v_j`` with ``v`` the limiter's input (the command, after any
transport delay):

* while input ``j`` ramps at its rate limit: ``delivered_j = delta_j``, the servo's
  output (position limit included);
* else, while its command is beyond a position limit: ``delivered_j = u_pos_j``, the
  limit;
* else ``d_j = 0``: a lag that is not at its rate limit delivers the command in time,
  and a stuck or degraded surface is a failure the controller is not told about.

The rules (``antiwindup.rule`` of a controller):

* ``none``: ``xi' = W e`` (the thesis, and the default);
* ``conditional``: ``xi' = 0`` while any input falls short (``d != 0``), else
  ``W e``;
* ``back_calculation``: ``xi' = W e - k (w / (eta gamma)) G^+ d``, ``k`` the gain
  (``antiwindup.gain``, 1/s), ``eta``, ``w`` and ``G`` the switching term's gain,
  boundary layer and left inverse. Inside the layer the command reads the integral as
  ``u_sw = -(eta / w) G (W e + gamma xi)``, so the term moves the command towards
  what is delivered, ``u_cmd' = ... + k d``: the classic back-calculation with the
  tracking time constant ``1 / k``. Outside the layer the command does not read
  ``s``, and the term drives ``s`` towards the layer from the side that lowers the
  shortfall. It needs a layer (sat or tanh): the sign law's command has no slope in
  ``s``.

Each rule is affine in the loop state in each mode of the limits, so the loop stays
piecewise affine and the engine integrates it exactly as before.
"""

from __future__ import annotations

import numpy as np

from ...base.spec import AntiWindup as AntiWindupSpec
from ...base.spec import Array
from .actuation import PositionLimits, RateLag
from .core import Block, Context


class AntiWindup(Block):
    """Writes ``out``, the rate of a law's error integral ``xi`` under the rule (the
    module docstring), which that law's sliding variable integrates."""

    def __init__(self, W: Array, G: Array, gain: float, spec: AntiWindupSpec,
                 measure: str, command: str, limits: PositionLimits | None,
                 rates: RateLag | None, out: str = "xi_rate"):
        """``gain`` is ``eta gamma / w``, the switching term's slope in ``xi`` inside
        its layer (back-calculation only)."""
        self.W, self.spec = W, spec
        self.M = (spec.gain / gain) * np.linalg.pinv(G) if gain > 0 else None
        self.limits = limits
        self.rates = rates if rates is not None and rates.modal else None
        self.lagged = rates
        reads = [measure, "x_ref", command]
        if limits is not None:
            reads.append(limits.writes[0])
        if rates is not None:
            reads.append(rates.writes[0])
        self.command = command
        self.reads, self.writes = tuple(reads), (out,)

    def _short(self, ctx: Context) -> tuple[set[int], set[int]]:
        """Inputs ramping at their rate limit, and inputs beyond a position limit."""
        ramping: set[int] = set()
        beyond: set[int] = set()
        if self.rates is not None:
            ramping = {j for j, r in zip(self.rates.rate_inputs, ctx.mode(self.rates),
                                         strict=True) if r != 0}
        if self.limits is not None:
            beyond = {j for j, r in zip(self.limits.limited, ctx.mode(self.limits),
                                        strict=True) if r != 0}
        return ramping, beyond

    def shortfall(self, ctx: Context) -> Array:
        """Rows of ``d`` (m, Z): delivered minus commanded, where an input falls short."""
        V = ctx.signal(self.command)
        D = np.zeros(V.shape)
        ramping, beyond = self._short(ctx)
        for j in ramping:
            assert self.lagged is not None
            D[j] = ctx.signal(self.lagged.writes[0])[j] - V[j]
        for j in beyond - ramping:
            assert self.limits is not None
            D[j] = ctx.signal(self.limits.writes[0])[j] - V[j]
        return D

    def outputs(self, ctx: Context) -> dict[str, Array]:
        measure, ref = self.reads[:2]
        rate = self.W @ (ctx.signal(measure) - ctx.signal(ref))
        rule = self.spec.rule
        if rule == "conditional":
            if any(self._short(ctx)):
                rate = np.zeros(rate.shape)
        elif rule == "back_calculation" and self.M is not None:
            rate = rate - self.M @ self.shortfall(ctx)
        return {self.writes[0]: rate}
