"""Exception classes of auvtrack.

Every error raised on bad input says what was wrong and what is allowed.  The
classes derive from :class:`AuvtrackError` (and from :class:`ValueError` where
the fault is a bad value) so that callers can catch them together.

An error that concerns one parameter, command-line flag or scenario entry
carries it: ``exc.field`` is its name (``"eta_std"``, ``"--runs"``,
``"controller.observer.eigenvalues"``), ``exc.value`` the offending value and
``exc.allowed`` what is allowed, so that a caller attributes the error without
reading its text.

Examples
--------
>>> exc = ConfigurationError(field="--runs", value=0, allowed="an integer >= 1")
>>> str(exc), exc.field, exc.value
('--runs = 0; allowed: an integer >= 1', '--runs', 0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = [
    "validation_error",
    "AuvtrackError",
    "VehicleFileError",
    "SensorFileError",
    "SingularityError",
    "PlanningError",
    "PlanningWarning",
    "ControllerDesignError",
    "ObserverDesignError",
    "SimulationError",
    "ConfigurationError",
    "MISSING",
    "plain_value",
    "format_value",
    "describe",
]


class _Missing:
    """The value of an entry that is not there (or of an error that concerns no single value)."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "MISSING"

    def __reduce__(self):
        return (_Missing, ())


#: ``exc.value`` of an error about an entry that is missing, or about no single value.
MISSING = _Missing()


def plain_value(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays as Python numbers and lists, tuples as lists.

    Examples
    --------
    >>> import numpy as np
    >>> plain_value((np.float64(0.5), np.arange(2)))
    [0.5, [0, 1]]
    """
    if hasattr(value, "tolist") and callable(value.tolist):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain_value(v) for v in value]
    if isinstance(value, Mapping):
        return {k: plain_value(v) for k, v in value.items()}
    return value


def format_value(value: Any, limit: int = 120) -> str:
    """``value`` as a message shows it: plain Python numbers and lists (never ``np.float64(...)``), at most
    ``limit`` characters."""
    text = repr(plain_value(value))
    return text if len(text) <= limit else text[: limit - 5] + " ...]"


def describe(field: str, value: Any = MISSING, problem: str | None = None, allowed: str | None = None) -> str:
    """The message ``"field = value: problem; allowed: allowed"`` (``"field is missing"`` without a value).

    Examples
    --------
    >>> describe("w_max", -0.4, "out of range", "a number > 0")
    'w_max = -0.4: out of range; allowed: a number > 0'
    """
    text = f"{field} is missing" if value is MISSING else f"{field} = {format_value(value)}"
    if problem:
        text += f": {problem}"
    if allowed:
        text += f"; allowed: {allowed}"
    return text


def _rebuild(cls, args, state):
    exc = cls.__new__(cls)
    Exception.__init__(exc, *args)
    exc.__dict__.update(state)
    return exc


class AuvtrackError(Exception):
    """Base class of every error auvtrack raises on purpose.

    Parameters
    ----------
    message : str, optional
        The message; default: built by :func:`describe` from the fields below.
    field : str, optional
        The parameter, command-line flag or scenario key path the error concerns.
    value : object, optional
        The offending value (:data:`MISSING` if the entry is missing or there is no single value).
    problem : str, optional
        What is wrong with it.
    allowed : str, optional
        What is allowed.

    Attributes
    ----------
    field, value, problem, allowed
        As given (None, or :data:`MISSING` for ``value``, when not given).
    """

    def __init__(self, message: str | None = None, *, field: str | None = None, value: Any = MISSING,
                 problem: str | None = None, allowed: str | None = None):
        if message is None:
            message = describe(field or "value", value, problem, allowed)
        super().__init__(message)
        self.field, self.value, self.problem, self.allowed = field, value, problem, allowed

    def __reduce__(self):  # keep the attributes across processes (pickling)
        return (_rebuild, (type(self), self.args, dict(self.__dict__)))


class VehicleFileError(AuvtrackError, ValueError):
    """A vehicle parameter file is missing, malformed or holds an invalid value."""


class SensorFileError(AuvtrackError, ValueError):
    """A sensor file is missing, malformed or holds an invalid value."""


class SingularityError(AuvtrackError, ValueError):
    """The Euler-angle transformation J(eta) is singular (pitch at +-90 degrees)."""


class PlanningError(AuvtrackError, ValueError):
    """Way-points, speeds or planner settings that no valid path can be built from."""


class PlanningWarning(UserWarning):
    """A path that was planned but may not be what the way-points meant (it strays far from their polyline)."""


class ControllerDesignError(AuvtrackError, ValueError):
    """Controller gains requested from eigenvalues that give no stable design."""


class ObserverDesignError(AuvtrackError, ValueError):
    """Observer order or eigenvalues that cannot be placed."""


class SimulationError(AuvtrackError):
    """A simulation could not be set up or run."""


class ConfigurationError(AuvtrackError, ValueError):
    """A CLI flag, scenario entry or constructor argument is out of range."""


def validation_error(source: str, exc) -> ConfigurationError:
    """The first problem of a pydantic ``ValidationError`` as one line: ``source: key = value: what is allowed``."""
    err = exc.errors()[0]
    key = ".".join(str(p) for p in err["loc"]) or "(top level)"
    msg = err["msg"].removeprefix("Value error, ")
    given = f" = {err['input']!r}" if "input" in err and not isinstance(err["input"], dict) else ""
    return ConfigurationError(f"{source}: {key}{given}: {msg}", field=key)
