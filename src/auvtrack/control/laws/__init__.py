"""Control laws: the new input gamma of the linearised loop and the torque that realises it.

The compensator (30) renders the loop a double integrator per degree of
freedom; a control law chooses the new input gamma (an earth-frame
acceleration) from the measurement and the reference, and the torque tau that
realises it.  Laws are registered by name, like the methods of
:func:`scipy.integrate.solve_ivp`:

``"paper"`` (:mod:`auvtrack.control.laws.paper`)
    The PD law with feed-forward, eq. (31), on the paper's Euler model; its GESO
    runs on eta (eq. (40)).
``"sampled"`` (:mod:`auvtrack.control.laws.sampled`)
    The sampling-consistent law for continuous plants; its GESO runs on the
    measured velocity.

and the baselines a user would fly instead, for comparison (``auvtrack benchmark``):

``"pid"`` (:mod:`auvtrack.control.laws.pid`)
    Fossen's nonlinear MIMO PID with gravity compensation.
``"cascaded-pid"`` (:mod:`auvtrack.control.laws.cascaded`)
    A position -> velocity PID cascade behind a jerk-limited set-point, as ArduSub flies.
``"ismc"`` (:mod:`auvtrack.control.laws.ismc`)
    Integral sliding-mode control with a boundary layer on the model's equivalent control.
``"adrc"`` (:mod:`auvtrack.control.laws.adrc`)
    Linear ADRC per DOF, its extended state observer in the discrete current form.

A law's own settings (gains, limits) are keyword arguments of its ``build``
(:func:`law_settings`), given in a scenario's ``[controller.law_settings]``.

A law is one file: a record class (:class:`typing.NamedTuple`) with its gains,
a ``build(T, pd_eigenvalues, **options)`` that designs them, two compiled
kernels per record class and one call to :func:`register_law`:

``gamma(law, eta, v, eta1, ref_eta, ref_rate, out)``
    gamma_bar(k) from the measured eta(k), v(k) = J(eta) nu(k), the predicted
    eta(k+1) of eq. (26) and the reference rows k, k+1, k+2 (``ref_eta``,
    ``ref_rate``: (3, 6) each).
``torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work)``
    The torque for the (disturbance-corrected) gamma; c0, c1 the sines and
    cosines of eta and eta1.
``applied(law, model, eta, nu, eta1, tau, gamma, work)`` (optional third kernel)
    The gamma that a tau the actuators changed (limited, allocated) realises, on
    the law's own model: what the observer is fed.  Default (also for None): eq. (30)
    inverted, or the one-interval model for the refined torque
    (:func:`~auvtrack.control.computed_torque.law_refined_applied`).
``start(law, eta, nu)`` (optional fourth kernel)
    Reset the law's own state (integrators, set-point shaper, extended state
    observer) from the first measurement.  Default: nothing.
``update(law, model, eta, nu, tau)`` (optional fifth kernel)
    Advance the law's own state with the tau the actuators realised this step (after
    limits and allocation: a law's integrators and observers never integrate torque
    that was not applied).  Default: nothing.

A law with a state keeps it in an array field of its record (a record is built per
controller, and ``start`` resets it when a run begins).  The paper's laws have none,
so their start and update compile to no code.

The compiled step calls :func:`law_gamma` and :func:`law_torque`, which numba
resolves from the record's class at compile time.

The kernels run inside the simulation loop, which is compiled without numba's
reference counting and allocates nothing: a kernel must not create arrays (it
gets scratch space as arguments), and must be written for numba's nopython mode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numba.extending import overload

from auvtrack.registry import Registry

__all__ = ["ControlLaw", "LAWS", "register_law", "law_gamma", "law_torque", "law_applied", "law_start", "law_update",
           "law_settings"]


@dataclass(frozen=True)
class ControlLaw:
    """A registered control law.

    Attributes
    ----------
    name : str
        The name a scenario's ``[controller] law`` and ``--law`` use.
    kernels : dict
        Record class (:class:`typing.NamedTuple`) -> (gamma, torque[, applied[, start[,
        update]]]) compiled kernels (see the module notes; None for a default).  A law may have several records, e.g.
        with and without a refinement, so that each compiles only what it runs.
    build : callable
        ``build(T, pd_eigenvalues, **options) -> record``; raises
        :class:`~auvtrack.errors.AuvtrackError` for settings it cannot design.
    observer_model : str
        The extended model its observer runs on: ``"position"`` (eta, eq. (40))
        or ``"velocity"`` (v = J(eta) nu).
    description : str
        One line for ``--help`` and the docs.
    """

    name: str
    kernels: dict
    build: Callable
    observer_model: str
    description: str


#: The registered control laws, by name.
LAWS: Registry[ControlLaw] = Registry("control law", "law")


def register_law(name: str, kernels: dict, build: Callable, *, observer_model: str,
                 description: str) -> ControlLaw:
    """Register a control law: ``kernels`` maps each record class to its (gamma, torque) kernels.

    Returns its :class:`ControlLaw`.
    """
    if observer_model not in ("position", "velocity"):
        raise ValueError(f"observer_model = {observer_model!r}; allowed: 'position', 'velocity'")
    law = ControlLaw(name, dict(kernels), build, observer_model, description)
    return LAWS.register(name, law, tuple(kernels))


def law_gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """gamma_bar(k) of the law ``law`` (a registered record); compiled code only."""
    raise NotImplementedError("law_gamma is called from compiled code")


def law_torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau(k) of the law ``law`` for gamma(k); compiled code only."""
    raise NotImplementedError("law_torque is called from compiled code")


