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
                  coordination: str | None = None, loss: float | None = None,
                  widen: float = 0.0) -> FleetPlanner:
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
    widen : float
        Metres added to the separation the planners keep between their plans (a flown
        fleet: √2 × the keep-in margin, so that the true positions keep the mission's).

    Returns
    -------
    FleetPlanner
    """
    f = mission.fleet
    return FleetPlanner(settings, fleet_members(mission), separation=f.separation + widen,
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
    flown : list of FlownVehicle, optional
        The vehicles' flown parts (``simulate``); without them the nominal model.
    timing : bool
        False: no wall-clock figures in the summary (byte-identical reruns).
    separation : float, optional
        The separation the true positions are judged against (default: the planners').
    """

    def __init__(self, loaded: LoadedMission, problem: CoverageProblem,
                 settings: PlannerSettings, fleet: FleetPlanner, progress: Any = None, *,
                 flown: list[Any] | None = None, timing: bool = True,
                 separation: float | None = None) -> None:
        self.loaded, self.problem, self.settings, self.fleet = loaded, problem, settings, fleet
        sep = fleet.separation if separation is None else separation
        self.loop = FleetLoop(fleet, problem, separation=sep, progress=progress, flown=flown)
        self.timing = timing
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
                               timing=self.timing, recorded=writer.record)
        summary["max_speed_used"] = max(float(np.max(np.hypot(*t.states[:, 2:].T)))
                                        for t in trajs)
        summary["max_accel_used"] = max(float(np.max(np.hypot(*t.controls.T))) for t in trajs)
        summary["setup_s"] = self.setup_s if self.timing else None
        sep = loop.sep
        comms = getattr(fleet, "comms", None)
        summary["fleet"] = {
            "vehicles": len(fleet.members),
            "separation": loop.separation,
            "separation_planned": fleet.separation,
            "coordination": fleet.coordination,
            "min_separation_flown": _finite(sep.flown),
            "min_separation_segments": _finite(sep.segments),
            "min_separation_predicted": _finite(sep.predicted),
            "separation_violations": sep.violations,
            "first_separation_violation_s": sep.first_violation_s,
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
            "solve_time_ms": quantiles(loop.counts[i].solve_ms if self.timing else []),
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


def fleet_metadata(label: str, mode: str, settings: PlannerSettings, fleet: FleetPlanner,
                   simulation: Any = None, separation: float | None = None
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
    simulation : Simulation, optional
        A flown fleet's simulation settings.
    separation : float, optional
        The mission's separation (default: the planners').

    Returns
    -------
    dict of str
    """
    chosen: dict[str, Any] = {"planner": settings.model_dump(mode="json", by_alias=True)}
    if simulation is not None:
        chosen["simulation"] = simulation.model_dump(mode="json")
    return {"planner": label, "mode": mode, "settings": json.dumps(chosen),
            "fleet": json.dumps({"vehicles": [m.name for m in fleet.members],
                                 "separation": (fleet.separation if separation is None
                                                else float(separation)),
                                 "coordination": fleet.coordination,
                                 "radii": [m.radius for m in fleet.members],
                                 "altitudes": [m.altitude for m in fleet.members]})}


__all__ = ["FLEET_COLUMNS", "FleetRun", "check_fleet_options", "fleet_csv", "fleet_metadata",
           "fleet_planner", "read_fleet_reference"]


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


# ----------------------------------------------------------------------------- export
def read_fleet_csv(path: Any) -> dict[str, Trajectory]:
    """A fleet run's trajectory.csv, one :class:`Trajectory` per vehicle (file order).

    Parameters
    ----------
    path : pathlib.Path
        The CSV file (header ``vehicle,t,x,y,vx,vy,ax,ay,coverage``).

    Returns
    -------
    dict of str to Trajectory

    Raises
    ------
    InputError
        A missing column, a cell that is not a finite number, a vehicle whose times do not
        increase, or fewer than two rows of a vehicle.
    """
    import csv
    from pathlib import Path

    name = str(path)
    with Path(path).open(encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0][: len(FLEET_COLUMNS)]) != FLEET_COLUMNS:
        raise InputError(Problem(name, "not a fleet trajectory (expected the header "
                                 f"{','.join(FLEET_COLUMNS)})"))
    per: dict[str, list[list[float]]] = {}
    for line, row in enumerate(rows[1:], start=2):
        try:
            values = [float(v) for v in row[1: len(FLEET_COLUMNS)]]
        except ValueError:
            raise InputError(Problem(name, "a cell is not a number", line=line)) from None
        if len(values) != len(FLEET_COLUMNS) - 1 or not all(math.isfinite(v) for v in values):
            raise InputError(Problem(name, "expected finite numbers in every column",
                                     line=line))
        per.setdefault(row[0], []).append(values)
    out = {}
    for vehicle, data in per.items():
        a = np.array(data)
        if len(a) < 2 or np.any(np.diff(a[:, 0]) <= 0):
            raise InputError(Problem(name, f"vehicle {vehicle!r}: need at least 2 rows with "
                                     "increasing times", "t"))
        out[vehicle] = Trajectory(t=a[:, 0], states=a[:, 1:5], controls=a[:, 5:7],
                                  coverage=a[:, 7])
    return out


def polyline_gap(ta: np.ndarray, pa: np.ndarray, tb: np.ndarray, pb: np.ndarray
                 ) -> tuple[float, float]:
    """Least distance between two timed polylines flown at the same time, and when.

    Each vehicle moves straight between its waypoints at the planned times and holds its
    last one after its last time (before its first time, its first one).

    Parameters
    ----------
    ta, tb : numpy.ndarray
        Waypoint times (s), increasing.
    pa, pb : numpy.ndarray
        Waypoint positions (n, 2) (m).

    Returns
    -------
    tuple of float
        (distance (m), time (s) of the interval it occurs in).
    """
    from uavmission.runner.fleet import segment_distance

    grid = np.union1d(ta, tb)

    def at(t: np.ndarray, tt: np.ndarray, pp: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, tt, pp[:, 0]), np.interp(t, tt, pp[:, 1])], axis=1)

    a, b = at(grid, ta, pa), at(grid, tb, pb)
    best, when = float(np.hypot(*(a[0] - b[0]))), float(grid[0])
    for k in range(len(grid) - 1):
        d = segment_distance(a[k], a[k + 1], b[k], b[k + 1])
        if d < best:
            best, when = d, float(grid[k])
    return best, when


def vehicle_mission(mission: Any, member: Any) -> Any:
    """The mission as one vehicle flies it: its limits, radius, altitude and start.

    Parameters
    ----------
    mission : Mission
        The fleet mission.
    member : FleetMember
        The vehicle.

    Returns
    -------
    Mission
        An unvalidated copy without ``fleet``.
    """
    veh = mission.vehicle.model_copy(update={"max_speed": member.max_speed,
                                             "max_accel": member.max_accel,
                                             "altitude": member.altitude})
    sensor = mission.sensor.model_copy(update={"footprint_radius": member.radius})
    start = mission.start.model_copy(update={"position": tuple(member.start[:2]),
                                              "velocity": tuple(member.start[2:])})
    return mission.model_copy(update={"vehicle": veh, "sensor": sensor, "start": start,
                                      "fleet": None})


def read_fleet_reference(path: Any) -> dict[str, Trajectory]:
    """A flown fleet's planned references: each vehicle's ``t, ref_x, ref_y, ref_vx,
    ref_vy`` columns (accelerations from their velocities, as
    :func:`~uavmission.exporters.readback.read_reference_csv` for one vehicle).

    Parameters
    ----------
    path : pathlib.Path
        A fleet ``simulate`` run's trajectory.csv.

    Returns
    -------
    dict of str to Trajectory

    Raises
    ------
    InputError
        A missing reference column, a cell that is not a finite number, or a vehicle
        whose times do not increase.
    """
    import csv
    from pathlib import Path

    from uavmission.exporters.readback import REFERENCE_COLUMNS

    name = str(path)
    with Path(path).open(encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    header = [h.strip() for h in rows[0]] if rows else []
    missing = [c for c in ("vehicle", *REFERENCE_COLUMNS) if c not in header]
    if missing:
        raise InputError(Problem(name, f"missing column(s) {', '.join(missing)}: not a flown "
                                 "fleet's table", line=1))
    cols = [header.index(c) for c in REFERENCE_COLUMNS]
    per: dict[str, list[list[float]]] = {}
    for line, row in enumerate(rows[1:], start=2):
        try:
            values = [float(row[c]) for c in cols]
        except (ValueError, IndexError):
            raise InputError(Problem(name, "a reference cell is not a number",
                                     line=line)) from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(Problem(name, "expected finite numbers in every reference "
                                     "column", line=line))
        per.setdefault(row[header.index("vehicle")], []).append(values)
    out = {}
    for vehicle, data in per.items():
        a = np.array(data)
        if len(a) < 2 or np.any(np.diff(a[:, 0]) <= 0):
            raise InputError(Problem(name, f"vehicle {vehicle!r}: need at least 2 rows with "
                                     "increasing times", "t"))
        acc = np.diff(a[:, 3:5], axis=0) / np.diff(a[:, 0])[:, None]
        out[vehicle] = Trajectory(t=a[:, 0], states=a[:, 1:5],
                                  controls=np.vstack([acc, acc[-1:]]), coverage=np.zeros(0))
    return out


def fleet_run_source(run: Any, source: str = "planned"
                     ) -> tuple[LoadedMission, dict[str, Trajectory], Any, float] | None:
    """A fleet run folder's mission and trajectories (None when RUN is not a fleet run).

    A ``plan`` run's rows are its plan; of a ``simulate`` run, ``source`` picks the planned
    reference each vehicle was told to fly (re-timed within its v_max where it restarts
    from the estimate) or its flown path (smoothed and re-timed), as for one vehicle.

    Parameters
    ----------
    run : pathlib.Path
        A run folder or a mission file.
    source : {"planned", "flown"}
        Which trajectory of a simulate run.

    Returns
    -------
    tuple or None
        (mission, trajectories by vehicle, default BASE, the run's keep-in margin (m)).

    Raises
    ------
    InputError
        ``--source flown`` of a run that was not flown, or a bad trajectory.csv.
    """
    from pathlib import Path

    from uavmission.api.export import _navigation_margin, _only_planned
    from uavmission.config.loader import load_mission
    from uavmission.exporters.flown import retime_reference, smooth_and_retime

    run = Path(run)
    if run.is_dir() and (run / "mission.yaml").is_file() and (run / "trajectory.csv").is_file():
        table = run / "trajectory.csv"
        with table.open(encoding="utf-8") as fh:
            head = fh.readline()
        if not head.startswith("vehicle,"):
            return None
        loaded = load_mission(run / "mission.yaml")
        margin = _navigation_margin(run, loaded.mission)
        trajs = read_fleet_csv(table)
        if "ref_x" not in head.split(","):
            _only_planned(source, f"{run} (a plan run)")
            return loaded, trajs, run / "mission", margin
        vmax = {m.name: m.max_speed for m in fleet_members(loaded.mission)}
        for n in trajs:
            if n not in vmax:
                raise InputError(Problem(str(table), f"vehicle {n!r} of trajectory.csv is "
                                         "not in the mission's fleet"))
        if source == "flown":
            trajs = {n: smooth_and_retime(tr, vmax[n]) for n, tr in trajs.items()}
        else:
            trajs = {n: retime_reference(tr, vmax[n])[0]
                     for n, tr in read_fleet_reference(table).items()}
        return loaded, trajs, run / "mission", margin
    if run.is_file() and run.suffix.lower() in (".yaml", ".yml"):
        loaded = load_mission(run)
        if getattr(loaded.mission, "fleet", None) is None:
            return None
        _only_planned(source, f"{run} (a mission file, planned first)")
        import tempfile

        from uavmission.exporters.build import require_origin

        require_origin(loaded.mission, str(run))  # fail before spending time planning

        from uavmission.api.plan import run_plan

        with tempfile.TemporaryDirectory(prefix="uavmission-export-") as tmp:
            run_plan(loaded, Path(tmp) / "run", record=False)
            trajs = read_fleet_csv(Path(tmp) / "run" / "trajectory.csv")
        return loaded, trajs, Path.cwd() / run.stem, _navigation_margin(run, loaded.mission)
    return None


def export_fleet(run: Any, options: Any, formats: list[str],
                 progress: Any = None) -> Any:
    """export-waypoints of a fleet run: ``BASE-<name>.<ext>`` per vehicle, each checked as
    a single vehicle's export (area, no-fly zones, limits) and, segment by segment in
    time, against every other vehicle's exported path (the fleet's separation).

    Parameters
    ----------
    run : pathlib.Path
        A fleet run folder or a fleet mission file.
    options : ExportOptions
        As for :func:`uavmission.api.export.export_waypoints`.
    formats : list of str
        Checked format names.
    progress : callable, optional
        Called with a line of text.

    Returns
    -------
    ExportResult or None
        None when RUN is not a fleet run.

    Raises
    ------
    InputError
        A vehicle's export fails its checks, or two exported paths come closer than the
        separation.
    """
    from pathlib import Path

    from uavmission.api.export import ExportResult
    from uavmission.exporters import EXPORTERS
    from uavmission.exporters.build import build_export, describe_selection, output_paths
    from uavmission.exporters.items import mission_items
    from uavmission.util.atomic import atomic_write_text
    from uavmission.util.run_folder import refuse_run_files

    found = fleet_run_source(run, getattr(options, "source", "planned"))
    if found is None:
        return None
    loaded, trajs, default_base, margin = found
    mission = loaded.mission
    members = {m.name: m for m in fleet_members(mission)}
    base = Path(options.base) if options.base else default_base
    suffixes = {cls.suffix for cls in EXPORTERS.values()}
    if base.suffix in suffixes:
        base = base.with_suffix("")
    exports, paths = {}, {}
    for name, traj in trajs.items():
        if name not in members:
            raise InputError(Problem(str(run), f"vehicle {name!r} of trajectory.csv is not "
                                     "in the mission's fleet"))
        if progress:
            progress(f"building the waypoints of {name}")
        exports[name] = build_export(
            vehicle_mission(mission, members[name]), traj, file=str(loaded.path),
            every=options.every, tolerance=options.tolerance, end=options.end,
            firmware=options.firmware, speed_tolerance=options.speed_tolerance,
            acceptance=options.acceptance, margin=margin)
        paths[name] = output_paths(Path(f"{base}-{name}"), formats)
    sep = float(mission.fleet.separation)
    names = list(exports)
    problems = []
    for j, b in enumerate(names):
        for a in names[:j]:
            wa, wb = exports[a].waypoints, exports[b].waypoints
            d, when = polyline_gap(wa.t, wa.xy, wb.t, wb.xy)
            if d < sep * (1.0 - 1e-9):
                problems.append(Problem(str(paths[b][0]), f"its path comes within {d:.3g} m "
                                        f"of {a!r}'s near t = {when:.2f} s, closer than the "
                                        f"separation {sep:g} m (export with a smaller "
                                        "--every or --tolerance)", "fleet.separation"))
    if problems:
        raise InputError(problems)
    texts = {n: [EXPORTERS[f]().render(exports[n]) for f in formats] for n in names}
    written = []
    for n in names:
        for path, text in zip(paths[n], texts[n], strict=True):
            refuse_run_files(path, "--output")
            try:
                atomic_write_text(path, text)
            except OSError as exc:
                from uavmission.errors import RunError

                raise RunError(f"cannot write {path}: {exc.strerror or exc}") from None
            written.append(path)
    all_items = [mission_items(e) for e in exports.values()]
    return ExportResult(
        files=written, count=sum(len(e.waypoints) for e in exports.values()),
        items=sum(len(i) for i in all_items),
        max_deviation=max(e.max_deviation for e in exports.values()),
        selection=describe_selection(options.every, options.tolerance),
        cruise_speed=max(e.cruise_speed for e in exports.values()),
        mission_name=mission.name, source=f"fleet of {len(names)}",
        notes=list(loaded.notes) + [f"one file per vehicle: {', '.join(names)}"],
        speed_items=sum(1 for i in all_items for it in i if it.command == 178),
        acceptance_radius=min(e.acceptance_radius for e in exports.values()))
