"""GeoJSON (RFC 7946): [lon, lat] order, closed counter-clockwise rings, the right features."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pymap3d

from exporters.fixtures import ORIGIN, ellipse_trajectory, export_run


def ring_area(ring: list[list[float]]) -> float:
    x, y = np.array(ring).T
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_features_and_coordinates(tmp_path: Path) -> None:
    result = export_run(tmp_path, formats=["geojson"])
    doc = json.loads(result.files[0].read_text())
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("path") == 1 and kinds.count("area") == 1 and kinds.count("no_fly") == 2
    assert kinds.count("waypoint") == result.count
    up = ORIGIN[2] + 15.0

    path = next(f for f in doc["features"] if f["properties"]["kind"] == "path")
    assert path["geometry"]["type"] == "LineString"
    lon, lat = np.array(path["geometry"]["coordinates"]).T
    e, n, _ = pymap3d.geodetic2enu(lat, lon, up, *ORIGIN)
    traj = ellipse_trajectory()
    assert np.max(np.hypot(e - traj.positions[:, 0], n - traj.positions[:, 1])) < 0.01

    for f in doc["features"]:
        g = f["geometry"]
        if g["type"] == "Polygon":
            (ring,) = g["coordinates"]
            assert ring[0] == ring[-1] and len(ring) >= 4
            assert ring_area(ring) > 0  # exterior rings counter-clockwise (RFC 7946 3.1.6)
    tower = next(f for f in doc["features"] if f["properties"]["name"] == "tower")
    assert tower["properties"]["radius_m"] == 5.0
    lon, lat = np.array(tower["geometry"]["coordinates"][0]).T
    e, n, _ = pymap3d.geodetic2enu(lat, lon, up, *ORIGIN)
    r = np.hypot(e - 50.0, n - 40.0)
    assert r.min() >= 5.0 - 0.01  # the drawn zone encloses the real one
    assert r.max() <= 5.0 / np.cos(np.pi / 64) + 0.01

    points = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    assert [p["properties"]["index"] for p in points] == list(range(result.count))
    lon, lat = np.array([p["geometry"]["coordinates"] for p in points]).T
    e, n, _ = pymap3d.geodetic2enu(lat, lon, up, *ORIGIN)
    assert np.max(np.hypot(e - traj.positions[::5, 0], n - traj.positions[::5, 1])) < 0.01
