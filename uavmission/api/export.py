"""Use case: turn a planned (or simulated) run into waypoint files real tools load.

``export_waypoints(run, options)`` reads RUN (a run folder, its ``run.mcap``, or a mission
file that is planned first), builds and checks the waypoints
(:func:`uavmission.exporters.build.build_export`), and only then writes the requested
files, each atomically. No printing: progress goes through the ``progress`` callback, the
outcome is an :class:`ExportResult`.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.config.loader import LoadedMission, load_mission
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.exporters import EXPORTERS, EndAction, Firmware
from uavmission.exporters.build import (
    DEFAULT_EVERY_S,
    build_export,
    check_flight_options,
    check_formats,
    check_selection,
    describe_selection,
    output_paths,
    require_origin,
)
from uavmission.exporters.flown import retime_reference, smooth_and_retime
from uavmission.exporters.items import mission_items
from uavmission.exporters.readback import (
    MISSION_COPY,
    RUN_MCAP,
    TRAJECTORY_CSV,
    has_reference,
    read_reference_csv,
    read_run_folder,
    read_run_log,
    read_trajectory_csv,
)
from uavmission.util.atomic import atomic_write_text
from uavmission.util.run_folder import refuse_run_files
from uavmission.util.signals import Terminated

# Moved to the exporters; still importable from here.
__all__ = ["DEFAULT_EVERY_S", "ExportOptions", "ExportResult", "RunInput", "build_export",
           "export_waypoints", "output_paths", "read_run_input", "read_trajectory_csv"]

DEFAULT_BASE_NAME = "mission"
MISSION_SUFFIXES = (".yaml", ".yml")

Progress = Callable[[str], None]
CLI_FILE = "command line"


def trajectory_coverage(mission: Any, positions: np.ndarray) -> np.ndarray:
    """H_k (2.20) along ``positions`` on the mission's coverage grid (the loop's metric).

    Parameters
    ----------
    mission : Mission
        The mission (map, footprint, grid).
    positions : numpy.ndarray
        (K, 2) positions, one per sample (m).

    Returns
    -------
    numpy.ndarray
        (K,) covered mass after each position.
    """
    from uavmission.api.problem import coverage_problem
    from uavmission.core.coverage import CoverageGrid

    problem = coverage_problem(mission)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    return grid.add_path(np.asarray(positions, dtype=float))


def source_figures(source: RunInput, run: str) -> dict[str, Any]:
    """What the ``.plan`` records of the trajectory it was made from: the run, which
    trajectory, T, and that trajectory's H(T) and mean coverage over T.

    A plan run's table carries H_k; a simulate run's planned reference (or a smoothed
    flown path) is evaluated on the mission's coverage grid (:func:`trajectory_coverage`).

    Parameters
    ----------
    source : RunInput
        The run read back.
    run : str
        RUN as given.

    Returns
    -------
    dict
        ``run``, ``source``, ``duration_s``, ``coverage_final``, ``coverage_mean``.
    """
    traj = source.trajectory
    duration = _run_duration(Path(run), float(source.loaded.mission.planner.duration))
    coverage = traj.coverage
    if len(coverage) != len(traj) or not np.all(np.isfinite(coverage)):
        coverage = trajectory_coverage(source.loaded.mission, traj.positions)
    final, mean = coverage_over(traj.t - traj.t[0], coverage, duration)
    return {"run": run, "source": source.source, "mission": source.loaded.mission.name,
            "duration_s": duration, "coverage_final": final, "coverage_mean": mean}


def _run_duration(run: Path, default: float) -> float:
    """T the run was made with (its summary's, a ``--duration`` override included)."""
    summary = (run if run.is_dir() else run.parent) / "summary.json"
    try:
        value = json.loads(summary.read_text(encoding="utf-8"))["coverage_at_t"]["T"]
    except (OSError, ValueError, KeyError, TypeError):
        return default
    return float(value) if isinstance(value, int | float) and value > 0 else default


def coverage_over(t: np.ndarray, coverage: np.ndarray, duration: float) -> tuple[float, float]:
    """H(T) and the mean of H over [0, T] of a (possibly unevenly timed) coverage curve.

    Parameters
    ----------
    t : numpy.ndarray
        Times from 0 (s), increasing.
    coverage : numpy.ndarray
        H at those times.
    duration : float
        T (s); a curve that ends before T holds its last value.

    Returns
    -------
    tuple of float
        (H(T), mean of H over T).
    """
    grid = np.linspace(0.0, duration, 2001)
    h = np.interp(grid, t, coverage)
    return float(h[-1]), float(np.trapezoid(h, grid) / duration)


@dataclass(frozen=True)
class ExportOptions:
    """What to write and how to pick the waypoints (``every`` and ``tolerance`` exclusive).

    Parameters
    ----------
    formats : sequence of str
        Keys of :data:`uavmission.exporters.EXPORTERS` (``"qgc-plan"``, ``"qgc-wpl"``,
        ``"csv"``, ``"geojson"``, ...); each is written once, in order.
    base : pathlib.Path or None
        BASE of ``BASE.csv``, ``BASE.plan``, ...; default ``RUN/mission`` (for a mission
        file, its stem in the working directory).
    every : float or None
        A waypoint every ``every`` seconds of the plan (s); default
        :data:`DEFAULT_EVERY_S` when ``tolerance`` is not given.
    tolerance : float or None
        Ramer–Douglas–Peucker: keep the fewest planned positions whose polyline stays
        within ``tolerance`` metres of the plan (m).
    end : {"rtl", "land", "hold"}
        What the vehicle does after the last waypoint.
    firmware : {"px4", "ardupilot"}
        The autopilot the mission items are written for.
    source : {"planned", "flown"}
        Of a ``simulate`` run: its planned reference (the ``ref_*`` columns, default) or
        its flown path, smoothed and re-timed within the speed limit
        (:func:`~uavmission.exporters.flown.smooth_and_retime`). A plan run (or a mission
        file) has only the planned trajectory: ``"flown"`` is refused there.
    speed_tolerance : float or None
        Spread of planned leg speeds that share one ``DO_CHANGE_SPEED`` (m/s); default
        :data:`~uavmission.exporters.build.DEFAULT_SPEED_TOLERANCE`.
    acceptance : float or None
        Waypoint acceptance radius as a fraction of the footprint radius; default
        :data:`~uavmission.exporters.build.DEFAULT_ACCEPTANCE_FRACTION`.
    """

    formats: Sequence[str] = ("qgc-plan",)
    base: Path | None = None
    every: float | None = None
    tolerance: float | None = None
    end: EndAction = "rtl"
    firmware: Firmware = "px4"
    source: str = "planned"
    speed_tolerance: float | None = None
    acceptance: float | None = None


@dataclass(frozen=True)
class ExportResult:
    r"""What was written and what the waypoints look like.

    Parameters
    ----------
    files : list of pathlib.Path
        Every file written, in the order of the requested formats.
    count : int
        Waypoints, the takeoff point included.
    items : int
        Mission items in the ``.plan`` / ``.waypoints`` (takeoff, waypoints, end action).
    max_deviation : float
        Largest distance of a planned position from the waypoint segment that covers it
        in time (m).
    selection : str
        How the waypoints were picked, e.g. ``"every 0.5 s"`` or
        ``"Ramer–Douglas–Peucker within 1 m"``.
    cruise_speed : float
        The mission's one speed (m/s): the waypoint polyline's length over the plan's
        duration, capped at the vehicle's ``max_speed``,

        .. math::

            v_c = \min\Big(\frac{1}{t_{k_n} - t_{k_0}} \sum_{i=1}^{n}
            \lVert \varphi_{k_i} - \varphi_{k_{i-1}} \rVert, \; v_{\max}\Big)
    mission_name : str
        The mission's ``name``.
    source : str
        What RUN was: ``"run folder"``, ``"run log"`` or ``"mission file (planned)"``,
        with the trajectory taken (``"planned reference"`` / ``"flown, smoothed"``) for a
        simulate run.
    notes : list of str
        The mission loader's notes and what the safety refinement added.
    speed_items : int
        ``DO_CHANGE_SPEED`` items in the ``.plan`` / ``.waypoints``.
    acceptance_radius : float
        The waypoints' acceptance radius (m).
    """

    files: list[Path]
    count: int
    items: int
    max_deviation: float
    selection: str
    cruise_speed: float
    mission_name: str
    source: str
    notes: list[str] = field(default_factory=list)
    speed_items: int = 0
    acceptance_radius: float = 0.0


@dataclass(frozen=True)
class RunInput:
    """The mission and planned trajectory of RUN, as :func:`read_run_input` found them.

    Parameters
    ----------
    loaded : LoadedMission
        The run's mission (its ``mission.yaml``, the log's copy, or the mission file).
    trajectory : Trajectory
        The planned (or flown) trajectory.
    mission_file : str
        The mission's name in messages (a file, or ``"RUN.mcap (mission)"``).
    default_base : pathlib.Path
        BASE of the exported files when ``--output`` is not given.
    source : str
        What RUN was: ``"run folder"``, ``"run log"`` or ``"mission file (planned)"``.
    """

    loaded: LoadedMission
    trajectory: Trajectory
    mission_file: str
    default_base: Path
    source: str


def _navigation_margin(run: Path, mission: Any) -> float:
    """The margin k·σ_h the run was planned with: its summary's, else the mission's."""
    summary = (run if run.is_dir() else run.parent) / "summary.json"
    if summary.is_file():
        try:
            value = json.loads(summary.read_text(encoding="utf-8")).get("navigation_margin_m")
        except (OSError, ValueError, AttributeError):
            value = None
        if isinstance(value, int | float) and math.isfinite(value):
            return float(value)
    sim = getattr(mission, "simulation", None)
    return sim.gps.margin() if sim is not None else 0.0


def _plan_first(loaded: LoadedMission, progress: Progress | None) -> Trajectory:
    try:
        from uavmission.api.plan import run_plan
    except ImportError:
        raise RunError("exporting a mission file plans it first, but the planner use case "
                       "(uavmission.api.plan) is not available; run `uavmission plan` and "
                       "export the run folder") from None
    if progress:
        progress(f"planning {loaded.path} with its own settings first")
    reported = [-1]

    def steps(done: int, total: int) -> None:
        # Every 10 %: the export's progress lines are text, not a bar.
        tenth = 10 * done // max(total, 1)
        if progress and tenth > reported[0]:
            reported[0] = tenth
            progress(f"planning: step {done} of {total}")

    with tempfile.TemporaryDirectory(prefix="uavmission-export-") as tmp:
        result = run_plan(loaded, Path(tmp), progress=steps, record=False)
    if getattr(result, "interrupted", False):  # nothing is exported: stop as asked
        name = next((n for n in ("SIGINT", "SIGHUP") if n in result.stop_reason), "SIGTERM")
        raise KeyboardInterrupt if name == "SIGINT" else Terminated(name)
    return result.trajectory


SOURCES = ("planned", "flown")


def _check_source(source: str) -> None:
    if source not in SOURCES:
        raise InputError(Problem(CLI_FILE, f"must be one of {', '.join(SOURCES)}, got "
                                           f"{source!r}", "--source"))


def _only_planned(source: str, what: str) -> None:
    """``--source flown`` on something that was never flown is an error, not a silent
    synonym: the user asked for a flight that does not exist."""
    if source == "flown":
        raise InputError(Problem(CLI_FILE, f"{what} has only the planned trajectory, nothing "
                                           "was flown; use --source planned (the default) or "
                                           "export a `uavmission simulate` run folder",
                                 "--source"))


def _folder_trajectory(run: Path, source: str, mission: Any, fallback: Trajectory
                       ) -> tuple[Trajectory, str]:
    """The trajectory of a run folder for ``source``, and how it is named."""
    table = run / TRAJECTORY_CSV
    if not table.is_file() or not has_reference(table):
        _only_planned(source, f"{run} (a plan run)")
        return fallback, "run folder"
    if source == "planned":
        ref, added = retime_reference(read_reference_csv(table),
                                      float(mission.vehicle.max_speed))
        what = "run folder, planned reference"
        if added > 0.0:
            what += f" (re-timed +{added:.2f} s where it restarts from the estimate)"
        return ref, what
    return (smooth_and_retime(fallback, float(mission.vehicle.max_speed)),
            "run folder, flown path (smoothed, re-timed)")


def read_run_input(run: Path, progress: Progress | None = None,
                   source: str = "planned") -> RunInput:
    """Mission and trajectory of RUN: a run folder, its run.mcap, or a mission file.

    A run folder is read by :func:`~uavmission.exporters.readback.read_run_folder` (its
    ``trajectory.csv`` or, without one, its ``run.mcap``); a mission file is planned
    first, with its own settings, into a temporary folder.

    Parameters
    ----------
    run : pathlib.Path
        A run folder, a ``.mcap`` run log, or a mission file (``.yaml`` / ``.yml``).
    progress : callable or None
        Called with a line of text while a mission file is planned.
    source : {"planned", "flown"}
        Which trajectory of a simulate run (see :class:`ExportOptions`).

    Returns
    -------
    RunInput

    Raises
    ------
    InputError
        For a path that does not exist or is none of the three, an invalid mission, a bad
        trajectory.csv or run log, or (for a mission file) a missing ``origin``.
    RunError
        When reading a log or planning needs a part of the package that is not available.
    KeyboardInterrupt, Terminated
        When planning a mission file was stopped by SIGINT, or by SIGTERM / SIGHUP.
    """
    _check_source(source)
    run = Path(run)
    if run.is_dir():
        if not (run / MISSION_COPY).is_file() and (run / RUN_MCAP).is_file():
            return read_run_input(run / RUN_MCAP, progress, source)  # the log holds the mission
        loaded, trajectory = read_run_folder(run)
        trajectory, what = _folder_trajectory(run, source, loaded.mission, trajectory)
        return RunInput(loaded, trajectory, str(run / MISSION_COPY), run / DEFAULT_BASE_NAME,
                        what)
    if not run.exists():
        raise InputError(Problem(str(run), "no such file or folder"))
    if run.suffix == ".mcap":
        if (run.parent / TRAJECTORY_CSV).is_file() and has_reference(run.parent /
                                                                      TRAJECTORY_CSV):
            raise InputError(Problem(str(run), "the log of a simulate run: export its run "
                                               f"folder {run.parent} instead (its "
                                               "trajectory.csv holds the planned reference)"))
        _only_planned(source, f"{run}")
        loaded, trajectory = read_run_log(run)
        return RunInput(loaded, trajectory, f"{run} (mission)", run.parent / DEFAULT_BASE_NAME,
                        "run log")
    if run.suffix.lower() in MISSION_SUFFIXES:
        _only_planned(source, f"{run} (a mission file, planned first)")
        loaded = load_mission(run)
        require_origin(loaded.mission, str(run))  # fail before spending time planning
        trajectory = _plan_first(loaded, progress)
        # Planned into a temporary folder; the files land in the working directory.
        return RunInput(loaded, trajectory, str(run), Path.cwd() / run.stem,
                        "mission file (planned)")
    raise InputError(Problem(str(run), "expected a run folder, a run.mcap or a mission file "
                                       "(.yaml)"))


def export_waypoints(
    run: str | Path, options: ExportOptions, *, progress: Progress | None = None
) -> ExportResult:
    """Read RUN, build and check the waypoints, then write every requested file.

    Every file is rendered before the first is written, and each is written atomically:
    a refusal or a failure leaves no file half-way.

    Parameters
    ----------
    run : str or pathlib.Path
        A run folder, its ``run.mcap``, or a mission file (planned first).
    options : ExportOptions
        The formats, the output BASE and the waypoint selection.
    progress : callable or None
        Called with a line of text per phase (reading, planning a mission file).

    Returns
    -------
    ExportResult

    Raises
    ------
    InputError
        For an unknown format, bad selection options, bad input (see
        :func:`read_run_input`), a failed safety check
        (:func:`~uavmission.exporters.build.build_export`), or an output that would
        overwrite one of the run's own files.
    RunError
        When a file cannot be written, or a needed part of the package is not available.
    """
    formats = check_formats(options.formats)
    check_selection(options.every, options.tolerance)
    check_flight_options(options.speed_tolerance, options.acceptance)
    _check_source(options.source)
    from uavmission.api.fleet import export_fleet  # a fleet: one file per vehicle (#18)

    fleet = export_fleet(Path(run), options, list(formats), progress)
    if fleet is not None:
        return fleet
    source = read_run_input(Path(run), progress, options.source)
    export = build_export(
        source.loaded.mission, source.trajectory, file=source.mission_file,
        every=options.every, tolerance=options.tolerance, end=options.end,
        firmware=options.firmware, speed_tolerance=options.speed_tolerance,
        acceptance=options.acceptance,
        source=source_figures(source, str(run)),
        margin=_navigation_margin(Path(run), source.loaded.mission),
    )
    paths = output_paths(Path(options.base) if options.base else source.default_base, formats)
    for path in paths:  # an export never overwrites a run's own files
        refuse_run_files(path, "--output")
    # Render everything first: a failure here leaves no file half-way.
    texts = [EXPORTERS[f]().render(export) for f in formats]
    for path, text in zip(paths, texts, strict=True):
        try:
            atomic_write_text(path, text)
        except OSError as exc:
            raise RunError(f"cannot write {path}: {exc.strerror or exc}") from None
    return ExportResult(
        files=paths,
        count=len(export.waypoints),
        items=len(mission_items(export)),
        max_deviation=export.max_deviation,
        selection=describe_selection(options.every, options.tolerance),
        cruise_speed=export.cruise_speed,
        mission_name=export.mission_name,
        source=source.source,
        speed_items=sum(1 for it in mission_items(export) if it.command == 178),
        acceptance_radius=export.acceptance_radius,
        notes=list(source.loaded.notes) + ([
            f"added {export.added_for_safety} waypoint(s) from the planned path where a "
            "straight segment would have cut a no-fly zone or left the area"
        ] if export.added_for_safety else []) + ([
            f"{export.within_margin} waypoint(s) lie within the run's navigation margin "
            "of the area's edge or a no-fly zone: with that navigation error the vehicle "
            "may cross it there"
        ] if export.within_margin else []),
    )
