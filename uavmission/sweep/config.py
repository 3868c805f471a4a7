"""The sweep file: read it as strictly as a mission file and expand it into cells.

A sweep file names a command, the missions, the planners (``plan``), a grid of settings
and the seeds (``simulate``)::

    name: lambda-study
    command: plan
    missions: [../missions/coverage-example-3.yaml]
    planners: [mpc, lawnmower]
    grid:
      planner.lambda: [0.003, 0.006]      # a dotted mission path ...
      start: [[1, 1], [10, 10]]            # ... or a command option
    options: {duration: 30}                # fixed for every cell

One cell is one mission × planner × grid point × seed.  Mission paths are resolved from
the sweep file's folder.  A grid or options key that names a command option (``duration``,
``start``, ...) becomes that option; every other key is a dotted path into the mission
(``planner.solver.backend``, ``map.components.0.weight``), applied to the mission's data
and validated by the mission model, so a path that is not a mission field or a value the
field does not take is an error naming the sweep file's line.

A cell's folder is ``<readable name>-<hash>``; the hash covers the mission file's bytes,
the overrides, the options and the package version, so a changed input is a new cell.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uavmission import __version__
from uavmission.config.loader import (
    MAX_BYTES,
    LoadedMission,
    load_mission,
    load_mission_text,
    parse_yaml,
)
from uavmission.errors import InputError, Problem

COMMANDS = ("plan", "simulate")
PLANNERS = ("mpc", "lawnmower", "greedy")
PLAN_MODES = ("receding", "offline")
TOP_KEYS = ("name", "description", "command", "missions", "planners", "grid", "seeds",
            "options")
# Command options a grid/options key may name (the CLI's flags without "--").
OPTION_KEYS = {
    "plan": ("mode", "duration", "horizon", "start"),
    "simulate": ("plant", "command", "wind", "turbulence", "gps", "duration", "start"),
}
MAX_CELLS = 100_000  # a typo such as seeds: 1..10000000 should not hang the expansion
MAX_PROBLEMS = 30  # stop collecting once the user has enough to fix

Value = Any  # plain YAML data: None, bool, int, float, str, list, dict


@dataclass(frozen=True)
class CellSpec:
    """One cell of a sweep: everything a worker needs to run it (picklable).

    Parameters
    ----------
    index : int
        Place in the sweep's order.
    name : str
        The cell folder's name, ``<readable name>-<hash>``.
    hash : str
        :func:`cell_hash` of its inputs.
    command : str
        ``plan`` or ``simulate``.
    mission_file : str
        The mission file's absolute path.
    mission_label : str
        Its stem, as results.csv shows it.
    mission_text : str
        The mission with the overrides applied (what the cell runs).
    planner : str or None
        ``planners:`` entry (plan), None for the mission's own.
    seed : int or None
        ``seeds:`` entry (simulate), None for the mission's own.
    grid : tuple of (str, value)
        The cell's grid point as written in the sweep file (key → value).
    options : tuple of (str, value)
        The command options after the fixed options and the grid are applied.
    overrides : tuple of (str, value)
        The dotted mission paths set in ``mission_text``.
    lines : tuple of (str, int or None, str)
        Each options/grid key with its line and place (``grid.planner.horizon``) in the
        sweep file, for errors found before running.
    """

    index: int
    name: str
    hash: str
    command: str
    mission_file: str
    mission_label: str
    mission_text: str
    planner: str | None
    seed: int | None
    grid: tuple[tuple[str, Value], ...]
    options: tuple[tuple[str, Value], ...]
    overrides: tuple[tuple[str, Value], ...]
    lines: tuple[tuple[str, int | None, str], ...] = ()

    @property
    def option_dict(self) -> dict[str, Value]:
        """The command options as a dict."""
        return dict(self.options)

    def settings(self) -> dict[str, Value]:
        """The cell's settings as they appear in results.csv (before the figures).

        Returns
        -------
        dict
            mission, planner (plan) or seed (simulate), then each grid key.
        """
        out: dict[str, Value] = {"mission": self.mission_label}
        if self.command == "plan":
            out["planner"] = self.planner
        else:
            out["seed"] = self.seed
        for key, value in self.grid:
            out[key] = value
        return out


@dataclass(frozen=True)
class SweepPlan:
    """A checked sweep file and its cells, in a fixed order.

    Parameters
    ----------
    name, description : str
        The sweep's ``name:`` and ``description:``.
    command : str
        ``plan`` or ``simulate``.
    file : str
        The sweep file's path.
    text : str
        Its text (copied into the sweep folder).
    missions : list of str
        The mission files' absolute paths.
    planners : list of str or None
        ``planners:`` (``[None]`` without it).
    grid_keys : list of str
        The grid's keys in the file's order.
    seeds : list of int or None
        ``seeds:`` (``[None]`` without it).
    cells : list of CellSpec
        The cells.
    """

    name: str
    description: str
    command: str
    file: str
    text: str
    missions: list[str]
    planners: list[str | None]
    grid_keys: list[str]
    seeds: list[int | None]
    cells: list[CellSpec] = field(default_factory=list)

    @property
    def digest(self) -> str:
        """Identity of the sweep: its cells (so a changed input is another sweep)."""
        h = hashlib.sha256("\n".join(c.hash for c in self.cells).encode())
        return h.hexdigest()[:16]


# ----------------------------------------------------------------------------- reading
def read_sweep_text(path: str | Path) -> str:
    """The sweep file's text, or :class:`InputError` saying why it cannot be read.

    Parameters
    ----------
    path : str or Path
        The sweep file.

    Returns
    -------
    str
        Its text (UTF-8, at most 1 MiB, not empty).
    """
    p, name = Path(path), str(path)

    def fail(message: str) -> InputError:
        return InputError(Problem(name, message))

    if not p.exists():
        raise fail("no such file")
    if not p.is_file():
        raise fail("not a regular file")
    try:
        data = p.read_bytes()[: MAX_BYTES + 1]
    except OSError as exc:
        raise fail(f"cannot read file ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise fail("file is larger than 1 MiB; a sweep file is a few lines")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise fail(f"not UTF-8 text (invalid byte at offset {exc.start})") from None
    if not text.strip():
        raise fail("empty file, expected a sweep (name:, command:, missions:, ...)")
    return text


class _Checker:
    """Collects problems against the sweep file, each at the line of what it is about."""

    def __init__(self, file: str, lines: dict[tuple[str | int, ...], int]) -> None:
        self.file = file
        self.lines = lines
        self.problems: list[Problem] = []

    def line(self, *loc: str | int) -> int | None:
        for n in range(len(loc), -1, -1):
            if tuple(loc[:n]) in self.lines:
                return self.lines[tuple(loc[:n])]
        return None

    def add(self, loc: Sequence[str | int], message: str, line: int | None = None) -> None:
        path = ""
        for part in loc:
            path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else part)
        problem = Problem(self.file, message, path, line if line is not None else
                          self.line(*loc))
        if problem not in self.problems:
            self.problems.append(problem)

    def raise_if_any(self) -> None:
        if self.problems:
            self.problems.sort(key=lambda p: (p.line is None, p.line or 0))
            raise InputError(self.problems[:MAX_PROBLEMS])


def _is_number(v: Value) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _describe(v: Value) -> str:
    text = json.dumps(v) if not isinstance(v, str) else repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_option(chk: _Checker, loc: tuple[str | int, ...], key: str, value: Value) -> None:
    """The value checks of the CLI flag ``--key`` (what the command would reject)."""
    ok = True
    expected = ""
    if key == "duration":
        ok, expected = _is_number(value) and value > 0, "a positive number of seconds"
    elif key == "horizon":
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
        expected = "a positive whole number of steps"
    elif key == "start":
        ok = isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))
        expected = "[x, y] (two finite numbers in metres)"
    elif key == "mode":
        ok, expected = value in PLAN_MODES, f"one of {', '.join(PLAN_MODES)}"
    elif key == "wind":
        ok = (_is_number(value) and value >= 0) or (
            isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))
            and value[0] >= 0)
        expected = "a speed ≥ 0 m/s or [speed, direction in degrees]"
    else:  # plant, command, turbulence, gps: names the command checks
        ok, expected = isinstance(value, str) and bool(value), "a name (text)"
    if not ok:
        chk.add(loc, f"must be {expected}, got {_describe(value)}")


def _parse_seeds(chk: _Checker, value: Value) -> list[int]:
    """``seeds: 3``, ``seeds: [1, 5, 9]`` or ``seeds: 1..20`` (both ends included)."""
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return [value]
    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\d+)\s*\.\.\s*(\d+)\s*", value)
        if m and int(m.group(1)) <= int(m.group(2)):
            first, last = int(m.group(1)), int(m.group(2))
            if last - first >= MAX_CELLS:
                chk.add(("seeds",), f"{last - first + 1} seeds; at most {MAX_CELLS} cells")
                return []
            return list(range(first, last + 1))
    if isinstance(value, list) and value:
        seeds = []
        for i, s in enumerate(value):
            if isinstance(s, int) and not isinstance(s, bool) and s >= 0:
                seeds.append(s)
            else:
                chk.add(("seeds", i), f"a seed must be a whole number ≥ 0, got {_describe(s)}")
        if len(set(seeds)) != len(seeds):
            chk.add(("seeds",), "lists a seed twice")
        return seeds
    chk.add(("seeds",), f"expected a whole number, a list of them or FIRST..LAST, "
                        f"got {_describe(value)}")
    return []


def _resolve(base: Path, text: str) -> Path:
    p = Path(text).expanduser()
    return p if p.is_absolute() else (base / p)


# ----------------------------------------------------------------------------- overrides
def set_path(data: dict[str, Value], path: str, value: Value) -> str | None:
    """Set the dotted ``path`` of the mission data to ``value``.

    Missing sections are created (the model then says whether such a key exists);
    a numeric segment indexes a list (``map.components.0.weight``).

    Parameters
    ----------
    data : dict
        The mission's data (changed in place).
    path : str
        The dotted path.
    value : object
        The value to set.

    Returns
    -------
    str or None
        Why the path cannot be set, or None when it was.
    """
    parts = path.split(".")
    if any(not p for p in parts):
        return f"'{path}' is not a dotted path (empty part)"
    node: Value = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                return f"'{where}': the mission's list has {len(node)} item(s); " \
                       f"'{part}' is not an index of it"
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
            continue
        if not isinstance(node, dict):
            return f"'{'.'.join(parts[:i])}' is a value in the mission, not a section"
        if last:
            node[part] = value
        else:
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
    return None


def override_text(loaded: LoadedMission, overrides: Sequence[tuple[str, Value]]) -> str:
    """The mission file's text with ``overrides`` applied (the file itself when none).

    The result is what the cell runs and what its run folder's ``mission.yaml`` holds,
    so ``uavmission plan cells/<cell>/mission.yaml`` reruns the cell.

    Parameters
    ----------
    loaded : LoadedMission
        The mission file.
    overrides : sequence of (str, value)
        Dotted paths and their values (ValueError when one cannot be set).

    Returns
    -------
    str
        The mission's YAML text, headed by a comment listing the overrides.
    """
    if not overrides:
        return loaded.text
    tree = parse_yaml(loaded.text, str(loaded.path))
    data = tree.data
    for path, value in overrides:
        reason = set_path(data, path, value)
        if reason is not None:
            raise ValueError(reason)
    head = "\n".join(f"#   {p} = {json.dumps(v)}" for p, v in overrides)
    body = yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)
    return (f"# {loaded.path.name} with the sweep's overrides (written by uavmission sweep):\n"
            f"{head}\n{body}")


def _mission_problems(chk: _Checker, loaded: LoadedMission,
                      overrides: Sequence[tuple[str, Value, tuple[str | int, ...]]]) -> str | None:
    """Apply and validate ``overrides`` (path, value, sweep loc); the text or None."""
    data = parse_yaml(loaded.text, str(loaded.path)).data
    applied = []
    for path, value, loc in overrides:
        reason = set_path(data, path, value)
        if reason is None:
            applied.append((path, value, loc))
        else:
            chk.add(loc, f"not a mission field: {reason}")
    if not applied:
        return None
    if len(applied) < len(overrides):  # still report what is wrong with the others
        _mission_problems(chk, loaded, applied)
        return None
    overrides = applied
    text = override_text(loaded, [(p, v) for p, v, _ in overrides])
    try:
        load_mission_text(text, file=str(loaded.path), path=loaded.path)
    except InputError as exc:
        for p in exc.problems:
            target = next((o for o in overrides if p.path == o[0] or p.path.startswith(
                o[0] + ".") or p.path.startswith(o[0] + "[") or o[0].startswith(p.path + ".")),
                None)
            if target is None:  # a cross-field check elsewhere in the mission
                target = overrides[0]
                message = f"with {'; '.join(f'{q} = {json.dumps(v)}' for q, v, _ in overrides)}" \
                          f", {loaded.path.name}: {p.path or 'mission'}: {p.message}"
            elif p.message.startswith("unknown key"):
                message = f"not a mission field: {p.path}: {p.message}"
            else:
                message = f"{loaded.path.name}: {p.path}: {p.message}" if p.path != target[0] \
                    else p.message
            chk.add(target[2], message)
        return None
    return text


# ----------------------------------------------------------------------------- naming
def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-.").lower()


def _value_tag(value: Value) -> str:
    if isinstance(value, list):
        return ",".join(_value_tag(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def cell_hash(mission_bytes: bytes, command: str, planner: str | None, seed: int | None,
              overrides: Iterable[tuple[str, Value]], options: Iterable[tuple[str, Value]],
              version: str) -> str:
    """Ten hex digits over everything that decides the cell's result.

    Parameters
    ----------
    mission_bytes : bytes
        The mission file's bytes.
    command : str
        ``plan`` or ``simulate``.
    planner : str or None
        The cell's planner.
    seed : int or None
        The cell's seed.
    overrides : iterable of (str, value)
        The mission overrides.
    options : iterable of (str, value)
        The command options.
    version : str
        The package version.

    Returns
    -------
    str
        The hash.
    """
    key = {
        "version": version,
        "command": command,
        "mission_sha256": hashlib.sha256(mission_bytes).hexdigest(),
        "planner": planner,
        "seed": seed,
        "overrides": sorted([k, v] for k, v in overrides),
        "options": sorted([k, v] for k, v in options),
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]


def cell_name(label: str, planner: str | None, grid: Sequence[tuple[str, Value]],
              seed: int | None, digest: str) -> str:
    """The cell folder's name: ``coverage-example-1-mpc-lambda0.003-start1-1-s4-<hash>``.

    Parameters
    ----------
    label : str
        The mission's label (its file's stem).
    planner : str or None
        The cell's planner.
    grid : sequence of (str, value)
        The cell's grid point (the last part of each key is shown).
    seed : int or None
        The cell's seed.
    digest : str
        :func:`cell_hash`.

    Returns
    -------
    str
        At most 80 characters.
    """
    parts = [label]
    if planner:
        parts.append(planner)
    parts += [f"{key.split('.')[-1]}{_value_tag(v)}" for key, v in grid]
    if seed is not None:
        parts.append(f"s{seed}")
    readable = _slug("-".join(parts))[:68].rstrip("-.")
    return f"{readable}-{digest}"


# ----------------------------------------------------------------------------- entry point
Setting = tuple[str, Value, tuple[str | int, ...]]  # key, value, where in the sweep file


def load_sweep(path: str | Path, version: str) -> SweepPlan:
    """Read, check and expand the sweep file ``path``; raises InputError listing problems.

    Parameters
    ----------
    path : str or Path
        The sweep file (mission paths in it are relative to its folder).
    version : str
        The package version; it goes into every cell's hash.

    Returns
    -------
    SweepPlan
        The sweep and its cells in a fixed order (missions × grid points × planners ×
        seeds).
    """
    file = str(path)
    text = read_sweep_text(path)
    tree = parse_yaml(text, file)
    chk = _Checker(file, tree.lines)
    chk.problems += tree.problems
    data: dict[str, Value] = tree.data if isinstance(tree.data, dict) else {}
    for key in data:
        if key not in TOP_KEYS:
            chk.add((key,), f"unknown key '{key}' (expected one of: {', '.join(TOP_KEYS)})")
    name, description, command = _head(chk, data)
    loaded = _missions(chk, data, Path(path).parent)
    planners = _planners(chk, data, command)
    seeds = _seeds(chk, data, command)
    option_keys = OPTION_KEYS.get(command or "", ())
    fixed, options = _fixed_options(chk, data, command, option_keys)
    grid_axes = _grid_axes(chk, data, command, option_keys, options)
    chk.raise_if_any()
    if not isinstance(command, str):  # (reported above)
        raise InputError(chk.problems)
    points = list(itertools.product(*grid_axes)) if grid_axes else [()]
    n_cells = len(loaded) * len(planners) * len(points) * len(seeds)
    if n_cells > MAX_CELLS:
        raise InputError(Problem(file, f"the sweep has {n_cells} cells; at most {MAX_CELLS}",
                                 line=1))
    cells = _expand(chk, command, loaded, planners, seeds, fixed, points,
                    version or __version__)
    chk.raise_if_any()
    return SweepPlan(
        name=str(name), description=str(description or ""), command=command, file=file,
        text=text, missions=[str(lm.path) for lm in loaded],
        planners=planners, grid_keys=[axis[0][0] for axis in grid_axes], seeds=seeds,
        cells=cells,
    )


def _head(chk: _Checker, data: dict[str, Value]) -> tuple[str, Value, str | None]:
    """The sweep's name, description and command (None when missing or wrong)."""
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        chk.add(("name",), "missing required field" if "name" not in data
                else f"expected a name (text), got {_describe(name)}", chk.line("name") or 1)
        name = ""
    description = data.get("description", "")
    if not isinstance(description, str):
        chk.add(("description",), f"expected text, got {_describe(description)}")
    command = data.get("command")
    if command not in COMMANDS:
        chk.add(("command",), "missing required field (plan or simulate)" if command is None
                else f"must be one of {', '.join(COMMANDS)}, got {_describe(command)}",
                chk.line("command") or 1)
        command = None
    return name, description, command


