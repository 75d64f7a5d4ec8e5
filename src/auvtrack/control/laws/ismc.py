"""Integral sliding-mode control with a boundary layer, on the model-based equivalent control.

Per DOF, in the earth frame, with e = eta - eta_d (angles wrapped) and e_dot = v - v_d:

    s = e_dot + 2 lambda e + lambda^2 integral(e),
    gamma = a_d - 2 lambda e_dot - lambda^2 e - K sat(s / phi),

so that on the model s_dot = -K sat(s / phi): s reaches the boundary layer |s| <= phi in
finite time and decays in it at the rate K / phi; on s = 0 the error obeys
(p + lambda)^2 integral(e) = 0.  The integral term makes a constant disturbance a
shift of the integral instead of a steady error.  The torque realising gamma is the
model's equivalent control, eq. (30) (refined over one interval as for the
sampling-consistent law, :func:`~auvtrack.control.computed_torque.refine_torque_into`).
sat is the unit saturation (the boundary layer against chattering).  A constant disturbance
is rejected while its acceleration stays below K: inside the layer the law is linear with
the integral's gain lambda^2 K / phi; beyond it sat is +-1 and the excess remains as the
offset of a PD law, (d / M - K) / lambda^2.

References
----------
T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., Wiley,
2021, ch. 16 (sliding-mode control: the integral sliding surface and the boundary layer).
J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991, ch. 7.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import check_prediction, law_refined_torque
from auvtrack.control.laws import register_law
from auvtrack.control.laws.common import bandwidth, integral_start, per_dof, tracking_errors_into

__all__ = ["IsmcLaw", "build"]


class IsmcLaw(NamedTuple):
    """lambda [rad/s], K [m/s^2, rad/s^2], phi [m/s, rad/s] per DOF; refinement; state rows: integral, e, e_dot, a_d."""

    T: float
    lam: np.ndarray
    K: np.ndarray
    phi: np.ndarray
    prediction_iterations: int
    prediction_substeps: int
    state: np.ndarray


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations=None, prediction_substeps: int = 4,
          surface_omega=None, switching_gain=0.5, boundary_layer=None) -> IsmcLaw:
    """The law for sampling time T [s].

    ``surface_omega`` (lambda [rad/s]) defaults to the natural frequency of the poles
    whose images are ``pd_eigenvalues``; ``switching_gain`` K (default 0.5 m/s^2,
    rad/s^2 per DOF: the acceleration bound of the disturbance it dominates);
    ``boundary_layer`` phi defaults to K / (2 lambda), a layer inside which s decays at
    twice the surface's rate.  ``prediction_iterations`` (default 3) as for the
    sampling-consistent law.
    """
    iterations, substeps = check_prediction(3 if prediction_iterations is None else prediction_iterations,
                                            prediction_substeps)
    w0, _ = bandwidth(pd_eigenvalues, T)
    lam = per_dof("surface_omega", surface_omega, w0)
    K = per_dof("switching_gain", switching_gain, 0.5, strict=False)
    phi = per_dof("boundary_layer", boundary_layer, np.maximum(K, 1e-12) / (2.0 * lam))
    return IsmcLaw(float(T), lam, K, phi, iterations, substeps, np.zeros((4, 6)))


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """gamma = a_d - 2 lambda e_dot - lambda^2 e - K sat(s / phi); then the integral += T e."""
    st = law.state
    z, e, de, a_d = st[0], st[1], st[2], st[3]
    tracking_errors_into(law.T, eta, v, ref_eta, ref_rate, e, de, a_d)
    for i in range(6):
        lam = law.lam[i]
        s = de[i] + 2.0 * lam * e[i] + lam * lam * z[i]
        x = s / law.phi[i]
        sat = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
        out[i] = a_d[i] - 2.0 * lam * de[i] - lam * lam * e[i] - law.K[i] * sat
        z[i] += law.T * e[i]


register_law("ismc", {IsmcLaw: (gamma, law_refined_torque, None, integral_start)}, build, observer_model="velocity",
             description="integral sliding-mode control with a boundary layer on the model's equivalent "
                         "control (Fossen 2021, ch. 16)")
