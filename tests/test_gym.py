"""The Gymnasium environments: gymnasium's own checker, seeding, the vector env against N single ones,
the zero residual against the simulator, the reward against the benchmark's metrics, bad options."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import auvtrack.gym as ag  # noqa: E402
from auvtrack.errors import ConfigurationError  # noqa: E402
from auvtrack.gym.baselines import record_episode, run_baselines  # noqa: E402
from auvtrack.io.scenario import find_scenario  # noqa: E402
from auvtrack.sim.engine import simulate  # noqa: E402
from auvtrack.studies.benchmark import run_metrics  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::numba.core.errors.NumbaIRAssumptionWarning")

PAPER = "paper_perturbed_geso"
#: the paper's mission with noise and a varying current (the paper's law on its Euler plant diverges within
#: 120 s with a model 2 % off: the model's uncertainty is flown by the BlueROV2 below)
REALISM = {"seed": 7, "noise": {"eta_std": [0.002, 0.002, 0.002, 0.0002, 0.0002, 0.0002], "nu_std": 0.001},
           "current": {"mean": [0.1, 0.05, 0.0], "std": 0.01, "time_constant": 60.0}}


def cut(scenario, seconds: float, **updates):
    """The scenario's first ``seconds`` of mission (its tail and until_rest dropped), with ``updates`` by key path."""
    from auvtrack.io.scenario import Scenario

    data = scenario.to_dict()
    data["mission"].pop("tail", None)
    data["mission"].update(until_rest=False, duration=seconds)
    return Scenario.from_dict(data, source=scenario.source).replace(updates)


@pytest.fixture(scope="module")
def paper():
    return find_scenario(PAPER)


@pytest.fixture(scope="module")
def noisy(paper):
    # the first 120 s: episodes that end within a test
    return cut(paper, 120.0, realism=REALISM)


@pytest.fixture(scope="module")
def rov():
    # the BlueROV2 Heavy on its thrusters, continuous plant, a 2 s start hold, the first 40 s, its controller's
    # model 20 % off
    return cut(find_scenario("bluerov2_station_keeping"), 40.0, **{
        "mission.start_hold": 2.0, "realism.uncertainty": {"mass": 1.2, "damping": 0.8, "restoring": 1.0}})


@pytest.mark.parametrize("env_id, action", [("auvtrack/Tracking-v1", "tau"), ("auvtrack/Tracking-v1", "residual"),
                                            ("auvtrack/PaperMission-v0", "residual"),
                                            ("auvtrack/StationKeeping-v1", "tau"),
                                            ("auvtrack/StationKeeping-v1", "thrusters"),
                                            ("auvtrack/StationKeeping-v1", "residual")])
@pytest.mark.slow
def test_gymnasium_check_env_passes(env_id, action):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, action=action, observe_disturbance=action == "residual")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert len(ag.observation_names(5, action == "residual")) == obs.shape[0]


def test_the_vector_env_passes_gymnasiums_vector_api():
    env = gymnasium.make_vec("auvtrack/Tracking-v1", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(env, ag.AuvtrackVectorEnv) and env.num_envs == 3
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, rew, term, trunc, _ = env.step(env.action_space.sample())
    assert obs.shape == (3, env.single_observation_space.shape[0]) and rew.shape == term.shape == trunc.shape == (3,)


def _simulated(scenario, realism_seed, **kwargs):
    """The simulator's run of ``scenario`` with its realism drawn from ``realism_seed`` (an episode's), kwargs over."""
    inputs = scenario.build()
    given = dict(inputs.kwargs)
    given["realism"] = dataclasses.replace(given["realism"], seed=realism_seed)
    return simulate(inputs.reference, inputs.vehicle, **{**given, **kwargs})


def _fly(env, actions):
    """The observations, rewards and ends of a run of ``actions`` from reset(seed=11), resetting at each end."""
    obs, _ = env.reset(seed=11)
    out = [obs]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append(np.concatenate([np.ravel(obs), np.ravel(r), np.ravel(te), np.ravel(tr)]))
        if np.ndim(te) == 0 and (te or tr):
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_the_same_seed_gives_the_same_episodes_and_another_seed_others(noisy):
    env = ag.AuvtrackEnv(noisy, action="residual")
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (1500, 6)).astype(np.float32)  # past the 1200-step end
    first, again = _fly(env, actions), _fly(env, actions)
    assert len(first) == len(again) > len(actions)               # an episode ended and the next one began
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    _, info11 = env.reset(seed=11)
    _, info12 = env.reset(seed=12)
    assert info11["realism_seed"] != info12["realism_seed"]


