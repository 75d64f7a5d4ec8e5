"""The paper's control law: the PD law with feed-forward, eq. (31), gains from eq. (35)-(36).

gamma_bar(k) = (eta_d(k+2) - 2 eta_d(k+1) + eta_d(k)) / T^2 - K_P (eta(k) - eta_d(k))
               - K_D / T (eta(k+1) - eta(k) - eta_d(k+1) + eta_d(k)),

with eta(k+1) predicted by eq. (26), and the torque of the compensator (30).
Exact on the paper's discrete plant (26)-(27); its GESO runs on eta (eq. (40)).
On a continuous plant use the sampling-consistent law
(:mod:`auvtrack.control.laws.sampled`), the default there.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import (
    check_prediction,
    law_compensator,
    law_refined_torque,
    pd_gains,
    pd_law_into,
)
from auvtrack.control.laws import register_law

__all__ = ["PaperLaw", "PaperLawRefined", "build"]


class PaperLaw(NamedTuple):
    """Gains of eq. (31): T [s], K_P [1/s^2], K_D [1/s] (6 each), and the torque refinement settings."""

    T: float
    K_P: np.ndarray
    K_D: np.ndarray


class PaperLawRefined(NamedTuple):
    """:class:`PaperLaw` with the one-interval torque refinement (iterations >= 1, RK4 sub-steps)."""

    T: float
    K_P: np.ndarray
    K_D: np.ndarray
    prediction_iterations: int
    prediction_substeps: int


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations: int | None = None,
          prediction_substeps: int = 4) -> PaperLaw:
    """The law for sampling time T [s] and error-dynamics eigenvalues (:func:`~auvtrack.control.computed_torque.pd_gains`).

    ``prediction_iterations`` (default 0: eq. (30) as printed) refines the torque
    over one interval (:func:`~auvtrack.control.computed_torque.refine_torque_into`).
    """
    iterations, substeps = check_prediction(0 if prediction_iterations is None else prediction_iterations,
                                            prediction_substeps)
    K_P, K_D = pd_gains(pd_eigenvalues, T)
    if iterations == 0:
        return PaperLaw(float(T), K_P, K_D)
    return PaperLawRefined(float(T), K_P, K_D, iterations, substeps)


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """Eq. (31) on eta(k), eta(k+1) and eta_d(k), eta_d(k+1), eta_d(k+2)."""
    pd_law_into(law.T, law.K_P, law.K_D, eta, eta1, ref_eta[0], ref_eta[1], ref_eta[2], out)


register_law("paper", {PaperLaw: (gamma, law_compensator), PaperLawRefined: (gamma, law_refined_torque)}, build, observer_model="position",
             description="the paper's PD law (31) with the compensator (30); its GESO on eta (40)")
