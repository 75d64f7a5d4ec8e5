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
from auvtrack.optional import require
from auvtrack.registry import Registry

__all__ = ["OutputFormat", "WRITERS", "register_writer", "check_formats", "write_outputs"]


@dataclass(frozen=True)
class OutputFormat:
    """A registered output format: its name, the file it writes in the output folder, and the writer."""

    name: str
    filename: str
    write: Callable
    description: str
    requires: tuple = ()      # (module, extra) pairs the writer imports


def check_formats(formats=None) -> list[OutputFormat]:
    """The formats asked for (default: all), each known and with its packages installed.

    Raises
    ------
    ConfigurationError, MissingDependencyError
        Before anything is run or written.
    """
    kinds = [WRITERS.get(n) for n in (WRITERS.names() if formats is None else list(formats))]
    for kind in kinds:
        for module, extra in kind.requires:
            require(module, extra, f"{kind.name} results")
    return kinds


#: The registered output formats, by name.
WRITERS: Registry[OutputFormat] = Registry("output format", "format")


def register_writer(name: str, filename: str, write: Callable, *, description: str,
                    requires: tuple = ()) -> OutputFormat:
    """Register an output format; ``write(result, path, scenario) -> Path``; ``requires``: (module, extra) pairs."""
    return WRITERS.register(name, OutputFormat(name, filename, write, description, tuple(requires)))


def write_outputs(result, folder: Path, scenario: dict | None, formats=None) -> list[Path]:
    """Write ``result`` in each of ``formats`` (default: every registered one) into ``folder``."""
    kinds = check_formats(formats)                     # every format checked before anything is written
    return [kind.write(result, Path(folder) / kind.filename, scenario) for kind in kinds]


register_writer("netcdf", "result.nc", lambda result, path, scenario: save_result(result, path, scenario=scenario),
                description="the run and its scenario as NetCDF-4 (CF conventions)",
                requires=(("xarray", "netcdf"), ("h5netcdf", "netcdf")))
register_writer("csv", "result.csv", lambda result, path, scenario: save_csv(result, path),
                description="one row per sample, units in the column names")
