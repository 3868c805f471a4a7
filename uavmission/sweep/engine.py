"""The sweep engine: submit the cells to a Dask cluster, follow them, handle interrupts.

At most as many cells are submitted as the cluster has threads, so an interrupt stops
scheduling at once: the first Ctrl-C lets the running cells finish, a second cancels them.
A cell whose future raises (e.g. ``KilledWorker`` after repeated worker losses) is recorded
as failed by the driver.  What a cell runs is the caller's ``cell_fn(spec, cells_dir)``
(a module-level function, so Dask ships it to the workers by reference).
"""

from __future__ import annotations

import contextlib
import signal
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavmission.sweep.cells import lost_cell_record
from uavmission.sweep.cluster import connect, dashboard_link, require_distributed
from uavmission.sweep.config import CellSpec
from uavmission.sweep.outcome import Notify, SweepEvent, SweepProgress

NO_WORKERS_WAIT_S = 10.0  # an interrupted sweep waits this long for a cluster with no workers

CellFn = Callable[[CellSpec, str], dict[str, Any]]
"""Runs one cell in a worker: ``cell_fn(spec, cells_dir) -> cell record``."""


@dataclass(frozen=True)
class EngineRun:
    """What running the cells came to.

    Parameters
    ----------
    interrupted : bool
        An interrupt stopped the scheduling of new cells.
    cancelled : int
        Running cells cancelled (a second interrupt, or no workers left).
    failures : dict
        Cell name → the driver's record of each cell whose future raised.
    startup_s : float
        Seconds to start or reach the cluster.
    run_s : float
        Seconds from the first submission to the last result.
    dashboard : str or None
        The Dask dashboard's address.
    workers : int
        Worker threads of the cluster at the start.
    """

    interrupted: bool = False
    cancelled: int = 0
    failures: dict[str, dict[str, Any]] = field(default_factory=dict)
    startup_s: float = 0.0
    run_s: float = 0.0
    dashboard: str | None = None
    workers: int = 0


def run_cells(todo: Sequence[CellSpec], cells_dir: Path, cell_fn: CellFn, *,
              scheduler: str | None, workers: int | None, preload: Sequence[str],
              notify: Notify, total: int, skipped: int) -> EngineRun:
    """Run the cells ``todo`` on a Dask cluster.

    Parameters
    ----------
    todo : sequence of CellSpec
        The cells to run, in order of submission.
    cells_dir : Path
        ``OUTDIR/cells``.
    cell_fn : callable
        ``cell_fn(spec, cells_dir) -> record``, run in the workers.
    scheduler : str or None
        Address of a running scheduler; None starts a LocalCluster.
    workers : int or None
        Worker processes of the LocalCluster (default: one per core).
    preload : sequence of str
        Modules each worker imports at start-up.
    notify : callable
        Called with each :class:`SweepEvent`.
    total, skipped : int
        Cells of the sweep, and of those complete before (for the progress counts).

    Returns
    -------
    EngineRun
        Whether it was interrupted, the cells lost, the timings.
    """
    if not todo:
        return EngineRun()
    t0 = time.perf_counter()
    with connect(scheduler, workers, preload) as client:
        startup_s = time.perf_counter() - t0
        dashboard = dashboard_link(client, scheduler is None)
        n_threads = sum(client.nthreads().values())
        where = scheduler or f"a local cluster of {n_threads} worker process(es)"
        notify(SweepEvent("started", f"{len(todo)} cell(s) to run on {where}"
                          + (f", {skipped} already complete" if skipped else ""),
                          dashboard=dashboard))
        t_run = time.perf_counter()
        driver = _Driver(client, todo, cells_dir, cell_fn, notify, total, skipped)
        interrupted, cancelled = driver.drive()
        run_s = time.perf_counter() - t_run
    return EngineRun(interrupted, cancelled, driver.failures, startup_s, run_s, dashboard,
                     n_threads)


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


