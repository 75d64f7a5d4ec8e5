"""The online reference: the mission reference of :mod:`.reference`, streamed over the way-points known so far.

The reference law is the one of :func:`~auvtrack.planning.reference.mission_reference`
(paper §III, §VI), computed as far ahead as the controller needs it (rows k, k+1,
k+2 of eq. (30)–(31)) instead of for the whole mission at once:

* **legs** as in :func:`~auvtrack.planning.reference.plan_mission`: a way-point that
  differs from the previous one only in depth starts a vertical leg (§III-A, the
  :class:`~auvtrack.planning.reference.VerticalLeg` itself), every other one extends
  the current 3D path;
* **path**: the provisional path of the :class:`~auvtrack.planning.online.OnlinePlanner`
  (Fig. 2), mirrored segment by segment with one arc-length table each
  (:class:`~auvtrack.planning.timing.SegmentArc`); a new way-point rebuilds only the
  segments the planner changed, and segments the reference has passed are dropped;
* **time law**: the speed profile of :mod:`.timing` (stretches between rest points,
  target speed linear in arc length, the critically damped filter on the fine RK4
  grid, the braking stop), streamed knot by knot by
  :class:`~auvtrack.planning.timing.StretchLaw`;
* **pose**: η_d, η̇_d from p(Θ(s(t))) by eq. (23)–(25), the formulas of
  :class:`~auvtrack.planning.reference.PathLeg`, with its rest-point limits.

So with all way-points known before the first sample, the online reference is the
batch mission reference (to round-off: the arc-length tables are summed per segment).

**Way-points during the mission.**  A new way-point is passed to the planner with
the path variable the reference has already handed out (two samples ahead), so the
planner's late-way-point rule keeps the path's point, tangent and curvature there
(so the reference's position, velocity and acceleration are continuous); the time law keeps
its knots up to the handed-out time and recomputes the rest on the new course.  A
braking stop toward the old end is cut where it is (the filter resumes from its
speed, acceleration and jerk), and a reference at rest resumes from rest.  Where the
reference is at rest and the path leaves in another direction than the current
heading (at the start, or after a full stop), it first turns on the spot with the
rest-to-rest quintic of §III-A (peak rate ``turn_rate``); the batch reference never
needs that turn when its start heading is the path's.  A vertical leg turns the
heading toward the 3D path known when it starts; if later way-points change the
start of that path, the turn on the spot at the bottom makes up the difference.
"""

from __future__ import annotations

import math
import numbers
import warnings
from bisect import bisect_left, bisect_right, insort

import numpy as np
from numba import njit

from auvtrack.compiled import FixedTypes
from auvtrack.errors import ConfigurationError, PlanningError, PlanningWarning, format_value
from auvtrack.planning._checks import short_leg, short_leg_error
from auvtrack.planning.online import (
    DEFAULT_PARAMETERISATION,
    PARAMETERISATIONS,
    WINDOW_BUFFER_SIZE,
    OnlinePlanner,
    announce_planner,
    excursion_message,
    path_checks,
    planner_step,
)
from auvtrack.planning.path import QuinticPath
from auvtrack.planning.quintic import RestToRestQuintic
from auvtrack.planning.reference import (
    CRUISE_CAP_SAMPLES,
    DEFAULT_MAX_PITCH,
    DEFAULT_MAX_TURN_ANGLE,
    DEFAULT_TURN_RATE,
    VERTICAL_TOLERANCE,
    VerticalLeg,
    checked_cruise_turn_rate,
    checked_max_pitch,
    checked_turn_angle,
    direction_angles,
    rest_end_data,
    sharp_corner,
    steep_leg,
    steep_path_message,
    turn_duration,
)
from auvtrack.planning.timing import (
    DEFAULT_DECEL,
    DEFAULT_DT,
    DEFAULT_FILTER_ORDER,
    DEFAULT_OMEGA_F,
    SEGMENT_TABLE_WIDTH,
    HermitePiece,
    StretchLaw,
    braking_factor,
    segment_tables_into,
    segment_theta,
    target_arrays_kernel,
)
from auvtrack.planning.window import MAX_WINDOW_POINTS

__all__ = ["OnlineReference"]

_TWO_PI = 2.0 * math.pi
_REST_RTOL_END = 1e-10  # as reference._REST_RTOL_END: |p'| below this (relative) at the path end counts as rest
_KNOT_WINDOW = 5  # way-points of the course handed to the RK4 kernel: the one passed last and four ahead


# ---------------------------------------------------------------------------------------------
# Pose: eq. (23)-(25), the formulas of reference.PathLeg._kinematics for one sample
# ---------------------------------------------------------------------------------------------


@njit(cache=True, forceinline=True)
def _horner_component(c, j, sigma, derivative):  # pragma: no cover - compiled
    """Component j of the ``derivative``-th derivative of a segment's quintic at local σ, as QuinticPath.evaluate."""
    f5 = 1.0
    for q in range(5 - derivative + 1, 6):
        f5 *= q
    acc = c[5, j] * f5
    for i in range(4, derivative - 1, -1):
        f = 1.0
        for q in range(i - derivative + 1, i + 1):
            f *= q
        acc = acc * sigma + c[i, j] * f
    return acc


@njit(cache=True, forceinline=True)
def _horner_derivative(c, sigma, derivative):  # pragma: no cover - compiled
    """The ``derivative``-th derivative (x, y, z) of a segment's quintic at local σ."""
    return (_horner_component(c, 0, sigma, derivative), _horner_component(c, 1, sigma, derivative),
            _horner_component(c, 2, sigma, derivative))


@njit(cache=True)
def _pose_kernel(c, sigma, sd, sdd, rest, tau_lim, tau_rate, th_dot_rest, eta, rate):  # pragma: no cover
    """η_d (without ψ) and η̇_d at local σ on a segment with coefficients c (6, 3); returns the raw atan2 ψ.

    p and its derivatives by Horner's rule (as QuinticPath.evaluate); τ̂ = p'/|p'|,
    Θ̇ = ṡ/|p'| (eq. 23), ṗ = τ̂ ṡ, θ_d = atan2(−τ̂_z, |τ̂_xy|) (eq. 24),
    ψ_d = atan2(τ̂_y, τ̂_x) (eq. 25) and their rates from dτ̂/dt; where ``rest``, the
    limit direction ``tau_lim``, its Θ-rate ``tau_rate`` and Θ̇ = ``th_dot_rest``.
    """
    d = np.zeros((4, 3))
    for k in range(4):
        d[k, 0], d[k, 1], d[k, 2] = _horner_derivative(c, sigma, k)
    n = math.sqrt(d[1, 0] * d[1, 0] + d[1, 1] * d[1, 1] + d[1, 2] * d[1, 2])
    tau = np.empty(3)
    tau_t = np.empty(3)
    if rest:
        for j in range(3):
            tau[j] = tau_lim[j]
            tau_t[j] = tau_rate[j]
        th_dot = th_dot_rest
    else:
        for j in range(3):
            tau[j] = d[1, j] / n
        n1 = tau[0] * d[2, 0] + tau[1] * d[2, 1] + tau[2] * d[2, 2]
        for j in range(3):
            tau_t[j] = (d[2, j] - n1 * tau[j]) / n
        th_dot = sd / n
    level = math.hypot(tau[0], tau[1])
    tdot0 = tau_t[0] * th_dot
    tdot1 = tau_t[1] * th_dot
    tdot2 = tau_t[2] * th_dot
    for j in range(3):
        eta[j] = d[0, j]
        rate[j] = tau[j] * sd
    eta[3] = 0.0
    eta[4] = math.atan2(-tau[2], level)
    rate[3] = 0.0
    rate[4] = -tdot2 / level
    rate[5] = (tau[0] * tdot1 - tau[1] * tdot0) / (level * level)
    return math.atan2(tau[1], tau[0])


