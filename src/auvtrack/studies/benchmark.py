"""Controller benchmark: scenarios x controllers x Monte Carlo draws, with a leaderboard that counts every run.

``auvtrack benchmark SUITE.toml`` answers *how does the paper's PD + GESO compare with
what I would use instead?*  A suite file names scenarios (scenario files, or shipped
ones by name), controllers (a registered law with its settings and observer, as in a
scenario's ``[controller]``) and what is drawn per run: the controller's model
parameters (:class:`~auvtrack.sim.realism.ParameterUncertainty`, each parameter
independently), a random constant current added to the scenario's own, measurement
noise.  Draw i of scenario s uses ``numpy.random.default_rng([seed, s, i])`` and every
controller meets the same draw (a paired comparison), so a cell of the table is a pure
function of the suite and its seed: local cores and Dask give the same numbers.

Per run the metrics of :data:`METRICS`; a run *fails* if it diverged, lost track
(an attitude error beyond :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`) or its
position error exceeded the suite's ``lost_position_m``.  Statistics count every run
(:mod:`auvtrack.studies.statistics`): the failure rate is the first column and a
failed run's metrics count as +inf, so a percentile that falls on one reads "failed".

Outputs in the folder: ``leaderboard.md`` and ``leaderboard.csv`` (per scenario,
controllers ranked by failure rate, then p95 of the maximum position error),
``runs.nc`` (every run's metrics and draws, one NetCDF file), ``benchmark.json`` (the
suite and the summary), and per scenario ``boxplots-<scenario>.png`` (the
distribution of each metric per controller) and ``median-run-<scenario>.png`` (the
position error against time of each controller's median run).  A study stopped early
writes what it finished, marked ``complete: false``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from auvtrack.errors import ConfigurationError, validation_error
from auvtrack.io.files import output_folder, write_json, write_text
from auvtrack.model.shipped import shipped_file, shipped_names
from auvtrack.sim.engine import LOST_POSITION_M
from auvtrack.sim.realism import ParameterUncertainty
from auvtrack.studies.statistics import HEADER_NOTE, cell, percentiles_counting_failures
from auvtrack.studies.tasks import JOURNAL, Journal, Tasks, check_study_size, run_study, study_folder

__all__ = ["Suite", "load_suite", "find_suite", "shipped_suites", "METRICS", "run_draw", "run_kwargs", "run_benchmark",
           "summarise", "leaderboard_markdown", "add_parser", "run"]

#: name -> (description, unit); every metric is smaller-is-better
METRICS = {
    "max_position_error_m": ("maximum position error |p - p_d|", "m"),
    "rms_position_error_m": ("RMS position error", "m"),
    "max_attitude_error_rad": ("maximum attitude error |Theta - Theta_d| (angles wrapped)", "rad"),
    "max_yaw_error_rad": ("maximum yaw error |psi - psi_d| (wrapped)", "rad"),
    "rms_attitude_error_rad": ("RMS attitude error", "rad"),
    "iae_position_m_s": ("integral of the absolute position error", "m s"),
    "control_energy": ("control energy, integral of |tau|^2", "N^2 s"),
    "tau_total_variation": ("total variation of tau, sum of |tau(k+1) - tau(k)|_1", "N"),
    "saturation_time_s": ("time with an actuator at its limit", "s"),
    "start_hold_max_position_error_m": ("maximum position error during the start hold before the mission "
                                        "(mission.start_hold; 0 without one)", "m"),
    "max_position_estimate_error_m": ("maximum error |p - p_hat| of the navigation estimate the controller flew on "
                                      "([navigation]; 0 on the true state)", "m"),
}
PERCENTILES = (50, 95)
#: the largest suite file read [bytes]
MAX_SUITE_FILE_BYTES = 1_000_000
#: the leaderboard's columns (the CSV has every metric), and after them any other metric the suite lists
BOARD = ("max_position_error_m", "rms_position_error_m", "max_attitude_error_rad", "iae_position_m_s",
         "control_energy", "tau_total_variation", "saturation_time_s")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SuiteScenario(_Strict):
    """One ``[[scenarios]]`` entry: a name for the tables and a scenario (a file, or a shipped name)."""

    name: str = Field(min_length=1)
    scenario: str | dict = Field(description="a scenario file (relative to the suite), a shipped scenario's name, "
                                             "or a scenario table written out")
    set: dict[str, Any] = Field(default_factory=dict, description="entries replaced in the scenario, by key path "
                                                                  "(e.g. \"plant.kind\" = \"rk4\")")


class SuiteController(_Strict):
    """One ``[[controllers]]`` entry: a registered law and its settings (the keys of ``[controller]``)."""

    name: str = Field(min_length=1)
    law: str
    pd_eigenvalues: Any = None
    observer: dict | None = None
    law_settings: dict | None = None
    prediction_iterations: int | None = None

    @field_validator("law")
    @classmethod
    def _registered(cls, value: str) -> str:
        from auvtrack.control.laws import LAWS

        if value not in LAWS:
            raise ValueError(f"unknown control law; registered: {', '.join(map(repr, LAWS.names()))}")
        return value


class SuiteDraws(_Strict):
    """``[draws]``: what varies from run to run besides the model parameters."""

    current_speed: float = Field(0.0, ge=0, allow_inf_nan=False,
                                 description="a constant current of speed U(0, this) [m/s], random heading, added "
                                             "to the scenario's own")
    noise_position: float = Field(0.0, ge=0, allow_inf_nan=False, description="white noise std on x, y, z [m]")
    noise_angle: float = Field(0.0, ge=0, allow_inf_nan=False, description="white noise std on the angles [rad]")
    noise_velocity: float = Field(0.0, ge=0, allow_inf_nan=False, description="white noise std on u, v, w [m/s]")
    noise_rate: float = Field(0.0, ge=0, allow_inf_nan=False, description="white noise std on p, q, r [rad/s]")


class Suite(_Strict):
    """A benchmark suite file (see the module notes)."""

    name: str = Field(min_length=1)
    description: str = ""
    draws: int = Field(100, ge=1, strict=True, description="Monte Carlo draws per scenario, an integer >= 1")
    seed: int = Field(0, ge=0, strict=True)
    lost_position_m: float = Field(LOST_POSITION_M, gt=0, allow_inf_nan=False,
                                   description="a run whose position error exceeds this [m] is lost (a failure)")
    metrics: list[str] | None = Field(None, description="metrics to report (default: all)")
    scenarios: list[SuiteScenario] = Field(min_length=1)
    controllers: list[SuiteController] = Field(min_length=1)
    uncertainty: dict[str, Annotated[float, Field(strict=True)]] = Field(
        default_factory=dict, description="+- fraction per model parameter")
    draw: SuiteDraws = Field(default_factory=SuiteDraws, alias="random")

    @field_validator("metrics")
    @classmethod
    def _known(cls, value):
        if value is None:
            return value
        for m in value:
            if m not in METRICS:
                raise ValueError(f"unknown metric {m!r}; allowed: {', '.join(METRICS)}")
        return value

    @field_validator("uncertainty")
    @classmethod
    def _bounds(cls, value):
        allowed = [f.name for f in ParameterUncertainty.__dataclass_fields__.values()]
        for key in value:
            if key not in allowed:
                raise ValueError(f"unknown parameter {key!r}; allowed: {', '.join(allowed)}")
        return value

    @property
    def reported(self) -> list[str]:
        return list(self.metrics or METRICS)

    def parameter_uncertainty(self) -> ParameterUncertainty:
        return ParameterUncertainty(**self.uncertainty)


def suite_from_dict(data: dict, source: str = "suite", base_dir: Path | None = None) -> Suite:
    """Validate a suite; its scenarios are loaded and each controller is checked on each (one line per problem).

    Raises
    ------
    ConfigurationError
        Naming the file and the key.
    """
    try:
        suite = Suite.model_validate(data)
    except ValidationError as exc:
        raise validation_error(source, exc) from None
    for key, bound in suite.uncertainty.items():
        try:
            ParameterUncertainty(**{key: bound})
        except ConfigurationError as exc:
            allowed = str(exc).split("; allowed: ", 1)[-1]
            raise ConfigurationError(f"{source}: uncertainty.{key} = {bound!r}; allowed: {allowed}",
                                     field=f"uncertainty.{key}") from None
    names = [s.name for s in suite.scenarios]
    if len(set(names)) != len(names) or len({c.name for c in suite.controllers}) != len(suite.controllers):
        raise ConfigurationError(f"{source}: scenarios and controllers need distinct names", field="name")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    resolved = []
    for i, s in enumerate(suite.scenarios):
        scenario = _resolve_scenario(s.scenario, base, f"{source}: scenarios[{i}].scenario")
        if s.set:
            try:
                scenario = scenario.replace(s.set)
            except ConfigurationError as exc:
                raise ConfigurationError(f"{source}: scenarios[{i}].set: {exc}", field=f"scenarios[{i}].set") from None
        resolved.append(SuiteScenario(name=s.name, scenario=scenario.to_dict()))
        for j, c in enumerate(suite.controllers):
            try:
                scenario.replace(_controller_updates(c))
            except ConfigurationError as exc:
                raise ConfigurationError(f"{source}: controllers[{j}] ({c.name!r}) on scenario {s.name!r}: {exc}",
                                         field=f"controllers[{j}]") from None
    return suite.model_copy(update={"scenarios": resolved})


def _resolve_scenario(name: str | dict, base: Path, where: str):
    from auvtrack.io.scenario import Scenario, find_scenario, load_scenario, shipped_scenarios

    if isinstance(name, dict):
        try:
            return Scenario.from_dict(name, source=where, base_dir=base)
        except ConfigurationError as exc:
            raise ConfigurationError(str(exc), field="scenario") from None
    path = (base / name) if not Path(name).is_absolute() else Path(name)
    try:
        if path.exists():
            return load_scenario(path)
        return find_scenario(name)
    except ConfigurationError as exc:
        text = str(exc)
        if "shipped" not in text:
            text += f" (shipped: {', '.join(shipped_scenarios())})"
        raise ConfigurationError(f"{where} = {name!r}: {text}", field="scenario") from None


def _controller_updates(c: SuiteController) -> dict:
    updates: dict = {"controller.law": c.law, "controller.observer": c.observer,
                     "controller.law_settings": c.law_settings,
                     "controller.prediction_iterations": c.prediction_iterations,
                     "controller.disturbance_feedforward": None}
    if c.pd_eigenvalues is not None:
        updates["controller.pd_eigenvalues"] = c.pd_eigenvalues
    return updates


def shipped_suites() -> list[str]:
    """Names of the suites that ship with auvtrack (``auvtrack benchmark NAME``)."""
    return shipped_names("suites")


def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite TOML file (one-line errors naming the file and key)."""
    from auvtrack.model.datafile import read_toml

    path = Path(path)
    data = read_toml(path, "", lambda message, key: ConfigurationError(message, field=key or "suite"),
                     MAX_SUITE_FILE_BYTES)
    return suite_from_dict(data, str(path), path.parent)


