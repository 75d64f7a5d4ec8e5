"""Time of OnlineReference.add_waypoint() as the mission grows (target: <= 100 us at the 10,000th way-point).

A reference flies a mission of random 3D way-points 40 m apart at 1 m/s, one sample per
T = 0.1 s; a new way-point arrives whenever fewer than four are left ahead of the reference
(``OnlineReference.progress``), so the planner's window is never late and the reference never
stops.  Prints, in one run, the median, 99th percentile and maximum of add_waypoint() over the
100 way-points that end at way-point 100, 1,000 and 10,000, the ratio of the medians (and of the
99th percentiles) at 10,000 and at 100 (1 if the cost does not grow with the mission), the
peak resident memory of the process at each of them, and the time per sample of window() +
advance(), on its own for the samples right after an add_waypoint() (which extend the time law on
the new course: add_waypoint() rewinds the law, the next window() recomputes it).

Run: python benchmarks/bench_online_reference.py [N_WAYPOINTS]
"""

import resource
import sys
import time
from array import array

import numpy as np

from auvtrack.planning.online_reference import OnlineReference

CHECKPOINTS = (100, 1_000, 10_000)


def next_point(rng, point):
    angle = rng.uniform(-1.0, 1.0)
    return point + [40.0 * np.cos(angle), 40.0 * np.sin(angle), rng.uniform(-2.0, 2.0)]


def fly(n_waypoints, rng, adds=None, rss_mb=None, samples=None, after_add=None):
    """Fly the mission to way-point n_waypoints; record the times if given lists to fill."""
    ref = OnlineReference(0.1, (0.0, 0.0, 20.0))
    point = np.array([0.0, 0.0, 20.0])
    for _ in range(4):  # the first way-points, known at the start
        point = next_point(rng, point)
        ref.add_waypoint(point)
    n = ref.n_waypoints
    while n <= n_waypoints:
        added = False
        if ref.progress > n - 1 - 4:
            added = True
            point = next_point(rng, point)
            t0 = time.perf_counter()
            ref.add_waypoint(point)
            if adds is not None:
                adds[n] = time.perf_counter() - t0
            if rss_mb is not None and n in CHECKPOINTS:
                rss_mb[n] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            n += 1
        t0 = time.perf_counter()
        ref.window()
        ref.advance()
        if samples is not None:
            (after_add if added else samples).append(time.perf_counter() - t0)
    return ref


def main(n_waypoints: int = 10_000) -> None:
    fly(20, np.random.default_rng(1))  # compile every kernel first (numba), so no compile lands in the figures
    adds = np.zeros(n_waypoints + 1)
    rss_mb = {}
    samples = array("d")  # 8 bytes a sample, so that the figures of memory are the reference's
    after_add = array("d")
    t_run = time.perf_counter()
    ref = fly(n_waypoints, np.random.default_rng(0), adds, rss_mb, samples, after_add)
    t_run = time.perf_counter() - t_run
    print(f"{n_waypoints} way-points, {len(samples) + len(after_add)} samples ({(len(samples) + len(after_add)) * ref.T / 3600:.1f} h of mission) "
          f"in {t_run:.0f} s")
    stats = {}
    for last in CHECKPOINTS:
        if last > n_waypoints:
            continue
        a = adds[last - 99 : last + 1] * 1e6
        stats[last] = (np.median(a), np.percentile(a, 99), a.max())
        print(f"add_waypoint() at way-points {last - 99:5d}..{last:5d}: median {stats[last][0]:6.1f} us, "
              f"p99 {stats[last][1]:6.1f} us, max {stats[last][2]:7.1f} us; peak memory {rss_mb[last]:6.0f} MB")
    first, last = CHECKPOINTS[0], max(stats, default=CHECKPOINTS[0])
    if last != first:
        print(f"ratio way-point {last} / way-point {first}: median {stats[last][0] / stats[first][0]:.2f}, "
              f"p99 {stats[last][1] / stats[first][1]:.2f}")
    s = np.array(samples[100:]) * 1e6
    print(f"window() + advance() over {len(s)} samples: median {np.median(s):6.1f} us, "
          f"p99 {np.percentile(s, 99):6.1f} us, max {s.max():7.1f} us")
    a = np.array(after_add[10:]) * 1e6
    print(f"window() + advance() right after an add_waypoint(), {len(a)} samples: median {np.median(a):6.1f} us, "
          f"p99 {np.percentile(a, 99):6.1f} us, max {a.max():7.1f} us")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
