"""The simulation core: a :class:`~smcsq.simulation.scenario.ScenarioSpec` in,
trajectories out.

No file I/O here. Each controller is designed once, assembled into a closed loop
(:mod:`smcsq.simulation.blocks`) and integrated by :mod:`smcsq.simulation.engine`; every
controller of a scenario sees the same disturbance realisation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..base.errors import InputError
from ..base.spec import Array, ControllerSpec, Design, Sinusoid, WhiteNoise
from ..base.thresholds import exceeds, inversion_rtol
from ..control.detection import DetectorDesign
from ..control.estimation import EstimatorDesign
from ..control.laws import LawDesign, design_laws
from ..control.reconfigure import believed_effectiveness, failure_onset, redesign
from ..models import dryden
from ..models.plants import Plant
from .blocks import Channel, ClosedLoop, LawStage, build
from .engine import Solution, simulate
from .scenario import ScenarioSpec
from .trajectory import Readout, Trajectory

# An inverted matrix with a larger 2-norm condition number gets a warning.
CONDITION_WARNING = 1e8


@dataclass
class Prepared:
    """Designed controllers and their closed loops for one scenario."""

    spec: ScenarioSpec
    designs: dict[str, LawDesign]
    loops: dict[str, ClosedLoop]
    channels: tuple[Channel, ...]
    step: float
    warnings: list[str] = field(default_factory=list)
    # Laws that take over after a reconfiguration, per controller.
    stages: dict[str, tuple[LawStage, ...]] = field(default_factory=dict)
    # Instants worth marking (failures, law switches), per controller.
    events: dict[str, tuple[tuple[float, str], ...]] = field(default_factory=dict)
    # Each controller's state estimator (issue 26), where it has one.
    estimators: dict[str, EstimatorDesign] = field(default_factory=dict)
    # Each controller's failure detector (reconfigure: {detect: ...}), where it has one.
    detectors: dict[str, DetectorDesign] = field(default_factory=dict)


def disturbance_channels(spec: ScenarioSpec) -> tuple[Channel, ...]:
    """Where each disturbance enters (design notes section 4)."""
    plant = spec.plant
    n = plant.n
    zero = np.zeros(n)
    out: list[Channel] = []
    if spec.gust is not None:
        air = plant.airdata
        assert air is not None
        V0 = spec.gust.parameters.airspeed  # the airspeed the gust model was built for
        A = plant.A
        if spec.gust.injection == "output":
            # dV = -u_g, dalpha = -w_g / V: V_t += dV, gamma_fp -= dalpha.
            out_u = zero.copy()
            out_u[air.airspeed] = -1.0
            out_w = zero.copy()
            out_w[air.flight_path] = 1.0 / V0
            out.append(Channel("u_g", zero, out_u, zero, unit="ft/s"))
            out.append(Channel("w_g", zero, out_w, zero, unit="ft/s"))
        elif air.gust_inputs is not None:
            # The plant's own gust response (the linearisation of a nonlinear plant).
            out.append(Channel("u_g", air.gust_inputs[:, 0].copy(), zero, zero, unit="ft/s"))
            out.append(Channel("w_g", air.gust_inputs[:, 1].copy(), zero, zero, unit="ft/s"))
            if spec.gust.lateral:
                out.append(Channel("v_g", air.gust_inputs[:, 2].copy(), zero, zero,
                                   unit="ft/s"))
        else:
            # xdot += A[:, V_t] dV + A[:, theta] dalpha (theta column = alpha derivatives).
            out.append(Channel("u_g", -A[:, air.airspeed], zero, zero, unit="ft/s"))
            out.append(Channel("w_g", -A[:, air.pitch] / V0, zero, zero, unit="ft/s"))
    for d in spec.disturbances:
        vec = np.zeros(n)
        if d.target == "input":
            vec = plant.B[:, d.index].copy()
            unit = plant.input_units[d.index]
        else:
            vec[d.index] = 1.0
            unit = plant.state_units[d.index]
        plant_v, sensor_v = (vec, zero) if d.target in ("input", "state") else (zero, vec)
        if isinstance(d.source, Sinusoid):
            out.append(Channel(d.name, plant_v, zero, sensor_v, signal=d.source.signal, unit=unit))
        else:
            out.append(Channel(d.name, plant_v, zero, sensor_v, foh=False, unit=unit))
    meas = spec.measurement
    if meas is not None:  # each noisy sensor's own noise (blocks.estimation.Measurement)
        for name, q in zip(meas.names, meas.noise_intensity, strict=True):
            if q > 0:
                out.append(Channel(f"{name}_noise", zero, zero, zero, foh=False))
    return tuple(out)


def _design_key(design: Design) -> tuple[bytes, bytes, float]:
    return design.Q.tobytes(), design.R.tobytes(), design.gamma


def design_controllers(spec: ScenarioSpec) -> tuple[dict[str, LawDesign], list[str]]:
    """Each controller's law designed on the nominal plant with its Q, R and gamma
    (controllers sharing a design share one LQR solution), keyed by controller name,
    and the warnings about ill-conditioned inversions."""
    groups: dict[tuple, tuple[Design, list[ControllerSpec]]] = {}
    for c in spec.controllers:
        d = spec.controller_design(c)
        groups.setdefault(_design_key(d), (d, []))[1].append(c)
    designs: dict[str, LawDesign] = {}
    warnings: list[str] = []
    for key, (design, members) in groups.items():
        laws = design_laws(spec.nominal_plant, design, [c.law for c in members])
        for c in members:
            designs[c.name] = laws[c.law]
        own = key != _design_key(spec.design)
        for law, d in laws.items():
            # The computed condition number carries rounding of about eps * itself.
            if exceeds(d.condition_number, CONDITION_WARNING, inversion_rtol(CONDITION_WARNING)):
                who = ", ".join(c.name for c in members if c.law == law) if own else law
                warnings.append(f"{who}: the inverted matrix has condition number "
                                f"{d.condition_number:.3g}; expect a loss of about "
                                f"{np.log10(d.condition_number):.0f} digits in its gains")
    return designs, warnings


def prepare(spec: ScenarioSpec,
            designs: tuple[dict[str, LawDesign], list[str]] | None = None) -> Prepared:
    """Design every controller once and build its closed loop.

    ``designs`` (the output of :func:`design_controllers`) reuses laws already designed
    on the nominal plant, for instance for each drawn plant of an uncertain scenario."""
    designs, design_warnings = designs if designs is not None else design_controllers(spec)
    stages = reconfiguration_stages(spec)
    channels = disturbance_channels(spec)
    step = spec.simulation.internal_step
    loops: dict[str, ClosedLoop] = {}
    warnings: list[str] = []
    events: dict[str, tuple[tuple[float, str], ...]] = {}
    failures = failure_events(spec)
    estimators: dict[str, EstimatorDesign] = {}
    detectors: dict[str, DetectorDesign] = {}
    for i, c in enumerate(spec.controllers):
        later = stages.get(c.name, ())
        if c.estimator is not None:
            from .estimation import design_estimator

            est = design_estimator(spec, c, channels, ("controllers", i, "estimator"))
            assert est is not None
            estimators[c.name] = est
        if c.reconfigure is not None and c.reconfigure.detect is not None:
            from .estimation import design_detector_of

            detectors[c.name] = design_detector_of(
                spec, c, channels, ("controllers", i, "reconfigure", "detect"))
        loop = build(spec.plant, designs[c.name], c, spec.references, spec.x0, spec.actuators,
                     channels, gamma=spec.controller_design(c).gamma,
                     sensor_delays=spec.sensor_delays, later_laws=later,
                     measurement=spec.measurement, estimator=estimators.get(c.name),
                     detector=detectors.get(c.name))
        if spec.nonlinear is not None:  # the nonlinear plant about its trim
            if spec.nonlinear.axes == "all":  # the six-degree-of-freedom aircraft
                from .nonlinear6 import closed_loop6 as closed_loop
            else:
                from .nonlinear import closed_loop

            loop = closed_loop(loop, spec)
        loops[c.name] = loop
        events[c.name] = failures + tuple((st.start, f"{c.name}: law switched")
                                          for st in later if c.name not in detectors)
        for law in (designs[c.name], *(st.law for st in later)):
            warnings.extend(_step_warnings(spec, c, law, step))
    warnings.extend(design_warnings)
    from .checks import authority_warnings, gain_warnings, reference_warnings

    warnings.extend(reference_warnings(spec))
    warnings.extend(gain_warnings(spec, designs))
    warnings.extend(authority_warnings(spec, designs))
    return Prepared(spec=spec, designs=designs, loops=loops, channels=channels, step=step,
                    warnings=warnings, stages=stages, events=events, estimators=estimators,
                    detectors=detectors)


def reconfiguration_stages(spec: ScenarioSpec) -> dict[str, tuple[LawStage, ...]]:
    """The law each reconfiguring controller switches to, and when
    (:mod:`smcsq.control.reconfigure`); :class:`InputError` where a redesign is impossible."""
    out: dict[str, tuple[LawStage, ...]] = {}
    onset = failure_onset(spec.actuators)
    for i, c in enumerate(spec.controllers):
        r = c.reconfigure
        if r is None:
            continue
        if r.detect is not None:
            out[c.name] = _detected_stages(spec, i, c)
            continue
        if onset is None:
            raise InputError.single("reconfigure needs an actuator failure",
                                    ("controllers", i, "reconfigure"))
        t_switch = onset + r.detection_delay
        out[c.name] = (_reconfigured_stage(
            spec, i, c, believed_effectiveness(spec.actuators, t_switch), t_switch),)
    return out


def _reconfigured_stage(spec: ScenarioSpec, i: int, c: ControllerSpec,
                        effectiveness: Array, start: float) -> LawStage:
    """Controller ``i``'s law after a reconfiguration from ``start``: redesigned for
    the inputs' ``effectiveness`` (``auto``), or its ``design``; a design error names
    the controller's ``reconfigure`` field."""
    r = c.reconfigure
    assert r is not None
    own = spec.controller_design(c)
    try:
        if r.auto:
            law = redesign(spec.nominal_plant, own, c.law, effectiveness)
        else:
            assert r.design is not None
            law = design_laws(spec.nominal_plant, r.design, [c.law])[c.law]
    except InputError as exc:
        for p in exc.problems:
            p.path = ("controllers", i, "reconfigure", *p.path)
        raise
    return LawStage(start, law, own.gamma if r.design is None else r.design.gamma)


