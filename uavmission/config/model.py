"""The mission file's data model (pydantic v2, unknown keys forbidden, SI units).

Field names here are the contract every other package codes against.
Cross-field checks (SPD covariances, start inside the area, ...) live in
validators on these models, so a mission built in Python is checked exactly like
one read from YAML (``uavmission.config.loader`` only adds file and line numbers).

A validator that wants its problem reported against a sub-field (say
``start.position`` from a check on the whole mission) raises :class:`FieldProblemError`;
the loader appends each item's ``field`` to the location pydantic reports.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from uavmission.config import limits as lim
from uavmission.config.fleet import Fleet, fleet_items
from uavmission.config.planner import PlannerSettings
from uavmission.config.simulation import Simulation
from uavmission.config.target import Target

if TYPE_CHECKING:
    from uavmission.core.mixture import GaussianMixture


class FieldProblemError(ValueError):
    """One or more problems found by a validator, each at a sub-field path.

    ``items`` is a list of ``(field, message)``; ``field`` is a dotted path relative to
    the model that raised (``""`` for the model itself), e.g. ``"start.position"``.
    """

    def __init__(self, items: list[tuple[str, str]]):
        self.items = list(items)
        super().__init__("; ".join(f"{f}: {m}" if f else m for f, m in self.items))


def _raise_if(items: list[tuple[str, str]]) -> None:
    if items:
        raise FieldProblemError(items)


class _Strict(BaseModel):
    # allow_inf_nan=False: every float field rejects nan and ±inf ("finite numbers").
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False
    )


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def bounded(lo: float | None, hi: float, unit: str, what: str, *, lo_open: bool = True) -> Any:
    """An AfterValidator refusing values outside (lo, hi] (or [lo, hi] with
    ``lo_open=False``; ``lo=None``: |x| ≤ hi), naming the value and the limit."""

    def check(x: float) -> float:
        u = f" {unit}" if unit else ""
        if lo is None:
            if abs(x) > hi:
                raise ValueError(f"{_fmt(x)}{u} is outside the {what} limit ±{_fmt(hi)}{u}")
            return x
        if x > hi:
            raise ValueError(f"{_fmt(x)}{u} exceeds the {what} limit of {_fmt(hi)}{u}")
        if (x <= lo) if lo_open else (x < lo):
            sign = ">" if lo_open else "≥"
            if lo == 0.0:  # plain positivity, worded as pydantic's own bound
                raise ValueError(f"must be {sign} 0, got {_fmt(x)}")
            raise ValueError(f"must be {sign} {_fmt(lo)}{u} ({what} limit), got {_fmt(x)}{u}")
        return x

    return AfterValidator(check)


# Range-limited numbers (uavmission.config.limits gives each limit's reason).
Coord = Annotated[float, bounded(None, lim.MAX_COORDINATE, "m", "coordinate")]
Length = Annotated[float, bounded(0.0, lim.MAX_COORDINATE, "m", "length")]
Velocity = Annotated[float, bounded(None, lim.MAX_SPEED, "m/s", "speed")]
Vec2 = tuple[Coord, Coord]
PositiveVec2 = tuple[Length, Length]
CovEntry = Annotated[float, bounded(None, lim.MAX_COORDINATE**2, "m²", "covariance entry")]
normalise_weights = lim.normalise_weights
scaled_sum = lim.scaled_sum


# ----------------------------------------------------------------------------- geometry checks
def _segments_cross(vertices: np.ndarray) -> bool:
    """True if two non-adjacent edges of the closed polygon touch or cross.

    Vectorised orientation test over every pair of edges (V is small: a field boundary).
    """
    v = np.asarray(vertices, dtype=float)
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)  # edge i: a[i] -> b[i]
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # first and last edges share vertex 0
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return False
    p1, p2, q1, q2 = a[i], b[i], a[j], b[j]

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    scale = max(float(np.ptp(v)), 1.0)
    eps = 1e-12 * scale * scale
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    proper = (d1 * d2 < -eps * eps) & (d3 * d4 < -eps * eps)

    def on_segment(p: np.ndarray, q: np.ndarray, r: np.ndarray, d: np.ndarray) -> np.ndarray:
        # r collinear with p-q and within its bounding box
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        inside = np.all((r >= lo - 1e-12 * scale) & (r <= hi + 1e-12 * scale), axis=1)
        return (np.abs(d) <= eps) & inside

    touch = (
        on_segment(q1, q2, p1, d1)
        | on_segment(q1, q2, p2, d2)
        | on_segment(p1, p2, q1, d3)
        | on_segment(p1, p2, q2, d4)
    )
    return bool(np.any(proper | touch))


def _rings_touch(a: np.ndarray, b: np.ndarray) -> bool:
    """True if an edge of the closed ring ``a`` touches or crosses an edge of ring ``b``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    p1, p2 = a[:, None, :], np.roll(a, -1, axis=0)[:, None, :]
    q1, q2 = b[None, :, :], np.roll(b, -1, axis=0)[None, :, :]

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    scale = max(float(np.ptp(np.vstack([a, b]))), 1.0)
    eps = 1e-12 * scale * scale
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on(p: np.ndarray, q: np.ndarray, r: np.ndarray, d: np.ndarray) -> np.ndarray:
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        inside = np.all((r >= lo - 1e-12 * scale) & (r <= hi + 1e-12 * scale), axis=-1)
        return (np.abs(d) <= eps) & inside

    shape = np.broadcast_shapes(d1.shape, d3.shape)
    P1, P2 = np.broadcast_to(p1, (*shape, 2)), np.broadcast_to(p2, (*shape, 2))
    Q1, Q2 = np.broadcast_to(q1, (*shape, 2)), np.broadcast_to(q2, (*shape, 2))
    touch = on(Q1, Q2, P1, d1) | on(Q1, Q2, P2, d2) | on(P1, P2, Q1, d3) | on(P1, P2, Q2, d4)
    return bool(np.any(proper | touch))


