"""Cold start: the compilation a first ``auvtrack paper`` pays, measured in a subprocess with an empty cache.

Runs ``auvtrack paper`` twice in fresh processes sharing one new, empty numba
cache folder (NUMBA_CACHE_DIR): the first compiles every kernel the study uses,
the second loads them from the cache.  The difference is the compilation time
(target: <= 30 s on a 2-core machine).  Also prints the notice the first run
writes on stderr, and checks that the second run printed none.

Run: python benchmarks/bench_compile.py
"""

import os
import subprocess
import sys
import tempfile
import time


def _run(cache: str, out: str) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "auvtrack", "paper", "--out", out], env=env,
                          capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, proc.stderr


def main():
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        cold, cold_err = _run(cache, out)
        warm, warm_err = _run(cache, out)
    notice = [line for line in cold_err.splitlines() if "compiling" in line]
    print(f"auvtrack paper, empty cache: {cold:6.1f} s   cached: {warm:5.1f} s   "
          f"compilation: {cold - warm:5.1f} s (target <= 30 s)")
    print(f"first-run notice on stderr: {notice[0] if notice else '(none)'}")
    print(f"second run printed a notice: {'yes' if any('compiling' in x for x in warm_err.splitlines()) else 'no'}")


if __name__ == "__main__":
    main()
