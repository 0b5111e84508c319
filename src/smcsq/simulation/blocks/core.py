"""Blocks and the assembler that wires them by signal name into a
:class:`~smcsq.simulation.engine.HybridSystem`.

A *signal* is a stack of rows, each a linear map of the loop state ``z`` once the
segment (between scheduled events) and the mode (the region of every piecewise-affine
block) are fixed: ``value = rows @ z``. A :class:`Block` declares

* the states it owns (``n_states``; the assembler gives it ``offset``),
* the signals it reads to form its outputs (``reads``, written by earlier blocks: the
  block list is in signal-flow order) and the signals it writes (``writes``),
* its outputs' rows (:meth:`Block.outputs`) and its states' derivative rows
  (:meth:`Block.derivative`, which may read any signal, also later ones such as the
  plant reading ``u_applied``),
* for a piecewise-affine element: its local mode (:meth:`Block.mode`) and the affine
  guards that stay >= 0 while the state is in that mode's region (:meth:`Block.guards`),
* scheduled event times and the reset rows of its states there (:meth:`Block.reset`),
* boundary actions for the engine (samplers, delay lines: :meth:`Block.actions`).

The assembler's mode is the tuple of the modal blocks' local modes (``None`` when no
block is modal). A block's outputs depend only on the modes of the modal blocks it is
fed by, which lets :meth:`Assembly.mode_of` judge the modes one block at a time in
signal-flow order.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from ...base.spec import Array
from ..engine import Action, HybridSystem, Mode


def region(value: float, lo: float, hi: float) -> int:
    """-1 below ``lo``, 1 above ``hi``, 0 in between."""
    if value < lo:
        return -1
    if value > hi:
        return 1
    return 0


@dataclass(frozen=True)
class Deferred:
    """A derivative row given as ``row @ M``: the rate of the signal ``row . z`` (an
    ideal rate limiter that tracks its command moves exactly as fast as the command)."""

    index: int  # local state index
    row: Array


class Block:
    """One element of the closed loop (see the module docstring)."""

    n_states: int = 0
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    modal: bool = False
    # A modal block whose mode is a function of these signals alone, which only samplers
    # move (it has no guards): the engine may then step a batch of realisations together
    # and judge a realisation's mode only where they moved (HybridSystem.mode_rows).
    # None: the mode may depend on any state.
    mode_reads: tuple[str, ...] | None = None
    offset: int = 0
    slot: int = -1  # position of this block's entry in the mode tuple

    @property
    def states(self) -> slice:
        return slice(self.offset, self.offset + self.n_states)

    def identity(self, ctx: Context) -> Array:
        """Rows reading this block's own states, (n_states, Z)."""
        rows = np.zeros((self.n_states, ctx.size))
        rows[:, self.states] = np.eye(self.n_states)
        return rows

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {}

    def derivative(self, ctx: Context) -> Array | None:
        """Derivative rows of the block's states (None: zero)."""
        return None

    def deferred(self, ctx: Context) -> list[Deferred]:
        return []

    def events(self) -> tuple[float, ...]:
        return ()

    def reset(self, ctx: Context, time: float, R: Array) -> None:
        """Write the rows of ``R`` (``z+ = R z-``) for this block's states at ``time``;
        ``ctx`` is the segment ending there, in the mode at the event."""

    def initial(self, z: Array) -> None:
        """Set this block's initial states in ``z``."""

    def mode(self, ctx: Context, z: Array, previous: Hashable | None) -> Hashable:
        raise NotImplementedError

    def refine(self, ctx: Context, z: Array) -> Hashable | None:
        """A corrected local mode once every mode is known (None: no change)."""
        return None

    def guards(self, ctx: Context) -> list[Array]:
        return []

    def actions(self, assembly: Assembly) -> list[Action]:
        return []


