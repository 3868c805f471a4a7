"""Property: a mission generated across (and just beyond) the documented limits is either
refused by ``validate`` with one-line problems, or valid and then buildable — its planning
problem, map peak and set-up estimate are finite and within the budgets — and ``plan
--duration 1`` runs it without a traceback (a small subset: planning costs seconds)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from uavmission.api.problem import coverage_problem
from uavmission.api.validate import validate_mission
from uavmission.cli import app
from uavmission.config import limits as lim
from uavmission.config.loader import load_mission
from uavmission.core.mixture import max_density

HOSTILE = [0.0, -1.0, 1e-300, -1e-300, 1e-6, 1e15, -1e15, 1e300, -1e300, 1e308]


def number(draw: st.DrawFn, p: float, lo: float, hi: float,
           typical: tuple[float, float] | None = None) -> float:
    """Inside [lo, hi] (mostly ``typical``), or with probability ``p`` at a limit, just
    beyond it, or a hostile value."""
    if draw(st.floats(0.0, 1.0)) >= p:
        t = typical or (lo, hi)
        return draw(st.floats(*t, allow_nan=False, allow_infinity=False))
    edges = [lo, hi, hi * (1 + 1e-9), -hi] + ([lo * (1 - 1e-9)] if lo > 0 else [])
    return draw(st.sampled_from(edges + HOSTILE))


C = lim.MAX_COORDINATE


@st.composite
def component(draw: st.DrawFn, p: float) -> dict:
    def length() -> float:
        return number(draw, p, lim.MIN_FOOTPRINT_RADIUS, C, (0.3, 5.0))

    out = {"weight": number(draw, p, 0.0, lim.MAX_WEIGHT, (0.1, 5.0)),
           "mean": [number(draw, p, -C, C, (-10.0, 30.0)), number(draw, p, -C, C, (-10.0, 30.0))]}
    if draw(st.booleans()):
        out["sigma"] = [length(), length()]
        out["angle_deg"] = number(draw, p, -360.0, 360.0)
    else:
        a, c = length(), length()
        ac = a * c
        b = draw(st.floats(-0.99, 0.99)) * math.sqrt(ac) if 0.0 < ac < 1e300 else 0.0
        out["covariance"] = [[a, b], [b, c]]
    return out


@st.composite
def mission(draw: st.DrawFn, *, tiny: bool = False) -> dict:
    # Per mission: how often a value sits at or beyond a limit (0: a valid-looking mission).
    p = draw(st.sampled_from([0.0, 0.0, 0.03, 0.1, 0.5]))

    def num(lo: float, hi: float, typical: tuple[float, float] | None = None) -> float:
        return number(draw, p, lo, hi, typical)

    x0, y0 = num(-C, C, (-10.0, 10.0)), num(-C, C, (-10.0, 10.0))
    width = num(1.0, 2e6, (5.0, 30.0))
    data: dict = {
        "name": "generated",
        "vehicle": {"max_speed": num(0.0, lim.MAX_SPEED, (1.0, 8.0)),
                    "max_accel": num(0.0, lim.MAX_ACCEL, (1.0, 8.0)),
                    "altitude": num(0.0, lim.MAX_ALTITUDE, (5.0, 50.0))},
        "sensor": {"footprint_radius": num(lim.MIN_FOOTPRINT_RADIUS, C, (0.5, 3.0))},
        "start": {"position": [x0 + draw(st.floats(0.0, 1.0)) * width,
                               y0 + draw(st.floats(0.0, 1.0)) * width]},
        "map": {"components": draw(st.lists(component(p), min_size=1, max_size=3))},
        "planner": {
            "kind": draw(st.sampled_from(["mpc", "lawnmower", "greedy"])),
            "sample_time": 0.1 if tiny else num(lim.MIN_SAMPLE_TIME, lim.MAX_SAMPLE_TIME,
                                                (0.05, 0.5)),
            "duration": num(0.0, lim.MAX_DURATION, (5.0, 20.0)),
            "horizon": draw(st.integers(1, 8)) if tiny or draw(st.floats(0, 1)) >= p
            else draw(st.sampled_from([500, 501, 1000, 10**6])),
        },
        "simulation": {"seed": draw(st.integers(0, 1000)) if draw(st.floats(0, 1)) >= p
                       else draw(st.sampled_from([-1, 2**64 - 1, 2**64, -(2**70)])),
                       "wind": {"speed": num(0.0, lim.MAX_WIND_SPEED, (0.0, 10.0))}},
    }
    if draw(st.booleans()):
        data["area"] = {"box": {"min": [x0, y0], "max": [x0 + width, y0 + width]}}
    if draw(st.booleans()):
        data["map"]["cell_size"] = num(lim.MIN_FOOTPRINT_RADIUS, C, (0.1, 0.5))
    if draw(st.booleans()):
        data["planner"]["gamma"] = num(0.0, lim.MAX_GAMMA, (0.5, 3.0))
    if draw(st.booleans()):
        data["planner"]["past"] = {"mode": draw(st.sampled_from(["bounded", "reference"])),
                                   "slots": draw(st.integers(1, 100)) if draw(
                                       st.floats(0, 1)) >= p else 10**5}
    return data


FOLDER = Path(tempfile.mkdtemp(prefix="limits-property-"))


def write(data: dict) -> Path:
    path = FOLDER / "m.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), "utf-8")
    return path


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(mission())
def test_validate_refuses_or_the_mission_is_buildable(data: dict) -> None:
    path = write(data)
    result = validate_mission(path)
    event("valid" if result.ok else "refused")
    if not result.ok:
        assert result.problems
        for p in result.problems:
            assert p.message and "\n" not in p.message and "Traceback" not in p.message
        return
    m = load_mission(path).mission
    est = lim.estimate_setup(m)
    limits = lim.DEFAULT_LIMITS
    assert est.steps <= limits.max_steps
    assert est.grid_cells <= limits.max_grid_cells
    assert est.nlp_terms <= limits.max_nlp_terms
    problem = coverage_problem(m)
    assert all(math.isfinite(b) for b in problem.bounds)
    peak, where = max_density(problem.mixture)
    assert math.isfinite(peak) and peak > 0 and all(math.isfinite(v) for v in where)
    # What the NLP squares stays finite: speeds, accelerations, distances across the grid.
    assert math.isfinite(problem.max_speed**2 * problem.duration**2)
    assert math.isfinite((problem.bounds[2] - problem.bounds[0]) ** 2 / problem.radius**2)


@settings(max_examples=10, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(mission(tiny=True))
def test_plan_one_second_refuses_or_runs_without_a_traceback(data: dict) -> None:
    path = write(data)
    out = FOLDER / "run"
    result = CliRunner().invoke(app, ["plan", str(path), "-o", str(out), "--duration", "1",
                                      "-q"])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output
    event(f"exit {result.exit_code}")
    assert result.exit_code in (0, 1, 2), result.output
    if result.exit_code == 2:
        assert all(ln.startswith("error: ") for ln in result.output.splitlines()), result.output
