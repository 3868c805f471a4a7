"""``simulate --from-plan``: a hand-made two-waypoint .plan flown in PX4-like mission mode
on the quadrotor goes along the straight line, in the time a jerk-limited profile takes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from exporters.fixtures import ORIGIN, mission_yaml
from uavmission.config.loader import load_mission_text
from uavmission.errors import InputError
from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic
from uavmission.runner.mission_mode import Px4MissionParams

START, END = (10.0, 40.0), (50.0, 40.0)
SPEED, RADIUS = 2.0, 0.5


def _item(command: int, frame: int, params: list, k: int) -> dict:
    return {"type": "SimpleItem", "command": command, "frame": frame, "autoContinue": True,
            "doJumpId": k, "params": params}


def two_waypoint_plan(path: Path) -> Path:
    lat, lon, _ = enu_to_geodetic(np.array([START, END]), GeoOrigin(*ORIGIN), 15.0)
    items = [_item(22, 3, [0, 0, 0, None, lat[0], lon[0], 15.0], 1),
             _item(178, 2, [1, SPEED, -1, 0, 0, 0, 0], 2),
             _item(16, 3, [0, RADIUS, 0, None, lat[1], lon[1], 15.0], 3)]
    doc = {"fileType": "Plan", "version": 1, "mission": {"items": items}}
    path.write_text(json.dumps(doc))
    return path


def closed_form_time(distance: float, v: float, a: float, j: float, radius: float) -> float:
    """Rest to rest over ``distance`` at cruise ``v`` with a jerk-limited (S-curve)
    trapezoid: each speed change takes v/a + a/j and covers v (v/a + a/j) / 2; the
    waypoint counts as reached ``radius`` before the end, flown at the last ≈ braking
    speeds (taken as the time to cover it at v / 2)."""
    t_change = v / a + a / j
    return distance / v + t_change - radius / (v / 2)


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> dict:
    from uavmission.api.fly_plan import run_simulate_plan
    from uavmission.api.simulate import SimulateOptions

    tmp = tmp_path_factory.mktemp("fly")
    text = mission_yaml(start=START, max_speed=3.0) + (
        "planner: {sample_time: 0.1, duration: 30.0}\n"
        "simulation: {plant: quadrotor}\n")
    loaded = load_mission_text(text, file=str(tmp / "m.yaml"), path=tmp / "m.yaml")
    plan = two_waypoint_plan(tmp / "two.plan")
    run = run_simulate_plan(loaded, tmp / "run", plan, SimulateOptions(
        gps="none", wind_speed=0.0, turbulence="none", timing=False, record=False))
    rows = np.genfromtxt(tmp / "run" / "trajectory.csv", delimiter=",", names=True)
    return {"summary": run.summary, "rows": rows}


def test_flies_the_straight_line(flown: dict) -> None:
    rows = flown["rows"]
    cross_track = np.abs(rows["y"] - START[1])
    assert np.max(cross_track) < 0.05  # m: calm air, a straight leg
    assert np.max(rows["x"]) < END[0] + 0.3  # no overshoot past the waypoint
    speed = np.hypot(rows["vx"], rows["vy"])
    assert np.max(speed) == pytest.approx(SPEED, abs=0.1)  # DO_CHANGE_SPEED is the cruise


def test_reaches_the_waypoint_in_the_jerk_limited_time(flown: dict) -> None:
    fp = flown["summary"]["from_plan"]
    assert fp["reached"] == fp["waypoints"] == 1
    p = Px4MissionParams()
    expected = closed_form_time(END[0] - START[0], SPEED, p.acc_hor, p.jerk_auto, RADIUS)
    # PX4 brakes conservatively (computeMaxSpeedFromDistance keeps a 2a/j margin) and the
    # quadrotor lags its setpoint by ~0.1 s: later than the time-optimal profile, by less
    # than 10 % of it; never earlier than 0.5 s before it.
    assert expected - 0.5 <= fp["completed_s"] <= 1.1 * expected
    assert flown["summary"]["command"] == "mission"


def test_a_plan_with_an_unknown_command_is_refused(tmp_path: Path) -> None:
    from uavmission.exporters.mission_read import read_flight_plan

    path = two_waypoint_plan(tmp_path / "x.plan")
    doc = json.loads(path.read_text())
    doc["mission"]["items"][2]["command"] = 31  # loiter to altitude
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"mission.items\[2\].command.*command 31"):
        read_flight_plan(path)


def test_the_wpl_and_the_plan_of_one_export_fly_the_same_waypoints(tmp_path: Path) -> None:
    from exporters.fixtures import export_run
    from uavmission.exporters.mission_read import read_flight_plan

    result = export_run(tmp_path, formats=["qgc-plan", "qgc-wpl"])
    a, b = (read_flight_plan(f) for f in result.files)
    assert np.allclose(a.lat, b.lat) and np.allclose(a.lon, b.lon)
    assert np.allclose(a.speed[1:], b.speed[1:]) and np.allclose(a.acceptance, b.acceptance)
    assert a.source is not None and a.source["coverage_final"] == pytest.approx(0.25)  # H(30 s)
    assert b.source is None and math.isfinite(a.source["coverage_mean"])
