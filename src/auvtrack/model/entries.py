"""Checked entries of the vehicle files: ``{ value, unit, source }`` tables and plain keys.

Every number of a vehicle file says its unit and where it came from; these helpers
check one entry and name the key in every error.
"""

from __future__ import annotations

import math

import numpy as np

from auvtrack.errors import VehicleFileError

__all__ = ["measured", "reject_unknown", "require_source"]

_RULES = {"any": ("finite", lambda x: True), "pos": ("> 0", lambda x: x > 0), "nonneg": (">= 0", lambda x: x >= 0)}


def measured(origin: str, where: str, entry, unit: str, n: int | None = None, rule: str = "any",
             error: type = VehicleFileError):
    """The value of a ``{ value, unit, source }`` table: a float (n None) or n floats.

    ``rule`` is ``"any"`` (finite), ``"pos"`` (> 0) or ``"nonneg"`` (>= 0); ``error`` the
    error class raised (the file's kind: vehicle or sensor file).

    Raises
    ------
    VehicleFileError
        Naming ``where`` and saying what is allowed.
    """
    if not isinstance(entry, dict) or set(entry) != {"value", "unit", "source"}:
        raise error(f"{origin}: field {where} must be a table {{ value = ..., unit = \"{unit}\", source = \"...\" }}",
                               field=where)
    if entry["unit"] != unit:
        raise error(f"{origin}: field {where} has unit {entry['unit']!r}; expected {unit!r}", field=where)
    if not isinstance(entry["source"], str) or not entry["source"].strip():
        raise error(f"{origin}: field {where}: 'source' must be a non-empty text", field=where)
    value = entry["value"]
    items = value if isinstance(value, list) else [value]
    if (n is None) == isinstance(value, list) or (n is not None and len(items) != n) or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in items):
        raise error(f"{origin}: field {where}: value {value!r}; expected "
                               f"{'one finite number' if n is None else f'{n} finite numbers'}", field=where)
    text, ok = _RULES[rule]
    bad = [x for x in items if not ok(x)]
    if bad:
        raise error(f"{origin}: field {where} = {bad[0]!r} {unit}; allowed: {text}", field=where)
    return float(value) if n is None else np.array(items, dtype=float)


def reject_unknown(origin: str, where: str, table: dict, allowed, error: type = VehicleFileError) -> None:
    """Raise for a key of ``table`` not in ``allowed``, naming it and listing the allowed keys."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        prefix = f"{where}." if where else ""
        raise error(f"{origin}: field {prefix}{unknown[0]}: unknown key; allowed: {', '.join(sorted(allowed))}",
                               field=f"{prefix}{unknown[0]}")


def require_source(origin: str, where: str, table: dict) -> str:
    """The non-empty ``source`` text of a table."""
    src = table.get("source")
    if not isinstance(src, str) or not src.strip():
        raise VehicleFileError(f"{origin}: field {where}.source must be a non-empty text saying where the model comes from",
                               field=f"{where}.source")
    return src
