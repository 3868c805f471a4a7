"""Command-line options are held to the documented limits before any work starts (issue 13's
option cases): exit 2, one line naming the option, no traceback, within seconds."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
EX1 = str(MISSIONS / "coverage-example-1.yaml")
GAZEBO = str(MISSIONS / "gazebo-experiment-1.yaml")

CASES = [
    (["simulate", GAZEBO, "--seed", "-1"], "--seed"),
    (["simulate", GAZEBO, "--seed", str(2**64)], "--seed"),
    (["plan", EX1, "--duration", "1e300"], "--duration"),
    (["plan", EX1, "--duration", "1e12"], "--duration"),
    (["simulate", GAZEBO, "--duration", "1e12"], "--duration"),
    (["plan", EX1, "--horizon", "1000", "--duration", "100"], "--horizon"),
    (["simulate", GAZEBO, "--wind", "1e6"], "--wind"),
    (["plan", EX1, "--start", "1e15,1"], "--start"),
]


@pytest.mark.parametrize(("args", "option"), CASES, ids=[" ".join(c[0][:1] + c[0][2:])
                                                          for c in CASES])
def test_a_bad_option_is_refused_before_work_starts(tmp_path: Path, args: list[str],
                                                    option: str) -> None:
    out = tmp_path / "out"
    t0 = time.process_time()
    res = CliRunner().invoke(app, [*args, "-o", str(out)])
    cpu = time.process_time() - t0
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("error: ") for ln in lines), res.stderr
    assert any(option in ln for ln in lines), res.stderr
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert not out.exists()  # refused before the run folder was touched
    assert cpu < 5.0


def test_export_sampling_below_the_sample_time_is_refused(tmp_path: Path) -> None:
    run = tmp_path / "run"
    done = CliRunner().invoke(app, ["plan", EX1, "--planner", "lawnmower", "--duration", "2",
                                    "-q", "-o", str(run)])
    assert done.exit_code == 0, done.output
    res = CliRunner().invoke(app, ["export-waypoints", str(run), "-f", "csv", "--every",
                                   "1e-9", "-o", str(tmp_path / "m")])
    assert res.exit_code == 2, res.output
    assert "--every" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "m.csv").exists()
