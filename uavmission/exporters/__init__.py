"""Waypoint export: CSV, QGC ``.plan``, ``QGC WPL 110`` and GeoJSON behind one interface.

``EXPORTERS`` maps the ``-f`` name of each format to its exporter class.
"""

from uavmission.exporters.base import (
    EndAction,
    Exporter,
    FenceZone,
    Firmware,
    WaypointExport,
    Waypoints,
)
from uavmission.exporters.csv_exporter import CsvExporter
from uavmission.exporters.geojson_exporter import GeoJsonExporter
from uavmission.exporters.qgc_plan import QgcPlanExporter
from uavmission.exporters.qgc_wpl import QgcWplExporter

EXPORTERS: dict[str, type[Exporter]] = {
    cls.format: cls for cls in (CsvExporter, QgcPlanExporter, QgcWplExporter, GeoJsonExporter)
}

__all__ = [
    "EXPORTERS",
    "CsvExporter",
    "EndAction",
    "Exporter",
    "FenceZone",
    "Firmware",
    "GeoJsonExporter",
    "QgcPlanExporter",
    "QgcWplExporter",
    "WaypointExport",
    "Waypoints",
]
