"""Realism options for any scenario: model uncertainty, sensor noise, thrust limits, ocean current.

Each option is a small validated dataclass; :func:`realize` draws its random
parts from a seeded :class:`numpy.random.Generator`, so that the same seed gives
the same run, bit for bit, on any machine and in any process.

* :class:`ModelUncertainty`: the controller's M, D, g are the plant's times
  factors (its model is never exact).
* :class:`MeasurementNoise`: white noise on the measured eta and nu with given
  standard deviations, optionally plus a first-order Gauss-Markov bias
  b(k+1) = exp(-T / tau_b) b(k) + w(k) with stationary standard deviation sigma_b.
* :class:`Saturation`: |tau_i| <= tau_max_i.  The observer is fed with the gamma
  that the applied, saturated tau realises (eq. (30) inverted), so its states do
  not wind up (see :mod:`auvtrack.control.settings`).
* :class:`OceanCurrent`: a current constant in NED plus a first-order Gauss-Markov
  part; it enters the plant through the relative velocity nu_r = nu - nu_c in the
  damping and the added-mass Coriolis terms (Fossen 2011, section 10.3).
* :class:`ParameterUncertainty`: a +- bound per model parameter, each drawn
  independently (``auvtrack benchmark``, ``auvtrack tune``).
* :class:`Distributions`: what a Monte Carlo study draws from run to run
  (:mod:`auvtrack.studies.montecarlo`): one :class:`Realism` per run.

Each error on a bad option is a :class:`~auvtrack.errors.ConfigurationError`
whose ``field`` is the name of the parameter (``exc.field == "eta_std"``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

from auvtrack.errors import ConfigurationError, describe
from auvtrack.model.vehicle import VehicleParameters

__all__ = ["ModelUncertainty", "MeasurementNoise", "Saturation", "OceanCurrent", "Realism", "Distributions",
           "realize", "gauss_markov", "perturbed_vehicle", "ParameterUncertainty"]


def _invalid(option: str, field: str, value, allowed: str) -> ConfigurationError:
    """The error on parameter ``field`` of ``option``: its message names both, the value and what is allowed."""
    return ConfigurationError(describe(f"{option} {field}", value, None, allowed), field=field, value=value,
                              allowed=allowed)


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _positive(option: str, field: str, value, unit: str = "") -> float:
    """``value`` as a float, if it is a finite number > 0."""
    if not (_is_real(value) and math.isfinite(value) and value > 0):
        raise _invalid(option, field, value, f"a finite number > 0{unit}")
    return float(value)


def _vector(values, n: int, option: str, field: str, *, low: float | None = None, strict: bool = False,
            allow_inf: bool = False) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()
    except (ValueError, TypeError):
        raise _invalid(option, field, values, f"one number or {n} numbers") from None
    if (np.any(np.isnan(arr)) or not allow_inf) and not np.all(np.isfinite(arr)):
        raise _invalid(option, field, values, "finite numbers" + (" or inf" if allow_inf else ""))
    if low is not None and (np.any(arr <= low) if strict else np.any(arr < low)):
        raise _invalid(option, field, values, f"numbers {'>' if strict else '>='} {low:g}")
    return arr


@dataclass(frozen=True)
class ModelUncertainty:
    """Factors on the controller's model: M (mass and inertia, added mass), D (damping), g (W and B).

    A factor of 1.3 means the controller believes the quantity is 30 % larger than
    the plant's.  All factors > 0.
    """

    mass: float = 1.0
    damping: float = 1.0
    restoring: float = 1.0

    def __post_init__(self):
        for name in ("mass", "damping", "restoring"):
            _positive("model uncertainty factor", name, getattr(self, name))


def perturbed_vehicle(vehicle: VehicleParameters, u: ModelUncertainty) -> VehicleParameters:
    """The controller's belief about ``vehicle``: M, D, g scaled by the factors of ``u``."""
    return dataclasses.replace(
        vehicle, M_RB=vehicle.M_RB * u.mass, M_A=vehicle.M_A * u.mass,
        d_linear=vehicle.d_linear * u.damping, d_quadratic=vehicle.d_quadratic * u.damping,
        weight=vehicle.weight * u.restoring, buoyancy=vehicle.buoyancy * u.restoring,
        name=f"{vehicle.name} (controller model x{u.mass:g} M, x{u.damping:g} D, x{u.restoring:g} g)")