class Context:
    """What a block sees for one segment and (possibly partial) mode tuple."""

    __slots__ = ("assembly", "modes", "seg")

    def __init__(self, assembly: Assembly, seg: int, modes: tuple):
        self.assembly = assembly
        self.seg = seg
        self.modes = modes

    @property
    def size(self) -> int:
        return self.assembly.size

    @property
    def seg_start(self) -> float:
        """Start time of the segment."""
        return self.assembly.segment_starts[self.seg]

    def signal(self, name: str) -> Array:
        return self.assembly.signal(name, self.seg, self.modes)

    def mode(self, block: Block) -> Hashable:
        return self.modes[block.slot]

    def unit(self, index: int, scale: float = 1.0) -> Array:
        row = np.zeros(self.size)
        row[index] = scale
        return row

    def constant(self, value: float) -> Array:
        """The row of a constant ``value`` (through the exosystem's constant state)."""
        return self.unit(self.assembly.one, value)

    def matrix(self) -> Array:
        return self.assembly.matrix(self.seg, self.modes)


def interval_rows(row: Array, lo: float, hi: float, where: int, one: Array) -> list[Array]:
    """Rows whose values stay >= 0 while ``row . z`` is in region ``where`` of
    ``[lo, hi]`` (``one`` is the row of the constant 1)."""
    if where > 0:
        return [row - hi * one]
    if where < 0:
        return [lo * one - row]
    out = []
    if math.isfinite(lo):
        out.append(row - lo * one)
    if math.isfinite(hi):
        out.append(hi * one - row)
    return out


