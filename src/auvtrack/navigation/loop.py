"""The navigation step: measure from the true state, predict, update, delayed fixes; and an offline run.

:func:`navigation_step` is the compiled step a closed loop calls once per sampling instant
k >= 1 with the true states at k - 1 and k: it makes the IMU sample of the interval and the
measurements of step k (:mod:`auvtrack.navigation.sensors`), advances the filter
(:mod:`auvtrack.navigation.ekf`) and writes the estimate eta_hat(k), nu_hat(k).
:func:`run_navigation` runs it along a recorded true trajectory (a simulation's eta, nu)
and returns the estimates, covariances and the normalized innovations of every sensor.

The order within a step is fixed: prediction with the IMU, then the AHRS attitude, the
depth, the DVL and last the acoustic fixes measured at that step.  A fix arriving at step k
that was measured at step j = k - latency/T is applied at step j: the filter restores its
predicted state of step j from the history, applies step j's measurements and the fix, and
runs forward through the stored IMU samples and measurements of steps j+1..k, rewriting the
history as it goes (so that a later fix builds on this one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError
from auvtrack.navigation.ekf import (
    MEAS_COLUMNS,
    NE,
    NX,
    euler_from_quat,
    euler_rate_matrix,
    filter_predict,
    filter_update,
    quat_exp,
    quat_from_euler,
    quat_multiply,
    rotation_from_quat,
    rotation_log,
)
from auvtrack.navigation.sensors import NavigationNoise, SensorSuite, realize

__all__ = ["Navigation", "FilterSettings", "FLOORS", "NavigationFilter", "build_filter", "run_navigation", "NavigationRun",
           "navigation_step", "navigation_start", "SENSOR_NAMES"]

SENSOR_NAMES = ("ahrs", "depth", "dvl", "usbl")
# indices into the sensor parameter vector
_ATT, _HEAD, _DEPTH, _RES, _DVL0, _DVLP, _ALT, _SEABED, _U0, _UR, _UOUT, _TX, _MOUNT = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14)
# the least std the filter gives each measurement (FilterSettings' floors): attitude, depth, DVL, acoustic fix
_F_ATT, _F_DEPTH, _F_DVL, _F_FIX = 23, 24, 25, 26
_SP = 27


#: the filter's floors, settings of FilterSettings: the least noise it assumes, whatever the sensors' own
FLOORS = ("min_attitude_noise", "min_depth_noise", "min_dvl_noise", "min_fix_noise", "prediction_noise")


@dataclass(frozen=True)
class FilterSettings:
    """The filter's own settings: outlier gate, history, initial uncertainty.

    gate : probability of the chi-square quantile a normalized innovation must not exceed
        (0.999: one good measurement in a thousand is rejected).
    history : time [s] the filter keeps to apply a delayed fix at its measurement time; longer
        than the acoustic fix's latency.
    position_std, velocity_std, attitude_std : the initial error's std [m, m/s, rad]; the
        biases' and the compass error's come from the sensors (their turn-on std).
    min_attitude_noise, min_depth_noise, min_dvl_noise, min_fix_noise : the least std the
        filter gives a measurement of the AHRS [rad], the depth sensor [m], the DVL [m/s]
        and the acoustic fix [m], whatever the sensor's own (which may be 0, an ideal sensor).
    prediction_noise : the least std [m] of one prediction step's position: the strapdown
        integration p + T v + T^2 a / 2 is exact only for a constant acceleration (its error
        is about T^3 |jerk| / 12, 1e-6 m on the paper's mission), so an ideal IMU still leaves
        the filter a model error to allow for.

    With the floors an ideal sensor is the limit of ever better ones: a filter that believed a
    measurement or its own prediction exact would collapse its covariance onto an estimate
    that still carries rounding, linearisation and model errors, then gate every later
    measurement out (tests/test_navigation.py walks noise to 0 on each sensor and each pair).
    The measurements' second-order terms in the attitude error are allowed for the same way
    (module :mod:`auvtrack.navigation.loop`, ``_apply``).
    """

    gate: float = 0.999
    history: float = 5.0
    position_std: float = 1.0
    velocity_std: float = 0.05
    attitude_std: float = 0.02
    min_attitude_noise: float = 1e-5
    min_depth_noise: float = 1e-4
    min_dvl_noise: float = 1e-4
    min_fix_noise: float = 1e-3
    prediction_noise: float = 1e-5

    def __post_init__(self):
        if isinstance(self.gate, bool) or not isinstance(self.gate, (int, float)) or not (0.5 <= self.gate < 1.0):
            raise ConfigurationError(f"navigation.gate = {self.gate!r}; allowed: a probability in [0.5, 1)",
                                     field="navigation.gate")
        for name in ("history", "position_std", "velocity_std", "attitude_std", *FLOORS):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigurationError(f"navigation.{name} = {v!r}; allowed: a finite number > 0",
                                         field=f"navigation.{name}")


@dataclass(frozen=True)
class Navigation:
    """Navigation in the loop: the controller flies on the filter's estimate from these sensors.

    suite : the sensors; filter : the filter's settings; seed : the seed of the sensors'
    noise, biases, dropouts and outliers (any value :func:`numpy.random.default_rng` takes).
    """

    suite: SensorSuite = field(default_factory=SensorSuite)
    filter: FilterSettings = field(default_factory=FilterSettings)
    seed: object = 0


@dataclass
class NavigationFilter:
    """A filter built for one sensor suite and period: the compiled step's parameters and state."""

    suite: SensorSuite
    settings: FilterSettings
    T: float
    params: np.ndarray         # filter_predict's (g, T, phi_c, q_v, q_p, q_pv, q_theta, q_ba, q_bg, q_c)
    sensors: np.ndarray        # the sensor parameters (see the module's indices)
    gates: np.ndarray          # chi-square quantiles of dimension 1 and 3
    history_steps: int
    latency_steps: int
    initial_std: np.ndarray    # (16,)


def build_filter(suite: SensorSuite, settings: FilterSettings, T: float, gravity: float = 9.81) -> NavigationFilter:
    """The filter of a suite at period T (the noise model of the filter is the sensors' own).

    Raises
    ------
    ConfigurationError
        If the acoustic fix's latency is not shorter than the filter's history.
    """
    from scipy.stats import chi2

    a = suite.ahrs
    phi = math.exp(-T / a.heading_error_time)
    sa2, sg2 = a.accel_noise ** 2, a.gyro_noise ** 2
    params = np.array([gravity, T, phi, sa2 * T, sa2 * T ** 3 / 4, sa2 * T ** 2 / 2, sg2 * T,
                       a.accel_bias_walk ** 2 * T, a.gyro_bias_walk ** 2 * T, a.heading_error ** 2 * (1 - phi * phi)])
    s = settings
    params[4] = max(params[4], s.prediction_noise ** 2)   # the position step's model error (FilterSettings' notes)
    sp = np.zeros(_SP)
    sp[_F_ATT], sp[_F_DEPTH], sp[_F_DVL], sp[_F_FIX] = (s.min_attitude_noise, s.min_depth_noise, s.min_dvl_noise,
                                                        s.min_fix_noise)
    sp[_ATT], sp[_HEAD] = a.attitude_noise, a.heading_noise
    if suite.depth is not None:
        sp[_DEPTH], sp[_RES] = suite.depth.noise, suite.depth.resolution
    if suite.dvl is not None:
        d = suite.dvl
        sp[_DVL0], sp[_DVLP], sp[_ALT], sp[_SEABED] = d.noise, d.noise_proportional, d.max_altitude, d.seabed_depth
        sp[_MOUNT:_MOUNT + 9] = np.asarray(d.mounting, dtype=float).ravel()
    else:
        sp[_MOUNT:_MOUNT + 9] = np.eye(3).ravel()
    history = max(2, int(round(settings.history / T)))
    latency = 0
    if suite.usbl is not None:
        u = suite.usbl
        sp[_U0], sp[_UR], sp[_UOUT] = u.noise, u.noise_per_range, u.outlier_noise
        sp[_TX:_TX + 3] = u.transceiver
        latency = int(round(u.latency / T))
        if latency >= history:
            raise ConfigurationError(f"usbl.latency = {u.latency:g} s is not shorter than the filter's history "
                                     f"navigation.history = {settings.history:g} s; allowed: a latency <= "
                                     f"{(history - 1) * T:g} s, or a longer history", field="usbl.latency")
    s = settings
    initial = np.concatenate([[s.position_std] * 3, [s.velocity_std] * 3, [s.attitude_std] * 3,
                              [a.accel_bias] * 3, [a.gyro_bias] * 3, [a.heading_error]])
    # a state with no initial uncertainty at all would make P singular: keep every variance > 0
    initial = np.maximum(initial, 1e-9)
    gates = np.array([chi2.ppf(s.gate, 1), chi2.ppf(s.gate, 3)])
    return NavigationFilter(suite, settings, float(T), params, sp, gates, history, latency, initial)


# ------------------------------------------------------------------------------------------ compiled

@njit(cache=True, error_model="numpy")
def _imu_sample(eta0, nu0, eta1, nu1, T, g, bias_g, bias_a, noise_g, noise_a, R0, R1, q0, q1, dq, conj, w, out):
    """out = (f_m, w_m): the IMU's mean specific force and rate over [k-1, k] from the true states.

    conj (4,), w (3,): scratch (the loop allocates nothing)."""
    quat_from_euler(eta0[3], eta0[4], eta0[5], q0)
    quat_from_euler(eta1[3], eta1[4], eta1[5], q1)
    rotation_from_quat(q0, R0)
    rotation_from_quat(q1, R1)
    conj[0], conj[1], conj[2], conj[3] = q0[0], -q0[1], -q0[2], -q0[3]
    quat_multiply(conj, q1, dq)
    rotation_log(dq, w)
    for i in range(3):
        v0 = R0[i, 0] * nu0[0] + R0[i, 1] * nu0[1] + R0[i, 2] * nu0[2]
        v1 = R1[i, 0] * nu1[0] + R1[i, 1] * nu1[1] + R1[i, 2] * nu1[2]
        conj[i] = (v1 - v0) / T
    conj[2] -= g
    for i in range(3):
        out[i] = R0[0, i] * conj[0] + R0[1, i] * conj[1] + R0[2, i] * conj[2] + bias_a[i] + noise_a[i]
        out[3 + i] = w[i] / T + bias_g[i] + noise_g[i]


@njit(cache=True, error_model="numpy")
def _measure(eta, nu, k, noise, sp, m):
    """m (MEAS_COLUMNS,) = the on-time measurements of step k from the true state (flags 0/1)."""
    att, depth_n, dvl_n, avail = noise[4], noise[6], noise[7], noise[10]
    for i in range(MEAS_COLUMNS):
        m[i] = 0.0
    if avail[k, 0]:
        for i in range(3):
            m[i] = eta[3 + i] + att[k, i]
        m[2] = math.atan2(math.sin(m[2]), math.cos(m[2]))
        m[3] = 1.0
    if avail[k, 1]:
        z = eta[2] + depth_n[k]
        res = sp[_RES]
        if res > 0:
            z = res * math.floor(z / res + 0.5)
        m[4], m[5] = z, 1.0
    if avail[k, 2] and (math.isinf(sp[_SEABED]) or sp[_SEABED] - eta[2] <= sp[_ALT]):
        speed = math.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])
        sigma = sp[_DVL0] + sp[_DVLP] * speed
        for i in range(3):                     # v_dvl = R_m^T v_body
            m[6 + i] = (sp[_MOUNT + i] * nu[0] + sp[_MOUNT + 3 + i] * nu[1] + sp[_MOUNT + 6 + i] * nu[2]
                        + sigma * dvl_n[k, i])
        # the filter knows the ping's std from the speed the DVL measured, as a DVL reports it
        measured = math.sqrt(m[6] * m[6] + m[7] * m[7] + m[8] * m[8])
        m[9], m[10] = sp[_DVL0] + sp[_DVLP] * measured, 1.0


