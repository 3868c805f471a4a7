"""Rollout over the greedy (planners/rollout.py): the greedy's look-ahead is the greedy,
its scores are the covered mass counted by brute force, and the planner built on it flies
within the limits and covers more than the greedy it rolls out."""

from __future__ import annotations

import numpy as np
import pytest

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import cell_masses, coverage_metric
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon, points_in_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners import make_planner
from uavmission.planners.base import CoverageProblem
from uavmission.planners.greedy import GreedyPlanner
from uavmission.planners.rollout import RolloutPlanner

V, A_MAX, TS, R = 4.0, 4.0, 0.1, 1.0

def _four() -> GaussianMixture:
    """coverage-example-4's map: a narrow peak and three wider components."""
    return GaussianMixture(
        np.array([0.25, 0.15, 0.25, 0.35]),
        np.array([[5.0, 5.0], [5.0, 15.0], [15.0, 15.0], [15.0, 5.0]]),
        np.array([0.1 * np.eye(2), 2 * np.eye(2), 2 * np.eye(2), 2 * np.eye(2)]),
    )

def _problem(duration: float, start=(1.0, 1.0)) -> CoverageProblem:
    return CoverageProblem(
        mixture=_four(), radius=R, max_speed=V, max_accel=A_MAX, sample_time=TS,
        duration=duration, start=np.array([*start, 0.0, 0.0]), bounds=(0.0, 0.0, 20.0, 20.0),
        cell_size=0.1, area=box_polygon(0.0, 0.0, 20.0, 20.0))

def _fly(planner, prob: CoverageProblem) -> tuple[np.ndarray, np.ndarray]:
    A, B = double_integrator(prob.sample_time)
    planner.reset(prob)
    x = prob.start.astype(float)
    X, U = [x], []
    for _ in range(prob.steps):
        u = planner.step(x).control
        U.append(u)
        x = A @ x + B @ u
        X.append(x)
    return np.asarray(X), np.asarray(U)

def _brute_covered(planner: GreedyPlanner, positions: np.ndarray) -> np.ndarray:
    """Mass of the greedy's cells whose centre lies within r of any of positions[0..j],
    for every j: the rollout's ``covered``, counted independently."""
    xmin, ymin, xmax, ymax = planner._p.bounds
    cell = planner._cell
    ny, nx = planner.remaining.shape
    masses = cell_masses(planner._p.mixture, xmin + cell * np.arange(nx + 1),
                         ymin + cell * np.arange(ny + 1)).ravel()
    cx = xmin + cell * (np.arange(nx) + 0.5)
    cy = ymin + cell * (np.arange(ny) + 0.5)
    pts = np.stack(np.meshgrid(cx, cy), axis=-1).reshape(-1, 2)
    seen = np.zeros(len(pts), dtype=bool)
    out = []
    for p in positions:
        seen |= np.hypot(*(pts - p).T) < R
        out.append(float(masses[seen].sum()))
    return np.asarray(out)

def test_greedy_rollout_is_the_greedy_and_counts_covered_mass_exactly():
    prob = _problem(8.0)
    flown, _ = _fly(GreedyPlanner(), prob)
    g = GreedyPlanner()
    g.reset(prob)
    before = g.remaining.copy()
    states, controls, covered = g.rollout(prob.start, prob.steps)
    # The look-ahead flies what the closed loop flies, sample for sample ...
    np.testing.assert_allclose(states, flown, rtol=0, atol=1e-12)
    # ... on the ZOH model with its own controls ...
    A, B = double_integrator(TS)
    np.testing.assert_allclose(states[1:], states[:-1] @ A.T + controls @ B.T, atol=1e-12)
    # ... counts the covered mass as brute force does ...
    np.testing.assert_allclose(covered, _brute_covered(g, states[:-1, :2]), rtol=1e-9,
                               atol=1e-12)
    # ... and leaves the planner as it found it.
    np.testing.assert_array_equal(g.remaining, before)
    assert g.goal is None

def test_greedy_rollout_flies_a_prefix_made_feasible_then_hands_over():
    prob = _problem(4.0)
    g = GreedyPlanner()
    g.reset(prob)
    # A prefix that asks for twice a_max along +x: clipped to the limits.
    prefix = np.tile([2 * A_MAX, 0.0], (10, 1))
    states, controls, covered = g.rollout(prob.start, 30, prefix=prefix)
    assert np.all(np.hypot(*controls.T) <= A_MAX * (1 + 1e-12))
    assert np.all(np.hypot(*states[:, 2:].T) <= V * (1 + 1e-12))
    np.testing.assert_allclose(controls[:10, 1], 0.0, atol=1e-12)
    assert np.all(controls[:10, 0] > 0.99 * A_MAX)
    # After the prefix the greedy's own policy flies: the same as a greedy started there.
    g2 = GreedyPlanner()
    g2.reset(prob)
    for p in states[:10]:
        g2.observe(p)
    tail, _, _ = g2.rollout(states[10], 20)
    np.testing.assert_allclose(states[10:], tail, atol=1e-12)

