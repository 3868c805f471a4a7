"""The ``sweep`` use case: run every cell of a sweep file on Dask distributed.

A cell (one mission × planner × grid point × seed, :mod:`uavmission.sweep.config`) is an
ordinary run folder ``OUTDIR/cells/<name>-<hash>/`` written by ``run_plan`` or
``run_simulate`` inside a worker process, plus ``cell.json`` (status, error, wall time,
worker).  The worker writes into ``cells/.tmp-<name>-<random>/`` and renames that folder
into place at the end, so a cell folder is either complete or absent: a worker lost
mid-cell leaves only a temporary folder, Dask runs the cell again on another worker, and
the second attempt to finish finds the folder there and discards its own copy (written
exactly once).

By default the cells run on a ``LocalCluster`` on 127.0.0.1 with one single-threaded worker
process per core (BLAS/OpenMP threads pinned to 1 in each, as the CLI does); ``scheduler``
connects to any running cluster instead (``tcp://host:8786``) whose workers can import
uavmission and see OUTDIR.  At most as many cells are submitted as the cluster has
threads, so an interrupt stops scheduling at once: the first Ctrl-C lets the running
cells finish, a second cancels them.  Cells already complete (``cell.json`` says
completed and ``summary.json`` exists) are not run again; that makes an interrupted sweep
resumable, and a sweep folder that holds the same sweep resumes by default.

At the end ``results.csv`` (and ``results.parquet`` when pyarrow is installed) holds one
row per cell of the sweep, and ``summary.md`` the group means with 95 % t intervals and
the paired differences (:mod:`uavmission.sweep.results`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import resource
import shutil
import signal
import socket
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavmission import __version__
from uavmission.config.loader import LoadedMission, load_mission_text
from uavmission.errors import InputError, Problem, RunError
from uavmission.sweep.config import CellSpec, SweepPlan, load_sweep
from uavmission.sweep.results import (
    Study,
    cell_row,
    csv_text,
    parquet_bytes,
    read_csv,
    summary_markdown,
)
from uavmission.util.atomic import atomic_write_bytes, atomic_write_text

CELLS_DIR = "cells"
CELL_RECORD = "cell.json"
SUMMARY = "summary.json"
SWEEP_RECORD = "sweep.json"
SWEEP_COPY = "sweep.yaml"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
SUMMARY_MD = "summary.md"
TMP_PREFIX = ".tmp-"
WORKER_MARK = "worker.json"  # in a temporary cell folder while a worker runs it
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
# Rough cost per step and per cell for --dry-run before any cell has run (this machine,
# 2 cores; measured cells replace them): the MPC builds its NLP once (≈ 2 s) and solves in
# ≈ 30 ms; the baselines are cheap; a simulation adds the plant's inner loop.
_STEP_S = {"mpc": 0.03, "greedy": 0.003, "lawnmower": 0.001}
_SETUP_S = {"mpc": 2.0, "greedy": 0.2, "lawnmower": 0.2}
_SIMULATE_STEP_S = 0.02
# The workers' own sampling (a stack profiler every 10 ms, system and memory monitors) shares
# the GIL with the cell's thread: with Dask's defaults a cell ran 1.5-1.9× as long in a
# worker as in a plain process on this 2-core machine, with these 1.1-1.3× (the memory
# limit is still enforced, once a second).
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.tick.interval": "1s",
}
NO_WORKERS_WAIT_S = 10.0  # an interrupted sweep waits this long for a cluster with no workers

DASK_MISSING = ("uavmission sweep needs Dask distributed, which is not installed: "
                "pip install 'uavmission[sweep]' (or pip install 'dask[distributed]')")


# ----------------------------------------------------------------------------- one cell
def _run_use_case(spec: CellSpec, loaded: LoadedMission, outdir: Path) -> dict[str, Any]:
    """The one place a cell calls a use case (a thin adapter): its summary dict."""
    opts = spec.option_dict
    if spec.command == "plan":
        from uavmission.api.plan import run_plan

        start = opts.get("start")
        result = run_plan(
            loaded, outdir, mode=opts.get("mode", "receding"), planner_kind=spec.planner,
            duration=opts.get("duration"), horizon=opts.get("horizon"),
            start=None if start is None else (float(start[0]), float(start[1])),
        )
        return result.summary
    from uavmission.api.simulate import run_simulate

    result = run_simulate(loaded, outdir, _simulate_options(spec))
    return result.summary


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
        seed=spec.seed, duration=opts.get("duration"),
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


def _pin_threads() -> None:
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")


def _peak_rss_mb() -> float:
    # ru_maxrss is in KiB on Linux: the worker process's peak since it started.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def cell_complete(folder: Path) -> bool:
    """A cell is complete when its cell.json says completed and its summary.json exists."""
    record = _read_json(folder / CELL_RECORD)
    return bool(record and record.get("status") == "completed"
                and (folder / SUMMARY).is_file())


def _relocate(value: Any, old: str, new: str) -> Any:
    """Paths inside the summary written while the cell lived in its temporary folder."""
    if isinstance(value, str) and value.startswith(old):
        return new + value[len(old):]
    if isinstance(value, dict):
        return {k: _relocate(v, old, new) for k, v in value.items()}
    if isinstance(value, list):
        return [_relocate(v, old, new) for v in value]
    return value


def _summary_status(summary: dict[str, Any]) -> str:
    """completed, interrupted or failed — plan writes ``status``, simulate ``stop_reason``."""
    status = summary.get("status")
    if status is None:
        status = "completed" if summary.get("stop_reason") == "completed" else (
            "interrupted" if summary.get("interrupted") else "failed")
    return str(status)


def run_cell(spec: CellSpec, cells_dir: str) -> dict[str, Any]:
    """Run one cell in this process and move its folder into place; its cell record.

    Runs in a Dask worker (or in-process).  Never raises for a failing cell: the error is
    in the record, the partial run folder is kept for inspection.

    Parameters
    ----------
    spec
        The cell.
    cells_dir
        ``OUTDIR/cells`` as the worker sees it.

    Returns
    -------
    dict
        The cell's ``cell.json`` content (of the attempt whose folder was kept).
    """
    _pin_threads()
    cells = Path(cells_dir)
    final = cells / spec.name
    if cell_complete(final):  # a lost worker's attempt that finished after all
        return _read_json(final / CELL_RECORD) or {}
    tmp = cells / f"{TMP_PREFIX}{spec.name}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    worker = {"host": socket.gethostname(), "pid": os.getpid()}
    atomic_write_text(tmp / WORKER_MARK, json.dumps(worker) + "\n")
    t0, cpu0 = time.perf_counter(), time.thread_time()
    status, error = "completed", None
    try:
        loaded = load_mission_text(spec.mission_text, file=spec.mission_file,
                                   path=Path(spec.mission_file))
        summary = _run_use_case(spec, loaded, tmp)
        status = _summary_status(summary)
        if status != "completed":
            error = f"the run stopped: {summary.get('stop_reason')}"
    except InputError as exc:
        status, error = "failed", "; ".join(str(p) for p in exc.problems)
    except RunError as exc:
        status, error = "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 — any failure of one cell is that cell's result
        status, error = "failed", f"{type(exc).__name__}: {exc}"
    wall_s, cpu_s = time.perf_counter() - t0, time.thread_time() - cpu0
    if error is not None:
        error = error.replace(str(tmp), str(final))
    summary_path = tmp / SUMMARY
    on_disk = _read_json(summary_path)
    if on_disk is not None:
        atomic_write_text(summary_path, json.dumps(_relocate(on_disk, str(tmp), str(final)),
                                                   indent=2) + "\n")
    record = {
        "cell": spec.name,
        "hash": spec.hash,
        "status": status,
        "error": error,
        "wall_s": wall_s,
        "cpu_s": cpu_s,  # this thread's CPU time: the wall time less waiting for a core
        "command": spec.command,
        "mission_file": spec.mission_file,
        "settings": spec.settings(),
        "options": spec.option_dict,
        "overrides": dict(spec.overrides),
        "worker": worker,
        "peak_rss_mb": _peak_rss_mb(),
        "version": __version__,
    }
    atomic_write_text(tmp / CELL_RECORD, json.dumps(record, indent=2) + "\n")
    (tmp / WORKER_MARK).unlink()
    return _move_into_place(tmp, final, record)


def _move_into_place(tmp: Path, final: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Rename ``tmp`` to ``final`` unless a complete attempt is already there."""
    for _ in range(2):
        if cell_complete(final):
            shutil.rmtree(tmp, ignore_errors=True)
            return _read_json(final / CELL_RECORD) or record
        if final.exists():  # a failed or driver-recorded earlier attempt: replace it
            shutil.rmtree(final, ignore_errors=True)
        try:
            os.rename(tmp, final)
            return record
        except OSError:  # another attempt renamed its folder in between: look again
            continue
    raise RunError(f"cannot move the cell folder {tmp} to {final}")


