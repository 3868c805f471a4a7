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
from uavmission.core.bound import coverage_bound_mean
from uavmission.core.envelope import FlightEnvelope
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners import PLANNER_KINDS, make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem
from uavmission.planners.problem import keep_in_problem, mission_envelope
from uavmission.runner.loop import Progress
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.planning import (  # noqa: F401 - the library's names for them
    CSV_HEADER,
    nominal_loop,
    offline_phase,
    replay,
    trajectory_csv,
    trajectory_violations,
)
from uavmission.runner.sinks import EventList, McapSink, RecordList
from uavmission.runner.summary import path_violations

MODES = ("receding", "offline")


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
    settings, mission_problem = _settings(loaded.mission, mode, planner_kind, duration,
                                          horizon, start)
    # a mission that names its navigation profile is planned inside its margin (k·σ_h)
    sim = getattr(loaded.mission, "simulation", None)
    margin = sim.gps.margin() if sim is not None else 0.0
    problem = keep_in_problem(mission_problem, margin)
    if getattr(loaded.mission, "fleet", None) is not None and planner is None:
        from uavmission.api.fleet import run_fleet_plan  # several vehicles (issue #18)

        return run_fleet_plan(loaded, outdir, settings=settings, mission_problem=mission_problem,
                              problem=problem, mode=mode, start=start, progress=progress,
                              record=record, remaining_period=remaining_period, force=force)
    label = settings.kind if planner is None else str(getattr(planner, "name", settings.kind))
    writer = RunWriter(loaded, outdir, problem=mission_problem, record=record, force=force,
                       remaining_period=remaining_period, metadata={
                           "planner": label, "mode": mode,
                           "settings": json.dumps(_settings_dump(settings, problem))})
    writer.open()
    state = _PlanState(problem, settings, mode, planner or make_planner(settings), progress,
                       judge=mission_envelope(mission_problem, loaded.mission), margin=margin)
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
                 planner: CoveragePlanner, progress: Progress | None, *,
                 judge: FlightEnvelope, margin: float) -> None:
        self.problem, self.settings, self.mode, self.planner = problem, settings, mode, planner
        self.judge, self.margin = judge, margin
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
            self.kept, self.offline_info = offline_phase(self.problem, self.settings,
                                                    self.records.trajectory(), self.counts,
                                                    self.events, self.progress)

    def final(self) -> Trajectory:
        return self.kept if self.kept is not None else self.records.trajectory()

    def replay(self, writer: RunWriter) -> None:
        if self.mode == "offline":  # the log holds the kept trajectory, written last
            replay(writer.open_log(), self.final(), self.problem, self.counts, self.events,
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
        summary["navigation_margin_m"] = self.margin
        found = path_violations(final, self.judge).figures()
        found.pop("altitude")  # a plan has no altitude profile: it is flown at `altitude`
        summary["violations"] = found
        # how close to the physical limit: no planner can beat the bound (core.bound)
        bound = coverage_bound_mean(self.problem)
        summary["coverage_bound_mean"] = bound
        summary["coverage_efficiency"] = summary["coverage_mean"] / bound if bound > 0 else None
        if self.offline_info is not None:
            summary["offline"] = {k: v for k, v in self.offline_info.items() if k != "message"}
        return trajectory_csv(final), clean_json(summary)


__all__ = ["MCAP_NAME", "MODES", "PlanPaths", "PlanRun", "nominal_loop", "run_plan",
           "trajectory_csv", "trajectory_violations"]
