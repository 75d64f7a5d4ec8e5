"""Statistics that count every run: a failed run is a result, never dropped.

A run *fails* when it diverged (the state left the sound range) or lost track (a position
error beyond a bound, :data:`~auvtrack.sim.engine.LOST_POSITION_M` = 10 m unless the study sets
another, or an attitude error beyond :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`).  In every table of the
studies (Monte Carlo, robustness) its errors count as +inf: a percentile is an order
statistic over *all* runs (``method="inverted_cdf"``, the value of one run), so a percentile
that falls on a failed run is "failed" in the tables and ``null`` in JSON, and the failure
rate is the first column.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["run_failed", "percentiles_counting_failures", "cell", "FAILED", "HEADER_NOTE"]

#: how a failed value is printed
FAILED = "failed"
#: the line every table of percentiles carries
HEADER_NOTE = ("percentiles over all runs; a failed run (diverged, or tracking lost) counts as +inf, "
               "so a percentile that falls on one reads 'failed'")


def run_failed(metrics: dict) -> bool:
    """Whether the run of these metrics (:meth:`~auvtrack.sim.engine.SimulationResult.metrics`) failed."""
    return bool(metrics.get("diverged") or metrics.get("tracking_lost"))


def percentiles_counting_failures(values: Sequence[float], failed: Sequence[bool], percentiles) -> list[float]:
    """The percentiles of ``values`` over every run, a failed run's value replaced by +inf.

    Non-finite values of runs not marked failed count as failures too (an error that is not a
    number is not a success).  An empty sample gives NaN for every percentile.
    """
    v = np.array([math.inf if f or not math.isfinite(x) else float(x) for x, f in zip(values, failed)], dtype=float)
    if not len(v):
        return [math.nan] * len(tuple(percentiles))
    return [float(x) for x in np.percentile(v, percentiles, method="inverted_cdf")]


def cell(value: float, fmt: str = ".3g", width: int = 0) -> str:
    """``value`` formatted, or ``failed`` for +inf, right-aligned in ``width``."""
    text = FAILED if value == math.inf else ("n/a" if not math.isfinite(value) else format(value, fmt))
    return f"{text:>{width}}" if width else text
