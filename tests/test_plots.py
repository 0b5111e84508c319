"""The figure rules, checked on the figure objects (smcsq.plots.style) and, for the
layout, from matplotlib's renderer (tests/figure_checks.py)."""

from __future__ import annotations

import copy
import itertools
import re

import numpy as np
import pytest

from smcsq.plots import run as figures
from smcsq.plots.style import (
    LAW_STYLES,
    LIMIT,
    PALETTE,
    REFERENCE,
    REFERENCE_DASH,
    Canvas,
    Curve,
    axis_label,
    controller_styles,
    drifting,
    envelope,
    robust_limits,
    tick_labels,
    tick_values,
)
from smcsq.studies.runs import simulate_scenario

from .conftest import scenario, shortened
from .figure_checks import collisions

LABEL = re.compile(r"^.+ \[[^\]]+\]$")


@pytest.fixture(scope="module")
def cart1():
    """Cart 1 tracked: squaring_exact diverges at t = 0.516 s (unstable zero dynamics)."""
    spec = shortened(scenario("msd_track_cart1"), 4.0)
    return spec, simulate_scenario(spec).trajectories


@pytest.fixture(scope="module")
def limited():
    """Surface limits: the command exceeds the elevator limit by orders of magnitude."""
    spec = shortened(scenario("aircraft_flight_path_limited"), 4.0)
    return spec, simulate_scenario(spec).trajectories


@pytest.fixture(scope="module")
def cart1_figs(cart1):
    return built(*cart1)


@pytest.fixture(scope="module")
def limited_figs(limited):
    return built(*limited)


def built(spec, trajectories):
    """Every figure of the run, each drawn (ticks included) on its own canvas."""
    out = {}
    for stem, make in figures.FIGURES:
        canvas = Canvas(("png",))
        fig = make(spec, trajectories, canvas, controller_styles(trajectories))
        if fig is None:
            continue
        canvas.finish()
        fig.canvas.draw()
        out[stem] = (fig, list(canvas.active))
    return out


def test_every_axis_names_quantity_and_unit(cart1_figs, limited_figs):
    for stem, (_, axes) in [*cart1_figs.items(), *limited_figs.items()]:
        for ax in axes:
            assert LABEL.match(ax.get_ylabel()), (stem, ax.get_ylabel())
        bottoms = [ax for ax in axes if ax._smcsq_xlabels]
        assert bottoms and all(ax.get_xlabel() == "time [s]" for ax in bottoms), stem


def test_diverged_curve_does_not_set_the_scale_and_is_named_in_the_legend(cart1, cart1_figs):
    _, trajs = cart1
    fig, axes = cart1_figs["tracking"]
    assert trajs["squaring_exact"].diverged
    for i, ax in enumerate(axes):
        lo, hi = ax.get_ylim()
        ref = trajs["squaring"].x_ref[:, i]
        # The reference sets the scale (sin/cos of amplitude 1), not the 1e4 divergence.
        assert lo >= -3.0 and hi <= 3.0 and lo < ref.min() and hi > ref.max()
        peak = np.max(np.abs(trajs["squaring_exact"].x[:, i]))
        assert peak > 10 * hi
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert any(t.startswith("squaring_exact (diverged at t = 0.5") for t in texts)
    assert "reference" in texts


def test_limits_cover_the_well_behaved_curves_after_the_start_up(cart1, cart1_figs):
    _, trajs = cart1
    _, axes = cart1_figs["tracking_error"]
    t_skip = figures.STARTUP * 4.0
    for i, ax in enumerate(axes):
        lo, hi = ax.get_ylim()
        for name in ("pseudo_inverse", "squaring"):
            tr = trajs[name]
            e = (tr.y - tr.x_ref)[tr.t >= t_skip, i]
            assert lo <= e.min() and e.max() <= hi, (name, i)


def test_legend_is_outside_every_axes(cart1_figs, limited_figs):
    for case in (cart1_figs, limited_figs):
        for stem, (fig, axes) in case.items():
            renderer = fig.canvas.get_renderer()
            for legend in fig.legends:
                box = legend.get_window_extent(renderer)
                for ax in axes:
                    assert not box.overlaps(ax.get_window_extent(renderer)), stem


def test_off_scale_notes_sit_inside_the_axes_above_the_data(cart1, cart1_figs):
    _, trajs = cart1
    fig, axes = cart1_figs["tracking_error"]
    renderer = fig.canvas.get_renderer()
    notes = [(i, t) for i, ax in enumerate(axes) for t in ax.texts
             if t.get_text().startswith("off scale:")]
    assert notes, "the start-up peaks of the high-gain law leave the axes"
    for i, t in notes:
        box = t.get_bbox_patch().get_window_extent(renderer)
        ax_box = t.axes.get_window_extent(renderer)
        assert ax_box.x0 <= box.x0 and box.x1 <= ax_box.x1
        assert ax_box.y0 <= box.y0 and box.y1 <= ax_box.y1
        assert re.search(r": start-up peak -?[0-9.e+-]+ .*at t = [0-9.e+-]+ s", t.get_text())
        # The note covers none of the curves that set the scale: it sits in a band
        # above them.
        note_bottom = t.axes.transData.inverted().transform((box.x0, box.y0))[1]
        for name in ("pseudo_inverse", "squaring"):
            tr = trajs[name]
            e = tr.error[tr.t >= figures.STARTUP * 4.0, i]
            assert e.max() < note_bottom, (name, i)