def find_suite(name_or_path: str | Path) -> Suite:
    """A suite file by path, or a shipped suite by name."""
    path = Path(name_or_path)
    if path.exists() or str(name_or_path) not in shipped_suites():
        if not path.exists():
            raise ConfigurationError(f"{path}: no such suite file, and no shipped suite of that name; shipped: "
                                     f"{', '.join(shipped_suites())}", field="suite")
        return load_suite(path)
    from importlib import resources

    with resources.as_file(shipped_file("suites", str(name_or_path))) as shipped:
        return load_suite(shipped)


# ----------------------------------------------------------------------------------------------- one draw

@functools.lru_cache(maxsize=8)
def _inputs(suite_json: str, s: int):
    """(suite, base scenario inputs, per-controller simulate kwargs) of scenario s, planned once per process."""
    from auvtrack.io.scenario import Scenario

    suite = Suite.model_validate(json.loads(suite_json))
    base = Scenario.from_dict(suite.scenarios[s].scenario, source=suite.scenarios[s].name)
    inputs = base.build()
    kwargs = [base.replace(_controller_updates(c)).simulate_kwargs() for c in suite.controllers]
    return suite, inputs, kwargs


def run_steps(inputs) -> int:
    """The steps a run of these simulation inputs takes: its start hold (none unless set), the reference's, then
    its tail (30 s unless set)."""
    T = float(inputs.reference.T)
    return (int(round(inputs.kwargs.get("start_hold", 0.0) / T)) + len(inputs.reference.eta) - 1
            + int(round(inputs.kwargs.get("tail", 30.0) / T)))


