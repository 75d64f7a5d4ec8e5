"""Navigation in the closed loop: the controller flies on the filter's estimate.  Checked against the filter run
offline along the loop's own true trajectory, against the perfect-state run for near-perfect sensors, across the
loop's chunks, and for bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import smooth_reference

from auvtrack.errors import ConfigurationError
from auvtrack.navigation.loop import FilterSettings, Navigation, run_navigation
from auvtrack.navigation.sensors import AHRS, DVL, USBL, DepthSensor, SensorSuite
from auvtrack.sim import engine
from auvtrack.sim.engine import simulate

GESO = dict(order=4, eigenvalues=0.9)


def _fly(vehicle, navigation=None, duration=60.0, tail=5.0, **kw):
    from auvtrack.control.settings import ObserverSettings

    return simulate(smooth_reference(duration=duration), vehicle, plant="rk4", law="sampled", pd_eigenvalues=0.9,
                    observer=ObserverSettings(**GESO), tail=tail, navigation=navigation, progress=False, **kw)


def test_the_loop_flies_on_the_estimate_the_filter_makes_of_its_own_truth(paper_auv):
    suite = SensorSuite().replace({"usbl": {"noise": 0.5, "noise_per_range": 0.0}})
    nav = Navigation(suite=suite, seed=7)
    res = _fly(paper_auv, nav)
    assert not res.diverged and res.eta_hat.shape == res.eta.shape == res.nu_hat.shape
    # the same filter, run offline along the true trajectory the loop produced, with the same draws
    offline = run_navigation(res.eta, res.nu, res.T, suite, seed=7)
    np.testing.assert_allclose(res.eta_hat, offline.eta_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.nu_hat, offline.nu_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.nav_std, np.sqrt(np.einsum("kii->ki", offline.P)), rtol=1e-9)
    np.testing.assert_array_equal(np.isnan(res.nis), np.isnan(offline.nis))
    # the controller saw the estimate, not the truth: its errors are the estimate's, and the metrics the truth's
    m = res.metrics()
    err = np.linalg.norm(res.eta[:, :3] - res.eta_d[:, :3], axis=1)
    assert m["max_position_error_m"] == pytest.approx(err.max(), rel=1e-12)
    n = m["navigation"]
    assert n["max_position_estimate_error_m"] == pytest.approx(
        np.linalg.norm(res.eta[:, :3] - res.eta_hat[:, :3], axis=1).max(), rel=1e-12)
    assert n["measurements"]["usbl"] > 50 and n["rejected"]["usbl"] <= n["measurements"]["usbl"]


def test_precise_sensors_fly_the_perfect_state_run(paper_auv):
    # sensors 100 to 1000 times better than the typical suite: the run on the estimate is the run on the truth,
    # within the estimate's own error (a filter with far smaller noises still would meet its one-interval position
    # step's error, ~1e-6 m here, as a model error and gate its good measurements out)
    precise = SensorSuite(
        ahrs=AHRS(gyro_noise=1e-7, gyro_bias_walk=0.0, gyro_bias=1e-7, accel_noise=1e-4, accel_bias_walk=0.0,
                  accel_bias=1e-6, attitude_noise=1e-5, heading_noise=1e-5, heading_error=1e-7),
        depth=DepthSensor(noise=1e-4, resolution=0.0), dvl=DVL(noise=1e-4, noise_proportional=0.0, rate=10.0,
                                                              dropout_probability=0.0),
        usbl=USBL(noise=1e-3, noise_per_range=0.0, latency=0.0, outlier_probability=0.0))
    settings = FilterSettings(position_std=1e-3, velocity_std=1e-4, attitude_std=1e-5)
    # no tail: the test reference is still moving at its end, and its jump to rest jerks the vehicle (15 m/s^3)
    perfect = _fly(paper_auv, tail=0.0)
    near = _fly(paper_auv, Navigation(suite=precise, filter=settings, seed=1), tail=0.0)
    nav = near.metrics()["navigation"]
    assert nav["max_position_estimate_error_m"] < 2e-3
    assert sum(nav["rejected"].values()) <= 0.01 * sum(nav["measurements"].values())
    d = np.abs(near.eta - perfect.eta).max(axis=0)
    assert d[:3].max() < 2e-3 and d[3:].max() < 1e-3, d
    assert near.metrics()["max_position_error_m"] == pytest.approx(perfect.metrics()["max_position_error_m"], abs=2e-3)


def test_a_run_in_chunks_is_the_run_in_one_go(paper_auv, monkeypatch):
    nav = Navigation(suite=SensorSuite(), seed=3)
    whole = _fly(paper_auv, nav, duration=30.0)
    monkeypatch.setattr(engine, "PROGRESS_CHUNK", 97)       # the loop restarts every 97 steps
    chunked = _fly(paper_auv, nav, duration=30.0)
    np.testing.assert_array_equal(chunked.eta, whole.eta)
    np.testing.assert_array_equal(chunked.eta_hat, whole.eta_hat)
    np.testing.assert_array_equal(chunked.nis, whole.nis)


def test_navigation_with_a_start_hold_keeps_the_mission_rows(paper_auv):
    nav = Navigation(suite=SensorSuite(), seed=3)
    held = _fly(paper_auv, nav, duration=30.0, start_hold=5.0)
    assert held.eta_hat.shape == held.eta.shape and held.t[0] == 0.0
    assert np.linalg.norm(held.eta[0, :3] - held.eta_hat[0, :3]) < 1.0


def test_noise_and_navigation_exclude_each_other_and_a_bad_navigation_is_named(paper_auv):
    n = len(smooth_reference(duration=60.0).t) - 1 + 50
    with pytest.raises(ConfigurationError, match="exclude each other") as exc:
        _fly(paper_auv, Navigation(), noise_eta=np.full((n, 6), 1e-3))
    assert exc.value.field == "navigation"
    with pytest.raises(ConfigurationError) as exc:
        _fly(paper_auv, "typical")
    assert exc.value.field == "navigation"
    with pytest.raises(ConfigurationError, match="above the control rate") as exc:
        _fly(paper_auv, Navigation(suite=SensorSuite(dvl=dataclasses.replace(DVL(), rate=50.0))))
    assert exc.value.field == "dvl.rate"


def test_a_scenario_flies_on_navigation_and_its_result_file_keeps_the_estimate(tmp_path):
    from auvtrack.io.results import load_result, save_result
    from auvtrack.io.scenario import find_scenario

    base = find_scenario("paper_perturbed_geso").replace({
        "plant.kind": "rk4", "controller.law": "sampled", "controller.observer": {"order": 4, "eigenvalues": 0.9},
        "mission.duration": 60.0, "mission.until_rest": None, "mission.tail": None})
    sc = base.replace({"navigation": {"seed": 4, "usbl": {"noise": 0.5, "noise_per_range": 0.0},
                                      "depth": {"enabled": False}}})
    nav = sc.simulate_kwargs()["navigation"]
    assert nav.suite.usbl.noise == 0.5 and nav.suite.depth is None and nav.seed == 4
    assert "navigation" in sc.summary() and "navigation" not in base.summary()
    inputs = sc.build()
    res = simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})
    assert res.metrics()["navigation"]["measurements"]["depth"] == 0
    save_result(res, tmp_path / "r.nc")
    back = load_result(tmp_path / "r.nc")
    for name in ("eta_hat", "nu_hat", "nav_std", "nis"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    assert back.metrics()["navigation"] == res.metrics()["navigation"]
    no_nav = simulate(inputs.reference, inputs.vehicle, **{**base.build().kwargs, "progress": False})
    save_result(no_nav, tmp_path / "plain.nc")
    assert load_result(tmp_path / "plain.nc").eta_hat.shape == (0, 6)


@pytest.mark.parametrize("updates, field", [
    ({"dvl": {"rate": 50.0}}, "navigation.dvl.rate"),
    ({"usbl": {"latency": 9.0}}, "navigation.usbl.latency"),
    ({"dvl": {"pings": 1}}, "navigation.dvl.pings"),
    ({"dvl": {"noise": -1.0}}, "navigation.dvl.noise"),
    ({"dvl": {"mounting": [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]}}, "navigation.dvl.mounting"),
    ({"gate": 1.5}, "navigation.gate"),
    ({"sensors": "nosuch"}, "navigation.sensors"),
    ({"ahrs": {"enabled": False}}, "navigation.ahrs.enabled"),
    ({"depth": {"enabled": False, "noise": 1.0}}, "navigation.depth"),
])
def test_a_bad_navigation_table_names_its_key(updates, field):
    from auvtrack.io.scenario import ScenarioError, find_scenario

    with pytest.raises(ScenarioError) as exc:
        find_scenario("paper_perturbed_geso").replace({"navigation": updates})
    assert exc.value.field == field and "\n" not in str(exc.value)
    with pytest.raises(ScenarioError, match="exclude each other"):
        find_scenario("paper_perturbed_geso").replace({"navigation": {}, "realism": {"noise": {"eta_std": 0.001}}})


@pytest.mark.slow
def test_auvtrack_run_of_a_scenario_on_navigation_writes_the_estimate_and_its_figure(tmp_path, capsys):
    import json

    from auvtrack.cli.main import main
    from auvtrack.io.results import load_result

    scenario = tmp_path / "nav.toml"
    scenario.write_text("""
