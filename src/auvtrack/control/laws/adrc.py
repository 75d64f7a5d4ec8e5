"""Linear ADRC per DOF with bandwidth parameterisation, in the discrete current-observer form.

Each earth-frame coordinate y = eta_i is taken as y'' = f + b0 u: u the earth-frame
generalized force of that coordinate (tau = J(eta)^T u), b0 = 1 / (s_b M_ii) from the
diagonal of the controller's mass matrix (``b0_scale`` s_b), and f the *total
disturbance*: everything else (coupling, damping, restoring forces, currents, the
error of b0).  A linear extended state observer estimates z = (y, y', f) from y alone
and the control cancels f:

    u = (a_d + k_p (y_d - z_1) + k_d (y_d' - z_2) - z_3) / b0,    k_p = omega_c^2, k_d = 2 omega_c.

The observer is the ZOH-discretised extended model x(k+1) = Phi x(k) + Gamma u(k),
Phi = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]], Gamma = b0 (T^2/2, T, 0), as a *current*
estimator (the correction uses y(k) before u(k) is computed):

    z_bar(k) = Phi z(k-1) + Gamma u(k-1),    z(k) = z_bar(k) + L (y(k) - z_bar_1(k)),

with L placing the three eigenvalues of (I - L C) Phi at beta = exp(-omega_o T):

    L = (1 - beta^3,  3 (1 - beta)^2 (1 + beta) / (2 T),  (1 - beta)^3 / T^2).

u(k-1) is the force the actuators realised, so the observer does not wind up under
saturation.  Defaults: omega_c the natural frequency of the poles whose images are
``pd_eigenvalues``, omega_o = 5 omega_c (Gao's rule of thumb, 3-10), s_b = 1.

References
----------
Z. Gao, "Scaling and bandwidth-parameterization based controller tuning", ACC 2003.
R. Miklosovic, A. Radke, Z. Gao, "Discrete implementation and generalization of the
extended state observer", ACC 2006 (the current-observer form and its gains).
G. Herbst, "A simulative study on active disturbance rejection control (ADRC) as a
control tool for practitioners", Electronics 2(3), 2013.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.laws import register_law
from auvtrack.control.laws.common import bandwidth, check_iterations_unused, per_dof
from auvtrack.control.laws.pid import diagonal_input_inverse_into
from auvtrack.model.kinematics import J_times_into, J_transpose_times_trig_into, trig, wrap_angle

__all__ = ["AdrcLaw", "build", "current_observer_gains", "extended_model"]

# rows of the state array: the estimate z(k), the prediction z_bar(k+1), scratch
_Z1, _Z2, _Z3, _P1, _P2, _P3, _F, _U = 0, 1, 2, 3, 4, 5, 6, 7


class AdrcLaw(NamedTuple):
    """k_p [1/s^2], k_d [1/s], observer gains L (3, 6), b0 scale per DOF; state rows z, z_bar, scratch."""

    T: float
    k_p: np.ndarray
    k_d: np.ndarray
    L: np.ndarray
    b0_scale: np.ndarray
    state: np.ndarray


def extended_model(T: float, b0: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of the extended double integrator x = (y, y', f), u held over T."""
    Phi = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    return Phi, b0 * np.array([T * T / 2.0, T, 0.0])


def current_observer_gains(omega_o, T: float) -> np.ndarray:
    """L (3, n) placing the eigenvalues of (I - L C) Phi at exp(-omega_o T) (Miklosovic, Radke, Gao 2006)."""
    beta = np.exp(-np.asarray(omega_o, dtype=float) * T)
    return np.array([1.0 - beta ** 3, 1.5 * (1.0 - beta) ** 2 * (1.0 + beta) / T, (1.0 - beta) ** 3 / (T * T)])


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations=None, prediction_substeps: int = 4,
          controller_bandwidth=None, observer_bandwidth=None, b0_scale=1.0) -> AdrcLaw:
    """The ADRC for sampling time T [s]; bandwidths [rad/s] and the b0 scale one number or 6 each."""
    check_iterations_unused("adrc", prediction_iterations)
    w0, _ = bandwidth(pd_eigenvalues, T)
    wc = per_dof("controller_bandwidth", controller_bandwidth, w0)
    wo = per_dof("observer_bandwidth", observer_bandwidth, 5.0 * wc)
    sb = per_dof("b0_scale", b0_scale, 1.0)
    return AdrcLaw(float(T), wc * wc, 2.0 * wc, current_observer_gains(wo, T), sb, np.zeros((8, 6)))


