"""Controller settings: validated once, packed for the compiled control step (sections IV-V).

:func:`build_controller` checks the settings and packs them into a
:class:`Controller` record: the registered control law's record, the
registered observer's record and the torque limits.  The steps themselves are
put together in one place, :func:`auvtrack.control.step.control_step`, which the
simulation calls once per sample and the real-time API
(:mod:`auvtrack.control.realtime`) once per call.

The default law for a plant is decided here, once (:func:`default_law`): the
paper's law on the paper's discrete plant, the sampling-consistent law on any
continuous plant (and on a real vehicle).

Per step k:

1. eta(k+1) predicted from eq. (26);
2. gamma_bar(k) from the PD law with feed-forward, eq. (31) (law ``"paper"``) or
   the sampling-consistent law of :mod:`auvtrack.control.laws.sampled` (law ``"sampled"``);
3. gamma(k) = gamma_bar(k) - s(t) q1_hat(k) with the GESO (eq. (39), NOTES.md
   scaling), or gamma_bar(k) - J(eta(k+1)) M^-1 d(k) for a measurable
   disturbance (eq. (37));
4. tau(k) from the compensator, eq. (30) (refined over one interval for the
   sampled law), then limited to |tau_i| <= tau_max_i;
5. the observer, eq. (41), is updated with the gamma that the applied tau
   realises (anti-windup: its states never integrate torque that was not applied).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from auvtrack.control.actuators import DirectDrive
from auvtrack.control.laws import LAWS
from auvtrack.control.laws import law_settings as _law_settings
from auvtrack.control.observers import OBSERVERS
from auvtrack.control.observers.geso import GESODesign, design_geso
from auvtrack.errors import ConfigurationError

__all__ = ["ObserverSettings", "Controller", "build_controller", "build_law", "default_law", "ONBOARD_LAW"]

#: The law of a controller on a real vehicle (continuous by nature), and of every continuous plant.
ONBOARD_LAW = "sampled"
#: The law of the paper's own discrete plant.
DISCRETE_LAW = "paper"


def default_law(plant: str | None) -> str:
    """The control law used when none is asked for, decided once for every caller.

    ``"paper"`` on a plant that is the paper's discrete model (``"euler"``),
    ``"sampled"`` on every continuous plant, and on board (``plant=None``): the
    paper's design diverges within seconds on a continuous vehicle with its
    observer eigenvalues (docs/continuous-plant.md).
    """
    if plant is None:
        return ONBOARD_LAW
    from auvtrack.plants import PLANTS

    return ONBOARD_LAW if PLANTS.get(plant).continuous else DISCRETE_LAW



@dataclass(frozen=True)
class ObserverSettings:
    """The GESO of section V.

    Parameters
    ----------
    order : int
        m >= 1 (the paper: 4).
    eigenvalues : float, sequence or None
        Eigenvalues of the observer error dynamics A_e - L C_e: one value or one
        per observer state.  None: the paper's choice, real with |lambda| < 0.1,
        spread evenly over [0.04, 0.09] (m + 2 states on eta, m + 1 on the velocity).
    last_row : {"integrator", "paper"}
        Last block row of A_e (see :mod:`auvtrack.control.observers.geso`).
    clutch_q, clutch_eps : float
        The clutch s(t) = sin^q(pi t / 2 eps) against peaking (the paper: 10, 6 s).
    kind : str
        The registered observer (:data:`auvtrack.control.observers.OBSERVERS`) these settings
        build: ``"geso"`` (the default, section V); another registered observer gets the
        settings in its ``build`` and may use what it needs of them.
    """

    order: int = 4
    eigenvalues: object = None
    last_row: str = "integrator"
    clutch_q: float = 10.0
    clutch_eps: float = 6.0
    kind: str = "geso"

    def design(self, T: float, model: str = "position") -> GESODesign:
        """Place this observer for sampling time T [s] on the ``"position"`` (eq. (40)) or ``"velocity"`` model.

        Raises
        ------
        ConfigurationError, ObserverDesignError
            For clutch settings or eigenvalues out of range.
        """
        if not (math.isfinite(self.clutch_q) and self.clutch_q > 0):
            raise ConfigurationError(f"clutch_q = {self.clutch_q!r}; allowed: a finite number > 0", field="clutch_q")
        if not (math.isfinite(self.clutch_eps) and self.clutch_eps >= 0):
            raise ConfigurationError(f"clutch_eps = {self.clutch_eps!r} s; allowed: a finite number >= 0", field="clutch_eps")
        eig = self.eigenvalues
        if eig is None:
            eig = np.linspace(0.04, 0.09, self.order + (2 if model == "position" else 1))
        key = tuple(np.atleast_1d(np.asarray(eig, dtype=complex)).tolist())
        return _cached_design(self.order, key, float(T), self.last_row, model)


@functools.lru_cache(maxsize=64)
def _cached_design(order, eigenvalues: tuple, T: float, last_row: str, model: str) -> GESODesign:
    """Observer designs are pure functions of their settings: place each once per process."""
    return design_geso(order, list(eigenvalues), T, last_row, model)


class Controller(NamedTuple):
    """Everything the compiled control step needs, validated and packed.

    ``law`` and ``observer`` are records of a registered control law and observer
    (:mod:`auvtrack.control.laws`, :mod:`auvtrack.control.observers`); numba
    compiles the step once per pair of record classes.  ``tau_max`` [N, N m] are
    the actuator limits (inf: none); ``actuators`` the record of
    :mod:`auvtrack.control.actuators` (the thrusters, for a vehicle that has them).
    """

    law: tuple
    observer: tuple
    tau_max: np.ndarray
    actuators: tuple = DirectDrive()

    @property
    def T(self) -> float:
        """Sampling time [s]."""
        return float(self.law.T)


def _dof_limits(values) -> np.ndarray:
    if values is None:
        return np.full(6, np.inf)
    try:
        arr = np.broadcast_to(np.asarray(values, dtype=float), (6,)).copy()
    except (TypeError, ValueError):
        raise ConfigurationError(f"tau_max = {values!r}; allowed: one number or 6 numbers > 0", field="tau_max") from None
    if np.any(np.isnan(arr)) or np.any(~(arr > 0)):
        raise ConfigurationError(f"tau_max = {np.asarray(values).tolist()}; allowed: numbers > 0 (inf for no limit)", field="tau_max")
    return arr


def build_law(law: str, T: float, pd_eigenvalues=0.95, law_settings: dict | None = None,
              prediction_iterations: int | None = None, prediction_substeps: int = 4):
    """The record of the registered law ``law`` with its own settings (see :func:`build_controller`).

    Raises
    ------
    ConfigurationError
        For a setting the law does not take (``field`` ``law_settings.<key>``), or a value it refuses.
    """
    kind = LAWS.get(law)
    settings = dict(law_settings or {})
    allowed = _law_settings(law)
    for key in settings:
        if key not in allowed:
            raise ConfigurationError(f"law {law!r} has no setting {key!r}; it takes "
                                     f"{', '.join(allowed) if allowed else 'none'}", field=f"law_settings.{key}")
    return kind.build(T, pd_eigenvalues, prediction_iterations=prediction_iterations,
                      prediction_substeps=prediction_substeps, **settings)


def build_controller(T: float, *, law: str = "paper", pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
                     disturbance_feedforward: bool = False, tau_max=None, prediction_iterations: int | None = None,
                     prediction_substeps: int = 4, actuators=None,
                     law_settings: dict | None = None) -> tuple[Controller, GESODesign | None]:
    """Validate controller settings once and pack them for the compiled step.

    Parameters
    ----------
    T : float
        Sampling time [s].
    law : str
        A registered control law (:data:`auvtrack.control.laws.LAWS`):
        ``"paper"``: PD law (31), GESO on eta (40)-(41), compensator (30), as printed;
        ``"sampled"``: the sampling-consistent variant of :mod:`auvtrack.control.laws.sampled`.
        See :func:`default_law` for the choice by plant.
    pd_eigenvalues
        Error-dynamics eigenvalues (:func:`~auvtrack.control.computed_torque.pd_gains`).
    observer : ObserverSettings or None
        The observer (the GESO unless its ``kind`` names another registered one); None for PD alone.
    disturbance_feedforward : bool
        Compensate a measured disturbance by eq. (37) (exclusive with the observer).
    tau_max : float or sequence of 6, optional
        Actuator limits [N, N m].
    prediction_iterations, prediction_substeps : int
        One-interval torque refinement (default 3 iterations for the sampled law, 0 for the paper's).
    actuators : ThrusterDrive, optional
        The vehicle's thrusters as the controller knows them
        (:func:`~auvtrack.control.actuators.build_thruster_drive`); None: the generalized force directly.
    law_settings : dict, optional
        The law's own settings (:func:`~auvtrack.control.laws.law_settings` names them).

    Returns
    -------
    Controller, GESODesign or None
        The packed controller and the placed observer (None without one).

    Raises
    ------
    ConfigurationError, ControllerDesignError, ObserverDesignError
    """
    kind = LAWS.get(law)
    if observer is not None and disturbance_feedforward:
        raise ConfigurationError("disturbance_feedforward (eq. (37)) and an observer exclude each other; choose one",
                                 field="disturbance_feedforward")
    law_record = build_law(law, T, pd_eigenvalues, law_settings, prediction_iterations, prediction_substeps)
    name = observer.kind if observer is not None else ("measured" if disturbance_feedforward else "none")
    obs_record, design = OBSERVERS.get(name).build(observer, float(T), kind.observer_model)
    return Controller(law_record, obs_record, _dof_limits(tau_max),
                      DirectDrive() if actuators is None else actuators), design
