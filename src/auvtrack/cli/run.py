"""``auvtrack run`` and ``auvtrack check``: scenario files from the command line.

``auvtrack run SCENARIO.toml --out DIR [--no-figures] [--lost-position M]``
    Validates and runs the scenario (:func:`auvtrack.io.scenario.run_scenario`) and writes
    ``DIR/result.nc`` (the run and the validated scenario,
    :func:`auvtrack.io.results.save_result`), ``DIR/result.csv``, ``DIR/metrics.json``
    (the run's metrics, the layout of one run of ``auvtrack paper``'s metrics.json, with
    ``run_id`` and ``lost_position_m``) and the figures position, orientation, translational
    and angular velocity, control input and 3D path as PNGs (and the thrusters' thrust and
    pulse widths, for a vehicle with thrusters), then, last, the manifest ``DIR/run.json``;
    prints the metrics table at the end.  Exit status 0, or 1 if the run diverged or lost
    track (a position error beyond ``--lost-position`` metres, default
    :data:`auvtrack.sim.engine.LOST_POSITION_M`, or an attitude error beyond 1 rad,
    :data:`auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`).

    **The files of a run are one set.**  Before it writes, the run removes the earlier run's
    outputs from DIR (the manifest first, then the files it names and every file name a run
    writes, :func:`run_output_names`), so that none of them passes for the new run's, and
    ``--no-figures`` leaves no old figure.  Each run has an id (a UUID4 in hex) stored in
    result.nc (global attribute ``run_id``) and in metrics.json (``"run_id"``); the manifest
    run.json (run_id, the files written, the auvtrack version) is written after every other
    file.  A folder without run.json, or whose run.json names another run than its result.nc,
    holds no complete set: ``auvtrack plot`` and ``compare`` say so in a warning.
``auvtrack check SCENARIO.toml``
    Validates the scenario without running it: prints ``SCENARIO.toml: ok`` and a
    one-line summary (exit status 0), or every problem of the scenario, one line
    each, naming the file, the key path, the value and what is allowed (exit status 2).

``auvtrack run`` refuses an invalid scenario with one line: its first problem and
how many more there are (exit status 2).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "run", "run_run", "run_check", "write_run_figures", "RUN_FILES", "MANIFEST",
           "run_output_names", "remove_earlier_run", "read_manifest", "shown"]

#: the files ``auvtrack run`` writes besides the figures
RUN_FILES = ("result.nc", "result.csv", "metrics.json")   # with the shipped output formats
#: the manifest of a run's files, written after all of them
MANIFEST = "run.json"
#: the figures of a vehicle with thrusters and of a path-following run, besides those of ``auvtrack plot``
_OTHER_FIGURES = ("thrusters.png", "tracking.png", "actuators.png", "navigation.png")


def shown(path) -> str:
    """A path as a terminal can print it: a byte that is not UTF-8 (a Linux file name) as ``\\xff``."""
    import os

    return os.fsencode(path).decode("utf-8", "backslashreplace")


def run_output_names() -> tuple[str, ...]:
    """Every file name ``auvtrack run`` may write into its folder: each output format's, metrics.json, the figures
    of either kind of run, and the manifest."""
    from auvtrack.cli.results import PLOT_FIGURES
    from auvtrack.io.path_results import PATH_RUN_FILES
    from auvtrack.io.writers import output_filenames

    names = (MANIFEST, *RUN_FILES, *PATH_RUN_FILES, *output_filenames(), *PLOT_FIGURES, *_OTHER_FIGURES)
    return tuple(dict.fromkeys(names))


def read_manifest(folder: Path) -> dict | None:
    """The manifest run.json of ``folder`` as written by ``auvtrack run`` (None if there is none).

    A manifest that cannot be read, or is not a JSON object with a text ``run_id`` and a list of
    file names ``files``, is returned as ``{"unreadable": "why"}``.
    """
    import json

    target = Path(folder) / MANIFEST
    if not (target.is_file() or target.is_symlink()):
        return None
    try:
        data = json.loads(target.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return {"unreadable": f"{type(exc).__name__}: {exc}"}
    if not (isinstance(data, dict) and isinstance(data.get("run_id"), str) and isinstance(data.get("files"), list)
            and all(isinstance(f, str) for f in data["files"])):
        return {"unreadable": "not a JSON object with a text 'run_id' and a list of file names 'files'"}
    return data


def _plain_name(name: str) -> bool:
    """Whether ``name`` is a file name in the folder itself (not a path, not hidden)."""
    return bool(name) and Path(name).name == name and not name.startswith(".") and "/" not in name and "\\" not in name


def remove_earlier_run(folder: Path) -> list[str]:
    """Remove the outputs of an earlier ``auvtrack run`` from ``folder``; returns the names removed.

    The manifest goes first (a folder caught half-way has no manifest, so it is no complete set),
    then the files it names (a format registered then, as long as it is a plain name in the
    folder) and every name of :func:`run_output_names`.  Folders and hidden files are left alone.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    listed = [n for n in (manifest or {}).get("files", []) if _plain_name(n)]
    removed = []
    for name in dict.fromkeys([MANIFEST, *listed, *run_output_names()]):
        target = folder / name
        if target.is_symlink() or target.is_file():
            target.unlink(missing_ok=True)
            removed.append(name)
    return removed


