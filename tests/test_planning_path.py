"""Tests of the spatial path planner (paper §III-A and §III-B).

Numbers are checked against independent results: the closed-form rest-to-rest
quintic, finite differences, NumPy's own polynomial evaluation of the stored
coefficients, scipy's quintic interpolating spline (``make_interp_spline``),
the paper's global-Θ matrix P built literally from eq. (15)–(21), and the
paper's ψ_f = 0.9409 rad for Table I.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.polynomial.polynomial as npoly
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import make_interp_spline

from auvtrack.errors import PlanningError
from auvtrack.planning import (
    OnlinePlanner,
    QuinticPath,
    RestToRestQuintic,
    plan_path,
    solve_window,
    vertical_duration,
    window_matrix,
)
from auvtrack.planning.online import MIN_REPLAN_SEGMENT

# Table I, way-points 2..11 (x, y, z) [m]: the 3D part of the paper's mission.
TABLE_I = np.array(
    [
        (0, 0, 20),
        (40, 60, 20),
        (80, 80, 20),
        (120, 60, 20),
        (160, 80, 20),
        (200, 80, 20),
        (240, 80, 30),
        (280, 80, 40),
        (320, 80, 50),
        (360, 80, 40),
    ],
    dtype=float,
)
PSI_F_PAPER = 0.9409  # rad, paper §VI


# -- helpers: independent evaluation ---------------------------------------------------------


def seg_eval(path: QuinticPath, i: int, sigma: float, derivative: int) -> np.ndarray:
    """d^k/dσ^k of segment i at σ, evaluated by NumPy from the raw coefficients."""
    c = path.coeffs[i]  # (6, 3), ascending powers
    return np.array([npoly.polyval(sigma, npoly.polyder(c[:, k], derivative)) for k in range(3)])


def joint_jumps(path: QuinticPath, max_derivative: int) -> np.ndarray:
    """|left − right| of derivatives 0..max_derivative at every inner break, shape (n_breaks-2, d+1, 3)."""
    h = np.diff(path.breaks)
    return np.array(
        [
            [np.abs(seg_eval(path, i - 1, h[i - 1], d) - seg_eval(path, i, 0.0, d)) for d in range(max_derivative + 1)]
            for i in range(1, path.n_segments)
        ]
    )


def oracle(theta_nodes, points, v0, a0):
    """scipy's quintic interpolating spline with the window's boundary conditions (NOTES.md)."""
    zero = np.zeros(points.shape[1])
    return make_interp_spline(
        np.asarray(theta_nodes, float), points, k=5, bc_type=([(1, v0), (2, a0)], [(1, zero), (2, zero)])
    )


def random_mission(rng: np.random.Generator, n: int, box: float = 200.0) -> np.ndarray:
    return rng.uniform(-box, box, size=(n, 3))


# -- §III-A: rest-to-rest quintic -------------------------------------------------------------


def test_vertical_duration_paper_value():
    assert vertical_duration(20.0, 0.4) == 93.75  # §III-A / §VI
    assert vertical_duration(-20.0, 0.4) == 93.75
    assert vertical_duration(0.0, 1.0) == 0.0


@pytest.mark.parametrize("w_max", [0.0, -0.4, math.nan, math.inf, "fast"])
def test_vertical_duration_rejects_bad_w_max(w_max):
    with pytest.raises(PlanningError, match="w_max"):
        vertical_duration(20.0, w_max)


def test_quintic_boundary_values_and_hold():
    T = vertical_duration(20.0, 0.4)
    q = RestToRestQuintic(10.0, T, [0.0, 0.0, 0.0], [20.0, 0.1, PSI_F_PAPER])  # z, θ, ψ together
    end = np.array([20.0, 0.1, PSI_F_PAPER])
    np.testing.assert_allclose(q.evaluate(10.0), [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(q.evaluate(10.0 + T), end, rtol=1e-15)
    for d in (1, 2):
        np.testing.assert_allclose(q.evaluate([10.0, 10.0 + T], d), 0.0, atol=1e-15)
    # held outside the transition, all derivatives zero there
    np.testing.assert_array_equal(q.evaluate([-5.0, 0.0, 9.999]), np.zeros((3, 3)))
    np.testing.assert_array_equal(q.evaluate([200.0, 1e6]), np.tile(end, (2, 1)))
    for d in (1, 2, 3):
        np.testing.assert_array_equal(q.evaluate([0.0, 200.0], d), np.zeros((2, 3)))
    # jerk at the start is the polynomial's: 60 h / T^3
    np.testing.assert_allclose(q.evaluate(10.0, 3), 60.0 * end / T**3, rtol=1e-14)
    # midpoint value is half way
    np.testing.assert_allclose(q.evaluate(10.0 + T / 2), end / 2, rtol=1e-15)


def test_quintic_peak_speed_is_w_max_at_midpoint():
    T = vertical_duration(20.0, 0.4)
    q = RestToRestQuintic(0.0, T, 0.0, 20.0)
    assert float(q.evaluate(T / 2, 1)) == pytest.approx(0.4, rel=1e-14)
    assert float(q.peak_rate) == pytest.approx(15 * 20 / (8 * T), rel=1e-15)
    t = np.linspace(0.0, T, 20001)
    speed = q.evaluate(t, 1)
    assert speed.max() == pytest.approx(0.4, rel=1e-12)
    assert t[np.argmax(speed)] == pytest.approx(T / 2, abs=T / 20000)
    assert speed.min() >= 0.0


def test_quintic_coefficients_are_eq_9():
    h, T, z0 = 20.0, 93.75, 3.0
    q = RestToRestQuintic(0.0, T, z0, z0 + h)
    # eq. (9) as printed: α5 = 12h/(2T^5), α4 = −30h/(2T^4), α3 = 20h/(2T^3), α2 = α1 = 0, α0 = z0
    expected = [z0, 0.0, 0.0, 20 * h / (2 * T**3), -30 * h / (2 * T**4), 12 * h / (2 * T**5)]
    np.testing.assert_allclose(q.coefficients(), expected, rtol=1e-15, atol=0)
    t = np.linspace(0.0, T, 101)
    for d in range(4):
        np.testing.assert_allclose(
            q.evaluate(t, d), npoly.polyval(t, npoly.polyder(expected, d)), rtol=1e-12, atol=1e-12
        )


def test_quintic_derivatives_match_finite_differences():
    q = RestToRestQuintic(2.0, 7.0, [1.0, -3.0], [4.0, 5.0])
    t = np.linspace(2.5, 8.5, 13)
    eps = 1e-5
    for d in (1, 2, 3):
        fd = (q.evaluate(t + eps, d - 1) - q.evaluate(t - eps, d - 1)) / (2 * eps)
        np.testing.assert_allclose(q.evaluate(t, d), fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(t0=0.0, duration=0.0, start=0.0, end=1.0), "duration"),
        (dict(t0=0.0, duration=-1.0, start=0.0, end=1.0), "duration"),
        (dict(t0=math.nan, duration=1.0, start=0.0, end=1.0), "t0"),
        (dict(t0=0.0, duration=1.0, start=[0.0, math.inf], end=[1.0, 1.0]), "start"),
        (dict(t0=0.0, duration=1.0, start=[0.0, 0.0], end=[1.0, 1.0, 1.0]), "shape"),
    ],
)
def test_quintic_rejects_bad_arguments(kwargs, word):
    with pytest.raises(PlanningError, match=word):
        RestToRestQuintic(**kwargs)


def test_quintic_rejects_bad_derivative():
    with pytest.raises(PlanningError, match="derivative"):
        RestToRestQuintic(0.0, 1.0, 0.0, 1.0).evaluate(0.5, derivative=4)


# -- §III-B: one window, eq. (15)–(21) --------------------------------------------------------


def paper_global_matrix(theta: np.ndarray) -> np.ndarray:
    """P of the paper, built literally from eq. (15)–(20) in global Θ, descending powers.

    The misprint of eq. (16) is fixed (fifth entry 1).
    """

    def p(t):
        return np.array([t**5, t**4, t**3, t**2, t, 1.0])

    def v(t):
        return np.array([5 * t**4, 4 * t**3, 3 * t**2, 2 * t, 1.0, 0.0])

    def a(t):
        return np.array([20 * t**3, 12 * t**2, 6 * t, 2.0, 0.0, 0.0])

    def r(t):
        return np.array([60 * t**2, 24 * t, 6.0, 0.0, 0.0, 0.0])

    def s(t):
        return np.array([120 * t, 24.0, 0.0, 0.0, 0.0, 0.0])

    O = np.zeros(6)
    t0, t1, t2, t3 = theta
    rows = [
        [a(t0), O, O],
        [v(t0), O, O],
        [p(t0), O, O],
        [p(t1), O, O],
        [O, p(t1), O],
        [-v(t1), v(t1), O],
        [-a(t1), a(t1), O],
        [-r(t1), r(t1), O],
        [-s(t1), s(t1), O],
        [O, p(t2), O],
        [O, O, p(t2)],
        [O, -v(t2), v(t2)],
        [O, -a(t2), a(t2)],
        [O, -r(t2), r(t2)],
        [O, -s(t2), s(t2)],
        [O, O, a(t3)],
        [O, O, v(t3)],
        [O, O, p(t3)],
    ]
    return np.array([np.concatenate(row) for row in rows])


def test_window_equals_paper_global_theta_system():
    rng = np.random.default_rng(11)
    pts = random_mission(rng, 4)
    v0, a0 = rng.normal(scale=30.0, size=(2, 3))
    theta = np.array([0.0, 1.0, 2.0, 3.0])  # first window, where global Θ is well conditioned
    x_way = np.zeros((18, 3))
    x_way[0], x_way[1], x_way[2] = a0, v0, pts[0]
    x_way[3] = x_way[4] = pts[1]
    x_way[9] = x_way[10] = pts[2]
    x_way[17] = pts[3]
    x_coff = np.linalg.solve(paper_global_matrix(theta), x_way)  # eq. (21)
    coeffs = solve_window(pts, v0, a0)
    for i in range(3):
        glob = x_coff[6 * i : 6 * i + 6][::-1]  # ascending powers of global Θ
        s = np.linspace(0.0, 1.0, 9)
        for k in range(3):
            np.testing.assert_allclose(
                npoly.polyval(s, coeffs[i, :, k]), npoly.polyval(theta[i] + s, glob[:, k]), rtol=1e-10, atol=1e-9
            )


def test_local_parameter_fixes_remark_1_conditioning():
    # The paper's P at way-point 1000 is numerically singular; the local P is the same matrix at every step.
    cond_global = np.linalg.cond(paper_global_matrix(np.arange(1000.0, 1004.0)))
    cond_local = np.linalg.cond(window_matrix((1.0, 1.0, 1.0)))
    assert cond_global > 1e15
    assert cond_local < 1e4
    np.testing.assert_array_equal(window_matrix((1.0, 1.0, 1.0)), window_matrix((1.0, 1.0, 1.0)))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n_pts", [2, 3, 4])
def test_window_matches_scipy_spline(seed, n_pts):
    rng = np.random.default_rng(seed)
    pts = random_mission(rng, n_pts)
    v0, a0 = rng.normal(scale=50.0, size=(2, 3))
    coeffs = solve_window(pts, v0, a0)
    spline = oracle(np.arange(n_pts), pts, v0, a0)
    s = np.linspace(0.0, 1.0, 11)
    for i in range(n_pts - 1):
        for d in range(5):  # C4 inside the window: jerk and snap agree with the spline too
            got = np.stack([npoly.polyval(s, npoly.polyder(coeffs[i, :, k], d)) for k in range(3)], axis=-1)
            np.testing.assert_allclose(got, spline(i + s, nu=d), rtol=1e-9, atol=1e-9 * (1 + np.abs(pts).max()))


@pytest.mark.parametrize("lengths", [(0.05, 1.0, 1.0), (0.37, 1.0), (0.6,), (1.0, 2.5, 0.5)])
def test_window_general_lengths_match_scipy_spline(lengths):
    rng = np.random.default_rng(5)
    n_pts = len(lengths) + 1
    pts = random_mission(rng, n_pts)
    v0, a0 = rng.normal(scale=20.0, size=(2, 3))
    coeffs = solve_window(pts, v0, a0, lengths)
    nodes = np.concatenate([[0.0], np.cumsum(lengths)])
    spline = oracle(nodes, pts, v0, a0)
    for i, h in enumerate(lengths):
        s = np.linspace(0.0, h, 7)
        for d in range(3):
            got = np.stack([npoly.polyval(s, npoly.polyder(coeffs[i, :, k], d)) for k in range(3)], axis=-1)
            np.testing.assert_allclose(got, spline(nodes[i] + s, nu=d), rtol=1e-8, atol=1e-7)


def test_two_point_window_is_the_rest_to_rest_quintic():
    p0, p1 = np.array([1.0, -2.0, 20.0]), np.array([41.0, 58.0, 25.0])
    coeffs = solve_window(np.array([p0, p1]), np.zeros(3), np.zeros(3))
    q = RestToRestQuintic(0.0, 1.0, p0, p1)
    np.testing.assert_allclose(coeffs[0], q.coefficients(), rtol=1e-12, atol=1e-12)


def test_compiled_lu_solve_matches_numpy():
    import scipy.linalg

    from auvtrack.planning.window import lu_solve_inplace

    rng = np.random.default_rng(1)
    A = rng.normal(size=(18, 18))
    b = rng.normal(size=(18, 3))
    lu, piv = scipy.linalg.lu_factor(A)
    x = b.copy()
    lu_solve_inplace(lu, piv, x)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def test_window_rhs_is_x_way_of_eq_21():
    from auvtrack.planning.window import window_rhs

    pts = np.arange(12.0).reshape(4, 3) + 1.0
    v0, a0 = np.array([0.1, 0.2, 0.3]), np.array([-1.0, -2.0, -3.0])
    expected = np.zeros((18, 3))
    expected[[0, 1, 2, 3, 4, 9, 10, 17]] = [a0, v0, pts[0], pts[1], pts[1], pts[2], pts[2], pts[3]]
    np.testing.assert_array_equal(window_rhs(pts, v0, a0), expected)


def test_solve_window_rejects_bad_input():
    with pytest.raises(PlanningError, match="n_pts"):
        solve_window(np.zeros((5, 3)), np.zeros(3), np.zeros(3))
    with pytest.raises(PlanningError, match="v0"):
        solve_window(np.eye(3), [0.0, math.nan, 0.0], np.zeros(3))
    with pytest.raises(PlanningError, match="lengths"):
        solve_window(np.eye(3), np.zeros(3), np.zeros(3), (1.0, 0.0))


# -- QuinticPath ------------------------------------------------------------------------------


def test_path_evaluate_matches_numpy_polyval_and_shapes():
    rng = np.random.default_rng(3)
    path = plan_path(random_mission(rng, 9), rng.normal(size=3), rng.normal(size=3))
    theta = np.sort(rng.uniform(path.theta_start, path.theta_end, 50))
    idx = np.searchsorted(path.breaks, theta, side="right") - 1
    for d in range(6):
        expected = np.array([seg_eval(path, i, t - path.breaks[i], d) for i, t in zip(idx, theta)])
        np.testing.assert_allclose(path.evaluate(theta, d), expected, rtol=1e-12, atol=1e-9)
    assert path.evaluate(2.5).shape == (3,)
    assert path.evaluate(theta).shape == (50, 3)
    assert path.evaluate(theta.reshape(5, 10), 1).shape == (5, 10, 3)
    assert path.n_segments == 8 and path.theta_start == 0.0 and path.theta_end == 8.0


@pytest.mark.parametrize("theta", [-1e-12, 8.000001, math.nan, [1.0, 9.0]])
def test_path_rejects_theta_out_of_range(theta):
    path = plan_path(random_mission(np.random.default_rng(0), 9))
    with pytest.raises(PlanningError, match="theta"):
        path.evaluate(theta)


def test_path_rejects_bad_derivative_order():
    path = plan_path(TABLE_I)
    with pytest.raises(PlanningError, match="derivative"):
        path.evaluate(1.0, derivative=6)


def test_sample_hits_every_break():
    path = plan_path(TABLE_I)
    smp = path.sample(4)
    assert smp.theta.shape == (9 * 4 + 1,)
    np.testing.assert_array_equal(smp.theta[::4], path.breaks)
    np.testing.assert_allclose(smp.position[::4], TABLE_I, atol=1e-12)
    np.testing.assert_allclose(smp.first, path.evaluate(smp.theta, 1), rtol=0, atol=0)
    with pytest.raises(PlanningError, match="samples_per_segment"):
        path.sample(0)


# -- the online planner -----------------------------------------------------------------------


def test_table_i_interpolates_and_is_rest_to_rest():
    path = plan_path(TABLE_I)
    np.testing.assert_allclose(path.evaluate(np.arange(10.0)), TABLE_I, rtol=0, atol=1e-12)
    for theta in (path.theta_start, path.theta_end):
        for d in (1, 2):
            np.testing.assert_allclose(path.evaluate(theta, d), 0.0, atol=1e-12)
    jumps = joint_jumps(path, 2)
    assert jumps.max() < 1e-10


@pytest.mark.parametrize("n", [4, 10])
def test_table_i_heading_psi_f(n):
    path = plan_path(TABLE_I[:n])
    direction = path.tangent_direction(0.0)
    psi_f = math.atan2(direction[1], direction[0])
    assert psi_f == pytest.approx(PSI_F_PAPER, abs=1e-3)
    assert psi_f == pytest.approx(0.94046, abs=1e-5)
    # independent: p' = p'' = 0 at Θ = 0, so the direction is that of p''' of scipy's first window
    jerk = oracle(np.arange(4.0), TABLE_I[:4], np.zeros(3), np.zeros(3))(0.0, nu=3)
    np.testing.assert_allclose(direction, jerk / np.linalg.norm(jerk), atol=1e-12)
    # and it is the limit of p'(Θ)/|p'(Θ)| as Θ → 0+
    v = path.evaluate(1e-4, 1)
    np.testing.assert_allclose(direction, v / np.linalg.norm(v), atol=1e-3)


def test_tangent_direction_at_end_and_inside():
    path = plan_path(TABLE_I)
    v = path.evaluate(4.3, 1)
    np.testing.assert_allclose(path.tangent_direction(4.3), v / np.linalg.norm(v), rtol=1e-14)
    # at the end (rest) the direction is the limit from the left
    v_end = path.evaluate(path.theta_end - 1e-4, 1)
    np.testing.assert_allclose(path.tangent_direction(path.theta_end), v_end / np.linalg.norm(v_end), atol=1e-3)
    assert path.tangent_direction([0.0, 4.3, 9.0]).shape == (3, 3)


def test_tangent_direction_uses_first_nonvanishing_derivative_and_side():
    e = np.array([0.6, 0.0, 0.8])
    # p = σ² e: p'(0) = 0, p''(0) = 2e; leaving Θ = 0 it moves along +e
    start = QuinticPath([0.0, 1.0], np.outer([0, 0, 1, 0, 0, 0], e)[None], [[0.0, 0.0, 0.0]])
    np.testing.assert_allclose(start.tangent_direction(0.0), e, rtol=1e-15)
    # p = −(1 − σ)⁴ e: p' = p'' = p''' = 0 at σ = 1 and p''''(1) = −24e, yet p'(1 − δ) = 4δ³ e:
    # it arrives moving along +e, so the odd power δ³ flips the sign of p''''
    end = QuinticPath([0.0, 1.0], np.outer([-1, 4, -6, 4, -1, 0], e)[None], [[0.0, 0.0, 0.0]])
    v = end.evaluate(1.0 - 1e-3, 1)
    np.testing.assert_allclose(v / np.linalg.norm(v), e, rtol=1e-12)
    np.testing.assert_allclose(end.tangent_direction(1.0), e, rtol=1e-15)
    flat = QuinticPath([0.0, 1.0], np.zeros((1, 6, 3)), [[0.0, 0.0, 0.0]])
    with pytest.raises(PlanningError, match="constant"):
        flat.tangent_direction(0.5)


@pytest.mark.parametrize("seed", range(3))
def test_every_window_matches_scipy_oracle(seed):
    rng = np.random.default_rng(100 + seed)
    pts = random_mission(rng, 12)
    v0, a0 = rng.normal(scale=40.0, size=(2, 3))
    path = plan_path(pts, v0, a0)
    s = np.linspace(0.0, 1.0, 9)
    n = pts.shape[0]
    for j in range(n - 3):  # window j: way-points j..j+3, start state = the path's state at Θ = j
        start_v = v0 if j == 0 else path.evaluate(float(j), 1)
        start_a = a0 if j == 0 else path.evaluate(float(j), 2)
        spline = oracle(np.arange(4.0), pts[j : j + 4], start_v, start_a)
        used = range(3) if j == n - 4 else range(1)  # committed: first polynomial; last window: all three
        for i in used:
            for d in range(3):
                np.testing.assert_allclose(path.evaluate(j + i + s, d), spline(i + s, nu=d), rtol=1e-9, atol=1e-8)


def test_c2_at_window_joints_and_c4_inside_last_window():
    rng = np.random.default_rng(8)
    path = plan_path(random_mission(rng, 15))
    jumps = joint_jumps(path, 4)  # (13 inner breaks, 5 derivatives, 3)
    scale = np.abs(path.coeffs).max()
    assert jumps[:, :3].max() < 1e-11 * scale  # C2 everywhere
    assert jumps[-2:, 3:].max() < 1e-11 * scale  # C4 at the two inner nodes of the last window
    assert jumps[:-2, 3].max() > 1e-3  # committed joints are C2 only: jerk jumps (the paper's construction)


def test_early_missions_are_single_windows():
    rng = np.random.default_rng(21)
    pts = random_mission(rng, 4)
    v0, a0 = rng.normal(size=(2, 3))
    planner = OnlinePlanner(v0, a0)
    planner.add_waypoint(pts[0])
    with pytest.raises(PlanningError, match="at least 2"):
        planner.path()
    for n in (2, 3, 4):
        planner.add_waypoint(pts[n - 1])
        path = planner.path()
        np.testing.assert_array_equal(path.coeffs, solve_window(pts[:n], v0, a0))
        np.testing.assert_array_equal(path.breaks, np.arange(n, dtype=float))


@pytest.mark.parametrize("n", [2, 3])
def test_two_and_three_waypoint_missions_are_rest_to_rest(n):
    pts = TABLE_I[:n]
    path = plan_path(pts)
    np.testing.assert_allclose(path.evaluate(np.arange(float(n))), pts, atol=1e-12)
    for theta in (0.0, n - 1.0):
        for d in (1, 2):
            np.testing.assert_allclose(path.evaluate(theta, d), 0.0, atol=1e-12)
    if n == 2:  # a straight rest-to-rest quintic
        q = RestToRestQuintic(0.0, 1.0, pts[0], pts[1])
        s = np.linspace(0, 1, 11)
        np.testing.assert_allclose(path.evaluate(s), q.evaluate(s), atol=1e-12)


def test_online_equals_batch_bit_for_bit():
    rng = np.random.default_rng(42)
    pts = random_mission(rng, 300)
    v0, a0 = rng.normal(scale=10.0, size=(2, 3))
    one = OnlinePlanner(v0, a0)
    for p in pts:
        one.add_waypoint(p)
    batch = OnlinePlanner(v0, a0)
    batch.add_waypoints(pts)
    chunks = OnlinePlanner(v0, a0)
    for part in np.array_split(pts, 7):
        chunks.add_waypoints(part)
    ref = one.path()
    for other in (batch.path(), chunks.path(), plan_path(pts, v0, a0)):
        np.testing.assert_array_equal(other.breaks, ref.breaks)
        np.testing.assert_array_equal(other.coeffs, ref.coeffs)
    np.testing.assert_array_equal(one.waypoints, pts)
    assert one.n_waypoints == 300


def test_online_provisional_path_is_committed_prefix():
    # Adding a way-point never changes the path before the current last window's second segment.
    rng = np.random.default_rng(4)
    pts = random_mission(rng, 20)
    planner = OnlinePlanner()
    planner.add_waypoints(pts[:6])
    before = planner.path()
    frozen = planner.provisional_from
    assert frozen == 3.0
    planner.add_waypoint(pts[6])
    after = planner.path()
    k = int(frozen)
    np.testing.assert_array_equal(after.coeffs[:k], before.coeffs[:k])
    assert np.abs(after.coeffs[k + 1] - before.coeffs[k + 1]).max() > 1e-6  # the provisional part did change


@st.composite
def missions(draw):
    n = draw(st.integers(min_value=2, max_value=30))
    coord = st.floats(min_value=-500.0, max_value=500.0, allow_nan=False, allow_infinity=False)
    pts = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=n, max_size=n)), dtype=float)
    legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # no zero-length (or degenerate, sub-millimetre) legs
    assume(np.all(legs > 1e-3))
    return pts


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(missions())
def test_property_random_missions(pts):
    path = plan_path(pts)
    n = pts.shape[0]
    scale = 1.0 + np.abs(pts).max()
    np.testing.assert_allclose(path.evaluate(np.arange(float(n))), pts, rtol=0, atol=1e-12 * scale)
    if n > 2:
        jumps = joint_jumps(path, 2)
        deriv_scale = scale + np.abs(path.coeffs[:, 1:]).max()
        assert jumps.max() <= 1e-11 * deriv_scale
    for d in (1, 2):
        np.testing.assert_allclose(path.evaluate(path.theta_end, d), 0.0, atol=1e-11 * scale)
        np.testing.assert_allclose(path.evaluate(0.0, d), 0.0, atol=1e-11 * scale)
    assert np.all(np.isfinite(path.coeffs))


def test_long_mission_is_as_accurate_at_its_end_as_at_its_start():
    rng = np.random.default_rng(2024)
    n = 10_000
    pts = random_mission(rng, n)  # bounded box: errors can only grow through the algorithm
    path = plan_path(pts)
    assert path.n_segments == n - 1
    assert np.abs(path.evaluate(np.arange(float(n))) - pts).max() <= 1e-9
    # the start state stays bounded: the window recursion does not amplify
    assert np.abs(path.evaluate(np.arange(float(n)), 1)).max() < 50 * np.abs(np.diff(pts, axis=0)).max()

    def window_error(j):
        spline = oracle(np.arange(4.0), pts[j : j + 4], path.evaluate(float(j), 1), path.evaluate(float(j), 2))
        s = np.linspace(0.0, 1.0, 9)
        return max(np.abs(path.evaluate(j + s, d) - spline(s, nu=d)).max() for d in range(3))

    start_err = max(window_error(j) for j in range(1, 6))
    end_err = max(window_error(j) for j in range(n - 9, n - 4))
    last = oracle(np.arange(4.0), pts[-4:], path.evaluate(n - 4.0, 1), path.evaluate(n - 4.0, 2))
    s = np.linspace(0.0, 3.0, 25)
    last_err = np.abs(path.evaluate(n - 4 + s) - last(s)).max()
    assert start_err < 1e-9 and end_err < 1e-9 and last_err < 1e-9
    assert end_err < 20 * max(start_err, 1e-12)
    assert joint_jumps(path, 2)[-100:].max() < 1e-9


# -- late way-points --------------------------------------------------------------------------


def late_setup(n_known: int, seed: int = 9):
    rng = np.random.default_rng(seed)
    pts = random_mission(rng, n_known + 3)
    planner = OnlinePlanner()
    planner.add_waypoints(pts[:n_known])
    return planner, pts


def frenet(path: QuinticPath, theta: float, left: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent t and curvature vector κ n = (p'' − (p''·t) t) / |p'|² at Θ (from the left with ``left``):
    the geometry of the path there, whatever its parameterisation."""
    i = int(np.searchsorted(path.breaks, theta, side="left" if left else "right")) - 1
    i = min(max(i, 0), path.n_segments - 1)
    sigma = theta - path.breaks[i]
    d1, d2 = seg_eval(path, i, sigma, 1), seg_eval(path, i, sigma, 2)
    n2 = d1 @ d1
    t = d1 / math.sqrt(n2)
    return t, (d2 - (d2 @ t) * t) / n2


