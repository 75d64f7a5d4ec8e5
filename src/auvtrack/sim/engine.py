"""The closed-loop simulation engine.

One engine for every study: planner reference -> controller (+ observer) ->
plant -> recorded time series.  The loop (:func:`closed_loop_kernel`) is a
compiled function over preallocated arrays; :func:`simulate` validates the
settings once, samples disturbances, noise and currents on the time grid, runs
the loop and wraps the arrays in a :class:`SimulationResult`.

Per step k: measurement eta(k), nu(k) (plus optional noise); the control step
of sections IV-V (:func:`auvtrack.control.step.control_step`, the same compiled
step the real-time API runs); the plant step with tau(k) + d(k) held over the
interval (:func:`auvtrack.plants.plant_step`).  The control law, the observer and
the plant are registered parts, chosen by name.

If the state stops being finite or becomes absurd, the loop stops at that step
and the result says when, why and in which state.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from auvtrack.compiled import compile_notice, is_compiled
from auvtrack.control.actuators import ThrusterSettings, controller_drive
from auvtrack.control.observers import observer_state
from auvtrack.control.observers.geso import GESODesign
from auvtrack.control.settings import ObserverSettings, build_controller, default_law
from auvtrack.control.step import control_start, control_step, control_work
from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.integrators import plant_work
from auvtrack.model.kinematics import J_inv_times_into, check_pitch, trig_into, wrap_angle
from auvtrack.model.vehicle import VehicleParameters
from auvtrack.plants import PLANTS, plant_step
from auvtrack.plants.thrusters import DirectInput, apply_actuators, build_thruster_plant
from auvtrack.plants.torpedo import body_current_into
from auvtrack.sim.disturbances import Disturbance, sample
from auvtrack.sim.realism import realize
from auvtrack.sim.sensing import navigation_record, sense, sense_end, sense_start

__all__ = [
    "ObserverSettings",
    "SimulationResult",
    "simulate",
    "prepare_run",
    "PreparedRun",
    "closed_loop_kernel",
    "STATUS_TEXT",
    "POSITION_LIMIT",
    "VELOCITY_LIMIT",
    "TRACKING_ANGLE_LIMIT",
    "LOST_POSITION_M",
    "check_lost_position",
    "loop_is_compiled",
    "lost_reason",
]

#: |position| [m] and |nu| [m/s, rad/s] beyond which a run counts as diverged
POSITION_LIMIT = 1.0e6
VELOCITY_LIMIT = 1.0e3
#: missions longer than this many steps run in chunks, with a progress bar on a terminal
PROGRESS_CHUNK = 500_000
#: rows of 6 of the loop's own scratch (state, measurement, plant input and output)
LOOP_WORK_ROWS = 11
#: compilation of the closed loop for a new combination of parts on a 2-core machine (benchmarks/bench_compile.py):
#: seconds with the shared parts (model, plant, control step) in numba's cache, more on an empty cache
COMPILE_SECONDS = "5-20 s"
#: largest attitude error [rad] of a run that still tracks its reference: beyond it (57 deg) the run
#: has lost track, even if its state stayed finite (a path too steep for the vehicle gave 3 rad)
TRACKING_ANGLE_LIMIT = 1.0
#: default bound [m] on the position error |p - p_d| of a run that still tracks: beyond it the run has
#: lost track (the default ``lost_position_m`` of a benchmark suite, :mod:`auvtrack.studies.benchmark`).
#: 15 N of thrust on the paper's mission leaves the vehicle 68 m behind its reference with its attitude
#: error within 0.62 rad: the attitude bound alone reported that run as fine
LOST_POSITION_M = 10.0
#: |cos(theta)| below which the Euler angles are treated as singular
PITCH_COS_LIMIT = 1.0e-3
_PITCH_ANGLE_LIMIT = math.acos(PITCH_COS_LIMIT)  # |theta - n pi| beyond which |cos theta| < PITCH_COS_LIMIT

STATUS_TEXT = {
    0: "completed",
    1: "state is not finite",
    2: f"state absurd (|position| > {POSITION_LIMIT:g} m or |nu| > {VELOCITY_LIMIT:g})",
    3: "pitch reached the Euler-angle singularity |theta| = 90 deg",
}


def check_lost_position(value, field: str = "lost_position_m") -> float:
    """``value`` as the bound [m] on the position error of a run that tracks: a number > 0 (``inf``: none).

    Raises
    ------
    ConfigurationError
        Naming ``field`` (a keyword, or the flag ``--lost-position``), for anything else.
    """
    if not isinstance(value, bool):
        with contextlib.suppress(TypeError, ValueError):
            bound = float(value)
            if bound > 0:                      # NaN fails the comparison
                return bound
    raise ConfigurationError(field=field, value=value, allowed="a position error [m] > 0 (inf: never lost by "
                                                               "its position)")


def lost_reason(metrics: dict, lost_position_m: float = LOST_POSITION_M) -> str:
    """Why the run of these :meth:`SimulationResult.metrics` lost track, in words ('' if it did not).

    Its largest position error beyond ``lost_position_m``, its largest attitude error beyond
    :data:`TRACKING_ANGLE_LIMIT`, or both; for a run that diverged, the figures up to its
    last sound state.
    """
    if not metrics.get("tracking_lost"):
        return ""
    m = metrics.get("errors_until_divergence", metrics)
    position, attitude = m["max_position_error_m"], max(m["max_orientation_error_rad"])
    parts = []
    if position > lost_position_m:
        parts.append(f"the position error reached {position:.3g} m (> {lost_position_m:g} m)")
    if attitude > TRACKING_ANGLE_LIMIT:
        parts.append(f"an attitude error reached {attitude:.3g} rad (> {TRACKING_ANGLE_LIMIT:g} rad)")
    return " and ".join(parts) or "tracking lost"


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


def _padded_reference(reference, n_tail: int, n_hold: int = 0):
    """eta_d, its rates and accelerations after n_hold rest samples at the first one, extended by n_tail + 2
    rest samples at the last (cached per reference).

    Studies run the same reference many times (Monte Carlo); the padded copies are
    made once.  The cache holds the reference itself, so its id cannot be reused.
    """
    key = (id(reference), n_tail, n_hold)
    hit = _PADDED.get(key)
    if hit is not None and hit[0] is reference:
        return hit[1]
    zeros, before = np.zeros((n_tail + 2, 6)), np.zeros((n_hold, 6))
    arrays = (np.vstack([np.repeat(reference.eta[:1], n_hold, axis=0), reference.eta,
                         np.repeat(reference.eta[-1:], n_tail + 2, axis=0)]),
              np.vstack([before, reference.eta_dot, zeros]), np.vstack([before, reference.eta_ddot, zeros]))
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


@njit(cache=True, error_model="numpy", forceinline=True)
def state_status(eta, nu):
    """0 if the state is sound, else the code of :data:`STATUS_TEXT`."""
    sound = abs(eta[4]) <= _PITCH_ANGLE_LIMIT  # the common case in few comparisons (NaN fails each one)
    for i in range(3):
        sound = sound and abs(eta[i]) <= POSITION_LIMIT and abs(eta[i + 3]) < math.inf
    for i in range(6):
        sound = sound and abs(nu[i]) <= VELOCITY_LIMIT
    if sound:
        return 0
    for i in range(6):
        if not (math.isfinite(eta[i]) and math.isfinite(nu[i])):
            return 1
    for i in range(3):
        if abs(eta[i]) > POSITION_LIMIT:
            return 2
    for i in range(6):
        if abs(nu[i]) > VELOCITY_LIMIT:
            return 2
    theta = eta[4]                            # |cos theta| < PITCH_COS_LIMIT, without the cosine
    if abs(theta - math.pi * np.rint(theta / math.pi)) > _PITCH_ANGLE_LIMIT:
        return 3
    return 0


@njit(cache=True, error_model="numpy", _nrt=False)
def closed_loop_kernel(ctl, model_c, plant, actp, model_p, reference, inputs, state0, z, start_observer, t0, outputs,
                       work, nav):
    """Run the closed loop for N = len(d) steps; return (steps done, status code).

    Parameters
    ----------
    ctl : Controller
        The packed controller (:func:`~auvtrack.control.settings.build_controller`).
    model_c, model_p : ModelArrays
        The controller's model and the plant's (equal unless a study perturbs them).
    plant : tuple
        The record of a registered plant (:mod:`auvtrack.plants`).
    actp : tuple
        The plant's actuators (:mod:`auvtrack.plants.thrusters`): the generalized force
        as it is, or thrusters driven by the controller's pulse widths.
    reference : (eta_d, eta_d_dot)
        N + 2 rows each (the controller needs eta_d(k+2)).
    inputs : (d, noise_eta, noise_nu, current_ned)
        Per step: input disturbance [N, N m], measurement noise, ocean current in NED [m/s] (N rows).
    state0 : (eta0, nu0)
        The initial state.
    z : ndarray
        Observer state, started from the first measurement if ``start_observer``.
    t0 : float
        Time since the observer started (for the clutch).
    outputs : (eta, nu, tau, d_hat, thrust, pwm)
        eta, nu (N + 1, 6), tau, d_hat (N, 6); thrust [N] and pwm [us] (N, n) of the n
        thrusters (n = 0 without).  tau is the generalized force the vehicle received
        (without d).
    work : (control work, plant work, loop work, thrust state)
        Scratch (:func:`~auvtrack.control.step.control_work`, :func:`~auvtrack.model.integrators.plant_work`,
        :data:`LOOP_WORK_ROWS` rows of 6) and the plant's thrust per thruster (n).
    nav : None or a navigation record
        What the controller measures (:mod:`auvtrack.sim.sensing`): None, the state plus
        noise_eta, noise_nu; a record (:func:`~auvtrack.sim.sensing.navigation_record`), the
        navigation filter's estimate, made from its sensors' measurements of the true state.

    Notes
    -----
    Compiled without numba's reference counting (``_nrt=False``): the loop allocates
    nothing (every buffer comes from the caller, who keeps the arrays alive), so
    the atomic reference counts numba would otherwise keep on every array view and
    record field in every step are not needed; they cost about half the step.
    """
    eta_d, eta_d_dot = reference
    dist, noise_eta, noise_nu, current_ned = inputs
    eta_out, nu_out, tau_out, dhat_out, thrust_out, pwm_out = outputs
    N = dist.shape[0]
    noisy = False                             # any measurement noise in this run (else it is skipped)
    for k in range(N):
        for i in range(6):
            if noise_eta[k, i] != 0.0 or noise_nu[k, i] != 0.0:
                noisy = True
    law, obs, tau_max, act = ctl              # taken out once: see control_work
    T = law.T
    c_work, p_work, buf, f_plant = work
    pwm_cmd = c_work[6][2]                    # the pulse widths the control step sends (no thrusters: none)
    eta, nu, eta_m, nu_m, tau_d, nu_c = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5]
    vec, eta_next, nu_next, c_true, no_extra = buf[6], buf[7], buf[8], buf[9], buf[10]
    c_measured = c_work[5]                    # the control step's trig() of the measured eta
    for i in range(6):
        eta[i] = state0[0][i]
        nu[i] = state0[1][i]
    for i in range(6):
        eta_out[0, i] = eta[i]
        nu_out[0, i] = nu[i]
    if start_observer:
        sense_start(nav, eta, nu, noise_eta[0], noise_nu[0], eta_m, nu_m)
        control_start(law, obs, z, eta_m, nu_m, c_work)
    status = 0
    k = 0
    while k < N:
        measured_eta, measured_nu, true_angles = sense(nav, k, eta, nu, noise_eta[k], noise_nu[k], noisy, eta_m, nu_m)
        tau = tau_out[k]
        control_step(law, obs, tau_max, act, model_c, z, t0 + k * T, measured_eta, measured_nu, eta_d[k:k + 3],
                     eta_d_dot[k:k + 3], dist[k], no_extra, tau, dhat_out[k], c_work)
        apply_actuators(actp, t0 + k * T, tau, pwm_cmd, dist[k], tau_d, thrust_out[k], f_plant)
        for i in range(pwm_out.shape[1]):
            pwm_out[k, i] = pwm_cmd[i]
        # ocean current: NED velocity -> body frame, nu_c = J^-1 (v_c, 0)
        if current_ned[k, 0] != 0.0 or current_ned[k, 1] != 0.0 or current_ned[k, 2] != 0.0:
            body_current_into(eta, current_ned[k], vec, nu_c)
        else:
            for i in range(6):
                nu_c[i] = 0.0
        if true_angles:
            c = c_measured                    # the measured angles are the true ones: their sines and cosines too
        else:
            trig_into(eta, c_true)
            c = c_true
        plant_step(plant, model_p, c, eta, nu, tau_d, nu_c, eta_next, nu_next, p_work)
        k += 1
        status = state_status(eta_next, nu_next)
        for i in range(6):
            eta_out[k, i] = eta_next[i]
            nu_out[k, i] = nu_next[i]
        eta, eta_next = eta_next, eta         # the new state is eta(k+1); the old buffer takes the next
        nu, nu_next = nu_next, nu
        if status != 0:
            break
    if status == 0:
        sense_end(nav, k, eta, nu, eta_m, nu_m)
    return k, status


@dataclass
class SimulationResult:
    """Recorded time series of one closed-loop run.

    Arrays have one row per sample k = 0..steps (tau, d, d_hat: 0..steps-1).
    Angles in rad, positions in m, velocities in m/s and rad/s, forces in N and N m.
    ``d_hat`` is the GESO's estimate of the input disturbance in the body frame,
    M J^-1(eta(k+1)) q1_hat [N, N m] (zero without observer; d itself with eq. (37)).
    For a vehicle with thrusters, ``thrust`` [N] and ``pwm`` [us] (steps, n) are each
    thruster's mean thrust over the interval and its commanded pulse width, and ``tau``
    is the generalized force they produced, B thrust.  After a start hold
    (``simulate(start_hold=...)``) the arrays hold the mission from t = 0 and ``hold``
    the hold's figures (its seconds, whether the run diverged in it, its largest
    errors, the disturbance estimate the mission starts with); empty without a hold.
    With navigation in the loop (``simulate(navigation=...)``), ``eta_hat``, ``nu_hat``
    (one row per sample) are the estimate the controller flew on, ``nav_std`` the std
    of the filter's error state (dp, dv in NED, dtheta in the body frame, the biases,
    the compass error: :mod:`auvtrack.navigation.ekf`) and ``nis`` the normalized
    innovations of the AHRS, depth, DVL and USBL per step (NaN: no measurement); all
    empty (zero rows) without.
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
    thrust: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    pwm: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    thruster_names: list = field(default_factory=list)
    hold: dict = field(default_factory=dict)
    eta_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    nu_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    nav_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 16)))
    nis: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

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

    def metrics(self, lost_position_m: float = LOST_POSITION_M) -> dict:
        """Error and effort figures over the whole run (errors are |eta - eta_d|).

        Parameters
        ----------
        lost_position_m : float
            Bound [m] on the position error norm |p - p_d| (default :data:`LOST_POSITION_M`):
            beyond it the run has lost track; ``inf``: the position error never decides.

        Returns
        -------
        dict
            ``tracking_lost``: the position error norm exceeded ``lost_position_m``, or an
            attitude error exceeded :data:`TRACKING_ANGLE_LIMIT`; ``tracking_lost_at_s``: the
            first time either did [s] (None if never).  ``failed``: the run diverged or lost
            track.  No sample is skipped silently: a run that diverged, or has samples that are
            not finite, has its errors as +inf (null in JSON: it did not track); the figures
            over its ``sound_samples`` of ``samples`` are kept apart in
            ``errors_until_divergence``.  ``start_hold``: the figures of the hold before
            the mission (:attr:`hold`), when there was one; the other figures are the mission's.

        Raises
        ------
        ConfigurationError
            If ``lost_position_m`` is not a number > 0.
        """
        bound = check_lost_position(lost_position_m)
        stats = np.zeros(6)
        _error_statistics(self.eta, self.eta_d, stats)
        attitude_lost = bool(max(stats[2:5]) > TRACKING_ANGLE_LIMIT)
        position_lost = bool(stats[0] > bound)
        lost_at = None
        if attitude_lost or position_lost:
            beyond = np.zeros(len(self.t), dtype=bool)
            with np.errstate(invalid="ignore", over="ignore"):
                if attitude_lost:
                    angles = self.eta[:, 3:] - self.eta_d[:, 3:]
                    beyond |= np.abs((angles + np.pi) % (2 * np.pi) - np.pi).max(axis=1) > TRACKING_ANGLE_LIMIT
                if position_lost:
                    beyond |= np.linalg.norm(self.eta[:, :3] - self.eta_d[:, :3], axis=1) > bound
            lost_at = float(self.t[np.argmax(beyond)])
        lost = attitude_lost or position_lost
        sound, samples = int(stats[5]), int(self.eta.shape[0])
        errors = {"max_position_error_m": float(stats[0]), "rms_position_error_m": float(stats[1]),
                  "max_orientation_error_rad": stats[2:5].tolist()}
        broken = bool(self.diverged) or sound < samples
        with np.errstate(over="ignore", invalid="ignore"):
            max_tau = np.abs(self.tau).max(axis=0).tolist() if len(self.tau) else [0.0] * 6
        out = {
            **({"max_position_error_m": math.inf, "rms_position_error_m": math.inf,
                "max_orientation_error_rad": [math.inf] * 3} if broken else errors),
            "max_abs_tau": max_tau,
            "steps": int(self.steps),
            "simulation_seconds": float(self.steps * self.T),
            "diverged": bool(self.diverged),
            "tracking_lost": lost,
            "tracking_lost_at_s": lost_at,
            "failed": bool(self.diverged) or lost or sound < samples,
            "sound_samples": sound,
            "samples": samples,
        }
        if broken:
            out["errors_until_divergence"] = errors
        if self.hold:
            out["start_hold"] = dict(self.hold)
        if len(self.eta_hat):
            out["navigation"] = self.navigation_metrics()
        return out

    def navigation_metrics(self) -> dict:
        """The estimate against the truth: largest and RMS position error, largest heading and velocity error,
        and the measurements the filter's gate rejected, per sensor (empty without navigation)."""
        if not len(self.eta_hat):
            return {}
        from scipy.stats import chi2

        with np.errstate(invalid="ignore", over="ignore"):
            pos = np.linalg.norm(self.eta[:, :3] - self.eta_hat[:, :3], axis=1)
            yaw = np.abs((self.eta[:, 5] - self.eta_hat[:, 5] + np.pi) % (2 * np.pi) - np.pi)
            vel = np.linalg.norm(self.nu[:, :3] - self.nu_hat[:, :3], axis=1)
        finite = np.isfinite(pos)
        gate = self.settings.get("navigation_gate") or 0.999
        rejected, measured = {}, {}
        for i, (name, dim) in enumerate({"ahrs": 3, "depth": 1, "dvl": 3, "usbl": 3}.items()):
            v = self.nis[:, i]
            v = v[np.isfinite(v)]
            measured[name] = int(len(v))
            rejected[name] = int(np.sum(v > chi2.ppf(gate, dim)))      # what the filter's gate refused
        return {"max_position_estimate_error_m": float(pos[finite].max()) if finite.any() else math.inf,
                "rms_position_estimate_error_m": float(np.sqrt(np.mean(pos[finite] ** 2))) if finite.any()
                else math.inf,
                "max_heading_estimate_error_rad": float(np.nanmax(yaw)) if finite.any() else math.inf,
                "max_velocity_estimate_error_m_s": float(np.nanmax(vel)) if finite.any() else math.inf,
                "measurements": measured, "rejected": rejected}

    @property
    def tracking_lost(self) -> bool:
        """Whether the run lost track under the default bounds (:meth:`metrics`: the position error beyond
        :data:`LOST_POSITION_M`, or an attitude error beyond :data:`TRACKING_ANGLE_LIMIT`), diverged or not."""
        return self.metrics()["tracking_lost"]


