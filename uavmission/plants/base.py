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
    """A vehicle model integrated over one zero-order-hold interval."""

    name: str
    state_size: int
    command_size: int

    def step(self, state: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
        """State after holding ``command`` constant for ``dt`` seconds from ``state``."""
