"""Time per step of the navigation filter (target: <= 20 us per step, issue 14).

The filter runs offline along 200 s of the paper's mission flown on the continuous plant
(2001 steps at T = 0.1 s) with the typical sensor suite: IMU every step, AHRS attitude and
depth every step, DVL at 4 Hz, a USBL fix a second 0.5 s late (each fix re-runs the 5
steps since it was measured).  The time of a step includes making the measurements from the
true state.  Prints the median over repeats of the mean time per step, and the same with the
delayed fixes applied on time (the cost of the re-propagation), as a ratio measured in one run.

Run: python benchmarks/bench_navigation.py [REPEATS]
"""

import dataclasses
import sys
import time

import numpy as np

from auvtrack.io.scenario import find_scenario
from auvtrack.navigation.loop import run_navigation
from auvtrack.navigation.sensors import SensorSuite
from auvtrack.sim.engine import simulate

TARGET_US = 20.0


def per_step(eta, nu, T, suite, repeats: int) -> float:
    run_navigation(eta, nu, T, suite, seed=0)               # compiled (or loaded from the cache) first
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        run_navigation(eta, nu, T, suite, seed=r)
        times.append((time.perf_counter() - t0) / len(eta))
    return float(np.median(times)) * 1e6


def main(repeats: int) -> None:
    sc = find_scenario("paper_perturbed_geso").replace({"plant.kind": "rk4", "controller.law": "sampled",
                                                        "mission.duration": 200.0, "mission.until_rest": None,
                                                        "mission.tail": None})
    inputs = sc.build()
    res = simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})
    suite = SensorSuite()
    late = per_step(res.eta, res.nu, res.T, suite, repeats)
    on_time = per_step(res.eta, res.nu, res.T, SensorSuite(usbl=dataclasses.replace(suite.usbl, latency=0.0)),
                       repeats)
    print(f"navigation filter, {len(res.eta)} steps, typical sensors: {late:.2f} us per step with the USBL 0.5 s "
          f"late ({on_time:.2f} us with it on time, ratio {late / on_time:.2f}); the whole run, measurements and "
          f"arrays included; target <= {TARGET_US:g} us: {'met' if late <= TARGET_US else 'NOT met'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
