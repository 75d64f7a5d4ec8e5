"""Atomic file output: a failed or interrupted run never leaves a half-written file."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "write_text", "write_json", "output_folder"]


def atomic_write(target: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` on a temporary file beside ``target``, then rename it into place.

    The rename is atomic on POSIX file systems: readers see the old file or the
    complete new one, never a part.  On any error the temporary file is removed
    and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)  # like `mkdir -p` for the file's folder
    # hidden, and ending in .part, so that no glob for the results (*.nc, *.png) ever takes one
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        with open(tmp_path, "rb+") as fh:  # on disk before the rename
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return target


def write_text(target: str | Path, text: str) -> Path:
    """Write a text file atomically (UTF-8)."""
    return atomic_write(target, lambda p: p.write_text(text, encoding="utf-8"))


def _json_safe(value):
    """NaN and infinities as null: strict JSON has no such numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def write_json(target: str | Path, data) -> Path:
    """Write strict JSON atomically (NaN and infinities as null), indented, with a final newline."""
    return write_text(target, json.dumps(_json_safe(data), indent=2, allow_nan=False) + "\n")


def output_folder(path: str | Path, flag: str = "--out") -> Path:
    """Create the output folder ``path`` (and its parents) before any work starts.

    Raises
    ------
    ConfigurationError
        If ``path`` exists and is not a folder, or cannot be created.
    """
    from auvtrack.errors import ConfigurationError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"{flag} {path}: exists and is not a folder", field=flag)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"{flag} {path}: cannot create the folder ({exc.strerror})", field=flag) from None
    try:                                   # a folder that cannot take a file is refused before any work
        fd, probe = tempfile.mkstemp(prefix=".write-test.", suffix=".part", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigurationError(f"{flag} {path}: cannot write there ({exc.strerror}); allowed: a folder you can "
                                 "write to", field=flag) from None
    now = time.time()
    for stale in path.iterdir():           # temporaries of a writer killed before its rename (not a live one's)
        if _STALE.match(stale.name) and stale.is_file() and now - stale.stat().st_mtime > STALE_SECONDS:
            stale.unlink(missing_ok=True)
    return path


#: age [s] after which a temporary file of :func:`atomic_write` counts as left behind by a killed writer
STALE_SECONDS = 600.0
#: the temporary files of :func:`atomic_write` (``.NAME.XXXXXXXX.part``, formerly ``.part.EXT``)
_STALE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.part(\.[A-Za-z0-9]+)?$")
