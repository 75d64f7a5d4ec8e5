"""``auvtrack vehicle [NAME|FILE]``: show a vehicle's model matrices and where each input came from.

Without an argument it lists the shipped vehicles: name, mass and one-line description.
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["add_parser", "run", "list_vehicles"]


def add_parser(sub) -> None:
    """Register ``auvtrack vehicle [NAME|FILE]``."""
    p = sub.add_parser("vehicle", help="list the shipped vehicles, or show one's M, D, g parameters and their sources",
                       description="Without an argument, list the shipped vehicles. With a shipped vehicle's name "
                                   "or a TOML vehicle file, print its model and the source of every input.")
    p.add_argument("vehicle", nargs="?", default=None,
                   help="shipped vehicle name or path to a .toml vehicle file (omit it to list the shipped vehicles)")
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


def run(args: argparse.Namespace) -> int:
    """``auvtrack vehicle``: list the shipped vehicles, or print M, D, g and every input with its unit and source."""
    from auvtrack.model.vehicle import load_vehicle

    if args.vehicle is None:
        print(list_vehicles())
        return 0
    v = load_vehicle(args.vehicle)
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
    return 0
