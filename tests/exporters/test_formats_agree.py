"""The .plan, the .waypoints and the CSV describe the same waypoints, item by item."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from exporters.fixtures import ORIGIN, ellipse_trajectory, export_run
from uavmission.exporters.geodesy import GeoOrigin, geodetic_to_enu


@pytest.mark.parametrize("selection", [{"every": 0.5}, {"every": 2.0}, {"tolerance": 0.5}])
def test_plan_waypoints_and_csv_agree(tmp_path: Path, selection: dict) -> None:
    result = export_run(tmp_path, **selection)
    by_suffix = {p.suffix: p for p in result.files}
    plan_items = json.loads(by_suffix[".plan"].read_text())["mission"]["items"]
    loader = mavwp.MAVWPLoader()
    loader.load(str(by_suffix[".waypoints"]))
    wpl_items = [loader.wp(i) for i in range(1, loader.count())]
    with open(by_suffix[".csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))

    assert len(plan_items) == len(wpl_items) == result.items
    for p, w in zip(plan_items, wpl_items, strict=True):
        assert (p["command"], p["frame"], p["autoContinue"]) == (w.command, w.frame,
                                                                  bool(w.autocontinue))
        wpl_params = [w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z]
        for a, b in zip(p["params"], wpl_params, strict=True):
            if a is None:
                assert math.isnan(b)
            else:
                assert b == pytest.approx(a, abs=1e-9)
    # Items that fly to a position, in order, are the CSV rows.
    located = [p for p in plan_items if p["command"] in (22, 16)]
    assert len(located) == len(rows) == result.count
    for p, row in zip(located, rows, strict=True):
        assert float(row["lat"]) == pytest.approx(p["params"][4], abs=1e-9)
        assert float(row["lon"]) == pytest.approx(p["params"][5], abs=1e-9)
        assert float(row["alt"]) == p["params"][6] == p["Altitude"]
    # And the CSV's own local and WGS84 columns are the same place (within 1 cm).
    lat = np.array([float(r["lat"]) for r in rows])
    lon = np.array([float(r["lon"]) for r in rows])
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    enu = geodetic_to_enu(lat, lon, ORIGIN[2] + 15.0, GeoOrigin(*ORIGIN))
    assert np.max(np.hypot(*(enu[:, :2] - xy).T)) < 0.01
    assert [int(r["index"]) for r in rows] == list(range(len(rows)))


def test_csv_columns_and_speeds(tmp_path: Path) -> None:
    result = export_run(tmp_path, formats=["csv"])
    with open(result.files[0], newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = np.array([[float(v) for v in r] for r in reader])
    assert header == ["index", "t", "x", "y", "lat", "lon", "alt", "speed"]
    traj = ellipse_trajectory()
    assert np.allclose(rows[:, 1], traj.t[::5], atol=1e-6)
    assert np.allclose(rows[:, 2:4], traj.positions[::5], atol=1e-6)
    assert np.allclose(rows[:, 7], np.linalg.norm(traj.velocities[::5], axis=1), atol=1e-6)
