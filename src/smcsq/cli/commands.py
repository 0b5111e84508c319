"""Command line: ``smcsq run | validate | design | list | schema | sweep | tune | diff |
trim | compare | report``.

Thin: every command loads and validates its inputs up front (bad input: message on
stderr naming file, field and line -- or the ``--set`` override -- exit status 2,
nothing written), then calls the library. Exit status 0 on success, including runs in
which a controller diverged (a diverged baseline is a finding, reported on the
console and in ``metrics.csv``); ``--strict`` makes a divergence exit 1. Ctrl-C ends
a command with a line saying how far it got, exit status 130, no traceback.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

from ..base.errors import InputError

EXIT_INPUT = 2
EXIT_DIVERGED = 1
EXIT_INTERRUPTED = 130


# --- Help without typer's type annotations ---------------------------------------------
# typer 0.29 prints `{files}...`, `<list[Path]>` and `<bool>` in usage and help; these
# parameter classes print FILE..., a metavar for options that take a value and nothing
# for flags, as click and argparse tools do.

class _Argument(TyperArgument):
    def display_type_rich(self, ctx: Any) -> str | None:
        return None

    def _usage_display_name(self) -> str:
        name = self.display_name_raw.upper()
        name = name if self.required else f"[{name}]"
        return name + ("..." if self.nargs != 1 else "")

    def _rich_display_name(self) -> str:
        return self.display_name_raw.upper() + ("..." if self.nargs != 1 else "")


class _Option(TyperOption):
    def display_type_rich(self, ctx: Any) -> str | None:
        if self.is_flag or self.count:
            return None
        if self.metavar is not None:
            return self.metavar
        desc = getattr(self, "type_descriptor", None)
        if desc is not None and desc.is_path:
            return desc.path_type.upper()
        kind = getattr(getattr(desc, "annotation", None), "__name__", "value")
        return {"int": "N", "float": "X", "str": "TEXT"}.get(kind, kind.upper())


def _plain_params(params: list) -> list:
    for p in params:
        if type(p) is TyperArgument:
            p.__class__ = _Argument
        elif type(p) is TyperOption:
            p.__class__ = _Option
    return params


class _Command(TyperCommand):
    def get_params(self, ctx: Any) -> list:
        return _plain_params(super().get_params(ctx))


class _Group(TyperGroup):
    command_class = _Command

    def get_params(self, ctx: Any) -> list:
        return _plain_params(super().get_params(ctx))


app = typer.Typer(cls=_Group, no_args_is_help=True, pretty_exceptions_enable=False,
                  add_completion=True,
                  help="Sliding mode control of non-square MIMO systems: run, compare and "
                       "sweep scenario files.")


def _version(value: bool) -> None:
    if value:
        from ..base.version import __version__

        typer.echo(f"smcsq {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="Print the version and exit.")] = False) -> None:
    """Sliding mode control of non-square MIMO systems: run, compare and sweep scenario
    files."""


def command(name: str | None = None) -> Any:
    """``app.command`` with the plain-help command class."""
    return app.command(name, cls=_Command)


ScenarioFiles = Annotated[list[Path], typer.Argument(
    exists=True, dir_okay=False, readable=True, metavar="FILE",
    help="Scenario YAML file(s).")]
SetOption = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="PATH=VALUE",
    help="Override a field (repeatable), with the dotted paths of sweep axes: "
         "--set design.gamma=30 --set 'controllers=\\[squaring]'. Values are YAML.")]
NameOption = Annotated[str | None, typer.Option(
    "--name", metavar="NAME",
    help="Name of the scenario and its results folder (default: the file's 'name:' or "
         "its file name), so that a changed copy does not overwrite the original's "
         "results.")]


# --- Shared helpers --------------------------------------------------------------------

def _colour() -> bool:
    return "NO_COLOR" not in os.environ


def _style(text: str, role: str) -> str:
    """Colour on a terminal (click strips it from anything else); NO_COLOR honoured."""
    if not _colour():
        return text
    colours = {"ok": dict(fg="green"), "bad": dict(fg="red", bold=True),
               "warn": dict(fg="yellow"), "head": dict(bold=True)}
    return typer.style(text, **colours.get(role, {}))  # type: ignore[arg-type]


def _out_path(text: str | Path) -> Path:
    """``--out``'s value: a path, never the empty one (which would be the current folder,
    silently)."""
    if isinstance(text, Path):  # the default
        return text
    if not text.strip():
        raise typer.BadParameter("an empty path is no output folder (give . for the "
                                 "current one)")
    return Path(text)


def _output_root(out: Path) -> None:
    """Check, before anything is simulated, that ``out`` is or can be made a writable
    directory: a path that cannot is bad input. Nothing is created here (the writers make
    the folders they fill), so a command refused later leaves nothing behind."""
    import errno
    import tempfile

    ancestor = out
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    try:
        if not ancestor.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "not a directory", str(ancestor))
        with tempfile.TemporaryDirectory(dir=ancestor, prefix=".smcsq-write-test-"):
            pass
    except OSError as exc:
        raise _fail(InputError.single(f"cannot write into the output folder: "
                                      f"{exc.strerror or exc}", file=str(out))) from None


FIGURE_FORMATS = ("png", "pdf", "svg")  # smcsq.plots.FORMATS (not imported: matplotlib)


def _formats(text: str) -> tuple[str, ...]:
    """``png,pdf`` -> ``("png", "pdf")``; anything else is bad input (exit 2)."""
    parts = tuple(dict.fromkeys(p.strip().lower() for p in text.split(",") if p.strip()))
    bad = [p for p in parts if p not in FIGURE_FORMATS]
    if bad or not parts:
        raise typer.BadParameter(f"unknown figure format {', '.join(bad) or repr(text)}; "
                                 f"valid: {', '.join(FIGURE_FORMATS)} (comma-separated)",
                                 param_hint="--format")
    return parts


# PNG resolution; the figures (drawn in other processes too) read it from SMCSQ_DPI.
DpiOption = Annotated[int | None, typer.Option(
    "--dpi", metavar="N", help="PNG resolution in dots per inch, 50 to 1200 (default "
    "200, or SMCSQ_DPI).")]


def _dpi(dpi: int | None) -> None:
    if dpi is not None:
        if not 50 <= dpi <= 1200:  # (checked here: a range in the metavar widens --help)
            raise typer.BadParameter(f"{dpi} is not in 50..1200", param_hint="--dpi")
        os.environ["SMCSQ_DPI"] = str(dpi)


# The --jobs rule (smcsq.base.workers.worker_count), said once for every command's help.
JOBS_RULE = ("default: the usable cores; never more than the usable cores (the CPU "
             "affinity) nor than there are {what}")
ExecutorOption = Annotated[str, typer.Option(
    metavar="local|dask", help="local (processes here, --jobs) or dask (the cluster at "
    "--scheduler; pip install 'smcsq\\[dask]').")]
SchedulerOption = Annotated[str | None, typer.Option(
    metavar="ADDRESS", help="Dask scheduler address, e.g. tcp://host:8786 (with --executor "
    "dask).")]


def _scheduler(executor: str, scheduler: str | None) -> str | None:
    """The scheduler to send the work to (None: local), checked to answer before anything
    is written (a client would wait half a minute, then fail in the middle)."""
    from ..studies.cluster import reach

    if executor not in ("local", "dask"):
        raise typer.BadParameter("choose local or dask", param_hint="--executor")
    if executor == "dask" and not scheduler:
        raise typer.BadParameter("the dask executor needs --scheduler ADDRESS",
                                 param_hint="--scheduler")
    if executor != "dask":
        if scheduler:
            raise typer.BadParameter("--scheduler goes with --executor dask",
                                     param_hint="--scheduler")
        return None
    try:
        reach(scheduler)  # type: ignore[arg-type]
    except InputError as exc:
        raise _fail(exc) from None
    return scheduler


def _check_targets(targets: list[tuple[Path, str]]) -> None:
    """Before anything runs: no target may hold another command's results."""
    from ..files.results import check_replaceable

    problems = []
    for target, kind in targets:
        try:
            check_replaceable(target, kind)
        except InputError as exc:
            problems.append(exc)
    if problems:
        raise _fail(InputError.merge(problems))


