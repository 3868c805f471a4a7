"""`uavmission validate` (filled in by the foundation work)."""

from __future__ import annotations

import typer

from uavmission.cli._common import not_built


def register(app: typer.Typer) -> None:
    @app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def validate(ctx: typer.Context) -> None:
        """Validate mission files and print a summary of each."""
        not_built("validate", "foundation issue")