[vehicle]
name = "paper-auv"
[mission]
waypoints = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 3.0, 0.0], [20.0, 10.0, 3.0, 1.0]]
until_rest = true
tail = 5.0
[controller]
T = 0.1
law = "sampled"
pd_eigenvalues = 0.9
[controller.observer]
order = 4
eigenvalues = 0.9
[plant]
kind = "rk4"
[navigation]
seed = 2
[navigation.usbl]
noise = 0.5
noise_per_range = 0.0
""")
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "max position estimate error [m]" in table and "USBL fixes rejected" in table
    metrics = json.loads((out / "metrics.json").read_text())
    res = load_result(out / "result.nc")
    err = np.linalg.norm(res.eta[:, :3] - res.eta_hat[:, :3], axis=1).max()
    assert metrics["navigation"]["max_position_estimate_error_m"] == pytest.approx(err, rel=1e-12)
    assert (out / "navigation.png").stat().st_size > 10_000


def test_a_benchmark_flies_its_draws_on_navigation_with_a_seed_per_draw():
    from auvtrack.io.scenario import find_scenario
    from auvtrack.studies.benchmark import _suite_json, run_draw, suite_from_dict

    sc = find_scenario("paper_perturbed_geso").replace({
        "plant.kind": "rk4", "controller.law": "sampled", "mission.duration": 20.0, "mission.until_rest": None,
        "mission.tail": None, "navigation": {"seed": 1}}).to_dict()
    spec = {"name": "nav", "draws": 3, "seed": 5, "scenarios": [{"name": "s", "scenario": sc}],
            "controllers": [{"name": "PD", "law": "sampled", "observer": None},
                            {"name": "PD + GESO", "law": "sampled", "observer": {"order": 4, "eigenvalues": 0.9}}],
            "uncertainty": {"mass": 0.1}}
    suite = suite_from_dict(spec, source="test")
    text = _suite_json(suite)
    a, b, again = run_draw(text, 0, 0), run_draw(text, 0, 1), run_draw(text, 0, 0)
    assert a == again                                          # a draw is reproducible
    assert a["controllers"][0]["max_position_error_m"] != b["controllers"][0]["max_position_error_m"]
    assert all(not c["failed"] for c in a["controllers"] + b["controllers"])
    from auvtrack.studies.benchmark import run_benchmark
    with pytest.raises(ConfigurationError) as exc:
        run_benchmark(suite_from_dict({**spec, "random": {"noise_position": 0.001}}, source="test"), workers=1)
    assert exc.value.field == "random.noise_position"


def _paper_mission_on_navigation(seed, navigation, hold=None):
    from auvtrack.io.scenario import find_scenario

    changes = {"plant.kind": "rk4", "controller.law": "sampled",
               "controller.observer": {"order": 4, "eigenvalues": 0.9}, "navigation": {**navigation, "seed": seed}}
    if hold:
        changes["mission.start_hold"] = hold
    inputs = find_scenario("paper_perturbed_geso").replace(changes).build()
    return simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})


USBL_05 = {"usbl": {"noise": 0.5, "noise_per_range": 0.0}}      # the case: a 1 Hz USBL of 0.5 m noise


@pytest.mark.parametrize("seed", [0, 1])
def test_the_paper_mission_completes_on_typical_sensors_and_the_estimate_stays_consistent(seed):
    res = _paper_mission_on_navigation(seed, USBL_05)
    m = res.metrics()
    # completes: never lost (the navigation suite's bound, 5 m), although it starts on an estimate off by the
    # filter's initial std (1 m per axis); once the filter has had 30 fixes, within the USBL's own noise, 0.5 m
    assert not res.diverged and m["max_position_error_m"] < 5.0
    err = np.linalg.norm(res.eta[:, :3] - res.eta_d[:, :3], axis=1)
    assert err[res.t >= 30.0].max() <= 0.5
    # the controller's feedback does not break the filter: along the closed loop's own truth, the horizontal
    # estimate error lies within 3 sigma of the filter's std in about 99.7 % of the steps (a Gaussian's share)
    e = res.eta[:, :2] - res.eta_hat[:, :2]
    inside = np.mean(np.abs(e) <= 3 * res.nav_std[:, :2])
    assert inside > 0.98


@pytest.mark.parametrize("seed", [0, 1])
def test_a_navigation_grade_heading_and_a_start_hold_meet_the_10_cm_target(seed):
    # the target, max position error vs truth <= 10 cm with the 1 Hz USBL of 0.5 m: not met with a MEMS
    # compass (docs/navigation.md), met with a 0.01 deg heading, a 1 mm/s DVL and a 180 s hold at the start in which
    # the filter averages the fixes down (sigma of N fixes: 0.5 m / sqrt(N))
    nav = {**USBL_05, "ahrs": {"heading_error": 1.75e-4, "heading_noise": 1.75e-4}, "dvl": {"noise": 0.001}}
    res = _paper_mission_on_navigation(seed, nav, hold=180.0)
    assert not res.diverged and res.metrics()["max_position_error_m"] <= 0.10


def test_the_shipped_navigation_scenario_is_its_example_and_flies_on_the_estimate():
    from importlib import resources
    from pathlib import Path

    from auvtrack.io.scenario import find_scenario

    shipped = (resources.files("auvtrack") / "data" / "scenarios" / "paper_navigation.toml").read_bytes()
    assert (Path(__file__).resolve().parents[1] / "examples" / "paper_navigation.toml").read_bytes() == shipped
    kwargs = find_scenario("paper_navigation").build().kwargs
    nav = kwargs["navigation"]
    assert nav.seed == 1 and (nav.suite.usbl.noise, nav.suite.usbl.noise_per_range) == (0.5, 0.0)
    assert nav.suite.dvl == SensorSuite().dvl                  # the rest is the typical suite
