"""Thrust allocation against independent solutions: the pseudo-inverse, scipy's bounded least squares, a linear programme."""

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from auvtrack import allocate, load_vehicle
from auvtrack.control.allocation import (
    DEFAULT_EPSILON,
    DEFAULT_PRIORITIES,
    allocate_into,
    allocation_work,
    attainable,
    build_allocation,
    default_weights,
)
from auvtrack.errors import ConfigurationError


@pytest.fixture(scope="module")
def heavy():
    v = load_vehicle("bluerov2-heavy")
    limits = np.array([t.limits(16.0) for t in v.thrusters])
    return v.B, limits[:, 0], limits[:, 1]


def _cost(B, f, tau, s, eps):
    r = s * (B @ f - tau)
    return float(r @ r + eps * f @ f)


@pytest.mark.slow
def test_within_the_limits_the_solution_is_numpys_minimum_norm_and_exact(heavy):
    B, lo, hi = heavy
    rng = np.random.default_rng(3)
    pinv = np.linalg.pinv(B)                       # the minimum-norm solution of B f = tau (SVD)
    for _ in range(200):
        tau = rng.normal(size=6) * [10, 10, 10, 1, 1, 1]
        f = allocate(B, tau, lo, hi)
        assert np.all(pinv @ tau >= lo) and np.all(pinv @ tau <= hi)
        np.testing.assert_allclose(f, pinv @ tau, rtol=0, atol=1e-12)
        np.testing.assert_allclose(B @ f, tau, rtol=0, atol=1e-12)


def test_weighted_minimum_norm_minimises_the_weighted_norm():
    # two thrusters pushing the same DOF: min w1 f1^2 + w2 f2^2 subject to f1 + f2 = 10 gives f_i ~ 1 / w_i
    B = np.zeros((6, 2))
    B[0] = 1.0
    f = allocate(B, [10, 0, 0, 0, 0, 0], -50, 50, thruster_weights=[1.0, 4.0], uncontrolled=(1, 2, 3, 4, 5))
    np.testing.assert_allclose(f, [8.0, 2.0], rtol=1e-12)


@pytest.mark.slow
def test_bounded_solution_equals_scipy_lsq_linear_on_10000_demands(heavy):
    """The issue's test: min ||S (B f - tau)||^2 + eps ||f||^2 in the box, 10,000 demands in and out of reach."""
    B, lo, hi = heavy
    alloc = build_allocation(B, lo, hi)
    work, f = allocation_work(8), np.zeros(8)
    s = default_weights(B, lo, hi)
    eps = DEFAULT_EPSILON * np.linalg.svd(s[:, None] * B, compute_uv=False)[-1] ** 2   # relative to S B
    # the weights: the priorities over each DOF's reach, the mean of the largest force or moment either way
    reach = np.array([np.sqrt(0.5) * 2 * (hi[0] - lo[0]), 0, 0, 0, 0, 0])
    np.testing.assert_allclose(s[0], DEFAULT_PRIORITIES[0] / reach[0], rtol=1e-9)
    np.testing.assert_allclose(s[2], DEFAULT_PRIORITIES[2] / (2 * (hi[4] - lo[4])), rtol=1e-9)
    A = np.vstack([s[:, None] * B, np.sqrt(eps) * np.eye(8)])
    rng = np.random.default_rng(11)
    # scales from well inside to four times beyond the largest force per DOF (129 N, 206 N, 35 N m)
    scale = np.array([130, 130, 200, 35, 19, 35]) * rng.uniform(0.0, 4.0, (10_000, 1))
    demands = rng.uniform(-1, 1, (10_000, 6)) * scale
    worst, outside = 0.0, 0
    for tau in demands:
        iterations = allocate_into(alloc, tau, f, work)
        outside += iterations > 0
        assert np.all(f >= lo) and np.all(f <= hi), "a thrust outside its limits"
        ref = lsq_linear(A, np.concatenate([s * tau, np.zeros(8)]), bounds=(lo, hi), method="bvls", tol=1e-14)
        mine, theirs = _cost(B, f, tau, s, eps), _cost(B, ref.x, tau, s, eps)
        worst = max(worst, (mine - theirs) / theirs)
    assert worst < 1e-9
    assert 2_000 < outside < 9_000, outside          # both cases are exercised


def test_priorities_keep_attitude_then_depth_when_the_thrusters_saturate(heavy):
    B, lo, hi = heavy
    tau = np.array([400.0, 0, -100.0, 0, 0, 0])      # surge far beyond reach, heave within it
    f = allocate(B, tau, lo, hi)
    achieved = B @ f
    assert abs(achieved[2] - tau[2]) < 1e-2 * abs(achieved[0] - tau[0])   # heave kept, surge given up
    assert np.all(np.abs(achieved[3:5]) < 0.05)
    # heave beyond reach with a pitch demand: the vehicle keeps its pitch and gives up depth
    tau = np.array([0, 0, -300.0, 0, 5.0, 0])
    achieved = B @ allocate(B, tau, lo, hi)
    assert abs(achieved[4] - 5.0) < 0.05 and achieved[2] > -206.0
    level = B @ allocate(B, tau, lo, hi, weights=[1, 1, 10, 10, 10, 1])    # depth weighed like pitch, in N and N m
    assert abs(level[4] - 5.0) > 1.0


