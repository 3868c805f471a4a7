"""QGroundControl ``.plan`` (JSON), shaped exactly as QGC's loader requires.

Rules from QGC's src/MissionManager/PlanMasterController.cc, MissionItem.cc and
SimpleMissionItem.cc (summarised in the project's formats notes): every top-level key
(``fileType``, ``version``, ``groundStation``, ``mission``, ``geoFence``, ``rallyPoints``)
present; each SimpleItem with exactly 7 ``params`` (``null`` for unset), a boolean
``autoContinue``, ``doJumpId`` counting from 1, and ``Altitude``/``AltitudeMode``/
``AMSLAltAboveTerrain`` together on items with a position; home as 3 numbers.
"""

from __future__ import annotations

import json
import math
from typing import Any, ClassVar

from uavmission.exporters.base import FenceZone, WaypointExport
from uavmission.exporters.items import (
    FIRMWARE_TYPE,
    MAV_TYPE_QUADROTOR,
    MissionItem,
    mission_items,
)

ALTITUDE_MODE_RELATIVE = 1  # QGC's AltitudeMode for MAV_FRAME_GLOBAL_RELATIVE_ALT


def _param(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _simple_item(item: MissionItem, jump_id: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "SimpleItem",
        "command": item.command,
        "frame": item.frame,
        "autoContinue": bool(item.autocontinue),
        "doJumpId": jump_id,
        "params": [_param(p) for p in item.params],
    }
    if item.has_position:
        out["Altitude"] = float(item.params[6])
        out["AltitudeMode"] = ALTITUDE_MODE_RELATIVE
        out["AMSLAltAboveTerrain"] = None
    return out


def _fence_polygon(zone: FenceZone) -> dict[str, Any]:
    return {
        "inclusion": zone.inclusion,
        "version": 1,
        "polygon": [[float(lat), float(lon)] for lat, lon in zone.polygon],
    }


def _fence_circle(zone: FenceZone) -> dict[str, Any]:
    return {
        "inclusion": zone.inclusion,
        "version": 1,
        "circle": {"center": [float(zone.center[0]), float(zone.center[1])],
                   "radius": float(zone.radius)},
    }


def plan_document(export: WaypointExport) -> dict[str, Any]:
    """The ``.plan`` as a JSON-ready dict."""
    items = mission_items(export)
    doc = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavmission",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPE[export.firmware],
            "vehicleType": MAV_TYPE_QUADROTOR,
            # Multirotors fly hoverSpeed; cruiseSpeed is set too so a fixed-wing profile
            # opened on the same file shows the same number.
            "cruiseSpeed": float(export.cruise_speed),
            "hoverSpeed": float(export.cruise_speed),
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [float(v) for v in export.home],
            "items": [_simple_item(item, k + 1) for k, item in enumerate(items)],
        },
        "geoFence": {
            "version": 2,
            "polygons": [_fence_polygon(z) for z in export.fence if z.polygon is not None],
            "circles": [_fence_circle(z) for z in export.fence if z.polygon is None],
        },
        "rallyPoints": {"version": 2, "points": []},
    }
    if export.source is not None:
        # An extra top-level key: QGC's and MAVSDK's loaders read the keys they know only.
        doc["uavmission"] = export.source
    return doc


class QgcPlanExporter:
    """QGroundControl ``.plan``."""

    format: ClassVar[str] = "qgc-plan"
    suffix: ClassVar[str] = ".plan"

    def render(self, export: WaypointExport) -> str:
        # allow_nan=False: a NaN must have become null above, never the invalid token NaN.
        return json.dumps(plan_document(export), indent=2, allow_nan=False) + "\n"