def _detected_stages(spec: ScenarioSpec, i: int, c: ControllerSpec
                     ) -> tuple[LawStage, ...]:
    """The law for each candidate input lost (``auto``: redesigned with that input's
    effectiveness 0; or the ``design``), each ready from the start: the detector's
    alarm picks one."""
    r = c.reconfigure
    assert r is not None and r.detect is not None
    out = []
    for j in r.detect.inputs:
        e = np.ones(spec.plant.m)
        e[j] = 0.0
        out.append(_reconfigured_stage(spec, i, c, e, 0.0))
    return tuple(out)


def failure_events(spec: ScenarioSpec) -> tuple[tuple[float, str], ...]:
    """Actuator failures as (time, label), for figures."""
    out = []
    for name, a in zip(spec.plant.input_names, spec.actuators, strict=True):
        if a.effectiveness != 1.0:
            out.append((a.effectiveness_onset, f"{name} effectiveness {a.effectiveness:g}"))
        if a.stuck_onset is not None:
            out.append((a.stuck_onset, f"{name} stuck"))
    return tuple(sorted(out))


def _step_warnings(spec: ScenarioSpec, c: ControllerSpec, law: LawDesign, h: float
                   ) -> list[str]:
    """Warn when a sampled switching term is too coarse for its gain.

    Over one held step the switching term moves ``s`` by about ``h eta ||W B G||``: the
    sign law warns when that exceeds the sliding band, the tanh law when it exceeds half
    its boundary layer. "Exceeds" is :func:`smcsq.base.thresholds.exceeds` with the slack of
    :func:`~smcsq.base.thresholds.inversion_rtol` (``G`` is an inverse): a step on the
    threshold in exact arithmetic -- ``||W B G|| = 1`` for the exact law, so
    ``h eta = band`` -- does not warn, on any machine."""
    r = c.reaching
    if r is None or r.function == "sat" or r.eta == 0 or law.W is None or law.G is None:
        return []
    gain = float(np.linalg.norm(law.W @ spec.plant.B @ law.G, 2)) * r.eta
    band = spec.metrics.sliding_band
    rtol = inversion_rtol(law.condition_number)
    if r.function == "sign" and exceeds(h * gain, band, rtol):
        return [f"{c.name}: the sign law with eta={r.eta} chatters by about "
                f"{h * gain:.3g} in s per step of {h:g} s, above the sliding band {band:g}; "
                f"set simulation.max_step below {band / gain:.3g} s"]
    if r.function == "tanh" and exceeds(h * gain / r.width, 0.5, rtol):
        return [f"{c.name}: the tanh law is sampled every {h:g} s; with eta/width = "
                f"{r.eta / r.width:.3g} this is too coarse (h*eta*||WBG||/width = "
                f"{h * gain / r.width:.2g} > 0.5); set simulation.max_step below "
                f"{0.5 * r.width / gain:.3g} s"]
    return []


