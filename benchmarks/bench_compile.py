"""First use: each entry point on an empty numba cache against the same again, in fresh processes.

Every row runs twice in new processes that share one new, empty numba cache folder
(NUMBA_CACHE_DIR): the first (cold) compiles what it needs, the second (warm) loads it.
Each row is its own cache, so that a row pays for everything it compiles.  Printed per
row: cold, warm, their ratio, the compilation (cold - warm) and the goal, cold <= 3 x warm
or warm + 15 s, whichever is larger (2 cores).  Then ``auvtrack compile`` of a scenario on an
empty cache, and whether a later run of it compiles anything (numba wrote no new cache file).

The rows:

- ``auvtrack paper --no-figures``;
- ``auvtrack run bluerov2_survey --no-figures``;
- a RealtimeController (paper-auv, its default law and GESO) built and its first step: holding its start while
  its kernels compile (the default), and with ``while_compiling="wait"`` (its first compiled step); each row
  steps on at 10 Hz until the compiled controller flies, and says when;
- ``gymnasium.make("auvtrack/Tracking-v1")``, reset and one step;
- ``auvtrack benchmark paper-auv --draws 2 --no-figures``;
- ``auvtrack serve bluerov2_survey`` until a ground station (pymavlink) hears its first heartbeat.

Run: python benchmarks/bench_compile.py [ROW ...]
(rows by name: paper run realtime realtime-wait gym benchmark serve compile)
"""

import os
import socket
import subprocess
import sys
import tempfile
import time

REALTIME = """
import sys, time
t0 = time.perf_counter()
import numpy as np
from auvtrack.control.realtime import RealtimeController
from auvtrack.model.vehicle import load_vehicle
ctl = RealtimeController(load_vehicle("paper-auv"), start=(0.0, 0.0, 20.0), while_compiling=sys.argv[1])
ctl.add_waypoint((30.0, 10.0, 20.0))
eta = np.array([0, 0, 20.0, 0, 0, 0])
ctl.step(0.0, eta, np.zeros(6))
first = time.perf_counter() - t0
k = 0
while not ctl.kernels_ready:                 # the hold until the helper is done: then the compiled step
    k += 1
    time.sleep(max(0.0, t0 + first + 0.1 * k - time.perf_counter()))
    ctl.step(0.1 * k, eta, np.zeros(6))
ctl.step(0.1 * (k + 1), eta, np.zeros(6))
print(first, time.perf_counter() - t0)
"""

GYM = """
import gymnasium
import auvtrack.gym
env = gymnasium.make("auvtrack/Tracking-v1")
env.reset(seed=0)
env.step(env.action_space.sample())
"""


def _env(cache):
    return dict(os.environ, NUMBA_CACHE_DIR=cache)


def _timed(args, cache) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(args, env=_env(cache), capture_output=True, text=True)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(args)} failed: {proc.stderr[-2000:]}")
    return time.perf_counter() - t0, proc.stderr


def _realtime(mode):
    """Seconds from the start of a process to a RealtimeController's first tau (with ``while_compiling=mode``); the
    seconds to its first compiled step go with the notices."""
    def run(cache):
        proc = subprocess.run([sys.executable, "-c", REALTIME, mode], env=_env(cache), capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"the real-time controller failed: {proc.stderr[-2000:]}")
        first, compiled = map(float, proc.stdout.split())
        return first, f"{proc.stderr}\n(first compiled step {compiled:.1f} s)"
    return run


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(cache) -> tuple[float, str]:
    """Seconds from the start of ``auvtrack serve`` to the first heartbeat a pymavlink ground station hears."""
    from pymavlink import mavutil

    port = _free_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "serve", "bluerov2_survey", "--mavlink",
                             f"udpout:127.0.0.1:{port}"], env=_env(cache), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        msg = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=600)
        wall = time.perf_counter() - t0
        if msg is None:
            raise RuntimeError("auvtrack serve: no heartbeat within 600 s")
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
        gcs.close()
    return wall, err


def _rows(out):
    py = sys.executable
    return {
        "paper": ("auvtrack paper --no-figures",
                  lambda c: _timed([py, "-m", "auvtrack", "paper", "--no-figures", "--out", out], c)),
        "run": ("auvtrack run bluerov2_survey --no-figures",
                lambda c: _timed([py, "-m", "auvtrack", "run", "bluerov2_survey", "--no-figures", "--out", out], c)),
        "realtime": ("RealtimeController built, first step (hold)", _realtime("hold")),
        "realtime-wait": ("RealtimeController, while_compiling='wait', 1st step", _realtime("wait")),
        "gym": ("gymnasium.make Tracking-v1, reset, one step", lambda c: _timed([py, "-c", GYM], c)),
        "benchmark": ("auvtrack benchmark paper-auv --draws 2",
                      lambda c: _timed([py, "-m", "auvtrack", "benchmark", "paper-auv", "--draws", "2", "--no-figures",
                                        "--out", out], c)),
        "serve": ("auvtrack serve bluerov2_survey: first heartbeat", _serve),
    }


def _files(cache) -> set:
    return {os.path.join(d, f) for d, _, fs in os.walk(cache) for f in fs}


def main(selected):
    with tempfile.TemporaryDirectory() as out:
        rows = _rows(out)
        names = [n for n in (selected or [*rows, "compile"])]
        print(f"{'first use':48s} {'cold':>8s} {'warm':>7s} {'ratio':>6s} {'compile':>8s}  goal (cold <=)")
        for name in names:
            if name == "compile":
                continue
            label, run = rows[name]
            with tempfile.TemporaryDirectory() as cache:
                cold, err = run(cache)
                warm, warm_err = run(cache)
            goal = max(3 * warm, warm + 15.0)
            notices = [line for line in err.splitlines() if "compiling" in line]
            then = [line for line in err.splitlines() if "first compiled step" in line]
            print(f"{label:48s} {cold:7.1f}s {warm:6.1f}s {cold / warm:5.1f}x {cold - warm:7.1f}s  {goal:5.1f} s "
                  f"{'met' if cold <= goal else 'NOT met'}; notice: {notices[0][:70] + '...' if notices else '(none)'}"
                  f"{'; warm run printed a notice' if any('compiling' in x for x in warm_err.splitlines()) else ''}"
                  f"{' ' + then[0] if then else ''}",
                  flush=True)
        if "compile" in names:
            with tempfile.TemporaryDirectory() as cache:
                t, _ = _timed([sys.executable, "-m", "auvtrack", "compile", "bluerov2_survey"], cache)
                before = _files(cache)
                warm, err = rows["run"][1](cache)
                print(f"auvtrack compile bluerov2_survey, empty cache: {t:.1f} s; then auvtrack run bluerov2_survey: "
                      f"{warm:.1f} s, {len(_files(cache) - before)} new cache files, notice: "
                      f"{'yes' if 'compiling' in err else 'none'}")


if __name__ == "__main__":
    main(sys.argv[1:])
