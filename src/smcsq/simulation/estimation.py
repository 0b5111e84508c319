"""A controller's estimator from the scenario (issue 26): its model and noise
intensities from the disturbance models (:func:`noise_model`), and its design
(:func:`design_estimator`; the mathematics in :mod:`smcsq.control.estimation`).

Process noise (``G``, ``Q_w``, PSDs):

* a ``white_noise`` disturbance on a state (``target: state``): ``G = e_i``, its intensity;
* one on an input (``target: input``): ``G = B e_j`` (the design plant's ``B``);
* Dryden gusts: the estimator's model is augmented with the forming filters
  (:func:`smcsq.models.dryden.forming_filters`, driven by white noise of intensity pi),
  entering the plant (``injection: plant``) or the measured and tracked output
  (``injection: output``) as in the simulation;
* ``estimator.process_noise``: ``G = I``, the intensity per state.

Measurement noise (``R_v``, PSDs; ``R_d``, variances per sample of a digital
controller): each sensor's noise, a ``white_noise`` disturbance on what is measured
(``target: sensor``, through the sensor rows), and ``estimator.measurement_noise``. A
held white-noise sample of intensity ``q`` and hold ``t_s`` has variance ``q / t_s``:
that is ``R_d`` (a digital controller reads one sample per period).

Deterministic disturbances (sines, steps) are not noise: the estimator does not model
them.
"""

from __future__ import annotations

import math

import numpy as np

from ..base.errors import InputError, Problem
from ..base.spec import Array, ControllerSpec, WhiteNoise, frozen_array
from ..control.estimation import (
    EstimatorDesign,
    NoiseModel,
    kalman,
    luenberger,
    unobservable_modes,
)
from ..models import dryden
from .blocks import Channel
from .scenario import ScenarioSpec


def sensor_rows(spec: ScenarioSpec) -> Array:
    """The measured rows ``C`` (the identity when every state is measured)."""
    return spec.measurement.C if spec.measurement is not None else np.eye(spec.plant.n)


def noise_model(spec: ScenarioSpec, controller: ControllerSpec, channels: tuple[Channel, ...],
                path: tuple = (), sample_time: float | None = None,
                who: str = "the Kalman filter") -> NoiseModel:
    """The estimator's model and noise (module docstring); :class:`InputError` when it
    has no process noise or a measured row has no noise. ``sample_time``: the period
    of a discrete filter (default: the controller's); the stated intensities of a
    ``kalman`` estimator count."""
    est = controller.estimator
    if est is not None and est.kind != "kalman":
        est = None
    plant = spec.nominal_plant
    n, m = plant.n, plant.m
    C = sensor_rows(spec)
    p = C.shape[0]
    T = sample_time if sample_time is not None else controller.sample_time
    A, B = np.array(plant.A, dtype=float), np.array(plant.B, dtype=float)
    cols: list[Array] = []
    q: list[float] = []
    sources: list[str] = []
    # Gust forming filters (augmented states).
    A_e, B_e, C_e, readout = A, B, C, np.eye(n)
    if spec.gust is not None:
        fu, fw = dryden.forming_filters(spec.gust.parameters)
        by_name = {c.name: c for c in channels}
        blocks = []
        for name, (Ag, Bg, Cg) in (("u_g", fu), ("w_g", fw)):
            ch = by_name[name]
            blocks.append((Ag, Bg, Cg, ch))
        k = sum(b[0].shape[0] for b in blocks)
        A_e = np.zeros((n + k, n + k))
        A_e[:n, :n] = A
        C_e = np.zeros((p, n + k))
        C_e[:, :n] = C
        readout = np.zeros((n, n + k))
        readout[:, :n] = np.eye(n)
        G_gust = np.zeros((n + k, len(blocks)))
        at = n
        for j, (Ag, Bg, Cg, ch) in enumerate(blocks):
            r = Ag.shape[0]
            sl = slice(at, at + r)
            A_e[sl, sl] = Ag
            A_e[:n, sl] = np.outer(ch.plant, Cg[0])
            C_e[:, sl] = C @ np.outer(ch.output, Cg[0])
            readout[:, sl] = np.outer(ch.output, Cg[0])
            G_gust[sl, j] = Bg[:, 0]
            at += r
        B_e = np.vstack([B, np.zeros((k, m))])
        for j in range(len(blocks)):
            cols.append(G_gust[:, j])
            q.append(math.pi)
        sources.append(f"Dryden gust forming filters ({k} states, driven by white noise "
                       "of intensity pi)")
    size = A_e.shape[0]

    def pad(v: Array) -> Array:
        out = np.zeros(size)
        out[:n] = v
        return out

    Rv = np.zeros((p, p))
    Rd = np.zeros((p, p))
    for d in spec.disturbances:
        if not isinstance(d.source, WhiteNoise):
            continue
        src = d.source
        if d.target == "state":
            cols.append(pad(np.eye(n)[d.index]))
            q.append(src.intensity)
            sources.append(f"white noise {d.name} on {plant.state_names[d.index]}'")
        elif d.target == "input":
            cols.append(pad(B[:, d.index]))
            q.append(src.intensity)
            sources.append(f"white noise {d.name} on input {plant.input_names[d.index]}")
        else:
            c = C[:, d.index]
            Rv += src.intensity * np.outer(c, c)
            Rd += src.intensity / src.sample_time * np.outer(c, c)
            sources.append(f"sensor noise {d.name} on {plant.state_names[d.index]}")
    meas = spec.measurement
    if meas is not None:
        for i, name in enumerate(meas.names):
            if meas.noise_intensity[i] > 0:
                Rv[i, i] += meas.noise_intensity[i]
                Rd[i, i] += meas.noise_intensity[i] / meas.noise_sample_time[i]
                sources.append(f"sensor {name} noise")
    if est is not None and est.process_noise:
        for i, v in enumerate(est.process_noise):
            if v > 0:
                cols.append(pad(np.eye(n)[i]))
                q.append(v)
        sources.append("estimator.process_noise")
    if est is not None and est.measurement_noise:
        for i, v in enumerate(est.measurement_noise):
            Rv[i, i] += v
            if T is not None:
                Rd[i, i] += v / T
        sources.append("estimator.measurement_noise")
    problems: list[Problem] = []
    if not q or max(q) <= 0:
        problems.append(Problem(
            f"{who} needs a process-noise model, and the scenario has none: no "
            "gust, no white_noise disturbance on a state or an input; add one, or state "
            "the intensities per state with estimator.process_noise: [...]", path))
    lam = np.linalg.eigvalsh(Rv) if p else np.zeros(0)
    if p and not lam.min() > 1e-12 * max(1.0, float(np.abs(lam).max())):
        names = spec.measurement.names if spec.measurement is not None else \
            spec.plant.state_names
        quiet = [names[i] for i in range(p) if Rv[i, i] <= 0]
        verb = "has" if len(quiet) == 1 else "have"
        which = f"{', '.join(quiet)} {verb} none" if quiet else "the intensities are singular"
        problems.append(Problem(
            f"{who} needs noise on every measured output (a positive definite "
            f"measurement-noise intensity); {which}: give each sensor a noise, or state "
            "the intensities with estimator.measurement_noise: [...]", path))
    if problems:
        raise InputError(problems)
    G = np.array(cols).T.reshape(size, len(cols))
    return NoiseModel(A=frozen_array(A_e), B=frozen_array(B_e), G=frozen_array(G),
                      Qw=frozen_array(np.diag(q)), C=frozen_array(C_e), Rv=frozen_array(Rv),
                      Rd=frozen_array(Rd) if T is not None else None,
                      readout=frozen_array(readout), n=n, sources=tuple(sources))