def test_position_limits_set_the_input_scale_not_the_command(limited, limited_figs):
    spec, trajs = limited
    _, axes = limited_figs["inputs"]
    act = spec.actuators[0]
    lo, hi = axes[0].get_ylim()
    assert lo <= act.lower and act.upper <= hi and hi - lo < 3 * (act.upper - act.lower)
    assert max(np.max(np.abs(tr.u_cmd[:, 0])) for tr in trajs.values()) > 100 * hi
    limits = [ln for ln in axes[0].lines if ln.get_color() == LIMIT["color"]]
    assert sorted(ln.get_ydata()[0] for ln in limits) == [act.lower, act.upper]
    assert any("command" in t.get_text() for t in axes[0].texts)


def test_reference_is_drawn_above_the_tracks(cart1_figs):
    _, axes = cart1_figs["tracking"]
    for ax in axes:
        ref = [ln for ln in ax.lines if ln.get_color() == "black"]
        others = [ln for ln in ax.lines if ln.get_color() != "black"]
        assert len(ref) == 1 and ref[0].get_zorder() > max(o.get_zorder() for o in others)


def test_sliding_figure_is_dimensionless_with_the_band_at_one(cart1, cart1_figs):
    """The laws' sliding variables have different units: the figure shows each law's
    largest component in multiples of the sliding band, on one axis of unit 1."""
    spec, trajs = cart1
    _, (ax,) = cart1_figs["sliding"]
    band = spec.metrics.sliding_band
    assert ax.get_yscale() == "log" and ax.get_ylim()[0] < 1.0
    assert ax.get_ylabel() == "max_i |s_i| / sliding band [1]"
    spans = [p for p in ax.patches if abs(p.get_bbox().y1 - 1.0) < 1e-12]
    assert spans
    tr = trajs["squaring"]
    drawn = [ln for ln in ax.lines if ln.get_color() == controller_styles(trajs)["squaring"].colour
             and ln.get_linestyle() != "None"]
    y = np.asarray(drawn[0].get_ydata())
    assert np.max(y) == pytest.approx(np.max(np.abs(tr.s)) / band, rel=1e-12)


def test_one_colour_and_line_style_per_controller_across_figures(cart1, cart1_figs):
    _, trajs = cart1
    styles = controller_styles(trajs)
    assert len({(s.colour, str(s.dash)) for s in styles.values()}) == len(styles)
    seen: dict[str, set[str]] = {}
    for stem, (fig, _) in cart1_figs.items():
        for legend in fig.legends:
            for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
                name = text.get_text().split(" (")[0]
                if name in styles:
                    seen.setdefault(name, set()).add(handle.get_color())
                    assert handle.get_color() == styles[name].colour, stem
    assert set(seen) == set(trajs) and all(len(c) == 1 for c in seen.values())


def test_styles_depend_on_the_name_alone():
    a = controller_styles(["squaring_sat", "pseudo_inverse", "squaring"])
    b = controller_styles(["squaring", "squaring_sat", "lqr"])
    assert a["squaring_sat"] == b["squaring_sat"] and a["squaring"] == b["squaring"]
    many = controller_styles([f"c{k}" for k in range(30)])
    assert len({(s.colour, str(s.dash)) for s in many.values()}) == 30


def test_events_are_marked_on_time_figures(cart1):
    spec, trajs = cart1
    marked = {}
    for k, v in trajs.items():
        marked[k] = copy.copy(v)
        marked[k].events = ((2.0, "u1 fails"),)
    trajs = marked
    for stem, (_, axes) in built(spec, trajs).items():
        for ax in axes:
            assert any(np.allclose(ln.get_xdata(), 2.0) for ln in ax.lines), stem
        assert any(t.get_text().strip() == "u1 fails" for t in axes[0].texts), stem


def test_an_event_at_t_0_is_drawn_and_labelled_inside_the_axes(cart1):
    spec, trajs = cart1
    marked = {}
    for k, v in trajs.items():
        marked[k] = copy.copy(v)
        marked[k].events = ((0.0, "u1 effectiveness 0.5"),)
    for stem, (fig, axes) in built(spec, marked).items():
        renderer = fig.canvas.get_renderer()
        for ax in axes:
            lo, hi = ax.get_xlim()
            assert lo < 0.0 < hi, stem  # the line is not under the left spine
            assert [ln for ln in ax.lines if np.allclose(ln.get_xdata(), 0.0)]
            spine_x = ax.get_window_extent(renderer).x0
            assert ax.transData.transform((0.0, 0.0))[0] - spine_x > 3.0, stem  # pixels
        (label,) = [t for t in axes[0].texts if t.get_text() == "u1 effectiveness 0.5"]
        box, ax_box = label.get_window_extent(renderer), axes[0].get_window_extent(renderer)
        assert ax_box.x0 < box.x0 and box.x1 < ax_box.x1, stem
        assert ax_box.y0 < box.y0 and box.y1 < ax_box.y1, stem
        assert collisions(fig) == [], stem


def test_labels_of_close_events_are_stacked_not_overlapping(cart1):
    spec, trajs = cart1
    marked = {}
    for k, v in trajs.items():
        marked[k] = copy.copy(v)
        marked[k].events = ((2.0, "elevator effectiveness 0"), (2.1, "reconfigured: law switched"),
                            (3.9, "a late event"))
    for stem, (fig, axes) in built(spec, marked).items():
        texts = [t for t in axes[0].texts if t.get_text() in (
            "elevator effectiveness 0", "reconfigured: law switched", "a late event")]
        assert len(texts) == 3, stem
        assert collisions(fig) == [], stem


