"""Path following for an underactuated vehicle: guidance geometry, the laws' parts, closed-loop runs, bad input."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvtrack.control.pathlaws import PATH_LAWS
from auvtrack.control.pathlaws.common import cruise_rpm, eso_gains, steering_fins
from auvtrack.errors import AuvtrackError, ConfigurationError, PlanningError, PlanningWarning
from auvtrack.model.torpedo import lag_rate_step, rpm_for_thrust, torpedo_arrays
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import mission_reference
from auvtrack.planning.guidance import alos_step, check_turns, closest_point, guidance_path, ilos_step, path_errors
from auvtrack.sim.path_following import simulate_path_following


@pytest.fixture(scope="module")
def remus():
    return load_vehicle("remus100")


@pytest.fixture(scope="module")
def straight():
    """A straight 300 m leg north-east, climbing 1:10 at 1.5 m/s."""
    W = np.array([[0.0, 0.0, 30.0], [150.0 * math.cos(0.5), 150.0 * math.sin(0.5), 15.0],
                  [300.0 * math.cos(0.5), 300.0 * math.sin(0.5), 0.0]])
    return mission_reference(W, np.full(3, 1.5), T=0.05)


def test_path_errors_are_the_rotated_offset_from_a_straight_line(straight):
    """y_e, z_e of a point off a straight line: the offset in the frame rotated by pi_h about z and pi_v about y."""
    path = guidance_path(straight)
    pi_h = 0.5
    pi_v = math.atan2(30.0, 300.0)
    np.testing.assert_allclose(path.pi_h[5:-5], pi_h, atol=1e-9)
    np.testing.assert_allclose(path.pi_v[5:-5], pi_v, atol=1e-9)
    t = np.array([math.cos(pi_v) * math.cos(pi_h), math.cos(pi_v) * math.sin(pi_h), -math.sin(pi_v)])  # tangent
    side = np.array([-math.sin(pi_h), math.cos(pi_h), 0.0])                                            # y of the path frame
    down = np.cross(t, side)                                                                           # z of the path frame
    base = path.p[0] + 120.0 * t
    point = base + 2.5 * side - 1.5 * down
    j, f = closest_point(path, *point, 0, len(path.s))
    x_e, y_e, z_e, ph, pv, U = path_errors(path, j, f, *point)
    assert x_e == pytest.approx(0.0, abs=1e-6)
    assert y_e == pytest.approx(2.5, abs=1e-9)
    assert z_e == pytest.approx(-1.5, abs=1e-9)
    assert U == pytest.approx(1.5, rel=1e-5)                  # the profile has reached its cruise speed


def test_alos_and_ilos_are_the_published_laws():
    """Fossen & Aguiar (2024) ALOS and MSS ILOSpsi, one step, against the formulas."""
    st = np.array([0.01, -0.02])
    psi, theta = alos_step(st, 3.0, -2.0, 0.3, 0.1, 20.0, 15.0, 0.001, 0.002, math.radians(20), 0.05)
    assert psi == pytest.approx(0.3 - 0.01 - math.atan(3.0 / 20.0))
    assert theta == pytest.approx(0.1 - 0.02 + math.atan(-2.0 / 15.0))
    assert st[0] == pytest.approx(0.01 + 0.05 * 0.001 * 20.0 / math.hypot(20.0, 3.0) * 3.0)
    assert st[1] == pytest.approx(-0.02 + 0.05 * 0.002 * 15.0 / math.hypot(15.0, 2.0) * -2.0)
    beyond = np.array([0.5, 0.0])                                         # past the 20 deg bound, pushed outward
    alos_step(beyond, 3.0, 0.0, 0.0, 0.0, 20.0, 15.0, 0.001, 0.002, math.radians(20), 0.05)
    assert beyond[0] == 0.5
    yi = np.array([1.0])
    psi = ilos_step(yi, 2.0, 0.2, 20.0, 0.1, 0.05)
    assert psi == pytest.approx(0.2 - math.atan((2.0 + 0.1) / 20.0))
    assert yi[0] == pytest.approx(1.0 + 0.05 * 20.0 * 2.0 / (400.0 + 2.1**2))


@pytest.mark.parametrize("order", [1, 2])
def test_eso_gains_place_every_pole_at_the_eigenvalue(order):
    T, lam = 0.05, 0.9
    L = eso_gains(order, T, lam)
    n = order + 1
    A = np.eye(n) + np.diag(np.full(n - 1, T), 1)
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    poles = np.linalg.eigvals(A - np.outer(L, C))
    np.testing.assert_allclose(np.sort_complex(poles), np.full(n, lam), atol=2e-4)   # a repeated root: ~eps^(1/n)
    np.testing.assert_allclose(np.poly(A - np.outer(L, C)), np.poly(np.full(n, lam)), atol=1e-12)


def _propeller_thrust(vehicle, rpm, U):
    """The propeller's thrust X [N] (before the thrust deduction) at rpm and speed U, from the model's forces
    (fins at zero: the surge force is (1 - t) X; the model is checked against the published one in test_remus100)."""
    from auvtrack.model.dynamics import VehicleModel
    nu = np.array([U, 0, 0, 0, 0, 0.0])
    return VehicleModel(vehicle).actuator_forces(nu, [0.0, 0.0, rpm])[0] / (1.0 - vehicle.propeller.thrust_deduction)


def test_rpm_for_thrust_inverts_the_propeller(remus):
    ta = torpedo_arrays(remus)
    p = remus.propeller
    checked = 0
    for rpm in (-900.0, -100.0, 200.0, 800.0, 1500.0):
        for U in (0.0, 1.0, 2.2):
            J = (1 - p.wake_fraction) * U / (abs(rpm) / 60 * p.diameter)
            if rpm > 0 and J > p.advance_ratio_max:
                continue             # beyond J_max the linearised KT(J) is not the published range
            if rpm < 0 and U > 0:
                continue             # braking at speed: the forward branch gives the same thrust (next test)
            X = _propeller_thrust(remus, rpm, U)
            assert rpm_for_thrust(ta, X, U) == pytest.approx(rpm, rel=1e-9)
            checked += 1
    assert checked == 8                                             # the (rpm, U) pairs in the published range


@pytest.mark.parametrize(("x0", "c", "tc", "rate"), [(0.0, 0.26, 0.1, math.radians(60)), (0.1, -0.2, 0.1, 1e9),
                                                     (0.0, 0.2, 0.0, 0.5), (100.0, 1500.0, 1.0, math.inf)])
def test_lag_rate_step_is_the_exact_solution(x0, c, tc, rate):
    """x' = clip((c - x) / tc, -rate, rate): SciPy's solve_ivp of the ODE, end value and mean."""
    h = 0.3

    def rhs(t, y):
        x = y[0]
        v = (c - x) / tc if tc > 0 else math.copysign(math.inf, c - x) if c != x else 0.0
        return [max(-rate, min(rate, v)), x]
    sol = solve_ivp(rhs, (0, h), [x0, 0.0], rtol=1e-11, atol=1e-12, max_step=1e-3)
    x, mean = lag_rate_step(x0, c, tc, rate, h)
    assert x == pytest.approx(sol.y[0, -1], abs=1e-7 * max(1.0, abs(c)))
    assert mean == pytest.approx(sol.y[1, -1] / h, abs=1e-7 * max(1.0, abs(c)))


def test_cruise_rpm_holds_the_speed(remus):
    from auvtrack.plants.torpedo import simulate_commands
    rpm = cruise_rpm(remus, 1.5)
    run = simulate_commands(remus, np.tile([0.0, 0.0, rpm], (1200, 1)), 0.05, nu0=[1.5, 0, 0, 0, 0, 0],
                            u0=[0.0, 0.0, rpm])
    assert abs(run.nu[-1, 0] - 1.5) < 1e-3


@pytest.fixture(scope="module")
def survey_runs(remus):
    """The shipped REMUS 100 survey flown by both laws (the figures of docs/remus100.md)."""
    from auvtrack.io.scenario import find_scenario
    scenario = find_scenario("remus100_survey")
    runs = {}
    for law in ("los-geso", "autopilot"):
        runs[law] = simulate_path_following(scenario.reference(), scenario.vehicle_parameters,
                                            **scenario.path_following_kwargs(law))
    return runs


def test_the_survey_reaches_the_issues_figures_and_halves_the_autopilots_cross_track(survey_runs):
    geso, classic = (survey_runs[k].metrics() for k in ("los-geso", "autopilot"))
    for m in (geso, classic):
        assert m["completed"] and not m["diverged"]
    # the issue's figures: cross-track <= 0.5 m and depth <= 0.2 m after the first leg, no fin at its limit
    # for more than 5 % of the mission, the GESO law's cross-track RMS at most half the classical autopilot's
    assert geso["max_cross_track_m"] <= 0.5
    assert geso["max_vertical_track_m"] <= 0.2
    assert max(f["at_limit_fraction"] for f in geso["fins"].values()) <= 0.05
    assert geso["rms_cross_track_m"] <= 0.5 * classic["rms_cross_track_m"]
    assert geso["rms_speed_error_m_s"] < classic["rms_speed_error_m_s"]


def test_on_a_straight_leg_the_vehicle_points_into_the_current(survey_runs):
    """Crabbing: on the last leg the heading is the direction of the vehicle's velocity through the water
    (ground velocity minus the current), not of the path: the current the guidance does not see is compensated."""
    r = survey_runs["los-geso"]
    n = r.steps
    leg = slice(n - 3000, n - 1000)                                   # the last leg, 300 m north at 1.5 m/s
    ground = np.gradient(r.eta[:n, :2], r.T, axis=0)[leg]
    water = ground - np.array([0.15, 0.2598076211353316])             # the scenario's current [m/s]
    heading = r.eta[:n, 5][leg]
    course = np.arctan2(ground[:, 1], ground[:, 0])
    through_water = np.arctan2(water[:, 1], water[:, 0])
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi                # noqa: E731
    assert np.median(np.abs(wrap(heading - course))) > math.radians(5)            # it does crab
    assert np.median(np.abs(wrap(heading - through_water))) < math.radians(1.5)   # into the current


def test_path_following_needs_fins_and_a_propeller(straight):
    with pytest.raises(ConfigurationError, match="needs \\[\\[fins\\]\\] and a \\[propeller\\]") as err:
        simulate_path_following(straight, load_vehicle("paper-auv"))
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigurationError, match="thrusters"):
        steering_fins(load_vehicle("bluerov2-heavy"), "los-geso")


def test_a_vertical_leg_is_refused(remus):
    W = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0], [100.0, 0.0, 10.0]])
    ref = mission_reference(W, np.array([0.0, 0.0, 1.5]), T=0.05)
    with pytest.raises(PlanningError, match="vertical leg"):
        simulate_path_following(ref, remus)


def test_a_turn_tighter_than_the_vehicle_can_is_reported_where_and_by_how_much(remus):
    W = np.array([[0.0, 0.0, 10.0], [60.0, 0.0, 10.0], [60.0, 15.0, 10.0], [0.0, 15.0, 10.0]])
    ref = mission_reference(W, np.full(4, 1.5), T=0.05)
    path = guidance_path(ref, min_speed=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = check_turns(path, math.radians(4.0))
    msgs = [str(w.message) for w in caught if issubclass(w.category, PlanningWarning)]
    assert found and len(msgs) == len(found)
    # the curvature there, by an independent finite difference of the path's positions
    worst = max(found, key=lambda f: f["needed_deg_s"])
    k = int(np.argmin(np.linalg.norm(path.p - np.array(worst["position_m"]), axis=1)))
    d1 = (path.p[k + 4] - path.p[k - 4]) / (path.s[k + 4] - path.s[k - 4])
    d2 = (path.p[k + 4] - 2 * path.p[k] + path.p[k - 4]) / ((path.s[k + 4] - path.s[k]) ** 2)
    kappa = np.linalg.norm(np.cross(d1, d2)) / np.linalg.norm(d1) ** 3
    assert worst["needed_deg_s"] == pytest.approx(math.degrees(path.speed[k] * kappa), rel=0.05)
    assert "needs" in msgs[0] and "available" in msgs[0] and "Planning on" in msgs[0]


@pytest.mark.parametrize(("option", "value", "key"), [
    ("look_ahead", (0.0, 20.0), "controller.path_following.look_ahead[0]"),
    ("observer_eigenvalue", 1.0, "controller.path_following.observer_eigenvalue"),
    ("crab", "guess", "controller.path_following.crab"),
    ("yaw_omega", -1.0, "controller.path_following.yaw_omega"),
])
def test_bad_law_settings_name_the_key(remus, straight, option, value, key):
    path = guidance_path(straight)
    with pytest.raises(AuvtrackError) as err:
        PATH_LAWS.get("los-geso").build(remus, path, 0.05, **{option: value})
    assert err.value.field == key and "\n" not in str(err.value)


def test_scenario_refuses_a_path_law_without_fins_and_names_the_key():
    from auvtrack.io.scenario import ScenarioError, parse_scenario
    text = '''
[vehicle]
name = "paper-auv"
[mission]
waypoints = [[0, 0, 5, 1.0], [100, 0, 5, 1.0], [200, 0, 5, 1.0]]
[controller]
T = 0.05
law = "los-geso"
[controller.observer]
eigenvalues = 0.5
'''
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text)
    fields = {p.field for p in err.value.problems}
    assert {"controller.law", "controller.observer"} <= fields


def test_auvtrack_run_writes_a_self_describing_path_following_result(tmp_path):
    import json

    import xarray as xr

    from auvtrack.cli.main import main
    scenario = tmp_path / "short.toml"
    scenario.write_text('''
name = "short torpedo run"
[vehicle]
name = "remus100"
[mission]
waypoints = [[0, 0, 10, 1.5], [100, 0, 10, 1.5], [200, 10, 12, 1.5]]
[controller]
T = 0.05
law = "los-geso"
[plant]
kind = "rk4"
substeps = 2
''')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 0
    with xr.open_dataset(tmp_path / "out" / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["law"] == "los-geso"
        assert list(ds["actuator_name"].values) == ["rudder", "stern_planes", "propeller"]
        assert ds["cross_track_m"].attrs["units"] == "m"
        metrics = json.loads(ds.attrs["metrics"])
    assert metrics == json.loads((tmp_path / "out" / "metrics.json").read_text())
    header = (tmp_path / "out" / "result.csv").read_text().splitlines()[0].split(",")
    assert "rudder_command_rad" in header and "cross_track_m" in header
    for name in ("path.png", "tracking.png", "actuators.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_a_saved_path_following_run_reads_back_and_plots(tmp_path, survey_runs):
    from auvtrack.cli.main import main
    from auvtrack.io.path_results import load_path_result, save_path_result
    geso, classic = survey_runs["los-geso"], survey_runs["autopilot"]
    a, b = save_path_result(geso, tmp_path / "geso.nc"), save_path_result(classic, tmp_path / "classic.nc")
    back = load_path_result(a)
    np.testing.assert_array_equal(back.eta, geso.eta)
    np.testing.assert_array_equal(back.log, geso.log)
    assert back.metrics() == geso.metrics()
    assert main(["plot", str(a), "--out", str(tmp_path / "fig")]) == 0
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {"path.png", "tracking.png", "actuators.png"}
    assert main(["compare", str(a), str(b), "--out", str(tmp_path / "cmp")]) == 0


def test_compare_refuses_to_mix_path_following_and_tracking_results(tmp_path, survey_runs, capsys):
    from auvtrack.cli.main import main
    from auvtrack.io.path_results import save_path_result
    from auvtrack.io.results import save_result
    from auvtrack.planning import mission_reference
    from auvtrack.sim.engine import simulate
    ref = mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]), np.array([0.0, 0.5, 0.0]), T=0.1)
    save_result(simulate(ref, load_vehicle("paper-auv"), tail=1.0), tmp_path / "tracking.nc")
    save_path_result(survey_runs["los-geso"], tmp_path / "path.nc")
    assert main(["compare", str(tmp_path / "path.nc"), str(tmp_path / "tracking.nc")]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "auvtrack: compiling " not in line]
    assert len(err) == 1 and "not path-following results" in err[0]


def test_a_run_that_stops_early_or_diverges_counts_as_failed(remus, straight):
    """Statistics count every run: a run short of the path's end has infinite errors, the figures so far aside."""
    short = simulate_path_following(straight, remus, time_limit=150.0, check_turn_rates=False)
    m = short.metrics()
    assert not short.completed and m["failed"]
    assert m["max_cross_track_m"] == math.inf and m["rms_vertical_track_m"] == math.inf
    assert math.isfinite(m["errors_until_stop"]["max_cross_track_m"])
    storm = simulate_path_following(straight, remus, current_ned=[60.0, 0.0, 0.0], check_turn_rates=False)
    assert storm.diverged and storm.metrics()["failed"] and storm.metrics()["max_cross_track_m"] == math.inf


