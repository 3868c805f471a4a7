"""The limits module against independent results: the option checks, the environment
overrides, overflow-free weight sums (exact rational arithmetic), and the set-up estimates
against the sizes the planner, the coverage grid and the filter really build."""

from __future__ import annotations

import copy
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavmission.api.problem import coverage_problem
from uavmission.config import limits as lim
from uavmission.config.loader import load_mission, load_mission_text
from uavmission.config.model import Mission
from uavmission.core.coverage import CoverageGrid
from uavmission.errors import InputError

MISSIONS = sorted((Path(__file__).resolve().parents[1] / "missions").glob("*.yaml"))


def problems(call, **kwargs) -> list:
    with pytest.raises(InputError) as info:
        call(**kwargs)
    return info.value.problems


# ----------------------------------------------------------------------------- CLI options
@pytest.mark.parametrize(
    ("kwargs", "option", "parts"),
    [
        ({"seed": -1}, "--seed", ["-1", "2⁶⁴"]),
        ({"seed": 2**64}, "--seed", [str(2**64)]),
        ({"duration": 1e300}, "--duration", ["1e+300", "86400"]),
        ({"duration": float("nan")}, "--duration", ["nan"]),
        ({"duration": 20_000.0, "sample_time": 0.01}, "--duration",
         ["2000000 steps", "1000000"]),
        ({"duration": 10_000.0, "rate_hz": 250.0}, "--duration", ["2500000", "2000000"]),
        ({"horizon": 1000}, "--horizon", ["1000", "500"]),
        ({"horizon": 0}, "--horizon", ["0"]),
        ({"wind": 1e6}, "--wind", ["1e+06", "50 m/s"]),
        ({"wind": -1.0}, "--wind", ["-1"]),
        ({"every": 1e-9, "sample_time": 0.1}, "--every", ["1e-09", "0.1 s"]),
        ({"every": 0.0}, "--every", ["0"]),
        ({"tolerance": 0.0}, "--tolerance", ["1e-06", "got 0"]),
        ({"tolerance": float("inf")}, "--tolerance", ["inf"]),
        ({"start": (1e15, 0.0)}, "--start", ["1e+15", "1e+06"]),
    ],
)
def test_cli_limits_name_the_option_value_and_limit(kwargs, option, parts) -> None:
    [p] = problems(lim.check_cli_limits, **kwargs)
    assert p.file == "command line" and p.path == option
    for part in parts:
        assert part in p.message, p.message


def test_cli_limits_accept_values_inside_and_report_every_bad_option() -> None:
    lim.check_cli_limits(seed=0, duration=30.0, horizon=15, wind=10.0, sample_time=0.1,
                         rate_hz=250.0, every=0.1, tolerance=0.5, start=(1.0, -2.0))
    lim.check_cli_limits(seed=2**64 - 1, horizon=500, wind=50.0, duration=86_400.0)
    got = problems(lim.check_cli_limits, seed=-1, duration=1e300, horizon=1000, wind=1e6)
    assert [p.path for p in got] == ["--seed", "--duration", "--horizon", "--wind"]


def test_cli_limits_follow_the_overrides() -> None:
    big = lim.Limits(max_horizon=2000)
    lim.check_cli_limits(horizon=1000, limits=big)
    with pytest.raises(InputError):
        lim.check_cli_limits(horizon=1000)


def test_waypoint_cap() -> None:
    lim.check_waypoint_count(2000)
    [p] = problems(lim.check_waypoint_count, count=2001, option="--tolerance")
    assert p.path == "--tolerance" and "2001" in p.message and "2000" in p.message


