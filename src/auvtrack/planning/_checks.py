"""Input checks shared by the planning modules: each error names the field and what is allowed."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError, format_value

__all__ = ["finite_float", "positive_float", "finite_array", "MIN_LEG_LENGTH", "short_leg", "short_leg_error"]

#: the shortest leg [m]: way-points closer than this are one point, a zero-length leg, which every planner
#: (batch, online, the scenario check) refuses and a MAVLink mission takes as a repeated item
MIN_LEG_LENGTH = 1e-3


def finite_float(value: object, name: str) -> float:
    """``value`` as a float; PlanningError naming ``name`` unless it is a finite number."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise PlanningError(f"{name} must be a finite number, got {format_value(value)}", field=name) from None
    if not math.isfinite(x):
        raise PlanningError(f"{name} must be a finite number, got {format_value(value)}", field=name)
    return x


def positive_float(value: object, name: str) -> float:
    """``value`` as a float; PlanningError naming ``name`` unless it is finite and > 0."""
    x = finite_float(value, name)
    if x <= 0.0:
        raise PlanningError(f"{name} must be > 0, got {format_value(value)}", field=name)
    return x


def finite_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a float array; PlanningError naming ``name`` unless all entries are finite."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"{name} must be numeric, got {format_value(value)}", field=name) from None
    if not np.all(np.isfinite(arr)):
        raise PlanningError(f"{name} must be finite, got {format_value(value)}", field=name)
    return arr


def short_leg(a, b) -> bool:
    """Whether the leg from way-point a to b (x, y, z) [m] is shorter than :data:`MIN_LEG_LENGTH`."""
    return math.dist([float(v) for v in a[:3]], [float(v) for v in b[:3]]) < MIN_LEG_LENGTH


def short_leg_error(index: int, point, previous) -> PlanningError:
    """The error for way-point ``index`` too close to the one before (see :func:`short_leg`)."""
    d = math.dist([float(v) for v in point[:3]], [float(v) for v in previous[:3]])
    values = [float(v) for v in point[:3]]
    return PlanningError(f"way-point {index} = {values!r} is {d:.3g} m from way-point {index - 1} (a zero-length "
                         f"leg); allowed: at least {MIN_LEG_LENGTH:g} m from the way-point before",
                         field=f"waypoints[{index}]")
