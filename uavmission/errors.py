"""Exception types shared by every layer.

Only ``uavmission.cli`` turns these into messages and exit codes:
``InputError`` -> exit 2 (bad input), ``RunError`` -> exit 1 (runtime failure),
``OutputError`` (a ``RunError``) -> the output folder could not be created or written.
"""

from __future__ import annotations

import os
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


class OutputError(RunError):
    """The output could not be written: exit code 3.

    Raised whether the folder could not be created or a file in it could not be
    written; the message is one line, ``cannot write PATH: CAUSE``.

    Parameters
    ----------
    path
        The folder or file that could not be created or written.
    cause
        Why, in words (for an ``OSError``, its ``strerror``; see :meth:`from_os_error`).
    """

    def __init__(self, path: str | os.PathLike[str], cause: str):
        self.path = os.fspath(path)
        self.cause = cause
        super().__init__(f"cannot write {self.path}: {cause}")

    @classmethod
    def from_os_error(
        cls, exc: OSError, path: str | os.PathLike[str] | None = None
    ) -> OutputError:
        """The ``OutputError`` for ``exc``, naming ``path`` when the error names no file.

        Parameters
        ----------
        exc
            The operating system's error (``ENOSPC``, ``EROFS``, ``EACCES`` ...).
        path
            The file being written; used when ``exc`` carries no file name (a failed
            ``write()`` does not), and as a last resort ``"the output"``.

        Returns
        -------
        OutputError
            With the error's file name (or ``path``) and its ``strerror`` as the cause.
        """
        # A failed rename names both files; the destination is the one the user chose.
        name = exc.filename2 or exc.filename or path
        if isinstance(name, str | bytes | os.PathLike):
            where = os.fsdecode(name)
        else:  # None, or a file descriptor
            where = "the output" if name is None else f"file descriptor {name}"
        return cls(where, exc.strerror or str(exc) or type(exc).__name__)
