"""Hostile missions for the online reference and the real-time controller (issue: no backwards stop,
no silent NaN, clear input errors, safe from any thread).

The independent facts checked here are kinematic: on a straight leg the reference must move
forwards only (x non-decreasing, speed >= 0), never faster than asked, and come to rest exactly
at the way-point; the paper's time law keeps the speed within the request by construction.
"""

import math
import threading
import time

import numpy as np
import pytest

from auvtrack.control.realtime import RealtimeController
from auvtrack.errors import ConfigurationError, PlanningError, SimulationError
from auvtrack.planning.online_reference import OnlineReference


def fly_to_rest(ref, max_samples=20_000):
    """x and its rate of the reference until it rests at its last way-point, and two samples more."""
    xs, us = [], []
    after = 0
    for _ in range(max_samples):
        e, r = ref.window()
        ref.advance()
        xs.append(e[0, 0])
        us.append(r[0, 0])
        after += ref.at_rest
        if after > 2:
            break
    return np.array(xs), np.array(us)


@pytest.mark.parametrize("length, speed", [(10, 1.0), (20, 1.5), (50, 2.0), (100, 3.0), (4, 2.0), (1, 1.0)])
def test_a_short_leg_stops_forwards_at_its_end_and_peaks_lower(length, speed):
    # the cases that ran backwards before the online reference took the batch time law:
    # legs <= 10 m at 1 m/s, <= 20 m at 1.5 m/s, 40-60 m at 2 m/s, up to 100 m at 3 m/s
    ref = OnlineReference(0.1, (0.0, 0.0, 0.0))
    ref.add_waypoint((float(length), 0.0, 0.0), speed)
    x, u = fly_to_rest(ref)
    assert ref.at_rest
    assert np.all(np.diff(x) >= -1e-12)          # s never decreases
    assert u.min() >= -1e-12                      # u >= 0
    assert u.max() <= speed + 1e-9                # a leg too short for the speed peaks lower
    assert x[-1] == pytest.approx(length, abs=1e-9) and u[-1] == 0.0   # at rest at the end (to round-off)


@pytest.mark.parametrize("seed", range(6))
def test_random_missions_of_short_legs_move_forwards_only(seed):
    rng = np.random.default_rng(seed)
    ref = OnlineReference(0.1, (0.0, 0.0, 10.0))
    p = np.array([0.0, 0.0, 10.0])
    total = 0.0
    for _ in range(4):
        step = rng.uniform(10.0, 60.0)
        angle = rng.uniform(-0.6, 0.6)
        p = p + [step * math.cos(angle), step * math.sin(angle), 0.0]
        total += step
        ref.add_waypoint(p, rng.uniform(0.3, 2.0))
    s, prev = 0.0, None
    for _ in range(40_000):
        e, r = ref.window()
        ref.advance()
        if prev is not None:
            s += float(np.linalg.norm(e[0, :3] - prev))
        prev = e[0, :3].copy()
        if ref.at_rest:
            break
    assert ref.at_rest
    np.testing.assert_allclose(prev, p, atol=1e-9)
    assert s <= 1.5 * total        # no run back and forth (the defect reached 8-65 m of error)


def test_speeds_accept_numpy_numbers_and_refuse_booleans_and_strings():
    ref = OnlineReference(0.1, (0.0, 0.0, 0.0))
    ref.add_waypoint((10.0, 0.0, 0.0), np.float32(1.0))
    ref.add_waypoint((20.0, 0.0, 0.0), np.int64(2))
    assert ref.n_waypoints == 3
    for bad in (True, np.bool_(True), "1", -1.0, math.nan):
        with pytest.raises(PlanningError, match=r"speed of way-point 3 = .*allowed: a finite number >= 0"):
            ref.add_waypoint((30.0, 0.0, 0.0), bad)
    with pytest.raises(PlanningError, match=r"^way-point 3 = 'abc'; allowed: 3 finite numbers"):
        ref.add_waypoint("abc")
    for bad in (("1", 2.0, 3.0), (True, 2.0, 3.0), (1.0, 2.0, 3.0j)):   # a string or a bool is not a coordinate
        with pytest.raises(PlanningError, match=r"^way-point 3 = .*; allowed: 3 finite numbers"):
            ref.add_waypoint(bad)
    ref.add_waypoint((np.float32(30.0), np.int64(1), 0))                 # numpy and int coordinates are
    assert ref.n_waypoints == 4    # nothing was added by the refused calls


@pytest.fixture
def controller(paper_auv):
    ctl = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1)
    ctl.add_waypoint((40.0, 0.0, 20.0))
    return ctl


@pytest.mark.parametrize("bad_t", [math.nan, math.inf, -math.inf, "0.0", 1j, True, None])
def test_a_bad_time_is_a_clear_error_and_later_calls_still_work(controller, bad_t):
    eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
    with pytest.raises(ConfigurationError, match=r"step\(t, eta, nu\): t = .*allowed: a finite real number"):
        controller.step(bad_t, eta, nu)
    tau = controller.step(0.0, eta, nu)
    assert np.all(np.isfinite(tau))
    assert np.all(np.isfinite(controller.step(0.1, eta, nu)))


@pytest.mark.parametrize("x", [1e4, 1e5, 1e300])
def test_an_absurd_measurement_raises_instead_of_an_absurd_torque(controller, x):
    # x = 1e4 m gave |tau| = 6.2e51 N with the sampling-consistent law, 1e5 m or 1e300 gave NaN
    eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
    far = np.array([x, 0.0, 20.0, 0, 0, 0])
    with pytest.raises(SimulationError, match=r"step at t = 0.0 s: the measured position .* m from the reference .*"
                                              r"allowed: within max_tracking_error = 100 m"):
        controller.step(0.0, far, nu)
    assert np.all(np.isfinite(controller.step(0.0, eta, nu)))   # the next call starts afresh


@pytest.mark.parametrize("law", ["paper", "sampled"])
@pytest.mark.parametrize("u", [1e6, 1e150])
def test_an_absurd_velocity_raises_instead_of_an_absurd_torque(paper_auv, law, u):
    # nu = 1e6 m/s gave |tau| = 4e14 N with the paper's law (1e150: 4e302 N), no error: the law
    # compensates damping and Coriolis terms that grow with nu squared
    controller = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1, law=law)
    controller.add_waypoint((40.0, 0.0, 20.0))
    eta = np.array([0.0, 0.0, 20.0, 0, 0, 0])
    with pytest.raises(SimulationError, match=r"the measured velocity nu = .* allowed: within max_velocity = 50 "):
        controller.step(0.0, eta, np.array([u, 0.0, 0.0, 0.0, 0.0, 0.0]))
    tau = controller.step(0.0, eta, np.zeros(6))                  # the next call starts afresh
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() < 1e3