def _missions(chk: _Checker, data: dict[str, Value], base: Path) -> list[LoadedMission]:
    """The missions, each loaded and checked (paths relative to the sweep file's folder)."""
    raw_missions = data.get("missions")
    if isinstance(raw_missions, str):
        raw_missions = [raw_missions]
    loaded: list[LoadedMission] = []
    if not isinstance(raw_missions, list) or not raw_missions:
        chk.add(("missions",), "missing required field (a list of mission files)"
                if raw_missions is None else "expected a non-empty list of mission files",
                chk.line("missions") or 1)
        raw_missions = []
    for i, m in enumerate(raw_missions):
        loc = ("missions", i)
        if not isinstance(m, str) or not m:
            chk.add(loc, f"expected a mission file name, got {_describe(m)}")
            continue
        mpath = _resolve(base, m).resolve()
        if not mpath.is_file():
            chk.add(loc, f"no such mission file: {m} (paths are relative to the sweep "
                         f"file's folder)")
            continue
        try:
            loaded.append(load_mission(mpath))
        except InputError as exc:
            chk.problems += exc.problems
    stems = [lm.path.stem for lm in loaded]
    if len(set(stems)) != len(stems):
        chk.add(("missions",), "lists a mission twice (or two with the same file name)")
    return loaded


