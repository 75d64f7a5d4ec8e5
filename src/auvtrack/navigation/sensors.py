"""Sensor models: AHRS/IMU, pressure depth sensor, DVL and acoustic position fix (USBL).

Each sensor is a frozen settings record in SI units whose every number can be set in a
scenario; a sensor file (TOML, like the vehicle files: ``{ value, unit, source }`` for every
number) gives the defaults of a sensor suite, and ``auvtrack/data/sensors/typical.toml`` ships
datasheet-typical values with their sources.  :func:`realize` draws a run's noise, biases,
dropouts and outliers on the simulation's time grid from a seed; the measurements themselves
are made in the loop from the true state (:mod:`auvtrack.navigation.loop`).

What each sensor measures, at its own rate (the steps k at which floor(k T rate) steps up):

- **IMU** (every step): over the interval [k, k+1], the mean specific force in the body
  frame, f = R(k)^T ((v(k+1) - v(k)) / T - g_n), and the mean rate w = Log(R(k)^T R(k+1)) / T,
  each plus a bias (a random walk from a random turn-on value) and white noise of its noise
  density (std sigma / sqrt(T) for a mean over T).
- **AHRS** attitude: the Euler angles plus white noise, the heading also plus the compass's
  error, a first-order Gauss-Markov process of std ``heading_error`` and correlation time
  ``heading_error_time`` (a magnetic compass's deviation changes slowly with heading and place).
- **Depth**: z plus white noise, rounded to the sensor's resolution.
- **DVL**: the body velocity over ground in the DVL's frame, R_m^T nu_1, plus white noise of
  std ``noise + noise_proportional |nu_1|``; a ping drops out at random, and always when the
  altitude over a flat seabed (``seabed_depth - z``) exceeds ``max_altitude``.
- **USBL**: the position plus white noise of std ``noise + noise_per_range * slant range``
  from the transceiver; the fix is stamped with the time it was measured and arrives
  ``latency`` later; with probability ``outlier_probability`` it is an outlier, off by
  white noise of std ``outlier_noise``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from auvtrack.errors import ConfigurationError, SensorFileError
from auvtrack.model.entries import measured, reject_unknown
from auvtrack.model.shipped import shipped_file, shipped_names

__all__ = ["AHRS", "DepthSensor", "DVL", "USBL", "SensorSuite", "NavigationNoise", "load_sensors",
           "shipped_sensor_suites", "realize", "sample_steps", "UNITS"]


#: the largest sensor file read [bytes]
MAX_SENSOR_FILE_BYTES = 1_000_000
#: the shipped typical suite's values: the sensors' defaults (one copy of the numbers, with their sources)
_TYPICAL = tomllib.loads(shipped_file("sensors", "typical").read_text(encoding="utf-8"))


def _d(table: str, key: str, fallback=None):
    """The default of ``table.key``: the typical suite's value, else ``fallback`` (a setting the file leaves out)."""
    entry = _TYPICAL.get(table, {}).get(key)
    if entry is None:
        return fallback
    value = entry["value"]
    return tuple(value) if isinstance(value, list) else float(value)


def _check(record, name: str, rule: str, allowed: str) -> float:
    value = getattr(record, name)
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer))
    if ok:
        v = float(value)
        ok = {"nonneg": math.isfinite(v) and v >= 0, "pos": math.isfinite(v) and v > 0,
              "prob": 0.0 <= v < 1.0, "posinf": v > 0, "any": math.isfinite(v)}[rule]
    if not ok:
        raise ConfigurationError(f"{record.KEY}.{name} = {value!r}; allowed: {allowed}", field=f"{record.KEY}.{name}")
    return float(value)


def _rate(record) -> None:
    if record.rate is not None:
        _check(record, "rate", "pos", "a rate [Hz] > 0 (at most the control rate 1/T)")