def _hole_problems(exterior: np.ndarray, holes: list[list[Vec2]]) -> list[tuple[str, str]]:
    """Problems of the area's holes: each a simple ring strictly inside the exterior,
    none touching, overlapping or containing another."""
    from uavmission.core import geometry

    items: list[tuple[str, str]] = []
    if len(holes) > lim.MAX_AREA_HOLES:
        return [("holes", f"{len(holes)} holes, more than the limit of {lim.MAX_AREA_HOLES}")]
    rings: list[np.ndarray | None] = []
    for h, hole in enumerate(holes):
        bad = _polygon_problems(hole, f"holes[{h}]", convex=False)
        if bad:
            items += bad
            rings.append(None)
            continue
        ring = np.asarray(hole, dtype=float)
        if not np.all(geometry.points_in_polygon(ring, exterior)) or _rings_touch(ring,
                                                                                  exterior):
            items.append((f"holes[{h}]", "hole is not inside the area (it crosses, touches "
                          "or lies outside the area's boundary)"))
            rings.append(None)
            continue
        rings.append(ring)
    for i, a in enumerate(rings):
        for j in range(i + 1, len(rings)):
            b = rings[j]
            if a is None or b is None:
                continue
            if (_rings_touch(a, b) or bool(geometry.points_in_polygon(a[:1], b)[0])
                    or bool(geometry.points_in_polygon(b[:1], a)[0])):
                items.append((f"holes[{j}]", f"hole overlaps, touches or contains hole {i} "
                              "(merge them into one ring)"))
    return items


def _polygon_problems(vertices: list[Vec2], field: str, *, convex: bool) -> list[tuple[str, str]]:
    """Problems of a polygon given as a vertex list: count, area, simplicity, convexity."""
    from uavmission.core import geometry

    if len(vertices) < 3:
        return [(field, f"a polygon needs at least 3 vertices, got {len(vertices)}")]
    if len(vertices) > lim.MAX_POLYGON_VERTICES:
        return [(field, f"{len(vertices)} vertices, more than the limit of "
                        f"{lim.MAX_POLYGON_VERTICES}")]
    v = np.asarray(vertices, dtype=float)
    repeated = np.hypot(*(np.roll(v, -1, axis=0) - v).T) <= 1e-12 * max(float(np.ptp(v)), 1.0)
    if np.any(repeated):
        k = int(np.argmax(repeated))  # vertex k+1 (cyclically) equals vertex k
        return [(f"{field}[{(k + 1) % len(v)}]", f"vertex repeats the one before it ({k})")]
    if _segments_cross(v):
        return [(field, "polygon edges cross or touch each other (self-intersecting)")]
    if abs(float(geometry.polygon_signed_area(v))) <= 1e-12 * max(float(np.ptp(v)), 1.0) ** 2:
        return [(field, "polygon has zero area (its vertices are collinear or repeated)")]
    if convex and not geometry.is_convex(geometry.ensure_ccw(v)):
        return [
            (
                field,
                "polygon must be convex (the MPC keeps the UAV inside it with linear constraints)",
            )
        ]
    return []


