"""The BlueROV2 Heavy flown through its thrusters: the issue's figures, limits, faults, results, real-time commands."""

import json

import numpy as np
import pytest
from numba import njit

from auvtrack import load_vehicle
from auvtrack.control.actuators import ThrusterSettings
from auvtrack.control.realtime import RealtimeController
from auvtrack.io.scenario import find_scenario
from auvtrack.planning.reference import mission_reference
from auvtrack.plants import make_plant
from auvtrack.plants.thrusters import apply_actuators, build_thruster_plant
from auvtrack.sim.disturbances import Step
from auvtrack.sim.engine import simulate

FAULT = {"thruster": "T5 vertical front starboard", "start": 150.0, "factor": 0.0}


def _run(name, **updates):
    return find_scenario(name).replace(updates).build().run() if updates else find_scenario(name).build().run()


@pytest.fixture(scope="module")
def survey():
    return {"geso": _run("bluerov2_survey"), "pd": _run("bluerov2_survey", **{"controller.observer": None})}


@pytest.fixture(scope="module")
def heavy():
    return load_vehicle("bluerov2-heavy")


def test_survey_with_the_geso_stays_within_5_cm(survey):
    geso, pd = survey["geso"].metrics(), survey["pd"].metrics()
    assert not geso["diverged"] and not pd["diverged"]
    assert geso["max_position_error_m"] <= 0.05
    # PD alone has no integral action: the 0.2 m/s current and the disturbance push it off by several cm
    assert pd["max_position_error_m"] > 3 * geso["max_position_error_m"]


def test_station_keeping_stays_within_2_cm_and_1_degree_of_heading():
    m = _run("bluerov2_station_keeping").metrics()
    assert m["max_position_error_m"] <= 0.02
    assert np.degrees(m["max_orientation_error_rad"][2]) <= 1.0
    assert not m["tracking_lost"]


def test_no_thrust_leaves_its_limits_and_tau_is_what_they_produce(survey, heavy):
    limits = np.array([t.limits(16.0) for t in heavy.thrusters])
    for r in survey.values():
        assert r.thrust.shape == (r.steps, 8) and r.thruster_names == [t.name for t in heavy.thrusters]
        assert np.all(r.thrust >= limits[:, 0] - 1e-9) and np.all(r.thrust <= limits[:, 1] + 1e-9)
        assert np.all((r.pwm >= 1100.0) & (r.pwm <= 1900.0))
        # the recorded generalized force is B times the recorded thrusts (tau = B f, from the geometry)
        np.testing.assert_allclose(r.tau, r.thrust @ heavy.B.T, rtol=0, atol=1e-9)
    # the survey does use the thrusters: forward pushes over 20 N in the current
    assert survey["geso"].thrust.max() > 20.0


def _spins_down(r, after):
    """The failed thruster's thrust decays with its lag, exp(-t / 0.0287 s) per interval, to nothing."""
    f = r.thrust[after, 4]
    a = np.exp(-0.05 / 0.0287)
    assert np.all(np.abs(f[1:]) <= a * np.abs(f[:-1]) * (1 + 1e-9) + 1e-300)
    assert np.abs(f[20:]).max() < 1e-6


def test_a_failed_vertical_thruster_known_to_the_allocator_stays_within_10_cm():
    r = _run("bluerov2_survey", **{"thrusters.faults": [{**FAULT, "known": True}]})
    m = r.metrics()
    assert m["max_position_error_m"] <= 0.10 and not m["tracking_lost"]
    after = r.t[:-1] >= 150.0
    _spins_down(r, after)
    assert np.all(r.pwm[after, 4] == 1500.0)                   # and the allocator, knowing, commands it neutral


def test_a_failed_thruster_unknown_to_the_allocator_is_reported():
    r = _run("bluerov2_survey", **{"thrusters.faults": [{**FAULT, "known": False}]})
    m = r.metrics()
    after = r.t[:-1] >= 150.0
    _spins_down(r, after)
    assert np.any(r.pwm[after, 4] != 1500.0)                   # the allocator does not know: it keeps commanding it
    # either it holds the path (the GESO absorbs the loss) or the run says when it lost it
    if m["tracking_lost"]:
        assert m["tracking_lost_at_s"] >= 150.0
    else:
        assert m["max_position_error_m"] < 1.0
    # before the fault, the run is the intact one
    intact = _run("bluerov2_survey")
    before = r.t < 150.0
    np.testing.assert_array_equal(r.eta[before], intact.eta[before])


