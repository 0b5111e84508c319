"""Figures (the only package that imports matplotlib).

:mod:`.style` holds the rules every figure follows, :mod:`.run` the figures of one run,
:mod:`.studies` those of sweeps, Monte Carlo and comparisons.
"""

from __future__ import annotations

from .run import FIGURE_NAMES, figures, run_figures, write_plots
from .studies import write_compare_plot, write_heatmap, write_monte_carlo_plot
from .style import FORMATS, Canvas, controller_styles

__all__ = ["FIGURE_NAMES", "FORMATS", "Canvas", "controller_styles", "figures", "run_figures",
           "write_compare_plot", "write_heatmap", "write_monte_carlo_plot", "write_plots"]