@njit(cache=True)
def _path_speed(c, sigma):  # pragma: no cover - compiled
    """|p'(σ)| on a segment with coefficients c (6, 3), by Horner's rule as QuinticPath.evaluate."""
    acc2 = 0.0
    for j in range(3):
        acc = c[5, j] * 5.0
        for i in range(4, 0, -1):
            acc = acc * sigma + c[i, j] * i
        acc2 += acc * acc
    return math.sqrt(acc2)


# ---------------------------------------------------------------------------------------------
# The provisional path, segment by segment
# ---------------------------------------------------------------------------------------------


class _StretchName:
    """Names a stretch in error messages ("way-points a to b"), formatted only when one is raised."""

    __slots__ = ("first", "a", "b")

    def __init__(self, first: int, a: int, b: int) -> None:
        self.first, self.a, self.b = first, a, b

    def __str__(self) -> str:
        return f"way-points {self.a + self.first} to {self.b + self.first}"


class _PathTail:
    """Arc-length tables of the planner's provisional path, one row per segment (:func:`segment_tables_into`).

    Segment i is the planner's (breaks[i], coeffs[i]) with its table row and offset[i],
    the arc length from the path start to its start.  Segments before ``lo`` have been
    passed by the reference.  A new way-point rebuilds the rows of the segments it
    changed, in the same compiled call as the planner step (:func:`_path_add`).
    """

    def __init__(self, planner: OnlinePlanner) -> None:
        self.planner = planner
        cap = planner._coeffs.shape[0]
        self.tab = np.zeros((cap, SEGMENT_TABLE_WIDTH))
        self.offset = np.zeros(cap + 1)
        self.n = 0           # segments with a table
        self.lo = 0          # first segment not yet passed
        self._hint = 0
        self._buf = np.zeros(3)

    @property
    def breaks(self) -> np.ndarray:
        return self.planner._breaks

    @property
    def coeffs(self) -> np.ndarray:
        return self.planner._coeffs

    @property
    def length(self) -> float:
        """Arc length of the whole path [m]."""
        return float(self.offset[self.n])

    @property
    def theta_end(self) -> float:
        return float(self.planner._breaks[self.n])

    def reserve(self) -> None:
        """As many rows as the planner has room for segments."""
        cap = self.planner._coeffs.shape[0]
        tab = np.zeros((cap, SEGMENT_TABLE_WIDTH))
        tab[: self.n] = self.tab[: self.n]
        offset = np.zeros(cap + 1)
        offset[: self.n + 1] = self.offset[: self.n + 1]
        self.tab, self.offset = tab, offset

    def drop_before(self, index: int) -> None:
        """Segments before ``index`` have been passed by the reference (searches start there)."""
        self.lo = max(self.lo, min(index, self.n))

    def segment_of_s(self, s: float) -> int:
        """Segment containing arc length s (searched from the last one used)."""
        i = min(max(self._hint, self.lo), self.n - 1)
        off = self.offset
        while i < self.n - 1 and off[i + 1] <= s:
            i += 1
        while i > self.lo and off[i] > s:
            i -= 1
        self._hint = i
        return i

    def theta(self, s: float, r: float) -> tuple[int, float]:
        """(segment, Θ) at arc length s from the start and r to the end of the path."""
        i = self.segment_of_s(s)
        off = self.offset
        breaks = self.planner._breaks
        th = segment_theta(breaks, self.planner._coeffs, self.tab, i, s - off[i], r - (off[self.n] - off[i + 1]),
                           self._buf)
        return i, min(max(th, float(breaks[i])), float(breaks[i + 1]))


@njit(cache=True)
def _path_add(points, point, k, breaks, coeffs, win, n_seg, n_win, q, split, theta_r, rows, lu, piv, cp, dchord,
              late, tab, offset, wp, first_changed, n_wp, speed, checks, backup, cruise_rate):  # pragma: no cover
    """A way-point on a 3D leg in one compiled call; (n_seg, n_win) after it.

    The planner step (:func:`~auvtrack.planning.online.planner_step`), the tables of the
    segments it changed, the way-points' arc lengths ``wp[0, j]`` from way-point
    j = ⌈Θ of the first changed segment⌉ on, the new way-point's speed ``wp[2, n_wp − 1]`` and
    the target speeds ``wp[1]`` capped by ``cruise_rate`` (:func:`_cruise_caps_into`);
    ``checks`` gets the changed segments' steepest pitch and their excursion from the
    polyline (:func:`~auvtrack.planning.online.path_checks`); ``backup`` what the planner step
    overwrites (:func:`_backup_into`), for a refused way-point.
    """
    end0 = n_seg + max(n_win - 1, 0)
    _backup_into(backup, win, breaks, coeffs, dchord, n_seg, end0)
    wp[1, n_wp - 1] = speed
    wp[2, n_wp - 1] = speed
    n_seg, n_win = planner_step(points, point, k, breaks, coeffs, win, n_seg, n_win, q, split, theta_r, rows, lu, piv,
                                cp, dchord, late)
    end = n_seg + n_win - 1
    _tables_into(breaks, coeffs, tab, offset, wp, first_changed, end, n_wp, cruise_rate)
    path_checks(breaks, coeffs, points[:n_wp], first_changed, end, _CHECK_SAMPLES, checks)
    return n_seg, n_win


_PATH_ADD = FixedTypes(_path_add)

# backup layout: the window buffer, then up to 8 breaks, 6 segments' coefficients and their dchord
_BACKUP_BREAKS = WINDOW_BUFFER_SIZE
_BACKUP_COEFFS = _BACKUP_BREAKS + 8
_BACKUP_DCHORD = _BACKUP_COEFFS + 6 * 18
_BACKUP_SIZE = _BACKUP_DCHORD + 6


@njit(cache=True)
def _backup_into(backup, win, breaks, coeffs, dchord, n_seg, end):  # pragma: no cover - compiled
    """Copy the planner's window (buffer, breaks n_seg … end, segments n_seg … end − 1) into ``backup``."""
    for i in range(win.shape[0]):
        backup[i] = win[i]
    for i in range(end + 1 - n_seg):
        backup[_BACKUP_BREAKS + i] = breaks[n_seg + i]
    for i in range(end - n_seg):
        dchord_i = dchord[n_seg + i]
        backup[_BACKUP_DCHORD + i] = dchord_i
        for r in range(6):
            for j in range(3):
                backup[_BACKUP_COEFFS + 18 * i + 3 * r + j] = coeffs[n_seg + i, r, j]


