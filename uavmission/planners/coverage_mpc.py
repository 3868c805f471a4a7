"""Receding-horizon coverage MPC (2.28) in CasADi + IPOPT, with what it needs beyond the
thesis to not be myopic (docs/formulation.md).

Per mission (``reset``): the NLP is built once (``_mpc_nlp.build_nlp``) with parameters for
the measured state, the past-position slots and their weights, and the terminal field and
attractor; the solvers are created once. Per sample (``step``): record the position, refresh
the parameters, shift the previous solution — primal and multipliers (1.4)-(1.5) — and
solve. A failed solve never stops the run: the shifted previous plan is used if it is still
feasible, else a braking manoeuvre within a_max, and the step is flagged (``success`` False).
Whatever is returned satisfies ‖u‖ ≤ a_max and ‖v + Ts u‖ ≤ v_max.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np

from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import convex_halfplanes, convex_hull, is_convex
from uavmission.core.mixture import max_density
from uavmission.errors import RunError
from uavmission.planners._mpc_field import (
    FAR,
    PastMemory,
    UncoveredField,
    reach_radius,
    union_gain,
)
from uavmission.planners._mpc_nlp import (
    NLPSpec,
    build_nlp,
    density_slots,
    density_tables,
    encode_bumps,
    encode_past,
    objective_numpy,
    rollout,
    variable_bounds,
)
from uavmission.planners._mpc_obstacles import (
    detour_paths,
    detour_target,
    mpc_obstacles,
    reach_distances,
)
from uavmission.planners._mpc_rti import LINE_SEARCH, RTISolver
from uavmission.planners._nlp_call import BufferedSolver
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.limits import LIMIT_SLACK, braking_control, project_control

_IPOPT_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
# Barrier parameter a warm-started monotone IPOPT solve starts from (one decade below tol).
WARM_MU_INIT = 1e-6
# Feasibility tolerance when checking a plan or a returned solution.
_FEAS_TOL = 1e-6
# Relative shrink applied when projecting a control onto the limits (so the runner's
# checks, done in floating point, never see the limit exceeded).
_SHRINK = 1.0 - LIMIT_SLACK


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to stdout (file descriptor 1) inside the block."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real stdout (e.g. captured): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass
class _Solution:
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    k: int  # sample index it was computed at


def circumscribed_circle(vertices: np.ndarray) -> tuple[float, float, float]:
    """A circle containing the polygon: centred on the vertices' bounding-box centre."""
    v = np.asarray(vertices, float)
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    return float(c[0]), float(c[1]), float(np.max(np.linalg.norm(v - c, axis=1)))


def constraint_geometry(problem: CoverageProblem, settings: PlannerSettings,
                        polygon_circles: bool = False
                        ) -> tuple[tuple[np.ndarray, np.ndarray] | None, np.ndarray]:
    """The area's (convex hull's) half-planes (A p ≤ b, unit rows) and the no-fly circles
    to keep out of.

    Circles are (cx, cy, R_eff) with R_eff = R + margin + the sag of a chord of one
    sample's travel, so the straight path between two samples outside R_eff stays outside
    R.  No-fly polygons, holes and the pockets of a non-convex area are not here: the
    coverage MPC keeps out of them with per-solve separating half-planes
    (:mod:`uavmission.planners._mpc_obstacles`).  ``polygon_circles`` replaces each
    no-fly polygon by a circle around it instead (the offline planner's conservative
    form).
    """
    halfplanes = None
    if problem.area is not None:
        area = np.asarray(problem.area, float)
        halfplanes = convex_halfplanes(area if is_convex(area) else convex_hull(area))
    chord = problem.max_speed * problem.sample_time
    zones = [tuple(c) for c in problem.no_fly_circles]
    if polygon_circles:
        zones += [circumscribed_circle(p) for p in problem.no_fly_polygons]
    eff = []
    for cx, cy, rad in zones:
        sag = rad - math.sqrt(max(rad * rad - (0.5 * chord) ** 2, 0.0))
        eff.append((cx, cy, rad + settings.no_fly_margin + sag))
    return halfplanes, np.array(eff, float).reshape(-1, 3)


