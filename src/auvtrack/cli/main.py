"""The ``auvtrack`` command line.

Each command lives in the module of its concept and registers itself here with
``add_parser(subparsers)`` and ``run(args) -> int``.  Errors of auvtrack
(:class:`~auvtrack.errors.AuvtrackError`) are reported as one line on stderr
with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings

from auvtrack.errors import AuvtrackError, PlanningWarning

__all__ = ["main", "build_parser"]

#: command modules, in the order ``--help`` lists them
COMMAND_MODULES = [
    "auvtrack.studies.paper",
    "auvtrack.cli.path",
    "auvtrack.studies.stability",
    "auvtrack.studies.robustness",
    "auvtrack.studies.montecarlo",
    "auvtrack.studies.benchmark",
    "auvtrack.studies.tune",
    "auvtrack.cli.results",
    "auvtrack.cli.run",
    "auvtrack.cli.vehicle",
    "auvtrack.cli.serve",
    "auvtrack.cli.compile",
]


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with every command of :data:`COMMAND_MODULES`."""
    parser = argparse.ArgumentParser(
        prog="auvtrack",
        description="Discrete-time AUV trajectory tracking: online quintic planning, computed torque, GESO.",
    )
    from auvtrack import __version__

    parser.add_argument("--version", action="version", version=f"auvtrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        module.add_parser(sub)
    return parser


def _show_planning_warning(command: str):
    """A warning shown as one line ``auvtrack COMMAND: warning: ...`` on stderr (other warnings as usual)."""
    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, PlanningWarning):
            print(f"auvtrack {command}: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)
    return show


def main(argv: list[str] | None = None) -> int:
    """Run ``auvtrack`` with ``argv`` (default: the process's arguments); returns the exit status.

    0 on success, 1 when a run failed (diverged, or lost track), 2 for bad input or an
    error that stopped the command (one line on stderr), 128 + the signal's number when
    stopped by SIGINT (130) or SIGTERM (143).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from auvtrack.studies.tasks import Stopped, stop_on_signals

    try:
        with warnings.catch_warnings(), stop_on_signals():
            warnings.showwarning = _show_planning_warning(args.command)
            return int(args.func(args) or 0)
    except AuvtrackError as exc:
        # a path with bytes that are not UTF-8 is printed with them as \xNN, not a UnicodeEncodeError
        line = f"auvtrack {args.command}: error: {exc}".encode("utf-8", "backslashreplace").decode("utf-8")
        print(line, file=sys.stderr)
        return 2
    except Stopped as exc:        # SIGINT (Ctrl-C) or SIGTERM: what finished is written, marked incomplete
        print(f"auvtrack {args.command}: stopped by {signal.Signals(exc.signum).name}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f"auvtrack {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a program that stopped reading (e.g. head)
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
