"""A sweep reference inside one map component: an outward spiral the vehicle can fly.

Inside a component whose spread is a few footprints, the coverage MPC on its own flies
wide loops at full speed (at v_max = 4 m/s and a_max = 4 m/s² its tightest turn has radius
v²/a = 4 m, wider than a σ = 1.4 m component's 2σ), overshoots, and spends its time on the
thin edge. A spiral from the component's centre outward, lane spacing below 2r, covers
the densest ground first; flown with the speed profile below it never asks for more than
the limits.

The spiral is Archimedean in the component's whitened frame, ρ(θ) = ρ₀ + b θ / 2π with b
the lane spacing over the component's largest σ, mapped back by the covariance's square
root (so an elongated component gets an elongated spiral, lanes never wider than the
spacing). It ends one full turn past the lane that reaches the given Mahalanobis radius
(where the component's density falls to the route's level), so the ground out to that
radius is covered. Along it, sampled every ``ds`` metres, the speed is

    v(s) ≤ min(v_max, √(a_lat / κ(s))),   a_lat = ``lateral_fraction`` · a_max,

κ the path's curvature, then limited by a forward and a backward pass to a tangential
acceleration a_t = √(a_max² − a_lat²) (so the total acceleration is within a_max). The
start speed is the vehicle's (or lower if the first turn needs it: the backward pass).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Share of a_max a sweep's turns may use; the rest, √(1 − f²) a_max, is left for speeding
# up and braking along the path, so the total stays within a_max.
LATERAL_FRACTION = 0.8


@dataclass(frozen=True)
class SweepPath:
    """A time-parametrised path: points, arc length, speed and time at each point.

    Parameters
    ----------
    xy : numpy.ndarray
        Points (M, 2) (m).
    s : numpy.ndarray
        Arc length at each point (M,) (m).
    v : numpy.ndarray
        Speed at each point (M,) (m/s).
    t : numpy.ndarray
        Time at each point from the start (M,) (s).
    """

    xy: np.ndarray
    s: np.ndarray
    v: np.ndarray
    t: np.ndarray

    @property
    def duration(self) -> float:
        """Time to fly the whole path (s)."""
        return float(self.t[-1])

    def at_time(self, t: float) -> np.ndarray:
        """Point reached at time ``t`` (s) from the start (the end after it).

        Parameters
        ----------
        t : float
            Time from the start (s).

        Returns
        -------
        numpy.ndarray
            The point (2,).
        """
        tt = min(max(float(t), 0.0), self.duration)
        return np.array([np.interp(tt, self.t, self.xy[:, 0]),
                         np.interp(tt, self.t, self.xy[:, 1])])

    def progress(self, position: np.ndarray, s_from: float, window: float) -> float:
        """Arc length of the path's point nearest ``position`` among those between
        ``s_from`` and ``s_from + window`` (the vehicle only moves forward along it).

        Parameters
        ----------
        position : numpy.ndarray
            The vehicle's position (2,).
        s_from : float
            Arc length reached so far (m).
        window : float
            How far ahead to look (m).

        Returns
        -------
        float
            Arc length (m), at least ``s_from``.
        """
        lo = int(np.searchsorted(self.s, s_from, side="left"))
        hi = int(np.searchsorted(self.s, s_from + window, side="right"))
        lo = min(lo, len(self.s) - 1)
        hi = max(hi, lo + 1)
        d = np.hypot(*(self.xy[lo:hi] - np.asarray(position, float)[:2]).T)
        return max(float(s_from), float(self.s[lo + int(np.argmin(d))]))

    def time_at(self, s: float) -> float:
        """Time (s) at arc length ``s`` (m).

        Parameters
        ----------
        s : float
            Arc length (m).

        Returns
        -------
        float
        """
        return float(np.interp(s, self.s, self.t))


def speed_profile(xy: np.ndarray, max_speed: float, max_accel: float,
                  lateral_fraction: float = LATERAL_FRACTION, v_start: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length, speed and time along the points ``xy`` within v_max and a_max.

    Parameters
    ----------
    xy : numpy.ndarray
        Path points (M, 2), closely spaced (m).
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    lateral_fraction : float
        Share of a_max the turns may use (the rest, √(1 − f²) a_max, is tangential).
    v_start : float, optional
        Speed at the first point (m/s); the path's own limit there when None.

    Returns
    -------
    tuple of numpy.ndarray
        (s, v, t), each (M,).
    """
    p = np.asarray(xy, float)
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    # Curvature from the circle through each point and its neighbours (Menger).
    kappa = np.zeros(len(p))
    if len(p) >= 3:
        a, b, c = p[:-2], p[1:-1], p[2:]
        cross = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                       - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        den = seg[:-1] * seg[1:] * np.hypot(*(c - a).T)
        kappa[1:-1] = np.where(den > 0, 2.0 * cross / np.maximum(den, 1e-300), 0.0)
        kappa[0], kappa[-1] = kappa[1], kappa[-2]
    a_lat = lateral_fraction * max_accel
    a_t = math.sqrt(max(max_accel**2 - a_lat**2, 0.0))
    v = np.minimum(max_speed, np.sqrt(a_lat / np.maximum(kappa, 1e-12)))
    if v_start is not None:
        v[0] = min(v[0], max(float(v_start), 0.0))
    for i in range(1, len(v)):  # forward: speeding up within a_t
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * a_t * seg[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # backward: braking within a_t
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * a_t * seg[i]))
    vm = 0.5 * (v[1:] + v[:-1])
    dt = np.where(vm > 0, seg / np.maximum(vm, 1e-9), 0.0)
    return s, v, np.concatenate([[0.0], np.cumsum(dt)])


