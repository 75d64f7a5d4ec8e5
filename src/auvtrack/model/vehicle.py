"""Vehicle parameter sets: loading, validation and the construction of M, D, g.

A vehicle file is TOML.  Every number is a table ``{ value, unit, source }`` so
that a reader sees where it came from.  From these inputs auvtrack builds the
model of paper eq. (1) the way Fossen builds his REMUS 100 model:

* the hull is a prolate spheroid with semi-axes a = L/2, b = D/2;
* mass: given, or the water the spheroid displaces, m = 4/3 pi rho a b^2;
* inertia about the CG: given, or the solid spheroid's Ix = 2/5 m b^2,
  Iy = Iz = 1/5 m (a^2 + b^2); moved to the body origin with the parallel-axis
  theorem I_O = I_g - m S(r_g)^2 (Fossen 2011, eq. (3.37));
* rigid-body mass matrix M_RB (Fossen 2011, eq. (3.44)) for any r_g;
* added mass from Lamb's k-factors of the displaced spheroid,
  M_A = diag(m_f k1, m_f k2, m_f k2, r44 Ix, k' Iy_f, k' Iy_f);
* linear damping from time constants and damping ratios, quadratic drag from
  the hull drag coefficient (surge) and strip theory with a crossflow drag
  coefficient (sway, heave, pitch, yaw);
* restoring forces from W = m g and B = buoyancy_ratio * W acting at r_g, r_b.

Explicit ``added_mass``, ``inertia``, ``linear_damping`` and
``quadratic_damping`` entries override the constructions, for vehicles with
identified coefficients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvtrack.errors import VehicleFileError
from auvtrack.model.hydrodynamics import HydroOptions, hydro_from_dict
from auvtrack.model.shipped import shipped_file, shipped_names
from auvtrack.model.thrusters import DOF_NAMES, allocation_matrix, thrusters_from_list, unproducible_dofs
from auvtrack.model.torpedo import Propeller, fins_from_list, propeller_from_dict

__all__ = [
    "VehicleParameters",
    "load_vehicle",
    "vehicle_from_dict",
    "shipped_vehicles",
    "skew",
    "rigid_body_mass_matrix",
    "lamb_k_factors",
]

#: largest vehicle TOML file read [bytes] (a vehicle file is a few kB)
MAX_VEHICLE_FILE_BYTES = 1_000_000


# name -> (unit, shape (None = scalar), rule, required)
#   rule: "pos" > 0, "nonneg" >= 0, "any" finite
_FIELDS: dict[str, tuple[str, int | None, str, bool]] = {
    "length": ("m", None, "pos", False),
    "diameter": ("m", None, "pos", False),
    "rho": ("kg/m^3", None, "pos", True),
    "gravity": ("m/s^2", None, "pos", True),
    "mass": ("kg", None, "pos", False),
    "r_g": ("m", 3, "any", True),
    "r_b": ("m", 3, "any", True),
    "buoyancy_ratio": ("1", None, "pos", False),
    "displaced_volume": ("m^3", None, "pos", False),
    "inertia": ("kg m^2", 3, "pos", False),
    "roll_added_inertia_factor": ("1", None, "nonneg", False),
    "surge_time_constant": ("s", None, "pos", False),
    "sway_time_constant": ("s", None, "pos", False),
    "heave_time_constant": ("s", None, "pos", False),
    "roll_damping_ratio": ("1", None, "pos", False),
    "pitch_damping_ratio": ("1", None, "pos", False),
    "yaw_time_constant": ("s", None, "pos", False),
    "hull_drag_coefficient": ("1", None, "nonneg", False),
    "crossflow_drag_coefficient": ("1", None, "nonneg", False),
    "added_mass": ("kg, kg m^2", 6, "nonneg", False),
    "linear_damping": ("N s/m, N m s/rad", 6, "nonneg", False),
    "quadratic_damping": ("N s^2/m^2, N m s^2/rad^2", 6, "nonneg", False),
}
_RULE_TEXT = {"pos": "> 0", "nonneg": ">= 0", "any": "finite"}
# Needed unless the explicit override of the same group is given.
_ADDED_MASS_INPUTS = ("roll_added_inertia_factor",)
_LINEAR_INPUTS = (
    "surge_time_constant", "sway_time_constant", "heave_time_constant",
    "roll_damping_ratio", "pitch_damping_ratio", "yaw_time_constant",
)
_QUADRATIC_INPUTS = ("hull_drag_coefficient", "crossflow_drag_coefficient")
# The spheroid hull: needed when mass, inertia, added mass or quadratic damping are built from it.
_HULL_INPUTS = ("length", "diameter")
_TOP_LEVEL = ("schema", "name", "description", "parameters", "thrusters", "uncontrolled_dofs", "hydrodynamics", "fins", "propeller")


@dataclass(frozen=True)
class VehicleParameters:
    """A validated vehicle: the matrices of paper eq. (1) and where they came from.

    Attributes
    ----------
    name : str
    mass : float
        Rigid-body mass m [kg].
    weight, buoyancy : float
        W = m g and B [N].
    r_g, r_b : ndarray, shape (3,)
        Centres of gravity and buoyancy relative to the body origin [m].
    M_RB, M_A : ndarray, shape (6, 6)
        Rigid-body and added mass matrices; M = M_RB + M_A.
    d_linear, d_quadratic : ndarray, shape (6,)
        D(nu) = diag(d_linear + d_quadratic * |nu|) [N s/m, N m s/rad] and
        [N s^2/m^2, N m s^2/rad^2].
    inputs : dict
        The file's entries ``{name: {value, unit, source}}``.
    thrusters : tuple of Thruster
        The ``[[thrusters]]`` of the file (:mod:`auvtrack.model.thrusters`); empty for a
        vehicle driven by its generalized force directly.
    uncontrolled_dofs : tuple of int
        DOFs (0..5) the thrusters are not meant to produce.
    hydrodynamics : HydroOptions or None
        The file's ``[hydrodynamics]`` model options (:mod:`auvtrack.model.hydrodynamics`);
        None: the model of the paper.
    fins, propeller : tuple of Fin, Propeller or None
        A torpedo's ``[[fins]]`` and ``[propeller]`` (:mod:`auvtrack.model.torpedo`).
    """

    name: str
    description: str
    mass: float
    gravity: float
    weight: float
    buoyancy: float
    r_g: np.ndarray
    r_b: np.ndarray
    M_RB: np.ndarray
    M_A: np.ndarray
    d_linear: np.ndarray
    d_quadratic: np.ndarray
    inputs: dict = field(default_factory=dict, repr=False)
    thrusters: tuple = ()
    uncontrolled_dofs: tuple = ()
    hydrodynamics: HydroOptions | None = None
    fins: tuple = ()
    propeller: Propeller | None = None

    @property
    def B(self) -> np.ndarray:
        """The thrusters' allocation matrix (6 x n, :func:`~auvtrack.model.thrusters.allocation_matrix`); 6 x 0 without."""
        return allocation_matrix(self.thrusters)

    @property
    def torpedo(self) -> bool:
        """Whether the vehicle is driven by fins and a propeller (:mod:`auvtrack.model.torpedo`)."""
        return self.propeller is not None

    @property
    def M(self) -> np.ndarray:
        """System inertia matrix M = M_RB + M_A (paper eq. (1))."""
        return self.M_RB + self.M_A


