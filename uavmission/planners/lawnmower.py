"""Lawnmower (boustrophedon) baseline: the survey a ground station would fly.

The sweep covers the mission area (or, without one, the bounding box of the map's 3σ
ellipses) with parallel lanes along the longer side of its bounding box, joined by
semicircular U-turns.  The reference path is then made dynamically feasible for the ZOH
double integrator (2.29):

1. the path is sampled densely as a polyline; every vertex gets a speed cap from its
   curvature (v² κ ≤ a_ref, so the U-turns are flown at ≤ sqrt(a_ref R)) and from the
   sample time (a sharp corner must be turned within one sample);
2. a forward and a backward pass bound the speed by the tangential acceleration left
   over from the lateral one, sqrt(a_ref² − (v² κ)²) (time-optimal parametrisation);
3. the path, timed by that speed profile, is tracked on the discrete model
   x_{k+1} = A x_k + B u_k with the reference's mean acceleration over each sample as
   feed-forward and a pole-placed state feedback; every control is clipped to a_max and
   every next velocity projected into v_max, so the result is feasible on every row.

a_ref < a_max leaves the feedback some authority; the tracking error stays far below the
margin the path keeps from the area's edges and the no-fly zones.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from uavmission.core.coverage import default_bounds
from uavmission.core.geometry import box_polygon, convex_halfplanes, ensure_ccw, is_convex
from uavmission.errors import RunError
from uavmission.planners._tracking import DiscreteModel, tracking_gains
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.limits import braking_control, feasible_control


@dataclass(frozen=True)
class LawnmowerSettings:
    """Tuning of the sweep (defaults need no change)."""

    lane_spacing: float | None = None  # m; None: the swath of sampled footprints (≤ 2r)
    accel_fraction: float = 0.9  # a_ref / a_max used by the speed profile
    margin_fraction: float = 0.002  # least clearance from the area edge, in units of r
    sample_fraction: float = 0.04  # polyline spacing, in units of r
    region: str = "area"  # "area": the whole area; "map": its part within the map's 3σ box


def default_lane_spacing(radius: float, max_speed: float, sample_time: float) -> float:
    """Widest lane spacing whose sampled footprints leave no gap between lanes.

    Discs of radius r every d = v_max Ts along a lane cover a band of half-width
    sqrt(r² − (d/2)²) without holes, so lanes that far apart (≤ 2r) tile the plane.
    """
    half_step = 0.5 * max_speed * sample_time
    if half_step >= radius * math.sqrt(0.75):
        return float(radius)  # footprints barely overlap along the lane: keep lanes r apart
    return 2.0 * math.sqrt(radius * radius - half_step * half_step)


def clip_convex(polygon: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """The part of a convex polygon with normal · p ≤ offset (Sutherland–Hodgman, one edge)."""
    out: list[np.ndarray] = []
    n = len(polygon)
    for i in range(n):
        p, q = polygon[i], polygon[(i + 1) % n]
        sp, sq = float(normal @ p) - offset, float(normal @ q) - offset
        if sp <= 0:
            out.append(p)
        if (sp < 0 < sq) or (sq < 0 < sp):
            out.append(p + (sp / (sp - sq)) * (q - p))
    return np.asarray(out, dtype=float).reshape(-1, 2)


def sweep_region(problem: CoverageProblem, region: str = "area") -> np.ndarray:
    """The polygon (CCW) the sweep covers.

    ``area``: the mission area, else the box of the map's 3σ ellipses; ``map``: that box
    clipped to the area (only where the map has mass — shorter, when the map is compact).
    """
    box = box_polygon(*default_bounds(problem.mixture, 0.0))
    if problem.area is None:
        return box
    area = ensure_ccw(np.asarray(problem.area, dtype=float))
    if region != "map":
        return area
    clipped = area
    for normal, offset in zip(*convex_halfplanes(box), strict=True):
        clipped = clip_convex(clipped, normal, float(offset))
        if len(clipped) < 3:
            return area  # the map's box misses the area: sweep the whole area
    return ensure_ccw(clipped)


# --------------------------------------------------------------------------- path shape
def _lane_interval(
    normals: np.ndarray, offsets: np.ndarray, y: float
) -> tuple[float, float] | None:
    """x-interval of the line at height y inside {p : normals p ≤ offsets}, or None.

    Lanes are placed exactly on the inset boundary at the region's ends, so a violation
    of a few ulps (relative 1e-9) still counts as inside.
    """
    lo, hi = -math.inf, math.inf
    tol = 1e-9 * (1.0 + float(np.max(np.abs(offsets))) + abs(y))
    for (nx, ny), b in zip(normals, offsets, strict=True):
        rhs = b - ny * y
        if abs(nx) < 1e-12:
            if rhs < -tol:
                return None
            continue
        bound = rhs / nx
        if nx > 0:
            hi = min(hi, bound)
        else:
            lo = max(lo, bound)
    return (lo, hi) if hi >= lo else None


def _densify(points: np.ndarray, step: float) -> np.ndarray:
    """Insert points on every segment so none is longer than ``step``."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
        frac = np.arange(1, n + 1)[:, None] / n
        out.append(a + frac * (b - a))
    return np.vstack(out)