def test_a_non_finite_torque_raises_on_the_first_step_and_the_next_one_starts_afresh(paper_auv):
    # with the tracking-error bound lifted, the sampled law's tau overflows for x = 1e300
    controller = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1, max_tracking_error=1e305)
    controller.add_waypoint((40.0, 0.0, 20.0))
    eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
    far = np.array([1e300, 0.0, 20.0, 0, 0, 0])
    with pytest.raises(SimulationError, match=r"step at t = 0.0 s: the controller's output is not finite"):
        controller.step(0.0, far, nu)
    assert np.all(np.isfinite(controller.step(0.0, eta, nu)))


@pytest.mark.parametrize("bound", [100.0, 1e305])   # refused by the error bound, or by a non-finite tau
def test_the_failed_step_changes_nothing(paper_auv, bound):
    eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
    a = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1, max_tracking_error=bound)
    b = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1)
    for c in (a, b):
        c.add_waypoint((40.0, 0.0, 20.0))
    for k in range(5):
        a.step(0.1 * k, eta, nu)
        b.step(0.1 * k, eta, nu)
    with pytest.raises(SimulationError):
        a.step(0.5, np.array([1e300, 0.0, 20.0, 0, 0, 0]), nu)
    for k in range(5, 10):    # the same tau as the controller that never saw the bad measurement
        np.testing.assert_array_equal(a.step(0.1 * k, eta, nu), b.step(0.1 * k, eta, nu))


def test_add_waypoint_from_another_thread_while_stepping(paper_auv):
    # A step must never run while a way-point is half added.  The reference's add_waypoint is
    # slowed down (a pause inside it) so that, without mutual exclusion, steps of the main
    # thread would fall inside it; the events show whether any did.
    from auvtrack.plants import make_plant

    ctl = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1)
    points = [(20.0 * (i + 1), 5.0 * ((-1) ** i), 20.0) for i in range(40)]
    ctl.add_waypoint(points[0])
    events, errors = [], []
    reference_add, reference_window = ctl.reference.add_waypoint, ctl.reference.window

    def slow_add(point, speed=None):
        events.append("add")
        reference_add(point, speed)
        time.sleep(0.003)
        events.append("added")

    def window():
        events.append("window")
        return reference_window()

    ctl.reference.add_waypoint, ctl.reference.window = slow_add, window

    def feeder():
        try:
            for p in points[1:]:
                ctl.add_waypoint(p)
                time.sleep(0.001)
        except Exception as exc:  # pragma: no cover - a failure of the test
            errors.append(exc)

    plant = make_plant("rk4", paper_auv, 0.1, substeps=2)
    worker = threading.Thread(target=feeder)
    eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
    rows = []
    worker.start()
    for k in range(1500):
        tau = ctl.step(0.1 * k, eta, nu)
        eta, nu = plant.step(eta, nu, tau)
        rows.append(ctl.last_reference[0].copy())
    worker.join()
    assert not errors
    assert ctl.reference.n_waypoints == len(points) + 1
    inside, overlaps = False, 0
    for e in events:
        inside = True if e == "add" else (False if e == "added" else inside)
        overlaps += inside and e == "window"
    assert events.count("window") == 1500 and overlaps == 0
    rows = np.array(rows)
    moving = np.linalg.norm(np.diff(rows[:, :3], axis=0), axis=1)
    started = np.argmax(moving > 1e-6)
    assert np.all(moving[started:] > 1e-9)    # once under way, never the same sample twice


# ---------------------------------------------------------------------------------------------
# Scenario files: bounded work for any input.  Each hostile file is refused by `auvtrack check`
# (and so by `run`, which loads the same way) with one line naming the key, exit status 2.
# ---------------------------------------------------------------------------------------------

from importlib import resources  # noqa: E402

from auvtrack.cli.main import main as cli_main  # noqa: E402


@pytest.fixture
def main():
    """The ``auvtrack`` command line."""
    return cli_main


_BASE = (resources.files("auvtrack") / "data" / "scenarios" / "paper_nominal.toml").read_text(encoding="utf-8")


def _hostile(name):
    import re

    base = _BASE
    return {
        "T = 1e300": ("controller.T", base.replace("T = 0.1 ", "T = 1e300 ")),
        "T = 1e-300": ("controller.T", base.replace("T = 0.1 ", "T = 1e-300 ")),
        "waypoints = []": ("mission.waypoints", re.sub(r"waypoints = \[.*?\n\]", "waypoints = []", base, flags=re.S)),
        "order = 100000": ("controller.observer.order", base + "\n[controller.observer]\norder = 100000\n"),
        "tail = 1e300": ("mission.tail", base.replace("tail = 30.0 ", "tail = 1e300 ")),
        "duration = 1e9": ("mission.duration",
                           base.replace("until_rest = true\n", "").replace("tail = 30.0 ", "duration = 1e9 ")),
        "substeps = 1e9": ("plant.substeps", base.replace("substeps = 10", "substeps = 1000000000")),
        "a way-point of 1e300": ("mission.waypoints[10]",
                                 base.replace("[360.0, 80.0, 40.0, 0.0]", "[1e300, 80.0, 40.0, 0.0]")),
        "vehicle file /dev/zero": ("vehicle.file", base.replace('name = "paper-auv"', 'file = "/dev/zero"')),
        "a 1e6 m leg": ("mission.waypoints", base.replace(
            "[360.0, 80.0, 40.0, 0.0]", "[360.0, 80.0, 40.0, 1.0], [1000000.0, 80.0, 40.0, 0.0]")),
        "a 1e6 m vertical leg": ("mission.waypoints", base.replace(
            "[360.0, 80.0, 40.0, 0.0]", "[360.0, 80.0, 40.0, 1.0], [360.0, 80.0, 1000000.0, 0.0]")),
        "a 60 deg dive between level legs": ("mission.waypoints", base.replace(
            "[80.0, 80.0, 20.0, 1.0]", "[65.0, 60.0, 63.3, 1.0]").replace("[120.0, 60.0, 20.0, 1.0]",
                                                                        "[115.0, 60.0, 63.3, 1.0]")),
    }[name]


@pytest.mark.parametrize("case", ["T = 1e300", "T = 1e-300", "waypoints = []", "order = 100000", "tail = 1e300",
                                  "duration = 1e9", "substeps = 1e9", "a way-point of 1e300",
                                  "vehicle file /dev/zero", "a 60 deg dive between level legs", "a 1e6 m leg",
                                  "a 1e6 m vertical leg"])
def test_a_hostile_scenario_file_is_one_line_naming_its_key(main, tmp_path, capsys, case):
    key, text = _hostile(case)
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key} = " in err and "allowed:" in err


