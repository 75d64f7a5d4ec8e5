"""The embeddable controller: one call per sampling instant, independent of the simulator.

    from auvtrack.control.realtime import RealtimeController
    ctl = RealtimeController(load_vehicle("paper-auv"), start=(0, 0, 20), T=0.1)
    ctl.add_waypoint((40, 60, 20))          # from anywhere, between steps
    ...
    tau = ctl.step(t, eta, nu)              # every T seconds: measurement in, generalized force out

:class:`~auvtrack.planning.online_reference.OnlineReference` turns the way-points
known so far into the reference eta_d(k), eta_d(k+1), eta_d(k+2) the controller
needs (eq. (30)-(31)), in real time.

:class:`RealtimeController` runs the same compiled step as the simulator,
:func:`auvtrack.control.step.control_step`, observer included; it imports
nothing from the simulator.  Its default law is the sampling-consistent one
(:func:`~auvtrack.control.settings.default_law`): a real vehicle is continuous,
and the paper's design diverges there within seconds.

"""

from __future__ import annotations

import math
import numbers
import threading
import warnings

import numpy as np

from auvtrack.compiled import FixedTypes, cache_is_cold, compile_notice, helper_input, is_compiled, start_helper
from auvtrack.control.actuators import ThrusterSettings, controller_drive
from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.hold import Hold
from auvtrack.control.observers import observer_state
from auvtrack.control.settings import ObserverSettings, build_controller, default_law
from auvtrack.control.step import control_predict, control_start, control_step, control_work
from auvtrack.errors import ConfigurationError, PlanningError, PlanningWarning, SimulationError
from auvtrack.model.dynamics import model_arrays
from auvtrack.model.kinematics import check_pitch
from auvtrack.model.vehicle import VehicleParameters
from auvtrack.planning.online import DEFAULT_PARAMETERISATION, planner_step
from auvtrack.planning.online_reference import OnlineReference
from auvtrack.planning.reference import DEFAULT_MAX_PITCH, DEFAULT_MAX_TURN_ANGLE, DEFAULT_TURN_RATE
from auvtrack.planning.timing import DEFAULT_DECEL, DEFAULT_FILTER_ORDER, DEFAULT_OMEGA_F

__all__ = ["RealtimeController", "WHILE_COMPILING"]

#: what a controller does while its kernels compile, unless told (``while_compiling``): "hold" its start pose
#: with the NumPy hold of :mod:`auvtrack.control.hold` (a vehicle's loop), or "wait" in its first calls
WHILE_COMPILING = "hold"


