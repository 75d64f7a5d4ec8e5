"""``auvtrack vehicle NAME|FILE``: show a vehicle's model matrices and where each input came from."""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``auvtrack vehicle NAME|FILE``."""
    p = sub.add_parser("vehicle", help="show a vehicle's M, D, g parameters and their sources",
                       description="Load a shipped vehicle (paper-auv, remus100) or a TOML vehicle file and print its model.")
    p.add_argument("vehicle", help="shipped vehicle name or path to a .toml vehicle file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack vehicle``: print M, D, g and every input with its unit and source."""
    from auvtrack.model.vehicle import load_vehicle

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
