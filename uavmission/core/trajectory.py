"""Typed trajectory of the planar double-integrator state (pure, no I/O)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """A sampled horizontal trajectory of the planning model (2.26).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s), shape (K,).
    states : numpy.ndarray
        Rows [x, y, vx, vy] (m, m/s), shape (K, 4).
    controls : numpy.ndarray
        Rows [ax, ay] (m/s²) applied from t[k] to t[k+1], shape (K, 2) (the last row repeats
        the previous one or is zero).
    coverage : numpy.ndarray, optional
        The metric H_k (2.20) after visiting row k, shape (K,); omitted (empty) means not
        computed, stored as NaN.

    Raises
    ------
    ValueError
        If the arrays' shapes do not agree.
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    coverage: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        k = len(self.t)
        if self.states.shape != (k, 4) or self.controls.shape != (k, 2):
            raise ValueError("Trajectory arrays must be (K,), (K, 4), (K, 2)")
        if self.coverage.size == 0:
            object.__setattr__(self, "coverage", np.full(k, np.nan))
        elif self.coverage.shape != (k,):
            raise ValueError("coverage must be (K,)")

    @property
    def positions(self) -> np.ndarray:
        """Horizontal positions φ_k, shape (K, 2) (a view of ``states``)."""
        return self.states[:, :2]

    @property
    def velocities(self) -> np.ndarray:
        """Horizontal velocities, shape (K, 2) (a view of ``states``)."""
        return self.states[:, 2:]

    def __len__(self) -> int:
        return len(self.t)
