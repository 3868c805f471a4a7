"""The ``sweep`` use case: run every cell of a sweep file on Dask distributed.

A cell (one mission × planner × grid point × seed, :mod:`uavmission.sweep.config`) is an
ordinary run folder ``OUTDIR/cells/<name>-<hash>/`` written by ``run_plan`` or
``run_simulate`` inside a worker process (:mod:`uavmission.sweep.cells`), plus
``cell.json``.  The engine (:mod:`uavmission.sweep.engine`, on a LocalCluster or any
cluster by address, :mod:`uavmission.sweep.cluster`) runs the cells not yet complete, so
an interrupted sweep resumes; at the end ``results.csv`` and ``summary.md`` hold one row
per cell and the group statistics (:mod:`uavmission.sweep.folder`).  This module holds
only the use cases and the one adapter from a cell to ``run_plan`` / ``run_simulate``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavmission import __version__
from uavmission.config.loader import LoadedMission, load_mission_text
from uavmission.errors import InputError, Problem
from uavmission.sweep import cells, engine, folder, planning
from uavmission.sweep.cluster import DASK_MISSING, require_distributed
from uavmission.sweep.config import CellSpec, SweepPlan, load_sweep
from uavmission.sweep.folder import (
    CELLS_DIR,
    SweepResults,
    cell_complete,
    collect_rows,
    is_sweep_folder,
    read_sweep,
    sweep_study,
    write_results,
)
from uavmission.sweep.outcome import (
    Notify,
    PlannedCell,
    SweepEvent,
    SweepProgress,
    SweepRun,
    fmt_seconds,
)
from uavmission.util.atomic import atomic_write_bytes, atomic_write_text

# What every worker imports at start-up, so a cell does not pay for it (CasADi, SciPy).
USE_CASE_MODULES = ("uavmission.api.plan", "uavmission.api.simulate")


# ----------------------------------------------------------------------------- one cell
def _simulate_options(spec: CellSpec) -> Any:
    from uavmission.api.simulate import SimulateOptions

    opts = spec.option_dict
    wind = opts.get("wind")
    speed, direction = (None, None)
    if isinstance(wind, list):
        speed, direction = float(wind[0]), float(wind[1])
    elif wind is not None:
        speed = float(wind)
    return SimulateOptions(
        plant=opts.get("plant"), command=opts.get("command"), wind_speed=speed,
        wind_direction=direction, turbulence=opts.get("turbulence"), gps=opts.get("gps"),
        seed=spec.seed, duration=opts.get("duration"), force=True,
    )


def _check_use_case(spec: CellSpec, loaded: LoadedMission) -> None:
    """The use case's own option checks, before any cell runs (raises InputError)."""
    opts = spec.option_dict
    if spec.command == "plan":
        from uavmission.api.problem import check_overrides, coverage_problem

        T, N = check_overrides(loaded.mission, duration=opts.get("duration"),
                               horizon=opts.get("horizon"))
        coverage_problem(loaded.mission, duration=T, horizon=N, start=opts.get("start"))
    else:
        from uavmission.api.simulate import simulation_settings

        simulation_settings(loaded, _simulate_options(spec))


def _run_use_case(spec: CellSpec, outdir: Path) -> dict[str, Any]:
    """The one place a cell calls a use case (a thin adapter): its summary dict.

    ``force``: the run replaces ``outdir``, the cell's fresh temporary folder, which holds
    only the worker's mark (the run folder refuses a non-empty folder that is no run).
    """
    loaded = load_mission_text(spec.mission_text, file=spec.mission_file,
                               path=Path(spec.mission_file))
    opts = spec.option_dict
    if spec.command == "plan":
        from uavmission.api.plan import run_plan

        start = opts.get("start")
        return run_plan(
            loaded, outdir, mode=opts.get("mode", "receding"), planner_kind=spec.planner,
            duration=opts.get("duration"), horizon=opts.get("horizon"),
            start=None if start is None else (float(start[0]), float(start[1])), force=True,
        ).summary
    from uavmission.api.simulate import run_simulate

    return run_simulate(loaded, outdir, _simulate_options(spec)).summary


def run_cell(spec: CellSpec, cells_dir: str) -> dict[str, Any]:
    """Run one cell in this process (what a worker runs) and move its folder into place.

    Parameters
    ----------
    spec : CellSpec
        The cell.
    cells_dir : str
        ``OUTDIR/cells`` as the worker sees it.

    Returns
    -------
    dict
        The cell's ``cell.json`` content; a failing cell's error is in it (never raised).
    """
    return cells.run_cell(spec, cells_dir, _run_use_case)


# ----------------------------------------------------------------------------- use cases
def plan_sweep(sweep_file: str | Path) -> SweepPlan:
    """Read and check the sweep file and every cell's options (InputError, exit 2).

    Parameters
    ----------
    sweep_file : str or Path
        The sweep YAML file.

    Returns
    -------
    SweepPlan
        The checked sweep and its cells.
    """
    plan = load_sweep(sweep_file, __version__)
    planning.check_cells(plan, _check_use_case)
    return plan