@njit(cache=True)
def _tables_into(breaks, coeffs, tab, offset, wp, first_changed, end, n_wp, cruise_rate):  # pragma: no cover
    """The tables of segments first_changed … end − 1, the arc lengths ``wp[0, k]`` of the way-points
    from ⌈Θ of segment first_changed⌉ to n_wp − 1, and the target speeds ``wp[1]`` of those within
    a segment of it (:func:`_cruise_caps_into`)."""
    wp_s = wp[0]
    segment_tables_into(breaks, coeffs, tab, offset, first_changed, end)
    j = first_changed
    for k in range(max(int(math.ceil(breaks[first_changed])), 1), n_wp):
        while j < end and breaks[j + 1] <= k:  # the last segment starting at or before Θ = k
            j += 1
        wp_s[k] = offset[j]
    wp_s[n_wp - 1] = offset[end]
    _cruise_caps_into(breaks, coeffs, wp, int(math.ceil(breaks[first_changed] - 1.0)), n_wp, end, cruise_rate)


@njit(cache=True)
def _cruise_caps_into(breaks, coeffs, wp, k_from, n_wp, end, max_rate):  # pragma: no cover - compiled
    """wp[1, k] = min(wp[2, k], max_rate / κ_k) for the way-points k_from … n_wp − 1 of a leg's path.

    As :func:`~auvtrack.planning.reference.cruise_speed_caps`: κ_k the largest curvature
    |p' × p''| / |p'|³ at Θ = k + i / CRUISE_CAP_SAMPLES, |i| <= CRUISE_CAP_SAMPLES, within
    [½, Θ_end − ½] (way-point k at Θ = k), p' and p'' by Horner's rule as
    QuinticPath.evaluate; the first and the last way-point get their requested speed.
    """
    theta_end = float(n_wp - 1)
    for k in range(max(k_from, 0), n_wp):
        wp[1, k] = wp[2, k]
        if k == 0 or k == n_wp - 1 or math.isinf(max_rate):
            continue
        kappa = 0.0
        seg = 0
        for i in range(-CRUISE_CAP_SAMPLES, CRUISE_CAP_SAMPLES + 1):
            th = k + i / CRUISE_CAP_SAMPLES
            if th < 0.5 or th > theta_end - 0.5:
                continue
            while seg < end - 1 and breaks[seg + 1] <= th:
                seg += 1
            while seg > 0 and breaks[seg] > th:
                seg -= 1
            sigma = th - breaks[seg]
            c = coeffs[seg]
            d1x, d1y, d1z = _horner_derivative(c, sigma, 1)
            d2x, d2y, d2z = _horner_derivative(c, sigma, 2)
            cx, cy, cz = d1y * d2z - d1z * d2y, d1z * d2x - d1x * d2z, d1x * d2y - d1y * d2x
            n1 = math.sqrt(d1x * d1x + d1y * d1y + d1z * d1z)
            kap = math.sqrt(cx * cx + cy * cy + cz * cz) / (n1 * n1 * n1)
            if kap > kappa:
                kappa = kap
        if kappa > 0.0:
            wp[1, k] = min(wp[2, k], max_rate / kappa)



_CHECK_SAMPLES = 32  # samples of each changed segment where the path's pitch and excursion are checked


@njit(cache=True)
def _course_arrays(wp, a, b, s_base, s_now):  # pragma: no cover - compiled
    """The course of the stretch from way-point a to the rest way-point b as its time law takes it.

    ``wp`` rows: the way-points' arc lengths [m] and speeds [m/s]; ``s_base`` the arc
    length where the stretch starts, ``s_now`` how far its law has come [m].  Returns
    (lo, knots, targets, slopes, length): the way-points lo … lo + _KNOT_WINDOW − 1 from
    the last one passed (:func:`~auvtrack.planning.timing.target_arrays`), a stop's zero
    speed replaced by its neighbour's on the stretch's ends, the length from the start.
    """
    wp_s = wp[0]
    lo = a + np.searchsorted(wp_s[a : b + 1], s_base + s_now, side="right") - 1
    lo = min(max(lo, a), b - 1)
    hi = min(b, lo + _KNOT_WINDOW - 1)
    s_knots = wp_s[lo : hi + 1] - s_base
    if lo == a:
        s_knots[0] = 0.0
    tgt = wp[1, lo : hi + 1].copy()
    if lo == a and tgt[0] == 0.0:
        tgt[0] = wp[1, a + 1]
    if hi == b and tgt[-1] == 0.0:
        tgt[-1] = wp[1, b - 1]
    length = wp_s[b] - s_base
    sk, uk, slopes = target_arrays_kernel(s_knots, tgt, length)
    return lo, sk, uk, slopes, length


# ---------------------------------------------------------------------------------------------
# Legs
# ---------------------------------------------------------------------------------------------


class _VerticalStream:
    """A vertical leg (§III-A), fixed when it starts: :class:`VerticalLeg` with the next path's start heading."""

    kind = "vertical"

    def __init__(self, ref: OnlineReference, first: int, start, end) -> None:
        self.ref = ref
        self.first = first
        self.start = np.array(start, dtype=float)
        self.end = np.array(end, dtype=float)
        self.leg: VerticalLeg | None = None
        self.t_start: float | None = None

    @property
    def t_end(self) -> float:
        return math.inf if self.leg is None else self.leg.t_end

    def ended_by(self, t: float) -> bool:
        return t >= self.t_end

    def begin(self, t_start: float, heading: float, pitch: float, nxt) -> None:
        heading_end, pitch_end = heading, pitch
        if nxt is not None and nxt.planner.n_waypoints >= 2:
            heading_end, pitch_end = direction_angles(nxt.start_direction(), heading)
        self.t_start = t_start
        self.leg = VerticalLeg(self.first, self.start, self.end, t_start, self.ref.w_max,
                               (pitch, pitch_end), (heading, heading_end))

    def pose(self, t: float, psi_prev: float, eta: np.ndarray, rate: np.ndarray) -> float:
        e, ed, _, _ = self.leg.evaluate(np.array([min(max(t, self.leg.t_start), self.leg.t_end)]))
        eta[:] = e[0]
        rate[:] = ed[0] if self.leg.t_start <= t <= self.leg.t_end else 0.0
        return float(eta[5])

    def end_state(self) -> tuple[float, float]:
        return self.leg.heading_end, self.leg.pitch_end


