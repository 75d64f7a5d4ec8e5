"""``auvtrack plot`` and ``auvtrack compare``: figures and metrics from saved runs.

``auvtrack plot RESULTS.nc --out DIR``
    Draws position, orientation, translational and angular velocity (reference
    vs actual, with the tracking error), the control input and the 3D path
    (with the scenario's way-points, if the file has a scenario with
    ``"waypoints"``) as PNGs in DIR, and prints what it wrote and the run's metrics.
``auvtrack compare A.nc B.nc [--labels A B] [--out DIR]``
    Prints the metrics of the runs side by side; with ``--out``, also writes
    the four quantity figures with all runs overlaid.  Without ``--labels`` a
    run is labelled by the name of its scenario (stored in the file), else by
    its folder (``auvtrack run`` writes every run as ``DIR/result.nc``), else
    by its file name; runs of the same name get the end of their paths added.

Both read the files with :func:`auvtrack.io.results.load_result`; a missing or
malformed file (an attribute or variable that is not what the layout says, too) is reported as
one line naming it (exit status 2).  A run is judged lost by the bound on the position error it
was written with (its attribute ``lost_position_m``; default
:data:`auvtrack.sim.engine.LOST_POSITION_M`).  A results file written by ``auvtrack run`` whose
folder holds another run's files (run.json or metrics.json with another run id), or no
run.json beside its metrics.json (a run stopped before it finished), gets one warning line on
stderr naming it.  File names are printed with any byte that is not UTF-8 as ``\\xNN``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_parser", "run", "run_plot", "run_compare", "run_view", "PLOT_FIGURES", "QUANTITY_TITLES"]

#: quantity of :data:`auvtrack.plots.figures.QUANTITIES` -> title of its figure
QUANTITY_TITLES = {
    "position": "position",
    "orientation": "orientation (Euler angles)",
    "translational_velocity": "translational velocities",
    "angular_velocity": "angular velocities",
}
#: file names that ``auvtrack plot`` writes, in order
PLOT_FIGURES = (
    "position.png",
    "orientation.png",
    "translational_velocity.png",
    "angular_velocity.png",
    "control_input.png",
    "path.png",
)


def add_parser(sub) -> None:
    """Register the commands ``plot`` and ``compare`` on the sub-parsers ``sub``."""
    p = sub.add_parser("plot", help="draw the figures of a saved run (RESULTS.nc)",
                       description="Draw position, orientation, velocities, control input and the 3D path of a run "
                                   "saved by auvtrack.io.results.save_result, as PNGs in DIR; print the run's metrics.")
    p.add_argument("results", type=Path, metavar="RESULTS.nc", help="a results file written by save_result")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: RESULTS_figures beside the results file)")
    p.set_defaults(func=run_plot, results_command="plot")

    c = sub.add_parser("compare", help="print the metrics of saved runs side by side; overlay figures with --out",
                       description="Compare runs saved by auvtrack.io.results.save_result: a table of the error and "
                                   "effort metrics, and with --out the position, orientation and velocity figures "
                                   "with all runs overlaid.")
    c.add_argument("results", type=Path, nargs="+", metavar="RESULTS.nc", help="two or more results files")
    c.add_argument("--labels", nargs="+", default=None, metavar="LABEL",
                   help="one label per file (default: each run's scenario name, else its folder name, else its "
                        "file name; runs of the same name are told apart by their paths)")
    c.add_argument("--out", type=Path, default=None, help="also write overlay figures to this folder")
    c.set_defaults(func=run_compare, results_command="compare")

    v = sub.add_parser("view", help="write a saved run as one interactive HTML page (3D path, time slider)",
                       description="Write one self-contained HTML file (plotly, its script inlined: it opens with no "
                                   "network) with the 3D path, the way-points, the reference and the vehicle, whose "
                                   "pose a time slider (or Play) moves, beside the tracking error and the control "
                                   "input (or each thruster's thrust) over time. Needs the 'view' extra (plotly).")
    v.add_argument("results", type=Path, metavar="RESULTS.nc", help="a results file written by auvtrack run")
    v.add_argument("--out", type=Path, default=None,
                   help="the HTML file to write (default: RESULTS.html beside the results file)")
    v.set_defaults(func=run_view, results_command="view")


def run(args: argparse.Namespace) -> int:
    """Run ``plot`` or ``compare``, whichever parsed ``args`` (see :func:`add_parser`)."""
    from auvtrack.cli import dispatch

    return dispatch(args, "results_command", {"plot": run_plot, "compare": run_compare, "view": run_view})


def _run_name(path: Path, scenario) -> str:
    """The name of one run: its scenario's ``name``, else the folder it is in, else the file name without suffix."""
    from auvtrack.cli.run import shown

    if isinstance(scenario, dict):
        name = scenario.get("name")
        if isinstance(name, str) and name.strip():
            return shown(name.strip())
    return shown(path.parent.name or path.stem)


