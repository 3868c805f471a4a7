"""``plan``'s loop parts: the closed loop on the nominal model, the check of a candidate
trajectory, the offline phase (one optimisation over the whole mission from the receding
result) and its replay into the log."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.envelope import LIMIT_TOL
from uavmission.core.trajectory import Trajectory
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.runner.loop import ClosedLoop, Progress
from uavmission.runner.pilots import DirectPilot, LoopCounts
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import BASE_COLUMNS, EventList, McapSink
from uavmission.util.signals import active_request
from uavmission.vehicles import DoubleIntegratorVehicle

CSV_HEADER = BASE_COLUMNS


def nominal_loop(problem: CoverageProblem, planner: CoveragePlanner, sinks: list[Any], *,
                 counts: LoopCounts, grid: CoverageGrid | None = None,
                 progress: Progress | None = None) -> ClosedLoop:
    """The closed loop of ``plan``: the planner on the nominal double integrator (2.29).

    Parameters
    ----------
    problem : CoverageProblem
        The mission's numbers.
    planner : CoveragePlanner
        Reset for ``problem`` already.
    sinks : list
        The loop's outputs.
    counts : LoopCounts
        Counters (shared with the pilot).
    grid : CoverageGrid, optional
        The metric's grid (fresh); made from ``problem`` when not given.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    ClosedLoop
    """
    env = problem.envelope
    if grid is None:
        grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                            problem.radius)
    sinks = list(sinks)
    loop = ClosedLoop(
        pilot=DirectPilot(planner, env, counts, lambda *e: loop.emit(*e)),
        vehicle=DoubleIntegratorVehicle(problem.start, problem.sample_time, 0.0, None),
        grid=grid, envelope=env, steps=problem.steps, counts=counts, sinks=sinks,
        progress=progress)
    return loop


def trajectory_violations(traj: Trajectory, problem: CoverageProblem) -> list[str]:
    """Every way ``traj`` breaks the model (2.29), the limits or the geometry.

    The check applied to an offline result before it may replace the receding one.

    Parameters
    ----------
    traj : Trajectory
        A candidate trajectory.
    problem : CoverageProblem
        The mission's numbers.

    Returns
    -------
    list of str
        Empty when there is none.
    """
    out: list[str] = []
    A, B = double_integrator(problem.sample_time)
    X, U = traj.states, traj.controls
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        return ["non-finite values"]
    if len(X) > 1:
        resid = X[1:] - (X[:-1] @ A.T + U[:-1] @ B.T)
        scale = 1.0 + float(np.max(np.abs(X)))
        if float(np.max(np.abs(resid))) > 1e-7 * scale:
            out.append(f"dynamics residual {float(np.max(np.abs(resid))):.3g}")
    if float(np.max(np.hypot(*U.T))) > problem.max_accel * (1 + LIMIT_TOL):
        out.append("acceleration above a_max")
    if float(np.max(np.hypot(*X[:, 2:].T))) > problem.max_speed * (1 + LIMIT_TOL):
        out.append("speed above v_max")
    env = problem.envelope
    bad = [k for k, p in enumerate(X[:, :2]) if env.position_ok(p) is not None]
    if bad:
        out.append(f"{len(bad)} positions outside the area or inside a no-fly zone")
    return out


def trajectory_csv(traj: Trajectory) -> str:
    """The CSV text of a plan: header ``t,x,y,vx,vy,ax,ay,coverage``, floats at repr
    precision.

    Parameters
    ----------
    traj : Trajectory

    Returns
    -------
    str
    """
    lines = [",".join(CSV_HEADER)]
    data = np.column_stack([traj.t, traj.states, traj.controls, traj.coverage])
    lines += [",".join(repr(float(v)) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def replay(rec: Any, traj: Trajectory, problem: CoverageProblem, counts: LoopCounts,
            events: EventList, offline: dict[str, Any] | None, horizon: int) -> None:
    """Log the kept trajectory row by row (offline mode), horizons cut from it.

    Parameters
    ----------
    rec : RunRecorder or None
        The open log (nothing is done without one).
    traj : Trajectory
        The trajectory kept.
    problem : CoverageProblem
        The mission's numbers (the metric's grid).
    counts : LoopCounts
        The receding loop's counters (its solve times are logged when it was kept).
    events : EventList
        The events to log after the rows.
    offline : dict or None
        The offline phase's figures (which trajectory was kept).
    horizon : int
        Samples of the trajectory shown as each row's horizon.
    """
    if rec is None:
        return
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(traj.positions[0])
    sink = McapSink(rec, grid)
    kept_offline = offline is not None and offline.get("kept") == "offline"
    status = "offline" if kept_offline else "receding"
    n = len(traj) - 1
    for k in range(n):
        solve_s = float("nan")
        if not kept_offline and k < len(counts.solve_ms):
            solve_s = counts.solve_ms[k] / 1000.0
        res = StepResult(traj.controls[k], traj.states[k: k + horizon + 1], status=status,
                         solve_time_s=solve_s)
        grid.add(traj.positions[k + 1])
        sink.step(StepRecord(k, float(traj.t[k]), traj.states[k], traj.controls[k],
                             float(traj.coverage[k]), res, res.predicted))
    for t, level, message in events.events:
        sink.event(t, level, message)
    sink.step(StepRecord(n, float(traj.t[n]), traj.states[n], np.zeros(2),
                         float(traj.coverage[n]), final=True))


def offline_phase(problem: CoverageProblem, settings: PlannerSettings, warm: Trajectory,
             counts: LoopCounts, events: EventList, progress: Progress | None = None
             ) -> tuple[Trajectory, dict[str, Any]]:
    """Optimise the whole mission from the receding result; keep the better trajectory.

    ``progress(done, total)`` continues the receding loop's count: K steps done of 2K, the
    optimiser's fraction f of its work then shown as K + f K.

    Parameters
    ----------
    problem : CoverageProblem
        The mission's numbers.
    settings : PlannerSettings
        The planner settings (the optimiser's weights).
    warm : Trajectory
        The receding result, the warm start.
    counts : LoopCounts
        The loop's counters (unused here; kept for the replay).
    events : EventList
        Where the phase's outcome is logged.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    tuple
        (the trajectory kept, the phase's figures).
    """
    from uavmission.planners.offline import optimise_offline

    K = problem.steps

    def report(fraction: float) -> None:
        if progress is not None:
            f = min(max(float(fraction), 0.0), 1.0)
            progress(K + int(round(f * K)), 2 * K)

    t0 = time.perf_counter()
    error = ""
    try:
        res = optimise_offline(problem, warm, settings, progress=report)
    except Exception as exc:  # the receding result stands; say why there is no other
        res = None
        error = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    req = active_request()
    if req is not None:
        req.check()  # interrupted inside the solver: the receding result stands
    t_end = float(warm.t[-1])
    if res is None:
        info: dict[str, Any] = {"status": f"failed: {error}", "solve_time_s": wall,
                                "kept": "receding", "improved": False,
                                "coverage_warm": float(warm.coverage[-1])}
        info["message"] = f"offline optimisation failed ({error}); kept the receding trajectory"
        events.event(t_end, "error", info["message"])
        return warm, info
    cand = getattr(res, "trajectory", None)
    info = {"status": str(getattr(res, "status", "unknown")),
            "solve_time_s": float(getattr(res, "solve_time_s", wall)),
            "coverage_warm": float(warm.coverage[-1]),
            "improved": bool(getattr(res, "improved", False))}
    reported = getattr(res, "coverage_optimised", None)
    if reported is not None and np.isfinite(reported):
        info["coverage_optimised"] = float(reported)
    problems = trajectory_violations(cand, problem) if cand is not None else ["no trajectory"]
    chosen = warm
    if getattr(res, "kept", None) == "warm":
        pass  # the optimiser found nothing better itself
    elif problems:
        info["rejected"] = "; ".join(problems)
    elif len(cand) == len(warm):
        # Score both with the run's own metric so the comparison is like for like.
        grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                            problem.radius)
        H = grid.add_path(cand.positions)
        cand = Trajectory(warm.t.copy(), cand.states.copy(),
                          np.vstack([cand.controls[:-1], np.zeros((1, 2))]), H)
        info["coverage_optimised"] = float(H[-1])
        # kept when it covers more on average and no less at the end (never worse)
        if np.mean(H) > np.mean(warm.coverage) and H[-1] >= warm.coverage[-1]:
            chosen = cand
    else:
        info["rejected"] = f"{len(cand)} rows, expected {len(warm)}"
    info["kept"] = "offline" if chosen is cand else "receding"
    info["improved"] = info["kept"] == "offline"
    info["message"] = (
        f"offline optimisation ({info['status']}, {info['solve_time_s']:.2f} s): "
        f"H(T) {info['coverage_warm']:.4f} -> {info.get('coverage_optimised', float('nan')):.4f}"
        f", kept the {info['kept']} trajectory"
        + (f" (offline result rejected: {info['rejected']})" if "rejected" in info else ""))
    events.event(t_end, "info", info["message"])
    return chosen, info
