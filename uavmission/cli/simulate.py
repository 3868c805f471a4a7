"""`uavmission simulate MISSION -o OUTDIR`: fly the mission on a vehicle model.

Thin: parses the options, loads the mission, calls
:func:`uavmission.api.simulate.run_simulate` with a progress bar, prints the figures (or,
with ``--json``, the summary as JSON).  Exit 0 ok, 1 runtime failure, 2 bad input, 3 the
run folder could not be written, 130 when interrupted (after saving).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from uavmission.cli._common import (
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
from uavmission.cli.choices import Command, Gps, Height, Plant, Turbulence
from uavmission.cli.plan import FORCE_HELP
from uavmission.errors import InputError, Problem


def parse_wind(text: str | None) -> tuple[float | None, float | None]:
    """``SPEED[@DIR]`` -> (speed m/s, direction deg it blows from); raises InputError."""
    if text is None:
        return None, None
    speed_s, _, dir_s = text.partition("@")
    try:
        speed = float(speed_s)
        direction = float(dir_s) if dir_s else 0.0
        if not (math.isfinite(speed) and math.isfinite(direction)) or speed < 0:
            raise ValueError
    except ValueError:
        raise InputError(Problem("command line", "must be SPEED[@DIR]: a speed ≥ 0 in m/s, "
                                 "optionally @ the direction it blows from in degrees "
                                 f"clockwise from north, got {text!r}", "--wind")) from None
    return speed, direction


def _num(v: Any, fmt: str = ".4f") -> str:
    return "—" if v is None else format(float(v), fmt)


def _tracking_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    """The search-and-track figures (thesis chapter 3) of a target run's summary."""
    rows = []
    first = s.get("first_detection_s")
    rows.append(("first detection", "never" if first is None else f"{first:.1f} s"))
    rows.append(("target in view after detection", "—" if s.get("in_view_fraction") is None
                 else f"{100 * s['in_view_fraction']:.1f} % of steps"))
    dist = s.get("distance_after_detection_m") or {}
    if dist.get("mean") is not None:
        rows.append(("distance after detection mean / max",
                     f"{_num(dist['mean'], '.3f')} / {_num(dist.get('max'), '.3f')} m"))
    if s.get("truth_in_region_fraction") is not None:
        rows.append(("truth inside the 95 % region",
                     f"{100 * s['truth_in_region_fraction']:.1f} % of steps"))
    comps = s.get("components") or {}
    if comps:
        rows.append(("belief components median / max",
                     f"{comps.get('median')} / {comps.get('max')}"))
    ft = s.get("filter_time_ms") or {}
    if ft:
        rows.append(("filter time median / p95",
                     f"{_num(ft.get('median'), '.3f')} / {_num(ft.get('p95'), '.3f')} ms"))
    return rows


def _coverage_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    """The coverage figures H(T/4) ... H(T), the mean and the planned H(T)."""
    at, at_t = s["coverage_at"], s["coverage_at_t"]
    rows = [(f"coverage H({key} = {at_t[key]:g} s)", _num(at[key]))
            for key in ("T/4", "T/2", "3T/4", "T")]
    if "coverage_mean" in s:
        rows.append(("coverage mean over T", _num(s["coverage_mean"])))
    if "coverage_planned_final" in s:
        rows.append(("planned coverage H(T)", _num(s["coverage_planned_final"])))
    return rows


