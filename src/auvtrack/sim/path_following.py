"""Closed-loop path following of an underactuated vehicle: guidance, fins and propeller, plant.

Per sampling interval: the registered path-following law
(:mod:`auvtrack.control.pathlaws`) turns the measured state into commands for the
fins and the propeller; the simulated actuators (:mod:`auvtrack.plants.torpedo`)
follow them with their lag and limits and produce the generalized force; a
registered plant (:mod:`auvtrack.plants`) advances the vehicle in the ocean current.
The run ends when the vehicle passes the end of the path, or after ``time_limit``.

The figures of a run (:meth:`PathFollowingResult.metrics`) are taken after the first
leg's transient: from the moment the closest point of the path passes the mission's second
way-point to the end of the path; the whole run's largest errors are reported beside them.
A run that diverged or did not reach the end of the path has every error +inf.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from auvtrack.compiled import compile_notice
from auvtrack.control.pathlaws import LOG_NAMES, LOG_SIZE, PATH_LAWS, check_settings, law_settings, path_law_command
from auvtrack.control.pathlaws.common import cruise_rpm, full_rudder_turn_rate, steering_fins
from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.integrators import plant_work
from auvtrack.model.kinematics import trig_into
from auvtrack.planning.guidance import check_turns, guidance_path
from auvtrack.plants import PLANTS, plant_step
from auvtrack.plants.torpedo import body_current_into, build_torpedo_plant, torpedo_actuate
from auvtrack.sim.engine import STATUS_TEXT, state_status

__all__ = ["PathFollowingResult", "simulate_path_following", "path_law_names"]


def path_law_names() -> list[str]:
    """The registered path-following laws."""
    return PATH_LAWS.names()


@dataclass
class PathFollowingResult:
    """One path-following run.

    t (N + 1,) [s]; eta, nu (N + 1, 6); tau (N, 6) the fins' and propeller's force [N, N m];
    commands, actuators (N, k + 1): the commanded and the interval-mean actual fin
    angles [rad] and rpm; log (N, len(LOG_NAMES)) the law's guidance figures
    (:data:`~auvtrack.control.pathlaws.LOG_NAMES`); path the guidance path; names the
    actuators; first_leg_s the arc length of the path where the reference passes the second
    way-point [m].
    """

    law: str
    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    tau: np.ndarray
    commands: np.ndarray
    actuators: np.ndarray
    log: np.ndarray
    path: object
    names: list
    limits: np.ndarray
    first_leg_s: float
    T: float
    steps: int
    diverged: bool
    completed: bool
    message: str
    wall_seconds: float
    turn_warnings: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def series(self, name: str) -> np.ndarray:
        """One logged guidance figure per step (see :data:`~auvtrack.control.pathlaws.LOG_NAMES`)."""
        return self.log[:, LOG_NAMES.index(name)]

    @property
    def failed(self) -> bool:
        """Whether the run diverged or stopped before the end of the path."""
        return bool(self.diverged or not self.completed)

    def metrics(self) -> dict:
        """Cross-track, vertical-track and speed errors after the first leg, and the fins' activity.

        Errors in m (m/s for the speed), over the steps whose closest path point lies beyond
        the second way-point (``first_leg_m``, the arc length there: the first leg's transient
        is left out) up to the end of the path; ``max_*_whole_run_m`` take every step.  A run
        that diverged or stopped before the end of the path (``failed``) has every error +inf
        (null in JSON): it did not follow the path.  Its errors up to the stop are in
        ``errors_until_stop``.  Fin activity: the mean |rate| of each fin's actual angle
        [deg/s] and the share of the run a fin spends at its angle limit (within 0.1 deg).
        """
        n = self.steps
        s_path = np.interp(self.series("path_index"), np.arange(len(self.path.s)), self.path.s)
        after = s_path >= self.first_leg_s

        def stats(x, window=after):
            x = x[window]
            if not len(x) or not np.all(np.isfinite(x)):
                return math.inf, math.inf
            return float(np.abs(x).max()), float(np.sqrt(np.mean(x * x)))
        speed = np.linalg.norm(self.nu[:n, :3], axis=1)
        errors = {}
        for key, series in (("cross_track_m", self.series("cross_track_m")),
                            ("vertical_track_m", self.series("vertical_track_m")),
                            ("speed_error_m_s", speed - self.series("speed_d_m_s"))):
            worst, rms = stats(series)
            errors[f"max_{key}"], errors[f"rms_{key}"] = worst, rms
        whole = {"max_cross_track_whole_run_m": stats(self.series("cross_track_m"), slice(None))[0],
                 "max_vertical_track_whole_run_m": stats(self.series("vertical_track_m"), slice(None))[0]}
        k = len(self.names) - 1
        fins = {}
        for i in range(k):
            angle = self.actuators[:n, i]
            at_limit = np.abs(np.abs(angle) - self.limits[i]) <= math.radians(0.1)
            fins[self.names[i]] = {
                "mean_rate_deg_s": float(np.degrees(np.abs(np.diff(angle)).sum() / max(n * self.T, self.T))),
                "at_limit_fraction": float(at_limit.mean()) if n else 0.0,
            }
        out = {"law": self.law, "completed": bool(self.completed), "diverged": bool(self.diverged),
               "failed": self.failed, "message": self.message, "simulation_seconds": float(n * self.T)}
        if self.failed:
            out.update({key: math.inf for key in (*errors, *whole)})
            out["errors_until_stop"] = {**errors, **whole}
        else:
            out.update(errors)
            out.update(whole)
        out.update({"first_leg_m": float(self.first_leg_s), "fins": fins,
                    "mean_rpm": float(self.actuators[:n, k].mean()) if n else 0.0})
        return out


@njit(cache=True, error_model="numpy")
def _loop(law, record, model, actp, cur, eta, nu, tau, cmd, mean, log, act_state, end_index, work):
    nu_c = np.zeros(6)
    vec = np.zeros(6)
    c = np.zeros(6)
    N = cur.shape[0]
    status = 0
    done = False
    k = 0
    while k < N:
        path_law_command(law, eta[k], nu[k], cmd[k], log[k])
        body_current_into(eta[k], cur[k], vec, nu_c)
        torpedo_actuate(actp, nu[k], nu_c, cmd[k], tau[k], mean[k], act_state)
        trig_into(eta[k], c)
        plant_step(record, model, c, eta[k], nu[k], tau[k], nu_c, eta[k + 1], nu[k + 1], work)
        k += 1
        status = state_status(eta[k], nu[k])
        if status != 0:
            break
        if log[k - 1, 9] >= end_index and log[k - 1, 0] >= 0.0:
            done = True
            break
    return k, status, done


def _first_leg_length(reference) -> float:
    """The arc length of the reference's positions up to where its path variable passes the second way-point [m]."""
    theta = np.asarray(reference.theta, dtype=float)
    passed = np.flatnonzero(np.nan_to_num(theta, nan=-1.0) >= 1.0)
    k = int(passed[0]) if len(passed) else len(theta) - 1
    pos = np.asarray(reference.position, dtype=float)[:k + 1]
    return float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())


