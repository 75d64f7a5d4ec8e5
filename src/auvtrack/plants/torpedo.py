"""The simulated torpedo's fins and propeller: commands in, the generalized force they produce out.

Per sampling interval, with the commands (fin angles [rad], propeller speed [rpm])
held and clipped to their limits:

* each actuator follows its command through its first-order lag with a rate limit,
  integrated exactly (:func:`~auvtrack.model.torpedo.lag_rate_step`);
* the fin and propeller forces (:mod:`auvtrack.model.torpedo`) are evaluated at the
  interval-mean deflections and speed and the velocity at the start of the interval,
  and held over it (zero-order hold, as the thrusters' thrust).  A fin's lift is
  linear in its deflection, so its impulse is exact for the state; the flow speed and
  the quadratic fin drag change little in one interval.

:func:`simulate_commands` flies a torpedo open loop (step, zig-zag or turning-circle
manoeuvres): the same actuator kernel and registered plants as the closed loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.integrators import plant_work
from auvtrack.model.kinematics import J_inv_times_into, _as_eta, trig_into
from auvtrack.model.torpedo import TorpedoArrays, lag_rate_step, torpedo_arrays, torpedo_forces_into
from auvtrack.plants import PLANTS, plant_step

__all__ = ["TorpedoPlant", "build_torpedo_plant", "torpedo_actuate", "body_current_into", "simulate_commands", "OpenLoopResult"]


class TorpedoPlant(NamedTuple):
    """The torpedo's actuators as they are: packed fins and propeller, sampling time T [s]."""

    arrays: TorpedoArrays
    T: float


def build_torpedo_plant(vehicle, T: float) -> TorpedoPlant:
    """The plant-side fins and propeller of a torpedo ``vehicle`` for sampling time T [s]."""
    if not vehicle.torpedo:
        raise ConfigurationError(f"vehicle {vehicle.name!r} has no [[fins]] and [propeller]; allowed: a torpedo vehicle "
                                 "file (e.g. remus100)", field="vehicle")
    return TorpedoPlant(torpedo_arrays(vehicle), float(T))


@njit(cache=True, error_model="numpy", forceinline=True)
def torpedo_actuate(actp, nu, nu_c, cmd, tau, mean, state):
    """One interval of the actuators: ``state`` advances, ``mean`` its interval mean, tau their force."""
    ta = actp.arrays
    for i in range(state.shape[0]):
        c = min(max(cmd[i], ta.lower[i]), ta.upper[i])
        if cmd[i] != cmd[i]:
            c = cmd[i]                            # a NaN command stays NaN: the run is reported, never hidden
        x, m = lag_rate_step(state[i], c, ta.tc[i], ta.rate[i], actp.T)
        state[i] = x
        mean[i] = m
    torpedo_forces_into(ta, nu, nu_c, mean, tau)


def simulate_commands(vehicle, commands, T: float, *, plant: str = "rk4", substeps: int = 10, eta0=None, nu0=None,
                      u0=None, current_ned=None) -> OpenLoopResult:
    """Fly a torpedo open loop: commands (N, k + 1) held per interval, fins [rad] then rpm.

    Parameters
    ----------
    vehicle : VehicleParameters
        A torpedo (``[[fins]]`` and ``[propeller]``).
    commands : array_like (N, k + 1)
    T : float
        Sampling time [s].
    plant, substeps : the registered plant and its sub-steps (:mod:`auvtrack.plants`).
    eta0, nu0, u0 : initial pose, velocity and actuator state (zeros by default).
    current_ned : array_like (3,) or (N, 3), optional
        Ocean current in NED [m/s].
    """
    actp = build_torpedo_plant(vehicle, T)
    k1 = len(vehicle.fins) + 1
    cmd = np.ascontiguousarray(commands, dtype=float)
    if cmd.ndim != 2 or cmd.shape[1] != k1 or len(cmd) < 1 or not np.all(np.isfinite(cmd)):
        raise ConfigurationError(f"commands must be finite numbers of shape (N, {k1}) (the fins [rad], then rpm), "
                                 f"got shape {cmd.shape}", field="commands")
    N = len(cmd)
    cur = np.zeros((N, 3)) if current_ned is None else np.broadcast_to(np.asarray(current_ned, dtype=float), (N, 3)).copy()
    if not np.all(np.isfinite(cur)):
        raise ConfigurationError("current_ned must be finite", field="current_ned")
    kind = PLANTS.get(plant)
    record = kind.build(float(T), int(substeps))
    eta = np.zeros((N + 1, 6))
    nu = np.zeros((N + 1, 6))
    u = np.zeros((N + 1, k1))
    eta[0] = np.zeros(6) if eta0 is None else _as_eta(eta0)
    nu[0] = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float)
    u[0] = np.zeros(k1) if u0 is None else np.asarray(u0, dtype=float)
    mean = np.zeros((N, k1))
    tau = np.zeros((N, 6))
    _open_loop(record, model_arrays(vehicle), actp, cmd, cur, eta, nu, u, mean, tau, plant_work())
    return OpenLoopResult(np.arange(N + 1) * float(T), eta, nu, u, mean, tau)


class OpenLoopResult(NamedTuple):
    """t (N + 1,) [s]; eta, nu (N + 1, 6); u (N + 1, k + 1) the actuator states; u_mean (N, k + 1); tau (N, 6)."""

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    u: np.ndarray
    u_mean: np.ndarray
    tau: np.ndarray


@njit(cache=True, error_model="numpy", forceinline=True)
def body_current_into(eta, current_ned, vec, nu_c):
    """nu_c = the NED current (3,) in the body frame, J^-1(eta) (v_c, 0), rotational part zero; vec: scratch (6,)."""
    for i in range(3):
        vec[i] = current_ned[i]
        vec[i + 3] = 0.0
    J_inv_times_into(eta, vec, nu_c)
    for i in range(3, 6):
        nu_c[i] = 0.0


@njit(cache=True, error_model="numpy")
def _open_loop(record, model, actp, cmd, cur, eta, nu, u, mean, tau, work):
    state = u[0].copy()
    nu_c = np.zeros(6)
    vec = np.zeros(6)
    c = np.zeros(6)
    for k in range(cmd.shape[0]):
        body_current_into(eta[k], cur[k], vec, nu_c)
        torpedo_actuate(actp, nu[k], nu_c, cmd[k], tau[k], mean[k], state)
        u[k + 1] = state
        trig_into(eta[k], c)
        plant_step(record, model, c, eta[k], nu[k], tau[k], nu_c, eta[k + 1], nu[k + 1], work)
