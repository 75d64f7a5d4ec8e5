"""Cost of the online path planner (paper §III-B): one add_waypoint, and the Table I path.

Target: <= 50 µs per add_waypoint, whatever the mission length (O(1) per way-point).

Run: python benchmarks/bench_planner.py
"""

import time

import numpy as np

from auvtrack.planning import OnlinePlanner, plan_path

# Table I, way-points 2..11 (x, y, z) [m].
TABLE_I = np.array(
    [
        (0, 0, 20),
        (40, 60, 20),
        (80, 80, 20),
        (120, 60, 20),
        (160, 80, 20),
        (200, 80, 20),
        (240, 80, 30),
        (280, 80, 40),
        (320, 80, 50),
        (360, 80, 40),
    ],
    dtype=float,
)


def time_add_waypoint(points):
    """Seconds per add_waypoint call, one entry per way-point."""
    planner = OnlinePlanner()
    times = np.empty(points.shape[0])
    clock = time.perf_counter
    for k, p in enumerate(points):
        t0 = clock()
        planner.add_waypoint(p)
        times[k] = clock() - t0
    return times, planner


def main():
    rng = np.random.default_rng(0)
    n = 10_000
    points = rng.uniform(-500.0, 500.0, size=(n, 3))
    time_add_waypoint(points[:50])  # compile the kernels, fill the caches
    runs = [time_add_waypoint(points) for _ in range(3)]
    times, planner = min(runs, key=lambda r: r[0].mean())
    us = times * 1e6
    print(f"add_waypoint over {n:,} way-points (best of 3 runs):")
    print(f"  mean {us.mean():6.1f} µs   median {np.median(us):6.1f} µs   p99 {np.percentile(us, 99):6.1f} µs")
    print(f"  max  {us.max():6.1f} µs   (the max includes array doublings and OS jitter)")
    print(f"  first 1,000: mean {us[:1000].mean():5.1f} µs   last 1,000: mean {us[-1000:].mean():5.1f} µs")

    t0 = time.perf_counter()
    path = planner.path()
    print(f"path() assembly for {path.n_segments:,} segments: {(time.perf_counter() - t0) * 1e3:.2f} ms")

    t0 = time.perf_counter()
    planner = OnlinePlanner()
    planner.add_waypoints(points)
    print(f"add_waypoints of all {n:,} at once: {(time.perf_counter() - t0) * 1e3:.1f} ms")

    reps = 200
    t0 = time.perf_counter()
    for _ in range(reps):
        table = plan_path(TABLE_I)
    print(f"Table I path (10 way-points, plan_path): {(time.perf_counter() - t0) / reps * 1e6:.0f} µs")
    theta = np.linspace(table.theta_start, table.theta_end, 10_001)
    t0 = time.perf_counter()
    for _ in range(20):
        table.evaluate(theta, 1)
    print(f"evaluate 10,001 Θ values (one derivative): {(time.perf_counter() - t0) / 20 * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
