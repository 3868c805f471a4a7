"""The MAVLink mission items of an export, shared by the ``.plan`` and ``QGC WPL 110``.

Order (QGC's own plans and both autopilots expect takeoff first):
``NAV_TAKEOFF`` (22) at the first waypoint, then for every further waypoint a
``DO_CHANGE_SPEED`` (178, param1 = 1 ground speed, param2 the speed) wherever the planned
leg speed changes (always before the first leg) followed by its ``NAV_WAYPOINT`` (16,
param2 the acceptance radius), then ``NAV_RETURN_TO_LAUNCH`` (20), ``NAV_LAND`` (21) at the
last waypoint, or nothing (``hold``: both autopilots loiter at the last waypoint when a
mission ends).

The yaw (param4 of takeoff and waypoints) is "unset" for PX4 — NaN, ``null`` in a
``.plan``, ``nan`` in a ``.waypoints`` — which PX4 reads as "keep the heading mode"
(``MPC_YAW_MODE``); 0 would mean "face north". For ArduPilot it is 0: ArduCopter does not
store param4 of a ``NAV_WAYPOINT`` at all, and Mission Planner parses every field with
``double.Parse``, which a lowercase ``nan`` may fail on (see docs/exports.md).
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


def leg_speeds(export: WaypointExport) -> list[float]:
    """The commanded speed of each leg (m/s): ``export.leg_speeds``, or its one cruise speed.

    Parameters
    ----------
    export : WaypointExport
        The mission.

    Returns
    -------
    list of float
        n - 1 speeds.
    """
    n = len(export.waypoints) - 1
    if export.leg_speeds is None:
        return [float(export.cruise_speed)] * n
    return [float(s) for s in export.leg_speeds]


def mission_items(export: WaypointExport) -> list[MissionItem]:
    """The items of ``export`` in flight order (see the module docstring)."""
    wp = export.waypoints
    # PX4 reads a NaN yaw as "keep the current heading mode"; ArduPilot's ground stations
    # (Mission Planner) write 0 for every unused parameter and do not all parse NaN.
    unset = UNSET if export.firmware == "px4" else 0.0

    def at(cmd: int, i: int, alt: float, p2: float = 0.0) -> MissionItem:
        params = (0.0, p2, 0.0, unset, float(wp.lat[i]), float(wp.lon[i]), float(alt))
        return MissionItem(cmd, MAV_FRAME_GLOBAL_RELATIVE_ALT, params, waypoint=i)

    def change_speed(speed: float) -> MissionItem:
        # p1 = 1: ground speed; p3 = -1: leave the throttle unchanged.
        return MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                           (1.0, float(speed), -1.0, 0.0, 0.0, 0.0, 0.0))

    legs = leg_speeds(export)
    items = [at(MAV_CMD_NAV_TAKEOFF, 0, wp.alt[0])]
    last = math.nan
    for i in range(1, len(wp)):
        if legs[i - 1] != last:
            last = float(legs[i - 1])
            items.append(change_speed(last))
        items.append(at(MAV_CMD_NAV_WAYPOINT, i, wp.alt[i], float(export.acceptance_radius)))
    if export.end == "rtl":
        items.append(MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0.0,) * 7))
    elif export.end == "land":
        items.append(at(MAV_CMD_NAV_LAND, len(wp) - 1, 0.0))
    return items
