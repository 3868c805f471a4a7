"""Export of a simulate run: the planned reference by default, the flown path on request
(smoothed, re-timed within max_speed), and ``--source flown`` refused on a plan run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exporters.fixtures import ellipse_trajectory, mission_yaml, write_run
from uavmission.api.export import ExportOptions, export_waypoints
from uavmission.errors import InputError

REF = ("ref_x", "ref_y", "ref_vx", "ref_vy")


def simulate_run(folder: Path, flown_offset: float = 0.3, wiggle: float = 0.05) -> Path:
    """A run folder as ``simulate`` writes it: the reference is the ellipse, the flown
    path the ellipse shifted ``flown_offset`` m east with a small 2 Hz wiggle."""
    ref = ellipse_trajectory()
    flown = ref.states.copy()
    flown[:, 0] += flown_offset + wiggle * np.sin(2 * np.pi * 2.0 * ref.t)
    folder.mkdir(parents=True)
    cov = np.linspace(0.0, 0.5, len(ref))
    header = ",".join(["t", "x", "y", "vx", "vy", "ax", "ay", "coverage", *REF, "z"])
    data = np.column_stack([ref.t, flown, ref.controls, cov, ref.states,
                            np.full(len(ref), 15.0)])
    np.savetxt(folder / "trajectory.csv", data, delimiter=",", header=header, comments="",
               fmt="%.17g")
    (folder / "mission.yaml").write_text(mission_yaml(), encoding="utf-8")
    return folder


def _csv_xy(path: Path) -> np.ndarray:
    rows = np.genfromtxt(path, delimiter=",", names=True)
    return np.stack([rows["x"], rows["y"]], axis=1)


def test_planned_reference_is_exported_by_default(tmp_path: Path) -> None:
    run = simulate_run(tmp_path / "run")
    result = export_waypoints(run, ExportOptions(formats=["csv"]))
    assert "planned reference" in result.source
    xy = _csv_xy(result.files[0])
    assert np.allclose(xy, ellipse_trajectory().positions[::5], atol=1e-6)


def test_flown_path_is_smoothed_and_retimed(tmp_path: Path) -> None:
    run = simulate_run(tmp_path / "run")
    result = export_waypoints(run, ExportOptions(formats=["csv"], source="flown"))
    assert "flown" in result.source
    xy = _csv_xy(result.files[0])
    ref = ellipse_trajectory().positions[::5]
    # On the flown (shifted) path, the 5 cm wiggle smoothed away to well under a centimetre
    # or two (the 1 s window against a 0.5 s period), not on the reference.
    assert np.max(np.abs(xy[1:-1, 0] - 0.3 - ref[1:-1, 0])) < 0.03
    assert np.max(np.abs(xy[1:-1, 1] - ref[1:-1, 1])) < 0.03


def test_flown_faster_than_max_speed_is_retimed_not_refused(tmp_path: Path) -> None:
    # The ellipse at up to 3 m/s, the vehicle limited to 2.5 m/s: the planned reference
    # is refused by the speed check, the flown path is re-timed within the limit.
    run = simulate_run(tmp_path / "run")
    (run / "mission.yaml").write_text(mission_yaml(max_speed=2.5), encoding="utf-8")
    with pytest.raises(InputError, match="above vehicle.max_speed"):
        export_waypoints(run, ExportOptions(formats=["csv"]))
    result = export_waypoints(run, ExportOptions(formats=["csv"], source="flown"))
    rows = np.genfromtxt(result.files[0], delimiter=",", names=True)
    legs = np.hypot(np.diff(rows["x"]), np.diff(rows["y"])) / np.diff(rows["t"])
    assert np.max(legs) <= 2.5 * (1 + 1e-6)


def test_flown_is_refused_on_a_plan_run(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run", mission_yaml(), ellipse_trajectory())
    with pytest.raises(InputError, match="--source.*only the planned trajectory"):
        export_waypoints(run, ExportOptions(formats=["csv"], source="flown"))
    # planned is the plan run's own (and only) trajectory
    assert export_waypoints(run, ExportOptions(formats=["csv"])).source == "run folder"


def test_an_unknown_source_is_refused(tmp_path: Path) -> None:
    run = simulate_run(tmp_path / "run")
    with pytest.raises(InputError, match="--source"):
        export_waypoints(run, ExportOptions(formats=["csv"], source="truth"))
