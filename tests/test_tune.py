"""auvtrack tune: the linearised loop with a wrong model against an ODE solver, the choice against the loop's
eigenvalues, a set with no robust choice, bad input, and the tuned scenario written and read back."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvtrack.errors import ConfigurationError
from auvtrack.io.scenario import Scenario, find_scenario, scenario_toml
from auvtrack.sim.realism import ParameterUncertainty
from auvtrack.studies.stability import ChannelPlant, _zoh, closed_loop_matrix, plant_matrices, spectral_radius
from auvtrack.studies.tune import TuneProblem, box_corners, robust_eigenvalues, tune, tuned_scenario_dict

T = 0.1


def _one_interval(channel: ChannelPlant, x0: np.ndarray, u: float) -> np.ndarray:
    """x'' = -a x' - b x + u over one interval, u held: integrated by scipy, not by the code under test."""
    def f(t, s):
        return [s[1], -channel.a * s[1] - channel.b * s[0] + u]
    return solve_ivp(f, (0.0, T), x0, rtol=1e-12, atol=1e-14).y[:, -1]


@pytest.mark.parametrize("prediction", [False, True])
def test_the_channel_under_a_wrong_model_matches_an_ode_solver(prediction):
    plant = ChannelPlant("plant", a=0.3, b=2.0)
    model = ChannelPlant("model", a=0.39, b=1.4)       # damping +30 %, stiffness -30 %
    mf = 1.25                                           # the model's inertia over the plant's
    P, G = plant_matrices("zoh", plant, T, prediction, model, mf)
    x0, gamma = np.array([0.7, -0.4]), 0.9
    # the compensator computes a force on its model: M_c (gamma + a_c v + b_c x), or with the prediction the
    # force that makes the model's velocity step by T gamma; the plant divides it by its own inertia (x mf)
    if prediction:
        Phi_c, Gam_c = _zoh(model, T)
        u_model = (x0[1] + T * gamma - Phi_c[1] @ x0) / Gam_c[1]
    else:
        u_model = gamma + model.a * x0[1] + model.b * x0[0]
    expected = _one_interval(plant, x0, mf * u_model)
    np.testing.assert_allclose(P @ x0 + G * gamma, expected, rtol=1e-9, atol=1e-12)


def test_the_prediction_on_an_exact_model_steps_the_velocity_by_T_gamma():
    channel = ChannelPlant("c", a=0.5, b=3.0)
    P, G = plant_matrices("zoh", channel, T, True, channel, 1.0)
    x0, gamma = np.array([0.2, 0.3]), -1.1
    assert (P @ x0 + G * gamma)[1] == pytest.approx(x0[1] + T * gamma, abs=1e-12)


def test_on_a_double_integrator_with_an_exact_model_the_loop_has_the_placed_eigenvalues():
    # separation: the PD's double eigenvalue and the observer's, nothing else (sampled law, ZOH, prediction)
    channel = ChannelPlant("double integrator")
    A = closed_loop_matrix(T, 0.7, 4, 0.6, plant="zoh", law="sampled", channel=channel, prediction=True,
                           controller_channel=channel, mass_factor=1.0)
    eig = np.linalg.eigvals(A)
    # a 5-fold eigenvalue is found to about eps**(1/5) ~ 1e-3 (its condition), a double one to ~1e-8
    assert np.sort(np.abs(eig - 0.7))[:2] == pytest.approx([0, 0], abs=1e-6)
    assert np.sort(np.abs(eig - 0.6))[:5] == pytest.approx([0] * 5, abs=5e-3)
    assert len(eig) == 7


@pytest.fixture(scope="module")
def paper_rk4():
    return find_scenario("paper_perturbed_geso").replace({"plant.kind": "rk4", "controller.law": "sampled"})


def test_the_choice_is_the_best_of_the_grid_over_the_models_it_tried(paper_rk4):
    unc = ParameterUncertainty(mass=0.2, linear_damping=0.2, weight=0.1, buoyancy=0.1)
    problem = TuneProblem(paper_rk4, unc, samples=3, runs=0, pd_grid=(0.9, 0.7), observer_grid=(0.8, 0.5))
    result = robust_eigenvalues(problem)
    from auvtrack.studies.tune import channel_models

    plant, models = channel_models(paper_rk4.build().vehicle, unc, 3, 0)
    assert result.models == len(models) == len(box_corners(unc)) + 3 == 2 ** 4 + 3   # mass, damping, W, B

    def worst(pd, obs, j):
        return max(spectral_radius(closed_loop_matrix(T, pd, 4, obs, plant="zoh", law="sampled", channel=plant[j],
                                                      prediction=True, controller_channel=c[j], mass_factor=mf[j]))
                   for c, mf in models)
    # brute force over the whole grid (every combination of per-channel PD choices)
    best = min((max(min(worst(pd, obs, j) for pd in (0.9, 0.7)) for j in range(6)), obs) for obs in (0.8, 0.5))
    assert result.worst_radius == pytest.approx(best[0], rel=1e-12)
    assert result.observer_eigenvalue == best[1]
    for j in range(6):
        assert result.channel_radius[j] == pytest.approx(worst(result.pd_eigenvalues[j], best[1], j), rel=1e-12)
    assert result.robust == (result.worst_radius <= 0.98)


def test_a_set_with_no_robust_choice_says_so_and_gives_the_closest(paper_rk4):
    # a near-deadbeat PD and observer with the model's inertia up to 1.9 times the plant's: every choice of this
    # grid has a loop that is unstable for some model of the set
    unc = ParameterUncertainty(mass=0.9, added_mass=0.9)
    problem = TuneProblem(paper_rk4, unc, samples=0, runs=0, pd_grid=(0.2, 0.1), observer_grid=(0.2, 0.1))
    result = robust_eigenvalues(problem)
    assert not result.robust
    assert result.worst_radius > 1.0
    assert result.pd_eigenvalues and result.observer_eigenvalue in (0.2, 0.1)


