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

        def fn(seg: int, mode: object, z: Array) -> Array:
            x = z[index]
            y = assembly.signal(measure, seg, ()) @ z
            u = assembly.signal(command, seg, ()) @ z
            return Ad @ x + Bd @ u + L @ (y - C @ x)
        return [Sampler(index, fn, d.sample_time)]
