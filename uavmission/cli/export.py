"""`uavmission export-waypoints` (placeholder until the export issue lands)."""

from __future__ import annotations

import typer

from uavmission.cli._common import not_built


def register(app: typer.Typer) -> None:
    @app.command(
        "export-waypoints",
        context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    )
    def export_waypoints(ctx: typer.Context) -> None:
        """Export a run's trajectory as CSV, QGC .plan, QGC WPL 110 or GeoJSON."""
        not_built("export-waypoints", "export-waypoints issue")
