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
    """Everything a coverage planner needs, in SI units and local ENU metres.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D uncertainty map h (2.1), weights summing to 1.
    radius : float
        Sensor footprint radius r (m) (2.3).
    max_speed : float
        v_max (m/s), the bound ‖C′x_j‖ ≤ v_max of (2.28).
    max_accel : float
        a_max (m/s²), the bound ‖u_j‖ ≤ a_max of (2.28).
    sample_time : float
        T_s (s) of the planning model (2.29).
    duration : float
        Mission duration T (s).
    start : numpy.ndarray
        Initial state x_0 = [x, y, vx, vy], shape (4,).
    bounds : tuple of float
        ``(xmin, ymin, xmax, ymax)`` of the grid the coverage metric H_k (2.20) is computed on.
    cell_size : float
        Side of a metric grid cell (m).
    area : numpy.ndarray or None, optional
        Counter-clockwise polygon vertices (V, 2) the UAV must stay inside; None: no area.
    no_fly_circles : tuple of tuple of float, optional
        ``(cx, cy, radius)`` of each circular no-fly zone (m).
    no_fly_polygons : tuple of numpy.ndarray, optional
        Vertices (V, 2) of each polygonal no-fly zone.
    holes : tuple of numpy.ndarray, optional
        Vertices (V, 2) of each hole of the area (never entered, like a no-fly polygon).
    """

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
    holes: tuple[np.ndarray, ...] = ()  # each (V, 2), inside the area, never entered

    @property
    def steps(self) -> int:
        """Number of planner steps K = round(T / T_s)."""
        return int(round(self.duration / self.sample_time))

    @cached_property
    def envelope(self) -> FlightEnvelope:
        """The flight envelope of these numbers: area, no-fly zones, limits, Ts."""
        return FlightEnvelope(self.max_speed, self.max_accel, self.sample_time, self.area,
                              tuple(self.no_fly_circles), tuple(self.no_fly_polygons),
                              holes=tuple(self.holes))

    @property
    def convex(self) -> bool:
        """True when the area (if any) is convex, has no holes and no zone is a polygon:
        the shapes the planners' linear constraints and circles describe exactly."""
        return self.envelope.convex and not self.holes and not self.no_fly_polygons


@dataclass
class StepResult:
    """Outcome of one planner step.

    Parameters
    ----------
    control : numpy.ndarray
        Acceleration u_k to apply now (m/s²), shape (2,).
    predicted : numpy.ndarray
        Predicted states x̂_{k,0..N}, shape (N + 1, 4); row 0 is the given state.
    success : bool, optional
        False when the solve failed and a fallback was used (default True).
    status : str, optional
        Solver status text (default ``"ok"``).
    solve_time_s : float, optional
        Wall-clock time of the step (s).
    iterations : int, optional
        Solver iterations.
    objective : float, optional
        Objective value J_k of the returned plan (NaN when not computed).
    extras : dict of str to float, optional
        Planner-specific figures logged with the step.
    """

    control: np.ndarray  # (2,) acceleration to apply now (m/s²)
    predicted: np.ndarray  # (N+1, 4) predicted states, row 0 = the given state
    success: bool = True  # False: the solve failed and a fallback was used
    status: str = "ok"  # solver status text
    solve_time_s: float = 0.0
    iterations: int = 0
    objective: float = float("nan")
    extras: dict[str, float] = field(default_factory=dict)


class CoveragePlanner(Protocol):
    r"""A step-wise coverage planner (MPC, lawnmower, greedy ...).

    It is reset once per mission and then asked, sample by sample, for the control to apply
    from the current (estimated) state.  The MPC solves (2.28) at every step k:

    .. math::

        \max_{\hat{\mathbf{U}}_k} J_k(\hat{\mathbf{X}}_k, \hat{\mathbf{U}}_k)
        \quad \text{s.t.} \quad \hat{\mathbf{x}}_{k,0} = \mathbf{x}_k, \;
        \hat{\mathbf{x}}_{k,j+1} = \mathbf{A}\hat{\mathbf{x}}_{k,j}
        + \mathbf{B}\hat{\mathbf{u}}_{k,j},
        \; \|\mathbf{C}'\hat{\mathbf{x}}_{k,j}\| \le v^{\max}, \;
        \|\hat{\mathbf{u}}_{k,j}\| \le a^{\max}

    Attributes
    ----------
    name : str
        The planner's name in summaries and logs.
    """

    name: str

    def reset(self, problem: CoverageProblem) -> None:
        """Prepare for a mission (build solvers once, precompute paths).

        Parameters
        ----------
        problem : CoverageProblem
            The mission to plan.
        """

    def observe(self, state: np.ndarray) -> None:
        """Record that the vehicle was at ``state`` without planning.

        Used when a plan slice is flown between solves (thesis 2.6.6), so the past-footprint
        penalty (2.14) still sees every visited position.

        Parameters
        ----------
        state : numpy.ndarray
            The visited state [x, y, vx, vy], shape (4,).
        """

    def step(self, state: np.ndarray) -> StepResult:
        """Observe ``state`` and return the control to apply from it.

        Parameters
        ----------
        state : numpy.ndarray
            The current (measured or estimated) state x_k = [x, y, vx, vy], shape (4,).

        Returns
        -------
        StepResult
            The control, the predicted horizon and the solver's figures.
        """
