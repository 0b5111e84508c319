"""What the controller measures, and its state estimator (issue 26)::

    y_sens = C y_meas + v                   Measurement (the sensors' rows, their noise)
    y_full = C^T y_sens                     FullState (every state measured once, no
                                            estimator: the rows put back in state order)
    x_e'   = A x_e + B u_cmd + L (y - C x_e)          Estimator (continuous)
    x_e[k+1] = Ad x_e[k] + Bd u_cmd[k] + L (y[k] - C x_e[k])   DiscreteEstimator and
                                            EstimatorUpdate (digital, every T)
    x_hat  = the plant's part of x_e        (estimation error x - x_hat: a metric)
    y_hat  = readout x_e                    what the law feeds back
    innovation = y - C x_e

The estimator reads the command ``u_cmd`` (what the controller sends; it is not told
about the actuators) and the measurement ``y`` after the sensors' delays.
"""

from __future__ import annotations

import numpy as np

from ...base.spec import Array
from ...control.estimation import EstimatorDesign
from ..engine import Action, Sampler
from .core import Assembly, Block, Context


class Measurement(Block):
    """``y_sens = C y_meas + noise``: ``noise`` is a list of (row, random-channel index)."""

    reads = ("y_meas", "rand_channels")
    writes = ("y_sens",)

    def __init__(self, C: Array, noise: tuple[tuple[int, int], ...]):
        self.C = C
        self.noise = noise

    def outputs(self, ctx: Context) -> dict[str, Array]:
        Y = self.C @ ctx.signal("y_meas")
        if self.noise:
            rand = ctx.signal("rand_channels")
            for row, col in self.noise:
                Y[row] = Y[row] + rand[col]
        return {"y_sens": Y}


