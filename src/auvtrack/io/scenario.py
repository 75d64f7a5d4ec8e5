"""Scenario files: one TOML file describes one run (vehicle, mission, controller, plant, disturbances, realism).

A scenario file is read and validated once, by :func:`load_scenario`.  The
schema (pydantic models, unknown keys forbidden everywhere) checks types, shapes
and simple ranges; the values are then checked section by section by the
library's own small checks (the vehicle file, the PD gains and the observer
design from their eigenvalues, the disturbances, the realism options, the Monte
Carlo distributions) and by direct checks of the mission's geometry and speeds.
Validation does not plan the mission: its reference is planned when first needed
(:meth:`Scenario.reference`).

Every problem is found, not only the first: the :class:`ScenarioError` raised
names the first in its message (one line: the file, the key path such as
``controller.observer.eigenvalues``, the value and what is allowed) and holds
all of them in ``exc.problems``, one :class:`ScenarioError` each, with the key
path as ``field``, the offending ``value`` and what is ``allowed``.

Example (the paper's perturbed case with the GESO, ``examples/paper_perturbed_geso.toml``)::

    name = "paper: perturbed, PD + GESO"

    [vehicle]
    name = "paper-auv"              # a shipped vehicle, or file = "my-auv.toml" (relative to this file)

    [mission]
    waypoints = [                   # x, y, z [m] (NED, z down), surge speed u [m/s]
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 20.0, 0.0],
        [40.0, 60.0, 20.0, 1.0],
        # ...
    ]
    w_max = 0.4                     # peak heave speed of a vertical leg [m/s]
    until_rest = true               # run until the vehicle rests at the last way-point ...
    tail = 30.0                     # ... plus this settling time [s]; or: duration = 600.0 [s]
    # start_hold = 10.0             # hold the start pose this long [s] before the mission (default 0)

    [controller]
    T = 0.1                         # sampling time [s]
    pd_eigenvalues = 0.95           # eq. (34): one number, a pair, or 6 of those
    # law = "paper" | "sampled"     # omitted: "paper" on the euler plant, "sampled" on rk4

    [controller.observer]           # the GESO of section V (omit the table for PD alone)
    order = 4                       # m; eigenvalues omitted: the paper's, 0.04 ... 0.09
    clutch_q = 10.0
    clutch_eps = 6.0                # [s]

    [plant]
    kind = "euler"                  # the paper's discrete model (26)-(27), or "rk4"

    [[disturbances]]                # d(t) in the body frame [N, N m]; several add up
    kind = "sinusoid"
    amplitude = [10.0, 0.0, 0.0, 0.0, 0.0, 10.0]
    frequency = 0.01                # [Hz]
    start = 300.0                   # [s]

Further tables: ``[realism]`` with ``seed`` and the sub-tables ``uncertainty``
(mass, damping, restoring factors), ``noise`` (eta_std, nu_std, eta_bias_std,
nu_bias_std, bias_time_constant), ``saturation`` (tau_max) and ``current`` (mean,
std, time_constant), see :mod:`auvtrack.sim.realism`; ``[montecarlo]`` with ``runs``,
``seed`` and ``[montecarlo.distributions]`` (the fields of
:class:`auvtrack.sim.realism.Distributions`); ``[thrusters]`` for a vehicle with
``[[thrusters]]`` (battery ``voltage``, ``compensate_lag``, ``hysteresis``,
``priorities`` and ``[[thrusters.faults]]`` with ``thruster``, ``start``, ``factor``,
``known``), see :mod:`auvtrack.control.actuators`; ``[navigation]`` (the controller flies on a
navigation filter's estimate, :mod:`auvtrack.navigation`); ``[home]`` with ``latitude`` and
``longitude`` [deg] of the NED origin, at the sea surface (``auvtrack serve``: global positions
and way-points given in latitude and longitude).

A torpedo (a vehicle with ``[[fins]]`` and a ``[propeller]``, e.g. ``remus100``) follows
the planner's path with a path-following law: ``[controller] law = "los-geso"`` or
``"autopilot"`` (:mod:`auvtrack.control.pathlaws`), its settings in
``[controller.path_following]`` (look_ahead, adaptation, observer_eigenvalue, crab,
turn_feedforward, yaw_omega, ...); a path-following run takes a constant
``[realism.current]`` and no other realism option yet.  The computed-torque laws
``"paper"`` and ``"sampled"`` need all six generalized forces (on a torpedo they apply
tau as if it were fully actuated).

:meth:`Scenario.build` gives what :func:`auvtrack.sim.engine.simulate` needs,
:func:`run_scenario` runs it, :meth:`Scenario.to_dict` is the validated scenario
as a plain dict (stored with the results; :meth:`Scenario.from_dict` reads it back).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from auvtrack.control.actuators import ThrusterFault, ThrusterSettings
from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.laws import LAWS
from auvtrack.control.observers import OBSERVERS
from auvtrack.control.pathlaws import PATH_LAWS
from auvtrack.control.settings import ObserverSettings, build_controller, default_law
from auvtrack.errors import MISSING, AuvtrackError, ConfigurationError, PlanningError, describe, plain_value
from auvtrack.model.shipped import shipped_file, shipped_names
from auvtrack.model.vehicle import VehicleParameters, load_vehicle, shipped_vehicles
from auvtrack.plants import PLANTS
from auvtrack.sim.disturbances import Disturbance, Sinusoid, Step, Sum
from auvtrack.sim.realism import (
    Distributions,
    MeasurementNoise,
    ModelUncertainty,
    OceanCurrent,
    Realism,
    Saturation,
)

__all__ = [
    "scenario_toml",
    "Scenario",
    "ScenarioError",
    "SimulationInputs",
    "VehicleSection",
    "MissionSection",
    "ControllerSection",
    "ObserverSection",
    "PlantSection",
    "DisturbanceSection",
    "RealismSection",
    "UncertaintySection",
    "NoiseSection",
    "SaturationSection",
    "CurrentSection",
    "MonteCarloSection",
    "DistributionsSection",
    "PAPER_SCENARIOS",
    "DEFAULT_TAIL",
    "load_scenario",
    "parse_scenario",
    "shipped_scenarios",
    "find_scenario",
    "ThrustersSection",
    "FaultSection",
    "paper_scenario",
    "run_scenario",
]

#: Time [s] simulated after the vehicle has come to rest (``until_rest``), unless ``tail`` says otherwise.
DEFAULT_TAIL = 30.0

# Limits that keep the work of any scenario bounded (``auvtrack check`` refuses what ``run``
# could not do in reasonable time and memory; docs/cli.md lists them).
#: sampling time [s]: from 0.1 ms (a 10 kHz loop) to 10 s
T_MIN, T_MAX = 1e-4, 10.0
#: simulated steps of one run (duration / T, tail / T, or the shortest time the way-points take / T):
#: about 1 GB of results and reference at the limit (55.6 h at T = 0.1 s)
MAX_STEPS = 2_000_000
#: GESO order m, RK4 sub-steps of the plant and of the controller's prediction
MAX_OBSERVER_ORDER = 12
MAX_SUBSTEPS = 1000
#: way-points of a mission, |x|, |y|, |z| of a way-point [m] (the simulator's divergence bound) and its speed [m/s]
MAX_WAYPOINTS = 10_000  # check (which plans) in 6 s and 0.7 GB at the limit; 100,000 took 35 s and 4 GB
MAX_COORDINATE = 1.0e6
MAX_SPEED = 50.0
#: size of a scenario or vehicle file [bytes]
MAX_FILE_BYTES = 10_000_000

#: The paper's study (section VI): run name -> scenario file shipped in ``auvtrack/data/scenarios``.
PAPER_SCENARIOS = {
    "nominal": "paper_nominal.toml",
    "perturbed_pd": "paper_perturbed_pd.toml",
    "perturbed_geso": "paper_perturbed_geso.toml",
}


def _default(function, name: str):
    """The default of a library function's parameter (so the schema never holds a second copy)."""
    return inspect.signature(function).parameters[name].default


def _mission_defaults():
    from auvtrack.planning import mission_reference

    return {name: _default(mission_reference, name)
            for name in ("w_max", "omega_f", "decel", "turn_rate", "max_turn_angle", "max_pitch", "parameterisation")}


_MISSION_DEFAULTS = _mission_defaults()


class ScenarioError(ConfigurationError):
    """A scenario that cannot be read, is not valid TOML, or holds invalid entries.

    Parameters
    ----------
    message : str or None
        The message; None: ``"SOURCE: FIELD = VALUE: PROBLEM; allowed: ALLOWED"``.
    source : str
        The file (or what the scenario was read from).
    field : str or None
        The key path of the invalid entry.
    value, problem, allowed
        As for :class:`~auvtrack.errors.AuvtrackError`.
    problems : list of ScenarioError, optional
        Every problem found (default: this one).

    Attributes
    ----------
    source : str
    field : str or None
        The key path of the (first) invalid entry, e.g. ``"controller.observer.eigenvalues"``.
    value, problem, allowed
        Its value (:data:`~auvtrack.errors.MISSING` if the key is missing), what is wrong, what is allowed.
    problems : list of ScenarioError
        Every problem of the scenario, one per invalid entry, in the order of the sections.
    """

    def __init__(self, message: str | None = None, source: str = "scenario", field: str | None = None, *,
                 value: Any = MISSING, problem: str | None = None, allowed: str | None = None,
                 problems: list[ScenarioError] | None = None):
        if message is None:
            message = f"{source}: {describe(field or '(top level)', value, problem, allowed)}"
        super().__init__(message, field=field, value=value, problem=problem, allowed=allowed)
        self.source = source
        self._problems = list(problems) if problems and len(problems) > 1 else None

    @property
    def problems(self) -> list[ScenarioError]:
        """Every problem found, one :class:`ScenarioError` per invalid entry."""
        return list(self._problems) if self._problems else [self]

    @property
    def path(self) -> str | None:
        """The key path of the (first) invalid entry: ``field``."""
        return self.field


@dataclass(frozen=True)
class _Found:
    """One problem found while validating (the loaders add the source).

    ``depends`` are the key paths the check read besides ``field`` (a problem found
    with one of them refused by the schema, and so left at its default, is dropped).
    """

    field: str
    value: Any
    problem: str | None
    allowed: str | None = None
    depends: tuple[str, ...] = ()


