"""Input checks shared by the planning modules: each error names the field and what is allowed."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError, format_value

__all__ = ["finite_float", "positive_float", "finite_array"]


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
