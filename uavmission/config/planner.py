"""Planner settings (the ``planner`` section of a mission file).

Owned by the coverage-planning work; the thesis' values are the defaults where it
gives them (Ts = 0.1 s, N = 15, 2.5.1). Values the thesis leaves out are chosen
here and documented on each field.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class PastPenaltySettings(_Strict):
    """How past positions enter the penalty P^B (2.14)."""

    mode: Literal["bounded", "reference"] = Field(
        "bounded",
        description="`reference`: every past position in preallocated slots, as the thesis "
        "(2.3.3), cost grows with the mission; `bounded`: only past positions the horizon "
        "can reach, in a fixed number of slots, nearest first (flat per-step cost).",
    )
    slots: PositiveInt = Field(
        300, description="Parameter slots for past positions in `bounded` mode (count)."
    )


class SolverSettings(_Strict):
    """Numerical solver of the MPC's NLP."""

    backend: Literal["ipopt", "rti"] = Field(
        "ipopt",
        description="`ipopt`: interior point, converged each step; `rti`: real-time "
        "iteration (a few warm-started SQP steps per sample) — the fast mode.",
    )
    max_iter: PositiveInt = Field(100, description="Iteration cap per solve (count).")
    tol: PositiveFloat = Field(1e-6, description="Convergence tolerance (dimensionless).")


class PlannerSettings(_Strict):
    """The ``planner`` section."""

    kind: Literal["mpc", "lawnmower", "greedy"] = Field(
        "mpc", description="Which planner: coverage MPC, lawnmower sweep, or greedy."
    )
    sample_time: PositiveFloat = Field(0.1, description="Sample time Ts (s). Thesis 2.5.1.")
    horizon: PositiveInt = Field(15, description="Prediction horizon N (steps). Thesis 2.5.1.")
    duration: PositiveFloat = Field(30.0, description="Mission duration T (s).")
    lambda_: PositiveFloat = Field(
        1.0,
        alias="lambda",
        description="Penalty weight λ of (2.11), normalised: the NLP uses λ·π r² max h so "
        "one value works across maps (dimensionless).",
    )
    gamma: PositiveFloat = Field(
        1.0,
        description="Exponent γ of the overlap penalty (2.18), normalised by r² "
        "(dimensionless; the NLP uses γ/r²).",
    )
    past: PastPenaltySettings = Field(default_factory=PastPenaltySettings)
    solver: SolverSettings = Field(default_factory=SolverSettings)