class _Problems(Exception):
    """The problems found by the checks after the schema.

    Not a ValueError on purpose: pydantic lets it through unchanged, and the
    loaders turn it into a :class:`ScenarioError`.
    """

    def __init__(self, found: list[_Found]):
        super().__init__(f"{len(found)} problems")
        self.found = found


# ---------------------------------------------------------------------------------------------
# value shapes (checked before pydantic's type checks; ranges are the library's)
# ---------------------------------------------------------------------------------------------


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(n: int | None, *, scalar: bool):
    """Before-validator: one number (if ``scalar``) or a list of ``n`` numbers (any length >= 1 if None)."""

    def check(value):
        if scalar and _is_number(value):
            return float(value)
        if isinstance(value, list) and value and (n is None or len(value) == n) and all(map(_is_number, value)):
            return [float(v) for v in value]
        raise ValueError("wrong type or number of values")

    return check


def _pd_eigenvalues(value):
    """Before-validator of ``controller.pd_eigenvalues``: a number, a pair, or 6 numbers or pairs."""
    def pair(v):
        return isinstance(v, list) and len(v) == 2 and all(map(_is_number, v))

    if _is_number(value):
        return float(value)
    if pair(value):
        return [float(v) for v in value]
    if isinstance(value, list) and len(value) == 6 and all(_is_number(v) or pair(v) for v in value):
        return [float(v) if _is_number(v) else [float(x) for x in v] for v in value]
    raise ValueError("wrong type or number of values")


def _waypoint(value):
    """Before-validator of one way-point: a row [x, y, z, u] or a table {x, y, z, u}."""
    keys = ("x", "y", "z", "u")
    if isinstance(value, dict):
        unknown = [k for k in value if k not in keys]
        if unknown:
            raise ValueError(f"unknown key {unknown[0]!r} in a way-point table")
        missing = [k for k in keys if k not in value]
        if missing:
            raise ValueError(f"way-point table without key {missing[0]!r}")
        value = [value[k] for k in keys]
    if isinstance(value, list) and len(value) == 4 and all(map(_is_number, value)):
        row = [float(v) for v in value]
        if not all(abs(c) <= MAX_COORDINATE for c in row[:3]):
            raise ValueError(f"a coordinate beyond {MAX_COORDINATE:g} m")
        if not row[3] <= MAX_SPEED:
            raise ValueError(f"a speed above {MAX_SPEED:g} m/s")
        return row
    raise ValueError("not a way-point")


Numbers6 = Annotated[Any, BeforeValidator(_numbers(6, scalar=True))]
Numbers3 = Annotated[Any, BeforeValidator(_numbers(3, scalar=True))]

_CONFIG = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class _Section(BaseModel):
    model_config = _CONFIG


# ---------------------------------------------------------------------------------------------
# the sections
# ---------------------------------------------------------------------------------------------


class VehicleSection(_Section):
    """``[vehicle]``: a shipped vehicle by ``name`` or a vehicle TOML ``file`` (one of the two)."""

    name: str | None = Field(None, description=f"the name of a shipped vehicle: {', '.join(shipped_vehicles())}")
    file: str | None = Field(None, description="the path of a vehicle TOML file, relative to the scenario file")

    @field_validator("file")
    @classmethod
    def _relative_to_scenario(cls, value: str | None, info: ValidationInfo) -> str | None:
        base = (info.context or {}).get("base_dir")
        if value is None or base is None or Path(value).is_absolute():
            return value
        return str((Path(base) / value).resolve())

    @model_validator(mode="after")
    def _one_of(self):
        if (self.name is None) == (self.file is None):
            raise ValueError("give exactly one of name (a shipped vehicle) or file (a vehicle TOML file)")
        return self


class MissionSection(_Section):
    """``[mission]``: way-points, heave speed, and how long to run."""

    waypoints: list[Annotated[list[float], BeforeValidator(_waypoint)]] = Field(
        max_length=MAX_WAYPOINTS,
        description=f"2 to {MAX_WAYPOINTS} way-points, each a row [x, y, z, u] or a table {{x, y, z, u}}: "
                    f"position [m] (NED, z down, |x|, |y|, |z| <= {MAX_COORDINATE:g}) and surge speed "
                    f"0 <= u <= {MAX_SPEED:g} [m/s]")
    w_max: float = Field(_MISSION_DEFAULTS["w_max"], gt=0,
                         description="peak heave speed of a vertical leg [m/s], > 0")
    omega_f: float = Field(_MISSION_DEFAULTS["omega_f"], gt=0,
                           description="natural frequency of the surge-speed filter [rad/s], > 0")
    decel: float = Field(_MISSION_DEFAULTS["decel"], gt=0, description="peak braking deceleration [m/s^2], > 0")
    turn_rate: float = Field(_MISSION_DEFAULTS["turn_rate"], gt=0,
                             description="peak yaw and pitch rate of a turn on the spot [rad/s], > 0")
    max_turn_angle: float = Field(_MISSION_DEFAULTS["max_turn_angle"], gt=0, le=math.pi,
                                  description="sharpest turn at a way-point taken at speed [rad], in (0, pi] "
                                              "(default 2.094 = 120 deg); a sharper one is a stop and a turn on "
                                              "the spot (pi: never)")
    max_pitch: float = Field(_MISSION_DEFAULTS["max_pitch"], gt=0, lt=math.pi / 2,
                             description="steepest pitch of a 3D path [rad], in (0, pi/2) (default 1.047 = 60 deg); "
                                         "a steeper leg is a vertical maneuver, a path steeper anywhere is refused")
    max_cruise_turn_rate: float | None = Field(
        None, gt=0, description="fastest turn of the path's direction at speed [rad/s], > 0: the target speed at a "
                                "way-point is capped at this rate over the path's curvature there (default: no cap)")
    parameterisation: Literal["uniform", "centripetal", "chord"] = Field(
        _MISSION_DEFAULTS["parameterisation"],
        description="node spacing of the path planner's windows: 'uniform' (the paper's theta = k), "
                    "'centripetal' (chord length^0.5: strays less on uneven legs) or 'chord'")
    duration: float | None = Field(None, gt=0, description="simulated time [s], a number > 0 "
                                                            "(instead of until_rest)")
    until_rest: bool | None = Field(None, description="true: run until the vehicle rests at the last way-point, "
                                                      "plus tail (the default when no duration is given)")
    tail: float | None = Field(None, ge=0, description=f"time [s] simulated after the vehicle is at rest, "
                                                       f">= 0 (default {DEFAULT_TAIL:g}; only with until_rest)")
    start_hold: float | None = Field(None, ge=0, description="time [s] the vehicle holds its start pose under control "
                                                     "before the mission starts, >= 0 (default 0: the controller "
                                                     "engages at t = 0); the observer learns the standing "
                                                     "disturbance meanwhile, the hold's errors are reported apart")


class ObserverSection(_Section):
    """``[controller.observer]``: the GESO of section V (see :class:`auvtrack.control.settings.ObserverSettings`)."""

    enabled: bool = Field(True, description="true or false")
    order: int = Field(ObserverSettings.order, ge=1, le=MAX_OBSERVER_ORDER,
                       description=f"the GESO order m, an integer in 1..{MAX_OBSERVER_ORDER} (the paper: 4)")
    eigenvalues: Annotated[Any, BeforeValidator(_numbers(None, scalar=True))] | None = Field(
        None, description="one number or one per observer state (m + 2 for law 'paper', m + 1 for 'sampled'), "
                          "each |lambda| < 1 (omitted: the paper's, spread over 0.04 ... 0.09)")
    last_row: Literal["integrator", "paper"] = Field(ObserverSettings.last_row,
                                                     description="'integrator' or 'paper'")
    clutch_q: float = Field(ObserverSettings.clutch_q, description="clutch exponent q, a number > 0 (the paper: 10)")
    clutch_eps: float = Field(ObserverSettings.clutch_eps,
                              description="clutch time eps [s], a number >= 0 (the paper: 6)")
    kind: str = Field(ObserverSettings.kind, description="a registered observer, e.g. 'geso' (section V, the default)")

    @field_validator("kind")
    @classmethod
    def _registered_observer(cls, value: str) -> str:
        return _registered(OBSERVERS, value)

    def settings(self) -> ObserverSettings:
        """The library's observer settings."""
        return ObserverSettings(order=self.order, eigenvalues=self.eigenvalues, last_row=self.last_row,
                                clutch_q=self.clutch_q, clutch_eps=self.clutch_eps, kind=self.kind)


class PathFollowingSection(_Section):
    """``[controller.path_following]``: a path-following law's settings (see :mod:`auvtrack.control.pathlaws`)."""

    look_ahead: list[Annotated[float, Field(gt=0)]] | None = Field(
        None, min_length=2, max_length=2, description="[Delta_h, Delta_v] look-ahead distances [m], each > 0 "
                                                      "(law 'autopilot': Delta_h only, the first)")
    adaptation: list[Annotated[float, Field(ge=0)]] | None = Field(
        None, min_length=2, max_length=2, description="[gamma_h, gamma_v] ALOS adaptation gains, each >= 0")
    max_estimate_deg: float | None = Field(None, gt=0, description="bound of the crab and attack estimates [deg], > 0")
    reference_omega: float | None = Field(None, gt=0, description="heading and pitch reference filters [rad/s], > 0")
    surge_gain: float | None = Field(None, gt=0, description="surge speed gain [1/s], > 0")
    pitch_omega: float | None = Field(None, gt=0, description="pitch channel natural frequency [rad/s], > 0")
    yaw_omega: float | None = Field(None, gt=0, description="yaw channel natural frequency [rad/s], > 0")
    damping_ratio: float | None = Field(None, gt=0, description="channel damping ratio, > 0")
    observer_eigenvalue: float | None = Field(None, ge=0, lt=1, description="the channel GESOs' poles, in [0, 1)")
    min_speed: float | None = Field(None, gt=0, description="speed floor of the guidance path's profile and of the "
                                                            "fin inversion [m/s], > 0 (a torpedo keeps steerage way)")
    max_pitch_deg: float | None = Field(None, gt=0, lt=90, description="limit of the pitch reference [deg], in (0, 90)")
    crab: Literal["measured", "adaptive"] | None = Field(
        None, description="'measured' (crab and attack angles from the measured velocity, ALOS for the rest) or "
                          "'adaptive' (ALOS alone)")
    turn_feedforward: bool | None = Field(None, description="true or false: feed the path's turn rate forward "
                                                            "into the heading and pitch references (default true)")
    ilos_kappa: float | None = Field(None, ge=0, description="ILOS integral gain kappa (law 'autopilot'), >= 0")
    rpm: float | None = Field(None, gt=0, description="constant propeller speed (law 'autopilot') [rpm], > 0 "
                                                      "(omitted: the rpm that holds the mission's cruise speed)")
    smc_lambda: float | None = Field(None, gt=0, description="the sliding surface's lambda (law 'autopilot'), > 0")
    heading_omega: float | None = Field(None, gt=0, description="heading reference model omega_d [rad/s] (law "
                                                                "'autopilot'), > 0")
    max_turn_rate_deg: float | None = Field(None, gt=0, description="heading reference model's rate limit [deg/s] "
                                                                    "(law 'autopilot'), > 0")
    depth_filter_omega: float | None = Field(None, gt=0, description="low-pass of the depth command [rad/s] (law "
                                                                     "'autopilot'), > 0")

    def options(self) -> dict:
        """The given settings, as keyword arguments of the law's build."""
        return {k: (tuple(v) if isinstance(v, list) else v) for k, v in self.model_dump().items() if v is not None}