# ----------------------------------------------------------------------------- progress
@dataclass(frozen=True)
class SweepProgress:
    """Counts of a running sweep (cells of this run; ``skipped`` were complete before)."""

    total: int
    skipped: int
    done: int
    failed: int
    running: int
    elapsed_s: float
    eta_s: float | None

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.done - self.failed


@dataclass(frozen=True)
class SweepEvent:
    """What the engine tells its caller: ``started`` (cluster up), ``progress`` (a cell
    finished), ``stopping`` / ``cancelled`` (an interrupt), with a human message."""

    kind: str
    message: str
    progress: SweepProgress | None = None
    dashboard: str | None = None


Notify = Callable[[SweepEvent], None]


@dataclass(frozen=True)
class PlannedCell:
    spec: CellSpec
    complete: bool
    estimate_s: float


@dataclass(frozen=True)
class SweepRun:
    """The result of :func:`run_sweep` (``dry_run``: nothing run, ``cells`` listed)."""

    outdir: Path
    name: str
    total: int
    completed: int
    failed: int
    pending: int
    skipped: int
    interrupted: bool = False
    cancelled: int = 0
    dry_run: bool = False
    cells: list[PlannedCell] = field(default_factory=list)
    estimate_s: float = 0.0
    workers: int = 0
    results_csv: Path | None = None
    results_parquet: Path | None = None
    summary_md: Path | None = None
    startup_s: float = 0.0
    run_s: float = 0.0
    dashboard: str | None = None
    resumed: bool = False


