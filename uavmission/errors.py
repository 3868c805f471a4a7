"""Exception types shared by every layer.

Each refines the builtin a caller would otherwise catch (as python-control's
``control.exception`` does), so library users can write ``except ValueError`` for bad
input without importing this module.  Only ``uavmission.cli`` turns them into messages
and exit codes:

* :class:`InputError` (a ``ValueError``) -> exit 2: bad input, one line per problem;
* :class:`RunError` (a ``RuntimeError``) -> exit 1: a failure while running;
* :class:`OutputError` (a ``RunError``) -> exit 3: the output folder could not be
  created or a file in it could not be written (disk full, read-only folder,
  permission denied).  The CLI maps any other ``OSError`` that escapes a command to
  exit 3 as well, with the same one-line message naming the file.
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


class InputError(ValueError):
    """Bad input from the user: one or more problems, each reported on its own line.

    Parameters
    ----------
    problems
        One problem or a list of them; kept in order in ``self.problems``.
    """

    def __init__(self, problems: list[Problem] | Problem):
        self.problems = [problems] if isinstance(problems, Problem) else list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class RunError(RuntimeError):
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
