"""The report's summary table: one row of figures per run, computed from its log only.

The figures carry summary.json's names and meanings: ``steps`` of ``planned_steps``
(control steps taken, not logged states), ``solver_failures`` (steps whose solve failed)
and ``limit_fallbacks`` (steps whose control the safety guard replaced).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.core.geometry import distance_point_to_segment, points_in_polygon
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
    violation_worst_m: float = math.nan  # the deepest of them (m); NaN without any
    tracked: bool = False  # a search-and-track run (the log has the true target)
    first_detection_s: float | None = None  # its first detection (s); None: never seen


def coverage_at(t: np.ndarray, h: np.ndarray, when: float, sample_time: float) -> float:
    """H at time ``when``: the value after the last step at or before it.

    NaN if the run stopped before ``when`` (its last step is more than one sample earlier)
    or logged no coverage.
    """
    if not len(t) or when > t[-1] + sample_time + 1e-9:
        return math.nan
    k = int(np.searchsorted(t, when + 1e-9, side="right")) - 1
    return float(h[k]) if k >= 0 else math.nan


_TRUTH, _MEASUREMENT = "/target/truth", "/target/measurement"  # search and track topics
_FLEET_METRICS = "/fleet/metrics"  # a fleet's H_k and closest approach per sample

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
        Coverage at T/4, T/2 and T, solve-time statistics, the step counts and the flown
        path's violations (count and worst distance).
    """
    traj = run.trajectory
    steps = _steps(run)
    p = run.problem_json
    T = float(p["duration"])
    ts = float(p["sample_time"])
    t_h, h = traj.t, traj.coverage
    fleet = run.topic(_FLEET_METRICS)
    ms = run.metric("solve_time_ms")
    solves = steps
    positions = None
    if not steps and fleet:  # a fleet logs the fleet's H_k on its own topic
        t_h = np.array([row[0] for row in fleet])
        h = np.array([row[1].get("coverage", math.nan) for row in fleet], dtype=float)
        steps = [row[1] for row in fleet if not row[1].get("final")]
        # every vehicle's solves and true positions (its own topics)
        from uavmission.report.fleet import vehicle_paths

        names = list(vehicle_paths(run))
        solves = [m for n in names for _, m in run.topic(f"/uav/{n}/metrics")
                  if m.get("status") != _FINAL_STATUS]
        ms = np.array([np.nan if m.get("solve_time_ms") is None else m["solve_time_ms"]
                       for m in solves], dtype=float)
        positions = np.vstack([xy for _, xy in vehicle_paths(run).values()] or
                              [np.zeros((0, 2))])
    at = {
        name: coverage_at(t_h, h, T * frac, ts)
        for name, frac in (("T/4", 0.25), ("T/2", 0.5), ("T", 1.0))
    }
    ms = ms[np.isfinite(ms)]
    stats = (
        (float(np.median(ms)), float(np.percentile(ms, 95)), float(np.max(ms)))
        if ms.size
        else (math.nan,) * 3
    )
    settings = {k: v for k, v in run.settings.items() if k != "planner"}
    depths = violation_depths(run, positions)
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
        solver_failures=_count_solver_failures(solves),
        limit_fallbacks=_count_limit_fallbacks(solves),
        wall_s=run.wall_s,
        violations=int(np.isfinite(depths).sum()),
        violation_worst_m=float(np.nanmax(depths)) if np.isfinite(depths).any() else math.nan,
        tracked=run.has(_TRUTH),
        first_detection_s=(rows[0][0] if (rows := run.topic(_MEASUREMENT)) else None),
    )


def _boundary_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance (m) from ``p`` (2,) to the closed polygon's boundary."""
    v = np.asarray(poly, dtype=float)
    return float(np.min(distance_point_to_segment(p, v, np.roll(v, -1, axis=0))))


def violation_depths(run: RunLog, positions: np.ndarray | None = None) -> np.ndarray:
    """How far each logged (true, flown) position is outside the area or inside a no-fly
    zone, checked against the flight envelope rebuilt from the log's own problem record.

    A position the envelope allows gets NaN; a violating one its distance (m) to the
    boundary it crossed (the deepest when it breaks several; a no-fly circle counts its
    margin). The positions with a finite value are exactly those the run counted
    (``area_violations``).

    Parameters
    ----------
    run : RunLog
        The decoded run log.
    positions : numpy.ndarray, optional
        (K, 2) positions to check in place of the logged path (a fleet's vehicles).

    Returns
    -------
    numpy.ndarray
        (K,) distances (m), NaN where the position is allowed.
    """
    env = run.problem.envelope
    pos = run.trajectory.positions if positions is None else np.asarray(positions, float)
    out = np.full(len(pos), np.nan)
    for k, p in enumerate(pos):
        if env.position_ok(p) is None:
            continue
        depth = 0.0
        if env.area is not None and not env.inside_area(p):
            depth = max(depth, _boundary_distance(p, env.area))
        for cx, cy, rad in env.no_fly_circles:
            depth = max(depth, rad + env.margin - math.hypot(p[0] - cx, p[1] - cy))
        for _, poly in env.obstacles():  # no-fly polygons and the area's holes
            if bool(points_in_polygon(p, poly)):
                depth = max(depth, _boundary_distance(p, poly))
        out[k] = depth
    return out
