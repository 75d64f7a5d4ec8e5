"""Output formats of a run, by name: each one file name and one writer, added by one registration.

``auvtrack run`` writes every registered format (or those of ``--formats``) into its
output folder:

``"netcdf"``
    ``result.nc``: the run and the validated scenario, CF conventions
    (:func:`auvtrack.io.results.save_result`; needs ``auvtrack[netcdf]``).
``"csv"``
    ``result.csv``: one row per sample, units in the column names
    (:func:`auvtrack.io.results.save_csv`).

A new format is a function ``write(result, path, scenario) -> Path`` (``scenario``
the validated scenario as a dict, or None) and one call to :func:`register_writer`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from auvtrack.io.results import save_csv, save_result
from auvtrack.registry import Registry

__all__ = ["OutputFormat", "WRITERS", "register_writer", "write_outputs"]


@dataclass(frozen=True)
class OutputFormat:
    """A registered output format: its name, the file it writes in the output folder, and the writer."""

    name: str
    filename: str
    write: Callable
    description: str


#: The registered output formats, by name.
WRITERS: Registry[OutputFormat] = Registry("output format", "format")


def register_writer(name: str, filename: str, write: Callable, *, description: str) -> OutputFormat:
    """Register an output format; ``write(result, path, scenario) -> Path``."""
    return WRITERS.register(name, OutputFormat(name, filename, write, description))


def write_outputs(result, folder: Path, scenario: dict | None, formats=None) -> list[Path]:
    """Write ``result`` in each of ``formats`` (default: every registered one) into ``folder``."""
    names = WRITERS.names() if formats is None else list(formats)
    kinds = [WRITERS.get(n) for n in names]           # every name checked before anything is written
    return [kind.write(result, Path(folder) / kind.filename, scenario) for kind in kinds]


register_writer("netcdf", "result.nc", lambda result, path, scenario: save_result(result, path, scenario=scenario),
                description="the run and its scenario as NetCDF-4 (CF conventions)")
register_writer("csv", "result.csv", lambda result, path, scenario: save_csv(result, path),
                description="one row per sample, units in the column names")
