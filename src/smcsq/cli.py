"""Command line: ``smcsq run | validate | design | schema | diff | sweep | trim``.

Thin: every command loads and validates its inputs up front (bad input: message on
stderr naming file, field and line, exit status 2, nothing written), then calls the
library. Exit status 0 on success, including runs in which a controller diverged (a
diverged baseline is a finding, reported on the console and in ``metrics.csv``);
``--strict`` makes a divergence exit 1.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import typer

from .errors import InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Sliding mode control of non-square MIMO systems: run, compare and "
                       "sweep scenario files.")

EXIT_INPUT = 2
EXIT_DIVERGED = 1

ScenarioFiles = Annotated[list[Path], typer.Argument(
    exists=True, dir_okay=False, readable=True, help="Scenario YAML file(s).")]


def _output_root(out: Path) -> None:
    """Create ``out`` up front: a path that cannot be a directory is bad input."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(InputError.single(f"cannot create the output folder: {exc.strerror}",
                                      file=str(out))) from None


def _fail(exc: InputError) -> typer.Exit:
    typer.echo(f"error: {exc}".replace("\n", "\nerror: "), err=True)
    return typer.Exit(code=EXIT_INPUT)


def _load_all(files: list[Path]) -> list:
    from .config import load_scenario
    from .simulation import prepare

    loaded, problems = [], []
    for f in files:
        try:
            item = load_scenario(f)
            try:
                prepared = prepare(item.spec)
            except InputError as exc:
                raise item.source.error(exc) from None
            loaded.append((item, prepared))
        except InputError as exc:
            problems.append(exc)
    names: dict[str, Path] = {}
    for item, _ in loaded:
        other = names.get(item.spec.name)
        if other is not None:
            problems.append(InputError.single(
                f"scenario name {item.spec.name!r} is also used by {other}; results would "
                "overwrite each other", ("name",), file=item.source.file))
        names[item.spec.name] = Path(item.source.file)
    if problems:
        raise _fail(InputError.merge(problems))
    return loaded


def _summary(outcome, out_dir: Path | None) -> str:
    """Console table: tracked-state RMS error and control effort per controller."""
    spec = outcome.spec
    plant = spec.plant
    tracked = [plant.state_names[i] for i in spec.tracked]
    index = {(c, v, m): val for _, c, v, m, val in outcome.metrics}
    cols = [f"RMS err {s}" for s in tracked] + [f"effort {u}" for u in plant.input_names] + [
        "effort total"]
    width = max(14, *(len(c) for c in cols)) + 2
    name_w = max(12, *(len(c.name) for c in spec.controllers)) + 2
    lines = [f"{spec.name}" + (f"  ->  {out_dir}" if out_dir else "")]
    lines.append("  " + "controller".ljust(name_w) + "".join(c.rjust(width) for c in cols)
                 + "   status")
    for c in spec.controllers:
        vals = [index.get((c.name, s, "rms_error"), math.nan) for s in tracked]
        vals += [index.get((c.name, u, "control_effort"), math.nan) for u in plant.input_names]
        vals.append(index.get((c.name, "total", "control_effort"), math.nan))
        tr = outcome.trajectories[c.name]
        status = (f"DIVERGED at t = {tr.divergence_time:.4g} s in {tr.divergence_state} "
                  "(metrics up to then)" if tr.diverged else "ok")
        if tr.divergence_reason:  # a nonlinear plant stopped at the edge of its tables
            status = f"STOPPED: {tr.divergence_reason} (metrics up to then)"
        design = outcome.prepared.designs[c.name]
        if design.stability != "stable":
            status += f"  [closed loop {design.stability}]"
        lines.append("  " + c.name.ljust(name_w) + "".join(f"{v:.4g}".rjust(width)
                                                           for v in vals) + "   " + status)
    return "\n".join(lines)


