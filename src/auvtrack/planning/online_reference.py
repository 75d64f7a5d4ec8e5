"""The online reference: eta_d over the way-points known so far, advanced one period at a time.

The path is the provisional path of the :class:`~auvtrack.planning.online.OnlinePlanner`
(it always ends at rest at the last known way-point, section VII), timed by a
surge speed that is the way-point speed passed through a critically damped
third-order low-pass filter (the paper's "low-pass filtered" speed, section VI),
advanced by the exact discretization of that filter.  When the remaining arc
length reaches the braking distance, a degree-7 polynomial in time brings the
reference to rest exactly at the path's end with zero speed, acceleration and
jerk.  A way-point that arrives while braking or at rest cancels the stop: the
filter resumes from the current speed, acceleration and jerk, so the reference
stays smooth.  New way-points are passed to the planner with the path variable
the reference has already handed out (two samples ahead), so the planner's
late-way-point rule keeps p, p' and p'' continuous there and the reference never
jumps.

Limitation: a leg that changes only depth would need the vertical maneuver of
section III-A (a 3D path there asks for theta = +-90 deg); the online reference
refuses it with a clear error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.linalg import expm

from auvtrack.errors import ConfigurationError, PlanningError
from auvtrack.planning.online import OnlinePlanner
from auvtrack.planning.timing import ArcLength, _theta_of_s

__all__ = ["OnlineReference"]

_BRAKE_FACTOR = 15.0 / 8.0  # peak rate of the smooth stop of order 3 (see planning.timing)


def _stop_polynomial(s0, u0, a0, j0, length, duration):
    """Coefficients (in tau = t - t_b0) of the degree-7 s(tau) from (s0, u0, a0, j0) to (length, 0, 0, 0)."""
    A = np.zeros((8, 8))
    b = np.array([s0, u0, a0, j0, length, 0.0, 0.0, 0.0])
    for d in range(4):
        A[d, d] = math.factorial(d)
        for n in range(d, 8):
            A[4 + d, n] = math.factorial(n) / math.factorial(n - d) * duration ** (n - d)
    return np.linalg.solve(A, b)


@njit(cache=True, error_model="numpy")
def _pose_kernel(s, u, psi_prev, coeffs, breaks, tab_theta, tab_seg, tab_sl, tab_sr, S, R, xg, wg, length,
                 buf, eta, rate):  # pragma: no cover - compiled
    """eta_d and eta_d_dot at arc length s and speed u (eq. (23)-(25)); returns (psi, Theta).

    Θ(s) by the arc-length inverse of :mod:`auvtrack.planning.timing`; p, p', p'' by
    Horner's rule on the local power basis; at a rest point (p' = 0) the direction is
    the first non-vanishing derivative (with the sign rule at the path's end) and the
    angle rates are zero.
    """
    s = min(max(s, 0.0), length)
    buf[0] = s
    buf[1] = length - s
    _theta_of_s(buf[0:1], buf[1:2], coeffs, breaks, tab_theta, tab_seg, tab_sl, tab_sr, S, R, xg, wg, buf[2:3])
    theta = min(max(buf[2], breaks[0]), breaks[-1])
    n_seg = breaks.shape[0] - 1
    seg = 0
    lo, hi = 0, n_seg
    while hi - lo > 1:  # bisection: breaks[seg] <= theta
        mid = (lo + hi) // 2
        if breaks[mid] <= theta:
            lo = mid
        else:
            hi = mid
    seg = lo
    sig = theta - breaks[seg]
    d = np.zeros((6, 3))  # p, p', ..., p^(5)
    for k in range(6):
        for c in range(3):
            acc = 0.0
            for j in range(5, k - 1, -1):
                f = 1.0
                for m in range(j - k + 1, j + 1):
                    f *= m
                acc = acc * sig + coeffs[seg, j, c] * f
            d[k, c] = acc
    speed = math.sqrt(d[1, 0] ** 2 + d[1, 1] ** 2 + d[1, 2] ** 2)
    tx, ty, tz = 0.0, 0.0, 0.0
    theta_dot = 0.0
    if speed > 1e-9 * max(1.0, length):
        tx, ty, tz = d[1, 0] / speed, d[1, 1] / speed, d[1, 2] / speed
        theta_dot = u / speed
    else:
        top = 0.0
        for k in range(1, 6):
            top = max(top, math.sqrt(d[k, 0] ** 2 + d[k, 1] ** 2 + d[k, 2] ** 2))
        for k in range(2, 6):
            nk = math.sqrt(d[k, 0] ** 2 + d[k, 1] ** 2 + d[k, 2] ** 2)
            if nk > 1e-9 * top:
                sign = -1.0 if (theta == breaks[-1] and k % 2 == 0) else 1.0
                tx, ty, tz = sign * d[k, 0] / nk, sign * d[k, 1] / nk, sign * d[k, 2] / nk
                break
    psi_raw = math.atan2(ty, tx)                                                     # eq. (25)
    psi = psi_prev + ((psi_raw - psi_prev + math.pi) % (2.0 * math.pi) - math.pi)    # continuous
    eta[0], eta[1], eta[2] = d[0, 0], d[0, 1], d[0, 2]
    eta[3] = 0.0
    eta[4] = math.atan2(-tz, math.sqrt(tx * tx + ty * ty))                           # eq. (24)
    eta[5] = psi
    rate[0], rate[1], rate[2] = tx * u, ty * u, tz * u
    rate[3] = rate[4] = rate[5] = 0.0
    if theta_dot != 0.0:
        xy2 = d[1, 0] ** 2 + d[1, 1] ** 2
        if xy2 > 0.0:
            rate[5] = (d[1, 0] * d[2, 1] - d[1, 1] * d[2, 0]) / xy2 * theta_dot
            h = math.sqrt(xy2)
            rate[4] = ((-d[2, 2] * h + d[1, 2] * (d[1, 0] * d[2, 0] + d[1, 1] * d[2, 1]) / h)
                       / (xy2 + d[1, 2] ** 2) * theta_dot)
    return psi, theta


def _poly_eval(c, tau):
    """s, u, a, j of the polynomial at tau."""
    out = np.zeros(4)
    for d in range(4):
        acc = 0.0
        for n in range(len(c) - 1, d - 1, -1):
            acc = acc * tau + c[n] * math.factorial(n) / math.factorial(n - d)
        out[d] = acc
    return out


class OnlineReference:
    """Real-time reference generator over the way-points known so far.

    Parameters
    ----------
    T : float
        Controller period [s].
    start : array_like (3,)
        Where the vehicle starts, at rest: way-point 0 [m].
    start_heading : float
        Heading psi_d [rad] while no path is known.
    speed : float
        Default surge speed [m/s] of a leg whose way-point gives none.
    omega_f : float
        Natural frequency of the speed filter [rad/s].
    decel : float
        Peak deceleration of the final stop [m/s^2].
    turn_rate : float
        Peak yaw rate of a turn on the spot [rad/s].
    """

    def __init__(self, T: float, start, *, start_heading: float = 0.0, speed: float = 1.0,
                 omega_f: float = 0.2, decel: float = 0.05, turn_rate: float = 0.1):
        for name, value in (("T", T), ("speed", speed), ("omega_f", omega_f), ("decel", decel),
                            ("turn_rate", turn_rate)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} = {value!r}; allowed: a finite number > 0")
        self.T = float(T)
        self.default_speed = float(speed)
        self.decel = float(decel)
        self.planner = OnlinePlanner()
        self.planner.add_waypoint(start)
        self._start = np.asarray(start, dtype=float)
        self._speeds = [0.0]
        self._path = None
        self._arc = None
        # time law state x = (s, u, a, j) and its exact discretization for the filter
        # (d/dt + w)^3 u = w^3 u_target over one period T (zero-order hold on u_target)
        w = float(omega_f)
        A = np.zeros((5, 5))
        A[0, 1] = A[1, 2] = A[2, 3] = 1.0
        A[3, 1], A[3, 2], A[3, 3], A[3, 4] = -w**3, -3 * w**2, -3 * w, w**3
        E = expm(A * self.T)
        self._Phi, self._Gam = E[:4, :4], E[:4, 4]
        self._x = np.zeros(4)
        self._brake = None          # (t0, coeffs, duration) of the active stop
        self.t = 0.0                # time of sample k [s]
        self._psi = float(start_heading)
        self._theta_handed = 0.0
        self._next = None
        self._buf = np.zeros(3)
        self._turning = None
        self.turn_rate = float(turn_rate)

    # -- way-points ------------------------------------------------------------------------
    def add_waypoint(self, point, speed: float | None = None) -> None:
        """Add a way-point (x, y, z) [m] with the surge speed [m/s] of the leg that ends there.

        Raises
        ------
        PlanningError
            For a non-finite or repeated point, a leg that changes only depth, or a speed <= 0.
        """
        p = np.asarray(point, dtype=float)
        last = self.planner.waypoints[-1]
        if p.shape == (3,) and np.all(np.isfinite(p)) and np.allclose(p[:2], last[:2], atol=1e-9) and p[2] != last[2]:
            raise PlanningError(
                f"way-point {self.planner.n_waypoints} = {p.tolist()} differs from the previous one only in depth: "
                "a vertical leg needs the vertical maneuver of section III-A, which the online reference does not "
                "fly; add a way-point with a horizontal offset")
        v = self.default_speed if speed is None else speed
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise PlanningError(f"speed of way-point {self.planner.n_waypoints} = {speed!r}; allowed: a number > 0")
        self._next = None
        theta_now = self._theta_handed if self._path is not None else None
        self.planner.add_waypoint(p, theta_now=theta_now)
        self._speeds.append(float(v))
        s_now = self._x[0]
        theta_here = self._theta_of(s_now) if self._path is not None else 0.0
        self._path = self.planner.path()
        self._arc = ArcLength(self._path)
        # the path up to the handed-out samples is unchanged: carry the arc length over
        self._x[0] = float(self._arc.s(theta_here)) if theta_here > 0 else 0.0
        if self._brake is not None:  # the end moved: resume the filter from the stop's state
            self._x = self._brake_state(self.t)
            self._x[0] = float(self._arc.s(theta_here)) if theta_here > 0 else 0.0
            self._brake = None

    @property
    def n_waypoints(self) -> int:
        return self.planner.n_waypoints

    @property
    def at_rest(self) -> bool:
        """True once the reference has stopped at the last known way-point."""
        return self._path is None or (self._x[0] >= self._arc.length and self._x[1] == 0.0)

    # -- time law ----------------------------------------------------------------------------
    def _theta_of(self, s: float) -> float:
        return self._arc.theta_scalar(s)

    def _target_speed(self, theta: float) -> float:
        leg = min(int(theta) + 1, len(self._speeds) - 1)
        return self._speeds[leg]

    def _brake_state(self, t: float) -> np.ndarray:
        t0, c, dur = self._brake
        return _poly_eval(c, min(t - t0, dur))

    def _advance(self, x: np.ndarray, t: float, brake, theta: float):
        """The time-law state one period later, and the (possibly new) stop; theta is Θ at x."""
        if self._path is None:
            return x, brake
        L = self._arc.length
        if brake is None:
            u = x[1]
            if u > 0 and L - x[0] <= _BRAKE_FACTOR * u * u / (2.0 * self.decel):
                dur = 2.0 * (L - x[0]) / u
                c = _stop_polynomial(x[0], x[1], x[2], x[3], L, dur)
                for _ in range(60):  # lengthen the stop until the speed stays >= 0
                    taus = np.linspace(0, dur, 64)
                    if min(_poly_eval(c, tau)[1] for tau in taus) >= -1e-12:
                        break
                    dur *= 1.05
                    c = _stop_polynomial(x[0], x[1], x[2], x[3], L, dur)
                brake = (t, c, dur)
        if brake is not None:
            t0, c, dur = brake
            if t + self.T - t0 >= dur:
                return np.array([L, 0.0, 0.0, 0.0]), brake
            return _poly_eval(c, t + self.T - t0), brake
        return self._Phi @ x + self._Gam * self._target_speed(theta), brake

    def _pose(self, x: np.ndarray, psi_prev: float, eta: np.ndarray, rate: np.ndarray) -> tuple[float, float]:
        """Write eta_d and eta_d_dot at time-law state x; return (psi_d, Θ)."""
        if self._path is None:
            eta[:3] = self._start
            eta[3:] = (0.0, 0.0, psi_prev)
            rate[:] = 0.0
            return psi_prev, 0.0
        a = self._arc
        return _pose_kernel(x[0], x[1], psi_prev, *a.tables, a.length, self._buf, eta, rate)

    def _turn(self, turn, t: float, eta: np.ndarray, rate: np.ndarray) -> None:
        """Overwrite psi_d and its rate with the rest-to-rest turn (eq. (10)-(11)) at time t."""
        t0, psi0, dpsi, dur = turn
        tau = min(max((t - t0) / dur, 0.0), 1.0)
        eta[5] = psi0 + dpsi * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        rate[5] = dpsi / dur * 30.0 * tau * tau * (1.0 - tau) ** 2

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """(eta_d rows k, k+1, k+2; eta_d_dot rows k, k+1, k+2) from the current state.

        Nothing is committed; :meth:`advance` then moves on by one period.  Where the
        reference is at rest and the path ahead leaves in another direction than the
        current heading (at the start, or after a stop), it first turns on the spot
        with the rest-to-rest quintic of section III-A (peak rate ``turn_rate``).
        """
        etas = np.empty((3, 6))
        rates = np.empty((3, 6))
        x, brake, turn, t, psi = self._x, self._brake, self._turning, self.t, self._psi
        for i in range(3):
            psi_path, theta = self._pose(x, psi, etas[i], rates[i])
            if (turn is None and self._path is not None and x[1] == 0.0 and x[2] == 0.0
                    and x[0] < self._arc.length and abs(psi_path - psi) > 1e-9):
                dur = max(15.0 * abs(psi_path - psi) / (8.0 * self.turn_rate), self.T)
                turn = (t, psi, psi_path - psi, dur)
            if turn is not None:
                self._turn(turn, t, etas[i], rates[i])
                psi_path = etas[i, 5]
            psi = psi_path
            if i < 2:
                if turn is not None and t + self.T < turn[0] + turn[3]:
                    pass  # turning on the spot: the time law waits
                else:
                    if turn is not None and t >= turn[0] + turn[3] - 1e-12:
                        turn = None
                    x, brake = self._advance(x, t, brake, theta)
                t += self.T
            if i == 0:
                self._next = (psi, x, brake, turn)
        if self._path is not None:
            self._theta_handed = theta
        return etas, rates

    def advance(self) -> None:
        """Commit one period (after :meth:`window`)."""
        if self._next is None:
            self.window()
        self._psi, self._x, self._brake, self._turning = self._next
        self._next = None
        self.t += self.T
