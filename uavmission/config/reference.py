"""Markdown reference of the mission file, generated from the models' field descriptions.

``python -m uavmission.config.reference`` prints it; ``--write docs/mission-reference.md``
refreshes the generated part of that file, so the documentation follows the code.
"""

from __future__ import annotations

import types
import typing
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from uavmission.config import limits, model


def _models_in(annotation: Any) -> tuple[list[type[BaseModel]], str]:
    """Models inside ``annotation`` (through Optional/Union/Annotated) and a path suffix
    ("[i]" when the models are the items of a list)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _models_in(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        found = [_models_in(a) for a in typing.get_args(annotation)]
        models = [m for ms, _ in found for m in ms]
        suffix = next((sfx for ms, sfx in found if ms), "")
        return models, suffix
    if origin is list:
        models, _ = _models_in(typing.get_args(annotation)[0])
        return models, "[i]"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation], ""
    return [], ""


def _walk(path: str, cls: type[BaseModel], out: list[tuple[str, type[BaseModel]]]) -> None:
    out.append((path, cls))
    for name, info in cls.model_fields.items():
        models, suffix = _models_in(info.annotation)
        key = info.alias or name
        for sub in models:
            _walk(f"{path}.{key}{suffix}" if path != "top level" else f"{key}{suffix}", sub, out)


def sections() -> list[tuple[str, type[BaseModel]]]:
    """(dotted YAML path, model) of every section, in the order a mission file is written."""
    out: list[tuple[str, type[BaseModel]]] = []
    _walk("top level", model.Mission, out)
    return out


SECTIONS = sections()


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
    for heading, cls in sections():
        lines += [f"#### `{heading}`", ""]
        doc = (cls.__doc__ or "").strip().splitlines()
        if doc and not doc[0].startswith("Usage docs"):
            lines += [doc[0], ""]
        lines += ["| key | default | meaning (units) |", "| --- | --- | --- |"]
        for name, info in cls.model_fields.items():
            key = info.alias or name
            lines.append(f"| `{key}` | {_default(info)} | {_describe(key, info)} |")
        lines.append("")
    lines += limits_section()
    return "\n".join(lines)


LIMITS_HEADING = "#### Limits"


def limits_section() -> list[str]:
    """The limits table (uavmission.config.limits) with how to raise the size limits."""
    return [
        LIMITS_HEADING,
        "",
        "`validate` and every command check these before any work starts; a value outside "
        "them is refused (exit 2) naming the field or option, the value and the limit. "
        "Range limits are fixed. Size limits can be raised for a bigger machine with the "
        f"environment variable shown (`{limits.ENV_PREFIX}<NAME>=<whole number>`), never "
        "from the mission file, so a mission handed over by someone else cannot lift them.",
        "",
        limits.limits_markdown(),
        "",
    ]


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
