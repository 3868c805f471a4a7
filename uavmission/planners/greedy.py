"""Greedy baseline: fly to the best remaining gain, re-pick when it is reached or gone.

The remaining (not yet covered) map mass is kept on a coarse grid of exact cell masses.
A goal is the cell centre maximising the rate of gain

    G(c) / (t_travel(c) + t0),   G(c) = remaining mass within r of c,

where t_travel is the rest-to-rest minimum time of the double integrator over the
straight-line distance (bang-bang with a speed limit) and t0 = r / v_max keeps the rate
finite at the current position.  The vehicle flies toward the goal with a "square-root"
controller — the desired velocity points at the goal with speed min(v_max, sqrt(2 a d)),
the speed from which full braking stops exactly at the goal — reached at up to a_max.

Safety by construction: a control is accepted only if full braking from the next state
stays inside the area and outside every no-fly zone (with a margin); otherwise the
planner brakes, which by induction is safe.  Every control is clipped to a_max and every
next velocity projected into v_max, so each row is feasible on the ZOH model (2.29).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve

from uavmission.core.coverage import cell_masses
from uavmission.core.geometry import convex_halfplanes, convex_hull, is_convex
from uavmission.planners._mpc_obstacles import mpc_obstacles, segment_piece_distances
from uavmission.planners._tracking import DiscreteModel
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.limits import braking_control, feasible_control, project_control

# The coarse grid is at most this many cells (it only has to rank goals).
_MAX_CELLS = 250_000
# Straight-line checks ranked_goals makes at most (behind a wall most goals fail them).
_RANKED_CHECKS = 64


@dataclass(frozen=True)
class GreedySettings:
    """Tuning of the greedy baseline (defaults need no change)."""

    cell_fraction: float = 0.25  # grid cell, in units of r
    reached_fraction: float = 0.5  # the goal counts as reached within this many r
    gone_fraction: float = 0.1  # re-pick when the goal's gain falls below this share
    brake_fraction: float = 0.8  # deceleration the approach profile plans with, of a_max
    margin_fraction: float = 0.01  # clearance from the area edge and the zones, of r
    obstacle_search: int = 4096  # ranked goals tried per pick behind holes and polygons


def rest_to_rest_time(distance: np.ndarray, v_max: float, a_max: float) -> np.ndarray:
    """Minimum time to move ``distance`` from rest to rest: 2 sqrt(d/a), or d/v + v/a."""
    d = np.asarray(distance, dtype=float)
    reach = v_max * v_max / a_max  # distance of the accelerate-then-brake triangle
    return np.where(d < reach, 2.0 * np.sqrt(d / a_max), d / v_max + v_max / a_max)


class GreedyPlanner:
    """Fly to the best remaining gain (see the module docstring)."""

    name = "greedy"

    def __init__(self, horizon: int = 15, settings: GreedySettings | None = None) -> None:
        if horizon < 1:
            raise ValueError("horizon must be at least 1")
        self.horizon = int(horizon)
        self.settings = settings or GreedySettings()
        self.goal: np.ndarray | None = None
        self.picks = 0
        self.blocked = 0

    # ---------------------------------------------------------------- set-up
    def reset(self, problem: CoverageProblem) -> None:
        s = self.settings
        self._p = problem
        self._model = DiscreteModel(problem.sample_time)
        r = problem.radius
        xmin, ymin, xmax, ymax = problem.bounds
        cell = s.cell_fraction * r
        cell = max(cell, math.sqrt((xmax - xmin) * (ymax - ymin) / _MAX_CELLS))
        nx = max(1, math.ceil((xmax - xmin) / cell))
        ny = max(1, math.ceil((ymax - ymin) / cell))
        x_edges = xmin + cell * np.arange(nx + 1)
        y_edges = ymin + cell * np.arange(ny + 1)
        self._cell = cell
        self._x0, self._y0 = xmin, ymin
        self.remaining = cell_masses(problem.mixture, x_edges, y_edges)
        xs = xmin + cell * (np.arange(nx) + 0.5)
        ys = ymin + cell * (np.arange(ny) + 0.5)
        self._centres = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2)
        half = math.ceil(r / cell)
        off = cell * np.arange(-half, half + 1)
        self._kernel = (off[None, :] ** 2 + off[:, None] ** 2 < r * r).astype(float)
        self._half = half
        # G(c) of every cell, refreshed where mass was covered before each pick.
        self._gain = np.maximum(fftconvolve(self.remaining, self._kernel, mode="same"), 0.0)
        self._dirty: tuple[int, int, int, int] | None = None
        # A footprint this close to the goal (squared, m²) changes the goal's gain.
        self._goal_near2 = (2.0 * r + 1.5 * cell) ** 2
        self._goal_gain: float | None = None
        # Where the last pick found no reachable goal (picks there are skipped).
        self._failed_at: tuple[float, float] | None = None
        self._failed_dirty_free = False
        self._same_place2 = (0.25 * r) ** 2
        self._margin = s.margin_fraction * r

        # Hard limits of the position (used by the braking check).
        if problem.area is not None:
            area = np.asarray(problem.area, dtype=float)
            # A non-convex area: its convex hull here, its pockets among the obstacles.
            self._normals, self._offsets = convex_halfplanes(
                area if is_convex(area) else convex_hull(area))
        else:
            self._normals = np.zeros((0, 2))
            self._offsets = np.zeros(0)
        circles = [(np.array([cx, cy]), rad) for cx, cy, rad in problem.no_fly_circles]
        # Holes, no-fly polygons and pockets: their true shapes, as convex pieces.
        self._obstacles = mpc_obstacles(problem)
        self._circles = circles
        self._circles_py = [(float(c[0]), float(c[1]), float(rad)) for c, rad in circles]
        self._halfplanes_py = [((float(n[0]), float(n[1])), float(b))
                               for n, b in zip(self._normals, self._offsets, strict=True)]
        # Goals a straight flight can use: inside the area and clear of the zones.
        pts = self._centres.reshape(-1, 2)
        ok = self._allowed_points(pts, 2.0 * self._margin)
        self._goal_ok = ok.reshape(ny, nx)
        self._goal_flat_ok = ok
        self._centres_flat = pts
        self.goal = None
        self._goal_gain0 = 0.0
        self._blocked_cells = np.zeros((ny, nx), dtype=bool)
        self.picks = 0
        self.blocked = 0

    # ---------------------------------------------------------------- geometry
    def _allowed_points(self, pts: np.ndarray, margin: float) -> np.ndarray:
        ok = np.ones(len(pts), dtype=bool)
        if len(self._offsets):
            ok &= np.all(pts @ self._normals.T <= self._offsets - margin, axis=1)
        for c, rad in self._circles:
            ok &= np.hypot(*(pts - c).T) >= rad + margin
        if len(self._obstacles):
            ok &= np.all(self._obstacles.distances(pts) >= margin, axis=1)
        return ok

    def _point_clear(self, x: float, y: float, m: float | None = None) -> bool:
        """Scalar version of ``_allowed_points`` with the plain margin, or ``m`` (hot
        path: plain floats, no numpy call overhead)."""
        m = self._margin if m is None else m
        for (nx, ny), b in self._halfplanes_py:
            if nx * x + ny * y > b - m:
                return False
        if not all(math.hypot(x - cx, y - cy) >= rad + m for cx, cy, rad in self._circles_py):
            return False
        if not len(self._obstacles):
            return True
        pt = np.array([x, y])
        which = self._obstacles.near(pt, pt, m)
        return not len(which) or bool(np.all(
            self._obstacles.subset(which).distances(pt[None])[0] >= m))

    def _segment_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Both ends inside the (convex) area and the segment clear of every zone.

        The start ``a`` need only be inside (it may sit within the margin, e.g. a start
        at the edge); the goal ``b`` must clear the margin.
        """
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
        if not (self._point_clear(ax, ay, 0.0) and self._point_clear(bx, by)):
            return False
        dx, dy = bx - ax, by - ay
        dd = dx * dx + dy * dy
        for cx, cy, rad in self._circles_py:
            t = 0.0 if dd == 0 else min(max(((cx - ax) * dx + (cy - ay) * dy) / dd, 0.0), 1.0)
            if math.hypot(ax + t * dx - cx, ay + t * dy - cy) < rad + self._margin:
                return False
        if len(self._obstacles):
            # The start may sit within the margin of a piece (it is only kept out of it).
            pa, pb = np.asarray(a, float), np.asarray(b, float)
            which = self._obstacles.near(np.minimum(pa, pb), np.maximum(pa, pb),
                                         self._margin)
            if not len(which):
                return True
            near_set = self._obstacles.subset(which)
            near = segment_piece_distances(near_set, pa, pb)
            start = near_set.distances(pa[None])[0]
            need = np.where(start < self._margin, 0.0, self._margin)
            if np.any(near < need) or np.any(near <= 0.0):
                return False
        return True

    def brake_safe(self, state: np.ndarray) -> bool:
        """Whether full braking from ``state`` stays inside the area and clear of the zones.

        Parameters
        ----------
        state : numpy.ndarray
            The state [x, y, vx, vy], shape (4,).

        Returns
        -------
        bool
            True when the straight braking path (with the margin) is clear.
        """
        return self._brake_safe(np.asarray(state, dtype=float))

    def _brake_safe(self, state: np.ndarray) -> bool:
        """Full braking from ``state`` stays within the limits of position.

        Braking at a_max along −v stops within |v|²/(2 a) + a Ts²/2 on a straight line
        (the last, partial step of the ZOH model adds at most a Ts²/2).
        """
        p, v = state[:2], state[2:]
        speed = float(np.hypot(v[0], v[1]))
        a, Ts = self._p.max_accel, self._p.sample_time
        stop = p if speed == 0 else p + v / speed * (speed * speed / (2 * a) + 0.5 * a * Ts * Ts)
        return self._segment_clear(p, stop)

    # ---------------------------------------------------------------- coverage bookkeeping
    def _cover(self, position: np.ndarray) -> float:
        """Zero the remaining mass within r of ``position``; the mass it removed."""
        i = int((position[0] - self._x0) // self._cell)
        j = int((position[1] - self._y0) // self._cell)
        ny, nx = self.remaining.shape
        h = self._half + 1
        i0, i1, j0, j1 = max(i - h, 0), min(i + h + 1, nx), max(j - h, 0), min(j + h + 1, ny)
        if i0 >= i1 or j0 >= j1:
            return 0.0
        c = self._centres[j0:j1, i0:i1]
        inside = np.hypot(c[..., 0] - position[0], c[..., 1] - position[1]) < self._p.radius
        block = self.remaining[j0:j1, i0:i1]
        removed = float(np.sum(block[inside]))
        if removed > 0.0:
            block[inside] = 0.0
            self._failed_dirty_free = False
            d = self._dirty
            self._dirty = ((j0, j1, i0, i1) if d is None else
                           (min(d[0], j0), max(d[1], j1), min(d[2], i0), max(d[3], i1)))
            g = self.goal
            if g is not None and ((g[0] - position[0]) ** 2 + (g[1] - position[1]) ** 2
                                  < self._goal_near2):
                self._goal_gain = None  # the goal's disc lost mass: recount it
        return removed

    def _refresh_gain(self) -> None:
        """Bring the gain map G = remaining ⊛ kernel up to date where mass was covered
        (the covered blocks since the last refresh, widened by the kernel)."""
        if self._dirty is None:
            return
        j0, j1, i0, i1 = self._dirty
        self._dirty = None
        h = self._half
        ny, nx = self.remaining.shape
        a0, a1, c0, c1 = max(j0 - h, 0), min(j1 + h, ny), max(i0 - h, 0), min(i1 + h, nx)
        b0, b1, d0, d1 = max(a0 - h, 0), min(a1 + h, ny), max(c0 - h, 0), min(c1 + h, nx)
        conv = fftconvolve(self.remaining[b0:b1, d0:d1], self._kernel, mode="same")
        self._gain[a0:a1, c0:c1] = np.maximum(conv[a0 - b0:a1 - b0, c0 - d0:c1 - d0], 0.0)

    def _gain_at(self, goal: np.ndarray) -> float:
        c = self._centres
        i = int((goal[0] - self._x0) // self._cell)
        j = int((goal[1] - self._y0) // self._cell)
        h = self._half + 1
        sl = (slice(max(j - h, 0), j + h + 1), slice(max(i - h, 0), i + h + 1))
        cc = c[sl]
        inside = np.hypot(cc[..., 0] - goal[0], cc[..., 1] - goal[1]) < self._p.radius
        return float(np.sum(self.remaining[sl][inside]))

    def _ranked(self, position: np.ndarray, wide: int) -> np.ndarray:
        """Flat indices of up to ``wide`` goal cells, best rate G / (t_travel + t0) first,
        among the allowed cells whose gain is not negligible."""
        p = self._p
        self._refresh_gain()
        gain = self._gain.reshape(-1)
        negligible = 1e-12 * max(float(np.sum(self.remaining)), 1e-300)
        idx = np.flatnonzero(self._goal_flat_ok & (gain > negligible)
                             & ~self._blocked_cells.reshape(-1))
        if not idx.size:
            return idx
        c = self._centres_flat[idx]
        d = np.hypot(c[:, 0] - position[0], c[:, 1] - position[1])
        t = rest_to_rest_time(d, p.max_speed, p.max_accel) + p.radius / p.max_speed
        score = gain[idx] / t
        if idx.size > wide:
            top = np.argpartition(score, -wide)[-wide:]
            idx, score = idx[top], score[top]
        return idx[np.argsort(score)[::-1]]

    def ranked_goals(self, position: np.ndarray, count: int, spacing: float = 2.0
                     ) -> list[tuple[int, int]]:
        """Up to ``count`` goal cells by rate of gain, each reachable on a straight line
        and at least ``spacing`` r from the better ones (the first is :meth:`_pick`'s).

        Parameters
        ----------
        position : numpy.ndarray
            Where the vehicle is, shape (2,).
        count : int
            How many goals at most.
        spacing : float
            Least distance between two goals, in footprint radii.

        Returns
        -------
        list of tuple of int
            The goals' (row, column) cells, best first.
        """
        shape = self.remaining.shape
        idx = self._ranked(position, 4096)  # best first
        pts = self._centres_flat[idx]
        alive = np.ones(len(idx), dtype=bool)
        out: list[tuple[int, int]] = []
        checks = 0
        while len(out) < count and checks < _RANKED_CHECKS:
            left = np.flatnonzero(alive)
            if not left.size:
                break
            first = left[0]
            alive[first] = False
            j, i = np.unravel_index(idx[first], shape)
            checks += 1
            if not self._segment_clear(position, pts[first]):
                continue
            out.append((int(j), int(i)))
            near = np.hypot(*(pts - pts[first]).T) < spacing * self._p.radius
            alive &= ~near
        return out

    def force_goal(self, cell: tuple[int, int]) -> None:
        """Fly to the centre of ``cell`` next (a look-ahead's choice of first goal)."""
        self.goal = self._centres[cell].copy()
        self._goal_cell = cell
        self._goal_gain0 = self._gain_at(self.goal)
        self._goal_gain = self._goal_gain0

    def _pick(self, position: np.ndarray) -> None:
        # Try the best few: the first reachable along a straight, zone-free line wins.
        # Holes, pockets and polygons hide more of the map behind them: there the search
        # goes on down the ranking (up to 4,096 cells) before it gives up.
        wide = self.settings.obstacle_search if len(self._obstacles) else 64
        self.goal = None
        failed = self._failed_at
        if (failed is not None and self._dirty is None and self._failed_dirty_free
                and (position[0] - failed[0]) ** 2 + (position[1] - failed[1]) ** 2
                < self._same_place2):
            return  # nothing reachable from (about) here a moment ago, nor since
        shape = self.remaining.shape
        self._failed_at = None
        for idx in self._ranked(position, wide):
            j, i = np.unravel_index(idx, shape)
            cand = self._centres[j, i]
            if self._segment_clear(position, cand):
                self.goal = cand.copy()
                self._goal_cell = (j, i)
                self._goal_gain0 = self._gain_at(cand)
                self._goal_gain = self._goal_gain0
                self.picks += 1
                return
        # Remembered until mass is covered or the vehicle moves r/4 (_ranked refreshed the
        # gain map, so an unchanged map means no cell was covered since).
        self._failed_at = (float(position[0]), float(position[1]))
        self._failed_dirty_free = True

    # ---------------------------------------------------------------- control
    def _control(self, state: np.ndarray, goal: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """Control toward ``goal`` filtered for safety; also whether it had to brake."""
        p = self._p
        v = state[2:]
        if goal is None:
            return braking_control(v, p.max_accel, p.sample_time), False
        e = goal - state[:2]
        dist = float(np.hypot(e[0], e[1]))
        a_b = self.settings.brake_fraction * p.max_accel
        # Braking distance of the discrete model is v²/(2a) + O(a Ts²): plan to stop short.
        speed = min(p.max_speed, math.sqrt(2.0 * a_b * dist), dist / p.sample_time)
        v_des = e / dist * speed if dist > 0 else np.zeros(2)
        u = feasible_control(v, (v_des - v) / p.sample_time, p.max_speed, p.max_accel,
                             p.sample_time)
        if self._brake_safe(self._model.next(state, u)):
            return u, False
        return braking_control(v, p.max_accel, p.sample_time), True

    def observe(self, state: np.ndarray) -> None:
        self._cover(np.asarray(state, dtype=float)[:2])

    def _decide(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """Re-pick the goal if reached or gone, then the (safe) control from ``x``."""
        s = self.settings
        if self.goal is not None:
            reached = float(np.hypot(*(self.goal - x[:2]))) < s.reached_fraction * self._p.radius
            if self._goal_gain is None:
                self._goal_gain = self._gain_at(self.goal)
            gone = self._goal_gain < s.gone_fraction * self._goal_gain0
            if reached or gone:
                self.goal = None
        if self.goal is None:
            self._pick(x[:2])
        u, braked = self._control(x, self.goal)
        if braked and float(np.hypot(*x[2:])) < 1e-6 and self.goal is not None:
            # Stopped short of the goal by the safety filter: the goal is not reachable
            # this way; forget it and pick another next time.
            self._blocked_cells[self._goal_cell] = True
            self.blocked += 1
            self.goal = None
        return u, braked

    # ---------------------------------------------------------------- look-ahead
    def snapshot(self) -> tuple:
        """The planner's mutable state (restored by :meth:`restore`)."""
        return (self.remaining.copy(), self._gain.copy(), self._dirty,
                None if self.goal is None else self.goal.copy(),
                getattr(self, "_goal_cell", None), self._goal_gain0, self._goal_gain,
                self._blocked_cells.copy(), self.picks, self.blocked, self._failed_at,
                self._failed_dirty_free)

    def restore(self, snap: tuple) -> None:
        """Put back a :meth:`snapshot` (copies, so one snapshot restores many times)."""
        (rem, gain, dirty, goal, cell, gain0, goal_gain, blocked_cells, picks, blocked,
         self._failed_at, self._failed_dirty_free) = snap
        self.remaining = rem.copy()
        self._gain = gain.copy()
        self._dirty = dirty
        self._goal_gain = goal_gain
        self.goal = None if goal is None else goal.copy()
        self._goal_cell = cell
        self._goal_gain0 = gain0
        self._blocked_cells = blocked_cells.copy()
        self.picks, self.blocked = picks, blocked

    def rollout(self, state: np.ndarray, steps: int, prefix: np.ndarray | None = None,
                at_end: Callable[[np.ndarray], None] | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fly ``prefix`` controls (if any), then this policy, for ``steps`` samples in all.

        Runs on the planner's own coverage grid and leaves the planner as it found it.
        Each prefix control is first made feasible from the state it is applied in
        (:func:`~uavmission.planners.limits.project_control`) and replaced by braking when
        full braking from the state it leads to would not stay inside (the greedy's own
        safety rule), so every rollout is safe on the planning model.

        Parameters
        ----------
        state : numpy.ndarray
            The state [x, y, vx, vy] to start from, shape (4,).
        steps : int
            Samples to fly.
        prefix : numpy.ndarray, optional
            Controls (P, 2) applied first (e.g. another planner's plan).
        at_end : callable, optional
            Called with the last state while the grid still holds what the rollout
            covered (e.g. to value what is left from there).

        Returns
        -------
        states : numpy.ndarray
            The states flown, shape (steps + 1, 4).
        controls : numpy.ndarray
            The controls applied, shape (steps, 2).
        covered : numpy.ndarray
            Mass covered by the footprints of samples 0..j, for each j, shape (steps,).
        """
        snap = self.snapshot()
        p = self._p
        x = np.asarray(state, dtype=float).copy()
        out = np.empty((steps + 1, 4))
        out[0] = x
        controls = np.empty((steps, 2))
        covered = np.empty(steps)
        total = 0.0
        npre = 0 if prefix is None else min(len(prefix), steps)
        A, B = self._model.A, self._model.B
        for k in range(steps):
            total += self._cover(x[:2])
            if k < npre:
                u = project_control(np.asarray(prefix[k], float), x[2:], p.max_accel,
                                    p.max_speed, p.sample_time)
                if not self._brake_safe(A @ x + B @ u):
                    # The greedy's own safety rule: brake unless full braking from the
                    # next state stays inside the area and clear of the zones.
                    u = braking_control(x[2:], p.max_accel, p.sample_time)
            else:
                if k == npre and npre:
                    self.goal = None  # the plan hands over: a fresh pick from here
                u, _ = self._decide(x)
            x = A @ x + B @ u
            out[k + 1] = x
            controls[k] = u
            covered[k] = total
        if at_end is not None:
            at_end(x)
        self.restore(snap)
        return out, controls, covered

    def step(self, state: np.ndarray) -> StepResult:
        t0 = time.perf_counter()
        x = np.asarray(state, dtype=float)
        self._cover(x[:2])
        u, braked = self._decide(x)
        rows = [x]
        for _ in range(self.horizon):
            uj, _b = self._control(rows[-1], self.goal)
            rows.append(self._model.next(rows[-1], uj))
        return StepResult(
            control=u,
            predicted=np.asarray(rows),
            success=True,
            status="braking" if braked else ("hover" if self.goal is None else "ok"),
            solve_time_s=time.perf_counter() - t0,
            extras={"picks": float(self.picks)},
        )
