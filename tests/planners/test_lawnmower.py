"""Lawnmower baseline: coverage of a uniform rectangle, feasibility on every row, geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.core.coverage import CoverageGrid, default_bounds
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon, points_in_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners.base import CoverageProblem
from uavmission.planners.lawnmower import (
    LawnmowerPlanner,
    LawnmowerSettings,
    clip_convex,
    default_lane_spacing,
)

V, A_MAX, TS, R = 4.0, 4.0, 0.1, 1.0


def _problem(width: float, height: float, duration: float, *, start=(1.0, 1.0, 0.0, 0.0),
             area=True, circles=(), polygon=None, mix=None) -> CoverageProblem:
    mix = mix or GaussianMixture(np.array([1.0]), np.array([[width / 2, height / 2]]),
                                 np.array([np.eye(2) * 50.0]))
    if polygon is not None:
        area_v = np.asarray(polygon, float)
    else:
        area_v = box_polygon(0.0, 0.0, width, height) if area else None
    return CoverageProblem(
        mixture=mix, radius=R, max_speed=V, max_accel=A_MAX, sample_time=TS,
        duration=duration, start=np.asarray(start, float), bounds=(0.0, 0.0, width, height),
        cell_size=0.05, area=area_v, no_fly_circles=tuple(circles),
    )


def _fly(planner: LawnmowerPlanner, prob: CoverageProblem) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop through the planner protocol on the ZOH model (2.29)."""
    A, B = double_integrator(prob.sample_time)
    planner.reset(prob)
    x = prob.start.astype(float)
    X, U = [x], []
    for _ in range(prob.steps):
        res = planner.step(x)
        assert res.predicted.shape == (planner.horizon + 1, 4)
        np.testing.assert_array_equal(res.predicted[0], x)
        U.append(res.control)
        x = A @ x + B @ res.control
        X.append(x)
    return np.asarray(X), np.asarray(U)


def _assert_feasible(X: np.ndarray, U: np.ndarray, prob: CoverageProblem) -> None:
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(U))
    assert np.max(np.hypot(*U.T)) <= prob.max_accel * (1 + 1e-12)
    assert np.max(np.hypot(*X[:, 2:].T)) <= prob.max_speed * (1 + 1e-12)
    if prob.area is not None:
        assert np.all(points_in_polygon(X[:, :2], prob.area))


def _uniform_coverage(X: np.ndarray, width: float, height: float, cell: float = 0.05) -> float:
    ny, nx = round(height / cell), round(width / cell)
    grid = CoverageGrid.from_mass(np.ones((ny, nx)), (0.0, 0.0, width, height), cell, R)
    return grid.add_path(X[:, :2])[-1] / grid.total_mass


@pytest.mark.parametrize("spacing", [None, 2.0 * R])
def test_covers_a_uniform_rectangle(spacing):
    prob = _problem(24.0, 12.0, 80.0)
    planner = LawnmowerPlanner(15, LawnmowerSettings(lane_spacing=spacing))
    X, U = _fly(planner, prob)
    _assert_feasible(X, U, prob)
    assert planner.path_duration < prob.duration  # the sweep finished
    assert _uniform_coverage(X, 24.0, 12.0) >= 0.99


def test_speed_reaches_v_max_on_straights_and_slows_for_u_turns():
    prob = _problem(24.0, 12.0, 80.0)
    planner = LawnmowerPlanner(15)
    X, _ = _fly(planner, prob)
    speed = np.hypot(*X[:, 2:].T)
    assert speed.max() > 0.999 * V
    # A U-turn of radius R_t = spacing/2 needs v² / R_t ≤ a_max: on the turn arcs (a few
    # cm beyond the lane ends in x) the speed stays below sqrt(a_max R_t).
    r_turn = 0.5 * planner.lane_spacing
    xs = X[:, 0]
    beyond = 0.05
    # (crossing between lanes: |vy| > 0.2 m/s; the first and last lanes run to the edge)
    on_arc = ((xs > 24.0 - r_turn + beyond) | (xs < r_turn - beyond)) & (np.abs(X[:, 3]) > 0.2)
    assert on_arc.sum() > 20
    assert np.all(speed[on_arc & (np.arange(len(X)) > 10)] <= math.sqrt(A_MAX * r_turn))


