"""`uavmission plan` (placeholder until the coverage-planning issue lands)."""

from __future__ import annotations

import typer

from uavmission.cli._common import not_built


def register(app: typer.Typer) -> None:
    @app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def plan(ctx: typer.Context) -> None:
        """Plan a coverage trajectory (offline or receding horizon)."""
        not_built("plan", "coverage-planning issue")
