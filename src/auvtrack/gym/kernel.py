"""The environments' step, compiled: N vehicles in one call, each through the simulator's own parts.

Per vehicle and step k, the same sequence as the simulator's loop
(:func:`auvtrack.sim.engine.closed_loop_kernel`): the measurement eta(k) + noise,
nu(k) + noise; the input of the action mode; the plant's actuators
(:func:`~auvtrack.plants.thrusters.apply_actuators`); the ocean current; the plant
step (:func:`~auvtrack.plants.plant_step`).  The action modes:

``MODE_TAU``
    tau = a * scale (a in [-1, 1]^6), limited or allocated to the thrusters by the
    controller's actuators (:func:`~auvtrack.control.actuators.actuate`).
``MODE_THRUSTERS``
    each thruster's pulse width, mid + a * half (a in [-1, 1]^n).
``MODE_RESIDUAL``
    the scenario's control law and observer (:func:`~auvtrack.control.step.control_step`),
    with a * scale added to their tau before the actuators (the observer is told).

During a start hold (k < n_hold) every mode flies the scenario's controller with no
addition; :func:`batch_step` with ``hold_only`` runs the hold to its end in one call.

Then the reward of the step, the termination (the state diverged, or the vehicle lost
its reference) and the truncation (the mission's last step), and the observation at
k + 1 (:mod:`auvtrack.gym.env` documents its layout).
"""

from __future__ import annotations

import math

from numba import njit

from auvtrack.control.actuators import actuate
from auvtrack.control.step import control_start, control_step
from auvtrack.model.kinematics import J_inv_times_trig_into, trig_into, wrap_angle
from auvtrack.plants import plant_step
from auvtrack.plants.thrusters import apply_actuators
from auvtrack.plants.torpedo import body_current_into
from auvtrack.sim.engine import state_status

__all__ = ["MODE_TAU", "MODE_THRUSTERS", "MODE_RESIDUAL", "batch_step", "bundle_step", "PARAMS", "SCRATCH_ROWS", "LOST_POSITION",
           "LOST_ATTITUDE", "TRUNCATED"]

MODE_TAU, MODE_THRUSTERS, MODE_RESIDUAL = 0, 1, 2
#: status codes beyond the simulator's (:data:`auvtrack.sim.engine.STATUS_TEXT`: 1-3 diverged)
LOST_POSITION, LOST_ATTITUDE, TRUNCATED = 4, 5, 6
#: the entries of the float settings vector, in order
PARAMS = ("T", "mode", "n_hold", "N", "preview", "stride", "lost_position_m", "lost_attitude_rad", "w_position",
          "w_attitude", "w_effort", "w_smoothness", "observe_disturbance", "rest_per_step")
(_T, _MODE, _HOLD, _N, _PREVIEW, _STRIDE, _LOST, _ANGLE, _WPOS, _WATT, _WEFF, _WSMOOTH, _DHAT,
 _REST) = range(len(PARAMS))
#: rows of 6 of the shared scratch
SCRATCH_ROWS = 19


@njit(cache=True, error_model="numpy", inline="always")
def _row(a, k):
    """Row k of a per-step input, or its one row (an input constant over the episode).

    Inlined by numba (not compiled apart): it returns a view, which a kernel compiled without
    reference counting, as the callers are, cannot return."""
    return a[k] if a.shape[0] > 1 else a[0]


@njit(cache=True, error_model="numpy", forceinline=True)
def _measure(noise_eta, noise_nu, k, eta, nu, eta_m, nu_m):
    ne, nn = _row(noise_eta, k), _row(noise_nu, k)
    for j in range(6):
        eta_m[j] = eta[j] + ne[j]
        nu_m[j] = nu[j] + nn[j]


@njit(cache=True, error_model="numpy", forceinline=True)
def _turned(ref, r, m, out, offset):
    """Row r of a reference (eta_d or its rate) turned about the vertical axis by the vehicle's mission
    heading alpha: m = (bank entry, cos alpha, sin alpha, alpha); x, y turned, psi + offset (alpha for
    eta_d, 0 for a rate), the rest as it is.  Beyond the padded end: its last row."""
    row = ref[min(r, ref.shape[0] - 1)]
    out[0] = m[1] * row[0] - m[2] * row[1]
    out[1] = m[2] * row[0] + m[1] * row[1]
    out[2] = row[2]
    out[3] = row[3]
    out[4] = row[4]
    out[5] = row[5] + offset


