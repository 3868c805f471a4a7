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
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

EndAction = Literal["rtl", "land", "hold"]
Firmware = Literal["px4", "ardupilot"]


@dataclass(frozen=True)
class Waypoints:
    """The selected trajectory samples, in order; every array has length n (n ≥ 2).

    Parameters
    ----------
    source_index : numpy.ndarray
        Each waypoint's row in the trajectory.
    t : numpy.ndarray
        Time of each waypoint along the plan (s).
    xy : numpy.ndarray
        Local ENU positions (m), shape (n, 2).
    lat : numpy.ndarray
        WGS84 latitudes (deg).
    lon : numpy.ndarray
        WGS84 longitudes (deg).
    alt : numpy.ndarray
        Altitudes above home (m).
    speed : numpy.ndarray
        The planned ground speed |v| at that instant (m/s).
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
    """A geofence shape in WGS84: a polygon or a circle.

    Parameters
    ----------
    name : str
        The zone's name (the mission area, or the no-fly zone's name).
    inclusion : bool
        True for the area the vehicle must stay in, False for a zone it must stay out of.
    polygon : numpy.ndarray or None, optional
        Vertices ``[[lat, lon], ...]`` (deg), shape (V, 2), counter-clockwise, not closed.
    center : tuple of float or None, optional
        Circle centre ``(lat, lon)`` (deg).
    radius : float or None, optional
        Circle radius (m).
    hole : bool, optional
        An exclusion polygon that is a hole of the area (a wood, a pond).
    """

    name: str
    inclusion: bool
    polygon: np.ndarray | None = None  # (V, 2) [lat, lon], counter-clockwise, not closed
    center: tuple[float, float] | None = None  # (lat, lon)
    radius: float | None = None  # m
    hole: bool = False


@dataclass(frozen=True)
class WaypointExport:
    """A mission ready to be written: waypoints, home, fence and the flight settings.

    Parameters
    ----------
    mission_name : str
        The mission's name.
    waypoints : Waypoints
        The waypoints to fly.
    home : tuple of float
        Home ``(lat, lon, alt)``: degrees and metres above mean sea level.
    path_lat : numpy.ndarray
        Latitude of every planned position (deg), for the GeoJSON LineString.
    path_lon : numpy.ndarray
        Longitude of every planned position (deg).
    fence : list of FenceZone, optional
        The area and the no-fly zones.
    cruise_speed : float, optional
        Speed for DO_CHANGE_SPEED and the ``.plan`` speeds (m/s, default 1).
    end : {"rtl", "land", "hold"}, optional
        What the vehicle does after the last waypoint (default ``"rtl"``).
    firmware : {"px4", "ardupilot"}, optional
        The autopilot the file is for (default ``"px4"``).
    max_deviation : float, optional
        Largest distance of the planned path from the straight segments (m).
    added_for_safety : int, optional
        Waypoints inserted so that no segment cuts a zone.
    leg_speeds : numpy.ndarray or None, optional
        Commanded ground speed of each leg i -> i+1 (m/s), shape (n - 1,), piecewise
        constant: a ``DO_CHANGE_SPEED`` item is written wherever it changes. None: the one
        ``cruise_speed`` for every leg.
    acceptance_radius : float, optional
        ``NAV_WAYPOINT`` param2 (m); 0 leaves the autopilot's default (PX4 NAV_ACC_RAD).
    source : dict or None, optional
        What the waypoints were taken from (run, source, duration, H(T), mean coverage),
        embedded in the ``.plan`` so that a flight of the file can be compared with it.
    within_margin : int, optional
        Waypoints (after the start) within the navigation margin of a boundary.
    """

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
    leg_speeds: np.ndarray | None = None  # (n - 1,) m/s, piecewise constant
    acceptance_radius: float = 0.0  # m, NAV_WAYPOINT param2 (0: the autopilot's default)
    source: dict[str, Any] | None = None  # the source trajectory's figures (see build)
    within_margin: int = 0  # waypoints within the navigation margin of a boundary


class Exporter(Protocol):
    """One output format: a CLI name, a file suffix and text rendering.

    Attributes
    ----------
    format : str
        The name given to ``-f`` (class attribute).
    suffix : str
        The file name ending, with its dot (class attribute).
    """

    format: ClassVar[str]  # the name given to ``-f``
    suffix: ClassVar[str]  # the file name ending, with its dot

    def render(self, export: WaypointExport) -> str:
        """The complete file content (nothing is written here).

        Parameters
        ----------
        export : WaypointExport
            The checked mission to format.

        Returns
        -------
        str
            The file's text.
        """
        ...
