"""The navigation filter: an error-state extended Kalman filter at the control rate, compiled.

Nominal state x (17): position p and velocity v in NED [m, m/s], the attitude as a unit
quaternion q = (w, x, y, z) (body to NED, R(q) = R(Theta) of the zyx Euler angles), the
accelerometer and gyro biases b_a [m/s^2] and b_g [rad/s] (body), and the compass's
heading error c [rad].  Error state dx (16): dp, dv, dtheta, db_a, db_g, dc, with the
attitude error on the right, R = R(q_hat) Exp(dtheta) (a small rotation in the body frame).

**Prediction**, IMU-driven, over one interval T with the mean specific force f_m and the
mean rate w_m the IMU measured over it:

    a = R_hat (f_m - b_a_hat) + g_n,   g_n = (0, 0, g)
    p <- p + T v + T^2 a / 2,   v <- v + T a,   q <- q (x) Exp((w_m - b_g_hat) T),   c <- phi c

with phi = exp(-T / tau_c) (the compass error is first-order Gauss-Markov).  The error
propagates with dx' = F dx + G n:

    dp' = dp + T dv - T^2/2 R_hat [f]x dtheta - T^2/2 R_hat db_a
    dv' = dv - T R_hat [f]x dtheta - T R_hat db_a
    dtheta' = Exp(w T)^T dtheta - T db_g,   db' = db,   dc' = phi dc

(the gyro-bias block is -T J_r(wT) exactly, J_r the right Jacobian of SO(3): -T I leaves out a
term of order |w| T^2, 2e-3 of it at |w T| = 0.045; the attitude-error reset after an update,
I - [dtheta/2]x, is left out too, as usual: it matters only for large corrections)

and the noise covariance Q of the discrete IMU noise (accelerometer and gyro noise
densities sigma_a, sigma_g: variance sigma^2 / T of a mean over T), the bias random walks
(sigma_b^2 T) and the compass error's driving noise (sigma_c^2 (1 - phi^2)).

**Updates**, each gated by its normalized innovation squared against the chi-square
quantile of its dimension (a rejected measurement changes nothing and is counted):
attitude of the AHRS (z = Theta + (0, 0, c), H_theta = T(Theta), the Euler-rate matrix),
depth (z = p_z), DVL (z = R_m^T R^T v: H_v = R_m^T R_hat^T, H_theta = R_m^T [R_hat^T v_hat]x),
acoustic position fix (z = p).  An accepted update injects dx into x (q <- q (x) Exp(dtheta)).

**Delayed fixes** are applied at the time they were measured: the filter keeps the last
``history`` steps (the predicted state and covariance, the IMU sample and the on-time
measurements of each), goes back to the fix's step, applies that step's measurements and the
fix, and runs forward again over the stored steps.  The estimate then equals that of a filter
that had the fix on time (tests/test_navigation.py: to 1e-9).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NX", "NE", "GRAVITY_INDEX", "quat_from_euler", "euler_from_quat", "rotation_from_quat",
           "quat_multiply", "quat_exp", "rotation_log", "filter_predict", "filter_update",
           "euler_rate_matrix", "MEAS_COLUMNS"]

#: nominal state size (p 3, v 3, q 4, b_a 3, b_g 3, c 1) and error state size
NX, NE = 17, 16
#: index of g in the filter's parameter vector (see :func:`filter_predict`)
GRAVITY_INDEX = 0
#: one step's on-time measurements in the history: AHRS Theta (3) and flag, depth and flag,
#: DVL (3), its std and flag
MEAS_COLUMNS = 11


def _structure() -> tuple[np.ndarray, np.ndarray]:
    """The columns of F that can be non-zero, row by row (F's structure is fixed: see the module notes)."""
    rows = []
    for i in range(NE):
        if i < 3:
            rows.append([i, 3 + i, 6, 7, 8, 9, 10, 11])
        elif i < 6:
            rows.append([i, 6, 7, 8, 9, 10, 11])
        elif i < 9:
            rows.append([6, 7, 8, 12 + i - 6])
        else:
            rows.append([i])
    cols = np.zeros((NE, 8), dtype=np.int64)
    count = np.zeros(NE, dtype=np.int64)
    for i, r in enumerate(rows):
        cols[i, :len(r)] = r
        count[i] = len(r)
    return cols, count


#: F's non-zero columns per row and their count: P <- F P F^T costs a quarter of the dense product
_F_COLS, _F_COUNT = _structure()


@njit(cache=True, error_model="numpy", forceinline=True)
def quat_multiply(a, b, out):
    """out = a (x) b (Hamilton product, (w, x, y, z))."""
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0], out[1], out[2], out[3] = w, x, y, z