def _draw(suite: Suite, inputs, s: int, i: int) -> dict:
    """The random inputs of draw i of scenario s (the same for every controller)."""
    from auvtrack.sim.realism import realize

    rng = np.random.default_rng([suite.seed, s, i])
    vehicle, reference = inputs.vehicle, inputs.reference
    T = float(reference.T)
    n = run_steps(inputs)
    factors = suite.parameter_uncertainty().draw(rng)
    d = suite.draw
    speed, heading = rng.uniform(0.0, d.current_speed), rng.uniform(-math.pi, math.pi)
    own = realize(inputs.kwargs.get("realism"), vehicle, n, T).get("current_ned")
    current = (np.zeros((n, 3)) if own is None else own) + [speed * math.cos(heading), speed * math.sin(heading), 0.0]
    std_eta = np.array([d.noise_position] * 3 + [d.noise_angle] * 3)
    std_nu = np.array([d.noise_velocity] * 3 + [d.noise_rate] * 3)
    noise_eta = rng.standard_normal((n, 6)) * std_eta
    noise_nu = rng.standard_normal((n, 6)) * std_nu
    kwargs = {"controller_vehicle": ParameterUncertainty.apply(vehicle, factors), "current_ned": current,
              "noise_eta": noise_eta, "noise_nu": noise_nu}
    nav = inputs.kwargs.get("navigation")
    if nav is not None:
        # a scenario flown on navigation measures through its sensors: their draws are the run's noise
        kwargs.update(noise_eta=None, noise_nu=None,
                      navigation=dataclasses.replace(nav, seed=[suite.seed, s, i, *np.atleast_1d(nav.seed).tolist()]))
    return {"factors": factors, "current": current[0].tolist(), "kwargs": kwargs}


