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

:func:`is_compiled` says whether a call with given arguments would find machine code
(compiled in this process, or in numba's cache) or compile first: what a notice to the
user, or a compile ahead in other processes, is decided on.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys

__all__ = ["FixedTypes", "is_compiled", "cache_is_cold", "compile_notice", "quiet_notice", "quiet_notices",
           "start_helper", "helper_input"]

_NOTICE_GIVEN = False        # no notice at all (a helper, or a compile ahead that tells the user itself)
_NOTICES: set = set()        # what has been announced in this process


def cache_is_cold(kernel) -> bool:
    """Whether numba's cache holds no machine code of ``kernel`` at all yet (its index file is missing)."""
    cache = getattr(kernel, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return index is not None and not os.path.exists(index)


def is_compiled(kernel, args) -> bool:
    """Whether ``kernel(*args)`` runs machine code at once: compiled in this process or held by numba's cache.

    The argument types are the dispatcher's own (``typeof_pyval``); the cache is looked up
    by numba's index key of that signature (the kernel's bytecode, the machine, the
    source file's stamp), as the call itself would look.  Where numba's internals differ
    (another version), it falls back to whether the kernel's cache is empty.
    """
    signature = tuple(kernel.typeof_pyval(a) for a in args)
    if signature in kernel.overloads:
        return True
    cache = getattr(kernel, "_cache", None)
    if not hasattr(cache, "_cache_file"):       # a kernel not cached on disk: only this process counts
        return False
    try:
        key = cache._index_key(signature, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:        # numba's private cache API changed: the coarse answer
        return not cache_is_cold(kernel)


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


def compile_notice(kernel, args, what: str = "the kernels", seconds: str = "10-60 s") -> bool:
    """Say on stderr that ``kernel(*args)`` is about to compile, once per process and ``what``; returns whether it will.

    ``what`` names what compiles and ``seconds`` how long it takes on a 2-core machine with
    an empty cache (benchmarks/bench_compile.py).  Silent when numba's cache or this process
    holds the machine code (:func:`is_compiled`), after a notice of the same ``what``, and
    within :func:`quiet_notices` or after :func:`quiet_notice`.  ``args=None``
    for a kernel of one signature called deep inside other code (the planner's): it counts as
    compiled when it has any machine code, here or in the cache.
    """
    if args is None:
        compiled = bool(kernel.overloads) or not cache_is_cold(kernel)
    else:
        compiled = is_compiled(kernel, args)
    if compiled:
        return False
    if not _NOTICE_GIVEN and what not in _NOTICES:
        _NOTICES.add(what)
        print(f"auvtrack: compiling {what}, first use only, about {seconds} (`auvtrack compile` does it ahead)",
              file=sys.stderr, flush=True)
    return True


@contextlib.contextmanager
def quiet_notices():
    """No compile notice from this process within the block (a compile ahead that tells the user itself)."""
    global _NOTICE_GIVEN
    before, _NOTICE_GIVEN = _NOTICE_GIVEN, True
    try:
        yield
    finally:
        _NOTICE_GIVEN = before


def quiet_notice() -> None:
    """No compile notice from this process (a helper compiling for another one, :mod:`auvtrack.sim.ahead`)."""
    global _NOTICE_GIVEN
    _NOTICE_GIVEN = True


def start_helper(entry: str, payload):
    """A helper process running ``entry()`` ("module:function") on ``payload``, to compile into numba's cache.

    The payload is pickled to the helper's standard input (:func:`helper_input` reads it
    there); the helper's output is discarded.  Returns the process, or None where it could
    not be started (a payload that cannot cross to another process, no interpreter to run):
    the caller then compiles in its own process, as without a helper.
    """
    import pickle
    import subprocess

    try:
        data = pickle.dumps(payload)
    except Exception:
        return None
    module, function = entry.split(":")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    try:
        proc = subprocess.Popen([sys.executable, "-c", f"from {module} import {function}; {function}()"],
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return None
    try:
        proc.stdin.write(data)
        proc.stdin.close()
    except OSError:          # the helper died at once
        proc.wait()
        return None
    _RUNNING.append(proc)
    return proc


#: the helper processes started by this one: stopped when it exits (no helper outlives its caller)
_RUNNING: list = []


@atexit.register
def _stop_helpers() -> None:
    for proc in _RUNNING:
        if proc.poll() is None:
            proc.terminate()


def helper_input():
    """In a helper of :func:`start_helper`: its payload; the helper says nothing of its compiles (its caller does)."""
    import pickle

    quiet_notice()
    return pickle.loads(sys.stdin.buffer.read())
