"""Scenario files: one TOML file describes one run (vehicle, mission, controller, plant, disturbances, realism).

A scenario file is read and validated once, by :func:`load_scenario`.  The
schema (pydantic models, unknown keys forbidden everywhere) checks types and
shapes; the values are then checked by the library itself, by building what the
run needs (the vehicle, the reference of the mission, the PD gains, the observer
design, the disturbances, the realism options, the Monte Carlo distributions), so
a scenario is accepted exactly when the run can be set up.  Any problem is
reported as one :class:`ScenarioError` whose message names the file, the key path
(``controller.observer.eigenvalues``), the value and what is allowed.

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
:class:`auvtrack.studies.montecarlo.Distributions`).

:meth:`Scenario.build` gives what :func:`auvtrack.sim.engine.simulate` needs,
:func:`run_scenario` runs it, :meth:`Scenario.to_dict` is the validated scenario
as a plain dict (stored with the results; :meth:`Scenario.from_dict` reads it back).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re
import tomllib
from collections.abc import Mapping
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
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from auvtrack.control.settings import default_law
from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.settings import ObserverSettings, build_controller
from auvtrack.sim.disturbances import Disturbance, Sinusoid, Step
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.studies.montecarlo import Distributions
from auvtrack.sim.realism import (
    MeasurementNoise,
    ModelUncertainty,
    OceanCurrent,
    Realism,
    Saturation,
)
from auvtrack.control.laws.sampled import sampled_gains
from auvtrack.model.vehicle import VehicleParameters, load_vehicle, shipped_vehicles

__all__ = [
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
    "paper_scenario",
    "run_scenario",
]

#: Time [s] simulated after the vehicle has come to rest (``until_rest``), unless ``tail`` says otherwise.
DEFAULT_TAIL = 30.0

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

    return {name: _default(mission_reference, name) for name in ("w_max", "omega_f", "decel")}


_MISSION_DEFAULTS = _mission_defaults()


class ScenarioError(ConfigurationError):
    """A scenario file that cannot be read, is not valid TOML, or holds an invalid entry.

    Attributes
    ----------
    source : str
        The file (or what the scenario was read from).
    path : str or None
        The key path of the invalid entry, e.g. ``"controller.observer.eigenvalues"``.
    """

    def __init__(self, message: str, source: str, path: str | None = None):
        super().__init__(message)
        self.source, self.path = source, path


class _Problem(Exception):
    """An invalid value found by the library checks of :class:`Scenario` (full key path known).

    Not a ValueError on purpose: pydantic lets it through unchanged, and the
    loaders turn it into a :class:`ScenarioError`.
    """

    def __init__(self, path: str, value: Any, message: str):
        shown = " is missing" if value is _MISSING else f" = {_show(value)}"
        super().__init__(f"{path}{shown}: {message}")
        self.path, self.value, self.message = path, value, message


#: the value of a key that is not there
_MISSING = object()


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
        return [float(v) for v in value]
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
        description="at least 2 way-points, each a row [x, y, z, u] or a table {x, y, z, u}: "
                    "position [m] (NED, z down) and surge speed u >= 0 [m/s]")
    w_max: float = Field(_MISSION_DEFAULTS["w_max"], description="peak heave speed of a vertical leg [m/s], > 0")
    omega_f: float = Field(_MISSION_DEFAULTS["omega_f"],
                           description="natural frequency of the surge-speed filter [rad/s], > 0")
    decel: float = Field(_MISSION_DEFAULTS["decel"], description="peak braking deceleration [m/s^2], > 0")
    duration: float | None = Field(None, gt=0, description="simulated time [s], a number > 0 "
                                                            "(instead of until_rest)")
    until_rest: bool | None = Field(None, description="true: run until the vehicle rests at the last way-point, "
                                                      "plus tail (the default when no duration is given)")
    tail: float | None = Field(None, ge=0, description=f"time [s] simulated after the vehicle is at rest, "
                                                       f">= 0 (default {DEFAULT_TAIL:g}; only with until_rest)")


class ObserverSection(_Section):
    """``[controller.observer]``: the GESO of section V (see :class:`auvtrack.control.settings.ObserverSettings`)."""

    enabled: bool = Field(True, description="true or false")
    order: int = Field(ObserverSettings.order, ge=1, description="the GESO order m, an integer >= 1 (the paper: 4)")
    eigenvalues: Annotated[Any, BeforeValidator(_numbers(None, scalar=True))] | None = Field(
        None, description="one number or one per observer state (m + 2 for law 'paper', m + 1 for 'sampled'), "
                          "each |lambda| < 1 (omitted: the paper's, spread over 0.04 ... 0.09)")
    last_row: Literal["integrator", "paper"] = Field(ObserverSettings.last_row,
                                                     description="'integrator' or 'paper'")
    clutch_q: float = Field(ObserverSettings.clutch_q, description="clutch exponent q, a number > 0 (the paper: 10)")
    clutch_eps: float = Field(ObserverSettings.clutch_eps,
                              description="clutch time eps [s], a number >= 0 (the paper: 6)")

    def settings(self) -> ObserverSettings:
        """The library's observer settings."""
        return ObserverSettings(order=self.order, eigenvalues=self.eigenvalues, last_row=self.last_row,
                                clutch_q=self.clutch_q, clutch_eps=self.clutch_eps)


