"""Monte Carlo studies: N seeded runs over distributions of the realism options.

Each run i draws its options from ``numpy.random.default_rng([seed, i])`` and
simulates the scenario twice, with PD alone and with PD + GESO, so a run is
reproducible on its own, in any process, on any worker.  Runs go one by one to
the local cores (a process pool) or to a Dask distributed cluster given its
scheduler address (:mod:`auvtrack.studies.tasks`); results stream back as they
finish, with a progress bar on a terminal, are recorded in the study's journal
(``--resume DIR`` continues from it), and are aggregated into one JSON file
(every run's metrics, the percentiles of each metric counting every run, the
failure counts) and a plot of their distributions.  If the study is stopped or
fails, the runs already finished are written (``"complete": false``) before the
error is raised; the run of a worker that died is run again.

The scenario is the paper's perturbed mission, or any scenario file
(``auvtrack montecarlo SCENARIO.toml``, :meth:`StudySpec.from_scenario`): then
its mission, vehicle, plant, controller and disturbances are used, and its
``[montecarlo]`` table gives the distributions, the number of runs and the seed.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from auvtrack.control.laws import LAWS
from auvtrack.control.settings import ObserverSettings, default_law
from auvtrack.errors import ConfigurationError, plain_value
from auvtrack.io.files import output_folder, write_json
from auvtrack.plants import PLANTS
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.realism import Distributions, Realism
from auvtrack.studies.statistics import HEADER_NOTE, cell, percentiles_counting_failures, run_failed
from auvtrack.studies.tasks import JOURNAL, Journal, Tasks, check_study_size, check_workers, run_study, study_folder

# Distributions lives with the realism options it draws (auvtrack.sim.realism); named here as well.
__all__ = ["Distributions", "StudySpec", "run_one", "run_montecarlo", "aggregate", "plot_distributions",
           "add_parser", "run"]

PERCENTILES = (5, 25, 50, 75, 95)
METRICS = ("max_position_error_m", "rms_position_error_m", "max_yaw_error_rad", "max_abs_tau", "rms_tau")


@dataclass(frozen=True)
class StudySpec:
    """The scenario every run starts from: by default the paper's perturbed mission.

    Parameters
    ----------
    plant, law, vehicle, observer_eigenvalues, disturbance
        The paper's mission on this plant, with this law, vehicle, observer
        eigenvalues (None: the paper's) and with or without the paper's disturbance.
    distributions : Distributions
        What varies from run to run.
    scenario : dict or None
        A validated scenario (:meth:`auvtrack.io.scenario.Scenario.to_dict`).  If given,
        it defines the mission, vehicle, plant, controller and disturbances of every
        run, and the fields above only describe it (:meth:`from_scenario` fills them).
    """

    plant: str = "euler"
    law: str | None = None
    vehicle: str = "paper-auv"
    observer_eigenvalues: object = None
    disturbance: bool = True
    distributions: Distributions = field(default_factory=Distributions)
    scenario: dict | None = None

    def __post_init__(self):
        if self.plant not in ("euler", "rk4"):
            raise ConfigurationError(f"plant {self.plant!r}; allowed: 'euler', 'rk4'", field="plant")

    @property
    def control_law(self) -> str:
        return self.law or default_law(self.plant)

    @classmethod
    def from_scenario(cls, scenario, distributions: Distributions | None = None) -> StudySpec:
        """The study of a :class:`~auvtrack.io.scenario.Scenario`, with its ``[montecarlo]``
        distributions unless ``distributions`` is given."""
        observer = scenario.observer_settings
        return cls(plant=scenario.plant.kind, law=scenario.control_law,
                   vehicle=scenario.vehicle.name or scenario.vehicle.file,
                   observer_eigenvalues=observer.eigenvalues if observer is not None else None,
                   disturbance=scenario.disturbance is not None,
                   distributions=distributions if distributions is not None else scenario.distributions,
                   scenario=scenario.to_dict())


@functools.lru_cache(maxsize=4)
def _mission(vehicle: str):
    from auvtrack.model.vehicle import load_vehicle
    from auvtrack.planning import paper_reference

    return paper_reference(), load_vehicle(vehicle)


def _summary(res) -> dict:
    """The figures of one run that the study keeps, judged by the default bounds of ``metrics``.

    ``attitude_lost`` (an attitude error beyond :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`)
    is kept apart, so that ``auvtrack montecarlo --lost-position M`` judges the stored runs by its
    own position bound (:func:`_judged`) without running them again.
    """
    from auvtrack.sim.engine import TRACKING_ANGLE_LIMIT

    with np.errstate(over="ignore", invalid="ignore"):   # a diverged run's last torques: reported, not warned about
        m = res.metrics()
        rms_tau = float(np.sqrt(np.mean(np.sum(res.tau**2, axis=1)))) if len(res.tau) else 0.0
    sound = m.get("errors_until_divergence", m)
    return {
        "max_position_error_m": m["max_position_error_m"],
        "rms_position_error_m": m["rms_position_error_m"],
        "max_yaw_error_rad": m["max_orientation_error_rad"][2],
        "max_abs_tau": float(max(m["max_abs_tau"])),
        "rms_tau": rms_tau,
        "diverged": m["diverged"],
        "tracking_lost": m["tracking_lost"],
        "attitude_lost": bool(max(sound["max_orientation_error_rad"]) > TRACKING_ANGLE_LIMIT),
        "failed": run_failed(m),
        "steps": m["steps"],
    }


def _judge(summary: dict, lost_position_m: float) -> dict:
    """One controller's stored summary with ``tracking_lost`` and ``failed`` under the position bound given.

    A run that did not diverge has lost track when its position error exceeds ``lost_position_m``
    or its attitude error exceeded 1 rad (``attitude_lost``; in files without it, the
    ``tracking_lost`` of earlier versions, which was the attitude alone); a diverged run failed
    in any case and keeps its flags.
    """
    if summary["diverged"]:
        return summary
    attitude = bool(summary.get("attitude_lost", summary.get("tracking_lost", False)))
    position = summary["max_position_error_m"]
    lost = attitude or not (position is not None and position <= lost_position_m)
    return {**summary, "tracking_lost": lost, "failed": lost}


def _judged(data: dict, spec: StudySpec, lost_position_m: float) -> dict:
    """The study ``data`` with every run judged by ``lost_position_m``, and its summary computed again."""
    s = data["study"]
    runs = [{**r, "pd": _judge(r["pd"], lost_position_m), "geso": _judge(r["geso"], lost_position_m)}
            for r in data["runs"]]
    out = aggregate(spec, s["seed"], s["runs_requested"], runs, s["wall_seconds"], s["engine"], s["complete"])
    out["study"]["lost_position_m"] = lost_position_m
    return out


@functools.lru_cache(maxsize=4)
def _scenario_inputs(scenario_json: str):
    """The simulation inputs and the observer of a scenario dict (validated and planned once per process)."""
    from auvtrack.io.scenario import Scenario

    scenario = Scenario.from_dict(json.loads(scenario_json), source="the scenario of the Monte Carlo study")
    return scenario.build(), scenario.observer_settings or ObserverSettings()


def _merged(drawn: Realism, fixed: Realism | None) -> Realism:
    """The drawn options, and the scenario's fixed ones where the distributions draw none."""
    if fixed is None:
        return drawn
    parts = {name: getattr(drawn, name) if getattr(drawn, name) is not None else getattr(fixed, name)
             for name in ("uncertainty", "noise", "saturation", "current")}
    return Realism(seed=drawn.seed, **parts)


def run_one(spec: StudySpec, seed: int, index: int) -> dict:
    """Run i of the study: its drawn options and the metrics with PD alone and with PD + GESO.

    With a scenario, PD alone is the scenario without its observer, PD + GESO the
    scenario with its observer (the default GESO if it has none, and no
    disturbance feed-forward); the drawn realism options replace the scenario's
    ``[realism]`` options of the same kind, which stay where nothing is drawn.
    """
    from auvtrack.sim.engine import simulate

    rng = np.random.default_rng([seed, index])
    realism = spec.distributions.draw(rng, seed=int(rng.integers(2**31)))
    if spec.scenario is not None:
        inputs, observer = _scenario_inputs(json.dumps(spec.scenario, sort_keys=True))
        reference, vehicle = inputs.reference, inputs.vehicle
        realism = _merged(realism, inputs.kwargs["realism"])
        common = {**inputs.kwargs, "realism": realism}
        pd = simulate(reference, vehicle, **{**common, "observer": None})
        geso = simulate(reference, vehicle, **{**common, "observer": observer, "disturbance_feedforward": False})
    else:
        reference, vehicle = _mission(spec.vehicle)
        common = dict(plant=spec.plant, law=spec.control_law, realism=realism,
                      disturbance=paper_disturbance() if spec.disturbance else None)
        pd = simulate(reference, vehicle, **common)
        geso = simulate(reference, vehicle, observer=ObserverSettings(eigenvalues=spec.observer_eigenvalues),
                        **common)
    u = realism.uncertainty
    cur = realism.current
    return {
        "run": index,
        "options": {"factors_M_D_g": [u.mass, u.damping, u.restoring] if u else [1.0, 1.0, 1.0],
                    "current_ned": cur.mean.tolist() if cur else [0.0, 0.0, 0.0],
                    "noise_seed": realism.seed},
        "pd": _summary(pd),
        "geso": _summary(geso),
    }


def aggregate(spec: StudySpec, seed: int, n_runs: int, runs: list[dict], wall: float, engine: str,
              complete: bool) -> dict:
    """The study file: settings, every run, percentiles and divergence counts."""
    runs = sorted(runs, key=lambda r: r["run"])
    out = {"study": {"spec": {**asdict(spec), "control_law": spec.control_law}, "seed": seed, "runs_requested": n_runs,
                     "runs_done": len(runs), "complete": complete, "engine": engine, "wall_seconds": wall,
                     "vehicle_steps": int(sum(r[c]["steps"] for r in runs for c in ("pd", "geso"))),
                     "percentiles": list(PERCENTILES)},
           "summary": {}, "runs": runs}
    out["study"]["statistics"] = HEADER_NOTE
    for c in ("pd", "geso"):
        failed = [_failed(r[c]) for r in runs]
        n = len(runs)
        entry = {"failure_rate": (sum(failed) / n) if n else math.nan, "failed": int(sum(failed)),
                 "diverged": int(sum(bool(r[c]["diverged"]) for r in runs)),
                 "tracking_lost": int(sum(bool(r[c].get("tracking_lost")) and not r[c]["diverged"] for r in runs)),
                 "runs": n}
        for metric in METRICS:
            values = [r[c][metric] for r in runs]
            entry[metric] = dict(zip((f"p{p}" for p in PERCENTILES),
                                     percentiles_counting_failures(values, failed, PERCENTILES)))
        out["summary"][c] = entry
    return out


def _failed(summary: dict) -> bool:
    """A run's failure from its stored summary (files of earlier versions have no 'failed' key)."""
    return bool(summary.get("failed", summary["diverged"]) or summary.get("tracking_lost"))


def _progress(total: int, enabled: bool | None):
    from auvtrack.sim.engine import progress_bar

    return progress_bar(total, enabled, unit="run", desc="monte carlo")


def run_montecarlo(spec: StudySpec, n_runs: int, *, seed: int = 0, scheduler=None,
                   workers: int | None = None, out: Path | None = None, progress: bool | None = None,
                   connect_timeout: float = 10.0, stall_timeout: float = 60.0, resume: bool = False) -> dict:
    """Run the study; returns the aggregated results (and writes them to ``out`` if given).

    Each run is one task (:func:`auvtrack.studies.tasks.run_tasks`): the progress is
    live, a stop loses at most the runs in flight, a run of a worker that died is run again.

    Parameters
    ----------
    spec : StudySpec
    n_runs : int
        N >= 1.
    seed : int
        Base seed >= 0; run i uses default_rng([seed, i]).
    scheduler : str or distributed.Client, optional
        Dask scheduler address (``tcp://HOST:PORT``) or client; default: the local cores.
    workers : int, optional
        Local processes (default: the number of cores; 1 runs in this process).
    out : Path, optional
        Where to write the JSON results (atomically, also after a failure or a stop).
        Each finished run is recorded in ``journal.jsonl`` beside it.
    progress : bool, optional
        Progress bar (default: only on a terminal).
    connect_timeout, stall_timeout : float
        Seconds to wait for the scheduler before failing; on Dask, seconds with no run
        finished and no worker before the study gives up.
    resume : bool
        Continue the study recorded in the journal beside ``out`` (the same spec, runs
        and seed): only the missing runs are run, and the result is that of an
        uninterrupted study.
    """
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ConfigurationError(f"--runs {n_runs!r}; allowed: an integer >= 1", field="--runs")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigurationError(f"seed = {seed!r}; allowed: an integer >= 0", field="seed")
    if resume and out is None:
        raise ConfigurationError("resume needs the output of the interrupted study", field="--resume")
    n_runs, seed = int(n_runs), int(seed)
    check_study_size(n_runs, f"--runs {n_runs}", "--runs")
    n_workers = check_workers(workers) if scheduler is None else None
    engine = (f"dask {scheduler}" if isinstance(scheduler, str) else "dask") if scheduler is not None else (
        "serial" if n_workers == 1 or n_runs == 1 else f"local processes x{n_workers}")
    done: dict[int, dict] = {}
    start = time.perf_counter()
    definition = {"study": "montecarlo", "spec": plain_value(asdict(spec)), "runs": n_runs, "seed": seed}
    journal = None
    if out is not None:
        # the journal first: it refuses a folder whose interrupted study would be lost, before anything is removed
        journal = Journal(Path(out).parent / JOURNAL, definition, resume=resume)
        if not resume:
            Path(out).unlink(missing_ok=True)
    complete = False
    try:
        with _progress(n_runs, progress) as bar:
            run_study(run_one, Tasks(n_runs, lambda i: (spec, seed, i)), done, journal=journal, bar=bar,
                      workers=workers, scheduler=scheduler, connect_timeout=connect_timeout,
                      stall_timeout=stall_timeout)
        complete = True
        if journal is not None:
            journal.finish()
    finally:
        if journal is not None:
            journal.close()
        data = aggregate(spec, seed, n_runs, list(done.values()), time.perf_counter() - start, engine, complete)
        if out is not None and (done or complete):
            write_json(out, data)
    return data


def plot_distributions(data: dict, target: Path) -> Path:
    """Box plots of the per-run metrics, PD alone vs PD + GESO (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvtrack.plots.figures import save

    panels = [("max_position_error_m", "max position error [m]"), ("max_yaw_error_rad", "max yaw error [rad]"),
              ("rms_position_error_m", "RMS position error [m]"), ("max_abs_tau", "max |τ| [N, N m]")]
    fig, axes = plt.subplots(1, 4, figsize=(14, 4.5), constrained_layout=True)
    for ax, (metric, label) in zip(axes, panels):
        # every run is drawn: a failed run sits on the 'failed' line above the largest finite value
        finite = [r[c][metric] for r in data["runs"] for c in ("pd", "geso")
                  if not _failed(r[c]) and np.isfinite(r[c][metric]) and r[c][metric] > 0]
        ceiling = 10.0 * max(finite) if finite else 1.0
        series = []
        for c in ("pd", "geso"):
            vals = [ceiling if _failed(r[c]) or not np.isfinite(r[c][metric]) else r[c][metric] for r in data["runs"]]
            series.append([max(v, 1e-300) for v in vals] if vals else [np.nan])
        ax.boxplot(series, tick_labels=["PD only", "PD + GESO"], showfliers=True)
        ax.axhline(ceiling, color="tab:red", lw=0.8, ls="--")
        ax.text(0.5, ceiling, " failed", color="tab:red", va="bottom", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    s = data["study"]
    fails = {c: data["summary"][c].get("failed", data["summary"][c]["diverged"]) for c in ("pd", "geso")}
    fig.suptitle(f"Monte Carlo: {s['runs_done']} runs, plant {s['spec']['plant']}; failed (diverged or tracking "
                 f"lost, drawn on the red line): PD {fails['pd']}, GESO {fails['geso']}")
    return save(fig, target)


def add_parser(sub) -> None:
    """Register ``auvtrack montecarlo [SCENARIO.toml] --runs N``."""
    p = sub.add_parser("montecarlo", help="N seeded runs over distributions of the realism options",
                       description="Monte Carlo around a scenario (default: the paper's perturbed mission): model "
                                   "uncertainty, current, noise drawn per run; PD alone and PD + GESO; local cores "
                                   "or a Dask cluster.  With SCENARIO.toml, its mission, vehicle, plant, controller "
                                   "and [montecarlo] table are used; the options below replace the scenario's.")
    p.add_argument("scenario", type=Path, nargs="?", default=None, metavar="SCENARIO.toml",
                   help="a scenario file (default: the paper's perturbed mission)")
    p.add_argument("--runs", type=int, default=None,
                   help="number of runs N >= 1 (required unless the scenario's [montecarlo] gives runs)")
    p.add_argument("--seed", type=int, default=None, help="base seed (default: the scenario's, else 0)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Dask scheduler address")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/montecarlo)")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the interrupted study in DIR (give the same scenario and options)")
    p.add_argument("--stall-timeout", type=float, default=60.0, metavar="S",
                   help="on Dask: give up after S seconds with no run finished and no worker (default 60)")
    p.add_argument("--plant", choices=PLANTS.names(), default=None, help="plant (default: euler, or the scenario's)")
    p.add_argument("--law", choices=LAWS.names(), default=None,
                   help="control law (default: paper on euler, sampled on rk4, or the scenario's)")
    p.add_argument("--uncertainty", type=float, default=None,
                   help=f"model factors in [1-u, 1+u] (default {Distributions.uncertainty:g})")
    p.add_argument("--current", type=float, default=None,
                   help=f"max constant current speed [m/s] (default {Distributions.current_speed:g})")
    p.add_argument("--current-std", type=float, default=None, help="Gauss-Markov current std [m/s]")
    p.add_argument("--noise-eta", type=float, default=None, help="max position noise std [m] (angles a tenth)")
    p.add_argument("--noise-nu", type=float, default=None, help="max velocity noise std [m/s] (rates a tenth)")
    p.add_argument("--tau-max", type=float, default=None, help="actuator limit on every DOF (default: none)")
    p.add_argument("--observer", type=float, default=None, help="observer eigenvalue (default: the paper's)")
    p.add_argument("--lost-position", type=float, default=None, metavar="M",
                   help="a run whose position error exceeds M metres has lost track: a failure in the table "
                        "(default 10; inf: only an attitude error beyond 1 rad)")
    p.add_argument("--no-plot", action="store_true", help="skip the plot of the distributions")
    p.set_defaults(func=run)


def _study_from_args(args: argparse.Namespace) -> tuple[StudySpec, int | None, int]:
    """(spec, runs, seed) of the command line: the paper's mission, or the scenario file with the flags applied."""
    flags = {"uncertainty": args.uncertainty, "current_speed": args.current, "current_std": args.current_std,
             "noise_eta": args.noise_eta, "noise_nu": args.noise_nu, "tau_max": args.tau_max}
    flags = {k: v for k, v in flags.items() if v is not None}
    if args.scenario is None:
        spec = StudySpec(plant=args.plant or "euler", law=args.law, observer_eigenvalues=args.observer,
                         distributions=Distributions(**flags))
        return spec, args.runs, args.seed if args.seed is not None else 0
    from auvtrack.io.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    updates = {}
    if args.plant is not None:
        updates["plant.kind"] = args.plant
    if args.law is not None:
        updates["controller.law"] = args.law
    if args.observer is not None:
        if scenario.controller.observer is None:
            updates["controller.observer"] = {"eigenvalues": args.observer}
        else:
            updates["controller.observer.eigenvalues"] = args.observer
    if updates:
        scenario = scenario.replace(updates)
    distributions = Distributions(**{**asdict(scenario.distributions), **flags})
    mc = scenario.montecarlo
    runs = args.runs if args.runs is not None else (mc.runs if mc is not None else None)
    seed = args.seed if args.seed is not None else (mc.seed if mc is not None else 0)
    return StudySpec.from_scenario(scenario, distributions), runs, seed


def run(args: argparse.Namespace) -> int:
    """``auvtrack montecarlo``: run the study, write montecarlo.json and the plot, print the summary."""
    from auvtrack.sim.engine import LOST_POSITION_M, check_lost_position

    lost_position = check_lost_position(LOST_POSITION_M if args.lost_position is None else args.lost_position,
                                        "--lost-position")
    spec, runs, seed = _study_from_args(args)
    if runs is None:
        where = f"{args.scenario} has no [montecarlo] runs" if args.scenario is not None else "no scenario file"
        raise ConfigurationError(f"--runs is missing ({where}); allowed: --runs N with an integer N >= 1",
                                 field="--runs")
    out_dir = output_folder(study_folder(args.out, args.resume, Path("results/montecarlo")))
    (out_dir / "montecarlo.png").unlink(missing_ok=True)     # an earlier study's plot never passes for this one's
    target = out_dir / "montecarlo.json"
    start = time.time()
    try:
        data = run_montecarlo(spec, runs, seed=seed, scheduler=args.scheduler, workers=args.workers,
                              out=target, resume=args.resume is not None, stall_timeout=args.stall_timeout)
    except BaseException:
        # the runs finished so far (written marked incomplete), judged by the same bound as a finished study's
        if target.is_file() and target.stat().st_mtime >= start - 1.0:
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                write_json(target, _judged(json.loads(target.read_text()), spec, lost_position))
        raise
    data = _judged(data, spec, lost_position)
    write_json(target, data)
    if not args.no_plot:
        plot_distributions(data, out_dir / "montecarlo.png")
    s = data["study"]
    rate = s["vehicle_steps"] / s["wall_seconds"]
    origin = f"scenario {args.scenario}" if args.scenario is not None else "the paper's perturbed mission"
    print(f"{s['runs_done']} runs of {origin} on {s['engine']} in {s['wall_seconds']:.2f} s "
          f"({rate:,.0f} vehicle-steps/s)")
    print(f"({HEADER_NOTE}; lost: a position error beyond {lost_position:g} m or an attitude error beyond 1 rad)")
    print(_summary_table(data))
    print(f"wrote {target}" + ("" if args.no_plot else f" and {out_dir / 'montecarlo.png'}"))
    return 0


def _summary_table(data: dict) -> str:
    """The failure counts and the p50 / p95 of the max position and yaw errors, one row per controller.

    Each column is as wide as its widest cell and columns are two spaces apart: no figure runs
    into the next, whatever its size.
    """
    metrics = ("max_position_error_m", "max_yaw_error_rad")
    head = ["", "failed", "diverged", "lost", *(f"{m} p50 / p95" for m in metrics)]
    rows = []
    for c, label in (("pd", "PD only"), ("geso", "PD + GESO")):
        e = data["summary"][c]
        rate = f"{e['failed']}/{e['runs']} ({100 * e['failure_rate']:.0f} %)" if e["runs"] else "0/0"
        rows.append([label, rate, str(e["diverged"]), str(e["tracking_lost"]),
                     *(f"{cell(e[m]['p50'])} / {cell(e[m]['p95'])}" for m in metrics)])
    widths = [max(len(r[j]) for r in [head, *rows]) for j in range(len(head))]
    return "\n".join("  ".join(f"{x:<{w}}" if j == 0 else f"{x:>{w}}" for j, (x, w) in enumerate(zip(r, widths)))
                     for r in [head, *rows])