class RealtimeController:
    """Planner, reference, computed torque and GESO for a vehicle's real-time loop.

    Parameters
    ----------
    vehicle : VehicleParameters
        The controller's model of the vehicle.
    start : array_like (3,)
        Start position [m] (way-point 0).
    T : float
        Controller period [s].
    law, pd_eigenvalues, observer, tau_max, prediction_iterations, law_settings
        As :func:`auvtrack.control.settings.build_controller`; ``law`` defaults to
        ``"sampled"``, the law for a real (continuous) vehicle, with its GESO
        (``law="paper"`` runs the design as printed).
    thrusters : ThrusterSettings, optional
        For a vehicle with ``[[thrusters]]`` (default settings if None): τ is allocated
        to its thrusters every step (:mod:`auvtrack.control.actuators`), and
        :meth:`step_thrusters` returns their commands; :meth:`step` then returns the
        generalized force those commands are expected to produce.
    start_heading, start_pitch, speed, omega_f, decel, filter_order, dt, w_max, turn_rate, max_turn_angle,
    max_pitch, parameterisation, max_cruise_turn_rate
        As :class:`~auvtrack.planning.online_reference.OnlineReference` (the settings of
        :func:`~auvtrack.planning.reference.mission_reference`: with all way-points known
        at the start, the reference is the batch mission reference).
    while_compiling : "hold" or "wait", optional
        What the controller does while its kernels compile (see *First use* below; default
        :data:`WHILE_COMPILING`, "hold").

    timing_tolerance : float
        How far a call may be from the rate, as a fraction of T (default 0.2: 20 ms at
        T = 0.1 s, which an ordinary computer keeps).
    max_tracking_error : float
        Largest distance [m] of the measured position from the reference that :meth:`step`
        computes a τ for (default 100 m).  Farther, the computed-torque law's τ grows with
        the error without bound (6e51 N at 1e4 m with the sampling-consistent law): the
        call raises instead, and changes nothing.
    max_gap : float, optional
        Longest time [s] between two calls that :meth:`step` takes up as missed steps
        (default: 10 s, or 10 T if longer).  A longer gap (a clock that jumped to another time base, a pause)
        is refused in one line, changing nothing: after a pause call :meth:`reset`.
    max_velocity : float
        Largest |ν_i| of a measurement [m/s, rad/s] that :meth:`step` computes a τ for
        (default 50).  The law's damping and Coriolis compensation grow with ν squared
        (4e14 N for ν = 1e6 m/s with the paper's law): a larger value is a failed sensor,
        and the call raises instead, changing nothing.

    Notes
    -----
    :meth:`step` takes the measured eta (NED position [m], Euler angles [rad])
    and nu (body velocities [m/s, rad/s]) at time t [s] and returns tau [N, N m].
    Call it every T seconds.  A call n T after the last one (within the tolerance), n > 1,
    takes up the n − 1 missed steps: the reference advances by the elapsed time, so the
    vehicle is steered to where it should be now (:attr:`missed_steps` counts them); the
    observer is told: its model is advanced over the gap with the command the actuators held
    (:func:`~auvtrack.control.step.control_predict`), its disturbance estimate kept.  A
    repeated t, t going backwards or off the rate is refused, and changes nothing: the
    next call on the rate is accepted.  :meth:`reset` starts the time base and the
    observer afresh (after a pause, say).  ``add_waypoint`` and ``step`` may be called
    from different threads.

    **First use** (``while_compiling``).  On an empty numba cache the control step and the
    planner take 20-60 s to compile on two cores.  By default (``"hold"``, the module's
    :data:`WHILE_COMPILING`) a controller that finds them uncompiled starts a helper process
    that compiles both, says so once on stderr, and until the helper is done every
    :meth:`step` returns the hold of :mod:`auvtrack.control.hold`: station keeping at the
    start pose (its ``start``, ``start_pitch``, ``start_heading``) by a computed-torque PD
    law in plain NumPy, with the controller's own gains, with thrusters through their
    least-squares allocation and curves, and the same checks of the measurement.
    :attr:`kernels_ready` says which is flying.  Way-points added meanwhile are checked as
    :meth:`add_waypoint` checks them without a planner and queued (:attr:`queued_waypoints`);
    the first call after the helper is done gives them to the planner (one it refuses goes to
    :attr:`dropped_waypoints`, with a warning) and starts the controller afresh from that
    measurement, as :meth:`reset` does.  Measured on 2 cores (benchmarks/bench_compile.py):
    the first τ 0.8-1.2 s after the process starts on an empty cache, the compiled controller
    flying 30-40 s later.  A program that exits meanwhile stops the helper.  With
    ``"wait"`` the first calls compile what they need (the planner on the first
    :meth:`add_waypoint`, the control step, helped by the helper process, on the first
    :meth:`step`), so that no τ is returned before the compiled step computes it: simulations
    that must not depend on compile times take it.  ``auvtrack compile SCENARIO`` at install
    leaves nothing to compile.
    """

    def __init__(self, vehicle: VehicleParameters, start, *, T: float = 0.1, law: str | None = None,
                 pd_eigenvalues=0.95, observer: ObserverSettings | None = ObserverSettings(), tau_max=None,
                 prediction_iterations: int | None = None, start_heading: float = 0.0, start_pitch: float = 0.0,
                 speed: float = 1.0, omega_f: float = DEFAULT_OMEGA_F, decel: float = DEFAULT_DECEL,
                 filter_order: int = DEFAULT_FILTER_ORDER, dt: float | None = None, w_max: float = 0.4,
                 turn_rate: float = DEFAULT_TURN_RATE, max_turn_angle: float = DEFAULT_MAX_TURN_ANGLE,
                 max_pitch: float = DEFAULT_MAX_PITCH,
                 parameterisation: str = DEFAULT_PARAMETERISATION, max_cruise_turn_rate: float | None = None,
                 timing_tolerance: float = 0.2, max_tracking_error: float = 100.0, max_velocity: float = 50.0,
                 max_gap: float | None = None,
                 thrusters: ThrusterSettings | None = None, law_settings: dict | None = None,
                 while_compiling: str | None = None):
        settings = {k: v for k, v in locals().items() if k not in ("self", "vehicle", "start")}   # for the helper
        mode = WHILE_COMPILING if while_compiling is None else while_compiling
        if mode not in ("hold", "wait"):
            raise ConfigurationError(f"while_compiling = {while_compiling!r}; allowed: 'hold' (hold the start pose "
                                     "until the kernels are compiled) or 'wait' (the first calls compile them)",
                                     field="while_compiling")
        self.while_compiling = mode
        if isinstance(timing_tolerance, bool) or not (isinstance(timing_tolerance, numbers.Real)
                                                      and 0.0 < timing_tolerance < 0.5):
            raise ConfigurationError(f"timing_tolerance = {timing_tolerance!r}; allowed: a number in (0, 0.5) "
                                     "(a fraction of T)", field="timing_tolerance", value=timing_tolerance,
                                     allowed="a number in (0, 0.5)")
        self.timing_tolerance = float(timing_tolerance)
        if isinstance(max_tracking_error, bool) or not (isinstance(max_tracking_error, numbers.Real)
                                                        and 0.0 < max_tracking_error < math.inf):
            raise ConfigurationError(f"max_tracking_error = {max_tracking_error!r}; allowed: a finite number > 0 [m]",
                                     field="max_tracking_error", value=max_tracking_error,
                                     allowed="a finite number > 0 [m]")
        self.max_tracking_error = float(max_tracking_error)
        if isinstance(max_velocity, bool) or not (isinstance(max_velocity, numbers.Real)
                                                  and 0.0 < max_velocity < math.inf):
            raise ConfigurationError(f"max_velocity = {max_velocity!r}; allowed: a finite number > 0 [m/s, rad/s]",
                                     field="max_velocity", value=max_velocity, allowed="a finite number > 0")
        self.max_velocity = float(max_velocity)
        period = float(T) if isinstance(T, numbers.Real) and not isinstance(T, bool) else 0.0   # T: checked below
        if max_gap is None:
            max_gap = max(10.0, 10.0 * period)
        if isinstance(max_gap, bool) or not (isinstance(max_gap, numbers.Real) and period < max_gap < math.inf):
            raise ConfigurationError(f"max_gap = {max_gap!r}; allowed: a finite time [s] longer than T = {T}",
                                     field="max_gap", value=max_gap, allowed=f"a finite number > T = {T}")
        self.max_gap = float(max_gap)
        self.missed_steps = 0
        self._reference_settings = dict(start_heading=start_heading, start_pitch=start_pitch, speed=speed,
                                        omega_f=omega_f, decel=decel, filter_order=filter_order, dt=dt, w_max=w_max,
                                        turn_rate=turn_rate, max_turn_angle=max_turn_angle, max_pitch=max_pitch,
                                        parameterisation=parameterisation,
                                        max_cruise_turn_rate=max_cruise_turn_rate)
        self.reference = OnlineReference(T, start, **self._reference_settings)
        self._start = np.array(start, dtype=float)
        self._added: list = []          # the way-points the reference took, (point, speed, index) in order
        self._next_index = 1            # the index of the next way-point the caller adds (way-point 0: the start)
        self._since_window = 0          # how many of them came after its last window
        self._failure: str | None = None    # what broke the reference, until reset() rebuilds it
        self._rebuilt_unflown = False   # a rebuilt reference that has not flown a whole good step yet
        #: the way-points left out (by a :meth:`reset` after a failure of the reference, or refused once queued):
        #: dicts of index (the caller's numbering, 1 for the first way-point added), point and reason
        self.dropped_waypoints: list[dict] = []
        self.law = default_law(None) if law is None else law
        drive = controller_drive(vehicle, thrusters, T, tau_max)
        self.thruster_names = [th.name for th in vehicle.thrusters]
        self.ctrl, self.design = build_controller(T, law=self.law, pd_eigenvalues=pd_eigenvalues, observer=observer,
                                                  tau_max=tau_max, prediction_iterations=prediction_iterations,
                                                  actuators=drive, law_settings=law_settings)
        self.model = model_arrays(vehicle)
        self.T = float(T)
        self._z = observer_state(self.ctrl.observer)
        self._work = control_work(self.ctrl.actuators)
        self._started = False
        self._t_start = None
        self._t_last = None
        self._no_disturbance = np.zeros(6)
        self._no_disturbance.setflags(write=False)
        self._no_extra = np.zeros(6)                    # writable, as the simulator's loop passes it
        self._tau, self._dhat = np.zeros(6), np.zeros(6)
        self._control_step = FixedTypes(control_step)  # the same argument types at every step
        self._lock = threading.Lock()  # add_waypoint from another thread never meets a step half done
        self.last_reference = None
        self._queued: list = []         # way-points that came while the controller held its start
        self._hold = None
        planner = mode == "hold" and not _planner_compiled()
        self._helper = _compile_in_helper(self, vehicle, start, settings, planner=planner, always=mode == "hold")
        if mode == "hold" and self._helper is not None:      # until the helper is done: hold the start pose
            K_P, K_D = pd_gains(pd_eigenvalues, self.T)
            settings_t = thrusters if thrusters is not None else ThrusterSettings()
            self._hold = Hold(self.model, K_P, K_D, [*self._start, 0.0, start_pitch, start_heading],
                              vehicle.thrusters, settings_t.voltage)
            rest = np.zeros((3, 6))
            rest.setflags(write=False)
            args = self._step_arguments(0.0, np.zeros(6), np.zeros(6), rest, rest)
            what = ("the control step and the planner in a helper process (the controller holds its start pose "
                    "until they are ready)")
            if not compile_notice(control_step, args, what, "20-60 s"):
                compile_notice(planner_step, None, what, "10-30 s")

    def add_waypoint(self, point, speed: float | None = None) -> None:
        """Add a way-point [m] with its surge speed [m/s] between steps (see :meth:`OnlineReference.add_waypoint`).

        The speed is the target at this way-point, interpolated in arc length toward the
        next one's; 0 makes the way-point a stop.

        A way-point below or above the previous one (same x, y) is a vertical leg (§III-A).
        Safe to call from any thread: it waits for a step in progress to finish.
        """
        with self._lock:
            if self._failure is not None:
                raise SimulationError(f"add_waypoint({point!r}): {self._failure}; allowed: reset() first, which "
                                      "rebuilds it", field="reference")
            if self._hold is not None:
                if not self.kernels_ready:        # queued, after the checks that need no planner
                    last = self._queued[-1][0] if self._queued else self.reference.last_waypoint
                    xyz, _ = self.reference.screen(point, speed, last, self.reference.n_waypoints + len(self._queued))
                    self._queued.append((np.array(xyz), speed))
                    return
                self._end_hold()
            self.reference.add_waypoint(point, speed)
            self._took(np.array(point, dtype=float), speed)

    def step(self, t: float, eta, nu) -> np.ndarray:
        """One control step: tau(k) [N, N m] for the measurement eta(k), nu(k) at time t [s].

        Raises
        ------
        ConfigurationError
            For a time that is not a finite real number, a measurement that is not 6 finite
            numbers, or calls that do not keep the rate T.
        SimulationError
            If the controller's output is not finite (it diverged on this measurement); the
            controller's state is then as before the call.
        """
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real) or not math.isfinite(float(t)):
            raise ConfigurationError(f"step(t, eta, nu): t = {t!r}; allowed: a finite real number [s]", field="t")
        if isinstance(t, np.floating) and float(np.spacing(t)) > 0.1 * self.timing_tolerance * self.T:
            raise ConfigurationError(f"step(t, eta, nu): t = {float(t)!r} is a {np.dtype(type(t)).name}, whose resolution "
                                     f"there is {float(np.spacing(t)):.3g} s, too coarse for T = {self.T} s; "
                                     "allowed: a float64 time (Python float)", field="t")
        t = float(t)
        eta = np.array(eta, dtype=float)  # a copy
        nu = np.array(nu, dtype=float)
        if eta.shape != (6,) or nu.shape != (6,) or not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
            raise ConfigurationError(f"step(t, eta, nu): eta and nu must be 6 finite numbers each, got {eta!r}, {nu!r}",
                                     field="eta" if eta.shape != (6,) or not np.all(np.isfinite(eta)) else "nu")
        check_pitch(eta[4])  # J(eta) has no inverse at |theta| = 90 deg: no meaningful tau there
        with self._lock:
            if self._failure is not None:
                raise SimulationError(f"step at t = {t!r} s: {self._failure}; allowed: reset() first, which rebuilds "
                                      "it from where it stood", field="reference")
            missed = 0
            if self._t_last is not None:
                elapsed = t - self._t_last
                if elapsed > self.max_gap:   # a clock that jumped, or a pause: no replay of every period
                    raise ConfigurationError(
                        f"step at t = {t!r} s: {elapsed:.6g} s after the last one, more than max_gap = "
                        f"{self.max_gap:g} s; allowed: a gap of at most max_gap (the missed steps are taken up), or "
                        "reset() first to start the time base afresh after a pause", field="t")
                n = round(elapsed / self.T)
                if n < 1 or abs(elapsed - n * self.T) > self.timing_tolerance * self.T:
                    raise ConfigurationError(
                        f"step at t = {t!r} s: {elapsed:.6g} s after the last one; allowed: a multiple of T = "
                        f"{self.T} s within +-{self.timing_tolerance:g} T (a missed step is taken up; a repeated or "
                        "earlier t is refused and changes nothing)", field="t")
                missed = n - 1
            if self._hold is not None:
                if not self.kernels_ready:
                    return self._hold_step(t, eta, nu)
                self._end_hold()
                missed = 0                # the compiled step starts afresh from this measurement
            return self._step(t, eta, nu, missed)

    @property
    def kernels_ready(self) -> bool:
        """Whether the control step and the planner are compiled (False while a helper process compiles them and
        the controller holds its start pose: ``while_compiling = "hold"``)."""
        return self._helper is None or self._helper.poll() is not None

    @property
    def queued_waypoints(self) -> list:
        """The way-points added while the controller holds its start, given to the planner once it is compiled."""
        return [(point.tolist(), speed) for point, speed in self._queued]

    def _hold_step(self, t: float, eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """A step of the hold (:mod:`auvtrack.control.hold`): no kernel, nothing to compile."""
        if self._t_start is None:
            self._t_start = t
        hold = self._hold
        self._check_measurement(t, 0, eta, nu, hold.target)
        tau = hold.force(eta, nu)
        if not np.all(np.isfinite(tau)):
            self._refused(t, 0)
            raise SimulationError(f"step at t = {t!r} s: the hold's output is not finite (tau = {tau.tolist()}) for "
                                  f"eta = {eta.tolist()}, nu = {nu.tolist()}", field="eta")
        self._tau[:] = tau
        if hold.n:
            state = self._work[6]
            state[4], state[2] = hold.thrusters(tau)
        self.last_reference = (hold.target.copy(), np.zeros(6))
        self._t_last = t
        return tau.copy()

    def _end_hold(self) -> None:
        """The kernels are ready: the queued way-points to the planner, and the next step starts the controller."""
        self._hold, self._helper = None, None
        self._started, self._t_start = False, None
        queued, self._queued = self._queued, []
        for point, speed in queued:
            try:
                self.reference.add_waypoint(point, speed)
            except PlanningError as exc:
                self.dropped_waypoints.append({"index": self._next_index, "point": point.tolist(),
                                               "reason": f"queued while the kernels compiled, then refused: {exc}"})
                self._next_index += 1
                warnings.warn(f"RealtimeController: the way-point {point.tolist()} queued while the kernels compiled "
                              f"was refused by the planner: {exc}", PlanningWarning, stacklevel=3)
                continue
            self._took(point, speed)

    def _took(self, point: np.ndarray, speed) -> None:
        """The reference took a way-point: kept for a rebuild (:meth:`reset`), with the caller's index."""
        self._added.append((point, speed, self._next_index))
        self._next_index += 1
        self._since_window += 1

    def _check_measurement(self, t: float, missed: int, eta: np.ndarray, nu: np.ndarray, eta_d: np.ndarray) -> None:
        """Refuse a measurement the controller computes no tau for: too far from its reference, or too fast."""
        error = math.dist(eta[:3].tolist(), eta_d[:3].tolist())  # no overflow for huge positions
        if error > self.max_tracking_error:
            self._refused(t, missed)
            raise SimulationError(f"step at t = {t!r} s: the measured position {eta[:3].tolist()} is {error:.6g} m from "
                                  f"the reference {eta_d[:3].tolist()}; allowed: within max_tracking_error = "
                                  f"{self.max_tracking_error:g} m (farther, tau grows without bound)", field="eta")
        fastest = float(np.abs(nu).max())
        if fastest > self.max_velocity:
            self._refused(t, missed)
            raise SimulationError(f"step at t = {t!r} s: the measured velocity nu = {nu.tolist()} has a component of "
                                  f"{fastest:.6g}; allowed: within max_velocity = {self.max_velocity:g} m/s, rad/s "
                                  "(a faster one is a failed sensor: tau grows with nu squared)", field="nu")

    def reset(self) -> None:
        """Start afresh: the next :meth:`step` is taken as a first one (any t; the observer starts from its
        measurement, with its clutch).  The way-points and the reference's progress are kept.

        After a failure inside the reference (a step raised a :class:`~auvtrack.errors.SimulationError`
        with ``field = "reference"``, and every later call is refused until now), the reference is
        rebuilt where it stood: from its last point at rest (with the target speed of the leg it was
        on), with the way-points still ahead of it, less those added since its last good step (the
        likely cause) and any the rebuilt reference refuses or fails on; :attr:`dropped_waypoints`
        lists those.  Should the rebuilt reference fail before a good step,
        the next reset leaves every way-point out: the controller then holds its point.  So a reset
        always gives a controller that steps.
        """
        with self._lock:
            if self._failure is not None:
                self._rebuild()
            self._started = False
            self._t_start = None
            self._t_last = None

    def _step(self, t: float, eta: np.ndarray, nu: np.ndarray, missed: int) -> np.ndarray:
        if self._t_start is None:
            self._t_start = t
        try:
            for _ in range(missed):   # the reference advances by the elapsed time
                self.reference.advance()
            etas, rates = self.reference.window()
        except Exception as exc:      # whatever broke inside, the reference is not trusted until reset()
            self._refused(t, missed)
            raise self._reference_failed(t, exc) from exc
        self._since_window = 0
        self._check_measurement(t, missed, eta, nu, etas[0])
        self.last_reference = (etas[0].copy(), rates[0].copy())
        for a in (etas, rates):
            a.setflags(write=False)       # the argument types of the simulator's loop: one compiled step for both
        args = self._step_arguments(t - self._t_start, eta, nu, etas, rates)
        if not self._started or self._helper is not None:   # its first step: it compiles, here or in the helper
            compile_notice(control_step, args, "the control step of this law and observer", "5-30 s")
        if self._helper is not None:      # the control step compiled in a helper process: wait, then load it
            self._helper.wait()
            self._helper = None
        if not self._started:
            control_start(self.ctrl.law, self.ctrl.observer, self._z, eta, nu, self._work)
            self._started = True
        if missed:  # kept if the step is refused below: the reference, too, has taken up the gap
            control_predict(self.ctrl.observer, self._z, self._work, missed)
        z_before = [a.copy() for a in self._z] + [self._work[6].copy()]   # the observer's and the thrusters' state
        self._control_step(*args)
        if not np.all(np.isfinite(self._tau)):
            for a, b in zip([*self._z, self._work[6]], z_before):
                a[...] = b
            self._refused(t, missed)
            raise SimulationError(f"step at t = {t!r} s: the controller's output is not finite (tau = "
                                  f"{self._tau.tolist()}) for eta = {eta.tolist()}, nu = {nu.tolist()}; the "
                                  "measurement is far outside what the controller can track from its reference",
                                  field="eta")
        self._t_last = t
        self.missed_steps += missed
        try:
            self.reference.advance()
        except Exception as exc:      # this step's tau stands; the next call is refused until reset()
            self._reference_failed(t, exc)
        else:
            self._rebuilt_unflown = False     # a whole good step: a rebuilt reference has flown
        return self._tau.copy()

    def _reference_failed(self, t: float, exc: Exception) -> SimulationError:
        """Mark the reference broken by ``exc`` at t: every later call is refused in one line until reset()."""
        fresh = self._since_window
        self._failure = (f"the reference failed at t = {t!r} s ({type(exc).__name__}: {exc}); reset() rebuilds it "
                         f"without the {fresh} way-point{'' if fresh == 1 else 's'} added since its last good step")
        return SimulationError(f"step at t = {t!r} s: {self._failure}", field="reference")

    def _rebuild(self) -> None:
        """A new reference where the broken one stood (see :meth:`reset`)."""
        old, settings = self.reference, dict(self._reference_settings)
        start = self._start
        if self.last_reference is not None:     # the reference of the last good step: the rebuilt one's start
            eta_d = self.last_reference[0]
            start = eta_d[:3].copy()
            settings.update(start_heading=float(eta_d[5]), start_pitch=float(eta_d[4]))
        try:
            passed = math.floor(old.progress + 1e-9)      # the way-points behind it (or reached)
            settings["start_speed"] = float(old.waypoint_speeds[min(passed, old.n_waypoints - 1)])  # the leg's
        except Exception:             # a reference broken past telling: every way-point is still ahead
            passed = 0
        fresh = len(self._added) - self._since_window    # the ones after it came since the last good step
        kept, dropped = [], []
        reference = OnlineReference(self.T, start, **settings)
        for position, (point, speed, index) in enumerate(self._added, start=1):
            if position <= passed:
                continue
            reason = None
            if self._rebuilt_unflown:
                reason = "the rebuilt reference failed before a good step: every way-point left out"
            elif position > fresh:
                reason = "added since the reference's last good step, before it failed"
            else:
                try:
                    reference.add_waypoint(point, speed)
                except Exception as exc:   # noqa: BLE001 - refused, or broken again: left out, the rest goes on
                    reason = f"refused by the rebuilt reference: {type(exc).__name__}: {exc}"
            if reason is None:
                kept.append((point, speed, index))
            else:
                dropped.append({"index": index, "point": point.tolist(), "reason": reason})
        self.reference = reference
        self._added, self._since_window = kept, 0
        self.dropped_waypoints.extend(dropped)
        self._failure = None
        self._rebuilt_unflown = True

    def _step_arguments(self, t: float, eta, nu, etas, rates) -> tuple:
        """The arguments of the compiled control step (their types are the simulator's loop's)."""
        return (*self.ctrl, self.model, self._z, t, eta, nu, etas, rates, self._no_disturbance, self._no_extra,
                self._tau, self._dhat, self._work)

    def _refused(self, t: float, missed: int) -> None:
        """The step at t was refused after its checks: the time base as if it had not been called."""
        if self._t_last is None:  # the first step: the next one starts afresh
            self._t_start = None
            self._started = False
        elif missed:  # the reference has taken up the missed steps: it stands at the sample of t
            self._t_last = t - self.T

    def step_thrusters(self, t: float, eta, nu) -> tuple[np.ndarray, np.ndarray]:
        """One control step for a vehicle with thrusters: (thrust [N], pulse width [us]) per thruster.

        The thrust is the allocation of the step's τ (what a thruster driver that takes
        newtons is sent); the pulse width is the ESC command of the inverse thrust curve
        at the battery voltage, with the lag compensation and the direction hysteresis
        of :mod:`auvtrack.control.actuators` (what an ESC, or ArduSub's servo outputs,
        take).  In the order of the vehicle file (:attr:`thruster_names`).  Raises as
        :meth:`step`, and :class:`~auvtrack.errors.ConfigurationError` for a vehicle
        without thrusters.
        """
        if not self.thruster_names:
            raise ConfigurationError("step_thrusters: the vehicle has no [[thrusters]]; call step() for tau",
                                     field="thrusters")
        self.step(t, eta, nu)
        state = self._work[6]
        return state[4].copy(), state[2].copy()

    @property
    def last_tau(self) -> np.ndarray:
        """The generalized force [N, N m] of the last step (for thrusters: what their commands are expected to give)."""
        return self._tau.copy()

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The GESO's estimate of the input disturbance at the last step [N, N m]."""
        return self._dhat.copy()


def _planner_compiled() -> bool:
    """Whether the planner's kernels are compiled, here or in numba's cache (its step kernel stands for them)."""
    return bool(planner_step.overloads) or not cache_is_cold(planner_step)


def _compile_in_helper(ctl: RealtimeController, vehicle, start, settings: dict, planner: bool = False,
                       always: bool = False):
    """A helper process compiling ``ctl``'s control step (and with ``planner`` the planner's kernels) into numba's
    cache, or None (compiled, or one core unless ``always``).

    The helper builds the same controller and steps it once at rest at its start (the
    argument types, not the numbers, decide the compiled code); with ``planner`` it then
    flies a short mission of every kind of leg, so that the planner compiles too.
    """
    import os

    if _IN_HELPER or ((os.cpu_count() or 1) < 2 and not always):
        return None
    rest = np.zeros((3, 6))
    rest.setflags(write=False)
    args = ctl._step_arguments(0.0, np.zeros(6), np.zeros(6), rest, rest)
    key = (planner, *(str(control_step.typeof_pyval(a)) for a in args))
    running = _HELPERS.get(key)
    if running is not None and running.poll() is None:     # a controller of the same types: the same helper
        return running
    if is_compiled(control_step, args) and not planner:
        return None
    proc = start_helper("auvtrack.control.realtime:_helper", (vehicle, start, settings, planner))
    if proc is None:            # no helper: the first step compiles
        return None
    _HELPERS[key] = proc
    return proc


#: the helper processes compiling a control step, by its argument types (one per types at a time)
_HELPERS: dict = {}
#: whether this process is such a helper (it starts none of its own)
_IN_HELPER = False


def _helper() -> None:
    """The helper process of :func:`_compile_in_helper`: one step at rest of the controller read from stdin."""
    global _IN_HELPER
    _IN_HELPER = True
    vehicle, start, settings, planner = helper_input()
    ctl = RealtimeController(vehicle, start, **{**settings, "while_compiling": "wait"})
    eta = np.zeros(6)
    eta[:3] = np.asarray(start, dtype=float)[:3]
    eta[4], eta[5] = settings.get("start_pitch", 0.0), settings.get("start_heading", 0.0)
    ctl.step(0.0, eta, np.zeros(6))
    if planner:
        _fly_every_leg(ctl, eta)


def _fly_every_leg(ctl: RealtimeController, eta: np.ndarray) -> None:
    """Step ``ctl`` along a short mission (a leg at speed, a vertical one, a turn on the spot, a stop), the vehicle
    kept on its reference: the planner's kernels of each kind of leg compile."""
    x, y, z = eta[:3]
    for point, speed in (((x + 3.0, y, z), 0.5), ((x + 3.0, y, z + 1.0), 0.0), ((x + 3.0, y + 3.0, z + 1.0), 0.5),
                         ((x + 6.0, y + 3.5, z + 1.5), 0.0)):
        ctl.add_waypoint(point, speed)
    nu = np.zeros(6)
    for k in range(1, 5000):
        eta = ctl.last_reference[0].copy()
        try:
            ctl.step(k * ctl.T, eta, nu)
        except Exception:          # noqa: BLE001 - what compiled so far is in the cache; the caller compiles the rest
            return
        if ctl.reference.at_rest and ctl.reference.n_waypoints == 5:
            return