class Assembly:
    """Blocks wired by signal name; evaluates signals, matrices, modes, guards and
    resets for the engine, caching each per segment and mode."""

    def __init__(self, blocks: Sequence[Block], one: str = "one",
                 state_order: Sequence[Block] | None = None):
        """``blocks`` in signal-flow order; ``state_order`` (a permutation of them) lays
        out their states in ``z`` (default: the same order)."""
        self.blocks = tuple(blocks)
        self.writer: dict[str, Block] = {}
        modal: list[Block] = []
        for b in self.blocks:
            missing = [r for r in b.reads if r not in self.writer]
            if missing:
                raise ValueError(f"{type(b).__name__} reads {missing}, which no earlier block "
                                 "writes")
            for w in b.writes:
                if w in self.writer:
                    raise ValueError(f"signal {w!r} is written by two blocks")
                self.writer[w] = b
            if b.modal:
                b.slot = len(modal)
                modal.append(b)
        order = self.blocks if state_order is None else tuple(state_order)
        if sorted(map(id, order)) != sorted(map(id, self.blocks)):
            raise ValueError("state_order must list every block once")
        offset = 0
        for b in order:
            b.offset = offset
            offset += b.n_states
        self.size = offset
        self.modal_blocks = tuple(modal)
        self.depends: dict[int, tuple[int, ...]] = {}
        for b in self.blocks:
            self.depends[id(b)] = self._modal_inputs(b)
        one_block = self.writer[one]
        self.one = one_block.offset  # the constant state (index 0 of the exosystem)
        times = sorted({t for b in self.blocks for t in b.events() if t > 0})
        self.event_times = tuple(times)
        self.segment_starts = (0.0, *times)
        self._outputs: dict[tuple, dict[str, Array]] = {}
        self._matrices: dict[tuple, Array] = {}
        self._guards: dict[tuple, Array] = {}
        self._resets: dict[tuple, Array] = {}
        self._signals: dict[tuple, dict[str, Array]] = {}

    # --- signals --------------------------------------------------------------------------
    def _modal_inputs(self, block: Block) -> tuple[int, ...]:
        """Slots of the modal blocks whose modes ``block``'s outputs depend on."""
        slots: set[int] = set()
        for r in block.reads:
            slots.update(self.depends[id(self.writer[r])])
        if block.modal:
            slots.add(block.slot)
        return tuple(sorted(slots))

    def signal(self, name: str, seg: int, modes: tuple) -> Array:
        block = self.writer[name]
        key = (id(block), seg, tuple(modes[s] for s in self.depends[id(block)]))
        out = self._outputs.get(key)
        if out is None:
            out = self._outputs[key] = block.outputs(Context(self, seg, modes))
        return out[name]

    def depends_on_modes(self, name: str) -> bool:
        return bool(self.depends[id(self.writer[name])])

    def _full(self, mode: Mode) -> tuple:
        return () if mode is None else mode  # type: ignore[return-value]

    def signals(self, seg: int, mode: Mode) -> dict[str, Array]:
        """Every signal's rows in ``(seg, mode)``."""
        key = (seg, mode)
        out = self._signals.get(key)
        if out is None:
            modes = self._full(mode)
            out = self._signals[key] = {name: self.signal(name, seg, modes)
                                        for name in self.writer}
        return out

    # --- dynamics -------------------------------------------------------------------------
    def matrix(self, seg: int, mode: Mode) -> Array:
        key = (seg, mode)
        M = self._matrices.get(key)
        if M is not None:
            return M
        ctx = Context(self, seg, self._full(mode))
        M = np.zeros((self.size, self.size))
        later: list[tuple[Block, Deferred]] = []
        for b in self.blocks:
            if not b.n_states:
                continue
            rows = b.derivative(ctx)
            if rows is not None:
                M[b.states] = rows
            later += [(b, d) for d in b.deferred(ctx)]
        for b, d in later:  # a deferred row reads only rows set above
            M[b.offset + d.index] = d.row @ M
        self._matrices[key] = M
        return M

    # --- modes and guards -----------------------------------------------------------------
    def mode_of(self, seg: int, z: Array, previous: Mode | None) -> Mode:
        if not self.modal_blocks:
            return None
        prev = self._full(previous) if previous is not None else None
        modes: list[Hashable] = [None] * len(self.modal_blocks)
        for b in self.modal_blocks:
            ctx = Context(self, seg, tuple(modes))
            modes[b.slot] = b.mode(ctx, z, None if prev is None else prev[b.slot])
        changed = True
        while changed:
            changed = False
            for b in self.modal_blocks:
                better = b.refine(Context(self, seg, tuple(modes)), z)
                if better is not None and better != modes[b.slot]:
                    modes[b.slot] = better
                    changed = True
        return tuple(modes)

    def guard_rows(self, seg: int, mode: Mode) -> Array:
        key = (seg, mode)
        G = self._guards.get(key)
        if G is None:
            ctx = Context(self, seg, self._full(mode))
            rows = [r for b in self.modal_blocks for r in b.guards(ctx)]
            G = self._guards[key] = np.array(rows).reshape(len(rows), self.size)
        return G

    def guard(self, seg: int, mode: Mode, z: Array) -> float:
        G = self.guard_rows(seg, mode)
        return float((G @ z).min()) if G.shape[0] else math.inf

    # --- events ---------------------------------------------------------------------------
    def reset(self, event: int, mode: Mode) -> Array:
        key = (event, mode)
        R = self._resets.get(key)
        if R is None:
            R = np.eye(self.size)
            time = self.event_times[event]
            ctx = Context(self, event, self._full(mode))
            for b in self.blocks:
                if time in b.events():
                    b.reset(ctx, time, R)
            self._resets[key] = R
        return R

    def initial(self) -> Array:
        z = np.zeros(self.size)
        for b in self.blocks:
            b.initial(z)
        return z

    def system(self, *, watch: Array, exo_index: Array | None = None,
               exo_slope_index: Array | None = None, exo_foh: Array | None = None
               ) -> HybridSystem:
        modal = bool(self.modal_blocks)
        empty = np.zeros(0, dtype=int)
        actions = tuple(a for b in self.blocks for a in b.actions(self))
        sampled = modal and all(b.mode_reads is not None for b in self.modal_blocks)
        reads = tuple(r for b in self.modal_blocks for r in (b.mode_reads or ()))

        def mode_rows(seg: int) -> Array:
            return np.vstack([self.signal(r, seg, ()) for r in reads])

        return HybridSystem(
            n=self.size, event_times=self.event_times,
            mode_rows=mode_rows if sampled else None,
            matrix=self.matrix, reset=self.reset,
            mode_of=self.mode_of if modal else None, guard=self.guard if modal else None,
            exo_index=empty if exo_index is None else exo_index,
            exo_slope_index=empty if exo_slope_index is None else exo_slope_index,
            exo_foh=np.zeros(0, dtype=bool) if exo_foh is None else exo_foh,
            actions=actions, watch=watch)
