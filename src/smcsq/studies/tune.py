"""``smcsq tune``: choosing Q, R, gamma (or any scenario field) with optuna.

The thesis's first item of future work (section 5.2) is that its Q, R and gamma were
hand-picked. A study here searches a space of scenario fields at dotted paths; each
trial builds the scenario, designs its controllers once on the nominal plant and
simulates them on a fixed Monte Carlo set of drawn plants and disturbance seeds (the
same set for every trial, so trials differ only by their parameters), then aggregates
each objective's metric over the set (:func:`smcsq.studies.montecarlo.aggregate`).

The study lives in optuna's relational storage (SQLite at ``OUT/<name>/study.db`` by
default, or PostgreSQL: :mod:`smcsq.studies.storage`), so a study can be resumed and
shared by processes, each of which claims its trials under a lock so that the study ends
with exactly its number of trials. Optuna's own trial states record failed trials (with
the error as the user attribute ``error``), trials interrupted by Ctrl-C
(``interrupted``) and trials whose process was lost (failed, and their parameters queued
again).

Parallelism: ``jobs`` worker processes (or the workers of a Dask cluster) share out each
trial's realisations. A trial's result does not depend on how its realisations were
shared out, and the sampler sees the trials in the same order, so a study with a given
seed proposes the same trials whatever ``jobs`` is. Several processes working on one
shared study (``--storage``) each run their own sampler: their trials are individually
reproducible from their parameters, but which parameters get proposed depends on timing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import signal
import stat
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from ..base.errors import InputError, Problem
from ..base.thresholds import REL_TOL
from ..files.config.tune import LoadedTune, SpaceDim, Target, dump_scenario
from ..files.results import dumps_json, fmt, versions, write_csv
from ..simulation.runner import design_controllers, realisation_seeds
from ..simulation.scenario import ScenarioSpec
from . import storage as st
from .montecarlo import aggregate, metric_index, realisation
from .storage import redacted
from .uncertainty import SEED_DERIVATION

if TYPE_CHECKING:
    import optuna

Key = tuple[str, str, str]
STUDY_FILE = "study.db"


class TrialError(Exception):
    """A trial that could not be scored (its message is stored with the trial)."""


class LostTrialError(Exception):
    """The cluster could not evaluate a trial (its workers kept dying): not a result of
    the design, so the trial is failed without an error and its parameters queued again,
    as for a trial whose process was lost."""


# --- Evaluating one design over the Monte Carlo set -----------------------------------

@dataclass
class Evaluation:
    """Per-realisation metric values of one design."""

    rows: list[dict[Key, float]]

    def values(self, key: Key) -> np.ndarray:
        return np.array([r.get(key, math.nan) for r in self.rows], dtype=float)

    def diverged(self, controller: str) -> np.ndarray:
        return self.values((controller, "total", "diverged")) > 0

    def fraction_diverged(self, controller: str) -> float:
        d = self.diverged(controller)
        return float(np.mean(d)) if d.size else math.nan

    def aggregate(self, target: Target) -> float:
        """``target``'s aggregate over the realisations in which its controller did not
        diverge (the same set and order as ``montecarlo_distributions.csv``)."""
        v = self.values(target.key)
        keep = ~self.diverged(target.controller) & ~np.isnan(v)
        return aggregate(v[keep], target.aggregate)


def evaluate_seeds(spec: ScenarioSpec, designs: tuple, seeds: list[int],
                   controllers: tuple[str, ...], keys: frozenset[Key]
                   ) -> list[dict[Key, float]]:
    """The wanted metric values of each realisation (runs in a worker)."""
    out = []
    for seed in seeds:
        rows, _, _ = realisation(spec, designs, seed, list(controllers))
        index = metric_index(rows)
        out.append({k: float(index[k]) for k in keys if k in index})
    return out


class Evaluator:
    """Scores designs of a study on its fixed Monte Carlo set: here, in ``jobs`` worker
    processes (:func:`smcsq.base.workers.worker_count` of the realisations), or on the Dask
    cluster whose scheduler is at ``scheduler`` (its worker threads share them out)."""

    def __init__(self, tune: LoadedTune, jobs: int | None, scheduler: str | None = None):
        from ..base.workers import worker_count

        self.tune = tune
        spec = tune.base_spec
        self.seeds = (realisation_seeds(tune.robust_seed, tune.realisations) if spec.uncertain
                      else [tune.robust_seed])
        keys = {t.key for t in (*tune.objectives, *tune.constraints)}
        keys |= {(c, "total", "diverged") for c in tune.controllers}
        self.keys = frozenset(keys)
        self.scheduler = scheduler
        self.jobs = worker_count(jobs, len(self.seeds))
        self.pool: Any = None
        self.client: Any = None
        self._exits = contextlib.ExitStack()

    def _parts(self, count: int) -> list[list[int]]:
        parts = np.array_split(np.array(self.seeds, dtype=object), max(1, count))
        return [list(p) for p in parts if len(p)]

    def __call__(self, spec: ScenarioSpec) -> Evaluation:
        designs = design_controllers(spec)
        controllers = self.tune.controllers
        if self.scheduler is not None:
            return self._on_dask(spec, designs)
        if self.jobs == 1:
            return Evaluation(evaluate_seeds(spec, designs, self.seeds, controllers, self.keys))
        if self.pool is None:  # started on first use: nothing to stop if nothing ran
            from ..base.workers import process_pool

            self.pool = process_pool(self.jobs)
        futures = [self.pool.submit(evaluate_seeds, spec, designs, p, controllers, self.keys)
                   for p in self._parts(self.jobs)]
        rows: list[dict[Key, float]] = []
        for f in futures:
            rows.extend(f.result())
        return Evaluation(rows)

    def _on_dask(self, spec: ScenarioSpec, designs: tuple) -> Evaluation:
        from .cluster import client, threads

        if self.client is None:
            self.client = self._exits.enter_context(client(self.scheduler))  # type: ignore[arg-type]
        parts = self._parts(min(len(self.seeds), max(1, threads(self.client))))
        futures = [self.client.submit(evaluate_seeds, spec, designs, p, self.tune.controllers,
                                      self.keys, pure=False) for p in parts]
        rows: list[dict[Key, float]] = []
        try:
            for f in futures:
                rows.extend(f.result())
        except Exception as exc:
            # An error of the simulation itself comes back as what it is; the cluster's
            # own failures (dask's KilledWorker, a lost connection) are not the trial's.
            if type(exc).__module__.split(".")[0] in ("distributed", "tornado", "asyncio"):
                raise LostTrialError(f"{type(exc).__name__}: {exc}") from None
            raise
        return Evaluation(rows)

    def close(self, now: bool = False) -> None:
        """Stop the workers: after their tasks, or ``now`` (an interrupt)."""
        if self.pool is not None:
            if now:
                from ..base.workers import abandon

                abandon(self.pool)
            else:
                self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None
        self._exits.close()
        self.client = None


# --- Scoring a trial ---------------------------------------------------------------------

def bounds(tune: LoadedTune, base: dict[str, float]) -> list[float]:
    """Each constraint's bound (a 'base' bound: the base design's value times factor)."""
    out = []
    for t in tune.constraints:
        if t.bound is not None:
            out.append(t.bound)
        else:
            out.append(base[t.label] * t.base_factor)
    return out


def score(tune: LoadedTune, ev: Evaluation, limits: list[float]) -> dict[str, Any]:
    """Objective values, metric values, diverged fractions and constraint violations
    (``<= 0`` feasible) of an evaluated design.

    A value within a relative :data:`~smcsq.base.thresholds.REL_TOL` of its bound counts as
    on it (feasible): the violation is ``value - bound - REL_TOL |bound|`` (for a
    ``max``), so that the base design meets "no worse than the base" however its
    metric rounds when evaluated again."""
    metrics = {t.label: ev.aggregate(t) for t in (*tune.objectives, *tune.constraints)}
    diverged = {c: ev.fraction_diverged(c) for c in tune.controllers}
    violations = []
    for t, limit in zip(tune.constraints, limits, strict=True):
        value = metrics[t.label]
        if math.isnan(value):
            violations.append(math.inf)
        else:
            over = value - limit if t.bound_kind == "max" else limit - value
            violations.append(over - REL_TOL * abs(limit))
    violations += [diverged[c] for c in tune.controllers]  # never diverge
    return {"values": [metrics[t.label] for t in tune.objectives], "metrics": metrics,
            "diverged": diverged, "constraints": violations,
            "feasible": all(v <= 0 for v in violations)}


def _suggest(trial: optuna.Trial, d: SpaceDim) -> Any:
    if d.kind == "uniform":
        return trial.suggest_float(d.path, d.low, d.high)  # type: ignore[arg-type]
    if d.kind == "log_uniform":
        return trial.suggest_float(d.path, d.low, d.high, log=True)  # type: ignore[arg-type]
    if d.kind == "int":
        return trial.suggest_int(d.path, int(d.low), int(d.high))  # type: ignore[arg-type]
    return trial.suggest_categorical(d.path, list(d.choices))


def objective_function(tune: LoadedTune, evaluator: Evaluator, limits: list[float],
                       started: set[int] | None = None) -> Callable[[optuna.Trial], Any]:
    """The optuna objective; ``started`` collects the storage ids of the trials it ran."""
    def objective(trial: optuna.Trial) -> Any:
        start = time.perf_counter()
        if started is not None:
            started.add(trial._trial_id)
        params = {d.path: _suggest(trial, d) for d in tune.dims}
        try:
            try:
                spec = tune.spec(params)
                result = score(tune, evaluator(spec), limits)
            except InputError as exc:
                raise TrialError(str(exc).replace(tune.source.file + ": ", "")) from None
            except ValueError as exc:
                raise TrialError(f"cannot set the parameters: {exc}") from None
            bad = [t.label for t, v in zip(tune.objectives, result["values"], strict=True)
                   if not math.isfinite(v)]
            if bad:
                raise TrialError(f"no finite value of {', '.join(bad)} (every realisation "
                                  "diverged or the metric is not finite)")
        except KeyboardInterrupt:
            trial.set_user_attr("interrupted", True)
            raise
        except LostTrialError:
            raise
        except Exception as exc:  # a failing trial is a result: record it and go on
            message = str(exc) if isinstance(exc, TrialError) else (
                f"{type(exc).__name__}: {exc}")
            trial.set_user_attr("error", message)
            trial.set_user_attr("duration_s", time.perf_counter() - start)
            raise
        # One write, not four (each is a transaction of the storage's).
        trial.set_user_attr(RESULT_ATTR, {
            "metrics": result["metrics"], "diverged": result["diverged"],
            "constraints": result["constraints"], "duration_s": time.perf_counter() - start})
        values = result["values"]
        return values[0] if len(values) == 1 else tuple(values)

    return objective


# --- Study -----------------------------------------------------------------------------

# A complete trial's record: one user attribute holding its metrics, diverged fractions,
# constraint violations and duration (studies written before issue 30 hold these as four
# attributes of those names; :func:`recorded` reads both).
RESULT_ATTR = "result"
RESULT_KEYS = ("metrics", "diverged", "constraints", "duration_s")


def recorded(trial: optuna.trial.FrozenTrial) -> dict[str, Any]:
    """The trial's ``metrics``, ``diverged``, ``constraints`` and ``duration_s`` that it
    holds, from the batched attribute or, for an older study, the separate ones."""
    attrs = trial.user_attrs
    batched = attrs.get(RESULT_ATTR)
    if isinstance(batched, dict):
        return {k: batched[k] for k in RESULT_KEYS if k in batched}
    return {k: attrs[k] for k in RESULT_KEYS if k in attrs}


def _constraints(trial: optuna.trial.FrozenTrial) -> list[float]:
    return list(recorded(trial).get("constraints", [math.inf]))


def default_storage(out_dir: Path) -> str:
    return f"sqlite:///{(out_dir / STUDY_FILE).absolute()}"


def finished(trial: optuna.trial.FrozenTrial) -> bool:
    """A trial that counts towards the target: complete, or failed with an error (not one
    that was interrupted, nor one whose process was lost)."""
    state = trial.state.name
    return state == "COMPLETE" or (state == "FAIL" and "error" in trial.user_attrs)


def counted(study: optuna.Study) -> int:
    """Trials that count towards the target (:func:`finished`)."""
    return sum(1 for t in study.get_trials(deepcopy=False) if finished(t))


def make_sampler(tune: LoadedTune, seed: int) -> optuna.samplers.BaseSampler:
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # multivariate TPE is marked experimental
        if tune.sampler == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        if tune.sampler == "nsga2":
            return optuna.samplers.NSGAIISampler(
                seed=seed, constraints_func=_constraints,
                population_size=tune.sampler_options.get("population_size", 50))
        return optuna.samplers.TPESampler(
            seed=seed, constraints_func=_constraints, multivariate=True,
            n_startup_trials=tune.sampler_options.get("n_startup_trials", 10))


def session_seed(seed: int, existing: int) -> int:
    """The sampler seed of a session that starts on a study holding ``existing``
    trials: ``seed`` itself for a new study, else derived from both (so a resumed study
    does not repeat its first proposals)."""
    if existing == 0:
        return seed
    return int(np.random.SeedSequence([seed, existing]).generate_state(1)[0])


def _check_study(tune: LoadedTune, study: optuna.Study, shown: str) -> None:
    stored = study.user_attrs.get("fingerprint")
    if stored is not None and stored != tune.fingerprint():
        raise InputError.single(
            f"the study {tune.name!r} in {shown} was made from a different tune file "
            "(space, objectives, constraints, base or Monte Carlo set changed); use "
            "--overwrite to start again or another name", file=tune.source.file)
    if [d.name.lower() for d in study.directions] != [t.direction for t in tune.objectives]:
        raise InputError.single(f"the study {tune.name!r} in {shown} has other "
                                "objective directions", ("objectives",), file=tune.source.file)


def check_existing(tune: LoadedTune, rdb: Any, shown: str, *, resume: bool,
                   overwrite: bool) -> bool:
    """Whether the storage holds the study already; bad input if it does without
    ``--resume`` or ``--overwrite``, or was made from another tune file. Writes nothing."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    exists = tune.name in optuna.study.get_all_study_names(rdb)
    if exists and not (resume or overwrite):
        raise InputError.single(
            f"a study {tune.name!r} already exists in {shown}; pass --resume to "
            "continue it or --overwrite to start again", file=tune.source.file)
    if exists and not overwrite:
        _check_study(tune, optuna.load_study(study_name=tune.name, storage=rdb), shown)
    return exists


