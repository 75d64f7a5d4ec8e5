"""One sampling interval of the equations of motion (1): the integrators plants and laws share.

``euler_step_into`` is the paper's discrete model, eq. (26)-(27); ``rk4_step_into``
integrates the continuous model (1) with classic Runge-Kutta 4 under a held input
(zero-order hold).  The plants (:mod:`auvtrack.plants`) step the vehicle with
them, and the sampling-consistent law (:mod:`auvtrack.control.laws.sampled`)
predicts one interval of its model with the same RK4 step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auvtrack.model.dynamics import acceleration_trig_into
from auvtrack.model.kinematics import J_times_trig_into, trig

__all__ = ["WORK_ROWS", "plant_work", "euler_step_into", "rk4_step_into"]

#: Vectors of the scratch space a plant step needs (see :func:`plant_work`).
WORK_ROWS = 13


def plant_work() -> np.ndarray:
    """Scratch space for one plant step (:data:`WORK_ROWS` rows of 6), allocated once by the caller."""
    return np.zeros((WORK_ROWS, 6))


@njit(cache=True, error_model="numpy", forceinline=True)
def euler_step_into(model, T, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """One step of the paper's discrete model, eq. (26)-(27).

    eta(k+1) = eta(k) + T J(eta(k)) nu(k)
    nu(k+1)  = nu(k) - T M^-1 (C(nu(k)) + D(nu(k))) nu(k) - T M^-1 g(eta(k)) + T M^-1 (tau(k) + d(k))

    ``c`` is :func:`~auvtrack.model.kinematics.trig` of eta(k) (the caller has it: the
    loop shares it with the control step), ``tau_d`` is tau(k) + d(k).
    ``eta_out``/``nu_out`` may not alias the inputs.
    """
    acc = work[0]
    acceleration_trig_into(model, c, nu, nu_c, tau_d, acc, work[1])
    J_times_trig_into(c, nu, eta_out)
    for i in range(6):
        eta_out[i] = eta[i] + T * eta_out[i]
        nu_out[i] = nu[i] + T * acc[i]


@njit(cache=True, error_model="numpy", forceinline=False)   # a call: one interval of RK4 is microseconds
def rk4_step_into(model, T, substeps, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """Integrate eq. (1) over one sampling interval T with tau + d held (zero-order hold).

    Classic fourth-order Runge-Kutta in ``substeps`` equal sub-steps of h = T / substeps
    on the state (eta, nu), with eta_dot = J(eta) nu and nu_dot from eq. (1); ``c`` is
    :func:`~auvtrack.model.kinematics.trig` of eta (the first stage's).
    """
    h = T / substeps
    e, v, et, vt, f = work[0], work[1], work[2], work[3], work[4]
    ke, kv = work[5:9], work[9:13]
    for i in range(6):
        e[i] = eta[i]
        v[i] = nu[i]
    cs = (c[0], c[1], c[2], c[3], c[4], c[5])
    for sub in range(substeps):
        if sub > 0:
            cs = trig(e)
        J_times_trig_into(cs, v, ke[0])
        acceleration_trig_into(model, cs, v, nu_c, tau_d, kv[0], f)
        for stage in range(1, 4):
            w = 0.5 * h if stage < 3 else h
            for i in range(6):
                et[i] = e[i] + w * ke[stage - 1][i]
                vt[i] = v[i] + w * kv[stage - 1][i]
            cs = trig(et)
            J_times_trig_into(cs, vt, ke[stage])
            acceleration_trig_into(model, cs, vt, nu_c, tau_d, kv[stage], f)
        for i in range(6):
            e[i] += h / 6.0 * (ke[0][i] + 2.0 * ke[1][i] + 2.0 * ke[2][i] + ke[3][i])
            v[i] += h / 6.0 * (kv[0][i] + 2.0 * kv[1][i] + 2.0 * kv[2][i] + kv[3][i])
    for i in range(6):
        eta_out[i] = e[i]
        nu_out[i] = v[i]