def _arc(center: np.ndarray, radius: float, th0: float, th1: float, step: float) -> np.ndarray:
    n = max(2, math.ceil(abs(th1 - th0) * radius / step) + 1)
    th = np.linspace(th0, th1, n)
    return center + radius * np.stack([np.cos(th), np.sin(th)], axis=1)


def _lanes(region: np.ndarray, spacing_max: float, margin: float) -> tuple[list, float]:
    """Lanes in the work frame (along x): [(y, (x_lo, x_hi))] kept ``margin`` inside."""
    normals, offsets = convex_halfplanes(region)
    ymin, ymax = float(region[:, 1].min()), float(region[:, 1].max())
    height = max(ymax - ymin - 2.0 * margin, 0.0)
    n = max(1, math.ceil(height / spacing_max - 1e-9))
    spacing = height / n if height > 0 else spacing_max
    half = 0.5 * spacing
    lanes = []
    for i in range(n):
        y = ymin + margin + half + i * spacing
        iv = _lane_interval(normals, offsets - margin, y)
        if iv is not None:
            lanes.append((y, iv))
    return lanes, spacing


def _turn_x(lane: tuple, nxt: tuple, d: int, halfplanes: tuple, margin: float) -> float | None:
    """Where a semicircle from ``lane`` to ``nxt`` can turn (heading d = ±1), or None.

    The turn's centre (x, y_mid) must keep r_turn + margin from every edge — then its disc,
    and so the semicircle, stays ``margin`` inside — and both lanes must reach x.
    """
    normals, offsets = halfplanes
    (y, (a, b)), (y2, (a2, b2)) = lane, nxt
    rad = 0.5 * abs(y2 - y)
    iv = _lane_interval(normals, offsets - (rad + margin), 0.5 * (y + y2))
    if iv is None:
        return None
    lo, hi = max(a, a2, iv[0]), min(b, b2, iv[1])
    if hi < lo:
        return None
    return hi if d > 0 else lo


def _sweep_points(lanes: list, first_dir: int, step: float, halfplanes: tuple,
                  margin: float) -> np.ndarray:
    """The boustrophedon through the lanes in order, starting in direction ``first_dir``."""
    pts: list[np.ndarray] = []
    d = first_dir
    x_start = lanes[0][1][0] if d > 0 else lanes[0][1][1]
    for k, (y, (a, b)) in enumerate(lanes):
        last = k == len(lanes) - 1
        x_turn = None if last else _turn_x(lanes[k], lanes[k + 1], d, halfplanes, margin)
        x_end = x_turn if x_turn is not None else (b if d > 0 else a)
        # Never run a lane backwards (possible on slanted polygons): shorten it to a point.
        x_end = max(x_end, x_start) if d > 0 else min(x_end, x_start)
        pts.append(_densify(np.array([[x_start, y], [x_end, y]]), step))
        if last:
            break
        y2, (a2, b2) = lanes[k + 1]
        if x_turn is not None and x_end == x_turn:
            yc, rad = 0.5 * (y + y2), 0.5 * abs(y2 - y)
            sgn = 1.0 if y2 > y else -1.0
            th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, max(3, math.ceil(np.pi * rad / step) + 1))
            turn = np.stack([x_end + d * rad * np.cos(th), yc + sgn * rad * np.sin(th)], axis=1)
            pts.append(turn[1:])
            x_start = x_end
        else:  # too tight for a U-turn (near a vertex): a straight connector, flown slowly
            x_start = b2 if d > 0 else a2
            pts.append(_densify(np.array([[x_end, y], [x_start, y2]]), step)[1:])
        d = -d
    return np.vstack(pts)