@njit(cache=True, error_model="numpy", forceinline=True)
def start(law, eta, nu):
    """z = (y(0), y'(0), 0) from the first measurement, and the same as the prediction: no first innovation."""
    st = law.state
    J_times_into(eta, nu, st[_F])
    for i in range(6):
        st[_Z1, i] = eta[i]
        st[_Z2, i] = st[_F, i]
        st[_Z3, i] = 0.0
        st[_P1, i] = eta[i]
        st[_P2, i] = st[_F, i]
        st[_P3, i] = 0.0


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """Correct the estimate with y(k); out = b0 u = a_d + k_p (y_d - z_1) + k_d (y_d' - z_2) - z_3."""
    st = law.state
    T = law.T
    for i in range(6):
        innovation = eta[i] - st[_P1, i]
        if i >= 3:
            innovation = wrap_angle(innovation)
        st[_Z1, i] = st[_P1, i] + law.L[0, i] * innovation
        st[_Z2, i] = st[_P2, i] + law.L[1, i] * innovation
        st[_Z3, i] = st[_P3, i] + law.L[2, i] * innovation
        e = ref_eta[0, i] - st[_Z1, i]
        if i >= 3:
            e = wrap_angle(e)
        a_d = (ref_rate[1, i] - ref_rate[0, i]) / T
        out[i] = a_d + law.k_p[i] * e + law.k_d[i] * (ref_rate[0, i] - st[_Z2, i]) - st[_Z3, i]


@njit(cache=True, error_model="numpy", forceinline=True)
def torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau = J(eta)^T u with u = gamma / b0 = s_b M_ii gamma."""
    f = law.state[_F]
    for i in range(6):
        f[i] = law.b0_scale[i] * model.M[i, i] * gamma[i]
    J_transpose_times_trig_into(c0, f, tau)


@njit(cache=True, error_model="numpy", forceinline=True)
def update(law, model, eta, nu, tau):
    """z_bar(k+1) = Phi z(k) + Gamma u(k), u(k) the earth-frame force of the tau the actuators realised."""
    st = law.state
    T = law.T
    b0u = st[_U]
    diagonal_input_inverse_into(model, trig(eta), tau, 0.0, b0u, st[_F])   # M_ii^-1 (J^-T tau)_i
    for i in range(6):
        bu = b0u[i] / law.b0_scale[i]                                         # b0 u
        z1, z2, z3 = st[_Z1, i], st[_Z2, i], st[_Z3, i]
        st[_P1, i] = z1 + T * z2 + 0.5 * T * T * (z3 + bu)
        st[_P2, i] = z2 + T * (z3 + bu)
        st[_P3, i] = z3


@njit(cache=True, error_model="numpy", forceinline=True)
def applied(law, model, eta, nu, eta1, tau, gamma_out, work):
    """The b0 u a given tau realises by this law's input map (what an added observer is fed)."""
    diagonal_input_inverse_into(model, trig(eta), tau, 0.0, gamma_out, work[0])
    for i in range(6):
        gamma_out[i] /= law.b0_scale[i]


register_law("adrc", {AdrcLaw: (gamma, torque, applied, start, update)}, build, observer_model="velocity",
             description="linear ADRC per DOF, bandwidth-parameterised, discrete current-observer ESO "
                         "(Miklosovic, Radke, Gao 2006)")
