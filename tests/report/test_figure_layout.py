"""What a reader of report.html sees (issue 14 item 7): maps at their own aspect with the
legend below the x label and a colour bar as tall as the map, units on every colour bar,
short overlay legends, nothing cut off, file names of at most 80 characters, the altitude
figure of a flown run and the violating samples marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from recording.synthetic import write_synthetic_run

from uavmission.api.report import MAX_NAME, _file_name, build_report
from uavmission.recording import read_run
from uavmission.report import build_figures
from uavmission.report.figures import BuiltFigure, fit_extent, legend_labels
from uavmission.report.summary import summarise, violation_depths

from .test_simulate_figures import _sim_topics
from .test_tracking_figures import _track_topics

LONG = "A mission whose name runs on and on — with a long clause after its dash, as users write"


def _draw(fig: Figure) -> None:
    FigureCanvasAgg(fig).draw()


def _by_name(log) -> dict[str, Figure]:
    return {b.spec.name: b.figure for b in build_figures([log])}


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory):
    return read_run(write_synthetic_run(tmp_path_factory.mktemp("plain"), seed=0).path)


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory):
    run = write_synthetic_run(tmp_path_factory.mktemp("sim"), steps=40, extra=_sim_topics)
    return read_run(run.path)


@pytest.fixture(scope="module")
def track(tmp_path_factory: pytest.TempPathFactory):
    run = write_synthetic_run(tmp_path_factory.mktemp("track"), steps=40, extra=_track_topics,
                              extra_metrics=lambda k: {"components": 1 + k % 5,
                                                       "filter_time_ms": 1.0 + 0.1 * k})
    return read_run(run.path)


def _strip(log) -> None:
    """Make the log's map a 60 m by 18 m strip (a search-and-track path's extent)."""
    log.problem_json = {**log.problem_json, "bounds": [-50.0, 0.0, 10.0, 18.0], "area": None}


def _inside(fig: Figure) -> None:
    """Every title, suptitle, legend and axis label lies inside the canvas (not cut off)."""
    _draw(fig)
    r = fig.canvas.get_renderer()
    w, h = fig.canvas.get_width_height()
    texts = [ax.title for ax in fig.axes] + [ax.xaxis.label for ax in fig.axes]
    texts += [ax.yaxis.label for ax in fig.axes]
    if fig._suptitle is not None:
        texts.append(fig._suptitle)
    boxes = [t.get_window_extent(r) for t in texts if t.get_text() and t.get_visible()]
    boxes += [lg.get_window_extent(r) for lg in fig.legends]
    boxes += [ax.get_legend().get_window_extent(r) for ax in fig.axes if ax.get_legend()]
    for b in boxes:
        assert b.x0 >= -1 and b.y0 >= -1 and b.x1 <= w + 1 and b.y1 <= h + 1, (b, w, h)


def test_a_long_strip_gets_a_wide_figure_with_a_colour_bar_as_tall_as_the_map(plain) -> None:
    log = read_run(plain.path)  # its own copy: the map is changed
    _strip(log)
    for name in ("trajectory", "footprints"):
        fig = _by_name(log)[name]
        _inside(fig)
        w, h = fig.get_size_inches()
        assert w / h > 1.6  # not a square figure around a thin strip
        r = fig.canvas.get_renderer()
        ax, cbar = fig.axes[0], fig.axes[1]
        box, cbox = ax.get_window_extent(r), cbar.get_window_extent(r)
        span = np.ptp(ax.get_xlim()) / np.ptp(ax.get_ylim())
        assert span > 2.5 and box.width / box.height == pytest.approx(span, rel=0.02)  # 1:1
        assert cbox.height <= 1.05 * box.height  # not far taller than the map
        # the legend is below the x label, not over it
        (legend,) = fig.legends
        assert legend.get_window_extent(r).y1 <= ax.xaxis.label.get_window_extent(r).y0 + 1
        assert "(1/m²)" in cbar.get_ylabel()


def test_fit_extent_widens_only_the_short_side() -> None:
    assert fit_extent((0, 0, 10, 8)) == (0, 0, 10, 8)
    x0, y0, x1, y1 = fit_extent((-50, 5, 10, 7))
    assert (x0, x1) == (-50, 10) and y1 - y0 == pytest.approx(18) and (y0 + y1) / 2 == 6
    x0, y0, x1, y1 = fit_extent((0, 0, 1, 100))
    assert (y0, y1) == (0, 100) and x1 - x0 == pytest.approx(30)


def test_overlay_legends_name_the_planner_not_the_mission(plain, tmp_path: Path) -> None:
    other = read_run(write_synthetic_run(tmp_path, planner="lawnmower", seed=2).path)
    built = {b.spec.name: b.figure for b in build_figures([plain, other]) if b.run_index is None}
    for name in ("coverage", "solve_time"):
        fig = built[name]
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "mpc" in labels and "lawnmower" in labels
        assert not any("synthetic" in lb for lb in labels)
        assert "synthetic" in fig.axes[0].get_title()  # the title names the shared mission
        _inside(fig)
    # different missions: the label keeps the mission, cut at its dash clause
    other.mission_name = LONG
    other.label_override = f"{LONG} / lawnmower"
    assert legend_labels([plain, other]) == ["synthetic / mpc",
                                             "A mission whose name runs on and on / lawnmower"]


@pytest.mark.parametrize("which", ["sim", "track"])
def test_every_figure_fits_its_canvas(which: str, request: pytest.FixtureRequest) -> None:
    for fig in _by_name(request.getfixturevalue(which)).values():
        _inside(fig)


def test_units_and_labels(sim, track) -> None:
    figs = _by_name(sim)
    assert figs["motors"].axes[0].get_ylabel() == "rotor-speed command (rad/s)"
    belief = _by_name(track)["belief_snapshots"]
    panels = [ax for ax in belief.axes if ax.get_images()]
    bars = [ax for ax in belief.axes if ax not in panels and ax.get_visible()]
    assert len(bars) == len(panels) > 1  # one colour bar per snapshot
    assert any("(1/m²)" in bar.get_ylabel() for bar in bars)
    assert all(ax.get_xlabel() or ax.get_ylabel() for ax in panels[::3])
    assert any(ax.get_xlabel() == "x east (m)" for ax in panels)
    assert any(ax.get_ylabel() == "y north (m)" for ax in panels)
    title = _by_name(track)["components_time"].axes[0].get_title()
    assert "\n" in title  # two lines: the run's label does not run off the figure


def test_figure_names_stay_within_80_characters(plain, tmp_path: Path) -> None:
    other = read_run(write_synthetic_run(tmp_path, planner="lawnmower", seed=2).path)
    for log in (plain, other):
        log.label_override = f"{LONG} / {log.planner} / waypoint-slice"
    try:
        built = build_figures([plain, other])
        names = [_file_name(b, [plain, other], fmt) for b in built for fmt in ("png", "svg")]
        assert max(len(n) for n in names) <= MAX_NAME
        assert len(set(names)) == len(names)  # still one file per figure
        assert any(n.startswith("trajectory-2-a-mission") for n in names)
        fake = BuiltFigure(built[0].spec, built[0].figure, 0)
        assert _file_name(fake, [plain], "png") == f"{built[0].spec.name}.png"
    finally:
        plain.label_override = None


def test_altitude_figure_of_a_flown_run(tmp_path: Path, sim, plain) -> None:
    fig = _by_name(sim)["altitude"]
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    assert {"true z", "commanded ref_z", "0 m (home)"} <= set(lines)
    assert "estimate est_z" not in lines  # not in this log: not drawn
    np.testing.assert_allclose(lines["commanded ref_z"].get_ydata(), 10.0)
    assert "altitude" not in _by_name(plain)  # a run without rotors has no altitude figure
    # a log with est_z / ref_z / z in /metrics (trajectory.csv's columns): all three drawn
    run = write_synthetic_run(tmp_path, steps=20, extra=_sim_topics,
                              extra_metrics=lambda k: {"z": 9.0 + 0.01 * k,
                                                       "est_z": 9.5 + 0.01 * k, "ref_z": 10.0})
    lines = {ln.get_label(): ln for ln in _by_name(read_run(run.path))["altitude"].axes[0].lines}
    np.testing.assert_allclose(lines["estimate est_z"].get_ydata()[:20], 9.5 + 0.01 * np.arange(20))
    np.testing.assert_allclose(lines["true z"].get_ydata()[:20], 9.0 + 0.01 * np.arange(20))


def _brute_depth(p: np.ndarray, problem) -> float:
    """Independent: the deepest crossing, by dense sampling of each boundary."""
    def to_boundary(poly: np.ndarray) -> float:
        edges = zip(poly, np.roll(poly, -1, axis=0), strict=True)
        pts = np.vstack([a + np.linspace(0, 1, 4001)[:, None] * (b - a) for a, b in edges])
        return float(np.min(np.hypot(*(pts - p).T)))

    from matplotlib.path import Path as MplPath

    depth = np.nan
    area = problem.area
    if not MplPath(area).contains_point(p):
        depth = to_boundary(area)
    for cx, cy, r in problem.no_fly_circles:
        if np.hypot(p[0] - cx, p[1] - cy) < r:
            depth = np.nanmax([depth, r - np.hypot(p[0] - cx, p[1] - cy)])
    for poly in problem.no_fly_polygons:
        if MplPath(poly).contains_point(p):
            depth = np.nanmax([depth, to_boundary(poly)])
    return depth


def test_violations_counted_measured_and_marked(plain) -> None:
    depth = violation_depths(plain)
    bad = np.isfinite(depth)
    assert bad.sum() > 0  # the synthetic sweep cuts the no-fly circle
    brute = np.array([_brute_depth(p, plain.problem) for p in plain.trajectory.positions])
    np.testing.assert_array_equal(np.isfinite(brute), bad)
    np.testing.assert_allclose(depth[bad], brute[bad], atol=1e-3)
    s = summarise(plain)
    assert s.violations == bad.sum() and s.violation_worst_m == pytest.approx(depth[bad].max())
    fig = _by_name(plain)["trajectory"]
    (marks,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("violation")]
    np.testing.assert_array_equal(marks.get_xydata(), plain.trajectory.positions[bad])
    assert f"{bad.sum()}, worst {depth[bad].max():.2f} m" in marks.get_label()


def test_the_summary_table_shows_the_worst_violation(plain, tmp_path: Path) -> None:
    result = build_report([plain.path], tmp_path / "rep")
    s = result.runs[0]
    page = result.html.read_text()
    assert f"{s.violations} (worst {s.violation_worst_m:.2f} m)" in page
