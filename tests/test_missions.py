"""The bundled missions validate and match the thesis' stated settings (2.5.1, 2.6.6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from typer.testing import CliRunner

from uavmission.cli import app
from uavmission.config.loader import load_mission

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
CHAPTER2 = [f"coverage-example-{i}.yaml" for i in range(1, 5)]
GAZEBO = [f"gazebo-experiment-{i}.yaml" for i in range(1, 4)]
ALL = [*CHAPTER2, *GAZEBO, "coverage-nofly.yaml"]
# Missions of our own where the route across the map matters (not from the thesis).
ROUTE = ["coverage-scattered.yaml", "coverage-river.yaml", "coverage-ring.yaml"]
# Coverage example 4 flown by fleets (issue #18).
FLEET = ["fleet-example-4-2.yaml", "fleet-example-4-3.yaml", "fleet-scattered-2.yaml",
         "fleet-scattered-3.yaml"]
# The single-vehicle mission each fleet mission adds its fleet to.
FLEET_BASE = {"fleet-example-4": "coverage-example-4.yaml",
              "fleet-scattered": "coverage-scattered.yaml"}


def load(name: str):
    return load_mission(MISSIONS / name)


def test_bundled_coverage_files_are_exactly_these() -> None:
    # Search-and-track missions (track-*.yaml) have their own tests.
    coverage = [p.name for p in MISSIONS.glob("*.yaml") if not p.name.startswith("track-")]
    assert sorted(coverage) == sorted(ALL + ROUTE + FLEET)


def test_cli_validates_every_bundled_mission() -> None:
    names = ALL + ROUTE + FLEET
    result = CliRunner().invoke(app, ["validate", *(str(MISSIONS / n) for n in names)])
    assert result.exit_code == 0, result.stderr
    assert result.stdout.count(": ok — ") == len(names)


@pytest.mark.parametrize("name", FLEET)
def test_fleet_missions_are_their_base_mission_with_a_fleet(name: str) -> None:
    base = load(FLEET_BASE[name[:-7]]).mission
    m = load(name).mission
    assert m.fleet is not None and len(m.fleet.vehicles) == int(name[-6])
    same = m.model_dump(exclude={"name", "fleet"}) == base.model_dump(exclude={"name", "fleet"})
    assert same
    # The first vehicle starts at (or, on the wide map, within 1.5 m of) the mission start.
    gap = np.hypot(*(np.subtract(m.fleet.vehicles[0].start.position, base.start.position)))
    assert gap <= 1.5
    if len(m.fleet.vehicles) == 3:  # one fleet mixes footprint radii
        assert len({v.footprint_radius for v in m.fleet.vehicles}) == 3


@pytest.mark.parametrize("name", ALL)
def test_mission_has_origin_area_and_states_its_choices(name: str) -> None:
    loaded = load(name)
    m = loaded.mission
    assert m.origin is not None and m.area is not None
    assert "our choice" in loaded.text  # the values the thesis does not print are flagged
    # λ and γ are the planner's business: the bundled files leave them at the defaults.
    assert "lambda" not in m.planner.model_fields_set and "gamma" not in m.planner.model_fields_set
    np.testing.assert_array_equal(m.start_state(), [1.0, 1.0, 0.0, 0.0])


@pytest.mark.parametrize("name", CHAPTER2)
def test_chapter2_settings(name: str) -> None:
    m = load(name).mission
    assert m.sensor.footprint_radius == 1.0
    assert (m.planner.sample_time, m.planner.horizon, m.planner.duration) == (0.1, 15, 30.0)
    assert (m.vehicle.max_speed, m.vehicle.max_accel) == (4.0, 4.0)


@pytest.mark.parametrize("name", GAZEBO)
def test_gazebo_settings(name: str) -> None:
    m = load(name).mission
    assert m.sensor.footprint_radius == 0.5
    assert (m.planner.sample_time, m.planner.horizon) == (0.1, 20)
    assert (m.vehicle.max_speed, m.vehicle.max_accel) == (2.0, 2.0)
    assert 30.0 <= m.planner.duration <= 90.0  # our choice: a budget of tens of seconds


def axes(name: str) -> list[tuple[np.ndarray, float, float]]:
    """(mean, σ_minor, σ_major) of each component."""
    out = []
    for c in load(name).mission.map.components:
        eig = np.linalg.eigvalsh(c.covariance_matrix())
        out.append((np.array(c.mean), float(np.sqrt(eig[0])), float(np.sqrt(eig[1]))))
    return out


def is_round(minor: float, major: float) -> bool:
    return abs(major - minor) <= 1e-9 * major


def test_component_shapes_follow_the_thesis() -> None:
    [(_, lo, hi)] = axes("coverage-example-1.yaml")
    assert is_round(lo, hi)
    [(_, lo, hi)] = axes("coverage-example-2.yaml")
    assert hi > 1.5 * lo  # elliptical
    ex3 = axes("coverage-example-3.yaml")
    assert [tuple(m) for m, _, _ in ex3] == [(15, 5), (10, 15), (5, 5)]
    assert ex3[2][2] < 1.0 / 2  # σ of the [5, 5] component small against r = 1 m
    ex4 = axes("coverage-example-4.yaml")
    assert [tuple(m) for m, _, _ in ex4] == [(5, 5), (5, 15), (15, 15), (15, 5)]
    assert all(is_round(lo, hi) for _, lo, hi in ex4)
    weights = [c.weight for c in load("coverage-example-4.yaml").mission.map.components]
    assert len(set(weights[1:])) == 3  # similar covariances, different weights
    assert [len(axes(n)) for n in GAZEBO] == [1, 3, 5]
    assert is_round(*axes("gazebo-experiment-1.yaml")[0][1:])
    ex5 = axes("gazebo-experiment-3.yaml")
    round_ = [(lo, hi) for _, lo, hi in ex5 if is_round(lo, hi)]
    assert len(round_) == 4 and sum(hi < 0.5 for _, hi in round_) == 2
    [(_, lo, hi)] = [a for a in ex5 if not is_round(a[1], a[2])]
    assert lo < 0.5 < hi  # thin: small against r across, long along


def box_mass(mean: np.ndarray, cov: np.ndarray, lo: tuple, hi: tuple) -> float:
    """P(lo < X < hi) for a 2-D normal, by inclusion–exclusion of scipy's CDF."""
    dist = multivariate_normal(mean, cov)
    (x0, y0), (x1, y1) = lo, hi
    return float(dist.cdf([x1, y1]) - dist.cdf([x0, y1]) - dist.cdf([x1, y0]) + dist.cdf([x0, y0]))