@dataclass(frozen=True)
class AHRS:
    """IMU (accelerometers, gyros) and the attitude output of an AHRS (see the module notes)."""

    KEY = "ahrs"
    gyro_noise: float = _d("ahrs", "gyro_noise")  # rad/s/sqrt(Hz)
    gyro_bias_walk: float = _d("ahrs", "gyro_bias_walk")  # rad/s/sqrt(s)
    gyro_bias: float = _d("ahrs", "gyro_bias")  # rad/s, std of the turn-on bias
    accel_noise: float = _d("ahrs", "accel_noise")  # m/s^2/sqrt(Hz)
    accel_bias_walk: float = _d("ahrs", "accel_bias_walk")  # m/s^2/sqrt(s)
    accel_bias: float = _d("ahrs", "accel_bias")  # m/s^2, std of the turn-on bias
    attitude_noise: float = _d("ahrs", "attitude_noise")  # rad, roll and pitch
    heading_noise: float = _d("ahrs", "heading_noise")  # rad, white part of the heading
    heading_error: float = _d("ahrs", "heading_error")  # rad, std of the compass's slowly varying error
    heading_error_time: float = _d("ahrs", "heading_error_time")  # s, its correlation time
    rate: float | None = _d("ahrs", "rate", None)  # Hz of the attitude output (None: every step)

    def __post_init__(self):
        for f in fields(self):
            if f.name not in ("rate", "heading_error_time"):
                _check(self, f.name, "nonneg", "a finite number >= 0")
        _check(self, "heading_error_time", "pos", "a correlation time [s] > 0")
        _rate(self)


@dataclass(frozen=True)
class DepthSensor:
    """Pressure depth sensor: noise, resolution and rate."""

    KEY = "depth"
    noise: float = _d("depth", "noise")  # m
    resolution: float = _d("depth", "resolution")  # m (0: none)
    rate: float | None = _d("depth", "rate")  # Hz (None: every step)

    def __post_init__(self):
        _check(self, "noise", "nonneg", "a finite number >= 0 [m]")
        _check(self, "resolution", "nonneg", "a finite number >= 0 [m] (0: no rounding)")
        _rate(self)


def _rotation(value, key: str) -> np.ndarray:
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        R = None
    if R is None or R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ConfigurationError(f"{key} = {value!r}; allowed: a 3 x 3 rotation matrix (rows of 3 numbers)", field=key)
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(R) < 0:
        raise ConfigurationError(f"{key} is not a rotation (|R R^T - I| = {err:.3g}, det = {np.linalg.det(R):.3g}); "
                                 "allowed: an orthonormal matrix with determinant +1", field=key)
    return R


@dataclass(frozen=True)
class DVL:
    """Doppler velocity log: body velocity over ground (see the module notes)."""

    KEY = "dvl"
    noise: float = _d("dvl", "noise")  # m/s, constant part of the std
    noise_proportional: float = _d("dvl", "noise_proportional")  # of the speed
    rate: float | None = _d("dvl", "rate")  # Hz
    dropout_probability: float = _d("dvl", "dropout_probability")  # per ping
    max_altitude: float = _d("dvl", "max_altitude")  # m
    seabed_depth: float = _d("dvl", "seabed_depth", math.inf)  # m, depth of a flat seabed (inf: always in range)
    mounting: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))   # R_m, DVL frame to body

    def __post_init__(self):
        _check(self, "noise", "nonneg", "a finite number >= 0 [m/s]")
        _check(self, "noise_proportional", "nonneg", "a finite fraction >= 0 of the speed")
        _rate(self)
        _check(self, "dropout_probability", "prob", "a probability in [0, 1)")
        _check(self, "max_altitude", "pos", "an altitude [m] > 0")
        _check(self, "seabed_depth", "posinf", "a depth [m] > 0 (inf: the seabed always in range)")
        R = _rotation(self.mounting, "dvl.mounting")
        object.__setattr__(self, "mounting", tuple(map(tuple, R.tolist())))