class ControllerSection(_Section):
    """``[controller]``: sampling time, PD law, observer (see :func:`auvtrack.control.settings.build_controller`)."""

    T: float = Field(ge=T_MIN, le=T_MAX, description=f"the sampling time [s], a number in [{T_MIN:g}, {T_MAX:g}]")
    pd_eigenvalues: Annotated[Any, BeforeValidator(_pd_eigenvalues)] = Field(
        _default(build_controller, "pd_eigenvalues"),
        description="eigenvalues of the error dynamics, eq. (34): one number, a pair [l1, l2], or 6 of those "
                    "(one per DOF), each |lambda| < 1")
    law: str | None = Field(
        None, description="a registered control law, e.g. 'paper' or 'sampled' (omitted: 'paper' on the euler plant, "
                          "'sampled' on a continuous one such as rk4)")
    @field_validator("law")
    @classmethod
    def _registered_law(cls, value: str | None) -> str | None:
        if value is None or value in PATH_LAWS:
            return value
        if value not in LAWS:
            raise ValueError(f"unknown control law; registered: {', '.join(map(repr, LAWS.names()))} (computed "
                             f"torque, full actuation) and {', '.join(map(repr, PATH_LAWS.names()))} (path following "
                             "with fins and a propeller)")
        return value

    prediction_iterations: int | None = Field(
        None, ge=0, description="an integer >= 0 (omitted: 0 for law 'paper', 3 for 'sampled')")
    prediction_substeps: int = Field(_default(build_controller, "prediction_substeps"), ge=1, le=MAX_SUBSTEPS,
                                     description=f"an integer in 1..{MAX_SUBSTEPS}")
    disturbance_feedforward: bool = Field(
        False, description="true or false (true: compensate the known disturbance by eq. (37); not with an observer)")
    observer: ObserverSection | None = Field(None, description="a table (omitted: PD alone)")
    law_settings: dict[str, Any] | None = Field(
        None, description="a table: the control law's own settings (e.g. omega for 'pid'; "
                          "auvtrack.control.laws.law_settings lists them)")
    path_following: PathFollowingSection | None = Field(
        None, description="a table: the settings of a path-following law ('los-geso', 'autopilot')")


class PlantSection(_Section):
    """``[plant]``: the simulated vehicle dynamics."""

    kind: str = Field("euler", description="a registered plant, e.g. 'euler' (the paper's discrete model (26)-(27)) "
                                           "or 'rk4' (eq. (1) under zero-order hold)")
    substeps: int = Field(10, ge=1, le=MAX_SUBSTEPS,
                          description=f"RK4 sub-steps per sampling interval, an integer in 1..{MAX_SUBSTEPS}")

    @field_validator("kind")
    @classmethod
    def _registered_plant(cls, value: str) -> str:
        return _registered(PLANTS, value)


class DisturbanceSection(_Section):
    """One ``[[disturbances]]`` entry: a sinusoid or a step, body frame [N, N m]."""

    kind: Literal["sinusoid", "step"] = Field(description="'sinusoid' or 'step'")
    amplitude: list[float] | None = Field(None, description="6 numbers [N, N m] (X, Y, Z, K, M, N), for a sinusoid")
    frequency: float | None = Field(None, description="[Hz], a number >= 0, for a sinusoid")
    phase: float | None = Field(None, description="[rad], a number, for a sinusoid (default 0)")
    value: list[float] | None = Field(None, description="6 numbers [N, N m] (X, Y, Z, K, M, N), for a step")
    start: float = Field(0.0, description="onset time [s], a number")


#: the keys a disturbance of each kind takes: (required, optional)
_DISTURBANCE_KEYS = {"sinusoid": (("amplitude", "frequency"), ("phase", "start")),
                     "step": (("value",), ("start",))}


class UncertaintySection(_Section):
    """``[realism.uncertainty]``: factors on the controller's M, D and g (see :class:`~auvtrack.sim.realism.ModelUncertainty`)."""

    mass: float = Field(ModelUncertainty.mass, description="factor on M, a number > 0")
    damping: float = Field(ModelUncertainty.damping, description="factor on D, a number > 0")
    restoring: float = Field(ModelUncertainty.restoring, description="factor on W and B, a number > 0")


class NoiseSection(_Section):
    """``[realism.noise]``: measurement noise (see :class:`~auvtrack.sim.realism.MeasurementNoise`)."""

    eta_std: Numbers6 = Field(MeasurementNoise.eta_std, description="one number or 6 >= 0 [m, rad]")
    nu_std: Numbers6 = Field(MeasurementNoise.nu_std, description="one number or 6 >= 0 [m/s, rad/s]")
    eta_bias_std: Numbers6 = Field(MeasurementNoise.eta_bias_std, description="one number or 6 >= 0 [m, rad]")
    nu_bias_std: Numbers6 = Field(MeasurementNoise.nu_bias_std, description="one number or 6 >= 0 [m/s, rad/s]")
    bias_time_constant: float = Field(MeasurementNoise.bias_time_constant,
                                      description="correlation time of the bias [s], a number > 0")


class SaturationSection(_Section):
    """``[realism.saturation]``: actuator limits (see :class:`~auvtrack.sim.realism.Saturation`)."""

    tau_max: Annotated[Any, BeforeValidator(_numbers(6, scalar=True))] = Field(
        description="|tau_i| <= tau_max_i [N, N m]: one number or 6, each > 0")


class CurrentSection(_Section):
    """``[realism.current]``: ocean current in NED (see :class:`~auvtrack.sim.realism.OceanCurrent`)."""

    mean: Numbers3 = Field(list(OceanCurrent.mean), description="constant current [m/s], 3 numbers (north, east, down)")
    std: Numbers3 = Field(OceanCurrent.std, description="Gauss-Markov part [m/s], one number or 3, >= 0")
    time_constant: float = Field(OceanCurrent.time_constant, description="its correlation time [s], a number > 0")


class RealismSection(_Section):
    """``[realism]``: model uncertainty, noise, saturation, current (see :mod:`auvtrack.sim.realism`)."""

    uncertainty: UncertaintySection | None = Field(None, description="a table: mass, damping, restoring")
    noise: NoiseSection | None = Field(None, description="a table: eta_std, nu_std, eta_bias_std, nu_bias_std, "
                                                         "bias_time_constant")
    saturation: SaturationSection | None = Field(None, description="a table: tau_max")
    current: CurrentSection | None = Field(None, description="a table: mean, std, time_constant")
    seed: int = Field(0, ge=0, description="an integer >= 0 (the noise and current draws)")


class DistributionsSection(_Section):
    """``[montecarlo.distributions]``: what varies from run to run (see :class:`auvtrack.sim.realism.Distributions`)."""

    uncertainty: float = Field(Distributions.uncertainty,
                               description="model factors drawn from U(1 - u, 1 + u), 0 <= u < 1")
    current_speed: float = Field(Distributions.current_speed, description="max constant current speed [m/s], >= 0")
    current_std: float = Field(Distributions.current_std, description="Gauss-Markov current std [m/s], >= 0")
    noise_eta: float = Field(Distributions.noise_eta, description="max position noise std [m], >= 0")
    noise_nu: float = Field(Distributions.noise_nu, description="max velocity noise std [m/s], >= 0")
    tau_max: float = Field(Distributions.tau_max, allow_inf_nan=True,
                           description="actuator limit on every DOF [N, N m], > 0 (inf: none)")


class FaultSection(_Section):
    """One ``[[thrusters.faults]]`` entry (see :class:`~auvtrack.control.actuators.ThrusterFault`)."""

    thruster: int | str = Field(description="the thruster: its name in the vehicle file, or its index from 0")
    start: float = Field(description="from this time on [s], a number >= 0")
    factor: float = Field(0.0, description="the thrust it keeps, 0 (stopped) to 1 (intact)")
    known: bool = Field(True, description="true: the allocator knows and re-allocates without it; false: only the "
                                          "observer can absorb it")


class ThrustersSection(_Section):
    """``[thrusters]``: a vehicle with ``[[thrusters]]`` (see :class:`~auvtrack.control.actuators.ThrusterSettings`)."""

    voltage: float = Field(ThrusterSettings.voltage, description="battery voltage [V], within the thrust curve's "
                                                                  "measured range (T200: 10 to 20 V)")
    controller_voltage: float | None = Field(None, description="the voltage the controller assumes [V] "
                                                               "(default: voltage)")
    compensate_lag: bool = Field(ThrusterSettings.compensate_lag,
                                 description="true: command the thrust whose mean over the interval is the allocated "
                                             "one (default false: command the allocated thrust)")
    hysteresis: float = Field(ThrusterSettings.hysteresis, description="demand [N] beyond which a thruster changes "
                                                                      "direction, >= 0")
    priorities: Numbers6 | None = Field(None, description="6 DOF priorities >= 0 of the bounded allocation, on "
                                                          "residuals relative to each DOF's reach (default: roll, "
                                                          "pitch 100, heave 10, surge, sway, yaw 1)")
    faults: list[FaultSection] = Field(default_factory=list, description="an array of tables [[thrusters.faults]]")


