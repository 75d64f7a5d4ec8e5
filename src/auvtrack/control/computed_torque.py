"""Discrete computed-torque tracking controller, paper section IV, eq. (26)-(36).

The compensator (30) renders the paper's discrete model (26)-(27) a double
integrator in closed loop, eq. (29): (eta(k+2) - 2 eta(k+1) + eta(k)) / T^2 = gamma(k),
with eta(k+1) predicted from eq. (26).  The new input gamma is the discrete PD
law with feed-forward, eq. (31), whose gains follow from the eigenvalues of the
error dynamics (32)-(34) by eq. (35)-(36).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from auvtrack.errors import ConfigurationError, ControllerDesignError
from auvtrack.model.dynamics import forces_into, forces_trig_into
from auvtrack.model.integrators import WORK_ROWS, rk4_step_into
from auvtrack.model.kinematics import (
    J_inv_times_into,
    J_inv_times_trig_into,
    J_times_into,
    J_times_trig_into,
    trig,
    wrap_angle,
)

__all__ = [
    "pd_gains",
    "deadbeat_gains",
    "error_polynomial",
    "predict_eta_into",
    "predict_eta_trig_into",
    "computed_torque_trig_into",
    "pd_law_into",
    "computed_torque_into",
    "applied_gamma_into",
    "refine_torque_into",
    "compensator_into",
    "torque_into",
    "law_compensator",
    "law_refined_torque",
    "TORQUE_WORK_ROWS",
    "law_compensator_applied",
    "law_refined_applied",
    "check_prediction",
]

#: Rows of the (rows, 6) scratch array :func:`torque_into` needs.
TORQUE_WORK_ROWS = 3 + WORK_ROWS + 5


def _pair(value, dof: int) -> tuple[complex, complex]:
    try:
        pair = tuple(complex(x) for x in (value if isinstance(value, Sequence) and not isinstance(value, str) else (value, value)))
    except (TypeError, ValueError):
        raise ControllerDesignError(f"PD eigenvalues of DOF {dof}: {value!r} is not a number or a pair of numbers",
                                    field="eigenvalues") from None
    if len(pair) != 2:
        raise ControllerDesignError(f"PD eigenvalues of DOF {dof}: expected a pair (lambda1, lambda2), got {len(pair)} values {value!r}",
                                    field="eigenvalues")
    l1, l2 = pair
    if not all(math.isfinite(x.real) and math.isfinite(x.imag) for x in pair):
        raise ControllerDesignError(f"PD eigenvalues of DOF {dof}: {value!r} must be finite", field="eigenvalues")
    real_pair = l1.imag == 0 and l2.imag == 0
    conjugate = abs(l1 - l2.conjugate()) <= 1e-12 * max(1.0, abs(l1))
    if not (real_pair or conjugate):
        raise ControllerDesignError(
            f"PD eigenvalues of DOF {dof}: {value!r} must be two real numbers or a complex-conjugate pair",
            field="eigenvalues")
    for x in pair:
        if abs(x) >= 1.0:
            raise ControllerDesignError(
                f"PD eigenvalue {x:g} of DOF {dof} lies on or outside the unit circle (|lambda| = {abs(x):g}); "
                "allowed: |lambda| < 1 for asymptotically stable error dynamics, eq. (34)", field="eigenvalues")
    return l1, l2


def pd_gains(eigenvalues, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal PD gains (K_P, K_D) from the error-dynamics eigenvalues, eq. (35)-(36).

    Parameters
    ----------
    eigenvalues : float, pair, or sequence of 6 of those
        The zeros lambda1, lambda2 of polynomial (34) per degree of freedom: one
        number (a double eigenvalue for all six DOF), one pair for all six, or
        six numbers/pairs.  Real, or a complex-conjugate pair, inside the unit circle.
    T : float
        Sampling time [s].

    Returns
    -------
    K_P, K_D : ndarray, shape (6,)
        K_D = (2 - l1 - l2) / T  [1/s],  K_P = (l1 l2 - l1 - l2 + 1) / T^2  [1/s^2].

    Raises
    ------
    ControllerDesignError
        For eigenvalues on or outside the unit circle, or a pair that is neither
        real nor complex-conjugate.

    Examples
    --------
    >>> K_P, K_D = pd_gains(0.95, 0.1)   # the paper: K_D = 1, K_P = 0.25
    >>> float(K_D[0]), round(float(K_P[0]), 12)
    (1.0, 0.25)
    """
    if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 0):
        raise ControllerDesignError(f"sampling time T = {T!r}; allowed: a finite number > 0", field="T")
    if isinstance(eigenvalues, (int, float, complex)) or (
        isinstance(eigenvalues, Sequence) and len(eigenvalues) == 2
        and all(isinstance(x, (int, float, complex)) for x in eigenvalues)
    ):
        per_dof = [eigenvalues] * 6
    else:
        per_dof = list(eigenvalues)
        if len(per_dof) != 6:
            raise ControllerDesignError(f"PD eigenvalues: expected one value, one pair or 6 per-DOF entries, got {len(per_dof)}",
                                        field="eigenvalues")
    K_P = np.empty(6)
    K_D = np.empty(6)
    for i, value in enumerate(per_dof):
        l1, l2 = _pair(value, i + 1)
        K_D[i] = ((2.0 - l1 - l2) / T).real                       # eq. (35)
        K_P[i] = ((l1 * l2 - l1 - l2 + 1.0) / T**2).real          # eq. (36)
    return K_P, K_D


