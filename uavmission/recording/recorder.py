"""The run recorder: one MCAP file per run, readable by Foxglove and by :mod:`.reader`.

File layout (all JSON channels: schema encoding ``jsonschema``, message encoding ``json``):

- ``/tf`` foxglove.FrameTransform world -> uav; ``/uav/pose`` foxglove.PoseInFrame;
- ``/plan/horizon`` foxglove.SceneUpdate: entity ``horizon`` (predicted positions, a line
  strip replaced every step) and entity ``footprint`` (the sensor disc (2.3));
- ``/map/uncertainty`` foxglove.Grid: the prior cell masses at t = 0, then the remaining
  (uncovered) masses, at most one snapshot per ``remaining_period`` seconds (the last one
  is always kept); uint16 levels of 1/65535 of the prior's largest cell;
- ``/uav/fix`` foxglove.LocationFix and ``/plan/geojson`` foxglove.GeoJSON when an origin
  (lat, lon, alt) is given (ENU -> WGS84 with pymap3d);
- ``/metrics`` uavmission.Metrics, one per planner step; ``/log`` foxglove.Log;
- metadata ``uavmission.run`` (mission name, format version, time convention),
  ``uavmission.settings`` (the caller's settings), ``uavmission.versions`` and, at close,
  ``uavmission.end`` (reason, status, steps, wall time); attachments ``mission.yaml`` (the
  mission file, byte for byte) and ``problem.json`` (the coverage problem's geometry and
  map, so the report needs nothing but this file).

Why the ``mcap`` package and JSON rather than ``foxglove-sdk`` (protobuf): it is pure
Python and already a dependency; JSON messages are readable by our own reader without
generated classes and are checked against their JSON schemas in the tests; and the writer
gives direct control over chunking and flushing, which the durability rules below need.

Time: simulation time, t = 0 ns at the mission start (see :mod:`.messages`).  The only
wall-clock quantities in the file are measured durations: the solve times the caller logs
and ``wall_s`` in ``uavmission.end`` (left out with ``record_wall_time=False``); with those
fixed, identical runs write byte-identical files.

Durability: the file is written to ``<name>.partial`` and renamed to its final name by
``close()``, which always runs (context manager, ``finally`` in the caller, and an ``atexit``
hook as a last resort).  Chunks are flushed to disk every ``flush_period`` seconds of
simulation time (and whenever a chunk exceeds ``chunk_size`` bytes), so little is held in
memory.  An exception, Ctrl-C (KeyboardInterrupt) or SIGTERM/SIGHUP turned into an exception (see
:func:`uavmission.util.signals.stop_on_signals`) leaves a finalised, valid file whose last
``/log`` entry says why it stopped.  SIGINT/SIGTERM/SIGHUP arriving while a record is being
written are held back until it is complete (:func:`uavmission.util.signals.shield`), so
the file holds whole steps and
``RunRecorder.steps`` is the number of ``/metrics`` rows in it.  Only a hard kill
(SIGKILL, power loss) leaves ``<name>.partial``; ``read_run(..., salvage=True)`` (and
``uavmission report --salvage``) still read its flushed chunks.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import math
import os
import platform
import time
from collections.abc import Callable, Iterator
from importlib import metadata as importlib_metadata
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from uavmission.errors import RunError
from uavmission.planners.base import CoverageProblem
from uavmission.recording import messages as msg
from uavmission.recording.schemas import (
    LOG_LEVELS,
    MESSAGE_ENCODING,
    METRICS_SCHEMA_NAME,
    SCHEMA_ENCODING,
    schema_bytes,
    schema_for,
)
from uavmission.util.signals import Terminated as Terminated  # re-exported (moved there)
from uavmission.util.signals import run_status as run_status
from uavmission.util.signals import shield, stop_on_signals
from uavmission.util.signals import stop_reason as stop_reason

FORMAT_VERSION = "1"
PROFILE = ""  # no ROS profile: plain JSON channels

TOPIC_TF = "/tf"
TOPIC_POSE = "/uav/pose"
TOPIC_HORIZON = "/plan/horizon"
TOPIC_MAP = "/map/uncertainty"
TOPIC_FIX = "/uav/fix"
TOPIC_GEOJSON = "/plan/geojson"
TOPIC_METRICS = "/metrics"
TOPIC_LOG = "/log"

META_RUN = "uavmission.run"
META_SETTINGS = "uavmission.settings"
META_VERSIONS = "uavmission.versions"
META_END = "uavmission.end"
ATTACH_MISSION = "mission.yaml"
ATTACH_PROBLEM = "problem.json"

_VERSION_PACKAGES = (
    "uavmission", "numpy", "scipy", "casadi", "mcap", "matplotlib", "pymap3d", "pydantic",
)  # fmt: skip

GRID_LEVELS = 65535  # uint16 levels of the /map/uncertainty grid

_HORIZON_RGBA = msg.color(0.1, 0.4, 1.0, 1.0)
_FOOTPRINT_RGBA = msg.color(1.0, 0.55, 0.0, 0.35)


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages a run depends on (not imported, just looked up)."""
    out = {"python": platform.python_version()}
    for name in _VERSION_PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def problem_to_json(
    problem: CoverageProblem, origin: tuple[float, float, float] | None
) -> dict[str, Any]:
    """The coverage problem as plain JSON (lossless for floats: JSON keeps repr digits)."""
    m = problem.mixture
    return msg.to_json_value(
        {
            "mixture": {"weights": m.weights, "means": m.means, "covs": m.covs},
            "radius": problem.radius,
            "max_speed": problem.max_speed,
            "max_accel": problem.max_accel,
            "sample_time": problem.sample_time,
            "duration": problem.duration,
            "start": problem.start,
            "bounds": list(problem.bounds),
            "cell_size": problem.cell_size,
            "area": None if problem.area is None else problem.area,
            "no_fly_circles": [list(c) for c in problem.no_fly_circles],
            "no_fly_polygons": list(problem.no_fly_polygons),
            "holes": list(problem.holes),
            "origin": None if origin is None else list(origin),
        }
    )


