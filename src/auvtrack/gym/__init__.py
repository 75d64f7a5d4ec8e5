"""Reinforcement learning on the compiled simulator: Gymnasium environments with the paper's controller as baseline.

    import gymnasium, auvtrack.gym
    env = gymnasium.make("auvtrack/Tracking-v0", action="residual")
    vec = auvtrack.gym.AuvtrackVectorEnv(1024, "paper_perturbed_geso")

Registered ids (each takes any scenario as ``scenario=`` and the options of
:class:`~auvtrack.gym.config.EnvConfig`):

``auvtrack/Tracking-v0``
    The paper's mission (Table I) with its disturbance, the paper's vehicle and plant
    (``paper_perturbed_geso``).
``auvtrack/StationKeeping-v0``
    A BlueROV2 Heavy on its eight thrusters holding station in a 0.3 m/s current, with
    short moves and turns on the spot (``bluerov2_station_keeping``, continuous plant).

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

__all__ = ["AuvtrackEnv", "AuvtrackVectorEnv", "EnvConfig", "RewardWeights", "observation_names", "IDS", "make_vector"]

#: the registered environments and their scenarios
IDS = {"auvtrack/Tracking-v0": "paper_perturbed_geso", "auvtrack/StationKeeping-v0": "bluerov2_station_keeping"}


def _register() -> None:
    for env_id, scenario in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="auvtrack.gym.env:AuvtrackEnv", kwargs={"scenario": scenario},
                               vector_entry_point="auvtrack.gym.env:AuvtrackVectorEnv")


def make_vector(env_id: str, num_envs: int, **options) -> AuvtrackVectorEnv:
    """The vector environment of a registered id: ``num_envs`` vehicles in one compiled step."""
    if env_id not in IDS:
        from auvtrack.errors import ConfigurationError

        raise ConfigurationError(f"auvtrack.gym: env id {env_id!r}; allowed: {', '.join(IDS)}", field="env_id")
    return AuvtrackVectorEnv(num_envs, **{"scenario": IDS[env_id], **options})


_register()
