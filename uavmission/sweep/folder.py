"""The sweep folder: its file names, the records in it, and reading it back.

``OUTDIR/sweep.yaml`` is a copy of the sweep file, ``sweep.json`` the sweep's record (its
digest, cells and levels), ``cells/<name>-<hash>/`` one run folder per cell with its
``cell.json``, and at the end ``results.csv`` (``results.parquet`` with pyarrow) and
``summary.md`` (:mod:`uavmission.sweep.results`).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavmission import __version__
from uavmission.errors import InputError, Problem
from uavmission.sweep.config import SweepPlan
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


def read_json(path: Path) -> dict[str, Any] | None:
    """A JSON object read from ``path``; None when it is missing, unreadable or no object.

    Parameters
    ----------
    path : Path
        The JSON file.

    Returns
    -------
    dict or None
        The object.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` to ``path`` as indented JSON, atomically.

    Parameters
    ----------
    path : Path
        The file.
    data : dict
        The object.
    """
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def cell_complete(folder: Path) -> bool:
    """Whether a cell folder is complete: its cell.json says completed, summary.json exists.

    Parameters
    ----------
    folder : Path
        ``OUTDIR/cells/<cell>``.

    Returns
    -------
    bool
        True for a complete cell (not run again).
    """
    record = read_json(folder / CELL_RECORD)
    return bool(record and record.get("status") == "completed"
                and (folder / SUMMARY).is_file())


def check_outdir(outdir: Path, plan: SweepPlan, resume: bool) -> bool:
    """Whether ``outdir`` can hold the sweep ``plan``; InputError when it cannot.

    Parameters
    ----------
    outdir : Path
        The sweep folder (``--output``).
    plan : SweepPlan
        The sweep.
    resume : bool
        Allow a folder that holds another sweep (``--resume``).

    Returns
    -------
    bool
        True when the folder holds a sweep the run continues (the same one, or another
        with ``resume``); False for a new or empty folder.
    """
    if outdir.exists() and not outdir.is_dir():
        raise InputError(Problem(str(outdir), "exists and is not a folder", "--output"))
    if not outdir.exists() or not any(outdir.iterdir()):
        return False
    record = read_json(outdir / SWEEP_RECORD)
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


def complete_cells(plan: SweepPlan, outdir: Path) -> set[str]:
    """Names of ``plan``'s cells already complete in ``outdir``.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    outdir : Path
        The sweep folder.

    Returns
    -------
    set of str
        Cell names.
    """
    cells_dir = outdir / CELLS_DIR
    return {c.name for c in plan.cells if cell_complete(cells_dir / c.name)}


def sweep_study(plan: SweepPlan) -> Study:
    """The settings of ``plan``'s cells and their levels, for summary.md and the report.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.

    Returns
    -------
    Study
        Its name, command, setting keys and each setting's levels in order of appearance.
    """
    keys = ["mission", "planner" if plan.command == "plan" else "seed", *plan.grid_keys]
    levels: dict[str, list[Any]] = {}
    for spec in plan.cells:
        for k, v in spec.settings().items():
            shown = json.dumps(v) if isinstance(v, list) else v
            if shown not in levels.setdefault(k, []):
                levels[k].append(shown)
    return Study(plan.name, plan.command, keys, levels)


def sweep_record(plan: SweepPlan) -> dict[str, Any]:
    """The content of ``sweep.json``: the sweep's identity, settings and cells.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.

    Returns
    -------
    dict
        The record.
    """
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


def start_folder(outdir: Path, plan: SweepPlan) -> Path:
    """Create the sweep folder and write its copy of the sweep file and sweep.json.

    Parameters
    ----------
    outdir : Path
        The sweep folder.
    plan : SweepPlan
        The sweep.

    Returns
    -------
    Path
        ``OUTDIR/cells`` (created, emptied of unfinished attempts).
    """
    cells_dir = outdir / CELLS_DIR
    cells_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(outdir / SWEEP_COPY, plan.text)
    write_json(outdir / SWEEP_RECORD, sweep_record(plan))
    clean_tmp(cells_dir)
    return cells_dir


def clean_tmp(cells_dir: Path) -> None:
    """Remove the temporary folders of attempts that did not finish (a lost worker, an
    interrupt).

    Parameters
    ----------
    cells_dir : Path
        ``OUTDIR/cells``.
    """
    if not cells_dir.is_dir():
        return
    for p in cells_dir.iterdir():
        if p.name.startswith(TMP_PREFIX) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        elif p.name.startswith("." + TMP_PREFIX):  # the run folder's own temporary and lock
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)


def record_lost_cells(cells_dir: Path, failures: dict[str, dict[str, Any]]) -> None:
    """Write the driver's record of each failed cell whose worker never wrote one.

    Parameters
    ----------
    cells_dir : Path
        ``OUTDIR/cells``.
    failures : dict
        Cell name → the record the driver made (e.g. after ``KilledWorker``).
    """
    for name, record in failures.items():
        folder = cells_dir / name
        if not (folder / CELL_RECORD).exists():
            folder.mkdir(parents=True, exist_ok=True)
            write_json(folder / CELL_RECORD, record)


def collect_rows(plan: SweepPlan, outdir: Path) -> list[dict[str, Any]]:
    """One results row per cell of ``plan`` in order, read from the cell folders.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    outdir : Path
        The sweep folder.

    Returns
    -------
    list of dict
        The rows of results.csv (a cell with no record is ``pending``).
    """
    rows = []
    for spec in plan.cells:
        folder = outdir / CELLS_DIR / spec.name
        record = read_json(folder / CELL_RECORD)
        summary = read_json(folder / SUMMARY)
        if record is None:
            record = {"cell": spec.name, "status": "pending"}
        rows.append(cell_row(spec.settings(), record, summary))
    return rows


def write_results(outdir: Path, rows: list[dict[str, Any]], study: Study
                  ) -> tuple[Path, Path | None, Path]:
    """Write results.csv, results.parquet (with pyarrow) and summary.md, atomically.

    Parameters
    ----------
    outdir : Path
        The sweep folder.
    rows : list of dict
        The results rows (:func:`collect_rows`).
    study : Study
        The sweep's settings (:func:`sweep_study`).

    Returns
    -------
    tuple
        The paths of results.csv, results.parquet (None without pyarrow) and summary.md.
    """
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


def finish_results(plan: SweepPlan, outdir: Path, failures: dict[str, dict[str, Any]]
                   ) -> tuple[dict[str, int], tuple[Path, Path | None, Path]]:
    """After the cells ran: clean up, record the lost cells, write the results files.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    outdir : Path
        The sweep folder.
    failures : dict
        Cell name → the driver's record of each cell whose worker never wrote one.

    Returns
    -------
    tuple
        The counts of ``completed``, ``failed`` and ``pending`` cells, and the paths of
        :func:`write_results`.
    """
    cells_dir = outdir / CELLS_DIR
    clean_tmp(cells_dir)
    record_lost_cells(cells_dir, failures)
    rows = collect_rows(plan, outdir)
    paths = write_results(outdir, rows, sweep_study(plan))
    counts = {s: sum(1 for r in rows if r["status"] == s)
              for s in ("completed", "failed", "pending")}
    return counts, paths


def is_sweep_folder(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a folder written by ``uavmission sweep``.

    Parameters
    ----------
    path : str or PathLike
        A folder.

    Returns
    -------
    bool
        True when it holds sweep.json and results.csv.
    """
    p = Path(path)
    return p.is_dir() and (p / SWEEP_RECORD).is_file() and (p / RESULTS_CSV).is_file()


@dataclass(frozen=True)
class SweepResults:
    """A sweep folder read back: its record, rows and study description.

    Parameters
    ----------
    outdir : Path
        The sweep folder.
    record : dict
        Its sweep.json.
    rows : list of dict
        Its results.csv.
    study : Study
        The settings and their levels.
    """

    outdir: Path
    record: dict[str, Any]
    rows: list[dict[str, Any]]
    study: Study

    def curve(self, cell: str) -> tuple[list[float], list[float]] | None:
        """The coverage curve of a cell from its trajectory.csv.

        Parameters
        ----------
        cell : str
            The cell's name.

        Returns
        -------
        tuple of list or None
            (t, H(t)); None if the cell has no such file or columns.
        """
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
    """Read a sweep folder's sweep.json and results.csv (InputError if it is none).

    Parameters
    ----------
    outdir : str or Path
        The sweep folder.

    Returns
    -------
    SweepResults
        Its record, rows and study.
    """
    out = Path(outdir)
    record = read_json(out / SWEEP_RECORD)
    if record is None or not (out / RESULTS_CSV).is_file():
        raise InputError(Problem(str(out), f"not a sweep folder (needs {SWEEP_RECORD} and "
                                 f"{RESULTS_CSV})"))
    rows = read_csv((out / RESULTS_CSV).read_text(encoding="utf-8"))
    levels = {k: list(v) for k, v in (record.get("levels") or {}).items()}
    study = Study(str(record.get("name", out.name)), str(record.get("command", "")),
                  list(record.get("setting_keys") or ["mission"]), levels)
    return SweepResults(out, record, rows, study)