def _saturated_steps(res, tau_max: np.ndarray | None, vehicle) -> int:
    if vehicle is not None and vehicle.thrusters and res.pwm.size:
        lo = np.array([th.pwm_min for th in vehicle.thrusters])
        hi = np.array([th.pwm_max for th in vehicle.thrusters])
        with np.errstate(invalid="ignore"):
            return int(np.any((res.pwm <= lo + 1e-9) | (res.pwm >= hi - 1e-9), axis=1).sum())
    if tau_max is None or not np.any(np.isfinite(tau_max)) or not len(res.tau):
        return 0
    with np.errstate(invalid="ignore"):
        return int(np.any(np.abs(res.tau) >= tau_max * (1.0 - 1e-9), axis=1).sum())


def _estimate_error(res) -> float:
    """The largest |p - p_hat| of a run flown on navigation (0 on the true state); +inf if the estimate broke."""
    eta_hat = getattr(res, "eta_hat", ())
    if not len(eta_hat):
        return 0.0
    e = np.linalg.norm(res.eta[:, :3] - eta_hat[:, :3], axis=1)
    return float(e.max()) if np.all(np.isfinite(e)) else math.inf


def run_metrics(res, lost_position_m: float, tau_max=None, vehicle=None) -> dict:
    """The metrics of :data:`METRICS` of one run, its failure flags, and its steps."""
    T = float(res.T)
    m = res.metrics(lost_position_m=lost_position_m)
    with np.errstate(all="ignore"):
        err = res.eta - res.eta_d
        ang = (err[:, 3:] + np.pi) % (2 * np.pi) - np.pi
        pos = np.linalg.norm(err[:, :3], axis=1)
        att = np.linalg.norm(ang, axis=1)
        tau = res.tau
        values = {
            "max_position_error_m": float(np.max(pos)) if len(pos) else 0.0,
            "rms_position_error_m": float(np.sqrt(np.mean(pos ** 2))) if len(pos) else 0.0,
            "max_attitude_error_rad": float(np.max(att)) if len(att) else 0.0,
            "max_yaw_error_rad": float(np.max(np.abs(ang[:, 2]))) if len(ang) else 0.0,
            "rms_attitude_error_rad": float(np.sqrt(np.mean(att ** 2))) if len(att) else 0.0,
            "iae_position_m_s": float(np.sum(pos[1:]) * T),
            "control_energy": float(np.sum(tau ** 2) * T),
            "tau_total_variation": float(np.sum(np.abs(np.diff(tau, axis=0)))) if len(tau) > 1 else 0.0,
            "saturation_time_s": _saturated_steps(res, None if tau_max is None else np.asarray(tau_max), vehicle) * T,
            "start_hold_max_position_error_m": float(res.hold.get("max_position_error_m", 0.0)),
            "max_position_estimate_error_m": _estimate_error(res),
        }
    lost = bool(m["tracking_lost"]) or not (values["max_position_error_m"] <= lost_position_m)
    broken = bool(m["diverged"]) or not all(math.isfinite(v) for v in values.values())
    return {**values, "diverged": bool(m["diverged"]), "lost": lost and not m["diverged"],
            "failed": broken or lost, "steps": int(m["steps"])}


def run_kwargs(kwargs: dict, drawn: dict) -> dict:
    """The keyword arguments of :func:`~auvtrack.sim.engine.simulate` for a controller's ``kwargs`` on a draw."""
    return {**kwargs, **drawn["kwargs"], "progress": False}


def run_draw(suite_json: str, s: int, i: int, keep_series: bool = False) -> dict:
    """Draw i of scenario s for every controller of the suite: its draws and each controller's metrics.

    ``keep_series``: also the position error against time of each run (for the median-run figure).
    """
    from auvtrack.sim.engine import simulate

    suite, inputs, kwargs = _inputs(suite_json, s)
    drawn = _draw(suite, inputs, s, i)
    out = {"scenario": s, "draw": i, "factors": {k: np.atleast_1d(v).tolist() for k, v in drawn["factors"].items()},
           "current": drawn["current"], "controllers": []}
    for kw in kwargs:
        tau_max = kw.get("tau_max")
        realism = kw.get("realism")
        if tau_max is None and realism is not None and realism.saturation is not None:
            tau_max = realism.saturation.tau_max
        res = simulate(inputs.reference, inputs.vehicle, **run_kwargs(kw, drawn))
        one = run_metrics(res, suite.lost_position_m, tau_max, inputs.vehicle)
        if keep_series:
            with np.errstate(all="ignore"):
                one["series"] = (res.t.tolist(), np.linalg.norm(res.eta[:, :3] - res.eta_d[:, :3], axis=1).tolist())
        out["controllers"].append(one)
    return out


