"""The embeddable controller: online reference, way-points during the mission, same step as the simulator."""

import numpy as np
import pytest
from conftest import ArrayReference

from auvtrack.control.realtime import RealtimeController
from auvtrack.errors import ConfigurationError, PlanningError, SimulationError
from auvtrack.planning import plan_path
from auvtrack.plants import EulerPlant
from auvtrack.sim.engine import simulate

WAYPOINTS = [(40.0, 60.0, 20.0), (80.0, 80.0, 20.0), (120.0, 60.0, 20.0), (160.0, 80.0, 25.0)]
START = (0.0, 0.0, 20.0)


def fly(vehicle, arrivals, steps, **kw):
    """Closed loop with the Euler plant (so the paper's law, unless asked otherwise); arrivals: (time, way-point)."""
    kw.setdefault("law", "paper")
    ctl = RealtimeController(vehicle, start=START, T=0.1, **kw)
    plant = EulerPlant(vehicle, 0.1)
    eta, nu = np.array([*START, 0, 0, 0.0]), np.zeros(6)
    pending = list(arrivals)
    log = {"eta": [], "ref": [], "ref_rows": [], "rate_rows": [], "tau": []}
    for k in range(steps):
        t = k * 0.1
        while pending and t >= pending[0][0] - 1e-9:
            ctl.add_waypoint(pending.pop(0)[1])
        etas, rates = ctl.reference.window()
        log["ref_rows"].append(etas[0])
        log["rate_rows"].append(rates[0])
        tau = ctl.step(t, eta, nu)
        log["eta"].append(eta)
        log["ref"].append(ctl.last_reference[0])
        log["tau"].append(tau)
        eta, nu = plant.step(eta, nu, tau)
    return ctl, {k: np.array(v) for k, v in log.items()}, eta, nu


def test_all_waypoints_known_at_start_follow_the_batch_path(paper_auv):
    ctl, log, eta, nu = fly(paper_auv, [(0.0, w) for w in WAYPOINTS], 3000)
    path = plan_path(np.array([START, *WAYPOINTS]))
    # the reference lies on the planner's path: compare with a dense sampling of it
    dense = path.evaluate(np.linspace(0, path.theta_end, 200_001))
    dist = np.array([np.min(np.linalg.norm(dense - p, axis=1)) for p in log["ref"][::50, :3]])
    assert dist.max() < 5e-3
    # it passes every way-point and stops at the last one, at rest
    for w in WAYPOINTS:
        assert np.min(np.linalg.norm(log["ref"][:, :3] - w, axis=1)) < 0.06
    np.testing.assert_allclose(eta[:3], WAYPOINTS[-1], atol=1e-6)
    assert np.abs(nu).max() < 1e-6 and ctl.reference.at_rest
    # exact model: the tracking error is round-off
    assert np.abs(log["eta"][:, :3] - log["ref"][:, :3]).max() < 1e-5
    # it starts at the vehicle's heading and turns on the spot, at most at the turn rate (0.1 rad/s)
    assert log["ref"][0, 5] == 0.0
    assert np.abs(np.diff(log["ref"][:, 5])).max() <= 0.1 * 0.1 * 1.01
    assert np.abs(log["eta"][:, 5] - log["ref"][:, 5]).max() < 1e-4


def test_waypoints_arriving_while_moving_extend_the_path_without_a_jump(paper_auv):
    arrivals = [(2.0, WAYPOINTS[0]), (30.0, WAYPOINTS[1]), (75.0, WAYPOINTS[2]), (140.0, WAYPOINTS[3])]
    ctl, log, eta, _ = fly(paper_auv, arrivals, 3000)
    ref = log["ref"][:, :3]
    v = np.diff(ref, axis=0) / 0.1
    a = np.diff(ref, 2, axis=0) / 0.01
    assert np.linalg.norm(v, axis=1).max() < 1.01           # never faster than the way-point speed
    assert np.linalg.norm(a, axis=1).max() < 0.3            # smooth: a 1 cm jump would read 1 m/s^2
    np.testing.assert_allclose(eta[:3], WAYPOINTS[-1], atol=1e-6)
    assert np.abs(log["eta"][:, :3] - ref).max() < 1e-5