def _fail(exc: InputError) -> typer.Exit:
    typer.echo(f"error: {exc}".replace("\n", "\nerror: "), err=True)
    return typer.Exit(code=EXIT_INPUT)


def _interrupted(message: str) -> typer.Exit:
    typer.echo(f"\n{message}", err=True)
    return typer.Exit(code=EXIT_INTERRUPTED)


def _warn(context: str, messages: list[str]) -> None:
    from .console import wrap

    for w in messages:
        lines = wrap(f"warning: {context}: {w}", indent="")
        typer.echo(_style(lines[0], "warn") + "".join("\n" + line for line in lines[1:]),
                   err=True)


def _overrides(sets: list[str] | None, name: str | None) -> tuple:
    from ..files.config.overrides import parse_overrides

    try:
        return parse_overrides(sets, name)
    except InputError as exc:
        raise _fail(exc) from None


def _load_all(files: list[Path], overrides: tuple = ()) -> list:
    """Every scenario loaded and designed, or exit 2 with every file's problems."""
    loaded, problems = _load_checked(files, overrides)
    if problems:
        raise _fail(InputError.merge(problems))
    return loaded


def _load_checked(files: list[Path], overrides: tuple = ()
                  ) -> tuple[list, list[InputError]]:
    from ..files.config import load_scenario
    from ..simulation.runner import prepare

    loaded, problems = [], []
    for f in files:
        try:
            item = load_scenario(f, overrides)
            try:
                prepared = prepare(item.spec)
            except InputError as exc:
                from ..files.config.overrides import attribute

                raise attribute(item.source.error(exc), overrides) from None
            loaded.append((item, prepared))
        except InputError as exc:
            problems.append(exc)
    names: dict[str, Path] = {}
    for item, _ in loaded:
        other = names.get(item.spec.name)
        if other is not None:
            problems.append(InputError.single(
                f"scenario name {item.spec.name!r} is also used by {other}; results would "
                "overwrite each other (set --name, or 'name:' in one of them)", ("name",),
                file=item.source.file))
        names[item.spec.name] = Path(item.source.file)
    return loaded, problems


def _one_name(name: str | None, files: list[Path]) -> None:
    if name is not None and len(files) > 1:
        raise typer.BadParameter("--name names one scenario; give one file",
                                 param_hint="--name")


# --- Commands --------------------------------------------------------------------------

def _golden_sweep(root: Path) -> bool:
    """``root`` holds what results/ commits of a sweep: ``sweep.csv``, ``tables/`` of CSV
    files and the realistic sweeps' ``map.csv`` (``tools/realistic_map.py``), nothing
    else (a fresh clone's ``make sweep`` replaces it)."""
    try:
        entries = {p.name for p in root.iterdir()}
        tables = list((root / "tables").iterdir()) if "tables" in entries else []
    except OSError:
        return False
    return bool(entries) and entries <= {"sweep.csv", "tables", "map.csv"} and all(
        t.is_file() and t.suffix == ".csv" for t in tables)


