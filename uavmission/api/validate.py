"""Use case: validate mission files and summarise the valid ones (no printing)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from uavmission.config.limits import Limits
from uavmission.config.loader import load_mission
from uavmission.config.summary import MissionSummary, summarise
from uavmission.errors import InputError, Problem
from uavmission.geo.resolve import GeoResolution
from uavmission.plants.airframe import load_mission_airframe, max_horizontal_accel


@dataclass(frozen=True)
class ValidationResult:
    """The outcome for one file: ``ok`` with a ``summary``, or the ``problems`` found.

    Parameters
    ----------
    path : pathlib.Path
        The mission file, as given.
    ok : bool
        The mission and its airframe file are valid.
    problems : list of Problem
        Every problem found (empty when ``ok``), each naming file, line and field.
    summary : MissionSummary or None
        What the valid mission describes (None when not ``ok``).
    notes : list of str
        Remarks that do not make the file invalid (the loader's, and an acceleration
        the quadrotor's airframe cannot give).
    geo : GeoResolution or None
        Where the geographic sections came from (the area's file and size, the map's
        fit and its quality); None when the mission has none.
    """

    path: Path
    ok: bool
    problems: list[Problem] = field(default_factory=list)
    summary: MissionSummary | None = None
    notes: list[str] = field(default_factory=list)
    geo: GeoResolution | None = None


def validate_mission(
    path: str | Path, *, allow_any_airframe: bool = False, limits: Limits | None = None
) -> ValidationResult:
    r"""Validate one mission file and the airframe file it names; never raises for bad input.

    With the quadrotor plant, a ``vehicle.max_accel`` above what the airframe's thrust
    leaves horizontally once its weight and the vertical reserve
    :math:`a_z^{\max}` (``simulation.max_vertical_accel``) are held (2.27) is noted
    (``simulate`` refuses it; planning is fine):

    .. math::

        a_{xy}^{\max} = \sqrt{(F_T^{\max}/m)^2 - (g + a_z^{\max})^2}

    Parameters
    ----------
    path : str or pathlib.Path
        The mission file.
    allow_any_airframe : bool
        Accept an airframe file outside the mission's folder and the bundled airframes
        (the command line's ``--allow-any-airframe``; ``simulation.allow_any_airframe:
        true`` in the mission does the same).
    limits : Limits or None
        The size limits (default: the defaults with ``UAVMISSION_LIMIT_*`` overrides).

    Returns
    -------
    ValidationResult
    """
    try:
        loaded = load_mission(path, limits=limits)
        # The airframe is part of the mission: a missing or foreign file fails here, not
        # when ``simulate`` reaches it.
        airframe = load_mission_airframe(loaded.mission.simulation, loaded.path,
                                         allow_any=allow_any_airframe)
    except InputError as exc:
        return ValidationResult(path=Path(path), ok=False, problems=list(exc.problems))
    notes = list(loaded.notes)
    sim = loaded.mission.simulation
    a_max = float(loaded.mission.vehicle.max_accel)
    available = max_horizontal_accel(airframe, sim.max_vertical_accel)
    if sim.plant == "quadrotor" and a_max > available:
        # Planning is fine; flying it on this airframe is not (2.27): `simulate` refuses.
        notes.append(f"vehicle.max_accel {a_max:g} m/s² exceeds the {available:.3g} m/s² "
                     f"the airframe {airframe.name!r} gives horizontally (2.27); simulate "
                     "with the quadrotor plant will refuse it")
    return ValidationResult(
        path=Path(path), ok=True, summary=summarise(loaded.mission), notes=notes,
        geo=loaded.geo,
    )


def validate_missions(
    paths: Iterable[str | Path], *, allow_any_airframe: bool = False,
    limits: Limits | None = None,
) -> list[ValidationResult]:
    """Validate each file independently, in order; one result per path.

    Parameters
    ----------
    paths : iterable of str or pathlib.Path
        The mission files.
    allow_any_airframe : bool
        As in :func:`validate_mission`, for every file.
    limits : Limits or None
        As in :func:`validate_mission`, for every file.

    Returns
    -------
    list of ValidationResult
        One per path, in order.
    """
    return [validate_mission(p, allow_any_airframe=allow_any_airframe, limits=limits)
            for p in paths]