# ----------------------------------------------------------------------------- planning
def plan_sweep(sweep_file: str | Path) -> SweepPlan:
    """Read and check the sweep file and every cell's options (InputError, exit 2)."""
    plan = load_sweep(sweep_file, __version__)
    problems: list[Problem] = []
    checked: set[tuple[str, str, str | None]] = set()
    for spec in plan.cells:
        key = (spec.mission_text, json.dumps(spec.options), spec.planner)
        if key in checked:
            continue
        checked.add(key)
        loaded = load_mission_text(spec.mission_text, file=spec.mission_file,
                                   path=Path(spec.mission_file))
        try:
            _check_use_case(spec, loaded)
        except InputError as exc:
            for p in exc.problems:
                name = p.path.removeprefix("--").split(".")[0]
                where = next(((line, place) for k, line, place in spec.lines
                              if k == name or k.endswith("." + name)), None)
                line, place = where if where else (None, p.path or "")
                problem = Problem(plan.file, f"{Path(spec.mission_file).name}: {p.message}",
                                  place, line)
                if problem not in problems:
                    problems.append(problem)
    if problems:
        raise InputError(problems)
    return plan


def _estimate(spec: CellSpec, measured: dict[tuple[str, str], float]) -> float:
    """Seconds one cell should take: measured s/step of finished cells, else the table."""
    import yaml

    try:
        data = yaml.safe_load(spec.mission_text) or {}
    except yaml.YAMLError:
        data = {}
    planner = data.get("planner") or {}
    T = float(spec.option_dict.get("duration") or planner.get("duration", 30.0))
    Ts = float(planner.get("sample_time", 0.1))
    steps = max(1, round(T / Ts))
    kind = spec.planner or str(planner.get("kind", "mpc"))
    if (spec.command, kind) in measured:
        return measured[(spec.command, kind)] * steps
    step = _STEP_S.get(kind, 0.03) + (_SIMULATE_STEP_S if spec.command == "simulate" else 0)
    return _SETUP_S.get(kind, 1.0) + step * steps


def _measured_rates(outdir: Path, plan: SweepPlan) -> dict[tuple[str, str], float]:
    """Seconds per step by (command, planner) of the complete cells in OUTDIR."""
    sums: dict[tuple[str, str], list[float]] = {}
    for spec in plan.cells:
        folder = outdir / CELLS_DIR / spec.name
        record, summary = _read_json(folder / CELL_RECORD), _read_json(folder / SUMMARY)
        if record and summary and record.get("status") == "completed":
            steps = summary.get("steps") or 0
            if steps:
                key = (spec.command, str(summary.get("planner", spec.planner)))
                sums.setdefault(key, []).append(float(record["wall_s"]) / steps)
    return {k: sum(v) / len(v) for k, v in sums.items()}


