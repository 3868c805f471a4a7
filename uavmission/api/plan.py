"""The ``plan`` use case: run a coverage planner in closed loop and write a run folder.

Closed loop on the nominal model (the thesis' simulations, 2.5): for k = 0 .. K−1,
K = T / Ts, the planner returns u_k from x_k and the state advances by the ZOH double
integrator x_{k+1} = A x_k + B u_k (2.29).  Before a control is applied it is checked —
finite, ‖u_k‖ ≤ a_max, ‖v_{k+1}‖ ≤ v_max, the next position inside the area and outside
every no-fly zone; a control that fails is replaced by braking within a_max, counted
(``limit_fallbacks``) and logged, so no violation reaches the output.  The metric H_k
(2.20) is kept incrementally on the mission's grid.

``mode="offline"`` then optimises the whole mission as one trajectory warm-started from
the receding-horizon result and keeps the better of the two.

Outputs (all written atomically): OUTDIR/trajectory.csv, OUTDIR/summary.json,
OUTDIR/mission.yaml (the mission file byte for byte) and OUTDIR/run.mcap (the recorder).
Ctrl-C and SIGTERM stop the loop cleanly: what was planned so far is written, the
summary says ``interrupted: true`` and the log is closed with the reason.  An exception
inside a planner is handled the same way and then raised as ``RunError``.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.closed_loop import (
    LIMIT_TOL,
    MCAP_NAME,
    STOP,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    LoopRows,
    Progress,
    SafetyGuard,
    StepRecorder,
    coverage_figures,
    json_default,
    prepare_outdir,
    quantiles,
    run_closed_loop,
    signals_raise,
    step_metrics,
)
from uavmission.api.mission import MISSION_COPY_NAME, copy_mission
from uavmission.api.problem import check_overrides, coverage_problem
from uavmission.api.versions import package_versions
from uavmission.config.loader import LoadedMission
from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.planners import PLANNER_KINDS, make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem
from uavmission.recording import RunRecorder, Terminated, stop_reason
from uavmission.util.atomic import atomic_write_text

MODES = ("receding", "offline")
CSV_HEADER = ("t", "x", "y", "vx", "vy", "ax", "ay", "coverage")



# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PlanPaths:
    """Files of a run folder (``mcap`` is None when recording was off or unavailable)."""

    outdir: Path
    trajectory: Path
    summary: Path
    mission: Path
    mcap: Path | None


@dataclass(frozen=True)
class PlanRun:
    """What ``run_plan`` produced: the flown trajectory, the summary (as written to
    summary.json) and the files."""

    trajectory: Trajectory
    summary: dict[str, Any]
    paths: PlanPaths
    interrupted: bool = False
    stop_reason: str = "completed"


# ----------------------------------------------------------------------------- checks
def trajectory_violations(traj: Trajectory, problem: CoverageProblem) -> list[str]:
    """Every way ``traj`` breaks the model (2.29), the limits or the geometry (empty if
    none): the check applied to an offline result before it may replace the receding one.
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
    guard = SafetyGuard(problem)
    bad = [k for k, p in enumerate(X[:, :2]) if guard.position_ok(p) is not None]
    if bad:
        out.append(f"{len(bad)} positions outside the area or inside a no-fly zone")
    return out


def _coverage_of(problem: CoverageProblem, positions: np.ndarray) -> np.ndarray:
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    return grid.add_path(positions)


# ----------------------------------------------------------------------------- outputs
def _fmt(v: float) -> str:
    return repr(float(v))