def test_an_oversized_scenario_file_is_refused_before_it_is_read(main, tmp_path, capsys):
    from auvtrack.io.scenario import MAX_FILE_BYTES

    path = tmp_path / "huge.toml"
    row = "    [1.0, 2.0, 3.0, 1.0],\n"
    path.write_text(_BASE.replace("waypoints = [\n", "waypoints = [\n" + row * (MAX_FILE_BYTES // len(row) + 1)))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"at most {MAX_FILE_BYTES:,} bytes" in err


# ---------------------------------------------------------------------------------------------
# The real-time loop's timing: jitter within a settable tolerance, missed steps taken up,
# refused calls that change nothing, reset(), a float32 time too coarse for T.
# ---------------------------------------------------------------------------------------------


def _loop(paper_auv, **kw):
    # the paper's law: linear in the error, so tau stays finite while the test holds the vehicle still
    ctl = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1, law="paper", **kw)
    ctl.add_waypoint((40.0, 0.0, 20.0))
    return ctl, np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)


def test_jitter_within_the_tolerance_is_accepted_and_beyond_it_refused_without_harm(paper_auv):
    ctl, eta, nu = _loop(paper_auv, timing_tolerance=0.2)
    rng = np.random.default_rng(0)
    t, last = 0.0, None
    for _ in range(300):                       # +-15 % jitter, every step
        ctl.step(t, eta, nu)
        last = t
        t += 0.1 * (1.0 + rng.uniform(-0.15, 0.15))
    for bad in (last + 0.075, last, last - 0.1):   # 25 % early, repeated, backwards
        with pytest.raises(ConfigurationError, match=r"s after the last one; allowed: a multiple of T = 0.1 s"):
            ctl.step(bad, eta, nu)
    assert np.all(np.isfinite(ctl.step(last + 0.1, eta, nu)))      # on the rate again: accepted
    assert ctl.missed_steps == 0


def test_a_missed_step_is_taken_up_by_the_reference(paper_auv):
    a, eta, nu = _loop(paper_auv)
    b, _, _ = _loop(paper_auv)
    for k in range(100):
        a.step(0.1 * k, eta, nu)
        if k not in (60, 61, 62):              # b misses three calls
            b.step(0.1 * k, eta, nu)
        if k > 62:                              # and then hands out the same reference as a
            np.testing.assert_array_equal(b.last_reference[0], a.last_reference[0])
    assert b.missed_steps == 3 and a.missed_steps == 0


def test_the_observer_is_told_of_missed_steps_and_keeps_its_disturbance_estimate(paper_auv):
    # a disturbed cruise on the continuous plant; controller b misses five calls (the plant holds
    # its last tau).  Told of the gap, b's observer advances its model over it: its estimate of the
    # 20 N surge disturbance stays within 5 N of the uninterrupted controller's (1.7 N measured);
    # an observer that met the gap as an innovation swung it by 20.6 N (100 % of d_X)
    from auvtrack.plants import RK4Plant

    d = np.array([20.0, -15.0, 10.0, 0.0, 0.0, 5.0])

    def cruise(gap):
        ctl = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), T=0.1)
        ctl.add_waypoint((200.0, 0.0, 20.0), 1.0)
        plant = RK4Plant(paper_auv, 0.1)
        eta, nu, tau = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6), np.zeros(6)
        estimates = []
        for k in range(800):
            if k not in gap:
                tau = ctl.step(0.1 * k, eta, nu)
            eta, nu = plant.step(eta, nu, tau, d)
            estimates.append(ctl.disturbance_estimate)
        return ctl, np.array(estimates)

    a, dhat_a = cruise(())
    b, dhat_b = cruise(range(400, 405))
    assert b.missed_steps == 5
    assert abs(dhat_a[-1, 0] - d[0]) < 1.0                       # the estimate had converged to d_X
    assert np.abs(dhat_b[405:, 0] - dhat_a[405:, 0]).max() < 5.0


def test_a_pause_advances_the_reference_and_reset_starts_the_time_base_afresh(paper_auv):
    ctl, eta, nu = _loop(paper_auv)
    for k in range(20):
        ctl.step(0.1 * k, eta, nu)
    ctl.step(5.0, eta, nu)                     # 3.1 s after the last call: 30 missed steps taken up
    assert ctl.missed_steps == 30 and ctl.reference.k == 51
    with pytest.raises(ConfigurationError):
        ctl.step(5.05, eta, nu)                # off the rate
    ctl.reset()
    assert np.all(np.isfinite(ctl.step(5.05, eta, nu)))   # after reset(): any t starts the time base
    assert np.all(np.isfinite(ctl.step(5.15, eta, nu)))
    assert ctl.reference.k == 53               # the reference kept its progress


def test_a_float32_time_too_coarse_for_the_rate_is_named(paper_auv):
    ctl, eta, nu = _loop(paper_auv)
    with pytest.raises(ConfigurationError, match=r"is a float32, whose resolution there is 0.0625 s, too coarse"):
        ctl.step(np.float32(1.0e6), eta, nu)   # float32 spacing at 1e6 s: 2**-4 s
    assert np.all(np.isfinite(ctl.step(np.float32(1.5), eta, nu)))   # fine where float32 is fine


@pytest.mark.parametrize("bad", [0.0, 0.5, -0.1, True, math.nan])
def test_the_timing_tolerance_is_checked(paper_auv, bad):
    with pytest.raises(ConfigurationError, match=r"timing_tolerance = .*allowed: a number in \(0, 0.5\)"):
        RealtimeController(paper_auv, start=(0.0, 0.0, 20.0), timing_tolerance=bad)


# ---------------------------------------------------------------------------------------------
# Heading continuity when a way-point arrives at rest: a turn on the spot, not a step of psi_d.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("new_point, turn", [((40.0, 40.0, 0.0), math.pi / 2),     # a 90 deg new leg
                                             ((0.0, 5.0, 0.0), math.pi - math.atan2(5.0, 40.0)),  # a reversal
                                             ((80.0, 0.0, 0.0), 0.0)])             # straight on: no turn
def test_a_waypoint_arriving_at_rest_turns_on_the_spot(new_point, turn):
    # psi_d stepped by 1.571 rad (90 deg) and 2.897 rad (reversal) in one sample before
    ref = OnlineReference(0.1, (0.0, 0.0, 0.0), turn_rate=0.1)
    ref.add_waypoint((40.0, 0.0, 0.0), 1.0)
    rows = []
    for _ in range(1500):                      # fly to rest at (40, 0, 0) and wait there
        e, r = ref.window()
        ref.advance()
        rows.append((e[0].copy(), r[0].copy()))
    assert ref.at_rest
    ref.add_waypoint(new_point, 1.0)
    after = 0
    for _ in range(3000):
        e, r = ref.window()
        ref.advance()
        rows.append((e[0].copy(), r[0].copy()))
        after += ref.at_rest
        if after > 2:
            break
    eta = np.array([a for a, _ in rows])
    rate = np.array([b for _, b in rows])
    assert ref.at_rest
    np.testing.assert_allclose(eta[-1, :3], new_point, rtol=0, atol=1e-9)
    assert np.abs(np.diff(eta[:, 5])).max() < 0.02        # <= turn_rate T (0.01 rad) and the path's own
    assert np.abs(np.diff(rate[:, 5])).max() < 0.01       # the yaw rate continuous too
    on_spot = np.all(np.abs(eta[1500:, :3] - (40.0, 0.0, 0.0)) < 1e-9, axis=1) & (np.abs(rate[1500:, 5]) > 0)
    if turn:
        assert np.abs(rate[1500:][on_spot, 5]).max() <= 0.1 * (1 + 1e-9)
        # the heading turned on the spot by the angle between the two legs
        k_go = 1500 + np.flatnonzero(on_spot)[-1] + 1
        assert abs(abs(eta[k_go, 5] - eta[1499, 5]) - turn) < 1e-6
    else:
        assert not on_spot.any()


