"""A measured disturbance fed forward, eq. (37): gamma = gamma_bar - J(eta(k+1)) M^-1 d(k)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.observers import register_observer
from auvtrack.control.observers.none import no_start, no_update
from auvtrack.model.kinematics import J_times_trig_into

__all__ = ["MeasuredDisturbance"]


class MeasuredDisturbance(NamedTuple):
    """Feed-forward of the measured input disturbance; T [s]."""

    T: float


@njit(cache=True, error_model="numpy", forceinline=True)
def correct(obs, z, t, model, c1, d, gamma, dhat):
    """Eq. (37) with the controller's M^-1; dhat is d itself."""
    Mi = model.M_inv
    vec, vec2 = z[0], z[1]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += Mi[i, j] * d[j]
        vec[i] = acc
    J_times_trig_into(c1, vec, vec2)
    for i in range(6):
        gamma[i] -= vec2[i]                                              # eq. (37)
        dhat[i] = d[i]


register_observer("measured", lambda settings, T, model: (MeasuredDisturbance(float(T)), None),
                  {MeasuredDisturbance: (no_start, correct, no_update)}, lambda record: (np.zeros(6), np.zeros(6)),
                  description="the measured disturbance fed forward, eq. (37)")
