"""The coverage MPC that follows a route across the whole map (planner ``mpc``).

The receding-horizon NLP is the extended coverage MPC's (:mod:`.coverage_mpc`,
docs/formulation.md), unchanged; what changes is what its beyond-horizon terms see. A
:class:`~uavmission.planners.route.RoutePlanner` splits the map into regions and picks the
visiting order and the density level each region is covered to that maximise the
modelled area under H(t) over the remaining mission. Then:

* the field reward (b) and the attractor (c) see only the uncovered mass of the current
  region (weight 1) and of the next one (weight ``route.next_weight``), so the plan
  finishes the region it is in and leaves it toward the next, rather than being pulled
  back and forth between regions by whichever has more smoothed mass nearby;
* the attractor's gate compares the plan's gain with the current region's mass only;
* the current region is left when its cells of density ≥ c are covered to within
  ``route.done_fraction`` of their mass; the route is re-planned then, every
  ``route.replan_period`` seconds, and when the time spent in the region exceeds the
  route's estimate by half (the covered mass departs from the model). A re-planned order
  that starts elsewhere replaces the current region only if it is worth
  ``route.switch_gain`` more than the best order that finishes it first (hysteresis);
* with ``route.revisit: false`` a region left as done is closed: later routes do not come
  back to it (unless nothing else is left);
* with ``route.sweep: spiral``, inside a region that is one component of spread ≥ r/2 the
  plan follows an outward spiral from the component's mean (:mod:`.sweep`), timed within
  v_max and a_max, through the NLP's per-stage reference term; the region is done when
  the spiral ends (at the Mahalanobis radius where the density falls to the route's level).
"""

from __future__ import annotations

import math
import time

import numpy as np

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.planners._mpc_field import UncoveredField, union_gain
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.coverage_mpc import CoverageMPC
from uavmission.planners.route import Route, RoutePlanner
from uavmission.planners.sweep import LATERAL_FRACTION, SweepPath, spiral_sweep

# A spiral is flown in a component whose largest σ is at least this many footprint radii
# (a narrower peak is covered by one pass through it).
SWEEP_MIN_SIGMA = 0.5
# Mahalanobis radii a spiral ends within (the route's level sets it in between).
SWEEP_END = (1.0, 3.0)


def region_extent(settings: PlannerSettings, problem: CoverageProblem) -> float:
    """Largest span of a region's component means (m): ``route.region_extent`` horizon
    lengths v_max N Ts (infinite when 0: never split)."""
    if settings.route.region_extent <= 0.0:
        return math.inf
    return float(settings.route.region_extent * problem.max_speed * settings.horizon
                 * problem.sample_time)


class RouteField(UncoveredField):
    """The uncovered-mass field with a weight per region (applied before smoothing)."""

    def __init__(self, grid: CoverageGrid, mixture, sigma: float, n_bumps: int,
                 bin_region: np.ndarray, n_regions: int) -> None:
        super().__init__(grid, mixture, sigma, n_bumps)
        self.bin_region = bin_region
        self.region_weight = np.ones(n_regions)
        self.current: int | None = None
        self.aim: np.ndarray | None = None  # set by the planner: where to pull
        self._shape = (len(self._row_starts), len(self._col_starts))

    def refresh(self, grid: CoverageGrid) -> None:
        rem = grid.remaining()
        rows = np.add.reduceat(rem, self._row_starts, axis=0)
        coarse = np.add.reduceat(rows, self._col_starts, axis=1)
        coarse = coarse * self.region_weight[self.bin_region].reshape(self._shape)
        self.masses = coarse.ravel()
        self.smoothed = (self._ky @ coarse @ self._kx.T).ravel()
        peak = float(np.max(self.smoothed)) if self.smoothed.size else 0.0
        self.scale = 1.0 / peak if peak > 0.0 else 0.0

    def target(self, position: np.ndarray, distance_scale: float) -> np.ndarray | None:
        if self.current is None:
            return super().target(position, distance_scale)
        if self.aim is not None:
            return self.aim.copy()
        sel = self.bin_region == self.current
        if not np.any(self.masses[sel] > 0):
            return super().target(position, distance_scale)
        # The smoothed peak inside the current region (the centroid of a ring of uncovered
        # mass is its covered middle).
        idx = np.flatnonzero(sel)[np.argmax(self.smoothed[sel])]
        return self.centres[idx].copy()


