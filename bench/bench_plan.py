# ruff: noqa: E402  (BLAS threads are set before numpy is imported)
"""Benchmark of the coverage planners (a script, not a test): prints markdown tables.

    /work/venv/bin/python bench/bench_plan.py            # everything (~10 min on 2 cores)
    /work/venv/bin/python bench/bench_plan.py --quick    # a subset (~2 min)

Every planner is stepped in closed loop on the nominal double integrator (2.29) exactly
as ``uavmission plan`` does (reset once, step(x_k) every sample, x_{k+1} = A x_k + B u_k);
coverage is the core metric H_k (2.20) (``uavmission.core.coverage.coverage_metric``) as a
fraction of the map mass on the metric grid. "mean" is the area under H(t) divided by T.
Solve times are wall-clock per step (``StepResult.solve_time_s``) and, because the machine
may be shared, also CPU time of this process per step; the timing figures are ratios
measured within the same run.

Tables:
1. quality — every bundled coverage mission, from its start and from two other starts in
   its area: MPC (defaults), the feasible lawnmower and the greedy baseline;
   1b. (not a figure) gazebo-experiment-2/3 with their former 75 / 90 s budgets;
2. one Gaussian — H(10 s), H(30 s);
3. solver — IPOPT vs RTI (fast mode), N = 15 vs N = 40;
4. bounded vs reference past-penalty modes on 30 / 300 / 600 s missions;
5. the thesis' formulation as written against the extended default;
6. route (issue 15) — every multi-component mission from three starts through the
   ``uavmission plan`` closed loop (``api.plan.run_plan``, summary.json's figures): the new
   default ``mpc`` (the route MPC inside a rollout over the greedy), ``mpc-route`` (the
   previous default: the route MPC alone), ``mpc-local`` (the MPC without the route),
   greedy, lawnmower and ``--mode offline`` — mean coverage, H(T/2), H(T), efficiency
   against the physical bound (``core.bound``), per-step solve time median / p95 / max —
   and whether each
   figure of the issue is met.
"""

from __future__ import annotations

import os

# As the CLI does: single-threaded BLAS for the small matrices (set before numpy loads).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import platform
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavmission.api.problem import coverage_problem  # noqa: E402
from uavmission.config.loader import load_mission  # noqa: E402
from uavmission.config.planner import PlannerSettings  # noqa: E402
from uavmission.core.bound import coverage_bound_mean, coverage_bound_travel  # noqa: E402
from uavmission.core.coverage import CoverageGrid, coverage_metric  # noqa: E402
from uavmission.core.discretise import double_integrator  # noqa: E402
from uavmission.core.geometry import points_in_polygon  # noqa: E402
from uavmission.planners import make_planner  # noqa: E402
from uavmission.planners.base import CoverageProblem  # noqa: E402
from uavmission.planners.coverage_mpc import CoverageMPC  # noqa: E402

MISSIONS = [
    "coverage-example-1", "coverage-example-2", "coverage-example-3", "coverage-example-4",
    "coverage-nofly", "gazebo-experiment-1", "gazebo-experiment-2", "gazebo-experiment-3",
]
QUICK_MISSIONS = ["coverage-example-1", "coverage-example-4"]


@dataclass
class Run:
    H: np.ndarray  # (K+1,) coverage after each row
    wall: np.ndarray  # (K,) s per step
    cpu: np.ndarray  # (K,) s per step
    failures: int
    steps: int
    states: np.ndarray
    controls: np.ndarray

    def at(self, t: float, Ts: float) -> float:
        """H at time t (nan when the run stopped before t)."""
        k = int(round(t / Ts))
        return float(self.H[k]) if k < len(self.H) else float("nan")

    @property
    def mean(self) -> float:
        return float(np.mean(self.H))

    def ms(self, q: float, cpu: bool = False) -> float:
        data = self.cpu if cpu else self.wall
        return float(np.percentile(data, q) * 1e3) if len(data) else float("nan")


