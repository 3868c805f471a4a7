"""Geographic mission inputs: GeoJSON / KML / .plan areas and no-fly zones, lon/lat rings,
maps fitted to rasters, points and a LKP; round trips through the exporters within 1 cm;
every bad file one line (exit 2) naming the file and the feature."""

from __future__ import annotations

import builtins
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uavmission.cli import app
from uavmission.config.loader import load_mission
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError
from uavmission.exporters.build import build_export
from uavmission.exporters.geojson_exporter import geojson_document
from uavmission.exporters.qgc_plan import plan_document

LAT0, LON0 = 38.6523, -8.2185
# WGS84 radii of curvature at LAT0 (independent of pymap3d): metres per radian.
_A, _E2 = 6378137.0, 6.69437999014e-3
_S = math.sin(math.radians(LAT0))
M_LAT = _A * (1 - _E2) / (1 - _E2 * _S**2) ** 1.5 * math.pi / 180
M_LON = _A / math.sqrt(1 - _E2 * _S**2) * math.cos(math.radians(LAT0)) * math.pi / 180

FIELD = [[LON0 + e / M_LON, LAT0 + n / M_LAT]
         for e, n in [(0, 0), (300, 20), (320, 200), (150, 260), (10, 220)]]
LINE = [[LON0 + e / M_LON, LAT0 + n / M_LAT]
        for e, n in [(-40, 100), (150, 100), (150, 180), (130, 180), (130, 120), (-40, 120)]]

HEAD = """\
name: geo test
vehicle: {max_speed: 5.0, max_accel: 3.0, altitude: 20.0}
sensor: {footprint_radius: 10.0}
planner: {sample_time: 0.25, horizon: 10, duration: 20.0}
"""
MAP = "map: {components: [{weight: 1, mean: [0, 0], sigma: [50, 40]}]}\n"


def ring(points: list[list[float]]) -> list[list[float]]:
    return [*points, points[0]]


def feature(points: list[list[float]], name: str | None = None, kind: str = "Polygon",
            coords: object = None) -> dict:
    return {"type": "Feature", "properties": {"name": name} if name else {},
            "geometry": {"type": kind, "coordinates": coords if coords is not None
                         else [ring(points)]}}


def collection(*features: dict) -> str:
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def kml(points: list[list[float]], name: str = "field") -> str:
    coords = " ".join(f"{lon},{lat},0" for lon, lat in ring(points))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark>'
            f"<name>{name}</name><Polygon><outerBoundaryIs><LinearRing><coordinates>"
            f"{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>"
            "</Document></kml>")


def plan_file(incl: list[list[float]], excl: list[list[float]],
              circle: tuple[float, float, float] | None = None) -> str:
    return json.dumps({"fileType": "Plan", "version": 1, "geoFence": {
        "version": 2,
        "polygons": [{"inclusion": True, "version": 1, "polygon": [[la, lo] for lo, la in incl]},
                     {"inclusion": False, "version": 1,
                      "polygon": [[la, lo] for lo, la in excl]}],
        "circles": [] if circle is None else [
            {"inclusion": False, "version": 1,
             "circle": {"center": [circle[1], circle[0]], "radius": circle[2]}}]}})


def mission(tmp: Path, body: str, files: dict[str, str | bytes] | None = None,
            head: str = HEAD, map_: str = MAP) -> Path:
    for name, content in (files or {}).items():
        p = tmp / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
    path = tmp / "m.yaml"
    path.write_text(head + body + map_)
    return path


def metres(lonlat_a: np.ndarray, lonlat_b: np.ndarray) -> np.ndarray:
    d = np.asarray(lonlat_a) - np.asarray(lonlat_b)
    return np.hypot(d[:, 0] * M_LON, d[:, 1] * M_LAT)


def still(mission_obj) -> Trajectory:
    p = np.asarray(mission_obj.start.position)
    t = np.arange(5) * 0.25
    return Trajectory(t=t, states=np.hstack([np.tile(p, (5, 1)), np.zeros((5, 2))]),
                      controls=np.zeros((5, 2)))