class _PathStream:
    """A 3D path leg (§III-B, §VI), planned and timed as its way-points arrive."""

    kind = "path"

    def __init__(self, ref: OnlineReference, first: int, start, speed: float) -> None:
        self.ref = ref
        self.first = first
        self.planner = OnlinePlanner(parameterisation=ref.parameterisation)
        self.planner.add_waypoint(start)
        self.tail = _PathTail(self.planner)
        self.speeds = [float(speed)]
        self.stops = [0]                    # way-points with speed 0 (the first one always starts from rest)
        # way-point k of the leg: arc length from its start [m], target speed (capped at the corners,
        # :func:`_cruise_caps_into`) and requested speed [m/s]
        self._wp = np.zeros((3, 64))
        self._wp[1, 0] = self._wp[2, 0] = speed
        self.wp_s = self._wp[0]
        self._checks = np.zeros(6)          # what _path_add found on the changed segments (pitch, excursion)
        self._backup = np.zeros(_BACKUP_SIZE)  # the planner's window before the last step (_path_add)
        self.closed = False                 # a vertical leg follows: no more way-points
        self.t_start: float | None = None
        self.t_law: float | None = None     # when the time law starts (after a turn on the spot)
        self._turns: list[tuple] = []       # (t0, ψ0, Δψ, θ0, Δθ, duration) of the turns before the law (a
                                            # way-point arriving during one may add another)
        self.rest_turns: list[tuple] = []   # turns on the spot at a corner where the path rests (see _rest_turn)
        self._departures: dict = {}         # limit data leaving an interior rest point, by segment
        self.stretches: list[list] = []     # [StretchLaw, a, b, s_base]
        self._pieces: dict = {}             # Hermite pieces of the time law in use, by (generation, law, knots)
        self._generation = 0
        self._ends: dict = {}
        self._start_point = np.array(start, dtype=float)
        self._resume_at = -math.inf         # a stretch may not start before rows already handed out

    # -- geometry --------------------------------------------------------------------------
    def add(self, point: np.ndarray, speed: float, theta_now: float | None, t_keep: float) -> None:
        """Way-point ``point`` with its speed; the reference has handed out Θ = ``theta_now`` and rows up to
        ``t_keep`` [s], which stay as they were (the time law is rewound there and recomputed on the new course).

        One compiled call (:func:`_path_add`) does the planner step, the tables of the
        segments it changed and the way-points' arc lengths; the stretch's law gets its new
        course when it is next extended (:meth:`_extend`), as when it passes a way-point.
        """
        planner, tail = self.planner, self.tail
        first_changed = planner._n_seg
        late = theta_now is not None and theta_now > planner.provisional_from
        if not late and planner._n_win == MAX_WINDOW_POINTS:
            # the normal step with a full window: its first segment is committed unchanged, so
            # its table is kept
            first_changed += 1
        n_wp = len(self.speeds) + 1
        theta_rest = planner.theta_end
        saved = self._saved()
        args = planner.prepare_step(point, theta_now, late)
        if planner._coeffs.shape[0] > tail.tab.shape[0]:
            tail.reserve()
        if n_wp > self._wp.shape[1]:
            self._wp = np.concatenate([self._wp, np.zeros_like(self._wp)], axis=1)
            self.wp_s = self._wp[0]
        checks = self._checks
        n_seg, n_win = _PATH_ADD(*args, late, tail.tab, tail.offset, self._wp, first_changed, n_wp, speed, checks,
                                 self._backup, self.ref.max_cruise_turn_rate)
        planner._n_seg, planner._n_win = n_seg, n_win
        tail.n = n_seg + n_win - 1
        pitch, seg = checks[0], int(checks[1])
        if abs(pitch) > self.ref.max_pitch:
            self._restore(saved, first_changed)
            i = self.first + min(int(planner._breaks[seg]), n_wp - 2)
            raise PlanningError(steep_path_message(self.first, i, pitch, self.ref.max_pitch), field=f"waypoints[{i}]")
        ratio, seg, dist, bound = checks[2], int(checks[3]), checks[4], checks[5]
        if ratio > 1.0:
            warnings.warn(excursion_message(self.first, int(planner._breaks[seg]), dist, bound), PlanningWarning,
                          stacklevel=3)
        self.speeds.append(speed)
        if speed == 0.0:
            self.stops.append(n_wp - 1)
        old_end = n_wp - 2
        if (late and old_end > 0 and self.speeds[old_end] != 0.0 and not self._at_rest_by(t_keep)
                and self._rest_node(theta_rest) is not None):
            # the reference was in its last metres before the old end, so the replan started at that
            # end, where the new path rests (p' = 0) and may leave in another direction: the
            # reference finishes its stop there and turns on the spot (law_at), as if the way-point
            # had arrived at rest, instead of passing through the rest point at speed
            self.speeds[old_end] = 0.0         # a stop (its target speed stays, as a last way-point's)
            insort(self.stops, old_end)
        resume = self._rewind(t_keep)
        if tail._hint > first_changed:
            tail._hint = max(first_changed - 1, tail.lo)
        self._departures.clear()
        if resume is not None:  # at rest at the old end: turn on the spot if the path now leaves it at a corner
            resume.rewind(self._rest_turn(theta_rest, t_keep))
        self._ends.pop("end", None)
        if first_changed == 0:
            self._ends.pop("start", None)
            self._turn_again(t_keep)

    def _saved(self) -> tuple:
        """The planner's counters before a step; its arrays are backed up by :func:`_path_add`."""
        pl = self.planner
        return pl._n, pl._n_seg, pl._n_win, pl._unit_window, self.tail.n

    def _restore(self, saved: tuple, first_changed: int) -> None:
        """Undo a planner step (a refused way-point): the path, its tables and arc lengths as they were."""
        pl, tail = self.planner, self.tail
        pl._n, n_seg, pl._n_win, pl._unit_window, tail.n = saved
        pl._n_seg = n_seg
        end = n_seg + max(pl._n_win - 1, 0)
        b = self._backup
        pl._win[:] = b[: pl._win.shape[0]]
        pl._breaks[n_seg : end + 1] = b[_BACKUP_BREAKS : _BACKUP_BREAKS + end + 1 - n_seg]
        pl._coeffs[n_seg:end] = b[_BACKUP_COEFFS : _BACKUP_COEFFS + 18 * (end - n_seg)].reshape((end - n_seg, 6, 3))
        pl._dchord[n_seg:end] = b[_BACKUP_DCHORD : _BACKUP_DCHORD + end - n_seg]
        if first_changed < tail.n:
            _tables_into(pl._breaks, pl._coeffs, tail.tab, tail.offset, self._wp, first_changed, tail.n,
                         len(self.speeds), self.ref.max_cruise_turn_rate)
        last = len(self.speeds) - 1
        self._wp[1, last] = self._wp[2, last]  # the last way-point again: its requested speed, uncapped

    def _rewind(self, t_keep: float):
        """The course is about to change: keep the time law up to t_keep and mark its course for recomputation.

        Returns the law if it rests at its end by t_keep: it is rewound once the new path is
        known (:meth:`add`), from when a turn on the spot there ends."""
        if not self.stretches:
            return None
        self._resume_at = t_keep
        while len(self.stretches) > 1 and self.stretches[-1][0].t0 > t_keep:
            self.stretches.pop()
        entry = self.stretches[-1]
        law, a, b = entry[0], entry[1], entry[2]
        if law.complete and law.t[-1] <= t_keep and b < len(self.speeds) - 1 and self.speeds[b] == 0.0:
            return None  # at rest at a stop: the next stretch starts from there (law_at)
        entry[2] = self._stretch_end(a)
        at_rest = law.complete and law.t[-1] <= t_keep
        if not at_rest:
            law.rewind(t_keep)
        law.label = _StretchName(self.first, a, entry[2])
        entry[4] = -1  # the course: recomputed when the law is next extended
        self._generation += 1  # the pieces cached before depend on the old course and path length
        return law if at_rest else None

    def _rest_turn(self, theta: float, t0: float) -> float:
        """A turn on the spot from t0 where the path rests at Θ = ``theta`` (p' = 0) with a corner; when it ends.

        A way-point that arrives while the reference rests at the end of the path starts the
        new window there from p' = p'' = 0 (the planner's late-way-point rule), so the path
        may leave that point in another direction than it arrived.  The heading and pitch
        then turn from the arrival direction to the departure direction with the
        rest-to-rest quintic of §III-A (peak rate ``turn_rate``), the position held, before
        the time law resumes.
        """
        tail = self.tail
        j = self._rest_node(theta)
        if j is None:
            return t0                         # not a break inside the path, or the path passes through it
        arrival = self._segment_rest_data(j - 1, end=True)["tau"]
        departure = self._departure(j)["tau"]
        (psi_a, th_a), (psi_d, th_d) = direction_angles(arrival), direction_angles(departure)
        dpsi = (psi_d - psi_a + math.pi) % _TWO_PI - math.pi
        if abs(dpsi) <= 1e-9 and abs(th_d - th_a) <= 1e-9:
            return t0
        dur = max(turn_duration(dpsi, th_d - th_a, self.ref.turn_rate), self.ref.T)
        point = tail.coeffs[j][0].copy()      # p at the start of segment j (power basis: the constant term)
        self.rest_turns.append((t0, dur, psi_a, dpsi, th_a, th_d - th_a, point, theta))
        return t0 + dur

    def _rest_node(self, theta: float) -> int | None:
        """The segment j that starts at the break Θ = ``theta`` inside the path where the path rests (p' = 0), or None."""
        tail = self.tail
        j = bisect_left(tail.breaks, theta - 1e-12, tail.lo, tail.n + 1)
        if not (0 < j < tail.n) or abs(float(tail.breaks[j]) - theta) > 1e-12:
            return None
        span = tail.theta_end - float(tail.breaks[0])
        if _path_speed(tail.coeffs[j], 0.0) > _REST_RTOL_END * tail.length / span:
            return None
        return j

    def _at_rest_by(self, t: float) -> bool:
        """Whether the time law has come to rest at the end of its last stretch by t [s]."""
        for entry in reversed(self.stretches):
            if entry[0].t0 <= t:
                law = entry[0]
                return law.complete and law.t[-1] <= t
        return False

    def _segment_rest_data(self, j: int, end: bool) -> dict:
        """:func:`rest_end_data` of segment j alone, at its end or its start."""
        b0, b1 = float(self.tail.breaks[j]), float(self.tail.breaks[j + 1])
        path = QuinticPath([b0, b1], self.tail.coeffs[j : j + 1].copy(), np.zeros((0, 3)))
        return rest_end_data(path, b1 if end else b0)

    def _departure(self, j: int) -> dict:
        """Limit data where segment j leaves an interior rest point (cached until the path changes)."""
        if j not in self._departures:
            self._departures[j] = self._segment_rest_data(j, end=False)
        return self._departures[j]

    def start_direction(self) -> np.ndarray:
        return self._end_data("start")["tau"]

    def _end_data(self, side: str) -> dict:
        if side not in self._ends:
            start = side == "start"
            self._ends[side] = self._segment_rest_data(0 if start else self.tail.n - 1, end=not start)
        return self._ends[side]

    # -- time law --------------------------------------------------------------------------
    def _stretch_end(self, a: int) -> int:
        """The rest way-point that ends the stretch starting at way-point a."""
        j = bisect_right(self.stops, a)
        return self.stops[j] if j < len(self.stops) else len(self.speeds) - 1

    def _new_stretch(self, a: int, t0: float) -> None:
        ref = self.ref
        law = StretchLaw(t0, ref._gains, ref._kbrake, ref.dt, _StretchName(self.first, a, self._stretch_end(a)))
        self.stretches.append([law, a, self._stretch_end(a), self.wp_s[a], a])
        self._course(self.stretches[-1])

    def _course(self, entry) -> None:
        """Hand the stretch's law the course ahead of where it is (:func:`_course_arrays`)."""
        law, a, b, s_base, _ = entry
        lo, sk, uk, slopes, length = _course_arrays(self._wp, a, b, s_base, law.y[-1][0])
        law.set_target_arrays(sk, uk, slopes, length)
        entry[4] = lo

    def _extend(self, entry, t: float) -> None:
        law = entry[0]
        while law.t[-1] <= t and not law.complete:
            if entry[4] < 0 or (entry[4] < entry[2] - 1 and law.y[-1][0] + entry[3] >= self.wp_s[entry[4] + 1]):
                self._course(entry)
            law.extend()

    def law_at(self, t: float):
        """(stretch entry, knot index) of the piece containing t, extending the law as needed; None past the end."""
        while True:
            entry = self.stretches[-1]
            law, a, b, _ = entry[:4]
            self._extend(entry, t)
            if not law.complete or t < law.t[-1]:
                break
            if b < len(self.speeds) - 1:   # an interior stop: the next stretch starts there (after a turn)
                t0 = max(law.t[-1], self._resume_at)
                self._new_stretch(b, self._rest_turn(float(b), t0))
                continue
            return None
        for entry in reversed(self.stretches):
            if t >= entry[0].t0:
                j = max(bisect_right(entry[0].t, t) - 1, 0)
                return entry, j
        return self.stretches[0], 0

    def forget_before(self, t: float) -> None:
        """Forget the time law before t [s] (rows before t are never asked for again)."""
        for entry in reversed(self.stretches):
            if entry[0].t0 <= t:
                entry[0].forget_before(t)
                return

    def ended_by(self, t: float) -> bool:
        """Whether the leg is over at time t (at rest at its last way-point)."""
        return self.t_law is not None and t >= self.t_law and self.law_at(t) is None

    @property
    def t_end(self) -> float:
        """End of the leg [s] (call once :meth:`ended_by` is true)."""
        return self.stretches[-1][0].t[-1]

    # -- pose --------------------------------------------------------------------------------
    def pose(self, t: float, psi_prev: float, eta: np.ndarray, rate: np.ndarray) -> tuple[float, float]:
        """η_d and η̇_d at time t; returns (ψ_d, Θ)."""
        if self._turns and t < self.t_law:
            return self._turn_pose(t, eta, rate), 0.0
        tail = self.tail
        L = tail.length
        where = self.law_at(t) if self.t_law is not None and t >= self.t_law else None  # may start a rest turn
        if self.rest_turns and self.rest_turns[-1][0] <= t < self.rest_turns[-1][0] + self.rest_turns[-1][1]:
            return self._rest_turn_pose(t, psi_prev, eta, rate)
        if where is None:
            at_end = self.t_law is not None and t >= self.t_law
            s, r, sd, sdd, held = (L, 0.0, 0.0, 0.0, True) if at_end else (0.0, L, 0.0, 0.0, True)
        else:
            entry, j = where
            law, s_base = entry[0], entry[3]
            if j >= len(law.t) - 1:
                j = len(law.t) - 2
            key = (self._generation, id(law), law.t[j], law.t[j + 1])
            piece = self._pieces.get(key)
            if piece is None:
                ya = law.y[j].copy()
                yb = law.y[j + 1].copy()
                ya[0] += s_base
                yb[0] = self.wp_s[entry[2]] if (law.complete and j + 1 == len(law.t) - 1) else yb[0] + s_base
                bases = np.array([-(L - ya[0]), -(L - yb[0])])
                if len(self._pieces) > 8:
                    self._pieces.clear()
                piece = self._pieces[key] = (HermitePiece(law.t[j], ya, law.t[j + 1], yb), bases)
            hp, bases = piece
            s = hp.value(t, 0)
            r = -hp.value(t, 0, bases)
            sd = hp.value(t, 1)
            sdd = hp.value(t, 2)
            held = t < law.t0
            s = min(max(s, 0.0), L)
            r = min(max(r, 0.0), L)
        i, th = tail.theta(s, r)
        c = tail.coeffs[i]
        sigma = th - tail.breaks[i]
        span = tail.theta_end - tail.breaks[0]
        n = _path_speed(c, sigma)
        near_start = th - tail.breaks[0] < tail.theta_end - th
        tol = _REST_RTOL_END * L / span
        rest = n <= (0.0 if near_start else tol)
        interior = i > 0 and sigma <= 1e-12 * span and n <= tol  # leaving a rest point inside the path
        rest = rest or interior
        tau_lim = tau_rate = np.zeros(3)
        th_dot_rest = 0.0
        if rest:
            end = self._departure(i) if interior else self._end_data("start" if near_start else "end")
            tau_lim, tau_rate = end["tau"], end["tau_rate"]
            m = self.ref.filter_order + 1
            if m == end["d"] and where is not None:
                jerk = abs(hp.value(t, m))
                th_dot_rest = (jerk * math.factorial(end["d"]) / (math.factorial(m) * end["norm_d"])) ** (1.0 / m)
        raw = _pose_kernel(c, sigma, sd, sdd, rest, np.asarray(tau_lim, dtype=float),
                           np.asarray(tau_rate, dtype=float), th_dot_rest, eta, rate)
        psi = raw + _TWO_PI * round((psi_prev - raw) / _TWO_PI)
        eta[5] = psi
        if held:
            rate[:] = 0.0
        return psi, th

    def _rest_turn_pose(self, t: float, psi_prev: float, eta: np.ndarray, rate: np.ndarray) -> tuple[float, float]:
        t0, dur, psi_a, dpsi, th_a, dth, point, theta = self.rest_turns[-1]
        psi = _spot_turn_pose(t, t0, dur, psi_a, dpsi, th_a, dth, point, eta, rate)
        psi += _TWO_PI * round((psi_prev - psi) / _TWO_PI)
        eta[5] = psi
        return psi, theta

    def start_turn(self, t0: float, psi0: float, dpsi: float, th0: float, dth: float, dur: float) -> None:
        """Turn on the spot from t0 by Δψ, Δθ in ``dur`` s before the time law starts (after the turns so far)."""
        self._turns.append((t0, psi0, dpsi, th0, dth, dur))
        self.t_law = t0 + dur

    def _turn_again(self, t_keep: float) -> None:
        """A way-point arrived before the time law started (during the turn on the spot toward the
        path): if the path now leaves in another direction, turn on from where the turn ends."""
        if not self._turns or self.t_law is None or t_keep >= self.t_law:
            return
        t0, psi0, dpsi, th0, dth, dur = self._turns[-1]
        psi_a = psi0 + dpsi
        psi_f, pitch_f = direction_angles(self.start_direction(), psi_a)
        d_psi = psi_f - psi_a if abs(psi_f - psi_a) > 1e-9 else 0.0
        d_th = pitch_f - (th0 + dth) if abs(pitch_f - (th0 + dth)) > 1e-9 else 0.0
        if d_psi == 0.0 and d_th == 0.0:
            return
        self.start_turn(self.t_law, psi_a, d_psi, th0 + dth, d_th, max(turn_duration(d_psi, d_th, self.ref.turn_rate),
                                                                        self.ref.T))
        self.stretches.clear()   # the law has not started: it starts after the new turn
        self._pieces.clear()
        self._new_stretch(0, self.t_law)

    def _turn_pose(self, t: float, eta: np.ndarray, rate: np.ndarray) -> float:
        turn = self._turns[-1]
        for turn in self._turns:
            if t < turn[0] + turn[5]:
                break
        t0, psi0, dpsi, th0, dth, dur = turn
        return _spot_turn_pose(t, t0, dur, psi0, dpsi, th0, dth, self._start_point, eta, rate)


