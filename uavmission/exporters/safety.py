"""Checks run on the waypoints BEFORE any file is written (pure numpy, no I/O).

An aircraft flies straight lines between waypoints, so every waypoint and every straight
segment between consecutive waypoints must lie inside the area and outside every no-fly
zone; the speed needed to keep the planned timing (distance / time between waypoints)
must not exceed ``vehicle.max_speed``; and the altitude above home must be positive.
With ``--end rtl`` the straight return leg from the last waypoint to home is checked too.

Boundaries get a tolerance of :data:`TOLERANCE_M` (1 cm): the planner's constraints are
active on the fence line and its solver meets them to ~1e-6, and a centimetre is far
below what GPS can hold. Anything that crosses by more is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.core import geometry
from uavmission.errors import InputError, Problem

TOLERANCE_M = 0.01
# distance / time may exceed max_speed by float rounding only.
SPEED_RTOL = 1e-6
# Segments touching a polygon's boundary are sampled every TOLERANCE_M (the distance to
# the boundary is 1-Lipschitz, so any crossing deeper than 1.5 cm is found) up to this many
# samples per segment.
MAX_SAMPLES = 20_000
MAX_PROBLEMS = 20


@dataclass(frozen=True)
class Zone:
    """A region in local metres: ``vertices`` (V, 2) or a circle ``center``/``radius``."""

    label: str
    field: str  # where it sits in the mission file, e.g. "no_fly[2]" or "area"
    vertices: np.ndarray | None = None
    center: np.ndarray | None = None
    radius: float = 0.0


def _boundary_distance(points: np.ndarray, v: np.ndarray) -> np.ndarray:
    a, b = v, np.roll(v, -1, axis=0)
    return np.min(geometry.distance_point_to_segment(points[:, None, :], a[None], b[None]), axis=1)


def _polygon_depth(points: np.ndarray, v: np.ndarray, *, outside: bool) -> np.ndarray:
    """How far each point lies inside (``outside=False``) or outside the polygon (m)."""
    inside = geometry.points_in_polygon(points, v)
    wrong_side = ~inside if outside else inside
    return np.where(wrong_side, _boundary_distance(points, v), 0.0)


def _segment_samples(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    length = float(np.linalg.norm(p1 - p0))
    n = int(min(MAX_SAMPLES, max(2, math.ceil(length / TOLERANCE_M) + 1)))
    s = np.linspace(0.0, 1.0, n)
    return p0 + s[:, None] * (p1 - p0)


def segment_depth(p0: np.ndarray, p1: np.ndarray, zone: Zone, *, outside: bool) -> tuple[float,
                                                                                          np.ndarray]:
    """Deepest intrusion (m) of segment p0->p1 into ``zone`` (or out of it, for the area),
    and the point where it happens."""
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    if zone.vertices is None:
        # Closed form for a disc: its nearest point to the centre. (2.3)
        d = float(geometry.distance_point_to_segment(zone.center, p0, p1))
        ab = p1 - p0
        denom = float(ab @ ab)
        s = 0.0 if denom == 0 else min(max(float((zone.center - p0) @ ab) / denom, 0.0), 1.0)
        return zone.radius - d, p0 + s * ab
    v = zone.vertices
    clear = (geometry.segment_inside_polygon(p0, p1, v) if outside
             else not geometry.segment_intersects_polygon(p0, p1, v))
    if clear:
        return 0.0, p0
    pts = _segment_samples(p0, p1)
    depth = _polygon_depth(pts, v, outside=outside)
    k = int(np.argmax(depth))
    return float(depth[k]), pts[k]


def point_depth(points: np.ndarray, zone: Zone, *, outside: bool) -> np.ndarray:
    """Intrusion (m) of each point into ``zone`` (or out of it); <= 0 means clear."""
    p = np.asarray(points, dtype=float)
    if zone.vertices is None:
        return zone.radius - np.linalg.norm(p - zone.center, axis=1)
    return _polygon_depth(p, zone.vertices, outside=outside)


def within_margin(xy: np.ndarray, area: Zone | None, no_fly: list[Zone],
                  margin: float) -> int:
    """Waypoints after the first that are allowed but within ``margin`` of a boundary.

    A vehicle whose navigation error reaches the margin (k·σ_h) may cross the boundary
    near these; the first waypoint is the start, which the mission chooses.

    Parameters
    ----------
    xy : numpy.ndarray
        (n, 2) waypoints (m, local).
    area : Zone or None
        The area.
    no_fly : list of Zone
        The no-fly zones.
    margin : float
        The navigation margin (m).

    Returns
    -------
    int
    """
    if margin <= 0.0 or len(xy) < 2:
        return 0
    p = np.asarray(xy, dtype=float)[1:]
    clear = np.full(len(p), np.inf)  # distance to the nearest boundary, on the allowed side
    zones = ([area] if area is not None else []) + list(no_fly)
    for zone in zones:
        if zone.vertices is None:
            d = np.linalg.norm(p - zone.center, axis=1) - zone.radius
        else:
            d = _boundary_distance(p, np.asarray(zone.vertices, dtype=float))
        clear = np.minimum(clear, d)
    allowed = points_clear(np.asarray(xy, dtype=float), area, no_fly)[1:]
    return int(np.count_nonzero(allowed & (clear < margin - TOLERANCE_M)))


def _where(xy: np.ndarray, i: int, latlon: np.ndarray | None) -> str:
    text = f"({xy[i, 0]:.2f}, {xy[i, 1]:.2f}) m"
    if latlon is not None:
        text += f" = {latlon[i, 0]:.7f}°, {latlon[i, 1]:.7f}°"
    return text


def check_waypoints(
    xy: np.ndarray,
    t: np.ndarray,
    alt: np.ndarray,
    *,
    area: Zone | None,
    no_fly: list[Zone],
    max_speed: float,
    file: str,
    latlon: np.ndarray | None = None,
    return_home: bool = False,
) -> list[Problem]:
    """Every safety problem of the waypoint sequence, each naming a waypoint and where it is.

    ``xy`` (n, 2) local m, ``t`` (n,) s, ``alt`` (n,) m above home; ``latlon`` (n, 2) only
    makes the messages easier to find on a map. ``return_home``: also check the straight
    return-to-launch leg from the last waypoint to home (waypoint 0, the takeoff point).
    """
    xy = np.asarray(xy, dtype=float)
    problems: list[Problem] = []

    def add(field: str, message: str) -> None:
        problems.append(Problem(file=file, path=field, message=message))

    def name(i: int) -> str:
        return f"waypoint {i} at {_where(xy, i, latlon)}"

    for i in np.flatnonzero(~(np.asarray(alt) > 0)):
        add("vehicle.altitude", f"{name(i)}: altitude {alt[i]:.2f} m above home must be positive")

    zones = [(area, True)] if area is not None else []
    zones += [(z, False) for z in no_fly]
    for zone, outside in zones:
        what = "outside the area" if outside else f"inside no-fly zone {zone.label!r}"
        depth = point_depth(xy, zone, outside=outside)
        bad = set(np.flatnonzero(depth > TOLERANCE_M).tolist())
        for i in sorted(bad):
            add(zone.field, f"{name(i)} is {what} (by {depth[i]:.2f} m)")
        legs = [(i, i + 1) for i in range(len(xy) - 1)]
        if return_home and len(xy) > 2:  # with 2 waypoints the way back is segment 0-1
            legs.append((len(xy) - 1, 0))
        for i, j in legs:
            if i in bad or j in bad:
                continue  # already reported at the waypoint
            d, at = segment_depth(xy[i], xy[j], zone, outside=outside)
            if d <= TOLERANCE_M:
                continue
            verb = "leaves the area" if outside else f"crosses no-fly zone {zone.label!r}"
            near = f"by {d:.2f} m near ({at[0]:.2f}, {at[1]:.2f}) m"
            if j == 0:
                add(zone.field, f"the return-to-launch leg from {name(i)} to home "
                                f"{_where(xy, 0, latlon)} {verb} {near} "
                                "(use --end land or --end hold)")
            else:
                add(zone.field, f"the straight segment from {name(i)} to waypoint {j} "
                                f"{verb} {near}")

    dist = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    dt = np.diff(np.asarray(t, dtype=float))
    speed = dist / dt
    for k in np.flatnonzero(speed > max_speed * (1 + SPEED_RTOL)):
        add("vehicle.max_speed",
            f"{name(k + 1)}: reaching it from waypoint {k} on time needs {speed[k]:.3f} m/s "
            f"({dist[k]:.2f} m in {dt[k]:.3f} s), above vehicle.max_speed {max_speed:g} m/s")
    return problems


def ensure_safe(problems: list[Problem]) -> None:
    """Raise :class:`InputError` with at most :data:`MAX_PROBLEMS` lines if any problem."""
    if not problems:
        return
    shown = problems[:MAX_PROBLEMS]
    if len(problems) > MAX_PROBLEMS:
        last = problems[-1]
        shown.append(Problem(last.file, f"... and {len(problems) - MAX_PROBLEMS} more "
                                        "safety problems; nothing was written"))
    raise InputError(shown)


def segment_clear(p0: np.ndarray, p1: np.ndarray, area: Zone | None, no_fly: list[Zone]) -> bool:
    """True when the straight segment stays in the area and out of every no-fly zone
    (within :data:`TOLERANCE_M`)."""
    if area is not None and segment_depth(p0, p1, area, outside=True)[0] > TOLERANCE_M:
        return False
    return all(segment_depth(p0, p1, z, outside=False)[0] <= TOLERANCE_M for z in no_fly)


def points_clear(points: np.ndarray, area: Zone | None, no_fly: list[Zone]) -> np.ndarray:
    """Mask of the points inside the area and outside every no-fly zone (within tolerance)."""
    p = np.asarray(points, dtype=float)
    ok = np.ones(len(p), dtype=bool)
    if area is not None:
        ok &= point_depth(p, area, outside=True) <= TOLERANCE_M
    for zone in no_fly:
        ok &= point_depth(p, zone, outside=False) <= TOLERANCE_M
    return ok
