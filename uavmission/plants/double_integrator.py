"""The planning model (2.26): planar double integrator, discretised exactly (zero-order hold).

State [x, y, vx, vy] (m, m/s), command [ax, ay] (m/s²). With a constant acceleration
over dt the ZOH discretisation is exact: A = [[I, dt I], [0, I]], B = [[dt²/2 I], [dt I]].
"""

from __future__ import annotations

import numpy as np


def zoh_matrices(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of (2.26) discretised with a zero-order hold of length ``dt``."""
    eye = np.eye(2)
    a = np.block([[eye, dt * eye], [np.zeros((2, 2)), eye]])
    b = np.vstack([0.5 * dt * dt * eye, dt * eye])
    return a, b


class DoubleIntegrator:
    """Ideal point mass in the horizontal plane (2.26)."""

    name = "double-integrator"
    state_size = 4
    command_size = 2

    def step(self, state: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
        s = np.asarray(state, dtype=float)
        u = np.asarray(command, dtype=float)
        out = np.empty(4)
        out[:2] = s[:2] + dt * s[2:] + 0.5 * dt * dt * u
        out[2:] = s[2:] + dt * u
        return out
