"""What the baseline laws share: their bandwidth from the PD eigenvalues, settings checks, tracking errors.

The baselines (:mod:`~auvtrack.control.laws.pid`, :mod:`~auvtrack.control.laws.cascaded`,
:mod:`~auvtrack.control.laws.ismc`, :mod:`~auvtrack.control.laws.adrc`) are
continuous-time designs.  So that a comparison is fair, each takes its default
bandwidth from the same ``pd_eigenvalues`` the paper's law is placed with: a
discrete pair (lambda1, lambda2) is the sampled image of the continuous poles
s_i = ln(lambda_i) / T, whose natural frequency and damping ratio are

    omega = sqrt(s1 s2),    zeta = -(s1 + s2) / (2 omega)

(the paper's 0.95 at T = 0.1 s: a double pole at -0.513 rad/s, omega = 0.513 rad/s, zeta = 1).
"""

from __future__ import annotations

import cmath
import math

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import pd_gains
from auvtrack.errors import ConfigurationError
from auvtrack.model.kinematics import wrap_angle

__all__ = ["bandwidth", "per_dof", "check_iterations_unused", "tracking_errors_into", "integral_start"]


def bandwidth(pd_eigenvalues, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(omega [rad/s], zeta) per DOF of the continuous poles whose sampled images are ``pd_eigenvalues``.

    Raises
    ------
    ControllerDesignError
        For eigenvalues :func:`~auvtrack.control.computed_torque.pd_gains` refuses.
    ConfigurationError
        For an eigenvalue on the negative real axis or at 0 (no continuous pole samples to it).
    """
    K_P, K_D = pd_gains(pd_eigenvalues, T)
    omega, zeta = np.empty(6), np.empty(6)
    for i in range(6):
        total, product = 2.0 - T * K_D[i], T * T * K_P[i] + (2.0 - T * K_D[i]) - 1.0   # l1 + l2, l1 l2
        root = cmath.sqrt(total * total / 4.0 - product)
        l1, l2 = total / 2.0 + root, total / 2.0 - root
        for lam in (l1, l2):
            if abs(lam) == 0.0 or (abs(lam.imag) < 1e-12 and lam.real < 0.0):
                raise ConfigurationError(
                    f"pd_eigenvalues: {lam:g} of DOF {i} is the image of no continuous pole (on the negative real "
                    "axis or at 0); a baseline law takes eigenvalues in (0, 1) or complex pairs", field="pd_eigenvalues")
        s1, s2 = cmath.log(l1) / T, cmath.log(l2) / T
        omega[i] = math.sqrt((s1 * s2).real)
        zeta[i] = -(s1 + s2).real / (2.0 * omega[i])
    return omega, zeta


def per_dof(name: str, value, default, *, low: float = 0.0, strict: bool = True) -> np.ndarray:
    """A setting as 6 floats (one number or 6), each > low (>= low if not strict); ``default`` where None.

    Raises
    ------
    ConfigurationError
        Naming ``controller.law_settings.<name>`` and what is allowed.
    """
    value = default if value is None else value
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (6,)).copy()
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} = {value!r}; allowed: one number or 6 numbers", field=f"law_settings.{name}") from None
    ok = np.isfinite(arr) & ((arr > low) if strict else (arr >= low))
    if not ok.all():
        relation = ">" if strict else ">="
        raise ConfigurationError(f"{name} = {np.asarray(value).tolist()}; allowed: finite numbers {relation} {low:g}",
                                 field=f"law_settings.{name}")
    return arr


def check_iterations_unused(law: str, prediction_iterations) -> None:
    """Refuse the torque refinement for a law whose torque is not eq. (30)."""
    if prediction_iterations not in (None, 0):
        raise ConfigurationError(f"prediction_iterations = {prediction_iterations!r}: law {law!r} computes its torque "
                                 "without eq. (30), so there is nothing to refine; allowed: omitted or 0",
                                 field="prediction_iterations")


@njit(cache=True, error_model="numpy", forceinline=True)
def tracking_errors_into(T, eta, v, ref_eta, ref_rate, e, de, a_d):
    """e = eta - eta_d (angles wrapped), de = v - v_d, a_d = (v_d(k+1) - v_d(k)) / T, earth frame, at step k."""
    for i in range(6):
        x = eta[i] - ref_eta[0, i]
        e[i] = wrap_angle(x) if i >= 3 else x
        de[i] = v[i] - ref_rate[0, i]
        a_d[i] = (ref_rate[1, i] - ref_rate[0, i]) / T


@njit(cache=True, error_model="numpy", forceinline=True)
def integral_start(law, eta, nu):
    """The ``start`` kernel of a law whose state row 0 is the integral of the error: it starts at zero."""
    for i in range(6):
        law.state[0, i] = 0.0
