"""`uavmission export-waypoints` through typer's CliRunner: output, exit codes, refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uavmission.cli import app

MISSION = """\
name: cli export
vehicle: {max_speed: 5.0, max_accel: 4.0, altitude: 12.0}
sensor: {footprint_radius: 2.0}
start: {position: [80.0, 40.0]}
area: {box: {min: [0.0, 0.0], max: [100.0, 80.0]}}
map:
  components:
    - {weight: 1.0, mean: [50.0, 40.0], covariance: [[100.0, 0.0], [0.0, 100.0]]}
"""
ORIGIN = "origin: {lat: 38.6523, lon: -8.2185, alt: 240.0}\n"


def make_run(folder: Path, mission_text: str) -> Path:
    """A run folder with an ellipse flown at <= 3 m/s for 30 s (0.1 s samples)."""
    t = np.arange(301) * 0.1
    c, s = np.cos(0.1 * t), np.sin(0.1 * t)
    data = np.column_stack([t, 50 + 30 * c, 40 + 20 * s, -3 * s, 2 * c,
                            -0.3 * c, -0.2 * s, np.zeros_like(t)])
    folder.mkdir(parents=True)
    np.savetxt(folder / "trajectory.csv", data, delimiter=",", comments="", fmt="%.17g",
               header="t,x,y,vx,vy,ax,ay,coverage")
    (folder / "mission.yaml").write_text(mission_text)
    return folder


def run(*args: str | Path):
    result = CliRunner().invoke(app, ["export-waypoints", *map(str, args)])
    assert "Traceback" not in result.output + result.stderr
    return result


def test_writes_every_requested_format_and_reports(tmp_path: Path) -> None:
    folder = make_run(tmp_path / "x", MISSION + ORIGIN)
    result = run(folder, "-f", "qgc-plan", "-f", "qgc-wpl", "-f", "geojson",
                 "-o", folder / "mission")
    assert result.exit_code == 0, result.stderr
    head = re.match(r"(\d+) waypoints \(every 0.5 s\), (\d+) mission items; largest deviation "
                    r"from the planned path ([\d.]+) m", result.stdout)
    assert head, result.stdout
    speeds = re.search(r"in (\d+) speed change\(s\)", result.stdout)
    assert speeds, result.stdout
    # takeoff + the waypoints after it + the end action, plus one DO_CHANGE_SPEED per change
    assert int(head[1]) == 61 and int(head[2]) == 61 + 1 + int(speeds[1])
    assert int(speeds[1]) >= 1
    # Chord sag over 0.5 s on a 30 m semi-axis ellipse (0.05 rad): a (1 - cos 0.025).
    assert 0 < float(head[3]) <= 30 * (1 - np.cos(0.025)) + 5e-4
    wrote = [ln.removeprefix("wrote ") for ln in result.stdout.splitlines()
             if ln.startswith("wrote ")]
    assert wrote == [str(folder / f"mission{s}") for s in (".plan", ".waypoints", ".geojson")]
    assert json.loads((folder / "mission.plan").read_text())["fileType"] == "Plan"
    assert (folder / "mission.waypoints").read_text().startswith("QGC WPL 110\n")


def test_default_is_a_plan_next_to_the_run(tmp_path: Path) -> None:
    folder = make_run(tmp_path / "x", MISSION + ORIGIN)
    result = run(folder, "--tolerance", "0.5", "--end", "land", "--firmware", "ardupilot")
    assert result.exit_code == 0, result.stderr
    assert "Ramer–Douglas–Peucker" in result.stdout
    doc = json.loads((folder / "mission.plan").read_text())
    assert doc["mission"]["firmwareType"] == 3
    assert doc["mission"]["items"][-1]["command"] == 21


def test_a_no_fly_zone_across_the_path_is_refused(tmp_path: Path) -> None:
    zone = "no_fly:\n  - {name: mast, center: [50.0, 60.0], radius: 4.0}\n"
    folder = make_run(tmp_path / "x", MISSION + zone + ORIGIN)
    result = run(folder, "-f", "qgc-plan", "-f", "csv")
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert lines and all(ln.startswith(f"error: {folder / 'mission.yaml'}: no_fly[0]: ")
                         for ln in lines)
    assert re.search(r"waypoint \d+ at \([\d.]+, [\d.]+\) m .* is inside no-fly zone 'mast'",
                     lines[0])
    assert sorted(p.name for p in folder.iterdir()) == ["mission.yaml", "trajectory.csv"]


def test_missing_origin(tmp_path: Path) -> None:
    folder = make_run(tmp_path / "x", MISSION)
    result = run(folder)
    assert result.exit_code == 2
    assert f"error: {folder / 'mission.yaml'}: origin: the mission has no origin" in result.stderr
    assert "origin: {lat:" in result.stderr


@pytest.mark.parametrize("args", [["--every", "1", "--tolerance", "1"], ["--every", "-1"],
                                  ["-f", "kml"], ["--end", "loiter"]])
def test_bad_options_exit_2(tmp_path: Path, args: list[str]) -> None:
    folder = make_run(tmp_path / "x", MISSION + ORIGIN)
    result = run(folder, *args)
    assert result.exit_code == 2
    assert not (folder / "mission.plan").exists()
