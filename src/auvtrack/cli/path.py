"""``auvtrack path``: plan the 3D quintic path through a way-point file (paper §III-B).

Usage::

    auvtrack path WAYPOINTS.csv --out PATH.csv [--samples-per-segment N] [--plot PATH.png]
                  [--parameterisation {uniform,centripetal,chord}]

``WAYPOINTS.csv`` has a header row with the columns ``x``, ``y``, ``z`` [m]
(NED, z down) and optionally ``u`` (the surge speed [m/s] wanted at each
way-point: checked to be finite and >= 0, not used by the geometry); further
columns are ignored.  The path starts and ends at rest, way-point k at Θ = k.
``PATH.csv`` gets the columns ``theta,x,y,z,dx,dy,dz`` (derivatives with
respect to Θ), ``N`` samples per segment, every way-point among them.  Each
output file is written to a temporary file in its directory and then
renamed, so no half-written file is ever left behind.  A path that strays from the
way-points' polyline by more than the shortest leg around it is written with a warning
naming the way-points (legs of very different lengths; ``--parameterisation centripetal``
strays less).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvtrack.errors import ConfigurationError, PlanningError, PlanningWarning
from auvtrack.io.files import atomic_write
from auvtrack.planning.online import DEFAULT_PARAMETERISATION, PARAMETERISATIONS, plan_path, polyline_excursion
from auvtrack.planning.path import PathSamples, QuinticPath

__all__ = ["add_parser", "run", "read_waypoints_csv", "format_path_csv", "render_path_plot"]

_REQUIRED_COLUMNS = ("x", "y", "z")
_SPEED_COLUMN = "u"
_OUTPUT_COLUMNS = ("theta", "x", "y", "z", "dx", "dy", "dz")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``path`` command on an argparse sub-parser collection.

    Parameters
    ----------
    subparsers
        The object returned by ``ArgumentParser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The ``path`` parser; its default ``func`` is :func:`run`.
    """
    parser = subparsers.add_parser(
        "path",
        help="plan the quintic 3D path through a way-point CSV file",
        description=(
            "Plan the C2 piecewise-quintic path through the way-points (x, y, z [m], NED) of a CSV "
            "file with the online sliding-window planner (paper Sec. III-B), starting and ending at "
            "rest, and write it sampled in the path variable theta (way-point k at theta = k)."
        ),
    )
    parser.add_argument("waypoints", type=Path, metavar="WAYPOINTS.csv", help="way-point file: header x,y,z[,u]")
    parser.add_argument(
        "--out", type=Path, required=True, metavar="PATH.csv", help="output: theta,x,y,z,dx,dy,dz (d/dtheta)"
    )
    parser.add_argument(
        "--samples-per-segment",
        type=_positive_int,
        default=20,
        metavar="N",
        help="samples per path segment, >= 1 (default: 20)",
    )
    parser.add_argument("--plot", type=Path, default=None, metavar="PATH.png", help="also draw a 3D plot")
    parser.add_argument(
        "--parameterisation",
        choices=tuple(PARAMETERISATIONS),
        default=DEFAULT_PARAMETERISATION,
        help="node spacing of the planner's windows: uniform (the paper's theta = k, default), centripetal "
        "(chord length^0.5: strays less on legs of uneven length) or chord",
    )
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``auvtrack path`` with parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        ``waypoints``, ``out``, ``samples_per_segment`` and ``plot`` as
        defined by :func:`add_parser`.

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    PlanningError
        If the way-point file cannot be read or is malformed (the message
        names the line and column), or no path can be built.
    ConfigurationError
        If ``--samples-per-segment`` is not >= 1, the plot format is not
        supported, or an output file cannot be written.
    """
    n_samples = args.samples_per_segment
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ConfigurationError(f"--samples-per-segment must be an integer >= 1, got {n_samples!r}",
                                 field="--samples-per-segment")
    points, _speeds = read_waypoints_csv(args.waypoints)
    path = plan_path(points, parameterisation=getattr(args, "parameterisation", DEFAULT_PARAMETERISATION))
    strays = polyline_excursion(path)
    if strays is not None:
        warnings.warn(strays, PlanningWarning, stacklevel=1)
    samples = path.sample(n_samples)
    # Produce every output in memory first, then write each atomically.
    outputs: list[tuple[Path, bytes, str]] = [
        (Path(args.out), format_path_csv(samples).encode("utf-8"), "--out")
    ]
    if args.plot is not None:
        outputs.append((Path(args.plot), render_path_plot(path, samples, Path(args.plot)), "--plot"))
    for target, _, flag in outputs:  # every folder checked before anything is written
        if not target.parent.is_dir():
            raise ConfigurationError(f"{flag} {str(target)!r}: the folder {str(target.parent)!r} does not exist",
                                     field=flag)
    for target, data, flag in outputs:
        try:
            atomic_write(target, lambda tmp, data=data: tmp.write_bytes(data))
        except OSError as exc:
            raise ConfigurationError(f"{flag} {str(target)!r}: cannot write: {exc.strerror}", field=flag) from None
    print(
        f"wrote {samples.theta.size} samples of a {path.n_segments}-segment path through "
        f"{points.shape[0]} way-points to {args.out}"
    )
    return 0


def read_waypoints_csv(path: Path | str) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Read a way-point CSV file.

    Parameters
    ----------
    path : path-like
        CSV file with a header row naming the columns ``x``, ``y``, ``z``
        [m] and optionally ``u`` [m/s] (names are case-insensitive; other
        columns are ignored; blank lines are skipped).

    Returns
    -------
    points : ndarray, shape (n, 3)
        Way-points (x, y, z) [m].
    speeds : ndarray, shape (n,) or None
        The ``u`` column [m/s], if present.

    Raises
    ------
    PlanningError
        If the file cannot be read, a column is missing, a cell is not a
        finite number (or ``u`` < 0), or there are fewer than 2 way-points.
        The message names the file line and the column.
    """
    name = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise PlanningError(f"{name}: cannot read way-point file: {exc}", field="waypoints") from None
    numbered = [(line, row) for line, row in enumerate(rows, start=1) if any(cell.strip() for cell in row)]
    if not numbered:
        raise PlanningError(f"{name}: empty file, expected a header row with columns x,y,z", field="waypoints")
    header_line, header = numbered[0]
    columns = [cell.strip().lower() for cell in header]
    wanted = list(_REQUIRED_COLUMNS) + ([_SPEED_COLUMN] if _SPEED_COLUMN in columns else [])
    for col in wanted:
        if col not in columns:
            raise PlanningError(f"{name}: line {header_line}: missing column {col!r} (header is {header!r})", field=col)
        if columns.count(col) > 1:
            raise PlanningError(f"{name}: line {header_line}: column {col!r} appears more than once", field=col)
    index = {col: columns.index(col) for col in wanted}
    data = np.empty((len(numbered) - 1, len(wanted)))
    for k, (line, row) in enumerate(numbered[1:]):
        if len(row) > len(header):
            raise PlanningError(f"{name}: line {line} (way-point {k}): {len(row)} fields, but the header has "
                                f"{len(header)} columns {header!r}", field=f"waypoints[{k}]")
        for c, col in enumerate(wanted):
            j = index[col]
            if j >= len(row):
                raise PlanningError(f"{name}: line {line} (way-point {k}): no value in column {col!r}",
                                    field=f"waypoints[{k}]")
            cell = row[j].strip()
            try:
                value = float(cell)
            except ValueError:
                raise PlanningError(
                    f"{name}: line {line} (way-point {k}), column {col!r}: {cell!r} is not a number",
                    field=f"waypoints[{k}]"
                ) from None
            if not math.isfinite(value):
                raise PlanningError(f"{name}: line {line} (way-point {k}), column {col!r}: {cell!r} is not finite",
                                    field=f"waypoints[{k}]")
            if col == _SPEED_COLUMN and value < 0.0:
                raise PlanningError(
                    f"{name}: line {line} (way-point {k}), column 'u': speed must be >= 0 m/s, got {cell!r}",
                    field=f"waypoints[{k}]"
                )
            data[k, c] = value
    if data.shape[0] < 2:
        raise PlanningError(f"{name}: {data.shape[0]} way-point rows, a path needs at least 2", field="waypoints")
    speeds = data[:, 3].copy() if _SPEED_COLUMN in index else None
    return np.ascontiguousarray(data[:, :3]), speeds


