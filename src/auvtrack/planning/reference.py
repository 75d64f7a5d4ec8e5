"""Mission reference η_d(t) from way-points and surge speeds (paper §III, eq. (8)–(11), (23)–(25), §VI).

A mission is a list of way-points with a surge speed each (Table I).  It is
split into legs, flown one after the other, each starting where and when the
previous one ends, at rest:

* **vertical legs** (§III-A): two consecutive way-points that differ only in
  depth (|Δx|, |Δy| < 1e-9 m, Δz ≠ 0), or whose leg is steeper than
  ``max_pitch`` (default 60°: atan2(|Δz|, √(Δx² + Δy²)) > max_pitch).  z
  follows the rest-to-rest quintic of eq. (8)–(9) in T_z = 15|Δz| / (8 w_max),
  and x, y with it (held on a vertical leg; on a steep one they move at most
  w_max cot(max_pitch) fast); in the same time ψ turns from the current
  heading to the start heading ψ_f of the following 3D path (eq. (10)–(11))
  and θ from the current pitch to that path's start pitch; φ = 0.  The
  way-point speeds of a vertical leg are not used.  A 3D path along a leg of
  nearly 90° would meet the Euler-angle singularity θ = ±90°, where the
  heading of eq. (25) is undefined.
* **3D paths** (§III-B): every maximal run of the other way-points.  The
  online planner gives p(Θ) (:func:`~auvtrack.planning.online.plan_path`,
  starting and ending at rest), the speed profile of :mod:`.timing` gives
  s(t), and

      p_d = p(Θ(s(t))),  θ_d = atan2(−z', √(x'² + y'²)) (eq. 24),
      ψ_d = atan2(y', x') (eq. 25),

  with the limit direction of the path where p' = 0 (ψ_f of §VI is ψ_d at
  the start of the 3D path, 0.9405 rad for Table I).  The path's pitch is
  checked over the whole path (64 samples of each segment): a path steeper
  than ``max_pitch`` anywhere (the quintic between two legs can be much
  steeper than either: a 60° dive between level 50 m legs reaches 89.8°) is
  refused, naming its way-points.
* **turns on the spot** at a sharp corner: where a 3D path turns by more
  than ``max_turn_angle`` (default 120°) at a way-point, the path through it
  would loop round in a tight curve at speed (a 150° turn between 50 m legs
  at 1 m/s already asks 1.7 rad/s of yaw rate and 1.7 m/s² of acceleration,
  a 175° turn 59 rad/s).  The path is split there into two 3D paths, the
  first ending at rest at the corner, the second starting from rest; in
  between the vehicle holds its position while ψ and θ turn from the
  arrival to the departure direction with the rest-to-rest quintic of
  §III-A, peak rate ``turn_rate`` (duration 15 |Δ| / (8 turn_rate), Δ the
  larger of the two angle changes).

Derivatives are analytic: ṗ = τ̂ ṡ, p̈ = τ̂ s̈ + Θ̇² (p'' − (τ̂·p'') τ̂) with the
unit tangent τ̂ = p'/|p'| and Θ̇ = ṡ/|p'|, and the angle rates follow from
τ̂̇ and τ̂̈.  Where the path is at rest (p' = 0) the limits are used:
τ̂ = limit direction, and Θ̇ → 0 for a time law that starts with zero jerk
(filter order >= 3, the default; see :mod:`.timing`), so the angle rates are
continuous across the rest points.  The angle accelerations have no finite
limit there (they grow like Δt^(−2/3)); at a sample that falls exactly on a
rest point of a 3D path they are taken as the one-sided difference of the
angle rates over one sample period.  ψ_d is continuous (no 2π jumps), its
start value the true atan2 (in (−π, π] plus the multiple of 2π nearest
``start_heading``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError, PlanningWarning
from auvtrack.planning._checks import finite_float as _finite
from auvtrack.planning._checks import positive_float as _positive
from auvtrack.planning._checks import short_leg, short_leg_error
from auvtrack.planning.online import DEFAULT_PARAMETERISATION, plan_path, polyline_excursion
from auvtrack.planning.path import QuinticPath
from auvtrack.planning.quintic import RestToRestQuintic, vertical_duration
from auvtrack.planning.timing import (
    DEFAULT_DECEL,
    DEFAULT_DT,
    DEFAULT_FILTER_ORDER,
    DEFAULT_OMEGA_F,
    ArcLength,
    SpeedProfile,
)

__all__ = [
    "TABLE_I",
    "VERTICAL_TOLERANCE",
    "Reference",
    "VerticalLeg",
    "PathLeg",
    "TurnLeg",
    "DEFAULT_MAX_TURN_ANGLE",
    "DEFAULT_MAX_PITCH",
    "steep_leg",
    "DEFAULT_TURN_RATE",
    "sharp_corner",
    "cruise_speed_caps",
    "checked_cruise_turn_rate",
    "direction_angles",
    "turn_duration",
    "MissionPlan",
    "plan_mission",
    "mission_reference",
    "paper_reference",
]

TABLE_I = np.array(
    [
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 20.0, 0.0],
        [40.0, 60.0, 20.0, 1.0],
        [80.0, 80.0, 20.0, 1.0],
        [120.0, 60.0, 20.0, 1.0],
        [160.0, 80.0, 20.0, 1.0],
        [200.0, 80.0, 20.0, 1.0],
        [240.0, 80.0, 30.0, 1.0],
        [280.0, 80.0, 40.0, 1.0],
        [320.0, 80.0, 50.0, 1.0],
        [360.0, 80.0, 40.0, 0.0],
    ]
)
"""Table I of the paper: way-points (x, y, z) [m] (NED) and surge speeds u [m/s], shape (11, 4)."""
TABLE_I.setflags(write=False)

VERTICAL_TOLERANCE = 1e-9
"""Horizontal distance [m] below which two way-points count as vertically aligned."""

DEFAULT_MAX_TURN_ANGLE = 2.0 * math.pi / 3.0
"""Sharpest turn [rad] (120°) between two legs of a 3D path that the reference takes at speed (see the module notes)."""

DEFAULT_MAX_PITCH = math.pi / 3.0
"""Steepest path pitch [rad] (60°): a steeper leg is a vertical maneuver, a 3D path steeper anywhere is refused."""

CRUISE_CAP_SAMPLES = 32
"""Samples per segment of the curvature for the speed cap of :func:`cruise_speed_caps`."""

DEFAULT_TURN_RATE = 0.1
"""Peak yaw (and pitch) rate [rad/s] of a turn on the spot."""

_TWO_PI = 2.0 * math.pi
_HEADING_GRID = 64  # Θ samples per segment of the heading-branch table
# |p'| below these times the mean |p'| counts as a rest point.  At the start of a planner path
# p' = p'' = 0 hold exactly and the formulas stay accurate down to tiny Θ; at its end they hold
# only to rounding (|p'(Θ_end)| ~ 1e-14 m), so there the limit is used in the noise-dominated zone.
_REST_RTOL_START = 0.0
_REST_RTOL_END = 1e-10
_LEVEL_MIN = 1e-6  # cos θ below this: heading undefined


# ---------------------------------------------------------------------------------------------
# The sampled reference
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Reference:
    """Desired trajectory η_d sampled at t_k = k·T (the input of the controller, eq. (31)).

    Attributes
    ----------
    T : float
        Sampling period [s].
    t : ndarray, shape (N,)
        Sample times k·T [s], from 0 to the end of the mission rounded up to
        the next sample.
    eta : ndarray, shape (N, 6)
        η_d = (x_d, y_d, z_d [m], φ_d = 0, θ_d, ψ_d [rad]), NED, ψ_d
        continuous.
    eta_dot : ndarray, shape (N, 6)
        η̇_d [m/s, rad/s].
    eta_ddot : ndarray, shape (N, 6)
        η̈_d [m/s², rad/s²].
    theta : ndarray, shape (N,)
        Path variable in mission way-point units: i + Θ on the 3D path whose
        first way-point is mission way-point i (so it equals k at way-point
        k); NaN during vertical legs.
    phase : ndarray of int, shape (N,)
        Index of the leg each sample belongs to (a sample on a junction
        belongs to the later leg).
    waypoints : ndarray, shape (n, 3)
        The mission's way-points [m].
    duration : float
        End of the last leg [s] (<= t[-1]); the vehicle is at rest at the
        last way-point from then on.
    leg_times : ndarray, shape (n_legs + 1,)
        Start time of every leg and the end of the last [s].
    leg_kinds : tuple of str
        ``"vertical"`` or ``"path"`` for each leg.

    Notes
    -----
    All arrays are read-only.  Samples after ``duration`` hold the final rest
    state (zero rates).
    """

    T: float
    t: NDArray[np.float64]
    eta: NDArray[np.float64]
    eta_dot: NDArray[np.float64]
    eta_ddot: NDArray[np.float64]
    theta: NDArray[np.float64]
    phase: NDArray[np.int64]
    waypoints: NDArray[np.float64]
    duration: float
    leg_times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    leg_kinds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 1:
            raise PlanningError(f"t must have shape (N >= 1,), got {np.shape(self.t)}", field="t")
        for name in ("eta", "eta_dot", "eta_ddot"):
            if np.shape(getattr(self, name)) != (n, 6):
                raise PlanningError(f"{name} must have shape ({n}, 6), got {np.shape(getattr(self, name))}", field=name)
        if np.ndim(self.waypoints) != 2 or np.shape(self.waypoints)[1] != 3:
            raise PlanningError(f"waypoints must have shape (n, 3), got {np.shape(self.waypoints)}", field="waypoints")
        for name in ("theta", "phase"):
            if np.shape(getattr(self, name)) != (n,):
                raise PlanningError(f"{name} must have shape ({n},), got {np.shape(getattr(self, name))}", field=name)
        for name in ("t", "eta", "eta_dot", "eta_ddot", "theta", "phase", "waypoints", "leg_times"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def position(self) -> NDArray[np.float64]:
        """(x_d, y_d, z_d) [m], shape (N, 3)."""
        return self.eta[:, :3]

    @property
    def speed(self) -> NDArray[np.float64]:
        """|ṗ_d| [m/s], shape (N,)."""
        return np.linalg.norm(self.eta_dot[:, :3], axis=1)

    def padded(self, n_extra: int) -> Reference:
        """The reference extended by ``n_extra`` samples holding the final rest state.

        The controller needs η_d(k + 1) and η_d(k + 2) at the last steps
        (eq. (31)).

        Parameters
        ----------
        n_extra : int
            Samples to append (>= 0): η_d repeated, η̇_d = η̈_d = 0.

        Returns
        -------
        Reference
            Same ``duration``; ``t`` continues with period T.

        Raises
        ------
        PlanningError
            If ``n_extra`` is not an integer >= 0.
        """
        if isinstance(n_extra, bool) or not isinstance(n_extra, (int, np.integer)) or n_extra < 0:
            raise PlanningError(f"n_extra must be an integer >= 0, got {n_extra!r}", field="n_extra")
        k = int(n_extra)
        t = np.concatenate([self.t, self.t[-1] + self.T * np.arange(1, k + 1)])
        zeros = np.zeros((k, 6))
        return Reference(
            T=self.T,
            t=t,
            eta=np.vstack([self.eta, np.repeat(self.eta[-1:], k, axis=0)]),
            eta_dot=np.vstack([self.eta_dot, zeros]),
            eta_ddot=np.vstack([self.eta_ddot, zeros]),
            theta=np.concatenate([self.theta, np.full(k, self.theta[-1])]),
            phase=np.concatenate([self.phase, np.full(k, self.phase[-1])]),
            waypoints=self.waypoints,
            duration=self.duration,
            leg_times=self.leg_times,
            leg_kinds=self.leg_kinds,
        )


# ---------------------------------------------------------------------------------------------
# Legs
# ---------------------------------------------------------------------------------------------


class VerticalLeg:
    """Vertical maneuver between mission way-points ``index`` and ``index + 1``, §III-A.

    z, θ and ψ follow one rest-to-rest quintic in time each (eq. (8)–(11)),
    all with the duration T_z = 15|Δz| / (8 w_max); x, y are held at the
    first way-point, φ = 0.

    Parameters
    ----------
    index : int
        Mission index of the first way-point.
    start, end : array_like, shape (3,)
        The two way-points [m].
    t_start : float
        Start time [s].
    w_max : float
        Peak heave speed [m/s].
    pitch, heading : (float, float)
        θ and ψ at the start and at the end [rad].

    Attributes
    ----------
    kind : str
        ``"vertical"``.
    t_start, t_end, duration : float
        [s].
    first, last : int
        Mission indices of the two way-points.
    pitch_end, heading_end : float
        θ and ψ at the end [rad].
    """

    kind = "vertical"

    def __init__(
        self,
        index: int,
        start: ArrayLike,
        end: ArrayLike,
        t_start: float,
        w_max: float,
        pitch: tuple[float, float],
        heading: tuple[float, float],
    ) -> None:
        a = np.asarray(start, dtype=float)
        b = np.asarray(end, dtype=float)
        self.first = int(index)
        self.last = int(index) + 1
        self.duration = vertical_duration(b[2] - a[2], w_max)
        self.t_start = float(t_start)
        self.t_end = self.t_start + self.duration
        self.pitch_end = float(pitch[1])
        self.heading_end = float(heading[1])
        self._quintic = RestToRestQuintic(
            self.t_start, self.duration, [a[0], a[1], a[2], pitch[0], heading[0]], [b[0], b[1], b[2], pitch[1], heading[1]]
        )

    def __repr__(self) -> str:
        return f"VerticalLeg(way-points {self.first}->{self.last}, t=[{self.t_start:g}, {self.t_end:g}] s)"

    def evaluate(self, t: NDArray[np.float64], rest_step: float = 0.1):
        """η_d, η̇_d, η̈_d (each (N, 6)) and the path variable (NaN) at times ``t`` [s]."""
        del rest_step
        eta, eta_dot, eta_ddot = _quintic_rows(self._quintic, t, [0, 1, 2, 4, 5])  # x, y, z, θ, ψ
        return eta, eta_dot, eta_ddot, np.full(t.shape[0], np.nan)


def _quintic_rows(quintic: RestToRestQuintic, t: NDArray[np.float64], columns: list[int],
                  position: NDArray[np.float64] | None = None):
    """η_d, η̇_d, η̈_d (each (N, 6)) of a leg whose ``columns`` follow ``quintic``; the position held
    at ``position`` if given (its rates zero), the other columns (φ) zero."""
    out = [np.zeros((t.shape[0], 6)) for _ in range(3)]
    for d in range(3):
        out[d][:, columns] = quintic.evaluate(t, derivative=d)
    if position is not None:
        out[0][:, :3] = position
    return out[0], out[1], out[2]


def direction_angles(tau, near: float | None = None) -> tuple[float, float]:
    """(ψ, θ) [rad] of the direction ``tau`` (eq. (25), (24)): ψ = atan2(τ_y, τ_x), on the branch
    (multiple of 2π) nearest ``near`` if given, and θ = atan2(−τ_z, √(τ_x² + τ_y²))."""
    psi = math.atan2(tau[1], tau[0])
    if near is not None:
        psi += _TWO_PI * round((near - psi) / _TWO_PI)
    return psi, math.atan2(-tau[2], math.hypot(tau[0], tau[1]))


def sharp_corner(before: ArrayLike, corner: ArrayLike, after: ArrayLike, max_turn_angle: float) -> bool:
    """Whether the legs before → corner → after turn by more than ``max_turn_angle`` [rad] at the corner.

    The turn is the angle between the two leg directions, atan2(|a × b|, a · b) in
    [0, π] (π: the second leg goes straight back)."""
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (map(float, before), map(float, corner), map(float, after))
    ax, ay, az, bx, by, bz = x1 - x0, y1 - y0, z1 - z0, x2 - x1, y2 - y1, z2 - z1
    cross = math.sqrt((ay * bz - az * by) ** 2 + (az * bx - ax * bz) ** 2 + (ax * by - ay * bx) ** 2)
    return math.atan2(cross, ax * bx + ay * by + az * bz) > max_turn_angle


def steep_leg(start: ArrayLike, end: ArrayLike, max_pitch: float) -> bool:
    """Whether the leg start → end is steeper than ``max_pitch`` [rad]: a vertical maneuver, not a 3D path."""
    (x0, y0, z0), (x1, y1, z1) = map(float, start), map(float, end)
    return math.atan2(abs(z1 - z0), math.hypot(x1 - x0, y1 - y0)) > max_pitch


def steep_path_message(first: int, i: int, pitch: float, max_pitch: float) -> str:
    """The refusal of a 3D path whose pitch reaches ``pitch`` [rad] between mission way-points i and i + 1."""
    return (f"the 3D path from way-point {first} reaches a pitch of {math.degrees(pitch):.1f} deg between way-points "
            f"{i} and {i + 1}, steeper than max_pitch = {math.degrees(max_pitch):.1f} deg (near 90 deg the heading "
            "is undefined); allowed: add way-points that ease the dive, make the steep leg vertical (same x, y), "
            "parameterisation = 'centripetal' (where uneven legs make the path kink), or raise max_pitch")


def checked_max_pitch(value: object) -> float:
    """``max_pitch`` as a float in (0, π/2) [rad], else a PlanningError naming it."""
    a = _finite(value, "max_pitch")
    if not 0.0 < a < 0.5 * math.pi:
        raise PlanningError(f"max_pitch must lie in (0, pi/2) rad (the Euler-angle singularity is at pi/2), got {value!r}", field="max_pitch")
    return a


def checked_cruise_turn_rate(value: object) -> float:
    """``max_cruise_turn_rate`` as a float > 0 [rad/s] (None: no cap, inf), else a PlanningError naming it."""
    if value is None:
        return math.inf
    try:
        a = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        a = math.nan
    if isinstance(value, bool) or not a > 0.0:  # NaN fails too
        raise PlanningError(f"max_cruise_turn_rate must be a number > 0 [rad/s] (or None: no cap), got {value!r}", field="max_cruise_turn_rate")
    return a


def cruise_speed_caps(path, speeds: NDArray[np.float64], max_rate: float) -> NDArray[np.float64]:
    """The way-points' target speeds with the cap ``max_rate`` / κ_k: min(u_k, max_rate / κ_k) [m/s].

    κ_k is the path's largest curvature |p' × p''| / |p'|³ on the two segments that meet
    at way-point k (Θ in [k − 1, k + 1], every 1/:data:`CRUISE_CAP_SAMPLES` of a segment):
    the target speed is linear in arc length between way-points, so with both ends of a
    segment capped by its curvature it stays below max_rate / κ all along it, and a
    quintic through a corner bends hardest near, not at, the way-point.  The half segments
    at the path's rest ends are left out (there |p'| → 0 makes κ grow without bound while
    the speed vanishes).  The path's first and last way-points are stops and get no cap;
    with ``max_rate`` = inf the speeds are returned as they are.
    """
    if math.isinf(max_rate):
        return speeds
    n = len(path.waypoint_theta)
    out = np.array(speeds, dtype=float)
    offsets = np.arange(-CRUISE_CAP_SAMPLES, CRUISE_CAP_SAMPLES + 1) / CRUISE_CAP_SAMPLES
    for k in range(1, n - 1):
        grid = k + offsets
        grid = grid[(grid >= 0.5) & (grid <= n - 1.5)]
        d1 = path.evaluate(grid, 1)
        d2 = path.evaluate(grid, 2)
        kappa = np.max(np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3)
        if kappa > 0.0:
            out[k] = min(out[k], max_rate / kappa)
    return out


def turn_duration(dpsi: float, dtheta: float, turn_rate: float) -> float:
    """Duration [s] of a turn on the spot by dpsi, dtheta [rad]: the rest-to-rest quintic of §III-A
    (peak rate 15 Δ / (8 T_turn)) reaches ``turn_rate`` [rad/s] in the larger angle."""
    return 15.0 * max(abs(dpsi), abs(dtheta)) / (8.0 * turn_rate)


class TurnLeg:
    """Turn on the spot at a sharp corner of a 3D path (mission way-point ``index``), see the module notes.

    Parameters
    ----------
    index : int
        Mission index of the corner way-point.
    point : array_like, shape (3,)
        Its position [m], held.
    t_start : float
        Start time [s].
    pitch, heading : (float, float)
        θ and ψ at the start (the arrival direction) and at the end (the departure
        direction) [rad].
    turn_rate : float
        Peak rate [rad/s] of the larger of the two angle changes.

    Attributes
    ----------
    kind : str
        ``"turn"``.
    t_start, t_end, duration : float
        [s].
    first, last : int
        Mission index of the corner (both).
    pitch_end, heading_end : float
        θ and ψ at the end [rad].
    """

    kind = "turn"

    def __init__(self, index: int, point: ArrayLike, t_start: float, pitch: tuple[float, float],
                 heading: tuple[float, float], turn_rate: float) -> None:
        self.first = self.last = int(index)
        self.point = np.array(point, dtype=float)
        self.duration = turn_duration(heading[1] - heading[0], pitch[1] - pitch[0], turn_rate)
        self.t_start = float(t_start)
        self.t_end = self.t_start + self.duration
        self.pitch_end = float(pitch[1])
        self.heading_end = float(heading[1])
        self._quintic = RestToRestQuintic(self.t_start, self.duration, [pitch[0], heading[0]], [pitch[1], heading[1]])

    def __repr__(self) -> str:
        return f"TurnLeg(way-point {self.first}, t=[{self.t_start:g}, {self.t_end:g}] s)"

    def evaluate(self, t: NDArray[np.float64], rest_step: float = 0.1):
        """η_d, η̇_d, η̈_d (each (N, 6)) and the path variable (the corner's index) at times ``t`` [s]."""
        del rest_step
        eta, eta_dot, eta_ddot = _quintic_rows(self._quintic, t, [4, 5], self.point)  # θ, ψ; position held
        return eta, eta_dot, eta_ddot, np.full(t.shape[0], float(self.first))


def rest_end_data(path: QuinticPath, theta: float) -> dict:
    """Limit data of a path at a rest end Θ (p' = 0): the first non-vanishing derivative p^(d) and the direction.

    Returns a dict with ``theta``, ``d``, ``tau`` (limit direction), ``tau_rate``
    (dτ̂/dΘ there) and ``norm_d`` (|p^(d)|), used where the reference is at rest on a
    3D path (see :class:`PathLeg`).
    """
    derivs = [path.evaluate(theta, d) for d in range(1, 6)]
    norms = np.array([np.linalg.norm(v) for v in derivs])
    nonzero = norms > 1e-9 * norms.max()
    d = int(np.argmax(nonzero)) + 1  # first non-vanishing derivative p^(d)
    tau = path.tangent_direction(theta)
    # direction rate dτ̂/dΘ at the rest point: p^(d+1)⊥ / (d |p^(d)|) (times the sign of ΔΘ^(d−1))
    if d < 5:
        nxt = derivs[d]
        perp = nxt - np.dot(nxt, tau) * tau
        sign = 1.0 if (theta == path.theta_start or (d - 1) % 2 == 0) else -1.0
        rate = sign * perp / (d * norms[d - 1])
    else:
        rate = np.zeros(3)
    return {"theta": theta, "d": d, "tau": tau, "tau_rate": rate, "norm_d": norms[d - 1]}


class PathLeg:
    """3D path over mission way-points ``first`` … ``last``, timed by a speed profile (§III-B, §VI).

    Parameters
    ----------
    path : QuinticPath
        Path through the way-points (way-point k of the run at Θ = k).
    profile : SpeedProfile
        Its speed profile (starting at ``profile.t_start``).
    first : int
        Mission index of the path's first way-point.
    heading_hint : float
        The heading [rad] the leg should continue from: the branch of ψ_d
        (multiple of 2π) is chosen nearest to it at the start.

    Attributes
    ----------
    kind : str
        ``"path"``.
    t_start, t_end : float
        [s].
    first, last : int
        Mission indices of the first and last way-point.
    pitch_start, heading_start, pitch_end, heading_end : float
        θ_d and ψ_d at the ends [rad] (ψ_d continuous, on the chosen branch).

    max_pitch : float
        Steepest pitch [rad] allowed anywhere on the path.

    Raises
    ------
    PlanningError
        If the path is steeper than ``max_pitch`` somewhere (naming the
        way-points around it): near θ = ±90° the heading of eq. (25) is
        undefined (the Euler-angle singularity).
    """

    kind = "path"

    def __init__(self, path: QuinticPath, profile: SpeedProfile, first: int, heading_hint: float,
                 max_pitch: float = DEFAULT_MAX_PITCH) -> None:
        self.path = path
        self.profile = profile
        self.arc: ArcLength = profile.arc
        self.time_law = profile.time_law
        self.first = int(first)
        self.last = self.first + path.waypoints.shape[0] - 1
        self.t_start = profile.t_start
        self.t_end = profile.t_end
        self._order = profile.filter_order
        span = path.theta_end - path.theta_start
        self._rest_tol = (_REST_RTOL_START * self.arc.length / span, _REST_RTOL_END * self.arc.length / span)
        # Heading branch table: ψ unwrapped along Θ, shifted to the branch nearest the hint.
        grid = np.linspace(path.theta_start, path.theta_end, _HEADING_GRID * path.n_segments + 1)
        tau = path.tangent_direction(grid)
        level = np.hypot(tau[:, 0], tau[:, 1])
        pitch = np.arctan2(-tau[:, 2], level)
        k = int(np.argmax(np.abs(pitch)))
        if abs(pitch[k]) > max_pitch or level[k] < _LEVEL_MIN:
            segment = min(int(grid[k] - path.theta_start), path.n_segments - 1)  # the end sample: the last one
            raise PlanningError(steep_path_message(self.first, self.first + segment, float(pitch[k]), max_pitch),
                                field=f"waypoints[{self.first + segment}]")
        psi = np.unwrap(np.arctan2(tau[:, 1], tau[:, 0]))
        psi += _TWO_PI * round((heading_hint - psi[0]) / _TWO_PI)
        self._grid = grid
        self._psi_grid = psi
        # Limit data at the two rest ends: direction, order d of the first non-vanishing derivative, etc.
        self._ends = {side: self._end_data(th) for side, th in (("start", path.theta_start), ("end", path.theta_end))}
        self.heading_start = float(psi[0])
        self.heading_end = float(psi[-1])
        self.pitch_start = float(np.arctan2(-tau[0, 2], level[0]))
        self.pitch_end = float(np.arctan2(-tau[-1, 2], level[-1]))

    def __repr__(self) -> str:
        return f"PathLeg(way-points {self.first}..{self.last}, t=[{self.t_start:g}, {self.t_end:g}] s)"

    def _end_data(self, theta: float) -> dict:
        return rest_end_data(self.path, theta)

    def heading(self, theta: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """ψ_d on the leg's continuous branch at path variable ``theta`` with tangent ``tau``."""
        raw = np.arctan2(tau[:, 1], tau[:, 0])
        near = np.interp(theta, self._grid, self._psi_grid)
        return raw + _TWO_PI * np.round((near - raw) / _TWO_PI)

    def evaluate(self, t: NDArray[np.float64], rest_step: float = 0.1):
        """η_d, η̇_d, η̈_d (each (N, 6)) and Θ (mission units) at times ``t`` [s].

        Outside [t_start, t_end] the leg is held at its end state with zero
        rates.  ``rest_step`` [s] is the step of the one-sided difference that
        gives the angle accelerations at samples exactly on a rest point.
        """
        eta, eta_dot, eta_ddot, theta, rest = self._kinematics(t)
        if np.any(rest):
            # angle accelerations at rest samples: one-sided difference of the analytic rates
            idx = np.flatnonzero(rest)
            tr = t[idx]
            mid = 0.5 * (self.t_start + self.t_end)
            step = min(rest_step, 0.5 * (self.t_end - self.t_start))
            direction = np.where(tr <= mid, 1.0, -1.0)
            _, rates2, _, _, _ = self._kinematics(tr + direction * step)
            eta_ddot[idx, 3:] = (rates2[:, 3:] - eta_dot[idx, 3:]) / (direction[:, None] * step)
        held = (t < self.t_start) | (t > self.t_end)
        eta_dot[held] = 0.0
        eta_ddot[held] = 0.0
        return eta, eta_dot, eta_ddot, theta + self.first

    def _kinematics(self, t: NDArray[np.float64]):
        law = self.time_law
        s = law.evaluate(t, 0)
        r = law.remaining(t)
        sd = law.evaluate(t, 1)
        sdd = law.evaluate(t, 2)
        L = self.arc.length
        s = np.clip(s, 0.0, L)
        r = np.clip(r, 0.0, L)
        th = self.arc.theta_from_ends(s, r)
        path = self.path
        p = path.evaluate(th, 0)
        d1 = path.evaluate(th, 1)
        d2 = path.evaluate(th, 2)
        d3 = path.evaluate(th, 3)
        n = np.linalg.norm(d1, axis=1)
        near_start = th - path.theta_start < path.theta_end - th
        rest = n <= np.where(near_start, self._rest_tol[0], self._rest_tol[1])
        ok = ~rest
        nn = np.where(ok, n, 1.0)[:, None]
        tau = d1 / nn
        n1 = np.einsum("ij,ij->i", tau, d2)  # d|p'|/dΘ
        tau_t = (d2 - n1[:, None] * tau) / nn  # dτ̂/dΘ
        n2 = np.einsum("ij,ij->i", tau_t, d2) + np.einsum("ij,ij->i", tau, d3)
        tau_tt = (d3 - n2[:, None] * tau - 2.0 * n1[:, None] * tau_t) / nn  # d²τ̂/dΘ²
        th_dot = sd / nn[:, 0]  # eq. (23)
        th_ddot = (sdd - n1 * th_dot**2) / nn[:, 0]
        if np.any(rest):
            for side in ("start", "end"):
                end = self._ends[side]
                sel = rest & (near_start == (side == "start"))
                if not np.any(sel):
                    continue
                tau[sel] = end["tau"]
                tau_t[sel] = end["tau_rate"]
                tau_tt[sel] = 0.0
                m = self._order + 1  # first non-vanishing time derivative of s at a rest instant
                if m == end["d"]:
                    jerk = np.abs(law.evaluate(t[sel], m))
                    th_dot[sel] = (jerk * math.factorial(end["d"]) / (math.factorial(m) * end["norm_d"])) ** (1.0 / m)
                elif m > end["d"]:
                    th_dot[sel] = 0.0
                else:  # pragma: no cover - the planner's paths have d = 3 <= m
                    th_dot[sel] = np.inf
                th_ddot[sel] = 0.0
        perp2 = d2 - n1[:, None] * tau
        perp2[rest] = 0.0
        pos_dot = tau * sd[:, None]
        pos_ddot = tau * sdd[:, None] + perp2 * (th_dot**2)[:, None]
        # τ̂ in time
        tdot = tau_t * th_dot[:, None]
        tddot = tau_tt * (th_dot**2)[:, None] + tau_t * th_ddot[:, None]
        level = np.hypot(tau[:, 0], tau[:, 1])  # cos θ_d
        pitch = np.arctan2(-tau[:, 2], level)  # eq. (24)
        psi = self.heading(th, tau)  # eq. (25)
        level_dot = (tau[:, 0] * tdot[:, 0] + tau[:, 1] * tdot[:, 1]) / level
        pitch_dot = -tdot[:, 2] / level
        pitch_ddot = -tddot[:, 2] / level + tdot[:, 2] * level_dot / level**2
        psi_dot = (tau[:, 0] * tdot[:, 1] - tau[:, 1] * tdot[:, 0]) / level**2
        psi_ddot = (tau[:, 0] * tddot[:, 1] - tau[:, 1] * tddot[:, 0]) / level**2 - 2.0 * psi_dot * level_dot / level
        N = t.shape[0]
        eta = np.zeros((N, 6))
        eta_dot = np.zeros((N, 6))
        eta_ddot = np.zeros((N, 6))
        eta[:, :3] = p
        eta[:, 4] = pitch
        eta[:, 5] = psi
        eta_dot[:, :3] = pos_dot
        eta_dot[:, 4] = pitch_dot
        eta_dot[:, 5] = psi_dot
        eta_ddot[:, :3] = pos_ddot
        eta_ddot[:, 4] = pitch_ddot
        eta_ddot[:, 5] = psi_ddot
        return eta, eta_dot, eta_ddot, th, rest


# ---------------------------------------------------------------------------------------------
# Mission
# ---------------------------------------------------------------------------------------------


class MissionPlan:
    """A mission as a chain of legs, evaluable at any time.

    Built by :func:`plan_mission`; :meth:`reference` samples it.

    Attributes
    ----------
    legs : tuple of VerticalLeg and PathLeg
        In flight order, each starting when the previous ends.
    waypoints : ndarray, shape (n, 3)
    speeds : ndarray, shape (n,)
    duration : float
        End of the last leg [s].
    leg_times : ndarray, shape (n_legs + 1,)
        Start of every leg and the end of the last [s].
    """

    def __init__(self, legs: list, waypoints: NDArray[np.float64], speeds: NDArray[np.float64]) -> None:
        self.legs = tuple(legs)
        self.waypoints = waypoints
        self.speeds = speeds
        self.leg_times = np.array([leg.t_start for leg in self.legs] + [self.legs[-1].t_end])
        self.leg_times.setflags(write=False)
        self.duration = float(self.leg_times[-1])

    def __repr__(self) -> str:
        kinds = ", ".join(leg.kind for leg in self.legs)
        return f"MissionPlan({len(self.legs)} legs [{kinds}], duration={self.duration:.6g} s)"

    def phase(self, t: ArrayLike) -> NDArray[np.int64]:
        """Leg index at times ``t`` (a junction belongs to the later leg)."""
        ta = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self.leg_times[:-1], ta, side="right") - 1, 0, len(self.legs) - 1)

    def evaluate(self, t: ArrayLike, rest_step: float = 0.1):
        """η_d, η̇_d, η̈_d, path variable and leg index at times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times [s]; before 0 and after :attr:`duration` the start and the
            final rest state are held.
        rest_step : float
            Step [s] of the one-sided difference used for the angle
            accelerations exactly on a rest point of a 3D path.

        Returns
        -------
        eta, eta_dot, eta_ddot : ndarray, shape (N, 6)
        theta : ndarray, shape (N,)
            See :attr:`Reference.theta`.
        phase : ndarray of int, shape (N,)
        """
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        if ta.ndim != 1 or not np.all(np.isfinite(ta)):
            raise PlanningError("t must be a finite 1-D array of times", field="t")
        phase = self.phase(ta)
        N = ta.shape[0]
        eta = np.zeros((N, 6))
        eta_dot = np.zeros((N, 6))
        eta_ddot = np.zeros((N, 6))
        theta = np.full(N, np.nan)
        for i, leg in enumerate(self.legs):
            sel = np.flatnonzero(phase == i)
            if sel.size == 0:
                continue
            e, ed, edd, th = leg.evaluate(ta[sel], rest_step)
            eta[sel] = e
            eta_dot[sel] = ed
            eta_ddot[sel] = edd
            theta[sel] = th
        return eta, eta_dot, eta_ddot, theta, phase

    def reference(self, T: float = 0.1) -> Reference:
        """Sample the mission at t_k = k·T, k = 0 … ⌈duration/T⌉.

        Parameters
        ----------
        T : float
            Sampling period [s], > 0.

        Returns
        -------
        Reference

        Raises
        ------
        PlanningError
            If ``T`` is not a finite positive number.
        """
        period = _positive(T, "T")
        k_end = max(int(math.ceil(self.duration / period - 1e-9)), 0)
        t = period * np.arange(k_end + 1)
        eta, eta_dot, eta_ddot, theta, phase = self.evaluate(t, rest_step=period)
        return Reference(
            T=period,
            t=t,
            eta=eta,
            eta_dot=eta_dot,
            eta_ddot=eta_ddot,
            theta=theta,
            phase=phase.astype(np.int64),
            waypoints=self.waypoints,
            duration=self.duration,
            leg_times=self.leg_times,
            leg_kinds=tuple(leg.kind for leg in self.legs),
        )


