"""The 6-DOF equations of motion, paper eq. (1): M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau.

The model terms are compiled kernels on NumPy arrays (numba, nopython mode).
They take a :class:`ModelArrays` tuple and write into caller-owned output
arrays, so the simulation loop allocates nothing.  :class:`VehicleModel` gives
them public names for interactive use and for tests; it holds no second copy of
the maths.

References
----------
T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
Wiley, 2011: eq. (3.56)/(6.43) (C from M), (4.6) (g), (6.60) (D).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError
from auvtrack.model.kinematics import J_times_into, _as_eta, rotation_matrix, trig
from auvtrack.model.vehicle import VehicleParameters, skew

__all__ = [
    "ModelArrays",
    "model_arrays",
    "VehicleModel",
    "coriolis_add_into",
    "restoring_into",
    "forces_into",
    "acceleration_into",
    "potential_energy",
]


class ModelArrays(NamedTuple):
    """The numbers of paper eq. (1) in the form the compiled kernels take.

    M_RB, M_A, M, M_inv are 6x6 [kg, kg m, kg m^2 and inverse]; d_linear [N s/m,
    N m s/rad] and d_quadratic [N s^2/m^2, N m s^2/rad^2] the diagonals of D(nu);
    ``restoring`` is (W, B, x_g, y_g, z_g, x_b, y_b, z_b) in N and m.
    """

    M_RB: np.ndarray
    M_A: np.ndarray
    M: np.ndarray
    M_inv: np.ndarray
    d_linear: np.ndarray
    d_quadratic: np.ndarray
    restoring: np.ndarray


def model_arrays(params: VehicleParameters) -> ModelArrays:
    """Pack a :class:`~auvtrack.model.vehicle.VehicleParameters` for the compiled kernels."""
    M = params.M_RB + params.M_A
    rest = np.concatenate([[params.weight, params.buoyancy], params.r_g, params.r_b])
    return ModelArrays(
        np.ascontiguousarray(params.M_RB), np.ascontiguousarray(params.M_A), np.ascontiguousarray(M),
        np.ascontiguousarray(np.linalg.inv(M)), np.ascontiguousarray(params.d_linear, dtype=float),
        np.ascontiguousarray(params.d_quadratic, dtype=float), rest.astype(float),
    )


@njit(cache=True, error_model="numpy", inline="always")
def coriolis_add_into(Mx, nu, nu_c, c_scale, out):
    """out += C(v) v with v = nu - c_scale * nu_c, C parametrized from Mx (Fossen 2011, eq. (3.56)).

    C(v) = [[0, -S(M11 v1 + M12 v2)], [-S(M11 v1 + M12 v2), -S(M21 v1 + M22 v2)]]
    is skew-symmetric for every v, so v^T C(v) v = 0.  Applied to M_RB it gives
    C_RB, to M_A it gives C_A.  ``c_scale`` is 0 (absolute velocity) or 1
    (velocity relative to the current).
    """
    u = nu[0] - c_scale * nu_c[0]
    v = nu[1] - c_scale * nu_c[1]
    w = nu[2] - c_scale * nu_c[2]
    p = nu[3] - c_scale * nu_c[3]
    q = nu[4] - c_scale * nu_c[4]
    r = nu[5] - c_scale * nu_c[5]
    a0 = Mx[0, 0] * u + Mx[0, 1] * v + Mx[0, 2] * w + Mx[0, 3] * p + Mx[0, 4] * q + Mx[0, 5] * r
    a1 = Mx[1, 0] * u + Mx[1, 1] * v + Mx[1, 2] * w + Mx[1, 3] * p + Mx[1, 4] * q + Mx[1, 5] * r
    a2 = Mx[2, 0] * u + Mx[2, 1] * v + Mx[2, 2] * w + Mx[2, 3] * p + Mx[2, 4] * q + Mx[2, 5] * r
    b0 = Mx[3, 0] * u + Mx[3, 1] * v + Mx[3, 2] * w + Mx[3, 3] * p + Mx[3, 4] * q + Mx[3, 5] * r
    b1 = Mx[4, 0] * u + Mx[4, 1] * v + Mx[4, 2] * w + Mx[4, 3] * p + Mx[4, 4] * q + Mx[4, 5] * r
    b2 = Mx[5, 0] * u + Mx[5, 1] * v + Mx[5, 2] * w + Mx[5, 3] * p + Mx[5, 4] * q + Mx[5, 5] * r
    # -S(a) v2 = v2 x a ;  -S(a) v1 - S(b) v2 = v1 x a + v2 x b
    out[0] += q * a2 - r * a1
    out[1] += r * a0 - p * a2
    out[2] += p * a1 - q * a0
    out[3] += v * a2 - w * a1 + q * b2 - r * b1
    out[4] += w * a0 - u * a2 + r * b0 - p * b2
    out[5] += u * a1 - v * a0 + p * b1 - q * b0


@njit(cache=True, error_model="numpy", inline="always")
def restoring_into(rest, eta, out):
    """out = g(eta), weight W at r_g and buoyancy B at r_b (Fossen 2011, eq. (4.6))."""
    restoring_trig_into(rest, trig(eta), out)


@njit(cache=True, error_model="numpy", inline="always")
def restoring_trig_into(rest, c, out):
    """g(eta) from the trigonometric values c of eta (:func:`~auvtrack.model.kinematics.trig`)."""
    W, B = rest[0], rest[1]
    xg, yg, zg, xb, yb, zb = rest[2], rest[3], rest[4], rest[5], rest[6], rest[7]
    cphi, sphi, cth, sth = c[0], c[1], c[2], c[3]
    WB = W - B
    out[0] = WB * sth
    out[1] = -WB * cth * sphi
    out[2] = -WB * cth * cphi
    out[3] = -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    out[4] = (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    out[5] = -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth


@njit(cache=True, error_model="numpy", inline="always")
def forces_into(model, eta, nu, nu_c, out):
    """:func:`forces_trig_into` for eta itself (see there)."""
    forces_trig_into(model, trig(eta), nu, nu_c, out)


@njit(cache=True, error_model="numpy")
def forces_trig_into(model, c, nu, nu_c, out):
    """out = C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta), nu_r = nu - nu_c.

    The terms of paper eq. (1) other than M nu_dot and tau.  nu_c is the ocean
    current in the body frame (zero in the paper); with nu_c = 0 this is
    (C(nu) + D(nu)) nu + g(eta) exactly.  D(nu) = diag(d_lin + d_quad |nu|).
    """
    restoring_trig_into(model.restoring, c, out)
    coriolis_add_into(model.M_RB, nu, nu_c, 0.0, out)
    coriolis_add_into(model.M_A, nu, nu_c, 1.0, out)
    for i in range(6):
        vr = nu[i] - nu_c[i]
        out[i] += (model.d_linear[i] + model.d_quadratic[i] * abs(vr)) * vr


@njit(cache=True, error_model="numpy", inline="always")
def acceleration_into(model, eta, nu, nu_c, tau, out, work):
    """:func:`acceleration_trig_into` for eta itself (see there)."""
    acceleration_trig_into(model, trig(eta), nu, nu_c, tau, out, work)


@njit(cache=True, error_model="numpy", inline="always")
def acceleration_trig_into(model, c, nu, nu_c, tau, out, work):
    """out = nu_dot = M^-1 (tau - C nu - D nu - g), paper eq. (1) solved for nu_dot.

    tau includes any additive input disturbance d (body frame, N and N m);
    ``work`` is a scratch array of 6 numbers.
    """
    forces_trig_into(model, c, nu, nu_c, work)
    for i in range(6):
        work[i] = tau[i] - work[i]
    Mi = model.M_inv
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += Mi[i, j] * work[j]
        out[i] = s


def _m2c(Mx: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The matrix C(v) parametrized from the inertia matrix Mx (Fossen 2011, eq. (3.56))."""
    a = Mx[:3] @ v
    b = Mx[3:] @ v
    C = np.zeros((6, 6))
    C[:3, 3:] = -skew(a)
    C[3:, :3] = -skew(a)
    C[3:, 3:] = -skew(b)
    return C