class ControllerSection(_Section):
    """``[controller]``: sampling time, PD law, observer (see :func:`auvtrack.control.settings.build_controller`)."""

    T: float = Field(gt=0, description="the sampling time [s], a number > 0")
    pd_eigenvalues: Annotated[Any, BeforeValidator(_pd_eigenvalues)] = Field(
        _default(build_controller, "pd_eigenvalues"),
        description="eigenvalues of the error dynamics, eq. (34): one number, a pair [l1, l2], or 6 of those "
                    "(one per DOF), each |lambda| < 1")
    law: Literal["paper", "sampled"] | None = Field(
        None, description="'paper' or 'sampled' (omitted: 'paper' on the euler plant, 'sampled' on rk4)")
    prediction_iterations: int | None = Field(
        None, ge=0, description="an integer >= 0 (omitted: 0 for law 'paper', 3 for 'sampled')")
    prediction_substeps: int = Field(_default(build_controller, "prediction_substeps"), ge=1,
                                     description="an integer >= 1")
    disturbance_feedforward: bool = Field(
        False, description="true or false (true: compensate the known disturbance by eq. (37); not with an observer)")
    observer: ObserverSection | None = Field(None, description="a table (omitted: PD alone)")


class PlantSection(_Section):
    """``[plant]``: the simulated vehicle dynamics."""

    kind: Literal["euler", "rk4"] = Field("euler", description="'euler' (the paper's discrete model (26)-(27)) "
                                                               "or 'rk4' (eq. (1) under zero-order hold)")
    substeps: int = Field(10, ge=1, description="RK4 sub-steps per sampling interval, an integer >= 1")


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
    """``[montecarlo.distributions]``: what varies from run to run (see :class:`auvtrack.studies.montecarlo.Distributions`)."""

    uncertainty: float = Field(Distributions.uncertainty,
                               description="model factors drawn from U(1 - u, 1 + u), 0 <= u < 1")
    current_speed: float = Field(Distributions.current_speed, description="max constant current speed [m/s], >= 0")
    current_std: float = Field(Distributions.current_std, description="Gauss-Markov current std [m/s], >= 0")
    noise_eta: float = Field(Distributions.noise_eta, description="max position noise std [m], >= 0")
    noise_nu: float = Field(Distributions.noise_nu, description="max velocity noise std [m/s], >= 0")
    tau_max: float = Field(Distributions.tau_max, allow_inf_nan=True,
                           description="actuator limit on every DOF [N, N m], > 0 (inf: none)")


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


@functools.lru_cache(maxsize=16)
def _reference(waypoints: tuple, T: float, w_max: float, omega_f: float, decel: float):
    """Mission references are pure functions of their settings: plan each once per process."""
    import numpy as np

    from auvtrack.planning import mission_reference

    W = np.array(waypoints, dtype=float)
    return mission_reference(W[:, :3], W[:, 3], T=T, w_max=w_max, omega_f=omega_f, decel=decel)


def _blame(prefix: str, exc: Exception, values: Mapping[str, Any], aliases: Mapping[str, str] | None = None,
           section_value: Any = None) -> _Problem:
    """The library's error ``exc`` attributed to the key (of ``values``) that its message names first."""
    message = str(exc)
    names = {**{k: k for k in values}, **(aliases or {})}
    best = None
    for word, key in names.items():
        found = re.search(rf"(?<![\w.]){re.escape(word)}(?!\w)", message)
        if found and (best is None or found.start() < best[0]):
            best = (found.start(), key)
    if best is None:
        return _Problem(prefix, section_value, message)
    return _Problem(f"{prefix}.{best[1]}", values[best[1]], message)


