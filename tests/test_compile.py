"""One compiled version per combination of parts: no input flag compiles a kernel twice.

numba compiles a kernel once per distinct argument type.  Read-only or writable
arrays, a disturbance or none, noise or none, batch or real time: none of these
may make a second version of the loop or of the control step; only a different
law, observer or plant may.  Checked on the dispatchers' signatures.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvtrack.control.settings import ObserverSettings
from auvtrack.planning import paper_reference
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import closed_loop_kernel, simulate


def _variant(sig) -> str:
    # the parts: the types of the controller record (law, observer), of the controller's model (a vehicle file
    # with hydrodynamic options is a model of another type), of the plant record, the actuators, the plant's
    # model and the navigation (closed_loop_kernel's arguments 0-4 and its last; a run on thrusters or on a
    # navigation filter elsewhere in the same process is another combination, not a second version)
    return " | ".join(str(sig[i]) for i in (0, 1, 2, 3, 4, len(sig) - 1))


def test_input_flags_do_not_compile_a_second_version(paper_auv):
    ref = paper_reference()
    n = len(ref.eta) - 1 + 10
    writable = np.zeros((n, 6))
    read_only = np.zeros((n, 6))
    read_only.setflags(write=False)
    runs = [
        dict(),                                                    # no disturbance
        dict(disturbance=paper_disturbance()),                     # a disturbance
        dict(noise_eta=writable, noise_nu=read_only),              # noise, writable and read-only arrays
        dict(current_ned=np.zeros((n, 3)), tau_max=500.0),         # current and limits
    ]
    for obs in (None, ObserverSettings()):
        for kw in runs:
            simulate(ref, paper_auv, observer=obs, tail=1.0, **kw)
    variants = [_variant(s) for s in closed_loop_kernel.signatures]
    assert len(variants) == len(set(variants)), "a kernel was compiled twice for the same parts"
    assert len(set(variants)) >= 2                                 # PD alone and PD + GESO


@pytest.mark.slow
def test_real_time_and_batch_share_the_control_step(tmp_path):
    # the simulator's loop calls the control step as a kernel of its own (compiled apart, inlined by LLVM, kept
    # in numba's cache): the real-time controller, flying the same law and observer, loads that very machine code
    cache = tmp_path / "cache"
    assert _python(["-c", _LOOP_SCRIPT, "geso"], cache).returncode == 0
    steps = {f for f in _cache_files(cache) if "control_step" in f}
    assert steps
    realtime = _python(["-c", _REALTIME_SCRIPT], cache)
    assert realtime.returncode == 0, realtime.stderr
    assert realtime.stdout.split() == ["1"]                              # one version for both controllers
    assert {f for f in _cache_files(cache) if "control_step" in f} == steps     # none compiled for it


def test_fixed_types_calls_the_first_calls_entry_point_with_the_dispatchers_results():
    from numba import njit

    from auvtrack.compiled import FixedTypes

    @njit
    def axpy(a, x, y, out):  # out = a x + y, and a count of the elements
        for i in range(x.shape[0]):
            out[i] = a * x[i] + y[i]
        return x.shape[0]

    call = FixedTypes(axpy)
    x, y = np.arange(4.0), np.ones(4)
    out = np.zeros(4)
    assert call(2.0, x, y, out) == 4
    np.testing.assert_array_equal(out, 2.0 * x + y)   # the first call: through the dispatcher
    entry = axpy.get_overload(axpy.signatures[0])
    assert call._call is entry                          # then the compiled entry point of that signature
    assert call(3, x, y, out) == 4                      # an int where the signature has a float: converted
    np.testing.assert_array_equal(out, 3.0 * x + y)
    assert len(axpy.signatures) == 1                    # and nothing compiled again


def test_fixed_types_keeps_the_dispatcher_when_it_converted_the_first_call():
    from numba import njit

    from auvtrack.compiled import FixedTypes

    @njit
    def half(a):
        return 0.5 * a

    assert half(1.0) == 0.5                       # a float64 signature exists
    half.disable_compile()
    call = FixedTypes(half)
    assert call(3) == 1.5                         # an int converted by the dispatcher to that signature
    assert call._call is half                     # no int64 entry point exists: the dispatcher stays


def test_the_planner_step_compiles_once_for_every_window(paper_auv):
    # the first way-point (a window of one node, no factors), full windows of unit segments, a
    # split replan, a chord-length window: LAPACK's column-major LU factors once gave a second,
    # column-major version of the step (and of the LU solver) for the windows of non-unit lengths
    from auvtrack.planning import paper_reference, plan_path
    from auvtrack.planning.online import OnlinePlanner, planner_step
    from auvtrack.planning.window import solve_kernel

    paper_reference()
    pts = [(0.0, 0.0, 0.0), (40.0, 0.0, 0.0), (40.0, 30.0, 5.0), (80.0, 30.0, 5.0), (90.0, 70.0, 0.0)]
    plan_path(np.array(pts), parameterisation="centripetal")
    for parameterisation in ("uniform", "chord"):
        planner = OnlinePlanner(parameterisation=parameterisation)
        for k, p in enumerate(pts):
            planner.add_waypoint(p, theta_now=None if k < 3 else 0.5 * planner.theta_end)
    assert len(planner_step.signatures) == 1, planner_step.signatures
    lu_types = {str(sig[0]) for sig in solve_kernel.signatures} | {str(planner_step.signatures[0][12])}
    assert len(lu_types) == 1, lu_types       # batch and online windows: one LU factor type, one solver


def test_compile_ahead_keys_the_variants_by_the_parts_not_by_their_numbers():
    from auvtrack.sim.ahead import _variant_key

    pd = _variant_key(0.1, dict(plant="euler"))
    assert _variant_key(0.1, dict(plant="euler", pd_eigenvalues=0.9)) == pd      # other gains, one kernel
    geso = _variant_key(0.1, dict(plant="euler", observer=ObserverSettings()))
    assert geso != pd
    assert _variant_key(0.1, dict(plant="euler", observer=ObserverSettings(order=3))) == geso
    assert _variant_key(0.1, dict(plant="rk4", law="paper")) != pd                 # another plant
    assert _variant_key(0.1, dict(plant="euler", law="sampled", observer=ObserverSettings())) != geso  # another law


_AHEAD_SCRIPT = """
import sys
from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.sim.ahead import CompileAhead, compile_variant
from auvtrack.sim.engine import closed_loop_kernel