class NavigationSection(_Section):
    """``[navigation]``: the controller flies on a navigation filter's estimate (:mod:`auvtrack.navigation`).

    ``[navigation.ahrs]``, ``.depth``, ``.dvl``, ``.usbl``: settings of the suite's sensors to
    change (their names in the sensor file), and ``enabled = false`` for a sensor the vehicle
    does not have (all but the AHRS).
    """

    sensors: str = Field("typical", description="a shipped sensor suite (typical) or a sensor TOML file, relative "
                                                 "to the scenario file")
    seed: int = Field(0, ge=0, description="the seed of the sensors' noise, biases, dropouts and outliers, an "
                                           "integer >= 0")
    gate: float = Field(0.999, description="the filter's outlier gate: the chi-square probability a measurement's "
                                           "normalized innovation must stay within, in [0.5, 1)")
    history: float = Field(5.0, description="time [s] the filter keeps to apply a late acoustic fix at its "
                                            "measurement time, longer than the fix's latency")
    position_std: float = Field(1.0, description="the initial position error's std [m], > 0")
    velocity_std: float = Field(0.05, description="the initial velocity error's std [m/s], > 0")
    attitude_std: float = Field(0.02, description="the initial attitude error's std [rad], > 0")
    # the filter's floors: None is the filter's own default (auvtrack.navigation.loop.FilterSettings, one place)
    min_attitude_noise: float | None = Field(None, description="the least std [rad] the filter gives an AHRS angle, "
                                                               "whatever the sensor's own (0 is an ideal sensor), > 0")
    min_depth_noise: float | None = Field(None, description="the least std [m] the filter gives a depth "
                                                            "measurement, > 0")
    min_dvl_noise: float | None = Field(None, description="the least std [m/s] the filter gives a DVL velocity, > 0")
    min_fix_noise: float | None = Field(None, description="the least std [m] the filter gives an acoustic fix, > 0")
    prediction_noise: float | None = Field(None, description="the least std [m] of one prediction step's position "
                                                             "(the strapdown integration's own error), > 0")
    ahrs: dict[str, Any] | None = Field(None, description="settings of the AHRS/IMU (gyro_noise, ...)")
    depth: dict[str, Any] | None = Field(None, description="settings of the depth sensor, or enabled = false")
    dvl: dict[str, Any] | None = Field(None, description="settings of the DVL, or enabled = false")
    usbl: dict[str, Any] | None = Field(None, description="settings of the acoustic fix, or enabled = false")

    @field_validator("sensors")
    @classmethod
    def _relative_to_scenario(cls, value: str, info: ValidationInfo) -> str:
        base = (info.context or {}).get("base_dir")
        if not value.endswith(".toml") or base is None or Path(value).is_absolute():
            return value
        return str((Path(base) / value).resolve())


class HomeSection(_Section):
    """``[home]``: where the mission's NED origin is on the Earth (``auvtrack serve``: global positions, way-points
    in latitude and longitude); at the sea surface."""

    latitude: float = Field(ge=-89.0, le=89.0, description="latitude of the NED origin [deg], in [-89, 89]")
    longitude: float = Field(ge=-180.0, le=180.0, description="longitude of the NED origin [deg], in [-180, 180]")


class MonteCarloSection(_Section):
    """``[montecarlo]``: the study of ``auvtrack montecarlo SCENARIO.toml``."""

    runs: int | None = Field(None, ge=1, description="the number of runs, an integer >= 1")
    seed: int = Field(0, ge=0, description="the base seed, an integer >= 0")
    distributions: DistributionsSection = Field(default_factory=DistributionsSection,
                                                description="a table: " + ", ".join(DistributionsSection.model_fields))


# ---------------------------------------------------------------------------------------------
# the scenario
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimulationInputs:
    """Everything :func:`auvtrack.sim.engine.simulate` needs for one scenario.

    Attributes
    ----------
    reference : Reference
        The mission's reference, sampled at the controller's T (cut to the duration, if one is given).
    vehicle : VehicleParameters
        The plant's vehicle.
    kwargs : dict
        The keyword arguments of ``simulate`` (plant, substeps, law, controller settings, disturbance,
        tail, realism).
    """

    reference: Any
    vehicle: VehicleParameters
    kwargs: dict

    def run(self):
        """Simulate: ``simulate(reference, vehicle, **kwargs)``."""
        from auvtrack.sim.engine import simulate

        return simulate(self.reference, self.vehicle, **self.kwargs)


@dataclass
class PathFollowingInputs:
    """Everything :func:`auvtrack.sim.path_following.simulate_path_following` needs for one scenario."""

    reference: Any
    vehicle: VehicleParameters
    kwargs: dict

    def run(self):
        """Fly the path: ``simulate_path_following(reference, vehicle, **kwargs)``."""
        from auvtrack.sim.path_following import simulate_path_following

        return simulate_path_following(self.reference, self.vehicle, **self.kwargs)


@functools.lru_cache(maxsize=16)
def _reference(waypoints: tuple, T: float, w_max: float, omega_f: float, decel: float, turn_rate: float,
               max_turn_angle: float, max_pitch: float, parameterisation: str, max_cruise_turn_rate: float | None):
    """Mission references are pure functions of their settings: plan each once per process."""
    import numpy as np

    from auvtrack.planning import mission_reference

    W = np.array(waypoints, dtype=float)
    return mission_reference(W[:, :3], W[:, 3], T=T, w_max=w_max, omega_f=omega_f, decel=decel, turn_rate=turn_rate,
                             max_turn_angle=max_turn_angle, max_pitch=max_pitch, parameterisation=parameterisation,
                             max_cruise_turn_rate=max_cruise_turn_rate)


# ---------------------------------------------------------------------------------------------
# the checks after the schema: each section on its own, every problem with its key path
# ---------------------------------------------------------------------------------------------


def _registered(registry, value: str) -> str:
    """``value`` if ``registry`` holds a part of that name (the schema reads the registries)."""
    if value not in registry:
        raise ValueError(f"unknown {registry.kind}; registered: {', '.join(map(repr, registry.names()))}")
    return value


def _control_law(controller: ControllerSection, plant: PlantSection | None) -> str | None:
    """The law used: as given, else the default for the plant (:func:`default_law`; None: plant unknown)."""
    if controller.law is not None:
        return controller.law
    if plant is None:
        return None
    return default_law(plant.kind)


def _from_library(field: str, value: Any, exc: AuvtrackError, depends: tuple[str, ...] = ()) -> _Found:
    """A library error as the problem of the scenario entry ``field`` holding ``value``."""
    if exc.allowed is not None:
        return _Found(field, value, exc.problem, exc.allowed, depends)
    return _Found(field, value, str(exc), None, depends)


def _each(build: Callable[..., Any], values: Mapping[str, Any], prefix: str, found: list[_Found],
          depends: tuple[str, ...] = ()) -> Any:
    """``build(**values)``; or None, with every parameter that ``build`` refuses added to ``found``.

    A library check stops at the first bad parameter.  To find them all, each
    parameter is tried alone, the others left at ``build``'s defaults; the key path
    is ``prefix`` and the parameter's name (the one the error carries, if it is one
    of ``values``).  A combination that fails only as a whole is blamed on ``prefix``.
    """
    try:
        return build(**values)
    except AuvtrackError as exc:
        failed = exc
    bad = []
    for name, value in values.items():
        try:
            build(**{name: value})
        except AuvtrackError as exc:
            bad.append((exc.field if exc.field in values else name, exc))
    if not bad:
        found.append(_from_library(prefix, dict(values), failed, depends))
    for name, exc in bad:
        found.append(_from_library(f"{prefix}.{name}", values[name], exc, depends))
    return None


def _check_navigation(n: NavigationSection, T: float | None, found: list[_Found]):
    """``[navigation]``: the sensor suite, its changed settings and the filter's; a :class:`Navigation` or None."""
    from auvtrack.navigation.loop import FLOORS, FilterSettings, Navigation, build_filter
    from auvtrack.navigation.sensors import SensorSuite, load_sensors

    bad = len(found)
    try:
        suite = load_sensors(n.sensors)
    except AuvtrackError as exc:
        found.append(_from_library("navigation.sensors", n.sensors, exc))
        return None
    for key in ("ahrs", "depth", "dvl", "usbl"):
        table = getattr(n, key)
        if table is None:
            continue
        table = dict(table)
        enabled = table.pop("enabled", True)
        if enabled is False:
            if key == "ahrs":
                found.append(_Found("navigation.ahrs.enabled", False, "the filter's prediction needs the IMU",
                                    "true (or leave it out)"))
                continue
            suite = suite.replace({key: None})
            if table:
                found.append(_Found(f"navigation.{key}", table, "settings of a sensor that is not enabled",
                                    "enabled = false alone, or the settings without it"))
            continue
        if enabled is not True:
            found.append(_Found(f"navigation.{key}.enabled", enabled, "not a boolean", "true or false"))
            continue
        try:
            suite = suite.replace({key: {name: tuple(map(tuple, v)) if name == "mounting" and isinstance(v, list)
                                         else tuple(v) if isinstance(v, list) else v for name, v in table.items()}})
        except AuvtrackError as exc:
            name = (exc.field or key).split(".")[-1]
            found.append(_from_library(f"navigation.{exc.field or key}", table.get(name, table), exc))
    given = {name: getattr(n, name) for name in ("gate", "history", "position_std", "velocity_std", "attitude_std",
                                                 *FLOORS)}
    settings = _each(FilterSettings, {k: v for k, v in given.items() if v is not None}, "navigation", found)
    if len(found) > bad or settings is None or not isinstance(suite, SensorSuite):
        return None
    if T is not None:
        from auvtrack.navigation.sensors import _check_rates

        try:
            _check_rates(suite, T)
            build_filter(suite, settings, T)
        except AuvtrackError as exc:
            key = exc.field or "navigation"
            sensor, _, name = key.partition(".")
            value = getattr(getattr(suite, sensor, None), name, None)
            found.append(_from_library(f"navigation.{key}", value, exc, ("controller.T",)))
            return None
    return Navigation(suite=suite, filter=settings, seed=n.seed)


