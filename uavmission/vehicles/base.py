"""The vehicle interface: what the closed loop flies.

A vehicle holds its true state, flies one planner sample at a time toward a
:class:`~uavmission.vehicles.reference.Reference` (or, for the ideal double integrator,
under the planned acceleration itself), and reports what the logs show of it.  Wind and
the navigation error it flies with are given when it is built (the wind, sampled every
``dt``, right after: its attribute ``wind``); it keeps the horizontal
and vertical tracking error against the reference as it flies.

Adding a vehicle is one module with a class that satisfies :class:`Vehicle` and a
``from_settings`` factory, and one entry in :data:`uavmission.vehicles.VEHICLES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from uavmission.vehicles.reference import Reference


class Disturbance(Protocol):
    """A time series sampled by ``at(t)`` (wind velocity, navigation error)."""

    def at(self, t: float) -> list[float]:
        """The value at time ``t``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        list of float
        """


@dataclass(frozen=True)
class VehicleSnapshot:
    """What the logs show of the vehicle at one planner sample.

    Parameters
    ----------
    z : float
        True altitude (m).
    q : tuple of float
        Attitude quaternion (w, x, y, z).
    commands : list of float
        Rotor-speed commands in force (rad/s); empty for a model without rotors.
    speeds : list of float
        Rotor speeds (rad/s).
    saturated : bool
        Whether the allocation saturated at the last update.
    """

    z: float
    q: tuple[float, float, float, float]
    commands: list[float]
    speeds: list[float]
    saturated: bool


@dataclass
class TrackingStats:
    """Running tracking errors against the reference (true and estimated position).

    Parameters
    ----------
    err_sq, err_max : float
        Sum of squares and maximum of the true horizontal error (m², m).
    n : int
        Samples accumulated.
    z_err_sq, z_err_max : float
        The same for the altitude error.
    est_err_sq, est_err_max : float
        The same for the estimate's horizontal error (the controller's own view).
    ticks, sat_ticks : int
        Controller updates, and those with a saturated allocation.
    max_tilt : float
        Largest tilt seen (rad).
    extra : dict
        Vehicle-specific figures.
    """

    err_sq: float = 0.0
    err_max: float = 0.0
    n: int = 0
    z_err_sq: float = 0.0
    z_err_max: float = 0.0
    est_err_sq: float = 0.0
    est_err_max: float = 0.0
    ticks: int = 0
    sat_ticks: int = 0
    max_tilt: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def add(self, x: list[float], ref: Reference, t: float, nav: Disturbance) -> None:
        """Accumulate the errors of state ``x`` against ``ref`` at ``t``.

        Parameters
        ----------
        x : list of float
            The 13-element state [p, v, q, ω] (rotor speeds may follow).
        ref : Reference
            The reference flown.
        t : float
            Time (s).
        nav : Disturbance
            The navigation error (the estimate is x + error).
        """
        p, _, _ = ref.at(t)
        e = math.hypot(x[0] - p[0], x[1] - p[1])
        self.err_sq += e * e
        self.n += 1
        self.err_max = max(self.err_max, e)
        n = nav.at(t)
        e = math.hypot(x[0] + n[0] - p[0], x[1] + n[1] - p[1])
        self.est_err_sq += e * e
        self.est_err_max = max(self.est_err_max, e)
        dz = abs(x[2] - p[2])
        self.z_err_sq += dz * dz
        self.z_err_max = max(self.z_err_max, dz)

    def figures(self) -> dict[str, Any]:
        """The summary's tracking figures.

        Returns
        -------
        dict
            tracking_error_m, control_error_m, altitude_error_m ({rms, max}),
            max_tilt_deg and motor_saturation_fraction.
        """
        def rms(total: float) -> float:
            return math.sqrt(total / self.n) if self.n else 0.0

        return {
            "tracking_error_m": {"rms": rms(self.err_sq), "max": self.err_max},
            # against the estimate: what the controller achieved in its own frame
            "control_error_m": {"rms": rms(self.est_err_sq), "max": self.est_err_max},
            "altitude_error_m": {"rms": rms(self.z_err_sq), "max": self.z_err_max},
            "max_tilt_deg": math.degrees(self.max_tilt),
            "motor_saturation_fraction": (self.sat_ticks / self.ticks) if self.ticks else 0.0,
        }


class Vehicle(Protocol):
    """A vehicle the closed loop flies, one planner sample Ts at a time."""

    kind: str
    dt: float  # integration step (s)
    n_motors: int
    max_horizontal_accel: float | None  # what the airframe can give (2.27); None: ideal
    ideal: bool  # True: applies the planned acceleration exactly (no controller)
    stats: TrackingStats
    wind: Disturbance | None  # the wind it flies in, sampled every ``dt``; set before flying

    def state4(self) -> np.ndarray:
        """The true horizontal state.

        Returns
        -------
        numpy.ndarray
            (4,) [x, y, vx, vy].
        """

    def snapshot(self) -> VehicleSnapshot:
        """Altitude, attitude and motors now.

        Returns
        -------
        VehicleSnapshot
        """

    def advance(self, t0: float, reference: Reference | None, control: np.ndarray) -> None:
        """Fly from ``t0`` to ``t0 + Ts``.

        Parameters
        ----------
        t0 : float
            Start of the sample (s).
        reference : Reference or None
            The path the controller follows (None: apply ``control`` as is).
        control : numpy.ndarray
            (2,) the planned acceleration over the sample (what an ideal model applies).
        """