def plan_mission(
    waypoints: ArrayLike,
    speeds: ArrayLike,
    *,
    w_max: float = 0.4,
    omega_f: float = DEFAULT_OMEGA_F,
    decel: float = DEFAULT_DECEL,
    start_heading: float = 0.0,
    start_pitch: float = 0.0,
    filter_order: int = DEFAULT_FILTER_ORDER,
    dt: float = DEFAULT_DT,
    turn_rate: float = DEFAULT_TURN_RATE,
    max_turn_angle: float = DEFAULT_MAX_TURN_ANGLE,
    max_pitch: float = DEFAULT_MAX_PITCH,
    parameterisation: str = DEFAULT_PARAMETERISATION,
    max_cruise_turn_rate: float | None = None,
) -> MissionPlan:
    """Split a mission into vertical legs and 3D paths and time them (see the module notes).

    Parameters
    ----------
    waypoints : array_like, shape (n, 3)
        Way-points (x, y, z) [m], NED, n >= 2, no two consecutive ones equal.
    speeds : array_like, shape (n,)
        Surge speed at each way-point [m/s], finite, >= 0 (unused on vertical
        legs; zero marks a stop on a 3D path).
    w_max : float
        Peak heave speed of vertical legs [m/s], > 0.
    omega_f, decel, filter_order, dt
        Speed profile settings, see :class:`~auvtrack.planning.timing.SpeedProfile`.
    start_heading : float
        Heading ψ at the start of the mission [rad].  A vertical first leg
        turns from it; a 3D path as first leg starts at its own limit heading
        (on the branch nearest ``start_heading``).
    start_pitch : float
        Pitch θ at the start [rad], |θ| < π/2 (used by a vertical first leg).
    turn_rate : float
        Peak rate of a turn on the spot at a sharp corner [rad/s], > 0.
    max_turn_angle : float
        Sharpest turn at a way-point of a 3D path taken at speed [rad], in (0, π];
        a sharper one is a stop with a turn on the spot (π: never).
    max_pitch : float
        Steepest pitch of a 3D path [rad], in (0, π/2): a steeper leg is a
        vertical maneuver, a path steeper anywhere is refused.
    parameterisation : str
        Node spacing of the planner's windows, ``"uniform"`` (the paper's),
        ``"centripetal"`` or ``"chord"`` (:class:`~auvtrack.planning.online.OnlinePlanner`).
    max_cruise_turn_rate : float or None
        Fastest turn of the path's direction at speed [rad/s], > 0: the target speed at a
        way-point of a 3D path is capped at max_cruise_turn_rate / κ, κ the path's largest
        curvature on the two segments that meet there (:func:`cruise_speed_caps`), so that
        the reference slows down for a turn it would otherwise take too fast.  None (the
        default): no cap.

    Returns
    -------
    MissionPlan

    Warns
    -----
    PlanningWarning
        Where a 3D path strays from the way-points' polyline by more than the
        shortest leg around it (:func:`~auvtrack.planning.online.polyline_excursion`).

    Raises
    ------
    PlanningError
        On invalid input, naming the way-point index or the field.
    """
    W, u = _checked_mission(waypoints, speeds)
    w = _positive(w_max, "w_max")
    heading0 = _finite(start_heading, "start_heading")
    pitch0 = _finite(start_pitch, "start_pitch")
    rate = _positive(turn_rate, "turn_rate")
    corner_angle = checked_turn_angle(max_turn_angle)
    steepest = checked_max_pitch(max_pitch)
    cruise_rate = checked_cruise_turn_rate(max_cruise_turn_rate)
    if not abs(pitch0) < 0.5 * math.pi:
        raise PlanningError(f"start_pitch must lie in (-pi/2, pi/2) rad, got {start_pitch!r}", field="start_pitch")
    n = W.shape[0]
    diff = np.diff(W, axis=0)
    vertical = (np.abs(diff[:, 0]) < VERTICAL_TOLERANCE) & (np.abs(diff[:, 1]) < VERTICAL_TOLERANCE)
    for i in range(n - 1):
        if short_leg(W[i], W[i + 1]):
            raise short_leg_error(i + 1, W[i + 1], W[i])
    vertical |= [steep_leg(W[i], W[i + 1], steepest) for i in range(n - 1)]  # as the online reference decides
    # leg descriptions: ("vertical", i) or ("path", a, b)
    spec: list[tuple] = []
    i = 0
    while i < n - 1:
        if vertical[i]:
            spec.append(("vertical", i))
            i += 1
        else:
            j = i
            while j < n - 1 and not vertical[j]:
                j += 1
                if j < n - 1 and not vertical[j] and sharp_corner(W[j - 1], W[j], W[j + 1], corner_angle):
                    break
            spec.append(("path", i, j))
            i = j
    paths = {k: plan_path(W[s[1] : s[2] + 1], parameterisation=parameterisation)
             for k, s in enumerate(spec) if s[0] == "path"}
    for k, path in paths.items():
        strays = polyline_excursion(path, first=spec[k][1])
        if strays is not None:
            warnings.warn(strays, PlanningWarning, stacklevel=2)
    arcs = {k: ArcLength(p) for k, p in paths.items()}

    legs: list = []
    t_cur = 0.0
    heading, pitch = heading0, pitch0
    for k, s in enumerate(spec):
        if s[0] == "vertical":
            nxt = next((q for q in range(k + 1, len(spec)) if spec[q][0] == "path"), None)
            if nxt is None:
                heading_end, pitch_end = heading, pitch
            else:
                heading_end, pitch_end = direction_angles(paths[nxt].tangent_direction(paths[nxt].theta_start),
                                                          heading)
            leg = VerticalLeg(s[1], W[s[1]], W[s[1] + 1], t_cur, w, (pitch, pitch_end), (heading, heading_end))
            heading, pitch = heading_end, pitch_end
        else:
            a, b = s[1], s[2]
            if legs and legs[-1].kind == "path":  # a sharp corner at way-point a: turn on the spot
                psi_f, pitch_f = direction_angles(paths[k].tangent_direction(paths[k].theta_start), heading)
                turn = TurnLeg(a, W[a], t_cur, (pitch, pitch_f), (heading, psi_f), rate)
                if turn.duration > 0.0:
                    legs.append(turn)
                    t_cur = turn.t_end
                    heading, pitch = psi_f, pitch_f
            profile = SpeedProfile(
                paths[k],
                cruise_speed_caps(paths[k], u[a : b + 1], cruise_rate),
                t0=t_cur,
                omega_f=omega_f,
                decel=decel,
                dt=dt,
                filter_order=filter_order,
                arc=arcs[k],
                first_index=a,
            )
            leg = PathLeg(paths[k], profile, a, heading, steepest)
            heading, pitch = leg.heading_end, leg.pitch_end
        legs.append(leg)
        t_cur = leg.t_end
    return MissionPlan(legs, W, u)


