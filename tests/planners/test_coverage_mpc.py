"""Coverage MPC (2.28): against an independent solve, limits, bounded = reference, fallback."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import coverage_metric
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import box_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners._mpc_nlp import objective_numpy, rollout
from uavmission.planners.base import CoverageProblem
from uavmission.planners.coverage_mpc import CoverageMPC
from uavmission.planners.limits import project_control


def _problem(duration: float = 2.0, start=(1.0, 1.0), area: bool = True,
             circles=(), components: int = 1) -> CoverageProblem:
    if components == 1:
        mix = GaussianMixture(np.array([1.0]), np.array([[5.0, 5.0]]), np.array([2 * np.eye(2)]))
    else:
        mix = GaussianMixture(np.array([0.5, 0.5]), np.array([[4.0, 4.0], [8.0, 7.0]]),
                              np.array([np.eye(2), 1.5 * np.eye(2)]))
    return CoverageProblem(
        mixture=mix, radius=1.0, max_speed=4.0, max_accel=4.0, sample_time=0.1,
        duration=duration, start=np.array([*start, 0.0, 0.0]), bounds=(0.0, 0.0, 12.0, 12.0),
        cell_size=0.1, area=box_polygon(0.0, 0.0, 12.0, 12.0) if area else None,
        no_fly_circles=tuple(circles),
    )


def _settings(**kw) -> PlannerSettings:
    base = {"horizon": 8, "past": {"slots": 40}, "terminal": {"bumps": 16}}
    base.update(kw)
    return PlannerSettings.model_validate(base)


def _closed_loop(mpc: CoverageMPC, prob: CoverageProblem, steps: int):
    A, B = double_integrator(prob.sample_time)
    mpc.reset(prob)
    x = prob.start.copy()
    xs, us, results = [x], [], []
    for _ in range(steps):
        res = mpc.step(x)
        results.append(res)
        us.append(res.control)
        x = A @ x + B @ res.control
        xs.append(x)
    return np.array(xs), np.array(us), results


@pytest.mark.parametrize("formulation", ["extended", "thesis"])
def test_first_step_is_at_least_as_good_as_slsqp(formulation: str) -> None:
    prob = _problem()
    mpc = CoverageMPC(_settings(formulation=formulation))
    mpc.reset(prob)
    x0 = prob.start
    res = mpc.step(x0)
    params = mpc.last_params
    guess = mpc._initial_guess(x0)  # the start IPOPT had (deterministic)
    assert res.success, res.status
    n = mpc.N
    U_ipopt = mpc._last.w[: 2 * n].reshape(n, 2)
    # The numpy twin agrees with the CasADi objective at the solution.
    assert mpc.objective(U_ipopt, x0, params) == pytest.approx(res.objective, rel=1e-9,
                                                                 abs=1e-12)
    A, B = mpc.A, mpc.B
    Ah = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    bh = np.array([12.0, 12.0, 0.0, 0.0])

    def neg(u: np.ndarray) -> float:
        return -objective_numpy(mpc.spec, mpc.layout, rollout(A, B, x0, u.reshape(n, 2)),
                                params)

    def cons(u: np.ndarray) -> np.ndarray:
        U = u.reshape(n, 2)
        X = rollout(A, B, x0, U)
        return np.concatenate([
            16.0 - np.sum(U * U, axis=1),
            16.0 - np.sum(X[:, 2:] ** 2, axis=1),
            (bh[None, :] - X[:, :2] @ Ah.T).ravel(),
        ])

    U0 = guess[: 2 * n]
    sl = minimize(neg, U0, method="SLSQP", constraints=[{"type": "ineq", "fun": cons}],
                  options={"maxiter": 500, "ftol": 1e-12})
    assert np.all(cons(sl.x) >= -1e-6)
    assert np.all(cons(U_ipopt.ravel()) >= -1e-6)
    # IPOPT's objective is no worse than SLSQP's from the same start.
    assert res.objective >= -sl.fun - 1e-6 * max(1.0, abs(sl.fun))


def test_limits_area_and_no_fly_hold_on_every_step() -> None:
    circle = (6.0, 3.0, 1.0)
    prob = _problem(duration=4.0, start=(1.0, 1.0), circles=[circle], components=2)
    mpc = CoverageMPC(_settings())
    xs, us, results = _closed_loop(mpc, prob, prob.steps)
    assert np.all(np.linalg.norm(us, axis=1) <= prob.max_accel)
    assert np.all(np.linalg.norm(xs[:, 2:], axis=1) <= prob.max_speed)
    assert np.all((xs[:, :2] >= 0.0) & (xs[:, :2] <= 12.0))
    assert np.all(np.hypot(xs[:, 0] - circle[0], xs[:, 1] - circle[1]) > circle[2])
    assert np.all(np.isfinite(xs)) and np.all(np.isfinite(us))
    assert all(r.success for r in results), [r.status for r in results if not r.success]
    for r, x in zip(results, xs[:-1], strict=True):
        assert r.predicted.shape == (mpc.N + 1, 4)
        np.testing.assert_allclose(r.predicted[0], x)


def test_bounded_mode_equals_reference_mode_on_a_short_mission() -> None:
    prob = _problem(duration=2.0)
    runs = {}
    for mode in ("bounded", "reference"):
        mpc = CoverageMPC(_settings(past={"mode": mode, "slots": 40, "merge_distance": 0.0}))
        xs, _, results = _closed_loop(mpc, prob, prob.steps)
        assert all(r.success for r in results)
        runs[mode] = xs
    # The bounded mode culls pairs farther than 3r from a stage's reachable disc; each
    # contributes < λ e^{-5γ} ≈ 4e-5, so the two closed loops agree to well under a mm.
    np.testing.assert_allclose(runs["bounded"], runs["reference"], atol=1e-3)
    h = [coverage_metric(prob.mixture, runs[m][:, :2], 1.0, 0.1, prob.bounds)[-1]
         for m in ("bounded", "reference")]
    assert h[0] == pytest.approx(h[1], abs=1e-3)


def test_forced_solver_failure_falls_back_to_braking_and_is_counted() -> None:
    prob = _problem(duration=1.0, start=(2.0, 2.0))
    prob = CoverageProblem(**{**prob.__dict__, "start": np.array([2.0, 2.0, 3.0, -1.0])})
    mpc = CoverageMPC(_settings(solver={"max_iter": 1, "first_max_iter": 1,
                                        "retry_cold": False}))
    xs, us, results = _closed_loop(mpc, prob, 5)
    assert mpc.failures == 5
    for r, x in zip(results, xs[:-1], strict=True):
        assert not r.success
        assert "fallback: braking" in r.status
        # Braking opposes the velocity, within a_max and never speeds up.
        assert np.linalg.norm(r.control) <= prob.max_accel
        assert r.control @ x[2:] <= 0.0
    assert np.all(np.diff(np.linalg.norm(xs[:, 2:], axis=1)) <= 1e-12)


def test_injected_failure_uses_the_shifted_previous_plan() -> None:
    prob = _problem(duration=1.0)
    mpc = CoverageMPC(_settings(solver={"retry_cold": False}))
    A, B = double_integrator(prob.sample_time)
    mpc.reset(prob)
    x = prob.start.copy()
    first = mpc.step(x)
    assert first.success
    x = A @ x + B @ first.control

    def broken(*args, **kwargs):
        return "injected failure", False, 0, None

    mpc._call = broken  # type: ignore[method-assign]
    second = mpc.step(x)
    assert not second.success and "shifted plan" in second.status
    # The shifted plan's first control is the previous plan's second one (1.4).
    U_prev = mpc._last.w[: 2 * mpc.N].reshape(mpc.N, 2)
    np.testing.assert_allclose(second.control, U_prev[1], atol=1e-9)
    assert mpc.failures == 1


def test_project_control_satisfies_both_limits() -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        v = rng.uniform(-4, 4, 2)
        v *= min(1.0, 3.999 / np.linalg.norm(v))
        u = rng.uniform(-10, 10, 2)
        w = project_control(u, v, 4.0, 4.0, 0.1)
        assert np.linalg.norm(w) <= 4.0
        assert np.linalg.norm(v + 0.1 * w) <= 4.0
        # A scaling of u toward 0 (same direction, not longer).
        assert w @ u >= -1e-12 and np.linalg.norm(w) <= np.linalg.norm(u) + 1e-12


def test_rti_backend_respects_limits_and_tracks_ipopt() -> None:
    prob = _problem(duration=2.0, components=2)
    runs = {}
    for backend in ("ipopt", "rti"):
        # Pure RTI (no periodic IPOPT re-convergence): every step but the first is an SQP step.
        mpc = CoverageMPC(_settings(solver={"backend": backend, "rti_converge_every": 0}))
        xs, us, results = _closed_loop(mpc, prob, prob.steps)
        if backend == "rti":
            assert sum(r.status.startswith("rti: step") for r in results) >= prob.steps // 2
        assert np.all(np.linalg.norm(us, axis=1) <= prob.max_accel)
        assert np.all(np.linalg.norm(xs[:, 2:], axis=1) <= prob.max_speed)
        assert np.all((xs[:, :2] >= 0.0) & (xs[:, :2] <= 12.0))
        assert all(r.success for r in results), [r.status for r in results if not r.success]
        runs[backend] = coverage_metric(prob.mixture, xs[:, :2], 1.0, 0.1, prob.bounds)[-1]
    # One warm-started SQP step per sample stays close to the converged solution.
    assert runs["rti"] == pytest.approx(runs["ipopt"], rel=0.05)


def test_observe_between_solves_shifts_the_warm_start_by_the_elapsed_samples() -> None:
    prob = _problem(duration=2.0)
    mpc = CoverageMPC(_settings())
    A, B = double_integrator(prob.sample_time)
    mpc.reset(prob)
    x = prob.start.copy()
    first = mpc.step(x)
    U_first = mpc._last.w[: 2 * mpc.N].reshape(mpc.N, 2)
    # Fly the first plan's controls for 4 samples, telling the planner only by observe().
    for j in range(4):
        x = A @ x + B @ U_first[j]
        mpc.observe(x)
    U_guess, _ = mpc.layout.split_w(mpc._guess(x))
    np.testing.assert_allclose(U_guess[: mpc.N - 4], U_first[4:], atol=1e-12)  # (1.4)
    np.testing.assert_allclose(U_guess[mpc.N - 4 :], np.repeat(U_first[-1:], 4, axis=0))
    x = A @ x + B @ U_first[4]
    res = mpc.step(x)
    assert res.success and first.success
    np.testing.assert_allclose(res.predicted[0], x)
    # Every recorded position (2 steps + 4 observes) is in P^B, merged or not.
    assert float(np.sum(mpc.memory.kept()[1])) == 6.0


def test_rti_qp_gradient_matches_finite_differences_of_the_numpy_objective() -> None:
    # The condensed gradient S^T grad_w f is d(-J)/dU of the rolled-out plan; check it
    # against central differences of the independent numpy objective.
    prob = _problem(duration=2.0, components=2)
    mpc = CoverageMPC(_settings(solver={"backend": "rti", "rti_converge_every": 0}))
    xs, _, _ = _closed_loop(mpc, prob, 6)
    x = xs[-1]
    mpc.observe(x)
    guess = mpc._guess(x)
    params, _ = mpc._parameters(x, guess)
    rti = mpc._rti
    lam = np.zeros(len(rti.rows))
    rti.step(guess, params, lam)
    grad_u = rti.S.T @ rti._grad
    U0, _ = mpc.layout.split_w(guess)
    eps = 1e-6
    num = np.empty(U0.size)
    for i in range(U0.size):
        d = np.zeros(U0.size)
        d[i] = eps
        jp = mpc.objective((U0.ravel() + d).reshape(U0.shape), x, params)
        jm = mpc.objective((U0.ravel() - d).reshape(U0.shape), x, params)
        num[i] = -(jp - jm) / (2 * eps)
    np.testing.assert_allclose(grad_u, num, rtol=1e-5, atol=1e-7)
    assert rti.f_guess == pytest.approx(-mpc.objective(U0, x, params), rel=1e-9, abs=1e-12)


def test_rti_accepted_step_never_lowers_the_objective_of_the_shifted_guess() -> None:
    prob = _problem(duration=2.0, components=2)
    mpc = CoverageMPC(_settings(solver={"backend": "rti", "rti_converge_every": 0}))
    A, B = double_integrator(prob.sample_time)
    mpc.reset(prob)
    x = prob.start.copy()
    checked = 0
    for _ in range(12):
        mpc.observe(x)
        guess = mpc._guess(x)
        params, _ = mpc._parameters(x, guess)
        mpc.last_params = params
        U0, _ = mpc.layout.split_w(guess)
        res = mpc._solve(x, guess, params)
        if res.status.startswith("rti: step"):
            U = mpc._last.w[: 2 * mpc.N].reshape(mpc.N, 2)
            assert mpc.objective(U, x, params) >= mpc.objective(U0, x, params) - 1e-12
            # The accepted plan is the projected one: within the limits at every stage.
            assert np.all(np.linalg.norm(U, axis=1) <= prob.max_accel)
            checked += 1
        mpc.solves += 1
        x = A @ x + B @ res.control
    assert checked >= 6


def test_union_gain_equals_adding_the_footprints_one_by_one() -> None:
    from uavmission.core.coverage import CoverageGrid
    from uavmission.planners._mpc_field import union_gain

    prob = _problem(components=2)
    grid = CoverageGrid(prob.mixture, prob.bounds, prob.cell_size, prob.radius)
    rng = np.random.default_rng(3)
    for p in rng.uniform(0.0, 12.0, (40, 2)):
        grid.add(p)
    for _ in range(20):
        # A plan-like path, partly outside the grid.
        pts = rng.uniform(-2.0, 14.0, 2) + np.cumsum(rng.uniform(-0.5, 0.5, (15, 2)), axis=0)
        trial = grid.copy()
        expected = sum(trial.add(p) for p in pts)
        assert union_gain(grid, pts) == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_rti_long_horizon_toward_an_edge_brakes_inside_the_area() -> None:
    # Flying at 2.5 m/s toward the east edge 1.2 m away (0.9 m to stop): every linearised
    # step that would leave the area (or lose the room to brake) is rejected.
    prob = _problem(duration=1.0, start=(10.8, 6.0))
    prob = replace(prob, start=np.array([10.8, 6.0, 2.5, 0.0]))
    mpc = CoverageMPC(_settings(horizon=20, solver={"backend": "rti", "rti_converge_every": 0}))
    xs, us, results = _closed_loop(mpc, prob, prob.steps)
    assert np.all((xs[:, :2] >= 0.0) & (xs[:, :2] <= 12.0))
    assert np.all(np.linalg.norm(us, axis=1) <= prob.max_accel)
    assert np.all(np.linalg.norm(xs[:, 2:], axis=1) <= prob.max_speed)
    A, B = double_integrator(prob.sample_time)
    np.testing.assert_allclose(xs[1:], xs[:-1] @ A.T + us @ B.T, atol=1e-12)
    assert sum(r.status.startswith("rti: step") for r in results) >= prob.steps // 2


def test_reference_term_matches_its_numpy_twin_and_is_off_at_zero_weight() -> None:
    prob = _problem(components=2)
    mpc = CoverageMPC(_settings())
    mpc.reset(prob)
    x0 = prob.start
    mpc.step(x0)
    lay, n = mpc.layout, mpc.N
    rng = np.random.default_rng(5)
    U = rng.uniform(-2.0, 2.0, (n, 2))
    X = rollout(mpc.A, mpc.B, x0, U)
    w = lay.join_w(U, X)
    p = mpc.last_params.copy()
    base = float(mpc._f_fun(w, p))
    p[lay.p_ref_xy] = rng.uniform(0.0, 12.0, 2 * n)
    assert float(mpc._f_fun(w, p)) == pytest.approx(base, rel=1e-12)  # w_R = 0: no effect
    p[lay.p_ref_w] = 3.0
    ref = p[lay.p_ref_xy].reshape(n, 2)
    # −w_R mean_j (√(1 + |φ_j − ref_j|² / r²) − 1), r = 1 m, computed here by hand.
    track = np.mean(np.sqrt(1.0 + np.sum((X[:, :2] - ref) ** 2, axis=1) / 1.0) - 1.0)
    assert -float(mpc._f_fun(w, p)) == pytest.approx(-base - 3.0 * track, rel=1e-9)
    assert objective_numpy(mpc.spec, lay, X, p) == pytest.approx(-float(mpc._f_fun(w, p)),
                                                                 rel=1e-9)