def replanned_start(old: QuinticPath, theta_r: float, next_point: np.ndarray, next_theta: float):
    """The start state a late replan at Θ_r gives its new window (class Notes of OnlinePlanner):
    the point, tangent and curvature of the old path, |p'| = chord / span of the first new
    segment, no tangential p''."""
    p = old.evaluate(theta_r)
    t, curvature = frenet(old, theta_r, left=True)
    speed = np.linalg.norm(next_point - p) / (next_theta - theta_r)
    return p, speed * t, speed**2 * curvature


@pytest.mark.parametrize(
    "n_known, theta_now",
    [
        (6, 3.5),  # inside the last window's second segment
        (6, 4.25),  # inside its third segment
        (6, 5.0),  # at the end of the path (vehicle at rest at the last way-point)
        (6, 3.0 + 1e-9),  # just past the changed-part boundary
        (3, 0.4),  # early mission: the whole 3-point window would change
        (2, 0.9),  # early mission, two way-points
    ],
)
def test_late_waypoint_replan_is_continuous_and_interpolates(n_known, theta_now):
    planner, pts = late_setup(n_known)
    old = planner.path()
    assert theta_now > planner.provisional_from
    planner.add_waypoint(pts[n_known], theta_now=theta_now)
    new = planner.path()
    # the path before theta_now is kept unchanged
    for d in range(3):
        left = np.linspace(0.0, theta_now, 17)[:-1]
        np.testing.assert_allclose(new.evaluate(left, d), old.evaluate(left, d), rtol=0, atol=1e-9)
    i = int(np.searchsorted(new.breaks, theta_now, side="left"))
    if i < new.n_segments and new.breaks[i] != theta_now:  # theta_now inside a segment: the merge rule moved it
        assert new.breaks[i] - theta_now < MIN_REPLAN_SEGMENT
    theta_r = float(new.breaks[i])
    # at the replanning point: the same point, tangent and curvature (G2: the reference, timed by
    # arc length, keeps its position, velocity and acceleration); |p'| rescaled to the new segment
    np.testing.assert_allclose(new.evaluate(theta_r), old.evaluate(theta_r), rtol=0, atol=1e-9)
    if np.linalg.norm(old.evaluate(theta_r, 1)) > 1e-6:
        for a, b in zip(frenet(new, theta_r), frenet(old, theta_r, left=True)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))
    else:  # at rest at the old end (theta_now = 5): the new window starts at rest
        np.testing.assert_allclose(new.evaluate(theta_r, 1), 0.0, atol=1e-9)
    # the rest of the changed path: C2 at every later break, still interpolates
    later = new.breaks[1:-1] > theta_r
    assert joint_jumps(new, 2)[later].max(initial=0.0) < 1e-9
    assert np.min(np.diff(new.breaks[new.breaks >= theta_now])) >= MIN_REPLAN_SEGMENT  # no tiny new segment
    for k in range(n_known + 1):
        np.testing.assert_allclose(new.evaluate(float(k)), pts[k], atol=1e-9)
    # later way-points continue normally, still interpolate, end at rest
    planner.add_waypoints(pts[n_known + 1 :])
    final = planner.path()
    np.testing.assert_allclose(final.evaluate(np.arange(pts.shape[0], dtype=float)), pts, atol=1e-9)
    after = final.breaks[1:-1] > theta_r
    assert joint_jumps(final, 2)[after].max(initial=0.0) < 1e-9
    np.testing.assert_allclose(final.evaluate(final.theta_end, 1), 0.0, atol=1e-9)


