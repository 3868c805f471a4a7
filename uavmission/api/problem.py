"""Build the planners' :class:`CoverageProblem` from a validated mission.

The problem is plain numbers in SI units and local ENU metres: the normalised map (2.1),
the footprint (2.3), the limits, the timing, the start, the metric grid of H_k (2.20), and
the area and no-fly zones the UAV must respect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavmission.config.model import Mission
from uavmission.core.coverage import default_bounds
from uavmission.errors import InputError, Problem
from uavmission.planners.base import CoverageProblem

# Cells of the metric grid per footprint radius when the map does not set ``cell_size``.
CELLS_PER_RADIUS = 10


def _start_state(mission: Mission, start: Sequence[float] | np.ndarray | None) -> np.ndarray:
    """The mission's start, or ``start`` ([x, y] at rest, or [x, y, vx, vy])."""
    if start is None:
        return mission.start_state()
    s = np.asarray(start, dtype=float).reshape(-1)
    if s.shape == (2,):
        s = np.array([s[0], s[1], 0.0, 0.0])
    if s.shape != (4,) or not np.all(np.isfinite(s)):
        raise InputError(Problem("<options>", "must be X,Y (two finite numbers, m)", "start"))
    return s


def _check_start(mission: Mission, state: np.ndarray, file: str) -> None:
    """An overridden start must satisfy what the loader checks for the file's start."""
    pos = state[None, :2]
    problems = []
    where = f"[{state[0]:g}, {state[1]:g}]"
    if mission.area is not None and not bool(mission.area.contains(pos)[0]):
        problems.append(Problem(file, f"start {where} is outside the area", "start"))
    for i, zone in enumerate(mission.no_fly):
        if bool(zone.contains(pos)[0]):
            problems.append(
                Problem(file, f"start {where} is inside no-fly zone {zone.label(i)!r}", "start")
            )
    speed = math.hypot(state[2], state[3])
    if speed > mission.vehicle.max_speed:
        problems.append(Problem(file, f"initial speed {speed:g} m/s exceeds max_speed", "start"))
    if problems:
        raise InputError(problems)


def check_overrides(
    mission: Mission, *, duration: float | None, horizon: int | None, file: str = "<options>"
) -> tuple[float, int]:
    """Duration T and horizon N after the overrides, checked like the mission file's."""
    T = float(mission.planner.duration if duration is None else duration)
    N = int(mission.planner.horizon if horizon is None else horizon)
    Ts = float(mission.planner.sample_time)
    problems = []
    if not (math.isfinite(T) and T > 0):
        problems.append(Problem(file, f"must be a positive number of seconds, got {T:g}",
                                "duration"))
    if N < 1:
        problems.append(Problem(file, f"must be a positive number of steps, got {N}", "horizon"))
    if not problems and N * Ts > T * (1 + 1e-12):
        problems.append(Problem(
            file,
            f"the horizon spans {N * Ts:g} s (horizon {N} × sample_time {Ts:g} s), longer "
            f"than the mission duration {T:g} s",
            "horizon",
        ))
    if not problems and round(T / Ts) < 1:
        problems.append(Problem(file, f"shorter than one sample ({Ts:g} s)", "duration"))
    if problems:
        raise InputError(problems)
    return T, N


def coverage_problem(
    mission: Mission,
    *,
    duration: float | None = None,
    horizon: int | None = None,
    start: Sequence[float] | np.ndarray | None = None,
) -> CoverageProblem:
    """The coverage problem of ``mission``, with optional overrides.

    - the map is normalised (weights sum to 1), so H_k ∈ [0, 1];
    - the metric grid spans the area's bounding box padded by r (a footprint at the edge
      still covers mass up to r outside it), or, without an area, the box of every
      component's 3σ ellipse and the start padded by r (``default_bounds``);
    - cell size: ``map.cell_size`` or r / 10;
    - ``horizon`` is only checked here (N·Ts ≤ T); planners take it from their settings.

    Raises ``InputError`` for a bad override (non-positive duration or horizon, a horizon
    longer than the mission, a start outside the area or inside a no-fly zone).
    """
    T, _ = check_overrides(mission, duration=duration, horizon=horizon)
    state = _start_state(mission, start)
    if start is not None:
        _check_start(mission, state, "<options>")
    mixture = mission.map.to_mixture()
    r = float(mission.sensor.footprint_radius)
    area = None
    if mission.area is not None:
        area = mission.area.vertices()
        xmin, ymin, xmax, ymax = mission.area.bounds()
        bounds = (xmin - r, ymin - r, xmax + r, ymax + r)
    else:
        bounds = default_bounds(mixture, r, state[None, :2])
    cell = float(mission.map.cell_size) if mission.map.cell_size else r / CELLS_PER_RADIUS
    circles = tuple(
        (float(z.center[0]), float(z.center[1]), float(z.radius))
        for z in mission.no_fly
        if z.is_circle
    )
    polygons = tuple(z.vertices() for z in mission.no_fly if not z.is_circle)
    return CoverageProblem(
        mixture=mixture,
        radius=r,
        max_speed=float(mission.vehicle.max_speed),
        max_accel=float(mission.vehicle.max_accel),
        sample_time=float(mission.planner.sample_time),
        duration=T,
        start=state,
        bounds=tuple(float(b) for b in bounds),  # type: ignore[arg-type]
        cell_size=cell,
        area=area,
        no_fly_circles=circles,
        no_fly_polygons=polygons,
    )
