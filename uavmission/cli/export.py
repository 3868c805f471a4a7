"""`uavmission export-waypoints RUN -f FORMAT...`: waypoint files for QGC, Mission Planner,
MAVSDK and GIS tools.

Prints the number of waypoints, the largest deviation from the planned path and every
file written. Exit 0 ok, 2 bad input (including a refused safety check: nothing is
written then), 1 runtime failure.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import typer

from uavmission.cli._common import err, guarded


class Format(StrEnum):
    csv = "csv"
    qgc_plan = "qgc-plan"
    qgc_wpl = "qgc-wpl"
    geojson = "geojson"


class End(StrEnum):
    rtl = "rtl"
    land = "land"
    hold = "hold"


class Firmware(StrEnum):
    px4 = "px4"
    ardupilot = "ardupilot"


def run(
    source: Path,
    formats: list[Format],
    output: Path | None,
    every: float | None,
    tolerance: float | None,
    end: End,
    firmware: Firmware,
) -> None:
    from uavmission.api.export import ExportOptions, export_waypoints

    options = ExportOptions(
        formats=tuple(f.value for f in formats) or ("qgc-plan",),
        base=output,
        every=every,
        tolerance=tolerance,
        end=end.value,  # type: ignore[arg-type]
        firmware=firmware.value,  # type: ignore[arg-type]
    )
    result = export_waypoints(source, options, progress=err)
    typer.echo(
        f"{result.count} waypoints ({result.selection}), {result.items} mission items; "
        f"largest deviation from the planned path {result.max_deviation:.3f} m; "
        f"speed {result.cruise_speed:.2f} m/s"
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
        formats: list[Format] = typer.Option(  # noqa: B008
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
        end: End = typer.Option(End.rtl, "--end", help="After the last waypoint."),  # noqa: B008
        firmware: Firmware = typer.Option(  # noqa: B008
            Firmware.px4, "--firmware", help="Autopilot the .plan is for."
        ),
    ) -> None:
        """Export a run's trajectory as CSV, QGC .plan, QGC WPL 110 or GeoJSON waypoints."""
        guarded(lambda: run(source, formats, output, every, tolerance, end, firmware))
