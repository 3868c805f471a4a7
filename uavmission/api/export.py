"""Use case: turn a planned (or simulated) run into waypoint files real tools load.

``export_waypoints(run, options)`` reads RUN (a run folder, its ``run.mcap``, or a mission
file that is planned first), picks waypoints (every N seconds or Ramer–Douglas–Peucker),
converts them to WGS84 with the mission's ``origin``, runs every safety check, and only
then writes the requested files, each atomically. No printing: progress goes through the
``progress`` callback, the outcome is an :class:`ExportResult`.
"""

from __future__ import annotations

import csv
import math
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavmission.config.limits import check_cli_limits, check_waypoint_count
from uavmission.config.loader import LoadedMission, load_mission, load_mission_text
from uavmission.config.model import Mission
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.exporters import EXPORTERS, EndAction, FenceZone, Firmware, WaypointExport
from uavmission.exporters.base import Waypoints
from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic
from uavmission.exporters.items import mission_items
from uavmission.exporters.safety import (
    Zone,
    check_waypoints,
    ensure_safe,
    points_clear,
    segment_clear,
)
from uavmission.exporters.selection import max_deviation, refine, select_every, select_rdp
from uavmission.util.atomic import atomic_write_text
from uavmission.util.run_folder import refuse_run_files
from uavmission.util.signals import Terminated

DEFAULT_EVERY_S = 0.5  # the thesis' field trials: a waypoint every five 0.1 s steps (2.6.6)
DEFAULT_BASE_NAME = "mission"
TRAJECTORY_CSV = "trajectory.csv"
MISSION_COPY = "mission.yaml"
RUN_MCAP = "run.mcap"
MISSION_SUFFIXES = (".yaml", ".yml")
CLI = "command line"

ORIGIN_EXAMPLE = "origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}"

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


# ----------------------------------------------------------------------------- reading RUN
# Columns the export uses: times, positions (the waypoints), velocities (their speeds) and
# accelerations (the trajectory's controls). Each must be a finite number on every row.
USED_COLUMNS = ("t", "x", "y", "vx", "vy", "ax", "ay")
# Read when present, not used by an export: H_k (2.20). NaN is what a run whose coverage
# metric failed writes (its summary says "failed"), so NaN is kept; ±inf is refused.
COVERAGE_COLUMN = "coverage"
_SHOWN_CHARS = 20  # of a bad cell in a message


def _cell(text: str) -> str:
    text = text.strip()
    return repr(text if len(text) <= _SHOWN_CHARS else text[:_SHOWN_CHARS] + "…")