def test_stops_at_the_last_waypoint_then_resumes(paper_auv):
    arrivals = [(0.0, WAYPOINTS[0]), (150.0, WAYPOINTS[1])]
    ctl, log, eta, nu = fly(paper_auv, arrivals, 2500)
    k_stop = 1400  # about 140 s: stopped at way-point 1, before way-point 2 arrives
    np.testing.assert_allclose(log["ref"][k_stop, :3], WAYPOINTS[0], atol=1e-9)
    np.testing.assert_allclose(log["ref"][k_stop - 10, :3], WAYPOINTS[0], atol=1e-9)
    np.testing.assert_allclose(eta[:3], WAYPOINTS[1], atol=1e-6)


def test_realtime_step_equals_the_simulator(paper_auv):
    # the same compiled step: feeding the simulator the reference the online generator produced
    # gives the same torques
    ctl, log, _, _ = fly(paper_auv, [(0.0, w) for w in WAYPOINTS[:2]], 1200)
    rows, rates = log["ref_rows"], log["rate_rows"]
    ref = ArrayReference(0.1, np.arange(len(rows)) * 0.1, rows, rates, np.zeros_like(rates))
    from auvtrack.control.settings import ObserverSettings

    res = simulate(ref, paper_auv, observer=ObserverSettings(), tail=0.0)
    np.testing.assert_allclose(res.tau[:-2], log["tau"][:len(res.tau) - 2], rtol=1e-9, atol=1e-9)


def test_bad_input(paper_auv):
    ctl = RealtimeController(paper_auv, start=START)
    with pytest.raises(PlanningError, match=r"is 0 m from way-point \d \(a zero-length leg\)"):
        ctl.add_waypoint(START)
    with pytest.raises(PlanningError, match="speed of way-point 1"):
        ctl.add_waypoint((10.0, 0.0, 20.0), speed=-1.0)
    with pytest.raises(PlanningError, match="finite"):
        ctl.add_waypoint((np.nan, 0.0, 20.0))
    with pytest.raises(ConfigurationError, match="6 finite numbers"):
        ctl.step(0.0, [0, 0, 0], np.zeros(6))
    ctl.step(0.0, [*START, 0, 0, 0], np.zeros(6))
    with pytest.raises(ConfigurationError, match="allowed: a multiple of T = 0.1 s"):
        ctl.step(0.35, [*START, 0, 0, 0], np.zeros(6))


def test_pitch_singularity_is_an_error(paper_auv):
    from auvtrack.errors import SingularityError

    ctl = RealtimeController(paper_auv, start=START)
    with pytest.raises(SingularityError, match="theta"):
        ctl.step(0.0, [0, 0, 20, 0, np.pi / 2, 0], np.zeros(6))


def test_the_onboard_default_is_the_sampling_consistent_law(paper_auv):
    # a real vehicle is continuous: the paper's law with its observer diverges there within seconds
    # (NOTES.md, docs/continuous-plant.md), so the embeddable controller must not default to it
    from auvtrack.control.laws.sampled import SampledLawRefined
    from auvtrack.control.settings import default_law

    ctl = RealtimeController(paper_auv, start=START)
    assert ctl.law == "sampled" and isinstance(ctl.ctrl.law, SampledLawRefined)
    assert default_law("rk4") == "sampled" and default_law("euler") == "paper" and default_law(None) == "sampled"