def _check_outdir(outdir: Path, plan: SweepPlan, resume: bool) -> bool:
    """InputError if OUTDIR cannot hold this sweep; True when it holds the same sweep."""
    if outdir.exists() and not outdir.is_dir():
        raise InputError(Problem(str(outdir), "exists and is not a folder", "--output"))
    if not outdir.exists() or not any(outdir.iterdir()):
        return False
    record = _read_json(outdir / SWEEP_RECORD)
    if record is None:
        raise InputError(Problem(str(outdir), "is not empty and holds no sweep (no "
                                 f"{SWEEP_RECORD}); choose a new or empty folder", "--output"))
    if record.get("digest") == plan.digest:
        return True
    if not resume:
        raise InputError(Problem(
            str(outdir), f"holds another sweep ({record.get('name')!r}, "
            f"{len(record.get('cells', []))} cells); pass --resume to run this one there "
            "(cells both share are kept) or choose another folder", "--output"))
    return True


def sweep_study(plan: SweepPlan) -> Study:
    """The settings of ``plan``'s cells and their levels, for summary.md and the report."""
    keys = ["mission", "planner" if plan.command == "plan" else "seed", *plan.grid_keys]
    levels: dict[str, list[Any]] = {}
    for spec in plan.cells:
        for k, v in spec.settings().items():
            shown = json.dumps(v) if isinstance(v, list) else v
            if shown not in levels.setdefault(k, []):
                levels[k].append(shown)
    return Study(plan.name, plan.command, keys, levels)


def _sweep_record(plan: SweepPlan) -> dict[str, Any]:
    study = sweep_study(plan)
    return {
        "name": plan.name,
        "description": plan.description,
        "command": plan.command,
        "sweep_file": plan.file,
        "digest": plan.digest,
        "version": __version__,
        "setting_keys": study.setting_keys,
        "levels": study.levels,
        "cells": [{"cell": c.name, "hash": c.hash, "settings": c.settings()}
                  for c in plan.cells],
    }


def _clean_tmp(cells_dir: Path) -> None:
    """Temporary folders of attempts that did not finish (a lost worker, an interrupt)."""
    if cells_dir.is_dir():
        for p in cells_dir.iterdir():
            if p.name.startswith(TMP_PREFIX) and p.is_dir():
                shutil.rmtree(p, ignore_errors=True)


# ----------------------------------------------------------------------------- the cluster
def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise RunError(DASK_MISSING) from None
    return distributed


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None, dashboard: bool = True) -> Any:
    """A Dask client: of the cluster at ``scheduler``, or of a new LocalCluster."""
    import logging

    distributed = _distributed()
    import dask

    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout="15s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise RunError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            try:
                client.register_plugin(_worker_setup_plugin(ignore_interrupt=False))
            except Exception as exc:  # noqa: BLE001 — whatever the workers raised
                raise RunError(f"the workers of {scheduler} cannot run uavmission: "
                               f"{type(exc).__name__}: {exc}") from None
            yield client, None
        finally:
            with contextlib.suppress(Exception):
                client.close()
        return
    n = workers or os.cpu_count() or 1
    env = {var: "1" for var in THREAD_VARS}
    cfg = {"distributed.nanny.pre-spawn-environ": env, **QUIET_WORKERS}
    for var in THREAD_VARS:  # the worker processes inherit the environment too
        os.environ.setdefault(var, "1")
    with dask.config.set(cfg), warnings.catch_warnings():
        # Port 8787 as Dask's default; Dask takes a free one when it is in use (and warns).
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:8787" if dashboard else ":0",
            silence_logs=logging.ERROR,
        )
    try:
        client = distributed.Client(cluster)
        try:
            client.register_plugin(_worker_setup_plugin(ignore_interrupt=True))
            yield client, cluster
        finally:
            with contextlib.suppress(Exception):
                client.close()
    finally:
        with contextlib.suppress(Exception):
            cluster.close()


