"""Monte Carlo throughput: vehicle-steps per second over the local cores (Euler plant).

Target: 2,000,000 vehicle-steps/s over both cores.  Each run simulates the
paper's perturbed mission twice (PD alone and PD + GESO) under drawn model
uncertainty and current.  Also prints the single-process rate and a CPU
scaling check (a pure-Python loop on one vs two processes), because on a shared
virtual machine two vCPUs need not give twice the throughput of one.

Run: python benchmarks/bench_montecarlo.py
"""

import multiprocessing
import time

from auvtrack.studies.montecarlo import Distributions, StudySpec, run_montecarlo


def _spin(n):
    t = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t


def main():
    n = 5_000_000
    one = _spin(n)
    with multiprocessing.get_context("fork").Pool(2) as pool:
        two = max(pool.map(_spin, [n, n]))
    print(f"CPU scaling: one process {one:.2f} s, two processes at once {two:.2f} s each "
          f"-> the two cores deliver {2 * one / two:.2f}x the throughput of one")
    for spec_name, spec in (("default (±10 % model, current <= 0.1 m/s)", StudySpec()),
                            ("nominal model, no current", StudySpec(distributions=Distributions(0.0, 0.0)))):
        run_montecarlo(spec, 4, workers=1, progress=False)  # warm-up: load compiled kernels
        for workers, runs in ((1, 200), (2, 1000)):
            data = run_montecarlo(spec, runs, workers=workers, progress=False)
            s = data["study"]
            print(f"{spec_name:45s} {runs:5d} runs, {s['engine']:22s}: "
                  f"{s['vehicle_steps'] / s['wall_seconds']:12,.0f} vehicle-steps/s")


if __name__ == "__main__":
    main()