def _read_only(*arrays) -> tuple:
    """Read-only views of the inputs: the compiled loop sees one array type, whoever made the arrays.

    numba types a read-only array apart from a writable one; passing every input
    read-only (a view, no copy) keeps the loop to one compiled version.
    """
    views = []
    for a in arrays:
        v = np.ascontiguousarray(a, dtype=float).view()
        v.setflags(write=False)
        views.append(v)
    return tuple(views)


def _gains(law) -> tuple[np.ndarray, np.ndarray]:
    """(K_P, second gain: K_D or K_v) of a law record; NaN for a law without them."""
    nan = np.full(6, np.nan)
    first = getattr(law, "K_P", nan)
    second = getattr(law, "K_D", getattr(law, "K_v", nan))
    return np.asarray(first, dtype=float), np.asarray(second, dtype=float)


class PreparedRun(NamedTuple):
    """What :func:`simulate` hands the compiled loop, built and checked once (:func:`prepare_run`)."""

    ctrl: Any
    design: GESODesign | None
    law: str
    plant_record: Any
    actp: Any
    model_c: Any
    model_p: Any
    ref_eta: np.ndarray
    ref_dot: np.ndarray
    ref_ddot: np.ndarray
    t: np.ndarray
    d: np.ndarray
    noise_eta: np.ndarray
    noise_nu: np.ndarray
    current: np.ndarray
    eta0: np.ndarray
    nu0: np.ndarray
    nav: Any
    N: int
    n_hold: int
    T: float


