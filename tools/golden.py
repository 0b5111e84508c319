"""Golden results: the committed metrics of the canonical scenarios.

A developer tool of the repository, not part of the package: ``python -m tools.golden
--write`` (``make golden``) regenerates ``results/``; the test suite calls
:func:`generate` into a temporary folder and diffs it against the
committed files with each file's :func:`tolerance`. Golden files catch *change*; the
correctness tests check the numbers against independent computations.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from smcsq.base.spec import ControllerSpec, Design, frozen_array
from smcsq.files.config import load_scenario
from smcsq.files.precision import changed_cells, install, metrics_tolerance, tolerance
from smcsq.files.precision import switching_controllers as _switching
from smcsq.models.plants import Plant
from smcsq.simulation.scenario import ScenarioSpec
from smcsq.studies.runs import simulate_scenario, write_run

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
RESULTS = ROOT / "results"
SWEEP_RESULTS = RESULTS / "sweeps"
# Sweeps whose full tidy sweep.csv is committed; for the others only tables/ (small).
FULL_SWEEPS = frozenset({"msd_tracked_state", "aircraft_tracked_state"})

# The stated precision of each golden file (and of any metrics file) lives in
# smcsq.files.precision, with the measurements behind it; the comparison there is the one a run
# applies before it replaces a committed file, so `make run` leaves a file alone exactly
# when the golden test passes.


def canonical_configs(configs: Path = CONFIGS) -> list[Path]:
    """Every scenario file directly under ``configs/``, then those under
    ``configs/realistic/`` (issue 27: the thesis's aircraft scenarios at realistic
    amplitudes with the surfaces' limits)."""
    return sorted(configs.glob("*.yaml")) + sorted((configs / "realistic").glob("*.yaml"))


def generate(out: Path, configs: list[Path] | None = None) -> list[Path]:
    """Run each canonical scenario, writing only ``metrics.csv`` and the manifest."""
    written = []
    for path in configs if configs is not None else canonical_configs():
        loaded = load_scenario(path)
        outcome = simulate_scenario(loaded.spec)
        write_run(outcome, out / loaded.spec.name, resolved=loaded.resolved(),
                  source=str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
                  plots=False, timeseries=False, stride=1)
        written.append(out / loaded.spec.name)
    return written


def canonical_sweeps(configs: Path = CONFIGS) -> list[Path]:
    return sorted((configs / "sweeps").glob("*.yaml"))


def generate_sweeps(out: Path, sweeps: list[Path] | None = None, jobs: int = 2
                    ) -> list[Path]:
    """Run each canonical sweep into ``out/<sweep>/``; returns the sweep directories."""
    from smcsq.files.config.sweep import load_sweep
    from smcsq.studies.sweeps import run_sweep

    dirs = []
    for path in sweeps if sweeps is not None else canonical_sweeps():
        sweep = load_sweep(path)
        outcome = run_sweep(sweep, out, executor="local" if jobs > 1 else "serial", jobs=jobs,
                            progress=open(os.devnull, "w"))  # noqa: SIM115
        dirs.append(outcome.directory)
    return dirs


def golden_sweep_files(sweep_dir: Path) -> list[Path]:
    """The files of a sweep directory that are committed."""
    files = sorted((sweep_dir / "tables").glob("*.csv"))
    if sweep_dir.name in FULL_SWEEPS:
        files.append(sweep_dir / "sweep.csv")
    return files


def switching_controllers(name: str, configs: Path = CONFIGS) -> set[str]:
    """Controllers of scenario ``name`` that use the discontinuous sign law."""
    path = configs / f"{name}.yaml"
    if not path.exists():
        path = configs / "realistic" / f"{name}.yaml"
    return set(_switching(load_scenario(path).spec.controllers))


def compare(committed: Path, generated: Path, switching: set[str]) -> list[str]:
    """What differs between two ``metrics.csv`` at the scenario's stated precision (the
    scenario being the folder name; :func:`smcsq.files.precision.changed_cells`): pointwise for
    every controller but those in ``switching``, which are compared on invariants.
    Empty when they agree."""
    return changed_cells(committed, generated,
                         metrics_tolerance(committed.parent.name, switching))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite results/")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if not args.write and args.out == RESULTS:
        parser.error("pass --write to overwrite the committed results/")
    for d in generate(args.out):
        print(f"wrote {d / 'metrics.csv'}")
    sweeps_out = args.out / "sweeps"
    with tempfile.TemporaryDirectory() as tmp:
        for d in generate_sweeps(Path(tmp)):
            target = sweeps_out / d.name
            for f in golden_sweep_files(d):
                dest = target / f.relative_to(d)
                dest.parent.mkdir(parents=True, exist_ok=True)
                tmp = dest.with_name(f".{dest.name}.tmp")
                shutil.copyfile(f, tmp)
                install(tmp, dest, tolerance(d.name))
                print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


# --- Checks of the tolerances (used by the tests and benchmarks/golden_tolerances.py) ----

def permuted(spec: ScenarioSpec, states: Sequence[int], inputs: Sequence[int]
             ) -> ScenarioSpec:
    """The same experiment with the states and inputs renumbered (``states[k]`` is the old
    index of new state ``k``). Nothing changes mathematically, but every matrix product,
    solve and Riccati iteration sums in another order: the spread of the results is the
    rounding a machine with another BLAS (blocking, threads, SIMD width) may show."""
    p, q = np.asarray(states), np.asarray(inputs)
    new_state, new_input = np.argsort(p), np.argsort(q)

    def plant(pl: Plant | None) -> Plant | None:
        if pl is None:
            return None
        air = pl.airdata
        if air is not None:
            air = dataclasses.replace(air, airspeed=int(new_state[air.airspeed]),
                                      flight_path=int(new_state[air.flight_path]),
                                      pitch=int(new_state[air.pitch]))
        return dataclasses.replace(
            pl, A=frozen_array(pl.A[np.ix_(p, p)]), B=frozen_array(pl.B[np.ix_(p, q)]),
            C=None if pl.C is None else frozen_array(pl.C[:, p]), airdata=air,
            state_names=tuple(pl.state_names[i] for i in p),
            state_units=tuple(pl.state_units[i] for i in p),
            input_names=tuple(pl.input_names[j] for j in q),
            input_units=tuple(pl.input_units[j] for j in q))

    def design(d: Design | None) -> Design | None:
        if d is None:
            return None
        return dataclasses.replace(d, Q=frozen_array(d.Q[np.ix_(p, p)]),
                                   R=frozen_array(d.R[np.ix_(q, q)]))

    disturbances = tuple(dataclasses.replace(
        d, index=int(new_input[d.index] if d.target == "input" else new_state[d.index]))
        for d in spec.disturbances)
    meas = spec.measurement
    if meas is not None:  # the sensors' rows over the renumbered states
        meas = dataclasses.replace(meas, C=frozen_array(meas.C[:, p]))

    def estimator(c: ControllerSpec) -> ControllerSpec:
        r = c.reconfigure
        if r is not None and r.detect is not None:  # the detector's candidate inputs
            c = dataclasses.replace(c, reconfigure=dataclasses.replace(
                r, detect=dataclasses.replace(r.detect, inputs=tuple(
                    int(new_input[j]) for j in r.detect.inputs))))
        e = c.estimator
        if e is None or not e.process_noise:
            return c
        return dataclasses.replace(c, estimator=dataclasses.replace(
            e, process_noise=tuple(e.process_noise[i] for i in p)))

    return dataclasses.replace(
        spec, plant=plant(spec.plant), design_plant=plant(spec.design_plant),
        design=design(spec.design),
        controllers=tuple(dataclasses.replace(estimator(c), design=design(c.design))
                          for c in spec.controllers), measurement=meas,
        references=tuple(spec.references[i] for i in p), x0=frozen_array(spec.x0[p]),
        actuators=tuple(spec.actuators[j] for j in q), disturbances=disturbances,
        tracked=tuple(int(new_state[i]) for i in spec.tracked))


def unpermute_rows(rows: Sequence[tuple], spec: ScenarioSpec, states: Sequence[int],
                   inputs: Sequence[int]) -> list[tuple]:
    """Metric rows of a :func:`permuted` run, with the sliding variables renamed back: a
    law's ``s_k`` follows the state order (``n`` components, pseudo-inverse law) or the
    input order (``m`` components, squaring laws), which the renumbering changed."""
    n, m = spec.plant.n, spec.plant.m
    width: dict[str, int] = {}
    for _, controller, variable, *_ in rows:
        if variable[:1] == "s" and variable[1:].isdigit():
            width[controller] = max(width.get(controller, 0), int(variable[1:]))
    out = []
    for scenario, controller, variable, metric, *rest in rows:  # rest: value, unit
        if variable[:1] == "s" and variable[1:].isdigit():
            order = states if width[controller] == n else inputs
            assert width[controller] in (n, m)
            variable = f"s{order[int(variable[1:]) - 1] + 1}"
        if metric == "isolated_input" and rest[0] > 0:  # an input's number, renumbered
            rest = [float(inputs[round(rest[0]) - 1] + 1), *rest[1:]]
        out.append((scenario, controller, variable, metric, *rest))
    return out


def gains_changed(spec: ScenarioSpec, relative: float) -> ScenarioSpec:
    """The experiment with every controller designed for a B larger by ``relative``:
    the pseudo-inverse law's gains shrink by exactly that factor, the LQR-based laws'
    gains change by about as much. A real change the golden comparison must notice."""
    nominal = spec.nominal_plant
    return dataclasses.replace(spec, design_plant=dataclasses.replace(
        nominal, B=frozen_array(nominal.B * (1.0 + relative))))