def _worker_setup_plugin(ignore_interrupt: bool) -> Any:
    """A worker plugin run on every worker (also ones that join or restart later): imports
    the use cases, so their import (seconds: CasADi, SciPy) is paid once per worker at
    start-up rather than inside its first cell, and for the local cluster ignores SIGINT."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class UavmissionWorker(WorkerPlugin):
        name = "uavmission-worker-setup"

        def setup(self, worker: Any) -> None:
            import signal
            import threading

            _pin_threads()
            if ignore_interrupt and threading.current_thread() is threading.main_thread():
                # A Ctrl-C in the terminal reaches the local workers too: they ignore it,
                # so the driver decides whether the running cells finish.
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            import uavmission.api.plan  # noqa: F401
            import uavmission.api.simulate  # noqa: F401

    return UavmissionWorker()


def _dashboard(client: Any, local: bool) -> str | None:
    """The dashboard's address (None when the scheduler serves none; for a local cluster
    also when bokeh, which draws it, is not installed)."""
    if local:
        try:
            import bokeh  # noqa: F401
        except ImportError:
            return None
    try:
        services = client.scheduler_info().get("services", {})
        return client.dashboard_link if "dashboard" in services else None
    except Exception:  # noqa: BLE001 — the address is only informative
        return None


# ----------------------------------------------------------------------------- use case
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
    sweep_file
        The sweep YAML file.
    outdir
        The sweep folder (created; a folder holding the same sweep is resumed).
    scheduler
        Address of a running Dask scheduler; None starts a LocalCluster.
    workers
        Worker processes of the LocalCluster (default: one per core).
    resume
        Run the sweep in a folder that holds another sweep, keeping the shared cells.
    dry_run
        List the cells (complete or to run) and the estimated time; run nothing.
    progress
        Called with a :class:`SweepEvent` when the cluster is up, after every cell and on
        an interrupt.

    Returns
    -------
    SweepRun
        Counts, paths of results.csv / summary.md, whether it was interrupted.
    """
    plan = plan_sweep(sweep_file)
    out = Path(outdir)
    resumed = _check_outdir(out, plan, resume)
    cells_dir = out / CELLS_DIR
    complete = {c.name for c in plan.cells if cell_complete(cells_dir / c.name)}
    measured = _measured_rates(out, plan) if complete else {}
    n_workers = workers or os.cpu_count() or 1
    planned = [PlannedCell(c, c.name in complete, 0.0 if c.name in complete else
                           _estimate(c, measured)) for c in plan.cells]
    estimate = sum(p.estimate_s for p in planned) / (1 if scheduler else n_workers)
    if dry_run:
        return SweepRun(out, plan.name, len(plan.cells), len(complete), 0,
                        len(plan.cells) - len(complete), len(complete), dry_run=True,
                        cells=planned, estimate_s=estimate,
                        workers=0 if scheduler else n_workers, resumed=resumed)

    notify = progress or (lambda _event: None)
    _distributed()  # a clear error before anything is written when Dask is missing
    cells_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / SWEEP_COPY, plan.text)
    atomic_write_text(out / SWEEP_RECORD, json.dumps(_sweep_record(plan), indent=2) + "\n")
    _clean_tmp(cells_dir)
    todo = [c for c in plan.cells if c.name not in complete]
    failures: dict[str, dict[str, Any]] = {}
    interrupted, cancelled = False, 0
    t0 = time.perf_counter()
    startup_s, run_s, dashboard, n_threads = 0.0, 0.0, None, 0
    if todo:
        with _client(scheduler, workers) as (client, _cluster):
            startup_s = time.perf_counter() - t0
            dashboard = _dashboard(client, scheduler is None)
            n_threads = sum(client.nthreads().values())
            where = scheduler or f"a local cluster of {n_threads} worker process(es)"
            notify(SweepEvent("started", f"{len(todo)} cell(s) to run on {where}"
                              + (f", {len(complete)} already complete" if complete else ""),
                              dashboard=dashboard))
            t_run = time.perf_counter()
            interrupted, cancelled = _drive(client, todo, cells_dir, failures, notify,
                                            len(plan.cells), len(complete))
            run_s = time.perf_counter() - t_run
    _clean_tmp(cells_dir)
    for name, record in failures.items():  # cells whose worker never wrote a record
        folder = cells_dir / name
        if not (folder / CELL_RECORD).exists():
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(folder / CELL_RECORD, json.dumps(record, indent=2) + "\n")
    rows = collect_rows(plan, out)
    csv_path, parquet_path, md_path = write_results(out, rows, sweep_study(plan))
    counts = {s: sum(1 for r in rows if r["status"] == s) for s in ("completed", "failed",
                                                                    "pending")}
    return SweepRun(
        out, plan.name, len(plan.cells), counts["completed"], counts["failed"],
        counts["pending"], len(complete), interrupted=interrupted, cancelled=cancelled,
        workers=n_threads, results_csv=csv_path, results_parquet=parquet_path,
        summary_md=md_path, startup_s=startup_s, run_s=run_s, dashboard=dashboard,
        resumed=resumed, estimate_s=estimate,
    )


