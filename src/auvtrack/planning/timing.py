"""Timing of a 3D path by the surge speed (paper §III-B, eq. (22)–(23), §VI).

The planner gives a path p(Θ) with way-point k at Θ = k (:mod:`.path`,
:mod:`.online`).  This module turns it into a trajectory in time by a desired
surge-speed profile u_d(t), the speed of the reference point along the path.

Eq. (23), Θ̇ = u_d(t) / |p'(Θ)|, is singular where the path starts and ends at
rest (p' = 0, the first and last way-point of every planner path).  So the
time law is integrated in arc length instead,

    ṡ = u_d(t),    Θ(t) = Θ(s(t)),

with the arc length s(Θ) = ∫ |p'(Θ)| dΘ computed by Gauss–Legendre quadrature
(:class:`ArcLength`) and inverted by a safeguarded Newton iteration.  Eq. (22)
is the planar case of the same relation: with z' = 0 and ψ_d = atan2(y', x'),
cos ψ_d x' + sin ψ_d y' = √(x'² + y'²) = |p'|, so (22) and (23) give the same
Θ̇ on a planar path (:func:`theta_rate_planar`, :func:`theta_rate`).

Speed profile (§VI, "the low-pass filtered linear interpolation").  The rule
implemented by :class:`SpeedProfile`:

1. **Stretches.**  The path is split at the way-points with speed u = 0 into
   stretches from rest to rest; the first and the last way-point of the path
   are always rest points.
2. **Target.**  Within a stretch the target speed u_tgt(s) is the linear
   interpolation over arc length of the way-point speeds, where a zero-speed
   end way-point of the stretch takes the speed of its neighbour inside the
   stretch (otherwise a profile starting at u = 0 would never set off).
3. **Filter.**  u_d(t) is u_tgt(s(t)) passed through a critically damped
   low-pass filter of order n, (d/dt + ω_f)ⁿ u_d = ω_fⁿ u_tgt, started at rest
   (u_d and its first n − 1 derivatives zero), integrated together with s by
   RK4 on a fine grid (``dt``).  The target is held below the braking-curve speed
   √((L − s) / (c_n / (2 a_max))) from which the stop of rule 4 still fits in the distance
   left (evaluated at the start of each fine step), so a stretch shorter than the braking
   distance of its requested speed simply peaks lower; a profile that cruises at its
   target when it brakes never meets that curve.
4. **Braking.**  At the first fine step where the distance left to the end of
   the stretch, L − s, is at most the braking distance c_n u0² / (2 a_max) of
   a smooth stop from the current speed u0 with peak deceleration a_max
   (``decel``), the law switches to the polynomial of degree 2n + 1 in time
   that takes s from the current state (s0, u0, s̈0, …) to (L, 0, …, 0) in
   t_b = 2 (L − s0) / u0.  If its speed would become negative (possible when
   the filter is still accelerating at the switch), t_b is scaled by the
   factor closest to 1 (in steps of 1 %, between 0.05 and 8) that keeps
   ṡ >= 0.  The vehicle thus comes to rest exactly at the stretch end, and the
   next stretch starts from rest there.

Here c_n = (2n − 1)! / ((n − 1)!² 4ⁿ⁻¹) is the peak rate of the smoothstep of
degree 2n − 1: a stop from u0 whose speed follows u0·(1 − smoothstep) over t_b
has peak deceleration c_n u0 / t_b and covers u0 t_b / 2.  For n = 3 the stop
is the rest-to-rest quintic smoothstep in speed, t_b = 15 u0 / (8 a_max) and
the braking distance 15 u0² / (16 a_max).

Why the default order is n = 3 and not 2.  A path of the planner starts with
p' = p'' = 0, so near the start s ≈ |p'''| Θ³ / 6.  A time law that starts
from rest with s ≈ c t^(n+1) (the filter of order n) gives Θ ∝ t^((n+1)/3).
For n = 2, Θ ∝ t: Θ̇ does not vanish at the rest point, so the heading and
pitch rates of the reference (eq. (24)–(25)) jump from 0 to a finite value
when the vehicle sets off, and again at the final stop.  For n = 3, Θ ∝ t^(4/3)
and the angle rates are continuous (they grow like t^(1/3)); their
derivatives are unbounded but integrable at the rest instants.  n = 2 (the
literal "second-order filter") is available with ``filter_order=2``.

A user-given u_d(t) (a callable or samples) is integrated the same way by
:func:`time_law_from_speed`; if it would drive s beyond the end of the path,
the time law stops there (see that function).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError
from auvtrack.planning._checks import finite_float as _finite
from auvtrack.planning._checks import positive_float as _positive
from auvtrack.planning.path import QuinticPath

__all__ = [
    "DEFAULT_OMEGA_F",
    "DEFAULT_DECEL",
    "DEFAULT_FILTER_ORDER",
    "DEFAULT_DT",
    "ArcLength",
    "segment_tables_into",
    "segment_theta",
    "SEGMENT_TABLE_WIDTH",
    "TimeLaw",
    "SpeedProfile",
    "PathTiming",
    "TimingSamples",
    "StretchLaw",
    "HermitePiece",
    "plan_stop",
    "target_arrays",
    "braking_factor",
    "braking_distance",
    "time_law_from_speed",
    "time_path",
    "theta_rate",
    "theta_rate_planar",
]

DEFAULT_OMEGA_F = 0.2
"""Natural frequency ω_f of the speed low-pass filter [rad/s]."""

DEFAULT_DECEL = 0.05
"""Peak deceleration a_max of a braking stop [m/s²]."""

DEFAULT_FILTER_ORDER = 3
"""Order n of the critically damped speed filter (see the module notes)."""

DEFAULT_DT = 0.01
"""Step of the fine RK4 grid of the speed profile [s]."""

# Gauss-Legendre rule used on every sub-interval of the arc-length table.
_GL_NODES = 10
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_NODES)
_SUBDIVISIONS = 8
_MAX_TOTAL_STEPS = 50_000_000
# Every _KNOT_STRIDE-th RK4 state becomes a knot of the Hermite time law: the degree-(2n+1)
# pieces are exact to far below the RK4 error over 10 steps, and the round-off of s (stored
# absolute, hundreds of metres) is amplified by 1/h^m in the m-th derivative, so wider knots
# keep s̈ and s⃛ cleaner.
_KNOT_STRIDE = 10
_CHUNK_STEPS = 200_000
_FORGET_BATCH = 64  # a streamed time law forgets its passed knots this many at a time


# ---------------------------------------------------------------------------------------------
# Arc length s(Θ) and its inverse
# ---------------------------------------------------------------------------------------------


@njit(cache=True, forceinline=True)
def _speed(coeffs, i, sigma):  # pragma: no cover - compiled
    """|p'(σ)| on segment i (local σ), Horner on p' = Σ j c_j σ^(j−1)."""
    vx = 5.0 * coeffs[i, 5, 0]
    vy = 5.0 * coeffs[i, 5, 1]
    vz = 5.0 * coeffs[i, 5, 2]
    for j in range(4, 0, -1):
        vx = vx * sigma + j * coeffs[i, j, 0]
        vy = vy * sigma + j * coeffs[i, j, 1]
        vz = vz * sigma + j * coeffs[i, j, 2]
    return math.sqrt(vx * vx + vy * vy + vz * vz)


@njit(cache=True)
def _gl(coeffs, i, a, b, xg, wg):  # pragma: no cover - compiled
    """∫_a^b |p'(σ)| dσ on segment i by Gauss–Legendre."""
    half = 0.5 * (b - a)
    mid = 0.5 * (a + b)
    acc = 0.0
    for k in range(xg.shape[0]):
        acc += wg[k] * _speed(coeffs, i, mid + half * xg[k])
    return half * acc


@njit(cache=True)
def _locate(table, x):  # pragma: no cover - compiled
    """Index j with table[j] <= x < table[j+1], clipped to 0 … len − 2 (table increasing)."""
    n = table.shape[0]
    j = np.searchsorted(table, x, side="right") - 1
    if j < 0:
        j = 0
    if j > n - 2:
        j = n - 2
    return j


@njit(cache=True)
def _s_of_theta(
    theta, coeffs, breaks, tab_theta, tab_seg, tab_sl, tab_sr, S, R, xg, wg, out_s, out_r
):  # pragma: no cover - compiled
    """s(Θ) and L − s(Θ) at each Θ: table value plus Gauss–Legendre over the partial sub-interval."""
    for q in range(theta.shape[0]):
        j = _locate(tab_theta, theta[q])
        i = tab_seg[j]
        sig = theta[q] - breaks[i]
        out_s[q] = S[j] + _gl(coeffs, i, tab_sl[j], sig, xg, wg)
        out_r[q] = R[j + 1] + _gl(coeffs, i, sig, tab_sr[j], xg, wg)