def create_study(tune: LoadedTune, rdb: Any, lock: st.ClaimLock, shown: str, *,
                 overwrite: bool) -> tuple[optuna.Study, int]:
    """Create (or join) the study under the claim lock, so that processes starting
    together make one study and queue the base design once; also the number of trials it
    held before."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with lock:
        if overwrite and tune.name in optuna.study.get_all_study_names(rdb):
            optuna.delete_study(study_name=tune.name, storage=rdb)
        study = optuna.create_study(storage=rdb, study_name=tune.name,
                                    directions=[t.direction for t in tune.objectives],
                                    load_if_exists=True)
        if study.user_attrs.get("fingerprint") is None:
            study.set_user_attr("fingerprint", tune.fingerprint())
        _check_study(tune, study, shown)
        existing = len(study.get_trials(deepcopy=False))
        first = tune.base_params() if tune.model.start_from_base else None
        if existing == 0 and first is not None:
            study.enqueue_trial(first, user_attrs={"base_design": True})
    return study, existing


# --- Progress ------------------------------------------------------------------------------

class TuneProgress:
    """Trials done, failed, infeasible, best value, rate and ETA: one updating line on a
    terminal, plain lines about every 5 % otherwise."""

    def __init__(self, tune: LoadedTune, total: int, start_count: int,
                 stream: TextIO | None = None):
        self.tune = tune
        self.total = total
        self.count = start_count
        self.first = start_count
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self.failed = self.infeasible = 0
        self.best: float | None = None
        self.step = max(1, (total - start_count) // 20)

    def update(self, trial: optuna.trial.FrozenTrial, count: int) -> None:
        from optuna.trial import TrialState

        self.count = count
        if trial.state == TrialState.FAIL:
            self.failed += 1
        elif trial.state == TrialState.COMPLETE:
            feasible = all(v <= 0 for v in _constraints(trial))
            self.infeasible += not feasible
            if feasible and len(self.tune.objectives) == 1:
                v = trial.values[0]
                better = (self.best is None or (v < self.best if
                          self.tune.objectives[0].direction == "minimize" else v > self.best))
                self.best = v if better else self.best
        done = self.count - self.first
        if self.tty:
            self.stream.write("\r" + self.line())
            self.stream.flush()
        elif done % self.step == 0 or self.count >= self.total:
            self.stream.write(self.line() + "\n")

    def line(self) -> str:
        elapsed = time.perf_counter() - self.start
        done = self.count - self.first
        rate = done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.count) / rate if rate > 0 else math.inf
        eta = f"{left:.0f}s" if math.isfinite(left) else "?"
        width = len(str(self.total))
        best = f"  best {self.best:.5g}" if self.best is not None else ""
        return (f"[{self.count:>{width}}/{self.total}]{best}  failed {self.failed}  "
                f"infeasible {self.infeasible}  {rate:.2f} trials/s  ETA {eta}")

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


# --- Running a study ----------------------------------------------------------------------

@dataclass
class TuneOutcome:
    directory: Path
    storage: str
    study: Any
    base: dict[str, float]
    limits: list[float]
    ran: int
    seconds: float
    interrupted: bool
    chosen: Any = None  # the best (or utopia-closest) trial, if any
    files: list[str] = field(default_factory=list)
    owned: frozenset[str] = frozenset()  # what the folder held that the study wrote before


# Seconds between two looks at a shared study while its last trials run elsewhere.
POLL_S = 1.0


def run_tune(tune: LoadedTune, out: Path, *, storage: str | None = None, resume: bool = False,
             overwrite: bool = False, jobs: int | None = None, trials: int | None = None,
             seed: int | None = None, plots: bool = True, progress: TextIO | None = None,
             scheduler: str | None = None) -> TuneOutcome:
    """Run (or continue, or join) the study of ``tune`` until it holds ``trials``
    finished trials, then write its outputs into ``out/<name>/``.

    Everything that can be bad input is checked before anything is written: the output
    folder (absent, or a study folder this study wrote), the storage URL and, for a
    server, that it answers; an existing study (``--resume``/``--overwrite``, the same
    tune file); the base design's values that the constraints need. Then the folder is
    made, the study created or joined, and trials claimed one at a time
    (:mod:`smcsq.studies.storage`) until the study holds its target. Ctrl-C stops after
    the running trial; a second Ctrl-C (or SIGTERM) at once, the running trial recorded
    as failed (``interrupted``); the outputs are written for the trials so far."""
    directory = out / tune.name
    owned = study_folder(directory, tune)
    if storage is None:  # the folder's own study.db: messages name the folder
        try:
            where = st.parse(default_storage(directory), default=True)
        except InputError as exc:
            raise InputError([Problem(p.message, p.path) for p in exc.problems],
                             file=str(directory)) from None
        where = dataclasses.replace(where, label=str(directory))
    else:
        where = st.parse(storage)
        st.probe(where)
    target = trials if trials is not None else tune.model.trials
    _check_writable(directory)
    # What this call creates, removed again if it stops before the study holds a trial
    # (bad input found late, Ctrl-C or SIGTERM): "nothing written" is then true.
    fresh_folders = []  # the folders _make_folder will create, deepest first
    here = directory
    while not os.path.lexists(here) and here != here.parent:
        fresh_folders.append(here)
        here = here.parent
    fresh_db = storage is None and not where.exists
    lock = st.ClaimLock(where, tune.name)
    evaluator = Evaluator(tune, jobs, scheduler)
    interrupted = False
    ran = 0
    start = time.perf_counter()
    rdb = None
    study = None
    terminate = _TermAsInterrupt()
    try:
        terminate.__enter__()
        if where.exists:
            with lock:
                rdb = st.open_storage(where)
            check_existing(tune, rdb, where.shown, resume=resume, overwrite=overwrite)
        base_eval = evaluator(tune.base_spec)
        base_metrics = {t.label: base_eval.aggregate(t)
                        for t in (*tune.objectives, *tune.constraints)}
        base_metrics.update({f"diverged/{c}": base_eval.fraction_diverged(c)
                             for c in tune.controllers})
        for t in tune.constraints:
            if t.bound is None and not math.isfinite(base_metrics[t.label]):
                raise InputError.single(
                    f"the constraint {t.bound_text()} has no base value: the base design "
                    "diverged on every realisation", ("constraints",), file=tune.source.file)
        limits = bounds(tune, base_metrics)
        _make_folder(directory)
        if rdb is None:
            with lock:  # under the lock: an SQLite file still missing is this process's
                rdb = st.open_storage(where, created=not where.exists)
        try:
            study, existing = create_study(tune, rdb, lock, where.shown, overwrite=overwrite)
        except InputError:
            raise
        except Exception as exc:  # the database refused a write (read-only, full, gone)
            raise where.error(f"cannot create the study: {type(exc).__name__}: "
                              f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                              ) from None
        study.sampler = make_sampler(tune, session_seed(
            seed if seed is not None else tune.model.seed, existing))
        bar = TuneProgress(tune, target, counted(study), progress)
        started: set[int] = set()
        stop = _GracefulStop(bar.stream)
        objective = objective_function(tune, evaluator, limits, started)
        try:
            with stop:
                ran = _session(study, lock, target, objective, stop, bar, started)
        except KeyboardInterrupt:
            evaluator.close(now=True)
            _fail_interrupted(study, started)
            interrupted = True
        finally:
            bar.close()
        interrupted = interrupted or stop.requested
    except BaseException:  # bad input, Ctrl-C before the study: the workers stop now
        evaluator.close(now=True)
        lock.close()
        if rdb is not None:
            with contextlib.suppress(Exception):
                rdb.engine.dispose()
        _undo_fresh(directory, fresh_folders, fresh_db, study)
        raise
    finally:
        terminate.__exit__()
        evaluator.close()
        lock.close()
    outcome = TuneOutcome(directory=directory, storage=where.given, study=study,
                          base=base_metrics, limits=limits, ran=ran,
                          seconds=time.perf_counter() - start, interrupted=interrupted,
                          owned=frozenset(owned))
    write_outputs(tune, outcome, plots=plots, seed=seed)
    return outcome


_DONE = object()


def _claim(study: optuna.Study, lock: st.ClaimLock, target: int) -> tuple[Any, int]:
    """Under the claim lock: fail the trials of lost processes (their parameters are
    queued again), then a new trial of this process if the finished and running trials
    are fewer than ``target``; ``_DONE`` once ``target`` trials are finished, None while
    other processes' running trials would make up the rest. Also the number of finished
    trials the study held then."""
    from optuna.trial import TrialState

    with lock:
        # One read of the study's trials serves both the lost-trial check and the count;
        # read again only when a lost trial was failed (and its parameters queued).
        trials = study.get_trials(deepcopy=False)
        if st.fail_lost_trials(study, [t for t in trials if t.state == TrialState.RUNNING]):
            trials = study.get_trials(deepcopy=False)
        done = sum(1 for t in trials if finished(t))
        if done >= target:
            return _DONE, done
        running = sum(1 for t in trials if t.state == TrialState.RUNNING)
        if done + running >= target:
            return None, done
        with warnings.catch_warnings():
            # Optuna's hint that heartbeats come with optimize(): here _session beats.
            warnings.filterwarnings("ignore", message="Heartbeat of storage")
            trial = study.ask()
        # Before the lock is released: the trial is never without a heartbeat nor owner.
        st._rdb(study._storage).record_heartbeat(trial._trial_id)
        study._storage.set_trial_system_attr(trial._trial_id, st.OWNER_ATTR, st.owner())
        return trial, done


def _session(study: optuna.Study, lock: st.ClaimLock, target: int,
             objective: Callable[[optuna.Trial], Any], stop: _GracefulStop,
             bar: TuneProgress, started: set[int]) -> int:
    """Claim and run trials until the study holds ``target`` finished ones (or Ctrl-C
    asks to stop); the number this process ran."""
    from optuna.trial import TrialState

    ran = 0
    while not stop.requested:
        trial, done = _claim(study, lock, target)
        if trial is _DONE:
            break
        if trial is None:  # the last trials run elsewhere: wait for them (or their loss)
            time.sleep(POLL_S)
            continue
        started.add(trial._trial_id)
        values, state = None, None
        lost = False
        with st.Heartbeat(study._storage, trial._trial_id):
            try:
                values = objective(trial)
            except KeyboardInterrupt:
                raise
            except LostTrialError:
                state, lost = TrialState.FAIL, True
            except Exception:  # recorded by the objective (its error attribute)
                state = TrialState.FAIL
        # A trial failed meanwhile by another process (its heartbeat missed the grace
        # period) keeps that state: its parameters are queued again elsewhere.
        frozen = study.tell(trial, values, state=state, skip_if_finished=True)
        if lost:
            with lock:
                st.requeue(study, frozen)
        ran += 1
        # The count as of this claim, with this trial: no read of the study just for the
        # progress line (the next claim's count includes other processes' trials).
        bar.update(frozen, done + int(finished(frozen)))
    return ran


def _check_writable(directory: Path) -> None:
    """The study folder can be made: its nearest existing ancestor is a folder that
    takes files (tried with a temporary folder, removed at once: nothing is left)."""
    ancestor = directory
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError.single(f"cannot make the study folder {directory}: {ancestor} is "
                                "not a folder", file=str(directory))
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".smcsq-write-test-", dir=ancestor))
    except OSError as exc:
        raise InputError.single(f"cannot write into {ancestor}: {exc.strerror or exc}",
                                file=str(directory)) from None


def _make_folder(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError.single(f"cannot make the study folder: {exc.strerror or exc}",
                                file=str(directory)) from None


class _GracefulStop:
    """While active, the first Ctrl-C asks the study to stop after the running trial
    (which is recorded complete); a second one stops at once (the running trial is
    recorded as failed, ``interrupted``), and so does SIGTERM (what ``timeout``, batch
    schedulers and CI runners send)."""

    def __init__(self, stream: TextIO):
        self.requested = False
        self.stream = stream
        self.previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.requested or signum == signal.SIGTERM:
            self.requested = True
            raise KeyboardInterrupt
        self.requested = True
        self.stream.write("\nstopping after the running trial (Ctrl-C again to stop now)\n")
        self.stream.flush()

    def __enter__(self) -> _GracefulStop:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self.previous.items():
            signal.signal(sig, previous)
        self.previous = {}


class _TermAsInterrupt:
    """SIGTERM handled as Ctrl-C for the whole of :func:`run_tune` (inside the session
    :class:`_GracefulStop` takes over): killed by ``timeout`` or a CI runner before the
    first trial, tune still cleans up after itself."""

    def __init__(self) -> None:
        self.previous: Any = None

    @staticmethod
    def _handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    def __enter__(self) -> _TermAsInterrupt:
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGTERM, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGTERM, self.previous)
            self.previous = None


def _undo_fresh(directory: Path, fresh_folders: list[Path], fresh_db: bool,
                study: optuna.Study | None) -> None:
    """Remove the study database this call created (when it holds no trial) and the
    folders it created (``--out`` included; each only when nothing else is in it)."""
    if not fresh_db:
        return
    try:
        if study is not None and study.get_trials(deepcopy=False):
            return  # trials are results: kept for --resume
    except Exception:  # an unreadable database of our own making: removed all the same
        pass
    for name in DATABASE_FILES:
        with contextlib.suppress(OSError):
            (directory / name).unlink()
    for folder in fresh_folders:
        try:
            folder.rmdir()  # only if empty
        except OSError:
            break


def _fail_interrupted(study: optuna.Study, started: set[int]) -> None:
    """A Ctrl-C that lands while optuna records a trial can leave it RUNNING: mark this
    session's running trials as failed (interrupted), so the study is consistent."""
    from optuna.exceptions import UpdateFinishedTrialError
    from optuna.trial import TrialState

    storage = study._storage
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if t._trial_id in started:
            with contextlib.suppress(UpdateFinishedTrialError):
                storage.set_trial_user_attr(t._trial_id, "interrupted", True)
                storage.set_trial_state_values(t._trial_id, TrialState.FAIL)


