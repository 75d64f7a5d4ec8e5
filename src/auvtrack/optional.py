"""Optional dependencies: a clear error naming the extra to install when one is missing.

The core install (numpy, scipy, numba, pydantic) runs the controller and the
simulator.  Figures need ``auvtrack[plot]``, NetCDF results ``auvtrack[netcdf]``,
Dask clusters ``auvtrack[cluster]``; ``auvtrack[all]`` has everything.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from auvtrack.errors import AuvtrackError

__all__ = ["MissingDependencyError", "require"]


class MissingDependencyError(AuvtrackError, ImportError):
    """A feature needs a package of an optional extra that is not installed."""


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module``, or raise :class:`MissingDependencyError` naming the ``extra`` to install.

    Examples
    --------
    >>> require("math", "plot", "figures").pi > 3
    True
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(
            f"{feature} need the package {module.split('.')[0]!r}, which is not installed; "
            f"install it with: python -m pip install 'auvtrack[{extra}]'",
            field=extra) from None