@njit(cache=True)
def _theta_of_s(
    s_target, r_target, coeffs, breaks, tab_theta, tab_seg, tab_sl, tab_sr, S, R, xg, wg, out
):  # pragma: no cover - compiled
    """Θ with s(Θ) = s_target (or remaining arc R(Θ) = r_target, whichever is smaller).

    Newton's method on a bracket [Θ_j, Θ_{j+1}] of the arc-length table,
    falling back to bisection when a Newton step leaves the bracket or does
    not halve the residual.  The form measured from the nearer end of the
    path keeps Θ accurate where the path starts or ends at rest (s ∝ Θ³).
    """
    J = tab_theta.shape[0] - 1
    negR = -R
    for q in range(s_target.shape[0]):
        forward = s_target[q] <= r_target[q]
        if forward:
            j = _locate(S, s_target[q])
        else:
            j = _locate(negR, -r_target[q])
        if j > J - 1:
            j = J - 1
        i = tab_seg[j]
        lo = tab_theta[j]
        hi = tab_theta[j + 1]
        if forward:
            den = S[j + 1] - S[j]
            frac = (s_target[q] - S[j]) / den if den > 0.0 else 0.5
            ref = lo
        else:
            den = R[j] - R[j + 1]
            frac = 1.0 - (r_target[q] - R[j + 1]) / den if den > 0.0 else 0.5
            ref = hi
        frac = min(max(frac, 0.0), 1.0)
        x = lo + frac * (hi - lo)
        fprev = np.inf
        for _ in range(200):
            sig = x - breaks[i]
            if forward:
                fx = S[j] + _gl(coeffs, i, tab_sl[j], sig, xg, wg) - s_target[q]
            else:
                fx = r_target[q] - (R[j + 1] + _gl(coeffs, i, sig, tab_sr[j], xg, wg))
            if fx == 0.0:
                break
            if fx < 0.0:
                lo = x
            else:
                hi = x
            d = _speed(coeffs, i, sig)
            xn = x - fx / d if d > 0.0 else np.nan
            if not (lo < xn < hi) or abs(fx) > 0.5 * fprev:
                xn = 0.5 * (lo + hi)
            fprev = abs(fx)
            step = abs(xn - x)
            x = xn
            scale = abs(x - ref)
            if step <= 1e-15 * scale or hi - lo <= 1e-15 * scale or step == 0.0:
                break
        out[q] = x


SEGMENT_TABLE_WIDTH = 5 * _SUBDIVISIONS + 3
"""Columns of a row of :func:`segment_tables_into`: Θ (m + 1), σ_l (m), σ_r (m), S (m + 1), R (m + 1)."""

_M = _SUBDIVISIONS
_ZERO_SEG = np.zeros(_SUBDIVISIONS, dtype=np.int64)


@njit(cache=True)
def segment_tables_into(breaks, coeffs, tab, offset, first, end):  # pragma: no cover - compiled
    """Arc-length tables of segments ``first`` … ``end`` − 1 of a path that grows, one row of ``tab`` each.

    Row i holds, for segment i alone (``breaks``, ``coeffs`` as in :class:`QuinticPath`),
    the sub-intervals and Gauss–Legendre rule of :class:`ArcLength`: the nodes Θ, the
    sub-interval ends σ_l, σ_r and the arc lengths S (from the segment start) and R (to
    its end), so that a path can rebuild only the segments that change;
    ``offset[i + 1] = offset[i] + length of segment i`` (offset[first] is kept).
    """
    m = _M
    for i in range(first, end):
        start = breaks[i]
        h = breaks[i + 1] - start
        row = tab[i]
        for j in range(m):
            row[m + 1 + j] = h * (j / m)              # σ_l
            row[2 * m + 1 + j] = h * ((j + 1) / m)    # σ_r
        row[3 * m] = h
        for j in range(m):
            row[j] = start + row[m + 1 + j]           # Θ
        row[0] = start
        row[m] = breaks[i + 1]
        row[3 * m + 1] = 0.0                          # S, with the pieces kept in R's places
        for j in range(m):
            piece = _gl(coeffs, i, row[m + 1 + j], row[2 * m + 1 + j], _GL_X, _GL_W)
            row[4 * m + 2 + j] = piece
            row[3 * m + 2 + j] = row[3 * m + 1 + j] + piece
        row[5 * m + 2] = 0.0                          # R
        for j in range(m - 1, -1, -1):
            row[4 * m + 2 + j] = row[4 * m + 3 + j] + row[4 * m + 2 + j]
        offset[i + 1] = offset[i] + row[4 * m + 1]


@njit(cache=True)
def segment_theta(breaks, coeffs, tab, i, s, remaining, buf):  # pragma: no cover - compiled
    """Θ on segment i at arc length ``s`` from its start and ``remaining`` to its end [m] (the nearer one is used).

    The inverse of :class:`ArcLength` (``_theta_of_s``) on the row of
    :func:`segment_tables_into`; ``buf`` is scratch of 3 floats.
    """
    row = tab[i]
    buf[0] = s
    buf[1] = remaining
    _theta_of_s(buf[0:1], buf[1:2], coeffs[i : i + 1], breaks[i : i + 2], row[0 : _M + 1], _ZERO_SEG,
                row[_M + 1 : 2 * _M + 1], row[2 * _M + 1 : 3 * _M + 1], row[3 * _M + 1 : 4 * _M + 2],
                row[4 * _M + 2 : 5 * _M + 3], _GL_X, _GL_W, buf[2:3])
    return buf[2]


