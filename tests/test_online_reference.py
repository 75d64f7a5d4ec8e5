"""The online reference streams the batch mission reference: one reference law for both.

The independent references here are the batch reference (``mission_reference``, which
computes the whole mission at once from the same way-points and settings) and analytic
properties of §III-A (the vertical maneuver: x, y held, z on the rest-to-rest quintic of
duration 15 Δz / (8 w_max)).
"""

import math

import numpy as np
import pytest

from auvtrack.errors import PlanningError
from auvtrack.planning.online_reference import OnlineReference
from auvtrack.planning.reference import TABLE_I, mission_reference, plan_mission

T = 0.1


def streamed(ref, n):
    """Rows 0 of n windows: what step() hands the controller as eta_d(k) and its rate."""
    eta, rate = np.empty((n, 6)), np.empty((n, 6))
    for k in range(n):
        e, r = ref.window()
        eta[k], rate[k] = e[0], r[0]
        ref.advance()
    return eta, rate


def assert_equal_to_batch(eta, rate, batch, rest_margin=0.3):
    """Positions to 1e-9 m, angles to 1e-9 rad, rates to 1e-9; within ``rest_margin`` s before a
    rest end of a 3D path angles to 1e-8 rad and angle rates to 1e-6 rad/s.

    There the direction p'/|p'| and its rate are limits of 0/0 (s ∝ (Θ_end − Θ)³): the
    round-off of Θ, which the two references sum in different orders (whole path or per
    segment), is amplified as |p'| vanishes, by an amount that depends on the CPU's
    arithmetic (seen: 1.9e-9 rad in pitch and 1.05e-7 rad/s in pitch rate 0.05 s before the
    end of Table I on one machine, below 1e-9 and 1e-7 on another).
    """
    np.testing.assert_allclose(eta[:, :3], batch.eta[:, :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rate[:, :3], batch.eta_dot[:, :3], rtol=0, atol=1e-9)
    near_rest = np.zeros(batch.n_samples, dtype=bool)
    for t_end in batch.leg_times[1:]:
        near_rest |= (batch.t > t_end - rest_margin) & (batch.t <= t_end)
    np.testing.assert_allclose(eta[~near_rest, 3:], batch.eta[~near_rest, 3:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(eta[near_rest, 3:], batch.eta[near_rest, 3:], rtol=0, atol=1e-8)
    np.testing.assert_allclose(rate[~near_rest, 3:], batch.eta_dot[~near_rest, 3:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rate[near_rest, 3:], batch.eta_dot[near_rest, 3:], rtol=0, atol=1e-6)


def online_all_known(W, u, **kw):
    ref = OnlineReference(T, W[0], **kw)
    for p, v in zip(W[1:], u[1:]):
        ref.add_waypoint(p, v)
    return ref


def test_table_i_all_known_equals_the_batch_reference():
    W, u = TABLE_I[:, :3], TABLE_I[:, 3]
    batch = mission_reference(W, u, T=T)
    eta, rate = streamed(online_all_known(W, u), batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)


def test_table_i_waypoints_arriving_one_by_one_fly_the_vertical_leg_then_the_batch_path():
    # Way-point k of the 3D path (mission way-point k + 1) is added while the reference is still
    # before path variable k - 3: the planner's window then never needs a late replan, and the
    # reference is the batch one.  The first way-points (the vertical leg and the first window of
    # the path, which fixes psi_f) are known at the start.
    W, u = TABLE_I[:, :3], TABLE_I[:, 3]
    batch = mission_reference(W, u, T=T)
    ref = OnlineReference(T, W[0])
    for p, v in zip(W[1:6], u[1:6]):
        ref.add_waypoint(p, v)
    nxt = 6
    eta, rate = np.empty((batch.n_samples, 6)), np.empty((batch.n_samples, 6))
    for k in range(batch.n_samples):
        theta_path = batch.theta[min(k + 3, batch.n_samples - 1)] - 1.0  # path variable 3 samples ahead
        if nxt < len(W) and not math.isnan(theta_path) and theta_path > (nxt - 1) - 3 - 0.05:
            ref.add_waypoint(W[nxt], u[nxt])
            nxt += 1
        e, r = ref.window()
        eta[k], rate[k] = e[0], r[0]
        ref.advance()
    assert nxt == len(W)
    # the vertical leg of §III-A: x, y held, z the rest-to-rest quintic in 15·20/(8·0.4) = 93.75 s
    vert = batch.t < 93.75
    s = batch.t[vert] / 93.75
    np.testing.assert_allclose(eta[vert, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(eta[vert, 2], 20.0 * (10 * s**3 - 15 * s**4 + 6 * s**5), atol=1e-9)
    assert ref.at_rest
    np.testing.assert_allclose(eta[-1, :3], W[-1], atol=1e-9)
    assert_equal_to_batch(eta, rate, batch)


def random_mission(seed, n=9):
    rng = np.random.default_rng(seed)
    steps = np.column_stack([rng.uniform(20, 60, n), rng.uniform(-40, 40, n), rng.uniform(-8, 8, n)])
    W = np.vstack([[0.0, 0.0, 10.0], np.cumsum(steps, axis=0) + [0.0, 0.0, 10.0]])
    u = np.concatenate([[0.0], rng.uniform(0.6, 1.4, n - 1), [0.0]])
    return W, u


@pytest.mark.parametrize("seed", [1, 2])
def test_random_3d_mission_all_known_equals_the_batch_reference(seed):
    W, u = random_mission(seed)
    plan = plan_mission(W, u)
    heading = plan.legs[0].heading_start  # start where the path starts: the batch reference does not turn on the spot
    batch = mission_reference(W, u, T=T, start_heading=heading)
    eta, rate = streamed(online_all_known(W, u, start_heading=heading), batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)


def test_mission_with_a_stop_and_a_vertical_leg_in_the_middle_equals_the_batch_reference():
    W = np.array([[0, 0, 0], [0, 0, 15], [40, 30, 15], [80, 20, 18], [120, 50, 18], [160, 40, 20],
                  [160, 40, 10], [200, 60, 10], [240, 40, 12]], dtype=float)
    u = np.array([0, 0, 1.0, 0.8, 0.0, 1.2, 0.0, 0.9, 0.0])  # way-point 4 is a stop on the first 3D path
    batch = mission_reference(W, u, T=T)
    assert batch.leg_kinds == ("vertical", "path", "vertical", "path")
    eta, rate = streamed(online_all_known(W, u), batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)
    # at rest at the stop: the reference passes way-point 4 with zero speed
    k = np.argmin(np.linalg.norm(eta[:, :3] - W[4], axis=1))
    assert np.linalg.norm(eta[k, :3] - W[4]) < 1e-6 and np.linalg.norm(rate[k, :3]) < 1e-3


def test_bad_waypoints_name_the_field():
    ref = OnlineReference(T, (0.0, 0.0, 0.0))
    with pytest.raises(PlanningError, match="way-point 1 = .*3 finite numbers"):
        ref.add_waypoint((1.0, np.inf, 0.0))
    with pytest.raises(PlanningError, match="speed of way-point 1 = -1"):
        ref.add_waypoint((10.0, 0.0, 0.0), speed=-1.0)
    with pytest.raises(PlanningError, match="speed of way-point 1 = 0 after a stop"):
        ref.add_waypoint((10.0, 0.0, 0.0), speed=0.0)
    ref.add_waypoint((0.0, 0.0, 5.0))      # a vertical leg is allowed
    assert ref.n_waypoints == 2


# -- way-points during the mission: properties of the streamed reference --------------------------
# With T = 0.1 s and speeds <= 1 m/s, accelerations ~0.05 m/s^2 (the braking rate) and jerks of
# order omega_f * 0.05 = 0.01 m/s^3, one-sample differences are small: |d2 p| = |a| T^2 <= ~1e-3 m,
# while a jump of p by 1 cm, or of the velocity by 1 cm/s, would show as 1e-2 m or 1e-3 m/s in one
# sample.  The checks below compare the arrival with its neighbourhood and with these scales.


def fly_with_arrival(ref, n, trigger, arrivals):
    """Fly n samples; after the sample where trigger(k, eta_k, rate_k) first holds, add ``arrivals``
    (between two steps, as RealtimeController does).  Checks at every sample that the rows handed
    out by the previous window (k+1, k+2) are handed out again unchanged.  Returns rows 0, the
    progress after each window and the first sample after the arrival."""
    eta, rate, progress = np.empty((n, 6)), np.empty((n, 6)), np.empty(n)
    prev, k_arrival = None, None
    for k in range(n):
        e, r = ref.window()
        if prev is not None:
            np.testing.assert_array_equal(e[:2], prev[0][1:])
            np.testing.assert_array_equal(r[:2], prev[1][1:])
        eta[k], rate[k], progress[k] = e[0], r[0], ref.progress
        prev = (e, r)
        ref.advance()
        if k_arrival is None and trigger(k, e[0], r[0]):
            for p, v in arrivals:
                ref.add_waypoint(p, v)
            k_arrival = k + 1
    assert k_arrival is not None
    return eta, rate, progress, k_arrival


def assert_smooth_at(eta, rate, k, half=3, around=100, jerk=0.01):
    """p, p' (the rate rows) and p'' (their one-sample differences) continuous at sample k: the largest
    one-sample differences within ``half`` samples of k are no larger than twice those in the ``around``
    samples before (or than the jerk scale ``jerk`` [m/s^3]), far below the size of a jump (see above).

    The jerk itself may step: the path is C2 (geometrically, at a late replan), not C3.  The
    filter's jerk is ~0.01 m/s^3; a path that starts turning toward a new way-point adds the
    rate of change of its centripetal acceleration."""
    win = slice(k - half, k + half)
    ref = slice(k - around, k - half)
    d1 = np.abs(np.diff(eta[:, :3], axis=0))
    d2v = np.abs(np.diff(rate[:, :3], 2, axis=0))  # one-sample change of the acceleration * T
    assert d1[win].max() <= 1.01 * 0.1          # |v| <= 1 m/s: at most 0.1 m a sample
    assert np.abs(np.diff(eta[:, :3], 2, axis=0))[win].max() < 2e-3
    assert d2v[win].max() <= max(2.0 * d2v[ref].max(), jerk * T**2)


def assert_moves_forward(eta, rate, progress):
    """The path variable never decreases and the velocity never points backwards along the path."""
    assert np.all(np.diff(progress) >= 0.0)
    step = eta[2:, :3] - eta[:-2, :3]
    assert np.all(np.einsum("ij,ij->i", rate[1:-1, :3], step) >= -1e-12)


def braking(threshold):
    """Trigger: the speed of row 0 is falling and below ``threshold`` (the stop is in progress)."""
    last = [math.inf]

    def trigger(k, e, r):
        speed = np.linalg.norm(r[:3])
        falling, last[0] = speed < last[0], speed
        return k > 300 and falling and 0.05 < speed < threshold
    return trigger


PATH4 = [(0.0, 0.0, 10.0), (40.0, 20.0, 10.0), (80.0, 10.0, 12.0), (120.0, 30.0, 12.0)]
MORE = [((160.0, 10.0, 14.0), 1.0), ((200.0, 30.0, 14.0), 0.0)]


def path4_reference():
    ref = OnlineReference(T, PATH4[0], start_heading=math.atan2(20.0, 40.0))
    for p in PATH4[1:]:
        ref.add_waypoint(p, 1.0)
    return ref


@pytest.mark.parametrize("threshold", [0.9, 0.5])
def test_waypoint_during_the_final_stop_cuts_it_without_a_jump(threshold):
    eta, rate, progress, k = fly_with_arrival(path4_reference(), 5000, braking(threshold), MORE)
    speed = np.linalg.norm(rate[:, :3], axis=1)
    assert 0.05 < speed[k] < threshold and np.linalg.norm(eta[k, :3] - PATH4[-1]) > 0.5  # the stop was cut
    # the replanned path turns toward way-point 5 from the arrival: its centripetal acceleration
    # starts to grow there, a jerk step of 0.02-0.04 m/s^3.  The bound 0.05 m/s^3 still shows an
    # acceleration step larger than 5 mm/s^2 (a tenth of the braking deceleration).
    assert_smooth_at(eta, rate, k, jerk=0.05)
    assert_moves_forward(eta, rate, progress)
    # exact stop, at rest, at the last way-point
    np.testing.assert_allclose(eta[-1, :3], MORE[-1][0], rtol=0, atol=1e-9)
    assert np.abs(rate[-1]).max() == 0.0


@pytest.mark.parametrize("threshold", [0.95, 0.9, 0.7, 0.5, 0.3, 0.1])
def test_waypoint_during_the_final_stop_keeps_the_heading_continuous(threshold):
    # a late replan near the rest end starts its window at the old path's tangent and curvature
    # with |p'| rescaled to the new first segment (OnlinePlanner, late way-points); from the
    # old, nearly vanishing p' the path swung round (0.4-1.6 rad in one sample, ~4 m/s^2)
    eta, rate, _, _ = fly_with_arrival(path4_reference(), 5000, braking(threshold), MORE)
    assert np.abs(np.diff(eta[:, 5])).max() < 0.05   # yaw rate < 0.5 rad/s: far below any pi or 2 pi jump
    assert np.abs(np.diff(rate[:, :3], axis=0)).max() / T < 0.2


@pytest.mark.parametrize("angle", [90.0, 119.0])
@pytest.mark.parametrize("fraction", [0.999, 0.9995, 0.9999])
def test_a_waypoint_in_the_last_centimetres_of_the_stop_is_joined_after_a_turn_on_the_spot(angle, fraction):
    # arriving while the reference still moves (0.005-0.026 m/s) but within MIN_REPLAN_SEGMENT of
    # the end: the replan starts at the end, where the new path rests (p' = 0) and leaves at
    # `angle` to the arrival; passing through that rest point at speed stepped psi_d by the whole
    # angle (1.571 rad at 90 deg).  Now the reference finishes its stop, turns on the spot at
    # turn_rate and goes on
    a = math.radians(angle)
    ref = OnlineReference(T, (0.0, 0.0, 0.0))
    ref.add_waypoint((40.0, 0.0, 0.0), 1.0)
    new = (40.0 + 40.0 * math.cos(a), 40.0 * math.sin(a), 0.0)
    rows, arrived = [], None
    for k in range(3000):
        e, r = ref.window()
        rows.append(np.concatenate([e[0], r[0]]))
        ref.advance()
        if arrived is None and e[0, 0] > fraction * 40.0:
            arrived = k
            assert 0.0 < np.linalg.norm(r[0, :3]) < 0.03          # still moving
            ref.add_waypoint(new, 1.0)
        if arrived is not None and ref.at_rest:
            break
    R = np.array(rows)
    assert np.abs(np.diff(R[:, 5])).max() <= ref.turn_rate * T * (1 + 1e-9)   # psi_d never steps
    assert np.abs(R[:, 11]).max() <= ref.turn_rate * (1 + 1e-9)
    turning = (np.abs(R[:, 11]) > 0.0) & (np.abs(R[:, 6:9]).max(axis=1) == 0.0)   # turning, not moving
    assert turning.sum() * T > 0.9 * 15.0 * a / (8.0 * ref.turn_rate)   # the turn on the spot, 15 |d psi| / (8 rate)
    np.testing.assert_allclose(R[turning, :3], np.broadcast_to((40.0, 0.0, 0.0), (turning.sum(), 3)), atol=1e-9)
    np.testing.assert_allclose(R[-1, :3], new, atol=1e-9)   # and it gets there, at rest


def fly_interior_stop():
    """Way-point 2 has speed 0: the reference stops there, at rest, and waits; way-points 3 and 4
    arrive 20 s after it came to rest.  Returns the flight and the first sample at rest."""
    ref = OnlineReference(T, PATH4[0], start_heading=math.atan2(20.0, 40.0))
    ref.add_waypoint(PATH4[1], 1.0)
    ref.add_waypoint(PATH4[2], 0.0)
    rest_since = [None]

    def at_rest_20s(k, e, r):
        if ref.at_rest and rest_since[0] is None:
            rest_since[0] = k
        return rest_since[0] is not None and k >= rest_since[0] + 200

    eta, rate, progress, k = fly_with_arrival(ref, 4500, at_rest_20s, [(PATH4[3], 1.0), ((160.0, 10.0, 14.0), 0.0)])
    return eta, rate, progress, k, rest_since[0] + 1  # at_rest is asked after advance(): of the next sample


def test_resumes_after_an_interior_stop_once_the_next_waypoints_arrive():
    eta, rate, progress, k, k_rest = fly_interior_stop()
    # at rest exactly at the stop from when it arrived until the arrival, and a little after
    np.testing.assert_allclose(eta[k_rest:k + 1, :3], np.broadcast_to(PATH4[2], (k + 1 - k_rest, 3)), rtol=0, atol=1e-9)
    assert np.abs(rate[k_rest:k + 1]).max() == 0.0
    # the path now leaves the stop in another direction (the late-way-point window starts there
    # from p' = p'' = 0): the reference first turns on the spot, at most at turn_rate (0.1 rad/s),
    # holding the position, then resumes from rest smoothly: the speed grows from 0 with no step
    speed = np.linalg.norm(rate[:, :3], axis=1)
    after = np.flatnonzero(speed[k + 1:] > 0) + k + 1
    k_go = after[0]
    turn = slice(k + 1, k_go)
    np.testing.assert_allclose(eta[turn, :3], np.broadcast_to(PATH4[2], (k_go - k - 1, 3)), rtol=0, atol=1e-9)
    assert 0.0 < np.abs(rate[turn, 5]).max() <= 0.1 * (1 + 1e-9)
    assert speed[k_go] < 1e-3 and speed[k_go + 100] > 0.05
    assert_smooth_at(eta, rate, k_go + 1)
    assert_moves_forward(eta, rate, progress)
    np.testing.assert_allclose(eta[-1, :3], (160.0, 10.0, 14.0), rtol=0, atol=1e-9)
    assert np.abs(rate[-1]).max() == 0.0


def test_resumes_after_an_interior_stop_with_the_heading_continuous():
    # the path known at the stop ended there at rest; the late-way-point window leaves it from
    # p' = p'' = 0 in a direction 1.65 rad away from the one it arrived in (psi_d jumped by that
    # in one sample before the turn on the spot at rest points)
    eta, rate, _, _, _ = fly_interior_stop()
    assert np.abs(np.diff(eta[:, 5])).max() < 0.05   # yaw rate < 0.5 rad/s: far below any pi or 2 pi jump
    assert np.abs(np.diff(eta[:, 4])).max() < 0.05   # and the pitch, which changes at the corner too
    assert np.abs(np.diff(rate[:, 5])).max() < 0.05  # the yaw rate itself has no step


def test_vertical_leg_whose_next_path_changes_turns_on_the_spot_at_the_bottom():
    # A dive from 0 to 10 m, then a 3D path of three way-points; the vertical leg turns the heading
    # toward that path's start direction.  A fourth way-point, added once the dive has begun,
    # changes the path's start (its window is re-solved): at the bottom the reference turns on the
    # spot by the difference, at most at turn_rate, holding its position, then follows the path.
    ref = OnlineReference(T, (0.0, 0.0, 0.0), turn_rate=0.1)
    ref.add_waypoint((0.0, 0.0, 10.0), 0.0)
    for p in [(40.0, 0.0, 10.0), (60.0, 40.0, 10.0)]:
        ref.add_waypoint(p, 1.0)
    eta, rate, progress, k = fly_with_arrival(ref, 3000, lambda k, e, r: k == 100,
                                              [((30.0, 80.0, 10.0), 1.0), ((0.0, 100.0, 10.0), 0.0)])
    assert 0.0 < eta[k, 2] < 10.0                                     # the arrival is during the dive
    t_dive = 15.0 * 10.0 / (8.0 * 0.4)                                 # §III-A: 46.875 s
    bottom = int(round(t_dive / T))
    psi = eta[:, 5]
    turning = np.flatnonzero(np.abs(rate[bottom:, 5]) > 0) + bottom
    on_spot = turning[np.all(np.abs(eta[turning, :3] - (0.0, 0.0, 10.0)) < 1e-12, axis=1)]
    assert on_spot.size > 0 and on_spot[0] >= bottom                  # a turn on the spot at the bottom
    assert np.abs(rate[on_spot, 5]).max() <= 0.1 * (1 + 1e-9)         # at most at turn_rate
    assert np.abs(rate[on_spot, :3]).max() == 0.0
    assert np.abs(np.diff(psi)).max() < 0.05                          # no pi or 2 pi jump anywhere
    assert_moves_forward(eta[bottom:], rate[bottom:], progress[bottom:])
    np.testing.assert_allclose(eta[-1, :3], (0.0, 100.0, 10.0), rtol=0, atol=1e-9)
    assert np.abs(rate[-1]).max() == 0.0