def _csv_rows(path: Path) -> list[list[str]]:
    """The rows of ``path``; a missing, unreadable or empty file is an ``InputError``."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(Problem(str(path), f"cannot read the trajectory ({exc})")) from None
    if not rows:
        raise InputError(Problem(str(path), "empty file, expected a trajectory with a header "
                                            "row"))
    return rows


def _column_indices(header: list[str], file: str) -> dict[str, int]:
    """Column name -> index for the used columns and, when present, coverage."""
    header = [h.strip() for h in header]
    missing = [c for c in USED_COLUMNS if c not in header]
    if missing:
        raise InputError(Problem(file, f"missing column(s) {', '.join(missing)} "
                                       f"(header must start t,x,y,vx,vy,ax,ay,coverage)", line=1))
    return {c: header.index(c) for c in (*USED_COLUMNS, COVERAGE_COLUMN) if c in header}


def _parse_row(row: list[str], cols: dict[str, int], file: str, line: int) -> list[float]:
    """The values of ``cols`` in ``row``, each checked (finite; coverage may be NaN)."""
    if len(row) <= max(cols.values()):
        raise InputError(Problem(file, f"not a row of numbers: {len(row)} field(s), the "
                                       f"header has at least {max(cols.values()) + 1}",
                                 line=line))
    values = []
    for name, i in cols.items():
        try:
            value = float(row[i])
        except ValueError:
            raise InputError(Problem(file, f"not a row of numbers: {_cell(row[i])} is not a "
                                           "number", name, line=line)) from None
        if not math.isfinite(value) and not (name == COVERAGE_COLUMN and math.isnan(value)):
            raise InputError(Problem(file, f"must be a finite number, got {_cell(row[i])}",
                                     name, line=line))
        values.append(value)
    return values


def read_trajectory_csv(path: Path) -> Trajectory:
    """Read and check a run folder's ``trajectory.csv``.

    The header names the columns (``t,x,y,vx,vy,ax,ay,coverage``; ``simulate`` and
    search-and-track add more, which are not read). Every row is checked as a mission
    file is: each used column a finite number, the times strictly increasing.

    Parameters
    ----------
    path : pathlib.Path
        The CSV file.

    Returns
    -------
    Trajectory
        Times, states ``[x, y, vx, vy]``, controls ``[ax, ay]`` and, when the file has the
        column, the coverage H_k (2.20) of each row.

    Raises
    ------
    InputError
        Naming the file (and the line and column where there is one) for an unreadable or
        empty file, a missing column, a cell that is not a number, a NaN or infinite value
        in a used column (an infinite coverage too), fewer than two rows, or a time that
        does not increase.
    """
    name = str(path)
    rows = _csv_rows(path)
    cols = _column_indices(rows[0], name)
    data = np.array([_parse_row(row, cols, name, line)
                     for line, row in enumerate(rows[1:], start=2)], dtype=float)
    if len(data) < 2:
        raise InputError(Problem(name, f"need at least 2 trajectory rows, got {len(data)}"))
    named = dict(zip(cols, data.T, strict=True))
    steps = np.diff(named["t"])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))  # data row k + 1 (line k + 3) does not follow row k
        raise InputError(Problem(name, f"must increase from row to row, got "
                                       f"{named['t'][k + 1]:g} after {named['t'][k]:g}", "t",
                                 line=k + 3))
    return Trajectory(
        t=named["t"],
        states=np.stack([named[c] for c in ("x", "y", "vx", "vy")], axis=1),
        controls=np.stack([named["ax"], named["ay"]], axis=1),
        coverage=named.get(COVERAGE_COLUMN, np.zeros(0)),
    )


def _read_mcap(path: Path) -> tuple[LoadedMission, Trajectory]:
    try:
        from uavmission.recording import read_run
    except ImportError:  # the recorder is an optional part of the build
        raise RunError("reading run.mcap needs uavmission.recording, which is not "
                       "available; export the run folder instead") from None
    log = read_run(path)
    loaded = load_mission_text(log.mission_text, file=f"{path} (mission)", path=path)
    return loaded, log.trajectory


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

    A run folder's trajectory is its ``trajectory.csv`` (read by
    :func:`read_trajectory_csv`) or, without one, its ``run.mcap``; a mission file is
    planned first, with its own settings, into a temporary folder.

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
        mission_path = run / MISSION_COPY
        if not mission_path.is_file():
            if (run / RUN_MCAP).is_file():  # the log holds the mission text too
                return read_run_input(run / RUN_MCAP, progress)
            raise InputError(Problem(str(run), f"not a run folder: no {MISSION_COPY} or "
                                               f"{RUN_MCAP} in it (give a folder written by "
                                               "`uavmission plan` or `simulate`, its run.mcap, "
                                               "or a mission file)"))
        loaded = load_mission(mission_path)
        if (run / TRAJECTORY_CSV).is_file():
            trajectory = read_trajectory_csv(run / TRAJECTORY_CSV)
        elif (run / RUN_MCAP).is_file():
            trajectory = _read_mcap(run / RUN_MCAP)[1]
        else:
            raise InputError(Problem(str(run), f"not a run folder: neither {TRAJECTORY_CSV} "
                                               f"nor {RUN_MCAP} in it"))
        return RunInput(loaded, trajectory, str(mission_path), run / DEFAULT_BASE_NAME,
                        "run folder")
    if not run.exists():
        raise InputError(Problem(str(run), "no such file or folder"))
    if run.suffix == ".mcap":
        loaded, trajectory = _read_mcap(run)
        return RunInput(loaded, trajectory, f"{run} (mission)", run.parent / DEFAULT_BASE_NAME,
                        "run log")
    if run.suffix.lower() in MISSION_SUFFIXES:
        loaded = load_mission(run)
        _require_origin(loaded.mission, str(run))  # fail before spending time planning
        trajectory = _plan_first(loaded, progress)
        # Planned into a temporary folder; the files land in the working directory.
        return RunInput(loaded, trajectory, str(run), Path.cwd() / run.stem,
                        "mission file (planned)")
    raise InputError(Problem(str(run), "expected a run folder, a run.mcap or a mission file "
                                       "(.yaml)"))


# ----------------------------------------------------------------------------- building
def _require_origin(mission: Mission, file: str) -> GeoOrigin:
    if mission.origin is None:
        raise InputError(Problem(
            file, "the mission has no origin, so its local metres cannot be placed on Earth; "
                  f"add the WGS84 position of the local (0, 0) and home's altitude above sea "
                  f"level, e.g. `{ORIGIN_EXAMPLE}`", path="origin"))
    o = mission.origin
    return GeoOrigin(o.lat, o.lon, o.alt)


def _check_selection(every: float | None, tolerance: float | None) -> None:
    if every is not None and tolerance is not None:
        raise InputError(Problem(CLI, "give either --every SECONDS or --tolerance METRES, "
                                      "not both"))
    if every is not None and not (math.isfinite(every) and every > 0):
        raise InputError(Problem(CLI, f"--every must be a positive number of seconds, got "
                                      f"{every:g}"))
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise InputError(Problem(CLI, f"--tolerance must be a positive number of metres, got "
                                      f"{tolerance:g}"))


def _zones(mission: Mission) -> tuple[Zone | None, list[Zone]]:
    area = None
    if mission.area is not None:
        area = Zone("area", "area", vertices=mission.area.vertices())
    no_fly = [
        Zone(z.label(i), f"no_fly[{i}]",
             center=np.asarray(z.center, float) if z.is_circle else None,
             radius=float(z.radius or 0.0),
             vertices=None if z.is_circle else z.vertices())
        for i, z in enumerate(mission.no_fly)
    ]
    return area, no_fly


def _fence(area: Zone | None, no_fly: list[Zone], origin: GeoOrigin, up: float) -> list[FenceZone]:
    out = []
    for zone, inclusion in ([(area, True)] if area else []) + [(z, False) for z in no_fly]:
        if zone.vertices is not None:
            lat, lon, _ = enu_to_geodetic(zone.vertices, origin, up)
            out.append(FenceZone(zone.label, inclusion, polygon=np.stack([lat, lon], axis=1)))
        else:
            lat, lon, _ = enu_to_geodetic(zone.center[None, :], origin, up)
            out.append(FenceZone(zone.label, inclusion, center=(float(lat[0]), float(lon[0])),
                                 radius=zone.radius))
    return out


def _check_trajectory(trajectory: Trajectory, file: str) -> None:
    """At least two samples; finite times, positions and velocities; increasing times."""
    if len(trajectory) < 2:
        raise InputError(Problem(file, "the trajectory has fewer than 2 samples"))
    # Velocities too: they are the waypoints' speeds (a run.mcap is not read through the
    # CSV reader's checks).
    if not (np.all(np.isfinite(trajectory.states)) and np.all(np.isfinite(trajectory.t))
            and np.all(np.diff(trajectory.t) > 0)):
        raise InputError(Problem(file, "the trajectory has non-finite positions, velocities "
                                       "or times, or times that do not increase"))


def _pick(trajectory: Trajectory, every: float | None, tolerance: float | None,
          area: Zone | None, no_fly: list[Zone]) -> tuple[np.ndarray, int]:
    """Indices of the waypoints in ``trajectory`` and how many the selection itself chose
    (the rest were added so that no segment cuts a zone)."""
    pos = trajectory.positions
    if tolerance is not None:
        kept = select_rdp(pos, tolerance)
    else:
        kept = select_every(trajectory.t, every if every is not None else DEFAULT_EVERY_S)
    # Where the path curves round a no-fly zone (or along the area's edge) the straight
    # segment between two waypoints can cut inside although every planned position is
    # clear: add the planned positions in between there. Where the plan itself is in a
    # zone nothing is added; the safety check reports it on the waypoints as selected.
    blocked = np.concatenate([[0], np.cumsum(~points_clear(pos, area, no_fly))])

    def segment_ok(i: int, j: int) -> bool:
        plan_crosses = blocked[j + 1] - blocked[i] > 0
        return plan_crosses or segment_clear(pos[i], pos[j], area, no_fly)

    selected = len(kept)
    check_waypoint_count(selected, "--tolerance" if tolerance is not None else "--every")
    return refine(kept, segment_ok), selected


def _cruise_speed(xy: np.ndarray, t: np.ndarray, max_speed: float) -> float:
    r"""The mission's one speed: flown at it, the waypoint polyline
    :math:`\varphi_{k_0}, \dots, \varphi_{k_n}` takes as long as the plan.

    .. math::

        v_c = \min\Big(\frac{1}{t_{k_n} - t_{k_0}} \sum_{i=1}^{n}
        \lVert \varphi_{k_i} - \varphi_{k_{i-1}} \rVert, \; v_{\max}\Big)

    (the mean is at most :math:`v_{\max}` once the waypoints passed the safety check; a
    polyline of zero length is flown at :math:`v_{\max}`).
    """
    length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    duration = float(t[-1] - t[0])
    cruise = length / duration if length > 0 else max_speed
    return min(cruise, max_speed)


def build_export(
    mission: Mission,
    trajectory: Trajectory,
    *,
    file: str,
    every: float | None = None,
    tolerance: float | None = None,
    end: EndAction = "rtl",
    firmware: Firmware = "px4",
) -> WaypointExport:
    """Select, geolocate and safety-check the waypoints (no I/O).

    The mission is flown at one speed, the mean planned speed along the waypoints
    (:func:`_cruise_speed`).

    Parameters
    ----------
    mission : Mission
        The run's mission: origin, area, no-fly zones, altitude, speed limit.
    trajectory : Trajectory
        The planned (or flown) trajectory.
    file : str
        The mission's name in messages.
    every, tolerance : float or None
        The selection, as in :class:`ExportOptions` (exclusive).
    end : {"rtl", "land", "hold"}
        What the vehicle does after the last waypoint.
    firmware : {"px4", "ardupilot"}
        The autopilot the mission items are written for.

    Returns
    -------
    WaypointExport
        Only when every check passed.

    Raises
    ------
    InputError
        Naming ``file`` for a missing origin, bad or out-of-limit options, too many
        waypoints, a trajectory that is too short, not finite or not increasing in time,
        or any safety problem of the waypoints (area, no-fly zones, speed).
    """
    _check_selection(every, tolerance)
    check_cli_limits(every=every, tolerance=tolerance,
                     sample_time=float(mission.planner.sample_time))
    origin = _require_origin(mission, file)
    _check_trajectory(trajectory, file)
    pos = trajectory.positions
    area, no_fly = _zones(mission)
    kept, selected = _pick(trajectory, every, tolerance, area, no_fly)
    xy = pos[kept]
    t = trajectory.t[kept]
    up = float(mission.vehicle.altitude)
    alt = np.full(len(kept), up)
    lat, lon, _ = enu_to_geodetic(xy, origin, up)

    ensure_safe(check_waypoints(
        xy, t, alt, area=area, no_fly=no_fly, max_speed=mission.vehicle.max_speed,
        file=file, latlon=np.stack([lat, lon], axis=1), return_home=end == "rtl",
    ))

    path_lat, path_lon, _ = enu_to_geodetic(pos, origin, up)
    return WaypointExport(
        mission_name=mission.name,
        waypoints=Waypoints(
            source_index=kept, t=t, xy=xy, lat=lat, lon=lon, alt=alt,
            speed=np.linalg.norm(trajectory.velocities[kept], axis=1),
        ),
        home=(float(lat[0]), float(lon[0]), float(origin.alt)),
        path_lat=path_lat,
        path_lon=path_lon,
        fence=_fence(area, no_fly, origin, up),
        cruise_speed=_cruise_speed(xy, t, float(mission.vehicle.max_speed)),
        end=end,
        firmware=firmware,
        max_deviation=max_deviation(pos, kept),
        added_for_safety=len(kept) - selected,
    )


# ----------------------------------------------------------------------------- writing
def output_paths(base: Path, formats: Sequence[str]) -> list[Path]:
    """``BASE`` + each format's suffix; a suffix already on BASE (``-o x.plan``) is dropped.

    Parameters
    ----------
    base : pathlib.Path
        BASE of the files, with or without one of the exporters' suffixes.
    formats : sequence of str
        Keys of :data:`uavmission.exporters.EXPORTERS`.

    Returns
    -------
    list of pathlib.Path
        One path per format, in order.
    """
    suffixes = {cls.suffix for cls in EXPORTERS.values()}
    if base.suffix in suffixes:
        base = base.with_suffix("")
    return [Path(f"{base}{EXPORTERS[f].suffix}") for f in formats]


def _formats(formats: Sequence[str]) -> list[str]:
    unique = list(dict.fromkeys(formats)) or ["qgc-plan"]
    unknown = [f for f in unique if f not in EXPORTERS]
    if unknown:
        raise InputError(Problem(CLI, f"unknown format(s) {', '.join(unknown)}; choose from "
                                      f"{', '.join(EXPORTERS)}"))
    return unique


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
        :func:`read_run_input`), a failed safety check (:func:`build_export`), or an
        output that would overwrite one of the run's own files.
    RunError
        When a file cannot be written, or a needed part of the package is not available.
    """
    formats = _formats(options.formats)
    _check_selection(options.every, options.tolerance)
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
    selection = (f"Ramer–Douglas–Peucker within {options.tolerance:g} m"
                 if options.tolerance is not None
                 else f"every {options.every or DEFAULT_EVERY_S:g} s")
    return ExportResult(
        files=paths,
        count=len(export.waypoints),
        items=len(mission_items(export)),
        max_deviation=export.max_deviation,
        selection=selection,
        cruise_speed=export.cruise_speed,
        mission_name=export.mission_name,
        source=source.source,
        notes=list(source.loaded.notes) + ([
            f"added {export.added_for_safety} waypoint(s) from the planned path where a "
            "straight segment would have cut a no-fly zone or left the area"
        ] if export.added_for_safety else []),
    )