def test_drifting_curve_does_not_set_the_scale():
    t = np.linspace(0.0, 30.0, 3001)
    steady = Curve("squaring", t, 0.05 * np.sin(t), {})
    drift = Curve("pseudo_inverse", t, 0.8 * t + np.sin(t), {})
    lo, hi = robust_limits([steady, drift], t_skip=0.9)
    assert drift.drift and not steady.drift
    assert -0.06 < lo < -0.05 and 0.05 < hi < 0.06
    # A large but bounded oscillation is not a drift: it sets the scale.
    big = Curve("squaring", t, 40 * np.sin(t), {})
    lo, hi = robust_limits([big, Curve("pseudo_inverse", t, np.sin(t), {})], t_skip=0.9)
    assert lo < -40 and hi > 40


def test_a_curve_that_is_zero_to_rounding_sets_no_scale():
    # f16_rudder_failure's rudder: the laws that use it drift (it is lost at 10 s), the
    # pseudo-inverse law's is 1e-19 rad of rounding; the axis must show the rudder, not
    # the rounding (it did: every real curve was off scale of a 1e-19 axis).
    t = np.linspace(0.0, 30.0, 3001)
    used = np.where(t < 10.0, -0.0127 * np.sin(t / 4.0), 0.0)
    laws = [Curve("squaring", t, used, {}), Curve("squaring_reconfigured", t, used, {})]
    for shape in (1.0 + np.sin(7.0 * t), used / 0.0127):  # rounding steady, or drifting
        rounding = Curve("pseudo_inverse", t, 1e-19 * shape, {})
        assert all(drifting(c.t, c.y, 0.9) for c in laws)
        lo, hi = robust_limits([*laws, rounding], t_skip=0.9)
        assert lo < -0.012 and hi > 0.0 and hi - lo < 0.02
        assert not any(c.drift for c in laws)
    # A small curve that is not rounding still sets the scale beside a drifting one.
    small = Curve("pseudo_inverse", t, 1e-4 * np.sin(t), {})
    lo, hi = robust_limits([Curve("squaring", t, 0.8 * t, {}), small], t_skip=0.9)
    assert -2e-4 < lo < -1e-4 and 1e-4 < hi < 2e-4


def test_a_chattering_band_does_not_set_the_scale_of_smooth_laws():
    t = np.linspace(0.0, 30.0, 30001)
    smooth = [Curve(f"law{k}", t, (1 + k) * np.sin(t + k), {}) for k in range(3)]
    switching = np.where(np.sin(2 * np.pi * 250 * t) >= 0, 40.0, -40.0)
    chatter = Curve("squaring_exact_sign", t, switching + np.sin(t), {})
    lo, hi = robust_limits([*smooth, chatter], t_skip=0.9)
    assert chatter.chatter and not any(c.chatter for c in smooth)
    assert -3.5 < lo < -3.0 and 3.0 < hi < 3.5
    lines = figures.off_scale_lines([*smooth, chatter], (lo, hi), "N")
    assert any(line.startswith("squaring_exact_sign: chatters") for line in lines)
    # Drawn as the edges of its band, the chattering trace covers nothing inside it.
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    figures.draw_curves(ax, [*smooth, chatter])
    edges = [ln for ln in ax.lines if len(ln.get_xdata()) < 500 and ln.get_linestyle() != "None"]
    assert len(edges) == 2
    medians = sorted(float(np.median(ln.get_ydata())) for ln in edges)
    assert -41.0 < medians[0] < -39.0 and 39.0 < medians[1] < 41.0


def test_a_transient_after_an_event_does_not_set_the_scale():
    t = np.linspace(0.0, 30.0, 30001)
    y = np.sin(t) + np.where((t > 10.0) & (t < 10.4), 900.0, 0.0)  # a burst after a failure
    c = Curve("reconfigured", t, y, {})
    other = Curve("throttle_only", t, 0.5 * np.cos(t), {})
    windows = figures.transient_windows(30.0, [(10.0, "elevator effectiveness 0")])
    lo, hi = robust_limits([c, other], transients=windows)
    assert -1.3 < lo < -1.0 and 1.0 < hi < 1.3
    (line,) = figures.off_scale_lines([c, other], (lo, hi), "rad", transients=windows)[1:]
    assert re.match(r"reconfigured: transient peak (899|90[01]) rad at t = 10(\.[0-9]+)? s$",
                    line), line


def test_envelope_keeps_every_extreme():
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 30001)
    y = rng.standard_normal(t.size)
    te, ye = envelope(t, y)
    assert te.size < 3000 and ye.max() == y.max() and ye.min() == y.min()
    assert te[np.argmax(ye)] == t[np.argmax(y)] and np.all(np.diff(te) >= 0)


def test_ticks_are_round_and_inside():
    assert list(tick_values(-1.1, 1.1, 5)) == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert tick_labels(np.array([-1.0, -0.5, 0.0, 0.5, 1.0])) == ["-1.0", "-0.5", "0", "0.5",
                                                                  "1.0"]
    assert list(tick_values(1e-3, 2e4, 5, log=True)) == [1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0,
                                                         1e3, 1e4][::2]
    assert axis_label("throttle", "1") == "throttle [1]"