# ----------------------------------------------------------------------------- round trips
def test_geojson_area_and_no_fly_round_trip_through_the_exports(tmp_path: Path) -> None:
    path = mission(tmp_path, "area: {file: field.geojson}\nno_fly: [{file: line.geojson}]\n",
                   {"field.geojson": collection(feature(FIELD, "North")),
                    "line.geojson": collection(feature(LINE, "power line"))})
    loaded = load_mission(path)
    m = loaded.mission
    assert loaded.geo is not None and loaded.geo.origin_chosen
    assert m.no_fly[0].name == "power line"
    # The origin is the field's centroid: the local polygon's centroid is (0, 0).
    v = m.area.vertices()
    assert abs(v[:, 0].mean()) < 60 and abs(v[:, 1].mean()) < 60
    # Its area against the independent flat-earth one (within 0.1 %).
    e = np.array([(lo - LON0) * M_LON for lo, _ in FIELD])
    n = np.array([(la - LAT0) * M_LAT for _, la in FIELD])
    flat = 0.5 * abs(np.dot(e, np.roll(n, -1)) - np.dot(n, np.roll(e, -1)))
    assert loaded.geo.area.area_m2 == pytest.approx(flat, rel=1e-3)
    export = build_export(m, still(m), file=str(path))
    plan = plan_document(export)
    fence = plan["geoFence"]["polygons"]
    area_back = np.array([[lon, lat] for lat, lon in fence[0]["polygon"]])
    line_back = np.array([[lon, lat] for lat, lon in fence[1]["polygon"]])

    def same_ring(back: np.ndarray, original: list[list[float]]) -> None:
        orig = np.array(original)
        # Same vertices, maybe reordered (counter-clockwise) or rotated.
        d = np.array([metres(back, np.roll(o[None], 0, axis=0).repeat(len(back), 0))
                      for o in orig])
        assert np.all(d.min(axis=1) < 0.01), d.min(axis=1)

    assert fence[0]["inclusion"] and not fence[1]["inclusion"]
    same_ring(area_back, FIELD)
    same_ring(line_back, LINE)
    gj = geojson_document(export)
    polys = [f for f in gj["features"] if f["geometry"]["type"] == "Polygon"]
    assert polys
    for f in polys:
        back = np.array(f["geometry"]["coordinates"][0])[:-1, :2]
        target = FIELD if len(back) == len(FIELD) else LINE
        same_ring(back, target)


def test_kml_plan_and_lonlat_give_the_same_local_area(tmp_path: Path) -> None:
    files = {"f.geojson": collection(feature(FIELD)), "f.kml": kml(FIELD),
             "f.plan": plan_file(FIELD, LINE, circle=(LON0 + 200 / M_LON, LAT0 + 60 / M_LAT,
                                                      12.0))}
    origin = f"origin: {{lat: {LAT0}, lon: {LON0}}}\n"
    areas = []
    for body in ("area: {file: f.geojson}\n", "area: {file: f.kml}\n",
                 "area: {file: f.plan}\n",
                 "area: {lonlat: " + json.dumps(FIELD) + "}\n"):
        m = load_mission(mission(tmp_path, origin + body, files)).mission
        areas.append(m.area.vertices())
    for other in areas[1:]:
        np.testing.assert_allclose(other, areas[0], atol=1e-5)
    # Local coordinates against the independent flat-earth ones (< 5 cm at 300 m).
    local = areas[0]
    for lon, lat in FIELD:
        e, n = (lon - LON0) * M_LON, (lat - LAT0) * M_LAT
        assert np.min(np.hypot(local[:, 0] - e, local[:, 1] - n)) < 0.05
    # The .plan as no-fly source: its exclusion polygon and circle.
    m = load_mission(mission(tmp_path, origin + "area: {file: f.plan}\nno_fly: "
                             "[{file: f.plan}]\n", files)).mission
    assert len(m.no_fly) == 2 and m.no_fly[1].is_circle
    assert m.no_fly[1].radius == 12.0
    np.testing.assert_allclose(m.no_fly[1].center, [200, 60], atol=0.05)


