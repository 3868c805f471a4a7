"""Small filter interfaces (in the spirit of Stone Soup's Predictor / Updater / Reducer).

A belief is a :class:`~uavmission.core.mixture.GaussianMixture` over the target state
(weights summing to one). Implementations are pure: they return new beliefs.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from uavmission.core.mixture import GaussianMixture


class Predictor(Protocol):
    r"""Propagates a belief one sample ahead: the prediction step (3.8).

    .. math::

        p(\mathbf{x}_{k+1} | \mathbf{Y}_k) = \int p(\mathbf{x}_{k+1} | \mathbf{x}_k) \,
        p(\mathbf{x}_k | \mathbf{Y}_k) \, d\mathbf{x}_k

    For a Gaussian-mixture belief and a linear model with a Gaussian-mixture process noise
    this is (3.21) in closed form; a nonlinear model is linearised about each mean
    (3.28)-(3.29).
    """

    def predict(self, belief: GaussianMixture) -> GaussianMixture:
        """The predicted belief p(x_{k+1} | Y_k).

        Parameters
        ----------
        belief : GaussianMixture
            The updated belief p(x_k | Y_k) over the target state, weights summing to one.

        Returns
        -------
        GaussianMixture
            The predicted belief (a new object).
        """
        ...


class Updater(Protocol):
    r"""Conditions a belief on what the sensor saw: the update step (3.7).

    .. math::

        p(\mathbf{x}_k | \mathbf{Y}_k) = \frac{p(\mathbf{y}_k | \mathbf{x}_k) \,
        p(\mathbf{x}_k | \mathbf{Y}_{k-1})}{p(\mathbf{y}_k | \mathbf{Y}_{k-1})}

    With a detection the likelihood is N(y_k; φ_k^e, R_v) (3.31) and the update is the
    Kalman update of every component (3.17)-(3.18); without one it is the "not seen" grid
    likelihood (3.33).
    """

    def update(self, belief: GaussianMixture, sensor_position: np.ndarray,
               measurement: np.ndarray | None) -> GaussianMixture:
        """The updated belief p(x_k | Y_k).

        Parameters
        ----------
        belief : GaussianMixture
            The predicted belief p(x_k | Y_{k−1}).
        sensor_position : numpy.ndarray
            The UAV's horizontal position φ_k^p (the footprint's centre), shape (2,).
        measurement : numpy.ndarray or None
            The measured target position y_k, shape (2,), or None when the target was not in
            the footprint (the "not seen" update).

        Returns
        -------
        GaussianMixture
            The updated belief (a new object).
        """
        ...


class Reducer(Protocol):
    r"""Bounds the number of components of a belief (thesis 3.3.3, Algorithm 1).

    Merging components i and j preserves the moments (3.22); Runnalls' cost (3.23) bounds
    the increase of the Kullback-Leibler divergence:

    .. math::

        c_{ij} = \tfrac12 \left((w_i + w_j) \log|\boldsymbol{\Sigma}_{ij}|
        - w_i \log|\boldsymbol{\Sigma}_i| - w_j \log|\boldsymbol{\Sigma}_j|\right)
    """

    def reduce(self, belief: GaussianMixture) -> GaussianMixture:
        """A belief with fewer components.

        Parameters
        ----------
        belief : GaussianMixture
            The belief to reduce.

        Returns
        -------
        GaussianMixture
            The reduced belief (a new object).
        """
        ...