class Scenario(_Section):
    """A validated scenario; see the module notes for the file format.

    Build one with :func:`load_scenario` (a TOML file), :func:`parse_scenario`
    (TOML text) or :meth:`from_dict`; each validates once and raises
    :class:`ScenarioError` with one message naming the key path.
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

    _source: str = PrivateAttr("scenario")
    _vehicle: VehicleParameters | None = PrivateAttr(None)
    _reference: Any = PrivateAttr(None)
    _observer: ObserverSettings | None = PrivateAttr(None)
    _disturbance: Disturbance | None = PrivateAttr(None)
    _realism: Realism | None = PrivateAttr(None)
    _distributions: Distributions | None = PrivateAttr(None)

    # -----------------------------------------------------------------------------------------
    # the library checks: build everything once, each error with its key path
    # -----------------------------------------------------------------------------------------

    @model_validator(mode="after")
    def _build_with_library(self):
        self._vehicle = self._check_vehicle()
        self._check_mission()
        self._observer = self._check_controller()
        self._disturbance = self._check_disturbances()
        self._realism = self._check_realism()
        self._distributions = self._check_montecarlo()
        return self

    def _check_vehicle(self) -> VehicleParameters:
        v = self.vehicle
        if v.name is not None and v.name not in shipped_vehicles():
            raise _Problem("vehicle.name", v.name, f"unknown vehicle; allowed: {', '.join(shipped_vehicles())} "
                                                   "(or file = a vehicle TOML file)")
        key = "name" if v.name is not None else "file"
        try:
            return load_vehicle(v.name if v.name is not None else Path(v.file))
        except AuvtrackError as exc:
            raise _Problem(f"vehicle.{key}", getattr(v, key), str(exc)) from None

    def _check_mission(self) -> None:
        m, T = self.mission, self.controller.T
        if m.duration is not None:
            if m.until_rest:
                raise _Problem("mission.until_rest", True, "until_rest = true and a duration exclude each other; "
                                                           "allowed: one of them")
            if m.tail is not None:
                raise _Problem("mission.tail", m.tail, "a tail goes with until_rest, not with a duration; "
                                                       "allowed: leave it out, or drop the duration")
            if round(m.duration / T) < 1:
                raise _Problem("mission.duration", m.duration, f"shorter than one sampling interval; "
                                                               f"allowed: >= T = {T:g} s")
        elif m.until_rest is False:
            raise _Problem("mission.until_rest", False, "the mission needs an end; allowed: until_rest = true "
                                                        "or a duration [s]")
        try:
            self._reference = _reference(tuple(map(tuple, m.waypoints)), T, m.w_max, m.omega_f, m.decel)
        except AuvtrackError as exc:
            found = re.search(r"way-point (\d+)", str(exc))
            if found and int(found.group(1)) < len(m.waypoints):
                i = int(found.group(1))
                raise _Problem(f"mission.waypoints[{i}]", m.waypoints[i], str(exc)) from None
            values = {"w_max": m.w_max, "omega_f": m.omega_f, "decel": m.decel, "waypoints": m.waypoints}
            raise _blame("mission", exc, values, {"speed": "waypoints", "speeds": "waypoints",
                                                  "way-points": "waypoints"}, m.waypoints) from None

    @property
    def control_law(self) -> str:
        """The law used: as given, else ``"paper"`` on the euler plant and ``"sampled"`` on rk4."""
        if self.controller.law is not None:
            return self.controller.law
        return default_law(self.plant.kind)

    def _check_controller(self) -> ObserverSettings | None:
        c, law = self.controller, self.control_law
        try:
            (pd_gains if law == "paper" else sampled_gains)(c.pd_eigenvalues, c.T)
        except AuvtrackError as exc:
            raise _Problem("controller.pd_eigenvalues", c.pd_eigenvalues, str(exc)) from None
        observer = None
        if c.observer is not None and c.observer.enabled:
            observer = c.observer.settings()
            try:
                observer.design(c.T, "position" if law == "paper" else "velocity")
            except AuvtrackError as exc:
                values = c.observer.model_dump()
                raise _blame("controller.observer", exc, values, {"eigenvalue": "eigenvalues", "m": "order"},
                             values) from None
        try:
            build_controller(c.T, law=law, pd_eigenvalues=c.pd_eigenvalues, observer=observer,
                             disturbance_feedforward=c.disturbance_feedforward,
                             prediction_iterations=c.prediction_iterations,
                             prediction_substeps=c.prediction_substeps)
        except AuvtrackError as exc:
            values = c.model_dump(exclude={"observer"})
            raise _blame("controller", exc, values, section_value=values) from None
        return observer

    def _check_disturbances(self) -> Disturbance | None:
        total = None
        for i, d in enumerate(self.disturbances):
            prefix = f"disturbances[{i}]"
            required, optional = _DISTURBANCE_KEYS[d.kind]
            for key in DisturbanceSection.model_fields:
                if key in ("kind",) + required + optional:
                    continue
                if getattr(d, key) is not None:
                    raise _Problem(f"{prefix}.{key}", getattr(d, key), f"not a key of a {d.kind!r} disturbance; "
                                                                       f"allowed: {', '.join(required + optional)}")
            for key in required:
                if getattr(d, key) is None:
                    raise _Problem(f"{prefix}.{key}", _MISSING, f"required for a {d.kind!r} disturbance; allowed: "
                                                            f"{DisturbanceSection.model_fields[key].description}")
            try:
                if d.kind == "sinusoid":
                    one = Sinusoid(d.amplitude, d.frequency, start=d.start, phase=d.phase or 0.0)
                else:
                    one = Step(d.value, start=d.start)
            except AuvtrackError as exc:
                values = d.model_dump()
                raise _blame(prefix, exc, values, section_value=values) from None
            total = one if total is None else total + one
        return total

    def _check_realism(self) -> Realism | None:
        r = self.realism
        if r is None:
            return None
        parts = {}
        for key, cls in (("uncertainty", ModelUncertainty), ("noise", MeasurementNoise),
                         ("saturation", Saturation), ("current", OceanCurrent)):
            section = getattr(r, key)
            if section is None:
                parts[key] = None
                continue
            values = section.model_dump()
            try:
                parts[key] = cls(**values)
            except AuvtrackError as exc:
                raise _blame(f"realism.{key}", exc, values, section_value=values) from None
        return Realism(seed=r.seed, **parts)

    def _check_montecarlo(self) -> Distributions | None:
        if self.montecarlo is None:
            return None
        values = self.montecarlo.distributions.model_dump()
        try:
            return Distributions(**values)
        except AuvtrackError as exc:
            raise _blame("montecarlo.distributions", exc, values, section_value=values) from None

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
            One message naming ``source``, the key path, the value and what is allowed.
        """
        context = {"base_dir": str(base_dir) if base_dir is not None else None}
        try:
            scenario = cls.model_validate(data, context=context)
        except ValidationError as exc:
            raise _from_validation_error(exc, source) from None
        except _Problem as exc:
            message = str(exc)
            if "allowed" not in exc.message:
                _, info = _walk(_loc_of(exc.path))
                if info is not None and info.description:
                    message += f"; allowed: {info.description}"
            raise ScenarioError(f"{source}: {message}", source, exc.path) from None
        scenario._source = source
        return scenario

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
    def distributions(self) -> Distributions:
        """The Monte Carlo distributions of ``[montecarlo.distributions]`` (the library's defaults without)."""
        return self._distributions if self._distributions is not None else Distributions()

    @property
    def tail(self) -> float:
        """Time [s] simulated after the end of the (possibly cut) reference."""
        m = self.mission
        if m.duration is None:
            return m.tail if m.tail is not None else DEFAULT_TAIL
        last = len(self._reference.t) - 1
        return max(0, round(m.duration / self.controller.T) - last) * self.controller.T

    @property
    def simulated_seconds(self) -> float:
        """The simulated time [s] of a run that does not stop early."""
        T = self.controller.T
        if self.mission.duration is not None:
            return round(self.mission.duration / T) * T
        return (len(self._reference.t) - 1) * T + round(self.tail / T) * T

    def reference(self):
        """The mission's reference sampled at T, cut to ``mission.duration`` if that is shorter."""
        ref, m = self._reference, self.mission
        if m.duration is None:
            return ref
        n = round(m.duration / self.controller.T) + 1
        if n >= len(ref.t):
            return ref
        cut = {name: getattr(ref, name)[:n] for name in ("t", "eta", "eta_dot", "eta_ddot", "theta", "phase")}
        return dataclasses.replace(ref, duration=min(float(ref.duration), float(ref.t[n - 1])), **cut)

    def build(self) -> SimulationInputs:
        """The reference, the vehicle and the keyword arguments of :func:`~auvtrack.sim.engine.simulate`."""
        c, p = self.controller, self.plant
        kwargs = dict(plant=p.kind, substeps=p.substeps, law=self.control_law,
                      prediction_iterations=c.prediction_iterations, prediction_substeps=c.prediction_substeps,
                      pd_eigenvalues=c.pd_eigenvalues, observer=self._observer, disturbance=self._disturbance,
                      disturbance_feedforward=c.disturbance_feedforward, tail=self.tail, realism=self._realism)
        return SimulationInputs(self.reference(), self._vehicle, kwargs)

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
                node[last] = _plain(value)
        return Scenario.from_dict(data, source=self.source)

    def summary(self) -> str:
        """One line: vehicle, way-points, simulated time, plant and controller."""
        m, c = self.mission, self.controller
        ref = self._reference
        if m.duration is not None:
            span = f"{self.simulated_seconds:g} s (duration)"
        else:
            span = f"{ref.t[-1]:.1f} s until rest + {self.tail:g} s tail"
        observer = "PD alone"
        if self._observer is not None:
            o = self._observer
            eig = "default eigenvalues" if o.eigenvalues is None else f"eigenvalues {o.eigenvalues}"
            observer = f"PD + GESO (m = {o.order}, {eig}, clutch {o.clutch_q:g} / {o.clutch_eps:g} s)"
        elif c.disturbance_feedforward:
            observer = "PD + disturbance feed-forward"
        n_d = len(self.disturbances)
        parts = [self.vehicle.name or Path(self.vehicle.file).name, f"{len(m.waypoints)} way-points", span,
                 f"plant {self.plant.kind}", f"law {self.control_law}, T = {c.T:g} s, PD eigenvalues {c.pd_eigenvalues}",
                 observer, f"{n_d} disturbance{'' if n_d == 1 else 's'}"]
        if self._realism is not None:
            parts.append(str(self._realism))
        return ", ".join(parts)


