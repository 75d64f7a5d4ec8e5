"""Online path planner with a sliding window of four way-points (paper §III-B, Fig. 2).

Way-points arrive one at a time.  Each new way-point commits the first
polynomial of the current window and solves one new window (eq. (21)) over
the last four way-points, starting from the velocity and acceleration that
the committed polynomial has at its end.  The last window, which ends at
rest at the last known way-point, contributes all its polynomials to the
provisional path.  Every step costs the same, whatever the mission length.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvtrack.compiled import compile_notice
from auvtrack.errors import PlanningError, format_value
from auvtrack.planning._checks import short_leg, short_leg_error
from auvtrack.planning.path import N_COEFFS, QuinticPath, power_basis_row
from auvtrack.planning.window import MAX_WINDOW_POINTS, factor_window, lu_solve_inplace, rhs_into

__all__ = ["OnlinePlanner", "plan_path", "polyline_excursion", "MIN_REPLAN_SEGMENT", "PARAMETERISATIONS",
           "DEFAULT_PARAMETERISATION"]

PARAMETERISATIONS = {"uniform": 0.0, "centripetal": 0.5, "chord": 1.0}
"""How a window's nodes are spaced in its solve, by the exponent α of the chord length: node spacing
|x_{i+1} − x_i|^α.  α = 0 is the paper's Θ = k (the default)."""

DEFAULT_PARAMETERISATION = "uniform"
"""The node spacing of :data:`PARAMETERISATIONS` used unless another is asked for: the paper's."""

MIN_REPLAN_SEGMENT = 0.05
"""Shortest first segment (in Θ) that a late-way-point replan may create."""

_INITIAL_CAPACITY = 64

# The window buffer: node positions (MAX_WINDOW_POINTS x 3), then the start velocity and acceleration.
_WIN_POINTS = slice(0, 3 * MAX_WINDOW_POINTS)
_WIN_V0 = slice(3 * MAX_WINDOW_POINTS, 3 * MAX_WINDOW_POINTS + 3)
_WIN_A0 = slice(3 * MAX_WINDOW_POINTS + 3, 3 * MAX_WINDOW_POINTS + 6)
_WIN_SIZE = 3 * MAX_WINDOW_POINTS + 6 + 18 * (MAX_WINDOW_POINTS - 1)  # and scratch for the solve
WINDOW_BUFFER_SIZE = _WIN_SIZE
"""Length of the planner's window buffer (node positions, start state, scratch)."""


_ANNOUNCED = False


def announce_planner() -> None:
    """Say once per process, on stderr, that the planner's kernels compile (when neither here nor in numba's cache)."""
    global _ANNOUNCED
    if not _ANNOUNCED:
        _ANNOUNCED = True
        compile_notice(planner_step, None, "the path planner", "5-15 s")