@app.command()
def run(files: ScenarioFiles,
        out: Annotated[Path, typer.Option("--out", "-o", file_okay=False,
                                          help="Results root; each scenario writes "
                                               "OUT/<scenario>/.")] = Path("results"),
        plots: Annotated[bool, typer.Option("--plots/--no-plots",
                                            help="Write PNG plots.")] = True,
        timeseries: Annotated[bool, typer.Option("--timeseries/--no-timeseries",
                                                 help="Write timeseries.csv.")] = True,
        seed: Annotated[int | None, typer.Option(min=0, help="Override the scenario seed.")
                        ] = None,
        monte_carlo: Annotated[int | None, typer.Option(
            "--monte-carlo", min=1, help="Run N disturbance realisations (seeds spawned from "
            "the scenario seed) and write OUT/<scenario>_montecarlo/.")] = None,
        strict: Annotated[bool, typer.Option(help="Exit 1 if any controller diverged.")
                          ] = False) -> None:
    """Simulate scenarios and write metrics, manifest, time series and plots."""
    from .runs import simulate_scenario, with_seed, write_run

    loaded = _load_all(files)
    if monte_carlo is not None:
        deterministic = [item for item, _ in loaded if not item.spec.stochastic]
        if deterministic:
            raise _fail(InputError.merge([InputError.single(
                "--monte-carlo needs a random disturbance (a gust or white_noise); every "
                "realisation of this scenario would be identical", ("gust",),
                file=item.source.file) for item in deterministic]))
    _output_root(out)
    if monte_carlo is not None:
        _monte_carlo(loaded, out, monte_carlo, seed, plots, strict)
        return
    any_diverged = False
    for item, prepared in loaded:
        spec, resolved = with_seed(item.spec, item.resolved(), seed)
        if spec is not item.spec:
            from .simulation import prepare

            prepared = prepare(spec)
        for w in prepared.warnings:
            typer.echo(f"warning: {spec.name}: {w}", err=True)
        outcome = simulate_scenario(spec, prepared)
        write_run(outcome, out / spec.name, resolved=resolved, source=item.source.file,
                  plots=plots and item.output.plots,
                  timeseries=timeseries and item.output.timeseries,
                  stride=item.output.timeseries_stride)
        typer.echo(_summary(outcome, out / spec.name))
        if outcome.diverged:
            any_diverged = True
            typer.echo(f"  note: {', '.join(outcome.diverged)} diverged; see metrics.csv "
                       "(diverged = 1, divergence_time)")
            left = [n for n, tr in outcome.trajectories.items() if tr.divergence_reason]
            if left:
                typer.echo(f"  note: {', '.join(left)} left the nonlinear plant's data range "
                           "(stopped like a divergence; metrics.csv: left_data_range)")
    if strict and any_diverged:
        raise typer.Exit(code=EXIT_DIVERGED)


def _monte_carlo(loaded: list, out: Path, count: int, seed: int | None, plots: bool,
                 strict: bool) -> None:
    from .montecarlo import run_monte_carlo
    from .runs import with_seed, write_monte_carlo

    any_diverged = False
    for item, _ in loaded:
        spec, resolved = with_seed(item.spec, item.resolved(), seed)
        mc = run_monte_carlo(spec, count)
        target = out / f"{spec.name}_montecarlo"
        write_monte_carlo(mc, target, resolved=resolved, source=item.source.file,
                          plots=plots and item.output.plots)
        summary = mc.summary().set_index(["controller", "variable", "metric"])
        tracked = [spec.plant.state_names[i] for i in spec.tracked]
        typer.echo(f"{spec.name}: {count} realisations (base seed {spec.seed})  ->  {target}")
        head = "  " + "controller".ljust(18) + "".join(
            f"RMS err {s} mean (std)".rjust(30) for s in tracked) + "effort mean (std)".rjust(
            24) + "   diverged"
        typer.echo(head)
        diverged = mc.diverged_counts()
        for c in spec.controllers:
            cells = []
            for s in [*tracked, "total"]:
                metric = "rms_error" if s != "total" else "control_effort"
                row = summary.loc[(c.name, s, metric)]
                cells.append(f"{row['mean']:.4g} ({row['std']:.2g})")
            widths = [30] * len(tracked) + [24]
            typer.echo("  " + c.name.ljust(18) + "".join(
                cell.rjust(w) for cell, w in zip(cells, widths, strict=True))
                + f"   {diverged.get(c.name, 0)}/{count}")
            any_diverged |= diverged.get(c.name, 0) > 0
    if strict and any_diverged:
        raise typer.Exit(code=EXIT_DIVERGED)


