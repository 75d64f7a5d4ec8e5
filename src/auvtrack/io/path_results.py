"""Results of a path-following run: one self-describing NetCDF file and a CSV with named columns.

:func:`save_path_result` writes every time series of a
:class:`~auvtrack.sim.path_following.PathFollowingResult` with its unit (the state, the
actuators' commands and states, the guidance figures the law logged, the path), the
metrics and the scenario as attributes; :func:`save_path_csv` the same series as
columns named with their unit.  Both are written atomically
(:func:`~auvtrack.io.files.atomic_write`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from auvtrack.control.pathlaws import LOG_NAMES
from auvtrack.io.files import _json_safe, atomic_write
from auvtrack.io.results import _encoding
from auvtrack.optional import require

__all__ = ["path_dataset", "save_path_result", "save_path_csv", "load_path_result", "is_path_result",
           "PATH_RUN_FILES", "PATH_KIND"]

#: the ``kind`` attribute of a path-following results file
PATH_KIND = "path following"

#: what ``auvtrack run`` writes for a path-following scenario, besides the figures
PATH_RUN_FILES = ("result.nc", "result.csv", "metrics.json")

_STATE = ("x", "y", "z", "phi", "theta", "psi")
_VEL = ("u", "v", "w", "p", "q", "r")
_UNITS_LOG = {"_m": "m", "_rad": "rad", "_m_s": "m/s"}


def _actuator_unit(name: str) -> str:
    return "rpm" if name == "propeller" else "rad"


def _log_unit(name: str) -> str:
    for suffix, unit in _UNITS_LOG.items():
        if name.endswith(suffix):
            return unit
    return "m/s^2" if name == "d_hat_surge" else ("rad/s^2" if name.startswith("d_hat") else "1")


def path_dataset(result, scenario: dict | None = None, *, run_id: str | None = None):
    """The run as an :class:`xarray.Dataset` (dimensions sample, step, actuator, path_point).

    ``run_id``: the id of the run's set of files (``auvtrack run``), stored as the attribute ``run_id``.
    """
    from auvtrack.io.results import _run_attributes

    xr = require("xarray", "netcdf", "NetCDF results")
    n = result.steps
    dv = {
        "eta": (("sample", "dof"), result.eta, {"long_name": "pose (x, y, z, phi, theta, psi), NED", "units": "m, rad"}),
        "nu": (("sample", "dof"), result.nu, {"long_name": "body velocity (u, v, w, p, q, r)", "units": "m/s, rad/s"}),
        "tau": (("step", "dof"), result.tau, {"long_name": "generalized force of the fins and propeller", "units": "N, N m"}),
        "command": (("step", "actuator"), result.commands, {"long_name": "actuator command", "units": "rad (fins), rpm"}),
        "actuator": (("step", "actuator"), result.actuators,
                     {"long_name": "interval-mean actuator state", "units": "rad (fins), rpm"}),
        "path": (("path_point", "axis"), result.path.p, {"long_name": "guidance path by arc length, NED", "units": "m"}),
        "path_s": (("path_point",), result.path.s, {"long_name": "arc length of the path", "units": "m"}),
        "path_pi_h": (("path_point",), result.path.pi_h, {"long_name": "azimuth of the path's tangent", "units": "rad"}),
        "path_pi_v": (("path_point",), result.path.pi_v, {"long_name": "elevation of the path's tangent", "units": "rad"}),
        "path_speed": (("path_point",), result.path.speed, {"long_name": "the profile's speed", "units": "m/s"}),
        "path_dpi_h": (("path_point",), result.path.dpi_h, {"long_name": "d pi_h / ds", "units": "rad/m"}),
        "path_dpi_v": (("path_point",), result.path.dpi_v, {"long_name": "d pi_v / ds", "units": "rad/m"}),
        "limit": (("actuator",), result.limits, {"long_name": "actuator limit", "units": "rad (fins), rpm"}),
    }
    for i, name in enumerate(LOG_NAMES):
        dv[name] = (("step",), result.log[:n, i], {"long_name": f"guidance log: {name}", "units": _log_unit(name)})
    coords = {"t": (("sample",), result.t, {"units": "s"}), "dof_name": (("dof",), np.array(_STATE, dtype=object)),
              "actuator_name": (("actuator",), np.array(result.names, dtype=object))}
    attrs = {"kind": PATH_KIND, "law": result.law, "T": result.T, "message": result.message,
             "plant": str(result.settings.get("plant", "")), "steps": result.steps, "diverged": int(result.diverged),
             "completed": int(result.completed),
             "first_leg_s": result.first_leg_s,
             "metrics": json.dumps(_json_safe({**({"run_id": run_id} if run_id is not None else {}), **result.metrics()})),
             "settings": json.dumps(_json_safe(result.settings))}
    if scenario is not None:
        attrs["scenario"] = json.dumps(_json_safe(scenario))
    attrs.update(_run_attributes(run_id, None))
    return xr.Dataset(dv, coords=coords, attrs=attrs)


def save_path_result(result, path: str | Path, scenario: dict | None = None, *, run_id: str | None = None) -> Path:
    """Write the run as a NetCDF-4 file, atomically (a failed write leaves nothing behind); ``run_id``: see
    :func:`path_dataset`."""
    ds = path_dataset(result, scenario, run_id=run_id)
    encoding = _encoding(ds)
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding))


def save_path_csv(result, path: str | Path) -> Path:
    """Write the time series as CSV, one row per step, columns named with their units."""
    n = result.steps
    cols = [("t_s", result.t[:n])]
    cols += [(f"{s}_{'m' if i < 3 else 'rad'}", result.eta[:n, i]) for i, s in enumerate(_STATE)]
    cols += [(f"{s}_{'m_s' if i < 3 else 'rad_s'}", result.nu[:n, i]) for i, s in enumerate(_VEL)]
    for j, name in enumerate(result.names):
        unit = _actuator_unit(name)
        cols += [(f"{name}_command_{unit}", result.commands[:n, j]), (f"{name}_{unit}", result.actuators[:n, j])]
    cols += [(name, result.log[:n, i]) for i, name in enumerate(LOG_NAMES)]
    header = ",".join(c for c, _ in cols)
    data = np.column_stack([v for _, v in cols]) if n else np.zeros((0, len(cols)))

    def write(tmp: Path) -> None:
        np.savetxt(tmp, data, delimiter=",", header=header, comments="", fmt="%.10g")
    return atomic_write(path, write)


def is_path_result(path: str | Path) -> bool:
    """Whether ``path`` is a path-following results file (its ``kind`` attribute)."""
    from auvtrack.io.results import _open

    return _open(Path(path)).attrs.get("kind") == PATH_KIND


def load_path_result(path: str | Path):
    """A :class:`~auvtrack.sim.path_following.PathFollowingResult` read back from :func:`save_path_result`'s file.

    Raises
    ------
    ResultsFileError
        For a file that is not a path-following results file, naming what is missing.
    """
    from auvtrack.io.results import (
        ResultsFileError,
        _attr_json,
        _attr_number,
        _attr_text,
        _flag,
        _missing,
        _open,
        _values,
    )
    from auvtrack.planning.guidance import GuidancePath
    from auvtrack.sim.path_following import PathFollowingResult

    source = f"results file {str(path)!r}"
    ds = _open(Path(path))
    if ds.attrs.get("kind") != PATH_KIND:
        raise ResultsFileError(f"{source} is not a path-following results file (kind = {ds.attrs.get('kind')!r})")
    _missing(ds, ["eta", "nu", "tau", "command", "actuator", "path", "path_s", "path_pi_h", "path_pi_v", "path_speed",
                  "path_dpi_h", "path_dpi_v", "limit", *LOG_NAMES], source)
    v = lambda name: _values(ds, name, source)  # noqa: E731
    path_ = GuidancePath(v("path"), v("path_pi_h"), v("path_pi_v"), v("path_speed"), v("path_s"), v("path_dpi_h"),
                         v("path_dpi_v"))
    log = np.column_stack([v(name) for name in LOG_NAMES])
    for name in ("law", "first_leg_s", "T", "steps", "diverged", "completed", "message", "settings"):
        if name not in ds.attrs:
            raise ResultsFileError(f"{source} is not a complete path-following results file: missing the global "
                                   f"attribute {name!r}")
    if "t" not in ds.variables or "actuator_name" not in ds.variables:
        raise ResultsFileError(f"{source} is not a complete path-following results file: missing the variable "
                               f"{'t' if 't' not in ds.variables else 'actuator_name'!r}")
    settings = _attr_json(ds, "settings", source)
    if not isinstance(settings, dict):
        raise ResultsFileError(f"{source}: global attribute 'settings' must be a JSON object, got "
                               f"{type(settings).__name__}")
    return PathFollowingResult(
        _attr_text(ds, "law", source, "the name of a path-following law"), v("t"), v("eta"), v("nu"), v("tau"),
        v("command"), v("actuator"), log, path_, [str(x) for x in ds["actuator_name"].values], v("limit"),
        _attr_number(ds, "first_leg_s", source, "the end of the first leg [s], a number"),
        _attr_number(ds, "T", source, "the sampling time [s], a number > 0"),
        _attr_number(ds, "steps", source, "the number of steps, an integer", integer=True),
        _flag(ds, "diverged", source), _flag(ds, "completed", source),
        _attr_text(ds, "message", source, "the run's status message"), 0.0, [], settings)
