"""Offline whole-mission optimisation: improves or keeps its warm start, within limits."""

from __future__ import annotations

import numpy as np

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.core.trajectory import Trajectory
from uavmission.planners.base import CoverageProblem
from uavmission.planners.offline import culled_pairs, optimise_offline


def _problem(duration: float) -> CoverageProblem:
    mix = GaussianMixture(np.array([1.0]), np.array([[3.0, 3.0]]), np.array([np.eye(2)]))
    return CoverageProblem(
        mixture=mix, radius=0.5, max_speed=2.0, max_accel=2.0, sample_time=0.1,
        duration=duration, start=np.array([1.0, 1.0, 0.0, 0.0]), bounds=(0.0, 0.0, 6.0, 6.0),
        cell_size=0.05, area=box_polygon(0.0, 0.0, 6.0, 6.0), no_fly_circles=((4.5, 1.5, 0.5),),
    )


def _line_warm(problem: CoverageProblem) -> Trajectory:
    """A feasible but poor warm start: accelerate gently along +x, then coast."""
    A, B = double_integrator(problem.sample_time)
    K = problem.steps
    x = problem.start.copy()
    states, controls = [x], []
    for k in range(K):
        u = np.array([0.5, 0.0]) if k < 10 else np.zeros(2)
        controls.append(u)
        x = A @ x + B @ u
        states.append(x)
    controls.append(np.zeros(2))
    return Trajectory(problem.sample_time * np.arange(K + 1), np.array(states),
                      np.array(controls))


def _metric(prob: CoverageProblem, positions: np.ndarray) -> np.ndarray:
    """H_k (2.20) as a fraction of the map mass on the grid (as the plan runner reports)."""
    grid = CoverageGrid(prob.mixture, prob.bounds, prob.cell_size, prob.radius)
    return grid.add_path(positions) / grid.total_mass


def _check_limits(problem: CoverageProblem, traj: Trajectory) -> None:
    A, B = double_integrator(problem.sample_time)
    X, U = traj.states, traj.controls
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(U))
    assert np.all(np.linalg.norm(U, axis=1) <= problem.max_accel)
    assert np.all(np.linalg.norm(X[:, 2:], axis=1) <= problem.max_speed)
    assert np.all((X[:, :2] >= 0.0) & (X[:, :2] <= 6.0))
    assert np.all(np.hypot(X[:, 0] - 4.5, X[:, 1] - 1.5) >= 0.5)
    np.testing.assert_allclose(X[1:], X[:-1] @ A.T + U[:-1] @ B.T, atol=1e-12)
    np.testing.assert_allclose(X[0], problem.start)


def test_offline_improves_a_poor_warm_start_within_limits() -> None:
    prob = _problem(2.0)
    warm = _line_warm(prob)
    calls: list[float] = []
    res = optimise_offline(prob, warm, PlannerSettings(), progress=calls.append)
    H_warm = _metric(prob, warm.positions)[-1]
    assert abs(res.coverage_warm - H_warm) < 1e-12
    assert res.kept == "optimised" and res.improved
    H_opt = _metric(prob, res.trajectory.positions)
    assert abs(H_opt[-1] - res.coverage_optimised) < 1e-12
    assert H_opt[-1] > H_warm + 0.01
    np.testing.assert_allclose(res.trajectory.coverage, H_opt, atol=1e-12)
    _check_limits(prob, res.trajectory)
    assert calls[0] == 0.0 and calls[-1] == 1.0 and calls == sorted(calls)


def test_offline_keeps_the_warm_start_when_it_cannot_improve() -> None:
    prob = _problem(1.0)
    warm = _line_warm(prob)
    settings = PlannerSettings.model_validate({"offline": {"max_iter": 1}})
    res = optimise_offline(prob, warm, settings)
    if res.kept == "warm":
        assert not res.improved
        np.testing.assert_array_equal(res.trajectory.states, warm.states)
    else:  # one iteration happened to help: it must then really be better
        assert res.coverage_optimised > res.coverage_warm
    _check_limits(prob, res.trajectory)


def test_culled_pairs_match_brute_force() -> None:
    rng = np.random.default_rng(7)
    pts = np.cumsum(rng.normal(0.0, 0.3, (120, 2)), axis=0)
    band, near = 5, 1.2
    i, k = culled_pairs(pts, band, near)
    got = set(zip(i.tolist(), k.tolist(), strict=True))
    want = {(a, b) for a in range(120) for b in range(a + 1, 120)
            if b - a <= band or np.linalg.norm(pts[a] - pts[b]) < near}
    assert got == want
    assert all(a < b for a, b in got)
