"""Closed-loop control steps per second (one core): controller + GESO + plant.

Targets: >= 1,000,000 steps/s with the Euler plant and the GESO running,
>= 150,000 steps/s with RK4 and 10 sub-steps.  The first run compiles (numba
caches the machine code); the figures are the best of several later runs of a
long station-and-manoeuvre mission, timing only the compiled loop, and the
paper's Table I mission end to end (reference + three runs) for scale.

Run: python benchmarks/bench_closed_loop.py
"""

import time
from dataclasses import dataclass

import numpy as np

from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import ObserverSettings, simulate
from auvtrack.model.vehicle import load_vehicle


@dataclass
class _Reference:
    T: float
    t: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    eta_ddot: np.ndarray


def _long_reference(T=0.1, duration=20_000.0):
    t = np.arange(0.0, duration + T / 2, T)
    eta = np.zeros((len(t), 6))
    eta[:, 0] = 25 * np.sin(t / 50)
    eta[:, 1] = 30 * (1 - np.cos(t / 70))
    eta[:, 2] = 10 + 3 * np.sin(t / 90)
    eta[:, 5] = 0.3 * np.sin(t / 40)
    zeros = np.zeros_like(eta)
    return _Reference(T, t, eta, zeros, zeros)


def main():
    vehicle = load_vehicle("paper-auv")
    ref = _long_reference()
    cases = [
        ("euler", "PD only", None, 1),
        ("euler", "PD + GESO m=4", ObserverSettings(eigenvalues=0.7), 1),
        ("rk4", "PD only, 10 sub-steps", None, 10),
        ("rk4", "PD + GESO m=4, 10 sub-steps", ObserverSettings(eigenvalues=0.7), 10),
    ]
    print(f"mission: {len(ref.t) - 1:,} control steps per run, T = {ref.T} s")
    for plant, label, obs, substeps in cases:
        run = lambda: simulate(ref, vehicle, plant=plant, substeps=substeps, observer=obs,  # noqa: E731
                               disturbance=paper_disturbance(), tail=0.0)
        first = run()
        assert not first.diverged, first.message
        best = min(run().wall_seconds for _ in range(5))
        print(f"{plant:5s} {label:30s} {first.steps / best:12,.0f} closed-loop steps/s  ({best / first.steps * 1e9:6.0f} ns/step)")

    from auvtrack.studies.paper import PaperSettings, run_study

    run_study(PaperSettings())
    t0 = time.perf_counter()
    _, runs = run_study(PaperSettings())
    wall = time.perf_counter() - t0
    steps = sum(r.steps for r in runs.values())
    print(f"paper study (reference + 3 runs, Euler plant): {wall * 1e3:.1f} ms for {steps:,} steps")


if __name__ == "__main__":
    main()
