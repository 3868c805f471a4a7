"""GeoJSON (RFC 7946) for map and GIS tools: the planned path, the area (its holes as
clockwise interior rings), the no-fly zones and the waypoints, in [longitude, latitude]
order as the RFC requires.

Circular no-fly zones become polygons circumscribing the circle (so the drawn zone is
never smaller than the real one) and keep ``radius_m`` and ``center`` as properties.
"""

from __future__ import annotations

import json
from typing import Any, ClassVar

import numpy as np

from uavmission.exporters.base import FenceZone, WaypointExport

CIRCLE_SIDES = 64


def _ring(lat: np.ndarray, lon: np.ndarray) -> list[list[float]]:
    """A closed linear ring; vertices arrive counter-clockwise, as RFC 7946 wants."""
    pts = [[float(x), float(y)] for x, y in zip(lon, lat, strict=True)]
    return pts + [pts[0]]


def _zone_feature(zone: FenceZone, kind: str) -> dict[str, Any]:
    props: dict[str, Any] = {"kind": kind, "name": zone.name}
    if zone.polygon is not None:
        ring = _ring(zone.polygon[:, 0], zone.polygon[:, 1])
    else:
        props["radius_m"] = float(zone.radius)
        props["center"] = [float(zone.center[1]), float(zone.center[0])]
        ring = _circle_ring(zone)
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [ring]}}


def _circle_ring(zone: FenceZone) -> list[list[float]]:
    # A local tangent-plane approximation is enough for a drawing: the zone is small
    # against the Earth's radius; vertices sit at r / cos(pi / n) so edges enclose the disc.
    from uavmission.core.geometry import circle_polygon
    from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic

    lat0, lon0 = zone.center
    local = circle_polygon(np.zeros(2), float(zone.radius), CIRCLE_SIDES)
    lat, lon, _ = enu_to_geodetic(local, GeoOrigin(lat0, lon0, 0.0))
    return _ring(lat, lon)


def geojson_document(export: WaypointExport) -> dict[str, Any]:
    """The FeatureCollection as a JSON-ready dict."""
    features: list[dict[str, Any]] = [{
        "type": "Feature",
        "properties": {"kind": "path", "name": export.mission_name},
        "geometry": {"type": "LineString", "coordinates": [
            [float(x), float(y)] for x, y in zip(export.path_lon, export.path_lat, strict=True)
        ]},
    }]
    holes = [z for z in export.fence if z.hole and z.polygon is not None]
    for zone in export.fence:
        if zone.hole:
            continue  # an interior ring of the area (RFC 7946: clockwise)
        feature = _zone_feature(zone, "area" if zone.inclusion else "no_fly")
        if zone.inclusion and holes:
            feature["geometry"]["coordinates"] += [
                _ring(h.polygon[::-1, 0], h.polygon[::-1, 1]) for h in holes]
            feature["properties"]["holes"] = [h.name for h in holes]
        features.append(feature)
    wp = export.waypoints
    for i in range(len(wp)):
        features.append({
            "type": "Feature",
            "properties": {"kind": "waypoint", "index": i, "t": float(wp.t[i]),
                           "alt": float(wp.alt[i]), "speed": float(wp.speed[i])},
            "geometry": {"type": "Point", "coordinates": [float(wp.lon[i]), float(wp.lat[i])]},
        })
    return {"type": "FeatureCollection", "name": export.mission_name, "features": features}


class GeoJsonExporter:
    """GeoJSON FeatureCollection."""

    format: ClassVar[str] = "geojson"
    suffix: ClassVar[str] = ".geojson"

    def render(self, export: WaypointExport) -> str:
        return json.dumps(geojson_document(export), indent=1, allow_nan=False) + "\n"
