"""``auvtrack vehicle [NAME|FILE]``: show a vehicle's model matrices and where each input came from.

Without an argument it lists the shipped vehicles: name, mass and one-line description.
For a vehicle with thrusters it also shows the thruster table (position, direction,
limits at the battery voltage, lag), the allocation matrix B and the largest force
and moment the thrusters give per DOF alone.  ``--json`` prints the model as data.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

from auvtrack.errors import ConfigurationError

__all__ = ["add_parser", "run", "list_vehicles", "model_json"]


def add_parser(sub) -> None:
    """Register ``auvtrack vehicle [NAME|FILE]``."""
    p = sub.add_parser("vehicle", help="list the shipped vehicles, or show one's M, D, g parameters and their sources",
                       description="Without an argument, list the shipped vehicles. With a shipped vehicle's name "
                                   "or a TOML vehicle file, print its model and the source of every input.")
    p.add_argument("vehicle", nargs="?", default=None,
                   help="shipped vehicle name or path to a .toml vehicle file (omit it to list the shipped vehicles)")
    p.add_argument("--json", action="store_true",
                   help="print the model as JSON: M, D_linear, D_quadratic, weight_N, buoyancy_N, r_g, r_b, "
                        "thrusters and B")
    p.add_argument("--voltage", type=float, default=16.0,
                   help="battery voltage [V] for the thrusters' limits (default 16; within the thrust curve's range)")
    p.set_defaults(func=run)


def list_vehicles() -> str:
    """The shipped vehicles, one a line: name, mass [kg] and description."""
    from auvtrack.model.vehicle import load_vehicle, shipped_vehicles

    vehicles = [load_vehicle(name) for name in shipped_vehicles()]
    width = max(len(v.name) for v in vehicles)
    lines = [f"{'name':<{width}}  {'mass [kg]':>10}  description"]
    lines += [f"{v.name:<{width}}  {v.mass:>10.3f}  {' '.join(v.description.split())}" for v in vehicles]
    lines.append("auvtrack vehicle NAME shows one; auvtrack vehicle FILE.toml loads your own.")
    return "\n".join(lines)


def model_json(v, voltage: float = 16.0) -> dict:
    """The model of vehicle ``v`` as plain data (the keys of ``auvtrack vehicle NAME --json``)."""
    from auvtrack.model.thrusters import DOF_NAMES, thrust_limits

    limits = thrust_limits(v.thrusters, voltage)
    return {
        "name": v.name, "M": v.M.tolist(), "D_linear": v.d_linear.tolist(), "D_quadratic": v.d_quadratic.tolist(),
        "weight_N": float(v.weight), "buoyancy_N": float(v.buoyancy), "r_g": v.r_g.tolist(), "r_b": v.r_b.tolist(),
        "thrusters": [{"name": t.name, "position_m": t.position.tolist(), "direction": t.direction.tolist(),
                       "curve": t.curve.name, "time_constant_s": t.time_constant, "pwm_min_us": t.pwm_min,
                       "pwm_max_us": t.pwm_max, "neutral_us": t.curve.neutral_us, "voltage_V": voltage,
                       "f_min_N": float(lo), "f_max_N": float(hi)}
                      for t, (lo, hi) in zip(v.thrusters, limits)],
        "B": v.B.tolist(),
        "uncontrolled_dofs": [DOF_NAMES[i] for i in v.uncontrolled_dofs],
        "hydrodynamics": _hydro_json(v.hydrodynamics),
        "fins": [{"name": f.name, "force": "sway" if f.force == 1 else "heave", "x_m": f.x, "area_m2": f.area,
                  "lift_coefficient_per_rad": f.lift_coefficient, "max_angle_deg": math.degrees(f.max_angle),
                  "max_rate_deg_s": math.degrees(f.max_rate), "time_constant_s": f.time_constant} for f in v.fins],
        "propeller": None if v.propeller is None else dataclasses.asdict(v.propeller),
    }


def _hydro_json(h) -> dict | None:
    """The ``[hydrodynamics]`` options as plain data (None without)."""
    if h is None:
        return None
    from auvtrack.model.hydrodynamics import DOFS
    return {
        "rigid_body_coriolis": "relative" if h.relative_rigid_body else "absolute",
        "added_mass_coriolis_omit": [f"{DOFS[i]}-{DOFS[j]}" for i, j in h.omit_pairs],
        "linear_damping_decay": None if h.decay is None else {"rate_s_per_m": h.decay[0],
                                                              "dofs": [DOFS[i] for i in h.decay[1]]},
        "lift": None if h.lift is None else {**h.lift, "lift_slope_per_rad": h.lift_slope},
        "crossflow": None if h.crossflow is None else {**h.crossflow, "planes": list(h.crossflow["planes"])},
        "source": h.source,
    }


def _print_torpedo(v) -> None:
    h = _hydro_json(v.hydrodynamics)
    if h is not None:
        print(f"hydrodynamics ({h['source']}):")
        for key, value in h.items():
            if key != "source" and value:
                print(f"  {key}: {value}")
    if v.fins:
        print("fins (angle limit, rate limit, lag):")
        for f in v.fins:
            print(f"  {f.name:<14} {'rudder (sway, yaw)' if f.force == 1 else 'stern plane (heave, pitch)':<27} "
                  f"x = {f.x:6.3f} m  A = {f.area:.5f} m^2  CL_delta = {f.lift_coefficient:g}/rad  "
                  f"+-{math.degrees(f.max_angle):g} deg  {math.degrees(f.max_rate):g} deg/s  {f.time_constant:g} s")
    if v.propeller is not None:
        p = v.propeller
        print(f"propeller: D = {p.diameter:g} m, KT = {p.kt_0:g} -> {p.kt_max:g} and KQ = {p.kq_0:g} -> {p.kq_max:g} "
              f"at J = 0 -> {p.advance_ratio_max:g}, t = {p.thrust_deduction:g}, w = {p.wake_fraction:g}, "
              f"+-{p.max_rpm:g} rpm, lag {p.time_constant:g} s")


def _print_thrusters(v, voltage: float) -> None:
    from auvtrack.control.allocation import attainable
    from auvtrack.model.thrusters import DOF_NAMES, thrust_limits

    limits = thrust_limits(v.thrusters, voltage)
    width = max(len(t.name) for t in v.thrusters)
    print(f"thrusters (limits at {voltage:g} V):")
    print(f"  {'name':<{width}}  {'position [m]':>22}  {'direction':>22}  {'f_min [N]':>9} {'f_max [N]':>9}  "
          f"{'pwm [us]':>11}  lag [s]  curve")
    for t, (lo, hi) in zip(v.thrusters, limits):
        pos = " ".join(f"{x:6.3f}" for x in t.position)
        d = " ".join(f"{x:6.3f}" for x in t.direction)
        print(f"  {t.name:<{width}}  {pos:>22}  {d:>22}  {lo:9.2f} {hi:9.2f}  {t.pwm_min:5.0f}-{t.pwm_max:<5.0f}  "
              f"{t.time_constant:7.4f}  {t.curve.name}")
    print("B (tau = B f; rows X, Y, Z [N/N], K, M, N [N m/N]):")
    print(v.B)
    reach = attainable(v.B, limits[:, 0], limits[:, 1], v.uncontrolled_dofs)
    print("largest force / moment per DOF alone (the others zero) [N, N m]:")
    for i, name in enumerate(DOF_NAMES):
        if i in v.uncontrolled_dofs:
            print(f"  {name:<5}  uncontrolled")
        else:
            print(f"  {name:<5}  {reach[i, 1]:9.2f} .. {reach[i, 0]:8.2f}")


def run(args: argparse.Namespace) -> int:
    """``auvtrack vehicle``: list the shipped vehicles, or print M, D, g and every input with its unit and source."""
    from auvtrack.model.vehicle import load_vehicle

    if args.vehicle is None:
        print(list_vehicles())
        return 0
    v = load_vehicle(args.vehicle)
    if v.thrusters:
        lo, hi = (float(v.thrusters[0].curve.voltages[i]) for i in (0, -1))
        if not lo <= args.voltage <= hi:
            raise ConfigurationError(f"--voltage {args.voltage:g} V: outside the thrust curve's measured range; "
                                     f"allowed: {lo:g} to {hi:g} V", field="--voltage")
    if args.json:
        print(json.dumps(model_json(v, args.voltage), indent=2))
        return 0
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        print(f"{v.name}: {v.description}")
        print(f"mass m = {v.mass:.4f} kg, W = {v.weight:.2f} N, B = {v.buoyancy:.2f} N")
        print(f"r_g = {v.r_g} m, r_b = {v.r_b} m")
        print("M = M_RB + M_A [kg, kg m, kg m^2]:")
        print(v.M)
        print(f"D linear    = {v.d_linear}")
        print(f"D quadratic = {v.d_quadratic}")
        print("inputs:")
        width = max(map(len, v.inputs))
        for name, entry in v.inputs.items():
            print(f"  {name:<{width}}  {entry['value']!s:>22} {entry['unit']:<10} {entry['source']}")
        if v.thrusters:
            _print_thrusters(v, args.voltage)
        _print_torpedo(v)
    return 0
