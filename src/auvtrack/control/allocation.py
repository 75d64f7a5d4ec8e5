"""Thrust allocation: the generalized force tau (6) the controller asks for, as n thruster forces f.

The thrusters' forces make the generalized force through the allocation matrix
B (6 x n, :func:`auvtrack.model.thrusters.allocation_matrix`), tau = B f.  Two
problems, solved in this order (Fossen 2011, section 12.3; Johansen and Fossen,
"Control allocation - a survey", Automatica 49(5), 2013):

1. **Within the limits**: the weighted minimum-norm solution

       min f^T W f  subject to  B f = tau,   f = W^-1 B^T (B W^-1 B^T)^-1 tau,

   which realises tau exactly.  It is the answer whenever it lies inside
   f_min <= f <= f_max.
2. **At the limits**: the bounded least-squares problem

       min || S (B f - tau) ||^2 + eps f^T W f   subject to  f_min <= f <= f_max,

   where S = diag(s) are the DOF weights and eps a small regulariser that makes
   the solution unique.  By default (:func:`default_weights`) each DOF's residual
   is measured as a fraction of the largest force or moment the thrusters give
   in that DOF alone (:func:`attainable`), times a priority: roll and pitch 100,
   depth 10, surge, sway and yaw 1.  A vehicle that must give up part of a demand
   thus stays level first, then keeps its depth, and gives up the rest: with its
   vertical thrusters saturated in heave, a vehicle that weighed depth and pitch
   alike was seen to flip over (a BlueROV2 Heavy has 1.3 N m of pitch restoring).
   ArduSub's motor mixing gives roll and pitch the same precedence.  It is a strictly convex quadratic programme in n
   variables with box constraints; :func:`allocate_into` solves it exactly by a
   primal active-set method (Nocedal and Wright, *Numerical Optimization*, 2006,
   algorithm 16.3), started from the minimum-norm solution clipped to the box, on
   a Cholesky factor of the free variables' Hessian.  Every iterate is feasible,
   so the returned forces never leave their limits.

The minimum-norm solution is the eps -> 0 limit of problem 2 inside the limits: its
cost exceeds problem 2's optimum by the relative amount eps / sigma_min^2 (sigma_min
the smallest singular value of S B).  eps is therefore set relative to the weighted
problem, eps = epsilon sigma_min^2 with epsilon = 1e-4 (:data:`DEFAULT_EPSILON`): the
two solutions differ in cost by less than 1e-4 relative, whatever the units and weights.
At the limits, eps alone decides how the forces share B's null space (the four
horizontal thrusters of a BlueROV2 Heavy can push against each other without any net
force), so it must stand clear of the rounding of the weighted problem, about
q u kappa^2 of its scale (u the unit roundoff, q = 6 + n, kappa = sigma_max / sigma_min
of S B, times the spread of the thruster weights): a regulariser below it leaves the
null-space share to rounding, and the "minimiser" a thruster pushed needlessly to its
limit.  The forces' share of the null space is as precise as about q u kappa^2 / epsilon of
their size: :func:`build_allocation` refuses an epsilon below 1e4 q u kappa^2
(:func:`epsilon_floor`: 3e-7 for the BlueROV2 Heavy, kappa 143), and the default is the
larger of 1e-4 (the forces then agree with scipy's bounded least squares to 1e-8 N) and that
floor.  1e-10, the default of earlier versions, was at the rounding itself.  The floor grows
with the spread of the DOF weights (priorities of 1e4 against 1 give kappa = 14,000 and a
floor of 3e-3: the bounded solution then gives up to 0.3 % of the weakest direction to the
regulariser).

DOFs that a vehicle declares uncontrolled (a vehicle with thrusters that cannot
produce them) get priority 0 and are left out of the minimum-norm solution.

:func:`allocate` is the Python face; the simulation loop and the real-time
controller call the compiled :func:`allocate_into` with an :class:`Allocation`
record built once by :func:`build_allocation`.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError
from auvtrack.model.thrusters import DOF_NAMES, unproducible_dofs

__all__ = ["Allocation", "build_allocation", "allocate", "allocate_into", "allocation_work", "attainable",
           "default_weights", "epsilon_floor", "DEFAULT_PRIORITIES", "DEFAULT_EPSILON", "DOF_NAMES"]

#: default DOF priorities, on residuals relative to each DOF's reach: attitude, then depth, then the rest
DEFAULT_PRIORITIES = np.array([1.0, 1.0, 10.0, 100.0, 100.0, 1.0])
#: default regulariser of the bounded problem, relative to sigma_min(S B)^2
DEFAULT_EPSILON = 1.0e-4
#: how far above the rounding of the weighted problem the regulariser must be (:func:`epsilon_floor`)
RESOLUTION = 1.0e4
#: iterations of the active-set method before it returns its (feasible) iterate
MAX_ITERATIONS = 100
#: the rounding of a multiplier, in units of sum_k |A_ki| (|b_k| + sum_j |A_kj f_j|): 32 unit roundoffs
ROUNDING = 32.0 * 2.0 ** -53


class Allocation(NamedTuple):
    """The allocation problem of one thruster set, packed for :func:`allocate_into`.

    ``P`` (n, 6) is the weighted pseudo-inverse W^-1 B^T (B W^-1 B^T)^-1 (zero
    columns for uncontrolled DOFs); ``A`` (6 + n, n) = [S B; sqrt(eps) W^1/2] the
    bounded problem as least squares, ||A f - (S tau, 0)||^2; ``s`` (6 + n,) the
    priorities (then zeros); ``f_min``, ``f_max`` (n,) the limits [N]; ``a_max`` the
    largest |A_ij| (the scale of the multipliers' rounding).
    """

    B: np.ndarray
    P: np.ndarray
    A: np.ndarray
    s: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    a_max: float


def _dof_list(dofs) -> str:
    return ", ".join(DOF_NAMES[i] for i in dofs)


def _checked_limits(f_min, f_max, n: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = (_per_thruster(value, n, name) for value, name in ((f_min, "f_min"), (f_max, "f_max")))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ConfigurationError(f"thrust limits f_min = {lo.tolist()}, f_max = {hi.tolist()} N; allowed: finite numbers",
                                 field="f_min" if not np.all(np.isfinite(lo)) else "f_max")
    if np.any(lo > 0) or np.any(hi < 0):
        raise ConfigurationError(f"thrust limits f_min = {lo.tolist()}, f_max = {hi.tolist()} N; allowed: "
                                 "f_min <= 0 <= f_max (zero thrust is always possible)",
                                 field="f_min" if np.any(lo > 0) else "f_max")
    return lo, hi


def _per_thruster(value, n: int, name: str) -> np.ndarray:
    """A limit given as one number or one per thruster, as n floats (checked for shape, not for range)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.ndim > 1 or (a.ndim == 1 and a.shape not in ((n,), (1,))):
        raise ConfigurationError(f"{name} = {value!r}; allowed: one number or {n} numbers, one per thruster [N]",
                                 field=name)
    return np.broadcast_to(a, (n,)).copy()


def checked_uncontrolled(uncontrolled) -> tuple[int, ...]:
    """The uncontrolled DOFs as sorted distinct indices 0..5 (0 surge ... 5 yaw), at least one DOF left controlled."""
    try:
        items = list(uncontrolled)
    except TypeError:
        items = None
    if items is None or not all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) and 0 <= i < 6
                                for i in items):
        raise ConfigurationError(f"uncontrolled = {uncontrolled!r}; allowed: DOF indices 0 to 5 (0 surge, 1 sway, "
                                 "2 heave, 3 roll, 4 pitch, 5 yaw)", field="uncontrolled")
    out = tuple(sorted({int(i) for i in items}))
    if len(out) == 6:
        raise ConfigurationError("uncontrolled = every DOF; allowed: at least one controlled DOF",
                                 field="uncontrolled")
    return out


