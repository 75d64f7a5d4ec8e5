"""``"autopilot"``: the classical depth and heading autopilots of Fossen's REMUS 100 simulator, with ILOS.

A reimplementation of ``remus100.depthHeadingAutopilot`` (Python Vehicle Simulator,
``vehicles/remus100.py`` and ``lib/control.py integralSMC``, ``lib/guidance.py
refModel3``), steered along the planner's path by ILOS (MSS ``ILOSpsi.m``):

* **depth**, successive loop closure: the path's depth at the closest point, low-pass
  filtered (ω_z = 0.02 rad/s), gives θ_d = K_pz ((z - z_d) + z_int / T_z); the stern
  planes δ_s = K_pθ ssa(θ - θ_d) + K_dθ q + K_iθ θ_int + K_w w (PVS's sign: its
  depthHeadingAutopilot returns -δ_s);
* **heading**, integral sliding mode on the Nomoto model T r' + r = K δ (Fossen 2021,
  eq. (16.479)): ψ_ref from ILOS, a third-order reference model (ω_d = 0.1 rad/s,
  ζ = 1, |r_d| <= 5 deg/s) gives ψ_d, r_d, a_d; σ = r̃ + 2λ ssa(ψ̃) + λ² ∫ssa(ψ̃),
  δ_r = (T v_r' + v_r - K_d σ - K_σ sat(σ / φ_b)) / K;
* **speed**: a constant propeller speed (the rpm that holds the mission's cruise speed).

The gains are PVS's (K_pz = 0.1, T_z = 100 s, K_pθ = 5, K_dθ = 2, K_iθ = 0.3, K_w = 5;
λ = 0.1, φ_b = 0.1, K_d = 0.5, K_σ = 0.05, K = 5/20, T = 1 s); λ, the reference model's ω_d
and rate limit and the depth filter can be set (PVS tuned them for set points, not paths).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.pathlaws import register_path_law
from auvtrack.control.pathlaws.common import check_gain, steering_fins
from auvtrack.model.torpedo import TorpedoArrays, torpedo_arrays
from auvtrack.planning.guidance import GuidancePath, ilos_step, locate, search_window, ssa

__all__ = ["Autopilot", "build", "command"]

(G_T, G_DH, G_KAPPA, G_WNZ, G_KPZ, G_TZ, G_KPT, G_KDT, G_KIT, G_KW, G_LAM, G_PHIB, G_KD, G_KS, G_KN, G_TN,
 G_WND, G_ZD, G_RMAX, G_RPM, G_RUD, G_STERN, G_WINDOW) = range(23)
G_SIZE = 23
S_INIT, S_J, S_YINT, S_ZD, S_ZINT, S_TINT, S_EINT, S_PSID, S_RD, S_AD = range(10)
S_SIZE = 10


class Autopilot(NamedTuple):
    """The ``"autopilot"`` law: gains (see the module's layout), its path, the fins' packing, state."""

    gains: np.ndarray
    path: GuidancePath
    fins: TorpedoArrays
    state: np.ndarray


def build(vehicle, path: GuidancePath, T: float, *, rpm: float, look_ahead=20.0, ilos_kappa: float = 0.1,
          smc_lambda: float = 0.1, heading_omega: float = 0.1, max_turn_rate_deg: float = 5.0,
          depth_filter_omega: float = 0.02, min_speed: float = 0.5, initial_actuators=None) -> Autopilot:
    """The autopilot for ``vehicle`` on ``path`` at sampling time T [s] and constant propeller speed ``rpm``.

    ``look_ahead`` [m] and ``ilos_kappa`` are ILOS's Δ_h and κ (MSS SIMremus100: Δ_h = 20 m;
    κ is a choice of auvtrack).  The defaults of ``smc_lambda`` (λ), ``heading_omega`` (the
    heading reference model's ω_d [rad/s]), ``max_turn_rate_deg`` (its |r_d| limit) and
    ``depth_filter_omega`` (the depth command's low-pass [rad/s]) are PVS's, tuned for set
    points; ``min_speed`` is the guidance path's speed floor (as for ``"los-geso"``).
    ``initial_actuators`` is accepted for the common interface and not used (the commands
    do not depend on the actuators' state).
    """
    rudder, stern = steering_fins(vehicle, "autopilot")
    g = np.zeros(G_SIZE)
    g[G_T] = check_gain("controller.T", T)
    g[G_DH] = check_gain("controller.path_following.look_ahead[0]",
                         look_ahead[0] if isinstance(look_ahead, (tuple, list)) else look_ahead)
    g[G_KAPPA] = check_gain("controller.path_following.ilos_kappa", ilos_kappa, strict=False)
    check_gain("controller.path_following.min_speed", min_speed)
    g[G_WNZ] = check_gain("controller.path_following.depth_filter_omega", depth_filter_omega)
    g[G_KPZ], g[G_TZ] = 0.1, 100.0
    g[G_KPT], g[G_KDT], g[G_KIT], g[G_KW] = 5.0, 2.0, 0.3, 5.0
    g[G_LAM] = check_gain("controller.path_following.smc_lambda", smc_lambda)
    g[G_PHIB], g[G_KD], g[G_KS] = 0.1, 0.5, 0.05
    g[G_KN], g[G_TN] = 5.0 / 20.0, 1.0
    g[G_WND] = check_gain("controller.path_following.heading_omega", heading_omega)
    g[G_ZD] = 1.0
    g[G_RMAX] = math.radians(check_gain("controller.path_following.max_turn_rate_deg", max_turn_rate_deg))
    g[G_RPM] = check_gain("controller.path_following.rpm", rpm)
    g[G_RUD], g[G_STERN] = rudder, stern
    g[G_WINDOW] = search_window(path, T)
    fins = torpedo_arrays(vehicle)
    return Autopilot(g, path, fins, np.zeros(S_SIZE))


@njit(cache=True, error_model="numpy")
def command(law, eta, nu, cmd, log):
    """The commands (fins [rad], rpm) for the measured eta, nu; advances the autopilot's state."""
    g, st, path, ta = law.gains, law.state, law.path, law.fins
    z, theta, psi = eta[2], eta[4], eta[5]
    h = g[G_T]
    k = ta.fin_x.shape[0]
    rud, stern = int(g[G_RUD]), int(g[G_STERN])
    w, q, r = nu[2], nu[4], nu[5]
    if st[S_INIT] == 0.0:
        st[S_INIT] = 1.0
        st[S_J] = -1.0
        st[S_ZD] = z
        st[S_PSID] = psi
    j, f, x_e, y_e, z_e, pi_h, pi_v, U_d = locate(path, eta, st, S_J, int(g[G_WINDOW]))
    z_ref = path.p[j, 2] + f * (path.p[j + 1, 2] - path.p[j, 2])
    yint = st[S_YINT:S_YINT + 1]
    psi_ref = ilos_step(yint, y_e, pi_h, g[G_DH], g[G_KAPPA], h)
    # depth autopilot (successive loop closure)
    a = np.exp(-h * g[G_WNZ])
    st[S_ZD] = a * st[S_ZD] + (1.0 - a) * z_ref
    theta_d = g[G_KPZ] * ((z - st[S_ZD]) + (1.0 / g[G_TZ]) * st[S_ZINT])
    delta_s = -g[G_KPT] * ssa(theta - theta_d) - g[G_KDT] * q - g[G_KIT] * st[S_TINT] - g[G_KW] * w
    st[S_ZINT] += h * (z - st[S_ZD])
    st[S_TINT] += h * ssa(theta - theta_d)
    # heading autopilot (integral SMC with a third-order reference model)
    psi_d, r_d, a_d = st[S_PSID], st[S_RD], st[S_AD]
    e_psi = ssa(psi - psi_d)
    e_r = r - r_d
    lam = g[G_LAM]
    v_r_dot = a_d - 2.0 * lam * e_r - lam * lam * e_psi
    v_r = r_d - 2.0 * lam * e_psi - lam * lam * st[S_EINT]
    sigma = e_r + 2.0 * lam * e_psi + lam * lam * st[S_EINT]
    sw = sigma / g[G_PHIB]
    sw = min(max(sw, -1.0), 1.0)
    delta_r = (g[G_TN] * v_r_dot + v_r - g[G_KD] * sigma - g[G_KS] * sw) / g[G_KN]
    st[S_EINT] += h * e_psi
    target = psi_d + ssa(psi_ref - psi_d)                 # the reference model follows psi_ref the short way
    wn, zd = g[G_WND], g[G_ZD]
    j_d = wn ** 3 * (target - psi_d) - (2.0 * zd + 1.0) * wn * wn * r_d - (2.0 * zd + 1.0) * wn * a_d
    st[S_PSID] = psi_d + h * r_d
    st[S_RD] = min(max(r_d + h * a_d, -g[G_RMAX]), g[G_RMAX])
    st[S_AD] = a_d + h * j_d
    for i in range(k):
        cmd[i] = 0.0
    cmd[rud] = min(max(delta_r, ta.lower[rud]), ta.upper[rud])
    cmd[stern] = min(max(-delta_s, ta.lower[stern]), ta.upper[stern])
    cmd[k] = min(g[G_RPM], ta.upper[k])
    log[0], log[1], log[2] = x_e, y_e, z_e
    log[3], log[4], log[5] = psi_d, theta_d, U_d
    log[6], log[7], log[8] = np.nan, np.nan, np.nan
    log[9] = j + f
    log[10], log[11] = np.nan, np.nan


register_path_law("autopilot", Autopilot, build, command,
                  description="the classical REMUS 100 autopilots: PID depth, integral-SMC heading, ILOS, constant rpm")