# ------------------------------------------------------------------------------------------- the study

def _suite_json(suite: Suite) -> str:
    """The resolved suite as JSON (its scenarios written out): what every task gets, and what runs.nc records."""
    return json.dumps(suite.model_dump(by_alias=True), sort_keys=True)


def _check_navigation_noise(suite: Suite) -> None:
    """A scenario flown on navigation measures through its sensors: the suite's white noise would be a second noise."""
    d = suite.draw
    noisy = [k for k in ("noise_position", "noise_angle", "noise_velocity", "noise_rate") if getattr(d, k) > 0]
    if not noisy:
        return
    for sc in suite.scenarios:
        if isinstance(sc.scenario, dict) and sc.scenario.get("navigation") is not None:
            raise ConfigurationError(f"random.{noisy[0]} = {getattr(d, noisy[0])!r} with scenario {sc.name!r} flown on "
                                     "[navigation]: its sensors are its measurement noise; allowed: 0 (or no "
                                     "[navigation] in the scenario)", field=f"random.{noisy[0]}")


def run_benchmark(suite: Suite, *, draws: int | None = None, seed: int | None = None, workers: int | None = None,
                  scheduler=None, out: Path | None = None, progress: bool | None = None,
                  connect_timeout: float = 10.0, stall_timeout: float = 60.0, figures: bool = True,
                  resume: bool = False) -> dict:
    """Run the suite; returns the summary (and writes every output to ``out``, also after a failure or a stop).

    ``draws`` and ``seed`` replace the suite's.  ``scheduler``: a Dask scheduler address
    or client; else ``workers`` local processes (default every core).  With ``out``,
    each finished draw is recorded in ``out/journal.jsonl``; ``resume=True`` continues
    the study recorded there (the same suite, draws and seed), running only the draws
    it lacks, and ends with the result of an uninterrupted study.
    """
    from auvtrack.sim.engine import progress_bar

    updates = {k: v for k, v in (("draws", draws), ("seed", seed)) if v is not None}
    for key, value in updates.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < (1 if key == "draws" else 0):
            raise ConfigurationError(f"--{key} {value!r}; allowed: an integer >= {1 if key == 'draws' else 0}",
                                     field=f"--{key}")
    if resume and out is None:
        raise ConfigurationError("resume needs the output folder of the interrupted study", field="--resume")
    suite = suite.model_copy(update=updates)
    check_study_size(len(suite.scenarios) * len(suite.controllers) * suite.draws,
                     f"{len(suite.scenarios)} scenarios x {len(suite.controllers)} controllers x {suite.draws:,} draws",
                     "draws")
    _check_navigation_noise(suite)
    text = _suite_json(suite)
    draws = suite.draws
    tasks = Tasks(len(suite.scenarios) * draws, lambda k: (text, k // draws, k % draws))   # made as they go out
    done: dict[int, dict] = {}
    start = time.perf_counter()
    engine = f"dask {scheduler}" if isinstance(scheduler, str) else ("dask" if scheduler is not None else "local")
    complete = False
    if out is not None:
        out = output_folder(out)
    # the journal first: it refuses a folder whose interrupted study would be lost, before anything is removed
    journal = Journal(Path(out) / JOURNAL, json.loads(text), resume=resume) if out is not None else None
    if out is not None and not resume:
        clear_outputs(out)
    try:
        left = len(tasks) - (len(journal.done) if journal is not None else 0)
        if scheduler is None and left:                       # local processes: each loop compiled once, in parallel
            from auvtrack.studies.precompile import compile_suite_ahead

            compile_suite_ahead(suite, suite.name, workers=workers)
        with progress_bar(len(tasks), progress, unit="draw", desc="benchmark") as bar:
            run_study(run_draw, tasks, done, journal=journal, bar=bar, workers=workers, scheduler=scheduler,
                      connect_timeout=connect_timeout, stall_timeout=stall_timeout)
        complete = True
        if journal is not None:
            journal.finish()
    finally:
        if journal is not None:
            journal.close()
        results = [done[i] for i in sorted(done)]
        if out is not None and (results or complete):
            write_outputs(suite, results, out, time.perf_counter() - start, engine, complete, figures)
    return summarise(suite, results, time.perf_counter() - start, engine, complete)


def _table(suite: Suite, results: list[dict]) -> dict:
    """metric -> array (scenario, controller, draw) of values (NaN where not run), and the failure flags."""
    shape = (len(suite.scenarios), len(suite.controllers), suite.draws)
    arrays = {m: np.full(shape, np.nan) for m in METRICS}
    flags = {f: np.zeros(shape, dtype=bool) for f in ("failed", "diverged", "lost", "done")}
    steps = 0
    for r in results:
        for c, one in enumerate(r["controllers"]):
            for m in METRICS:
                arrays[m][r["scenario"], c, r["draw"]] = one[m]
            for f in ("failed", "diverged", "lost"):
                flags[f][r["scenario"], c, r["draw"]] = one[f]
            flags["done"][r["scenario"], c, r["draw"]] = True
            steps += one["steps"]
    return {"values": arrays, "flags": flags, "steps": steps}


def summarise(suite: Suite, results: list[dict], wall: float, engine: str, complete: bool) -> dict:
    """Per scenario and controller: runs, failures, failure rate and the percentiles of each metric (failures +inf)."""
    tab = _table(suite, results)
    summary = {}
    for s, sc in enumerate(suite.scenarios):
        rows = []
        for c, ctrl in enumerate(suite.controllers):
            done = tab["flags"]["done"][s, c]
            failed = tab["flags"]["failed"][s, c][done]
            row = {"controller": ctrl.name, "law": ctrl.law, "runs": int(done.sum()), "failed": int(failed.sum()),
                   "diverged": int(tab["flags"]["diverged"][s, c][done].sum()),
                   "lost": int(tab["flags"]["lost"][s, c][done].sum()),
                   "failure_rate": float(failed.mean()) if done.any() else math.nan}
            for m in suite.reported:
                values = tab["values"][m][s, c][done]
                row[m] = dict(zip((f"p{p}" for p in PERCENTILES),
                                  percentiles_counting_failures(values, failed, PERCENTILES)))
            rows.append(row)
        key = "max_position_error_m" if "max_position_error_m" in suite.reported else suite.reported[0]
        rows.sort(key=lambda r: (r["failure_rate"], r[key]["p95"], r[key]["p50"]))
        summary[sc.name] = rows
    return {"suite": suite.name, "description": suite.description, "seed": suite.seed, "draws": suite.draws,
            "complete": complete, "engine": engine, "wall_seconds": wall, "vehicle_steps": tab["steps"],
            "runs_done": len(results) * len(suite.controllers), "statistics": HEADER_NOTE,
            "lost_position_m": suite.lost_position_m, "metrics": {m: METRICS[m] for m in suite.reported},
            "board": [m for m in BOARD if m in suite.reported] + [m for m in suite.metrics or () if m not in BOARD],
            "summary": summary}


def leaderboard_markdown(data: dict) -> str:
    """The leaderboard: one table per scenario, failure rate first, then p50 / p95 of the metrics."""
    lines = [f"# Benchmark: {data['suite']}", ""]
    if data["description"]:
        lines += [data["description"], ""]
    lines += [f"{data['draws']} draws per scenario, seed {data['seed']}; a run fails when it diverges, loses track "
              f"or its position error exceeds {data['lost_position_m']:g} m.  {data['statistics']}."
              + ("" if data["complete"] else "  **Incomplete: the study stopped early.**"), ""]
    # the board's columns, and the metrics a suite lists beyond them (the CSV has every metric)
    cols = data.get("board") or [m for m in BOARD if m in data["metrics"]]
    for scenario, rows in data["summary"].items():
        lines += [f"## {scenario}", "",
                  "| rank | controller | failure rate | " + " | ".join(
                      f"{m.removesuffix('_m').removesuffix('_rad').removesuffix('_s')} p50 / p95 "
                      f"[{data['metrics'][m][1]}]" for m in cols) + " |",
                  "|---:|---|---:|" + "---:|" * len(cols)]
        for rank, r in enumerate(rows, 1):
            rate = f"{100 * r['failure_rate']:.1f} % ({r['failed']}/{r['runs']})" if r["runs"] else "n/a"
            cells = [f"{cell(r[m]['p50'])} / {cell(r[m]['p95'])}" for m in cols]
            lines.append(f"| {rank} | {r['controller']} | {rate} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def leaderboard_csv(data: dict) -> str:
    """One row per scenario and controller: rank, failures, and p50, p95 of every reported metric."""
    import csv
    import io

    buf = io.StringIO()
    metrics = list(data["metrics"])
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["scenario", "rank", "controller", "law", "runs", "failed", "diverged", "lost", "failure_rate"]
                    + [f"{m}_p{p}" for m in metrics for p in PERCENTILES])
    for scenario, rows in data["summary"].items():
        for rank, r in enumerate(rows, 1):
            writer.writerow([scenario, rank, r["controller"], r["law"], r["runs"], r["failed"], r["diverged"], r["lost"],
                             f"{r['failure_rate']:.6g}"]
                            + ["failed" if r[m][f"p{p}"] == math.inf else f"{r[m][f'p{p}']:.6g}"
                               for m in metrics for p in PERCENTILES])
    return buf.getvalue()


def runs_dataset(suite: Suite, results: list[dict], complete: bool):
    """Every run as one xarray Dataset: metrics and flags over (scenario, controller, draw), draws over (scenario, draw)."""
    import xarray as xr

    tab = _table(suite, results)
    coords = {"scenario": [s.name for s in suite.scenarios], "controller": [c.name for c in suite.controllers],
              "draw": np.arange(suite.draws)}
    data_vars = {m: (("scenario", "controller", "draw"), v, {"long_name": METRICS[m][0], "units": METRICS[m][1]})
                 for m, v in tab["values"].items()}
    for f, meaning in (("failed", "the run diverged, lost track or exceeded lost_position_m"),
                       ("diverged", "the state left the sound range"), ("lost", "tracking lost without divergence"),
                       ("done", "the run was computed (false: the study stopped before it)")):
        data_vars[f] = (("scenario", "controller", "draw"), tab["flags"][f].astype(np.int8), {"long_name": meaning})
    n_s = len(suite.scenarios)
    factors: dict[str, np.ndarray] = {}
    current = np.full((n_s, suite.draws, 3), np.nan)
    for r in results:
        for k, v in r["factors"].items():
            factors.setdefault(k, np.full((n_s, suite.draws, len(v)), np.nan))[r["scenario"], r["draw"]] = v
        current[r["scenario"], r["draw"]] = r["current"]
    for k, v in factors.items():
        unit = "m" if k == "cg_offset" else "1"
        data_vars[f"drawn_{k}"] = (("scenario", "draw", f"{k}_index"), v,
                                   {"long_name": f"drawn {k.replace('_', ' ')} of the controller's model", "units": unit})
    data_vars["drawn_current_ned"] = (("scenario", "draw", "axis"), current,
                                      {"long_name": "drawn constant current (plus the scenario's own), NED, at t=0",
                                       "units": "m s-1"})
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs.update({"title": f"auvtrack benchmark {suite.name}", "suite": _suite_json(suite),
                     "complete": int(complete), "statistics": HEADER_NOTE, "Conventions": "CF-1.8"})
    return ds


#: the files a study writes into its folder (figures: :func:`write_figures`)
OUTPUTS = ("leaderboard.md", "leaderboard.csv", "benchmark.json", "runs.nc")


def clear_outputs(out: Path) -> None:
    """Remove an earlier study's outputs from ``out``: a new study's folder holds only its own files."""
    for old in [*(out / name for name in OUTPUTS), *out.glob("boxplots-*.png"), *out.glob("median-run-*.png")]:
        old.unlink(missing_ok=True)


def write_outputs(suite: Suite, results: list[dict], out: Path, wall: float, engine: str, complete: bool,
                  figures: bool = True) -> list[Path]:
    """Write leaderboard.md, leaderboard.csv, runs.nc, benchmark.json and the figures (each atomically).

    The figures of an earlier study in ``out`` are removed first, so that none passes for
    this one's; an incomplete study (stopped) gets no figures, only its tables and runs.
    """
    from auvtrack.io.files import atomic_write

    clear_outputs(out)

    data = summarise(suite, results, wall, engine, complete)
    written = [write_text(out / "leaderboard.md", leaderboard_markdown(data)),
               write_text(out / "leaderboard.csv", leaderboard_csv(data)),
               write_json(out / "benchmark.json", {**data, "suite_file": json.loads(_suite_json(suite))})]
    ds = runs_dataset(suite, results, complete)
    written.append(atomic_write(out / "runs.nc", lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf")))
    if figures and results and complete:
        written += write_figures(suite, results, data, out)
    return written


def _median_draw(values: np.ndarray, failed: np.ndarray) -> int:
    v = np.where(failed | ~np.isfinite(values), np.inf, values)
    p50 = np.percentile(v, 50, method="inverted_cdf")
    return int(np.flatnonzero(v == p50)[0])


def write_figures(suite: Suite, results: list[dict], data: dict, out: Path) -> list[Path]:
    """Per scenario: box plots of each metric per controller, and the position error of each median run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvtrack.io.files import atomic_write

    tab = _table(suite, results)
    text = _suite_json(suite)
    names = [c.name for c in suite.controllers]
    written = []
    for s, sc in enumerate(suite.scenarios):
        metrics = suite.reported
        cols = 4 if len(metrics) > 4 else len(metrics)
        rows = math.ceil(len(metrics) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
        for ax, m in zip(axes.flat, metrics):
            done = tab["flags"]["done"][s]
            boxes, labels = [], []
            for c, name in enumerate(names):
                ok = done[c] & ~tab["flags"]["failed"][s, c]
                v = tab["values"][m][s, c][ok]
                boxes.append(v[v > 0] if np.any(v > 0) else [np.nan])
                n_fail = int((done[c] & tab["flags"]["failed"][s, c]).sum())
                labels.append(name + (f"\n{n_fail} failed" if n_fail else ""))
            ax.boxplot(boxes, tick_labels=labels, showfliers=True)
            ax.set_yscale("log")
            ax.set_title(f"{m} [{METRICS[m][1]}]", fontsize=9)
            ax.tick_params(axis="x", labelrotation=60, labelsize=7)
            for tick, label in zip(ax.get_xticklabels(), labels):
                if "failed" in label:
                    tick.set_color("red")
        for ax in list(axes.flat)[len(metrics):]:
            ax.set_visible(False)
        fig.suptitle(f"{suite.name}: {sc.name} (successful runs; failures counted under each box)", fontsize=10)
        fig.tight_layout()
        target = out / f"boxplots-{_slug(sc.name)}.png"
        written.append(atomic_write(target, lambda tmp, fig=fig: fig.savefig(tmp, dpi=110, format="png")))
        plt.close(fig)

        fig, ax = plt.subplots(figsize=(8, 4.5))
        values = tab["values"]["max_position_error_m"][s]
        for c, name in enumerate(names):
            done = tab["flags"]["done"][s, c]
            if not done.any():
                continue
            idx = np.flatnonzero(done)
            i = int(idx[_median_draw(values[c][done], tab["flags"]["failed"][s, c][done])])
            series = run_draw(text, s, i, keep_series=True)["controllers"][c]["series"]
            t, e = np.asarray(series[0]), np.asarray(series[1])
            ok = np.isfinite(e) & (e > 0)
            label = f"{name} (draw {i}{', failed' if tab['flags']['failed'][s, c, i] else ''})"
            ax.semilogy(t[ok], e[ok], label=label, lw=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|p - p_d| [m]")
        ax.set_title(f"{sc.name}: position error of each controller's median run (by max position error)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        target = out / f"median-run-{_slug(sc.name)}.png"
        written.append(atomic_write(target, lambda tmp, fig=fig: fig.savefig(tmp, dpi=110, format="png")))
        plt.close(fig)
    return written


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in name.lower()).strip("-")


# --------------------------------------------------------------------------------------------------- CLI

def add_parser(sub) -> None:
    """Register ``auvtrack benchmark SUITE``."""
    p = sub.add_parser("benchmark", help="controllers side by side over scenarios and Monte Carlo draws",
                       description="Run a benchmark suite (a suite file, or a shipped one: "
                                   f"{', '.join(shipped_suites())}): every controller on every scenario for the "
                                   "same seeded draws of model parameters, current and noise; writes a "
                                   "leaderboard (markdown and CSV), every run (NetCDF) and figures.")
    p.add_argument("suite", metavar="SUITE", help="a suite TOML file or the name of a shipped suite")
    p.add_argument("--draws", type=int, default=None, help="draws per scenario (default: the suite's)")
    p.add_argument("--seed", type=int, default=None, help="base seed (default: the suite's)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Dask scheduler address")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/benchmark)")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the interrupted study in DIR (give the same suite, --draws and --seed)")
    p.add_argument("--stall-timeout", type=float, default=60.0, metavar="S",
                   help="on Dask: give up after S seconds with no run finished and no worker (default 60)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (and remove earlier ones)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack benchmark``: print the leaderboard; exit 0, or 1 when a run failed (the table says which)."""
    suite = find_suite(args.suite)
    out = output_folder(study_folder(args.out, args.resume, Path("results/benchmark")))
    data = run_benchmark(suite, draws=args.draws, seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                         out=out, figures=not args.no_figures, resume=args.resume is not None,
                         stall_timeout=args.stall_timeout)
    print(leaderboard_markdown(data))
    print(f"{data['runs_done']} runs ({data['vehicle_steps']:,} vehicle-steps) on {data['engine']} in "
          f"{data['wall_seconds']:.1f} s; written to {out}/ (leaderboard.md, leaderboard.csv, runs.nc, benchmark.json"
          f"{'' if args.no_figures else ', figures'})")
    return 1 if any(r["failed"] for rows in data["summary"].values() for r in rows) else 0
