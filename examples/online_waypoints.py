"""Way-points that arrive during the mission: auvtrack's real-time controller in a simulated loop.

Usage:
    python examples/online_waypoints.py [WAYPOINTS.txt | -] [--plot PATH.png] [--duration S]

Each line of the input is ``t x y z [speed]``: at time t [s] the way-point (x, y, z) [m, NED]
becomes known (``-`` reads standard input; '#' starts a comment).  The vehicle (paper-auv, the
continuous RK4 plant) starts at rest at (0, 0, 20) and is driven by
``RealtimeController.step(t, eta, nu)`` every T = 0.1 s, exactly as on board.  The path extends
without a jump whenever a way-point arrives, and when no more come the vehicle stops at the last
one.  The run ends after --duration seconds or once the vehicle has rested at the last way-point
for 20 s after the input has been read to its end.

Bad input (a missing or malformed way-point file, a way-point the planner refuses, a bad option)
is reported as one line ``online_waypoints.py: error: ...`` on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from auvtrack.control.realtime import RealtimeController
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.model.vehicle import load_vehicle
from auvtrack.plants import make_plant

START = (0.0, 0.0, 20.0)


def read_arrivals(stream, source: str = "input") -> list[tuple[float, tuple[float, float, float], float | None]]:
    """The lines ``t x y z [speed]`` of ``stream``: (t [s], (x, y, z) [m], speed [m/s] or None) each.

    Raises
    ------
    ConfigurationError
        For a line that is not 4 or 5 finite numbers (``field`` is ``"line N"``), or decreasing times.
    """
    allowed = "4 or 5 finite numbers 't x y z [speed]'"
    arrivals = []
    for number, line in enumerate(stream, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            values = [float(x) for x in text.split()]
        except ValueError:
            values = None
        if values is None or len(values) not in (4, 5) or not all(map(math.isfinite, values)):
            raise ConfigurationError(f"{source}: line {number} = {line.strip()!r}; allowed: {allowed}",
                                     field=f"line {number}", value=line.strip(), allowed=allowed)
        arrivals.append((values[0], tuple(values[1:4]), values[4] if len(values) == 5 else None))
    times = [a[0] for a in arrivals]
    if times != sorted(times):
        raise ConfigurationError(f"{source}: the arrival times {times} decrease; allowed: times that do not decrease",
                                 field="t", value=times, allowed="times that do not decrease")
    return arrivals


def read_arrivals_from(name: str):
    """:func:`read_arrivals` of the file ``name``, or of standard input for ``-``."""
    if name == "-":
        return read_arrivals(sys.stdin, "standard input")
    try:
        with open(name, encoding="utf-8") as stream:
            return read_arrivals(stream, name)
    except OSError as exc:
        raise ConfigurationError(f"{name}: cannot read the way-point file: {exc.strerror or exc}",
                                 field="WAYPOINTS.txt", value=name) from None
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"{name}: not a UTF-8 text file ({exc.reason} at byte {exc.start})",
                                 field="WAYPOINTS.txt", value=name) from None


def main(argv=None) -> int:
    """Run the example; bad input gives one line on stderr and exit status 2."""
    try:
        return run(argv)
    except AuvtrackError as exc:
        print(f"online_waypoints.py: error: {exc}", file=sys.stderr)
        return 2


def run(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="online_waypoints.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("waypoints", nargs="?", default="examples/online_waypoints.txt",
                        help="file with lines 't x y z [speed]', or - for standard input")
    parser.add_argument("--plot", default=None, help="write a plot of the run (PNG)")
    parser.add_argument("--duration", type=float, default=1000.0, help="longest simulated time [s]")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigurationError(field="--duration", value=args.duration, allowed="a finite number > 0 [s]")
    if args.plot and not Path(args.plot).resolve().parent.is_dir():
        raise ConfigurationError(field="--plot", value=args.plot, problem="its folder does not exist",
                                 allowed="a PNG file in an existing folder")
    arrivals = read_arrivals_from(args.waypoints)

    vehicle = load_vehicle("paper-auv")
    T = 0.1
    ctl = RealtimeController(vehicle, start=START, T=T, law="sampled",   # for a continuous vehicle
                             while_compiling="wait")    # a simulation: compiled from the first step, no hold
    plant = make_plant("rk4", vehicle, T, substeps=10)
    eta, nu = np.array([*START, 0.0, 0.0, 0.0]), np.zeros(6)
    log, rest_since = [], None
    for k in range(int(args.duration / T)):
        t = k * T
        while arrivals and t >= arrivals[0][0]:
            _, point, speed = arrivals.pop(0)
            ctl.add_waypoint(point, speed)
            print(f"t = {t:7.1f} s  way-point {ctl.reference.n_waypoints - 1} arrives: {point}"
                  f"  (vehicle at {np.round(eta[:3], 2).tolist()})")
        tau = ctl.step(t, eta, nu)                      # the on-board call
        log.append((t, *eta, *ctl.last_reference[0]))
        eta, nu = plant.step(eta, nu, tau)
        if not arrivals and ctl.reference.at_rest:
            rest_since = t if rest_since is None else rest_since
            if t - rest_since >= 20.0:
                break
        else:
            rest_since = None
    log = np.array(log)
    err = np.linalg.norm(log[:, 1:4] - log[:, 7:10], axis=1)
    print(f"t = {log[-1, 0]:7.1f} s  at rest at {np.round(eta[:3], 4).tolist()}; "
          f"max tracking error {err.max():.2e} m, reference speed <= {np.linalg.norm(np.diff(log[:, 7:10], axis=0), axis=1).max() / T:.3f} m/s")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
        ax1.plot(log[:, 8], log[:, 7], color="black", lw=2, alpha=0.4, label="reference")
        ax1.plot(log[:, 2], log[:, 1], "--", color="tab:blue", label="vehicle")
        ax1.set_xlabel("y (east) [m]")
        ax1.set_ylabel("x (north) [m]")
        ax1.set_aspect("equal")
        ax1.legend()
        ax2.semilogy(log[:, 0], np.maximum(err, 1e-12))
        ax2.set_xlabel("t [s]")
        ax2.set_ylabel("position error [m]")
        ax2.grid(alpha=0.3)
        try:
            fig.savefig(args.plot, dpi=100)
        except (OSError, ValueError) as exc:          # no permission, or a format matplotlib cannot write
            raise ConfigurationError(field="--plot", value=args.plot, problem=f"cannot write it ({exc})",
                                     allowed="a PNG file in a folder one may write to") from None
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