def test_late_waypoint_new_window_matches_scipy_with_nonuniform_nodes():
    planner, pts = late_setup(6, seed=13)
    old = planner.path()
    theta_now = 3.3
    planner.add_waypoint(pts[6], theta_now=theta_now)
    new = planner.path()
    np.testing.assert_array_equal(new.breaks, [0, 1, 2, 3, 3.3, 4, 5, 6])
    nodes = np.array([theta_now, 4.0, 5.0, 6.0])
    start, v0, a0 = replanned_start(old, theta_now, pts[4], 4.0)
    spline = oracle(nodes, np.vstack([start, pts[4:7]]), v0, a0)
    theta = np.linspace(theta_now, 6.0, 31)
    for d in range(3):
        np.testing.assert_allclose(new.evaluate(theta, d), spline(theta, nu=d), rtol=1e-9, atol=1e-8)


def test_a_late_waypoint_near_the_rest_end_does_not_swing_the_path_round():
    # Θ_now = 4.9 on a path ending at rest at Θ = 5: the old p' there is a few per cent of the
    # legs' chord lengths.  Started from it, the new first segment (0.1 of Θ) had to pass
    # way-point 5 at the window's p': the path doubled back near the old end.  Rescaled, the
    # new path between Θ_now and way-point 5 stays within the chord's neighbourhood and turns
    # through less than a right angle from its start tangent.
    planner, pts = late_setup(6)
    old = planner.path()
    planner.add_waypoint(pts[6], theta_now=4.9)
    new = planner.path()
    theta = np.linspace(4.9, 5.0, 201)
    tangents = new.evaluate(theta, 1)
    t0 = frenet(old, 4.9, left=True)[0]
    assert np.min(tangents @ t0 / np.linalg.norm(tangents, axis=1)) > 0.0
    chord = np.linalg.norm(pts[5] - old.evaluate(4.9))
    off = new.evaluate(theta) - old.evaluate(4.9)
    assert np.linalg.norm(off, axis=1).max() <= 1.5 * chord


