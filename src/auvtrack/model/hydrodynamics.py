"""Hydrodynamic model options of a vehicle file: the terms of Fossen's REMUS 100 model.

The model of paper eq. (1) has C(nu) from M and a diagonal D(nu).  Fossen's
published REMUS 100 model (Python Vehicle Simulator, ``vehicles/remus100.py``;
MSS, ``remus100.m``; Fossen 2021, sections 8.4 and 10.3) adds terms a torpedo
hull needs.  A vehicle file turns each on in its ``[hydrodynamics]`` table, with
its source:

``rigid_body_coriolis = "relative"``
    C_RB is evaluated on the velocity relative to the current, nu_r = nu - nu_c,
    and nu_dot = nu_c_dot + M^-1 (tau - C(nu_r) nu_r - D(nu_r) nu_r - g), with
    nu_c_dot = nu_c x omega the rate of a current constant in NED seen from the
    rotating body (Fossen 2021, eq. (10.7) and Property 10.1).  ``"absolute"``
    (the default) is the form of the paper: C_RB(nu) nu, no nu_c_dot.
``added_mass_coriolis_omit = ["surge-pitch", ...]``
    Pairs (i, j) whose entries C_A[i, j] and C_A[j, i] are zero.  Fossen zeroes
    the Munk moments in pitch and yaw and the pitch-heave terms ("they can
    destabilize the model if quadratic rotational damping is missing").
``[hydrodynamics.linear_damping_decay]``
    D_lin[i] exp(-rate U_r) for the listed DOFs, U_r = |nu_r[0:3]|: linear damping
    that vanishes at speed, where drag and lift dominate.
``[hydrodynamics.lift]``
    Hull lift and drag by the angle of attack alpha = atan2(w_r, u_r) of a "wing"
    of span b and area S (Beard & McLain 2012, as Fossen's ``forceLiftDrag``):
    CL = CL_alpha alpha, CL_alpha = pi AR / (1 + sqrt(1 + (AR/2)^2)), AR = b^2 / S,
    CD = CD_0 + CL^2 / (pi e AR); F = 1/2 rho U_r^2 S (CD, CL), turned from the flow
    axes into surge and heave.
``[hydrodynamics.crossflow]``
    Cross-flow drag by strip theory along the hull (Fossen's ``crossFlowDrag``):
    n + 1 strips of width dx = L / n at x = -L/2, -L/2 + dx, ..., L/2, each with
    the 2-D drag 1/2 rho T Cd_2D |v_x| v_x dx of its local velocity v_x = v_r + x r
    (horizontal plane: sway force and yaw moment) and w_r - x q (vertical plane:
    heave force and pitch moment).

With no ``[hydrodynamics]`` table a vehicle is the model of the paper exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvtrack.errors import VehicleFileError
from auvtrack.model.entries import measured, reject_unknown, require_source

__all__ = ["HydroOptions", "hydro_from_dict", "pack_hydro", "HYDRO_SIZE", "COUPLING_PAIRS"]

DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: the added-mass Coriolis pairs a file may omit, by name -> (i, j)
COUPLING_PAIRS = {f"{DOFS[i]}-{DOFS[j]}": (i, j) for i in range(6) for j in range(6) if i < j}

# layout of the packed option vector the compiled kernels read
H_ON, H_RELATIVE = 0, 1
H_DECAY_RATE, H_DECAY_DOF = 2, 3                       # 3..8: one flag per DOF
H_LIFT, H_LIFT_RHO, H_LIFT_S, H_LIFT_CD0, H_LIFT_CLA, H_LIFT_K = 9, 10, 11, 12, 13, 14
H_CF_H, H_CF_V, H_CF_RHO, H_CF_L, H_CF_T, H_CF_CD, H_CF_N = 15, 16, 17, 18, 19, 20, 21
HYDRO_SIZE = 22

_TOP = {"source", "rigid_body_coriolis", "added_mass_coriolis_omit", "linear_damping_decay", "lift", "crossflow"}


@dataclass(frozen=True)
class HydroOptions:
    """The ``[hydrodynamics]`` of a vehicle file (see the module notes); None entries are off.

    Attributes
    ----------
    relative_rigid_body : bool
    omit_pairs : tuple of (int, int)
    decay : (rate [s/m], dofs) or None
    lift : dict (span [m], area [m^2], parasitic_drag_coefficient, oswald_efficiency) or None
    crossflow : dict (length [m], width [m], drag_coefficient, strips, planes) or None
    source : str
    rho : float
        The water density of the vehicle file [kg/m^3], for the lift and cross-flow forces.
    """

    relative_rigid_body: bool = False
    omit_pairs: tuple = ()
    decay: tuple | None = None
    lift: dict | None = None
    crossflow: dict | None = None
    source: str = ""
    rho: float = 1025.0

    @property
    def lift_slope(self) -> float:
        """CL_alpha = pi AR / (1 + sqrt(1 + (AR/2)^2)), AR = b^2 / S [1/rad]."""
        AR = self.lift["span"] ** 2 / self.lift["area"]
        return math.pi * AR / (1.0 + math.sqrt(1.0 + (AR / 2.0) ** 2))


def _names(origin: str, where: str, value, allowed) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(x, str) and x in allowed for x in value) \
            or len(set(value)) != len(value):
        raise VehicleFileError(f"{origin}: field {where} = {value!r}; allowed: a list of distinct names from "
                               f"{', '.join(allowed)}", field=where)
    return value


def hydro_from_dict(data, rho: float, origin: str = "<vehicle>") -> HydroOptions:
    """Validate the ``[hydrodynamics]`` table of a vehicle file.

    Raises
    ------
    VehicleFileError
        Naming the key (``hydrodynamics.lift.area``) and what is allowed.
    """
    where = "hydrodynamics"
    if not isinstance(data, dict):
        raise VehicleFileError(f"{origin}: field {where} must be a table", field=where)
    reject_unknown(origin, where, data, _TOP)
    source = require_source(origin, where, data)
    rb = data.get("rigid_body_coriolis", "absolute")
    if rb not in ("absolute", "relative"):
        raise VehicleFileError(f"{origin}: field {where}.rigid_body_coriolis = {rb!r}; allowed: 'absolute', 'relative'",
                               field=f"{where}.rigid_body_coriolis")
    omit = _names(origin, f"{where}.added_mass_coriolis_omit", data.get("added_mass_coriolis_omit", []),
                  list(COUPLING_PAIRS))
    decay = None
    if "linear_damping_decay" in data:
        w = f"{where}.linear_damping_decay"
        t = data["linear_damping_decay"]
        if not isinstance(t, dict):
            raise VehicleFileError(f"{origin}: field {w} must be a table", field=w)
        reject_unknown(origin, w, t, {"rate", "dofs", "source"})
        require_source(origin, w, t)
        for key in ("rate", "dofs"):
            if key not in t:
                raise VehicleFileError(f"{origin}: field {w}.{key} is missing", field=f"{w}.{key}")
        rate = measured(origin, f"{w}.rate", t["rate"], "s/m", rule="nonneg")
        decay = (rate, tuple(DOFS.index(d) for d in _names(origin, f"{w}.dofs", t["dofs"], DOFS)))
    lift = None
    if "lift" in data:
        w = f"{where}.lift"
        t = data["lift"]
        keys = {"span": "m", "area": "m^2", "parasitic_drag_coefficient": "1", "oswald_efficiency": "1"}
        lift = _table(origin, w, t, keys)
    crossflow = None
    if "crossflow" in data:
        w = f"{where}.crossflow"
        t = data["crossflow"]
        keys = {"length": "m", "width": "m", "drag_coefficient": "1"}
        crossflow = _table(origin, w, t, keys, extra={"strips", "planes"})
        strips = t.get("strips", 20)
        if isinstance(strips, bool) or not isinstance(strips, int) or not 1 <= strips <= 1000:
            raise VehicleFileError(f"{origin}: field {w}.strips = {strips!r}; allowed: an integer from 1 to 1000",
                                   field=f"{w}.strips")
        crossflow["strips"] = strips
        crossflow["planes"] = tuple(_names(origin, f"{w}.planes", t.get("planes", ["horizontal", "vertical"]),
                                           ["horizontal", "vertical"]))
        if not crossflow["planes"]:
            raise VehicleFileError(f"{origin}: field {w}.planes is empty; allowed: 'horizontal', 'vertical' or both",
                                   field=f"{w}.planes")
    return HydroOptions(rb == "relative", tuple(COUPLING_PAIRS[p] for p in omit), decay, lift, crossflow, source,
                        float(rho))


def _table(origin: str, where: str, t, keys: dict, extra=frozenset()) -> dict:
    if not isinstance(t, dict):
        raise VehicleFileError(f"{origin}: field {where} must be a table", field=where)
    reject_unknown(origin, where, t, set(keys) | {"source"} | set(extra))
    require_source(origin, where, t)
    out = {}
    for key, unit in keys.items():
        if key not in t:
            raise VehicleFileError(f"{origin}: field {where}.{key} is missing (unit {unit!r})", field=f"{where}.{key}")
        out[key] = measured(origin, f"{where}.{key}", t[key], unit, rule="nonneg" if "drag" in key else "pos")
    return out


def pack_hydro(h: HydroOptions | None) -> tuple[np.ndarray, np.ndarray]:
    """(option vector, C_A keep mask 6x6) for the compiled kernels; all off (zeros, ones) for None."""
    vec = np.zeros(HYDRO_SIZE)
    keep = np.ones((6, 6))
    if h is None:
        return vec, keep
    vec[H_ON] = 1.0
    vec[H_RELATIVE] = 1.0 if h.relative_rigid_body else 0.0
    for i, j in h.omit_pairs:
        keep[i, j] = keep[j, i] = 0.0
    if h.decay is not None:
        vec[H_DECAY_RATE] = h.decay[0]
        for i in h.decay[1]:
            vec[H_DECAY_DOF + i] = 1.0
    if h.lift is not None:
        AR = h.lift["span"] ** 2 / h.lift["area"]
        vec[H_LIFT] = 1.0
        vec[H_LIFT_RHO] = h.rho
        vec[H_LIFT_S] = h.lift["area"]
        vec[H_LIFT_CD0] = h.lift["parasitic_drag_coefficient"]
        vec[H_LIFT_CLA] = h.lift_slope
        vec[H_LIFT_K] = 1.0 / (math.pi * h.lift["oswald_efficiency"] * AR)
    if h.crossflow is not None:
        cf = h.crossflow
        vec[H_CF_H] = 1.0 if "horizontal" in cf["planes"] else 0.0
        vec[H_CF_V] = 1.0 if "vertical" in cf["planes"] else 0.0
        vec[H_CF_RHO] = h.rho
        vec[H_CF_L] = cf["length"]
        vec[H_CF_T] = cf["width"]
        vec[H_CF_CD] = cf["drag_coefficient"]
        vec[H_CF_N] = float(cf["strips"])
    return vec, keep