def test_the_vector_env_equals_n_single_envs_stepped_one_by_one(noisy):
    n, steps = 3, 1300                                           # at most 1200 steps an episode
    vec = ag.AuvtrackVectorEnv(n, noisy, action="residual")
    single = [ag.AuvtrackEnv(noisy, action="residual") for _ in range(n)]
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (steps, n, 6)).astype(np.float32)
    obs, _ = vec.reset(seed=20)
    single_obs = [e.reset(seed=20 + i)[0] for i, e in enumerate(single)]
    np.testing.assert_array_equal(obs, np.array(single_obs))
    ended, resets = [False] * n, 0
    for k in range(steps):
        obs, rew, term, trunc, _ = vec.step(actions[k])
        for i, e in enumerate(single):
            if ended[i]:                                         # NEXT_STEP: this step is the reset
                o, r, te, tr = e.reset()[0], 0.0, False, False
                ended[i], resets = False, resets + 1
            else:
                o, r, te, tr, _ = e.step(actions[k, i])
                ended[i] = te or tr
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
    assert resets >= n                                           # every vehicle began a new episode


def test_a_law_with_a_state_of_its_own_has_it_per_vehicle(paper):
    # PID's integrators live in its record: with nothing randomized, the vehicles still each have their own
    scenario = cut(paper, 30.0)
    vec = ag.AuvtrackVectorEnv(2, scenario, law="pid", randomize="none")
    single = [ag.AuvtrackEnv(scenario, law="pid", randomize="none") for _ in range(2)]
    actions = np.random.default_rng(2).uniform(-0.05, 0.05, (300, 2, 6)).astype(np.float32)
    actions[:, 1] *= -1.0                                        # the two vehicles fly apart
    vec.reset(seed=0)
    for i, e in enumerate(single):
        e.reset(seed=i)
    for k in range(300):
        obs, _, term, trunc, _ = vec.step(actions[k])
        for i, e in enumerate(single):
            np.testing.assert_array_equal(obs[i], e.step(actions[k, i])[0])
        if np.any(term | trunc):
            break
    assert k >= 50 and not np.array_equal(obs[0], obs[1])     # (PID loses the paper mission at 7 s here)


def test_the_vector_env_keeps_its_generators_and_refuses_a_step_before_reset(noisy):
    vec = ag.AuvtrackVectorEnv(2, noisy)
    with pytest.raises(ConfigurationError, match="reset"):
        vec.step(np.zeros((2, 6)))
    seeds = []
    for seed in (3, None, 3, None):
        vec.reset(seed=seed)
        seeds.append(vec._infos()["realism_seed"].tolist())
    assert seeds[0] == seeds[2] and seeds[1] == seeds[3] and seeds[0] != seeds[1]
    for bad in (1.5, -1, [1], "a"):
        with pytest.raises(ConfigurationError, match="seed"):
            vec.reset(seed=bad)
    with pytest.raises(ConfigurationError, match="action"):
        vec.step(np.zeros(6))


def test_a_zero_residual_is_the_simulators_run_and_the_return_its_benchmark_metrics(noisy):
    env = ag.AuvtrackEnv(noisy, action="residual")
    ret, episode = record_episode(env, None, seed=5)
    res = _simulated(noisy, episode.settings["realism_seed"])
    assert not res.diverged and episode.steps == res.steps == 1200
    np.testing.assert_allclose(episode.eta, res.eta, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.nu, res.nu, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.tau, res.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.d_hat, res.d_hat, rtol=1e-9, atol=1e-9)
    # the default reward: minus iae_position + the attitude's iae + 1e-6 control energy + 1e-4 total variation
    m = run_metrics(res, 10.0)
    err = res.eta - res.eta_d
    att = np.linalg.norm((err[1:, 3:] + np.pi) % (2 * np.pi) - np.pi, axis=1)
    expected = -(m["iae_position_m_s"] + att.sum() * res.T + 1e-6 * m["control_energy"]
                 + 1e-4 * m["tau_total_variation"])
    assert ret == pytest.approx(expected, rel=1e-9)


def test_thrusters_and_a_start_hold_a_zero_residual_is_the_simulators_run(rov):
    env = ag.AuvtrackEnv(rov, action="residual")
    _, episode = record_episode(env, None, seed=0)
    res = _simulated(rov, episode.settings["realism_seed"])
    assert res.hold["seconds"] == pytest.approx(2.0) and episode.steps == res.steps == 800
    np.testing.assert_allclose(episode.eta, res.eta, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.tau, res.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.pwm, res.pwm, rtol=1e-9, atol=1e-9)


