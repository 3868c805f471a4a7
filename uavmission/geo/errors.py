"""The readers' error (file, feature, problem) and the optional-package guard."""

from __future__ import annotations

import importlib
from types import ModuleType

from uavmission.errors import RunError

GEO_EXTRA = "pip install 'uavmission[geo]'  (from a checkout: pip install -e '.[geo]')"


class GeoFileError(ValueError):
    """A problem with a geographic input file: which file, which feature, what is wrong.

    Parameters
    ----------
    file : str
        The file as the user named it.
    message : str
        What is wrong, in words.
    feature : str
        Which feature (``'feature 2 "pylon"'``, ``'geoFence.polygons[0]'``); "" for the
        whole file.
    """

    def __init__(self, file: str, message: str, feature: str = ""):
        self.file = file
        self.feature = feature
        self.message = message
        super().__init__(self.text())

    def text(self) -> str:
        """The one-line description: ``FILE: FEATURE: MESSAGE``.

        Returns
        -------
        str
        """
        return ": ".join(p for p in (self.file, self.feature, self.message) if p)


def require(module: str, what: str) -> ModuleType:
    """Import an optional package or fail in one line naming the extra that installs it.

    Parameters
    ----------
    module : str
        The module to import (``"shapely"``, ``"rasterio"``).
    what : str
        What needs it, for the message (``"reading GeoTIFF rasters"``).

    Returns
    -------
    types.ModuleType
        The imported module.

    Raises
    ------
    RunError
        When the package is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise RunError(f"{what} needs the optional package {module!r}, which is not "
                       f"installed; install the geo extra: {GEO_EXTRA}") from None
