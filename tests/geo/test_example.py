"""The bundled field example: make_example.py reproduces the committed files, and the
mission that names them validates with its area and fit."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uavmission.cli import app

FIELDS = Path(__file__).resolve().parents[2] / "missions" / "fields"


def test_make_example_reproduces_the_committed_files(tmp_path: Path, monkeypatch) -> None:
    rasterio = pytest.importorskip("rasterio")
    spec = importlib.util.spec_from_file_location("make_example", FIELDS / "make_example.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "HERE", tmp_path)
    module.main()
    for name in ("field.geojson", "powerline.geojson", "field.plan", "lfield.geojson",
                 "lfield.plan"):
        assert json.loads((tmp_path / name).read_text()) == json.loads(
            (FIELDS / name).read_text()), name
    # The L-field's mission and the lost-person search are what `mission new` writes
    # from those files.
    for name in ("lfield-mission.yaml", "lkp-search.yaml"):
        assert (tmp_path / name).read_text() == (FIELDS / name).read_text(), name
    with rasterio.open(tmp_path / "fire-risk.tif") as a, \
            rasterio.open(FIELDS / "fire-risk.tif") as b:
        assert a.transform == b.transform and a.crs == b.crs
        np.testing.assert_array_equal(a.read(1), b.read(1))


def test_the_field_mission_validates_with_its_area_and_fit() -> None:
    pytest.importorskip("rasterio")
    result = CliRunner().invoke(app, ["validate", str(FIELDS / "field-mission.yaml")])
    assert result.exit_code == 0, result.stderr
    assert 'geo area  from field.geojson (feature 0 "North field"): 75,337 m² (7.534 ha)' \
        in result.output
    assert "map fit   " in result.output and "from raster fire-risk.tif" in result.output


def test_the_l_field_mission_validates_with_its_hole(tmp_path: Path) -> None:
    pytest.importorskip("rasterio")
    result = CliRunner().invoke(app, ["validate", str(FIELDS / "lfield-mission.yaml")])
    assert result.exit_code == 0, result.stderr
    assert "area      polygon, 6 vertices, 1 hole(s)" in result.output
    # The same field from the .plan: the L is the inclusion fence, the wood and the power
    # line are exclusion fences (no-fly zones there).
    out = tmp_path / "m.yaml"
    result = CliRunner().invoke(app, ["mission", "new", "--area", str(FIELDS / "lfield.plan"),
                                      "--no-fly", str(FIELDS / "lfield.plan"), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "non-convex" in result.output
    result = CliRunner().invoke(app, ["validate", str(out)])
    assert result.exit_code == 0, result.stderr
    assert "no-fly" in result.output and result.output.count("polygon, ") >= 3


def test_the_lost_person_search_validates_with_a_ring_around_its_last_known_position() -> None:
    # Last seen 3 min ago at 3 km/h: the map's mass lies on a ring of about 150 m around
    # the point, not at it (checked on the fitted mixture the file holds).
    from uavmission.config.loader import load_mission

    result = CliRunner().invoke(app, ["validate", str(FIELDS / "lkp-search.yaml")])
    assert result.exit_code == 0, result.output
    spec = importlib.util.spec_from_file_location("make_example", FIELDS / "make_example.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    mission = load_mission(FIELDS / "lkp-search.yaml").mission
    import pymap3d

    lon, lat = module.lonlat(*module.LKP_EN)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, mission.origin.lat, mission.origin.lon, 0.0)
    mix = mission.mixture()
    rng = np.random.default_rng(0)
    k = rng.choice(len(mix.weights), size=20000, p=mix.weights / mix.weights.sum())
    chol = np.linalg.cholesky(mix.covs)
    samples = mix.means[k] + np.einsum("nij,nj->ni", chol[k], rng.standard_normal((20000, 2)))
    dist = np.hypot(samples[:, 0] - e, samples[:, 1] - n)
    # 3 min at 3 km/h is 150 m: little mass near the point, the median near 150 m.
    assert np.mean(dist < 50.0) < 0.05
    assert 110.0 < np.median(dist) < 190.0