def prepare_run(reference, vehicle: VehicleParameters, *, plant: str = "euler", substeps: int = 10,
                law: str | None = None, prediction_iterations: int | None = None, prediction_substeps: int = 4,
                pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
                disturbance: Disturbance | None = None, disturbance_feedforward: bool = False,
                controller_vehicle: VehicleParameters | None = None, tail: float = 30.0,
                tau_max=None, noise_eta: np.ndarray | None = None, noise_nu: np.ndarray | None = None,
                current_ned: np.ndarray | None = None, eta0=None, nu0=None, realism=None,
                thrusters: ThrusterSettings | None = None, law_settings: dict | None = None, start_hold: float = 0.0,
                navigation=None) -> PreparedRun:
    """Check the settings of :func:`simulate` (the same keywords, without ``progress``) and build its loop's inputs:
    the controller, the models, the plant and its actuators, the padded reference, the sampled disturbance,
    noise and current on the run's N steps (the hold's, then the mission's), the initial state.

    The environments of :mod:`auvtrack.gym` build their episodes with it, so that an episode and
    :func:`simulate` start from the same inputs.

    Raises
    ------
    ConfigurationError
        As :func:`simulate`.
    """
    plant_kind = PLANTS.get(plant)
    law = default_law(plant) if law is None else law
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigurationError(f"substeps = {substeps!r}; allowed: an integer >= 1", field="substeps")
    if not (math.isfinite(tail) and tail >= 0):
        raise ConfigurationError(f"tail = {tail!r} s; allowed: a finite number >= 0", field="tail")
    if isinstance(start_hold, bool) or not isinstance(start_hold, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(start_hold) and start_hold >= 0):
        raise ConfigurationError(f"start_hold = {start_hold!r} s; allowed: a finite number >= 0", field="start_hold")
    T = float(reference.T)
    n_tail = int(round(tail / T))
    n_hold = int(round(start_hold / T))
    N = n_hold + len(reference.eta) - 1 + n_tail   # control steps: the hold, the mission, its tail
    if realism is not None:
        drawn = realize(realism, vehicle, N, T)
        controller_vehicle = controller_vehicle if controller_vehicle is not None else drawn.get("controller_vehicle")
        noise_eta = noise_eta if noise_eta is not None else drawn.get("noise_eta")
        noise_nu = noise_nu if noise_nu is not None else drawn.get("noise_nu")
        current_ned = current_ned if current_ned is not None else drawn.get("current_ned")
        tau_max = tau_max if tau_max is not None else drawn.get("tau_max")
    believed = controller_vehicle if controller_vehicle is not None and vehicle.thrusters else vehicle
    drive = controller_drive(believed, thrusters, T, tau_max)      # the controller's model of the thrusters
    if vehicle.thrusters:
        thrusters = ThrusterSettings() if thrusters is None else thrusters
        actp = build_thruster_plant(vehicle, T, thrusters.voltage, thrusters.faults)
    else:
        actp = DirectInput()
    ctrl, design = build_controller(T, law=law, pd_eigenvalues=pd_eigenvalues, observer=observer,
                                    disturbance_feedforward=disturbance_feedforward, tau_max=tau_max,
                                    prediction_iterations=prediction_iterations,
                                    prediction_substeps=prediction_substeps, actuators=drive,
                                    law_settings=law_settings)

    ref_eta, ref_dot, ref_ddot = _padded_reference(reference, n_tail, n_hold)
    t = (np.arange(N + 1) - n_hold) * T + float(reference.t[0])
    d = sample(disturbance, t[:-1])

    def grid(arr, name, cols):
        if arr is None:
            return np.zeros((N, cols))
        arr = np.asarray(arr, dtype=float)
        if arr.shape != (N, cols) or not np.all(np.isfinite(arr)):
            steps = f"{N} steps: {n_hold} of the start hold, then {N - n_hold}" if n_hold else f"{N} steps"
            raise ConfigurationError(f"{name} must be a finite array of shape ({N}, {cols}) ({steps}), got shape "
                                     f"{arr.shape}", field=name)
        return arr

    noise_eta, noise_nu = grid(noise_eta, "noise_eta", 6), grid(noise_nu, "noise_nu", 6)
    current = grid(current_ned, "current_ned", 3)
    eta_init = ref_eta[0].copy() if eta0 is None else np.asarray(eta0, dtype=float)
    nu_init = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float)
    for name, arr in (("eta0", eta_init), ("nu0", nu_init)):
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{name} must be 6 finite numbers, got {arr.tolist()}", field=name)
    check_pitch(eta_init[4])
    nav = None
    if navigation is not None:
        from auvtrack.navigation.loop import Navigation, build_filter
        from auvtrack.navigation.sensors import realize as realize_sensors

        if not isinstance(navigation, Navigation):
            raise ConfigurationError(f"navigation = {navigation!r}; allowed: a Navigation (sensors, filter, seed) "
                                     "or None", field="navigation")
        if np.any(noise_eta) or np.any(noise_nu):
            raise ConfigurationError("measurement noise and navigation exclude each other: with navigation the "
                                     "controller measures through its sensors; allowed: one of them",
                                     field="navigation")
        nav_filter = build_filter(navigation.suite, navigation.filter, T, float(vehicle.gravity))
        nav = navigation_record(nav_filter, realize_sensors(navigation.suite, N + 1, T, navigation.seed,
                                                            nav_filter.initial_std), N + 1)

    model_p = model_arrays(vehicle)
    model_c = model_arrays(controller_vehicle) if controller_vehicle is not None else model_p
    plant_record = plant_kind.build(T, int(substeps))
    return PreparedRun(ctrl, design, law, plant_record, actp, model_c, model_p, ref_eta, ref_dot, ref_ddot, t, d,
                       noise_eta, noise_nu, current, eta_init, nu_init, nav, N, n_hold, T)


