"""JSON schemas for the MCAP channels: Foxglove's well-known types and our own ``/metrics``.

Foxglove recognises a channel by its schema *name* (``foxglove.Grid`` ...) and decodes JSON
messages with the schema's field names, so the names below follow Foxglove's message-schema
reference (docs.foxglove.dev/docs/visualization/message-schemas).  The schemas are built from
small shared pieces (time, pose, colour) so every type spells the common parts identically.
Bytes fields (``Grid.data``) are base64 strings marked ``"contentEncoding": "base64"``.

Only the primitives this package draws (lines, cylinders) are spelled out in full inside
``foxglove.SceneEntity``; the other primitive arrays are declared as arrays of objects, which
Foxglove accepts (it reads the fields it knows).
"""

from __future__ import annotations

import json
from typing import Any

Schema = dict[str, Any]

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

# Foxglove's numeric enums, as integers on the wire.
LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
LOG_LEVEL_NAMES = {v: k for k, v in LOG_LEVELS.items()}
LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
NUMERIC_TYPES = {
    "uint8": 1, "int8": 2, "uint16": 3, "int16": 4,
    "uint32": 5, "int32": 6, "float32": 7, "float64": 8,
}  # fmt: skip


def _num(description: str = "") -> Schema:
    return {"type": "number", "description": description} if description else {"type": "number"}


def _str(description: str) -> Schema:
    return {"type": "string", "description": description}


def _obj(title: str, properties: dict[str, Schema], description: str = "") -> Schema:
    out: Schema = {"title": title, "type": "object", "properties": properties}
    if description:
        out["description"] = description
    return out


def _array(items: Schema, description: str = "") -> Schema:
    out: Schema = {"type": "array", "items": items}
    if description:
        out["description"] = description
    return out


def _enum(title: str, values: dict[str, int]) -> Schema:
    return {"title": title, "oneOf": [{"title": k.upper(), "const": v} for k, v in values.items()]}


def _time(description: str = "Timestamp") -> Schema:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _duration(description: str) -> Schema:
    return {
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _xyz(title: str) -> Schema:
    return _obj(title, {"x": _num(), "y": _num(), "z": _num()})


def _vector2() -> Schema:
    return _obj("foxglove.Vector2", {"x": _num(), "y": _num()})


def _quaternion() -> Schema:
    return _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})


def _pose() -> Schema:
    return _obj(
        "foxglove.Pose", {"position": _xyz("foxglove.Vector3"), "orientation": _quaternion()}
    )


def _color() -> Schema:
    return _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})


def _line_primitive() -> Schema:
    return _obj(
        "foxglove.LinePrimitive",
        {
            "type": _enum(
                "foxglove.LineType",
                {"line_strip": LINE_STRIP, "line_loop": LINE_LOOP, "line_list": LINE_LIST},
            ),
            "pose": _pose(),
            "thickness": _num("Line thickness"),
            "scale_invariant": {"type": "boolean"},
            "points": _array(_xyz("foxglove.Point3")),
            "color": _color(),
            "colors": _array(_color()),
            "indices": _array({"type": "integer", "minimum": 0}),
        },
    )


def _cylinder_primitive() -> Schema:
    return _obj(
        "foxglove.CylinderPrimitive",
        {
            "pose": _pose(),
            "size": _xyz("foxglove.Vector3"),
            "bottom_scale": _num(),
            "top_scale": _num(),
            "color": _color(),
        },
    )


def _scene_entity() -> Schema:
    loose = _array({"type": "object"})
    return _obj(
        "foxglove.SceneEntity",
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": _str("Frame of reference"),
            "id": _str("Identifier; an entity replaces any prior one with the same id"),
            "lifetime": _duration("Zero: visible until replaced or deleted"),
            "frame_locked": {"type": "boolean"},
            "metadata": _array(
                _obj("foxglove.KeyValuePair", {"key": _str("Key"), "value": _str("Value")})
            ),
            "arrows": loose,
            "cubes": loose,
            "spheres": loose,
            "cylinders": _array(_cylinder_primitive()),
            "lines": _array(_line_primitive()),
            "triangles": loose,
            "texts": loose,
            "models": loose,
        },
    )