@njit(cache=True, error_model="numpy", forceinline=True)
def quat_exp(r0, r1, r2, out):
    """out = Exp(r): the unit quaternion of the rotation vector r [rad]."""
    a = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if a < 1e-12:
        out[0], out[1], out[2], out[3] = 1.0, 0.5 * r0, 0.5 * r1, 0.5 * r2
    else:
        s = math.sin(0.5 * a) / a
        out[0], out[1], out[2], out[3] = math.cos(0.5 * a), s * r0, s * r1, s * r2
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    for i in range(4):
        out[i] /= n


@njit(cache=True, error_model="numpy")
def quat_from_euler(phi, theta, psi, out):
    """out = the quaternion of R(Theta) = Rz(psi) Ry(theta) Rx(phi) (Fossen's zyx convention)."""
    cp, sp = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    out[0] = cy * ct * cp + sy * st * sp
    out[1] = cy * ct * sp - sy * st * cp
    out[2] = cy * st * cp + sy * ct * sp
    out[3] = sy * ct * cp - cy * st * sp


@njit(cache=True, error_model="numpy")
def rotation_from_quat(q, R):
    """R (3, 3) = the rotation matrix (body to NED) of the unit quaternion q."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, error_model="numpy")
def euler_from_quat(q, out):
    """out (3,) = (phi, theta, psi) of the unit quaternion q (zyx; theta in [-pi/2, pi/2])."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    out[1] = math.asin(max(-1.0, min(1.0, s)))
    out[2] = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@njit(cache=True, error_model="numpy")
def rotation_log(q, out):
    """out (3,) = Log(q): the rotation vector [rad] of the unit quaternion q (angle in [0, pi])."""
    w = q[0]
    n = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if w < 0:                                  # the same rotation, the shorter way
        w, sgn = -w, -1.0
    else:
        sgn = 1.0
    if n < 1e-12:
        scale = 2.0 * sgn
    else:
        scale = 2.0 * sgn * math.atan2(n, w) / n
    out[0], out[1], out[2] = scale * q[1], scale * q[2], scale * q[3]


@njit(cache=True, error_model="numpy")
def euler_rate_matrix(phi, theta, out):
    """out (3, 3) = T(Theta): Euler-angle rates from body rates, Theta_dot = T(Theta) w (Fossen, eq. 2.41)."""
    cp, sp, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    out[0, 0], out[0, 1], out[0, 2] = 1.0, sp * tt, cp * tt
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cp, -sp
    out[2, 0], out[2, 1], out[2, 2] = 0.0, sp / ct, cp / ct


@njit(cache=True, error_model="numpy")
def filter_predict(x, P, imu, params, work):
    """Advance the nominal state x and covariance P over one interval with the IMU sample imu = (f_m, w_m).

    params: (g, T, phi_c, q_v, q_p, q_pv, q_theta, q_ba, q_bg, q_c), the variances of the
    discrete noise (q_v = sigma_a^2 T, q_p = sigma_a^2 T^3 / 4, q_pv = sigma_a^2 T^2 / 2,
    q_theta = sigma_g^2 T, q_b* = sigma_b*^2 T, q_c = sigma_c^2 (1 - phi_c^2)).
    work: (R (3,3), F (16,16), FP (16,16), dq (4,), q (4,), Rd (3, 3)).
    """
    g, T, phi_c = params[0], params[1], params[2]
    R, F, FP, dq, qn, Rd = work
    rotation_from_quat(x[6:10], R)
    f0, f1, f2 = imu[0] - x[10], imu[1] - x[11], imu[2] - x[12]
    w0, w1, w2 = (imu[3] - x[13]) * T, (imu[4] - x[14]) * T, (imu[5] - x[15]) * T
    a0 = R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2
    a1 = R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2
    a2 = R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2 + g
    # F: identity, then the blocks of the module notes
    for i in range(NE):
        for j in range(NE):
            F[i, j] = 0.0
        F[i, i] = 1.0
    h2 = 0.5 * T * T
    # R [f]x: columns R @ (e_j x f) ... [f]x e_j = f x e_j
    fx = ((0.0, -f2, f1), (f2, 0.0, -f0), (-f1, f0, 0.0))
    for i in range(3):
        F[i, 3 + i] = T
        for j in range(3):
            rf = R[i, 0] * fx[0][j] + R[i, 1] * fx[1][j] + R[i, 2] * fx[2][j]
            F[i, 6 + j] = -h2 * rf
            F[3 + i, 6 + j] = -T * rf
            F[i, 9 + j] = -h2 * R[i, j]
            F[3 + i, 9 + j] = -T * R[i, j]
        F[6 + i, 12 + i] = -T
    quat_exp(w0, w1, w2, dq)
    # Exp(wT)^T: the transpose of the rotation matrix of dq, into the theta block
    rotation_from_quat(dq, Rd)
    for i in range(3):
        for j in range(3):
            F[6 + i, 6 + j] = Rd[j, i]
    F[15, 15] = phi_c
    # nominal state
    for i in range(3):
        x[i] += T * x[3 + i]
    x[0] += h2 * a0
    x[1] += h2 * a1
    x[2] += h2 * a2
    x[3] += T * a0
    x[4] += T * a1
    x[5] += T * a2
    quat_multiply(x[6:10], dq, qn)
    n = math.sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3])
    for i in range(4):
        x[6 + i] = qn[i] / n
    x[16] *= phi_c
    # P <- F P F^T + Q, over F's non-zero columns only
    for i in range(NE):
        ni = _F_COUNT[i]
        for j in range(NE):
            s = 0.0
            for c in range(ni):
                k = _F_COLS[i, c]
                s += F[i, k] * P[k, j]
            FP[i, j] = s
    for i in range(NE):
        for j in range(i, NE):
            nj = _F_COUNT[j]
            s = 0.0
            for c in range(nj):
                k = _F_COLS[j, c]
                s += FP[i, k] * F[j, k]
            P[i, j] = s
            P[j, i] = s
    q_v, q_p, q_pv, q_th, q_ba, q_bg, q_c = params[3], params[4], params[5], params[6], params[7], params[8], params[9]
    for i in range(3):
        P[i, i] += q_p
        P[3 + i, 3 + i] += q_v
        P[i, 3 + i] += q_pv
        P[3 + i, i] += q_pv
        P[6 + i, 6 + i] += q_th
        P[9 + i, 9 + i] += q_ba
        P[12 + i, 12 + i] += q_bg
    P[15, 15] += q_c


