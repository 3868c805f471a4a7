"""Offline coverage optimisation: one NLP over the whole mission (T/Ts steps).

Same model (2.29) and limits as the receding-horizon MPC (2.28) — ‖u_k‖² ≤ a_max²,
‖v_k‖² ≤ v_max², the area's half-planes and the no-fly circles on every position — and
the same objective family, now over every position of the mission instead of a horizon:

* ``extended``: Σ_k ω_k h(φ_k)/h_max · floor(1 − λ Σ_{i<k} o(φ_k, φ_i)), o = (2.18) + 1,
  with ω_k = 1 + δ (K − k)/K so that covering sooner pays (the mean coverage) besides
  covering more (H(T));
* ``thesis``: Σ_k ω_k h(φ_k)/h_max − λ Σ_{i<k} p(φ_k, φ_i), p = (2.18).

Penalties over all K²/2 pairs would be ~10⁵ exp() terms; only pairs that can matter are
kept (the culling rule): every pair at most ``band`` samples apart (consecutive positions
are always close) and every pair closer than 2r + ``near`` r in the warm start. Every
position is kept within near·r/2 of its warm-start value (a trust region), so a culled
pair stays at least 2r apart: its discs cannot overlap. The warm start is
the receding-horizon trajectory; the result is kept only if the exact grid metric H(T)
(2.20) improves and every limit holds on the rows re-simulated from the controls.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.spatial import cKDTree

from uavmission.config.planner import DEFAULT_LAMBDA, PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.mixture import max_density
from uavmission.core.trajectory import Trajectory
from uavmission.planners._mpc_nlp import SOFT_FLOOR_EPS, rollout
from uavmission.planners.base import CoverageProblem
from uavmission.planners.coverage_mpc import constraint_geometry
from uavmission.planners.limits import project_control

Progress = Callable[[float], None]

# Limits are imposed this much tighter in the NLP so that re-simulating the projected
# controls (exact dynamics) cannot push a row over a limit by the solver's tolerance.
_TIGHT = 1e-6
_AREA_MARGIN = 1e-4  # m


@dataclass
class OfflineResult:
    """The outcome of :func:`optimise_offline`."""

    trajectory: Trajectory  # the kept one (coverage filled with the grid metric)
    improved: bool
    coverage_warm: float  # H(T) of the warm start
    coverage_optimised: float  # H(T) of the optimised trajectory (nan if none)
    solve_time_s: float
    status: str
    kept: str  # "optimised" | "warm"
    pairs: int = 0  # penalty pairs in the NLP after culling
    iterations: int = 0


def culled_pairs(positions: np.ndarray, band: int, near: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < k) kept in the penalty: |k − i| ≤ band, or closer than ``near``."""
    n = len(positions)
    ii, kk = [], []
    for d in range(1, min(band, n - 1) + 1):
        ii.append(np.arange(0, n - d))
        kk.append(np.arange(d, n))
    tree = cKDTree(positions)
    close = tree.query_pairs(near, output_type="ndarray")
    if close.size:
        a, b = np.minimum(close[:, 0], close[:, 1]), np.maximum(close[:, 0], close[:, 1])
        far_in_time = (b - a) > band
        ii.append(a[far_in_time])
        kk.append(b[far_in_time])
    i = np.concatenate(ii) if ii else np.zeros(0, int)
    k = np.concatenate(kk) if kk else np.zeros(0, int)
    return i.astype(int), k.astype(int)


def _coverage(problem: CoverageProblem, positions: np.ndarray) -> np.ndarray:
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    h = grid.add_path(positions)
    return h / grid.total_mass if grid.total_mass > 0 else h


def _feasible(problem: CoverageProblem, states: np.ndarray, controls: np.ndarray,
              halfplanes, circles: np.ndarray, margin: float) -> list[str]:
    bad = []
    if np.any(np.linalg.norm(controls, axis=1) > problem.max_accel):
        bad.append("acceleration limit")
    if np.any(np.linalg.norm(states[:, 2:], axis=1) > problem.max_speed):
        bad.append("speed limit")
    if halfplanes is not None:
        Ah, bh = halfplanes
        if np.any(states[:, :2] @ Ah.T - bh > 1e-9):
            bad.append("area")
    for cx, cy, rad in circles:
        # The NLP keeps the effective radius R + margin + sag; the hard limit is R.
        if np.any(np.hypot(states[:, 0] - cx, states[:, 1] - cy) < rad - margin):
            bad.append("no-fly zone")
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
        bad.append("non-finite values")
    return bad


