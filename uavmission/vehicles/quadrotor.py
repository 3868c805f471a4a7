"""The quadrotor (2.21)–(2.25) behind the PX4-like cascaded controller.

Rigid body with quaternion attitude, per-rotor thrust F = KΩ² and yaw moment, first-order
motor lag and rotor drag against the relative wind, integrated by RK4 at the rate-loop
step (≤ 4 ms).  The controller sees the *estimated* state (truth + navigation error) and
follows the :class:`~uavmission.vehicles.reference.Reference` of the planned path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.controllers.px4 import Px4Controller
from uavmission.errors import InputError, Problem
from uavmission.plants.airframe import Airframe, load_mission_airframe, max_horizontal_accel
from uavmission.plants.quadrotor import Quadrotor
from uavmission.vehicles.base import Disturbance, TrackingStats, VehicleSnapshot
from uavmission.vehicles.reference import Reference


def check_acceleration_limit(mission_file: str, a_max: float, airframe: Airframe,
                             max_vertical_accel: float) -> float:
    """(2.27): the planner's a_max must not exceed what the airframe can give horizontally.

    Parameters
    ----------
    mission_file : str
        Named in the error.
    a_max : float
        The mission's ``vehicle.max_accel`` (m/s²).
    airframe : Airframe
        The airframe flown.
    max_vertical_accel : float
        a_z^max kept for altitude control (m/s²).

    Returns
    -------
    float
        a_xy^max (m/s²).

    Raises
    ------
    InputError
        When a_max exceeds a_xy^max.
    """
    available = max_horizontal_accel(airframe, max_vertical_accel)
    if a_max > available:
        raise InputError(Problem(
            mission_file,
            f"max_accel {a_max:g} m/s² exceeds the {available:.3g} m/s² the airframe "
            f"{airframe.name!r} can give horizontally while keeping {max_vertical_accel:g} "
            f"m/s² for altitude (2.27): F_T^max/m = {airframe.max_thrust / airframe.mass:.3g}"
            " m/s²",
            "vehicle.max_accel",
        ))
    return available


class QuadrotorVehicle:
    """The quadrotor plant and its PX4-like controller, flown one planner sample at a time.

    Parameters
    ----------
    airframe : Airframe
        The airframe (mass, rotors, motors).
    controller : Px4Controller
        The cascaded inner loop.
    start : numpy.ndarray
        (4,) [x, y, vx, vy] at t = 0, in hover at ``altitude``.
    sample_time : float
        Planner Ts (s); an integer multiple of the controller's step.
    altitude : float
        Flight altitude (m).
    navigation : Disturbance
        Navigation error: the controller sees truth + error.
    max_horizontal_accel : float
        a_xy^max of the airframe (2.27).
    """

    kind = "quadrotor"
    ideal = False  # follows a reference through its controller

    def __init__(self, airframe: Airframe, controller: Px4Controller, start: np.ndarray,
                 sample_time: float, altitude: float, navigation: Disturbance,
                 max_horizontal_accel: float) -> None:
        self.Ts = float(sample_time)
        self.plant = Quadrotor(airframe)
        self.ctl = controller
        self.dt = self.ctl.dt
        ratio = self.Ts / self.dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise InputError(Problem("simulation", f"rate_hz ({1.0 / self.dt:g}) times the "
                                     f"sample time ({self.Ts:g} s) must be an integer",
                                     "simulation.rates.rate_hz"))
        self.substeps = int(round(ratio))
        x = self.plant.hover_state((float(start[0]), float(start[1]), altitude))
        x[3], x[4] = float(start[2]), float(start[3])
        self.x = x.tolist()
        self.n_motors = self.plant.n
        self.wind: Disturbance | None = None  # set by the caller: it is sampled every dt
        self.nav = navigation
        self.max_horizontal_accel = max_horizontal_accel
        self.stats = TrackingStats()
        self.last_cmd = list(self.x[13:])  # at rest in hover: the hover speeds

    @classmethod
    def from_settings(cls, sim: Any, start: np.ndarray, sample_time: float, altitude: float,
                      *, navigation: Disturbance, mission_path: Path,
                      max_accel: float, allow_any_airframe: bool = False, **unused: Any
                      ) -> QuadrotorVehicle:
        """The registry's factory: load the airframe, check (2.27), build the controller.

        Parameters
        ----------
        sim : Simulation
            The mission's simulation settings (airframe, gains, rates).
        start : numpy.ndarray
            (4,) start state.
        sample_time : float
            Ts (s).
        altitude : float
            Flight altitude (m).
        navigation : Disturbance
            Navigation error.
        mission_path : pathlib.Path
            The mission file (airframe paths are relative to it).
        max_accel : float
            The planner's a_max, checked against the airframe (2.27).
        allow_any_airframe : bool
            Accept an airframe file outside the mission's folder and the bundled ones.
        **unused
            The registry's other arguments, which this vehicle does not need.

        Returns
        -------
        QuadrotorVehicle
        """
        airframe = load_mission_airframe(sim, mission_path, allow_any=allow_any_airframe)
        available = check_acceleration_limit(str(mission_path), max_accel, airframe,
                                             sim.max_vertical_accel)
        controller = Px4Controller(airframe, sim.controller.to_gains(),
                                   sim.rates.to_loop_rates())
        return cls(airframe, controller, start, sample_time, altitude, navigation,
                   available)

    def state4(self) -> np.ndarray:
        """The true horizontal state [x, y, vx, vy].

        Returns
        -------
        numpy.ndarray
        """
        x = self.x
        return np.array([x[0], x[1], x[3], x[4]])

    def snapshot(self) -> VehicleSnapshot:
        """Altitude, attitude and rotors now.

        Returns
        -------
        VehicleSnapshot
        """
        x = self.x
        return VehicleSnapshot(x[2], (x[6], x[7], x[8], x[9]), list(self.last_cmd),
                               list(x[13:]), self.ctl.status.saturated)

    def advance(self, t0: float, reference: Reference | None, control: np.ndarray) -> None:
        """Fly one planner sample at the controller's rate, in the wind.

        Parameters
        ----------
        t0 : float
            Start of the sample (s).
        reference : Reference
            The path the controller follows.
        control : numpy.ndarray
            Unused: the controller follows ``reference``.
        """
        if reference is None or self.wind is None:
            raise ValueError("the quadrotor flies a reference, in a wind field set first")
        dt = self.dt
        x = self.x
        stats = self.stats
        cmd = self.last_cmd
        for j in range(self.substeps):
            t = t0 + j * dt
            e = self.nav.at(t)
            est = list(x)
            for i in range(3):
                est[i] += e[i]
                est[3 + i] += e[3 + i]
            cmd = self.ctl.update(est, reference.setpoint(t))
            w = self.wind.at(t)
            x = self.plant.step_list(x, cmd, dt, w[0], w[1], w[2])
            stats.ticks += 1
            if self.ctl.status.saturated:
                stats.sat_ticks += 1
            qx, qy = x[7], x[8]
            tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
            stats.max_tilt = max(stats.max_tilt, tilt)
            self.x = x
            stats.add(x, reference, t + dt, self.nav)
        self.last_cmd = cmd
