"""`uavmission mission new`: the file it writes validates, plans as is (a few seconds),
names its sources and the fit; bad inputs are one line naming the option and file."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

FIELDS = Path(__file__).resolve().parents[2] / "missions" / "fields"


def invoke(*args: str):
    result = CliRunner().invoke(app, list(args))
    assert "Traceback" not in result.output + result.stderr
    return result


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("rasterio")
    out = tmp_path_factory.mktemp("new") / "field.yaml"
    result = invoke("mission", "new", "--area", str(FIELDS / "field.geojson"),
                    "--no-fly", str(FIELDS / "powerline.geojson"),
                    "--map", str(FIELDS / "fire-risk.tif"), "--radius", "15",
                    "--max-speed", "8", "--duration", "120", "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert re.search(r"map fit   \d component\(s\) by BIC \(cap 8\) .* L1 distance 0\.\d+",
                     result.output)
    return out


def test_the_file_names_its_sources_and_the_fit_and_validates(written: Path) -> None:
    text = written.read_text()
    assert "field.geojson" in text and "powerline.geojson" in text and "fire-risk.tif" in text
    assert re.search(r"# .*L1 distance input/fit 0\.\d+", text)
    assert written.with_suffix(".map.png").stat().st_size > 10_000
    result = invoke("validate", "--json", str(written))
    assert result.exit_code == 0, result.stderr
    entry = json.loads(result.output)["files"][0]
    # Self-contained: local metres only, nothing left to read.
    assert entry["geo"] is None
    summary = entry["summary"]
    assert summary["area"]["area_m2"] == pytest.approx(75_337, rel=0.001)
    assert summary["no_fly"] == ["power line (polygon, 6 vertices)"]
    assert len(summary["components"]) >= 2


def test_the_file_plans_as_is(written: Path, tmp_path: Path) -> None:
    result = invoke("plan", str(written), "-o", str(tmp_path / "run"), "--duration", "5",
                    "--quiet")
    assert result.exit_code == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "completed"


def test_the_same_field_from_a_plan_and_kml_free_lkp(tmp_path: Path) -> None:
    out = tmp_path / "lkp.yaml"
    result = invoke("mission", "new", "--area", str(FIELDS / "field.plan"),
                    "--no-fly", str(FIELDS / "field.plan"), "--lkp", "38.6546,-8.2149",
                    "--elapsed", "3", "--lkp-speed", "3,1", "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert "last known position" in out.read_text()
    assert invoke("validate", "-q", str(out)).exit_code == 0


def test_bad_inputs_are_one_line_naming_the_option(tmp_path: Path) -> None:
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "Point", "coordinates": [0, 0]}')
    result = invoke("mission", "new", "--area", str(bad), "-o", str(tmp_path / "x.yaml"))
    assert result.exit_code == 2
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1
    assert errors[0].startswith("error: command line: --area: ") and "bad.geojson" in errors[0]
    assert "a Point, expected a Polygon" in errors[0]
    assert not (tmp_path / "x.yaml").exists()
    shutil.copy(FIELDS / "field.geojson", tmp_path / "f.geojson")
    (tmp_path / "x.yaml").write_text("keep me")
    result = invoke("mission", "new", "--area", str(tmp_path / "f.geojson"), "-o",
                    str(tmp_path / "x.yaml"))
    assert result.exit_code == 2 and "--force" in result.stderr
    assert (tmp_path / "x.yaml").read_text() == "keep me"
    result = invoke("mission", "new", "--area", str(tmp_path / "f.geojson"), "--lkp", "1",
                    "-o", str(tmp_path / "y.yaml"))
    assert result.exit_code == 2 and "--lkp: must be LAT,LON" in result.stderr