def test_late_waypoint_close_to_a_node_keeps_the_segment():
    planner, pts = late_setup(6)
    old = planner.path()
    theta_now = 4.0 - 0.5 * MIN_REPLAN_SEGMENT
    planner.add_waypoint(pts[6], theta_now=theta_now)
    new = planner.path()
    np.testing.assert_array_equal(new.breaks, np.arange(7.0))  # no tiny segment [3.975, 4]
    np.testing.assert_array_equal(new.coeffs[:4], old.coeffs[:4])  # path up to way-point 4 unchanged


@pytest.mark.parametrize("theta_now", [None, 0.0, 2.0, 3.0])
def test_on_time_waypoint_ignores_theta_now(theta_now):
    planner, pts = late_setup(6)
    reference = OnlinePlanner()
    reference.add_waypoints(pts[:7])
    planner.add_waypoint(pts[6], theta_now=theta_now)
    np.testing.assert_array_equal(planner.path().coeffs, reference.path().coeffs)
    np.testing.assert_array_equal(planner.path().breaks, reference.path().breaks)


@pytest.mark.parametrize("theta_now", [-0.1, 5.5, math.nan, "soon"])
def test_theta_now_out_of_range_is_rejected_and_planner_unchanged(theta_now):
    planner, pts = late_setup(6)
    before = planner.path()
    with pytest.raises(PlanningError, match="theta_now"):
        planner.add_waypoint(pts[6], theta_now=theta_now)
    assert planner.n_waypoints == 6
    np.testing.assert_array_equal(planner.path().coeffs, before.coeffs)