def _detour_circle(
    path: np.ndarray, center: np.ndarray, rho: float, step: float, inside_area
) -> np.ndarray:
    """Replace every run of points inside the disc (c, ρ) by an arc around it."""
    rel = path - center
    inside = np.hypot(rel[:, 0], rel[:, 1]) < rho
    if not np.any(inside):
        return path
    out: list[np.ndarray] = []
    i, n = 0, len(path)
    while i < n:
        if not inside[i]:
            j = i
            while j < n and not inside[j]:
                j += 1
            out.append(path[i:j])
            i = j
            continue
        j = i
        while j < n and inside[j]:
            j += 1
        if j == n or i == 0:  # the sweep ends (or starts) in the zone: stop at its edge
            i = j
            continue
        a = path[i - 1]
        b = path[j]
        th0 = math.atan2(*(a - center)[::-1])
        th1 = math.atan2(*(b - center)[::-1])
        mid = path[i:j].mean(axis=0) - center
        th_mid = math.atan2(mid[1], mid[0]) if np.hypot(*mid) > 1e-9 * rho else th0 + 0.5
        ccw = (th1 - th0) % (2 * np.pi)  # sweep going counter-clockwise
        via_ccw = ((th_mid - th0) % (2 * np.pi)) <= ccw
        candidates = [th0 + ccw, th0 + ccw - 2 * np.pi]
        if not via_ccw:
            candidates.reverse()
        arc = None
        for end in candidates:
            trial = _arc(center, rho, th0, end, step)
            if arc is None or np.all(inside_area(trial)):
                arc = trial
                if np.all(inside_area(trial)):
                    break
        out.append(arc)
        i = j
    return np.vstack(out)


# --------------------------------------------------------------------------- timing
def _speed_profile(
    points: np.ndarray, v_max: float, a_ref: float, Ts: float
) -> tuple[np.ndarray, np.ndarray]:
    """Vertex speeds and times of a polyline flown from rest to rest within the limits."""
    seg = np.diff(points, axis=0)
    ds = np.hypot(seg[:, 0], seg[:, 1])
    n = len(points)
    cap = np.full(n, v_max)
    kappa = np.zeros(n)
    if n > 2:
        e0, e1 = seg[:-1], seg[1:]
        cross = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
        dot = np.sum(e0 * e1, axis=1)
        phi = np.abs(np.arctan2(cross, dot))
        kappa[1:-1] = phi / (0.5 * (ds[:-1] + ds[1:]))
        with np.errstate(divide="ignore"):
            # Lateral acceleration v² κ ≤ a_ref, and a corner turned within one sample:
            # |Δv| = 2 v sin(φ/2) ≤ a_ref Ts / 2 (half, to leave the feedback room).
            lat = np.sqrt(a_ref / kappa[1:-1])
            corner = 0.25 * a_ref * Ts / np.sin(0.5 * phi)
        cap[1:-1] = np.minimum(cap[1:-1], np.minimum(lat, corner))
    cap[0] = cap[-1] = 0.0
    k_seg = np.maximum(kappa[:-1], kappa[1:])

    def tangential(v: float, i: int) -> float:
        lat = v * v * k_seg[i]
        return math.sqrt(max(a_ref * a_ref - lat * lat, 0.0))

    v = cap.copy()
    for i in range(n - 1):  # forward: accelerate no faster than the budget allows
        v[i + 1] = min(v[i + 1], math.sqrt(v[i] ** 2 + 2.0 * tangential(v[i], i) * ds[i]))
    for i in range(n - 2, -1, -1):  # backward: brake in time
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * tangential(v[i + 1], i) * ds[i]))
    vsum = v[:-1] + v[1:]
    dt = np.where(vsum > 0, 2.0 * ds / np.maximum(vsum, 1e-300), 2.0 * np.sqrt(ds / a_ref))
    return v, np.concatenate([[0.0], np.cumsum(dt)])


