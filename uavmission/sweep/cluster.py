"""The Dask cluster a sweep runs on: a new LocalCluster, or a running one by address.

By default the cells run on a ``LocalCluster`` on 127.0.0.1 with one single-threaded
worker process per core (BLAS/OpenMP threads pinned to 1 in each, as the CLI does); a
scheduler address (``tcp://host:8786``) connects to any running cluster instead, whose
workers can import uavmission and see OUTDIR.  Dask is imported only here, and only when
a sweep runs (it is the optional ``sweep`` extra).
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from uavmission.errors import RunError
from uavmission.sweep.cells import THREAD_VARS, pin_threads

DASK_MISSING = ("uavmission sweep needs Dask distributed, which is not installed: "
                "pip install 'uavmission[sweep]' (or pip install 'dask[distributed]')")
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


def require_distributed() -> Any:
    """The ``distributed`` module, or RunError with :data:`DASK_MISSING`.

    Returns
    -------
    module
        ``distributed``.
    """
    try:
        import distributed
    except ImportError:
        raise RunError(DASK_MISSING) from None
    return distributed


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None, preload: Sequence[str] = (),
            dashboard: bool = True) -> Iterator[Any]:
    """A Dask client: of the cluster at ``scheduler``, or of a new LocalCluster.

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler; None starts a LocalCluster (closed at the end).
    workers : int or None
        Worker processes of the LocalCluster (default: one per core).
    preload : sequence of str
        Modules every worker imports at start-up (see :func:`worker_setup_plugin`).
    dashboard : bool
        Serve the LocalCluster's dashboard on 127.0.0.1:8787 (else on a free port).

    Yields
    ------
    distributed.Client
        The client, closed when the block ends.
    """
    if scheduler is not None:
        with _remote_client(scheduler, preload) as client:
            yield client
        return
    distributed = require_distributed()
    with _local_cluster(workers, dashboard) as cluster:
        client = distributed.Client(cluster)
        try:
            client.register_plugin(worker_setup_plugin(preload, ignore_interrupt=True))
            yield client
        finally:
            with contextlib.suppress(Exception):
                client.close()


@contextlib.contextmanager
def _remote_client(scheduler: str, preload: Sequence[str]) -> Iterator[Any]:
    distributed = require_distributed()
    try:
        client = distributed.Client(scheduler, timeout="15s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise RunError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        try:
            client.register_plugin(worker_setup_plugin(preload, ignore_interrupt=False))
        except Exception as exc:  # noqa: BLE001 — whatever the workers raised
            raise RunError(f"the workers of {scheduler} cannot run uavmission: "
                           f"{type(exc).__name__}: {exc}") from None
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close()


@contextlib.contextmanager
def _local_cluster(workers: int | None, dashboard: bool) -> Iterator[Any]:
    distributed = require_distributed()
    import dask

    n = workers or os.cpu_count() or 1
    env = {var: "1" for var in THREAD_VARS}
    cfg = {"distributed.nanny.pre-spawn-environ": env, **QUIET_WORKERS}
    pin_threads()  # the worker processes inherit the environment too
    with dask.config.set(cfg), warnings.catch_warnings():
        # Port 8787 as Dask's default; Dask takes a free one when it is in use (and warns).
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:8787" if dashboard else ":0",
            silence_logs=logging.ERROR,
        )
    try:
        yield cluster
    finally:
        with contextlib.suppress(Exception):
            cluster.close()


def worker_setup_plugin(preload: Sequence[str], ignore_interrupt: bool) -> Any:
    """A worker plugin run on every worker (also ones that join or restart later).

    It imports ``preload`` (the use cases: seconds for CasADi, SciPy), so that import is
    paid once per worker at start-up rather than inside its first cell, and for the local
    cluster ignores SIGINT.

    Parameters
    ----------
    preload : sequence of str
        Module names to import.
    ignore_interrupt : bool
        Ignore SIGINT in the worker (a Ctrl-C in the terminal reaches local workers too:
        the driver decides whether the running cells finish).

    Returns
    -------
    distributed.WorkerPlugin
        The plugin, for ``Client.register_plugin``.
    """
    from distributed.diagnostics.plugin import WorkerPlugin

    modules = tuple(preload)

    class UavmissionWorker(WorkerPlugin):
        name = "uavmission-worker-setup"

        def setup(self, worker: Any) -> None:
            import importlib
            import signal
            import threading

            pin_threads()
            if ignore_interrupt and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            for module in modules:
                importlib.import_module(module)

    return UavmissionWorker()


def dashboard_link(client: Any, local: bool) -> str | None:
    """The dashboard's address, if there is one.

    Parameters
    ----------
    client : distributed.Client
        The client.
    local : bool
        The cluster is a LocalCluster (its dashboard needs bokeh, which may be missing).

    Returns
    -------
    str or None
        The address; None when the scheduler serves none.
    """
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
