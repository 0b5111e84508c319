"""Files a run writes (design notes section 7): ``manifest.json``, ``metrics.csv``,
``timeseries.csv`` and plots, in a run directory that appears whole or not at all.

Floats are written with Python's shortest round-trip representation, so every
number reads back exactly (``nan``, ``inf`` and ``-inf`` as such).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import uuid
from collections.abc import Callable, Iterable, Sequence
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .metrics import run_rows
from .simulation import Prepared, Trajectory, controller_facts, faulted_eigenvalues
from .spec import Plant, ScenarioSpec

METRIC_COLUMNS = ("scenario", "controller", "variable", "metric", "value")
MetricRow = tuple[str, str, str, str, float]


def fmt(value: object) -> str:
    """A CSV cell: shortest round-trip repr for floats, text as is (quoted if needed)."""
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    text = str(value)
    if any(c in text for c in ',"\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(fmt(h) for h in header) + "\n")
        for row in rows:
            fh.write(",".join(fmt(v) for v in row) + "\n")


def scenario_metrics(spec: ScenarioSpec, trajectories: dict[str, Trajectory]
                     ) -> list[MetricRow]:
    """Tidy metric rows of every controller of a scenario."""
    out: list[MetricRow] = []
    plant = spec.plant
    for name, tr in trajectories.items():
        for variable, metric, value in run_rows(
                tr.t, tr.y, tr.x_ref, tr.u_cmd, tr.u_applied, tr.s, plant.state_names,
                plant.input_names, spec.metrics, tr.diverged, tr.divergence_time):
            out.append((spec.name, name, variable, metric, value))
        if tr.divergence_reason is not None:  # a nonlinear plant left its data range
            out.append((spec.name, name, tr.divergence_state or "total", "left_data_range",
                        1.0))
    return out


def versions() -> dict[str, str]:
    """Versions of smcsq, Python and the numerical stack (read from the installed
    distributions: importing python-control just to ask costs a second)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"smcsq": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "control"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "unknown"
    return out


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def manifest(prepared: Prepared, trajectories: dict[str, Trajectory], resolved: dict[str, Any],
             source: str | None, files: Sequence[str], extra: dict[str, Any] | None = None,
             margins: bool = True) -> dict[str, Any]:
    """Everything needed to reproduce and interpret a run (no timestamps: identical
    inputs give identical files)."""
    spec = prepared.spec
    controllers = {}
    for c in spec.controllers:
        design = prepared.designs[c.name]
        facts = design.facts()
        faulted = faulted_eigenvalues(spec.plant, design, spec)
        if faulted is not None:
            order = np.lexsort((faulted.imag, faulted.real))
            facts["faulted_closed_loop_eigenvalues"] = [
                [float(e.real), float(e.imag)] for e in faulted[order]]
            facts["faulted_max_real_eigenvalue"] = float(np.max(faulted.real))
        tr = trajectories.get(c.name)
        sim = {} if tr is None else {
            "path": tr.path, "internal_step": tr.step, "mode_switches": tr.switches,
            "diverged": tr.diverged, "divergence_time": tr.divergence_time,
            "divergence_state": tr.divergence_state,
            **({"divergence_reason": tr.divergence_reason} if tr.divergence_reason else {})}
        controllers[c.name] = {"law": c.law, "design": facts, "simulation": sim,
                               "reaching": None if c.reaching is None else vars(c.reaching),
                               "filter_cutoff_hz": c.filter_cutoff_hz,
                               **controller_facts(prepared, c.name, margins)}
    plant = spec.plant
    out = {
        "scenario": spec.name, "source": source, "versions": versions(), "seed": spec.seed,
        "plant": {"name": plant.name, "description": plant.description,
                  "states": list(plant.state_names), "state_units": list(plant.state_units),
                  "inputs": list(plant.input_names), "input_units": list(plant.input_units),
                  "A": plant.A.tolist(), "B": plant.B.tolist()},
        "tracked_states": [plant.state_names[i] for i in spec.tracked],
        "controllers": controllers, "warnings": list(prepared.warnings),
        "files": list(files), "resolved_scenario": resolved,
    }
    if extra:
        out.update(extra)
    return _json_safe(out)


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def timeseries_columns(plant: Plant, trajectories: dict[str, Trajectory]) -> list[str]:
    n_s = max((0 if t.s is None else t.s.shape[1]) for t in trajectories.values())
    first = next(iter(trajectories.values()))
    filtered = any(not np.array_equal(t.u_law, t.u_cmd) for t in trajectories.values())
    has_output = any(not np.array_equal(t.y, t.x) for t in trajectories.values())
    cols = ["controller", "time [s]"]
    cols += [_label(s, u) for s, u in zip(plant.state_names, plant.state_units, strict=True)]
    if has_output:
        cols += [_label(f"{s}_output", u)
                 for s, u in zip(plant.state_names, plant.state_units, strict=True)]
    cols += [_label(f"{s}_ref", u) for s, u in zip(plant.state_names, plant.state_units,
                                                   strict=True)]
    if filtered:
        cols += [_label(f"{i}_law", u) for i, u in zip(plant.input_names, plant.input_units,
                                                       strict=True)]
    cols += [_label(f"{i}_cmd", u) for i, u in zip(plant.input_names, plant.input_units,
                                                   strict=True)]
    cols += [_label(f"{i}_applied", u) for i, u in zip(plant.input_names, plant.input_units,
                                                       strict=True)]
    cols += [f"s{k + 1}" for k in range(n_s)]
    cols += list(first.channels)
    return cols


