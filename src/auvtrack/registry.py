"""Registries of the interchangeable parts: control laws, observers, plants, output formats.

A part is added by one file that defines it and one call that registers it, as
:func:`scipy.integrate.solve_ivp` has its methods by name.  The scenario schema,
the command line and the documentation list what a registry holds, so a new
part appears everywhere without touching them.

Compiled parts (laws, observers, plants) are records: a :class:`typing.NamedTuple`
class per part whose instance carries the part's numbers.  The compiled loop
calls a part through a generic function (:func:`auvtrack.control.laws.law_gamma`,
:func:`auvtrack.plants.plant_step`, ...) that numba resolves at compile time
from the record's class, so a kernel is compiled once per combination of parts
that is actually used, and never for the others.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

from auvtrack.errors import ConfigurationError

__all__ = ["Registry"]

E = TypeVar("E")


class Registry(Generic[E]):
    """Parts of one kind by name.

    Parameters
    ----------
    kind : str
        What the parts are, for messages (``"control law"``, ``"plant"``, ...).
    field : str
        The setting that names a part (``"law"``, ``"plant"``), for messages.
    """

    def __init__(self, kind: str, field: str):
        self.kind = kind
        self.field = field
        self._entries: dict[str, E] = {}
        self._by_record: dict[type, E] = {}

    def register(self, name: str, entry: E, records: type | tuple[type, ...] = (), *, replace: bool = False) -> E:
        """Register ``entry`` under ``name`` (and its compiled record classes, if any); returns ``entry``.

        Raises
        ------
        ConfigurationError
            If the name is taken (unless ``replace``) or not a plain identifier.
        """
        if not (isinstance(name, str) and name.replace("-", "_").isidentifier()):
            raise ConfigurationError(f"{self.kind} name {name!r}; allowed: letters, digits, '_' and '-'", field="name")
        if name in self._entries and not replace:
            raise ConfigurationError(f"{self.kind} {name!r} is already registered", field="name")
        self._entries[name] = entry
        for record in records if isinstance(records, tuple) else (records,):
            self._by_record[record] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove a part (for tests that register toy parts)."""
        entry = self._entries.pop(name)
        for rec in [r for r, e in self._by_record.items() if e is entry]:
            del self._by_record[rec]

    def get(self, name: str) -> E:
        """The part called ``name``.

        Raises
        ------
        ConfigurationError
            For an unknown name; the message lists the registered ones.
        """
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise ConfigurationError(f"{self.field} = {name!r}: unknown {self.kind}; allowed: {', '.join(map(repr, self.names()))}",
                                     field=self.field) from None

    def for_record(self, record: type) -> E:
        """The part whose compiled record class is ``record`` (used while numba types a call)."""
        return self._by_record[record]

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def items(self):
        """(name, entry) pairs in registration order."""
        return self._entries.items()