def _labels(paths: list[Path], labels: list[str] | None, scenarios: list | None = None) -> list[str]:
    """One distinct label per results file: ``labels`` as given, or each run's name (:func:`_run_name`).

    Runs with the same name get the shortest tail of their paths that tells them
    apart (``table-i (a/result.nc)``, ``table-i (b/result.nc)``); the same file
    given twice is numbered (``#1``, ``#2``).
    """
    from auvtrack.cli.run import shown
    from auvtrack.errors import ConfigurationError

    if labels is not None:
        if len(labels) != len(paths):
            raise ConfigurationError(f"--labels: got {len(labels)} label(s) {labels} for {len(paths)} results "
                                     f"file(s); allowed: exactly one label per file", field="--labels")
        if len(set(labels)) != len(labels):
            raise ConfigurationError(f"--labels {labels}: labels must differ from each other", field="--labels")
        return list(labels)
    scenarios = scenarios if scenarios is not None else [None] * len(paths)
    names = [_run_name(p, s) for p, s in zip(paths, scenarios)]
    out = list(names)
    for name in set(names):
        group = [i for i, n in enumerate(names) if n == name]
        if len(group) == 1:
            continue
        parts = [paths[i].parts for i in group]
        tails = None
        for k in range(1, max(len(p) for p in parts) + 1):
            candidate = [shown(Path(*p[-k:])) for p in parts]
            if len(set(candidate)) == len(candidate):
                tails = candidate
                break
        for j, i in enumerate(group):
            out[i] = f"{name} ({tails[j]})" if tails is not None else f"{name} #{j + 1}"
    if len(set(out)) != len(out):          # a run named like another's label with its path: number them all
        out = [f"{label} #{i + 1}" for i, label in enumerate(out)]
    return out


def output_folder(out: Path) -> Path:
    """The figures' folder, created, or one line saying why it cannot be (a file of that name, no permission)."""
    from auvtrack.cli.run import shown
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.files import output_folder as make

    try:
        return make(out, "--out")
    except ConfigurationError as exc:      # the message names the folder: printable, whatever its bytes
        raise ConfigurationError(shown(str(exc)), field=exc.field) from None


def _set_problems(path: Path, run_id: str | None) -> list[str]:
    """Why the files beside the results file ``path`` are not one complete set with it (none: they are).

    Only a file that belongs to a run's set is checked: one with a ``run_id`` (``auvtrack run``
    wrote it), or one that the folder's run.json names.
    """
    import json

    from auvtrack.cli.run import MANIFEST, read_manifest

    folder = path.parent
    manifest = read_manifest(folder)
    listed = manifest is not None and path.name in manifest.get("files", [])
    if run_id is None and not listed:
        return []
    problems = []
    metrics_file = folder / "metrics.json"
    if manifest is None:
        if metrics_file.is_file():
            problems.append(f"the folder has metrics.json but no {MANIFEST}: the run that wrote them did not finish, "
                            "or the files are of different runs")
    elif "unreadable" in manifest:
        problems.append(f"its {MANIFEST} cannot be read ({manifest['unreadable']})")
    elif manifest["run_id"] != run_id:
        problems.append(f"{MANIFEST} there is of run {manifest['run_id']}, the file "
                        + (f"of run {run_id}" if run_id is not None else "has no run id"))
    elif not listed:
        problems.append(f"{MANIFEST} there does not list it")
    if run_id is not None and metrics_file.is_file():
        try:
            other = json.loads(metrics_file.read_text(encoding="utf-8")).get("run_id")
        except (OSError, ValueError, AttributeError):
            other = "unreadable"
        if other != run_id:
            whose = "unreadable" if other == "unreadable" else (f"of run {other}" if other else "of a run without an id")
            problems.append(f"metrics.json there is {whose}")
    return problems


def _warn_if_not_one_set(path: Path, run_id: str | None, command: str) -> None:
    """One warning line on stderr when the files beside ``path`` are not one run's set with it."""
    import sys

    from auvtrack.cli.run import shown

    problems = _set_problems(path, run_id)
    if problems:
        print(f"auvtrack {command}: warning: results file {shown(path)!r} and the files beside it are not one run's "
              f"set: {'; '.join(problems)}", file=sys.stderr)


def _lost_bound(attributes: dict) -> float:
    """The bound on the position error a run was judged by (its file's), else the default."""
    from auvtrack.sim.engine import LOST_POSITION_M

    bound = attributes.get("lost_position_m")
    return LOST_POSITION_M if bound is None else bound