@dataclass(frozen=True)
class USBL:
    """Acoustic position fix from a transceiver (see the module notes)."""

    KEY = "usbl"
    noise: float = _d("usbl", "noise")  # m, constant part of the std
    noise_per_range: float = _d("usbl", "noise_per_range")  # m per m of slant range
    rate: float | None = _d("usbl", "rate")  # Hz
    latency: float = _d("usbl", "latency")  # s from measurement to arrival
    outlier_probability: float = _d("usbl", "outlier_probability")
    outlier_noise: float = _d("usbl", "outlier_noise")  # m, std of an outlier's error
    transceiver: tuple = _d("usbl", "transceiver")  # m, NED

    def __post_init__(self):
        _check(self, "noise", "nonneg", "a finite number >= 0 [m]")
        _check(self, "noise_per_range", "nonneg", "a finite number >= 0 [m per m]")
        _rate(self)
        _check(self, "latency", "nonneg", "a time [s] >= 0")
        _check(self, "outlier_probability", "prob", "a probability in [0, 1)")
        _check(self, "outlier_noise", "nonneg", "a finite number >= 0 [m]")
        t = np.asarray(self.transceiver, dtype=float) if np.ndim(self.transceiver) == 1 else None
        if t is None or t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ConfigurationError(f"usbl.transceiver = {self.transceiver!r}; allowed: 3 finite numbers [m, NED]",
                                     field="usbl.transceiver")
        object.__setattr__(self, "transceiver", tuple(t.tolist()))


#: the unit of every number of a sensor file, by table and key
UNITS = {
    "ahrs": {"gyro_noise": "rad/s/sqrt(Hz)", "gyro_bias_walk": "rad/s/sqrt(s)", "gyro_bias": "rad/s",
             "accel_noise": "m/s^2/sqrt(Hz)", "accel_bias_walk": "m/s^2/sqrt(s)", "accel_bias": "m/s^2",
             "attitude_noise": "rad", "heading_noise": "rad", "heading_error": "rad", "heading_error_time": "s",
             "rate": "Hz"},
    "depth": {"noise": "m", "resolution": "m", "rate": "Hz"},
    "dvl": {"noise": "m/s", "noise_proportional": "1", "rate": "Hz", "dropout_probability": "1",
            "max_altitude": "m", "seabed_depth": "m", "mounting": "1"},
    "usbl": {"noise": "m", "noise_per_range": "1", "rate": "Hz", "latency": "s", "outlier_probability": "1",
             "outlier_noise": "m", "transceiver": "m"},
}
_CLASSES = {"ahrs": AHRS, "depth": DepthSensor, "dvl": DVL, "usbl": USBL}


@dataclass(frozen=True)
class SensorSuite:
    """The sensors of a vehicle: an AHRS/IMU (needed: it drives the filter), and any of depth, DVL, USBL."""

    ahrs: AHRS = field(default_factory=AHRS)
    depth: DepthSensor | None = field(default_factory=DepthSensor)
    dvl: DVL | None = field(default_factory=DVL)
    usbl: USBL | None = field(default_factory=USBL)
    name: str = "typical"
    sources: dict = field(default_factory=dict, compare=False)

    def replace(self, updates: dict) -> SensorSuite:
        """A suite with settings replaced, ``{"dvl": {"rate": 2.0}, "usbl": None}`` (None: no such sensor).

        Raises
        ------
        ConfigurationError
            Naming the key (``dvl.rate``) for an unknown sensor or setting, or a value out of range.
        """
        changes = {}
        for key, value in updates.items():
            if key not in _CLASSES:
                raise ConfigurationError(f"unknown sensor {key!r}; allowed: {', '.join(_CLASSES)}", field=key)
            if value is None:
                if key == "ahrs":
                    raise ConfigurationError("ahrs = none: the filter's prediction needs the IMU; allowed: an [ahrs] "
                                             "table", field="ahrs")
                changes[key] = None
                continue
            known = {f.name for f in fields(_CLASSES[key])}
            for name in value:
                if name not in known:
                    raise ConfigurationError(f"{key}.{name}: unknown setting; allowed: {', '.join(sorted(known))}",
                                             field=f"{key}.{name}")
            base = getattr(self, key) or _CLASSES[key]()
            changes[key] = replace(base, **value)
        return replace(self, **changes)


