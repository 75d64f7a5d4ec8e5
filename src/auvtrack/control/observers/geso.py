"""Generalized extended state observer (GESO), paper section V, eq. (37)-(41).

Per degree of freedom the closed loop (29) with a disturbance is the double
integrator eta(k+2) = 2 eta(k+1) - eta(k) + T^2 (gamma(k) + q1(k)), where
q1 = J(eta(k+1)) M^-1 d(k) is the disturbance as an earth-frame acceleration
(NOTES.md: the scaling of eq. (38)-(39); the control law is gamma = gamma_bar - q1_hat).
The extended model (40) appends q1 and its m - 1 Euler-discretized derivatives.
The six channels are identical and decouple, so the observer is designed once,
per channel, with m + 2 states.

Two variants of the last row of A_e:

``"integrator"`` (default)
    q_m(k+1) = q_m(k): the standard GESO integrator chain.  A disturbance that is
    a polynomial in time of degree < m (constant for m = 1, ramp for m = 2, ...)
    is estimated and rejected without steady-state error.
``"paper"``
    q_m(k+1) = 0, the literal zero row printed in eq. (40).  q_m then carries no
    memory, so order m behaves like the integrator chain of order m - 1 with one
    extra deadbeat state: polynomials of degree < m - 1 are rejected without error
    (for m = 1 not even a constant).

Numerics: the observer runs in scaled coordinates z = S xi with
S = diag(1, 1, T^2, T^3, ..., T^(m+1)).  There A_e becomes an integer matrix
independent of T, so Ackermann's formula is as well conditioned at T = 1 ms as
at T = 1 s (python-control's ``acker`` fails on the unscaled system for small T
and high m).  The gain of eq. (41) in the paper's coordinates is L = S^-1 L_s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import predict_eta_into
from auvtrack.control.observers import register_observer
from auvtrack.errors import ObserverDesignError
from auvtrack.model.kinematics import J_inv_times_trig_into, wrap_angle

__all__ = [
    "ROW_VARIANTS",
    "GESODesign",
    "design_geso",
    "extended_matrices",
    "ackermann",
    "clutch",
    "observer_update_into",
    "GesoOnPosition",
    "GesoOnVelocity",
]

ROW_VARIANTS = ("integrator", "paper")
MODELS = ("position", "velocity")


def extended_matrices(order: int, T: float, last_row: str = "integrator", scaled: bool = True,
                      model: str = "position"):
    """One channel of an extended model: (A_e, B_gamma, C_e).

    Parameters
    ----------
    order : int
        GESO order m >= 1.
    T : float
        Sampling time [s].
    last_row : {"integrator", "paper"}
        Last block row of A_e: I (integrator chain) or 0 (as printed in eq. (40)).
    scaled : bool
        Return the matrices in the scaled coordinates z = S xi (see module notes).
    model : {"position", "velocity"}
        ``"position"``: the paper's eq. (40), states (eta(k), eta(k+1), q1..qm),
        measured eta.  ``"velocity"``: the sampling-consistent model on the
        measured earth-frame velocity v = J(eta) nu, states (v(k), q1..qm) with
        v(k+1) = v(k) + T (gamma(k) + q1(k)), exact under zero-order hold (an
        integrator has no sampling zero); see :mod:`auvtrack.control.laws.sampled`.

    Returns
    -------
    A : ndarray (n, n), B : ndarray (n,), C : ndarray (n,)
        n = m + 2 (position) or m + 1 (velocity).
    """
    if model not in MODELS:
        raise ObserverDesignError(f"observer model {model!r}; allowed: {list(MODELS)}", field="model")
    head = 2 if model == "position" else 1
    n = order + head
    A = np.zeros((n, n))
    B = np.zeros(n)
    S = scaling(order, T, model)
    if model == "position":
        A[0, 1] = 1.0
        A[1, 0], A[1, 1], A[1, 2] = -1.0, 2.0, T**2      # eta(k+2) = 2 eta(k+1) - eta(k) + T^2 (gamma + q1)
        B[1] = T**2
    else:
        A[0, 0], A[0, 1] = 1.0, T                        # v(k+1) = v(k) + T (gamma + q1)
        B[0] = T
    for j in range(head, n - 1):
        A[j, j] = 1.0
        A[j, j + 1] = T                                  # q_i(k+1) = q_i(k) + T q_(i+1)(k)
    A[n - 1, n - 1] = 1.0 if last_row == "integrator" else 0.0
    C = np.zeros(n)
    C[0] = 1.0
    if scaled:
        A = (S[:, None] * A) / S[None, :]
        B = S * B
    return A, B, C


def scaling(order: int, T: float, model: str = "position") -> np.ndarray:
    """Diagonal of S, z = S xi: position (1, 1, T^2, ..., T^(m+1)); velocity (1, T, ..., T^m).

    In these coordinates A_e has integer entries, independent of T.
    """
    if model == "position":
        return np.concatenate([[1.0, 1.0], T ** np.arange(2, order + 2, dtype=float)])
    return T ** np.arange(0, order + 1, dtype=float)


def ackermann(A: np.ndarray, C: np.ndarray, eigenvalues) -> np.ndarray:
    """Observer gain L placing eig(A - L C) by Ackermann's formula (single output).

    L = phi(A) O^-1 e_n with O = [C; C A; ...; C A^(n-1)] and phi the desired
    characteristic polynomial.  Solved, not inverted.
    """
    n = A.shape[0]
    coeffs = np.real(np.poly(eigenvalues))
    O = np.empty((n, n))
    row = C.astype(float)
    for i in range(n):
        O[i] = row
        row = row @ A
    phi = np.zeros((n, n))
    power = np.eye(n)
    for c in coeffs[::-1]:
        phi += c * power
        power = power @ A
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    return phi @ np.linalg.solve(O, e_n)


@dataclass(frozen=True)
class GESODesign:
    """A placed observer, one channel, used for all six DOF.

    Attributes
    ----------
    order : int
        m.
    T : float
        Sampling time [s].
    last_row : str
        ``"integrator"`` or ``"paper"``.
    model : str
        ``"position"`` (eq. (40), measured eta) or ``"velocity"`` (measured v = J(eta) nu).
    eigenvalues : ndarray
        The m + 2 eigenvalues of A_e - L C_e.
    A_s, B_s, L_s : ndarray
        Scaled observer matrices (what the simulation runs).
    L : ndarray
        The gain of eq. (41) in the paper's coordinates, L = S^-1 L_s.
    placed_polynomial : ndarray
        Characteristic polynomial of A_s - L_s C (checked against the request).
    """

    order: int
    T: float
    last_row: str
    model: str
    eigenvalues: np.ndarray
    A_s: np.ndarray
    B_s: np.ndarray
    L_s: np.ndarray
    L: np.ndarray
    placed_polynomial: np.ndarray

    @property
    def A_e(self) -> np.ndarray:
        """A_e in the unscaled coordinates (eq. (40) for the position model), one channel."""
        return extended_matrices(self.order, self.T, self.last_row, scaled=False, model=self.model)[0]

    @property
    def q_index(self) -> int:
        """Row of the scaled state that holds q1."""
        return 2 if self.model == "position" else 1

    @property
    def q_scale(self) -> float:
        """q1_hat = z[q_index] / q_scale."""
        return self.T**2 if self.model == "position" else self.T


def _check_eigenvalues(eigenvalues, n: int) -> np.ndarray:
    try:
        eig = np.atleast_1d(np.asarray(eigenvalues, dtype=complex))
    except (TypeError, ValueError):
        raise ObserverDesignError(f"observer eigenvalues {eigenvalues!r} are not numbers",
                                  field="eigenvalues") from None
    if eig.size == 1:
        eig = np.full(n, eig[0])
    if eig.ndim != 1 or eig.size != n:
        raise ObserverDesignError(f"observer eigenvalues: expected 1 or {n} values (the observer's states), got {eig.size}",
                                  field="eigenvalues")
    if not np.all(np.isfinite(eig)):
        raise ObserverDesignError(f"observer eigenvalues {eig.tolist()} must be finite", field="eigenvalues")
    bad = eig[np.abs(eig) >= 1.0]
    if bad.size:
        raise ObserverDesignError(
            f"observer eigenvalue {bad[0]:g} lies on or outside the unit circle (|lambda| = {abs(bad[0]):g}); "
            "allowed: |lambda| < 1", field="eigenvalues")
    if not np.allclose(np.sort_complex(eig), np.sort_complex(eig.conj()), atol=1e-12):
        raise ObserverDesignError(f"observer eigenvalues {eig.tolist()}: complex values must come in conjugate pairs",
                                  field="eigenvalues")
    return eig


def design_geso(order: int, eigenvalues, T: float, last_row: str = "integrator",
                model: str = "position") -> GESODesign:
    """Place the GESO of eq. (41) for one channel.

    Parameters
    ----------
    order : int
        GESO order m >= 1.
    eigenvalues : float or sequence
        Eigenvalues of A_e - L C_e: one value (repeated m + 2 times) or m + 2
        values, real or in conjugate pairs, |lambda| < 1.  The paper uses m = 4
        and real eigenvalues with |lambda| < 0.1.
    T : float
        Sampling time [s].
    last_row : {"integrator", "paper"}
        See the module notes.
    model : {"position", "velocity"}
        The paper's extended model (40) on eta, or the sampling-consistent one on
        the measured velocity (see :func:`extended_matrices`).

    Raises
    ------
    ObserverDesignError
        For an order < 1, eigenvalues on/outside the unit circle or unpaired
        complex eigenvalues, or a placement whose characteristic polynomial does
        not match the request.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ObserverDesignError(f"GESO order m = {order!r}; allowed: an integer >= 1", field="order")
    if last_row not in ROW_VARIANTS:
        raise ObserverDesignError(f"last_row = {last_row!r}; allowed: {list(ROW_VARIANTS)}", field="last_row")
    if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 0):
        raise ObserverDesignError(f"sampling time T = {T!r}; allowed: a finite number > 0", field="T")
    if model not in MODELS:
        raise ObserverDesignError(f"observer model {model!r}; allowed: {list(MODELS)}", field="model")
    n = int(order) + (2 if model == "position" else 1)
    eig = _check_eigenvalues(eigenvalues, n)
    A_s, B_s, C = extended_matrices(int(order), float(T), last_row, scaled=True, model=model)
    L_s = ackermann(A_s, C, eig)
    placed = np.real(np.poly(A_s - np.outer(L_s, C)))
    wanted = np.real(np.poly(eig))
    if not np.allclose(placed, wanted, rtol=1e-8, atol=1e-9 * np.abs(wanted).max()):
        raise ObserverDesignError(
            f"placement failed: characteristic polynomial {placed.tolist()} differs from the requested {wanted.tolist()}",
            field="eigenvalues")
    L = L_s / scaling(int(order), float(T), model)
    return GESODesign(int(order), float(T), last_row, model, eig, A_s, B_s, L_s, L, placed)


