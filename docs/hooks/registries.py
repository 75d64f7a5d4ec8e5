"""MkDocs hook: the registered parts, read from the registries at build time.

A page line ``<!-- auvtrack-registries -->`` becomes one table per registry
(control laws, observers, plants, output formats) with each part's name and
one-line description, so the documentation lists exactly what the installed
code offers.
"""

from __future__ import annotations

MARKER = "<!-- auvtrack-registries -->"


def tables() -> str:
    from auvtrack.control.laws import LAWS
    from auvtrack.control.observers import OBSERVERS
    from auvtrack.io.writers import WRITERS
    from auvtrack.plants import PLANTS

    out = []
    for title, registry, where in (("Control laws", LAWS, "auvtrack.control.laws.LAWS"),
                                   ("Observers", OBSERVERS, "auvtrack.control.observers.OBSERVERS"),
                                   ("Plants", PLANTS, "auvtrack.plants.PLANTS"),
                                   ("Output formats", WRITERS, "auvtrack.io.writers.WRITERS")):
        out.append(f"**{title}** (`{where}`)\n\n| name | what it is |\n|---|---|")
        out += [f"| `{name}` | {entry.description} |" for name, entry in registry.items()]
        out.append("")
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, tables())
