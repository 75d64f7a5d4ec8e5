"""A cascaded position -> velocity PID behind a jerk-limited set-point, of the kind ArduSub flies.

What a BlueROV2 user flies today: ArduSub's position controller (ArduPilot
``AC_PosControl``) shapes the target into a set-point whose velocity, acceleration
and jerk are limited, closes a P loop on position that gives a velocity target, and
a PID loop on velocity that gives an acceleration, which the motor mixer turns into
thrust.  Here, per DOF in the earth frame (angles as Euler angles, wrapped):

set-point shaper (state p_s, v_s, a_s, started at the measured state)
    v_c = clip(v_d + K_s (p_d - p_s), +-v_max),  a_c = clip(a_d + 2 K_s (v_c - v_s), +-a_max),
    j = clip((a_c - a_s) / T, +-j_max),  a_s += T j,  v_s += T a_s,  p_s += T v_s;
position loop
    v_sp = v_s + K_pos (p_s - eta);
velocity loop
    e_v = v_sp - v,  a = a_s + K_vp e_v + K_vi integral(e_v) + K_vd de_v/dt,
    the integral held within +-i_max (ArduPilot's IMAX) and frozen while the actuators
    saturate (it integrates only steps whose torque was applied unchanged);
thrust
    tau = J(eta)^T M_diag a: no model beyond the diagonal of M (the mixer's scaling).

Defaults from the bandwidth omega (the setting ``omega``, or that of ``pd_eigenvalues``,
:func:`~auvtrack.control.laws.common.bandwidth`):
K_pos = omega / 2 and K_vp = 2 omega place the P-P cascade on a double integrator at a
double pole -omega; K_vi = K_vp omega / 10, K_vd = 0 (ArduSub's defaults have no D);
K_s = 2 omega (at most 0.5 / T).  The limits default to 2 m/s, 1 m/s^2, 5 m/s^3 in translation and 1 rad/s,
1 rad/s^2, 5 rad/s^3 in rotation, i_max to 1 m/s^2 (rad/s^2).

References
----------
ArduPilot, ``libraries/AC_AttitudeControl/AC_PosControl.cpp`` and ``control.cpp``
(``shape_pos_vel_accel``, jerk-limited kinematic shaping); ArduSub parameters
PSC_POSXY_P, PSC_VELXY_P/I/D, PSC_JERK_XY.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.laws import register_law
from auvtrack.control.laws.common import bandwidth, check_iterations_unused, per_dof
from auvtrack.control.laws.pid import diagonal_input_inverse_into
from auvtrack.errors import ConfigurationError
from auvtrack.model.kinematics import J_transpose_times_trig_into, trig, wrap_angle

__all__ = ["CascadedPid", "build"]

# rows of the state array
_PS, _VS, _AS, _INT, _EV, _F, _SAT = 0, 1, 2, 3, 4, 5, 6


class CascadedPid(NamedTuple):
    """Gains and limits per DOF (see the module notes); state rows: p_s, v_s, a_s, integral, e_v, scratch, flags."""

    T: float
    K_s: np.ndarray
    K_pos: np.ndarray
    K_vp: np.ndarray
    K_vi: np.ndarray
    K_vd: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray
    i_max: np.ndarray
    state: np.ndarray


def _limits(value, translation: float, rotation: float):
    return np.array([translation] * 3 + [rotation] * 3) if value is None else value


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations=None, prediction_substeps: int = 4,
          omega=None, shaper_gain=None, position_gain=None, velocity_p=None, velocity_i=None, velocity_d=0.0,
          max_velocity=None, max_acceleration=None, max_jerk=None, integral_limit=1.0) -> CascadedPid:
    """The cascade for sampling time T [s]; every gain and limit one number or 6 (see the module notes).

    ``omega`` [rad/s] is the bandwidth the gains derive from (default: that of ``pd_eigenvalues``).
    """
    check_iterations_unused("cascaded-pid", prediction_iterations)
    w0, _ = bandwidth(pd_eigenvalues, T)
    w = per_dof("omega", omega, w0)
    # the default shaper gain 2 omega, at most 0.5 / T (a faster shaper would leave its discrete loop's margin)
    K_s = per_dof("shaper_gain", shaper_gain, np.minimum(2.0 * w, 0.5 / T))
    if np.any(K_s * T > 0.5):
        raise ConfigurationError(f"shaper_gain = {np.asarray(shaper_gain).tolist()} with T = {T:g} s; allowed: at most "
                                 f"{0.5 / T:g} (shaper_gain T <= 0.5: the shaper's discrete loop, poles at "
                                 "sqrt(2) shaper_gain, stays well inside the unit circle)", field="law_settings.shaper_gain")
    K_pos = per_dof("position_gain", position_gain, w / 2.0)
    K_vp = per_dof("velocity_p", velocity_p, 2.0 * w)
    K_vi = per_dof("velocity_i", velocity_i, K_vp * w / 10.0, strict=False)
    K_vd = per_dof("velocity_d", velocity_d, 0.0, strict=False)
    v_max = per_dof("max_velocity", _limits(max_velocity, 2.0, 1.0), None)
    a_max = per_dof("max_acceleration", _limits(max_acceleration, 1.0, 1.0), None)
    j_max = per_dof("max_jerk", _limits(max_jerk, 5.0, 5.0), None)
    i_max = per_dof("integral_limit", integral_limit, 1.0, strict=False)
    return CascadedPid(float(T), K_s, K_pos, K_vp, K_vi, K_vd, v_max, a_max, j_max, i_max, np.zeros((7, 6)))


@njit(cache=True, error_model="numpy", forceinline=True)
def _clip(x, m):
    return m if x > m else (-m if x < -m else x)


@njit(cache=True, error_model="numpy", forceinline=True)
def start(law, eta, nu):
    """The shaper starts at the measured pose at rest (the set-point of step 0), the integral at zero."""
    st = law.state
    for i in range(6):
        st[_PS, i] = eta[i]
        st[_VS, i] = 0.0
        st[_AS, i] = 0.0
        st[_INT, i] = 0.0
        st[_EV, i] = 0.0
        st[_SAT, i] = 0.0


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """Position P and velocity PID on the set-point of step k: out = the acceleration command a; then the
    shaper advances its set-point to step k + 1."""
    st = law.state
    T = law.T
    for i in range(6):
        ep = st[_PS, i] - eta[i]
        if i >= 3:
            ep = wrap_angle(ep)
        e_v = st[_VS, i] + law.K_pos[i] * ep - v[i]
        de_v = (e_v - st[_EV, i]) / T
        st[_EV, i] = e_v
        out[i] = st[_AS, i] + law.K_vp[i] * e_v + law.K_vi[i] * st[_INT, i] + law.K_vd[i] * de_v
        p_d = ref_eta[0, i]
        v_d = ref_rate[0, i]
        a_d = (ref_rate[1, i] - ref_rate[0, i]) / T
        dp = p_d - st[_PS, i]
        if i >= 3:
            dp = wrap_angle(dp)
        v_c = _clip(v_d + law.K_s[i] * dp, law.v_max[i])
        a_c = _clip(a_d + 2.0 * law.K_s[i] * (v_c - st[_VS, i]), law.a_max[i])
        j = _clip((a_c - st[_AS, i]) / T, law.j_max[i])
        st[_AS, i] += T * j
        st[_VS, i] += T * st[_AS, i]
        st[_PS, i] += T * st[_VS, i]


@njit(cache=True, error_model="numpy", forceinline=True)
def torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau = J(eta)^T M_diag a."""
    f = law.state[_F]
    for i in range(6):
        f[i] = model.M[i, i] * gamma[i]
    J_transpose_times_trig_into(c0, f, tau)


@njit(cache=True, error_model="numpy", forceinline=True)
def applied(law, model, eta, nu, eta1, tau, gamma_out, work):
    """The acceleration a given tau realises by the mixer's map (M_diag^-1 J^-T tau); marks the step saturated."""
    law.state[_SAT, 0] = 1.0
    diagonal_input_inverse_into(model, trig(eta), tau, 0.0, gamma_out, work[0])


@njit(cache=True, error_model="numpy", forceinline=True)
def update(law, model, eta, nu, tau):
    """The velocity integral advances with the step's velocity error unless the actuators changed the torque."""
    st = law.state
    if st[_SAT, 0] == 0.0:
        for i in range(6):
            st[_INT, i] = _clip(st[_INT, i] + law.T * st[_EV, i], law.i_max[i] / max(law.K_vi[i], 1e-300))
    st[_SAT, 0] = 0.0


register_law("cascaded-pid", {CascadedPid: (gamma, torque, applied, start, update)}, build, observer_model="velocity",
             description="ArduSub-style cascaded position/velocity PID behind a jerk-limited set-point")
