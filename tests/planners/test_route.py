"""Route planning across the map: regions, the sweep model, the order search, and the
route-following MPC in closed loop."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavmission.config.planner import PlannerSettings
from uavmission.core.bound import top_mass
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners import make_planner
from uavmission.planners.base import CoverageProblem
from uavmission.planners.coverage_mpc import CoverageMPC
from uavmission.planners.route import RoutePlanner, component_regions, travel_time
from uavmission.planners.route_mpc import RouteMPC


def _bang_bang_time(d: float, v: float, a: float, dt: float = 1e-4) -> float:
    """Rest-to-rest time by simulation: full acceleration, cruise, brake just in time."""
    x, s, t = 0.0, 0.0, 0.0
    while True:
        if x + s * s / (2 * a) >= d - 1e-9:  # must brake now
            return t + s / a
        s2 = min(s + a * dt, v)
        x += 0.5 * (s + s2) * dt
        s, t = s2, t + dt


@pytest.mark.parametrize("d", [0.5, 3.0, 4.0, 25.0])
def test_travel_time_is_the_rest_to_rest_minimum(d: float) -> None:
    np.testing.assert_allclose(travel_time(np.array([d]), 4.0, 4.0)[0],
                               _bang_bang_time(d, 4.0, 4.0), atol=2e-3)


def test_component_regions_group_touching_components_only() -> None:
    covs = np.array([np.eye(2) * 0.5] * 4)
    # 0 and 1 overlap (1.5 m apart), 2 touches 1 through its wide spread, 3 is far away.
    mix = GaussianMixture([1, 1, 1, 1], [[0, 0], [1.5, 0], [5, 0], [30, 30]],
                          np.array([covs[0], covs[1], np.eye(2) * 2.0, covs[3]]))
    lab = component_regions(mix, radius=0.5)
    assert lab[0] == lab[1] == lab[2] and lab[3] != lab[0]
    mix2 = GaussianMixture([1, 1], [[0, 0], [20, 0]], covs[:2])
    lab2 = component_regions(mix2, radius=0.5)
    assert lab2[0] != lab2[1]


def _grid_map(means, weights, sig=0.8, size=40.0):
    mix = GaussianMixture(weights, means, np.array([np.eye(2) * sig**2] * len(weights)))
    mix = GaussianMixture(mix.weights / mix.weights.sum(), mix.means, mix.covs)
    grid = CoverageGrid(mix, (0.0, 0.0, size, size), 0.2, 1.0)
    return mix, grid


def test_sweep_curve_is_the_regions_top_level_set() -> None:
    mix, grid = _grid_map([[8, 8], [30, 30]], [0.4, 0.6])
    router = RoutePlanner(grid, mix, 2.0, 2.0, efficiency=0.5)
    t = np.arange(0.0, 8.0, 0.25)
    _, G, _, _, _, _ = router._curves(t, np.array([1e-3]))
    # Region of the first component: its cells (label 0 near (8, 8)).
    cells = grid.mass[router.labels == router.labels[40, 40]]
    want = top_mass(cells, grid.cell_size**2, router.rate * t)
    region = int(router.labels[40, 40])
    np.testing.assert_allclose(G[region], want, rtol=1e-9, atol=1e-12)


def _model_value_by_stepping(router, order, level_idx, pos, T, dt=0.01):
    """Area under the modelled H(t), by stepping time (independent of ``_values``)."""
    t_grid = np.arange(0.0, T + router.dt, router.dt)
    levels = router.density_max * np.geomspace(0.5, 1e-3, router.n_levels)
    active, G, _, tau, C, R = router._curves(t_grid, levels)
    C, R = np.array(C), np.array(R)
    start, prev, sched = 0.0, None, []
    for reg in order:
        k = active.index(reg)
        d = (np.linalg.norm(C[k] - pos) - 0.5 * R[k] if prev is None
             else np.linalg.norm(C[k] - C[prev]) - 0.5 * (R[k] + R[prev]))
        start += float(travel_time(np.array([max(d, 0.0)]), router.max_speed,
                                   router.max_accel)[0])
        sched.append((k, start, tau[k][level_idx]))
        start += tau[k][level_idx]
        prev = k
    ts = np.arange(0.0, T, dt) + 0.5 * dt
    H = np.zeros_like(ts)
    for k, s, tk in sched:
        H += np.interp(np.clip(np.minimum(ts - s, tk), 0.0, None), t_grid, G[k])
    return float(np.sum(H) * dt)


def test_exact_order_is_the_brute_force_best_of_the_model() -> None:
    mix, grid = _grid_map([[6, 6], [34, 8], [20, 30], [6, 34]], [0.2, 0.3, 0.35, 0.15])
    router = RoutePlanner(grid, mix, 4.0, 4.0, efficiency=0.3)
    pos, T = np.array([2.0, 2.0]), 40.0
    route = router.plan(pos, T)
    levels = router.density_max * np.geomspace(0.5, 1e-3, router.n_levels)
    li = int(np.argmin(np.abs(levels - route.level)))
    best = max(
        (_model_value_by_stepping(router, list(o), li, pos, T), list(o))
        for o in itertools.permutations(range(4)))
    assert route.order == best[1]
    np.testing.assert_allclose(route.value, best[0], rtol=2e-3)
    # No other level does better with its own best order.
    for lj in range(len(levels)):
        v = max(_model_value_by_stepping(router, list(o), lj, pos, T)
                for o in itertools.permutations(range(4)))
        assert v <= route.value * (1 + 2e-3)


def test_value_is_the_best_order_at_one_level_by_stepping() -> None:
    mix, grid = _grid_map([[6, 6], [34, 8], [20, 30], [6, 34]], [0.2, 0.3, 0.35, 0.15])
    router = RoutePlanner(grid, mix, 4.0, 4.0, efficiency=0.3, dt=1.0)
    T = 40.0
    for pos, li in ((np.array([2.0, 2.0]), 3), (np.array([30.0, 30.0]), 5)):
        want = max(_model_value_by_stepping(router, list(o), li, pos, T)
                   for o in itertools.permutations(range(4)))
        np.testing.assert_allclose(router.value(pos, T, li), want, rtol=5e-3)
    # Ending next to the mass still to sweep is worth more than ending across the map.
    assert router.value(np.array([6.0, 6.0]), 10.0, 3) > router.value(
        np.array([39.0, 39.0]), 10.0, 3)
    # Nothing left: nothing to gain.
    grid.covered[:] = True
    assert router.value(np.array([2.0, 2.0]), T, 3) == 0.0


def test_heuristic_order_is_close_to_the_exhaustive_optimum() -> None:
    rng = np.random.default_rng(3)
    lattice = np.array([(x, y) for x in (8.0, 30.0, 52.0) for y in (8.0, 30.0, 52.0)])[:8]
    means = lattice + rng.uniform(-4, 4, (8, 2))
    mix, grid = _grid_map(means, rng.uniform(0.5, 1.5, 8), size=60.0)
    pos, T = np.array([1.0, 1.0]), 60.0
    exact = RoutePlanner(grid, mix, 4.0, 4.0, efficiency=0.3, exact_regions=8)
    heur = RoutePlanner(grid, mix, 4.0, 4.0, efficiency=0.3, exact_regions=3)
    assert exact.n_regions == 8
    best = exact.plan(pos, T)
    got = heur.plan(pos, T)
    assert got.value >= 0.97 * best.value
    assert sorted(got.order) == list(range(8))
    # first=: every order returned starts there.
    assert heur.plan(pos, T, first=5).order[0] == 5
    assert exact.plan(pos, T, first=5).order[0] == 5


def _problem(T: float = 25.0) -> CoverageProblem:
    mix = GaussianMixture([0.5, 0.5], [[3.0, 3.0], [11.0, 9.0]],
                          np.array([np.eye(2) * 0.6, np.eye(2) * 0.8]))
    return CoverageProblem(mixture=mix, radius=0.5, max_speed=2.0, max_accel=2.0,
                           sample_time=0.1, duration=T, start=np.array([1.0, 1.0, 0.0, 0.0]),
                           bounds=(0.0, 0.0, 14.0, 12.0), cell_size=0.05,
                           area=box_polygon(0.0, 0.0, 14.0, 12.0),
                           no_fly_circles=((7.0, 6.0, 1.0),))


def test_registry_builds_the_route_mpc_by_default_and_keeps_the_others() -> None:
    from uavmission.planners.rollout import RolloutPlanner

    s = PlannerSettings()
    default = make_planner(s)
    # The default: the route MPC inside the rollout over the greedy.
    assert isinstance(default, RolloutPlanner) and isinstance(default.mpc, RouteMPC)
    local = make_planner(s, "mpc-local")
    assert isinstance(local, CoverageMPC) and not isinstance(local, RouteMPC)
    thesis = make_planner(PlannerSettings(formulation="thesis"))
    assert not isinstance(thesis, RouteMPC)


def test_route_mpc_visits_both_regions_within_every_limit() -> None:
    prob = _problem()
    mpc = RouteMPC(PlannerSettings())
    mpc.reset(prob)
    A, B = double_integrator(prob.sample_time)
    x = prob.start.copy()
    grid = CoverageGrid(prob.mixture, prob.bounds, prob.cell_size, prob.radius)
    visited = []
    for _ in range(prob.steps):
        res = mpc.step(x)
        u = res.control
        assert np.linalg.norm(u) <= prob.max_accel * (1 + 1e-12)
        x = A @ x + B @ u
        assert np.linalg.norm(x[2:]) <= prob.max_speed * (1 + 1e-9)
        assert np.all(x[:2] >= 0.0) and x[0] <= 14.0 and x[1] <= 12.0
        assert np.hypot(x[0] - 7.0, x[1] - 6.0) >= 1.0
        grid.add(x[:2])
        visited.append(int(res.extras["route_region"]))
    assert mpc.route_plans >= 2
    assert {0, 1} <= set(visited)
    # The first region is the one next to the start, and both are mostly seen (each holds
    # half the mass, so more than 0.7 needs well over half of each one).
    assert visited[0] == int(mpc.router.labels[int(3 / 0.05), int(3 / 0.05)])
    assert grid.covered_mass > 0.7 * grid.total_mass


def test_a_closed_region_is_left_out_of_every_route() -> None:
    mix, grid = _grid_map([[6, 6], [34, 8], [20, 30]], [0.3, 0.3, 0.4])
    router = RoutePlanner(grid, mix, 4.0, 4.0, efficiency=0.3)
    pos, T = np.array([2.0, 2.0]), 60.0
    assert sorted(router.plan(pos, T).order) == [0, 1, 2]
    router.closed = frozenset({0})
    route = router.plan(pos, T)
    assert route is not None and sorted(route.order) == [1, 2]
    assert 0 not in router.best_rates(pos, T)
    router.closed = frozenset({0, 1, 2})
    assert router.plan(pos, T) is None


def test_route_mpc_without_revisits_never_returns_to_a_closed_region() -> None:
    prob = _problem()
    s = PlannerSettings.model_validate({"route": {"revisit": False, "done_fraction": 0.2}})
    mpc = RouteMPC(s)
    mpc.reset(prob)
    A, B = double_integrator(prob.sample_time)
    x = prob.start.copy()
    visited, closed_seen = [], set()
    for _ in range(prob.steps):
        res = mpc.step(x)
        x = A @ x + B @ res.control
        assert np.linalg.norm(x[2:]) <= prob.max_speed * (1 + 1e-9)
        cur = int(res.extras["route_region"])
        # Closed regions are never current (they reopen only when all are closed).
        assert cur not in mpc.router.closed
        closed_seen |= set(mpc.router.closed)
        visited.append(cur)
    assert closed_seen  # a region was finished and closed
    assert {0, 1} <= set(visited)


def test_route_mpc_follows_a_spiral_within_every_limit() -> None:
    mix = GaussianMixture([1.0], [[6.0, 6.0]], np.array([np.eye(2) * 1.0]))
    prob = CoverageProblem(mixture=mix, radius=0.5, max_speed=2.0, max_accel=2.0,
                           sample_time=0.1, duration=12.0,
                           start=np.array([1.0, 1.0, 0.0, 0.0]), bounds=(0.0, 0.0, 12.0, 12.0),
                           cell_size=0.05, area=box_polygon(0.0, 0.0, 12.0, 12.0))
    mpc = RouteMPC(PlannerSettings.model_validate({"route": {"sweep": "spiral"}}))
    mpc.reset(prob)
    A, B = double_integrator(prob.sample_time)
    x = prob.start.copy()
    grid = CoverageGrid(prob.mixture, prob.bounds, prob.cell_size, prob.radius)
    swept = 0
    for _ in range(prob.steps):
        res = mpc.step(x)
        assert np.linalg.norm(res.control) <= prob.max_accel * (1 + 1e-12)
        x = A @ x + B @ res.control
        assert np.linalg.norm(x[2:]) <= prob.max_speed * (1 + 1e-9)
        assert np.all(x[:2] >= 0.0) and np.all(x[:2] <= 12.0)
        grid.add(x[:2])
        swept += int(res.extras.get("sweep", 0.0))
    assert mpc.sweeps >= 1 and swept > 20  # the spiral was followed for 2 s or more
    assert grid.covered_mass > 0.7 * grid.total_mass