def spiral_sweep(centre: np.ndarray, cov: np.ndarray, spacing: float, end_radius: float,
                 heading: np.ndarray, max_speed: float, max_accel: float,
                 lateral_fraction: float = LATERAL_FRACTION, v_start: float | None = None,
                 ds: float = 0.05, approach_from: np.ndarray | None = None) -> SweepPath:
    """An outward spiral over a Gaussian component, timed within v_max and a_max.

    Parameters
    ----------
    centre : numpy.ndarray
        The component's mean (2,) (m).
    cov : numpy.ndarray
        Its covariance (2, 2) (m²).
    spacing : float
        Largest distance between neighbouring lanes (m), e.g. 1.8 r.
    end_radius : float
        Mahalanobis radius where the spiral ends (dimensionless, e.g. 2 for 2σ).
    heading : numpy.ndarray
        The vehicle's velocity (2,): the spiral turns the way that starts along it.
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    lateral_fraction : float
        Share of a_max the turns may use.
    v_start : float, optional
        Speed at the start (m/s).
    ds : float
        Spacing of the path's points (m).
    approach_from : numpy.ndarray, optional
        A position (2,) the path starts from, flying straight to the spiral's start
        (the speed profile then brakes along it to what the first lane allows).

    Returns
    -------
    SweepPath
    """
    c = np.asarray(centre, float)
    vals, vecs = np.linalg.eigh(np.asarray(cov, float))
    root = vecs @ np.diag(np.sqrt(np.maximum(vals, 1e-12))) @ vecs.T  # Σ^½
    sig_max = float(np.sqrt(np.max(vals)))
    b = spacing / sig_max  # lane spacing in the whitened frame
    rho0 = 0.5 * b
    h = np.asarray(heading, float)
    if float(np.hypot(*h)) < 1e-6:
        h = np.array([1.0, 0.0])
    # Start on the lane's first ring, at the angle whose tangent (counter-clockwise)
    # points along the heading in the whitened frame.
    hw = np.linalg.solve(root, h)
    sign = 1.0
    theta0 = math.atan2(hw[1], hw[0]) - sign * 0.5 * math.pi
    # Lanes at ρ₀, ρ₀ + b, ...: a lane covers ± b/2 (≈ r) around it, so the ground out to
    # end_radius is covered once a full turn has been flown past end_radius − b/2.
    turns = max((float(end_radius) - 0.5 * b - rho0) / b, 0.0) + 1.0
    rho_end = rho0 + b * turns
    # Dense enough in θ that consecutive physical points are ≈ ds apart at the rim.
    n = max(16, int(math.ceil(2.0 * math.pi * turns * rho_end * sig_max / ds)) + 1)
    th = np.linspace(0.0, 2.0 * math.pi * turns, n)
    rho = rho0 + b * th / (2.0 * math.pi)
    ang = theta0 + sign * th
    w = np.stack([rho * np.cos(ang), rho * np.sin(ang)], axis=1)
    xy = c + w @ root.T
    if approach_from is not None:
        a0 = np.asarray(approach_from, float)[:2]
        n_a = int(math.ceil(float(np.hypot(*(xy[0] - a0))) / ds))
        if n_a > 0:
            lead = a0 + np.linspace(0.0, 1.0, n_a, endpoint=False)[:, None] * (xy[0] - a0)
            xy = np.vstack([lead, xy])
    s, v, t = speed_profile(xy, max_speed, max_accel, lateral_fraction, v_start)
    return SweepPath(xy, s, v, t)


__all__ = ["LATERAL_FRACTION", "SweepPath", "speed_profile", "spiral_sweep"]
