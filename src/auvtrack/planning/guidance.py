"""Line-of-sight guidance on the planner's path, for a vehicle that steers instead of pushing sideways.

The paper's planner makes the 3-D path and its speed profile (:mod:`auvtrack.planning`);
an underactuated vehicle (a torpedo: propeller, rudder, stern planes) cannot follow the
time-parameterised reference η_d(t) in six DOFs, but it can follow the *path*: steer
towards a point ahead on it and hold the profile's speed there.

:func:`guidance_path` resamples the reference's positions by arc length (ds ≈ 0.25 m)
with the path's tangent angles and the profile's speed.  Per step, the compiled
kernels find the closest point of the path (a local search forward from the last
one, then the projection onto the segment) and the errors in its path-tangential
frame, rotated by the azimuth π_h about z and the elevation π_v about the new y
(Fossen 2021, section 12.5)::

    (x_e, y_e, z_e) = R_y(π_v)^T R_z(π_h)^T (p - p_path)

The guidance laws (Fossen & Aguiar 2024, Automatica 163, 111556: ALOS; Fossen 2023,
"An adaptive line-of-sight (ALOS) guidance law for path following of aircraft and
marine craft", IEEE TCST 31(6): the same for curved paths; MSS ``ALOS3D.m``,
``ILOSpsi.m``):

* **ALOS**: ψ_ref = π_h - β̂_c - atan(y_e / Δ_h), θ_ref = π_v + α̂_c + atan(z_e / Δ_v), with the
  crab angle and the angle of attack estimated by
  β̂_c(k+1) = β̂_c + h γ_h Δ_h / sqrt(Δ_h² + y_e²) Proj(β̂_c, y_e), the same for α̂_c with z_e;
  Proj stops the estimate at |·| = M_θ.
* **ILOS** (horizontal): ψ_ref = π_h - atan((y_e + κ y_int) / Δ_h),
  y_int(k+1) = y_int + h Δ_h y_e / (Δ_h² + (y_e + κ y_int)²).

:func:`check_turns` compares the path's curvature with the turn rate the vehicle
reaches at full rudder and says where the path turns tighter.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError, PlanningError, PlanningWarning

__all__ = ["GuidancePath", "guidance_path", "closest_point", "path_errors", "path_angle_rates", "locate", "search_window", "alos_step", "ilos_step", "check_turns",
           "ssa"]


class GuidancePath(NamedTuple):
    """The planner's path by arc length: p (n, 3) [m], pi_h, pi_v (n,) [rad], speed (n,) [m/s], s (n,) [m],
    and the rates of the path angles along it, dpi_h, dpi_v (n,) [rad/m] (the signed curvatures)."""

    p: np.ndarray
    pi_h: np.ndarray
    pi_v: np.ndarray
    speed: np.ndarray
    s: np.ndarray
    dpi_h: np.ndarray
    dpi_v: np.ndarray


def guidance_path(reference, ds: float = 0.25, min_speed: float = 0.0) -> GuidancePath:
    """The path of a mission ``reference`` (:class:`~auvtrack.planning.reference.Reference`) by arc length.

    ``min_speed`` [m/s] raises the profile's speed where it is lower (a torpedo
    cannot steer at rest: its start and end are held at ``min_speed``).

    Raises
    ------
    PlanningError
        For a mission with a vertical leg (a torpedo cannot climb on the spot) or a
        path shorter than 4 ds.
    """
    if "vertical" in tuple(reference.leg_kinds):
        i = tuple(reference.leg_kinds).index("vertical")
        raise PlanningError(f"the mission has a vertical leg (leg {i}, way-points straight above each other); a vehicle "
                            "that steers with fins cannot follow it: move the way-points apart horizontally",
                            field="mission.waypoints")
    pos = np.asarray(reference.position, dtype=float)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    pos = pos[keep]
    s_raw = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    length = float(s_raw[-1])
    if not length > 4 * ds:
        raise PlanningError(f"the path is {length:.3g} m long; a path to follow needs more than {4 * ds:g} m",
                            field="mission.waypoints")
    s = np.linspace(0.0, length, int(math.ceil(length / ds)) + 1)
    p = np.column_stack([np.interp(s, s_raw, pos[:, i]) for i in range(3)])
    speed = np.interp(s, s_raw, np.asarray(reference.speed, dtype=float)[keep])
    d = np.gradient(p, s, axis=0)
    pi_h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    pi_v = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    return GuidancePath(p, pi_h, pi_v, np.maximum(speed, min_speed), s, np.gradient(pi_h, s), np.gradient(pi_v, s))


def search_window(path: GuidancePath, T: float) -> int:
    """Segments the closest-point search looks ahead (:func:`closest_point`'s ``window``).

    The segments a vehicle at 3 m/s passes in one sampling interval T [s] on the path's
    shortest segment, plus a margin of 8.
    """
    return 8 + math.ceil(3.0 * T / max(float(np.diff(path.s).min()), 1e-6))


@njit(cache=True, error_model="numpy", forceinline=True)
def ssa(angle):
    """The smallest signed angle, in [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True, error_model="numpy")
def closest_point(path, x, y, z, j0, window):
    """(j, f): the path segment j -> j+1 and the fraction f in [0, 1] of the point closest to (x, y, z).

    Searched from segment ``j0`` back 5 and forward ``window`` segments: the vehicle moves
    along the path, so a crossing of the path with itself further on is not taken.
    """
    p = path.p
    n = p.shape[0]
    lo = max(j0 - 5, 0)
    hi = min(j0 + window, n - 2)
    best, bj, bf = np.inf, lo, 0.0
    for j in range(lo, hi + 1):
        ax, ay, az = p[j, 0], p[j, 1], p[j, 2]
        bx, by, bz = p[j + 1, 0] - ax, p[j + 1, 1] - ay, p[j + 1, 2] - az
        L2 = bx * bx + by * by + bz * bz
        f = ((x - ax) * bx + (y - ay) * by + (z - az) * bz) / L2 if L2 > 0.0 else 0.0
        f = min(max(f, 0.0), 1.0)
        dx, dy, dz = x - ax - f * bx, y - ay - f * by, z - az - f * bz
        dist = dx * dx + dy * dy + dz * dz
        if dist < best:
            best, bj, bf = dist, j, f
    return bj, bf


@njit(cache=True, error_model="numpy")
def path_errors(path, j, f, x, y, z):
    """(x_e, y_e, z_e, pi_h, pi_v, U_d) at the point f of segment j (see the module notes)."""
    p = path.p
    px = p[j, 0] + f * (p[j + 1, 0] - p[j, 0])
    py = p[j, 1] + f * (p[j + 1, 1] - p[j, 1])
    pz = p[j, 2] + f * (p[j + 1, 2] - p[j, 2])
    ph = path.pi_h[j] + f * (path.pi_h[j + 1] - path.pi_h[j])
    pv = path.pi_v[j] + f * (path.pi_v[j + 1] - path.pi_v[j])
    U = path.speed[j] + f * (path.speed[j + 1] - path.speed[j])
    dx, dy, dz = x - px, y - py, z - pz
    ch, sh, cv, sv = np.cos(ph), np.sin(ph), np.cos(pv), np.sin(pv)
    a = ch * dx + sh * dy                 # R_z(pi_h)^T
    b = -sh * dx + ch * dy
    x_e = cv * a - sv * dz                # R_y(pi_v)^T
    z_e = sv * a + cv * dz
    return x_e, b, z_e, ph, pv, U


@njit(cache=True, error_model="numpy")
def path_angle_rates(path, j, f):
    """(d pi_h / ds, d pi_v / ds) [rad/m] at the point f of segment j."""
    return (path.dpi_h[j] + f * (path.dpi_h[j + 1] - path.dpi_h[j]),
            path.dpi_v[j] + f * (path.dpi_v[j + 1] - path.dpi_v[j]))


@njit(cache=True, error_model="numpy")
def locate(path, eta, state, slot, window):
    """(j, f, x_e, y_e, z_e, pi_h, pi_v, U_d) of the position of ``eta`` on the path.

    ``state[slot]`` holds the last segment (negative before the first call: then the whole
    path is searched); it is updated.
    """
    first = state[slot] < 0.0
    j, f = closest_point(path, eta[0], eta[1], eta[2], 0 if first else int(state[slot]),
                         path.p.shape[0] if first else window)
    state[slot] = j
    x_e, y_e, z_e, pi_h, pi_v, U_d = path_errors(path, j, f, eta[0], eta[1], eta[2])
    return j, f, x_e, y_e, z_e, pi_h, pi_v, U_d


@njit(cache=True, error_model="numpy", forceinline=True)
def _proj(estimate, tau, bound):
    """Fossen's projection: no adaptation beyond |estimate| > bound in the outward direction."""
    if abs(estimate) > bound and estimate * tau > 0.0:
        return 0.0
    return tau


@njit(cache=True, error_model="numpy")
def alos_step(state, y_e, z_e, pi_h, pi_v, delta_h, delta_v, gamma_h, gamma_v, bound, h):
    """(psi_ref, theta_ref) of the ALOS law; advances state = (beta_c_hat, alpha_c_hat)."""
    beta, alpha = state[0], state[1]
    psi_ref = pi_h - beta - np.arctan(y_e / delta_h)
    theta_ref = pi_v + alpha + np.arctan(z_e / delta_v)
    state[0] = beta + h * gamma_h * delta_h / np.sqrt(delta_h * delta_h + y_e * y_e) * _proj(beta, y_e, bound)
    state[1] = alpha + h * gamma_v * delta_v / np.sqrt(delta_v * delta_v + z_e * z_e) * _proj(alpha, z_e, bound)
    return psi_ref, theta_ref


@njit(cache=True, error_model="numpy")
def ilos_step(state, y_e, pi_h, delta_h, kappa, h):
    """psi_ref of the ILOS law; advances state[0] = y_int."""
    y_int = state[0]
    psi_ref = pi_h - np.arctan((y_e + kappa * y_int) / delta_h)
    state[0] = y_int + h * delta_h * y_e / (delta_h * delta_h + (y_e + kappa * y_int) ** 2)
    return psi_ref


def path_curvature(path: GuidancePath) -> np.ndarray:
    """|d tangent / ds| along the path [1/m]."""
    t = np.column_stack([np.cos(path.pi_v) * np.cos(path.pi_h), np.cos(path.pi_v) * np.sin(path.pi_h), -np.sin(path.pi_v)])
    return np.linalg.norm(np.gradient(t, path.s, axis=0), axis=1)


def check_turns(path: GuidancePath, max_turn_rate: float, margin: float = 0.8, stacklevel: int = 2) -> list[dict]:
    """Where the path turns tighter than the vehicle can at the profile's speed; warns once per stretch.

    ``max_turn_rate`` [rad/s] is the vehicle's steady turn rate at full rudder at that
    speed (scaled with the speed: r_max(U) = max_turn_rate * U / U_ref is for the caller
    to give); a stretch is reported where U kappa exceeds ``margin`` of it.

    Returns
    -------
    list of dict
        start and end arc length [m], position [m], the needed and the available turn rate [deg/s].
    """
    if not (isinstance(max_turn_rate, (int, float)) and max_turn_rate > 0):
        raise ConfigurationError(f"max_turn_rate = {max_turn_rate!r} rad/s; allowed: > 0", field="max_turn_rate")
    needed = path.speed * path_curvature(path)
    over = needed > margin * max_turn_rate
    out = []
    i = 0
    n = len(over)
    while i < n:
        if not over[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and over[j + 1]:
            j += 1
        k = i + int(np.argmax(needed[i:j + 1]))
        out.append({"s_start_m": float(path.s[i]), "s_end_m": float(path.s[j]), "position_m": path.p[k].tolist(),
                    "needed_deg_s": math.degrees(float(needed[k])), "available_deg_s": math.degrees(margin * max_turn_rate)})
        i = j + 1
    for o in out:
        x, y, z = o["position_m"]
        warnings.warn(f"the path turns tighter than the vehicle can at its speed near ({x:.1f}, {y:.1f}, {z:.1f}) m "
                      f"(s = {o['s_start_m']:.1f}-{o['s_end_m']:.1f} m): it needs {o['needed_deg_s']:.2f} deg/s, "
                      f"{o['available_deg_s']:.2f} deg/s are available ({margin:.0%} of full rudder); the vehicle will "
                      "overshoot there. Planning on", PlanningWarning, stacklevel=stacklevel)
    return out
