"""Robust tuning of the sampled PD + GESO: ``auvtrack tune``.

Given a scenario (vehicle, mission, T, plant), an uncertainty set (a +- bound per model
parameter, :class:`~auvtrack.sim.realism.ParameterUncertainty`), a current and noise
levels, choose the PD eigenvalues (one double eigenvalue per DOF), the GESO's
eigenvalue and its clutch (q, eps):

1. **Eigenvalues, on the linearised loop.**  Per channel, the loop linearised at rest
   (:mod:`auvtrack.studies.stability`: the ZOH channel of the plant's damping and
   stiffness, the compensator of the controller's model, the sampled law with its
   one-interval prediction, the GESO on the velocity) is built for every model of the
   set that is tried: every corner of the box as the channels see it (:func:`box_corners`)
   and ``samples`` random draws.  A choice is *robust* when the largest spectral radius over
   all those models and channels is at most ``1 - margin``.  Among the robust choices
   the *fastest* is taken: the one whose slowest mode, over every model and channel,
   decays fastest (the smallest worst-case spectral radius).  The channels are
   independent given the observer eigenvalue, so each channel takes its best PD
   eigenvalue for each observer eigenvalue tried.
2. **Start and clutch, by simulation.**  A controller that engages at t = 0 meets the
   standing disturbance (the current, and the net buoyancy its model gets wrong: with
   +-30 % on weight and buoyancy, hundreds of newtons) with a zero estimate, and the
   clutch holds the observer back then: the largest error of a run is set in its first
   seconds, and no causal controller can avoid it (the first interval alone moves the
   vehicle by F T^2 / (2 m) before any feedback acts: 1.3 cm for 600 N on the paper's
   vehicle).  So the vehicle holds its start pose under control before the mission
   (``mission.start_hold``) until the slowest mode of the worst model tried in step 1
   has decayed to :data:`SETTLE_DECAY` of its start; the mission then begins with the
   standing disturbance estimated, as on a vehicle that station-keeps at its launch
   point before it is tasked.  The hold's own errors are reported apart (``--start-hold
   0``: no hold, the controller engages at the mission's start).  Each (q, eps) of the
   grid then flies the scenario under the current from two headings (along x and along
   y) with the exact model and the model at each vertex of the set
   (:meth:`ParameterUncertainty.vertices`); the clutch with the smallest worst maximum
   position error over the mission is taken.
3. **Confirmation, by Monte Carlo.**  ``runs`` draws of the whole set (every parameter
   independently), the current (random heading) and the noise, through
   :mod:`auvtrack.studies.benchmark` (every run counted: a failed run is a failure,
   never dropped); the failures, the p95 of the maximum position and yaw errors are
   printed beside the targets.

If no choice of the grid is robust, the tuning says so and reports the closest one
(the smallest worst-case spectral radius) with its radius.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvtrack.errors import ConfigurationError
from auvtrack.sim.realism import ParameterUncertainty

__all__ = ["TuneProblem", "TuneResult", "channel_models", "robust_eigenvalues", "choose_clutch", "confirm",
           "tune", "tuned_scenario_dict", "box_corners", "start_hold_for", "add_parser", "run"]

#: PD double eigenvalues tried per DOF (T = 0.1 s: 0.95 is the paper's 0.51 rad/s, 0.3 is 12 rad/s)
PD_GRID = (0.95, 0.92, 0.9, 0.87, 0.85, 0.82, 0.8, 0.77, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3)
#: GESO eigenvalues tried (all the observer's eigenvalues equal)
OBSERVER_GRID = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9)
#: clutches (q, eps [s]) tried; eps = 0 is no clutch
CLUTCH_GRID = ((10.0, 6.0), (10.0, 2.0), (2.0, 2.0), (2.0, 1.0), (1.0, 1.0), (1.0, 0.5), (1.0, 0.0))
#: the start hold lasts until the slowest mode of the worst model has decayed to this fraction of its start
SETTLE_DECAY = 1e-3


@dataclass
class TuneProblem:
    """What to tune for.

    Parameters
    ----------
    scenario : Scenario
        Vehicle, mission, T, plant and disturbances (its controller's law should be
        ``sampled``, the law this tuning is for; it is set so).
    uncertainty : ParameterUncertainty
        The set the controller's model lies in.
    current_speed : float
        A constant current of up to this speed [m/s], any heading.
    noise_position, noise_angle : float
        White measurement noise std [m], [rad].
    samples : int
        Random models tried on the linearised loop besides the vertices.
    margin : float
        Required stability margin 1 - rho, in (0, 1).
    runs : int
        Monte Carlo runs of the confirmation (0: none).
    seed : int
    order : int
        GESO order m.
    start_hold : float or None
        Time [s] the vehicle holds its start pose before the mission (``mission.start_hold``);
        None: chosen by the tuning (:func:`start_hold_for`), 0: none.
    """

    scenario: object
    uncertainty: ParameterUncertainty
    current_speed: float = 0.1
    noise_position: float = 0.001
    noise_angle: float = 0.0001
    samples: int = 100
    margin: float = 0.02
    runs: int = 500
    seed: int = 0
    order: int = 4
    pd_grid: tuple = PD_GRID
    observer_grid: tuple = OBSERVER_GRID
    clutch_grid: tuple = CLUTCH_GRID
    start_hold: float | None = None

    def __post_init__(self):
        for name, lo in (("samples", 0), ("runs", 0), ("seed", 0), ("order", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < lo:
                raise ConfigurationError(f"{name} = {value!r}; allowed: an integer >= {lo}", field=name)
        if not (0.0 < self.margin < 1.0):
            raise ConfigurationError(f"margin = {self.margin!r}; allowed: a number in (0, 1)", field="margin")
        checked = ("current_speed", "noise_position", "noise_angle") + (() if self.start_hold is None else
                                                                         ("start_hold",))
        for name in checked:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"{name} = {value!r}; allowed: a finite number >= 0", field=name)
        from auvtrack.plants import PLANTS

        kind = self.scenario.plant.kind
        if not PLANTS.get(kind).continuous:
            raise ConfigurationError(f"plant {kind!r}: the tuning is of the sampled law on a continuous plant; "
                                     f"allowed: {', '.join(n for n in PLANTS.names() if PLANTS.get(n).continuous)}",
                                     field="plant")
        for name in ("pd_grid", "observer_grid"):
            grid = np.asarray(getattr(self, name), dtype=float)
            if grid.size == 0 or not np.all((grid > 0) & (grid < 1)):
                raise ConfigurationError(f"{name} = {list(grid)}; allowed: eigenvalues in (0, 1)", field=name)


@dataclass
class TuneResult:
    """The choice and the evidence: worst-case spectral radii, the clutch trials, the Monte Carlo."""

    robust: bool
    pd_eigenvalues: list[float]
    observer_eigenvalue: float
    worst_radius: float
    channel_radius: list[float]
    clutch_q: float = 10.0
    clutch_eps: float = 6.0
    clutch_trials: list[dict] = field(default_factory=list)
    start_hold: float = 0.0
    confirmation: dict | None = None
    models: int = 0
    seconds: float = 0.0


def channel_models(vehicle, uncertainty: ParameterUncertainty, samples: int, seed: int):
    """Per model of the set tried (vertices, then random draws): the plant's and the model's channels, the mass factors."""
    from auvtrack.studies.stability import channel_plants

    plant = channel_plants(vehicle)
    M_p = np.diag(_mass(vehicle))
    rng = np.random.default_rng([seed, 7])
    factors = box_corners(uncertainty) + [uncertainty.draw(rng) for _ in range(samples)]
    out = []
    for f in factors:
        model = ParameterUncertainty.apply(vehicle, f)
        out.append((channel_plants(model), np.diag(_mass(model)) / M_p))
    return plant, out


def box_corners(uncertainty: ParameterUncertainty) -> list[dict]:
    """Every corner of the set as the linearised channels see it: a channel depends on the mass, its own added
    mass and linear damping, the weight, the buoyancy and the CG's height (quadratic damping is 0 at rest), so
    every sign of those six (the same sign on every DOF's added mass and damping) covers every channel's corners."""
    import itertools

    keys = [k for k in ("mass", "added_mass", "linear_damping", "weight", "buoyancy") if getattr(uncertainty, k) > 0]
    corners = []
    offsets = (-uncertainty.cg_offset, uncertainty.cg_offset) if uncertainty.cg_offset > 0 else (0.0,)
    for signs in itertools.product((-1.0, 1.0), repeat=len(keys)):
        for dz in offsets:
            f = {"mass": 1.0, "added_mass": np.ones(6), "linear_damping": np.ones(6), "quadratic_damping": np.ones(6),
                 "weight": 1.0, "buoyancy": 1.0, "cg_offset": np.array([0.0, 0.0, dz])}
            for key, sign in zip(keys, signs):
                f[key] = f[key] * (1.0 + sign * getattr(uncertainty, key))
            corners.append(f)
    return corners


def _mass(vehicle) -> np.ndarray:
    return np.asarray(vehicle.M_RB, dtype=float) + np.asarray(vehicle.M_A, dtype=float)


def robust_eigenvalues(problem: TuneProblem) -> TuneResult:
    """Step 1: the fastest robust PD eigenvalues per DOF and the observer eigenvalue (see the module notes)."""
    from auvtrack.studies.stability import closed_loop_matrix, spectral_radius

    start = time.perf_counter()
    scenario = problem.scenario
    T = float(scenario.controller.T)
    prediction = scenario.controller.prediction_iterations != 0
    last_row = _last_row(scenario)
    plant, models = channel_models(scenario.build().vehicle, problem.uncertainty, problem.samples, problem.seed)
    best = None
    for lam_o in problem.observer_grid:
        per_channel = []
        for j in range(6):
            choices = []
            for lam in problem.pd_grid:
                rho = max(spectral_radius(closed_loop_matrix(
                    T, lam, problem.order, lam_o, plant="zoh", law="sampled", channel=plant[j], prediction=prediction,
                    last_row=last_row, controller_channel=channels[j], mass_factor=float(mf[j])))
                    for channels, mf in models)
                choices.append((rho, lam))
            per_channel.append(min(choices))
        worst = max(r for r, _ in per_channel)
        if best is None or worst < best[0]:
            best = (worst, lam_o, per_channel)
    worst, lam_o, per_channel = best
    return TuneResult(robust=worst <= 1.0 - problem.margin, pd_eigenvalues=[lam for _, lam in per_channel],
                      observer_eigenvalue=float(lam_o), worst_radius=float(worst),
                      channel_radius=[float(r) for r, _ in per_channel], models=len(models),
                      seconds=time.perf_counter() - start)


def start_hold_for(radius: float, T: float, decay: float = SETTLE_DECAY) -> float:
    """The start hold [s]: the whole intervals a mode of spectral radius ``radius`` takes to decay to ``decay``.

    0 for a loop that is not stable (``radius`` >= 1): no hold settles it.
    """
    if not 0.0 < radius < 1.0:
        return 0.0
    return math.ceil(math.log(decay) / math.log(radius)) * T


def _last_row(scenario) -> str:
    obs = scenario.observer_settings
    return obs.last_row if obs is not None else "integrator"


def _controller_updates(result: TuneResult, order: int, q: float, eps: float, last_row: str = "integrator") -> dict:
    return {"controller.law": "sampled", "controller.pd_eigenvalues": list(result.pd_eigenvalues),
            "controller.observer": {"order": order, "eigenvalues": result.observer_eigenvalue, "last_row": last_row,
                                    "clutch_q": float(q), "clutch_eps": float(eps)},
            "controller.disturbance_feedforward": None}


def choose_clutch(problem: TuneProblem, result: TuneResult) -> TuneResult:
    """Step 2: the clutch (q, eps) of the grid with the smallest worst maximum position error over the run.

    The start is where the clutch matters: a current acts from t = 0 while the clutch holds the observer back.
    """
    from auvtrack.sim.engine import simulate
    from auvtrack.studies.benchmark import run_steps

    T = float(problem.scenario.controller.T)
    result.start_hold = (start_hold_for(result.worst_radius, T) if problem.start_hold is None
                         else round(problem.start_hold / T) * T)
    scenario = problem.scenario.replace({"mission.start_hold": result.start_hold or None})
    inputs = scenario.build()
    vehicle = inputs.vehicle
    models = [vehicle] + [ParameterUncertainty.apply(vehicle, f) for f in problem.uncertainty.vertices()]
    n = run_steps(inputs)
    trials = []
    for q, eps in problem.clutch_grid:
        kwargs = scenario.replace(_controller_updates(result, problem.order, q, eps,
                                                      _last_row(problem.scenario))).simulate_kwargs()
        worst, worst_hold = 0.0, 0.0
        for model in models:
            for heading in (0.0, 0.5 * math.pi):
                current = np.tile([problem.current_speed * math.cos(heading),
                                   problem.current_speed * math.sin(heading), 0.0], (n, 1))
                res = simulate(inputs.reference, vehicle, **{**kwargs, "controller_vehicle": model,
                                                              "current_ned": current, "progress": False})
                m = res.metrics()
                err = math.inf if m["failed"] else m["max_position_error_m"]
                worst = max(worst, err)
                worst_hold = max(worst_hold, res.hold.get("max_position_error_m", 0.0))
        trials.append({"clutch_q": q, "clutch_eps": eps, "worst_max_position_error_m": worst,
                       "worst_start_hold_error_m": worst_hold})
    pick = min(trials, key=lambda t: t["worst_max_position_error_m"])
    result.clutch_q, result.clutch_eps, result.clutch_trials = pick["clutch_q"], pick["clutch_eps"], trials
    return result


def tuned_scenario_dict(problem: TuneProblem, result: TuneResult) -> dict:
    """The scenario with the tuned controller and start hold, as a dict a scenario file holds."""
    updates = _controller_updates(result, problem.order, result.clutch_q, result.clutch_eps, _last_row(problem.scenario))
    updates["mission.start_hold"] = result.start_hold or None
    return problem.scenario.replace(updates).to_dict()


def confirm(problem: TuneProblem, result: TuneResult, *, workers=None, scheduler=None, out: Path | None = None,
            progress: bool | None = None) -> dict:
    """Step 3: the Monte Carlo of ``problem.runs`` draws; its summary row (failures counted) for the tuned controller."""
    from auvtrack.studies.benchmark import run_benchmark, suite_from_dict

    unc = {k: getattr(problem.uncertainty, k) for k in ParameterUncertainty.FRACTIONS}
    unc["cg_offset"] = problem.uncertainty.cg_offset
    on_navigation = problem.scenario.simulate_kwargs().get("navigation") is not None
    suite = suite_from_dict({
        "name": "tune", "description": "confirmation of the tuned controller", "draws": problem.runs,
        "seed": problem.seed, "lost_position_m": 10.0,
        "metrics": ["max_position_error_m", "max_yaw_error_rad", "max_attitude_error_rad", "rms_position_error_m",
                    "start_hold_max_position_error_m"],
        "scenarios": [{"name": "scenario", "scenario": tuned_scenario_dict(problem, result)}],
        "controllers": [{"name": "tuned", "law": "sampled", "pd_eigenvalues": list(result.pd_eigenvalues),
                         "observer": {"order": problem.order, "eigenvalues": result.observer_eigenvalue,
                                      "last_row": _last_row(problem.scenario),
                                      "clutch_q": result.clutch_q, "clutch_eps": result.clutch_eps}}],
        "uncertainty": unc,
        # on navigation the sensors are the measurement noise (the suite's white noise would be a second one)
        "random": {"current_speed": problem.current_speed, "noise_position": 0.0 if on_navigation
                   else problem.noise_position, "noise_angle": 0.0 if on_navigation else problem.noise_angle}},
        source="tune")
    data = run_benchmark(suite, workers=workers, scheduler=scheduler, out=out, progress=progress, figures=False)
    row = data["summary"]["scenario"][0]
    result.confirmation = row
    return row


def tune(problem: TuneProblem, **confirm_kwargs) -> TuneResult:
    """Steps 1 to 3 (the confirmation only if ``problem.runs`` > 0)."""
    start = time.perf_counter()
    result = robust_eigenvalues(problem)
    result = choose_clutch(problem, result)
    if problem.runs > 0:
        confirm(problem, result, **confirm_kwargs)
    result.seconds = time.perf_counter() - start
    return result


# ------------------------------------------------------------------------------------------------ CLI

def _uncertainty(text: str | None, every: float) -> ParameterUncertainty:
    values = {k: every for k in ParameterUncertainty.FRACTIONS}
    values["cg_offset"] = 0.0
    for item in (text.split(",") if text else []):
        key, _, value = item.partition("=")
        key = key.strip()
        allowed = [*ParameterUncertainty.FRACTIONS, "cg_offset"]
        if key not in allowed:
            raise ConfigurationError(f"--bound {item!r}: unknown parameter {key!r}; allowed: {', '.join(allowed)}",
                                     field="--bound")
        try:
            values[key] = float(value)
        except ValueError:
            raise ConfigurationError(f"--bound {item!r}: {value!r} is not a number", field="--bound") from None
    try:
        return ParameterUncertainty(**values)
    except ConfigurationError as exc:
        raise ConfigurationError(f"--bound / --uncertainty: {exc}", field="--bound") from None


def add_parser(sub) -> None:
    """Register ``auvtrack tune``."""
    p = sub.add_parser("tune", help="robust PD and observer eigenvalues and clutch for a model known to +- bounds",
                       description="Choose the sampled law's PD eigenvalues (per DOF), the GESO's eigenvalue and its "
                                   "clutch so that the linearised loop is stable with margin for every model of the "
                                   "uncertainty set tried (vertices and random samples), the fastest such; then "
                                   "confirm with a Monte Carlo.")
    p.add_argument("scenario", nargs="?", default="paper_perturbed_geso",
                   help="a scenario file or a shipped scenario (default paper_perturbed_geso)")
    p.add_argument("--plant", default="rk4", help="plant to tune for (default rk4, the continuous plant)")
    p.add_argument("--uncertainty", type=float, default=0.3,
                   help="+- fraction of every model parameter (default 0.3)")
    p.add_argument("--bound", default=None, metavar="KEY=VALUE,...",
                   help="per-parameter bounds, in place of --uncertainty for the keys given: mass, added_mass, "
                        "linear_damping, quadratic_damping, weight, buoyancy (fractions) and cg_offset [m, default 0]")
    p.add_argument("--current", type=float, default=0.1, help="current speed [m/s], any heading (default 0.1)")
    p.add_argument("--noise-position", type=float, default=0.001, help="position noise std [m] (default 0.001)")
    p.add_argument("--noise-angle", type=float, default=0.0001, help="angle noise std [rad] (default 0.0001)")
    p.add_argument("--samples", type=int, default=100, help="random models besides the vertices (default 100)")
    p.add_argument("--margin", type=float, default=0.02, help="stability margin 1 - rho (default 0.02)")
    p.add_argument("--runs", type=int, default=500, help="Monte Carlo runs of the confirmation (default 500; 0: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Dask scheduler address")
    p.add_argument("--start-hold", type=float, default=None, metavar="SECONDS",
                   help="hold the start pose this long before the mission (default: until the slowest mode of the "
                        f"worst model has decayed to {SETTLE_DECAY:g}; 0: the controller engages at the start)")
    p.add_argument("--target-position", type=float, default=0.01, help="p95 max position error target [m] (0.01)")
    p.add_argument("--target-yaw", type=float, default=0.005, help="p95 max yaw error target [rad] (0.005)")
    p.add_argument("--write", type=Path, default=None, metavar="SCENARIO.toml",
                   help="write the scenario with the tuned controller here")
    p.set_defaults(func=run)


#: TuneProblem's fields and the flags that set them
_FLAGS = {"current_speed": "--current", "noise_position": "--noise-position", "noise_angle": "--noise-angle",
          "samples": "--samples", "margin": "--margin", "runs": "--runs", "seed": "--seed",
          "start_hold": "--start-hold", "plant": "--plant"}


def _fmt(value) -> str:
    return "failed" if value is None or not math.isfinite(value) else f"{value:.4g}"


def run(args: argparse.Namespace) -> int:
    """``auvtrack tune``: print the choice, the evidence and the confirmation; exit 1 if not robust or targets missed."""
    from auvtrack.io.files import write_text
    from auvtrack.io.scenario import find_scenario, scenario_toml

    scenario = find_scenario(args.scenario).replace({"plant.kind": args.plant, "controller.law": "sampled"})
    try:
        problem = TuneProblem(scenario, _uncertainty(args.bound, args.uncertainty), current_speed=args.current,
                              noise_position=args.noise_position, noise_angle=args.noise_angle, samples=args.samples,
                              margin=args.margin, runs=args.runs, seed=args.seed, start_hold=args.start_hold)
    except ConfigurationError as exc:      # named by the flag the user typed, not by the library's field
        flag = _FLAGS.get(exc.field)
        if flag is None:
            raise
        raise ConfigurationError(f"{flag}: {exc}", field=flag) from None
    from auvtrack.studies.tasks import check_workers

    check_workers(args.workers)            # a bad option is reported now, not after the work
    if args.write is not None:
        from auvtrack.io.files import output_folder

        output_folder(args.write.parent, flag="--write")
    result = robust_eigenvalues(problem)
    names = ("x", "y", "z", "roll", "pitch", "yaw")
    print(f"{args.scenario} on plant {args.plant}, T = {scenario.controller.T:g} s; {result.models} models of the set "
          f"({len(box_corners(problem.uncertainty))} corners, {problem.samples} random); margin {problem.margin:g}")
    if result.robust:
        print(f"robust and fastest: worst-case spectral radius {result.worst_radius:.4f} <= {1 - problem.margin:g}")
    else:
        print(f"NO choice of the grid is stable with margin {problem.margin:g} over the set; the closest one has a "
              f"worst-case spectral radius {result.worst_radius:.4f} (1 or more: unstable for some model)")
    print("  PD eigenvalues  " + "  ".join(f"{n} {lam:g}" for n, lam in zip(names, result.pd_eigenvalues)))
    print("  worst radius    " + "  ".join(f"{n} {r:.3f}" for n, r in zip(names, result.channel_radius)))
    print(f"  GESO m = {problem.order}, eigenvalue {result.observer_eigenvalue:g}")
    if scenario.simulate_kwargs().get("navigation") is not None:
        print("  note: the scenario flies on [navigation]; the linearised loop measures the state as it is (the "
              "filter is not in it), the clutch trials and the Monte Carlo fly on the filter's estimate")
    choose_clutch(problem, result)
    if result.start_hold:
        how = "as asked" if problem.start_hold is not None else f"the worst mode decays to {SETTLE_DECAY:g}"
        print(f"start hold {result.start_hold:g} s ({how}); its errors are the engagement's, reported apart")
    else:
        print("no start hold: the controller engages at the mission's start")
    print("clutch (q, eps [s]), worst max position error over models and current headings (the mission"
          + ("; the start hold):" if result.start_hold else "):"))
    for t in result.clutch_trials:
        mark = " <-" if (t["clutch_q"], t["clutch_eps"]) == (result.clutch_q, result.clutch_eps) else ""
        hold = f"; {_fmt(t['worst_start_hold_error_m'])} m" if result.start_hold else ""
        print(f"  q {t['clutch_q']:>4g}, eps {t['clutch_eps']:>4g}: {_fmt(t['worst_max_position_error_m'])} m"
              f"{hold}{mark}")
    ok = result.robust
    if args.write is not None:             # written before the Monte Carlo: a stop there keeps the choice
        write_text(args.write, scenario_toml(tuned_scenario_dict(problem, result),
                                             header=f"tuned by auvtrack tune from {args.scenario}"))
        print(f"wrote {args.write}")
    if problem.runs > 0:
        row = confirm(problem, result, workers=args.workers, scheduler=args.scheduler)
        pos, yaw = row["max_position_error_m"]["p95"], row["max_yaw_error_rad"]["p95"]
        meets = (row["failed"] == 0 and pos is not None and math.isfinite(pos) and pos <= args.target_position
                 and yaw is not None and math.isfinite(yaw) and yaw <= args.target_yaw)
        print(f"Monte Carlo, {row['runs']} runs (every parameter +- its bound, current <= {problem.current_speed:g} m/s, "
              f"noise {problem.noise_position:g} m / {problem.noise_angle:g} rad): {row['failed']} failed "
              f"({row['diverged']} diverged); p95 max position error {_fmt(pos)} m (target {args.target_position:g}), "
              f"p95 max yaw error {_fmt(yaw)} rad (target {args.target_yaw:g}): "
              f"{'targets met' if meets else 'targets NOT met'}")
        if result.start_hold:
            hold = row["start_hold_max_position_error_m"]
            print(f"  during the start hold of {result.start_hold:g} s (the engagement, before the mission): p50 "
                  f"{_fmt(hold['p50'])} m, p95 {_fmt(hold['p95'])} m max position error")
        ok = ok and meets
    return 0 if ok else 1