class FullState(Block):
    """Every state measured once, in the sensors' order: put back in state order."""

    def __init__(self, C: Array, inp: str, out: str = "y_full"):
        self.C = C
        self.reads, self.writes = (inp,), (out,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        return {self.writes[0]: self.C.T @ ctx.signal(self.reads[0])}


class Estimator(Block):
    """The continuous estimator (module docstring); its states start at ``initial``."""

    writes = ("x_hat", "y_hat", "innovation")

    def __init__(self, design: EstimatorDesign, measure: str, n: int, initial: Array,
                 command: str = "u_cmd"):
        self.design = design
        self.n = n
        self.n_states = design.size
        self.command = command
        self.x0 = np.asarray(initial, dtype=float)
        self.reads = (measure,)

    def outputs(self, ctx: Context) -> dict[str, Array]:
        X = self.identity(ctx)
        d = self.design
        return {"x_hat": X[:self.n], "y_hat": d.readout @ X,
                "innovation": ctx.signal(self.reads[0]) - d.C @ X}

    def derivative(self, ctx: Context) -> Array | None:
        d = self.design
        X = self.identity(ctx)
        return (d.A @ X + d.B @ ctx.signal(self.command)
                + d.L @ (ctx.signal(self.reads[0]) - d.C @ X))

    def initial(self, z: Array) -> None:
        z[self.offset:self.offset + self.n] = self.x0


class DiscreteEstimator(Estimator):
    """The digital predictor: states held between samples; :class:`EstimatorUpdate`
    (placed after the law, so that the law samples ``x_e[k]`` first) advances them."""

    def derivative(self, ctx: Context) -> Array | None:
        return None


class EstimatorUpdate(Block):
    """``x_e <- Ad x_e + Bd u_cmd + L (y - C x_e)`` every ``sample_time``, after the
    digital law has sampled (its action runs after the law's)."""

    def __init__(self, estimator: DiscreteEstimator):
        self.estimator = estimator

    def actions(self, assembly: Assembly) -> list[Action]:
        est = self.estimator
        d = est.design
        assert d.Ad is not None and d.Bd is not None and d.sample_time is not None
        Ad, Bd, L, C = d.Ad, d.Bd, d.L, d.C
        index = np.arange(est.offset, est.offset + est.n_states)
        measure, command = est.reads[0], est.command
        # Behind a detector's law switch the command depends on the mode, which the
        # samplers before this one (the detector's alarm) may just have changed: it is
        # judged afresh at the sample, as a delay line judges its signal's.
        modal = assembly.depends_on_modes(command)

        def fn(seg: int, mode: object, z: Array) -> Array:
            x = z[index]
            y = assembly.signal(measure, seg, ()) @ z
            now = assembly.mode_of(seg, z, mode) if modal else ()  # type: ignore[arg-type]
            u = assembly.signal(command, seg, now) @ z
            return Ad @ x + Bd @ u + L @ (y - C @ x)  # z: (n,) or, unmoded, a batch (n, b)
        return [Sampler(index, fn, d.sample_time, batched=not modal)]


class DetectorBank(Block):
    """The failure detector (:mod:`smcsq.control.detection`): one continuous-discrete
    Kalman filter per hypothesis (states flowing ``x_j' = A x_j + B_j u_cmd``), the
    CUSUM statistics and the alarm flag (0: none; ``i``: hypothesis ``i``, sticky), all
    updated every ``sample_time`` by one sampler. The flag holds the isolated input's
    number (1-based; 0: no alarm). ``pending[i - 1]`` is the sliding
    variable of the law that takes over on alarm ``i`` (or None): at the alarm its
    integral is set so that its ``s`` is 0 (a bumpless switch)."""

    writes = ("detector_flag", "cusum")

    def __init__(self, design: object, measure: str, initial: Array,
                 pending: tuple[object, ...] = (), command: str = "u_cmd"):
        from ...control.detection import DetectorDesign

        assert isinstance(design, DetectorDesign)
        self.design = design
        self.k = len(design.candidates)
        self.ne = design.size
        self.n_states = (self.k + 1) * self.ne + self.k + 1
        self.measure, self.command = measure, command
        self.x0 = np.asarray(initial, dtype=float)
        self.pending = pending

    def _filter(self, i: int) -> slice:
        return slice(self.offset + i * self.ne, self.offset + (i + 1) * self.ne)

    @property
    def flag_index(self) -> int:
        return self.offset + self.n_states - 1

    def outputs(self, ctx: Context) -> dict[str, Array]:
        cusum = slice(self.offset + (self.k + 1) * self.ne, self.flag_index)
        G = np.zeros((self.k, ctx.size))
        G[:, cusum] = np.eye(self.k)
        return {"detector_flag": ctx.unit(self.flag_index)[None, :], "cusum": G}

    def derivative(self, ctx: Context) -> Array | None:
        d = self.design
        rows = np.zeros((self.n_states, ctx.size))
        U = ctx.signal(self.command)
        for i in range(self.k + 1):
            X = np.zeros((self.ne, ctx.size))
            X[:, self._filter(i)] = np.eye(self.ne)
            rows[i * self.ne:(i + 1) * self.ne] = d.A @ X + d.B[i] @ U
        return rows

    def initial(self, z: Array) -> None:
        for i in range(self.k + 1):
            z[self._filter(i).start:self._filter(i).start + self.x0.size] = self.x0

    def actions(self, assembly: Assembly) -> list[Action]:
        from ...control.detection import log_likelihood_ratios

        d, k, ne = self.design, self.k, self.ne
        own = np.arange(self.offset, self.offset + self.n_states)
        extra: list[Array] = []
        resets = []
        for sv in self.pending:
            if sv is None:
                resets.append(None)
                continue
            idx = np.arange(sv.offset, sv.offset + sv.n_states)  # type: ignore[attr-defined]
            resets.append((len(own) + sum(e.size for e in extra), idx, sv))
            extra.append(idx)
        index = np.concatenate([own, *extra]) if extra else own
        measure, h, gamma_of = self.measure, d.threshold, self._gamma
        n_f = (k + 1) * ne

        def fn(seg: int, mode: object, z: Array) -> Array:
            """The bank's sample: ``z`` one state (n,) or a batch (n, b)."""
            if z.ndim == 1:
                return fn(seg, mode, z[:, None])[:, 0]
            out = z[index]
            y = assembly.signal(measure, seg, ()) @ z
            nus = []
            for i in range(k + 1):
                x = out[i * ne:(i + 1) * ne]
                nu = y - d.C @ x
                nus.append(nu)
                out[i * ne:(i + 1) * ne] = x + d.gains[i] @ nu
            live = np.flatnonzero(out[n_f + k] == 0)
            if not live.size:
                return out
            g = np.maximum(0.0, out[n_f:n_f + k, live]
                           + log_likelihood_ratios(d, [nu[:, live] for nu in nus]))
            out[n_f:n_f + k, live] = g
            for col in live[g.max(axis=0) >= h]:
                i = int(np.argmax(out[n_f:n_f + k, col])) + 1
                out[n_f + k, col] = float(d.candidates[i - 1] + 1)
                r = resets[i - 1]
                if r is not None:
                    at, idx, sv = r
                    rows = sv.W @ (assembly.signal(sv.reads[0], seg, ())
                                   - assembly.signal(sv.reads[1], seg, ()))
                    out[at:at + idx.size, col] = -(rows @ z[:, col]) / gamma_of(sv)
            return out
        return [Sampler(index, fn, d.sample_time, batched=True)]

    @staticmethod
    def _gamma(sv: object) -> float:
        return float(sv.gamma)  # type: ignore[attr-defined]


class DetectedLawSwitch(Block):
    """After a detected failure: law ``i`` (the one designed for candidate ``i``'s
    input lost, ``candidates[i - 1]``) acts from the alarm on; law 0 before. The mode is
    the detector's flag
    (set only at its samples, so no guard); ``s`` is padded as in
    :class:`~smcsq.simulation.blocks.control.LawSwitch`."""

    modal = True
    mode_reads = ("detector_flag",)

    def __init__(self, laws: int, names: tuple[str, ...], candidates: tuple[int, ...]):
        self.laws = laws
        self.names = names
        # The flag (input number, 0: none) to the law's index (0: the nominal law).
        self.chain = {0: 0, **{j + 1: i + 1 for i, j in enumerate(candidates)}}
        self.reads = (*(f"{name}#{i}" for name in names for i in range(laws)),
                      "detector_flag")
        self.writes = names

    def mode(self, ctx: Context, z: Array, previous: object) -> int:
        return self.chain[round(float(ctx.signal("detector_flag")[0] @ z))]

    def outputs(self, ctx: Context) -> dict[str, Array]:
        k = ctx.mode(self)
        out = {}
        for name in self.names:
            width = max(ctx.signal(f"{name}#{i}").shape[0] for i in range(self.laws))
            rows = np.zeros((width, ctx.size))
            chosen = ctx.signal(f"{name}#{k}")
            rows[:chosen.shape[0]] = chosen
            out[name] = rows
        return out
