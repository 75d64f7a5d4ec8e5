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
the validated scenario as a dict, or None) and one call to :func:`register_writer`.  A format
that can hold the run's id (the id ``auvtrack run`` gives each set of files it writes, see
docs/cli.md) is registered with ``stamps_run_id=True`` and is called as
``write(result, path, scenario, run_id=..., lost_position_m=...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from auvtrack.io.results import save_csv, save_result
from auvtrack.optional import require
from auvtrack.registry import Registry

__all__ = ["OutputFormat", "WRITERS", "register_writer", "check_formats", "write_outputs", "output_filenames"]


@dataclass(frozen=True)
class OutputFormat:
    """A registered output format: its name, the file it writes in the output folder, and the writer."""

    name: str
    filename: str
    write: Callable
    description: str
    requires: tuple = ()      # (module, extra) pairs the writer imports
    stamps_run_id: bool = False   # the writer takes run_id= and lost_position_m= and stores them in its file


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
                    requires: tuple = (), stamps_run_id: bool = False) -> OutputFormat:
    """Register an output format; ``write(result, path, scenario) -> Path``; ``requires``: (module, extra) pairs;
    ``stamps_run_id``: the writer also takes ``run_id=`` and ``lost_position_m=`` (keywords) and stores them."""
    return WRITERS.register(name, OutputFormat(name, filename, write, description, tuple(requires),
                                               bool(stamps_run_id)))


def write_outputs(result, folder: Path, scenario: dict | None, formats=None, *, run_id: str | None = None,
                  lost_position_m: float | None = None) -> list[Path]:
    """Write ``result`` in each of ``formats`` (default: every registered one) into ``folder``.

    ``run_id`` and ``lost_position_m`` go to the formats that store them (``stamps_run_id``).
    """
    kinds = check_formats(formats)                     # every format checked before anything is written
    stamp = {"run_id": run_id, "lost_position_m": lost_position_m}
    return [kind.write(result, Path(folder) / kind.filename, scenario, **stamp) if kind.stamps_run_id
            else kind.write(result, Path(folder) / kind.filename, scenario) for kind in kinds]


def output_filenames() -> tuple[str, ...]:
    """The file names of every registered format (what a run may have written besides metrics and figures)."""
    return tuple(WRITERS.get(name).filename for name in WRITERS.names())


register_writer("netcdf", "result.nc",
                lambda result, path, scenario, run_id=None, lost_position_m=None: save_result(
                    result, path, scenario=scenario, run_id=run_id, lost_position_m=lost_position_m),
                description="the run and its scenario as NetCDF-4 (CF conventions), with the run's id",
                requires=(("xarray", "netcdf"), ("h5netcdf", "netcdf")), stamps_run_id=True)
register_writer("csv", "result.csv", lambda result, path, scenario: save_csv(result, path),
                description="one row per sample, units in the column names")