def write_timeseries(path: Path, plant: Plant, trajectories: dict[str, Trajectory],
                     stride: int = 1) -> None:
    """One block of rows per controller; the last sample is always included."""
    n_s = max((0 if t.s is None else t.s.shape[1]) for t in trajectories.values())
    filtered = any(not np.array_equal(t.u_law, t.u_cmd) for t in trajectories.values())
    has_output = any(not np.array_equal(t.y, t.x) for t in trajectories.values())
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(fmt(c) for c in timeseries_columns(plant, trajectories)) + "\n")
        for name, tr in trajectories.items():
            idx = np.arange(0, tr.t.size, stride)
            if idx.size and idx[-1] != tr.t.size - 1:
                idx = np.append(idx, tr.t.size - 1)
            blocks = [tr.t[idx, None], tr.x[idx]]
            if has_output:
                blocks.append(tr.y[idx])
            blocks.append(tr.x_ref[idx])
            if filtered:
                blocks.append(tr.u_law[idx])
            blocks += [tr.u_cmd[idx], tr.u_applied[idx]]
            s = np.full((idx.size, n_s), np.nan)
            if tr.s is not None:
                s[:, : tr.s.shape[1]] = tr.s[idx]
            blocks.append(s)
            blocks += [ch[idx, None] for ch in tr.channels.values()]
            data = np.hstack(blocks).tolist()
            prefix = fmt(name) + ","
            fh.write("\n".join(prefix + ",".join(map(repr, row)) for row in data))
            fh.write("\n")


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def atomic_directory(target: Path, fill: Callable[[Path], None]) -> None:
    """Create ``target`` by filling a hidden sibling and renaming it into place; an
    existing ``target`` is replaced only once the new one is complete."""
    target = Path(target)
    if target.name in ("", ".", "..") or target.name.startswith("."):
        raise ValueError(f"refusing to replace {target}: not a plain directory name")
    target.parent.mkdir(parents=True, exist_ok=True)
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp = target.parent / f".{target.name}.tmp-{tag}"
    tmp.mkdir()
    try:
        fill(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.parent / f".{target.name}.old-{tag}"
        target.rename(old)
    try:
        tmp.rename(target)
    except BaseException:
        if old is not None:
            old.rename(target)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        with suppress(OSError):
            shutil.rmtree(old)