def law_applied(law, model, eta, nu, eta1, tau, gamma, work):
    """The gamma that tau realises on the law's own model; compiled code only."""
    raise NotImplementedError("law_applied is called from compiled code")


def law_start(law, eta, nu):
    """Reset the law's own state from the first measurement; compiled code only."""
    raise NotImplementedError("law_start is called from compiled code")


def law_update(law, model, eta, nu, tau):
    """Advance the law's own state with the applied tau; compiled code only."""
    raise NotImplementedError("law_update is called from compiled code")


def law_settings(name: str) -> list[str]:
    """The settings the law ``name`` takes beyond T, its eigenvalues and the torque refinement (its build's keywords)."""
    import inspect

    params = inspect.signature(LAWS.get(name).build).parameters
    return [k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY
            and k not in ("prediction_iterations", "prediction_substeps")]


_JIT = {"cache": True, "error_model": "numpy"}


@overload(law_gamma, jit_options=_JIT, inline="always")
def _law_gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    kernel = LAWS.for_record(law.instance_class).kernels[law.instance_class][0]

    def impl(law, eta, v, eta1, ref_eta, ref_rate, out):
        kernel(law, eta, v, eta1, ref_eta, ref_rate, out)
    return impl


@overload(law_torque, jit_options=_JIT, inline="always")
def _law_torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    kernel = LAWS.for_record(law.instance_class).kernels[law.instance_class][1]

    def impl(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
        kernel(law, model, c0, c1, eta, nu, eta1, gamma, tau, work)
    return impl


@overload(law_applied, jit_options=_JIT, inline="always")
def _law_applied(law, model, eta, nu, eta1, tau, gamma, work):
    from auvtrack.control.computed_torque import law_compensator_applied, law_refined_applied, law_refined_torque

    kernels = LAWS.for_record(law.instance_class).kernels[law.instance_class]
    if len(kernels) > 2 and kernels[2] is not None:
        kernel = kernels[2]
    else:
        kernel = law_refined_applied if kernels[1] is law_refined_torque else law_compensator_applied

    def impl(law, model, eta, nu, eta1, tau, gamma, work):
        kernel(law, model, eta, nu, eta1, tau, gamma, work)
    return impl


def _optional(law, i):
    kernels = LAWS.for_record(law.instance_class).kernels[law.instance_class]
    return kernels[i] if len(kernels) > i else None


@overload(law_start, jit_options=_JIT, inline="always")
def _law_start(law, eta, nu):
    kernel = _optional(law, 3)
    if kernel is None:
        def nothing(law, eta, nu):
            pass
        return nothing

    def impl(law, eta, nu):
        kernel(law, eta, nu)
    return impl


@overload(law_update, jit_options=_JIT, inline="always")
def _law_update(law, model, eta, nu, tau):
    kernel = _optional(law, 4)
    if kernel is None:
        def nothing(law, model, eta, nu, tau):
            pass
        return nothing

    def impl(law, model, eta, nu, tau):
        kernel(law, model, eta, nu, tau)
    return impl


# the shipped laws register themselves on import
from auvtrack.control.laws import paper as _paper  # noqa: E402,F401,I001
from auvtrack.control.laws import sampled as _sampled  # noqa: E402,F401
from auvtrack.control.laws import pid as _pid  # noqa: E402,F401
from auvtrack.control.laws import cascaded as _cascaded  # noqa: E402,F401
from auvtrack.control.laws import ismc as _ismc  # noqa: E402,F401
from auvtrack.control.laws import adrc as _adrc  # noqa: E402,F401