def _planners(chk: _Checker, data: dict[str, Value], command: str | None) -> list[str | None]:
    """``planners:`` (plan only); ``[None]`` — the mission's own planner — without it."""
    if "planners" not in data:
        return [None]
    raw = data["planners"]
    raw = [raw] if isinstance(raw, str) else raw
    if command == "simulate":
        chk.add(("planners",), "is for command: plan; a simulation flies the mission's "
                               "planner (sweep it with grid: planner.kind: [...])")
        return [None]
    if not isinstance(raw, list) or not raw:
        chk.add(("planners",), f"expected a non-empty list of {', '.join(PLANNERS)}")
        return [None]
    planners: list[str | None] = []
    for i, p in enumerate(raw):
        if p not in PLANNERS:
            chk.add(("planners", i), f"must be one of {', '.join(PLANNERS)}, "
                                     f"got {_describe(p)}")
        elif p in planners:
            chk.add(("planners", i), f"lists {p} twice")
        else:
            planners.append(p)
    return planners


def _seeds(chk: _Checker, data: dict[str, Value], command: str | None) -> list[int | None]:
    """``seeds:`` (simulate only); ``[None]`` without it."""
    if "seeds" not in data:
        return [None]
    if command == "plan":
        chk.add(("seeds",), "is for command: simulate (planning on the nominal model has "
                            "no random inputs)")
        return [None]
    return list(_parse_seeds(chk, data["seeds"])) or [None]


