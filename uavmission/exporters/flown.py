"""A flown path made into something an autopilot can be told to fly (pure numpy/scipy).

The flown (true) positions of a ``simulate`` run carry the controller's small tracking
wiggles and, in wind, stretches flown faster than the planned limit. Before they become
waypoints they are smoothed (Savitzky–Golay, :data:`SMOOTH_WINDOW_S` window, quadratic:
exact on straight and uniformly accelerated motion) and re-timed: each sample interval is
stretched, never shrunk, so that no interval needs more than ``max_speed``. The velocities
and accelerations are then the time derivatives of the smoothed, re-timed positions. What
remains unsafe — a smoothed path outside the area or in a no-fly zone — is refused by the
export's safety checks with the waypoint and the reason.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from uavmission.core.trajectory import Trajectory

SMOOTH_WINDOW_S = 1.0  # s: ten 0.1 s samples, longer than the inner loop's wiggles


def smooth_and_retime(traj: Trajectory, max_speed: float) -> Trajectory:
    """The flown path smoothed and re-timed within ``max_speed`` (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        Flown times and states (at least two samples, increasing times).
    max_speed : float
        The vehicle's speed limit (m/s).

    Returns
    -------
    Trajectory
        Same number of samples; times never earlier than the flown ones' spacing allows;
        no coverage.
    """
    t = np.asarray(traj.t, dtype=float)
    pos = np.asarray(traj.positions, dtype=float)
    dt = float(np.median(np.diff(t)))
    window = int(round(SMOOTH_WINDOW_S / dt)) | 1  # odd
    if len(pos) > window >= 3:
        pos = savgol_filter(pos, window, 2, axis=0, mode="interp")
        pos[0], pos[-1] = traj.positions[0], traj.positions[-1]  # keep the ends where flown
    dist = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    steps = np.maximum(np.diff(t), dist / max_speed)
    new_t = float(t[0]) + np.concatenate([[0.0], np.cumsum(steps)])
    vel = np.gradient(pos, new_t, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    vel *= np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))[:, None]
    acc = np.gradient(vel, new_t, axis=0)
    return Trajectory(t=new_t, states=np.hstack([pos, vel]), controls=acc)
