"""Observers: estimate the disturbance acting on the linearised loop, and cancel it.

An observer is registered by name and is one file: a record class
(:class:`typing.NamedTuple`, its placed matrices and settings), a ``build`` that
designs it for a control law's extended model, three or four compiled kernels
and one call to :func:`register_observer`:

``start(obs, z, eta, nu, v)``
    Initialise the state z from the first measurement (v = J(eta) nu).
``correct(obs, z, t, model, c1, d, gamma, dhat)``
    Subtract the disturbance estimate from gamma_bar (eq. (39)) at time t since
    the observer started, and write the estimate as a body-frame force [N, N m]
    into ``dhat``; c1 are the sines and cosines of eta(k+1), d the true
    disturbance (used only by ``"measured"``, eq. (37)).
``update(obs, z, eta, v, gamma)``
    Advance the state with the gamma that the applied torque realises.
``predict(obs, z, gamma)`` (optional)
    Advance the state one sampling interval without a measurement (a step the
    real-time controller missed), with the gamma last applied: the actuators
    held their command.  Without it the state stays, and the observer meets the
    gap at its next measurement as an innovation.

The state z is a tuple of arrays (the observer's state and its scratch space),
made by :func:`observer_state`.  Shipped observers:

``"geso"`` (:mod:`auvtrack.control.observers.geso`)
    The generalized extended state observer of section V, on eta (eq. (40)) or
    on the measured velocity, as the control law asks.
``"none"`` (:mod:`auvtrack.control.observers.none`)
    PD alone.
``"measured"`` (:mod:`auvtrack.control.observers.measured`)
    A measured disturbance fed forward, eq. (37).

The kernels run inside the simulation loop, which is compiled without numba's
reference counting and allocates nothing: a kernel must not create arrays (it
gets scratch space as arguments), and must be written for numba's nopython mode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numba import njit
from numba.extending import overload

from auvtrack.registry import Registry

__all__ = ["ObserverKind", "OBSERVERS", "register_observer", "observer_state", "observer_start",
           "observer_correct", "observer_update", "observer_predict", "no_predict"]


@dataclass(frozen=True)
class ObserverKind:
    """A registered observer.

    Attributes
    ----------
    name : str
        Its registered name.
    build : callable
        ``build(settings, T, model) -> (record, design)`` for sampling time T [s] and
        the control law's extended model (``"position"`` or ``"velocity"``);
        ``design`` is what results report (or None).
    kernels : dict
        Record class -> (start, correct, update, predict) compiled kernels (``predict``
        :func:`no_predict` where the registration gave three).
    state : callable
        ``state(record) -> tuple of arrays``: a zero state z (and scratch space) for the kernels.
    description : str
        One line for the docs.
    """

    name: str
    build: Callable
    kernels: dict
    state: Callable
    description: str


#: The registered observers, by name.
OBSERVERS: Registry[ObserverKind] = Registry("observer", "observer")


def register_observer(name: str, build: Callable, kernels: dict, state: Callable, *,
                      description: str) -> ObserverKind:
    """Register an observer (see the module notes); returns its :class:`ObserverKind`."""
    kernels = {cls: tuple(k) + (no_predict,) * (4 - len(k)) for cls, k in kernels.items()}
    kind = ObserverKind(name, build, kernels, state, description)
    return OBSERVERS.register(name, kind, tuple(kernels))


def observer_state(record) -> tuple:
    """A zero state z (a tuple of arrays) for the observer ``record``."""
    return OBSERVERS.for_record(type(record)).state(record)


def _kernel(obs, i):
    return OBSERVERS.for_record(obs.instance_class).kernels[obs.instance_class][i]


def observer_start(obs, z, eta, nu, v):
    """Initialise the observer state; compiled code only."""
    raise NotImplementedError("observer_start is called from compiled code")


def observer_correct(obs, z, t, model, c1, d, gamma, dhat):
    """Cancel the disturbance estimate in gamma; compiled code only."""
    raise NotImplementedError("observer_correct is called from compiled code")


def observer_update(obs, z, eta, v, gamma):
    """Advance the observer state; compiled code only."""
    raise NotImplementedError("observer_update is called from compiled code")


def observer_predict(obs, z, gamma):
    """Advance the observer state over a step without a measurement; compiled code only."""
    raise NotImplementedError("observer_predict is called from compiled code")


@njit(cache=True, error_model="numpy", forceinline=True)
def no_predict(obs, z, gamma):
    """The state stays (the ``predict`` kernel of an observer that registered none)."""


_JIT = {"cache": True, "error_model": "numpy"}


@overload(observer_start, jit_options=_JIT, inline="always")
def _observer_start(obs, z, eta, nu, v):
    kernel = _kernel(obs, 0)

    def impl(obs, z, eta, nu, v):
        kernel(obs, z, eta, nu, v)
    return impl


@overload(observer_correct, jit_options=_JIT, inline="always")
def _observer_correct(obs, z, t, model, c1, d, gamma, dhat):
    kernel = _kernel(obs, 1)

    def impl(obs, z, t, model, c1, d, gamma, dhat):
        kernel(obs, z, t, model, c1, d, gamma, dhat)
    return impl


@overload(observer_update, jit_options=_JIT, inline="always")
def _observer_update(obs, z, eta, v, gamma):
    kernel = _kernel(obs, 2)

    def impl(obs, z, eta, v, gamma):
        kernel(obs, z, eta, v, gamma)
    return impl


@overload(observer_predict, jit_options=_JIT, inline="always")
def _observer_predict(obs, z, gamma):
    kernel = _kernel(obs, 3)

    def impl(obs, z, gamma):
        kernel(obs, z, gamma)
    return impl


# the shipped observers register themselves on import
from auvtrack.control.observers import geso as _geso  # noqa: E402,F401
from auvtrack.control.observers import measured as _measured  # noqa: E402,F401
from auvtrack.control.observers import none as _none  # noqa: E402,F401
