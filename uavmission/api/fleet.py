"""``plan`` for a mission with a ``fleet``: the distributed MPC (or a fleet baseline) in
closed loop on the nominal model, written as one run folder.

trajectory.csv gains a ``vehicle`` column: one row per vehicle per sample (and a closing
row per vehicle), its ``coverage`` the fleet's H_k at that sample (the same on every
vehicle's row). summary.json has the usual fields for the fleet (coverage of the fleet,
solve times of all vehicles), a ``fleet`` section (separation kept, flown and predicted,
comms, coordination, auctions) and one entry per vehicle (coverage contribution,
distance flown, least distance to another vehicle, solve times). run.mcap has the
fleet's ``/metrics`` and per-vehicle ``/uav/<name>/pose`` and ``/plan/<name>/horizon``.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from uavmission.api.run import RunWriter, base_summary, clean_json, quantiles
from uavmission.config.fleet import fleet_members
from uavmission.config.loader import LoadedMission
from uavmission.config.planner import PlannerSettings
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners.base import CoverageProblem
from uavmission.planners.fleet import FleetPlanner
from uavmission.runner.fleet import FleetLoop
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.sinks import BASE_COLUMNS

FLEET_COLUMNS = ("vehicle", *BASE_COLUMNS)


def fleet_planner(mission: Any, settings: PlannerSettings, *,
                  coordination: str | None = None, loss: float | None = None
                  ) -> FleetPlanner:
    """The mission's fleet planner (``coordination`` and ``loss`` override the file's).

    Parameters
    ----------
    mission : Mission
        A validated mission with a ``fleet`` section.
    settings : PlannerSettings
        The planner settings after the overrides.
    coordination : str, optional
        ``gauss-seidel`` or ``jacobi``.
    loss : float, optional
        Probability that a plan message is lost.

    Returns
    -------
    FleetPlanner
    """
    f = mission.fleet
    return FleetPlanner(settings, fleet_members(mission), separation=f.separation,
                        coordination=coordination or f.coordination,
                        comms_period=f.comms.period,
                        comms_loss=f.comms.loss if loss is None else loss,
                        comms_seed=f.comms.seed)


def fleet_csv(names: list[str], trajectories: list[Trajectory]) -> str:
    """trajectory.csv of a fleet: header ``vehicle,t,x,y,vx,vy,ax,ay,coverage``, the
    vehicles' rows of one sample together, in priority order.

    Parameters
    ----------
    names : list of str
        Vehicle names.
    trajectories : list of Trajectory
        Each vehicle's rows (same length).

    Returns
    -------
    str
    """
    lines = [",".join(FLEET_COLUMNS)]
    data = [np.column_stack([tr.t, tr.states, tr.controls, tr.coverage])
            for tr in trajectories]
    for k in range(min(len(d) for d in data)):
        for name, d in zip(names, data, strict=True):
            lines.append(name + "," + ",".join(repr(float(v)) for v in d[k]))
    return "\n".join(lines) + "\n"


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class FleetRun:
    """The parts of one fleet ``plan`` run and its summary.

    Parameters
    ----------
    loaded : LoadedMission
        The mission.
    problem : CoverageProblem
        Its numbers (as the planners see them).
    settings : PlannerSettings
        The planner settings.
    fleet : FleetPlanner
        The fleet's planners.
    progress : callable, optional
        ``progress(done, total)``.
    """

    def __init__(self, loaded: LoadedMission, problem: CoverageProblem,
                 settings: PlannerSettings, fleet: FleetPlanner, progress: Any = None) -> None:
        self.loaded, self.problem, self.settings, self.fleet = loaded, problem, settings, fleet
        self.loop = FleetLoop(fleet, problem, separation=fleet.separation, progress=progress)
        self.setup_s = 0.0

    def setup(self) -> None:
        """Build the vehicles' planners (timed)."""
        t0 = time.perf_counter()
        self.fleet.reset(self.problem)
        self.setup_s = time.perf_counter() - t0

    def trajectories(self) -> list[Trajectory]:
        """Each vehicle's rows.

        Returns
        -------
        list of Trajectory
        """
        return [r.trajectory() for r in self.loop.records]

    def summarise(self, reason: str, writer: RunWriter, label: str, mode: str
                  ) -> tuple[str, dict[str, Any]]:
        """(trajectory.csv text, summary) of the run.

        Parameters
        ----------
        reason : str
            Why the run stopped.
        writer : RunWriter
            The run folder (wall time, recording).
        label : str
            The planner's name.
        mode : str
            The mode (``receding``).

        Returns
        -------
        tuple
        """
        loop, fleet = self.loop, self.fleet
        trajs = self.trajectories()
        counts = LoopCounts()
        for c in loop.counts:
            counts.solver_failures += c.solver_failures
            counts.limit_fallbacks += c.limit_fallbacks
            counts.unsafe_steps += c.unsafe_steps
            counts.solve_ms += c.solve_ms
        summary = base_summary(self.loaded, mode=mode, planner=label, reason=reason,
                               traj=trajs[0], duration=self.problem.duration, counts=counts,
                               planned_steps=self.problem.steps, wall_s=writer.wall_s(),
                               timing=True, recorded=writer.record)
        summary["max_speed_used"] = max(float(np.max(np.hypot(*t.states[:, 2:].T)))
                                        for t in trajs)
        summary["max_accel_used"] = max(float(np.max(np.hypot(*t.controls.T))) for t in trajs)
        summary["setup_s"] = self.setup_s
        sep = loop.sep
        comms = getattr(fleet, "comms", None)
        summary["fleet"] = {
            "vehicles": len(fleet.members),
            "separation": fleet.separation,
            "coordination": fleet.coordination,
            "min_separation_flown": _finite(sep.flown),
            "min_separation_segments": _finite(sep.segments),
            "min_separation_predicted": _finite(sep.predicted),
            "separation_violations": sep.violations,
            "predicted_separation_violations": sep.predicted_violations,
            "comms": {"period": fleet.comms_period, "loss": fleet.comms_loss,
                      "seed": fleet.comms_seed,
                      "messages": 0 if comms is None else comms.sent,
                      "lost": 0 if comms is None else comms.lost},
            "auctions": fleet.auctions,
            "conflict_resolves": fleet.conflict_resolves,
        }
        summary["vehicles"] = [{
            "name": m.name,
            "start": [float(v) for v in m.start],
            "max_speed": m.max_speed, "max_accel": m.max_accel,
            "footprint_radius": m.radius, "altitude": m.altitude,
            "coverage_contribution": loop.coverage_grid.contribution[i],
            "distance_m": loop.distance[i],
            "min_separation_m": _finite(sep.per_vehicle[i]),
            "solve_time_ms": quantiles(loop.counts[i].solve_ms),
            "solver_failures": loop.counts[i].solver_failures,
            "limit_fallbacks": loop.counts[i].limit_fallbacks,
        } for i, m in enumerate(fleet.members)]
        summary["settings"] = {
            "planner": self.settings.model_dump(mode="json", by_alias=True),
            "sample_time": self.problem.sample_time, "duration": self.problem.duration,
            "horizon": int(self.settings.horizon), "cell_size": self.problem.cell_size,
            "bounds": list(self.problem.bounds)}
        return fleet_csv(loop.names, trajs), clean_json(summary)


