"""Task functions for tests/test_long_studies.py (module level, so that worker processes can import them)."""

from __future__ import annotations

import os
import time
from pathlib import Path


def square(x: int, marker: str | None = None, die_at: int = -1, pause: float = 0.0) -> int:
    """x**2 after ``pause`` seconds; task ``die_at`` kills its own process the first time (``marker`` not yet there)."""
    time.sleep(pause)
    if x == die_at and marker is not None and not Path(marker).exists():
        Path(marker).write_text(str(os.getpid()))
        os._exit(3)      # the worker dies as if killed: no exception, no result
    return x * x
