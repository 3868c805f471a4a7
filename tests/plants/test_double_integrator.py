"""The planning model (2.26): exact zero-order hold against scipy."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from uavmission.plants.double_integrator import DoubleIntegrator, zoh_matrices

A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), np.zeros((2, 2))]])
B = np.vstack([np.zeros((2, 2)), np.eye(2)])


def test_zoh_matrices_equal_scipy_discretisation():
    for dt in (0.05, 0.1, 0.7):
        ad, bd, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), dt, method="zoh")
        a, b = zoh_matrices(dt)
        assert np.allclose(a, ad, atol=1e-14) and np.allclose(b, bd, atol=1e-14)


def test_step_equals_continuous_solution():
    plant = DoubleIntegrator()
    x0 = np.array([1.0, -2.0, 0.5, 0.3])
    u = np.array([0.4, -1.1])
    sol = solve_ivp(lambda t, x: A @ x + B @ u, (0, 0.37), x0, rtol=1e-12, atol=1e-12)
    assert np.allclose(plant.step(x0, u, 0.37), sol.y[:, -1], atol=1e-10)
