"""Write the bundled field example: a convex field near the other missions' origin
(Montemor-o-Novo, Portugal; see ../coverage-nofly.yaml) as GeoJSON and as a QGC .plan
geofence, a power-line no-fly corridor, and a small GeoTIFF fire-risk raster over it.

    python missions/fields/make_example.py      # needs the geo extra (rasterio)

Every number here is our choice; the output is deterministic and committed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
LAT0, LON0 = 38.6523, -8.2185  # the origin of ../coverage-nofly.yaml
M_PER_DEG_LAT = 111_020.0  # at 38.65° (WGS84), near enough for placing the example
M_PER_DEG_LON = 111_320.0 * math.cos(math.radians(LAT0))


def lonlat(east: float, north: float) -> list[float]:
    """[lon, lat] of a point east/north metres of the origin (placement only)."""
    return [round(LON0 + east / M_PER_DEG_LON, 7), round(LAT0 + north / M_PER_DEG_LAT, 7)]


# A convex field of about 7 ha, 150 m north-east of the origin (counter-clockwise).
FIELD_EN = [(150, 120), (460, 150), (480, 330), (330, 410), (170, 360)]
# A 24 m wide power-line corridor entering from the west edge and turning north to the
# last pylon inside the field: an L, not convex (no-fly polygons may be non-convex).
LINE_EN = [(100, 230), (300, 230), (300, 330), (276, 330), (276, 254), (100, 254)]


def ring(points: list[tuple[float, float]]) -> list[list[float]]:
    r = [lonlat(e, n) for e, n in points]
    return r + [r[0]]


def feature(name: str, points: list[tuple[float, float]]) -> dict:
    return {"type": "Feature", "properties": {"name": name},
            "geometry": {"type": "Polygon", "coordinates": [ring(points)]}}


def write_json(name: str, doc: dict) -> None:
    (HERE / name).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def plan() -> dict:
    def fence(points: list[tuple[float, float]], inclusion: bool) -> dict:
        return {"inclusion": inclusion, "version": 1,
                "polygon": [[p[1], p[0]] for p in ring(points)[:-1]]}  # [lat, lon]

    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                        "cruiseSpeed": 8, "hoverSpeed": 8, "items": [],
                        "plannedHomePosition": [LAT0, LON0, 240]},
            "geoFence": {"version": 2, "circles": [],
                         "polygons": [fence(FIELD_EN, True), fence(LINE_EN, False)]},
            "rallyPoints": {"version": 2, "points": []}}


def risk_raster() -> None:
    import rasterio
    from rasterio.transform import from_bounds

    west, south = lonlat(120, 90)
    east, north = lonlat(510, 440)
    rows, cols = 140, 160
    lon = west + (east - west) * (np.arange(cols) + 0.5) / cols
    lat = north - (north - south) * (np.arange(rows) + 0.5) / rows
    e = (lon - LON0) * M_PER_DEG_LON
    n = (lat - LAT0) * M_PER_DEG_LAT
    E, N = np.meshgrid(e, n)
    # Dry scrub along the north-east edge, a hot spot in the south, a weak background.
    risk = (1.0 * np.exp(-(((E - 400) / 45) ** 2 + ((N - 320) / 30) ** 2) / 2)
            + 0.7 * np.exp(-(((E - 230) / 35) ** 2 + ((N - 170) / 35) ** 2) / 2)
            + 0.5 * np.exp(-((((E - 330) + (N - 260)) / 80) ** 2
                             + (((E - 330) - (N - 260)) / 25) ** 2) / 2)
            + 0.02)
    profile = {"driver": "GTiff", "height": rows, "width": cols, "count": 1,
               "dtype": "float32", "crs": "EPSG:4326", "compress": "deflate",
               "transform": from_bounds(west, south, east, north, cols, rows)}
    with rasterio.open(HERE / "fire-risk.tif", "w", **profile) as ds:
        ds.write(risk.astype(np.float32), 1)
        ds.update_tags(description="relative fire risk (uavmission example, synthetic)")


def main() -> None:
    write_json("field.geojson", {"type": "FeatureCollection",
                                 "features": [feature("North field", FIELD_EN)]})
    write_json("powerline.geojson", {"type": "FeatureCollection",
                                     "features": [feature("power line", LINE_EN)]})
    write_json("field.plan", plan())
    risk_raster()


if __name__ == "__main__":
    main()
