"""Path tracking on the ZOH model for the baseline planners (lawnmower, greedy): the
discrete double integrator (2.29) and state-feedback gains placed on it. The controls they
feed are made feasible by :mod:`uavmission.planners.limits`."""

from __future__ import annotations

import numpy as np
from scipy.signal import place_poles

from uavmission.core.discretise import double_integrator


def tracking_gains(Ts: float, poles: tuple[float, float] = (0.55, 0.65)) -> np.ndarray:
    """Per-axis state-feedback gains [kp, kd] placing the discrete closed-loop poles.

    The error e = x_ref - x of one axis of (2.29) evolves as e+ = (A - B K) e when the
    feed-forward equals the reference's mean acceleration over the sample.
    """
    A, B = double_integrator(Ts, dim=1)
    return np.asarray(place_poles(A, B, np.asarray(poles)).gain_matrix[0], dtype=float)


class DiscreteModel:
    """x_{k+1} = A x_k + B u_k, the ZOH double integrator (2.29), for the planar state."""

    def __init__(self, Ts: float) -> None:
        self.Ts = float(Ts)
        self.A, self.B = double_integrator(self.Ts, dim=2)

    def next(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        return self.A @ state + self.B @ control

    def rollout(self, state: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """States (len(controls) + 1, 4) starting at ``state``."""
        out = np.empty((len(controls) + 1, 4))
        out[0] = state
        for j, u in enumerate(controls):
            out[j + 1] = self.next(out[j], u)
        return out