@pytest.mark.parametrize("change, field", [
    ({"margin": 0.0}, "margin"), ({"margin": 1.0}, "margin"), ({"samples": -1}, "samples"),
    ({"runs": 1.5}, "runs"), ({"current_speed": float("nan")}, "current_speed"),
    ({"noise_angle": -1e-3}, "noise_angle"), ({"pd_grid": (0.9, 1.2)}, "pd_grid"), ({"observer_grid": ()},
                                                                                  "observer_grid"),
])
def test_bad_tuning_problems_are_one_line_naming_the_field(paper_rk4, change, field):
    with pytest.raises(ConfigurationError) as exc:
        TuneProblem(paper_rk4, ParameterUncertainty(mass=0.1), **change)
    assert exc.value.field == field and "\n" not in str(exc.value) and "allowed" in str(exc.value)


def test_the_tuned_scenario_is_written_and_reads_back_with_the_choice(paper_rk4, tmp_path):
    unc = ParameterUncertainty(mass=0.1, added_mass=0.1)
    problem = TuneProblem(paper_rk4, unc, samples=0, runs=0, pd_grid=(0.8, 0.6), observer_grid=(0.7,),
                          clutch_grid=((10.0, 6.0), (1.0, 0.5)))
    result = tune(problem)
    assert len(result.clutch_trials) == 2
    assert (result.clutch_q, result.clutch_eps) in ((10.0, 6.0), (1.0, 0.5))
    worst = {(t["clutch_q"], t["clutch_eps"]): t["worst_max_position_error_m"] for t in result.clutch_trials}
    assert worst[(result.clutch_q, result.clutch_eps)] == min(worst.values())
    path = tmp_path / "tuned.toml"
    path.write_text(scenario_toml(tuned_scenario_dict(problem, result), header="tuned"))
    back = Scenario.from_dict(tomllib.loads(path.read_text()), source=str(path))
    assert back.control_law == "sampled"
    np.testing.assert_allclose(np.asarray(back.controller.pd_eigenvalues, dtype=float), result.pd_eigenvalues)
    obs = back.observer_settings
    assert obs.eigenvalues == result.observer_eigenvalue
    assert (obs.clutch_q, obs.clutch_eps) == (result.clutch_q, result.clutch_eps)
    # the start hold lets the worst mode tried decay a thousandfold (radius^n <= 1e-3 < radius^(n-1))
    n = round(result.start_hold / T)
    assert result.start_hold > 0 and back.mission.start_hold == pytest.approx(result.start_hold)
    assert result.worst_radius ** n <= 1e-3 < result.worst_radius ** (n - 1)
    # the rest of the scenario is the one tuned for
    assert back.plant.kind == "rk4" and back.mission.model_copy(update={"start_hold": None}) == paper_rk4.mission
    # asked for no hold, the tuned scenario has none
    none = tune(TuneProblem(paper_rk4, unc, samples=0, runs=0, pd_grid=(0.8,), observer_grid=(0.7,),
                            clutch_grid=((1.0, 0.5),), start_hold=0.0))
    assert none.start_hold == 0.0 and "start_hold" not in tuned_scenario_dict(problem, none)["mission"]


def test_the_euler_channel_under_a_wrong_model_is_one_forward_euler_step():
    plant, model, mf = ChannelPlant("p", a=0.3, b=2.0), ChannelPlant("m", a=0.39, b=1.4), 1.25
    P, G = plant_matrices("euler", plant, T, False, model, mf)
    x, v, gamma = 0.7, -0.4, 0.9
    u = mf * (gamma + model.a * v + model.b * x)          # the model's compensating force over the plant's inertia
    expected = [x + T * v, v + T * (-plant.a * v - plant.b * x + u)]
    np.testing.assert_allclose(P @ [x, v] + G * gamma, expected, rtol=1e-14)


def test_the_box_corners_are_every_sign_of_what_the_channels_depend_on():
    unc = ParameterUncertainty(mass=0.3, added_mass=0.2, quadratic_damping=0.5, weight=0.1, cg_offset=0.002)
    corners = box_corners(unc)
    assert len(corners) == 2 ** 3 * 2           # mass, added mass, weight; the CG's height up and down
    seen = {(c["mass"], c["added_mass"][0], c["weight"], c["cg_offset"][2]) for c in corners}
    assert seen == {(m, a, w, z) for m in (0.7, 1.3) for a in (0.8, 1.2) for w in (0.9, 1.1) for z in (-0.002, 0.002)}
    assert all(np.all(c["quadratic_damping"] == 1.0) for c in corners)      # nothing of it at rest


def test_tuning_for_a_discrete_plant_is_refused(paper_rk4):
    with pytest.raises(ConfigurationError) as exc:
        TuneProblem(paper_rk4.replace({"plant.kind": "euler"}), ParameterUncertainty(mass=0.1))
    assert exc.value.field == "plant" and "rk4" in str(exc.value)


@pytest.mark.parametrize("argv, flag", [(["--samples", "-1"], "--samples"), (["--margin", "1.5"], "--margin"),
                                        (["--current", "nan"], "--current"), (["--start-hold", "-2"], "--start-hold"),
                                        (["--plant", "euler"], "--plant")])
def test_the_cli_names_the_flag_that_was_wrong(argv, flag, capsys):
    from auvtrack.cli.main import main

    assert main(["tune", *argv, "--runs", "0"]) == 2
    err = [x for x in capsys.readouterr().err.strip().splitlines() if "auvtrack: compiling " not in x]
    assert len(err) == 1 and err[0].startswith(f"auvtrack tune: error: {flag}")
