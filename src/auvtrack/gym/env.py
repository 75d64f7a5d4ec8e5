"""Gymnasium environments on the compiled simulator: one vehicle (:class:`AuvtrackEnv`) or N (:class:`AuvtrackVectorEnv`).

An episode is one run of a scenario file (any: vehicle, mission, disturbances, realism
options, thrusters), stepped at the controller's period T by the same compiled parts as
:func:`auvtrack.sim.engine.simulate`, from the same inputs
(:func:`~auvtrack.sim.engine.prepare_run`).  With a zero residual, an episode is the
simulator's run of the scenario.  With ``randomize = "missions"`` the scenario's mission gives
way to one drawn per episode (:mod:`auvtrack.gym.missions`): a bank entry's reference, turned
about the vertical by the episode's heading inside the compiled step.

Observation (float32, in this order; every entry clipped to its bound)
-----------------------------------------------------------------------
==============================  =====  ==================  =========================================
entry                           size   unit                bound
==============================  =====  ==================  =========================================
position error R^T (p - p_d)    3      m (body frame)      lost_position_m
attitude error (wrapped)        3      rad                 pi
nu (measured)                   6      m/s, rad/s          1000 (the simulator's divergence bound)
nu - nu_d                       6      m/s, rad/s          2000
preview j = 1..P: R^T (p_d(k + j s) - p), psi_d(k + j s) - psi
                                4 P    m (body frame), rad lost_position_m + the reference's largest
                                                           move over j s steps; pi
disturbance estimate            6      N, N m              1e6 (``observe_disturbance`` only)
==============================  =====  ==================  =========================================

p, the Euler angles and nu are the measurement (the state plus the scenario's noise),
p_d, psi_d the reference at the step; s is ``preview_stride``, P ``preview``; beyond
the mission's end the preview holds its last point.  The last observation of a truncated
episode is noise-free.

Action (float32 in [-1, 1], clipped; a NaN or an infinity is refused with an error that names it, and changes nothing)
---------------------------------------------------------------------------------------------------------------------
``"tau"``: tau = a * tau_scale (6); ``"thrusters"``: pulse width = mid + a * half range
per thruster (n, the vehicle file's order); ``"residual"``: a * residual_scale * tau_scale
added to the classical controller's tau (6), with the observer told of it.

Reward, termination, truncation
-------------------------------
:class:`~auvtrack.gym.config.RewardWeights`.  An episode terminates when its state
diverges (the simulator's :data:`~auvtrack.sim.engine.STATUS_TEXT`) or the vehicle loses
its reference (position error beyond ``lost_position_m``, an angle error beyond
:data:`~auvtrack.sim.engine.TRACKING_ANGLE_LIMIT`); that step's reward then counts each
step left of the mission at a bound of every term (the position error at ``lost_position_m``,
each angle error at 1 rad, tau at its full scale, in residual mode that plus the residual's,
and swinging between its extremes): an agent gains nothing by ending early.
It is truncated at the mission's last step (the reference, its rest, the scenario's tail).
A scenario's start hold is flown by the classical controller inside ``reset``.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space
from numba import typed

from auvtrack.compiled import FixedTypes, compile_notice
from auvtrack.control.actuators import ThrusterSettings
from auvtrack.control.observers import observer_state
from auvtrack.control.step import control_work
from auvtrack.errors import ConfigurationError
from auvtrack.gym import kernel
from auvtrack.gym.config import check_config
from auvtrack.gym.missions import MissionBank
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.integrators import plant_work
from auvtrack.model.thrusters import ThrusterFault, thrust_limits
from auvtrack.sim.engine import STATUS_TEXT, TRACKING_ANGLE_LIMIT, VELOCITY_LIMIT, prepare_run
from auvtrack.sim.realism import realize

__all__ = ["AuvtrackEnv", "AuvtrackVectorEnv", "observation_names", "STATUS"]

#: an episode's end, by the kernel's status code
STATUS = {**STATUS_TEXT, 0: "running", kernel.LOST_POSITION: "lost: position error beyond lost_position_m",
          kernel.LOST_ATTITUDE: "lost: an attitude error beyond 1 rad", kernel.TRUNCATED: "mission completed"}
_MODES = {"tau": kernel.MODE_TAU, "thrusters": kernel.MODE_THRUSTERS, "residual": kernel.MODE_RESIDUAL}
#: the bound of the disturbance estimate in the observation [N, N m]
DHAT_BOUND = 1.0e6


def _has_state(law) -> bool:
    """Whether a law record has a state of its own (a start or update kernel: :mod:`auvtrack.control.laws`)."""
    from auvtrack.control.laws import LAWS

    kernels = LAWS.for_record(type(law)).kernels[type(law)]
    return any(k is not None for k in kernels[3:])


def _scenario(scenario):
    from auvtrack.io.scenario import Scenario, find_scenario

    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return Scenario.from_dict(scenario, source="auvtrack.gym scenario")
    return find_scenario(scenario)


def observation_names(preview: int = 5, observe_disturbance: bool = False) -> list[str]:
    """The name [unit] of each observation entry, in order (see the module notes)."""
    dof = ("u", "v", "w", "p", "q", "r")
    names = [f"e_{a} [m]" for a in ("x_b", "y_b", "z_b")] + [f"e_{a} [rad]" for a in ("phi", "theta", "psi")]
    names += [f"{a} [{'m/s' if i < 3 else 'rad/s'}]" for i, a in enumerate(dof)]
    names += [f"{a} - {a}_d [{'m/s' if i < 3 else 'rad/s'}]" for i, a in enumerate(dof)]
    for j in range(1, preview + 1):
        names += [f"preview {j} {a} [m]" for a in ("x_b", "y_b", "z_b")] + [f"preview {j} psi [rad]"]
    if observe_disturbance:
        names += [f"d_hat {a} [{'N' if i < 3 else 'N m'}]" for i, a in enumerate(("X", "Y", "Z", "K", "M", "N"))]
    return names


class _Episodes:
    """The episodes of n vehicles of one scenario: the compiled step's inputs, state and outputs."""

    def __init__(self, scenario, options: dict, n: int):
        self.scenario = _scenario(scenario)
        self.config = cfg = check_config(options)
        s = self.scenario
        if s.path_following:
            raise ConfigurationError(f"auvtrack.gym: scenario {s.source}: the path-following law "
                                     f"{s.controller.law!r}; allowed: a tracking law", field="law")
        if s.navigation is not None:
            raise ConfigurationError(f"auvtrack.gym: scenario {s.source} has [navigation]; allowed: a scenario "
                                     "without (the environments fly on the measured state)", field="scenario")
        inputs = s.build()
        self.reference, self.vehicle = inputs.reference, inputs.vehicle
        self.kwargs = dict(inputs.kwargs)
        self.missions = None
        if cfg.randomize == "missions":        # the scenario's mission gives way to the bank's
            dist = cfg.distribution()
            self.missions = MissionBank(dist, _planner(s), round(dist.duration / s.controller.T))
            self.reference = self.missions[0][0]
            self.kwargs["tail"] = 0.0
        if cfg.law is not None:
            if cfg.law != s.control_law:
                self.kwargs["law_settings"] = None       # the scenario's settings are its own law's
            self.kwargs["law"] = cfg.law
        self.kwargs.pop("navigation", None)
        thrusters = self.vehicle.thrusters
        if cfg.action == "thrusters" and not thrusters:
            raise ConfigurationError(f"auvtrack.gym: action = 'thrusters', but vehicle {self.vehicle.name!r} has no "
                                     "[[thrusters]]; allowed: 'tau' or 'residual'", field="action")
        if cfg.observe_disturbance and cfg.action != "residual":
            raise ConfigurationError(f"auvtrack.gym: observe_disturbance = True with action = {cfg.action!r}; "
                                     "allowed: only with action = 'residual' (the observer runs with the "
                                     "classical controller)", field="observe_disturbance")
        if cfg.fault_probability > 0 and not thrusters:
            raise ConfigurationError(f"auvtrack.gym: fault_probability = {cfg.fault_probability} for vehicle "
                                     f"{self.vehicle.name!r}, which has no [[thrusters]]; allowed: 0",
                                     field="fault_probability")
        self.base = base = prepare_run(self.reference, self.vehicle, **self.kwargs)
        self.T, self.N, self.n_hold = base.T, base.N, base.n_hold
        mission = self.N - self.n_hold
        reach = cfg.preview * cfg.preview_stride
        if reach > mission:
            raise ConfigurationError(f"auvtrack.gym: preview = {cfg.preview} points {cfg.preview_stride} steps apart "
                                     f"reach {reach} steps ahead, beyond the episode's {mission}; allowed: "
                                     "preview * preview_stride <= the episode's steps", field="preview")
        self.randomized = cfg.randomize in ("distributions", "missions") or cfg.fault_probability > 0 or (
            cfg.randomize == "realism" and self.kwargs.get("realism") is not None)
        self.reach = reach
        # the references, padded with their rest for the preview: the scenario's, or a row per bank entry
        n_bank = 1 if self.missions is None else self.missions.dist.bank
        rows = len(base.ref_eta) + reach
        self.bank_eta, self.bank_rate = np.zeros((n_bank, rows, 6)), np.zeros((n_bank, rows, 6))
        self.banked = np.zeros(n_bank, dtype=bool)
        self._bank_row(0, base)
        n_thr = len(thrusters)
        self.shared = (base.plant_record, base.model_p, np.ascontiguousarray(base.d),
                       plant_work(), np.zeros((kernel.SCRATCH_ROWS, 6)), np.zeros(n_thr), control_work(base.ctrl.actuators))
        self.tau_scale = self._tau_scale()
        scale = self.tau_scale * (cfg.residual_scale if cfg.action == "residual" else 1.0)
        pwm_lo = np.array([t.pwm_min for t in thrusters], dtype=float)
        pwm_hi = np.array([t.pwm_max for t in thrusters], dtype=float)
        self.scales = (scale, (pwm_lo + pwm_hi) / 2, (pwm_hi - pwm_lo) / 2)
        w = cfg.reward
        full = self.tau_scale if cfg.action != "residual" else self.tau_scale * (1.0 + cfg.residual_scale)
        rest = ((w.position * cfg.lost_position_m + w.attitude * math.sqrt(3.0) * TRACKING_ANGLE_LIMIT
                 + w.effort * float(np.sum(full ** 2))) * self.T + w.smoothness * 2.0 * float(np.sum(full)))
        if not 2.0 * rest * self.N < math.inf:     # an episode's return must stay a number
            key = "residual_scale" if cfg.action == "residual" and cfg.residual_scale > 1.0 else "tau_scale"
            raise ConfigurationError(f"auvtrack.gym: tau_scale = {self.tau_scale.tolist()} with residual_scale = "
                                     f"{cfg.residual_scale:g} makes the reward's bound per step {rest:.3g}, and an "
                                     f"episode's return over {self.N} steps overflows; allowed: scales whose squares "
                                     "stay finite over an episode (a generalized force of at most about 1e150 N)",
                                     field=key)
        self.params = np.array([self.T, _MODES[cfg.action], self.n_hold, self.N, cfg.preview, cfg.preview_stride,
                                cfg.lost_position_m, TRACKING_ANGLE_LIMIT, w.position, w.attitude, w.effort,
                                w.smoothness, float(cfg.observe_disturbance), rest])
        self.bound = self._bounds(self.bank_eta[0, :, :3], reach)
        self.n_action = n_thr if cfg.action == "thrusters" else 6
        self.n = n
        self.X = np.zeros((n, 5, 6))
        self.F = np.zeros((n, n_thr))
        self.K = np.zeros((n, 3), dtype=np.int64)
        noisy = self.randomized or bool(np.any(base.noise_eta) or np.any(base.noise_nu))
        moving = self.randomized or bool(np.any(base.current != base.current[:1]))
        rows = self.N + 1 if noisy else 1
        self.mission = np.zeros((n if self.missions is not None else 1, 4))
        self.mission[:, 1] = 1.0                  # bank entry 0, turned by 0
        self.inputs = (np.zeros((n, rows, 6)), np.zeros((n, rows, 6)), np.zeros((n, self.N if moving else 1, 3)),
                       self.bank_eta, self.bank_rate, self.mission)
        self.action = np.zeros((n, self.n_action))
        self.obs = np.zeros((n, len(self.bound)), dtype=np.float32)
        self.reward = np.zeros(n)
        self.flags = np.zeros((n, 2), dtype=bool)
        self.per_vehicle = self.randomized or _has_state(base.ctrl.law)   # records of their own
        self.recs = typed.List([self._records(base) for _ in range(n if self.per_vehicle else 1)])
        self.states = typed.List([self._state(base) for _ in range(n)])
        self.episode_seed = np.full(n, -1, dtype=np.int64)
        self.faults = [None] * n
        self.realism = [None] * n
        self.drawn = [None] * n                   # the mission of each vehicle's episode: (bank entry, heading alpha)
        self._bundle = typed.List([(self.params, self.scales, self.shared, self.recs, self.states, self.X, self.F, self.K,
                                    self.inputs, self.action, self.bound, self.obs, self.reward, self.flags)])
        self._step = FixedTypes(kernel.bundle_step)
        self._compiled = False            # whether the compile notice was considered

    def _tau_scale(self) -> np.ndarray:
        """Full-scale tau [N, N m]: as configured, the thrusters' capacity, the scenario's limit, or M at 1 m/s^2."""
        if self.config.tau_scale is not None:
            return np.array(self.config.tau_scale, dtype=float)
        v = self.vehicle
        if v.thrusters:
            th = self.scenario.thruster_settings
            voltage = th.voltage if th is not None else 16.0
            f = np.abs(thrust_limits(v.thrusters, voltage)).max(axis=1)
            return np.abs(np.asarray(v.B)) @ f
        limit = np.asarray(self.base.ctrl.tau_max, dtype=float)
        diag = np.diag(model_arrays(v).M).copy()
        return np.where(np.isfinite(limit), limit, diag)

    def _bounds(self, positions: np.ndarray, reach: int) -> np.ndarray:
        cfg = self.config
        lost = cfg.lost_position_m
        parts = [np.full(3, lost), np.full(3, math.pi), np.full(6, VELOCITY_LIMIT), np.full(6, 2 * VELOCITY_LIMIT)]
        stride = cfg.preview_stride
        top = None if self.missions is None else self.missions.dist.top_speed(self.scenario.mission.w_max)
        for j in range(1, cfg.preview + 1):
            if top is not None:                   # any mission of the distribution
                move = top * j * stride * self.T
            else:
                move = np.linalg.norm(positions[j * stride:] - positions[:-j * stride], axis=1).max()
            parts += [np.full(3, lost + move), [math.pi]]
        if cfg.observe_disturbance:
            parts.append(np.full(6, DHAT_BOUND))
        return np.concatenate(parts).astype(np.float32).astype(float)

    def _records(self, run) -> tuple:
        ctrl = run.ctrl
        if self.per_vehicle:     # a law's own state lives in its record: each vehicle a copy of its arrays
            law = ctrl.law
            ctrl = ctrl._replace(law=type(law)(*(np.array(f) if isinstance(f, np.ndarray) else f for f in law)))
        return ctrl, run.model_c, run.actp

    def _state(self, run) -> tuple:
        return observer_state(run.ctrl.observer), control_work(run.ctrl.actuators)[6]

    def _draw(self, rng):
        """The inputs of a new episode (the scenario's own when nothing is randomized), its realism, its fault."""
        realism = self.kwargs.get("realism")
        if not self.randomized:
            return self.base, realism, None, None
        seed = int(rng.integers(0, 2 ** 31 - 1))
        kwargs = dict(self.kwargs)
        reference, drawn = self.reference, None
        if self.config.randomize == "realism" and realism is not None:
            realism = dataclasses.replace(realism, seed=seed)
        elif self.config.randomize == "distributions":
            realism = self.scenario.distributions.draw(np.random.default_rng(seed), seed)
        elif self.config.randomize == "missions":
            reference, drawn, kwargs["eta0"] = self._draw_mission(rng)
            own = realism
            realism = self.missions.dist.conditions().draw(np.random.default_rng(seed), seed)
            if own is not None and own.saturation is not None:     # the scenario's actuator limit stays
                realism = dataclasses.replace(realism, saturation=own.saturation)
        kwargs["realism"] = realism
        fault = None
        if self.config.fault_probability > 0 and rng.random() < self.config.fault_probability:
            fault = ThrusterFault(int(rng.integers(len(self.vehicle.thrusters))),
                                  float(rng.uniform(0.0, (self.N - self.n_hold) * self.T) + self.n_hold * self.T),
                                  float(rng.uniform(0.0, 0.5)), known=False)
            settings = kwargs.get("thrusters") or ThrusterSettings()
            kwargs["thrusters"] = dataclasses.replace(settings, faults=(*settings.faults, fault))
        if fault is None and self._draws_only_series(realism):
            return self._with_series(realism), realism, None, None
        return prepare_run(reference, self.vehicle, **kwargs), realism, fault, drawn

    def _draw_mission(self, rng):
        """A bank entry, the heading alpha it is turned by, the vehicle's start pose off the mission's start."""
        dist = self.missions.dist
        j = int(rng.integers(dist.bank))
        alpha = float(rng.uniform(-math.pi, math.pi))
        dx, dy = rng.normal(0.0, dist.start_position, 2) if dist.start_position > 0 else (0.0, 0.0)
        dpsi = math.radians(float(rng.uniform(-dist.start_heading, dist.start_heading)))
        reference = self.missions[j][0]
        eta0 = _turned(reference.eta[:1], alpha)[0] + np.array([dx, dy, 0.0, 0.0, 0.0, dpsi])
        return reference, (j, alpha), eta0

    def _bank_row(self, j: int, run) -> None:
        """Bank entry j's padded reference (its rest repeated for the preview), from a run of it."""
        if not self.banked[j]:
            reach = self.reach
            self.bank_eta[j] = np.vstack([run.ref_eta, np.repeat(run.ref_eta[-1:], reach, axis=0)])
            self.bank_rate[j] = np.vstack([run.ref_dot, np.zeros((reach, 6))])
            self.banked[j] = True

    def reference_rows(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vehicle i's reference as its episode flies it: eta_d, its rate and acceleration, padded (the rows of
        the whole episode, the start hold's first)."""
        j, alpha = (0, 0.0) if self.drawn[i] is None else self.drawn[i]
        eta, rate = self.bank_eta[j], self.bank_rate[j]
        if self.missions is None:
            ddot = self.base.ref_ddot
        else:
            ddot = prepare_run(self.missions[j][0], self.vehicle, **self.kwargs).ref_ddot
        ddot = np.vstack([ddot, np.zeros((len(eta) - len(ddot), 6))])
        return _turned(eta, alpha), _turned(rate, alpha, rate=True), _turned(ddot, alpha, rate=True)

    def _draws_only_series(self, realism) -> bool:
        """Whether this episode's realism draws only noise and current series: the controller, the models and
        the actuators are then the scenario's own (no model uncertainty to draw, no fault, nothing given
        explicitly that the draw would give way to)."""
        explicit = ("controller_vehicle", "noise_eta", "noise_nu", "current_ned")   # given: the draw gives way
        return (self.config.randomize == "realism"       # the scenario's own realism with a new seed: its
                and realism is not None and realism.uncertainty is None   # saturation is the scenario's
                and not any(self.kwargs.get(k) is not None for k in explicit))

    def _with_series(self, realism):
        """The scenario's prepared run with this episode's noise and current series, as prepare_run draws them
        (:func:`~auvtrack.sim.realism.realize`; 1.2 ms of prepare_run a vehicle saved at every reset)."""
        base = self.base
        drawn = realize(realism, self.vehicle, base.N, base.T)
        zeros = {"noise_eta": 6, "noise_nu": 6, "current_ned": 3}
        series = {k: np.asarray(drawn[k], dtype=float) if drawn.get(k) is not None else np.zeros((base.N, cols))
                  for k, cols in zeros.items()}
        return base._replace(noise_eta=series["noise_eta"], noise_nu=series["noise_nu"],
                             current=series["current_ned"])

    def start(self, which, rngs) -> None:
        """New episodes for the vehicles ``which`` (indices), each drawn from its generator; their holds flown."""
        for i, rng in zip(which, rngs):
            run, realism, fault, drawn = self._draw(rng)
            self.episode_seed[i] = -1 if realism is None else realism.seed
            self.realism[i] = realism
            self.faults[i] = fault
            self.drawn[i] = drawn
            if drawn is not None:
                j, alpha = drawn
                self._bank_row(j, run)
                self.mission[i] = j, math.cos(alpha), math.sin(alpha), alpha
            self.X[i] = 0.0
            self.X[i, 0], self.X[i, 1] = run.eta0, run.nu0
            self.F[i] = 0.0
            self.K[i] = 0
            noise_eta, noise_nu, current = self.inputs[:3]
            if noise_eta.shape[1] > 1:
                noise_eta[i, :-1], noise_nu[i, :-1] = run.noise_eta, run.noise_nu
            if current.shape[1] > 1:
                current[i] = run.current
            else:
                current[i, 0] = run.current[0]
            if self.per_vehicle:
                self.recs[i] = self._records(run)
            self.states[i] = self._state(run)
        if len(which):
            self.advance(hold_only=True)

    def advance(self, hold_only: bool = False) -> None:
        if not self._compiled:
            compile_notice(kernel.bundle_step, (self._bundle, hold_only), "the environments' step of this scenario", "10-60 s")
            self._compiled = True
        self._step(self._bundle, hold_only)

    def status(self, i: int) -> str:
        return STATUS[int(self.K[i, 1])]

    def info(self, i: int) -> dict:
        k = int(self.K[i, 0])
        fault = self.faults[i]
        info = {"t": (k - self.n_hold) * self.T, "step": k - self.n_hold, "status": self.status(i),
                "realism_seed": int(self.episode_seed[i]), "realism": self.realism[i],
                "fault": None if fault is None else {"thruster": fault.thruster,
                                                     "name": self.vehicle.thrusters[fault.thruster].name,
                                                     "start_s": fault.start - self.n_hold * self.T,
                                                     "factor": fault.factor}}
        if self.drawn[i] is not None:
            j, alpha = self.drawn[i]
            points = self.missions[j][1].copy()
            points[:, :3] = _turned(np.hstack([points[:, :3], np.zeros((len(points), 3))]), alpha)[:, :3]
            info["mission"] = {"bank_entry": j, "heading_rad": alpha, "waypoints": points}
        return info


def _planner(scenario):
    """The scenario's planner: way-points and speeds (n, 4) to a reference with its ``[mission]`` settings."""
    from auvtrack.planning import mission_reference

    m, T = scenario.mission, scenario.controller.T
    return lambda W: mission_reference(W[:, :3], W[:, 3], T=T, w_max=m.w_max, omega_f=m.omega_f, decel=m.decel,
                                       turn_rate=m.turn_rate, max_turn_angle=m.max_turn_angle, max_pitch=m.max_pitch,
                                       parameterisation=m.parameterisation,
                                       max_cruise_turn_rate=m.max_cruise_turn_rate)


def _turned(rows: np.ndarray, alpha: float, rate: bool = False) -> np.ndarray:
    """Reference rows (eta_d, or a rate with ``rate``) turned about the vertical axis by alpha, as the kernel turns
    them (:func:`auvtrack.gym.kernel._turned`)."""
    out = np.array(rows, dtype=float)
    if alpha == 0.0:
        return out
    c, s = math.cos(alpha), math.sin(alpha)
    out[:, 0] = c * rows[:, 0] - s * rows[:, 1]
    out[:, 1] = s * rows[:, 0] + c * rows[:, 1]
    if not rate:
        out[:, 5] = rows[:, 5] + alpha
    return out


def _spaces(ep: _Episodes):
    observation = spaces.Box(-ep.bound.astype(np.float32), ep.bound.astype(np.float32), dtype=np.float32)
    action = spaces.Box(-1.0, 1.0, shape=(ep.n_action,), dtype=np.float32)
    return observation, action


class AuvtrackEnv(gymnasium.Env):
    """One vehicle flying one scenario (see the module notes).

    Parameters
    ----------
    scenario : str, Path, dict or Scenario
        A scenario file, a shipped scenario's name (``auvtrack run``'s), its contents, or a
        :class:`~auvtrack.io.scenario.Scenario`.
    **options
        :class:`~auvtrack.gym.config.EnvConfig`: ``action``, ``law``, ``preview``,
        ``preview_stride``, ``observe_disturbance``, ``reward``, ``randomize``,
        ``residual_scale``, ``tau_scale``, ``lost_position_m``, ``fault_probability``.

    Raises
    ------
    ConfigurationError
        One line naming the option (or the scenario's key) that is wrong.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="paper_perturbed_geso", render_mode=None, **options):
        if render_mode is not None:
            raise ConfigurationError(f"auvtrack.gym: render_mode = {render_mode!r}; allowed: None (draw a finished "
                                     "episode with auvtrack.gym.baselines.episode_result and auvtrack plot)",
                                     field="render_mode")
        self._ep = _Episodes(scenario, options, 1)
        self.observation_space, self.action_space = _spaces(self._ep)
        self.config = self._ep.config
        self.T = self._ep.T
        self._ended = True

    @property
    def steps(self) -> int:
        """The steps of a whole episode (after the start hold)."""
        return self._ep.N - self._ep.n_hold

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._ep.start([0], [self.np_random])
        self._ended = False
        return self._ep.obs[0].copy(), self._ep.info(0)

    def step(self, action):
        if self._ended:
            raise ConfigurationError("auvtrack.gym: step() after the episode ended; call reset() first",
                                     field="step")
        ep = self._ep
        a = np.asarray(action, dtype=float)
        if a.shape != ep.action[0].shape:
            raise ConfigurationError(f"auvtrack.gym: an action of shape {a.shape}; allowed: {ep.action[0].shape} "
                                     "numbers in [-1, 1]", field="action")
        _finite_actions(a[None], single=True)
        ep.action[0] = a
        ep.advance()
        terminated, truncated = bool(ep.flags[0, 0]), bool(ep.flags[0, 1])
        self._ended = terminated or truncated
        info = ep.info(0) if self._ended else {}
        return ep.obs[0].copy(), float(ep.reward[0]), terminated, truncated, info

    def state(self) -> dict:
        """The true state: eta [m, rad], nu [m/s, rad/s], the last tau [N, N m], the step."""
        X = self._ep.X[0]
        return {"eta": X[0].copy(), "nu": X[1].copy(), "tau": X[2].copy(), "d_hat": X[3].copy(),
                "step": int(self._ep.K[0, 0]) - self._ep.n_hold}


    def pulse_widths(self) -> np.ndarray:
        """The pulse widths [us] of the last step's thruster commands (empty without thrusters)."""
        return np.array(self._ep.states[0][1][2])


def _finite_actions(actions: np.ndarray, single: bool) -> None:
    """Refuse an action that is not finite: the agent's fault, named, before anything changes (a NaN passes the
    clip to [-1, 1], and its vehicle's state would end as if the plant had diverged)."""
    bad = ~np.isfinite(actions)
    if not bad.any():
        return
    rows = np.flatnonzero(bad.any(axis=1))
    where = "" if single else f" of vehicle{'s' if len(rows) > 1 else ''} {', '.join(map(str, rows[:10]))}"
    first = actions[rows[0]]
    raise ConfigurationError(f"auvtrack.gym: an action{where} is not finite ({first.tolist()}, entries "
                             f"{np.flatnonzero(~np.isfinite(first)).tolist()}); allowed: finite numbers in [-1, 1] "
                             "(the episode is unchanged: step again with a finite action)", field="action")


class AuvtrackVectorEnv(gymnasium.vector.VectorEnv):
    """N vehicles flying one scenario, stepped in one compiled call; auto-reset on the next step.

    ``reset(seed=s)`` seeds vehicle i with s + i (a list gives each its own seed), so that
    vehicle i's episodes are those of :class:`AuvtrackEnv` reset with that seed.  A vehicle
    whose episode ended is reset by the next :meth:`step`, which returns its first
    observation with reward 0 (gymnasium's ``AutoresetMode.NEXT_STEP``).
    """

    metadata = {"render_modes": [], "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, scenario="paper_perturbed_geso", **options):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ConfigurationError(f"auvtrack.gym: num_envs = {num_envs!r}; allowed: an integer >= 1",
                                     field="num_envs")
        self.num_envs = int(num_envs)
        self._ep = _Episodes(scenario, options, self.num_envs)
        self.single_observation_space, self.single_action_space = _spaces(self._ep)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.config = self._ep.config
        self.T = self._ep.T
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._pending = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed=None, options=None):
        if seed is not None:                        # none: each vehicle's generator goes on
            one = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
            seeds = [int(seed) + i for i in range(self.num_envs)] if one else seed
            try:
                seeds = [int(x) for x in seeds if not isinstance(x, bool) and int(x) == x and x >= 0]
            except (TypeError, ValueError):
                seeds = []
            if len(seeds) != self.num_envs or (not one and len(seed) != self.num_envs):
                raise ConfigurationError(f"auvtrack.gym: seed = {seed!r} for {self.num_envs} vehicles; allowed: an "
                                         "integer >= 0, or one per vehicle", field="seed")
            self._rngs = [seeding.np_random(x)[0] for x in seeds]
        ep = self._ep
        ep.start(range(self.num_envs), self._rngs)
        self._pending[:] = False
        self._started = True
        return ep.obs.copy(), self._infos()

    def step(self, actions):
        ep = self._ep
        if not self._started:
            raise ConfigurationError("auvtrack.gym: step() before reset(); call reset() first", field="step")
        a = np.asarray(actions, dtype=float)
        if a.shape != ep.action.shape:
            raise ConfigurationError(f"auvtrack.gym: actions of shape {a.shape}; allowed: {ep.action.shape} "
                                     "(vehicles, action) numbers in [-1, 1]", field="action")
        _finite_actions(np.where(self._pending[:, None], 0.0, a), single=False)   # a resetting vehicle's is unused
        again = np.flatnonzero(self._pending)
        if len(again):
            ep.start(again, [self._rngs[i] for i in again])
            first, status = ep.obs[again].copy(), ep.K[again, 1].copy()
            ep.K[again, 1] = -1                      # no step for them this call: their reset is the step's
        ep.action[:] = a
        ep.advance()
        if len(again):
            ep.K[again, 1] = status
            ep.obs[again] = first
            ep.reward[again] = 0.0
            ep.flags[again] = False
        self._pending = ep.flags[:, 0] | ep.flags[:, 1]
        return ep.obs.copy(), ep.reward.copy(), ep.flags[:, 0].copy(), ep.flags[:, 1].copy(), self._infos()

    def _infos(self) -> dict:
        ep = self._ep
        return {"t": (ep.K[:, 0] - ep.n_hold) * ep.T, "status": ep.K[:, 1].copy(),
                "realism_seed": ep.episode_seed.copy()}

    def states(self) -> dict:
        """The true states of the N vehicles: eta, nu, the last tau, the disturbance estimate (N, 6) each."""
        X = self._ep.X
        return {"eta": X[:, 0].copy(), "nu": X[:, 1].copy(), "tau": X[:, 2].copy(), "d_hat": X[:, 3].copy()}
