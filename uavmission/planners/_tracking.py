"""Shared pieces of the baseline planners: limits, braking, tracking on the ZOH model.

Every control these helpers return satisfies ‖u‖ ≤ a_max and keeps the next velocity
within v_max on the discrete double integrator (2.29), by construction (clipping and a
projection), so a planner built on them is dynamically feasible on every row.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import place_poles

from uavmission.core.discretise import double_integrator

# Controls and speeds are kept this fraction inside the limits, so floating-point rounding
# in the closed loop's checks can never see a violation.
LIMIT_SLACK = 1e-9


def clip_norm(vec: np.ndarray, limit: float) -> np.ndarray:
    """``vec`` scaled down to norm ``limit`` when longer (unchanged otherwise)."""
    n = float(np.hypot(vec[0], vec[1]))
    return vec if n <= limit else vec * (limit / n)


def feasible_control(
    velocity: np.ndarray, desired: np.ndarray, max_speed: float, max_accel: float, Ts: float
) -> np.ndarray:
    """The control nearest to ``desired`` within ‖u‖ ≤ a_max and ‖v + Ts u‖ ≤ v_max.

    First clip the acceleration, then project the next velocity onto the speed ball.  The
    projection is non-expansive and the current velocity already lies in the ball, so the
    projected control is no longer than the clipped one: both limits hold together.
    """
    a_lim = max_accel * (1.0 - LIMIT_SLACK)
    v_lim = max_speed * (1.0 - LIMIT_SLACK)
    v = clip_norm(np.asarray(velocity, dtype=float), v_lim)
    u = clip_norm(np.asarray(desired, dtype=float), a_lim)
    v_next = clip_norm(v + Ts * u, v_lim)
    return clip_norm((v_next - np.asarray(velocity, dtype=float)) / Ts, a_lim)


def braking_control(velocity: np.ndarray, max_accel: float, Ts: float) -> np.ndarray:
    """Decelerate toward rest at up to a_max (reaches v = 0 exactly when within reach)."""
    return clip_norm(-np.asarray(velocity, dtype=float) / Ts, max_accel * (1.0 - LIMIT_SLACK))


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