def test_ranked_goals_are_distinct_reachable_and_start_with_the_greedys_pick():
    prob = _problem(8.0)
    g = GreedyPlanner()
    g.reset(prob)
    goals = g.ranked_goals(prob.start[:2], 4, spacing=2.0)
    assert len(goals) == 4
    centres = np.array([g._centres[c] for c in goals])
    d = np.hypot(*(centres[:, None] - centres[None]).transpose(2, 0, 1))
    assert np.all(d[~np.eye(4, dtype=bool)] >= 2.0 * R)
    g._pick(prob.start[:2])
    np.testing.assert_allclose(g.goal, centres[0])

@pytest.mark.parametrize("start", [(1.0, 1.0), (18.5, 18.5)])
def test_rollout_planner_covers_more_than_the_greedy_within_the_limits(start):
    prob = _problem(12.0, start)
    settings = PlannerSettings(duration=12.0)
    planner = make_planner(settings)
    assert isinstance(planner, RolloutPlanner)
    X, U = _fly(planner, prob)
    Xg, _ = _fly(GreedyPlanner(), prob)
    H = coverage_metric(prob.mixture, X[:, :2], R, prob.cell_size, prob.bounds)
    Hg = coverage_metric(prob.mixture, Xg[:, :2], R, prob.cell_size, prob.bounds)
    # The greedy's plan is always a candidate: the rollout does not cover less, and here
    # (four separated components) it covers more on average over the mission.
    assert H.mean() > Hg.mean() + 0.005
    assert np.all(np.hypot(*U.T) <= A_MAX * (1 + 1e-9))
    assert np.all(np.hypot(*X[:, 2:].T) <= V * (1 + 1e-9))
    assert np.all(points_in_polygon(X[:, :2], prob.area))
    # Every candidate kind was tried and the MPC was solved on its turns only.
    assert planner.mpc.solves == int(np.ceil(prob.steps / (settings.rollout.alternatives + 2)))

def test_rollout_planner_is_deterministic_and_holds_off_its_plan():
    prob = _problem(5.0)
    a, _ = _fly(make_planner(PlannerSettings(duration=5.0)), prob)
    b, _ = _fly(make_planner(PlannerSettings(duration=5.0)), prob)
    np.testing.assert_array_equal(a, b)
    # Off its plan (a state error every sample, as under navigation error): the plan's
    # rest is re-scored from where the vehicle is, and the controls stay feasible.
    planner = make_planner(PlannerSettings(duration=5.0))
    planner.reset(prob)
    A, B = double_integrator(TS)
    rng = np.random.default_rng(3)
    x = prob.start.astype(float)
    for _ in range(prob.steps):
        est = x + np.r_[rng.normal(0, 0.2, 2), rng.normal(0, 0.05, 2)]
        est[2:] *= min(1.0, V / max(np.hypot(*est[2:]), 1e-12))
        res = planner.step(est)
        assert np.hypot(*res.control) <= A_MAX * (1 + 1e-9)
        assert np.hypot(*(est[2:] + TS * res.control)) <= V * (1 + 1e-9)
        np.testing.assert_allclose(res.predicted[0], est, atol=1e-6)
        x = A @ x + B @ res.control

