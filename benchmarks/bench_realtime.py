"""Time of one RealtimeController.step() from Python (target: well under 100 us).

A mission whose way-points arrive while the vehicle moves, closed with the Euler
plant; prints the median, 99th percentile and maximum of step() and of add_waypoint().

Run: python benchmarks/bench_realtime.py
"""

import time

import numpy as np

from auvtrack.control.realtime import RealtimeController
from auvtrack.model.vehicle import load_vehicle
from auvtrack.plants import make_plant


def main():
    vehicle = load_vehicle("paper-auv")
    rng = np.random.default_rng(0)
    # each law on the plant it is designed for: the paper's on its discrete model, the sampled one on RK4
    for law, plant_name in (("paper", "euler"), ("sampled", "rk4")):
        ctl = RealtimeController(vehicle, start=(0.0, 0.0, 20.0), T=0.1, law=law, while_compiling="wait")
        plant = make_plant(plant_name, vehicle, 0.1)
        eta, nu = np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6)
        point = np.array([0.0, 0.0, 20.0])
        steps, adds = [], []
        for k in range(20_000):
            if k % 300 == 0:  # a new way-point every 30 s, 40 m ahead in a random direction
                angle = rng.uniform(-1.0, 1.0)
                point = point + [40 * np.cos(angle), 40 * np.sin(angle), rng.uniform(-2, 2)]
                t0 = time.perf_counter()
                ctl.add_waypoint(point)
                adds.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            tau = ctl.step(k * 0.1, eta, nu)
            steps.append(time.perf_counter() - t0)
            eta, nu = plant.step(eta, nu, tau)
        s = np.array(steps[100:]) * 1e6
        a = np.array(adds[1:]) * 1e6
        print(f"law {law:8s} ({plant_name} plant) step(): median {np.median(s):6.1f} us, p99 {np.percentile(s, 99):6.1f} us, "
              f"max {s.max():7.1f} us;  add_waypoint(): median {np.median(a):7.1f} us, max {a.max():7.1f} us")


if __name__ == "__main__":
    main()