def closed_loop(planner, problem: CoverageProblem, max_steps: int | None = None) -> Run:
    A, B = double_integrator(problem.sample_time)
    planner.reset(problem)
    K = problem.steps if max_steps is None else min(problem.steps, max_steps)
    x = problem.start.copy()
    states, controls, wall, cpu, fails = [x], [], [], [], 0
    for _ in range(K):
        c0 = time.process_time()
        res = planner.step(x)
        cpu.append(time.process_time() - c0)
        wall.append(res.solve_time_s)
        fails += 0 if res.success else 1
        controls.append(res.control)
        x = A @ x + B @ res.control
        states.append(x)
    X = np.array(states)
    U = np.array(controls)
    grid_mass = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                             problem.radius).total_mass
    H = coverage_metric(problem.mixture, X[:, :2], problem.radius, problem.cell_size,
                        problem.bounds) / grid_mass
    return Run(H, np.array(wall), np.array(cpu), fails, K, X, U)


def violations(problem: CoverageProblem, run: Run) -> int:
    """Rows breaking a limit, the area or a no-fly circle (must be 0)."""
    X, U = run.states, run.controls
    bad = np.linalg.norm(U, axis=1) > problem.max_accel * (1 + 1e-9)
    bad = np.concatenate([bad, [False]])
    bad |= np.linalg.norm(X[:, 2:], axis=1) > problem.max_speed * (1 + 1e-9)
    if problem.area is not None:
        bad |= ~points_in_polygon(X[:, :2], problem.area)
    for cx, cy, rad in problem.no_fly_circles:
        bad |= np.hypot(X[:, 0] - cx, X[:, 1] - cy) < rad
    bad |= ~np.all(np.isfinite(X), axis=1)
    return int(np.count_nonzero(bad))


def other_starts(problem: CoverageProblem) -> list[np.ndarray]:
    """Two starts in the area away from the mission's: near the centre and near the
    vertex farthest from the mission start, both clear of no-fly zones."""
    area = problem.area
    if area is None:
        b = problem.bounds
        area = np.array([[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]])
    c = area.mean(axis=0)
    far = area[np.argmax(np.linalg.norm(area - problem.start[:2], axis=1))]
    cands = [c + np.array([0.3, -0.2]), c + 0.85 * (far - c)]
    out = []
    for p in cands:
        for _ in range(20):  # step toward the centre until clear of every no-fly zone
            clear = all(np.hypot(p[0] - cx, p[1] - cy) > rad + problem.radius
                        for cx, cy, rad in problem.no_fly_circles)
            if clear and bool(points_in_polygon(p[None, :], area)[0]):
                break
            p = p + 0.1 * (c - p) + np.array([0.7, 0.4]) * problem.radius
        out.append(np.array([p[0], p[1], 0.0, 0.0]))
    return out


def load(name: str):
    mission = load_mission(ROOT / "missions" / f"{name}.yaml").mission
    return mission, coverage_problem(mission)


def fmt(v: float, n: int = 3) -> str:
    return "—" if v != v else f"{v:.{n}f}"


def quality(names: list[str], n_starts: int) -> None:
    print("\n### 1. Quality: MPC vs lawnmower vs greedy (default settings)\n")
    print("| mission | start | MPC H(T/2) | MPC H(T) | MPC mean | LM H(T/2) | LM H(T) | "
          "LM mean | greedy H(T) | greedy mean | mean MPC/LM | H(T) MPC−LM | MPC med / p95 "
          "ms (cpu med) | fails | viol. | figure |")
    print("|" + "---|" * 16)
    for name in names:
        mission, base = load(name)
        multi = mission.map.to_mixture().n_components > 1
        starts = [base.start] + other_starts(base)[: max(n_starts - 1, 0)]
        for st in starts:
            prob = replace(base, start=st)
            T, Ts = prob.duration, prob.sample_time
            settings = mission.planner
            mpc = closed_loop(CoverageMPC(settings), prob)
            lm = closed_loop(make_planner(settings, "lawnmower"), prob)
            gr = closed_loop(make_planner(settings, "greedy"), prob)
            ratio = mpc.mean / lm.mean if lm.mean > 0 else float("inf")
            diff = mpc.H[-1] - lm.H[-1]
            if multi:
                ok = ratio >= 1.5 and diff >= 0.05
                fig = "pass" if ok else "FAIL"
            else:
                fig = "n/a"
            viol = violations(prob, mpc) + violations(prob, lm) + violations(prob, gr)
            print(f"| {name} | ({st[0]:.1f}, {st[1]:.1f}) | {fmt(mpc.at(T / 2, Ts))} | "
                  f"{fmt(mpc.H[-1])} | {fmt(mpc.mean)} | {fmt(lm.at(T / 2, Ts))} | "
                  f"{fmt(lm.H[-1])} | {fmt(lm.mean)} | {fmt(gr.H[-1])} | {fmt(gr.mean)} | "
                  f"{fmt(ratio, 2)} | {diff:+.3f} | {fmt(mpc.ms(50), 1)} / {fmt(mpc.ms(95), 1)}"
                  f" ({fmt(mpc.ms(50, True), 1)}) | {mpc.failures} | {viol} | {fig} |",
                  flush=True)