def _check_thrusters(t: ThrustersSection, vehicle: VehicleParameters | None, found: list[_Found]) -> ThrusterSettings | None:
    """``[thrusters]`` against the vehicle: it has thrusters, the voltages are measured, the faults name thrusters."""
    if vehicle is None:
        return None
    if not vehicle.thrusters:
        found.append(_Found("thrusters", "[thrusters]", f"vehicle {vehicle.name!r} has no [[thrusters]]",
                            "a vehicle with [[thrusters]] (e.g. bluerov2-heavy), or leave the table out", ("vehicle",)))
        return None
    bad = len(found)
    for key in ("voltage", "controller_voltage"):
        value = getattr(t, key)
        if value is None:
            continue
        for th in vehicle.thrusters:
            lo, hi = float(th.curve.voltages[0]), float(th.curve.voltages[-1])
            if not lo <= value <= hi:
                found.append(_Found(f"thrusters.{key}", value, f"outside the measured range of thrust curve "
                                                               f"{th.curve.name!r}", f"{lo:g} to {hi:g} V"))
                break
    names = [th.name for th in vehicle.thrusters]
    faults = []
    for i, f in enumerate(t.faults):
        where = f"thrusters.faults[{i}]"
        index = names.index(f.thruster) if isinstance(f.thruster, str) and f.thruster in names else f.thruster
        if isinstance(index, str) or not 0 <= index < len(names):
            found.append(_Found(f"{where}.thruster", f.thruster, f"vehicle {vehicle.name!r} has no such thruster",
                                f"a name ({', '.join(map(repr, names))}) or an index 0 to {len(names) - 1}"))
            continue
        if not f.start >= 0:
            found.append(_Found(f"{where}.start", f.start, "a fault before the start", "a time >= 0 [s]"))
        if not 0 <= f.factor <= 1:
            found.append(_Found(f"{where}.factor", f.factor, "out of range", "0 (stopped) to 1 (intact)"))
        faults.append(ThrusterFault(index, f.start, f.factor, f.known))
    if not t.hysteresis >= 0:
        found.append(_Found("thrusters.hysteresis", t.hysteresis, "negative", "a number >= 0 [N]"))
    if t.priorities is not None and not all(p > 0 for i, p in enumerate(t.priorities)
                                            if i not in vehicle.uncontrolled_dofs):
        found.append(_Found("thrusters.priorities", t.priorities, "a zero priority on a controlled DOF",
                            "6 numbers > 0 (0 only for a DOF the vehicle declares uncontrolled)"))
    if len(found) > bad:
        return None
    settings = _each(ThrusterSettings, dict(voltage=t.voltage, controller_voltage=t.controller_voltage,
                                            faults=tuple(faults), priorities=t.priorities,
                                            compensate_lag=t.compensate_lag, hysteresis=t.hysteresis),
                     "thrusters", found)
    if settings is not None and settings.faults:
        try:
            settings.drive(vehicle, 0.1)      # known faults must leave every controlled DOF producible
        except AuvtrackError as exc:
            found.append(_from_library("thrusters.faults", [dict(f._asdict()) for f in settings.faults], exc))
            return None
    return settings


def _check_vehicle(v: VehicleSection, found: list[_Found]) -> VehicleParameters | None:
    if v.name is not None and v.name not in shipped_vehicles():
        found.append(_Found("vehicle.name", v.name, "unknown vehicle",
                            f"{', '.join(shipped_vehicles())} (or file = a vehicle TOML file)"))
        return None
    key = "name" if v.name is not None else "file"
    try:
        return load_vehicle(v.name if v.name is not None else Path(v.file))
    except AuvtrackError as exc:
        found.append(_from_library(f"vehicle.{key}", getattr(v, key), exc, ("vehicle",)))
    except UnicodeDecodeError as exc:
        found.append(_Found("vehicle.file", v.file, f"not a UTF-8 text file ({exc.reason} at byte {exc.start})",
                            "a vehicle TOML file"))
    return None


def _check_mission(m: MissionSection, T: float | None, found: list[_Found]) -> None:
    """The mission's end and its way-points (the planner's rules on geometry and speeds, without planning)."""
    from auvtrack.planning._checks import MIN_LEG_LENGTH, short_leg
    from auvtrack.planning.reference import VERTICAL_TOLERANCE

    end = ("mission.duration", "mission.until_rest", "mission.tail")
    if m.duration is not None:
        if m.until_rest:
            found.append(_Found("mission.until_rest", True, "until_rest = true and a duration exclude each other",
                                "one of them", end))
        if m.tail is not None:
            found.append(_Found("mission.tail", m.tail, "a tail goes with until_rest, not with a duration",
                                "leave it out, or drop the duration", end))
        if T is not None and round(m.duration / T) < 1:
            found.append(_Found("mission.duration", m.duration, "shorter than one sampling interval",
                                f">= T = {T:g} s", ("controller.T",)))
        if T is not None and m.duration / T > MAX_STEPS:
            found.append(_Found("mission.duration", m.duration, f"{m.duration / T:.3g} steps of T = {T:g} s",
                                f"at most {MAX_STEPS:,} steps: duration <= {MAX_STEPS * T:g} s", ("controller.T",)))
    elif m.until_rest is False:
        found.append(_Found("mission.until_rest", False, "the mission needs an end",
                            "until_rest = true or a duration [s]", end))
    elif m.tail is not None and T is not None and m.tail / T > MAX_STEPS:
        found.append(_Found("mission.tail", m.tail, f"{m.tail / T:.3g} steps of T = {T:g} s",
                            f"at most {MAX_STEPS:,} steps in a run: tail <= {MAX_STEPS * T:g} s", ("controller.T",)))
    if T is not None and m.start_hold is not None and m.start_hold / T > MAX_STEPS:
        found.append(_Found("mission.start_hold", m.start_hold, f"{m.start_hold / T:.3g} steps of T = {T:g} s",
                            f"at most {MAX_STEPS:,} steps: start_hold <= {MAX_STEPS * T:g} s", ("controller.T",)))
    W = m.waypoints
    if len(W) < 2:
        found.append(_Found("mission.waypoints", W, f"at least 2 way-points, got {len(W)}",
                            MissionSection.model_fields["waypoints"].description))
    for i, (x, y, _, u) in enumerate(W):
        key = f"mission.waypoints[{i}]"
        if u < 0:
            found.append(_Found(key, W[i], f"negative surge speed u = {u:g} m/s", "u >= 0 [m/s]"))
        if i == 0:
            continue
        x0, y0, z0, u0 = W[i - 1]
        vertical = abs(x - x0) < VERTICAL_TOLERANCE and abs(y - y0) < VERTICAL_TOLERANCE
        if short_leg(W[i - 1], W[i]):
            found.append(_Found(key, W[i], f"{math.dist(W[i][:3], W[i - 1][:3]):.3g} m from way-point {i - 1}: a "
                                           "zero-length leg", f"a position at least {MIN_LEG_LENGTH:g} m from the "
                                                              "way-point before"))
        elif not vertical and u == 0 and u0 == 0:
            found.append(_Found(key, W[i], f"the 3D leg from way-point {i - 1} has speed 0 at both ends: "
                                           "the vehicle could never move along it",
                                "a speed u > 0 at one end of a leg that is not vertical"))
    if T is not None and len(W) >= 2 and m.duration is None:
        shortest = _shortest_mission_time(W, m.w_max)
        if shortest / T > MAX_STEPS:
            found.append(_Found("mission.waypoints", W, f"the mission takes at least {shortest:.3g} s (its legs at "
                                                        "the highest speed of their way-points, vertical legs at "
                                                        f"w_max): more than {MAX_STEPS:,} steps of T = {T:g} s",
                                f"a mission of at most {MAX_STEPS * T:g} s, or a duration", ("controller.T",)))


def _shortest_mission_time(W, w_max: float) -> float:
    """A lower bound on a mission's duration [s] (inf where a 3D leg has no positive speed), without planning.

    A 3D leg is at least its straight length long and flown at most at the higher speed of its
    way-points (the speed profile never exceeds the request); a vertical leg takes 15 |dz| / (8 w_max),
    the rest-to-rest quintic of §III-A.  A run of the mission is at least this many seconds long.
    """
    from auvtrack.planning.reference import VERTICAL_TOLERANCE

    total = 0.0
    for (x0, y0, z0, u0), (x, y, z, u) in zip(W[:-1], W[1:]):
        if abs(x - x0) < VERTICAL_TOLERANCE and abs(y - y0) < VERTICAL_TOLERANCE:
            total += 15.0 * abs(z - z0) / (8.0 * w_max) if w_max and w_max > 0 else 0.0
        else:
            fastest = max(u0, u)
            total += math.dist((x0, y0, z0), (x, y, z)) / fastest if fastest > 0 else 0.0
    return total


def _check_path_following(c: ControllerSection, vehicle, found: list[_Found]) -> None:
    """A path-following law: a torpedo vehicle, no computed-torque observer, its settings built once."""
    if c.observer is not None:
        found.append(_Found("controller.observer", "a table", f"law {c.law!r} has its own channel GESOs",
                            "no [controller.observer]; set [controller.path_following] observer_eigenvalue",
                            ("controller.law",)))
    if c.path_following is not None:
        from auvtrack.control.pathlaws import check_settings
        try:
            check_settings(c.law, c.path_following.options())
        except AuvtrackError as exc:
            found.append(_from_library(exc.field, getattr(c.path_following, exc.field.rsplit(".", 1)[-1]), exc,
                                       ("controller.law",)))
    if vehicle is None:
        return
    from auvtrack.control.pathlaws.common import steering_fins
    try:
        steering_fins(vehicle, c.law)
    except AuvtrackError as exc:
        found.append(_Found("controller.law", c.law, str(exc), "a computed-torque law ('paper', 'sampled') for a "
                            "vehicle without fins and propeller", ("vehicle",)))


