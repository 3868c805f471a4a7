# ruff: noqa: E402  (BLAS threads are set before numpy is imported)
"""Benchmark of fleets (issue #18; a script, not a test): prints a markdown table.

    /work/main/.venv/bin/python bench/bench_fleet.py             # example 3 and 4 (~5 min)
    /work/main/.venv/bin/python bench/bench_fleet.py --quick     # example 4 only
    /work/main/.venv/bin/python bench/bench_fleet.py --simulate  # the flown table (~6-12 min)

Every run is the fleet loop of ``uavmission plan`` (``runner.fleet.FleetLoop``: the
vehicles' planners on the nominal double integrator, the fleet's coverage H_k on the
mission's grid). The single vehicle is the same loop with a fleet of one (it equals the
single-vehicle ``plan`` run, tests/fleet). Per map and fleet size (starts [1, 1],
[19, 1], [10, 19]; separation 2 m; r = 1, 1.5, 1.25 m for a, b, c as in
missions/fleet-example-4-3.yaml, r = 1 for the fleet of 2) every figure is measured in
this run:

* t(H1) / T — the first time the fleet's H reaches the single vehicle's H(T), as a
  fraction of T (targets ≤ 0.6 for 2, ≤ 0.45 for 3);
* mean H — the area under H(t) / T of the distributed MPC (Gauss–Seidel and Jacobi), of
  the strip-lawnmower fleet (equal-mass strips, a lawnmower each) and of the greedy fleet
  on shared coverage; targets: MPC ≥ 1.5 × strips, MPC ≥ greedy + 0.02;
* separation violations — flown samples (per pair) closer than the separation, and
  predicted plans (per pair and sample) closer than it (target 0 for the MPC; the
  baselines do not keep a separation);
* solve — the per-vehicle median solve time over the single vehicle's median, same run
  (target ≤ 1.5);
* loss — mean H with 10 % of the plan messages lost over mean H without (target ≥ 0.95).

``--simulate``: the bundled fleet missions (fleet-example-4-2, -3) flown by
``uavmission simulate`` on the quadrotor in 3 m/s wind with the ``gps`` profile, seeds
1–3: flown H(T) against the planned H(T) (``plan`` of the same mission), the closest
true approach against the separation, separation violations and true samples outside the
area, in a no-fly zone or off the altitude band, solver failures and hold steps.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavmission.api.fleet import fleet_planner
from uavmission.config.loader import load_mission_text
from uavmission.planners.problem import coverage_problem
from uavmission.runner.fleet import FleetLoop

MISSIONS = ROOT / "missions"
# Starts as fractions of the area's box ([1, 1], [19, 1], [10, 19] on the 20 m maps) and
# footprint radii as multiples of the mission's (1, 1.5, 1.25 for a, b, c).
STARTS = {1: [(0.05, 0.05)], 2: [(0.05, 0.05), (0.95, 0.05)],
          3: [(0.05, 0.05), (0.95, 0.05), (0.5, 0.95)]}
RADII = {1: [None], 2: [None, None], 3: [None, 1.5, 1.25]}


def fleet_text(base: str, n: int, coordination: str = "gauss-seidel", loss: float = 0.0
               ) -> str:
    """The mission ``base`` with a fleet of ``n`` appended (starts at fixed fractions of
    its area's box, footprint radii scaled from the mission's)."""
    mission = load_mission_text(base).mission
    x0, y0, x1, y1 = mission.area.bounds()
    r = float(mission.sensor.footprint_radius)
    lines = []
    for name, (fx, fy), scale in zip("abc", STARTS[n], RADII[n], strict=False):
        px, py = x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)
        extra = "" if scale is None else f", footprint_radius: {scale * r:g}"
        lines.append(f"    - {{name: {name}, start: {{position: [{px:g}, {py:g}]}}{extra}}}")
    return (base + f"fleet:\n  separation: 2.0\n  coordination: {coordination}\n"
            f"  comms: {{period: 0.1, loss: {loss}, seed: 1}}\n  vehicles:\n"
            + "\n".join(lines) + "\n")


def run(text: str, kind: str = "mpc") -> dict:
    """One fleet loop; its figures."""
    mission = load_mission_text(text).mission
    problem = coverage_problem(mission)
    settings = mission.planner.model_copy(update={"kind": kind})
    fleet = fleet_planner(mission, settings)
    fleet.reset(problem)
    loop = FleetLoop(fleet, problem, separation=mission.fleet.separation)
    t0 = time.perf_counter()
    out = loop.run()
    wall = time.perf_counter() - t0
    if out.failure is not None:
        raise out.failure
    t = np.array([r.t for r in loop.records[0].records])
    h = np.array([r.coverage for r in loop.records[0].records])
    T = problem.duration
    med = [float(np.median(c.solve_ms)) if c.solve_ms else float("nan") for c in loop.counts]
    return {"t": t, "H": h, "T": T, "mean": float(np.trapezoid(h, t)) / T, "HT": float(h[-1]),
            "viol": loop.sep.violations, "pviol": loop.sep.predicted_violations,
            "min_sep": loop.sep.flown, "solve_med": med, "wall": wall,
            "fail": sum(c.solver_failures for c in loop.counts)}


def simulate_table(seeds: tuple[int, ...] = (1, 2, 3)) -> None:
    """The flown fleets (``--simulate``): one row per mission and seed, printed."""
    import tempfile

    from uavmission.api.plan import run_plan
    from uavmission.api.simulate import SimulateOptions, run_simulate
    from uavmission.config.loader import load_mission

    print("| mission | seed | H(T) planned | H(T) flown | flown / planned | closest true "
          "approach (m; separation 2) | separation viol. | area / no-fly / altitude viol. | "
          "solver failures | hold steps | planned separation (m) | wall s |")
    print("|" + "---|" * 12)
    for name in ("fleet-example-4-2.yaml", "fleet-example-4-3.yaml"):
        loaded = load_mission(MISSIONS / name)
        with tempfile.TemporaryDirectory() as tmp:
            planned = run_plan(loaded, Path(tmp) / "plan", record=False).summary
            for seed in seeds:
                t0 = time.perf_counter()
                opts = SimulateOptions(plant="quadrotor", wind_speed=3.0, gps="gps",
                                       seed=seed, record=False)
                s = run_simulate(loaded, Path(tmp) / f"sim-{seed}", opts).summary
                wall = time.perf_counter() - t0
                v = s["violations"]
                f = s["fleet"]
                print(f"| {name.removesuffix('.yaml')} | {seed} | "
                      f"{planned['coverage_final']:.4f} | {s['coverage_final']:.4f} | "
                      f"{s['coverage_final'] / planned['coverage_final']:.3f} | "
                      f"{f['min_separation_flown']:.2f} | {f['separation_violations']} | "
                      f"{v['area']['samples']} / {v['no_fly']['samples']} / "
                      f"{v['altitude']['samples']} | {s['solver_failures']} | "
                      f"{s['hold_steps']} | {f['separation_planned']:.2f} | {wall:.0f} |",
                      flush=True)


def reach_fraction(fleet: dict, target: float) -> float:
    """First time the fleet's H reaches ``target``, over T (inf when it never does)."""
    idx = np.flatnonzero(fleet["H"] >= target)
    return float(fleet["t"][idx[0]] / fleet["T"]) if idx.size else float("inf")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coverage example 4 only")
    parser.add_argument("--maps", default="coverage-example-4,coverage-example-3",
                        help="comma-separated bundled missions (default: examples 4 and 3)")
    parser.add_argument("--simulate", action="store_true",
                        help="the fleets flown (quadrotor, wind 3 m/s, GPS, seeds 1-3) only")
    args = parser.parse_args()
    if args.simulate:
        simulate_table()
        return 0
    maps = ["coverage-example-4.yaml"] if args.quick else [
        f"{m.strip()}.yaml" for m in args.maps.split(",") if m.strip()]
    rows = []
    for name in maps:
        base = (MISSIONS / name).read_text()
        single = run(fleet_text(base, 1))
        print(f"{name}: single H(T) {single['HT']:.4f}, mean {single['mean']:.4f}, "
              f"median solve {single['solve_med'][0]:.2f} ms", file=sys.stderr)
        for n in (2, 3):
            gs = run(fleet_text(base, n))
            jac = run(fleet_text(base, n, "jacobi"))
            lossy = run(fleet_text(base, n, loss=0.1))
            strips = run(fleet_text(base, n), "lawnmower")
            greedy = run(fleet_text(base, n), "greedy")
            target = 0.6 if n == 2 else 0.45
            solve = max(gs["solve_med"]) / single["solve_med"][0]
            rows.append({
                "map": name.removesuffix(".yaml"), "n": n,
                "reach_gs": reach_fraction(gs, single["HT"]),
                "reach_jac": reach_fraction(jac, single["HT"]), "reach_target": target,
                "mean_single": single["mean"], "mean_gs": gs["mean"], "mean_jac": jac["mean"],
                "mean_strips": strips["mean"], "mean_greedy": greedy["mean"],
                "viol": gs["viol"] + jac["viol"] + lossy["viol"],
                "pviol": gs["pviol"] + jac["pviol"] + lossy["pviol"],
                "min_sep": min(gs["min_sep"], jac["min_sep"], lossy["min_sep"]),
                "greedy_viol": greedy["viol"], "strips_viol": strips["viol"],
                "solve": solve, "loss": lossy["mean"] / gs["mean"],
                "fail": gs["fail"] + jac["fail"] + lossy["fail"],
                "wall": (gs["wall"], jac["wall"]),
            })
            print(f"  fleet of {n} done", file=sys.stderr)

    def ok(flag: bool) -> str:
        return "yes" if flag else "**no**"

    print("| map | n | t(H1)/T GS / Jacobi (target) | mean H single / GS / Jacobi | "
          "strips | greedy | GS/strips (≥1.5) | GS−greedy (≥0.02) | sep. viol. flown / "
          "predicted (min m) | baselines' flown viol. strips / greedy | solve med ratio "
          "(≤1.5) | 10 % loss ratio (≥0.95) | solver failures | wall GS / Jacobi s |")
    print("|" + "---|" * 14)
    for r in rows:
        print(f"| {r['map']} | {r['n']} | {r['reach_gs']:.3f} / {r['reach_jac']:.3f} "
              f"(≤{r['reach_target']}) {ok(r['reach_gs'] <= r['reach_target'])} | "
              f"{r['mean_single']:.4f} / {r['mean_gs']:.4f} / {r['mean_jac']:.4f} | "
              f"{r['mean_strips']:.4f} | {r['mean_greedy']:.4f} | "
              f"{r['mean_gs'] / r['mean_strips']:.2f} "
              f"{ok(r['mean_gs'] >= 1.5 * r['mean_strips'])} | "
              f"{r['mean_gs'] - r['mean_greedy']:+.4f} "
              f"{ok(r['mean_gs'] >= r['mean_greedy'] + 0.02)} | "
              f"{r['viol']} / {r['pviol']} ({r['min_sep']:.3f}) "
              f"{ok(r['viol'] == 0 and r['pviol'] == 0)} | "
              f"{r['strips_viol']} / {r['greedy_viol']} | "
              f"{r['solve']:.2f} {ok(r['solve'] <= 1.5)} | {r['loss']:.3f} "
              f"{ok(r['loss'] >= 0.95)} | {r['fail']} | "
              f"{r['wall'][0]:.1f} / {r['wall'][1]:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
