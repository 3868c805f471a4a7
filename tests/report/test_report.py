"""The report: every figure and report.html for one run and for two, from the MCAP only."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from recording.synthetic import MISSION_TEXT, write_synthetic_run

from uavmission.api.report import build_report, disambiguate_labels
from uavmission.errors import InputError
from uavmission.recording import RunRecorder, read_run
from uavmission.report import FigureSpec, build_figures, register_figure, unregister_figure
from uavmission.report.figures import path_distance
from uavmission.report.summary import summarise

PER_RUN = ("trajectory", "footprints", "position_accel")
OVERLAY = ("coverage", "solve_time")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("runs")
    return (
        write_synthetic_run(base / "mpc", planner="mpc"),
        write_synthetic_run(base / "lawn", planner="lawnmower", seed=2),
    )


def _inlined_pngs(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)]


def _self_contained(page: str) -> None:
    # nothing fetched from elsewhere: every src is a data URI, no stylesheets or scripts
    assert all(src.startswith("data:") for src in re.findall(r'src="([^"]+)"', page))
    assert "<link" not in page and "<script" not in page


@pytest.fixture(scope="module")
def one_report(runs, tmp_path_factory: pytest.TempPathFactory):
    return build_report([runs[0].path.parent], tmp_path_factory.mktemp("one") / "rep")


@pytest.fixture(scope="module")
def two_report(runs, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("two") / "rep"
    return build_report([r.path.parent for r in runs], out, fmt="svg")


def test_one_run_writes_every_figure_and_the_html(one_report) -> None:
    result = one_report
    names = sorted(p.name for p in result.figures)
    assert names == sorted(f"{n}.png" for n in PER_RUN + OVERLAY)
    page = result.html.read_text()
    _self_contained(page)
    inlined = _inlined_pngs(page)
    assert len(inlined) == 5
    for fig_path in result.figures:
        data = fig_path.read_bytes()
        assert data.startswith(PNG_MAGIC) and data in inlined  # the page shows the files
        img = imread(fig_path)
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert np.std(img[..., :3]) > 0.05  # not a blank canvas
    # summary row: mission, planner and settings are shown
    assert "synthetic" in page and "mpc" in page and "horizon = 10" in page
    # reproducible from the page: the mission file as run and the solver failures
    assert html.escape(MISSION_TEXT) in page
    assert "solver failed at step 5; shifted plan used" in page
    assert not list(result.outdir.glob("*.tmp"))  # atomic writes left no temp files


def test_two_runs_overlay_coverage_and_solve_times(runs, two_report) -> None:
    result = two_report
    names = {p.name for p in result.figures}
    assert {f"{n}.svg" for n in OVERLAY} <= names
    assert len(result.figures) == 2 * len(PER_RUN) + len(OVERLAY)
    page = result.html.read_text()
    assert page.count("<svg") == len(result.figures) and "<?xml" not in page
    _self_contained(page)

    logs = [read_run(r.path) for r in runs]
    built = {(b.spec.name, b.run_index): b for b in build_figures(logs)}
    ax = built[("coverage", None)].figure.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "mpc" in legend and "lawnmower" in legend  # the shared mission is in the title
    curves = {ln.get_label(): ln for ln in ax.get_lines()}
    for run, log in zip(runs, logs, strict=True):
        np.testing.assert_array_equal(curves[log.planner].get_ydata(), run.coverage)
    ax = built[("solve_time", None)].figure.axes[0]
    means = [t.get_text() for t in ax.get_legend().get_texts() if t.get_text().startswith("mean")]
    assert means == [f"mean {np.mean(r.solve_ms):.3g} ms" for r in runs]


def test_trajectory_figure_draws_the_logged_path(runs) -> None:
    log = read_run(runs[0].path)
    (traj_fig,) = [b for b in build_figures([log]) if b.spec.name == "trajectory"]
    lines = {ln.get_label(): ln for ln in traj_fig.figure.axes[0].get_lines()}
    np.testing.assert_array_equal(lines["path"].get_xydata(), runs[0].states[:, :2])
    np.testing.assert_array_equal(lines["start"].get_xydata()[0], runs[0].states[0, :2])
    np.testing.assert_array_equal(lines["end"].get_xydata()[0], runs[0].states[-1, :2])
    ax = traj_fig.figure.axes[0]
    patch_labels = [p.get_label() for p in ax.patches]
    assert "area" in patch_labels and "no-fly" in patch_labels
    assert len(ax.patches) == 3  # area, one no-fly circle, one no-fly polygon


def test_path_distance_matches_brute_force(runs) -> None:
    log = read_run(runs[0].path)
    rng = np.random.default_rng(5)
    X, Y = rng.uniform(0, 10, (2, 7, 9))
    got = path_distance(log, X, Y)
    pos = runs[0].states[:, :2]
    brute = np.min(np.hypot(X[..., None] - pos[:, 0], Y[..., None] - pos[:, 1]), axis=-1)
    np.testing.assert_allclose(got, brute, rtol=1e-12)


def test_summary_figures_match_independent_computation(runs) -> None:
    run = runs[0]
    s = summarise(read_run(run.path))
    T = run.problem.duration
    for name, frac in (("T/4", 0.25), ("T/2", 0.5), ("T", 1.0)):
        k = np.flatnonzero(run.t <= frac * T + 1e-9).max()
        assert s.coverage_at[name] == run.coverage[k]
    assert s.solve_ms_median == pytest.approx(np.median(run.solve_ms))
    assert s.solve_ms_p95 == pytest.approx(np.percentile(run.solve_ms, 95))
    assert s.solve_ms_max == pytest.approx(run.solve_ms.max())
    assert s.solver_failures == sum(1 for k in range(len(run.t)) if k % 17 == 5)
    assert s.limit_fallbacks is None  # the synthetic log does not record the guard
    assert s.status == "completed" and s.steps == len(run.t) and s.wall_s > 0
    assert s.planned_steps == round(T / run.problem.sample_time)


def test_short_run_has_no_coverage_at_t(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path, steps=20)  # 2 s of a 6 s mission
    s = summarise(read_run(run.path))
    assert s.coverage_at["T/4"] == run.coverage[15]
    assert np.isnan(s.coverage_at["T/2"]) and np.isnan(s.coverage_at["T"])


def test_pdf_format_links_pdfs_and_inlines_png(runs, tmp_path: Path) -> None:
    result = build_report([runs[0].path], tmp_path, fmt="pdf")
    assert all(p.read_bytes().startswith(b"%PDF") for p in result.figures)
    page = result.html.read_text()
    assert len(_inlined_pngs(page)) == len(result.figures)
    assert all(f'href="{p.name}"' in page for p in result.figures)


def test_same_labels_are_told_apart(runs, tmp_path: Path) -> None:
    other = write_synthetic_run(tmp_path / "again", planner="mpc", seed=3, steps=15)
    logs = [read_run(runs[0].path.parent), read_run(other.path), read_run(runs[1].path)]
    disambiguate_labels(logs)
    labels = [log.label for log in logs]
    assert labels == ["synthetic / mpc (mpc)", "synthetic / mpc (again)", "synthetic / lawnmower"]


def test_plugin_figure_runs_only_when_its_topic_is_logged(runs, tmp_path: Path) -> None:
    calls: list[int] = []

    def wind_figure(logs):
        from matplotlib.figure import Figure

        calls.append(len(logs))
        fig = Figure()
        ax = fig.subplots()
        ax.plot(
            [t for t, _ in logs[0].topic("/wind")], [p["speed"] for _, p in logs[0].topic("/wind")]
        )
        return fig

    register_figure(FigureSpec("wind", "Wind", wind_figure, needs=("/metrics", "/wind")))
    try:
        assert "wind" not in [b.spec.name for b in build_figures([read_run(runs[0].path)])]
        path = tmp_path / "run.mcap"
        with RunRecorder(
            path, mission_text="m", mission_name="w", metadata={"planner": "mpc"},
            problem=runs[0].problem, origin=None,
        ) as rec:  # fmt: skip
            for k in range(5):
                rec.log_step(0.1 * k, runs[0].problem.start, np.zeros(2), None, {})
                rec.log_message("/wind", 0.1 * k, "uavmission.Wind", {"speed": 3.0 + k})
        built = [b for b in build_figures([read_run(path)]) if b.spec.name == "wind"]
        assert len(built) == 1 and calls == [1]
        np.testing.assert_array_equal(
            built[0].figure.axes[0].lines[0].get_ydata(), 3.0 + np.arange(5)
        )
    finally:
        unregister_figure("wind")


def test_bad_input(runs, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--format"):
        build_report([runs[0].path], tmp_path, fmt="jpeg")
    with pytest.raises(InputError, match="at least one"):
        build_report([], tmp_path)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(runs[0].path.read_bytes()[:1000])
    with pytest.raises(InputError, match="truncated"):
        build_report([runs[0].path, bad], tmp_path / "rep")
    assert not (tmp_path / "rep" / "report.html").exists()


def test_run_stopped_before_its_first_step(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "run", steps=0)
    result = build_report([run.path], tmp_path / "rep")
    assert result.figures == [] and result.html.is_file()
    s = result.runs[0]
    assert s.steps == 0 and np.isnan(s.coverage_at["T"]) and np.isnan(s.solve_ms_median)


def test_the_summary_table_counts_the_flown_violations_the_run_counted(tmp_path: Path) -> None:
    """The report rebuilds the flight envelope from the log and checks every logged (true)
    position; the closed loop counted the same positions while flying."""
    import json

    from uavmission.api.mission import open_mission
    from uavmission.api.simulate import SimulateOptions, run_simulate
    from uavmission.recording.reader import read_run
    from uavmission.report.summary import summarise

    mission = Path(__file__).resolve().parents[2] / "missions" / "coverage-nofly.yaml"
    from uavmission.config.simulation import GpsSettings, Simulation
    from uavmission.planners import make_planner

    loaded = open_mission(mission)
    for seed in range(1, 7):  # the first seed whose GPS error takes the flown path out
        run = tmp_path / f"run-{seed}"
        # a 5 m GPS bias and no navigation margin: the planner keeps the estimate inside,
        # the truth leaves
        sim = Simulation(plant="double-integrator",
                         gps=GpsSettings(profile="gps", bias_sigma=5.0, margin_sigmas=0.0),
                         seed=seed)
        run_simulate(loaded, run, SimulateOptions(simulation=sim, duration=12.0, timing=False),
                     planner=make_planner(loaded.mission.planner, "greedy"))
        counted = json.loads((run / "summary.json").read_text())["area_violations"]
        if counted:
            break
    assert counted > 0
    s = summarise(read_run(run / "run.mcap"))
    assert s.violations == counted
    assert 0 < s.violation_worst_m < 20  # the 5 m bias: metres out, not the whole map
