"""Run folders never mix runs: the cases of issue 12, through the command line.

Each case is what a user did and saw go wrong before run folders were written into a
temporary folder beside OUTDIR and moved into place when the run closes:

(a) ``plan ex1 -o D``, then ``plan ex3 -o D`` killed with SIGKILL mid-run: D must still hold
    exactly example 1's run (and export example 1's path), the killed run's temporary
    folder is left beside D, and the next run into D is not blocked by it;
(b) a second ``plan`` run started into D while a first one is writing it is refused
    (exit 2, naming the first's process), the first completes, and D holds one
    consistent run;
(c) a run replacing a run folder replaces it whole: the old ``report/`` and an exported
    ``mission.plan`` go with it;
(d) ``-o`` onto a non-empty folder that is not a run folder is refused (exit 2, one line
    naming ``--force``); with ``--force`` the run replaces it;
(e) ``export-waypoints RUN -o RUN/trajectory -f csv`` is refused and leaves the run's own
    trajectory.csv as it was.

Runs that need a process of their own (a kill, two at once) are started as
``python -m uavmission``; the others go through typer's CliRunner.  The missions' planner
is kept where the run must last (a, b); elsewhere ``--planner lawnmower --duration 2``
keeps them short.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.api.mission import open_mission
from uavmission.cli import app
from uavmission.recording.reader import read_run
from uavmission.util.run_folder import RUN_FILES, leftover_runs

REPO = Path(__file__).resolve().parents[1]
EX1 = REPO / "missions" / "coverage-example-1.yaml"  # 12 m box
EX3 = REPO / "missions" / "coverage-example-3.yaml"  # 20 m box, same origin
EXIT_BAD_INPUT = 2
MCAP_MAGIC = b"\x89MCAP0\r\n"
TIMEOUT_S = 300.0
SHORT = ("--duration", "2", "--planner", "lawnmower", "-q")
EARTH_RADIUS_M = 6_371_008.8  # mean radius: plenty to tell a 12 m fence from a 20 m one


# ----------------------------------------------------------------------------- helpers
def _cli(*args: object):
    return CliRunner().invoke(app, [str(a) for a in args])


def _spawn(*args: object) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "uavmission", *(str(a) for a in args)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _plan_ex1(out: Path, *extra: str) -> None:
    res = _cli("plan", EX1, "-o", out, *SHORT, *extra)
    assert res.exit_code == 0, res.output


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name → bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _temp_folders(outdir: Path, pid: int | None = None) -> list[Path]:
    pattern = f".{outdir.name}.run-{'' if pid is None else f'{pid}-'}*"
    return sorted(outdir.parent.glob(pattern))


def _wait_for(condition, what: str, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before {what}: "
                        f"{proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def _error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


def _csv_rows(path: Path) -> int:
    return len(list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))) - 1


def _assert_one_consistent_run(folder: Path, mission: Path) -> dict:
    """``folder`` holds exactly the run files of one run of ``mission``."""
    assert sorted(os.listdir(folder)) == sorted(RUN_FILES)
    assert (folder / "mission.yaml").read_bytes() == mission.read_bytes()
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["mission"] == open_mission(mission).mission.name
    assert Path(summary["mission_file"]).name == mission.name
    assert summary["status"] == "completed"
    log = read_run(folder / "run.mcap")
    assert log.mission_bytes == mission.read_bytes()
    assert _csv_rows(folder / "trajectory.csv") == summary["steps"] + 1
    assert log.message_counts()["/metrics"] == summary["steps"] + 1
    # nothing after the footer: an MCAP file ends with its magic
    assert (folder / "run.mcap").read_bytes()[-len(MCAP_MAGIC):] == MCAP_MAGIC
    return summary


def _fence_extent_m(plan: dict) -> tuple[float, float]:
    """East and north extent (m) of the .plan's inclusion geofence."""
    (poly,) = [p["polygon"] for p in plan["geoFence"]["polygons"] if p["inclusion"]]
    lats = [v[0] for v in poly]
    lons = [v[1] for v in poly]
    lat0 = math.radians(sum(lats) / len(lats))
    north = math.radians(max(lats) - min(lats)) * EARTH_RADIUS_M
    east = math.radians(max(lons) - min(lons)) * EARTH_RADIUS_M * math.cos(lat0)
    return east, north


# ----------------------------------------------------------------------------- (a)
def test_a_killed_rerun_leaves_the_previous_run_whole(tmp_path: Path) -> None:
    D = tmp_path / "D"
    _plan_ex1(D)
    before = _snapshot(D)
    res = _cli("export-waypoints", D, "-f", "qgc-plan", "-o", tmp_path / "before")
    assert res.exit_code == 0, res.output
    plan_before = json.loads((tmp_path / "before.plan").read_text(encoding="utf-8"))

    proc = _spawn("plan", EX3, "-o", D, "-q")  # 30 s of mission: killed long before the end
    try:
        _wait_for(lambda: any((t / "run.mcap.partial").exists()
                              for t in _temp_folders(D, proc.pid)),
                  "its temporary folder held a log", proc)
        time.sleep(1.0)  # into the loop
        assert proc.poll() is None, "example 3 finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == -signal.SIGKILL

    assert _snapshot(D) == before  # example 1's run, byte for byte, and nothing else
    _assert_one_consistent_run(D, EX1)
    res = _cli("export-waypoints", D, "-f", "qgc-plan", "-o", tmp_path / "after")
    assert res.exit_code == 0, res.output
    plan_after = json.loads((tmp_path / "after.plan").read_text(encoding="utf-8"))
    assert plan_after == plan_before
    east, north = _fence_extent_m(plan_after)  # example 1's 12 m box, not example 3's 20 m
    assert east == pytest.approx(12.0, abs=0.1) and north == pytest.approx(12.0, abs=0.1)

    (left,) = _temp_folders(D, proc.pid)
    assert left.is_dir()
    assert (left / "mission.yaml").read_bytes() == EX3.read_bytes()  # the killed run's
    assert leftover_runs(D) == [left]
    # the dead process's lock does not stand in the way of the next run
    _plan_ex1(D, "--duration", "3")
    assert json.loads((D / "summary.json").read_text(encoding="utf-8"))["steps"] == 30


