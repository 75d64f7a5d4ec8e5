"""The controller's actuators: the generalized force it demands, as the commands its vehicle takes.

Step 4 of the control step (:mod:`auvtrack.control.step`) turns the law's
demand tau into what the actuators are sent, and reports the generalized force
those commands realise, which is what the observer is fed with (no wind-up when
the actuators cannot follow).  Two kinds, chosen by the vehicle:

:class:`DirectDrive`
    A vehicle driven by its generalized force (the paper's assumption): tau is
    limited to |tau_i| <= tau_max_i, nothing else.
:class:`ThrusterDrive`
    A vehicle with thrusters (``[[thrusters]]`` in its file), per step:

    1. the allocation of tau to thrust f (:func:`auvtrack.control.allocation.allocate_into`),
       with the thrusters the controller knows to have failed taken out from their
       time on.  A demand beyond what the thrusters give in a DOF alone is first
       limited to that reach (:func:`~auvtrack.control.allocation.attainable`): in the
       least-squares trade-off the marginal cost of a residual grows with the
       residual, and an unreachable pull of the PD law after a large error (thousands
       of newtons in heave) would otherwise outweigh the attitude, whatever the
       priorities;
    2. optionally, the thrust lag compensated over the interval: the thrusters
       follow f_ss with the first-order lag f' = (f_ss - f) / T_m, so the mean
       thrust over an interval of T is f_ss + (f(k) - f_ss) b with
       b = T_m / T (1 - exp(-T / T_m)); the command whose mean is the allocated f is
       f_ss = (f - b f(k)) / (1 - b), limited to the thrust range;
    3. the ESC pulse width of each thruster from the inverse thrust curve
       (:func:`auvtrack.model.thrusters.pwm_for_thrust`).  Around the dead band a
       thruster keeps its direction (branch) until the demand passes ``f_on`` on
       the other side (the direction hysteresis, default 0.01 N); meanwhile a demand
       of the other sign gives the band's edge on its branch, zero thrust.  A demand
       hovering around zero thus keeps one pulse width at the edge of the band
       instead of flipping across it at every step, and the thrust stays continuous
       in the demand.  A thruster starts at the neutral pulse width and leaves it
       for the first demand that is not zero;
    4. the thrust those pulse widths give on the controller's curve, through its
       model of the lag: the mean over the interval, and the generalized force
       B f_mean is what the observer sees.

The kernels run inside the simulation loop (no allocation, nopython mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.core import types
from numba.extending import overload

from auvtrack.control.allocation import (
    Allocation,
    allocate_into,
    allocation_work,
    attainable,
    build_allocation,
    default_weights,
)
from auvtrack.errors import ConfigurationError
from auvtrack.model.thrusters import (
    DOF_NAMES,
    ThrusterFault,
    check_faults,
    curve_rows,
    effectiveness_schedule,
    lag_coefficients,
    pwm_for_thrust,
    thrust_at_pwm,
    thrust_limits,
    unproducible_dofs,
)

__all__ = ["DirectDrive", "ThrusterDrive", "ThrusterFault", "ThrusterSettings", "build_thruster_drive", "controller_drive", "actuate", "actuator_state",
           "lag_coefficients", "STATE_ROWS"]

#: rows of the per-thruster actuator state: model thrust, branch, pulse width, mean thrust, allocated thrust
STATE_ROWS = 5


class DirectDrive(NamedTuple):
    """The generalized force goes to the vehicle as it is (limited by the controller's tau_max)."""

    n: int = 0


class ThrusterDrive(NamedTuple):
    """A thruster set as the controller knows it (see the module notes).

    ``configs`` is an :class:`~auvtrack.control.allocation.Allocation` whose arrays
    are stacked over configurations c (one more after each fault the controller
    knows of, from ``switch_times[c]`` on): ``B`` (nc, 6, n), ``P`` (nc, n, 6), ``A``
    (nc, 6 + n, n), ``s`` (nc, 6 + n), ``f_min``, ``f_max`` (nc, n); ``reach`` (nc, 6, 2)
    the largest force or moment per DOF alone, (max, min)
    (:func:`~auvtrack.control.allocation.attainable`).  Per thruster: the curve rows
    ``pwm`` and ``thrust`` (n, np) at the controller's supply voltage, ``neutral``
    [us], ``f_on`` [N] (the direction hysteresis), ``lag_a`` = exp(-T / T_m), ``lag_b`` (the
    interval-mean factor).
    """

    T: float
    switch_times: np.ndarray
    configs: Allocation
    reach: np.ndarray
    pwm: np.ndarray
    thrust: np.ndarray
    neutral: np.ndarray
    f_on: np.ndarray
    lag_a: np.ndarray
    lag_b: np.ndarray
    compensate_lag: bool


def build_thruster_drive(vehicle, T: float, voltage: float, *, faults=(), weights=None, compensate_lag: bool = False,
                         hysteresis: float = 0.01, epsilon: float | None = None) -> ThrusterDrive:
    """The controller's :class:`ThrusterDrive` for ``vehicle``'s thrusters at supply ``voltage`` [V].

    Parameters
    ----------
    vehicle : VehicleParameters
        With ``thrusters``.
    T : float
        Sampling time [s].
    voltage : float
        The supply voltage the controller assumes [V] (within the curves' range).
    faults : sequence of ThrusterFault
        Those with ``known`` change the allocation from their start on.
    weights : 6 floats, optional
        DOF priorities of the bounded allocation, on residuals relative to each DOF's
        reach (default :data:`~auvtrack.control.allocation.DEFAULT_PRIORITIES`: roll
        and pitch, then depth, then surge, sway and yaw).
    compensate_lag : bool
        Command the thrust whose interval mean is the allocated one (module notes, step 2).
    hysteresis : float
        The demand [N] beyond which a thruster changes direction (module notes, step 3).
    """
    th = vehicle.thrusters
    if not th:
        raise ConfigurationError(f"vehicle {vehicle.name!r} has no [[thrusters]]", field="thrusters")
    n = len(th)
    pwm_rows, thrust_rows, neutral = curve_rows(th, voltage)
    f_on = np.full(n, float(hysteresis))
    limits = thrust_limits(th, voltage)
    times, factors = effectiveness_schedule([f for f in check_faults(faults, n, [t.name for t in th]) if f.known], n)
    B0 = vehicle.B
    configs, reaches = [], []
    for row in factors:
        Bc = B0 * row                                  # a thruster at factor e gives e times its nominal thrust
        keep = row > 0
        lo = np.where(keep, limits[:, 0], 0.0)
        hi = np.where(keep, limits[:, 1], 0.0)
        cols = np.flatnonzero(keep)
        s = None if weights is None else default_weights(Bc[:, cols], lo[cols], hi[cols], vehicle.uncontrolled_dofs,
                                                          np.asarray(weights, dtype=float))
        if len(configs) and not vehicle.uncontrolled_dofs and (
                missing := unproducible_dofs(Bc[:, cols])):
            raise ConfigurationError(
                f"faults: with the thrusters the controller knows to have failed by t = {times[len(configs)]:g} s, "
                f"the others cannot produce {', '.join(DOF_NAMES[i] for i in missing)}; allowed: faults that leave "
                "every controlled DOF producible (or faults unknown to the allocator, known = false)", field="faults")
        alloc = build_allocation(Bc[:, cols], lo[cols], hi[cols], s,
                                 epsilon=epsilon,
                                 uncontrolled=vehicle.uncontrolled_dofs)
        P = np.zeros((n, 6))
        P[cols] = alloc.P
        A = np.zeros((6 + n, n))
        A[:, cols] = np.vstack([alloc.A[:6], np.zeros((n, len(cols)))])
        A[6 + cols, cols] = np.diag(alloc.A[6:])
        A[6 + np.flatnonzero(~keep), np.flatnonzero(~keep)] = 1.0   # a stopped thruster: f = 0, fixed by its limits
        configs.append((Bc, P, A, np.concatenate([alloc.s[:6], np.zeros(n)]), lo, hi, alloc.a_max))
        reach = attainable(Bc[:, cols], lo[cols], hi[cols], vehicle.uncontrolled_dofs)
        reaches.append(np.where(np.isnan(reach), 0.0, reach))
    tm = np.array([t.time_constant for t in th])
    a, b = lag_coefficients(tm, T)
    stacked = Allocation(*(np.ascontiguousarray(np.array([c[j] for c in configs])) for j in range(7)))
    return ThrusterDrive(float(T), times, stacked, np.ascontiguousarray(np.array(reaches)), pwm_rows, thrust_rows,
                         neutral, f_on, a, b, bool(compensate_lag))


def controller_drive(vehicle, settings, T: float, tau_max=None) -> ThrusterDrive | None:
    """The controller's actuators for ``vehicle``: its thrusters under ``settings`` (default settings if None),
    or None for a vehicle driven by tau directly; decided here for every caller.

    Raises
    ------
    ConfigurationError
        For thruster settings on a vehicle without thrusters, or a finite ``tau_max`` on one with
        them (their limits bound tau).
    """
    if not vehicle.thrusters:
        if settings is not None:
            raise ConfigurationError(f"thruster settings given, but vehicle {vehicle.name!r} has no [[thrusters]]",
                                     field="thrusters")
        return None
    if tau_max is not None and np.any(np.isfinite(np.asarray(tau_max, dtype=float))):
        raise ConfigurationError(f"tau_max = {np.asarray(tau_max).tolist()} for vehicle {vehicle.name!r}, which has "
                                 "thrusters: their limits (the thrust curve at the battery voltage) bound tau; "
                                 "allowed: no tau_max (or inf) for a vehicle with [[thrusters]]", field="tau_max")
    return (ThrusterSettings() if settings is None else settings).drive(vehicle, T)


def actuator_state(act) -> tuple[np.ndarray, np.ndarray]:
    """(state (STATE_ROWS, n), allocation scratch) of an actuator record, zero (at rest, all thrusters neutral)."""
    n = act.configs.B.shape[2] if isinstance(act, ThrusterDrive) else 0
    return np.zeros((STATE_ROWS, n)), allocation_work(n)


def actuate(act, tau_max, t, tau, state, work):
    """Step 4 of the control step: limit or allocate the demand tau in place; True if tau changed (compiled code only)."""
    raise NotImplementedError("actuate is called from compiled code")


_JIT = {"cache": True, "error_model": "numpy"}


@njit(cache=True, error_model="numpy", forceinline=True)
def _limit(tau_max, tau):
    saturated = False
    for i in range(6):
        if tau[i] > tau_max[i]:
            tau[i] = tau_max[i]
            saturated = True
        elif tau[i] < -tau_max[i]:
            tau[i] = -tau_max[i]
            saturated = True
    return saturated


@njit(cache=True, error_model="numpy", forceinline=True)
def _configuration(times, t):
    c = 0
    while c + 1 < times.shape[0] and times[c + 1] <= t:
        c += 1
    return c


@njit(cache=True, error_model="numpy")
def _drive_thrusters(act, t, tau, state, work):
    """The thruster steps 1-4 of the module notes; tau becomes B f_mean."""
    c = _configuration(act.switch_times, t)
    k = act.configs
    alloc = Allocation(k.B[c], k.P[c], k.A[c], k.s[c], k.f_min[c], k.f_max[c], k.a_max[c])
    f_model, branch, pwm, f_mean, f_alloc = state[0], state[1], state[2], state[3], state[4]
    finite = True
    for j in range(6):
        finite = finite and abs(tau[j]) < math.inf
    if not finite:                             # a non-finite demand: no command, and a non-finite result
        for i in range(state.shape[1]):        # (the real-time controller then refuses the step)
            state[2, i] = math.nan
            state[3, i] = math.nan
        for j in range(6):
            tau[j] = math.nan
        return True
    reach = act.reach[c]
    for j in range(6):                         # step 1: a demand beyond a DOF's reach is limited to it
        if tau[j] > reach[j, 0]:
            tau[j] = reach[j, 0]
        elif tau[j] < reach[j, 1]:
            tau[j] = reach[j, 1]
    allocate_into(alloc, tau, f_alloc, work)
    n = f_alloc.shape[0]
    for i in range(n):
        f = f_alloc[i]
        if act.compensate_lag and act.lag_b[i] > 0.0:
            f = (f - act.lag_b[i] * f_model[i]) / (1.0 - act.lag_b[i])
            f = min(max(f, alloc.f_min[i]), alloc.f_max[i])
        on = act.f_on[i]                       # the hysteresis: a branch is left only for a demand beyond -on
        if f > on or (branch[i] == 0.0 and f > 0.0):
            branch[i] = 1.0
        elif f < -on or (branch[i] == 0.0 and f < 0.0):
            branch[i] = -1.0
        if branch[i] == 0.0 or alloc.f_max[i] == alloc.f_min[i]:
            p = act.neutral[i]
        else:
            p = pwm_for_thrust(act.pwm[i], act.thrust[i], act.neutral[i], branch[i], f)
        pwm[i] = p
        f_ss = thrust_at_pwm(act.pwm[i], act.thrust[i], p)
        f_mean[i] = f_ss + (f_model[i] - f_ss) * act.lag_b[i]
        f_model[i] = f_ss + (f_model[i] - f_ss) * act.lag_a[i]
    B = alloc.B
    for j in range(6):
        acc = 0.0
        for i in range(n):
            acc += B[j, i] * f_mean[i]
        tau[j] = acc
    return True


@overload(actuate, jit_options=_JIT, inline="always")
def _actuate(act, tau_max, t, tau, state, work):
    if isinstance(act, types.BaseNamedTuple) and act.instance_class is ThrusterDrive:
        def impl(act, tau_max, t, tau, state, work):
            return _drive_thrusters(act, t, tau, state, work)
    else:
        def impl(act, tau_max, t, tau, state, work):
            return _limit(tau_max, tau)
    return impl


@dataclass(frozen=True)
class ThrusterSettings:
    """How a vehicle with thrusters is flown: battery, faults, allocation priorities, lag compensation.

    Parameters
    ----------
    voltage : float
        Battery (ESC supply) voltage [V], within the thrust curves' measured range
        (the T200: 10-20 V).  Default 16 V, the T200 sheet nearest a charged 4S battery.
    controller_voltage : float, optional
        The voltage the controller's inverse curve assumes (default: ``voltage``).
    faults : sequence of ThrusterFault or dicts
        Thrusters losing effectiveness or stopping during the run.
    priorities : 6 floats, optional
        DOF priorities of the bounded allocation, on residuals relative to each DOF's
        reach (default: roll and pitch 100, depth 10, surge, sway and yaw 1).
    compensate_lag : bool
        The controller commands the thrust whose interval mean is the allocated one
        (default off: the allocated thrust is commanded; docs/bluerov2.md measures both).
    hysteresis : float
        A thruster changes direction for a demand beyond this [N] on the other side
        (no chattering across the dead band), >= 0.
    """

    voltage: float = 16.0
    controller_voltage: float | None = None
    faults: tuple = ()
    priorities: object = None
    compensate_lag: bool = False
    hysteresis: float = 0.01

    def __post_init__(self):
        for name in ("voltage", "controller_voltage"):
            v = getattr(self, name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigurationError(field=name, value=v, allowed="a finite voltage > 0 [V]")
        h = self.hysteresis
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h >= 0):
            raise ConfigurationError(field="hysteresis", value=h, allowed="a finite number >= 0 [N]")
        faults = tuple(f if isinstance(f, ThrusterFault) else ThrusterFault(**f) for f in (self.faults or ()))
        object.__setattr__(self, "faults", faults)
        if self.priorities is not None:
            arr = np.asarray(self.priorities, dtype=float)
            if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ConfigurationError(field="priorities", value=self.priorities, allowed="6 finite numbers >= 0")
            object.__setattr__(self, "priorities", tuple(arr.tolist()))

    def drive(self, vehicle, T: float) -> ThrusterDrive:
        """The controller's record for ``vehicle`` (its model of the thrusters) at sampling time T."""
        return build_thruster_drive(vehicle, T, self.voltage if self.controller_voltage is None else self.controller_voltage,
                                    faults=self.faults, weights=self.priorities, compensate_lag=self.compensate_lag,
                                    hysteresis=self.hysteresis)
