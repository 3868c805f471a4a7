"""Mission files: the pydantic model and the safe YAML loader."""

from uavmission.config.loader import LoadedMission, load_mission, load_mission_text
from uavmission.config.model import (
    Area,
    Box,
    MapComponent,
    Mission,
    NoFlyZone,
    Origin,
    Sensor,
    Start,
    UncertaintyMap,
    Vehicle,
)

__all__ = [
    "Area",
    "Box",
    "LoadedMission",
    "MapComponent",
    "Mission",
    "NoFlyZone",
    "Origin",
    "Sensor",
    "Start",
    "UncertaintyMap",
    "Vehicle",
    "load_mission",
    "load_mission_text",
]