# ---------------------------------------------------------------------------------------------
# The offline speed profile never exceeds the requested speed (it peaked at 63 m/s for 30 m/s over
# 10 km: the braking distance of the request exceeded the leg, and the stop began while the filter
# still accelerated hard).
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("length, speed", [(10_000.0, 30.0), (10_000.0, 40.0), (10_000.0, 15.0), (2_000.0, 15.0),
                                           (500.0, 50.0), (10_000.0, 11.0)])
def test_the_speed_profile_never_exceeds_the_request(length, speed):
    from auvtrack.planning.reference import mission_reference

    ref = mission_reference(np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]]), np.array([0.0, speed]), T=0.1)
    v = ref.eta_dot[:, 0]
    assert v.max() <= speed * (1 + 1e-9)
    assert v.min() >= -1e-12
    assert ref.eta[-1, 0] == pytest.approx(length, abs=1e-6) and v[-1] == 0.0


# ---------------------------------------------------------------------------------------------
# Sharp turns: a turn sharper than max_turn_angle (default 120 deg) is a stop, a turn on the spot and
# a start from rest.  Through such a corner at speed the quintic path loops round in a tight curve:
# 175-178 deg at 0.5-1.5 m/s asked 8-59 rad/s of yaw rate (tau = NaN in the loop), 180 deg stepped
# psi_d by pi and flipped the velocity in one sample; offline, 170-180 deg gave one-sample psi_d steps
# of 1.0-3.14 rad.  The independent facts: the turn on the spot holds the position and its rate is
# the rest-to-rest quintic's peak 15 |dpsi| / (8 T_turn) = turn_rate; a path of straight legs with
# turns of at most 120 deg between 50 m legs at <= 1.5 m/s asks at most ~0.5 rad/s.
# ---------------------------------------------------------------------------------------------


def corner_mission(angle_deg, speed, dz=2.0):
    """50 m legs, turning by ``angle_deg`` at way-points 1 and 2."""
    a = math.radians(angle_deg)
    W = np.array([[0.0, 0.0, 10.0], [50.0, 0.0, 10.0], [50.0 + 50.0 * math.cos(a), 50.0 * math.sin(a), 10.0 + dz],
                  [100.0 + 50.0 * math.cos(a), 50.0 * math.sin(a) + 10.0, 10.0]])
    return W, np.array([0.0, speed, speed, 0.0])


def short_leg_turn(leg, angle_deg):
    """A leg of ``leg`` m, a turn of ``angle_deg`` at way-point 1, then two legs straight on."""
    d = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)), 0.0])
    corner = np.array([leg, 0.0, 20.0])
    return np.array([[0.0, 0.0, 20.0], corner, corner + leg * d, corner + 2.0 * leg * d])


@pytest.mark.parametrize("leg, angle, speed", [(10.0, 119.0, 2.0), (10.0, 90.0, 1.5), (50.0, 119.0, 2.0),
                                               (20.0, 60.0, 3.0)])
@pytest.mark.parametrize("cap", [1.0, 0.5, 0.25])
def test_the_reference_slows_down_for_turns_it_would_take_too_fast(leg, angle, speed, cap):
    # without a cap the yaw rate of psi_d is speed x curvature (1.66 rad/s for 119 deg between
    # 10 m legs at 2 m/s); with max_cruise_turn_rate the speed drops at the corner until the
    # path's direction turns at the cap (the speed filter's lag: within 5 %), and the path is
    # the same
    from auvtrack.planning.reference import mission_reference

    W = short_leg_turn(leg, angle)
    u = [0.0, speed, speed, 0.0]
    free = mission_reference(W, u, T=0.1)
    capped = mission_reference(W, u, T=0.1, max_cruise_turn_rate=cap)
    free_rate = np.abs(free.eta_dot[:, 3:]).max()
    capped_rate = np.abs(capped.eta_dot[:, 3:]).max()
    assert capped_rate <= 1.05 * cap
    assert capped_rate <= free_rate + 1e-12
    if free_rate > 1.1 * cap:                       # it had to slow down: it takes longer
        assert capped.duration > free.duration
    np.testing.assert_allclose(capped.eta[-1, :3], W[-1], atol=1e-9)   # and ends at rest where it should
    assert np.all(np.linalg.norm(capped.eta_dot[:, :3], axis=1) <= speed + 1e-9)


def test_without_a_cruise_cap_the_reference_is_the_same_bit_for_bit():
    from auvtrack.planning.reference import TABLE_I, mission_reference

    a = mission_reference(TABLE_I[:, :3], TABLE_I[:, 3])
    b = mission_reference(TABLE_I[:, :3], TABLE_I[:, 3], max_cruise_turn_rate=None)
    for name in ("t", "eta", "eta_dot", "eta_ddot"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_the_online_reference_caps_the_corners_as_the_batch_one():
    # all way-points known at the start: the same reference (1e-9); way-points arriving while the
    # vehicle moves: caps recomputed as the path changes, the reference still continuous and capped
    from auvtrack.planning.reference import mission_reference

    W = np.vstack([short_leg_turn(10.0, 119.0), [[35.0, 22.0, 20.0]]])
    u = [0.0, 2.0, 2.0, 1.5, 0.0]
    batch = mission_reference(W, u, T=0.1, max_cruise_turn_rate=0.5)
    ref = OnlineReference(0.1, W[0], start_heading=float(batch.eta[0, 5]), max_cruise_turn_rate=0.5)
    for p, v in zip(W[1:], u[1:]):
        ref.add_waypoint(p, v)
    eta, rate = np.empty((batch.n_samples, 6)), np.empty((batch.n_samples, 6))
    for k in range(batch.n_samples):
        e, r = ref.window()
        eta[k], rate[k] = e[0], r[0]
        ref.advance()
    np.testing.assert_allclose(eta, batch.eta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rate, batch.eta_dot, rtol=0, atol=1e-9)

    late = OnlineReference(0.1, W[0], start_heading=float(batch.eta[0, 5]), max_cruise_turn_rate=0.5)
    late.add_waypoint(W[1], u[1])
    rows, nxt = [], 2
    for k in range(3000):
        if nxt < len(W) and k == 60 * (nxt - 1):
            late.add_waypoint(W[nxt], u[nxt])
            nxt += 1
        e, r = late.window()
        rows.append(np.concatenate([e[0], r[0]]))
        late.advance()
        if late.at_rest and nxt == len(W):
            break
    rows = np.array(rows)
    assert late.at_rest
    assert np.abs(rows[:, 9:]).max() <= 0.5 * 1.05           # angle rates within the cap
    assert np.abs(np.diff(rows[:, 5])).max() < 0.5 * 0.1 * 1.05 + 1e-9   # psi_d never steps


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, True, "fast"])
def test_the_cruise_cap_is_checked(bad):
    from auvtrack.planning.reference import mission_reference

    with pytest.raises(PlanningError, match=r"max_cruise_turn_rate must be a number > 0 \[rad/s\]"):
        mission_reference(short_leg_turn(10.0, 90.0), [0.0, 1.0, 1.0, 0.0], max_cruise_turn_rate=bad)
    with pytest.raises(ConfigurationError, match=r"max_cruise_turn_rate = .*allowed: a number > 0"):
        OnlineReference(0.1, (0.0, 0.0, 0.0), max_cruise_turn_rate=bad)