def realisation_seeds(seed: int, count: int) -> list[int]:
    """Independent, individually reproducible seeds for ``count`` realisations:
    ``numpy.random.SeedSequence(seed).spawn(count)``, each reduced to a 63-bit integer
    so that ``--seed <it>`` reproduces that realisation's gust and noise alone. With
    ``uncertainty:`` a plain run flies the nominal plant, so it reproduces the
    realisation's disturbances, not its drawn plant (that is in ``plants.csv``)."""
    children = np.random.SeedSequence(seed).spawn(count)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


def exogenous_inputs(prepared: Prepared, seeds: Sequence[int]) -> Array | None:
    """Random disturbance samples on the internal grid: (batch, K + 1, channels).

    Each realisation draws from its own ``numpy.random.Generator(PCG64(seed))``, in a
    fixed order (gust, then disturbances in file order)."""
    spec = prepared.spec
    random_channels = [c for c in prepared.channels if c.signal is None]
    if not random_channels:
        return None
    h = prepared.step
    K = round(spec.simulation.t_final / h)
    out = np.zeros((len(seeds), K + 1, len(random_channels)))
    noise = [d for d in spec.disturbances if isinstance(d.source, WhiteNoise)]
    rngs = [np.random.Generator(np.random.PCG64(seed)) for seed in seeds]
    n_gust = 0
    if spec.gust is not None:
        # Each realisation's normals from its own generator; filtered together (the
        # lateral component's drawn after the longitudinal ones').
        lateral = spec.gust.lateral
        Z = np.concatenate([rng.standard_normal((5 if lateral else 3, 1, K + 1))
                            for rng in rngs], axis=1)
        out[:, :, 0], out[:, :, 1] = dryden.gust_from_normals(spec.gust.parameters, h,
                                                              Z[:3])
        n_gust = 2
        if lateral:
            out[:, :, 2] = dryden.lateral_gust_from_normals(spec.gust.parameters, h, Z[3:])
            n_gust = 3
    for b, rng in enumerate(rngs):
        col = n_gust
        for d in noise:
            src = d.source
            assert isinstance(src, WhiteNoise)
            per = max(1, round(src.sample_time / h))
            n_samples = K // per + 1
            samples = rng.standard_normal(n_samples) * math.sqrt(src.intensity / src.sample_time)
            out[b, :, col] = samples[np.arange(K + 1) // per]  # held for `per` steps
            col += 1
        meas = spec.measurement
        if meas is not None:  # the sensors' own noise, after every other draw
            for q, ts in zip(meas.noise_intensity, meas.noise_sample_time, strict=True):
                if q > 0:
                    per = max(1, round(ts / h))
                    samples = rng.standard_normal(K // per + 1) * math.sqrt(q / ts)
                    out[b, :, col] = samples[np.arange(K + 1) // per]
                    col += 1
    return out


def _trajectory(loop: ClosedLoop, name: str, sol: Solution, b: int, times: Array,
                spec: ScenarioSpec, events: tuple[tuple[float, str], ...] = ()
                ) -> Trajectory:
    length = int(sol.length[b])
    z = sol.z[b, :length]
    seg = np.asarray(sol.segments[:length])
    if sol.mode_codes is not None:  # a batch stepped together (engine._sampled_batch)
        n_keys = max(1, len(sol.mode_keys))
        pair = seg * n_keys + sol.mode_codes[b, :length]
        found, first, codes = np.unique(pair, return_index=True, return_inverse=True)
        order = np.argsort(first)  # groups in order of first appearance, as below
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        codes = rank[codes]
        keys = {int(rank[i]): (int(p // n_keys), sol.mode_keys[int(p % n_keys)])
                for i, p in enumerate(found)}
    elif sol.modes is None:
        codes = seg
        # Segments follow one another in time (np.unique would hash every sample).
        firsts = seg[np.r_[0, np.flatnonzero(np.diff(seg)) + 1]] if seg.size else seg
        keys = {int(k): (int(k), None) for k in firsts}
    else:
        index: dict[tuple, int] = {}
        codes = np.fromiter((index.setdefault((int(g), md), len(index)) for g, md in
                             zip(seg, sol.modes[:length], strict=True)), dtype=int,
                            count=length)
        keys = {c: key for key, c in index.items()}
    groups = [(key, None if len(keys) == 1 else np.flatnonzero(codes == code))
              for code, key in keys.items()]
    diverged = length < times.size
    # A nonlinear plant's run may stop where it leaves its data range (smcsq.simulation.nonlinear).
    stopped = getattr(sol, "stopped", None)
    stop = stopped[b] if stopped else None
    readout = Readout(z, groups, loop.rows)
    if "detector_flag" in loop.assembly.writer:
        events = events + _alarm_event(times[:length], readout, spec, name)
    return Trajectory(
        name, times[:length], readout, diverged=diverged,
        divergence_time=float(times[length]) if diverged else None, path=sol.path,
        step=sol.step, switches=sol.switches, events=events,
        divergence_state=(stop.variable if stop is not None else
                          spec.plant.state_names[int(sol.culprit[b])]
                          if diverged and sol.culprit is not None and sol.culprit[b] >= 0
                          else None),
        channel_names=tuple(c.name for c in loop.channels),
        channel_units=tuple(c.unit for c in loop.channels),
        alpha_airspeed=None if spec.gust is None else spec.gust.parameters.airspeed,
        divergence_reason=None if stop is None else stop.reason_by(
            float(times[length]) if diverged else None))


def run_controller(prepared: Prepared, name: str, seeds: Sequence[int] | None = None,
                   exogenous: Array | None = None) -> list[Trajectory]:
    """Simulate one controller for each seed (one run when the scenario is deterministic)."""
    spec = prepared.spec
    loop = prepared.loops[name]
    events = prepared.events.get(name, ())
    sim = spec.simulation
    seeds = [spec.seed] if seeds is None else list(seeds)
    if exogenous is None:
        exogenous = exogenous_inputs(prepared, seeds)
    times = np.arange(sim.n_steps + 1) * sim.dt
    hybrid = loop.system.hybrid
    integrate = loop.integrator or simulate
    batch = len(seeds) if exogenous is not None else 1
    results: list[Trajectory] = []
    together = loop.system.sampled_batch and loop.integrator is None
    if (hybrid and not together) or exogenous is None:
        for b in range(batch):
            exo = None if exogenous is None else exogenous[b:b + 1]
            sol = integrate(loop.system, loop.z0, sim.t_final, sim.dt, step=prepared.step,
                            exogenous=exo, threshold=sim.divergence_bound)
            results.append(_trajectory(loop, name, sol, 0, times, spec, events))
        if exogenous is None:
            results = results * len(seeds)
    else:
        z0 = np.repeat(loop.z0[None], batch, axis=0)
        sol = integrate(loop.system, z0, sim.t_final, sim.dt, step=prepared.step,
                        exogenous=exogenous, threshold=sim.divergence_bound)
        results = [_trajectory(loop, name, sol, b, times, spec, events)
                   for b in range(batch)]
    return results


def trajectory_rows(spec: ScenarioSpec, tr: Trajectory, cache: object | None = None
                    ) -> list[tuple[str, str, float]]:
    """Metric rows ``(variable, metric, value)`` of one trajectory
    (:func:`smcsq.simulation.metrics.run_rows`), with ``total, left_data_range = 1`` when a
    nonlinear plant stopped the run at the edge of its data range. ``cache``: the
    references' statistics (:func:`smcsq.simulation.metrics.reference_cache`), shared between
    controllers."""
    from .metrics import run_rows, streamed_rows

    plant = spec.plant
    readout = tr.readout
    rows = None
    if len(readout.groups) == 1:
        # One read-out map for the whole run: the metrics straight off the state
        # samples, chunk by chunk (metrics.streamed_values), whatever signals the run
        # has formed already, so that the numbers never depend on the outputs asked for.
        maps = readout.rows(*readout.groups[0][0])
        u_cmd, u_applied = maps["u_cmd"], maps["u_applied"]
        same = u_applied.shape == u_cmd.shape and np.array_equal(u_applied, u_cmd)
        rows = streamed_rows(
            tr.t, readout.z, {"error": maps["y"] - maps["x_ref"], "u_cmd": u_cmd,
                              "u_applied": None if same else u_applied, "s": maps.get("s")},
            lambda: tr.x_ref, plant.state_names, plant.input_names, spec.metrics,
            tr.diverged, tr.divergence_time, cache)
    if rows is None:
        tr.prefetch(("error", "x_ref", "u_cmd", "u_applied", "s"))
        rows = run_rows(tr.t, None, tr.x_ref, tr.u_cmd, tr.u_applied, tr.s,
                        plant.state_names, plant.input_names, spec.metrics, tr.diverged,
                        tr.divergence_time, tr.error, cache)
    if tr.divergence_reason is not None:
        rows.append(("total", "left_data_range", 1.0))
    first_rows = readout.rows(*readout.groups[0][0])
    if "detector_flag" in first_rows:
        from .metrics import detection_rows

        rows += detection_rows(tr.t, readout.signal("detector_flag")[:, 0],
                               failure_onset(spec.actuators), _failed_inputs(spec))
    if first_rows.get("x_hat") is not None:
        from .metrics import estimation_rows

        rows += estimation_rows(tr.t, readout.signal("x", "x_hat"), plant.state_names,
                                spec.metrics)
    if not tr.diverged:
        rows = _unresolved(tr, rows)
    return rows


def _alarm_event(t: Array, readout: Readout, spec: ScenarioSpec, name: str
                 ) -> tuple[tuple[float, str], ...]:
    """The detector's alarm as an event to mark in figures (none without one)."""
    flag = readout.signal("detector_flag")[:, 0]
    raised = np.flatnonzero(flag > 0.5)
    if not raised.size:
        return ()
    k = int(raised[0])
    lost = spec.plant.input_names[round(float(flag[k])) - 1]
    return ((float(t[k]), f"{name}: alarm, {lost} lost"),)


def _failed_inputs(spec: ScenarioSpec) -> tuple[int, ...]:
    """The inputs that fail in the scenario (an effectiveness other than 1, stuck)."""
    return tuple(j for j, a in enumerate(spec.actuators)
                 if a.effectiveness != 1.0 or a.stuck_onset is not None)


def _first_unresolved(rows: list[tuple[str, str, float]]) -> tuple[str, str] | None:
    """``(variable, metric)`` of the first row that is no finished result: NaN, or
    infinite other than a reaching time never reached."""
    return next(((v, m) for v, m, x in rows if math.isnan(x) or (
        math.isinf(x) and not m.startswith("reaching_time"))), None)


def _unresolved(tr: Trajectory, rows: list[tuple[str, str, float]]
                ) -> list[tuple[str, str, float]]:
    """A NaN metric (or an infinite one other than a time never reached) of a run the
    divergence check passed is never a finished result: the run is marked diverged, at
    the first sample where a signal of the loop is not finite, with a reason
    (``tr.unresolved``) -- a signal beyond what the numerics resolve."""
    bad = _first_unresolved(rows)
    if bad is None:
        return rows
    first = tr.t.size
    with np.errstate(all="ignore"):
        for name in ("x_ref", "y", "u_cmd", "u_applied", "s"):
            try:
                values = getattr(tr, name)
            except (AttributeError, KeyError, ValueError):
                continue
            if values is None or not np.size(values):
                continue
            finite = np.isfinite(np.asarray(values).reshape(len(tr.t), -1)).all(axis=1)
            if not finite.all():
                first = min(first, int(np.argmin(finite)))
    at = float(tr.t[min(first, tr.t.size - 1)]) if tr.t.size else 0.0
    tr.diverged = True
    tr.divergence_time = at
    tr.unresolved = (f"not resolved: {bad[1]} of {bad[0]} is not finite (a signal of the "
                     f"loop is not finite from t = {at:g} s: beyond what the numerics "
                     "resolve)")
    out = [r for r in rows if r[1] not in ("diverged", "divergence_time")]
    return [*out, ("total", "diverged", 1.0), ("total", "divergence_time", at)]


def _batch_signals(loop: ClosedLoop, z: Array, segments: Array, codes: Array | None = None,
                   keys: tuple = ()) -> tuple[dict[str, Array], Array]:
    """The signals the metrics read (``y - x_ref``, ``u_cmd``, ``u_applied`` unless it is
    ``u_cmd``, ``s``) off a batch of state samples ``z`` (batch, N, Z), (batch, N, width)
    each, and the reference (N, n), the same in every realisation. ``codes`` (batch, N)
    and ``keys``: each realisation's modes (the sampled-mode batch path); without them
    one read-out map per segment."""
    def spans(marks: Array) -> list[tuple[int, int]]:
        # Segments (and modes) follow one another in time: each is a slice of samples.
        bounds = np.flatnonzero(np.diff(marks)) + 1
        return list(zip([0, *bounds], [*bounds, marks.size], strict=True))

    def key(b: int, k: int) -> tuple[int, object]:
        return int(segments[k]), (None if codes is None else keys[codes[b, k]])

    # every (segment, mode) read-out map of the batch, with the spans it covers
    if codes is None:
        pieces = [(None, lo, hi, key(0, lo)) for lo, hi in spans(segments)]
    else:
        n_keys = max(1, len(keys))
        pieces = [(b, lo, hi, key(b, lo)) for b in range(z.shape[0])
                  for lo, hi in spans(segments * n_keys + codes[b])]
    maps = {k: loop.rows(*k) for k in {p[3] for p in pieces}}
    first = maps[pieces[0][3]]
    same_u = all(np.array_equal(r["u_cmd"], r["u_applied"]) for r in maps.values())
    # One product per segment (and mode) for every signal the metrics read, laid out
    # time-last (run, component, time) so that the reductions over time run along
    # contiguous memory; the reference is the same in every realisation (read off the
    # first).
    wanted = [("y", "x_ref"), ("u_cmd", None)]
    if not same_u:
        wanted.append(("u_applied", None))
    if "s" in first:
        wanted.append(("s", None))
    widths = [first[name].shape[0] for name, _ in wanted]
    stacked = {k: np.vstack([r[name] - r[minus] if minus else r[name]
                             for name, minus in wanted]) for k, r in maps.items()}
    values = np.empty((z.shape[0], sum(widths), z.shape[1]))
    for b, lo, hi, k in pieces:
        if b is None:
            values[:, :, lo:hi] = stacked[k] @ np.swapaxes(z[:, lo:hi], 1, 2)
        else:
            values[b, :, lo:hi] = stacked[k] @ z[b, lo:hi].T
    edges = np.cumsum([0, *widths])
    signals = {name: np.swapaxes(values[:, a:b], 1, 2)
               for (name, _), a, b in zip(wanted, edges[:-1], edges[1:], strict=True)}
    x_ref = np.empty((first["x_ref"].shape[0], z.shape[1]))
    for b, lo, hi, k in pieces:
        if b is None or b == 0:
            x_ref[:, lo:hi] = maps[k]["x_ref"] @ z[0, lo:hi].T
    return signals, x_ref.T


def score_controller(prepared: Prepared, name: str, seeds: Sequence[int],
                     exogenous: Array | None = None) -> list[list[tuple[str, str, float]]]:
    """Metric rows ``(variable, metric, value)`` of one controller for each seed.

    Realisations that run to the end on the batched linear path (or the sampled-mode
    batch path) are scored together (:func:`smcsq.simulation.metrics.batch_rows`: their
    signals are read off the batch of state samples at once); a diverged realisation,
    or another hybrid loop, one by one."""
    from .metrics import batch_rows

    spec = prepared.spec
    plant = spec.plant
    loop = prepared.loops[name]
    sim = spec.simulation
    seeds = list(seeds)
    if exogenous is None:
        exogenous = exogenous_inputs(prepared, seeds)

    def one(tr: Trajectory) -> list[tuple[str, str, float]]:
        return trajectory_rows(spec, tr)

    # A nonlinear plant brings its own integrator (one realisation at a time), as does
    # a hybrid loop, unless its modes change only where a sampler fires (a detector's
    # alarm): then the batch is stepped together (engine._SampledBatch).
    if (loop.system.hybrid and not loop.system.sampled_batch) or exogenous is None \
            or loop.integrator is not None:
        return [one(tr) for tr in run_controller(prepared, name, seeds, exogenous)]
    events = prepared.events.get(name, ())
    z0 = np.repeat(loop.z0[None], len(seeds), axis=0)
    sol = simulate(loop.system, z0, sim.t_final, sim.dt, step=prepared.step,
                   exogenous=exogenous, threshold=sim.divergence_bound, together=True)
    times = np.arange(sim.n_steps + 1) * sim.dt
    full = np.flatnonzero(sol.length == times.size)
    out: list[list[tuple[str, str, float]]] = [[] for _ in seeds]
    if full.size:
        z = sol.z if full.size == sol.z.shape[0] else sol.z[full]  # no copy if all ran
        codes = None if sol.mode_codes is None else sol.mode_codes[full]
        signals, x_ref = _batch_signals(loop, z, np.asarray(sol.segments), codes,
                                        sol.mode_keys)
        u_cmd = signals["u_cmd"]
        scored = batch_rows(times, signals["y"], x_ref, u_cmd, signals.get("u_applied", u_cmd),
                            signals.get("s"), plant.state_names, plant.input_names,
                            spec.metrics)
        first = loop.rows(0, sol.mode_keys[0] if sol.mode_keys else None)
        # the estimator's states and the detector's flag: the same rows in every segment
        E = first["x"] - first["x_hat"] if "x_hat" in first else None
        flag = first.get("detector_flag")
        for b, rows in zip(full, scored, strict=True):
            if _first_unresolved(rows) is not None:
                # a NaN metric: scored alone, where it becomes a divergence with a reason
                out[b] = one(_trajectory(loop, name, sol, int(b), times, spec, events))
                continue
            out[b] = rows
            if flag is not None:
                from .metrics import detection_rows

                out[b] += detection_rows(times, sol.z[b] @ flag[0],
                                         failure_onset(spec.actuators), _failed_inputs(spec))
            if E is not None:
                from .metrics import estimation_rows

                out[b] += estimation_rows(times, sol.z[b] @ E.T, plant.state_names,
                                          spec.metrics)
    for b in np.flatnonzero(sol.length < times.size):
        out[b] = one(_trajectory(loop, name, sol, int(b), times, spec, events))
    return out


def run(spec: ScenarioSpec, prepared: Prepared | None = None
        ) -> tuple[Prepared, dict[str, Trajectory]]:
    """Design (unless ``prepared`` is given) and simulate every controller of ``spec``
    for its own seed."""
    if prepared is None:
        prepared = prepare(spec)
    exo = exogenous_inputs(prepared, [spec.seed])
    trajectories = {c.name: run_controller(prepared, c.name, [spec.seed], exo)[0]
                    for c in spec.controllers}
    return prepared, trajectories


def faulted_eigenvalues(plant: Plant, law: LawDesign, spec: ScenarioSpec) -> Array | None:
    """Closed-loop eigenvalues with the actuator effectiveness in force at the end of
    the run (``None`` when every actuator is nominal in that respect)."""
    scale = np.array([a.effectiveness for a in spec.actuators])
    if np.all(scale == 1.0):
        return None
    return np.linalg.eigvals(plant.A - plant.B @ np.diag(scale) @ law.Kx)


def controller_facts(prepared: Prepared, name: str, margins: bool = True) -> dict[str, object]:
    """Facts about one controller beyond its design (for the manifest and ``design``):
    the delay margin of each of its laws and, after a reconfiguration, when it switches
    and to what."""
    from .margins import loop_delay_margin

    spec = prepared.spec
    c = next(c for c in spec.controllers if c.name == name)

    def margin(law: LawDesign, t: float) -> dict[str, object]:
        return loop_delay_margin(spec.plant.A, spec.plant.B, law.Kx, c, spec.actuators,
                                 t).facts()

    out: dict[str, object] = {}
    if margins:
        out["delay_margin"] = margin(prepared.designs[name], 0.0)
    if name in prepared.estimators:
        out["estimator"] = prepared.estimators[name].facts()
    stages = prepared.stages.get(name, ())
    if name in prepared.detectors:
        det = prepared.detectors[name]
        out["detection"] = {
            **det.facts(spec.plant.input_names),
            "laws": [{"input_lost": spec.plant.input_names[j], "design": st.law.facts()}
                     for j, st in zip(det.candidates, stages, strict=True)]}
        stages = ()
    if stages:
        out["reconfiguration"] = [
            {"switch_time": st.start, "failure_onset": failure_onset(spec.actuators),
             "auto": c.reconfigure.auto if c.reconfigure else None,
             "believed_effectiveness": believed_effectiveness(spec.actuators,
                                                              st.start).tolist(),
             "gamma": st.gamma, "design": st.law.facts(),
             **({"delay_margin": margin(st.law, st.start)} if margins else {})}
            for st in stages]
    return out
