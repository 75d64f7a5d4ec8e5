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
    """Positions to 1e-9 m, angles to 1e-9 rad, rates to 1e-9 (angle rates to 1e-7 rad/s within
    ``rest_margin`` s before a rest end of a 3D path, where they are the limit of s ∝ Θ³)."""
    np.testing.assert_allclose(eta[:, :3], batch.eta[:, :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(eta[:, 3:], batch.eta[:, 3:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rate[:, :3], batch.eta_dot[:, :3], rtol=0, atol=1e-9)
    near_rest = np.zeros(batch.n_samples, dtype=bool)
    for t_end in batch.leg_times[1:]:
        near_rest |= (batch.t > t_end - rest_margin) & (batch.t <= t_end)
    np.testing.assert_allclose(rate[~near_rest, 3:], batch.eta_dot[~near_rest, 3:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rate[near_rest, 3:], batch.eta_dot[near_rest, 3:], rtol=0, atol=1e-7)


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
