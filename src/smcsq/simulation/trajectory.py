"""One controller's run: the loop state at the output grid, and the signals read off it.

Every recorded signal is a linear map of the loop state once the segment and mode are
fixed (:mod:`smcsq.simulation.blocks`), so a run keeps only the state samples ``z`` and computes a
signal the first time it is asked for: one matrix product per distinct (segment, mode)
group, a column gather where the signal is a plain selection of states, and no work at
all where two signals are the same map (``y`` is ``x`` without output disturbances,
``u_law``, ``u_cmd`` and ``u_applied`` coincide without a filter or actuators). A
metrics-only run (a sweep point, a Monte Carlo realisation) therefore never forms the
signals it does not need.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import ClassVar

import numpy as np

from ..base.spec import Array

Rows = Callable[[int, Hashable], dict[str, Array]]


class Readout:
    """Signals of ``z`` (N, Z) whose samples fall into (segment, mode) groups."""

    def __init__(self, z: Array, groups: list[tuple[tuple[int, Hashable], Array | None]],
                 rows: Rows):
        self.z = z
        self.groups = groups  # ((segment, mode), sample indices or None for all)
        self.rows = rows
        self._done: list[tuple[list[Array], Array]] = []  # rows per group -> values

    def __getstate__(self) -> dict[str, object]:
        """Pickled with its read-out maps as a table (``rows`` is a closure over the
        loop's assembly) and the signals computed so far: a stacked product
        (:meth:`prefetch`) and a single one may differ in the last bit, and a copy must
        read the same numbers (smcsq.plots.painter draws from one)."""
        table = {key: self.rows(*key) for key, _ in self.groups}
        return {**vars(self), "rows": _Table(table)}

    def _rows_of(self, name: str) -> list[Array] | None:
        out = []
        for key, _ in self.groups:
            rows = self.rows(*key).get(name)
            if rows is None:
                return None
            out.append(rows)
        return out

    def signal(self, name: str, minus: str | None = None) -> Array | None:
        """``name`` (minus ``minus``) at every sample, (N, k); None if absent."""
        rows = self._rows_of(name)
        if rows is None:
            return None
        if minus is not None:
            other = self._rows_of(minus)
            assert other is not None
            rows = [a - b for a, b in zip(rows, other, strict=True)]
        return self.evaluate(rows)

    def _known(self, rows: list[Array]) -> Array | None:
        for known, values in self._done:
            if len(known) == len(rows) and all(
                    a.shape == b.shape and np.array_equal(a, b)
                    for a, b in zip(known, rows, strict=True)):
                return values
        return None

    def evaluate(self, rows: list[Array]) -> Array:
        values = self._known(rows)
        if values is None:
            values = self._compute(rows)
            self._done.append((rows, values))
        return values

    def prefetch(self, wanted: list[tuple[str, str | None]]) -> None:
        """Compute the signals ``wanted`` (``(name, minus)`` pairs, as :meth:`signal`
        takes them) that are not known yet with one product per group: their rows are
        stacked, and each signal is a column block of the result (time-major, so
        reductions over time still run along contiguous memory)."""
        todo: list[list[Array]] = []
        for name, minus in wanted:
            rows = self._rows_of(name)
            if rows is None:
                continue
            if minus is not None:
                other = self._rows_of(minus)
                assert other is not None
                rows = [a - b for a, b in zip(rows, other, strict=True)]
            if rows[0].shape[0] and self._known(rows) is None and not any(
                    len(r) == len(rows) and all(np.array_equal(a, b) for a, b in
                                                zip(r, rows, strict=True)) for r in todo):
                todo.append(rows)
        if len(todo) < 2:
            return
        stacked = [np.vstack([rows[g] for rows in todo]) for g in range(len(self.groups))]
        values = self._compute(stacked, gather=False)
        start = 0
        for rows in todo:
            k = rows[0].shape[0]
            self._done.append((rows, values[:, start:start + k]))
            start += k

    def _compute(self, rows: list[Array], gather: bool = True) -> Array:
        z = self.z
        k = rows[0].shape[0]
        if len(rows) == 1:
            return _apply(rows[0], z, gather)
        out = np.empty((k, z.shape[0])).T
        for (_, idx), r in zip(self.groups, rows, strict=True):
            out[idx] = _apply(r, z[idx], gather)
        return out


class _Table:
    """Read-out maps by (segment, mode), as :class:`Readout` looks them up (picklable)."""

    def __init__(self, table: dict[tuple[int, Hashable], dict[str, Array]]) -> None:
        self.table = table

    def __call__(self, segment: int, mode: Hashable) -> dict[str, Array]:
        return self.table[(segment, mode)]


# Up to this many loop states a product is faster than numpy's column gather, even for
# rows that only pick states (measured, 30,001 samples: 8 of 13 states 0.18 against
# 0.68 ms, 8 of 48 0.69 against 1.65 ms; at 128 states the gather wins, 1.2 against
# 2.9 ms). Picking by product gives the picked samples bit for bit, but for a -0.0,
# which reads as +0.0: every other term is a signed zero, the samples being finite (a
# run ends before its first non-finite watched sample; a state that is not watched and
# overflows a sample earlier reaches the plant at the next one, and turns every other
# read-out -- y - x_ref, u, s, all products -- into NaN at that sample anyway).
_GATHER_FROM = 64


def _apply(rows: Array, z: Array, gather: bool = True) -> Array:
    """``z @ rows.T``: a column gather when every row picks one state with weight 1
    (and ``gather``, and the loop has at least ``_GATHER_FROM`` states), else one product
    laid out time-major per signal row (reductions over time then run along contiguous
    memory)."""
    if gather and z.shape[1] >= _GATHER_FROM and rows.shape[0]:
        nonzero = rows != 0
        if np.all(nonzero.sum(axis=1) == 1) and np.all(rows[nonzero] == 1.0):
            return z[:, np.argmax(nonzero, axis=1)]
    return (rows @ z.T).T


class Trajectory:
    """Sampled signals of one controller's run (rows are the output grid).

    ``y`` is the plant output that is tracked (``x`` plus output disturbances),
    ``u_law`` the law's output, ``u_cmd`` the controller command (after the optional
    low-pass filter), ``u_applied`` what reaches the plant, ``s`` the sliding variable
    (None for a law without one), ``channels`` the disturbance signals by name. A
    diverged run stops at ``divergence_time``: its arrays end at the last finite sample
    before it. Signals are computed from the state samples on first use (module
    docstring).
    """

    _SIGNALS = ("x", "y", "x_ref", "xdot_ref", "u_law", "u_cmd", "u_applied", "s")

    def __init__(self, controller: str, t: Array, readout: Readout, *, diverged: bool,
                 divergence_time: float | None, path: str, step: float, switches: int = 0,
                 divergence_state: str | None = None,
                 events: tuple[tuple[float, str], ...] = (),
                 channel_names: tuple[str, ...] = (), alpha_airspeed: float | None = None,
                 divergence_reason: str | None = None, channel_units: tuple[str, ...] = ()):
        self.controller = controller
        self.t = t
        self.readout = readout
        self.diverged = diverged
        self.divergence_time = divergence_time
        self.path = path
        self.step = step
        self.switches = switches
        self.divergence_state = divergence_state
        # Instants worth marking in figures: (time [s], label), e.g. an actuator failure.
        self.events = events
        self.channel_names = channel_names
        self.channel_units = channel_units  # one per name (figures' axis labels)
        self.alpha_airspeed = alpha_airspeed
        # Why the run stopped, when not by the divergence threshold (a nonlinear plant
        # leaving its data range, smcsq.simulation.nonlinear: "left the data range at t = 0.815 s:
        # throttle = 1.00053 > 1").
        self.divergence_reason = divergence_reason
        # Why a run the divergence check passed counts as diverged: a metric that is not
        # finite (smcsq.simulation.runner: "not resolved: ...").
        self.unresolved: str | None = None
        self._cache: dict[str, object] = {}

    def at(self, index: Array) -> Trajectory:
        """The same run at the samples ``index`` (increasing): its signals are read off
        those state samples only (a time series written every k-th sample)."""
        groups = []
        for key, members in self.readout.groups:
            if members is None:
                groups.append((key, None))
                continue
            inside = np.isin(index, members)
            groups.append((key, np.flatnonzero(inside)))
        if len(groups) > 1:
            groups = [(k, g) for k, g in groups if g is None or g.size]
        if len(groups) == 1:
            groups = [(groups[0][0], None)]
        sub = Trajectory(self.controller, self.t[index],
                         Readout(self.readout.z[index], groups, self.readout.rows),
                         diverged=self.diverged, divergence_time=self.divergence_time,
                         path=self.path, step=self.step, switches=self.switches,
                         divergence_state=self.divergence_state, events=self.events,
                         channel_names=self.channel_names, channel_units=self.channel_units,
                         alpha_airspeed=self.alpha_airspeed)
        return sub

    def width(self, name: str) -> int | None:
        """The number of columns of signal ``name`` (None if the run has none), without
        forming it."""
        rows = self.readout._rows_of(name)
        return None if rows is None else int(rows[0].shape[0])

    def same_signal(self, a: str, b: str) -> bool:
        """Signals ``a`` and ``b`` are the same map of the state (no product needed)."""
        ra, rb = self.readout._rows_of(a), self.readout._rows_of(b)
        if ra is None or rb is None:
            return ra is rb
        return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(ra, rb,
                                                                              strict=True))

    _PAIRS: ClassVar[dict[str, tuple[str, str]]] = {"error": ("y", "x_ref")}

    def prefetch(self, names: tuple[str, ...]) -> None:
        """Compute the signals ``names`` (properties of this class: ``x``, ``error``,
        ...) together, with one product per (segment, mode) group instead of one per
        signal (:meth:`Readout.prefetch`)."""
        pairs = [self._PAIRS.get(n, (n, None)) for n in names]
        self.readout.prefetch([p for p in pairs if self._key(*p) not in self._cache])

    @staticmethod
    def _key(name: str, minus: str | None) -> str:
        return name if minus is None else f"{name}-{minus}"

    def _get(self, name: str, minus: str | None = None) -> Array | None:
        key = self._key(name, minus)
        if key not in self._cache:
            self._cache[key] = self.readout.signal(name, minus)
        return self._cache[key]  # type: ignore[return-value]

    @property
    def x(self) -> Array:
        return self._get("x")  # type: ignore[return-value]

    @property
    def y(self) -> Array:
        return self._get("y")  # type: ignore[return-value]

    @property
    def x_ref(self) -> Array:
        return self._get("x_ref")  # type: ignore[return-value]

    @property
    def xdot_ref(self) -> Array:
        return self._get("xdot_ref")  # type: ignore[return-value]

    @property
    def u_law(self) -> Array:
        return self._get("u_law")  # type: ignore[return-value]

    @property
    def u_cmd(self) -> Array:
        return self._get("u_cmd")  # type: ignore[return-value]

    @property
    def u_applied(self) -> Array:
        return self._get("u_applied")  # type: ignore[return-value]

    @property
    def s(self) -> Array | None:
        return self._get("s")

    @property
    def error(self) -> Array:
        """``y - x_ref`` (one product, not two)."""
        return self._get("y", "x_ref")  # type: ignore[return-value]

    @property
    def channels(self) -> dict[str, Array]:
        if "channels" not in self._cache:
            values = self.readout.signal("channels")
            out = {name: values[:, i] for i, name in enumerate(self.channel_names)} if (
                values is not None) else {}
            if self.alpha_airspeed is not None and "w_g" in out:
                out["alpha_g"] = out["w_g"] / self.alpha_airspeed
            self._cache["channels"] = out
        return self._cache["channels"]  # type: ignore[return-value]