def _fixed_options(chk: _Checker, data: dict[str, Value], command: str | None,
                   option_keys: Sequence[str]) -> tuple[list[Setting], dict[str, Value]]:
    """``options:``: the settings fixed for every cell, and the mapping as written."""
    fixed: list[Setting] = []
    options = data.get("options", {})
    if options is None or not isinstance(options, dict):
        chk.add(("options",), f"expected a mapping (option: value), got {_describe(options)}")
        options = {}
    for key, value in options.items():
        loc = ("options", key)
        if key in option_keys:
            _check_option(chk, loc, key, value)
        elif "." not in key:
            chk.add(loc, f"unknown option '{key}' (options of {command}: "
                         f"{', '.join(option_keys)}; or a dotted mission path)")
            continue
        fixed.append((key, value, loc))
    return fixed, options


def _grid_axes(chk: _Checker, data: dict[str, Value], command: str | None,
               option_keys: Sequence[str], options: dict[str, Value]) -> list[list[Setting]]:
    """``grid:``: one axis (the settings of each value) per key, in the file's order."""
    grid_axes: list[list[Setting]] = []
    grid = data.get("grid", {})
    if "grid" in data and (not isinstance(grid, dict) or not grid):
        chk.add(("grid",), "empty grid: give at least one setting with a list of values, "
                           "or leave grid out" if not grid else
                f"expected a mapping (setting: [values]), got {_describe(grid)}")
        grid = {}
    for key, values in grid.items():
        loc: tuple[str | int, ...] = ("grid", key)
        if key in options:
            chk.add(loc, f"'{key}' is also a fixed option; give it in one place")
            continue
        if key not in option_keys and "." not in key:
            chk.add(loc, f"unknown setting '{key}' (options of {command}: "
                         f"{', '.join(option_keys)}; or a dotted mission path such as "
                         f"planner.horizon)")
            continue
        if not isinstance(values, list) or not values:
            chk.add(loc, "needs a non-empty list of values" if values in (None, []) else
                    f"expected a list of values, got {_describe(values)} (write [value])")
            continue
        axis: list[Setting] = []
        for i, v in enumerate(values):
            if key in option_keys:
                _check_option(chk, (*loc, i), key, v)
            if any(v == w for _, w, _ in axis):
                chk.add((*loc, i), f"lists {_describe(v)} twice")
            axis.append((key, v, (*loc, i)))
        grid_axes.append(axis)
    return grid_axes


