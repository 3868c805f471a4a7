"""A fleet of UAVs covering one map: a distributed coverage MPC and two fleet baselines.

:class:`FleetPlanner` owns one planner per vehicle and what they share:

* **coverage**: the planners' coverage grids share one array of covered cells, so every
  vehicle's field, route and plan gain see the ground every vehicle has covered; each
  vehicle's past positions also enter the others' past-footprint memory (P^B, 2.14);
* **plans**: every vehicle's NLP (built once per vehicle type — limits and footprint
  radius) takes the other vehicles' latest predicted horizons as parameters
  (``_mpc_nlp``'s ``others`` slots): their footprints count in the gain terms, so no
  two vehicles plan to cover the same ground, and a separation row per other vehicle and
  stage keeps ‖φ_j − q_{o,j}‖ ≥ s_o. s_o is the separation widened so that the straight
  segments between samples keep it too (the chord of the relative motion), and, for a
  plan received ``a`` samples ago, by a_max (a Ts)² (how far the sender may have
  re-planned since);
* **regions**: the route's regions (planners/route.py) are assigned to the vehicles by a
  sequential auction on the value per second of travel (``best_rates``: mass of a region
  over the time to reach and sweep it), so the beyond-horizon terms of different vehicles
  point at different mass; a vehicle keeps the region it is in, and the auction is run
  again when a vehicle's regions are done or every ``REAUCTION_PERIOD`` seconds;
* **comms** (:class:`PlanComms`): a vehicle's plan is sent every ``period`` (rounded to
  samples), each message lost with probability ``loss`` (seeded); a receiver uses the
  last plan it got, shifted in time (held at its last point beyond its horizon).

Coordination: ``gauss-seidel`` (default) — the vehicles plan one after another in priority
order each sample, each with the plans just made; ``jacobi`` — all plan from the previous
sample's plans, then a vehicle whose new plan comes closer than the separation to an
earlier vehicle's new plan plans again with it (a conflict round).

Baselines: ``lawnmower`` in a fleet is the ground station's answer — the area cut into
strips of equal map mass across x, one lawnmower per strip; ``greedy`` is the greedy
planner per vehicle on the shared coverage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from uavmission.config.fleet import FleetMember
from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult

# Seconds between two auctions when no vehicle ran out of regions.
REAUCTION_PERIOD = 5.0
# Where an empty other-vehicle slot sits, relative to the own position (m).
_FAR_OFFSET = 1.0e3


def member_problem(problem: CoverageProblem, member: FleetMember) -> CoverageProblem:
    """The mission's numbers as one vehicle sees them: its start, limits and radius.

    Parameters
    ----------
    problem : CoverageProblem
        The mission's problem.
    member : FleetMember
        The vehicle.

    Returns
    -------
    CoverageProblem
    """
    return replace(problem, start=np.asarray(member.start, float).copy(),
                   max_speed=member.max_speed, max_accel=member.max_accel,
                   radius=member.radius)


def separation_radius(separation: float, v_own: float, v_other: float, ts: float,
                      age: int, a_other: float) -> float:
    """The separation the NLP keeps from another vehicle's predicted points (m).

    Sample points ``D`` apart whose relative motion over a sample is at most
    δ = (v_own + v_other) Ts keep at least √(D² − δ²/4) between them along the straight
    segments, so D = √(d² + δ²/4); a plan ``age`` samples old is widened by
    a_other (age Ts)².

    Parameters
    ----------
    separation : float
        The fleet's separation d (m).
    v_own, v_other : float
        Speed limits (m/s).
    ts : float
        Sample time (s).
    age : int
        Samples since the other's plan was made.
    a_other : float
        The other vehicle's acceleration limit (m/s²).

    Returns
    -------
    float
    """
    if separation <= 0.0:
        return 0.0
    delta = (v_own + v_other) * ts
    base = math.sqrt(separation**2 + 0.25 * delta**2)
    stale = min(a_other * (max(age, 0) * ts) ** 2, separation)
    return base + stale


# ----------------------------------------------------------------------------- comms
@dataclass
class Received:
    """The last plan a vehicle received from another one.

    Parameters
    ----------
    k : int
        Sample it was made at.
    states : numpy.ndarray
        Predicted states from that sample, (N + 1, 4), row 0 the state then.
    """

    k: int
    states: np.ndarray


class PlanComms:
    """Plans between vehicles: sent every ``period_steps`` samples, each lost with
    probability ``loss``.

    Parameters
    ----------
    starts : list of numpy.ndarray
        Every vehicle's start state (known to all before the first message).
    period_steps : int
        Samples between two messages of a vehicle (≥ 1).
    loss : float
        Probability that one message (one sender, one receiver) is lost.
    seed : int
        Seed of the losses.
    """

    def __init__(self, starts: list[np.ndarray], period_steps: int, loss: float,
                 seed: int) -> None:
        n = len(starts)
        self.period = max(1, int(period_steps))
        self.loss = float(loss)
        self.rng = np.random.default_rng(seed)
        self.inbox: list[list[Received | None]] = [
            [None if i == j else Received(0, np.asarray(starts[j], float)[None, :])
             for j in range(n)] for i in range(n)]
        self.sent = 0
        self.lost = 0

    def send(self, sender: int, k: int, states: np.ndarray) -> None:
        """Send ``sender``'s plan made at sample ``k`` (only on its period).

        Parameters
        ----------
        sender : int
            Index of the sending vehicle.
        k : int
            Sample of the plan.
        states : numpy.ndarray
            (N + 1, 4) predicted states.
        """
        if k % self.period:
            return
        for r, box in enumerate(self.inbox):
            if r == sender:
                continue
            self.sent += 1
            if self.loss > 0.0 and self.rng.random() < self.loss:
                self.lost += 1
                continue
            box[sender] = Received(k, np.asarray(states, float).copy())

    def view(self, receiver: int, other: int, k: int, horizon: int) -> tuple[np.ndarray, int]:
        """What ``receiver`` believes ``other`` will do at samples k+1 .. k+N.

        Parameters
        ----------
        receiver, other : int
            Vehicle indices.
        k : int
            The current sample.
        horizon : int
            N.

        Returns
        -------
        tuple
            (positions (N, 2), the plan's age in samples).
        """
        got = self.inbox[receiver][other]
        assert got is not None
        age = k - got.k
        rows = np.clip(np.arange(age + 1, age + horizon + 1), 0, len(got.states) - 1)
        return got.states[rows, :2].copy(), age


# ----------------------------------------------------------------------------- MPC parts
class _FleetParts:
    """What a vehicle's coverage MPC adds in a fleet: shared NLPs and the others' plans.

    Set by :class:`FleetPlanner` before ``reset``: ``fleet_others`` (the NLP's slots),
    ``nlp_cache`` (shared by the vehicles) and ``type_key``; before each ``step``:
    ``neighbours`` — (positions (N, 2), radius, squared separation) per other vehicle.
    """

    nlp_cache: dict[Any, Any]
    type_key: Any
    neighbours: list[tuple[np.ndarray, float, float]]

    def _build_nlp(self, spec: Any) -> Any:
        key = (self.type_key, "nlp")
        if key not in self.nlp_cache:
            self.nlp_cache[key] = super()._build_nlp(spec)  # type: ignore[misc]
        return self.nlp_cache[key]

    def _solver(self, kind: str) -> Any:
        solvers, buffers = self._solvers, self._buffers  # type: ignore[attr-defined]
        if kind in solvers:
            return solvers[kind]
        key = (self.type_key, kind)
        if key in self.nlp_cache:
            solvers[kind], buffers[kind] = self.nlp_cache[key]
            return solvers[kind]
        solver = super()._solver(kind)  # type: ignore[misc]
        self.nlp_cache[key] = (solver, buffers[kind])
        return solver

    def step(self, state: np.ndarray) -> StepResult:
        self._before = self._last  # type: ignore[attr-defined]
        return super().step(state)  # type: ignore[misc]

    def resolve(self, state: np.ndarray) -> StepResult:
        """Plan again at the same sample (new neighbours), warm-started like the first
        solve of this sample; nothing is observed."""
        import time

        x = np.asarray(state, float).reshape(4)
        self._last = getattr(self, "_before", None)
        t0 = time.perf_counter()
        guess = self._guess(x)  # type: ignore[attr-defined]
        params, extras = self._parameters(x, guess)
        self.last_params = params
        result = self._solve(x, guess, params)  # type: ignore[attr-defined]
        result.solve_time_s = time.perf_counter() - t0
        result.extras.update(extras)
        result.extras["resolved"] = 1.0
        return result

    def _parameters(self, x: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, dict]:
        p, extras = super()._parameters(x, guess)  # type: ignore[misc]
        n_o = int(getattr(self, "fleet_others", 0))
        if not n_o:
            return p, extras
        lay, spec = self.layout, self.spec  # type: ignore[attr-defined]
        n = spec.horizon
        r, gamma = spec.radius, spec.gamma
        xy = np.tile(x[:2] + np.array([_FAR_OFFSET, 0.0]), (n_o, n, 1))
        c = np.full(n_o, -300.0)
        sep = np.zeros(n_o)
        cap = bool(getattr(self, "cap_separation", False))
        for o, (q, radius, sep2) in enumerate(self.neighbours[:n_o]):
            xy[o] = q
            c[o] = gamma * (r + radius) ** 2 / (r * r)
            if cap and len(q):
                sep2 = min(sep2, reachable_gap(x, q[0], self.problem.max_accel,
                                               self.Ts) ** 2)
            sep[o] = sep2
        p[lay.p_oth_xy] = xy.ravel()
        p[lay.p_oth_c] = c
        p[lay.p_oth_sep] = sep
        return p, extras


def reachable_gap(x: np.ndarray, q1: np.ndarray, a_max: float, ts: float) -> float:
    """A distance to another vehicle's next planned point that one sample of braking
    from ``x`` can always keep: ‖x + v Ts − q₁‖ − a_max Ts²/2 (at least 0).

    A flown vehicle plans from its estimate, which jumps with the navigation error; when
    it lies closer to another's plan than the separation, the separation rows are capped
    at this distance (``cap_separation``) so that the NLP stays feasible and the vehicle
    moves apart again, instead of failing and holding.

    Parameters
    ----------
    x : numpy.ndarray
        (4,) the planning start.
    q1 : numpy.ndarray
        (2,) the other's position at the first stage.
    a_max : float
        Acceleration limit (m/s²).
    ts : float
        Sample time (s).

    Returns
    -------
    float
    """
    p1 = np.asarray(x, float)[:2] + np.asarray(x, float)[2:4] * ts
    return max(float(np.hypot(*(p1 - np.asarray(q1, float)[:2]))) - 0.5 * a_max * ts * ts,
               0.0)


def _fleet_mpc(settings: PlannerSettings) -> Any:
    """The vehicle's coverage MPC class for ``settings`` with the fleet parts."""
    if settings.kind == "mpc" and settings.formulation == "extended":
        from uavmission.planners.route_mpc import RouteMPC

        base: type = RouteMPC
    else:
        from uavmission.planners.coverage_mpc import CoverageMPC

        base = CoverageMPC
    return type(f"Fleet{base.__name__}", (_FleetParts, base), {})(settings)


# ----------------------------------------------------------------------------- baselines
def equal_mass_strips(problem: CoverageProblem, grid: CoverageGrid, count: int
                      ) -> list[np.ndarray]:
    """The area cut across x into ``count`` strips of equal map mass (west to east).

    Parameters
    ----------
    problem : CoverageProblem
        Its area (or the grid's bounds without one) is cut.
    grid : CoverageGrid
        The map's cell masses.
    count : int
        Strips.

    Returns
    -------
    list of numpy.ndarray
        Each strip's convex polygon (V, 2), counter-clockwise.
    """
    from uavmission.core import geometry
    from uavmission.planners.lawnmower import clip_convex

    if problem.area is not None:
        area = np.asarray(problem.area, float)
    else:
        area = geometry.box_polygon(*problem.bounds)
    cols = np.cumsum(grid.mass.sum(axis=0))
    edges_x = grid.bounds[0] + grid.cell_size * np.arange(1, len(cols) + 1)
    cuts = [float(np.interp(f * cols[-1], cols, edges_x)) for f in
            np.arange(1, count) / count]
    lo, hi = float(area[:, 0].min()), float(area[:, 0].max())
    bounds = [lo, *cuts, hi]
    out = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        strip = clip_convex(area, np.array([1.0, 0.0]), b)  # x ≤ b
        strip = clip_convex(strip, np.array([-1.0, 0.0]), -a)  # x ≥ a
        out.append(geometry.ensure_ccw(strip))
    return out


# ----------------------------------------------------------------------------- the fleet
class FleetPlanner:
    """One planner per vehicle, the coverage and plans they share (module docs).

    Parameters
    ----------
    settings : PlannerSettings
        The mission's planner settings (``kind`` picks the vehicles' planner).
    members : list of FleetMember
        The vehicles, in priority order.
    separation : float
        Least horizontal distance between two vehicles (m).
    coordination : str
        ``gauss-seidel`` or ``jacobi``.
    comms_period : float
        Seconds between two plan messages of a vehicle.
    comms_loss : float
        Probability that a message is lost.
    comms_seed : int
        Seed of the losses.
    """

    def __init__(self, settings: PlannerSettings, members: list[FleetMember], *,
                 separation: float = 0.0, coordination: str = "gauss-seidel",
                 comms_period: float = 0.1, comms_loss: float = 0.0,
                 comms_seed: int = 0) -> None:
        self.settings = settings
        self.members = list(members)
        self.separation = float(separation)
        self.coordination = coordination
        self.comms_period, self.comms_loss = float(comms_period), float(comms_loss)
        self.comms_seed = int(comms_seed)
        self.kind = settings.kind
        self.name = f"fleet-{settings.kind}"
        self.planners: list[CoveragePlanner] = []
        self.problems: list[CoverageProblem] = []
        self.assignments: list[frozenset[int] | None] = []
        self.auctions = 0
        self.conflict_resolves = 0
        self._next_auction_k = 0
        # flown (simulate): cap each separation row at what one sample of braking from the
        # estimate can keep (:func:`reachable_gap`)
        self.cap_separation = False

    @property
    def is_mpc(self) -> bool:
        """The vehicles fly the coverage MPC (not a baseline)."""
        return self.kind in ("mpc", "mpc-local")

    @property
    def horizon(self) -> int:
        """N (steps)."""
        return int(self.settings.horizon)

    def reset(self, problem: CoverageProblem) -> None:
        """Build every vehicle's planner for ``problem`` (one NLP per vehicle type).

        Parameters
        ----------
        problem : CoverageProblem
            The mission's numbers (its start, limits and radius are the fleet's defaults).
        """
        from uavmission.planners import make_planner

        n = len(self.members)
        self.problem = problem
        self.problems = [member_problem(problem, m) for m in self.members]
        self.planners = []
        cache: dict[Any, Any] = {}
        covered: np.ndarray | None = None
        strips: list[np.ndarray] = []
        if self.kind == "lawnmower" and n > 1:
            grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                                problem.radius)
            strips = equal_mass_strips(problem, grid, n)
            # vehicles west to east take the strips west to east
            order = np.argsort([m.start[0] for m in self.members], kind="stable")
            for strip_index, i in enumerate(order):
                self.problems[i] = replace(self.problems[i], area=strips[strip_index])
        from uavmission.planners.route import component_regions
        from uavmission.planners.route_mpc import region_extent

        # one labelling of the map's regions for every vehicle (a region depends on the
        # footprint radius): the mission's radius
        labels = component_regions(problem.mixture, problem.radius,
                                   max_extent=region_extent(self.settings, problem))
        for m, prob in zip(self.members, self.problems, strict=True):
            if self.is_mpc:
                planner = _fleet_mpc(self.settings)
                planner.fleet_others = n - 1
                planner.nlp_cache = cache
                planner.type_key = m.kind
                planner.neighbours = []
                planner.cap_separation = self.cap_separation
                planner.name = self.settings.kind
                if n > 1:
                    planner.region_labels = labels
                elif (self.settings.kind == "mpc" and self.settings.formulation == "extended"
                      and self.settings.rollout.enabled):
                    # A fleet of one flies the single-vehicle default: the rollout over the
                    # greedy (which knows nothing of other vehicles, so only alone).
                    from uavmission.planners.rollout import with_rollout

                    planner = with_rollout(planner, self.settings)
            else:
                planner = make_planner(self.settings)
            planner.reset(prob)
            grid = getattr(planner, "grid", None)
            if isinstance(grid, CoverageGrid):
                # one array of covered cells for every vehicle's planner
                if covered is None:
                    covered = grid.covered
                grid.covered = covered
                shadow = getattr(planner, "_shadow", None)
                if isinstance(shadow, CoverageGrid):
                    shadow.covered = covered
            self.planners.append(planner)
        self.assignments = [None] * n
        self.comms = PlanComms([m.start for m in self.members],
                               int(round(self.comms_period / problem.sample_time)),
                               self.comms_loss, self.comms_seed)
        self._next_auction_k = 0

    # ------------------------------------------------------------------ sharing
    def share(self, k: int, i: int, position: np.ndarray) -> None:
        """Vehicle ``i`` is at ``position`` at sample ``k``: the others' memories learn it.

        Parameters
        ----------
        k : int
            Sample.
        i : int
            The vehicle.
        position : numpy.ndarray
            Its position (2,) or state (4,).
        """
        p = np.asarray(position, float)[:2]
        for j, planner in enumerate(self.planners):
            if j == i:
                continue
            memory = getattr(planner, "memory", None)
            if memory is not None and memory.mode == "bounded":
                memory.add(p)
            if hasattr(planner, "_cover") and hasattr(planner, "remaining"):
                planner._cover(p)  # greedy: the shared coverage

    def prepare(self, k: int, i: int, fresh: dict[int, np.ndarray] | None = None) -> None:
        """Hand vehicle ``i`` the others' plans before it plans at sample ``k``.

        Parameters
        ----------
        k : int
            Sample.
        i : int
            The vehicle.
        fresh : dict, optional
            Plans made at this sample that ``i`` is given directly (a Jacobi conflict
            round), by vehicle index.
        """
        if self.is_mpc and i == 0 and fresh is None:
            self._maybe_auction(k)
        planner = self.planners[i]
        if not self.is_mpc:
            return
        n = self.horizon
        me = self.members[i]
        neighbours = []
        for j, other in enumerate(self.members):
            if j == i:
                continue
            if fresh is not None and j in fresh:
                q, age = np.asarray(fresh[j], float)[1 : n + 1, :2], 0
            else:
                q, age = self.comms.view(i, j, k, n)
            d = separation_radius(self.separation, me.max_speed, other.max_speed,
                                  self.problem.sample_time, age, other.max_accel)
            neighbours.append((q, other.radius, d * d))
        planner.neighbours = neighbours  # type: ignore[attr-defined]

    def publish(self, k: int, i: int, predicted: np.ndarray | None) -> None:
        """Vehicle ``i``'s plan made at sample ``k`` goes out (if its period says so).

        Parameters
        ----------
        k : int
            Sample.
        i : int
            The vehicle.
        predicted : numpy.ndarray or None
            Its predicted states (N + 1, 4).
        """
        if predicted is not None:
            self.comms.send(i, k, predicted)

    # ------------------------------------------------------------------ regions
    def _routers(self) -> list[Any]:
        return [getattr(p, "router", None) for p in self.planners]

    def _maybe_auction(self, k: int) -> None:
        routers = self._routers()
        if any(r is None for r in routers) or len(self.planners) < 2:
            return
        exhausted = any(a is not None and not any(
            routers[0].remaining_mass(g) > routers[0].min_share * routers[0].total
            for g in a) for a in self.assignments)
        if k < self._next_auction_k and not exhausted:
            return
        self._auction(k)

    def _auction(self, k: int) -> None:
        """Assign the regions with mass left by a sequential auction on value per second."""
        routers = self._routers()
        ts = self.problem.sample_time
        left = max(self.problem.duration - k * ts, ts)
        self.auctions += 1
        self._next_auction_k = k + max(1, int(round(REAUCTION_PERIOD / ts)))
        for r in routers:
            r.allowed = None
        n = len(self.planners)
        owned: list[set[int]] = [set() for _ in range(n)]
        taken: set[int] = set()
        # a vehicle keeps the region it is in (between two routes: the first region of
        # its assignment that has mass left)
        for i, p in enumerate(self.planners):
            r = routers[i]
            cur = getattr(p, "current", None)
            left_in = [g for g in ([cur] if cur is not None else [])
                       + sorted(self.assignments[i] or ())
                       if g not in taken and r.remaining_mass(g) > r.min_share * r.total]
            if left_in:
                owned[i].add(left_in[0])
                taken.add(left_in[0])
        pos = [np.asarray(getattr(p, "_pos", m.start[:2]), float)[:2]
               for p, m in zip(self.planners, self.members, strict=True)]
        spent = np.zeros(n)
        rates = [routers[i].best_rates(pos[i], left) for i in range(n)]
        regions = set().union(*[set(r) for r in rates]) - taken
        while regions:
            best = None
            for i in range(n):
                for g in regions:
                    v = rates[i].get(g, 0.0)
                    # later picks of the same vehicle are discounted by its queue
                    score = v / (1.0 + spent[i] / max(left, ts))
                    if best is None or score > best[0]:
                        best = (score, i, g)
            assert best is not None
            _, i, g = best
            owned[i].add(g)
            regions.discard(g)
            mass = routers[i].remaining_mass(g)
            spent[i] += mass / max(rates[i].get(g, 1e-12), 1e-12)
        for i, r in enumerate(routers):
            # a vehicle without a region of its own may go anywhere (the others' plans
            # still keep it off their ground)
            self.assignments[i] = frozenset(owned[i]) if owned[i] else None
            r.allowed = self.assignments[i]
            cur = getattr(self.planners[i], "current", None)
            if r.allowed is not None and cur is not None and cur not in r.allowed:
                # re-plan the route now: its region went to another vehicle
                self.planners[i]._next_plan_k = 0  # type: ignore[attr-defined]
                self.planners[i].route = None  # type: ignore[attr-defined]

    def step(self, i: int, state: np.ndarray) -> StepResult:
        """Vehicle ``i``'s planner step from ``state``.

        Parameters
        ----------
        i : int
            The vehicle.
        state : numpy.ndarray
            (4,) its state.

        Returns
        -------
        StepResult
        """
        return self.planners[i].step(state)


def min_pair_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Least distance between two position sequences sample by sample (same times).

    Parameters
    ----------
    a, b : numpy.ndarray
        (K, 2) positions.

    Returns
    -------
    float
    """
    n = min(len(a), len(b))
    if n == 0:
        return math.inf
    return float(np.min(np.hypot(*(np.asarray(a)[:n, :2] - np.asarray(b)[:n, :2]).T)))


__all__ = ["REAUCTION_PERIOD", "FleetPlanner", "PlanComms", "Received", "equal_mass_strips",
           "member_problem", "min_pair_distance", "reachable_gap", "separation_radius"]
