"""MkDocs hook: put the live ``--help`` text of every ``auvtrack`` command into docs/cli.md.

docs/cli.md holds one marker line per command::

    <!-- auvtrack-help: paper -->

At build time the marker is replaced by the output of ``auvtrack paper --help``, taken
from :func:`auvtrack.cli.main.build_parser` in this process (so the page always matches the
installed code), in a fenced text block.  ``auvtrack`` alone gives the top-level help.
A marker for a command the installed auvtrack does not have yet becomes a note saying
so.  A registered command without a marker is logged as a warning, which fails
``mkdocs build --strict``: every command must be documented.
"""

from __future__ import annotations

import argparse
import os
import re

from mkdocs.plugins import get_plugin_logger

log = get_plugin_logger(__name__)

MARKER = re.compile(r"^<!-- auvtrack-help: ([A-Za-z0-9_-]+) -->[ \t]*$", re.MULTILINE)
#: Width of the help text (argparse reads it from COLUMNS).
WIDTH = 100


def parser_and_commands() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and its sub-parsers by command name, in ``--help`` order."""
    from auvtrack.cli.main import build_parser

    parser = build_parser()
    commands: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:  # argparse keeps sub-parsers only on this (private) action
        if isinstance(action, argparse._SubParsersAction):
            commands.update(action.choices)
    return parser, commands


def help_text(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at a fixed width, whatever the terminal."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        return parser.format_help().rstrip()
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def on_page_markdown(markdown: str, page, config, files) -> str:
    if not MARKER.search(markdown):
        return markdown
    parser, commands = parser_and_commands()
    documented = set(MARKER.findall(markdown))
    for name in commands:
        if name not in documented:
            log.warning("%s has no section for the command 'auvtrack %s' (add a marker "
                        "'<!-- auvtrack-help: %s -->')", page.file.src_uri, name, name)

    def replace(match: re.Match) -> str:
        name = match.group(1)
        if name == "auvtrack":
            return f"```text\n$ auvtrack --help\n{help_text(parser)}\n```"
        if name in commands:
            return f"```text\n$ auvtrack {name} --help\n{help_text(commands[name])}\n```"
        return (f'!!! note "Not yet in this version"\n    The installed auvtrack has no command '
                f"`{name}` yet; this section is to be completed when it lands.")

    return MARKER.sub(replace, markdown)
