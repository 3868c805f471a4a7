"""MAVSDK's offline QGC importer (the `mavsdk` 4.x wheel's native binding) reads our .plan.

A system appears after one faked HEARTBEAT is passed to a ``raw://`` connection; no
network, no autopilot.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk", reason="mavsdk (4.x wheel) is not installed")

from exporters.fixtures import export_run  # noqa: E402

MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION = 5004


@pytest.fixture
def mission_raw():
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mavlink2

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection_with_handle("raw://")
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        heartbeat = mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR,
                                         mavlink2.MAV_AUTOPILOT_PX4, 0, 0, 0)
        sdk.pass_received_raw_bytes(heartbeat.pack(mav))
        system = sdk.first_autopilot(2.0)
        if system is None:
            pytest.skip("MAVSDK did not register the faked autopilot")
        yield MissionRaw(system)
    finally:
        sdk.destroy()


@pytest.mark.parametrize("end", ["rtl", "land", "hold"])
def test_mavsdk_imports_mission_fence_and_rally(tmp_path: Path, mission_raw, end: str) -> None:
    result = export_run(tmp_path, formats=["qgc-plan"], end=end)
    (path,) = result.files
    data = mission_raw.import_qgroundcontrol_mission(str(path))
    plan = json.loads(path.read_text())

    assert len(data.mission_items) == result.items == len(plan["mission"]["items"])
    for got, item in zip(data.mission_items, plan["mission"]["items"], strict=True):
        assert (got.command, got.frame) == (item["command"], item["frame"])
        if item["frame"] == 3:  # MISSION_ITEM_INT: degrees * 1e7
            assert abs(got.x - item["params"][4] * 1e7) <= 1
            assert abs(got.y - item["params"][5] * 1e7) <= 1
            assert got.z == pytest.approx(item["params"][6])

    fence = plan["geoFence"]
    vertices = sum(len(p["polygon"]) for p in fence["polygons"])
    assert len(data.geofence_items) == vertices + len(fence["circles"])
    commands = [g.command for g in data.geofence_items]
    assert commands.count(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION) == 4  # the area box
    assert commands.count(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION) == 3  # the barn
    assert commands.count(MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION) == 1  # the tower
    assert len(data.rally_items) == 0


def test_mavsdk_reads_each_speed_change_and_acceptance_radius(tmp_path: Path,
                                                               mission_raw) -> None:
    result = export_run(tmp_path, formats=["qgc-plan"])
    (path,) = result.files
    data = mission_raw.import_qgroundcontrol_mission(str(path))
    plan = json.loads(path.read_text())["mission"]["items"]
    speeds = [(g.param1, g.param2) for g in data.mission_items if g.command == 178]
    assert len(speeds) == result.speed_items > 1
    assert speeds == [(it["params"][0], pytest.approx(it["params"][1]))
                      for it in plan if it["command"] == 178]
    radii = [g.param2 for g in data.mission_items if g.command == 16]
    assert radii == [pytest.approx(result.acceptance_radius)] * (result.count - 1)