def test_attainable_forces_equal_an_independent_linear_programme(heavy):
    B, lo, hi = heavy
    reach = attainable(B, lo, hi)
    # surge alone with the others at zero: by symmetry two thrusters push forward and two pull backward,
    # each at 45 deg, so the best is 0.7071 * (2 f_max + 2 |f_min|) (the reverse thrust of the T200 is weaker)
    surge = np.sqrt(0.5) * 2 * (hi[0] - lo[0])
    np.testing.assert_allclose(reach[0], [surge, -surge], rtol=1e-9)
    np.testing.assert_allclose(reach[2], [4 * -lo[4], -4 * hi[4]], rtol=1e-9)   # vertical thrusters push up (-z)
    res = linprog(-B[5], A_eq=B[:5], b_eq=np.zeros(5), bounds=list(zip(lo, hi)))
    np.testing.assert_allclose(reach[5, 0], -res.fun, rtol=1e-9)


def test_a_rank_deficient_thruster_set_names_the_missing_dofs():
    # the four horizontal thrusters alone, in the plane of the body origin: no heave, roll or pitch at all
    v = load_vehicle("bluerov2-heavy")
    B = v.B[:, :4].copy()
    B[3:] = np.cross(np.array([t.position * [1, 1, 0] for t in v.thrusters[:4]]),
                     np.array([t.direction for t in v.thrusters[:4]])).T
    with pytest.raises(ConfigurationError, match=r"cannot produce heave, roll, pitch \(rank of B is 3") as exc:
        build_allocation(B, -40, 50)
    assert exc.value.field == "heave"
    f = allocate(B, [10, 5, 0, 0, 0, 1], -40, 50, uncontrolled=(2, 3, 4))   # declared uncontrolled: allocated
    np.testing.assert_allclose((B @ f)[[0, 1, 5]], [10, 5, 1], atol=1e-12)
    # 8.5 cm below the origin (the Heavy's), surge and sway come with pitch and roll moments: neither alone
    with pytest.raises(ConfigurationError, match="cannot produce surge, sway, heave, roll, pitch "):
        build_allocation(v.B[:, :4], -40, 50)


@pytest.mark.parametrize("kwargs, field", [
    (dict(f_min=1.0, f_max=5.0), "f_min"),
    (dict(f_min=-1.0, f_max=-0.5), "f_max"),
    (dict(f_min=np.nan, f_max=5.0), "f_min"),
])
def test_impossible_limits_are_refused(heavy, kwargs, field):
    B, _, _ = heavy
    with pytest.raises(ConfigurationError) as exc:
        build_allocation(B, **kwargs)
    assert exc.value.field == field
    assert "f_min <= 0 <= f_max" in str(exc.value) or "finite" in str(exc.value)


def test_a_stopped_thruster_gets_no_thrust(heavy):
    B, lo, hi = heavy
    lo, hi = lo.copy(), hi.copy()
    lo[4] = hi[4] = 0.0
    f = allocate(B, [0, 0, -60.0, 0, 0, 0], lo, hi)
    assert f[4] == 0.0
    np.testing.assert_allclose((B @ f)[2], -60.0, rtol=1e-6)   # the other three vertical thrusters make up for it


def test_the_active_set_method_does_not_cycle(heavy):
    """Degenerate bounds (a multiplier of rounding size) once made the method release and re-block a thruster
    until its iteration cap: a strictly convex box QP in 8 variables needs a handful of active-set changes."""
    B, lo, hi = heavy
    rng = np.random.default_rng(5)
    reach = attainable(B, lo, hi)
    worst = 0
    for lo_, hi_ in ((lo, hi), (np.where(np.arange(8) == 4, 0.0, lo), np.where(np.arange(8) == 4, 0.0, hi))):
        alloc = build_allocation(B, lo_, hi_)
        work, f = allocation_work(8), np.zeros(8)
        demands = rng.uniform(-1.5, 1.5, (15_000, 6)) * np.abs(reach).max(axis=1)
        for tau in np.clip(demands, reach[:, 1], reach[:, 0]):   # as the loop sends them: within each DOF's reach
            worst = max(worst, allocate_into(alloc, tau, f, work))
    assert worst <= 24, worst                                     # 3 n; a cycle runs to the cap of 100


def test_zero_weight_on_a_controlled_dof_is_refused(heavy):
    B, lo, hi = heavy
    with pytest.raises(ConfigurationError, match="zero for the controlled DOFs yaw") as exc:
        build_allocation(B, lo, hi, weights=[1, 1, 1, 1, 1, 0])
    assert exc.value.field == "weights"