def test_lanes_run_along_the_longer_side():
    prob = _problem(8.0, 24.0, 60.0)
    planner = LawnmowerPlanner(15)
    planner.reset(prob)
    d = np.abs(np.diff(planner.path, axis=0))
    assert d[:, 1].sum() > 3.0 * d[:, 0].sum()


def test_starts_at_the_nearest_lane_corner():
    for start, corner in (((1.0, 1.0), (0.0, 0.0)), ((23.0, 11.0), (24.0, 12.0))):
        prob = _problem(24.0, 12.0, 40.0, start=(*start, 0.0, 0.0))
        planner = LawnmowerPlanner(15)
        planner.reset(prob)
        # The path goes straight from the start to its first lane corner, about r from
        # the area's corner in both coordinates (lane half-spacing plus a margin).
        first_lane = planner.path[np.argmax(np.hypot(*(planner.path - planner.path[0]).T)
                                            > 0.0) + 5]
        dist = np.hypot(*(first_lane - np.asarray(corner)))
        assert dist < 2.0 * R


def test_moving_start_brakes_then_sweeps_feasibly():
    prob = _problem(24.0, 12.0, 30.0, start=(12.0, 6.0, 3.0, -2.0))
    X, U = _fly(LawnmowerPlanner(15), prob)
    _assert_feasible(X, U, prob)
    # Braking at a_max: the first controls point against the initial velocity.
    assert np.dot(U[0], [3.0, -2.0]) < 0 and np.hypot(*U[0]) == pytest.approx(A_MAX, rel=1e-6)


def test_polygon_area_and_no_fly_circle_are_respected():
    pentagon = [[0.0, 0.0], [20.0, 0.0], [24.0, 12.0], [12.0, 22.0], [0.0, 16.0]]
    circle = (11.0, 9.0, 2.0)
    prob = _problem(24.0, 22.0, 120.0, polygon=pentagon, circles=[circle])
    X, U = _fly(LawnmowerPlanner(15), prob)
    _assert_feasible(X, U, prob)
    assert np.min(np.hypot(X[:, 0] - 11.0, X[:, 1] - 9.0)) >= 2.0
    # Most of the pentagon is swept (lost: the slanted edges' corners and the mast).
    cell = 0.1
    nx, ny = 240, 220
    xs = (np.arange(nx) + 0.5) * cell
    ys = (np.arange(ny) + 0.5) * cell
    centres = np.stack(np.meshgrid(xs, ys), axis=-1)
    mass = points_in_polygon(centres, np.asarray(pentagon)).astype(float)
    grid = CoverageGrid.from_mass(mass, (0.0, 0.0, 24.0, 22.0), cell, R)
    assert grid.add_path(X[:, :2])[-1] / grid.total_mass > 0.95


def test_without_area_sweeps_the_3_sigma_box():
    mix = GaussianMixture(np.array([0.5, 0.5]), np.array([[0.0, 0.0], [6.0, 2.0]]),
                          np.array([np.eye(2), np.diag([2.0, 0.5])]))
    prob = _problem(10.0, 10.0, 60.0, area=False, mix=mix, start=(0.0, 0.0, 0.0, 0.0))
    X, U = _fly(LawnmowerPlanner(15), prob)
    _assert_feasible(X, U, prob)
    xmin, ymin, xmax, ymax = default_bounds(mix, 0.0)
    pts = X[:, :2]
    assert np.all((pts[:, 0] >= xmin) & (pts[:, 0] <= xmax))
    assert np.all((pts[:, 1] >= ymin) & (pts[:, 1] <= ymax))
    bounds = default_bounds(mix, R)
    grid = CoverageGrid(mix, bounds, 0.05, R)
    # The 3σ box holds ≥ 0.9973² of each component; the sweep covers nearly all of it.
    assert grid.add_path(pts)[-1] / grid.total_mass > 0.98


def test_tracks_back_after_a_deviation_within_limits():
    prob = _problem(24.0, 12.0, 20.0)
    planner = LawnmowerPlanner(10)
    A, B = double_integrator(TS)
    planner.reset(prob)
    x = prob.start.copy()
    for k in range(150):
        if k == 30:
            x = np.concatenate([x[:2] + [0.05, 0.05], 0.8 * x[2:]])  # a gust
        res = planner.step(x)
        assert np.hypot(*res.control) <= A_MAX * (1 + 1e-12)
        assert np.all(np.hypot(*res.predicted[:, 2:].T) <= V * (1 + 1e-12))
        x = A @ x + B @ res.control
        assert np.hypot(*x[2:]) <= V * (1 + 1e-12)
        if k == 45:  # the cross-track error is (nearly) gone within 1.5 s
            assert abs(x[1] - planner.states[46, 1]) < 2e-3
    # At v_max the along-track lag can only be made up where the plan slows (the U-turn);
    # after one, the vehicle is back on the precomputed plan.
    assert np.hypot(*(x[:2] - planner.states[150, :2])) < 0.005


