"""Speed of the flight simulation (measured, printed; not a test).

1. Plant + PX4-like controller alone: a 30 s flight of the Iris on a 2 m/s circle at the
   default 250 Hz rate loop. Target: real-time factor ≥ 20 (≤ 1.5 s of wall time).
2. With ``--mission FILE``: a whole ``simulate --plant quadrotor`` run against the ``plan``
   run of the same mission, measured in the same process. Target: ratio ≤ 1.5.

Run: /work/venv/bin/python bench/bench_simulate.py [--mission missions/X.yaml]
     [--command setpoint|waypoint-slice|trajectory] [--duration S]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from uavmission.controllers.px4 import LoopRates, Px4Controller, Setpoint
from uavmission.plants.airframe import load_airframe
from uavmission.plants.quadrotor import Quadrotor


def plant_and_controller(duration: float = 30.0, rate_hz: float = 250.0) -> float:
    """Wall seconds for ``duration`` seconds of closed-loop flight."""
    af = load_airframe("iris")
    plant = Quadrotor(af)
    ctl = Px4Controller(af, rates=LoopRates(50.0, 250.0, rate_hz) if rate_hz != 250.0
                        else None)
    radius, speed = 5.0, 2.0
    w = speed / radius
    x = plant.hover_state((radius, 0.0, 10.0)).tolist()
    dt = ctl.dt
    t0 = time.perf_counter()
    for k in range(int(round(duration / dt))):
        t = k * dt
        c, s = math.cos(w * t), math.sin(w * t)
        sp = Setpoint((radius * c, radius * s, 10.0), (-speed * s, speed * c, 0.0),
                      (-speed * w * c, -speed * w * s, 0.0))
        x = plant.step_list(x, ctl.update(x, sp), dt)
    return time.perf_counter() - t0


def whole_run(mission: Path, duration: float | None = None,
              command: str = "setpoint") -> tuple[float, float, dict]:
    """(plan wall s, simulate wall s, simulate summary) of the same mission."""
    from uavmission.api.mission import open_mission
    from uavmission.api.plan import run_plan
    from uavmission.api.simulate import SimulateOptions, run_simulate

    loaded = open_mission(mission)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_plan(loaded, Path(tmp) / "plan", duration=duration)
        t_plan = time.perf_counter() - t0
        t0 = time.perf_counter()
        run = run_simulate(loaded, Path(tmp) / "sim", SimulateOptions(
            plant="quadrotor", command=command, duration=duration))
        t_sim = time.perf_counter() - t0
    return t_plan, t_sim, run.summary


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mission", type=Path)
    parser.add_argument("--rate-hz", type=float, default=250.0)
    parser.add_argument("--duration", type=float, help="fly only this long (s)")
    parser.add_argument("--command", default="setpoint",
                        choices=("setpoint", "waypoint-slice", "trajectory"))
    parser.add_argument("--skip-loop", action="store_true", help="only the whole-run ratio")
    args = parser.parse_args()
    if not args.skip_loop:
        wall = min(plant_and_controller(rate_hz=args.rate_hz) for _ in range(3))
        print(f"plant+controller: 30 s flight at {args.rate_hz:g} Hz in {wall:.3f} s wall, "
              f"real-time factor {30.0 / wall:.1f}x (target >= 20x)")
    if args.mission:
        t_plan, t_sim, s = whole_run(args.mission, args.duration, args.command)
        print(f"plan {t_plan:.2f} s, simulate --plant quadrotor --command {args.command} "
              f"{t_sim:.2f} s, ratio {t_sim / t_plan:.2f} (target <= 1.5)")
        # what the simulated run did (failed solves cost a full IPOPT run each)
        print(f"  solver failures {s['solver_failures']}, planner starts adjusted "
              f"{s['planner_speed_clips']} speed / {s['planner_area_clips']} area, "
              f"tracking error rms {s['tracking_error_m']['rms']:.3f} m, "
              f"coverage H(T) {s['coverage_final']:.4f}")


if __name__ == "__main__":
    main()