@njit(cache=True, error_model="numpy")
def filter_update(x, P, y, H, Rdiag, m, gate, work):
    """One gated update with the innovation y (m,), Jacobian H (m, 16) and diagonal noise Rdiag (m,).

    Returns the normalized innovation squared y^T S^-1 y; the update is applied only if it
    is at most ``gate`` (a NaN innovation is rejected).  work: (PHt (16, 3), S (3, 3),
    Sinv (3, 3), K (16, 3), dx (16,), dq (4,), qn (4,), KHP (16, 16): scratch, K S in its first m columns).
    """
    PHt, S, Sinv, K, dx, dq, qn, KHP = work
    for i in range(NE):
        for a in range(m):
            s = 0.0
            for k in range(NE):
                h = H[a, k]
                if h != 0.0:
                    s += P[i, k] * h
            PHt[i, a] = s
    for a in range(m):
        for b in range(m):
            s = 0.0
            for k in range(NE):
                h = H[a, k]
                if h != 0.0:
                    s += h * PHt[k, b]
            S[a, b] = s
        S[a, a] += Rdiag[a]
    # inverse of the (symmetric, positive definite) m x m innovation covariance
    if m == 1:
        Sinv[0, 0] = 1.0 / S[0, 0]
    else:
        a00, a01, a02 = S[0, 0], S[0, 1], S[0, 2]
        a11, a12, a22 = S[1, 1], S[1, 2], S[2, 2]
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        det = a00 * c00 + a01 * c01 + a02 * c02
        Sinv[0, 0], Sinv[0, 1], Sinv[0, 2] = c00 / det, c01 / det, c02 / det
        Sinv[1, 0], Sinv[2, 0] = c01 / det, c02 / det
        Sinv[1, 1] = (a00 * a22 - a02 * a02) / det
        Sinv[1, 2] = (a01 * a02 - a00 * a12) / det
        Sinv[2, 1] = Sinv[1, 2]
        Sinv[2, 2] = (a00 * a11 - a01 * a01) / det
    nis = 0.0
    for a in range(m):
        for b in range(m):
            nis += y[a] * Sinv[a, b] * y[b]
    if not (nis <= gate):
        return nis
    for i in range(NE):
        for a in range(m):
            s = 0.0
            for b in range(m):
                s += PHt[i, b] * Sinv[b, a]
            K[i, a] = s
    for i in range(NE):
        s = 0.0
        for a in range(m):
            s += K[i, a] * y[a]
        dx[i] = s
    # the Joseph form (I - K H) P (I - K H)^T + K R K^T, written out for H P = PHt^T and H P H^T = S - R:
    # P - K PHt^T - PHt K^T + K S K^T, symmetric and positive semi-definite for any K (rounding included)
    for i in range(NE):
        for a in range(m):
            s = 0.0
            for c in range(m):
                s += K[i, c] * S[c, a]
            KHP[i, a] = s                              # (K S)[i, a]
    for i in range(NE):
        for j in range(i, NE):
            s = 0.0
            for a in range(m):
                s += -K[i, a] * PHt[j, a] - PHt[i, a] * K[j, a] + KHP[i, a] * K[j, a]
            v = P[i, j] + s
            P[i, j] = v
            P[j, i] = v
    # inject
    for i in range(6):
        x[i] += dx[i]
    quat_exp(dx[6], dx[7], dx[8], dq)
    quat_multiply(x[6:10], dq, qn)
    n = math.sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3])
    for i in range(4):
        x[6 + i] = qn[i] / n
    for i in range(6):
        x[10 + i] += dx[9 + i]
    x[16] += dx[15]
    return nis