def _loop_buffers(ctrl, d, noise_eta, noise_nu, current, ref_eta, ref_dot, N: int, n_thr: int) -> tuple:
    """(outputs, observer state, inputs, reference rows, work) of a run of N steps with n_thr thrusters."""
    outputs = (np.empty((N + 1, 6)), np.empty((N + 1, 6)), np.empty((N, 6)), np.empty((N, 6)), np.zeros((N, n_thr)),
               np.zeros((N, n_thr)))    # eta, nu (the loop fills rows 0..steps), tau, d_hat, thrust, pwm
    work = (control_work(ctrl.actuators), plant_work(), np.zeros((LOOP_WORK_ROWS, 6)), np.zeros(n_thr))
    return (outputs, observer_state(ctrl.observer), _read_only(d, noise_eta, noise_nu, current),
            _read_only(ref_eta, ref_dot), work)


def _chunk_arguments(ctrl, model_c, plant_record, actp, model_p, reference_rows, inputs, state0, z, a: int, b: int,
                     T: float, outputs, work, nav) -> tuple:
    """The arguments of :func:`closed_loop_kernel` for the steps a..b-1 of a run."""
    return (ctrl, model_c, plant_record, actp, model_p, tuple(r[a:b + 2] for r in reference_rows),
            tuple(x[a:b] for x in inputs), state0, z, a == 0, a * T,
            tuple(o[a:b + 1] if i < 2 else o[a:b] for i, o in enumerate(outputs)), work, nav)