class ArcLength:
    """Arc length s(Θ) = ∫ |p'(Θ)| dΘ of a :class:`QuinticPath` and its inverse.

    Parameters
    ----------
    path : QuinticPath
        The path (way-point k at Θ = k for planner paths).
    subdivisions : int
        Sub-intervals per segment of the table (each integrated with a
        10-point Gauss–Legendre rule); the default 8 gives a relative error
        of about 1e-14 for planner paths.

    Attributes
    ----------
    path : QuinticPath
    length : float
        Total length L of the path [m].
    theta_table, s_table : ndarray
        Θ and s at the table nodes (every break is a node).

    Notes
    -----
    The integrand |p'| is smooth on each segment also at a rest point, where
    p' ∝ (Θ − Θ_r)² and |p'| = (Θ − Θ_r)²·|q(Θ)| with q ≠ 0.  The remaining
    arc length R(Θ) = L − s(Θ) is accumulated from the end, so that Θ(s) can
    be found accurately near the end of the path as well
    (:meth:`theta_from_ends`).
    """

    def __init__(self, path: QuinticPath, subdivisions: int = _SUBDIVISIONS) -> None:
        if not isinstance(path, QuinticPath):
            raise PlanningError(f"path must be a QuinticPath, got {type(path).__name__}", field="path")
        if isinstance(subdivisions, bool) or not isinstance(subdivisions, (int, np.integer)) or subdivisions < 1:
            raise PlanningError(f"subdivisions must be an integer >= 1, got {subdivisions!r}", field="subdivisions")
        self.path = path
        m = int(subdivisions)
        self._coeffs = np.ascontiguousarray(path.coeffs, dtype=float)
        self._breaks = np.ascontiguousarray(path.breaks, dtype=float)
        n_seg = path.n_segments
        h = np.diff(self._breaks)
        frac = np.arange(m + 1) / m
        sl = (h[:, None] * frac[None, :-1]).ravel()
        sr = (h[:, None] * frac[None, 1:]).ravel()
        sr[m - 1 :: m] = h  # exact segment ends
        seg = np.repeat(np.arange(n_seg), m)
        theta = np.append(self._breaks[seg] + sl, self._breaks[-1])
        theta[::m] = self._breaks  # breaks are exact nodes
        pieces = np.array([_gl(self._coeffs, seg[j], sl[j], sr[j], _GL_X, _GL_W) for j in range(seg.size)])
        self._seg = seg.astype(np.int64)
        self._sl = sl
        self._sr = sr
        self.theta_table = theta
        self.s_table = np.concatenate([[0.0], np.cumsum(pieces)])
        self._r_table = np.concatenate([np.cumsum(pieces[::-1])[::-1], [0.0]])
        self.length = float(self.s_table[-1])
        self._scalar_buf = np.zeros(3)
        #: the arrays the compiled kernels ``_s_of_theta`` / ``_theta_of_s`` take, in their order
        self.tables = (self._coeffs, self._breaks, self.theta_table, self._seg, self._sl, self._sr,
                       self.s_table, self._r_table, _GL_X, _GL_W)
        for arr in (self.theta_table, self.s_table, self._r_table):
            arr.setflags(write=False)

    def __repr__(self) -> str:
        return f"ArcLength(length={self.length:.6g} m, theta=[{self.path.theta_start:g}, {self.path.theta_end:g}])"

    def speed(self, theta: ArrayLike) -> NDArray[np.float64]:
        """|p'(Θ)| [m per unit Θ], the path speed of eq. (23)."""
        return np.linalg.norm(self.path.evaluate(theta, 1), axis=-1)

    def s(self, theta: ArrayLike) -> NDArray[np.float64]:
        """Arc length s(Θ) from the start of the path [m].

        Parameters
        ----------
        theta : float or array_like
            Path variable within [theta_start, theta_end].

        Returns
        -------
        ndarray, shape of ``theta``

        Raises
        ------
        PlanningError
            If a Θ is outside the path or not finite.
        """
        return self._both(theta)[0]

    def remaining(self, theta: ArrayLike) -> NDArray[np.float64]:
        """Arc length L − s(Θ) still to go to the end of the path [m] (accurate near the end)."""
        return self._both(theta)[1]

    def theta(self, s: ArrayLike) -> NDArray[np.float64]:
        """Inverse Θ(s): the path variable at arc length ``s`` [m].

        Parameters
        ----------
        s : float or array_like
            Arc length within [0, length] (values within 1e-12·length
            outside are clipped).

        Returns
        -------
        ndarray, shape of ``s``

        Raises
        ------
        PlanningError
            If an ``s`` is not finite or outside [0, length].
        """
        s_arr = self._checked_s(s, "s")
        return self.theta_from_ends(s_arr, self.length - s_arr)

    def theta_scalar(self, s: float) -> float:
        """Θ(s) for one arc length [m], clipped to [0, length]: the unchecked fast path of :meth:`theta`."""
        s = min(max(float(s), 0.0), self.length)
        buf = self._scalar_buf
        buf[0], buf[1] = s, self.length - s
        _theta_of_s(buf[:1], buf[1:2], *self.tables, buf[2:3])
        return min(max(float(buf[2]), self.path.theta_start), self.path.theta_end)

    def theta_from_ends(self, s: ArrayLike, remaining: ArrayLike) -> NDArray[np.float64]:
        """Θ at the point with arc length ``s`` from the start and ``remaining`` to the end.

        The smaller of the two distances is used, so that Θ is accurate to
        a relative 1e-15 of its distance to the nearer end, where s ∝ Θ³.

        Parameters
        ----------
        s, remaining : array_like, same shape
            Arc lengths [m]; ``s + remaining`` should be :attr:`length`.

        Returns
        -------
        ndarray, shape of ``s``
        """
        s_arr = self._checked_s(s, "s")
        r_arr = self._checked_s(remaining, "remaining")
        if s_arr.shape != r_arr.shape:
            raise PlanningError(f"s and remaining must have the same shape, got {s_arr.shape} and {r_arr.shape}",
                                field="remaining")
        out = np.empty(s_arr.size)
        _theta_of_s(np.ascontiguousarray(s_arr.ravel()), np.ascontiguousarray(r_arr.ravel()), *self.tables, out)
        np.clip(out, self.path.theta_start, self.path.theta_end, out=out)
        return out.reshape(s_arr.shape)

    # -- internals ---------------------------------------------------------------------------

    def _both(self, theta: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = np.asarray(theta, dtype=float)
        inside = (t >= self.path.theta_start) & (t <= self.path.theta_end)
        if not np.all(inside):
            bad = np.ravel(t[~inside] if t.ndim else t)[0]
            raise PlanningError(
                f"theta must lie in [{self.path.theta_start!r}, {self.path.theta_end!r}], got {float(bad)!r}",
                field="theta"
            )
        flat = np.ascontiguousarray(t.ravel())
        out_s = np.empty(flat.size)
        out_r = np.empty(flat.size)
        _s_of_theta(flat, *self.tables, out_s, out_r)
        return out_s.reshape(t.shape), out_r.reshape(t.shape)

    def _checked_s(self, s: ArrayLike, name: str) -> NDArray[np.float64]:
        arr = np.asarray(s, dtype=float)
        tol = 1e-12 * max(self.length, 1.0)
        ok = (arr >= -tol) & (arr <= self.length + tol)  # False for NaN
        if not np.all(ok):
            bad = np.ravel(arr[~ok] if arr.ndim else arr)[0]
            raise PlanningError(f"{name} must lie in [0, {self.length!r}] m (the path length), got {float(bad)!r}", field=name)
        return np.clip(arr, 0.0, self.length)


# ---------------------------------------------------------------------------------------------
# Eq. (22) and (23)
# ---------------------------------------------------------------------------------------------


def theta_rate(path: QuinticPath, theta: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Θ̇ = u_d / |p'(Θ)|, eq. (23).

    Parameters
    ----------
    path : QuinticPath
    theta : float or array_like
        Path variable.
    u : float or array_like
        Surge speed u_d [m/s], broadcast against ``theta``.

    Returns
    -------
    ndarray
        Θ̇ [1/s]; ``inf`` where p'(Θ) = 0 and u > 0 (a rest point: this is
        why the timing is integrated in arc length, see the module notes).
    """
    n = np.linalg.norm(path.evaluate(theta, 1), axis=-1)
    u_arr = np.asarray(u, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(n > 0.0, u_arr / np.where(n > 0.0, n, 1.0), np.where(u_arr > 0.0, np.inf, 0.0))


def theta_rate_planar(path: QuinticPath, theta: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Θ̇ = u_d / (cos ψ_d x' + sin ψ_d y'), eq. (22), the 2D maneuver.

    ψ_d = atan2(y', x') (eq. (22) prints arctan of the ratio).  On a planar
    path (z' = 0) the denominator equals √(x'² + y'²) = |p'|, so this is
    eq. (23); on a path with z' ≠ 0 it is not (it ignores z').

    Parameters
    ----------
    path : QuinticPath
    theta : float or array_like
    u : float or array_like
        Surge speed u_d [m/s].

    Returns
    -------
    ndarray
        Θ̇ [1/s] (``inf`` where x' = y' = 0).
    """
    d = path.evaluate(theta, 1)
    psi = np.arctan2(d[..., 1], d[..., 0])
    den = np.cos(psi) * d[..., 0] + np.sin(psi) * d[..., 1]
    u_arr = np.asarray(u, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0.0, u_arr / np.where(den > 0.0, den, 1.0), np.where(u_arr > 0.0, np.inf, 0.0))


# ---------------------------------------------------------------------------------------------
# Piecewise Hermite time law s(t)
# ---------------------------------------------------------------------------------------------


def _falling(i: int, k: int) -> float:
    """i·(i − 1)·…·(i − k + 1), the factor of the k-th derivative of x^i."""
    out = 1.0
    for m in range(k):
        out *= i - m
    return out


_HERMITE_CACHE: dict[tuple[int, float, float], NDArray[np.float64]] = {}


def _hermite_inverse(order: int, a: float, b: float) -> NDArray[np.float64]:
    """Inverse of the confluent Vandermonde matrix: data (f^(k)(a), f^(k)(b)), k ≤ order → coefficients."""
    key = (order, a, b)
    if key not in _HERMITE_CACHE:
        deg = 2 * order + 1
        A = np.zeros((deg + 1, deg + 1))
        for k in range(order + 1):
            for i in range(k, deg + 1):
                A[k, i] = _falling(i, k) * a ** (i - k)
                A[order + 1 + k, i] = _falling(i, k) * b ** (i - k)
        inv = np.linalg.inv(A)
        # The Taylor coefficients at an expansion point 0 are the data there divided by k!:
        # set those rows exactly, so that a knot at rest gives exactly zero derivatives.
        for k in range(order + 1):
            for end, col0 in ((a, 0), (b, order + 1)):
                if end == 0.0:
                    inv[k] = 0.0
                    inv[k, col0 + k] = 1.0 / math.factorial(k)
        inv.setflags(write=False)
        _HERMITE_CACHE[key] = inv
    return _HERMITE_CACHE[key]


@njit(cache=True)
def _hermite_coeffs(D, h, inv_left, inv_right, cl, cr):  # pragma: no cover - compiled
    """Piece coefficients expanded at the left (τ) and right (τ − 1) knot, relative to the knot's s."""
    K = h.shape[0]
    n1 = D.shape[1]
    w = 2 * n1
    data = np.empty(w)
    for j in range(K):
        sc = 1.0
        for k in range(n1):
            data[k] = D[j, k] * sc
            data[n1 + k] = D[j + 1, k] * sc
            sc *= h[j]
        ds = D[j + 1, 0] - D[j, 0]
        data[0] = 0.0
        data[n1] = ds
        for i in range(w):
            acc = 0.0
            for k in range(w):
                acc += inv_left[i, k] * data[k]
            cl[j, i] = acc
        data[0] = -ds
        data[n1] = 0.0
        for i in range(w):
            acc = 0.0
            for k in range(w):
                acc += inv_right[i, k] * data[k]
            cr[j, i] = acc


@njit(cache=True)
def _hermite_eval(tq, tk, h, base_l, base_r, cl, cr, m, falling, out):  # pragma: no cover - compiled
    """m-th derivative (m = 0: base + value) of the piecewise Hermite law at times tq."""
    K = h.shape[0]
    deg = cl.shape[1] - 1
    for q in range(tq.shape[0]):
        t = tq[q]
        j = np.searchsorted(tk, t, side="right") - 1
        if j < 0:
            j = 0
        if j > K - 1:
            j = K - 1
        tau = (t - tk[j]) / h[j]
        if tau < 0.0:
            tau = 0.0
        if tau > 1.0:
            tau = 1.0
        if m > 0 and (t < tk[0] or t > tk[K]):
            out[q] = 0.0
            continue
        if m > deg:
            out[q] = 0.0
            continue
        right = tau > 0.5
        x = tau - 1.0 if right else tau
        acc = 0.0
        for i in range(deg, m - 1, -1):
            ci = cr[j, i] if right else cl[j, i]
            acc = acc * x + ci * falling[i]
        if m == 0:
            out[q] = (base_r[j + 1] if right else base_l[j]) + acc
        else:
            out[q] = acc / h[j] ** m


class TimeLaw:
    """Arc length s(t) along a path: a C^n piecewise Hermite polynomial in time.

    Parameters
    ----------
    t : array_like, shape (K + 1,)
        Knot times [s], strictly increasing, K >= 1.
    derivatives : array_like, shape (K + 1, n + 1)
        s and its first n time derivatives at the knots
        ([m, m/s, m/s², …]); n >= 1.

    Attributes
    ----------
    t : ndarray, shape (K + 1,)
    derivatives : ndarray, shape (K + 1, n + 1)
    order : int
        n: s is n times continuously differentiable; each piece is the
        polynomial of degree 2n + 1 matching the knot data at both ends.
    t_start, t_end : float
        First and last knot [s].
    length : float
        s at the last knot [m] (the end of the time law).

    Notes
    -----
    Outside [t_start, t_end] the law is held at its end values with zero
    derivatives.  Each piece is stored twice, expanded at its left and at its
    right knot relative to the knot's s, and evaluated from the nearer knot:
    s and the distance still to go, :meth:`remaining`, keep full relative
    accuracy next to a knot where the vehicle is at rest.
    """

    def __init__(self, t: ArrayLike, derivatives: ArrayLike) -> None:
        tk = np.array(t, dtype=float)
        D = np.array(derivatives, dtype=float)
        if tk.ndim != 1 or tk.size < 2:
            raise PlanningError(f"t must have shape (K + 1,) with K >= 1, got {tk.shape}", field="t")
        if D.ndim != 2 or D.shape[0] != tk.size or D.shape[1] < 2:
            raise PlanningError(f"derivatives must have shape ({tk.size}, n + 1) with n >= 1, got {D.shape}", field="derivatives")
        if not (np.all(np.isfinite(tk)) and np.all(np.isfinite(D))):
            raise PlanningError("t and derivatives must be finite",
                                field="t" if not np.all(np.isfinite(tk)) else "derivatives")
        bad = np.flatnonzero(np.diff(tk) <= 0.0)
        if bad.size:
            i = int(bad[0])
            raise PlanningError(f"knot times must increase strictly: t[{i}] = {float(tk[i])!r} >= t[{i + 1}] = {float(tk[i + 1])!r}",
                                field="t")
        n = D.shape[1] - 1
        self.order = n
        self.t = tk
        self.derivatives = D
        h = np.diff(tk)
        self._h = h
        self._cl = np.empty((h.size, 2 * n + 2))
        self._cr = np.empty((h.size, 2 * n + 2))
        _hermite_coeffs(
            np.ascontiguousarray(D),
            h,
            np.ascontiguousarray(_hermite_inverse(n, 0.0, 1.0)),
            np.ascontiguousarray(_hermite_inverse(n, -1.0, 0.0)),
            self._cl,
            self._cr,
        )
        self.length = float(D[-1, 0])
        self._s = D[:, 0].copy()
        self._rem = self.length - self._s
        self._rem[-1] = 0.0
        self._neg_rem = -self._rem
        for arr in (self.t, self.derivatives, self._cl, self._cr, self._s, self._rem, self._neg_rem):
            arr.setflags(write=False)

    @property
    def t_start(self) -> float:
        """First knot time [s]."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Last knot time [s] (the vehicle is at rest from here on for a speed profile)."""
        return float(self.t[-1])

    @property
    def duration(self) -> float:
        """t_end − t_start [s]."""
        return self.t_end - self.t_start

    def __repr__(self) -> str:
        return (
            f"TimeLaw(order={self.order}, knots={self.t.size}, t=[{self.t_start:g}, {self.t_end:g}] s, "
            f"s=[{self._s[0]:g}, {self.length:g}] m)"
        )

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> NDArray[np.float64]:
        """s(t) or its ``derivative``-th time derivative.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s], any values (held outside [t_start, t_end]).
        derivative : int
            0 … 2n + 1 (zero above that).

        Returns
        -------
        ndarray, shape of ``t``
            [m], [m/s], [m/s²], …
        """
        if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)) or derivative < 0:
            raise PlanningError(f"derivative must be an integer >= 0, got {derivative!r}", field="derivative")
        return self._eval(t, int(derivative), self._s)

    def remaining(self, t: ArrayLike) -> NDArray[np.float64]:
        """length − s(t) [m], accurate also as it approaches 0 at the end."""
        return -self._eval(t, 0, self._neg_rem)

    def _eval(self, t: ArrayLike, m: int, base: NDArray[np.float64]) -> NDArray[np.float64]:
        ta = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(ta)):
            raise PlanningError("t must be finite", field="t")
        flat = np.ascontiguousarray(ta.ravel())
        out = np.empty(flat.size)
        deg = 2 * self.order + 1
        falling = np.array([_falling(i, m) for i in range(deg + 1)])
        _hermite_eval(flat, self.t, self._h, base, base, self._cl, self._cr, m, falling, out)
        return out.reshape(ta.shape)


