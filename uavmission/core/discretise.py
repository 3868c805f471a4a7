"""Discretisation of continuous-time dynamics: exact ZOH (1.10) and one RK4 step (1.12)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import expm


def zoh_discretise(Ac: np.ndarray, Bc: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (1.10) of x' = Ac x + Bc u.

    Ad = e^{Ac Ts}, Bd = int_0^Ts e^{Ac tau} Bc dtau, both read off one matrix exponential
    of the block matrix [[Ac, Bc], [0, 0]] Ts (Van Loan), which needs no inverse of Ac.
    """
    A = np.atleast_2d(np.asarray(Ac, dtype=float))
    B = np.asarray(Bc, dtype=float)
    if B.ndim == 1:
        B = B[:, None]
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n:
        raise ValueError(f"Ac must be (n, n) and Bc (n, m); got {A.shape}, {B.shape}")
    if not (np.isfinite(Ts) and Ts > 0):
        raise ValueError("sample time must be positive")
    m = B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    e = expm(block * float(Ts))
    return e[:n, :n], e[:n, n:]


def double_integrator(Ts: float, dim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form ZOH double integrator (2.29) for state [p (dim), v (dim)], input a (dim).

    A = [[I, Ts I], [0, I]],  B = [[Ts^2/2 I], [Ts I]]; equal to zoh_discretise of (2.26).
    """
    if not (np.isfinite(Ts) and Ts > 0):
        raise ValueError("sample time must be positive")
    eye = np.eye(dim)
    zero = np.zeros((dim, dim))
    A = np.block([[eye, Ts * eye], [zero, eye]])
    B = np.vstack([0.5 * Ts * Ts * eye, Ts * eye])
    return A, B


def rk4_step(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
) -> np.ndarray:
    """One classical Runge-Kutta step (1.12)-(1.13) of x' = f(x, u), u held constant."""
    x = np.asarray(x, dtype=float)
    k1 = np.asarray(f(x, u), dtype=float)
    k2 = np.asarray(f(x + 0.5 * dt * k1, u), dtype=float)
    k3 = np.asarray(f(x + 0.5 * dt * k2, u), dtype=float)
    k4 = np.asarray(f(x + dt * k3, u), dtype=float)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