@app.command()
def validate(files: ScenarioFiles) -> None:
    """Check scenario files (schema, names, shapes, design conditions); run nothing."""
    loaded = _load_all(files)
    for item, _ in loaded:
        typer.echo(f"ok: {item.source.file} (scenario {item.spec.name!r}, "
                   f"{item.spec.plant.n} states, {item.spec.plant.m} inputs, "
                   f"{len(item.spec.controllers)} controllers)")


@app.command()
def design(file: Annotated[Path, typer.Argument(exists=True, dir_okay=False,
                                                help="Scenario YAML file.")]) -> None:
    """Print K, T, the law matrix, closed-loop eigenvalues and condition numbers."""
    import numpy as np

    from .simulation import controller_facts, faulted_eigenvalues

    (item, prepared), = _load_all([file])
    spec = item.spec
    np.set_printoptions(precision=4, suppress=True, linewidth=110)
    typer.echo(f"scenario {spec.name}: plant {spec.plant.name}, n = {spec.plant.n}, "
               f"m = {spec.plant.m}, gamma = {spec.design.gamma:g}")
    shown: dict[int, str] = {}
    for c in spec.controllers:
        d = prepared.designs[c.name]
        if id(d) in shown:
            continue
        shown[id(d)] = c.name
        same = [o.name for o in spec.controllers if prepared.designs[o.name] is d]
        title = c.law if same == [c.law] or c.design is None else f"{c.law} ({', '.join(same)})"
        typer.echo(f"\n== {title} ==")
        for label, M in (("K (LQR gain)", d.K), ("T (squaring matrix, eq. 74)", d.T),
                         ("law matrix L: u = -L[(A+gI)x - g x_d - xdot_d]", d.L),
                         ("feedback Kx: u = -Kx x + ...", d.Kx)):
            if M is not None:
                typer.echo(f"{label}:\n{np.array2string(np.asarray(M))}")
        typer.echo(f"inverted matrix:\n{np.array2string(np.asarray(d.inverted))}")
        typer.echo(f"condition number of inverted matrix: {d.condition_number:.6g}")
        eig = d.closed_loop_eigenvalues
        eig = eig[np.lexsort((eig.imag, eig.real))]
        typer.echo(f"closed-loop eigenvalues (A - B Kx): {np.array2string(eig)}")
        typer.echo(f"stability: {d.stability} (max real part {np.max(eig.real):.6g})")
        faulted = faulted_eigenvalues(spec.plant, d, spec)
        if faulted is not None:
            typer.echo(f"with the scenario's actuator effectiveness: max real part "
                       f"{np.max(faulted.real):.6g}")
    typer.echo("\n== delay margins (smallest uniform input delay that destabilises the "
               "loop) ==")
    for c in spec.controllers:
        facts = controller_facts(prepared, c.name)
        rows = [("", facts["delay_margin"])]
        for k, stage in enumerate(facts.get("reconfiguration", [])):  # type: ignore[attr-defined]
            rows.append((f" after the switch at t = {stage['switch_time']:g} s",
                         stage["delay_margin"]))
            if k == 0:
                typer.echo(f"{c.name}: reconfigures at t = {stage['switch_time']:g} s "
                           f"(believed effectiveness {stage['believed_effectiveness']})")
        for label, dm in rows:
            typer.echo(f"{c.name}{label}: {_margin_text(dm)}")  # type: ignore[arg-type]