class RouteMPC(CoverageMPC):
    """Coverage MPC whose field and attractor follow a whole-map route (module docs)."""

    name = "mpc"
    region_labels: np.ndarray | None = None  # a fleet's common regions (planners/fleet.py)

    def __init__(self, settings: PlannerSettings | None = None,
                 forced_order: list[int] | None = None) -> None:
        super().__init__(settings)
        # Offline search: fly a given order of regions (no re-ordering, levels re-planned).
        self.forced_order = forced_order

    def reset(self, problem: CoverageProblem) -> None:
        self._hist: list[float] = []
        self._pos = np.asarray(problem.start, float)[:2]
        super().reset(problem)
        self.router: RoutePlanner | None = None
        self.route: Route | None = None
        self.current: int | None = None
        self.route_plans = 0
        if not self.extended:
            return
        assert self.grid is not None and self.field is not None
        rs = self.settings.route
        self.router = RoutePlanner(self.grid, problem.mixture, problem.max_speed,
                                   problem.max_accel, efficiency=rs.sweep_efficiency,
                                   exact_regions=rs.exact_regions,
                                   max_extent=region_extent(self.settings, problem),
                                   comp_region=self.region_labels)
        comp_region = self.router.comp_region
        old = self.field
        self.field = RouteField(self.grid, problem.mixture, old.sigma, old.n_bumps,
                                comp_region[old.labels], self.router.n_regions)
        self._shadow = self.grid.copy()
        self._shadow.covered = self.grid.covered  # shared: the shadow only masks the mass
        self._region_mask = self.router.labels
        self._next_plan_k = 0
        self._entered_k = 0
        self._region_since_k = 0
        self._entry_left: list[float] = []
        self._arrive_k = 0
        self._forced_left = list(self.forced_order) if self.forced_order is not None else None
        self._sweep: SweepPath | None = None
        self._sweep_region: int | None = None
        self._sweep_s = 0.0
        self._sweep_peak = 0.0
        self._sweep_done = False
        self._ref: np.ndarray | None = None
        self.sweeps = 0

    # ------------------------------------------------------------------ route
    def _plan_route(self, x: np.ndarray, free: bool = True) -> None:
        assert self.router is not None and self.problem is not None
        rs = self.settings.route
        left = self.problem.duration - self.k * self.Ts
        self.route_plans += 1
        self._next_plan_k = self.k + max(1, int(round(rs.replan_period / self.Ts)))
        if self._forced_left is not None:
            route = self.router.plan(x[:2], left, fixed=self._forced_left)
        elif free:
            # Re-planned because the current region is done (or late): the route goes on
            # to another region first, the finished one may come back later in the order.
            route = self.router.plan(x[:2], left, not_first=self.current)
        else:
            # A periodic re-plan keeps the current region first (it is left when done, or
            # when its sweep runs late): it re-orders the rest and re-chooses the level.
            route = self.router.plan(x[:2], left, first=self.current)
        self.route = route
        self._entered_k = self.k
        new = None if route is None else route.order[0]
        if new != self.current and new is not None:
            self._region_since_k = self.k
            # What the region had left at each level when the route turned to it: it is
            # done when most of that is covered.
            self._entry_left = [self.router.remaining_mass(new, c) for c in self.router.levels]
            # When the route expects to be there (the rate rule waits for it).
            self._arrive_k = self.k + int(round(route.start.get(new, 0.0) / self.Ts))
        self._set_current(new)

    def _set_current(self, region: int | None) -> None:
        assert self.field is not None and isinstance(self.field, RouteField)
        if region != self._sweep_region:
            self._sweep, self._sweep_region, self._ref = None, None, None
            self._sweep_done = False
        self.current = region
        self.field.current = region
        w = self.field.region_weight
        if region is None or self.route is None:
            w[:] = 1.0
            self._shadow.mass = self.grid.mass
            return
        w[:] = 0.0
        w[region] = 1.0
        order = self.route.order
        if len(order) > 1:
            w[order[1]] = self.settings.route.next_weight
        self._shadow.mass = np.where(self._region_mask == region, self.grid.mass, 0.0)
        self._aim()

    def _aim(self) -> None:
        """Aim the attractor (and a fresh first guess) at the current region's densest
        uncovered cell: on a narrow peak a coarse bin's centre can be a metre off, and
        in a partly covered region it lies on the inner edge of what is left."""
        assert self.router is not None and isinstance(self.field, RouteField)
        tgt = None if self.current is None else self.router.densest_uncovered(
            self.current, self._pos, self._dist_scale)
        self.field.aim = tgt
        if tgt is not None:
            self._h_argmax = tgt

    def _update_route(self, x: np.ndarray) -> None:
        if self.router is None:
            return
        rs = self.settings.route
        if self.route is None:
            if self.k >= self._next_plan_k:
                self._plan_route(x)
            return
        cur = self.current
        assert cur is not None
        level = self.route.level
        # At least a second in a region before it counts as done: a re-chosen level can
        # make a region look finished at once, and the route must not flicker.
        dwell = (self.k - self._region_since_k) * self.Ts >= 1.0
        self._update_sweep(x)
        if self._sweep is not None:
            done = self._sweep_done
        elif rs.leave == "level":
            done = dwell and self.router.remaining_mass(cur, level) <= rs.done_fraction * \
                self._entry_left[self.route.level_index]
        else:
            done = dwell and self._rate_says_leave(x)
        late = (self.k - self._entered_k) * self.Ts > 1.5 * (
            self.route.start.get(cur, 0.0) + self.route.sweep.get(cur, 0.0)) + 1.0
        self._aim()
        if done and self._forced_left is not None and cur in self._forced_left:
            self._forced_left.remove(cur)
        if done and not rs.revisit:
            self.router.closed = self.router.closed | {cur}
        if done and self._sweep is not None:
            # The spiral is flown: a later visit (the route may come back) starts afresh.
            self._sweep, self._sweep_region, self._ref = None, None, None
            self._sweep_done = False
        if done or late:
            self._plan_route(x)
            if self.route is None and self.router.closed:
                # Nothing open is left: the closed regions' remainders are next.
                self.router.closed = frozenset()
                self._plan_route(x)
        elif self.k >= self._next_plan_k:
            self._plan_route(x, free=False)

    # ------------------------------------------------------------------ sweep
    def _sweep_component(self) -> int | None:
        """The current region's component when the region is that one component and its
        largest σ is at least ``SWEEP_MIN_SIGMA`` r; else None."""
        if self.current is None or self.router is None or self.problem is None:
            return None
        comps = np.flatnonzero(self.router.comp_region == self.current)
        if len(comps) != 1:
            return None
        cov = self.problem.mixture.covs[comps[0]]
        if math.sqrt(float(np.max(np.linalg.eigvalsh(cov)))) < \
                SWEEP_MIN_SIGMA * self.problem.radius:
            return None
        return int(comps[0])

    def _update_sweep(self, x: np.ndarray) -> None:
        """Start the current component's spiral once the vehicle is within braking distance
        (to the first lane's speed) of its mean; then advance along it and set the
        per-stage reference (the points the spiral reaches 1..N samples on)."""
        rs = self.settings.route
        p = self.problem
        if rs.sweep == "none" or p is None or self.route is None:
            return
        if self._sweep is None:
            comp = self._sweep_component()
            if comp is None:
                return
            mean = p.mixture.means[comp]
            speed = float(np.hypot(x[2], x[3]))
            ring = 0.5 * rs.sweep_spacing * p.radius  # the first lane's radius (≈)
            a_t = math.sqrt(1.0 - LATERAL_FRACTION**2) * p.max_accel
            v1 = math.sqrt(LATERAL_FRACTION * p.max_accel * ring)
            start = max(p.radius, max(speed**2 - v1**2, 0.0) / (2.0 * a_t) + ring)
            dist = float(np.hypot(*(x[:2] - mean)))
            if dist > start:
                return
            cov = p.mixture.covs[comp]
            peak = float(p.mixture.weights[comp]) / (2.0 * math.pi *
                                                     math.sqrt(np.linalg.det(cov)))
            ratio = peak / max(self.route.level, 1e-300)
            m_end = math.sqrt(2.0 * math.log(max(ratio, 1.0)))
            m_end = min(max(m_end, SWEEP_END[0]), SWEEP_END[1])
            far = dist > ring
            self._sweep = spiral_sweep(mean, cov, rs.sweep_spacing * p.radius, m_end,
                                       mean - x[:2] if far else x[2:], p.max_speed,
                                       p.max_accel, v_start=speed,
                                       approach_from=x[:2] if far else None)
            self._sweep_region = self.current
            self._sweep_s = 0.0
            self._sweep_peak = peak
            self.sweeps += 1
        path = self._sweep
        self._sweep_s = path.progress(x[:2], self._sweep_s, 2.0 * p.radius)
        t_s = path.time_at(self._sweep_s)
        self._ref = np.array([path.at_time(t_s + (j + 1) * self.Ts) for j in range(self.N)])
        self._sweep_done = t_s >= path.duration - 3.0 * self.Ts

    def _rate_says_leave(self, x: np.ndarray) -> bool:
        """Marginal value rule on measured rates: leave when the mass gained over the
        last ``route.rate_window`` seconds, per second, falls below the best rate of
        going to another region and sweeping it (the model's G / (travel + τ)); checked
        every 5 samples."""
        rs = self.settings.route
        assert self.router is not None and self.problem is not None and self.grid is not None
        w = max(1, int(round(rs.rate_window / self.Ts)))
        if self.k - max(self._region_since_k, self._arrive_k) < w or self.k % 5:
            return False
        hist = self._hist
        now = (hist[-1] - hist[-1 - w]) / (w * self.Ts) if len(hist) > w else np.inf
        left = self.problem.duration - self.k * self.Ts
        rates = self.router.best_rates(x[:2], left)
        other = max((v for r, v in rates.items() if r != self.current), default=0.0)
        return bool(now < rs.leave_ratio * other)

    def observe(self, state: np.ndarray) -> None:
        super().observe(state)
        if self.grid is not None:
            self._hist.append(self.grid.covered_mass)

    # ------------------------------------------------------------------ per sample
    def step(self, state: np.ndarray) -> StepResult:
        x = np.asarray(state, float).reshape(4)
        self.observe(x)
        self._pos = x[:2]
        t0 = time.perf_counter()
        self._update_route(x)
        guess = self._guess(x)
        params, extras = self._parameters(x, guess)
        self.last_params = params
        result = self._solve(x, guess, params)
        result.solve_time_s = time.perf_counter() - t0
        result.extras.update(extras)
        result.extras["route_region"] = float(-1 if self.current is None else self.current)
        self.solves += 1
        return result

    def _parameters(self, x: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, dict]:
        p, extras = super()._parameters(x, guess)
        if self._ref is not None and not self._sweep_done:
            # Follow the spiral: the reference replaces the attractor, weighted against the
            # stage gains (N stages of at most h/h_max) at the component's peak density.
            lay = self.layout
            p[lay.p_att_w] = 0.0
            p[lay.p_ref_xy] = self._ref.ravel()
            p[lay.p_ref_w] = (self.settings.route.sweep_weight * self.N * self._sweep_peak
                              / self.spec.h_max)
            extras["sweep"] = 1.0
            return p, extras
        if self.route is not None and self.current is not None:
            # In transit the pull must beat the local gain of what is left behind, whose
            # density is below the route's level c: the gain term sums N stages of
            # ĥ ≤ c / h_max, the pull is a mean over the stages, hence N c / h_max.
            # Left behind may also be mass above c that the route leaves for later: the
            # pull is scaled by the densest uncovered cell the horizon can reach outside
            # the current region when that is denser.
            lay = self.layout
            gate = float(extras.get("attractor", 0.0))
            if gate > 0.0:
                dens = max(self.route.level, self._local_density(x))
                pull = self.settings.route.pull * gate * self.N * dens / self.spec.h_max
                p[lay.p_att_w] = max(float(p[lay.p_att_w][0]), pull)
        return p, extras

    def _local_density(self, x: np.ndarray) -> float:
        """Largest uncovered density (mass / m²) outside the current region within the
        horizon's reach of the position."""
        g = self.grid
        assert g is not None and self.problem is not None
        reach = self.problem.max_speed * self.N * self.Ts + g.radius
        ny, nx = g.shape
        h = int(np.ceil(reach / g.cell_size))
        i = int((x[0] - g.bounds[0]) // g.cell_size)
        j = int((x[1] - g.bounds[1]) // g.cell_size)
        rows = slice(max(j - h, 0), min(j + h + 1, ny))
        cols = slice(max(i - h, 0), min(i + h + 1, nx))
        if rows.start >= rows.stop or cols.start >= cols.stop:
            return 0.0
        m = g.mass[rows, cols]
        keep = ~g.covered[rows, cols] & (self._region_mask[rows, cols] != self.current)
        return float(np.max(m, initial=0.0, where=keep)) / g.cell_size**2

    def _plan_gain(self, positions: np.ndarray) -> float:
        assert self.field is not None
        peak = self.field.peak_density()
        if peak <= 0.0:
            return 0.0
        return union_gain(self._shadow, positions) / (peak * self._pass_area)


__all__ = ["RouteField", "RouteMPC", "UncoveredField"]
