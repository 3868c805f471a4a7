"""The ``plan`` use case: run a coverage planner in closed loop and write a run folder.

Closed loop on the nominal model (the thesis' simulations, 2.5): for k = 0 .. K−1,
K = T / Ts, the planner returns u_k from x_k and the state advances by the ZOH double
integrator x_{k+1} = A x_k + B u_k (2.29).  Before a control is applied it is checked
against the mission's flight envelope — finite, ‖u_k‖ ≤ a_max, ‖v_{k+1}‖ ≤ v_max, the
next position inside the area and outside every no-fly zone; a control that fails is
replaced by braking within a_max, counted (``limit_fallbacks``) and logged, so no
violation reaches the output.  The metric H_k (2.20) is kept incrementally on the
mission's grid.  The loop is :class:`~uavmission.runner.loop.ClosedLoop` with a
:class:`~uavmission.runner.pilots.DirectPilot`.

``mode="offline"`` then optimises the whole mission as one trajectory warm-started from
the receding-horizon result and keeps the better of the two.

Ctrl-C, SIGTERM and SIGHUP stop the loop cleanly: what was planned so far is written, the
summary says ``interrupted`` and the log is closed with the reason.  An exception inside
a planner is handled the same way and then raised as ``RunError``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.problem import check_overrides, coverage_problem
from uavmission.api.run import (
    MCAP_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    RunWriter,
    base_summary,
    clean_json,
)
from uavmission.config.limits import check_cli_limits, check_setup_cost
from uavmission.config.loader import LoadedMission
from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.envelope import LIMIT_TOL
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners import PLANNER_KINDS, make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.runner.loop import ClosedLoop, Progress
from uavmission.runner.pilots import DirectPilot, LoopCounts
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import BASE_COLUMNS, EventList, McapSink, RecordList
from uavmission.util.signals import active_request
from uavmission.vehicles import DoubleIntegratorVehicle

MODES = ("receding", "offline")
CSV_HEADER = BASE_COLUMNS


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PlanPaths:
    """Files of a run folder.

    Parameters
    ----------
    outdir : pathlib.Path
        The run folder.
    trajectory : pathlib.Path
        trajectory.csv.
    summary : pathlib.Path
        summary.json.
    mission : pathlib.Path
        mission.yaml, the mission file byte for byte.
    mcap : pathlib.Path or None
        run.mcap (None when recording was off).
    """

    outdir: Path
    trajectory: Path
    summary: Path
    mission: Path
    mcap: Path | None


@dataclass(frozen=True)
class PlanRun:
    """What :func:`run_plan` produced.

    Parameters
    ----------
    trajectory : Trajectory
        The rows of trajectory.csv.
    summary : dict
        summary.json's content.
    paths : PlanPaths
        The files.
    interrupted : bool
        Stopped by a signal.
    stop_reason : str
        Why it stopped (``completed`` when it did not).
    """

    trajectory: Trajectory
    summary: dict[str, Any]
    paths: PlanPaths
    interrupted: bool = False
    stop_reason: str = "completed"


# ----------------------------------------------------------------------------- checks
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
    force: bool = False,
) -> PlanRun:
    """Plan ``loaded``'s mission in closed loop and write the run folder ``outdir``.

    Parameters
    ----------
    loaded : LoadedMission
        The validated mission.
    outdir : str or pathlib.Path
        The run folder to write.
    mode : str
        ``receding`` or ``offline`` (then the whole mission optimised from it).
    planner_kind : str, optional
        Overrides the mission's ``planner.kind``.
    duration : float, optional
        Overrides T (s).
    horizon : int, optional
        Overrides N (steps).
    start : tuple or numpy.ndarray, optional
        Overrides the start ([x, y] at rest).
    progress : callable, optional
        ``progress(done, total)`` after every step.
    record : bool
        Write run.mcap.
    remaining_period : float
        Simulation time between remaining-map snapshots in run.mcap (s).
    planner : CoveragePlanner, optional
        A ready planner object in place of the one ``make_planner`` would build.
    force : bool
        Replace ``outdir`` even if it is a non-empty folder that is not a run folder.

    Returns
    -------
    PlanRun

    Raises
    ------
    InputError
        Bad options.
    RunError
        The planner failed (after everything up to that point was saved).
    """
    settings, problem = _settings(loaded.mission, mode, planner_kind, duration, horizon, start)
    label = settings.kind if planner is None else str(getattr(planner, "name", settings.kind))
    writer = RunWriter(loaded, outdir, problem=problem, record=record, force=force,
                       remaining_period=remaining_period, metadata={
                           "planner": label, "mode": mode,
                           "settings": json.dumps(_settings_dump(settings, problem))})
    writer.open()
    state = _PlanState(problem, settings, mode, planner or make_planner(settings), progress)
    reason, failure = writer.execute(
        state.loop, lambda why: state.summarise(loaded, label, why, writer),
        setup=state.setup, after=state.offline, closing=lambda: state.replay(writer),
        mcap=(lambda rec: McapSink(rec, state.loop.grid)) if mode == "receding" else None)
    summary, final = writer.summary, state.final()
    out = writer.out
    paths = PlanPaths(out, out / TRAJECTORY_NAME, out / SUMMARY_NAME, out / "mission.yaml",
                      writer.mcap_path)
    writer.raise_failure(f"planner {label!r}", len(final) - 1, problem.steps, failure)
    return PlanRun(final, summary, paths, interrupted=summary["status"] == "interrupted",
                   stop_reason=reason)


def _settings(mission: Any, mode: str, planner_kind: str | None, duration: float | None,
              horizon: int | None, start: Any) -> tuple[PlannerSettings, CoverageProblem]:
    """The planner settings and the problem after the overrides, every limit checked."""
    _validate_choice(mode, MODES, "mode")
    kind = _validate_choice(planner_kind or mission.planner.kind, PLANNER_KINDS, "planner")
    check_cli_limits(duration=duration, horizon=horizon, sample_time=mission.planner.sample_time,
                     start=None if start is None else tuple(np.ravel(start)[:2]))
    T, N = check_overrides(mission, duration=duration, horizon=horizon)
    check_setup_cost(mission, horizon=horizon, duration=duration, planner_kind=kind, mode=mode)
    settings = mission.planner.model_copy(update={"kind": kind, "duration": T, "horizon": N})
    return settings, coverage_problem(mission, duration=T, horizon=N, start=start)


class _PlanState:
    """The parts of one ``plan`` run and its two phases (receding, then offline)."""

    def __init__(self, problem: CoverageProblem, settings: PlannerSettings, mode: str,
                 planner: CoveragePlanner, progress: Progress | None) -> None:
        self.problem, self.settings, self.mode, self.planner = problem, settings, mode, planner
        self.progress = progress
        self.counts = LoopCounts()
        self.records, self.events = RecordList(), EventList()
        self.setup_s = 0.0
        self.offline_info: dict[str, Any] | None = None
        self.kept: Trajectory | None = None
        loop_progress = progress
        if mode == "offline" and progress is not None:
            def loop_progress(done: int, total: int) -> None:  # one bar for both phases
                progress(done, 2 * total)
        self.loop = nominal_loop(problem, planner, [self.records, self.events],
                                 counts=self.counts, progress=loop_progress)

    def setup(self) -> None:
        t0 = time.perf_counter()
        self.planner.reset(self.problem)
        self.setup_s = time.perf_counter() - t0

    def offline(self) -> None:
        if self.mode == "offline":
            self.kept, self.offline_info = _offline(self.problem, self.settings,
                                                    self.records.trajectory(), self.counts,
                                                    self.events, self.progress)

    def final(self) -> Trajectory:
        return self.kept if self.kept is not None else self.records.trajectory()

    def replay(self, writer: RunWriter) -> None:
        if self.mode == "offline":  # the log holds the kept trajectory, written last
            _replay(writer.open_log(), self.final(), self.problem, self.counts, self.events,
                    self.offline_info, self.settings.horizon)

    def summarise(self, loaded: LoadedMission, label: str, reason: str, writer: RunWriter
                  ) -> tuple[str, dict[str, Any]]:
        final = self.final()
        summary = base_summary(loaded, mode=self.mode, planner=label, reason=reason,
                               traj=final, duration=self.problem.duration, counts=self.counts,
                               planned_steps=self.problem.steps, wall_s=writer.wall_s(),
                               timing=True, recorded=writer.record)
        summary["settings"] = _settings_dump(self.settings, self.problem)
        summary["setup_s"] = self.setup_s
        if self.offline_info is not None:
            summary["offline"] = {k: v for k, v in self.offline_info.items() if k != "message"}
        return trajectory_csv(final), clean_json(summary)


def _replay(rec: Any, traj: Trajectory, problem: CoverageProblem, counts: LoopCounts,
            events: EventList, offline: dict[str, Any] | None, horizon: int) -> None:
    """Log the kept trajectory row by row (offline mode), horizons cut from it."""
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


def _offline(problem: CoverageProblem, settings: PlannerSettings, warm: Trajectory,
             counts: LoopCounts, events: EventList, progress: Progress | None = None
             ) -> tuple[Trajectory, dict[str, Any]]:
    """Optimise the whole mission from the receding result; keep the better trajectory.

    ``progress(done, total)`` continues the receding loop's count: K steps done of 2K, the
    optimiser's fraction f of its work then shown as K + f K.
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
        + (f" (offline result rejected: {info['rejected']})" if "rejected" in info else ""))
    events.event(t_end, "info", info["message"])
    return chosen, info


__all__ = ["MCAP_NAME", "MODES", "PlanPaths", "PlanRun", "nominal_loop", "run_plan",
           "trajectory_csv", "trajectory_violations"]