def check_fleet_options(mode: str, start: Any) -> None:
    """Refuse what a fleet run does not support yet.

    Parameters
    ----------
    mode : str
        The plan mode.
    start : object
        The ``--start`` override.

    Raises
    ------
    InputError
        Offline mode or a start override.
    """
    if mode != "receding":
        raise InputError(Problem("<options>", "a fleet is planned in receding mode only "
                                 f"(got {mode!r})", "mode"))
    if start is not None:
        raise InputError(Problem("<options>", "a fleet mission takes its starts from "
                                 "fleet.vehicles; --start is not supported", "start"))


def fleet_metadata(label: str, mode: str, settings: PlannerSettings, fleet: FleetPlanner
                   ) -> dict[str, str]:
    """The log's metadata of a fleet run.

    Parameters
    ----------
    label : str
        Planner name.
    mode : str
        Mode.
    settings : PlannerSettings
        Planner settings.
    fleet : FleetPlanner
        The fleet.

    Returns
    -------
    dict of str
    """
    return {"planner": label, "mode": mode,
            "settings": json.dumps({"planner": settings.model_dump(mode="json",
                                                                   by_alias=True)}),
            "fleet": json.dumps({"vehicles": [m.name for m in fleet.members],
                                 "separation": fleet.separation,
                                 "coordination": fleet.coordination})}


__all__ = ["FLEET_COLUMNS", "FleetRun", "check_fleet_options", "fleet_csv", "fleet_metadata",
           "fleet_planner"]


def run_fleet_plan(loaded: LoadedMission, outdir: Any, *, settings: PlannerSettings,
                   mission_problem: CoverageProblem, problem: CoverageProblem, mode: str,
                   start: Any, progress: Any, record: bool, remaining_period: float,
                   force: bool) -> Any:
    """The fleet branch of :func:`uavmission.api.plan.run_plan` (same arguments, resolved).

    Parameters
    ----------
    loaded : LoadedMission
        The mission (with ``fleet``).
    outdir : str or pathlib.Path
        The run folder.
    settings : PlannerSettings
        Planner settings after the overrides.
    mission_problem : CoverageProblem
        The mission's numbers.
    problem : CoverageProblem
        The numbers the planners see (inside the navigation margin).
    mode : str
        Must be ``receding``.
    start : object
        Must be None.
    progress : callable or None
        ``progress(done, total)``.
    record : bool
        Write run.mcap.
    remaining_period : float
        Seconds between remaining-map snapshots.
    force : bool
        Replace a non-empty OUTDIR that is not a run folder.

    Returns
    -------
    PlanRun
    """
    from uavmission.api.plan import MCAP_NAME, SUMMARY_NAME, TRAJECTORY_NAME, PlanPaths, PlanRun
    from uavmission.runner.fleet import FleetMcapSink

    check_fleet_options(mode, start)
    fleet = fleet_planner(loaded.mission, settings)
    label = f"fleet-{settings.kind}"
    run = FleetRun(loaded, problem, settings, fleet, progress)
    writer = RunWriter(loaded, outdir, problem=mission_problem, record=record, force=force,
                       remaining_period=remaining_period,
                       metadata=fleet_metadata(label, mode, settings, fleet))
    writer.open()
    members = fleet.members

    def sink(rec: Any) -> Any:
        return FleetMcapSink(rec, run.loop.grid, [m.name for m in members],
                             [m.radius for m in members], [m.altitude for m in members])

    reason, failure = writer.execute(run.loop, lambda why: run.summarise(why, writer, label,
                                                                         mode),
                                     setup=run.setup, mcap=sink)
    out = writer.out
    paths = PlanPaths(out, out / TRAJECTORY_NAME, out / SUMMARY_NAME, out / "mission.yaml",
                      out / MCAP_NAME if writer.record else None)
    trajs = run.trajectories()
    writer.raise_failure(f"planner {label!r}", len(trajs[0]) - 1, problem.steps, failure)
    summary = writer.summary
    return PlanRun(trajs[0], summary, paths, interrupted=summary["status"] == "interrupted",
                   stop_reason=reason)
