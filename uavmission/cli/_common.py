"""Helpers shared by the CLI commands: error reporting, exit codes, choices and JSON output."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from typing import Any, TypeVar

import typer
from typer.core import TyperGroup

from uavmission.errors import InputError, OutputError, RunError

T = TypeVar("T")

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_BAD_INPUT = 2
EXIT_OUTPUT = 3  # the output folder could not be created or a file in it not written
EXIT_INTERRUPTED = 130

# typer >= 0.12 raises click's (or, from 0.2x, its vendored copy of click's) UsageError;
# BadParameter is a UsageError in both, so its base names the right class either way.
_UsageError: type[Exception] = typer.BadParameter.__mro__[1]


def err(message: str) -> None:
    typer.echo(message, err=True)


def guarded(call: Callable[[], T]) -> T:
    """Run ``call``; turn our exceptions into one-line messages and exit codes.

    Never lets a traceback reach the user for bad input (exit 2), a runtime
    failure we anticipated (exit 1) or an output that could not be written (exit 3).
    """
    from uavmission.util.signals import Terminated, stop_on_signals

    try:
        # SIGTERM and SIGHUP (a closed terminal) stop a command as Ctrl-C does
        with stop_on_signals():
            return call()
    except InputError as exc:
        for problem in exc.problems:
            err(f"error: {problem}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except OutputError as exc:
        err(f"error: {exc}")
        raise typer.Exit(EXIT_OUTPUT) from None
    except RunError as exc:
        err(f"error: {exc}")
        raise typer.Exit(EXIT_RUNTIME) from None
    except (KeyboardInterrupt, Terminated):
        err("interrupted")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except MemoryError:
        err("error: out of memory")
        raise typer.Exit(EXIT_RUNTIME) from None
    except BrokenPipeError:
        # Output piped into e.g. `head` that closed early: not an error worth a traceback.
        _silence_stdout()
        raise typer.Exit(EXIT_OK) from None
    except OSError as exc:
        # Inputs are read through loaders that report their own problems (exit 2), so an
        # OSError reaching here is an output that could not be written: disk full, a
        # read-only folder, permission denied.
        err(f"error: {OutputError.from_os_error(exc)}")
        raise typer.Exit(EXIT_OUTPUT) from None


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


def choice(name: str, values: Iterable[str]) -> type[StrEnum]:
    """An enum of the allowed ``values`` of one option, so ``--help`` lists them.

    Parameters
    ----------
    name
        The enum's class name (shown nowhere; for tracebacks and reprs).
    values
        The allowed values, in the order ``--help`` shows them; taken from the registry
        that defines them so the command line cannot drift from it.

    Returns
    -------
    type[StrEnum]
        An enum whose members' values (and names) are ``values``.
    """
    return StrEnum(name, [(v, v) for v in values])  # type: ignore[return-value]


def value(member: StrEnum | None) -> str | None:
    """The plain string of a choice (``None`` stays ``None``): what the api takes."""
    return None if member is None else str(member.value)


def print_json(document: Any) -> None:
    """Print ``document`` as the one JSON document on stdout (for ``--json``)."""
    typer.echo(json.dumps(document, indent=2, allow_nan=False, ensure_ascii=False))


def usage_line(exc: Exception) -> str:
    """One line for a command-line usage error: ``command line: --opt: what is wrong``."""
    param = getattr(exc, "param", None)
    ctx = getattr(exc, "ctx", None)
    if type(exc).__name__ == "BadParameter" and param is not None:
        # A bad value: name the option by its long spelling, as our other errors do.
        opts = [o for o in getattr(param, "opts", []) if o.startswith("--")]
        where = opts[0] if opts else getattr(param, "human_readable_name", param.name)
        # typer >= 0.2x validates with pydantic, whose messages start "Value error, ".
        what = str(getattr(exc, "message", exc)).removeprefix("Value error, ")
        text = f"{where}: {what}"
    else:
        format_message = getattr(exc, "format_message", None)
        text = format_message() if format_message is not None else str(exc)
    text = " ".join(text.split())  # one line, whatever the message held
    hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
    return f"command line: {text.rstrip('.')}{hint}"


@contextmanager
def _one_line_usage_errors() -> Iterator[None]:
    try:
        yield
    except _UsageError as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            raise  # `uavmission` alone prints the help, as it should
        err(f"error: {usage_line(exc)}")
        raise typer.Exit(EXIT_BAD_INPUT) from None


class OneLineErrors(TyperGroup):
    """The root command: a usage error (unknown option, bad choice, missing argument) is
    one ``error: command line: ...`` line and exit 2, like every other bad input."""

    def make_context(self, *args: Any, **kwargs: Any) -> Any:
        with _one_line_usage_errors():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx: Any) -> Any:
        with _one_line_usage_errors():
            return super().invoke(ctx)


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


STRICT_HELP = ("Exit 1 when the (true) path broke the area, a no-fly zone or the altitude "
               "band at any sample (for scripts and CI pipelines).")
_KIND_LABELS = (("area", "outside the area"), ("no_fly", "inside a no-fly zone"),
                ("altitude", "outside the altitude band"))


def violation_rows(summary: dict[str, Any]) -> list[tuple[str, str]]:
    """Summary-table rows of the true path's violations: samples and worst distance.

    Parameters
    ----------
    summary : dict
        A run's summary (its ``violations`` block; absent: no rows).

    Returns
    -------
    list of (label, value)
    """
    block = summary.get("violations")
    if not block:
        return []
    # a fleet's block counts the samples of every vehicle
    total = (summary.get("steps", 0) + 1) * max(1, len(summary.get("vehicles") or ()))
    rows = []
    for kind, label in _KIND_LABELS:
        v = block.get(kind)
        if v is None:
            continue
        n = int(v["samples"])
        text = f"{n} of {total} samples"
        if n:
            text += f", worst {v['worst_m']:.2f} m, first at {v['first_s']:.1f} s  <- VIOLATION"
        rows.append((f"true path {label}", text))
    return rows


def violation_total(summary: dict[str, Any]) -> int:
    """Violating samples of every kind in ``summary`` (0 without a ``violations`` block).

    Parameters
    ----------
    summary : dict

    Returns
    -------
    int
    """
    fleet = summary.get("fleet") or {}
    return (sum(int(v["samples"]) for v in (summary.get("violations") or {}).values())
            + int(fleet.get("separation_violations") or 0))


def _m(value: Any) -> str:
    return "—" if value is None else f"{float(value):.2f} m"


def fleet_rows(summary: dict[str, Any]) -> list[tuple[str, str]]:
    """Summary-table rows of a fleet run: the separation kept (true positions) and one
    row per vehicle (coverage contribution, distance, closest approach; flown: navigation
    and tracking error, samples of its true path outside the mission's limits).

    Parameters
    ----------
    summary : dict
        A fleet run's summary (without a ``fleet`` block: no rows).

    Returns
    -------
    list of (label, value)
    """
    fleet = summary.get("fleet")
    if not fleet:
        return []
    sep = float(fleet["separation"])
    n = int(fleet.get("separation_violations") or 0)
    text = f"closest {_m(fleet.get('min_separation_flown'))} (kept ≥ {sep:g} m)"
    if n:
        first = fleet.get("first_separation_violation_s")
        text += (f", {n} pair-samples closer"
                 + (f", first at {first:.1f} s" if first is not None else "")
                 + "  <- VIOLATION")
    rows = [("fleet", f"{fleet['vehicles']} vehicles, {fleet['coordination']}, comms "
             f"{fleet['comms']['lost']} of {fleet['comms']['messages']} plans lost"),
            ("separation (true positions)", text)]
    for v in summary.get("vehicles") or ():
        parts = [f"H {v['coverage_contribution']:.4f}", f"{v['distance_m']:.1f} m flown",
                 f"closest {_m(v.get('min_separation_m'))}"]
        if "navigation_error_m" in v:
            parts.append(f"nav err rms {v['navigation_error_m']['rms']:.2f} m")
        if "tracking_error_m" in v:
            parts.append(f"tracking rms {v['tracking_error_m']['rms']:.2f} m")
        if "violations" in v:
            bad = sum(int(b["samples"]) for b in v["violations"].values())
            parts.append(f"{bad} samples off limits" + ("  <- VIOLATION" if bad else ""))
        rows.append((f"vehicle {v['name']}", ", ".join(parts)))
    return rows


def strict_failure(summary: dict[str, Any]) -> int:
    """The exit code ``--strict`` asks for: 1 when the path broke a limit, else 0.

    Parameters
    ----------
    summary : dict

    Returns
    -------
    int
    """
    n = violation_total(summary)
    if n:
        err(f"error: --strict: the path broke the mission's limits at {n} samples "
            "(see violations in summary.json)")
        return EXIT_RUNTIME
    return EXIT_OK
