"""The paper's discrete plant, eq. (26)-(27): forward Euler with sampling time T."""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from auvtrack.model.integrators import euler_step_into
from auvtrack.plants import register_plant

__all__ = ["EulerStep"]


class EulerStep(NamedTuple):
    """Settings of the Euler plant: the sampling time T [s]."""

    T: float


@njit(cache=True, error_model="numpy", forceinline=True)
def step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """eta(k+1), nu(k+1) by eq. (26)-(27) with tau(k) + d(k) = ``tau_d``."""
    euler_step_into(model, plant.T, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work)


register_plant("euler", EulerStep, lambda T, substeps: EulerStep(float(T)), step, continuous=False,
               description="the paper's discrete model, eq. (26)-(27) (forward Euler)")