def _flight_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    """How the vehicle followed its reference: only where it can differ from it (a
    quadrotor, or a navigation error); the double integrator flies its setpoint exactly."""
    quadrotor = s["plant"] == "quadrotor"
    rows = []
    te = s.get("tracking_error_m") or {}
    if quadrotor or (te.get("max") or 0) > 0:
        rows.append(("horizontal tracking error rms / max", f"{_num(te.get('rms'), '.3f')} / "
                                                 f"{_num(te.get('max'), '.3f')} m"))
    ae = s.get("altitude_error_m")
    if ae is not None and quadrotor:
        rows.append(("altitude error rms / max", f"{_num(ae['rms'], '.3f')} / "
                                                 f"{_num(ae['max'], '.3f')} m"))
    if s.get("min_altitude_m") is not None and quadrotor:
        rows.append(("true altitude min", f"{s['min_altitude_m']:.2f} m above home"))
    ne = s.get("navigation_error_m")
    if ne is not None and ne["max"] > 0:
        rows.append(("navigation error rms / max", f"{_num(ne['rms'], '.3f')} / "
                                                   f"{_num(ne['max'], '.3f')} m"))
        ce = s.get("control_error_m")
        if ce is not None:
            rows.append(("estimate vs reference rms / max", f"{_num(ce['rms'], '.3f')} / "
                                                            f"{_num(ce['max'], '.3f')} m"))
    if quadrotor:  # a double integrator has no attitude and no motors
        rows.append(("max tilt", f"{_num(s['max_tilt_deg'], '.1f')} deg"))
        rows.append(("motor saturation",
                     f"{100 * s['motor_saturation_fraction']:.1f} % of steps"))
    return rows


