"""Build the planners' :class:`CoverageProblem` from a validated mission (the one
conversion from the mission model to this component).

The problem is plain numbers in SI units and local ENU metres: the normalised map (2.1),
the footprint (2.3), the limits, the timing, the start, the metric grid of H_k (2.20), and
the area and no-fly zones the UAV must respect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from uavmission.config.model import Mission
from uavmission.core.coverage import default_bounds
from uavmission.core.envelope import FlightEnvelope
from uavmission.core.geometry import inset_convex_polygon, is_convex
from uavmission.core.mixture import GaussianMixture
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
    r"""Duration T and horizon N after the overrides, checked like the mission file's.

    With the sample time :math:`T_s`, the horizon must fit in the mission and the mission
    must last at least one step:

    .. math::

        N \ge 1, \qquad N T_s \le T, \qquad \operatorname{round}(T / T_s) \ge 1

    Parameters
    ----------
    mission : Mission
        The validated mission (its ``planner`` section gives the defaults and Ts).
    duration : float or None
        The duration override (s); None keeps ``planner.duration``.
    horizon : int or None
        The horizon override (steps); None keeps ``planner.horizon``.
    file : str
        The name in messages (the overrides' source).

    Returns
    -------
    tuple of (float, int)
        T (s) and N (steps).

    Raises
    ------
    InputError
        For a duration that is not a positive finite number or is shorter than one
        sample, a horizon below 1, or a horizon longer than the mission.
    """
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


def _grid_bounds(mission: Mission, mixture: GaussianMixture, r: float,
                 state: np.ndarray) -> tuple[float, float, float, float]:
    """The metric grid's box: the area's bounding box padded by r, or without an area the
    box of every component's 3σ ellipse and the start padded by r."""
    if mission.area is not None:
        xmin, ymin, xmax, ymax = mission.area.bounds()
        return (xmin - r, ymin - r, xmax + r, ymax + r)
    return default_bounds(mixture, r, state[None, :2])


def _no_fly(mission: Mission) -> tuple[tuple[tuple[float, float, float], ...],
                                       tuple[np.ndarray, ...]]:
    """The no-fly zones: circles as (x, y, radius), polygons as their vertices."""
    circles = tuple(
        (float(z.center[0]), float(z.center[1]), float(z.radius))
        for z in mission.no_fly
        if z.is_circle
    )
    polygons = tuple(z.vertices() for z in mission.no_fly if not z.is_circle)
    return circles, polygons


def coverage_problem(
    mission: Mission,
    *,
    duration: float | None = None,
    horizon: int | None = None,
    start: Sequence[float] | np.ndarray | None = None,
) -> CoverageProblem:
    r"""The coverage problem of ``mission``, with optional overrides.

    - the map is normalised (2.1) (weights sum to 1), so the metric H_k (2.20) of the
      footprints :math:`\mathcal{B}_r(\varphi_i)` (2.3) is in [0, 1]:

      .. math::

          h(\mathbf{p}) = \sum_{i=1}^{M} w_i \,
          \mathcal{N}(\mathbf{p}; \boldsymbol{\mu}_i, \boldsymbol{\Sigma}_i),
          \quad \sum_{i=1}^{M} w_i = 1, \qquad
          H_k = \int_{\bigcup_{i=0}^{k} \mathcal{B}_r(\varphi_i)} h(\mathbf{p}) \,
          d\mathbf{p}

    - the metric grid spans the area's bounding box padded by r (a footprint at the edge
      still covers mass up to r outside it), or, without an area, the box of every
      component's 3σ ellipse and the start padded by r (``default_bounds``);
    - cell size: ``map.cell_size`` or r / 10;
    - ``horizon`` is only checked here (N·Ts ≤ T); planners take it from their settings.

    Parameters
    ----------
    mission : Mission
        The validated mission.
    duration : float or None
        Mission duration T override (s); None keeps ``planner.duration``.
    horizon : int or None
        Horizon N override (steps), only checked against T; None keeps
        ``planner.horizon``.
    start : sequence of float, numpy.ndarray or None
        Start override: ``[x, y]`` at rest or ``[x, y, vx, vy]`` (m, m/s); None keeps the
        mission's ``start``.

    Returns
    -------
    CoverageProblem
        Plain numbers in SI units and local ENU metres.

    Raises
    ------
    InputError
        For a bad override: a non-positive duration or horizon, a horizon longer than the
        mission, a start that is not two (or four) finite numbers, outside the area,
        inside a no-fly zone or faster than ``max_speed``.
    """
    T, _ = check_overrides(mission, duration=duration, horizon=horizon)
    state = _start_state(mission, start)
    if start is not None:
        _check_start(mission, state, "<options>")
    mixture = mission.map.to_mixture()
    r = float(mission.sensor.footprint_radius)
    area = mission.area.vertices() if mission.area is not None else None
    bounds = _grid_bounds(mission, mixture, r, state)
    cell = float(mission.map.cell_size) if mission.map.cell_size else r / CELLS_PER_RADIUS
    circles, polygons = _no_fly(mission)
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
        holes=tuple(mission.area.hole_vertices()) if mission.area is not None else (),
    )


