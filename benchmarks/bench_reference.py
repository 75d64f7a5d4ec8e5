"""Time to build the mission reference of the paper's Table I (§VI), T = 0.1 s.

Run:  PYTHONPATH=src python benchmarks/bench_reference.py [--repeat N]

Prints the best and median of N builds after one warm-up build (which also
loads or compiles the numba kernels), and the time of the stages: the 3D
path (online planner), its arc-length table, the speed profile (RK4 filter
loop and braking) and the sampling of η_d, η̇_d, η̈_d.  No assertions.
"""

from __future__ import annotations

import argparse
import statistics
import time

from auvtrack.planning.online import plan_path
from auvtrack.planning.reference import TABLE_I, paper_reference
from auvtrack.planning.timing import ArcLength, SpeedProfile


def _best(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed builds (default 20)")
    parser.add_argument("--T", type=float, default=0.1, help="sampling period [s] (default 0.1)")
    args = parser.parse_args()

    t0 = time.perf_counter()
    ref = paper_reference(T=args.T)
    warm = time.perf_counter() - t0
    best, median = _best(lambda: paper_reference(T=args.T), args.repeat)
    print(f"Table I reference, T = {args.T} s: {ref.n_samples} samples, mission {ref.duration:.3f} s")
    print(f"  warm-up build (imports done, numba kernels loaded/compiled): {warm * 1e3:9.2f} ms")
    print(f"  build, best of {args.repeat}:   {best * 1e3:9.2f} ms   (median {median * 1e3:.2f} ms)")

    waypoints, speeds = TABLE_I[1:, :3], TABLE_I[1:, 3]
    path = plan_path(waypoints)
    arc = ArcLength(path)
    stages = {
        "online planner (3D path)": lambda: plan_path(waypoints),
        "arc-length table": lambda: ArcLength(path),
        "speed profile (RK4 + braking)": lambda: SpeedProfile(path, speeds, arc=arc, dt=min(args.T / 10, 0.01)),
    }
    for name, fn in stages.items():
        b, m = _best(fn, args.repeat)
        print(f"  {name:32s} best {b * 1e3:8.2f} ms   median {m * 1e3:8.2f} ms")


if __name__ == "__main__":
    main()
