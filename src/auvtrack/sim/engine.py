"""The closed-loop simulation engine.

One engine for every study: planner reference -> controller (+ observer) ->
plant -> recorded time series.  The loop (:func:`closed_loop_kernel`) is one
compiled function over preallocated arrays; :func:`simulate` validates the
settings once, samples disturbances, noise and currents on the time grid, runs
the loop and wraps the arrays in a :class:`SimulationResult`.

Per step k (paper sections IV-V):

1. measurement eta(k), nu(k) (plus optional noise);
2. eta(k+1) predicted from eq. (26);
3. gamma_bar(k) from the PD law with feed-forward, eq. (31) (law ``"paper"``), or the
   sampling-consistent law of :mod:`auvtrack.control.laws.sampled` (law ``"sampled"``);
4. gamma(k) = gamma_bar(k) - s(t) q1_hat(k) with the GESO (eq. (39), NOTES.md scaling),
   or gamma_bar(k) - J(eta(k+1)) M^-1 d(k) for a measurable disturbance (eq. (37));
5. tau(k) from the compensator, eq. (30), optionally saturated;
6. observer update, eq. (41), with the gamma that the applied tau realises;
7. plant step with tau(k) + d(k) held over the interval.

If the state stops being finite or becomes absurd, the loop stops at that step
and the result says when, why and in which state.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import (
    applied_gamma_into,
    computed_torque_trig_into,
    pd_law_into,
    predict_eta_into,
    predict_eta_trig_into,
)
from auvtrack.control.settings import (
    P_CLUTCH_EPS,
    P_CLUTCH_Q,
    P_FEEDFORWARD,
    P_LAW,
    P_OBSERVER,
    P_PRED_ITERS,
    P_PRED_SUB,
    P_Q_INDEX,
    P_Q_SCALE,
    P_T,
    ObserverSettings,
    build_controller,
)
from auvtrack.sim.disturbances import Disturbance, sample
from auvtrack.model.dynamics import model_arrays
from auvtrack.errors import ConfigurationError
from auvtrack.control.observers.geso import GESODesign
from auvtrack.control.observers.geso import clutch, observer_update_into
from auvtrack.model.kinematics import (
    J_inv_times_into,
    J_inv_times_trig_into,
    J_times_into,
    J_times_trig_into,
    check_pitch,
    trig,
    wrap_angle,
)
from auvtrack.plants.base import PLANT_KINDS, WORK_ROWS, plant_step_into
from auvtrack.sim.realism import realize
from auvtrack.control.laws.sampled import refine_torque_into, sampled_law_into
from auvtrack.model.vehicle import VehicleParameters

__all__ = [
    "ObserverSettings",
    "SimulationResult",
    "simulate",
    "closed_loop_kernel",
    "STATUS_TEXT",
    "POSITION_LIMIT",
    "VELOCITY_LIMIT",
]

#: |position| [m] and |nu| [m/s, rad/s] beyond which a run counts as diverged
POSITION_LIMIT = 1.0e6
VELOCITY_LIMIT = 1.0e3
#: missions longer than this many steps run in chunks, with a progress bar on a terminal
PROGRESS_CHUNK = 500_000
#: |cos(theta)| below which the Euler angles are treated as singular
PITCH_COS_LIMIT = 1.0e-3

STATUS_TEXT = {
    0: "completed",
    1: "state is not finite",
    2: f"state absurd (|position| > {POSITION_LIMIT:g} m or |nu| > {VELOCITY_LIMIT:g})",
    3: "pitch reached the Euler-angle singularity |theta| = 90 deg",
}


@njit(cache=True, error_model="numpy")
def _error_statistics(eta, eta_d, out):
    """out = (max |p - p_d|, RMS |p - p_d|, max |angle errors| (3), sound samples) over the finite rows."""
    n = 0
    sq = 0.0
    for k in range(eta.shape[0]):
        finite = True
        for i in range(6):
            if not (math.isfinite(eta[k, i]) and math.isfinite(eta_d[k, i])):
                finite = False
        if not finite:
            continue
        n += 1
        d0, d1, d2 = eta[k, 0] - eta_d[k, 0], eta[k, 1] - eta_d[k, 1], eta[k, 2] - eta_d[k, 2]
        p2 = d0 * d0 + d1 * d1 + d2 * d2
        sq += p2
        out[0] = max(out[0], math.sqrt(p2))
        for i in range(3):
            out[2 + i] = max(out[2 + i], abs(wrap_angle(eta[k, 3 + i] - eta_d[k, 3 + i])))
    out[1] = math.sqrt(sq / n) if n else 0.0
    out[5] = n


class _NoBar:
    def update(self, n):
        pass


_PADDED: dict = {}


def _padded_reference(reference, n_tail: int):
    """eta_d, its rates and accelerations extended by n_tail + 2 rest samples (cached per reference).

    Studies run the same reference many times (Monte Carlo); the padded copies are
    made once.  The cache holds the reference itself, so its id cannot be reused.
    """
    key = (id(reference), n_tail)
    hit = _PADDED.get(key)
    if hit is not None and hit[0] is reference:
        return hit[1]
    zeros = np.zeros((n_tail + 2, 6))
    arrays = (np.vstack([reference.eta, np.repeat(reference.eta[-1:], n_tail + 2, axis=0)]),
              np.vstack([reference.eta_dot, zeros]), np.vstack([reference.eta_ddot, zeros]))
    for a in arrays:
        a.setflags(write=False)
    if len(_PADDED) >= 8:
        _PADDED.pop(next(iter(_PADDED)))
    _PADDED[key] = (reference, arrays)
    return arrays


def progress_bar(total: int, enabled: bool | None, unit: str = "step", desc: str = "simulation"):
    """A tqdm progress bar, shown only on a terminal unless ``enabled`` says otherwise."""
    import sys

    from tqdm import tqdm

    enabled = sys.stderr.isatty() if enabled is None else enabled
    return tqdm(total=total, unit=unit, unit_scale=unit == "step", disable=not enabled, desc=desc)


@njit(cache=True, error_model="numpy", inline="always")
def state_status(eta, nu):
    """0 if the state is sound, else the code of :data:`STATUS_TEXT`."""
    for i in range(6):
        if not (math.isfinite(eta[i]) and math.isfinite(nu[i])):
            return 1
    for i in range(3):
        if abs(eta[i]) > POSITION_LIMIT:
            return 2
    for i in range(6):
        if abs(nu[i]) > VELOCITY_LIMIT:
            return 2
    if abs(math.cos(eta[4])) < PITCH_COS_LIMIT:
        return 3
    return 0


@njit(cache=True, error_model="numpy")
def closed_loop_kernel(params, K_P, K_D, A_s, B_s, L_s, tau_max, model_c, model_p, plant_kind, substeps,
                       eta_d, eta_d_dot, dist, noise_eta, noise_nu, current_ned, eta0, nu0, z, start_observer, t0,
                       eta_out, nu_out, tau_out, dhat_out):
    """Run the closed loop for N = len(dist) steps; return (steps done, status code).

    The controller is given by the arrays of a :class:`~auvtrack.control.settings.ControllerArrays`
    (``params`` and the gain arrays), model_c is the controller's model, model_p the
    plant's (equal unless a study perturbs them).  eta_d and eta_d_dot have N + 2
    rows (the controller needs eta_d(k+2)).  ``z`` is the observer state, started
    from the first measurement if ``start_observer``; ``t0`` the time since the
    observer started (for the clutch).  ``plant_kind`` -1 runs the controller
    only: one control step on the measurement (eta0, nu0), the real-time step of
    :mod:`auvtrack.control.realtime`.  Outputs: eta_out, nu_out (N + 1, 6), tau_out, dhat_out (N, 6).

    This loop is the one place where the steps of section IV-V are put together.
    """
    N = dist.shape[0]
    T = params[P_T]
    law = int(params[P_LAW])
    pred_iters = int(params[P_PRED_ITERS])
    pred_substeps = int(params[P_PRED_SUB])
    observer_on = params[P_OBSERVER] != 0.0
    q_index = int(params[P_Q_INDEX])
    q_scale = params[P_Q_SCALE]
    clutch_q, clutch_eps = params[P_CLUTCH_Q], params[P_CLUTCH_EPS]
    feedforward_d = params[P_FEEDFORWARD] != 0.0
    n_obs = A_s.shape[0]
    eta = eta0.copy()
    nu = nu0.copy()
    eta_m = np.empty(6)
    nu_m = np.empty(6)
    v_m = np.empty(6)
    eta1 = np.empty(6)
    gamma = np.empty(6)
    gamma_a = np.empty(6)
    tau = np.empty(6)
    tau_d = np.empty(6)
    nu_c = np.zeros(6)
    zero6 = np.zeros(6)
    eta_next = np.empty(6)
    nu_next = np.empty(6)
    vec = np.empty(6)
    vec2 = np.empty(6)
    ct_work = np.empty((2, 6))
    p_work = np.empty((WORK_ROWS, 6))
    pred_work = np.empty((WORK_ROWS + 5, 6))
    z_new = np.empty((n_obs, 6))
    M_c = model_c.M
    eta_out[0, :] = eta
    nu_out[0, :] = nu
    # observer starts from the first measurement: x1 = eta(0), x2 = eta(1) predicted (position
    # model) or v(0) = J(eta) nu (velocity model); q = 0
    if observer_on and start_observer:
        z[:, :] = 0.0
        if law == 0:
            predict_eta_into(T, eta0 + noise_eta[0], nu0 + noise_nu[0], eta1)
            for c in range(6):
                z[0, c] = eta0[c] + noise_eta[0, c]
                z[1, c] = eta1[c]
        else:
            J_times_into(eta0 + noise_eta[0], nu0 + noise_nu[0], vec)
            for c in range(6):
                z[0, c] = vec[c]
    status = 0
    k = 0
    while k < N:
        t = t0 + k * T
        for i in range(6):
            eta_m[i] = eta[i] + noise_eta[k, i]
            nu_m[i] = nu[i] + noise_nu[k, i]
        c_m = trig(eta_m)                      # sin/cos of the measured angles, computed once
        predict_eta_trig_into(T, c_m, eta_m, nu_m, eta1)                        # eq. (26)
        c_1 = trig(eta1)
        if law == 0:
            pd_law_into(T, K_P, K_D, eta_m, eta1, eta_d[k], eta_d[k + 1], eta_d[k + 2], gamma)  # eq. (31)
        else:
            J_times_trig_into(c_m, nu_m, v_m)
            sampled_law_into(T, K_P, K_D, eta_m, v_m, eta_d[k], eta_d_dot[k], eta_d_dot[k + 1], gamma)
        if observer_on:
            s = clutch(t, clutch_q, clutch_eps)
            for i in range(6):
                vec[i] = z[q_index, i] / q_scale                                # q1_hat
                gamma[i] -= s * vec[i]                                           # eq. (39)
            J_inv_times_trig_into(c_1, vec, vec2)
            for i in range(6):
                acc = 0.0
                for j in range(6):
                    acc += M_c[i, j] * vec2[j]
                dhat_out[k, i] = acc                                             # M J^-1 q1_hat [N, N m]
        elif feedforward_d:
            Mi = model_c.M_inv
            for i in range(6):
                acc = 0.0
                for j in range(6):
                    acc += Mi[i, j] * dist[k, j]
                vec[i] = acc
            J_times_trig_into(c_1, vec, vec2)
            for i in range(6):
                gamma[i] -= vec2[i]                                              # eq. (37)
                dhat_out[k, i] = dist[k, i]
        else:
            for i in range(6):
                dhat_out[k, i] = 0.0
        computed_torque_trig_into(model_c, T, c_m, c_1, eta_m, nu_m, eta1, gamma, zero6, tau, ct_work)  # eq. (30)
        if pred_iters > 0:
            refine_torque_into(model_c, T, pred_substeps, pred_iters, eta_m, nu_m, gamma, tau, pred_work)
        saturated = False
        for i in range(6):
            if tau[i] > tau_max[i]:
                tau[i] = tau_max[i]
                saturated = True
            elif tau[i] < -tau_max[i]:
                tau[i] = -tau_max[i]
                saturated = True
        if observer_on:
            if saturated:
                applied_gamma_into(model_c, T, eta_m, nu_m, eta1, tau, zero6, gamma_a, ct_work)
            else:
                for i in range(6):
                    gamma_a[i] = gamma[i]
            if law == 0:
                observer_update_into(A_s, B_s, L_s, z, eta_m, gamma_a, z_new, True)   # eq. (41)
            else:
                observer_update_into(A_s, B_s, L_s, z, v_m, gamma_a, z_new, False)
        for i in range(6):
            tau_out[k, i] = tau[i]
            tau_d[i] = tau[i] + dist[k, i]
        if plant_kind < 0:
            k += 1
            break
        # ocean current: NED velocity -> body frame, nu_c = J^-1 (v_c, 0)
        if current_ned[k, 0] != 0.0 or current_ned[k, 1] != 0.0 or current_ned[k, 2] != 0.0:
            for i in range(3):
                vec[i] = current_ned[k, i]
                vec[i + 3] = 0.0
            J_inv_times_into(eta, vec, nu_c)
            for i in range(3, 6):
                nu_c[i] = 0.0
        else:
            for i in range(6):
                nu_c[i] = 0.0
        plant_step_into(plant_kind, model_p, T, substeps, eta, nu, tau_d, nu_c, eta_next, nu_next, p_work)
        k += 1
        status = state_status(eta_next, nu_next)
        for i in range(6):
            eta_out[k, i] = eta_next[i]
            nu_out[k, i] = nu_next[i]
            eta[i] = eta_next[i]
            nu[i] = nu_next[i]
        if status != 0:
            break
    return k, status


@dataclass
class SimulationResult:
    """Recorded time series of one closed-loop run.

    Arrays have one row per sample k = 0..steps (tau, d, d_hat: 0..steps-1).
    Angles in rad, positions in m, velocities in m/s and rad/s, forces in N and N m.
    ``d_hat`` is the GESO's estimate of the input disturbance in the body frame,
    M J^-1(eta(k+1)) q1_hat [N, N m] (zero without observer; d itself with eq. (37)).
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    eta_d: np.ndarray
    eta_d_dot: np.ndarray
    eta_d_ddot: np.ndarray
    tau: np.ndarray
    d: np.ndarray
    d_hat: np.ndarray
    T: float
    plant: str
    K_P: np.ndarray
    K_D: np.ndarray
    observer: GESODesign | None
    steps: int
    diverged: bool
    message: str
    wall_seconds: float
    settings: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """eta - eta_d with angle errors wrapped to (-pi, pi]."""
        e = self.eta - self.eta_d
        e[:, 3:] = (e[:, 3:] + np.pi) % (2 * np.pi) - np.pi
        return e

    @property
    def nu_d(self) -> np.ndarray:
        """Reference body velocities nu_d = J^-1(eta_d) eta_d_dot."""
        out = np.empty_like(self.eta_d_dot)
        for k in range(len(out)):
            J_inv_times_into(self.eta_d[k], self.eta_d_dot[k], out[k])
        return out

    def metrics(self) -> dict:
        """Error and effort figures over the whole run (errors are |eta - eta_d|).

        For a diverged run, over the samples up to the last sound state.
        """
        stats = np.zeros(6)
        _error_statistics(self.eta, self.eta_d, stats)
        return {
            "max_position_error_m": float(stats[0]),
            "rms_position_error_m": float(stats[1]),
            "max_orientation_error_rad": stats[2:5].tolist(),
            "max_abs_tau": np.abs(self.tau).max(axis=0).tolist() if len(self.tau) else [0.0] * 6,
            "steps": int(self.steps),
            "simulation_seconds": float(self.steps * self.T),
            "diverged": bool(self.diverged),
        }