@njit(cache=True, error_model="numpy", forceinline=True)
def _window(ref_eta, ref_rate, k, m, win_eta, win_rate):
    """The vehicle's reference at steps k, k + 1, k + 2 (the control step's rows), turned by its heading."""
    for j in range(3):
        _turned(ref_eta, k + j, m, win_eta[j], m[3])
        _turned(ref_rate, k + j, m, win_rate[j], 0.0)


@njit(cache=True, error_model="numpy", forceinline=True)
def _put(obs, j, value, bound):
    """obs[j] = value within [-bound, bound] (0 for a value that is not finite)."""
    if not math.isfinite(value):
        value = 0.0
    obs[j] = min(max(value, -bound[j]), bound[j])


@njit(cache=True, error_model="numpy")
def _actuate(act, tau_max, t, tau, state, work):
    """The controller's actuators on the agent's tau (a call of its own: numba inlines actuate once per function)."""
    return actuate(act, tau_max, t, tau, state, work)


@njit(cache=True, error_model="numpy")
def _observe(params, ref_eta, m, win_eta, win_rate, k, eta_m, nu_m, dhat, bound, obs, buf):
    """The observation at step k from the measurement (see :mod:`auvtrack.gym.env`); the reference's
    rows k.. in ``win_eta``, ``win_rate``, the later points from ``ref_eta`` turned by ``m``."""
    vec, out, c, ahead = buf[6], buf[7], buf[11], buf[12]
    trig_into(win_eta[0], c)
    J_inv_times_trig_into(c, win_rate[0], out)          # nu_d = J^-1(eta_d) eta_d_dot
    for j in range(6):
        _put(obs, 6 + j, nu_m[j], bound)
        _put(obs, 12 + j, nu_m[j] - out[j], bound)
    trig_into(eta_m, c)                                 # the measured angles' sines and cosines, once
    for j in range(3):
        vec[j] = eta_m[j] - win_eta[0, j]
        vec[j + 3] = 0.0
    J_inv_times_trig_into(c, vec, out)                  # R^T (p - p_d): the position error in the body frame
    for j in range(3):
        _put(obs, j, out[j], bound)
        _put(obs, 3 + j, wrap_angle(eta_m[3 + j] - win_eta[0, 3 + j]), bound)
    n_preview, stride = int(params[_PREVIEW]), int(params[_STRIDE])
    o = 18
    for p in range(1, n_preview + 1):
        _turned(ref_eta, k + p * stride, m, ahead, m[3])
        for j in range(3):
            vec[j] = ahead[j] - eta_m[j]
        J_inv_times_trig_into(c, vec, out)
        for j in range(3):
            _put(obs, o + j, out[j], bound)
        _put(obs, o + 3, wrap_angle(ahead[5] - eta_m[5]), bound)
        o += 4
    if params[_DHAT] != 0.0:
        for j in range(6):
            _put(obs, o + j, dhat[j], bound)