@command()
def run(files: ScenarioFiles,
        out: Annotated[Path, typer.Option("--out", "-o", parser=_out_path, metavar="DIRECTORY",
                                          help="Results root; each scenario writes "
                                               "OUT/<scenario>/.")] = Path("results"),
        sets: SetOption = None,
        name: NameOption = None,
        plots: Annotated[bool, typer.Option("--plots/--no-plots",
                                            help="Write the figures (in the --format "
                                                 "formats). --no-plots replaces a "
                                                 "previous run's folder, plots included "
                                                 "(it says so).")] = True,
        timeseries: Annotated[bool, typer.Option("--timeseries/--no-timeseries",
                                                 help="Write timeseries.csv.")] = True,
        seed: Annotated[int | None, typer.Option(min=0, metavar="SEED",
                                                 help="Override the scenario seed "
                                                      "(below 2^63).")] = None,
        monte_carlo: Annotated[int | None, typer.Option(
            "--monte-carlo", min=1, metavar="N", help="Run N realisations (disturbance "
            "seeds and, with 'uncertainty', drawn plants, spawned from the scenario seed) "
            "and write OUT/<scenario>_montecarlo/ (default: the scenario's "
            "monte_carlo.realisations).")] = None,
        jobs: Annotated[int | None, typer.Option(
            min=1, metavar="N", help="Processes sharing out a Monte Carlo's batches of 16 "
            "realisations (" + JOBS_RULE.format(what="batches") + "; the results do not "
            "depend on it).")] = None,
        executor: ExecutorOption = "local",
        scheduler: SchedulerOption = None,
        strict: Annotated[bool, typer.Option("--strict",
                                             help="Exit 1 if any controller diverged.")
                          ] = False,
        figure_format: Annotated[str, typer.Option(
            "--format", metavar="FORMATS", help="Figure formats, comma-separated: png, "
            "pdf, svg (vector figures for papers).")] = "png",
        dpi: DpiOption = None) -> None:
    """Simulate scenarios and write metrics, manifest, time series and plots."""
    _dpi(dpi)
    if seed is not None and seed >= 2 ** 63:
        raise typer.BadParameter(f"{seed} is not below 2^63 (the seeds of scenario files "
                                 "are 63-bit)", param_hint="--seed")
    formats = _formats(figure_format)
    _one_name(name, files)
    address = _scheduler(executor, scheduler)
    from ..plots.painter import claim  # a process importing matplotlib while we simulate

    painter = claim(plots and monte_carlo is None)
    try:
        _run(files, out, sets, name, plots, timeseries, seed, monte_carlo, jobs, strict,
             formats, painter, address)
    finally:
        if painter is not None:
            painter.stop()


def _run(files: list[Path], out: Path, sets: list[str] | None, name: str | None,
         plots: bool, timeseries: bool, seed: int | None, monte_carlo: int | None,
         jobs: int | None, strict: bool, formats: tuple[str, ...], painter: Any,
         scheduler: str | None = None) -> None:
    from ..studies.runs import simulate_scenario, with_seed, write_run
    from .console import summary

    overrides = {"seed": seed, "plots": plots, "timeseries": timeseries,
                 "monte_carlo": monte_carlo, "format": list(formats), "set": list(sets or []),
                 "name": name}
    loaded = _load_all(files, _overrides(sets, name))
    if monte_carlo is not None:
        deterministic = [item for item, _ in loaded if not item.spec.uncertain]
        if deterministic:
            raise _fail(InputError.merge([InputError.single(
                "--monte-carlo needs a random disturbance (a gust or white_noise) or "
                "uncertain plant parameters ('uncertainty'); every realisation of this "
                "scenario would be identical", ("uncertainty",),
                file=item.source.file) for item in deterministic]))
    _output_root(out)
    counts = [monte_carlo if monte_carlo is not None else item.spec.realisations
              for item, _ in loaded]
    many = [(pair, n) for pair, n in zip(loaded, counts, strict=True) if n is not None]
    single = [pair for pair, n in zip(loaded, counts, strict=True) if n is None]
    if scheduler is not None and not many:
        raise typer.BadParameter("the dask executor runs a Monte Carlo's realisations "
                                 "(--monte-carlo N, or monte_carlo: in the file); these "
                                 "scenarios are single runs", param_hint="--executor")
    _check_targets([(out / item.spec.name, "run") for item, _ in single]
                   + [(out / f"{item.spec.name}_montecarlo", "montecarlo")
                      for (item, _), _n in many])
    any_diverged = _monte_carlo(many, out, seed, plots, formats, overrides, jobs, scheduler,
                                from_option=monte_carlo is not None) if many else False
    done = 0
    try:
        for item, prepared in single:
            spec, resolved = with_seed(item.spec, item.resolved(), seed)
            if spec is not item.spec:
                from ..simulation.runner import prepare

                prepared = prepare(spec)
            target = out / spec.name
            write_plots = plots and item.output.plots
            old_plots = [] if write_plots or not target.is_dir() else sorted(
                target.glob("*.png"))
            outcome = simulate_scenario(spec, prepared)
            write_run(outcome, target, resolved=resolved, source=item.source.file,
                      plots=write_plots, timeseries=timeseries and item.output.timeseries,
                      stride=item.output.timeseries_stride, formats=formats,
                      parallel_plots=True, painter=painter,
                      extra_manifest={"overrides": item.override_texts(),
                                      "provenance": _provenance(item, resolved, overrides)})
            done += 1
            _warn(spec.name, outcome.warnings)
            typer.echo(summary(outcome, str(target), _style))
            if spec.uncertainty is not None:
                typer.echo("  note: the nominal plant; its uncertainty is drawn in a Monte "
                           "Carlo (--monte-carlo N)")
            if old_plots:
                typer.echo(f"  note: the previous run's {len(old_plots)} plots in {target} "
                           "were replaced too (--no-plots writes none)", err=True)
            any_diverged |= bool(outcome.diverged)
    except KeyboardInterrupt:
        raise _interrupted(f"interrupted: {done} of {len(single)} scenarios done (each "
                           "folder is complete or absent)") from None
    if strict and any_diverged:
        raise typer.Exit(code=EXIT_DIVERGED)


def _provenance(item: Any, resolved: dict, overrides: dict) -> dict:
    from ..files.provenance import plant_file, provenance

    return provenance({"scenario": item.source.file,
                       "plant": plant_file(resolved, item.source.file)}, overrides=overrides)


