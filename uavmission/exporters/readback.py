"""Reading a run back: a run folder, its ``trajectory.csv`` and a ``run.mcap`` run log.

A trajectory read back is checked as strictly as a mission file: every bad cell is an
``InputError`` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from uavmission.config.loader import LoadedMission, load_mission, load_mission_text
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError

MISSION_COPY = "mission.yaml"  # a run folder's byte-for-byte copy of its mission
TRAJECTORY_CSV = "trajectory.csv"
RUN_MCAP = "run.mcap"
# Columns the export uses: times, positions (the waypoints), velocities (their speeds) and
# accelerations (the trajectory's controls). Each must be a finite number on every row.
USED_COLUMNS = ("t", "x", "y", "vx", "vy", "ax", "ay")
# Read when present, not used by an export: H_k (2.20). NaN is what a run whose coverage
# metric failed writes (its summary says "failed"), so NaN is kept; ±inf is refused.
COVERAGE_COLUMN = "coverage"
_SHOWN_CHARS = 20  # of a bad cell in a message


def _cell(text: str) -> str:
    text = text.strip()
    return repr(text if len(text) <= _SHOWN_CHARS else text[:_SHOWN_CHARS] + "…")


def _csv_rows(path: Path) -> list[list[str]]:
    """The rows of ``path``; a missing, unreadable or empty file is an ``InputError``."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(Problem(str(path), f"cannot read the trajectory ({exc})")) from None
    if not rows:
        raise InputError(Problem(str(path), "empty file, expected a trajectory with a header "
                                            "row"))
    return rows


def _column_indices(header: list[str], file: str) -> dict[str, int]:
    """Column name -> index for the used columns and, when present, coverage."""
    header = [h.strip() for h in header]
    missing = [c for c in USED_COLUMNS if c not in header]
    if missing:
        raise InputError(Problem(file, f"missing column(s) {', '.join(missing)} "
                                       f"(header must start t,x,y,vx,vy,ax,ay,coverage)", line=1))
    return {c: header.index(c) for c in (*USED_COLUMNS, COVERAGE_COLUMN) if c in header}


def _parse_row(row: list[str], cols: dict[str, int], file: str, line: int) -> list[float]:
    """The values of ``cols`` in ``row``, each checked (finite; coverage may be NaN)."""
    if len(row) <= max(cols.values()):
        raise InputError(Problem(file, f"not a row of numbers: {len(row)} field(s), the "
                                       f"header has at least {max(cols.values()) + 1}",
                                 line=line))
    values = []
    for name, i in cols.items():
        try:
            value = float(row[i])
        except ValueError:
            raise InputError(Problem(file, f"not a row of numbers: {_cell(row[i])} is not a "
                                           "number", name, line=line)) from None
        if not math.isfinite(value) and not (name == COVERAGE_COLUMN and math.isnan(value)):
            raise InputError(Problem(file, f"must be a finite number, got {_cell(row[i])}",
                                     name, line=line))
        values.append(value)
    return values


def read_trajectory_csv(path: Path) -> Trajectory:
    """Read and check a run folder's ``trajectory.csv``.

    The header names the columns (``t,x,y,vx,vy,ax,ay,coverage``; ``simulate`` and
    search-and-track add more, which are not read). Every row is checked as a mission
    file is: each used column a finite number, the times strictly increasing.

    Parameters
    ----------
    path : pathlib.Path
        The CSV file.

    Returns
    -------
    Trajectory
        Times, states ``[x, y, vx, vy]``, controls ``[ax, ay]`` and, when the file has the
        column, the coverage H_k (2.20) of each row.

    Raises
    ------
    InputError
        Naming the file (and the line and column where there is one) for an unreadable or
        empty file, a missing column, a cell that is not a number, a NaN or infinite value
        in a used column (an infinite coverage too), fewer than two rows, or a time that
        does not increase.
    """
    name = str(path)
    rows = _csv_rows(path)
    cols = _column_indices(rows[0], name)
    data = np.array([_parse_row(row, cols, name, line)
                     for line, row in enumerate(rows[1:], start=2)], dtype=float)
    if len(data) < 2:
        raise InputError(Problem(name, f"need at least 2 trajectory rows, got {len(data)}"))
    named = dict(zip(cols, data.T, strict=True))
    steps = np.diff(named["t"])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))  # data row k + 1 (line k + 3) does not follow row k
        raise InputError(Problem(name, f"must increase from row to row, got "
                                       f"{named['t'][k + 1]:g} after {named['t'][k]:g}", "t",
                                 line=k + 3))
    return Trajectory(
        t=named["t"],
        states=np.stack([named[c] for c in ("x", "y", "vx", "vy")], axis=1),
        controls=np.stack([named["ax"], named["ay"]], axis=1),
        coverage=named.get(COVERAGE_COLUMN, np.zeros(0)),
    )


