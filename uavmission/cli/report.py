"""`uavmission report RUN... -o REPORTDIR [--format png|svg|pdf]`: figures and report.html.

Reads only each run's MCAP log.  Exit 0 on success, 2 for a bad, missing or foreign log
(one line per problem on stderr), 3 when the report could not be written.
"""

from __future__ import annotations

from pathlib import Path

import typer

from uavmission.cli._common import guarded, value
from uavmission.cli.choices import ReportFormat

DEFAULT_FORMAT = ReportFormat("png")


def run(runs: list[Path], outdir: Path, fmt: str, salvage: bool = False) -> int:
    from uavmission.api.report import build_report

    result = build_report(runs, outdir, fmt=fmt, salvage=salvage)
    for s in result.runs:
        if s.tracked:  # search and track: when the target was found, not the map's H(T)
            first = s.first_detection_s
            figure = "never detected" if first is None else f"first detection {first:.1f} s"
        else:
            h = s.coverage_at["T"]
            figure = "H(T) = " + ("—" if h != h else f"{h:.4f}")
        fallbacks = "" if s.limit_fallbacks is None else f", {s.limit_fallbacks} limit fallbacks"
        typer.echo(f"{s.label}: {s.status}, {s.steps} of {s.planned_steps} steps, "
                   f"{figure}, {s.solver_failures} solver failures{fallbacks}")
    typer.echo(f"wrote {result.html} and {len(result.figures)} figure(s) in {result.outdir}")
    return 0


def register(app: typer.Typer) -> None:
    @app.command()
    def report(
        runs: list[Path] = typer.Argument(  # noqa: B008 (typer's declaration style)
            ..., metavar="RUN", help="Run folders or .mcap files.", show_default=False
        ),
        outdir: Path = typer.Option(  # noqa: B008
            ..., "--output", "-o", metavar="REPORTDIR", help="Folder for the report."
        ),
        fmt: ReportFormat = typer.Option(  # noqa: B008
            DEFAULT_FORMAT, "--format", "-f", help="Figure file format."
        ),
        salvage: bool = typer.Option(
            False,
            "--salvage",
            help="Also read damaged or unfinished logs (a killed run's run.mcap.partial) "
            "up to their first bad record.",
        ),
    ) -> None:
        """Build figures and a self-contained report.html from run logs (MCAP only)."""
        code = guarded(lambda: run(runs, outdir, value(fmt) or "png", salvage))
        if code:
            raise typer.Exit(code)
