"""Reinforcement learning on the compiled simulator: Gymnasium environments with the paper's controller as baseline.

    import gymnasium, auvtrack.gym
    env = gymnasium.make("auvtrack/Tracking-v1", action="residual")
    vec = auvtrack.gym.AuvtrackVectorEnv(1024, "paper_perturbed_geso")

Registered ids (each takes any scenario as ``scenario=`` and the options of
:class:`~auvtrack.gym.config.EnvConfig`):

``auvtrack/Tracking-v1``
    The paper's vehicle, plant, controller and disturbance (``paper_perturbed_geso``) on a
    new mission every episode: way-points, speeds, heading, start pose, current, sensor
    noise and a 1 % model error drawn from ``reset(seed=)``'s generator
    (:data:`auvtrack.gym.missions.PRESETS` ``["tracking"]``, 400 s episodes).
``auvtrack/StationKeeping-v1``
    A BlueROV2 Heavy on its eight thrusters (``bluerov2_station_keeping``, continuous plant):
    short moves that end at rest with turns on the spot, in a current of up to 0.3 m/s,
    with sensor noise and a 10 % model error, drawn per episode (``PRESETS["station_keeping"]``,
    120 s episodes).
``auvtrack/PaperMission-v0``
    The paper's mission (Table I) with its disturbance, the same in every episode: for
    evaluation and comparison with the paper.
``auvtrack/Tracking-v0``, ``auvtrack/StationKeeping-v0``
    The fixed missions of the shipped scenarios (the ids before per-episode missions;
    gymnasium says that a newer version exists).

:mod:`auvtrack.gym.env` documents the observation, the actions and the reward;
:mod:`auvtrack.gym.baselines` flies the classical laws through the same episodes.
Needs ``pip install 'auvtrack[gym]'``.
"""

from __future__ import annotations

from auvtrack.optional import require

require("gymnasium", "gym", "the reinforcement-learning environments")

import gymnasium  # noqa: E402

from auvtrack.gym.config import EnvConfig, RewardWeights  # noqa: E402
from auvtrack.gym.env import AuvtrackEnv, AuvtrackVectorEnv, observation_names  # noqa: E402
from auvtrack.gym.missions import PRESETS, MissionDistribution  # noqa: E402

__all__ = ["AuvtrackEnv", "AuvtrackVectorEnv", "EnvConfig", "RewardWeights", "MissionDistribution", "PRESETS",
           "observation_names", "IDS", "make_vector"]

#: the registered environments: their scenario and options
IDS = {"auvtrack/Tracking-v1": {"scenario": "paper_perturbed_geso", "randomize": "missions",
                                "mission_preset": "tracking"},
       "auvtrack/StationKeeping-v1": {"scenario": "bluerov2_station_keeping", "randomize": "missions",
                                      "mission_preset": "station_keeping"},
       "auvtrack/PaperMission-v0": {"scenario": "paper_perturbed_geso", "randomize": "none"},
       "auvtrack/Tracking-v0": {"scenario": "paper_perturbed_geso"},
       "auvtrack/StationKeeping-v0": {"scenario": "bluerov2_station_keeping"}}


def _register() -> None:
    for env_id, kwargs in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="auvtrack.gym.env:AuvtrackEnv", kwargs=dict(kwargs),
                               vector_entry_point="auvtrack.gym.env:AuvtrackVectorEnv")


def make_vector(env_id: str, num_envs: int, **options) -> AuvtrackVectorEnv:
    """The vector environment of a registered id: ``num_envs`` vehicles in one compiled step."""
    if env_id not in IDS:
        from auvtrack.errors import ConfigurationError

        raise ConfigurationError(f"auvtrack.gym: env id {env_id!r}; allowed: {', '.join(IDS)}", field="env_id")
    return AuvtrackVectorEnv(num_envs, **{**IDS[env_id], **options})


_register()
