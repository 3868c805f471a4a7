"""The ``simulate`` use case: fly a mission's plan on a vehicle model, in wind, with GPS error.

Closed loop (thesis 2.4, 2.6): every planner step (Ts) the planner sees the *estimated*
state (truth + navigation error); the vehicle — the ideal double integrator (2.26) or the
full quadrotor (2.21)–(2.25) behind the PX4-like cascaded controller, chosen from
:data:`uavmission.vehicles.VEHICLES` by ``simulation.plant`` — is integrated with a fixed
step in the wind; the coverage metric H_k (2.20), the tracking error and the figures use
the *true* state.  The loop is :class:`~uavmission.runner.loop.ClosedLoop`; how the
planner's answer becomes the vehicle's reference is the command mode's pilot
(:data:`uavmission.runner.pilots.COMMANDS`: ``setpoint``, ``waypoint-slice`` (thesis
2.6.6), ``trajectory``).

Between planner samples every command flies the planned double-integrator motion
p + v τ + a τ²/2 (not a 10 Hz staircase under the 50 Hz position loop), with the offboard
acceleration feed-forward of ``simulation.feed_forward``.  The planner is handed the
nearest start it can plan from (:meth:`~uavmission.core.envelope.FlightEnvelope.
feasible_start`, counted as ``planner_speed_clips`` / ``planner_area_clips``); when a
solve fails the quadrotor brakes to rest and holds, as PX4's Hold failsafe would
(``hold_steps``).

A mission with a ``target`` is a search-and-track run (:mod:`uavmission.api.track`).
With ``timing=False`` every wall-clock figure is left out (null), so two runs with the
same seed write byte-identical files.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.plan import nominal_loop
from uavmission.api.problem import coverage_problem
from uavmission.api.run import RunWriter, base_summary, clean_json
from uavmission.config.limits import check_cli_limits, check_setup_cost, check_simulate_cost
from uavmission.config.loader import LoadedMission
from uavmission.config.simulation import Simulation, keep_in_margin
from uavmission.controllers.px4 import FeedForward, rotor_drag_per_speed
from uavmission.core.coverage import CoverageGrid
from uavmission.core.envelope import FlightEnvelope
from uavmission.core.trajectory import Trajectory
from uavmission.disturbances.gps import PROFILES, make_gps_error
from uavmission.disturbances.wind import Gust, make_wind
from uavmission.errors import InputError, Problem, RunError
from uavmission.planners import make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem
from uavmission.planners.problem import keep_in_problem, mission_envelope
from uavmission.runner.loop import ClosedLoop, Navigation, Progress
from uavmission.runner.pilots import COMMANDS as PILOTS
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.sinks import CsvSink, McapSink, RecordList, csv_columns
from uavmission.vehicles import VEHICLES, Reference
from uavmission.vehicles.quadrotor import check_acceleration_limit

PLANTS = tuple(VEHICLES)
COMMANDS = tuple(PILOTS)
TURBULENCE = ("none", "light", "moderate", "severe")
GPS = tuple(PROFILES)
HEIGHT = ("baro", "gps")


@dataclass(frozen=True)
class SimulateOptions:
    """Command-line overrides of the mission's ``simulation`` section (None = keep).

    Parameters
    ----------
    plant : str, optional
        A key of :data:`uavmission.vehicles.VEHICLES`.
    command : str, optional
        setpoint, waypoint-slice or trajectory.
    wind_speed : float, optional
        Mean wind (m/s).
    wind_direction : float, optional
        Where the wind blows from, clockwise from north (deg).
    turbulence : str, optional
        none, light, moderate or severe.
    gps : str, optional
        Navigation-error profile: none, gps or rtk.
    height : str, optional
        Source of the altitude estimate: baro or gps.
    seed : int, optional
        Seed of every random disturbance.
    duration : float, optional
        Overrides T (s).
    timing : bool
        False: no wall-clock figures (byte-identical reruns).
    record : bool
        Write run.mcap.
    simulation : Simulation, optional
        Replaces the mission's section (API callers).
    force : bool
        Replace the output folder even if it is a non-empty folder that is not a run.
    """

    plant: str | None = None
    command: str | None = None
    wind_speed: float | None = None
    wind_direction: float | None = None
    turbulence: str | None = None
    gps: str | None = None
    height: str | None = None
    seed: int | None = None
    duration: float | None = None
    timing: bool = True
    record: bool = True
    simulation: Simulation | None = None
    force: bool = False


@dataclass(frozen=True)
class SimulateRun:
    """What :func:`run_simulate` produced.

    Parameters
    ----------
    summary : dict
        summary.json's content.
    outdir : pathlib.Path
        The run folder.
    interrupted : bool
        Stopped by a signal.
    stop_reason : str
        Why it stopped.
    """

    summary: dict[str, Any]
    outdir: Path
    interrupted: bool = False
    stop_reason: str = "completed"


# ----------------------------------------------------------------------------- settings
def simulation_settings(loaded: LoadedMission, options: SimulateOptions) -> Simulation:
    """The mission's ``simulation`` section (defaults if absent) with ``options`` applied.

    Parameters
    ----------
    loaded : LoadedMission
        The mission.
    options : SimulateOptions
        The overrides.

    Returns
    -------
    Simulation

    Raises
    ------
    InputError
        A choice option outside its allowed values, or a bad wind speed.
    """
    base = options.simulation or getattr(loaded.mission, "simulation", None)
    sim = base if isinstance(base, Simulation) else Simulation()
    problems = []
    for name, value, allowed in (("--plant", options.plant, PLANTS),
                                 ("--command", options.command, COMMANDS),
                                 ("--turbulence", options.turbulence, TURBULENCE),
                                 ("--gps", options.gps, GPS),
                                 ("--height", options.height, HEIGHT)):
        if value is not None and value not in allowed:
            problems.append(Problem("command line", f"must be one of {', '.join(allowed)}, "
                                    f"got {value!r}", name))
    if options.wind_speed is not None and not (math.isfinite(options.wind_speed)
                                               and options.wind_speed >= 0):
        problems.append(Problem("command line", "wind speed must be a finite number ≥ 0 m/s",
                                "--wind"))
    if problems:
        raise InputError(problems)
    wind = sim.wind.model_copy(update={k: v for k, v in (
        ("speed", options.wind_speed), ("direction_deg", options.wind_direction),
        ("turbulence", options.turbulence)) if v is not None})
    gps = sim.gps if options.gps is None else sim.gps.model_copy(update={"profile": options.gps})
    height = (sim.height if options.height is None
              else sim.height.model_copy(update={"source": options.height}))
    update: dict[str, Any] = {"wind": wind, "gps": gps, "height": height}
    for key, value in (("plant", options.plant), ("command", options.command),
                       ("seed", options.seed)):
        if value is not None:
            update[key] = value
    return sim.model_copy(update=update)


def _feed_forward(sim: Simulation, vehicle: Any) -> FeedForward:
    f = sim.feed_forward
    drag = 0.0
    airframe = getattr(getattr(vehicle, "plant", None), "airframe", None)
    if f.rotor_drag and airframe is not None:
        drag = (f.rotor_drag_per_speed if f.rotor_drag_per_speed is not None
                else rotor_drag_per_speed(airframe))
    return FeedForward(lead=f.lead, drag_per_speed=drag, d_term=f.d_term)


def _nominal_plan(problem: CoverageProblem, planner: CoveragePlanner, counts: LoopCounts
                  ) -> Trajectory:
    """The whole mission planned beforehand on the nominal model (``plan``'s loop)."""
    rows = RecordList()
    outcome = nominal_loop(problem, planner, [rows], counts=counts).run()
    if outcome.failure is not None:
        raise outcome.failure
    if outcome.stopped is not None:
        raise outcome.stopped
    traj = rows.trajectory()
    if len(traj) < problem.steps + 1:
        raise RunError("the nominal plan stopped early")
    return traj


def _vehicle(sim: Simulation, problem: CoverageProblem, loaded: LoadedMission,
             altitude: float, *, seed: int | None = None, max_accel: float | None = None
             ) -> tuple[Any, Any, Any]:
    """The vehicle of ``simulation.plant`` at ``problem.start`` with its navigation error
    and wind, seeded with ``seed`` (default ``simulation.seed``); ``max_accel`` (default
    the mission's) is checked against the airframe (2.27)."""
    Ts = problem.sample_time
    seed = sim.seed if seed is None else seed
    nav_error = make_gps_error(problem.duration + Ts, None, sim.gps.error_profile(),
                               seed=seed, height=sim.height.profile())
    a_max = float(loaded.mission.vehicle.max_accel) if max_accel is None else max_accel
    vehicle = VEHICLES[sim.plant](sim, problem.start, Ts, altitude, navigation=nav_error,
                                  mission_path=Path(loaded.path), max_accel=a_max)
    vehicle.wind = make_wind(problem.duration + Ts, vehicle.dt, speed=sim.wind.speed,
                             direction_deg=sim.wind.direction_deg,
                             turbulence=sim.wind.turbulence, altitude=altitude,
                             airspeed=problem.max_speed, w20=sim.wind.w20,
                             gusts=tuple(Gust(**g.model_dump()) for g in sim.wind.gusts),
                             seed=seed)
    return vehicle, nav_error, vehicle.wind


def pilot_factory(sim: Simulation, problem: CoverageProblem, vehicle: Any, horizon: int,
                  altitude: float) -> Any:
    """How the command mode's pilot of ``vehicle`` is made:
    ``make(planner, envelope, counts, emit)`` (the fleet's loop calls it per vehicle).

    Parameters
    ----------
    sim : Simulation
        The settings (command, feed-forward, gains).
    problem : CoverageProblem
        The numbers the pilot plans in (its maximum acceleration, Ts).
    vehicle : Vehicle
        The vehicle it flies.
    horizon : int
        N, the planned samples shown by the ``trajectory`` pilot.
    altitude : float
        Flight altitude (m).

    Returns
    -------
    callable
    """
    a_hard = vehicle.max_horizontal_accel or problem.max_accel

    def make(planner: Any, envelope: FlightEnvelope, counts: LoopCounts, emit: Any) -> Any:
        ref = Reference(altitude, problem.sample_time, _feed_forward(sim, vehicle),
                        sim.controller.to_gains())
        extra: dict[str, Any] = {}
        if sim.command == "waypoint-slice":
            extra = {"slice_steps": sim.slice_steps, "feed_forward": sim.waypoint_feed_forward}
        elif sim.command == "trajectory":
            extra = {"plan": None, "horizon": horizon}  # set once the planner is
        return PILOTS[sim.command](planner, envelope, counts, emit, ref, ideal=vehicle.ideal,
                                   a_hard=a_hard, **extra)

    return make


def _flight_loop(sim: Simulation, problem: CoverageProblem, vehicle: Any, planner: Any,
                 nav: Navigation, wind: Any, counts: LoopCounts, sinks: list[Any],
                 progress: Progress | None, horizon: int, altitude: float,
                 truth: FlightEnvelope) -> ClosedLoop:
    """The loop of a flown run: the command mode's pilot (on ``problem``, the keep-in
    shapes), the vehicle, the estimate; the true path is judged against ``truth``."""
    loop: ClosedLoop
    pilot = pilot_factory(sim, problem, vehicle, horizon, altitude)(
        planner, problem.envelope, counts, lambda *e: loop.emit(*e))
    loop = ClosedLoop(pilot=pilot, vehicle=vehicle,
                      grid=CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                                        problem.radius),
                      envelope=truth, steps=problem.steps, counts=counts, sinks=sinks,
                      navigation=nav, wind=wind, progress=progress)
    return loop