def deadbeat_gains(T: float) -> tuple[np.ndarray, np.ndarray]:
    """The deadbeat choice lambda1 = lambda2 = 0: K_D = 2/T, K_P = 1/T^2 (section IV)."""
    return pd_gains(0.0, T)


def error_polynomial(K_P: float, K_D: float, T: float) -> np.ndarray:
    """Coefficients of polynomial (34): lambda^2 + (T K_D - 2) lambda + (1 + T^2 K_P - T K_D)."""
    return np.array([1.0, T * K_D - 2.0, 1.0 + T**2 * K_P - T * K_D])


@njit(cache=True, error_model="numpy", forceinline=True)
def predict_eta_into(T, eta, nu, out):
    """eta(k+1) = eta(k) + T J(eta(k)) nu(k), eq. (26), as the controller predicts it."""
    predict_eta_trig_into(T, trig(eta), eta, nu, out)


@njit(cache=True, error_model="numpy", forceinline=True)
def predict_eta_trig_into(T, c, eta, nu, out):
    """Eq. (26) with the trigonometric values c of eta given (:func:`~auvtrack.model.kinematics.trig`)."""
    J_times_trig_into(c, nu, out)
    for i in range(6):
        out[i] = eta[i] + T * out[i]


@njit(cache=True, error_model="numpy", forceinline=True)
def pd_law_into(T, K_P, K_D, eta, eta1, eta_d0, eta_d1, eta_d2, out):
    """The PD law with feed-forward, eq. (31), angle errors wrapped to (-pi, pi].

    gamma_bar(k) = (eta_d(k+2) - 2 eta_d(k+1) + eta_d(k)) / T^2 - K_P (eta(k) - eta_d(k))
                   - K_D / T (eta(k+1) - eta(k) - eta_d(k+1) + eta_d(k))
    """
    inv_T = 1.0 / T
    inv_T2 = inv_T * inv_T
    for i in range(6):
        e = eta[i] - eta_d0[i]
        if i >= 3:
            e = wrap_angle(e)
        de = (eta1[i] - eta[i]) - (eta_d1[i] - eta_d0[i])
        out[i] = (eta_d2[i] - 2.0 * eta_d1[i] + eta_d0[i]) * inv_T2 - K_P[i] * e - K_D[i] * inv_T * de


@njit(cache=True, error_model="numpy", forceinline=True)
def computed_torque_into(model, T, eta, nu, eta1, gamma, nu_c, tau_out, work):
    """:func:`computed_torque_trig_into` with the trigonometric values of eta and eta(k+1) computed here."""
    computed_torque_trig_into(model, T, trig(eta), trig(eta1), eta, nu, eta1, gamma, nu_c, tau_out, work)


