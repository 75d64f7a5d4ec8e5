"""The settings of an environment, checked once: every problem is one line naming its key.

``AuvtrackEnv(scenario, **options)`` and ``gymnasium.make("auvtrack/Tracking-v1", **options)``
take the keys of :class:`EnvConfig`; ``reward`` takes those of :class:`RewardWeights`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from auvtrack.errors import ConfigurationError, validation_error
from auvtrack.gym.missions import MissionDistribution
from auvtrack.sim.engine import LOST_POSITION_M

__all__ = ["EnvConfig", "RewardWeights", "ACTION_MODES", "RANDOMIZE", "check_config"]

#: the action modes (:mod:`auvtrack.gym.kernel`)
ACTION_MODES = ("tau", "thrusters", "residual")
#: what varies from episode to episode
RANDOMIZE = ("none", "realism", "distributions", "missions")

Weight = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RewardWeights(_Strict):
    """The weights of the reward of one step k -> k + 1 (each a finite number >= 0).

    r(k) = -(position |p - p_d| T + attitude |angle errors| T + effort sum(tau_i^2) T
    + smoothness sum|tau_i(k) - tau_i(k-1)|), the errors at k + 1, tau in N and N m.
    The episode's return is then minus the weighted sum of the benchmark's metrics
    (:func:`auvtrack.studies.benchmark.run_metrics`) ``iae_position_m_s``, the same
    integral of the attitude error's norm, ``control_energy`` and ``tau_total_variation``.
    """

    position: Weight = Field(1.0, description="per m s of integrated position error [1/(m s)]")
    attitude: Weight = Field(1.0, description="per rad s of integrated attitude error [1/(rad s)]")
    effort: Weight = Field(1.0e-6, description="per N^2 s of control energy")
    smoothness: Weight = Field(1.0e-4, description="per N of total variation of tau")


class EnvConfig(_Strict):
    """The options of an environment (besides its scenario).

    action : "tau", "thrusters" or "residual"
        What the agent commands: the generalized force (a * tau_scale, limited or allocated
        like the controller's); each thruster's pulse width (vehicles with ``[[thrusters]]``);
        or a residual (a * residual_scale * tau_scale) added to the scenario's controller.
    law : str, optional
        The classical controller of the residual mode and of the start hold (a registered
        tracking law; default the scenario's).
    preview, preview_stride : int
        Reference points in the observation, ``preview_stride`` steps apart.
    observe_disturbance : bool
        Append the observer's disturbance estimate (residual mode only).
    reward : RewardWeights
    randomize : "none", "realism", "distributions" or "missions"
        Per episode: nothing; the scenario's ``[realism]`` drawn again from a seed of the
        episode's generator; realism options drawn from ``[montecarlo.distributions]``; or
        a mission, its start and its conditions drawn from ``missions`` (the scenario keeps
        its vehicle, controller, plant, thrusters and disturbance: :mod:`auvtrack.gym.missions`).
    mission_preset : "tracking" or "station_keeping"
        The distribution of ``randomize = "missions"`` (``auvtrack.gym.missions.PRESETS``).
    missions : MissionDistribution or dict, optional
        Another distribution; a dict's fields are taken over the preset's.
    residual_scale : float
        The residual's full scale, a fraction of tau_scale.
    tau_scale : 6 numbers > 0, optional
        Full-scale tau [N, N m] (default: the thrusters' capacity, the scenario's tau_max,
        or the force of 1 m/s^2 and 1 rad/s^2 on the vehicle's mass and inertia).
    lost_position_m : float
        An episode terminates when the position error exceeds it [m].
    fault_probability : float
        Per episode, the probability that one thruster (drawn uniformly) keeps only a
        fraction U(0, 0.5) of its thrust from a time drawn uniformly over the episode,
        unknown to the controller (its observer must absorb it); vehicles with thrusters.
    """

    action: Literal["tau", "thrusters", "residual"] = "residual"
    law: str | None = None
    preview: StrictInt = Field(5, ge=0, le=1000)
    preview_stride: StrictInt = Field(10, ge=1)
    observe_disturbance: StrictBool = False
    reward: RewardWeights = RewardWeights()
    randomize: Literal["none", "realism", "distributions", "missions"] = "realism"
    mission_preset: Literal["tracking", "station_keeping"] = "tracking"
    missions: MissionDistribution | None = None
    residual_scale: Positive = 0.2
    tau_scale: tuple[Positive, Positive, Positive, Positive, Positive, Positive] | None = None
    lost_position_m: Positive = LOST_POSITION_M
    fault_probability: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = 0.0

    @field_validator("missions", mode="before")
    @classmethod
    def _over_the_preset(cls, value, info):
        """A dict of fields is taken over the preset's (an id's other fields stay the id's)."""
        from auvtrack.gym.missions import PRESETS

        if isinstance(value, dict) and "mission_preset" in info.data:
            return {**PRESETS[info.data["mission_preset"]].model_dump(), **value}
        return value

    def distribution(self) -> MissionDistribution:
        """The missions of ``randomize = "missions"``: ``missions``, else the preset's."""
        from auvtrack.gym.missions import PRESETS

        return self.missions if self.missions is not None else PRESETS[self.mission_preset]

    @model_validator(mode="after")
    def _missions_need_their_mode(self):
        if self.missions is not None and self.randomize != "missions":
            raise ValueError(f"missions given with randomize = {self.randomize!r}; allowed: missions only with "
                             "randomize = 'missions'")
        return self

    @field_validator("law")
    @classmethod
    def _registered_law(cls, value):
        from auvtrack.control.laws import LAWS

        if value is not None and value not in LAWS:
            raise ValueError(f"unknown law; allowed: {', '.join(map(repr, LAWS.names()))}")
        return value


def check_config(options: dict) -> EnvConfig:
    """``options`` as an :class:`EnvConfig`; a :class:`~auvtrack.errors.ConfigurationError` naming the key else."""
    try:
        return EnvConfig(**options)
    except ValidationError as exc:
        raise validation_error("auvtrack.gym", exc) from None
    except TypeError as exc:
        raise ConfigurationError(f"auvtrack.gym: {exc}", field="options") from None

