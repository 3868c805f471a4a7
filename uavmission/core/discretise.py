"""Discretisation of continuous-time dynamics: exact ZOH (1.10) and one RK4 step (1.12)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import expm


def zoh_discretise(Ac: np.ndarray, Bc: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact zero-order-hold discretisation (1.10) of x' = A_c x + B_c u.

    .. math::

        \mathbf{A}_d = e^{\mathbf{A}_c T_s}, \qquad
        \mathbf{B}_d = \int_0^{T_s} e^{\mathbf{A}_c \tau} \, d\tau \; \mathbf{B}_c

    Both are read off one matrix exponential of the block matrix [[A_c, B_c], [0, 0]] T_s
    (Van Loan), which needs no inverse of A_c.

    Parameters
    ----------
    Ac : numpy.ndarray
        Continuous-time state matrix, shape (n, n).
    Bc : numpy.ndarray
        Continuous-time input matrix, shape (n, m) (or (n,) for one input).
    Ts : float
        Sample time T_s (s), > 0.

    Returns
    -------
    Ad : numpy.ndarray
        Discrete state matrix, shape (n, n).
    Bd : numpy.ndarray
        Discrete input matrix, shape (n, m).

    Raises
    ------
    ValueError
        For matrices of the wrong shapes or a sample time that is not positive.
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
    r"""Closed-form ZOH double integrator (2.29) for the state [p, v] and the input a.

    .. math::

        \mathbf{A} = \begin{bmatrix} \mathbf{I} & T_s \mathbf{I} \\ \mathbf{0} & \mathbf{I}
        \end{bmatrix}, \qquad
        \mathbf{B} = \begin{bmatrix} \tfrac{T_s^2}{2} \mathbf{I} \\ T_s \mathbf{I} \end{bmatrix}

    This equals :func:`zoh_discretise` of the planning model (2.26).

    Parameters
    ----------
    Ts : float
        Sample time T_s (s), > 0.
    dim : int, optional
        Number of axes (default 2: the horizontal plane).

    Returns
    -------
    A : numpy.ndarray
        State matrix, shape (2 dim, 2 dim).
    B : numpy.ndarray
        Input matrix, shape (2 dim, dim).

    Raises
    ------
    ValueError
        If the sample time is not positive.
    """
    if not (np.isfinite(Ts) and Ts > 0):
        raise ValueError("sample time must be positive")
    eye = np.eye(dim)
    zero = np.zeros((dim, dim))
    A = np.block([[eye, Ts * eye], [zero, eye]])
    B = np.vstack([0.5 * Ts * Ts * eye, Ts * eye])
    return A, B


def lagged_double_integrator(Ts: float, tau: float, dim: int = 2
                             ) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact ZOH discretisation of the double integrator behind a first-order lag.

    The realised acceleration a follows the command u with time constant τ, the state is
    [p, v, a] (``dim`` axes each):

    .. math::

        \dot{\mathbf{p}} = \mathbf{v}, \qquad \dot{\mathbf{v}} = \mathbf{a}, \qquad
        \dot{\mathbf{a}} = (\mathbf{u} - \mathbf{a}) / \tau

    discretised by :func:`zoh_discretise`. The acceleration rows do not depend on p or v:
    a_{k+1} = β a_k + (1 − β) u_k, β = e^{−T_s/τ}. As τ → 0 the [p, v] rows tend to
    :func:`double_integrator`.

    Parameters
    ----------
    Ts : float
        Sample time T_s (s), > 0.
    tau : float
        Lag time constant τ (s), > 0.
    dim : int, optional
        Number of axes (default 2: the horizontal plane).

    Returns
    -------
    A : numpy.ndarray
        State matrix, shape (3 dim, 3 dim), state [p, v, a].
    B : numpy.ndarray
        Input matrix, shape (3 dim, dim).

    Raises
    ------
    ValueError
        If the sample time or the time constant is not positive.
    """
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError("lag time constant must be positive")
    eye = np.eye(dim)
    zero = np.zeros((dim, dim))
    Ac = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, -eye / tau]])
    Bc = np.vstack([zero, zero, eye / tau])
    return zoh_discretise(Ac, Bc, Ts)


def rk4_step(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
) -> np.ndarray:
    r"""One classical Runge-Kutta step (1.12)-(1.13) of x' = f(x, u) with u held constant.

    .. math::

        \mathbf{x}_{k+1} = \mathbf{x}_k + \tfrac{\Delta t}{6}
        (\mathbf{k}_1 + 2\mathbf{k}_2 + 2\mathbf{k}_3 + \mathbf{k}_4)

    Parameters
    ----------
    f : callable
        The dynamics ``f(x, u) -> x'``.
    x : numpy.ndarray
        State at the start of the step.
    u : numpy.ndarray
        Input, held over the step.
    dt : float
        Step length Δt (s).

    Returns
    -------
    numpy.ndarray
        The state after ``dt``.
    """
    x = np.asarray(x, dtype=float)
    k1 = np.asarray(f(x, u), dtype=float)
    k2 = np.asarray(f(x + 0.5 * dt * k1, u), dtype=float)
    k3 = np.asarray(f(x + 0.5 * dt * k2, u), dtype=float)
    k4 = np.asarray(f(x + dt * k3, u), dtype=float)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def path_controls(pred: np.ndarray, Ts: float) -> np.ndarray:
    """The ZOH accelerations between consecutive predicted states.

    Parameters
    ----------
    pred : numpy.ndarray
        (n, 4) predicted states.
    Ts : float
        Sample time (s).

    Returns
    -------
    numpy.ndarray
        (n − 1, 2) accelerations.
    """
    return np.diff(pred[:, 2:], axis=0) / Ts
