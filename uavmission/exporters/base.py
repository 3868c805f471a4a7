"""What every exporter receives, and the small interface each one implements.

:class:`WaypointExport` holds everything a file needs, already in the units the
formats use (degrees WGS84, metres above home, m/s); exporters only format it, so the
safety checks (:mod:`uavmission.exporters.safety`) run once on the same numbers every
file shows.  Mission items (takeoff, speed, waypoints, end) are built once in
:mod:`uavmission.exporters.items` so the ``.plan`` and the ``.waypoints`` always carry
the same items.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal, Protocol

import numpy as np

EndAction = Literal["rtl", "land", "hold"]
Firmware = Literal["px4", "ardupilot"]


@dataclass(frozen=True)
class Waypoints:
    """The selected trajectory samples, in order. All arrays have length n (n >= 2).

    ``source_index`` is each waypoint's row in the trajectory; ``xy`` local ENU (m);
    ``lat``/``lon`` WGS84 (deg); ``alt`` metres above home; ``speed`` the planned ground
    speed |v| at that instant (m/s).
    """

    source_index: np.ndarray
    t: np.ndarray
    xy: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    alt: np.ndarray
    speed: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class FenceZone:
    """A geofence shape in WGS84: a polygon ``[[lat, lon], ...]`` or a circle."""

    name: str
    inclusion: bool
    polygon: np.ndarray | None = None  # (V, 2) [lat, lon], counter-clockwise, not closed
    center: tuple[float, float] | None = None  # (lat, lon)
    radius: float | None = None  # m


@dataclass(frozen=True)
class WaypointExport:
    """A mission ready to be written: waypoints, home, fence, and the flight settings."""

    mission_name: str
    waypoints: Waypoints
    home: tuple[float, float, float]  # lat, lon (deg), altitude above mean sea level (m)
    path_lat: np.ndarray  # every planned position, for the GeoJSON LineString
    path_lon: np.ndarray
    fence: list[FenceZone] = field(default_factory=list)
    cruise_speed: float = 1.0  # m/s, for DO_CHANGE_SPEED and the .plan speeds
    end: EndAction = "rtl"
    firmware: Firmware = "px4"
    max_deviation: float = 0.0  # m, largest distance of the planned path from the segments
    added_for_safety: int = 0  # waypoints inserted so no segment cuts a zone (see refine)


class Exporter(Protocol):
    """One output format: a CLI name, a file suffix, and text rendering."""

    format: ClassVar[str]  # the name given to ``-f``
    suffix: ClassVar[str]  # the file name ending, with its dot

    def render(self, export: WaypointExport) -> str:
        """The complete file content (nothing is written here)."""
        ...