vehicle = load_vehicle("paper-auv")
jobs = [(0.1, vehicle, dict(plant="euler")), (0.1, vehicle, dict(plant="euler", observer=ObserverSettings()))]
ahead = CompileAhead(jobs)
assert ahead.started
ahead.finish()                      # compiles the PD loop here, the helper the GESO one
assert len(closed_loop_kernel.signatures) == 1
compile_variant(*jobs[1])           # the helper's: loaded from the cache, not compiled
assert len(closed_loop_kernel.signatures) == 2
stats = closed_loop_kernel.stats
print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
"""


@pytest.mark.slow
def test_compile_ahead_compiles_a_variant_in_a_helper_process_into_the_shared_cache(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", _AHEAD_SCRIPT], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    hits, misses = map(int, proc.stdout.split())
    assert (hits, misses) == (1, 1)              # the GESO loop from the helper's cache entry; the PD one compiled
    assert proc.stderr.count("compiling") == 1                     # one notice, the helper is quiet


def test_is_compiled_knows_the_signatures_a_kernel_was_compiled_for():
    from numba import njit

    from auvtrack.compiled import is_compiled

    @njit
    def twice(x):
        return 2 * x

    assert not is_compiled(twice, (1.0,))
    assert twice(1.5) == 3.0
    assert is_compiled(twice, (2.5,))                     # the same types: float64
    assert not is_compiled(twice, (np.arange(3.0),))      # an array: another signature, not compiled


# ------------------------------------------------------------------------------------------------------------
# First use on an empty cache, in fresh processes (each with its own NUMBA_CACHE_DIR)
# ------------------------------------------------------------------------------------------------------------

_LOOP_SCRIPT = """
import sys
from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import paper_reference
from auvtrack.sim.engine import loop_is_compiled, simulate
v, ref = load_vehicle("paper-auv"), paper_reference()
obs = None if sys.argv[1] == "pd" else ObserverSettings()
print(loop_is_compiled(ref, v, observer=obs, tail=0.0))
simulate(ref, v, observer=obs, tail=0.0)
print(loop_is_compiled(ref, v, observer=obs, tail=0.0))
"""


_REALTIME_SCRIPT = """
import numpy as np
from auvtrack.control.realtime import RealtimeController
from auvtrack.control.step import control_step
from auvtrack.model.vehicle import load_vehicle
for _ in range(2):
    ctl = RealtimeController(load_vehicle("paper-auv"), start=(0.0, 0.0, 20.0), law="paper")
    ctl.add_waypoint((30.0, 10.0, 20.0))
    for k in range(3):
        ctl.step(0.1 * k, np.array([0, 0, 20.0, 0, 0, 0]), np.zeros(6))
