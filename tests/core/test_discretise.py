"""Exact ZOH (1.10), the double integrator (2.29) and RK4 (1.12)-(1.13)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from uavmission.core.discretise import double_integrator, rk4_step, zoh_discretise


@pytest.mark.parametrize("ts", [0.01, 0.1, 0.5, 2.0])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_integrator_equals_zoh(ts: float, dim: int) -> None:
    eye, zero = np.eye(dim), np.zeros((dim, dim))
    ac = np.block([[zero, eye], [zero, zero]])  # (2.26)
    bc = np.vstack([zero, eye])
    ad, bd = zoh_discretise(ac, bc, ts)
    a, b = double_integrator(ts, dim)
    np.testing.assert_allclose(ad, a, atol=1e-13)
    np.testing.assert_allclose(bd, b, atol=1e-13)
    assert a.shape == (2 * dim, 2 * dim) and b.shape == (2 * dim, dim)


def test_zoh_against_direct_integral() -> None:
    rng = np.random.default_rng(2)
    ac = rng.normal(size=(3, 3))
    bc = rng.normal(size=(3, 2))
    ts = 0.3
    ad, bd = zoh_discretise(ac, bc, ts)
    np.testing.assert_allclose(ad, expm(ac * ts), rtol=1e-12)
    want, _ = quad_vec(lambda tau: expm(ac * tau) @ bc, 0.0, ts, epsabs=1e-13)
    np.testing.assert_allclose(bd, want, rtol=1e-9, atol=1e-12)


def test_zoh_singular_ac_and_exact_trajectory() -> None:
    # Ac singular (a pure integrator with damping on one axis): no inverse needed.
    ac = np.array([[0.0, 1.0], [0.0, -0.5]])
    bc = np.array([0.0, 1.0])
    ad, bd = zoh_discretise(ac, bc, 0.2)
    assert bd.shape == (2, 1)
    # Constant u: exact solution by the augmented exponential at t = 1 (5 steps).
    x = np.array([1.0, -1.0])
    u = 0.7
    for _ in range(5):
        x = ad @ x + bd[:, 0] * u
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = ac, bc
    want = (expm(aug * 1.0) @ np.array([1.0, -1.0, u]))[:2]
    np.testing.assert_allclose(x, want, rtol=1e-12)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError):
        zoh_discretise(np.eye(2), np.ones((3, 1)), 0.1)
    with pytest.raises(ValueError):
        zoh_discretise(np.eye(2), np.ones((2, 1)), 0.0)
    with pytest.raises(ValueError):
        double_integrator(-1.0)


def _oscillator(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.array([x[1], -x[0] + u[0]])


def test_rk4_fourth_order_global_error() -> None:
    # Harmonic oscillator with constant forcing, integrated to t = 2; exact via expm.
    x0, u, t_end = np.array([1.0, 0.0]), np.array([0.3]), 2.0
    aug = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    exact = (expm(aug * t_end) @ np.array([*x0, u[0]]))[:2]
    errors = []
    for n in (10, 20, 40):
        x = x0.copy()
        for _ in range(n):
            x = rk4_step(_oscillator, x, u, t_end / n)
        errors.append(np.linalg.norm(x - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 13.0) & (ratios < 19.0)), ratios


def test_rk4_exact_for_cubic_in_time() -> None:
    # x' = 3 t^2 encoded as a 2-state autonomous system (x, t): RK4 integrates cubics exactly.
    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.array([3 * x[1] ** 2, 1.0])

    x = rk4_step(f, np.array([0.0, 0.0]), np.zeros(0), 0.8)
    np.testing.assert_allclose(x, [0.8**3, 0.8], rtol=1e-14)


def test_rk4_on_double_integrator_matches_zoh() -> None:
    a, b = double_integrator(0.1)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.concatenate([x[2:], u])

    x0, u = np.array([1.0, 2.0, -0.5, 0.3]), np.array([0.4, -1.0])
    np.testing.assert_allclose(rk4_step(f, x0, u, 0.1), a @ x0 + b @ u, rtol=1e-14)


def test_lagged_double_integrator_is_the_lag_behind_the_double_integrator() -> None:
    from uavmission.core.discretise import lagged_double_integrator

    ts, tau = 0.1, 0.15
    A, B = lagged_double_integrator(ts, tau)
    beta = np.exp(-ts / tau)
    # a_{k+1} = β a_k + (1 − β) u_k, independent of p and v
    np.testing.assert_allclose(A[4:, :4], 0.0, atol=1e-15)
    np.testing.assert_allclose(A[4:, 4:], beta * np.eye(2), rtol=1e-12)
    np.testing.assert_allclose(B[4:], (1 - beta) * np.eye(2), rtol=1e-12)
    # the closed form of one sample from a_0 under the command u held over it
    a0, u = np.array([1.0, -2.0]), np.array([-3.0, 0.5])
    x = A @ np.r_[0.0, 0.0, 0.5, 0.0, a0] + B @ u
    dv = u * ts + (a0 - u) * tau * (1 - beta)
    dp = np.array([0.5, 0.0]) * ts + u * ts**2 / 2 + (a0 - u) * tau * (ts - tau * (1 - beta))
    np.testing.assert_allclose(x[2:4], np.array([0.5, 0.0]) + dv, rtol=1e-10)
    np.testing.assert_allclose(x[:2], dp, rtol=1e-10)
    # a fast lag tends to the double integrator
    A0, B0 = lagged_double_integrator(ts, 1e-5)
    Ad, Bd = double_integrator(ts)
    np.testing.assert_allclose(A0[:4, :4], Ad, atol=1e-12)
    np.testing.assert_allclose(B0[:4], Bd, atol=1e-5)
    with pytest.raises(ValueError):
        lagged_double_integrator(ts, 0.0)
