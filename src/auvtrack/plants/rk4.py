"""The continuous vehicle: eq. (1) integrated with RK4 under zero-order hold."""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from auvtrack.model.integrators import rk4_step_into
from auvtrack.plants import register_plant

__all__ = ["RK4Step"]


class RK4Step(NamedTuple):
    """Settings of the RK4 plant: sampling time T [s] and RK4 sub-steps per interval."""

    T: float
    substeps: int


@njit(cache=True, error_model="numpy", forceinline=True)
def step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """Eq. (1) over one interval with tau + d = ``tau_d`` held, ``plant.substeps`` RK4 sub-steps."""
    rk4_step_into(model, plant.T, plant.substeps, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work)


register_plant("rk4", RK4Step, lambda T, substeps: RK4Step(float(T), int(substeps)), step, continuous=True,
               description="eq. (1), RK4 in fixed sub-steps under zero-order hold (a continuous vehicle)")
