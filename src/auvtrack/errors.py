"""Exception classes of auvtrack.

Every error raised on bad input says what was wrong and what is allowed.  The
classes derive from :class:`AuvtrackError` (and from :class:`ValueError` where
the fault is a bad value) so that callers can catch them together.
"""

from __future__ import annotations

__all__ = [
    "AuvtrackError",
    "VehicleFileError",
    "SingularityError",
    "PlanningError",
    "ControllerDesignError",
    "ObserverDesignError",
    "SimulationError",
    "ConfigurationError",
]


class AuvtrackError(Exception):
    """Base class of every error auvtrack raises on purpose."""


class VehicleFileError(AuvtrackError, ValueError):
    """A vehicle parameter file is missing, malformed or holds an invalid value."""


class SingularityError(AuvtrackError, ValueError):
    """The Euler-angle transformation J(eta) is singular (pitch at +-90 degrees)."""


class PlanningError(AuvtrackError, ValueError):
    """Way-points, speeds or planner settings that no valid path can be built from."""


class ControllerDesignError(AuvtrackError, ValueError):
    """Controller gains requested from eigenvalues that give no stable design."""


class ObserverDesignError(AuvtrackError, ValueError):
    """Observer order or eigenvalues that cannot be placed."""


class SimulationError(AuvtrackError):
    """A simulation could not be set up or run."""


class ConfigurationError(AuvtrackError, ValueError):
    """A CLI flag, scenario entry or constructor argument is out of range."""