def _monte_carlo(items: list, out: Path, seed: int | None, plots: bool,
                 formats: tuple[str, ...] = ("png",), overrides: dict | None = None,
                 jobs: int | None = None, scheduler: str | None = None,
                 from_option: bool = False) -> bool:
    """Run and write each ``((loaded, prepared), count)``; True if anything diverged.
    ``from_option``: the counts are ``--monte-carlo``'s (a problem with one names it)."""
    from ..base.errors import Problem
    from ..base.progress import Progress
    from ..studies.montecarlo import run_monte_carlo
    from ..studies.runs import with_seed, write_monte_carlo

    any_diverged = False
    for (item, _), count in items:
        spec, resolved = with_seed(item.spec, item.resolved(), seed)
        bar = Progress(count, unit="runs", failures=False)
        try:
            mc = run_monte_carlo(spec, count, jobs=jobs, scheduler=scheduler,
                                 progress=lambda n, d, bar=bar: bar.update(diverged=d, count=n))
        except KeyboardInterrupt:
            bar.close()
            raise _interrupted(f"interrupted: {bar.done} of {count} realisations of "
                               f"{spec.name} done; nothing written for it") from None
        except InputError as exc:  # a set too large, found after its first realisations
            bar.close()
            if from_option:  # the count is the option's, not the file's field
                raise _fail(InputError([Problem(p.message, file=f"--monte-carlo {count}")
                                        for p in exc.problems])) from None
            raise _fail(InputError(exc.problems, item.source.file)) from None
        bar.close()
        target = out / f"{spec.name}_montecarlo"
        write_monte_carlo(mc, target, resolved=resolved, source=item.source.file,
                          plots=plots and item.output.plots, formats=formats,
                          provenance=_provenance(item, resolved, overrides or {}),
                          extra_manifest={"overrides": item.override_texts()})
        _warn(spec.name, mc.prepared.warnings)
        dist = mc.distributions().set_index(["controller", "variable", "metric"])
        tracked = [spec.plant.state_names[i] for i in spec.tracked]
        what = "drawn plants and seeds" if mc.draws is not None else "seeds"
        typer.echo(f"{spec.name}: {count} realisations ({what}, base seed {spec.seed})  ->  "
                   f"{target}")
        cols = [f"RMS err {s}" for s in tracked] + ["effort total"]
        typer.echo(_style("  " + "controller".ljust(18) + "".join(
            f"{c} mean / p95 / worst".rjust(40) for c in cols) + "   diverged", "head"))
        diverged = mc.diverged_counts()
        for c in spec.controllers:
            cells = []
            for s in [*tracked, "total"]:
                metric = "rms_error" if s != "total" else "control_effort"
                key = (c.name, s, metric)
                if key in dist.index:
                    row = dist.loc[key]
                    cells.append(f"{row['mean']:.4g} / {row['p95']:.4g} / {row['worst']:.4g}")
                else:
                    cells.append("-")
            k = diverged.get(c.name, 0)
            typer.echo("  " + c.name.ljust(18) + "".join(cell.rjust(40) for cell in cells)
                       + "   " + _style(f"{k}/{count}", "bad" if k else "ok"))
            any_diverged |= k > 0
    typer.echo("  (mean, p95 and worst over the realisations that did not diverge)")
    return any_diverged


@command()
def validate(files: Annotated[list[Path], typer.Argument(
                 exists=True, dir_okay=False, readable=True, metavar="FILE",
                 help="Scenario, sweep or tune YAML file(s) (recognised by their keys).")],
             sets: SetOption = None, name: NameOption = None) -> None:
    """Check scenario, sweep and tune files (schema, names, shapes, design conditions,
    every sweep point); run nothing. Exit 2 for a bad file, 1 when a sweep has points
    that are invalid for their values (a sweep would record them in failures.csv), else
    0."""
    from ..files.config import file_kind, load_yaml

    _one_name(name, files)
    overrides = _overrides(sets, name)
    kinds: dict[str, list[Path]] = {"scenario": [], "sweep": [], "tune": []}
    problems: list[InputError] = []
    for f in files:
        try:
            kinds[file_kind(load_yaml(f).data)].append(f)
        except InputError as exc:
            problems.append(exc)
    loaded, scenario_problems = _load_checked(kinds["scenario"], overrides)
    problems += scenario_problems
    from ..files.config.sweep import load_sweep

    def each(kind: str, load: Callable[..., Any]) -> list[Any]:
        out = []
        for f in kinds[kind]:
            try:
                out.append(load(f, overrides))
            except InputError as exc:
                problems.append(exc)
        return out

    sweeps = each("sweep", load_sweep)
    tunes = each("tune", _load_tune)
    if problems:
        typer.echo(f"error: {InputError.merge(problems)}".replace("\n", "\nerror: "),
                   err=True)
    for item, _ in loaded:
        typer.echo(f"ok: {item.source.file} (scenario {item.spec.name!r}, "
                   f"{item.spec.plant.n} states, {item.spec.plant.m} inputs, "
                   f"{len(item.spec.controllers)} controllers)")
    invalid = 0
    for sw in sweeps:
        bad = sw.invalid_points
        invalid += len(bad)
        typer.echo(f"ok: {sw.source.file} (sweep {sw.name!r}, {len(sw.points)} points over "
                   f"{', '.join(sw.axis_names)}" + (f"; {len(bad)} invalid for their values, "
                                                     "recorded in failures.csv when it runs"
                                                     if bad else "") + ")")
        for p in bad:
            typer.echo(f"  invalid: {p.name}: {p.error}")
    for f, info in tunes:
        typer.echo(f"ok: {f} (tune {info})")
    if problems:
        raise typer.Exit(code=EXIT_INPUT)
    if invalid:
        raise typer.Exit(code=1)


def _load_tune(file: Path, overrides: tuple) -> tuple[Path, str]:
    """Hook for tune files: validated by ``smcsq.files.config.tune.load_tune`` where this
    version has it. ``--set`` and ``--name`` do not apply to a tune file (``smcsq tune``
    takes neither; its base scenario's overrides are the file's ``set:``): given with
    one, they are bad input rather than silently ignored."""
    if overrides:
        options = sorted({getattr(o, "option", "--set") for o in overrides})
        raise InputError.single(
            f"{' and '.join(options)} do{'es' if len(options) == 1 else ''} not apply to a "
            "tune file (smcsq tune takes no such option): put overrides of its base "
            "scenario under set: in the file, or validate the base scenario itself",
            file=str(file))
    try:
        from ..files.config.tune import load_tune  # type: ignore[import-not-found]
    except ImportError:
        raise InputError.single("this is a tune file (it has 'space' or 'objectives'), and "
                                "this version of smcsq has no tuner to check it with",
                                file=str(file)) from None
    loaded = load_tune(file)
    dims = getattr(loaded, "dims", ())
    return file, f"{getattr(loaded, 'name', file.stem)!r}, {len(dims)} parameters"