def shipped_sensor_suites() -> list[str]:
    """Names of the sensor files shipped with auvtrack."""
    return shipped_names("sensors")


def load_sensors(name_or_path: str | Path) -> SensorSuite:
    """A sensor suite from a shipped name (``"typical"``) or a TOML file.

    Raises
    ------
    SensorFileError
        Naming the key, for an unknown name, an unreadable or malformed file, or a bad value.
    """
    from auvtrack.model.datafile import parse_toml, read_toml

    origin = str(name_or_path)
    path = Path(name_or_path)

    def error(message: str, key: str) -> SensorFileError:
        return SensorFileError(message, field=key or "sensors")

    if path.suffix != ".toml" and not path.exists():
        if origin not in shipped_sensor_suites():
            raise SensorFileError(f"unknown sensor suite {origin!r}; shipped: {shipped_sensor_suites()}, or give a "
                                  "path to a .toml file", field="sensors")
        data = parse_toml(shipped_file("sensors", origin).read_text(encoding="utf-8"), origin, error)
    else:
        data = read_toml(path, "sensor file", error, MAX_SENSOR_FILE_BYTES)
    reject_unknown(origin, "", data, {"schema", "name", "description", *_CLASSES}, error=SensorFileError)
    if data.get("schema") != 1:
        raise SensorFileError(f"{origin}: field schema = {data.get('schema')!r}; allowed: 1", field="schema")
    if "ahrs" not in data:
        raise SensorFileError(f"{origin}: no [ahrs] table; the filter's prediction needs the IMU", field="ahrs")
    values, sources = {}, {}
    for key, cls in _CLASSES.items():
        table = data.get(key)
        if table is None:
            values[key] = None
            continue
        if not isinstance(table, dict):
            raise SensorFileError(f"{origin}: field {key} must be a table", field=key)
        reject_unknown(origin, key, table, UNITS[key], error=SensorFileError)
        kwargs = {}
        for name, entry in table.items():
            where, unit = f"{key}.{name}", UNITS[key][name]
            n = 3 if name in ("transceiver", "mounting") else None
            if name == "mounting":
                if not isinstance(entry, dict):
                    measured(origin, where, entry, unit, 3, error=SensorFileError)     # raises: not a table
                rows = entry.get("value")
                value = [measured(origin, where, {**entry, "value": row}, unit, 3, error=SensorFileError)
                         for row in (rows if isinstance(rows, list) else [None])]
                kwargs[name] = tuple(map(tuple, value))
            else:
                v = measured(origin, where, entry, unit, n, error=SensorFileError)
                kwargs[name] = tuple(v.tolist()) if n else v
            sources[where] = entry["source"]
        try:
            values[key] = cls(**kwargs)
        except ConfigurationError as exc:
            raise SensorFileError(f"{origin}: {exc}", field=exc.field) from None
    return SensorSuite(**values, name=str(data.get("name", origin)), sources=sources)


def sample_steps(rate: float | None, T: float, n: int) -> np.ndarray:
    """Whether a sensor of this rate [Hz] samples at each step k = 0..n-1: when floor(k T rate) steps up (k = 0 too).

    None: every step.  The rate is checked by the caller against the control rate.
    """
    if rate is None:
        return np.ones(n, dtype=bool)
    k = np.arange(n)
    ticks = np.floor(k * T * rate + 1e-9)
    out = np.empty(n, dtype=bool)
    out[0] = True
    out[1:] = ticks[1:] > ticks[:-1]
    return out


