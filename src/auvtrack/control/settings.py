"""Controller settings: validated once, packed for the compiled loop (sections IV-V).

:func:`build_controller` checks the settings and packs them into
:class:`ControllerArrays`.  The steps themselves are put together in one place,
the compiled loop :func:`auvtrack.sim.engine.closed_loop_kernel`, which the
simulation runs for a whole mission and the real-time API
(:mod:`auvtrack.control.realtime`) for one step at a time.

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

from auvtrack.control.computed_torque import pd_gains
from auvtrack.errors import ConfigurationError
from auvtrack.control.observers.geso import GESODesign, design_geso
from auvtrack.control.laws.sampled import LAWS, sampled_gains

__all__ = ["ObserverSettings", "ControllerArrays", "build_controller"]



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
    """

    order: int = 4
    eigenvalues: object = None
    last_row: str = "integrator"
    clutch_q: float = 10.0
    clutch_eps: float = 6.0

    def design(self, T: float, model: str = "position") -> GESODesign:
        """Place this observer for sampling time T [s] on the ``"position"`` (eq. (40)) or ``"velocity"`` model.

        Raises
        ------
        ConfigurationError, ObserverDesignError
            For clutch settings or eigenvalues out of range.
        """
        if not (math.isfinite(self.clutch_q) and self.clutch_q > 0):
            raise ConfigurationError(f"clutch_q = {self.clutch_q!r}; allowed: a finite number > 0")
        if not (math.isfinite(self.clutch_eps) and self.clutch_eps >= 0):
            raise ConfigurationError(f"clutch_eps = {self.clutch_eps!r} s; allowed: a finite number >= 0")
        eig = self.eigenvalues
        if eig is None:
            eig = np.linspace(0.04, 0.09, self.order + (2 if model == "position" else 1))
        key = tuple(np.atleast_1d(np.asarray(eig, dtype=complex)).tolist())
        return _cached_design(self.order, key, float(T), self.last_row, model)


@functools.lru_cache(maxsize=64)
def _cached_design(order, eigenvalues: tuple, T: float, last_row: str, model: str) -> GESODesign:
    """Observer designs are pure functions of their settings: place each once per process."""
    return design_geso(order, list(eigenvalues), T, last_row, model)


class ControllerArrays(NamedTuple):
    """Everything the compiled control step needs, validated and packed (arrays only: fastest in numba).

    The step itself is assembled in :func:`auvtrack.sim.engine.closed_loop_kernel`.

    ``params`` holds the scalars, indexed by the ``P_*`` constants of this module.
    """

    params: np.ndarray
    K_P: np.ndarray
    K_D: np.ndarray
    A_s: np.ndarray
    B_s: np.ndarray
    L_s: np.ndarray
    tau_max: np.ndarray

    @property
    def T(self) -> float:
        """Sampling time [s]."""
        return float(self.params[P_T])

    @property
    def law(self) -> int:
        """Control law code: 0 the paper's, 1 the sampling-consistent one."""
        return int(self.params[P_LAW])

    @property
    def pred_iters(self) -> int:
        """Iterations of the one-interval torque refinement (0: none)."""
        return int(self.params[P_PRED_ITERS])

    @property
    def observer_on(self) -> bool:
        """Whether the GESO runs."""
        return bool(self.params[P_OBSERVER])


# indices into ControllerArrays.params
P_T, P_LAW, P_PRED_ITERS, P_PRED_SUB, P_OBSERVER, P_Q_INDEX, P_Q_SCALE, P_CLUTCH_Q, P_CLUTCH_EPS, P_FEEDFORWARD = range(10)


def _dof_limits(values) -> np.ndarray:
    if values is None:
        return np.full(6, np.inf)
    try:
        arr = np.broadcast_to(np.asarray(values, dtype=float), (6,)).copy()
    except ValueError:
        raise ConfigurationError(f"tau_max = {values!r}; allowed: one number or 6 numbers > 0") from None
    if np.any(np.isnan(arr)) or np.any(~(arr > 0)):
        raise ConfigurationError(f"tau_max = {np.asarray(values).tolist()}; allowed: numbers > 0 (inf for no limit)")
    return arr


def build_controller(T: float, *, law: str = "paper", pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
                     disturbance_feedforward: bool = False, tau_max=None, prediction_iterations: int | None = None,
                     prediction_substeps: int = 4) -> tuple[ControllerArrays, GESODesign | None]:
    """Validate controller settings once and pack them for the compiled step.

    Parameters
    ----------
    T : float
        Sampling time [s].
    law : {"paper", "sampled"}
        ``"paper"``: PD law (31), GESO on eta (40)-(41), compensator (30), as printed.
        ``"sampled"``: the sampling-consistent variant of :mod:`auvtrack.control.laws.sampled`.
    pd_eigenvalues
        Error-dynamics eigenvalues (:func:`~auvtrack.control.computed_torque.pd_gains`).
    observer : ObserverSettings or None
        The GESO; None for PD alone.
    disturbance_feedforward : bool
        Compensate a measured disturbance by eq. (37) (exclusive with the observer).
    tau_max : float or sequence of 6, optional
        Actuator limits [N, N m].
    prediction_iterations, prediction_substeps : int
        One-interval torque refinement (default 3 iterations for the sampled law, 0 for the paper's).

    Raises
    ------
    ConfigurationError, ControllerDesignError, ObserverDesignError
    """
    if law not in LAWS:
        raise ConfigurationError(f"law {law!r} is unknown; allowed: {sorted(LAWS)}")
    if observer is not None and disturbance_feedforward:
        raise ConfigurationError("disturbance_feedforward (eq. (37)) and an observer exclude each other; choose one")
    if prediction_iterations is None:
        prediction_iterations = 0 if law == "paper" else 3
    for name, value, low in (("prediction_iterations", prediction_iterations, 0),
                             ("prediction_substeps", prediction_substeps, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigurationError(f"{name} = {value!r}; allowed: an integer >= {low}")
    K_P, K_D = pd_gains(pd_eigenvalues, T) if law == "paper" else sampled_gains(pd_eigenvalues, T)
    design = observer.design(T, "position" if law == "paper" else "velocity") if observer is not None else None
    params = np.zeros(10)
    params[[P_T, P_LAW, P_PRED_ITERS, P_PRED_SUB, P_FEEDFORWARD]] = (
        T, LAWS[law], prediction_iterations, prediction_substeps, bool(disturbance_feedforward))
    if design is not None:
        params[[P_OBSERVER, P_Q_INDEX, P_Q_SCALE, P_CLUTCH_Q, P_CLUTCH_EPS]] = (
            1.0, design.q_index, design.q_scale, observer.clutch_q, observer.clutch_eps)
        A_s, B_s, L_s = design.A_s, design.B_s, design.L_s
    else:
        params[[P_Q_SCALE, P_CLUTCH_Q]] = (1.0, 1.0)
        A_s, B_s, L_s = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
    arrays = ControllerArrays(params, K_P, K_D, A_s, B_s, L_s, _dof_limits(tau_max))
    return arrays, design