@command()
def design(file: Annotated[Path, typer.Argument(exists=True, dir_okay=False, metavar="FILE",
                                                help="Scenario YAML file.")],
           sets: SetOption = None, name: NameOption = None) -> None:
    """Print K, T, the law matrix (rows and columns labelled with the input and state
    names), closed-loop eigenvalues, condition numbers and delay margins."""
    import numpy as np

    from ..simulation.runner import controller_facts, faulted_eigenvalues
    from .console import design_matrices, labelled_matrix

    (item, prepared), = _load_all([file], _overrides(sets, name))
    spec = item.spec
    plant = spec.plant
    np.set_printoptions(precision=4, suppress=True, linewidth=100)
    typer.echo(f"scenario {spec.name}: plant {plant.name}, n = {plant.n}, "
               f"m = {plant.m}, gamma = {spec.design.gamma:g}")
    typer.echo(f"states: {', '.join(plant.state_names)}; inputs: "
               f"{', '.join(plant.input_names)}")
    shown: dict[int, str] = {}
    for c in spec.controllers:
        d = prepared.designs[c.name]
        if id(d) in shown:
            continue
        shown[id(d)] = c.name
        same = [o.name for o in spec.controllers if prepared.designs[o.name] is d]
        title = c.law if same == [c.law] or c.design is None else f"{c.law} ({', '.join(same)})"
        typer.echo(_style(f"\n== {title} ==", "head"))
        for label, M, rows, cols in design_matrices(d.law, d, plant.state_names,
                                                    plant.input_names):
            typer.echo(f"{label}:\n{labelled_matrix(M, rows, cols)}")
        typer.echo(f"condition number of the inverted matrix: {d.condition_number:.6g}")
        eig = d.closed_loop_eigenvalues
        eig = eig[np.lexsort((eig.imag, eig.real))]
        typer.echo(f"closed-loop eigenvalues (A - B Kx): {np.array2string(eig)}")
        role = "ok" if d.stability == "stable" else "bad"
        typer.echo(f"stability: {_style(d.stability, role)} (max real part "
                   f"{np.max(eig.real):.6g})")
        faulted = faulted_eigenvalues(plant, d, spec)
        if faulted is not None:
            typer.echo(f"with the scenario's actuator effectiveness: max real part "
                       f"{np.max(faulted.real):.6g}")
    typer.echo(_style("\n== delay margins (smallest uniform input delay that destabilises "
                      "the loop) ==", "head"))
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
        if c.name in prepared.estimators:
            typer.echo(f"{c.name}: (the margin is of the state-feedback loop; its "
                       "estimator is not in it)")
    if prepared.estimators:
        _print_estimators(spec, prepared)
    for c in spec.controllers:
        det = prepared.detectors.get(c.name)
        if det is not None:
            names = ", ".join(spec.plant.input_names[j] for j in det.candidates)
            typer.echo(f"{c.name}: failure detector: {len(det.candidates) + 1} Kalman filters "
                       f"(nominal; {names} lost), CUSUM every {det.sample_time:g} s, "
                       f"threshold h = {det.threshold:.4g} for {det.false_alarm_rate:g} "
                       "false alarms per hour")
    _warn(spec.name, prepared.warnings)


def _print_estimators(spec: Any, prepared: Any) -> None:
    """The estimator gain (rows: the estimator's states, columns: the sensors) and
    poles of each controller that has one."""
    import numpy as np

    from .console import labelled_matrix

    plant = spec.plant
    sensors = (spec.measurement.names if spec.measurement is not None
               else plant.state_names)
    typer.echo(_style("\n== estimators (the law feeds back the estimate) ==", "head"))
    for c in spec.controllers:
        est = prepared.estimators.get(c.name)
        if est is None:
            continue
        time = ("continuous" if est.sample_time is None
                else f"discrete predictor, every {est.sample_time:g} s")
        typer.echo(f"{c.name}: {est.kind}, {time}, {est.size} states")
        states = list(plant.state_names) + [f"gust{k + 1}" for k in range(est.size - plant.n)]
        typer.echo(f"estimator gain L:\n{labelled_matrix(np.asarray(est.L), states, sensors)}")
        poles = est.poles[np.lexsort((est.poles.imag, est.poles.real))]
        what = "A - L C" if est.sample_time is None else "Ad - L C (z-plane)"
        typer.echo(f"estimator poles ({what}): {np.array2string(poles)}")
        if est.P is not None:
            diag = ", ".join(f"{name} {v:.3g}" for name, v in
                             zip(plant.state_names, np.diag(est.P), strict=False))
            typer.echo(f"error variance of each state (Riccati): {diag}")
        for src in est.sources:
            typer.echo(f"  noise: {src}")


def _margin_text(dm: dict) -> str:
    tau, w, note = dm["delay_s"], dm["crossover_rad_s"], dm["note"]
    if not math.isfinite(tau):
        return f"none ({note})" if math.isinf(tau) else f"not computed ({note})"
    if tau == 0:
        return f"0 ({note})"
    return f"{tau * 1e3:.4g} ms at {w:.4g} rad/s" + (f" ({note})" if note else "")