@pytest.mark.parametrize("angle", [170.0, 175.0, 178.0, 180.0])
@pytest.mark.parametrize("speed", [0.5, 1.0, 1.5])
def test_a_sharp_corner_is_a_stop_and_a_turn_on_the_spot_offline(angle, speed):
    from auvtrack.planning.reference import mission_reference

    W, u = corner_mission(angle, speed)
    ref = mission_reference(W, u, T=0.1)
    assert ref.leg_kinds == ("path", "turn", "path", "turn", "path")
    # psi_d and theta_d never step: one sample moves them by at most turn_rate T on the spot, and
    # the paths between the corners are straight-ish legs
    assert np.abs(np.diff(ref.eta[:, 3:], axis=0)).max() <= 0.1 * 0.1 * (1 + 1e-9)
    assert np.abs(ref.eta_dot[:, 5]).max() <= 0.1 * (1 + 1e-9)
    for k in (1, 3):   # the turn legs: position held at the corner, no velocity, peak rate turn_rate
        on = (ref.t >= ref.leg_times[k]) & (ref.t < ref.leg_times[k + 1])
        corner = W[1] if k == 1 else W[2]
        np.testing.assert_allclose(ref.eta[on, :3], np.broadcast_to(corner, (on.sum(), 3)), rtol=0, atol=1e-9)
        assert np.abs(ref.eta_dot[on, :3]).max() == 0.0
        assert np.abs(ref.eta_dot[on, 3:]).max() == pytest.approx(0.1, rel=1e-3)
    np.testing.assert_allclose(ref.eta[-1, :3], W[-1], rtol=0, atol=1e-6)


def test_turns_up_to_the_limit_are_flown_at_speed_and_the_limit_is_a_setting():
    from auvtrack.planning.reference import mission_reference

    W, u = corner_mission(119.0, 1.0)
    assert mission_reference(W, u).leg_kinds == ("path",)
    assert mission_reference(W, u, max_turn_angle=math.radians(100.0)).leg_kinds == ("path", "turn", "path",
                                                                                    "turn", "path")
    W, u = corner_mission(180.0, 1.0)
    assert mission_reference(W, u, max_turn_angle=math.pi).leg_kinds == ("path",)   # pi: never a stop
    for bad in (0.0, -1.0, 4.0, math.nan, "sharp"):
        with pytest.raises(PlanningError, match=r"max_turn_angle must (lie in \(0, pi\]|be a finite number)"):
            mission_reference(W, u, max_turn_angle=bad)
        with pytest.raises(ConfigurationError, match="max_turn_angle"):
            OnlineReference(0.1, W[0], max_turn_angle=bad)


@pytest.mark.parametrize("angle, speed", [(135.0, 0.5), (175.0, 1.5), (180.0, 1.0)])
def test_the_online_reference_turns_at_a_sharp_corner_as_the_batch_one(angle, speed):
    import sys

    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from test_online_reference import assert_equal_to_batch, streamed

    from auvtrack.planning.reference import mission_reference, plan_mission

    W, u = corner_mission(angle, speed)
    heading = plan_mission(W, u).legs[0].heading_start
    batch = mission_reference(W, u, T=0.1, start_heading=heading)
    ref = OnlineReference(0.1, W[0], start_heading=heading)
    for p, v in zip(W[1:], u[1:]):
        ref.add_waypoint(p, v)
    eta, rate = streamed(ref, batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)


def fly_online(vehicle, W, u, arrive_every=200, max_steps=6000):
    """The real-time controller on the continuous plant; way-point i + 1 arrives at step
    ``arrive_every`` * i (while the vehicle moves).  Returns (controller, worst position error
    [m], largest |tau|, final eta)."""
    from auvtrack.plants import RK4Plant

    ctl = RealtimeController(vehicle, start=W[0], T=0.1, start_heading=0.0)
    ctl.add_waypoint(W[1], u[1])
    plant = RK4Plant(vehicle, 0.1)
    eta, nu = np.array([*W[0], 0.0, 0.0, 0.0]), np.zeros(6)
    worst, tau_max, nxt = 0.0, 0.0, 2
    for k in range(max_steps):
        if nxt < len(W) and k == arrive_every * (nxt - 1):
            ctl.add_waypoint(W[nxt], u[nxt])
            nxt += 1
        tau = ctl.step(k * 0.1, eta, nu)
        eta, nu = plant.step(eta, nu, tau)
        worst = max(worst, float(np.linalg.norm(eta[:3] - ctl.last_reference[0][:3])))
        tau_max = max(tau_max, float(np.abs(tau).max()))
        if ctl.reference.at_rest and nxt == len(W):
            break
    return ctl, worst, tau_max, eta


@pytest.mark.parametrize("angle", [175.0, 178.0, 180.0])
@pytest.mark.parametrize("speed", [0.5, 1.5])
def test_the_realtime_controller_takes_a_sharp_turn_on_a_continuous_vehicle(paper_auv, angle, speed):
    # way-points arrive one by one while the vehicle moves; tau stays finite and bounded, and the
    # corners add no tracking error to that of one straight leg at the same speed (the
    # controller's own lag, 0.09 s x u here)
    W, u = corner_mission(angle, speed)
    ctl, worst, tau_max, eta = fly_online(paper_auv, W, u)
    assert ctl.reference.at_rest
    straight = np.array([W[0], W[0] + (50.0, 0.0, 0.0)])
    _, baseline, tau_straight, _ = fly_online(paper_auv, straight, np.array([0.0, speed]))
    assert worst <= 1.02 * baseline and tau_max < 5.0 * tau_straight
    np.testing.assert_allclose(eta[:3], W[-1], atol=0.05)