def skew(a) -> np.ndarray:
    """Skew-symmetric cross-product matrix S(a), S(a) b = a x b (Fossen 2011, eq. (2.9))."""
    a = np.asarray(a, dtype=float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rigid_body_mass_matrix(mass: float, r_g, inertia_cg) -> np.ndarray:
    """M_RB about the body origin for a CG at r_g (Fossen 2011, eq. (3.44)).

    Parameters
    ----------
    mass : float
        m [kg].
    r_g : array_like, shape (3,)
        Centre of gravity relative to the body origin [m].
    inertia_cg : array_like, shape (3,) or (3, 3)
        Inertia about the CG [kg m^2] (diagonal or full tensor).
    """
    I_g = np.asarray(inertia_cg, dtype=float)
    if I_g.shape == (3,):
        I_g = np.diag(I_g)
    S = skew(r_g)
    I_o = I_g - mass * S @ S  # parallel-axis theorem, Fossen (2011) eq. (3.37)
    I_o = 0.5 * (I_o + I_o.T)  # exactly symmetric, whatever the rounding of S @ S
    M = np.zeros((6, 6))
    M[:3, :3] = mass * np.eye(3)
    M[:3, 3:] = -mass * S
    M[3:, :3] = mass * S
    M[3:, 3:] = I_o
    return M


def lamb_k_factors(a: float, b: float) -> tuple[float, float, float]:
    """Lamb's k-factors (k1, k2, k') of a prolate spheroid with semi-axes a > b.

    Returns the added-mass ratios in surge, sway/heave and pitch/yaw (Lamb 1932;
    Fossen 2011, section 6.3 and his REMUS 100 model).
    """
    if not a > b > 0:
        raise VehicleFileError(f"Lamb's k-factors need a prolate spheroid, semi-axes a > b > 0; got a = {a}, b = {b}",
                               field="b" if a > b else "a")
    e = math.sqrt(1.0 - (b / a) ** 2)
    log_term = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * log_term - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * log_term
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_prime = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    return k1, k2, k_prime


def _validate_entry(origin: str, name: str, entry) -> np.ndarray | float:
    unit, shape, rule, _ = _FIELDS[name]
    where = f"{origin}: field parameters.{name}"
    if not isinstance(entry, dict):
        raise VehicleFileError(f"{where} must be a table {{ value = ..., unit = \"{unit}\", source = \"...\" }}, got {entry!r}",
                               field=f"parameters.{name}")
    unknown = set(entry) - {"value", "unit", "source"}
    if unknown:
        raise VehicleFileError(f"{where} has unknown keys {sorted(unknown)}; allowed: value, unit, source",
                               field=f"parameters.{name}")
    for key in ("value", "unit", "source"):
        if key not in entry:
            raise VehicleFileError(f"{where} is missing '{key}'", field=f"parameters.{name}")
    if entry["unit"] != unit:
        raise VehicleFileError(f"{where} has unit {entry['unit']!r}; expected {unit!r}", field=f"parameters.{name}")
    if not isinstance(entry["source"], str) or not entry["source"].strip():
        raise VehicleFileError(f"{where}: 'source' must be a non-empty text saying where the number comes from",
                               field=f"parameters.{name}")
    value = entry["value"]
    items = value if isinstance(value, list) else [value]
    if (shape is None) == isinstance(value, list) or (shape is not None and len(items) != shape):
        want = "one number" if shape is None else f"a list of {shape} numbers"
        raise VehicleFileError(f"{where}: value {value!r} must be {want}", field=f"parameters.{name}")
    for x in items:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise VehicleFileError(f"{where}: value {value!r} is not numeric; expected {'a number' if shape is None else f'{shape} numbers'}",
                                   field=f"parameters.{name}")
        if not math.isfinite(x):
            raise VehicleFileError(f"{where}: value {x!r} is not finite", field=f"parameters.{name}")
        if (rule == "pos" and not x > 0) or (rule == "nonneg" and not x >= 0):
            raise VehicleFileError(f"{where}: value {x!r} must be {_RULE_TEXT[rule]}", field=f"parameters.{name}")
    return float(value) if shape is None else np.array(items, dtype=float)


def _thruster_set(data: dict, origin: str, base_dir) -> tuple[tuple, tuple]:
    """The ``[[thrusters]]`` and ``uncontrolled_dofs`` of a vehicle file, checked for the DOFs they produce."""
    dofs = data.get("uncontrolled_dofs", [])
    if not isinstance(dofs, list) or not all(d in DOF_NAMES for d in dofs) or len(set(dofs)) != len(dofs):
        raise VehicleFileError(f"{origin}: field uncontrolled_dofs = {dofs!r}; allowed: a list of distinct names from "
                               f"{', '.join(DOF_NAMES)}", field="uncontrolled_dofs")
    if "thrusters" not in data:
        if dofs:
            raise VehicleFileError(f"{origin}: field uncontrolled_dofs needs [[thrusters]]", field="uncontrolled_dofs")
        return (), ()
    thrusters = thrusters_from_list(data["thrusters"], origin, base_dir)
    skip = tuple(DOF_NAMES.index(d) for d in dofs)
    rows = [i for i in range(6) if i not in skip]
    missing = unproducible_dofs(allocation_matrix(thrusters)[rows])
    if missing:
        names = [DOF_NAMES[rows[i]] for i in missing]
        raise VehicleFileError(f"{origin}: field thrusters: the thrusters cannot produce {' and '.join(names)} independently "
                               f"(the allocation matrix B has rank {np.linalg.matrix_rank(allocation_matrix(thrusters)[rows])} "
                               f"for {len(rows)} controlled DOFs); move or turn a thruster, or declare "
                               f"uncontrolled_dofs = {names!r}", field=f"thrusters.{names[0]}")
    return thrusters, tuple(sorted(skip))


def _vehicle_from_dict(data: dict, origin: str, base_dir=None) -> VehicleParameters:
    """The body of :func:`vehicle_from_dict` (which adds the overflow guard)."""
    if not isinstance(data, dict):
        raise VehicleFileError(f"{origin}: expected a TOML table at the top level", field="data")
    unknown = set(data) - set(_TOP_LEVEL)
    if unknown:
        raise VehicleFileError(f"{origin}: unknown top-level keys {sorted(unknown)}; allowed: {', '.join(_TOP_LEVEL)}",
                               field=sorted(unknown)[0])
    if data.get("schema") != 1:
        raise VehicleFileError(f"{origin}: field schema = {data.get('schema')!r}; expected schema = 1", field="schema")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise VehicleFileError(f"{origin}: field name must be a non-empty string, got {name!r}", field="name")
    params = data.get("parameters")
    if not isinstance(params, dict):
        raise VehicleFileError(f"{origin}: missing table [parameters]", field="parameters")
    unknown = set(params) - set(_FIELDS)
    if unknown:
        raise VehicleFileError(f"{origin}: unknown fields {['parameters.' + k for k in sorted(unknown)]}; allowed: {sorted(_FIELDS)}",
                               field=f"parameters.{sorted(unknown)[0]}")
    v = {k: _validate_entry(origin, k, e) for k, e in params.items()}

    needed = [k for k, spec in _FIELDS.items() if spec[3]]
    if "added_mass" not in v:
        needed += _ADDED_MASS_INPUTS
    if "linear_damping" not in v:
        needed += _LINEAR_INPUTS
    if "quadratic_damping" not in v:
        needed += _QUADRATIC_INPUTS
    if not {"mass", "inertia", "added_mass", "quadratic_damping"} <= set(v):
        needed += _HULL_INPUTS                      # the spheroid hull builds what is not given
    if "displaced_volume" not in v:
        needed.append("buoyancy_ratio")
    elif "buoyancy_ratio" in v:
        raise VehicleFileError(f"{origin}: fields parameters.buoyancy_ratio and parameters.displaced_volume both give "
                               "the buoyancy; give one", field="parameters.buoyancy_ratio")
    for k in needed:
        if k not in v:
            raise VehicleFileError(f"{origin}: missing field parameters.{k} (unit {_FIELDS[k][0]!r})",
                                   field=f"parameters.{k}")

    thrusters, uncontrolled = _thruster_set(data, origin, base_dir)
    rho, g = v["rho"], v["gravity"]
    hydro = hydro_from_dict(data["hydrodynamics"], rho, origin) if "hydrodynamics" in data else None
    fins = fins_from_list(data["fins"], origin) if "fins" in data else ()
    propeller = propeller_from_dict(data["propeller"], origin) if "propeller" in data else None
    if (fins or propeller is not None) and thrusters:
        raise VehicleFileError(f"{origin}: fields thrusters and fins/propeller: a vehicle has thrusters or a torpedo's "
                               "fins and propeller, not both", field="fins" if fins else "propeller")
    if bool(fins) != (propeller is not None):
        missing = "propeller" if fins else "fins"
        raise VehicleFileError(f"{origin}: field {missing} is missing: a torpedo needs [[fins]] and a [propeller]",
                               field=missing)
    hull = "length" in v and "diameter" in v
    if hull:
        L, D = v["length"], v["diameter"]
        a, b = L / 2.0, D / 2.0
        if not a > b:
            raise VehicleFileError(f"{origin}: fields parameters.length = {L} and parameters.diameter = {D}: the hull is a prolate spheroid and needs length > diameter",
                                   field="parameters.length")
        m_fluid = 4.0 / 3.0 * math.pi * rho * a * b**2  # water displaced by the spheroid [kg]
    else:
        a = b = m_fluid = math.nan                     # no hull: every construction from it is given explicitly
    m = v.get("mass", m_fluid)
    inertia_cg = v.get("inertia", np.array([2.0 / 5.0 * m * b**2, 1.0 / 5.0 * m * (a**2 + b**2), 1.0 / 5.0 * m * (a**2 + b**2)]))
    r_g, r_b = v["r_g"], v["r_b"]
    M_RB = rigid_body_mass_matrix(m, r_g, inertia_cg)

    if "added_mass" in v:
        M_A = np.diag(v["added_mass"])
    else:
        k1, k2, kp = lamb_k_factors(a, b)
        Iy_fluid = 1.0 / 5.0 * m_fluid * (a**2 + b**2)
        M_A = np.diag([m_fluid * k1, m_fluid * k2, m_fluid * k2,
                       v["roll_added_inertia_factor"] * inertia_cg[0], kp * Iy_fluid, kp * Iy_fluid])
    M = M_RB + M_A
    W = m * g
    B = rho * g * v["displaced_volume"] if "displaced_volume" in v else v["buoyancy_ratio"] * W

    if "linear_damping" in v:
        d_lin = v["linear_damping"]
    else:
        bg = r_g[2] - r_b[2]  # metacentric height: CG below CB is positive
        if not bg > 0:
            raise VehicleFileError(
                f"{origin}: fields parameters.r_g, parameters.r_b: roll and pitch damping from damping ratios need the "
                f"centre of gravity below the centre of buoyancy (r_g[2] - r_b[2] > 0), got {bg:g} m; give "
                "parameters.linear_damping instead", field="parameters.r_g")
        w_roll = math.sqrt(W * bg / M[3, 3])
        w_pitch = math.sqrt(W * bg / M[4, 4])
        d_lin = np.array([
            M[0, 0] / v["surge_time_constant"],
            M[1, 1] / v["sway_time_constant"],
            M[2, 2] / v["heave_time_constant"],
            2.0 * v["roll_damping_ratio"] * w_roll * M[3, 3],
            2.0 * v["pitch_damping_ratio"] * w_pitch * M[4, 4],
            M[5, 5] / v["yaw_time_constant"],
        ])
    if "quadratic_damping" in v:
        d_quad = v["quadratic_damping"]
    else:
        cd, cc = v["hull_drag_coefficient"], v["crossflow_drag_coefficient"]
        surge = 0.5 * rho * cd * math.pi * b**2               # frontal area pi b^2
        cross = 0.5 * rho * cc * math.pi * a * b              # side profile of the spheroid
        rot = 0.5 * rho * cc * 8.0 / 15.0 * b * a**4          # strip integral of 2 b(x) |x|^3
        d_quad = np.array([surge, cross, cross, 0.0, rot, rot])

    built = {"M": M, "linear damping": np.asarray(d_lin, dtype=float), "quadratic damping": np.asarray(d_quad, dtype=float),
             "weight W": np.array([W]), "buoyancy B": np.array([B])}
    for what, arr in built.items():
        if not np.all(np.isfinite(arr)):
            raise VehicleFileError(f"{origin}: the {what} built from the parameters is not finite; "
                                   "check the magnitudes of length, diameter, mass, r_g and r_b", field="parameters")
    if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
        raise VehicleFileError(f"{origin}: the mass matrix M built from these parameters is not positive definite; "
                               "check mass, inertia, r_g and added_mass", field="parameters")
    return VehicleParameters(
        name=name, description=str(data.get("description", "")), mass=float(m), gravity=g,
        weight=W, buoyancy=B, r_g=r_g, r_b=r_b, M_RB=M_RB, M_A=M_A,
        d_linear=np.asarray(d_lin, dtype=float), d_quadratic=np.asarray(d_quad, dtype=float),
        inputs={k: dict(params[k]) for k in params}, thrusters=thrusters, uncontrolled_dofs=uncontrolled,
        hydrodynamics=hydro, fins=fins, propeller=propeller,
    )


def vehicle_from_dict(data: dict, origin: str = "<vehicle>", base_dir=None) -> VehicleParameters:
    """Validate a parsed vehicle file and build its model matrices.

    Parameters
    ----------
    data : dict
        The parsed TOML document (keys ``schema``, ``name``, ``description``,
        ``parameters``).
    origin : str
        Where the data came from, used in error messages.

    Raises
    ------
    VehicleFileError
        For a missing, unknown, non-numeric, negative or non-finite field, or
        parameters whose model overflows or is not positive definite; the message
        names the file and the field.
    """
    try:
        with np.errstate(all="ignore"):  # overflow is reported below, as an error naming the fields
            return _vehicle_from_dict(data, origin, base_dir)
    except (OverflowError, ZeroDivisionError) as exc:
        raise VehicleFileError(f"{origin}: the model built from these parameters overflows ({exc}); "
                               "check the magnitudes of length, diameter and mass", field="parameters") from None


def shipped_vehicles() -> list[str]:
    """Names of the vehicle files that ship with auvtrack."""
    return shipped_names("vehicles")


def load_vehicle(name_or_path: str | Path) -> VehicleParameters:
    """Load a shipped vehicle by name (``"paper-auv"``, ``"remus100"``) or a TOML file by path.

    Raises
    ------
    VehicleFileError
        If the name is unknown, the file cannot be read or parsed, or a field is invalid.
    """
    from auvtrack.model.datafile import parse_toml, read_toml

    text_origin = str(name_or_path)
    path = Path(name_or_path)

    def error(message: str, key: str) -> VehicleFileError:
        return VehicleFileError(message, field=key or "name_or_path")

    if path.suffix != ".toml" and not path.exists():
        if str(name_or_path) not in shipped_vehicles():
            raise VehicleFileError(f"unknown vehicle {name_or_path!r}; shipped: {shipped_vehicles()}, or give a path to a .toml file",
                                   field="name_or_path")
        data = parse_toml(shipped_file("vehicles", str(name_or_path)).read_text(encoding="utf-8"), text_origin, error)
    else:
        data = read_toml(path, "vehicle file", error, MAX_VEHICLE_FILE_BYTES)
    return vehicle_from_dict(data, origin=text_origin, base_dir=None if path.suffix != ".toml" else path.parent)
