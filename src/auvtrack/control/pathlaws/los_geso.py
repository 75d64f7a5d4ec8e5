"""``"los-geso"``: ALOS guidance, three channels linearised by the model, a GESO per channel.

The paper's design, carried over to a torpedo that steers with its fins:

1. **Guidance** (:mod:`auvtrack.planning.guidance`): the closest point of the planner's
   path gives the cross-track and vertical-track errors y_e, z_e, the path angles
   π_h, π_v and the profile's speed U_d; ALOS (Fossen & Aguiar 2024) turns them into
   ψ_ref, θ_ref, estimating the crab angle β_c and the angle of attack α_c.  A
   second-order filter (natural frequency ``reference_omega``, damping 1) gives
   ψ_d, θ_d with their first two derivatives.
2. **Channels.** Surge u, pitch θ and yaw ψ are each given a desired acceleration:
   a_u = k_u (U_d - u) - d̂_u,
   a_θ = θ_d'' + 2 ζ ω_θ (θ_d' - θ') + ω_θ² ssa(θ_d - θ) - d̂_θ, the same for ψ,
   with θ' = q cos φ - r sin φ, ψ' = (q sin φ + r cos φ) / cos θ measured.
3. **Linearised by the model** (the computed torque of eq. (30), on three channels):
   the surge force X, the pitch moment M_q and the yaw moment N for which the
   controller's model gives (u', q', r') = (a_u, a_θ, a_ψ), the fins' sway and heave
   forces included (a rudder at x_r giving N gives N / x_r in sway); then inverted
   into the commands: δ_r = -N / (x_r g_r U_h²), δ_s = M_q / (x_s g_s U_v²)
   (g = 1/2 ρ A CL_δ), and the rpm whose thrust gives X with the fins' drag
   (:func:`~auvtrack.model.torpedo.rpm_for_thrust`), each clipped to its limit.
4. **A GESO per channel** (the paper's eq. (41) in one DOF): the extended state is
   the channel's lumped disturbance (current, model error, roll and the coupling the
   channels do not see), fed with the acceleration the *expected* actuator state
   realises on the model (the commands through the actuators' known lag and rate
   limits), so that it never integrates a fin deflection that saturation did not
   deliver.

The GESO's poles are all at ``observer_eigenvalue`` (z-plane); its estimate enters
the channel law from the start (the GESO starts from the first measurement with a
zero disturbance).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.pathlaws import register_path_law
from auvtrack.control.pathlaws.common import check_gain, eso_gains, steering_fins
from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import ModelArrays, forces_into, model_arrays
from auvtrack.model.torpedo import TorpedoArrays, lag_rate_step, rpm_for_thrust, torpedo_arrays, torpedo_forces_into
from auvtrack.planning.guidance import GuidancePath, alos_step, locate, path_angle_rates, search_window, ssa

__all__ = ["LosGeso", "build", "command"]

# gains vector layout
G_T, G_DH, G_DV, G_GH, G_GV, G_BOUND, G_WREF, G_KU, G_WTH, G_WPS, G_ZETA, G_UMIN, G_MAXPITCH = range(13)
G_LU, G_LTH, G_LPS = 13, 15, 18          # observer gains: 2, 3, 3
G_RUD, G_STERN, G_WINDOW, G_MEASURED, G_FEEDFORWARD = 21, 22, 23, 24, 25
G_SIZE = 26
# state vector layout
S_INIT, S_J, S_BETA, S_ALPHA = 0, 1, 2, 3
S_TH, S_THD, S_PS, S_PSD = 4, 5, 6, 7     # reference filters: angle and rate
S_EU, S_ETH, S_EPS = 8, 10, 13            # observers: (u, d), (theta, theta', d), (psi, psi', d)
S_ACT = 16                                # expected actuator state (k + 1)


class LosGeso(NamedTuple):
    """The ``"los-geso"`` law: gains (see the module's layout), its path, the controller's model and fins, state."""

    gains: np.ndarray
    path: GuidancePath
    model: ModelArrays
    fins: TorpedoArrays
    state: np.ndarray
    work: np.ndarray


def build(vehicle, path: GuidancePath, T: float, *, look_ahead=(20.0, 20.0), adaptation=(0.001, 0.001),
          max_estimate_deg: float = 20.0, reference_omega: float = 1.2, surge_gain: float = 0.5,
          pitch_omega: float = 1.0, yaw_omega: float = 1.0, damping_ratio: float = 1.0,
          observer_eigenvalue: float = 0.9, min_speed: float = 0.5, max_pitch_deg: float = 30.0,
          initial_actuators=None, crab: str = "measured", turn_feedforward: bool = True) -> LosGeso:
    """Design the law for ``vehicle`` (a torpedo) on ``path`` at sampling time T [s].

    Parameters
    ----------
    look_ahead : (Delta_h, Delta_v) [m]
        ALOS look-ahead distances (MSS SIMremus100: 20 m each).
    adaptation : (gamma_h, gamma_v)
        ALOS adaptation gains (MSS SIMremus100: 0.001 each).
    max_estimate_deg : float
        Bound M_theta of the crab and attack-angle estimates [deg] (MSS: 20).
    reference_omega : float
        Natural frequency of the heading and pitch reference filters [rad/s].
    surge_gain, pitch_omega, yaw_omega, damping_ratio
        Channel gains: k_u [1/s], ω_θ, ω_ψ [rad/s], ζ.
    observer_eigenvalue : float
        The channel GESOs' poles in the z-plane, in [0, 1).
    min_speed : float
        Speed below which the fins are inverted as if at this speed [m/s].
    max_pitch_deg : float
        Limit of the pitch reference [deg].
    initial_actuators : array_like (k + 1,), optional
        The actuators' state at the start (fins [rad], rpm); zeros by default.
    crab : str
        ``"measured"``: the crab and attack angles over ground from the measured velocity,
        ALOS's estimates for what is left; ``"adaptive"``: ALOS's estimates alone.
    turn_feedforward : bool
        Feed the path angles' rates (the path's curvature times the speed) forward into the
        heading and pitch reference filters.

    Raises
    ------
    ConfigurationError
        For a vehicle without propeller, rudder or stern planes, or a gain out of range
        (one line naming the key).
    """
    rudder, stern = steering_fins(vehicle, "los-geso")
    dh, dv = (check_gain(f"controller.path_following.look_ahead[{i}]", x) for i, x in enumerate(look_ahead))
    gh, gv = (check_gain(f"controller.path_following.adaptation[{i}]", x, strict=False) for i, x in enumerate(adaptation))
    g = np.zeros(G_SIZE)
    g[G_T] = check_gain("controller.T", T)
    g[G_DH], g[G_DV], g[G_GH], g[G_GV] = dh, dv, gh, gv
    g[G_BOUND] = math.radians(check_gain("controller.path_following.max_estimate_deg", max_estimate_deg))
    g[G_WREF] = check_gain("controller.path_following.reference_omega", reference_omega)
    g[G_KU] = check_gain("controller.path_following.surge_gain", surge_gain)
    g[G_WTH] = check_gain("controller.path_following.pitch_omega", pitch_omega)
    g[G_WPS] = check_gain("controller.path_following.yaw_omega", yaw_omega)
    g[G_ZETA] = check_gain("controller.path_following.damping_ratio", damping_ratio)
    g[G_UMIN] = check_gain("controller.path_following.min_speed", min_speed)
    g[G_MAXPITCH] = math.radians(check_gain("controller.path_following.max_pitch_deg", max_pitch_deg))
    lam = check_gain("controller.path_following.observer_eigenvalue", observer_eigenvalue, strict=False)
    g[G_LU:G_LU + 2] = eso_gains(1, T, lam)
    g[G_LTH:G_LTH + 3] = eso_gains(2, T, lam)
    g[G_LPS:G_LPS + 3] = eso_gains(2, T, lam)
    g[G_RUD], g[G_STERN] = rudder, stern
    if crab not in ("measured", "adaptive"):
        raise ConfigurationError(f"controller.path_following.crab = {crab!r}; allowed: 'measured', 'adaptive'", field="controller.path_following.crab")
    g[G_MEASURED] = 1.0 if crab == "measured" else 0.0
    if not isinstance(turn_feedforward, bool):
        raise ConfigurationError(f"controller.path_following.turn_feedforward = {turn_feedforward!r}; allowed: true or "
                                 "false", field="controller.path_following.turn_feedforward")
    g[G_FEEDFORWARD] = 1.0 if turn_feedforward else 0.0
    g[G_WINDOW] = search_window(path, T)
    fins = torpedo_arrays(vehicle)
    state = np.zeros(S_ACT + len(vehicle.fins) + 1)
    if initial_actuators is not None:
        state[S_ACT:] = np.asarray(initial_actuators, dtype=float)
    return LosGeso(g, path, model_arrays(vehicle), fins, state, np.zeros((4, 6)))


@njit(cache=True, error_model="numpy", forceinline=True)
def _filter(state, i, ref, ref_rate, omega, h):
    """One Euler step of x'' = omega^2 ssa(ref - x) + 2 omega (ref' - x'); returns the acceleration.

    With the reference's rate fed forward the filter follows a ramp (a turn at a constant
    rate) without lag.
    """
    acc = omega * omega * ssa(ref - state[i]) + 2.0 * omega * (ref_rate - state[i + 1])
    state[i] += h * state[i + 1]
    state[i + 1] += h * acc
    return acc


@njit(cache=True, error_model="numpy", forceinline=True)
def _eso2(state, i, L, y, a, h, angle):
    """(angle, rate, disturbance) observer: x1' = x1 + h x2, x2' = x2 + h (a + x3), plus L (y - x1)."""
    e = ssa(y - state[i]) if angle else y - state[i]
    x1, x2, x3 = state[i], state[i + 1], state[i + 2]
    state[i] = x1 + h * x2 + L[0] * e
    state[i + 1] = x2 + h * (a + x3) + L[1] * e
    state[i + 2] = x3 + L[2] * e


@njit(cache=True, error_model="numpy", forceinline=True)
def _row(Mi, i, xr, xs, f):
    """Row i of the channel map: the coefficients of X, M_q, N and (M^-1 f)_i."""
    s = 0.0
    for m in range(6):
        s += Mi[i, m] * f[m]
    return Mi[i, 0], Mi[i, 4] - Mi[i, 2] / xs, Mi[i, 5] + Mi[i, 1] / xr, s


@njit(cache=True, error_model="numpy", forceinline=True)
def _applied(Mi, i, tau, f):
    """(M^-1 (tau - f))_i."""
    s = 0.0
    for m in range(6):
        s += Mi[i, m] * (tau[m] - f[m])
    return s


@njit(cache=True, error_model="numpy")
def command(law, eta, nu, cmd, log):
    """The commands (fins [rad], rpm) for the measured eta, nu; advances the law's state (see the module notes)."""
    g, st, path, ta = law.gains, law.state, law.path, law.fins
    h = g[G_T]
    rud, stern = int(g[G_RUD]), int(g[G_STERN])
    k = ta.fin_x.shape[0]
    phi, theta, psi = eta[3], eta[4], eta[5]
    u, q, r = nu[0], nu[4], nu[5]
    th_rate = q * np.cos(phi) - r * np.sin(phi)
    ps_rate = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(theta)
    if st[S_INIT] == 0.0:                     # start everything from the first measurement
        st[S_INIT] = 1.0
        st[S_TH], st[S_THD], st[S_PS], st[S_PSD] = theta, th_rate, psi, ps_rate
        st[S_EU], st[S_EU + 1] = u, 0.0
        st[S_ETH], st[S_ETH + 1], st[S_ETH + 2] = theta, th_rate, 0.0
        st[S_EPS], st[S_EPS + 1], st[S_EPS + 2] = psi, ps_rate, 0.0
        st[S_J] = -1.0
    j, f, x_e, y_e, z_e, pi_h, pi_v, U_d = locate(path, eta, st, S_J, int(g[G_WINDOW]))
    ab = st[S_BETA:S_ALPHA + 1]
    log[10], log[11] = ab[0], ab[1]
    psi_ref, theta_ref = alos_step(ab, y_e, z_e, pi_h, pi_v, g[G_DH], g[G_DV], g[G_GH], g[G_GV], g[G_BOUND], h)
    if g[G_MEASURED] != 0.0 and nu[0] > g[G_UMIN]:
        # the crab and the angle of attack over ground, measured: course = psi + atan2(v, u),
        # flight path = theta - atan2(w, u); ALOS's estimates take what is left
        psi_ref -= np.arctan2(nu[1], nu[0])
        theta_ref += np.arctan2(nu[2], nu[0])
    theta_ref = min(max(theta_ref, -g[G_MAXPITCH]), g[G_MAXPITCH])
    psi_ref = st[S_PS] + ssa(psi_ref - st[S_PS])          # continuous with the filter's heading
    th_d, thd_d, ps_d, psd_d = st[S_TH], st[S_THD], st[S_PS], st[S_PSD]
    ff_h, ff_v = 0.0, 0.0
    if g[G_FEEDFORWARD] != 0.0:               # the path turns under the vehicle: d pi / dt = d pi / ds * ds/dt
        dph, dpv = path_angle_rates(path, j, f)
        speed = np.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])
        ff_h, ff_v = dph * speed, dpv * speed
    thdd_d = _filter(st, S_TH, theta_ref, ff_v, g[G_WREF], h)
    psdd_d = _filter(st, S_PS, psi_ref, ff_h, g[G_WREF], h)
    wt, wp, z = g[G_WTH], g[G_WPS], g[G_ZETA]
    a_u = g[G_KU] * (U_d - u) - st[S_EU + 1]
    a_th = thdd_d + 2.0 * z * wt * (thd_d - th_rate) + wt * wt * ssa(th_d - theta) - st[S_ETH + 2]
    a_ps = psdd_d + 2.0 * z * wp * (psd_d - ps_rate) + wp * wp * ssa(ps_d - psi) - st[S_EPS + 2]
    # the model's (u', q', r') = S (X, M_q, N) - b, solved for the three channel forces
    model = law.model
    w = law.work
    zero = w[3]
    for i in range(6):
        zero[i] = 0.0
    fvec = w[0]
    nu_h = w[1]                                # the velocity the model is linearised at: no sway, no heave
    for i in range(6):
        nu_h[i] = nu[i]
    nu_h[1] = 0.0
    nu_h[2] = 0.0
    forces_into(model, eta, nu_h, zero, fvec)
    Mi = model.M_inv
    xr, xs = ta.fin_x[rud], ta.fin_x[stern]
    # rows u', q', r' of M^-1 (X e_0 + M_q (e_4 - e_2 / x_s) + N (e_5 + e_1 / x_r) - f)
    s00, s01, s02, b0 = _row(Mi, 0, xr, xs, fvec)
    s10, s11, s12, b1 = _row(Mi, 4, xr, xs, fvec)
    s20, s21, s22, b2 = _row(Mi, 5, xr, xs, fvec)
    r0, r1, r2 = a_u + b0, a_th + b1, a_ps + b2
    det = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    X = (r0 * (s11 * s22 - s12 * s21) - s01 * (r1 * s22 - s12 * r2) + s02 * (r1 * s21 - s11 * r2)) / det
    Mq = (s00 * (r1 * s22 - s12 * r2) - r0 * (s10 * s22 - s12 * s20) + s02 * (s10 * r2 - r1 * s20)) / det
    N = (s00 * (s11 * r2 - r1 * s21) - s01 * (s10 * r2 - r1 * s20) + r0 * (s10 * s21 - s11 * s20)) / det
    Uh2 = max(nu[0] * nu[0] + nu[1] * nu[1], g[G_UMIN] * g[G_UMIN])
    Uv2 = max(nu[0] * nu[0] + nu[2] * nu[2], g[G_UMIN] * g[G_UMIN])
    for i in range(k):
        cmd[i] = 0.0
    d_r = -N / (xr * ta.fin_gain[rud] * Uh2)
    d_s = Mq / (xs * ta.fin_gain[stern] * Uv2)
    cmd[rud] = min(max(d_r, ta.lower[rud]), ta.upper[rud])
    cmd[stern] = min(max(d_s, ta.lower[stern]), ta.upper[stern])
    drag = -ta.fin_gain[rud] * Uh2 * cmd[rud] ** 2 - ta.fin_gain[stern] * Uv2 * cmd[stern] ** 2
    U = np.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])
    rpm = rpm_for_thrust(ta, (X - drag) / ta.prop[4], U)
    cmd[k] = min(max(rpm, ta.lower[k]), ta.upper[k])
    # the acceleration the expected actuator state realises on the model: what the GESOs are fed
    mean = w[1]                                # (nu_h is not needed any more)
    for i in range(k + 1):
        x, m_ = lag_rate_step(st[S_ACT + i], cmd[i], ta.tc[i], ta.rate[i], h)
        st[S_ACT + i] = x
        mean[i] = m_
    tau_e = w[2]
    torpedo_forces_into(ta, nu, zero, mean, tau_e)
    acc_u = _applied(Mi, 0, tau_e, fvec)
    acc_q = _applied(Mi, 4, tau_e, fvec)
    acc_r = _applied(Mi, 5, tau_e, fvec)
    lu = g[G_LU:G_LU + 2]
    e = u - st[S_EU]
    st[S_EU] += h * (acc_u + st[S_EU + 1]) + lu[0] * e
    st[S_EU + 1] += lu[1] * e
    _eso2(st, S_ETH, g[G_LTH:G_LTH + 3], theta, acc_q, h, True)
    _eso2(st, S_EPS, g[G_LPS:G_LPS + 3], psi, acc_r, h, True)
    log[0], log[1], log[2] = x_e, y_e, z_e
    log[3], log[4], log[5] = ps_d, th_d, U_d
    log[6], log[7], log[8] = st[S_EU + 1], st[S_ETH + 2], st[S_EPS + 2]
    log[9] = j + f


register_path_law("los-geso", LosGeso, build, command,
                  description="ALOS guidance; surge, pitch, yaw linearised by the model, a GESO per channel")