def simulate(reference, vehicle: VehicleParameters, *, plant: str = "euler", substeps: int = 10,
             law: str = "paper", prediction_iterations: int | None = None, prediction_substeps: int = 4,
             pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
             disturbance: Disturbance | None = None, disturbance_feedforward: bool = False,
             controller_vehicle: VehicleParameters | None = None, tail: float = 30.0,
             tau_max=None, noise_eta: np.ndarray | None = None, noise_nu: np.ndarray | None = None,
             current_ned: np.ndarray | None = None, eta0=None, nu0=None, realism=None,
             progress: bool | None = None) -> SimulationResult:
    """Simulate the closed loop along a reference trajectory.

    Parameters
    ----------
    reference
        A :class:`~auvtrack.planning.reference.Reference` (``T``, ``t``, ``eta``,
        ``eta_dot``, ``eta_ddot``), sampled at the controller's period T.
    vehicle : VehicleParameters
        The plant's vehicle.
    plant : {"euler", "rk4"}
        The paper's discrete model (26)-(27), or eq. (1) with RK4 under ZOH.
    substeps : int
        RK4 sub-steps per sampling interval.
    law, prediction_iterations, prediction_substeps, pd_eigenvalues, observer, disturbance_feedforward, tau_max
        Controller settings, see :func:`~auvtrack.control.settings.build_controller`.
    disturbance : Disturbance or None
        Input disturbance d(t) in the body frame [N, N m], held over each interval.
    controller_vehicle : VehicleParameters or None
        The model the controller believes in (default: the plant's).
    tail : float
        Time [s] simulated after the reference ends, holding its final rest state.
    noise_eta, noise_nu : ndarray (N, 6), optional
        Measurement noise added to eta and nu at each step.
    current_ned : ndarray (N, 3), optional
        Ocean current velocity in NED [m/s] at each step.
    eta0, nu0 : array_like, optional
        Initial state (default: the reference's first sample, at rest).
    realism : Realism, optional
        Model uncertainty, noise, saturation and current drawn from its seed
        (:mod:`auvtrack.sim.realism`); explicit arguments above take precedence.
    progress : bool, optional
        Progress bar for missions longer than :data:`PROGRESS_CHUNK` steps
        (default: only when standard error is a terminal).

    Returns
    -------
    SimulationResult
        ``diverged`` and ``message`` say if and when the loop stopped early.
    """
    if plant not in PLANT_KINDS:
        raise ConfigurationError(f"plant {plant!r} is unknown; allowed: {sorted(PLANT_KINDS)}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigurationError(f"substeps = {substeps!r}; allowed: an integer >= 1")
    if not (math.isfinite(tail) and tail >= 0):
        raise ConfigurationError(f"tail = {tail!r} s; allowed: a finite number >= 0")
    T = float(reference.T)
    n_tail = int(round(tail / T))
    N = len(reference.eta) - 1 + n_tail            # control steps
    if realism is not None:
        drawn = realize(realism, vehicle, N, T)
        controller_vehicle = controller_vehicle if controller_vehicle is not None else drawn.get("controller_vehicle")
        noise_eta = noise_eta if noise_eta is not None else drawn.get("noise_eta")
        noise_nu = noise_nu if noise_nu is not None else drawn.get("noise_nu")
        current_ned = current_ned if current_ned is not None else drawn.get("current_ned")
        tau_max = tau_max if tau_max is not None else drawn.get("tau_max")
    ctrl, design = build_controller(T, law=law, pd_eigenvalues=pd_eigenvalues, observer=observer,
                                    disturbance_feedforward=disturbance_feedforward, tau_max=tau_max,
                                    prediction_iterations=prediction_iterations,
                                    prediction_substeps=prediction_substeps)

    ref_eta, ref_dot, ref_ddot = _padded_reference(reference, n_tail)
    t = np.arange(N + 1) * T + float(reference.t[0])
    d = sample(disturbance, t[:-1])

    def grid(arr, name, cols):
        if arr is None:
            return np.zeros((N, cols))
        arr = np.asarray(arr, dtype=float)
        if arr.shape != (N, cols) or not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{name} must be a finite array of shape ({N}, {cols}), got shape {arr.shape}")
        return arr

    noise_eta, noise_nu = grid(noise_eta, "noise_eta", 6), grid(noise_nu, "noise_nu", 6)
    current = grid(current_ned, "current_ned", 3)
    eta_init = ref_eta[0].copy() if eta0 is None else np.asarray(eta0, dtype=float)
    nu_init = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float)
    for name, arr in (("eta0", eta_init), ("nu0", nu_init)):
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{name} must be 6 finite numbers, got {arr.tolist()}")
    check_pitch(eta_init[4])

    model_p = model_arrays(vehicle)
    model_c = model_arrays(controller_vehicle) if controller_vehicle is not None else model_p
    eta_out = np.empty((N + 1, 6))   # the loop fills rows 0..steps; only those are returned
    nu_out = np.empty((N + 1, 6))
    tau_out = np.empty((N, 6))
    dhat_out = np.empty((N, 6))
    start = time.perf_counter()
    # long missions run in chunks (the kernel continues from its state) so that a terminal shows progress
    chunk = N if N <= PROGRESS_CHUNK else PROGRESS_CHUNK
    z = np.zeros((ctrl.A_s.shape[0], 6))
    steps, status = 0, 0
    with (progress_bar(N, progress) if N > PROGRESS_CHUNK else contextlib.nullcontext(_NoBar())) as bar:
        for a in range(0, N, chunk):
            b = min(a + chunk, N)
            done, status = closed_loop_kernel(
                *ctrl, model_c, model_p, PLANT_KINDS[plant], int(substeps), ref_eta[a:b + 2], ref_dot[a:b + 2],
                d[a:b], noise_eta[a:b], noise_nu[a:b], current[a:b], eta_out[a].copy() if a else eta_init,
                nu_out[a].copy() if a else nu_init, z, a == 0, a * T, eta_out[a:b + 1], nu_out[a:b + 1],
                tau_out[a:b], dhat_out[a:b])
            steps = a + done
            bar.update(done)
            if status != 0:
                break
    wall = time.perf_counter() - start
    diverged = status != 0
    if diverged:
        # the last sound state, one step before the loop stopped
        e, v = eta_out[steps - 1], nu_out[steps - 1]
        message = (f"diverged at t = {t[steps]:.3f} s (step {steps}): {STATUS_TEXT[status]}; last sound state at "
                   f"t = {t[steps - 1]:.3f} s: eta = {np.array2string(e, precision=4)}, "
                   f"nu = {np.array2string(v, precision=4)}")
    else:
        message = STATUS_TEXT[0]
    s = slice(0, steps + 1)
    return SimulationResult(
        t=t[s], eta=eta_out[s], nu=nu_out[s], eta_d=ref_eta[s], eta_d_dot=ref_dot[s], eta_d_ddot=ref_ddot[s],
        tau=tau_out[:steps], d=d[:steps], d_hat=dhat_out[:steps], T=T, plant=plant, K_P=ctrl.K_P, K_D=ctrl.K_D,
        observer=design, steps=int(steps), diverged=diverged, message=message, wall_seconds=wall,
        settings={"law": law, "prediction_iterations": int(ctrl.pred_iters),
                  "prediction_substeps": int(prediction_substeps) if ctrl.pred_iters else 0,
                  "substeps": int(substeps), "pd_eigenvalues": repr(pd_eigenvalues),
                  "observer": repr(observer), "disturbance": repr(disturbance),
                  "disturbance_feedforward": bool(disturbance_feedforward), "tail_s": tail,
                  "tau_max": ctrl.tau_max.tolist(), "realism": str(realism) if realism is not None else "none"},
    )
