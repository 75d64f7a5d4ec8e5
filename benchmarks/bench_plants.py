"""Plant steps per second for both plants (compiled kernels, one core).

Run: python benchmarks/bench_plants.py
"""

import time

import numpy as np
from numba import njit

from auvtrack.model.dynamics import model_arrays
from auvtrack.model.kinematics import trig
from auvtrack.model.vehicle import load_vehicle
from auvtrack.plants import PLANTS, plant_step, plant_work


@njit
def _run(plant, model, n, work, nu0=np.array([1.0, 0.05, 0.02, 0.01, 0.01, 0.02]), nu_c=np.zeros(6)):
    eta = np.array([0.0, 0.0, 5.0, 0.05, 0.02, 0.3])
    nu = nu0.copy()
    eta2, nu2 = np.empty(6), np.empty(6)
    tau = np.array([10.0, 1.0, 1.0, 0.1, 0.5, 0.5])
    for _ in range(n):
        plant_step(plant, model, trig(eta), eta, nu, tau, nu_c, eta2, nu2, work)
        eta, eta2 = eta2, eta
        nu, nu2 = nu2, nu
    return eta[0]


def main():
    model = model_arrays(load_vehicle("paper-auv"))
    for name, substeps, n in (("euler", 1, 2_000_000), ("rk4", 10, 200_000)):
        plant = PLANTS.get(name).build(0.1, substeps)
        _run(plant, model, 10, plant_work())
        best = min(_timed(plant, model, n) for _ in range(3))
        print(f"{name:5s} (substeps={substeps:2d}): {n / best:12,.0f} plant steps/s  ({best / n * 1e9:.0f} ns/step)")


def _timed(plant, model, n):
    t0 = time.perf_counter()
    _run(plant, model, n, plant_work())
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
