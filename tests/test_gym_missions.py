"""Per-episode missions of the environments: the drawn way-points against the documented distribution, seeds
(new episodes, the same one bit for bit), the simulator's run of the drawn mission, the heading symmetry of
the dynamics, the registered ids, bad distributions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

gymnasium = pytest.importorskip("gymnasium")

import auvtrack.gym as ag  # noqa: E402
from auvtrack.errors import ConfigurationError, PlanningError  # noqa: E402
from auvtrack.gym.baselines import record_episode  # noqa: E402
from auvtrack.gym.missions import PRESETS, MissionBank, MissionDistribution, draw_waypoints  # noqa: E402
from auvtrack.sim.engine import simulate  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::numba.core.errors.NumbaIRAssumptionWarning")

PAPER = "paper_perturbed_geso"
#: the conditions switched off: the mission alone
CALM = dict(uncertainty=0.0, noise_eta=0.0, noise_nu=0.0, current_speed=0.0, start_position=0.0, start_heading=0.0)


def short(preset: str, seconds: float, **updates) -> MissionDistribution:
    """A registered distribution with episodes of ``seconds`` (tests that end quickly)."""
    return PRESETS[preset].model_copy(update={"duration": seconds, **updates})


def fly(env, seed: int, actions) -> list[np.ndarray]:
    """Observations and rewards of one episode from reset(seed), the actions in turn (zero after them)."""
    obs, info = env.reset(seed=seed)
    out = [obs, info["mission"]["waypoints"]]
    for k in range(env.unwrapped.steps):
        a = actions[k] if k < len(actions) else np.zeros(env.action_space.shape, dtype=np.float32)
        obs, reward, terminated, truncated, _ = env.step(a)
        out += [obs, np.array([reward])]
        if terminated or truncated:
            break
    return out


def heading(a, b) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), preset=st.sampled_from(sorted(PRESETS)),
       legs=st.tuples(st.integers(1, 4), st.integers(0, 3)), turn=st.floats(0.0, 180.0))
def test_the_drawn_way_points_follow_the_documented_distribution(seed, preset, legs, turn):
    dist = PRESETS[preset].model_copy(update={"legs": (legs[0], legs[0] + legs[1]), "turn": turn})
    W = draw_waypoints(dist, np.random.default_rng(seed))
    tol = 1e-9
    z0, z1 = W[0, 2], W[1, 2]
    assert W[0, :2].tolist() == W[1, :2].tolist() == [0.0, 0.0] and W[0, 3] == W[1, 3] == 0.0   # the dive
    assert dist.start_depth[0] - tol <= z0 <= dist.start_depth[1] + tol
    assert dist.dive[0] - tol <= z1 - z0 <= dist.dive[1] + tol
    ends = W[1::2] if dist.stops else W[1:]           # the way-points that end a leg (with stops, each 2nd)
    if dist.stops:
        mids = W[2::2]
        assert np.all(mids[:, 3] > 0) and np.all(ends[:, 3] == 0)
        np.testing.assert_allclose(mids[:, :3], (ends[:-1, :3] + ends[1:, :3]) / 2, atol=1e-9)  # half-way along
        speeds = mids[:, 3]
    else:
        speeds = ends[1:-1, 3]
        assert ends[-1, 3] == 0.0                     # the mission ends at rest
    n_legs = len(ends) - 1
    assert dist.legs[0] <= n_legs <= dist.legs[1]
    assert np.all((dist.speed[0] - tol <= speeds) & (speeds <= dist.speed[1] + tol))
    lengths = np.linalg.norm(np.diff(ends[:, :2], axis=0), axis=1)
    assert np.all((dist.leg_length[0] - 1e-9 <= lengths) & (lengths <= dist.leg_length[1] + 1e-9))
    psi = [heading(a, b) for a, b in zip(ends[:-1], ends[1:])]
    assert abs(psi[0]) < 1e-9                         # the first leg heads north: the episode turns the mission
    turns = [(b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(psi[:-1], psi[1:])]
    assert all(abs(t) <= math.radians(turn) + 1e-9 for t in turns)
    assert np.all(np.abs(np.diff(ends[:, 2])) <= dist.depth_change + 1e-9)   # each leg's depth change
    assert np.all((dist.depth_limits[0] - tol <= ends[1:, 2]) & (ends[1:, 2] <= dist.depth_limits[1] + tol))


@pytest.mark.parametrize("preset, scenario, seconds", [("tracking", PAPER, 60.0),
                                                       ("station_keeping", "bluerov2_station_keeping", 30.0)])
def test_seeds_change_the_mission_and_the_same_seed_repeats_it_bit_for_bit(preset, scenario, seconds):
    env = ag.AuvtrackEnv(scenario, randomize="missions", missions=short(preset, seconds))
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (200, env.action_space.shape[0])).astype(np.float32)
    first, again, other = fly(env, 3, actions), fly(env, 3, actions), fly(env, 4, actions)
    assert len(first) == len(again)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[1], other[1])     # another mission (way-points)
    assert not np.array_equal(first[0], other[0])     # and another start
    _, info = env.reset(seed=3)
    assert info["realism_seed"] != env.reset(seed=4)[1]["realism_seed"]     # other conditions


def test_the_vector_env_flies_the_single_envs_missions():
    dist = short("tracking", 20.0)
    n, steps = 3, 450                                 # 200 steps an episode: each vehicle resets twice
    vec = ag.AuvtrackVectorEnv(n, PAPER, randomize="missions", missions=dist)
    single = [ag.AuvtrackEnv(PAPER, randomize="missions", missions=dist) for _ in range(n)]
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (steps, n, 6)).astype(np.float32)
    obs, _ = vec.reset(seed=40)
    np.testing.assert_array_equal(obs, np.array([e.reset(seed=40 + i)[0] for i, e in enumerate(single)]))
    ended = [False] * n
    for k in range(steps):
        obs, rew, term, trunc, _ = vec.step(actions[k])
        for i, e in enumerate(single):
            if ended[i]:
                o, r, te, tr = e.reset()[0], 0.0, False, False
                ended[i] = False
            else:
                o, r, te, tr, _ = e.step(actions[k, i])
                ended[i] = te or tr
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
    assert len(set(vec._ep.mission[:, 0])) > 1        # the vehicles fly different bank entries


def _turned_reference(reference, alpha: float):
    """The reference turned about the vertical axis by alpha (an independent formula: R_z(alpha) on positions and
    velocities, alpha added to the heading)."""
    R = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])

    def turn(rows, add):
        out = np.array(rows, dtype=float)
        out[:, :2] = rows[:, :2] @ R.T
        out[:, 5] = rows[:, 5] + add
        return out

    return dataclasses.replace(reference, eta=turn(reference.eta, alpha), eta_dot=turn(reference.eta_dot, 0.0),
                               eta_ddot=turn(reference.eta_ddot, 0.0))


def test_a_zero_residual_episode_is_the_simulators_run_of_the_drawn_mission():
    env = ag.AuvtrackEnv(PAPER, randomize="missions", missions=short("tracking", 60.0))
    _, episode = record_episode(env, None, seed=8)
    _, info = env.reset(seed=8)
    mission = info["mission"]
    ep = env._ep
    reference = _turned_reference(ep.missions[mission["bank_entry"]][0], mission["heading_rad"])
    np.testing.assert_allclose(reference.eta[0, :3], mission["waypoints"][0, :3], atol=1e-12)
    res = simulate(reference, ep.vehicle, **{**ep.kwargs, "realism": info["realism"], "eta0": episode.eta[0],
                                             "progress": False})
    assert info["realism"].uncertainty is not None and info["realism"].noise is not None
    assert episode.steps == res.steps == 600 and not res.diverged
    for name in ("eta", "nu", "tau", "d_hat", "eta_d"):
        np.testing.assert_allclose(getattr(episode, name), getattr(res, name), rtol=1e-9, atol=1e-9, err_msg=name)


def test_a_mission_turned_about_the_vertical_is_flown_turned():
    # one bank entry: seeds differ in the heading alone; the dynamics do not depend on it (no current, no noise)
    env = ag.AuvtrackEnv(PAPER, randomize="missions", missions=short("tracking", 200.0, bank=1, **CALM))
    runs = []
    for seed in (1, 2):
        _, episode = record_episode(env, None, seed=seed)
        runs.append((episode, env.reset(seed=seed)[1]["mission"]["heading_rad"]))
    (a, alpha_a), (b, alpha_b) = runs
    turn = alpha_b - alpha_a
    assert abs(math.sin(turn / 2)) > 0.05
    R = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    np.testing.assert_allclose(a.eta[:, :2] @ R.T, b.eta[:, :2], atol=1e-6)      # x, y turned
    np.testing.assert_allclose(a.eta[:, 2:5], b.eta[:, 2:5], atol=1e-9)          # depth, roll, pitch: the same
    np.testing.assert_allclose(np.angle(np.exp(1j * (b.eta[:, 5] - a.eta[:, 5] - turn))), 0.0, atol=1e-9)
    np.testing.assert_allclose(a.nu, b.nu, atol=1e-7)                            # body-frame velocities
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-6)
    assert np.ptp(a.eta[:, 0]) + np.ptp(a.eta[:, 1]) > 10.0                      # the vehicle went somewhere


def test_the_preview_stays_inside_its_bound_on_every_drawn_mission():
    for preset, scenario in (("tracking", PAPER), ("station_keeping", "bluerov2_station_keeping")):
        env = ag.AuvtrackEnv(scenario, randomize="missions", missions=short(preset, 40.0))
        bound = env.observation_space.high[18:]
        for seed in range(4):
            obs, _ = env.reset(seed=seed)
            worst = np.abs(obs[18:])
            while True:
                obs, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
                worst = np.maximum(worst, np.abs(obs[18:]))
                if terminated or truncated:
                    break
            assert np.all(worst < bound), (preset, seed)


def test_the_registered_ids():
    env = gymnasium.make("auvtrack/Tracking-v1")
    assert env.unwrapped.config.distribution() == PRESETS["tracking"] and env.unwrapped.steps == 4000
    rov = gymnasium.make("auvtrack/StationKeeping-v1", missions={"duration": 30.0}).unwrapped
    assert rov.config.distribution() == PRESETS["station_keeping"].model_copy(update={"duration": 30.0})
    assert rov.steps == 600                                            # 30 s at 0.05 s, the id's other fields
    fixed = gymnasium.make("auvtrack/PaperMission-v0")                 # the paper's mission, every episode
    a, b = fixed.reset(seed=1)[0], fixed.reset(seed=2)[0]
    np.testing.assert_array_equal(a, b)
    assert "mission" not in fixed.reset(seed=1)[1]
    vec = ag.make_vector("auvtrack/Tracking-v1", 2, missions=short("tracking", 20.0))
    assert vec.reset(seed=0)[0].shape == (2, vec.single_observation_space.shape[0])


@pytest.mark.parametrize("options, key", [
    ({"randomize": "missions", "missions": {"legs": [3, 2]}}, "missions"),
    ({"randomize": "missions", "missions": {"speed": [0.0, 1.0]}}, "missions.speed.0"),
    ({"randomize": "missions", "missions": {"dive": [-1.0, 1.0]}}, "missions"),
    ({"randomize": "missions", "missions": {"start_depth": [0.0, 0.0], "dive": [60.0, 70.0]}}, "missions"),
    ({"randomize": "missions", "missions": {"altitude": 3.0}}, "missions.altitude"),
    ({"randomize": "missions", "missions": {"bank": 0}}, "missions.bank"),
    ({"missions": {"legs": [2, 3]}}, "(top level)"),
])
def test_a_bad_distribution_is_one_line_naming_its_key(options, key):
    with pytest.raises(ConfigurationError) as err:
        ag.AuvtrackEnv(PAPER, **options)
    message = str(err.value)
    assert err.value.field == key and "\n" not in message and message.startswith(f"auvtrack.gym: {key}")


def test_a_draw_the_planner_refuses_is_drawn_again_and_a_distribution_it_always_refuses_is_named():
    dist = PRESETS["tracking"]
    calls = []

    def picky(W):                                    # refuses the first draw of every entry
        calls.append(W)
        if len(calls) == 1:
            raise PlanningError("a leg the planner cannot fly", field="waypoints")
        return _reference_stub(W)

    reference, points = MissionBank(dist, picky, 10)[5]
    np.testing.assert_array_equal(points, draw_waypoints(dist, np.random.default_rng([dist.seed, 5, 1])))
    assert len(calls) == 2 and len(reference.t) == 11

    def never(W):
        raise PlanningError("a leg the planner cannot fly", field="waypoints")

    with pytest.raises(ConfigurationError, match="bank entry 0: 50 draws in a row the planner refused") as err:
        MissionBank(dist, never, 10)[0]
    assert err.value.field == "missions" and "cannot fly" in str(err.value)


def _reference_stub(W):
    """A reference of 5 samples at 0.1 s (the bank fits it to its length)."""
    from auvtrack.planning import mission_reference

    return mission_reference([[0, 0, 0], [0, 0, 1.0]], [0.0, 0.0], T=0.1, w_max=0.4)