def _sample_reference(
    points: np.ndarray, speeds: np.ndarray, times: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities along the timed polyline at times t (constant accel per
    segment); after the end the reference rests at the last point."""
    seg = np.diff(points, axis=0)
    ds = np.hypot(seg[:, 0], seg[:, 1])
    unit = seg / np.maximum(ds, 1e-300)[:, None]
    dt = np.diff(times)
    acc = (speeds[1:] - speeds[:-1]) / np.maximum(dt, 1e-300)
    tc = np.clip(t, 0.0, times[-1])
    i = np.clip(np.searchsorted(times, tc, side="right") - 1, 0, len(ds) - 1)
    tau = tc - times[i]
    s = np.minimum(speeds[i] * tau + 0.5 * acc[i] * tau * tau, ds[i])
    pos = points[i] + s[:, None] * unit[i]
    vel = np.maximum(speeds[i] + acc[i] * tau, 0.0)[:, None] * unit[i]
    vel[t >= times[-1]] = 0.0
    return pos, vel


# --------------------------------------------------------------------------- planner
class LawnmowerPlanner:
    """Boustrophedon sweep, precomputed at reset and replayed (or tracked) step by step."""

    name = "lawnmower"

    def __init__(self, horizon: int = 15, settings: LawnmowerSettings | None = None) -> None:
        if horizon < 1:
            raise ValueError("horizon must be at least 1")
        self.horizon = int(horizon)
        self.settings = settings or LawnmowerSettings()
        self.path: np.ndarray | None = None  # (P, 2) reference polyline (after braking)
        self.states: np.ndarray | None = None  # (K + N + 1, 4) planned states
        self.controls: np.ndarray | None = None  # (K + N, 2) planned controls
        self.lane_spacing = float("nan")
        self._k = 0

    # ---------------------------------------------------------------- precomputation
    def reset(self, problem: CoverageProblem) -> None:
        s = self.settings
        Ts = problem.sample_time
        self._problem = problem
        self._model = DiscreteModel(Ts)
        self._gains = tracking_gains(Ts)
        total = problem.steps + self.horizon
        a_ref = s.accel_fraction * problem.max_accel

        # Come to rest first, exactly (the path is flown from rest).
        states = [np.asarray(problem.start, dtype=float).copy()]
        controls: list[np.ndarray] = []
        while np.hypot(*states[-1][2:]) > 0.0 and len(controls) < total:
            u = braking_control(states[-1][2:], problem.max_accel, Ts)
            controls.append(u)
            states.append(self._model.next(states[-1], u))
        rest = states[-1][:2].copy()

        self.path = self._build_path(problem, rest)
        speeds, times = _speed_profile(self.path, problem.max_speed, a_ref, Ts)
        self.path_duration = float(times[-1])
        remaining = total - len(controls)
        t = Ts * np.arange(remaining + 1)
        ref_p, ref_v = _sample_reference(self.path, speeds, times, t)
        ff = np.diff(ref_v, axis=0) / Ts  # mean acceleration over each sample
        kp, kd = self._gains
        x = states[-1]
        for k in range(remaining):
            desired = ff[k] + kp * (ref_p[k] - x[:2]) + kd * (ref_v[k] - x[2:])
            u = feasible_control(x[2:], desired, problem.max_speed, problem.max_accel, Ts)
            controls.append(u)
            x = self._model.next(x, u)
            states.append(x)
        self.states = np.asarray(states)
        self.controls = np.asarray(controls).reshape(-1, 2)
        self._k = 0


    def _build_path(self, problem: CoverageProblem, rest: np.ndarray) -> np.ndarray:
        s = self.settings
        r = problem.radius
        step = s.sample_fraction * r
        margin = self._margin(problem)
        spacing_max = s.lane_spacing or default_lane_spacing(
            r, problem.max_speed, problem.sample_time
        )
        if not problem.convex and problem.area is not None:
            return self._build_cell_path(problem, rest, step, margin, spacing_max)
        region = sweep_region(problem, s.region)
        if not is_convex(region):
            raise ValueError("the lawnmower needs a convex area")
        span = np.ptp(region, axis=0)
        swap = bool(span[1] > span[0])  # lanes along the longer side
        work = region[:, ::-1] if swap else region
        work = ensure_ccw(work)
        lanes, spacing = _lanes(work, spacing_max, margin)
        halfplanes = convex_halfplanes(work)
        self.lane_spacing = spacing
        start_w = rest[::-1] if swap else rest
        sweeps = [_sweep_points(order, first_dir, step, halfplanes, margin)
                  for order in (lanes, lanes[::-1]) for first_dir in (1, -1)]
        # The sweep that begins nearest the start; min() keeps the first of equals.
        best = min(sweeps, key=lambda pts: float(np.hypot(*(pts[0] - start_w))))
        sweep = best[:, ::-1] if swap else best
        path = np.vstack([_densify(np.array([rest, sweep[0]]), step), sweep[1:]])
        path = self._avoid_no_fly(problem, path, step, margin)
        keep = np.concatenate([[True], np.hypot(*np.diff(path, axis=0).T) > 1e-9 * r])
        return path[keep]

    def _build_cell_path(self, problem: CoverageProblem, rest: np.ndarray, step: float,
                         margin: float, spacing_max: float) -> np.ndarray:
        """The sweep of a non-convex area, holes or no-fly polygons: boustrophedon cells
        of the free space (:mod:`uavmission.planners._cells`), each swept with U-turns
        where they fit, visited nearest-first and joined by shortest free paths."""
        import shapely
        import shapely.ops

        from uavmission.planners._cells import FreeSpacePaths, boustrophedon_cells
        from uavmission.planners.shapes import QUAD_SEGS, buffer_distance, free_space

        area = np.asarray(problem.area, dtype=float)
        span = np.ptp(area, axis=0)
        swap = bool(span[1] > span[0])  # lanes along the longer side

        def w(xy: np.ndarray) -> np.ndarray:
            xy = np.asarray(xy, dtype=float)
            return xy[..., ::-1] if swap else xy

        circles = [(cy, cx, r) if swap else (cx, cy, r)
                   for cx, cy, r in problem.no_fly_circles]
        free0 = free_space(w(area), [w(h) for h in problem.holes], circles,
                           [w(p) for p in problem.no_fly_polygons])
        # The path's clearance, as a round offset whose chords stay outside it; the
        # densified turns' chord sag (step/2 at most) on top.
        clear = buffer_distance(margin + 0.5 * step)
        free = free0.buffer(-clear, quad_segs=QUAD_SEGS)
        if free.is_empty:
            raise ValueError("the lawnmower's clearance leaves no free space to sweep")
        cells, spacing = boustrophedon_cells(free, spacing_max)
        self.lane_spacing = spacing
        self.cells = [[(y, iv) for y, iv in c] for c in cells]
        self.swapped = swap
        paths = FreeSpacePaths(free)
        self.free_space = free

        def sweep(cell: list, d: int) -> np.ndarray:
            pts: list[np.ndarray] = []
            x_start = cell[0][1][0] if d > 0 else cell[0][1][1]
            for k, (y, (a, b)) in enumerate(cell):
                x_end = b if d > 0 else a
                if k == len(cell) - 1:
                    pts.append(_densify(np.array([[x_start, y], [x_end, y]]), step))
                    break
                y2, (a2, b2) = cell[k + 1]
                rad = 0.5 * abs(y2 - y)
                far = min(b, b2) if d > 0 else max(a, a2)
                xc = far - d * rad
                sgn = 1.0 if y2 > y else -1.0
                th = np.linspace(-0.5 * np.pi, 0.5 * np.pi,
                                 max(3, math.ceil(np.pi * rad / step) + 1))
                turn = np.stack([xc + d * rad * np.cos(th),
                                 0.5 * (y + y2) + sgn * rad * np.sin(th)], axis=1)
                # A U-turn shortens both lanes to the shorter one's end: only where the
                # ends nearly agree (else the longer lane's end would be left uncovered).
                ends = (b, b2) if d > 0 else (a, a2)
                ok_turn = (abs(ends[0] - ends[1]) <= rad and d * (xc - x_start) >= 0.0
                           and bool(np.all(shapely.contains_xy(free0, turn[:, 0],
                                                               turn[:, 1]))))
                if ok_turn:
                    pts.append(_densify(np.array([[x_start, y], [xc, y]]), step))
                    pts.append(turn[1:])
                    x_start = xc
                else:
                    pts.append(_densify(np.array([[x_start, y], [x_end, y]]), step))
                    nxt = np.array([b2 if d > 0 else a2, y2])
                    link = paths.path(np.array([x_end, y]), nxt)
                    pts.append(_densify(link, step)[1:])
                    x_start = float(nxt[0])
                d = -d
            return np.vstack(pts)

        here = w(rest)
        todo = list(range(len(cells)))
        pieces = []
        while todo:
            options = []
            for c in todo:
                for rev in (False, True):
                    lanes = cells[c][::-1] if rev else cells[c]
                    for d in (1, -1):
                        entry = np.array([lanes[0][1][0] if d > 0 else lanes[0][1][1],
                                          lanes[0][0]])
                        options.append((float(np.hypot(*(entry - here))), c, rev, d, entry))
            _, c, rev, d, entry = min(options, key=lambda o: o[0])
            if not paths.free.covers(shapely.Point(here)):
                # The start lies in the clearance band: first to the nearest free point.
                near = np.asarray(shapely.ops.nearest_points(paths.free,
                                                             shapely.Point(here))[0].coords[0])
                link = np.vstack([here[None], paths.path(near, entry)])
            else:
                link = paths.path(here, entry)
            body = sweep(cells[c][::-1] if rev else cells[c], d)
            pieces.append(_densify(link, step))
            pieces.append(body[1:] if np.allclose(body[0], entry) else body)
            here = body[-1]
            todo.remove(c)
        path = np.vstack(pieces)
        path = path[:, ::-1] if swap else path
        keep = np.concatenate([[True], np.hypot(*np.diff(path, axis=0).T) > 1e-9])
        return path[keep]

    def _margin(self, problem: CoverageProblem) -> float:
        """Clearance of the path from the area's edge: larger than the tracking error.

        Within one sample the ZOH input cannot follow an acceleration that turns (e.g. from
        a U-turn's lateral pull to a straight's braking); the position error that leaves is
        of order a_max Ts² / 8, but measured up to 0.18 a_max Ts² (a 2.25 m footprint's
        U-turn at an edge: 17.7 mm at 4 m/s², Ts 0.1 s), so a_max Ts² / 2 bounds it.
        """
        return max(
            self.settings.margin_fraction * problem.radius,
            0.5 * problem.max_accel * problem.sample_time**2,
        )

    def _avoid_no_fly(
        self, problem: CoverageProblem, path: np.ndarray, step: float, margin: float
    ) -> np.ndarray:
        """Detour around each no-fly zone (polygons by their enclosing circle)."""
        clearance = margin + 0.5 * step  # chord sag of the densified arc stays outside
        circles = [(np.array([cx, cy]), rad) for cx, cy, rad in problem.no_fly_circles]
        for poly in problem.no_fly_polygons:
            v = np.asarray(poly, dtype=float)
            c = 0.5 * (v.min(axis=0) + v.max(axis=0))
            circles.append((c, float(np.max(np.hypot(*(v - c).T)))))
        if problem.area is not None:
            normals, offsets = convex_halfplanes(np.asarray(problem.area, dtype=float))

            def inside_area(p: np.ndarray) -> np.ndarray:
                return np.all(p @ normals.T <= offsets - margin, axis=-1)
        else:

            def inside_area(p: np.ndarray) -> np.ndarray:
                return np.ones(len(p), dtype=bool)

        for c, rad in circles:
            path = _detour_circle(path, c, rad + clearance, step, inside_area)
        return path

    # ---------------------------------------------------------------- stepping
    def _row(self, k: int) -> int:
        if self.states is None:
            raise RunError("lawnmower: reset(problem) must be called before planning")
        return min(k, len(self.states) - 1)

    def _tracking_control(self, state: np.ndarray, k: int) -> np.ndarray:
        """Feed-forward of the plan plus feedback toward its state k (after a deviation)."""
        if self.states is None or self.controls is None:
            raise RunError("lawnmower: reset(problem) must be called before planning")
        p = self._problem
        ff = self.controls[min(k, len(self.controls) - 1)]
        ref = self.states[self._row(k)]
        kp, kd = self._gains
        desired = ff + kp * (ref[:2] - state[:2]) + kd * (ref[2:] - state[2:])
        return feasible_control(state[2:], desired, p.max_speed, p.max_accel, p.sample_time)

    def observe(self, state: np.ndarray) -> None:
        self._k += 1

    def step(self, state: np.ndarray) -> StepResult:
        if self.states is None or self.controls is None:
            raise RuntimeError("reset() must be called before step()")
        t0 = time.perf_counter()
        x = np.asarray(state, dtype=float)
        k = self._k
        n = self.horizon
        on_plan = k < len(self.controls) and np.allclose(x, self.states[k], rtol=0, atol=1e-9)
        if on_plan and k + n < len(self.states):
            u = self.controls[k].copy()
            predicted = self.states[k : k + n + 1].copy()
            status = "ok"
        else:
            u = self._tracking_control(x, k)
            rows = [x]
            for j in range(n):
                rows.append(self._model.next(rows[-1], self._tracking_control(rows[-1], k + j)))
            predicted = np.asarray(rows)
            status = "ok" if on_plan else "tracking"
        predicted[0] = x
        self._k += 1
        return StepResult(
            control=u,
            predicted=predicted,
            success=True,
            status=status,
            solve_time_s=time.perf_counter() - t0,
        )
