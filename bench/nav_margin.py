"""The navigation-error margin: how often the true path leaves the mission's shapes, and
what the margin costs in coverage, against k (the margin is k·σ_h of the GPS profile).

Flies each mission on the quadrotor with ``--gps gps --wind 3 --turbulence moderate``
(the default command) over seeds 1–10 for every k, and prints per mission and k: the
share of true-path samples outside the area or inside a no-fly zone, the worst
distance, and H(T) and the mean coverage next to those of k = 0 (no margin).

    python bench/nav_margin.py                      # k = 0, 2, 2.5, 3 on both missions
    python bench/nav_margin.py --k 0 2.5 --seeds 3  # quicker
    python bench/nav_margin.py --gps rtk --k 0 3     # the RTK profile
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavmission.api.mission import open_mission  # noqa: E402
from uavmission.api.simulate import SimulateOptions, run_simulate, simulation_settings  # noqa: E402

MISSIONS = ("gazebo-experiment-1", "coverage-nofly")


def fly(name: str, k: float, seed: int, work: Path, gps: str = "gps") -> dict:
    loaded = open_mission(str(ROOT / "missions" / f"{name}.yaml"))
    base = simulation_settings(loaded, SimulateOptions())
    sim = base.model_copy(update={"gps": base.gps.model_copy(update={"margin_sigmas": k})})
    opts = SimulateOptions(plant="quadrotor", gps=gps, wind_speed=3.0,
                           turbulence="moderate", seed=seed, simulation=sim, timing=False,
                           record=False)
    run = run_simulate(loaded, work / f"{name}-{k}-{seed}", opts)
    return run.summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=float, nargs="+", default=[0.0, 2.0, 2.5, 3.0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 1..N")
    ap.add_argument("--missions", nargs="+", default=list(MISSIONS))
    ap.add_argument("--gps", default="gps", choices=("gps", "rtk"), help="navigation profile")
    args = ap.parse_args()
    print(f"{'mission':22} {'k':>4} {'margin m':>8} {'out %':>7} {'worst m':>7} "
          f"{'H(T)':>6} {'mean':>6} {'H(T)/k0':>7} {'mean/k0':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.missions:
            ref: tuple[float, float] | None = None
            for k in args.k:
                out = total = 0
                worst = 0.0
                finals, means, margin = [], [], 0.0
                for seed in range(1, args.seeds + 1):
                    s = fly(name, k, seed, Path(tmp), args.gps)
                    v = s["violations"]
                    out += v["area"]["samples"] + v["no_fly"]["samples"]
                    worst = max(worst, v["area"]["worst_m"], v["no_fly"]["worst_m"])
                    total += s["steps"] + 1
                    finals.append(s["coverage_final"])
                    means.append(s["coverage_mean"])
                    margin = s["navigation_margin_m"]
                    print(f"  {name} k={k:g} seed {seed}: {out} out so far", file=sys.stderr)
                fin, mean = statistics.fmean(finals), statistics.fmean(means)
                if ref is None:
                    ref = (fin, mean)
                print(f"{name:22} {k:4g} {margin:8.2f} {100 * out / total:7.2f} {worst:7.2f} "
                      f"{fin:6.3f} {mean:6.3f} {fin / ref[0]:7.3f} {mean / ref[1]:7.3f}",
                      flush=True)


if __name__ == "__main__":
    main()