def _objective(problem: CoverageProblem, settings: PlannerSettings, Xs: ca.SX, x0: ca.DM,
               M: int, ii: np.ndarray, kk: np.ndarray, h_max: float, lam: float,
               g_over: float, extended: bool) -> ca.SX:
    """The whole-mission objective: h(φ_k)/h_max on every free position, discounted toward
    the end, with the pair overlaps (2.18) of the culled pairs (i, k) summed onto k."""
    off = settings.offline
    r = float(problem.radius)
    n_u = M - 1
    P = ca.horzcat(x0[0:2], Xs[0:2, :])  # φ_0 .. φ_{M-1}
    # h(φ_k)/h_max on every free position, vectorised over k.
    mix = problem.mixture
    prec = np.linalg.inv(mix.covs)
    norm = mix.weights / (2.0 * np.pi * np.sqrt(np.linalg.det(mix.covs))) / h_max
    px, py = Xs[0, :].T, Xs[1, :].T
    dens = 0
    for c in range(mix.n_components):
        dx, dy = px - mix.means[c, 0], py - mix.means[c, 1]
        q = prec[c, 0, 0] * dx * dx + 2.0 * prec[c, 0, 1] * dx * dy + prec[c, 1, 1] * dy * dy
        dens = dens + norm[c] * ca.exp(-0.5 * q)
    k_idx = np.arange(1, M)
    omega = 1.0 + off.discount * (M - 1 - k_idx) / (M - 1)
    # Pair overlaps o = exp(γ/r² (4r² − d²)), summed onto the later position k.
    Pi = P[:, ii.tolist()] if len(ii) else ca.SX(2, 0)
    Pk = P[:, kk.tolist()] if len(kk) else ca.SX(2, 0)
    d2 = ca.sum1((Pi - Pk) ** 2).T if len(ii) else ca.SX(0, 1)
    over_pairs = ca.exp(g_over * (4.0 * r * r - d2))
    scatter = ca.DM(ca.Sparsity.triplet(n_u, len(kk), (kk - 1).tolist(),
                                        list(range(len(kk)))), 1.0)
    over = ca.mtimes(scatter, over_pairs) if len(kk) else ca.DM.zeros(n_u, 1)
    if extended:
        z = 1.0 - lam * over
        J = ca.dot(ca.DM(omega), dens * 0.5 * (z + ca.sqrt(z * z + SOFT_FLOOR_EPS**2)))
    else:
        J = ca.dot(ca.DM(omega), dens) - lam * (ca.sum1(over_pairs) - len(kk))

    return J


def _constraints(problem: CoverageProblem, U: ca.SX, Xs: ca.SX, x0: ca.DM, A: np.ndarray,
                 B: np.ndarray, halfplanes: Any, circles: Any) -> tuple[list, list, list]:
    """g and its bounds: the dynamics (2.29), ‖v‖² and ‖u‖² within the (tightened) limits,
    the area's half-planes and the no-fly circles."""
    n_u = int(U.shape[1])
    g, lbg, ubg = [], [], []
    Xprev = ca.horzcat(x0, Xs[:, :-1])
    dyn = Xs - (ca.mtimes(ca.DM(A), Xprev) + ca.mtimes(ca.DM(B), U))
    g.append(ca.vec(dyn))
    lbg.append(np.zeros(4 * n_u))
    ubg.append(np.zeros(4 * n_u))
    g.append(ca.sum1(Xs[2:4, :] ** 2).T)
    lbg.append(np.full(n_u, -np.inf))
    ubg.append(np.full(n_u, (problem.max_speed * (1 - _TIGHT)) ** 2))
    g.append(ca.sum1(U**2).T)
    lbg.append(np.full(n_u, -np.inf))
    ubg.append(np.full(n_u, (problem.max_accel * (1 - _TIGHT)) ** 2))
    if halfplanes is not None:
        Ah, bh = halfplanes
        g.append(ca.vec(ca.mtimes(ca.DM(Ah), Xs[0:2, :])))
        lbg.append(np.full(len(bh) * n_u, -np.inf))
        ubg.append(np.tile(bh - _AREA_MARGIN, n_u))
    for cx, cy, rad in circles:
        g.append(((Xs[0, :] - cx) ** 2 + (Xs[1, :] - cy) ** 2).T)
        lbg.append(np.full(n_u, rad * rad))
        ubg.append(np.full(n_u, np.inf))
    return g, lbg, ubg