def _margin_text(dm: dict) -> str:
    tau, w, note = dm["delay_s"], dm["crossover_rad_s"], dm["note"]
    if not math.isfinite(tau):
        return f"none ({note})" if math.isinf(tau) else f"not computed ({note})"
    if tau == 0:
        return f"0 ({note})"
    return f"{tau * 1e3:.4g} ms at {w:.4g} rad/s" + (f" ({note})" if note else "")


@app.command()
def schema(sweep: Annotated[bool, typer.Option(help="Schema of sweep files instead.")]
           = False) -> None:
    """Print the JSON schema of the scenario (or sweep) file format."""
    from . import config

    if sweep:
        from .config.sweep import SweepModel

        typer.echo(config.schema(SweepModel))
    else:
        typer.echo(config.schema())


@app.command()
def sweep(file: Annotated[Path, typer.Argument(exists=True, dir_okay=False,
                                               help="Sweep YAML file.")],
          out: Annotated[Path, typer.Option("--out", "-o", file_okay=False,
                                            help="Results root; the sweep writes "
                                                 "OUT/<sweep>/.")] = Path("results/sweeps"),
          jobs: Annotated[int | None, typer.Option(min=1, help="Worker processes (default: "
                                                   "the number of cores; 1 runs in-process).")
                          ] = None,
          executor: Annotated[str, typer.Option(help="local (process pool) or dask.")
                              ] = "local",
          scheduler: Annotated[str | None, typer.Option(help="Dask scheduler address, e.g. "
                                                        "tcp://host:8786.")] = None,
          resume: Annotated[bool, typer.Option(help="Skip points whose directory is complete "
                                               "and whose ID matches.")] = False,
          plots: Annotated[bool | None, typer.Option("--plots/--no-plots",
                                                     help="Per-point plots (default: the "
                                                          "sweep file's, off).")] = None,
          timeseries: Annotated[bool | None, typer.Option(
              "--timeseries/--no-timeseries", help="Per-point timeseries.csv.")] = None,
          batch: Annotated[int | None, typer.Option(min=1, help="Points per task.")] = None
          ) -> None:
    """Run a sweep: every point validated first, then run in parallel; writes
    sweep.csv, tables/ and per-point directories. Exit 1 if any point failed."""
    import os

    from .config.sweep import load_sweep
    from .sweeps import run_sweep

    if executor not in ("local", "dask"):
        raise typer.BadParameter("choose local or dask", param_hint="--executor")
    if executor == "dask" and not scheduler:
        raise typer.BadParameter("the dask executor needs --scheduler ADDRESS",
                                 param_hint="--scheduler")
    try:
        loaded = load_sweep(file)
    except InputError as exc:
        raise _fail(exc) from None
    _output_root(out)
    workers = jobs or os.cpu_count() or 1
    kind = executor if executor == "dask" else ("serial" if workers == 1 else "local")
    typer.echo(f"sweep {loaded.name}: {len(loaded.points)} points ({loaded.model.mode} over "
               f"{', '.join(loaded.axis_names)}), executor {kind}"
               + (f" x{workers}" if kind == "local" else ""), err=True)
    try:
        outcome = run_sweep(loaded, out, executor=kind, jobs=workers, scheduler=scheduler,
                            resume=resume, plots=plots, timeseries=timeseries, batch=batch)
    except InputError as exc:
        raise _fail(exc) from None
    rate = outcome.ran / outcome.seconds if outcome.seconds > 0 else float("nan")
    typer.echo(f"{loaded.name}: ran {outcome.ran}, skipped {outcome.skipped} (resume), "
               f"failed {len(outcome.failed)}, with a diverged controller "
               f"{outcome.diverged_points}; {outcome.seconds:.1f} s ({rate:.1f} points/s)  ->  "
               f"{outcome.directory}")
    for name, error in outcome.failed[:5]:
        typer.echo(f"  failed: {name}: {error.strip().splitlines()[-1]}", err=True)
    if outcome.failed:
        raise typer.Exit(code=1)