@njit(cache=True, error_model="numpy")
def _fix(eta, k, noise, sp, out):
    """out (4,) = the acoustic fix measured at step k (position, and the std the filter gives it)."""
    usbl, outlier = noise[8], noise[9]
    dx, dy, dz = eta[0] - sp[_TX], eta[1] - sp[_TX + 1], eta[2] - sp[_TX + 2]
    sigma = sp[_U0] + sp[_UR] * math.sqrt(dx * dx + dy * dy + dz * dz)
    scale = sp[_UOUT] if outlier[k] else sigma
    for i in range(3):
        out[i] = eta[i] + scale * usbl[k, i]
    fx, fy, fz = out[0] - sp[_TX], out[1] - sp[_TX + 1], out[2] - sp[_TX + 2]
    out[3] = max(sp[_U0] + sp[_UR] * math.sqrt(fx * fx + fy * fy + fz * fz), sp[_F_FIX])  # from the fix itself


@njit(cache=True, error_model="numpy")
def _apply(x, P, m, sp, gates, uw, step_nis):
    """The on-time updates of one step (AHRS, depth, DVL) with the measurements m; NIS into step_nis (NaN: none)."""
    H, y, Rd, R, Tm, eul, vb = uw[8], uw[9], uw[10], uw[11], uw[12], uw[13], uw[14]
    work = (uw[0], uw[1], uw[2], uw[3], uw[4], uw[5], uw[6], uw[7])
    for s in range(3):
        step_nis[s] = np.nan
    if m[3] != 0.0:
        euler_from_quat(x[6:10], eul)
        euler_rate_matrix(eul[0], eul[1], Tm)
        for a in range(3):
            for j in range(NE):
                H[a, j] = 0.0
            for j in range(3):
                H[a, 6 + j] = Tm[a, j]
        H[2, 15] = 1.0
        for a in range(3):
            y[a] = m[a] - eul[a]
        y[2] -= x[16]
        for a in range(3):
            y[a] = math.atan2(math.sin(y[a]), math.cos(y[a]))
        floor = sp[_F_ATT] ** 2
        # the measurement's second-order term in the attitude error, about |dtheta|^2, as noise: a prior far
        # wider than a precise AHRS (0.02 rad against 1e-5) would otherwise collapse P onto an estimate whose
        # linearisation error (4e-4 rad) then gates every later measurement out
        lin = (P[6, 6] + P[7, 7] + P[8, 8]) ** 2
        Rd[0] = max(sp[_ATT] ** 2, floor) + lin
        Rd[1] = Rd[0]
        Rd[2] = max(sp[_HEAD] ** 2, floor) + lin
        step_nis[0] = filter_update(x, P, y, H, Rd, 3, gates[1], work)
    if m[5] != 0.0:
        for j in range(NE):
            H[0, j] = 0.0
        H[0, 2] = 1.0
        y[0] = m[4] - x[2]
        Rd[0] = max(sp[_DEPTH] ** 2 + sp[_RES] ** 2 / 12.0, sp[_F_DEPTH] ** 2)
        step_nis[1] = filter_update(x, P, y, H, Rd, 1, gates[0], work)
    if m[10] != 0.0:
        rotation_from_quat(x[6:10], R)
        for i in range(3):
            vb[i] = R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5]      # R^T v
        # [vb]x
        vx = ((0.0, -vb[2], vb[1]), (vb[2], 0.0, -vb[0]), (-vb[1], vb[0], 0.0))
        for a in range(3):
            for j in range(NE):
                H[a, j] = 0.0
            for j in range(3):
                # H_v = R_m^T R^T, H_theta = R_m^T [vb]x
                hv, ht = 0.0, 0.0
                for c in range(3):
                    rm = sp[_MOUNT + 3 * c + a]                               # R_m[c, a] = R_m^T[a, c]
                    hv += rm * R[j, c]
                    ht += rm * vx[c][j]
                H[a, 3 + j] = hv
                H[a, 6 + j] = ht
            pred = 0.0
            for c in range(3):
                pred += sp[_MOUNT + 3 * c + a] * vb[c]
            y[a] = m[6 + a] - pred
            Rd[a] = max(m[9] ** 2, sp[_F_DVL] ** 2)
        # the second-order terms, [dtheta]x dv and [dtheta]x^2 v / 2, as noise (see the AHRS's above)
        p_theta = P[6, 6] + P[7, 7] + P[8, 8]
        lin = p_theta * (P[3, 3] + P[4, 4] + P[5, 5]) + 0.25 * (vb[0] ** 2 + vb[1] ** 2 + vb[2] ** 2) * p_theta ** 2
        for a in range(3):
            Rd[a] += lin
        step_nis[2] = filter_update(x, P, y, H, Rd, 3, gates[1], work)