def run_plot(args: argparse.Namespace) -> int:
    """``auvtrack plot``: the six figures of one saved run; prints the files and the metrics."""
    from auvtrack.cli.run import shown, write_run_figures
    from auvtrack.io.path_results import is_path_result
    from auvtrack.io.results import compare_metrics, load_metadata, load_result, scenario_waypoints

    path: Path = args.results
    if is_path_result(path):
        return _plot_path_following(args, path)
    result = load_result(path)
    meta = load_metadata(path)
    waypoints = scenario_waypoints(meta.get("scenario"), source=f"scenario of {str(path)!r}")
    out: Path = args.out if args.out is not None else path.parent / f"{path.stem}_figures"
    output_folder(out)
    name = shown(path.stem)
    _warn_if_not_one_set(path, meta.get("run_id"), getattr(args, "command", None) or "plot")
    written = write_run_figures(out, result, waypoints, name)

    print(f"{shown(path)}: plant {result.plant}, T = {result.T:g} s, {result.steps} steps, {result.message}")
    print(f"wrote {len(written)} figures to {shown(out)}:")
    for f in written:
        print(f"  {f.name}")
    if waypoints.shape[0] == 0:
        print("  (path.png: the file has no scenario way-points; reference and vehicle only)")
    print(compare_metrics({name: result}, _lost_bound(meta)))
    return 0


def run_view(args: argparse.Namespace) -> int:
    """``auvtrack view``: one saved run as a self-contained interactive HTML page."""
    from auvtrack.cli.run import shown
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.files import write_text
    from auvtrack.io.path_results import is_path_result
    from auvtrack.io.results import load_metadata, load_result, scenario_waypoints
    from auvtrack.plots.view import view_html

    path: Path = args.results
    if is_path_result(path):
        raise ConfigurationError(f"{shown(path)}: a path-following run (a torpedo AUV's LOS law); allowed: a "
                                 "tracking run (auvtrack plot draws path-following runs)", field="results")
    out: Path = args.out if args.out is not None else path.with_suffix(".html")
    if out.suffix.lower() not in (".html", ".htm"):
        raise ConfigurationError(f"--out {shown(out)}: allowed: a file name ending in .html", field="out")
    if out.is_dir():
        raise ConfigurationError(f"--out {shown(out)} is a folder; allowed: an HTML file name", field="out")
    if not out.parent.is_dir():
        raise ConfigurationError(f"--out {shown(out)}: the folder {shown(out.parent)} does not exist", field="out")
    result = load_result(path)
    meta = load_metadata(path)
    waypoints = scenario_waypoints(meta.get("scenario"), source=f"scenario of {str(path)!r}")
    scenario = meta.get("scenario") or {}
    title = str(scenario.get("name") or path.stem) if isinstance(scenario, dict) else path.stem
    try:
        html = view_html(result, waypoints, title=title)
    except ValueError as exc:
        raise ConfigurationError(f"{shown(path)}: {exc}", field="results") from None
    write_text(out, html)
    print(f"wrote {shown(out)} ({len(html) / 1e6:.1f} MB, {result.steps} steps, {result.message})")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """``auvtrack compare``: the metrics table of several runs; overlay figures with ``--out``."""
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.results import compare_metrics, load_metadata, load_result, same_mission

    paths: list[Path] = list(args.results)
    if len(paths) < 2:
        raise ConfigurationError(f"compare needs two or more results files, got {len(paths)}: "
                                 f"{[str(p) for p in paths]}", field="results")
    from auvtrack.io.path_results import is_path_result
    kinds = [is_path_result(p) for p in paths]
    if any(kinds):
        return _compare_path_following(args, paths, kinds)
    from auvtrack.cli.run import shown

    loaded = [load_result(p) for p in paths]
    metas = [load_metadata(p) for p in paths]
    scenarios = [meta.get("scenario") if args.labels is None else None for meta in metas]
    labels = _labels(paths, args.labels, scenarios)
    runs = dict(zip(labels, loaded))
    command = getattr(args, "command", None) or "compare"
    for p, meta in zip(paths, metas):
        _warn_if_not_one_set(p, meta.get("run_id"), command)
    for label, p in zip(labels, paths):
        res = runs[label]
        print(f"{label}: {shown(p)} (plant {res.plant}, T = {res.T:g} s, {res.message})")
    first = loaded[0]
    differ = [label for label, r in runs.items() if not same_mission(r, first)]
    if differ:
        print(f"note: {', '.join(differ)} {'follows' if len(differ) == 1 else 'follow'} a different mission from "
              f"{labels[0]} (their references differ): the errors are each run's own, and the overlay figures "
              "draw each run's own reference")
    print(compare_metrics(runs, {label: _lost_bound(meta) for label, meta in zip(labels, metas)}))
    if args.out is not None:
        from auvtrack.plots import figures as F

        if len(runs) > len(F.COLORS):
            raise ConfigurationError(f"--out: overlay figures take at most {len(F.COLORS)} runs, got {len(runs)}; "
                                     "compare fewer files or leave out --out", field="--out")
        out: Path = args.out
        output_folder(out)
        pairs = list(runs.items())
        written = []
        for quantity, title in QUANTITY_TITLES.items():
            fig = F.plot_quantity(quantity, pairs, f"{' vs '.join(labels)}: {title}")
            written.append(F.save(fig, out / f"compare_{quantity}.png"))
        print(f"wrote {len(written)} figures to {shown(out)}: {', '.join(f.name for f in written)}")
    return 0