def keep_in_problem(problem: CoverageProblem, margin: float,
                    field: str = "simulation.gps.margin_sigmas") -> CoverageProblem:
    """``problem`` with its area shrunk and its holes and no-fly zones grown by ``margin``.

    What the planner, the safety guard and the exporters keep the *estimated* position
    inside, so that the true position, within ``margin`` of the estimate, stays inside the
    mission's own shapes.  A convex area without holes moves every edge inward (exact);
    otherwise the area, its holes and every no-fly polygon are offset with Shapely's round
    buffer (:func:`uavmission.planners.shapes.offset_shapes`: the exact Minkowski offset,
    its chords kept outside the margin); a circle grows its radius.

    Parameters
    ----------
    problem : CoverageProblem
        The mission's problem.
    margin : float
        Navigation-error margin (m), ≥ 0; 0 returns ``problem``.
    field : str
        The setting named in the error when nothing is left of the area.

    Returns
    -------
    CoverageProblem

    Raises
    ------
    InputError
        When the margin leaves no area to fly in, or splits it into parts.
    """
    if margin <= 0.0:
        return problem
    area, holes = problem.area, problem.holes
    circles = tuple((cx, cy, rad + margin) for cx, cy, rad in problem.no_fly_circles)
    polygons: tuple[np.ndarray, ...] = ()
    simple_area = area is None or (not holes and is_convex(area))
    if simple_area and not problem.no_fly_polygons:
        if area is not None:
            area = inset_convex_polygon(area, margin)
            if area is None:
                raise InputError(Problem("mission", f"a navigation margin of {margin:.3g} m "
                                         "leaves nothing of the area (lower k, or choose a "
                                         "more accurate navigation profile)", field))
    else:
        from uavmission.planners.shapes import offset_shapes

        area, holes, polygons, why = offset_shapes(area, holes, problem.no_fly_polygons,
                                                   margin)
        if why is not None:
            raise InputError(Problem("mission", f"a navigation margin of {margin:.3g} m "
                                     f"{why} (lower k, or choose a more accurate "
                                     "navigation profile)", field))
    return replace(problem, area=area, no_fly_circles=circles, no_fly_polygons=polygons,
                   holes=holes)


def mission_envelope(problem: CoverageProblem, mission: Mission) -> FlightEnvelope:
    """The mission's own shapes and altitude band: what the true path is judged against.

    Parameters
    ----------
    problem : CoverageProblem
        The mission's problem (no navigation margin).
    mission : Mission
        The mission (altitude and its tolerance).

    Returns
    -------
    FlightEnvelope
    """
    v = mission.vehicle
    alt, tol = float(v.altitude), float(v.altitude_tolerance)
    return replace(problem.envelope, altitude_band=(alt - tol, alt + tol))