@njit(cache=True, error_model="numpy", forceinline=True)
def computed_torque_trig_into(model, T, c0, c1, eta, nu, eta1, gamma, nu_c, tau_out, work):
    """The compensator, eq. (30).

    tau(k) = g(eta(k)) + (C(nu(k)) + D(nu(k)) - M / T) nu(k)
             + M J^-1(eta(k+1)) (gamma(k) + J(eta(k)) nu(k) / T)

    ``eta1`` is eta(k+1) from eq. (26); c0, c1 the trigonometric values of eta and
    eta1 (:func:`~auvtrack.model.kinematics.trig`); ``nu_c`` a current estimate in the body
    frame (zero in the paper); ``work`` two scratch 6-vectors (or more; a (2, 6) array also works).
    """
    a = work[0]
    b = work[1]
    inv_T = 1.0 / T
    for i in range(6):
        # J(eta(k)) nu(k) / T = (eta(k+1) - eta(k)) / T^2 by eq. (26): no second evaluation of J
        a[i] = gamma[i] + (eta1[i] - eta[i]) * inv_T * inv_T
    J_inv_times_trig_into(c1, a, b)
    for j in range(6):
        b[j] -= nu[j] * inv_T
    forces_trig_into(model, c0, nu, nu_c, tau_out)
    M = model.M
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += M[i, j] * b[j]
        tau_out[i] += s


@njit(cache=True, error_model="numpy")
def applied_gamma_into(model, T, eta, nu, eta1, tau, nu_c, gamma_out, work):
    """Invert eq. (30): the gamma that a given (e.g. saturated) tau realises.

    gamma = J(eta(k+1)) M^-1 (tau - g - (C + D) nu + M nu / T) - J(eta(k)) nu / T.
    Feeding this to the observer keeps its states from winding up under saturation.
    """
    f = work[0]
    a = work[1]
    forces_into(model, eta, nu, nu_c, f)
    Mi = model.M_inv
    for i in range(6):
        f[i] = tau[i] - f[i]
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += Mi[i, j] * f[j]
        a[i] = s + nu[i] / T
    J_times_into(eta1, a, gamma_out)
    J_times_into(eta, nu, f)
    for i in range(6):
        gamma_out[i] -= f[i] / T


@njit(cache=True, error_model="numpy", forceinline=False)   # a call: one interval of RK4 is microseconds
def refine_torque_into(model, T, substeps, iterations, eta, nu, gamma, tau, work):
    """Refine the torque of eq. (30) with a model that is right over one sampling interval.

    Eq. (30) inverts the forward-Euler model, which is poor for modes that are fast
    next to T (roll of a slender vehicle).  Target: the earth-frame velocity
    v(k+1) = J(eta) nu + T gamma.  Each iteration integrates the controller's
    continuous model (1) over T with tau held (RK4, ``substeps``), and corrects
    tau += M J^-1(eta_p) (v_target - J(eta_p) nu_p) / T, a fixed-point iteration
    whose contraction factor is the relative error of the Euler input gain
    (about 0.1 for the roll of the paper's vehicle at T = 0.1 s).
    ``work`` holds WORK_ROWS + 5 scratch 6-vectors.
    """
    eta_p = work[WORK_ROWS]
    nu_p = work[WORK_ROWS + 1]
    target = work[WORK_ROWS + 2]
    r = work[WORK_ROWS + 3]
    dnu = work[WORK_ROWS + 4]
    J_times_into(eta, nu, target)
    for i in range(6):
        target[i] += T * gamma[i]
    M = model.M
    for _ in range(iterations):
        for i in range(6):
            r[i] = 0.0
        rk4_step_into(model, T, substeps, trig(eta), eta, nu, tau, r, eta_p, nu_p, work)
        J_times_into(eta_p, nu_p, r)
        for i in range(6):
            r[i] = target[i] - r[i]
        J_inv_times_into(eta_p, r, dnu)
        for i in range(6):
            s = 0.0
            for j in range(6):
                s += M[i, j] * dnu[j]
            tau[i] += s / T


