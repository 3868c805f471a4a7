"""Parameter studies: the sweep file, its cells, and the statistics over them.

Components only (no Dask, no use cases): :mod:`uavmission.sweep.config` reads and checks
a sweep file and expands it into cells, :mod:`uavmission.sweep.stats` holds the confidence
intervals, :mod:`uavmission.sweep.results` turns the cells' summaries into
``results.csv`` and ``summary.md``.  The engine that runs the cells is
:mod:`uavmission.api.sweep`.
"""
