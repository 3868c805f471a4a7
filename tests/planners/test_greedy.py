"""Greedy baseline: goal choice against brute force, feasibility and safety on every row."""

from __future__ import annotations

import numpy as np
import pytest

from uavmission.core.coverage import CoverageGrid, cell_masses
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon, points_in_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners.base import CoverageProblem
from uavmission.planners.greedy import GreedyPlanner, rest_to_rest_time

V, A_MAX, TS, R = 4.0, 4.0, 0.1, 1.0


def _problem(mix: GaussianMixture, duration: float, *, start=(1.0, 1.0), size=20.0,
             circles=(), area=True) -> CoverageProblem:
    return CoverageProblem(
        mixture=mix, radius=R, max_speed=V, max_accel=A_MAX, sample_time=TS,
        duration=duration, start=np.array([*start, 0.0, 0.0]), bounds=(0.0, 0.0, size, size),
        cell_size=0.1, area=box_polygon(0.0, 0.0, size, size) if area else None,
        no_fly_circles=tuple(circles),
    )


def _three() -> GaussianMixture:
    return GaussianMixture(
        np.array([0.4, 0.4, 0.2]),
        np.array([[15.0, 5.0], [10.0, 15.0], [5.0, 5.0]]),
        np.array([2 * np.eye(2), [[5.0, 3.0], [3.0, 5.0]], 0.1 * np.eye(2)]),
    )


def _fly(planner: GreedyPlanner, prob: CoverageProblem):
    A, B = double_integrator(prob.sample_time)
    planner.reset(prob)
    x = prob.start.astype(float)
    X, U = [x], []
    for _ in range(prob.steps):
        res = planner.step(x)
        assert res.predicted.shape == (planner.horizon + 1, 4)
        # The prediction is a rollout of the ZOH model (2.29) from the given state.
        P = res.predicted
        assert np.all(np.hypot(*P[:, 2:].T) <= V * (1 + 1e-12))
        U.append(res.control)
        x = A @ x + B @ res.control
        X.append(x)
    return np.asarray(X), np.asarray(U)


def test_rest_to_rest_time_matches_a_simulated_bang_bang_profile():
    for d in (0.5, 3.0, 4.0, 10.0):
        # Accelerate at a_max, cruise at v_max if reached, brake at a_max: integrate finely.
        dt = 1e-4
        x = v = t = 0.0
        while True:
            brake = v * v / (2 * A_MAX) >= d - x
            a = -A_MAX if brake else (A_MAX if v < V else 0.0)
            v = min(max(v + a * dt, 0.0), V)
            x += v * dt
            t += dt
            if brake and v <= 0.0:
                break
        assert float(rest_to_rest_time(np.array(d), V, A_MAX)) == pytest.approx(t, abs=5e-3)


def test_first_goal_maximises_gain_rate_by_brute_force():
    mix = _three()
    prob = _problem(mix, 3.0)
    planner = GreedyPlanner(10)
    planner.reset(prob)
    planner.step(prob.start)
    cell = planner._cell
    n = int(np.ceil(20.0 / cell))
    edges = cell * np.arange(n + 1)
    mass = cell_masses(mix, edges, edges)
    centres = 0.5 * (edges[:-1] + edges[1:])
    cx, cy = np.meshgrid(centres, centres)
    start = prob.start[:2]
    # The start's own footprint is covered before the first pick.
    mass = np.where(np.hypot(cx - start[0], cy - start[1]) < R, 0.0, mass)
    best, best_xy = -1.0, None
    for j in range(0, n, 2):  # every other cell: the optimum is smooth at this scale
        for i in range(0, n, 2):
            c = np.array([centres[i], centres[j]])
            if not (0.02 <= c[0] <= 19.98 and 0.02 <= c[1] <= 19.98):  # goals keep 2 cm
                continue
            gain = mass[np.hypot(cx - c[0], cy - c[1]) < R].sum()
            t = float(rest_to_rest_time(np.hypot(*(c - start)), V, A_MAX)) + R / V
            if gain / t > best:
                best, best_xy = gain / t, c
    goal = planner.goal if planner.goal is not None else None
    assert goal is not None
    g_gain = mass[np.hypot(cx - goal[0], cy - goal[1]) < R].sum()
    g_rate = g_gain / (float(rest_to_rest_time(np.hypot(*(goal - start)), V, A_MAX)) + R / V)
    assert g_rate >= best * (1 - 1e-9)
    assert np.hypot(*(goal - best_xy)) < 1.0  # the same place, to within the coarse search


def test_feasible_and_safe_on_every_row_with_a_no_fly_zone():
    mix = _three()
    circle = (10.0, 9.0, 2.0)
    prob = _problem(mix, 30.0, circles=[circle])
    X, U = _fly(GreedyPlanner(15), prob)
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(U))
    assert np.max(np.hypot(*U.T)) <= A_MAX * (1 + 1e-12)
    assert np.max(np.hypot(*X[:, 2:].T)) <= V * (1 + 1e-12)
    assert np.all(points_in_polygon(X[:, :2], prob.area))
    assert np.min(np.hypot(X[:, 0] - 10.0, X[:, 1] - 9.0)) >= 2.0
    grid = CoverageGrid(mix, prob.bounds, 0.1, R)
    assert grid.add_path(X[:, :2])[-1] > 0.8  # it does cover: most of the map in 30 s


def test_reaches_and_covers_a_small_far_component():
    mix = GaussianMixture(np.array([1.0]), np.array([[16.0, 14.0]]), np.array([0.05 * np.eye(2)]))
    prob = _problem(mix, 8.0)
    X, _ = _fly(GreedyPlanner(15), prob)
    grid = CoverageGrid(mix, prob.bounds, 0.05, R)
    H = grid.add_path(X[:, :2])
    assert H[-1] > 0.999
    # Roughly the minimum time: 19 m at up to 4 m/s from rest.
    t_hit = TS * int(np.argmax(H > 0.99))
    assert t_hit < float(rest_to_rest_time(np.array(np.hypot(15.0, 13.0) - R), V, A_MAX)) + 1.0


def test_brakes_at_the_area_edge_instead_of_leaving():
    # All the mass sits just outside the area's corner: the greedy pulls toward it and the
    # braking check must stop it on the fence.
    mix = GaussianMixture(np.array([1.0]), np.array([[10.5, 10.5]]), np.array([0.3 * np.eye(2)]))
    prob = CoverageProblem(
        mixture=mix, radius=R, max_speed=V, max_accel=A_MAX, sample_time=TS, duration=6.0,
        start=np.array([1.0, 1.0, 0.0, 0.0]), bounds=(0.0, 0.0, 12.0, 12.0), cell_size=0.1,
        area=box_polygon(0.0, 0.0, 10.0, 10.0),
    )
    X, U = _fly(GreedyPlanner(15), prob)
    assert np.all(points_in_polygon(X[:, :2], prob.area))
    assert np.max(np.hypot(*U.T)) <= A_MAX * (1 + 1e-12)
    assert X[-1, 0] > 8.5 and X[-1, 1] > 8.5  # it went as close as allowed


def test_without_an_area_it_stays_over_the_map():
    prob = _problem(_three(), 10.0, area=False)
    X, U = _fly(GreedyPlanner(15), prob)
    assert np.max(np.hypot(*U.T)) <= A_MAX * (1 + 1e-12)
    assert np.max(np.hypot(*X[:, 2:].T)) <= V * (1 + 1e-12)
    # Goals are cell centres of the metric grid, so the flight stays near its bounds.
    assert np.all((X[:, :2] > -2.0) & (X[:, :2] < 22.0))
