"""Building a :class:`~uavmission.exporters.base.WaypointExport` from a mission and its
planned trajectory: pick the waypoints (every N seconds or Ramer–Douglas–Peucker), place
them on Earth with the mission's ``origin``, and run every safety check. No I/O.

Also the checks of the export's options (selection, formats) and the files' names, so
that every caller refuses the same things with the same message.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.config.limits import check_cli_limits, check_waypoint_count
from uavmission.config.model import Mission
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.exporters import EXPORTERS
from uavmission.exporters.base import (
    EndAction,
    FenceZone,
    Firmware,
    WaypointExport,
    Waypoints,
)
from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic
from uavmission.exporters.safety import (
    Zone,
    check_waypoints,
    ensure_safe,
    points_clear,
    segment_clear,
    within_margin,
)
from uavmission.exporters.selection import max_deviation, refine, select_every, select_rdp

DEFAULT_EVERY_S = 0.5  # the thesis' field trials: a waypoint every five 0.1 s steps (2.6.6)
# Consecutive legs share one DO_CHANGE_SPEED while their planned speeds span at most this
# (m/s); the merged speed is the group's length over its planned time, so the group keeps
# the plan's timing and no leg is flown more than this off its own planned speed.
DEFAULT_SPEED_TOLERANCE = 0.25
# NAV_WAYPOINT acceptance radius = this fraction of the footprint radius r (docs/exports.md).
DEFAULT_ACCEPTANCE_FRACTION = 0.5
# PX4 reads a DO_CHANGE_SPEED of 0 as "back to the default cruise speed" (MPC_XY_CRUISE,
# 5 m/s): a hovering leg is sent this instead (m/s).
MIN_LEG_SPEED = 0.1
CLI = "command line"  # the "file" of a problem with an option
ORIGIN_EXAMPLE = "origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}"


# ----------------------------------------------------------------------------- options
def check_selection(every: float | None, tolerance: float | None) -> None:
    """Refuse a waypoint selection that is ambiguous or not a positive number.

    Parameters
    ----------
    every : float or None
        Seconds between waypoints (``--every``).
    tolerance : float or None
        Ramer–Douglas–Peucker tolerance in metres (``--tolerance``).

    Raises
    ------
    InputError
        For both given, or either one not a finite positive number.
    """
    if every is not None and tolerance is not None:
        raise InputError(Problem(CLI, "give either --every SECONDS or --tolerance METRES, "
                                      "not both"))
    if every is not None and not (math.isfinite(every) and every > 0):
        raise InputError(Problem(CLI, f"--every must be a positive number of seconds, got "
                                      f"{every:g}"))
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise InputError(Problem(CLI, f"--tolerance must be a positive number of metres, got "
                                      f"{tolerance:g}"))


def check_flight_options(speed_tolerance: float | None, acceptance: float | None) -> None:
    """Refuse a speed tolerance or an acceptance fraction that is not a usable number.

    Parameters
    ----------
    speed_tolerance : float or None
        ``--speed-tolerance`` (m/s), ≥ 0.
    acceptance : float or None
        ``--acceptance`` as a fraction of the footprint radius, > 0 and ≤ 10.

    Raises
    ------
    InputError
        Naming the option.
    """
    if speed_tolerance is not None and not (math.isfinite(speed_tolerance)
                                            and speed_tolerance >= 0):
        raise InputError(Problem(CLI, "must be a number of m/s ≥ 0, got "
                                      f"{speed_tolerance:g}", "--speed-tolerance"))
    if acceptance is not None and not (math.isfinite(acceptance) and 0 < acceptance <= 10):
        raise InputError(Problem(CLI, "must be a fraction of the footprint radius in (0, 10], "
                                      f"got {acceptance:g}", "--acceptance"))


def merge_leg_speeds(xy: np.ndarray, t: np.ndarray, tolerance: float,
                     max_speed: float) -> np.ndarray:
    """Piecewise-constant leg speeds: runs of legs whose planned speeds span ≤ ``tolerance``.

    Each leg's planned speed is its length over its planned time; a run of consecutive
    legs is flown at its total length over its total time (so the run keeps the plan's
    timing), between :data:`MIN_LEG_SPEED` and ``max_speed``.

    Parameters
    ----------
    xy : numpy.ndarray
        (n, 2) waypoints (m).
    t : numpy.ndarray
        (n,) their planned times (s), increasing.
    tolerance : float
        Largest spread of planned speeds within one run (m/s); 0 gives every leg its own.
    max_speed : float
        The vehicle's speed limit (m/s).

    Returns
    -------
    numpy.ndarray
        (n - 1,) commanded speeds (m/s).
    """
    dist = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    dt = np.diff(np.asarray(t, dtype=float))
    raw = dist / dt
    out = np.empty(len(raw))
    start = 0
    lo = hi = raw[0] if len(raw) else 0.0
    for i in range(1, len(raw) + 1):
        if i < len(raw):
            lo2, hi2 = min(lo, raw[i]), max(hi, raw[i])
            if hi2 - lo2 <= tolerance + 1e-12:
                lo, hi = lo2, hi2
                continue
        out[start:i] = dist[start:i].sum() / dt[start:i].sum()
        if i < len(raw):
            start, lo, hi = i, raw[i], raw[i]
    return np.clip(out, MIN_LEG_SPEED, max(max_speed, MIN_LEG_SPEED))


def describe_selection(every: float | None, tolerance: float | None) -> str:
    """How the waypoints are picked, in words.

    Parameters
    ----------
    every : float or None
        Seconds between waypoints; :data:`DEFAULT_EVERY_S` when neither is given.
    tolerance : float or None
        Ramer–Douglas–Peucker tolerance in metres.

    Returns
    -------
    str
        E.g. ``"every 0.5 s"`` or ``"Ramer–Douglas–Peucker within 1 m"``.
    """
    if tolerance is not None:
        return f"Ramer–Douglas–Peucker within {tolerance:g} m"
    return f"every {every or DEFAULT_EVERY_S:g} s"


def check_formats(formats: Sequence[str]) -> list[str]:
    """The requested formats, each once, in order (``qgc-plan`` when none is given).

    Parameters
    ----------
    formats : sequence of str
        Keys of :data:`uavmission.exporters.EXPORTERS`.

    Returns
    -------
    list of str

    Raises
    ------
    InputError
        For a format that is not a key of ``EXPORTERS``.
    """
    unique = list(dict.fromkeys(formats)) or ["qgc-plan"]
    unknown = [f for f in unique if f not in EXPORTERS]
    if unknown:
        raise InputError(Problem(CLI, f"unknown format(s) {', '.join(unknown)}; choose from "
                                      f"{', '.join(EXPORTERS)}"))
    return unique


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


# ----------------------------------------------------------------------------- building
def require_origin(mission: Mission, file: str) -> GeoOrigin:
    """The mission's ``origin``, which places its local metres on Earth.

    Parameters
    ----------
    mission : Mission
        The mission.
    file : str
        The mission's name in messages.

    Returns
    -------
    GeoOrigin
        WGS84 latitude and longitude of the local (0, 0), and home's altitude (m AMSL).

    Raises
    ------
    InputError
        Naming ``file`` and ``origin`` when the mission has none.
    """
    if mission.origin is None:
        raise InputError(Problem(
            file, "the mission has no origin, so its local metres cannot be placed on Earth; "
                  f"add the WGS84 position of the local (0, 0) and home's altitude above sea "
                  f"level, e.g. `{ORIGIN_EXAMPLE}`", path="origin"))
    o = mission.origin
    return GeoOrigin(o.lat, o.lon, o.alt)


def _zones(mission: Mission) -> tuple[Zone | None, list[Zone]]:
    """The mission's area and no-fly zones as the safety checks take them."""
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
    if mission.area is not None:  # holes: never entered, checked like no-fly polygons
        no_fly += [Zone(f"hole {i}", f"area.holes[{i}]", vertices=h)
                   for i, h in enumerate(mission.area.hole_vertices())]
    return area, no_fly


