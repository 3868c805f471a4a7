"""Read a mission file safely and report every problem in it at once.

Steps, each turning trouble into :class:`~uavmission.errors.Problem` lines:

1. file checks before parsing: exists, is a regular file, ≤ 1 MiB, UTF-8 text
   without NUL bytes, not empty;
2. YAML composed into a node graph with a safe loader that refuses aliases (so an
   alias bomb — "billion laughs" — fails at its first ``*ref`` instead of expanding)
   and reports duplicate keys;
3. the node graph is turned into plain data while recording the line of every
   mapping key and sequence item (``("map", "components", 2) -> 14``);
4. pydantic validates the data strictly (numbers must be numbers; JSON mode so lists
   are accepted for tuples), and each validation error becomes a one-liner such as
   ``map.components[2].covariance: not positive definite``.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from pydantic import BaseModel, ValidationError

from uavmission.config.limits import MAX_YAML_NODES, Limits, current_limits, yaml_list_limits
from uavmission.config.model import FieldProblemError, Mission
from uavmission.errors import InputError, Problem

if TYPE_CHECKING:
    from uavmission.geo.resolve import GeoResolution

MAX_BYTES = 1024 * 1024  # 1 MiB: a mission file is a few kB; anything larger is a mistake.
MAX_DEPTH = 32  # nesting levels; a mission needs about 6
MAX_NODES = MAX_YAML_NODES  # YAML nodes of one file (see uavmission.config.limits)

Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class LoadedMission:
    """A validated mission and where it came from.

    ``text`` is the file's exact content (``text.encode("utf-8")`` gives back its bytes,
    so a run folder can hold a byte-for-byte copy). ``notes`` are remarks that are not
    errors, e.g. that the weights were normalised. ``geo`` says where the geographic
    sections (an area from a GeoJSON file, a map fitted to a raster ...) came from, None
    when the file has none (:mod:`uavmission.geo.resolve`).
    """

    mission: Mission
    path: Path
    text: str
    notes: list[str] = field(default_factory=list)
    geo: GeoResolution | None = None


# ----------------------------------------------------------------------------- file checks
def read_yaml_file(path: str | Path, kind: str = "mission") -> str:
    """Read ``path`` as the text of a ``kind`` file (``"mission"``, ``"airframe"``) or raise
    :class:`InputError` saying why not: it must be a regular file of at most 1 MiB of
    UTF-8 text without NUL bytes, not empty. Never quotes the file's content."""
    p = Path(path)
    name = str(path)
    a = "an" if kind[:1] in "aeiou" else "a"

    def fail(message: str) -> InputError:
        return InputError(Problem(file=name, message=message))

    try:
        if not p.exists():
            raise fail("no such file")
        if p.is_dir():
            raise fail(f"is a directory, not {a} {kind} file")
        if not p.is_file():
            raise fail("not a regular file")
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise fail(f"file is {size / MAX_BYTES:.1f} MiB; {a} {kind} file must be at most 1 MiB")
        # Read at most one byte more than allowed, in case the file grows meanwhile.
        with open(p, "rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except PermissionError:
        raise fail("permission denied") from None
    except OSError as exc:
        raise fail(f"cannot read file ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise fail(f"file is larger than 1 MiB; {a} {kind} file must be at most 1 MiB")
    if b"\x00" in data:
        raise fail("binary file (contains NUL bytes), expected YAML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise fail(f"not UTF-8 text (invalid byte at offset {exc.start}), expected YAML") from None
    if not text.strip():
        raise fail(f"empty file, expected {a} {kind} (a YAML mapping)")
    return text


def read_mission_text(path: str | Path) -> str:
    """Read ``path`` as a mission file's text or raise :class:`InputError` saying why not."""
    return read_yaml_file(path, "mission")


# ----------------------------------------------------------------------------- YAML
class _AliasRefused(yaml.YAMLError):
    def __init__(self, line: int):
        self.line = line


class _TooDeep(yaml.YAMLError):
    def __init__(self, line: int):
        self.line = line


class _TooMany(yaml.YAMLError):
    """A list longer than its limit, or a file with too many YAML nodes: found while
    composing, so the rest of the file is never parsed (PyYAML needs ~50 µs a node)."""

    def __init__(self, line: int, loc: Loc, message: str):
        self.line = line
        self.loc = loc
        self.message = message


ListLimits = dict[tuple[str | int, ...], tuple[int, str]]


def _list_rule(rules: ListLimits, loc: Loc) -> tuple[int, str] | None:
    """The (limit, message) whose pattern matches ``loc`` ("*" matches any list index)."""
    for pattern, rule in rules.items():
        if len(pattern) == len(loc) and all(
            p == part or (p == "*" and isinstance(part, int))
            for p, part in zip(pattern, loc, strict=True)
        ):
            return rule
    return None


class _MissionYamlLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases and reads YAML 1.2 style floats such as ``1e-4``.

    It also keeps each node's location while composing, so a list longer than its limit
    (``list_limits``: ``("map", "components") -> (200, message)``) and a file of more than
    ``max_nodes`` nodes are refused at the first node too many.
    """

    depth = 0
    nodes = 0

    def __init__(self, stream: str, list_limits: ListLimits | None = None,
                 max_nodes: int = MAX_NODES) -> None:
        super().__init__(stream)
        self.list_limits = list_limits or {}
        self.max_nodes = max_nodes
        self._locs: list[Loc] = [()]

    def compose_node(self, parent: Any, index: Any) -> Any:  # PyYAML hook
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _AliasRefused(event.start_mark.line + 1)
        outer = self._locs[-1]
        if parent is None:
            here: Loc = ()
        elif isinstance(index, yaml.ScalarNode):  # a mapping value: index is its key
            here = (*outer, str(index.value))
        elif isinstance(index, int):  # a list item
            here = (*outer, index)
            rule = _list_rule(self.list_limits, outer)
            if rule is not None and index >= rule[0]:
                raise _TooMany(self.peek_event().start_mark.line + 1, outer, rule[1])
        else:  # a mapping key
            here = (*outer, "<key>")
        self.nodes += 1
        if self.nodes > self.max_nodes:
            raise _TooMany(self.peek_event().start_mark.line + 1, (),
                           f"more than {self.max_nodes} YAML nodes (keys, values and lists);"
                           " a mission needs a few thousand at most")
        # Deep nesting ("[[[[...") would otherwise end in a RecursionError.
        self.depth += 1
        self._locs.append(here)
        try:
            if self.depth > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1
            self._locs.pop()


# PyYAML follows YAML 1.1, where "1e-4" (no dot) is a string; users write it for λ.
# Add the YAML 1.2 core-schema float pattern (SafeLoader's own resolver stays in front).
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
_MissionYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789.")
)


@dataclass
class _Tree:
    """Plain data of a YAML document plus the line (1-based) of every node by path."""

    data: Any
    lines: dict[Loc, int]
    problems: list[Problem]


_PLAIN_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


def _line(node: yaml.Node) -> int:
    return node.start_mark.line + 1


def _fmt_loc(loc: Loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _build(
    loader: _MissionYamlLoader, node: yaml.Node, loc: Loc, tree: _Tree, file: str,
    kind: str = "mission",
) -> Any:
    """Turn ``node`` into plain data, recording lines and problems along the way."""
    tree.lines.setdefault(loc, _line(node))
    if not isinstance(node, yaml.ScalarNode) and node.tag not in _PLAIN_TAGS:
        tree.problems.append(
            Problem(
                file,
                f"YAML tag '{node.tag}' is not allowed in {kind} files",
                _fmt_loc(loc),
                _line(node),
            )
        )
        return None
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                tree.problems.append(
                    Problem(
                        file,
                        "a key must be a plain name, not a list or mapping",
                        _fmt_loc(loc),
                        _line(key_node),
                    )
                )
                continue
            # The key's text as written: YAML 1.1 would turn `on:` into True.
            key = str(key_node.value)
            if key in out:
                first = tree.lines.get((*loc, key))
                tree.problems.append(
                    Problem(
                        file,
                        f"duplicate key '{key}' (first given on line {first})",
                        _fmt_loc((*loc, key)),
                        _line(key_node),
                    )
                )
                continue
            tree.lines[(*loc, key)] = _line(key_node)
            out[key] = _build(loader, value_node, (*loc, key), tree, file, kind)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _build(loader, item, (*loc, i), tree, file, kind) for i, item in enumerate(node.value)
        ]
    try:
        value = loader.construct_object(node, deep=True)
    except yaml.constructor.ConstructorError as exc:
        tree.problems.append(Problem(file, _yaml_message(exc), _fmt_loc(loc), _line(node)))
        return None
    except Exception:  # noqa: BLE001 — PyYAML's scalar constructors raise ValueError,
        # KeyError, AttributeError ... on values that do not fit an explicit tag (`!!int x`).
        tag = node.tag.removeprefix("tag:yaml.org,2002:")
        message = f"invalid YAML: {node.value!r} is not a valid !!{tag}"
        tree.problems.append(Problem(file, message, _fmt_loc(loc), _line(node)))
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    # Dates, binary, ...: keep the text as written; the model decides if text is fine here.
    return str(node.value)


def _yaml_message(exc: yaml.MarkedYAMLError) -> str:
    parts = [p for p in (exc.context, exc.problem) if p]
    text = ", ".join(parts) if parts else "invalid YAML"
    return f"invalid YAML: {text}"


def parse_yaml(text: str, file: str, kind: str = "mission",
               list_limits: ListLimits | None = None) -> _Tree:
    """Compose ``text`` (one YAML document) into a :class:`_Tree` or raise InputError.

    ``kind`` ("mission", "airframe") names the kind of file in the messages;
    ``list_limits`` bounds the length of lists by location (see :class:`_MissionYamlLoader`).
    """
    try:
        # The reader scans the whole text for control characters when it is created.
        loader = _MissionYamlLoader(text, list_limits)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(exc.position, 0)) + 1
        raise InputError(
            Problem(file, f"character U+{exc.character:04X} is not allowed in YAML text", line=line)
        ) from None
    try:
        root = loader.get_single_node()
    except _AliasRefused as exc:
        raise InputError(
            Problem(
                file,
                f"YAML aliases (*name) are not allowed in {kind} files; write the values out",
                line=exc.line,
            )
        ) from None
    except _TooDeep as exc:
        raise InputError(
            Problem(file, f"YAML nested deeper than {MAX_DEPTH} levels", line=exc.line)
        ) from None
    except _TooMany as exc:
        raise InputError(Problem(file, exc.message, _fmt_loc(exc.loc), exc.line)) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        raise InputError(Problem(file, _yaml_message(exc), line=line)) from None
    except yaml.YAMLError as exc:
        raise InputError(Problem(file, f"invalid YAML: {exc}")) from None
    finally:
        loader.dispose()
    a = "an" if kind[:1] in "aeiou" else "a"
    if root is None:
        raise InputError(Problem(file, f"empty document, expected {a} {kind} (a YAML mapping)"))
    if not isinstance(root, yaml.MappingNode):
        shape = "a list" if isinstance(root, yaml.SequenceNode) else "a single value"
        sections = " of sections (name:, vehicle:, map:, ...)" if kind == "mission" else ""
        raise InputError(
            Problem(
                file,
                f"the document is {shape}; {a} {kind} file must be a mapping{sections}",
                line=_line(root),
            )
        )
    tree = _Tree(data=None, lines={}, problems=[])
    tree.data = _build(loader, root, (), tree, file, kind)
    return tree


# ----------------------------------------------------------------------------- pydantic errors
def _unwrap(annotation: Any) -> list[Any]:
    """The concrete types inside Optional/Union/Annotated."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return [t for a in typing.get_args(annotation) for t in _unwrap(a)]
    return [annotation]


def _model_at(loc: Loc) -> type[BaseModel] | None:
    """The pydantic model that validates the mapping at ``loc`` (None if not a model)."""
    current: list[Any] = [Mission]
    for part in loc:
        nxt: list[Any] = []
        for ann in current:
            if isinstance(ann, type) and issubclass(ann, BaseModel) and isinstance(part, str):
                for name, info in ann.model_fields.items():
                    if part in (name, info.alias):
                        nxt += _unwrap(info.annotation)
            elif isinstance(part, int):
                args = typing.get_args(ann)
                if typing.get_origin(ann) is list and args:
                    nxt += _unwrap(args[0])
                elif typing.get_origin(ann) is tuple and args:
                    nxt += _unwrap(args[part] if part < len(args) else args[-1])
        current = nxt
    for ann in current:
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return ann
    return None


def _field_names(model: type[BaseModel]) -> list[str]:
    return [info.alias or name for name, info in model.model_fields.items()]


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, int | float) else str(x)


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _describe(err: dict[str, Any], loc: Loc) -> str:
    """A short human message for one pydantic error entry."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind == "extra_forbidden":
        key = str(loc[-1])
        model = _model_at(loc[:-1])
        names = _field_names(model) if model else []
        close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
        if close:
            return f"unknown key '{key}' (did you mean '{close[0]}'?)"
        if names:
            return f"unknown key '{key}' (expected one of: {', '.join(names)})"
        return f"unknown key '{key}'"
    if kind == "missing":
        return "missing required field"
    messages = {
        "greater_than": lambda: f"must be > {_num(ctx.get('gt'))}, got {_short(value)}",
        "greater_than_equal": lambda: f"must be ≥ {_num(ctx.get('ge'))}, got {_short(value)}",
        "less_than": lambda: f"must be < {_num(ctx.get('lt'))}, got {_short(value)}",
        "less_than_equal": lambda: f"must be ≤ {_num(ctx.get('le'))}, got {_short(value)}",
        "finite_number": lambda: "must be a finite number (not nan or inf)",
        "float_type": lambda: f"expected a number, got {_short(value)}",
        "float_parsing": lambda: f"expected a number, got {_short(value)}",
        "int_type": lambda: f"expected a whole number, got {_short(value)}",
        "int_parsing": lambda: f"expected a whole number, got {_short(value)}",
        "int_from_float": lambda: f"expected a whole number, got {_short(value)}",
        "string_type": lambda: f"expected text, got {_short(value)} (quote it)",
        "bool_type": lambda: f"expected true or false, got {_short(value)}",
        "literal_error": lambda: f"must be one of {ctx.get('expected')}, got {_short(value)}",
        "list_type": lambda: f"expected a list, got {_short(value)}",
        "tuple_type": lambda: f"expected a list, got {_short(value)}",
        "model_type": lambda: f"expected a mapping (key: value), got {_short(value)}",
        "model_attributes_type": lambda: f"expected a mapping (key: value), got {_short(value)}",
        "dict_type": lambda: f"expected a mapping (key: value), got {_short(value)}",
        "too_short": lambda: _length_message(ctx, "at least", "min_length"),
        "too_long": lambda: _length_message(ctx, "at most", "max_length"),
    }
    if kind in messages:
        return messages[kind]()
    return str(err.get("msg", "invalid value"))


def _length_message(ctx: dict[str, Any], bound: str, key: str) -> str:
    if ctx.get("field_type") == "Tuple":
        return f"expected exactly {ctx.get(key)} values, got {ctx.get('actual_length')}"
    return f"needs {bound} {ctx.get(key)} item(s), got {ctx.get('actual_length')}"


def _data_loc(loc: tuple[Any, ...], data: Any) -> Loc:
    """Drop union-member tags pydantic inserts into ``loc`` (they are not keys of the data)."""
    out: list[str | int] = []
    current = data
    for i, part in enumerate(loc):
        is_tag = (
            isinstance(part, str)
            and i < len(loc) - 1
            and isinstance(current, dict)
            and part not in current
            and (part[:1].isupper() or "[" in part)
        )
        if is_tag:  # e.g. 'Box' or 'function-after[...]'
            continue
        out.append(part)
        if isinstance(current, dict):
            current = current.get(part)
        elif isinstance(current, list) and isinstance(part, int) and 0 <= part < len(current):
            current = current[part]
        else:
            current = None
    return tuple(out)


def _line_for(loc: Loc, lines: dict[Loc, int]) -> int | None:
    """Line of the node at ``loc``, or of its nearest written ancestor."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _split_field(field_path: str) -> Loc:
    parts: list[str | int] = []
    for token in re.findall(r"[^.\[\]]+|\[\d+\]", field_path):
        parts.append(int(token[1:-1]) if token.startswith("[") else token)
    return tuple(parts)


def validation_problems(exc: ValidationError, tree: _Tree, file: str) -> list[Problem]:
    """One :class:`Problem` per pydantic error (and per item of a :class:`FieldProblemError`)."""
    problems: list[Problem] = []
    for err in exc.errors():
        loc = _data_loc(tuple(err["loc"]), tree.data)
        error = (err.get("ctx") or {}).get("error")
        if isinstance(error, FieldProblemError):
            entries = [((*loc, *_split_field(f)), m) for f, m in error.items]
        elif err["type"] == "value_error" and error is not None:
            entries = [(loc, str(error))]
        else:
            entries = [(loc, _describe(err, loc))]
        for where, message in entries:
            problems.append(Problem(file, message, _fmt_loc(where), _line_for(where, tree.lines)))
    return problems


# ----------------------------------------------------------------------------- entry points
def _notes(mission: Mission) -> list[str]:
    notes: list[str] = []
    total = mission.map.weight_sum
    if not math.isclose(total, 1.0, rel_tol=1e-9):
        notes.append(f"map weights normalised from sum {total:.6g} to 1")
    if mission.area is not None:
        means = [c.mean for c in mission.map.components]
        inside = mission.area.contains(means)
        for i, ok in enumerate(inside):
            if not ok:
                notes.append(
                    f"map.components[{i}].mean lies outside the area; the UAV "
                    "can only cover the part inside"
                )
    return notes


def load_mission_text(
    text: str, file: str = "<string>", path: Path | None = None, *, limits: Limits | None = None,
    allow_any_geo: bool = False,
) -> LoadedMission:
    """Validate mission YAML ``text``; ``file`` names it in problems. Raises InputError.

    ``limits``: the size limits to check against (default: :func:`current_limits`, the
    defaults with this process's ``UAVMISSION_LIMIT_*`` overrides). Geographic files are
    read relative to ``path``'s folder (default: the working folder) and must lie inside
    it unless ``allow_any_geo``."""
    limits = limits or current_limits()
    tree = parse_yaml(text, file, list_limits=yaml_list_limits(limits))
    problems = list(tree.problems)
    geo = None
    if not problems:
        from uavmission.config.geo import is_geographic

        if is_geographic(tree.data):
            # Geographic sections (files, lon/lat) become their local forms first.
            from uavmission.geo.resolve import resolve_geo

            base = path.parent if path is not None else Path.cwd()
            data, geo, geo_problems = resolve_geo(tree.data, file=file, base=base,
                                                  lines=tree.lines, allow_any=allow_any_geo)
            if geo_problems:
                raise InputError(geo_problems)
            tree = _Tree(data=data, lines=tree.lines, problems=tree.problems)
    mission: Mission | None = None
    try:
        # JSON mode + strict: "4" is not a number, but [x, y] lists are fine for tuples.
        mission = Mission.model_validate_json(
            json.dumps(tree.data), strict=True, context={"limits": limits}
        )
    except ValidationError as exc:
        # A value the YAML layer already rejected reaches the model as null: do not
        # report it twice.
        rejected = {(p.path, p.line) for p in tree.problems}
        problems += [
            p for p in validation_problems(exc, tree, file) if (p.path, p.line) not in rejected
        ]
    if problems or mission is None:
        problems.sort(key=lambda p: (p.line is None, p.line or 0))
        raise InputError(problems)
    notes = _notes(mission)
    if geo is not None:
        notes += _geo_notes(geo)
    return LoadedMission(mission=mission, path=path or Path(file), text=text, notes=notes,
                         geo=geo)


def _geo_notes(geo: GeoResolution) -> list[str]:
    notes = []
    if geo.origin_chosen:
        notes.append(f"origin chosen at the area's centroid: lat {geo.origin.lat:.8f}°, "
                     f"lon {geo.origin.lon:.8f}°, alt {geo.origin.alt:g} m")
    return notes


def load_mission(path: str | Path, *, limits: Limits | None = None) -> LoadedMission:
    """Read and validate a mission file. Raises :class:`InputError` listing every problem.

    ``limits``: as for :func:`load_mission_text`."""
    text = read_mission_text(path)
    return load_mission_text(text, file=str(path), path=Path(path), limits=limits)
