"""Where each law works: the amplitude x Q-weight sweeps of issue 27 as a map.

A developer tool of the repository (like :mod:`tools.golden`), run by ``make reproduce``
after the sweeps: ``python -m tools.realistic_map SWEEP_DIR ...`` reads each sweep's
``sweep.csv`` (3.5 MB, not committed) and writes

* ``results/sweeps/<sweep>/map.csv``: per point and controller the tracked state's
  normalised RMS error (``nrms_error``: RMS error over the reference's RMS), the
  commanded and applied control effort of each limited input, the peak command
  against the larger stop, whether it diverged, and the class below;
* ``docs/figures/<sweep>_map.png``: one panel per controller, reference scale against
  Q weight, each cell coloured by its class and labelled with its ``nrms_error``.

Classes (the first that applies):

* ``diverged``: the run diverged or left the F-16's data range;
* ``does not track``: ``nrms_error > TRACKS``;
* ``tracks, linear``: every working limited input's command stayed within what the
  surfaces deliver -- peak ``|command|`` within the larger stop and the applied effort
  at least :data:`DELIVERED` of the commanded one (a lag alone keeps it there; a failed
  surface is not a limit and is left out);
* ``tracks, saturated``: the rest (it tracks although it left that range).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DELIVERED = 0.95
TRACKS = 0.2
CLASSES = ("tracks, linear", "tracks, saturated", "does not track", "diverged")
COLOURS = ("#4daf4a", "#ffd92f", "#fc8d62", "#8da0cb")


def _rows(sweep_dir: Path) -> dict[tuple[str, str, str, str], float]:
    out = {}
    with (sweep_dir / "sweep.csv").open(encoding="utf-8") as f:
        for r in csv.DictReader(f):
            out[(r["point"], r["controller"], r["variable"], r["metric"])] = float(r["value"])
    return out


def classify(nrms: float, diverged: bool, peak_ratio: float, delivered: float) -> str:
    if diverged or not math.isfinite(nrms):
        return "diverged"
    if nrms > TRACKS:
        return "does not track"
    if peak_ratio <= 1.0 and delivered >= DELIVERED:
        return "tracks, linear"
    return "tracks, saturated"


def build_map(sweep_file: Path, sweep_dir: Path) -> list[dict[str, object]]:
    base = _base_spec(sweep_file)
    tracked = base.plant.state_names[base.tracked[0]]
    limited = [(name, a) for name, a in zip(base.plant.input_names, base.actuators, strict=True)
               if a.limited]
    data = _rows(sweep_dir)
    points = sorted({k[0] for k in data})
    controllers = list(dict.fromkeys(k[1] for k in data))
    table = []
    for point in points:
        axes = _axis_values(sweep_dir, point)
        scale, weight = axes["scale"], axes["weight"]
        for c in controllers:
            nrms = data.get((point, c, tracked, "nrms_error"), math.nan)
            diverged = data.get((point, c, "total", "diverged"), 0.0) > 0
            ratio, delivered = 0.0, 1.0
            row: dict[str, object] = {"scale": scale, "weight": weight, "controller": c,
                                      "nrms_error": nrms, "diverged": int(diverged)}
            for name, a in limited:
                stop = max(abs(a.lower), abs(a.upper))
                peak = data.get((point, c, name, "peak_input"), math.nan)
                cmd = data.get((point, c, name, "control_effort"), math.nan)
                app = data.get((point, c, name, "applied_control_effort"), math.nan)
                row[f"{name}_peak_over_stop"] = peak / stop
                row[f"{name}_delivered"] = app / cmd if cmd > 0 else 1.0
                if a.effectiveness == 1.0 and a.stuck_onset is None:  # a failure is no limit
                    ratio = max(ratio, peak / stop)
                    delivered = min(delivered, app / cmd if cmd > 0 else 1.0)
            row["class"] = classify(nrms, diverged, ratio, delivered)
            table.append(row)
    return table


_AXES: dict[Path, dict[str, dict[str, float]]] = {}


def _axis_values(sweep_dir: Path, point: str) -> dict[str, float]:
    if sweep_dir not in _AXES:
        values: dict[str, dict[str, float]] = {}
        with (sweep_dir / "sweep.csv").open(encoding="utf-8") as f:
            for r in csv.DictReader(f):
                values.setdefault(r["point"], {"scale": float(r["scale"]),
                                               "weight": float(r["weight"])})
        _AXES[sweep_dir] = values
    return _AXES[sweep_dir][point]


def _base_spec(sweep_file: Path):
    from smcsq.files.config import load_scenario

    text = sweep_file.read_text(encoding="utf-8")
    base = next(line.split(":", 1)[1].strip() for line in text.splitlines()
                if line.startswith("base:"))
    return load_scenario((sweep_file.parent / base).resolve()).spec


def write_map(table: list[dict[str, object]], path: Path) -> None:
    """Write ``map.csv``, keeping the committed file when the new one agrees with it at
    the sweep's stated precision (as a sweep keeps its tables)."""
    from smcsq.files import precision

    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for row in table for k in row))
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for row in table:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    precision.install(tmp, path, precision.tolerance_for(path))


