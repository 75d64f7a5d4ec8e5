"""Random missions for the environments: a documented distribution of way-points, speeds and conditions.

An episode of ``randomize = "missions"`` (the default of the registered ``-v1`` ids) flies a
mission drawn from a :class:`MissionDistribution`:

1. **Shape.** The vehicle starts at rest at depth U(start_depth), dives (a vertical leg, the
   paper's rest-to-rest quintic) by U(dive), then flies U{legs} horizontal legs of U(leg_length)
   each; each leg turns by U(-turn, turn) from the one before and changes depth by
   U(-depth_change, depth_change) (held within ``depth_limits``); the surge speed at each
   way-point is U(speed), 0 at the last.  With ``stops`` every leg ends at rest (a turn on the
   spot follows) and its speed is that of a way-point half-way along it.  The shapes form a bank
   of ``bank`` missions, entry j drawn from the seed (``seed``, j) and planned by the scenario's
   planner on first use; a draw the planner refuses is drawn again from (``seed``, j, attempt).
2. **Heading and start.** Each episode takes a bank entry uniformly and turns the whole mission
   about the vertical axis through its start by alpha ~ U(-pi, pi) (the vehicle's dynamics and
   the ocean do not depend on the heading), and starts the vehicle off the mission's start by
   N(0, start_position^2) in x and y [m] and U(-start_heading, start_heading) in yaw [deg].
3. **Conditions.** The controller's model factors on M, D and g, the current and the
   measurement noise are drawn as a Monte Carlo run's (:class:`auvtrack.sim.realism.Distributions`:
   ``uncertainty``, ``current_speed``, ``current_std``, ``noise_eta``, ``noise_nu``).
4. **Length.** Every episode is ``duration`` seconds: a mission that ends sooner holds its last
   point (the vehicle keeps station) until then, a longer one is cut there.

Everything is drawn from the generator of ``reset(seed=)``: the same seed repeats an episode bit
for bit, and the bank is the same in every process.  :data:`PRESETS` holds the distributions of
the registered ids.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, model_validator

from auvtrack.errors import ConfigurationError, PlanningError, PlanningWarning
from auvtrack.planning._checks import MIN_LEG_LENGTH
from auvtrack.sim.realism import Distributions

__all__ = ["MissionDistribution", "MissionBank", "PRESETS", "draw_waypoints", "fitted"]

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
#: attempts at a bank entry before the distribution is refused
ATTEMPTS = 50


def _range(name: str, pair, positive: bool = False) -> None:
    lo, hi = pair
    if not lo <= hi:
        raise ValueError(f"{name} = {list(pair)}: the low end is above the high end; allowed: [lo, hi] with lo <= hi")
    if positive and not lo > 0:
        raise ValueError(f"{name} = {list(pair)}; allowed: numbers > 0")


class MissionDistribution(BaseModel):
    """Where an episode's mission and conditions come from (see the module notes; lengths in m, speeds in m/s)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    start_depth: tuple[NonNegative, NonNegative] = Field((0.0, 0.0), description="the start's depth, U(lo, hi) [m]")
    dive: tuple[float, float] = Field((10.0, 30.0), description="the vertical leg's depth change, U(lo, hi) [m]")
    depth_limits: tuple[NonNegative, NonNegative] = Field((5.0, 50.0), description="the legs' depths [m]")
    legs: tuple[StrictInt, StrictInt] = Field((3, 6), description="horizontal legs, an integer U{lo, ..., hi}")
    leg_length: tuple[Positive, Positive] = Field((20.0, 60.0), description="each horizontal leg, U(lo, hi) [m]")
    turn: Annotated[float, Field(ge=0.0, le=180.0)] = Field(90.0, description="heading change per leg, "
                                                                                "U(-turn, turn) [deg]")
    depth_change: NonNegative = Field(5.0, description="depth change per leg, U(-a, a) [m]")
    speed: tuple[Positive, Positive] = Field((0.5, 1.5), description="surge speed at a way-point, U(lo, hi) [m/s]")
    stops: StrictBool = Field(False, description="every leg ends at rest, a turn on the spot after it")
    duration: Positive = Field(400.0, description="an episode's length [s]")
    bank: StrictInt = Field(256, ge=1, le=100_000, description="distinct mission shapes")
    seed: StrictInt = Field(0, ge=0, description="the bank's seed")
    start_position: NonNegative = Field(1.0, description="the start's offset in x and y, N(0, std^2) [m]")
    start_heading: Annotated[float, Field(ge=0.0, le=180.0)] = Field(10.0, description="the start's yaw offset, "
                                                                                         "U(-a, a) [deg]")
    uncertainty: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(0.01, description="controller model factors "
                                                                                    "U(1 - u, 1 + u) on M, D, g")
    current_speed: NonNegative = Field(0.2, description="constant current, U(0, value) [m/s], any heading")
    current_std: NonNegative = Field(0.0, description="the current's Gauss-Markov part [m/s]")
    noise_eta: NonNegative = Field(0.001, description="position noise std, U(0, value) [m] (angles a tenth [rad])")
    noise_nu: NonNegative = Field(0.001, description="velocity noise std, U(0, value) [m/s] (rates a tenth)")

    @model_validator(mode="after")
    def _ranges(self):
        _range("start_depth", self.start_depth)
        _range("dive", self.dive)
        _range("depth_limits", self.depth_limits)
        _range("leg_length", self.leg_length, positive=True)
        _range("speed", self.speed, positive=True)
        lo, hi = self.legs
        if not 1 <= lo <= hi:
            raise ValueError(f"legs = {list(self.legs)}; allowed: integers 1 <= lo <= hi")
        if min(abs(self.dive[0]), abs(self.dive[1])) < MIN_LEG_LENGTH and self.dive[0] * self.dive[1] <= 0:
            raise ValueError(f"dive = {list(self.dive)} may draw a vertical leg shorter than {MIN_LEG_LENGTH} m; "
                             f"allowed: a range on one side of 0, at least {MIN_LEG_LENGTH} m from it")
        if not (self.depth_limits[0] <= self.start_depth[0] + self.dive[0]
                and self.start_depth[1] + self.dive[1] <= self.depth_limits[1]):
            raise ValueError(f"start_depth + dive = [{self.start_depth[0] + self.dive[0]:g}, "
                             f"{self.start_depth[1] + self.dive[1]:g}] m leaves depth_limits = "
                             f"{list(self.depth_limits)}; allowed: a dive that ends within them")
        return self

    def conditions(self) -> Distributions:
        """The distribution of the controller's model error, the current and the noise."""
        return Distributions(uncertainty=self.uncertainty, current_speed=self.current_speed,
                             current_std=self.current_std, noise_eta=self.noise_eta, noise_nu=self.noise_nu)

    def top_speed(self, w_max: float) -> float:
        """A bound of the reference's speed [m/s]: the fastest way-point or vertical speed, with a margin of
        1.5 for the speed filter's rise (the observation's preview is clipped to it)."""
        return 1.5 * max(self.speed[1], w_max)