@contextlib.contextmanager
def _interrupts() -> Iterator[list[int]]:
    """Within the block SIGINT is counted in the yielded list instead of raising (main
    thread only), so an interrupt never lands in the middle of Dask's bookkeeping."""
    caught: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    except ValueError:  # not the main thread: KeyboardInterrupt is counted by the caller
        yield caught
        return
    try:
        yield caught
    finally:
        signal.signal(signal.SIGINT, previous)


def _drive(client: Any, todo: Sequence[CellSpec], cells_dir: Path,
           failures: dict[str, dict[str, Any]], notify: Notify, total: int,
           skipped: int) -> tuple[bool, int]:
    """Submit the cells, at most one per worker thread at a time; (interrupted, cancelled)."""
    distributed = _distributed()
    pending = iter(todo)
    inflight: dict[str, tuple[Any, CellSpec]] = {}
    t0 = time.perf_counter()
    counts = {"done": 0, "failed": 0}
    stopping = False
    no_workers_since: float | None = None

    def top_up() -> None:
        capacity = max(1, sum(client.nthreads().values()))
        while not stopping and len(inflight) < capacity:
            spec = next(pending, None)
            if spec is None:
                return
            fut = client.submit(run_cell, spec, str(cells_dir), pure=False,
                                key=f"cell-{spec.name}-{uuid.uuid4().hex[:6]}")
            inflight[fut.key] = (fut, spec)

    def state() -> SweepProgress:
        elapsed = time.perf_counter() - t0
        finished = counts["done"] + counts["failed"]
        left = len(todo) - finished
        eta = elapsed / finished * left if finished and not stopping else None
        return SweepProgress(total, skipped, counts["done"], counts["failed"], len(inflight),
                             elapsed, eta)

    def cancel(reason: str) -> tuple[bool, int]:
        futures = [f for f, _ in inflight.values()]
        client.cancel(futures)
        notify(SweepEvent("cancelled", f"{reason}: cancelled the {len(futures)} running "
                          "cell(s); their unfinished folders are discarded", state()))
        return True, len(futures)

    def collect(fut: Any) -> None:
        _, spec = inflight.pop(fut.key)
        try:
            record = fut.result()
        except Exception as exc:  # noqa: BLE001 — e.g. KilledWorker after repeated losses
            record = {"cell": spec.name, "hash": spec.hash, "status": "failed",
                      "error": f"{type(exc).__name__}: {exc}", "wall_s": None,
                      "settings": spec.settings()}
            failures[spec.name] = record
        counts["done" if record.get("status") == "completed" else "failed"] += 1
        notify(SweepEvent("progress", f"{spec.name}: {record.get('status')}", state()))

    with _interrupts() as interrupts:
        top_up()
        while inflight:
            try:
                finished = distributed.wait([f for f, _ in inflight.values()], timeout=0.5,
                                            return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = set()
            except KeyboardInterrupt:  # (not the main thread: no handler of ours)
                interrupts.append(signal.SIGINT)
                finished = set()
            if len(interrupts) >= 2:
                return cancel("interrupted again")
            if interrupts and not stopping:
                stopping = True
                notify(SweepEvent("stopping", f"interrupted: no new cells; waiting for the "
                                  f"{len(inflight)} running cell(s) to finish (Ctrl-C again "
                                  "cancels them)", state()))
            for fut in finished:
                collect(fut)
            if finished:
                top_up()
            elif stopping and not client.nthreads():
                # Waiting for cells on a cluster with no workers left (all lost, or stopped
                # by the interrupt): after a while, stop waiting.
                no_workers_since = no_workers_since or time.perf_counter()
                if time.perf_counter() - no_workers_since > NO_WORKERS_WAIT_S:
                    return cancel("no workers left")
            else:
                no_workers_since = None
    return stopping, 0


# ----------------------------------------------------------------------------- results
def collect_rows(plan: SweepPlan, outdir: Path) -> list[dict[str, Any]]:
    """One results row per cell of ``plan`` in order, read from the cell folders."""
    rows = []
    for spec in plan.cells:
        folder = outdir / CELLS_DIR / spec.name
        record = _read_json(folder / CELL_RECORD)
        summary = _read_json(folder / SUMMARY)
        if record is None:
            record = {"cell": spec.name, "status": "pending"}
        rows.append(cell_row(spec.settings(), record, summary))
    return rows


def write_results(outdir: Path, rows: list[dict[str, Any]], study: Study
                  ) -> tuple[Path, Path | None, Path]:
    """results.csv, results.parquet (with pyarrow) and summary.md, atomically."""
    csv_path = outdir / RESULTS_CSV
    atomic_write_text(csv_path, csv_text(rows))
    parquet = parquet_bytes(rows)
    parquet_path = None
    if parquet is not None:
        parquet_path = outdir / RESULTS_PARQUET
        atomic_write_bytes(parquet_path, parquet)
    md_path = outdir / SUMMARY_MD
    atomic_write_text(md_path, summary_markdown(rows, study))
    return csv_path, parquet_path, md_path


def is_sweep_folder(path: str | os.PathLike[str]) -> bool:
    """True for a folder written by ``uavmission sweep`` (it holds sweep.json)."""
    p = Path(path)
    return p.is_dir() and (p / SWEEP_RECORD).is_file() and (p / RESULTS_CSV).is_file()


@dataclass(frozen=True)
class SweepResults:
    """A sweep folder read back: its record, rows and study description."""

    outdir: Path
    record: dict[str, Any]
    rows: list[dict[str, Any]]
    study: Study

    def curve(self, cell: str) -> tuple[list[float], list[float]] | None:
        """(t, H(t)) of a cell from its trajectory.csv, None if it has none."""
        path = self.outdir / CELLS_DIR / cell / "trajectory.csv"
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError:
            return None
        if not lines:
            return None
        header = lines[0].split(",")
        if "t" not in header or "coverage" not in header:
            return None
        it, ic = header.index("t"), header.index("coverage")
        t, h = [], []
        for line in lines[1:]:
            parts = line.split(",")
            try:
                t.append(float(parts[it]))
                h.append(float(parts[ic]))
            except (IndexError, ValueError):
                continue
        return t, h


def read_sweep(outdir: str | Path) -> SweepResults:
    """Read a sweep folder's sweep.json and results.csv (InputError if it is none)."""
    out = Path(outdir)
    record = _read_json(out / SWEEP_RECORD)
    if record is None or not (out / RESULTS_CSV).is_file():
        raise InputError(Problem(str(out), f"not a sweep folder (needs {SWEEP_RECORD} and "
                                 f"{RESULTS_CSV})"))
    rows = read_csv((out / RESULTS_CSV).read_text(encoding="utf-8"))
    levels = {k: list(v) for k, v in (record.get("levels") or {}).items()}
    study = Study(str(record.get("name", out.name)), str(record.get("command", "")),
                  list(record.get("setting_keys") or ["mission"]), levels)
    return SweepResults(out, record, rows, study)


def build_sweep_report(sweep_dir: str | Path, outdir: str | Path, *, fmt: str = "png",
                       progress: Callable[[str], None] | None = None) -> Any:
    """The figures of a study (``uavmission report SWEEPDIR -o REPORTDIR``).

    Returns a :class:`uavmission.api.report.ReportResult` with no per-run summaries.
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
    summary = (results.outdir / SUMMARY_MD)
    text = summary.read_text(encoding="utf-8") if summary.is_file() else ""
    html_path = out / HTML_NAME
    atomic_write_text(html_path, sweep_html(results.study.name, text, embedded))
    return ReportResult(out, html_path, written, [])


def fmt_seconds(s: float | None) -> str:
    """``1 h 02 min``, ``3 min 20 s``, ``12 s`` (— for None)."""
    if s is None or not math.isfinite(s):
        return "—"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


__all__ = [
    "CELLS_DIR", "DASK_MISSING", "PlannedCell", "SweepEvent", "SweepProgress", "SweepResults",
    "SweepRun", "build_sweep_report", "sweep_study", "cell_complete", "collect_rows", "fmt_seconds",
    "is_sweep_folder", "plan_sweep", "read_sweep", "run_cell", "run_sweep", "write_results",
]
