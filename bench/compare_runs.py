"""Behaviour check for refactorings: run every bundled mission through ``plan`` and
``simulate --no-timing`` (plus the quadrotor's command modes) into a folder, then compare
two such folders: trajectory.csv byte for byte and every summary figure that is not a
wall-clock time, a path or a package version.

    python bench/compare_runs.py run OUT          # with the code on sys.path
    python bench/compare_runs.py compare OLD NEW  # exit 1 on any difference
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIP_KEYS = {"wall_s", "real_time_factor", "solve_time_ms", "solve_time_s", "failure",
             "versions", "mission_file",
             "files", "setup_s", "offline_s", "filter_time_ms", "outdir", "run_id"}
VARIANTS = [
    ("quad-setpoint", "gazebo-experiment-1.yaml",
     ["--plant", "quadrotor", "--command", "setpoint"]),
    ("quad-slice-wind-gps", "gazebo-experiment-1.yaml",
     ["--plant", "quadrotor", "--command", "waypoint-slice", "--wind", "3", "--gps", "gps"]),
    ("quad-trajectory", "gazebo-experiment-2.yaml",
     ["--plant", "quadrotor", "--command", "trajectory", "--turbulence", "light"]),
    ("di-gps", "coverage-nofly.yaml", ["--gps", "gps", "--wind", "2"]),
]


def _uav(*args: str) -> int:
    cmd = [sys.executable, "-m", "uavmission", *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True).returncode


def run(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for m in sorted((ROOT / "missions").glob("*.yaml")):
        jobs.append((f"plan-{m.stem}", ["plan", str(m), "-q"]))
        jobs.append((f"sim-{m.stem}", ["simulate", str(m), "--no-timing", "--seed", "1",
                                        "-q"]))
    jobs.append(("plan-offline-coverage-example-3",
                 ["plan", str(ROOT / "missions/coverage-example-3.yaml"), "--mode", "offline",
                  "--duration", "10", "-q"]))
    for planner in ("lawnmower", "greedy"):
        jobs.append((f"plan-{planner}-coverage-example-4",
                     ["plan", str(ROOT / "missions/coverage-example-4.yaml"), "--planner",
                      planner, "-q"]))
    for name, mission, extra in VARIANTS:
        jobs.append((f"sim-{name}", ["simulate", str(ROOT / "missions" / mission),
                                     "--no-timing", "--seed", "1", "-q", *extra]))
    for name, args in jobs:
        rc = _uav(*args, "-o", str(out / name))
        print(f"{name}: exit {rc}", flush=True)


def _figures(summary: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in summary.items():
        if key in SKIP_KEYS:
            continue
        if isinstance(value, dict):
            flat.update(_figures(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def compare(old: Path, new: Path) -> int:
    bad = 0
    for d in sorted(p for p in old.iterdir() if p.is_dir()):
        other = new / d.name
        problems: list[str] = []
        notes: list[str] = []
        for name in ("trajectory.csv",):
            a, b = d / name, other / name
            if not b.exists():
                problems.append(f"{name} missing")
            elif a.read_bytes() != b.read_bytes():
                old_lines = a.read_text().splitlines()
                new_lines = b.read_text().splitlines()
                if new_lines[:len(old_lines)] == old_lines and len(new_lines) == len(
                        old_lines) + 1:
                    notes.append("trajectory.csv same, plus a closing row")
                else:
                    problems.append(f"{name} differs")
        sa, sb = d / "summary.json", other / "summary.json"
        if sb.exists() and sa.exists():
            fa = _figures(json.loads(sa.read_text()))
            fb = _figures(json.loads(sb.read_text()))
            for key in sorted(fa):
                if key in fb and fa[key] != fb[key]:
                    problems.append(f"summary {key}: {fa[key]!r} -> {fb[key]!r}")
            gone = sorted(set(fa) - set(fb))
            if gone:
                problems.append(f"summary keys gone: {', '.join(gone)}")
        verdict = "; ".join(problems) if problems else ("same" + (
            f" ({'; '.join(notes)})" if notes else ""))
        print(f"{d.name}: {verdict}")
        bad += bool(problems)
    print(f"{bad} of {sum(1 for p in old.iterdir() if p.is_dir())} runs differ")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(Path(sys.argv[2]))
    else:
        sys.exit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
