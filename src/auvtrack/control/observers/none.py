"""No observer: PD alone (the paper's comparison case, Fig. 9-12)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.observers import register_observer

__all__ = ["NoObserver", "no_start", "no_update"]


class NoObserver(NamedTuple):
    """No observer; T [s] is kept for a uniform record."""

    T: float


@njit(cache=True, error_model="numpy", forceinline=True)
def no_start(obs, z, eta, nu, v):
    """Nothing to initialise (the ``start`` kernel of an observer without state)."""


@njit(cache=True, error_model="numpy", forceinline=True)
def correct(obs, z, t, model, c1, d, gamma, dhat):
    """gamma unchanged; no estimate (dhat = 0)."""
    for i in range(6):
        dhat[i] = 0.0


@njit(cache=True, error_model="numpy", forceinline=True)
def no_update(obs, z, eta, v, gamma):
    """Nothing to advance (the ``update`` kernel of an observer without state)."""


register_observer("none", lambda settings, T, model: (NoObserver(float(T)), None), {NoObserver: (no_start, correct, no_update)},
                  lambda record: (np.zeros(6),), description="no observer: PD alone")