def test_onboard_default_holds_a_continuous_vehicle(paper_auv):
    # fly the RK4 (continuous) plant for 30 s with the defaults and one leg: it tracks;
    # the paper's law on the same plant with its observer eigenvalues diverges (NOTES.md: within ~8 s)
    from auvtrack.plants import RK4Plant

    def run(**kw):
        ctl = RealtimeController(paper_auv, start=START, T=0.1, **kw)
        ctl.add_waypoint((30.0, 10.0, 20.0))
        plant = RK4Plant(paper_auv, 0.1)
        eta, nu = np.array([*START, 0, 0, 0.0]), np.zeros(6)
        worst = 0.0
        for k in range(300):
            if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))) or np.abs(eta[:3]).max() > 1e4:
                return np.inf
            try:
                tau = ctl.step(k * 0.1, eta, nu)
            except SimulationError:              # the measurement left what the controller computes a tau for
                return np.inf
            eta, nu = plant.step(eta, nu, tau)
            worst = max(worst, float(np.linalg.norm(eta[:3] - ctl.last_reference[0][:3])))
        return worst

    assert run() < 0.2                       # tracks (0.09 m here, at the turn onto the leg)
    assert run(law="paper") == np.inf        # diverges (its yaw rate passes max_velocity, 50 rad/s, at 7.4 s)


def _twins(vehicle, **kw):
    """Two controllers on the same way-points, each flying its own Euler plant."""
    pair = []
    for _ in range(2):
        ctl = RealtimeController(vehicle, start=START, T=0.1, law="paper", **kw)
        ctl.add_waypoint((30.0, 10.0, START[2]))
        pair.append([ctl, EulerPlant(vehicle, 0.1), np.array([*START, 0, 0, 0.0]), np.zeros(6)])
    return pair


def _step(twin, t):
    ctl, plant, eta, nu = twin
    tau = ctl.step(t, eta, nu)
    twin[2], twin[3] = plant.step(eta, nu, tau)
    return tau


def test_a_way_point_closer_than_a_millimetre_is_one_rule_everywhere_and_a_refused_one_changes_nothing(paper_auv):
    """1e-10 m from the last way-point: refused by the online reference as by the batch planner and the scenario
    check (MIN_LEG_LENGTH); the controller that refused it flies bit for bit as its twin that never saw it."""
    from auvtrack.io.scenario import find_scenario
    from auvtrack.planning import mission_reference
    from auvtrack.planning._checks import MIN_LEG_LENGTH

    near = (30.0 + 1e-10, 10.0, START[2])
    a, b = _twins(paper_auv)
    with pytest.raises(PlanningError, match=rf"is 1e-10 m from way-point 1 .*allowed: at least {MIN_LEG_LENGTH:g} m"):
        a[0].add_waypoint(near)
    with pytest.raises(PlanningError, match="is 1e-10 m from way-point 1"):
        mission_reference([START, (30.0, 10.0, START[2]), near], [0.0, 1.0, 0.0], T=0.1)
    sc = find_scenario("paper_nominal")
    with pytest.raises(Exception, match=r"mission.waypoints\[2\].*1e-10 m from way-point 1: a zero-length leg"):
        sc.replace({"mission.waypoints": [[*START, 0.0], [30.0, 10.0, START[2], 1.0], [*near, 0.0]]}).build()
    for k in range(400):
        if k == 200:
            for twin in (a, b):
                twin[0].add_waypoint((60.0, 10.0, START[2]))
        np.testing.assert_array_equal(_step(a, 0.1 * k), _step(b, 0.1 * k))
    # 2 mm is a leg: the planner takes it (and warns of the loop its path makes around so short a leg)
    from auvtrack.errors import PlanningWarning
    with pytest.warns(PlanningWarning, match="strays"):
        mission_reference([START, (30.0, 10.0, START[2]), (30.002, 10.0, START[2])], [0.0, 1.0, 0.0], T=0.1)


@pytest.mark.timeout(30)
def test_a_clock_that_jumps_is_refused_at_once_and_reset_starts_afresh(paper_auv):
    """step(1.7e9) after step(0.1), a clock switched to Unix time: not 1.7e10 missed periods replayed one by one
    under the lock, but one line, nothing changed; reset() then takes the new time base."""
    a, b = _twins(paper_auv, max_gap=5.0)
    for k in range(3):
        np.testing.assert_array_equal(_step(a, 0.1 * k), _step(b, 0.1 * k))
    with pytest.raises(ConfigurationError, match=r"1\.7e\+09 s after the last one, more than max_gap = 5 s") as exc:
        a[0].step(1.7e9, a[2], a[3])
    assert exc.value.field == "t" and "\n" not in str(exc.value)
    for k in range(3, 60):                                        # unchanged: the twin never saw the jump
        np.testing.assert_array_equal(_step(a, 0.1 * k), _step(b, 0.1 * k))
    for twin in (a, b):
        twin[0].reset()
    for k in range(60, 90):                                       # a new time base, as after any reset
        np.testing.assert_array_equal(_step(a, 1.7e9 + 0.1 * k), _step(b, 1e3 + 0.1 * k))
    with pytest.raises(ConfigurationError, match="max_gap = 0.05; allowed: a finite time"):
        RealtimeController(paper_auv, start=START, T=0.1, max_gap=0.05)