def format_summary(s: dict[str, Any], outdir: Path | None = None) -> str:
    """The figures as an aligned table, each label naming its summary.json key's figure.

    A search-and-track run (its summary has ``first_detection_s``) shows the tracking
    figures instead of the coverage ones: its coverage of the prior's map is not what it
    was flown for. The flight figures (tracking error, tilt, motors) are shown only where
    the vehicle can depart from its reference.

    Parameters
    ----------
    s : dict
        The run's summary (summary.json's content).
    outdir : pathlib.Path or None
        When given, file names (relative to the run folder in the summary) are shown
        under it.

    Returns
    -------
    str
        One ``label  value`` line per figure.
    """
    st = s["solve_time_ms"]
    track = "first_detection_s" in s  # search and track (thesis chapter 3)
    rows = [("mission", s["mission"]), ("planner", s["planner"]),
            ("plant / command", f"{s['plant']} / {s['command']}")]
    rows += _tracking_rows(s) if track else _coverage_rows(s)
    # a fleet: its separation and one row per vehicle in place of the flight figures
    rows += fleet_rows(s) if "fleet" in s else _flight_rows(s)
    rows.append(("solve time median / p95 / max",
                 f"{_num(st['median'], '.3f')} / {_num(st['p95'], '.3f')} / "
                 f"{_num(st['max'], '.3f')} ms"))
    rows.append(("solver failures", str(s["solver_failures"])))
    if "limit_fallbacks" in s:
        rows.append(("limit fallbacks", str(s["limit_fallbacks"])))
    if s.get("planner_speed_clips") or s.get("planner_area_clips"):
        rows.append(("planner starts adjusted", f"{s.get('planner_speed_clips', 0)} speed > "
                     f"v_max, {s.get('planner_area_clips', 0)} outside / unable to stop in "
                     "the area"))
    if s.get("navigation_margin_m"):
        rows.append(("keep-in margin √((k·σ_h)² + track²)", f"{s['navigation_margin_m']:.2f} m"))
    rows += violation_rows(s)  # the true (flown) path, not the estimate the planner saw
    rows.append(("steps", f"{s['steps']} of {s['planned_steps']}"))
    if s.get("status") == "failed":
        rows.append(("status", f"failed: {s.get('failure')}"))
    rows.append(("wall time", "—" if s["wall_s"] is None else
                 f"{s['wall_s']:.2f} s ({_num(s['real_time_factor'], '.1f')}x real time)"))
    for label in ("trajectory", "summary", "mcap"):
        if s["files"].get(label):
            name = s["files"][label]
            rows.append((label, str(outdir / name) if outdir is not None else name))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def register(app: typer.Typer) -> None:
    @app.command()
    def simulate(
        mission: Annotated[str, typer.Argument(metavar="MISSION", help="Mission YAML file.")],
        output: Annotated[Path, typer.Option(
            "-o", "--output", metavar="OUTDIR", help="Run folder to write (created if missing).",
        )],
        plant: Annotated[Plant | None, typer.Option(
            "--plant", help="The vehicle model (default: the mission's simulation.plant, "
            "else quadrotor).")] = None,
        command: Annotated[Command | None, typer.Option(
            "--command", help="What the planner sends the vehicle (default: the mission's "
            "simulation.command).")] = None,
        wind: Annotated[str | None, typer.Option(
            "--wind", metavar="SPEED[@DIR]",
            help="Mean wind in m/s, @ the direction it blows from (deg from north).")] = None,
        turbulence: Annotated[Turbulence | None, typer.Option(
            "--turbulence", help="Dryden turbulence intensity.")] = None,
        gps: Annotated[Gps | None, typer.Option(
            "--gps", help="Navigation error: none, gps (~1 m drifting bias) or rtk (cm).")] = None,
        height: Annotated[Height | None, typer.Option(
            "--height", help="Altitude estimate: baro (PX4's default reference) or gps "
            "(the profile's vertical error).")] = None,
        seed: Annotated[int | None, typer.Option("--seed", help="Seed of the disturbances.")]
        = None,
        duration: Annotated[float | None, typer.Option(
            "--duration", help="Fly only this many seconds (default: the mission's).")] = None,
        no_timing: Annotated[bool, typer.Option(
            "--no-timing", help="Leave wall-clock figures out (byte-identical reruns).")]
        = False,
        as_json: Annotated[bool, typer.Option(
            "--json", help="Print the summary (summary.json's content) as JSON on stdout, "
            "nothing else there; no progress bar.")] = False,
        quiet: Annotated[bool, typer.Option(
            "--quiet", "-q", help="No progress bar and no summary table.")] = False,
        force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
        from_plan: Annotated[Path | None, typer.Option(
            "--from-plan", metavar="FILE",
            help="Fly this exported .plan or .waypoints file the way PX4's mission mode "
            "does (instead of the planner) and compare its coverage with the plan's.")]
        = None,
        plan_run: Annotated[Path | None, typer.Option(
            "--plan-run", metavar="DIR",
            help="With --from-plan: the run the file was exported from (default: the "
            "figures the .plan embeds, or the run folder it is in).")] = None,
    ) -> None:
        """Fly a mission in closed loop (double integrator or quadrotor) in wind and GPS error."""
        from uavmission.api.mission import open_mission
        from uavmission.api.simulate import SimulateOptions, run_simulate
        from uavmission.cli.plan import _as_option_problems

        def call() -> Any:
            speed, direction = parse_wind(wind)
            loaded = open_mission(mission)
            opts = SimulateOptions(plant=value(plant), command=value(command),
                                   wind_speed=speed, wind_direction=direction,
                                   turbulence=value(turbulence), gps=value(gps),
                                   height=value(height), seed=seed,
                                   duration=duration, timing=not no_timing, force=force)
            try:
                with ProgressBar("simulating", quiet or as_json) as progress:
                    if from_plan is not None:
                        from uavmission.api.fly_plan import run_simulate_plan

                        return run_simulate_plan(loaded, output, from_plan, opts,
                                                 plan_run=plan_run, progress=progress)
                    if plan_run is not None:
                        raise InputError(Problem("command line", "only with --from-plan",
                                                 "--plan-run"))
                    return run_simulate(loaded, output, opts, progress=progress)
            except InputError as exc:
                raise _as_option_problems(exc) from None

        result = guarded(call)
        if as_json:
            print_json(result.summary)
        elif not quiet:
            typer.echo(format_summary(result.summary, result.outdir))
            if from_plan is not None:
                from uavmission.cli.fly_plan import format_from_plan

                typer.echo(format_from_plan(result.summary))
        if result.interrupted:
            err(f"{result.stop_reason}: the run so far is saved in {result.outdir}")
            raise typer.Exit(EXIT_INTERRUPTED)
        if result.summary.get("status") == "failed":
            err(f"error: the run failed: {result.summary.get('failure')} (saved in "
                f"{result.outdir})")
            raise typer.Exit(EXIT_RUNTIME)
        if strict and strict_failure(result.summary):
            raise typer.Exit(EXIT_RUNTIME)