def polish(
    problem: CoverageProblem,
    warm: Trajectory,
    settings: PlannerSettings,
    progress: Progress | None = None,
) -> OfflineResult:
    """One trajectory optimisation over the whole mission, warm-started from ``warm``.

    ``warm`` has rows x_0..x_{M−1} (x_0 = the start); the optimised trajectory has the
    same times, x_0 fixed, u_0..u_{M−2} free (the last control row is zero). It is kept
    only if its mean coverage is higher and its H(T) no lower than the warm start's.
    ``progress(fraction)`` is called as the work advances (0 … 1).
    """
    t0 = time.perf_counter()
    off = settings.offline
    report = progress or (lambda _f: None)
    report(0.0)
    Ts = float(problem.sample_time)
    A, B = double_integrator(Ts)
    r = float(problem.radius)
    X0 = np.asarray(warm.states, float)
    M = len(X0)
    H_warm = _coverage(problem, X0[:, :2])
    warm_traj = Trajectory(np.asarray(warm.t, float), X0.copy(),
                           np.asarray(warm.controls, float).copy(), H_warm)

    def keep_warm(status: str, pairs: int = 0, it: int = 0,
                  h_opt: float = float("nan")) -> OfflineResult:
        report(1.0)
        return OfflineResult(warm_traj, False, float(H_warm[-1]), h_opt,
                             time.perf_counter() - t0, status, "warm", pairs, it)

    if M < 3:
        return keep_warm("too short to optimise")
    if not problem.envelope.convex or problem.holes:
        # The whole-mission NLP has only linear area rows: a non-convex area or one with
        # holes keeps the warm start, which the receding-horizon MPC flew inside them.
        return keep_warm("non-convex area or holes: the MPC's warm start is kept")
    halfplanes, circles = constraint_geometry(problem, settings, polygon_circles=True)
    h_max, _ = max_density(problem.mixture)
    extended = settings.formulation == "extended"
    lam = settings.effective_lambda if settings.lambda_ is not None or extended \
        else DEFAULT_LAMBDA["thesis"]
    g_over = settings.gamma / (r * r)
    ii, kk = culled_pairs(X0[:, :2], off.band, (2.0 + off.near) * r)
    n_u = M - 1

    U = ca.SX.sym("u", 2, n_u)
    Xs = ca.SX.sym("x", 4, n_u)  # x_1 .. x_{M-1}
    x0 = ca.DM(X0[0])
    J = _objective(problem, settings, Xs, x0, M, ii, kk, h_max, lam, g_over, extended)
    g, lbg, ubg = _constraints(problem, U, Xs, x0, A, B, halfplanes, circles)
    w = ca.vertcat(ca.vec(U), ca.vec(Xs))
    nlp = {"x": w, "f": -J, "g": ca.vertcat(*g)}
    opts = {
        "ipopt": {
            "print_level": 0, "sb": "yes", "max_iter": int(off.max_iter),
            "tol": float(off.tol), "mu_strategy": "adaptive",
            "hessian_approximation": "exact", "constr_viol_tol": 1e-9,
        },
        "print_time": False, "error_on_fail": False,
    }
    # IPOPT's iterations move the progress bar from 0.15 to 0.9 (of max_iter; IPOPT
    # usually stops earlier and the bar then jumps to the end).
    iterations = [0]

    def on_iteration() -> None:
        iterations[0] += 1
        report(0.15 + 0.75 * min(iterations[0] / max(int(off.max_iter), 1), 1.0))

    callback = _IterationCallback(int(w.numel()), int(sum(len(b) for b in lbg)), on_iteration)
    opts["iteration_callback"] = callback
    report(0.05)
    try:
        solver = ca.nlpsol("offline", "ipopt", nlp, opts)
        report(0.15)
        U0 = np.asarray(warm.controls, float)[: M - 1]
        guess = np.concatenate([U0.ravel(), X0[1:].ravel()])  # column-major vec == row-major
        # Trust region: positions move at most near·r/2 from the warm start, so a pair
        # culled for being farther than 2r + near·r apart stays beyond 2r (no overlap the
        # NLP cannot see).
        delta = 0.5 * off.near * r
        lbx = np.full(guess.shape, -np.inf)
        ubx = np.full(guess.shape, np.inf)
        xs_lo = np.full((n_u, 4), -np.inf)
        xs_hi = np.full((n_u, 4), np.inf)
        xs_lo[:, :2] = X0[1:, :2] - delta
        xs_hi[:, :2] = X0[1:, :2] + delta
        lbx[2 * n_u :] = xs_lo.ravel()
        ubx[2 * n_u :] = xs_hi.ravel()
        res = solver(x0=guess, lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg),
                     ubg=np.concatenate(ubg))
        stats = solver.stats()
    except Exception as exc:  # an evaluation error must not lose the warm result
        return keep_warm(f"exception: {exc}".splitlines()[0][:200], len(ii))
    report(0.9)
    status = str(stats.get("return_status", "unknown"))
    it = int(stats.get("iter_count", 0) or 0)
    sol = np.asarray(res["x"]).ravel()
    if not np.all(np.isfinite(sol)):
        return keep_warm(f"{status}; non-finite result", len(ii), it)
    Uo = sol[: 2 * n_u].reshape(n_u, 2)
    # Re-simulate from the projected controls so the rows obey x_{k+1} = A x_k + B u_k
    # exactly and every control is within the limits.
    states = np.empty((M, 4))
    states[0] = X0[0]
    controls = np.zeros((M, 2))
    for k in range(n_u):
        controls[k] = project_control(Uo[k], states[k, 2:], problem.max_accel,
                                      problem.max_speed, Ts)
        states[k + 1] = rollout(A, B, states[k], controls[k][None, :])[0]
    bad = _feasible(problem, states, controls, halfplanes, circles, settings.no_fly_margin)
    H_opt = _coverage(problem, states[:, :2])
    if bad:
        return keep_warm(f"{status}; rejected: {', '.join(bad)}", len(ii), it, float(H_opt[-1]))
    if not (np.mean(H_opt) > np.mean(H_warm) and H_opt[-1] >= H_warm[-1]):
        return keep_warm(f"{status}; no improvement", len(ii), it, float(H_opt[-1]))
    report(1.0)
    traj = Trajectory(np.asarray(warm.t, float), states, controls, H_opt)
    return OfflineResult(traj, True, float(H_warm[-1]), float(H_opt[-1]),
                         time.perf_counter() - t0, status, "optimised", len(ii), it)


