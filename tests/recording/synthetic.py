"""A small synthetic run written through RunRecorder, shared by recording and report tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture
from uavmission.planners.base import CoverageProblem
from uavmission.recording import RunRecorder

MISSION_TEXT = "name: synthetic\n# a comment that must survive byte for byte: é\n"
ORIGIN = (47.3977, 8.5456, 488.0)


def small_problem() -> CoverageProblem:
    mixture = GaussianMixture(
        np.array([0.6, 0.4]),
        np.array([[3.0, 3.0], [7.0, 6.0]]),
        np.array([[[1.0, 0.3], [0.3, 0.8]], np.diag([1.5, 0.7])]),
    )
    return CoverageProblem(
        mixture=mixture,
        radius=1.0,
        max_speed=2.0,
        max_accel=2.0,
        sample_time=0.1,
        duration=6.0,
        start=np.array([1.0, 1.0, 0.0, 0.0]),
        bounds=(0.0, 0.0, 10.0, 9.0),
        cell_size=0.25,
        area=np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 9.0], [0.0, 9.0]]),
        no_fly_circles=((8.0, 2.0, 0.8),),
        no_fly_polygons=(np.array([[1.0, 7.0], [2.5, 7.0], [2.0, 8.5]]),),
    )


@dataclass
class SyntheticRun:
    path: Path
    problem: CoverageProblem
    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    coverage: np.ndarray
    solve_ms: np.ndarray
    predicted: list[np.ndarray] = field(default_factory=list)
    remaining: list[tuple[float, np.ndarray]] = field(default_factory=list)


def write_synthetic_run(
    folder: Path,
    *,
    planner: str = "mpc",
    seed: int = 0,
    origin: tuple[float, float, float] | None = ORIGIN,
    steps: int | None = None,
    record_wall_time: bool = True,
    extra: Callable[[RunRecorder, int, float, np.ndarray, np.ndarray], None] | None = None,
    extra_metrics: Callable[[int], dict[str, float]] | None = None,
) -> SyntheticRun:
    """A double integrator (2.26) driven by a smooth sweep, its coverage from CoverageGrid."""
    problem = small_problem()
    rng = np.random.default_rng(seed)
    ts = problem.sample_time
    k_max = problem.steps if steps is None else steps
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    a = np.array([[1, 0, ts, 0], [0, 1, 0, ts], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    b = np.array([[ts**2 / 2, 0], [0, ts**2 / 2], [ts, 0], [0, ts]])
    s = problem.start.copy()
    out = SyntheticRun(
        folder / "run.mcap",
        problem,
        *(np.zeros((k_max,) + shape) for shape in ((), (4,), (2,), (), ())),
    )
    with RunRecorder(
        out.path,
        mission_text=MISSION_TEXT,
        mission_name="synthetic",
        metadata={"planner": planner, "horizon": "10", "seed": str(seed)},
        problem=problem,
        origin=origin,
        altitude=10.0,
        record_wall_time=record_wall_time,
    ) as rec:
        for k in range(k_max):
            t = k * ts
            # PD tracking of a Lissajous sweep inside the area, clipped to a_max
            w = 0.6 * t + 0.7 * seed
            ref = np.array([5.0 + 3.5 * np.sin(w), 4.5 + 3.0 * np.sin(2.0 * w)])
            u = np.clip(2.0 * (ref - s[:2]) - 1.5 * s[2:], -problem.max_accel, problem.max_accel)
            pred = np.empty((11, 4))
            pred[0] = s
            for j in range(10):
                pred[j + 1] = a @ pred[j] + b @ u
            grid.add(s[:2])
            h = grid.covered_mass
            solve_ms = float(rng.uniform(5.0, 15.0))
            fallback = k % 17 == 5
            rec.log_step(
                t,
                s,
                u,
                pred,
                {
                    "coverage": h,
                    "solve_time_s": solve_ms / 1000.0,
                    "status": "fallback" if fallback else "Solve_Succeeded",
                    "success": not fallback,
                    "iterations": int(rng.integers(3, 12)),
                    "objective": -h if k else float("nan"),
                    **(extra_metrics(k) if extra_metrics else {}),
                },
            )
            if fallback:
                rec.log_event(t, "warning", f"solver failed at step {k}; shifted plan used")
            rec.log_remaining(t, grid.remaining())
            if extra is not None:
                extra(rec, k, t, s, u)
            out.remaining.append((t, grid.remaining()))
            out.t[k], out.states[k], out.controls[k] = t, s, u
            out.coverage[k], out.solve_ms[k] = h, solve_ms
            out.predicted.append(pred)
            s = a @ s + b @ u
    return out