# ----------------------------------------------------------------------------- environment
def test_environment_overrides() -> None:
    got = lim.Limits.from_env({"UAVMISSION_LIMIT_MAX_STEPS": "250_000",
                               "UAVMISSION_LIMIT_MAX_HORIZON": " 800 ", "OTHER": "x"})
    assert got.max_steps == 250_000 and got.max_horizon == 800
    assert got.max_map_components == lim.DEFAULT_LIMITS.max_map_components
    bad = problems(lim.Limits.from_env, environ={"UAVMISSION_LIMIT_MAX_STEPS": "-3",
                                                 "UAVMISSION_LIMIT_MAX_GRID_CELLS": "1e9",
                                                 "UAVMISSION_LIMIT_MAX_NLP_TERMS": "1e9"})
    assert [p.path for p in bad] == ["UAVMISSION_LIMIT_MAX_STEPS",
                                     "UAVMISSION_LIMIT_MAX_GRID_CELLS",
                                     "UAVMISSION_LIMIT_MAX_NLP_TERMS"]
    over = problems(lim.Limits.from_env,
                    environ={"UAVMISSION_LIMIT_MAX_GRID_CELLS": str(lim.CORE_MAX_CELLS + 1)})
    assert "ceiling" in over[0].message


def test_every_size_limit_is_in_the_table_with_its_variable() -> None:
    overrides = {row.override for row in lim.LIMITS if row.override}
    expected = {lim.ENV_PREFIX + f.upper() for f in lim.Limits.__dataclass_fields__}
    assert overrides == expected
    table = lim.limits_markdown()
    assert table.count("\n") == len(lim.LIMITS) + 1
    assert all(row.reason for row in lim.LIMITS)


# ----------------------------------------------------------------------------- weights
@pytest.mark.parametrize("weights", [[1e308, 1e308], [1e308, 1e-7, 3.5e307], [0.25, 0.5, 0.25],
                                     [1e-300, 2e-300], [7.0]])
def test_weight_sums_against_exact_rationals(weights) -> None:
    exact = sum(Fraction(w) for w in weights)
    total = lim.scaled_sum(weights)
    if exact > Fraction(np.finfo(float).max):
        assert total == math.inf
    else:
        assert total == pytest.approx(float(exact), rel=1e-15)
    normalised = lim.normalise_weights(weights)
    for w, n in zip(weights, normalised, strict=True):
        assert n == pytest.approx(float(Fraction(w) / exact), rel=1e-14)


def test_huge_weights_are_refused_with_the_limit_and_tiny_ratios_too() -> None:
    text = MISSIONS[3].read_text()  # four components
    data = yaml.safe_load(text)
    data["map"]["components"][0]["weight"] = 1e308
    with pytest.raises(InputError) as info:
        load_mission_text(yaml.safe_dump(data), "w.yaml")
    assert "1e+12" in str(info.value) and "map.components[0].weight" in str(info.value)
    data["map"]["components"][0]["weight"] = 1e-20
    with pytest.raises(InputError) as info:
        load_mission_text(yaml.safe_dump(data), "w.yaml")
    assert "below 1e-15 × the largest" in str(info.value)


# ----------------------------------------------------------------------------- estimates
@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_grid_estimate_is_the_grid_the_planner_builds(path: Path) -> None:
    mission = load_mission(path).mission
    est = lim.estimate_setup(mission)
    problem = coverage_problem(mission)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    assert est.grid_shape == grid.shape
    assert est.grid_cells == grid.mass.size
    assert est.steps == problem.steps


def test_grid_estimate_without_an_area() -> None:
    data = yaml.safe_load(MISSIONS[0].read_text())
    data.pop("area", None)
    data["map"]["components"].append({"weight": 1.0, "mean": [30.0, -4.0],
                                      "sigma": [3.0, 0.5], "angle_deg": 30.0})
    mission = load_mission_text(yaml.safe_dump(data)).mission
    problem = coverage_problem(mission)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    assert lim.estimate_setup(mission).grid_shape == grid.shape


@pytest.mark.parametrize("mode", ["bounded", "reference"])
def test_slot_estimate_is_what_the_mpc_allots(mode: str) -> None:
    from uavmission.planners.coverage_mpc import CoverageMPC

    data = yaml.safe_load(MISSIONS[3].read_text())  # coverage-example-4
    data["planner"].update({"horizon": 6, "duration": 3.0, "past": {"mode": mode}})
    mission = load_mission_text(yaml.safe_dump(data)).mission
    planner = CoverageMPC(mission.planner)
    planner.reset(coverage_problem(mission))
    expected = planner.spec.n_slots * (mission.planner.horizon if mode == "reference" else 1)
    assert lim._stage_slots(mission, mission.planner.horizon) == expected