# ----------------------------------------------------------------------------- (b)
def test_b_two_runs_into_one_folder(tmp_path: Path) -> None:
    D = tmp_path / "D"
    first = _spawn("plan", EX3, "-o", D, "--duration", "3", "-q")
    try:
        _wait_for(lambda: bool(_temp_folders(D, first.pid)), "it took the folder", first)
        # Frozen while it holds D, the first run is still running however slowly the
        # second one starts: the overlap does not depend on the machine's speed.
        first.send_signal(signal.SIGSTOP)
        second = _spawn("plan", EX1, "-o", D, "--duration", "3", "-q")
        _, second_err = second.communicate(timeout=TIMEOUT_S)
        assert first.poll() is None
    except BaseException:
        first.kill()
        raise
    finally:
        first.send_signal(signal.SIGCONT)
    _, first_err = first.communicate(timeout=TIMEOUT_S)

    assert second.returncode == EXIT_BAD_INPUT, second_err
    lines = _error_lines(second_err)
    assert len(lines) == 1, second_err
    assert f"process {first.pid}" in lines[0] and str(D) in lines[0], lines[0]
    assert _temp_folders(D, second.pid) == []  # refused before it wrote anything
    assert first.returncode == 0, first_err
    assert "Traceback" not in first_err + second_err

    _assert_one_consistent_run(D, EX3)
    assert os.listdir(tmp_path) == ["D"]  # no temporary folder, no lock left beside D


# ----------------------------------------------------------------------------- (c)
def test_c_replacing_a_run_folder_removes_what_was_derived_from_it(tmp_path: Path) -> None:
    D = tmp_path / "D"
    _plan_ex1(D)
    res = _cli("report", D, "-o", D / "report")
    assert res.exit_code == 0, res.output
    res = _cli("export-waypoints", D)  # default: D/mission.plan
    assert res.exit_code == 0, res.output
    assert (D / "report" / "report.html").is_file() and (D / "mission.plan").is_file()

    _plan_ex1(D, "--duration", "3")
    assert not (D / "report").exists() and not (D / "mission.plan").exists()
    summary = _assert_one_consistent_run(D, EX1)
    assert summary["steps"] == 30  # the new run's


# ----------------------------------------------------------------------------- (d)
@pytest.mark.parametrize("command", [("plan", *SHORT),
                                     ("simulate", "--plant", "double-integrator",
                                      "--duration", "2", "-q")],
                         ids=["plan", "simulate"])
def test_d_a_folder_that_is_not_a_run_folder_is_refused(tmp_path: Path,
                                                        command: tuple[str, ...]) -> None:
    X = tmp_path / "X"
    X.mkdir()
    (X / "notes.txt").write_text("my notes\n", encoding="utf-8")
    (X / "data").mkdir()
    (X / "data" / "a.csv").write_text("1,2\n", encoding="utf-8")
    before = _snapshot(X)
    name, *options = command
    res = _cli(name, EX1, "-o", X, *options)
    assert res.exit_code == EXIT_BAD_INPUT, res.output
    lines = _error_lines(res.stderr)
    assert len(lines) == 1 and "--force" in lines[0] and str(X) in lines[0], res.stderr
    assert _snapshot(X) == before
    assert os.listdir(tmp_path) == ["X"]


def test_d_force_replaces_a_folder_that_is_not_a_run_folder(tmp_path: Path) -> None:
    X = tmp_path / "X"
    X.mkdir()
    (X / "notes.txt").write_text("my notes\n", encoding="utf-8")
    _plan_ex1(X, "--force")
    _assert_one_consistent_run(X, EX1)  # the run, and only the run
    assert os.listdir(tmp_path) == ["X"]


# ----------------------------------------------------------------------------- (e)
def test_e_an_export_does_not_overwrite_the_runs_own_files(tmp_path: Path) -> None:
    D = tmp_path / "D"
    _plan_ex1(D)
    before = _snapshot(D)
    res = _cli("export-waypoints", D, "-o", D / "trajectory", "-f", "csv", "-f", "qgc-plan")
    assert res.exit_code == EXIT_BAD_INPUT, res.output
    lines = _error_lines(res.stderr)
    assert len(lines) == 1 and "trajectory.csv" in lines[0], res.stderr
    assert _snapshot(D) == before  # trajectory.csv as it was, and no trajectory.plan
