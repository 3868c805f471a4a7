"""The MAVLink mission items of an export, shared by the ``.plan`` and ``QGC WPL 110``.

Order (QGC's own plans and both autopilots expect takeoff first):
``NAV_TAKEOFF`` (22) at the first waypoint, ``DO_CHANGE_SPEED`` (178) to the planned
speed, ``NAV_WAYPOINT`` (16) for every further waypoint, then ``NAV_RETURN_TO_LAUNCH``
(20), ``NAV_LAND`` (21) at the last waypoint, or nothing (``hold``: both autopilots
loiter at the last waypoint when a mission ends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavmission.exporters.base import WaypointExport

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178

MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2  # commands without a position
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3  # altitude relative to home <-> QGC AltitudeMode 1

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2

FIRMWARE_TYPE = {"px4": MAV_AUTOPILOT_PX4, "ardupilot": MAV_AUTOPILOT_ARDUPILOTMEGA}

UNSET = math.nan  # MAVLink's "unset" parameter; ``null`` in a .plan


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item. ``params`` are exactly 7: p1..p4, latitude, longitude,
    altitude (NaN = unset). ``waypoint`` is the index of the waypoint it flies to, if any."""

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]
    autocontinue: bool = True
    waypoint: int | None = None

    @property
    def has_position(self) -> bool:
        return self.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT


def mission_items(export: WaypointExport) -> list[MissionItem]:
    """The items of ``export`` in flight order (see the module docstring)."""
    wp = export.waypoints
    # PX4 reads a NaN yaw as "keep the current heading mode"; ArduPilot's ground stations
    # (Mission Planner) write 0 for every unused parameter and do not all parse NaN.
    unset = UNSET if export.firmware == "px4" else 0.0

    def at(cmd: int, i: int, alt: float) -> MissionItem:
        params = (0.0, 0.0, 0.0, unset, float(wp.lat[i]), float(wp.lon[i]), float(alt))
        return MissionItem(cmd, MAV_FRAME_GLOBAL_RELATIVE_ALT, params, waypoint=i)

    items = [at(MAV_CMD_NAV_TAKEOFF, 0, wp.alt[0])]
    # p1 = 1: ground speed; p3 = -1: leave the throttle unchanged.
    items.append(MissionItem(
        MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
        (1.0, float(export.cruise_speed), -1.0, 0.0, 0.0, 0.0, 0.0),
    ))
    items += [at(MAV_CMD_NAV_WAYPOINT, i, wp.alt[i]) for i in range(1, len(wp))]
    if export.end == "rtl":
        items.append(MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0.0,) * 7))
    elif export.end == "land":
        items.append(at(MAV_CMD_NAV_LAND, len(wp) - 1, 0.0))
    return items
