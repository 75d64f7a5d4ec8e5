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
    epsilon_floor,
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


def _problem(B, lo, hi, weights=None, epsilon=DEFAULT_EPSILON):   # the default: above the floor here
    """The documented bounded problem as least squares, min ||A f - b||^2 in the box, built here from its definition."""
    s = default_weights(B, lo, hi) if weights is None else np.asarray(weights, dtype=float)
    eps = epsilon * np.linalg.svd(s[:, None] * B, compute_uv=False)[-1] ** 2   # relative to S B
    A = np.vstack([s[:, None] * B, np.sqrt(eps) * np.eye(B.shape[1])])
    return A, (lambda tau: np.concatenate([s * tau, np.zeros(B.shape[1])]))


def _scipy_minimiser(A, b, lo, hi):
    """scipy's bounded least squares: BVLS, or its trust-region method where BVLS stops at a higher cost."""
    best = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-15).x
    other = lsq_linear(A, b, bounds=(lo, hi), method="trf", tol=1e-15).x
    cost = lambda x: float(np.sum((A @ x - b) ** 2))   # noqa: E731
    return other if cost(other) < cost(best) else best


def _kkt_violation(A, b, f, lo, hi) -> float:
    """How far f is from the optimality conditions of the box QP, as a fraction of the gradient's scale: 0 at the
    minimiser (free variables: zero gradient; at f_min: gradient >= 0; at f_max: gradient <= 0)."""
    g = A.T @ (A @ f - b)
    scale = np.abs(A).T @ (np.abs(A) @ np.abs(f) + np.abs(b))
    at_lo, at_hi = f <= lo, f >= hi
    wrong = np.where(at_lo, np.minimum(g, 0), np.where(at_hi, np.maximum(g, 0), g))
    return float(np.max(np.abs(wrong) / scale))


def _demands_at_the_limits(B, lo, hi, rng, count):
    """Random demands up to four times each DOF's reach, each DOF alone in steps, and corners of the attainable set."""
    reach = attainable(B, lo, hi)
    top = np.abs(reach).max(axis=1)
    random = rng.uniform(-1, 1, (count, 6)) * top * rng.uniform(0.0, 4.0, (count, 1))
    pure = [sign * k * reach[i, 0 if sign > 0 else 1] * np.eye(6)[i] / abs(reach[i, 0 if sign > 0 else 1])
            * abs(reach[i, 0 if sign > 0 else 1]) for i in range(6) for sign in (1, -1) for k in (0.9, 1.0, 1.1, 2, 4)]
    corners = [np.array([reach[i, rng.integers(2)] if i in dofs else 0.0 for i in range(6)]) * k
               for dofs in [(0, 1), (0, 2), (2, 4), (0, 5), (1, 3), (0, 1, 2), (0, 2, 4), (2, 3, 4), (0, 1, 5)]
               for k in (0.8, 1.0, 1.5)]
    return [*random, *pure, *corners, np.array([250.0, 0, 0, 0, 0, 0])]


@pytest.mark.slow
def test_at_the_limits_the_forces_are_scipys_minimiser_to_a_micronewton(heavy):
    """min ||S (B f - tau)||^2 + eps ||f||^2 in the box has one minimiser: the forces themselves must be it, not
    merely a cost as low (the horizontal thrusters can push against each other along B's null space for free)."""
    B, lo, hi = heavy
    alloc = build_allocation(B, lo, hi)
    A, rhs = _problem(B, lo, hi)
    np.testing.assert_allclose(alloc.A, A, rtol=1e-12, atol=0)      # the problem packed is the documented one
    work, f = allocation_work(8), np.zeros(8)
    rng = np.random.default_rng(11)
    worst, worst_kkt, at_limits = 0.0, 0.0, 0
    for tau in _demands_at_the_limits(B, lo, hi, rng, 1500):
        if allocate_into(alloc, tau, f, work) == 0:
            continue                                   # within the limits: the minimum-norm solution (above)
        at_limits += 1
        assert np.all(f >= lo) and np.all(f <= hi), "a thrust outside its limits"
        b = rhs(tau)
        worst = max(worst, float(np.abs(f - _scipy_minimiser(A, b, lo, hi)).max()))
        worst_kkt = max(worst_kkt, _kkt_violation(A, b, f, lo, hi))
    assert at_limits > 800, at_limits                  # the case under test is exercised
    assert worst < 1e-6, worst                         # N
    assert worst_kkt < 1e-12, worst_kkt


def test_the_default_weights_are_the_priorities_over_each_dofs_reach(heavy):
    B, lo, hi = heavy
    s = default_weights(B, lo, hi)
    # surge: two thrusters push forward and two pull backward, each at 45 deg; heave: four vertical thrusters
    np.testing.assert_allclose(s[0], DEFAULT_PRIORITIES[0] / (np.sqrt(0.5) * 2 * (hi[0] - lo[0])), rtol=1e-9)
    np.testing.assert_allclose(s[2], DEFAULT_PRIORITIES[2] / (2 * (hi[4] - lo[4])), rtol=1e-9)


def test_a_surge_demand_beyond_reach_keeps_the_vertical_thrusters_apart_from_their_limits(heavy):
    """250 N of surge (the reach is 129 N): the horizontal thrusters saturate, the vertical ones only hold the
    pitch the surge thrust makes; none of them at a limit, as the minimiser (scipy) has it."""
    B, lo, hi = heavy
    tau = np.array([250.0, 0, 0, 0, 0, 0])
    f = allocate(B, tau, lo, hi)
    A, rhs = _problem(B, lo, hi)
    np.testing.assert_allclose(f, _scipy_minimiser(A, rhs(tau), lo, hi), rtol=0, atol=1e-6)
    assert np.all((f[4:] > lo[4:] + 1.0) & (f[4:] < hi[4:] - 1.0)), f