def _fly_on(twin, k0, steps):
    """Steps k0 .. k0 + steps - 1 of a twin; its positions."""
    out = []
    for k in range(k0, k0 + steps):
        _step(twin, 0.1 * k)
        out.append(twin[2][:3].copy())
    return np.array(out)


def test_a_reference_that_breaks_inside_is_refused_in_one_line_and_reset_rebuilds_it_where_it_stood(paper_auv):
    """Whatever breaks inside the reference (here an injected fault in its evaluation), the step says so in one
    line, every later call is refused the same way (no AttributeError from a half-updated state), and reset()
    rebuilds the reference from its last good point, with the way-points still ahead of it but the one added
    just before the failure: the vehicle then flies on to the last kept way-point and stops there."""
    (twin, _) = _twins(paper_auv)
    ctl = twin[0]
    ctl.add_waypoint((60.0, 10.0, START[2]))
    flown = _fly_on(twin, 0, 150)
    good = ctl.last_reference[0].copy()
    ctl.add_waypoint((60.0, 40.0, START[2]))                      # arrives, then the reference breaks

    def broken(*args):
        raise RuntimeError("injected fault")

    ctl.reference._row = broken
    with pytest.raises(SimulationError, match=r"the reference failed at t = 15\.0 s \(RuntimeError: injected fault\)"
                                              r"; reset\(\) rebuilds it without the 1 way-point") as exc:
        ctl.step(15.0, twin[2], twin[3])
    assert exc.value.field == "reference" and "\n" not in str(exc.value)
    for call in (lambda: ctl.step(15.1, twin[2], twin[3]), lambda: ctl.add_waypoint((90.0, 10.0, START[2]))):
        with pytest.raises(SimulationError, match=r"allowed: reset\(\) first"):
            call()
    ctl.reset()
    assert ctl.dropped_waypoints == [{"index": 3, "point": [60.0, 40.0, START[2]],
                                      "reason": "added since the reference's last good step, before it failed"}]
    etas, _ = ctl.reference.window()
    np.testing.assert_array_equal(etas[0, :3], good[:3])          # it starts where the broken one stood
    flown = np.vstack([flown, _fly_on(twin, 150, 1500)])
    assert np.linalg.norm(flown - (30.0, 10.0, START[2]), axis=1).min() < 0.1    # by way-point 1
    np.testing.assert_allclose(flown[-1], (60.0, 10.0, START[2]), atol=1e-3)     # to rest at way-point 2
    ctl.add_waypoint((60.0, 40.0, START[2]))                      # and it takes way-points again
    flown = _fly_on(twin, 1650, 1500)
    np.testing.assert_allclose(flown[-1], (60.0, 40.0, START[2]), atol=1e-3)