def _shielded(method: Callable[..., Any]) -> Callable[..., Any]:
    """Run a recorder method inside :func:`uavmission.util.signals.shield`: a stop signal
    arriving mid-record is delivered once the record is whole."""

    @functools.wraps(method)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with shield():
            return method(*args, **kwargs)

    return wrapper


class RunRecorder:
    """Write one run to ``path`` (an ``.mcap`` file; its folder is created).

    Use as a context manager, or call :meth:`close` in a ``finally``.  Every ``log_*`` call
    takes the simulation time ``t`` (s from the mission start, non-decreasing).
    """

    @_shielded
    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        mission_text: str | bytes,
        mission_name: str,
        metadata: dict[str, str],
        problem: CoverageProblem,
        origin: tuple[float, float, float] | None,
        altitude: float = 0.0,
        remaining_period: float = 1.0,
        flush_period: float = 1.0,
        chunk_size: int = 512 * 1024,
        log_prior: bool = True,
        record_wall_time: bool = True,
        map_max_side: int = 128,
    ) -> None:
        self.path = Path(path)
        self.map_max_side = int(map_max_side)
        self.partial_path = self.path.with_name(self.path.name + ".partial")
        self.problem = problem
        self.origin = None if origin is None else tuple(float(v) for v in origin)
        self.altitude = float(altitude)
        self.remaining_period = float(remaining_period)
        self.flush_period = float(flush_period)
        self.record_wall_time = bool(record_wall_time)
        self.closed = False
        self.steps = 0
        self.last_t = 0.0
        self._wall0 = time.perf_counter()
        self._last_flush_t = 0.0
        self._last_remaining_t: float | None = None
        self._pending_remaining: tuple[float, np.ndarray] | None = None
        self._prior_peak = 0.0
        self._grid_shape: tuple[int, ...] | None = None
        self._yaw = 0.0
        self._path_xy: list[tuple[float, float]] = []
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[int, int] = {}

        self.path.parent.mkdir(parents=True, exist_ok=True)
        # A log left by an earlier run in this folder must not pass for this run's if this
        # one is killed before close() renames the new file into place.
        self.path.unlink(missing_ok=True)
        self._stream = open(self.partial_path, "wb")  # noqa: SIM115 - closed in close()
        try:
            self._writer = Writer(
                self._stream,
                chunk_size=chunk_size,
                compression=CompressionType.ZSTD,
                use_summary_offsets=False,  # else pymcap-cli doctor: SUMMARY_OFFSET_WITHOUT_GROUP
                enable_data_crcs=True,
            )
            library = f"uavmission {package_versions()['uavmission']} (log format {FORMAT_VERSION})"
            self._writer.start(profile=PROFILE, library=library)
            self._write_header_records(mission_text, mission_name, metadata)
            if log_prior:
                self._log_prior()
            if self.origin is not None:
                self._log_geojson(0.0)
        except BaseException:
            self._stream.close()
            raise
        atexit.register(self._atexit_close)

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(reason=stop_reason(exc) if exc is not None else "completed")

    # ------------------------------------------------------------------ low level
    def _channel(self, topic: str, schema_name: str, schema: dict[str, Any] | None = None) -> int:
        if topic in self._channels:
            return self._channels[topic]
        if schema_name not in self._schemas:
            self._schemas[schema_name] = self._writer.register_schema(
                name=schema_name,
                encoding=SCHEMA_ENCODING,
                data=schema_bytes(schema_for(schema_name, schema)),
            )
        cid = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[schema_name],
        )
        self._channels[topic] = cid
        self._sequence[cid] = 0
        return cid

    def _write(self, topic: str, schema_name: str, t: float, payload: dict[str, Any]) -> None:
        if self.closed:
            raise RuntimeError(f"recorder for {self.path} is closed")
        cid = self._channel(topic, schema_name)
        ns = msg.time_ns(t)
        data = json.dumps(msg.to_json_value(payload), separators=(",", ":"), allow_nan=False)
        self._writer.add_message(
            channel_id=cid,
            log_time=ns,
            publish_time=ns,
            data=data.encode("utf-8"),
            sequence=self._sequence[cid],
        )
        self._sequence[cid] += 1
        self.last_t = max(self.last_t, float(t))

    def _maybe_flush(self, t: float) -> None:
        """Write the open chunk once ``flush_period`` of simulation time has accumulated.

        Tied to simulation time, not the wall clock, so chunk boundaries (and the bytes of
        the file) are the same for identical runs.
        """
        if t - self._last_flush_t >= self.flush_period:
            self.flush()
            self._last_flush_t = t

    @_shielded
    def flush(self) -> None:
        """Write the open chunk and flush the OS buffers (not an fsync)."""
        self._writer.flush()

    def _write_header_records(
        self, mission_text: str | bytes, mission_name: str, settings: dict[str, str]
    ) -> None:
        w = self._writer
        w.add_metadata(
            META_RUN,
            {
                "mission_name": str(mission_name),
                "format_version": FORMAT_VERSION,
                "time": "simulation time; log_time 0 ns = mission start",
                "frames": "world = local ENU (m) of the mission origin; uav = the vehicle",
                "altitude_m": repr(self.altitude),
                "origin": json.dumps(None if self.origin is None else list(self.origin)),
            },
        )
        w.add_metadata(META_SETTINGS, {str(k): str(v) for k, v in settings.items()})
        w.add_metadata(META_VERSIONS, package_versions())
        w.add_attachment(
            create_time=0,
            log_time=0,
            name=ATTACH_MISSION,
            media_type="application/yaml",
            # bytes are stored as given (byte for byte, e.g. CRLF or a BOM); text as UTF-8
            data=mission_text if isinstance(mission_text, bytes) else mission_text.encode("utf-8"),
        )
        problem_json = json.dumps(problem_to_json(self.problem, self.origin), allow_nan=False)
        w.add_attachment(
            create_time=0,
            log_time=0,
            name=ATTACH_PROBLEM,
            media_type="application/json",
            data=problem_json.encode("utf-8"),
        )

    # ------------------------------------------------------------------ map grid
    def _log_prior(self) -> None:
        from uavmission.core.coverage import CoverageGrid

        p = self.problem
        grid = CoverageGrid(p.mixture, p.bounds, p.cell_size, p.radius)
        self._grid_shape = tuple(grid.mass.shape)
        self._write_grid(0.0, np.asarray(grid.mass), "prior")

    def _write_grid(self, t: float, mass: np.ndarray, kind: str) -> None:
        """One map snapshot as uint16 field ``uncertainty``: the cell mass in units of
        1/65535 of the prior's largest cell (so the prior peaks at 65535, covered cells are
        exactly 0).  Quantised, because float32 noise does not compress and map grids are
        most of the file, and summed over blocks of cells so that no side exceeds
        ``map_max_side`` cells (a display map; the exact H_k is in /metrics).
        ``mass_per_unit`` converts levels back to mass.
        """
        finite = np.nan_to_num(np.asarray(mass, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
        coarse, factor = block_sum(finite, self.map_max_side)
        if self._prior_peak <= 0:  # the first grid (the prior) fixes the scale of all
            self._prior_peak = float(np.max(coarse)) if coarse.size else 0.0
        unit = self._prior_peak / GRID_LEVELS if self._prior_peak > 0 else 1.0
        levels = np.clip(np.rint(coarse / unit), 0, GRID_LEVELS)
        payload = msg.grid(
            t,
            {"uncertainty": levels},
            (self.problem.bounds[0], self.problem.bounds[1]),
            self.problem.cell_size * factor,
            dtype="uint16",
        )
        # Extra keys (Foxglove ignores them): prior or remaining map, and the unit.
        payload["kind"] = kind
        payload["mass_per_unit"] = unit
        self._write(TOPIC_MAP, "foxglove.Grid", t, payload)
        self._last_remaining_t = t

    # ------------------------------------------------------------------ public API
    @_shielded
    def log_step(
        self,
        t: float,
        state: np.ndarray,
        control: np.ndarray,
        predicted: np.ndarray | None,
        metrics: dict[str, Any],
        *,
        orientation: tuple[float, float, float, float] | None = None,
        altitude: float | None = None,
    ) -> None:
        """Log one planner step: state (4,) [x, y, vx, vy], control (2,), the horizon.

        ``orientation`` (w, x, y, z) overrides the heading-along-velocity attitude shown for
        the double integrator; ``altitude`` overrides the recorder's flight altitude.
        """
        s = np.asarray(state, dtype=float).reshape(-1)
        u = np.asarray(control, dtype=float).reshape(-1)
        if s.shape != (4,) or u.shape != (2,):
            raise ValueError(f"state must be (4,) and control (2,), got {s.shape}, {u.shape}")
        x, y, vx, vy = (float(v) for v in s)
        z = self.altitude if altitude is None else float(altitude)
        speed = math.hypot(vx, vy)
        if orientation is None:
            if speed > 1e-6:
                self._yaw = math.atan2(vy, vx)
            rot = msg.yaw_quat(self._yaw)
        else:
            rot = msg.quat(*orientation)

        self._write(
            TOPIC_TF,
            "foxglove.FrameTransform",
            t,
            msg.frame_transform(t, msg.WORLD_FRAME, msg.UAV_FRAME, msg.vec3(x, y, z), rot),
        )
        self._write(
            TOPIC_POSE,
            "foxglove.PoseInFrame",
            t,
            msg.pose_in_frame(t, msg.WORLD_FRAME, msg.pose(x, y, z, rot)),
        )
        entities = [
            msg.scene_entity(
                t,
                "footprint",
                cylinders=[msg.disc(x, y, 0.0, self.problem.radius, _FOOTPRINT_RGBA)],
            )
        ]
        if predicted is not None:
            pred = np.asarray(predicted, dtype=float)
            if pred.ndim != 2 or pred.shape[1] < 2:
                raise ValueError(f"predicted must be (N+1, 4), got {pred.shape}")
            line = msg.line_strip(pred[:, :2], z, _HORIZON_RGBA)
            entities.append(msg.scene_entity(t, "horizon", lines=[line]))
        self._write(TOPIC_HORIZON, "foxglove.SceneUpdate", t, msg.scene_update(entities))

        row: dict[str, Any] = {
            "timestamp": msg.stamp(t),
            "step": self.steps,
            "t": float(t),
            "x": x, "y": y, "vx": vx, "vy": vy,
            "ax": float(u[0]), "ay": float(u[1]),
            "speed": speed,
            "accel": math.hypot(float(u[0]), float(u[1])),
        }  # fmt: skip
        extra = dict(metrics)
        if "solve_time_ms" not in extra and "solve_time_s" in extra:
            solve_s = extra["solve_time_s"]
            extra["solve_time_ms"] = None if solve_s is None else 1000.0 * float(solve_s)
        for key, value in extra.items():
            if key not in row:
                row[key] = value
        if predicted is not None:
            row.setdefault("horizon", int(np.asarray(predicted).shape[0] - 1))

        if self.origin is not None:
            lat, lon, alt = self._geodetic(np.array([[x, y]]), z)
            self._write(
                TOPIC_FIX, "foxglove.LocationFix", t, msg.location_fix(t, lat[0], lon[0], alt[0])
            )
        self._path_xy.append((x, y))
        # /metrics last and the count right after it: ``steps`` is the number of /metrics
        # rows in the file, so a caller resuming after an interrupt knows where it stopped.
        self._write(TOPIC_METRICS, METRICS_SCHEMA_NAME, t, row)
        self.steps += 1
        self._maybe_flush(float(t))

    @_shielded
    def log_remaining(self, t: float, remaining: np.ndarray, *, force: bool = False) -> None:
        """Log the remaining (uncovered) cell masses (ny, nx) of the metric's grid.

        Snapshots closer than ``remaining_period`` to the last one are held back; the newest
        held-back one is written at close so the final map is always in the file.
        """
        r = np.array(remaining, dtype=float)
        if r.ndim != 2:
            raise ValueError(f"remaining must be (ny, nx), got {r.shape}")
        if self._grid_shape is not None and r.shape != self._grid_shape:
            raise ValueError(
                f"remaining has shape {r.shape}, the problem's metric grid {self._grid_shape}"
            )
        tf = float(t)
        due = self._last_remaining_t is None or (
            tf - self._last_remaining_t >= self.remaining_period - 1e-9
        )
        if force or due:
            self._write_grid(tf, r, "remaining")
            self._pending_remaining = None
            self._maybe_flush(tf)
        else:
            self._pending_remaining = (tf, r)

    @_shielded
    def log_event(self, t: float, level: str, message: str) -> None:
        """A ``/log`` entry; level is one of debug, info, warning, error, fatal."""
        key = str(level).lower()
        if key not in LOG_LEVELS or key == "unknown":
            raise ValueError(f"unknown log level {level!r}")
        self._write(TOPIC_LOG, "foxglove.Log", t, msg.log(t, LOG_LEVELS[key], message))

    @_shielded
    def log_message(
        self,
        topic: str,
        t: float,
        schema_name: str,
        payload: dict[str, Any],
        schema: dict[str, Any] | None = None,
    ) -> None:
        """A JSON message on any topic.  Foxglove schema names use the built-in schemas;
        other names use ``schema`` if given (registered on first use), else an open object.
        """
        if topic not in self._channels:
            self._channel(topic, schema_name, schema)
        self._write(topic, schema_name, t, payload)
        self._maybe_flush(float(t))

    @_shielded
    def log_grid(
        self,
        topic: str,
        t: float,
        fields: dict[str, np.ndarray],
        origin_xy: tuple[float, float],
        cell_size: float,
        *,
        dtype: str = "float32",
        extra: dict[str, Any] | None = None,
    ) -> None:
        """A foxglove.Grid on any topic (e.g. a belief density): fields (ny, nx), row j = y,
        cell (j, i) from ``origin_xy`` + (i, j) * cell_size.  ``extra`` keys are added to the
        message (Foxglove ignores them; the reader keeps them)."""
        payload = msg.grid(t, fields, origin_xy, cell_size, dtype=dtype)
        payload.update(extra or {})
        self.log_message(topic, t, "foxglove.Grid", payload)

    @_shielded
    def close(self, reason: str = "completed") -> None:
        """Finish the file (idempotent): final map and GeoJSON, the stop entry, summary."""
        if self.closed:
            return
        finished = False
        try:
            t = self.last_t
            if self._pending_remaining is not None:
                pt, pr = self._pending_remaining
                self._write_grid(max(pt, 0.0), pr, "remaining")
                self._pending_remaining = None
            if self.origin is not None and self._path_xy:
                self._log_geojson(t)
            status = run_status(reason)
            level = "info" if status == "completed" else "error"
            self.log_event(t, level, f"run stopped: {reason}")
            end = {
                "reason": str(reason),
                "status": status,
                "steps": str(self.steps),
                "t_end": repr(float(t)),
            }
            if self.record_wall_time:
                end["wall_s"] = repr(round(time.perf_counter() - self._wall0, 6))
            self._writer.add_metadata(META_END, end)
            self._writer.finish()
            finished = True
        finally:
            self.closed = True
            self._stream.close()
            atexit.unregister(self._atexit_close)
            # An unfinished file keeps its .partial name: a reader must not mistake it for
            # a complete log (its flushed chunks remain recoverable).
            if finished:
                os.replace(self.partial_path, self.path)

    def _atexit_close(self) -> None:
        with contextlib.suppress(Exception):
            self.close(reason="interrupted: process exited before the run finished")

    # ------------------------------------------------------------------ geodesy
    def _geodetic(self, xy: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        import pymap3d

        if self.origin is None:
            raise RunError("RunRecorder: geodetic positions need the mission's origin")
        lat0, lon0, h0 = self.origin
        e = np.asarray(xy, dtype=float)[:, 0]
        n = np.asarray(xy, dtype=float)[:, 1]
        lat, lon, alt = pymap3d.enu2geodetic(e, n, np.full_like(e, z), lat0, lon0, h0)
        return np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)

    def _ring(self, xy: np.ndarray) -> list[list[float]]:
        """A closed GeoJSON ring [[lon, lat], ...] of an ENU polygon (V, 2)."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        pts = np.vstack([pts, pts[:1]])
        lat, lon, _ = self._geodetic(pts, 0.0)
        return [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]

    def _log_geojson(self, t: float) -> None:
        p = self.problem
        features: list[dict[str, Any]] = []

        def polygon(name: str, ring_xy: np.ndarray, rgba: str) -> None:
            features.append(
                {
                    "type": "Feature",
                    "properties": {"name": name, "style": {"color": rgba}},
                    "geometry": {"type": "Polygon", "coordinates": [self._ring(ring_xy)]},
                }
            )

        if p.area is not None:
            polygon("area", p.area, "#1f77b4")
        angles = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
        for k, (cx, cy, r) in enumerate(p.no_fly_circles):
            circle = np.column_stack([cx + r * np.cos(angles), cy + r * np.sin(angles)])
            polygon(f"no-fly circle {k + 1}", circle, "#d62728")
        for k, poly in enumerate(p.no_fly_polygons):
            polygon(f"no-fly polygon {k + 1}", poly, "#d62728")
        for k, poly in enumerate(p.holes):
            polygon(f"hole {k + 1}", poly, "#8c564b")
        lat, lon, _ = self._geodetic(np.asarray(p.start[:2]).reshape(1, 2), 0.0)
        features.append(
            {
                "type": "Feature",
                "properties": {"name": "start"},
                "geometry": {"type": "Point", "coordinates": [float(lon[0]), float(lat[0])]},
            }
        )
        if len(self._path_xy) >= 2:
            la, lo, _ = self._geodetic(np.array(self._path_xy), 0.0)
            features.append(
                {
                    "type": "Feature",
                    "properties": {"name": "path", "style": {"color": "#ff7f0e"}},
                    "geometry": {
                        "type": "LineString",
                        "coordinates": [[float(a), float(b)] for a, b in zip(lo, la, strict=True)],
                    },
                }
            )
        collection = {"type": "FeatureCollection", "features": features}
        self._write(
            TOPIC_GEOJSON,
            "foxglove.GeoJSON",
            t,
            {"geojson": json.dumps(msg.to_json_value(collection), separators=(",", ":"))},
        )


def block_sum(mass: np.ndarray, max_side: int) -> tuple[np.ndarray, int]:
    """Sum (ny, nx) cell masses over f x f blocks, f the smallest factor that brings both
    sides to at most ``max_side`` (the array is zero-padded to whole blocks).  Block sums
    keep the total mass, and every block's mass, exact.  Returns (coarse, f)."""
    ny, nx = mass.shape
    f = max(1, math.ceil(max(ny, nx) / max(1, max_side)))
    if f == 1:
        return mass, 1
    py, px = -ny % f, -nx % f
    padded = np.pad(mass, ((0, py), (0, px)))
    coarse = padded.reshape((ny + py) // f, f, (nx + px) // f, f).sum(axis=(1, 3))
    return coarse, f


# ---------------------------------------------------------------------- stop reasons
@contextlib.contextmanager
def sigterm_as_exception() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP raise :class:`Terminated` and SIGINT
    KeyboardInterrupt in the main thread, so the recorder's ``__exit__``/``finally`` runs
    and finalises the file.  Kept for compatibility: it is
    :func:`uavmission.util.signals.stop_on_signals`."""
    with stop_on_signals():
        yield
