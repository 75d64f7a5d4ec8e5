"""A sampling-consistent variant of the paper's design, for continuous plants.

Why the paper's observer fails on a continuous plant
----------------------------------------------------
Per degree of freedom, the compensator (30) turns the paper's forward-Euler
model into the double integrator eta(k+2) - 2 eta(k+1) + eta(k) = T^2 (gamma + q1),
eq. (29), and the GESO (40) is built on exactly that model, measuring eta only.
A continuous vehicle under zero-order hold is a different discrete system: over
one interval with the commanded earth-frame acceleration gamma held,

    eta(k+1) = eta(k) + T v(k) + T^2/2 (gamma + q1),    v(k+1) = v(k) + T (gamma + q1),

whose transfer function from gamma to eta, T^2/2 (z + 1)/(z - 1)^2, has the
sampling zero z = -1.  The mismatch between the two models is not a bounded
external disturbance but depends on gamma itself, so the observer's estimate
closes a loop around gamma: a fast GESO (|lambda| < 0.1) effectively inverts the
sampling zero and the loop oscillates at z ~ -1 and diverges
(:mod:`auvtrack.studies.stability` shows the spectral radius).

The fix at its root
-------------------
Keep the paper's idea (computed torque -> linear loop, PD from eigenvalues, GESO
that cancels the disturbance) but build the linear loop on what is measured and
exact under zero-order hold:

* the controller measures eta and nu, hence the earth-frame velocity
  v = J(eta) nu; the compensator (30) is kept: it sets the velocity increment
  v(k+1) - v(k) = T gamma, which is what a held acceleration does on any plant;
* the PD law places the eigenvalues of the ZOH-sampled double integrator
  (state (e, e_dot)): gamma = a_d - K_P e - K_v e_dot with
  K_P = (1 - l1)(1 - l2)/T^2 (as eq. (36)) and K_v = K_D - T K_P / 2
  (eq. (35) corrected for the T^2/2 term), a_d = (v_d(k+1) - v_d(k))/T;
* the GESO runs on the velocity, v(k+1) = v(k) + T (gamma + q1) with the q
  chain of eq. (40): from gamma to v the model is an integrator, exact under
  ZOH and without a sampling zero, so fast observer eigenvalues are safe.

The variant is made for continuous plants.  On the paper's own discrete plant
(26)-(27) it is not exact: that plant moves eta by T v(k), without the T^2/2
term the ZOH model predicts, and the one-interval prediction integrates a
continuous model the Euler plant does not follow (in roll this can diverge).
Use the paper's law there, which is the default for the Euler plant.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import check_prediction, law_compensator, law_refined_torque, pd_gains
from auvtrack.control.laws import register_law
from auvtrack.model.kinematics import wrap_angle

__all__ = ["SampledLaw", "SampledLawRefined", "build", "sampled_gains", "sampled_law_into"]


class SampledLaw(NamedTuple):
    """Gains of the ZOH-sampled PD law: T [s], K_P [1/s^2], K_v [1/s] (6 each), torque refinement settings."""

    T: float
    K_P: np.ndarray
    K_v: np.ndarray


class SampledLawRefined(NamedTuple):
    """:class:`SampledLaw` with the one-interval torque refinement (iterations >= 1, RK4 sub-steps)."""

    T: float
    K_P: np.ndarray
    K_v: np.ndarray
    prediction_iterations: int
    prediction_substeps: int


def sampled_gains(eigenvalues, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(K_P, K_v) placing the eigenvalues of the ZOH-sampled double integrator under state feedback.

    The closed-loop matrix [[1 - T^2 K_P / 2, T - T^2 K_v / 2], [-T K_P, 1 - T K_v]] has
    trace 2 - T^2 K_P / 2 - T K_v and determinant 1 - T K_v + T^2 K_P / 2; matching
    l1 + l2 and l1 l2 gives K_P = (1 - l1)(1 - l2) / T^2 and K_v = K_D - T K_P / 2
    with K_D of eq. (35).
    """
    K_P, K_D = pd_gains(eigenvalues, T)
    return K_P, K_D - T * K_P / 2.0


@njit(cache=True, error_model="numpy", forceinline=True)
def sampled_law_into(T, K_P, K_v, eta, v, eta_d, v_d0, v_d1, out):
    """gamma = (v_d(k+1) - v_d(k)) / T - K_P (eta - eta_d) - K_v (v - v_d), angle errors wrapped."""
    for i in range(6):
        e = eta[i] - eta_d[i]
        if i >= 3:
            e = wrap_angle(e)
        out[i] = (v_d1[i] - v_d0[i]) / T - K_P[i] * e - K_v[i] * (v[i] - v_d0[i])


def build(T: float, pd_eigenvalues=0.95, *, prediction_iterations: int | None = None,
          prediction_substeps: int = 4) -> SampledLaw:
    """The law for sampling time T [s] and error-dynamics eigenvalues (:func:`sampled_gains`).

    ``prediction_iterations`` (default 3) refines the torque of eq. (30) over one
    interval with the controller's continuous model
    (:func:`~auvtrack.control.computed_torque.refine_torque_into`).
    """
    iterations, substeps = check_prediction(3 if prediction_iterations is None else prediction_iterations,
                                            prediction_substeps)
    K_P, K_v = sampled_gains(pd_eigenvalues, T)
    if iterations == 0:
        return SampledLaw(float(T), K_P, K_v)
    return SampledLawRefined(float(T), K_P, K_v, iterations, substeps)


@njit(cache=True, error_model="numpy", forceinline=True)
def gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    """The PD law on the ZOH double integrator, from eta(k), v(k) and eta_d(k), v_d(k), v_d(k+1)."""
    sampled_law_into(law.T, law.K_P, law.K_v, eta, v, ref_eta[0], ref_rate[0], ref_rate[1], out)


register_law("sampled", {SampledLaw: (gamma, law_compensator), SampledLawRefined: (gamma, law_refined_torque)}, build, observer_model="velocity",
             description="the sampling-consistent law for continuous plants; its GESO on the measured velocity")
