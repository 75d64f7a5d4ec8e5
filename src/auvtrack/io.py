"""Atomic file output: a failed or interrupted run never leaves a half-written file."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "write_text", "write_json"]


def atomic_write(target: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` on a temporary file beside ``target``, then rename it into place.

    The rename is atomic on POSIX file systems: readers see the old file or the
    complete new one, never a part.  On any error the temporary file is removed
    and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part" + target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return target


def write_text(target: str | Path, text: str) -> Path:
    """Write a text file atomically (UTF-8)."""
    return atomic_write(target, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(target: str | Path, data) -> Path:
    """Write JSON atomically, indented, with a final newline."""
    return write_text(target, json.dumps(data, indent=2) + "\n")
