"""The actuators of a torpedo AUV: control fins and one propeller, declared in the vehicle file.

A vehicle file declares them like thrusters::

    [[fins]]
    name = "rudder"
    force = "sway"                 # "sway": a vertical fin (rudder), "heave": a horizontal one
    x = { value = -0.8, unit = "m", source = "..." }
    area = { value = 0.0133, unit = "m^2", source = "..." }
    lift_coefficient = { value = 0.5, unit = "1/rad", source = "..." }
    max_angle = { value = 15.0, unit = "deg", source = "..." }
    max_rate = { value = 60.0, unit = "deg/s", source = "..." }
    time_constant = { value = 0.1, unit = "s", source = "..." }

    [propeller]
    diameter, thrust_deduction, wake_fraction, kt_0, kq_0, kt_max, kq_max,
    advance_ratio_max, max_rpm, time_constant, roll_moment_factor

The forces are those of Fossen's REMUS 100 model (Python Vehicle Simulator
``remus100.py``; MSS ``remus100.m``; Allen et al. 2000 for the propeller):

* a fin at x with deflection delta in the flow of speed U (U^2 = u_r^2 + v_r^2 for a
  rudder, u_r^2 + w_r^2 for a stern plane): lift F = -1/2 rho U^2 A CL_delta delta
  along its axis, moment x F in yaw (rudder) or -x F in pitch (stern plane), and
  drag -1/2 rho U^2 A CL_delta delta^2 in surge;
* the propeller at n rps with the advance speed V_a = (1 - w) U (U the speed over
  ground, as Fossen): thrust X = rho D^4 (KT_0 |n| n + (KT_max - KT_0) / J_max (V_a / D) |n|)
  for n > 0 (the linearised Wageningen curve KT(J) = KT_0 + (KT_max - KT_0) J / J_max),
  rho D^4 KT_0 |n| n when braking, the same with KQ and D^5 for the torque; the hull
  receives (1 - t) X in surge and a fraction of the torque in roll.

Each actuator follows its command through a first-order lag with a rate limit,
within its angle (rpm) limits: :func:`lag_rate_step` integrates it exactly.

The command and state vector of a torpedo is (fin_1, ..., fin_k, rpm): the fins
in file order [rad], then the propeller [rpm].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import VehicleFileError
from auvtrack.model.entries import measured, reject_unknown

__all__ = ["Fin", "Propeller", "TorpedoArrays", "fins_from_list", "propeller_from_dict", "torpedo_arrays",
           "torpedo_forces_into", "lag_rate_step", "rpm_for_thrust", "FIN_FORCES"]

#: the fin kinds: the body axis of a fin's lift
FIN_FORCES = {"sway": 1, "heave": 2}

_FIN_KEYS = {"name": None, "force": None, "x": ("m", "any"), "area": ("m^2", "pos"), "lift_coefficient": ("1/rad", "pos"),
             "max_angle": ("deg", "pos"), "max_rate": ("deg/s", "pos"), "time_constant": ("s", "nonneg")}
_PROP_KEYS = {"diameter": ("m", "pos"), "thrust_deduction": ("1", "nonneg"), "wake_fraction": ("1", "nonneg"),
              "kt_0": ("1", "nonneg"), "kq_0": ("1", "nonneg"), "kt_max": ("1", "nonneg"), "kq_max": ("1", "nonneg"),
              "advance_ratio_max": ("1", "pos"), "max_rpm": ("rpm", "pos"), "time_constant": ("s", "nonneg"),
              "roll_moment_factor": ("1", "any")}


@dataclass(frozen=True)
class Fin:
    """A control fin: lift along ``force`` (1 sway, 2 heave) at x [m]; limits in rad and rad/s."""

    name: str
    force: int
    x: float
    area: float
    lift_coefficient: float
    max_angle: float
    max_rate: float
    time_constant: float


@dataclass(frozen=True)
class Propeller:
    """The propeller of :mod:`auvtrack.model.torpedo` (see there); max_rpm [rpm], time_constant [s]."""

    diameter: float
    thrust_deduction: float
    wake_fraction: float
    kt_0: float
    kq_0: float
    kt_max: float
    kq_max: float
    advance_ratio_max: float
    max_rpm: float
    time_constant: float
    roll_moment_factor: float
    max_rate: float = math.inf


def fins_from_list(entries, origin: str = "<vehicle>") -> tuple[Fin, ...]:
    """Validate the ``[[fins]]`` tables (see the module notes).

    Raises
    ------
    VehicleFileError
        Naming the key, e.g. ``fins[1].max_angle``, and what is allowed.
    """
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise VehicleFileError(f"{origin}: field fins must be a list of tables ([[fins]])", field="fins")
    out = []
    for i, e in enumerate(entries):
        where = f"fins[{i}]"
        reject_unknown(origin, where, e, _FIN_KEYS)
        for key in _FIN_KEYS:
            if key not in e:
                raise VehicleFileError(f"{origin}: field {where}.{key} is missing", field=f"{where}.{key}")
        name = e["name"]
        if not isinstance(name, str) or not name:
            raise VehicleFileError(f"{origin}: field {where}.name must be a non-empty text", field=f"{where}.name")
        if e["force"] not in FIN_FORCES:
            raise VehicleFileError(f"{origin}: field {where}.force = {e['force']!r}; allowed: 'sway' (a rudder) or "
                                   "'heave' (a stern plane)", field=f"{where}.force")
        v = {k: measured(origin, f"{where}.{k}", e[k], unit, rule=rule)
             for k, spec in _FIN_KEYS.items() if spec is not None for unit, rule in [spec]}
        if v["max_angle"] >= 90.0:
            raise VehicleFileError(f"{origin}: field {where}.max_angle = {v['max_angle']:g} deg; allowed: > 0 and < 90",
                                   field=f"{where}.max_angle")
        out.append(Fin(name, FIN_FORCES[e["force"]], v["x"], v["area"], v["lift_coefficient"],
                       math.radians(v["max_angle"]), math.radians(v["max_rate"]), v["time_constant"]))
    names = [f.name for f in out]
    if len(set(names)) != len(names):
        raise VehicleFileError(f"{origin}: two fins have the same name; names must be unique", field="fins")
    return tuple(out)


def propeller_from_dict(data, origin: str = "<vehicle>") -> Propeller:
    """Validate the ``[propeller]`` table (see the module notes); ``max_rate`` [rpm/s] is optional."""
    where = "propeller"
    if not isinstance(data, dict):
        raise VehicleFileError(f"{origin}: field propeller must be a table ([propeller])", field=where)
    reject_unknown(origin, where, data, set(_PROP_KEYS) | {"max_rate"})
    v = {}
    for key, (unit, rule) in _PROP_KEYS.items():
        if key not in data:
            raise VehicleFileError(f"{origin}: field {where}.{key} is missing (unit {unit!r})", field=f"{where}.{key}")
        v[key] = measured(origin, f"{where}.{key}", data[key], unit, rule=rule)
    for key in ("thrust_deduction", "wake_fraction"):
        if not v[key] < 1.0:
            raise VehicleFileError(f"{origin}: field {where}.{key} = {v[key]:g}; allowed: >= 0 and < 1",
                                   field=f"{where}.{key}")
    rate = measured(origin, f"{where}.max_rate", data["max_rate"], "rpm/s", rule="pos") if "max_rate" in data else math.inf
    return Propeller(**v, max_rate=rate)


class TorpedoArrays(NamedTuple):
    """Fins and propeller in the form the compiled kernels take (see :func:`torpedo_arrays`).

    fin_axis (k,) int: 1 sway, 2 heave; fin_x [m]; fin_gain = 1/2 rho A CL_delta [kg/m];
    prop: (rho D^4, rho D^5, D, 1 - w, 1 - t, KT_0, KQ_0, (KT_max - KT_0) / J_max,
    (KQ_max - KQ_0) / J_max, roll moment factor); lower/upper (k + 1,) the state
    limits [rad, rpm], rate (k + 1,) [rad/s, rpm/s], tc (k + 1,) the lags [s].
    """

    fin_axis: np.ndarray
    fin_x: np.ndarray
    fin_gain: np.ndarray
    prop: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rate: np.ndarray
    tc: np.ndarray


def torpedo_arrays(vehicle) -> TorpedoArrays:
    """Pack a torpedo vehicle's fins and propeller, in the water of its file (``rho``), for the compiled kernels."""
    fins, p = vehicle.fins, vehicle.propeller
    rho = float(vehicle.inputs["rho"]["value"])
    prop = np.array([rho * p.diameter**4, rho * p.diameter**5, p.diameter, 1.0 - p.wake_fraction, 1.0 - p.thrust_deduction,
                     p.kt_0, p.kq_0, (p.kt_max - p.kt_0) / p.advance_ratio_max, (p.kq_max - p.kq_0) / p.advance_ratio_max,
                     p.roll_moment_factor])
    limits = np.array([f.max_angle for f in fins] + [p.max_rpm])
    return TorpedoArrays(
        np.array([f.force for f in fins], dtype=np.int64), np.array([f.x for f in fins]),
        np.array([0.5 * rho * f.area * f.lift_coefficient for f in fins]), prop, -limits, limits.copy(),
        np.array([f.max_rate for f in fins] + [p.max_rate]), np.array([f.time_constant for f in fins] + [p.time_constant]))


