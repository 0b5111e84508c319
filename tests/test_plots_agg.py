"""What makes a run's figures cheaper must not change them: the text-caching Agg canvas
(smcsq.plots.agg) draws matplotlib's own pixels, and the figures drawn without cyclic
garbage collection give the collector back as it was."""

from __future__ import annotations

import gc

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure

from smcsq.plots import agg
from smcsq.plots import run as figures
from smcsq.plots.style import Canvas, controller_styles
from smcsq.studies.runs import simulate_scenario

from .conftest import scenario, shortened


def _pixels(fig: Figure) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def _run_pixels(spec, trajectories, stock: bool) -> dict[str, np.ndarray]:
    canvas = Canvas(("png",))
    if stock:
        FigureCanvasAgg(canvas.fig)  # matplotlib's own canvas and renderer
    styles = controller_styles(trajectories)
    out = {}
    for stem, make in figures.FIGURES:
        fig = make(spec, trajectories, canvas, styles)
        if fig is not None:
            canvas.finish()
            out[stem] = _pixels(fig)
    assert isinstance(canvas.fig.canvas.get_renderer(), agg.TextCachingRenderer) == (
        agg.SUPPORTED and not stock)
    return out


@pytest.mark.parametrize("name, t_final", [("msd_track_cart3", 6.0),
                                           ("aircraft_elevator_failure", 12.0)])
def test_a_runs_figures_have_matplotlibs_own_pixels(name, t_final):
    """Every figure of a run (titles, legends, tick labels, notes, event labels), drawn
    twice on the text-caching canvas (the second time from the caches) and once on
    matplotlib's: the same RGBA buffers."""
    spec = shortened(scenario(name), t_final)
    trajectories = simulate_scenario(spec).trajectories
    fast = _run_pixels(spec, trajectories, stock=False)
    again = _run_pixels(spec, trajectories, stock=False)
    stock = _run_pixels(spec, trajectories, stock=True)
    assert set(fast) == set(stock) and "tracking" in fast
    for stem in stock:
        assert fast[stem].shape == stock[stem].shape, stem
        assert np.array_equal(fast[stem], stock[stem]), stem
        assert np.array_equal(again[stem], stock[stem]), stem


def _text_figure(canvas_class: type, dpi: float, size: float) -> Figure:
    fig = Figure(figsize=(4.0, 3.0), dpi=dpi)
    canvas_class(fig)
    ax = fig.add_axes((0.18, 0.15, 0.7, 0.7))
    ax.plot([0.0, 1.0], [0.0, 1.0])
    ax.set_ylabel("Δγ [rad/s]", fontsize=size)  # rotated by 90 degrees
    ax.set_title("a title, bold", loc="left", fontweight="bold", fontsize=size)
    ax.text(0.2, 0.5, "at 33 degrees\nand a second line", rotation=33, fontsize=size)
    ax.text(0.1, 0.2, r"mathtext $\int_0^t |u|\,dt$", fontsize=size)
    ax.text(0.5, 0.8, "not antialiased", fontsize=size, antialiased=False)
    ax.text(0.5, 0.1, "italic, serif", fontsize=size, style="italic", family="serif")
    return fig


@pytest.mark.parametrize("dpi, size", [(137.0, 9.0), (200.0, 9.0), (200.0, 6.5)])
def test_rotated_math_and_styled_text_have_matplotlibs_own_pixels(dpi, size):
    """The same strings at another resolution or size after the caches hold them (a
    cache keyed too loosely would draw the first one's glyphs): matplotlib's pixels."""
    _pixels(_text_figure(agg.Canvas, 137.0, 9.0))  # fill the caches first
    fast = _pixels(_text_figure(agg.Canvas, dpi, size))
    stock = _pixels(_text_figure(FigureCanvasAgg, dpi, size))
    assert fast.shape == stock.shape and np.array_equal(fast, stock)


def test_the_fast_path_is_used_on_the_matplotlib_it_was_checked_against():
    """smcsq.plots.agg repeats private methods of matplotlib 3.10-3.11's Agg renderer; on
    those versions the fast path must be on (on another, the stock renderer is used and
    the tests above compare it with itself)."""
    major_minor = tuple(int(p) for p in matplotlib.__version__.split(".")[:2])
    if major_minor in ((3, 10), (3, 11)):
        assert agg.SUPPORTED


def test_without_support_the_canvas_uses_matplotlibs_renderer(monkeypatch):
    monkeypatch.setattr(agg, "SUPPORTED", False)
    fig = _text_figure(agg.Canvas, 100.0, 8.0)
    renderer = fig.canvas.get_renderer()
    assert type(renderer) is RendererAgg
    assert np.array_equal(_pixels(fig), _pixels(_text_figure(FigureCanvasAgg, 100.0, 8.0)))


def test_the_text_caches_stay_bounded(monkeypatch):
    monkeypatch.setattr(agg, "MAX_ENTRIES", 5)
    fig = Figure(figsize=(3.0, 2.0), dpi=72)
    agg.Canvas(fig)
    for k in range(40):
        fig.text(0.1, 0.02 * (k % 45), f"string {k}", fontsize=6)
    fig.canvas.draw()
    assert len(agg._LAYOUTS) <= 5 and len(agg._EXTENTS) <= 5


def test_figures_are_drawn_without_collections_and_the_collector_is_given_back(
        monkeypatch, tmp_path):
    spec = shortened(scenario("msd_track_cart3"), 2.0)
    trajectories = simulate_scenario(spec).trajectories
    seen = []

    def probe(s, t, c, st):
        seen.append(gc.isenabled())
        return None

    monkeypatch.setattr(figures, "FIGURES", (("probe", probe),))
    was = gc.isenabled()
    try:
        gc.enable()
        figures.write_plots(spec, trajectories, tmp_path)
        assert seen == [False] and gc.isenabled()
        gc.disable()  # a caller that had turned it off keeps it off
        figures.write_plots(spec, trajectories, tmp_path)
        assert seen == [False, False] and not gc.isenabled()
        gc.enable()

        def broken(s, t, c, st):
            raise RuntimeError("a figure failed")

        monkeypatch.setattr(figures, "FIGURES", (("broken", broken),))
        with pytest.raises(RuntimeError):
            figures.write_plots(spec, trajectories, tmp_path)
        assert gc.isenabled()
    finally:
        if was:
            gc.enable()
        else:
            gc.disable()


def test_a_forked_child_shapes_its_text_with_its_own_fonts():
    """matplotlib gives a forked child new FT2Font objects (the parent's share their file
    offsets with it, and drawing with them failed: "FT_Load_Glyph ... too many hints");
    the shaped glyphs, which hold them, are forgotten there too."""
    import os

    _pixels(_text_figure(agg.Canvas, 100.0, 8.0))
    assert agg._LAYOUTS
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            empty = not agg._LAYOUTS
            same = np.array_equal(_pixels(_text_figure(agg.Canvas, 100.0, 8.0)),
                                  _pixels(_text_figure(FigureCanvasAgg, 100.0, 8.0)))
            code = 0 if empty and same else 3
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
