"""Markdown reference of the mission file, generated from the models' field descriptions.

``python -m uavmission.config.reference`` prints it (the README's "Mission file
reference" is this output), so the documentation follows the code.
"""

from __future__ import annotations

import typing

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from uavmission.config import model
from uavmission.config.planner import PastPenaltySettings, PlannerSettings, SolverSettings

# (dotted YAML path, model) in the order a mission file is written.
SECTIONS: list[tuple[str, type[BaseModel]]] = [
    ("top level", model.Mission),
    ("vehicle", model.Vehicle),
    ("sensor", model.Sensor),
    ("start", model.Start),
    ("area", model.Area),
    ("area.box", model.Box),
    ("no_fly[i]", model.NoFlyZone),
    ("map", model.UncertaintyMap),
    ("map.components[i]", model.MapComponent),
    ("planner", PlannerSettings),
    ("planner.past", PastPenaltySettings),
    ("planner.solver", SolverSettings),
    ("origin", model.Origin),
]


def _extra_sections() -> list[tuple[str, type[BaseModel]]]:
    """Nested planner models added later (e.g. ``planner.terminal``) that SECTIONS lacks."""
    known = {cls for _, cls in SECTIONS}
    out = []
    for name, info in PlannerSettings.model_fields.items():
        for ann in typing.get_args(info.annotation) or (info.annotation,):
            if isinstance(ann, type) and issubclass(ann, BaseModel) and ann not in known:
                out.append((f"planner.{info.alias or name}", ann))
    return out


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "**required**"
    if info.default_factory is not None:
        value = info.default_factory()
        if isinstance(value, BaseModel):
            return "see below"
        return f"`{value!r}`" if value != [] else "none"
    if info.default is None:
        return "none"
    value = info.default
    if value == "":
        return '`""`'
    if isinstance(value, tuple):
        value = list(value)
    return f"`{value}`"


def _describe(name: str, info: FieldInfo) -> str:
    text = (info.description or "").replace("\n", " ").replace("|", "\\|")
    if not text:
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            text = f"section, see `{name}` below"
        else:
            text = "section, see below"
    return text


def markdown() -> str:
    lines: list[str] = []
    for heading, cls in [*SECTIONS[:-1], *_extra_sections(), SECTIONS[-1]]:
        lines += [f"#### `{heading}`", ""]
        doc = (cls.__doc__ or "").strip().splitlines()
        if doc and not doc[0].startswith("Usage docs"):
            lines += [doc[0], ""]
        lines += ["| key | default | meaning (units) |", "| --- | --- | --- |"]
        for name, info in cls.model_fields.items():
            key = info.alias or name
            lines.append(f"| `{key}` | {_default(info)} | {_describe(key, info)} |")
        lines.append("")
    return "\n".join(lines)


START = "<!-- mission-reference:start -->"
END = "<!-- mission-reference:end -->"


def replace_block(text: str, block: str) -> str:
    """``text`` with the part between the START and END markers replaced by ``block``."""
    head, sep, rest = text.partition(START)
    _, sep2, tail = rest.partition(END)
    if not (sep and sep2):
        raise ValueError(f"markers {START} ... {END} not found")
    return f"{head}{START}\n\n{block}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    import argparse
    from pathlib import Path

    from uavmission.util.atomic import atomic_write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, help="update the marked block in this file")
    args = parser.parse_args(argv)
    if args.write is None:
        print(markdown())
        return 0
    atomic_write_text(args.write, replace_block(args.write.read_text("utf-8"), markdown()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