print(len(control_step.signatures))
"""


def _cache_files(cache) -> set:
    import os

    return {os.path.join(d, f) for d, _, files in os.walk(cache) for f in files}


def _python(args, cache, **kw):
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=600, **kw)


@pytest.mark.slow
def test_a_new_combination_says_it_compiles_once_and_a_compiled_one_is_silent(tmp_path):
    cache = tmp_path / "cache"
    first = _python(["-c", _LOOP_SCRIPT, "pd"], cache)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["False", "True"]                 # not compiled before, compiled after
    notices = [line for line in first.stderr.splitlines() if line.startswith("auvtrack: compiling")]
    assert [n.split(",")[0] for n in notices] == ["auvtrack: compiling the path planner",     # each said once
                                                  "auvtrack: compiling the closed loop of this combination of parts"]
    files = _cache_files(cache)
    again = _python(["-c", _LOOP_SCRIPT, "pd"], cache)
    assert again.stdout.split() == ["True", "True"]                  # found in numba's cache by a new process
    assert "compiling" not in again.stderr
    assert _cache_files(cache) == files                              # and nothing was compiled: no file written
    other = _python(["-c", _LOOP_SCRIPT, "geso"], cache)             # another observer: another loop
    assert other.stdout.split() == ["False", "True"]
    assert "compiling the closed loop" in other.stderr


@pytest.mark.slow
def test_auvtrack_compile_leaves_nothing_for_the_run_and_the_served_vehicle_to_compile(tmp_path):
    cache = tmp_path / "cache"
    done = _python(["-m", "auvtrack", "compile", "paper_nominal", "--workers", "2"], cache)
    assert done.returncode == 0, done.stderr
    assert "compiled 2 of 2 combinations" in done.stdout
    lines = [line for line in done.stderr.splitlines() if line.startswith("auvtrack: compiling, ")]
    assert len(lines) == 2 and {"scenario paper_nominal" in x or "served vehicle" in x for x in lines} == {True}
    files = _cache_files(cache)
    assert files
    run = _python(["-m", "auvtrack", "run", "paper_nominal", "--no-figures", "--out", str(tmp_path / "run")], cache)
    assert run.returncode == 0, run.stderr
    assert "compiling" not in run.stderr
    served = _python(["-c", "from auvtrack.io.scenario import find_scenario\n"
                            "from auvtrack.live.vehicle import LiveVehicle\n"
                            "LiveVehicle(find_scenario('paper_nominal')).warm_up()"], cache)
    assert served.returncode == 0, served.stderr
    assert _cache_files(cache) == files                              # neither compiled anything


@pytest.mark.parametrize("args, expected", [
    (["compile"], "nothing named"),
    (["compile", "nosuch"], "shipped: "),
    (["compile", "--suite", "nosuch"], "shipped: "),
])
def test_a_bad_compile_request_is_one_line(args, expected, capsys):
    from auvtrack.cli.main import main

    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


_FIRST_STEP_SCRIPT = """
import numpy as np
from auvtrack.control.realtime import RealtimeController
from auvtrack.model.vehicle import load_vehicle
ctl = RealtimeController(load_vehicle("paper-auv"), start=(0.0, 0.0, 20.0), law="paper", while_compiling="wait")
print(ctl._helper is not None)
ctl.add_waypoint((30.0, 10.0, 20.0))
tau = ctl.step(0.0, np.array([0.01, 0, 20.0, 0, 0, 0.01]), np.zeros(6))
print(ctl._helper is None, " ".join(repr(float(x)) for x in tau))
"""


@pytest.mark.slow
def test_a_real_time_controller_on_an_empty_cache_compiles_its_step_in_a_helper_beside_the_planner(tmp_path):
    import os

    cache = tmp_path / "cache"
    cold = _python(["-c", _FIRST_STEP_SCRIPT], cache)
    assert cold.returncode == 0, cold.stderr
    started, (done, *tau_cold) = cold.stdout.splitlines()[0], cold.stdout.splitlines()[1].split()
    assert started == ("True" if (os.cpu_count() or 1) >= 2 else "False")    # a helper, where there are 2 cores
    assert done == "True"                                                     # the first step waited for it
    assert any("compiling the path planner" in line for line in cold.stderr.splitlines())
    assert any("control_step" in f for f in _cache_files(cache))               # the helper's code, in the cache
    warm = _python(["-c", _FIRST_STEP_SCRIPT], cache)
    assert warm.stdout.splitlines()[0] == "False"                             # compiled: no helper
    assert warm.stdout.splitlines()[1].split()[1:] == tau_cold                 # and the same tau, bit for bit
    assert "compiling" not in warm.stderr
