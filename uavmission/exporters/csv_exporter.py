"""Waypoints as CSV for spreadsheets and GIS tools.

Columns: ``index`` (0 = takeoff point), ``t`` (s), ``x``, ``y`` (local ENU m), ``lat``,
``lon`` (deg WGS84), ``alt`` (m above home, as in the ``.plan``), ``speed`` (planned
ground speed at that instant, m/s).
"""

from __future__ import annotations

import csv
import io
from typing import ClassVar

from uavmission.exporters.base import WaypointExport

COLUMNS = ("index", "t", "x", "y", "lat", "lon", "alt", "speed")


class CsvExporter:
    """Comma-separated waypoints, one row per waypoint."""

    format: ClassVar[str] = "csv"
    suffix: ClassVar[str] = ".csv"

    def render(self, export: WaypointExport) -> str:
        wp = export.waypoints
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(COLUMNS)
        for i in range(len(wp)):
            writer.writerow([
                i,
                f"{wp.t[i]:.6f}",
                f"{wp.xy[i, 0]:.6f}",
                f"{wp.xy[i, 1]:.6f}",
                f"{wp.lat[i]:.10f}",
                f"{wp.lon[i]:.10f}",
                f"{wp.alt[i]:.6f}",
                f"{wp.speed[i]:.6f}",
            ])
        return buf.getvalue()
