"""The closed-loop simulation engine.

One engine for every study: planner reference -> controller (+ observer) ->
plant -> recorded time series.  The loop (:func:`closed_loop_kernel`) is one
compiled function over preallocated arrays; :func:`simulate` validates the
settings once, samples disturbances, noise and currents on the time grid, runs
the loop and wraps the arrays in a :class:`SimulationResult`.

Per step k (paper sections IV-V):

1. measurement eta(k), nu(k) (plus optional noise);
2. eta(k+1) predicted from eq. (26);
3. gamma_bar(k) from the PD law with feed-forward, eq. (31);
4. gamma(k) = gamma_bar(k) - s(t) q1_hat(k) with the GESO (eq. (39), NOTES.md scaling),
   or gamma_bar(k) - J(eta(k+1)) M^-1 d(k) for a measurable disturbance (eq. (37));
5. tau(k) from the compensator, eq. (30), optionally saturated;
6. observer update, eq. (41), with the gamma that the applied tau realises;
7. plant step with tau(k) + d(k) held over the interval.

If the state stops being finite or becomes absurd, the loop stops at that step
and the result says when, why and in which state.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .computed_torque import (
    applied_gamma_into,
    computed_torque_into,
    pd_gains,
    pd_law_into,
    predict_eta_into,
)
from .disturbances import Disturbance, sample
from .dynamics import model_arrays
from .errors import ConfigurationError
from .geso import GESODesign, clutch, design_geso, observer_update_into
from .kinematics import J_inv_times_into, J_times_into
from .plants import PLANT_KINDS, WORK_ROWS, plant_step_into
from .sampled import LAWS, refine_torque_into, sampled_gains, sampled_law_into
from .vehicle import VehicleParameters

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
#: |cos(theta)| below which the Euler angles are treated as singular
PITCH_COS_LIMIT = 1.0e-3

STATUS_TEXT = {
    0: "completed",
    1: "state is not finite",
    2: f"state absurd (|position| > {POSITION_LIMIT:g} m or |nu| > {VELOCITY_LIMIT:g})",
    3: "pitch reached the Euler-angle singularity |theta| = 90 deg",
}


@njit(cache=True, error_model="numpy")
def closed_loop_kernel(model_c, model_p, plant_kind, T, substeps, eta_d, eta_d_dot, dist,
                       law, pred_iters, pred_substeps, K_P, K_D, observer_on, A_s, B_s, L_s, q_index, q_scale, clutch_q, clutch_eps,
                       feedforward_d, noise_eta, noise_nu, tau_max, current_ned,
                       eta0, nu0, eta_out, nu_out, tau_out, dhat_out):
    """Run the closed loop for N = len(dist) steps; return (steps done, status code).

    model_c is the controller's model, model_p the plant's (equal unless a study
    perturbs them).  eta_d and eta_d_dot have N + 2 rows (the controller needs
    eta_d(k+2)).  ``law`` 0 is the paper's PD law (31) with the GESO on eta (40);
    1 the sampling-consistent law of :mod:`auvtrack.sampled` with the GESO on the
    measured velocity.  Outputs: eta_out, nu_out (N + 1, 6), tau_out, dhat_out (N, 6).
    """
    N = dist.shape[0]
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
    z = np.zeros((n_obs, 6))
    z_new = np.empty((n_obs, 6))
    M_c = model_c.M
    eta_out[0, :] = eta
    nu_out[0, :] = nu
    # observer starts from the first measurement: x1 = eta(0), x2 = eta(1) predicted, q = 0
    if observer_on:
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
        t = k * T
        for i in range(6):
            eta_m[i] = eta[i] + noise_eta[k, i]
            nu_m[i] = nu[i] + noise_nu[k, i]
        predict_eta_into(T, eta_m, nu_m, eta1)                                  # eq. (26)
        if law == 0:
            pd_law_into(T, K_P, K_D, eta_m, eta1, eta_d[k], eta_d[k + 1], eta_d[k + 2], gamma)  # eq. (31)
        else:
            J_times_into(eta_m, nu_m, v_m)
            sampled_law_into(T, K_P, K_D, eta_m, v_m, eta_d[k], eta_d_dot[k], eta_d_dot[k + 1], gamma)
        if observer_on:
            s = clutch(t, clutch_q, clutch_eps)
            for i in range(6):
                vec[i] = z[q_index, i] / q_scale                                # q1_hat
                gamma[i] -= s * vec[i]                                           # eq. (39)
            J_inv_times_into(eta1, vec, vec2)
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
            J_times_into(eta1, vec, vec2)
            for i in range(6):
                gamma[i] -= vec2[i]                                              # eq. (37)
                dhat_out[k, i] = dist[k, i]
        else:
            for i in range(6):
                dhat_out[k, i] = 0.0
        computed_torque_into(model_c, T, eta_m, nu_m, eta1, gamma, zero6, tau, ct_work)  # eq. (30)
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
        ok = True
        for i in range(6):
            if not (math.isfinite(eta_next[i]) and math.isfinite(nu_next[i])):
                ok = False
        if not ok:
            status = 1
        elif (abs(eta_next[0]) > POSITION_LIMIT or abs(eta_next[1]) > POSITION_LIMIT
              or abs(eta_next[2]) > POSITION_LIMIT):
            status = 2
        else:
            for i in range(6):
                if abs(nu_next[i]) > VELOCITY_LIMIT:
                    status = 2
            if status == 0 and abs(math.cos(eta_next[4])) < PITCH_COS_LIMIT:
                status = 3
        for i in range(6):
            eta_out[k, i] = eta_next[i]
            nu_out[k, i] = nu_next[i]
            eta[i] = eta_next[i]
            nu[i] = nu_next[i]
        if status != 0:
            break
    return k, status


@dataclass(frozen=True)
class ObserverSettings:
    """The GESO of section V.

    Parameters
    ----------
    order : int
        m >= 1 (the paper: 4).
    eigenvalues : float or sequence
        Eigenvalues of A_e - L C_e, one value or m + 2 (the paper: real, |lambda| < 0.1).
    last_row : {"integrator", "paper"}
        Last block row of A_e (see :mod:`auvtrack.geso`).
    clutch_q, clutch_eps : float
        The clutch s(t) = sin^q(pi t / 2 eps) against peaking (the paper: 10, 6 s).
    """

    order: int = 4
    eigenvalues: object = (0.04, 0.05, 0.06, 0.07, 0.08, 0.09)
    last_row: str = "integrator"
    clutch_q: float = 10.0
    clutch_eps: float = 6.0

    def design(self, T: float, model: str = "position") -> GESODesign:
        if not (math.isfinite(self.clutch_q) and self.clutch_q > 0):
            raise ConfigurationError(f"clutch_q = {self.clutch_q!r}; allowed: a finite number > 0")
        if not (math.isfinite(self.clutch_eps) and self.clutch_eps >= 0):
            raise ConfigurationError(f"clutch_eps = {self.clutch_eps!r} s; allowed: a finite number >= 0")
        return design_geso(self.order, self.eigenvalues, T, self.last_row, model)


@dataclass
class SimulationResult:
    """Recorded time series of one closed-loop run.

    Arrays have one row per sample k = 0..steps (tau, d, d_hat: 0..steps-1).
    Angles in rad, positions in m, velocities in m/s and rad/s, forces in N and N m.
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
        """Error and effort figures over the whole run (errors are |eta - eta_d|)."""
        e = self.error
        pos = np.linalg.norm(e[:, :3], axis=1)
        return {
            "max_position_error_m": float(pos.max()),
            "rms_position_error_m": float(np.sqrt(np.mean(pos**2))),
            "max_orientation_error_rad": np.abs(e[:, 3:]).max(axis=0).tolist(),
            "max_abs_tau": np.abs(self.tau).max(axis=0).tolist() if len(self.tau) else [0.0] * 6,
            "steps": int(self.steps),
            "simulation_seconds": float(self.steps * self.T),
            "diverged": bool(self.diverged),
        }