# The budgets gazebo-experiment-2/3 had before their missions were cut to 50 s, at which
# the lawnmower also finishes its sweep (H ≈ 1).
LONG_BUDGET = {"gazebo-experiment-2": 75.0, "gazebo-experiment-3": 90.0}


def long_budget() -> None:
    print("\n### 1b. Long budget (not a figure): gazebo-experiment-2/3 with the time a full "
          "lawnmower sweep needs, from the mission start\n")
    print("Not one of the issue's figures: with this much time the lawnmower finishes its "
          "sweep too, so H(T) says little; the mean (area under H(t) / T) still shows "
          "how much sooner the MPC covers.\n")
    print("| mission | T (s) | MPC H(T) | MPC mean | LM H(T) | LM mean | mean MPC/LM | "
          "H(T) MPC−LM | MPC med / p95 ms | fails |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, T in LONG_BUDGET.items():
        mission, base = load(name)
        prob = replace(base, duration=T)
        mpc = closed_loop(CoverageMPC(mission.planner), prob)
        lm = closed_loop(make_planner(mission.planner, "lawnmower"), prob)
        ratio = mpc.mean / lm.mean if lm.mean > 0 else float("inf")
        print(f"| {name} | {T:.0f} | {fmt(mpc.H[-1])} | {fmt(mpc.mean)} | {fmt(lm.H[-1])} | "
              f"{fmt(lm.mean)} | {fmt(ratio, 2)} | {mpc.H[-1] - lm.H[-1]:+.3f} | "
              f"{fmt(mpc.ms(50), 1)} / {fmt(mpc.ms(95), 1)} | {mpc.failures} |", flush=True)


def one_gaussian() -> None:
    print("\n### 2. One Gaussian from [1, 1] (coverage-example-1)\n")
    mission, prob = load("coverage-example-1")
    run = closed_loop(CoverageMPC(mission.planner), prob)
    Ts = prob.sample_time
    print("| H(10 s) | H(30 s) | target | median / p95 ms (cpu median) | fails |")
    print("|---|---|---|---|---|")
    ok = run.at(10, Ts) >= 0.85 and run.at(30, Ts) >= 0.99
    print(f"| {fmt(run.at(10, Ts))} | {fmt(run.at(30, Ts))} | ≥ 0.85, ≥ 0.99: "
          f"{'pass' if ok else 'FAIL'} | {fmt(run.ms(50), 1)} / {fmt(run.ms(95), 1)} "
          f"({fmt(run.ms(50, True), 1)}) | {run.failures} |", flush=True)


def thesis_table(quick: bool) -> None:
    print("\n### 5. Formulation: thesis (2.11)-(2.16) as written vs extended (default)\n")
    print("| mission | formulation | H(T/2) | H(T) | mean | median ms |")
    print("|---|---|---|---|---|---|")
    names = ["coverage-example-1", "coverage-example-4"]
    if not quick:
        names += ["coverage-example-3", "gazebo-experiment-3"]
    for name in names:
        mission, prob = load(name)
        for form in ("thesis", "extended"):
            run = closed_loop(CoverageMPC(with_settings(mission, formulation=form)), prob)
            print(f"| {name} | {form} | {fmt(run.at(prob.duration / 2, prob.sample_time))} | "
                  f"{fmt(run.H[-1])} | {fmt(run.mean)} | {fmt(run.ms(50), 1)} |", flush=True)


def with_settings(mission, **update) -> PlannerSettings:
    data = mission.planner.model_dump(by_alias=True, exclude_none=True)
    for key, value in update.items():
        if isinstance(value, dict):
            data[key] = {**data.get(key, {}), **value}
        else:
            data[key] = value
    return PlannerSettings.model_validate(data)


def solver_table(quick: bool) -> None:
    print("\n### 3. Solver: IPOPT vs RTI (fast mode), N = 15 vs N = 40\n")
    print("`rti`: the default fast mode (an SQP step per sample, warm IPOPT every "
          "`rti_converge_every` = 5 solves); `rti pure`: `rti_converge_every: 0`.\n")
    print("| mission | variant | median / p95 ms | cpu median / mean ms | H(T) | mean H | "
          "H(T) vs IPOPT N=15 | mean vs IPOPT N=15 | fails | viol. |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    names = ["coverage-example-1"] + ([] if quick else ["gazebo-experiment-3"])
    rti = {"backend": "rti"}
    pure = {"backend": "rti", "rti_converge_every": 0}
    for name in names:
        mission, prob = load(name)
        if name.startswith("gazebo"):  # five components; 30 s is enough to compare solvers
            prob = replace(prob, duration=30.0)
        variants = [
            ("ipopt N=15", with_settings(mission, horizon=15)),
            ("rti N=15", with_settings(mission, horizon=15, solver=rti)),
            ("rti pure N=15", with_settings(mission, horizon=15, solver=pure)),
        ]
        if name == "coverage-example-1":
            variants += [
                ("ipopt N=40", with_settings(mission, horizon=40)),
                ("rti N=40", with_settings(mission, horizon=40, solver=rti)),
                ("rti pure N=40", with_settings(mission, horizon=40, solver=pure)),
            ]
        ref = None
        for label, st in variants:
            run = closed_loop(CoverageMPC(st), prob)
            if ref is None:
                ref = (run.H[-1], run.mean)
            rel = (run.H[-1] - ref[0]) / ref[0]
            relm = (run.mean - ref[1]) / ref[1]
            print(f"| {name} | {label} | {fmt(run.ms(50), 2)} / {fmt(run.ms(95), 2)} | "
                  f"{fmt(run.ms(50, True), 2)} / {fmt(float(np.mean(run.cpu)) * 1e3, 2)} | "
                  f"{fmt(run.H[-1])} | {fmt(run.mean)} | {rel:+.2%} | {relm:+.2%} | "
                  f"{run.failures} | {violations(prob, run)} |", flush=True)


def bounded_table(quick: bool) -> None:
    print("\n### 4. Past penalty: bounded (default) vs reference (thesis 2.3.3)\n")
    mission, prob30 = load("coverage-example-1")
    durations = [30.0, 300.0] if quick else [30.0, 300.0, 600.0]
    # The reference mode's per-step cost is set by its preallocated slots (T/Ts), not by
    # how far the mission has got, so its long missions are timed over their first steps.
    ref_steps = 150
    print("| T (s) | mode | steps timed | median ms | cpu median ms | ratio to 30 s | "
          "H(30 s) |")
    print("|---|---|---|---|---|---|---|")
    base: dict[str, float] = {}
    h30: dict[str, float] = {}
    for mode in ("bounded", "reference"):
        st = with_settings(mission, past={"mode": mode})
        for T in durations:
            prob = replace(prob30, duration=T)
            limit = None if (mode == "bounded" or T == 30.0) else ref_steps
            run = closed_loop(CoverageMPC(st), prob, limit)
            med = run.ms(50, True)
            base.setdefault(mode, med)
            if T == 30.0:
                h30[mode] = run.H[-1]
            print(f"| {T:.0f} | {mode} | {run.steps} | {fmt(run.ms(50), 2)} | {fmt(med, 2)} | "
                  f"{med / base[mode]:.2f} | {fmt(run.at(30.0, prob.sample_time))} |",
                  flush=True)
    rel = (h30["bounded"] - h30["reference"]) / h30["reference"]
    print(f"\nH(30 s) bounded vs reference: {rel:+.3%} (target within ±1%).")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"load average {load[0]:.2f}")


ROUTE_MISSIONS = [
    "coverage-example-3", "coverage-example-4", "coverage-nofly", "gazebo-experiment-2",
    "gazebo-experiment-3", "coverage-scattered", "coverage-river", "coverage-ring",
]
CHAPTER2 = {f"coverage-example-{i}" for i in range(1, 5)}
OFFLINE_FIGURE = {"coverage-example-3", "coverage-example-4"}


def plan_run(name: str, kind: str, start: np.ndarray, mode: str = "receding") -> dict:
    """summary.json of ``uavmission plan MISSION --planner KIND --start X,Y [--mode]``.

    ``kind`` ``mpc-route`` is ``mpc`` with ``planner.rollout.enabled: false`` (the default
    MPC before the rollout).
    """
    import dataclasses
    import tempfile

    from uavmission.api.plan import run_plan

    loaded = load_mission(ROOT / "missions" / f"{name}.yaml")
    if kind == "mpc-route":
        pl = loaded.mission.planner
        pl = pl.model_copy(update={"rollout": pl.rollout.model_copy(update={"enabled": False})})
        loaded = dataclasses.replace(
            loaded, mission=loaded.mission.model_copy(update={"planner": pl}))
        kind = "mpc"
    with tempfile.TemporaryDirectory() as out:
        run = run_plan(loaded, Path(out) / "run", mode=mode, planner_kind=kind,
                       start=(float(start[0]), float(start[1])), record=False)
    return run.summary


def travel_bound_mean(problem) -> float:
    """Mean over [0, T] of the bound that charges the travel out from the start."""
    t, h = coverage_bound_travel(problem)
    return float(np.trapezoid(h, t)) / float(problem.duration)


def route_table(names: list[str], n_starts: int, offline: str,
                kinds: list[str] | None = None) -> None:
    """Table 6 (see the module docstring); ``offline``: all | figure | none."""
    print("\n### 6. Route: new default MPC vs previous MPC, greedy, lawnmower, offline\n")
    print("Mean = area under H(t) / T; eff. = mean / mean of the physical bound; eff. tr. = "
          "mean / mean of the bound that also charges the travel out from the start "
          "(`coverage_bound_travel`); ms = "
          "per-step solve time median / p95 / max (wall clock, this run). Figures: "
          "mean ≥ greedy + 0.02 and H(T/2) ≥ greedy; eff. ≥ 0.80; offline ≥ mpc + 0.02 on "
          "examples 3 and 4; chapter-2 maps median ≤ 5, p95 ≤ 15, max ≤ 100 ms; 0 "
          "violations.\n")
    # mpc: the default (route MPC inside the greedy rollout); mpc-route: the route MPC
    # alone (the previous default); mpc-local: the MPC without the route.
    kinds = kinds or ["mpc", "mpc-route", "mpc-local", "greedy", "lawnmower"]
    kinds = list(dict.fromkeys(["mpc", "greedy", *kinds]))  # the figures need both
    print("| mission | start | planner | mean | H(T/2) | H(T) | eff. | eff. tr. | "
          "ms med / p95 / max | fails | viol. |")
    print("|" + "---|" * 11)
    verdicts: list[str] = []
    for name in names:
        _, base = load(name)
        bound = coverage_bound_mean(base)
        starts = [base.start] + other_starts(base)[: max(n_starts - 1, 0)]
        for si, st in enumerate(starts):
            bound_s = bound if si == 0 else coverage_bound_mean(replace(base, start=st))
            travel_s = travel_bound_mean(replace(base, start=st))
            rows: dict[str, dict] = {}
            todo = list(kinds)
            if offline == "all" or (offline == "figure" and name in OFFLINE_FIGURE
                                    and si == 0):
                todo.append("offline")
            for kind in todo:
                if kind == "offline":
                    sm = plan_run(name, "mpc", st, mode="offline")
                else:
                    sm = plan_run(name, kind, st)
                rows[kind] = sm
                ms = sm["solve_time_ms"]
                viol = int(sm["limit_fallbacks"]) + int(sm["unsafe_steps"])
                tm = ("—" if kind == "offline" else
                      f"{fmt(ms['median'], 1)} / {fmt(ms['p95'], 1)} / {fmt(ms['max'], 0)}")
                print(f"| {name} | ({st[0]:.1f}, {st[1]:.1f}) | {kind} | "
                      f"{fmt(sm['coverage_mean'])} | {fmt(sm['coverage_at']['T/2'])} | "
                      f"{fmt(sm['coverage_at']['T'])} | "
                      f"{fmt(sm['coverage_mean'] / bound_s, 2)} | "
                      f"{fmt(sm['coverage_mean'] / travel_s, 2)} | {tm} | "
                      f"{sm['solver_failures']} | {viol} |", flush=True)
            new, gr = rows["mpc"], rows["greedy"]
            where = f"{name} ({st[0]:.1f}, {st[1]:.1f})"
            ok = new["coverage_mean"] >= gr["coverage_mean"] + 0.02
            verdicts.append(f"{'pass' if ok else 'FAIL'} mean ≥ greedy + 0.02: {where} "
                            f"{new['coverage_mean']:.3f} vs {gr['coverage_mean']:.3f}")
            ok = new["coverage_at"]["T/2"] >= gr["coverage_at"]["T/2"]
            verdicts.append(f"{'pass' if ok else 'FAIL'} H(T/2) ≥ greedy: {where} "
                            f"{new['coverage_at']['T/2']:.3f} vs {gr['coverage_at']['T/2']:.3f}")
            eff = new["coverage_mean"] / bound_s
            verdicts.append(f"{'pass' if eff >= 0.80 else 'FAIL'} efficiency ≥ 0.80: {where} "
                            f"{eff:.2f}")
            if "offline" in rows:
                off = rows["offline"]["coverage_mean"]
                ok = off >= new["coverage_mean"] + 0.02
                verdicts.append(f"{'pass' if ok else 'FAIL'} offline ≥ receding + 0.02: "
                                f"{where} {off:.3f} vs {new['coverage_mean']:.3f}")
            if name in CHAPTER2:
                ms = new["solve_time_ms"]
                ok = ms["median"] <= 5 and ms["p95"] <= 15 and ms["max"] <= 100
                verdicts.append(f"{'pass' if ok else 'FAIL'} timing (≤ 5 / 15 / 100 ms): "
                                f"{where} {ms['median']:.1f} / {ms['p95']:.1f} / "
                                f"{ms['max']:.0f}")
            viol = sum(int(r["limit_fallbacks"]) + int(r["unsafe_steps"])
                       for r in rows.values())
            fails = int(new["solver_failures"])
            verdicts.append(f"{'pass' if viol == 0 else 'FAIL'} zero violations: {where} "
                            f"{viol} (solver failures handled by fallback: {fails})")
    print("\n#### Figures\n")
    for v in verdicts:
        print(f"- {v}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a subset (two missions, one start)")
    ap.add_argument("--only", choices=["quality", "gaussian", "solver", "bounded", "thesis",
                                       "route"],
                    help="run one table")
    ap.add_argument("--missions", help="route table: comma-separated mission names")
    ap.add_argument("--starts", type=int, default=3, help="route table: starts per mission")
    ap.add_argument("--kinds", help="route table: comma-separated planners (default mpc, "
                    "mpc-route, mpc-local, greedy, lawnmower; mpc and greedy always run)")
    ap.add_argument("--offline", choices=["all", "figure", "none"], default="figure",
                    help="route table: offline on every row, on examples 3/4 from their "
                    "start (default), or not at all")
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"## bench_plan ({'quick' if args.quick else 'full'}) — {machine()}")
    names = QUICK_MISSIONS if args.quick else MISSIONS
    if args.only in (None, "quality"):
        quality(names, 1 if args.quick else 3)
        if not args.quick:
            long_budget()
    if args.only in (None, "gaussian"):
        one_gaussian()
    if args.only in (None, "solver"):
        solver_table(args.quick)
    if args.only in (None, "bounded"):
        bounded_table(args.quick)
    if args.only in (None, "thesis"):
        thesis_table(args.quick)
    if args.only in (None, "route"):
        route_names = args.missions.split(",") if args.missions else ROUTE_MISSIONS
        route_table(route_names, args.starts, args.offline,
                    args.kinds.split(",") if args.kinds else None)
    print(f"\n_wall {time.perf_counter() - t0:.0f} s; at the end: {machine()}_")


if __name__ == "__main__":
    main()
