"""Write the bundled field examples near the other missions' origin (Montemor-o-Novo,
Portugal; see ../coverage-nofly.yaml):

- a convex field as GeoJSON and as a QGC .plan geofence, a power-line no-fly corridor,
  and a small GeoTIFF fire-risk raster over it;
- an L-shaped field with a wood inside it (a hole), as GeoJSON (a polygon with an interior
  ring) and as a QGC .plan (the L as the inclusion fence, the wood and the power line as
  exclusion fences), and the mission `uavmission mission new` writes from them with the
  same fire-risk raster, which spans the L too (lfield-mission.yaml; about half of the
  raster's risk lies north-east of the L's inner corner, outside it, and is clipped).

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


# An L-shaped field of about 8 ha north-east of the origin (counter-clockwise): a south
# arm 330 m × 160 m and a west arm 190 m wide reaching north; the power line crosses the
# west arm and its spur leaves a 40 m gap to the inner corner.
LFIELD_EN = [(150, 100), (480, 100), (480, 260), (340, 260), (340, 430), (150, 430)]
# A wood in the south arm: a hole of the area, never flown over.
WOOD_EN = [(370, 140), (430, 150), (445, 215), (385, 225)]


def ring(points: list[tuple[float, float]]) -> list[list[float]]:
    r = [lonlat(e, n) for e, n in points]
    return r + [r[0]]


def feature(name: str, points: list[tuple[float, float]],
            holes: tuple[list[tuple[float, float]], ...] = ()) -> dict:
    # RFC 7946: the exterior counter-clockwise, interior rings clockwise.
    return {"type": "Feature", "properties": {"name": name},
            "geometry": {"type": "Polygon",
                         "coordinates": [ring(points), *[ring(h[::-1]) for h in holes]]}}


def write_json(name: str, doc: dict) -> None:
    (HERE / name).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def fence(points: list[tuple[float, float]], inclusion: bool) -> dict:
    return {"inclusion": inclusion, "version": 1,
            "polygon": [[p[1], p[0]] for p in ring(points)[:-1]]}  # [lat, lon]


def plan(polygons: list[dict] | None = None) -> dict:
    if polygons is None:
        polygons = [fence(FIELD_EN, True), fence(LINE_EN, False)]
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                        "cruiseSpeed": 8, "hoverSpeed": 8, "items": [],
                        "plannedHomePosition": [LAT0, LON0, 240]},
            "geoFence": {"version": 2, "circles": [],
                         "polygons": polygons},
            "rallyPoints": {"version": 2, "points": []}}


def _grid(rows: int, cols: int) -> tuple[float, float, float, float, np.ndarray, np.ndarray]:
    west, south = lonlat(120, 90)
    east, north = lonlat(510, 440)
    lon = west + (east - west) * (np.arange(cols) + 0.5) / cols
    lat = north - (north - south) * (np.arange(rows) + 0.5) / rows
    e = (lon - LON0) * M_PER_DEG_LON
    n = (lat - LAT0) * M_PER_DEG_LAT
    E, N = np.meshgrid(e, n)
    return west, south, east, north, E, N


def write_raster(name: str, risk: np.ndarray, bounds: tuple[float, float, float, float]
                 ) -> None:
    import rasterio
    from rasterio.transform import from_bounds

    rows, cols = risk.shape
    west, south, east, north = bounds
    profile = {"driver": "GTiff", "height": rows, "width": cols, "count": 1,
               "dtype": "float32", "crs": "EPSG:4326", "compress": "deflate",
               "transform": from_bounds(west, south, east, north, cols, rows)}
    with rasterio.open(HERE / name, "w", **profile) as ds:
        ds.write(risk.astype(np.float32), 1)
        ds.update_tags(description="relative fire risk (uavmission example, synthetic)")


def risk_raster() -> None:
    west, south, east, north, E, N = _grid(140, 160)
    # Dry scrub along the north-east edge, a hot spot in the south, a weak background.
    risk = (1.0 * np.exp(-(((E - 400) / 45) ** 2 + ((N - 320) / 30) ** 2) / 2)
            + 0.7 * np.exp(-(((E - 230) / 35) ** 2 + ((N - 170) / 35) ** 2) / 2)
            + 0.5 * np.exp(-((((E - 330) + (N - 260)) / 80) ** 2
                             + (((E - 330) - (N - 260)) / 25) ** 2) / 2)
            + 0.02)
    write_raster("fire-risk.tif", risk, (west, south, east, north))


def lfield_mission() -> None:
    """The L-field's mission, written by `uavmission mission new` from the files."""
    import os

    from uavmission.api.mission_new import new_mission

    here = Path.cwd()
    os.chdir(HERE)  # the sources are named relative to this folder in the comments
    try:
        new_mission(Path("lfield.geojson"), Path("lfield-mission.yaml"),
                    no_fly=[Path("powerline.geojson")],
                    map_source=Path("fire-risk.tif"), radius=15.0, max_speed=8.0,
                    max_accel=3.0, duration=300.0, name="L-field fire-risk survey",
                    force=True)
        Path("lfield-mission.map.png").unlink(missing_ok=True)  # the fit's figure: not kept
    finally:
        os.chdir(here)


# A lost-person search over the convex field: last seen near its middle 3 minutes ago,
# walking at 3 km/h (± 30 %) — a ring of about 150 m around the point (the ring model of
# lost-person search, `mission new --lkp`).
LKP_EN = (320, 270)


def lkp_mission() -> None:
    """The last-known-position search, written by `uavmission mission new --lkp`."""
    import os

    from uavmission.api.mission_new import new_mission

    here = Path.cwd()
    os.chdir(HERE)
    try:
        lon, lat = lonlat(*LKP_EN)
        new_mission(Path("field.geojson"), Path("lkp-search.yaml"),
                    no_fly=[Path("powerline.geojson")], lkp=(lat, lon), elapsed_min=3.0,
                    lkp_speed_kmh=(3.0, 0.9), radius=10.0, max_speed=6.0, max_accel=3.0,
                    duration=300.0, name="Lost-person search, last seen 3 min ago",
                    force=True)
        Path("lkp-search.map.png").unlink(missing_ok=True)  # the fit's figure: not kept
    finally:
        os.chdir(here)


def main() -> None:
    write_json("field.geojson", {"type": "FeatureCollection",
                                 "features": [feature("North field", FIELD_EN)]})
    write_json("powerline.geojson", {"type": "FeatureCollection",
                                     "features": [feature("power line", LINE_EN)]})
    write_json("field.plan", plan())
    risk_raster()
    write_json("lfield.geojson", {"type": "FeatureCollection", "features": [
        feature("L field", LFIELD_EN, (WOOD_EN,))]})
    write_json("lfield.plan", plan([fence(LFIELD_EN, True), fence(WOOD_EN, False),
                                    fence(LINE_EN, False)]))
    lfield_mission()
    lkp_mission()


if __name__ == "__main__":
    main()
