"""The torpedo's cost: Fossen's REMUS 100 hydrodynamics and the path-following loop, as ratios in one run.

Prints
* the RK4 plant step (4 sub-steps) of remus100 with its [hydrodynamics] (lift, cross-flow over
  21 strips, Munk pairs, decaying damping) against the same vehicle without them (the paper's
  form of eq. (1));
* the closed path-following loop of the shipped remus100_survey (los-geso and autopilot: law,
  fins and propeller, plant) in steps per second and as a multiple of real time at T = 0.05 s.

Run: python benchmarks/bench_torpedo.py
"""

import copy
import time
import tomllib
import warnings

import numpy as np
from bench_plants import _run  # the same plant-step loop (run from benchmarks/)

from auvtrack.io.scenario import find_scenario
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.shipped import shipped_file
from auvtrack.model.vehicle import load_vehicle, vehicle_from_dict
from auvtrack.plants import PLANTS, plant_work
from auvtrack.sim.path_following import simulate_path_following


def _plant_rate(model, n=100_000):
    plant = PLANTS.get("rk4").build(0.05, 4)
    work = plant_work()
    nu0, nu_c = np.array([1.5, 0.05, 0.02, 0.01, 0.01, 0.02]), np.array([0.1, 0.2, 0.0, 0.0, 0.0, 0.0])
    _run(plant, model, 10, work, nu0, nu_c)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        _run(plant, model, n, work, nu0, nu_c)
        best = min(best, time.perf_counter() - t0)
    return n / best


def main():
    data = tomllib.loads(shipped_file("vehicles", "remus100").read_text(encoding="utf-8"))
    bare = copy.deepcopy(data)
    del bare["hydrodynamics"]
    full, plain = model_arrays(load_vehicle("remus100")), model_arrays(vehicle_from_dict(bare))
    r_full, r_plain = _plant_rate(full), _plant_rate(plain)
    print(f"rk4 plant step, 4 sub-steps: {r_full:11,.0f} steps/s with Fossen's hydrodynamics, "
          f"{r_plain:11,.0f} without: ratio {r_plain / r_full:.2f}")
    scenario = find_scenario("remus100_survey")
    for law in ("los-geso", "autopilot"):
        kwargs = scenario.path_following_kwargs(law)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            simulate_path_following(scenario.reference(), scenario.vehicle_parameters, **kwargs)   # compile
            best = min((simulate_path_following(scenario.reference(), scenario.vehicle_parameters, **kwargs)
                        for _ in range(3)), key=lambda r: r.wall_seconds)
        rate = best.steps / best.wall_seconds
        print(f"path following, {law:9s}: {rate:10,.0f} steps/s ({best.steps} steps in {best.wall_seconds:.3f} s), "
              f"{rate * best.T:,.0f} x real time")


if __name__ == "__main__":
    main()