def test_default_lane_spacing_leaves_no_gap_between_sampled_footprints():
    """Discs every d along a lane cover a band of half-width sqrt(r² − (d/2)²): brute force."""
    d = V * TS
    half = 0.5 * default_lane_spacing(R, V, TS)
    centres = np.stack([d * np.arange(-5, 6), np.zeros(11)], axis=1)
    xs = np.linspace(-d, d, 401)

    def covered(y: float) -> bool:
        pts = np.stack([xs, np.full_like(xs, y)], axis=1)
        dist = np.min(np.hypot(*(pts[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)),
                      axis=1)
        return bool(np.all(dist <= R))

    assert covered(half * (1 - 1e-9))
    assert not covered(half * (1 + 1e-3))
    assert half <= R


def test_clip_convex_against_point_membership():
    rng = np.random.default_rng(3)
    pentagon = np.array([[0.0, 0.0], [20.0, 0.0], [24.0, 12.0], [12.0, 22.0], [0.0, 16.0]])
    box = box_polygon(5.0, -3.0, 30.0, 14.0)
    clipped = pentagon
    from uavmission.core.geometry import convex_halfplanes

    for normal, offset in zip(*convex_halfplanes(box), strict=True):
        clipped = clip_convex(clipped, normal, float(offset))
    pts = rng.uniform(-5.0, 30.0, size=(4000, 2))
    both = points_in_polygon(pts, pentagon) & points_in_polygon(pts, box)
    np.testing.assert_array_equal(points_in_polygon(pts, clipped), both)


def test_map_region_sweeps_only_where_the_map_is():
    mix = GaussianMixture(np.array([1.0]), np.array([[6.0, 6.0]]), np.array([np.eye(2)]))
    prob = _problem(24.0, 12.0, 60.0, mix=mix)
    planner = LawnmowerPlanner(15, LawnmowerSettings(region="map"))
    X, U = _fly(planner, prob)
    _assert_feasible(X, U, prob)
    inside = np.all(np.abs(planner.path - 6.0) <= 3.0 + 1e-9, axis=1)  # the 3σ box [3, 9]²
    first = int(np.argmax(inside))  # the end of the transit from the start
    assert first > 0 and np.all(inside[first:])
    assert planner.path_duration < 15.0  # far shorter than the whole 24 x 12 area
    grid = CoverageGrid(mix, prob.bounds, 0.05, R)
    assert grid.add_path(X[:, :2])[-1] > 0.99


@pytest.mark.parametrize("circle", [(20.0, 10.0, 2.0), (10.0, 6.0, 3.0), (19.0, 11.0, 1.5)])
def test_no_fly_zones_on_the_edge_and_at_the_end_of_the_sweep(circle):
    prob = _problem(20.0, 12.0, 90.0, circles=[circle])
    X, U = _fly(LawnmowerPlanner(15), prob)
    _assert_feasible(X, U, prob)
    assert np.min(np.hypot(X[:, 0] - circle[0], X[:, 1] - circle[1])) >= circle[2]


def test_feasible_control_respects_both_limits_and_keeps_feasible_requests():
    from uavmission.planners.limits import feasible_control

    rng = np.random.default_rng(7)
    for _ in range(2000):
        speed = V * rng.uniform(0.0, 1.0) ** 0.3  # many samples near the speed limit
        v = speed * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
        desired = rng.normal(scale=3.0 * A_MAX, size=2)
        u = feasible_control(v, desired, V, A_MAX, TS)
        assert np.hypot(*u) <= A_MAX * (1 + 1e-12)
        assert np.hypot(*(v + TS * u)) <= V * (1 + 1e-12)
        if np.hypot(*desired) <= 0.99 * A_MAX and np.hypot(*(v + TS * desired)) <= 0.99 * V:
            np.testing.assert_allclose(u, desired, rtol=0, atol=1e-12)
