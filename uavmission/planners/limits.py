"""Control limits on the ZOH double integrator (2.29), shared by every planner.

Every control these return satisfies ‖u‖ ≤ a_max and keeps the next velocity within v_max
(by clipping and projection), a hair inside both limits (``LIMIT_SLACK``) so rounding in the
closed loop's checks never sees a violation.

- :func:`feasible_control`: the nearest feasible control to a desired one (clip, then
  project the next velocity onto the speed ball) — the baselines' tracking;
- :func:`project_control`: shrink a control along its ray until feasible (the MPC's first
  control after the solver; brakes along −v when the state is over speed);
- :func:`braking_control`: decelerate toward rest at up to a_max (every fallback).
"""

from __future__ import annotations

import math

import numpy as np

# The slack, the norm clip and the braking control live with the flight envelope, so every
# planner and the closed loop's guard use one definition.
from uavmission.core.envelope import LIMIT_SLACK, braking_control, clip_norm  # noqa: E402

__all__ = ["LIMIT_SLACK", "braking_control", "clip_norm", "feasible_control",
           "project_control"]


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


def project_control(u: np.ndarray, v: np.ndarray, a_max: float, v_max: float,
                    Ts: float) -> np.ndarray:
    """The control nearest along the ray to ``u`` with ‖u‖ ≤ a_max and ‖v + Ts u‖ ≤ v_max.

    u = 0 satisfies both when ‖v‖ ≤ v_max, so shrinking u toward 0 finds a feasible one.
    When the state itself is over speed, brake along −v.
    """
    u = np.where(np.isfinite(u), u, 0.0).astype(float)
    v = np.asarray(v, float)
    speed = float(np.linalg.norm(v))
    if speed > v_max:
        need = min(a_max, (speed - v_max) / Ts + 1e-12)
        return -need * (1.0 - LIMIT_SLACK) * v / speed
    n = float(np.linalg.norm(u))
    if n > a_max * (1.0 - LIMIT_SLACK):
        u = u * (a_max * (1.0 - LIMIT_SLACK) / n)
    vn = v + Ts * u
    if float(vn @ vn) > (v_max * (1.0 - LIMIT_SLACK)) ** 2:
        # Largest t in [0, 1] with ‖v + t Ts u‖ = v_max: a quadratic in t.
        a = Ts * Ts * float(u @ u)
        b = 2.0 * Ts * float(v @ u)
        c = float(v @ v) - (v_max * (1.0 - LIMIT_SLACK)) ** 2
        disc = max(b * b - 4.0 * a * c, 0.0)
        t = (-b + math.sqrt(disc)) / (2.0 * a) if a > 0 else 0.0
        u = u * min(max(t, 0.0), 1.0) * (1.0 - LIMIT_SLACK)
    return u
