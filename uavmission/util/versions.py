"""Versions of Python and the packages a run depends on, for summaries and logs."""

from __future__ import annotations

import platform
from importlib import metadata

PACKAGES = (
    "uavmission", "numpy", "scipy", "casadi", "pydantic", "pyyaml", "typer", "mcap",
    "matplotlib", "pymap3d",
)  # fmt: skip


def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """{"python": "3.11.x", package: version or "not installed"} (looked up, not imported)."""
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