def _foxglove_schemas() -> dict[str, Schema]:
    frame_transform = _obj(
        "foxglove.FrameTransform",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": _str("Name of the parent frame"),
            "child_frame_id": _str("Name of the child frame"),
            "translation": _xyz("foxglove.Vector3"),
            "rotation": _quaternion(),
        },
        "A transform between two reference frames in 3D space",
    )
    pose_in_frame = _obj(
        "foxglove.PoseInFrame",
        {"timestamp": _time(), "frame_id": _str("Frame of reference"), "pose": _pose()},
        "A timestamped pose in a named frame",
    )
    scene_update = _obj(
        "foxglove.SceneUpdate",
        {
            "deletions": _array(
                _obj(
                    "foxglove.SceneEntityDeletion",
                    {
                        "timestamp": _time(),
                        "type": _enum(
                            "foxglove.SceneEntityDeletionType", {"matching_id": 0, "all": 1}
                        ),
                        "id": _str("Identifier which must match if type is MATCHING_ID"),
                    },
                )
            ),
            "entities": _array(_scene_entity()),
        },
        "An update to the entities displayed in a 3D scene",
    )
    grid = _obj(
        "foxglove.Grid",
        {
            "timestamp": _time("Timestamp of grid"),
            "frame_id": _str("Frame of reference"),
            "pose": _pose(),
            "column_count": {"type": "integer", "minimum": 0},
            "cell_size": _vector2(),
            "row_stride": {"type": "integer", "minimum": 0},
            "cell_stride": {"type": "integer", "minimum": 0},
            "fields": _array(
                _obj(
                    "foxglove.PackedElementField",
                    {
                        "name": _str("Name of the field"),
                        "offset": {"type": "integer", "minimum": 0},
                        "type": _enum("foxglove.NumericType", {"unknown": 0, **NUMERIC_TYPES}),
                    },
                )
            ),
            "data": {
                "type": "string",
                "contentEncoding": "base64",
                "description": "Cell data in row-major (y-major) order",
            },
        },
        "A 2D grid of data",
    )
    location_fix = _obj(
        "foxglove.LocationFix",
        {
            "timestamp": _time(),
            "frame_id": _str("Frame for the sensor"),
            "latitude": _num("Latitude in degrees"),
            "longitude": _num("Longitude in degrees"),
            "altitude": _num("Altitude in meters"),
            "position_covariance": {
                "type": "array",
                "items": {"type": "number"},
                "minItems": 9,
                "maxItems": 9,
            },
            "position_covariance_type": _enum(
                "foxglove.PositionCovarianceType",
                {"unknown": 0, "approximated": 1, "diagonal_known": 2, "known": 3},
            ),
        },
        "A navigation satellite fix",
    )
    geojson = _obj(
        "foxglove.GeoJSON",
        {"geojson": _str("GeoJSON data encoded as a UTF-8 string")},
        "GeoJSON data for annotating maps",
    )
    log = _obj(
        "foxglove.Log",
        {
            "timestamp": _time("Timestamp of log message"),
            "level": _enum("foxglove.LogLevel", LOG_LEVELS),
            "message": _str("Log message"),
            "name": _str("Process or node name"),
            "file": _str("Filename"),
            "line": {"type": "integer", "minimum": 0},
        },
        "A log message",
    )
    return {
        s["title"]: s
        for s in (frame_transform, pose_in_frame, scene_update, grid, location_fix, geojson, log)
    }


def _metrics_schema() -> Schema:
    """One message per planner step; unknown numeric extras are allowed (planner ``extras``)."""
    return {
        "title": METRICS_SCHEMA_NAME,
        "description": "Planner step metrics (uavmission)",
        "type": "object",
        "properties": {
            "timestamp": _time("Simulation time of the step"),
            "step": {"type": "integer", "minimum": 0, "description": "Planner step index k"},
            "t": _num("Simulation time (s)"),
            "x": _num("Position east (m)"),
            "y": _num("Position north (m)"),
            "vx": _num("Velocity east (m/s)"),
            "vy": _num("Velocity north (m/s)"),
            "ax": _num("Commanded acceleration east (m/s^2)"),
            "ay": _num("Commanded acceleration north (m/s^2)"),
            "speed": _num("|v| (m/s)"),
            "accel": _num("|a| (m/s^2)"),
            "coverage": {"type": ["number", "null"], "description": "H_k (2.20)"},
            "solve_time_ms": {"type": ["number", "null"], "description": "Solver wall time"},
            "status": {"type": "string", "description": "Solver status text"},
            "success": {"type": "boolean", "description": "False when a fallback was used"},
            "iterations": {"type": "integer", "minimum": 0},
            "objective": {"type": ["number", "null"]},
        },
        "additionalProperties": {"type": ["number", "string", "boolean", "null"]},
    }


METRICS_SCHEMA_NAME = "uavmission.Metrics"
FOXGLOVE_SCHEMAS: dict[str, Schema] = _foxglove_schemas()
SCHEMAS: dict[str, Schema] = {**FOXGLOVE_SCHEMAS, METRICS_SCHEMA_NAME: _metrics_schema()}


def schema_for(name: str, schema: Schema | None = None) -> Schema:
    """The schema registered under ``name``; else ``schema``; else an open object schema."""
    if name in SCHEMAS:
        return SCHEMAS[name]
    if schema is not None:
        return schema
    return {"title": name, "type": "object"}


def schema_bytes(schema: Schema) -> bytes:
    """Canonical JSON bytes (sorted keys) so identical runs write identical schema records."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode("utf-8")