def test_not_seen_estimate_bounds_the_filter_grid() -> None:
    from uavmission.estimators.gm_filter import NotSeenModel, not_seen_grid

    for path in [p for p in MISSIONS if p.stem.startswith("track")]:
        mission = load_mission(path).mission
        t = mission.target
        _, means, covs = t.prior_arrays()
        r = float(mission.sensor.footprint_radius)
        model = NotSeenModel(radius=r, cell_size=t.not_seen.cell_size,
                             inscribed_mass=t.not_seen.inscribed_mass,
                             confidence=t.not_seen.confidence)
        centre = means[0, :2]
        centres, left_out = not_seen_grid(means[:, :2], covs[:, :2, :2], centre, model)
        cells = len(centres) + left_out
        parents = max(len(t.prior.components), t.reduction.max_components)
        est = lim.estimate_setup(mission).not_seen_elements / parents
        side = math.sqrt(cells)
        assert cells <= est <= (side + 2) ** 2, (path.stem, cells, est)


def test_setup_cost_refuses_overrides_naming_the_option() -> None:
    mission = load_mission(MISSIONS[3]).mission
    est = lim.check_setup_cost(mission)  # the file's own settings pass
    assert 0 < est.nlp_terms <= lim.DEFAULT_LIMITS.max_nlp_terms
    [p] = problems(lim.check_setup_cost, mission=mission, horizon=200, duration=30.0)
    assert p.path == "--horizon" and "terms" in p.message and "lower --horizon" in p.message
    [p] = problems(lim.check_setup_cost, mission=mission, duration=20_000.0,
                   limits=lim.Limits(max_steps=100_000))
    assert p.path == "--duration" and "200000 planner steps" in p.message
    # Offline: the whole mission is one NLP.
    [p] = problems(lim.check_setup_cost, mission=mission, duration=3000.0, mode="offline")
    assert "terms" in p.message
    # The baseline planners build no NLP.
    assert lim.check_setup_cost(mission, horizon=200, duration=30.0,
                                planner_kind="lawnmower").nlp_terms == 0


def test_nlp_terms_grow_with_horizon_squared_and_components() -> None:
    data = yaml.safe_load(MISSIONS[3].read_text())
    data["planner"]["duration"] = 100.0
    base = lim.estimate_setup(load_mission_text(yaml.safe_dump(data)).mission, horizon=100)
    doubled = lim.estimate_setup(load_mission_text(yaml.safe_dump(data)).mission, horizon=200)
    # Superlinear: the N(N−1)/2 pairs of P^H (2.15) and the capped slots of later stages.
    assert doubled.nlp_terms - 2 * base.nlp_terms >= 200 * 199 // 2 - 2 * (100 * 99 // 2) - (
        lim._stage_slots(load_mission_text(yaml.safe_dump(data)).mission, 100))
    data["map"]["components"] += copy.deepcopy(data["map"]["components"])
    more = lim.estimate_setup(load_mission_text(yaml.safe_dump(data)).mission, horizon=100)
    assert more.nlp_terms - base.nlp_terms == 100 * 2 * 4  # N × 2 × 4 more components


def test_simulate_cost_counts_plant_steps() -> None:
    mission = load_mission(MISSIONS[3]).mission  # 250 Hz plant
    assert lim.check_simulate_cost(mission) == 30 * 250
    [p] = problems(lim.check_simulate_cost, mission=mission, duration=10_000.0)
    assert p.path == "--duration" and "2500000 plant steps" in p.message
    assert "2000000" in p.message
    lim.check_simulate_cost(mission, duration=10_000.0,
                            limits=lim.Limits(max_plant_steps=3_000_000))


# ----------------------------------------------------------------------------- model
def test_python_built_missions_are_checked_like_files() -> None:
    data = yaml.safe_load(MISSIONS[0].read_text())
    data["map"]["components"] = data["map"]["components"][:1] * 201
    with pytest.raises(ValueError, match="201 components, more than the limit of 200"):
        Mission.model_validate(data)
    ok = Mission.model_validate(data, context={"limits": lim.Limits(max_map_components=300,
                                                                    max_nlp_terms=20_000)})
    assert len(ok.map.components) == 201
