"""Small filter interfaces (in the spirit of Stone Soup's Predictor / Updater / Reducer).

A belief is a :class:`~uavmission.core.mixture.GaussianMixture` over the target state
(weights summing to one). Implementations are pure: they return new beliefs.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from uavmission.core.mixture import GaussianMixture


class Predictor(Protocol):
    """Propagates a belief one sample ahead (3.8), e.g. (3.21) or (3.28)–(3.29)."""

    def predict(self, belief: GaussianMixture) -> GaussianMixture: ...


class Updater(Protocol):
    """Conditions a belief on what the sensor saw at ``sensor_position`` (3.7).

    ``measurement`` is the measured target position, or ``None`` when the target was not
    in the footprint (the "not seen" update).
    """

    def update(self, belief: GaussianMixture, sensor_position: np.ndarray,
               measurement: np.ndarray | None) -> GaussianMixture: ...


class Reducer(Protocol):
    """Bounds the number of components (3.3.3)."""

    def reduce(self, belief: GaussianMixture) -> GaussianMixture: ...
