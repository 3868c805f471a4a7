"""Plan a mission, export its ``.plan``, fly the file with ``simulate --from-plan`` and
print how much of the planned coverage the flown mission reaches (calm air, no GPS error).

Usage::

    python bench/fly_export.py [MISSION ...] [--every S] [--tolerance M]
                               [--acceptance F] [--speed-tolerance V]

Without missions: coverage-example-3, -4, gazebo-experiment-2, -3. Each mission is
planned once (cached under ``$TMPDIR/uavmission-fly-export``); every export setting given
is flown.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from uavmission.api.export import ExportOptions, export_waypoints
from uavmission.api.fly_plan import run_simulate_plan
from uavmission.api.mission import open_mission
from uavmission.api.plan import run_plan
from uavmission.api.simulate import SimulateOptions
from uavmission.runner.mission_mode import Px4MissionParams

MISSIONS = ("coverage-example-3", "coverage-example-4", "gazebo-experiment-2",
            "gazebo-experiment-3")
ROOT = Path(__file__).resolve().parents[1]


def fly(name: str, work: Path, every: float | None, tolerance: float | None,
        acceptance: float | None, speed_tolerance: float | None, plant: str,
        params: Px4MissionParams) -> dict:
    """Plan (once), export and fly one mission; the row of the table."""
    path = ROOT / "missions" / f"{name}.yaml"
    loaded = open_mission(str(path))
    run = work / f"plan-{name}"
    if not (run / "trajectory.csv").is_file():
        run_plan(loaded, run, record=False)
    tag = f"e{every}-t{tolerance}-a{acceptance}-s{speed_tolerance}"
    base = work / f"{name}-{tag}"
    result = export_waypoints(run, ExportOptions(
        formats=["qgc-plan"], base=base, every=every, tolerance=tolerance,
        acceptance=acceptance, speed_tolerance=speed_tolerance))
    t0 = time.perf_counter()
    flown = run_simulate_plan(loaded, work / f"fly-{name}-{tag}", result.files[0],
                              SimulateOptions(plant=plant, gps="none", wind_speed=0.0,
                                              turbulence="none", timing=False,
                                              record=False, force=True),
                              params=params)
    s = flown.summary
    fp = s["from_plan"]
    return {"mission": name, "setting": tag, "waypoints": fp["waypoints"],
            "reached": fp["reached"], "H_T": fp["ratio"]["coverage_final"],
            "mean": fp["ratio"]["coverage_mean"], "wall": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("missions", nargs="*", default=list(MISSIONS))
    ap.add_argument("--every", type=float, action="append")
    ap.add_argument("--tolerance", type=float, action="append")
    ap.add_argument("--acceptance", type=float, action="append")
    ap.add_argument("--speed-tolerance", type=float, default=None)
    ap.add_argument("--plant", default="quadrotor")
    ap.add_argument("--acc-hor", type=float, default=3.0, help="MPC_ACC_HOR (PX4: 3)")
    ap.add_argument("--jerk-auto", type=float, default=4.0, help="MPC_JERK_AUTO (PX4: 4)")
    args = ap.parse_args()
    selections = [(e, None) for e in (args.every or [])]
    selections += [(None, t) for t in (args.tolerance or [])]
    selections = selections or [(None, None)]
    work = Path(tempfile.gettempdir()) / "uavmission-fly-export"
    work.mkdir(exist_ok=True)
    print(f"{'mission':22} {'setting':32} {'wps':>5} {'reached':>7} {'H(T) ratio':>10} "
          f"{'mean ratio':>10} {'wall s':>7}")
    for name in args.missions:
        for every, tolerance in selections:
            for acceptance in (args.acceptance or [None]):
                r = fly(name, work, every, tolerance, acceptance, args.speed_tolerance,
                        args.plant, Px4MissionParams(acc_hor=args.acc_hor,
                                                     jerk_auto=args.jerk_auto))
                print(f"{r['mission']:22} {r['setting']:32} {r['waypoints']:5d} "
                      f"{r['reached']:7d} {r['H_T']:10.3f} {r['mean']:10.3f} "
                      f"{r['wall']:7.1f}", flush=True)


if __name__ == "__main__":
    main()