#: the distributions of the registered ids (docs/gym.md)
PRESETS = {
    # the paper's vehicle: Table I's kind of mission (a dive, then legs of tens of metres at about 1 m/s);
    # a model error of 1 %: the paper's GESO (eigenvalues 0.04-0.09) on its Euler plant keeps the loop
    # stable only for an inertia known to about 2 % (docs/continuous-plant.md)
    "tracking": MissionDistribution(),
    # the BlueROV2 Heavy: short moves at walking pace, each ending at rest with a turn on the spot
    "station_keeping": MissionDistribution(start_depth=(5.0, 15.0), dive=(1.0, 3.0), depth_limits=(2.0, 30.0),
                                           legs=(2, 5), leg_length=(0.5, 3.0), turn=180.0, depth_change=1.0,
                                           speed=(0.1, 0.3), stops=True, duration=120.0, start_position=0.2,
                                           start_heading=10.0, uncertainty=0.1, current_speed=0.3,
                                           noise_eta=0.01, noise_nu=0.005),
}


def draw_waypoints(dist: MissionDistribution, rng: np.random.Generator) -> np.ndarray:
    """One mission's way-points and speeds (n, 4): x, y, z [m], u [m/s], the first leg heading north."""
    z0 = rng.uniform(*dist.start_depth)
    z = z0 + rng.uniform(*dist.dive)
    points = [[0.0, 0.0, z0, 0.0], [0.0, 0.0, z, 0.0]]
    x = y = psi = 0.0
    lo, hi = dist.depth_limits
    for leg in range(int(rng.integers(dist.legs[0], dist.legs[1] + 1))):
        length = rng.uniform(*dist.leg_length)
        if leg:
            psi += math.radians(rng.uniform(-dist.turn, dist.turn))
        z_next = min(max(z + rng.uniform(-dist.depth_change, dist.depth_change), lo), hi)
        u = rng.uniform(*dist.speed)
        x_next, y_next = x + length * math.cos(psi), y + length * math.sin(psi)
        if dist.stops:
            points.append([(x + x_next) / 2, (y + y_next) / 2, (z + z_next) / 2, u])
            u = 0.0
        points.append([x_next, y_next, z_next, u])
        x, y, z = x_next, y_next, z_next
    points[-1][3] = 0.0
    return np.array(points)


