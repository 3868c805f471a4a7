"""``simulate`` for a mission with a ``fleet``: every vehicle flown in closed loop.

The parts are single-vehicle simulate's (:mod:`uavmission.api.simulate`): per vehicle a
vehicle of ``simulation.plant`` from :data:`uavmission.vehicles.VEHICLES` (the double
integrator, or the quadrotor behind the PX4-like cascade), its own navigation error (GPS,
baro height) and wind (mean wind and gusts as set, its own turbulence), and the command
mode's pilot; the loop is the fleet's :class:`~uavmission.runner.fleet.FleetLoop` with
those parts injected (:class:`~uavmission.runner.fleet.FlownVehicle`). Each vehicle's
planner decides on its *estimate*, inside the keep-in margin of simulate
(:func:`~uavmission.config.simulation.keep_in_margin`); the fleet's coverage, the
separation and the violations of the area, the no-fly zones and each vehicle's altitude
band are judged on the *true* positions.

Separation: a true position lies within the keep-in margin m of where its planner
believes it is (the same k·σ confidence the area's keep-in has); the difference of two
vehicles' independent errors has √2 times their spread, so the planners keep
``fleet.separation + √2 m`` between their plans (``fleet.separation_planned`` in the
summary), and the true positions are judged against ``fleet.separation``. Starts closer
than the widened separation are refused (exit 2). A vehicle whose estimate jumps closer to
another's plan than that plans with the separation capped at what one sample of braking
can keep (:func:`~uavmission.planners.fleet.reachable_gap`), so its NLP stays feasible.

Seeds: with n vehicles and the run's seed s, the first vehicle (priority order) flies
seed s itself — so a fleet of one is single-vehicle simulate, to the last digit — and
vehicle i ≥ 1 flies ``numpy.random.SeedSequence(s).spawn(n)[i].generate_state(1)[0]``
(:func:`vehicle_seeds`): independent streams, the same ones for the same mission and
seed. summary.json names every vehicle's seed.

trajectory.csv: one row per vehicle per sample (``vehicle`` column first), the columns of
single-vehicle simulate after it; ``coverage`` is the fleet's H_k (the same on each
vehicle's row of a sample). summary.json: the fleet's figures and a ``vehicles`` entry
per vehicle; run.mcap: :class:`~uavmission.runner.fleet.FleetMcapSink`'s topics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavmission.api.fleet import FleetRun, fleet_metadata, fleet_planner, vehicle_mission
from uavmission.api.problem import coverage_problem
from uavmission.api.run import RunWriter, clean_json
from uavmission.config.limits import check_setup_cost
from uavmission.config.loader import LoadedMission
from uavmission.config.simulation import Simulation, keep_in_margin
from uavmission.core.trajectory import Trajectory
from uavmission.errors import RunError
from uavmission.planners.fleet import member_problem
from uavmission.planners.problem import keep_in_problem, mission_envelope
from uavmission.runner.fleet import FleetLoop, FleetMcapSink, FlownVehicle
from uavmission.runner.loop import Navigation, Progress
from uavmission.runner.pilots import LoopCounts
from uavmission.runner.sinks import CsvSink, RecordList, csv_columns

# The separation between two flown vehicles' plans is widened by this times the keep-in
# margin (√2: the spread of the difference of two independent position errors).
SEPARATION_WIDENING = math.sqrt(2.0)


def vehicle_seeds(seed: int, n: int) -> list[int]:
    """Every vehicle's seed of its disturbances (navigation error, turbulence).

    The first vehicle keeps ``seed`` (a fleet of one is the single-vehicle run); vehicle
    i ≥ 1 gets the first 32-bit word of ``numpy.random.SeedSequence(seed).spawn(n)[i]``.

    Parameters
    ----------
    seed : int
        The run's seed (``simulation.seed`` or ``--seed``).
    n : int
        Vehicles.

    Returns
    -------
    list of int
    """
    children = np.random.SeedSequence(int(seed)).spawn(n)
    return [int(seed)] + [int(c.generate_state(1)[0]) for c in children[1:]]


def fleet_flown_csv(names: list[str], records: list[RecordList], columns: list[str]) -> str:
    """trajectory.csv of a flown fleet: ``vehicle`` then single simulate's ``columns``,
    the vehicles' rows of one sample together, in priority order.

    Parameters
    ----------
    names : list of str
        Vehicle names.
    records : list of RecordList
        Each vehicle's records (same length).
    columns : list of str
        From :func:`~uavmission.runner.sinks.csv_columns`.

    Returns
    -------
    str
    """
    tables = []
    for rows in records:
        sink = CsvSink(columns)
        for r in rows.records:
            sink.step(r)
        tables.append(sink.lines[1:])
    lines = ["vehicle," + ",".join(columns)]
    for k in range(min(len(t) for t in tables)):
        for name, table in zip(names, tables, strict=True):
            lines.append(f"{name},{table[k]}")
    return "\n".join(lines) + "\n"


def _rms(values: list[float]) -> float:
    return math.sqrt(float(np.mean(np.square(values)))) if values else 0.0


def _vehicle_figures(seed: int, flown: FlownVehicle, counts: LoopCounts,
                     records: RecordList) -> dict[str, Any]:
    """The simulate figures of one vehicle (beyond the fleet plan's)."""
    v, nav = flown.vehicle, flown.navigation
    traj = records.trajectory()
    zs = [r.vehicle.z for r in records.records if r.vehicle is not None]
    errs = nav.horizontal_errors
    return {
        "seed": seed,
        **v.stats.figures(),
        "max_horizontal_accel_available": v.max_horizontal_accel,
        "max_speed_used": float(np.max(np.hypot(*traj.states[:, 2:].T))),
        "area_violations": counts.area_violations,
        "violations": counts.violations.figures(),
        "altitude_band_m": list(flown.truth.altitude_band or ()),
        "min_altitude_m": min(zs) if zs else None,
        "hold_steps": counts.hold_steps,
        "planner_speed_clips": counts.start.speed_clips,
        "planner_area_clips": counts.start.area_clips,
        "navigation_error_m": {"rms": _rms(errs), "max": max(errs, default=0.0)},
    }


def _merge_violations(blocks: list[dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """The fleet's violations block: samples summed, the worst and the first over all."""
    out: dict[str, dict[str, Any]] = {}
    for kind in blocks[0]:
        firsts = [b[kind]["first_s"] for b in blocks if b[kind]["first_s"] is not None]
        out[kind] = {"samples": sum(b[kind]["samples"] for b in blocks),
                     "worst_m": max(b[kind]["worst_m"] for b in blocks),
                     "first_s": min(firsts) if firsts else None}
    return out


def check_planned_starts(fleet: Any, separation: float, margin: float, file: str) -> None:
    """Refuse starts closer than the separation the planners keep between estimates.

    Parameters
    ----------
    fleet : FleetPlanner
        The fleet (its ``separation`` is the widened one).
    separation : float
        The mission's separation (m).
    margin : float
        The keep-in margin (m).
    file : str
        The mission file, named in the problems.

    Raises
    ------
    InputError
        Naming the later vehicle's start, the distance and the separation kept.
    """
    from uavmission.errors import InputError, Problem

    problems = []
    members = fleet.members
    for j, b in enumerate(members):
        for i in range(j):
            a = members[i]
            d = float(np.hypot(*(a.start[:2] - b.start[:2])))
            if fleet.separation > separation and d < fleet.separation:
                problems.append(Problem(
                    file, f"{d:.3g} m from {a.name!r}'s start: simulate keeps the "
                    f"separation {separation:g} m plus √2 × the keep-in margin "
                    f"{margin:.2f} m between the vehicles' estimates "
                    f"({fleet.separation:.2f} m); move the starts apart or lower "
                    "simulation.gps.margin_sigmas", f"fleet.vehicles[{j}].start.position"))
    if problems:
        raise InputError(problems)


def _nominal_fleet_plan(fleet: Any, problem: Any, counts: list[LoopCounts]
                        ) -> list[Trajectory]:
    """The whole mission planned beforehand by the fleet on the nominal model (``plan``'s
    fleet loop), for the ``trajectory`` command; its solves are the run's (``counts``)."""
    nominal = FleetLoop(fleet, problem, separation=fleet.separation)
    outcome = nominal.run()
    if outcome.failure is not None:
        raise outcome.failure
    if outcome.stopped is not None:
        raise outcome.stopped
    for mine, theirs in zip(counts, nominal.counts, strict=True):
        mine.solve_ms += theirs.solve_ms
        mine.solver_failures += theirs.solver_failures
        mine.limit_fallbacks += theirs.limit_fallbacks
    plans = [r.trajectory() for r in nominal.records]
    if any(len(p) < problem.steps + 1 for p in plans):
        raise RunError("the nominal fleet plan stopped early")
    return plans


def run_fleet_simulate(loaded: LoadedMission, outdir: Any, options: Any, sim: Simulation, *,
                       progress: Progress | None = None, planner: Any = None) -> Any:
    """The fleet branch of :func:`uavmission.api.simulate.run_simulate`.

    Parameters
    ----------
    loaded : LoadedMission
        The mission (with ``fleet``).
    outdir : str or pathlib.Path
        The run folder.
    options : SimulateOptions
        The command-line overrides (``duration``, ``timing``, ``record``, ``force``).
    sim : Simulation
        The simulation settings with the overrides applied.
    progress : callable, optional
        ``progress(done, total)``.
    planner : object, optional
        Must be None: a fleet's planners come from the mission.

    Returns
    -------
    SimulateRun

    Raises
    ------
    InputError
        A planner object given, or an a_max an airframe cannot give (2.27).
    RunError
        The planners failed (after what was flown was saved).
    """
    from uavmission.api.simulate import SimulateRun, _vehicle, pilot_factory
    from uavmission.errors import InputError, Problem

    if planner is not None:
        raise InputError(Problem("<options>", "a fleet's planners come from the mission; a "
                                 "planner object is not supported", "planner"))
    mission = loaded.mission
    check_setup_cost(mission, duration=options.duration)
    flown_problem = coverage_problem(mission, duration=options.duration)
    margin = keep_in_margin(sim)
    problem = keep_in_problem(flown_problem, margin)
    settings = mission.planner.model_copy(update={"duration": problem.duration})
    # each true position lies within the margin of where its planner believes it is; two
    # independent errors differ by √2 times their spread: the planners keep √2 m more
    separation = float(mission.fleet.separation)
    widen = SEPARATION_WIDENING * margin if separation > 0 else 0.0
    fleet = fleet_planner(mission, settings, widen=widen)
    check_planned_starts(fleet, separation, margin, str(loaded.path))
    fleet.cap_separation = True  # estimates jump: keep every NLP feasible
    label = f"fleet-{settings.kind}"
    members = fleet.members
    seeds = vehicle_seeds(sim.seed, len(members))
    flown: list[FlownVehicle] = []
    for m, seed in zip(members, seeds, strict=True):
        own = member_problem(problem, m)
        vehicle, nav_error, wind = _vehicle(sim, own, loaded, m.altitude, seed=seed,
                                            max_accel=m.max_accel)
        truth = mission_envelope(member_problem(flown_problem, m), vehicle_mission(mission, m))
        flown.append(FlownVehicle(vehicle, Navigation(nav_error), wind, truth,
                                  pilot_factory(sim, own, vehicle, settings.horizon,
                                                m.altitude)))
    run = FleetRun(loaded, problem, settings, fleet, progress, flown=flown,
                   timing=options.timing, separation=separation)
    loop: FleetLoop = run.loop
    metadata = fleet_metadata(label, "simulate", settings, fleet, simulation=sim,
                              separation=separation)
    writer = RunWriter(loaded, outdir, problem=flown_problem, record=options.record,
                       timing=options.timing, force=options.force, metadata=metadata)
    writer.open()
    columns = csv_columns(flown=True, n_motors=flown[0].vehicle.n_motors)

    def setup() -> None:
        run.setup()
        if sim.command == "trajectory":
            # the whole mission planned beforehand by the fleet on the nominal model
            plans = _nominal_fleet_plan(fleet, problem, loop.counts)
            for pilot, plan in zip(loop.make_pilots(), plans, strict=True):
                pilot.plan = plan

    def summarise(reason: str) -> tuple[str, dict[str, Any]]:
        _, summary = run.summarise(reason, writer, label, "simulate")
        summary.update({"plant": sim.plant, "command": sim.command,
                        "simulation": sim.model_dump(mode="json"),
                        "navigation_margin_m": margin})
        for i, (entry, f) in enumerate(zip(summary["vehicles"], flown, strict=True)):
            entry.update(_vehicle_figures(seeds[i], f, loop.counts[i], loop.records[i]))
        blocks = [v["violations"] for v in summary["vehicles"]]
        summary["violations"] = _merge_violations(blocks)
        summary["area_violations"] = sum(v["area_violations"] for v in summary["vehicles"])
        summary["hold_steps"] = sum(v["hold_steps"] for v in summary["vehicles"])
        mins = [v["min_altitude_m"] for v in summary["vehicles"]
                if v["min_altitude_m"] is not None]
        summary["min_altitude_m"] = min(mins) if mins else None
        if sim.plant == "double-integrator" and (sim.wind.speed > 0
                                                 or sim.wind.turbulence != "none"
                                                 or sim.wind.gusts):
            summary["notes"] = ["wind does not act on the double integrator (2.26); only the "
                                "navigation error does"]
        return fleet_flown_csv(loop.names, loop.records, columns), clean_json(summary)

    def sink(rec: Any) -> Any:
        return FleetMcapSink(rec, loop.grid, [m.name for m in members],
                             [m.radius for m in members], [m.altitude for m in members],
                             timing=options.timing)

    reason, failure = writer.execute(loop, summarise, setup=setup, mcap=sink)
    summary = writer.summary
    writer.raise_failure("simulation", summary["steps"], problem.steps, failure)
    return SimulateRun(summary, writer.out, interrupted=summary["status"] == "interrupted",
                       stop_reason=reason)


__all__ = ["SEPARATION_WIDENING", "check_planned_starts", "fleet_flown_csv",
           "run_fleet_simulate", "vehicle_seeds"]
