"""A minimal closed loop for speed comparison: one compiled function, no allocation in the loop.

The same equations as the engine runs for the paper's design (Euler plant
(26)-(27), PD law (31), GESO m = 4 on eta (40)-(41) with the clutch, compensator
(30), input disturbance d), written out in one function with all scratch arrays
made before the loop.  It keeps no per-step records but the state and tau, as
the engine does; it checks nothing (no divergence test, no noise, no current).
It calls the model's primitive kernels (sines and cosines, J, J^-1, C, D, g)
directly: what it measures is the cost of the engine's structure around them.
"""

import math

import numpy as np
from numba import njit

from auvtrack.model.dynamics import forces_trig_into
from auvtrack.model.kinematics import J_inv_times_trig_into, J_times_trig_into, trig


@njit(cache=True, error_model="numpy")
def minimal_loop(model, T, K_P, K_D, A_s, B_s, L_s, clutch_q, clutch_eps,
                 eta_d, dist, eta0, eta_out, tau_out):
    """Run N = len(dist) steps; eta_out (N + 1, 6), tau_out (N, 6)."""
    M, M_inv = model.M, model.M_inv
    n = A_s.shape[0]
    N = dist.shape[0]
    eta = eta0.copy()
    nu = np.zeros(6)
    eta1 = np.empty(6)
    gamma = np.empty(6)
    a = np.empty(6)
    b = np.empty(6)
    f = np.empty(6)
    tau = np.empty(6)
    zero = np.zeros(6)
    q1 = np.empty(6)
    z = np.zeros((n, 6))
    zn = np.empty((n, 6))
    inv_T = 1.0 / T
    # observer start: x1 = eta(0), x2 = eta(0) + T J nu(0)
    c = trig(eta)
    J_times_trig_into(c, nu, eta1)
    for i in range(6):
        z[0, i] = eta[i]
        z[1, i] = eta[i] + T * eta1[i]
    eta_out[0] = eta
    for k in range(N):
        c0 = trig(eta)
        J_times_trig_into(c0, nu, eta1)
        for i in range(6):
            eta1[i] = eta[i] + T * eta1[i]                                     # eq. (26)
        c1 = trig(eta1)
        t = k * T
        s = 1.0 if t >= clutch_eps else (0.0 if t <= 0.0 else math.sin(math.pi * t / (2.0 * clutch_eps)) ** clutch_q)
        for i in range(6):
            e = eta[i] - eta_d[k, i]
            if i >= 3:
                e = (e + math.pi) % (2.0 * math.pi) - math.pi
            de = (eta1[i] - eta[i]) - (eta_d[k + 1, i] - eta_d[k, i])
            q1[i] = z[2, i] / (T * T)
            gamma[i] = ((eta_d[k + 2, i] - 2.0 * eta_d[k + 1, i] + eta_d[k, i]) * inv_T * inv_T
                        - K_P[i] * e - K_D[i] * inv_T * de) - s * q1[i]           # eq. (31), (39)
        # eq. (30)
        for i in range(6):
            a[i] = gamma[i] + (eta1[i] - eta[i]) * inv_T * inv_T
        J_inv_times_trig_into(c1, a, b)
        for j in range(6):
            b[j] -= nu[j] * inv_T
        forces_trig_into(model, c0, nu, zero, tau)
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += M[i, j] * b[j]
            tau[i] += acc
            tau_out[k, i] = tau[i]
        # eq. (41), one channel per DOF, angle innovations wrapped
        for ch in range(6):
            innov = eta[ch] - z[0, ch]
            if ch >= 3:
                innov = (innov + math.pi) % (2.0 * math.pi) - math.pi
            for i in range(n):
                acc = B_s[i] * gamma[ch] + L_s[i] * innov
                for j in range(n):
                    acc += A_s[i, j] * z[j, ch]
                zn[i, ch] = acc
        for i in range(n):
            for ch in range(6):
                z[i, ch] = zn[i, ch]
        # Euler plant, eq. (26)-(27), with tau + d
        for i in range(6):
            a[i] = tau[i] + dist[k, i]
        forces_trig_into(model, c0, nu, zero, f)
        for i in range(6):
            f[i] = a[i] - f[i]
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += M_inv[i, j] * f[j]
            b[i] = acc
        J_times_trig_into(c0, nu, a)
        for i in range(6):
            eta[i] += T * a[i]
            nu[i] += T * b[i]
            eta_out[k + 1, i] = eta[i]
    return N