@dataclass
class NavigationNoise:
    """A run's draws on its time grid of n steps (see :func:`realize`)."""

    gyro_bias: np.ndarray          # (n, 3) rad/s
    accel_bias: np.ndarray         # (n, 3) m/s^2
    gyro_noise: np.ndarray         # (n, 3) rad/s, of the mean over an interval
    accel_noise: np.ndarray        # (n, 3) m/s^2
    attitude: np.ndarray           # (n, 3) rad: AHRS white noise, with the compass error added to the heading
    compass: np.ndarray            # (n,) rad: the compass error alone
    depth: np.ndarray              # (n,) m
    dvl: np.ndarray                # (n, 3) standard normal (scaled by the std of the ping)
    usbl: np.ndarray               # (n, 3) standard normal (scaled by the std of the fix), outliers' own std
    usbl_outlier: np.ndarray       # (n,) bool
    available: np.ndarray          # (n, 4) bool: AHRS, depth, DVL (before the altitude limit), USBL
    initial_error: np.ndarray      # (16,) the filter's initial error, drawn from its initial covariance


def _check_rates(suite: SensorSuite, T: float) -> None:
    for key in ("ahrs", "depth", "dvl", "usbl"):
        s = getattr(suite, key)
        if s is not None and s.rate is not None and s.rate > 1.0 / T * (1 + 1e-9):
            raise ConfigurationError(f"{key}.rate = {s.rate:g} Hz is above the control rate 1/T = {1 / T:g} Hz; "
                                     f"allowed: a rate <= {1 / T:g} Hz", field=f"{key}.rate")


def realize(suite: SensorSuite, n: int, T: float, seed, initial_std: np.ndarray) -> NavigationNoise:
    """The noise, biases, dropouts and outliers of one run of n steps at period T, drawn from ``seed``.

    ``initial_std`` (16,): the std of the filter's initial error (its initial covariance's
    diagonal); the initial error is drawn from it, and the biases' turn-on values too.

    Raises
    ------
    ConfigurationError
        If a sensor's rate is above the control rate 1/T.
    """
    _check_rates(suite, T)
    rng = np.random.default_rng(seed)
    a = suite.ahrs
    initial = rng.standard_normal(16) * initial_std
    # random walks of the biases from their turn-on values (the filter's initial error on them)
    gb = initial[12:15] + np.vstack([np.zeros(3), np.cumsum(rng.standard_normal((n - 1, 3)), axis=0)]) * (
        a.gyro_bias_walk * math.sqrt(T))
    ab = initial[9:12] + np.vstack([np.zeros(3), np.cumsum(rng.standard_normal((n - 1, 3)), axis=0)]) * (
        a.accel_bias_walk * math.sqrt(T))
    gn = rng.standard_normal((n, 3)) * (a.gyro_noise / math.sqrt(T))
    an = rng.standard_normal((n, 3)) * (a.accel_noise / math.sqrt(T))
    phi = math.exp(-T / a.heading_error_time)
    drive = rng.standard_normal(n) * (a.heading_error * math.sqrt(1 - phi * phi))
    compass = np.empty(n)
    c = initial[15]
    for k in range(n):
        compass[k] = c
        c = phi * c + drive[k]
    att = rng.standard_normal((n, 3)) * [a.attitude_noise, a.attitude_noise, a.heading_noise]
    att[:, 2] += compass
    depth = rng.standard_normal(n) * (suite.depth.noise if suite.depth is not None else 0.0)
    dvl = rng.standard_normal((n, 3))
    usbl = rng.standard_normal((n, 3))
    avail = np.zeros((n, 4), dtype=bool)
    avail[:, 0] = sample_steps(a.rate, T, n)
    if suite.depth is not None:
        avail[:, 1] = sample_steps(suite.depth.rate, T, n)
    drop = rng.random(n)
    if suite.dvl is not None:
        avail[:, 2] = sample_steps(suite.dvl.rate, T, n) & (drop >= suite.dvl.dropout_probability)
    out_draw = rng.random(n)
    outlier = np.zeros(n, dtype=bool)
    if suite.usbl is not None:
        avail[:, 3] = sample_steps(suite.usbl.rate, T, n)
        outlier = avail[:, 3] & (out_draw < suite.usbl.outlier_probability)
    return NavigationNoise(gb, ab, gn, an, att, compass, depth, dvl, usbl, outlier, avail, initial)