def simulate_path_following(reference, vehicle, *, law: str = "los-geso", plant: str = "rk4", substeps: int = 4,
                            current_ned=None, time_limit: float | None = None, eta0=None, nu0=None,
                            controller_vehicle=None, check_turn_rates: bool = True, **options) -> PathFollowingResult:
    """Fly a torpedo along the planner's path of ``reference`` with the path-following law ``law``.

    Parameters
    ----------
    reference : Reference
        A mission reference (:func:`auvtrack.planning.mission_reference`): its path and speed profile.
    vehicle : VehicleParameters
        The plant's vehicle: a torpedo (``[[fins]]`` and ``[propeller]``).
    law : str
        A registered path-following law (:func:`path_law_names`).
    plant, substeps : the registered plant and its RK4 sub-steps.
    current_ned : array_like (3,) or (N, 3), optional
        Ocean current in NED [m/s].
    time_limit : float, optional
        Longest run [s]; default 1.5 times the mission plus 60 s.
    eta0, nu0 : initial state; default at the first way-point, heading along the path, at the
        profile's speed there (at least ``min_speed``).
    controller_vehicle : VehicleParameters, optional
        The controller's model (default: the plant's vehicle).
    check_turn_rates : bool
        Warn where the path turns tighter than the vehicle can (:func:`~auvtrack.planning.guidance.check_turns`).
    **options
        The law's settings (its ``build``).
    """
    kind = PATH_LAWS.get(law)
    check_settings(law, options)
    for name, value in (("eta0", eta0), ("nu0", nu0)):
        if value is not None and (np.shape(value) != (6,) or not np.all(np.isfinite(np.asarray(value, dtype=float)))):
            raise ConfigurationError(f"{name} = {value!r}; allowed: 6 finite numbers", field=name)
    steering_fins(vehicle, law)                   # a torpedo, before anything is computed for it
    if controller_vehicle is not None:
        steering_fins(controller_vehicle, law)
    T = float(reference.T)
    min_speed = float(options.get("min_speed", 0.5))
    path = guidance_path(reference, min_speed=min_speed)
    ctl_vehicle = controller_vehicle if controller_vehicle is not None else vehicle
    cruise = float(np.median(path.speed))
    opts = dict(options)
    if "rpm" in law_settings(law) and "rpm" not in opts:
        opts["rpm"] = cruise_rpm(ctl_vehicle, cruise)
    k1 = len(vehicle.fins) + 1
    act_state = np.zeros(k1)
    start_speed = max(float(path.speed[0]), min_speed) if nu0 is None else float(np.asarray(nu0, dtype=float)[0])
    act_state[-1] = cruise_rpm(vehicle, start_speed) if start_speed > 0 else 0.0
    opts.setdefault("initial_actuators", act_state.copy())
    record_law = kind.build(ctl_vehicle, path, T, **opts)
    turn_warnings = check_turns(path, full_rudder_turn_rate(ctl_vehicle, cruise), stacklevel=3) if check_turn_rates else []
    actp = build_torpedo_plant(vehicle, T)
    duration = float(reference.duration)
    limit = 1.5 * duration + 60.0 if time_limit is None else float(time_limit)
    if not (math.isfinite(limit) and limit > 0):
        raise ConfigurationError(f"time_limit = {time_limit!r} s; allowed: > 0", field="time_limit")
    N = int(math.ceil(limit / T))
    cur = np.zeros((N, 3)) if current_ned is None else np.ascontiguousarray(
        np.broadcast_to(np.asarray(current_ned, dtype=float), (N, 3)))
    if not np.all(np.isfinite(cur)):
        raise ConfigurationError("current_ned must be finite", field="current_ned")
    eta = np.zeros((N + 1, 6))
    nu = np.zeros((N + 1, 6))
    if eta0 is None:
        eta[0, :3] = path.p[0]
        eta[0, 4] = path.pi_v[0]
        eta[0, 5] = path.pi_h[0]
    else:
        eta[0] = np.asarray(eta0, dtype=float)
    if nu0 is None:
        nu[0, 0] = start_speed
    else:
        nu[0] = np.asarray(nu0, dtype=float)
    tau = np.zeros((N, 6))
    cmd = np.zeros((N, k1))
    mean = np.zeros((N, k1))
    log = np.full((N, LOG_SIZE), np.nan)
    record = PLANTS.get(plant).build(T, int(substeps))
    end_index = len(path.s) - 1.5
    args = (record_law, record, model_arrays(vehicle), actp, cur, eta, nu, tau, cmd, mean, log, act_state, end_index,
            plant_work())
    compile_notice(_loop, args, "the path-following loop of this law and plant", "10-40 s")
    t0 = time.perf_counter()
    steps, status, done = _loop(*args)
    wall = time.perf_counter() - t0
    first_leg = _first_leg_length(reference)
    diverged = status != 0
    message = STATUS_TEXT.get(status, "") if diverged else ("path completed" if done else
                                                            f"time limit {limit:g} s reached before the path's end")
    return PathFollowingResult(
        law, np.arange(steps + 1) * T, eta[:steps + 1], nu[:steps + 1], tau[:steps], cmd[:steps], mean[:steps],
        log[:steps], path, [f.name for f in vehicle.fins] + ["propeller"],
        np.array([f.max_angle for f in vehicle.fins] + [vehicle.propeller.max_rpm]), first_leg, T, steps, diverged,
        bool(done), message, wall, turn_warnings,
        {"law": law, "plant": plant, "substeps": substeps, "options": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                                                   for k, v in opts.items()}})