@njit(cache=True, error_model="numpy", inline="always")
def clutch(t, q, eps):
    """The clutch s(t) = sin^q(pi t / (2 eps)) for t <= eps, 1 after (section VI)."""
    if eps <= 0.0 or t >= eps:
        return 1.0
    if t <= 0.0:
        return 0.0
    return math.sin(math.pi * t / (2.0 * eps)) ** q


@njit(cache=True, error_model="numpy", inline="always")
def observer_update_into(A_s, B_s, L_s, z, y, gamma, znew, wrap):
    """One step of the observer (41) in scaled coordinates, all six channels.

    z(k+1) = A_s z(k) + B_s gamma(k) + L_s (y(k) - z_0(k)); z has shape (n, 6),
    row 0 the estimate of the measured quantity.  With ``wrap`` (the measured
    quantity is eta) the angle innovations are wrapped to (-pi, pi].
    """
    n = z.shape[0]
    for c in range(6):
        innov = y[c] - z[0, c]
        if wrap and c >= 3:
            innov = wrap_angle(innov)
        for i in range(n):
            s = B_s[i] * gamma[c] + L_s[i] * innov
            for j in range(n):
                s += A_s[i, j] * z[j, c]
            znew[i, c] = s
    for i in range(n):
        for c in range(6):
            z[i, c] = znew[i, c]


