"""The report's map page: every layer present, the path in lat/lon as pymap3d gives it,
the footprint union's area against a brute-force grid count, the offline fallback, and
(where Chromium is installed) the page rendered without a network."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pymap3d
import pytest

pytest.importorskip("folium")
pytest.importorskip("shapely")

from uavmission.api.export import ExportOptions, export_waypoints  # noqa: E402
from uavmission.api.mission import open_mission  # noqa: E402
from uavmission.api.plan import run_plan  # noqa: E402
from uavmission.api.report import build_report  # noqa: E402
from uavmission.recording.reader import read_run  # noqa: E402
from uavmission.report.map_page import LAYERS, footprint_union, map_layers  # noqa: E402

MISSION = Path(__file__).resolve().parents[2] / "missions" / "coverage-nofly.yaml"


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("map") / "run"
    run_plan(open_mission(MISSION), run, duration=8.0, planner_kind="greedy")
    export_waypoints(run, ExportOptions(formats=["geojson"]))
    build_report([run], run / "report")
    return run


def test_the_page_is_linked_and_has_every_layer(report) -> None:
    page = (report / "report" / "map.html").read_text(encoding="utf-8")
    assert 'href="map.html"' in (report / "report" / "report.html").read_text(encoding="utf-8")
    for name in LAYERS:  # folium's layer control names each group; the fallback too
        assert f'data-layer="{name}"' in page
        assert f'"{name}"' in page
    assert "openstreetmap" in page.lower()


def test_the_path_is_where_pymap3d_puts_it(report) -> None:
    log = read_run(report)
    layers = map_layers(log)
    assert layers is not None
    lat0, lon0, alt0 = log.origin
    xy = log.trajectory.positions
    lat, lon, _ = pymap3d.enu2geodetic(xy[:, 0], xy[:, 1], 0.0, lat0, lon0, alt0)
    got = np.array(layers["path"][0]["latlon"])
    np.testing.assert_allclose(got[:, 0], lat, atol=1e-9)
    np.testing.assert_allclose(got[:, 1], lon, atol=1e-9)
    assert len(layers["waypoints"][0]["latlon"]) > 2


def test_footprint_union_area_against_a_grid_count() -> None:
    t = np.linspace(0, 2 * np.pi, 200)
    path = np.stack([5 * np.cos(t), 3 * np.sin(2 * t)], axis=1)
    r = 0.8
    rings = footprint_union(path, r)
    g = np.linspace(-7, 7, 561)
    pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    # brute force: cells within r of the polyline (dense samples of it)
    dense = np.concatenate([np.linspace(a, b, 20, endpoint=False)
                            for a, b in zip(path[:-1], path[1:], strict=True)])
    from scipy.spatial import cKDTree

    near = cKDTree(dense).query(pts, distance_upper_bound=r)[0] < r
    brute = near.mean() * 14.0**2

    def area(v: np.ndarray) -> float:
        return 0.5 * abs(float(np.dot(v[:-1, 0], v[1:, 1]) - np.dot(v[1:, 0], v[:-1, 1])))

    union = sum(area(p[0]) - sum(area(h) for h in p[1:]) for p in rings)
    assert union == pytest.approx(brute, rel=0.01)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Chromium not installed")
def test_offline_the_geometry_still_shows(report, tmp_path) -> None:
    """Chromium has no network here: Leaflet does not load, the SVG fallback shows."""
    out = subprocess.run(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
         "--virtual-time-budget=5000", (report / "report" / "map.html").as_uri()],
        capture_output=True, text=True, timeout=120)
    dom = out.stdout
    fallback = re.search(r'<div id="uavmission-offline-map" style="([^"]*)"', dom)
    assert fallback is not None, out.stderr[-500:]
    if "leaflet" not in dom.lower() or 'class="leaflet-' not in dom:
        assert "display: block" in fallback.group(1) or "display:block" in fallback.group(1)