class CoverageMPC:
    """The coverage MPC planner (name ``mpc``)."""

    name = "mpc"
    area_as_bounds = True  # the IPOPT backend imposes axis-aligned area edges as bounds
    fleet_others = 0  # other vehicles' horizons the NLP takes (planners/fleet.py sets it)

    def __init__(self, settings: PlannerSettings | None = None) -> None:
        self.settings = settings if settings is not None else PlannerSettings()
        self.problem: CoverageProblem | None = None
        self.failures = 0

    # ------------------------------------------------------------------ set-up
    def _require_problem(self) -> CoverageProblem:
        """The problem given to :meth:`reset`; a ``RunError`` before the first reset."""
        if self.problem is None:
            raise RunError("CoverageMPC: reset(problem) must be called before planning")
        return self.problem

    def reset(self, problem: CoverageProblem) -> None:
        s = self.settings
        self.problem = problem
        self.Ts = float(problem.sample_time)
        self.N = int(s.horizon)
        self.A, self.B = double_integrator(self.Ts)
        self.extended = s.formulation == "extended"
        h_max, self._h_argmax = max_density(problem.mixture)
        halfplanes, self.circles = constraint_geometry(problem, s)
        self.halfplanes = halfplanes
        self._zones = [tuple(c) for c in problem.no_fly_circles]
        self.obstacles = mpc_obstacles(problem)
        obstacle_slots = min(len(self.obstacles), int(s.obstacle_slots))
        self._detour = detour_paths(problem) if len(self.obstacles) else None

        reach = reach_radius(problem.max_speed, self.N, self.Ts, problem.radius)
        steps = problem.steps
        # reference: every past position preallocated (2.3.3), shared by all stages;
        # bounded: per-stage slots for the past positions φ_j can reach.
        slots = steps + 2 if s.past.mode == "reference" else int(s.past.slots)
        t = self.Ts * np.arange(1, self.N + 1)
        # φ_j lies within a_max t_j² / 2 of x + v t_j (ZOH double integrator).
        self._reach_r = 0.5 * problem.max_accel * t**2
        self._reach_t = t
        self._cull = (2.0 + s.past.cull_margin) * problem.radius
        stage_slots: tuple[int, ...] = ()
        if s.past.mode == "bounded":
            # Slots in proportion to the area stage j's disc covers, at a density (per r²)
            # that gives the thesis' horizon (1.5 s at 4 m/s, r = 1 m) `slots` slots on its
            # last stage; capped at `slots`. A long horizon thus keeps enough slots on its
            # early stages, whose discs hold the most recently covered ground.
            area = (self._reach_r + self._cull) ** 2 / problem.radius**2
            density = slots / (0.5 * 4.0 * 1.5**2 + self._cull / problem.radius) ** 2
            stage_slots = tuple(int(min(slots, max(4, math.ceil(density * a)))) for a in area)
        self.memory = PastMemory(s.past.mode, slots, s.past.merge_distance * problem.radius,
                                 reach, capacity=steps + 2)
        self.spec = NLPSpec(
            mixture=problem.mixture,
            h_max=float(h_max),
            radius=float(problem.radius),
            max_speed=float(problem.max_speed),
            max_accel=float(problem.max_accel),
            A=self.A,
            B=self.B,
            horizon=self.N,
            lam=s.effective_lambda,
            gamma=float(s.gamma),
            past_slots=slots,
            stage_slots=stage_slots,
            extended=self.extended,
            bumps=int(s.terminal.bumps),
            bump_sigma=float(s.terminal.sigma) * problem.radius,
            attractor_scale=max(problem.max_speed * self.N * self.Ts, problem.radius),
            halfplanes=halfplanes,
            circles=self.circles,
            field_weights=self._field_weights(),
            area_bounds=s.solver.backend == "ipopt" and self.area_as_bounds,
            density_slots=(int(s.density_components)
                           if problem.mixture.n_components > s.density_components else 0),
            others=int(self.fleet_others),
            obstacle_slots=obstacle_slots,
        )
        self._density_tables = density_tables(problem.mixture)
        # what the horizon can reach, plus a footprint: the density slots' window
        self._density_reach = problem.max_speed * self.N * self.Ts + problem.radius
        nlp, self.layout, self.lbg, self.ubg = self._build_nlp(self.spec)
        self.lbx, self.ubx = variable_bounds(self.spec, self.layout)
        self._f_fun = ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])
        self._nlp = nlp
        self._solvers: dict[str, ca.Function] = {}
        self._buffers: dict[str, BufferedSolver] = {}
        self._solver("cold")
        self._solver("warm")  # also the retry of a failed RTI step
        self._rti: RTISolver | None = None
        if s.solver.backend == "rti":
            with _quiet_stdout():  # qpOASES prints a licence banner when its plugin loads
                self._rti = RTISolver(nlp, self.layout, self.lbg, self.ubg, self.A, self.B,
                                      problem.max_accel, s.solver.rti_qp)

        self.grid = None
        self.field = None
        if self.extended:
            self.grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                                     problem.radius)
            self.field = UncoveredField(self.grid, problem.mixture,
                                        s.terminal.sigma * problem.radius,
                                        s.terminal.bumps)
        self._dist_scale = s.attractor.distance_scale * problem.radius
        # Uncovered mass of a full-speed pass over the horizon at unit density: the
        # reference the attractor's gate compares the plan's gain with.
        self._pass_area = 2.0 * problem.radius * problem.max_speed * self.N * self.Ts
        self.k = -1  # index of the last recorded sample
        self.solves = 0
        self.failures = 0
        self._last: _Solution | None = None
        self._bump_xy = np.full((self.spec.bumps, 2), FAR)
        self._bump_a = np.zeros(self.spec.bumps)
        self.last_params: np.ndarray | None = None

    def _build_nlp(self, spec: NLPSpec) -> tuple[dict, object, np.ndarray, np.ndarray]:
        """The NLP of ``spec`` (a fleet planner shares one per vehicle type)."""
        return build_nlp(spec)

    def _field_weights(self) -> tuple[float, ...]:
        n = self.N
        if self.settings.terminal.stages == "last":
            return tuple([0.0] * (n - 1) + [1.0])
        return tuple([1.0 / n] * n)

    def _solver(self, kind: str) -> ca.Function:
        """IPOPT warm (``warm``) or cold (``cold``, first step); the RTI step is ``_rti``."""
        if kind in self._solvers:
            return self._solvers[kind]
        s = self.settings.solver
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "hessian_approximation": "exact",
            "mu_strategy": "adaptive",
            "tol": float(s.tol),
            "max_iter": int(s.max_iter if kind == "warm" else s.first_max_iter),
            # MUMPS' default workspace margin (1000%) is allocated and freed on every call;
            # IPOPT doubles it on demand when a factorisation needs more.
            "mumps_mem_percent": 10,
        }
        if kind == "warm":
            ipopt.update({
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_bound_frac": 1e-6,
                "warm_start_slack_bound_push": 1e-6,
                "warm_start_slack_bound_frac": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
            })
            if s.warm_barrier == "monotone":
                # The shifted plan and multipliers start next to the optimum: a small fixed
                # barrier there took fewer iterations than the adaptive oracle, and the
                # Chen-Goldfarb penalty line search fewer than the filter where a step
                # blew up the violation of a no-fly row (docs/formulation.md).
                ipopt.update({"mu_strategy": "monotone", "mu_init": WARM_MU_INIT,
                              "line_search_method": "cg-penalty"})
        ipopt.update(s.ipopt_options)
        # lam_p is never used: not computing it saves a reverse sweep over every parameter.
        opts = {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                "calc_lam_p": False}
        solver = ca.nlpsol(f"mpc_{kind}", "ipopt", self._nlp, opts)
        self._solvers[kind] = solver
        self._buffers[kind] = BufferedSolver(solver, self.lbg, self.ubg, self.lbx, self.ubx)
        return solver

    # ------------------------------------------------------------------ per sample
    def observe(self, state: np.ndarray) -> None:
        """Record the vehicle's position φ_k (it enters P^B and the coverage grid)."""
        if self.problem is None:
            raise RuntimeError("call reset(problem) before observe()")
        x = np.asarray(state, float)
        self.k += 1
        self.memory.add(x[:2])
        if self.grid is not None:
            self.grid.add(x[:2])

    def step(self, state: np.ndarray) -> StepResult:
        """Record ``state`` and return the control to apply from it."""
        x = np.asarray(state, float).reshape(4)
        self.observe(x)
        t0 = time.perf_counter()
        guess = self._guess(x)
        params, extras = self._parameters(x, guess)
        self.last_params = params
        result = self._solve(x, guess, params)
        result.solve_time_s = time.perf_counter() - t0
        result.extras.update(extras)
        self.solves += 1
        return result

    # ------------------------------------------------------------------ parameters
    def _parameters(self, x: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, dict]:
        lay, s = self.layout, self.settings
        p = np.zeros(lay.n_p)
        p[lay.p_x0] = x
        if self.spec.density_slots:
            p[lay.p_dens] = density_slots(self.problem.mixture, self._density_tables, x[:2],
                                          self._density_reach, self.spec.density_slots)
        if self.spec.stage_slots:
            centres = x[None, :2] + self._reach_t[:, None] * x[None, 2:]
            near_to = None
            if s.past.order == "plan":
                near_to = lay.split_w(guess)[1][:, :2]
            pxy, pw, dropped = self.memory.stage_parameters(
                centres, self._reach_r + self._cull, self.spec.stage_slots, near_to)
        else:
            pxy, pw, dropped = self.memory.parameters(x)
        ab, c = encode_past(self.spec, x, pxy, pw)
        p[lay.p_past_ab] = ab.ravel()
        p[lay.p_past_c] = c
        # Σ of the weights every stage sees (the constant −1 of (2.18) in the thesis' P^B).
        p[lay.p_past_wsum] = float(np.sum(pw)) * (1 if self.spec.stage_slots else self.N)
        extras: dict[str, float] = {"past_dropped": float(dropped),
                                    "past_kept": float(self.memory.count)}
        if self.spec.obstacle_slots:
            # Set k at φ̂_k (k = 0: the measured position), reached by stage k + 1 at most.
            plan = np.vstack([x[None, :2], lay.split_w(guess)[1][:, :2]])
            reach = reach_distances(x, self.problem.max_speed, self.problem.max_accel,
                                    np.append(self._reach_t, self._reach_t[-1]))
            p[lay.p_obs], missed = self.obstacles.halfplanes(x, plan, reach,
                                                             self.spec.obstacle_slots)
            extras["obstacles_unslotted"] = float(missed)
        if self.extended:
            if self.field is None or self.grid is None:
                raise RunError("CoverageMPC: the extended formulation has no coverage grid "
                               "(reset() not called)")
            if self.solves % s.terminal.refresh_every == 0:
                self.field.refresh(self.grid)
                self._bump_xy, self._bump_a = self.field.bumps()
                self._bump_a = self._bump_a / self.spec.h_max  # same units as h / h_max
            ab, c = encode_bumps(self.spec, x, self._bump_xy, self._bump_a)
            p[lay.p_bump_ab] = ab.ravel()
            p[lay.p_bump_c] = c
            p[lay.p_term_w] = s.terminal.weight
            # How much uncovered mass the plan would cover, relative to a full-speed pass
            # through the densest uncovered region (the smoothed field's peak density).
            _, X = lay.split_w(guess)
            seen = self._plan_gain(X[:, :2])
            thr = s.attractor.threshold
            gate = min(max((thr - seen) / thr, 0.0), 1.0) if thr > 0 else 0.0
            target = self.field.target(x[:2], self._dist_scale) if gate else None
            if target is None:
                gate = 0.0
                target = x[:2]
            elif self._detour is not None:
                # Around the obstacles: aim at the first corner of the shortest free path
                # (a straight pull into a hole or a zone's side wedges the plan there).
                target = detour_target(self._detour, x[:2], np.asarray(target, float))
            p[lay.p_att_xy] = target
            # In the units of the stage values: relative to the density there is to gain.
            rel = self.field.peak_density() / self.spec.h_max
            p[lay.p_att_w] = s.attractor.weight * gate * rel
            extras.update({"seen": seen, "attractor": gate})
        return p, extras

    def _plan_gain(self, positions: np.ndarray) -> float:
        """Uncovered mass under the plan's footprints / that of a pass at peak density."""
        if self.grid is None or self.field is None:
            raise RunError("CoverageMPC: the plan's gain needs the coverage grid "
                           "(extended formulation after reset())")
        peak = self.field.peak_density()
        if peak <= 0.0:
            return 0.0
        return union_gain(self.grid, positions) / (peak * self._pass_area)

    # ------------------------------------------------------------------ warm start
    def _guess(self, x: np.ndarray) -> np.ndarray:
        """Shifted previous solution (1.4)-(1.5), or a slightly asymmetric first guess."""
        last = self._last
        n = self.N
        if last is not None and 0 < self.k - last.k < n:
            U, _ = self.layout.split_w(last.w)
            sh = self.k - last.k
            U = np.concatenate([U[sh:], np.repeat(U[-1:], sh, axis=0)])  # (1.5)
            # Re-roll the states from the measured x_k: on the nominal model this equals
            # the shifted states (1.4) and otherwise keeps the guess dynamically consistent.
            X = rollout(self.A, self.B, x, U)
            spread = np.ptp(np.vstack([x[None, :2], X[:, :2]]), axis=0)
            if float(np.max(spread)) > 0.25 * self.spec.radius:
                return self.layout.join_w(U, X)
            # A plan that hovers is a degenerate stationary point of the overlap terms:
            # restart from a guess that moves.
        return self._initial_guess(x)

    def _initial_guess(self, x: np.ndarray) -> np.ndarray:
        """Accelerate toward the map's peak (first solve) or the attractor target (after a
        stall), turned by 7° (breaks the symmetry trap)."""
        d = self._h_argmax - x[:2]
        if self.field is not None and self.grid is not None:
            self.field.refresh(self.grid)
            tgt = self.field.target(x[:2], self._dist_scale)
            first = self._last is None
            if tgt is not None and (not first or np.linalg.norm(d) < 1e-3):
                d = tgt - x[:2]
        if float(np.linalg.norm(d)) < 1e-3:
            d = np.array([1.0, 0.0])
        ang = math.radians(7.0)
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        d = rot @ (d / np.linalg.norm(d))
        p = self._require_problem()
        U = np.zeros((self.N, 2))
        v = x[2:].copy()
        for j in range(self.N):
            U[j] = project_control(0.5 * p.max_accel * d, v, p.max_accel, p.max_speed, self.Ts)
            v = v + self.Ts * U[j]
        return self.layout.join_w(U, rollout(self.A, self.B, x, U))

    def _shift_duals(self, lam: np.ndarray, sh: int) -> np.ndarray:
        out = lam.copy()
        n = self.N
        for off, rows in self.layout.g_blocks.values():
            blk = lam[off : off + n * rows].reshape(n, rows)
            blk = np.concatenate([blk[sh:], np.repeat(blk[-1:], sh, axis=0)])
            out[off : off + n * rows] = blk.ravel()
        return out

    def _shift_bound_duals(self, lam: np.ndarray, sh: int) -> np.ndarray:
        """The bound multipliers shifted like the primal (1.4)-(1.5), stage by stage."""
        U, X = self.layout.split_w(lam)
        U = np.concatenate([U[sh:], np.repeat(U[-1:], sh, axis=0)])
        X = np.concatenate([X[sh:], np.repeat(X[-1:], sh, axis=0)])
        return self.layout.join_w(U, X)

    # ------------------------------------------------------------------ solve
    def _solve(self, x: np.ndarray, guess: np.ndarray, params: np.ndarray) -> StepResult:
        backend = self.settings.solver.backend
        last = self._last
        warm = last is not None and 0 < self.k - last.k < self.N
        if warm and last is not None:  # warm implies a last solution; the test narrows it
            sh = self.k - last.k
            lam_g = self._shift_duals(last.lam_g, sh)
            lam_x = self._shift_bound_duals(last.lam_x, sh)
            kind = "rti" if backend == "rti" else "warm"
            every = int(self.settings.solver.rti_converge_every)
            if kind == "rti" and every and self.solves % every == 0:
                # Re-converge with warm IPOPT now and then: one SQP step per sample tracks
                # a moving optimum of this flat, multimodal objective slowly (measured on
                # multi-component maps: mean coverage -1.6% vs IPOPT without, -1.0% every 5).
                kind = "warm"
        else:
            lam_g = np.zeros(self.layout.n_g)
            lam_x = np.zeros(self.layout.n_w)
            kind = "cold"
        status, ok, it, sol = self._call(kind, guess, params, lam_g, lam_x)
        retried = 0.0
        if not ok and self.settings.solver.retry_cold and kind != "cold":
            # A failed RTI step is redone by warm-started IPOPT (shifted primal and duals);
            # a failed warm IPOPT solve by IPOPT from a cold start.
            retried = 1.0
            again = "warm" if kind == "rti" else "cold"
            lam_again = lam_g if again == "warm" else np.zeros_like(lam_g)
            status2, ok, it2, sol = self._call(again, guess, params, lam_again, lam_x)
            status = f"{status}; retry: {status2}"
            it += it2
        if ok and sol is not None and not self._first_step_safe(sol[0]):
            ok = False
            status = f"{status}; first step leaves the area or enters a no-fly zone"
        if ok:
            if sol is None:
                raise RunError(f"CoverageMPC: the solver reported success ({status}) "
                               "but returned no solution")
            w, lg, lx, fval = sol
            self._last = _Solution(w, lg, lx, self.k)
            U, X = self.layout.split_w(w)
            return self._result(x, U, X, True, status, it, -fval, retried)
        self.failures += 1
        return self._fallback(x, status, it, retried)

    def _call(self, kind: str, guess: np.ndarray, params: np.ndarray, lam_g: np.ndarray,
              lam_x: np.ndarray):
        """One solver call; returns (status, ok, iterations, (w, lam_g, lam_x, f) | None)."""
        if kind == "rti":
            return self._call_rti(guess, params, lam_g)
        self._solver(kind)
        try:
            res, stats = self._buffers[kind](guess, params, lam_g, lam_x)
        except Exception as exc:  # casadi raises RuntimeError on evaluation errors
            return f"exception: {exc}".splitlines()[0][:200], False, 0, None
        status = str(stats.get("return_status", "unknown"))
        it = int(stats.get("iter_count", 0) or 0)
        w, lg, lx = res["x"], res["lam_g"], res["lam_x"]
        f = float(res["f"][0])
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(lg)) and math.isfinite(f)):
            return f"{status}; non-finite result", False, it, None
        ok = status in _IPOPT_OK
        return status, ok, it, (w, lg, lx, f)

    def _call_rti(self, guess: np.ndarray, params: np.ndarray, lam_g: np.ndarray):
        """``rti_iterations`` SQP steps from the shifted guess; same return as ``_call``."""
        its = int(self.settings.solver.rti_iterations)
        status, ok, done, sol = self._rti_iteration(guess, params, lam_g)
        n_it = 1
        while ok and n_it < its and sol is not None and status.startswith("rti: step"):
            status2, ok2, _, sol2 = self._rti_iteration(sol[0], params, sol[1])
            n_it += 1
            if not ok2 or sol2 is None:
                break
            status, sol = f"{status}, {status2[5:]}", sol2
        return status, ok, n_it, sol

    def _rti_iteration(self, guess: np.ndarray, params: np.ndarray, lam_g: np.ndarray):
        """One real-time iteration: a QP step at the guess, then a line search that accepts
        only a plan flown with projected controls that stays feasible and does not lower J
        (docs/formulation.md). Same return as ``_call``."""
        rti = self._rti
        if rti is None or self.problem is None:
            raise RunError("CoverageMPC: a real-time iteration needs the rti backend "
                           "set up by reset()")
        lam_c = lam_g[rti.rows]
        try:
            stp = rti.step(guess, params, lam_c)
        except Exception as exc:  # casadi raises RuntimeError on evaluation errors
            return f"rti exception: {exc}".splitlines()[0][:200], False, 0, None
        if not stp.ok:
            return f"rti: QP {stp.status}", False, 1, None
        x = params[self.layout.p_x0]
        U0, _ = self.layout.split_w(guess)
        f0 = rti.f_guess
        guess_ok = self._plan_feasible(*self._fly(U0, x))
        for alpha in LINE_SEARCH:
            Up, X = self._fly(U0 + alpha * stp.du, x)
            if not self._plan_feasible(Up, X):
                continue
            w = self.layout.join_w(Up, X)
            f = rti.objective(w, params)
            if math.isfinite(f) and (not guess_ok or f <= f0 + 1e-12 * abs(f0)):
                lg = lam_g.copy()
                lg[rti.rows] = lam_c + alpha * (stp.lam_c - lam_c)
                return f"rti: step {alpha:g}", True, 1, (w, lg, np.zeros(len(w)), f)
        # No feasible step improved J: the linearisation is poor here (measured on
        # five-component maps: keeping the shifted plan then lost ~10% mean coverage), so
        # the step is redone by warm-started IPOPT (``_solve``'s retry).
        return "rti: no feasible descent step", False, 1, None

    def _fly(self, U: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(projected controls (N, 2), states x_1..x_N (N, 4)) of U flown from x: each
        control projected onto ‖u‖ ≤ a_max, ‖v + Ts u‖ ≤ v_max (scalar code: this runs
        several times per sample)."""
        p = self._require_problem()
        amax, vmax, ts = p.max_accel * _SHRINK, p.max_speed * _SHRINK, self.Ts
        vmax2 = vmax * vmax
        px, py, vx, vy = (float(c) for c in x)
        out_u = np.empty((len(U), 2))
        out_x = np.empty((len(U), 4))
        for j, (ux, uy) in enumerate(U.tolist()):
            if not (math.isfinite(ux) and math.isfinite(uy)):
                ux = uy = 0.0
            sp2 = vx * vx + vy * vy
            if sp2 > p.max_speed**2:  # over speed: project_control's braking rule
                return self._fly_slow(U, x)
            nu = math.hypot(ux, uy)
            if nu > amax:
                ux, uy = ux * amax / nu, uy * amax / nu
            wx, wy = vx + ts * ux, vy + ts * uy
            if wx * wx + wy * wy > vmax2:
                a = ts * ts * (ux * ux + uy * uy)
                b = 2.0 * ts * (vx * ux + vy * uy)
                c = sp2 - vmax2
                t = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a) if a > 0 else 0.0
                t = min(max(t, 0.0), 1.0) * _SHRINK
                ux, uy = ux * t, uy * t
            px += ts * vx + 0.5 * ts * ts * ux
            py += ts * vy + 0.5 * ts * ts * uy
            vx += ts * ux
            vy += ts * uy
            out_u[j] = (ux, uy)
            out_x[j] = (px, py, vx, vy)
        return out_u, out_x

    def _fly_slow(self, U: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self._require_problem()
        Up = np.empty_like(U)
        X = np.empty((len(U), 4))
        xs = np.asarray(x, float)
        for j in range(len(U)):
            Up[j] = project_control(U[j], xs[2:], p.max_accel, p.max_speed, self.Ts)
            xs = self.A @ xs + self.B @ Up[j]
            X[j] = xs
        return Up, X

    def _first_step_safe(self, w: np.ndarray) -> bool:
        """The position the (projected) first control reaches is inside the area and out of
        every no-fly zone: what a linearised RTI step must guarantee before it is used."""
        p = self._require_problem()
        if self.last_params is None:
            raise RunError("CoverageMPC: no parameters yet (step() sets them)")
        x = self.last_params[self.layout.p_x0]
        U, _ = self.layout.split_w(w)
        u = project_control(U[0], x[2:], p.max_accel, p.max_speed, self.Ts)
        nxt = self.A @ x + self.B @ u
        if not np.all(np.isfinite(nxt)):
            return False
        if self.halfplanes is not None:
            Ah, bh = self.halfplanes
            if np.any(Ah @ nxt[:2] - bh > 0.0):
                return False
        if self.obstacles.any_inside(nxt[None, :2]):
            return False
        return all(math.hypot(nxt[0] - cx, nxt[1] - cy) >= rad for cx, cy, rad in self._zones)

    def _result(self, x: np.ndarray, U: np.ndarray, X: np.ndarray, ok: bool, status: str,
                it: int, objective: float, retried: float) -> StepResult:
        p = self._require_problem()
        u = project_control(U[0], x[2:], p.max_accel, p.max_speed, self.Ts)
        predicted = np.vstack([x, X])
        return StepResult(control=u, predicted=predicted, success=ok, status=status,
                          iterations=it, objective=objective,
                          extras={"retried": retried,
                                  "projected": float(np.linalg.norm(u - U[0]))})

    def _fallback(self, x: np.ndarray, status: str, it: int, retried: float) -> StepResult:
        """The shifted previous plan if still feasible from x, else braking."""
        last = self._last
        if last is not None and 0 < self.k - last.k < self.N:
            U, _ = self.layout.split_w(last.w)
            sh = self.k - last.k
            U = np.concatenate([U[sh:], np.repeat(U[-1:], sh, axis=0)])
            X = rollout(self.A, self.B, x, U)
            if self._plan_feasible(U, X):
                res = self._result(x, U, X, False, f"{status}; fallback: shifted plan", it,
                                   float("nan"), retried)
                return res
        p = self._require_problem()
        U = np.zeros((self.N, 2))
        v = x[2:].copy()
        # Braking: the last resort; on the nominal model it only follows a feasible plan,
        # whose terminal braking-room constraint leaves the distance to stop in the area.
        for j in range(self.N):
            U[j] = braking_control(v, p.max_accel, self.Ts)
            v = v + self.Ts * U[j]
        X = rollout(self.A, self.B, x, U)
        return self._result(x, U, X, False, f"{status}; fallback: braking", it,
                            float("nan"), retried)

    def _plan_feasible(self, U: np.ndarray, X: np.ndarray) -> bool:
        p = self._require_problem()
        tol = _FEAS_TOL
        if np.any(np.sum(U * U, axis=1) > p.max_accel**2 + tol):
            return False
        if np.any(np.sum(X[:, 2:] ** 2, axis=1) > p.max_speed**2 + tol):
            return False
        if self.halfplanes is not None:
            Ah, bh = self.halfplanes
            if np.any(X[:, :2] @ Ah.T - bh > tol):
                return False
            # Room to brake at the end (the NLP's terminal constraint): else the next
            # problem may have no feasible plan left.
            vn = np.maximum(Ah @ X[-1, 2:], 0.0)
            if np.any(Ah @ X[-1, :2] + vn**2 / (2.0 * p.max_accel) - bh > tol):
                return False
        for cx, cy, rad in self.circles:
            if np.any((X[:, 0] - cx) ** 2 + (X[:, 1] - cy) ** 2 < rad * rad - tol):
                return False
        return not self.obstacles.any_inside(X[:, :2], tol)

    # ------------------------------------------------------------------ for tests / bench
    def objective(self, U: np.ndarray, state: np.ndarray, params: np.ndarray | None = None
                  ) -> float:
        """J (maximised, normalised) of controls U (N, 2) from ``state``, in pure numpy."""
        prm = self.last_params if params is None else params
        X = rollout(self.A, self.B, np.asarray(state, float), np.asarray(U, float))
        return objective_numpy(self.spec, self.layout, X, prm)