REFERENCE_COLUMNS = ("t", "ref_x", "ref_y", "ref_vx", "ref_vy")


def has_reference(path: Path) -> bool:
    """Whether the trajectory table at ``path`` is a flown run's (it has ``ref_x``, ...).

    Parameters
    ----------
    path : pathlib.Path
        A ``trajectory.csv``.

    Returns
    -------
    bool
    """
    header = _csv_rows(path)[0]
    return all(c in [h.strip() for h in header] for c in REFERENCE_COLUMNS)


def read_reference_csv(path: Path) -> Trajectory:
    """The planned reference of a flown run: the ``ref_x, ref_y, ref_vx, ref_vy`` columns.

    The reference is what the vehicle's controller was told to fly at each sample (the
    plan, in the navigation estimate's frame); its accelerations are the differences of
    its velocities (the closing row repeats the last), its coverage is not in the file.

    Parameters
    ----------
    path : pathlib.Path
        A flown run's ``trajectory.csv``.

    Returns
    -------
    Trajectory
        Times, reference states and accelerations; no coverage.

    Raises
    ------
    InputError
        As :func:`read_trajectory_csv`, for the reference columns.
    """
    name = str(path)
    rows = _csv_rows(path)
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REFERENCE_COLUMNS if c not in header]
    if missing:
        raise InputError(Problem(name, f"missing column(s) {', '.join(missing)}: not a flown "
                                       "run's table (use --source planned on a plan run)",
                                 line=1))
    cols = {c: header.index(c) for c in REFERENCE_COLUMNS}
    data = np.array([_parse_row(row, cols, name, line)
                     for line, row in enumerate(rows[1:], start=2)], dtype=float)
    if len(data) < 2:
        raise InputError(Problem(name, f"need at least 2 trajectory rows, got {len(data)}"))
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        raise InputError(Problem(name, "must increase from row to row", "t"))
    states = data[:, 1:5]
    acc = np.diff(states[:, 2:], axis=0) / np.diff(t)[:, None]
    return Trajectory(t=t, states=states, controls=np.vstack([acc, acc[-1:]]),
                      coverage=np.zeros(0))


def read_run_log(path: Path) -> tuple[LoadedMission, Trajectory]:
    """The mission and trajectory a ``run.mcap`` run log holds.

    Parameters
    ----------
    path : pathlib.Path
        The run log.

    Returns
    -------
    tuple of (LoadedMission, Trajectory)
        The log's copy of the mission (named ``"PATH (mission)"`` in messages) and its
        trajectory.

    Raises
    ------
    InputError
        For a log that cannot be read or whose mission is not valid.
    RunError
        When ``uavmission.recording`` (an optional part of the build) is not available.
    """
    try:
        from uavmission.recording import read_run
    except ImportError:  # the recorder is an optional part of the build
        raise RunError("reading run.mcap needs uavmission.recording, which is not "
                       "available; export the run folder instead") from None
    log = read_run(path)
    loaded = load_mission_text(log.mission_text, file=f"{path} (mission)", path=path)
    return loaded, log.trajectory


def read_run_folder(run: Path) -> tuple[LoadedMission, Trajectory]:
    """The mission and trajectory of a run folder written by ``plan`` or ``simulate``.

    The mission is the folder's ``mission.yaml``, the trajectory its ``trajectory.csv``
    (:func:`read_trajectory_csv`) or, without one, its ``run.mcap``'s; a folder with a
    ``run.mcap`` and no ``mission.yaml`` is read from the log alone
    (:func:`read_run_log`).

    Parameters
    ----------
    run : pathlib.Path
        The run folder.

    Returns
    -------
    tuple of (LoadedMission, Trajectory)

    Raises
    ------
    InputError
        Naming the folder when it holds neither a mission nor a trajectory; naming the
        file for an invalid mission or a bad trajectory.csv or run log.
    RunError
        When the trajectory is the log's and ``uavmission.recording`` is not available.
    """
    mission_path = run / MISSION_COPY
    if not mission_path.is_file():
        if (run / RUN_MCAP).is_file():  # the log holds the mission text too
            return read_run_log(run / RUN_MCAP)
        raise InputError(Problem(str(run), f"not a run folder: no {MISSION_COPY} or "
                                           f"{RUN_MCAP} in it (give a folder written by "
                                           "`uavmission plan` or `simulate`, its run.mcap, "
                                           "or a mission file)"))
    loaded = load_mission(mission_path)
    if (run / TRAJECTORY_CSV).is_file():
        return loaded, read_trajectory_csv(run / TRAJECTORY_CSV)
    if (run / RUN_MCAP).is_file():
        return loaded, read_run_log(run / RUN_MCAP)[1]
    raise InputError(Problem(str(run), f"not a run folder: neither {TRAJECTORY_CSV} nor "
                                       f"{RUN_MCAP} in it"))
