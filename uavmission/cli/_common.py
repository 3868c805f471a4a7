"""Helpers shared by the CLI commands: error reporting and exit codes."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from uavmission.errors import InputError, RunError

T = TypeVar("T")

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_BAD_INPUT = 2


def err(message: str) -> None:
    typer.echo(message, err=True)


def guarded(call: Callable[[], T]) -> T:
    """Run ``call``; turn our exceptions into one-line messages and exit codes.

    Never lets a traceback reach the user for bad input (exit 2) or a runtime
    failure we anticipated (exit 1).
    """
    try:
        return call()
    except InputError as exc:
        for problem in exc.problems:
            err(f"error: {problem}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except RunError as exc:
        err(f"error: {exc}")
        raise typer.Exit(EXIT_RUNTIME) from None
    except KeyboardInterrupt:
        err("interrupted")
        raise typer.Exit(130) from None
    except MemoryError:
        err("error: out of memory")
        raise typer.Exit(EXIT_RUNTIME) from None
    except BrokenPipeError:
        # Output piped into e.g. `head` that closed early: not an error worth a traceback.
        _silence_stdout()
        raise typer.Exit(EXIT_OK) from None
    except OSError as exc:
        # Disk full, permission denied on an output folder, ...: a runtime failure.
        where = f" {exc.filename}" if exc.filename else ""
        err(f"error: cannot access{where}: {exc.strerror or exc}")
        raise typer.Exit(EXIT_RUNTIME) from None


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def not_built(command: str, issue: str) -> None:
    err(f"uavmission {command}: not built yet ({issue}).")
    sys.stderr.flush()
    raise typer.Exit(EXIT_RUNTIME)


class ProgressBar:
    """A lazily opened typer progress bar fed ``(done, total)`` callbacks from the api.

    Use as ``with ProgressBar("planning", quiet) as progress: run(..., progress=progress)``;
    nothing is drawn when ``quiet``.
    """

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label = label
        self.quiet = quiet
        self._bar: Any = None
        self._done = 0

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self._bar is None:
            self._bar = typer.progressbar(length=total, label=self.label, file=sys.stderr)
            self._bar.__enter__()
        self._bar.update(done - self._done)
        self._done = done

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None