@njit(cache=True, error_model="numpy")
def _apply_fix(x, P, fix, gates, uw):
    H, y, Rd = uw[8], uw[9], uw[10]
    work = (uw[0], uw[1], uw[2], uw[3], uw[4], uw[5], uw[6], uw[7])
    for a in range(3):
        for j in range(NE):
            H[a, j] = 0.0
        H[a, a] = 1.0
        y[a] = fix[a] - x[a]
        Rd[a] = fix[3] ** 2
    return filter_update(x, P, y, H, Rd, 3, gates[1], work)


@njit(cache=True, error_model="numpy")
def _estimate(x, w_m, eta_hat, nu_hat, R, eul):
    """eta_hat = (p, Theta(q)), nu_hat = (R^T v, w_m - b_g)."""
    rotation_from_quat(x[6:10], R)
    euler_from_quat(x[6:10], eul)
    for i in range(3):
        eta_hat[i] = x[i]
        eta_hat[3 + i] = eul[i]
        nu_hat[i] = R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5]
        nu_hat[3 + i] = w_m[i] - x[13 + i]


@njit(cache=True, error_model="numpy")
def navigation_start(eta, nu, initial_error, initial_std, x, P, state, work):
    """The filter at step 0: the true state less the drawn initial error, P = diag(initial_std^2)."""
    q, dq, R = work[4][5], work[4][6], work[4][11]
    quat_from_euler(eta[3], eta[4], eta[5], q)
    rotation_from_quat(q, R)
    for i in range(3):
        x[i] = eta[i] - initial_error[i]
        x[3 + i] = R[i, 0] * nu[0] + R[i, 1] * nu[1] + R[i, 2] * nu[2] - initial_error[3 + i]
    quat_exp(-initial_error[6], -initial_error[7], -initial_error[8], dq)     # R_hat = R Exp(-dtheta)
    quat_multiply(q, dq, x[6:10])
    for i in range(6):
        x[10 + i] = 0.0
    x[16] = 0.0
    for i in range(NE):
        for j in range(NE):
            P[i, j] = 0.0
        P[i, i] = initial_std[i] ** 2
    for i in range(6):
        state[0][i] = 0.0                      # no IMU sample yet: the estimate's rates at step 0 are 0