def test_a_rebuilt_reference_that_breaks_again_holds_its_point_after_the_next_reset(paper_auv, monkeypatch):
    """A fault that the rebuilt reference meets again (here every evaluation of a reference with legs fails): the
    second reset leaves every way-point out, and the controller holds the point where the reference stood."""
    from auvtrack.planning.online_reference import OnlineReference

    (twin, _) = _twins(paper_auv)
    ctl = twin[0]
    _fly_on(twin, 0, 100)
    good = ctl.last_reference[0][:3].copy()
    row = OnlineReference._row

    def with_legs_broken(self, *args):
        if self._legs:
            raise RuntimeError("injected fault")
        return row(self, *args)

    monkeypatch.setattr(OnlineReference, "_row", with_legs_broken)
    for _ in ("the first rebuild fails as well", "the second leaves the way-points out"):
        with pytest.raises(SimulationError, match="the reference failed"):
            ctl.step(10.0, twin[2], twin[3])
        ctl.reset()
    assert [d["index"] for d in ctl.dropped_waypoints] == [1]
    assert "every way-point left out" in ctl.dropped_waypoints[0]["reason"]
    flown = _fly_on(twin, 100, 600)                              # a working controller: it holds its point
    np.testing.assert_allclose(flown[-1], good, atol=1e-2)
    assert np.linalg.norm(twin[3]) < 1e-3


def test_a_rebuild_mid_leg_keeps_the_legs_speed_so_a_stop_ahead_is_still_flown(paper_auv):
    """Rebuilt mid-leg at rest, the next way-point a stop (speed 0): the rebuilt reference starts with the leg's
    target speed, so the stop is flown, not refused as a leg that could never move."""
    ctl = RealtimeController(paper_auv, start=START, T=0.1, law="paper")
    twin = [ctl, EulerPlant(paper_auv, 0.1), np.array([*START, 0, 0, 0.0]), np.zeros(6)]
    ctl.add_waypoint((30.0, 10.0, START[2]), 1.0)
    ctl.add_waypoint((60.0, 10.0, START[2]), 0.0)
    _fly_on(twin, 0, 700)
    assert 1.0 < ctl.reference.progress < 2.0                     # on the leg to the stop

    def broken(*args):
        raise RuntimeError("injected fault")

    ctl.reference._row = broken
    with pytest.raises(SimulationError, match="the reference failed"):
        ctl.step(70.0, twin[2], twin[3])
    ctl.reset()
    assert ctl.dropped_waypoints == []
    flown = _fly_on(twin, 700, 1200)
    np.testing.assert_allclose(flown[-1], (60.0, 10.0, START[2]), atol=1e-3)


@pytest.mark.parametrize("where, resets, reason", [
    ("advance", 2, "the rebuilt reference failed before a good step: every way-point left out"),
    ("add_waypoint", 1, "refused by the rebuilt reference: FloatingPointError: injected fault")])
def test_a_fault_the_rebuilt_reference_meets_again_ends_in_a_hold_whatever_it_breaks(paper_auv, monkeypatch, where,
                                                                                    resets, reason):
    """A fault in the reference's advance (after the step's tau: the rebuilt reference gives one tau, then fails
    again), or one in the evaluation that also breaks the rebuild's own add_waypoint: reset() never raises, and
    the controller ends holding its point (no way-point left) within two resets."""
    from auvtrack.planning.online_reference import OnlineReference

    def fault(*args, **kwargs):
        raise FloatingPointError("injected fault")

    def when_flying(method):
        """``method``, failing while the reference has legs (a reference holding its point has none)."""
        return lambda self, *a, **kw: fault() if self._legs else method(self, *a, **kw)

    (twin, _) = _twins(paper_auv)
    ctl = twin[0]
    _fly_on(twin, 0, 100)
    if where == "advance":
        monkeypatch.setattr(OnlineReference, "advance", when_flying(OnlineReference.advance))
    else:
        monkeypatch.setattr(OnlineReference, "_row", when_flying(OnlineReference._row))
        monkeypatch.setattr(OnlineReference, "add_waypoint", fault)
    k, done = 100, 0
    while done < resets + 1 and k < 400:
        try:
            _step(twin, 0.1 * k)
        except SimulationError as exc:
            assert exc.field == "reference" and "the reference failed" in str(exc)
            ctl.reset()                                          # never raises
            done += 1
        k += 1
    assert done == resets and ctl.reference.n_waypoints == 1     # holding its point: no way-point left
    assert ctl.dropped_waypoints[-1]["reason"] == reason and ctl.dropped_waypoints[-1]["index"] == 1
    assert np.all(np.isfinite(twin[2])) and np.linalg.norm(twin[3][:3]) < 0.5     # stepping, slowing to its hold
