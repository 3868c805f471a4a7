"""Tracking MPC (3.43): objective twin, belief propagation over the horizon, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal, ncx2

from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.gm_filter import ProcessNoise, constant_velocity_matrices
from uavmission.planners.tracking_mpc import (
    TrackingMPC,
    TrackingProblem,
    edge_log_probability,
    edge_parameters,
    horizon_beliefs,
    log_objective_numpy,
    slot_parameters,
    smoothed_guidance,
)

TS = 0.1
A, _ = constant_velocity_matrices(TS)
NOISE = ProcessNoise.gaussian(np.zeros(4), 0.01 * np.eye(4))


def belief(mean: list[float], pos_var: float = 0.5) -> GaussianMixture:
    return GaussianMixture(np.ones(1), np.array([mean], float),
                           np.diag([pos_var, pos_var, 0.01, 0.01])[None])


@pytest.fixture(scope="module")
def mpc() -> TrackingMPC:
    return TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                       sample_time=TS, horizon=6, target_matrix=A,
                                       noise=NOISE, slots=3))


def test_horizon_beliefs_are_the_predictions_3_21() -> None:
    b = belief([4.0, 6.0, 0.5, -0.5])
    stages = horizon_beliefs(b, A, NOISE, 5, slots=4)
    mu, P = b.means[0], b.covs[0]
    for w, m, c in stages:
        mu, P = A @ mu, A @ P @ A.T + NOISE.covs[0]
        np.testing.assert_allclose(m[0], mu[:2])
        np.testing.assert_allclose(c[0], P[:2, :2])
        assert w.sum() == pytest.approx(1.0)


def test_multi_component_noise_stays_bounded_and_keeps_the_mean() -> None:
    noise = ProcessNoise(np.array([0.3, 0.4, 0.3]),
                         np.array([[0, 0, -0.05, 0.05], [0, 0, 0, 0], [0, 0, 0.05, -0.05]]),
                         np.repeat(0.01 * np.eye(4)[None], 3, 0))
    b = belief([0.0, 0.0, 1.0, 1.0])
    stages = horizon_beliefs(b, A, noise, 8, slots=5)
    mean = b.means[0]
    wbar = noise.weights @ noise.means
    for w, m, _ in stages:
        assert len(w) <= 5
        mean = A @ mean + wbar  # the exact predicted mean; reduction preserves it
        np.testing.assert_allclose(w @ m, mean[:2], atol=1e-10)


def test_slot_objective_matches_the_density_and_the_disc_approximation() -> None:
    rng = np.random.default_rng(0)
    w = np.array([0.3, 0.7])
    mu = rng.normal(size=(2, 2))
    cov = np.array([[[0.5, 0.1], [0.1, 0.3]], [[0.2, 0.0], [0.0, 0.9]]])
    pts = rng.normal(size=(3, 2))
    for objective, extra, scale in (("density", 0.0, 1.0), ("disc", 0.25, math.pi)):
        prm = slot_parameters([(w, mu, cov)] * 3, 4, objective, 1.0)
        expected = sum(scale * w[i] * multivariate_normal(mu[i], cov[i] + extra * np.eye(2))
                       .pdf(pts) for i in range(2))
        assert math.exp(log_objective_numpy(pts, prm)) == pytest.approx(np.sum(expected),
                                                                        rel=1e-10)


@pytest.mark.parametrize("objective", ["density", "stagewise"])
def test_numpy_twin_matches_the_nlp(objective: str) -> None:
    planner = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                          sample_time=TS, horizon=4, target_matrix=A,
                                          noise=NOISE, slots=2, objective=objective))
    rng = np.random.default_rng(1)
    x0 = np.array([1.0, 1.0, 0.5, 0.0])
    two = GaussianMixture(np.array([0.4, 0.6]), np.array([[3.0, 2.0, 0.0, 0.3],
                                                          [0.0, 4.0, 0.2, 0.0]]),
                          np.repeat(np.diag([0.5, 0.3, 0.01, 0.01])[None], 2, 0))
    p = planner.parameters(x0, two)
    U = rng.normal(size=(planner.N, 2))
    X = planner.rollout(x0, U)
    f = float(planner._f_fun(planner.join(U, X), p))
    assert -f == pytest.approx(planner.log_objective(U, x0, p), rel=1e-10)
    # ... and the numpy twin against scipy's densities, stage by stage
    stages = horizon_beliefs(two, A, NOISE, planner.N, 2)
    dens = np.array([sum(w[i] * multivariate_normal(m[i], c[i]).pdf(X[j, :2])
                         for i in range(2)) for j, (w, m, c) in enumerate(stages)])
    want = np.mean(np.log(dens)) if objective == "stagewise" else np.log(np.sum(dens))
    assert -f == pytest.approx(want, rel=1e-9)


def test_plan_flies_toward_a_distant_belief_within_the_limits(mpc: TrackingMPC) -> None:
    mpc.reset()
    x = np.array([1.0, 1.0, 0.0, 0.0])
    b = belief([8.0, 5.0, 0.0, 0.0], pos_var=0.3)
    d0 = np.linalg.norm(x[:2] - b.means[0, :2])
    for _ in range(10):
        res = mpc.step(x, b)
        assert res.success
        assert np.linalg.norm(res.control) <= 4.0 + 1e-9
        x = mpc.A @ x + mpc.B @ res.control
        assert np.linalg.norm(x[2:]) <= 4.0 + 1e-9
        # the plan honours the squared-norm limits at every stage
        assert np.all(np.sum(res.predicted[:, 2:] ** 2, 1) <= 16.0 + 1e-5)
    # From rest at a_max = 4 m/s² for 1 s the UAV can cover at most 2 m.
    assert np.linalg.norm(x[:2] - b.means[0, :2]) < d0 - 1.8


def test_plan_stays_on_a_stationary_target_in_view(mpc: TrackingMPC) -> None:
    mpc.reset()
    x = np.array([4.0, 4.0, 0.0, 0.0])
    b = belief([4.2, 3.9, 0.0, 0.0], pos_var=0.01)
    for _ in range(15):
        res = mpc.step(x, b)
        x = mpc.A @ x + mpc.B @ res.control
        assert np.linalg.norm(x[:2] - [4.2, 3.9]) < 1.0


def test_warm_start_is_used_after_the_first_solve(mpc: TrackingMPC) -> None:
    mpc.reset()
    x = np.array([0.0, 0.0, 0.0, 0.0])
    b = belief([5.0, 5.0, 0.0, 0.0])
    first = mpc.step(x, b)
    x = mpc.A @ x + mpc.B @ first.control
    second = mpc.step(x, b)
    assert second.success
    assert second.iterations <= first.iterations


def test_fallback_brakes_within_the_limits(mpc: TrackingMPC) -> None:
    mpc.reset()
    x = np.array([0.0, 0.0, 3.0, -1.0])
    res = mpc._fallback(x, "forced", 0)
    assert not res.success and "braking" in res.status
    assert np.linalg.norm(res.control) <= 4.0 + 1e-9
    v_next = x[2:] + TS * res.control
    assert np.linalg.norm(v_next) < np.linalg.norm(x[2:])


def test_smoothed_guidance_is_the_convolution_with_an_isotropic_gaussian() -> None:
    # Closed form against a brute-force 2-D convolution on a grid (independent result).
    w = np.array([0.3, 0.7])
    mu = np.array([[0.0, 0.0], [2.0, 1.0]])
    P = np.array([[[0.4, 0.1], [0.1, 0.3]], [[0.2, 0.0], [0.0, 0.5]]])
    sw, smu, sP = smoothed_guidance((w, mu, P), slots=2, sigma=0.8)
    h = 0.05
    g = np.arange(-6.0, 8.0, h)
    X, Y = np.meshgrid(g, g, indexing="ij")
    grid = np.stack([X, Y], -1)
    dens = sum(wi * multivariate_normal(m, c).pdf(grid)
               for wi, m, c in zip(w, mu, P, strict=True))
    pt = np.array([3.5, -1.0])
    kern = multivariate_normal(pt, 0.64 * np.eye(2)).pdf(grid)
    brute = float(np.sum(dens * kern) * h * h)
    closed = sum(wi * multivariate_normal(m, c).pdf(pt)
                 for wi, m, c in zip(sw, smu, sP, strict=True))
    assert closed == pytest.approx(brute, rel=1e-4)


def test_guidance_reward_enters_the_nlp_objective_in_closed_form() -> None:
    pr = TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0, sample_time=TS, horizon=4,
                         target_matrix=A, noise=NOISE, slots=2, guidance_weight=0.5,
                         guidance_sigma=2.0, guidance_slots=2)
    m = TrackingMPC(pr)
    b = belief([6.0, 5.0, 0.0, 0.0], pos_var=0.3)
    x = np.array([0.0, 0.0, 1.0, 0.0])
    prm = m.parameters(x, b)
    U = np.tile([0.5, 0.2], (4, 1))
    pos = m.rollout(x, U)[:, :2]
    stages = horizon_beliefs(b, A, NOISE, 4, slots=2)
    J = sum(multivariate_normal(mu[0], c[0]).pdf(p)
            for (_, mu, c), p in zip(stages, pos, strict=True))
    _, mu4, c4 = stages[-1]
    Js = multivariate_normal(mu4[0], c4[0] + 4.0 * np.eye(2)).pdf(pos[-1])
    assert m.log_objective(U, x, prm) == pytest.approx(math.log(J + 0.5 * 4 * Js), rel=1e-9)


@pytest.mark.parametrize(("sigma", "tol"), [(0.02, 0.012), (0.05, 0.02), (0.1, 0.03),
                                            (0.3, 0.07)])
def test_edge_form_is_the_footprint_probability_of_a_narrow_component(sigma: float,
                                                                     tol: float) -> None:
    # Exact: ‖X − φ‖²/σ² is noncentral χ²(2, d²/σ²) for X ~ N(μ, σ² I) (scipy, independent).
    r = 1.0
    d = np.linspace(0.0, 2.0, 81)
    stage = (np.ones(1), np.zeros((1, 2)), (sigma**2 * np.eye(2))[None])
    prm = edge_parameters([stage] * len(d), 2, r)
    approx = np.exp(edge_log_probability(np.stack([d, 0 * d], 1), prm))
    exact = ncx2.cdf(r * r / sigma**2, 2, d * d / sigma**2)
    assert np.max(np.abs(approx - exact)) < tol
    # flat inside for a narrow component: centre to half the radius changes < 10⁻³
    if sigma <= 0.05:
        assert approx[0] - approx[20] < 1e-3


def test_edge_form_of_a_mixture_is_the_weighted_sum() -> None:
    w = np.array([0.25, 0.75])
    mu = np.array([[0.0, 0.0], [1.5, 0.0]])
    P = np.repeat((0.05**2 * np.eye(2))[None], 2, 0)
    pts = np.array([[0.2, 0.1], [1.4, -0.3], [0.75, 0.0]])
    got = np.exp(edge_log_probability(pts, edge_parameters([(w, mu, P)] * 3, 4, 1.0)))
    each = [np.exp(edge_log_probability(pts, edge_parameters([(np.ones(1), mu[i:i + 1],
                                                               P[i:i + 1])] * 3, 1, 1.0)))
            for i in range(2)]
    np.testing.assert_allclose(got, w[0] * each[0] + w[1] * each[1], rtol=1e-12)


def _auto(**kw) -> TrackingMPC:
    return TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                       sample_time=TS, horizon=kw.pop("horizon", 6),
                                       target_matrix=A, noise=NOISE, slots=2,
                                       objective="auto", **kw))


def test_edge_nlp_objective_matches_its_numpy_twin() -> None:
    planner = _auto(horizon=4, guidance_weight=1.0, attractor_gain=3.0)
    rng = np.random.default_rng(4)
    x0 = np.array([1.0, 1.0, 0.5, 0.0])
    b = belief([1.5, 1.2, 0.3, 0.0], pos_var=0.01)
    p = planner.parameters(x0, b, in_view=True)
    U = rng.normal(size=(planner.N, 2))
    X = planner.rollout(x0, U)
    f = float(planner._f_funs["edge"](planner.join(U, X), p))
    stages = horizon_beliefs(b, A, NOISE, planner.N, 2)
    want = np.mean(edge_log_probability(X[:, :2], edge_parameters(stages, 2, 1.0)))
    # guidance and attractor are off in view; the effort term is ρ Σ‖u‖²/N
    want -= planner.problem.effort_weight * np.sum(U * U) / planner.N
    assert -f == pytest.approx(want, rel=1e-9)


def test_edge_form_does_not_chase_inside_the_footprint_but_holds_the_edge() -> None:
    # A still, precisely known target 0.3 m off the UAV: the footprint already holds it,
    # so the edge form barely moves; the stagewise density (3.38) chases its peak.
    quiet = ProcessNoise.gaussian(np.zeros(4), 1e-8 * np.eye(4))
    sharp = GaussianMixture(np.ones(1), np.array([[4.0, 4.0, 0.0, 0.0]]),
                            np.diag([1e-3, 1e-3, 1e-6, 1e-6])[None])
    x = np.array([3.7, 4.0, 0.0, 0.0])
    controls = {}
    for objective in ("auto", "auto-density"):
        m = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                        sample_time=TS, horizon=6, target_matrix=A,
                                        noise=quiet, slots=2, objective=objective))
        res = m.step(x, sharp, in_view=True)
        assert res.success
        controls[objective] = np.linalg.norm(res.control)
    assert controls["auto"] < 0.1 < 2.0 < controls["auto-density"]
    # Near the edge, flying away at 2 m/s: the plan brings every stage back inside.
    planner = _auto()
    b = belief([4.0, 4.0, 0.0, 0.0], pos_var=0.01)
    x = np.array([3.3, 4.0, -2.0, 0.0])
    for _ in range(20):
        res = planner.step(x, b, in_view=bool(np.linalg.norm(x[:2] - 4.0) < 1.0))
        assert res.success
        x = planner.A @ x + planner.B @ res.control
    assert np.linalg.norm(x[:2] - 4.0) < 0.9 and np.linalg.norm(x[2:]) < 0.5


def test_auto_objective_is_disc_while_searching_and_the_edge_form_in_view() -> None:
    auto = _auto(horizon=3, guidance_weight=1.0, attractor_gain=3.0)
    b = belief([3.0, 2.0, 0.2, 0.0], pos_var=0.01)
    x0 = np.array([1.0, 1.0, 0.0, 0.0])
    assert (auto._mode(False), auto._mode(True)) == (("disc", "sum"), ("edge", "edge"))
    p = auto.parameters(x0, b, in_view=True)
    stages = horizon_beliefs(b, A, NOISE, 3, 2)
    np.testing.assert_array_equal(p[4 : 4 + 3 * 2 * 7],
                                  edge_parameters(stages, 2, 1.0).reshape(-1))
    a = auto._attr_index
    assert np.all(p[a : a + 4] == 0.0)  # no attractor: the target is not lost
    # while searching the attractor pulls toward the belief (the UAV is far from it)
    assert auto.parameters(x0, b, in_view=False)[a] == 3.0


def test_auto_density_objective_is_disc_while_searching_and_density_in_view() -> None:
    def planner(objective: str) -> TrackingMPC:
        return TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                           sample_time=TS, horizon=3, target_matrix=A,
                                           noise=NOISE, slots=2, objective=objective))

    b = belief([3.0, 2.0, 0.2, 0.0])
    x0 = np.array([1.0, 1.0, 0.0, 0.0])
    auto, disc, dens = planner("auto-density"), planner("disc"), planner("density")
    np.testing.assert_array_equal(auto.parameters(x0, b, in_view=False),
                                  disc.parameters(x0, b))
    np.testing.assert_array_equal(auto.parameters(x0, b, in_view=True),
                                  dens.parameters(x0, b))
    # and the two forms differ: (3.37) convolves with the footprint, (3.38) does not
    assert not np.allclose(disc.parameters(x0, b), dens.parameters(x0, b))
    # ... solved with the log of the stage sum while searching, the stagewise form in view
    assert (auto._mode(False)[1], auto._mode(True)[1]) == ("sum", "stagewise")
    sw = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                     sample_time=TS, horizon=3, target_matrix=A,
                                     noise=NOISE, slots=2, objective="stagewise"))
    w = np.random.default_rng(2).normal(size=auto.n_w)
    p = auto.parameters(x0, b, in_view=True)
    assert float(auto._f_funs["stagewise"](w, p)) == pytest.approx(float(sw._f_fun(w, p)))


def test_detection_speed_penalty_discounts_each_stage_by_its_speed() -> None:
    # (3.37) with κ_v: log Σ_j Σ_c w π r² N(φ_j; μ, Σ + r²/4 I) exp(−κ_v ‖v_j‖²/v_max²),
    # checked against scipy stage by stage (guidance and attractor off).
    kappa = 0.7
    m = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                    sample_time=TS, horizon=4, target_matrix=A, noise=NOISE,
                                    slots=2, objective="disc",
                                    detection_speed_penalty=kappa))
    b = belief([2.0, 1.5, 0.3, 0.0], pos_var=0.4)
    x = np.array([1.0, 1.0, 2.0, 1.0])
    prm = m.parameters(x, b)
    U = np.tile([0.5, -0.3], (4, 1))
    X = m.rollout(x, U)
    stages = horizon_beliefs(b, A, NOISE, 4, slots=2)
    terms = [math.pi * multivariate_normal(mu[0], c[0] + 0.25 * np.eye(2)).pdf(X[j, :2])
             * math.exp(-kappa * float(X[j, 2:] @ X[j, 2:]) / 16.0)
             for j, (_, mu, c) in enumerate(stages)]
    assert m.log_objective(U, x, prm) == pytest.approx(math.log(sum(terms)), rel=1e-9)
    # in view (the edge form) the discount is off: nothing left to detect
    assert _auto(detection_speed_penalty=kappa).parameters(x, b, in_view=True)[-1] == 0.0


SMOOTH = {"tracking_smoothing": 0.1, "tracking_centring": 4.0, "tracking_velocity": 2.0,
          "smoothing_gate": (0.8, 0.95)}


def test_in_view_nlp_adds_the_centring_velocity_and_gated_change_terms() -> None:
    planner = _auto(horizon=4, **SMOOTH)
    rng = np.random.default_rng(5)
    x0 = np.array([1.0, 1.0, 0.5, 0.0])
    b = belief([1.5, 1.2, 0.3, 0.1], pos_var=0.01)
    p = planner.parameters(x0, b, in_view=True)
    i = planner._smooth_index
    p[i : i + 3] = 0.3, -0.2, 0.1  # u₋₁ and ρ_Δ as the step would set them
    U = rng.normal(size=(planner.N, 2))
    X = planner.rollout(x0, U)
    f = float(planner._f_funs["edge"](planner.join(U, X), p))
    stages = horizon_beliefs(b, A, NOISE, planner.N, 2)
    n = planner.N
    want = np.mean(edge_log_probability(X[:, :2], edge_parameters(stages, 2, 1.0)))
    want -= planner.problem.effort_weight * np.sum(U * U) / n
    mu = np.array([m[0] for _, m, _ in stages])
    m = b.means[0]
    nu = []
    for _ in range(n):
        m = A @ m
        nu.append(m[2:])
    wt = np.r_[np.ones(n - 1), 1.0 + n]  # the last stage stands for beyond the horizon
    want -= 4.0 * np.sum(wt * np.sum((X[:, :2] - mu) ** 2, 1)) / n
    want -= 2.0 * np.sum(wt * np.sum((X[:, 2:] - np.array(nu)) ** 2, 1)) / n
    dU = U - np.vstack([[0.3, -0.2], U[:-1]])
    want -= 0.1 * np.sum(dU * dU) / n
    assert -f == pytest.approx(want, rel=1e-9)
    # Searching (not in view) the same options leave the NLP as it was: no such terms.
    ps = planner.parameters(x0, b, in_view=False)
    assert np.all(ps[-(4 * n + 2):] == 0.0)


def test_smoothing_gate_is_full_on_the_target_and_off_near_the_edge() -> None:
    planner = _auto(horizon=6, **SMOOTH)
    b = belief([4.0, 4.0, 0.5, 0.0], pos_var=0.01)
    x0 = np.array([4.0, 4.0, 0.5, 0.0])
    p = planner.parameters(x0, b, in_view=True)
    on = planner.rollout(x0, np.zeros((planner.N, 2)))  # rides on the target's mean
    assert planner.smoothing_weight(planner.join(np.zeros((6, 2)), on), p) == 0.1
    assert planner.last_gate == 1.0
    # a plan drifting 0.95 m off by its last stage: the worst stage is near the edge
    away = on.copy()
    away[:, 1] += np.linspace(0.15, 0.95, planner.N)
    assert planner.smoothing_weight(planner.join(np.zeros((6, 2)), away), p) == 0.0
    assert planner.last_gate == 0.0


def test_inner_loop_lag_predicts_a_continuous_acceleration() -> None:
    # With τ > 0 the prediction is the double integrator behind ȧ = (u − a)/τ: from rest
    # (a_0 = 0) the first sample's mean acceleration is at most a_max (1 − τ(1 − β)/Ts),
    # the predicted path is the lag model's rollout of the plan's commands, and a_k is
    # carried to the next sample.
    from uavmission.core.discretise import lagged_double_integrator

    tau = 0.15
    lagged = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                         sample_time=TS, horizon=6, target_matrix=A,
                                         noise=NOISE, slots=3, inner_loop_lag=tau))
    plain = TrackingMPC(TrackingProblem(radius=1.0, max_speed=4.0, max_accel=4.0,
                                        sample_time=TS, horizon=6, target_matrix=A,
                                        noise=NOISE, slots=3))
    x = np.array([1.0, 1.0, 0.0, 0.0])
    b = belief([8.0, 5.0, 0.0, 0.0], pos_var=0.3)
    beta = math.exp(-TS / tau)
    r_lag, r_plain = lagged.step(x, b), plain.step(x, b)
    assert r_lag.success and r_plain.success
    assert np.linalg.norm(r_plain.control) == pytest.approx(4.0, rel=1e-3)  # bang
    assert np.linalg.norm(r_lag.control) <= 4.0 * (1 - tau * (1 - beta) / TS) + 1e-6
    np.testing.assert_allclose(r_lag.control, (r_lag.predicted[1, 2:] - x[2:]) / TS,
                               atol=1e-9)
    # the predicted path is the lag model's, from a_0 = 0, under the plan's commands
    U, X = lagged.split(lagged._last.w)
    Al, Bl = lagged_double_integrator(TS, tau)
    z = np.r_[x, 0.0, 0.0]
    for j in range(lagged.N):
        z = Al @ z + Bl @ U[j]
        np.testing.assert_allclose(X[j], z[:4], atol=1e-6)
    # the realised acceleration carried to the next sample: the first command through the lag
    np.testing.assert_allclose(lagged._a, (1 - beta) * U[0], atol=1e-12)
    # the lag adds two parameters (a_0) and nothing else; off, the NLP is today's
    assert len(lagged.parameters(x, b)) == len(plain.parameters(x, b)) + 2
