"""Kinematics of the vehicle: the Euler-angle transformation J(eta), paper eq. (1)-(7).

Fossen's notation: eta = (x, y, z, phi, theta, psi) in the NED earth frame,
nu = (u, v, w, p, q, r) in the body frame (x forward, y starboard, z down),
Euler angles in the zyx convention.  J(eta) = blockdiag(R(Theta), T(Theta)) maps
body velocities to earth-frame rates, eta_dot = J(eta) nu (eq. (1), written out
for v = w = 0 in eq. (2)-(7)).

The compiled kernels (``*_into``) write into caller-owned arrays and never raise;
the public functions check the pitch singularity and raise
:class:`~auvtrack.errors.SingularityError` instead of dividing by zero.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError, SingularityError

__all__ = [
    "PITCH_COS_MIN",
    "rotation_matrix",
    "J",
    "J_inv",
    "check_pitch",
    "J_times_into",
    "J_inv_times_into",
    "trig",
    "J_times_trig_into",
    "J_inv_times_trig_into",
    "J_transpose_times_trig_into",
    "J_inv_transpose_times_trig_into",
    "wrap_angle",
]

#: |cos(theta)| below this is treated as the pitch singularity (|theta| = 90 deg).
PITCH_COS_MIN = 1e-6


@njit(cache=True, error_model="numpy", forceinline=True)
def trig(eta):
    """(cos phi, sin phi, cos theta, sin theta, cos psi, sin psi) of eta: computed once, shared."""
    return (math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4]),
            math.cos(eta[5]), math.sin(eta[5]))


@njit(cache=True, error_model="numpy", forceinline=True)
def trig_into(eta, out):
    """out (6,) = :func:`trig` of eta, for a caller that keeps the values in an array."""
    c = trig(eta)
    for i in range(6):
        out[i] = c[i]


@njit(cache=True, error_model="numpy", forceinline=True)
def J_times_trig_into(c, v, out):
    """out = J(eta) v from the trigonometric values c of eta (:func:`trig`)."""
    cphi, sphi, cth, sth, cpsi, spsi = c[0], c[1], c[2], c[3], c[4], c[5]
    u, vv, w, p, q, r = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + (spsi * sphi + cpsi * cphi * sth) * w
    out[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + (-cpsi * sphi + sth * spsi * cphi) * w
    out[2] = -sth * u + cth * sphi * vv + cth * cphi * w
    tth = sth / cth
    out[3] = p + (q * sphi + r * cphi) * tth
    out[4] = q * cphi - r * sphi
    out[5] = (q * sphi + r * cphi) / cth


@njit(cache=True, error_model="numpy", forceinline=True)
def J_inv_times_trig_into(c, v, out):
    """out = J(eta)^-1 v in closed form (R^T and the inverse of T(Theta)) from the trigonometric values c."""
    cphi, sphi, cth, sth, cpsi, spsi = c[0], c[1], c[2], c[3], c[4], c[5]
    a, b, cc = v[0], v[1], v[2]
    out[0] = cpsi * cth * a + spsi * cth * b - sth * cc
    out[1] = (-spsi * cphi + cpsi * sth * sphi) * a + (cpsi * cphi + sphi * sth * spsi) * b + cth * sphi * cc
    out[2] = (spsi * sphi + cpsi * cphi * sth) * a + (-cpsi * sphi + sth * spsi * cphi) * b + cth * cphi * cc
    dphi, dth, dpsi = v[3], v[4], v[5]
    out[3] = dphi - sth * dpsi
    out[4] = cphi * dth + cth * sphi * dpsi
    out[5] = -sphi * dth + cth * cphi * dpsi


@njit(cache=True, error_model="numpy", forceinline=True)
def J_transpose_times_trig_into(c, f, out):
    """out = J(eta)^T f: an earth-frame generalized force f as the body-frame tau (tau = J^T tau_eta).

    J^T = blockdiag(R^T, T(Theta)^T), T(Theta) = [[1, s_phi t_theta, c_phi t_theta],
    [0, c_phi, -s_phi], [0, s_phi / c_theta, c_phi / c_theta]] (Fossen 2011, eq. (2.41)).
    """
    cphi, sphi, cth, sth = c[0], c[1], c[2], c[3]
    J_inv_times_trig_into(c, f, out)                   # R^T for the first three; the rest is overwritten
    a, b, cc = f[3], f[4], f[5]
    tth = sth / cth
    out[3] = a
    out[4] = sphi * tth * a + cphi * b + sphi / cth * cc
    out[5] = cphi * tth * a - sphi * b + cphi / cth * cc


@njit(cache=True, error_model="numpy", forceinline=True)
def J_inv_transpose_times_trig_into(c, tau, out):
    """out = J(eta)^-T tau: a body-frame tau as the earth-frame generalized force (tau_eta = J^-T tau).

    J^-T = blockdiag(R, T(Theta)^-T), T(Theta)^-1 = [[1, 0, -s_theta], [0, c_phi, c_theta s_phi],
    [0, -s_phi, c_theta c_phi]].
    """
    cphi, sphi, cth, sth = c[0], c[1], c[2], c[3]
    J_times_trig_into(c, tau, out)                     # R for the first three; the rest is overwritten
    a, b, cc = tau[3], tau[4], tau[5]
    out[3] = a
    out[4] = cphi * b - sphi * cc
    out[5] = -sth * a + cth * sphi * b + cth * cphi * cc


@njit(cache=True, error_model="numpy", forceinline=True)
def J_times_into(eta, v, out):
    """out = J(eta) v without forming J (eq. (1); eq. (2)-(7) for v = w = 0)."""
    J_times_trig_into(trig(eta), v, out)


@njit(cache=True, error_model="numpy", forceinline=True)
def J_inv_times_into(eta, v, out):
    """out = J(eta)^-1 v in closed form (R^T and the inverse of T(Theta))."""
    J_inv_times_trig_into(trig(eta), v, out)


@njit(cache=True, error_model="numpy", forceinline=True)
def wrap_angle(a):
    """Wrap an angle [rad] to (-pi, pi]."""
    if -math.pi < a <= math.pi:
        return a  # the common case, without a division
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


def _as_eta(eta) -> np.ndarray:
    arr = np.asarray(eta, dtype=float)
    if arr.shape != (6,):
        raise ConfigurationError(f"eta must have shape (6,) = (x, y, z, phi, theta, psi), got shape {arr.shape}",
                                 field="eta")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"eta must be finite, got {arr.tolist()}", field="eta")
    return arr


def _columns(kernel, eta: np.ndarray) -> np.ndarray:
    """The 6x6 matrix of a kernel ``kernel(eta, v, out)`` that applies it to v: one column per unit vector.

    The matrices J and J^-1 are thus built from the same compiled formulas the hot path uses.
    """
    out = np.empty((6, 6))
    unit = np.eye(6)
    for i in range(6):
        kernel(eta, unit[i], out[:, i])
    return out


def check_pitch(theta: float) -> None:
    """Raise :class:`SingularityError` where J(eta) is singular (|theta| = 90 deg).

    Parameters
    ----------
    theta : float
        Pitch angle [rad].
    """
    if abs(math.cos(theta)) < PITCH_COS_MIN:
        raise SingularityError(
            f"pitch theta = {theta:.9g} rad ({math.degrees(theta):.6g} deg) is at the Euler-angle "
            f"singularity |theta| = 90 deg where J(eta) has no inverse; allowed: |cos(theta)| >= {PITCH_COS_MIN:g}",
            field="eta"
        )


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-NED rotation R(Theta), zyx Euler angles [rad] (Fossen 2011, eq. (2.18))."""
    return _columns(J_inv_times_into, np.array([0.0, 0.0, 0.0, phi, theta, psi]))[:3, :3].T.copy()


def J(eta) -> np.ndarray:
    """J(eta) = blockdiag(R(Theta), T(Theta)), paper eq. (1) (eq. (2)-(7) for v = w = 0).

    Parameters
    ----------
    eta : array_like, shape (6,)
        Position [m] and Euler angles [rad] in the NED frame.

    Returns
    -------
    ndarray, shape (6, 6)

    Raises
    ------
    SingularityError
        If |theta| = 90 deg, where T(Theta) contains 1/cos(theta).
    """
    arr = _as_eta(eta)
    check_pitch(arr[4])
    return _columns(J_times_into, arr)


def J_inv(eta) -> np.ndarray:
    """Closed-form inverse of J(eta): blockdiag(R^T, T^-1) (Fossen 2011, eq. (2.30)).

    Raises
    ------
    SingularityError
        If |theta| = 90 deg: there J(eta) is singular and has no inverse.
    """
    arr = _as_eta(eta)
    check_pitch(arr[4])
    return _columns(J_inv_times_into, arr)