# ---------------------------------------------------------------------------------------------
# error messages
# ---------------------------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """Tuples and NumPy values as the lists and numbers a TOML file gives."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _show(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...]"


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


_PROBLEMS = {
    "missing": "missing",
    "finite_number": "not a finite number",
    "literal_error": "not one of the allowed values",
    "value_error": None,
    "too_short": "too few values",
    "too_long": "too many values",
}


def _from_validation_error(exc: ValidationError, source: str) -> ScenarioError:
    errors = exc.errors(include_url=False)
    err = errors[0]
    loc = tuple(err["loc"])
    path = _key_path(loc)
    kind = err["type"]
    value = err.get("input")
    if kind == "extra_forbidden":
        parent, _ = _walk(loc[:-1])
        keys = ", ".join(parent.model_fields) if parent is not None else "none"
        text = f"{path} = {_show(value)}: unknown key; allowed keys here: {keys}"
    else:
        _, info = _walk(loc)
        allowed = info.description if info is not None and info.description else err["msg"]
        if kind == "value_error":
            problem = err["msg"].removeprefix("Value error, ")
        elif kind.endswith("_type") or kind in ("model_attributes_type", "dict_type", "list_type"):
            problem = f"wrong type ({type(value).__name__})"
        elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            problem = "out of range"
        else:
            problem = _PROBLEMS.get(kind) or err["msg"]
        if kind == "missing":
            text = f"{path} is missing; allowed: {allowed}"
        else:
            text = f"{path} = {_show(value)}: {problem}; allowed: {allowed}"
    more = len(errors) - 1
    if more:
        text += f" (and {more} more problem{'s' if more > 1 else ''} after this one)"
    return ScenarioError(f"{source}: {text}", source, path)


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
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = f"{source}: not valid TOML: {exc}"
        found = re.search(r"line (\d+)", str(exc))
        lines = text.splitlines()
        if found and 1 <= int(found.group(1)) <= len(lines):
            message += f"; the line reads {lines[int(found.group(1)) - 1].strip()!r}"
        raise ScenarioError(message, source) from None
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
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc.strerror or exc}", str(path)) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", str(path)) from None
    return parse_scenario(text, source=str(path), base_dir=path.parent)


def paper_scenario(name: str) -> Scenario:
    """One of the paper's three scenarios shipped with auvtrack (:data:`PAPER_SCENARIOS`).

    Raises
    ------
    ConfigurationError
        For a name not in :data:`PAPER_SCENARIOS`.
    """
    if name not in PAPER_SCENARIOS:
        raise ConfigurationError(f"paper scenario {name!r} is unknown; allowed: {', '.join(PAPER_SCENARIOS)}")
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