def test_rpm_for_thrust_is_continuous_through_zero_thrust(remus):
    """At speed the thrust curve dips below zero before it rises: the inverse keeps the forward branch there."""
    ta = torpedo_arrays(remus)
    U = 1.5
    eps = 1e-6
    assert abs(rpm_for_thrust(ta, eps, U) - rpm_for_thrust(ta, -eps, U)) < 1e-3
    X = np.linspace(-2.0, 40.0, 400)
    n = np.array([rpm_for_thrust(ta, x, U) for x in X])
    assert np.all(np.diff(n) > 0)                                        # one rpm per thrust, increasing
    back = np.array([_propeller_thrust(remus, r, U) for r in n])
    np.testing.assert_allclose(back, X, atol=1e-9)


def test_bad_path_following_scenarios_name_the_key():
    from auvtrack.io.scenario import ScenarioError, parse_scenario
    base = '''
[vehicle]
name = "remus100"
[mission]
waypoints = [[0, 0, 5, 1.5], [100, 0, 5, 1.5], [200, 0, 5, 1.5]]
[controller]
T = 0.05
law = "{law}"
[controller.path_following]
{setting}
{extra}
'''
    cases = [("autopilot", "crab = 'measured'", "", "controller.path_following.crab"),
             ("los-geso", "look_ahead = [0.0, 20.0]", "", "controller.path_following.look_ahead[0]"),
             ("los-geso", "min_speed = 1.0", "[[disturbances]]\nkind = 'step'\nvalue = [1, 0, 0, 0, 0, 0]",
              "disturbances")]
    for law, setting, extra, key in cases:
        with pytest.raises(ScenarioError) as err:
            parse_scenario(base.format(law=law, setting=setting, extra=extra))
        assert key in {p.field for p in err.value.problems}, (key, [p.field for p in err.value.problems])


