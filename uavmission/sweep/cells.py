"""One cell in a worker process: its run folder appears whole or not at all.

The worker writes into ``cells/.tmp-<name>-<random>/`` and renames that folder into place
at the end, so a cell folder is either complete or absent: a worker lost mid-cell leaves
only a temporary folder, Dask runs the cell again on another worker, and the second
attempt to finish finds the folder there and discards its own copy (written exactly once).

What the cell runs is given by the caller (``run``: the use case, see
:mod:`uavmission.api.sweep`), so this module needs no use case itself.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import socket
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavmission import __version__
from uavmission.errors import InputError, RunError
from uavmission.sweep.config import CellSpec
from uavmission.sweep.folder import (
    CELL_RECORD,
    SUMMARY,
    TMP_PREFIX,
    WORKER_MARK,
    cell_complete,
    read_json,
    write_json,
)
from uavmission.util.atomic import atomic_write_text

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

RunUseCase = Callable[[CellSpec, Path], dict[str, Any]]
"""Runs a cell's use case into the given run folder and returns its summary dict."""


def pin_threads() -> None:
    """Pin BLAS/OpenMP to one thread in this process (unless the environment says else)."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")


def _peak_rss_mb() -> float:
    # ru_maxrss is in KiB on Linux: the worker process's peak since it started.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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


def _attempt(spec: CellSpec, run: RunUseCase, tmp: Path) -> tuple[str, str | None]:
    """Run the use case into ``tmp``; (status, error) — a failure is the cell's result."""
    try:
        summary = run(spec, tmp)
    except InputError as exc:
        return "failed", "; ".join(str(p) for p in exc.problems)
    except RunError as exc:
        return "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 — any failure of one cell is that cell's result
        return "failed", f"{type(exc).__name__}: {exc}"
    status = _summary_status(summary)
    if status != "completed":
        return status, f"the run stopped: {summary.get('stop_reason')}"
    return status, None


def _cell_record(spec: CellSpec, status: str, error: str | None, wall_s: float,
                 cpu_s: float, worker: dict[str, Any]) -> dict[str, Any]:
    return {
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


def run_cell(spec: CellSpec, cells_dir: str, run: RunUseCase) -> dict[str, Any]:
    """Run one cell in this process and move its folder into place.

    Runs in a Dask worker (or in-process).  Never raises for a failing cell: the error is
    in the record, the partial run folder is kept for inspection.

    Parameters
    ----------
    spec : CellSpec
        The cell.
    cells_dir : str
        ``OUTDIR/cells`` as the worker sees it.
    run : callable
        ``run(spec, run_folder) -> summary``: the cell's use case.

    Returns
    -------
    dict
        The cell's ``cell.json`` content (of the attempt whose folder was kept).
    """
    pin_threads()
    cells = Path(cells_dir)
    final = cells / spec.name
    if cell_complete(final):  # a lost worker's attempt that finished after all
        return read_json(final / CELL_RECORD) or {}
    tmp = cells / f"{TMP_PREFIX}{spec.name}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    worker = {"host": socket.gethostname(), "pid": os.getpid()}
    atomic_write_text(tmp / WORKER_MARK, json.dumps(worker) + "\n")
    t0, cpu0 = time.perf_counter(), time.thread_time()
    status, error = _attempt(spec, run, tmp)
    wall_s, cpu_s = time.perf_counter() - t0, time.thread_time() - cpu0
    if error is not None:
        error = error.replace(str(tmp), str(final))
    on_disk = read_json(tmp / SUMMARY)
    if on_disk is not None:
        write_json(tmp / SUMMARY, _relocate(on_disk, str(tmp), str(final)))
    record = _cell_record(spec, status, error, wall_s, cpu_s, worker)
    write_json(tmp / CELL_RECORD, record)
    (tmp / WORKER_MARK).unlink(missing_ok=True)  # the run replaced the folder
    return _move_into_place(tmp, final, record)


def _move_into_place(tmp: Path, final: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Rename ``tmp`` to ``final`` unless a complete attempt is already there."""
    for _ in range(2):
        if cell_complete(final):
            shutil.rmtree(tmp, ignore_errors=True)
            return read_json(final / CELL_RECORD) or record
        if final.exists():  # a failed or driver-recorded earlier attempt: replace it
            shutil.rmtree(final, ignore_errors=True)
        try:
            os.rename(tmp, final)
            return record
        except OSError:  # another attempt renamed its folder in between: look again
            continue
    raise RunError(f"cannot move the cell folder {tmp} to {final}")


def lost_cell_record(spec: CellSpec, exc: BaseException) -> dict[str, Any]:
    """The driver's record of a cell whose worker raised or was lost (no cell.json).

    Parameters
    ----------
    spec : CellSpec
        The cell.
    exc : BaseException
        What its future raised (e.g. ``KilledWorker`` after repeated losses).

    Returns
    -------
    dict
        A failed cell record.
    """
    return {"cell": spec.name, "hash": spec.hash, "status": "failed",
            "error": f"{type(exc).__name__}: {exc}", "wall_s": None,
            "settings": spec.settings()}