#: the hidden folder inside the output folder where a run's files are written until the set is complete
STAGING_PREFIX = ".auvtrack-staging-"


#: a staging folder older than this [s] was left by a run that was killed, and the next run removes it
STALE_STAGING_SECONDS = 24 * 3600


@contextlib.contextmanager
def _staged(out: Path, run_id: str):
    """A new hidden folder in ``out`` for this run's files, removed with them if the block fails (those a killed
    run left a day ago or more are removed first; a younger one may be another run's, still writing)."""
    import shutil

    for old in Path(out).glob(f"{STAGING_PREFIX}*"):
        with contextlib.suppress(OSError):
            if old.is_dir() and not old.is_symlink() and time.time() - old.stat().st_mtime > STALE_STAGING_SECONDS:
                shutil.rmtree(old, ignore_errors=True)
    stage = Path(out) / f"{STAGING_PREFIX}{run_id}"
    stage.mkdir()
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _replace_earlier_run(out: Path, stage: Path, run_id: str, written: list[str], scenario: Path) -> list[str]:
    """The new set complete in ``stage``: remove the earlier run's files, move the new ones in, then write the
    manifest that marks the set complete; the names removed.  Each move is an atomic rename in the same folder.
    """
    import os
    import shutil

    removed = remove_earlier_run(out)
    for name in dict.fromkeys(written):
        os.replace(stage / name, Path(out) / name)
    for extra in stage.iterdir():          # a writer's file beyond those it named (a sidecar): moved in too
        if extra.is_file() and not extra.name.startswith("."):
            os.replace(extra, Path(out) / extra.name)
    shutil.rmtree(stage, ignore_errors=True)
    _write_manifest(out, run_id, written, scenario)
    return removed


def _write_manifest(folder: Path, run_id: str, written: list[str], scenario: Path) -> Path:
    """run.json: the id of the run, the files it wrote, the version; written last (atomically)."""
    from auvtrack import __version__
    from auvtrack.io.files import write_json

    return write_json(Path(folder) / MANIFEST, {"run_id": run_id, "files": list(dict.fromkeys(written)),
                                               "auvtrack_version": __version__, "scenario": shown(scenario)})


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
    r.add_argument("--no-figures", action="store_true", help="skip the figures (an earlier run's are removed)")
    r.add_argument("--lost-position", type=float, default=None, metavar="M",
                   help="a run whose position error exceeds M metres has lost track: a failure, exit status 1 "
                        "(default 10; inf: only an attitude error beyond 1 rad counts); trajectory tracking only")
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
    if len(getattr(result, "eta_hat", ())):
        written.append(F.save(F.plot_navigation(result, f"{name}: navigation error (truth − estimate) and the "
                                                        "filter's 3σ"), out / "navigation.png"))
    return written