def _path_metrics_table(runs: dict) -> str:
    """The path-following metrics of several runs, one row each."""
    rows = ["run                              law        done  cross-track max/RMS [m]  vertical max/RMS [m]  "
            "speed RMS [m/s]  fins at limit"]
    for label, r in runs.items():
        m = r.metrics()
        fins = ", ".join(f"{k} {100 * f['at_limit_fraction']:.1f} %" for k, f in m["fins"].items())
        if m["failed"]:
            rows.append(f"{label[:32]:<32} {m['law']:<10} {'no':<5} {'failed':>10}   {'':<8}  {'failed':>8}   {'':<7}  "
                        f"{'failed':>15}  {fins}  ({m['message']})")
            continue
        rows.append(f"{label[:32]:<32} {m['law']:<10} {'yes':<5} "
                    f"{m['max_cross_track_m']:10.3f} / {m['rms_cross_track_m']:<8.3f}  "
                    f"{m['max_vertical_track_m']:8.3f} / {m['rms_vertical_track_m']:<7.3f}  "
                    f"{m['rms_speed_error_m_s']:15.3f}  {fins}")
    return "\n".join(rows)


def _plot_path_following(args, path: Path) -> int:
    """``auvtrack plot`` of a path-following results file: path, tracking and actuator figures."""
    from auvtrack.cli.run import shown
    from auvtrack.io.path_results import load_path_result
    from auvtrack.io.results import load_metadata, scenario_waypoints
    from auvtrack.plots.path_following import write_path_figures

    result = load_path_result(path)
    meta = load_metadata(path)
    waypoints = scenario_waypoints(meta.get("scenario"), source=f"scenario of {str(path)!r}")
    out: Path = args.out if args.out is not None else path.parent / f"{path.stem}_figures"
    output_folder(out)
    _warn_if_not_one_set(path, meta.get("run_id"), getattr(args, "command", None) or "plot")
    name = shown(path.stem)
    written = write_path_figures(out, [result], waypoints, name)
    print(f"{shown(path)}: path-following law {result.law}, T = {result.T:g} s, {result.steps} steps, {result.message}")
    print(f"wrote {len(written)} figures to {shown(out)}: {', '.join(f.name for f in written)}")
    print(_path_metrics_table({name: result}))
    return 0


def _compare_path_following(args, paths: list, kinds: list) -> int:
    """``auvtrack compare`` of path-following results files: metrics side by side, overlay figures with --out."""
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.path_results import load_path_result
    from auvtrack.io.results import load_metadata, scenario_waypoints

    if not all(kinds):
        mixed = [str(p) for p, k in zip(paths, kinds) if not k]
        raise ConfigurationError(f"compare: {', '.join(mixed)} {'is' if len(mixed) == 1 else 'are'} not path-following "
                                 "results; allowed: all files of one kind (path following, or trajectory tracking)",
                                 field="results")
    from auvtrack.cli.run import shown

    loaded = [load_path_result(p) for p in paths]
    metas = [load_metadata(p) for p in paths]
    labels = _labels(paths, args.labels, [meta.get("scenario") if args.labels is None else None for meta in metas])
    for p, meta in zip(paths, metas):
        _warn_if_not_one_set(p, meta.get("run_id"), getattr(args, "command", None) or "compare")
    runs = dict(zip(labels, loaded))
    print(_path_metrics_table(runs))
    if args.out is not None:
        from auvtrack.plots.path_following import write_path_figures
        out: Path = args.out
        output_folder(out)
        waypoints = scenario_waypoints(load_metadata(paths[0]).get("scenario"), source=f"scenario of {str(paths[0])!r}")
        written = write_path_figures(out, loaded, waypoints, " vs ".join(labels))
        print(f"wrote {len(written)} figures to {shown(out)}: {', '.join(f.name for f in written)}")
    return 0