def test_figures_are_byte_identical_in_every_format(cart1, tmp_path):
    from smcsq.plots import write_plots

    spec, trajs = cart1
    first, second = tmp_path / "a", tmp_path / "b"
    for d in (first, second):
        d.mkdir()
        names = write_plots(spec, trajs, d, ("png", "pdf", "svg"))
    assert {n.rsplit(".", 1)[1] for n in names} == {"png", "pdf", "svg"}
    for n in names:
        assert (first / n).read_bytes() == (second / n).read_bytes(), n


def test_forked_figures_equal_the_serial_ones_and_a_failed_child_is_redrawn(cart1, tmp_path):
    import os

    from smcsq.plots import write_plots
    from smcsq.plots.run import Forked, _canvas

    spec, trajs = cart1
    serial, forked, fallback = (tmp_path / n for n in ("serial", "forked", "fallback"))
    for d in (serial, forked, fallback):
        d.mkdir()
    names = write_plots(spec, trajs, serial)
    assert write_plots(spec, trajs, forked, parallel=True) == names
    for n in names:
        assert (serial / n).read_bytes() == (forked / n).read_bytes(), n
    pid = os.fork()
    if pid == 0:  # a child that fails before drawing anything
        os._exit(1)
    fig_names = write_plots(spec, trajs, fallback,
                            forked=Forked(pid, spec, trajs, fallback, _canvas(("png",))))
    assert fig_names == names and all((fallback / n).is_file() for n in names)


def test_study_tick_labels_stay_distinct_on_a_narrow_range():
    # Monte Carlo histograms of a metric that varies in its fourth digit (RMS error
    # 11.65 .. 11.93 rad): three significant digits alone read "11.8" three times.
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from smcsq.plots.studies import DistinctFormatter

    fig = Figure()
    ax = fig.add_subplot()
    ax.hist(np.linspace(11.65, 11.93, 30))
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.xaxis.set_major_formatter(DistinctFormatter())
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert len(labels) >= 3 and len(set(labels)) == len(labels)
    values = [float(v) for v in labels]
    assert values == sorted(values)
    # Three digits stay three where they suffice.
    assert DistinctFormatter().format_ticks([0.001, 0.002, 0.005]) == ["0.001", "0.002", "0.005"]
    assert DistinctFormatter().format_ticks([11.75, 11.8, 11.85]) == ["11.75", "11.8", "11.85"]


# --- the shared rules: palette, styles, layout --------------------------------------------

# Machado, Oliveira and Fernandes (2009), severity 1: linear-RGB matrices simulating
# protanopia and deuteranopia.
CVD = {"normal": np.eye(3),
       "protanopia": np.array([[0.152286, 1.052583, -0.204868],
                               [0.114503, 0.786281, 0.099216],
                               [-0.003882, -0.048116, 1.051998]]),
       "deuteranopia": np.array([[0.367322, 0.860646, -0.227968],
                                 [0.280085, 0.672501, 0.047413],
                                 [-0.011820, 0.042940, 0.968881]])}


