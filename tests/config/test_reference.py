"""docs/mission-reference.md is generated from the models and documents every key; the
README links to it and its examples are what the code accepts and prints."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmission.config import model
from uavmission.config.reference import END, SECTIONS, START, markdown, replace_block

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
REFERENCE = REPO / "docs" / "mission-reference.md"
OWN_SECTIONS = [(h, cls) for h, cls in SECTIONS if cls.__module__ == model.__name__]


def keys(cls) -> list[str]:
    return [info.alias or name for name, info in cls.model_fields.items()]


def block(text: str, heading: str) -> str:
    """The reference table under ``#### `heading` `` in ``text``."""
    start = text.index(f"#### `{heading}`")
    end = text.find("#### ", start + 1)
    return text[start : end if end > 0 else None]


def test_generated_reference_has_every_key_with_a_description() -> None:
    text = markdown()
    for heading, cls in SECTIONS:
        table = block(text, heading)
        for key in keys(cls):
            [row] = [ln for ln in table.splitlines() if ln.startswith(f"| `{key}` |")]
            assert row.rstrip("| ").split("|")[-1].strip(), f"{heading}.{key} undocumented"


def reference_block() -> str:
    """The generated part of docs/mission-reference.md (between the markers)."""
    text = REFERENCE.read_text("utf-8")
    return text[text.index(START) + len(START) : text.index(END)]


def test_reference_file_is_what_the_generator_writes() -> None:
    regenerate = "run python -m uavmission.config.reference --write docs/mission-reference.md"
    assert reference_block().strip() == markdown().strip(), f"stale reference; {regenerate}"


@pytest.mark.parametrize(("heading", "cls"), OWN_SECTIONS)
def test_reference_file_documents_every_mission_key(heading: str, cls) -> None:
    table = block(reference_block(), heading)
    for key in keys(cls):
        assert f"| `{key}` |" in table, f"docs/mission-reference.md lacks {heading}.{key}"


def test_readme_links_the_reference_and_holds_no_copy() -> None:
    readme = README.read_text("utf-8")
    assert "(docs/mission-reference.md)" in readme
    assert START not in readme and "#### `top level`" not in readme


def test_readme_starts_with_the_two_fresh_machine_commands() -> None:
    readme = README.read_text("utf-8")
    first, second = (
        readme.index("uavmission plan missions/coverage-example-4.yaml -o runs/x"),
        readme.index("pip install -e '.[test]' && .venv/bin/python -m pytest"),
    )
    assert first < second < readme.index("## Overview")


def test_replace_block_keeps_the_rest() -> None:
    text = f"head\n{START}\nold\n{END}\ntail\n"
    assert replace_block(text, "new\n") == f"head\n{START}\n\nnew\n\n{END}\ntail\n"
    with pytest.raises(ValueError):
        replace_block("no markers", "x")


def test_readme_example_mission_validates() -> None:
    from uavmission.config.loader import load_mission_text

    readme = README.read_text("utf-8")
    section = readme[readme.index("## Mission files") :]
    example = section[section.index("```yaml\n") + 8 : section.index("```\n", 8)]
    mission = load_mission_text(example, "README.md").mission
    assert len(mission.map.components) == 2 and mission.no_fly[0].name == "mast"


def test_readme_error_example_is_what_validate_prints(tmp_path: Path, monkeypatch) -> None:
    import shlex

    from typer.testing import CliRunner

    from uavmission.cli import app

    readme = README.read_text("utf-8")
    section = readme[readme.index("### Errors") : readme.index("Other one-liners:")]
    for name in ("bad/typo.yaml", "bad/bomb.yaml"):
        after = section[section.index(f"`{name}`") :]
        body = after[
            after.index("```yaml\n") + 8 : after.index("```\n", after.index("```yaml\n") + 8)
        ]
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text(body, encoding="utf-8")
    shown = section[section.index("```text\n") + 8 :].split("```")[0].splitlines()
    command, expected = shown[0], shown[1:]
    args = shlex.split(command.removeprefix("$ uavmission "))
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == expected
