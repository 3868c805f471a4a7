"""Mission loading for the use cases (plan, simulate, ...): one place to read a mission
file and to keep the byte-for-byte copy a run folder holds (``OUTDIR/mission.yaml``)."""

from __future__ import annotations

from pathlib import Path

from uavmission.config.loader import LoadedMission, load_mission
from uavmission.runner.summary import MISSION_COPY_NAME
from uavmission.util.atomic import atomic_write_bytes

__all__ = ["MISSION_COPY_NAME", "LoadedMission", "copy_mission", "open_mission"]


def open_mission(path: str | Path) -> LoadedMission:
    """Read and validate ``path``; raises ``InputError`` listing every problem."""
    return load_mission(path)


def copy_mission(loaded: LoadedMission, outdir: str | Path) -> Path:
    """Write the mission file, byte for byte, to ``outdir/mission.yaml`` (atomically)."""
    target = Path(outdir) / MISSION_COPY_NAME
    # The loader decodes strict UTF-8 without newline translation, so this is the
    # exact original content.
    atomic_write_bytes(target, loaded.text.encode("utf-8"))
    return target