def _lab(colour: str, vision: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of ``colour`` as seen with ``vision``."""
    from matplotlib.colors import to_rgb

    c = np.array(to_rgb(colour))
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    linear = np.clip(vision @ linear, 0.0, 1.0)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ linear / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


@pytest.mark.parametrize("vision", list(CVD))
def test_the_palette_stays_distinguishable_for_colour_blind_readers(vision):
    """Every pair of law colours at least 15 CIELAB units apart (a difference seen at a
    glance) with normal vision and under simulated protanopia and deuteranopia; every
    colour far from the reference's black and visible on white."""
    m = CVD[vision]
    lab = {c: _lab(c, m) for c in PALETTE}
    for a, b in itertools.combinations(PALETTE, 2):
        assert np.linalg.norm(lab[a] - lab[b]) >= 15.0, (vision, a, b)
    black, white = _lab("#000000", m), _lab("#ffffff", m)
    for c in PALETTE:
        assert np.linalg.norm(lab[c] - black) >= 40.0, (vision, c)
        assert np.linalg.norm(lab[c] - white) >= 30.0, (vision, c)
    # and every controller's colour is one of them
    names = [*LAW_STYLES, "squaring_sat", "nominal", "reconfigured", *(f"c{k}" for k in range(20))]
    assert {s.colour for s in controller_styles(names).values()} <= set(PALETTE)


def test_the_reference_is_drawn_in_a_style_no_law_uses(cart1_figs):
    names = [*LAW_STYLES, "squaring_sat", "squaring_exact_sign_filtered", "nominal",
             "pseudo_inverse_sat", *(f"user{k}" for k in range(40))]
    for name, style in controller_styles(names).items():
        assert style.colour.lower() != REFERENCE["color"], name
        assert style.dash != REFERENCE_DASH, name
        assert style.marker, name  # the reference has none
    _, axes = cart1_figs["tracking"]
    for ax in axes:
        (ref,) = [ln for ln in ax.lines if ln.get_color() == REFERENCE["color"]]
        assert ref.get_marker() in ("None", None, "")
        laws = [ln for ln in ax.lines if ln is not ref and ln.get_linestyle() != "None"]
        assert laws
        for ln in laws:
            assert ln.get_color() != ref.get_color()


def test_each_law_has_its_own_colour_line_style_and_marker():
    styles = controller_styles(["pseudo_inverse", "squaring", "squaring_exact", "lqr",
                                "squaring_sat", "squaring_exact_sign", "pseudo_inverse_sat",
                                "squaring_exact_sat"])
    assert len({(s.colour, str(s.dash)) for s in styles.values()}) == len(styles)
    assert len({s.marker for s in styles.values()}) == len(styles)
    bare = [styles[n] for n in LAW_STYLES]
    assert len({s.colour for s in bare}) == len({str(s.dash) for s in bare}) == len(bare)
    # a variant never shares its law's line style
    assert styles["squaring_sat"].dash != styles["squaring"].dash


def test_the_drawing_order_is_the_same_in_every_panel(cart1_figs):
    """Which controller is on top does not change from panel to panel."""
    for stem, (_, axes) in cart1_figs.items():
        order = None
        for ax in axes:
            lines = [ln for ln in ax.lines if ln.get_linestyle() != "None"
                     and ln.get_color() in PALETTE]
            ranked = [ln.get_color() for ln in sorted(lines, key=lambda ln: ln.get_zorder())]
            ranked = list(dict.fromkeys(ranked))
            assert order is None or ranked == order, stem
            order = ranked


@pytest.fixture(scope="module")
def showcase():
    """Scenarios whose figures hold what has gone wrong before: events at t = 0, close
    events and a divergence after them, eight controllers with chattering ones, a run
    that stops after one sample (nonlinear plant), a divergence at 0.023 s."""
    out = {}
    for name, t_final in (("aircraft_throttle_only", 4.0), ("aircraft_elevator_failure", 12.0),
                          ("msd_matched_disturbance_reaching", 30.0),
                          ("aircraft_nonlinear_flight_path", 2.0),
                          ("aircraft_actuator_delay", 3.0), ("msd_allocation_half_u1", 4.0),
                          ("aircraft_gust_reaching", 4.0)):
        spec = shortened(scenario(name), t_final)
        out[name] = (spec, simulate_scenario(spec).trajectories)
    return out


@pytest.fixture(scope="module")
def showcase_figs(showcase):
    return {name: built(spec, trajs) for name, (spec, trajs) in showcase.items()}


def test_no_text_overlaps_another_text_or_a_spine(showcase_figs, cart1_figs, limited_figs):
    """Tick labels, axis labels, titles, legends, notes and event labels of every
    figure of the showcase, checked from the renderer's extents."""
    cases = {**showcase_figs, "msd_track_cart1": cart1_figs, "limited": limited_figs}
    for name, figs in cases.items():
        for stem, (fig, _) in figs.items():
            assert collisions(fig) == [], (name, stem)


def test_a_run_stopped_after_one_sample_is_marked_and_named_as_the_console_does(
        showcase, showcase_figs):
    _, trajs = showcase["aircraft_nonlinear_flight_path"]
    short = [k for k, tr in trajs.items() if tr.t.size == 1]
    assert short, "squaring leaves the tables' range at once"
    styles = controller_styles(trajs)
    figs = showcase_figs["aircraft_nonlinear_flight_path"]
    for stem in ("tracking", "inputs"):
        fig, axes = figs[stem]
        for ax in axes:
            for k in short:
                marks = [ln for ln in ax.lines if ln.get_marker() == styles[k].marker
                         and ln.get_linestyle() == "None"]
                assert marks and len(marks[0].get_xdata()) == 1, (stem, k)
                lo, hi = ax.get_xlim()
                assert lo < marks[0].get_xdata()[0] < hi
        (legend,) = fig.legends
        texts = [t.get_text() for t in legend.get_texts()]
        for k in short:
            reason = str(trajs[k].divergence_reason).split(":")[0]
            assert f"{k} ({reason})" in texts, texts


def test_nonlinear_figures_label_deviations_from_trim(showcase_figs):
    for stem, (fig, axes) in showcase_figs["aircraft_nonlinear_flight_path"].items():
        if stem == "sliding":
            continue
        assert "deviations from trim" in fig.texts[0].get_text() or any(
            "deviations from trim" in t.get_text() for t in fig.texts), stem
        for ax in axes:
            assert re.match(r"^(avg \|)?Δ", ax.get_ylabel()), (stem, ax.get_ylabel())
    for stem, (_, axes) in showcase_figs["aircraft_throttle_only"].items():
        assert not any("Δ" in ax.get_ylabel() for ax in axes), stem


def test_chattering_laws_do_not_squeeze_the_smooth_ones(showcase, showcase_figs):
    """The inputs' scale is what it would be without the chattering laws, and the
    chattering laws (wider than that) are named in the note."""
    spec, trajs = showcase["msd_matched_disturbance_reaching"]
    windows = figures.transient_windows(30.0, [])
    _, axes = showcase_figs["msd_matched_disturbance_reaching"]["inputs"]
    for j in range(spec.plant.m):
        every = [Curve(k, tr.t, tr.u_applied[:, j], {}) for k, tr in trajs.items()]
        smooth = [c for c in every if "sign" not in c.name]
        lo, hi = robust_limits(smooth, transients=windows)
        both = robust_limits(every, transients=windows)
        sign = trajs["squaring_exact_sign"]
        if j == 0:  # both chattering laws swing over twice as wide: neither sets the scale
            assert both == (lo, hi)
            assert np.ptp(sign.u_applied[sign.t > 4.5, j]) > 2 * (hi - lo)
        else:  # the filtered one is within twice the smooth range: it may set it
            assert both[1] - both[0] < 2.5 * (hi - lo)
            assert np.ptp(sign.u_applied[sign.t > 4.5, j]) > both[1] - both[0]
    note = [t.get_text() for t in axes[0].texts if t.get_text().startswith("off scale:")]
    assert note and "squaring_exact_sign: chatters" in note[0]


# --- resolution --------------------------------------------------------------------

def _png_size(path):
    from PIL import Image

    with Image.open(path) as im:
        return im.size, im.info.get("dpi")


def test_pngs_are_200_dpi_by_default_and_dpi_sets_them(cart1, tmp_path, monkeypatch):
    from smcsq.plots import write_plots

    spec, trajs = cart1
    monkeypatch.delenv("SMCSQ_DPI", raising=False)
    (tmp_path / "a").mkdir()
    write_plots(spec, trajs, tmp_path / "a", ("png",))
    (w, h), dpi = _png_size(tmp_path / "a" / "tracking.png")
    assert round(dpi[0]) == 200 and w == round(10.4 * 200)
    monkeypatch.setenv("SMCSQ_DPI", "100")
    (tmp_path / "b").mkdir()
    write_plots(spec, trajs, tmp_path / "b", ("png",))
    (w2, h2), dpi2 = _png_size(tmp_path / "b" / "tracking.png")
    assert round(dpi2[0]) == 100 and w2 == w // 2 and abs(h2 - h / 2) <= 1


def test_the_dpi_option_of_run(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    from .conftest import small_yaml

    monkeypatch.setenv("SMCSQ_DPI", "200")  # (restored after the test: --dpi sets it)
    path = tmp_path / "s.yaml"
    path.write_text(small_yaml(t_final=0.5))
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "o"),
                                      "--no-timeseries", "--dpi", "60"])
    assert result.exit_code == 0, result.output
    (png,) = list((tmp_path / "o").glob("*/tracking.png"))
    (w, _), dpi = _png_size(png)
    assert round(dpi[0]) == 60 and w == round(10.4 * 60)
    bad = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "o"), "--dpi", "5"])
    assert bad.exit_code == 2