# ---------------------------------------------------------------------------------------------
# Near-vertical legs and steep paths (max_pitch, default 60 deg).  A leg of dx = 1 mm over dz = 100 m
# was a 3D path that met the Euler-angle singularity at 152 s; a 60 deg dive between level 50 m
# legs gave a path pitch near 90 deg.  The facts: the pitch of a leg is atan2(|dz|, |dxy|); a
# vertical maneuver moves x, y, z on one rest-to-rest quintic (peak rate 15 d / (8 T_z)).
# ---------------------------------------------------------------------------------------------


def dive_mission(angle_deg=60.0, leg=50.0):
    a = math.radians(angle_deg)
    W = np.array([[0.0, 0.0, 10.0], [leg, 0.0, 10.0], [leg + leg * math.cos(a), 5.0, 10.0 + leg * math.sin(a)],
                  [2 * leg + leg * math.cos(a), 5.0, 10.0 + leg * math.sin(a)]])
    return W, np.array([0.0, 1.0, 1.0, 0.0])


@pytest.mark.parametrize("dx", [1e-3, 1.0, 20.0])
def test_a_leg_steeper_than_max_pitch_is_a_vertical_maneuver(dx):
    from auvtrack.planning.reference import mission_reference

    W = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [50.0 + dx, 0.0, 100.0], [100.0, 0.0, 100.0]])
    ref = mission_reference(W, [0.0, 1.0, 1.0, 0.0], T=0.1)
    assert ref.leg_kinds == ("path", "vertical", "path")
    assert np.abs(ref.eta[:, 4]).max() < math.radians(60.0)        # never near the singularity
    on = (ref.t >= ref.leg_times[1]) & (ref.t <= ref.leg_times[2])
    T_z = 15.0 * 100.0 / (8.0 * 0.4)                                # eq. (9) with w_max = 0.4 m/s
    assert ref.leg_times[2] - ref.leg_times[1] == pytest.approx(T_z, rel=1e-12)
    # x on the same quintic as z: x - x1 = dx (z - z1) / dz, its peak rate 15 dx / (8 T_z)
    np.testing.assert_allclose(ref.eta[on, 0] - 50.0, dx * ref.eta[on, 2] / 100.0, rtol=0, atol=1e-9)
    assert np.abs(ref.eta_dot[on, 0]).max() == pytest.approx(15.0 * dx / (8.0 * T_z), rel=1e-3)
    np.testing.assert_allclose(ref.eta[-1, :3], W[-1], atol=1e-6)


def test_a_path_steeper_than_max_pitch_anywhere_is_refused_naming_its_waypoints():
    from auvtrack.planning.reference import mission_reference

    W, u = dive_mission()            # every leg at most 60 deg; the path between them much steeper
    with pytest.raises(PlanningError, match=r"reaches a pitch of -\d+\.\d deg between way-points 1 and 2, steeper "
                                            r"than max_pitch = 60\.0 deg"):
        mission_reference(W, u)
    ref = mission_reference(W, u, max_pitch=math.radians(85.0))        # a setting
    assert math.radians(60.0) < np.abs(ref.eta[:, 4]).max() <= math.radians(85.0)
    for bad in (0.0, math.pi / 2, -0.1, math.inf):
        with pytest.raises(PlanningError, match="max_pitch must"):
            mission_reference(W, u, max_pitch=bad)
        with pytest.raises(ConfigurationError, match="max_pitch"):
            OnlineReference(0.1, W[0], max_pitch=bad)


@pytest.mark.parametrize("before", [50, 450])   # cruising, braking (a late replan)
def test_the_online_reference_refuses_a_waypoint_that_makes_the_path_too_steep_and_changes_nothing(before):
    W, u = dive_mission()
    ref, twin = (OnlineReference(0.1, W[0], start_heading=0.0) for _ in range(2))
    for r in (ref, twin):
        r.add_waypoint(W[1], 1.0)
        for _ in range(before):
            r.window()
            r.advance()
    with pytest.raises(PlanningError, match="reaches a pitch of .* between way-points 1 and 2"):
        ref.add_waypoint(W[2], 1.0)   # the 60 deg dive: the provisional path through it is too steep
    assert ref.n_waypoints == 2
    for _ in range(1000):      # the reference goes on exactly as one that never saw the way-point
        a, b = ref.window(), twin.window()
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        ref.advance()
        twin.advance()
    ref.add_waypoint(W[1] + (60.0, 0.0, 10.0), 1.0)      # a gentler continuation is taken
    assert ref.n_waypoints == 3


def test_at_rest_the_same_dive_is_a_straight_leg_after_a_turn_on_the_spot():
    # from rest the late-way-point window starts with p' = p'' = 0: the path to the dive's end is
    # the straight leg (59.5 deg), flown after pitching down on the spot; never steeper
    W, _ = dive_mission()
    ref = OnlineReference(0.1, W[0], start_heading=0.0)
    ref.add_waypoint(W[1], 1.0)
    for _ in range(900):
        ref.window()
        ref.advance()
    assert ref.at_rest
    ref.add_waypoint(W[2], 1.0)
    pitch = []
    for _ in range(3000):
        e, _ = ref.window()
        ref.advance()
        pitch.append(e[0, 4])
    leg = math.atan2(W[2, 2] - W[1, 2], math.hypot(*(W[2, :2] - W[1, :2])))
    assert ref.at_rest and min(pitch) == pytest.approx(-leg, abs=1e-6)
    assert np.abs(np.diff(pitch)).max() <= 0.1 * 0.1 * (1 + 1e-9)    # turned on the spot at turn_rate


def test_the_online_reference_flies_a_steep_leg_as_the_batch_one():
    import sys

    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from test_online_reference import assert_equal_to_batch, streamed

    from auvtrack.planning.reference import mission_reference

    W = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [50.001, 0.0, 100.0], [100.0, 20.0, 100.0]])
    u = np.array([0.0, 1.0, 1.0, 0.0])
    batch = mission_reference(W, u, T=0.1)
    ref = OnlineReference(0.1, W[0])
    for p, v in zip(W[1:], u[1:]):
        ref.add_waypoint(p, v)
    eta, rate = streamed(ref, batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)


def test_large_attitude_errors_are_reported_as_tracking_lost(paper_auv):
    # an initial yaw error of 3 rad (the vehicle faces backwards): the run stays finite, the loop
    # turns it round, and the run is not fine; 0.5 rad is an ordinary transient
    sys_path = __file__.rsplit("/", 1)[0]
    import sys

    sys.path.insert(0, sys_path)
    from conftest import hold_reference

    from auvtrack.io.results import compare_metrics
    from auvtrack.sim.engine import TRACKING_ANGLE_LIMIT, simulate

    for yaw, lost in ((3.0, True), (0.5, False)):
        res = simulate(hold_reference(duration=60.0), paper_auv, eta0=[0.0, 0.0, 10.0, 0.0, 0.0, yaw])
        m = res.metrics()
        assert not m["diverged"]
        assert m["max_orientation_error_rad"][2] == pytest.approx(yaw, abs=1e-9)
        assert m["tracking_lost"] is lost and res.tracking_lost is lost and (yaw > TRACKING_ANGLE_LIMIT) is lost
        assert m["tracking_lost_at_s"] == (0.0 if lost else None)     # the initial yaw error is beyond the limit
        last = compare_metrics({"run": res}).splitlines()[-1]
        assert last.startswith("tracking lost") and last.endswith("yes, at 0 s" if lost else "no")


