"""Use case: validate mission files and summarise the valid ones (no printing)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from uavmission.config.loader import load_mission
from uavmission.config.summary import MissionSummary, summarise
from uavmission.errors import InputError, Problem


@dataclass(frozen=True)
class ValidationResult:
    """The outcome for one file: ``ok`` with a ``summary``, or the ``problems`` found."""

    path: Path
    ok: bool
    problems: list[Problem] = field(default_factory=list)
    summary: MissionSummary | None = None
    notes: list[str] = field(default_factory=list)


def validate_mission(path: str | Path) -> ValidationResult:
    """Validate one mission file; never raises for bad input."""
    try:
        loaded = load_mission(path)
    except InputError as exc:
        return ValidationResult(path=Path(path), ok=False, problems=list(exc.problems))
    return ValidationResult(
        path=Path(path), ok=True, summary=summarise(loaded.mission), notes=list(loaded.notes)
    )


def validate_missions(paths: Iterable[str | Path]) -> list[ValidationResult]:
    """Validate each file independently, in order; one result per path."""
    return [validate_mission(p) for p in paths]