@command("list")
def list_command(topic: Annotated[str | None, typer.Argument(
        metavar="TOPIC", help="plants, laws, reaching, references, disturbances, actuators "
                              "or metrics (default: all).")] = None) -> None:
    """What a scenario can use: plants with their parameters, laws, reaching functions,
    reference and disturbance types, actuator effects, metrics with their units."""
    from ..files.config.catalogue import TOPICS, catalogue
    from .console import catalogue_text

    if topic is not None and topic not in TOPICS:
        from difflib import get_close_matches

        close = get_close_matches(topic, TOPICS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise typer.BadParameter(f"unknown topic {topic!r}{hint}; choose from "
                                 f"{', '.join(TOPICS)}", param_hint="topic")
    typer.echo(catalogue_text(catalogue(TOPICS if topic is None else (topic,))), nl=False)


@command()
def schema(sweep: Annotated[bool, typer.Option("--sweep", help="Schema of sweep files "
                                               "instead.")] = False,
           tune: Annotated[bool, typer.Option("--tune", help="Schema of tune files "
                                              "instead.")] = False) -> None:
    """Print the JSON schema of the scenario (or sweep, or tune) file format, with a
    description of every field (editors show them)."""
    from ..files import config

    if sweep:
        from ..files.config.sweep import SweepModel

        typer.echo(config.schema(SweepModel))
    elif tune:
        from ..files.config.tune import TuneModel

        typer.echo(config.schema(TuneModel))
    else:
        typer.echo(config.schema())


@command()
def sweep(file: Annotated[Path, typer.Argument(exists=True, dir_okay=False, metavar="FILE",
                                               help="Sweep YAML file.")],
          out: Annotated[Path, typer.Option("--out", "-o", parser=_out_path, metavar="DIRECTORY",
                                            help="Results root; the sweep writes "
                                                 "OUT/<sweep>/.")] = Path("results/sweeps"),
          sets: SetOption = None,
          name: Annotated[str | None, typer.Option(
              "--name", metavar="NAME", help="Name of the sweep and its results folder.")
                          ] = None,
          jobs: Annotated[int | None, typer.Option(
              min=1, metavar="N", help="Worker processes (" + JOBS_RULE.format(
                  what="points to run") + "; 1 runs in-process).")] = None,
          executor: ExecutorOption = "local",
          scheduler: SchedulerOption = None,
          resume: Annotated[bool, typer.Option("--resume", help="Skip points whose "
                                               "directory is complete and whose ID "
                                               "matches.")] = False,
          dry_run: Annotated[bool, typer.Option("--dry-run", help="List the points, their "
                                                "IDs and the invalid ones; run and write "
                                                "nothing.")] = False,
          plots: Annotated[bool | None, typer.Option("--plots/--no-plots",
                                                     help="Per-point plots (default: the "
                                                          "sweep file's, off).")] = None,
          timeseries: Annotated[bool | None, typer.Option(
              "--timeseries/--no-timeseries", help="Per-point timeseries.csv.")] = None,
          batch: Annotated[int | None, typer.Option(min=1, metavar="N",
                                                    help="Points per task.")] = None,
          figure_format: Annotated[str, typer.Option(
              "--format", metavar="FORMATS", help="Figure formats of the heat maps and "
              "per-point plots, comma-separated: png, pdf, svg.")] = "png",
          dpi: DpiOption = None) -> None:
    """Run a sweep: every point validated first, then the valid ones run in parallel;
    writes sweep.csv, tables/, failures.csv and per-point directories. Exit 1 if any
    point failed or was invalid for its values, 2 for a bad file, 130 on Ctrl-C."""
    from ..base.progress import Interrupted
    from ..files.config.sweep import load_sweep
    from ..studies.sweeps import run_sweep

    formats = _formats(figure_format)
    _dpi(dpi)
    if executor not in ("local", "dask"):
        raise typer.BadParameter("choose local or dask", param_hint="--executor")
    if executor == "dask" and not scheduler:
        raise typer.BadParameter("the dask executor needs --scheduler ADDRESS",
                                 param_hint="--scheduler")
    try:
        loaded = load_sweep(file, _overrides(sets, name))
    except InputError as exc:
        raise _fail(exc) from None
    except KeyboardInterrupt:
        raise _interrupted("interrupted while validating the points; nothing written"
                           ) from None
    invalid = loaded.invalid_points
    if dry_run:
        _dry_run(loaded)
        if invalid:
            raise typer.Exit(code=1)
        return
    address = _scheduler(executor, scheduler)  # before anything is written
    _output_root(out)
    root = out / loaded.name
    if root.exists() and not ((root / "sweep.json").is_file() or (root / "points").is_dir()
                              or not any(root.iterdir()) or _golden_sweep(root)):
        raise _fail(InputError.single(
            f"{root} exists and does not hold a sweep; writing the sweep there would mix it "
            "with other results: choose another --out or --name", file=str(root)))
    from ..base.workers import worker_count

    resumable = len(loaded.valid_points)
    workers = worker_count(jobs, max(1, resumable))
    kind = "dask" if address else ("serial" if workers == 1 else "local")
    typer.echo(f"sweep {loaded.name}: {len(loaded.points)} points ({loaded.model.mode} over "
               f"{', '.join(loaded.axis_names)})"
               + (f", {len(invalid)} invalid" if invalid else "") + f", executor {kind}"
               + (f" x{workers}" if kind == "local" else ""), err=True)
    try:
        outcome = run_sweep(loaded, out, executor=kind, jobs=workers, scheduler=address,
                            resume=resume, plots=plots, timeseries=timeseries, batch=batch,
                            formats=formats)
    except InputError as exc:
        raise _fail(exc) from None
    except Interrupted as exc:
        raise _interrupted(str(exc)) from None
    except KeyboardInterrupt:
        raise _interrupted("interrupted; rerun with --resume") from None
    rate = outcome.ran / outcome.seconds if outcome.seconds > 0 else float("nan")
    typer.echo(f"{loaded.name}: ran {outcome.ran}, skipped {outcome.skipped} (resume), "
               f"failed {len(outcome.failed)}, invalid {len(outcome.invalid)}, with a "
               f"diverged controller {outcome.diverged_points}; {outcome.seconds:.1f} s "
               f"({rate:.1f} points/s)  ->  {outcome.directory}")
    shown = [("invalid", p, e) for p, e in outcome.invalid] + [
        ("failed", p, e) for p, e in outcome.failed]
    for label, point, error in shown[:5]:
        typer.echo(f"  {label}: {point}: {error.strip().splitlines()[-1]}", err=True)
    if len(shown) > 5:
        typer.echo(f"  ... and {len(shown) - 5} more", err=True)
    if outcome.failed or outcome.invalid:
        typer.echo(f"  (all in {outcome.directory / 'failures.csv'})", err=True)
        raise typer.Exit(code=1)


@command()
def tune(file: Annotated[Path, typer.Argument(exists=True, dir_okay=False, metavar="FILE",
                                              help="Tune YAML file.")],
         out: Annotated[Path, typer.Option("--out", "-o", parser=_out_path, metavar="DIRECTORY",
                                           help="Results root; the study writes "
                                                "OUT/<name>/.")] = Path("results/tune"),
         trials: Annotated[int | None, typer.Option(min=1, help="Trials the study should "
                                                    "hold (default: the file's).")] = None,
         jobs: Annotated[int | None, typer.Option(
             min=1, metavar="N", help="Processes sharing out each trial's realisations ("
             + JOBS_RULE.format(what="realisations") + "); the trials do not depend on "
             "it.")] = None,
         executor: ExecutorOption = "local",
         scheduler: SchedulerOption = None,
         resume: Annotated[bool, typer.Option("--resume", help="Continue (or join) an "
                                              "existing study.")] = False,
         overwrite: Annotated[bool, typer.Option("--overwrite", help="Delete an existing "
                                                 "study of this name first.")] = False,
         storage: Annotated[str | None, typer.Option(
             metavar="URL", help="Database of a shared study: sqlite:///PATH or "
             "postgresql://USER@HOST\\[:PORT]/DB (psycopg 3: pip install 'smcsq\\[postgres]'); "
             "default sqlite:///OUT/<name>/study.db.")] = None,
         seed: Annotated[int | None, typer.Option(min=0, help="Sampler seed (default: the "
                                                  "file's); give each process sharing a "
                                                  "study its own.")] = None,
         plots: Annotated[bool, typer.Option("--plots/--no-plots", help="Write figures.")
                          ] = True,
         dpi: DpiOption = None) -> None:
    """Search Q, R, gamma (any scenario field) with optuna; writes trials.csv, best.yaml,
    figures and manifest.json into OUT/<name>/. Ctrl-C stops cleanly: --resume continues.
    Processes started with --resume on one --storage share the study and end with exactly
    its number of trials."""
    import shlex

    from ..base.workers import worker_count
    from ..files.config.tune import load_tune
    from ..studies.storage import redacted
    from ..studies.tune import run_tune, summary

    if resume and overwrite:
        raise typer.BadParameter("choose --resume or --overwrite", param_hint="--overwrite")
    _dpi(dpi)
    address = _scheduler(executor, scheduler)
    try:
        loaded = load_tune(file)
    except InputError as exc:
        raise _fail(exc) from None
    for w in loaded.warnings:
        typer.echo(f"warning: {loaded.name}: {w}", err=True)
    per_trial = loaded.realisations if loaded.base_spec.uncertain else 1
    where = (f"on the Dask cluster at {address}" if address else
             f"{worker_count(jobs, per_trial)} process(es)")
    typer.echo(f"tune {loaded.name}: {len(loaded.dims)} parameters, "
               f"{len(loaded.objectives)} objective(s), {loaded.sampler} sampler, "
               f"{per_trial} realisation(s) per trial, {where}", err=True)
    try:
        outcome = run_tune(loaded, out, storage=storage, resume=resume, overwrite=overwrite,
                           jobs=jobs, trials=trials, seed=seed, plots=plots,
                           scheduler=address)
    except InputError as exc:
        raise _fail(exc) from None
    except KeyboardInterrupt:  # before the study started: nothing written
        raise _interrupted("interrupted before the first trial; nothing written") from None
    typer.echo(summary(loaded, outcome))
    if outcome.interrupted:
        again = ["smcsq", "tune", str(file), "--out", str(out), "--resume"]
        again += ["--storage", redacted(storage)] if storage else []
        again += ["--trials", str(trials)] if trials else []
        typer.echo(f"interrupted: the study is consistent; `{shlex.join(again)}` "
                   "continues it", err=True)
        raise typer.Exit(code=EXIT_INTERRUPTED)


def _dry_run(loaded: Any) -> None:
    axes = list(loaded.axis_names)
    name_w = max(5, *(len(p.name) for p in loaded.points)) + 2
    typer.echo(f"sweep {loaded.name}: {len(loaded.points)} points ({loaded.model.mode} over "
               f"{', '.join(axes)}); nothing run or written")
    typer.echo(_style("  " + "index".ljust(7) + "point".ljust(name_w) + "id".ljust(18)
                      + "status", "head"))
    for p in loaded.points:
        status = _style("ok", "ok") if p.error is None else _style("invalid", "bad") + (
            f": {p.error}")
        typer.echo("  " + str(p.index).ljust(7) + p.name.ljust(name_w) + p.id.ljust(18)
                   + status)


@command()
def diff(reference: Annotated[Path, typer.Argument(metavar="REFERENCE",
                                                   help="Reference results (dir or CSV).")],
         candidate: Annotated[Path, typer.Argument(metavar="CANDIDATE",
                                                   help="Results to compare (dir or CSV).")],
         rtol: Annotated[float | None, typer.Option(
             min=0.0, metavar="X", help="Relative tolerance (default: each file's "
             "stated precision, 1e-7 for a scenario smcsq does not list).")] = None,
         atol: Annotated[float | None, typer.Option(
             min=0.0, metavar="X", help="Absolute tolerance (default: 1e-9).")] = None,
         max_lines: Annotated[int, typer.Option(min=1, metavar="N",
                                                help="Differences shown per file.")]
         = 50,
         only: Annotated[list[str] | None, typer.Option(
             "--only", metavar="GLOB", help="Compare only files matching (path or name; "
             "repeatable), e.g. --only metrics.csv.")] = None,
         ignore: Annotated[list[str] | None, typer.Option(
             "--ignore", metavar="GLOB", help="Leave out files matching (repeatable), "
             "e.g. --ignore '*.png'.")] = None) -> None:
    """Compare result trees or CSV files; exit 0 same, 1 different, 2 bad input.

    In trees, CSV tables are compared value by value, JSON manifests field by field
    (leaving out versions, paths and provenance), other files (figures) by presence."""
    from ..files.diff import diff_results

    try:
        report = diff_results(reference, candidate, rtol=rtol, atol=atol, only=only or (),
                              ignore=ignore or ())
    except InputError as exc:
        raise _fail(exc) from None
    typer.echo(report.render(max_lines=max_lines))
    if not report.same:
        raise typer.Exit(code=1)


_TRIM_OPTIONS = {"vt": "--vt", "altitude": "--altitude", "gamma": "--gamma", "xcg": "--xcg",
                 "turn_rate": "--turn-rate"}


@command("trim")
def trim_command(
        vt: Annotated[float, typer.Option("--vt", metavar="FT_S",
                                          help="True airspeed V_t (ft/s).")],
        altitude: Annotated[float, typer.Option("--altitude", metavar="FT",
                                                help="Altitude h (ft), 0 to 50000.")],
        gamma: Annotated[float, typer.Option("--gamma", metavar="DEG",
                                             help="Flight-path angle (deg).")] = 0.0,
        xcg: Annotated[float, typer.Option("--xcg", metavar="X",
                                           help="Centre of gravity (fraction of "
                                           "cbar); 0.35 is the book's nominal, its Example "
                                           "3.8-1 uses 0.30.")] = 0.35,
        linearise: Annotated[bool, typer.Option("--linearise/--no-linearise",
                                                help="Also print the linear model.")] = True,
        form: Annotated[str, typer.Option("--form", metavar="book|flight-path|both",
                                          help="Linear model in the book's states "
                                          "[V_t, alpha, theta, q] ('book'), in smcsq's "
                                          "[V_t, gamma_fp, q, theta] ('flight-path'), or "
                                          "both.")] = "both",
        power: Annotated[bool, typer.Option("--power/--no-power", help="Keep the engine "
                                            "power-lag state (default: eliminated, as the "
                                            "published model).")] = False,
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of "
                                               "tables.")] = False,
        turn_rate: Annotated[float | None, typer.Option(
            "--turn-rate", metavar="RAD_S", help="Trim the six-degree-of-freedom model in "
            "a steady coordinated turn at this turn rate (rad/s, positive to the right; 0: "
            "wings level) and print its longitudinal and lateral-directional blocks "
            "(--form and --power apply to the longitudinal model only).")
                             ] = None) -> None:
    """Trim the nonlinear Stevens & Lewis F-16 (longitudinal, or with --turn-rate the
    six-degree-of-freedom model) and linearise it there."""
    import json
    import math

    from ..f16 import report
    from ..f16.linearise import linearise as linearise_at
    from ..f16.model import F16Parameters
    from ..f16.trim import trim

    if form not in ("book", "flight-path", "both"):
        raise typer.BadParameter("choose book, flight-path or both", param_hint="--form")
    try:
        if turn_rate is not None:  # the six-degree-of-freedom model (smcsq.f16.turn)
            from ..f16.linearise import linearise_six_dof
            from ..f16.turn import trim_six_dof

            point6 = trim_six_dof(vt, altitude, math.radians(gamma), turn_rate,
                                  params=F16Parameters(xcg=xcg))
            lin6 = linearise_six_dof(point6) if linearise else None
            typer.echo(json.dumps(report.six_dof_json(point6, lin6), indent=2) if json_out
                       else report.six_dof_text(point6, lin6))
            return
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


