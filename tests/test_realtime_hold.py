"""The real-time controller before its kernels are compiled: the NumPy hold against Fossen's formulas, and, on an
empty numba cache, a first step that holds at once and a compiled controller that takes over with the way-points
queued meanwhile."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.hold import Hold
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.thrusters import allocation_matrix, curve_rows, thrust_at_pwm
from auvtrack.model.vehicle import load_vehicle

angles = st.floats(-1.2, 1.2)


def fossen_R(phi, theta, psi):
    """R(Theta) = Rz(psi) Ry(theta) Rx(phi), Fossen 2011 eq. (2.18), written out."""
    cf, sf, ct, st_, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    Ry = np.array([[ct, 0, st_], [0, 1, 0], [-st_, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return Rz @ Ry @ Rx


def fossen_g(v, phi, theta):
    """g(eta) for W at r_g and B at r_b, Fossen 2011 eq. (4.6): the forces of weight and buoyancy in the body frame
    and their moments, f = R^T (0, 0, W - B) at r_g and r_b."""
    R = fossen_R(phi, theta, 0.0)
    fw = R.T @ np.array([0.0, 0.0, v.weight])
    fb = R.T @ np.array([0.0, 0.0, -v.buoyancy])
    force = fw + fb
    moment = np.cross(v.r_g, fw) + np.cross(v.r_b, fb)
    return -np.concatenate([force, moment])


@settings(max_examples=80, deadline=None)
@given(vehicle=st.sampled_from(["paper-auv", "bluerov2-heavy", "remus100"]), phi=angles, theta=angles,
       psi=st.floats(-3.1, 3.1), offset=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
       nu=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_the_hold_is_the_documented_station_keeping_law(vehicle, phi, theta, psi, offset, nu):
    v = load_vehicle(vehicle)
    K_P, K_D = pd_gains(0.95, 0.1)
    target = np.array([1.0, -2.0, 10.0, 0.0, 0.05, 0.3])
    hold = Hold(model_arrays(v), K_P, K_D, target)
    eta = np.array([*(target[:3] + offset), phi, theta, psi])
    nu = np.array(nu)
    R = fossen_R(phi, theta, psi)
    e = np.concatenate([R.T @ (eta[:3] - target[:3]), (eta[3:] - target[3:] + np.pi) % (2 * np.pi) - np.pi])
    expected = (v.M_RB + v.M_A) @ (-K_P * e - K_D * nu) + fossen_g(v, phi, theta)
    np.testing.assert_allclose(hold.force(eta, nu), expected, rtol=1e-9, atol=1e-9 * (1 + np.abs(expected).max()))


def test_at_rest_on_its_target_the_hold_gives_only_the_restoring_forces():
    v = load_vehicle("bluerov2-heavy")
    hold = Hold(model_arrays(v), *pd_gains(0.75, 0.05), [0.0, 0.0, 10.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(hold.force(hold.target, np.zeros(6)), fossen_g(v, 0.0, 0.0), atol=1e-12)
    assert abs(hold.force(hold.target, np.zeros(6))[2] - (v.buoyancy - v.weight)) < 1e-9   # heave: B - W


@settings(max_examples=60, deadline=None)
@given(tau=st.lists(st.floats(-20, 20), min_size=6, max_size=6))
def test_the_holds_thrusters_give_its_force_and_their_curves_give_their_thrust(tau):
    v = load_vehicle("bluerov2-heavy")
    hold = Hold(model_arrays(v), *pd_gains(0.75, 0.05), np.zeros(6), v.thrusters, 16.0)
    tau = np.array(tau) * np.array([1, 1, 1, 0.1, 0.1, 0.1])        # within the eight thrusters' reach
    f, pwm = hold.thrusters(tau)
    B = allocation_matrix(v.thrusters)
    assert np.all(f >= hold.limits[:, 0] - 1e-12) and np.all(f <= hold.limits[:, 1] + 1e-12)
    if np.all((hold.limits[:, 0] < np.linalg.pinv(B) @ tau) & (np.linalg.pinv(B) @ tau < hold.limits[:, 1])):
        np.testing.assert_allclose(B @ f, tau, atol=1e-9)            # unclipped: B B^+ tau = tau (B has full rank)
    grid_pwm, grid_thrust, neutral = curve_rows(v.thrusters, 16.0)
    for i in range(len(f)):
        if abs(f[i]) > 0.05:                                        # outside the dead band: the curve gives f back
            assert thrust_at_pwm.py_func(grid_pwm[i], grid_thrust[i], pwm[i]) == pytest.approx(f[i], rel=1e-6, abs=1e-6)


SCRIPT = r"""
import json, time
import numpy as np
from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.hold import Hold
from auvtrack.control.realtime import RealtimeController
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.vehicle import load_vehicle
from auvtrack.plants import EulerPlant

v = load_vehicle("paper-auv")
start = (0.0, 0.0, 20.0)
ctl = RealtimeController(v, start=start, T=0.1, law="paper")
out = {"ready_at_construction": ctl.kernels_ready, "mode": ctl.while_compiling}
ctl.add_waypoint((30.0, 10.0, 20.0))
out["queued"] = ctl.queued_waypoints
out["n_waypoints_while_holding"] = ctl.reference.n_waypoints
hold = Hold(model_arrays(v), *pd_gains(0.95, 0.1), [*start, 0.0, 0.0, 0.0])
eta, nu = np.array([0.5, -0.3, 20.2, 0.0, 0.0, 0.1]), np.zeros(6)
k, worst = 0, 0.0
out["ready_at_first_step"] = ctl.kernels_ready
while not ctl.kernels_ready and k < 3000:                          # the hold, until the helper is done
    tau = ctl.step(k * 0.1, eta, nu)
    worst = max(worst, float(np.abs(tau - hold.force(eta, nu)).max()))
    k += 1
    time.sleep(0.05)
out["hold_steps"], out["hold_error"] = k, worst
plant = EulerPlant(v, 0.1)
for j in range(900):                                               # the compiled controller, on the plant
    tau = ctl.step((k + j) * 0.1, eta, nu)
    if j == 0:
        out["n_waypoints_after"] = ctl.reference.n_waypoints
    eta, nu = plant.step(eta, nu, tau)
out["final"] = eta[:3].tolist()
out["dropped"] = ctl.dropped_waypoints
print(json.dumps(out))
"""


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_on_an_empty_cache_the_first_step_holds_at_once_and_the_compiled_controller_takes_over(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=580)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["mode"] == "hold" and not out["ready_at_construction"] and not out["ready_at_first_step"]
    assert "holds its start pose until they are ready" in run.stderr                  # said at once, on stderr
    assert out["queued"] == [[[30.0, 10.0, 20.0], None]] and out["n_waypoints_while_holding"] == 1
    assert out["hold_steps"] > 0 and out["hold_error"] < 1e-9      # every step of the wait was the hold's law
    assert out["n_waypoints_after"] == 2 and out["dropped"] == []   # the queued way-point, given to the planner
    np.testing.assert_allclose(out["final"], [30.0, 10.0, 20.0], atol=0.05)   # and flown
