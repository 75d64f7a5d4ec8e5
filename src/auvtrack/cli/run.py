"""``auvtrack run`` and ``auvtrack check``: scenario files from the command line.

``auvtrack run SCENARIO.toml --out DIR [--no-figures]``
    Validates and runs the scenario (:func:`auvtrack.io.scenario.run_scenario`) and writes
    ``DIR/result.nc`` (the run and the validated scenario,
    :func:`auvtrack.io.results.save_result`), ``DIR/result.csv``, ``DIR/metrics.json``
    (the run's metrics, the layout of one run of ``auvtrack paper``'s metrics.json)
    and the figures position, orientation, translational and angular velocity,
    control input and 3D path as PNGs (and the thrusters' thrust and pulse widths, for a
    vehicle with thrusters); prints the metrics table at the end.  Exit
    status 0, or 1 if the run diverged or lost track (an attitude error beyond
    1 rad, :data:`auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`).
``auvtrack check SCENARIO.toml``
    Validates the scenario without running it: prints ``SCENARIO.toml: ok`` and a
    one-line summary (exit status 0), or every problem of the scenario, one line
    each, naming the file, the key path, the value and what is allowed (exit status 2).

``auvtrack run`` refuses an invalid scenario with one line: its first problem and
how many more there are (exit status 2).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "run", "run_run", "run_check", "write_run_figures", "RUN_FILES"]

#: the files ``auvtrack run`` writes besides the figures
RUN_FILES = ("result.nc", "result.csv", "metrics.json")   # with the shipped output formats


def add_parser(sub) -> None:
    """Register the commands ``run`` and ``check`` on the sub-parsers ``sub``."""
    from auvtrack.io.writers import WRITERS

    r = sub.add_parser("run", help="run a scenario file (SCENARIO.toml): results, metrics and figures",
                       description="Validate and run a scenario file; write result.nc, result.csv, metrics.json "
                                   "and the figures to DIR, and print the run's metrics.")
    r.add_argument("scenario", type=Path, metavar="SCENARIO.toml",
                   help="a scenario file (see examples/), or the name of a shipped one (bluerov2_survey, ...)")
    r.add_argument("--out", type=Path, default=None,
                   help="output folder (default: results/SCENARIO, after the file's name)")
    r.add_argument("--no-figures", action="store_true", help="skip the figures")
    r.add_argument("--formats", nargs="+", choices=WRITERS.names(), default=None, metavar="FORMAT",
                   help=f"output formats to write (default: all: {', '.join(WRITERS.names())})")
    r.set_defaults(func=run_run, scenario_command="run")

    c = sub.add_parser("check", help="validate a scenario file without running it",
                       description="Validate a scenario file: print 'SCENARIO.toml: ok' and a summary, or every "
                                   "problem found, one line each (exit status 2).")
    c.add_argument("scenario", type=Path, metavar="SCENARIO.toml", help="a scenario file, or a shipped one's name")
    c.set_defaults(func=run_check, scenario_command="check")


def run(args: argparse.Namespace) -> int:
    """Run ``run`` or ``check``, whichever parsed ``args`` (see :func:`add_parser`)."""
    from auvtrack.cli import dispatch

    return dispatch(args, "scenario_command", {"run": run_run, "check": run_check})


def run_check(args: argparse.Namespace) -> int:
    """``auvtrack check``: validate, print ``FILE: ok`` and the summary line, or every problem (one line each)."""
    from auvtrack.io.scenario import ScenarioError, find_scenario

    try:
        scenario = find_scenario(args.scenario)
        summary = scenario.summary()
    except ScenarioError as exc:
        for problem in exc.problems:
            print(f"auvtrack check: error: {problem}", file=sys.stderr)
        return 2
    print(f"{args.scenario}: ok")
    print(f"  {summary}")
    return 0


def write_run_figures(out: Path, result, waypoints, name: str) -> list[Path]:
    """The six figures of one run (the files of :data:`auvtrack.cli.results.PLOT_FIGURES`), and the thrusters'."""
    from auvtrack.cli.results import QUANTITY_TITLES
    from auvtrack.plots import figures as F

    written = []
    for quantity, title in QUANTITY_TITLES.items():
        fig = F.plot_quantity(quantity, [("vehicle", result)], f"{name}: {title}")
        written.append(F.save(fig, out / f"{quantity}.png"))
    written.append(F.save(F.plot_control_input(result, f"{name}: control input τ"), out / "control_input.png"))
    written.append(F.save(F.plot_path(result, waypoints, f"{name}: path in 3D (NED, z down)"), out / "path.png"))
    if getattr(result, "thruster_names", None):
        written.append(F.save(F.plot_thrusters(result, f"{name}: thrusters"), out / "thrusters.png"))
    return written