# ----------------------------------------------------------------------------- use case
def run_simulate(
    loaded: LoadedMission,
    outdir: str | Path,
    options: SimulateOptions | None = None,
    *,
    progress: Progress | None = None,
    planner: CoveragePlanner | None = None,
) -> SimulateRun:
    """Simulate ``loaded``'s mission and write the run folder ``outdir``.

    Parameters
    ----------
    loaded : LoadedMission
        The validated mission.
    outdir : str or pathlib.Path
        The run folder to write.
    options : SimulateOptions, optional
        Overrides of the mission's ``simulation`` section.
    progress : callable, optional
        ``progress(done, total)`` after every step.
    planner : CoveragePlanner, optional
        A ready planner object in place of the mission's.

    Returns
    -------
    SimulateRun

    Raises
    ------
    InputError
        Bad options, or an a_max the airframe cannot give (2.27).
    RunError
        The planner failed (after what was flown was saved).
    """
    options = options or SimulateOptions()
    mission = loaded.mission
    if getattr(mission, "target", None) is not None:
        from uavmission.api.track import run_track_for_simulate

        return run_track_for_simulate(loaded, outdir, options, progress=progress)  # type: ignore[return-value]
    sim = simulation_settings(loaded, options)
    check_cli_limits(seed=options.seed, duration=options.duration, wind=options.wind_speed,
                     sample_time=mission.planner.sample_time, rate_hz=sim.rates.rate_hz)
    check_setup_cost(mission, duration=options.duration)
    check_simulate_cost(mission, duration=options.duration)
    if getattr(mission, "fleet", None) is not None:  # every vehicle flown (issue #18)
        from uavmission.api.fleet_simulate import run_fleet_simulate

        return run_fleet_simulate(loaded, outdir, options, sim, progress=progress,
                                  planner=planner)
    flown_problem = coverage_problem(mission, duration=options.duration)
    margin = keep_in_margin(sim)
    # The planner and guard keep the estimate inside the shapes shrunk by the margin.
    problem = keep_in_problem(flown_problem, margin)
    settings = mission.planner.model_copy(update={"duration": problem.duration})
    label = settings.kind if planner is None else str(getattr(planner, "name", settings.kind))
    altitude = float(mission.vehicle.altitude)
    vehicle, nav_error, wind = _vehicle(sim, problem, loaded, altitude)
    writer = RunWriter(loaded, outdir, problem=flown_problem, record=options.record,
                       timing=options.timing, force=options.force, metadata={
                           "planner": label, "mode": "simulate",
                           "settings": json.dumps(sim.model_dump(mode="json"))})
    writer.open()
    counts, nav, records = LoopCounts(), Navigation(nav_error), RecordList()
    csv = CsvSink(csv_columns(flown=True, n_motors=vehicle.n_motors))
    plan_obj = planner if planner is not None else make_planner(settings)
    loop = _flight_loop(sim, problem, vehicle, plan_obj, nav, wind, counts, [records, csv],
                        progress, settings.horizon, altitude,
                        mission_envelope(flown_problem, loaded.mission))

    def setup() -> None:
        plan_obj.reset(problem)
        if sim.command == "trajectory":
            # the solves that made the flown plan: their timing and failures are the run's
            loop.pilot.plan = _nominal_plan(problem, plan_obj, counts)

    def summarise(reason: str) -> tuple[str, dict[str, Any]]:
        summary = _summary(loaded, label, sim, problem, records, vehicle, counts, nav,
                           reason, writer, options.timing, getattr(loop.pilot, "plan", None))
        summary["navigation_margin_m"] = margin
        return csv.text(), summary

    reason, failure = writer.execute(
        loop, summarise, setup=setup,
        mcap=lambda rec: McapSink(rec, loop.grid, timing=options.timing))
    summary = writer.summary
    writer.raise_failure("simulation", summary["steps"], problem.steps, failure)
    return SimulateRun(summary, writer.out, interrupted=summary["status"] == "interrupted",
                       stop_reason=reason)