def test_the_weights_scale_changes_nothing(heavy):
    """The problem's minimiser does not depend on the units of the weights: S scaled by 1e10 or 1e-10."""
    B, lo, hi = heavy
    s = default_weights(B, lo, hi)
    rng = np.random.default_rng(2)
    for tau in _demands_at_the_limits(B, lo, hi, rng, 100):
        f = allocate(B, tau, lo, hi, weights=s)
        for k in (1e10, 1e-10):
            np.testing.assert_allclose(allocate(B, tau, lo, hi, weights=k * s), f, rtol=0, atol=1e-7)  # 0.1 uN: rounding


def test_inside_the_limits_the_bounded_problem_costs_within_epsilon_of_the_minimum_norm(heavy):
    """The minimum-norm solution is the eps -> 0 limit: its cost exceeds the bounded problem's by < epsilon."""
    B, lo, hi = heavy
    A, rhs = _problem(B, lo, hi)
    rng = np.random.default_rng(4)
    for tau in rng.normal(size=(50, 6)) * [10, 10, 10, 1, 1, 1]:
        f, b = allocate(B, tau, lo, hi), rhs(tau)
        ref = _scipy_minimiser(A, b, lo, hi)
        mine, theirs = np.sum((A @ f - b) ** 2), np.sum((A @ ref - b) ** 2)
        assert 0 <= (mine - theirs) / theirs < DEFAULT_EPSILON


def test_an_epsilon_lost_in_rounding_is_refused(heavy):
    """eps = 1e-10 sigma_min^2 sits at the rounding of the weighted problem (q u kappa^2 = 3e-11, kappa = 143 here);
    the floor is 1e4 times that rounding, and the default is above it."""
    B, lo, hi = heavy
    sigma = np.linalg.svd(default_weights(B, lo, hi)[:, None] * B, compute_uv=False)
    floor = 1e4 * 14 * 2.0 ** -53 * (sigma[0] / sigma[-1]) ** 2
    assert floor == pytest.approx(epsilon_floor(sigma, np.ones(8)), rel=1e-12)
    assert 1e-10 < floor < DEFAULT_EPSILON
    with pytest.raises(ConfigurationError, match=r"epsilon = 1e-10: the regulariser is lost in the rounding .* "
                                                 r"allowed: epsilon >= ") as exc:
        build_allocation(B, lo, hi, epsilon=1e-10)
    assert exc.value.field == "epsilon"
    build_allocation(B, lo, hi, epsilon=2 * floor)


def test_a_failed_linear_programme_is_an_error_not_a_reach_of_zero(heavy, monkeypatch):
    import scipy.optimize
    from scipy.optimize import OptimizeResult

    from auvtrack.control import allocation

    B, lo, hi = heavy
    allocation._attainable.cache_clear()          # the reach is solved once per process: solve it again here
    monkeypatch.setattr(scipy.optimize, "linprog", lambda *a, **k: OptimizeResult(
        success=False, status=4, message="Numerical difficulties encountered", x=np.zeros(8)))
    with pytest.raises(ConfigurationError, match="largest surge the thrusters give alone could not be found: the "
                                                 "linear programme failed \\(Numerical difficulties") as exc:
        attainable(B, lo, hi)
    assert exc.value.field == "surge"


def test_one_limit_for_all_thrusters_may_be_a_number_or_a_one_element_array(heavy):
    B, _, _ = heavy
    tau = np.array([300.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(allocate(B, tau, np.array([-40.0]), [50.0]), allocate(B, tau, -40.0, 50.0))


@pytest.mark.parametrize("kwargs, field, message", [
    (dict(f_min=np.full(7, -40.0), f_max=50.0), "f_min", "one number or 8 numbers"),
    (dict(f_min=-40.0, f_max=[[50.0]]), "f_max", "one number or 8 numbers"),
    (dict(f_min=-40.0, f_max="fast"), "f_max", "one number or 8 numbers"),
    (dict(f_min=-40.0, f_max=50.0, uncontrolled=range(6)), "uncontrolled", "at least one controlled DOF"),
    (dict(f_min=-40.0, f_max=50.0, uncontrolled=(-1,)), "uncontrolled", "DOF indices 0 to 5"),
    (dict(f_min=-40.0, f_max=50.0, uncontrolled=(6,)), "uncontrolled", "DOF indices 0 to 5"),
    (dict(f_min=-40.0, f_max=50.0, uncontrolled=(2.5,)), "uncontrolled", "DOF indices 0 to 5"),
    (dict(f_min=-40.0, f_max=50.0, uncontrolled=(True,)), "uncontrolled", "DOF indices 0 to 5"),
    (dict(f_min=-40.0, f_max=50.0, epsilon=True), "epsilon", "a finite number > 0"),
])
def test_bad_allocation_arguments_are_named(heavy, kwargs, field, message):
    B, _, _ = heavy
    with pytest.raises(ConfigurationError, match=message) as exc:
        allocate(B, np.zeros(6), **kwargs)
    assert exc.value.field == field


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


def test_the_reach_solved_once_is_handed_out_as_a_copy(heavy):
    """attainable's 12 linear programmes are solved once per process (an environment's every reset asked again):
    the answer is the same as a fresh solve, and a caller that changes its copy changes nothing else."""
    from auvtrack.control import allocation

    B, lo, hi = heavy
    first = attainable(B, lo, hi)
    first[0, 0] = 999.0
    again = attainable(B, lo, hi)
    allocation._attainable.cache_clear()
    np.testing.assert_array_equal(again, attainable(B, lo, hi))
    assert again[0, 0] != 999.0
