"""Search and track a moving target (thesis chapter 3): the ``simulate`` path of a mission
with a ``target`` section.

The closed loop is :class:`~uavmission.runner.loop.ClosedLoop` with a
:class:`~uavmission.runner.target.TargetScenario` (the true target, detections and the
Gaussian-mixture filter) and a :class:`~uavmission.runner.pilots.TrackingPilot` (the
tracking MPC (3.43) on the belief), flying the planning model (3.40) for the UAV.
:func:`track_loop` runs it without I/O (the bench uses it); :func:`run_track` writes the
run folder like ``simulate``: trajectory.csv (the plan columns, then the target's),
summary.json (with the tracking figures) and run.mcap with ``/target/truth``,
``/target/measurement``, ``/target/belief`` and ``/target/components``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavmission.api.problem import coverage_problem
from uavmission.api.run import (
    RunWriter,
    base_summary,
    clean_json,
    quantiles,
)
from uavmission.config.limits import check_cli_limits, check_setup_cost
from uavmission.config.loader import LoadedMission
from uavmission.config.target import Target
from uavmission.errors import InputError, Problem
from uavmission.estimators.gm_filter import GMFilter
from uavmission.runner.loop import Progress
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import CsvSink, McapSink, RecordList, csv_columns
from uavmission.runner.tracking import (  # noqa: F401 - the library's names for them
    FlightParts,
    TrackParts,
    initial_truth,
    track_figures,
    track_loop,
    tracking_loop,
)


# ----------------------------------------------------------------------------- settings
def target_settings(mission: Any, file: str = "<mission>") -> Target:
    """The mission's ``target`` section as a :class:`Target` (validating a plain dict).

    Parameters
    ----------
    mission : Mission
        The mission (or any object with a ``target`` attribute).
    file : str
        Named in errors.

    Returns
    -------
    Target

    Raises
    ------
    InputError
        No target section, or an invalid one.
    """
    raw = getattr(mission, "target", None)
    if raw is None:
        raise InputError(Problem(file, "the mission has no 'target' section", "target"))
    if isinstance(raw, Target):
        return raw
    from pydantic import ValidationError

    try:
        return Target.model_validate(raw)
    except ValidationError as exc:
        raise InputError([
            Problem(file, str(e["msg"]).removeprefix("Value error, "),
                    ".".join(["target", *[str(p) for p in e["loc"]]]))
            for e in exc.errors()
        ]) from None


def track_parts(mission: Any, target: Target, *, duration: float | None = None,
                max_components: int | None = None,
                threshold: float | None = None) -> TrackParts:
    """Build the components of a search-and-track run.

    Parameters
    ----------
    mission : Mission
        The mission.
    target : Target
        Its target section (see :func:`target_settings`).
    duration : float, optional
        Overrides T (s).
    max_components : int, optional
        Overrides the filter's reduction cap.
    threshold : float, optional
        Overrides the reduction threshold.

    Returns
    -------
    TrackParts
    """
    problem = coverage_problem(mission, duration=duration)
    filt = GMFilter.from_settings(target, radius=problem.radius,
                                  sample_time=problem.sample_time,
                                  max_components=max_components, threshold=threshold)
    return TrackParts(problem, target, filt, int(mission.planner.horizon))


@dataclass(frozen=True)
class TrackRun:
    """What :func:`run_track` produced.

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
    steps : list of StepRecord
        The samples (without the closing row).
    """

    summary: dict[str, Any]
    outdir: Path
    interrupted: bool = False
    stop_reason: str = "completed"
    steps: list[StepRecord] = field(default_factory=list, repr=False)


def run_track(loaded: LoadedMission, outdir: str | Path, *, seed: int | None = None,
              duration: float | None = None, timing: bool = True, record: bool = True,
              snapshot_period: float = 0.5, progress: Progress | None = None,
              force: bool = False, simulation: Any = None) -> TrackRun:
    """Simulate the search and track of ``loaded``'s target; write the run folder.

    Without ``simulation`` the UAV flies the planning model (3.40) exactly. With it, the
    vehicle of ``simulation.plant`` (the quadrotor behind the PX4-like cascade) flies in
    its wind with its GPS error: the estimate drives the filter's footprint and the
    planner, the true position decides the detections (3.3), and trajectory.csv gains the
    flown columns (estimate, reference, attitude, motors, wind).

    Parameters
    ----------
    loaded : LoadedMission
        The mission, with a ``target`` section.
    outdir : str or pathlib.Path
        The run folder.
    seed : int, optional
        Overrides ``simulation.seed``.
    duration : float, optional
        Overrides T (s).
    timing : bool
        False: no wall-clock figures (byte-identical reruns).
    record : bool
        Write run.mcap.
    snapshot_period : float
        Simulation time between belief snapshots in the log (s).
    progress : callable, optional
        ``progress(done, total)``.
    force : bool
        Replace ``outdir`` even if it is a non-empty folder that is not a run folder.
    simulation : Simulation, optional
        Fly this vehicle, wind and navigation error (its seed is the run's).

    Returns
    -------
    TrackRun

    Raises
    ------
    InputError
        A bad target section.
    RunError
        The loop failed (the steps flown so far are written first).
    """
    mission = loaded.mission
    target = target_settings(mission, str(loaded.path))
    sim = getattr(mission, "simulation", None)
    check_cli_limits(seed=seed, duration=duration, sample_time=mission.planner.sample_time)
    check_setup_cost(mission, duration=duration)
    seed = int(seed if seed is not None else getattr(sim, "seed", 0) or 0)
    parts = track_parts(mission, target, duration=duration)
    problem = parts.problem
    flight = None
    if simulation is not None:
        simulation = simulation.model_copy(update={"seed": seed})
        parts, flight = _flight_parts(loaded, parts, simulation)
    settings: dict[str, Any] = {"seed": seed, "target": target.model_dump(mode="json")}
    if simulation is not None:
        settings["simulation"] = simulation.model_dump(mode="json")
    writer = RunWriter(loaded, outdir, problem=problem, record=record, timing=timing,
                       force=force, metadata={"planner": "track_mpc", "mode": "simulate",
                                              "settings": json.dumps(settings)})
    writer.open()
    counts, records = LoopCounts(), RecordList()
    csv = CsvSink(csv_columns(flown=flight is not None, target=True,
                              n_motors=0 if flight is None else flight.vehicle.n_motors))
    loop = tracking_loop(parts, seed, [records, csv], timing=timing, counts=counts,
                         progress=progress, build_mpc=False, flight=flight)

    def summarise(reason: str) -> tuple[str, dict[str, Any]]:
        summary = _summary(loaded, target, seed, problem, records, counts, writer, timing,
                           reason)
        if flight is not None:
            summary = clean_json({**summary, **_flown_figures(
                simulation, flight, records, counts, loaded, problem, parts.problem)})
        return csv.text(), summary

    def setup() -> None:
        loop.pilot.mpc = parts.mpc()  # the solver build, where a stop can be honoured

    reason, failure = writer.execute(loop, summarise, setup=setup, mcap=lambda rec: McapSink(
        rec, loop.grid, timing=timing, belief_period=snapshot_period))
    steps = records.records[:-1]
    writer.raise_failure("tracking simulation", len(steps), problem.steps, failure)
    return TrackRun(writer.summary, writer.out, writer.summary["status"] == "interrupted",
                    reason, steps)


def _summary(loaded: LoadedMission, target: Target, seed: int, problem: Any,
             records: RecordList, counts: LoopCounts, writer: RunWriter, timing: bool,
             reason: str) -> dict[str, Any]:
    """summary.json of a search-and-track run: the shared fields and the tracking figures."""
    summary = base_summary(loaded, mode="simulate", planner="track_mpc", reason=reason,
                           traj=records.trajectory(), duration=problem.duration,
                           counts=counts, planned_steps=problem.steps,
                           wall_s=writer.wall_s(), timing=timing, recorded=writer.record)
    summary.update({
        "plant": "double-integrator", "command": "setpoint", "seed": seed,
        "target": target.model_dump(mode="json"),
        **track_figures(records.records[:-1], problem.radius),
        "solve_time_ms": quantiles(counts.solve_ms),
        # The UAV flies the planning model exactly on this path: no tracking error.
        "tracking_error_m": {"rms": 0.0, "max": 0.0},
        "max_tilt_deg": 0.0, "motor_saturation_fraction": 0.0})
    return clean_json(summary)


def _flight_parts(loaded: LoadedMission, parts: TrackParts, sim: Any
                  ) -> tuple[TrackParts, FlightParts]:
    """The flown vehicle, its navigation error and wind (``api.simulate``'s), and the
    parts planned on the keep-in shapes shrunk by the navigation margin (on the quadrotor
    with ``target.mpc.inner_loop_lag``'s prediction)."""
    from dataclasses import replace

    from uavmission.api.simulate import _feed_forward, _vehicle
    from uavmission.planners.problem import keep_in_problem, mission_envelope
    from uavmission.runner.loop import Navigation
    from uavmission.vehicles import Reference

    flown = parts.problem
    problem = keep_in_problem(flown, sim.gps.margin())
    altitude = float(loaded.mission.vehicle.altitude)
    vehicle, nav_error, wind = _vehicle(sim, problem, loaded, altitude)
    ref = Reference(altitude, problem.sample_time, _feed_forward(sim, vehicle),
                    sim.controller.to_gains())
    lag = (float(getattr(parts.target.mpc, "inner_loop_lag", 0.0))
           if sim.plant == "quadrotor" else 0.0)
    return replace(parts, problem=problem, inner_loop_lag=lag), FlightParts(
        vehicle, Navigation(nav_error), wind, ref, mission_envelope(flown, loaded.mission))


def _flown_figures(sim: Any, flight: FlightParts, records: RecordList, counts: LoopCounts,
                   loaded: LoadedMission, flown: Any, planned: Any) -> dict[str, Any]:
    """The flown run's figures, as ``simulate``'s summary has them."""
    import math

    import numpy as np

    errs = flight.navigation.horizontal_errors
    zs = [r.vehicle.z for r in records.records if r.vehicle is not None]
    return {
        "plant": sim.plant, "command": "setpoint", "simulation": sim.model_dump(mode="json"),
        **flight.vehicle.stats.figures(),
        "max_horizontal_accel_available": flight.vehicle.max_horizontal_accel,
        "inner_step_s": flight.vehicle.dt,
        "area_violations": counts.area_violations,
        "violations": counts.violations.figures(),
        "altitude_band_m": list(flight.truth_envelope.altitude_band or ()),
        "min_altitude_m": min(zs) if zs else None,
        "navigation_margin_m": sim.gps.margin(),
        "navigation_error_m": {
            "rms": math.sqrt(float(np.mean(np.square(errs)))) if errs else 0.0,
            "max": max(errs, default=0.0)},
    }


def flies_a_vehicle(sim: Any) -> bool:
    """Whether ``simulation`` asks for more than the planning model flown exactly.

    Parameters
    ----------
    sim : Simulation
        The resolved ``simulation`` settings.

    Returns
    -------
    bool
        A plant other than the double integrator, wind, turbulence, gusts or GPS error.
    """
    return (sim.plant != "double-integrator" or sim.wind.speed > 0
            or sim.wind.turbulence != "none" or bool(sim.wind.gusts)
            or sim.gps.profile != "none")


def run_track_for_simulate(loaded: LoadedMission, outdir: str | Path, options: Any = None, *,
                           progress: Progress | None = None) -> TrackRun:
    """``simulate``'s entry for a mission with a ``target``.

    With the double integrator and no wind or GPS error (the mission's ``simulation``
    section, by default the double integrator, with the options applied) the UAV flies
    the planning model exactly, as :func:`run_track`; otherwise it flies that vehicle in
    that wind with that error.

    Parameters
    ----------
    loaded : LoadedMission
        The mission.
    outdir : str or pathlib.Path
        The run folder.
    options : SimulateOptions, optional
        seed, duration, timing, record and force are used.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    TrackRun

    Raises
    ------
    InputError
        A bad option, or a command mode other than ``setpoint`` for a flown vehicle.
    """
    from dataclasses import replace

    from uavmission.api.simulate import SimulateOptions, simulation_settings
    from uavmission.config.simulation import Simulation

    options = options or SimulateOptions()
    if options.simulation is None and "simulation" not in loaded.mission.model_fields_set:
        # A target mission without a simulation section flies the planning model unless
        # the command line asks for a plant, wind or GPS error.
        options = replace(options, simulation=Simulation(plant="double-integrator"))
    sim = simulation_settings(loaded, options)
    flown = flies_a_vehicle(sim)
    if flown and sim.command != "setpoint":
        raise InputError(Problem("command line", "a 'target' mission is flown with the "
                                 f"setpoint command only (got {sim.command!r})", "--command"))
    if flown:
        check_cli_limits(wind=options.wind_speed, rate_hz=sim.rates.rate_hz,
                         sample_time=loaded.mission.planner.sample_time)
    return run_track(loaded, outdir, seed=options.seed, duration=options.duration,
                     timing=bool(options.timing), record=bool(options.record),
                     progress=progress, force=bool(options.force),
                     simulation=sim if flown else None)


__all__ = ["FlightParts", "TrackParts", "TrackRun", "flies_a_vehicle", "initial_truth", "run_track",
           "run_track_for_simulate", "target_settings", "track_figures", "track_loop",
           "track_parts", "tracking_loop"]