def format_path_csv(samples: PathSamples) -> str:
    """Text of ``PATH.csv``: header ``theta,x,y,z,dx,dy,dz`` and one row per sample.

    Numbers are written in Python's shortest round-trip form.
    """
    table = np.column_stack([samples.theta, samples.position, samples.first])
    out = io.StringIO()
    out.write(",".join(_OUTPUT_COLUMNS) + "\n")
    for row in table.tolist():
        out.write(",".join(map(repr, row)) + "\n")
    return out.getvalue()


def render_path_plot(path: QuinticPath, samples: PathSamples, target: Path) -> bytes:
    """3D plot of the path and its way-points, as the bytes of an image file.

    The image format follows the suffix of ``target`` (PNG, SVG, PDF, …).
    Axes x [m], y [m], z [m]; z points down (NED), so the z axis is
    inverted.

    Raises
    ------
    ConfigurationError
        If the suffix of ``target`` names no format matplotlib can write.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    canvas = FigureCanvasAgg(fig)
    fmt = target.suffix.lstrip(".").lower() or "png"
    if fmt not in canvas.get_supported_filetypes():
        supported = ", ".join(sorted(canvas.get_supported_filetypes()))
        raise ConfigurationError(f"--plot {str(target)!r}: unsupported image format {fmt!r} (use one of {supported})",
                                 field="--plot")
    ax = fig.add_subplot(projection="3d")
    p = samples.position
    w = path.waypoints
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", label="path p(Θ)")
    ax.scatter(w[:, 0], w[:, 1], w[:, 2], color="tab:red", depthshade=False, label="way-points")
    for k, (x, y, z) in enumerate(w.tolist()):
        ax.text(x, y, z, f" {k}", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.invert_zaxis()
    ax.set_title(f"Quintic path through {w.shape[0]} way-points (z down)")
    ax.legend(loc="upper left")
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=120)
    return buffer.getvalue()


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value