def test_start_in_lonlat_and_the_area_centroid_by_default(tmp_path: Path) -> None:
    files = {"f.geojson": collection(feature(FIELD))}
    m = load_mission(mission(tmp_path, "area: {file: f.geojson}\n", files)).mission
    np.testing.assert_allclose(m.start.position, [0, 0], atol=0.01)
    lon, lat = LON0 + 100 / M_LON, LAT0 + 50 / M_LAT
    m2 = load_mission(mission(tmp_path, f"origin: {{lat: {LAT0}, lon: {LON0}}}\n"
                              f"area: {{file: f.geojson}}\nstart: {{lonlat: [{lon}, {lat}]}}\n",
                              files)).mission
    np.testing.assert_allclose(m2.start.position, [100, 50], atol=0.05)


def test_the_run_folder_keeps_the_sources_so_its_mission_loads(tmp_path: Path) -> None:
    from uavmission.api.mission import copy_mission

    path = mission(tmp_path, "area: {file: data/f.geojson}\n",
                   {"f.geojson": collection(feature(FIELD))})
    (tmp_path / "data").mkdir()
    (tmp_path / "f.geojson").rename(tmp_path / "data" / "f.geojson")
    loaded = load_mission(path)
    out = tmp_path / "run"
    out.mkdir()
    copy_mission(loaded, out)
    assert (out / "data" / "f.geojson").read_bytes() == (tmp_path / "data" /
                                                         "f.geojson").read_bytes()
    again = load_mission(out / "mission.yaml")
    np.testing.assert_allclose(again.mission.area.vertices(), loaded.mission.area.vertices())


# ----------------------------------------------------------------------------- maps
def _gauss_grid(rows: int, cols: int, bounds: tuple[float, float, float, float]
                ) -> np.ndarray:
    w, s, e, n = bounds
    lon = w + (e - w) * (np.arange(cols) + 0.5) / cols
    lat = n - (n - s) * (np.arange(rows) + 0.5) / rows
    E, N = np.meshgrid((lon - LON0) * M_LON, (lat - LAT0) * M_LAT)
    return (np.exp(-0.5 * (((E - 100) / 30) ** 2 + ((N - 80) / 20) ** 2))
            + 0.5 * np.exp(-0.5 * (((E - 220) / 25) ** 2 + ((N - 170) / 25) ** 2)))


BOUNDS = (LON0 - 20 / M_LON, LAT0 - 20 / M_LAT, LON0 + 340 / M_LON, LAT0 + 280 / M_LAT)


def test_a_geotiff_map_is_fitted_and_recovers_its_two_bumps(tmp_path: Path) -> None:
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_bounds

    grid = _gauss_grid(300, 360, BOUNDS)
    with rasterio.open(tmp_path / "r.tif", "w", driver="GTiff", height=300, width=360,
                       count=1, dtype="float32", crs="EPSG:4326",
                       transform=from_bounds(*BOUNDS, 360, 300)) as ds:
        ds.write(grid.astype(np.float32), 1)
    path = mission(tmp_path, f"origin: {{lat: {LAT0}, lon: {LON0}}}\narea: {{file: f.geojson}}\n",
                   {"f.geojson": collection(feature(FIELD))},
                   map_="map: {raster: r.tif, max_components: 5}\n")
    loaded = load_mission(path)
    fit = loaded.geo.map_fit
    assert fit.n_components in (2, 3) and fit.quality.l1 < 0.08
    m = loaded.mission.mixture()
    big = np.argsort(m.weights)[::-1]
    np.testing.assert_allclose(m.means[big[0]], [100, 80], atol=3)
    # The true weights: 1·(2π·30·20) against 0.5·(2π·25²).
    w2 = 0.5 * 625 / (600 + 0.5 * 625)
    assert m.weights[big[1]] == pytest.approx(w2, abs=0.05)


