"""The start hold (``simulate(start_hold=...)``, ``mission.start_hold``): the vehicle holds its start pose under
control before the mission.  Checked against physics (an equilibrium stays one; an unknown net weight moves the
vehicle by F T^2 / 2m in the first interval and the observer learns the force), the time axis, the mission's
metrics apart from the hold's, and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import ArrayReference, hold_reference, smooth_reference

from auvtrack.control.settings import ObserverSettings
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.io.scenario import find_scenario
from auvtrack.sim.disturbances import Step
from auvtrack.sim.engine import simulate
from auvtrack.studies.benchmark import run_metrics, run_steps
from auvtrack.studies.tune import start_hold_for

GESO = ObserverSettings(order=4, eigenvalues=0.8, clutch_q=1.0, clutch_eps=0.0)


def _fly(vehicle, hold, **kw):
    return simulate(smooth_reference(duration=120.0), vehicle, plant="rk4", law="sampled", pd_eigenvalues=0.3,
                    observer=GESO, tail=5.0, start_hold=hold, **kw)


def test_a_hold_is_the_mission_after_a_rest_at_its_start(paper_auv):
    # the definition, built independently: the same reference preceded by H s at rest at its first sample, flown
    # from the start, is the held run; the held result is its part from the mission's start, the hold its part before
    light = dataclasses.replace(paper_auv, weight=0.95 * paper_auv.weight, buoyancy=1.03 * paper_auv.buoyancy)
    ref, H, nh = smooth_reference(duration=120.0), 5.0, 50
    ext = ArrayReference(ref.T, np.arange(len(ref.t) + nh) * ref.T,
                         np.vstack([np.repeat(ref.eta[:1], nh, axis=0), ref.eta]),
                         *(np.vstack([np.zeros((nh, 6)), a]) for a in (ref.eta_dot, ref.eta_ddot)))
    rng = np.random.default_rng(3)
    n = nh + len(ref.t) - 1 + 50
    grids = {"noise_eta": rng.normal(0, 1e-3, (n, 6)), "noise_nu": rng.normal(0, 1e-3, (n, 6)),
             "current_ned": np.tile([0.05, -0.08, 0.0], (n, 1)), "controller_vehicle": light,
             "disturbance": Step([0, 15.0, 0, 0, 0, 3.0], start=-math.inf)}
    common = dict(plant="rk4", law="sampled", pd_eigenvalues=0.3, observer=GESO, tail=5.0, **grids)
    whole = simulate(ext, paper_auv, **common)
    held = simulate(ref, paper_auv, start_hold=H, **common)
    assert held.t[0] == 0.0 and held.steps == whole.steps - nh
    np.testing.assert_array_equal(held.eta, whole.eta[nh:])
    np.testing.assert_array_equal(held.tau, whole.tau[nh:])
    np.testing.assert_array_equal(held.d_hat, whole.d_hat[nh:])
    np.testing.assert_array_equal(held.hold["d_hat_at_start"], whole.d_hat[nh - 1])
    e = np.linalg.norm(whole.eta[:, :3] - whole.eta_d[:, :3], axis=1)
    assert held.hold["max_position_error_m"] == pytest.approx(e[:nh + 1].max(), rel=1e-12)
    assert held.metrics()["max_position_error_m"] == pytest.approx(e[nh:].max(), rel=1e-12)
    assert held.metrics()["start_hold"]["seconds"] == pytest.approx(H) and "start_hold" not in whole.metrics()


def test_a_hold_at_an_equilibrium_stays_there(paper_auv):
    # exact model, no disturbance: at rest at its reference the vehicle stays there, the observer sees nothing
    res = simulate(hold_reference(duration=20.0), paper_auv, plant="rk4", law="sampled", pd_eigenvalues=0.3,
                   observer=GESO, tail=0.0, start_hold=5.0)
    assert res.hold["max_position_error_m"] < 1e-12 and res.metrics()["max_position_error_m"] < 1e-12
    np.testing.assert_allclose(res.hold["d_hat_at_start"], 0.0, atol=1e-9)


def test_an_unknown_net_weight_is_met_in_the_hold_and_learnt_before_the_mission(paper_auv):
    # the controller believes the vehicle 10 % lighter than it is: a net downward force F = 0.1 W it does not know
    light = dataclasses.replace(paper_auv, weight=0.9 * paper_auv.weight)
    F = paper_auv.weight - light.weight
    m33 = (paper_auv.M_RB + paper_auv.M_A)[2, 2]
    first_interval = F * 0.1 ** 2 / (2 * m33)            # before any feedback acts (damping: < 1 % less)
    cold, held = _fly(paper_auv, 0.0, controller_vehicle=light), _fly(paper_auv, 10.0, controller_vehicle=light)
    assert held.hold["max_position_error_m"] >= 0.98 * first_interval
    # the mission starts with the vehicle at rest at its reference and the force estimated (the estimate is the
    # force on the controller's sampled model: within 1 % of F)
    assert np.linalg.norm(held.eta[0, :3] - held.eta_d[0, :3]) < 1e-4 and np.abs(held.nu[0]).max() < 1e-4
    assert held.hold["d_hat_at_start"][2] == pytest.approx(F, rel=0.01)
    def first_seconds(res):                               # the mission's start, where the cold start meets F
        return np.linalg.norm(res.eta[:51, :3] - res.eta_d[:51, :3], axis=1).max()
    assert first_seconds(cold) >= 0.98 * first_interval
    assert first_seconds(held) < first_seconds(cold) / 100
    assert run_metrics(held, 10.0)["start_hold_max_position_error_m"] == held.hold["max_position_error_m"]
    assert run_metrics(cold, 10.0)["start_hold_max_position_error_m"] == 0.0


def test_the_disturbance_is_a_function_of_time_and_the_grids_cover_the_hold(paper_auv):
    d = Step([20.0, 0, 0, 0, 0, 0], start=-8.0)         # acts from 8 s before the mission
    held = _fly(paper_auv, 10.0, disturbance=d)
    assert held.d[0, 0] == 20.0                            # the mission's d(t) from t = 0
    assert held.hold["d_hat_at_start"][0] == pytest.approx(20.0, rel=0.01)
    steps = 100 + held.steps                               # the hold's 100 steps, then the mission's
    noise = np.zeros((steps, 6))
    with_noise = _fly(paper_auv, 10.0, disturbance=d, noise_eta=noise, noise_nu=noise)
    np.testing.assert_array_equal(with_noise.eta, held.eta)
    with pytest.raises(ConfigurationError, match=r"start hold") as err:
        _fly(paper_auv, 5.0, noise_eta=np.zeros((held.steps, 6)))
    assert err.value.field == "noise_eta"


def test_a_run_that_diverges_in_the_hold_returns_the_hold(paper_auv):
    res = _fly(paper_auv, 5.0, disturbance=Step([1e12, 0, 0, 0, 0, 0], start=-math.inf))
    assert res.diverged and res.hold["diverged"] and res.t[0] < 0
    assert res.message.startswith("during the start hold of 5 s")
    m = res.metrics()
    assert m["failed"] and m["max_position_error_m"] == math.inf


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, True, "5"])
def test_a_bad_hold_names_itself(paper_auv, bad):
    with pytest.raises(ConfigurationError, match="start_hold") as err:
        _fly(paper_auv, bad)
    assert err.value.field == "start_hold"


def test_the_scenario_key_reaches_the_run_and_the_step_count():
    base = find_scenario("paper_nominal")
    held = base.replace({"mission.start_hold": 12.0})
    assert held.simulate_kwargs()["start_hold"] == 12.0 and base.simulate_kwargs()["start_hold"] == 0.0
    assert "12 s start hold" in held.summary()
    assert run_steps(held.build()) == run_steps(base.build()) + 120
    assert "start_hold" not in base.to_dict()["mission"]          # unset stays unset in written scenarios
    for bad in (-1.0, "x"):
        with pytest.raises(AuvtrackError, match=r"mission\.start_hold"):
            base.replace({"mission.start_hold": bad})
    with pytest.raises(AuvtrackError, match=r"mission\.start_hold.*path-following"):
        find_scenario("remus100_survey").replace({"mission.start_hold": 5.0})


@pytest.mark.parametrize("radius, expected", [(0.5, 1.0), (0.9, 6.6), (0.999, 690.5)])
def test_the_tuned_hold_lets_the_slowest_mode_decay_a_thousandfold(radius, expected):
    # radius^n <= 1e-3 for the first whole n: n = ceil(ln 1e-3 / ln radius), then n T
    n = math.ceil(math.log(1e-3) / math.log(radius))
    assert radius ** n <= 1e-3 < radius ** (n - 1)
    assert start_hold_for(radius, 0.1) == pytest.approx(n * 0.1) == pytest.approx(expected)
    assert start_hold_for(1.0, 0.1) == start_hold_for(1.2, 0.1) == 0.0


def test_the_hold_is_kept_in_the_result_file_and_shown_in_the_table(paper_auv, tmp_path):
    from auvtrack.io.results import compare_metrics, load_result, save_result

    light = dataclasses.replace(paper_auv, weight=0.9 * paper_auv.weight)
    held, cold = _fly(paper_auv, 3.0, controller_vehicle=light), _fly(paper_auv, 0.0, controller_vehicle=light)
    save_result(held, tmp_path / "held.nc")
    save_result(cold, tmp_path / "cold.nc")
    back, back_cold = load_result(tmp_path / "held.nc"), load_result(tmp_path / "cold.nc")
    assert back.hold == held.hold and back_cold.hold == {}
    lines = compare_metrics({"held": back, "cold": back_cold}).splitlines()
    row = next(line for line in lines if line.startswith("max position error in the hold"))
    assert row.split()[-2:] == [f"{held.hold['max_position_error_m']:.4g}", "-"]
    assert next(line for line in lines if line.startswith("start hold")).split()[-2:] == ["3", "0"]