def _check_controller(c: ControllerSection, law: str | None, found: list[_Found]) -> ObserverSettings | None:
    """The PD gains and the observer design from their eigenvalues (small pure checks, no controller built)."""
    try:
        pd_gains(c.pd_eigenvalues, c.T)       # the sampled law's gains are these too, eq. (35)-(36)
    except AuvtrackError as exc:
        found.append(_from_library("controller.pd_eigenvalues", c.pd_eigenvalues, exc, ("controller.T",)))
    if law is not None and (c.law_settings or law not in ("paper", "sampled")):
        from auvtrack.control.settings import build_law
        try:
            build_law(law, c.T, c.pd_eigenvalues, c.law_settings, c.prediction_iterations, c.prediction_substeps)
        except AuvtrackError as exc:
            if exc.field and exc.field.startswith("law_settings."):
                key = exc.field.split(".", 1)[1]
                found.append(_from_library(f"controller.{exc.field}", (c.law_settings or {}).get(key, MISSING), exc,
                                           ("controller.law",)))
            elif exc.field == "prediction_iterations":
                found.append(_from_library("controller.prediction_iterations", c.prediction_iterations, exc,
                                           ("controller.law",)))
            elif exc.field != "pd_eigenvalues":          # reported above
                found.append(_from_library("controller.law", law, exc))
    o = c.observer
    if o is None or not o.enabled:
        return None
    if c.disturbance_feedforward:
        found.append(_Found("controller.disturbance_feedforward", True,
                            "the disturbance feed-forward (eq. (37)) and an observer exclude each other",
                            "false, or no observer", ("controller.observer",)))
    if law is None:                           # the plant is invalid: the observer's model is unknown
        return None
    if o.kind != "geso":                      # another registered observer: its build checks what it uses
        return o.settings()
    model = LAWS.get(law).observer_model

    def design(eigenvalues=None, clutch_q=ObserverSettings.clutch_q, clutch_eps=ObserverSettings.clutch_eps):
        settings = ObserverSettings(order=o.order, eigenvalues=eigenvalues, last_row=o.last_row,
                                    clutch_q=clutch_q, clutch_eps=clutch_eps, kind=o.kind)
        settings.design(c.T, model)
        return settings

    # order and last_row are the schema's; the library checks the rest
    return _each(design, {"eigenvalues": o.eigenvalues, "clutch_q": o.clutch_q, "clutch_eps": o.clutch_eps},
                 "controller.observer", found, ("controller.T", "controller.law", "plant.kind",
                                                "controller.observer.order", "controller.observer.last_row"))


def _sinusoid(amplitude=(0.0,) * 6, frequency=0.0, start=0.0, phase=0.0) -> Sinusoid:
    return Sinusoid(amplitude, frequency, start=start, phase=phase)


def _step(value=(0.0,) * 6, start=0.0) -> Step:
    return Step(value, start=start)


def _check_disturbances(disturbances: list[DisturbanceSection], found: list[_Found]) -> Disturbance | None:
    terms, complete = [], True
    for i, d in enumerate(disturbances):
        prefix = f"disturbances[{i}]"
        required, optional = _DISTURBANCE_KEYS[d.kind]
        ok = True
        for key in DisturbanceSection.model_fields:
            if key not in ("kind",) + required + optional and getattr(d, key) is not None:
                found.append(_Found(f"{prefix}.{key}", getattr(d, key), f"not a key of a {d.kind!r} disturbance",
                                    ", ".join(required + optional), (f"{prefix}.kind",)))
                ok = False
        for key in required:
            if getattr(d, key) is None:
                found.append(_Found(f"{prefix}.{key}", MISSING, f"required for a {d.kind!r} disturbance",
                                    DisturbanceSection.model_fields[key].description, (f"{prefix}.kind",)))
                ok = False
        values = {key: getattr(d, key) for key in required + optional if getattr(d, key) is not None}
        one = _each(_sinusoid if d.kind == "sinusoid" else _step, values, prefix, found) if ok else None
        if one is None:
            complete = False
        elif complete:
            terms.append(one)
    if not complete or not terms:
        return None
    return terms[0] if len(terms) == 1 else Sum(terms)      # one flat sum, built once


#: the tables of [realism]: key -> the library class of the option
_REALISM = {"uncertainty": ModelUncertainty, "noise": MeasurementNoise, "saturation": Saturation,
            "current": OceanCurrent}


def _check_realism(r: RealismSection, found: list[_Found]) -> Realism | None:
    parts = {key: None if getattr(r, key) is None else
             _each(cls, getattr(r, key).model_dump(), f"realism.{key}", found)
             for key, cls in _REALISM.items()}
    return Realism(seed=r.seed, **parts)


def _check_sections(sections: Mapping[str, Any]) -> tuple[dict, list[_Found]]:
    """Every check after the schema, on the sections that passed it (None: absent or invalid).

    Returns what the checks built (vehicle, observer, disturbance, realism,
    distributions) and every problem found.
    """
    found: list[_Found] = []
    built: dict = {}
    vehicle, mission, controller, plant = (sections.get(k) for k in ("vehicle", "mission", "controller", "plant"))
    if vehicle is not None:
        built["vehicle"] = _check_vehicle(vehicle, found)
    if mission is not None:
        _check_mission(mission, controller.T if controller is not None else None, found)
    if controller is not None and controller.law in PATH_LAWS:
        built["observer"] = None
        _check_path_following(controller, built.get("vehicle"), found)
    elif controller is not None:
        built["observer"] = _check_controller(controller, _control_law(controller, plant), found)
    if sections.get("disturbances") is not None:
        built["disturbance"] = _check_disturbances(sections["disturbances"], found)
    if sections.get("realism") is not None:
        built["realism"] = _check_realism(sections["realism"], found)
    if sections.get("thrusters") is not None:
        built["thrusters"] = _check_thrusters(sections["thrusters"], built.get("vehicle"), found)
    v, r = built.get("vehicle"), built.get("realism")
    if controller is not None and controller.law in PATH_LAWS and mission is not None and mission.start_hold:
        found.append(_Found("mission.start_hold", mission.start_hold, "not taken by the path-following law "
                            f"{controller.law!r} yet", "0 (or a tracking law)", ("controller.law",)))
    if controller is not None and controller.law in PATH_LAWS and sections.get("disturbances"):
        found.append(_Found("disturbances", f"{len(sections['disturbances'])} tables", "not taken by the "
                            f"path-following law {controller.law!r} yet", "no [[disturbances]] (a current: "
                            "[realism.current])", ("controller.law",)))
    if controller is not None and controller.law in PATH_LAWS and r is not None:
        for key in ("uncertainty", "noise", "saturation"):
            if getattr(r, key) is not None:
                found.append(_Found(f"realism.{key}", "a table", f"not taken by the path-following law "
                                    f"{controller.law!r} yet", "[realism.current] with a constant mean",
                                    ("controller.law",)))
        if r.current is not None and max(r.current.std) > 0:
            found.append(_Found("realism.current.std", r.current.std.tolist(), "a path-following run takes a "
                                "constant current", "0", ("controller.law",)))
    if v is not None and v.thrusters and r is not None and r.saturation is not None:
        found.append(_Found("realism.saturation", {"tau_max": r.saturation.tau_max.tolist()},
                            f"vehicle {v.name!r} has thrusters: their limits bound tau",
                            "no [realism.saturation] for a vehicle with [[thrusters]] (the thrust limits follow "
                            "from the battery voltage, [thrusters] voltage)", ("vehicle",)))
    if sections.get("montecarlo") is not None:
        built["distributions"] = _each(Distributions, sections["montecarlo"].distributions.model_dump(),
                                       "montecarlo.distributions", found)
    if sections.get("navigation") is not None:
        built["navigation"] = _check_navigation(sections["navigation"], controller.T if controller is not None
                                                else None, found)
        if r is not None and r.noise is not None:
            found.append(_Found("navigation", "a table", "[realism.noise] and [navigation] exclude each other: with "
                                "navigation the controller measures through its sensors", "one of them",
                                ("realism.noise",)))
        if controller is not None and controller.law in PATH_LAWS:
            found.append(_Found("navigation", "a table", f"not taken by the path-following law {controller.law!r} "
                                "yet", "a tracking law, or no [navigation]", ("controller.law",)))
    return built, found


