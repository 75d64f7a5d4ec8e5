"""The real-time controller's hold while its kernels compile: station keeping in NumPy, with nothing to compile.

On an empty numba cache a :class:`~auvtrack.control.realtime.RealtimeController` compiles its
control step and the planner in a helper process (tens of seconds on two cores).  Until they
are ready it holds the pose it was built at (its ``start``, ``start_pitch``, ``start_heading``)
with

    tau = M (-K_P e - K_D nu) + g(eta),    e = (R(Theta)^T (p - p_0), wrap(Theta - Theta_0)),

the PD gains of the controller's own eigenvalues (:func:`~auvtrack.control.computed_torque.pd_gains`),
M = M_RB + M_A and the restoring forces g(eta) of its model: a computed-torque hold without the
Coriolis and damping terms (at a hold's low speeds the damping only adds to K_D), and without
the observer.  A vehicle with thrusters gets the least-squares allocation of that tau
(B^+ tau, each thrust clipped to its limits) and each thruster's pulse width from its curve.
Every function here is plain Python and NumPy.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from auvtrack.model.dynamics import restoring_trig_into
from auvtrack.model.thrusters import curve_rows, pwm_for_thrust, thrust_limits

__all__ = ["Hold"]


class Hold:
    """The hold of ``target`` (eta, 6) for a model (:class:`~auvtrack.model.dynamics.ModelArrays`) with gains
    K_P [1/s^2] and K_D [1/s] (6 each); ``thrusters`` and ``voltage`` for a vehicle with thrusters."""

    def __init__(self, model, K_P, K_D, target, thrusters=(), voltage: float = 16.0):
        self.M = np.asarray(model.M, dtype=float)
        self.restoring = np.asarray(model.restoring, dtype=float)
        self.K_P, self.K_D = np.asarray(K_P, dtype=float), np.asarray(K_D, dtype=float)
        self.target = np.asarray(target, dtype=float).copy()
        self.n = len(thrusters)
        if self.n:
            from auvtrack.model.thrusters import allocation_matrix

            self.B_pinv = np.linalg.pinv(allocation_matrix(thrusters))
            self.limits = thrust_limits(thrusters, voltage)
            self.pwm_grid, self.thrust_grid, self.neutral = curve_rows(thrusters, voltage)

    def error(self, eta: np.ndarray) -> np.ndarray:
        """e: the position error in the body frame [m] and the wrapped angle errors [rad]."""
        R = Rotation.from_euler("ZYX", eta[[5, 4, 3]]).as_matrix()       # body to NED, Fossen's zyx angles
        e = np.empty(6)
        e[:3] = R.T @ (eta[:3] - self.target[:3])
        e[3:] = np.angle(np.exp(1j * (eta[3:] - self.target[3:])))
        return e

    def force(self, eta, nu) -> np.ndarray:
        """tau [N, N m] for the measurement eta, nu."""
        eta, nu = np.asarray(eta, dtype=float), np.asarray(nu, dtype=float)
        g = np.empty(6)
        c = (np.cos(eta[3]), np.sin(eta[3]), np.cos(eta[4]), np.sin(eta[4]), np.cos(eta[5]), np.sin(eta[5]))
        restoring_trig_into.py_func(self.restoring, c, g)                # the compiled kernel's own Python
        return self.M @ (-self.K_P * self.error(eta) - self.K_D * nu) + g

    def thrusters(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """(thrust [N], pulse width [us]) per thruster for tau: B^+ tau within each thruster's limits."""
        f = np.clip(self.B_pinv @ np.asarray(tau, dtype=float), self.limits[:, 0], self.limits[:, 1])
        pwm = np.array([self.neutral[i] if f[i] == 0.0 else
                        pwm_for_thrust.py_func(self.pwm_grid[i], self.thrust_grid[i], self.neutral[i],
                                               1 if f[i] > 0.0 else -1, float(f[i]))
                        for i in range(self.n)])
        return f, pwm