# ----------------------------------------------------------------------------- sections
class Vehicle(_Strict):
    """Limits of the planning model, a double integrator (2.26)–(2.27), (2.28)."""

    max_speed: Annotated[float, bounded(0.0, lim.MAX_SPEED, "m/s", "speed")] = Field(
        description="Horizontal speed limit v_max (m/s)."
    )
    max_accel: Annotated[float, bounded(0.0, lim.MAX_ACCEL, "m/s²", "acceleration")] = Field(
        description="Horizontal acceleration limit a_max (m/s²)."
    )
    altitude: Annotated[float, bounded(0.0, lim.MAX_ALTITUDE, "m", "altitude")] = Field(
        10.0, description="Flight altitude above home (m)."
    )
    altitude_tolerance: Annotated[float, bounded(0.0, lim.MAX_ALTITUDE, "m", "altitude")] = (
        Field(1.5, description="How far the true altitude may stray from `altitude` "
              "before a flown sample counts as an altitude violation (m); below "
              "`altitude`.")
    )

    @model_validator(mode="after")
    def _tolerance_below_altitude(self) -> Vehicle:
        if not self.altitude_tolerance < self.altitude:
            _raise_if([("altitude_tolerance", f"must be below the altitude "
                        f"({_fmt(self.altitude_tolerance)} >= {_fmt(self.altitude)} m): the "
                        "band would reach the ground")])
        return self


class Sensor(_Strict):
    """The downward sensor: it sees a disc of radius r around the UAV (2.3)."""

    footprint_radius: Annotated[
        float,
        bounded(lim.MIN_FOOTPRINT_RADIUS, lim.MAX_COORDINATE, "m", "footprint radius",
                lo_open=False),
    ] = Field(description="Radius r of the sensor disc (m). (2.3)")


class Start(_Strict):
    """Initial state x_0 = [x, y, vx, vy]; inside the area, outside every no-fly zone."""

    position: Vec2 = Field(description="Initial horizontal position [x, y] (m, local ENU).")
    velocity: tuple[Velocity, Velocity] = Field(
        (0.0, 0.0), description="Initial velocity [vx, vy] (m/s)."
    )


class Box(_Strict):
    """An axis-aligned rectangle, min < max in both coordinates."""

    min: Vec2 = Field(description="Lower-left corner [x, y] (m).")
    max: Vec2 = Field(description="Upper-right corner [x, y] (m).")

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        items = [
            ("max", f"max {name} must be greater than min {name} ({_fmt(hi)} <= {_fmt(lo)})")
            for name, lo, hi in (("x", self.min[0], self.max[0]), ("y", self.min[1], self.max[1]))
            if not hi > lo
        ]
        _raise_if(items)
        return self


class Area(_Strict):
    """The region the UAV must stay inside: exactly one of ``box`` or ``polygon``, with
    optional ``holes`` (a wood, a pond: ground inside the area never to be flown over)."""

    box: Box | None = Field(None, description="An axis-aligned rectangle (m).")
    polygon: list[Vec2] | None = Field(
        None, description="Vertices [[x, y], ...] (m), ≥ 3, either order, not "
        "self-intersecting; may be non-convex (an L-shaped field)."
    )
    holes: list[list[Vec2]] = Field(
        default_factory=list,
        description="Rings [[[x, y], ...], ...] (m) inside the area that the UAV must not "
        "enter: each ≥ 3 vertices, not self-intersecting, strictly inside the area, not "
        "touching or overlapping another hole.",
    )

    @model_validator(mode="after")
    def _one_shape(self) -> Area:
        if (self.box is None) == (self.polygon is None):
            raise FieldProblemError([("", "give exactly one of 'box' or 'polygon'")])
        if self.polygon is not None:
            _raise_if(_polygon_problems(self.polygon, "polygon", convex=False))
        if self.holes:
            _raise_if(_hole_problems(self.vertices(), self.holes))
        return self

    def vertices(self) -> np.ndarray:
        """The outer boundary as a (V, 2) array of vertices in counter-clockwise order (m)."""
        from uavmission.core import geometry

        if self.box is not None:
            return geometry.box_polygon(*self.box.min, *self.box.max)
        return geometry.ensure_ccw(np.asarray(self.polygon, dtype=float))

    def hole_vertices(self) -> list[np.ndarray]:
        """Each hole as a (V, 2) array of vertices in counter-clockwise order (m)."""
        from uavmission.core import geometry

        return [geometry.ensure_ccw(np.asarray(h, dtype=float)) for h in self.holes]

    def area_m2(self) -> float:
        """The area's surface, holes removed (m²)."""
        from uavmission.core import geometry

        out = abs(float(geometry.polygon_signed_area(self.vertices())))
        return out - sum(abs(float(geometry.polygon_signed_area(h)))
                         for h in self.hole_vertices())

    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box (xmin, ymin, xmax, ymax) (m)."""
        v = self.vertices()
        lo, hi = v.min(axis=0), v.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask: which of ``points`` (..., 2) lie inside the area and in no hole."""
        from uavmission.core import geometry

        pts = np.asarray(points, dtype=float)
        inside = geometry.points_in_polygon(pts, self.vertices())
        for hole in self.hole_vertices():
            inside = inside & ~geometry.points_in_polygon(pts, hole)
        return inside