def test_a_drawn_thruster_fault_is_the_simulators_fault_unknown_to_the_controller(rov):
    from auvtrack.model.thrusters import ThrusterFault

    env = ag.AuvtrackEnv(rov, action="residual", fault_probability=1.0)
    _, episode = record_episode(env, None, seed=4)
    _, info = env.reset(seed=4)
    fault = info["fault"]
    assert 0 <= fault["start_s"] <= 40.0 and 0 <= fault["factor"] <= 0.5
    res = _simulated(rov, info["realism_seed"], thrusters=dataclasses.replace(rov.thruster_settings, faults=(
        ThrusterFault(fault["thruster"], fault["start_s"] + 2.0, fault["factor"], known=False),)))   # after the hold
    np.testing.assert_allclose(episode.eta, res.eta, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(episode.pwm, res.pwm, rtol=1e-9, atol=1e-9)
    without = _simulated(rov, info["realism_seed"])
    assert not np.allclose(without.eta, res.eta, atol=1e-6)       # the fault changed the run


def test_pulse_widths_fly_the_thrusters(rov):
    # full forward on the four horizontal thrusters' commands, neutral on the rest: the vehicle moves
    env = ag.AuvtrackEnv(rov, action="thrusters")
    env.reset(seed=0)
    assert env.action_space.shape == (8,)
    for _ in range(20):
        env.step(np.zeros(8, dtype=np.float32))
    np.testing.assert_allclose(env.pulse_widths(), 1500.0)      # a command of 0: the neutral pulse width (T200)
    env.step(np.ones(8, dtype=np.float32))
    np.testing.assert_allclose(env.pulse_widths(), 1900.0)


def test_the_baselines_fly_the_same_episodes_as_the_simulator(noisy):
    rows = run_baselines(noisy, laws=["paper"], seeds=[3])
    (row,) = rows
    m = run_metrics(_simulated(noisy, row["realism_seed"]), 10.0)
    for key in ("max_position_error_m", "rms_position_error_m", "iae_position_m_s", "control_energy",
                "tau_total_variation", "max_yaw_error_rad"):
        assert row[key] == pytest.approx(m[key], rel=1e-9), key
    assert row["failed"] is False and row["status"] == "mission completed"


def test_an_episode_that_loses_its_reference_terminates_with_the_rest_of_the_mission_as_its_penalty(paper):
    env = ag.AuvtrackEnv(paper, action="tau")
    env.reset(seed=0)
    push = np.array([1, 0, 0, 0, 0, 0], dtype=np.float32)         # full surge force, nothing else
    for _ in range(env.steps):
        _, r, terminated, truncated, info = env.step(push)
        if terminated:
            break
    assert terminated and not truncated and info["status"].startswith("lost")
    T, rest = env.T, env.steps - info["step"]
    assert r <= -(10.0 + 1.0) * T * rest                         # the loss bounds (10 m, 1 rad) for every step left
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(push)
    env.reset(seed=0)
    with pytest.raises(ConfigurationError, match="action"):
        env.step(np.zeros(5))


@pytest.mark.parametrize("options, key", [({"action": "fly"}, "action"), ({"preview": 100, "preview_stride": 100},
                                                                          "preview"),
                                          ({"reward": {"effort": -1.0}}, "reward.effort"),
                                          ({"reward": {"speed": 1.0}}, "reward.speed"), ({"colour": "red"}, "colour"),
                                          ({"law": "nope"}, "law"), ({"action": "thrusters"}, "action"),
                                          ({"action": "tau", "observe_disturbance": True}, "observe_disturbance"),
                                          ({"tau_scale": [1, 1, 1, 1, 1, 0]}, "tau_scale.5"),
                                          ({"randomize": "everything"}, "randomize"),
                                          ({"fault_probability": 0.5}, "fault_probability"),
                                          ({"fault_probability": 2.0}, "fault_probability")])
def test_a_bad_option_is_one_line_naming_its_key(paper, options, key):
    with pytest.raises(ConfigurationError) as exc:
        ag.AuvtrackEnv(cut(paper, 60.0), **options)
    assert exc.value.field == key and "\n" not in str(exc.value) and key.split(".")[0] in str(exc.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_action_is_the_agents_error_and_changes_nothing(paper, bad):
    """A NaN passes a clip to [-1, 1]; it must not end the episode as a diverged plant (nor reset a vector env's
    vehicle): it is refused, named, and the episode goes on as if it had not been sent."""
    env = ag.AuvtrackEnv(cut(paper, 20.0), action="residual")
    twin = ag.AuvtrackEnv(cut(paper, 20.0), action="residual")
    for e in (env, twin):
        e.reset(seed=3)
    zero = np.zeros(6, dtype=np.float32)
    for _ in range(5):
        env.step(zero)
        twin.step(zero)
    action = zero.copy()
    action[2] = bad
    with pytest.raises(ConfigurationError, match=r"an action is not finite .*entries \[2\]\); allowed: finite") as exc:
        env.step(action)
    assert exc.value.field == "action"
    for _ in range(5):                                            # unchanged: the twin never saw the bad action
        got, want = env.step(zero), twin.step(zero)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1] == want[1] and got[2] == want[2] == False   # noqa: E712
    venv = ag.AuvtrackVectorEnv(3, cut(paper, 20.0), action="residual")
    venv.reset(seed=3)
    before = venv.states()["eta"]
    actions = np.zeros((3, 6), dtype=np.float32)
    actions[1, 4] = bad
    with pytest.raises(ConfigurationError, match=r"an action of vehicle 1 is not finite") as exc:
        venv.step(actions)
    np.testing.assert_array_equal(venv.states()["eta"], before)


@pytest.mark.parametrize("options", [{"action": "residual", "residual_scale": 1e300},
                                     {"action": "tau", "tau_scale": [1e200] * 6}])
def test_scales_whose_reward_would_overflow_are_refused(paper, options):
    with pytest.raises(ConfigurationError, match="overflows; allowed: scales whose squares stay finite") as exc:
        ag.AuvtrackEnv(cut(paper, 20.0), **options)
    assert exc.value.field == ("residual_scale" if "residual_scale" in options else "tau_scale")
    assert "\n" not in str(exc.value)


def test_an_episode_that_redraws_only_series_is_the_simulators_prepared_run():
    """A reset that redraws only the realism's noise and current keeps the scenario's controller and models and
    draws the series itself (1.2 ms of prepare_run a vehicle saved): the same series, bit for bit, as
    prepare_run draws for that seed, and the same records."""
    from auvtrack.sim.engine import prepare_run

    env = ag.AuvtrackEnv("bluerov2_station_keeping")
    ep = env._ep
    realism = ep.kwargs["realism"]
    assert realism is not None and realism.uncertainty is None and ep._draws_only_series(realism)
    # the shipped scenario's current has no random part: give it one, so that the series differ by seed
    realism = dataclasses.replace(realism, current=dataclasses.replace(realism.current, std=np.array([0.05, 0.05, 0.01])))
    for seed in (1, 7, 123):
        drawn = dataclasses.replace(realism, seed=seed)
        light = ep._with_series(drawn)
        full = prepare_run(ep.reference, ep.vehicle, **{**ep.kwargs, "realism": drawn})
        for name in ("noise_eta", "noise_nu", "current", "eta0", "nu0", "ref_eta", "d"):
            np.testing.assert_array_equal(getattr(light, name), getattr(full, name), err_msg=name)
        assert repr(light.ctrl) == repr(full.ctrl) and repr(light.actp) == repr(full.actp)
    assert np.any(ep._with_series(dataclasses.replace(realism, seed=1)).current
                  != ep._with_series(dataclasses.replace(realism, seed=2)).current)   # the draw is the seed's


def test_the_unused_action_of_a_vehicle_that_resets_may_be_anything(paper):
    """In the vector env a vehicle whose episode ended is reset by the next step, which ignores its action: a NaN
    there is no error (an agent's output for a finished episode), a NaN for a running vehicle still is."""
    venv = ag.AuvtrackVectorEnv(2, cut(paper, 2.0), action="residual", preview=1, preview_stride=5)
    venv.reset(seed=0)
    zero = np.zeros((2, 6), dtype=np.float32)
    done = np.zeros(2, dtype=bool)
    while not done.any():
        _, _, terminated, truncated, _ = venv.step(zero)
        done = terminated | truncated
    actions = zero.copy()
    actions[done] = np.nan
    venv.step(actions)                                    # the ended vehicles reset; their NaN is unused
    actions = zero.copy()
    actions[0, 0] = np.nan
    with pytest.raises(ConfigurationError, match="an action of vehicle 0 is not finite"):
        venv.step(actions)