def test_rollout_tail_values_the_map_the_plan_leaves_from_where_it_ends():
    from uavmission.planners.rollout import _GreedyGrid
    from uavmission.planners.route import RoutePlanner

    prob = _problem(30.0)
    settings = PlannerSettings(duration=30.0)
    settings = settings.model_copy(update={"rollout": settings.rollout.model_copy(
        update={"tail_weight": 0.7})})
    planner = make_planner(settings)
    planner.reset(prob)
    n = planner._n
    states, _, covered, tail = planner._fly(prob.start.astype(float), n)
    # Independently: a fresh greedy that has covered the plan's footprints, and a route
    # model on its grid valued from the plan's last position over the time left.
    g = GreedyPlanner()
    g.reset(prob)
    router = RoutePlanner(_GreedyGrid(g), prob.mixture, V, A_MAX,
                          efficiency=settings.route.sweep_efficiency, dt=1.0)
    for p in states[:-1]:
        g.observe(p)
    left = (prob.steps - n) * TS
    want = 0.7 / TS * router.value(states[-1, :2], left, planner._tail_level())
    assert want > 0.0
    np.testing.assert_allclose(tail, want, rtol=1e-12)
    np.testing.assert_allclose(covered[-1], _four_total(prob) - g.remaining.sum(),
                               rtol=1e-9)
    # The candidate leaves the planner's grid as it was.
    assert planner.greedy.remaining.sum() == pytest.approx(_four_total(prob), rel=1e-12)
    # Flown with the tail: within the limits, and the same twice.
    X, U = _fly(planner, prob)
    X2, _ = _fly(make_planner(settings), prob)
    np.testing.assert_array_equal(X, X2)
    assert np.all(np.hypot(*U.T) <= A_MAX * (1 + 1e-9))
    assert np.all(np.hypot(*X[:, 2:].T) <= V * (1 + 1e-9))
    assert np.all(points_in_polygon(X[:, :2], prob.area))


def test_rollout_period_builds_candidates_on_its_samples_and_flies_the_plan_between():
    prob = _problem(12.0)
    settings = PlannerSettings(duration=12.0)
    settings = settings.model_copy(update={"rollout": settings.rollout.model_copy(
        update={"period": 3})})
    planner = make_planner(settings)
    A, B = double_integrator(TS)
    planner.reset(prob)
    x = prob.start.astype(float)
    X, U = [x], []
    for k in range(prob.steps):
        before = planner._plan
        u = planner.step(x).control
        if k % 3:
            # Between candidates: the stored plan, unchanged, flies its next control.
            assert planner._plan is before
            k0, states, controls = before[:3]
            np.testing.assert_array_equal(u, controls[k - k0])
            np.testing.assert_array_equal(x, states[k - k0])
        U.append(u)
        x = A @ x + B @ u
        X.append(x)
    X, U = np.asarray(X), np.asarray(U)
    # Every candidate kind took its turn on the candidate samples only.
    cand = int(np.ceil(prob.steps / 3))
    assert planner.mpc.solves == int(np.ceil(cand / (settings.rollout.alternatives + 2)))
    assert np.all(np.hypot(*U.T) <= A_MAX * (1 + 1e-9))
    assert np.all(np.hypot(*X[:, 2:].T) <= V * (1 + 1e-9))
    assert np.all(points_in_polygon(X[:, :2], prob.area))
    Xg, _ = _fly(GreedyPlanner(), prob)
    H = coverage_metric(prob.mixture, X[:, :2], R, prob.cell_size, prob.bounds)
    Hg = coverage_metric(prob.mixture, Xg[:, :2], R, prob.cell_size, prob.bounds)
    assert H.mean() > Hg.mean()


def test_rollout_tail_is_not_used_on_a_map_of_one_region():
    one = GaussianMixture(np.array([0.5, 0.5]), np.array([[8.0, 8.0], [10.0, 9.0]]),
                          np.array([2 * np.eye(2), 2 * np.eye(2)]))
    prob = _problem(30.0)
    prob = CoverageProblem(mixture=one, radius=R, max_speed=V, max_accel=A_MAX,
                           sample_time=TS, duration=30.0, start=prob.start,
                           bounds=prob.bounds, cell_size=0.1, area=prob.area)
    planner = make_planner(PlannerSettings(duration=30.0))
    planner.reset(prob)
    assert planner._router is None
    assert planner._fly(prob.start.astype(float), planner._n)[3] == 0.0
    # Four separated components: four regions, the tail valued.
    planner.reset(_problem(30.0))
    assert planner._router is not None and planner._router.n_regions == 4


def _four_total(prob: CoverageProblem) -> float:
    g = GreedyPlanner()
    g.reset(prob)
    return float(g.remaining.sum())


def test_rollout_off_gives_the_route_mpc():
    from uavmission.planners.route_mpc import RouteMPC

    s = PlannerSettings()
    off = s.model_copy(update={"rollout": s.rollout.model_copy(update={"enabled": False})})
    assert type(make_planner(off)) is RouteMPC
    assert isinstance(make_planner(s), RolloutPlanner)
    # The comparison kinds are untouched.
    assert not isinstance(make_planner(s, "mpc-local"), RolloutPlanner)
    assert isinstance(make_planner(s, "greedy"), GreedyPlanner)