@njit(cache=True, error_model="numpy", _nrt=False)
def _vehicle_step(params, scales, shared, ctl, model_c, z, act_state, actp, i, X_all, F_all, K_all, inputs, action_all,
                  bound, obs_all, reward, flags_all, hold_only):
    """Vehicle i's step (its rows of :func:`batch_step`'s arrays, taken here).

    Compiled without numba's reference counting, as the simulator's loop: it allocates
    nothing, and the counts numba would keep on every view cost about half the step.
    """
    plant, model_p, d, p_work, buf, thrust, w = shared
    cw = (w[0], w[1], w[2], w[3], w[4], w[5], act_state, w[7])
    X, F, K, action, obs, flags = X_all[i], F_all[i], K_all[i], action_all[i], obs_all[i], flags_all[i]
    noise_eta, noise_nu, current = inputs[0][i], inputs[1][i], inputs[2][i]
    m = _row(inputs[5], i)                              # the vehicle's mission: bank entry, its heading
    ref_eta, ref_rate = inputs[3][int(m[0])], inputs[4][int(m[0])]
    win_eta, win_rate = buf[13:16], buf[16:19]
    T = params[_T]
    mode = int(params[_MODE])
    n_hold, N = int(params[_HOLD]), int(params[_N])
    lost, angle_limit = params[_LOST], params[_ANGLE]
    scale, pwm_mid, pwm_half = scales
    eta_m, nu_m, extra, tau_d, nu_c, c = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5]
    eta_next, nu_next, vec = buf[8], buf[9], buf[10]
    law, observer, tau_max, act = ctl
    eta, nu, tau, dhat, tau_prev = X[0], X[1], X[2], X[3], X[4]
    k = K[0]
    if K[2] == 0:
        _measure(noise_eta, noise_nu, k, eta, nu, eta_m, nu_m)
        control_start(law, observer, z, eta_m, nu_m, cw)
        K[2] = 1
    status = 0
    stepped = False                                     # whether the window holds step k's rows
    while True:
        if hold_only and k >= n_hold:
            break
        hold = k < n_hold
        t = k * T
        _measure(noise_eta, noise_nu, k, eta, nu, eta_m, nu_m)
        pwm = cw[6][2]
        if hold or mode == MODE_RESIDUAL:
            for j in range(6):
                extra[j] = 0.0 if hold else min(max(action[j], -1.0), 1.0) * scale[j]
            _window(ref_eta, ref_rate, k, m, win_eta, win_rate)
            control_step(law, observer, tau_max, act, model_c, z, t, eta_m, nu_m, win_eta, win_rate, d[k], extra,
                         tau, dhat, cw)
        elif mode == MODE_TAU:
            for j in range(6):
                tau[j] = min(max(action[j], -1.0), 1.0) * scale[j]
            _actuate(act, tau_max, t, tau, cw[6], cw[7])
        else:
            for j in range(pwm.shape[0]):
                pwm[j] = pwm_mid[j] + min(max(action[j], -1.0), 1.0) * pwm_half[j]
        apply_actuators(actp, t, tau, pwm, d[k], tau_d, thrust, F)
        cur = _row(current, k)
        if cur[0] != 0.0 or cur[1] != 0.0 or cur[2] != 0.0:
            body_current_into(eta, cur, vec, nu_c)
        else:
            for j in range(6):
                nu_c[j] = 0.0
        trig_into(eta, c)
        plant_step(plant, model_p, c, eta, nu, tau_d, nu_c, eta_next, nu_next, p_work)
        for j in range(6):
            eta[j] = eta_next[j]
            nu[j] = nu_next[j]
        k += 1
        status = state_status(eta, nu)
        _window(ref_eta, ref_rate, k, m, win_eta, win_rate)
        stepped = True
        pos = math.sqrt((eta[0] - win_eta[0, 0]) ** 2 + (eta[1] - win_eta[0, 1]) ** 2
                        + (eta[2] - win_eta[0, 2]) ** 2)
        att2, worst = 0.0, 0.0
        for j in range(3, 6):
            a = abs(wrap_angle(eta[j] - win_eta[0, j]))
            att2 += a * a
            worst = max(worst, a)
        if status == 0 and not pos <= lost:
            status = LOST_POSITION
        elif status == 0 and not worst <= angle_limit:
            status = LOST_ATTITUDE
        if not hold:
            effort, smooth = 0.0, 0.0
            for j in range(6):
                effort += tau[j] * tau[j]
                if k - 1 > n_hold:
                    smooth += abs(tau[j] - tau_prev[j])
            r = -(params[_WPOS] * pos * T + params[_WATT] * math.sqrt(att2) * T + params[_WEFF] * effort * T
                  + params[_WSMOOTH] * smooth)
            if status != 0:                # each step left at a bound of every term (rest_per_step)
                rest = params[_REST]
                r = (r if math.isfinite(r) else -rest) - rest * (N - k)
            reward[i] = r
        for j in range(6):
            tau_prev[j] = tau[j]
        if status != 0 or not hold_only:
            break
    K[0] = k
    if status != 0:
        K[1] = status
        flags[0] = True
    elif k >= N and not hold_only:
        K[1] = TRUNCATED
        flags[1] = True
    _measure(noise_eta, noise_nu, k, eta, nu, eta_m, nu_m)
    if not stepped:                                     # a hold flown to its end before this call: no step taken
        _window(ref_eta, ref_rate, k, m, win_eta, win_rate)
    _observe(params, ref_eta, m, win_eta, win_rate, k, eta_m, nu_m, dhat, bound, obs, buf)


