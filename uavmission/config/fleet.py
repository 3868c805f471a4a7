"""The mission file's optional ``fleet`` section: several UAVs covering one map together.

A mission without ``fleet`` is a fleet of one (the mission's ``start``, ``vehicle`` and
``sensor``) and is planned exactly as before. With it, every vehicle has a ``name``, its
``start`` and optional overrides of the mission's vehicle limits, footprint radius and
altitude; the vehicles keep ``separation`` metres apart (horizontally, at every sample)
and share their plans every ``comms.period`` seconds, each message lost with probability
``comms.loss`` (seeded).

The checks that need only this section (names, the starts' separation) are validators of
:class:`Fleet`; those that need the rest of the mission (a start outside the area or in a
no-fly zone, a start faster than the vehicle's limit) are :func:`fleet_items`, called by
the mission's cross-checks. Every problem names its own field, one line each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from uavmission.config import limits as lim

if TYPE_CHECKING:
    from uavmission.config.model import Mission

_Coord = Annotated[float, Field(ge=-lim.MAX_COORDINATE, le=lim.MAX_COORDINATE)]
_Speed = Annotated[float, Field(ge=-lim.MAX_SPEED, le=lim.MAX_SPEED)]
NAME_PATTERN = r"^[A-Za-z0-9_-]{1,32}$"


def _fmt(x: float) -> str:
    return f"{x:.6g}"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True,
                              allow_inf_nan=False)


class FleetStart(_Strict):
    """A vehicle's initial state: position and velocity in the local frame."""

    position: tuple[_Coord, _Coord] = Field(description="Initial position [x, y] (m).")
    velocity: tuple[_Speed, _Speed] = Field((0.0, 0.0),
                                            description="Initial velocity [vx, vy] (m/s).")


class FleetVehicle(_Strict):
    """One vehicle of the fleet; a field left out takes the mission's value."""

    name: str = Field(pattern=NAME_PATTERN, description="Unique name (letters, digits, _ -; "
                      "it names the vehicle's rows, log topics and export files).")
    start: FleetStart
    max_speed: Annotated[float, Field(gt=0.0, le=lim.MAX_SPEED)] | None = Field(
        None, description="Overrides vehicle.max_speed (m/s).")
    max_accel: Annotated[float, Field(gt=0.0, le=lim.MAX_ACCEL)] | None = Field(
        None, description="Overrides vehicle.max_accel (m/s²).")
    altitude: Annotated[float, Field(gt=0.0, le=lim.MAX_ALTITUDE)] | None = Field(
        None, description="Overrides vehicle.altitude (m above home).")
    footprint_radius: Annotated[float, Field(ge=lim.MIN_FOOTPRINT_RADIUS,
                                             le=lim.MAX_COORDINATE)] | None = Field(
        None, description="Overrides sensor.footprint_radius (m).")


class Comms(_Strict):
    """How plans travel between vehicles."""

    period: Annotated[float, Field(gt=0.0, le=lim.MAX_DURATION)] = Field(
        0.1, description="Time between two plan messages of a vehicle (s); rounded to "
        "whole samples (at least one).")
    loss: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(
        0.0, description="Probability that one message is lost (0 ≤ loss < 1).")
    seed: Annotated[int, Field(ge=0, le=lim.MAX_SEED)] = Field(
        0, description="Seed of the losses.")


class Fleet(_Strict):
    """Several vehicles covering one map with a distributed MPC."""

    separation: Annotated[float, Field(ge=0.0, le=lim.MAX_COORDINATE)] = Field(
        2.0, description="Least horizontal distance between any two vehicles' true "
        "positions at every sample (m); simulate's planners keep √2 × the keep-in margin "
        "more between the vehicles' estimates.")
    coordination: Literal["gauss-seidel", "jacobi"] = Field(
        "gauss-seidel", description="gauss-seidel: the vehicles plan one after the other "
        "each sample, each seeing the plans just made; jacobi: all plan at once from the "
        "previous sample's plans.")
    comms: Comms = Field(default_factory=Comms)
    vehicles: list[FleetVehicle] = Field(min_length=1, max_length=lim.MAX_FLEET_VEHICLES,
                                         description="The vehicles, in priority order.")

    @model_validator(mode="after")
    def _names_and_starts(self) -> Fleet:
        from uavmission.config.model import FieldProblemError

        items: list[tuple[str, str]] = []
        seen: dict[str, int] = {}
        for i, v in enumerate(self.vehicles):
            if v.name in seen:
                items.append((f"vehicles[{i}].name", f"duplicate name {v.name!r} (also "
                              f"vehicles[{seen[v.name]}])"))
            else:
                seen[v.name] = i
        for j, b in enumerate(self.vehicles):
            for i in range(j):
                a = self.vehicles[i]
                d = math.dist(a.start.position, b.start.position)
                if d < self.separation:
                    items.append((f"vehicles[{j}].start.position", f"{_fmt(d)} m from "
                                  f"{a.name!r}'s start, closer than the separation "
                                  f"{_fmt(self.separation)} m"))
        if items:
            raise FieldProblemError(items)
        return self


