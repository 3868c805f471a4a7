"""Builders for Foxglove JSON messages (plain dicts), shared by every recorder topic.

Time convention: a run's simulation time t (s) is written as nanoseconds since a fixed epoch,
t = 0 at the start of the mission (so Foxglove shows 1970-01-01T00:00:00Z + t).  No wall
clock ever enters a timestamp, so identical runs give identical timestamps.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from uavmission.recording.schemas import LINE_STRIP, NUMERIC_TYPES

WORLD_FRAME = "world"
UAV_FRAME = "uav"

Json = dict[str, Any]


def time_ns(t: float) -> int:
    """Simulation time (s, >= 0) as integer nanoseconds since the run's epoch."""
    tf = float(t)
    if not math.isfinite(tf) or tf < 0:
        raise ValueError(f"simulation time must be finite and >= 0, got {t!r}")
    return int(round(tf * 1e9))


def stamp(t: float) -> Json:
    """Foxglove ``time`` {sec, nsec} for simulation time t."""
    sec, nsec = divmod(time_ns(t), 1_000_000_000)
    return {"sec": int(sec), "nsec": int(nsec)}


def vec3(x: float, y: float, z: float = 0.0) -> Json:
    return {"x": float(x), "y": float(y), "z": float(z)}


def quat(w: float = 1.0, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Json:
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def yaw_quat(yaw: float) -> Json:
    """Rotation about +z (ENU: counter-clockwise from east) by ``yaw`` radians."""
    return quat(math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def pose(x: float, y: float, z: float = 0.0, orientation: Json | None = None) -> Json:
    return {"position": vec3(x, y, z), "orientation": orientation or quat()}


def color(r: float, g: float, b: float, a: float = 1.0) -> Json:
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def frame_transform(t: float, parent: str, child: str, translation: Json, rotation: Json) -> Json:
    return {
        "timestamp": stamp(t),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": translation,
        "rotation": rotation,
    }


def pose_in_frame(t: float, frame_id: str, the_pose: Json) -> Json:
    return {"timestamp": stamp(t), "frame_id": frame_id, "pose": the_pose}


def line_strip(
    points: np.ndarray, z: float, rgba: Json, thickness: float = 0.1, loop: bool = False
) -> Json:
    """A LinePrimitive through ``points`` (P, 2) at height z, in metres (world-scaled)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return {
        "type": 1 if loop else LINE_STRIP,
        "pose": pose(0.0, 0.0, 0.0),
        "thickness": float(thickness),
        "scale_invariant": False,
        "points": [vec3(p[0], p[1], z) for p in pts],
        "color": rgba,
        "colors": [],
        "indices": [],
    }


def covariance_ellipse(
    mean: np.ndarray, cov: np.ndarray, confidence: float = 0.95, n: int = 48
) -> np.ndarray:
    """Points (n, 2) on the boundary of a 2-D Gaussian's ``confidence`` region.

    The region is {p : (p - mu)^T Sigma^-1 (p - mu) <= chi2_2^-1(confidence)}; its boundary
    is mu + sqrt(q) L [cos a, sin a] with L the Cholesky factor of Sigma.  Draw it with
    ``line_strip(points, z, rgba, loop=True)`` in a SceneEntity (e.g. belief components).
    """
    from scipy.stats import chi2

    q = float(chi2.ppf(confidence, df=2))
    chol = np.linalg.cholesky(np.asarray(cov, dtype=float)[:2, :2])
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    circle = np.stack([np.cos(a), np.sin(a)])  # (2, n)
    return np.asarray(mean, dtype=float)[:2] + math.sqrt(q) * (chol @ circle).T


def disc(x: float, y: float, z: float, radius: float, rgba: Json, height: float = 0.05) -> Json:
    """A flat CylinderPrimitive: the sensor footprint (2.3) of radius r at (x, y)."""
    d = 2.0 * float(radius)
    return {
        "pose": pose(x, y, z),
        "size": vec3(d, d, height),
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": rgba,
    }


def scene_entity(
    t: float,
    entity_id: str,
    *,
    frame_id: str = WORLD_FRAME,
    lines: Sequence[Json] = (),
    cylinders: Sequence[Json] = (),
    metadata: dict[str, str] | None = None,
) -> Json:
    """A SceneEntity that stays until replaced (lifetime 0) by one with the same id."""
    return {
        "timestamp": stamp(t),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": list(cylinders),
        "lines": list(lines),
        "triangles": [],
        "texts": [],
        "models": [],
    }


def scene_update(entities: Sequence[Json], deletions: Sequence[Json] = ()) -> Json:
    return {"deletions": list(deletions), "entities": list(entities)}


def grid(
    t: float,
    fields: dict[str, np.ndarray],
    origin_xy: tuple[float, float],
    cell_size: float,
    frame_id: str = WORLD_FRAME,
    dtype: str = "float32",
) -> Json:
    """A foxglove.Grid of fields, each (ny, nx), row j = y index (y-major, as Foxglove wants).

    Cell (j, i) covers [x0 + i c, x0 + (i+1) c) x [y0 + j c, y0 + (j+1) c) with
    (x0, y0) = ``origin_xy``, the grid's corner, which is the Grid's pose.  Every field is
    stored little-endian as ``dtype`` (a key of NUMERIC_TYPES), cells interleaved.
    """
    if dtype not in NUMERIC_TYPES:
        raise ValueError(f"unknown grid dtype {dtype!r}")
    dt = np.dtype(dtype).newbyteorder("<")
    names = list(fields)
    arrays = [np.asarray(fields[n]) for n in names]
    shape = arrays[0].shape
    if len(shape) != 2 or any(a.shape != shape for a in arrays):
        raise ValueError("grid fields must all be 2-D arrays of one shape")
    ny, nx = shape
    packed = np.stack([a.astype(dt) for a in arrays], axis=-1)  # (ny, nx, F)
    cell_stride = dt.itemsize * len(names)
    return {
        "timestamp": stamp(t),
        "frame_id": frame_id,
        "pose": pose(origin_xy[0], origin_xy[1], 0.0),
        "column_count": int(nx),
        "cell_size": {"x": float(cell_size), "y": float(cell_size)},
        "row_stride": int(nx * cell_stride),
        "cell_stride": int(cell_stride),
        "fields": [
            {"name": n, "offset": dt.itemsize * k, "type": NUMERIC_TYPES[dtype]}
            for k, n in enumerate(names)
        ],
        "data": base64.b64encode(np.ascontiguousarray(packed).tobytes()).decode("ascii"),
    }


_DTYPES = {v: np.dtype(k).newbyteorder("<") for k, v in NUMERIC_TYPES.items()}


def decode_grid(message: Json) -> dict[str, np.ndarray]:
    """The fields of a foxglove.Grid message as (ny, nx) float64 arrays (any numeric type)."""
    raw = base64.b64decode(message["data"])
    nx = int(message["column_count"])
    row_stride = int(message["row_stride"])
    cell_stride = int(message["cell_stride"])
    if nx <= 0 or row_stride <= 0 or len(raw) % row_stride:
        raise ValueError("grid data length does not match its row stride")
    ny = len(raw) // row_stride
    if nx * cell_stride > row_stride:
        raise ValueError("grid row stride is shorter than its cells")
    fields = message["fields"]
    cell = np.dtype(
        {
            "names": [f["name"] for f in fields],
            "formats": [_DTYPES[int(f["type"])] for f in fields],
            "offsets": [int(f["offset"]) for f in fields],
            "itemsize": cell_stride,
        }
    )
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(ny, row_stride)[:, : nx * cell_stride]
    cells = np.ascontiguousarray(rows).view(cell).reshape(ny, nx)
    out = {f["name"]: cells[f["name"]].astype(float) for f in fields}
    return out


def location_fix(
    t: float, lat: float, lon: float, alt: float, covariance: np.ndarray | None = None
) -> Json:
    """LocationFix; ``covariance`` (3, 3) ENU m² if known (type KNOWN = 3), else UNKNOWN."""
    cov = [0.0] * 9 if covariance is None else [float(c) for c in np.ravel(covariance)]
    return {
        "timestamp": stamp(t),
        "frame_id": UAV_FRAME,
        "latitude": float(lat),
        "longitude": float(lon),
        "altitude": float(alt),
        "position_covariance": cov,
        "position_covariance_type": 0 if covariance is None else 3,
    }


def log(t: float, level: int, message: str, name: str = "uavmission") -> Json:
    return {
        "timestamp": stamp(t),
        "level": int(level),
        "message": str(message),
        "name": name,
        "file": "",
        "line": 0,
    }


def to_json_value(value: Any) -> Any:
    """Plain-JSON version of ``value``: numpy scalars/arrays to Python, NaN/inf to None.

    JSON has no NaN; Foxglove and strict parsers reject it, so non-finite floats become null.
    """
    if isinstance(value, dict):
        return {str(k): to_json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_json_value(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)