def _min_altitude(records: RecordList) -> float | None:
    """The true minimum altitude above home over the flown rows (m)."""
    zs = [r.vehicle.z for r in records.records if r.vehicle is not None]
    return min(zs) if zs else None


def _summary(loaded: LoadedMission, label: str, sim: Simulation, problem: CoverageProblem,
             records: RecordList, vehicle: Any, counts: LoopCounts, nav: Navigation,
             reason: str, writer: RunWriter, timing: bool,
             plan_traj: Trajectory | None) -> dict[str, Any]:
    traj = records.trajectory()
    summary = base_summary(loaded, mode="simulate", planner=label,
                           reason=reason, traj=traj, duration=problem.duration, counts=counts,
                           planned_steps=problem.steps, wall_s=writer.wall_s(), timing=timing,
                           recorded=writer.record)
    errs = nav.horizontal_errors
    summary.update({
        "plant": sim.plant,
        "command": sim.command,
        "simulation": sim.model_dump(mode="json"),
        **vehicle.stats.figures(),
        "max_horizontal_accel_available": vehicle.max_horizontal_accel,
        "inner_step_s": vehicle.dt,
        "area_violations": counts.area_violations,
        "violations": counts.violations.figures(),
        "altitude_band_m": list(mission_envelope(problem, loaded.mission).altitude_band or ()),
        "min_altitude_m": _min_altitude(records),
        "hold_steps": counts.hold_steps,
        "planner_speed_clips": counts.start.speed_clips,
        "planner_area_clips": counts.start.area_clips,
        # The reference lives in the estimate's frame: tracking error includes this.
        "navigation_error_m": {
            "rms": math.sqrt(float(np.mean(np.square(errs)))) if errs else 0.0,
            "max": max(errs, default=0.0)},
    })
    if plan_traj is not None:
        summary["coverage_planned_final"] = float(plan_traj.coverage[-1])
    if sim.plant == "double-integrator" and (sim.wind.speed > 0 or sim.wind.turbulence != "none"
                                             or sim.wind.gusts):
        summary["notes"] = ["wind does not act on the double integrator (2.26); only the "
                            "navigation error does"]
    return clean_json(summary)


__all__ = ["COMMANDS", "GPS", "PLANTS", "TURBULENCE", "SimulateOptions", "SimulateRun",
           "check_acceleration_limit", "pilot_factory", "run_simulate", "simulation_settings"]