# --- figures of studies ------------------------------------------------------------

@pytest.fixture
def captured(monkeypatch):
    """The Figures the study plots would write, kept instead of encoded."""
    from smcsq.plots import studies

    figs = []
    monkeypatch.setattr(studies, "save_figure", lambda fig, path, fmt: figs.append(fig))
    return figs


def _legend_between_title_and_panels(fig) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    title = fig._suptitle.get_window_extent(renderer)
    assert box.y1 <= title.y0 + 0.5
    for ax in fig.axes:
        if ax.get_visible():
            assert box.y0 >= ax.get_window_extent(renderer).y1 - 0.5


def test_heat_map_hatches_diverged_cells_labels_every_tick_and_marks_the_design(captured,
                                                                                tmp_path):
    from matplotlib.collections import PatchCollection

    from smcsq.plots.studies import write_heatmap

    xs = [1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11]
    ys = [2.0, 3.17, 5.02, 7.95, 12.6, 19.9, 31.6, 50.0]
    grid = np.outer(np.arange(1.0, 9.0), np.ones(9)) * 1e-3
    diverged = np.zeros_like(grid, dtype=bool)
    diverged[0, 4:] = diverged[1, 6:] = True
    failed = grid.copy()
    failed[diverged] = np.nan
    failed[7, 0] = np.nan  # a failed point: no result, not hatched
    write_heatmap("grid", "Q weight on cart3_pos [1/m²]", xs, "gamma [1/s]", ys,
                  {"squaring": failed, "pseudo_inverse": grid}, tmp_path, "h",
                  metric="rms_error", unit="m",
                  diverged={"squaring": diverged, "pseudo_inverse": np.zeros_like(diverged)},
                  design=(1e9, 20.0), design_label="base scenario (weight 1e9, gamma 20)")
    (fig,) = captured
    panels = [ax for ax in fig.axes if ax.get_title() in ("squaring", "pseudo_inverse")]
    by_name = {ax.get_title(): ax for ax in panels}
    hatched = [c for c in by_name["squaring"].collections if isinstance(c, PatchCollection)]
    assert len(hatched) == 1 and hatched[0].get_hatch() == "////"
    assert len(hatched[0].get_paths()) == int(diverged.sum())
    assert not [c for c in by_name["pseudo_inverse"].collections
                if isinstance(c, PatchCollection)]
    for ax in panels:
        assert [t.get_text() for t in ax.get_xticklabels()] == [f"{v:.3g}" for v in xs]
        assert len(ax.get_yticks()) == len(ys)
        (star,) = [ln for ln in ax.lines if ln.get_marker() == "*"]
        x, y = star.get_xdata()[0], star.get_ydata()[0]
        assert x == 6.0 and 5.0 < y < 5.1  # 20 lies just above 19.9, geometrically
    assert panels[0].get_xlabel().endswith("[1/m²]") and "[1/s]" in panels[0].get_ylabel()
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert texts == ["diverged (hatched)", "no result (failed point)",
                     "base scenario (weight 1e9, gamma 20)"]
    _legend_between_title_and_panels(fig)
    assert collisions(fig) == []