def mission_reference(
    waypoints: ArrayLike,
    speeds: ArrayLike,
    T: float = 0.1,
    w_max: float = 0.4,
    omega_f: float = DEFAULT_OMEGA_F,
    decel: float = DEFAULT_DECEL,
    start_heading: float = 0.0,
    *,
    start_pitch: float = 0.0,
    filter_order: int = DEFAULT_FILTER_ORDER,
    dt: float | None = None,
    turn_rate: float = DEFAULT_TURN_RATE,
    max_turn_angle: float = DEFAULT_MAX_TURN_ANGLE,
    max_pitch: float = DEFAULT_MAX_PITCH,
    parameterisation: str = DEFAULT_PARAMETERISATION,
    max_cruise_turn_rate: float | None = None,
) -> Reference:
    """Reference η_d(t_k), t_k = k·T, of a mission of way-points and speeds (paper §III, §VI).

    Parameters
    ----------
    waypoints : array_like, shape (n, 3)
        Way-points [m] (NED).
    speeds : array_like, shape (n,)
        Surge speeds at the way-points [m/s] (Table I, row u).
    T : float
        Sampling period [s] (0.1 s in §VI).
    w_max : float
        Peak heave speed of vertical legs [m/s] (0.4 m/s in §VI).
    omega_f : float
        Natural frequency of the speed filter [rad/s].
    decel : float
        Peak braking deceleration [m/s²].
    start_heading : float
        Initial heading ψ_0 [rad] (0 in §VI).
    start_pitch : float
        Initial pitch [rad].
    filter_order : int
        Order of the speed filter (2 … 6, default 3; see
        :mod:`auvtrack.planning.timing`).
    dt : float, optional
        Fine RK4 step of the speed profile [s]; default min(T/10, 0.01 s).
    turn_rate, max_turn_angle : float
        Turns on the spot at sharp corners, see :func:`plan_mission`.
    max_pitch : float
        Steepest pitch of a 3D path [rad], see :func:`plan_mission`.
    parameterisation : str
        Node spacing of the planner, see :func:`plan_mission` (which warns of a path that
        strays from the way-points).
    max_cruise_turn_rate : float or None
        Speed cap at the corners of 3D paths [rad/s], see :func:`plan_mission`.

    Returns
    -------
    Reference
        From t = 0 until the vehicle is at rest at the last way-point (the
        end rounded up to the next sample).

    Raises
    ------
    PlanningError
        On NaN/inf, fewer than 2 way-points, two equal consecutive
        way-points, negative speeds (naming the way-point index), or
        ``T``, ``w_max``, … out of range (naming the field).

    Examples
    --------
    >>> ref = mission_reference(TABLE_I[:, :3], TABLE_I[:, 3])
    >>> ref.leg_kinds, float(ref.leg_times[1])
    (('vertical', 'path'), 93.75)
    """
    period = _positive(T, "T")
    step = min(period / 10.0, DEFAULT_DT) if dt is None else _positive(dt, "dt")
    plan = plan_mission(
        waypoints,
        speeds,
        w_max=w_max,
        omega_f=omega_f,
        decel=decel,
        start_heading=start_heading,
        start_pitch=start_pitch,
        filter_order=filter_order,
        dt=step,
        turn_rate=turn_rate,
        max_turn_angle=max_turn_angle,
        max_pitch=max_pitch,
        parameterisation=parameterisation,
        max_cruise_turn_rate=max_cruise_turn_rate,
    )
    return plan.reference(period)


