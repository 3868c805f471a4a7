"""``QGC WPL 110`` text: the header, row 0 the home position, one row per mission item.

Every row has exactly 12 TAB-separated fields (QGC splits on tabs only):
INDEX CURRENT_WP COORD_FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE.
"""

from __future__ import annotations

import math
from typing import ClassVar

from uavmission.exporters.base import WaypointExport
from uavmission.exporters.items import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    mission_items,
)

HEADER = "QGC WPL 110"


def _num(value: float) -> str:
    # 10 decimals of a degree is ~0.01 mm; "nan" is what QGC itself writes for unset and
    # what both QGC (QString::toDouble) and pymavlink (float) read back.
    if math.isnan(value):
        return "nan"
    text = f"{value:.10f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def _row(index: int, current: int, frame: int, command: int, params: tuple, auto: bool) -> str:
    fields = [str(index), str(current), str(frame), str(command)]
    fields += [_num(float(p)) for p in params]
    fields.append("1" if auto else "0")
    return "\t".join(fields)


class QgcWplExporter:
    """``QGC WPL 110`` (``.waypoints``), read by QGC, Mission Planner and pymavlink."""

    format: ClassVar[str] = "qgc-wpl"
    suffix: ClassVar[str] = ".waypoints"

    def render(self, export: WaypointExport) -> str:
        lat, lon, amsl = export.home
        # Row 0: the planned home, absolute altitude (frame 0), current = 1.
        lines = [HEADER, _row(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT,
                              (0, 0, 0, 0, lat, lon, amsl), True)]
        for k, item in enumerate(mission_items(export), start=1):
            lines.append(_row(k, 0, item.frame, item.command, item.params, item.autocontinue))
        return "\n".join(lines) + "\n"
