"""Coverage planners behind one protocol (:mod:`uavmission.planners.base`).

``make_planner(settings)`` builds the planner ``settings.kind`` names: ``mpc`` (the
coverage MPC following a whole-map route; imported lazily because it loads CasADi),
``mpc-local`` (the coverage MPC without the route), ``lawnmower`` or ``greedy``. With
``planner.rollout.enabled`` (the default) ``mpc`` is the route MPC inside a rollout over
the greedy (:mod:`uavmission.planners.rollout`). The
thesis' form is ``formulation: thesis`` of either MPC kind (it has no beyond-horizon
terms for a route to steer, so both build the same planner).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from uavmission.config.planner import PlannerSettings
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.planners.greedy import GreedyPlanner, GreedySettings
from uavmission.planners.lawnmower import LawnmowerPlanner, LawnmowerSettings

PLANNER_KINDS = ("mpc", "mpc-local", "lawnmower", "greedy")

__all__ = [
    "PLANNER_KINDS",
    "CoveragePlanner",
    "CoverageProblem",
    "GreedyPlanner",
    "GreedySettings",
    "LawnmowerPlanner",
    "LawnmowerSettings",
    "StepResult",
    "make_planner",
]


def _section(settings: PlannerSettings, name: str, cls: type) -> Any:
    """Optional ``settings.<name>`` section (a model or a mapping) as the dataclass ``cls``."""
    section = getattr(settings, name, None)
    if section is None:
        return cls()
    data = section.model_dump() if hasattr(section, "model_dump") else dict(section)
    known = {f.name for f in fields(cls)}
    return cls(**{k: v for k, v in data.items() if k in known})


def make_planner(settings: PlannerSettings, kind: str | None = None) -> CoveragePlanner:
    """The planner for ``kind`` (default ``settings.kind``), configured by ``settings``."""
    which = settings.kind if kind is None else kind
    if which == "mpc" and settings.formulation == "extended":
        from uavmission.planners.route_mpc import RouteMPC

        if not settings.rollout.enabled:
            return RouteMPC(settings)
        from uavmission.planners.rollout import with_rollout

        return with_rollout(RouteMPC(settings), settings)
    if which in ("mpc", "mpc-local"):
        from uavmission.planners.coverage_mpc import CoverageMPC

        mpc = CoverageMPC(settings)
        mpc.name = which
        return mpc
    if which == "lawnmower":
        return LawnmowerPlanner(settings.horizon, _section(settings, "lawnmower",
                                                           LawnmowerSettings))
    if which == "greedy":
        return GreedyPlanner(settings.horizon, _section(settings, "greedy", GreedySettings))
    raise ValueError(f"unknown planner kind {which!r}; expected one of {', '.join(PLANNER_KINDS)}")
