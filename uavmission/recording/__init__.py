"""MCAP run logs with Foxglove schemas: :class:`RunRecorder` writes, :func:`read_run` reads.

``Terminated``, ``stop_reason`` and ``run_status`` live in :mod:`uavmission.util.signals`
and are re-exported here for the callers that import them from this package.
"""

from uavmission.recording.reader import RunLog, read_run
from uavmission.recording.recorder import RunRecorder, sigterm_as_exception
from uavmission.util.signals import Terminated, run_status, stop_reason

__all__ = [
    "RunLog",
    "RunRecorder",
    "Terminated",
    "read_run",
    "run_status",
    "sigterm_as_exception",
    "stop_reason",
]
