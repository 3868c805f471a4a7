"""Mission loading for the use cases (plan, simulate, ...): one place to read a mission
file and to keep the byte-for-byte copy a run folder holds (``OUTDIR/mission.yaml``)."""

from __future__ import annotations

from pathlib import Path

from uavmission.config.loader import LoadedMission, load_mission
from uavmission.runner.summary import MISSION_COPY_NAME
from uavmission.util.atomic import atomic_write_bytes

__all__ = ["MISSION_COPY_NAME", "LoadedMission", "copy_mission", "open_mission"]


def open_mission(path: str | Path) -> LoadedMission:
    """Read and validate a mission file.

    Parameters
    ----------
    path : str or pathlib.Path
        The mission file (YAML).

    Returns
    -------
    LoadedMission
        The validated mission with its text, path and the loader's notes.

    Raises
    ------
    InputError
        Listing every problem found, each naming the file, line and field.
    """
    return load_mission(path)


def copy_mission(loaded: LoadedMission, outdir: str | Path) -> Path:
    """Write the mission file, byte for byte, to ``outdir/mission.yaml`` (atomically).

    Parameters
    ----------
    loaded : LoadedMission
        The mission as read by :func:`open_mission`.
    outdir : str or pathlib.Path
        The run folder (it must exist).

    Returns
    -------
    pathlib.Path
        The copy written.

    Raises
    ------
    OSError
        When the copy cannot be written.
    """
    target = Path(outdir) / MISSION_COPY_NAME
    # The loader decodes strict UTF-8 without newline translation, so this is the
    # exact original content.
    atomic_write_bytes(target, loaded.text.encode("utf-8"))
    return target
