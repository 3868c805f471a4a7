"""Intervals against scipy, summary.md's numbers against a brute-force count, CSV round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from uavmission.sweep.results import (
    Study,
    cell_row,
    csv_text,
    paired,
    read_csv,
    summary_markdown,
)
from uavmission.sweep.stats import mean_ci, paired_ci


@pytest.mark.parametrize("n", [2, 5, 30])
def test_mean_ci_is_scipys_t_interval(n: int) -> None:
    x = np.random.default_rng(n).normal(3.0, 2.0, n)
    ci = mean_ci(list(x))
    lo, hi = stats.t.interval(0.95, n - 1, loc=np.mean(x), scale=stats.sem(x))
    assert ci.n == n and ci.mean == pytest.approx(np.mean(x))
    assert (ci.lo, ci.hi) == pytest.approx((lo, hi), rel=1e-12)


def test_mean_ci_skips_missing_values() -> None:
    ci = mean_ci([1.0, None, float("nan"), 3.0])
    assert ci.n == 2 and ci.mean == 2.0
    assert mean_ci([None]).n == 0 and math.isnan(mean_ci([]).mean)
    one = mean_ci([4.0])
    assert (one.lo, one.mean, one.hi) == (4.0, 4.0, 4.0)


def test_paired_ci_is_scipys_paired_t() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(1.0, 1.0, 12)
    b = a - 0.3 + rng.normal(0, 0.2, 12)
    ci = paired_ci(list(a), list(b))
    ref = stats.ttest_rel(a, b).confidence_interval(0.95)
    assert (ci.lo, ci.hi) == pytest.approx((ref.low, ref.high), rel=1e-12)


def _rows() -> tuple[list[dict], Study]:
    """Two planners × two λ × three seeds, a known value per cell."""
    rows = []
    rng = np.random.default_rng(1)
    for planner in ("mpc", "lawnmower"):
        for lam in (0.003, 0.006):
            for seed in (1, 2, 3):
                value = float(rng.uniform())
                cell = {"cell": f"{planner}-{lam}-{seed}", "status": "completed", "wall_s": 1.0}
                settings = {"mission": "m", "planner": planner, "planner.lambda": lam,
                            "seed": seed}
                rows.append(cell_row(settings, cell, {"coverage_final": value,
                                                      "solve_time_ms": {"median": value}}))
    study = Study("t", "simulate", ["mission", "planner", "planner.lambda", "seed"],
                  {"mission": ["m"], "planner": ["mpc", "lawnmower"],
                   "planner.lambda": [0.003, 0.006], "seed": [1, 2, 3]})
    return rows, study


def test_paired_differences_match_a_brute_force_pairing() -> None:
    rows, study = _rows()
    got = paired(rows, study, "planner", "lawnmower", "mpc", "coverage_final")
    for lam in (0.003, 0.006):
        value = {(r["planner"], r["seed"]): r["coverage_final"] for r in rows
                 if r["planner.lambda"] == lam}
        diffs = [value[("lawnmower", s)] - value[("mpc", s)] for s in (1, 2, 3)]
        ci = got[("m", lam)]
        assert ci.n == 3 and ci.mean == pytest.approx(np.mean(diffs))
        ref = stats.ttest_1samp(diffs, 0.0).confidence_interval(0.95)
        assert (ci.lo, ci.hi) == pytest.approx((ref.low, ref.high))


def test_summary_md_group_means() -> None:
    rows, study = _rows()
    text = summary_markdown(rows, study)
    members = [r["coverage_final"] for r in rows
               if r["planner"] == "mpc" and r["planner.lambda"] == 0.003]
    ci = mean_ci(members)
    assert f"| m | mpc | 0.003 | 3 | {ci.mean:.4g} [{ci.lo:.4g}, {ci.hi:.4g}] |" in text
    assert "### planner: lawnmower − mpc" in text
    assert "### planner.lambda: 0.006 − 0.003" in text
    assert "12 cells: 12 completed, 0 failed, 0 not run" in text


def test_csv_round_trip() -> None:
    rows, _ = _rows()
    rows[0]["error"] = 'a "quoted", comma'
    rows[1]["coverage_final"] = None
    back = read_csv(csv_text(rows))
    assert len(back) == len(rows)
    assert back[0]["error"] == rows[0]["error"]
    assert back[1]["coverage_final"] is None
    assert back[2]["coverage_final"] == rows[2]["coverage_final"]  # repr: exact
    assert back[2]["solve_time_ms.median"] == rows[2]["coverage_final"]