def test_the_observer_does_not_wind_up_when_the_thrusters_saturate(heavy):
    """A 150 N surge push, more than the 129 N the thrusters give: the vehicle is carried forward, but the GESO's
    estimate stays the push (it is told the thrust that was realised, not the one demanded)."""
    import dataclasses

    from auvtrack.control.settings import ObserverSettings

    ref = mission_reference([(0, 0, 5.0), (3.0, 0, 5.0)], [0.0, 0.3], T=0.05)
    kw = dict(plant="rk4", observer=ObserverSettings(eigenvalues=0.6), pd_eigenvalues=0.75,
              disturbance=Step([150.0, 0, 0, 0, 0, 0], start=5.0), tail=10.0)
    r = simulate(ref, heavy, **kw)
    k = (r.t[:-1] > 8.0) & (r.t[:-1] < 18.0)                   # saturated, drifting at a steady speed
    # the horizontal thrusters at their limit: the reach, less the regulariser's share (epsilon = 1e-4 of it)
    np.testing.assert_allclose(r.tau[k, 0], -129.18, rtol=2e-4)
    assert r.eta[np.argmax(r.t > 18.0), 0] > 4.0                   # carried past the way-point at 3 m
    # The GESO of the sampled law runs on the velocity over one interval, where a held force acts through the
    # damping: its estimate is the force times the zero-order-hold factor (1 - exp(-a T)) / (a T), a = the surge
    # damping's slope d(D(u) u)/du over M_11 at the drift speed.
    u = r.nu[:-1][k, 0].mean()
    a = (heavy.d_linear[0] + 2 * heavy.d_quadratic[0] * u) / heavy.M[0, 0]
    expected = 150.0 * (1 - np.exp(-a * r.T)) / (a * r.T)
    np.testing.assert_allclose(r.d_hat[k, 0], expected, rtol=0.1)
    # and it is the estimate of the same controller driving tau directly under the same surge limit
    direct = simulate(ref, dataclasses.replace(heavy, thrusters=()), tau_max=[129.18, 1e9, 1e9, 1e9, 1e9, 1e9], **kw)
    np.testing.assert_allclose(np.median(r.d_hat[k, 0]), np.median(direct.d_hat[k, 0]), rtol=0.02)


@njit
def _plant_side(actp, t, tau, pwm, f_state, thrust, tau_d):
    zero = np.zeros(6)
    apply_actuators(actp, t, tau, pwm, zero, tau_d, thrust, f_state)


def test_the_real_time_controller_sends_the_pulse_widths_the_simulator_flies(heavy):
    """The on-board API and the simulator share the control step: flying the RK4 plant through the thrusters with
    RealtimeController.step_thrusters gives the simulator's pulse widths and path."""
    T, waypoints, speeds = 0.05, [(0.0, 0.0, 5.0), (6.0, 0.0, 5.0), (6.0, 4.0, 5.0)], [0.0, 0.4, 0.0]
    ref = mission_reference(waypoints, speeds, T=T)
    from auvtrack.control.settings import ObserverSettings

    obs = ObserverSettings(eigenvalues=0.6)
    batch = simulate(ref, heavy, plant="rk4", observer=obs, pd_eigenvalues=0.75, tail=0.0)
    ctl = RealtimeController(heavy, waypoints[0], T=T, observer=obs, pd_eigenvalues=0.75, speed=0.4,
                             start_heading=float(ref.eta[0, 5]))   # the path leaves the start 17 deg off north
    for p, u in zip(waypoints[1:], speeds[1:]):
        ctl.add_waypoint(p, u)
    plant = make_plant("rk4", heavy, T)
    actp = build_thruster_plant(heavy, T, ThrusterSettings().voltage)
    eta, nu = batch.eta[0].copy(), np.zeros(6)
    f_state, thrust, tau_d, tau = np.zeros(8), np.zeros(8), np.zeros(6), np.zeros(6)
    pwms = []
    for k in range(batch.steps):
        _, pwm = ctl.step_thrusters(k * T, eta, nu)
        pwms.append(pwm)
        _plant_side(actp, k * T, tau, pwm, f_state, thrust, tau_d)
        eta, nu = plant.step(eta, nu, tau_d)
    # the two loops are the same step compiled at two call sites: rounding differs at 1e-16 and grows along
    # ~1000 closed-loop steps to ~1e-5 us at most; 1e-3 us is a thousandth of an ESC's 1 us resolution
    np.testing.assert_allclose(np.array(pwms), batch.pwm, rtol=0, atol=1e-3)
    np.testing.assert_allclose(eta, batch.eta[-1], rtol=0, atol=1e-7)