def _split_settings(command: str, settings: Sequence[Setting]
                    ) -> tuple[list[tuple[str, Value]], list[Setting]]:
    """A grid point's settings as (command options, mission overrides)."""
    option_keys = OPTION_KEYS[command]
    run_options = [(k, v) for k, v, _ in settings if k in option_keys]
    overrides = [(k, v, loc) for k, v, loc in settings if k not in option_keys]
    if command == "simulate":  # simulate has no --start: set the mission's start
        for k, v, loc in settings:
            if k == "start":
                overrides += [("start.position", v, loc), ("start.velocity", [0, 0], loc)]
        run_options = [(k, v) for k, v in run_options if k != "start"]
    return run_options, overrides


def _expand(chk: _Checker, command: str, loaded: Sequence[LoadedMission],
            planners: Sequence[str | None], seeds: Sequence[int | None],
            fixed: Sequence[Setting], points: Sequence[Sequence[Setting]],
            version: str) -> list[CellSpec]:
    """The cells: missions × grid points × planners × seeds (overrides checked once)."""
    cells: list[CellSpec] = []
    texts: dict[tuple[int, str], str | None] = {}
    for mi, lm in enumerate(loaded):
        mission_bytes = lm.text.encode("utf-8")
        for point in points:
            settings = [*fixed, *point]
            run_options, overrides = _split_settings(command, settings)
            key = (mi, json.dumps([[k, v] for k, v, _ in overrides]))
            if key not in texts:
                texts[key] = _mission_problems(chk, lm, overrides) if overrides else lm.text
            mission_text = texts[key]
            if mission_text is None:
                continue
            grid_point = tuple((k, v) for k, v, _ in point)
            lines = tuple((k, chk.line(*loc), f"{loc[0]}.{k}") for k, _, loc in settings)
            plain_overrides = tuple((k, v) for k, v, _ in overrides)
            for planner in planners:
                for seed in seeds:
                    opts = tuple(run_options)
                    digest = cell_hash(mission_bytes, command, planner, seed,
                                       list(plain_overrides), opts, version)
                    cells.append(CellSpec(
                        index=len(cells),
                        name=cell_name(lm.path.stem, planner, grid_point, seed, digest),
                        hash=digest, command=command, mission_file=str(lm.path),
                        mission_label=lm.path.stem, mission_text=mission_text,
                        planner=planner, seed=seed, grid=grid_point, options=opts,
                        overrides=plain_overrides, lines=lines,
                    ))
            if len(chk.problems) >= MAX_PROBLEMS:
                break
    return cells