# ---------------------------------------------------------------------------------------------
# Speed profile (§VI)
# ---------------------------------------------------------------------------------------------


def braking_factor(order: int) -> float:
    """c_n = (2n − 1)! / ((n − 1)!² 4ⁿ⁻¹), peak rate of the smoothstep of degree 2n − 1.

    A stop whose speed follows u0·(1 − smoothstep(τ)), τ = t/t_b, has peak
    deceleration c_n u0 / t_b.  c_2 = 3/2, c_3 = 15/8 (the quintic of
    §III-A), c_4 = 35/16.
    """
    n = _checked_order(order)
    return math.factorial(2 * n - 1) / (math.factorial(n - 1) ** 2 * 4 ** (n - 1))


def braking_distance(
    u0: ArrayLike, decel: float = DEFAULT_DECEL, order: int = DEFAULT_FILTER_ORDER
) -> NDArray[np.float64]:
    """Distance c_n u0² / (2 a_max) of a smooth stop from speed u0 [m].

    The stop lasts t_b = c_n u0 / a_max and covers u0 t_b / 2; for the default
    order 3, t_b = 15 u0 / (8 a_max) and the distance is 15 u0² / (16 a_max).

    Parameters
    ----------
    u0 : float or array_like
        Speed at the start of the stop [m/s].
    decel : float
        Peak deceleration a_max [m/s²], > 0.
    order : int
        Filter order n (see :class:`SpeedProfile`).
    """
    a = _positive(decel, "decel")
    u = np.asarray(u0, dtype=float)
    return braking_factor(order) * u * u / (2.0 * a)