@njit(cache=True, error_model="numpy")
def batch_step(params, scales, shared, recs, states, X, F, K, inputs, action, bound, obs, reward, flags, hold_only):
    """Advance every vehicle i whose status K[i, 1] is 0 by one step (``hold_only``: through its start hold).

    Parameters
    ----------
    params : ndarray
        The settings (:data:`PARAMS`).
    scales : (scale (6,), pwm_mid (n,), pwm_half (n,))
        The action's scale [N, N m] (``MODE_TAU``: the full-scale tau; ``MODE_RESIDUAL``: the
        residual's), and the pulse widths [us] of a thruster command of 0 and its half range.
    shared : (plant, model_p, d, plant work, scratch (SCRATCH_ROWS, 6), thrust scratch (n,), control work)
        The plant record and model, the disturbance d(k) [N, N m].
    recs : typed List of (controller, model_c, plant actuators)
        The controller (:class:`~auvtrack.control.settings.Controller`), its model and the
        plant's actuators: one item for every vehicle (their episodes differ in nothing but
        their state), or one per vehicle (a law with a state of its own, randomized episodes).
        Taken out of the list only when it changes: each take counts the references of
        every array in it.
    states : typed List of (z, actuator state)
        Per vehicle: the observer state and the actuators' state (row 6 of the control
        step's work, :func:`~auvtrack.control.step.control_work`; the other rows are scratch,
        shared: the last one of ``shared``).
    X : ndarray (n_env, 5, 6)
        Per vehicle: eta, nu, the tau it received, the disturbance estimate, the tau of the step before.
    F : ndarray (n_env, n)
        Per vehicle: the plant's thrust state.
    K : ndarray (n_env, 3) of int64
        Per vehicle: the step k, the status (0: running; 1-3 diverged, 4-5 lost, 6 truncated;
        -1: left alone by this call), whether its controller has started.
    inputs : (noise_eta, noise_nu, current, ref_eta, ref_rate, mission)
        Per vehicle and step (n_env, N + 1 or 1, 6), (n_env, N + 1 or 1, 6), (n_env, N or 1, 3); the
        padded references of a bank of missions (n_bank, rows, 6) twice, and each vehicle's mission
        (n_env or 1, 4): its bank entry, cos alpha, sin alpha and alpha, the heading it is turned by
        about the vertical axis (one bank entry, turned by 0, for a fixed mission).
    action : ndarray (n_env, 6 or n)
    bound : ndarray (n_obs,)
        The observation's bounds.
    obs, reward, flags
        Outputs: the observation (n_env, n_obs), the reward (n_env,), terminated and truncated (n_env, 2).
    """
    ctl, model_c, actp = recs[0]
    taken = 0
    for i in range(X.shape[0]):
        if K[i, 1] < 0:                       # not this call's (a vehicle the call's caller resets)
            continue
        flags[i, 0] = False
        flags[i, 1] = False
        reward[i] = 0.0
        if K[i, 1] != 0:                      # ended (in its start hold, or waiting for its reset): said again
            if not hold_only:
                flags[i, 0] = K[i, 1] != TRUNCATED
                flags[i, 1] = K[i, 1] == TRUNCATED
            continue
        r = i if len(recs) > 1 else 0
        if r != taken:
            ctl, model_c, actp = recs[r]
            taken = r
        z, act_state = states[i]
        _vehicle_step(params, scales, shared, ctl, model_c, z, act_state, actp, i, X, F, K, inputs, action, bound, obs,
                      reward, flags, hold_only)

@njit(cache=True, error_model="numpy")
def bundle_step(bundle, hold_only):
    """:func:`batch_step` with its arguments in the one item of a typed List (``bundle``).

    One argument instead of thirty: a call from Python converts each argument (about
    0.1 us per array, more for the records), which for one vehicle costs more than its step.
    """
    params, scales, shared, recs, states, X, F, K, inputs, action, bound, obs, reward, flags = bundle[0]
    batch_step(params, scales, shared, recs, states, X, F, K, inputs, action, bound, obs, reward, flags, hold_only)
