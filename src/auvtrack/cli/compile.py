"""``auvtrack compile [SCENARIO ...] [--suite SUITE ...] [--all]``: compile ahead what later runs need.

Compiles, in parallel processes, the kernels of each named scenario (shipped name or
file: its run, and the served vehicle of ``auvtrack serve``), of each benchmark suite's
scenario and controller combinations, or with ``--all`` of every shipped scenario and
suite (:func:`auvtrack.studies.precompile.compile_ahead`).
numba keeps the machine code in its cache, so that no later ``run``, ``serve``,
``benchmark``, ``RealtimeController`` or environment waits for a compile.  The step after
installing auvtrack on a vehicle's computer, or on a machine that runs studies offline.
Exit status 0, or 2 when a scenario or suite could not be read or compiled (one line each).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("compile", help="compile ahead the kernels of scenarios, suites, or everything shipped",
                       description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    p.add_argument("--suite", action="append", default=[], metavar="SUITE",
                   help="a benchmark suite (shipped name or file): each of its scenario and controller combinations; "
                        "repeatable")
    p.add_argument("--all", action="store_true", help="every shipped scenario (and its served vehicle) and every shipped suite")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.scenario import shipped_scenarios
    from auvtrack.live.vehicle import served_units
    from auvtrack.studies.benchmark import shipped_suites
    from auvtrack.studies.precompile import compile_ahead, scenario_units, suite_units
    from auvtrack.studies.tasks import check_workers

    scenarios, suites = (shipped_scenarios(), shipped_suites()) if args.all else (args.scenarios, args.suite)
    if not (scenarios or suites):
        raise ConfigurationError("auvtrack compile: nothing named; allowed: one or more SCENARIO, --suite SUITE, or "
                                 "--all", field="scenarios")
    units = scenario_units(scenarios) + served_units(scenarios) + suite_units(suites)
    workers = min(check_workers(args.workers), len(units))
    print(f"auvtrack compile: {len(units)} combinations of parts in {workers} processes (each takes seconds to a "
          "minute on an empty cache, a second once compiled)", file=sys.stderr, flush=True)
    done = compile_ahead(units, workers=workers)
    for label in done["failed"]:
        print(f"auvtrack compile: {label}: {done['units'][label]}", file=sys.stderr)
    print(f"compiled {len(units) - len(done['failed'])} of {len(units)} combinations in {done['seconds']:.1f} s with "
          f"{done['workers']} processes", flush=True)
    return 2 if done["failed"] else 0