def observability_problem(spec: ScenarioSpec, path: tuple) -> Problem | None:
    """The design plant's modes the sensors do not observe (every mode must be seen)."""
    plant = spec.nominal_plant
    bad = unobservable_modes(np.asarray(plant.A), sensor_rows(spec))
    if not bad:
        return None
    modes = sorted({complex(round(b.real, 6), round(b.imag, 6)) for b in bad},
                   key=lambda c: (c.real, c.imag))
    names = (spec.measurement.names if spec.measurement is not None
             else spec.plant.state_names)
    return Problem(
        f"the sensors ({', '.join(names)}) do not observe the mode(s) at {modes} of the "
        "design plant, so no estimator can recover the state; measure another state (or "
        "a combination that sees those modes)", path)


def design_estimator(spec: ScenarioSpec, controller: ControllerSpec,
                     channels: tuple[Channel, ...], path: tuple = ()
                     ) -> EstimatorDesign | None:
    """The controller's estimator (``None`` when it has none)."""
    est = controller.estimator
    if est is None:
        return None
    if est.kind == "luenberger":
        plant = spec.nominal_plant
        return luenberger(np.asarray(plant.A), np.asarray(plant.B), sensor_rows(spec),
                          est.poles, controller.sample_time, (*path, "poles"))
    return kalman(noise_model(spec, controller, channels, path), controller.sample_time,
                  path)


def design_detector_of(spec: ScenarioSpec, controller: ControllerSpec,
                       channels: tuple[Channel, ...], path: tuple = ()):
    """The failure detector of ``controller``'s ``reconfigure: {detect: ...}``
    (:mod:`smcsq.control.detection`): its filters on the estimator's model, the noise
    as for a Kalman filter sampled at the detector's period."""
    from ..control.detection import design_detector

    r = controller.reconfigure
    assert r is not None and r.detect is not None
    det = r.detect
    model = noise_model(spec, controller, channels, path, sample_time=det.sample_time,
                        who="the failure detector")
    return design_detector(model, det.inputs, det.sample_time, det.false_alarm_rate, path)