class Scenario(_Section):
    """A validated scenario; see the module notes for the file format.

    Build one with :func:`load_scenario` (a TOML file), :func:`parse_scenario`
    (TOML text) or :meth:`from_dict`; each validates once and raises
    :class:`ScenarioError` naming every problem by its key path.
    """

    name: str | None = Field(None, description="a text")
    description: str | None = Field(None, description="a text")
    vehicle: VehicleSection = Field(description="a table with name or file")
    mission: MissionSection = Field(description="a table with waypoints")
    controller: ControllerSection = Field(description="a table with T")
    plant: PlantSection = Field(default_factory=PlantSection, description="a table: kind, substeps")
    disturbances: list[DisturbanceSection] = Field(default_factory=list,
                                                   description="an array of tables [[disturbances]]")
    realism: RealismSection | None = Field(None, description="a table: uncertainty, noise, saturation, "
                                                             "current, seed")
    montecarlo: MonteCarloSection | None = Field(None, description="a table: runs, seed, distributions")
    thrusters: ThrustersSection | None = Field(None, description="a table: voltage, controller_voltage, "
                                                                 "compensate_lag, hysteresis, priorities, faults "
                                                                 "(for a vehicle with [[thrusters]])")
    navigation: NavigationSection | None = Field(None, description="a table: sensors, seed, gate, history, the "
                                                                   "initial std, and [navigation.ahrs], .depth, "
                                                                   ".dvl, .usbl")
    home: HomeSection | None = Field(None, description="a table: latitude, longitude [deg] of the NED origin")

    _source: str = PrivateAttr("scenario")
    _vehicle: VehicleParameters | None = PrivateAttr(None)
    _reference: Any = PrivateAttr(None)
    _observer: ObserverSettings | None = PrivateAttr(None)
    _disturbance: Disturbance | None = PrivateAttr(None)
    _realism: Realism | None = PrivateAttr(None)
    _distributions: Distributions | None = PrivateAttr(None)
    _thrusters: ThrusterSettings | None = PrivateAttr(None)
    _navigation: Any = PrivateAttr(None)

    @model_validator(mode="after")
    def _check_with_library(self):
        built, found = _check_sections({name: getattr(self, name) for name in type(self).model_fields})
        if found:
            raise _Problems(found)
        self._vehicle = built["vehicle"]
        self._observer = built["observer"]
        self._disturbance = built.get("disturbance")
        self._realism = built.get("realism")
        self._distributions = built.get("distributions")
        self._thrusters = built.get("thrusters")
        self._navigation = built.get("navigation")
        return self

    @property
    def control_law(self) -> str:
        """The law used: as given, else ``"paper"`` on the euler plant and ``"sampled"`` on rk4."""
        return _control_law(self.controller, self.plant)

    # -----------------------------------------------------------------------------------------
    # public API
    # -----------------------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "scenario", base_dir: str | Path | None = None) -> Scenario:
        """Validate a scenario given as a dict (the contents of a TOML file, or :meth:`to_dict`).

        Parameters
        ----------
        data : dict
        source : str
            What the scenario was read from, for the error messages.
        base_dir : str or Path, optional
            Folder that a relative ``vehicle.file`` is relative to (default: the working directory).

        Raises
        ------
        ScenarioError
            Naming ``source``, the key path, the value and what is allowed of the first
            problem; ``exc.problems`` holds every problem found, one per invalid entry.
        """
        from auvtrack.model.datafile import check_tree

        check_tree(data, source, lambda message, key: ScenarioError(message, source))   # text a result file can hold
        context = {"base_dir": str(base_dir) if base_dir is not None else None}
        try:
            scenario = cls.model_validate(data, context=context)
        except ValidationError as exc:
            # the schema's problems, then the checks on what is left without the entries it refused
            found = _schema_problems(exc)
            refused = [_key_path(_field_loc(tuple(err["loc"]))) for err in exc.errors(include_url=False)]
            _, checked = _check_sections(_valid_sections(_without(data, exc), context))
            found += [f for f in checked if not any(_related(p, r) for p in (f.field, *f.depends) for r in refused)]
        except _Problems as exc:
            found = exc.found
        else:
            scenario._source = source
            return scenario
        raise _scenario_error(found, source) from None

    @property
    def source(self) -> str:
        """The file (or text) the scenario was read from."""
        return self._source

    @property
    def vehicle_parameters(self) -> VehicleParameters:
        """The plant's vehicle, loaded from ``[vehicle]``."""
        return self._vehicle

    @property
    def observer_settings(self) -> ObserverSettings | None:
        """The observer of ``[controller.observer]``, None for PD alone."""
        return self._observer

    @property
    def disturbance(self) -> Disturbance | None:
        """The sum of the ``[[disturbances]]``, None if there are none."""
        return self._disturbance

    @property
    def realism_options(self) -> Realism | None:
        """The options of ``[realism]``, None if there is no such table."""
        return self._realism

    @property
    def thruster_settings(self) -> ThrusterSettings | None:
        """The options of ``[thrusters]`` (None: the defaults, for a vehicle with thrusters)."""
        return self._thrusters

    @property
    def distributions(self) -> Distributions:
        """The Monte Carlo distributions of ``[montecarlo.distributions]`` (the library's defaults without)."""
        return self._distributions if self._distributions is not None else Distributions()

    @property
    def tail(self) -> float:
        """Time [s] simulated after the end of the (possibly cut) reference."""
        m = self.mission
        if m.duration is None:
            return m.tail if m.tail is not None else DEFAULT_TAIL
        last = len(self._planned().t) - 1
        return max(0, round(m.duration / self.controller.T) - last) * self.controller.T

    @property
    def simulated_seconds(self) -> float:
        """The simulated time [s] of a run that does not stop early."""
        T = self.controller.T
        if self.mission.duration is not None:
            return round(self.mission.duration / T) * T
        return (len(self._planned().t) - 1) * T + round(self.tail / T) * T

    def _planned(self):
        """The whole mission's reference at T, planned on first use (validation does not plan)."""
        if self._reference is None:
            m = self.mission
            try:
                self._reference = _reference(tuple(map(tuple, m.waypoints)), self.controller.T, m.w_max,
                                             m.omega_f, m.decel, m.turn_rate, m.max_turn_angle, m.max_pitch,
                                             m.parameterisation, m.max_cruise_turn_rate)
            except PlanningError as exc:
                raise ScenarioError(None, self.source, "mission.waypoints", value=m.waypoints,
                                    problem=f"no reference can be planned: {exc}") from None
        return self._reference

    def reference(self):
        """The mission's reference sampled at T, cut to ``mission.duration`` if that is shorter.

        Raises
        ------
        ScenarioError
            If the planner finds no reference through the way-points (``field`` ``"mission.waypoints"``).
        """
        ref, m = self._planned(), self.mission
        if m.duration is None:
            return ref
        n = round(m.duration / self.controller.T) + 1
        if n >= len(ref.t):
            return ref
        cut = {name: getattr(ref, name)[:n] for name in ("t", "eta", "eta_dot", "eta_ddot", "theta", "phase")}
        return dataclasses.replace(ref, duration=min(float(ref.duration), float(ref.t[n - 1])), **cut)

    @property
    def path_following(self) -> bool:
        """Whether the law is a path-following law (:mod:`auvtrack.control.pathlaws`)."""
        return self.controller.law in PATH_LAWS

    def build(self) -> SimulationInputs:
        """The reference, the vehicle and the keyword arguments of :func:`~auvtrack.sim.engine.simulate`
        (of :func:`~auvtrack.sim.path_following.simulate_path_following` for a path-following law)."""
        if self.path_following:
            return PathFollowingInputs(self.reference(), self._vehicle, self.path_following_kwargs())
        return SimulationInputs(self.reference(), self._vehicle, self.simulate_kwargs())

    def path_following_kwargs(self, law: str | None = None) -> dict:
        """The keyword arguments of :func:`~auvtrack.sim.path_following.simulate_path_following`.

        ``law``: another registered path-following law to fly the same scenario with (for a
        comparison); it gets the settings of ``[controller.path_following]`` it takes
        (e.g. ``look_ahead``, ``min_speed``), and its defaults for the rest.
        """
        from auvtrack.control.pathlaws import law_settings

        c, p = self.controller, self.plant
        law = c.law if law is None else PATH_LAWS.get(law).name
        options = c.path_following.options() if c.path_following is not None else {}
        if law != c.law:
            options = {k: v for k, v in options.items() if k in law_settings(law)}
        kwargs = dict(law=law, plant=p.kind, substeps=p.substeps, **options)
        r = self._realism
        if r is not None and r.current is not None:
            kwargs["current_ned"] = r.current.mean.tolist()
        if self.mission.duration is not None:
            kwargs["time_limit"] = self.mission.duration
        return kwargs

    def simulate_kwargs(self) -> dict:
        """The keyword arguments of :func:`~auvtrack.sim.engine.simulate` (everything but the reference and vehicle)."""
        c, p = self.controller, self.plant
        return dict(plant=p.kind, substeps=p.substeps, law=self.control_law,
                    prediction_iterations=c.prediction_iterations, prediction_substeps=c.prediction_substeps,
                    pd_eigenvalues=c.pd_eigenvalues, observer=self._observer, disturbance=self._disturbance,
                    disturbance_feedforward=c.disturbance_feedforward, tail=self.tail, realism=self._realism,
                    thrusters=self._thrusters, law_settings=c.law_settings, start_hold=self.mission.start_hold or 0.0,
                    navigation=self._navigation)

    def to_dict(self) -> dict:
        """The validated scenario as a plain dict (str, numbers, bool, lists, dicts), without unset optional keys.

        A relative ``vehicle.file`` is given as the absolute path it was resolved to, so
        ``Scenario.from_dict(s.to_dict())`` is the same scenario anywhere.
        """
        return self.model_dump(mode="python", exclude_none=True)

    def replace(self, updates: Mapping[str, Any]) -> Scenario:
        """A new scenario with entries replaced by key path, validated like a file.

        Parameters
        ----------
        updates : mapping of str to value
            ``{"plant.kind": "rk4", "controller.law": None}``: None removes the key (its default applies).

        Raises
        ------
        ScenarioError
            If the result is not a valid scenario.
        """
        data = self.to_dict()
        for path, value in updates.items():
            *parents, last = path.split(".")
            node = data
            for part in parents:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise ScenarioError(f"{self.source}: cannot replace {path!r}: {part!r} is not a table",
                                        self.source, path)
            if value is None:
                node.pop(last, None)
            else:
                node[last] = plain_value(value)
        return Scenario.from_dict(data, source=self.source)

    def summary(self) -> str:
        """One line: vehicle, way-points, simulated time, plant and controller."""
        m, c = self.mission, self.controller
        ref = self._planned()
        if m.duration is not None:
            span = f"{self.simulated_seconds:g} s (duration)"
        else:
            span = f"{ref.t[-1]:.1f} s until rest + {self.tail:g} s tail"
        if m.start_hold:
            span = f"{m.start_hold:g} s start hold, then {span}"
        observer = "PD alone"
        if self._observer is not None:
            o = self._observer
            eig = "default eigenvalues" if o.eigenvalues is None else f"eigenvalues {o.eigenvalues}"
            observer = f"PD + GESO (m = {o.order}, {eig}, clutch {o.clutch_q:g} / {o.clutch_eps:g} s)"
        elif c.disturbance_feedforward:
            observer = "PD + disturbance feed-forward"
        n_d = len(self.disturbances)
        if self.path_following:
            opts = c.path_following.options() if c.path_following is not None else {}
            parts = [self.vehicle.name or Path(self.vehicle.file).name, f"{len(m.waypoints)} way-points",
                     f"path of {ref.duration:.1f} s", f"plant {self.plant.kind}",
                     f"path-following law {c.law}, T = {c.T:g} s" + (f", {opts}" if opts else "")]
            if self._realism is not None:
                parts.append(str(self._realism))
            return ", ".join(parts)
        parts = [self.vehicle.name or Path(self.vehicle.file).name, f"{len(m.waypoints)} way-points", span,
                 f"plant {self.plant.kind}", f"law {self.control_law}, T = {c.T:g} s, PD eigenvalues {c.pd_eigenvalues}",
                 observer, f"{n_d} disturbance{'' if n_d == 1 else 's'}"]
        if self._vehicle is not None and self._vehicle.thrusters:
            t = self._thrusters if self._thrusters is not None else ThrusterSettings()
            n_f = len(t.faults)
            parts.append(f"{len(self._vehicle.thrusters)} thrusters at {t.voltage:g} V"
                         f"{', lag compensated' if t.compensate_lag else ''}, {n_f} fault{'' if n_f == 1 else 's'}")
        if self._realism is not None:
            parts.append(str(self._realism))
        if self._navigation is not None:
            su = self._navigation.suite
            have = [k for k in ("depth", "dvl", "usbl") if getattr(su, k) is not None]
            parts.append(f"navigation: the filter's estimate from {su.name} sensors (AHRS/IMU"
                         f"{', ' + ', '.join(k.upper() if k != 'depth' else k for k in have) if have else ''})")
        if self._vehicle is not None and self._vehicle.torpedo:
            parts.append("fins and propeller unused: the law applies tau as if the vehicle were fully actuated "
                         "(law = 'los-geso' flies it with its fins)")
        return ", ".join(parts)


