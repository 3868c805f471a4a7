"""A typed, printable-by-others summary of a validated mission (no printing here)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.config.model import Mission


@dataclass(frozen=True)
class ComponentSummary:
    """One map component: weight as written and normalised, mean, principal axes."""

    weight: float  # as written
    weight_normalised: float  # w_i / Σ w (sums to 1 over the map)
    mean: tuple[float, float]  # (m)
    sigma_major: float  # standard deviation along the major axis (m)
    sigma_minor: float  # standard deviation along the minor axis (m)
    angle_deg: float  # direction of the major axis from +x, in (-90, 90] (deg)


@dataclass(frozen=True)
class AreaSummary:
    kind: str  # "box" or "polygon"
    vertices: int
    bounds: tuple[float, float, float, float]  # (xmin, ymin, xmax, ymax) (m)
    area_m2: float  # holes removed
    holes: int = 0


@dataclass(frozen=True)
class PlannerSummary:
    kind: str
    sample_time: float  # Ts (s)
    horizon: int  # N (steps)
    horizon_time: float  # N·Ts (s)
    duration: float  # T (s)
    steps: int  # round(T / Ts)
    lambda_: float  # λ as the planner uses it (its default when the file leaves it out)
    gamma: float


@dataclass(frozen=True)
class MissionSummary:
    name: str
    components: tuple[ComponentSummary, ...]
    weight_sum: float  # Σ w as written
    footprint_radius: float  # r (m)
    max_speed: float  # (m/s)
    max_accel: float  # (m/s²)
    altitude: float  # (m above home)
    start: tuple[float, float, float, float]  # [x, y, vx, vy]
    area: AreaSummary | None
    no_fly: tuple[str, ...]  # labels, e.g. "tower (circle r=3 m)"
    planner: PlannerSummary
    origin: tuple[float, float, float] | None  # (lat deg, lon deg, alt m AMSL)
    target: str | None = None  # one line on the search-and-track target, if any
    fleet: str | None = None  # one line on the fleet, if any


def _g(v: float) -> str:
    return f"{float(v):g}"


def _axes(cov: np.ndarray) -> tuple[float, float, float]:
    """Principal standard deviations and the major axis' angle (deg) of a 2×2 covariance."""
    eig, vec = np.linalg.eigh(cov)
    major = vec[:, 1]
    angle = math.degrees(math.atan2(major[1], major[0]))
    if angle <= -90.0:
        angle += 180.0
    elif angle > 90.0:
        angle -= 180.0
    if math.isclose(eig[0], eig[1], rel_tol=1e-9):
        angle = 0.0  # isotropic: no preferred axis
    return math.sqrt(eig[1]), math.sqrt(eig[0]), angle


def summarise(mission: Mission) -> MissionSummary:
    """Collect the figures ``uavmission validate`` shows for ``mission``."""
    weights = mission.map.normalised_weights()
    comps = []
    for c, wn in zip(mission.map.components, weights, strict=True):
        major, minor, angle = _axes(c.covariance_matrix())
        comps.append(ComponentSummary(c.weight, float(wn), tuple(c.mean), major, minor, angle))
    area = None
    if mission.area is not None:
        v = mission.area.vertices()
        area = AreaSummary(
            kind="box" if mission.area.box is not None else "polygon",
            vertices=len(v),
            bounds=mission.area.bounds(),
            area_m2=mission.area.area_m2(),
            holes=len(mission.area.holes),
        )
    no_fly = []
    for i, z in enumerate(mission.no_fly):
        shape = (
            f"circle r={z.radius:g} m at [{z.center[0]:g}, {z.center[1]:g}]"
            if z.is_circle
            else f"polygon, {len(z.polygon)} vertices"
        )
        no_fly.append(f"{z.label(i)} ({shape})")
    p = mission.planner
    planner = PlannerSummary(
        kind=p.kind,
        sample_time=p.sample_time,
        horizon=p.horizon,
        horizon_time=p.horizon * p.sample_time,
        duration=p.duration,
        steps=int(round(p.duration / p.sample_time)),
        # λ may be left unset in the file; the planner settings then pick the default of
        # the formulation (``effective_lambda``).
        lambda_=float(getattr(p, "effective_lambda", p.lambda_)),
        gamma=p.gamma,
    )
    origin = (
        None
        if mission.origin is None
        else (mission.origin.lat, mission.origin.lon, mission.origin.alt)
    )
    target = None
    if mission.target is not None:
        t = mission.target
        truth = ("drawn from the prior (seeded)" if t.truth.sample
                 else f"truth [{', '.join(_g(v) for v in t.truth.state)}]")
        target = (f"{len(t.prior.components)} prior component(s) over [x, y, vx, vy], "
                  f"{len(t.motion.noise)} process-noise component(s), {truth}, "
                  f"at most {t.reduction.max_components} belief components")
    fleet = None
    if getattr(mission, "fleet", None) is not None:
        f = mission.fleet
        fleet = (f"{len(f.vehicles)} vehicle(s) ({', '.join(v.name for v in f.vehicles)}), "
                 f"separation {_g(f.separation)} m, {f.coordination}, plans every "
                 f"{_g(f.comms.period)} s, loss {_g(f.comms.loss)}")
    return MissionSummary(
        name=mission.name,
        components=tuple(comps),
        weight_sum=mission.map.weight_sum,
        footprint_radius=mission.sensor.footprint_radius,
        max_speed=mission.vehicle.max_speed,
        max_accel=mission.vehicle.max_accel,
        altitude=mission.vehicle.altitude,
        start=tuple(float(x) for x in mission.start_state()),
        area=area,
        no_fly=tuple(no_fly),
        planner=planner,
        origin=origin,
        target=target,
        fleet=fleet,
    )
