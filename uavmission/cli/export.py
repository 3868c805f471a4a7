"""`uavmission export-waypoints RUN -f FORMAT...`: waypoint files for QGC, Mission Planner,
MAVSDK and GIS tools.

Prints the number of waypoints, the largest deviation from the planned path and every
file written. Exit 0 ok, 2 bad input (including a refused safety check: nothing is
written then), 1 runtime failure, 3 a file could not be written.
"""

from __future__ import annotations

from pathlib import Path

import typer

from uavmission.cli._common import err, guarded
from uavmission.cli.choices import End, ExportFormat, FirmwareChoice

DEFAULT_END = End("rtl")
DEFAULT_FIRMWARE = FirmwareChoice("px4")


def run(
    source: Path,
    formats: list[ExportFormat],
    output: Path | None,
    every: float | None,
    tolerance: float | None,
    end: End,
    firmware: FirmwareChoice,
    source_kind: str = "planned",
    speed_tolerance: float | None = None,
    acceptance: float | None = None,
) -> None:
    from uavmission.api.export import ExportOptions, export_waypoints

    options = ExportOptions(
        formats=tuple(f.value for f in formats) or ("qgc-plan",),
        base=output,
        every=every,
        tolerance=tolerance,
        end=end.value,  # type: ignore[arg-type]
        firmware=firmware.value,  # type: ignore[arg-type]
        source=source_kind,
        speed_tolerance=speed_tolerance,
        acceptance=acceptance,
    )
    result = export_waypoints(source, options, progress=err)
    typer.echo(
        f"{result.count} waypoints ({result.selection}), {result.items} mission items; "
        f"largest deviation from the planned path {result.max_deviation:.3f} m; "
        f"mean speed {result.cruise_speed:.2f} m/s in {result.speed_items} speed change(s); "
        f"acceptance radius {result.acceptance_radius:.2f} m; from the {result.source}"
    )
    for note in result.notes:
        typer.echo(f"note: {note}")
    for path in result.files:
        typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    @app.command("export-waypoints")
    def export_waypoints(
        source: Path = typer.Argument(  # noqa: B008 (typer's declaration style)
            ..., metavar="RUN",
            help="A run folder (from plan or simulate), its run.mcap, or a mission file "
                 "(planned first with its own settings).",
            show_default=False,
        ),
        formats: list[ExportFormat] = typer.Option(  # noqa: B008
            [], "--format", "-f",
            help="Output format; repeat for several files (default: qgc-plan).",
            show_default=False,
        ),
        output: Path | None = typer.Option(  # noqa: B008
            None, "--output", "-o", metavar="BASE",
            help="Write BASE.csv, BASE.plan, BASE.waypoints, BASE.geojson "
                 "(default: RUN/mission; for a mission file ./NAME).",
            show_default=False,
        ),
        every: float | None = typer.Option(
            None, "--every", metavar="SECONDS",
            help="A waypoint every SECONDS of the trajectory (default 0.5).", show_default=False,
        ),
        tolerance: float | None = typer.Option(
            None, "--tolerance", metavar="METRES",
            help="Fewest waypoints whose segments stay within METRES of the planned path "
                 "(Ramer–Douglas–Peucker).", show_default=False,
        ),
        end: End = typer.Option(  # noqa: B008
            DEFAULT_END, "--end", help="What the vehicle does after the last waypoint."
        ),
        firmware: FirmwareChoice = typer.Option(  # noqa: B008
            DEFAULT_FIRMWARE, "--firmware", help="Autopilot the .plan is for."
        ),
        source_kind: str = typer.Option(
            "planned", "--source", metavar="planned|flown",
            help="Of a simulate run: its planned reference (default) or its flown path, "
                 "smoothed and re-timed within max_speed. A plan run has only 'planned'.",
        ),
        speed_tolerance: float | None = typer.Option(
            None, "--speed-tolerance", metavar="M/S",
            help="Consecutive legs whose planned speeds span at most this share one "
                 "DO_CHANGE_SPEED (default 0.25).", show_default=False,
        ),
        acceptance: float | None = typer.Option(
            None, "--acceptance", metavar="FRACTION",
            help="Waypoint acceptance radius as a fraction of the footprint radius "
                 "(default 0.5).", show_default=False,
        ),
    ) -> None:
        """Export a run's trajectory as CSV, QGC .plan, QGC WPL 110 or GeoJSON waypoints."""
        guarded(lambda: run(source, formats, output, every, tolerance, end, firmware,
                            source_kind, speed_tolerance, acceptance))
