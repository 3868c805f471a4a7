"""`uavmission sweep SWEEP.yaml -o OUTDIR`: run a parameter study on Dask distributed.

Thin: calls :func:`uavmission.api.sweep.run_sweep`, turns its events into a progress line
(done / failed / running, ETA) on stderr and prints what was written.
Exit 0 when every cell completed, 1 when some failed, 2 for a bad sweep file or option,
130 when interrupted (the folder then resumes with the same command).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from uavmission.cli._common import EXIT_RUNTIME, err, guarded
from uavmission.errors import InputError, Problem

if TYPE_CHECKING:
    from uavmission.api.sweep import SweepEvent

EXIT_INTERRUPTED = 130


class _ProgressLine:
    """One status line on stderr, redrawn in place on a terminal."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.open = False

    def __call__(self, event: SweepEvent) -> None:
        from uavmission.api.sweep import fmt_seconds

        if event.kind != "progress":
            self.end()
            err(event.message)
            if event.kind == "started":
                err(f"dashboard: {event.dashboard}" if event.dashboard else
                    "dashboard: not available (pip install bokeh to get Dask's dashboard)")
            return
        if self.quiet or event.progress is None:
            return
        p = event.progress
        line = (f"cells: {p.skipped + p.done}/{p.total} done, {p.failed} failed, "
                f"{p.running} running, ETA {fmt_seconds(p.eta_s)}")
        if self.tty:
            sys.stderr.write("\r\033[K" + line)
            sys.stderr.flush()
            self.open = True
        else:
            err(line)

    def end(self) -> None:
        if self.open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.open = False


def register(app: typer.Typer) -> None:
    @app.command()
    def sweep(
        sweep_file: Annotated[Path, typer.Argument(metavar="SWEEP.yaml",
                                                   help="Sweep file (YAML).")],
        output: Annotated[Path, typer.Option(
            "-o", "--output", metavar="OUTDIR", help="Sweep folder (created if missing).")],
        scheduler: Annotated[str | None, typer.Option(
            "--scheduler", metavar="ADDRESS",
            help="A running Dask scheduler (tcp://host:8786); default: a local cluster.")]
        = None,
        workers: Annotated[int | None, typer.Option(
            "--workers", metavar="N",
            help="Worker processes of the local cluster (default: one per core).")] = None,
        resume: Annotated[bool, typer.Option(
            "--resume", help="Run in a folder that holds another sweep, keeping the cells "
            "both share (the same sweep resumes without it).")] = False,
        dry_run: Annotated[bool, typer.Option(
            "--dry-run", help="List the cells and the estimated time; run nothing.")] = False,
        quiet: Annotated[bool, typer.Option(
            "--quiet", "-q", help="No progress line.")] = False,
    ) -> None:
        """Run every cell of a sweep (mission × planner × grid point × seed) on Dask."""

        def run() -> int:
            from uavmission.api.sweep import fmt_seconds, run_sweep

            if workers is not None and workers < 1:
                raise InputError(Problem("command line", f"must be ≥ 1, got {workers}",
                                         "--workers"))
            if workers is not None and scheduler is not None:
                raise InputError(Problem("command line", "--workers is for the local "
                                         "cluster; a --scheduler's cluster has its own",
                                         "--workers"))
            line = _ProgressLine(quiet)
            try:
                result = run_sweep(sweep_file, output, scheduler=scheduler, workers=workers,
                                   resume=resume, dry_run=dry_run, progress=line)
            finally:
                line.end()
            if dry_run:
                for planned in result.cells:
                    mark = "done " if planned.complete else "to run"
                    typer.echo(f"{mark}  {planned.spec.name}  "
                               f"~{fmt_seconds(planned.estimate_s)}")
                where = (f"on {result.workers} worker(s)" if result.workers
                         else "divided by the cluster's workers")
                typer.echo(f"{result.total} cells, {result.skipped} complete, "
                           f"{result.pending} to run; estimated "
                           f"{fmt_seconds(result.estimate_s)} {where} (rough)")
                return 0
            typer.echo(f"sweep {result.name!r}: {result.completed} of {result.total} cells "
                       f"completed, {result.failed} failed, {result.pending} not run"
                       + (f" ({result.skipped} were complete before)" if result.skipped
                          else ""))
            written = [p for p in (result.results_csv, result.results_parquet,
                                   result.summary_md) if p is not None]
            typer.echo("wrote " + ", ".join(str(p) for p in written))
            if result.interrupted:
                err(f"interrupted: run the same command again to complete the sweep in "
                    f"{output}")
                return EXIT_INTERRUPTED
            return EXIT_RUNTIME if result.failed else 0

        code = guarded(run)
        if code:
            raise typer.Exit(code)