def test_a_non_finite_start_is_refused(remus, straight):
    with pytest.raises(ConfigurationError, match="eta0"):
        simulate_path_following(straight, remus, eta0=[0, 0, np.nan, 0, 0, 0])


class PublishedAutopilot:
    """PVS remus100.depthHeadingAutopilot with lib/control.py integralSMC and lib/guidance.py refModel3, written
    out again; psi_ref and z_ref are given per step (ILOS and the path's depth), the filters start at the vehicle."""

    def __init__(self, z0, psi0, h):
        self.h = h
        self.z_d, self.z_int, self.theta_int = z0, 0.0, 0.0
        self.psi_d, self.r_d, self.a_d, self.e_psi_int = psi0, 0.0, 0.0, 0.0

    @staticmethod
    def ssa(a):
        return (a + math.pi) % (2 * math.pi) - math.pi

    def step(self, eta, nu, z_ref, psi_ref):
        h, ssa = self.h, self.ssa
        z, theta, psi = eta[2], eta[4], eta[5]
        w, q, r = nu[2], nu[4], nu[5]
        e_psi, e_r = psi - self.psi_d, r - self.r_d
        self.z_d = math.exp(-h * 0.02) * self.z_d + (1 - math.exp(-h * 0.02)) * z_ref
        theta_d = 0.1 * ((z - self.z_d) + (1 / 100.0) * self.z_int)
        delta_s = -5.0 * ssa(theta - theta_d) - 2.0 * q - 0.3 * self.theta_int - 5.0 * w
        self.z_int += h * (z - self.z_d)
        self.theta_int += h * ssa(theta - theta_d)
        lam, phi_b, K_d, K_sigma, T_n, K_n = 0.1, 0.1, 0.5, 0.05, 1.0, 5.0 / 20.0
        v_r_dot = self.a_d - 2 * lam * e_r - lam**2 * ssa(e_psi)
        v_r = self.r_d - 2 * lam * ssa(e_psi) - lam**2 * self.e_psi_int
        sigma = e_r + 2 * lam * ssa(e_psi) + lam**2 * self.e_psi_int
        if abs(sigma / phi_b) > 1.0:
            delta = (T_n * v_r_dot + v_r - K_d * sigma - K_sigma * np.sign(sigma)) / K_n
        else:
            delta = (T_n * v_r_dot + v_r - K_d * sigma - K_sigma * (sigma / phi_b)) / K_n
        self.e_psi_int += h * ssa(e_psi)
        wn, zeta, v_max = 0.1, 1.0, 5.0 * math.pi / 180
        target = self.psi_d + ssa(psi_ref - self.psi_d)
        j_d = wn**3 * (target - self.psi_d) - (2 * zeta + 1) * wn**2 * self.r_d - (2 * zeta + 1) * wn * self.a_d
        self.psi_d += h * self.r_d
        self.r_d = min(max(self.r_d + h * self.a_d, -v_max), v_max)
        self.a_d += h * j_d
        return delta, -delta_s


