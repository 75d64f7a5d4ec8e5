"""Calling a compiled kernel whose argument types never change, without numba's type dispatch.

numba's dispatcher finds the compiled version of a kernel for the types of the arguments
of each call: a fingerprint per argument, then a look-up.  For a kernel of twenty
arguments called between long stretches of other work (``add_waypoint`` once a minute
in a control loop, with the processor's caches cold) that search costs more than the
kernel: about 40 us against 16 us for the call itself, measured on the two-core
machine of benchmarks/bench_online_reference.py.  :class:`FixedTypes` calls the
kernel's compiled entry point for the one signature it has been used with
(:meth:`numba.core.dispatcher.Dispatcher.get_overload`) once the first call has
compiled or loaded it as usual.
"""

from __future__ import annotations

__all__ = ["FixedTypes"]


class FixedTypes:
    """A numba kernel called with arguments of the same types every time, through its entry point.

    The first call goes through the dispatcher (which compiles, or loads the cached
    machine code); later calls go straight to the entry point of the signature of the
    first call's argument types.  The caller keeps the argument types fixed (the same
    dtypes, dimensions, layouts and read-only flags, the same record types): the entry
    point converts the arguments to the types of that signature without checking them.
    """

    __slots__ = ("dispatcher", "_call")

    def __init__(self, dispatcher) -> None:
        self.dispatcher = dispatcher
        self._call = self._first

    def _first(self, *args):
        result = self.dispatcher(*args)
        signature = tuple(self.dispatcher.typeof_pyval(a) for a in args)
        try:
            self._call = self.dispatcher.get_overload(signature)
        except KeyError:  # the dispatcher converted an argument to an existing signature: keep its choice
            self._call = self.dispatcher
        return result

    def __call__(self, *args):
        return self._call(*args)
