"""MCAP run logs with Foxglove schemas: :class:`RunRecorder` writes, :func:`read_run` reads."""

from uavmission.recording.reader import RunLog, read_run
from uavmission.recording.recorder import (
    RunRecorder,
    Terminated,
    sigterm_as_exception,
    stop_reason,
)

__all__ = ["RunLog", "RunRecorder", "Terminated", "read_run", "sigterm_as_exception", "stop_reason"]
