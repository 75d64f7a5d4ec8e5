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
from numba import njit, types
from numba.extending import overload

from auvtrack.errors import ConfigurationError
from auvtrack.model.hydrodynamics import (
    H_CF_CD,
    H_CF_H,
    H_CF_L,
    H_CF_N,
    H_CF_RHO,
    H_CF_T,
    H_CF_V,
    H_DECAY_DOF,
    H_DECAY_RATE,
    H_LIFT,
    H_LIFT_CD0,
    H_LIFT_CLA,
    H_LIFT_K,
    H_LIFT_RHO,
    H_LIFT_S,
    H_RELATIVE,
    pack_hydro,
)
from auvtrack.model.kinematics import J_times_into, _as_eta, rotation_matrix, trig
from auvtrack.model.torpedo import torpedo_arrays, torpedo_forces_into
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
    ``restoring`` is (W, B, x_g, y_g, z_g, x_b, y_b, z_b) in N and m.  ``hydro`` and
    ``ca_keep`` are the vehicle file's hydrodynamic options
    (:mod:`auvtrack.model.hydrodynamics`), both None for a vehicle without them (the
    paper's model): the kernels then compile without the options' code, chosen by the
    field's type when they are compiled, not by a test at every step.
    """

    M_RB: np.ndarray
    M_A: np.ndarray
    M: np.ndarray
    M_inv: np.ndarray
    d_linear: np.ndarray
    d_quadratic: np.ndarray
    restoring: np.ndarray
    hydro: np.ndarray | None
    ca_keep: np.ndarray | None


def model_arrays(params: VehicleParameters) -> ModelArrays:
    """Pack a :class:`~auvtrack.model.vehicle.VehicleParameters` for the compiled kernels."""
    M = params.M_RB + params.M_A
    rest = np.concatenate([[params.weight, params.buoyancy], params.r_g, params.r_b])
    hydro, keep = pack_hydro(params.hydrodynamics) if params.hydrodynamics is not None else (None, None)
    return ModelArrays(
        np.ascontiguousarray(params.M_RB), np.ascontiguousarray(params.M_A), np.ascontiguousarray(M),
        np.ascontiguousarray(np.linalg.inv(M)), np.ascontiguousarray(params.d_linear, dtype=float),
        np.ascontiguousarray(params.d_quadratic, dtype=float), rest.astype(float), hydro, keep,
    )


@njit(cache=True, error_model="numpy", forceinline=True)
def _mx_times(Mx, u, v, w, p, q, r):
    """(a, b) = (M11 v1 + M12 v2, M21 v1 + M22 v2) for v = (u, v, w, p, q, r): the momenta C(v) is built from."""
    return (Mx[0, 0] * u + Mx[0, 1] * v + Mx[0, 2] * w + Mx[0, 3] * p + Mx[0, 4] * q + Mx[0, 5] * r,
            Mx[1, 0] * u + Mx[1, 1] * v + Mx[1, 2] * w + Mx[1, 3] * p + Mx[1, 4] * q + Mx[1, 5] * r,
            Mx[2, 0] * u + Mx[2, 1] * v + Mx[2, 2] * w + Mx[2, 3] * p + Mx[2, 4] * q + Mx[2, 5] * r,
            Mx[3, 0] * u + Mx[3, 1] * v + Mx[3, 2] * w + Mx[3, 3] * p + Mx[3, 4] * q + Mx[3, 5] * r,
            Mx[4, 0] * u + Mx[4, 1] * v + Mx[4, 2] * w + Mx[4, 3] * p + Mx[4, 4] * q + Mx[4, 5] * r,
            Mx[5, 0] * u + Mx[5, 1] * v + Mx[5, 2] * w + Mx[5, 3] * p + Mx[5, 4] * q + Mx[5, 5] * r)


@njit(cache=True, error_model="numpy", forceinline=True)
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
    a0, a1, a2, b0, b1, b2 = _mx_times(Mx, u, v, w, p, q, r)
    # -S(a) v2 = v2 x a ;  -S(a) v1 - S(b) v2 = v1 x a + v2 x b
    out[0] += q * a2 - r * a1
    out[1] += r * a0 - p * a2
    out[2] += p * a1 - q * a0
    out[3] += v * a2 - w * a1 + q * b2 - r * b1
    out[4] += w * a0 - u * a2 + r * b0 - p * b2
    out[5] += u * a1 - v * a0 + p * b1 - q * b0


@njit(cache=True, error_model="numpy", forceinline=True)
def restoring_into(rest, eta, out):
    """out = g(eta), weight W at r_g and buoyancy B at r_b (Fossen 2011, eq. (4.6))."""
    restoring_trig_into(rest, trig(eta), out)


@njit(cache=True, error_model="numpy", forceinline=True)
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


@njit(cache=True, error_model="numpy", forceinline=True)
def forces_into(model, eta, nu, nu_c, out):
    """:func:`forces_trig_into` for eta itself (see there)."""
    forces_trig_into(model, trig(eta), nu, nu_c, out)


def has_hydro(model) -> bool:
    """Whether the numba type of a :class:`ModelArrays` carries hydrodynamic options (compile time)."""
    return not isinstance(model.types[model.fields.index("hydro")], types.NoneType)


def forces_trig_into(model, c, nu, nu_c, out):
    """out = C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta), nu_r = nu - nu_c.

    The terms of paper eq. (1) other than M nu_dot and tau.  nu_c is the ocean
    current in the body frame (zero in the paper); with nu_c = 0 this is
    (C(nu) + D(nu)) nu + g(eta) exactly.  D(nu) = diag(d_lin + d_quad |nu|).  A vehicle
    with hydrodynamic options gets :func:`hydro_forces_trig_into` instead, chosen when
    the caller is compiled.  Compiled code only; :func:`forces_into` is callable from Python.
    """
    raise NotImplementedError("forces_trig_into is called from compiled code; use forces_into")


@overload(forces_trig_into, jit_options={"cache": True, "error_model": "numpy"})
def _forces_trig_into(model, c, nu, nu_c, out):
    if has_hydro(model):
        def with_options(model, c, nu, nu_c, out):
            hydro_forces_trig_into(model, c, nu, nu_c, out)
        return with_options

    def paper(model, c, nu, nu_c, out):
        restoring_trig_into(model.restoring, c, out)
        coriolis_add_into(model.M_RB, nu, nu_c, 0.0, out)
        coriolis_add_into(model.M_A, nu, nu_c, 1.0, out)
        for i in range(6):
            vr = nu[i] - nu_c[i]
            out[i] += (model.d_linear[i] + model.d_quadratic[i] * abs(vr)) * vr
    return paper


@njit(cache=True, error_model="numpy", forceinline=True)
def coriolis_masked_add_into(Mx, nu, nu_c, keep, out):
    """out += C'(v) v, v = nu - nu_c, C' = C(v) of :func:`coriolis_add_into` with C[i, j] dropped where keep[i, j] = 0.

    The entries of C(v) = [[0, -S(a)], [-S(a), -S(b)]], a = M11 v1 + M12 v2,
    b = M21 v1 + M22 v2, written out one by one.
    """
    u = nu[0] - nu_c[0]
    v = nu[1] - nu_c[1]
    w = nu[2] - nu_c[2]
    p = nu[3] - nu_c[3]
    q = nu[4] - nu_c[4]
    r = nu[5] - nu_c[5]
    a0, a1, a2, b0, b1, b2 = _mx_times(Mx, u, v, w, p, q, r)
    k = keep
    out[0] += k[0, 4] * a2 * q - k[0, 5] * a1 * r
    out[1] += -k[1, 3] * a2 * p + k[1, 5] * a0 * r
    out[2] += k[2, 3] * a1 * p - k[2, 4] * a0 * q
    out[3] += k[3, 1] * a2 * v - k[3, 2] * a1 * w + k[3, 4] * b2 * q - k[3, 5] * b1 * r
    out[4] += -k[4, 0] * a2 * u + k[4, 2] * a0 * w - k[4, 3] * b2 * p + k[4, 5] * b0 * r
    out[5] += k[5, 0] * a1 * u - k[5, 1] * a0 * v + k[5, 3] * b1 * p - k[5, 4] * b0 * q


@njit(cache=True, error_model="numpy")
def hydro_forces_trig_into(model, c, nu, nu_c, out):
    """:func:`forces_trig_into` with the vehicle file's hydrodynamic options (:mod:`auvtrack.model.hydrodynamics`).

    out = C_RB(nu or nu_r) (nu or nu_r) + C_A'(nu_r) nu_r + D(nu_r) nu_r + g(eta)
    - tau_lift(nu_r) - tau_crossflow(nu_r): the hull's lift and cross-flow forces are
    external forces, so they enter with the opposite sign of the left-hand side.
    """
    h = model.hydro
    restoring_trig_into(model.restoring, c, out)
    coriolis_add_into(model.M_RB, nu, nu_c, h[H_RELATIVE], out)
    coriolis_masked_add_into(model.M_A, nu, nu_c, model.ca_keep, out)
    ur = nu[0] - nu_c[0]
    vr = nu[1] - nu_c[1]
    wr = nu[2] - nu_c[2]
    U2 = ur * ur + vr * vr + wr * wr
    Ur = np.sqrt(U2)
    decay = np.exp(-h[H_DECAY_RATE] * Ur)
    for i in range(6):
        x = nu[i] - nu_c[i]
        dl = model.d_linear[i] * decay if h[H_DECAY_DOF + i] != 0.0 else model.d_linear[i]
        out[i] += (dl + model.d_quadratic[i] * abs(x)) * x
    hull_forces_add_into(h, nu, nu_c, -1.0, out)


@njit(cache=True, error_model="numpy", forceinline=True)
def hull_forces_add_into(h, nu, nu_c, sign, out):
    """out += sign * (tau_lift + tau_crossflow): the hull's lift/drag by angle of attack and its cross-flow drag.

    ``h`` is the packed option vector (:func:`~auvtrack.model.hydrodynamics.pack_hydro`);
    the formulas are in :mod:`auvtrack.model.hydrodynamics`.
    """
    ur = nu[0] - nu_c[0]
    vr = nu[1] - nu_c[1]
    wr = nu[2] - nu_c[2]
    U2 = ur * ur + vr * vr + wr * wr
    if h[H_LIFT] != 0.0:
        alpha = np.arctan2(wr, ur)
        CL = h[H_LIFT_CLA] * alpha
        CD = h[H_LIFT_CD0] + CL * CL * h[H_LIFT_K]
        dyn = 0.5 * h[H_LIFT_RHO] * U2 * h[H_LIFT_S]
        F_drag = dyn * CD
        F_lift = dyn * CL
        ca, sa = np.cos(alpha), np.sin(alpha)
        out[0] += sign * (-ca * F_drag + sa * F_lift)
        out[2] += sign * (-sa * F_drag - ca * F_lift)
    if h[H_CF_H] != 0.0 or h[H_CF_V] != 0.0:
        n = int(h[H_CF_N])
        L = h[H_CF_L]
        dx = L / n
        kc = 0.5 * h[H_CF_RHO] * h[H_CF_T] * h[H_CF_CD] * dx
        q = nu[4] - nu_c[4]
        r = nu[5] - nu_c[5]
        Y = 0.0
        Z = 0.0
        Mp = 0.0
        Nr = 0.0
        for i in range(n + 1):
            x = -0.5 * L + i * dx
            if h[H_CF_H] != 0.0:
                vl = vr + x * r                  # sway velocity of the strip at x
                Uh = abs(vl) * vl
                Y -= kc * Uh
                Nr -= kc * x * Uh
            if h[H_CF_V] != 0.0:
                wl = wr - x * q                  # heave velocity of the strip at x
                Uv = abs(wl) * wl
                Z -= kc * Uv
                Mp += kc * x * Uv                # the pitch moment of a heave force at x is -x Z
        out[1] += sign * Y
        out[2] += sign * Z
        out[4] += sign * Mp
        out[5] += sign * Nr


@njit(cache=True, error_model="numpy", forceinline=True)
def acceleration_into(model, eta, nu, nu_c, tau, out, work):
    """:func:`acceleration_trig_into` for eta itself (see there)."""
    acceleration_trig_into(model, trig(eta), nu, nu_c, tau, out, work)


@njit(cache=True, error_model="numpy", forceinline=True)
def acceleration_trig_into(model, c, nu, nu_c, tau, out, work):
    """out = nu_dot = M^-1 (tau - C nu - D nu - g), paper eq. (1) solved for nu_dot.

    tau includes any additive input disturbance d (body frame, N and N m);
    ``work`` is a scratch array of 6 numbers.  With ``rigid_body_coriolis = "relative"``
    (:mod:`auvtrack.model.hydrodynamics`) it is nu_c_dot + M^-1 (...) of nu_r.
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
    current_rate_add_into(model, nu, nu_c, out)