@pytest.mark.parametrize("name", ALL + ROUTE)
def test_area_holds_most_of_the_map(name: str) -> None:
    m = load(name).mission
    w = m.map.normalised_weights()
    if m.area.box is not None:
        mass = sum(
            wi * box_mass(np.array(c.mean), c.covariance_matrix(), m.area.box.min, m.area.box.max)
            for wi, c in zip(w, m.map.components, strict=True)
        )
    else:  # polygon: Monte Carlo with the mixture's own samples
        rng = np.random.default_rng(1)
        counts = rng.multinomial(100_000, w)
        pts = np.vstack(
            [
                rng.multivariate_normal(c.mean, c.covariance_matrix(), size=n)
                for c, n in zip(m.map.components, counts, strict=True)
            ]
        )
        mass = float(np.mean(m.area.contains(pts)))
    assert mass >= 0.99, mass


def test_nofly_mission_has_polygon_area_and_circle() -> None:
    m = load("coverage-nofly.yaml").mission
    assert m.area.polygon is not None
    assert len(m.no_fly) == 1 and m.no_fly[0].is_circle


@pytest.mark.parametrize("name", ROUTE)
def test_route_missions_are_too_long_for_a_lawnmower(name: str) -> None:
    # A boustrophedon over the area's box with lanes 2r apart flies at least
    # (lanes × lane length) at v_max: more than the mission's duration.
    m = load(name).mission
    (x0, y0), (x1, y1) = m.area.box.min, m.area.box.max
    r = m.sensor.footprint_radius
    lanes = np.ceil((y1 - y0) / (2 * r))
    assert lanes * (x1 - x0) / m.vehicle.max_speed > 2 * m.planner.duration
    assert m.planner.duration >= 60.0 and m.map.to_mixture().n_components >= 8