class NoFlyZone(_Strict):
    """A region never to enter: a circle (``center`` + ``radius``) or a ``polygon``."""

    name: str | None = Field(None, description="Label shown in messages and exports.")
    center: Vec2 | None = Field(None, description="Circle centre [x, y] (m).")
    radius: Length | None = Field(None, description="Circle radius (m).")
    polygon: list[Vec2] | None = Field(
        None, description="Vertices [[x, y], ...] (m), ≥ 3, not self-intersecting."
    )

    @model_validator(mode="after")
    def _one_shape(self) -> NoFlyZone:
        has_circle = self.center is not None or self.radius is not None
        if has_circle == (self.polygon is not None):
            raise FieldProblemError(
                [("", "give exactly one of 'center' + 'radius' (a circle) or 'polygon'")]
            )
        if has_circle:
            missing = "radius" if self.radius is None else "center" if self.center is None else ""
            if missing:
                raise FieldProblemError(
                    [(missing, f"a circle needs both 'center' and 'radius' (missing '{missing}')")]
                )
        else:
            _raise_if(_polygon_problems(self.polygon, "polygon", convex=False))
        return self

    @property
    def is_circle(self) -> bool:
        return self.polygon is None

    def label(self, index: int) -> str:
        return self.name or f"no_fly[{index}]"

    def vertices(self) -> np.ndarray:
        """Polygon vertices (V, 2), counter-clockwise (m). Only for polygon zones."""
        from uavmission.core import geometry

        if self.polygon is None:
            raise ValueError("a circular no-fly zone has no vertices")
        return geometry.ensure_ccw(np.asarray(self.polygon, dtype=float))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask: which of ``points`` (..., 2) lie inside the zone."""
        from uavmission.core import geometry

        p = np.asarray(points, dtype=float)
        if self.is_circle:
            return geometry.points_in_circle(p, np.asarray(self.center, float), self.radius)
        return geometry.points_in_polygon(p, self.vertices())


class MapComponent(_Strict):
    """One Gaussian component of the uncertainty map (2.1)."""

    weight: Annotated[float, bounded(0.0, lim.MAX_WEIGHT, "", "weight")] = Field(
        description="Weight w_i (> 0; normalised to sum 1)."
    )
    mean: Vec2 = Field(description="Mean μ_i [x, y] (m).")
    covariance: tuple[tuple[CovEntry, CovEntry], tuple[CovEntry, CovEntry]] | None = Field(
        None, description="Covariance Σ_i [[sxx, sxy], [sxy, syy]] (m²), symmetric PD."
    )
    sigma: PositiveVec2 | None = Field(
        None, description="Standard deviations [sx, sy] along the rotated axes (m), > 0."
    )
    angle_deg: Annotated[float, bounded(None, 360.0, "°", "angle")] = Field(
        0.0, description="Rotation of the sigma axes from +x (degrees, −360 … 360)."
    )

    @field_validator("covariance")
    @classmethod
    def _spd(cls, cov: tuple[tuple[float, float], tuple[float, float]] | None
             ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        if cov is None:
            return cov
        c = np.asarray(cov, dtype=float)
        scale = max(float(np.max(np.abs(c))), 1e-300)
        if abs(c[0, 1] - c[1, 0]) > 1e-9 * scale:
            raise FieldProblemError(
                [("", f"not symmetric (sxy = {_fmt(c[0, 1])}, syx = {_fmt(c[1, 0])})")]
            )
        eig = np.linalg.eigvalsh(0.5 * (c + c.T))
        if not eig[0] > 0:
            raise FieldProblemError(
                [("", f"not positive definite (eigenvalues {_fmt(eig[0])}, {_fmt(eig[1])})")]
            )
        return cov

    @model_validator(mode="after")
    def _one_shape(self) -> MapComponent:
        if (self.covariance is None) == (self.sigma is None):
            raise FieldProblemError(
                [("", "give exactly one of 'covariance' or 'sigma' (with optional 'angle_deg')")]
            )
        if self.covariance is not None and "angle_deg" in self.model_fields_set:
            raise FieldProblemError(
                [
                    (
                        "angle_deg",
                        "'angle_deg' only applies with 'sigma'; rotate the covariance instead",
                    )
                ]
            )
        return self

    def covariance_matrix(self) -> np.ndarray:
        """Σ_i as a (2, 2) array (m²), built from ``sigma``/``angle_deg`` if given so."""
        if self.covariance is not None:
            c = np.asarray(self.covariance, dtype=float)
            return 0.5 * (c + c.T)
        from uavmission.core.mixture import covariance_from_sigma

        return covariance_from_sigma(self.sigma, self.angle_deg)


class UncertaintyMap(_Strict):
    """The uncertainty map h(p) = Σ w_i N(p; μ_i, Σ_i) (2.1) in local metres."""

    components: list[MapComponent] = Field(
        min_length=1, description="Gaussian components of h (2.1), at least one."
    )
    cell_size: Length | None = Field(
        None,
        description="Grid cell of the coverage metric H_k (2.20) (m); default r/10.",
    )

    @property
    def weight_sum(self) -> float:
        """Sum of the weights as written in the file (normalised to 1 by :meth:`to_mixture`)."""
        return scaled_sum([c.weight for c in self.components])

    def normalised_weights(self) -> np.ndarray:
        """Weights divided by their sum (the thesis assumes they sum to 1), shape (M,)."""
        return normalise_weights([c.weight for c in self.components])

    def to_mixture(self) -> GaussianMixture:
        """The map as a 2-D :class:`GaussianMixture` with weights summing to 1."""
        from uavmission.core.mixture import GaussianMixture

        return GaussianMixture(
            weights=self.normalised_weights(),
            means=np.array([c.mean for c in self.components], dtype=float),
            covs=np.stack([c.covariance_matrix() for c in self.components]),
        )


class Origin(_Strict):
    """Geodetic position of the local ENU frame's origin (home), for waypoint export."""

    lat: Annotated[float, Field(ge=-90.0, le=90.0)] = Field(
        description="Latitude of the local frame's origin (deg, WGS84, −90 … 90)."
    )
    lon: Annotated[float, Field(ge=-180.0, le=180.0)] = Field(
        description="Longitude of the local frame's origin (deg, WGS84, −180 … 180)."
    )
    alt: Annotated[float, bounded(None, lim.MAX_HOME_ALTITUDE, "m", "home altitude")] = Field(
        0.0, description="Altitude of home above mean sea level (m)."
    )


