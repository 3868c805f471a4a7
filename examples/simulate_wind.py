"""Fly a mission on the quadrotor behind the PX4-like cascade, in wind and with GPS error.

    python examples/simulate_wind.py [OUTDIR] [--duration S] [--wind M_PER_S] [--seed N]

The MPC plans on the GPS estimate and re-plans every five samples (the thesis' waypoint
slices, 2.6.6); the quadrotor (2.21)-(2.25) flies them in a constant wind. The run folder
goes to OUTDIR (default: a new temporary folder); the figures printed are the ones the run
wrote to its ``summary.json``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from uavmission.api.simulate import SimulateOptions, run_simulate
from uavmission.config.loader import load_mission
from uavmission.errors import InputError

MISSION = Path(__file__).resolve().parents[1] / "missions" / "gazebo-experiment-1.yaml"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", type=Path, help="run folder to write")
    parser.add_argument("--duration", type=float, default=5.0,
                        help="flight time in seconds (default 5; the file says 30)")
    parser.add_argument("--wind", type=float, default=3.0, help="wind speed in m/s (default 3)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the GPS error (default 1)")
    parser.add_argument("--mission", type=Path, default=MISSION, help="mission file")
    args = parser.parse_args(argv)
    outdir = args.outdir or Path(tempfile.mkdtemp(prefix="uavmission-wind-"))

    options = SimulateOptions(plant="quadrotor", command="waypoint-slice",
                              wind_speed=args.wind, gps="gps", seed=args.seed,
                              duration=args.duration)
    try:
        loaded = load_mission(args.mission)
        run = run_simulate(loaded, outdir, options)
    except InputError as exc:  # e.g. a max_accel the airframe cannot give (2.27)
        print(exc, file=sys.stderr)
        return 2
    s = run.summary
    print(f"{loaded.mission.name}: quadrotor, wind {args.wind:g} m/s, GPS error, "
          f"seed {args.seed}, T = {args.duration:g} s")
    print(f"coverage H(T)          {s['coverage_at']['T']:.4f}")
    print(f"coverage mean          {s['coverage_mean']:.4f}")
    print(f"tracking error rms     {s['tracking_error_m']['rms']:.3f} m")
    print(f"tracking error max     {s['tracking_error_m']['max']:.3f} m")
    print(f"max tilt               {s['max_tilt_deg']:.1f} deg")
    print(f"solver failures        {s['solver_failures']}")
    print(f"steps                  {s['steps']}")
    print(f"run folder             {run.outdir}")
    return 130 if run.interrupted else 0


if __name__ == "__main__":
    raise SystemExit(main())