def _spot_turn_pose(t: float, t0: float, dur: float, psi0: float, dpsi: float, th0: float, dth: float, point,
                    eta: np.ndarray, rate: np.ndarray) -> float:
    """η_d, η̇_d of a turn on the spot at ``point``: ψ, θ from (ψ0, θ0) by (Δψ, Δθ) on the rest-to-rest
    quintic of §III-A over [t0, t0 + dur]; returns ψ_d."""
    q = RestToRestQuintic(t0, dur, 0.0, 1.0)
    f, fd = float(q.evaluate(t)), float(q.evaluate(t, derivative=1))
    eta[:3] = point
    eta[3] = 0.0
    eta[4] = th0 + dth * f
    eta[5] = psi0 + dpsi * f
    rate[:] = 0.0
    rate[4] = dth * fd
    rate[5] = dpsi * fd
    return float(eta[5])


# ---------------------------------------------------------------------------------------------
# The reference
# ---------------------------------------------------------------------------------------------


class OnlineReference:
    """Real-time reference over the way-points known so far: the mission reference, streamed.

    Parameters
    ----------
    T : float
        Controller period [s].
    start : array_like (3,)
        Where the vehicle starts, at rest: way-point 0 [m].
    start_heading : float
        Heading ψ_d [rad] at the start (``start_heading`` of
        :func:`~auvtrack.planning.reference.mission_reference`).
    start_pitch : float
        Pitch θ_d [rad] at the start, |θ| < π/2.
    speed : float
        Surge speed [m/s] of a way-point added without one.
    omega_f, decel, filter_order, dt
        Speed-profile settings of :class:`~auvtrack.planning.timing.SpeedProfile`
        (``dt`` default min(T/10, 0.01 s), as :func:`mission_reference`).
    w_max : float
        Peak heave speed of vertical legs [m/s].
    turn_rate : float
        Peak yaw (and pitch) rate of a turn on the spot [rad/s].
    max_turn_angle : float
        Sharpest turn [rad] at a way-point of a 3D path taken at speed, in (0, π]:
        at a sharper one the path ends at rest, the reference turns on the spot and a
        new path starts from rest (as :func:`~auvtrack.planning.reference.plan_mission`).
    max_cruise_turn_rate : float or None
        Fastest turn of the path's direction at speed [rad/s]: the target speed at a
        way-point is capped at max_cruise_turn_rate / κ, κ the path's largest curvature
        on the two segments that meet there (as :func:`~auvtrack.planning.reference.plan_mission`;
        recomputed as the path changes).  None (the default): no cap.
    start_speed : float
        The target surge speed [m/s] at the start (Table I's u of way-point 0, 0 in §VI).  The
        reference starts at rest whatever it is: it is the target toward which the speed rises
        on the first leg (a reference rebuilt mid-leg takes the leg's).

    Raises
    ------
    ConfigurationError
        For a setting that is not a finite number in its range (naming it).
    """

    def __init__(self, T: float, start, *, start_heading: float = 0.0, start_pitch: float = 0.0,
                 speed: float = 1.0, omega_f: float = DEFAULT_OMEGA_F, decel: float = DEFAULT_DECEL,
                 filter_order: int = DEFAULT_FILTER_ORDER, dt: float | None = None, w_max: float = 0.4,
                 turn_rate: float = DEFAULT_TURN_RATE, max_turn_angle: float = DEFAULT_MAX_TURN_ANGLE,
                 max_pitch: float = DEFAULT_MAX_PITCH,
                 parameterisation: str = DEFAULT_PARAMETERISATION, max_cruise_turn_rate: float | None = None,
                 start_speed: float = 0.0):
        if _speed_value(start_speed) is None:
            raise ConfigurationError(f"start_speed = {format_value(start_speed)}; allowed: a finite number >= 0 [m/s]",
                                     field="start_speed")
        for name, value in (("T", T), ("speed", speed), ("omega_f", omega_f), ("decel", decel),
                            ("w_max", w_max), ("turn_rate", turn_rate)) + ((("dt", dt),) if dt is not None else ()):
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} = {format_value(value)}; allowed: a finite number > 0", field=name)
        for name, value in (("start_heading", start_heading), ("start_pitch", start_pitch)):
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigurationError(f"{name} = {format_value(value)}; allowed: a finite number [rad]", field=name)
        if not abs(start_pitch) < 0.5 * math.pi:
            raise ConfigurationError(f"start_pitch = {start_pitch!r}; allowed: |start_pitch| < pi/2 rad", field="start_pitch")
        if isinstance(filter_order, bool) or not isinstance(filter_order, int) or not 2 <= filter_order <= 6:
            raise ConfigurationError(f"filter_order = {filter_order!r}; allowed: an integer in 2..6", field="filter_order")
        try:
            self.max_turn_angle = checked_turn_angle(max_turn_angle)
        except PlanningError as err:
            raise ConfigurationError(f"max_turn_angle = {max_turn_angle!r}; allowed: a number in (0, pi] rad", field="max_turn_angle") from err
        if parameterisation not in PARAMETERISATIONS:
            raise ConfigurationError(f"parameterisation = {parameterisation!r}; allowed: "
                                     f"{', '.join(PARAMETERISATIONS)}", field="parameterisation")
        self.parameterisation = parameterisation
        try:
            self.max_pitch = checked_max_pitch(max_pitch)
        except PlanningError as err:
            raise ConfigurationError(f"max_pitch = {max_pitch!r}; allowed: a number in (0, pi/2) rad", field="max_pitch") from err
        try:
            self.max_cruise_turn_rate = checked_cruise_turn_rate(max_cruise_turn_rate)
        except PlanningError as err:
            raise ConfigurationError(f"max_cruise_turn_rate = {max_cruise_turn_rate!r}; allowed: a number > 0 "
                                     "[rad/s], or None (no cap)", field="max_cruise_turn_rate") from err
        p0 = np.asarray(start, dtype=float)
        if p0.shape != (3,) or not np.all(np.isfinite(p0)):
            raise ConfigurationError(f"start = {start!r}; allowed: 3 finite numbers (x, y, z) [m]", field="start")
        self.T = float(T)
        self.default_speed = float(speed)
        self.omega_f = float(omega_f)
        self.decel = float(decel)
        self.filter_order = int(filter_order)
        self.dt = min(self.T / 10.0, DEFAULT_DT) if dt is None else float(dt)
        self.w_max = float(w_max)
        self.turn_rate = float(turn_rate)
        n = self.filter_order
        self._gains = np.array([math.comb(n, k) * self.omega_f ** (n - k) for k in range(n)], dtype=float)
        self._kbrake = braking_factor(n) / (2.0 * self.decel)
        self._points = [p0.copy()]
        self._last = tuple(p0.tolist())   # the last way-point, as floats
        self._speeds = [float(start_speed)]
        self._legs: list = []
        self._leg = 0                     # index of the leg of sample k
        self._heading0 = float(start_heading)
        self._pitch0 = float(start_pitch)
        self.k = 0                        # sample index
        self.t = 0.0                      # time of sample k, k·T [s]
        self._psi = float(start_heading)  # ψ_d of the last row handed out before sample k
        self._rows: list = []             # cached (t, eta, rate, psi, leg, theta) of rows k, k+1, k+2
        self._t_handed = -math.inf
        self._theta_handed = 0.0
        self._z_handed = float(p0[2])
        self._leg_handed = -1

    # -- way-points ------------------------------------------------------------------------
    def add_waypoint(self, point, speed: float | None = None) -> None:
        """Add way-point n (x, y, z) [m] with its surge speed [m/s] (Table I, row u; 0 makes it a stop).

        The speed belongs to the way-point: the target speed there, interpolated linearly in
        arc length between way-points (as :mod:`.timing`); the last known way-point is a stop
        until a later one arrives.

        A way-point that differs from the previous one only in depth adds a
        vertical leg (§III-A); any other extends the 3D path.

        Raises
        ------
        PlanningError
            For a point that is not 3 finite numbers or equals the previous one, or a
            speed that is not a finite number >= 0 (or 0 where the vehicle could then
            never move).  The reference is unchanged then.
        """
        announce_planner()
        index = len(self._points)
        xyz, v = self.screen(point, speed, self._last, index)
        last = self._last
        p = np.array(xyz)
        vertical = ((abs(xyz[0] - last[0]) < VERTICAL_TOLERANCE and abs(xyz[1] - last[1]) < VERTICAL_TOLERANCE)
                    or steep_leg(last, xyz, self.max_pitch))
        last = self._points[-1]
        leg = self._legs[-1] if self._legs else None
        if vertical:
            if leg is not None and leg.kind == "path":
                leg.closed = True
            self._legs.append(_VerticalStream(self, index - 1, last, p))
        else:
            corner = (leg is not None and leg.kind == "path" and not leg.closed and len(leg.speeds) > 1
                      and sharp_corner(self._points[-2].tolist(), self._last, xyz, self.max_turn_angle))
            previous = leg if corner else None
            if leg is None or leg.kind == "vertical" or corner:
                if v == 0.0 and self._speeds[-1] == 0.0:
                    raise _never_moves(index)
                leg = _PathStream(self, index - 1, last, self._speeds[-1])
            else:
                if v == 0.0 and leg.stops[-1] == len(leg.speeds) - 1 and leg.speeds[-1] == 0.0:
                    raise _never_moves(index)
            new_leg = not self._legs or leg is not self._legs[-1]
            on_leg = not new_leg and len(self._legs) - 1 == self._leg_handed
            theta_now = None
            if on_leg and leg.tail.n and not math.isnan(self._theta_handed):
                theta_now = min(self._theta_handed, leg.planner.theta_end)
            leg.add(p, float(v), theta_now, self._t_handed)  # may refuse the way-point, changing nothing
            if previous is not None:  # the path ends at rest here; the new one starts after a turn on the spot
                previous.closed = True
            if new_leg:
                self._legs.append(leg)
        self._points.append(p)
        self._last = xyz
        self._speeds.append(float(v))
        self._rows = self._rows[:2]  # rows handed out stay as they are

    def screen(self, point, speed, last, index: int) -> tuple[tuple[float, float, float], float]:
        """The checks of :meth:`add_waypoint` that need no planning, for way-point ``index`` after ``last``:
        (x, y, z) and its speed (the default for None), or the :class:`PlanningError` add_waypoint raises."""
        xyz = _three_finite(point)
        if xyz is None:
            raise PlanningError(f"way-point {index} = {point!r}; allowed: 3 finite numbers (x, y, z) [m]",
                                field=f"waypoints[{index}]")
        v = self.default_speed if speed is None else _speed_value(speed)
        if v is None:
            raise PlanningError(f"speed of way-point {index} = {speed!r}; allowed: a finite number >= 0 [m/s]",
                                field="speed")
        if short_leg(last, xyz):
            raise short_leg_error(index, xyz, last)
        return xyz, v

    @property
    def waypoint_speeds(self) -> list[float]:
        """The target surge speed [m/s] at each way-point (the start's first)."""
        return list(self._speeds)

    @property
    def last_waypoint(self) -> tuple[float, float, float]:
        """The last way-point (x, y, z) [m] (the start before any other)."""
        return self._last

    @property
    def n_waypoints(self) -> int:
        return len(self._points)

    @property
    def progress(self) -> float:
        """How far along the way-points the reference has been handed out, as a fractional way-point index.

        i + f for the last row handed out (row k+2 of the last :meth:`window`)
        between way-points i and i + 1: on a 3D path f is the path variable Θ past
        way-point i (way-point k at Θ = k, as the planner), on a vertical leg the
        fraction of its depth change.  0 before the first window.  A caller that adds
        way-points as the vehicle goes can keep a few of them ahead of this value.
        """
        if self._leg_handed < 0 or not self._legs:
            return 0.0
        leg = self._legs[self._leg_handed]
        if leg.kind == "path":
            theta = self._theta_handed
            return leg.first + (0.0 if math.isnan(theta) else theta)
        z0, z1 = leg.start[2], leg.end[2]
        return leg.first + min(max((self._z_handed - z0) / (z1 - z0), 0.0), 1.0)

    @property
    def at_rest(self) -> bool:
        """True once the reference has stopped at the last known way-point."""
        if not self._legs:
            return True
        leg = self._legs[-1]
        if self._leg < len(self._legs) - 1:
            return False
        if leg.kind == "vertical":
            return leg.leg is not None and self.t >= leg.t_end
        if leg.t_law is None or self.t < leg.t_law:
            return False
        return leg.law_at(self.t) is None

    # -- evaluation --------------------------------------------------------------------------
    def _row(self, t: float, psi_prev: float, leg_index: int):
        """η_d, η̇_d at time t, starting the search at leg ``leg_index``; (eta, rate, psi, leg, theta)."""
        eta = np.zeros(6)
        rate = np.zeros(6)
        legs = self._legs
        if not legs:
            eta[:3] = self._points[0]
            eta[4] = self._pitch0
            eta[5] = psi_prev
            return eta, rate, psi_prev, 0, math.nan
        i = leg_index
        while True:
            leg = legs[i]
            if leg.t_start is None:
                self._begin(i, psi_prev)
            if i + 1 >= len(legs) or not leg.ended_by(t):
                break  # the last leg is held at its end
            i += 1
        if leg.kind == "vertical":
            return eta, rate, leg.pose(t, psi_prev, eta, rate), i, math.nan
        psi, th = leg.pose(t, psi_prev, eta, rate)
        return eta, rate, psi, i, th

    def _begin(self, i: int, psi_prev: float) -> None:
        """Fix the start of leg i (the previous one has ended, or i = 0)."""
        legs = self._legs
        leg = legs[i]
        prev_end = 0.0 if i == 0 else legs[i - 1].t_end
        t0 = max(prev_end, self._t_handed)  # never before rows already handed out
        if leg.kind == "vertical":
            pitch, heading = self._pitch0, psi_prev
            if i > 0 and legs[i - 1].kind == "vertical":
                heading, pitch = legs[i - 1].end_state()
            elif i > 0:  # the heading and pitch the path ends with (its limit direction), not its last sample's
                heading, pitch = direction_angles(legs[i - 1]._end_data("end")["tau"], psi_prev)
            nxt = legs[i + 1] if i + 1 < len(legs) and legs[i + 1].kind == "path" else None
            leg.begin(t0, heading, pitch, nxt)
            return
        leg.t_start = t0
        pitch_prev = None  # a first leg starts at its path's pitch (as the batch reference)
        if i > 0 and legs[i - 1].kind == "vertical":
            psi_prev, pitch_prev = legs[i - 1].end_state()  # the vertical leg's end, not its last sample's
        elif i > 0:  # after a sharp corner: from the previous path's arrival (limit) direction
            psi_prev, pitch_prev = direction_angles(legs[i - 1]._end_data("end")["tau"], psi_prev)
        psi_f, pitch_f = direction_angles(leg.start_direction(), psi_prev)
        if pitch_prev is None:
            pitch_prev = pitch_f
        dpsi = psi_f - psi_prev if abs(psi_f - psi_prev) > 1e-9 else 0.0
        dth = pitch_f - pitch_prev if abs(pitch_f - pitch_prev) > 1e-9 else 0.0
        if dpsi != 0.0 or dth != 0.0:
            dur = max(turn_duration(dpsi, dth, self.turn_rate), self.T)
            leg.start_turn(t0, psi_prev, dpsi, pitch_prev, dth, dur)
        else:
            leg.t_law = t0
        leg._new_stretch(0, leg.t_law)

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """(η_d rows k, k+1, k+2; η̇_d rows k, k+1, k+2), shape (3, 6) each.

        Nothing is committed; :meth:`advance` then moves on by one period.
        """
        rows = self._rows
        while len(rows) < 3:
            if rows:
                t_prev, _, _, psi_prev, leg, _ = rows[-1]
                t = self.T * (self.k + len(rows))
            else:
                t, psi_prev, leg = self.t, self._psi, self._leg
            eta, rate, psi, leg, th = self._row(t, psi_prev, leg)
            rows.append((t, eta, rate, psi, leg, th))
        self._t_handed = max(self._t_handed, rows[2][0])
        self._leg_handed = rows[2][4]
        self._theta_handed = rows[2][5]
        self._z_handed = float(rows[2][1][2])
        etas = np.array([r[1] for r in rows])
        rates = np.array([r[2] for r in rows])
        return etas, rates

    def advance(self) -> None:
        """Commit one period (after :meth:`window`)."""
        if not self._rows:
            self.window()
        row = self._rows.pop(0)
        self._psi, self._leg = row[3], row[4]
        self.k += 1
        self.t = self.T * self.k
        leg = self._legs[self._leg] if self._legs else None
        if leg is not None and leg.kind == "path" and not math.isnan(row[5]):
            tail = leg.tail
            seg = bisect_right(tail.breaks, row[5], lo=tail.lo, hi=tail.n + 1) - 1
            tail.drop_before(min(seg - 1, leg.planner.n_committed))
            leg.forget_before(self.t)


