"""Read a run log written by :class:`~uavmission.recording.recorder.RunRecorder`.

The whole file is read in one pass with ``mcap``'s stream reader, validating the magic at
both ends, every chunk's CRC and the data-section CRC, so a truncated or corrupted file is
refused rather than half-read.  Bad files raise :class:`~uavmission.errors.InputError` with
one line naming the file.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Attachment, Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from uavmission.core.mixture import GaussianMixture
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners.base import CoverageProblem
from uavmission.recording import recorder as rec
from uavmission.recording.messages import decode_grid
from uavmission.recording.schemas import LOG_LEVEL_NAMES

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


def _read_records(path: Path, salvage: bool = False) -> tuple[list[Any], str | None]:
    """All records of the file, CRCs validated, and None; truncation/corruption raise
    InputError.  With ``salvage``, the records before the first damaged one and a note
    saying what was lost instead (a killed run's chunks up to its last flush)."""
    records: list[Any] = []
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
            if head != b"\x89MCAP0\r\n":
                raise _bad(path, "not an MCAP file (bad magic bytes)")
            fh.seek(0)
            for record in StreamReader(fh, validate_crcs=True).records:
                records.append(record)
    except InputError:
        raise
    except OSError as exc:
        raise _bad(path, f"cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # mcap raises many types (EndOfFile, struct.error, CRC ...)
        if not salvage:
            raise _bad(path, f"corrupt or truncated MCAP file ({_detail(exc)})") from None
        return records, f"salvaged: the log ends early ({_detail(exc)})"
    has_end = any(isinstance(r, Footer) for r in records) and any(
        isinstance(r, DataEnd) for r in records
    )
    if not has_end:
        if not salvage:
            raise _bad(path, "truncated MCAP file (no footer)")
        return records, "salvaged: the log has no footer"
    return records, None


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


def read_run(path: str | os.PathLike[str], *, salvage: bool = False) -> RunLog:
    """Read a run folder (its ``run.mcap``) or an ``.mcap`` file written by RunRecorder.

    ``salvage`` reads a damaged or unfinished log (e.g. ``run.mcap.partial`` of a killed
    run) up to its first bad record; the result's ``status`` is then ``salvaged``.
    """
    file = resolve_run_path(path, salvage)
    records, salvage_note = _read_records(file, salvage)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    for record in records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
            messages.setdefault(record.topic, [])
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise _bad(file, f"message on unknown channel {record.channel_id}")
            if channel.message_encoding != "json":
                continue  # foreign encodings are not ours to decode
            try:
                payload = json.loads(record.data)
            except ValueError:
                raise _bad(file, f"{channel.topic}: message is not valid JSON") from None
            messages[channel.topic].append((record.log_time / 1e9, payload))
        elif isinstance(record, Attachment):
            attachments[record.name] = bytes(record.data)
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)

    if rec.META_RUN not in metadata or rec.ATTACH_PROBLEM not in attachments:
        raise _bad(file, "not a uavmission run log (no uavmission.run metadata)")
    try:
        problem_json = json.loads(attachments[rec.ATTACH_PROBLEM])
    except ValueError:
        raise _bad(file, f"attachment {rec.ATTACH_PROBLEM} is not valid JSON") from None
    _check_problem(file, problem_json)
    topic_schema = {
        c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "")
        for c in channels.values()
    }
    for topic in messages:
        messages[topic].sort(key=lambda item: item[0])  # stable: keeps write order per time
    run_info = metadata[rec.META_RUN]
    end = metadata.get(rec.META_END, {})
    if salvage_note is not None:
        end = {"reason": salvage_note, "status": "salvaged"}
    return RunLog(
        path=file,
        mission_name=run_info.get("mission_name", ""),
        mission_text=attachments.get(rec.ATTACH_MISSION, b"").decode("utf-8", "replace"),
        settings=metadata.get(rec.META_SETTINGS, {}),
        versions=metadata.get(rec.META_VERSIONS, {}),
        run_info=run_info,
        end=end,
        problem_json=problem_json,
        schemas=topic_schema,
        messages=messages,
        attachments=attachments,
        metadata=metadata,
    )