def _dof_limits(values, name) -> np.ndarray:
    if values is None:
        return np.full(6, np.inf)
    arr = np.broadcast_to(np.asarray(values, dtype=float), (6,)).copy()
    if np.any(~(arr > 0)) or np.any(np.isnan(arr)):
        raise ConfigurationError(f"{name} = {np.asarray(values).tolist()}; allowed: numbers > 0 (inf for no limit)")
    return arr


def simulate(reference, vehicle: VehicleParameters, *, plant: str = "euler", substeps: int = 10,
             law: str = "paper", prediction_iterations: int | None = None, prediction_substeps: int = 4,
             pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
             disturbance: Disturbance | None = None, disturbance_feedforward: bool = False,
             controller_vehicle: VehicleParameters | None = None, tail: float = 30.0,
             tau_max=None, noise_eta: np.ndarray | None = None, noise_nu: np.ndarray | None = None,
             current_ned: np.ndarray | None = None, eta0=None, nu0=None) -> SimulationResult:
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
    law : {"paper", "sampled"}
        ``"paper"``: PD law (31) and the GESO on eta, eq. (40)-(41), as printed.
        ``"sampled"``: the sampling-consistent variant of :mod:`auvtrack.sampled`
        (PD on the ZOH double integrator, GESO on the measured velocity).
    prediction_iterations : int, optional
        With the sampled law: refine tau so that the controller's model, integrated
        over one interval by RK4 (``prediction_substeps`` sub-steps), reaches the
        commanded velocity (see :func:`auvtrack.sampled.refine_torque_into`).
        Default: 3 for the sampled law, 0 for the paper's.
    prediction_substeps : int
        RK4 sub-steps of that prediction.
    pd_eigenvalues
        Error-dynamics eigenvalues, see :func:`~auvtrack.computed_torque.pd_gains`.
    observer : ObserverSettings or None
        The GESO; None for PD alone.
    disturbance : Disturbance or None
        Input disturbance d(t) in the body frame [N, N m].
    disturbance_feedforward : bool
        Treat d as measurable and compensate it by eq. (37) (no observer).
    controller_vehicle : VehicleParameters or None
        The model the controller believes in (default: the plant's).
    tail : float
        Time [s] simulated after the reference ends, holding its final rest state.
    tau_max : float or sequence of 6, optional
        Actuator limits |tau_i| <= tau_max_i [N, N m].
    noise_eta, noise_nu : ndarray (N, 6), optional
        Measurement noise added to eta and nu at each step.
    current_ned : ndarray (N, 3), optional
        Ocean current velocity in NED [m/s] at each step.
    eta0, nu0 : array_like, optional
        Initial state (default: the reference's first sample, at rest).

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
    if observer is not None and disturbance_feedforward:
        raise ConfigurationError("disturbance_feedforward (eq. (37)) and an observer exclude each other; choose one")
    if law not in LAWS:
        raise ConfigurationError(f"law {law!r} is unknown; allowed: {sorted(LAWS)}")
    T = float(reference.T)
    K_P, K_D = pd_gains(pd_eigenvalues, T) if law == "paper" else sampled_gains(pd_eigenvalues, T)
    model_name = "position" if law == "paper" else "velocity"
    if prediction_iterations is None:
        prediction_iterations = 0 if law == "paper" else 3
    for name, value, low in (("prediction_iterations", prediction_iterations, 0),
                             ("prediction_substeps", prediction_substeps, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigurationError(f"{name} = {value!r}; allowed: an integer >= {low}")
    design = observer.design(T, model_name) if observer is not None else None

    n_tail = int(round(tail / T))
    ref_eta = np.vstack([reference.eta, np.repeat(reference.eta[-1:], n_tail + 2, axis=0)])
    zeros = np.zeros((n_tail + 2, 6))
    ref_dot = np.vstack([reference.eta_dot, zeros])
    ref_ddot = np.vstack([reference.eta_ddot, zeros])
    N = len(reference.eta) - 1 + n_tail            # control steps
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
    tau_lim = _dof_limits(tau_max, "tau_max")
    eta_init = ref_eta[0].copy() if eta0 is None else np.asarray(eta0, dtype=float)
    nu_init = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float)

    model_p = model_arrays(vehicle)
    model_c = model_arrays(controller_vehicle) if controller_vehicle is not None else model_p
    if design is not None:
        A_s, B_s, L_s, q, eps = design.A_s, design.B_s, design.L_s, observer.clutch_q, observer.clutch_eps
        q_index, q_scale = design.q_index, design.q_scale
    else:
        A_s, B_s, L_s, q, eps = np.zeros((3, 3)), np.zeros(3), np.zeros(3), 1.0, 0.0
        q_index, q_scale = 0, 1.0

    eta_out = np.full((N + 1, 6), np.nan)
    nu_out = np.full((N + 1, 6), np.nan)
    tau_out = np.full((N, 6), np.nan)
    dhat_out = np.full((N, 6), np.nan)
    start = time.perf_counter()
    steps, status = closed_loop_kernel(
        model_c, model_p, PLANT_KINDS[plant], T, int(substeps), ref_eta, ref_dot, d, LAWS[law],
        int(prediction_iterations), int(prediction_substeps), K_P, K_D,
        design is not None, A_s, B_s, L_s, int(q_index), float(q_scale), float(q), float(eps),
        bool(disturbance_feedforward),
        noise_eta, noise_nu, tau_lim, current, eta_init, nu_init, eta_out, nu_out, tau_out, dhat_out)
    wall = time.perf_counter() - start
    diverged = status != 0
    if diverged:
        e = eta_out[steps]
        v = nu_out[steps]
        message = (f"diverged at t = {t[steps]:.3f} s (step {steps}): {STATUS_TEXT[status]}; "
                   f"eta = {np.array2string(e, precision=4)}, nu = {np.array2string(v, precision=4)}")
    else:
        message = STATUS_TEXT[0]
    s = slice(0, steps + 1)
    return SimulationResult(
        t=t[s], eta=eta_out[s], nu=nu_out[s], eta_d=ref_eta[s], eta_d_dot=ref_dot[s], eta_d_ddot=ref_ddot[s],
        tau=tau_out[:steps], d=d[:steps], d_hat=dhat_out[:steps], T=T, plant=plant, K_P=K_P, K_D=K_D,
        observer=design, steps=int(steps), diverged=diverged, message=message, wall_seconds=wall,
        settings={"law": law, "prediction_iterations": int(prediction_iterations),
                  "prediction_substeps": int(prediction_substeps), "substeps": int(substeps), "pd_eigenvalues": repr(pd_eigenvalues),
                  "observer": repr(observer), "disturbance": repr(disturbance),
                  "disturbance_feedforward": bool(disturbance_feedforward), "tail_s": tail},
    )