def run_sweep(
    sweep_file: str | Path,
    outdir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    dry_run: bool = False,
    progress: Notify | None = None,
) -> SweepRun:
    """Run the sweep ``sweep_file`` into ``outdir`` (see the module docstring).

    Parameters
    ----------
    sweep_file : str or Path
        The sweep YAML file.
    outdir : str or Path
        The sweep folder (created; a folder holding the same sweep is resumed).
    scheduler : str or None
        Address of a running Dask scheduler; None starts a LocalCluster.
    workers : int or None
        Worker processes of the LocalCluster (default: one per core).
    resume : bool
        Run the sweep in a folder that holds another sweep, keeping the shared cells.
    dry_run : bool
        List the cells (complete or to run) and the estimated time; run nothing.
    progress : callable or None
        Called with a :class:`SweepEvent` when the cluster is up, after every cell and on
        an interrupt.

    Returns
    -------
    SweepRun
        Counts, paths of results.csv / summary.md, whether it was interrupted.
    """
    plan = plan_sweep(sweep_file)
    out = Path(outdir)
    resumed = folder.check_outdir(out, plan, resume)
    complete = folder.complete_cells(plan, out)
    planned = planning.planned_cells(plan, out, complete)
    n_workers = workers or os.cpu_count() or 1
    estimate = sum(p.estimate_s for p in planned) / (1 if scheduler else n_workers)
    if dry_run:
        return SweepRun(out, plan.name, len(plan.cells), len(complete), 0,
                        len(plan.cells) - len(complete), len(complete), dry_run=True,
                        cells=planned, estimate_s=estimate,
                        workers=0 if scheduler else n_workers, resumed=resumed)
    require_distributed()  # a clear error before anything is written when Dask is missing
    cells_dir = folder.start_folder(out, plan)
    todo = [c for c in plan.cells if c.name not in complete]
    ran = engine.run_cells(todo, cells_dir, run_cell, scheduler=scheduler, workers=workers,
                           preload=USE_CASE_MODULES, notify=progress or (lambda _event: None),
                           total=len(plan.cells), skipped=len(complete))
    return _finish(plan, out, ran, len(complete), resumed, estimate)


def _finish(plan: SweepPlan, out: Path, ran: engine.EngineRun, skipped: int, resumed: bool,
            estimate: float) -> SweepRun:
    """Record the lost cells, write results.csv and summary.md; the run's counts."""
    counts, (csv_path, parquet_path, md_path) = folder.finish_results(plan, out, ran.failures)
    return SweepRun(
        out, plan.name, len(plan.cells), counts["completed"], counts["failed"],
        counts["pending"], skipped, interrupted=ran.interrupted, cancelled=ran.cancelled,
        workers=ran.workers, results_csv=csv_path, results_parquet=parquet_path,
        summary_md=md_path, startup_s=ran.startup_s, run_s=ran.run_s,
        dashboard=ran.dashboard, resumed=resumed, estimate_s=estimate,
    )


def build_sweep_report(sweep_dir: str | Path, outdir: str | Path, *, fmt: str = "png",
                       progress: Callable[[str], None] | None = None) -> Any:
    """The figures of a study (``uavmission report SWEEPDIR -o REPORTDIR``).

    Parameters
    ----------
    sweep_dir : str or Path
        The sweep folder.
    outdir : str or Path
        The report folder (created).
    fmt : str
        Figure format, one of :data:`uavmission.api.report.FORMATS`.
    progress : callable or None
        Called with a line per figure.

    Returns
    -------
    uavmission.api.report.ReportResult
        The report's files, with no per-run summaries.
    """
    from uavmission.api.report import FORMATS, HTML_NAME, ReportResult, _render
    from uavmission.report.sweep import build_sweep_figures, sweep_html

    if fmt not in FORMATS:
        raise InputError(Problem("--format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}"))
    say = progress or (lambda _msg: None)
    results = read_sweep(sweep_dir)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    embedded: list[tuple[str, bytes]] = []
    for name, title, fig in build_sweep_figures(results.rows, results.study, results.curve):
        say(f"figure {name}.{fmt}")
        data = _render(fig, fmt)
        atomic_write_bytes(out / f"{name}.{fmt}", data)
        written.append(out / f"{name}.{fmt}")
        embedded.append((title, data if fmt == "png" else _render(fig, "png")))
        import matplotlib.pyplot as plt

        plt.close(fig)
    summary = results.outdir / folder.SUMMARY_MD
    text = summary.read_text(encoding="utf-8") if summary.is_file() else ""
    html_path = out / HTML_NAME
    atomic_write_text(html_path, sweep_html(results.study.name, text, embedded))
    return ReportResult(out, html_path, written, [])


__all__ = [
    "CELLS_DIR", "DASK_MISSING", "PlannedCell", "SweepEvent", "SweepProgress", "SweepResults",
    "SweepRun", "build_sweep_report", "sweep_study", "cell_complete", "collect_rows", "fmt_seconds",
    "is_sweep_folder", "plan_sweep", "read_sweep", "run_cell", "run_sweep", "write_results",
]
