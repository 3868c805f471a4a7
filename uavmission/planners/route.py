"""Route planning across the whole map: regions, their sweep curves and the visiting order.

The map's components are grouped into regions (components whose 2σ ellipses, widened by
the footprint, touch belong to one region: a line or a ring of components is swept as one).
Every cell of the metric grid belongs to the region of its heaviest component.

A region's coverage curve is modelled as an ideal sweep: flying at an effective speed
v_e = ``efficiency``·v_max, the footprint covers fresh ground at 2 r v_e per second, and
the best a sweep can do is take the region's uncovered cells in decreasing density (its
top level sets, as for the bound in :mod:`uavmission.core.bound`):

    G_i(τ) = M_i(2 r v_e τ),   M_i(A) = uncovered mass of region i's densest area A.

A route visits regions in an order, covering each down to a common density level c (so
the marginal rate of gain, 2 r v_e c, is the same when every region is left: the marginal
value rule), travelling between regions at the straight-line minimum time. Its value is
the area under the modelled H(t) over the remaining mission,

    V = Σ_i [ ∫₀^{min(τ_i, T−s_i)} G_i(u) du + G_i(τ_i) · max(0, T − s_i − τ_i) ],

s_i the time region i's sweep starts. The order and c maximising V are chosen: every
order for up to ``exact_regions`` regions (vectorised over the permutations), else a
nearest-rate construction improved by insertion and swap moves until none helps.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import pdist

from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture


def travel_time(distance: np.ndarray, max_speed: float, max_accel: float) -> np.ndarray:
    """Rest-to-rest minimum time over a straight ``distance``: 2 √(d/a) or d/v + v/a."""
    d = np.maximum(np.asarray(distance, float), 0.0)
    reach = max_speed * max_speed / max_accel
    return np.where(d < reach, 2.0 * np.sqrt(d / max_accel), d / max_speed + max_speed / max_accel)


def component_regions(mixture: GaussianMixture, radius: float, n_sigma: float = 2.0,
                      max_extent: float = math.inf) -> np.ndarray:
    """Region label of each component: connected groups of components whose n_sigma
    ellipses (their largest axis, as a circle) widened by r overlap; a group whose means
    span more than ``max_extent`` (m) is split by complete-linkage clustering of its means
    at that distance (a ring or a line becomes arcs or segments, whose order matters)."""
    label = _connected_groups(mixture, radius, n_sigma)
    if math.isfinite(max_extent) and max_extent > 0:
        out = np.empty_like(label)
        nxt = 0
        for g in np.unique(label):
            idx = np.flatnonzero(label == g)
            pts = mixture.means[idx]
            if len(idx) > 1 and float(np.max(pdist(pts))) > max_extent:
                sub = fcluster(linkage(pts, "complete"), t=max_extent, criterion="distance")
                _, sub = np.unique(sub, return_inverse=True)
            else:
                sub = np.zeros(len(idx), dtype=np.int64)
            out[idx] = nxt + sub
            nxt += int(sub.max()) + 1
        label = out
    return label


def _connected_groups(mixture: GaussianMixture, radius: float, n_sigma: float) -> np.ndarray:
    m = mixture.n_components
    spread = n_sigma * np.sqrt(np.max(np.linalg.eigvalsh(mixture.covs), axis=1)) + radius
    d = np.linalg.norm(mixture.means[:, None, :] - mixture.means[None, :, :], axis=-1)
    touch = d <= spread[:, None] + spread[None, :]
    label = np.arange(m)
    for i in range(m):  # union-find by relabelling (m is small)
        for j in range(i + 1, m):
            if touch[i, j] and label[i] != label[j]:
                label[label == label[j]] = label[i]
    _, out = np.unique(label, return_inverse=True)
    return out


@dataclass
class Route:
    """A planned visiting order."""

    order: list[int]  # region indices, first = the one to cover now
    level: float  # density level c each region is covered down to (mass / m²)
    value: float  # modelled area under H(t) over the remaining time (mass · s)
    sweep: dict[int, float]  # modelled sweep time of each region in the order (s)
    start: dict[int, float]  # modelled start time of each region's sweep (s from now)
    gain: dict[int, float]  # modelled mass gained in each region
    level_index: int = 0  # index of ``level`` in ``RoutePlanner.levels``


class RoutePlanner:
    """Regions of a map on a coverage grid, and the best order to sweep them."""

    def __init__(self, grid: CoverageGrid, mixture: GaussianMixture, max_speed: float,
                 max_accel: float, efficiency: float = 0.6, exact_regions: int = 7,
                 levels: int = 8, min_share: float = 0.005, dt: float = 0.25,
                 max_extent: float = math.inf, comp_region: np.ndarray | None = None) -> None:
        self.grid = grid
        self.max_speed = float(max_speed)
        self.max_accel = float(max_accel)
        self.rate = 2.0 * grid.radius * efficiency * max_speed  # fresh area per second
        self.exact_regions = int(exact_regions)
        self.n_levels = int(levels)
        self.min_share = float(min_share)
        self.dt = float(dt)
        if comp_region is None:  # a fleet gives every vehicle the same regions
            comp_region = component_regions(mixture, grid.radius, max_extent=max_extent)
        self.comp_region = comp_region
        self.n_regions = int(comp_region.max()) + 1
        # Cell labels: the region of the component with the largest weighted density at
        # the cell centre (chunks of rows keep the temporary array small).
        ny, nx = grid.shape
        labels = np.empty((ny, nx), dtype=np.int64)
        gx = grid.xs
        for j0 in range(0, ny, 64):
            ys = grid.ys[j0 : j0 + 64]
            pts = np.stack(np.meshgrid(gx, ys), axis=-1).reshape(-1, 2)
            labels[j0 : j0 + len(ys)] = comp_region[
                np.argmax(mixture.component_pdfs(pts), axis=1)].reshape(len(ys), nx)
        flat_mass = grid.mass.ravel()
        cell_area = grid.cell_size**2
        keep = flat_mass > 1e-12 * max(float(flat_mass.max()), 1e-300)
        self.cells: list[np.ndarray] = []  # flat indices per region, densest first
        self.cell_mass: list[np.ndarray] = []
        self.cell_xy: list[np.ndarray] = []
        flat_labels = labels.ravel()
        for i in range(self.n_regions):
            idx = np.flatnonzero((flat_labels == i) & keep)
            idx = idx[np.argsort(-flat_mass[idx], kind="stable")]
            self.cells.append(idx)
            self.cell_mass.append(flat_mass[idx])
            jj, ii = np.divmod(idx, nx)
            self.cell_xy.append(np.stack([grid.xs[ii], grid.ys[jj]], axis=1))
        self.cell_area = cell_area
        self.labels = labels
        self.total = float(np.sum(flat_mass))
        self.density_max = float(flat_mass.max()) / cell_area if flat_mass.size else 0.0
        # Candidate levels: geometric between half the densest cell and 1e-3 of it.
        self.levels = self.density_max * np.geomspace(0.5, 1e-3, self.n_levels)
        # Regions a route may visit (None: all); a fleet assigns each vehicle its own.
        self.allowed: frozenset[int] | None = None
        # Regions finished and left for good (the route does not come back to them).
        self.closed: frozenset[int] = frozenset()

    # ------------------------------------------------------------------ state of regions
    def uncovered(self, region: int) -> np.ndarray:
        """Boolean mask (densest first) of region's cells not yet covered."""
        return ~self.grid.covered.ravel()[self.cells[region]]

    def remaining_mass(self, region: int, level: float = 0.0) -> float:
        """Uncovered mass of the region's cells of density ≥ ``level``."""
        m = self.cell_mass[region]
        n = int(np.searchsorted(-m, -level * self.cell_area, side="right")) if level > 0 \
            else len(m)
        return float(np.sum(m[:n][self.uncovered(region)[:n]]))

    def _curves(self, t_grid: np.ndarray, levels: np.ndarray):
        """Per active region: G(t_grid), its running integral, the sweep time to each
        level, the entry point (densest uncovered cells' centroid) and its radius."""
        active, G, IG, tau, centre, size = [], [], [], [], [], []
        for i in range(self.n_regions):
            if self.allowed is not None and i not in self.allowed:
                continue
            if i in self.closed:
                continue
            unc = self.uncovered(i)
            m = np.where(unc, self.cell_mass[i], 0.0)
            left = float(m.sum())
            if left <= self.min_share * self.total:
                continue
            area = np.cumsum(unc) * self.cell_area
            mass = np.cumsum(m)
            g = np.interp(self.rate * t_grid, np.concatenate([[0.0], area]),
                          np.concatenate([[0.0], mass]))
            ig = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(t_grid))])
            # Sweep time to level c: the uncovered area of density ≥ c over the rate.
            dens = self.cell_mass[i] / self.cell_area
            n_at = np.searchsorted(-dens, -levels, side="right")
            a_at = np.concatenate([[0.0], area])[n_at]
            w = unc.astype(float) * m
            top = w[: max(1, min(len(w), int(np.searchsorted(-dens, -0.5 * dens[0]))
                                 + 1))]
            xy = self.cell_xy[i][: len(top)]
            c = top @ xy / top.sum() if top.sum() > 0 else m @ self.cell_xy[i] / left
            active.append(i)
            G.append(g)
            IG.append(ig)
            tau.append(a_at / self.rate)
            centre.append(c)
            size.append(math.sqrt(max(a_at[-1], 0.0) / math.pi))
        return active, G, IG, tau, centre, size

    # ------------------------------------------------------------------ planning
    def densest_uncovered(self, region: int, position: np.ndarray | None = None,
                          distance_scale: float = math.inf) -> np.ndarray | None:
        """Centre of the region's uncovered cell of highest density discounted by its
        distance from ``position``, density / (1 + d / distance_scale) (the densest one
        without a position); None when all are covered."""
        unc = self.uncovered(region)
        if not unc.any():
            return None
        if position is None or not math.isfinite(distance_scale):
            return self.cell_xy[region][int(np.argmax(unc))].copy()
        xy = self.cell_xy[region]
        d = np.hypot(xy[:, 0] - position[0], xy[:, 1] - position[1])
        score = np.where(unc, self.cell_mass[region] / (1.0 + d / distance_scale), -1.0)
        return xy[int(np.argmax(score))].copy()

    def level_mass(self, region: int, level: float) -> float:
        """Map mass (covered or not) of the region's cells of density ≥ ``level``."""
        m = self.cell_mass[region]
        n = int(np.searchsorted(-m, -level * self.cell_area, side="right"))
        return float(np.sum(m[:n]))

    def plan(self, position: np.ndarray, time_left: float, first: int | None = None,
             fixed: list[int] | None = None, not_first: int | None = None) -> Route | None:
        """Best order and level for the remaining ``time_left`` seconds from
        ``position``; None when no region has mass left worth a visit.

        Parameters
        ----------
        position : array
            Current position (2,) or state (4,).
        time_left : float
            Remaining mission time (s).
        first : int, optional
            Only orders that start with this region (if it has mass left).
        fixed : list of int, optional
            Visit the regions in this order (those with mass left, the others after it in
            the best order); only the level is chosen.
        not_first : int, optional
            Only orders that do not start with this region (the one just finished),
            unless it is the only one left.

        Returns
        -------
        Route or None
        """
        T = max(float(time_left), self.dt)
        t_grid = np.arange(0.0, T + self.dt, self.dt)
        # Candidate levels: geometric between the densest cell and 1e-3 of it.
        levels = self.levels
        active, G, IG, tau, centre, size = self._curves(t_grid, levels)
        n = len(active)
        if n == 0:
            return None
        G = np.array(G)  # (n, len(t))
        IG = np.array(IG)
        tau = np.array(tau)  # (n, L)
        t0, tij = self._travel(centre, size, position)
        best: tuple[float, list[int], int] | None = None
        for li in range(len(levels)):
            tl = tau[:, li]
            if fixed is not None:
                head = [active.index(r) for r in fixed if r in active]
                rest = [k for k in range(n) if k not in head]
                orders = np.array([head + list(p) for p in itertools.permutations(rest)]
                                  if len(rest) <= self.exact_regions else [head + rest],
                                  dtype=np.int64)
                vals = self._values(orders, tl, t0, tij, G, IG, T)
                k = int(np.argmax(vals))
                cand = (float(vals[k]), orders[k].tolist(), li)
            elif n <= self.exact_regions:
                orders = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
                if first is not None and first in active:
                    orders = orders[orders[:, 0] == active.index(first)]
                elif not_first is not None and not_first in active and n > 1:
                    orders = orders[orders[:, 0] != active.index(not_first)]
                vals = self._values(orders, tl, t0, tij, G, IG, T)
                k = int(np.argmax(vals))
                cand = (float(vals[k]), orders[k].tolist(), li)
            elif li % 2 == 0:  # the heuristic on every other level: it costs more
                head = active.index(first) if first is not None and first in active else None
                cand = self._heuristic(tl, t0, tij, G, IG, T, li, head)
                if not_first is not None and not_first in active and n > 1 \
                        and cand[1][0] == active.index(not_first):
                    o = cand[1][1:2] + cand[1][:1] + cand[1][2:]
                    cand = (float(self._values(np.array([o]), tl, t0, tij, G, IG, T)[0]),
                            o, li)
            else:
                continue
            if best is None or cand[0] > best[0]:
                best = cand
        assert best is not None
        value, order, li = best
        tl = tau[:, li]
        # Regions with nothing above the level are not visited at it.
        order = [k for k in order if tl[k] > 0.0]
        if not order:
            return None
        starts, s = {}, 0.0
        prev = -1
        sweep, gain = {}, {}
        for k in order:
            s += t0[k] if prev < 0 else tij[prev, k]
            starts[active[k]] = s
            sweep[active[k]] = float(tl[k])
            gain[active[k]] = float(np.interp(min(tl[k], max(T - s, 0.0)), t_grid, G[k]))
            s += tl[k]
            prev = k
        return Route([active[k] for k in order], float(levels[li]), value, sweep, starts, gain,
                     li)

    def value(self, position: np.ndarray, time_left: float, level_index: int,
              exact: int = 5) -> float:
        """Modelled area under H(t) (mass · s) of the remaining ``time_left`` seconds
        from ``position`` at one level: a cheap :meth:`plan` for valuing many end points
        (every order for up to ``exact`` regions, else the heuristic's construction
        without its improving moves).

        Parameters
        ----------
        position : array
            Position (2,) or state (4,).
        time_left : float
            Remaining mission time (s).
        level_index : int
            Index into :attr:`levels` of the level the regions are swept to.
        exact : int
            Largest region count whose orders are all tried.

        Returns
        -------
        float
            The best order's value (0 when no region has mass left).
        """
        T = max(float(time_left), self.dt)
        t_grid = np.arange(0.0, T + self.dt, self.dt)
        li = min(max(int(level_index), 0), len(self.levels) - 1)
        # The lowest level too: a region's size (its travel offsets) is measured there.
        active, G, IG, tau, centre, size = self._curves(t_grid, self.levels[[li, -1]])
        n = len(active)
        if n == 0:
            return 0.0
        G, IG, tl = np.array(G), np.array(IG), np.array(tau)[:, 0]
        t0, tij = self._travel(centre, size, position)
        if n <= exact:
            orders = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
            return float(np.max(self._values(orders, tl, t0, tij, G, IG, T)))
        return self._heuristic(tl, t0, tij, G, IG, T, li, rounds=0)[0]

    def best_rates(self, position: np.ndarray, time_left: float) -> dict[int, float]:
        """Best average rate of gain (mass / s) of going to each region from
        ``position`` and sweeping it: max over τ of G_i(τ) / (t_travel,i + τ).

        Parameters
        ----------
        position : array
            Position (2,) or state (4,).
        time_left : float
            Remaining mission time (s); τ + travel is kept within it.

        Returns
        -------
        dict
            Region index → rate, for every region with mass left.
        """
        T = max(float(time_left), self.dt)
        t_grid = np.arange(self.dt, T + self.dt, self.dt)
        active, G, _, _, centre, size = self._curves(t_grid, self.levels[:1])
        if not active:
            return {}
        t0, _ = self._travel(centre, size, position)
        total = t0[:, None] + t_grid[None, :]
        rate = np.where(total <= T, np.array(G) / total, 0.0)
        return {r: float(v) for r, v in zip(active, rate.max(axis=1), strict=True)}

    def best_orders(self, position: np.ndarray, time_left: float, count: int
                    ) -> list[list[int]]:
        """Up to ``count`` distinct visiting orders, best modelled value first (every
        order for up to ``exact_regions`` regions, else the heuristic's one).

        Parameters
        ----------
        position : array
            Start position (2,) or state (4,).
        time_left : float
            Remaining mission time (s).
        count : int
            How many orders.

        Returns
        -------
        list of list of int
            Region indices in visiting order.
        """
        T = max(float(time_left), self.dt)
        t_grid = np.arange(0.0, T + self.dt, self.dt)
        levels = self.density_max * np.geomspace(0.5, 1e-3, self.n_levels)
        active, G, IG, tau, centre, size = self._curves(t_grid, levels)
        n = len(active)
        if n == 0:
            return []
        if n > self.exact_regions:
            route = self.plan(position, time_left)
            return [] if route is None else [route.order]
        t0, tij = self._travel(centre, size, position)
        orders = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
        G, IG, tau = np.array(G), np.array(IG), np.array(tau)
        vals = np.max([self._values(orders, tau[:, li], t0, tij, G, IG, T)
                       for li in range(len(levels))], axis=0)
        top = np.argsort(-vals, kind="stable")[: int(count)]
        return [[active[k] for k in orders[i]] for i in top]

    def _travel(self, centre: list, size: list, position: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Travel times from ``position`` to each active region's edge (its entry point
        less half its size) and between regions' edges."""
        C, R = np.array(centre), np.array(size)
        pos = np.asarray(position, float)[:2]
        t0 = travel_time(np.maximum(np.linalg.norm(C - pos, axis=1) - 0.5 * R, 0.0),
                         self.max_speed, self.max_accel)
        dij = np.maximum(np.linalg.norm(C[:, None] - C[None, :], axis=-1)
                         - 0.5 * (R[:, None] + R[None, :]), 0.0)
        return t0, travel_time(dij, self.max_speed, self.max_accel)

    def _values(self, orders: np.ndarray, tl: np.ndarray, t0: np.ndarray, tij: np.ndarray,
                G: np.ndarray, IG: np.ndarray, T: float) -> np.ndarray:
        """Modelled area under H(t) of each order (P, n), vectorised over the orders."""
        P, n = orders.shape
        travel = np.empty((P, n))
        travel[:, 0] = t0[orders[:, 0]]
        if n > 1:
            travel[:, 1:] = tij[orders[:, :-1], orders[:, 1:]]
        sweep = tl[orders]
        ends = np.cumsum(travel + sweep, axis=1)
        starts = ends - sweep
        total = np.zeros(P)
        for k in range(n):
            reg = orders[:, k]
            span = np.clip(np.minimum(sweep[:, k], T - starts[:, k]), 0.0, None)
            pos = span / self.dt
            i0 = np.minimum(pos.astype(np.int64), G.shape[1] - 2)
            fr = pos - i0
            g_end = G[reg, i0] + fr * (G[reg, i0 + 1] - G[reg, i0])
            ig = IG[reg, i0] + fr * self.dt * 0.5 * (G[reg, i0] + g_end)
            total += ig + g_end * np.clip(T - starts[:, k] - span, 0.0, None)
        return total

    def _heuristic(self, tl, t0, tij, G, IG, T, li, head: int | None = None,
                   rounds: int = 8) -> tuple[float, list[int], int]:
        """Nearest-rate construction, then up to ``rounds`` of insertion and swap moves
        while one helps (``head`` stays first when given)."""
        n = len(tl)
        g_end = np.array([np.interp(min(tl[k], T), np.arange(G.shape[1]) * self.dt, G[k])
                          for k in range(n)])
        order: list[int] = [] if head is None else [head]
        left = set(range(n)) - set(order)
        prev = -1 if head is None else head
        while left:
            cand = sorted(left)
            travel = np.array([t0[k] if prev < 0 else tij[prev, k] for k in cand])
            score = g_end[cand] / (travel + tl[cand] + self.dt)
            k = cand[int(np.argmax(score))]
            order.append(k)
            left.remove(k)
            prev = k

        def value(o: list[int]) -> float:
            return float(self._values(np.array([o]), tl, t0, tij, G, IG, T)[0])

        best = value(order)
        for _ in range(rounds):
            moves = []
            lo = 0 if head is None else 1
            for i in range(lo, n):
                for j in range(lo, n):
                    if i == j:
                        continue
                    o = order.copy()
                    o.insert(j, o.pop(i))
                    moves.append(o)
                    if i < j:
                        o2 = order.copy()
                        o2[i], o2[j] = o2[j], o2[i]
                        moves.append(o2)
            if not moves:
                break
            vals = self._values(np.array(moves), tl, t0, tij, G, IG, T)
            k = int(np.argmax(vals))
            if vals[k] <= best * (1 + 1e-9):
                break
            best, order = float(vals[k]), moves[k]
        return best, order, li