def test_the_autopilot_is_the_published_one(remus, survey_runs):
    """Replayed on the survey's recorded states, auvtrack's autopilot commands PVS's rudder and stern planes."""
    from auvtrack.control.pathlaws import autopilot
    from auvtrack.planning.guidance import locate
    run = survey_runs["autopilot"]
    law = PATH_LAWS.get("autopilot").build(remus, run.path, run.T, rpm=900.0)
    ref = PublishedAutopilot(run.eta[0, 2], run.eta[0, 5], run.T)
    where, y_int = np.array([-1.0]), 0.0
    cmd, log = np.zeros(3), np.zeros(len(run.log[0]))
    limit = math.radians(15)
    for k in range(4000):
        eta, nu = run.eta[k], run.nu[k]
        autopilot.command(law, eta, nu, cmd, log)
        j, f, _, y_e, _, pi_h, _, _ = locate(run.path, eta, where, 0, 50)
        psi_ref = pi_h - math.atan((y_e + 0.1 * y_int) / 20.0)                  # MSS ILOSpsi, kappa 0.1, Delta 20 m
        y_int += run.T * 20.0 * y_e / (20.0**2 + (y_e + 0.1 * y_int) ** 2)
        z_ref = run.path.p[j, 2] + f * (run.path.p[j + 1, 2] - run.path.p[j, 2])
        d_r, d_s = ref.step(eta, nu, z_ref, psi_ref)
        assert cmd[0] == pytest.approx(min(max(d_r, -limit), limit), abs=1e-12)
        assert cmd[1] == pytest.approx(min(max(d_s, -limit), limit), abs=1e-12)
        assert cmd[2] == 900.0
