"""`uavmission plan MISSION -o OUTDIR`: plan a coverage trajectory and write a run folder.

Thin: checks the option values, loads the mission, calls
:func:`uavmission.api.plan.run_plan` with a progress bar, prints a summary table (or,
with ``--json``, the summary as JSON).  A mission's ``target`` section is not used here:
a note on stderr says so.  Exit 0 ok, 1 runtime failure, 2 bad input, 3 the run folder
could not be written, 130 when interrupted (after saving).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from uavmission.cli._common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_RUNTIME,
    STRICT_HELP,
    ProgressBar,
    err,
    fleet_rows,
    guarded,
    print_json,
    strict_failure,
    value,
    violation_rows,
)
from uavmission.cli.choices import Mode, Planner
from uavmission.errors import InputError, Problem

OPTIONS_FILE = "command line"  # the "file" of a bad option in error lines
DEFAULT_MODE = Mode("receding")
TARGET_NOTE = ("note: the mission's target is ignored by plan: it plans coverage of the map; "
               "use simulate to search for and track the target")


def _bad(option: str, message: str) -> InputError:
    return InputError(Problem(OPTIONS_FILE, message, option))


def check_options(
    duration: float | None, horizon: int | None, start: str | None,
) -> tuple[float, float] | None:
    """Raise ``InputError`` naming the option for a bad value; return the parsed start.

    (``--mode`` and ``--planner`` are choices: the parser refuses other values.)
    """
    problems: list[Problem] = []
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        problems += _bad("--duration", f"must be a positive number of seconds, "
                                       f"got {duration:g}").problems
    if horizon is not None and horizon < 1:
        problems += _bad("--horizon", f"must be a positive number of steps, "
                                      f"got {horizon}").problems
    xy = None
    if start is not None:
        parts = start.replace(" ", "").split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            xy = (float(parts[0]), float(parts[1]))
            if not all(math.isfinite(v) for v in xy):
                raise ValueError
        except ValueError:
            problems += _bad("--start", f"must be X,Y (two finite numbers in metres), "
                                        f"got {start!r}").problems
            xy = None
    if problems:
        raise InputError(problems)
    return xy


def _as_option_problems(exc: InputError) -> InputError:
    """Problems about the overrides name the command-line option (``--horizon``)."""
    fixed = [
        Problem(OPTIONS_FILE, p.message, f"--{p.path}", p.line)
        if p.file == "<options>" and p.path and not p.path.startswith("--") else p
        for p in exc.problems
    ]
    return InputError(fixed)


def _num(v: Any, fmt: str = ".4f") -> str:
    return "—" if v is None else format(float(v), fmt)


FORCE_HELP = ("Replace OUTDIR even if it is a non-empty folder that is not a uavmission run "
              "folder (a run folder is always replaced whole, with what was derived from it).")


def planner_label(planner: str, mode: str) -> str:
    """``mpc (receding)`` / ``mpc (offline)``; the other planners have no receding mode,
    so only the offline optimisation they warm-start is named."""
    if planner.startswith("mpc"):
        return f"{planner} ({mode})"
    return f"{planner}, then optimised offline" if mode == "offline" else planner


def format_summary(summary: dict[str, Any], outdir: Path | None = None) -> str:
    """The short table printed after a run; each label names its summary.json key's figure.

    File names (relative to the run folder in the summary) are shown under ``outdir``
    when given.
    """
    at, at_t = summary["coverage_at"], summary["coverage_at_t"]
    st = summary["solve_time_ms"]
    rows = [("mission", summary["mission"]),
            ("planner", planner_label(summary["planner"], summary["mode"]))]
    for key in ("T/4", "T/2", "3T/4", "T"):
        rows.append((f"coverage H({key} = {at_t[key]:g} s)", _num(at[key])))
    rows.append(("coverage mean over T", _num(summary["coverage_mean"])))
    if summary.get("coverage_efficiency") is not None:
        rows.append(("mean / physical bound", f"{_num(summary['coverage_efficiency'], '.3f')} "
                     f"(bound mean {_num(summary['coverage_bound_mean'])})"))
    rows.append(("solve time median / p95 / max",
                 f"{_num(st['median'], '.3f')} / {_num(st['p95'], '.3f')} / "
                 f"{_num(st['max'], '.3f')} ms"))
    rows.append(("solver failures", str(summary["solver_failures"])))
    rows.append(("limit fallbacks", str(summary["limit_fallbacks"])))
    if summary.get("navigation_margin_m"):
        rows.append(("navigation margin (k·σ_h)", f"{summary['navigation_margin_m']:.2f} m"))
    rows += violation_rows(summary)
    rows += fleet_rows(summary)
    rows.append(("steps", f"{summary['steps']} of {summary['planned_steps']}"))
    if summary.get("unsafe_steps"):
        rows.append(("steps even braking left the limits",
                     f"{summary['unsafe_steps']}  <- VIOLATION"))
    if summary.get("status") == "failed":
        rows.append(("status", f"failed: {summary.get('failure')}"))
    if "offline" in summary:
        off = summary["offline"]
        gain = (f"H(T) {_num(off.get('coverage_warm'))} -> {_num(off.get('coverage_optimised'))}"
                if off.get("coverage_optimised") is not None else "no new trajectory")
        rows.append(("offline optimisation",
                     f"{off.get('status')} in {_num(off.get('solve_time_s'), '.2f')} s; {gain}; "
                     f"kept the {off.get('kept')} trajectory "
                     f"(improved: {'yes' if off.get('improved') else 'no'})"))
    rows.append(("wall time", f"{summary['wall_s']:.2f} s"))
    files = summary["files"]
    for label in ("trajectory", "summary", "mission", "mcap"):
        if files.get(label):
            name = files[label]
            rows.append((label, str(outdir / name) if outdir is not None else name))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def register(app: typer.Typer) -> None:
    @app.command()
    def plan(
        mission: Annotated[str, typer.Argument(metavar="MISSION", help="Mission YAML file.")],
        output: Annotated[Path, typer.Option(
            "-o", "--output", metavar="OUTDIR", help="Run folder to write (created if missing).",
        )],
        mode: Annotated[Mode, typer.Option(
            "--mode", help="receding (closed-loop MPC) or offline (one optimisation over the "
            "whole mission, warm-started from the receding result).",
        )] = DEFAULT_MODE,
        planner: Annotated[Planner | None, typer.Option(
            "--planner", help="The planner (default: the mission's planner.kind).",
        )] = None,
        duration: Annotated[float | None, typer.Option(
            "--duration", metavar="S", help="Mission duration T (s); overrides the file.",
        )] = None,
        horizon: Annotated[int | None, typer.Option(
            "--horizon", metavar="N", help="Prediction horizon N (steps); overrides the file.",
        )] = None,
        start: Annotated[str | None, typer.Option(
            "--start", metavar="X,Y", help="Start position (m, at rest); overrides the file.",
        )] = None,
        as_json: Annotated[bool, typer.Option(
            "--json", help="Print the summary (summary.json's content) as JSON on stdout, "
            "nothing else there; no progress bar.",
        )] = False,
        quiet: Annotated[bool, typer.Option(
            "--quiet", "-q", help="No progress bar and no summary table.",
        )] = False,
        force: Annotated[bool, typer.Option(
            "--force", help=FORCE_HELP,
        )] = False,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
    ) -> None:
        """Plan a coverage trajectory (receding horizon or offline) and write OUTDIR."""

        def run() -> int:
            from uavmission.api.mission import open_mission
            from uavmission.api.plan import run_plan

            xy = check_options(duration, horizon, start)
            loaded = open_mission(mission)
            if getattr(loaded.mission, "target", None) is not None:
                err(TARGET_NOTE)
            try:
                with ProgressBar("planning", quiet or as_json) as progress:
                    result = run_plan(loaded, output, mode=value(mode),
                                      planner_kind=value(planner), duration=duration,
                                      horizon=horizon, start=xy, progress=progress,
                                      force=force)
            except InputError as exc:
                raise _as_option_problems(exc) from None
            if as_json:
                print_json(result.summary)
            elif not quiet:
                typer.echo(format_summary(result.summary, output))
            if result.interrupted:
                err(f"{result.stop_reason}: the run so far is saved in {output}")
                return EXIT_INTERRUPTED
            if result.summary.get("status") == "failed":
                err(f"error: the run failed: {result.summary.get('failure')} (saved in "
                    f"{output})")
                return EXIT_RUNTIME
            return strict_failure(result.summary) if strict else 0

        code = guarded(run)
        if code:
            raise typer.Exit(code)


__all__ = ["EXIT_BAD_INPUT", "check_options", "format_summary", "planner_label", "register"]
