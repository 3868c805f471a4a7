"""Planner interface: a coverage problem in plain numbers, and step-wise planners.

A planner is reset once per mission and then asked, sample by sample, for the
control to apply from the current (estimated) state. ``observe`` records a
visited position without solving (used when a plan slice is flown between
solves, thesis 2.6.6). Every planner returns its predicted states so that
callers can log the horizon or take setpoints from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np

from uavmission.core.envelope import FlightEnvelope
from uavmission.core.mixture import GaussianMixture


@dataclass(frozen=True)
class CoverageProblem:
    """Everything a coverage planner needs, in SI units, local ENU metres."""

    mixture: GaussianMixture  # 2-D uncertainty map h (2.1), weights sum to 1
    radius: float  # sensor footprint radius r (m) (2.3)
    max_speed: float  # v_max (m/s)
    max_accel: float  # a_max (m/s²)
    sample_time: float  # Ts (s)
    duration: float  # T (s)
    start: np.ndarray  # (4,) [x, y, vx, vy]
    bounds: tuple[float, float, float, float]  # (xmin, ymin, xmax, ymax) of the metric grid
    cell_size: float  # metric grid cell (m)
    area: np.ndarray | None = None  # (V, 2) polygon vertices (CCW) the UAV stays inside
    no_fly_circles: tuple[tuple[float, float, float], ...] = ()  # (cx, cy, radius)
    no_fly_polygons: tuple[np.ndarray, ...] = ()  # each (V, 2)

    @property
    def steps(self) -> int:
        """Number of planner steps K = round(T / Ts)."""
        return int(round(self.duration / self.sample_time))

    @cached_property
    def envelope(self) -> FlightEnvelope:
        """The flight envelope of these numbers: area, no-fly zones, limits, Ts."""
        return FlightEnvelope(self.max_speed, self.max_accel, self.sample_time, self.area,
                              tuple(self.no_fly_circles), tuple(self.no_fly_polygons))


@dataclass
class StepResult:
    """Outcome of one planner step."""

    control: np.ndarray  # (2,) acceleration to apply now (m/s²)
    predicted: np.ndarray  # (N+1, 4) predicted states, row 0 = the given state
    success: bool = True  # False: the solve failed and a fallback was used
    status: str = "ok"  # solver status text
    solve_time_s: float = 0.0
    iterations: int = 0
    objective: float = float("nan")
    extras: dict[str, float] = field(default_factory=dict)


class CoveragePlanner(Protocol):
    """A step-wise coverage planner (MPC, lawnmower, greedy ...)."""

    name: str

    def reset(self, problem: CoverageProblem) -> None:
        """Prepare for a mission (build solvers once, precompute paths)."""

    def observe(self, state: np.ndarray) -> None:
        """Record that the vehicle was at ``state`` (4,) without planning."""

    def step(self, state: np.ndarray) -> StepResult:
        """Observe ``state`` (4,) and return the control to apply from it."""