# ---------------------------------------------------------------------------------------------
# Uneven legs (Theta = k gives every leg the same parameter span).  The numbers: 1000 m then a
# final 0.01 m leg goes 132 m past the last way-point; a 0.01 m leg at a 90 deg corner of 1000 m legs
# leaves the polyline by 221-293 m.  Independent references: the distance from the polyline
# (computed here), SciPy's quintic interpolating spline over the same knots.
# ---------------------------------------------------------------------------------------------

UNEVEN_END = np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.0, 0.01, 0.0]])
UNEVEN_CORNER = np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.01, 0.0, 0.0], [1000.01, 1000.0, 0.0]])


def distance_from_polyline(path, W, per=400):
    theta = np.linspace(0.0, path.theta_end, per * (len(W) - 1) + 1)
    x = path.evaluate(theta)
    d = np.full(len(x), np.inf)
    for a, b in zip(W[:-1], W[1:]):
        t = np.clip(((x - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(x - (a + t[:, None] * (b - a)), axis=1))
    return d.max()


@pytest.mark.parametrize("W, strays, names", [(UNEVEN_END, 132.0, "1 and 2"), (UNEVEN_CORNER, 293.0, "1 and 2")])
def test_a_path_that_strays_from_uneven_legs_warns_naming_the_waypoints(W, strays, names):
    from auvtrack.errors import PlanningWarning
    from auvtrack.planning.online import plan_path
    from auvtrack.planning.reference import mission_reference

    assert distance_from_polyline(plan_path(W), W) == pytest.approx(strays, rel=0.01)   # the figures
    with pytest.warns(PlanningWarning, match=rf"between way-points {names} strays {strays:.0f} m"):
        mission_reference(W, np.r_[0.0, np.ones(len(W) - 2), 0.0], max_turn_angle=math.pi)
    ref = OnlineReference(0.1, W[0], max_turn_angle=math.pi)
    with pytest.warns(PlanningWarning, match="strays"):
        for p in W[1:]:
            ref.add_waypoint(p, 1.0)


def test_even_missions_do_not_warn():
    import warnings

    from auvtrack.planning.reference import TABLE_I, mission_reference

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mission_reference(TABLE_I[:, :3], TABLE_I[:, 3])
        rng = np.random.default_rng(3)
        for _ in range(20):   # legs of 30-50 m, turns up to about 70 deg
            steps = np.column_stack([rng.uniform(30, 50, 9), rng.uniform(-20, 20, 9), rng.uniform(-8, 8, 9)])
            W = np.vstack([[0.0, 0.0, 10.0], np.cumsum(steps, axis=0) + [0.0, 0.0, 10.0]])
            mission_reference(W, np.r_[0.0, np.ones(8), 0.0])


@pytest.mark.parametrize("parameterisation, alpha", [("centripetal", 0.5), ("chord", 1.0)])
@pytest.mark.parametrize("W", [np.array([[0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [50.0, 30.0, 5.0], [55.0, 31.0, 5.0]]),
                               UNEVEN_END])
def test_a_window_spaced_by_chord_length_is_scipys_quintic_spline_over_those_knots(W, parameterisation, alpha):
    from scipy.interpolate import make_interp_spline

    from auvtrack.planning.online import plan_path

    path = plan_path(W, parameterisation=parameterisation)
    c = np.linalg.norm(np.diff(W, axis=0), axis=1) ** alpha
    knots = np.r_[0.0, np.cumsum(c)]
    zero = np.zeros(3)
    spline = make_interp_spline(knots, W, k=5, bc_type=([(1, zero), (2, zero)], [(1, zero), (2, zero)]))
    theta = np.linspace(0.0, path.theta_end, 301)
    seg = np.minimum(theta.astype(int), len(c) - 1)
    lam = knots[seg] + (theta - seg) * c[seg]          # way-point k at Theta = k, each leg mapped linearly
    scale = np.abs(spline(lam)).max()
    np.testing.assert_allclose(path.evaluate(theta), spline(lam), rtol=0, atol=1e-9 * max(scale, 1.0))


def test_centripetal_paths_are_geometrically_c2_and_stray_less_on_uneven_missions():
    from auvtrack.planning.online import plan_path

    rng = np.random.default_rng(1)
    ratios = {"uniform": [], "centripetal": []}
    for _ in range(30):
        n = 8
        L = 10 ** rng.uniform(-1, 3, n)
        ang = rng.uniform(-2.0, 2.0, n).cumsum()
        W = np.vstack([[0.0, 0.0, 0.0], np.cumsum(np.column_stack([L * np.cos(ang), L * np.sin(ang),
                                                                   rng.uniform(-0.1, 0.1, n) * L]), axis=0)])
        for name in ratios:
            path = plan_path(W, parameterisation=name)
            ratios[name].append(distance_from_polyline(path, W, per=100) / L.max())
            if name == "centripetal":   # point, tangent and curvature continuous at every break, at rest at the end
                np.testing.assert_allclose(path.evaluate(np.arange(n + 1.0)), W, rtol=0, atol=1e-9 * L.max())
                for k in range(1, n):
                    d1l, d1r = path.evaluate(k - 1e-12, 1), path.evaluate(float(k), 1)
                    d2l, d2r = path.evaluate(k - 1e-12, 2), path.evaluate(float(k), 2)
                    tl, tr = d1l / np.linalg.norm(d1l), d1r / np.linalg.norm(d1r)
                    np.testing.assert_allclose(tl, tr, atol=1e-7)
                    kl = (d2l - (d2l @ tl) * tl) / (d1l @ d1l)
                    kr = (d2r - (d2r @ tr) * tr) / (d1r @ d1r)
                    np.testing.assert_allclose(kl, kr, rtol=1e-5, atol=1e-7 * np.abs(kl).max())
                np.testing.assert_allclose(path.evaluate(path.theta_end, 1), 0.0, atol=1e-9 * L.max())
    assert np.median(ratios["centripetal"]) < 0.6 * np.median(ratios["uniform"])


def test_the_online_reference_with_centripetal_spacing_equals_the_batch_one():
    import sys

    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from test_online_reference import assert_equal_to_batch, random_mission, streamed

    from auvtrack.planning.reference import mission_reference, plan_mission

    W, u = random_mission(4)
    kw = dict(parameterisation="centripetal")
    heading = plan_mission(W, u, **kw).legs[0].heading_start
    batch = mission_reference(W, u, T=0.1, start_heading=heading, **kw)
    ref = OnlineReference(0.1, W[0], start_heading=heading, **kw)
    for p, v in zip(W[1:], u[1:]):
        ref.add_waypoint(p, v)
    eta, rate = streamed(ref, batch.n_samples)
    assert_equal_to_batch(eta, rate, batch)


def _largest_stray(W, parameterisation):
    """The path's largest distance from the way-points' polyline [m], on 20,000 samples, by NumPy."""
    from auvtrack.planning import plan_path

    path = plan_path(W, parameterisation=parameterisation)
    P = path.evaluate(np.linspace(path.theta_start, path.theta_end, 20_001))
    d = np.full(len(P), np.inf)
    for a, b in zip(W[:-1], W[1:]):            # distance to each leg, the nearest point clipped to it
        ab = b - a
        t = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(P - (a + t[:, None] * ab), axis=1))
    return d.max()


def test_the_path_command_warns_and_takes_the_parameterisation(main, tmp_path, capsys):
    import re

    src = tmp_path / "w.csv"
    src.write_text("x,y,z\n0,0,0\n1000,0,0\n1000,0.01,0\n")
    W = np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.0, 0.01, 0.0]])
    for parameterisation in ("uniform", "centripetal"):
        assert main(["path", str(src), "--out", str(tmp_path / "p.csv"), "--parameterisation", parameterisation]) == 0
        err = capsys.readouterr().err
        assert "auvtrack path: warning: the path between way-points " in err
        printed = float(re.search(r"strays ([0-9.e+]+) m", err).group(1))
        # the check's 64 samples per segment against a dense sampling: the same distance to 1 %
        # (132 m with the paper's spacing, 58 m centripetal; docs/planning.md)
        assert printed == pytest.approx(_largest_stray(W, parameterisation), rel=0.01)