def current_rate_add_into(model, nu, nu_c, out):
    """out[:3] += d/dt nu_c = nu_c x omega with ``rigid_body_coriolis = "relative"``, else nothing (compiled code only).

    A current constant in NED, seen from the rotating body; a vehicle without
    hydrodynamic options compiles to no code here.
    """
    raise NotImplementedError("current_rate_add_into is called from compiled code")


@overload(current_rate_add_into, jit_options={"cache": True, "error_model": "numpy"}, inline="always")
def _current_rate_add_into(model, nu, nu_c, out):
    if not has_hydro(model):
        def paper(model, nu, nu_c, out):
            pass
        return paper

    def with_options(model, nu, nu_c, out):
        if model.hydro[H_RELATIVE] != 0.0:
            out[0] += nu_c[1] * nu[5] - nu_c[2] * nu[4]
            out[1] += nu_c[2] * nu[3] - nu_c[0] * nu[5]
            out[2] += nu_c[0] * nu[4] - nu_c[1] * nu[3]
    return with_options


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
        self.torpedo = torpedo_arrays(params) if params.torpedo else None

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

        For nu_c = 0 it is skew-symmetric; C(nu) nu equals :func:`coriolis_add_into`.  The
        vehicle file's ``added_mass_coriolis_omit`` pairs are zero in C_A, and with
        ``rigid_body_coriolis = "relative"`` C_RB is C_RB(nu_r).
        """
        nu = self._vec(nu, "nu")
        nu_r = nu - (np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c"))
        a = self.arrays
        if a.hydro is None:
            return _m2c(a.M_RB, nu) + _m2c(a.M_A, nu_r)
        rigid = nu_r if a.hydro[H_RELATIVE] != 0.0 else nu
        return _m2c(a.M_RB, rigid) + _m2c(a.M_A, nu_r) * a.ca_keep

    def damping(self, nu) -> np.ndarray:
        """D(nu) = diag(d_linear + d_quadratic |nu|) [N s/m, N m s/rad].

        With a ``linear_damping_decay`` option, d_linear[i] exp(-rate |nu[0:3]|) for its
        DOFs.  The hull's lift and cross-flow forces are not in D: :meth:`forces` has them.
        """
        nu = self._vec(nu, "nu")
        h = self.arrays.hydro
        if h is None:
            return np.diag(self.arrays.d_linear + self.arrays.d_quadratic * np.abs(nu))
        decay = np.where(h[H_DECAY_DOF:H_DECAY_DOF + 6] != 0.0, np.exp(-h[H_DECAY_RATE] * np.linalg.norm(nu[:3])), 1.0)
        return np.diag(self.arrays.d_linear * decay + self.arrays.d_quadratic * np.abs(nu))

    def restoring(self, eta) -> np.ndarray:
        """g(eta) [N, N m]."""
        out = np.empty(6)
        restoring_into(self.arrays.restoring, _as_eta(eta), out)
        return out

    def forces(self, eta, nu, nu_c=None) -> np.ndarray:
        """(C(nu) + D(nu)) nu + g(eta) - hull_forces(nu), with the current nu_c (body frame) if given."""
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

    def hull_forces(self, nu, nu_c=None) -> np.ndarray:
        """tau_lift + tau_crossflow [N, N m]: the vehicle file's hull lift and cross-flow forces (zero without)."""
        out = np.zeros(6)
        nu_c = np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c")
        nu = self._vec(nu, "nu")
        if self.arrays.hydro is not None:
            hull_forces_add_into(self.arrays.hydro, nu, nu_c, 1.0, out)
        return out

    def actuator_forces(self, nu, u, nu_c=None) -> np.ndarray:
        """The generalized force [N, N m] of a torpedo's fins and propeller at state u (rad..., rpm).

        u holds the fin deflections in file order [rad], then the propeller speed [rpm]
        (:mod:`auvtrack.model.torpedo`); the deflections are not clipped to the limits here.
        """
        if self.torpedo is None:
            raise ConfigurationError(f"vehicle {self.params.name!r} has no fins and propeller", field="vehicle")
        u = np.asarray(u, dtype=float)
        n = len(self.params.fins) + 1
        if u.shape != (n,) or not np.all(np.isfinite(u)):
            raise ConfigurationError(f"u must be {n} finite numbers (the fins [rad], then rpm), got {u.tolist()}", field="u")
        out = np.empty(6)
        nu_c = np.zeros(6) if nu_c is None else self._vec(nu_c, "nu_c")
        torpedo_forces_into(self.torpedo, self._vec(nu, "nu"), nu_c, u, out)
        return out

    def eta_dot(self, eta, nu) -> np.ndarray:
        """eta_dot = J(eta) nu, paper eq. (1)."""
        out = np.empty(6)
        J_times_into(_as_eta(eta), self._vec(nu, "nu"), out)
        return out
