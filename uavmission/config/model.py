"""The mission file's data model (pydantic v2, unknown keys forbidden, SI units).

Field names here are the contract every other package codes against.
Cross-field checks (SPD covariances, start inside the area, ...) live in
validators on these models.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat

from uavmission.config.planner import PlannerSettings


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


Vec2 = tuple[float, float]


class Vehicle(_Strict):
    max_speed: PositiveFloat = Field(description="Horizontal speed limit v_max (m/s).")
    max_accel: PositiveFloat = Field(description="Horizontal acceleration limit a_max (m/s²).")
    altitude: PositiveFloat = Field(10.0, description="Flight altitude above home (m).")


class Sensor(_Strict):
    footprint_radius: PositiveFloat = Field(description="Radius r of the sensor disc (m). (2.3)")


class Start(_Strict):
    position: Vec2 = Field(description="Initial horizontal position [x, y] (m, local ENU).")
    velocity: Vec2 = Field((0.0, 0.0), description="Initial velocity [vx, vy] (m/s).")


class Box(_Strict):
    min: Vec2 = Field(description="Lower-left corner [x, y] (m).")
    max: Vec2 = Field(description="Upper-right corner [x, y] (m).")


class Area(_Strict):
    """The region the UAV must stay inside: exactly one of ``box`` or ``polygon``."""

    box: Box | None = None
    polygon: list[Vec2] | None = Field(
        None, description="Vertices [[x, y], ...] (m), convex for the MPC, ≥ 3."
    )


class NoFlyZone(_Strict):
    """A region never to enter: a circle (``center`` + ``radius``) or a ``polygon``."""

    name: str | None = None
    center: Vec2 | None = Field(None, description="Circle centre [x, y] (m).")
    radius: PositiveFloat | None = Field(None, description="Circle radius (m).")
    polygon: list[Vec2] | None = Field(None, description="Vertices [[x, y], ...] (m).")


class MapComponent(_Strict):
    """One Gaussian component of the uncertainty map (2.1)."""

    weight: PositiveFloat = Field(description="Weight w_i (> 0; normalised to sum 1).")
    mean: Vec2 = Field(description="Mean μ_i [x, y] (m).")
    covariance: tuple[Vec2, Vec2] | None = Field(
        None, description="Covariance Σ_i [[sxx, sxy], [sxy, syy]] (m²), symmetric PD."
    )
    sigma: Vec2 | None = Field(
        None, description="Standard deviations [sx, sy] along the rotated axes (m)."
    )
    angle_deg: float = Field(0.0, description="Rotation of the sigma axes from +x (degrees).")


class UncertaintyMap(_Strict):
    components: list[MapComponent] = Field(min_length=1)
    cell_size: PositiveFloat | None = Field(
        None,
        description="Grid cell of the coverage metric H_k (2.20) (m); default r/10.",
    )


class Origin(_Strict):
    lat: float = Field(description="Latitude of the local frame's origin (deg, WGS84).")
    lon: float = Field(description="Longitude of the local frame's origin (deg, WGS84).")
    alt: float = Field(0.0, description="Altitude of home above mean sea level (m).")


class Mission(_Strict):
    name: str
    description: str = ""
    vehicle: Vehicle
    sensor: Sensor
    start: Start
    area: Area | None = None
    no_fly: list[NoFlyZone] = Field(default_factory=list)
    map: UncertaintyMap
    planner: PlannerSettings = Field(default_factory=PlannerSettings)
    origin: Origin | None = None
    target: dict | None = Field(None, description="Reserved for search-and-track.")
