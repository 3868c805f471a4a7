"""The per-step record every output sink consumes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from uavmission.planners.base import StepResult
from uavmission.vehicles.base import VehicleSnapshot


@dataclass(frozen=True)
class TargetStep:
    """What the target part knew at one sample (search and track, thesis chapter 3).

    Parameters
    ----------
    truth : numpy.ndarray
        (4,) the true target state [x, y, vx, vy].
    measurement : numpy.ndarray or None
        (2,) the position measurement (3.4) when the target was in the footprint.
    belief : GaussianMixture
        The updated and reduced belief p(x_k | Y_k).
    filter_ms : float
        Wall time of the filter update and reduction (NaN without timing).
    in_region : bool
        Whether the truth lies in the belief's 95 % highest-density region.
    """

    truth: np.ndarray
    measurement: np.ndarray | None
    belief: Any
    filter_ms: float
    in_region: bool

    @property
    def detected(self) -> bool:
        """Whether the target was seen at this sample."""
        return self.measurement is not None


@dataclass(frozen=True)
class StepRecord:
    """One row of a run: the state at ``t`` and what was done over [t, t + Ts).

    Parameters
    ----------
    k : int
        Sample index (t = k Ts).
    t : float
        Time (s).
    state : numpy.ndarray
        (4,) true state [x, y, vx, vy] at t.
    accel : numpy.ndarray
        (2,) acceleration over the sample: the command on the ideal model (``plan``),
        the realised Δv / Ts when flown (``simulate``); zero on the closing row.
    coverage : float
        H_k (2.20) at t: map mass inside the union of the footprints up to t.
    solve : StepResult or None
        The planner's answer when it was asked at this sample.
    predicted : numpy.ndarray or None
        (N + 1, 4) the horizon shown in the log.
    fallback : bool
        The planner's control was replaced (a limit, or a hold without a plan).
    estimate : numpy.ndarray or None
        (4,) the navigation estimate at t (flown runs).
    reference : tuple or None
        ((x, y, z), (vx, vy, vz)) the controller's reference at t (flown runs).
    estimate_z : float or None
        The altitude estimate at t (m; flown runs).
    vehicle : VehicleSnapshot or None
        Altitude, attitude and motors at t (flown runs).
    wind : list of float or None
        Wind velocity at t (flown runs).
    target : TargetStep or None
        The target part's view (search and track).
    final : bool
        The closing row: the state reached by the last control, nothing applied.
    """

    k: int
    t: float
    state: np.ndarray
    accel: np.ndarray
    coverage: float
    solve: StepResult | None = None
    predicted: np.ndarray | None = None
    fallback: bool = False
    estimate: np.ndarray | None = None
    reference: tuple | None = None
    estimate_z: float | None = None
    vehicle: VehicleSnapshot | None = None
    wind: list[float] | None = None
    target: TargetStep | None = None
    final: bool = False

    @property
    def flown(self) -> bool:
        """Whether the row comes from a flown run (estimate, reference, vehicle)."""
        return self.estimate is not None