@njit(cache=True, forceinline=True)
def _rhs(y, j, s_knots, u_knots, slopes, gains, cap, out):  # pragma: no cover - compiled
    """(s, u, u̇, …)' for the filter (d/dt + ω)ⁿ u = ωⁿ u_tgt(s); gains[k] = C(n, k) ω^(n−k).

    u_tgt is linear on [s_knots[j], s_knots[j+1]] with slope slopes[j]; the hinge term
    continues it correctly past s_knots[j+1] (a knot crossed within one RK4 step).  The
    arrays carry one padding knot far beyond the end, with zero slopes after the last knot.
    u_tgt is held below ``cap``, the speed from which the braking stop still fits in the
    distance left at the start of the RK4 step (:func:`_rk4_until_brake`).
    """
    n = y.shape[0] - 1
    x = y[0]
    ut = u_knots[j] + slopes[j] * (x - s_knots[j]) + (slopes[j + 1] - slopes[j]) * max(x - s_knots[j + 1], 0.0)
    if ut > cap:
        ut = cap
    for i in range(n):
        out[i] = y[i + 1]
    acc = gains[0] * (ut - y[1])
    for k in range(1, n):
        acc -= gains[k] * y[k + 1]
    out[n] = acc


@njit(cache=True)
def _rk4_until_brake(y0, dt, max_steps, s_knots, u_knots, slopes, gains, length, kbrake):  # pragma: no cover
    """RK4 on (s, u, u̇, …) until the braking condition holds; returns (states, n_rows, triggered)."""
    m = y0.shape[0]
    Y = np.empty((max_steps + 1, m))
    y = y0.copy()
    for i in range(m):  # element loops here and below: a row assignment compiles a broadcast check
        Y[0, i] = y[i]
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    last = s_knots.shape[0] - 2  # index of the last real knot
    j = 0
    for k in range(max_steps):
        if length - y[0] <= kbrake * y[1] * y[1]:
            return Y, k + 1, True
        # the braking-curve speed √((L − s) / kbrake): the target is held below it, so that on a
        # stretch shorter than the braking distance of the requested speed the filter aims lower
        # instead of braking while it still accelerates hard (the stop then rose far above the
        # request: 63 m/s for 30 m/s over 10 km).  Evaluated at the step's start: a profile that
        # cruises at its target when it brakes never meets it (the paper's mission is unchanged).
        cap = math.sqrt((length - y[0]) / kbrake)
        while j < last and s_knots[j + 1] <= y[0]:
            j += 1
        _rhs(y, j, s_knots, u_knots, slopes, gains, cap, k1)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * dt * k1[i]
        _rhs(tmp, j, s_knots, u_knots, slopes, gains, cap, k2)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * dt * k2[i]
        _rhs(tmp, j, s_knots, u_knots, slopes, gains, cap, k3)
        for i in range(m):
            tmp[i] = y[i] + dt * k3[i]
        _rhs(tmp, j, s_knots, u_knots, slopes, gains, cap, k4)
        for i in range(m):
            tmp[i] = y[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if tmp[0] >= length:  # would pass the end: brake from here
            return Y, k + 1, True
        for i in range(m):
            y[i] = tmp[i]
            Y[k + 1, i] = tmp[i]
    return Y, max_steps + 1, False


class SpeedProfile:
    """Surge-speed profile u_d(t) from per-way-point speeds, and the time law s(t) (§VI).

    Implements the rule of the module notes: stretches from rest to rest
    split at zero-speed way-points, a target speed linear in arc length, a
    critically damped filter of order ``filter_order`` and a smooth braking
    stop that ends exactly at every rest way-point.

    Parameters
    ----------
    path : QuinticPath
        The path; way-point k at ``path.waypoint_theta[k]``.
    speeds : array_like, shape (n,)
        Desired surge speed at each way-point [m/s] (Table I, row u), finite
        and >= 0; zero marks a stop.  The first and last way-point are always
        stops.
    t0 : float
        Time at which the vehicle sets off from the first way-point [s].
    omega_f : float
        Natural frequency ω_f of the filter [rad/s], > 0.
    decel : float
        Peak deceleration a_max of a braking stop [m/s²], > 0.
    dt : float
        Step of the fine RK4 grid [s], > 0 (take at most T/10 for a
        reference sampled with period T).  Every 10th state is a knot of
        the time law.
    filter_order : int
        Order n of the filter, 2 … 6; the time law is C^n (see the module
        notes for the default 3).
    arc : ArcLength, optional
        Arc-length table of ``path`` (built if not given).
    first_index : int
        Index of the path's first way-point in the mission, used in error
        messages only.

    Attributes
    ----------
    path, arc : QuinticPath, ArcLength
    speeds : ndarray, shape (n,)
        As given.
    waypoint_s : ndarray, shape (n,)
        Arc length of each way-point [m].
    stretches : tuple of (int, int)
        First and last way-point (path indices) of each stretch.
    targets : tuple of ndarray
        Way-point target speeds of each stretch after the zero-speed rule
        [m/s].
    stretch_times : ndarray, shape (n_stretch, 3)
        Start, braking-switch and end time of each stretch [s].
    braking_scales : ndarray, shape (n_stretch,)
        Factor applied to t_b = 2 (L − s0)/u0 (1 unless ṡ would become
        negative).
    time_law : TimeLaw
        s(t); ṡ(t) is u_d(t).

    Raises
    ------
    PlanningError
        If a speed is negative or not finite (naming the way-point), a
        stretch has only zero speeds (naming its way-points), or a setting is
        out of range (naming it).

    Examples
    --------
    >>> from auvtrack.planning.online import plan_path
    >>> path = plan_path([(0, 0, 0), (50, 0, 0), (100, 20, 0)])
    >>> profile = SpeedProfile(path, [0.0, 1.0, 0.0])
    >>> float(profile.speed(0.0)), float(profile.speed(profile.t_end))
    (0.0, 0.0)
    """

    def __init__(
        self,
        path: QuinticPath,
        speeds: ArrayLike,
        *,
        t0: float = 0.0,
        omega_f: float = DEFAULT_OMEGA_F,
        decel: float = DEFAULT_DECEL,
        dt: float = DEFAULT_DT,
        filter_order: int = DEFAULT_FILTER_ORDER,
        arc: ArcLength | None = None,
        first_index: int = 0,
    ) -> None:
        if not isinstance(path, QuinticPath):
            raise PlanningError(f"path must be a QuinticPath, got {type(path).__name__}", field="path")
        self.path = path
        self.arc = ArcLength(path) if arc is None else arc
        self.omega_f = _positive(omega_f, "omega_f")
        self.decel = _positive(decel, "decel")
        self.dt = _positive(dt, "dt")
        self.filter_order = _checked_order(filter_order)
        t_start = _finite(t0, "t0")
        n_wp = path.waypoints.shape[0]
        u = _checked_speeds(speeds, n_wp, first_index)
        self.speeds = u
        self.waypoint_s = self.arc.s(path.waypoint_theta)
        self.waypoint_s[0] = 0.0
        self.waypoint_s[-1] = self.arc.length
        self.waypoint_s.setflags(write=False)
        rest = [0] + [i for i in range(1, n_wp - 1) if u[i] == 0.0] + [n_wp - 1]
        stretches = list(zip(rest[:-1], rest[1:]))
        targets = []
        for a, b in stretches:
            tgt = u[a : b + 1].copy()
            if tgt[0] == 0.0:
                tgt[0] = u[a + 1]
            if tgt[-1] == 0.0:
                tgt[-1] = u[b - 1]
            if not np.any(tgt > 0.0):
                raise PlanningError(
                    f"way-points {a + first_index} to {b + first_index}: all speeds are zero, the vehicle "
                    "could never move between them (give a speed > 0 to one of them)", field="speeds"
                )
            tgt.setflags(write=False)
            targets.append(tgt)
        self.stretches = tuple(stretches)
        self.targets = tuple(targets)

        n = self.filter_order
        gains = np.array([math.comb(n, k) * self.omega_f ** (n - k) for k in range(n)], dtype=float)
        kbrake = braking_factor(n) / (2.0 * self.decel)
        t_list: list[NDArray[np.float64]] = []
        y_list: list[NDArray[np.float64]] = []
        times = []
        scales = []
        t_cur = t_start
        for (a, b), tgt in zip(stretches, targets):
            s_base = self.waypoint_s[a]
            s_knots = self.waypoint_s[a : b + 1] - s_base
            length = float(self.waypoint_s[b] - s_base)
            ts, ys, t_sw, t_b, lam = self._stretch(t_cur, s_knots, tgt, length, gains, kbrake, a, b, first_index)
            ys[:, 0] += s_base
            ys[-1, 0] = self.waypoint_s[b]
            if t_list:  # drop the duplicate knot at the junction (same time, same rest state)
                ts, ys = ts[1:], ys[1:]
            t_list.append(ts)
            y_list.append(ys)
            times.append((t_cur, t_sw, t_sw + t_b))
            scales.append(lam)
            t_cur = t_sw + t_b
        self.time_law = TimeLaw(np.concatenate(t_list), np.concatenate(y_list))
        self.stretch_times = np.array(times)
        self.braking_scales = np.array(scales)
        self.stretch_times.setflags(write=False)
        self.braking_scales.setflags(write=False)

    @property
    def t_start(self) -> float:
        """Time the vehicle sets off [s]."""
        return self.time_law.t_start

    @property
    def t_end(self) -> float:
        """Time the vehicle comes to rest at the last way-point [s]."""
        return self.time_law.t_end

    def speed(self, t: ArrayLike) -> NDArray[np.float64]:
        """u_d(t) = ṡ(t) [m/s]."""
        return self.time_law.evaluate(t, 1)

    def target(self, s: ArrayLike) -> NDArray[np.float64]:
        """Unfiltered target speed u_tgt(s) at arc length ``s`` [m/s].

        At a rest way-point shared by two stretches the value of the stretch
        that starts there is returned.
        """
        s_arr = np.asarray(s, dtype=float)
        out = np.zeros(s_arr.shape)
        for (a, b), tgt in zip(self.stretches, self.targets):
            lo, hi = self.waypoint_s[a], self.waypoint_s[b]
            is_last = b == self.path.waypoints.shape[0] - 1
            sel = (s_arr >= lo) & ((s_arr < hi) | (is_last & (s_arr <= hi)))
            out[sel] = np.interp(s_arr[sel], self.waypoint_s[a : b + 1], tgt)
        return out

    def _stretch(self, t0, s_knots, tgt, length, gains, kbrake, a, b, first_index):
        """Integrate one stretch: RK4 with the filter, then the braking polynomial."""
        n = self.filter_order
        dt = self.dt
        y = np.zeros(n + 1)
        blocks = []
        total = 0
        # buffer for the expected number of steps: cruise at the slowest target plus filter settling
        expected = (length / float(np.min(tgt[tgt > 0.0])) + 4.0 * n / self.omega_f) / dt
        chunk = int(min(max(1.25 * expected, 1000.0), _CHUNK_STEPS))
        sk, uk, slopes = target_arrays(s_knots, tgt, length)
        while True:
            Y, rows, triggered = _rk4_until_brake(y, dt, chunk, sk, uk, slopes, gains, length, kbrake)
            block = Y[:rows]
            blocks.append(block if not blocks else block[1:])
            total += rows - 1
            if triggered:
                break
            if total >= _MAX_TOTAL_STEPS:
                raise PlanningError(
                    f"way-points {a + first_index} to {b + first_index}: the speed profile did not reach the end "
                    f"of the stretch within {total * dt:.6g} s; are the speeds too small?", field="speeds"
                )
            y = Y[rows - 1].copy()
        ys = np.concatenate(blocks)
        ts = t0 + dt * np.arange(ys.shape[0])
        # keep every _KNOT_STRIDE-th state as a knot, and the switch state
        keep = np.zeros(ys.shape[0], dtype=bool)
        keep[::_KNOT_STRIDE] = True
        keep[-1] = True
        ts, ys = ts[keep], ys[keep]
        t_b, lam = plan_stop(ys[-1], length, f"way-points {a + first_index} to {b + first_index}")
        end = np.zeros(n + 1)
        end[0] = length
        ts = np.append(ts, ts[-1] + t_b)
        ys = np.vstack([ys, end])
        return ts, ys, float(ts[-2]), float(t_b), float(lam)


class StretchLaw:
    """The time law of one stretch (rest to rest), computed knot by knot: the streaming form of :class:`SpeedProfile`.

    The same rule and the same kernels as :class:`SpeedProfile` (RK4 of the filter on
    the fine grid, a knot every ``_KNOT_STRIDE`` steps and at the braking switch, the
    stop of :func:`plan_stop`), advanced only as far as it is asked for, so that the
    course ahead (way-points, their speeds, the length of the stretch) may still
    change.  With an unchanged course it gives the knots of the batch profile.

    Parameters
    ----------
    t0 : float
        Time the stretch starts, at rest [s].
    gains, kbrake : ndarray, float
        Filter gains C(n, k) ω^(n−k) and c_n / (2 a_max), as in :class:`SpeedProfile`.
    dt : float
        Fine RK4 step [s].
    label : object
        Names the stretch in error messages (its ``str()``, formatted only then).

    Attributes
    ----------
    t : list of float
        Knot times [s].
    y : list of ndarray
        States (s, ṡ, s̈, …) at the knots, s from the start of the stretch [m].
    complete : bool
        True once the stop is planned: the last knot is the rest at the stretch end.
    t0 : float
        Time the stretch starts [s] (``t`` may have forgotten its first knots, see
        :meth:`forget_before`).
    """

    def __init__(self, t0: float, gains: NDArray[np.float64], kbrake: float, dt: float, label: object) -> None:
        self.gains = gains
        self.kbrake = kbrake
        self.dt = dt
        self.label = label
        n1 = gains.shape[0] + 1
        self.t0 = float(t0)
        self.t = [float(t0)]
        self.y = [np.zeros(n1)]
        self.complete = False
        self._origin = float(t0)   # knot times are origin + dt·k
        self._k = 0                # fine steps from the origin to the last knot
        self._course = None

    def set_course(self, s_knots: NDArray[np.float64], targets: NDArray[np.float64], length: float) -> None:
        """The course ahead: way-point arc lengths from the stretch start [m], their target speeds [m/s], and
        the length of the stretch [m].

        ``s_knots`` may start at any way-point of the stretch at or before the
        current position (the ones passed are not needed).
        """
        self._course = (target_arrays(s_knots, targets, length), float(length))

    def set_target_arrays(self, sk: NDArray[np.float64], uk: NDArray[np.float64], slopes: NDArray[np.float64],
                          length: float) -> None:
        """:meth:`set_course` with the course already as :func:`target_arrays` gives it."""
        self._course = ((sk, uk, slopes), float(length))

    def rewind(self, t_keep: float) -> None:
        """Forget the knots after the first knot at or after ``t_keep`` [s], to recompute them on a new course.

        If ``t_keep`` falls inside the braking stop, the stop is cut there: a knot at
        ``t_keep`` with the stop's state (the piece up to it is the same polynomial),
        from which the filter resumes; after the stop, the filter resumes from rest
        at ``t_keep``.
        """
        ts = self.t
        if self.complete and ts[-1] <= t_keep:  # at rest after the stop
            if ts[-1] < t_keep:
                ts.append(float(t_keep))
                self.y.append(self.y[-1].copy())
            self._restart_at_last()
            return
        j = bisect_left(ts, t_keep)  # first knot at or after t_keep
        if j >= len(ts):
            return
        if self.complete and j == len(ts) - 1 and j >= 1:  # inside the stop piece
            state = hermite_state(ts[j - 1], self.y[j - 1], ts[j], self.y[j], t_keep)
            del ts[j:], self.y[j:]
            ts.append(float(t_keep))
            self.y.append(state)
            self._restart_at_last()
            return
        del ts[j + 1:], self.y[j + 1:]
        self.complete = False
        self._k = int(round((ts[-1] - self._origin) / self.dt))

    def forget_before(self, t: float) -> None:
        """Forget the knots before the piece that contains ``t`` [s]: the law before t is no longer needed.

        The knots go in batches of ``_FORGET_BATCH``, so that the cost is O(1) per
        knot and the lists stay short however long the stretch is.
        """
        j = bisect_right(self.t, t) - 1
        if j >= _FORGET_BATCH:
            del self.t[:j], self.y[:j]

    def _restart_at_last(self) -> None:
        self.complete = False
        self._origin = self.t[-1]
        self._k = 0

    def extend(self) -> None:
        """Add the next knot (or the switch and the end of the stop)."""
        if self.complete:
            return
        (sk, uk, slopes), length = self._course
        y = self.y[-1]
        steps = _KNOT_STRIDE - self._k % _KNOT_STRIDE
        Y, rows, triggered = _rk4_until_brake(y, self.dt, steps, sk, uk, slopes, self.gains, length, self.kbrake)
        if rows > 1:
            self._k += rows - 1
            self.t.append(self._origin + self.dt * self._k)
            self.y.append(Y[rows - 1].copy())
        if self._k * self.dt > _MAX_TOTAL_STEPS * self.dt:  # pragma: no cover - absurdly slow profile
            raise PlanningError(f"{self.label}: the speed profile did not reach the end of the stretch", field="speeds")
        if triggered:
            t_b, _ = plan_stop(self.y[-1], length, self.label)
            end = np.zeros_like(y)
            end[0] = length
            self.t.append(self.t[-1] + t_b)
            self.y.append(end)
            self.complete = True

    def upto(self, t: float) -> None:
        """Extend until a knot at or after ``t`` [s] exists, or the stop is planned."""
        while self.t[-1] < t and not self.complete:
            self.extend()

    @property
    def t_end(self) -> float:
        """End of the stop [s] (inf while it is not planned)."""
        return self.t[-1] if self.complete else math.inf


class HermitePiece:
    """One piece of a :class:`TimeLaw` between two knots, with the law's coefficients and evaluation.

    Parameters
    ----------
    ta, tb : float
        Knot times [s], ta < tb.
    ya, yb : ndarray, shape (n + 1,)
        s and its first n derivatives at the knots [m, m/s, …].
    """

    def __init__(self, ta: float, ya: NDArray[np.float64], tb: float, yb: NDArray[np.float64]) -> None:
        n1 = ya.shape[0]
        order = n1 - 1
        D = np.empty((2, n1))
        D[0] = ya
        D[1] = yb
        self._h = np.array([tb - ta])
        self._tk = np.array([ta, tb])
        self._cl = np.empty((1, 2 * n1))
        self._cr = np.empty((1, 2 * n1))
        _hermite_coeffs(D, self._h, np.ascontiguousarray(_hermite_inverse(order, 0.0, 1.0)),
                        np.ascontiguousarray(_hermite_inverse(order, -1.0, 0.0)), self._cl, self._cr)
        deg = 2 * order + 1
        self._falling = [np.array([_falling(i, m) for i in range(deg + 1)]) for m in range(deg + 1)]
        self._s = np.array([ya[0], yb[0]])
        self._tq = np.empty(1)
        self._out = np.empty(1)
        self.order = order

    def value(self, t: float, m: int = 0, bases: NDArray[np.float64] | None = None) -> float:
        """m-th time derivative at ``t`` [s]; for m = 0 relative to the nearer knot plus its ``bases`` value.

        ``bases`` defaults to the knots' s; give (−(L − s_a), −(L − s_b)) and negate
        the result for the remaining arc length L − s(t), as :meth:`TimeLaw.remaining`.
        """
        self._tq[0] = t
        b = self._s if bases is None else bases
        _hermite_eval(self._tq, self._tk, self._h, b, b, self._cl, self._cr, m, self._falling[m], self._out)
        return float(self._out[0])

    def state(self, t: float) -> NDArray[np.float64]:
        """(s, ṡ, …, s^(n)) at ``t`` [s]."""
        return np.array([self.value(t, m) for m in range(self.order + 1)])


def hermite_state(ta: float, ya: NDArray[np.float64], tb: float, yb: NDArray[np.float64],
                  t: float) -> NDArray[np.float64]:
    """s and its first n derivatives at ``t`` on the time-law piece from (ta, ya) to (tb, yb)."""
    return HermitePiece(ta, ya, tb, yb).state(t)


def target_arrays(
    s_knots: NDArray[np.float64], targets: NDArray[np.float64], length: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Knots, values and slopes of the target speed u_tgt(s) as the RK4 kernel takes them.

    ``s_knots`` (arc length of the stretch's way-points from its start [m]) and
    ``targets`` [m/s] get one padding knot far beyond the end; the slopes are zero
    from the last real knot on, so u_tgt is held there.
    """
    return target_arrays_kernel(np.asarray(s_knots, dtype=float), np.asarray(targets, dtype=float), float(length))


@njit(cache=True)
def target_arrays_kernel(s_knots, targets, length):  # pragma: no cover - compiled
    """:func:`target_arrays` compiled (one call, not four NumPy ones, per change of course)."""
    n = s_knots.shape[0]
    sk = np.empty(n + 1)
    uk = np.empty(n + 1)
    slopes = np.zeros(n + 1)
    for i in range(n):
        sk[i] = s_knots[i]
        uk[i] = targets[i]
    sk[n] = s_knots[n - 1] + 1e6 * max(length, 1.0)
    uk[n] = targets[n - 1]
    for i in range(n - 1):
        slopes[i] = (targets[i + 1] - targets[i]) / (s_knots[i + 1] - s_knots[i])
    return sk, uk, slopes


def plan_stop(y_switch: NDArray[np.float64], length: float, label: str) -> tuple[float, float]:
    """Duration t_b of the braking stop from state ``y_switch`` = (s, ṡ, s̈, …) to (length, 0, …).

    t_b = λ · 2 (L − s0) / u0 with the factor λ closest to 1 that keeps ṡ >= 0
    (module notes, rule 4).  Returns (t_b [s], λ).  ``label`` names the stretch in
    the error raised when the stop cannot be planned.
    """
    d = length - y_switch[0]
    u0 = y_switch[1]
    if not (u0 > 0.0 and d > 0.0):
        raise PlanningError(f"{label}: braking started with speed {u0!r} m/s and {d!r} m to go; take a smaller dt",
                            field="dt")
    t_b0 = 2.0 * d / u0
    for lam in _braking_scales():
        t_b = lam * t_b0
        if _stop_is_monotone(y_switch, length, t_b):
            return float(t_b), float(lam)
    raise PlanningError(f"{label}: no braking time keeps the speed >= 0", field="dt")  # pragma: no cover - absurd state


def _braking_scales() -> list[float]:
    """Scale factors for t_b: 1, then 1.01^±k alternately, within [0.05, 8]."""
    out = [1.0]
    k = 1
    while True:
        up, down = 1.01**k, 1.01**-k
        if up > 8.0 and down < 0.05:
            return out
        if up <= 8.0:
            out.append(up)
        if down >= 0.05:
            out.append(down)
        k += 1


def _stop_is_monotone(y0: NDArray[np.float64], length: float, t_b: float) -> bool:
    """Whether the Hermite stop from state y0 to (length, 0, …) in t_b keeps ṡ >= 0."""
    n = y0.shape[0] - 1
    scale = t_b ** np.arange(n + 1)
    data = np.concatenate([y0 * scale, np.zeros(n + 1)])
    data[0] = 0.0
    data[n + 1] = length - y0[0]
    c = _hermite_inverse(n, 0.0, 1.0) @ data  # q(τ), ascending
    dq = np.polynomial.polynomial.polyder(c)  # q'(τ), root of order n at τ = 1
    factor = np.polynomial.polynomial.polypow([1.0, -1.0], n)
    g, _ = np.polynomial.polynomial.polydiv(dq, factor)
    tau = np.linspace(0.0, 1.0, 513)
    vals = np.polynomial.polynomial.polyval(tau, g)
    return bool(np.all(vals >= -1e-9 * max(abs(data[n + 1]), 1e-300)))


# ---------------------------------------------------------------------------------------------
# User-given u_d(t)
# ---------------------------------------------------------------------------------------------


def time_law_from_speed(
    length: float,
    u_d: Callable[[NDArray[np.float64]], ArrayLike] | tuple[ArrayLike, ArrayLike],
    *,
    t0: float | None = None,
    t_end: float | None = None,
    dt: float = DEFAULT_DT,
) -> TimeLaw:
    """Time law s(t) for a user-given surge speed u_d(t), integrated from s = 0 at the start.

    Parameters
    ----------
    length : float
        Length L of the path [m] (:attr:`ArcLength.length`).
    u_d : callable or (t_samples, u_samples)
        Either a vectorised function of time returning u_d [m/s], sampled on
        a grid of step ``dt`` from ``t0`` (default 0) to ``t_end``
        (required); or samples: strictly increasing times [s] and speeds
        [m/s], used from the first sample time to ``t_end`` (default the last
        sample time).  Speeds must be finite and >= 0.
    t0 : float, optional
        Start time [s] for a callable (default 0); not allowed with samples.
    t_end : float, optional
        End of the integration [s].
    dt : float
        Grid step [s] on which a callable is sampled.

    Returns
    -------
    TimeLaw
        Of order 2 (s, ṡ, s̈ continuous).  u_d is interpolated by a cubic
        spline through the grid (or the samples), whose antiderivative gives
        s exactly; s̈ is the spline's derivative.

    Raises
    ------
    PlanningError
        If a speed is negative or not finite, or the times are invalid.

    Notes
    -----
    **End of the path.**  If s would pass L before ``t_end``, the time law
    stops where s = L, at the crossing time t_c, and holds s = L (ṡ = s̈ = 0)
    afterwards; ``TimeLaw.t_end`` is then t_c.  Unless u_d(t_c) = 0 the speed
    jumps to zero there, and since the path ends at rest (p' = 0) the
    Θ-rate of eq. (23) is unbounded near the end: a user profile should
    itself bring the vehicle to rest at the end.  Likewise a profile with
    u_d > 0 at the start gives unbounded Θ̇ there.
    """
    from scipy.interpolate import CubicSpline

    L = _positive(length, "length")
    step = _positive(dt, "dt")
    if callable(u_d):
        if t_end is None:
            raise PlanningError("t_end is required when u_d is a function of time", field="t_end")
        a = 0.0 if t0 is None else _finite(t0, "t0")
        b = _finite(t_end, "t_end")
        if b <= a:
            raise PlanningError(f"t_end must be > t0 = {a!r} s, got {t_end!r}", field="t_end")
        n_steps = max(int(math.ceil((b - a) / step - 1e-9)), 1)
        ts = np.linspace(a, b, n_steps + 1)
        us = np.asarray(u_d(ts), dtype=float)
        if us.shape != ts.shape:
            raise PlanningError(f"u_d must return one speed per time, shape {ts.shape}, got {us.shape}", field="u_d")
    else:
        if t0 is not None:
            raise PlanningError("t0 is not used with samples: the law starts at the first sample time", field="t0")
        try:
            ts, us = (np.array(x, dtype=float) for x in u_d)
        except (TypeError, ValueError):
            raise PlanningError("u_d must be a callable or a pair (t_samples, u_samples)", field="u_d") from None
        if ts.ndim != 1 or ts.shape != us.shape or ts.size < 2:
            raise PlanningError(
                f"t_samples and u_samples must have the same shape (m >= 2,), got {ts.shape}, {us.shape}", field="u_d"
            )
        if not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0.0):
            raise PlanningError("t_samples must be finite and strictly increasing", field="t_samples")
        if t_end is not None:
            b = _finite(t_end, "t_end")
            if not ts[0] < b <= ts[-1]:
                raise PlanningError(f"t_end must lie in ({float(ts[0])!r}, {float(ts[-1])!r}] s (the samples), got {t_end!r}", field="t_end")
            inside = ts < b
            us = np.append(us[inside], np.interp(b, ts, us))
            ts = np.append(ts[inside], b)
            if ts.size < 2:  # pragma: no cover - excluded by ts[0] < b
                raise PlanningError("t_end leaves fewer than two samples", field="t_end")
    bad = np.flatnonzero(~np.isfinite(us) | (us < 0.0))
    if bad.size:
        k = int(bad[0])
        raise PlanningError(f"u_d must be finite and >= 0 m/s; got {float(us[k])!r} at t = {float(ts[k])!r} s", field="u_d")
    spline = CubicSpline(ts, us, bc_type="not-a-knot" if ts.size > 3 else "natural")
    fine = np.linspace(ts[0], ts[-1], 8 * (ts.size - 1) + 1)
    low = np.flatnonzero(spline(fine) < -1e-6 * max(float(np.max(us)), 1e-300))  # tolerate round-off overshoot
    if low.size:
        k = int(low[0])
        raise PlanningError(
            f"the spline through u_d dips below 0 at t = {float(fine[k])!r} s; sample u_d more finely or keep it away from 0",
            field="u_d"
        )
    S = spline.antiderivative()
    s_knots = S(ts) - S(ts[0])
    D = np.column_stack([s_knots, spline(ts), spline(ts, 1)])
    D[:, 1] = np.maximum(D[:, 1], 0.0)
    past = np.flatnonzero(s_knots >= L)
    if past.size:
        j = int(past[0])  # s(ts[j-1]) < L <= s(ts[j])
        roots = S.solve(L + S(ts[0]), extrapolate=False)
        roots = roots[(roots > ts[j - 1]) & (roots <= ts[j])]
        t_c = float(roots[0]) if roots.size else float(ts[j])
        ts = np.append(ts[:j], t_c)
        D = np.vstack([D[:j], [L, max(float(spline(t_c)), 0.0), float(spline(t_c, 1))]])
    return TimeLaw(ts, D)


# ---------------------------------------------------------------------------------------------
# Timing of a path: Θ(t)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TimingSamples:
    """Timing of a path at sample times: Θ_k, s_k, ṡ_k, s̈_k.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s].
    theta : ndarray, shape (N,)
        Path variable Θ(t_k).
    s : ndarray, shape (N,)
        Arc length [m].
    s_dot : ndarray, shape (N,)
        ṡ = u_d [m/s].
    s_ddot : ndarray, shape (N,)
        s̈ [m/s²].
    """

    t: NDArray[np.float64]
    theta: NDArray[np.float64]
    s: NDArray[np.float64]
    s_dot: NDArray[np.float64]
    s_ddot: NDArray[np.float64]


class PathTiming:
    """A path with its time law: Θ(t) = Θ(s(t)).

    Parameters
    ----------
    path : QuinticPath
    time_law : TimeLaw
        s(t), with s within [0, L].
    arc : ArcLength, optional
        Arc-length table of ``path``.

    Raises
    ------
    PlanningError
        If the time law runs beyond the path's length.
    """

    def __init__(self, path: QuinticPath, time_law: TimeLaw, arc: ArcLength | None = None) -> None:
        self.path = path
        self.arc = ArcLength(path) if arc is None else arc
        self.time_law = time_law
        if time_law.length > self.arc.length * (1.0 + 1e-12) + 1e-12:
            raise PlanningError(
                f"the time law ends at s = {time_law.length!r} m, beyond the path length {self.arc.length!r} m",
                field="time_law"
            )

    def evaluate(self, t: ArrayLike) -> TimingSamples:
        """Θ, s, ṡ, s̈ at times ``t`` [s] (held outside the time law)."""
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip(self.time_law.evaluate(ta, 0), 0.0, self.arc.length)
        r = self.arc.length - s
        if self.time_law.length == self.arc.length:
            r = np.clip(self.time_law.remaining(ta), 0.0, self.arc.length)
        theta = self.arc.theta_from_ends(s, r)
        return TimingSamples(ta, theta, s, self.time_law.evaluate(ta, 1), self.time_law.evaluate(ta, 2))

    def sample(self, T: float, t0: float | None = None) -> TimingSamples:
        """Samples at t_k = t0 + k·T from t0 up to and including the first t_k >= t_end.

        Parameters
        ----------
        T : float
            Sampling period [s], > 0.
        t0 : float, optional
            First sample time; default the start of the time law.
        """
        period = _positive(T, "T")
        start = self.time_law.t_start if t0 is None else _finite(t0, "t0")
        k_end = max(int(math.ceil((self.time_law.t_end - start) / period - 1e-9)), 0)
        return self.evaluate(start + period * np.arange(k_end + 1))


def time_path(
    path: QuinticPath,
    speeds: ArrayLike,
    T: float = 0.1,
    *,
    t0: float = 0.0,
    omega_f: float = DEFAULT_OMEGA_F,
    decel: float = DEFAULT_DECEL,
    dt: float | None = None,
    filter_order: int = DEFAULT_FILTER_ORDER,
) -> TimingSamples:
    """Timing of a path by per-way-point speeds, sampled at t_k = t0 + k·T.

    Parameters
    ----------
    path : QuinticPath
    speeds : array_like, shape (n,)
        Way-point speeds [m/s] (see :class:`SpeedProfile`).
    T : float
        Sampling period [s].
    t0, omega_f, decel, filter_order
        As in :class:`SpeedProfile`.
    dt : float, optional
        Fine RK4 step; default min(T/10, 0.01 s).

    Returns
    -------
    TimingSamples
        From t0 until the vehicle is at rest at the last way-point (the end
        rounded up to the next sample).
    """
    period = _positive(T, "T")
    step = min(period / 10.0, DEFAULT_DT) if dt is None else dt
    profile = SpeedProfile(path, speeds, t0=t0, omega_f=omega_f, decel=decel, dt=step, filter_order=filter_order)
    return PathTiming(path, profile.time_law, profile.arc).sample(period)


# ---------------------------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------------------------


def _checked_order(order: object) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 2 <= int(order) <= 6:
        raise PlanningError(f"filter_order must be an integer in 2..6, got {order!r}", field="filter_order")
    return int(order)


def _checked_speeds(speeds: ArrayLike, n: int, first_index: int = 0) -> NDArray[np.float64]:
    try:
        u = np.array(speeds, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"speeds must be numbers, got {speeds!r}", field="speeds") from None
    if u.shape != (n,):
        raise PlanningError(f"speeds must have shape ({n},), one per way-point, got {u.shape}", field="speeds")
    bad = np.flatnonzero(~np.isfinite(u) | (u < 0.0))
    if bad.size:
        k = int(bad[0])
        raise PlanningError(f"way-point {k + first_index}: speed must be finite and >= 0 m/s, got {float(u[k])!r}", field=f"waypoints[{k + first_index}]")
    u.setflags(write=False)
    return u
