"""Target motion models for the mixture prediction: the linear constant-velocity model
(3.39)–(3.41) and a nonlinear coordinated-turn model through the linearisation (3.28)–(3.29).

The thesis treats a linear target and names nonlinear targets as the open direction
(3.4.1, and the conclusions); its linearised prediction is (3.28)–(3.29): each component
s is propagated about its own mean, x̄⁺ = f(x̄^s) + w̄^m, P⁺ = F^s P^s (F^s)ᵀ + Q^m with
F^s = ∇f(x̄^s) — the EKF's predict step, component by component.

Coordinated turn (nearly-constant turn, Bar-Shalom, Li & Kirubarajan 2001, 11.7.1): the
state [x, y, vx, vy, ω] turns its velocity at the rate ω over one sample T,

    x⁺  = x + (sin ωT / ω) vx − ((1 − cos ωT) / ω) vy
    y⁺  = y + ((1 − cos ωT) / ω) vx + (sin ωT / ω) vy
    vx⁺ = cos ωT vx − sin ωT vy
    vy⁺ = sin ωT vx + cos ωT vy
    ω⁺  = ω  (+ the turn-rate noise)

and is the constant-velocity model (3.41) at ω = 0 (the limits sin ωT/ω → T,
(1 − cos ωT)/ω → 0 are taken by their series for |ωT| < 10⁻⁴).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavmission.estimators.gm_filter import (
    ProcessNoise,
    _add_noise,
    constant_velocity_matrices,
    predict_linear_arrays,
)
from uavmission.estimators.reduction import Components

MODELS = ("constant-velocity", "coordinated-turn")
_SERIES = 1e-4  # |ωT| below which sin ωT/ω and (1 − cos ωT)/ω are taken by their series


def _turn_terms(omega: np.ndarray, T: float) -> tuple[np.ndarray, ...]:
    """a = sin ωT/ω, b = (1 − cos ωT)/ω, their ω-derivatives, and cos ωT, sin ωT."""
    om = np.asarray(omega, float)
    wt = om * T
    s, c = np.sin(wt), np.cos(wt)
    small = np.abs(wt) < _SERIES
    safe = np.where(small, 1.0, om)
    a = np.where(small, T - om * om * T**3 / 6.0, s / safe)
    b = np.where(small, om * T * T / 2.0, (1.0 - c) / safe)
    da = np.where(small, -om * T**3 / 3.0, (T * c * safe - s) / (safe * safe))
    db = np.where(small, T * T / 2.0 - om * om * T**4 / 8.0,
                  (T * s * safe - (1.0 - c)) / (safe * safe))
    return a, b, da, db, c, s


def coordinated_turn(x: np.ndarray, sample_time: float) -> np.ndarray:
    """f(x) of the coordinated-turn model, one sample ahead.

    Parameters
    ----------
    x : numpy.ndarray
        States [x, y, vx, vy, ω] (m, m/s, rad/s), shape (5,) or (M, 5).
    sample_time : float
        T (s).

    Returns
    -------
    numpy.ndarray
        The next states, the shape of ``x``.
    """
    X = np.atleast_2d(np.asarray(x, float))
    a, b, _, _, c, s = _turn_terms(X[:, 4], float(sample_time))
    vx, vy = X[:, 2], X[:, 3]
    out = np.column_stack([X[:, 0] + a * vx - b * vy, X[:, 1] + b * vx + a * vy,
                           c * vx - s * vy, s * vx + c * vy, X[:, 4]])
    return out.reshape(np.shape(x))


def coordinated_turn_jacobian(x: np.ndarray, sample_time: float) -> np.ndarray:
    """F = ∇f(x) (3.28) of the coordinated-turn model.

    Parameters
    ----------
    x : numpy.ndarray
        States [x, y, vx, vy, ω], shape (5,) or (M, 5).
    sample_time : float
        T (s).

    Returns
    -------
    numpy.ndarray
        Shape (5, 5) or (M, 5, 5).
    """
    X = np.atleast_2d(np.asarray(x, float))
    T = float(sample_time)
    a, b, da, db, c, s = _turn_terms(X[:, 4], T)
    vx, vy = X[:, 2], X[:, 3]
    F = np.zeros((len(X), 5, 5))
    F[:, 0, 0] = F[:, 1, 1] = F[:, 4, 4] = 1.0
    F[:, 0, 2], F[:, 0, 3], F[:, 0, 4] = a, -b, da * vx - db * vy
    F[:, 1, 2], F[:, 1, 3], F[:, 1, 4] = b, a, db * vx + da * vy
    F[:, 2, 2], F[:, 2, 3], F[:, 2, 4] = c, -s, -T * (s * vx + c * vy)
    F[:, 3, 2], F[:, 3, 3], F[:, 3, 4] = s, c, T * (c * vx - s * vy)
    return F[0] if np.ndim(x) == 1 else F


@dataclass(frozen=True)
class TargetMotion:
    """The target's motion model on the planner's sample time.

    Parameters
    ----------
    kind : str
        ``constant-velocity`` (3.41), state [x, y, vx, vy], or ``coordinated-turn``,
        state [x, y, vx, vy, ω].
    sample_time : float
        T (s).
    """

    kind: str
    sample_time: float

    def __post_init__(self) -> None:
        if self.kind not in MODELS:
            raise ValueError(f"unknown target model {self.kind!r}")

    @property
    def dim(self) -> int:
        """State dimension (4 or 5)."""
        return 5 if self.kind == "coordinated-turn" else 4

    @property
    def matrix(self) -> np.ndarray:
        """A_e (3.41), the constant-velocity matrix (the CT model's Jacobian at ω = 0)."""
        A4, _ = constant_velocity_matrices(self.sample_time)
        if self.dim == 4:
            return A4
        A = np.eye(5)
        A[:4, :4] = A4
        return A

    def step(self, x: np.ndarray) -> np.ndarray:
        """The noise-free next state(s), f(x) (or A_e x).

        Parameters
        ----------
        x : numpy.ndarray
            State(s), shape (dim,) or (M, dim).

        Returns
        -------
        numpy.ndarray
            The shape of ``x``.
        """
        if self.dim == 4:
            return np.asarray(x, float) @ self.matrix.T
        return coordinated_turn(x, self.sample_time)

    def predict_arrays(self, weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
                       noise: ProcessNoise) -> Components:
        """The mixture prediction: (3.21) for the linear model, (3.28)–(3.29) for the turn.

        Parameters
        ----------
        weights : numpy.ndarray
            (M,) weights.
        means : numpy.ndarray
            (M, dim) means.
        covs : numpy.ndarray
            (M, dim, dim) covariances.
        noise : ProcessNoise
            The disturbance mixture over the same state (K components).

        Returns
        -------
        Components
            The M·K predicted components.
        """
        if self.dim == 4:
            return predict_linear_arrays(weights, means, covs, self.matrix, noise)
        mu = coordinated_turn(means, self.sample_time)  # (3.29)
        F = coordinated_turn_jacobian(means, self.sample_time)  # (3.28)
        P = F @ covs @ np.swapaxes(F, 1, 2)
        return _add_noise(weights, mu, P, noise)


def augment_turn_rate(weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
                      mean: float, var: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Components over [x, y, vx, vy] extended by an independent ω ~ N(mean, var).

    Parameters
    ----------
    weights : numpy.ndarray
        (M,) weights (returned as given).
    means : numpy.ndarray
        (M, 4) means.
    covs : numpy.ndarray
        (M, 4, 4) covariances.
    mean : float
        ω's mean (rad/s, or 0 for a noise mixture).
    var : float
        ω's variance ((rad/s)²).

    Returns
    -------
    tuple of numpy.ndarray
        (M,), (M, 5), (M, 5, 5).
    """
    m = len(weights)
    mu = np.column_stack([np.asarray(means, float), np.full(m, float(mean))])
    P = np.zeros((m, 5, 5))
    P[:, :4, :4] = covs
    P[:, 4, 4] = float(var)
    return np.asarray(weights, float), mu, P


__all__ = ["MODELS", "TargetMotion", "augment_turn_rate", "coordinated_turn",
           "coordinated_turn_jacobian"]
