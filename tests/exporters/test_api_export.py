"""The export use case: RUN as a folder, a run.mcap or a mission file; output naming;
bad input reported as InputError naming file and field; nothing written on refusal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exporters.fixtures import (
    ALL_FORMATS,
    ellipse_trajectory,
    export_run,
    mission,
    mission_yaml,
    write_run,
)
from uavmission.api.export import (
    ExportOptions,
    build_export,
    export_waypoints,
    read_trajectory_csv,
)
from uavmission.api.problem import coverage_problem
from uavmission.errors import InputError
from uavmission.recording import RunRecorder


def test_run_folder_defaults(tmp_path: Path) -> None:
    result = export_run(tmp_path)
    run = tmp_path / "run"
    assert result.files == [run / f"mission{s}" for s in (".csv", ".plan", ".waypoints",
                                                          ".geojson")]
    assert all(p.is_file() for p in result.files)
    assert result.count == 121 and result.selection == "every 0.5 s"
    assert result.source == "run folder" and result.mission_name == "export test"
    assert not list(run.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_max_deviation_is_reported_for_both_selections(tmp_path: Path) -> None:
    every = export_run(tmp_path / "a", every=2.0)
    rdp = export_run(tmp_path / "b", tolerance=0.25)
    assert 0 < rdp.max_deviation <= 0.25
    assert rdp.selection == "Ramer–Douglas–Peucker within 0.25 m"
    # Chord sag of the ellipse over 2 s (0.2 rad): at most a * (1 - cos 0.1) with a = 30 m.
    assert 0 < every.max_deviation <= 30 * (1 - np.cos(0.1)) + 1e-9


@pytest.mark.parametrize("base", ["out/flight", "out/flight.plan", "out/flight.geojson"])
def test_base_name(tmp_path: Path, base: str) -> None:
    result = export_run(tmp_path, formats=["qgc-plan", "geojson"], base=tmp_path / base)
    assert result.files == [tmp_path / "out/flight.plan", tmp_path / "out/flight.geojson"]


def test_simulate_runs_with_extra_columns_are_read(tmp_path: Path) -> None:
    run = write_run(tmp_path / "sim", mission_yaml(), ellipse_trajectory(), extra_columns=3)
    traj = read_trajectory_csv(run / "trajectory.csv")
    assert np.array_equal(traj.states, ellipse_trajectory().states)
    result = export_waypoints(run, ExportOptions(formats=["csv"]))
    assert result.files == [run / "mission.csv"]


def test_no_origin_names_the_field_and_shows_an_example(tmp_path: Path) -> None:
    with pytest.raises(InputError) as exc:
        export_run(tmp_path, mission_text=mission_yaml(origin=False))
    (problem,) = exc.value.problems
    assert problem.path == "origin" and problem.file.endswith("mission.yaml")
    assert "origin: {lat: " in problem.message
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["mission.yaml",
                                                                   "trajectory.csv"]


def test_every_and_tolerance_are_exclusive(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="either --every"):
        export_run(tmp_path, every=1.0, tolerance=1.0)
    with pytest.raises(InputError, match="--tolerance must be a positive"):
        export_run(tmp_path, tolerance=0.0)


@pytest.mark.parametrize(("content", "line", "text"), [
    ("t,x,y\n0,0,0\n", 1, "missing column(s) vx, vy, ax, ay"),
    ("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,0,0,0,0,0\n0,80,40,0,0,0,0,0\n", 3, "must increase"),
    ("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,0,0,0,0,0\n1,abc,40,0,0,0,0,0\n", 3, "numbers"),
    ("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,0,0,0,0,0\n1,80,40,nan,0,0,0,0\n", 3, "finite"),
    ("t,x,y,vx,vy,ax,ay\n0,80,40,0,0,0,0\n1,80,40,0,0,0,-inf\n", 3, "finite"),
    ("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,0,0,0,0,0\n", None, "at least 2"),
    ("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,0,0,0,0,0\n1,80\n", 3, "numbers"),
])
def test_bad_trajectory_csv(tmp_path: Path, content: str, line: int, text: str) -> None:
    path = tmp_path / "trajectory.csv"
    path.write_text(content)
    with pytest.raises(InputError) as exc:
        read_trajectory_csv(path)
    (problem,) = exc.value.problems
    assert problem.file == str(path) and problem.line == line and text in problem.message


def test_nan_coverage_is_read_as_nan(tmp_path: Path) -> None:
    # What a run whose coverage metric failed writes; the export does not use it.
    path = tmp_path / "trajectory.csv"
    path.write_text("t,x,y,vx,vy,ax,ay,coverage\n0,80,40,1,2,3,4,nan\n0.1,81,40,1,2,3,4,0.5\n")
    traj = read_trajectory_csv(path)
    assert np.isnan(traj.coverage[0]) and traj.coverage[1] == 0.5
    assert traj.states.tolist() == [[80, 40, 1, 2], [81, 40, 1, 2]]
    assert traj.controls.tolist() == [[3, 4], [3, 4]]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_trajectory_with_a_non_finite_velocity_is_not_exported(bad: float) -> None:
    # A trajectory read from run.mcap does not pass the CSV reader: build_export checks it.
    traj = ellipse_trajectory()
    traj.states[5, 2] = bad
    with pytest.raises(InputError, match="non-finite positions, velocities") as exc:
        build_export(mission(), traj, file="run.mcap (mission)")
    assert exc.value.problems[0].file == "run.mcap (mission)"


def test_not_a_run(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a run folder"):
        export_waypoints(tmp_path, ExportOptions())
    with pytest.raises(InputError, match="no such file"):
        export_waypoints(tmp_path / "missing", ExportOptions())


def test_a_run_mcap_is_read_through_the_recorder(tmp_path: Path) -> None:
    text = mission_yaml()
    m = mission()
    traj = ellipse_trajectory(duration=20.0)
    path = tmp_path / "run" / "run.mcap"
    path.parent.mkdir()
    origin = (m.origin.lat, m.origin.lon, m.origin.alt)
    with RunRecorder(path, mission_text=text, mission_name=m.name, metadata={},
                     problem=coverage_problem(m), origin=origin,
                     altitude=m.vehicle.altitude) as rec:
        for k in range(len(traj)):
            rec.log_step(float(traj.t[k]), traj.states[k], traj.controls[k], None,
                         {"coverage": 0.0})
    result = export_waypoints(path, ExportOptions(formats=["qgc-plan"]))
    assert result.source == "run log" and result.files == [tmp_path / "run" / "mission.plan"]
    assert result.count == 41
    items = json.loads(result.files[0].read_text())["mission"]["items"]
    assert len(items) == result.items == 1 + result.speed_items + 40 + 1
    # A folder holding only the log is read through it as well.
    again = export_waypoints(path.parent, ExportOptions(formats=["qgc-plan"]))
    assert again.source == "run log" and again.count == result.count


def test_a_mission_file_is_planned_first(tmp_path: Path, monkeypatch) -> None:
    text = mission_yaml() + "planner: {kind: lawnmower, duration: 4.0, horizon: 5}\n"
    path = tmp_path / "m.yaml"
    path.write_text(text)
    monkeypatch.chdir(tmp_path)
    lines: list[str] = []
    result = export_waypoints(path, ExportOptions(formats=ALL_FORMATS), progress=lines.append)
    assert result.source == "mission file (planned)"
    assert result.files[0] == tmp_path / "m.csv"
    assert any("planning" in line for line in lines)
    assert result.count == 9  # 4 s every 0.5 s, both ends
