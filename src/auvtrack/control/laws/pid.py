"""Fossen's nonlinear MIMO PID with gravity compensation, for trajectory tracking.

tau = g(eta) + J(eta)^T M_diag (a_d - K_p e - K_d e_dot - K_i z),    z(k+1) = z(k) + T e(k),

with e = eta - eta_d (angles wrapped), e_dot = v - v_d in the earth frame (v = J(eta) nu),
a_d the reference acceleration, and the gains by pole placement from the mass matrix:
M_diag = diag(M_11, ..., M_66) and, per DOF,

    K_p = omega^2,    K_d = 2 zeta omega,    K_i = (omega / 10) K_p

in acceleration units (the force gains are M_diag K_p, ...).  Without the feed-forward
and with eta_d constant this is the regulator of MSS ``PIDnonlinearMIMO`` (Fossen 2023),
whose derivative term -M_diag K_d nu is the body-frame form of J^T M_diag K_d e_dot for a
vehicle with M_11 = M_22.  Nothing of C(nu) or D(nu) is compensated: the integral takes
what the gravity compensation leaves.

References
----------
T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., Wiley,
2021: Algorithm 15.2 (MIMO nonlinear PID pole placement) and eq. (15.82).
T. I. Fossen, MSS toolbox, ``GNC/PIDnonlinearMIMO.m``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.laws import register_law
from auvtrack.control.laws.common import (
    bandwidth,
    check_iterations_unused,
    integral_start,
    per_dof,
    tracking_errors_into,
)
from auvtrack.model.dynamics import restoring_trig_into
from auvtrack.model.kinematics import J_inv_transpose_times_trig_into, J_transpose_times_trig_into, trig

__all__ = ["PidLaw", "build", "diagonal_input_inverse_into"]


class PidLaw(NamedTuple):
    """Gains [1/s^2, 1/s, 1/s^3] per DOF, the switches, and the state: rows z, e, e_dot, a_d, scratch."""

    T: float
    K_p: np.ndarray
    K_d: np.ndarray
    K_i: np.ndarray
    feedforward: float
    gravity: float
    state: np.ndarray


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations=None, prediction_substeps: int = 4,
          omega=None, zeta=None, integral_ratio=0.1, feedforward: bool = True,
          gravity_compensation: bool = True) -> PidLaw:
    """The PID for sampling time T [s].

    ``omega`` [rad/s] and ``zeta`` (one or 6 each) default to the poles whose images
    are ``pd_eigenvalues`` (:func:`~auvtrack.control.laws.common.bandwidth`);
    ``integral_ratio`` is K_i / (omega K_p) (Fossen: 1/10); ``feedforward`` adds a_d
    (false: the regulator as in MSS); ``gravity_compensation`` adds g(eta).
    """
    check_iterations_unused("pid", prediction_iterations)
    w0, z0 = bandwidth(pd_eigenvalues, T)
    w = per_dof("omega", omega, w0)
    z = per_dof("zeta", zeta, z0)
    ratio = per_dof("integral_ratio", integral_ratio, 0.1, strict=False)
    K_p = w * w
    return PidLaw(float(T), K_p, 2.0 * z * w, ratio * w * K_p, float(bool(feedforward)),
                  float(bool(gravity_compensation)), np.zeros((5, 6)))


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """out = a_d - K_p e - K_d e_dot - K_i z (earth frame, m/s^2 and rad/s^2); then z += T e."""
    s = law.state
    z, e, de, a_d = s[0], s[1], s[2], s[3]
    tracking_errors_into(law.T, eta, v, ref_eta, ref_rate, e, de, a_d)
    for i in range(6):
        out[i] = law.feedforward * a_d[i] - law.K_p[i] * e[i] - law.K_d[i] * de[i] - law.K_i[i] * z[i]
        z[i] += law.T * e[i]


@njit(cache=True, error_model="numpy", forceinline=True)
def torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau = g(eta) + J(eta)^T M_diag gamma."""
    f = law.state[4]
    M = model.M
    for i in range(6):
        f[i] = M[i, i] * gamma[i]
    J_transpose_times_trig_into(c0, f, tau)
    if law.gravity != 0.0:
        g = work[0]
        restoring_trig_into(model.restoring, c0, g)
        for i in range(6):
            tau[i] += g[i]


@njit(cache=True, error_model="numpy", forceinline=True)
def diagonal_input_inverse_into(model, c, tau, gravity, out, g):
    """out = M_diag^-1 J^-T (tau - gravity g(eta)): the acceleration a tau realises by tau = gravity g + J^T M_diag a."""
    for i in range(6):
        g[i] = 0.0
    if gravity != 0.0:
        restoring_trig_into(model.restoring, c, g)
    for i in range(6):
        g[i] = tau[i] - g[i]
    J_inv_transpose_times_trig_into(c, g, out)
    for i in range(6):
        out[i] /= model.M[i, i]


@njit(cache=True, error_model="numpy", forceinline=True)
def applied(law, model, eta, nu, eta1, tau, gamma_out, work):
    """The gamma a given tau realises by this law's own input map (:func:`diagonal_input_inverse_into`)."""
    diagonal_input_inverse_into(model, trig(eta), tau, law.gravity, gamma_out, work[0])


register_law("pid", {PidLaw: (gamma, torque, applied, integral_start)}, build, observer_model="velocity",
             description="Fossen's nonlinear MIMO PID with gravity compensation (Handbook 2021, Alg. 15.2)")
