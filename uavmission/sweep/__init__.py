"""Parameter studies: the sweep file, its cells, the engine that runs them on Dask, and the
statistics over them.

Components only (no use cases; the use case is :mod:`uavmission.api.sweep`, which hands
the engine the function a cell runs):

- :mod:`~uavmission.sweep.config` reads and checks a sweep file and expands it into cells;
- :mod:`~uavmission.sweep.planning` checks every cell's options before any runs and
  estimates their time (``--dry-run``);
- :mod:`~uavmission.sweep.cluster` starts a LocalCluster or connects to one (Dask);
- :mod:`~uavmission.sweep.engine` submits the cells, follows them, handles interrupts;
- :mod:`~uavmission.sweep.cells` runs one cell in a worker, its folder whole or absent;
- :mod:`~uavmission.sweep.folder` is the sweep folder's layout, records and read-back;
- :mod:`~uavmission.sweep.outcome` holds the progress events and the run's result;
- :mod:`~uavmission.sweep.results` turns the cells' summaries into ``results.csv`` and
  ``summary.md``, with the intervals of :mod:`~uavmission.sweep.stats`.
"""
