"""Compiling a study's closed-loop kernels ahead, in a second process, on a first run.

A study that flies several controller variants (the paper's: the PD law alone and
the PD law with the GESO) needs one compiled closed loop per variant (the loop is
specialised per law, observer and plant, :mod:`auvtrack.sim.engine`), each a few seconds
of compilation on a 2-core machine (more on an empty cache, with the parts they share).
:class:`CompileAhead` hands the last variant that is not compiled yet to a helper process
as soon as the study knows its settings; the study's own process goes on planning its
reference (the planner's kernels compile meanwhile) and compiles the other variants;
before the first run it waits for the helper, whose machine code it then loads from the
shared cache.  With the variants compiled already (in numba's cache) or a single
processor nothing is started and nothing changes.

The helper flies each variant for two steps on a reference at rest: the kernel's
argument types, not its numbers, decide the compiled code.  Should the helper fail, the
study compiles that variant itself, as without it; results never depend on the helper.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from auvtrack.compiled import helper_input, start_helper

__all__ = ["CompileAhead", "compile_variant", "Unit"]


@dataclass(frozen=True)
class Unit:
    """One combination of parts to compile ahead (:func:`auvtrack.studies.precompile.compile_ahead`).

    ``function(*args)`` flies the combination briefly (a few steps, a warm-up step) in the
    process that runs it, which compiles what it needs into numba's cache (or loads it);
    ``label`` names it for the user.  The function is a module-level one of the layer that
    knows the combination (a scenario's run, the served vehicle, a suite's controller), so
    that a unit crosses to another process by name.
    """

    label: str
    function: Callable
    args: tuple = ()


@dataclass(frozen=True)
class _RestReference:
    """Three samples at rest at the origin, sampled at T: enough to fly two steps."""

    T: float
    t: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    eta_ddot: np.ndarray


def _rest_reference(T: float) -> _RestReference:
    zeros = np.zeros((3, 6))
    return _RestReference(float(T), np.arange(3) * float(T), zeros, zeros.copy(), zeros.copy())


def compile_variant(T: float, vehicle, kwargs: dict) -> None:
    """Compile (or load from the cache) the closed loop that ``simulate(..., vehicle, **kwargs)`` at period T runs."""
    from auvtrack.sim.engine import simulate

    simulate(_rest_reference(T), vehicle, **{**kwargs, "tail": 0.0, "progress": False})


def _variant_key(T: float, kwargs: dict) -> tuple:
    """What selects the compiled loop: the plant and the numba type of the packed controller."""
    from auvtrack.control.settings import build_controller, default_law

    plant = kwargs.get("plant", "euler")
    law = kwargs.get("law") or default_law(plant)
    ctrl, _ = build_controller(T, law=law, pd_eigenvalues=kwargs.get("pd_eigenvalues", 0.95),
                               observer=kwargs.get("observer"),
                               disturbance_feedforward=kwargs.get("disturbance_feedforward", False),
                               prediction_iterations=kwargs.get("prediction_iterations"),
                               prediction_substeps=kwargs.get("prediction_substeps", 4),
                               law_settings=kwargs.get("law_settings"))
    return plant, str(numba.typeof(ctrl))


def _compiled(T: float, vehicle, kwargs: dict) -> bool:
    """Whether the closed loop of this variant is compiled already (in this process or numba's cache)."""
    from auvtrack.sim.engine import loop_is_compiled

    return loop_is_compiled(_rest_reference(T), vehicle, **{**kwargs, "tail": 0.0})


class CompileAhead:
    """Compile the last of a study's loop variants in a helper process while the study plans.

    Parameters
    ----------
    jobs : list of (T, vehicle, kwargs)
        The runs of the study, as :func:`~auvtrack.sim.engine.simulate` will get them
        (without their references).

    Notes
    -----
    Start it before the study plans its references; call :meth:`finish` after, before
    the first run (or use it as a context manager around the planning).  ``started``
    says whether a helper was started.
    """

    def __init__(self, jobs) -> None:
        self._rest: list = []
        self._proc: subprocess.Popen | None = None
        variants: dict = {}
        for T, vehicle, kwargs in jobs:
            try:
                key = _variant_key(T, kwargs)
                if key in variants or _compiled(T, vehicle, kwargs):
                    continue
            except Exception:   # an invalid run: simulate() will say what is wrong, in its place
                continue
            variants[key] = (T, vehicle, kwargs)
        if not variants or (os.cpu_count() or 1) < 2:
            return
        *self._rest, last = variants.values()      # the helper takes the last, the study compiles the others
        self._proc = start_helper("auvtrack.sim.ahead:_helper", last)
        if self._proc is None:   # no helper: the runs compile here, as without it
            self._rest = []

    @property
    def started(self) -> bool:
        return self._proc is not None

    def finish(self) -> None:
        """Compile the other variants here, then wait for the helper (its code is in the cache after)."""
        rest, self._rest = self._rest, []
        if self._proc is None:
            return
        for T, vehicle, kwargs in rest:
            compile_variant(T, vehicle, kwargs)
        self._proc.wait()
        self._proc = None

    def __enter__(self) -> CompileAhead:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is None:
            self.finish()
        elif self._proc is not None:
            self._proc.kill()
            self._proc.wait()
            self._proc = None


def _helper() -> None:
    """The helper process: compile the variant read (pickled) from standard input."""
    T, vehicle, kwargs = helper_input()
    compile_variant(T, vehicle, kwargs)
