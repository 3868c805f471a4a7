"""`uavmission plan` through typer's CliRunner: options, bad values, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uavmission.cli import app

MISSION = """\
name: cli plan test
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area:
  box: {min: [0.0, 0.0], max: [10.0, 10.0]}
map:
  components:
    - {weight: 1.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
planner: {kind: lawnmower, duration: 3.0, horizon: 10}
"""


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(MISSION, encoding="utf-8")
    return path


def _run(*args: str):
    return CliRunner().invoke(app, ["plan", *args])


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_plan_writes_the_run_folder_and_prints_the_table(mission, tmp_path):
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out))
    assert res.exit_code == 0, res.output
    for name in ("trajectory.csv", "summary.json", "mission.yaml", "run.mcap"):
        assert (out / name).is_file()
    s = _summary(out)
    assert s["planner"] == "lawnmower" and s["mode"] == "receding" and s["steps"] == 30
    # The table shows the coverage figures and the files.
    for label in ("T/4", "T/2", "3T/4"):
        assert f"coverage H({label} = {s['coverage_at_t'][label]:g} s)" in res.stdout
    assert f"{s['coverage_at']['T']:.4f}" in res.stdout
    assert "solve time median / p95 / max" in res.stdout
    assert "limit fallbacks" in res.stdout and str(out / "trajectory.csv") in res.stdout


@pytest.mark.parametrize(
    ("args", "check"),
    [
        (["--planner", "greedy"], lambda s: s["planner"] == "greedy"),
        (["--duration", "1.5"], lambda s: s["steps"] == 15 and s["settings"]["duration"] == 1.5),
        (["--horizon", "5"], lambda s: s["settings"]["horizon"] == 5),
        (["--start", "2,3"], lambda s: s["settings"]["start"][:2] == [2.0, 3.0]),
        (["--mode", "receding"], lambda s: s["mode"] == "receding"),
        (["--mode", "offline", "--duration", "1"],
         lambda s: s["mode"] == "offline" and s["offline"]["kept"] in ("offline", "receding")),
    ],
)
def test_each_option_takes_effect(mission, tmp_path, args, check):
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out), "--quiet", *args)
    assert res.exit_code == 0, res.output
    assert res.stdout == ""  # --quiet: no table
    assert check(_summary(out))


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--duration", "-1"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--horizon", "0"], "--horizon"),
        (["--horizon", "100"], "--horizon"),  # 10 s horizon in a 3 s mission
        (["--mode", "foo"], "--mode"),
        (["--planner", "astar"], "--planner"),
        (["--start", "1"], "--start"),
        (["--start", "a,b"], "--start"),
        (["--start", "50,50"], "--start"),  # outside the area
        (["--horizon", "abc"], "--horizon"),  # typer's own parse error
        (["--duration", "x"], "--duration"),
    ],
)
def test_bad_option_values_exit_2_naming_the_option(mission, tmp_path, args, option):
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out), *args)
    assert res.exit_code == 2, res.output
    assert option in res.output
    assert "Traceback" not in res.output
    assert not (out / "trajectory.csv").exists()


def test_missing_output_option_and_missing_file_exit_2(mission, tmp_path):
    res = _run(str(mission))
    assert res.exit_code == 2 and "--output" in res.output
    res = _run(str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "run"))
    assert res.exit_code == 2 and "nope.yaml" in res.output and "no such file" in res.output


def test_bad_mission_exits_2_with_the_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(MISSION.replace("max_speed: 4.0", "max_speed: -4.0"), encoding="utf-8")
    res = _run(str(path), "-o", str(tmp_path / "run"))
    assert res.exit_code == 2 and "vehicle.max_speed" in res.output


def test_output_that_is_a_file_exits_2(mission, tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    res = _run(str(mission), "-o", str(target))
    assert res.exit_code == 2 and "exists and is not a folder" in res.output


def test_ctrl_c_exits_130_after_saving(mission, tmp_path, monkeypatch):
    from uavmission.planners.lawnmower import LawnmowerPlanner

    original = LawnmowerPlanner.step
    calls = {"n": 0}

    def step(self, state):
        calls["n"] += 1
        if calls["n"] == 8:
            raise KeyboardInterrupt
        return original(self, state)

    monkeypatch.setattr(LawnmowerPlanner, "step", step)
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out))
    assert res.exit_code == 130, res.output
    assert "interrupted" in res.output
    s = _summary(out)
    assert s["interrupted"] is True and s["steps"] == 7
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (8, 8)


def test_planner_failure_exits_1(mission, tmp_path, monkeypatch):
    from uavmission.planners.lawnmower import LawnmowerPlanner

    def step(self, state):
        raise FloatingPointError("solver blew up")

    monkeypatch.setattr(LawnmowerPlanner, "step", step)
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out))
    assert res.exit_code == 1, res.output
    assert "solver blew up" in res.output and "Traceback" not in res.output
    assert _summary(out)["status"] == "failed"


def test_json_prints_the_summary_and_nothing_else(mission, tmp_path):
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out), "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == _summary(out)  # all of stdout: summary.json's content
    assert "planning" not in res.stderr  # no progress bar either


def test_json_stdout_is_clean_in_a_real_process_with_the_mpc(mission, tmp_path):
    """The solver (a C library) writes to file descriptor 1 directly if let: only a real
    process shows whether anything but the JSON reaches stdout."""
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "uavmission", "plan", str(mission), "-o", str(out),
         "--planner", "mpc", "--duration", "0.5", "--horizon", "5", "--json"],
        capture_output=True, text=True, timeout=600, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == _summary(out)


def test_table_labels_follow_the_summary(mission, tmp_path):
    """The same words and counts as summary.json: steps N of M, solver failures, limit
    fallbacks; a mode only beside the MPC (the other planners have no receding mode)."""
    import re

    from uavmission.cli.plan import planner_label

    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    rows = dict(re.split(r"\s{2,}", ln.strip(), maxsplit=1) for ln in res.stdout.splitlines())
    assert rows["planner"] == "lawnmower"
    assert rows["steps"] == f"{s['steps']} of {s['planned_steps']}" == "30 of 30"
    assert rows["solver failures"] == str(s["solver_failures"])
    assert rows["limit fallbacks"] == str(s["limit_fallbacks"])
    assert planner_label("mpc", "receding") == "mpc (receding)"
    assert planner_label("mpc", "offline") == "mpc (offline)"
    assert planner_label("greedy", "offline") == "greedy, then optimised offline"


def test_a_target_mission_says_plan_ignores_the_target(mission, tmp_path):
    repo = Path(__file__).resolve().parents[2]
    out = tmp_path / "run"
    res = _run(str(repo / "missions" / "track-example-1.yaml"), "-o", str(out),
               "--planner", "lawnmower", "--duration", "2", "--json")
    assert res.exit_code == 0, res.output
    assert "target is ignored by plan" in res.stderr and "use simulate" in res.stderr
    assert json.loads(res.stdout)["planner"] == "lawnmower"  # stdout stays pure JSON
    res = _run(str(mission), "-o", str(tmp_path / "plain"), "-q")  # no target, no note
    assert res.exit_code == 0 and "ignored by plan" not in res.stderr


@pytest.mark.parametrize(
    ("option", "registry"),
    [("--mode", "uavmission.api.plan:MODES"),
     ("--planner", "uavmission.planners:PLANNER_KINDS")],
)
def test_help_lists_and_parser_enforces_each_choice(mission, tmp_path, option, registry):
    import importlib

    module, name = registry.split(":")
    allowed = getattr(importlib.import_module(module), name)
    res = CliRunner().invoke(app, ["plan", "--help"], env={"COLUMNS": "300"})
    assert res.exit_code == 0
    [line] = [ln for ln in res.stdout.splitlines() if f" {option} " in ln]
    assert f"<{'|'.join(allowed)}>" in line
    out = tmp_path / "run"
    res = _run(str(mission), "-o", str(out), option, "nope")
    assert res.exit_code == 2 and res.stdout == ""
    assert res.stderr.splitlines() == [
        f"error: command line: {option}: 'nope' is not one of "
        f"{', '.join(repr(v) for v in allowed)} (see 'uavmission plan --help')"
    ]
    assert not out.exists()