# --- Outputs -----------------------------------------------------------------------------

# What a study folder holds besides the files its manifest lists: the SQLite study and
# SQLite's and the claim lock's files beside it.
DATABASE_FILES = frozenset({STUDY_FILE, f"{STUDY_FILE}-wal", f"{STUDY_FILE}-shm",
                            f"{STUDY_FILE}-journal", f"{STUDY_FILE}.lock"})
# Every file a study may write (pareto/ holds one trial-NNNNN.yaml per Pareto point).
OUTPUT_FILES = ("trials.csv", "best.yaml", "importance.csv", "history.png", "pareto.png",
                "importance.png", "parameters.png", "manifest.json")
PARETO_FILE = re.compile(r"^trial-\d{5,}\.yaml$")
# A temporary file of a writer: ".tmp-<pid>-<random>-<name>" (created exclusively).
TEMPORARY = re.compile(r"^\.tmp-(\d+)-[A-Za-z0-9_]+-.+$")
MAX_MANIFEST_BYTES = 64 * 2 ** 20


def _refuse(directory: Path, why: str) -> InputError:
    return InputError.single(f"the folder {why}; choose another --out (or move it)",
                             file=str(directory))


def _study_manifest(directory: Path) -> dict[str, Any] | None:
    """The folder's manifest.json if it is a study's (a regular file naming a study and
    its fingerprint), else None."""
    path = directory / "manifest.json"
    try:
        info = os.lstat(path)
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_MANIFEST_BYTES:
            return None
        data = json.loads(path.read_bytes())
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("study"), str) or (
            "fingerprint" not in data) or not isinstance(data.get("files"), list):
        return None
    return data


