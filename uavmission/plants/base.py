"""The plant interface: ``step(state, command, dt) -> state``.

A plant is a pure function of its arguments (no hidden state), so callers can replay,
branch or vectorise runs. States and commands are flat float arrays whose layout each
plant documents (``state_size``, ``command_size``); disturbances that act on the
vehicle (wind) are passed to ``step`` as keyword arguments.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Plant(Protocol):
    """A vehicle model integrated over one zero-order-hold interval.

    The double integrator (2.26) and the quadrotor (2.21)-(2.25) implement it.  A plant is a
    pure function of its arguments, so callers can replay, branch or vectorise runs.

    Attributes
    ----------
    name : str
        The plant's name (the mission's ``simulation.plant`` value).
    state_size : int
        Length of the flat state vector.
    command_size : int
        Length of the flat command vector.
    """

    name: str
    state_size: int
    command_size: int

    def step(self, state: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
        r"""The state after holding ``command`` constant for ``dt`` seconds from ``state``.

        .. math::

            \mathbf{x}(t + \Delta t) = \mathbf{x}(t) + \int_t^{t + \Delta t}
            \mathbf{F}(\mathbf{x}(\tau), \mathbf{u}) \, d\tau

        Parameters
        ----------
        state : numpy.ndarray
            The state, shape (state_size,), in the plant's documented layout.
        command : numpy.ndarray
            The command held over the interval, shape (command_size,).
        dt : float
            Interval length Δt (s).

        Returns
        -------
        numpy.ndarray
            The new state, shape (state_size,).
        """
