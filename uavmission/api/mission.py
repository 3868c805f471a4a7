"""Mission loading for the use cases (plan, simulate, ...): one place to read a mission
file and to keep the byte-for-byte copy a run folder holds (``OUTDIR/mission.yaml``)."""

from __future__ import annotations

from pathlib import Path

from uavmission.config.loader import LoadedMission, load_mission
from uavmission.runner.summary import MISSION_COPY_NAME
from uavmission.util.atomic import atomic_write_bytes

__all__ = ["MISSION_COPY_NAME", "LoadedMission", "copy_mission", "copy_sources", "open_mission"]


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
    copy_sources(loaded, outdir)
    return target


def copy_sources(loaded: LoadedMission, outdir: str | Path) -> list[Path]:
    """Copy the geographic files a mission names (an area's GeoJSON, a map's raster ...)
    into ``outdir`` at the same paths relative to it as to the mission, so the folder's
    ``mission.yaml`` (and the log's copy) load there as they did beside the original.

    Parameters
    ----------
    loaded : LoadedMission
        The mission as read by :func:`open_mission`.
    outdir : str or pathlib.Path
        The run folder (it must exist).

    Returns
    -------
    list of pathlib.Path
        The copies written (none for a mission without geographic files).

    Raises
    ------
    OSError
        When a copy cannot be written.
    """
    if loaded.geo is None:
        return []
    folder = loaded.path.parent
    out = []
    for rel in loaded.geo.sources:
        target = Path(outdir) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, (folder / rel).read_bytes())
        out.append(target)
    return out
