"""The sliding planning window of the online path planner (paper §III-B, eq. (15)–(21)).

A window spans ``n_pts`` = 2, 3 or 4 nodes (way-points, or the replanning
point of a late way-point) joined by ``m = n_pts − 1`` quintic segments.  It
starts with a given position, velocity v0 and acceleration a0 (derivatives
with respect to Θ) and ends at rest at its last node.  The 6m coefficients
solve the linear system P·X_coff = X_way of eq. (21):

* start: a(Θ_0) = a0, v(Θ_0) = v0, p(Θ_0) = x_0;
* every inner node Θ_i: p from the left = x_i, p from the right = x_i, and
  continuity of v, a, the jerk r and the snap s;
* end: a(Θ_m) = 0, v(Θ_m) = 0, p(Θ_m) = x_m.

Rows and unknowns are ordered as in the paper's matrix P, with two changes:
the misprint of eq. (16) is fixed (the fifth entry of v is 1), and each
segment is written in its local variable σ = Θ − Θ_i with coefficients in
ascending powers (the layout of :class:`~auvtrack.planning.path.QuinticPath`).
For unit spacing P is then one constant matrix per window size instead of a
matrix whose entries grow like Θ⁵ (Remark 1).  Its LU factors are computed
once per tuple of segment lengths and cached.

A 4-node window with unit spacing is the quintic interpolating spline of
``scipy.interpolate.make_interp_spline(range(4), x, k=5,
bc_type=([(1, v0), (2, a0)], [(1, 0), (2, 0)]))``.
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError
from auvtrack.planning.path import N_COEFFS, power_basis_row

__all__ = ["MAX_WINDOW_POINTS", "window_matrix", "window_rhs", "solve_window", "lu_solve_inplace"]

MAX_WINDOW_POINTS = 4
"""Nodes in a full window (the paper's four way-points)."""


def window_matrix(lengths: tuple[float, ...]) -> NDArray[np.float64]:
    """Parameter matrix P of eq. (15)–(21) in local segment variables.

    Parameters
    ----------
    lengths : tuple of float
        Segment lengths h_i = Θ_{i+1} − Θ_i > 0, one to three of them
        (window of 2 to 4 nodes).

    Returns
    -------
    ndarray, shape (6m, 6m)
        P, with unknown 6i + j the coefficient of σ^j on segment i.

    Raises
    ------
    PlanningError
        If there are not 1 to 3 lengths, or one is not finite and positive.
    """
    h = _checked_lengths(lengths)
    m = len(h)
    P = np.zeros((N_COEFFS * m, N_COEFFS * m))
    row = 0
    for d in (2, 1, 0):  # start a, v, p
        P[row, 0:N_COEFFS] = power_basis_row(0.0, d)
        row += 1
    for i in range(1, m):  # inner node i between segments i-1 and i
        left = slice(N_COEFFS * (i - 1), N_COEFFS * i)
        right = slice(N_COEFFS * i, N_COEFFS * (i + 1))
        P[row, left] = power_basis_row(h[i - 1], 0)
        P[row + 1, right] = power_basis_row(0.0, 0)
        row += 2
        for d in (1, 2, 3, 4):  # continuity of v, a, r, s
            P[row, left] = -power_basis_row(h[i - 1], d)
            P[row, right] = power_basis_row(0.0, d)
            row += 1
    last = slice(N_COEFFS * (m - 1), N_COEFFS * m)
    for d in (2, 1, 0):  # end a, v, p
        P[row, last] = power_basis_row(h[m - 1], d)
        row += 1
    return P


def window_rhs(points: ArrayLike, v0: ArrayLike, a0: ArrayLike) -> NDArray[np.float64]:
    """Right-hand side X_way of eq. (21) for one window.

    Parameters
    ----------
    points : array_like, shape (n_pts, dim)
        Node positions x_0 … x_m [m].
    v0, a0 : array_like, shape (dim,)
        Start velocity and acceleration with respect to Θ [m per unit Θ,
        m per unit Θ²].

    Returns
    -------
    ndarray, shape (6m, dim)
        (a0, v0, x_0, x_1, x_1, 0, 0, 0, 0, …, 0, 0, x_m), one column per
        coordinate.
    """
    pts, v, a = _contiguous(points, v0, a0)
    rhs = np.empty((6 * (pts.shape[0] - 1), pts.shape[1]))
    rhs_into(pts, v, a, rhs)
    return rhs


def solve_window(
    points: ArrayLike,
    v0: ArrayLike,
    a0: ArrayLike,
    lengths: tuple[float, ...] | None = None,
) -> NDArray[np.float64]:
    """Coefficients of one planning window, eq. (21): X_coff = P⁻¹ X_way.

    Parameters
    ----------
    points : array_like, shape (n_pts, dim)
        Node positions [m], n_pts = 2, 3 or 4 (any number of coordinates).
    v0, a0 : array_like, shape (dim,)
        Start velocity and acceleration with respect to Θ.
    lengths : tuple of float, optional
        Segment lengths in Θ; default all 1 (way-point k at Θ = k).

    Returns
    -------
    ndarray, shape (n_pts − 1, 6, dim)
        Local power-basis coefficients per segment, as in
        :attr:`QuinticPath.coeffs <auvtrack.planning.path.QuinticPath.coeffs>`.

    Raises
    ------
    PlanningError
        On wrong shapes, non-finite values or invalid lengths.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or not 2 <= pts.shape[0] <= MAX_WINDOW_POINTS:
        raise PlanningError(f"points must have shape (n_pts, dim) with n_pts in 2..4, got {pts.shape}", field="points")
    dim = pts.shape[1]
    v = np.asarray(v0, dtype=float)
    a = np.asarray(a0, dtype=float)
    for name, arr in (("v0", v), ("a0", a)):
        if arr.shape != (dim,):
            raise PlanningError(f"{name} must have shape ({dim},), got {arr.shape}", field=name)
    for name, arr in (("points", pts), ("v0", v), ("a0", a)):
        if not np.all(np.isfinite(arr)):
            raise PlanningError(f"{name} must be finite, got {arr.tolist()!r}", field=name)
    m = pts.shape[0] - 1
    h = (1.0,) * m if lengths is None else _checked_lengths(lengths)
    if len(h) != m:
        raise PlanningError(f"{pts.shape[0]} points need {m} segment lengths, got {len(h)}", field="lengths")
    return solve_window_unchecked(*_contiguous(pts, v, a), h)


def solve_window_unchecked(
    points: NDArray[np.float64],
    v0: NDArray[np.float64],
    a0: NDArray[np.float64],
    lengths: tuple[float, ...],
) -> NDArray[np.float64]:
    """:func:`solve_window` without validation, for the planner's hot path.

    ``points`` (n_pts, dim), ``v0`` and ``a0`` (dim,) C-contiguous float64
    arrays and ``lengths`` a tuple of n_pts − 1 positive floats, all
    already checked.
    """
    lu, piv = factor_window(lengths)
    x = solve_kernel(lu, piv, points, v0, a0)
    return x.reshape(len(lengths), N_COEFFS, points.shape[1])


@lru_cache(maxsize=256)
def factor_window(lengths: tuple[float, ...]) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """LU factors of P for one tuple of segment lengths (cached)."""
    lu, piv = scipy.linalg.lu_factor(window_matrix(lengths), check_finite=False)
    lu = np.ascontiguousarray(lu)  # LAPACK's are column-major: one layout for every window, one compiled solver
    lu.setflags(write=False)
    piv.setflags(write=False)
    return lu, piv


# -- compiled kernels ----------------------------------------------------------------------
# The window is tiny (18 x 18): called through a threaded BLAS, the solve spends far longer
# waking threads than computing (hundreds of microseconds on a loaded two-core machine), and
# NumPy's per-call overhead dominates building X_way.  Both run compiled instead.


@numba.njit(cache=True, nogil=True)
def rhs_into(points, v0, a0, rhs):  # pragma: no cover - compiled
    """X_way of eq. (21) for the window's nodes and start state, into ``rhs`` (6m, dim)."""
    n_pts = points.shape[0]
    m = n_pts - 1
    for c in range(rhs.shape[1]):  # element loops: slice assignment compiles a broadcast check per line
        for r in range(rhs.shape[0]):
            rhs[r, c] = 0.0
        rhs[0, c] = a0[c]
        rhs[1, c] = v0[c]
        rhs[2, c] = points[0, c]
        for i in range(1, m):  # p from the left and from the right at inner node i
            rhs[6 * i - 3, c] = points[i, c]
            rhs[6 * i - 2, c] = points[i, c]
        rhs[6 * m - 1, c] = points[m, c]


@numba.njit(cache=True, nogil=True)
def lu_solve_inplace(lu, piv, b):  # pragma: no cover - compiled
    """Solve A x = b in place with the factors of ``scipy.linalg.lu_factor(A)``.

    The substitutions of LAPACK ``getrs``, compiled with numba.

    Parameters
    ----------
    lu : ndarray, shape (n, n)
        Packed L (unit lower triangle) and U factors.
    piv : ndarray of int, shape (n,)
        Row interchanges: row i was swapped with row piv[i], in order.
    b : ndarray, shape (n, k)
        Right-hand sides; overwritten with the solution.
    """
    n = lu.shape[0]
    k = b.shape[1]
    for i in range(n):  # P^T b
        p = piv[i]
        if p != i:
            for c in range(k):
                tmp = b[i, c]
                b[i, c] = b[p, c]
                b[p, c] = tmp
    for i in range(1, n):  # L y = P^T b
        for j in range(i):
            lij = lu[i, j]
            if lij != 0.0:
                for c in range(k):
                    b[i, c] -= lij * b[j, c]
    for i in range(n - 1, -1, -1):  # U x = y
        for j in range(i + 1, n):
            uij = lu[i, j]
            if uij != 0.0:
                for c in range(k):
                    b[i, c] -= uij * b[j, c]
        for c in range(k):
            b[i, c] /= lu[i, i]


@numba.njit(cache=True, nogil=True)
def solve_kernel(lu, piv, points, v0, a0):  # pragma: no cover - compiled
    x = np.empty((6 * (points.shape[0] - 1), points.shape[1]))
    rhs_into(points, v0, a0, x)
    lu_solve_inplace(lu, piv, x)
    return x


def _contiguous(*arrays: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in arrays)


def _checked_lengths(lengths: tuple[float, ...]) -> tuple[float, ...]:
    try:
        h = tuple(float(x) for x in lengths)
    except (TypeError, ValueError):
        raise PlanningError(f"lengths must be a tuple of numbers, got {lengths!r}", field="lengths") from None
    if not 1 <= len(h) <= MAX_WINDOW_POINTS - 1:
        raise PlanningError(f"a window has 1 to 3 segments, got {len(h)} lengths", field="lengths")
    if not all(np.isfinite(x) and x > 0.0 for x in h):
        raise PlanningError(f"segment lengths must be finite and > 0, got {lengths!r}", field="lengths")
    return h
