"""Plan one mission with the MPC, the greedy and the lawnmower planner and compare them.

    python examples/compare_planners.py [OUTDIR] [--duration S] [--mission FILE]

Each planner's run folder goes to ``OUTDIR/<planner>`` (default: a new temporary folder).
The figures printed are the ones each run wrote to its ``summary.json``: the mean coverage
over the mission (the area under H(t) divided by T) and the final coverage H(T) (2.20).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from uavmission.api.plan import run_plan
from uavmission.config.loader import load_mission
from uavmission.errors import InputError

MISSION = Path(__file__).resolve().parents[1] / "missions" / "coverage-example-4.yaml"
PLANNERS = ("mpc", "greedy", "lawnmower")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", type=Path, help="folder for the run folders")
    parser.add_argument("--duration", type=float, default=10.0,
                        help="mission duration T in seconds (default 10; the file says 30)")
    parser.add_argument("--mission", type=Path, default=MISSION, help="mission file")
    args = parser.parse_args(argv)
    outdir = args.outdir or Path(tempfile.mkdtemp(prefix="uavmission-planners-"))

    try:
        loaded = load_mission(args.mission)  # every problem of the file, or a valid mission
    except InputError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"{loaded.mission.name}, T = {args.duration:g} s")
    print(f"{'planner':<10} {'mean':>7} {'H(T)':>7} {'steps':>6}  run folder")
    for kind in PLANNERS:
        run = run_plan(loaded, outdir / kind, planner_kind=kind, duration=args.duration)
        summary = run.summary  # what the run wrote to outdir/kind/summary.json
        print(f"{kind:<10} {summary['coverage_mean']:7.4f} {summary['coverage_at']['T']:7.4f} "
              f"{summary['steps']:6d}  {outdir / kind}")
        if run.interrupted:
            return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
