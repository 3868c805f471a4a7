"""The flight envelope: where the vehicle may be and how fast it may go and accelerate.

One object, built once from the mission's numbers, answers every limit question the tool
asks — the closed loop's safety guard, the start handed to a planner, the braking fallback,
the MPC's area constraints and the exporters' waypoint checks — so the margins cannot
drift apart.

The margin rule
---------------
Every boundary is the mission's area and no-fly zones moved inward (area) or outward
(zones) by ``margin`` metres (0 unless a caller asks for a navigation-error margin), and
then by one of three fixed numerical offsets, from loosest to tightest:

- ``BOUNDARY_TOL`` (relative, 1e-9 of the area's span): the guard's check of a position;
  the boundary itself counts as inside, rounding is no violation;
- ``PLANNER_MARGIN`` (1e-6 m): the MPC imposes its area constraints this far inside, so a
  solution that meets them to IPOPT's tolerance is still inside the guard's boundary;
- ``START_MARGIN`` (1e-4 m): a start moved back into the area lands this far inside the
  planner's bound, so the next solve begins feasible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import (
    convex_halfplanes,
    convex_hull,
    distance_to_polygon_boundary,
    is_convex,
    nearest_boundary_point,
    points_in_circle,
    points_in_polygon,
)

BOUNDARY_TOL = 1e-9
PLANNER_MARGIN = 1e-6
START_MARGIN = 1e-4
# Relative slack of the speed and acceleration checks: rounding is no violation.
LIMIT_TOL = 1e-9
# Planners aim this far below a limit so that rounding keeps them under it.
LIMIT_SLACK = 1e-9


def clip_norm(vec: np.ndarray, limit: float) -> np.ndarray:
    """``vec`` scaled down to norm ``limit`` when it is longer.

    Parameters
    ----------
    vec : numpy.ndarray
        A 2-vector.
    limit : float
        Largest allowed Euclidean norm.

    Returns
    -------
    numpy.ndarray
        ``vec`` when ``‖vec‖ ≤ limit``, else ``vec · limit / ‖vec‖``.
    """
    n = float(np.hypot(vec[0], vec[1]))
    return vec if n <= limit else vec * (limit / n)


def braking_control(velocity: np.ndarray, max_accel: float, Ts: float) -> np.ndarray:
    """The deceleration toward rest within a_max over one sample.

    .. math:: u = -\\mathrm{clip}(v / T_s,\\; a_{max})

    reaches v = 0 exactly when rest is within one sample's reach.

    Parameters
    ----------
    velocity : numpy.ndarray
        (2,) current velocity (m/s).
    max_accel : float
        a_max (m/s²).
    Ts : float
        Sample time (s).

    Returns
    -------
    numpy.ndarray
        (2,) acceleration (m/s²).
    """
    return clip_norm(-np.asarray(velocity, dtype=float) / Ts, max_accel * (1.0 - LIMIT_SLACK))


@dataclass
class StartAdjustments:
    """How often a start handed to a planner had to be moved (see
    :meth:`FlightEnvelope.feasible_start`).

    Parameters
    ----------
    speed_clips : int
        Starts whose speed was above v_max.
    area_clips : int
        Starts outside the area (or unable to stop inside it), or in a no-fly circle.
    """

    speed_clips: int = 0
    area_clips: int = 0


@dataclass(frozen=True)
class FlightEnvelope:
    """Area, holes, no-fly zones and limits of one mission, in local metres.

    The area may be non-convex and may have holes; a no-fly polygon may be non-convex.
    Containment, distances and depths are computed on the true shapes (point in polygon,
    distance to the nearest edge); the convex hull's half-planes are kept for the
    planners that impose them as linear constraints.

    Parameters
    ----------
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²), what the planner may command.
    sample_time : float
        Ts of the planner's ZOH model (2.29) (s).
    area : numpy.ndarray or None
        (V, 2) polygon the vehicle stays inside (None: unbounded).
    no_fly_circles : tuple of (cx, cy, radius)
        Circular zones the vehicle stays out of.
    no_fly_polygons : tuple of numpy.ndarray
        Polygonal zones, each (V, 2).
    margin : float
        Extra distance (m) kept from every boundary (a navigation-error margin).
    altitude_band : tuple of float, optional
        ``(floor, ceiling)`` of the true altitude above home (m); None: not checked.
    holes : tuple of numpy.ndarray
        Holes of the area, each (V, 2): ground inside the area never to be entered
        (judged like no-fly polygons).
    """

    max_speed: float
    max_accel: float
    sample_time: float
    area: np.ndarray | None = None
    no_fly_circles: tuple[tuple[float, float, float], ...] = ()
    no_fly_polygons: tuple[np.ndarray, ...] = ()
    margin: float = 0.0
    altitude_band: tuple[float, float] | None = None
    holes: tuple[np.ndarray, ...] = ()
    _convex: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False,
                                                         repr=False, compare=False)
    _hull: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False,
                                                       repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_AB", double_integrator(self.sample_time))
        if self.area is not None:
            convex = is_convex(self.area)
            hull = self.area if convex else convex_hull(self.area)
            normals, offsets = convex_halfplanes(hull)
            object.__setattr__(self, "_hull", (normals, offsets - self.margin))
            if convex:
                object.__setattr__(self, "_convex", (normals, offsets - self.margin))

    # ------------------------------------------------------------------ geometry
    @property
    def halfplanes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The convex area as ``A p ≤ b`` (margin applied), or None for no area or a
        non-convex one.

        Returns
        -------
        tuple of numpy.ndarray or None
            Unit outward normals (E, 2) and offsets (E,).
        """
        return self._convex

    @property
    def convex(self) -> bool:
        """Whether the area is absent or convex (then :attr:`halfplanes` is the area).

        Returns
        -------
        bool
        """
        return self.area is None or self._convex is not None

    def planner_halfplanes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The area's convex hull as a planner must impose it: ``A p ≤ b −
        PLANNER_MARGIN`` (the area itself when it is convex).

        Returns
        -------
        tuple of numpy.ndarray or None
            Normals (E, 2) and offsets (E,), or None without an area.
        """
        if self._hull is None:
            return None
        return self._hull[0], self._hull[1] - PLANNER_MARGIN

    def obstacles(self) -> list[tuple[str, np.ndarray]]:
        """Every polygon never to be entered: the no-fly polygons, then the holes.

        Returns
        -------
        list of (str, numpy.ndarray)
            ``("no-fly polygon i", vertices)`` and ``("hole i", vertices)``.
        """
        out = [(f"no-fly polygon {i}", p) for i, p in enumerate(self.no_fly_polygons)]
        return out + [(f"hole {i}", h) for i, h in enumerate(self.holes)]

    def _span(self) -> float:
        if self.area is None:
            return 1.0
        return max(float(np.max(np.ptp(self.area, axis=0))), 1.0)

    def inside_area(self, pos: np.ndarray) -> bool:
        """Is ``pos`` (2,) inside the area's outer ring (boundary included,
        ``BOUNDARY_TOL``; holes are not looked at)?

        Parameters
        ----------
        pos : numpy.ndarray
            (2,) position (m).

        Returns
        -------
        bool
        """
        if self.area is None:
            return True
        if self._convex is not None:
            normals, offsets = self._convex
            return bool(np.all(normals @ pos <= offsets + BOUNDARY_TOL * self._span()))
        d = float(distance_to_polygon_boundary(pos, self.area))
        inside = bool(points_in_polygon(pos, self.area))
        signed = d if inside else -d  # metres inside the ring
        return signed >= self.margin - BOUNDARY_TOL * self._span()

    def position_ok(self, pos: np.ndarray) -> str | None:
        """Why ``pos`` (2,) is not allowed, or None when it is.

        Parameters
        ----------
        pos : numpy.ndarray
            (2,) position (m).

        Returns
        -------
        str or None
            "outside the area", "inside no-fly circle i", "inside no-fly polygon i",
            "inside hole i" or None.
        """
        if not self.inside_area(pos):
            return "outside the area"
        for i, (cx, cy, rad) in enumerate(self.no_fly_circles):
            if bool(points_in_circle(pos, np.array([cx, cy]), rad + self.margin)):
                return f"inside no-fly circle {i}"
        for label, poly in self.obstacles():
            if bool(points_in_polygon(pos, poly)) or (
                    self.margin > 0 and float(distance_to_polygon_boundary(pos, poly))
                    < self.margin):
                return f"inside {label}"
        return None

    def _depth_vector(self, pos: np.ndarray) -> tuple[float, ...]:
        """Metres outside the area, then inside each circle, polygon and hole (margin
        included, 0 where the boundary is kept): one entry per boundary."""
        out = [0.0]
        if self.area is not None and not self.inside_area(pos):
            d = float(distance_to_polygon_boundary(pos, self.area))
            out[0] = max(self.margin + (-d if bool(points_in_polygon(pos, self.area)) else d),
                         0.0)
        for cx, cy, rad in self.no_fly_circles:
            out.append(max(rad + self.margin - math.hypot(pos[0] - cx, pos[1] - cy), 0.0))
        for _, poly in self.obstacles():
            d = float(distance_to_polygon_boundary(pos, poly))
            out.append(max(self.margin + (d if bool(points_in_polygon(pos, poly)) else -d),
                           0.0))
        return tuple(out)

    def _depths(self, pos: np.ndarray) -> tuple[float, float]:
        """(metres outside the area, metres inside the deepest zone or hole), margin
        included; 0 where the boundary is kept."""
        v = self._depth_vector(pos)
        return v[0], max(v[1:], default=0.0)

    def intrusion(self, pos: np.ndarray) -> tuple[str, float] | None:
        """Which boundary ``pos`` (2,) breaks and by how far, or None when allowed.

        Parameters
        ----------
        pos : numpy.ndarray
            (2,) position (m).

        Returns
        -------
        tuple of (str, float) or None
            ``("area", metres outside)`` or ``("no_fly", metres inside the deepest
            zone or hole)`` (margin included), or None.
        """
        why = self.position_ok(pos)
        if why is None:
            return None
        if why == "outside the area" and self.area is not None:
            d = float(distance_to_polygon_boundary(pos, self.area))
            inside = bool(points_in_polygon(pos, self.area))
            return "area", self.margin + (-d if inside else d)
        return "no_fly", self._depths(pos)[1]

    def altitude_excess(self, z: float) -> float:
        """How far altitude ``z`` lies outside :attr:`altitude_band` (m; 0 inside).

        Parameters
        ----------
        z : float
            Altitude above home (m).

        Returns
        -------
        float
        """
        if self.altitude_band is None:
            return 0.0
        lo, hi = self.altitude_band
        return max(lo - z, z - hi, 0.0)

    # ------------------------------------------------------------------ the guard
    def check(self, x: np.ndarray, u: np.ndarray) -> str | None:
        """Why applying ``u`` at ``x`` breaks a limit, or None when it does not.

        The next state is the ZOH double integrator (2.29) x⁺ = A x + B u; checked are
        ‖u‖ ≤ a_max, ‖v⁺‖ ≤ v_max and :meth:`position_ok` of p⁺ — a p⁺ still outside
        the allowed set passes when it is nearer to it than p (the way back in).

        Parameters
        ----------
        x : numpy.ndarray
            (4,) state [x, y, vx, vy].
        u : numpy.ndarray
            (2,) acceleration (m/s²).

        Returns
        -------
        str or None
            The first broken limit, or None.
        """
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            return "control is not a finite 2-vector"
        a = float(np.hypot(u[0], u[1]))
        if a > self.max_accel * (1 + LIMIT_TOL):
            return f"|u| = {a:.6g} m/s² exceeds a_max = {self.max_accel:g}"
        A, B = self._AB
        nxt = A @ x + B @ u
        v = float(np.hypot(nxt[2], nxt[3]))
        if v > self.max_speed * (1 + LIMIT_TOL):
            return f"|v| = {v:.6g} m/s would exceed v_max = {self.max_speed:g}"
        why = self.position_ok(nxt[:2])
        if why is not None and self.position_ok(x[:2]) is not None:
            # Outside already (a start outside a navigation margin, a gust): a step that
            # comes back toward the allowed set — no deeper into any boundary, less deep
            # into one — is allowed, or the vehicle never returns.
            now, then = self._depth_vector(x[:2]), self._depth_vector(nxt[:2])
            if all(b <= a for a, b in zip(now, then, strict=True)) and then != now:
                return None
        return why

    def braking(self, x: np.ndarray) -> np.ndarray:
        """The fallback control: brake toward rest within a_max.

        Parameters
        ----------
        x : numpy.ndarray
            (4,) state.

        Returns
        -------
        numpy.ndarray
            (2,) acceleration.
        """
        return braking_control(x[2:], self.max_accel, self.sample_time)

    def braking_path(self, state: np.ndarray, a_hard: float) -> tuple[np.ndarray, np.ndarray]:
        """A timed stop like PX4's Hold: the ZOH path (2.29) from ``state`` to rest.

        Brakes along the velocity at a_max or, when that would stop outside the area or
        in a no-fly zone, at the gentlest of a few stronger decelerations up to
        ``a_hard`` (what the airframe can give, (2.27)) that stops inside; if none does
        (the vehicle is already out), at ``a_hard``.  Stronger braking than needed is
        worse, not safer: the harder the stop, the further the attitude loop's lag
        carries the vehicle past it.

        Parameters
        ----------
        state : numpy.ndarray
            (4,) state to brake from.
        a_hard : float
            Strongest deceleration to try (m/s²).

        Returns
        -------
        tuple of numpy.ndarray
            States (n, 4) and controls (n, 2); the last row is at rest, control zero.
        """
        A, B = double_integrator(self.sample_time)
        path: tuple[np.ndarray, np.ndarray] = (np.asarray(state, float)[None, :],
                                               np.zeros((1, 2)))
        for a in np.linspace(self.max_accel, max(a_hard, self.max_accel), 9):
            x = np.asarray(state, dtype=float)
            states, controls = [x], []
            while float(np.hypot(x[2], x[3])) > 1e-9 and len(states) < 10_000:
                u = braking_control(x[2:], float(a), self.sample_time)
                x = A @ x + B @ u
                states.append(x)
                controls.append(u)
            controls.append(np.zeros(2))
            path = (np.array(states), np.array(controls))
            if all(self.position_ok(p[:2]) is None for p in states[1:]):
                break
        return path

    # ------------------------------------------------------------------ planner starts
    def feasible_start(self, est: np.ndarray, counts: StartAdjustments | None = None
                       ) -> np.ndarray:
        """The start nearest to ``est`` from which the MPC's hard constraints are feasible.

        The MPC (2.28) assumes its start is one of its own predictions; a measured state
        is not.  A speed above v_max is scaled to v_max (1 − 1e-6); a position outside
        the planner's area bound is projected back ``START_MARGIN`` inside it; a normal
        velocity v_n toward an edge at distance d is reduced to √(2 a_max d) when it is
        certainly infeasible, v_n²/(2 a_max) > d + a_max Ts²/8 (braking peaks between
        samples by at most a_max Ts²/8, so a state of the MPC's own plan is never
        changed); a position inside a no-fly circle is pushed out radially; a position
        outside a non-convex area, or inside a hole or a no-fly polygon, is moved to the
        nearest boundary point and ``START_MARGIN`` (plus the margin) beyond it.

        Parameters
        ----------
        est : numpy.ndarray
            (4,) estimated state.
        counts : StartAdjustments, optional
            Incremented for each kind of change made.

        Returns
        -------
        numpy.ndarray
            (4,) the start to plan from.
        """
        seen = np.array(est, dtype=float)
        speed = float(np.hypot(seen[2], seen[3]))
        if speed > self.max_speed:
            seen[2:] *= self.max_speed * (1.0 - 1e-6) / speed
            if counts is not None:
                counts.speed_clips += 1
        if self._into_area(seen) and counts is not None:
            counts.area_clips += 1
        return seen

    def _into_area(self, x: np.ndarray) -> bool:
        moved = False
        bounds = self.planner_halfplanes()
        if bounds is not None:
            normals, bound = bounds
            if np.any(normals @ x[:2] > bound):  # outside what the MPC allows
                target = bound - START_MARGIN
                for _ in range(8):  # alternating projections onto the violated edges
                    excess = normals @ x[:2] - target
                    if np.all(excess <= 0.0):
                        break
                    k = int(np.argmax(excess))
                    x[:2] -= excess[k] * normals[k]
                moved = True
            a, tol = self.max_accel, self.max_accel * self.sample_time**2 / 8.0
            for n, b in zip(normals, bound, strict=True):
                vn = float(n @ x[2:])
                d = max(float(b - n @ x[:2]), 0.0)
                if vn > 0.0 and vn * vn / (2.0 * a) > d + tol:
                    x[2:] -= (vn - math.sqrt(2.0 * a * (1.0 - 1e-6) * d)) * n
                    moved = True
        moved |= self._off_boundaries(x)
        for cx, cy, r in self.no_fly_circles:
            r = r + self.margin
            dx, dy = x[0] - cx, x[1] - cy
            dist = math.hypot(dx, dy)
            if dist < r + START_MARGIN and dist > 0.0:
                x[0] = cx + dx * (r + START_MARGIN) / dist
                x[1] = cy + dy * (r + START_MARGIN) / dist
                moved = True
        return moved

    def _off_boundaries(self, x: np.ndarray) -> bool:
        """Move x[:2] into a non-convex area and out of every hole and no-fly polygon
        (nearest boundary point, then the margin plus ``START_MARGIN`` beyond it)."""
        moved = False
        room = self.margin + PLANNER_MARGIN + START_MARGIN
        if self.area is not None and self._convex is None and not self.inside_area(x[:2]):
            q = nearest_boundary_point(x[:2], self.area)
            d = x[:2] - q
            dist = float(np.hypot(d[0], d[1]))
            if dist > 0.0:
                inward = -d / dist if not bool(points_in_polygon(x[:2], self.area)) \
                    else d / dist
                x[:2] = q + room * inward
                moved = True
        for _, poly in self.obstacles():
            p = x[:2]
            inside = bool(points_in_polygon(p, poly))
            if not inside and float(distance_to_polygon_boundary(p, poly)) >= self.margin \
                    + PLANNER_MARGIN:
                continue
            q = nearest_boundary_point(p, poly)
            d = p - q
            dist = float(np.hypot(d[0], d[1]))
            if dist <= 0.0:
                continue
            outward = -d / dist if inside else d / dist
            x[:2] = q + room * outward
            moved = True
        return moved
