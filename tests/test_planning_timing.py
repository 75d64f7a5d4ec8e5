"""Tests of the path timing (eq. (22)–(23), §VI speed profile) and the mission reference (eq. (24)–(25)).

Every number is checked against something independent of the code under test:
an analytic arc length, scipy's adaptive quadrature and ODE solver, finite
differences of the sampled reference, the geometry of the way-points, or the
paper's figures (ψ_f = 0.9409 rad, T_z = 93.75 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from auvtrack.errors import PlanningError
from auvtrack.planning.online import plan_path
from auvtrack.planning.path import QuinticPath
from auvtrack.planning.reference import (
    TABLE_I,
    Reference,
    mission_reference,
    paper_reference,
    plan_mission,
)
from auvtrack.planning.timing import (
    ArcLength,
    PathTiming,
    SpeedProfile,
    TimeLaw,
    braking_distance,
    braking_factor,
    theta_rate,
    theta_rate_planar,
    time_law_from_speed,
    time_path,
)

T_Z = 93.75  # §VI: 15·20/(8·0.4)
PSI_F_PAPER = 0.9409


@pytest.fixture(scope="module")
def table_path() -> QuinticPath:
    """The 3D path of Table I (way-points 2–11)."""
    return plan_path(TABLE_I[1:, :3])


@pytest.fixture(scope="module")
def table_plan():
    return plan_mission(TABLE_I[:, :3], TABLE_I[:, 3])


@pytest.fixture(scope="module")
def table_ref() -> Reference:
    return paper_reference(T=0.1)


def smoothstep_line(p0, d) -> QuinticPath:
    """Straight rest-to-rest path p(Θ) = p0 + d·(10Θ³ − 15Θ⁴ + 6Θ⁵), Θ ∈ [0, 1]."""
    c = np.zeros((1, 6, 3))
    c[0, 0] = p0
    c[0, 3] = 10.0 * np.asarray(d)
    c[0, 4] = -15.0 * np.asarray(d)
    c[0, 5] = 6.0 * np.asarray(d)
    return QuinticPath([0.0, 1.0], c, [p0, np.add(p0, d)])


# ---------------------------------------------------------------------------------------------
# Arc length
# ---------------------------------------------------------------------------------------------


def test_arc_length_of_straight_quintic_is_analytic():
    d = np.array([30.0, -40.0, 120.0])  # |d| = 130
    arc = ArcLength(smoothstep_line([1.0, 2.0, 3.0], d))
    theta = np.linspace(0.0, 1.0, 101)
    exact = 130.0 * (10 * theta**3 - 15 * theta**4 + 6 * theta**5)
    np.testing.assert_allclose(arc.s(theta), exact, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(arc.remaining(theta), 130.0 - exact, rtol=1e-12, atol=1e-12)
    assert arc.length == pytest.approx(130.0, rel=1e-14)
    # the inverse against the analytic smoothstep (monotone): relative accuracy near both rest ends
    th = np.array([1e-6, 1e-3, 0.25, 0.5, 0.9, 1 - 1e-3])
    np.testing.assert_allclose(arc.theta(130.0 * (10 * th**3 - 15 * th**4 + 6 * th**5)), th, rtol=1e-9)


def test_arc_length_matches_adaptive_quadrature(table_path):
    arc = ArcLength(table_path)

    def speed(th):
        return float(np.linalg.norm(table_path.evaluate(th, 1)))

    for k in (0, 3, 8):
        for frac in (0.3, 1.0):
            ref = sum(quad(speed, i, i + 1, epsabs=1e-13, epsrel=1e-13, limit=200)[0] for i in range(k))
            ref += quad(speed, k, k + frac, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
            assert arc.s(k + frac) == pytest.approx(ref, rel=1e-12)
    total = sum(quad(speed, i, i + 1, epsabs=1e-13, epsrel=1e-13, limit=200)[0] for i in range(9))
    assert arc.length == pytest.approx(total, rel=1e-12)
    assert arc.length > np.sum(np.linalg.norm(np.diff(TABLE_I[1:, :3], axis=0), axis=1))  # longer than the chords


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=1e-4, max_value=9.0 - 1e-4))
def test_arc_length_inverse_round_trip(table_path, theta):
    arc = ArcLength(table_path)
    s, r = arc.s(theta), arc.remaining(theta)
    back = float(arc.theta_from_ends(s, r))
    distance = min(theta, 9.0 - theta)  # to the nearer rest end, where s ∝ Θ³
    assert abs(back - theta) <= 1e-9 * distance + 1e-13


def test_arc_length_inverse_is_monotone_and_rejects_out_of_range(table_path):
    arc = ArcLength(table_path)
    th = arc.theta(np.linspace(0.0, arc.length, 2001))
    assert th[0] == 0.0 and th[-1] == 9.0
    assert np.all(np.diff(th) > 0.0)
    with pytest.raises(PlanningError, match="s must lie in"):
        arc.theta(arc.length + 1.0)
    with pytest.raises(PlanningError, match="theta must lie in"):
        arc.s(-0.5)


# ---------------------------------------------------------------------------------------------
# Eq. (22) and (23)
# ---------------------------------------------------------------------------------------------


def test_planar_formula_22_equals_23_on_a_planar_path():
    path = plan_path([(0, 0, 5), (40, 30, 5), (80, 0, 5), (60, -50, 5), (0, -60, 5)])
    theta = np.linspace(0.05, 3.95, 400)  # away from the rest points Θ = 0, 4
    u = 0.3 + 0.7 * np.sin(theta) ** 2
    rate22 = theta_rate_planar(path, theta, u)
    rate23 = theta_rate(path, theta, u)
    np.testing.assert_allclose(rate22, rate23, rtol=1e-12)
    # independent: Θ̇ = u / (ds/dΘ), with ds/dΘ from central differences of the arc length
    arc = ArcLength(path)
    h = 1e-5
    ds = (arc.s(theta + h) - arc.s(theta - h)) / (2 * h)
    np.testing.assert_allclose(rate23, u / ds, rtol=1e-7)  # O(h²) difference error near the ends


def test_planar_formula_22_differs_from_23_when_the_path_climbs():
    path = plan_path([(0, 0, 0), (40, 0, 20), (80, 0, 0)])
    theta = np.array([0.5, 1.5])
    assert np.all(theta_rate_planar(path, theta, 1.0) > 1.05 * theta_rate(path, theta, 1.0))


def test_eq23_is_singular_at_rest_points(table_path):
    assert theta_rate(table_path, 0.0, 1.0) == np.inf
    assert theta_rate(table_path, 0.0, 0.0) == 0.0


# ---------------------------------------------------------------------------------------------
# Speed profile
# ---------------------------------------------------------------------------------------------


def test_braking_factor_is_peak_smoothstep_rate():
    # derivative of the smoothstep of degree 2n−1 at τ = 1/2, by central difference of its closed form
    def smoothstep(tau, n):
        return sum(
            math.comb(n + k - 1, k) * math.comb(2 * n - 1, n - 1 - k) * (-tau) ** k for k in range(n)
        ) * tau**n

    for n in (2, 3, 4):
        h = 1e-6
        rate = (smoothstep(0.5 + h, n) - smoothstep(0.5 - h, n)) / (2 * h)
        assert braking_factor(n) == pytest.approx(rate, rel=1e-8)
    assert braking_factor(3) == 15 / 8
    assert float(braking_distance(1.0, 0.05)) == pytest.approx(15 / 16 / 0.05)


def test_profile_sets_off_from_rest_and_follows_the_filter_ode(table_path):
    omega = 0.2
    prof = SpeedProfile(table_path, TABLE_I[1:, 3], omega_f=omega, dt=0.01)
    law = prof.time_law
    assert prof.stretches == ((0, 9),)
    np.testing.assert_array_equal(prof.targets[0], np.ones(10))  # zero-speed ends take the neighbour's speed
    # at rest at the start: s, u, u̇, ü zero
    for m in range(4):
        assert law.evaluate(0.0, m) == 0.0
    assert prof.speed(1.0) > 0.0
    # the target is 1 m/s throughout, so until braking u_d is the step response of (d/dt + ω)³:
    # u = 1 − e^(−x)(1 + x + x²/2), x = ωt, and s = ∫u dt
    t_sw = prof.stretch_times[0, 1]
    t = np.linspace(0.0, t_sw, 500)
    x = omega * t
    u_exact = 1.0 - np.exp(-x) * (1.0 + x + x**2 / 2)
    s_exact = t - (3.0 - np.exp(-x) * (3.0 + 2.0 * x + x**2 / 2)) / omega
    jerk_exact = omega**2 * np.exp(-x) * (x - x**2 / 2)
    np.testing.assert_allclose(prof.speed(t), u_exact, atol=1e-10)
    np.testing.assert_allclose(law.evaluate(t, 0), s_exact, atol=1e-8)
    np.testing.assert_allclose(law.evaluate(t, 3), jerk_exact, atol=1e-6)
    # independent integration of (d/dt + ω)³ u = ω³ u_tgt(s) up to the braking switch
    s_wp, u_wp = prof.waypoint_s, prof.targets[0]

    def rhs(_t, y):
        ut = np.interp(y[0], s_wp, u_wp)
        return [y[1], y[2], y[3], omega**3 * (ut - y[1]) - 3 * omega**2 * y[2] - 3 * omega * y[3]]

    t_check = np.linspace(0.0, t_sw, 200)
    sol = solve_ivp(rhs, (0.0, t_sw), [0.0, 0.0, 0.0, 0.0], t_eval=t_check, rtol=1e-11, atol=1e-13, method="DOP853")
    np.testing.assert_allclose(law.evaluate(t_check, 0), sol.y[0], atol=1e-7)
    np.testing.assert_allclose(prof.speed(t_check), sol.y[1], atol=1e-9)
    np.testing.assert_allclose(law.evaluate(t_check, 2), sol.y[2], atol=1e-9)
    # cruise: the filter settles at the target 1 m/s
    mid = np.linspace(100.0, t_sw, 100)
    np.testing.assert_allclose(prof.speed(mid), 1.0, atol=1e-6)


def test_profile_with_varying_speeds_matches_solve_ivp():
    # target linear in arc length between way-points of different speeds (and zero-speed ends)
    path = plan_path([(0, 0, 0), (40, 20, 0), (80, 0, 5), (120, 30, 5), (160, 0, 0), (200, 10, 0)])
    speeds = [0.0, 0.4, 1.2, 0.6, 1.0, 0.0]
    omega = 0.3
    prof = SpeedProfile(path, speeds, omega_f=omega)
    np.testing.assert_array_equal(prof.targets[0], [0.4, 0.4, 1.2, 0.6, 1.0, 1.0])
    s_wp, u_wp = prof.waypoint_s, prof.targets[0]

    def rhs(_t, y):
        ut = np.interp(y[0], s_wp, u_wp)
        return [y[1], y[2], y[3], omega**3 * (ut - y[1]) - 3 * omega**2 * y[2] - 3 * omega * y[3]]

    t_sw = prof.stretch_times[0, 1]
    t = np.linspace(0.0, t_sw, 400)
    sol = solve_ivp(rhs, (0.0, t_sw), [0.0] * 4, t_eval=t, rtol=1e-11, atol=1e-13, method="DOP853", max_step=0.5)
    np.testing.assert_allclose(prof.time_law.evaluate(t), sol.y[0], atol=1e-7)
    np.testing.assert_allclose(prof.speed(t), sol.y[1], atol=1e-8)
    np.testing.assert_allclose(prof.time_law.evaluate(t, 2), sol.y[2], atol=1e-8)
    # the unfiltered target at the way-points
    np.testing.assert_allclose(prof.target(s_wp[:-1]), u_wp[:-1])
    tt = np.linspace(prof.t_start, prof.t_end, 100001)
    assert np.min(prof.speed(tt)) >= 0.0
    assert prof.time_law.evaluate(prof.t_end) == prof.arc.length


def test_profile_ends_at_rest_exactly_at_the_last_waypoint(table_path):
    prof = SpeedProfile(table_path, TABLE_I[1:, 3])
    law = prof.time_law
    t_end = prof.t_end
    assert law.evaluate(t_end, 0) == prof.arc.length
    assert law.remaining(t_end) == 0.0
    for m in (1, 2, 3):
        assert law.evaluate(t_end, m) == 0.0
        assert law.evaluate(t_end + 5.0, m) == 0.0
    # braking: speed never negative, peak deceleration the prescribed one (the filter had settled)
    t_sw = prof.stretch_times[0, 1]
    tt = np.linspace(t_sw, t_end, 20001)
    assert prof.braking_scales[0] == 1.0
    assert np.min(prof.speed(tt)) >= 0.0
    assert -np.min(law.evaluate(tt, 2)) == pytest.approx(0.05, rel=2e-3)
    # braking time of the smooth stop from 1 m/s: 15·1/(8·0.05) = 37.5 s
    assert t_end - t_sw == pytest.approx(37.5, rel=2e-3)


def test_profile_stops_at_an_interior_zero_speed_waypoint():
    path = plan_path([(0, 0, 0), (30, 10, 0), (60, 0, 0), (90, 10, 0), (120, 0, 0)])
    prof = SpeedProfile(path, [0.0, 1.0, 0.0, 0.5, 0.0])
    assert prof.stretches == ((0, 2), (2, 4))
    np.testing.assert_array_equal(prof.targets[0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(prof.targets[1], [0.5, 0.5, 0.5])
    t_stop = prof.stretch_times[0, 2]
    assert prof.stretch_times[1, 0] == t_stop
    assert prof.time_law.evaluate(t_stop) == pytest.approx(prof.waypoint_s[2], abs=1e-12)
    assert prof.speed(t_stop) == 0.0
    assert prof.time_law.evaluate(t_stop, 2) == 0.0
    # it sets off again, and the speed in the second stretch settles at 0.5
    assert prof.speed(t_stop + 2.0) > 0.0
    assert prof.speed(prof.stretch_times[1, 1] - 1.0) == pytest.approx(0.5, abs=1e-3)
    tt = np.linspace(prof.t_start, prof.t_end, 50001)
    assert np.min(prof.speed(tt)) >= 0.0


def test_short_stretch_brakes_without_reversing():
    # a 0.5 m stretch, far shorter than the braking distance of 1 m/s (18.75 m): the target is
    # held below the braking curve, so the profile peaks low, never reverses and never exceeds 1 m/s
    path = plan_path([(0, 0, 0), (0.5, 0, 0), (30, 0, 0)])
    prof = SpeedProfile(path, [1.0, 0.0, 1.0])
    tt = np.linspace(prof.t_start, prof.t_end, 200001)
    assert np.min(prof.speed(tt)) >= 0.0
    assert np.max(prof.speed(tt)) <= 1.0
    t_stop = prof.stretch_times[0, 2]
    assert prof.time_law.evaluate(t_stop) == pytest.approx(prof.waypoint_s[1], abs=1e-12)
    assert prof.speed(t_stop) == 0.0


@pytest.mark.parametrize(
    ("speeds", "match"),
    [
        ([0.0, 1.0, -0.5, 1.0, 0.0], "way-point 2"),
        ([0.0, 1.0, 1.0, np.nan, 0.0], "way-point 3"),
        ([0.0, 1.0, 0.0, 0.0, 1.0], "way-points 2 to 3"),
        ([0.0, 0.0, 0.0, 0.0, 0.0], "way-points 0 to 1"),
        ([0.0, 1.0, 1.0], r"shape \(5,\)"),
    ],
)
def test_profile_rejects_bad_speeds(speeds, match):
    path = plan_path([(0, 0, 0), (30, 10, 0), (60, 0, 0), (90, 10, 0), (120, 0, 0)])
    with pytest.raises(PlanningError, match=match):
        SpeedProfile(path, speeds)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega_f": 0.0}, "omega_f"),
        ({"decel": -1.0}, "decel"),
        ({"dt": np.inf}, "dt"),
        ({"filter_order": 1}, "filter_order"),
    ],
)
def test_profile_rejects_bad_settings(table_path, kwargs, match):
    with pytest.raises(PlanningError, match=match):
        SpeedProfile(table_path, TABLE_I[1:, 3], **kwargs)


def test_time_path_samples_are_consistent(table_path):
    samples = time_path(table_path, TABLE_I[1:, 3], T=0.1)
    assert samples.t[0] == 0.0
    np.testing.assert_allclose(np.diff(samples.t), 0.1, rtol=1e-9)
    assert samples.theta[0] == 0.0 and samples.theta[-1] == 9.0
    assert np.all(np.diff(samples.theta) >= 0.0)
    # ṡ and s̈ against central differences of s and ṡ
    fd = (samples.s[2:] - samples.s[:-2]) / 0.2
    np.testing.assert_allclose(fd, samples.s_dot[1:-1], atol=2e-5)
    fd2 = (samples.s_dot[2:] - samples.s_dot[:-2]) / 0.2
    np.testing.assert_allclose(fd2, samples.s_ddot[1:-1], atol=2e-5)
    # Θ(t) satisfies eq. (23) away from the rest points: Θ̇ = u_d / |p'(Θ)|
    inner = slice(100, -100)
    dtheta = (samples.theta[2:] - samples.theta[:-2]) / 0.2
    rate = theta_rate(table_path, samples.theta[1:-1], samples.s_dot[1:-1])
    np.testing.assert_allclose(dtheta[inner], rate[inner], rtol=1e-3, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# User-given u_d(t)
# ---------------------------------------------------------------------------------------------


def test_user_speed_function_is_integrated_exactly():
    def u_d(t):
        return 0.5 * (1.0 - np.cos(np.pi * t / 20.0))

    law = time_law_from_speed(1000.0, u_d, t_end=60.0, dt=0.01)
    t = np.linspace(0.0, 60.0, 301)
    exact = 0.5 * t - (10.0 / np.pi) * np.sin(np.pi * t / 20.0)
    np.testing.assert_allclose(law.evaluate(t), exact, atol=1e-8)
    np.testing.assert_allclose(law.evaluate(t, 1), u_d(t), atol=1e-8)
    np.testing.assert_allclose(law.evaluate(t, 2), 0.5 * np.pi / 20.0 * np.sin(np.pi * t / 20.0), atol=1e-6)


def test_user_speed_stops_at_the_end_of_the_path():
    law = time_law_from_speed(10.0, (np.array([0.0, 10.0, 20.0, 30.0]), np.array([1.0, 1.0, 1.0, 1.0])))
    assert law.t_end == pytest.approx(10.0, abs=1e-9)  # s = t reaches L = 10 m at t = 10 s
    assert law.evaluate(25.0) == 10.0
    assert law.evaluate(25.0, 1) == 0.0
    with pytest.raises(PlanningError, match="u_d must be finite and >= 0"):
        time_law_from_speed(10.0, (np.array([0.0, 1.0, 2.0]), np.array([0.0, -1.0, 0.0])))
    with pytest.raises(PlanningError, match="t_end is required"):
        time_law_from_speed(10.0, lambda t: np.ones_like(t))


def test_time_law_hermite_reproduces_a_polynomial():
    # knot data of a degree-7 polynomial: the C³ Hermite law is that polynomial
    coef = np.array([0.3, 1.0, -0.2, 0.05, 0.01, -0.002, 1e-4, -3e-6])
    P = np.polynomial.Polynomial(coef)
    tk = np.array([0.0, 0.7, 2.0, 3.1, 5.0])
    D = np.column_stack([P.deriv(m)(tk) if m else P(tk) for m in range(4)])
    law = TimeLaw(tk, D)
    t = np.linspace(0.0, 5.0, 97)
    for m in range(6):
        np.testing.assert_allclose(law.evaluate(t, m), P.deriv(m)(t) if m else P(t), rtol=1e-9, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# Mission reference
# ---------------------------------------------------------------------------------------------


def test_table_i_vertical_leg(table_plan):
    assert tuple(leg.kind for leg in table_plan.legs) == ("vertical", "path")
    assert table_plan.leg_times[1] == T_Z
    eta, eta_dot, eta_ddot, theta, _ = table_plan.evaluate([0.0, T_Z / 2, T_Z])
    np.testing.assert_array_equal(eta[:, :2], 0.0)
    np.testing.assert_allclose(eta[:, 2], [0.0, 10.0, 20.0], atol=1e-12)
    assert eta_dot[1, 2] == pytest.approx(0.4, rel=1e-12)  # w_max at the midpoint
    assert eta[0, 5] == 0.0  # ψ_0 = 0
    assert eta[2, 5] == pytest.approx(PSI_F_PAPER, abs=1e-3)
    np.testing.assert_array_equal(eta[:, 3], 0.0)
    np.testing.assert_allclose(eta[:, 4], 0.0, atol=1e-15)  # the path starts level (z ≡ 20 at first)
    np.testing.assert_array_equal(eta_dot[0], 0.0)
    assert np.all(np.isnan(theta[:2])) and theta[2] == 1.0  # way-point 1 at Θ = 1 (mission units)


def test_table_i_psi_f(table_path, table_ref):
    # ψ_f from the path's limit direction at Θ = 0: atan2 of the first non-vanishing derivative (p''')
    p3 = table_path.evaluate(0.0, 3)
    psi_f = math.atan2(p3[1], p3[0])
    assert psi_f == pytest.approx(PSI_F_PAPER, abs=1e-3)
    assert psi_f == pytest.approx(0.94046, abs=5e-5)
    k = int(np.searchsorted(table_ref.t, T_Z))  # first sample of the 3D path
    assert table_ref.phase[k - 1] == 0 and table_ref.phase[k] == 1
    assert table_ref.eta[k - 1, 5] < psi_f
    assert table_ref.eta[k, 5] == pytest.approx(psi_f, abs=1e-3)


def test_junction_vertical_to_3d_is_continuous(table_plan):
    # η_d and η̇_d just before and after t = 93.75 s; the angle rates vanish like Δt^(1/3) (filter order 3)
    jumps = []
    for eps in (1e-2, 1e-4, 1e-6):
        eta, eta_dot, *_ = table_plan.evaluate([T_Z - eps, T_Z + eps])
        assert np.max(np.abs(eta[1] - eta[0])) < 1e-3 * eps**0.5 + 1e-12
        jumps.append(np.max(np.abs(eta_dot[1] - eta_dot[0])))
    assert jumps[2] < 1e-5
    assert jumps[0] > jumps[1] > jumps[2]
    assert jumps[1] / jumps[2] == pytest.approx(100 ** (1 / 3), rel=0.05)
    # exactly at the junction (a rest point of the path, where the limits are used): at rest, no turning
    eta, eta_dot, _, theta, phase = table_plan.evaluate([T_Z])
    assert phase[0] == 1 and theta[0] == 1.0
    np.testing.assert_array_equal(eta_dot[0], 0.0)
    np.testing.assert_allclose(eta[0], [0, 0, 20, 0, 0, 0.94045897], atol=1e-8)


def test_second_order_filter_gives_an_angle_rate_jump():
    # why the default filter order is 3: with order 2, Θ ∝ t at the rest point and ψ̇ jumps
    plan = plan_mission(TABLE_I[:, :3], TABLE_I[:, 3], filter_order=2)
    _, eta_dot, *_ = plan.evaluate([T_Z - 1e-6, T_Z + 1e-6])
    assert abs(eta_dot[1, 5] - eta_dot[0, 5]) > 1e-3
    assert np.max(np.abs(eta_dot[:, :3])) < 1e-9  # the linear velocity is continuous for both orders


def test_reference_ends_at_rest_at_the_last_waypoint(table_ref, table_plan):
    np.testing.assert_allclose(table_ref.eta[-1, :3], TABLE_I[-1, :3], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(table_ref.eta_dot[-1], 0.0)
    assert table_ref.t[-1] >= table_ref.duration > table_ref.t[-2]
    eta, eta_dot, *_ = table_plan.evaluate([table_plan.duration])
    np.testing.assert_allclose(eta[0, :3], TABLE_I[-1, :3], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(eta_dot[0], 0.0)  # angle rates too: they vanish like Δt^(1/3)
    # the final attitude is the path's limit direction at the last way-point (its p''')
    p3 = plan_path(TABLE_I[1:, :3]).evaluate(9.0, 3)
    assert eta[0, 4] == pytest.approx(math.atan2(-p3[2], math.hypot(p3[0], p3[1])), abs=1e-12)
    assert eta[0, 5] == pytest.approx(math.atan2(p3[1], p3[0]), abs=1e-12)
    assert table_ref.theta[-1] == 10.0
    # it comes to rest smoothly: the speed decreases monotonically over the last 30 s
    last = table_ref.t > table_ref.duration - 30.0
    assert np.all(np.diff(table_ref.speed[last]) <= 0.0)


def test_reference_speed_follows_u_d(table_ref, table_plan):
    leg = table_plan.legs[1]
    on_path = table_ref.phase == 1
    u_d = leg.profile.speed(table_ref.t[on_path])
    np.testing.assert_allclose(table_ref.speed[on_path], u_d, rtol=1e-9, atol=1e-12)
    # central differences of the sampled positions: |Δp|/(2T) follows u_d to O(T²)
    p = table_ref.position
    k = np.flatnonzero(on_path)[1:-1]
    chord = np.linalg.norm(p[k + 1] - p[k - 1], axis=1) / (2 * table_ref.T)
    np.testing.assert_allclose(chord, leg.profile.speed(table_ref.t[k]), atol=2e-5)
    cruise = (table_ref.t > 200.0) & (table_ref.t < 500.0)
    np.testing.assert_allclose(table_ref.speed[cruise], 1.0, atol=1e-4)
    # during the vertical leg the speed is the heave rate
    vertical = table_ref.phase == 0
    np.testing.assert_allclose(table_ref.speed[vertical], np.abs(table_ref.eta_dot[vertical, 2]))


def test_reference_angles_are_eq_24_25_of_the_tangent(table_ref, table_path):
    on_path = (table_ref.phase == 1) & (table_ref.t > T_Z + 1.0) & (table_ref.t < table_ref.duration - 1.0)
    theta_local = table_ref.theta[on_path] - 1.0
    d1 = table_path.evaluate(theta_local, 1)
    pitch = np.arctan2(-d1[:, 2], np.hypot(d1[:, 0], d1[:, 1]))
    np.testing.assert_allclose(table_ref.eta[on_path, 4], pitch, atol=1e-12)
    psi = np.arctan2(d1[:, 1], d1[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (table_ref.eta[on_path, 5] - psi))), 0.0, atol=1e-12)
    np.testing.assert_allclose(table_ref.eta[on_path, :3], table_path.evaluate(theta_local), atol=1e-9)


def test_eta_dot_matches_central_differences_to_second_order(table_plan):
    # Away from the rest instants (where the angle rates behave like Δt^(1/3)).  The planner's path
    # is only C² at way-points (p''' jumps there, and so do θ̈_d, ψ̈_d): a central difference across
    # a way-point is first order in the angles, so those instants are left out for them.
    t = np.linspace(T_Z + 5.0, table_plan.duration - 5.0, 3000)
    _, eta_dot, eta_ddot, theta, _ = table_plan.evaluate(t)
    far = np.abs(theta - np.round(theta)) > 0.05
    errors = []
    for h in (0.1, 0.05):
        a = table_plan.evaluate(t - h)
        b = table_plan.evaluate(t + h)
        err = np.abs((b[0] - a[0]) / (2 * h) - eta_dot)
        errors.append(np.concatenate([np.max(err[:, :3], axis=0), np.max(err[far][:, 4:], axis=0)]))
    assert np.max(errors[0]) < 1e-4
    np.testing.assert_allclose(errors[0] / errors[1], 4.0, rtol=0.05)  # O(h²)
    # η̈ against differences of η̇
    errors2 = []
    for h in (0.1, 0.05):
        a = table_plan.evaluate(t - h)
        b = table_plan.evaluate(t + h)
        errors2.append(np.max(np.abs((b[1] - a[1]) / (2 * h) - eta_ddot)[far], axis=0))
    assert np.max(errors2[0]) < 1e-4
    np.testing.assert_allclose(errors2[0][[0, 1, 2, 4, 5]] / errors2[1][[0, 1, 2, 4, 5]], 4.0, rtol=0.1)


def test_sampled_reference_rates_match_differences_of_samples(table_ref):
    # on the sample grid itself: central differences of η_d vs η̇_d, away from the rest instants
    k = np.flatnonzero((table_ref.t > T_Z + 5.0) & (table_ref.t < table_ref.duration - 5.0))
    fd = (table_ref.eta[k + 1] - table_ref.eta[k - 1]) / (2 * table_ref.T)
    np.testing.assert_allclose(fd, table_ref.eta_dot[k], atol=5e-5)
    k = np.flatnonzero((table_ref.t > 1.0) & (table_ref.t < T_Z - 1.0))  # the vertical leg
    fd = (table_ref.eta[k + 1] - table_ref.eta[k - 1]) / (2 * table_ref.T)
    np.testing.assert_allclose(fd, table_ref.eta_dot[k], atol=1e-5)


def test_heading_is_continuous_through_plus_minus_pi():
    # one and a half turns around the origin, counter-clockwise (viewed with z down: ψ increasing)
    ang = np.linspace(0.0, 3.0 * np.pi, 13)
    W = np.column_stack([50.0 * np.cos(ang), 50.0 * np.sin(ang), np.full(13, 5.0)])
    u = np.ones(13)
    u[0] = u[-1] = 0.0
    ref = mission_reference(W, u, T=0.1)
    psi = ref.eta[:, 5]
    assert np.max(np.abs(np.diff(psi))) < 0.02
    # the circle's tangent turns by 3π; the path starts and ends along its limit directions
    assert abs((psi[-1] - psi[0]) - 3.0 * np.pi) < 0.7  # it has crossed ±π (twice)
    path = plan_path(W)
    p3 = path.evaluate(0.0, 3)
    assert psi[0] == pytest.approx(math.atan2(p3[1], p3[0]), abs=1e-14)  # the true start value
    # the heading follows the tangent direction ψ = atan2(ẏ, ẋ) modulo 2π
    moving = ref.speed > 1e-3
    wrapped = np.arctan2(ref.eta_dot[moving, 1], ref.eta_dot[moving, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (psi[moving] - wrapped))), 0.0, atol=1e-9)


def test_vertical_leg_after_a_3d_path_and_heading_branch():
    # 3D path, vertical dive, 3D path heading back west: ψ stays continuous and the dive turns it
    W = [(0, 0, 0), (40, 10, 0), (80, 0, 0), (80, 0, 15), (40, -10, 15), (0, 0, 15)]
    u = [0, 1, 1, 0, 1, 0]
    plan = plan_mission(W, u, start_heading=0.0)
    assert tuple(leg.kind for leg in plan.legs) == ("path", "vertical", "path")
    ref = plan.reference(0.1)
    assert np.max(np.abs(np.diff(ref.eta[:, 5]))) < 0.05
    t1, t2 = plan.leg_times[1], plan.leg_times[2]
    assert t2 - t1 == pytest.approx(15 * 15 / (8 * 0.4))
    e0, *_ = plan.evaluate([t1])
    e1, *_ = plan.evaluate([t2])
    assert e0[0, 5] == pytest.approx(plan.legs[0].heading_end)
    assert e1[0, 5] == pytest.approx(plan.legs[2].heading_start)
    assert abs(e1[0, 5] - e0[0, 5]) <= np.pi  # the shorter way round
    assert math.cos(e1[0, 5]) < -0.5  # heading roughly west for the second path
    np.testing.assert_allclose(e1[0, :3], (80, 0, 15), atol=1e-9)


def test_padded_holds_the_final_rest_state(table_ref):
    padded = table_ref.padded(3)
    assert padded.n_samples == table_ref.n_samples + 3
    np.testing.assert_allclose(np.diff(padded.t[-5:]), table_ref.T, rtol=1e-9)
    np.testing.assert_array_equal(padded.eta[-3:], np.repeat(table_ref.eta[-1:], 3, axis=0))
    np.testing.assert_array_equal(padded.eta_dot[-3:], 0.0)
    np.testing.assert_array_equal(padded.eta_ddot[-3:], 0.0)
    assert padded.duration == table_ref.duration
    assert padded.phase[-1] == table_ref.phase[-1]
    with pytest.raises(PlanningError, match="n_extra"):
        table_ref.padded(-1)
    with pytest.raises(ValueError):
        table_ref.eta[0, 0] = 1.0  # read-only


def test_reference_sample_grid(table_ref):
    assert table_ref.t[0] == 0.0
    np.testing.assert_allclose(table_ref.t, 0.1 * np.arange(table_ref.n_samples))
    assert table_ref.t[-1] == pytest.approx(math.ceil(table_ref.duration / 0.1) * 0.1)
    assert table_ref.leg_kinds == ("vertical", "path")
    assert np.all(np.isnan(table_ref.theta[table_ref.phase == 0]))
    assert np.all(np.diff(table_ref.theta[table_ref.phase == 1]) >= 0.0)


@pytest.mark.parametrize(
    ("waypoints", "speeds", "kwargs", "match"),
    [
        ([(0, 0, 0), (10, 0, 0), (20, np.nan, 0)], [0, 1, 0], {}, "way-point 2"),
        ([(0, 0, 0), (10, 0, np.inf)], [0, 0], {}, "way-point 1"),
        ([(0, 0, 0)], [0], {}, "at least 2"),
        ([(0, 0, 0), (10, 0, 0), (20, 0, 0), (20, 0, 0)], [0, 1, 1, 0], {}, "way-point 3"),
        ([(0, 0, 0), (10, 0, 0), (20, 0, 0), (30, 0, 0), (40, 0, 0)], [0, 1, 1, 1, -1], {}, "way-point 4"),
        ([(0, 0, 0), (10, 0, 0), (20, 0, 0)], [0, np.inf, 0], {}, "way-point 1"),
        ([(0, 0, 0), (10, 0, 0), (20, 0, 0)], [0, 1], {}, "speeds"),
        ([(0, 0, 0), (0, 0, 10)], [0, 0], {"w_max": 0.0}, "w_max"),
        ([(0, 0, 0), (10, 0, 0)], [0, 1], {"T": -0.1}, "T must"),
        ([(0, 0, 0), (10, 0, 0)], [0, 1], {"T": np.nan}, "T must"),
        ([(0, 0, 0), (10, 0, 0)], [0, 1], {"start_heading": np.inf}, "start_heading"),
        ([(0, 0, 0), (10, 0, 0), (20, 0, 0)], [0, 0, 0], {}, "way-points 0 to 1"),
        ([(0, 0, 0), (10, 0, 0), (10, 1e-12, 0)], [0, 1, 0], {}, "way-point 2"),
        ([(0, 0), (1, 0)], [0, 0], {}, r"shape \(n, 3\)"),
    ],
)
def test_mission_rejects_bad_input(waypoints, speeds, kwargs, match):
    with pytest.raises(PlanningError, match=match):
        mission_reference(waypoints, speeds, **kwargs)


def test_path_timing_rejects_a_time_law_beyond_the_path(table_path):
    law = time_law_from_speed(1e4, (np.array([0.0, 1e3]), np.array([1.0, 1.0])))
    with pytest.raises(PlanningError, match="beyond the path length"):
        PathTiming(table_path, law)


def test_user_speed_samples_and_t_end():
    t = np.linspace(0.0, 40.0, 81)
    u = 0.5 * (1.0 - np.cos(np.pi * t / 20.0))
    law = time_law_from_speed(1000.0, (t, u), t_end=30.0)
    assert law.t_start == 0.0 and law.t_end == 30.0
    assert law.evaluate(30.0) == pytest.approx(15.0 - (10.0 / np.pi) * np.sin(1.5 * np.pi), abs=1e-4)
    with pytest.raises(PlanningError, match="t_end must lie in"):
        time_law_from_speed(1000.0, (t, u), t_end=50.0)
    with pytest.raises(PlanningError, match="t0 is not used"):
        time_law_from_speed(1000.0, (t, u), t0=1.0)


def test_a_stop_that_starts_while_accelerating_is_rescaled_until_it_never_reverses():
    # rule 4: from (s, u, u', u'') = (0, 0.2, 0.5, 0) with 0.6 m to go, the stop of duration
    # 2 d / u0 would reverse; t_b is scaled by the factor closest to 1 that keeps the speed >= 0
    from auvtrack.planning.timing import HermitePiece, _stop_is_monotone, plan_stop

    y0, length = np.array([0.0, 0.2, 0.5, 0.0]), 0.6
    assert not _stop_is_monotone(y0, length, 2 * length / 0.2)
    t_b, lam = plan_stop(y0, length, "test")
    assert lam != 1.0 and t_b == pytest.approx(lam * 2 * length / 0.2)
    piece = HermitePiece(0.0, y0, t_b, np.array([length, 0.0, 0.0, 0.0]))
    speeds = [piece.value(t, 1) for t in np.linspace(0.0, t_b, 2001)]
    assert min(speeds) >= -1e-9 and piece.value(t_b, 0) == pytest.approx(length, abs=1e-12)
