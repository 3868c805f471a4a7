"""The coordinated-turn target model and its linearised mixture prediction (3.28)–(3.29)
(issue 19 item 5), against finite differences, the constant-velocity model (3.41) and a
Monte-Carlo propagation of the nonlinear model."""

from __future__ import annotations

import numpy as np
import pytest

from uavmission.estimators.gm_filter import ProcessNoise, constant_velocity_matrices
from uavmission.estimators.motion import (
    TargetMotion,
    augment_turn_rate,
    coordinated_turn,
    coordinated_turn_jacobian,
)

TS = 0.1


def _circle(x: np.ndarray, t: float) -> np.ndarray:
    """Closed-form position and velocity after t on the circle at rate ω (independent)."""
    p, v, w = x[:2], x[2:4], x[4]
    c, s = np.cos(w * t), np.sin(w * t)
    R = np.array([[c, -s], [s, c]])
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    # p(t) = p + (R(ωt) − I) J⁻¹ v / ω, J⁻¹ = −J
    return np.concatenate([p + (R - np.eye(2)) @ (-J @ v) / w, R @ v, [w]])


def test_one_step_follows_the_circle() -> None:
    x = np.array([1.0, 2.0, 0.8, -0.3, 0.7])
    np.testing.assert_allclose(coordinated_turn(x, TS), _circle(x, TS), atol=1e-12)
    y = x.copy()
    for _ in range(50):  # 5 s in 50 steps = the circle after 5 s
        y = coordinated_turn(y, TS)
    np.testing.assert_allclose(y, _circle(x, 5.0), atol=1e-10)


@pytest.mark.parametrize("omega", [0.0, 1e-7, 3e-5, 0.4, -1.2])
def test_jacobian_matches_central_differences(omega: float) -> None:
    x = np.array([1.0, -2.0, 1.3, 0.6, omega])
    F = coordinated_turn_jacobian(x, TS)
    h = 1e-6
    num = np.column_stack([(coordinated_turn(x + h * e, TS) - coordinated_turn(x - h * e, TS))
                           / (2 * h) for e in np.eye(5)])
    np.testing.assert_allclose(F, num, atol=1e-8)


def test_zero_turn_rate_is_the_constant_velocity_model() -> None:
    A4, _ = constant_velocity_matrices(TS)
    rng = np.random.default_rng(0)
    mu4 = rng.normal(size=(3, 4))
    G = rng.normal(size=(3, 4, 4))
    P4 = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(4)
    Q4 = np.diag([0.01, 0.02, 0.03, 0.04])[None]
    w = np.array([0.2, 0.3, 0.5])
    # ω ≡ 0 with no uncertainty and no turn-rate noise: exactly (3.21) with A_e (3.41)
    ct = TargetMotion("coordinated-turn", TS)
    wc, mc, Pc = augment_turn_rate(w, mu4, P4, 0.0, 0.0)
    noise = ProcessNoise(*augment_turn_rate(np.ones(1), np.zeros((1, 4)), Q4, 0.0, 0.0))
    got = ct.predict_arrays(wc, mc, Pc, noise)
    np.testing.assert_allclose(got.means[:, :4], mu4 @ A4.T, atol=1e-14)
    np.testing.assert_allclose(got.covs[:, :4, :4], A4 @ P4 @ A4.T + Q4, atol=1e-14)
    np.testing.assert_allclose(got.weights, w)
    cv = TargetMotion("constant-velocity", TS)
    lin = cv.predict_arrays(w, mu4, P4, ProcessNoise(np.ones(1), np.zeros((1, 4)), Q4))
    np.testing.assert_allclose(lin.covs, got.covs[:, :4, :4], atol=1e-14)
    np.testing.assert_allclose(coordinated_turn(mc, TS)[:, :4], cv.step(mu4), atol=1e-14)


@pytest.mark.parametrize("steps", [1, 10])
def test_linearised_prediction_matches_monte_carlo(steps: int) -> None:
    # One component propagated `steps` samples by (3.28)–(3.29), against 200 000 draws
    # pushed through the nonlinear model with the same noise.
    ct = TargetMotion("coordinated-turn", TS)
    mu = np.array([[2.0, 1.0, 1.0, 0.3, 0.4]])
    P = np.diag([0.05, 0.05, 0.02, 0.02, 0.01])[None]
    Q = np.diag([1e-4, 1e-4, 1e-3, 1e-3, 1e-4])[None]
    noise = ProcessNoise(np.ones(1), np.zeros((1, 5)), Q)
    w, m, C = np.ones(1), mu, P
    for _ in range(steps):
        w, m, C = ct.predict_arrays(w, m, C, noise)
    rng = np.random.default_rng(5)
    n = 200_000
    X = rng.multivariate_normal(mu[0], P[0], size=n)
    for _ in range(steps):
        X = coordinated_turn(X, TS) + rng.multivariate_normal(np.zeros(5), Q[0], size=n)
    mc_mean, mc_cov = X.mean(0), np.cov(X.T)
    sd = np.sqrt(np.diag(mc_cov))
    # means within 2 % of a standard deviation (+ MC error), covariances within 5 %
    np.testing.assert_array_less(np.abs(m[0] - mc_mean), 0.02 * sd + 4 * sd / np.sqrt(n))
    np.testing.assert_allclose(C[0], mc_cov, rtol=0.05, atol=0.02 * np.outer(sd, sd).max())