# ---------------------------------------------------------------------------------------------
# Property tests over random online missions: way-points of random legs, turns (sharp ones
# included) and speeds (stops included), some known at the start, the others arriving at random
# samples while the reference cruises, brakes or rests.  Whatever the mission: the time law never
# runs backwards, psi_d and its rate never step, the controller's tau is finite, and the
# reference ends at rest exactly at the last way-point taken.
# ---------------------------------------------------------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def online_missions(draw):
    n = draw(st.integers(2, 5))
    # adjacent legs within a factor 2 (docs/planning.md, limits: on more uneven legs the uniform
    # path may kink, 0.7 rad of heading in one sample for legs of 40, 20 and 70 m)
    legs = draw(st.lists(st.tuples(st.floats(30.0, 60.0), st.floats(-math.pi, math.pi), st.floats(-4.0, 4.0)),
                         min_size=n, max_size=n))
    speeds = draw(st.lists(st.sampled_from([0.0, 0.4, 0.8, 1.2, 1.5]), min_size=n, max_size=n))
    known = draw(st.integers(1, n))
    arrivals = sorted(draw(st.lists(st.integers(0, 1500), min_size=n - known, max_size=n - known)))
    points, p, heading = [], np.array([0.0, 0.0, 20.0]), 0.0
    for length, turn, dz in legs:
        heading += turn
        p = p + [length * math.cos(heading), length * math.sin(heading), dz]
        points.append(p)
    speeds[-1] = speeds[-1] or 1.0
    return points, speeds, known, arrivals


def fly_online_mission(vehicle, points, speeds, known, arrivals, steps=8000):
    """The real-time controller with its defaults (the sampling-consistent law, PD + GESO) on the
    continuous (RK4) plant, the case where tau went NaN; returns rows of (eta_d, eta_d rate, progress,
    position error), the taus, the way-points taken and whether it came to rest."""
    import warnings

    from auvtrack.errors import PlanningWarning
    from auvtrack.plants import RK4Plant

    ctl = RealtimeController(vehicle, start=(0.0, 0.0, 20.0), T=0.1)
    plant = RK4Plant(vehicle, 0.1)
    eta, nu = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0]), np.zeros(6)
    taken, queue = [], list(zip(points, speeds))
    due = [0] * known + list(arrivals)
    rows, taus = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlanningWarning)
        for k in range(steps):
            while queue and due[len(points) - len(queue)] <= k:
                p, v = queue.pop(0)
                try:
                    ctl.add_waypoint(p, v)
                    taken.append(p)
                except PlanningError:
                    pass   # refused (too steep a path, or never moving): the reference is unchanged
            tau = ctl.step(k * 0.1, eta, nu)
            taus.append(tau)
            e, r = ctl.last_reference[0], ctl.last_reference[1]
            rows.append((e.copy(), r.copy(), ctl.reference.progress, float(np.linalg.norm(eta[:3] - e[:3]))))
            eta, nu = plant.step(eta, nu, tau)
            if not queue and ctl.reference.at_rest:
                break
    return rows, np.array(taus), taken, ctl.reference.at_rest


@pytest.mark.slow
@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(online_missions())
def test_random_online_missions_keep_the_reference_continuous_and_end_at_rest(paper_auv, mission):
    points, speeds, known, arrivals = mission
    rows, taus, taken, at_rest = fly_online_mission(paper_auv, points, speeds, known, arrivals)
    eta = np.array([r[0] for r in rows])
    rate = np.array([r[1] for r in rows])
    progress = np.array([r[2] for r in rows])
    assert np.all(np.isfinite(taus))
    assert max(r[3] for r in rows) < 0.5                           # and the vehicle follows it
    assert np.all(np.diff(progress) >= 0.0)                       # the time law never runs backwards
    dpsi = np.abs(np.diff(eta[:, 5]))
    assert dpsi.max() < 0.3                                        # psi_d never steps (pi or 2 pi jumps)
    assert np.abs(np.diff(rate[:, 5])).max() < 0.3                 # nor does its rate
    assert np.abs(np.diff(eta[:, :3], axis=0)).max() <= 1.5 * 0.1 * (1 + 1e-9)   # |v| <= 1.5 m/s
    if taken:
        assert at_rest
        np.testing.assert_allclose(eta[-1, :3], taken[-1], rtol=0, atol=1e-6)


def test_a_waypoint_arriving_during_the_start_turn_turns_on_to_the_new_path_direction():
    # found by the property test above: the second way-point arrived 0.5 s into the turn on the
    # spot toward the first leg; the window through both changed the path's start direction by
    # 0.4 rad, and psi_d stepped by that at the end of the turn.  Now a second turn on the spot
    # follows the first, from rest to rest, and the law starts after it.
    ref = OnlineReference(0.1, (0.0, 0.0, 20.0))
    ref.add_waypoint((18.83514514, -23.35031708, 24.0), 1.5)
    psi, rate = [], []
    for k in range(2000):
        if k == 5:
            ref.add_waypoint((48.00993069, -32.01540595, 20.10483323), 1.0)
        e, r = ref.window()
        ref.advance()
        psi.append(e[0, 5])
        rate.append(r[0, 5])
    assert ref.at_rest
    assert np.abs(np.diff(psi)).max() <= 0.1 * 0.1 * (1 + 1e-9)      # at most turn_rate T a sample
    assert np.abs(np.diff(rate)).max() < 0.01