def study_folder(directory: Path, tune: LoadedTune) -> set[str]:
    """Check, before anything is written, that ``directory`` may hold this study: absent,
    empty, or a study folder smcsq wrote for it (its manifest names the study; a folder
    killed before its first outputs holds only the study's database). Returns the files
    the folder holds that the study wrote (its manifest's list and the database), the
    only ones a rerun may replace or remove; anything else there is left alone, and a
    file of the user's where the study would write is refused (exit 2)."""
    try:
        info = os.lstat(directory)
    except FileNotFoundError:
        return set()
    except OSError as exc:
        raise _refuse(directory, f"cannot be read ({exc.strerror})") from None
    if stat.S_ISLNK(info.st_mode):
        raise _refuse(directory, "is a symbolic link; the study writes into a folder of "
                                 "its own")
    if not stat.S_ISDIR(info.st_mode):
        raise _refuse(directory, "exists and is not a folder")
    try:
        names = {n for n in os.listdir(directory) if not TEMPORARY.match(n)}
    except OSError as exc:
        raise _refuse(directory, f"cannot be read ({exc.strerror})") from None
    if not names:
        return set()
    manifest = _study_manifest(directory)
    owned = set(DATABASE_FILES & names)
    if manifest is None:
        if names <= DATABASE_FILES:
            return owned
        raise _refuse(directory, "exists and is not a study folder smcsq wrote (it has no "
                                 "study manifest.json); writing the study there would mix "
                                 "it with other results")
    if manifest["study"] != tune.name:
        raise _refuse(directory, f"holds the study {manifest['study']!r}, not {tune.name!r}")
    pareto = directory / "pareto"
    for entry in manifest["files"]:
        if not isinstance(entry, str):
            continue
        if entry == "pareto/":  # written before each Pareto file was listed: all of them
            with contextlib.suppress(OSError):
                owned |= {f"pareto/{n}" for n in os.listdir(pareto) if PARETO_FILE.match(n)}
        elif entry in OUTPUT_FILES or (entry.startswith("pareto/")
                                       and PARETO_FILE.match(entry[len("pareto/"):])):
            owned.add(entry)
    for name in OUTPUT_FILES:
        path = directory / name
        if name in names:
            if name not in owned:
                raise _refuse(directory, f"holds {name}, which this study did not write "
                                         "(its manifest.json does not list it)")
            if not stat.S_ISREG(os.lstat(path).st_mode):
                raise _refuse(directory, f"holds {name}, which is not a regular file")
    if "pareto" in names:
        if not stat.S_ISDIR(os.lstat(pareto).st_mode):
            raise _refuse(directory, "holds pareto, which is not a folder")
        for n in os.listdir(pareto):
            if PARETO_FILE.match(n) and f"pareto/{n}" not in owned:
                raise _refuse(directory, f"holds pareto/{n}, which this study did not "
                                         "write (its manifest.json does not list it)")
    return owned