# -- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad, pattern",
    [
        ([1.0, math.nan, 2.0], r"way-point 3 .*nan"),
        ([1.0, 2.0, math.inf], r"way-point 3 .*inf"),
        ([1.0, 2.0], r"way-point 3: expected shape"),
        ("abc", r"way-point 3"),
    ],
)
def test_bad_waypoint_is_rejected_with_its_index(bad, pattern):
    planner = OnlinePlanner()
    planner.add_waypoints(TABLE_I[:3])
    with pytest.raises(PlanningError, match=pattern):
        planner.add_waypoint(bad)
    assert planner.n_waypoints == 3


def test_zero_length_leg_is_rejected_with_its_index():
    planner = OnlinePlanner()
    planner.add_waypoints(TABLE_I[:3])
    with pytest.raises(PlanningError, match=r"way-point 3 = \[80\.0, 80\.0, 20\.0\] is 0 m from way-point 2 \(a zero-length leg\)"):
        planner.add_waypoint(TABLE_I[2])
    pts = TABLE_I.copy()
    pts[6] = pts[5]
    with pytest.raises(PlanningError, match=r"way-point 6 .*zero-length"):
        plan_path(pts)
    batch = OnlinePlanner()
    batch.add_waypoints(pts[:2])
    with pytest.raises(PlanningError, match=r"way-point 6 "):
        batch.add_waypoints(pts[2:])  # checked before anything is added
    assert batch.n_waypoints == 2
    with pytest.raises(PlanningError, match=r"way-point 2 .*zero-length"):
        batch.add_waypoints([pts[1]])
    bad = TABLE_I.copy()
    bad[4, 0] = math.nan
    with pytest.raises(PlanningError, match=r"way-point 4 must be finite"):
        plan_path(bad)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(start_velocity=(0.0, math.nan, 0.0)), "start_velocity"),
        (dict(start_acceleration=(0.0, 0.0, math.inf)), "start_acceleration"),
        (dict(start_velocity=(0.0, 0.0)), "start_velocity"),
    ],
)
def test_bad_start_state_names_the_field(kwargs, field):
    with pytest.raises(PlanningError, match=field):
        OnlinePlanner(**kwargs)


def test_path_needs_two_waypoints():
    with pytest.raises(PlanningError, match="at least 2"):
        OnlinePlanner().path()
    with pytest.raises(PlanningError, match="at least 2"):
        plan_path(TABLE_I[:1])