def build_allocation(B, f_min, f_max, weights=None, *, thruster_weights=None, epsilon: float | None = None,
                     uncontrolled=()) -> Allocation:
    """Check an allocation problem and pack it for :func:`allocate_into`.

    Parameters
    ----------
    B : array_like (6, n)
        Allocation matrix: column i is thruster i's force and moment per newton.
    f_min, f_max : float or array_like (n,)
        Thrust limits [N], f_min <= 0 <= f_max.
    weights : array_like (6,), optional
        DOF weights s >= 0 (None: :func:`default_weights`, the priorities
        :data:`DEFAULT_PRIORITIES` over each DOF's reach).
    thruster_weights : array_like (n,), optional
        W = diag(w), w > 0: the cost of each thruster's force (None: all 1).
    epsilon : float, optional
        Regulariser of the bounded problem, relative: eps = epsilon sigma_min(S B)^2, at
        least :func:`epsilon_floor` (None: the larger of :data:`DEFAULT_EPSILON` and it).
    uncontrolled : sequence of int
        DOFs (0..5) the thrusters are not meant to produce.

    Raises
    ------
    ConfigurationError
        For a matrix that is not 6 x n and finite, limits or weights out of range,
        or thrusters that cannot produce a controlled DOF (the message names it).
    """
    B = np.asarray(B, dtype=float)
    if B.ndim != 2 or B.shape[0] != 6 or B.shape[1] < 1 or not np.all(np.isfinite(B)):
        raise ConfigurationError(f"allocation matrix B of shape {B.shape}; allowed: a finite 6 x n matrix", field="B")
    n = B.shape[1]
    lo, hi = _checked_limits(f_min, f_max, n)
    if weights is not None:
        s = np.asarray(weights, dtype=float)
        if s.shape != (6,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            raise ConfigurationError(f"DOF weights {np.asarray(weights).tolist()}; allowed: 6 finite numbers > 0",
                                     field="weights")
    w = np.ones(n) if thruster_weights is None else np.asarray(thruster_weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ConfigurationError(f"thruster weights {np.asarray(thruster_weights).tolist()}; allowed: {n} finite numbers > 0",
                                 field="thruster_weights")
    if epsilon is not None and (isinstance(epsilon, bool) or not (isinstance(epsilon, (int, float))
                                                                  and math.isfinite(epsilon) and epsilon > 0)):
        raise ConfigurationError(f"epsilon = {epsilon!r}; allowed: a finite number > 0", field="epsilon")
    uncontrolled = checked_uncontrolled(uncontrolled)
    free = [i for i in range(6) if i not in uncontrolled]
    Bc = B[free]
    missing = unproducible_dofs(Bc)
    if missing:
        rank = np.linalg.matrix_rank(Bc)
        lost = len(free) - rank
        raise ConfigurationError(
            f"the thrusters cannot produce {_dof_list(free[i] for i in missing)} (rank of B is {rank} for "
            f"{len(free)} controlled DOFs: {lost} independent combination{'s' if lost > 1 else ''} of these DOFs no "
            "thrust changes); declare DOFs uncontrolled or change the thrusters", field=DOF_NAMES[free[missing[0]]])
    s = default_weights(B, lo, hi, uncontrolled) if weights is None else s.copy()
    s[list(set(range(6)) - set(free))] = 0.0
    if np.any(s[free] <= 0):
        zero = [DOF_NAMES[i] for i in free if not s[i] > 0]
        raise ConfigurationError(f"DOF weights {s.tolist()}: zero for the controlled DOFs {', '.join(zero)}; allowed: "
                                 "weights > 0 on every controlled DOF (declare a DOF uncontrolled to drop it)",
                                 field="weights")
    w_inv = 1.0 / w
    BW = Bc * w_inv                                    # B W^-1
    P = np.zeros((n, 6))
    P[:, free] = BW.T @ np.linalg.inv(BW @ Bc.T)       # W^-1 B^T (B W^-1 B^T)^-1
    SB = s[:, None] * B
    sigma = np.linalg.svd(SB[free], compute_uv=False)
    floor = epsilon_floor(sigma, w)
    if epsilon is None:
        epsilon = max(DEFAULT_EPSILON, floor)
    elif epsilon < floor:
        raise ConfigurationError(
            f"epsilon = {epsilon!r}: the regulariser is lost in the rounding of the weighted problem (condition "
            f"number {sigma[0] / sigma[-1]:.3g} of S B, thruster weights spread {w.max() / w.min():.3g}); allowed: "
            f"epsilon >= {floor:.3g} for these weights (the default, None, takes the larger of {DEFAULT_EPSILON:g} and "
            "that)", field="epsilon")
    eps = epsilon * float(sigma[-1]) ** 2              # relative to the weighted problem's smallest singular value
    A = np.vstack([SB, math.sqrt(eps) * np.diag(np.sqrt(w))])
    s_pad = np.concatenate([s, np.zeros(n)])
    return Allocation(*(np.ascontiguousarray(a) for a in (B, P, A, s_pad, lo, hi)), float(np.abs(A).max()))


def default_weights(B, f_min, f_max, uncontrolled=(), priorities=DEFAULT_PRIORITIES) -> np.ndarray:
    """DOF weights s from priorities (default :data:`DEFAULT_PRIORITIES`) divided by each DOF's reach [N, N m].

    The reach of a DOF is the mean of the largest force or moment the thrusters give
    in it alone, either way (:func:`attainable`), so that the weighted residual
    S (B f - tau) counts fractions of what the thrusters can do.  Uncontrolled DOFs: 0.
    """
    reach = attainable(B, f_min, f_max, uncontrolled)
    out = np.zeros(6)
    for i in range(6):
        if i in set(uncontrolled):
            continue
        scale = 0.5 * (abs(reach[i, 0]) + abs(reach[i, 1]))
        out[i] = priorities[i] / scale if scale > 0 else priorities[i]
    return out


def epsilon_floor(sigma, thruster_weights) -> float:
    """The smallest epsilon whose regulariser stands :data:`RESOLUTION` times above the weighted problem's rounding.

    ``sigma`` are the singular values of S B (controlled rows), largest first; the
    rounding of the bounded problem's multipliers is about q u kappa^2 of its scale
    (q = 6 + n rows, u the unit roundoff, kappa = sigma_max / sigma_min, times the
    spread w_max / w_min of the thruster weights, which scales the regulariser's
    smallest curvature down).
    """
    w = np.asarray(thruster_weights, dtype=float)
    q = 6 + w.size
    kappa2 = (float(sigma[0]) / float(sigma[-1])) ** 2 * float(w.max() / w.min())
    return RESOLUTION * q * 2.0 ** -53 * kappa2


def allocation_work(n: int) -> np.ndarray:
    """Scratch of :func:`allocate_into` for n thrusters: (2 n + 14, n + 6) floats."""
    return np.zeros((2 * n + 14, n + 6))


@njit(cache=True, error_model="numpy", forceinline=True)
def _solve_free(A, b, x, state, work, sol, n):
    """Minimise ||A x - b|| over the free variables (state 0), the bound ones fixed: the minimiser in sol.

    A is the stacked least-squares matrix [S B; sqrt(eps) W^1/2] (q = 6 + n rows):
    the subproblem is solved by Householder QR of its free columns (n <= 8 here: a
    few thousand flops), not by the normal equations, whose matrix
    B^T S^2 B + eps W holds the eps-term below its rounding (the regulariser decides
    the null-space part of f, and the normal equations lose it).  Returns the number
    of free variables m; sol[:m] holds them in index order.
    """
    q = A.shape[0]
    idx, c, v = work[q], work[q + 1], work[q + 6]
    m = 0
    for i in range(n):
        if state[i] == 0.0:
            idx[m] = i
            m += 1
    for k in range(q):                           # c = b - A_B x_B, M = A_F (in work[:q, :m])
        acc = b[k]
        a = 0
        for j in range(n):
            if state[j] == 0.0:
                work[k, a] = A[k, j]
                a += 1
            else:
                acc -= A[k, j] * x[j]
        c[k] = acc
    for a in range(m):                           # Householder QR, Q^T applied to c on the way
        norm = 0.0
        for k in range(a, q):
            norm += work[k, a] * work[k, a]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if work[a, a] >= 0.0 else norm
        vnorm = 0.0
        for k in range(a, q):
            v[k] = work[k, a]
        v[a] -= alpha
        for k in range(a, q):
            vnorm += v[k] * v[k]
        if vnorm == 0.0:
            continue
        for col in range(a, m):
            dot = 0.0
            for k in range(a, q):
                dot += v[k] * work[k, col]
            f = 2.0 * dot / vnorm
            for k in range(a, q):
                work[k, col] -= f * v[k]
        dot = 0.0
        for k in range(a, q):
            dot += v[k] * c[k]
        f = 2.0 * dot / vnorm
        for k in range(a, q):
            c[k] -= f * v[k]
    for a in range(m - 1, -1, -1):               # R x_F = (Q^T c)[:m]
        acc = c[a]
        for col in range(a + 1, m):
            acc -= work[a, col] * sol[col]
        sol[a] = acc / work[a, a]
    return m


@njit(cache=True, error_model="numpy")
def allocate_into(alloc, tau, f, work):
    """Thruster forces f (n,) [N] for the demand tau (6,) [N, N m]; returns 0 (exact) or the active-set iterations.

    The weighted minimum-norm solution if it is within the limits, else the
    bounded least-squares solution (see the module notes).  ``work`` is
    :func:`allocation_work` (n).  The result always satisfies the limits.
    """
    P, A, lo, hi = alloc.P, alloc.A, alloc.f_min, alloc.f_max
    n = f.shape[0]
    inside = True
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += P[i, j] * tau[j]
        f[i] = acc
        inside = inside and lo[i] <= acc <= hi[i]
    if inside:
        return 0
    q = A.shape[0]
    grad, sol, state, b, r = work[q + 2], work[q + 3], work[q + 4], work[q + 5], work[q + 7]
    c_abs = work[q + 8]
    for k in range(q):
        b[k] = alloc.s[k] * tau[k] if k < 6 else 0.0
    for i in range(n):
        if f[i] <= lo[i]:                        # warm start: the minimum-norm solution in the box
            f[i] = lo[i]
            state[i] = -1.0
        elif f[i] >= hi[i]:
            f[i] = hi[i]
            state[i] = 1.0
        else:
            state[i] = 0.0
        if lo[i] == hi[i]:
            state[i] = -1.0
    it = 0
    while it < MAX_ITERATIONS:
        it += 1
        m = _solve_free(A, b, f, state, work, sol, n)
        # the step to the free subproblem's minimiser, cut at the first bound it crosses
        alpha = 1.0
        block = -1
        a = 0
        for i in range(n):
            if state[i] == 0.0:
                target = sol[a]
                a += 1
                if target < lo[i] and f[i] - target > 0.0:
                    ratio = (f[i] - lo[i]) / (f[i] - target)
                    if ratio < alpha:
                        alpha, block = ratio, i
                elif target > hi[i] and target - f[i] > 0.0:
                    ratio = (hi[i] - f[i]) / (target - f[i])
                    if ratio < alpha:
                        alpha, block = ratio, i
        a = 0
        for i in range(n):
            if state[i] == 0.0:
                if i == block:                   # a bound became active: fix it there
                    if sol[a] < lo[i]:
                        f[i] = lo[i]
                        state[i] = -1.0
                    else:
                        f[i] = hi[i]
                        state[i] = 1.0
                else:
                    f[i] += alpha * (sol[a] - f[i])
                a += 1
        if block >= 0:
            continue
        # the free subproblem is solved: release the bound variable whose multiplier has the wrong sign
        for k in range(q):                       # r = A f - b, grad = A^T r
            acc = -b[k]
            for j in range(n):
                acc += A[k, j] * f[j]
            r[k] = acc
        # a multiplier counts as negative only beyond its own rounding: grad_i = sum_k A_ki r_k is computed to
        # about q u sum_k |A_ki| (|b_k| + sum_j |A_kj f_j|) (u the unit roundoff).  The regulariser's part of a
        # multiplier, eps w_i f_i, is epsilon of the weighted problem's scale: a fixed threshold relative to
        # |A| |b| hid it, and left thrusters at a limit that the minimiser does not touch.  Releasing one whose
        # multiplier is rounding noise blocks it again at a zero step, and cycles.
        for k in range(q):
            acc = abs(b[k])
            for j in range(n):
                acc += abs(A[k, j] * f[j])
            c_abs[k] = acc
        worst, worst_value = -1, 0.0
        for i in range(n):
            acc = 0.0
            noise = 0.0
            for k in range(q):
                acc += A[k, i] * r[k]
                noise += abs(A[k, i]) * c_abs[k]
            grad[i] = acc
            if lo[i] == hi[i]:
                continue
            noise *= ROUNDING
            if state[i] == -1.0 and acc < -noise and acc < worst_value:       # at f_min: the cost falls if f rises
                worst, worst_value = i, acc
            elif state[i] == 1.0 and -acc < -noise and -acc < worst_value:   # at f_max: the cost falls if f falls
                worst, worst_value = i, -acc
        if worst < 0 or m == n:
            break
        state[worst] = 0.0
    return it


def allocate(B, tau, f_min, f_max, weights=None, *, thruster_weights=None,
             epsilon: float | None = None, uncontrolled=()) -> np.ndarray:
    """Thruster forces f [N] that realise the generalized force tau = B f, or come closest within the limits.

    Parameters
    ----------
    B : array_like (6, n)
        Allocation matrix (:func:`auvtrack.model.thrusters.allocation_matrix`).
    tau : array_like (6,)
        Demanded force and moment [N, N m].
    f_min, f_max : float or array_like (n,)
        Thrust limits [N], f_min <= 0 <= f_max.
    weights : array_like (6,), optional
        DOF weights s of the bounded problem (None: :func:`default_weights`: roll and
        pitch first, then depth, then surge, sway and yaw, each relative to its reach).
    thruster_weights, epsilon, uncontrolled
        See :func:`build_allocation`.

    Returns
    -------
    ndarray (n,)
        The weighted minimum-norm solution if it lies within the limits (then
        B f = tau to rounding), else the solution of the bounded least-squares
        problem (module notes), always within the limits.

    Examples
    --------
    Two thrusters side by side, 0.2 m either side of the centre line, pushing forward; the
    other DOFs are declared uncontrolled:

    >>> import numpy as np
    >>> B = np.zeros((6, 2)); B[0] = 1.0; B[5] = [-0.2, 0.2]
    >>> allocate(B, [10.0, 0, 0, 0, 0, 1.0], -5.0, 20.0, uncontrolled=(1, 2, 3, 4)).round(6).tolist()
    [2.5, 7.5]
    """
    alloc = build_allocation(B, f_min, f_max, weights, thruster_weights=thruster_weights, epsilon=epsilon,
                             uncontrolled=uncontrolled)
    t = np.asarray(tau, dtype=float)
    if t.shape != (6,) or not np.all(np.isfinite(t)):
        raise ConfigurationError(f"tau = {np.asarray(tau).tolist()}; allowed: 6 finite numbers [N, N m]", field="tau")
    n = alloc.B.shape[1]
    f = np.zeros(n)
    allocate_into(alloc, t, f, allocation_work(n))
    return f


def attainable(B, f_min, f_max, uncontrolled=()) -> np.ndarray:
    """The largest force or moment per DOF that the thrusters give alone: (6, 2) [N, N m], columns (max, min).

    For DOF i: max and min of (B f)_i over f_min <= f <= f_max with every other
    controlled DOF held at zero, a linear programme per DOF and sign
    (:func:`scipy.optimize.linprog`, HiGHS).  NaN for an uncontrolled DOF.
    """
    B = np.ascontiguousarray(B, dtype=float)
    lo, hi = _checked_limits(f_min, f_max, B.shape[1])
    uncontrolled = checked_uncontrolled(uncontrolled)
    # 12 linear programmes, the same for the same thrusters: solved once per process (an environment's every
    # reset, a study's every run build the same allocation)
    return _attainable(B.tobytes(), B.shape, lo.tobytes(), hi.tobytes(), uncontrolled).copy()


@functools.lru_cache(maxsize=256)
def _attainable(B_bytes: bytes, shape: tuple, lo_bytes: bytes, hi_bytes: bytes, uncontrolled: tuple) -> np.ndarray:
    from scipy.optimize import linprog

    B = np.frombuffer(B_bytes).reshape(shape)
    lo, hi = np.frombuffer(lo_bytes), np.frombuffer(hi_bytes)
    out = np.full((6, 2), np.nan)
    controlled = [i for i in range(6) if i not in uncontrolled]
    for i in controlled:
        others = [j for j in controlled if j != i]
        for col, sign in ((0, -1.0), (1, 1.0)):
            res = linprog(sign * B[i], A_eq=B[others] if others else None, b_eq=np.zeros(len(others)) if others else None,
                          bounds=list(zip(lo, hi)), method="highs")
            if not res.success:   # f = 0 is always feasible and the box bounded: only a numerical failure
                raise ConfigurationError(
                    f"the {'largest' if col == 0 else 'smallest'} {DOF_NAMES[i]} the thrusters give alone could not be "
                    f"found: the linear programme failed ({res.message}); allowed: a finite allocation matrix B and "
                    "limits f_min <= 0 <= f_max", field=DOF_NAMES[i])
            out[i, col] = B[i] @ res.x
    return out
