"""``auvtrack robustness``: the paper's mission under realism options, with and without the GESO.

Prints one table of maximum and RMS errors and control effort for PD alone and
PD + GESO under the same disturbance, model uncertainty, sensor noise, thrust
limits and current (:mod:`auvtrack.sim.realism`), each drawn from one seed.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from auvtrack.control.laws import LAWS
from auvtrack.control.settings import ObserverSettings, default_law
from auvtrack.errors import ConfigurationError
from auvtrack.io.files import write_json
from auvtrack.plants import PLANTS
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import TRACKING_ANGLE_LIMIT, SimulationResult, simulate
from auvtrack.sim.realism import MeasurementNoise, ModelUncertainty, OceanCurrent, Realism, Saturation
from auvtrack.studies.statistics import cell, run_failed

__all__ = ["effort_table", "compare_with_and_without_geso", "add_parser", "run", "realism_from_args"]


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected numbers separated by commas") from None


def _one_line(message: str) -> str:
    """The message with its line breaks (numpy wraps long arrays) turned into single spaces."""
    return " ".join(message.split())


def effort_table(runs: dict[str, SimulationResult]) -> str:
    """Text table: status first, then max/RMS position error, max roll/pitch/yaw error, max and RMS |tau|.

    The status is ``ok``, ``DIVERGED`` or ``LOST`` (an attitude error beyond
    :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`); the errors of a failed run read
    ``failed`` (:mod:`auvtrack.studies.statistics`: a failed run's error counts as +inf), its
    torques are those it applied before it failed.  Every column is at least one space
    apart, whatever the magnitude.  Below the table, each failed run's message is printed
    whole (when, why, and the last sound state).
    """
    head = (f"{'run':<14} {'status':<9}{'max pos [m]':>12} {'rms pos [m]':>12} {'max roll':>10} {'max pitch':>10} "
            f"{'max yaw':>10} {'max|tau| [N, N m]':>62} {'rms tau':>10}")
    lines = [head, "-" * len(head)]
    for name, r in runs.items():
        with np.errstate(over="ignore", invalid="ignore"):
            m = r.metrics()
            rms_tau = float(np.sqrt(np.mean(np.sum(r.tau**2, axis=1)))) if len(r.tau) else 0.0
        failed = run_failed(m)
        status = "DIVERGED" if m["diverged"] else ("LOST" if m["tracking_lost"] else "ok")
        err = [math.inf if failed else x for x in (m["max_position_error_m"], m["rms_position_error_m"],
                                                    *m["max_orientation_error_rad"])]
        tau = " ".join(f"{x:>9.3g}" for x in m["max_abs_tau"])
        lines.append(f"{name:<14} {status:<9}{cell(err[0], width=12)} {cell(err[1], width=12)} {cell(err[2], width=10)} "
                     f"{cell(err[3], width=10)} {cell(err[4], width=10)} {tau:>62} {rms_tau:>10.3g}")
    lines += [f"{name}: {_one_line(r.message)}" for name, r in runs.items() if r.diverged]
    lines += [f"{name}: tracking lost at t = {r.metrics()['tracking_lost_at_s']:g} s (an attitude error beyond "
              f"{TRACKING_ANGLE_LIMIT:g} rad)" for name, r in runs.items() if r.tracking_lost and not r.diverged]
    return "\n".join(lines)


def compare_with_and_without_geso(reference, vehicle, *, realism: Realism | None, plant="euler", law=None,
                                  observer: ObserverSettings = ObserverSettings(), disturbance=None,
                                  substeps=10) -> dict[str, SimulationResult]:
    """The same scenario with PD alone and with PD + GESO."""
    law = law or default_law(plant)
    common = dict(plant=plant, law=law, disturbance=disturbance, realism=realism, substeps=substeps)
    return {"PD only": simulate(reference, vehicle, **common),
            "PD + GESO": simulate(reference, vehicle, observer=observer, **common)}


def add_realism_arguments(p: argparse.ArgumentParser) -> None:
    """The realism flags (uncertainty, noise, bias, tau limits, current, seed) on a parser."""
    g = p.add_argument_group("realism options (each seeded by --seed)")
    g.add_argument("--uncertainty", type=_floats, metavar="FM,FD,FG",
                   help="controller model factors on M, D, g (e.g. 1.3,0.7,1.3)")
    g.add_argument("--noise-eta", type=_floats, metavar="STD", help="white noise on eta: 1 or 6 std [m, rad]")
    g.add_argument("--noise-nu", type=_floats, metavar="STD", help="white noise on nu: 1 or 6 std [m/s, rad/s]")
    g.add_argument("--bias-eta", type=_floats, metavar="STD", help="Gauss-Markov bias on eta: 1 or 6 std")
    g.add_argument("--bias-nu", type=_floats, metavar="STD", help="Gauss-Markov bias on nu: 1 or 6 std")
    g.add_argument("--bias-time", type=float, default=100.0, metavar="S", help="bias correlation time [s] (100)")
    g.add_argument("--tau-max", type=_floats, metavar="LIM", help="actuator limits: 1 or 6 values [N, N m]")
    g.add_argument("--current", type=_floats, metavar="N,E,D", help="constant current in NED [m/s]")
    g.add_argument("--current-std", type=_floats, metavar="STD", help="Gauss-Markov current: 1 or 3 std [m/s]")
    g.add_argument("--current-time", type=float, default=300.0, metavar="S", help="current correlation time [s] (300)")
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def realism_from_args(args) -> Realism:
    """A :class:`~auvtrack.sim.realism.Realism` from the flags of :func:`add_realism_arguments`.

    Raises
    ------
    ConfigurationError
        For a flag with the wrong number of values or a value out of range.
    """
    def one_or(values, n, name):
        if values is None:
            return None
        if len(values) not in (1, n):
            raise ConfigurationError(f"--{name} takes 1 or {n} values, got {len(values)}", field=f"--{name}")
        return values if len(values) == n else values[0]

    unc = None
    if args.uncertainty is not None:
        if len(args.uncertainty) != 3:
            raise ConfigurationError(f"--uncertainty takes 3 factors FM,FD,FG, got {len(args.uncertainty)}",
                                     field="--uncertainty")
        unc = ModelUncertainty(*args.uncertainty)
    noise = None
    if any(x is not None for x in (args.noise_eta, args.noise_nu, args.bias_eta, args.bias_nu)):
        noise = MeasurementNoise(one_or(args.noise_eta, 6, "noise-eta") or 0.0, one_or(args.noise_nu, 6, "noise-nu") or 0.0,
                                 one_or(args.bias_eta, 6, "bias-eta") or 0.0, one_or(args.bias_nu, 6, "bias-nu") or 0.0,
                                 args.bias_time)
    sat = Saturation(one_or(args.tau_max, 6, "tau-max")) if args.tau_max is not None else None
    cur = None
    if args.current is not None or args.current_std is not None:
        mean = args.current if args.current is not None else [0.0, 0.0, 0.0]
        if len(mean) != 3:
            raise ConfigurationError(f"--current takes 3 values N,E,D, got {len(mean)}", field="--current")
        cur = OceanCurrent(mean, one_or(args.current_std, 3, "current-std") or 0.0, args.current_time)
    return Realism(unc, noise, sat, cur, seed=args.seed)


def add_parser(sub) -> None:
    """Register ``auvtrack robustness`` with the realism flags."""
    p = sub.add_parser("robustness", help="the paper's mission under realism options, with and without GESO",
                       description="Run the paper's perturbed mission with PD alone and with PD + GESO under model "
                                   "uncertainty, sensor noise, thrust limits and ocean current; print a table.")
    p.add_argument("--plant", choices=PLANTS.names(), default="rk4", help="plant (default rk4: the continuous one)")
    p.add_argument("--law", choices=LAWS.names(), default=None, help="control law (default: by plant)")
    p.add_argument("--observer", type=_floats, default=None, metavar="LAMBDA",
                   help="observer eigenvalue(s) (default: the paper's, 0.04-0.09)")
    p.add_argument("--no-disturbance", action="store_true", help="leave out the paper's sinusoidal disturbance")
    p.add_argument("--vehicle", default="paper-auv", help="vehicle name or file (default paper-auv)")
    p.add_argument("--json", type=Path, default=None,
                   help="also write the metrics of each run, and its status message, as JSON")
    add_realism_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack robustness``: PD alone and PD + GESO under the options; exit 1 if a run diverged or lost track."""
    from auvtrack.model.vehicle import load_vehicle
    from auvtrack.planning import paper_reference

    realism = realism_from_args(args)
    observer = ObserverSettings() if args.observer is None else ObserverSettings(
        eigenvalues=args.observer if len(args.observer) > 1 else args.observer[0])
    runs = compare_with_and_without_geso(paper_reference(), load_vehicle(args.vehicle), realism=realism,
                                         plant=args.plant, law=args.law, observer=observer,
                                         disturbance=None if args.no_disturbance else paper_disturbance())
    print(f"paper mission, plant {args.plant}, {realism}")
    print(effort_table(runs))
    if args.json is not None:
        write_json(args.json, {name: {**r.metrics(), "message": _one_line(r.message)} for name, r in runs.items()})
    return 0 if not any(r.diverged or r.tracking_lost for r in runs.values()) else 1
