"""The controller: sliding variable, equivalent control, switching term, digital
sampling, output filter and the switch between laws after a reconfiguration.

Signal flow of one law (design notes section 1)::

    s     = W (y_ctrl - x_ref) + gamma xi,   xi' = W (y_ctrl - x_ref)
    u_eq  = -Kx y_ctrl + Fd x_ref + Fdd xdot_ref
    u_sw  = -G eta phi(s / width)            (sat: piecewise affine; sign, tanh: held)
    u_law = u_eq + u_sw                      (digital: both sampled and held)
    u_cmd = low-pass(u_law) or u_law
"""

from __future__ import annotations

import math
from collections.abc import Hashable

import numpy as np

from ...base.spec import Array
from ..engine import Action, Sampler
from .core import Assembly, Block, Context, interval_rows, region


class Alias(Block):
    """``dst`` is ``src`` (where an optional element is absent)."""

    def __init__(self, src: str, dst: str):
        self.reads, self.writes = (src,), (dst,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: ctx.signal(self.reads[0])}


class Sum(Block):
    """``out = a + b``."""

    def __init__(self, a: str, b: str, out: str):
        self.reads, self.writes = (a, b), (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        a, b = self.reads
        return {self.writes[0]: ctx.signal(a) + ctx.signal(b)}


class SlidingVariable(Block):
    """``s = W (y - x_ref) + gamma xi`` with the error integral ``xi' = W (y - x_ref)``
    (one state per row of W; thesis eq. 55 with the integral taken of ``W xt``).

    With ``start > 0`` (the law that takes over after a reconfiguration) the integral
    rests until ``start`` and is then set so that ``s(start) = 0``: the new law starts
    on its sliding surface, so its switching term adds nothing at the switch.

    With ``rate`` (an anti-windup, :mod:`smcsq.simulation.blocks.antiwindup`) the
    integral's rate is that signal instead of ``W (y - x_ref)``.
    """

    def __init__(self, W: Array, gamma: float, measure: str, out: str = "s",
                 start: float = 0.0, rate: str | None = None):
        self.W, self.gamma, self.start, self.rate = W, gamma, start, rate
        self.n_states = W.shape[0]
        self.reads, self.writes = (measure, "x_ref"), (out,)

    def _error(self, ctx: Context) -> Array:
        measure, ref = self.reads
        return ctx.signal(measure) - ctx.signal(ref)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: self.W @ self._error(ctx) + self.gamma * self.identity(ctx)}

    def derivative(self, ctx: Context) -> Array | None:
        if ctx.seg_start < self.start:
            return None
        return self.W @ self._error(ctx) if self.rate is None else ctx.signal(self.rate)

    def events(self) -> tuple[float, ...]:
        return (self.start,) if self.start > 0 else ()

    def reset(self, ctx: Context, time: float, R: Array) -> None:
        R[self.states] = -(self.W @ self._error(ctx)) / self.gamma