def run_run(args: argparse.Namespace) -> int:
    """``auvtrack run``: simulate the scenario, write results, metrics and figures as one set, print the metrics."""
    import uuid

    import numpy as np

    from auvtrack.errors import ConfigurationError
    from auvtrack.io.files import output_folder, write_json
    from auvtrack.io.results import compare_metrics
    from auvtrack.io.scenario import find_scenario, run_scenario
    from auvtrack.io.writers import check_formats, write_outputs
    from auvtrack.sim.ahead import CompileAhead
    from auvtrack.sim.engine import LOST_POSITION_M, check_lost_position, lost_reason

    path: Path = args.scenario
    given = getattr(args, "lost_position", None)
    lost_position = check_lost_position(LOST_POSITION_M if given is None else given, "--lost-position")
    check_formats(args.formats)             # a missing package is reported before the run, not after
    scenario = find_scenario(path)
    out: Path = args.out if args.out is not None else Path("results") / path.stem
    label = scenario.name or path.stem
    if scenario.path_following and given is not None:
        raise ConfigurationError(f"--lost-position {given:g}: {shown(path)} is a path-following scenario, judged by "
                                 "its cross-track error and by reaching the path's end; allowed: --lost-position "
                                 "with a trajectory-tracking scenario", field="--lost-position")
    output_folder(out)
    print(f"{shown(path)}: {label}")
    # on a first run the loop compiles in a helper process while the summary plans the reference
    jobs = [] if scenario.path_following else [(scenario.controller.T, scenario.vehicle_parameters,
                                                scenario.simulate_kwargs())]
    with CompileAhead(jobs):
        print(f"  {scenario.summary()}", flush=True)
    start = time.perf_counter()
    run_id = uuid.uuid4().hex
    if scenario.path_following:
        return _run_path_following(scenario, out, label, args, start, run_id)
    result = run_scenario(scenario)
    # the new set is written apart and replaces the earlier one only once complete: a run that fails while
    # writing (a format that cannot hold a value, a full disk) leaves the earlier set whole
    with _staged(out, run_id) as stage:
        written = [p.name for p in write_outputs(result, stage, scenario.to_dict(), args.formats, run_id=run_id,
                                                 lost_position_m=lost_position)]
        metrics = result.metrics(lost_position_m=lost_position)
        write_json(stage / "metrics.json", {"run_id": run_id, "lost_position_m": lost_position, **metrics})
        written.append("metrics.json")
        if not args.no_figures:
            waypoints = np.array(scenario.mission.waypoints)[:, :3]
            written += [p.name for p in write_run_figures(stage, result, waypoints, label)]
    removed = _replace_earlier_run(out, stage, run_id, written, path)
    elapsed = time.perf_counter() - start
    print(f"{result.message}; {result.steps} steps of T = {result.T:g} s, plant {result.plant}, "
          f"law {result.settings['law']}")
    print(compare_metrics({label: result}, lost_position))
    if removed:
        print(f"replaced the {len(removed)} files of the earlier run in {shown(out)}, the new set complete")
    print(f"wrote {', '.join(written)} and {MANIFEST} (run {run_id}) to {shown(out)} in {elapsed:.1f} s")
    if metrics["tracking_lost"] and not result.diverged:
        at = metrics["tracking_lost_at_s"]
        print(f"{shown(path)}: tracking lost" + (f" at t = {at:g} s" if at is not None else "")
              + f": {lost_reason(metrics, lost_position)}", file=sys.stderr)
    return 1 if metrics["failed"] else 0


def _run_path_following(scenario, out: Path, label: str, args, start: float, run_id: str) -> int:
    """``auvtrack run`` for a path-following law: result.nc, result.csv, metrics.json, path/tracking/actuator
    figures, then run.json; the earlier run's files replaced once the new set is complete."""
    import numpy as np

    from auvtrack.io.files import write_json
    from auvtrack.io.path_results import save_path_csv, save_path_result

    result = scenario.build().run()
    with _staged(out, run_id) as stage:     # as run_run: the earlier set is replaced only by a complete one
        written = [save_path_result(result, stage / "result.nc", scenario.to_dict(), run_id=run_id).name,
                   save_path_csv(result, stage / "result.csv").name,
                   write_json(stage / "metrics.json", {"run_id": run_id, **result.metrics()}).name]
        if not args.no_figures:
            from auvtrack.plots.path_following import write_path_figures
            waypoints = np.array(scenario.mission.waypoints)[:, :3]
            written += [p.name for p in write_path_figures(stage, [result], waypoints, label)]
    removed = _replace_earlier_run(out, stage, run_id, written, args.scenario)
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
    if removed:
        print(f"replaced the {len(removed)} files of the earlier run in {shown(out)}, the new set complete")
    print(f"wrote {', '.join(written)} and {MANIFEST} (run {run_id}) to {shown(out)} in "
          f"{time.perf_counter() - start:.1f} s")
    return 1 if result.diverged or not result.completed else 0
