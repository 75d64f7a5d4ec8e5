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
from auvtrack.sim.engine import (
    LOST_POSITION_M,
    TRACKING_ANGLE_LIMIT,
    SimulationResult,
    check_lost_position,
    lost_reason,
    simulate,
)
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


def _metrics(r, lost_position_m: float | None) -> dict:
    """The run's metrics under the bound ``lost_position_m`` (None: the default of ``metrics``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return r.metrics() if lost_position_m is None else r.metrics(lost_position_m=lost_position_m)


#: the columns of :func:`effort_table`: header, and whether the column is text (left-aligned)
_COLUMNS = (("run", True), ("status", True), ("max pos [m]", False), ("rms pos [m]", False), ("max roll", False),
            ("max pitch", False), ("max yaw", False), ("|X| [N]", False), ("|Y| [N]", False), ("|Z| [N]", False),
            ("|K| [N m]", False), ("|M| [N m]", False), ("|N| [N m]", False), ("rms |tau|", False))


def effort_table(runs: dict[str, SimulationResult], lost_position_m: float | None = None) -> str:
    """Text table: status first, then max/RMS position error, max roll/pitch/yaw error, max |tau| per DOF, RMS |tau|.

    The status is ``ok``, ``DIVERGED`` or ``LOST`` (a position error beyond ``lost_position_m``,
    default :data:`~auvtrack.sim.engine.LOST_POSITION_M`, or an attitude error beyond
    :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`); the errors of a failed run read ``failed``
    (:mod:`auvtrack.studies.statistics`: a failed run's error counts as +inf), its torques are those
    it applied before it failed.  Each column is as wide as its widest cell and columns are two
    spaces apart, so that no number runs into the next whatever its magnitude or sign (``inf``,
    ``nan`` included).  Below the table, each failed run's message is printed whole (when, why,
    and the last sound state).
    """
    rows, notes = [], []
    for name, r in runs.items():
        m = _metrics(r, lost_position_m)
        with np.errstate(over="ignore", invalid="ignore"):
            rms_tau = float(np.sqrt(np.mean(np.sum(r.tau**2, axis=1)))) if len(r.tau) else 0.0
        failed = run_failed(m)
        status = "DIVERGED" if m["diverged"] else ("LOST" if m["tracking_lost"] else "ok")
        err = [math.inf if failed else x for x in (m["max_position_error_m"], m["rms_position_error_m"],
                                                    *m["max_orientation_error_rad"])]
        rows.append([" ".join(name.split()) or "-", status, *(cell(x) for x in err),
                     *(format(x, ".3g") for x in m["max_abs_tau"]), format(rms_tau, ".3g")])
        if r.diverged:
            notes.append(f"{name}: {_one_line(r.message)}")
        elif m["tracking_lost"]:
            bound = LOST_POSITION_M if lost_position_m is None else lost_position_m
            at = m.get("tracking_lost_at_s")
            notes.append(f"{name}: tracking lost" + (f" at t = {at:g} s" if at is not None else "")
                         + (f": {lost_reason(m, bound)}" if "max_position_error_m" in m else ""))
    widths = [max([len(head)] + [len(row[j]) for row in rows]) for j, (head, _) in enumerate(_COLUMNS)]

    def line(cells) -> str:
        return "  ".join(f"{c:<{w}}" if text else f"{c:>{w}}"
                         for c, w, (_, text) in zip(cells, widths, _COLUMNS)).rstrip()
    head = line([h for h, _ in _COLUMNS])
    return "\n".join([head, "-" * len(head), *(line(row) for row in rows), *notes])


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
    p.add_argument("--lost-position", type=float, default=LOST_POSITION_M, metavar="M",
                   help=f"a run whose position error exceeds M metres has lost track (LOST, a failure; default "
                        f"{LOST_POSITION_M:g}; inf: only an attitude error beyond 1 rad)")
    add_realism_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack robustness``: PD alone and PD + GESO under the options; exit 1 if a run diverged or lost track."""
    from auvtrack.model.vehicle import load_vehicle
    from auvtrack.planning import paper_reference

    lost_position = check_lost_position(args.lost_position, "--lost-position")
    realism = realism_from_args(args)
    observer = ObserverSettings() if args.observer is None else ObserverSettings(
        eigenvalues=args.observer if len(args.observer) > 1 else args.observer[0])
    runs = compare_with_and_without_geso(paper_reference(), load_vehicle(args.vehicle), realism=realism,
                                         plant=args.plant, law=args.law, observer=observer,
                                         disturbance=None if args.no_disturbance else paper_disturbance())
    print(f"paper mission, plant {args.plant}, {realism}; lost beyond {lost_position:g} m of position error "
          f"or {TRACKING_ANGLE_LIMIT:g} rad of attitude error")
    print(effort_table(runs, lost_position))
    metrics = {name: _metrics(r, lost_position) for name, r in runs.items()}
    if args.json is not None:
        write_json(args.json, {name: {**m, "lost_position_m": lost_position, "message": _one_line(r.message)}
                               for (name, m), r in zip(metrics.items(), runs.values())})
    return 1 if any(run_failed(m) for m in metrics.values()) else 0
