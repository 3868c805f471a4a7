"""The summary every run writes: coverage figures, solve-time quantiles and the fields
that ``plan``, ``simulate`` and search-and-track share."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from uavmission.config.loader import LoadedMission
from uavmission.core.envelope import FlightEnvelope
from uavmission.core.trajectory import Trajectory
from uavmission.runner.pilots import LoopCounts, Violations
from uavmission.util.signals import run_status
from uavmission.util.versions import package_versions

TRAJECTORY_NAME = "trajectory.csv"
SUMMARY_NAME = "summary.json"
MCAP_NAME = "run.mcap"
MISSION_COPY_NAME = "mission.yaml"


def coverage_figures(traj: Trajectory, duration: float) -> dict[str, Any]:
    """H at T/4, T/2, 3T/4 and T (with the times of the rows used) and the mean of H.

    The mean is the area under H(t) over the planned duration, by the trapezoid rule,
    divided by T; an interrupted run's missing tail counts as its last value.

    Parameters
    ----------
    traj : Trajectory
        The run's rows.
    duration : float
        The planned duration T (s).

    Returns
    -------
    dict
        ``coverage_at``, ``coverage_at_t`` and ``coverage_mean``.
    """
    H, t = traj.coverage, traj.t
    Ts = float(t[1] - t[0]) if len(t) > 1 else 0.0
    at: dict[str, float | None] = {}
    at_t: dict[str, float] = {}
    for label, frac in (("T/4", 0.25), ("T/2", 0.5), ("3T/4", 0.75), ("T", 1.0)):
        k = int(round(frac * duration / Ts)) if Ts > 0 else 0
        at_t[label] = k * Ts
        at[label] = float(H[k]) if k < len(H) else None
    if len(t) > 1:
        area = float(np.trapezoid(H, t)) + float(H[-1]) * max(duration - float(t[-1]), 0.0)
        mean = area / duration
    else:
        mean = float(H[0]) if len(H) else 0.0
    return {"coverage_at": at, "coverage_at_t": at_t, "coverage_mean": mean}


def quantiles(values: list[float]) -> dict[str, float | None]:
    """Median, 95th percentile, maximum and mean of the finite ``values``.

    Parameters
    ----------
    values : list of float
        E.g. solve times (ms); NaN entries (timing off) are left out.

    Returns
    -------
    dict
        ``median``, ``p95``, ``max``, ``mean`` (None when there are none).
    """
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if a.size == 0:
        return {"median": None, "p95": None, "max": None, "mean": None}
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(np.max(a)), "mean": float(np.mean(a))}


def json_default(value: Any) -> Any:
    """JSON for numpy scalars and arrays (``json.dumps(default=...)``).

    Parameters
    ----------
    value : object
        What ``json`` cannot encode itself.

    Returns
    -------
    object
    """
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def run_verdict(reason: str, traj: Trajectory, counts: LoopCounts) -> tuple[str, str | None]:
    """The run's status, and why a run that went to its end did not succeed.

    A run that completed its steps but in which every solve failed, every control was
    replaced by braking, or whose coverage is not a number has not planned anything: its
    status is ``failed`` (the CLI exits 1), not ``completed``.

    Parameters
    ----------
    reason : str
        Why the loop stopped.
    traj : Trajectory
        The rows.
    counts : LoopCounts
        The loop's counters.

    Returns
    -------
    tuple
        (``completed``, ``interrupted`` or ``failed``; the reason it failed or None).
    """
    status = run_status(reason)
    if status != "completed":
        return status, None if status == "interrupted" else reason
    steps = len(traj) - 1
    solves = len(counts.solve_ms)
    if not np.all(np.isfinite(traj.coverage)):
        return "failed", "the coverage is not a number"
    if solves and counts.solver_failures == solves:
        return "failed", f"every solve failed ({solves} of {solves})"
    if steps and counts.limit_fallbacks >= steps:
        return "failed", f"every step fell back to braking ({steps} of {steps})"
    return "completed", None


def base_summary(loaded: LoadedMission, *, mode: str, planner: str, reason: str,
                 traj: Trajectory, duration: float, counts: LoopCounts, planned_steps: int,
                 wall_s: float | None, timing: bool, recorded: bool) -> dict[str, Any]:
    """The summary fields every run has.

    Parameters
    ----------
    loaded : LoadedMission
        The mission run.
    mode : str
        receding, offline or simulate.
    planner : str
        The planner's name.
    reason : str
        Why the run stopped (``completed``, ``interrupted by ...``, ``failed: ...``).
    traj : Trajectory
        The rows written to trajectory.csv.
    duration : float
        The planned duration T (s).
    counts : LoopCounts
        The loop's counters.
    planned_steps : int
        K.
    wall_s : float or None
        Wall time of the run (s).
    timing : bool
        False: wall-clock figures are null (byte-identical reruns).
    recorded : bool
        Whether run.mcap was written.

    Returns
    -------
    dict
    """
    speeds = np.hypot(*traj.states[:, 2:].T)
    accels = np.hypot(*traj.controls.T)
    flown = float(traj.t[-1])
    status, failure = run_verdict(reason, traj, counts)
    return {
        "mission": loaded.mission.name,
        "mission_file": str(loaded.path),
        "mode": mode,
        "planner": planner,
        "status": status,
        "failure": failure,
        "interrupted": status == "interrupted",
        "stop_reason": reason,
        "coverage_final": float(traj.coverage[-1]),
        **coverage_figures(traj, duration),
        "solve_time_ms": quantiles(counts.solve_ms) if timing else quantiles([]),
        "solver_failures": counts.solver_failures,
        "limit_fallbacks": counts.limit_fallbacks,
        "unsafe_steps": counts.unsafe_steps,
        "max_speed_used": float(np.max(speeds)),
        "max_accel_used": float(np.max(accels)),
        "steps": len(traj) - 1,
        "planned_steps": planned_steps,
        "t_end": flown,
        "wall_s": wall_s if timing else None,
        "real_time_factor": (flown / wall_s) if (timing and wall_s) else None,
        "versions": package_versions(),
        # Names inside the run folder: where the folder is must not change its files.
        "files": {"trajectory": TRAJECTORY_NAME, "summary": SUMMARY_NAME,
                  "mission": MISSION_COPY_NAME, "mcap": MCAP_NAME if recorded else None},
    }


def clean_json(summary: dict[str, Any]) -> dict[str, Any]:
    """``summary`` through JSON: numpy values become plain, NaN and inf become null.

    Parameters
    ----------
    summary : dict

    Returns
    -------
    dict
    """
    return json.loads(json.dumps(summary, default=json_default, allow_nan=True),
                      parse_constant=lambda c: None)




def path_violations(traj: Trajectory, envelope: FlightEnvelope) -> Violations:
    """The samples of a planned path outside the mission's area or inside a no-fly zone.

    Parameters
    ----------
    traj : Trajectory
        The path (its positions are taken as flown: a plan is flown by an ideal vehicle).
    envelope : FlightEnvelope
        The mission's own shapes (no navigation margin).

    Returns
    -------
    Violations
    """
    log = Violations()
    for t, state in zip(traj.t, traj.states, strict=True):
        hit = envelope.intrusion(state[:2])
        if hit is not None:
            log.add(hit[0], hit[1], float(t))
    return log