def _nonfinite_paths(value: Any, path: str) -> list[str]:
    """Dotted paths of nan/inf floats inside a dumped model (for the planner section,
    whose models do not set ``allow_inf_nan=False`` themselves)."""
    if isinstance(value, float):
        return [] if math.isfinite(value) else [path]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _nonfinite_paths(v, f"{path}.{k}")]
    if isinstance(value, list | tuple):
        return [p for i, v in enumerate(value) for p in _nonfinite_paths(v, f"{path}[{i}]")]
    return []


def prior_position_map(target: Target) -> dict[str, Any]:
    """The ``map`` section equal to a target's prior position marginal.

    Each prior component [x, y, vx, vy] gives the map component with the same (normalised)
    weight, mean C_e μ = [x, y] and covariance C_e Σ C_eᵀ, the upper-left 2×2 block (3.30),
    (3.42).

    Parameters
    ----------
    target : uavmission.config.target.Target
        The mission's validated ``target`` section.

    Returns
    -------
    dict
        The ``map`` section (``components`` with ``weight``, ``mean``, ``covariance``).
    """
    w, mu, P = target.prior_arrays()
    return {"components": [{"weight": float(wi), "mean": [float(m[0]), float(m[1])],
                            "covariance": P_i[:2, :2].tolist()}
                           for wi, m, P_i in zip(w, mu, P, strict=True)]}