@app.command()
def diff(reference: Annotated[Path, typer.Argument(help="Reference results (dir or CSV).")],
         candidate: Annotated[Path, typer.Argument(help="Results to compare (dir or CSV).")],
         rtol: Annotated[float, typer.Option(min=0.0, help="Relative tolerance.")] = 1e-9,
         atol: Annotated[float, typer.Option(min=0.0, help="Absolute tolerance.")] = 1e-12,
         max_lines: Annotated[int, typer.Option(min=1, help="Differences shown per file.")]
         = 50) -> None:
    """Compare result trees or CSV files; exit 0 same, 1 different, 2 bad input."""
    from .diff import diff_results

    try:
        report = diff_results(reference, candidate, rtol=rtol, atol=atol)
    except InputError as exc:
        raise _fail(exc) from None
    typer.echo(report.render(max_lines=max_lines))
    if not report.same:
        raise typer.Exit(code=1)


_TRIM_OPTIONS = {"vt": "--vt", "altitude": "--altitude", "gamma": "--gamma", "xcg": "--xcg"}


@app.command("trim")
def trim_command(
        vt: Annotated[float, typer.Option("--vt", help="True airspeed V_t (ft/s).")],
        altitude: Annotated[float, typer.Option("--altitude", help="Altitude h (ft), "
                                                "0 to 50000.")],
        gamma: Annotated[float, typer.Option("--gamma", help="Flight-path angle (deg).")
                         ] = 0.0,
        xcg: Annotated[float, typer.Option("--xcg", help="Centre of gravity (fraction of "
                                           "cbar); 0.35 is the book's nominal, its Example "
                                           "3.8-1 uses 0.30.")] = 0.35,
        linearise: Annotated[bool, typer.Option("--linearise/--no-linearise",
                                                help="Also print the linear model.")] = True,
        form: Annotated[str, typer.Option("--form", help="Linear model in the book's states "
                                          "[V_t, alpha, theta, q] ('book'), in smcsq's "
                                          "[V_t, gamma_fp, q, theta] ('flight-path'), or "
                                          "both.")] = "both",
        power: Annotated[bool, typer.Option("--power/--no-power", help="Keep the engine "
                                            "power-lag state (default: eliminated, as the "
                                            "published model).")] = False,
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of "
                                               "tables.")] = False) -> None:
    """Trim the nonlinear Stevens & Lewis F-16 (longitudinal) and linearise it there."""
    import json
    import math

    from .f16 import report
    from .f16.linearise import linearise as linearise_at
    from .f16.model import F16Parameters
    from .f16.trim import trim

    if form not in ("book", "flight-path", "both"):
        raise typer.BadParameter("choose book, flight-path or both", param_hint="--form")
    try:
        point = trim(vt, altitude, math.radians(gamma), params=F16Parameters(xcg=xcg))
    except InputError as exc:
        lines = [f"{_TRIM_OPTIONS.get(str(p.path[0]), str(p.path[0])) + ': ' if p.path else ''}"
                 f"{p.message}" for p in exc.problems]
        typer.echo("\n".join(f"error: {line}" for line in lines), err=True)
        raise typer.Exit(code=EXIT_INPUT) from None
    lin = linearise_at(point, power=power) if linearise else None
    if json_out:
        typer.echo(json.dumps(report.as_json(point, lin, form), indent=2))
        return
    typer.echo(report.trim_text(point))
    if lin is not None:
        typer.echo("")
        typer.echo(report.linear_text(lin, form))


def main() -> None:
    """Console entry point: the typer app, with any bad input that escaped a command
    still reported as a message and exit status 2 rather than a traceback."""
    try:
        app()
    except InputError as exc:
        typer.echo(f"error: {exc}".replace("\n", "\nerror: "), err=True)
        sys.exit(EXIT_INPUT)