# ---------------------------------------------------------------------------------------------
# The compiled observer: records and kernels (registered as "geso")
# ---------------------------------------------------------------------------------------------


class GesoOnPosition(NamedTuple):
    """A placed GESO on eta, eq. (40)-(41): scaled matrices, q1 = z[2] / T^2, the clutch s(t)."""

    A_s: np.ndarray
    B_s: np.ndarray
    L_s: np.ndarray
    T: float
    q_index: int
    q_scale: float
    clutch_q: float
    clutch_eps: float


class GesoOnVelocity(GesoOnPosition):
    """A placed GESO on the measured velocity v = J(eta) nu: q1 = z[1] / T, the clutch s(t).

    The fields of :class:`GesoOnPosition`; a class of its own so that the compiled
    step picks the velocity kernels.
    """

    __slots__ = ()


@njit(cache=True, error_model="numpy", inline="always")
def _start_position(obs, state, eta, nu, v):
    """x1 = eta(0), x2 = eta(1) predicted by eq. (26), q = 0."""
    z, eta1 = state[0], state[2]
    for i in range(z.shape[0]):
        for c in range(6):
            z[i, c] = 0.0
    predict_eta_into(obs.T, eta, nu, eta1)
    for c in range(6):
        z[0, c] = eta[c]
        z[1, c] = eta1[c]