def loop_is_compiled(reference, vehicle: VehicleParameters, **kwargs) -> bool:
    """Whether :func:`simulate` with these arguments finds its closed loop compiled (in this process or numba's
    cache), without running it (:func:`~auvtrack.compiled.is_compiled`)."""
    p = prepare_run(reference, vehicle, **{k: v for k, v in kwargs.items() if k != "progress"})
    outputs, z, inputs, reference_rows, work = _loop_buffers(p.ctrl, p.d, p.noise_eta, p.noise_nu, p.current,
                                                             p.ref_eta, p.ref_dot, p.N, len(vehicle.thrusters))
    args = _chunk_arguments(p.ctrl, p.model_c, p.plant_record, p.actp, p.model_p, reference_rows, inputs,
                            _read_only(p.eta0, p.nu0), z, 0, min(p.N, PROGRESS_CHUNK), p.T, outputs, work,
                            p.nav)
    return is_compiled(closed_loop_kernel, args)


def simulate(reference, vehicle: VehicleParameters, *, plant: str = "euler", substeps: int = 10,
             law: str | None = None, prediction_iterations: int | None = None, prediction_substeps: int = 4,
             pd_eigenvalues=0.95, observer: ObserverSettings | None = None,
             disturbance: Disturbance | None = None, disturbance_feedforward: bool = False,
             controller_vehicle: VehicleParameters | None = None, tail: float = 30.0,
             tau_max=None, noise_eta: np.ndarray | None = None, noise_nu: np.ndarray | None = None,
             current_ned: np.ndarray | None = None, eta0=None, nu0=None, realism=None,
             thrusters: ThrusterSettings | None = None, progress: bool | None = None,
             law_settings: dict | None = None, start_hold: float = 0.0, navigation=None) -> SimulationResult:
    """Simulate the closed loop along a reference trajectory.

    Parameters
    ----------
    reference
        A :class:`~auvtrack.planning.reference.Reference` (``T``, ``t``, ``eta``,
        ``eta_dot``, ``eta_ddot``), sampled at the controller's period T.
    vehicle : VehicleParameters
        The plant's vehicle.
    plant : str
        A registered plant (:data:`auvtrack.plants.PLANTS`): ``"euler"``, the
        paper's discrete model (26)-(27), or ``"rk4"``, eq. (1) with RK4 under ZOH.
    law : str, optional
        A registered control law (:data:`auvtrack.control.laws.LAWS`); default
        by plant (:func:`~auvtrack.control.settings.default_law`): ``"paper"``
        on the Euler plant, ``"sampled"`` on a continuous one.
    substeps : int
        RK4 sub-steps per sampling interval.
    prediction_iterations, prediction_substeps, pd_eigenvalues, observer, disturbance_feedforward, tau_max, law_settings
        Controller settings, see :func:`~auvtrack.control.settings.build_controller`.
    disturbance : Disturbance or None
        Input disturbance d(t) in the body frame [N, N m], held over each interval.
    controller_vehicle : VehicleParameters or None
        The model the controller believes in (default: the plant's).
    tail : float
        Time [s] simulated after the reference ends, holding its final rest state.
    start_hold : float
        Time [s] the vehicle holds its start pose under control before the mission
        starts (default 0: the controller and the observer engage at t = 0).  The
        hold runs from t = -start_hold with the reference at rest at its first
        sample, under the same disturbance d(t), current, noise and model as the
        mission; the observer (and its clutch) start with it, so the mission begins
        with the standing disturbance (a net buoyancy the model does not know, a
        current) already estimated, as a vehicle that station-keeps at its launch
        point before it is tasked.  The result holds the mission (t >= 0); the
        hold's figures are in ``SimulationResult.hold`` and ``metrics()["start_hold"]``.
        A run that diverges during the hold returns the hold's rows (t < 0).
    noise_eta, noise_nu : ndarray (N, 6), optional
        Measurement noise added to eta and nu at each step (N: the steps of the
        hold, then of the mission).  Not with ``navigation``.
    navigation : Navigation, optional
        Navigation in the loop (:class:`~auvtrack.navigation.loop.Navigation`): the
        controller and the observer fly on the navigation filter's estimate eta_hat,
        nu_hat, made from its sensors' measurements of the true state (an IMU, an AHRS,
        depth, DVL, acoustic fixes: :mod:`auvtrack.navigation.sensors`), instead of the
        state itself.  The result keeps both: ``eta``, ``nu`` are the truth, and the
        metrics are against the truth.
    current_ned : ndarray (N, 3), optional
        Ocean current velocity in NED [m/s] at each step (the hold's, then the mission's).
    eta0, nu0 : array_like, optional
        Initial state (default: the reference's first sample, at rest).
    realism : Realism, optional
        Model uncertainty, noise, saturation and current drawn from its seed
        (:mod:`auvtrack.sim.realism`); explicit arguments above take precedence.
    thrusters : ThrusterSettings, optional
        Battery voltage, faults, allocation priorities and lag compensation for a
        vehicle with ``[[thrusters]]`` (default settings if None); such a vehicle is
        always flown through its thrusters: allocation, pulse widths, thrust curve,
        lag (:mod:`auvtrack.control.actuators`, :mod:`auvtrack.plants.thrusters`).
    progress : bool, optional
        Progress bar for missions longer than :data:`PROGRESS_CHUNK` steps
        (default: only when standard error is a terminal).

    Returns
    -------
    SimulationResult
        ``diverged`` and ``message`` say if and when the loop stopped early.
    """
    (ctrl, design, law, plant_record, actp, model_c, model_p, ref_eta, ref_dot, ref_ddot, t, d, noise_eta,
     noise_nu, current, eta_init, nu_init, nav, N, n_hold, T) = prepare_run(
        reference, vehicle, plant=plant, substeps=substeps, law=law, prediction_iterations=prediction_iterations,
        prediction_substeps=prediction_substeps, pd_eigenvalues=pd_eigenvalues, observer=observer,
        disturbance=disturbance, disturbance_feedforward=disturbance_feedforward,
        controller_vehicle=controller_vehicle, tail=tail, tau_max=tau_max, noise_eta=noise_eta, noise_nu=noise_nu,
        current_ned=current_ned, eta0=eta0, nu0=nu0, realism=realism, thrusters=thrusters,
        law_settings=law_settings, start_hold=start_hold, navigation=navigation)
    n_thr = len(vehicle.thrusters)
    outputs, z, inputs, reference_rows, work = _loop_buffers(ctrl, d, noise_eta, noise_nu, current, ref_eta, ref_dot,
                                                             N, n_thr)
    eta_out, nu_out, tau_out, dhat_out, thrust_out, pwm_out = outputs
    start = time.perf_counter()
    # long missions run in chunks (the kernel continues from its state) so that a terminal shows progress
    chunk = N if N <= PROGRESS_CHUNK else PROGRESS_CHUNK
    steps, status = 0, 0
    with (progress_bar(N, progress) if N > PROGRESS_CHUNK else contextlib.nullcontext(_NoBar())) as bar:
        for a in range(0, N, chunk):
            b = min(a + chunk, N)
            state0 = _read_only(eta_out[a].copy(), nu_out[a].copy()) if a else _read_only(eta_init, nu_init)
            if nav is not None:
                nav[10][0] = a                                 # the run's step of the chunk's first
            args = _chunk_arguments(ctrl, model_c, plant_record, actp, model_p, reference_rows, inputs, state0, z,
                                    a, b, T, outputs, work, nav)
            if a == 0:
                compile_notice(closed_loop_kernel, args, "the closed loop of this combination of parts", COMPILE_SECONDS)
            done, status = closed_loop_kernel(*args)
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
                   f"t = {t[steps - 1]:.3f} s: eta = {np.array2string(e, precision=4, max_line_width=10_000)}, "
                   f"nu = {np.array2string(v, precision=4, max_line_width=10_000)}")
    else:
        message = STATUS_TEXT[0]
    before = diverged and steps <= n_hold       # stopped before the mission began: the hold's rows are the result
    first = 0 if before else n_hold
    hold = _hold_figures(eta_out, ref_eta, dhat_out, n_hold, steps, before, T) if n_hold else {}
    if before:
        message = f"during the start hold of {n_hold * T:g} s: {message}"
    s = slice(first, steps + 1)
    gains = _gains(ctrl.law)
    iterations = int(getattr(ctrl.law, "prediction_iterations", 0))
    return SimulationResult(
        t=t[s], eta=eta_out[s], nu=nu_out[s], eta_d=ref_eta[s], eta_d_dot=ref_dot[s], eta_d_ddot=ref_ddot[s],
        tau=tau_out[first:steps], d=d[first:steps], d_hat=dhat_out[first:steps], T=T, plant=plant, K_P=gains[0],
        K_D=gains[1], observer=design, steps=int(steps - first), diverged=diverged, message=message, wall_seconds=wall,
        settings={"law": law, "prediction_iterations": iterations,
                  "prediction_substeps": int(prediction_substeps) if iterations else 0,
                  "substeps": int(substeps), "pd_eigenvalues": repr(pd_eigenvalues),
                  "observer": repr(observer), "disturbance": repr(disturbance),
                  "disturbance_feedforward": bool(disturbance_feedforward), "tail_s": tail,
                  "start_hold_s": n_hold * T,
                  "navigation": repr(navigation) if navigation is not None else "none",
                  "navigation_gate": float(navigation.filter.gate) if navigation is not None else None,
                  "tau_max": ctrl.tau_max.tolist(), "realism": str(realism) if realism is not None else "none",
                  "thrusters": repr(thrusters) if vehicle.thrusters else "none"},
        thrust=thrust_out[first:steps], pwm=pwm_out[first:steps], thruster_names=[th.name for th in vehicle.thrusters],
        hold=hold, **(_navigation_outputs(nav, s, diverged) if nav is not None else {}),
    )


def _navigation_outputs(nav, rows: slice, diverged: bool) -> dict:
    """The estimate, its std and the innovations of the result's samples (NaN where the run left none)."""
    eta_hat, nu_hat, std, nis = (a[rows].copy() for a in nav[11])
    if diverged:                       # the state that stopped the loop was never measured
        for a in (eta_hat, nu_hat, std):
            a[-1] = np.nan
    return {"eta_hat": eta_hat, "nu_hat": nu_hat, "nav_std": std, "nis": nis}


def _hold_figures(eta, eta_d, d_hat, n_hold: int, steps: int, before: bool, T: float) -> dict:
    """The start hold's figures: its length, whether the run diverged in it, its largest errors, the final estimate."""
    end = min(n_hold, steps)
    stats = np.zeros(6)
    _error_statistics(eta[:end + 1], eta_d[:end + 1], stats)
    return {"seconds": n_hold * T, "diverged": bool(before), "max_position_error_m": float(stats[0]),
            "rms_position_error_m": float(stats[1]), "max_orientation_error_rad": stats[2:5].tolist(),
            "d_hat_at_start": d_hat[end - 1].tolist() if end else [0.0] * 6}
