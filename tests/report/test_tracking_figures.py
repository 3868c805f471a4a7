"""The search-and-track figures, from the tracking topics of a synthetic run."""

from __future__ import annotations

import numpy as np
import pytest
from recording.synthetic import write_synthetic_run

from uavmission.recording import read_run
from uavmission.report import build_figures
from uavmission.report.tracking import first_detection, uav_distance

STEPS = 40


def _target(k: int) -> np.ndarray:
    return np.array([6.0 - 0.05 * k, 4.0 + 0.02 * k])


def _track_topics(rec, k: int, t: float, s: np.ndarray, u: np.ndarray) -> None:
    p = _target(k)
    rec.log_message("/target/truth", t, "uavmission.TargetState",
                    {"x": p[0], "y": p[1], "vx": -0.5, "vy": 0.2})  # fmt: skip
    if np.hypot(*(s[:2] - p)) < 1.0:
        rec.log_message("/target/measurement", t, "uavmission.Measurement",
                        {"x": p[0] + 0.01, "y": p[1]})  # fmt: skip
    if k % 8 == 0:
        xs = 0.5 * np.arange(20) + 0.25
        X, Y = np.meshgrid(xs, xs[:18])
        dens = np.exp(-0.5 * ((X - p[0]) ** 2 + (Y - p[1]) ** 2))
        rec.log_grid("/target/belief", t, {"density": dens}, (0.0, 0.0), 0.5)


@pytest.fixture(scope="module")
def track(tmp_path_factory: pytest.TempPathFactory):
    run = write_synthetic_run(
        tmp_path_factory.mktemp("track"), steps=STEPS, extra=_track_topics,
        extra_metrics=lambda k: {"components": 1 + k % 5, "filter_time_ms": 0.5},
    )  # fmt: skip
    return run, read_run(run.path)


def test_distance_and_first_detection_match_brute_force(track) -> None:
    run, log = track
    t, d = uav_distance(log)
    target = np.array([_target(k) for k in range(STEPS)])
    expected = np.hypot(*(run.states[:, :2] - target).T)
    np.testing.assert_array_equal(t, run.t)
    np.testing.assert_allclose(d, expected, rtol=1e-12)
    seen = np.flatnonzero(expected < 1.0)
    assert first_detection(log) == (pytest.approx(run.t[seen[0]]) if seen.size else None)


def test_tracking_figures_are_built(track) -> None:
    _, log = track
    built = {b.spec.name: b.figure for b in build_figures([log])}
    assert {"belief_snapshots", "target_distance", "components_time"} <= set(built)
    snaps = [a for a in built["belief_snapshots"].axes if a.get_images()]  # not colour bars
    det = first_detection(log)
    times = [0.8 * i for i in range(5)]
    after = [t for t in times if det is not None and t >= det - 1e-9]
    phases = ["searching" if det is None or t < det - 1e-9
              else "first detection" if t == after[0] else "after detection" for t in times]
    assert [a.get_title() for a in snaps] == [f"t = {t:.1f} s — {ph}"
                                              for t, ph in zip(times, phases, strict=True)]
    img = snaps[2].get_images()[0].get_array()
    assert img.shape == (18, 20)
    iy, ix = np.unravel_index(np.argmax(img), img.shape)  # density peaks at the target
    np.testing.assert_allclose([0.5 * ix + 0.25, 0.5 * iy + 0.25], _target(16), atol=0.26)
    comp_ax = built["components_time"].axes[1]
    np.testing.assert_array_equal(comp_ax.get_lines()[0].get_ydata(), 1 + np.arange(STEPS) % 5)


def test_coverage_runs_have_no_tracking_figures(tmp_path) -> None:
    log = read_run(write_synthetic_run(tmp_path, steps=5).path)
    names = {b.spec.name for b in build_figures([log])}
    assert not names & {"belief_snapshots", "target_distance", "components_time"}


def test_story_snapshots_cover_search_detection_and_tracking() -> None:
    from uavmission.report.tracking import story_indices

    times = 0.5 * np.arange(60)  # 0 .. 29.5 s
    picks = story_indices(times, detection=5.5, k=6)
    t = times[picks]
    assert len(picks) == 6 and t[0] == 0.0 and t[-1] == 29.5
    assert np.sum(t < 5.5) == 2  # the search
    assert 5.5 in t  # the first snapshot at the detection
    assert np.sum(t > 5.5) == 3  # the tracking
    # no detection (or more panels than snapshots): spread evenly
    assert story_indices(times, None, 6) == [0, 12, 24, 35, 47, 59]
    assert story_indices(times[:4], 1.0, 6) == [0, 1, 2, 3]
