"""`uavmission report` (placeholder until the MCAP/report issue lands)."""

from __future__ import annotations

import typer

from uavmission.cli._common import not_built


def register(app: typer.Typer) -> None:
    @app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def report(ctx: typer.Context) -> None:
        """Build figures and an HTML report from a run's MCAP log."""
        not_built("report", "MCAP logs and report issue")
