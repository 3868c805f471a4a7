"""The planners' :class:`~uavmission.planners.base.CoverageProblem` from a mission: the
conversion lives next to the component (:mod:`uavmission.planners.problem`); these are
the names the use cases and library callers import."""

from uavmission.planners.problem import (
    CELLS_PER_RADIUS,
    check_overrides,
    coverage_problem,
)

__all__ = ["CELLS_PER_RADIUS", "check_overrides", "coverage_problem"]