@njit(cache=True, error_model="numpy", forceinline=True)
def _keep(x, P, x_to, P_to):
    """Copy a state and its covariance (into the history, or back out of it)."""
    for i in range(NX):
        x_to[i] = x[i]
    for i in range(NE):
        for j in range(NE):
            P_to[i, j] = P[i, j]


@njit(cache=True, error_model="numpy")
def navigation_step(k, eta0, nu0, eta1, nu1, filt, noise, x, P, state, work, eta_hat, nu_hat, nis, P_out):
    """Step k >= 1 (k = 0: the start and its measurements) of the navigation: see the module notes.

    filt: (params, sensors, gates, history steps, latency steps).  state: (last IMU sample (6,),
    history x (H, 17), history P (H, 16, 16), history IMU (H, 6), history measurements
    (H, MEAS_COLUMNS), fixes (H, 4), fix flags (H,)).  nis (n, 4): each sensor's NIS per
    measurement step (NaN: none; a delayed fix's at the step it was measured).  P_out: the
    covariance after step k (16, 16).
    """
    params, sp, gates, Hn, L = filt
    imu, hx, hP, himu, hm, hfix, hflag = state
    pw, uw = work[3], work[4]
    T, g = params[1], params[0]
    avail = noise[10]
    if k > 0:
        R0, R1, q0, q1, dq, conj = work[0], work[1], work[2][0], work[2][1], work[2][2], work[2][3]
        _imu_sample(eta0, nu0, eta1, nu1, T, g, noise[0][k - 1], noise[1][k - 1], noise[2][k - 1], noise[3][k - 1],
                    R0, R1, q0, q1, dq, conj, uw[15], imu)
        for i in range(6):
            himu[(k - 1) % Hn, i] = imu[i]
        filter_predict(x, P, imu, params, pw)
    slot = k % Hn
    _keep(x, P, hx[slot], hP[slot])
    m = hm[slot]
    _measure(eta1, nu1, k, noise, sp, m)
    hflag[slot] = 0
    if avail[k, 3]:
        _fix(eta1, k, noise, sp, hfix[slot])
        hflag[slot] = 1
    nis[k, 3] = np.nan
    j = k - L
    if j >= 0 and hflag[j % Hn] == 1:
        # the fix measured at step j arrives now: from the state predicted at j, forward again
        sj = j % Hn
        _keep(hx[sj], hP[sj], x, P)
        _apply(x, P, hm[sj], sp, gates, uw, nis[j])
        nis[j, 3] = _apply_fix(x, P, hfix[sj], gates, uw)
        for i in range(j + 1, k + 1):
            filter_predict(x, P, himu[(i - 1) % Hn], params, pw)
            si = i % Hn
            _keep(x, P, hx[si], hP[si])
            _apply(x, P, hm[si], sp, gates, uw, nis[i])
    else:
        _apply(x, P, m, sp, gates, uw, nis[k])
    _estimate(x, imu[3:6], eta_hat, nu_hat, uw[11], uw[13])
    for a in range(NE):
        for b in range(NE):
            P_out[a, b] = P[a, b]


