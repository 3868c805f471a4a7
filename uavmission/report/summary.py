"""The report's summary table: one row of figures per run, computed from its log only.

The figures carry summary.json's names and meanings: ``steps`` of ``planned_steps``
(control steps taken, not logged states), ``solver_failures`` (steps whose solve failed)
and ``limit_fallbacks`` (steps whose control the safety guard replaced).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.recording.reader import RunLog


@dataclass(frozen=True)
class RunSummary:
    """Headline figures of one run (NaN where the log has no such data)."""

    label: str
    mission: str
    planner: str
    settings: dict[str, str]
    status: str
    stop_reason: str
    steps: int  # control steps taken (the log's final-state row is not a step)
    planned_steps: int  # round(T / Ts)
    duration: float  # the mission's T (s)
    coverage_at: dict[str, float]  # "T/4", "T/2", "T" -> H
    coverage_total: float  # total map mass (H's upper bound)
    solve_ms_median: float
    solve_ms_p95: float
    solve_ms_max: float
    solver_failures: int
    limit_fallbacks: int | None  # None: the log does not say
    wall_s: float
    violations: int = 0  # logged positions outside the area or inside a no-fly zone


def coverage_at(t: np.ndarray, h: np.ndarray, when: float, sample_time: float) -> float:
    """H at time ``when``: the value after the last step at or before it.

    NaN if the run stopped before ``when`` (its last step is more than one sample earlier)
    or logged no coverage.
    """
    if not len(t) or when > t[-1] + sample_time + 1e-9:
        return math.nan
    k = int(np.searchsorted(t, when + 1e-9, side="right")) - 1
    return float(h[k]) if k >= 0 else math.nan


# The /metrics row a run logs after its last step: the final state, no control solved.
_FINAL_STATUS = "final"


def _steps(run: RunLog) -> list[dict]:
    """The /metrics rows of control steps (without the final-state row)."""
    return [row for row in run.metrics if row.get("status") != _FINAL_STATUS]


def _count_solver_failures(steps: list[dict]) -> int:
    """Steps whose solve failed (``success`` false in /metrics): summary.json's
    ``solver_failures``."""
    return sum(1 for row in steps if row.get("success") is False)


def _count_limit_fallbacks(steps: list[dict]) -> int | None:
    """Steps whose control the guard replaced (``fallback`` true in /metrics): summary.json's
    ``limit_fallbacks``; ``None`` when the log does not record it (simulate's logs)."""
    if not any("fallback" in row for row in steps):
        return None
    return sum(1 for row in steps if row.get("fallback") is True)


def summarise(run: RunLog) -> RunSummary:
    """The headline figures of one run, from its log alone.

    Parameters
    ----------
    run
        The decoded run log.

    Returns
    -------
    RunSummary
        Coverage at T/4, T/2 and T, solve-time statistics and the step counts.
    """
    traj = run.trajectory
    steps = _steps(run)
    p = run.problem_json
    T = float(p["duration"])
    ts = float(p["sample_time"])
    at = {
        name: coverage_at(traj.t, traj.coverage, T * frac, ts)
        for name, frac in (("T/4", 0.25), ("T/2", 0.5), ("T", 1.0))
    }
    ms = run.metric("solve_time_ms")
    ms = ms[np.isfinite(ms)]
    stats = (
        (float(np.median(ms)), float(np.percentile(ms, 95)), float(np.max(ms)))
        if ms.size
        else (math.nan,) * 3
    )
    settings = {k: v for k, v in run.settings.items() if k != "planner"}
    return RunSummary(
        label=run.label,
        mission=run.mission_name,
        planner=run.planner,
        settings=settings,
        status=run.status,
        stop_reason=run.stop_reason,
        steps=len(steps),
        planned_steps=round(T / ts),
        duration=T,
        coverage_at=at,
        coverage_total=float(np.sum(run.mixture.weights)),
        solve_ms_median=stats[0],
        solve_ms_p95=stats[1],
        solve_ms_max=stats[2],
        solver_failures=_count_solver_failures(steps),
        limit_fallbacks=_count_limit_fallbacks(steps),
        wall_s=run.wall_s,
        violations=_count_violations(run),
    )


def _count_violations(run: RunLog) -> int:
    """Logged (true, flown) positions outside the area or inside a no-fly zone, checked
    against the flight envelope rebuilt from the log's own problem record."""
    env = run.problem.envelope
    return int(sum(env.position_ok(pos) is not None for pos in run.trajectory.positions))
