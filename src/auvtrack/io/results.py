"""Saved simulation results: NetCDF (CF-1.10) and CSV files of a :class:`SimulationResult`.

A run is written once and read back bit for bit, so that figures and reports
can be made later, or elsewhere, from the file alone.  This is the "results"
stage of the data flow (plant -> results -> plots and reports): it reads
nothing upstream except the result it is given.

File layout (NetCDF-4 through ``h5netcdf``, results format 2)
-------------------------------------------------------------
Every variable has one unit (a ``units`` attribute, a UDUNITS string) and a
``long_name``, so that CF tools read the file without help.  The file follows
the CF conventions 1.10 (global attribute ``Conventions``).

Dimensions and coordinates

``t`` (steps + 1)
    The sampling instants t_k = t_0 + k T [s] of the states eta, nu and of the
    reference eta_d and its derivatives: coordinate variable ``t``, time since
    the start of the run.  A run has no calendar date, so ``t`` is an elapsed
    time in plain seconds, without a reference epoch; a CF time coordinate
    (standard name ``time``) needs such an epoch, so ``t`` has no standard name.
``step`` (steps)
    The sampling intervals [t_k, t_k+1).  tau(k), d(k) and d_hat(k) are held
    over interval k (zero-order hold), so they have one value less than the
    states; they are stored on their own axis, not padded, so that nothing is
    invented and the round trip is exact.  The coordinate ``step`` holds t_k [s],
    ``step_bounds`` (step, nv = 2) holds [t_k, t_k+1] (CF cell bounds).
``dof`` (6)
    The degree of freedom of the gains ``K_P`` [s-2] and ``K_D`` [s-1]; the
    auxiliary coordinate ``dof_label`` names them x, y, z, phi, theta, psi.

Data variables: one per component of each 6-vector of the paper, named
``<vector>_<component>`` (the component names of the CSV columns):

| vectors        | axis   | components                   | units             |
| -------------- | ------ | ---------------------------- | ----------------- |
| eta, eta_d     | t      | x, y, z / phi, theta, psi    | m / rad           |
| nu             | t      | u, v, w / p, q, r            | m s-1 / rad s-1   |
| eta_d_dot      | t      | x, y, z / phi, theta, psi    | m s-1 / rad s-1   |
| eta_d_ddot     | t      | x, y, z / phi, theta, psi    | m s-2 / rad s-2   |
| tau, d, d_hat  | step   | X, Y, Z / K, M, N            | N / N m           |

so ``eta_x`` [m] ... ``eta_psi`` [rad], ``nu_u`` [m s-1], ``eta_d_dot_theta``
[rad s-1], ``tau_X`` [N], ``d_hat_N`` [N m], 48 variables in all.  Positions
are in the earth-fixed NED frame (x north, y east, z down), nu, tau, d and
d_hat in the body frame, the reference derivatives in the earth frame.
Only the vehicle's attitude has CF standard names: ``eta_phi``
``platform_roll_starboard_down``, ``eta_theta`` ``platform_pitch_fore_up`` and
``eta_psi`` ``platform_orientation`` (clockwise from north), which match the
signs of the SNAME Euler angles.  CF has no standard name for the NED
position relative to an arbitrary origin, for body-frame velocities and
forces, or for a reference trajectory, so those variables have none.

Values are written without ``_FillValue`` and read without masking or
decoding, so NaN and inf of a diverged run come back where they were.

Global attributes: ``Conventions`` (CF-1.10), ``title``, ``history``,
``source``, ``references``, ``comment``, ``auvtrack_version``,
``auvtrack_results_format`` (2), ``T`` [s], ``plant``, ``steps``,
A run with navigation in the loop adds the estimate the controller flew on, ``eta_hat_*`` and
``nu_hat_*`` (on t, like eta and nu), ``nav_std`` (t, error_state), the std of the filter's
error state, and ``nis`` (t, sensor), each sensor's normalized innovation squared
(:data:`NAV_ERROR_STATE`, :data:`NAV_SENSORS`).

A vehicle with thrusters adds the dimension ``thruster`` with the coordinate
``thruster_name`` and the variables ``thrust`` (step, thruster) [N], each
thruster's mean thrust over the interval, and ``pwm`` (step, thruster) [us], its
commanded pulse width; tau is then the generalized force they produced.

``diverged`` (0/1), ``message``, ``wall_seconds``, ``settings`` (JSON),
``observer`` (JSON, or ``"none"``) and, if given, ``scenario`` (JSON), ``run_id`` (the run's id,
which ``auvtrack run`` also writes into metrics.json and its manifest run.json) and
``lost_position_m`` [m] (the bound on the position error the run was judged by; ``auvtrack plot``
and ``compare`` judge it by the same) and, after a start hold, ``start_hold`` (JSON: the hold's
figures, :attr:`~auvtrack.sim.engine.SimulationResult.hold`; the variables hold the mission).  A number attribute that is not a number, or a text
attribute that is not a text, is refused with one line naming it.  JSON is
written as Python's :mod:`json` writes it: non-finite numbers (tau_max = inf)
appear as ``Infinity``/``NaN``.  The observer JSON holds order, last_row,
model, T, the eigenvalues (real and imaginary parts) and the placed matrices,
so :func:`load_result` rebuilds the
:class:`~auvtrack.control.observers.geso.GESODesign` exactly and plots show the GESO estimate.

Results format 1 (read, no longer written)
    Dimensions ``time``, ``step`` and ``dof``; each 6-vector one variable
    (``eta`` (time, dof), ..., ``tau`` (step, dof)) with an attribute
    ``units_per_dof`` (e.g. ``"m, m, m, rad, rad, rad"``) instead of ``units``;
    the same global attributes.  :func:`load_result` reads such files to the
    same :class:`SimulationResult`.

CSV layout
----------
One header row; each column name carries its unit in brackets (``t [s]``,
``x [m]``, ``u [m/s]``, ``tau_K [N m]``, ...).  One row per sample t_k;
columns t, eta (x ... psi), nu (u ... r), eta_d (x_d ... psi_d), eta_d_dot
(x_d_dot ...), eta_d_ddot (x_d_ddot ...), tau (tau_X ... tau_N), d (d_X ...)
and d_hat (d_hat_X ...); for a vehicle with n thrusters then thrust_1 ... thrust_n
[N] and pwm_1 ... pwm_n [us], in the order of the vehicle file.  The held
quantities have no value at the last sample
(no interval starts there): those fields are empty.  Numbers are written with
the shortest repr that reads back to the same float (``nan``, ``inf`` for
non-finite values), so ``numpy.genfromtxt(path, delimiter=",", skip_header=1)``
gives the arrays back exactly.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from auvtrack import __version__
from auvtrack.control.observers.geso import GESODesign
from auvtrack.errors import AuvtrackError, ConfigurationError, format_value
from auvtrack.io.files import atomic_write
from auvtrack.optional import require
from auvtrack.sim.engine import SimulationResult

__all__ = [
    "ResultsFileError",
    "FORMAT_VERSION",
    "DOF",
    "VARIABLES",
    "CSV_COLUMNS",
    "to_dataset",
    "from_dataset",
    "save_result",
    "load_result",
    "load_metadata",
    "save_csv",
    "compare_metrics",
    "scenario_waypoints",
    "run_attributes",
    "same_mission",
]

#: version of the file layout described in the module notes (``auvtrack_results_format``)
FORMAT_VERSION = 2
#: labels of the degrees of freedom (the components of eta; ``dof_label`` of the file)
DOF = ("x", "y", "z", "phi", "theta", "psi")
NU_LABELS = ("u", "v", "w", "p", "q", "r")
FORCE_LABELS = ("X", "Y", "Z", "K", "M", "N")

_PAPER_TITLE = ("Discrete-Time AUV Tracking Controller Design Based on Disturbance Rejection "
                "and Dynamic Trajectory Planning")

_ETA_WORDS = ("position x (north), NED frame", "position y (east), NED frame", "position z (down), NED frame",
              "roll angle phi (Euler angle)", "pitch angle theta (Euler angle)", "yaw angle psi (Euler angle)")
_NU_WORDS = ("surge velocity u", "sway velocity v", "heave velocity w", "roll rate p", "pitch rate q", "yaw rate r")
_FORCE_WORDS = ("surge force X", "sway force Y", "heave force Z", "roll moment K", "pitch moment M", "yaw moment N")
_HELD = "body frame, held over [t_k, t_k+1)"

#: vector -> (row dimension, component labels, (translational, rotational) UDUNITS units, long-name pattern,
#: component words)
_VECTORS = {
    "eta": ("t", DOF, ("m", "rad"), "vehicle {}", _ETA_WORDS),
    "nu": ("t", NU_LABELS, ("m s-1", "rad s-1"), "vehicle {}, body frame", _NU_WORDS),
    "eta_d": ("t", DOF, ("m", "rad"), "reference {}", _ETA_WORDS),
    "eta_d_dot": ("t", DOF, ("m s-1", "rad s-1"), "time derivative of the reference {}", _ETA_WORDS),
    "eta_d_ddot": ("t", DOF, ("m s-2", "rad s-2"), "second time derivative of the reference {}", _ETA_WORDS),
    "tau": ("step", FORCE_LABELS, ("N", "N m"), "control input tau: {}, " + _HELD + " (eq. (30))", _FORCE_WORDS),
    "d": ("step", FORCE_LABELS, ("N", "N m"), "input disturbance d: {}, " + _HELD, _FORCE_WORDS),
    "d_hat": ("step", FORCE_LABELS, ("N", "N m"),
              "disturbance estimate d_hat: {}, " + _HELD + " (GESO M J^-1 q1_hat, d itself with feed-forward, "
              "or 0)", _FORCE_WORDS),
}
#: CF standard names (CF standard name table) of the variables that have one; SNAME signs: phi > 0
#: starboard down, theta > 0 bow up, psi clockwise from north (x)
_STANDARD_NAMES = {
    "eta_phi": "platform_roll_starboard_down",
    "eta_theta": "platform_pitch_fore_up",
    "eta_psi": "platform_orientation",
}
#: a run with navigation in the loop adds the estimate the controller flew on, component by component
_NAV_VECTORS = {
    "eta_hat": ("t", DOF, ("m", "rad"), "navigation estimate of the vehicle {}", _ETA_WORDS),
    "nu_hat": ("t", NU_LABELS, ("m s-1", "rad s-1"), "navigation estimate of the vehicle {}, body frame", _NU_WORDS),
}
#: ... and the std of the filter's error state (dimension error_state) and each sensor's NIS (dimension sensor)
NAV_ERROR_STATE = ("dp_n", "dp_e", "dp_d", "dv_n", "dv_e", "dv_d", "dtheta_x", "dtheta_y", "dtheta_z",
                   "db_a_x", "db_a_y", "db_a_z", "db_g_x", "db_g_y", "db_g_z", "dc")
NAV_SENSORS = ("ahrs", "depth", "dvl", "usbl")
_GAINS = {
    "K_P": ("s-2", "proportional gain K_P of the discrete PD law, eq. (31)"),
    "K_D": ("s-1", "derivative gain K_D of the discrete PD law, eq. (31)"),
}
_REQUIRED_ATTRS = ("T", "plant", "steps", "diverged", "message", "settings")


def _component_variables(vector: str) -> list[tuple[str, str, str, str | None]]:
    """(variable name, units, long name, standard name or None) of the six components of ``vector``."""
    _dim, labels, (lin, ang), pattern, words = {**_VECTORS, **_NAV_VECTORS}[vector]
    out = []
    for i, (label, word) in enumerate(zip(labels, words)):
        name = f"{vector}_{label}"
        out.append((name, lin if i < 3 else ang, pattern.format(word), _STANDARD_NAMES.get(name)))
    return out


#: names of the 48 component variables of format 2, vector by vector
VARIABLES = tuple(v[0] for vector in _VECTORS for v in _component_variables(vector))
_REQUIRED_VARIABLES = ("t", "step", "dof_label", *VARIABLES, *_GAINS)

# format 1: 6-vectors on a dof axis with units_per_dof (read only)
_V1_SERIES = {"eta": "time", "nu": "time", "eta_d": "time", "eta_d_dot": "time", "eta_d_ddot": "time",
              "tau": "step", "d": "step", "d_hat": "step"}
_V1_REQUIRED_VARIABLES = ("time", "step", "dof", *_V1_SERIES, *_GAINS)

#: CSV column names, in order (49 columns)
CSV_COLUMNS = (
    ("t [s]",)
    + tuple(f"{c} [{u}]" for c, u in zip(DOF, ("m",) * 3 + ("rad",) * 3))
    + tuple(f"{c} [{u}]" for c, u in zip(NU_LABELS, ("m/s",) * 3 + ("rad/s",) * 3))
    + tuple(f"{c}_d [{u}]" for c, u in zip(DOF, ("m",) * 3 + ("rad",) * 3))
    + tuple(f"{c}_d_dot [{u}]" for c, u in zip(DOF, ("m/s",) * 3 + ("rad/s",) * 3))
    + tuple(f"{c}_d_ddot [{u}]" for c, u in zip(DOF, ("m/s^2",) * 3 + ("rad/s^2",) * 3))
    + tuple(f"{p}_{c} [{u}]" for p in ("tau", "d", "d_hat")
            for c, u in zip(FORCE_LABELS, ("N",) * 3 + ("N m",) * 3))
)


class ResultsFileError(AuvtrackError, ValueError):
    """A results file is missing, is not an auvtrack NetCDF file, or lacks a required entry."""


# ---------------------------------------------------------------------------------------------
# JSON helpers
# ---------------------------------------------------------------------------------------------


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    raise TypeError(f"a value of type {type(value).__name__} ({value!r})")


def _to_json(data, what: str, field: str | None = None) -> str:
    try:
        return json.dumps(data, default=_json_default, sort_keys=False)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"{what} cannot be stored as JSON: {exc}; allowed: dicts, lists, str, numbers, bool, None, "
            "numpy arrays and scalars, paths", field=field or what) from None


def _observer_json(design: GESODesign | None) -> str:
    if design is None:
        return "none"
    eig = np.asarray(design.eigenvalues, dtype=complex)
    return _to_json({
        "order": int(design.order),
        "T": float(design.T),
        "last_row": design.last_row,
        "model": design.model,
        "eigenvalues_real": eig.real.tolist(),
        "eigenvalues_imag": eig.imag.tolist(),
        "A_s": np.asarray(design.A_s, dtype=float).tolist(),
        "B_s": np.asarray(design.B_s, dtype=float).tolist(),
        "L_s": np.asarray(design.L_s, dtype=float).tolist(),
        "L": np.asarray(design.L, dtype=float).tolist(),
        "placed_polynomial": np.asarray(design.placed_polynomial, dtype=float).tolist(),
    }, "the observer design", "result.observer")


def _observer_from_json(text: str, source: str) -> GESODesign | None:
    if text == "none":
        return None
    try:
        o = json.loads(text)
        eig = np.empty(len(o["eigenvalues_real"]), dtype=complex)
        eig.real = np.asarray(o["eigenvalues_real"], dtype=float)
        eig.imag = np.asarray(o["eigenvalues_imag"], dtype=float)
        return GESODesign(
            order=int(o["order"]), T=float(o["T"]), last_row=str(o["last_row"]), model=str(o["model"]),
            eigenvalues=eig, A_s=np.asarray(o["A_s"], dtype=float), B_s=np.asarray(o["B_s"], dtype=float),
            L_s=np.asarray(o["L_s"], dtype=float), L=np.asarray(o["L"], dtype=float),
            placed_polynomial=np.asarray(o["placed_polynomial"], dtype=float))
    except (ValueError, KeyError, TypeError) as exc:
        raise ResultsFileError(
            f"{source}: global attribute 'observer' is neither 'none' nor a valid observer description "
            f"(order, T, last_row, model, eigenvalues_real/imag, A_s, B_s, L_s, L, placed_polynomial): "
            f"{type(exc).__name__}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# NetCDF
# ---------------------------------------------------------------------------------------------


def to_dataset(result: SimulationResult, scenario: dict | None = None, *, run_id: str | None = None,
               lost_position_m: float | None = None):
    """The result as an :class:`xarray.Dataset` in the layout of the module notes (results format 2).

    Parameters
    ----------
    result : SimulationResult
        A run of :func:`~auvtrack.sim.engine.simulate` (or one read back).
    scenario : dict or None
        The scenario the run came from, stored as the JSON attribute
        ``scenario`` (way-points under the key ``"waypoints"`` are drawn by
        ``auvtrack plot``; its ``"name"`` labels the run in ``auvtrack compare``).
    run_id : str or None
        The id of the run's set of files (``auvtrack run``), stored as the attribute ``run_id``.
    lost_position_m : float or None
        The bound [m] on the position error the run was judged by, stored as the attribute
        ``lost_position_m`` (:meth:`~auvtrack.sim.engine.SimulationResult.metrics`).

    Returns
    -------
    xarray.Dataset
        Dimensions ``t`` (steps + 1), ``step`` (steps), ``dof`` (6), ``nv`` (2);
        one variable per component of each 6-vector (:data:`VARIABLES`), each
        with a single ``units``.

    Raises
    ------
    ConfigurationError
        If the arrays do not have the shapes of a :class:`SimulationResult`
        (time (n + 1,), states (n + 1, 6), held inputs (n, 6), gains (6,)),
        or the scenario holds a value that JSON cannot store.
    """
    xr = require("xarray", "netcdf", "NetCDF results")

    t = np.asarray(result.t, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ConfigurationError(f"result.t must have shape (n + 1,) with n + 1 >= 1, got {t.shape}", field="result.t")
    n = t.size - 1
    arrays = {}
    for name, (dim, *_rest) in _VECTORS.items():
        arr = np.asarray(getattr(result, name), dtype=float)
        rows = n + 1 if dim == "t" else n
        if arr.shape != (rows, 6):
            raise ConfigurationError(f"result.{name} must have shape ({rows}, 6) for {n + 1} samples, got {arr.shape}",
                                     field=f"result.{name}")
        arrays[name] = arr
    for name in _GAINS:
        arr = np.asarray(getattr(result, name), dtype=float)
        if arr.shape != (6,):
            raise ConfigurationError(f"result.{name} must have shape (6,), got {arr.shape}", field=f"result.{name}")
        arrays[name] = arr
    if int(result.steps) != n:
        raise ConfigurationError(f"result.steps = {result.steps} but result.t has {n + 1} samples (steps + 1 expected)",
                                 field="result.steps")

    data_vars = {}
    for vector, (dim, *_rest) in _VECTORS.items():
        for i, (name, units, long_name, standard_name) in enumerate(_component_variables(vector)):
            attrs = {"long_name": long_name, "units": units}
            if standard_name is not None:
                attrs["standard_name"] = standard_name
            data_vars[name] = ((dim,), arrays[vector][:, i].copy(), attrs)
    for name, (units, long_name) in _GAINS.items():
        data_vars[name] = (("dof",), arrays[name], {"long_name": long_name, "units": units})
    data_vars.update(_navigation_variables(result, n))
    # cell bounds share the metadata of their coordinate (CF 7.1): units only, the same as step's
    data_vars["step_bounds"] = (("step", "nv"), np.column_stack([t[:-1], t[1:]]), {"units": "s"})
    coords = {
        "t": ("t", t, {"long_name": "time since the start of the run, sampling instants t_k = t_0 + k T",
                       "units": "s",
                       "comment": "elapsed time: a simulated run has no calendar date, hence no reference epoch"}),
        "step": ("step", t[:-1].copy(), {"long_name": "start t_k of the sampling interval [t_k, t_k+1) over which "
                                                      "tau, d and d_hat are held", "units": "s",
                                         "bounds": "step_bounds"}),
        "dof_label": ("dof", np.array(DOF, dtype=object),
                      {"long_name": "degree of freedom of the gains K_P and K_D (components of eta)"}),
    }
    plant = str(result.plant)
    title = f"auvtrack closed-loop run: plant {plant}, T = {float(result.T):g} s"
    if scenario is not None and isinstance(scenario.get("name", None), str):
        title += f", scenario {scenario['name']}"
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "Conventions": "CF-1.10",
        "title": title,
        "history": f"{now}: written by auvtrack {__version__} (auvtrack.io.results.to_dataset)",
        "source": f"auvtrack {__version__} closed-loop simulation",
        "references": _PAPER_TITLE,
        "comment": ("one variable per component of the 6-vectors eta, nu, eta_d, eta_d_dot, eta_d_ddot (on t) and "
                    "tau, d, d_hat (on step: held over the intervals, one fewer than the samples of t)"),
        "auvtrack_version": __version__,
        "auvtrack_results_format": np.int32(FORMAT_VERSION),
        "T": float(result.T),
        "plant": plant,
        "steps": np.int64(n),
        "diverged": np.int8(1 if result.diverged else 0),
        "message": str(result.message),
        "wall_seconds": float(result.wall_seconds),
        "settings": _to_json(dict(result.settings), "result.settings"),
        "observer": _observer_json(result.observer),
    }
    hold = getattr(result, "hold", None)
    if hold:
        attrs["start_hold"] = _to_json(dict(hold), "result.hold", "result.hold")
    if scenario is not None:
        if not isinstance(scenario, dict):
            raise ConfigurationError(f"scenario must be a dict or None, got {type(scenario).__name__}", field="scenario")
        attrs["scenario"] = _to_json(scenario, "the scenario", "scenario")
    attrs.update(_run_attributes(run_id, lost_position_m))
    names = list(getattr(result, "thruster_names", []) or [])
    if names:
        for var, (units, long_name) in _THRUSTER_VARIABLES.items():
            arr = np.asarray(getattr(result, var), dtype=float)
            if arr.shape != (n, len(names)):
                raise ConfigurationError(f"result.{var} must have shape ({n}, {len(names)}) for {len(names)} thrusters, "
                                         f"got {arr.shape}", field=f"result.{var}")
            data_vars[var] = (("step", "thruster"), arr.copy(), {"long_name": long_name, "units": units})
        coords["thruster_name"] = ("thruster", np.array(names, dtype=object),
                                   {"long_name": "the thruster's name in the vehicle file"})
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _encoding(ds) -> dict:
    enc = {}
    for name, var in ds.variables.items():
        if var.dtype.kind == "f":
            e = {"_FillValue": None}
            if var.size >= 64:
                e.update(zlib=True, complevel=4, shuffle=True)
            enc[name] = e
    return enc


def save_result(result: SimulationResult, path: str | Path, scenario: dict | None = None, *,
                run_id: str | None = None, lost_position_m: float | None = None) -> Path:
    """Write a run as a NetCDF-4 file, atomically.

    The file is written to a temporary file in the target's folder and renamed
    into place (:func:`auvtrack.io.files.atomic_write`): a failed write leaves no
    file behind and an existing file as it was.

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
        Target file (conventionally ``.nc``); parent folders are created.
    scenario : dict or None
        Stored as the ``scenario`` attribute, see :func:`to_dataset`.
    run_id, lost_position_m
        Stored as attributes of those names, see :func:`to_dataset`.

    Returns
    -------
    Path
        ``path``.
    """
    ds = to_dataset(result, scenario, run_id=run_id, lost_position_m=lost_position_m)
    encoding = _encoding(ds)
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding))


def _open(path: Path):
    xr = require("xarray", "netcdf", "NetCDF results")

    if not path.exists():
        raise ResultsFileError(f"results file {str(path)!r} does not exist")
    if not path.is_file():
        raise ResultsFileError(f"results file {str(path)!r} is not a file")
    try:
        with xr.open_dataset(path, engine="h5netcdf", decode_times=False, decode_timedelta=False,
                             mask_and_scale=False, decode_coords=False, cache=False) as ds:
            return ds.load()
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ResultsFileError(
            f"results file {str(path)!r} is not a readable NetCDF-4 file ({type(exc).__name__}: {exc}); "
            "expected a file written by auvtrack.io.results.save_result") from None


def _attr_json(ds, name: str, source: str):
    text = ds.attrs[name]
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise ResultsFileError(f"{source}: global attribute {name!r} is not valid JSON: {exc}") from None


def _missing(ds, variables, source: str) -> None:
    missing = [v for v in variables if v not in ds.variables]
    missing_attrs = [a for a in _REQUIRED_ATTRS if a not in ds.attrs]
    if missing or missing_attrs:
        parts = []
        if missing:
            parts.append(f"variables {missing}")
        if missing_attrs:
            parts.append(f"global attributes {missing_attrs}")
        raise ResultsFileError(f"{source} is not an auvtrack results file: missing {' and '.join(parts)}")


def _run_attributes(run_id: str | None, lost_position_m: float | None) -> dict:
    """The attributes ``run_id`` and ``lost_position_m`` of a results file, those given."""
    from auvtrack.sim.engine import check_lost_position

    attrs = {}
    if run_id is not None:
        if not isinstance(run_id, str) or not run_id:
            raise ConfigurationError(field="run_id", value=run_id, allowed="a non-empty text")
        attrs["run_id"] = run_id
    if lost_position_m is not None:
        attrs["lost_position_m"] = check_lost_position(lost_position_m)
    return attrs


def _scalar(value):
    """An attribute as a Python scalar: a one-element array (how HDF5 may store one) as its element."""
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.reshape(()).item()
    return value.item() if isinstance(value, np.generic) else value


def _attr_number(ds, name: str, source: str, expected: str, *, integer: bool = False, default=None):
    """The global attribute ``name`` as a float (an int with ``integer``), or one line saying it is not one.

    ``default`` is returned for a missing attribute (None: it is required, and :func:`_missing`
    has checked that it is there).
    """
    if name not in ds.attrs:
        return default
    raw = ds.attrs[name]
    value = _scalar(raw)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = math.isfinite(value) and value == int(value)
    if not ok:
        raise ResultsFileError(f"{source}: global attribute {name!r} = {format_value(raw, 60)} is not "
                               f"{'an integer' if integer else 'a number'}; expected {expected}")
    return int(value) if integer else float(value)


def _attr_text(ds, name: str, source: str, expected: str) -> str:
    """The global attribute ``name`` as a text, or one line saying it is not one."""
    value = _scalar(ds.attrs[name])
    if not isinstance(value, str):
        raise ResultsFileError(f"{source}: global attribute {name!r} = {format_value(ds.attrs[name], 60)} is not "
                               f"a text; expected {expected}")
    return value


def _values(ds, name: str, source: str) -> np.ndarray:
    """The variable ``name`` as floats, or one line saying it does not hold numbers."""
    try:
        return np.asarray(ds[name].values, dtype=float)
    except (TypeError, ValueError):
        raise ResultsFileError(f"{source}: variable {name!r} does not hold numbers (its type: "
                               f"{ds[name].dtype}); expected floating-point values") from None


def _flag(ds, name: str, source: str) -> bool:
    """A 0/1 global attribute as a bool."""
    value = _attr_number(ds, name, source, "0 or 1", integer=True)
    if value not in (0, 1):
        raise ResultsFileError(f"{source}: global attribute {name!r} = {value}; expected 0 or 1")
    return bool(value)


def run_attributes(path: str | Path) -> dict:
    """The ``run_id`` (None if the file has none) and ``lost_position_m`` [m] (None) of a results file.

    Raises
    ------
    ResultsFileError
        If the file cannot be read, its ``run_id`` is not a text or its ``lost_position_m``
        not a number > 0.
    """
    meta = load_metadata(path)
    return {"run_id": meta.get("run_id"), "lost_position_m": meta.get("lost_position_m")}


def _read_run_attributes(ds, source: str) -> dict:
    """``run_id`` (a text) and ``lost_position_m`` (a number > 0) of a dataset, those it has."""
    out = {}
    if "run_id" in ds.attrs:
        out["run_id"] = _attr_text(ds, "run_id", source, "the id of the run (a text)")
    bound = _attr_number(ds, "lost_position_m", source, "the bound [m] on the position error, a number > 0")
    if bound is not None:
        if not bound > 0:
            raise ResultsFileError(f"{source}: global attribute 'lost_position_m' = {bound!r}; expected a number "
                                   "> 0 [m]")
        out["lost_position_m"] = bound
    return out


def _format_version(ds, source: str) -> int:
    """The results format of ``ds``: its attribute, or (files without one) 1 if it has the 6-vector ``eta``."""
    fmt = ds.attrs.get("auvtrack_results_format")
    if fmt is None:
        return 1 if "eta" in ds.variables else FORMAT_VERSION
    fmt = _scalar(fmt)
    if isinstance(fmt, str) and fmt.strip().isdigit():     # a text of digits, as some tools write integers
        fmt = int(fmt)
    if isinstance(fmt, bool) or not isinstance(fmt, (int, float)) or not math.isfinite(fmt) or fmt != int(fmt):
        raise ResultsFileError(f"{source}: attribute auvtrack_results_format = {format_value(fmt, 60)} is not an "
                               "integer") from None
    fmt = int(fmt)
    if fmt > FORMAT_VERSION:
        raise ResultsFileError(f"{source}: results format {fmt} is newer than this auvtrack "
                               f"({__version__}) reads (format <= {FORMAT_VERSION})")
    if fmt < 1:
        raise ResultsFileError(f"{source}: results format {fmt} is unknown; allowed: 1 to {FORMAT_VERSION}")
    return fmt


def _check_labels(ds, name: str, source: str) -> None:
    labels = [str(x) for x in np.asarray(ds[name].values).tolist()]
    if labels != list(DOF):
        raise ResultsFileError(f"{source}: coordinate {name!r} is {labels}, expected {list(DOF)}")


def _time_axis(ds, name: str, source: str) -> np.ndarray:
    if ds[name].dims != (name,) or ds[name].size < 1:
        raise ResultsFileError(f"{source}: variable {name!r} has dimensions {ds[name].dims} and size "
                               f"{ds[name].size}, expected ({name!r},) with at least one sample")
    return _values(ds, name, source)


def _navigation_variables(result, n: int) -> dict:
    """The estimate, its std and the NIS of a run with navigation (none without)."""
    if not len(getattr(result, "eta_hat", ())):
        return {}
    out = {}
    for vector in _NAV_VECTORS:
        arr = np.asarray(getattr(result, vector), dtype=float)
        if arr.shape != (n + 1, 6):
            raise ConfigurationError(f"result.{vector} must have shape ({n + 1}, 6), got {arr.shape}",
                                     field=f"result.{vector}")
        for i, (name, units, long_name, _standard) in enumerate(_component_variables(vector)):
            out[name] = (("t",), arr[:, i].copy(), {"long_name": long_name, "units": units})
    std, nis = np.asarray(result.nav_std, dtype=float), np.asarray(result.nis, dtype=float)
    if std.shape != (n + 1, len(NAV_ERROR_STATE)) or nis.shape != (n + 1, len(NAV_SENSORS)):
        raise ConfigurationError(f"result.nav_std and result.nis must have shapes ({n + 1}, 16) and ({n + 1}, 4), got "
                                 f"{std.shape} and {nis.shape}", field="result.nav_std")
    out["nav_std"] = (("t", "error_state"), std.copy(),
                      {"long_name": "std of the navigation filter's error state (dp, dv in NED, dtheta in the body "
                                    "frame, accelerometer and gyro biases, compass error), in the SI unit of each",
                       "comment": "labels: " + ", ".join(NAV_ERROR_STATE)})
    out["nis"] = (("t", "sensor"), nis.copy(),
                  {"long_name": "normalized innovation squared of each sensor's measurement (NaN: none at that "
                                "sample; a late acoustic fix's at the sample it was measured)", "units": "1",
                   "comment": "sensors: " + ", ".join(NAV_SENSORS)})
    return out


def _read_navigation(ds, n: int, source: str) -> dict:
    """The navigation arrays of a dataset (none for a run without navigation)."""
    if "nav_std" not in ds.variables:
        return {}
    out = {}
    for vector in _NAV_VECTORS:
        cols = []
        for name, *_meta in _component_variables(vector):
            _missing(ds, (name,), source)
            col = _values(ds, name, source)
            if col.shape != (n + 1,):
                raise ResultsFileError(f"{source}: variable {name!r} has shape {col.shape}, expected {(n + 1,)}")
            cols.append(col)
        out[vector] = np.ascontiguousarray(np.stack(cols, axis=1))
    for var, width in (("nav_std", len(NAV_ERROR_STATE)), ("nis", len(NAV_SENSORS))):
        _missing(ds, (var,), source)
        arr = _values(ds, var, source)
        if arr.shape != (n + 1, width):
            raise ResultsFileError(f"{source}: variable {var!r} has shape {arr.shape}, expected {(n + 1, width)}")
        out[var] = arr
    return out


def _read_vectors_v2(ds, n: int, source: str) -> dict[str, np.ndarray]:
    arrays = {}
    for vector, (dim, *_rest) in _VECTORS.items():
        rows = n + 1 if dim == "t" else n
        columns = []
        for name, *_meta in _component_variables(vector):
            var = ds[name]
            if var.dims != (dim,):
                raise ResultsFileError(f"{source}: variable {name!r} has dimensions {var.dims}, expected {(dim,)}")
            col = _values(ds, name, source)
            if col.shape != (rows,):
                raise ResultsFileError(f"{source}: variable {name!r} has shape {col.shape}, expected {(rows,)} "
                                       f"for {n + 1} time samples")
            columns.append(col)
        arrays[vector] = np.ascontiguousarray(np.stack(columns, axis=1))
    return arrays


def _read_vectors_v1(ds, n: int, source: str) -> dict[str, np.ndarray]:
    expected = {"time": (n + 1, 6), "step": (n, 6)}
    arrays = {}
    for name, dim in _V1_SERIES.items():
        var = ds[name]
        if var.dims != (dim, "dof"):
            raise ResultsFileError(f"{source}: variable {name!r} has dimensions {var.dims}, expected {(dim, 'dof')}")
        arr = _values(ds, name, source)
        if arr.shape != expected[dim]:
            raise ResultsFileError(f"{source}: variable {name!r} has shape {arr.shape}, expected {expected[dim]} "
                                   f"for {n + 1} time samples")
        arrays[name] = arr
    return arrays


#: per-thruster variables on (step, thruster): units and long name
_THRUSTER_VARIABLES = {
    "thrust": ("N", "thrust of each thruster, its mean over the sampling interval [t_k, t_k+1)"),
    "pwm": ("us", "ESC pulse width commanded to each thruster, held over the sampling interval"),
}


def _read_thrusters(ds, n: int, source: str) -> dict:
    """The per-thruster arrays of a dataset (none for a vehicle without thrusters)."""
    if "thruster_name" not in ds.coords and "thruster_name" not in ds.variables:
        return {}
    names = [str(x) for x in np.asarray(ds["thruster_name"].values).tolist()]
    out = {"thruster_names": names}
    for var in _THRUSTER_VARIABLES:
        _missing(ds, (var,), source)
        arr = _values(ds, var, source)
        if ds[var].dims != ("step", "thruster") or arr.shape != (n, len(names)):
            raise ResultsFileError(f"{source}: variable {var!r} has dimensions {ds[var].dims} and shape {arr.shape}, "
                                   f"expected ('step', 'thruster') and {(n, len(names))}")
        out[var] = arr
    return out


def from_dataset(ds, source: str = "dataset") -> SimulationResult:
    """Rebuild a :class:`SimulationResult` from a dataset in the layout of :func:`to_dataset`.

    Datasets of results format 1 (6-vectors on a ``dof`` axis with
    ``units_per_dof``, see the module notes) are read as well.

    Parameters
    ----------
    ds : xarray.Dataset
    source : str
        How to name the dataset in error messages (the file name).

    Returns
    -------
    SimulationResult
        Arrays equal bit for bit to the stored ones; ``observer`` rebuilt from
        the ``observer`` attribute (None for ``"none"``).

    Raises
    ------
    ResultsFileError
        Naming what is missing or inconsistent.
    """
    fmt = _format_version(ds, source)
    if fmt == 1:
        _missing(ds, _V1_REQUIRED_VARIABLES, source)
        _check_labels(ds, "dof", source)
        t = _time_axis(ds, "time", source)
        n = t.size - 1
        arrays = _read_vectors_v1(ds, n, source)
    else:
        _missing(ds, _REQUIRED_VARIABLES, source)
        _check_labels(ds, "dof_label", source)
        t = _time_axis(ds, "t", source)
        n = t.size - 1
        arrays = _read_vectors_v2(ds, n, source)
    for name in _GAINS:
        arr = _values(ds, name, source)
        if arr.shape != (6,):
            raise ResultsFileError(f"{source}: variable {name!r} has shape {arr.shape}, expected (6,)")
        arrays[name] = arr
    steps = _attr_number(ds, "steps", source, "the number of steps, an integer", integer=True)
    if steps != n:
        raise ResultsFileError(f"{source}: attribute steps = {steps} but time has {n + 1} samples (steps + 1 expected)")
    settings = _attr_json(ds, "settings", source)
    if not isinstance(settings, dict):
        raise ResultsFileError(f"{source}: global attribute 'settings' must be a JSON object, got {type(settings).__name__}")
    observer = _observer_from_json(str(ds.attrs.get("observer", "none")), source)
    hold = _attr_json(ds, "start_hold", source) if "start_hold" in ds.attrs else {}
    if not isinstance(hold, dict):
        raise ResultsFileError(f"{source}: global attribute 'start_hold' must be a JSON object, got "
                               f"{type(hold).__name__}")
    T = _attr_number(ds, "T", source, "the sampling time [s], a finite number > 0")
    if not (math.isfinite(T) and T > 0):
        raise ResultsFileError(f"{source}: attribute T = {T!r} s; expected a finite number > 0")
    return SimulationResult(
        t=t, eta=arrays["eta"], nu=arrays["nu"], eta_d=arrays["eta_d"], eta_d_dot=arrays["eta_d_dot"],
        eta_d_ddot=arrays["eta_d_ddot"], tau=arrays["tau"], d=arrays["d"], d_hat=arrays["d_hat"], T=T,
        plant=_attr_text(ds, "plant", source, "the name of a plant"), K_P=arrays["K_P"], K_D=arrays["K_D"],
        observer=observer, steps=steps, diverged=_flag(ds, "diverged", source),
        message=_attr_text(ds, "message", source, "the run's status message"),
        wall_seconds=_attr_number(ds, "wall_seconds", source, "the run's wall time [s]", default=math.nan),
        settings=settings, hold=hold,
        **_read_thrusters(ds, n, source), **_read_navigation(ds, n, source))


def load_result(path: str | Path) -> SimulationResult:
    """Read a run written by :func:`save_result`.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    SimulationResult
        The same arrays bit for bit (NaN and inf where they were), the same
        scalars and settings, and the observer design rebuilt exactly (so
        :mod:`auvtrack.plots.figures` draws the GESO estimate).  The scenario and the
        file's other attributes: :func:`load_metadata`.

    Raises
    ------
    ResultsFileError
        If the file does not exist, is not NetCDF-4, or lacks a variable or
        attribute of the layout (the message names the file and what is missing).
    """
    path = Path(path)
    return from_dataset(_open(path), source=f"results file {str(path)!r}")


def load_metadata(path: str | Path) -> dict:
    """The global attributes of a results file, with the JSON ones decoded.

    Returns
    -------
    dict
        Every global attribute; ``settings``, ``scenario`` and ``observer``
        decoded from JSON (``scenario`` None if the file has none, ``observer``
        None for ``"none"``), ``diverged`` as bool, ``run_id`` and ``lost_position_m``
        (if the file has them) checked to be a text and a number > 0.

    Raises
    ------
    ResultsFileError
        As :func:`load_result`, or if a JSON attribute does not parse.
    """
    path = Path(path)
    source = f"results file {str(path)!r}"
    ds = _open(path)
    meta = {}
    for key, value in ds.attrs.items():
        meta[key] = value.item() if isinstance(value, np.generic) else value
    for key in ("settings", "scenario"):
        if key in meta:
            meta[key] = _attr_json(ds, key, source)
    meta.setdefault("scenario", None)
    if not isinstance(meta["scenario"], (dict, type(None))):
        raise ResultsFileError(f"{source}: global attribute 'scenario' is a JSON {type(meta['scenario']).__name__}; "
                               "expected a JSON object (the validated scenario)")
    obs = meta.get("observer", "none")
    meta["observer"] = None if obs == "none" else _attr_json(ds, "observer", source)
    if "diverged" in meta:
        meta["diverged"] = _flag(ds, "diverged", source)
    meta.update(_read_run_attributes(ds, source))
    return meta


def scenario_waypoints(scenario: dict | None, source: str = "scenario") -> np.ndarray:
    """The way-points (x, y, z) [m] of a scenario, shape (n, 3); (0, 3) if it has none.

    Read from ``mission.waypoints`` (scenario files, :mod:`auvtrack.io.scenario`) or the
    top-level key ``"waypoints"`` (or ``"way_points"``): a list of rows
    ``[x, y, z]`` or ``[x, y, z, u]`` (extra columns are ignored) or of objects
    with keys ``x``, ``y``, ``z``.

    Raises
    ------
    ConfigurationError
        If the way-points are not numbers of that shape.
    """
    if not scenario:
        return np.zeros((0, 3))
    if not isinstance(scenario, dict):
        raise ConfigurationError(f"{source}: the scenario is a {type(scenario).__name__}, not a table of entries; "
                                 "expected a dict with 'mission.waypoints' or 'waypoints'", field="scenario")
    mission = scenario.get("mission")
    raw = mission.get("waypoints") if isinstance(mission, dict) else None
    key = "mission.waypoints"
    if raw is None:
        raw = scenario.get("waypoints", scenario.get("way_points"))
        key = "waypoints" if "waypoints" in scenario else "way_points"
    if raw is None:
        return np.zeros((0, 3))
    try:
        rows = [[r["x"], r["y"], r["z"]] if isinstance(r, dict) else list(r)[:3] for r in raw]
        w = np.array(rows, dtype=float).reshape(-1, 3) if rows else np.zeros((0, 3))
    except (TypeError, ValueError, KeyError) as exc:
        raise ConfigurationError(f"{source}: way-points {raw!r} are not rows of numbers x, y, z [m] ({exc})",
                                 field=key) from None
    if w.ndim != 2 or w.shape[1] != 3 or not np.all(np.isfinite(w)):
        raise ConfigurationError(f"{source}: way-points must be finite rows x, y, z [m], got shape {w.shape}",
                                 field=key)
    return w


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------


def save_csv(result: SimulationResult, path: str | Path) -> Path:
    """Write a run as one CSV table, atomically (layout in the module notes).

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
        Target file; parent folders are created.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigurationError
        If the arrays do not have the shapes of a :class:`SimulationResult`.
    """
    t = np.asarray(result.t, dtype=float)
    n = t.size - 1
    blocks = [t[:, None]]
    for name in ("eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot"):
        arr = np.asarray(getattr(result, name), dtype=float)
        if arr.shape != (n + 1, 6):
            raise ConfigurationError(f"result.{name} must have shape ({n + 1}, 6), got {arr.shape}",
                                     field=f"result.{name}")
        blocks.append(arr)
    held = []
    for name in ("tau", "d", "d_hat"):
        arr = np.asarray(getattr(result, name), dtype=float)
        if arr.shape != (n, 6):
            raise ConfigurationError(f"result.{name} must have shape ({n}, 6), got {arr.shape}", field=f"result.{name}")
        held.append(arr)
    names = list(getattr(result, "thruster_names", []) or [])
    columns = list(CSV_COLUMNS)
    if names:
        for var, (units, _) in _THRUSTER_VARIABLES.items():
            arr = np.asarray(getattr(result, var), dtype=float)
            if arr.shape != (n, len(names)):
                raise ConfigurationError(f"result.{var} must have shape ({n}, {len(names)}), got {arr.shape}",
                                         field=f"result.{var}")
            held.append(arr)
            columns += [f"{var}_{i + 1} [{units}]" for i in range(len(names))]
    states = np.hstack(blocks).tolist()
    inputs = np.hstack(held).tolist() if n > 0 else []
    empty = "," * (sum(a.shape[1] for a in held) - 1)    # the held fields are empty at the last sample

    def writer(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(",".join(columns) + "\n")
            for k, row in enumerate(states):
                f.write(",".join(map(repr, row)))
                f.write("," + (",".join(map(repr, inputs[k])) if k < n else empty) + "\n")

    return atomic_write(path, writer)


# ---------------------------------------------------------------------------------------------
# Comparison
# ---------------------------------------------------------------------------------------------


def same_mission(a: SimulationResult, b: SimulationResult, atol: float = 1e-9) -> bool:
    """Whether two runs follow the same mission: the same T and the same reference eta_d (to ``atol``, m and
    rad) over the samples both have (a run that stopped early has fewer)."""
    n = min(len(a.eta_d), len(b.eta_d))
    return abs(float(a.T) - float(b.T)) < 1e-12 and bool(np.allclose(a.eta_d[:n], b.eta_d[:n], rtol=0, atol=atol))


def compare_metrics(results: dict[str, SimulationResult], lost_position_m=None) -> str:
    """A text table of the error and effort figures of several runs, one column per run.

    Rows: max and RMS position error [m], max roll, pitch and yaw error [rad],
    max |tau| per DOF [N, N m], steps, simulated time [s], diverged, tracking lost (a
    position error beyond the bound, or an attitude error beyond
    :data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Run label -> run, in the order of the columns.
    lost_position_m : float, dict of str to float, or None
        The bound [m] on the position error of a run that tracks: one for every run, or one per
        label (a label left out, or None: :data:`~auvtrack.sim.engine.LOST_POSITION_M`).

    Returns
    -------
    str
        The table, lines joined with newlines (no final newline).

    Raises
    ------
    ConfigurationError
        If ``results`` is empty.
    """
    if not results:
        raise ConfigurationError("compare_metrics needs at least one run, got none", field="results")
    from auvtrack.sim.engine import LOST_POSITION_M

    bounds = lost_position_m if isinstance(lost_position_m, dict) else dict.fromkeys(results, lost_position_m)
    metrics = {name: res.metrics(lost_position_m=LOST_POSITION_M if bounds.get(name) is None else bounds[name])
               for name, res in results.items()}
    rows: list[tuple[str, list[str]]] = []

    def num(x: float) -> str:
        return "failed" if x == math.inf else f"{x:.4g}"

    rows.append(("max position error [m]", [num(m["max_position_error_m"]) for m in metrics.values()]))
    rows.append(("RMS position error [m]", [num(m["rms_position_error_m"]) for m in metrics.values()]))
    for i, angle in enumerate(("roll", "pitch", "yaw")):
        rows.append((f"max {angle} error [rad]", [num(m["max_orientation_error_rad"][i]) for m in metrics.values()]))
    for i, (c, u) in enumerate(zip(FORCE_LABELS, ("N",) * 3 + ("N m",) * 3)):
        rows.append((f"max |tau_{c}| [{u}]", [num(m["max_abs_tau"][i]) for m in metrics.values()]))
    rows.append(("steps", [str(m["steps"]) for m in metrics.values()]))
    rows.append(("simulated [s]", [f"{m['simulation_seconds']:.1f}" for m in metrics.values()]))
    rows.append(("diverged", ["yes" if m["diverged"] else "no" for m in metrics.values()]))
    rows.append(("tracking lost", [("yes" if m.get("tracking_lost_at_s") is None else f"yes, at {m['tracking_lost_at_s']:g} s")
                                   if m["tracking_lost"] else "no" for m in metrics.values()]))
    if any("start_hold" in m for m in metrics.values()):      # the engagement before the mission, apart
        holds = [m.get("start_hold", {}) for m in metrics.values()]
        rows.append(("start hold [s]", [f"{h.get('seconds', 0.0):g}" for h in holds]))
        rows.append(("max position error in the hold [m]",
                     [num(h["max_position_error_m"]) if h else "-" for h in holds]))
    if any("navigation" in m for m in metrics.values()):       # the estimate the controller flew on, against the truth
        navs = [m.get("navigation", {}) for m in metrics.values()]
        rows.append(("max position estimate error [m]",
                     [num(n["max_position_estimate_error_m"]) if n else "-" for n in navs]))
        rows.append(("max heading estimate error [rad]",
                     [num(n["max_heading_estimate_error_rad"]) if n else "-" for n in navs]))
        rows.append(("USBL fixes rejected", [f"{n['rejected']['usbl']} of {n['measurements']['usbl']}" if n else "-"
                                             for n in navs]))
    names = list(metrics)
    w0 = max(len("metric"), *(len(r[0]) for r in rows))
    widths = [max(len(name), *(len(r[1][j]) for r in rows)) for j, name in enumerate(names)]
    lines = ["  ".join([f"{'metric':<{w0}}"] + [f"{name:>{w}}" for name, w in zip(names, widths)])]
    lines.append("  ".join(["-" * w0] + ["-" * w for w in widths]))
    for label, cells in rows:
        lines.append("  ".join([f"{label:<{w0}}"] + [f"{c:>{w}}" for c, w in zip(cells, widths)]))
    return "\n".join(lines)
