"""Time of OnlineReference.add_waypoint() as the mission grows (target: <= 100 us at the 10,000th way-point).

A reference flies a mission of random 3D way-points, one sample per T = 0.1 s; a new way-point
arrives whenever fewer than four are left ahead of the reference (so the planner's window is
never late and the reference never stops).  Prints the median, 99th percentile and maximum
of add_waypoint() over the 100 way-points that end at way-point 100, 1,000 and 10,000, and
the time per sample of window() + advance().

Run: python benchmarks/bench_online_reference.py [N_WAYPOINTS]
"""

import sys
import time

import numpy as np

from auvtrack.planning.online_reference import OnlineReference


def main(n_waypoints: int = 10_000) -> None:
    rng = np.random.default_rng(0)
    ref = OnlineReference(0.1, (0.0, 0.0, 20.0))
    point = np.array([0.0, 0.0, 20.0])
    adds = np.zeros(n_waypoints + 1)
    samples = []
    n = 1
    for _ in range(4):  # the first way-points, known at the start
        angle = rng.uniform(-1.0, 1.0)
        point = point + [40 * np.cos(angle), 40 * np.sin(angle), rng.uniform(-2, 2)]
        ref.add_waypoint(point)
        n += 1
    theta = 0.0
    while n <= n_waypoints:
        if theta > n - 1 - 4:
            angle = rng.uniform(-1.0, 1.0)
            point = point + [40 * np.cos(angle), 40 * np.sin(angle), rng.uniform(-2, 2)]
            t0 = time.perf_counter()
            ref.add_waypoint(point)
            adds[n] = time.perf_counter() - t0
            n += 1
        t0 = time.perf_counter()
        ref.window()
        ref.advance()
        samples.append(time.perf_counter() - t0)
        theta = ref._theta_handed if ref._theta_handed == ref._theta_handed else theta
    for last in (100, 1_000, 10_000):
        if last > n_waypoints:
            continue
        a = adds[last - 99 : last + 1] * 1e6
        print(f"add_waypoint() at way-points {last - 99}..{last}: median {np.median(a):6.1f} us, "
              f"p99 {np.percentile(a, 99):6.1f} us, max {a.max():6.1f} us")
    s = np.array(samples[100:]) * 1e6
    print(f"window() + advance() over {len(s)} samples: median {np.median(s):6.1f} us, "
          f"p99 {np.percentile(s, 99):6.1f} us, max {s.max():7.1f} us")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