@njit(cache=True, error_model="numpy", forceinline=True)
def compensator_into(model, T, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau(k) for gamma(k) by eq. (30), with no current in the controller's model (the paper).

    ``work`` holds at least 3 scratch 6-vectors (rows).
    """
    zero = work[2]
    for i in range(6):
        zero[i] = 0.0
    computed_torque_trig_into(model, T, c0, c1, eta, nu, eta1, gamma, zero, tau, work)


@njit(cache=True, error_model="numpy", forceinline=True)
def torque_into(model, T, iterations, substeps, c0, c1, eta, nu, eta1, gamma, tau, work):
    """tau(k) for gamma(k): eq. (30), then ``iterations`` one-interval refinements (:func:`refine_torque_into`).

    ``work`` has :data:`TORQUE_WORK_ROWS` rows of 6.
    """
    compensator_into(model, T, c0, c1, eta, nu, eta1, gamma, tau, work)
    refine_torque_into(model, T, substeps, iterations, eta, nu, gamma, tau, work[3:])


@njit(cache=True, error_model="numpy", forceinline=True)
def law_compensator(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """The ``torque`` kernel of a law whose torque is eq. (30) as printed (a record with ``T``)."""
    compensator_into(model, law.T, c0, c1, eta, nu, eta1, gamma, tau, work)


@njit(cache=True, error_model="numpy", forceinline=True)
def law_refined_torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    """The ``torque`` kernel of a law refining eq. (30) over one interval.

    The record has ``T``, ``prediction_iterations`` and ``prediction_substeps``.
    """
    torque_into(model, law.T, law.prediction_iterations, law.prediction_substeps, c0, c1, eta, nu, eta1, gamma, tau,
                work)


@njit(cache=True, error_model="numpy", forceinline=True)
def law_compensator_applied(law, model, eta, nu, eta1, tau, gamma_out, work):
    """The gamma a given tau realises for a law whose torque is eq. (30): eq. (30) inverted (:func:`applied_gamma_into`)."""
    zero = work[2]
    for i in range(6):
        zero[i] = 0.0
    applied_gamma_into(model, law.T, eta, nu, eta1, tau, zero, gamma_out, work)


@njit(cache=True, error_model="numpy", forceinline=True)
def law_refined_applied(law, model, eta, nu, eta1, tau, gamma_out, work):
    """The gamma a given tau realises for a law refining eq. (30) over one interval: its own model's.

    gamma = (J(eta_p) nu_p - J(eta) nu) / T with (eta_p, nu_p) the controller's
    continuous model (1) integrated over T with tau held (RK4, the law's sub-steps),
    the model that :func:`refine_torque_into` inverts.  Eq. (30) inverted instead
    would credit a saturated tau with the Euler model's input gain, off by the
    damping over one interval (15 % in heave for the BlueROV2 at T = 0.05 s), and an
    observer fed with it winds up against its own error.
    """
    w = work[3:]
    eta_p, nu_p, a, b = w[WORK_ROWS], w[WORK_ROWS + 1], w[WORK_ROWS + 2], w[WORK_ROWS + 3]
    for i in range(6):
        b[i] = 0.0
    rk4_step_into(model, law.T, law.prediction_substeps, trig(eta), eta, nu, tau, b, eta_p, nu_p, w)
    J_times_into(eta_p, nu_p, a)
    J_times_into(eta, nu, b)
    for i in range(6):
        gamma_out[i] = (a[i] - b[i]) / law.T


def check_prediction(iterations, substeps) -> tuple[int, int]:
    """Validate the settings of the one-interval torque refinement.

    Raises
    ------
    ConfigurationError
        Unless ``iterations`` is an integer >= 0 and ``substeps`` an integer >= 1.
    """
    for name, value, low in (("prediction_iterations", iterations, 0), ("prediction_substeps", substeps, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigurationError(f"{name} = {value!r}; allowed: an integer >= {low}", field=name)
    return int(iterations), int(substeps)