def _temporary(path: Path) -> Path:
    """A new, empty file beside ``path`` that nobody else can have made (exclusive
    creation: a planted symbolic link is never followed), ending in ``path``'s name."""
    from ..files.writers import make_ordinary

    fd, name = tempfile.mkstemp(prefix=f".tmp-{os.getpid()}-", suffix=f"-{path.name}",
                                dir=path.parent)
    try:
        make_ordinary(fd)  # the study's files get the ordinary mode, not mkstemp's 0600
    finally:
        os.close(fd)
    return Path(name)


def _replace_with(path: Path, write: Callable[[Path], None]) -> None:
    tmp = _temporary(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _replace_text(path: Path, text: str) -> None:
    _replace_with(path, lambda p: p.write_text(text, encoding="utf-8"))


def _clean_temporaries(folder: Path) -> None:
    """Remove the temporary files of writers that were killed."""
    from ..files.results import _alive

    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            match = TEMPORARY.match(entry.name)
            if match and not _alive(int(match.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def feasible(trial: optuna.trial.FrozenTrial) -> bool:
    return all(v <= 0 for v in _constraints(trial))


def pareto_front(values: np.ndarray, directions: list[str]) -> np.ndarray:
    """Mask of the non-dominated rows of ``values`` (rows: trials)."""
    sign = np.array([1.0 if d == "minimize" else -1.0 for d in directions])
    v = values * sign
    keep = np.ones(len(v), dtype=bool)
    for i in range(len(v)):
        dominated = np.all(v <= v[i], axis=1) & np.any(v < v[i], axis=1)
        keep[i] = not np.any(dominated)
    return keep


def utopia_closest(values: np.ndarray, directions: list[str]) -> int:
    """Index of the row closest (Euclidean) to the utopia point, each objective scaled
    to [0, 1] over ``values`` with 0 its best value; ties go to the earlier row."""
    sign = np.array([1.0 if d == "minimize" else -1.0 for d in directions])
    v = values * sign
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    dist = np.sqrt(np.sum(((v - lo) / span) ** 2, axis=1))
    return int(np.argmin(dist))


def _trial_rows(tune: LoadedTune, trials: list) -> tuple[list[str], list[list[object]]]:
    header = ["number", "state", *(f"param:{d.path}" for d in tune.dims),
              *(f"objective:{t.label}" for t in tune.objectives),
              *(f"constraint:{t.label}" for t in tune.constraints),
              *(f"diverged:{c}" for c in tune.controllers), "feasible", "duration_s", "error"]
    rows = []
    retried = {t.system_attrs["retry_history"][-1]: t.number for t in trials
               if t.system_attrs.get("retry_history")}
    for t in trials:
        record = recorded(t)
        metrics = record.get("metrics", {})
        div = record.get("diverged", {})
        values = list(t.values) if t.values is not None else [math.nan] * len(tune.objectives)
        error = t.user_attrs.get("error", "interrupted" if t.user_attrs.get("interrupted")
                                 else "")
        if t.state.name == "FAIL" and not error:
            error = ("lost: its process stopped during the trial (killed, or no heartbeat "
                     "for a minute)") + (f"; queued again as trial {retried[t.number]}"
                                         if t.number in retried else "")
        complete = t.state.name == "COMPLETE"
        rows.append([t.number, t.state.name, *(t.params.get(d.path, "") for d in tune.dims),
                     *values, *(metrics.get(c.label, math.nan) for c in tune.constraints),
                     *(div.get(c, math.nan) for c in tune.controllers),
                     (1 if feasible(t) else 0) if complete else "",
                     record.get("duration_s", math.nan), error.strip().replace("\n", " | ")])
    return header, rows


def _header(tune: LoadedTune, trial: Any, what: str) -> str:
    lines = [f"Tuned by `smcsq tune {tune.source.file}` (study {tune.name!r}): {what}, "
             f"trial {trial.number}.",
             *(f"  {d.path} = {trial.params[d.path]!r}" for d in tune.dims),
             *(f"  {t.label} = {v!r}" for t, v in zip(tune.objectives, trial.values,
                                                      strict=True))]
    if tune.base_spec.uncertain:
        lines.append(f"`smcsq run` of this file simulates the study's Monte Carlo set "
                     f"({tune.realisations} realisations from seed {tune.robust_seed}); "
                     "montecarlo_distributions.csv reproduces the objectives.")
    else:
        lines.append("`smcsq run` of this file reproduces the objectives in metrics.csv.")
    return "\n".join(lines)


def write_outputs(tune: LoadedTune, outcome: TuneOutcome, *, plots: bool,
                  seed: int | None = None) -> list[str]:
    """trials.csv, best.yaml (and pareto/ for several objectives), figures, importances
    and manifest.json, each replaced atomically."""
    from optuna.trial import TrialState

    study = outcome.study
    directory = outcome.directory
    _clean_temporaries(directory)
    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    files = ["trials.csv"]
    header, rows = _trial_rows(tune, trials)
    _replace_with(directory / "trials.csv", lambda p: write_csv(p, header, rows))
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    good = [t for t in complete if feasible(t)]
    directions = [t.direction for t in tune.objectives]
    chosen = None
    front: list = []
    if good:
        values = np.array([t.values for t in good], dtype=float)
        if len(directions) == 1:
            order = np.argsort(values[:, 0] if directions[0] == "minimize" else -values[:, 0],
                               kind="stable")
            chosen = good[int(order[0])]
        else:
            mask = pareto_front(values, directions)
            front = [t for t, m in zip(good, mask, strict=True) if m]
            chosen = front[utopia_closest(values[mask], directions)]
    if chosen is not None:
        what = "best feasible trial" if len(directions) == 1 else (
            "the Pareto point closest to the utopia point")
        text = dump_scenario(tune.best_data(chosen.params, f"{tune.name}_best"),
                             _header(tune, chosen, what))
        _replace_text(directory / "best.yaml", text)
        files.append("best.yaml")
    elif "best.yaml" in outcome.owned:  # the study's own, now stale; never a user's file
        with contextlib.suppress(FileNotFoundError):
            (directory / "best.yaml").unlink()
    # One file per Pareto point, each replaced on its own: pareto/ may hold the user's
    # files too (kept); the study's files of points no longer on the front are removed.
    pareto = {f"pareto/trial-{t.number:05d}.yaml": t for t in front}
    if pareto:
        (directory / "pareto").mkdir(exist_ok=True)
        _clean_temporaries(directory / "pareto")
    for name, t in pareto.items():
        data = tune.best_data(t.params, f"{tune.name}_trial{t.number}")
        _replace_text(directory / name, dump_scenario(data, _header(tune, t, "a Pareto point")))
    for name in sorted(n for n in outcome.owned if n.startswith("pareto/") and n not in pareto):
        with contextlib.suppress(FileNotFoundError):
            (directory / name).unlink()
    with contextlib.suppress(OSError):  # empty once no point is left on the front
        if not pareto and any(n.startswith("pareto/") for n in outcome.owned):
            (directory / "pareto").rmdir()
    files += list(pareto)
    importances = _importances(tune, study, complete)
    if importances:
        rows_i = [(obj, p, v) for obj, d in importances.items() for p, v in d.items()]
        _replace_with(directory / "importance.csv",
                      lambda p: write_csv(p, ("objective", "parameter", "importance"), rows_i))
        files.append("importance.csv")
    if plots:
        files += _figures(tune, outcome, trials, good, front, chosen, importances)
    files.append("manifest.json")
    outcome.chosen = chosen
    outcome.files = files
    manifest = _manifest(tune, outcome, trials, chosen, front, seed, files)
    _replace_text(directory / "manifest.json", dumps_json(manifest) + "\n")
    return files


def _importances(tune: LoadedTune, study: Any, complete: list) -> dict[str, dict[str, float]]:
    """PED-ANOVA importances (optuna's default evaluator) per objective, over the
    complete trials; empty when there are too few of them."""
    import optuna

    if len(complete) < 4 or len(tune.dims) < 1:
        return {}
    out = {}
    for k, t in enumerate(tune.objectives):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                values = optuna.importance.get_param_importances(
                    study, target=(lambda tr, k=k: tr.values[k]))
        except Exception:
            continue
        out[t.label] = {p: float(v) for p, v in values.items()}
    return out


def _finite_or_none(value: float) -> float | None:
    return value if isinstance(value, float) and math.isfinite(value) else None


def _figures(tune: LoadedTune, outcome: TuneOutcome, trials: list, good: list, front: list,
             chosen: Any, importances: dict) -> list[str]:
    from optuna.trial import TrialState

    from ..plots import studies as ps
    from ..plots.labels import Names, parameter_label

    directory = outcome.directory
    files = []
    numbers = np.array([t.number for t in trials], dtype=float)
    values = np.array([list(t.values) if t.state == TrialState.COMPLETE else
                       [math.nan] * len(tune.objectives) for t in trials], dtype=float)
    values = values.reshape(len(trials), len(tune.objectives))
    ok = np.array([t.state == TrialState.COMPLETE and feasible(t) for t in trials], dtype=bool)
    labels = [t.axis_label for t in tune.objectives]
    base = [_finite_or_none(outcome.base.get(t.label, math.nan)) for t in tune.objectives]
    realis = (f"{tune.realisations} realisations per trial" if tune.base_spec.uncertain
              else "one run per trial")
    plant = tune.base_spec.plant
    names = Names(plant.state_names, plant.state_units, plant.input_names, plant.input_units,
                  [plant.state_names[i] for i in tune.base_spec.tracked])
    shown = {d.path: parameter_label(d.path, names) for d in tune.dims}
    if trials:
        _replace_with(directory / "history.png", lambda p: ps.write_history_plot(
            f"{tune.name}: {len(trials)} trials ({tune.sampler}, {realis})", numbers, values,
            ok, labels, [t.direction for t in tune.objectives], base, p))
        files.append("history.png")
    if len(tune.objectives) == 2 and good:
        v_good = np.array([t.values for t in good], dtype=float)
        on_front = np.array([t in front for t in good], dtype=bool)
        bad = np.array([t.values for t in trials if t.state == TrialState.COMPLETE
                        and not feasible(t)], dtype=float).reshape(-1, 2)
        chosen_i = next((i for i, t in enumerate(good) if t is chosen), None)
        _replace_with(directory / "pareto.png", lambda p: ps.write_pareto_plot(
            f"{tune.name}: Pareto front of {len(good)} feasible trials", v_good, on_front,
            chosen_i, labels, base, bad, p))
        files.append("pareto.png")
    if importances:
        _replace_with(directory / "importance.png", lambda p: ps.write_importance_plot(
            f"{tune.name}: parameter importances", importances, p, shown))
        files.append("importance.png")
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    if done:
        params = {}
        for d in tune.dims:
            col = [t.params.get(d.path) for t in done]
            params[d.path] = (np.array(col, dtype=float) if d.kind != "choice"
                              else np.array([str(c) for c in col], dtype=object))
        v = np.array([t.values for t in done], dtype=float).reshape(len(done), -1)
        _replace_with(directory / "parameters.png", lambda p: ps.write_parameters_plot(
            f"{tune.name}: objectives against each parameter", params,
            [d.path for d in tune.dims if d.kind == "log_uniform"], v,
            np.array([feasible(t) for t in done], dtype=bool), labels,
            np.array([t.number for t in done], dtype=float), p, shown))
        files.append("parameters.png")
    return files


def _manifest(tune: LoadedTune, outcome: TuneOutcome, trials: list, chosen: Any, front: list,
              seed: int | None, files: list[str]) -> dict[str, Any]:
    import optuna

    states: dict[str, int] = {}
    for t in trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1

    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return repr(value)
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        return value

    spec = tune.base_spec
    seeds_list = (realisation_seeds(tune.robust_seed, tune.realisations) if spec.uncertain
                  else [tune.robust_seed])
    return clean({
        "study": tune.name, "source": tune.source.file, "fingerprint": tune.fingerprint(),
        "storage": redacted(outcome.storage), "versions": {**versions(),
                                                           "optuna": optuna.__version__},
        "sampler": {"type": tune.sampler, "options": tune.sampler_options,
                    "seed": seed if seed is not None else tune.model.seed,
                    "session_seed_rule": "the seed for a new study; SeedSequence([seed, "
                                         "trials already in the study]).generate_state(1)[0] "
                                         "when a session joins or resumes one"},
        "space": [{"path": d.path, "kind": d.kind, "low": d.low, "high": d.high,
                   "choices": list(d.choices)} for d in tune.dims],
        "objectives": [{"label": t.label, "direction": t.direction, "unit": t.unit,
                        "base": outcome.base.get(t.label)} for t in tune.objectives],
        "constraints": [{"label": t.label, "text": t.bound_text(), "bound": limit,
                         "unit": t.unit, "base": outcome.base.get(t.label)}
                        for t, limit in zip(tune.constraints, outcome.limits, strict=True)]
        + [{"label": f"diverged/{c}", "text": f"fraction of realisations in which {c} "
            "diverged <= 0", "bound": 0.0} for c in tune.controllers],
        "simulated_controllers": list(tune.controllers),
        "monte_carlo": {"realisations": len(seeds_list), "aggregate_default":
                        tune.model.robust.aggregate, "base_seed": tune.robust_seed,
                        "seeds": seeds_list,
                        "seed_derivation": "numpy.random.SeedSequence(base_seed).spawn(N)[i]"
                                           ".generate_state(1, uint64) >> 1",
                        "plant_draw": SEED_DERIVATION if spec.uncertainty is not None else None,
                        "statistics": "over the realisations in which the controller did not "
                                      "diverge; p95 by linear interpolation (numpy.percentile)"},
        "base_design": outcome.base,
        "trials": {"target": tune.model.trials, "by_state": states,
                   "counted": sum(1 for t in trials if finished(t)),
                   "lost": [t.number for t in trials if t.state.name == "FAIL"
                            and "error" not in t.user_attrs
                            and not t.user_attrs.get("interrupted")],
                   "interrupted": outcome.interrupted},
        "sharing": {"claim": "a trial is created only under the study's lock (PostgreSQL: "
                             "an advisory lock; SQLite: flock of study.db.lock) while the "
                             "finished and running trials are fewer than the target",
                    "heartbeat_s": st.HEARTBEAT_S, "grace_s": st.GRACE_S,
                    "lost_trials": "failed, and their parameters queued again (at most "
                                   f"{st.MAX_RETRY} times)"},
        "chosen": None if chosen is None else {"number": chosen.number,
                                               "params": chosen.params,
                                               "values": list(chosen.values)},
        "pareto": [{"number": t.number, "values": list(t.values)} for t in front],
        "warnings": list(tune.warnings), "files": files,
    })


def summary(tune: LoadedTune, outcome: TuneOutcome) -> str:
    """Console lines: what ran, the chosen design and how it compares with the base."""
    study = outcome.study
    trials = study.get_trials(deepcopy=False)
    states: dict[str, int] = {}
    for t in trials:
        states[t.state.name.lower()] = states.get(t.state.name.lower(), 0) + 1
    infeasible = sum(1 for t in trials if t.state.name == "COMPLETE" and not feasible(t))
    lines = [f"{tune.name}: {len(trials)} trials in the study ("
             + ", ".join(f"{n} {s}" for s, n in sorted(states.items()))
             + f"; {infeasible} infeasible), {outcome.ran} run now in {outcome.seconds:.1f} s"
             + f"  ->  {outcome.directory}"]
    chosen = outcome.chosen
    if chosen is None:
        lines.append("  no feasible trial yet: no best.yaml")
        return "\n".join(lines)
    what = "best" if len(tune.objectives) == 1 else "closest to the utopia point"
    params = ", ".join(f"{k}={_short(v)}" for k, v in chosen.params.items())
    lines.append(f"  {what}: trial {chosen.number}  {params}")
    for t, v in zip(tune.objectives, chosen.values, strict=True):
        base = outcome.base.get(t.label, math.nan)
        if v == base:
            cmp = " (the base design itself)"
        elif math.isfinite(base) and base != 0 and v != 0:
            ratio = base / v if t.direction == "minimize" else v / base
            word = "better" if ratio >= 1 else "worse"
            factor = ratio if ratio >= 1 else 1 / ratio
            cmp = f", {factor:.4g}x {word}"
        else:
            cmp = ""
        lines.append(f"  {t.label}: tuned {v:.6g}, base {base:.6g}{cmp}")
    metrics = recorded(chosen).get("metrics", {})
    for t, limit in zip(tune.constraints, outcome.limits, strict=True):
        lines.append(f"  constraint {t.bound_text()} ({limit:.6g}): "
                     f"{metrics.get(t.label, math.nan):.6g}")
    lines.append(f"  -> {outcome.directory / 'best.yaml'} (smcsq run reproduces it)")
    return "\n".join(lines)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else fmt(value)
