"""QGC .plan: a JSON Schema mirroring QGC's loader accepts ours and rejects broken variants;
items, fence and home checked against the mission and an independent inverse (pymap3d)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import numpy as np
import pymap3d
import pytest
from scipy.integrate import quad

from exporters.fixtures import AXES, NO_FLY, OMEGA, ORIGIN, ellipse_trajectory, mission
from uavmission.api.export import build_export
from uavmission.exporters import QgcPlanExporter

SCHEMA = json.loads((Path(__file__).parent / "qgc_plan.schema.json").read_text())
# QGroundControl's own sample plan, kept as a data file (see data/README.md).
QGC_SAMPLE = Path(__file__).parent / "data" / "qgc-simple_square.plan"


def validator() -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    return jsonschema.Draft202012Validator(SCHEMA)


def plan(end: str = "rtl", firmware: str = "px4", **kw) -> dict:
    m = mission(no_fly=NO_FLY, **kw)
    export = build_export(m, ellipse_trajectory(), file="test.yaml", end=end, firmware=firmware)
    return json.loads(QgcPlanExporter().render(export))


@pytest.mark.parametrize("end", ["rtl", "land", "hold"])
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_schema_accepts_our_plans(end: str, firmware: str) -> None:
    validator().validate(plan(end, firmware))


def test_schema_accepts_qgcs_own_test_plan() -> None:
    validator().validate(json.loads(QGC_SAMPLE.read_text()))


def _drop(doc: dict, *path) -> None:
    for p in path[:-1]:
        doc = doc[p]
    del doc[path[-1]]


BROKEN = {
    "no fileType": lambda d: _drop(d, "fileType"),
    "no version": lambda d: _drop(d, "version"),
    "no groundStation": lambda d: _drop(d, "groundStation"),
    "no geoFence": lambda d: _drop(d, "geoFence"),
    "no rallyPoints": lambda d: _drop(d, "rallyPoints"),
    "no mission items": lambda d: _drop(d, "mission", "items"),
    "mission version 1": lambda d: d["mission"].__setitem__("version", 1),
    "6 params": lambda d: d["mission"]["items"][2]["params"].pop(),
    "string autoContinue": lambda d: d["mission"]["items"][2].__setitem__("autoContinue", "true"),
    "2 of 3 altitude keys": lambda d: _drop(d, "mission", "items", 2, "AMSLAltAboveTerrain"),
    "2-number home": lambda d: d["mission"]["plannedHomePosition"].pop(),
    "doJumpId 0": lambda d: d["mission"]["items"][0].__setitem__("doJumpId", 0),
    "fence polygon version 2": lambda d: d["geoFence"]["polygons"][0].__setitem__("version", 2),
    "no circle radius": lambda d: _drop(d, "geoFence", "circles", 0, "circle", "radius"),
}


@pytest.mark.parametrize("name", BROKEN)
def test_schema_rejects_broken_plans(name: str) -> None:
    doc = copy.deepcopy(plan())
    BROKEN[name](doc)
    assert not validator().is_valid(doc)


def test_items_follow_the_flight() -> None:
    doc = plan()
    m = doc["mission"]
    items = m["items"]
    traj = ellipse_trajectory()
    n_wp = len(range(0, len(traj), 5))  # every 0.5 s of a 0.1 s trajectory
    commands = [it["command"] for it in items]
    assert commands[:2] == [22, 178] and commands[-1] == 20
    assert [c for c in commands if c != 178] == [22] + [16] * (n_wp - 1) + [20]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    assert all(it["type"] == "SimpleItem" and it["autoContinue"] is True for it in items)
    takeoff, speed = items[0], items[1]
    assert takeoff["frame"] == 3 and takeoff["params"][6] == 15.0 and takeoff["Altitude"] == 15.0
    assert speed["frame"] == 2 and "Altitude" not in speed
    assert speed["params"][0] == 1 and speed["params"][2] == -1
    for it in items[2:-1]:
        if it["command"] == 178:
            continue
        assert it["frame"] == 3 and it["AltitudeMode"] == 1 and it["params"][6] == 15.0
        assert it["params"][3] is None  # PX4: yaw unset
        assert it["params"][1] == pytest.approx(0.5 * 2.0)  # acceptance: r / 2
    assert m["firmwareType"] == 12 and m["vehicleType"] == 2 and m["globalPlanAltitudeMode"] == 1
    # Waypoints back in local metres (independent inverse) sit on the trajectory samples.
    lat = np.array([it["params"][4] for it in items if it["frame"] == 3])
    lon = np.array([it["params"][5] for it in items if it["frame"] == 3])
    e, n, _ = pymap3d.geodetic2enu(lat, lon, ORIGIN[2] + 15.0, *ORIGIN)
    expected = traj.positions[::5]
    assert np.max(np.hypot(e - expected[:, 0], n - expected[:, 1])) < 0.01
    assert m["plannedHomePosition"] == [lat[0], lon[0], ORIGIN[2]]


def test_planned_speed_is_the_mean_speed_of_the_plan() -> None:
    # Exact arc length of the ellipse over the 60 s, divided by the duration.
    def speed(t: float) -> float:
        return float(OMEGA * np.hypot(AXES[0] * np.sin(OMEGA * t), AXES[1] * np.cos(OMEGA * t)))

    mean = quad(speed, 0.0, 60.0)[0] / 60.0
    m = plan()["mission"]
    assert m["hoverSpeed"] == pytest.approx(mean, rel=1e-3) == m["cruiseSpeed"]


def test_each_leg_carries_its_planned_speed_within_the_tolerance() -> None:
    # The ellipse is flown at 2..3 m/s: the speed items follow it, each leg's commanded
    # speed within 0.25 m/s of its own planned speed (chord over 0.5 s).
    m = plan()["mission"]
    legs, speed = [], None
    for it in m["items"][1:]:
        if it["command"] == 178:
            assert it["params"][0] == 1 and it["params"][2] == -1
            speed = it["params"][1]
        elif it["command"] == 16:
            legs.append(speed)
    traj = ellipse_trajectory()
    wp = traj.positions[::5]
    planned = np.linalg.norm(np.diff(wp, axis=0), axis=1) / 0.5
    assert np.max(np.abs(np.array(legs) - planned)) <= 0.25 + 1e-9
    changes = [it for it in m["items"] if it["command"] == 178]
    assert 4 <= len(changes) < len(legs) / 4  # merged, but not one averaged speed
    values = [it["params"][1] for it in changes]
    assert all(a != b for a, b in zip(values, values[1:], strict=False))


@pytest.mark.parametrize(("end", "last"), [("rtl", 20), ("land", 21), ("hold", 16)])
def test_end_action(end: str, last: int) -> None:
    items = plan(end)["mission"]["items"]
    assert items[-1]["command"] == last
    if end == "land":
        assert items[-1]["params"][4:6] == items[-2]["params"][4:6]
        assert items[-1]["params"][6] == 0 and items[-1]["Altitude"] == 0
    if end == "rtl":
        assert items[-1]["frame"] == 2 and "Altitude" not in items[-1]


def test_ardupilot_flavour() -> None:
    doc = plan(firmware="ardupilot")
    assert doc["mission"]["firmwareType"] == 3
    assert all(p is not None for it in doc["mission"]["items"] for p in it["params"])


def test_geofence_holds_area_and_no_fly_zones() -> None:
    fence = plan()["geoFence"]
    assert fence["version"] == 2
    area, barn = fence["polygons"]
    assert area["inclusion"] is True and barn["inclusion"] is False
    (tower,) = fence["circles"]
    assert tower["inclusion"] is False and tower["circle"]["radius"] == 5.0
    up = ORIGIN[2] + 15.0
    e, n, _ = pymap3d.geodetic2enu(*tower["circle"]["center"], up, *ORIGIN)
    assert np.hypot(e - 50.0, n - 40.0) < 0.01
    pts = np.array(area["polygon"])
    e, n, _ = pymap3d.geodetic2enu(pts[:, 0], pts[:, 1], up, *ORIGIN)
    box = {(0.0, 0.0), (100.0, 0.0), (100.0, 80.0), (0.0, 80.0)}
    assert {(round(a, 2) + 0.0, round(b, 2) + 0.0) for a, b in zip(e, n, strict=True)} == box
    pts = np.array(barn["polygon"])
    e, n, _ = pymap3d.geodetic2enu(pts[:, 0], pts[:, 1], up, *ORIGIN)
    assert sorted(zip(np.round(e, 2), np.round(n, 2), strict=True)) == [(5, 5), (10, 12), (15, 5)]
    assert plan()["rallyPoints"] == {"version": 2, "points": []}
