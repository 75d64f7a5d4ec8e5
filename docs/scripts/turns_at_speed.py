"""Turns below max_turn_angle, flown at speed: peak yaw rate of the reference and tracking on the continuous plant.

One-turn missions: a leg of 10 or 50 m, a turn of 90 or 119 degrees, then two legs of the
same length straight on, at 1 or 2 m/s at the two inner way-points (so that the speed holds
through the corner) planned by mission_reference and flown by the default controller on the RK4 plant
(the sampling-consistent law, PD + GESO, no torque limits).  Prints one row per mission: the
figures quoted in docs/planning.md.

Run: python docs/scripts/turns_at_speed.py
"""

import math

import numpy as np

from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import mission_reference
from auvtrack.sim.engine import simulate


def main():
    vehicle = load_vehicle("paper-auv")
    for leg in (10.0, 50.0):
        for turn in (90.0, 119.0):
            for u in (1.0, 2.0):
                d = np.array([math.cos(math.radians(turn)), math.sin(math.radians(turn)), 0.0])
                corner = np.array([leg, 0.0, 20.0])
                W = np.array([[0.0, 0.0, 20.0], corner, corner + leg * d, corner + 2.0 * leg * d])
                ref = mission_reference(W, speeds=[0.0, u, u, 0.0], T=0.1)
                m = simulate(ref, vehicle, plant="rk4", observer=ObserverSettings(), tail=10.0).metrics()
                print(f"legs {leg:4.0f} m, turns {turn:5.1f} deg, {u} m/s: peak yaw rate "
                      f"{np.abs(ref.eta_dot[:, 5]).max():.3f} rad/s, max position error "
                      f"{m['max_position_error_m']:.2g} m, max yaw error {m['max_orientation_error_rad'][2]:.2g} rad, "
                      f"max |tau| {max(m['max_abs_tau']):.0f}")


if __name__ == "__main__":
    main()