class EquivalentControl(Block):
    """``u_eq = -Kx y + Fd x_ref + Fdd xdot_ref`` (every law, see
    :class:`smcsq.control.laws.LawDesign`)."""

    def __init__(self, Kx: Array, Fd: Array, Fdd: Array, measure: str, out: str = "u_eq"):
        self.Kx, self.Fd, self.Fdd = Kx, Fd, Fdd
        self.reads, self.writes = (measure, "x_ref", "xdot_ref"), (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        y, xd, xdd = (ctx.signal(r) for r in self.reads)
        return {self.writes[0]: -self.Kx @ y + self.Fd @ xd + self.Fdd @ xdd}


class SatSwitching(Block):
    """Boundary-layer switching term ``u_sw = -G eta sat(s / width)``: affine inside the
    layer and constant outside, per component of ``s`` (a mode per component)."""

    modal = True

    def __init__(self, G: Array, eta: float, width: float, s: str = "s",
                 out: str = "u_sw"):
        self.G, self.eta, self.width = G, eta, width
        self.reads, self.writes = (s, "one"), (out,)

    def mode(self, ctx: Context, z: Array, previous: Hashable | None) -> Hashable:
        w = self.width
        return tuple(region(v, -w, w) for v in ctx.signal(self.reads[0]) @ z)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        S = ctx.signal(self.reads[0])
        phi = np.zeros(S.shape)
        for i, r in enumerate(ctx.mode(self)):
            phi[i] = S[i] / self.width if r == 0 else ctx.constant(float(r))
        return {self.writes[0]: -self.eta * (self.G @ phi)}

    def guards(self, ctx: Context) -> list[Array]:
        S, one, w = ctx.signal(self.reads[0]), ctx.signal("one"), self.width
        return [g for i, r in enumerate(ctx.mode(self))
                for g in interval_rows(S[i], -w, w, r, one)]


class HeldSwitching(Block):
    """``u_sw = -G eta phi`` with ``phi = sign(s)`` or ``tanh(s / width)`` sampled at
    every internal step and held (the discontinuous law switches at ``1/h``)."""

    def __init__(self, G: Array, eta: float, width: float, function: str, s: str = "s",
                 out: str = "u_sw"):
        self.G, self.eta, self.width, self.function = G, eta, width, function
        self.n_states = G.shape[1]
        self.reads, self.writes = (s,), (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: -self.eta * (self.G @ self.identity(ctx))}

    def actions(self, assembly: Assembly) -> list[Action]:
        s = self.reads[0]
        if self.function == "sign":
            def fn(seg: int, mode: object, z: Array) -> Array:
                return np.sign(assembly.signal(s, seg, ()) @ z)
        else:
            width = self.width

            def fn(seg: int, mode: object, z: Array) -> Array:
                return np.tanh((assembly.signal(s, seg, ()) @ z) / width)
        return [Sampler(np.arange(self.offset, self.offset + self.n_states), fn)]


_PHI = {"sign": np.sign, "tanh": np.tanh, "sat": lambda v: np.clip(v, -1.0, 1.0)}


class DigitalController(Block):
    """A digital controller: ``u_law = u_eq - G eta phi(s / width)`` evaluated every
    ``period`` seconds and held (zero-order hold); the plant still flows exactly."""

    def __init__(self, m: int, period: float, u_eq: str, s: str | None = None,
                 G: Array | None = None, eta: float = 0.0, width: float = 1.0,
                 function: str | None = None, out: str = "u_law"):
        self.n_states = m
        self.period, self.G, self.eta, self.width, self.function = (
            period, G, eta, width, function)
        self.reads = (u_eq,) if s is None else (u_eq, s)
        self.writes = (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: self.identity(ctx)}

    def actions(self, assembly: Assembly) -> list[Action]:
        reads, G, eta, width = self.reads, self.G, self.eta, self.width
        phi = None if self.function is None else _PHI[self.function]

        def fn(seg: int, mode: object, z: Array) -> Array:
            u = assembly.signal(reads[0], seg, ()) @ z
            if phi is not None:
                assert G is not None
                u = u - eta * (G @ phi((assembly.signal(reads[1], seg, ()) @ z) / width))
            return u
        return [Sampler(np.arange(self.offset, self.offset + self.n_states), fn, self.period)]


class OutputFilter(Block):
    """First-order low-pass on the command, ``u_cmd' = 2 pi f_c (u_law - u_cmd)``."""

    def __init__(self, m: int, cutoff_hz: float, inp: str = "u_law", out: str = "u_cmd"):
        self.n_states = m
        self.wc = 2 * math.pi * cutoff_hz
        self.reads, self.writes = (inp,), (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: self.identity(ctx)}

    def derivative(self, ctx: Context) -> Array:
        return self.wc * (ctx.signal(self.reads[0]) - self.identity(ctx))


class LawSwitch(Block):
    """After a reconfiguration: law ``k`` acts from ``times[k]`` (``times[0] = 0``).
    Each output ``name`` is ``name#k`` of the active law (``s`` padded with zero rows
    when the laws' sliding variables differ in size)."""

    def __init__(self, times: tuple[float, ...], names: tuple[str, ...]):
        self.times = times
        self.names = names
        self.reads = tuple(f"{name}#{k}" for name in names for k in range(len(times)))
        self.writes = names

    def active(self, ctx: Context) -> int:
        return sum(1 for t in self.times[1:] if t <= ctx.seg_start)

    def events(self) -> tuple[float, ...]:
        """A segment starts where each later law takes over -- also when no other block
        has an event then (a later law without a sliding variable, an LQR stage, brings
        no SlidingVariable whose start would make one)."""
        return tuple(t for t in self.times[1:] if t > 0)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        k = self.active(ctx)
        out = {}
        for name in self.names:
            width = max(ctx.signal(f"{name}#{i}").shape[0] for i in range(len(self.times)))
            rows = np.zeros((width, ctx.size))
            chosen = ctx.signal(f"{name}#{k}")
            rows[:chosen.shape[0]] = chosen
            out[name] = rows
        return out