def _fly(problem: CoverageProblem, planner, t: np.ndarray, progress: Progress
         ) -> Trajectory | None:
    """The closed loop of ``uavmission plan`` on the nominal model (2.29) with
    ``planner``; None if the planner raised."""
    A, B = double_integrator(problem.sample_time)
    K = len(t) - 1
    states = np.zeros((K + 1, 4))
    controls = np.zeros((K + 1, 2))
    states[0] = problem.start
    try:
        planner.reset(problem)
        for k in range(K):
            u = np.asarray(planner.step(states[k]).control, float)
            u = project_control(u, states[k, 2:], problem.max_accel, problem.max_speed,
                                problem.sample_time)
            controls[k] = u
            states[k + 1] = A @ states[k] + B @ u
            if k % 10 == 0:
                progress((k + 1) / K)
    except Exception:  # a failed candidate is skipped; the others (and the warm) stand
        return None
    return Trajectory(t.copy(), states, controls, _coverage(problem, states[:, :2]))


def optimise_offline(
    problem: CoverageProblem,
    warm: Trajectory,
    settings: PlannerSettings,
    progress: Progress | None = None,
) -> OfflineResult:
    """Optimise the whole mission: search over routes, then the whole-trajectory NLP.

    1. Candidates: the receding-horizon trajectory ``warm``, and the route-following MPC
       flown in closed loop along each of the ``offline.routes`` best visiting orders of
       the route model (uavmission/planners/route.py), once for each of
       ``offline.leave_fractions`` (when a region is left).
    2. The candidate with the highest mean coverage whose H(T) is no lower than the warm
       start's is the warm start of the whole-mission NLP (:func:`polish`).
    3. The better of the two is kept, so the result is never worse than ``warm`` in mean
       coverage nor in H(T) (both by the grid metric (2.20)).

    ``progress(fraction)`` is called through the whole search (0 … 1).

    Parameters
    ----------
    problem : CoverageProblem
        The mission.
    warm : Trajectory
        The receding-horizon result, rows x_0..x_{M−1}.
    settings : PlannerSettings
        Planner settings (``offline`` and ``route`` sections).
    progress : callable, optional
        Called with the fraction of the work done.

    Returns
    -------
    OfflineResult
        ``kept`` is "optimised" when anything better than ``warm`` was found.
    """
    t_start = time.perf_counter()
    report = progress or (lambda _f: None)
    report(0.0)
    X0 = np.asarray(warm.states, float)
    t = np.asarray(warm.t, float)
    H_warm = _coverage(problem, X0[:, :2])
    warm_traj = Trajectory(t, X0.copy(), np.asarray(warm.controls, float).copy(), H_warm)
    best, best_label = warm_traj, "receding"
    candidates: list[tuple[list[int], float]] = []
    off = settings.offline
    if settings.formulation == "extended" and len(X0) > 2 and off.routes > 0:
        from uavmission.planners.route import RoutePlanner
        from uavmission.planners.route_mpc import region_extent

        grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size,
                            problem.radius)
        router = RoutePlanner(grid, problem.mixture, problem.max_speed, problem.max_accel,
                              efficiency=settings.route.sweep_efficiency,
                              exact_regions=settings.route.exact_regions,
                              max_extent=region_extent(settings, problem))
        orders = router.best_orders(problem.start, problem.duration, int(off.routes))
        candidates = [(o, f) for o in orders for f in off.leave_fractions]
    search_share = 0.6 if candidates else 0.0
    tried = 0
    for i, (order, leave) in enumerate(candidates):
        from uavmission.planners.route_mpc import RouteMPC

        def sub(f: float, i: int = i) -> None:
            report(search_share * (i + min(max(f, 0.0), 1.0)) / len(candidates))

        s_i = settings.model_copy(update={"route": settings.route.model_copy(
            update={"done_fraction": float(leave)})})
        traj = _fly(problem, RouteMPC(s_i, forced_order=order), t, sub)
        tried += 1
        if traj is None:
            continue
        if _feasible(problem, traj.states, traj.controls,
                     *constraint_geometry(problem, settings), settings.no_fly_margin):
            continue
        if (np.mean(traj.coverage) > np.mean(best.coverage)
                and traj.coverage[-1] >= H_warm[-1]):
            best, best_label = traj, f"route {order} leave {leave:g}"
    report(search_share)

    def stage(f: float) -> None:
        report(search_share + (1.0 - search_share) * min(max(f, 0.0), 1.0))

    res = polish(problem, best, settings, progress=stage)
    final = res.trajectory if res.improved else best
    improved = final is not warm_traj and (
        np.mean(final.coverage) > np.mean(H_warm) and final.coverage[-1] >= H_warm[-1])
    if not improved:
        final = warm_traj
    status = f"search: {tried} routes, best {best_label}; nlp: {res.status}"
    report(1.0)
    return OfflineResult(final, bool(improved), float(H_warm[-1]),
                         float(final.coverage[-1]), time.perf_counter() - t_start, status,
                         "optimised" if improved else "warm", res.pairs, res.iterations)


__all__ = ["OfflineResult", "culled_pairs", "optimise_offline", "polish"]


class _IterationCallback(ca.Callback):
    """Calls ``on_iteration()`` after every IPOPT iteration (for the progress bar)."""

    def __init__(self, nx: int, ng: int, on_iteration: Callable[[], None]) -> None:
        ca.Callback.__init__(self)
        self._nx, self._ng, self._on_iteration = nx, ng, on_iteration
        self.construct("offline_iteration", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        self._on_iteration()
        return [0]