@njit(cache=True, error_model="numpy", forceinline=True)
def torpedo_forces_into(ta, nu, nu_c, u, out):
    """out = the generalized force [N, N m] of the fins and propeller at state ``u`` (rad..., rpm).

    nu is the body velocity, nu_c the current in the body frame (see the module notes).
    """
    ur = nu[0] - nu_c[0]
    vr = nu[1] - nu_c[1]
    wr = nu[2] - nu_c[2]
    for j in range(6):
        out[j] = 0.0
    k = ta.fin_x.shape[0]
    drag = 0.0
    for i in range(k):
        d = u[i]
        if ta.fin_axis[i] == 1:
            U2 = ur * ur + vr * vr
            F = -ta.fin_gain[i] * U2 * d
            out[1] += F
            out[5] += ta.fin_x[i] * F
        else:
            U2 = ur * ur + wr * wr
            F = -ta.fin_gain[i] * U2 * d
            out[2] += F
            out[4] -= ta.fin_x[i] * F
        drag -= ta.fin_gain[i] * U2 * d * d
    p = ta.prop
    n = u[k] / 60.0
    if n > 0.0:
        Va = p[3] * np.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])
        X = p[0] * (p[5] * abs(n) * n + p[7] * (Va / p[2]) * abs(n))
        K = p[1] * (p[6] * abs(n) * n + p[8] * (Va / p[2]) * abs(n))
    else:
        X = p[0] * p[5] * abs(n) * n
        K = p[1] * p[6] * abs(n) * n
    out[0] = p[4] * X + drag
    out[3] = p[9] * K