def test_a_npy_raster_with_bounds_and_a_png_agree(tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    grid = _gauss_grid(120, 150, BOUNDS)
    np.save(tmp_path / "r.npy", grid)
    mpimg.imsave(tmp_path / "r.png", grid / grid.max(), cmap="gray", vmin=0, vmax=1)
    b = list(BOUNDS)
    fits = []
    for name in ("r.npy", "r.png"):
        path = mission(tmp_path, "area: {file: f.geojson}\n",
                       {"f.geojson": collection(feature(FIELD))},
                       map_=f"map: {{raster: {name}, bounds: {b}, max_components: 3}}\n")
        fits.append(load_mission(path).mission.mixture())
    np.testing.assert_allclose(np.sort(fits[0].weights), np.sort(fits[1].weights), atol=0.03)


def test_sightings_from_csv_and_a_lkp(tmp_path: Path) -> None:
    csv = "lon,lat,weight,radius_m\n" + "\n".join(
        f"{LON0 + e / M_LON},{LAT0 + n / M_LAT},{w},{r}"
        for e, n, w, r in [(80, 60, 2, 15), (90, 70, 1, 20), (230, 150, 1, 25)])
    files = {"f.geojson": collection(feature(FIELD)), "s.csv": csv}
    loaded = load_mission(mission(tmp_path, "area: {file: f.geojson}\n", files,
                                  map_="map: {points: s.csv}\n"))
    assert loaded.geo.map_fit.quality.l1 < 0.2
    lat, lon = LAT0 + 130 / M_LAT, LON0 + 150 / M_LON
    lkp = (f"map: {{lkp: {{lat: {lat}, lon: {lon}, elapsed_min: 2, "
           "speed_kmh: {mean: 3, sd: 1}}, max_components: 8}\n")
    origin = f"origin: {{lat: {LAT0}, lon: {LON0}}}\n"
    loaded = load_mission(mission(tmp_path, origin + "area: {file: f.geojson}\n", files,
                                  map_=lkp))
    m = loaded.mission.mixture()
    # A 100 m ring (2 min at 3 km/h) around the LKP, little of it clipped: several
    # components whose mean is near the LKP.
    assert loaded.geo.map_fit.n_components >= 3
    assert np.hypot(*(m.mean() - [150, 130])) < 20
    assert 0 < loaded.geo.map_fit.quality.clipped < 0.2


# ----------------------------------------------------------------------------- bad files
LINE_RE = re.compile(r"^error: (?P<file>[^:]+):(?P<line>\d+): (?P<path>[^:]+): (?P<rest>.+)$")

SELF_X = [FIELD[0], FIELD[2], FIELD[1], FIELD[3]]  # a bow-tie
HUGE = [[LON0, LAT0], [LON0 + 0.2, LAT0], [LON0 + 0.2, LAT0 + 0.2], [LON0, LAT0 + 0.2]]


@pytest.mark.parametrize(("files", "body", "expect"), [
    ({"f.geojson": "{not json"}, "area: {file: f.geojson}", r"f\.geojson: not GeoJSON"),
    ({"f.kml": "<kml><Placemark>"}, "area: {file: f.kml}", r"f\.kml: not KML \(invalid XML"),
    ({"f.geojson": collection(feature(FIELD, "road", kind="LineString", coords=FIELD))},
     "area: {file: f.geojson}", r'f\.geojson: feature 0 "road": a LineString, expected'),
    ({"f.kml": kml(FIELD).replace("<Polygon><outerBoundaryIs><LinearRing>", "<Point>")
      .replace("</LinearRing></outerBoundaryIs></Polygon>", "</Point>")},
     "area: {file: f.kml}", r'f\.kml: placemark 0 "field": a Point, expected a Polygon'),
    ({"f.geojson": collection(feature(FIELD), feature(SELF_X, "bowtie"))},
     "area: {file: f.geojson, feature: bowtie}",
     r'f\.geojson: feature 1 "bowtie": not a valid polygon: self-intersection'),
    ({"f.geojson": collection(feature([[la, lo] for lo, la in FIELD], "swapped"))},
     f"origin: {{lat: {LAT0}, lon: {LON0}}}\narea: {{file: f.geojson}}",
     r"longitude and latitude look swapped"),
    ({"f.geojson": collection(feature([[lo, la + 60] for lo, la in FIELD], "north"))},
     "area: {file: f.geojson}", r'feature 0 "north": vertex 0: latitude 98\.\d+.*out of range'),
    ({"f.geojson": collection(feature(HUGE, "county"))}, "area: {file: f.geojson}",
     r'area from f\.geojson \(feature 0 "county"\) covers 3\d\d km², more than the limit'),
    ({"f.geojson": collection(feature(FIELD), feature(LINE))}, "area: {file: f.geojson}",
     r"f\.geojson: has 2 polygons \(feature 0, feature 1\); one area is one polygon"),
    ({"l.geojson": collection(feature(SELF_X, "pylon"))},
     "area: {file: f.geojson}\nno_fly: [{file: l.geojson}]",
     r'l\.geojson: feature 0 "pylon": not a valid polygon'),
    ({"f.plan": json.dumps({"fileType": "Plan", "geoFence": {"polygons": [
        {"inclusion": True, "polygon": [[lo, la] for lo, la in FIELD]}]}})},
     f"origin: {{lat: {LAT0}, lon: {LON0}}}\narea: {{file: f.plan}}",
     r"f\.plan \(geoFence\.polygons\[0\]\) lies \d+ km .*look swapped"),
    ({}, "area: {file: ../outside.geojson}", r"lies outside the mission's folder"),
    ({}, "area: {file: nothere.geojson}", r"nothere\.geojson: no such file"),
])
def test_bad_geographic_files_are_one_line_naming_file_and_feature(
        tmp_path: Path, files: dict, body: str, expect: str) -> None:
    files = {"f.geojson": collection(feature(FIELD)), **files}
    path = mission(tmp_path, body + "\n", files)
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output + result.stderr
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1, result.stderr
    m = LINE_RE.match(errors[0])
    assert m and m["file"] == str(path), errors[0]
    assert re.search(expect, m["rest"]), errors[0]


@pytest.mark.parametrize(("map_", "expect"), [
    ("map: {raster: r.npy}\n", r"needs 'bounds'"),
    ("map: {raster: neg.npy, bounds: [-8.3, 38.6, -8.1, 38.7]}\n", r"neg\.npy: negative value"),
    ("map: {points: s.csv}\n", r"s\.csv: line 3: lat 'x' is not a number"),
    ("map: {lkp: {lat: 38.65, lon: -8.2, elapsed_min: 10, speed_kmh: {mean: 3, sd: 0}}}\n",
     r"map\.lkp\.speed_kmh\.sd: "),
    ("map: {raster: r.npy, points: s.csv}\n", r"exactly one of"),
])
def test_bad_map_sources_are_one_line(tmp_path: Path, map_: str, expect: str) -> None:
    np.save(tmp_path / "r.npy", np.ones((10, 10)))
    np.save(tmp_path / "neg.npy", -np.ones((10, 10)))
    files = {"f.geojson": collection(feature(FIELD)),
             "s.csv": f"lon,lat,radius_m\n{LON0},{LAT0},10\n{LON0},x,10\n"}
    path = mission(tmp_path, "area: {file: f.geojson}\n", files, map_=map_)
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and re.search(expect, errors[0]), result.stderr


def test_a_missing_optional_package_names_the_extra(tmp_path: Path, monkeypatch) -> None:
    real = builtins.__import__

    def no_shapely(name: str, *args, **kwargs):
        if name == "shapely" or name.startswith("shapely."):
            raise ImportError("No module named 'shapely'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_shapely)
    monkeypatch.delitem(__import__("sys").modules, "shapely", raising=False)
    path = mission(tmp_path, "area: {file: f.geojson}\n",
                   {"f.geojson": collection(feature(FIELD))})
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 1
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and "uavmission[geo]" in errors[0] and "shapely" in errors[0]


def test_validate_prints_the_area_in_m2_and_ha_and_the_fit(tmp_path: Path) -> None:
    csv = f"lon,lat\n{LON0 + 100 / M_LON},{LAT0 + 100 / M_LAT}\n"
    path = mission(tmp_path, "area: {file: f.geojson}\n",
                   {"f.geojson": collection(feature(FIELD, "North")), "s.csv": csv},
                   map_="map: {points: s.csv, radius_m: 30}\n")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 0, result.stderr
    assert re.search(r'geo area  from f\.geojson \(feature 0 "North"\): [\d,]+ m² '
                     r"\([\d.]+ ha\)", result.output)
    assert re.search(r"map fit   1 component\(s\) by BIC .* L1 distance 0\.\d+, mass outside "
                     r"the area [\d.]+%", result.output)
    with pytest.raises(InputError):
        load_mission(mission(tmp_path, "area: {file: f.geojson, lonlat: [[0, 0]]}\n", {}))
