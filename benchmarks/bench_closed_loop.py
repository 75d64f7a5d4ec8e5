"""Closed-loop control steps per second (one core): controller + GESO + plant.

Targets: the engine (Euler plant, PD + GESO m = 4) at >= 0.9x a minimal,
allocation-free, single-function loop of the same equations
(benchmarks/minimal_loop.py), timed in the same process; RK4 with 10 sub-steps
no slower than before.  The first run compiles (numba caches the machine code);
the figures are the best of several later runs of a long station-and-manoeuvre
mission, timing only the compiled loop (the engine and the minimal loop in turns, for
their ratio), and the paper's Table I mission end to
end (reference + three runs) for scale.

Run: python benchmarks/bench_closed_loop.py
"""

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvtrack.model.dynamics import model_arrays
from auvtrack.model.vehicle import load_vehicle
from auvtrack.sim.disturbances import paper_disturbance, sample
from auvtrack.sim.engine import ObserverSettings, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from minimal_loop import minimal_loop  # noqa: E402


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


def _minimal(vehicle, ref, obs: ObserverSettings):
    """(one timed run of the minimal loop over the same mission [s], its steps, its eta)."""
    from auvtrack.control.computed_torque import pd_gains

    T = ref.T
    m = model_arrays(vehicle)
    K_P, K_D = pd_gains(0.95, T)
    design = obs.design(T, "position")
    eta_d = np.vstack([ref.eta, ref.eta[-1:], ref.eta[-1:]])
    N = len(ref.t) - 1
    dist = sample(paper_disturbance(), np.arange(N) * T)
    eta_out, tau_out = np.empty((N + 1, 6)), np.empty((N, 6))
    args = (m, T, K_P, K_D, design.A_s, design.B_s,
            design.L_s, float(obs.clutch_q), float(obs.clutch_eps), eta_d, dist, ref.eta[0].copy(), eta_out, tau_out)
    minimal_loop(*args)

    def timed():
        t0 = time.perf_counter()
        minimal_loop(*args)
        return time.perf_counter() - t0

    return timed, N, eta_out


def main():
    vehicle = load_vehicle("paper-auv")
    ref = _long_reference()
    geso = ObserverSettings(eigenvalues=0.7)
    cases = [
        ("euler", "paper", "PD only", None, 1),
        ("euler", "paper", "PD + GESO m=4", geso, 1),
        ("rk4", "paper", "PD only, 10 sub-steps", None, 10),
        ("rk4", "paper", "PD + GESO m=4, 10 sub-steps", geso, 10),
        ("rk4", "sampled", "PD + GESO m=4, 10 sub-steps", geso, 10),
    ]
    print(f"mission: {len(ref.t) - 1:,} control steps per run, T = {ref.T} s")
    engine = {}
    for plant, law, label, obs, substeps in cases:
        def run(plant=plant, law=law, substeps=substeps, obs=obs):
            return simulate(ref, vehicle, plant=plant, law=law, substeps=substeps, observer=obs,
                            disturbance=paper_disturbance(), tail=0.0)

        first = run()
        if first.diverged:
            print(f"{plant:5s} {law:7s} {label:30s} diverged: {first.message}")
            continue
        best = min(run().wall_seconds for _ in range(5))
        engine[(plant, law, label)] = (best, first)
        print(f"{plant:5s} {law:7s} {label:30s} {first.steps / best:12,.0f} closed-loop steps/s  "
              f"({best / first.steps * 1e9:6.0f} ns/step)")
    # the ratio: engine and minimal loop timed in turns, best of 9 each, so that a change of the
    # machine's load during the benchmark affects both alike
    timed_min, n_min, eta_min = _minimal(vehicle, ref, geso)
    _, e_run = engine[("euler", "paper", "PD + GESO m=4")]
    best_eng, best_min = float("inf"), float("inf")
    for _ in range(9):
        best_eng = min(best_eng, simulate(ref, vehicle, plant="euler", law="paper", observer=geso,
                                          disturbance=paper_disturbance(), tail=0.0).wall_seconds)
        best_min = min(best_min, timed_min())
    same = float(np.max(np.abs(eta_min - e_run.eta)))
    print(f"minimal single-function loop, Euler + PD + GESO m=4: {n_min / best_min:12,.0f} steps/s; "
          f"engine / minimal speed ratio = {best_min / best_eng:.2f} (target >= 0.9, timed in turns); "
          f"max |eta_engine - eta_minimal| = {same:.1e} m")

    from auvtrack.studies.paper import PaperSettings, run_study

    run_study(PaperSettings())
    t0 = time.perf_counter()
    _, runs = run_study(PaperSettings())
    wall = time.perf_counter() - t0
    steps = sum(r.steps for r in runs.values())
    print(f"paper study (reference + 3 runs, Euler plant): {wall * 1e3:.1f} ms for {steps:,} steps")


if __name__ == "__main__":
    main()
