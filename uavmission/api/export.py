"""Use case: turn a planned (or simulated) run into waypoint files real tools load.

``export_waypoints(run, options)`` reads RUN (a run folder, its ``run.mcap``, or a mission
file that is planned first), builds and checks the waypoints
(:func:`uavmission.exporters.build.build_export`), and only then writes the requested
files, each atomically. No printing: progress goes through the ``progress`` callback, the
outcome is an :class:`ExportResult`.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from uavmission.config.loader import LoadedMission, load_mission
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.exporters import EXPORTERS, EndAction, Firmware
from uavmission.exporters.build import (
    DEFAULT_EVERY_S,
    build_export,
    check_formats,
    check_selection,
    describe_selection,
    output_paths,
    require_origin,
)
from uavmission.exporters.items import mission_items
from uavmission.exporters.readback import (
    MISSION_COPY,
    RUN_MCAP,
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
    """

    formats: Sequence[str] = ("qgc-plan",)
    base: Path | None = None
    every: float | None = None
    tolerance: float | None = None
    end: EndAction = "rtl"
    firmware: Firmware = "px4"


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
        What RUN was: ``"run folder"``, ``"run log"`` or ``"mission file (planned)"``.
    notes : list of str
        The mission loader's notes and what the safety refinement added.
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


def read_run_input(run: Path, progress: Progress | None = None) -> RunInput:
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
    run = Path(run)
    if run.is_dir():
        if not (run / MISSION_COPY).is_file() and (run / RUN_MCAP).is_file():
            return read_run_input(run / RUN_MCAP, progress)  # the log holds the mission
        loaded, trajectory = read_run_folder(run)
        return RunInput(loaded, trajectory, str(run / MISSION_COPY), run / DEFAULT_BASE_NAME,
                        "run folder")
    if not run.exists():
        raise InputError(Problem(str(run), "no such file or folder"))
    if run.suffix == ".mcap":
        loaded, trajectory = read_run_log(run)
        return RunInput(loaded, trajectory, f"{run} (mission)", run.parent / DEFAULT_BASE_NAME,
                        "run log")
    if run.suffix.lower() in MISSION_SUFFIXES:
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
    source = read_run_input(Path(run), progress)
    export = build_export(
        source.loaded.mission, source.trajectory, file=source.mission_file,
        every=options.every, tolerance=options.tolerance, end=options.end,
        firmware=options.firmware,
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
        notes=list(source.loaded.notes) + ([
            f"added {export.added_for_safety} waypoint(s) from the planned path where a "
            "straight segment would have cut a no-fly zone or left the area"
        ] if export.added_for_safety else []),
    )
