r"""Rollout over the greedy baseline around the coverage MPC (planner ``mpc`` with
``planner.rollout.enabled``, the default).

The planner flies a stored plan: a control sequence over the next ``horizon`` seconds and
the states and covered mass it gives on the planning model. Every sample it builds one
candidate from the current state x_k, taking turns through

* the MPC's plan — the route MPC's solve from x_k (its N controls), then the greedy;
* the greedy from x_k with its own next goal (the base policy);
* the greedy with each of the next ``alternatives`` best first goals
  (:meth:`GreedyPlanner.ranked_goals`),

each flown on the greedy planner's coverage grid by :meth:`GreedyPlanner.rollout` (the
ZOH model (2.29), every control made feasible) for ``horizon`` seconds. A plan is scored
by the mission-mean coverage (2.20) it adds from k on,

.. math::

    S = \sum_{j=0}^{n-1} c_j + (K - k - n)\, c_{n-1},

with c_j the mass covered by the plan's sample j (what it holds at its end stays covered
until T), plus, with ``tail_weight`` w > 0, what the rest of the mission can still add
from the plan's end: w times the whole-map route's modelled area under H(t)
(:meth:`RoutePlanner.plan` on the greedy's grid as the plan leaves it, from the plan's last
position over the time left, in samples) on a map of two or more regions. Without it a
plan is valued only by what it covers within ``horizon``; with it, a plan that ends near
mass still to be swept is worth more than one that ends far from it.

The candidate replaces the stored plan when it scores more than the stored plan's
remainder; otherwise the stored plan goes on. Its next control is applied.

This is Bertsekas' rollout with the greedy as base policy, in its fortified form: the
stored plan is always kept unless something better is found, and on the planning model it
is flown exactly as it was scored, so the modelled coverage never falls below that of the
plans it was chosen over — the greedy's among them. When the vehicle is not where the plan
put it (navigation error in ``simulate``), the plan's remaining controls are re-scored from
where it is, against the new candidate.
"""

from __future__ import annotations

import time

import numpy as np

from uavmission.core.discretise import path_controls
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.greedy import GreedyPlanner
from uavmission.planners.route import RoutePlanner

# The vehicle is on its plan when within this distance (m) / speed (m/s) of its states.
_ON_PLAN = 1e-6
# Ranked goals the look-ahead's greedy tries per pick behind holes (the baseline: 4096).
_OBSTACLE_SEARCH = 64


