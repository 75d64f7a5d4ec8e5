"""Plants: the vehicle as the controller sees it, one sampling interval at a time.

Two plants behind one small interface (``step``), chosen by name like the
methods of :func:`scipy.integrate.solve_ivp`:

``"euler"``
    The paper's discrete model, eq. (26)-(27): forward Euler with sampling time T,
    exactly as printed, with the additive input disturbance d(k).
``"rk4"``
    The continuous model (1) integrated with classic Runge-Kutta 4 in fixed
    sub-steps while tau and d are held over the sampling interval (zero-order hold).

The steps are compiled kernels (:func:`euler_step_into`, :func:`rk4_step_into`,
dispatched by :func:`plant_step_into`) that the closed-loop simulation calls
directly; the classes only give them names.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auvtrack.model.dynamics import ModelArrays, acceleration_trig_into, model_arrays
from auvtrack.errors import ConfigurationError
from auvtrack.model.kinematics import J_times_trig_into, _as_eta, trig
from auvtrack.model.vehicle import VehicleParameters

__all__ = [
    "PLANT_KINDS",
    "Plant",
    "EulerPlant",
    "RK4Plant",
    "make_plant",
    "euler_step_into",
    "rk4_step_into",
    "plant_step_into",
    "plant_work",
]

#: Plant names and the integer codes the compiled loop dispatches on.
PLANT_KINDS = {"euler": 0, "rk4": 1}


#: Rows of the scratch array a plant step needs (see :func:`plant_work`).
WORK_ROWS = 13


def plant_work() -> np.ndarray:
    """Scratch space for one plant step, allocated once by the caller."""
    return np.empty((WORK_ROWS, 6))


@njit(cache=True, error_model="numpy", inline="always")
def euler_step_into(model, T, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """One step of the paper's discrete model, eq. (26)-(27).

    eta(k+1) = eta(k) + T J(eta(k)) nu(k)
    nu(k+1)  = nu(k) - T M^-1 (C(nu(k)) + D(nu(k))) nu(k) - T M^-1 g(eta(k)) + T M^-1 (tau(k) + d(k))

    ``tau_d`` is tau(k) + d(k).  ``eta_out``/``nu_out`` may not alias the inputs.
    """
    acc = work[0]
    c = trig(eta)                          # sin/cos of the angles, once for J and g
    acceleration_trig_into(model, c, nu, nu_c, tau_d, acc, work[1])
    J_times_trig_into(c, nu, eta_out)
    for i in range(6):
        eta_out[i] = eta[i] + T * eta_out[i]
        nu_out[i] = nu[i] + T * acc[i]


@njit(cache=True, error_model="numpy", inline="always")
def rk4_step_into(model, T, substeps, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """Integrate eq. (1) over one sampling interval T with tau + d held (zero-order hold).

    Classic fourth-order Runge-Kutta in ``substeps`` equal sub-steps of h = T / substeps
    on the state (eta, nu), with eta_dot = J(eta) nu and nu_dot from eq. (1).
    """
    h = T / substeps
    e, v, et, vt, f = work[0], work[1], work[2], work[3], work[4]
    ke, kv = work[5:9], work[9:13]
    e[:] = eta
    v[:] = nu
    for _ in range(substeps):
        c = trig(e)
        J_times_trig_into(c, v, ke[0])
        acceleration_trig_into(model, c, v, nu_c, tau_d, kv[0], f)
        for stage in range(1, 4):
            w = 0.5 * h if stage < 3 else h
            for i in range(6):
                et[i] = e[i] + w * ke[stage - 1, i]
                vt[i] = v[i] + w * kv[stage - 1, i]
            c = trig(et)
            J_times_trig_into(c, vt, ke[stage])
            acceleration_trig_into(model, c, vt, nu_c, tau_d, kv[stage], f)
        for i in range(6):
            e[i] += h / 6.0 * (ke[0, i] + 2.0 * ke[1, i] + 2.0 * ke[2, i] + ke[3, i])
            v[i] += h / 6.0 * (kv[0, i] + 2.0 * kv[1, i] + 2.0 * kv[2, i] + kv[3, i])
    eta_out[:] = e
    nu_out[:] = v


@njit(cache=True, error_model="numpy", inline="always")
def plant_step_into(kind, model, T, substeps, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """Dispatch one plant step by its code in :data:`PLANT_KINDS`."""
    if kind == 0:
        euler_step_into(model, T, eta, nu, tau_d, nu_c, eta_out, nu_out, work)
    else:
        rk4_step_into(model, T, substeps, eta, nu, tau_d, nu_c, eta_out, nu_out, work)


class Plant:
    """A vehicle advanced one sampling interval at a time.

    Parameters
    ----------
    vehicle : VehicleParameters
        The plant's vehicle.
    T : float
        Sampling time [s], > 0.
    substeps : int
        RK4 sub-steps per sampling interval (ignored by the Euler plant).

    Notes
    -----
    ``step(eta, nu, tau, d=None, nu_c=None)`` returns (eta(k+1), nu(k+1)) for the
    input tau(k) and the disturbance d(k) [N, N m], both held over the interval;
    ``nu_c`` is an ocean current in the body frame [m/s] (zero by default).
    """

    name = ""

    def __init__(self, vehicle: VehicleParameters, T: float, substeps: int = 10):
        if not (isinstance(T, (int, float)) and np.isfinite(T) and T > 0):
            raise ConfigurationError(f"sampling time T = {T!r} s; allowed: a finite number > 0")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ConfigurationError(f"substeps = {substeps!r}; allowed: an integer >= 1")
        self.vehicle = vehicle
        self.model: ModelArrays = model_arrays(vehicle)
        self.T = float(T)
        self.substeps = int(substeps)
        self.kind = PLANT_KINDS[self.name]
        self._work = plant_work()

    def step(self, eta, nu, tau, d=None, nu_c=None) -> tuple[np.ndarray, np.ndarray]:
        """(eta(k+1), nu(k+1)) from eta(k) [m, rad], nu(k) [m/s, rad/s], tau(k) and d(k) [N, N m].

        Raises
        ------
        ValueError
            For inputs that are not 6 finite numbers.
        """
        eta = _as_eta(eta)
        nu = np.asarray(nu, dtype=float)
        tau_d = np.asarray(tau, dtype=float) + (0.0 if d is None else np.asarray(d, dtype=float))
        for name, arr in (("nu", nu), ("tau + d", tau_d)):
            if arr.shape != (6,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be 6 finite numbers, got {arr.tolist()}")
        nu_c = np.zeros(6) if nu_c is None else np.asarray(nu_c, dtype=float)
        eta_out, nu_out = np.empty(6), np.empty(6)
        plant_step_into(self.kind, self.model, self.T, self.substeps, eta, nu, tau_d, nu_c, eta_out, nu_out, self._work)
        return eta_out, nu_out


class EulerPlant(Plant):
    """The paper's discrete forward-Euler model, eq. (26)-(27)."""

    name = "euler"


class RK4Plant(Plant):
    """The continuous model (1), RK4 in fixed sub-steps under zero-order hold."""

    name = "rk4"


def make_plant(name: str, vehicle: VehicleParameters, T: float, substeps: int = 10) -> Plant:
    """Make a plant by name: ``"euler"`` (eq. (26)-(27)) or ``"rk4"`` (eq. (1) under ZOH)."""
    classes = {cls.name: cls for cls in (EulerPlant, RK4Plant)}
    if name not in classes:
        raise ConfigurationError(f"plant {name!r} is unknown; allowed: {sorted(classes)}")
    return classes[name](vehicle, T, substeps)
