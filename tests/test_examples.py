"""The scripts in examples/ run, and what they print is what their runs wrote.

Each script is run as a user would run it (a subprocess, with a temporary output folder
and a short duration); it must exit 0, write a run folder per run, and every figure it
prints must be the one in that run's summary.json (to the printed precision).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
DURATION = "3"  # seconds of mission: each script then runs in a few seconds


def run_example(name: str, outdir: Path, *args: str) -> str:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), str(outdir), "--duration", DURATION, *args],
        capture_output=True, text=True, timeout=300, env=env, cwd=outdir.parent,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    return result.stdout


def labelled(stdout: str) -> dict[str, str]:
    """``label   value`` lines (two or more spaces between) as a mapping."""
    rows = {}
    for line in stdout.splitlines()[1:]:
        match = re.match(r"^(\S.*?)\s{2,}(\S.*)$", line)
        assert match, f"unexpected line {line!r}"
        rows[match[1]] = match[2]
    return rows


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text("utf-8"))


def test_every_example_has_a_test() -> None:
    tested = {"compare_planners.py", "simulate_wind.py", "search_and_track.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_compare_planners_prints_each_planners_summary(tmp_path: Path) -> None:
    out = tmp_path / "planners"
    stdout = run_example("compare_planners.py", out)
    rows = [line.split() for line in stdout.splitlines()[2:]]
    assert [row[0] for row in rows] == ["mpc", "greedy", "lawnmower"]
    for kind, mean, final, steps, folder in rows:
        assert Path(folder) == out / kind
        s = summary(out / kind)
        assert s["planner"] == kind and s["status"] == "completed"
        assert float(mean) == pytest.approx(s["coverage_mean"], abs=5e-5)
        assert float(final) == pytest.approx(s["coverage_at"]["T"], abs=5e-5)
        assert int(steps) == s["steps"] == round(float(DURATION) / 0.1)
    # the three planners are really different runs
    assert len({tuple(r[1:3]) for r in rows}) == 3


def test_simulate_wind_prints_its_summary(tmp_path: Path) -> None:
    out = tmp_path / "wind"
    rows = labelled(run_example("simulate_wind.py", out, "--wind", "3"))
    s = summary(out)
    assert s["plant"] == "quadrotor" and s["simulation"]["wind"]["speed"] == 3.0
    assert s["simulation"]["gps"]["profile"] == "gps"
    assert float(rows["coverage H(T)"]) == pytest.approx(s["coverage_at"]["T"], abs=5e-5)
    assert float(rows["coverage mean"]) == pytest.approx(s["coverage_mean"], abs=5e-5)
    for key in ("rms", "max"):
        shown = float(rows[f"tracking error {key}"].removesuffix(" m"))
        assert shown == pytest.approx(s["tracking_error_m"][key], abs=5e-4)
    assert float(rows["max tilt"].removesuffix(" deg")) == pytest.approx(s["max_tilt_deg"],
                                                                         abs=0.05)
    assert int(rows["solver failures"]) == s["solver_failures"]
    assert int(rows["steps"]) == s["steps"] == 30
    assert Path(rows["run folder"]) == out


def test_search_and_track_prints_its_summary(tmp_path: Path) -> None:
    out = tmp_path / "track"
    rows = labelled(run_example("search_and_track.py", out, "--seed", "1"))
    s = summary(out)
    assert s["seed"] == 1 and s["planner"] == "track_mpc"
    found = s["first_detection_s"]
    assert rows["first detection"] == ("none" if found is None else f"{found:g} s")
    in_view = s["in_view_fraction"]
    assert rows["in view after it"] == ("-" if in_view is None else f"{in_view:.3f}")
    assert float(rows["truth in 95 % region"]) == pytest.approx(
        s["truth_in_region_fraction"], abs=5e-4)
    assert int(rows["components max"]) == s["components"]["max"]
    assert int(rows["steps"]) == s["steps"] == 30
    assert Path(rows["run folder"]) == out
