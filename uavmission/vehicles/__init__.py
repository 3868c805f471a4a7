"""Vehicles the closed loop flies, behind :class:`~uavmission.vehicles.base.Vehicle`.

:data:`VEHICLES` maps the mission's ``simulation.plant`` value to the vehicle's factory
(``from_settings(sim, start, sample_time, altitude, *, navigation, mission_path,
max_accel)``; the caller then sets its ``wind``, sampled every ``vehicle.dt``).
Adding a vehicle is one module and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from uavmission.vehicles.base import TrackingStats, Vehicle, VehicleSnapshot
from uavmission.vehicles.double_integrator import DoubleIntegratorVehicle
from uavmission.vehicles.quadrotor import QuadrotorVehicle
from uavmission.vehicles.reference import Reference

VEHICLES: dict[str, Callable[..., Any]] = {
    "double-integrator": DoubleIntegratorVehicle.from_settings,
    "quadrotor": QuadrotorVehicle.from_settings,
}

__all__ = ["VEHICLES", "DoubleIntegratorVehicle", "QuadrotorVehicle", "Reference",
           "TrackingStats", "Vehicle", "VehicleSnapshot"]
