"""Search for a moving target and track it (thesis chapter 3) on a mission with a target.

    python examples/search_and_track.py [OUTDIR] [--duration S] [--seed N]

The true target moves by the mission's motion model (3.39)-(3.41), seeded; a
Gaussian-mixture filter keeps the belief (detection (3.17)-(3.18), "not seen" (3.33),
prediction (3.21), reduction) and the tracking MPC (3.43) plans on it. The run folder goes
to OUTDIR (default: a new temporary folder); the figures printed are the ones the run
wrote to its ``summary.json``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from uavmission.api.track import run_track
from uavmission.config.loader import load_mission
from uavmission.errors import InputError

MISSION = Path(__file__).resolve().parents[1] / "missions" / "track-example-2.yaml"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", type=Path, help="run folder to write")
    parser.add_argument("--duration", type=float, default=8.0,
                        help="flight time in seconds (default 8; the file says 30)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the target's motion")
    parser.add_argument("--mission", type=Path, default=MISSION, help="mission with a target")
    args = parser.parse_args(argv)
    outdir = args.outdir or Path(tempfile.mkdtemp(prefix="uavmission-track-"))

    try:
        loaded = load_mission(args.mission)
        run = run_track(loaded, outdir, seed=args.seed, duration=args.duration)
    except InputError as exc:  # e.g. a mission without a target section
        print(exc, file=sys.stderr)
        return 2
    s = run.summary
    found = s["first_detection_s"]
    print(f"{loaded.mission.name}: seed {args.seed}, T = {args.duration:g} s")
    print(f"first detection        {'none' if found is None else f'{found:g} s'}")
    in_view = s["in_view_fraction"]
    print(f"in view after it       {'-' if in_view is None else f'{in_view:.3f}'}")
    print(f"truth in 95 % region   {s['truth_in_region_fraction']:.3f}")
    print(f"components max         {s['components']['max']}")
    print(f"steps                  {s['steps']}")
    print(f"run folder             {run.outdir}")
    return 130 if run.interrupted else 0


if __name__ == "__main__":
    raise SystemExit(main())
