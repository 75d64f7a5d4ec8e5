"""No observer: PD alone (the paper's comparison case, Fig. 9-12)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.observers import register_observer

__all__ = ["NoObserver"]


class NoObserver(NamedTuple):
    """No observer; T [s] is kept for a uniform record."""

    T: float


@njit(cache=True, error_model="numpy", inline="always")
def start(obs, z, eta, nu, v):
    """Nothing to initialise."""


@njit(cache=True, error_model="numpy", inline="always")
def correct(obs, z, t, model, c1, d, gamma, dhat):
    """gamma unchanged; no estimate (dhat = 0)."""
    for i in range(6):
        dhat[i] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def update(obs, z, eta, v, gamma):
    """Nothing to advance."""


register_observer("none", lambda settings, T, model: (NoObserver(float(T)), None), {NoObserver: (start, correct, update)},
                  lambda record: (np.zeros(6),), description="no observer: PD alone")