@command()
def compare(runs: Annotated[list[Path], typer.Argument(
                metavar="RUN", help="Run folders, sweep folders (each point is a run) or "
                "metrics.csv files.")],
            metric: Annotated[list[str] | None, typer.Option(
                "--metric", "-m", help="Metric to compare (repeatable; default rms_error "
                "and control_effort).")] = None,
            variable: Annotated[list[str] | None, typer.Option(
                "--variable", help="State, input, s1.. or total (repeatable; default: the "
                "tracked states and total for state metrics, every variable otherwise).")
                                ] = None,
            controller: Annotated[list[str] | None, typer.Option(
                "--controller", help="Only these controllers (repeatable).")] = None,
            baseline: Annotated[str | None, typer.Option(
                help="Run (label, path or position 1, 2, .. in the order given) the "
                "others are divided by.")
                                ] = None,
            output_format: Annotated[str, typer.Option(
                "--format", help="table (console), csv or markdown.")] = "table",
            plot: Annotated[Path | None, typer.Option(
                "--plot", dir_okay=False, help="Also draw the first metric across runs "
                "(.png, .pdf or .svg).")] = None,
            dpi: DpiOption = None) -> None:
    """Metrics of several runs side by side, ratios to a baseline, and the settings in
    which their resolved scenarios differ. Exit 0; 2 on bad input."""
    from ..files import compare as cmp

    _dpi(dpi)
    if output_format not in ("table", "csv", "markdown"):
        raise typer.BadParameter("choose table, csv or markdown", param_hint="--format")
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise typer.BadParameter("the figure must end in .png, .pdf or .svg",
                                 param_hint="--plot")
    if plot is not None and os.path.lexists(plot) and (plot.is_symlink() or not plot.is_file()):
        raise typer.BadParameter(f"{plot} exists and is not a regular file (a FIFO, a link or "
                                 "a folder): the figure is not written there", param_hint="--plot")
    from ..simulation.metrics import METRIC_NAMES

    metrics = list(metric or ["rms_error", "control_effort"])
    bad = [m for m in metrics if m.split("@", 1)[0] not in METRIC_NAMES]
    if bad:
        raise typer.BadParameter(f"unknown metric {', '.join(bad)}; valid: "
                                 f"{', '.join(METRIC_NAMES)}", param_hint="--metric")
    try:
        loaded = cmp.load_runs(runs)
        comp = cmp.compare(loaded, metrics=metrics, variables=variable or (),
                           controllers=controller or (), baseline=baseline)
    except InputError as exc:
        raise _fail(exc) from None
    typer.echo(cmp.render(comp, output_format), nl=False)
    if output_format == "csv" and comp.settings:
        typer.echo("\n".join(cmp.settings_lines(comp)), err=True)
    if plot is not None:
        try:
            plot.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _fail(InputError.single(f"cannot create the folder: {exc.strerror}",
                                          file=str(plot))) from None
        cmp.plot(comp, metrics[0], plot)
        typer.echo(f"figure: {plot}", err=True)


