"""`uavmission simulate` through typer's CliRunner: the table, --json, bad choices."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

MISSION = """\
name: cli simulate test
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area:
  box: {min: [0.0, 0.0], max: [10.0, 10.0]}
map:
  components:
    - {weight: 1.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
planner: {kind: lawnmower, duration: 2.0, horizon: 10}
simulation: {plant: double-integrator}
"""


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(MISSION, encoding="utf-8")
    return path


def _run(*args: str):
    result = CliRunner().invoke(app, ["simulate", *args])
    assert "Traceback" not in result.output + result.stderr
    return result


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_json_prints_the_summary_and_nothing_else(mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = _run(str(mission), "-o", str(out), "--json", "--no-timing")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == _summary(out)
    assert "simulating" not in result.stderr  # no progress bar


def test_table_labels_follow_the_summary(mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = _run(str(mission), "-o", str(out), "--wind", "2@90", "--seed", "3")
    assert result.exit_code == 0, result.output
    s = _summary(out)
    rows = dict(re.split(r"\s{2,}", ln.strip(), maxsplit=1) for ln in result.stdout.splitlines())
    assert rows["planner"] == s["planner"] == "lawnmower"
    assert rows["plant / command"] == f"{s['plant']} / {s['command']}"
    assert rows["steps"] == f"{s['steps']} of {s['planned_steps']}" == "20 of 20"
    assert rows["solver failures"] == str(s["solver_failures"])
    assert rows["limit fallbacks"] == str(s["limit_fallbacks"])
    assert rows["coverage mean over T"] == f"{s['coverage_mean']:.4f}"
    # a double integrator has no attitude and no motors: no rows for them
    assert "max tilt" not in rows and "motor saturation" not in rows
    assert rows["summary"] == str(out / "summary.json")


@pytest.mark.parametrize(
    ("option", "value", "key"),
    [("--plant", "double-integrator", "plant"), ("--command", "waypoint-slice", "command")],
)
def test_a_choice_reaches_the_run(mission: Path, tmp_path: Path, option: str, value: str,
                                  key: str) -> None:
    out = tmp_path / "run"
    result = _run(str(mission), "-o", str(out), "-q", option, value)
    assert result.exit_code == 0, result.output
    assert _summary(out)[key] == value


def test_bad_wind_is_one_line_naming_the_option(mission: Path, tmp_path: Path) -> None:
    result = _run(str(mission), "-o", str(tmp_path / "run"), "--wind", "fast")
    assert result.exit_code == 2
    [line] = result.stderr.splitlines()
    assert line.startswith("error: command line: --wind: must be SPEED[@DIR]")


def test_a_track_run_prints_the_tracking_figures_not_the_coverage_ones(tmp_path: Path) -> None:
    mission = Path(__file__).resolve().parents[2] / "missions" / "track-example-2.yaml"
    out = tmp_path / "run"
    result = _run(str(mission), "-o", str(out), "--seed", "1", "--duration", "2",
                  "--no-timing")
    assert result.exit_code == 0, result.output
    s = _summary(out)
    rows = dict(re.split(r"\s{2,}", ln.strip(), maxsplit=1) for ln in result.stdout.splitlines())
    for label in ("first detection", "target in view after detection",
                  "truth inside the 95 % region", "belief components median / max",
                  "filter time median / p95", "solve time median / p95 / max"):
        assert label in rows, label
    first = s["first_detection_s"]
    assert rows["first detection"] == ("never" if first is None else f"{first:.1f} s")
    # the prior's coverage and the double integrator's exact following mean nothing here
    assert not any(k.startswith(("coverage", "planned coverage")) for k in rows)
    assert "horizontal tracking error rms / max" not in rows and "max tilt" not in rows


def test_the_double_integrator_prints_no_tracking_error(mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = _run(str(mission), "-o", str(out))
    assert result.exit_code == 0, result.output
    assert _summary(out)["tracking_error_m"]["max"] == 0.0
    assert "tracking error" not in result.stdout and "coverage H(T = 2 s)" in result.stdout