def fitted(reference, steps: int):
    """``reference`` cut to, or holding its last point until, ``steps`` samples after its first."""
    n = len(reference.t)
    rows = steps + 1
    T = float(reference.T)
    t = float(reference.t[0]) + T * np.arange(rows)
    if n >= rows:
        cut = {name: getattr(reference, name)[:rows] for name in ("eta", "eta_dot", "eta_ddot", "theta", "phase")}
    else:
        extra = rows - n
        hold = lambda a, fill=None: np.concatenate([a, np.repeat(a[-1:], extra, axis=0) if fill is None  # noqa: E731
                                                     else np.full((extra,) + a.shape[1:], fill, dtype=a.dtype)])
        cut = {"eta": hold(reference.eta), "eta_dot": hold(reference.eta_dot, 0.0),
               "eta_ddot": hold(reference.eta_ddot, 0.0), "theta": hold(reference.theta),
               "phase": hold(reference.phase)}
    return dataclasses.replace(reference, t=t, duration=min(float(reference.duration), float(t[-1])), **cut)


class MissionBank:
    """The bank of mission shapes of one environment: entry j planned once, on first use, from (seed, j).

    ``plan(waypoints)`` is the scenario's planner (its T, w_max and the other settings of its
    ``[mission]``); ``steps`` the episode's length in samples.
    """

    def __init__(self, dist: MissionDistribution, plan, steps: int):
        self.dist, self._plan, self.steps = dist, plan, steps
        self._entries: dict[int, tuple] = {}

    def __getitem__(self, j: int):
        """(the reference fitted to the episode's length, the way-points (n, 4)) of entry j."""
        if j not in self._entries:
            self._entries[j] = self._draw(j)
        return self._entries[j]

    def _draw(self, j: int):
        last = None
        for attempt in range(ATTEMPTS):
            rng = np.random.default_rng([self.dist.seed, j, attempt])
            points = draw_waypoints(self.dist, rng)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("error", PlanningWarning)     # a path the planner warns of: drawn again
                    reference = self._plan(points)
            except (PlanningError, ConfigurationError, PlanningWarning) as exc:
                last = exc
                continue
            return fitted(reference, self.steps), points
        raise ConfigurationError(f"auvtrack.gym: the mission distribution's bank entry {j}: {ATTEMPTS} draws in a row "
                                 f"the planner refused (the last: {last}); allowed: a distribution the scenario's "
                                 "planner can fly", field="missions")
