"""Reading auvtrack's TOML data files with bounded work and one-line errors: the one reader of every loader.

Scenario, vehicle, thrust-curve, sensor and benchmark-suite files are all read by
:func:`read_toml` (a file) or :func:`parse_toml` (text already in hand, a shipped file):

- only a regular file is opened (a FIFO would block the reader forever, a device such as
  ``/dev/zero`` never end, a folder is no file), and at most its kind's size limit is read;
- the text must be UTF-8; the error names the first byte that is not;
- TOML nested deeper than :data:`MAX_DEPTH` tables and arrays is refused, whether Python's
  parser runs out of stack on it (100,000 levels) or the document parses (the loaders walk it
  recursively);
- text values may not hold NUL or other control characters (tab, newline and carriage return
  aside): they reach result files whose formats cannot store them (HDF5 strings end at a NUL),
  and a check must refuse what a run would fail on.

Every error is the loader's own class (its kind of file), one line, naming the file and the
key path.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path

__all__ = ["read_toml", "parse_toml", "check_tree", "check_text", "MAX_DEPTH"]

#: the deepest nesting of tables and arrays a data file may have
MAX_DEPTH = 32
#: control characters a text value may not hold (tab, newline and carriage return are allowed)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")


def read_toml(path: str | Path, what: str, error: Callable[[str, str], Exception], max_bytes: int,
              check: bool = True) -> dict:
    """The TOML document of the file ``path``: checked as the module notes say.

    ``what`` names the kind of file in messages ("scenario file", "vehicle file", ...);
    ``error(message, key)`` builds the loader's exception (key: the key path, or "" for the file
    as a whole); ``max_bytes`` is the kind's size limit; ``check`` as :func:`parse_toml`.
    """
    path = Path(path)
    origin = f"{what} {path}" if what else str(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise error(f"{origin}: cannot read it: {exc.strerror or exc}", "") from None
    _regular(info, origin, error)
    try:
        # opened without blocking (a FIFO put in its place since the check would block a plain open), then
        # checked again on what was opened
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise error(f"{origin}: cannot read it: {exc.strerror or exc}", "") from None
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        _regular(info, origin, error)
        if info.st_size > max_bytes:
            raise error(f"{origin}: {info.st_size:,} bytes; allowed: at most {max_bytes:,} bytes", "")
        try:
            data = f.read(max_bytes + 1)        # a file that grew since: still bounded
        except OSError as exc:
            raise error(f"{origin}: cannot read it: {exc.strerror or exc}", "") from None
    if len(data) > max_bytes:
        raise error(f"{origin}: more than {max_bytes:,} bytes; allowed: at most {max_bytes:,} bytes", "")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{origin}: not UTF-8 text ({exc.reason} at byte {exc.start}); allowed: a UTF-8 TOML file "
                    "(save it as UTF-8)", "") from None
    return parse_toml(text, origin, error, check)


def _regular(info: os.stat_result, origin: str, error) -> None:
    if not stat.S_ISREG(info.st_mode):
        kind = ("a folder" if stat.S_ISDIR(info.st_mode) else "a FIFO" if stat.S_ISFIFO(info.st_mode)
                else "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "a socket"
                if stat.S_ISSOCK(info.st_mode) else "not a regular file")
        raise error(f"{origin}: {kind}; allowed: a regular TOML file", "")


def parse_toml(text: str, origin: str, error: Callable[[str, str], Exception], check: bool = True) -> dict:
    """The TOML document ``text`` (read from ``origin``), with its nesting and text values checked (unless
    ``check`` is False: a caller that checks the tree itself, as :meth:`Scenario.from_dict` does every scenario)."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise error(f"{origin}: tables or arrays nested too deep to parse; allowed: at most {MAX_DEPTH} levels",
                    "") from None
    except tomllib.TOMLDecodeError as exc:
        message = f"{origin}: not valid TOML: {exc}"
        found = re.search(r"line (\d+)", str(exc))
        lines = text.splitlines()
        if found and 1 <= int(found.group(1)) <= len(lines):
            message += f"; the line reads {lines[int(found.group(1)) - 1].strip()[:200]!r}"
        raise error(message, "") from None
    if check:
        check_tree(data, origin, error)
    return data


def check_tree(data, origin: str, error: Callable[[str, str], Exception]) -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH` and text values with control characters, anywhere in ``data``
    (a parsed document, or a dict built in Python: the same rules as a file's)."""
    _walk(data, "", 0, origin, error)


def check_text(value: str, where: str, origin: str, error: Callable[[str, str], Exception]) -> None:
    """Refuse a text value with NUL or another control character (see the module notes)."""
    bad = _CONTROL.search(value)
    if bad:
        raise error(f"{origin}: field {where} holds the control character {bad.group()!r} at position {bad.start()}; "
                    "allowed: text without NUL and control characters (tab and newline aside)", where)


def _walk(node, where: str, depth: int, origin: str, error) -> None:
    if depth > MAX_DEPTH:
        raise error(f"{origin}: field {where} is nested {depth} levels deep; allowed: at most {MAX_DEPTH}", where)
    if isinstance(node, dict):
        for key, value in node.items():
            name = f"{where}.{key}" if where else str(key)
            check_text(str(key), name, origin, error)
            _walk(value, name, depth + 1, origin, error)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            _walk(value, f"{where}[{i}]", depth + 1, origin, error)
    elif isinstance(node, str):
        check_text(node, where, origin, error)