@dataclass(frozen=True)
class ParameterUncertainty:
    """A +- bound per parameter of the controller's model, each factor drawn independently.

    The fractions (``0.3``: the controller's value is the plant's times a factor in
    [0.7, 1.3]) are on: ``mass`` (M_RB, mass and inertia together), ``added_mass`` (the
    diagonal of M_A, per DOF; an off-diagonal entry scales with the square root of the
    factors of its row and column, so M_A stays symmetric and positive definite),
    ``linear_damping`` and ``quadratic_damping`` (per DOF), ``weight`` and ``buoyancy``
    (apart: their difference, the net buoyancy, varies too).  ``cg_offset`` [m] moves the
    centre of gravity of the restoring forces by up to that much along each axis (M_RB keeps
    its own, a second-order effect).  Each fraction in [0, 1), the offset >= 0.
    """

    mass: float = 0.0
    added_mass: float = 0.0
    linear_damping: float = 0.0
    quadratic_damping: float = 0.0
    weight: float = 0.0
    buoyancy: float = 0.0
    cg_offset: float = 0.0

    FRACTIONS = ("mass", "added_mass", "linear_damping", "quadratic_damping", "weight", "buoyancy")

    def __post_init__(self):
        for name in self.FRACTIONS:
            value = getattr(self, name)
            if not (_is_real(value) and 0.0 <= value < 1.0):
                raise _invalid("uncertainty", name, value, "a fraction in [0, 1) (0.3: +-30 %; 1 or more would "
                                                           "let a factor reach 0 or below)")
        if not (_is_real(self.cg_offset) and math.isfinite(self.cg_offset) and self.cg_offset >= 0.0):
            raise _invalid("uncertainty", "cg_offset", self.cg_offset, "a finite number >= 0 [m]")

    def draw(self, rng: np.random.Generator) -> dict:
        """Independent uniform factors (and the CG offset [m]) of one draw, by parameter."""
        def u(bound, n):
            return rng.uniform(1.0 - bound, 1.0 + bound, n)
        return {"mass": float(u(self.mass, 1)[0]), "added_mass": u(self.added_mass, 6),
                "linear_damping": u(self.linear_damping, 6), "quadratic_damping": u(self.quadratic_damping, 6),
                "weight": float(u(self.weight, 1)[0]), "buoyancy": float(u(self.buoyancy, 1)[0]),
                "cg_offset": rng.uniform(-self.cg_offset, self.cg_offset, 3)}

    def vertices(self) -> list[dict]:
        """The corners of the set that matter most for the linearised loop: every fraction at +-, all at once (2 draws)
        and each alone at its two ends."""
        out = []
        one = {"mass": 1.0, "added_mass": np.ones(6), "linear_damping": np.ones(6), "quadratic_damping": np.ones(6),
               "weight": 1.0, "buoyancy": 1.0, "cg_offset": np.zeros(3)}
        for sign in (1.0, -1.0):
            out.append({k: (v * 0 + 1.0 + sign * getattr(self, k)) if k != "cg_offset" else
                        np.full(3, sign * self.cg_offset) for k, v in one.items()})
            for k in self.FRACTIONS:
                if getattr(self, k) > 0:
                    alone = {kk: (vv.copy() if isinstance(vv, np.ndarray) else vv) for kk, vv in one.items()}
                    alone[k] = one[k] * 0 + 1.0 + sign * getattr(self, k)
                    out.append(alone)
        return out

    @staticmethod
    def apply(vehicle: VehicleParameters, factors: dict) -> VehicleParameters:
        """The controller's belief about ``vehicle`` for the factors of one draw (:meth:`draw`)."""
        fa = np.asarray(factors["added_mass"], dtype=float)
        root = np.sqrt(fa)
        return dataclasses.replace(
            vehicle, M_RB=vehicle.M_RB * factors["mass"], M_A=vehicle.M_A * np.outer(root, root),
            d_linear=vehicle.d_linear * factors["linear_damping"],
            d_quadratic=vehicle.d_quadratic * factors["quadratic_damping"],
            weight=vehicle.weight * factors["weight"], buoyancy=vehicle.buoyancy * factors["buoyancy"],
            r_g=np.asarray(vehicle.r_g, dtype=float) + factors["cg_offset"],
            name=f"{vehicle.name} (controller model, drawn parameters)")