def run_run(args: argparse.Namespace) -> int:
    """``auvtrack run``: simulate the scenario, write results, metrics and figures, print the metrics."""
    import numpy as np

    from auvtrack.io.files import output_folder, write_json
    from auvtrack.io.results import compare_metrics
    from auvtrack.io.scenario import find_scenario, run_scenario
    from auvtrack.io.writers import check_formats, write_outputs
    from auvtrack.sim.engine import TRACKING_ANGLE_LIMIT

    path: Path = args.scenario
    check_formats(args.formats)             # a missing package is reported before the run, not after
    scenario = find_scenario(path)
    out: Path = args.out if args.out is not None else Path("results") / path.stem
    label = scenario.name or path.stem
    output_folder(out)
    print(f"{path}: {label}")
    print(f"  {scenario.summary()}")
    start = time.perf_counter()
    if scenario.path_following:
        return _run_path_following(scenario, out, label, args, start)
    result = run_scenario(scenario)
    written = [p.name for p in write_outputs(result, out, scenario.to_dict(), args.formats)]
    write_json(out / "metrics.json", result.metrics())
    written.append("metrics.json")
    if not args.no_figures:
        waypoints = np.array(scenario.mission.waypoints)[:, :3]
        written += [p.name for p in write_run_figures(out, result, waypoints, label)]
    elapsed = time.perf_counter() - start
    print(f"{result.message}; {result.steps} steps of T = {result.T:g} s, plant {result.plant}, "
          f"law {result.settings['law']}")
    print(compare_metrics({label: result}))
    print(f"wrote {', '.join(written)} to {out} in {elapsed:.1f} s")
    if result.tracking_lost and not result.diverged:
        worst = max(result.metrics()["max_orientation_error_rad"])
        print(f"{path}: tracking lost: an attitude error reached {worst:.3g} rad (> {TRACKING_ANGLE_LIMIT:g} rad)",
              file=sys.stderr)
    return 1 if result.diverged or result.tracking_lost else 0


def _run_path_following(scenario, out: Path, label: str, args, start: float) -> int:
    """``auvtrack run`` for a path-following law: result.nc, result.csv, metrics.json, path/tracking/actuator figures."""
    import numpy as np

    from auvtrack.io.files import write_json
    from auvtrack.io.path_results import save_path_csv, save_path_result

    result = scenario.build().run()
    written = [save_path_result(result, out / "result.nc", scenario.to_dict()).name,
               save_path_csv(result, out / "result.csv").name, write_json(out / "metrics.json", result.metrics()).name]
    if not args.no_figures:
        from auvtrack.plots.path_following import write_path_figures
        waypoints = np.array(scenario.mission.waypoints)[:, :3]
        written += [p.name for p in write_path_figures(out, [result], waypoints, label)]
    m = result.metrics()
    print(f"{result.message}; {result.steps} steps of T = {result.T:g} s, law {result.law}")
    if m["failed"]:
        e = m["errors_until_stop"]
        print(f"  failed: {result.message}; the errors count as infinite (up to the stop: cross-track max "
              f"{e['max_cross_track_m']:.3f} m, vertical-track max {e['max_vertical_track_m']:.3f} m)")
    else:
        print(f"  after the first leg: cross-track max {m['max_cross_track_m']:.3f} m, RMS {m['rms_cross_track_m']:.3f} m; "
              f"vertical-track max {m['max_vertical_track_m']:.3f} m, RMS {m['rms_vertical_track_m']:.3f} m; "
              f"speed error RMS {m['rms_speed_error_m_s']:.3f} m/s")
    for name, f in m["fins"].items():
        print(f"  {name}: at its limit {100 * f['at_limit_fraction']:.1f} % of the run, mean rate {f['mean_rate_deg_s']:.2f} deg/s")
    print(f"wrote {', '.join(written)} to {out} in {time.perf_counter() - start:.1f} s")
    return 1 if result.diverged or not result.completed else 0