def test_a_one_axis_sweep_draws_its_figure(tmp_path):
    """msd_delay's layout (a delay axis, divergences) through the sweep command."""
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    from .conftest import small_yaml

    (tmp_path / "base.yaml").write_text(small_yaml(cart=3, t_final=1.0))
    (tmp_path / "sweep.yaml").write_text(
        "name: delays\nbase: base.yaml\naxes:\n  - path: input_delay\n    label: delay\n"
        "    values: [0.0, 0.01, 0.1]\n")
    result = CliRunner().invoke(app, ["sweep", str(tmp_path / "sweep.yaml"), "--out",
                                      str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    files = sorted(p.name for p in (tmp_path / "out" / "delays").glob("*.png"))
    assert files == ["sweep_rms_error.png"]


def test_sweep_plot_marks_divergences_above_the_data(captured, tmp_path):
    from smcsq.plots.studies import write_sweep_plot

    xs = [0.0, 0.005, 0.01, 0.015, 0.02, 0.05]
    rms = {"pseudo_inverse": np.array([0.06, 0.057, 0.053, 0.05, 0.047, 0.04]),
           "squaring": np.array([0.0027, 0.0025, 0.0023, 0.0021, np.nan, np.nan])}
    effort = {"pseudo_inverse": np.full(6, 3.0), "squaring": np.array([4.0, 4.1, 4.2, 6.0,
                                                                       np.nan, np.nan])}
    diverged = {"pseudo_inverse": np.zeros(6, bool),
                "squaring": np.array([0, 0, 0, 0, 1, 1], bool)}
    write_sweep_plot("delays", "input delay [s]", xs,
                     [("rms_error of the tracked state [m]", rms),
                      ("total control_effort [N]", effort)],
                     diverged, tmp_path, "s", design=0.02, design_label="base (0.02 s)")
    (fig,) = captured
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes[0].get_yscale() == "log"  # 0.0021 .. 0.06: over a decade
    for ax, series in zip(axes, (rms, effort), strict=True):
        marks = [ln for ln in ax.lines if ln.get_marker() == "x"]
        assert len(marks) == 1 and list(marks[0].get_xdata()) == [0.02, 0.05]
        # above every value: in axes fraction, higher than the data's top
        top = max(np.nanmax(v) for v in series.values())
        data_top = ax.transAxes.inverted().transform(ax.transData.transform((0, top)))[1]
        assert min(marks[0].get_ydata()) > data_top
    assert axes[-1].get_xlabel() == "input delay [s]"
    _legend_between_title_and_panels(fig)
    assert collisions(fig) == []


def test_monte_carlo_histograms_flag_divergence_and_keep_their_boxes_above_the_bars(
        captured, tmp_path):
    from smcsq.plots.studies import write_monte_carlo_plot

    rng = np.random.default_rng(3)
    n = 50
    values = {("squaring", "gamma_fp", "rms_error"): 0.048 + 0.0004 * rng.standard_normal(n),
              ("squaring", "total", "diverged"): np.zeros(n),
              ("pseudo_inverse", "gamma_fp", "rms_error"): 11.8 + rng.standard_normal(n),
              ("pseudo_inverse", "total", "diverged"): np.ones(n),
              ("lqr", "gamma_fp", "rms_error"): 1 + 0.1 * rng.standard_normal(n),
              ("lqr", "total", "diverged"): (np.arange(n) < 3).astype(float)}
    write_monte_carlo_plot("mc", [("gamma_fp", "rms_error", "RMS error gamma_fp")], values,
                           ["squaring", "pseudo_inverse", "lqr"], tmp_path, "m",
                           {("gamma_fp", "rms_error"): "rad"})
    (fig,) = captured
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    sq, pi, lqr = fig.axes[:3]
    assert any("diverged in all 50 realisations" in t.get_text() for t in pi.texts)
    assert not pi.patches  # nothing drawn for it
    (box,) = [t for t in lqr.texts if t.get_text().startswith("mean")]
    assert "3 of 50 diverged, not shown" in box.get_text()
    assert sum(p.get_height() for p in lqr.patches) == n - 3
    for ax in (sq, lqr):
        (stat,) = [t for t in ax.texts if t.get_text().startswith("mean")]
        frame = stat.get_bbox_patch().get_window_extent(renderer)
        for bar in ax.patches:
            assert bar.get_window_extent(renderer).y1 <= frame.y0 + 0.5
        assert ax.get_xlabel() == "RMS error gamma_fp [rad]"
    assert collisions(fig) == []


def test_monte_carlo_distributions_give_each_law_its_own_scale(captured, tmp_path):
    import pandas as pd

    from smcsq.plots.studies import write_distributions_plot

    spec = scenario("aircraft_gust")
    rng = np.random.default_rng(0)
    rows = []
    for r in range(50):
        for name, scale in (("pseudo_inverse", 11.8), ("squaring", 0.048)):
            rows += [(r, 1, "aircraft_gust", name, "gamma_fp", "rms_error",
                      scale * (1 + 0.005 * rng.standard_normal()), "rad"),
                     (r, 1, "aircraft_gust", name, "total", "control_effort",
                      (750 if scale > 1 else 51) + rng.standard_normal(), "1"),
                     (r, 1, "aircraft_gust", name, "total", "diverged", 0.0, "1")]
    frame = pd.DataFrame(rows, columns=["realisation", "seed", "scenario", "controller",
                                        "variable", "metric", "value", "unit"])
    write_distributions_plot(spec, frame, tmp_path / "d.png")
    (fig,) = captured
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 4  # (RMS error, effort) x (two laws)
    for ax in panels:
        # the realisations spread over most of their panel, whatever the other law does
        dots = [c for c in ax.collections if len(c.get_offsets()) == 50]
        ys = dots[0].get_offsets()[:, 1]
        lo, hi = (ax.transData.transform((0, v))[1] for v in (ys.min(), ys.max()))
        assert hi - lo > 0.6 * ax.get_window_extent(renderer).height
        assert re.search(r"\[(rad|1)\]$", ax.get_ylabel()), ax.get_ylabel()
    assert "total control effort (1/T)∫|u|dt [1]" in {ax.get_ylabel() for ax in panels}
    _legend_between_title_and_panels(fig)
    assert collisions(fig) == []


def test_compare_plot_bars_are_linear_and_name_the_variable(captured, tmp_path):
    from smcsq.plots.studies import write_compare_plot

    write_compare_plot("rms_error across runs", ["a", "b", "c"],
                       {"squaring cart3_pos": [0.0027, 0.08, 0.5],
                        "pseudo_inverse cart3_pos": [0.06, 0.06, float("nan")]},
                       "rms_error", tmp_path / "c.png",
                       units={"squaring cart3_pos": "m", "pseudo_inverse cart3_pos": "m"},
                       metric="rms_error")
    (fig,) = captured
    (ax,) = [a for a in fig.axes if a.get_visible()]
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
    assert ax.get_ylabel() == "rms_error of cart3_pos [m]"
    _legend_between_title_and_panels(fig)
    assert collisions(fig) == []


def test_compare_plot_gives_each_unit_its_own_panel(captured, tmp_path):
    from smcsq.plots.studies import write_compare_plot

    write_compare_plot("control_effort across runs", ["a", "b"],
                       {"squaring elevator": [0.6, 0.7], "squaring throttle": [50.0, 51.0],
                        "squaring total": [51.0, 52.0]}, "control_effort", tmp_path / "c.png",
                       units={"squaring elevator": "rad", "squaring throttle": "1",
                              "squaring total": "1"}, metric="control_effort")
    (fig,) = captured
    labels = [a.get_ylabel() for a in fig.axes if a.get_visible()]
    assert labels == ["control_effort of elevator [rad]", "control_effort [1]"]


def test_tune_figures_keep_the_one_legend_rule_and_name_parameters_with_units(captured,
                                                                             tmp_path):
    from smcsq.plots.labels import Names, parameter_label
    from smcsq.plots.studies import write_history_plot, write_parameters_plot

    numbers = np.arange(12.0)
    values = np.linspace(1.0, 0.1, 12).reshape(12, 1)
    values[3] = np.nan
    feasible = np.arange(12) % 3 != 0
    write_history_plot("study", numbers, values, feasible,
                       ["p95 rms_error of cart3_pos (squaring) [m]"], ["minimize"], [0.5],
                       tmp_path / "h.png")
    names = Names(["cart3_pos"], ["m"], ["u1", "u2"], ["N", "N"], ["cart3_pos"])
    paths = ["design.gamma", "design.Q.weight", "design.R.0"]
    shown = {p: parameter_label(p, names) for p in paths}
    assert shown == {"design.gamma": "gamma [1/s]",
                     "design.Q.weight": "Q weight on cart3_pos [1/m²]",
                     "design.R.0": "R weight on u1 [1/N²]"}
    params = {p: np.geomspace(1.0, 100.0, 12) for p in paths}
    write_parameters_plot("study", params, paths, values, feasible,
                          ["p95 rms_error of cart3_pos (squaring) [m]"], numbers,
                          tmp_path / "p.png", shown)
    history, parameters = captured
    _legend_between_title_and_panels(history)
    assert [ax.get_xlabel() for ax in parameters.axes[:3]] == list(shown.values())
    for fig in captured:
        assert collisions(fig) == []


def test_distribution_panels_have_no_stray_tick_labels(captured, tmp_path):
    import pandas as pd

    from smcsq.plots.studies import write_distributions_plot

    rows = [(r, 1, "s", "squaring", v, m, 1.0 + 0.01 * r, "m")
            for r in range(10) for v, m in (("cart3_pos", "rms_error"),
                                            ("total", "control_effort"))]
    rows += [(r, 1, "s", "squaring", "total", "diverged", 0.0, "1") for r in range(10)]
    frame = pd.DataFrame(rows, columns=["realisation", "seed", "scenario", "controller",
                                        "variable", "metric", "value", "unit"])
    write_distributions_plot(scenario("msd_track_cart3"), frame, tmp_path / "d.png")
    (fig,) = captured
    fig.canvas.draw()
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels() if t.get_text()] == []


def test_a_diverged_curve_stops_where_it_leaves_the_axes(cart1, cart1_figs):
    """Drawn on, a diverging oscillation covers the panel as a solid slab: the curve is
    drawn up to the first sample beyond three half-heights of the axes."""
    _, trajs = cart1
    colour = controller_styles(trajs)["squaring_exact"].colour
    _, axes = cart1_figs["tracking"]
    for ax in axes:
        (line,) = [ln for ln in ax.lines if ln.get_color() == colour
                   and ln.get_linestyle() != "None" and len(ln.get_xdata()) > 2]
        lo, hi = ax.get_ylim()
        y = np.asarray(line.get_ydata())
        far = np.abs(y - (lo + hi) / 2) > 3 * (hi - lo) / 2
        assert far.sum() <= 1 and (not far.any() or far[-1])
        assert line.get_xdata()[-1] <= trajs["squaring_exact"].t[-1]