# ---------------------------------------------------------------------------------------------
# error messages
# ---------------------------------------------------------------------------------------------


#: one validator per top-level key, to check the sections one by one when the whole fails
_SECTION_ADAPTERS = {name: TypeAdapter(info.annotation) for name, info in Scenario.model_fields.items()}


def _valid_sections(data: Any, context: dict) -> dict:
    """The top-level sections of ``data`` that pass the schema on their own (defaults for those not given)."""
    if not isinstance(data, Mapping):
        return {}
    sections = {}
    for name, info in Scenario.model_fields.items():
        if name in data:
            try:
                sections[name] = _SECTION_ADAPTERS[name].validate_python(data[name], strict=True, context=context)
            except ValidationError:
                pass
        elif not info.is_required():
            sections[name] = info.get_default(call_default_factory=True)
    return sections


def _without(data: Any, exc: ValidationError) -> Any:
    """A copy of ``data`` without the table keys that the schema refused (the entries then take their defaults)."""
    import copy

    data = copy.deepcopy(data)
    for err in exc.errors(include_url=False):
        _drop_last_key(data, _field_loc(tuple(err["loc"])))
    return data


def _drop_last_key(data: Any, loc: tuple) -> None:
    """Remove the entry at ``loc`` from ``data``, or the table key holding it if it lies in a list."""
    keys = [j for j, part in enumerate(loc) if isinstance(part, str)]
    if not keys:
        return
    j = keys[-1]
    node = data
    for part in loc[:j]:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(node, dict):
        node.pop(loc[j], None)


def _related(a: str, b: str) -> bool:
    """Whether key path ``a`` is ``b``, lies inside it, or holds it."""
    return a == b or any(x.startswith(y + sep) for x, y in ((a, b), (b, a)) for sep in (".", "["))


def _scenario_error(found: list[_Found], source: str) -> ScenarioError:
    """One ScenarioError: the first problem in its message, all of them in ``problems`` (in section order)."""
    errors = []
    for f in sorted(found, key=lambda f: _schema_order(_loc_of(f.field))):
        allowed = f.allowed
        if allowed is None and not (f.problem and "allowed:" in f.problem):
            _, info = _walk(_loc_of(f.field))
            allowed = info.description if info is not None else None
        errors.append(ScenarioError(None, source, f.field, value=f.value, problem=f.problem, allowed=allowed))
    first, more = errors[0], len(errors) - 1
    message = str(first)
    if more:
        message += f" (and {more} more problem{'s' if more > 1 else ''} after this one)"
    return ScenarioError(message, source, first.field, value=first.value, problem=first.problem,
                         allowed=first.allowed, problems=errors)


def _key_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _loc_of(path: str) -> tuple:
    """The key path ``"disturbances[0].amplitude"`` as a pydantic location ``("disturbances", 0, "amplitude")``."""
    return tuple(int(i) if i else key for key, i in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path))


def _inner_model(annotation) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _inner_model(arg)
        if found is not None:
            return found
    return None


def _walk(loc: tuple):
    """(the model whose keys are at ``loc``, the field of the last key of ``loc``)."""
    model, info = Scenario, None
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None or part not in model.model_fields:
            return None, None
        info = model.model_fields[part]
        model = _inner_model(info.annotation)
    return model, info


def _schema_order(loc: tuple) -> tuple:
    """Where the entry at ``loc`` comes in the schema (keys in the order of the models, then unknown keys)."""
    out, model = [], Scenario
    for part in loc:
        if isinstance(part, int):
            out.append(part)
            continue
        keys = list(model.model_fields) if model is not None else []
        out.append(keys.index(part) if part in keys else len(keys))
        model = _inner_model(model.model_fields[part].annotation) if part in keys else None
    return tuple(out)


def _field_loc(loc: tuple) -> tuple:
    """A pydantic error location without the names pydantic adds for the members of a union."""
    out, model = [], Scenario
    for part in loc:
        if isinstance(part, int):
            out.append(part)
        elif model is not None and part in model.model_fields:
            out.append(part)
            model = _inner_model(model.model_fields[part].annotation)
        elif model is not None:        # an unknown key: the error is about it
            out.append(part)
            model = None
    return tuple(out)


_PROBLEMS = {
    "missing": "missing",
    "finite_number": "not a finite number",
    "literal_error": "not one of the allowed values",
    "value_error": None,
    "too_short": "too few values",
    "too_long": "too many values",
}


def _schema_problems(exc: ValidationError) -> list[_Found]:
    """Every problem pydantic found, with its key path, value and what is allowed."""
    found, seen = [], set()
    for err in exc.errors(include_url=False):
        loc = _field_loc(tuple(err["loc"]))
        path = _key_path(loc)
        if path in seen:                  # one problem per entry (a union reports each member)
            continue
        seen.add(path)
        kind, value = err["type"], err.get("input", MISSING)
        if kind == "extra_forbidden":
            parent, _ = _walk(loc[:-1])
            keys = ", ".join(parent.model_fields) if parent is not None else "none"
            found.append(_Found(path, value, "unknown key", f"one of the keys {keys}"))
            continue
        _, info = _walk(loc)
        allowed = info.description if info is not None and info.description else err["msg"]
        if kind == "missing":
            found.append(_Found(path, MISSING, None, allowed))
            continue
        if kind == "value_error":
            problem = err["msg"].removeprefix("Value error, ")
        elif kind.endswith("_type") or kind in ("model_attributes_type", "dict_type", "list_type"):
            problem = f"wrong type ({type(value).__name__})"
        elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            problem = "out of range"
        else:
            problem = _PROBLEMS.get(kind) or err["msg"]
        found.append(_Found(path, value, problem, allowed))
    return found


# ---------------------------------------------------------------------------------------------
# loading and running
# ---------------------------------------------------------------------------------------------


def parse_scenario(text: str, source: str = "scenario", base_dir: str | Path | None = None) -> Scenario:
    """Validate a scenario given as TOML text.

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        What it was read from, for the error messages.
    base_dir : str or Path, optional
        Folder that a relative ``vehicle.file`` is relative to.

    Raises
    ------
    ScenarioError
        For a TOML syntax error (with its line and column, and the line's text) or an invalid entry.
    """
    from auvtrack.model.datafile import parse_toml

    data = parse_toml(text, source, lambda message, key: ScenarioError(message, source), check=False)  # from_dict's
    return Scenario.from_dict(data, source=source, base_dir=base_dir)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The scenario file; a relative ``vehicle.file`` in it is relative to its folder.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid TOML, or holds an invalid entry: one
        message naming the file, the key path, the value and what is allowed.

    Examples
    --------
    >>> s = load_scenario("examples/paper_perturbed_geso.toml")     # doctest: +SKIP
    >>> s.controller.T, s.observer_settings.order                   # doctest: +SKIP
    (0.1, 4)
    """
    from auvtrack.model.datafile import read_toml

    path = Path(path)
    data = read_toml(path, "", lambda message, key: ScenarioError(message, str(path)), MAX_FILE_BYTES,
                     check=False)                                  # Scenario.from_dict checks the tree
    return Scenario.from_dict(data, source=str(path), base_dir=path.parent)


def shipped_scenarios() -> list[str]:
    """Names of the scenario files that ship with auvtrack (``auvtrack run NAME`` runs one)."""
    return shipped_names("scenarios")


def find_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario file by path, or a shipped scenario by name (:func:`shipped_scenarios`) if no such file exists.

    Raises
    ------
    ScenarioError
        As :func:`load_scenario`; for a name that is neither a file nor shipped, the
        message lists the shipped ones.
    """
    path = Path(name_or_path)
    if path.exists() or path.suffix == ".toml" or str(name_or_path) not in shipped_scenarios():
        if not path.exists() and path.suffix != ".toml":
            raise ScenarioError(f"{path}: no such scenario file, and no shipped scenario of that name; shipped: "
                                f"{', '.join(shipped_scenarios())}", str(path))
        return load_scenario(path)
    with resources.as_file(shipped_file("scenarios", str(name_or_path))) as shipped:
        return load_scenario(shipped)


def paper_scenario(name: str) -> Scenario:
    """One of the paper's three scenarios shipped with auvtrack (:data:`PAPER_SCENARIOS`).

    Raises
    ------
    ConfigurationError
        For a name not in :data:`PAPER_SCENARIOS`.
    """
    if name not in PAPER_SCENARIOS:
        raise ConfigurationError(f"paper scenario {name!r} is unknown; allowed: {', '.join(PAPER_SCENARIOS)}",
                                 field="name", value=name, allowed=", ".join(PAPER_SCENARIOS))
    resource = resources.files("auvtrack") / "data" / "scenarios" / PAPER_SCENARIOS[name]
    with resources.as_file(resource) as path:
        return load_scenario(path)


def run_scenario(scenario: Scenario):
    """Simulate a scenario: ``scenario.build().run()``.

    Returns
    -------
    SimulationResult
        ``diverged`` and ``message`` say if and when the loop stopped early.
    """
    return scenario.build().run()


def scenario_toml(data: dict, header: str = "") -> str:
    """A scenario dict (:meth:`Scenario.to_dict`) as the text of a scenario file (entries that are None left out).

    The text loads back (:func:`load_scenario`) to the same scenario.
    """
    import tomli_w

    def clean(value):
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items() if v is not None}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value if v is not None]
        return plain_value(value)

    lines = "".join(f"# {line}\n" for line in header.splitlines())
    return lines + ("\n" if lines else "") + tomli_w.dumps(clean(data))
