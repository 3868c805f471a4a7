"""Mission texts and helpers shared by the config tests."""

from __future__ import annotations

MINIMAL = """\
name: test mission
vehicle:
  max_speed: 4.0
  max_accel: 4.0
sensor:
  footprint_radius: 1.0
start:
  position: [1.0, 1.0]
map:
  components:
    - weight: 1.0
      mean: [5.0, 5.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]
"""


def line_of(text: str, marker: str) -> int:
    """1-based number of the first line of ``text`` containing ``marker``."""
    for number, line in enumerate(text.splitlines(), start=1):
        if marker in line:
            return number
    raise AssertionError(f"{marker!r} not in text")