def fleet_items(mission: Mission) -> list[tuple[str, str]]:
    """The problems of ``mission.fleet`` that need the rest of the mission.

    Parameters
    ----------
    mission : Mission
        A mission whose own fields passed their checks.

    Returns
    -------
    list of (str, str)
        (field path from the mission, message); empty when there is no fleet or no problem.
    """
    fleet = getattr(mission, "fleet", None)
    if fleet is None:
        return []
    items: list[tuple[str, str]] = []
    for i, v in enumerate(fleet.vehicles):
        where = f"fleet.vehicles[{i}].start"
        pos = np.asarray(v.start.position, float)
        text = f"start [{_fmt(pos[0])}, {_fmt(pos[1])}] of {v.name!r}"
        if mission.area is not None and not bool(mission.area.contains(pos[None, :])[0]):
            items.append((f"{where}.position", f"{text} is outside the area"))
        for z, zone in enumerate(mission.no_fly):
            if bool(zone.contains(pos[None, :])[0]):
                items.append((f"{where}.position",
                              f"{text} is inside no-fly zone {zone.label(z)!r}"))
        vmax = v.max_speed if v.max_speed is not None else mission.vehicle.max_speed
        speed = math.hypot(*v.start.velocity)
        if speed > vmax * (1 + 1e-12):
            items.append((f"{where}.velocity", f"initial speed {_fmt(speed)} m/s exceeds "
                          f"the vehicle's max_speed {_fmt(vmax)} m/s"))
        alt = v.altitude if v.altitude is not None else mission.vehicle.altitude
        if not mission.vehicle.altitude_tolerance < alt:
            items.append((f"fleet.vehicles[{i}].altitude", f"must be above "
                          f"vehicle.altitude_tolerance ({_fmt(alt)} <= "
                          f"{_fmt(mission.vehicle.altitude_tolerance)} m)"))
    return items


@dataclass(frozen=True)
class FleetMember:
    """One vehicle of a mission's fleet with every value resolved (SI units).

    Parameters
    ----------
    name : str
        The vehicle's name (``uav`` for the fleet of one of a mission without ``fleet``).
    start : numpy.ndarray
        [x, y, vx, vy], shape (4,).
    max_speed, max_accel : float
        Limits (m/s, m/s²).
    radius : float
        Footprint radius (m).
    altitude : float
        Flight altitude above home (m).
    """

    name: str
    start: np.ndarray
    max_speed: float
    max_accel: float
    radius: float
    altitude: float

    @property
    def kind(self) -> tuple[float, float, float]:
        """What makes two vehicles the same type (one NLP each): limits and radius."""
        return (self.max_speed, self.max_accel, self.radius)


def fleet_members(mission: Mission) -> list[FleetMember]:
    """The mission's vehicles, resolved; one member (``uav``) without a ``fleet`` section.

    Parameters
    ----------
    mission : Mission
        A validated mission.

    Returns
    -------
    list of FleetMember
    """
    veh, r = mission.vehicle, float(mission.sensor.footprint_radius)
    fleet = getattr(mission, "fleet", None)
    if fleet is None:
        return [FleetMember("uav", mission.start_state(), float(veh.max_speed),
                            float(veh.max_accel), r, float(veh.altitude))]

    def pick(value: float | None, default: float) -> float:
        return float(default if value is None else value)

    return [FleetMember(v.name, np.array([*v.start.position, *v.start.velocity], float),
                        pick(v.max_speed, veh.max_speed), pick(v.max_accel, veh.max_accel),
                        pick(v.footprint_radius, r), pick(v.altitude, veh.altitude))
            for v in fleet.vehicles]


__all__ = ["Comms", "Fleet", "FleetMember", "FleetStart", "FleetVehicle", "fleet_items",
           "fleet_members"]
