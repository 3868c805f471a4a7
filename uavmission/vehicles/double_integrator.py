"""The ideal vehicle: the planner's own ZOH double integrator (2.26)/(2.29).

It applies the planned acceleration exactly, so it flies what was planned; wind does not
act on it (only the navigation error, through the estimate the planner sees).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavmission.core.discretise import double_integrator
from uavmission.vehicles.base import Disturbance, TrackingStats, VehicleSnapshot
from uavmission.vehicles.reference import Reference


class DoubleIntegratorVehicle:
    """x⁺ = A x + B u (2.29), at the flight altitude, level.

    Parameters
    ----------
    start : numpy.ndarray
        (4,) [x, y, vx, vy] at t = 0.
    sample_time : float
        Ts (s).
    altitude : float
        Flight altitude (m).
    navigation : Disturbance
        Navigation error (for the tracking error against the estimate).
    """

    kind = "double-integrator"
    n_motors = 0
    max_horizontal_accel = None
    ideal = True  # applies the planned acceleration exactly

    def __init__(self, start: np.ndarray, sample_time: float, altitude: float,
                 navigation: Disturbance) -> None:
        self.Ts = self.dt = float(sample_time)
        self.A, self.B = double_integrator(self.Ts)
        s = start
        self.x = [float(s[0]), float(s[1]), altitude, float(s[2]), float(s[3]), 0.0,
                  1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.nav = navigation
        self.stats = TrackingStats()
        self.wind: Disturbance | None = None  # does not act on (2.26)

    @classmethod
    def from_settings(cls, sim: Any, start: np.ndarray, sample_time: float, altitude: float,
                      *, navigation: Disturbance, **unused: Any
                      ) -> DoubleIntegratorVehicle:
        """The registry's factory (the ``simulation`` settings are not needed).

        Parameters
        ----------
        sim : Simulation
            The mission's simulation settings.
        start : numpy.ndarray
            (4,) start state.
        sample_time : float
            Ts (s).
        altitude : float
            Flight altitude (m).
        navigation : Disturbance
            The navigation error.
        **unused
            The registry's other arguments, which this vehicle does not need.

        Returns
        -------
        DoubleIntegratorVehicle
        """
        return cls(start, sample_time, altitude, navigation)

    def state4(self) -> np.ndarray:
        """The true state [x, y, vx, vy].

        Returns
        -------
        numpy.ndarray
        """
        x = self.x
        return np.array([x[0], x[1], x[3], x[4]])

    def snapshot(self) -> VehicleSnapshot:
        """Level at the flight altitude, no rotors.

        Returns
        -------
        VehicleSnapshot
        """
        x = self.x
        return VehicleSnapshot(x[2], (x[6], x[7], x[8], x[9]), [], [], False)

    def advance(self, t0: float, reference: Reference | None, control: np.ndarray) -> None:
        """Apply ``control`` over one sample (exact ZOH, the planner's arithmetic).

        Parameters
        ----------
        t0 : float
            Start of the sample (s).
        reference : Reference or None
            The path flown (only for the tracking error).
        control : numpy.ndarray
            (2,) acceleration.
        """
        x = self.x
        nxt = self.A @ np.array([x[0], x[1], x[3], x[4]]) + self.B @ np.asarray(control)
        x[0], x[1], x[3], x[4] = (float(v) for v in nxt)
        if reference is not None:
            self.stats.add(x, reference, t0 + self.Ts, self.nav)