@command()
def report(folder: Annotated[Path, typer.Argument(
               metavar="DIR", help="Results folder; writes DIR/index.html.")] = Path("results")
           ) -> None:
    """Write DIR/index.html, a static page listing every run, sweep, Monte Carlo and
    tune study under DIR (searchable; no server, no network), and a page per study under
    DIR/_report/."""
    from ..files.report import write_report

    try:
        target, count = write_report(folder)
    except InputError as exc:
        raise _fail(exc) from None
    typer.echo(f"{target}: {count} {'study' if count == 1 else 'studies'}")


def main() -> None:
    """Console entry point: the typer app, with any bad input that escaped a command
    still reported as a message and exit status 2 rather than a traceback.

    Floating-point RuntimeWarnings (an overflow in numpy or in scipy's ``expm``) are not
    shown: each run's result is checked instead -- a diverging state stops it, a metric
    that is not finite marks it diverged with a reason (:mod:`smcsq.simulation.runner`) --
    and a warning with a source path tells the user nothing they can act on."""
    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning,
                            module=r"(numpy|scipy|smcsq)(\.|$)")
    try:
        app()
    except InputError as exc:
        typer.echo(f"error: {exc}".replace("\n", "\nerror: "), err=True)
        sys.exit(EXIT_INPUT)
    except KeyboardInterrupt:
        typer.echo("\ninterrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