@njit(cache=True, error_model="numpy", forceinline=True)
def lag_rate_step(x, c, tc, rate, h):
    """(x(h), mean of x over [0, h]) for x' = clip((c - x) / tc, -rate, rate), exactly.

    The rate limit holds while |c - x| > rate tc; then x approaches c exponentially.
    tc = 0: a pure rate limit; rate = inf: a pure first-order lag.
    """
    e = c - x
    s = 1.0 if e >= 0.0 else -1.0
    t1 = (abs(e) - rate * tc) / rate if abs(e) > rate * tc else 0.0
    if t1 >= h:
        return x + s * rate * h, x + s * rate * 0.5 * h
    x1 = x
    area = 0.0
    if t1 > 0.0:
        x1 = x + s * rate * t1
        area = x * t1 + s * rate * 0.5 * t1 * t1
    h2 = h - t1
    if tc > 0.0:
        g = np.exp(-h2 / tc)
        x2 = c + (x1 - c) * g
        area += c * h2 + (x1 - c) * tc * (1.0 - g)
    else:
        x2 = c
        area += c * h2
    return x2, area / h


@njit(cache=True, error_model="numpy", forceinline=True)
def rpm_for_thrust(ta, X, U):
    """The propeller speed [rpm] whose thrust (before the thrust deduction) is X [N] at speed U [m/s].

    The inverse of the thrust law of the module notes.  Forward, X(n) = a n^2 + b n with
    a = rho D^4 KT_0 and b = rho D^4 (KT_max - KT_0) / J_max V_a / D < 0 when moving ahead: the
    curve dips to X_min = -b^2 / (4 a) before it rises, so it has no single inverse.  This
    takes its larger root for every X >= X_min (continuous through X = 0: a small braking
    force is a slower propeller, not a jump to reverse), and reverses, n = -sqrt(-X / a),
    only below X_min.  Not clipped to the rpm limits.
    """
    p = ta.prop
    a = p[0] * p[5]
    b = p[0] * p[7] * (p[3] * U / p[2])
    X_min = -b * b / (4.0 * a) if b < 0.0 else 0.0
    if X >= X_min and (X >= 0.0 or b < 0.0):
        n = (-b + np.sqrt(max(b * b + 4.0 * a * X, 0.0))) / (2.0 * a)
    else:
        n = -np.sqrt(-X / a)
    return 60.0 * n
