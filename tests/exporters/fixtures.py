"""Hand-built missions and trajectories for the export tests (no planner involved)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavmission.config.loader import load_mission_text
from uavmission.config.model import Mission
from uavmission.core.trajectory import Trajectory

ORIGIN = (38.6523, -8.2185, 240.0)  # lat, lon (deg), home altitude AMSL (m)

# The ellipse path below: centre (50, 40), semi-axes 30 x 20 m, 0.1 rad/s -> at most 3 m/s.
CENTER = np.array([50.0, 40.0])
AXES = np.array([30.0, 20.0])
OMEGA = 0.1


def mission_yaml(
    *,
    area: str | None = "box: {min: [0.0, 0.0], max: [100.0, 80.0]}",
    no_fly: list[str] = (),
    origin: bool = True,
    max_speed: float = 5.0,
    altitude: float = 15.0,
    start: tuple[float, float] = (80.0, 40.0),
) -> str:
    """A small valid mission; ``no_fly`` entries are YAML flow mappings."""
    lines = [
        "name: export test",
        f"vehicle: {{max_speed: {max_speed!r}, max_accel: 4.0, altitude: {altitude!r}}}",
        "sensor: {footprint_radius: 2.0}",
        f"start: {{position: [{start[0]!r}, {start[1]!r}]}}",
        "map:",
        "  components:",
        "    - {weight: 1.0, mean: [50.0, 40.0], covariance: [[100.0, 0.0], [0.0, 100.0]]}",
    ]
    if area is not None:
        lines.append(f"area: {{{area}}}")
    if no_fly:
        lines.append("no_fly:")
        lines += [f"  - {z}" for z in no_fly]
    if origin:
        lat, lon, alt = ORIGIN
        lines.append(f"origin: {{lat: {lat!r}, lon: {lon!r}, alt: {alt!r}}}")
    return "\n".join(lines) + "\n"


def mission(**kwargs) -> Mission:
    return load_mission_text(mission_yaml(**kwargs), file="test.yaml").mission


def ellipse_trajectory(duration: float = 60.0, dt: float = 0.1) -> Trajectory:
    """Exact samples of x = c + a (cos wt, sin wt) starting at (80, 40)."""
    t = np.arange(round(duration / dt) + 1) * dt
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    pos = CENTER + AXES * np.stack([c, s], axis=1)
    vel = OMEGA * AXES * np.stack([-s, c], axis=1)
    acc = -(OMEGA**2) * AXES * np.stack([c, s], axis=1)
    return Trajectory(t=t, states=np.hstack([pos, vel]), controls=acc)


def polyline_trajectory(vertices: np.ndarray, speed: float, dt: float = 0.1) -> Trajectory:
    """Constant-speed travel along a polyline, sampled every ``dt`` (corners not rounded)."""
    v = np.asarray(vertices, dtype=float)
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(int(arc[-1] / speed / dt) + 1) * dt
    s = speed * t
    pos = np.stack([np.interp(s, arc, v[:, 0]), np.interp(s, arc, v[:, 1])], axis=1)
    k = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(seg) - 1)
    vel = speed * np.diff(v, axis=0)[k] / seg[k, None]
    return Trajectory(t=t, states=np.hstack([pos, vel]), controls=np.zeros((len(t), 2)))


def write_run(folder: Path, mission_text: str, traj: Trajectory, extra_columns: int = 0) -> Path:
    """A run folder as `plan`/`simulate` write it: trajectory.csv and mission.yaml."""
    folder.mkdir(parents=True, exist_ok=True)
    header = "t,x,y,vx,vy,ax,ay,coverage" + "".join(f",extra{i}" for i in range(extra_columns))
    cov = np.linspace(0.0, 0.5, len(traj))
    data = np.column_stack([traj.t, traj.states, traj.controls, cov,
                            np.zeros((len(traj), extra_columns))])
    np.savetxt(folder / "trajectory.csv", data, delimiter=",", header=header, comments="",
               fmt="%.17g")
    (folder / "mission.yaml").write_text(mission_text, encoding="utf-8")
    return folder


NO_FLY = [
    "{name: tower, center: [50.0, 40.0], radius: 5.0}",
    "{name: barn, polygon: [[5.0, 5.0], [15.0, 5.0], [10.0, 12.0]]}",
]
ALL_FORMATS = ("csv", "qgc-plan", "qgc-wpl", "geojson")


def export_run(folder: Path, traj: Trajectory | None = None, mission_text: str | None = None,
               **options):
    """Write a run folder and export every format from it; returns the ExportResult."""
    from uavmission.api.export import ExportOptions, export_waypoints

    run = write_run(folder / "run", mission_text or mission_yaml(no_fly=NO_FLY),
                    traj or ellipse_trajectory())
    options.setdefault("formats", ALL_FORMATS)
    return export_waypoints(run, ExportOptions(**options))
