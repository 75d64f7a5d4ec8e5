"""The layout's rule: data flows one way, and the core install needs no optional package.

Every import in the package (module level and inside functions, read from the
source with :mod:`ast`) is checked against the layer order of docs/architecture.md:
a stage imports only the stages upstream of it.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "auvtrack"

#: what each stage may import (besides itself); the data flow of docs/architecture.md
ALLOWED = {
    "errors": set(),
    "compiled": set(),
    "registry": {"errors"},
    "optional": {"errors"},
    "model": {"errors", "compiled"},
    "planning": {"errors", "compiled", "model"},
    "navigation": {"errors", "compiled", "model"},
    "plants": {"errors", "compiled", "registry", "model"},
    "control": {"errors", "compiled", "registry", "model", "planning", "plants"},
    "sim": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation"},
    "io": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim"},
    "plots": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim", "io"},
    "studies": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim", "io", "plots"},
    "live": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim", "io", "plots"},
    "gym": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim", "io", "plots", "studies"},
    "cli": {"errors", "compiled", "registry", "model", "planning", "plants", "control", "navigation", "sim", "io", "plots", "studies", "live"},
}


def _stage(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "auvtrack" or len(parts) < 2:
        return None
    return parts[1]


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
            out += [f"{node.module}.{a.name}" for a in node.names if node.module == "auvtrack"]
    return out


def test_every_import_runs_with_the_data_flow():
    wrong = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        mine = rel.parts[0].removesuffix(".py") if rel.parts[0] != "__init__.py" else None
        if mine in (None, "__main__"):
            continue
        assert mine in ALLOWED, f"{rel}: stage {mine!r} is not in the layout"
        for module in _imports(path):
            other = _stage(module)
            if other in (None, mine, "__init__") or other not in ALLOWED:
                continue
            if other not in ALLOWED[mine] and not (other == "optional" and mine != "errors"):
                wrong.append(f"{rel} imports {module} ({mine} -> {other})")
    assert not wrong, "imports against the data flow:\n" + "\n".join(wrong)


def test_relative_imports_are_not_used():
    # absolute imports make the stage of every import visible (and checkable above)
    rel = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
           if any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(ast.parse(p.read_text())))]
    assert not rel


OPTIONAL = ("matplotlib", "pandas", "xarray", "dask", "distributed", "h5py", "h5netcdf", "gymnasium")


@pytest.mark.parametrize("module", ["auvtrack.control.realtime", "auvtrack.sim.engine", "auvtrack.io.scenario"])
def test_the_core_loads_no_optional_package(module):
    code = (f"import sys, {module}\n"
            f"print(','.join(m for m in {OPTIONAL!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"importing {module} loaded {out}"


def test_python_dash_m_runs_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "auvtrack", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "paper" in proc.stdout and "montecarlo" in proc.stdout


def test_every_raised_auvtrack_error_names_its_field():
    # every mistake reaches the user as an AuvtrackError with the field it concerns: its
    # constructor's field= keyword (ScenarioError, in io.scenario, takes its key path positionally)
    import auvtrack.errors as errors

    classes = {name for name, obj in vars(errors).items()
               if isinstance(obj, type) and issubclass(obj, errors.AuvtrackError)}
    missing = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                f = node.exc.func
                name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if name in classes and not any(k.arg == "field" for k in node.exc.keywords):
                    missing.append(f"{path.relative_to(SRC)}:{node.lineno}")
    assert not missing, missing


def test_every_data_file_is_packaged():
    # a wheel holds only the package data that pyproject.toml names: a data file outside those globs works
    # in an editable install and is missing from a regular one (the sensor file was, until 2026-12-22)
    import tomllib

    globs = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    packaged = {p for g in globs["auvtrack"] for p in SRC.glob(g)}
    data = {p for p in (SRC / "data").rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    assert data and data <= packaged, sorted(str(p.relative_to(SRC)) for p in data - packaged)
