"""Read a run log written by :class:`~uavmission.recording.recorder.RunRecorder`.

The whole file is read in one pass with ``mcap``'s stream reader, validating the magic at
both ends, every chunk's CRC and the data-section CRC; the reader then checks what the
stream reader does not: no bytes after the end magic, the summary section's CRC, and that
the file is ours (``uavmission.run`` metadata and ``problem.json``, a header naming
uavmission, our log format, only ``jsonschema`` schemas and ``json`` messages, the built-in
schemas byte for byte and each standard topic on its own schema, and a ``uavmission.end``
step count equal to the ``/metrics`` rows).  So a truncated, corrupted, appended-to or
foreign file is refused rather than half-read.  Bad files raise
:class:`~uavmission.errors.InputError` with one line naming the file.  ``salvage`` lifts
only the damage checks (a lost tail, stray bytes, a bad summary), never the checks that the
file is ours.
"""

from __future__ import annotations

import io
import json
import math
import os
import zlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import (
    Attachment,
    Channel,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader

from uavmission.core.mixture import GaussianMixture
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners.base import CoverageProblem
from uavmission.recording import recorder as rec
from uavmission.recording.messages import decode_grid
from uavmission.recording.schemas import (
    LOG_LEVEL_NAMES,
    MESSAGE_ENCODING,
    METRICS_SCHEMA_NAME,
    SCHEMA_ENCODING,
    SCHEMAS,
    schema_bytes,
)

RUN_FILE = "run.mcap"


@dataclass(frozen=True)
class Event:
    """One ``/log`` entry."""

    t: float
    level: str  # debug, info, warning, error, fatal
    message: str


@dataclass(frozen=True)
class GridSnapshot:
    """One ``/map/uncertainty`` grid: cell masses (ny, nx) from ``origin`` in cells of ``cell``."""

    t: float
    kind: str  # "prior" or "remaining"
    mass: np.ndarray
    origin: tuple[float, float]
    cell: float


@dataclass
class RunLog:
    """Everything in one run log, decoded."""

    path: Path
    mission_name: str
    mission_text: str
    settings: dict[str, str]
    versions: dict[str, str]
    run_info: dict[str, str]
    end: dict[str, str]
    problem_json: dict[str, Any]
    schemas: dict[str, str]  # topic -> schema name
    messages: dict[str, list[tuple[float, dict[str, Any]]]]  # topic -> [(t, payload)]
    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    label_override: str | None = None  # set by a report when two runs share a label

    # -------------------------------------------------------------- topics
    def has(self, *topics: str) -> bool:
        """True when every topic has at least one message."""
        return all(self.messages.get(t) for t in topics)

    def topic(self, name: str) -> list[tuple[float, dict[str, Any]]]:
        return self.messages.get(name, [])

    def message_counts(self) -> dict[str, int]:
        return {t: len(v) for t, v in self.messages.items()}

    # -------------------------------------------------------------- run facts
    @property
    def planner(self) -> str:
        return self.settings.get("planner", "?")

    @property
    def label(self) -> str:
        """Legend label: mission and planner (plus the command mode when simulated)."""
        if self.label_override:
            return self.label_override
        parts = [self.mission_name or self.path.stem, self.planner]
        if "command" in self.settings:
            parts.append(self.settings["command"])
        return " / ".join(parts)

    @property
    def status(self) -> str:
        return self.end.get("status", "unknown")

    @property
    def stop_reason(self) -> str:
        return self.end.get("reason", "")

    @property
    def wall_s(self) -> float:
        return _float(self.end.get("wall_s"))

    @property
    def mission_bytes(self) -> bytes:
        """The mission file exactly as attached (``mission_text`` is its UTF-8 decoding)."""
        return self.attachments.get(rec.ATTACH_MISSION, b"")

    @cached_property
    def metrics(self) -> list[dict[str, Any]]:
        return [payload for _, payload in self.topic(rec.TOPIC_METRICS)]

    def metric(self, key: str) -> np.ndarray:
        """One ``/metrics`` field per step as floats (NaN where missing or null)."""
        return np.array([_float(row.get(key)) for row in self.metrics], dtype=float)

    @cached_property
    def trajectory(self) -> Trajectory:
        rows = self.metrics
        t = np.array([float(r["t"]) for r in rows], dtype=float)
        states = np.array(
            [[_float(r.get(k)) for k in ("x", "y", "vx", "vy")] for r in rows], dtype=float
        ).reshape(-1, 4)
        controls = np.array(
            [[_float(r.get(k)) for k in ("ax", "ay")] for r in rows], dtype=float
        ).reshape(-1, 2)
        coverage = np.array([_float(r.get("coverage")) for r in rows], dtype=float)
        return Trajectory(t, states, controls, coverage if len(rows) else np.zeros(0))

    @cached_property
    def events(self) -> list[Event]:
        return [
            Event(t, LOG_LEVEL_NAMES.get(int(p.get("level", 0)), "unknown"), str(p["message"]))
            for t, p in self.topic(rec.TOPIC_LOG)
        ]

    @cached_property
    def grids(self) -> list[GridSnapshot]:
        out = []
        for t, p in self.topic(rec.TOPIC_MAP):
            fields = decode_grid(p)
            values = fields.get("uncertainty", next(iter(fields.values())))
            mass = values * float(p.get("mass_per_unit", 1.0))
            pos = p["pose"]["position"]
            out.append(
                GridSnapshot(
                    t,
                    str(p.get("kind", "remaining")),
                    mass,
                    (float(pos["x"]), float(pos["y"])),
                    float(p["cell_size"]["x"]),
                )
            )
        return out

    def grid_fields(
        self, topic: str
    ) -> list[tuple[float, dict[str, np.ndarray], tuple[float, float], float]]:
        """Every foxglove.Grid on ``topic``: (t, fields (ny, nx) by name, corner, cell size)."""
        out = []
        for t, p in self.topic(topic):
            pos = p["pose"]["position"]
            corner = (float(pos["x"]), float(pos["y"]))
            out.append((t, decode_grid(p), corner, float(p["cell_size"]["x"])))
        return out

    @property
    def remaining(self) -> list[GridSnapshot]:
        return [g for g in self.grids if g.kind == "remaining"]

    # -------------------------------------------------------------- the map
    @cached_property
    def mixture(self) -> GaussianMixture:
        m = self.problem_json["mixture"]
        return GaussianMixture(
            np.array(m["weights"], dtype=float),
            np.array(m["means"], dtype=float),
            np.array(m["covs"], dtype=float),
        )

    @property
    def origin(self) -> tuple[float, float, float] | None:
        o = self.problem_json.get("origin")
        return None if o is None else (float(o[0]), float(o[1]), float(o[2]))

    @cached_property
    def problem(self) -> CoverageProblem:
        """The coverage problem the run was planned on, rebuilt from ``problem.json``."""
        p = self.problem_json
        area = p.get("area")
        return CoverageProblem(
            mixture=self.mixture,
            radius=float(p["radius"]),
            max_speed=float(p["max_speed"]),
            max_accel=float(p["max_accel"]),
            sample_time=float(p["sample_time"]),
            duration=float(p["duration"]),
            start=np.array(p["start"], dtype=float),
            bounds=tuple(float(b) for b in p["bounds"]),  # type: ignore[arg-type]
            cell_size=float(p["cell_size"]),
            area=None if area is None else np.array(area, dtype=float),
            no_fly_circles=tuple(tuple(float(v) for v in c) for c in p["no_fly_circles"]),  # type: ignore[misc]
            no_fly_polygons=tuple(np.array(q, dtype=float) for q in p["no_fly_polygons"]),
            holes=tuple(np.array(q, dtype=float) for q in p.get("holes", [])),
        )


def _float(value: Any) -> float:
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def resolve_run_path(path: str | os.PathLike[str], salvage: bool = False) -> Path:
    """``path`` itself if it is a file, else ``path/run.mcap`` (with ``salvage``, also
    ``path/run.mcap.partial``, the file of a run that was killed); InputError if missing."""
    p = Path(path)
    if p.is_dir():
        candidate = p / RUN_FILE
        if candidate.is_file():
            return candidate
        partial = p / (RUN_FILE + ".partial")
        if partial.is_file():
            if salvage:
                return partial
            raise InputError(
                Problem(
                    str(partial),
                    "run log was never finalised (the process was killed); "
                    "use --salvage to read what was written",
                )
            )
        raise InputError(Problem(str(p), f"no {RUN_FILE} in this run folder"))
    if not p.exists():
        raise InputError(Problem(str(p), "no such run folder or .mcap file"))
    return p


def _bad(path: Path, message: str) -> InputError:
    return InputError(Problem(str(path), message))


def _detail(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


MAGIC = b"\x89MCAP0\r\n"
# Footer record: opcode (1), length (8), summary_start (8), summary_offset_start (8), crc (4).
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


def _read_records(path: Path, salvage: bool = False) -> tuple[list[Any], str | None]:
    """All records of the file, CRCs validated, and None; truncation, corruption or bytes
    after the end magic raise InputError.  With ``salvage``, the records before the first
    damaged one and a note saying what was lost instead (a killed run's chunks up to its
    last flush)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _bad(path, f"cannot read: {exc.strerror or exc}") from None
    if not data:
        raise _bad(path, "empty file, not an MCAP run log")
    if not data.startswith(MAGIC):
        raise _bad(path, "not an MCAP file (bad magic bytes)")
    stream = io.BytesIO(data)
    records: list[Any] = []
    try:
        for record in StreamReader(stream, validate_crcs=True).records:
            records.append(record)
    except Exception as exc:  # mcap raises many types (EndOfFile, struct.error, CRC ...)
        if not salvage:
            raise _bad(path, f"corrupt or truncated MCAP file ({_detail(exc)})") from None
        return _data_section(records), f"salvaged: the log ends early ({_detail(exc)})"
    # The stream reader stops at the end magic: anything after it (a second writer, an
    # append) would otherwise go unnoticed.
    stray = len(data) - stream.tell()
    if not any(isinstance(r, DataEnd) for r in records):
        if not salvage:
            raise _bad(path, "corrupt MCAP file (footer without a data-end record)")
        return _data_section(records), "salvaged: the log has no data-end record"
    if stray:
        problem = f"{stray} stray bytes after the MCAP end magic"
        if not salvage:
            raise _bad(path, f"{problem} (written to by two runs, or appended to?)")
        return _data_section(records), f"salvaged: {problem} ignored"
    if not _summary_crc_ok(data, stream.tell(), records[-1]):
        if not salvage:
            raise _bad(path, "corrupt MCAP file (the summary section fails its CRC)")
        return _data_section(records), "salvaged: the summary section fails its CRC"
    return records, None


def _data_section(records: list[Any]) -> list[Any]:
    """The records before the data-end record: what salvage keeps (the summary section
    only repeats schemas and channels and indexes the rest)."""
    for k, record in enumerate(records):
        if isinstance(record, DataEnd):
            return records[:k]
    return records


def _summary_crc_ok(data: bytes, end: int, footer: Footer) -> bool:
    """The footer's CRC of the summary section (the stream reader checks only the data
    section's): the bytes from the summary start through the footer's offset fields."""
    if footer.summary_crc == 0:  # written without CRCs
        return True
    footer_start = end - len(MAGIC) - _FOOTER_SIZE
    start = footer.summary_start or footer_start
    if not 0 < start <= footer_start:
        return False
    return zlib.crc32(data[start : footer_start + _FOOTER_SIZE - 4]) == footer.summary_crc


_PROBLEM_KEYS = ("mixture", "radius", "max_speed", "max_accel", "sample_time", "duration",
                 "start", "bounds", "cell_size", "no_fly_circles", "no_fly_polygons")  # fmt: skip


def _check_problem(file: Path, problem: Any) -> None:
    """problem.json must describe a coverage problem (else the log is not one of ours)."""
    where = f"attachment {rec.ATTACH_PROBLEM}"
    if not isinstance(problem, dict):
        raise _bad(file, f"{where} is not a JSON object")
    missing = [k for k in _PROBLEM_KEYS if k not in problem]
    if missing:
        raise _bad(file, f"{where} lacks {', '.join(missing)}")
    m = problem["mixture"]
    try:
        GaussianMixture(
            np.array(m["weights"], dtype=float),
            np.array(m["means"], dtype=float),
            np.array(m["covs"], dtype=float),
        )
        bounds = [float(b) for b in problem["bounds"]]
        if len(bounds) != 4:
            raise ValueError("bounds must have 4 numbers")
    except (KeyError, TypeError, ValueError) as exc:
        raise _bad(file, f"{where}: invalid map ({_detail(exc)})") from None


# The schema the recorder writes on each of its own topics; any other schema on one of
# these topics means the file is not ours, whatever its metadata says.
TOPIC_SCHEMAS = {
    rec.TOPIC_TF: "foxglove.FrameTransform",
    rec.TOPIC_POSE: "foxglove.PoseInFrame",
    rec.TOPIC_HORIZON: "foxglove.SceneUpdate",
    rec.TOPIC_MAP: "foxglove.Grid",
    rec.TOPIC_FIX: "foxglove.LocationFix",
    rec.TOPIC_GEOJSON: "foxglove.GeoJSON",
    rec.TOPIC_METRICS: METRICS_SCHEMA_NAME,
    rec.TOPIC_LOG: "foxglove.Log",
}
_LIBRARY_PREFIX = "uavmission "  # the header's library field, see RunRecorder.__init__


@dataclass
class _Contents:
    """The records of one file sorted by kind, not yet decoded."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    raw_messages: list[Message] = field(default_factory=list)
    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def _sort_records(file: Path, records: list[Any]) -> _Contents:
    """Group the records; a schema or channel id seen twice must mean the same thing
    (chunks and the summary section repeat them)."""
    out = _Contents()
    if records and isinstance(records[0], Header):
        out.header = records[0]
    for record in records:
        if isinstance(record, Schema):
            if out.schemas.setdefault(record.id, record) != record:
                raise _bad(file, f"corrupt MCAP file (schema id {record.id} defined twice)")
        elif isinstance(record, Channel):
            if out.channels.setdefault(record.id, record) != record:
                raise _bad(file, f"corrupt MCAP file (channel id {record.id} defined twice)")
        elif isinstance(record, Message):
            out.raw_messages.append(record)
        elif isinstance(record, Attachment):
            out.attachments[record.name] = bytes(record.data)
        elif isinstance(record, Metadata):
            out.metadata[record.name] = dict(record.metadata)
    return out


def _check_ours(file: Path, c: _Contents, salvaged: bool) -> None:
    """Refuse a log uavmission did not write: our metadata and attachment, our header,
    our log format, and only the schemas and encodings the recorder writes."""
    if rec.META_RUN not in c.metadata or rec.ATTACH_PROBLEM not in c.attachments:
        if salvaged and c.header is not None and c.header.library.startswith(_LIBRARY_PREFIX):
            raise _bad(file, "nothing to salvage: the log ends before its run metadata")
        raise _bad(file, f"not a uavmission run log (no {rec.META_RUN} metadata)")
    header = c.header or Header(profile="", library="")
    if not header.library.startswith(_LIBRARY_PREFIX) or header.profile != rec.PROFILE:
        raise _bad(file, f"not a uavmission run log (written by {header.library!r} "
                         f"with profile {header.profile!r})")
    version = c.metadata[rec.META_RUN].get("format_version", "")
    if version != rec.FORMAT_VERSION:
        raise _bad(file, f"uavmission log format {version or '?'!r}; this version reads "
                         f"format {rec.FORMAT_VERSION!r}")
    for schema in c.schemas.values():
        _check_schema(file, schema)
    topics: set[str] = set()
    for channel in c.channels.values():
        where = f"channel {channel.topic}"
        if channel.topic in topics:
            raise _bad(file, f"{where} is registered twice")
        topics.add(channel.topic)
        if channel.message_encoding != MESSAGE_ENCODING:
            raise _bad(file, f"{where} has message encoding {channel.message_encoding!r}, "
                             f"not {MESSAGE_ENCODING!r}")
        schema = c.schemas.get(channel.schema_id)
        if schema is None:
            raise _bad(file, f"{where} has no schema (id {channel.schema_id})")
        expected = TOPIC_SCHEMAS.get(channel.topic, schema.name)
        if schema.name != expected:
            raise _bad(file, f"{where} has schema {schema.name!r}, not {expected!r}")


def _check_schema(file: Path, schema: Schema) -> None:
    """Our schemas byte for byte; a caller's own (``log_message``) a JSON Schema object."""
    where = f"schema {schema.name!r}"
    if schema.encoding != SCHEMA_ENCODING:
        raise _bad(file, f"{where} has encoding {schema.encoding!r}, not {SCHEMA_ENCODING!r}")
    if schema.name in SCHEMAS:
        # A change to a built-in schema must come with a new FORMAT_VERSION.
        if bytes(schema.data) != schema_bytes(SCHEMAS[schema.name]):
            raise _bad(file, f"{where} differs from the one uavmission log format "
                             f"{rec.FORMAT_VERSION} defines")
        return
    try:
        body = json.loads(schema.data)
    except ValueError:
        body = None
    if not isinstance(body, dict):
        raise _bad(file, f"{where} is not a JSON Schema object")


def _decode_messages(
    file: Path, c: _Contents
) -> dict[str, list[tuple[float, dict[str, Any]]]]:
    """topic -> [(t, payload)], each sorted by time (stable: keeps write order per time)."""
    messages: dict[str, list[tuple[float, dict[str, Any]]]] = {
        ch.topic: [] for ch in c.channels.values()
    }
    for record in c.raw_messages:
        channel = c.channels.get(record.channel_id)
        if channel is None:
            raise _bad(file, f"message on unknown channel {record.channel_id}")
        try:
            payload = json.loads(record.data)
        except ValueError:
            payload = None
        if not isinstance(payload, dict):
            raise _bad(file, f"{channel.topic}: message is not a JSON object")
        messages[channel.topic].append((record.log_time / 1e9, payload))
    for topic in messages:
        messages[topic].sort(key=lambda item: item[0])
    return messages


def _check_end(file: Path, log: RunLog) -> None:
    """A finalised log closes with uavmission.end, whose step count is its /metrics rows."""
    end = log.metadata.get(rec.META_END)
    if end is None or "status" not in end or "reason" not in end:
        raise _bad(file, f"finalised without complete {rec.META_END} metadata")
    rows = len(log.topic(rec.TOPIC_METRICS))
    if "steps" in end and end["steps"] != str(rows):
        raise _bad(file, f"{rec.META_END} says {end['steps']} steps but {rec.TOPIC_METRICS} "
                         f"holds {rows} messages")


def _check_decodable(file: Path, log: RunLog) -> None:
    """Decode what RunLog decodes on demand now, so a bad payload is one line here rather
    than a traceback in a report."""
    topic = rec.ATTACH_PROBLEM
    try:
        log.problem  # noqa: B018 - decoded for its errors
        topic = rec.TOPIC_METRICS
        log.trajectory  # noqa: B018
        topic = rec.TOPIC_LOG
        log.events  # noqa: B018
        topic = rec.TOPIC_MAP
        log.grids  # noqa: B018
        for name, schema in log.schemas.items():
            if schema == "foxglove.Grid":
                topic = name
                log.grid_fields(name)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise _bad(file, f"{topic}: cannot decode ({_detail(exc)})") from None


def read_run(path: str | os.PathLike[str], *, salvage: bool = False) -> RunLog:
    """Read a run folder (its ``run.mcap``) or an ``.mcap`` file written by RunRecorder.

    Parameters
    ----------
    path
        A run folder or an ``.mcap`` file.
    salvage
        Read a damaged or unfinished log (e.g. ``run.mcap.partial`` of a killed run, or a
        log followed by stray bytes) up to its first bad record; the result's ``status`` is
        then ``salvaged`` and ``stop_reason`` says what was lost.  A file uavmission did not
        write is refused all the same.

    Returns
    -------
    RunLog
        The decoded log.

    Raises
    ------
    InputError
        One line naming the file: missing, empty, not MCAP, truncated, corrupt (CRC),
        followed by stray bytes, or not a uavmission run log (metadata, header, log format,
        schemas or encodings not ours).
    """
    file = resolve_run_path(path, salvage)
    records, salvage_note = _read_records(file, salvage)
    contents = _sort_records(file, records)
    _check_ours(file, contents, salvaged=salvage_note is not None)
    try:
        problem_json = json.loads(contents.attachments[rec.ATTACH_PROBLEM])
    except ValueError:
        raise _bad(file, f"attachment {rec.ATTACH_PROBLEM} is not valid JSON") from None
    _check_problem(file, problem_json)
    schema_names = {s.id: s.name for s in contents.schemas.values()}
    metadata = contents.metadata
    end = metadata.get(rec.META_END, {})
    if salvage_note is not None:
        end = {"reason": salvage_note, "status": "salvaged"}
    run_info = metadata[rec.META_RUN]
    log = RunLog(
        path=file,
        mission_name=run_info.get("mission_name", ""),
        mission_text=contents.attachments.get(rec.ATTACH_MISSION, b"").decode("utf-8", "replace"),
        settings=metadata.get(rec.META_SETTINGS, {}),
        versions=metadata.get(rec.META_VERSIONS, {}),
        run_info=run_info,
        end=end,
        problem_json=problem_json,
        schemas={c.topic: schema_names[c.schema_id] for c in contents.channels.values()},
        messages=_decode_messages(file, contents),
        attachments=contents.attachments,
        metadata=metadata,
    )
    if salvage_note is None:
        _check_end(file, log)
    _check_decodable(file, log)
    return log
