"""The documentation site: the equation map points at real code, covers every equation, and builds.

(a) every ``auvtrack.*`` name in docs/equations.md resolves by import;
(b) every equation (1)-(41) of the paper has a row in the map;
(c) every ``auvtrack`` command has a section in docs/cli.md;
(d) ``mkdocs build --strict`` succeeds (skipped when mkdocs is not installed).
No network: the build reads only the repository and the installed packages.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EQUATIONS = DOCS / "equations.md"
N_EQUATIONS = 41

# `auvtrack.module.name` in backticks (as the text of an autorefs link or alone)
NAME = re.compile(r"`(auvtrack(?:\.[A-Za-z_][A-Za-z0-9_]*)+)`")
# (12) or a range (12)-(14) / (12)–(14)
EQ_RANGE = re.compile(r"\((\d+)\)\s*[–-]\s*\((\d+)\)")
EQ_SINGLE = re.compile(r"\((\d+)\)")


def split_row(line: str) -> list[str]:
    """Cells of a Markdown table row, honouring escaped pipes (``\\|``)."""
    cells = re.split(r"(?<!\\)\|", line.strip())
    return [c.strip() for c in cells[1:-1]]


def equation_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """Every table of the page as (header, rows)."""
    tables = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and re.match(r"^\|(\s*:?-+:?\s*\|)+\s*$", lines[i + 1]):
            header = split_row(lines[i])
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(split_row(lines[i]))
                i += 1
            tables.append((header, rows))
        else:
            i += 1
    return tables


def map_rows() -> list[tuple[str, str]]:
    """(equation cell, implementation cell) of every row of the equation map."""
    out = []
    for header, rows in equation_tables(EQUATIONS.read_text(encoding="utf-8")):
        if header[:3] != ["Eq.", "Paper", "Implemented by"]:
            continue
        for row in rows:
            assert len(row) == len(header), f"malformed row in {EQUATIONS.name}: {row}"
            out.append((row[0], row[2]))
    return out


def resolve(dotted: str):
    """Import the longest importable module prefix of ``dotted`` and getattr the rest."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        module_name = ".".join(parts[:cut])
        try:
            obj = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and not module_name.startswith(exc.name) and exc.name != module_name:
                raise  # the module exists but an import inside it failed
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_equation_map_parses():
    rows = map_rows()
    assert len(rows) > N_EQUATIONS, "the equation map should have a row for every equation"
    for eq, impl in rows:
        assert NAME.search(impl), f"row {eq!r} names no auvtrack function or class"


def test_every_name_in_the_equation_map_resolves():
    names = sorted(set(NAME.findall(EQUATIONS.read_text(encoding="utf-8"))))
    assert len(names) > 40
    missing = []
    for name in names:
        try:
            resolve(name)
        except (ImportError, AttributeError) as exc:
            missing.append(f"{name}: {type(exc).__name__}: {exc}")
    assert not missing, "names in docs/equations.md that do not exist:\n" + "\n".join(missing)


def test_every_equation_is_mapped():
    covered: set[int] = set()
    for eq, _ in map_rows():
        for a, b in EQ_RANGE.findall(eq):
            covered.update(range(int(a), int(b) + 1))
        covered.update(int(n) for n in EQ_SINGLE.findall(eq))
    missing = sorted(set(range(1, N_EQUATIONS + 1)) - covered)
    assert not missing, f"equations without a row in docs/equations.md: {missing}"
    assert max(covered) <= N_EQUATIONS, f"the paper has no equation {max(covered)}"


def test_unnumbered_equations_are_mapped():
    labels = " ".join(eq for eq, _ in map_rows())
    for label in ("P", "q-chain", "error dynamics", "s(t)"):
        assert label in labels, f"no row for the paper's unnumbered {label!r}"


def test_every_command_has_a_section_in_cli_md():
    from auvtrack.cli.main import build_parser

    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"^<!-- auvtrack-help: ([A-Za-z0-9_-]+) -->", text, re.MULTILINE))
    parser = build_parser()
    commands = {name for action in parser._actions if hasattr(action, "choices") and isinstance(action.choices, dict)
                for name in action.choices}
    assert commands, "no sub-commands found on the auvtrack parser"
    missing = sorted(commands - documented)
    assert not missing, f"docs/cli.md has no section (marker '<!-- auvtrack-help: NAME -->') for: {missing}"


def test_api_pages_name_existing_modules():
    modules = [module for page in sorted((DOCS / "api").glob("*.md"))
               for module in re.findall(r"^::: (\S+)", page.read_text(encoding="utf-8"), re.MULTILINE)]
    assert len(modules) >= 20, modules  # every area of the package has a page
    for module in modules:
        importlib.import_module(module)


@pytest.mark.skipif(importlib.util.find_spec("griffe") is None, reason="griffe (from mkdocstrings[python]) is not installed")
def test_docstring_rewrites_of_the_api_pages():
    sys.path.insert(0, str(DOCS / "hooks"))
    try:
        from griffe_markdown import plain_text
    finally:
        sys.path.remove(str(DOCS / "hooks"))
    assert plain_text("sigma = Theta - breaks[i] [m].") == "sigma = Theta - breaks[i] \\[m]."
    assert plain_text("see :class:`~auvtrack.errors.SingularityError`") == "see `SingularityError`"
    assert plain_text(":func:`auvtrack.sim.engine.simulate`") == "`auvtrack.sim.engine.simulate`"
    assert plain_text(":attr:`QuinticPath.coeffs <auvtrack.planning.path.QuinticPath.coeffs>`") == "`QuinticPath.coeffs`"
    assert plain_text(":mod:`.timing`, x = [[1, 2],\n [3, 4]]") == "`timing`, x = [[1, 2],\n [3, 4]]"


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
                    reason="mkdocs and mkdocstrings[python] are not installed (the 'docs' extra)")
@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"), "-d", str(site)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    for page in ("index.html", "equations/index.html", "cli/index.html", "continuous-plant/index.html",
                 "api/model/index.html", "api/planning/index.html", "api/controller/index.html",
                 "api/simulation/index.html", "api/results/index.html", "api/cli/index.html"):
        assert (site / page).is_file(), f"{page} was not built"
    cli = (site / "cli" / "index.html").read_text(encoding="utf-8")
    assert "auvtrack paper --help" in cli and "--plant" in cli, "the CLI help text was not inserted"
