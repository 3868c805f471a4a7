"""Map size against planner cost: set-up and per-step time of the MPC (planner ``mpc``)
against the map's component count, and the coverage the truncated density costs.

Table 1: a 20 × 20 m map (the area of coverage-example-4, its vehicle and planner) with M
random components (seeded), a 10 s mission flown by the planning model; set-up is
``reset`` (the NLP build included), per step the wall time of ``step``. Ratios are to the
M = 4 row of the same run. ``exact`` rows build all M components into the NLP
(``density_components`` = M).

Table 2: the bundled maps with more components than the default ``density_components``:
H(T) and the mean coverage with the default against the exact NLP.

    python bench/bench_components.py            # M = 1, 4, 16, 64, 256, 1000
    python bench/bench_components.py --quick    # M = 4, 64, 256
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavmission.api.mission import open_mission  # noqa: E402
from uavmission.api.plan import run_plan  # noqa: E402
from uavmission.core.discretise import double_integrator  # noqa: E402
from uavmission.core.mixture import GaussianMixture  # noqa: E402
from uavmission.planners import make_planner  # noqa: E402
from uavmission.planners.problem import coverage_problem  # noqa: E402

BASE = ROOT / "missions" / "coverage-example-4.yaml"


def random_map(m: int, bounds: tuple[float, ...], seed: int = 0) -> GaussianMixture:
    rng = np.random.default_rng([seed, m])
    lo, hi = np.array(bounds[:2]) + 2.0, np.array(bounds[2:]) - 2.0
    means = rng.uniform(lo, hi, (m, 2))
    covs = np.array([np.eye(2) * rng.uniform(0.3, 2.0) for _ in range(m)])
    w = rng.uniform(0.5, 1.5, m)
    return GaussianMixture(w / w.sum(), means, covs)


def fly(m: int, slots: int | None, duration: float = 10.0) -> dict[str, float]:
    loaded = open_mission(BASE)
    problem = coverage_problem(loaded.mission, duration=duration)
    problem = dataclasses.replace(problem, mixture=random_map(m, problem.bounds))
    update = {"duration": duration}
    if slots is not None:
        update["density_components"] = slots
    planner = make_planner(loaded.mission.planner.model_copy(update=update))
    t0 = time.perf_counter()
    planner.reset(problem)
    setup = time.perf_counter() - t0
    A, B = double_integrator(problem.sample_time)
    x = problem.start.copy()
    steps = []
    for _ in range(problem.steps):
        t1 = time.perf_counter()
        res = planner.step(x)
        steps.append(time.perf_counter() - t1)
        x = A @ x + B @ res.control
        planner.observe(x)
    ms = 1000.0 * np.array(steps)
    return {"setup": setup, "median": float(np.median(ms)), "p95": float(np.percentile(ms, 95))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--exact-up-to", type=int, default=64,
                    help="also run the exact NLP for M up to this")
    args = ap.parse_args()
    counts = [4, 64, 256] if args.quick else [1, 4, 16, 64, 256, 1000]
    rows = []
    for m in counts:
        rows.append((m, "default", fly(m, None)))
        print(f"  M={m} default done", file=sys.stderr, flush=True)
        if 8 < m <= args.exact_up_to:
            rows.append((m, "exact", fly(m, m)))
            print(f"  M={m} exact done", file=sys.stderr, flush=True)
    ref = next(r for m, kind, r in rows if m == 4 and kind == "default")
    print("| M | NLP | set-up (s) | step median (ms) | step p95 (ms) | median / M=4 | "
          "p95 / M=4 |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for m, kind, r in rows:
        print(f"| {m} | {kind} | {r['setup']:.2f} | {r['median']:.1f} | {r['p95']:.1f} | "
              f"{r['median'] / ref['median']:.2f} | {r['p95'] / ref['p95']:.2f} |", flush=True)

    print("\n| mission | components | H(T) default / exact | mean default / exact |")
    print("| --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("coverage-ring", "coverage-scattered"):
            loaded = open_mission(ROOT / "missions" / f"{name}.yaml")
            m = loaded.mission.map.to_mixture().n_components
            out = {}
            for kind, k in (("default", None), ("exact", m)):
                planner = None
                if k is not None:
                    planner = make_planner(loaded.mission.planner.model_copy(
                        update={"density_components": k}))
                run = run_plan(loaded, Path(tmp) / f"{name}-{kind}", planner=planner,
                               record=False)
                out[kind] = run.summary
            d, e = out["default"], out["exact"]
            print(f"| {name} | {m} | {d['coverage_final']:.4f} / {e['coverage_final']:.4f} "
                  f"({d['coverage_final'] / e['coverage_final']:.3f}) | "
                  f"{d['coverage_mean']:.4f} / {e['coverage_mean']:.4f} "
                  f"({d['coverage_mean'] / e['coverage_mean']:.3f}) |", flush=True)


if __name__ == "__main__":
    main()