def _work():
    predict = (np.zeros((3, 3)), np.zeros((NE, NE)), np.zeros((NE, NE)), np.zeros(4), np.zeros(4), np.zeros((3, 3)))
    update = (np.zeros((NE, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((NE, 3)), np.zeros(NE), np.zeros(4),
              np.zeros(4), np.zeros((NE, NE)), np.zeros((3, NE)), np.zeros(3), np.zeros(3), np.zeros((3, 3)),
              np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(3))
    return (np.zeros((3, 3)), np.zeros((3, 3)), (np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)), predict, update)


def _state(H: int):
    return (np.zeros(6), np.zeros((H, NX)), np.zeros((H, NE, NE)), np.zeros((H, 6)), np.zeros((H, MEAS_COLUMNS)),
            np.zeros((H, 4)), np.zeros(H, dtype=np.int64))


def _noise_tuple(noise: NavigationNoise) -> tuple:
    return (noise.gyro_bias, noise.accel_bias, noise.gyro_noise, noise.accel_noise, noise.attitude, noise.compass,
            noise.depth, noise.dvl, noise.usbl, noise.usbl_outlier, noise.available)


@njit(cache=True, error_model="numpy")
def _offline(eta, nu, filt, noise, initial_error, initial_std, x, P, state, work, eta_hat, nu_hat, nis, P_all, x_all):
    n = eta.shape[0]
    navigation_start(eta[0], nu[0], initial_error, initial_std, x, P, state, work)
    for k in range(n):
        k0 = k - 1 if k > 0 else 0
        navigation_step(k, eta[k0], nu[k0], eta[k], nu[k], filt, noise, x, P, state, work, eta_hat[k], nu_hat[k],
                        nis, P_all[k])
        for i in range(NX):
            x_all[k, i] = x[i]


@dataclass
class NavigationRun:
    """An offline run of the filter along a true trajectory (n samples)."""

    eta_hat: np.ndarray        # (n, 6)
    nu_hat: np.ndarray         # (n, 6)
    P: np.ndarray              # (n, 16, 16), the covariance after each step
    x: np.ndarray              # (n, 17), the nominal state after each step
    nis: np.ndarray            # (n, 4): AHRS, depth, DVL, USBL (NaN: no measurement at that step)
    noise: NavigationNoise
    filter: NavigationFilter

    def errors(self, eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """(n, 16): the true error state of each step (as the filter defines it), from the true eta, nu."""
        from auvtrack.model.kinematics import rotation_matrix

        n = len(eta)
        x = self.x
        e = np.zeros((n, 16))
        q, dq = np.zeros(4), np.zeros(4)
        e[:, 0:3] = eta[:, :3] - x[:, 0:3]
        for k in range(n):
            e[k, 3:6] = rotation_matrix(*eta[k, 3:6]) @ nu[k, :3] - x[k, 3:6]
            quat_from_euler(*eta[k, 3:6], q)
            conj = np.array([x[k, 6], -x[k, 7], -x[k, 8], -x[k, 9]])
            quat_multiply(conj, q, dq)                  # q_hat^-1 q = Exp(dtheta)
            rotation_log(dq, e[k, 6:9])
        # the biases of the interval that starts at step k (the truth's random walk), the compass error at k
        e[:, 9:12] = self.noise.accel_bias[:n] - x[:, 10:13]
        e[:, 12:15] = self.noise.gyro_bias[:n] - x[:, 13:16]
        e[:, 15] = self.noise.compass[:n] - x[:, 16]
        return e


def run_navigation(eta: np.ndarray, nu: np.ndarray, T: float, suite: SensorSuite,
                   settings: FilterSettings | None = None, seed=0, gravity: float = 9.81,
                   noise: NavigationNoise | None = None) -> NavigationRun:
    """Run the filter offline along a true trajectory eta, nu (n, 6) sampled at T, with the sensors' draws of ``seed``.

    ``noise``: the draws to use instead (:func:`~auvtrack.navigation.sensors.realize`, then
    changed: a scripted outlier, a dropout).

    Raises
    ------
    ConfigurationError
        For a sensor rate above 1/T, or a latency not shorter than the history.
    """
    settings = FilterSettings() if settings is None else settings
    eta = np.ascontiguousarray(eta, dtype=float)
    nu = np.ascontiguousarray(nu, dtype=float)
    n = len(eta)
    filt = build_filter(suite, settings, T, gravity)
    noise = realize(suite, n, T, seed, filt.initial_std) if noise is None else noise
    x, P = np.zeros(NX), np.zeros((NE, NE))
    state, work = _state(filt.history_steps), _work()
    eta_hat, nu_hat = np.zeros((n, 6)), np.zeros((n, 6))
    nis = np.full((n, 4), np.nan)
    P_all, x_all = np.zeros((n, NE, NE)), np.zeros((n, NX))
    record = (filt.params, filt.sensors, filt.gates, filt.history_steps, filt.latency_steps)
    _offline(eta, nu, record, _noise_tuple(noise), noise.initial_error, filt.initial_std, x, P, state, work,
             eta_hat, nu_hat, nis, P_all, x_all)
    return NavigationRun(eta_hat, nu_hat, P_all, x_all, nis, noise, filt)
