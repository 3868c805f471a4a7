"""`uavmission report` through typer's CliRunner: output, one-line errors, exit codes."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from recording.synthetic import write_synthetic_run  # noqa: E402

LINE = re.compile(r"^error: (?P<file>[^:]+): (?P<rest>.+)$")


def invoke(*args: str):
    result = CliRunner().invoke(app, ["report", *args])
    assert "Traceback" not in result.output + result.stderr
    return result


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_run(tmp_path_factory.mktemp("run"), steps=25).path.parent


def test_report_writes_html_and_says_so(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    result = invoke(str(run_dir), "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert (out / "report.html").is_file() and (out / "coverage.png").is_file()
    assert f"wrote {out / 'report.html'}" in result.stdout
    # 25 steps of the synthetic 6 s mission at 0.1 s; its solves fail at steps 5 and 22
    assert "synthetic / mpc: completed, 25 of 60 steps, H(T) = —, 2 solver failures\n" in (
        result.stdout)


@pytest.mark.parametrize("kind", ["truncated", "foreign", "missing"])
def test_bad_logs_exit_2_with_one_line(run_dir: Path, tmp_path: Path, kind: str) -> None:
    bad = tmp_path / "bad.mcap"
    if kind == "truncated":
        bad.write_bytes((run_dir / "run.mcap").read_bytes()[:-100])
    elif kind == "foreign":
        bad.write_bytes(b"PK\x03\x04 this is a zip, not a log")
    result = invoke(str(bad), "-o", str(tmp_path / "out"))
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    m = LINE.match(lines[0])
    assert m and m.group("file") == str(bad)
    assert not (tmp_path / "out" / "report.html").exists()


def test_bad_format_exit_2(run_dir: Path, tmp_path: Path) -> None:
    result = invoke(str(run_dir), "-o", str(tmp_path), "--format", "bmp")
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [
        "error: command line: --format: 'bmp' is not one of 'png', 'svg', 'pdf' "
        "(see 'uavmission report --help')"
    ]


MISSION = """\
name: cli report test
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area:
  box: {min: [0.0, 0.0], max: [12.0, 12.0]}
no_fly:
  - {name: mast, center: [8.0, 4.0], radius: 1.0}
map:
  components:
    - {weight: 2.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
planner: {kind: lawnmower, duration: 4.0, horizon: 10}
"""


def test_plan_then_report_from_the_log_alone(tmp_path: Path) -> None:
    """The README flow: `plan` writes a run folder, `report` rebuilds it from run.mcap."""
    import csv

    import numpy as np

    from uavmission.recording import read_run

    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION, encoding="utf-8")
    run = tmp_path / "run"
    planned = CliRunner().invoke(app, ["plan", str(mission), "-o", str(run), "-q"])
    assert planned.exit_code == 0, planned.stderr
    (run / "trajectory.csv").rename(tmp_path / "trajectory.csv")  # the report must not need it
    result = invoke(str(run), "-o", str(run / "report"))
    assert result.exit_code == 0, result.stderr
    assert (run / "report" / "report.html").is_file()
    with open(tmp_path / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    traj = read_run(run).trajectory
    logged = np.column_stack([traj.t, traj.states, traj.controls, traj.coverage])
    np.testing.assert_array_equal(logged, data)  # the CSV's repr floats, bit for bit


def test_report_counts_steps_and_failures_as_the_summary_does(tmp_path: Path) -> None:
    """One vocabulary: the report's steps, solver failures and limit fallbacks are
    summary.json's ``steps`` of ``planned_steps``, ``solver_failures``, ``limit_fallbacks``
    (the log's final-state row is not a step)."""
    import json

    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION, encoding="utf-8")
    run = tmp_path / "run"
    planned = CliRunner().invoke(app, ["plan", str(mission), "-o", str(run), "-q"])
    assert planned.exit_code == 0, planned.stderr
    s = json.loads((run / "summary.json").read_text())
    result = invoke(str(run), "-o", str(tmp_path / "report"))
    assert result.exit_code == 0, result.stderr
    assert (f"{s['steps']} of {s['planned_steps']} steps, H(T) = {s['coverage_final']:.4f}, "
            f"{s['solver_failures']} solver failures, {s['limit_fallbacks']} limit fallbacks"
            in result.stdout)
    assert s["steps"] == s["planned_steps"] == 40
    page = (tmp_path / "report" / "report.html").read_text()
    assert "<th>solver failures</th><th>limit fallbacks</th>" in page
    assert f"<td>{s['steps']} of {s['planned_steps']}</td>" in page