def trajectory_csv(traj: Trajectory) -> str:
    """The CSV text: header ``t,x,y,vx,vy,ax,ay,coverage``, floats at repr precision."""
    lines = [",".join(CSV_HEADER)]
    data = np.column_stack([traj.t, traj.states, traj.controls, traj.coverage])
    lines += [",".join(_fmt(v) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def _settings_dump(settings: PlannerSettings, problem: CoverageProblem) -> dict[str, Any]:
    return {
        "planner": settings.model_dump(mode="json", by_alias=True),
        # λ as the NLP uses it (null "lambda" above means the formulation's default).
        "effective_lambda": float(getattr(settings, "effective_lambda", float("nan"))),
        "limits": {"max_speed": problem.max_speed, "max_accel": problem.max_accel},
        "radius": problem.radius,
        "sample_time": problem.sample_time,
        "duration": problem.duration,
        "horizon": int(settings.horizon),
        "start": [float(v) for v in problem.start],
        "cell_size": problem.cell_size,
        "bounds": list(problem.bounds),
    }


def _validate_choice(value: str, allowed: tuple[str, ...], name: str) -> str:
    if value not in allowed:
        raise InputError(Problem("<options>", f"must be one of {', '.join(allowed)}, got "
                                 f"{value!r}", name))
    return value


# ----------------------------------------------------------------------------- use case
def run_plan(
    loaded: LoadedMission,
    outdir: str | Path,
    *,
    mode: str = "receding",
    planner_kind: str | None = None,
    duration: float | None = None,
    horizon: int | None = None,
    start: tuple[float, float] | np.ndarray | None = None,
    progress: Progress | None = None,
    record: bool = True,
    remaining_period: float = 1.0,
    planner: CoveragePlanner | None = None,
) -> PlanRun:
    """Plan ``loaded``'s mission in closed loop and write the run folder ``outdir``.

    ``planner_kind``/``duration``/``horizon``/``start`` override the mission's planner
    section; ``planner`` injects a ready planner object (tests, other use cases) in
    place of the one ``make_planner`` would build.  ``progress(done, total)`` is called
    after every step.  ``remaining_period`` is the simulation-time period (s) of the
    remaining-map snapshots in run.mcap.

    Raises ``InputError`` for bad options, ``RunError`` when the planner fails (after
    saving everything up to that point).  Ctrl-C/SIGTERM do not raise: the result says
    ``interrupted=True``.
    """
    mission = loaded.mission
    _validate_choice(mode, MODES, "mode")
    kind = _validate_choice(planner_kind or mission.planner.kind, PLANNER_KINDS, "planner")
    label = kind if planner is None else str(getattr(planner, "name", kind))
    T, N = check_overrides(mission, duration=duration, horizon=horizon)
    if mode == "offline":
        try:
            from uavmission.planners.offline import optimise_offline  # noqa: F401
        except ImportError as exc:
            raise RunError(f"offline mode is not available: {exc}") from None
    settings = mission.planner.model_copy(update={"kind": kind, "duration": T, "horizon": N})
    problem = coverage_problem(mission, duration=T, horizon=N, start=start)
    out = Path(outdir)
    prepare_outdir(out)
    mission_copy = copy_mission(loaded, out)
    wall0 = time.perf_counter()

    K = problem.steps
    loop = LoopRows(problem, np.zeros((K + 1, 4)), np.zeros((K + 1, 2)), np.zeros(K + 1))
    loop.states[0] = problem.start
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(problem.start[:2])
    loop.coverage[0] = grid.covered_mass

    origin = None
    if mission.origin is not None:
        origin = (mission.origin.lat, mission.origin.lon, mission.origin.alt)
    raw_rec = None
    mcap_path = out / MCAP_NAME if record and RunRecorder is not None else None
    # In offline mode the log holds the trajectory that is kept, written at the end.
    live = mode == "receding"
    metadata = {
        "planner": label,
        "mode": mode,
        "settings": json.dumps(_settings_dump(settings, problem)),
    }

    def open_recorder() -> Any:
        if mcap_path is None:
            return None
        return RunRecorder(
            mcap_path,
            mission_text=loaded.text,
            mission_name=mission.name,
            metadata=metadata,
            problem=problem,
            origin=origin,
            altitude=float(mission.vehicle.altitude),
            remaining_period=remaining_period,
        )

    reason = "completed"
    record_error: str | None = None
    failure: BaseException | None = None
    setup_s = 0.0
    offline_info: dict[str, Any] | None = None
    final = None
    with signals_raise():
        try:
            raw_rec = open_recorder() if live else None
            rec = StepRecorder(raw_rec, remaining_period)
            try:
                t_setup = time.perf_counter()
                plan_obj = planner if planner is not None else make_planner(settings)
                plan_obj.reset(problem)
                setup_s = time.perf_counter() - t_setup
                loop_progress = progress
                if mode == "offline" and progress is not None:
                    # One bar for both phases: the loop is the first half.
                    def loop_progress(done: int, total: int) -> None:
                        progress(done, 2 * total)

                run_closed_loop(problem, plan_obj, grid, rec, loop_progress, loop)
                final = loop.trajectory()
                if mode == "offline":
                    final, offline_info = _offline(problem, settings, final, loop, progress)
            except (KeyboardInterrupt, Terminated) as exc:
                reason = stop_reason(exc)
                STOP.clear()
            except Exception as exc:  # a planner (or solver) failure: save, then raise
                reason = stop_reason(exc)
                failure = exc
            if final is None:
                final = loop.trajectory()
            try:
                if live:
                    # The recorder's own count: a signal between log_step and the
                    # bookkeeping below it must not log a row twice.
                    logged = getattr(raw_rec, "steps", loop.logged)
                    rec.finish(final, logged, grid, reason)
                else:
                    raw_rec = open_recorder()
                    rec = StepRecorder(raw_rec, remaining_period)
                    replay_grid = _replay(rec, final, problem, loop, offline_info,
                                          settings.horizon)
                    rec.finish(final, len(final) - 1, replay_grid, reason)
            except Exception as exc:  # the log failed: still write the CSV and summary
                record_error = f"{type(exc).__name__}: {exc}"
                if raw_rec is not None:
                    with contextlib.suppress(Exception):
                        raw_rec.close(reason=f"failed: {record_error}")
        except (KeyboardInterrupt, Terminated) as exc:
            # A second interrupt while saving: still close the log, then write the files.
            reason = stop_reason(exc)
            if raw_rec is not None:
                with contextlib.suppress(Exception):
                    raw_rec.close(reason=reason)
            if final is None:
                final = loop.trajectory()
        wall_s = time.perf_counter() - wall0

        summary = _summary(
            loaded, mode, label, settings, problem, final, loop, offline_info,
            reason=reason, wall_s=wall_s, setup_s=setup_s,
            mcap=mcap_path, outdir=out,
        )
        if record_error is not None:
            summary["recording_error"] = record_error
        traj_path = out / TRAJECTORY_NAME
        summary_path = out / SUMMARY_NAME
        atomic_write_text(traj_path, trajectory_csv(final))
        atomic_write_text(summary_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")

    paths = PlanPaths(out, traj_path, summary_path, mission_copy, mcap_path)
    if failure is not None:
        raise RunError(
            f"planner {label!r} failed after {loop.n - 1} of {K} steps: "
            f"{type(failure).__name__}: {failure} (partial run saved in {out})"
        ) from failure
    if record_error is not None:
        raise RunError(f"the run was planned and saved in {out}, but its log {mcap_path} "
                       f"could not be written: {record_error}")
    return PlanRun(final, summary, paths, interrupted=reason != "completed", stop_reason=reason)


def _replay(rec: StepRecorder, traj: Trajectory, problem: CoverageProblem, loop: LoopRows,
            offline: dict[str, Any] | None, horizon: int) -> CoverageGrid:
    """Log the kept trajectory row by row (offline mode), horizons cut from it; returns
    the metric grid after the trajectory."""
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(traj.positions[0])
    if rec.rec is None:
        return grid
    kept_offline = offline is not None and offline.get("kept") == "offline"
    for k in range(len(traj) - 1):
        x, u = traj.states[k], traj.controls[k]
        pred = traj.states[k : k + horizon + 1]
        metrics = step_metrics(None, traj.coverage[k], x, u, False)
        metrics["status"] = "offline" if kept_offline else "receding"
        if not kept_offline and k < len(loop.solve_ms):
            metrics["solve_time_ms"] = loop.solve_ms[k]
        rec.step(float(traj.t[k]), x, u, pred, metrics, grid)
        grid.add(traj.positions[k + 1])
    for t, level, message in loop.events:
        rec.event(t, level, message)
    grid.add(traj.positions[-1])
    return grid


def _offline(problem: CoverageProblem, settings: PlannerSettings, warm: Trajectory,
             loop: LoopRows, progress: Progress | None = None
             ) -> tuple[Trajectory, dict[str, Any]]:
    """Optimise the whole mission from the receding result; keep the better trajectory.

    ``progress(done, total)`` continues the receding loop's count: K steps done of 2K, the
    optimiser's fraction f of its work then shown as K + f K.
    """
    K = problem.steps

    def report(fraction: float) -> None:
        if progress is not None:
            f = min(max(float(fraction), 0.0), 1.0)
            progress(K + int(round(f * K)), 2 * K)

    from uavmission.planners.offline import optimise_offline

    t0 = time.perf_counter()
    try:
        res = optimise_offline(problem, warm, settings, progress=report)
    except Exception as exc:  # the receding result stands; say why there is no other
        res = None
        error = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    STOP.check()  # interrupted inside the solver: the receding result stands
    if res is None:
        info = {"status": f"failed: {error}", "solve_time_s": wall, "kept": "receding",
                "improved": False, "coverage_warm": float(warm.coverage[-1])}
        info["message"] = f"offline optimisation failed ({error}); kept the receding trajectory"
        loop.events.append((float(warm.t[-1]), "error", info["message"]))
        return warm, info
    cand = getattr(res, "trajectory", None)
    info: dict[str, Any] = {
        "status": str(getattr(res, "status", "unknown")),
        "solve_time_s": float(getattr(res, "solve_time_s", wall)),
        "coverage_warm": float(warm.coverage[-1]),
        "improved": bool(getattr(res, "improved", False)),
    }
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
        H = _coverage_of(problem, cand.positions)
        cand = Trajectory(warm.t.copy(), cand.states.copy(),
                          np.vstack([cand.controls[:-1], np.zeros((1, 2))]), H)
        info["coverage_optimised"] = float(H[-1])
        if H[-1] > warm.coverage[-1]:
            chosen = cand
    else:
        info["rejected"] = f"{len(cand)} rows, expected {len(warm)}"
    info["kept"] = "offline" if chosen is cand else "receding"
    info["improved"] = info["kept"] == "offline"
    info["message"] = (
        f"offline optimisation ({info['status']}, {info['solve_time_s']:.2f} s): "
        f"H(T) {info['coverage_warm']:.4f} -> {info.get('coverage_optimised', float('nan')):.4f}"
        f", kept the {info['kept']} trajectory"
        + (f" (offline result rejected: {info['rejected']})" if "rejected" in info else "")
    )
    loop.events.append((float(warm.t[-1]), "info", info["message"]))
    return chosen, info


def _summary(
    loaded: LoadedMission, mode: str, kind: str, settings: PlannerSettings,
    problem: CoverageProblem, traj: Trajectory, loop: LoopRows,
    offline: dict[str, Any] | None, *, reason: str, wall_s: float, setup_s: float,
    mcap: Path | None, outdir: Path,
) -> dict[str, Any]:
    speeds = np.hypot(*traj.states[:, 2:].T)
    accels = np.hypot(*traj.controls.T)
    summary: dict[str, Any] = {
        "mission": loaded.mission.name,
        "mission_file": str(loaded.path),
        "mode": mode,
        "planner": kind,
        "status": _status(reason),
        "interrupted": reason != "completed",
        "stop_reason": reason,
        "settings": _settings_dump(settings, problem),
        "coverage_final": float(traj.coverage[-1]),
        **coverage_figures(traj, problem.duration),
        "solve_time_ms": quantiles(loop.solve_ms),
        "solver_failures": loop.failures,
        "limit_fallbacks": loop.fallbacks,
        "unsafe_steps": loop.unsafe,
        "max_speed_used": float(np.max(speeds)),
        "max_accel_used": float(np.max(accels)),
        "steps": len(traj) - 1,
        "planned_steps": problem.steps,
        "t_end": float(traj.t[-1]),
        "setup_s": setup_s,
        "wall_s": wall_s,
        "versions": package_versions(),
        "files": {
            "trajectory": str(outdir / TRAJECTORY_NAME),
            "summary": str(outdir / SUMMARY_NAME),
            "mission": str(outdir / MISSION_COPY_NAME),
            "mcap": None if mcap is None else str(mcap),
        },
    }
    if offline is not None:
        summary["offline"] = {k: v for k, v in offline.items() if k != "message"}
    return json.loads(json.dumps(summary, default=json_default, allow_nan=True),
                      parse_constant=lambda c: None)


def _status(reason: str) -> str:
    """completed, interrupted (Ctrl-C, SIGTERM) or failed (an exception)."""
    if reason == "completed":
        return "completed"
    return "interrupted" if reason.startswith(("interrupted", "terminated")) else "failed"


__all__ = [
    "MODES",
    "PlanPaths",
    "PlanRun",
    "coverage_figures",
    "run_plan",
    "trajectory_csv",
    "trajectory_violations",
]
