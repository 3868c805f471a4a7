"""Exception types shared by every layer.

Only ``uavmission.cli`` turns these into messages and exit codes:
``InputError`` -> exit 2 (bad input), ``RunError`` -> exit 1 (runtime failure).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem with one input, printed as ``FILE:LINE: field.path: message``."""

    file: str
    message: str
    path: str = ""
    line: int | None = None

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


class InputError(Exception):
    """Bad input from the user: one or more problems, each reported on its own line."""

    def __init__(self, problems: list[Problem] | Problem):
        self.problems = [problems] if isinstance(problems, Problem) else list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class RunError(Exception):
    """A failure while running (not the user's input): exit code 1."""