class OnlinePlanner:
    """Sliding-window quintic path planner, paper §III-B and Fig. 2.

    Parameters
    ----------
    start_velocity : array_like, shape (3,)
        p'(0), the velocity with respect to Θ at the first way-point
        [m per unit Θ].  Zero (the default) starts the mission at rest.
    start_acceleration : array_like, shape (3,)
        p''(0) [m per unit Θ²].
    parameterisation : {"uniform", "centripetal", "chord"}
        How each window spaces its nodes when it is solved (see Notes): ``"uniform"``
        (the paper's Θ = k, the default), or by chord length |x_{i+1} − x_i|^α with
        α = 1/2 (``"centripetal"``) or 1 (``"chord"``).  With either of those the start
        derivatives are with respect to that parameter.

    Raises
    ------
    PlanningError
        If a start value has the wrong shape or is not finite (the message
        names the field).

    Notes
    -----
    Way-point k sits at Θ = k.  With n known way-points:

    * n <= 4: one window (2 to 4 nodes) over all of them, from the start
      state, ending at rest at the last way-point;
    * n > 4: segments 0 … n−5 are committed, segment j being the first
      polynomial of window j (way-points j … j+3), whose velocity and
      acceleration at way-point j+1 are the start state of window j+1; the
      last window (way-points n−4 … n−1) contributes all three polynomials.

    The path is C² everywhere (C⁴ inside a window) and ends with
    p' = p'' = 0.

    **Uneven legs.**  With Θ = k every leg gets the same parameter span, so a
    window over legs of very different lengths overshoots: 1000 m then a final
    0.01 m leg goes 132 m past the last way-point, a 0.01 m leg at a corner of
    1000 m legs leaves the polyline by 293 m.  ``parameterisation`` solves each
    window with its nodes spaced by chord length^α instead, and stores every
    segment mapped back linearly onto its unit span in Θ (way-point k stays at
    Θ = k): the path is then C² in the node parameter λ, and geometrically C²
    (point, tangent and curvature continuous) in Θ, which is all the
    reference needs, since it is timed by arc length.  Measured on 60 random
    missions of 8 legs of 0.1–1000 m (``docs/scripts/uneven_legs.py``), the
    largest distance from the polyline, as a fraction of the longest leg:
    uniform median 0.15, worst 0.23; centripetal median 0.064, worst 0.28;
    chord median 13, worst 214.  Chord length, the usual choice for cubic
    splines, makes the C⁴ quintic windows unstable on uneven legs (5.8e6 m off
    the polyline for 1000 m then 0.01 m, as SciPy's quintic spline over the
    same knots); centripetal spacing halves the typical overshoot (58 m in
    both cases above).  No spacing bounds it for every mission: the reference
    warns where the path strays (:func:`polyline_excursion`).

    Adding a way-point is O(1): one 18 × 18 solve with cached
    LU factors; committed coefficients live in a preallocated array that
    doubles when full.  :meth:`add_waypoints` runs exactly the steps of
    repeated :meth:`add_waypoint`, so both give the same path bit for bit.

    **Late way-points** (``theta_now``, the Θ the vehicle's reference has
    reached when the way-point arrives).  Adding a way-point changes the
    provisional path for Θ >= :attr:`provisional_from`: the start of the
    window's second segment if the window has four nodes (its first segment
    is committed unchanged), else the start of the window (a window of fewer
    than four nodes is re-solved as a whole).  If ``theta_now`` is None or
    ``theta_now <= provisional_from`` the step is the normal one.  Otherwise
    the planner replans from the reference:

    1. Let b be the end of the provisional segment that contains
       ``theta_now``.  The replanning point is Θ_r = ``theta_now``, except
       when b − ``theta_now`` < ``MIN_REPLAN_SEGMENT`` (0.05): then Θ_r = b.
       This avoids a tiny first segment, whose huge derivatives would show
       up in the reference; the path up to b is kept unchanged, so the
       reference is unaffected.
    2. The provisional path on [Θ_start of window, Θ_r] is committed as it is;
       the segment containing Θ_r is split there (its left piece keeps its
       polynomial and gets a break at Θ_r).
    3. A new window starts at Θ_r with the point, tangent and curvature of
       the provisional path there (from the left at a break) and runs through
       the known way-points with Θ > Θ_r, the new one included (at most
       three), keeping Θ = k at way-point k.  Its first segment has length
       h = ⌈Θ_r⌉ − Θ_r (>= 0.05) or 1.  Its start state is the old one in a
       new parameterisation of the same curve: p' ← λ p' with
       λ = |p(Θ_r + h) − p(Θ_r)| / (h |p'|), and p'' ← λ² (p'' − (p''·t) t),
       t = p'/|p'| (no tangential part).  A reference at rest there (p' = 0)
       starts the window from rest.

    So the path is G² at Θ_r (point, tangent and curvature continuous), C² at
    every other break, and the reference, timed by arc length, cannot jump:
    its position, velocity and acceleration stay continuous.  The rescaling
    matters near a rest end, where p' of the old path vanishes: a window
    started from that small p' had to reach the next way-point's p' within a
    fraction of one unit of Θ, and the path swung round there (heading steps of
    0.4–1.6 rad in one 0.1 s sample after a way-point arrived during the final
    stop).  The following way-points continue from this window by the normal rule.

    Examples
    --------
    >>> planner = OnlinePlanner()
    >>> planner.add_waypoints([(0, 0, 20), (40, 60, 20), (80, 80, 20), (120, 60, 20)])
    >>> path = planner.path()
    >>> path.n_segments, path.evaluate(1.0).tolist()
    (3, [40.0, 60.0, 20.0])
    """

    def __init__(
        self,
        start_velocity: ArrayLike = (0.0, 0.0, 0.0),
        start_acceleration: ArrayLike = (0.0, 0.0, 0.0),
        *,
        parameterisation: str = DEFAULT_PARAMETERISATION,
    ) -> None:
        if parameterisation not in PARAMETERISATIONS:
            raise PlanningError(f"parameterisation = {parameterisation!r}; allowed: {', '.join(PARAMETERISATIONS)}", field="parameterisation")
        self.parameterisation = parameterisation
        self._alpha = PARAMETERISATIONS[parameterisation]
        self._chord = self._alpha != 0.0
        self._start_velocity = _checked_vector(start_velocity, "start_velocity")
        self._start_acceleration = _checked_vector(start_acceleration, "start_acceleration")
        # All way-points, way-point k at Θ = k.
        self._points = np.empty((_INITIAL_CAPACITY, 3))
        self._n = 0
        # Segments of the provisional path: 0 … n_seg − 1 committed, then the n_win − 1 segments of
        # the current (last) window; breaks[n_seg … n_seg + n_win − 1] are the window's node Θs.
        self._breaks = np.zeros(_INITIAL_CAPACITY + 1)
        self._coeffs = np.zeros((_INITIAL_CAPACITY, N_COEFFS, 3))
        # chord parameterisation: metres of the chord-length parameter per unit Θ, per segment
        self._dchord = np.ones(_INITIAL_CAPACITY)
        self._n_seg = 0
        self._n_win = 0
        self._unit_window = True  # every segment of the window has length 1 in Θ
        # The window's node positions, start velocity and acceleration, in one buffer (see _WIN_*).
        self._win = np.zeros(_WIN_SIZE)
        self._win[_WIN_V0] = self._start_velocity
        self._win[_WIN_A0] = self._start_acceleration

    # -- public API --------------------------------------------------------------------------

    @property
    def n_waypoints(self) -> int:
        """Number of way-points added so far."""
        return self._n

    @property
    def waypoints(self) -> NDArray[np.float64]:
        """Copy of the way-points added so far [m], shape (n, 3)."""
        return self._points[: self._n].copy()

    @property
    def start_velocity(self) -> NDArray[np.float64]:
        """p'(0) [m per unit Θ] (copy)."""
        return self._start_velocity.copy()

    @property
    def start_acceleration(self) -> NDArray[np.float64]:
        """p''(0) [m per unit Θ²] (copy)."""
        return self._start_acceleration.copy()

    @property
    def theta_end(self) -> float:
        """Θ of the last way-point (end of the provisional path); 0 if none."""
        return float(max(self._n - 1, 0))

    @property
    def provisional_from(self) -> float:
        """Θ from which the next way-point changes the provisional path.

        The path on [0, provisional_from] is final unless a late way-point
        (``theta_now`` beyond this value) triggers a replan.
        """
        if self._n_win == MAX_WINDOW_POINTS:
            return float(self._breaks[self._n_seg + 1])
        return float(self._breaks[self._n_seg])

    def add_waypoint(self, point: ArrayLike, theta_now: float | None = None) -> None:
        """Add one way-point and update the path (O(1) work).

        Parameters
        ----------
        point : array_like, shape (3,)
            Way-point (x, y, z) [m], NED.  It gets Θ = :attr:`n_waypoints`.
        theta_now : float, optional
            Path variable the vehicle's reference has reached, within
            [0, :attr:`theta_end`]; see the class Notes for the replan.

        Raises
        ------
        PlanningError
            If the point has the wrong shape, is not finite or equals the
            previous way-point, or ``theta_now`` is out of range.  The
            planner is unchanged then.
        """
        p = _checked_point(point, self._n, self._last_point())
        t_now = None if theta_now is None else self._checked_theta_now(theta_now)
        self._add(p, t_now)

    def add_waypoints(self, points: ArrayLike) -> None:
        """Add several way-points, one after the other, in order.

        Parameters
        ----------
        points : array_like, shape (n, 3)
            Way-points [m].

        Raises
        ------
        PlanningError
            As :meth:`add_waypoint`, naming the index of the first bad
            way-point; all points are checked before any is added.
        """
        block = _checked_block(points, self._n, self._last_point())
        for p in block:
            self._add(p, None)

    @property
    def n_committed(self) -> int:
        """Number of committed segments: segments 0 … n_committed − 1 of the path are final."""
        return self._n_seg

    def segments_from(self, index: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Breaks and coefficients of the provisional path from segment ``index`` on (O(segments returned)).

        Parameters
        ----------
        index : int
            0 <= index <= :attr:`n_committed` (the window's segments always follow).

        Returns
        -------
        breaks : ndarray, shape (m + 1,)
        coeffs : ndarray, shape (m, 6, 3)
            As in :meth:`path`, for segments ``index`` … the last.
        """
        if self._n < 2:
            raise PlanningError(f"a path needs at least 2 way-points, {self._n} known", field="waypoints")
        if not 0 <= index <= self._n_seg:
            raise PlanningError(f"index must lie in [0, {self._n_seg}] (the committed segments), got {index!r}", field="index")
        end = self._n_seg + self._n_win - 1
        return self._breaks[index : end + 1].copy(), self._coeffs[index:end].copy()

    def path(self) -> QuinticPath:
        """The provisional path through all known way-points, ending at rest.

        Returns
        -------
        QuinticPath
            Committed segments followed by the segments of the last window.

        Raises
        ------
        PlanningError
            If fewer than two way-points are known.
        """
        if self._n < 2:
            raise PlanningError(f"a path needs at least 2 way-points, {self._n} known", field="waypoints")
        end = self._n_seg + self._n_win - 1
        return QuinticPath(self._breaks[: end + 1].copy(), self._coeffs[:end].copy(), self._points[: self._n])

    # -- algorithm ---------------------------------------------------------------------------

    def _add(self, point: NDArray[np.float64], theta_now: float | None) -> None:
        """One planner step for a validated way-point (the single code path)."""
        late = theta_now is not None and theta_now > self.provisional_from
        announce_planner()
        self._n_seg, self._n_win = planner_step(*self.prepare_step(point, theta_now, late), late)

    def prepare_step(self, point: NDArray[np.float64], theta_now: float | None, late: bool) -> tuple:
        """Store the way-point and decide the step; the arguments of :func:`planner_step`.

        For :meth:`add_waypoint` and for a caller that runs the compiled step itself, with
        more work in the same compiled call (the online reference: its tables and checks).
        ``late``: ``theta_now`` is beyond :attr:`provisional_from` (a replan, class
        Notes).  The decisions on the window's few node Θs (commit, split, the new
        window's segment lengths and their cached LU factors) are made here; the array
        work is compiled.
        """
        k = self._n
        if k == self._points.shape[0]:
            self._points = _doubled(self._points, k)
        self._n = k + 1
        self._reserve(self._n_seg + MAX_WINDOW_POINTS + 2)
        n_seg, n_win = self._n_seg, self._n_win
        if self._unit_window and not late and k > 0 and not self._chord:
            # the normal step on a window of unit segments (every step but the few after a late
            # way-point): commit the first segment of a full window; the new window's segments
            # are unit too
            lu, piv = _UNIT_FACTORS[min(n_win, MAX_WINDOW_POINTS - 1)]
            q, rows = (1, _UNIT_ROWS) if n_win == MAX_WINDOW_POINTS else (-1, _NO_ROWS)
            return (self._points, point, k, self._breaks, self._coeffs, self._win, n_seg, n_win, q, False, -1.0, rows,
                    lu, piv, _UNIFORM, self._dchord)
        theta = self._breaks[n_seg : n_seg + n_win].tolist()
        theta_r = -1.0  # no commit
        if late:
            theta_r = self._replan_theta(theta, theta_now)
        elif n_win == MAX_WINDOW_POINTS:
            theta_r = theta[1]
        q, split, rows = -1, False, _NO_ROWS
        if theta_r >= 0.0:  # commit the window's path up to Θ_r (class Notes)
            q = bisect_right(theta, theta_r) - 1  # theta[q] <= theta_r, q >= 0
            split = theta[q] != theta_r
            if split:  # the segment containing Θ_r is split there
                rows = _state_rows(theta_r - theta[q])
                theta = [theta_r] + theta[q + 1 :]
            else:  # a node (q >= 1): the state from the left segment's end
                rows = _state_rows(theta[q] - theta[q - 1])
                theta = theta[q:]
        theta.append(float(k))
        self._unit_window = theta[0] == math.floor(theta[0])  # way-point nodes only: Θ = k at way-point k
        spans = [theta[i + 1] - theta[i] for i in range(len(theta) - 1)]
        cp = _UNIFORM
        if self._chord and spans:
            spans, cp = self._chord_window(point, q, split, rows, spans)
        if spans:
            lu, piv = factor_window(tuple(spans))
        else:
            lu, piv = _NO_FACTORS
        return (self._points, point, k, self._breaks, self._coeffs, self._win, n_seg, n_win, q, split, theta_r, rows,
                lu, piv, cp, self._dchord)

    def _chord_window(self, point, q: int, split: bool, rows, spans: list[float]) -> tuple[list[float], NDArray]:
        """The new window's segment lengths in its node parameter λ, and the factors that map it to Θ.

        The nodes are those :func:`planner_step` will use, spaced by chord length^α; λ is
        scaled by the longest spacing c_ref of the window, so its lengths lie in (0, 1].
        Returns the lengths and [c_ref, f_0, f_1, f_2] with f_i = (spacing i / c_ref) / (Θ span i).
        """
        n_seg, n_win = self._n_seg, self._n_win
        pts = self._win[: 3 * MAX_WINDOW_POINTS].reshape((MAX_WINDOW_POINTS, 3))
        if q < 0:
            nodes = [pts[i] for i in range(n_win)]
        elif split:
            nodes = [(rows @ self._coeffs[n_seg + q])[0]] + [pts[i] for i in range(q + 1, n_win)]
        else:
            nodes = [pts[i] for i in range(q, n_win)]
        nodes.append(point)
        chords = [math.dist(nodes[i], nodes[i + 1]) ** self._alpha for i in range(len(nodes) - 1)]
        c_ref = max(chords)
        h = [c / c_ref for c in chords]
        cp = np.zeros(1 + MAX_WINDOW_POINTS - 1)
        cp[0] = c_ref
        cp[1 : 1 + len(h)] = [hi / ui for hi, ui in zip(h, spans)]
        return h, cp

    def _replan_theta(self, theta: list[float], theta_now: float) -> float:
        """Replanning point Θ_r for a late way-point (class Notes, step 1)."""
        s = min(bisect_right(theta, theta_now) - 1, len(theta) - 2)
        b = theta[s + 1]
        return b if b - theta_now < MIN_REPLAN_SEGMENT else theta_now

    # -- storage -----------------------------------------------------------------------------

    def _reserve(self, n_segments: int) -> None:
        """Room for ``n_segments`` segments (the arrays double when full)."""
        if n_segments > self._coeffs.shape[0]:
            used = self._n_seg + self._n_win
            self._coeffs = _doubled(self._coeffs, used)
            self._breaks = _doubled(self._breaks, used + 1)
            self._dchord = _doubled(self._dchord, used)

    def _last_point(self) -> NDArray[np.float64] | None:
        return self._points[self._n - 1] if self._n else None

    def _checked_theta_now(self, theta_now: object) -> float:
        try:
            t = float(theta_now)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise PlanningError(f"theta_now must be a number, got {theta_now!r}", field="theta_now") from None
        if not 0.0 <= t <= self.theta_end:  # False for NaN
            raise PlanningError(f"theta_now must lie in [0, {self.theta_end!r}] (the current path), got {theta_now!r}", field="theta_now")
        return t


def plan_path(
    waypoints: ArrayLike,
    start_velocity: ArrayLike = (0.0, 0.0, 0.0),
    start_acceleration: ArrayLike = (0.0, 0.0, 0.0),
    *,
    parameterisation: str = DEFAULT_PARAMETERISATION,
) -> QuinticPath:
    """Path through all way-points of a mission known in advance.

    The same path as adding the way-points one by one to an
    :class:`OnlinePlanner` (it does exactly that).

    Parameters
    ----------
    waypoints : array_like, shape (n, 3)
        Way-points [m], n >= 2, no two consecutive ones equal.
    start_velocity, start_acceleration : array_like, shape (3,)
        p'(0) and p''(0) with respect to Θ (to the node parameter with
        ``parameterisation="centripetal"`` or ``"chord"``).
    parameterisation : str
        ``"uniform"`` (the paper's Θ = k), ``"centripetal"`` or ``"chord"``, see
        :class:`OnlinePlanner`.

    Returns
    -------
    QuinticPath

    Raises
    ------
    PlanningError
        On invalid way-points or start values.
    """
    planner = OnlinePlanner(start_velocity, start_acceleration, parameterisation=parameterisation)
    planner.add_waypoints(waypoints)
    return planner.path()


def polyline_excursion(path: QuinticPath, first: int = 0) -> str | None:
    """A warning text if the path strays from its way-points' polyline by more than the legs around it, else None.

    On each segment (between way-points k and k + 1) the distance of the path from the
    polyline (its nearest point on legs k − 1, k, k + 1) is compared with the shortest of
    those legs, on 64 samples; the worst segment beyond it is named (way-points counted
    from ``first``).  The usual cause is legs of very different lengths (class Notes of
    :class:`OnlinePlanner`).
    """
    out = np.zeros(6)
    path_checks(path.breaks, path.coeffs, path.waypoints, 0, path.n_segments, 64, out)
    return None if out[2] <= 1.0 else excursion_message(first, int(path.breaks[int(out[3])]), out[4], out[5])


def excursion_message(first: int, k: int, dist: float, bound: float) -> str:
    """The warning of :func:`polyline_excursion` for the segment after mission way-point ``first + k``."""
    return (f"the path between way-points {first + k} and {first + k + 1} strays {dist:.3g} m from the polyline "
            f"of the way-points, more than the shortest leg around it ({bound:.3g} m): legs of very different "
            "lengths (way-points spaced more evenly, or parameterisation = 'centripetal', stray less)")


@njit(cache=True, nogil=True)
def path_checks(breaks, coeffs, points, lo, hi, per, out):  # pragma: no cover - compiled
    """The pitch and the excursion from the polyline of segments lo … hi − 1, ``per`` + 1 samples each.

    ``out`` gets: [0] the pitch [rad] of largest magnitude of the tangent, [1] its
    segment (rest points, p' = 0 to round-off, have no direction and are skipped);
    [2] the worst ratio of the distance from the polyline to its bound, [3] its segment,
    [4] the distance [m], [5] the bound [m].  Segment i lies between way-points
    k = ⌊breaks[i]⌋ and k + 1; the distance of a sample from the polyline is the least
    over legs k − 1 … k + 1, the bound the shortest of those legs.  Pitches are compared
    as z'² / (x'² + y'²) and distances squared: one atan2 and one square root per segment.
    """
    n = points.shape[0]
    worst_z2, pitch_seg, level_w, z_w = -1.0, lo, 1.0, 0.0
    worst, where, w_dist, w_bound = 0.0, lo, 0.0, 0.0
    for i in range(lo, hi):
        k = min(int(math.floor(breaks[i])), n - 2)
        a, b = max(k - 1, 0), min(k + 1, n - 2)
        bound = math.inf
        for j in range(a, b + 1):
            bound = min(bound, math.sqrt(_dot3(points[j + 1] - points[j], points[j + 1] - points[j])))
        h = breaks[i + 1] - breaks[i]
        c = coeffs[i]
        chord2 = 0.0  # (|p(end) − p(start)| / h)²
        for j in range(3):
            chord2 += (c[1, j] + c[2, j] * h + c[3, j] * h**2 + c[4, j] * h**3 + c[5, j] * h**4) ** 2
        far2 = 0.0
        for s in range(per + 1):
            sg = h * s / per
            p0, p1, p2 = c[5, 0], c[5, 1], c[5, 2]
            d0, d1, d2 = 5.0 * c[5, 0], 5.0 * c[5, 1], 5.0 * c[5, 2]
            for r in range(4, -1, -1):
                p0, p1, p2 = p0 * sg + c[r, 0], p1 * sg + c[r, 1], p2 * sg + c[r, 2]
                if r > 0:
                    d0, d1, d2 = d0 * sg + r * c[r, 0], d1 * sg + r * c[r, 1], d2 * sg + r * c[r, 2]
            level2 = d0 * d0 + d1 * d1
            if level2 + d2 * d2 > 1e-18 * chord2 and d2 * d2 > worst_z2 * level2:
                worst_z2 = d2 * d2 / level2 if level2 > 0.0 else math.inf
                pitch_seg, level_w, z_w = i, level2, d2
            near2 = math.inf
            for j in range(a, b + 1):
                q = points[j]
                e0, e1, e2 = points[j + 1, 0] - q[0], points[j + 1, 1] - q[1], points[j + 1, 2] - q[2]
                f0, f1, f2 = p0 - q[0], p1 - q[1], p2 - q[2]
                t = min(max((f0 * e0 + f1 * e1 + f2 * e2) / (e0 * e0 + e1 * e1 + e2 * e2), 0.0), 1.0)
                near2 = min(near2, (f0 - t * e0) ** 2 + (f1 - t * e1) ** 2 + (f2 - t * e2) ** 2)
            far2 = max(far2, near2)
        far = math.sqrt(far2)
        if far / bound > worst:
            worst, where, w_dist, w_bound = far / bound, i, far, bound
    out[0] = math.atan2(-z_w, math.sqrt(level_w)) if worst_z2 >= 0.0 else 0.0
    out[1] = pitch_seg
    out[2], out[3], out[4], out[5] = worst, where, w_dist, w_bound


@njit(cache=True, nogil=True)
def _dot3(u, v):  # pragma: no cover - compiled
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@lru_cache(maxsize=256)
def _state_rows(sigma: float) -> NDArray[np.float64]:
    """Rows giving p, p', p'' of a segment at local variable σ, shape (3, 6)."""
    rows = np.stack([power_basis_row(sigma, d) for d in (0, 1, 2)])
    rows.setflags(write=False)
    return rows


def _read_only(a: NDArray) -> NDArray:
    a.setflags(write=False)
    return a


# placeholders of a step that commits nothing (the first way-points), typed as the cached ones
_NO_ROWS = _read_only(np.zeros((3, N_COEFFS)))
_NO_FACTORS = (_read_only(np.zeros((1, 1))), _read_only(np.zeros(1, dtype=np.int32)))


# the factors and end rows of unit segments, used by every normal step
_UNIT_FACTORS = (_NO_FACTORS,) + tuple(factor_window((1.0,) * m) for m in range(1, MAX_WINDOW_POINTS))
_UNIT_ROWS = _state_rows(1.0)
_UNIFORM = np.zeros(0)  # the chord-parameter factors of a step in Θ: none (writable, as a chord step's)


@njit(cache=True, nogil=True)
def planner_step(points, point, k, breaks, coeffs, win, n_seg, n_win, q, split, theta_r, rows, lu,
                 piv, cp, dchord, late):  # pragma: no cover - compiled
    """The array work of one planner step (:meth:`OnlinePlanner.prepare_step` decided it); (n_seg, n_win) after it.

    Way-point k, ``point``, is stored.  With q >= 0 the window's path is committed up
    to Θ_r: its first q segments whole, and with ``split`` the part of segment q before
    Θ_r, which then ends there.  The new window starts at Θ_r with p, p', p'' =
    ``rows`` @ (the segment that ends there) and keeps the later nodes; way-point k (at
    Θ = k) is appended and the window solved (eq. (21)) with the LU factors of its
    lengths.  ``late``: the step replans from the reference, and the start state is
    rescaled to the new first segment (:func:`_rescale_start`).  ``cp`` empty: the
    window is solved in Θ; else in the chord-length parameter (:meth:`OnlinePlanner._chord_window`,
    class Notes): the start state is taken to it with ``dchord`` of its segment (metres of
    chord parameter per unit Θ), the solution mapped back to Θ and the new segments'
    ``dchord`` stored.  Allocates nothing but the 3 × 3 state (and, by chord length, the
    scaled start state).
    """
    _put(points[k], point)  # row copies by _put: a row assignment compiles a broadcast check
    pts = win[:12].reshape((4, 3))
    v0 = win[12:15]
    a0 = win[15:18]
    chord = cp.shape[0] > 0
    if q >= 0:
        seg = n_seg + q if split else n_seg + q - 1
        state = rows @ coeffs[seg]
        if chord:  # d/dΘ -> d/d(chord parameter [m])
            g = dchord[seg]
            for j in range(3):
                state[1, j] /= g
                state[2, j] /= g * g
        if split:
            keep = n_win - q - 1
            for i in range(keep, 0, -1):  # nodes q+1 … move one place right of Θ_r
                breaks[n_seg + q + 1 + i] = breaks[n_seg + q + i]
            breaks[n_seg + q + 1] = theta_r
            for i in range(keep):
                _put(pts[1 + i], pts[q + 1 + i])
            _put(pts[0], state[0])
            n_seg += q + 1
            n_win = keep + 1
        else:
            for i in range(n_win - q):
                _put(pts[i], pts[q + i])
            n_seg += q
            n_win -= q
        _put(v0, state[1])
        _put(a0, state[2])
    _put(pts[n_win], point)
    breaks[n_seg + n_win] = float(k)
    n_win += 1
    if late:
        d = pts[1] - pts[0]
        _rescale_start(d, cp[0] * cp[1] * (breaks[n_seg + 1] - breaks[n_seg]) if chord
                       else breaks[n_seg + 1] - breaks[n_seg], v0, a0)
    if n_win > 1:
        m = n_win - 1
        x = win[18 : 18 + 18 * m].reshape((6 * m, 3))
        c_ref = cp[0] if chord else 1.0
        if chord:
            rhs_into(pts[:n_win], v0 * c_ref, a0 * (c_ref * c_ref), x)
        else:
            rhs_into(pts[:n_win], v0, a0, x)
        lu_solve_inplace(lu, piv, x)
        for i in range(m):
            f = cp[1 + i] if chord else 1.0  # maps the node parameter onto the segment's span in Θ
            if chord:
                dchord[n_seg + i] = f * c_ref
            fr = 1.0
            for r in range(6):
                for j in range(3):
                    coeffs[n_seg + i, r, j] = x[6 * i + r, j] * fr
                fr *= f
    return n_seg, n_win


@njit(cache=True, nogil=True, forceinline=True)
def _put(dst, src):  # pragma: no cover - compiled
    """dst[:] = src for two vectors of the same length."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True, nogil=True)
def _rescale_start(chord, span, v0, a0):  # pragma: no cover - compiled
    """Give a replanned window's start state the speed |p'| = |chord| / span of its first segment.

    The same point, tangent and curvature in a new parameterisation Θ_old = φ(Θ) with
    φ' = λ and no tangential acceleration: p' ← λ p', p'' ← λ² (p'' − (p''·t) t), t = p'/|p'|
    (class Notes, late way-points).  At rest (p' = 0) the state is kept.
    """
    n2 = v0 @ v0
    c2 = chord @ chord
    if n2 * span * span <= 1e-18 * c2:
        return
    lam = math.sqrt(c2 / n2) / span
    along = (a0 @ v0) / n2
    for j in range(3):
        a0[j] = lam * lam * (a0[j] - along * v0[j])
        v0[j] = lam * v0[j]


def _doubled(arr: NDArray[np.float64], used: int) -> NDArray[np.float64]:
    new = np.empty((2 * arr.shape[0],) + arr.shape[1:])
    new[:used] = arr[:used]
    return new


def _checked_vector(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"{name} must be 3 numbers, got {format_value(value)}", field=name) from None
    if v.shape != (3,):
        raise PlanningError(f"{name} must have shape (3,), got shape {v.shape}: {format_value(value)}", field=name)
    if not np.all(np.isfinite(v)):
        raise PlanningError(f"{name} must be finite, got {v.tolist()!r}", field=name)
    return v


def _checked_point(point: ArrayLike, index: int, previous: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """Validate way-point ``index``, shape (3,) (the fast path of add_waypoint)."""
    try:
        arr = np.array(point, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"way-point {index}: not numeric: {point!r}", field=f"waypoints[{index}]") from None
    if arr.shape != (3,):
        raise PlanningError(f"way-point {index}: expected shape (3,), got {arr.shape}", field=f"waypoints[{index}]")
    values = arr.tolist()
    if not all(map(math.isfinite, values)):
        raise _not_finite(index, values)
    if previous is not None and short_leg(previous, values):
        raise short_leg_error(index, values, previous.tolist())
    return arr


def _checked_block(points: ArrayLike, first_index: int, previous: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """Validate way-points ``first_index``, ``first_index + 1``, … given as an (n, 3) array."""
    try:
        arr = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"way-points {first_index}...: not numeric: {points!r}", field="points") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise PlanningError(f"way-points {first_index}...: expected shape (n, 3), got {arr.shape}", field="points")
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise _not_finite(first_index + i, arr[i].tolist())
    chain = arr if previous is None else np.vstack([previous, arr])
    for j in range(1, len(chain)):
        if short_leg(chain[j - 1], chain[j]):
            i = j if previous is None else j - 1
            raise short_leg_error(first_index + i, arr[i], chain[j - 1])
    return arr


def _not_finite(index: int, values: list[float]) -> PlanningError:
    return PlanningError(f"way-point {index} must be finite, got {values!r}")

