"""Figures of studies over many runs: robust Monte Carlo distributions and tuning
(history, Pareto front, parameter importances, objective against each parameter).

Imported only when figures are written (matplotlib, Agg backend). The functions take
plain arrays and tables, not optuna objects, so they are easy to test.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from .spec import ScenarioSpec

if TYPE_CHECKING:
    import pandas as pd

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:olive", "tab:cyan")


def _unit(label: str, unit: str) -> str:
    return f"{label} [{unit}]" if unit else label


def _effort_unit(spec: ScenarioSpec) -> str:
    units = set(spec.plant.input_units)
    return units.pop() if len(units) == 1 else ""


def _log_scale_fits(values: np.ndarray) -> bool:
    v = values[np.isfinite(values)]
    return bool(v.size) and float(v.min()) > 0 and float(v.max()) / float(v.min()) > 30


def write_distributions_plot(spec: ScenarioSpec, frame: pd.DataFrame, path: Path) -> None:
    """Per controller, the distribution over realisations of each tracked state's RMS
    error and of the total control effort: a box (quartiles, whiskers to the 5th and 95th
    percentiles), every realisation as a dot, and the mean, p95 and worst marked.
    Realisations in which the controller diverged are left out and counted under its
    name."""
    panels = [(spec.plant.state_names[i], "rms_error",
               _unit(f"RMS error of {spec.plant.state_names[i]}", spec.plant.state_units[i]))
              for i in spec.tracked]
    panels.append(("total", "control_effort",
                   _unit("total control effort (1/T)∫|u|dt", _effort_unit(spec))))
    names = list(dict.fromkeys(frame["controller"]))
    flags = frame[(frame["variable"] == "total") & (frame["metric"] == "diverged")]
    diverged = {(r.controller, r.realisation) for r in flags.itertuples() if r.value > 0}
    total = flags.groupby("controller")["realisation"].nunique().to_dict()
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 + 2.2 * len(names) * len(panels)
                                                      / 1.6, 4.4), squeeze=False)
    count = int(frame["realisation"].nunique())
    fig.suptitle(f"{spec.name}: {count} realisations"
                 + (" (drawn plants, laws designed on the nominal plant)"
                    if spec.uncertainty is not None else ""), fontsize=10)
    rng = np.random.default_rng(0)  # jitter of the dots only
    handles = {}
    for ax, (variable, metric, label) in zip(axes[0], panels, strict=True):
        data = []
        for name in names:
            sel = frame[(frame["controller"] == name) & (frame["variable"] == variable)
                        & (frame["metric"] == metric)]
            keep = np.array([(name, r) not in diverged for r in sel["realisation"]], bool)
            v = sel["value"].to_numpy()[keep] if keep.size else np.zeros(0)
            data.append(v[np.isfinite(v)])
        allv = np.concatenate(data) if data else np.zeros(0)
        log = _log_scale_fits(allv)
        for k, v in enumerate(data):
            if not v.size:
                continue
            colour = _COLOURS[k % len(_COLOURS)]
            ax.boxplot([v], positions=[k], widths=0.5, whis=(5, 95), showfliers=False,
                       medianprops={"color": "k"}, boxprops={"color": colour},
                       whiskerprops={"color": colour}, capprops={"color": colour})
            ax.scatter(k + rng.uniform(-0.18, 0.18, v.size), v, s=8, color=colour,
                       alpha=0.45, lw=0)
            handles["mean"] = ax.scatter([k + 0.33], [np.mean(v)], marker="D", s=22,
                                         color="k", zorder=3)
            handles["p95"] = ax.scatter([k + 0.33], [np.percentile(v, 95)], marker="^",
                                        s=26, color="tab:red", zorder=3)
            handles["worst"] = ax.scatter([k + 0.33], [np.max(v)], marker="x", s=26,
                                          color="k", zorder=3)
        ticks = []
        for name in names:
            n_div = sum(1 for c, _ in diverged if c == name)
            ticks.append(f"{name}\n{n_div}/{total.get(name, 0)} diverged")
        ax.set_xticks(range(len(names)), ticks, fontsize=7)
        ax.set_xlim(-0.6, len(names) - 0.3)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="y", alpha=0.3, which="both" if log else "major")
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=3,
                   fontsize=8, frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.24, wspace=0.45)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_history_plot(title: str, numbers: np.ndarray, values: np.ndarray,
                       feasible: np.ndarray, labels: Sequence[str],
                       directions: Sequence[str], base: Sequence[float | None],
                       path: Path) -> None:
    """Objective against trial number: feasible and infeasible trials, failed trials
    along the bottom, the best feasible value so far, and the base design's value.

    ``values`` is (trials, objectives), NaN for a failed trial."""
    k = len(labels)
    fig, axes = plt.subplots(k, 1, figsize=(7.8, 2.9 * k + 0.7), squeeze=False)
    fig.suptitle(title, fontsize=10)
    for j, ax in enumerate(axes[:, 0]):
        v = values[:, j] if values.size else np.zeros(0)
        ok = np.isfinite(v)
        good = ok & feasible
        bad = ok & ~feasible
        ax.scatter(numbers[good], v[good], s=14, color="tab:blue", label="feasible trial")
        ax.scatter(numbers[bad], v[bad], s=16, marker="x", color="0.55",
                   label="infeasible (constraint violated)")
        if np.any(good):
            order = np.argsort(numbers[good])
            seq = v[good][order]
            best = (np.minimum.accumulate(seq) if directions[j] == "minimize"
                    else np.maximum.accumulate(seq))
            ax.step(numbers[good][order], best, where="post", color="tab:green", lw=1.4,
                    label="best feasible so far")
        if base[j] is not None and math.isfinite(base[j]):
            ax.axhline(base[j], color="tab:red", ls="--", lw=1.1, label="base design")
        if _log_scale_fits(np.append(v[ok], [b for b in [base[j]] if b is not None])):
            ax.set_yscale("log")
        failed = ~ok
        if np.any(failed):
            ax.plot(numbers[failed], np.zeros(int(failed.sum())), "|", color="tab:red",
                    ms=10, transform=ax.get_xaxis_transform(), label="failed trial")
        ax.set_ylabel(labels[j], fontsize=8)
        ax.set_xlabel("trial number", fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.subplots_adjust(left=0.11, right=0.7, top=1 - 0.55 / fig.get_figheight(),
                        bottom=0.5 / fig.get_figheight() + 0.05, hspace=0.45)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_pareto_plot(title: str, values: np.ndarray, on_front: np.ndarray,
                      chosen: int | None, labels: Sequence[str], base: Sequence[float | None],
                      infeasible: np.ndarray, path: Path) -> None:
    """Two objectives: every feasible trial, the Pareto front, the trial closest to the
    utopia point, infeasible trials and the base design."""
    fig, ax = plt.subplots(figsize=(7.8, 4.8))
    fig.suptitle(title, fontsize=10)
    if infeasible.size:
        ax.scatter(infeasible[:, 0], infeasible[:, 1], s=14, marker="x", color="0.7",
                   label="infeasible trial")
    rest = values[~on_front]
    ax.scatter(rest[:, 0], rest[:, 1], s=14, color="tab:blue", alpha=0.6,
               label="feasible trial")
    front = values[on_front]
    order = np.argsort(front[:, 0])
    ax.plot(front[order, 0], front[order, 1], "-o", color="tab:green", ms=5, lw=1.2,
            label="Pareto front")
    if chosen is not None:
        ax.scatter([values[chosen, 0]], [values[chosen, 1]], s=110, facecolors="none",
                   edgecolors="k", lw=1.5, label="closest to the utopia point (best.yaml)")
    if all(b is not None and math.isfinite(b) for b in base):
        ax.scatter([base[0]], [base[1]], s=70, marker="*", color="tab:red",
                   label="base design")
    every = np.vstack([values, infeasible]) if infeasible.size else values
    for axis, col in (("x", 0), ("y", 1)):
        extra = [base[col]] if base[col] is not None else []
        if _log_scale_fits(np.append(every[:, col], extra)):
            (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    ax.set_xlabel(labels[0], fontsize=8)
    ax.set_ylabel(labels[1], fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.subplots_adjust(left=0.11, right=0.62, top=0.9, bottom=0.12)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_importance_plot(title: str, importances: Mapping[str, Mapping[str, float]],
                          path: Path) -> None:
    """Horizontal bars of each parameter's importance, one panel per objective."""
    k = len(importances)
    fig, axes = plt.subplots(1, k, figsize=(4.6 * k + 1.6, 3.4), squeeze=False)
    fig.suptitle(title, fontsize=10)
    for ax, (objective, values) in zip(axes[0], importances.items(), strict=True):
        names = list(values)[::-1]
        ax.barh(range(len(names)), [values[n] for n in names], color="tab:blue")
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel("importance (PED-ANOVA, normalised to sum 1)", fontsize=8)
        ax.set_title(objective, fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
    fig.subplots_adjust(left=0.22 if k == 1 else 0.14, right=0.97, top=0.8, bottom=0.17,
                        wspace=0.7)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_parameters_plot(title: str, params: Mapping[str, np.ndarray],
                          log_params: Sequence[str], values: np.ndarray,
                          feasible: np.ndarray, labels: Sequence[str], numbers: np.ndarray,
                          path: Path) -> None:
    """Each objective (rows) against each parameter (columns), feasible trials coloured
    by trial number, infeasible ones grey."""
    names = list(params)
    rows, cols = len(labels), len(names)
    fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols + 1.6, 2.6 * rows + 0.9),
                             squeeze=False)
    fig.suptitle(title, fontsize=10)
    mappable = None
    for j in range(rows):
        v = values[:, j]
        ok = np.isfinite(v)
        for c, name in enumerate(names):
            ax = axes[j, c]
            x = params[name]
            numeric = x.dtype.kind in "fiu"
            if not numeric:
                cats = list(dict.fromkeys(x.tolist()))
                x = np.array([cats.index(e) for e in x.tolist()], dtype=float)
                ax.set_xticks(range(len(cats)), [str(e) for e in cats], fontsize=7)
            bad = ok & ~feasible
            ax.scatter(x[bad], v[bad], s=10, marker="x", color="0.7")
            good = ok & feasible
            mappable = ax.scatter(x[good], v[good], s=12, c=numbers[good], cmap="viridis",
                                  vmin=float(numbers.min()) if numbers.size else 0,
                                  vmax=float(numbers.max()) if numbers.size else 1)
            if name in log_params:
                ax.set_xscale("log")
            if _log_scale_fits(v[ok]):
                ax.set_yscale("log")
            if j == rows - 1:
                ax.set_xlabel(name, fontsize=8)
            if c == 0:
                ax.set_ylabel(labels[j], fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.09, right=0.88, top=1 - 0.6 / fig.get_figheight(),
                        bottom=0.55 / fig.get_figheight() + 0.06, wspace=0.35, hspace=0.35)
    if mappable is not None:
        cax = fig.add_axes((0.9, 0.2, 0.015, 0.6))
        bar = fig.colorbar(mappable, cax=cax)
        bar.set_label("trial number (grey x: infeasible)", fontsize=8)
        bar.ax.tick_params(labelsize=7)
        bar.locator = MaxNLocator(integer=True)
        bar.update_ticks()
    fig.savefig(path, dpi=100)
    plt.close(fig)
