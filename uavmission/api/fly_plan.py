"""``simulate --from-plan FILE``: fly an exported mission file the way PX4's mission mode
does, and compare the coverage it achieves with the plan the file was made from.

The file's waypoints (WGS84) are placed back in the mission's local metres with its
``origin`` (:mod:`uavmission.exporters.geodesy`); :class:`~uavmission.runner.mission_mode.
MissionPilot` flies them on the mission's vehicle (``simulation.plant``, the quadrotor and
its PX4-like cascade by default) in the wind and navigation error ``simulate`` has, for
the mission's duration T. The planned figures are, in order: those of ``--plan-run DIR``
(its trajectory evaluated as the export evaluates it), those the ``.plan`` embeds (its
``uavmission`` block), or those of the run folder the file sits in.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.export import read_run_input, source_figures
from uavmission.api.problem import coverage_problem
from uavmission.api.run import RunWriter
from uavmission.api.simulate import (
    SimulateOptions,
    SimulateRun,
    _summary,
    _vehicle,
    simulation_settings,
)
from uavmission.config.limits import check_cli_limits, check_simulate_cost
from uavmission.config.loader import LoadedMission
from uavmission.core.coverage import CoverageGrid
from uavmission.errors import InputError, Problem
from uavmission.exporters.build import require_origin
from uavmission.exporters.geodesy import geodetic_to_enu
from uavmission.exporters.mission_read import FlightPlan, read_flight_plan
from uavmission.planners.problem import mission_envelope
from uavmission.runner.loop import ClosedLoop, Navigation, Progress
from uavmission.runner.mission_mode import MissionPilot, Px4MissionParams
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.sinks import CsvSink, McapSink, RecordList, csv_columns

COMMAND = "mission"  # summary.json's "command" of a flown mission file


def _planned(fp: FlightPlan, plan_file: Path, plan_run: Path | None) -> dict[str, Any] | None:
    """The planned figures to compare with (see the module docstring), or None."""
    if plan_run is not None:
        source = read_run_input(Path(plan_run), source="planned")
        return source_figures(source, str(plan_run))
    if fp.source is not None:
        return fp.source
    folder = plan_file.resolve().parent
    if (folder / "mission.yaml").is_file() and (folder / "trajectory.csv").is_file():
        return source_figures(read_run_input(folder, source="planned"), str(folder))
    return None


def _ratios(summary: dict[str, Any], planned: dict[str, Any] | None,
            duration: float) -> dict[str, Any]:
    """Flown over planned H(T) and mean coverage; None when the planned figures are
    unknown or were taken over another T (``--duration``)."""
    flown_final = summary["coverage_at"].get("T")
    flown_mean = summary.get("coverage_mean")
    if planned is None or abs(float(planned.get("duration_s") or 0.0) - duration) > 1e-6:
        return {"coverage_final": None, "coverage_mean": None}

    def ratio(a: Any, b: Any) -> float | None:
        return None if a is None or not b else float(a) / float(b)

    return {"coverage_final": ratio(flown_final, planned.get("coverage_final")),
            "coverage_mean": ratio(flown_mean, planned.get("coverage_mean"))}


def run_simulate_plan(
    loaded: LoadedMission,
    outdir: str | Path,
    plan_file: str | Path,
    options: SimulateOptions | None = None,
    *,
    plan_run: str | Path | None = None,
    params: Px4MissionParams | None = None,
    progress: Progress | None = None,
) -> SimulateRun:
    """Fly ``plan_file`` on ``loaded``'s vehicle and write the run folder ``outdir``.

    Parameters
    ----------
    loaded : LoadedMission
        The mission the file was exported from (origin, map, vehicle, simulation).
    outdir : str or pathlib.Path
        The run folder to write.
    plan_file : str or pathlib.Path
        A QGC ``.plan`` or ``QGC WPL 110`` file.
    options : SimulateOptions, optional
        ``simulate``'s overrides (plant, wind, GPS, seed, duration, ...); ``command`` is
        ignored: the file is flown in mission mode.
    plan_run : str or pathlib.Path, optional
        The run the file was exported from, for the planned coverage.
    params : Px4MissionParams, optional
        PX4's mission-mode parameters (default: PX4's defaults).
    progress : callable, optional
        ``progress(done, total)`` after every step.

    Returns
    -------
    SimulateRun
        Its summary has ``command: "mission"`` and a ``from_plan`` block: the file, the
        waypoints reached, the planned figures and the ratios of H(T) and of the mean
        coverage, flown over planned.

    Raises
    ------
    InputError
        Bad options, a mission without ``origin``, or a mission file that cannot be
        read or flown.
    RunError
        The simulation failed (after what was flown was saved).
    """
    options = options or SimulateOptions()
    mission = loaded.mission
    if getattr(mission, "target", None) is not None:
        raise InputError(Problem(str(loaded.path), "--from-plan flies a coverage mission; "
                                 "this one has a target (search and track)", "target"))
    plan_file = Path(plan_file)
    sim = simulation_settings(loaded, options)
    check_cli_limits(seed=options.seed, duration=options.duration, wind=options.wind_speed,
                     sample_time=mission.planner.sample_time, rate_hz=sim.rates.rate_hz)
    check_simulate_cost(mission, duration=options.duration)
    origin = require_origin(mission, str(loaded.path))
    fp = read_flight_plan(plan_file)
    enu = geodetic_to_enu(fp.lat, fp.lon, origin.alt + fp.alt, origin)
    xy = enu[:, :2]
    planned = _planned(fp, plan_file, Path(plan_run) if plan_run is not None else None)
    duration = options.duration
    if duration is None and planned is not None and planned.get("duration_s"):
        duration = float(planned["duration_s"])  # fly the T the plan was made for
        check_simulate_cost(mission, duration=duration)
    problem = coverage_problem(mission, duration=duration)
    problem = dataclasses.replace(problem, start=np.array([xy[0, 0], xy[0, 1], 0.0, 0.0]))
    altitude = float(np.mean(fp.alt))
    vehicle, nav_error, wind = _vehicle(sim, problem, loaded, altitude)
    pilot = MissionPilot(xy, fp.acceptance, fp.speed, altitude, problem.sample_time, params)
    settings = {**sim.model_dump(mode="json"), "from_plan": str(plan_file)}
    writer = RunWriter(loaded, outdir, problem=problem, record=options.record,
                       timing=options.timing, force=options.force, metadata={
                           "planner": "mission file", "mode": "simulate",
                           "settings": json.dumps(settings)})
    writer.open()
    counts, nav, records = LoopCounts(), Navigation(nav_error), RecordList()
    csv = CsvSink(csv_columns(flown=True, n_motors=vehicle.n_motors))
    loop = ClosedLoop(pilot=pilot, vehicle=vehicle,  # type: ignore[arg-type]
                      grid=CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                                        problem.radius),
                      envelope=mission_envelope(problem, mission), steps=problem.steps,
                      counts=counts,
                      sinks=[records, csv], navigation=nav, wind=wind, progress=progress)

    def summarise(reason: str) -> tuple[str, dict[str, Any]]:
        summary = _summary(loaded, "mission file", sim, problem, records, vehicle, counts,
                           nav, reason, writer, options.timing, None)
        summary["command"] = COMMAND
        summary["from_plan"] = {
            "file": str(plan_file),
            "waypoints": len(fp) - 1,
            "reached": len(pilot.reached_at),
            "completed_s": pilot.reached_at[-1] if pilot.finished else None,
            "planned": planned,
            "ratio": _ratios(summary, planned, problem.duration),
        }
        return csv.text(), summary

    reason, failure = writer.execute(
        loop, summarise, mcap=lambda rec: McapSink(rec, loop.grid, timing=options.timing))
    summary = writer.summary
    writer.raise_failure("simulation", summary["steps"], problem.steps, failure)
    return SimulateRun(summary, writer.out, interrupted=summary["status"] == "interrupted",
                       stop_reason=reason)


__all__ = ["COMMAND", "run_simulate_plan"]
