"""Compiling ahead: the machine code that scenarios and benchmark suites need, in parallel processes.

auvtrack's kernels compile with numba on their first use and are kept in numba's cache
(beside the installed package, or in ``NUMBA_CACHE_DIR``); a later process loads them
in a fraction of a second.  What a run compiles is decided by its parts: the closed loop
is specialised per combination of control law, observer, plant, actuators and
navigation, around parts compiled once for all of them (the model, the plants, the
planner).  :func:`compile_ahead` compiles a list of such combinations
(:class:`~auvtrack.sim.ahead.Unit`) in parallel processes, so that no later run waits:
the step after install for a vehicle's computer or a machine that runs studies offline
(``auvtrack compile``).

A unit flies its combination briefly: a scenario shortened to three sampling intervals
(its planner, loop, sensors and thrusters are the full run's; only the length differs,
and the compiled code depends on the argument types, never on the numbers), a suite's
controller on the suite's first draw, the served vehicle's warm-up step
(:func:`auvtrack.live.vehicle.served_units`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

from auvtrack.errors import AuvtrackError
from auvtrack.sim.ahead import Unit

__all__ = ["scenario_units", "suite_units", "compile_ahead", "compile_suite_ahead", "compile_scenario",
           "compile_suite_combination"]


def compile_scenario(name: str) -> None:
    """Compile what the scenario ``name`` (shipped name or file) runs: its run, three sampling intervals long."""
    from auvtrack.io.scenario import find_scenario, run_scenario

    scenario = find_scenario(name)
    T = float(scenario.controller.T)
    short = scenario.replace({"mission.duration": 3 * T, "mission.until_rest": None, "mission.tail": None})
    run_scenario(short).metrics()


def compile_suite_combination(suite_json: str, s: int, c: int) -> None:
    """Compile controller c of scenario s of a suite (its JSON): its run of the suite's first draw."""
    from auvtrack.sim.engine import simulate
    from auvtrack.studies.benchmark import _draw, _inputs, run_kwargs

    suite, inputs, kwargs = _inputs(suite_json, s)
    simulate(inputs.reference, inputs.vehicle, **run_kwargs(kwargs[c], _draw(suite, inputs, s, 0))).metrics()


def scenario_units(names: Sequence[str]) -> list[Unit]:
    """A unit per scenario (shipped name or file).

    Raises
    ------
    ScenarioError
        For a scenario that does not load (naming its file and first problem).
    """
    from auvtrack.io.scenario import find_scenario

    for name in names:
        find_scenario(name)                       # a bad name or file: one line now, not in a worker
    return [Unit(f"scenario {name}", compile_scenario, (str(name),)) for name in names]


def suite_units(names: Sequence[str]) -> list[Unit]:
    """One unit per scenario and controller of each benchmark suite (by name or path)."""
    from auvtrack.studies.benchmark import find_suite

    return [u for name in names for u in _combinations(find_suite(name), str(name))]


def _combinations(suite, name: str, only_new: bool = False) -> list[Unit]:
    """The units of a suite's scenario and controller combinations (``only_new``: those not compiled yet)."""
    from auvtrack.sim.engine import loop_is_compiled
    from auvtrack.studies.benchmark import _draw, _inputs, _suite_json, run_kwargs

    text = _suite_json(suite)
    units = []
    for s, sc in enumerate(suite.scenarios):
        if only_new:
            _, inputs, kwargs = _inputs(text, s)
            drawn = _draw(suite, inputs, s, 0)
        for c, ctl in enumerate(suite.controllers):
            if only_new and loop_is_compiled(inputs.reference, inputs.vehicle, **run_kwargs(kwargs[c], drawn)):
                continue
            units.append(Unit(f"suite {name}: {sc.name}, {ctl.name}", compile_suite_combination, (text, s, c)))
    return units


def _compile_task(unit: Unit) -> dict:
    """A task of :func:`compile_ahead`: the unit's seconds, or the one line of what went wrong."""
    from auvtrack.compiled import quiet_notices

    start = time.perf_counter()
    try:
        with quiet_notices():       # the caller tells the user, once
            unit.function(*unit.args)
    except AuvtrackError as exc:
        return {"seconds": time.perf_counter() - start, "error": str(exc)}
    return {"seconds": time.perf_counter() - start, "error": None}


def compile_ahead(units: Sequence[Unit], *, workers: int | None = None, progress: bool | None = None,
                  out=None) -> dict:
    """Compile every unit, in ``workers`` processes (default: every core); returns what was done.

    The first unit runs in this process (it compiles the parts the others share, which the
    forked workers then have); the others in parallel.  A terminal shows a progress bar;
    elsewhere (a log, CI) each finished unit is one line on ``out`` (default stderr).  The
    returned dict has ``units`` (label -> seconds, or the error's line), ``failed`` (the
    labels that failed), ``seconds`` (the wall time) and ``workers``.
    """
    from auvtrack.compiled import quiet_notices
    from auvtrack.sim.engine import progress_bar
    from auvtrack.studies.tasks import check_workers, run_tasks

    out = sys.stderr if out is None else out
    n_workers = min(check_workers(workers), max(len(units), 1))
    bar_shown = out.isatty() if progress is None else progress
    start = time.perf_counter()
    done: dict[str, dict] = {}
    with quiet_notices(), progress_bar(len(units), bar_shown, unit="unit", desc="compiling") as bar:
        for i, result in run_tasks(_compile_task, [(u,) for u in units], workers=n_workers, resumable=False):
            done[units[i].label] = result
            bar.update(1)
            if not bar_shown:
                what = result["error"] or f"{result['seconds']:.1f} s"
                print(f"auvtrack: compiling, {len(done)} of {len(units)} done: {units[i].label} ({what})", file=out,
                      flush=True)
    failed = [u.label for u in units if done[u.label]["error"]]
    return {"units": {u.label: done[u.label]["error"] or done[u.label]["seconds"] for u in units},
            "failed": failed, "seconds": time.perf_counter() - start, "workers": n_workers}


def compile_suite_ahead(suite, name: str, *, workers: int | None = None, out=None) -> int:
    """Before a benchmark's draws: compile its combinations not compiled yet, in parallel; returns how many.

    Each draw flies every controller, so that without this every worker would compile
    every controller's loop on its first draw, one after the other.  With one combination
    to compile, or one process, nothing is done here (the first draw compiles, and says so).
    """
    from auvtrack.studies.tasks import check_workers

    out = sys.stderr if out is None else out
    units = _combinations(suite, name, only_new=True)
    n_workers = min(check_workers(workers), len(units))
    if len(units) < 2 or n_workers < 2:
        return 0
    print(f"auvtrack: compiling the loops of {len(units)} controllers and scenarios first, in {n_workers} processes, "
          "first use only (`auvtrack compile --suite` does it ahead)", file=out, flush=True)
    done = compile_ahead(units, workers=n_workers, out=out)
    for label in done["failed"]:         # the draws meet the same problem and report it as theirs
        print(f"auvtrack: {label}: {done['units'][label]}", file=out)
    return len(units)
