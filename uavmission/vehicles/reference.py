"""The reference a vehicle's controller follows: the planned double-integrator motion.

A path is a run of planner samples from ``t0``, Ts apart: sample i holds (p_i, v_i) and
the acceleration a_i kept over it (ZOH, (2.29)).  Between samples the reference is the
planned motion p_i + v_i τ + a_i τ²/2, v_i + a_i τ — not a staircase of 10 Hz setpoints
under the 50 Hz position loop.  Before ``t0`` the first sample and after the last one its
motion are extrapolated.  The acceleration sent as feed-forward is
:class:`~uavmission.controllers.px4.FeedForward`'s (planned acceleration ``lead`` s
ahead, D-term and rotor-drag compensation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from uavmission.controllers.px4 import FeedForward, Px4Gains, Setpoint


class Reference:
    """The planned path as controller setpoints.

    Parameters
    ----------
    z : float
        Flight altitude of the reference (m).
    Ts : float
        Planner sample time (s).
    feed_forward : FeedForward, optional
        What the offboard node adds to the planned acceleration (default: nothing).
    gains : Px4Gains, optional
        The controller's gains (the D-term compensation reads them).
    """

    def __init__(self, z: float, Ts: float, feed_forward: FeedForward | None = None,
                 gains: Px4Gains | None = None) -> None:
        self.z = z
        self.Ts = Ts
        self.ff = feed_forward or FeedForward()
        self.gains = gains or Px4Gains()
        self.feed_forward = True
        self.set(0.0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))

    def set(self, t0: float, p0: Sequence[float], v0: Sequence[float], a: Sequence[float],
            feed_forward: bool = True) -> None:
        """One sample: the motion from (p0, v0) under the constant acceleration ``a``.

        Parameters
        ----------
        t0 : float
            Time of the sample (s).
        p0, v0, a : sequence of float
            (2,) position, velocity and acceleration.
        feed_forward : bool
            False: position-only setpoints.
        """
        self.set_path(t0, [(p0[0], p0[1], v0[0], v0[1])], [a], feed_forward)

    def set_path(self, t0: float, states: Sequence[Sequence[float]],
                 controls: Sequence[Sequence[float]], feed_forward: bool = True) -> None:
        """Samples (n, 4) [x, y, vx, vy] and their accelerations (n, 2) from ``t0``.

        Parameters
        ----------
        t0 : float
            Time of the first sample (s).
        states : sequence
            (n, 4) planned states.
        controls : sequence
            (n, 2) accelerations held over each sample.
        feed_forward : bool
            False: position-only setpoints.
        """
        self.t0 = t0
        self.samples = [(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(a[0]),
                         float(a[1])) for x, a in zip(states, controls, strict=False)]
        self.feed_forward = feed_forward

    def _sample(self, t: float) -> tuple[tuple, float]:
        i = int(math.floor((t - self.t0) / self.Ts + 1e-9))
        i = min(max(i, 0), len(self.samples) - 1)
        return self.samples[i], t - (self.t0 + i * self.Ts)

    def at(self, t: float) -> tuple[tuple, tuple, tuple]:
        """Position, velocity and acceleration of the reference at ``t``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        tuple
            ((x, y, z), (vx, vy, vz), (ax, ay, az)).
        """
        (x, y, vx, vy, ax, ay), tau = self._sample(t)
        px = x + vx * tau + 0.5 * ax * tau * tau
        py = y + vy * tau + 0.5 * ay * tau * tau
        return (px, py, self.z), (vx + ax * tau, vy + ay * tau, 0.0), (ax, ay, 0.0)

    def setpoint(self, t: float) -> Setpoint:
        """The controller's setpoint at ``t`` (with feed-forward unless switched off).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        Setpoint
        """
        p, v, _ = self.at(t)
        if not self.feed_forward:
            return Setpoint(p)
        (*_, ax, ay), _ = self._sample(t + self.ff.lead)
        return Setpoint(p, v, self.ff.acceleration(self.gains, (ax, ay, 0.0), v))
