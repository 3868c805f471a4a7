"""`uavmission simulate` (placeholder until the simulate issue lands)."""

from __future__ import annotations

import typer

from uavmission.cli._common import not_built


def register(app: typer.Typer) -> None:
    @app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def simulate(ctx: typer.Context) -> None:
        """Fly a mission in closed loop (double integrator or quadrotor)."""
        not_built("simulate", "simulate issue")
