"""Thrusters: geometry, the allocation matrix B, thrust curves against ESC pulse width, and their inverse.

A thruster i at position r_i [m] in the body frame (from the body origin, NED
body axes: x forward, y starboard, z down) pushing along the unit vector e_i with
force f_i [N] gives the generalized force f_i (e_i, r_i x e_i).  Stacking the
columns gives the allocation matrix (Fossen 2011, eq. (12.250); Johansen and
Fossen, Automatica 49(5), 2013)

    tau = B f,   B = [e_1 ... e_n; r_1 x e_1 ... r_n x e_n]   (6 x n).

A thrust curve is the steady (bollard) thrust against the pulse width an ESC
receives [us], measured at several supply voltages (Blue Robotics publishes its
T200's, ``data/thrusters/t200.toml``).  Between two measured voltages the thrust
at each pulse width is interpolated linearly in voltage; between pulse widths,
linearly in pulse width.  A curve must be monotonic in pulse width (a pulse
width for each thrust, :func:`pwm_for_thrust`), zero over its dead band around
the neutral pulse and nowhere else.

Files: a thruster curve is a TOML file like the vehicle files (``schema``,
``name``, ``source``, ``neutral_us``, ``thrust_unit``, ``voltages_V``,
``pwm_us``, ``thrust``); a vehicle file lists its thrusters as ``[[thrusters]]``
tables (:func:`thrusters_from_list`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError, VehicleFileError
from auvtrack.model.entries import measured
from auvtrack.model.shipped import shipped_file, shipped_names

__all__ = ["ThrustCurve", "Thruster", "load_curve", "shipped_curves", "allocation_matrix", "thrusters_from_list",
           "thrust_at_pwm", "pwm_for_thrust", "unproducible_dofs", "ThrusterFault", "check_faults",
           "effectiveness_schedule", "curve_rows", "thrust_limits", "lag_coefficients", "KGF", "DOF_NAMES"]

#: one kilogram-force [N] (standard gravity, ISO 80000-3)
KGF = 9.80665
#: names of the six degrees of freedom, in the order of tau
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: largest curve file read [bytes]
MAX_CURVE_FILE_BYTES = 1_000_000
#: the most thrusters a vehicle may have (an ROV has up to a dozen; the allocation's work grows as n^3)
MAX_THRUSTERS = 64
_THRUST_UNITS = {"N": 1.0, "kgf": KGF}


@dataclass(frozen=True)
class ThrustCurve:
    """Steady thrust [N] against ESC pulse width [us], at several supply voltages [V].

    Attributes
    ----------
    name, source : str
    neutral_us : float
        The stop command (zero thrust), inside the dead band.
    voltages : ndarray (nv,)
        Supply voltages of the measurements, increasing [V].
    pwm : ndarray (np,)
        Pulse widths, increasing [us].
    thrust : ndarray (nv, np)
        Thrust [N] at each voltage and pulse width.
    """

    name: str
    source: str
    neutral_us: float
    voltages: np.ndarray
    pwm: np.ndarray
    thrust: np.ndarray

    def at(self, voltage: float) -> np.ndarray:
        """Thrust [N] at every pulse width of :attr:`pwm` for the supply ``voltage`` [V] (linear in voltage).

        Raises
        ------
        VehicleFileError
            For a voltage outside the measured range.
        """
        v = float(voltage)
        known = self.__dict__.setdefault("_at", {})     # the same voltage at every episode's reset: once
        if v in known:
            return known[v].copy()
        lo, hi = float(self.voltages[0]), float(self.voltages[-1])
        if not (math.isfinite(v) and lo <= v <= hi):
            raise VehicleFileError(f"thruster curve {self.name!r}: supply voltage {voltage!r} V; allowed: "
                                   f"{lo:g} to {hi:g} V (the measured range)", field="voltage")
        j = int(np.clip(np.searchsorted(self.voltages, v, side="right") - 1, 0, len(self.voltages) - 2)) \
            if len(self.voltages) > 1 else 0
        if len(self.voltages) == 1:
            f = self.thrust[0].copy()
        else:
            w = (v - self.voltages[j]) / (self.voltages[j + 1] - self.voltages[j])
            f = (1.0 - w) * self.thrust[j] + w * self.thrust[j + 1]
        if len(known) < 64:
            known[v] = f.copy()
        return f

    def deadband(self, voltage: float) -> tuple[float, float]:
        """(lowest, highest) pulse width [us] of zero thrust at ``voltage``."""
        f = self.at(voltage)
        zero = self.pwm[f == 0.0]
        return float(zero.min()), float(zero.max())


def _curve_error(origin: str, key: str, message: str) -> VehicleFileError:
    return VehicleFileError(f"{origin}: field {key}: {message}", field=key)


def _numbers(origin: str, data: dict, key: str, ndim: int) -> np.ndarray:
    value = data.get(key)
    if value is None:
        raise _curve_error(origin, key, "missing")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _curve_error(origin, key, f"must be {'a list' if ndim == 1 else 'a list of lists'} of numbers") from None
    if arr.ndim != ndim or arr.size == 0 or not np.all(np.isfinite(arr)) or any(isinstance(x, bool) for x in np.ravel(value)):
        raise _curve_error(origin, key, f"must be {'a list' if ndim == 1 else 'a list of equal-length lists'} of finite numbers")
    return arr


def curve_from_dict(data: dict, origin: str = "<curve>") -> ThrustCurve:
    """Validate a parsed thrust-curve file (see the module notes).

    Raises
    ------
    VehicleFileError
        One line naming the key: unsorted voltages or pulse widths, a thrust that is
        not monotonic in pulse width, no dead band at the neutral pulse, a wrong shape.
    """
    allowed = {"schema", "name", "description", "source", "neutral_us", "thrust_unit", "voltages_V", "pwm_us", "thrust"}
    if not isinstance(data, dict):
        raise VehicleFileError(f"{origin}: expected a TOML table at the top level", field="data")
    unknown = set(data) - allowed
    if unknown:
        raise _curve_error(origin, sorted(unknown)[0], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    if data.get("schema") != 1:
        raise _curve_error(origin, "schema", f"{data.get('schema')!r}; expected 1")
    for key in ("name", "source"):
        if not isinstance(data.get(key), str) or not data[key].strip():
            raise _curve_error(origin, key, "must be a non-empty text")
    unit = data.get("thrust_unit")
    if unit not in _THRUST_UNITS:
        raise _curve_error(origin, "thrust_unit", f"{unit!r}; allowed: {', '.join(map(repr, _THRUST_UNITS))}")
    volts = _numbers(origin, data, "voltages_V", 1)
    pwm = _numbers(origin, data, "pwm_us", 1)
    thrust = _numbers(origin, data, "thrust", 2) * _THRUST_UNITS[unit]
    if np.any(np.diff(volts) <= 0) or np.any(volts <= 0):
        raise _curve_error(origin, "voltages_V", f"{volts.tolist()}: must be positive and strictly increasing")
    if np.any(np.diff(pwm) <= 0):
        raise _curve_error(origin, "pwm_us", "must be strictly increasing (sorted, no repeats)")
    if thrust.shape != (len(volts), len(pwm)):
        raise _curve_error(origin, "thrust", f"shape {list(thrust.shape)}; expected one row of {len(pwm)} per voltage "
                                             f"({len(volts)} rows)")
    neutral = data.get("neutral_us")
    if isinstance(neutral, bool) or not isinstance(neutral, (int, float)) or not pwm[0] < neutral < pwm[-1]:
        raise _curve_error(origin, "neutral_us", f"{neutral!r}; allowed: a pulse width inside ({pwm[0]:g}, {pwm[-1]:g}) us")
    for i, v in enumerate(volts):
        row = thrust[i]
        where = f"thrust[{i}] (at {v:g} V)"
        if np.any(np.diff(row) < 0):
            k = int(np.argmax(np.diff(row) < 0))
            raise _curve_error(origin, "thrust", f"{where} falls from {row[k]:g} to {row[k + 1]:g} N between "
                                                 f"{pwm[k]:g} and {pwm[k + 1]:g} us; a thrust curve must be monotonic")
        below, above = row[pwm < neutral], row[pwm > neutral]
        if np.interp(neutral, pwm, row) != 0.0 or not (np.any(below < 0) and np.any(above > 0)):
            raise _curve_error(origin, "thrust", f"{where}: must be zero at neutral_us = {neutral:g} us, negative below "
                                                 "and positive above it")
    return ThrustCurve(str(data["name"]), str(data["source"]), float(neutral), volts, pwm, thrust)


def shipped_curves() -> list[str]:
    """Names of the thrust curves that ship with auvtrack."""
    return shipped_names("thrusters")


_CURVES: dict = {}


def load_curve(name_or_path: str | Path, base_dir: Path | None = None) -> ThrustCurve:
    """A shipped thrust curve by name (``"t200"``) or a curve file by path (relative to ``base_dir``)."""
    key = (str(name_or_path), str(base_dir))
    if key in _CURVES:
        return _CURVES[key]
    from auvtrack.model.datafile import parse_toml, read_toml

    name = str(name_or_path)

    def error(message: str, key: str) -> VehicleFileError:
        return VehicleFileError(message, field=f"curve.{key}" if key else "curve")

    if not name.endswith(".toml"):
        if name not in shipped_curves():
            raise VehicleFileError(f"unknown thrust curve {name!r}; shipped: {shipped_curves()}, or a path to a .toml file",
                                   field="curve")
        data = parse_toml(shipped_file("thrusters", name).read_text(encoding="utf-8"), f"thrust curve {name}", error)
    else:
        path = Path(name) if base_dir is None or Path(name).is_absolute() else Path(base_dir) / name
        data = read_toml(path, "thrust curve file", error, MAX_CURVE_FILE_BYTES)
    curve = curve_from_dict(data, origin=f"thrust curve {name}")
    _CURVES[key] = curve
    return curve


@dataclass(frozen=True)
class Thruster:
    """One thruster of a vehicle.

    Attributes
    ----------
    name : str
    position : ndarray (3,)
        Where its force acts, from the body origin [m] (body axes, z down).
    direction : ndarray (3,)
        Unit vector of its force for a forward command (pulse width above neutral).
    curve : ThrustCurve
        Steady thrust against pulse width and voltage.
    time_constant : float
        First-order lag of the thrust [s] (0: none).
    pwm_min, pwm_max : float
        The pulse widths it may be commanded [us] (within the curve's range).
    inputs : dict
        The file's entries, with their units and sources.
    """

    name: str
    position: np.ndarray
    direction: np.ndarray
    curve: ThrustCurve
    time_constant: float
    pwm_min: float
    pwm_max: float
    inputs: dict

    def limits(self, voltage: float) -> tuple[float, float]:
        """(f_min, f_max) [N]: the thrust at pwm_min and pwm_max for the supply ``voltage``."""
        f = self.curve.at(voltage)
        return float(np.interp(self.pwm_min, self.curve.pwm, f)), float(np.interp(self.pwm_max, self.curve.pwm, f))


def allocation_matrix(thrusters) -> np.ndarray:
    """B (6 x n): column i is (e_i, r_i x e_i), thruster i's force and moment per newton (Fossen 2011, eq. (12.250))."""
    if not len(thrusters):
        return np.zeros((6, 0))
    P = np.array([t.position for t in thrusters], dtype=float)
    D = np.array([t.direction for t in thrusters], dtype=float)
    return np.ascontiguousarray(np.vstack([D.T, np.cross(P, D).T]))


_THRUSTER_KEYS = {"name", "position", "direction", "curve", "time_constant", "pwm_min", "pwm_max"}


def thrusters_from_list(entries, origin: str = "<vehicle>", base_dir: Path | None = None) -> tuple[Thruster, ...]:
    """Validate the ``[[thrusters]]`` tables of a vehicle file.

    Each table: ``name``; ``position`` [m] and ``direction`` [1] (3 numbers each,
    as ``{ value, unit, source }``, the direction normalised to unit length);
    ``curve`` (a shipped curve's name or a path to a curve file); ``time_constant``
    [s] >= 0; optional ``pwm_min``, ``pwm_max`` [us] (default: the curve's range).

    Raises
    ------
    VehicleFileError
        Naming the key, e.g. ``thrusters[2].direction``.
    """
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise VehicleFileError(f"{origin}: field thrusters must be a list of tables ([[thrusters]])", field="thrusters")
    if len(entries) > MAX_THRUSTERS:    # the allocation's work grows as n^3, its scratch as n^2 (400 MB at 5,000)
        raise VehicleFileError(f"{origin}: {len(entries):,} [[thrusters]]; allowed: at most {MAX_THRUSTERS}",
                               field="thrusters")
    out = []
    for i, e in enumerate(entries):
        where = f"thrusters[{i}]"
        unknown = set(e) - _THRUSTER_KEYS
        if unknown:
            key = sorted(unknown)[0]
            raise VehicleFileError(f"{origin}: field {where}.{key}: unknown key; allowed: {', '.join(sorted(_THRUSTER_KEYS))}",
                                   field=f"{where}.{key}")
        for key in ("name", "position", "direction", "curve", "time_constant"):
            if key not in e:
                raise VehicleFileError(f"{origin}: field {where}.{key} is missing", field=f"{where}.{key}")
        name = e["name"]
        if not isinstance(name, str) or not name:
            raise VehicleFileError(f"{origin}: field {where}.name must be a non-empty text", field=f"{where}.name")
        pos = measured(origin, f"{where}.position", e["position"], "m", 3)
        direction = measured(origin, f"{where}.direction", e["direction"], "1", 3)
        norm = float(np.linalg.norm(direction))
        if not norm > 1e-9:
            raise VehicleFileError(f"{origin}: field {where}.direction is the zero vector; allowed: any non-zero vector",
                                   field=f"{where}.direction")
        tc = measured(origin, f"{where}.time_constant", e["time_constant"], "s", None)
        if tc < 0:
            raise VehicleFileError(f"{origin}: field {where}.time_constant = {tc:g} s; allowed: >= 0", field=f"{where}.time_constant")
        if not isinstance(e["curve"], str):
            raise VehicleFileError(f"{origin}: field {where}.curve must be a curve name or a file path", field=f"{where}.curve")
        try:
            curve = load_curve(e["curve"], base_dir)
        except VehicleFileError as exc:
            raise VehicleFileError(f"{origin}: field {where}.curve: {exc}", field=f"{where}.curve") from None
        pwm = {}
        for key, default in (("pwm_min", curve.pwm[0]), ("pwm_max", curve.pwm[-1])):
            pwm[key] = measured(origin, f"{where}.{key}", e[key], "us", None) if key in e else float(default)
            if not curve.pwm[0] <= pwm[key] <= curve.pwm[-1]:
                raise VehicleFileError(f"{origin}: field {where}.{key} = {pwm[key]:g} us; allowed: within the curve's "
                                       f"{curve.pwm[0]:g} to {curve.pwm[-1]:g} us", field=f"{where}.{key}")
        if not pwm["pwm_min"] < curve.neutral_us < pwm["pwm_max"]:
            raise VehicleFileError(f"{origin}: fields {where}.pwm_min, {where}.pwm_max = {pwm['pwm_min']:g}, {pwm['pwm_max']:g} us; "
                                   f"allowed: pwm_min < {curve.neutral_us:g} (neutral) < pwm_max", field=f"{where}.pwm_min")
        inputs = {k: (dict(v) if isinstance(v, dict) else v) for k, v in e.items()}
        out.append(Thruster(name, pos, direction / norm, curve, tc, pwm["pwm_min"], pwm["pwm_max"], inputs))
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        dup = next(x for x in names if names.count(x) > 1)
        raise VehicleFileError(f"{origin}: two thrusters are called {dup!r}; names must be unique", field="thrusters")
    return tuple(out)


def unproducible_dofs(B) -> list[int]:
    """Rows (DOFs) of B that its columns cannot produce independently (empty for a full-row-rank B).

    A DOF counts as missing when it takes part in a left null vector of B: a
    combination of generalized forces that no thrust changes.
    """
    B = np.asarray(B, dtype=float)
    if B.shape[1] == 0:
        return list(range(B.shape[0]))
    u, sv, _ = np.linalg.svd(B)
    tol = max(B.shape) * np.finfo(float).eps * sv[0] * 1e3
    rank = int(np.sum(sv > tol))
    if rank == B.shape[0]:
        return []
    null = u[:, rank:]
    weight = np.sqrt(np.sum(null * null, axis=1))
    return [i for i in range(B.shape[0]) if weight[i] > 1e-6]


class ThrusterFault(NamedTuple):
    """A thruster that keeps ``factor`` (0: stopped) of its thrust from time ``start`` [s] on.

    ``known``: the controller knows of it from that time and re-allocates without it
    (or with its reduced thrust); otherwise only the plant has it, and the observer
    must absorb it.
    """

    thruster: int
    start: float
    factor: float = 0.0
    known: bool = True


def lag_coefficients(time_constant, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) of the first-order thrust lag over an interval T: f(k+1) = f_ss + (f(k) - f_ss) a, mean factor b.

    a = exp(-T / T_m) and b = T_m / T (1 - a), the exact solution of f' = (f_ss - f) / T_m
    with f_ss held; T_m = 0 gives a = b = 0 (no lag).
    """
    tm = np.asarray(time_constant, dtype=float)
    a = np.where(tm > 0, np.exp(-T / np.where(tm > 0, tm, 1.0)), 0.0)
    b = np.where(tm > 0, tm / T * (1.0 - a), 0.0)
    return a, b


def check_faults(faults, n: int, names=None) -> tuple[ThrusterFault, ...]:
    """Faults as :class:`ThrusterFault` records (or dicts of their fields), checked against n thrusters.

    A fault's ``thruster`` is an index from 0 or, given the thrusters' ``names``, a name.
    """
    out = []
    for i, f in enumerate(faults or ()):
        where = f"faults[{i}]"
        if not isinstance(f, ThrusterFault):
            unknown = set(f) - set(ThrusterFault._fields) if isinstance(f, dict) else None
            if unknown is None or unknown or not {"thruster", "start"} <= set(f):
                raise ConfigurationError(f"{where} = {f!r}; allowed: a table of thruster, start, factor (default 0), "
                                         "known (default true)", field=where)
            f = ThrusterFault(**f)
        if isinstance(f.thruster, str) and names is not None and f.thruster in names:
            f = f._replace(thruster=list(names).index(f.thruster))
        if isinstance(f.thruster, bool) or not isinstance(f.thruster, (int, np.integer)) or not 0 <= f.thruster < n:
            allowed = f"0 to {n - 1}" + (f" or a name ({', '.join(map(repr, names))})" if names is not None else "")
            raise ConfigurationError(f"{where}.thruster = {f.thruster!r}: no such thruster; allowed: {allowed}",
                                     field=f"{where}.thruster")
        if not (isinstance(f.start, (int, float)) and math.isfinite(f.start) and f.start >= 0):
            raise ConfigurationError(f"{where}.start = {f.start!r} s; allowed: a finite time >= 0", field=f"{where}.start")
        if not (isinstance(f.factor, (int, float)) and 0 <= f.factor <= 1):
            raise ConfigurationError(f"{where}.factor = {f.factor!r}; allowed: 0 (stopped) to 1 (intact)",
                                     field=f"{where}.factor")
        out.append(ThrusterFault(int(f.thruster), float(f.start), float(f.factor), bool(f.known)))
    return tuple(sorted(out, key=lambda f: f.start))


def effectiveness_schedule(faults, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(times (m,), factors (m, n)): each thruster's factor from times[c] on, c = 0 the intact set from -inf."""
    times = [-math.inf]
    factors = [np.ones(n)]
    for f in faults:
        row = factors[-1].copy()
        row[f.thruster] = f.factor
        if f.start == times[-1]:
            factors[-1] = row
        else:
            times.append(f.start)
            factors.append(row)
    return np.array(times), np.array(factors)


def curve_rows(thrusters, voltage: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pwm (n, np), thrust (n, np), neutral (n,)) of each thruster's curve at ``voltage`` [V].

    Rows are padded to the longest curve with their last point.
    """
    size = max(len(t.curve.pwm) for t in thrusters)
    pwm = np.empty((len(thrusters), size))
    thrust = np.empty((len(thrusters), size))
    neutral = np.empty(len(thrusters))
    for i, t in enumerate(thrusters):
        f = t.curve.at(voltage)
        k = len(f)
        pwm[i, :k], thrust[i, :k] = t.curve.pwm, f
        pwm[i, k:], thrust[i, k:] = t.curve.pwm[-1], f[-1]
        neutral[i] = t.curve.neutral_us
    return pwm, thrust, neutral


def thrust_limits(thrusters, voltage: float) -> np.ndarray:
    """(n, 2): each thruster's (f_min, f_max) [N] at the supply ``voltage`` (:meth:`Thruster.limits`)."""
    return np.array([t.limits(voltage) for t in thrusters], dtype=float).reshape(len(thrusters), 2)


@njit(cache=True, error_model="numpy", forceinline=True)
def thrust_at_pwm(pwm_grid, thrust_grid, pwm):
    """Steady thrust [N] at pulse width ``pwm`` [us] on one curve row (linear, clamped to the grid)."""
    n = pwm_grid.shape[0]
    if pwm <= pwm_grid[0]:
        return thrust_grid[0]
    if pwm >= pwm_grid[n - 1]:
        return thrust_grid[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:                      # bisection: the grid is sorted
        mid = (lo + hi) // 2
        if pwm_grid[mid] <= pwm:
            lo = mid
        else:
            hi = mid
    w = (pwm - pwm_grid[lo]) / (pwm_grid[hi] - pwm_grid[lo])
    return thrust_grid[lo] + w * (thrust_grid[hi] - thrust_grid[lo])


@njit(cache=True, error_model="numpy", forceinline=True)
def pwm_for_thrust(pwm_grid, thrust_grid, neutral, direction, f):
    """The pulse width [us] whose steady thrust is f [N], on the forward (direction > 0) or reverse branch.

    The branch is chosen by the caller (:mod:`auvtrack.control.actuators`, which
    keeps a hysteresis around the dead band); on the forward branch a thrust at or
    below zero gives the dead band's upper edge, on the reverse branch its lower
    edge, so that the thrust is continuous in f.  Where the curve is flat (a running
    maximum of measurements), the pulse width nearest neutral is taken; thrusts
    beyond the curve give the pulse width nearest neutral that gives the curve's end.
    """
    n = pwm_grid.shape[0]
    if direction > 0:
        f = min(f, thrust_grid[n - 1])
        edge = f <= 0.0                     # no forward thrust: the band's upper edge, before the first thrust
        lo, hi = -1, n - 1                  # hi: the first index whose thrust reaches f (nearest neutral)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if (thrust_grid[mid] > 0.0 if edge else thrust_grid[mid] >= f) and pwm_grid[mid] >= neutral:
                hi = mid
            else:
                lo = mid
        if edge:
            return max(pwm_grid[hi - 1], neutral) if hi > 0 else neutral
        if hi == 0 or thrust_grid[hi] == f or thrust_grid[hi - 1] == thrust_grid[hi]:
            return max(pwm_grid[hi], neutral)
        a = hi - 1
        w = (f - thrust_grid[a]) / (thrust_grid[hi] - thrust_grid[a])
        p = pwm_grid[a] + w * (pwm_grid[hi] - pwm_grid[a])
        return p if p > neutral else neutral
    f = max(f, thrust_grid[0])
    edge = f >= 0.0                         # no reverse thrust: the band's lower edge, after the last thrust
    lo, hi = 0, n                           # lo: the last index whose thrust reaches f (nearest neutral)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if (thrust_grid[mid] < 0.0 if edge else thrust_grid[mid] <= f) and pwm_grid[mid] <= neutral:
            lo = mid
        else:
            hi = mid
    if edge:
        return min(pwm_grid[lo + 1], neutral) if lo < n - 1 else neutral
    if lo == n - 1 or thrust_grid[lo] == f or thrust_grid[lo + 1] == thrust_grid[lo]:
        return min(pwm_grid[lo], neutral)
    b = lo + 1
    w = (f - thrust_grid[lo]) / (thrust_grid[b] - thrust_grid[lo])
    p = pwm_grid[lo] + w * (pwm_grid[b] - pwm_grid[lo])
    return p if p < neutral else neutral