class Mission(_Strict):
    """A mission file: all lengths in metres in a local east-north frame, SI units."""

    name: str = Field(description="Short name of the mission, used in reports.")
    description: str = Field("", description="Free text.")
    vehicle: Vehicle
    sensor: Sensor
    start: Start
    area: Area | None = Field(None, description="Region the UAV must stay inside (local m).")
    no_fly: list[NoFlyZone] = Field(
        default_factory=list, description="Zones the UAV must never enter."
    )
    # Default None only until _cross_checks fills it: a validated Mission always has a map.
    map: UncertaintyMap = Field(
        None,
        description="The uncertainty map h (2.1). Required, except in a mission with a "
        "`target` section: there it defaults to the prior's position marginal."
    )
    planner: PlannerSettings = Field(default_factory=PlannerSettings)
    origin: Origin | None = Field(
        None, description="Where the local ENU frame sits on Earth (for waypoint export)."
    )
    target: Target | None = Field(
        None, description="A moving target to search for and track (thesis chapter 3)."
    )
    simulation: Simulation = Field(
        default_factory=Simulation,
        description="How `uavmission simulate` flies the mission: plant, commanding, "
        "disturbances, PX4 gains (all optional).",
    )
    fleet: Fleet | None = Field(
        None, description="Several vehicles covering the map together (optional).")

    @model_validator(mode="after")
    def _cross_checks(self, info: ValidationInfo) -> Mission:
        if self.map is None:
            # A target mission without a map: the prior's position marginal (3.30).
            if self.target is None:
                raise FieldProblemError([("map", "a map is required (only a mission with a "
                                                 "'target' section may leave it out: its map "
                                                 "is then the prior's position marginal)")])
            try:
                derived = UncertaintyMap.model_validate(prior_position_map(self.target))
            except ValidationError as e:
                raise FieldProblemError([("target.prior", "its position marginal is not a "
                                          f"valid map: {e.errors()[0]['msg']}")]) from None
            object.__setattr__(self, "map", derived)  # frozen: set once, while validating
        items: list[tuple[str, str]] = []
        # The planner models live in planner.py without allow_inf_nan=False: check here.
        items += [
            (p.removeprefix("."), "must be a finite number (not nan or inf)")
            for p in _nonfinite_paths(self.planner.model_dump(by_alias=True), ".planner")
        ]
        p = self.planner
        if not items and p.horizon * p.sample_time > p.duration * (1 + 1e-12):
            items.append(
                (
                    "planner.horizon",
                    f"the horizon spans {_fmt(p.horizon * p.sample_time)} s "
                    f"(horizon {p.horizon} × sample_time {_fmt(p.sample_time)} s), longer than "
                    f"the mission duration {_fmt(p.duration)} s",
                )
            )
        speed = math.hypot(*self.start.velocity)
        if speed > self.vehicle.max_speed * (1 + 1e-12):
            items.append(
                (
                    "start.velocity",
                    f"initial speed {_fmt(speed)} m/s exceeds vehicle.max_speed "
                    f"{_fmt(self.vehicle.max_speed)} m/s",
                )
            )
        pos = np.asarray(self.start.position, dtype=float)
        if self.area is not None and not bool(self.area.contains(pos[None, :])[0]):
            items.append(
                ("start.position", f"start [{_fmt(pos[0])}, {_fmt(pos[1])}] is outside the area")
            )
        for i, zone in enumerate(self.no_fly):
            if bool(zone.contains(pos[None, :])[0]):
                items.append(
                    (
                        "start.position",
                        f"start [{_fmt(pos[0])}, {_fmt(pos[1])}] is "
                        f"inside no-fly zone {zone.label(i)!r}",
                    )
                )
        items += fleet_items(self)
        if not items:
            # The limits table (uavmission.config.limits): sizes, ranges that need more
            # than one field, and the set-up cost estimate.
            context = info.context if isinstance(info.context, dict) else {}
            items += lim.mission_limit_items(self, context.get("limits"))
        _raise_if(items)
        return self

    def start_state(self) -> np.ndarray:
        """Initial state [x, y, vx, vy] (m, m/s), shape (4,)."""
        return np.array([*self.start.position, *self.start.velocity], dtype=float)

    def mixture(self) -> GaussianMixture:
        """Shortcut for ``self.map.to_mixture()`` (weights normalised to 1)."""
        return self.map.to_mixture()
