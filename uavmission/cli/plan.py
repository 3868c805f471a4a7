"""`uavmission plan MISSION -o OUTDIR`: plan a coverage trajectory and write a run folder.

Thin: checks the option values, loads the mission, calls
:func:`uavmission.api.plan.run_plan` with a progress bar, prints a summary table.
Exit 0 ok, 1 runtime failure, 2 bad input, 130 when interrupted (after saving).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from uavmission.cli._common import EXIT_BAD_INPUT, ProgressBar, err, guarded
from uavmission.errors import InputError, Problem

EXIT_INTERRUPTED = 130
MODES = ("receding", "offline")
PLANNERS = ("mpc", "mpc-local", "lawnmower", "greedy")
OPTIONS_FILE = "command line"  # the "file" of a bad option in error lines


def _bad(option: str, message: str) -> InputError:
    return InputError(Problem(OPTIONS_FILE, message, option))


def check_options(
    mode: str, planner: str | None, duration: float | None, horizon: int | None,
    start: str | None,
) -> tuple[float, float] | None:
    """Raise ``InputError`` naming the option for a bad value; return the parsed start."""
    problems: list[Problem] = []
    if mode not in MODES:
        problems += _bad("--mode", f"must be one of {', '.join(MODES)}, got {mode!r}").problems
    if planner is not None and planner not in PLANNERS:
        problems += _bad("--planner", f"must be one of {', '.join(PLANNERS)}, "
                                      f"got {planner!r}").problems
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


def format_summary(summary: dict[str, Any]) -> str:
    """The short table printed after a run."""
    at, at_t = summary["coverage_at"], summary["coverage_at_t"]
    st = summary["solve_time_ms"]
    rows = [("mission", summary["mission"]),
            ("planner", f"{summary['planner']} ({summary['mode']})")]
    for key in ("T/4", "T/2", "3T/4", "T"):
        rows.append((f"coverage H({key} = {at_t[key]:g} s)", _num(at[key])))
    rows.append(("coverage mean over T", _num(summary["coverage_mean"])))
    rows.append(("solve time median / p95 / max",
                 f"{_num(st['median'], '.3f')} / {_num(st['p95'], '.3f')} / "
                 f"{_num(st['max'], '.3f')} ms"))
    rows.append(("solver failures", str(summary["solver_failures"])))
    rows.append(("limit fallbacks", str(summary["limit_fallbacks"])))
    rows.append(("steps", f"{summary['steps']} of {summary['planned_steps']}"))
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
            rows.append((label, files[label]))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def register(app: typer.Typer) -> None:
    @app.command()
    def plan(
        mission: Annotated[str, typer.Argument(metavar="MISSION", help="Mission YAML file.")],
        output: Annotated[Path, typer.Option(
            "-o", "--output", metavar="OUTDIR", help="Run folder to write (created if missing).",
        )],
        mode: Annotated[str, typer.Option(
            "--mode", help="receding (closed-loop MPC) or offline (one optimisation over the "
            "whole mission, warm-started from the receding result).",
        )] = "receding",
        planner: Annotated[str | None, typer.Option(
            "--planner", help="mpc, mpc-local, lawnmower or greedy (default: the mission's "
            "planner.kind).",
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
        quiet: Annotated[bool, typer.Option(
            "--quiet", "-q", help="No progress bar and no summary table.",
        )] = False,
    ) -> None:
        """Plan a coverage trajectory (receding horizon or offline) and write OUTDIR."""

        def run() -> int:
            from uavmission.api.mission import open_mission
            from uavmission.api.plan import run_plan

            xy = check_options(mode, planner, duration, horizon, start)
            loaded = open_mission(mission)
            try:
                with ProgressBar("planning", quiet) as progress:
                    result = run_plan(loaded, output, mode=mode, planner_kind=planner,
                                      duration=duration, horizon=horizon, start=xy,
                                      progress=progress)
            except InputError as exc:
                raise _as_option_problems(exc) from None
            if not quiet:
                typer.echo(format_summary(result.summary))
            if result.interrupted:
                err(f"{result.stop_reason}: the run so far is saved in {output}")
                return EXIT_INTERRUPTED
            return 0

        code = guarded(run)
        if code:
            raise typer.Exit(code)


__all__ = ["EXIT_BAD_INPUT", "check_options", "format_summary", "register"]