def potential_energy(params: VehicleParameters, eta) -> float:
    """Potential energy V(eta) [J] of weight and buoyancy, with g(eta) = J(eta)^T grad V.

    V = -(W - B) z - e3^T R(Theta) (W r_g - B r_b), z positive down (NED).
    """
    eta = np.asarray(eta, dtype=float)
    R = rotation_matrix(eta[3], eta[4], eta[5])
    lever = params.weight * np.asarray(params.r_g) - params.buoyancy * np.asarray(params.r_b)
    return float(-(params.weight - params.buoyancy) * eta[2] - (R @ lever)[2])


class VehicleModel:
    """The model terms of paper eq. (1) for one vehicle, with public names.

    Parameters
    ----------
    params : VehicleParameters
        A vehicle from :func:`auvtrack.model.vehicle.load_vehicle`.

    Examples
    --------
    >>> from auvtrack.model.vehicle import load_vehicle
    >>> model = VehicleModel(load_vehicle("remus100"))
    >>> model.M.shape
    (6, 6)
    """

    def __init__(self, params: VehicleParameters):
        self.params = params
        self.arrays = model_arrays(params)

    @property
    def M(self) -> np.ndarray:
        """Inertia matrix M = M_RB + M_A [kg, kg m, kg m^2]."""
        return self.arrays.M.copy()

    @staticmethod
    def _vec(x, name: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (6,):
            raise ConfigurationError(f"{name} must have shape (6,), got {arr.shape}", field=name)
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{name} must be finite, got {arr.tolist()}", field=name)
        return arr

    def coriolis(self, nu, nu_c=None) -> np.ndarray:
        """C(nu) = C_RB(nu) + C_A(nu_r) as a matrix (Fossen 2011, eq. (3.56)).

        For nu_c = 0 it is skew-symmetric; C(nu) nu equals :func:`coriolis_add_into`.
        """
        nu = self._vec(nu, "nu")
        nu_r = nu - (np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c"))
        return _m2c(self.arrays.M_RB, nu) + _m2c(self.arrays.M_A, nu_r)

    def damping(self, nu) -> np.ndarray:
        """D(nu) = diag(d_linear + d_quadratic |nu|) [N s/m, N m s/rad]."""
        nu = self._vec(nu, "nu")
        return np.diag(self.arrays.d_linear + self.arrays.d_quadratic * np.abs(nu))

    def restoring(self, eta) -> np.ndarray:
        """g(eta) [N, N m]."""
        out = np.empty(6)
        restoring_into(self.arrays.restoring, _as_eta(eta), out)
        return out

    def forces(self, eta, nu, nu_c=None) -> np.ndarray:
        """(C(nu) + D(nu)) nu + g(eta), with the current nu_c (body frame) if given."""
        out = np.empty(6)
        nu_c = np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c")
        forces_into(self.arrays, _as_eta(eta), self._vec(nu, "nu"), nu_c, out)
        return out

    def acceleration(self, eta, nu, tau, nu_c=None) -> np.ndarray:
        """nu_dot from paper eq. (1) for the generalized force tau [N, N m]."""
        out = np.empty(6)
        nu_c = np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c")
        acceleration_into(self.arrays, _as_eta(eta), self._vec(nu, "nu"), nu_c, self._vec(tau, "tau"), out, np.empty(6))
        return out

    def eta_dot(self, eta, nu) -> np.ndarray:
        """eta_dot = J(eta) nu, paper eq. (1)."""
        out = np.empty(6)
        J_times_into(_as_eta(eta), self._vec(nu, "nu"), out)
        return out