def paper_reference(T: float = 0.1, **kwargs) -> Reference:
    """The reference of the paper's simulation: Table I, w_max = 0.4 m/s, ψ_0 = 0 (§VI).

    Parameters
    ----------
    T : float
        Sampling period [s].
    **kwargs
        Further keyword arguments of :func:`mission_reference`.
    """
    return mission_reference(TABLE_I[:, :3], TABLE_I[:, 3], T=T, **kwargs)


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------


def checked_turn_angle(value: object) -> float:
    """``max_turn_angle`` as a float in (0, π] [rad], else a PlanningError naming it."""
    a = _finite(value, "max_turn_angle")
    if not 0.0 < a <= math.pi:
        raise PlanningError(f"max_turn_angle must lie in (0, pi] rad (pi: never stop at a corner), got {value!r}", field="max_turn_angle")
    return a


def _checked_mission(waypoints: ArrayLike, speeds: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        W = np.array(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"waypoints must be numbers, shape (n, 3), got {waypoints!r}", field="waypoints") from None
    if W.ndim != 2 or W.shape[1] != 3:
        raise PlanningError(f"waypoints must have shape (n, 3), got {W.shape}", field="waypoints")
    if W.shape[0] < 2:
        raise PlanningError(f"a mission needs at least 2 way-points, got {W.shape[0]}", field="waypoints")
    finite = np.isfinite(W).all(axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise PlanningError(f"way-point {i} must be finite, got {W[i].tolist()!r}", field=f"waypoints[{i}]")
    for i in range(1, len(W)):
        if short_leg(W[i - 1], W[i]):
            raise short_leg_error(i, W[i], W[i - 1])
    try:
        u = np.array(speeds, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"speeds must be numbers, got {speeds!r}", field="speeds") from None
    if u.shape != (W.shape[0],):
        raise PlanningError(f"speeds must have shape ({W.shape[0]},), one per way-point, got {u.shape}", field="speeds")
    bad = np.flatnonzero(~np.isfinite(u) | (u < 0.0))
    if bad.size:
        k = int(bad[0])
        raise PlanningError(f"way-point {k}: speed must be finite and >= 0 m/s, got {float(u[k])!r}", field=f"waypoints[{k}]")
    W.setflags(write=False)
    u.setflags(write=False)
    return W, u
