"""The shipped paper-auv benchmark suite end to end: its 7 controllers x 200 draws on the continuous plant.

Target: <= 5 minutes on this 2-core machine (issue 13), with the compiled kernels cached
(warm: the usual case after the first run).  ``--cold`` also times it from an empty
kernel cache (every law and plant compiled first), in a fresh process.  Prints the wall
time, the runs and vehicle-steps per second, and the time to write the outputs (tables,
runs.nc, figures).

Run: python benchmarks/bench_benchmark.py [--cold] [--draws N]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from auvtrack.studies.benchmark import find_suite, run_benchmark

TARGET_S = 300.0


def warm(draws: int) -> None:
    suite = find_suite("paper-auv")
    run_benchmark(suite, draws=2, progress=False)       # loads (or compiles) every kernel the suite needs
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        data = run_benchmark(suite, draws=draws, progress=False, out=Path(tmp))
        wall = time.perf_counter() - t0
    runs = data["runs_done"]
    print(f"warm: {runs} runs ({len(suite.controllers)} controllers x {draws} draws) in {wall:.1f} s, the outputs "
          f"(tables, runs.nc, figures) included; {runs / wall:.1f} runs/s, {data['vehicle_steps'] / wall:,.0f} "
          f"vehicle-steps/s; target <= {TARGET_S:.0f} s: {'met' if wall <= TARGET_S else 'NOT met'}")


def cold(draws: int) -> None:
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "auvtrack", "benchmark", "paper-auv", "--draws", str(draws),
                        "--out", out], env=env, check=False, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
    runs = len(find_suite("paper-auv").controllers) * draws
    print(f"cold (empty kernel cache, a new process): {runs} runs in {wall:.1f} s, compilation of every law's "
          f"kernels included")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", action="store_true", help="also time a run from an empty kernel cache")
    parser.add_argument("--draws", type=int, default=200)
    args = parser.parse_args()
    warm(args.draws)
    if args.cold:
        cold(args.draws)
