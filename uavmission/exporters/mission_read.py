"""Reading a mission file back for a flight: QGC ``.plan`` (JSON) or ``QGC WPL 110``.

Only the items an export writes are understood — ``NAV_TAKEOFF`` (22), ``NAV_WAYPOINT``
(16, param2 the acceptance radius), ``DO_CHANGE_SPEED`` (178, param2 the speed for the
legs that follow), ``NAV_RETURN_TO_LAUNCH`` (20) and ``NAV_LAND`` (21), positions in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3); anything else is an ``InputError`` naming the file
and the item, as is a value that is not a finite number where one is needed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.errors import InputError, Problem
from uavmission.exporters.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
)
from uavmission.exporters.qgc_wpl import HEADER

MAX_FILE_BYTES = 20_000_000
MAX_ITEMS = 100_000


@dataclass(frozen=True)
class FlightPlan:
    """The waypoints of a mission file, in flight order.

    Parameters
    ----------
    file : str
        The file's name in messages.
    lat, lon, alt : numpy.ndarray
        (n,) WGS84 degrees and metres above home of the takeoff point and every waypoint.
    acceptance : numpy.ndarray
        (n,) acceptance radius of each (m); 0 = the autopilot's default. Entry 0 (the
        takeoff) is unused.
    speed : numpy.ndarray
        (n,) the speed in force while flying to each waypoint (m/s); NaN = the
        autopilot's default cruise speed. Entry 0 is unused.
    end : str
        ``"rtl"``, ``"land"`` or ``"hold"``.
    source : dict or None
        The ``uavmission`` block a ``.plan`` export embeds (the source run's figures).
    """

    file: str
    lat: np.ndarray
    lon: np.ndarray
    alt: np.ndarray
    acceptance: np.ndarray
    speed: np.ndarray
    end: str
    source: dict[str, Any] | None = None

    def __len__(self) -> int:
        return len(self.lat)


def _number(value: Any, file: str, where: str, *, allow_nan: bool = False) -> float:
    if value is None and allow_nan:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(Problem(file, f"must be a number, got {value!r}", where))
    v = float(value)
    if not math.isfinite(v) and not (allow_nan and math.isnan(v)):
        raise InputError(Problem(file, f"must be a finite number, got {value!r}", where))
    return v


def _assemble(file: str, items: list[tuple[str, int, int, list[float]]],
              source: dict[str, Any] | None) -> FlightPlan:
    """``items``: (where, command, frame, 7 params) in order -> the plan."""
    lat, lon, alt, acc, speed = [], [], [], [], []
    current = math.nan
    end = "hold"
    for where, cmd, frame, p in items:
        if end != "hold":
            raise InputError(Problem(file, "an item after the mission's end (RTL / land) is "
                                           "not flown by this simulation", where))
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            s = _number(p[1], file, f"{where}.params[1]")
            current = s if s > 0 else math.nan  # PX4: ≤ 0 restores the default cruise
            continue
        if cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            end = "rtl"
            continue
        if cmd not in (MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND):
            raise InputError(Problem(file, f"command {cmd} is not one this simulation flies "
                                           "(16 waypoint, 22 takeoff, 178 speed, 20 RTL, "
                                           "21 land)", f"{where}.command"))
        if frame != MAV_FRAME_GLOBAL_RELATIVE_ALT:
            raise InputError(Problem(file, f"frame {frame}: positions must be relative to "
                                           "home (frame 3)", f"{where}.frame"))
        if (cmd == MAV_CMD_NAV_TAKEOFF) != (not lat):
            raise InputError(Problem(file, "the mission must start with one takeoff (22) and "
                                           "have no other", f"{where}.command"))
        la = _number(p[4], file, f"{where}.params[4]")
        lo = _number(p[5], file, f"{where}.params[5]")
        if not (-90 <= la <= 90 and -180 <= lo <= 180):
            raise InputError(Problem(file, f"({la:g}, {lo:g}) is not a latitude and "
                                           "longitude in degrees", f"{where}.params"))
        if cmd == MAV_CMD_NAV_LAND:
            end = "land"
            continue
        a = _number(p[1], file, f"{where}.params[1]", allow_nan=True)
        lat.append(la)
        lon.append(lo)
        alt.append(_number(p[6], file, f"{where}.params[6]"))
        acc.append(a if math.isfinite(a) and a > 0 else 0.0)
        speed.append(current)
    if len(lat) < 2:
        raise InputError(Problem(file, "needs a takeoff and at least one waypoint"))
    return FlightPlan(file, np.array(lat), np.array(lon), np.array(alt), np.array(acc),
                      np.array(speed), end, source)


def _read_plan(path: Path, text: str) -> FlightPlan:
    file = str(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(Problem(file, f"not JSON: {exc.msg}", line=exc.lineno)) from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise InputError(Problem(file, "not a QGC plan (fileType must be \"Plan\")",
                                 "fileType"))
    mission = doc.get("mission")
    raw = mission.get("items") if isinstance(mission, dict) else None
    if not isinstance(raw, list) or len(raw) > MAX_ITEMS:
        raise InputError(Problem(file, f"must be a list of at most {MAX_ITEMS} items",
                                 "mission.items"))
    items = []
    for k, it in enumerate(raw):
        where = f"mission.items[{k}]"
        if not isinstance(it, dict) or it.get("type") != "SimpleItem":
            raise InputError(Problem(file, "only SimpleItem items are flown (a survey or "
                                           "complex item is not)", f"{where}.type"))
        params = it.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise InputError(Problem(file, "must be a list of 7 numbers or null",
                                     f"{where}.params"))
        cmd, frame = it.get("command"), it.get("frame")
        if not isinstance(cmd, int) or not isinstance(frame, int):
            raise InputError(Problem(file, "command and frame must be integers", where))
        items.append((where, cmd, frame, params))
    source = doc.get("uavmission") if isinstance(doc.get("uavmission"), dict) else None
    return _assemble(file, items, source)


def _read_wpl(path: Path, text: str) -> FlightPlan:
    file = str(path)
    lines = text.splitlines()
    items = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split("\t")
        if len(fields) != 12:
            raise InputError(Problem(file, f"expected 12 TAB-separated fields, got "
                                           f"{len(fields)}", line=n))
        try:
            index, cmd, frame = int(fields[0]), int(fields[3]), int(fields[2])
            params: list[Any] = [float(f) for f in fields[4:11]]
        except ValueError:
            raise InputError(Problem(file, "not a row of numbers", line=n)) from None
        if index == 0:
            continue  # the planned home
        items.append((f"line {n}", cmd, frame, params))
        if len(items) > MAX_ITEMS:
            raise InputError(Problem(file, f"more than {MAX_ITEMS} items"))
    return _assemble(file, items, None)


def read_flight_plan(path: str | Path) -> FlightPlan:
    """Read a ``.plan`` or a ``.waypoints`` (``QGC WPL 110``) file for a flight.

    Parameters
    ----------
    path : str or pathlib.Path
        The file (the format is told by its first character / header, not its name).

    Returns
    -------
    FlightPlan

    Raises
    ------
    InputError
        Naming the file (and the item or line) for a missing, unreadable or too large
        file, an unknown format, or an item this simulation does not fly.
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise InputError(Problem(str(path), f"larger than {MAX_FILE_BYTES} bytes"))
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(Problem(str(path), f"cannot read the mission file ({exc})")) from None
    if text.lstrip().startswith("{"):
        return _read_plan(path, text)
    if text.startswith(HEADER):
        return _read_wpl(path, text)
    raise InputError(Problem(str(path), f"neither a QGC .plan (JSON) nor a {HEADER} file"))