def _fence(area: Zone | None, no_fly: list[Zone], origin: GeoOrigin, up: float) -> list[FenceZone]:
    """The zones in WGS84: the area as an inclusion fence (non-convex allowed), each hole
    and no-fly zone an exclusion."""
    out = []
    for zone, inclusion in ([(area, True)] if area else []) + [(z, False) for z in no_fly]:
        if zone.vertices is not None:
            lat, lon, _ = enu_to_geodetic(zone.vertices, origin, up)
            out.append(FenceZone(zone.label, inclusion, polygon=np.stack([lat, lon], axis=1),
                                 hole=zone.field.startswith("area.holes")))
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
    speed_tolerance: float | None = None,
    acceptance: float | None = None,
    source: dict[str, Any] | None = None,
    margin: float = 0.0,
) -> WaypointExport:
    """Select, geolocate and safety-check the waypoints (no I/O).

    Each leg is flown at its planned speed (:func:`merge_leg_speeds`, a
    ``DO_CHANGE_SPEED`` wherever it changes by more than ``speed_tolerance``); the file's
    default speed is the mean planned speed along the waypoints (:func:`_cruise_speed`).

    Parameters
    ----------
    mission : Mission
        The run's mission: origin, area, no-fly zones, altitude, speed limit.
    trajectory : Trajectory
        The planned (or flown) trajectory.
    file : str
        The mission's name in messages.
    every, tolerance : float or None
        A waypoint every ``every`` seconds (default :data:`DEFAULT_EVERY_S`), or the
        fewest planned positions whose polyline stays within ``tolerance`` metres of the
        plan (Ramer–Douglas–Peucker); exclusive.
    end : {"rtl", "land", "hold"}
        What the vehicle does after the last waypoint.
    firmware : {"px4", "ardupilot"}
        The autopilot the mission items are written for.
    speed_tolerance : float or None
        Spread of planned leg speeds sharing one ``DO_CHANGE_SPEED`` (m/s); default
        :data:`DEFAULT_SPEED_TOLERANCE`.
    acceptance : float or None
        Acceptance radius as a fraction of the footprint radius; default
        :data:`DEFAULT_ACCEPTANCE_FRACTION`.
    source : dict or None
        Figures of the source trajectory, embedded in the ``.plan``.
    margin : float
        The run's navigation margin k·σ_h (m): waypoints closer than this to a boundary
        are counted (:func:`~uavmission.exporters.safety.within_margin`).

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
    check_selection(every, tolerance)
    check_flight_options(speed_tolerance, acceptance)
    check_cli_limits(every=every, tolerance=tolerance,
                     sample_time=float(mission.planner.sample_time))
    origin = require_origin(mission, file)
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
    close = within_margin(xy, area, no_fly, margin)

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
        leg_speeds=merge_leg_speeds(
            xy, t, DEFAULT_SPEED_TOLERANCE if speed_tolerance is None else speed_tolerance,
            float(mission.vehicle.max_speed)),
        within_margin=close,
        acceptance_radius=(DEFAULT_ACCEPTANCE_FRACTION if acceptance is None else acceptance)
        * float(mission.sensor.footprint_radius),
        source=source,
    )
