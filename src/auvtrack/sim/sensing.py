"""What the controller measures in the closed loop: the true state with white noise, or a navigation filter's estimate.

The loop (:func:`auvtrack.sim.engine.closed_loop_kernel`) calls :func:`sense_start` once and
:func:`sense` at every step.  Which one runs is decided when the loop compiles, by the type
of its ``nav`` argument, so a run without navigation compiles none of the filter:

``None``
    eta + noise_eta(k), nu + noise_nu(k) (the state itself when the run has no noise).
a navigation record (:func:`navigation_record`)
    the estimate eta_hat(k), nu_hat(k) of the navigation filter
    (:func:`auvtrack.navigation.loop.navigation_step`), which makes its sensors' measurements
    from the true states at k - 1 and k.  The estimate, its standard deviations and the
    innovations are written into the record's output arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from auvtrack.navigation.ekf import NE, NX
from auvtrack.navigation.loop import navigation_start, navigation_step

__all__ = ["sense", "sense_start", "sense_end", "navigation_record", "NAV_OUTPUTS"]

_JIT = {"cache": True, "error_model": "numpy"}
#: the record's output arrays: eta_hat (n, 6), nu_hat (n, 6), the std of the error state (n, 16), NIS (n, 4)
NAV_OUTPUTS = ("eta_hat", "nu_hat", "std", "nis")


def navigation_record(filt, noise, n: int) -> tuple:
    """The loop's ``nav`` argument for a filter (:class:`~auvtrack.navigation.loop.NavigationFilter`) and its draws,
    for a run of n samples; its last item, the outputs, is (eta_hat, nu_hat, std, nis)."""
    from auvtrack.navigation.loop import _noise_tuple, _state, _work

    record = (filt.params, filt.sensors, filt.gates, filt.history_steps, filt.latency_steps)
    outputs = (np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, NE)), np.full((n, 4), np.nan))
    return (record, _noise_tuple(noise), noise.initial_error, filt.initial_std, np.zeros(NX), np.zeros((NE, NE)),
            _state(filt.history_steps), _work(), np.zeros((2, 6)), np.zeros((NE, NE)),
            np.array([0, -1], dtype=np.int64), outputs)


def sense_start(nav, eta, nu, noise_eta, noise_nu, eta_m, nu_m):
    """The first measurement into eta_m, nu_m; compiled code only."""
    raise NotImplementedError("sense_start is called from compiled code")


def sense(nav, k, eta, nu, noise_eta, noise_nu, noisy, eta_m, nu_m):
    """(measured eta, measured nu, whether the measured angles are the true ones) at step k; compiled code only."""
    raise NotImplementedError("sense is called from compiled code")


def sense_end(nav, k, eta, nu, eta_m, nu_m):
    """The estimate of the run's last sample (after its last control step); compiled code only."""
    raise NotImplementedError("sense_end is called from compiled code")


@njit(cache=True, error_model="numpy", forceinline=True)
def _publish(nav, kg, eta_m, nu_m):
    eta_hat, nu_hat, std = nav[11][0], nav[11][1], nav[11][2]
    P = nav[9]
    for i in range(6):
        eta_m[i] = eta_hat[kg, i]
        nu_m[i] = nu_hat[kg, i]
    for i in range(NE):
        std[kg, i] = math.sqrt(P[i, i])


@njit(cache=True, error_model="numpy", forceinline=True)
def _remember(nav, eta, nu):
    prev = nav[8]
    for i in range(6):
        prev[0, i] = eta[i]
        prev[1, i] = nu[i]


@overload(sense_start, jit_options=_JIT, inline="always")
def _sense_start(nav, eta, nu, noise_eta, noise_nu, eta_m, nu_m):
    if isinstance(nav, types.NoneType):
        def impl(nav, eta, nu, noise_eta, noise_nu, eta_m, nu_m):
            for i in range(6):
                eta_m[i] = eta[i] + noise_eta[i]
                nu_m[i] = nu[i] + noise_nu[i]
        return impl

    def impl(nav, eta, nu, noise_eta, noise_nu, eta_m, nu_m):
        record, noise, x, P = nav[0], nav[1], nav[4], nav[5]
        eta_hat, nu_hat, nis = nav[11][0], nav[11][1], nav[11][3]
        navigation_start(eta, nu, nav[2], nav[3], x, P, nav[6], nav[7])
        navigation_step(0, eta, nu, eta, nu, record, noise, x, P, nav[6], nav[7], eta_hat[0], nu_hat[0], nis, nav[9])
        _publish(nav, 0, eta_m, nu_m)
        _remember(nav, eta, nu)
        nav[10][1] = 0
    return impl


@overload(sense, jit_options=_JIT, inline="always")
def _sense(nav, k, eta, nu, noise_eta, noise_nu, noisy, eta_m, nu_m):
    if isinstance(nav, types.NoneType):
        def impl(nav, k, eta, nu, noise_eta, noise_nu, noisy, eta_m, nu_m):
            if not noisy:                       # no noise in this run: the state is the measurement
                return eta, nu, True
            for i in range(6):
                eta_m[i] = eta[i] + noise_eta[i]
                nu_m[i] = nu[i] + noise_nu[i]
            return eta_m, nu_m, noise_eta[3] == 0.0 and noise_eta[4] == 0.0 and noise_eta[5] == 0.0
        return impl

    def impl(nav, k, eta, nu, noise_eta, noise_nu, noisy, eta_m, nu_m):
        kg = nav[10][0] + k                     # the step of the whole run (the loop may run in chunks)
        if kg > nav[10][1]:                     # not measured yet (step 0 by sense_start, a chunk's last by sense_end)
            nav[10][1] = kg
            eta_hat, nu_hat, nis = nav[11][0], nav[11][1], nav[11][3]
            prev = nav[8]
            navigation_step(kg, prev[0], prev[1], eta, nu, nav[0], nav[1], nav[4], nav[5], nav[6], nav[7],
                            eta_hat[kg], nu_hat[kg], nis, nav[9])
            _remember(nav, eta, nu)
        _publish(nav, kg, eta_m, nu_m)
        return eta_m, nu_m, False
    return impl


@overload(sense_end, jit_options=_JIT, inline="always")
def _sense_end(nav, k, eta, nu, eta_m, nu_m):
    if isinstance(nav, types.NoneType):
        def impl(nav, k, eta, nu, eta_m, nu_m):
            pass
        return impl

    def impl(nav, k, eta, nu, eta_m, nu_m):
        sense(nav, k, eta, nu, eta, nu, True, eta_m, nu_m)
    return impl
