"""The distributed MPC's parts against independent computations."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uavmission.config.fleet import FleetMember, fleet_members
from uavmission.config.loader import load_mission_text
from uavmission.core.coverage import CoverageGrid
from uavmission.core.geometry import points_in_polygon
from uavmission.planners._mpc_nlp import objective_numpy, rollout
from uavmission.planners.fleet import (
    FleetPlanner,
    PlanComms,
    equal_mass_strips,
    separation_radius,
)
from uavmission.planners.problem import coverage_problem
from uavmission.runner.fleet import segment_distance

MISSIONS = Path(__file__).parents[2] / "missions"


def test_segment_distance_matches_dense_sampling() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        a0, a1, b0, b1 = rng.normal(size=(4, 2)) * 3
        s = np.linspace(0.0, 1.0, 20001)[:, None]
        brute = float(np.min(np.hypot(*((a0 + s * (a1 - a0)) - (b0 + s * (b1 - b0))).T)))
        assert segment_distance(a0, a1, b0, b1) == pytest.approx(brute, abs=1e-6)


def test_separation_radius_keeps_the_segments_apart() -> None:
    # Two vehicles whose sample points are D apart, each moving at most v Ts per sample:
    # the closest approach over the sample is at least the separation.
    d, v, ts = 2.0, 4.0, 0.1
    big_d = separation_radius(d, v, v, ts, 0, 4.0)
    assert big_d == pytest.approx(math.sqrt(d**2 + (v * ts) ** 2))
    worst = math.inf
    for ang in np.linspace(0, np.pi, 181):
        # endpoints at distance D, relative displacement of length 2 v Ts across them
        rel = 2 * v * ts * np.array([math.cos(ang), math.sin(ang)])
        mid = np.array([0.0, math.sqrt(max(big_d**2 - (0.5 * np.linalg.norm(rel)) ** 2, 0))])
        b0, b1 = mid - 0.5 * rel, mid + 0.5 * rel
        if abs(np.linalg.norm(b0) - big_d) < 1e-9 and abs(np.linalg.norm(b1) - big_d) < 1e-9:
            worst = min(worst, segment_distance(np.zeros(2), np.zeros(2), b0, b1))
    assert worst >= d - 1e-9
    assert separation_radius(d, v, v, ts, 3, 4.0) == pytest.approx(big_d + 4.0 * 0.3**2)
    assert separation_radius(0.0, v, v, ts, 3, 4.0) == 0.0


def test_comms_shift_hold_and_seeded_loss() -> None:
    starts = [np.array([0.0, 0, 0, 0]), np.array([5.0, 0, 0, 0])]
    comms = PlanComms(starts, period_steps=2, loss=0.0, seed=1)
    q, age = comms.view(0, 1, 0, 3)
    assert age == 0 and np.all(q == [5.0, 0.0])  # only the start is known: held
    plan = np.column_stack([np.arange(6.0), np.zeros(6), np.ones(6), np.zeros(6)])
    comms.send(1, 3, plan)  # not on the period: not sent
    assert comms.sent == 0
    comms.send(1, 4, plan)
    q, age = comms.view(0, 1, 6, 3)  # two samples later: shifted by two, then held
    assert age == 2 and q[:, 0].tolist() == [3.0, 4.0, 5.0]
    lossy = PlanComms(starts * 2, period_steps=1, loss=0.3, seed=7)
    for k in range(500):
        lossy.send(0, k, plan)
    assert lossy.sent == 1500 and abs(lossy.lost / lossy.sent - 0.3) < 0.05
    again = PlanComms(starts * 2, period_steps=1, loss=0.3, seed=7)
    for k in range(500):
        again.send(0, k, plan)
    assert again.lost == lossy.lost


def test_equal_mass_strips_hold_equal_mass() -> None:
    from uavmission.config.loader import load_mission

    mission = load_mission(MISSIONS / "coverage-example-4.yaml").mission
    problem = coverage_problem(mission)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    strips = equal_mass_strips(problem, grid, 3)
    xs, ys = np.meshgrid(grid.xs, grid.ys)
    centres = np.stack([xs.ravel(), ys.ravel()], axis=1)
    inside_area = points_in_polygon(centres, problem.area)
    masses = [float(grid.mass.ravel()[points_in_polygon(centres, s)].sum()) for s in strips]
    total = float(grid.mass.ravel()[inside_area].sum())
    assert sum(masses) == pytest.approx(total, rel=1e-3)
    for m in masses:
        assert m == pytest.approx(total / 3, rel=0.02)


def _two_vehicle_mpc(coordination: str = "gauss-seidel") -> tuple[FleetPlanner, object]:
    text = (MISSIONS / "fleet-example-4-2.yaml").read_text()
    mission = load_mission_text(text).mission
    problem = coverage_problem(mission, duration=5.0)
    settings = mission.planner.model_copy(update={"duration": 5.0})
    fleet = FleetPlanner(settings, fleet_members(mission), separation=2.0,
                         coordination=coordination)
    fleet.reset(problem)
    return fleet, problem


def test_one_nlp_per_vehicle_type_and_shared_coverage() -> None:
    fleet, _ = _two_vehicle_mpc()
    a, b = fleet.planners
    assert a._nlp is b._nlp and a._solver("warm") is b._solver("warm")
    assert a.grid.covered is b.grid.covered  # one array of covered cells
    members = [FleetMember("a", np.array([1.0, 1, 0, 0]), 4, 4, 1.0, 10),
               FleetMember("b", np.array([19.0, 1, 0, 0]), 4, 4, 1.5, 10)]
    mixed = FleetPlanner(fleet.settings, members, separation=2.0)
    mixed.reset(fleet.problem)
    assert mixed.planners[0]._nlp is not mixed.planners[1]._nlp


def test_nlp_objective_and_separation_with_a_neighbour() -> None:
    """The CasADi objective with another vehicle's horizon equals the numpy twin (which
    adds the neighbour's footprints to the overlap sums), and the solution keeps the
    separation from a neighbour parked across the way to the nearest peak."""
    fleet, _ = _two_vehicle_mpc()
    mpc = fleet.planners[0]
    n = mpc.N
    x0 = np.array([3.0, 3.0, 1.0, 1.0])
    blocker = np.tile([5.6, 5.6], (n, 1))  # just past the peak at [5, 5], on the way
    mpc.neighbours = [(blocker, 1.0, 2.0**2)]
    res = mpc.step(x0)
    assert res.success
    X = res.predicted[1:]
    assert np.min(np.hypot(*(X[:, :2] - blocker).T)) >= 2.0 - 1e-6
    # the CasADi objective against the independent numpy twin at the solution and nearby
    w = mpc.layout.join_w(np.zeros((n, 2)), X)
    U = np.diff(np.vstack([x0, X])[:, 2:], axis=0) / mpc.Ts
    for scale in (1.0, 0.5):
        Xs = rollout(mpc.A, mpc.B, x0, scale * U)
        w = mpc.layout.join_w(scale * U, Xs)
        f = float(mpc._f_fun(w, mpc.last_params))
        assert -f == pytest.approx(objective_numpy(mpc.spec, mpc.layout, Xs,
                                                   mpc.last_params), rel=1e-9, abs=1e-12)
    # the neighbour's footprint makes its ground worth nothing: J drops by its density
    far = mpc.last_params.copy()
    far[mpc.layout.p_oth_xy] = np.tile([1e3, 1e3], n)
    on = objective_numpy(mpc.spec, mpc.layout, Xs, mpc.last_params)
    off = objective_numpy(mpc.spec, mpc.layout, Xs, far)
    assert off >= on