def _speed_value(speed) -> float | None:
    """``speed`` as a float if it is a finite real number >= 0 (a Python or NumPy number, not a bool), else None."""
    if isinstance(speed, (bool, np.bool_)) or not isinstance(speed, numbers.Real):
        return None
    v = float(speed)
    return v if math.isfinite(v) and v >= 0.0 else None


def _three_finite(point) -> tuple[float, float, float] | None:
    """(x, y, z) as floats if ``point`` is 3 finite real numbers, else None."""
    if isinstance(point, np.ndarray):
        if point.shape != (3,) or point.dtype.kind not in "iuf":
            return None
        x, y, z = point.tolist()
    elif isinstance(point, (str, bytes)):
        return None
    else:
        try:
            x, y, z = point
        except (TypeError, ValueError):
            return None
        if not all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in (x, y, z)):
            return None                   # "1" or True converts to a float, but is not a coordinate
    try:
        xyz = (float(x), float(y), float(z))
    except (TypeError, ValueError):
        return None
    if math.isfinite(xyz[0]) and math.isfinite(xyz[1]) and math.isfinite(xyz[2]):
        return xyz
    return None


def _never_moves(index: int) -> PlanningError:
    return PlanningError(f"speed of way-point {index} = 0 after a stop: the vehicle could never move between them; "
                         "allowed: a speed > 0 on one of the two")
