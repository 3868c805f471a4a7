"""The navigation-error margin and the barometric height on seeded GPS runs: the true
path stays inside with the margin and leaves without it; the altitude holds on the
barometer and not on GPS height; ``--strict`` turns a violation into exit 1."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uavmission.api.mission import open_mission
from uavmission.api.simulate import SimulateOptions, run_simulate, simulation_settings
from uavmission.cli import app
from uavmission.core.geometry import box_polygon, distance_to_polygon_boundary
from uavmission.planners.problem import coverage_problem, keep_in_problem

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
GAZEBO = MISSIONS / "gazebo-experiment-1.yaml"
GPS_RUN = dict(plant="quadrotor", gps="gps", seed=1, duration=30.0, timing=False,
               record=False)


def _fly(tmp_path: Path, k: float, name: str, tracking: float | None = None,
         **extra) -> dict:
    loaded = open_mission(GAZEBO)
    base = simulation_settings(loaded, SimulateOptions())
    sim = base.model_copy(update={"gps": base.gps.model_copy(update={"margin_sigmas": k}),
                                  "tracking_margin": tracking})
    opts = SimulateOptions(**{**GPS_RUN, **extra}, simulation=sim)
    return run_simulate(loaded, tmp_path / name, opts).summary


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict]:
    tmp = tmp_path_factory.mktemp("margin")
    # a 2.5 m GPS bias σ drifts the estimate; the planner hugs the map's edge-to-edge mass
    return {"none": _fly(tmp, 0.0, "none", tracking=0.0, wind_speed=3.0),
            "margin": _fly(tmp, 2.5, "margin", wind_speed=3.0)}


def test_without_a_margin_the_true_path_leaves_the_area(runs) -> None:
    assert runs["none"]["navigation_margin_m"] == 0.0
    assert runs["none"]["violations"]["area"]["samples"] > 0


def test_with_the_margin_the_true_path_stays_inside(runs) -> None:
    s = runs["margin"]
    # k·σ_h of the gps profile and the quadrotor's 0.5 m tracking margin, in quadrature
    assert s["navigation_margin_m"] == pytest.approx(np.hypot(2.5 * np.hypot(1.0, 0.05), 0.5))
    assert s["violations"]["area"]["samples"] == 0
    assert s["area_violations"] == 0


def test_the_true_positions_are_inside_the_box(tmp_path) -> None:
    s = _fly(tmp_path, 2.5, "m", duration=20.0)
    rows = np.genfromtxt(tmp_path / "m" / "trajectory.csv", delimiter=",", names=True)
    xy = np.stack([rows["x"], rows["y"]], axis=1)
    box = box_polygon(0.0, 0.0, 8.0, 8.0)
    inside = (xy >= 0.0).all(axis=1) & (xy <= 8.0).all(axis=1)
    assert inside.all(), distance_to_polygon_boundary(xy[~inside], box).max()
    # and the estimate the planner steered was kept about the margin inside the box, once
    # it got there from the start at (1, 1): the reference is, and the quadrotor follows
    # it within ~0.6 m (its rotor drag and lag at 2 m/s)
    est = np.stack([rows["est_x"], rows["est_y"]], axis=1)[rows["t"] >= 5.0]
    ref = np.stack([rows["ref_x"], rows["ref_y"]], axis=1)[rows["t"] >= 5.0]
    m = s["navigation_margin_m"]
    assert ref.min() > m - 0.05 and ref.max() < 8.0 - m + 0.05
    assert est.min() > m - 1.0 and est.max() < 8.0 - m + 1.0


def test_keep_in_problem_shrinks_the_area_and_grows_the_zones() -> None:
    p = coverage_problem(open_mission(MISSIONS / "coverage-nofly.yaml").mission)
    k = keep_in_problem(p, 1.0)
    assert np.all(distance_to_polygon_boundary(k.area, p.area) == pytest.approx(1.0))
    assert [c[2] for c in k.no_fly_circles] == [c[2] + 1.0 for c in p.no_fly_circles]
    assert keep_in_problem(p, 0.0) is p


def test_baro_height_holds_the_altitude_gps_height_does_not(tmp_path) -> None:
    baro = _fly(tmp_path, 2.5, "baro")
    gps = _fly(tmp_path, 2.5, "gps", height="gps")
    band = baro["altitude_band_m"]
    assert band == [3.5, 6.5]
    assert baro["violations"]["altitude"]["samples"] == 0
    assert baro["min_altitude_m"] > band[0]
    assert gps["violations"]["altitude"]["samples"] > 0
    assert gps["min_altitude_m"] < baro["min_altitude_m"]
    rows = np.genfromtxt(tmp_path / "baro" / "trajectory.csv", delimiter=",", names=True)
    assert rows["z"].min() == pytest.approx(baro["min_altitude_m"], abs=0.05)
    assert np.all(rows["ref_z"] == 5.0)
    assert np.abs(rows["est_z"] - rows["z"]).max() < 1.5


def test_strict_exits_1_on_a_violation_and_0_without(tmp_path) -> None:
    common = ["simulate", str(GAZEBO), "--plant", "quadrotor", "--gps", "gps", "--seed", "1",
              "--duration", "15", "--no-timing", "-q", "--strict"]
    bad = CliRunner().invoke(app, [*common, "--height", "gps", "-o", str(tmp_path / "a")])
    assert bad.exit_code == 1, bad.output
    assert "--strict" in bad.stderr
    good = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "b")])
    assert good.exit_code == 0, good.output
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert sum(v["samples"] for v in summary["violations"].values()) == 0


def test_the_keep_in_margin_adds_the_tracking_margin_in_quadrature() -> None:
    from uavmission.config.simulation import (
        QUADROTOR_TRACKING_MARGIN,
        GpsSettings,
        Simulation,
        keep_in_margin,
    )

    gps = GpsSettings(profile="gps", margin_sigmas=3.0)
    nav = 3.0 * np.hypot(1.0, 0.05)
    assert keep_in_margin(Simulation(plant="double-integrator", gps=gps)) == pytest.approx(nav)
    assert keep_in_margin(Simulation(plant="quadrotor", gps=gps)) == pytest.approx(
        np.hypot(nav, QUADROTOR_TRACKING_MARGIN))
    assert keep_in_margin(Simulation(plant="quadrotor", gps=gps, tracking_margin=0.0)) == \
        pytest.approx(nav)
    assert keep_in_margin(Simulation(plant="quadrotor")) == pytest.approx(
        QUADROTOR_TRACKING_MARGIN)  # no GPS error: only the tracking margin