def gauss_markov(rng: np.random.Generator, n: int, dim: int, std, tau: float, T: float) -> np.ndarray:
    """First-order Gauss-Markov process, started in its stationary distribution.

    b(k+1) = a b(k) + sqrt(1 - a^2) std w(k), a = exp(-T / tau), w ~ N(0, 1):
    stationary standard deviation ``std`` and correlation time ``tau`` [s].
    """
    std = np.asarray(std, dtype=float)
    if n == 0 or not np.any(std > 0):
        return np.zeros((n, dim))
    a = math.exp(-T / tau)
    w = rng.standard_normal((n, dim)) * std * math.sqrt(1.0 - a * a)
    w[0] = rng.standard_normal(dim) * std
    return lfilter([1.0], [1.0, -a], w, axis=0)


@dataclass(frozen=True)
class MeasurementNoise:
    """White noise (and an optional Gauss-Markov bias) on the measured eta and nu.

    Parameters
    ----------
    eta_std, nu_std : float or 6 floats
        Standard deviations of the white noise [m, rad] and [m/s, rad/s], >= 0.
    eta_bias_std, nu_bias_std : float or 6 floats
        Stationary standard deviations of the Gauss-Markov bias, >= 0.
    bias_time_constant : float
        Its correlation time [s], > 0.
    """

    eta_std: object = 0.0
    nu_std: object = 0.0
    eta_bias_std: object = 0.0
    nu_bias_std: object = 0.0
    bias_time_constant: float = 100.0

    def __post_init__(self):
        for name in ("eta_std", "nu_std", "eta_bias_std", "nu_bias_std"):
            object.__setattr__(self, name, _vector(getattr(self, name), 6, "noise", name, low=0.0))
        _positive("noise", "bias_time_constant", self.bias_time_constant, " [s]")

    def sample(self, rng: np.random.Generator, n: int, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Noise on eta and nu for n steps of T [s]: two (n, 6) arrays."""
        eta = rng.standard_normal((n, 6)) * self.eta_std
        nu = rng.standard_normal((n, 6)) * self.nu_std
        eta += gauss_markov(rng, n, 6, self.eta_bias_std, self.bias_time_constant, T)
        nu += gauss_markov(rng, n, 6, self.nu_bias_std, self.bias_time_constant, T)
        return eta, nu


@dataclass(frozen=True)
class Saturation:
    """Actuator limits |tau_i| <= tau_max_i [N, N m], each > 0 (inf for none)."""

    tau_max: object = math.inf

    def __post_init__(self):
        object.__setattr__(self, "tau_max", _vector(self.tau_max, 6, "saturation", "tau_max", low=0.0,
                                                      strict=True, allow_inf=True))


@dataclass(frozen=True)
class OceanCurrent:
    """Current velocity in NED [m/s]: constant ``mean`` plus a Gauss-Markov part.

    Parameters
    ----------
    mean : 3 floats
        Constant current (north, east, down) [m/s].
    std : float or 3 floats
        Stationary standard deviation of the Gauss-Markov part [m/s], >= 0.
    time_constant : float
        Its correlation time [s], > 0.
    """

    mean: object = (0.0, 0.0, 0.0)
    std: object = 0.0
    time_constant: float = 300.0

    def __post_init__(self):
        object.__setattr__(self, "mean", _vector(self.mean, 3, "current", "mean"))
        object.__setattr__(self, "std", _vector(self.std, 3, "current", "std", low=0.0))
        _positive("current", "time_constant", self.time_constant, " [s]")

    def sample(self, rng: np.random.Generator, n: int, T: float) -> np.ndarray:
        """Current velocity in NED for n steps of T [s]: an (n, 3) array [m/s]."""
        return self.mean + gauss_markov(rng, n, 3, self.std, self.time_constant, T)


@dataclass(frozen=True)
class Realism:
    """All realism options of one scenario (each None: off)."""

    uncertainty: ModelUncertainty | None = None
    noise: MeasurementNoise | None = None
    saturation: Saturation | None = None
    current: OceanCurrent | None = None
    seed: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise _invalid("realism", "seed", self.seed, "an integer >= 0")

    def __str__(self) -> str:
        parts = []
        if self.uncertainty is not None:
            u = self.uncertainty
            parts.append(f"model x{u.mass:g} M, x{u.damping:g} D, x{u.restoring:g} g")
        if self.noise is not None:
            n = self.noise
            parts.append(f"noise std eta {n.eta_std.max():g}, nu {n.nu_std.max():g}, bias {max(n.eta_bias_std.max(), n.nu_bias_std.max()):g}")
        if self.saturation is not None:
            parts.append(f"|tau| <= {self.saturation.tau_max.tolist()}")
        if self.current is not None:
            parts.append(f"current {self.current.mean.tolist()} m/s + GM std {self.current.std.max():g}")
        return ("realism: " + "; ".join(parts) + f" (seed {self.seed})") if parts else "no realism options"


@dataclass(frozen=True)
class Distributions:
    """What varies from run to run of a Monte Carlo study (uniform distributions; 0 switches an option off).

    Parameters
    ----------
    uncertainty : float
        Controller model factors on M, D, g drawn independently from U(1 - u, 1 + u), 0 <= u < 1.
    current_speed : float
        Constant current speed drawn from U(0, current_speed) [m/s], horizontal, random heading.
    current_std : float
        Standard deviation of the Gauss-Markov current part [m/s].
    noise_eta, noise_nu : float
        Position [m] / linear velocity [m/s] white-noise std drawn from U(0, value); angles
        and angular rates get a tenth of it [rad, rad/s].
    tau_max : float
        Actuator limit on every DOF [N, N m] (inf: none), fixed.

    Raises
    ------
    ConfigurationError
        For a value out of range; ``field`` is the parameter's name.
    """

    uncertainty: float = 0.1
    current_speed: float = 0.1
    current_std: float = 0.0
    noise_eta: float = 0.0
    noise_nu: float = 0.0
    tau_max: float = math.inf

    def __post_init__(self):
        u = self.uncertainty
        if not (_is_real(u) and 0 <= u < 1):
            raise _invalid("distribution", "uncertainty", u, "0 <= u < 1 (factors in [1-u, 1+u])")
        for name in ("current_speed", "current_std", "noise_eta", "noise_nu"):
            value = getattr(self, name)
            if not (_is_real(value) and math.isfinite(value) and value >= 0):
                raise _invalid("distribution", name, value, "a finite number >= 0")
        if not (_is_real(self.tau_max) and self.tau_max > 0):
            raise _invalid("distribution", "tau_max", self.tau_max, "a number > 0 (inf for none)")

    def draw(self, rng: np.random.Generator, seed: int) -> Realism:
        """The realism options of one run."""
        u = self.uncertainty
        unc = ModelUncertainty(*rng.uniform(1 - u, 1 + u, 3)) if u > 0 else None
        speed, heading = rng.uniform(0, self.current_speed), rng.uniform(-math.pi, math.pi)
        cur = None
        if self.current_speed > 0 or self.current_std > 0:
            cur = OceanCurrent([speed * math.cos(heading), speed * math.sin(heading), 0.0], self.current_std)
        noise = None
        if self.noise_eta > 0 or self.noise_nu > 0:
            se, sn = rng.uniform(0, self.noise_eta), rng.uniform(0, self.noise_nu)
            noise = MeasurementNoise([se] * 3 + [se / 10] * 3, [sn] * 3 + [sn / 10] * 3)
        sat = Saturation(self.tau_max) if math.isfinite(self.tau_max) else None
        return Realism(unc, noise, sat, cur, seed=seed)


def realize(realism: Realism | None, vehicle: VehicleParameters, n_steps: int, T: float) -> dict:
    """Draw the random parts of ``realism`` for a run of n_steps: keyword arguments for
    :func:`auvtrack.sim.engine.simulate` (controller_vehicle, noise_eta, noise_nu, current_ned, tau_max)."""
    if realism is None:
        return {}
    rng = np.random.default_rng(realism.seed)
    kw: dict = {}
    if realism.uncertainty is not None:
        kw["controller_vehicle"] = perturbed_vehicle(vehicle, realism.uncertainty)
    if realism.noise is not None:
        kw["noise_eta"], kw["noise_nu"] = realism.noise.sample(rng, n_steps, T)
    if realism.current is not None:
        kw["current_ned"] = realism.current.sample(rng, n_steps, T)
    if realism.saturation is not None:
        kw["tau_max"] = realism.saturation.tau_max
    return kw
