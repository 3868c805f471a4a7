"""What a sweep tells its caller: events while it runs, :class:`SweepRun` at the end."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from uavmission.sweep.config import CellSpec


@dataclass(frozen=True)
class SweepProgress:
    """Counts of a running sweep (cells of this run; ``skipped`` were complete before).

    Parameters
    ----------
    total : int
        Cells of the sweep.
    skipped : int
        Cells complete before this run.
    done, failed, running : int
        Cells of this run completed, failed, and running now.
    elapsed_s : float
        Seconds since the first cell was submitted.
    eta_s : float or None
        Estimated seconds left (None before any cell finished, or once stopping).
    """

    total: int
    skipped: int
    done: int
    failed: int
    running: int
    elapsed_s: float
    eta_s: float | None

    @property
    def remaining(self) -> int:
        """Cells not finished yet (running or waiting)."""
        return self.total - self.skipped - self.done - self.failed


@dataclass(frozen=True)
class SweepEvent:
    """What the engine tells its caller, with a human message.

    Parameters
    ----------
    kind : str
        ``started`` (cluster up), ``progress`` (a cell finished), ``stopping`` /
        ``cancelled`` (an interrupt).
    message : str
        One line for the user.
    progress : SweepProgress or None
        The counts at that moment.
    dashboard : str or None
        The Dask dashboard's address (``started``).
    """

    kind: str
    message: str
    progress: SweepProgress | None = None
    dashboard: str | None = None


Notify = Callable[[SweepEvent], None]


@dataclass(frozen=True)
class PlannedCell:
    """A cell as ``--dry-run`` lists it.

    Parameters
    ----------
    spec : CellSpec
        The cell.
    complete : bool
        Already complete in the sweep folder (not run again).
    estimate_s : float
        Seconds it should take (0 when complete).
    """

    spec: CellSpec
    complete: bool
    estimate_s: float


@dataclass(frozen=True)
class SweepRun:
    """The result of a sweep run (``dry_run``: nothing run, ``cells`` listed).

    Parameters
    ----------
    outdir : Path
        The sweep folder.
    name : str
        The sweep's name.
    total, completed, failed, pending : int
        Cells of the sweep, and how many are completed, failed and not run.
    skipped : int
        Cells complete before this run.
    interrupted : bool
        The run was interrupted (the folder resumes with the same command).
    cancelled : int
        Running cells cancelled by a second interrupt.
    dry_run : bool
        Nothing was run.
    cells : list of PlannedCell
        The cells (``dry_run`` only).
    estimate_s : float
        Estimated seconds for the cells to run.
    workers : int
        Worker threads of the cluster.
    results_csv, results_parquet, summary_md : Path or None
        The files written (None for a dry run; parquet None without pyarrow).
    startup_s, run_s : float
        Seconds to start the cluster and to run the cells.
    dashboard : str or None
        The Dask dashboard's address.
    resumed : bool
        The folder held this (or, with ``--resume``, another) sweep.
    """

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


def fmt_seconds(s: float | None) -> str:
    """A duration as the progress line shows it.

    Parameters
    ----------
    s : float or None
        Seconds.

    Returns
    -------
    str
        ``1 h 02 min``, ``3 min 20 s``, ``12 s`` (— for None or not finite).
    """
    if s is None or not math.isfinite(s):
        return "—"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"
