"""The route search over the predicted belief (issue 19, item 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from uavmission.api.track import target_settings, track_loop, track_parts
from uavmission.cli import app
from uavmission.config.loader import load_mission, load_mission_text
from uavmission.config.target import Search
from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.gm_filter import ProcessNoise, constant_velocity_matrices
from uavmission.planners.search_route import (
    RoutePlanner,
    RouteSettings,
    detection_probability,
    propagate,
    pursue,
    sample_belief,
)

REPO = Path(__file__).resolve().parents[2]
TS = 0.1


def _belief() -> GaussianMixture:
    # track-example-2's three-component prior: a mixture, so the draws pick components.
    means = np.array([[2.5, 5.0, 0.5, 0.0], [2.5, 10.0, 0.5, 0.0], [6.0, 7.5, 0.5, 0.0]])
    covs = np.repeat(np.diag([0.25, 0.25, 0.1, 0.1])[None], 3, 0)
    return GaussianMixture(np.array([0.2, 0.3, 0.5]), means, covs)


def _independent_detection(route: np.ndarray, belief: GaussianMixture, A: np.ndarray,
                           Q: np.ndarray, n: int, seed: int) -> float:
    """P(first detection along ``route``) by plain Monte Carlo written out separately:
    draw a component, then its Gaussian (numpy's multivariate_normal), move each target
    one sample at a time by x⁺ = A x + w, w ~ N(0, Q), and test the disc at each sample."""
    rng = np.random.default_rng(seed)
    comp = rng.choice(belief.n_components, size=n, p=belief.weights)
    x = np.empty((n, 4))
    for c in range(belief.n_components):
        sel = comp == c
        x[sel] = rng.multivariate_normal(belief.means[c], belief.covs[c], size=int(sel.sum()))
    seen = np.zeros(n, bool)
    for point in route:
        x = x @ A.T + rng.multivariate_normal(np.zeros(4), Q, size=n)
        seen |= np.linalg.norm(x[:, :2] - point, axis=1) < 1.0
    return float(seen.mean())


def test_route_score_matches_an_independent_monte_carlo() -> None:
    belief = _belief()
    A, _ = constant_velocity_matrices(TS)
    Q = 0.01 * np.eye(4)
    noise = ProcessNoise.gaussian(np.zeros(4), Q)
    # A fixed path: from [1, 5] along x at 3 m/s for 6 s, weaving across y = 5.
    k = np.arange(1, 61)[:, None]
    route = np.column_stack([1.0 + 3.0 * TS * k[:, 0], 5.0 + 0.5 * np.sin(0.2 * k[:, 0])])
    rng = np.random.default_rng(3)
    pos = propagate(sample_belief(belief, 20000, rng), A, noise, len(route), rng)
    score = float(detection_probability(route, pos, 1.0))
    exact = _independent_detection(route, belief, A, Q, 100_000, seed=11)
    # Binomial spread: √(p(1−p)/20000) ≈ 0.0035 and √(p(1−p)/100000) ≈ 0.0016; 4σ of both.
    assert 0.1 < exact < 0.9
    assert abs(score - exact) < 0.016


def test_route_score_is_first_detection_not_a_sum() -> None:
    # One particle standing still, a route passing over it twice: counted once.
    pos = np.zeros((4, 1, 2))
    route = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 0.0], [5.0, 0.0]])
    assert float(detection_probability(route, pos, 1.0)) == 1.0
    assert float(detection_probability(route + 3.0, pos, 1.0)) == 0.0


def test_pursuit_stays_within_the_limits_and_follows_a_flyable_line() -> None:
    k = np.arange(1, 101)[:, None]
    line = np.hstack([3.0 * TS * k, 0.0 * k])  # 3 m/s along x
    flown = pursue(np.array([0.0, 0.0, 3.0, 0.0]), line, TS, 4.0, 4.0)
    # On the line at its speed (the pursuit aims ahead, so it trails the reference's
    # timing by a constant lag; the route is scored on the flown path, not the drawn one).
    np.testing.assert_allclose(flown[20:90, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(flown[20:90, 2], 3.0, atol=0.01)
    # A reference with a hairpin: speed and acceleration stay within v_max and a_max.
    ref = np.vstack([line[:50], line[49::-1]])
    flown = pursue(np.array([0.0, 0.0, 0.0, 0.0]), ref, TS, 4.0, 4.0)
    v = flown[:, 2:]
    assert np.max(np.linalg.norm(v, axis=1)) <= 4.0 + 1e-9
    u = np.diff(np.vstack([[0.0, 0.0], v]), axis=0) / TS
    assert np.max(np.linalg.norm(u, axis=1)) <= 4.0 + 1e-9


def test_planner_picks_the_best_scored_candidate_and_is_deterministic() -> None:
    belief = _belief()
    A, _ = constant_velocity_matrices(TS)
    noise = ProcessNoise.gaussian(np.zeros(4), 0.01 * np.eye(4))
    settings = RouteSettings(lookahead=4.0, particles=500, spacings=(2.0,), radii=(1.0,),
                             angles=4, datums=2)
    make = lambda: RoutePlanner(settings, radius=1.0, max_speed=4.0, max_accel=4.0,  # noqa: E731
                                sample_time=TS, target_matrix=A, noise=noise)
    state = np.array([1.0, 1.0, 0.0, 0.0])
    a, b = make().replan(0, state, belief), make().replan(0, state, belief)
    np.testing.assert_array_equal(a.states, b.states)
    # The winner's score is the best of all candidates on the same particles.
    rng = np.random.default_rng([settings.seed, 0])
    pos = propagate(sample_belief(belief, settings.particles, rng), A, noise, 40, rng)
    _, flown = make().candidates(state, belief, 40)
    scores = detection_probability(flown[:, :, :2], pos, 1.0)
    assert a.score == pytest.approx(float(scores.max()))
    assert len(scores) == 2 * 1 * 1 * 2 * 4  # datums × spacings × radii × directions × angles


def _route_mission(duration: float) -> str:
    raw = yaml.safe_load((REPO / "missions" / "track-example-1.yaml").read_text())
    raw["planner"]["duration"] = duration
    raw["target"]["search"] = {"planner": "route", "particles": 300, "lookahead": 3.0,
                               "spacings": [2.0], "radii": [1.0], "angles": 4,
                               "datums": 1}
    return yaml.safe_dump(raw)


def test_route_search_flies_in_simulate(tmp_path: Path) -> None:
    mission = tmp_path / "route.yaml"
    mission.write_text(_route_mission(3.0))
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["simulate", str(mission), "-o", str(out), "--seed", "1",
                                   "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 30 and s["solver_failures"] == 0
    assert s["target"]["search"]["planner"] == "route"


def test_route_search_is_deterministic_and_independent_of_the_run_seed() -> None:
    loaded = load_mission_text(_route_mission(2.0), "route.yaml")
    target = target_settings(loaded.mission)
    hidden = target.model_copy(update={"truth": target.truth.model_copy(
        update={"state": (1e6, 1e6, 0.0, 0.0)})})
    parts = track_parts(loaded.mission, hidden)
    a = np.array([st.state for st in track_loop(parts, 20, 1, timing=False)])
    b = np.array([st.state for st in track_loop(parts, 20, 1, timing=False)])
    c = np.array([st.state for st in track_loop(parts, 20, 7, timing=False)])
    np.testing.assert_array_equal(a, b)
    # Until a detection the search uses only not-seen updates and its own stream.
    np.testing.assert_array_equal(a, c)
    # And it flies toward the prior (the UAV moves from the start toward [4, 6]).
    d0 = np.linalg.norm(np.array([1.0, 1.0]) - [4.0, 6.0])
    assert np.linalg.norm(a[-1, :2] - [4.0, 6.0]) < d0 - 3.0


def test_search_settings_are_strict() -> None:
    assert Search().planner == "mpc"
    with pytest.raises(ValueError):
        Search(planner="spiral")
    with pytest.raises(ValueError):
        Search(particles=10)
    with pytest.raises(ValueError):
        Search(lookahead=0.5)
    with pytest.raises(ValueError):
        Search(unknown=1)
    # The bundled missions load with it (default mpc).
    m = load_mission(REPO / "missions" / "track-example-2.yaml").mission
    assert target_settings(m).search.planner == "mpc"


def test_a_route_plan_too_costly_is_refused_before_any_work() -> None:
    from uavmission.config.limits import check_setup_cost, estimate_setup
    from uavmission.errors import InputError

    raw = yaml.safe_load(_route_mission(30.0))
    default = load_mission_text(yaml.safe_dump({**raw, "target": {
        **raw["target"], "search": {"planner": "route"}}}), "d.yaml").mission
    # The default plan: 576 candidates × 1000 particles × 300 samples.
    assert estimate_setup(default).route_evaluations == 576 * 1000 * 300
    check_setup_cost(default)
    raw["target"]["search"] = {"planner": "route", "particles": 20000, "lookahead": 120.0,
                               "angles": 36}
    # Refused when the mission is loaded, naming the field.
    with pytest.raises(InputError, match="route-search plan") as err:
        load_mission_text(yaml.safe_dump(raw), "big.yaml")
    assert "target.search.particles" in str(err.value)
    mpc = load_mission(REPO / "missions" / "track-example-1.yaml").mission
    assert estimate_setup(mpc).route_evaluations == 0