def draw_map(table: list[dict[str, object]], title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    controllers = list(dict.fromkeys(str(r["controller"]) for r in table))
    scales = sorted({float(r["scale"]) for r in table})  # type: ignore[arg-type]
    weights = sorted({float(r["weight"]) for r in table})  # type: ignore[arg-type]
    cols = min(3, len(controllers))
    rows = math.ceil(len(controllers) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.3 * rows + 0.9), squeeze=False,
                             sharex=True, sharey=True)
    cmap = ListedColormap(COLOURS)
    for ax, c in zip(axes.flat, controllers, strict=False):
        grid = np.full((len(weights), len(scales)), np.nan)
        for r in table:
            if r["controller"] != c:
                continue
            i, j = weights.index(float(r["weight"])), scales.index(float(r["scale"]))  # type: ignore[arg-type]
            grid[i, j] = CLASSES.index(str(r["class"]))
            nrms = float(r["nrms_error"])  # type: ignore[arg-type]
            label = "div." if r["class"] == "diverged" else f"{nrms:.2g}"
            ax.text(j, i, label, ha="center", va="center", fontsize=8)
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(CLASSES) - 0.5, origin="lower",
                  aspect="auto")
        ax.set_title(c, fontsize=10)
        ax.set_xticks(range(len(scales)), [f"{s:.3g}" for s in scales])
        ax.set_yticks(range(len(weights)), [f"{w:.3g}" for w in weights])
    for ax in axes.flat[len(controllers):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("reference scale [1] (1: 3 deg, 19.1: 1 rad)")
    for ax in axes[:, 0]:
        ax.set_ylabel("Q weight on the tracked state")
    fig.legend(handles=[Patch(color=col, label=cl) for col, cl in zip(COLOURS, CLASSES,
                                                                       strict=True)],
               loc="upper center", ncol=4, frameon=False, bbox_to_anchor=(0.5, 0.995))
    fig.suptitle(f"{title}: where each law works (cell: nrms_error of the tracked state)",
                 y=0.955, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.935))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep output folders")
    parser.add_argument("--results", type=Path, default=ROOT / "results" / "sweeps")
    parser.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    args = parser.parse_args(argv)
    for d in args.sweeps:
        sweep_file = ROOT / "configs" / "sweeps" / "realistic" / f"{d.name}.yaml"
        table = build_map(sweep_file, d)
        write_map(table, args.results / d.name / "map.csv")
        draw_map(table, d.name, args.figures / f"{d.name}_map.png")
        print(f"wrote {args.results / d.name / 'map.csv'}, "
              f"{args.figures / f'{d.name}_map.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