class _Driver:
    """Submits the cells, at most one per worker thread at a time, and collects them."""

    def __init__(self, client: Any, todo: Sequence[CellSpec], cells_dir: Path,
                 cell_fn: CellFn, notify: Notify, total: int, skipped: int) -> None:
        self.client, self.todo, self.cells_dir = client, todo, cells_dir
        self.cell_fn, self.notify = cell_fn, notify
        self.total, self.skipped = total, skipped
        self.pending = iter(todo)
        self.inflight: dict[str, tuple[Any, CellSpec]] = {}
        self.failures: dict[str, dict[str, Any]] = {}
        self.counts = {"done": 0, "failed": 0}
        self.stopping = False
        self.no_workers_since: float | None = None
        self.t0 = time.perf_counter()

    def top_up(self) -> None:
        capacity = max(1, sum(self.client.nthreads().values()))
        while not self.stopping and len(self.inflight) < capacity:
            spec = next(self.pending, None)
            if spec is None:
                return
            fut = self.client.submit(self.cell_fn, spec, str(self.cells_dir), pure=False,
                                     key=f"cell-{spec.name}-{uuid.uuid4().hex[:6]}")
            self.inflight[fut.key] = (fut, spec)

    def state(self) -> SweepProgress:
        elapsed = time.perf_counter() - self.t0
        finished = self.counts["done"] + self.counts["failed"]
        left = len(self.todo) - finished
        eta = elapsed / finished * left if finished and not self.stopping else None
        return SweepProgress(self.total, self.skipped, self.counts["done"],
                             self.counts["failed"], len(self.inflight), elapsed, eta)

    def cancel(self, reason: str) -> tuple[bool, int]:
        futures = [f for f, _ in self.inflight.values()]
        self.client.cancel(futures)
        self.notify(SweepEvent("cancelled", f"{reason}: cancelled the {len(futures)} running "
                               "cell(s); their unfinished folders are discarded", self.state()))
        return True, len(futures)

    def collect(self, fut: Any) -> None:
        _, spec = self.inflight.pop(fut.key)
        try:
            record = fut.result()
        except Exception as exc:  # noqa: BLE001 — e.g. KilledWorker after repeated losses
            record = lost_cell_record(spec, exc)
            self.failures[spec.name] = record
        self.counts["done" if record.get("status") == "completed" else "failed"] += 1
        self.notify(SweepEvent("progress", f"{spec.name}: {record.get('status')}",
                               self.state()))

    def wait(self, interrupts: list[int]) -> set[Any]:
        """The futures finished within half a second (an interrupt is counted)."""
        distributed = require_distributed()
        try:
            return distributed.wait([f for f, _ in self.inflight.values()], timeout=0.5,
                                    return_when="FIRST_COMPLETED").done
        except TimeoutError:
            return set()
        except KeyboardInterrupt:  # (not the main thread: no handler of ours)
            interrupts.append(signal.SIGINT)
            return set()

    def workers_gone(self) -> bool:
        """Waiting for cells on a cluster with no workers left (all lost, or stopped by the
        interrupt): True once that has lasted :data:`NO_WORKERS_WAIT_S`."""
        if self.client.nthreads():
            self.no_workers_since = None
            return False
        self.no_workers_since = self.no_workers_since or time.perf_counter()
        return time.perf_counter() - self.no_workers_since > NO_WORKERS_WAIT_S

    def drive(self) -> tuple[bool, int]:
        """Run until every cell finished, or an interrupt; (interrupted, cancelled)."""
        with _interrupts() as interrupts:
            self.top_up()
            while self.inflight:
                finished = self.wait(interrupts)
                if len(interrupts) >= 2:
                    return self.cancel("interrupted again")
                if interrupts and not self.stopping:
                    self.stopping = True
                    self.notify(SweepEvent(
                        "stopping", f"interrupted: no new cells; waiting for the "
                        f"{len(self.inflight)} running cell(s) to finish (Ctrl-C again "
                        "cancels them)", self.state()))
                for fut in finished:
                    self.collect(fut)
                if finished:
                    self.top_up()
                elif self.stopping and self.workers_gone():
                    return self.cancel("no workers left")
                elif not self.stopping:
                    self.no_workers_since = None
        return self.stopping, 0