class RolloutPlanner:
    """Fly the best greedy-completed plan of the MPC's and the greedy's (module docs).

    Parameters
    ----------
    mpc : CoveragePlanner
        The coverage MPC: solved on its turn, told every position otherwise.
    greedy : GreedyPlanner
        The base policy; its coverage grid scores every plan.
    alternatives : int
        Greedy candidates with another first goal (the next best by its rate of gain).
    horizon : float
        Seconds a plan spans (0: to the mission's end).
    spacing : float
        The alternative first goals lie at least this many footprint radii apart.
    tail_weight : float
        Weight w of the route's value of the time left after a plan's end (0: none).
    sweep_efficiency : float
        The route model's sweep rate, as a fraction of 2 r v_max (the tail's).
    period : int
        A candidate is built every ``period`` samples; in between, while the vehicle is
        on it, the stored plan flies unchanged (1: every sample).
    """

    name = "mpc"
    # Attributes the wrapper keeps; every other one set on it goes to the MPC (a fleet of
    # one configures its MPC through the wrapper, planners/fleet.py).
    _OWN = frozenset({"mpc", "greedy", "alternatives", "horizon", "spacing", "problem", "k",
                      "_n", "_turns", "_plan", "switches", "rollout_time_s", "name",
                      "tail_weight", "sweep_efficiency", "_router", "period", "_cand"})

    def __init__(self, mpc, greedy: GreedyPlanner, alternatives: int = 2,
                 horizon: float = 10.0, spacing: float = 2.0, tail_weight: float = 0.0,
                 sweep_efficiency: float = 0.25, period: int = 1) -> None:
        self.mpc = mpc
        self.greedy = greedy
        self.alternatives = int(alternatives)
        self.horizon = float(horizon)
        self.spacing = float(spacing)
        self.tail_weight = float(tail_weight)
        self.sweep_efficiency = float(sweep_efficiency)
        self.period = max(1, int(period))

    def __getattr__(self, name: str):
        # The MPC's own figures (solves, route plans, settings ...) read through.
        if name in ("mpc", "greedy") or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.mpc, name)

    def __setattr__(self, name: str, value) -> None:
        if name in self._OWN:
            object.__setattr__(self, name, value)
        else:
            setattr(self.mpc, name, value)

    def reset(self, problem: CoverageProblem) -> None:
        """Reset the MPC and the greedy for ``problem`` and drop any plan.

        Parameters
        ----------
        problem : CoverageProblem
            The mission to plan.
        """
        self.problem = problem
        self.mpc.reset(problem)
        self.greedy.reset(problem)
        self.k = 0
        self._cand = 0  # samples that took a candidate's turn (all of them at period 1)
        self._n = (problem.steps if self.horizon <= 0
                   else max(1, int(round(self.horizon / problem.sample_time))))
        self._turns = ["mpc", "greedy"] + [f"goal{i}" for i in range(1, self.alternatives + 1)]
        self._plan: tuple[int, np.ndarray, np.ndarray, np.ndarray, str] | None = None
        self.switches = {t: 0 for t in self._turns}
        self.rollout_time_s = 0.0
        self._router = None
        if self.tail_weight > 0.0 and self._n < problem.steps:
            # A coarse time step (1 s): the tail is valued for every candidate.
            self._router = RoutePlanner(_GreedyGrid(self.greedy), problem.mixture,
                                        problem.max_speed, problem.max_accel,
                                        efficiency=self.sweep_efficiency, dt=1.0)
            if self._router.n_regions < 2:
                # One region: no order to value, only the rest of one sweep, which the
                # route's model sees more coarsely than the rollout (on the L field it
                # cost 0.02 of mean coverage and doubled the p95; docs/benchmarks.md).
                self._router = None

    def observe(self, state: np.ndarray) -> None:
        """Record a position flown without planning (a slice of the plan flown between
        solves, thesis 2.6.6: the plan stays, and the next solve checks the vehicle is on
        it).

        Parameters
        ----------
        state : numpy.ndarray
            The visited state [x, y, vx, vy], shape (4,).
        """
        self.mpc.observe(state)
        self.greedy.observe(state)
        self.k += 1
        self._cand += 1

    # ------------------------------------------------------------------ scoring
    def _score(self, covered: np.ndarray, tail: float = 0.0) -> float:
        rest = self.problem.steps - self.k - len(covered)
        return float(np.sum(covered) + max(rest, 0) * covered[-1]) + tail

    def _tail_level(self) -> int:
        """The level the tail sweeps regions to: the MPC route's own (the middle one
        before it has a route)."""
        route = getattr(self.mpc, "route", None)
        return route.level_index if route is not None else len(self._router.levels) // 2

    def _fly(self, x: np.ndarray, n: int, prefix: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The greedy's rollout from ``x`` and the tail value at its end."""
        tail = [0.0]
        at_end = None
        if self._router is not None:
            p = self.problem
            left = (p.steps - self.k - n) * p.sample_time

            def at_end(xe: np.ndarray) -> None:
                if left > 0.0:
                    tail[0] = (self.tail_weight / p.sample_time
                               * self._router.value(xe[:2], left, self._tail_level()))
        states, controls, cov = self.greedy.rollout(x, n, prefix=prefix, at_end=at_end)
        return states, controls, cov, tail[0]

    def _candidate(self, turn: str, x: np.ndarray, n: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, StepResult | None]:
        """States, controls, covered mass and tail value of this sample's candidate (and
        the MPC's result on its turn)."""
        g = self.greedy
        res = None
        prefix = None
        if turn == "mpc":
            res = self.mpc.step(x)
            prefix = path_controls(res.predicted, self.problem.sample_time)
        else:
            self.mpc.observe(x)
            which = 0 if turn == "greedy" else int(turn[len("goal"):])
            goals = g.ranked_goals(x[:2], which + 1, self.spacing) if which else []
            # With fewer distinct goals left than alternatives, the greedy's own plan.
            if len(goals) > which:
                snap = g.snapshot()
                g.force_goal(goals[which])
                flown = self._fly(x, n)
                g.restore(snap)
                return (*flown, res)
        return (*self._fly(x, n, prefix=prefix), res)

    def _recover(self, x: np.ndarray, t0: float, t1: float) -> StepResult:
        res = self.mpc.step(x)
        self.greedy.observe(x)
        controls = path_controls(res.predicted, self.problem.sample_time)
        # Not a scored plan: the next sample's candidate replaces it.
        self._plan = (self.k, res.predicted.copy(), controls, np.zeros(len(controls)),
                      "recover", 0.0)
        self.k += 1
        self._cand += 1
        self.rollout_time_s += time.perf_counter() - t1
        res.extras["rollout_source"] = 0.0
        res.solve_time_s = time.perf_counter() - t0
        return res

    def step(self, state: np.ndarray) -> StepResult:
        """Build this sample's candidate, keep the better plan and return its control.

        Parameters
        ----------
        state : numpy.ndarray
            The current (measured or estimated) state [x, y, vx, vy], shape (4,).

        Returns
        -------
        StepResult
            The plan's control and its next N + 1 states; the MPC's solver figures on its
            turns, and ``extras["rollout_source"]``, which candidate kind the plan came
            from (0 the MPC, 1 the greedy, i + 1 the i-th other first goal).
        """
        t0 = time.perf_counter()
        p = self.problem
        x = np.asarray(state, float).reshape(4)
        n = max(1, min(p.steps - self.k, self._n))
        turn = self._turns[self._cand % len(self._turns)]
        t1 = time.perf_counter()
        if not self.greedy.brake_safe(x):
            # Where braking alone no longer stays inside (an estimate past the keep-in
            # edge), the greedy can only brake: the MPC's constrained plan flies, as is.
            return self._recover(x, t0, t1)
        if self.period > 1 and self.k % self.period and self._on_plan(x):
            # Between candidates the plan flies as scored (it is only ever replaced by a
            # better one, so skipping a turn cannot make it worse than it was).
            self.mpc.observe(x)
            self.greedy.observe(x)
            self.rollout_time_s += time.perf_counter() - t1
            return self._output(None, t0)
        self._cand += 1
        states, controls, cov, tail, res = self._candidate(turn, x, n)
        score = self._score(cov, tail)
        keep = False
        if self._plan is not None and self._plan[4] != "recover":
            k0, p_states, p_controls, p_cov, _, p_tail = self._plan
            j = self.k - k0
            if j < len(p_controls):
                if np.max(np.abs(p_states[j] - x)) <= _ON_PLAN:
                    # On the plan: its end, and so its tail, are where they were scored.
                    rest = p_cov[j:] - (p_cov[j - 1] if j > 0 else 0.0)
                    keep = self._score(rest, p_tail) >= score
                else:
                    # Off the plan: its remaining controls, flown from here.
                    s2, c2, v2, t2 = self._fly(x, n, prefix=p_controls[j:])
                    if self._score(v2, t2) >= score:
                        self._plan = (self.k, s2, c2, v2, self._plan[4], t2)
                        keep = True
        if not keep:
            self._plan = (self.k, states, controls, cov, turn, tail)
            self.switches[turn] += 1
        self.greedy.observe(x)
        self.rollout_time_s += time.perf_counter() - t1
        return self._output(res, t0)

    def _on_plan(self, x: np.ndarray) -> bool:
        """Whether a scored plan is stored, not yet flown out, and the vehicle is on it."""
        if self._plan is None or self._plan[4] == "recover":
            return False
        k0, p_states, p_controls = self._plan[:3]
        j = self.k - k0
        return j < len(p_controls) and bool(np.max(np.abs(p_states[j] - x)) <= _ON_PLAN)

    def _output(self, res: StepResult | None, t0: float) -> StepResult:
        """The stored plan's control for this sample, and its next N + 1 states."""
        k0, p_states, p_controls, _, source, _ = self._plan
        j = self.k - k0
        self.k += 1
        N = self.mpc.N if hasattr(self.mpc, "N") else self.greedy.horizon
        pred = p_states[j: j + N + 1]
        if len(pred) < N + 1:
            pred = np.vstack([pred, np.repeat(pred[-1:], N + 1 - len(pred), axis=0)])
        out = StepResult(control=p_controls[j].copy(), predicted=pred.copy())
        if res is not None:
            out.success, out.status, out.iterations = res.success, res.status, res.iterations
            out.objective = res.objective
            out.extras.update(res.extras)
        out.extras["rollout_source"] = float(self._turns.index(source))
        out.solve_time_s = time.perf_counter() - t0
        return out


def with_rollout(mpc, settings) -> RolloutPlanner:
    """``mpc`` inside the rollout configured by ``settings.rollout`` (a PlannerSettings).

    Parameters
    ----------
    mpc : CoveragePlanner
        The route MPC to wrap.
    settings : PlannerSettings
        The planner section: its ``rollout`` and the greedy's settings.

    Returns
    -------
    RolloutPlanner
        The planner the default ``mpc`` kind flies.
    """
    from dataclasses import replace

    from uavmission.planners import make_planner

    ro = settings.rollout
    greedy = make_planner(settings, "greedy")
    # The look-ahead's greedy tries fewer goals behind holes (each try is a straight-line
    # check against every piece): its plans are stored and flown as scored, so it need
    # not be the baseline itself, only cheap enough to run every sample.
    greedy.settings = replace(greedy.settings, obstacle_search=_OBSTACLE_SEARCH)
    return RolloutPlanner(mpc, greedy, alternatives=ro.alternatives, horizon=ro.horizon,
                          spacing=ro.spacing, tail_weight=ro.tail_weight,
                          sweep_efficiency=settings.route.sweep_efficiency,
                          period=ro.period)


class _GreedyGrid:
    """The greedy's coverage grid as the route planner reads a CoverageGrid: a cell is
    covered once the greedy has zeroed its remaining mass."""

    def __init__(self, greedy: GreedyPlanner) -> None:
        self._greedy = greedy
        self.radius = greedy._p.radius
        self.cell_size = greedy._cell
        self.mass = greedy.remaining.copy()
        self.shape = self.mass.shape
        self.xs = greedy._centres[0, :, 0].copy()
        self.ys = greedy._centres[:, 0, 1].copy()

    @property
    def covered(self) -> np.ndarray:
        return self._greedy.remaining <= 0.0


__all__ = ["RolloutPlanner", "with_rollout"]
