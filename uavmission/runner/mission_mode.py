"""A mission file flown the way PX4's mission mode flies it (a model, not a port).

PX4 (``FlightTaskAuto`` + ``PositionSmoothing``, see docs/exports.md) turns the
navigator's triplet — previous, current and next waypoint — into a jerk-limited
trajectory setpoint (position, velocity, acceleration) for the position controller:

* the waypoint counts as reached when the vehicle's estimated horizontal position is
  within its acceptance radius (the item's param2, else ``NAV_ACC_RAD``); the triplet
  then moves on one waypoint;
* the velocity target points from the trajectory's position to the current waypoint (to
  the L1 point on the previous→current line while the vehicle is turning onto it) with
  the largest speed from which it can still, within ``MPC_ACC_HOR`` and ``MPC_JERK_AUTO``,
  pass the current waypoint at the corner speed √(MPC_XY_TRAJ_P · a · R · tan(α/2)) and
  stop at the next one (``computeXYSpeedFromWaypoints`` over the triplet; α the angle at
  the waypoint, R its acceptance radius; 0 when the next waypoint lies inside R), capped
  by the leg's ``DO_CHANGE_SPEED`` (else ``MPC_XY_CRUISE``);
* the trajectory state follows that velocity target with acceleration ≤ MPC_ACC_HOR and
  jerk ≤ MPC_JERK_AUTO, and its time runs slower while the vehicle lags behind it
  (stopped at ``MPC_XY_ERR_MAX``).

The velocity follower here is a 2-D jerk-limited tracker (the acceleration steers toward
√(2 j |Δv|) along Δv, changing by at most j·h per step) where PX4 plans per-axis
time-synchronised jerk profiles (``VelocitySmoothing``); the setpoints are generated at
:data:`TRAJECTORY_HZ` from the estimate at each planner sample. After the last waypoint the
vehicle holds there (the end item — RTL, land — is not flown: coverage ends with the
mission).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.controllers.px4 import Setpoint
from uavmission.runner.pilots import Decision
from uavmission.runner.record import TargetStep

TRAJECTORY_HZ = 50.0  # PX4's trajectory generator runs with the position loop


@dataclass(frozen=True)
class Px4MissionParams:
    """PX4 parameters of mission mode (defaults: PX4's, see docs/exports.md).

    Parameters
    ----------
    acc_hor : float
        MPC_ACC_HOR (m/s²), default 3.
    jerk_auto : float
        MPC_JERK_AUTO (m/s³), default 4.
    xy_cruise : float
        MPC_XY_CRUISE (m/s), default 5: the speed of legs without a DO_CHANGE_SPEED.
    xy_vel_max : float
        MPC_XY_VEL_MAX (m/s), default 12: the cap on any cruise speed.
    nav_acc_rad : float
        NAV_ACC_RAD (m), default 10: the acceptance radius of items that give none.
    xy_traj_p : float
        MPC_XY_TRAJ_P, default 0.5: the share of MPC_ACC_HOR used in corners.
    xy_err_max : float
        MPC_XY_ERR_MAX (m), default 2: the lag at which the trajectory waits.
    """

    acc_hor: float = 3.0
    jerk_auto: float = 4.0
    xy_cruise: float = 5.0
    xy_vel_max: float = 12.0
    nav_acc_rad: float = 10.0
    xy_traj_p: float = 0.5
    xy_err_max: float = 2.0


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 1e-9 else np.zeros(2)


def max_speed_from_distance(jerk: float, accel: float, distance: float,
                            final_speed: float) -> float:
    """Largest speed that can still brake to ``final_speed`` within ``distance`` (PX4's
    ``computeMaxSpeedFromDistance``: a constant deceleration after a 2a/j delay).

    Parameters
    ----------
    jerk, accel : float
        Limits (m/s³, m/s²).
    distance : float
        Distance left (m).
    final_speed : float
        Speed to arrive with (m/s).

    Returns
    -------
    float
    """
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * distance - final_speed * final_speed
    return max(0.5 * (-b + math.sqrt(b * b - 4.0 * c)), final_speed)


def _corner_speed(start: np.ndarray, target: np.ndarray, nxt: np.ndarray, exit_speed: float,
                  cruise: float, radius: float, p: Px4MissionParams) -> float:
    """PX4's ``computeStartXYSpeedFromWaypoints`` for one leg."""
    d_next = float(np.hypot(*(target - nxt)))
    at_target = 0.0
    if d_next > 0.001 and d_next >= radius:
        cos_a = float(np.clip(_unit(target - start) @ _unit(target - nxt), -1.0, 1.0))
        alpha = min(max(math.acos(cos_a), 0.0), math.pi - 1e-6)
        turn = math.sqrt(p.xy_traj_p * p.acc_hor * radius * math.tan(alpha / 2.0))
        at_target = min(turn, exit_speed, cruise)
    d = float(np.hypot(*(start - target)))
    return min(cruise, max_speed_from_distance(p.jerk_auto, p.acc_hor, d, at_target))


class MissionReference:
    """The trajectory setpoints of mission mode, as the vehicle's controller reads them.

    Parameters
    ----------
    z : float
        Flight altitude (m).
    start : numpy.ndarray
        (2,) where the trajectory starts, at rest.
    """

    def __init__(self, z: float, start: np.ndarray) -> None:
        self.z = z
        self.t0 = 0.0
        self.h = 1.0 / TRAJECTORY_HZ
        self.samples = [np.array([start[0], start[1], 0.0, 0.0, 0.0, 0.0])]

    def at(self, t: float) -> tuple[tuple, tuple, tuple]:
        """Position, velocity and acceleration of the setpoint at ``t``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        tuple
            ((x, y, z), (vx, vy, vz), (ax, ay, az)).
        """
        i = int(math.floor((t - self.t0) / self.h + 1e-9))
        i = min(max(i, 0), len(self.samples) - 1)
        x, y, vx, vy, ax, ay = self.samples[i]
        tau = t - (self.t0 + i * self.h)
        if i == len(self.samples) - 1:
            tau = min(tau, self.h)
        return ((x + vx * tau + 0.5 * ax * tau * tau, y + vy * tau + 0.5 * ay * tau * tau,
                 self.z), (vx + ax * tau, vy + ay * tau, 0.0), (ax, ay, 0.0))

    def setpoint(self, t: float) -> Setpoint:
        """The position controller's setpoint (position, velocity, acceleration).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        Setpoint
        """
        p, v, a = self.at(t)
        return Setpoint(p, v, a)


class MissionPilot:
    """Flies waypoints the way PX4's mission mode does (see the module docstring).

    Parameters
    ----------
    waypoints : numpy.ndarray
        (n, 2) local ENU positions: the takeoff point (where the vehicle starts) then the
        waypoints.
    acceptance : numpy.ndarray
        (n,) acceptance radii (m); ≤ 0 uses ``params.nav_acc_rad``.
    speeds : numpy.ndarray
        (n,) cruise speed in force while flying to each waypoint (m/s); NaN uses
        ``params.xy_cruise``.
    altitude : float
        Flight altitude (m).
    sample_time : float
        Planner sample Ts (s).
    params : Px4MissionParams, optional
        PX4's parameters.
    """

    def __init__(self, waypoints: np.ndarray, acceptance: np.ndarray, speeds: np.ndarray,
                 altitude: float, sample_time: float,
                 params: Px4MissionParams | None = None) -> None:
        self.p = params or Px4MissionParams()
        self.wp = np.asarray(waypoints, dtype=float)
        acc = np.asarray(acceptance, dtype=float)
        self.radius = np.where(acc > 0, acc, self.p.nav_acc_rad)
        cruise = np.where(np.isfinite(speeds), speeds, self.p.xy_cruise)
        self.cruise = np.minimum(cruise, self.p.xy_vel_max)
        self.Ts = float(sample_time)
        self.reference = MissionReference(altitude, self.wp[0])
        self.current = 1  # the waypoint flown to
        self.prev = self.wp[0].copy()
        self.state = np.array([*self.wp[0], 0.0, 0.0, 0.0, 0.0])  # p, v, a
        self.max_speed_previous = 0.0
        self.reached_at: list[float] = []  # time each waypoint was reached

    @property
    def finished(self) -> bool:
        """Every waypoint reached."""
        return self.current >= len(self.wp)

    def _triplet(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, bool]:
        if self.finished:
            last = self.wp[-1]
            return last, last, last, 0.0, float(self.cruise[-1]), True
        i = self.current
        nxt = self.wp[i + 1] if i + 1 < len(self.wp) else self.wp[i]
        return self.prev, self.wp[i], nxt, float(self.radius[i]), float(self.cruise[i]), \
            i + 1 >= len(self.wp)

    def _velocity_target(self) -> np.ndarray:
        prev, target, nxt, radius, cruise, single = self._triplet()
        pos, vel = self.state[:2], self.state[2:4]
        to_target = target - pos
        turning = (not single and float(np.hypot(*vel)) > 0.2
                   and float(_unit(vel) @ _unit(to_target)) < 0.98
                   and float(np.hypot(*to_target)) > radius)
        crossing = target
        if turning:  # PX4's L1 point on the previous -> current line
            leg = target - prev
            length = float(np.hypot(*leg))
            u = leg / length if length > 1e-9 else np.zeros(2)
            along = float((pos - prev) @ u)
            if along < length:
                closest = prev + u * along
                cross = float(np.hypot(*(closest - pos)))
                l1 = max(radius, 5.0)
                crossing = closest + (math.sqrt(l1 * l1 - cross * cross) if l1 > cross
                                      else 0.0) * u
        # computeXYSpeedFromWaypoints over [position, target, next]
        exit_speed = _corner_speed(target, nxt, nxt, 0.0, cruise, radius, self.p)
        speed = _corner_speed(pos, target, nxt, exit_speed, cruise, radius, self.p)
        if not single and turning:
            speed = min(self.max_speed_previous, speed)
        else:
            self.max_speed_previous = speed
        return _unit(crossing - pos) * speed

    def _integrate(self, drone: np.ndarray, h: float) -> None:
        p, j, amax = self.p, self.p.jerk_auto, self.p.acc_hor
        pos, vel, acc = self.state[:2], self.state[2:4], self.state[4:]
        lag = pos - drone
        stretch = 1.0
        if p.xy_err_max > 0 and float(lag @ vel) >= 0:
            stretch = 1.0 - min(max(float(np.hypot(*lag)) / p.xy_err_max, 0.0), 1.0)
        dt = h * stretch
        v_sp = self._velocity_target()
        dv = v_sp - vel
        a_des = _unit(dv) * min(amax, math.sqrt(2.0 * j * float(np.hypot(*dv))))
        da = a_des - acc
        n = float(np.hypot(*da))
        if n > j * h:
            da *= j * h / n
        acc = acc + da
        new_vel = vel + acc * dt
        pos = pos + 0.5 * (vel + new_vel) * dt
        self.state = np.concatenate([pos, new_vel, acc])

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """Advance the navigator from the estimate and generate the sample's setpoints.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state (unused: the autopilot knows its estimate).
        estimate : numpy.ndarray
            (4,) estimated state.
        target : TargetStep or None
            Unused.

        Returns
        -------
        Decision
            The mean setpoint acceleration over the sample (what an ideal vehicle
            applies).
        """
        if not self.finished:
            i = self.current
            if float(np.hypot(*(estimate[:2] - self.wp[i]))) <= self.radius[i]:
                self.prev = self.wp[i].copy()
                self.current += 1
                self.reached_at.append(t)
        h = self.reference.h
        n = max(1, int(round(self.Ts / h)))
        samples = []
        for m in range(n):
            samples.append(self.state.copy())
            self._integrate(estimate[:2] + estimate[2:] * (m * h), h)
        samples.append(self.state.copy())
        self.reference.t0 = t
        self.reference.samples = samples
        return Decision((samples[-1][2:4] - samples[0][2:4]) / self.Ts)
