"""The one control step of sections IV-V, compiled; the simulator and the real-time API both call it.

Per sampling instant k, with the measured eta(k), nu(k) and the reference rows
k, k+1, k+2:

1. eta(k+1) predicted from eq. (26), v(k) = J(eta(k)) nu(k);
2. gamma_bar(k) from the control law (:func:`~auvtrack.control.laws.law_gamma`:
   eq. (31) for ``"paper"``);
3. gamma(k) = gamma_bar(k) - s(t) q1_hat(k) by the observer
   (:func:`~auvtrack.control.observers.observer_correct`: eq. (39) for the GESO,
   eq. (37) for a measured disturbance);
4. tau(k) from the law's compensator (:func:`~auvtrack.control.laws.law_torque`:
   eq. (30)), plus any extra force (a learned residual), then sent to the actuators (:func:`~auvtrack.control.actuators.actuate`):
   limited to |tau_i| <= tau_max_i, or allocated to the vehicle's thrusters and
   replaced by the generalized force their commands realise;
5. the law's own state, if it has one, is advanced with the applied tau
   (:func:`~auvtrack.control.laws.law_update`), and the observer, eq. (41), with the
   gamma that the applied tau realises on the law's own model
   (:func:`~auvtrack.control.laws.law_applied`; anti-windup: its states never
   integrate torque that was not applied).

The law and the observer are records of registered parts; numba compiles this
step once per pair of part classes that is used, never for the others.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auvtrack.control.actuators import DirectDrive, actuate, actuator_state
from auvtrack.control.computed_torque import TORQUE_WORK_ROWS
from auvtrack.control.laws import law_applied, law_gamma, law_start, law_torque, law_update
from auvtrack.control.observers import observer_correct, observer_predict, observer_start, observer_update
from auvtrack.model.kinematics import J_times_into, J_times_trig_into, trig

__all__ = ["control_work", "control_start", "control_step", "control_predict"]


def control_work(actuators=DirectDrive()) -> tuple:
    """Scratch space for :func:`control_step`, allocated once by the caller.

    Four 6-vectors (eta(k+1), v(k), gamma, the applied gamma), the
    (:data:`~auvtrack.control.computed_torque.TORQUE_WORK_ROWS`, 6) scratch of the
    torque, and the :func:`~auvtrack.model.kinematics.trig` values of the measured eta
    (written by the step, for a loop that can share them with its plant), then the
    state and scratch of the ``actuators`` (:func:`~auvtrack.control.actuators.actuator_state`;
    its rows 2 and 3 hold the pulse widths [us] and the thrust [N] the controller
    expects of the last step's commands).  The compiled step takes only these leaves
    out of the tuple: taking a sub-tuple of arrays out of a tuple in every step costs
    the reference counting of each array in it.
    """
    state, scratch = actuator_state(actuators)
    return (np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((TORQUE_WORK_ROWS, 6)), np.zeros(6),
            state, scratch)


@njit(cache=True, error_model="numpy", forceinline=True)
def control_start(law, obs, z, eta, nu, work):
    """Start the law's own state and the observer ``obs`` from the first measurement eta(0), nu(0)."""
    law_start(law, eta, nu)
    v = work[1]
    J_times_into(eta, nu, v)
    observer_start(obs, z, eta, nu, v)


@njit(cache=True, error_model="numpy", forceinline=True)
def control_step(law, obs, tau_max, act, model, z, t, eta, nu, ref_eta, ref_rate, d, extra, tau, dhat, work):
    """tau(k) [N, N m] for the measurement eta(k), nu(k); advances the observer state z.

    Parameters
    ----------
    law, obs, tau_max, act
        The four fields of a :class:`~auvtrack.control.settings.Controller`
        (:func:`~auvtrack.control.settings.build_controller`): the law's and the
        observer's records, the torque limits [N, N m] and the actuators'
        record (:mod:`auvtrack.control.actuators`).  Passed apart, so that a loop
        takes them out of the controller once, not at every step.
    model : ModelArrays
        The controller's model of the vehicle.
    z : ndarray (rows, 6)
        Observer state (:func:`~auvtrack.control.observers.observer_state`).
    t : float
        Time since the observer started [s] (for the clutch).
    eta, nu : ndarray (6,)
        The measurement.
    ref_eta, ref_rate : ndarray (3, 6)
        eta_d and its rate at k, k+1, k+2.
    d : ndarray (6,)
        The input disturbance d(k) (read only by the ``"measured"`` observer, eq. (37)).
    extra : ndarray (6,)
        A generalized force [N, N m] added to the law's tau before the actuators (zero but
        for a learned residual, :mod:`auvtrack.gym`): limited or allocated with it, and
        the observer told of the sum, so that it never takes the addition for a disturbance.
    tau, dhat : ndarray (6,)
        Outputs: the torque the actuators are expected to realise, and the
        disturbance estimate as a body force [N, N m].
    work : tuple
        Scratch (:func:`control_work`).
    """
    T = law.T
    eta1, v, gamma, gamma_a = work[0], work[1], work[2], work[3]
    tw = work[4]
    c0 = trig(eta)                                       # sin/cos of the measured angles, once
    c_out = work[5]                                      # kept for the loop's plant (see control_work)
    for i in range(6):
        c_out[i] = c0[i]
    J_times_trig_into(c0, nu, v)                         # v(k) = J(eta) nu
    for i in range(6):
        eta1[i] = eta[i] + T * v[i]                      # eq. (26)
    c1 = trig(eta1)
    law_gamma(law, eta, v, eta1, ref_eta, ref_rate, gamma)
    observer_correct(obs, z, t, model, c1, d, gamma, dhat)
    law_torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, tw)
    added = False
    for i in range(6):
        if extra[i] != 0.0:
            tau[i] += extra[i]
            added = True
    if actuate(act, tau_max, t, tau, work[6], work[7]) or added:
        law_applied(law, model, eta, nu, eta1, tau, gamma_a, tw)   # what the actuators' tau realises
    else:
        for i in range(6):
            gamma_a[i] = gamma[i]
    law_update(law, model, eta, nu, tau)
    observer_update(obs, z, eta, v, gamma_a)


@njit(cache=True, error_model="numpy")
def control_predict(obs, z, work, n):
    """Advance the observer ``obs`` over n missed steps, with the gamma the last :func:`control_step` applied.

    For a real-time loop that missed a call: the actuators held their command over the
    gap, so the observer's model is advanced with the gamma that command realised
    (``work[3]``) and its disturbance estimate held, instead of meeting the whole gap as
    an innovation at the next measurement.
    """
    gamma_a = work[3]
    for _ in range(n):
        observer_predict(obs, z, gamma_a)