@njit(cache=True, error_model="numpy", inline="always")
def _start_velocity(obs, state, eta, nu, v):
    """x1 = v(0) = J(eta) nu, q = 0."""
    z = state[0]
    for i in range(z.shape[0]):
        for c in range(6):
            z[i, c] = 0.0
    for c in range(6):
        z[0, c] = v[c]


@njit(cache=True, error_model="numpy", inline="always")
def _correct(obs, state, t, model, c1, d, gamma, dhat):
    """gamma = gamma_bar - s(t) q1_hat (eq. (39)); dhat = M J^-1(eta(k+1)) q1_hat [N, N m]."""
    z, vec, vec2 = state[0], state[2], state[3]
    s = clutch(t, obs.clutch_q, obs.clutch_eps)
    for i in range(6):
        vec[i] = z[obs.q_index, i] / obs.q_scale                            # q1_hat
        gamma[i] -= s * vec[i]                                               # eq. (39)
    J_inv_times_trig_into(c1, vec, vec2)
    M = model.M
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += M[i, j] * vec2[j]
        dhat[i] = acc


@njit(cache=True, error_model="numpy", inline="always")
def _update_position(obs, state, eta, v, gamma):
    """Eq. (41) on the measured eta (angle innovations wrapped)."""
    observer_update_into(obs.A_s, obs.B_s, obs.L_s, state[0], eta, gamma, state[1], True)


@njit(cache=True, error_model="numpy", inline="always")
def _update_velocity(obs, state, eta, v, gamma):
    """Eq. (41) on the measured velocity v."""
    observer_update_into(obs.A_s, obs.B_s, obs.L_s, state[0], v, gamma, state[1], False)


@njit(cache=True, error_model="numpy", inline="always")
def _predict(obs, state, gamma):
    """A missed step: the observer's model advanced with the gamma last applied, no innovation.

    Eq. (41) with the measurement taken equal to the estimate z_0, whose innovation is zero.
    """
    z = state[0]
    observer_update_into(obs.A_s, obs.B_s, obs.L_s, z, z[0], gamma, state[1], False)


def _state(record) -> tuple:
    """(z, z_next, two scratch 6-vectors): z holds the scaled observer state, one column per DOF."""
    n = record.A_s.shape[0]
    return np.zeros((n, 6)), np.zeros((n, 6)), np.zeros(6), np.zeros(6)


def _build(settings, T: float, model: str):
    """The record of the GESO ``settings`` (an :class:`~auvtrack.control.settings.ObserverSettings`)."""
    design = settings.design(T, model)
    cls = GesoOnPosition if model == "position" else GesoOnVelocity
    record = cls(design.A_s, design.B_s, design.L_s, float(T), design.q_index, float(design.q_scale),
                 float(settings.clutch_q), float(settings.clutch_eps))
    return record, design


register_observer("geso", _build, {GesoOnPosition: (_start_position, _correct, _update_position, _predict),
                                   GesoOnVelocity: (_start_velocity, _correct, _update_velocity, _predict)},
                  _state,
                  description="the generalized extended state observer of section V (m + 2 states on eta, "
                              "m + 1 on the velocity)")
