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
    new_t = retimed(t, pos, max_speed)
    vel = np.gradient(pos, new_t, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    vel *= np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))[:, None]
    acc = np.gradient(vel, new_t, axis=0)
    return Trajectory(t=new_t, states=np.hstack([pos, vel]), controls=acc)


def retimed(t: np.ndarray, positions: np.ndarray, max_speed: float) -> np.ndarray:
    """Times of ``positions`` with every interval stretched (never shrunk) so that no
    interval needs more than ``max_speed``.

    Parameters
    ----------
    t : numpy.ndarray
        (n,) increasing times (s).
    positions : numpy.ndarray
        (n, 2) positions (m).
    max_speed : float
        The speed limit (m/s).

    Returns
    -------
    numpy.ndarray
        (n,) times, starting at ``t[0]``.
    """
    dist = np.linalg.norm(np.diff(np.asarray(positions, float), axis=0), axis=1)
    steps = np.maximum(np.diff(np.asarray(t, float)), dist / max_speed)
    return float(t[0]) + np.concatenate([[0.0], np.cumsum(steps)])


def retime_reference(traj: Trajectory, max_speed: float) -> tuple[Trajectory, float]:
    """A simulate run's planned reference re-timed within ``max_speed``.

    The reference restarts from the estimate at every new plan (each slice of
    ``waypoint-slice``, each sample of ``setpoint``), so it can jump by the tracking
    error between two samples; flown on time, such a jump would need more than v_max.
    The interval is stretched instead; the positions are the planned ones.  A reference
    whose own planned speed exceeds the limit is returned unchanged, for the export's
    speed check to refuse.

    Parameters
    ----------
    traj : Trajectory
        The reference (times, positions, velocities).
    max_speed : float
        The speed limit (m/s).

    Returns
    -------
    tuple of (Trajectory, float)
        The re-timed reference and the time added (s).
    """
    t = np.asarray(traj.t, dtype=float)
    vel = np.asarray(traj.velocities, dtype=float)
    speed = np.linalg.norm(vel, axis=1)
    if np.any(speed > max_speed * (1.0 + 1e-6)):
        # planned faster than the limit: not a restart's jump; the speed check refuses it
        return traj, 0.0
    new_t = retimed(t, traj.positions, max_speed * (1.0 - 1e-9))
    added = float((new_t[-1] - new_t[0]) - (t[-1] - t[0]))
    if added <= 0.0:
        return traj, 0.0
    return Trajectory(t=new_t, states=np.hstack([traj.positions, vel]),
                      controls=np.asarray(traj.controls, dtype=float),
                      coverage=traj.coverage), added