def test_results_keep_the_thrusters(tmp_path, survey):
    pytest.importorskip("xarray")
    from auvtrack.io.results import load_result, save_csv, save_result

    r = survey["geso"]
    path = save_result(r, tmp_path / "r.nc")
    back = load_result(path)
    np.testing.assert_array_equal(back.thrust, r.thrust)
    np.testing.assert_array_equal(back.pwm, r.pwm)
    assert back.thruster_names == r.thruster_names
    csv = save_csv(r, tmp_path / "r.csv")
    header = csv.read_text().splitlines()[0].split(",")
    assert header[-16:-8] == [f"thrust_{i} [N]" for i in range(1, 9)] and header[-1] == "pwm_8 [us]"
    table = np.genfromtxt(csv, delimiter=",", skip_header=1)
    np.testing.assert_array_equal(table[:-1, -16:-8], r.thrust)
    np.testing.assert_array_equal(table[:-1, -8:], r.pwm)
    assert np.all(np.isnan(table[-1, -16:]))


def test_vehicle_command_prints_the_model_a_user_exports(capsys, heavy):
    from auvtrack.cli.main import main

    assert main(["vehicle", "bluerov2-heavy", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("M", "D_linear", "D_quadratic", "weight_N", "buoyancy_N", "r_g", "r_b", "thrusters", "B"):
        assert key in data
    np.testing.assert_array_equal(np.array(data["B"]), heavy.B)
    np.testing.assert_array_equal(np.array(data["M"]), heavy.M)
    assert len(data["thrusters"]) == 8 and data["thrusters"][0]["f_max_N"] == pytest.approx(51.436, abs=1e-3)
    assert main(["vehicle", "bluerov2-heavy"]) == 0
    text = capsys.readouterr().out
    assert "largest force / moment per DOF" in text and "T8 vertical aft port" in text


@pytest.mark.slow
def test_auvtrack_run_writes_the_thrusters(tmp_path, capsys):
    from auvtrack.cli.main import main
    from auvtrack.io.results import load_result

    out = tmp_path / "station"
    assert main(["run", "bluerov2_station_keeping", "--out", str(out)]) == 0
    assert (out / "thrusters.png").stat().st_size > 10_000
    r = load_result(out / "result.nc")
    assert r.thrust.shape == (r.steps, 8) and len(r.thruster_names) == 8
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["max_position_error_m"] <= 0.02
    assert main(["check", "bluerov2_station_keeping"]) == 0
    assert "8 thrusters at 16 V, lag compensated, 0 faults" in capsys.readouterr().out


BAD_THRUSTERS = [
    ({"thrusters": {"voltage": 25.0}}, "thrusters.voltage", "10 to 20 V"),
    ({"thrusters": {"controller_voltage": 8.0}}, "thrusters.controller_voltage", "10 to 20 V"),
    ({"thrusters": {"faults": [{"thruster": 8, "start": 1.0}]}}, "thrusters.faults[0].thruster", "index 0 to 7"),
    ({"thrusters": {"faults": [{"thruster": "T9", "start": 1.0}]}}, "thrusters.faults[0].thruster", "'T1 front starboard'"),
    ({"thrusters": {"faults": [{"thruster": 1, "start": 1.0, "factor": 1.5}]}}, "thrusters.faults[0].factor",
     "0 (stopped) to 1"),
    ({"thrusters": {"hysteresis": -1.0}}, "thrusters.hysteresis", ">= 0"),
    ({"vehicle": {"name": "paper-auv"}, "thrusters": {}}, "thrusters", "a vehicle with [[thrusters]]"),
    ({"thrusters": {"priorities": [1, 1, 1, 1, 1, 0]}}, "thrusters.priorities", "6 numbers > 0"),
    ({"realism": {"saturation": {"tau_max": 5.0}}}, "realism.saturation", "no [realism.saturation]"),
    ({"thrusters": {"faults": [{"thruster": 4, "start": 10.0}, {"thruster": 5, "start": 10.0}]}}, "thrusters.faults",
     "cannot produce surge, heave, pitch"),   # the front vertical pair gone: no pitch without heave
]


@pytest.mark.parametrize("change, key, allowed", BAD_THRUSTERS, ids=[b[1] for b in BAD_THRUSTERS])
def test_bad_thruster_settings_name_their_key(change, key, allowed):
    from auvtrack.io.scenario import Scenario, ScenarioError

    data = find_scenario("bluerov2_station_keeping").to_dict()
    data.pop("thrusters", None)
    data.pop("realism", None)
    data.update(change)
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(data, source="s.toml")
    message = str(exc.value).split(" (and ")[0]
    assert f"s.toml: {key} = " in message and allowed in message and "\n" not in message


@pytest.mark.parametrize("name", ["bluerov2_survey", "bluerov2_station_keeping"])
def test_the_examples_are_the_shipped_scenarios(name):
    from importlib import resources
    from pathlib import Path

    shipped = (resources.files("auvtrack") / "data" / "scenarios" / f"{name}.toml").read_bytes()
    assert (Path(__file__).resolve().parents[1] / "examples" / f"{name}.toml").read_bytes() == shipped
    s = find_scenario(name)
    # the missions: survey at 0.5 m/s and 10 m in 0.2 m/s, station keeping in 0.3 m/s, both disturbed
    speed = np.hypot(*s.realism_options.current.mean[:2])
    assert speed == pytest.approx(0.2 if name == "bluerov2_survey" else 0.3, abs=1e-3)
    assert s.disturbance is not None and s.plant.kind == "rk4" and s.vehicle.name == "bluerov2-heavy"
    if name == "bluerov2_survey":
        assert {w[2] for w in s.mission.waypoints[1:]} == {10.0} and max(w[3] for w in s.mission.waypoints) == 0.5


def test_tau_max_is_refused_for_a_vehicle_with_thrusters(heavy):
    from auvtrack.errors import ConfigurationError

    ref = mission_reference([(0, 0, 5.0), (3.0, 0, 5.0)], [0.0, 0.3], T=0.05)
    with pytest.raises(ConfigurationError, match="their limits") as exc:
        simulate(ref, heavy, plant="rk4", tau_max=5.0)
    assert exc.value.field == "tau_max"
    with pytest.raises(ConfigurationError, match="their limits"):
        RealtimeController(heavy, (0, 0, 5.0), T=0.05, tau_max=5.0)


def test_a_non_finite_demand_is_refused_and_changes_nothing(heavy):
    """A measurement the law cannot handle (nu = 1e160 with the velocity check lifted) gives a non-finite demand:
    the thrusters get no command from it, the step is refused, and the controller is as before."""
    from auvtrack.errors import SimulationError

    ctl = RealtimeController(heavy, (0, 0, 5.0), T=0.05, max_velocity=1e300)
    ctl.add_waypoint((3.0, 0, 5.0), 0.3)
    eta = np.array([0, 0, 5.0, 0, 0, 0])
    for k in range(3):
        thrust, pwm = ctl.step_thrusters(0.05 * k, eta, np.zeros(6))
    state = ctl._work[6].copy()
    z = [a.copy() for a in ctl._z]
    with pytest.raises(SimulationError, match="not finite"):
        ctl.step_thrusters(0.15, eta, np.full(6, 1e160))
    np.testing.assert_array_equal(ctl._work[6], state)
    for a, b in zip(ctl._z, z):
        np.testing.assert_array_equal(a, b)
    thrust, pwm = ctl.step_thrusters(0.15, eta, np.zeros(6))     # the next good step goes on as if nothing happened
    assert np.all(np.isfinite(thrust)) and np.all((pwm >= 1100) & (pwm <= 1900))
