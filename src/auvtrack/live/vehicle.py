"""The live vehicle: a scenario's simulated vehicle flown by the real-time controller, one period at a time.

:class:`LiveVehicle` is what ``auvtrack serve`` puts behind its MAVLink link, and knows
nothing of MAVLink: it holds the plant (the scenario's vehicle, plant, disturbances and
current), the :class:`~auvtrack.control.realtime.RealtimeController` that flies it, and
the mission as a list of way-points and speed changes.

* **Disarmed**, the vehicle gets no force (τ = 0) and drifts with the water.
* **Armed**, a new controller starts at the vehicle's pose (way-point 0 of its planner)
  and holds it.
* **Started** (:meth:`start`), the mission's way-points go to the planner; way-points
  that arrive later (:meth:`extend`, :meth:`append`) join the path by the planner's
  late-way-point rule, without a jump in the reference.  With no more to come, the
  reference stops at the last known way-point and the vehicle holds there.

A way-point is *reached* when the vehicle comes within its acceptance radius, in the
order of the mission (:attr:`reached` collects them for the link to report).  A mission
change is all or nothing: the planner's refusal of any of its way-points (a path too
steep, a way-point equal to the last one) changes nothing.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings

import numpy as np

from auvtrack.control.realtime import RealtimeController
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.live.geodesy import ned_to_geodetic
from auvtrack.live.mission import Item, SpeedChange, WayPoint
from auvtrack.model.kinematics import J_times_into, rotation_matrix
from auvtrack.planning._checks import MIN_LEG_LENGTH
from auvtrack.plants import make_plant

__all__ = ["LiveVehicle", "MissionRefused", "MISSION_ITEMS_MAX", "served_units", "warm_up_served"]

#: a way-point this close to the previous planner point is not a new leg [m]: the planners' one rule (a repeated
#: MAVLink item, such as a mission that starts at the vehicle's position, is the same point, not a refusal)
SAME_POINT = MIN_LEG_LENGTH
#: the largest mission the vehicle takes (uploads and set-points alike)
MISSION_ITEMS_MAX = 1000


class MissionRefused(AuvtrackError):
    """A mission change the vehicle does not take; nothing changed."""


@dataclasses.dataclass
class _Planned:
    seq: int                                # the item's sequence number in the mission
    position: tuple[float, float, float]
    radius: float


class LiveVehicle:
    """A scenario's vehicle, stepped one control period at a time by :meth:`step`.

    Parameters
    ----------
    scenario : Scenario
        Its vehicle, plant, controller settings, disturbances and current; its first
        way-point is the start position, its largest way-point speed the default cruise
        speed.  Path-following laws and ``[navigation]`` are not served yet.
    acceptance_radius : float
        Distance [m] within which a way-point counts as reached (an item's param2 > 0
        overrides it).
    max_range, max_depth : float
        Way-points farther than ``max_range`` [m] from home or deeper than ``max_depth`` [m]
        are refused.
    """

    def __init__(self, scenario, *, acceptance_radius: float = 1.0, max_range: float = 5000.0,
                 max_depth: float = 1000.0):
        for name, v in (("acceptance_radius", acceptance_radius), ("max_range", max_range),
                        ("max_depth", max_depth)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigurationError(f"{name} = {v!r}; allowed: a finite number > 0 [m]", field=name)
        if scenario.path_following:
            raise ConfigurationError(f"law {scenario.controller.law!r}: the live vehicle is flown by the real-time "
                                     "computed-torque controller; allowed: a tracking law (paper, sampled)",
                                     field="controller.law")
        inputs = scenario.build()
        kw = inputs.kwargs
        if kw.get("navigation") is not None:
            raise ConfigurationError("[navigation]: the live vehicle measures its true state (the filter is not in "
                                     "the real-time loop yet); allowed: a scenario without [navigation]",
                                     field="navigation")
        self.scenario = scenario
        self.acceptance_radius = float(acceptance_radius)
        self.max_range, self.max_depth = float(max_range), float(max_depth)
        self.T = float(scenario.controller.T)
        self.vehicle = inputs.vehicle
        self.plant = make_plant(kw["plant"], self.vehicle, self.T, kw["substeps"])
        self.disturbance = kw["disturbance"]
        realism = kw.get("realism")
        current = getattr(realism, "current", None) if realism is not None else None
        self.current_ned = np.zeros(3) if current is None else np.asarray(current.mean, dtype=float)
        c = scenario.controller
        self._controller_kwargs = dict(
            T=self.T, law=scenario.control_law, pd_eigenvalues=c.pd_eigenvalues, observer=kw["observer"],
            prediction_iterations=c.prediction_iterations, law_settings=c.law_settings,
            thrusters=kw.get("thrusters") if self.vehicle.thrusters else None, w_max=scenario.mission.w_max,
            omega_f=scenario.mission.omega_f, decel=scenario.mission.decel, turn_rate=scenario.mission.turn_rate,
            max_turn_angle=scenario.mission.max_turn_angle, max_pitch=scenario.mission.max_pitch,
            parameterisation=scenario.mission.parameterisation,
            while_compiling="wait")           # the server compiles ahead (warm_up), in its own time
        home = scenario.home
        self.home = None if home is None else (float(home.latitude), float(home.longitude))
        w = np.asarray(scenario.mission.waypoints, dtype=float)
        self.cruise_speed = float(w[:, 3].max()) if w.shape[1] > 3 and w[:, 3].max() > 0 else 0.5
        self.max_speed = 3.0
        self.eta = np.zeros(6)
        self.eta[:3] = w[0, :3]
        self.nu = np.zeros(6)
        self.tau = np.zeros(6)
        self.thrust = np.zeros(len(self.vehicle.thrusters))
        self.pwm = np.full(len(self.vehicle.thrusters), 1500.0)
        self.t = 0.0
        self.items: list[Item] = []           # the mission as the ground station sent it
        self._positions: tuple = (None, [])   # (the items, their way-points' positions), for waypoint_positions
        self.controller: RealtimeController | None = None
        self.mode = "MANUAL"                  # ArduSub's flight mode (auvtrack.live.modes); ArduSub boots in MANUAL
        self.paused = False                   # a started mission left for a hold, GUIDED or SURFACE
        self._guided = False                  # flying to a GUIDED target
        self.notices: list[str] = []          # the planner's warnings of the way-points given, for the pilot
        self._start_at = 0                    # the item a mission starts from (MISSION_SET_CURRENT before the start)
        self._hold: tuple | None = None       # (seq, seconds) of the hold way-point the planner stops at
        self._hold_until: float | None = None # [s] when the hold there ends
        self.started = False
        self.planned: list[_Planned] = []     # way-points given to the planner, in mission order
        self._given = 0                       # items of self.items read into the planner
        self._base_speed = self.cruise_speed  # the speed a mission starts with (DO_CHANGE_SPEED commands set it)
        self._speed = self.cruise_speed       # for the way-points read next
        self._last_point = tuple(self.eta[:3].tolist())   # the planner's last way-point
        self.current = 0                      # index into self.planned of the next way-point to reach
        self.reached: list[int] = []          # item seqs reached since the link last took them
        self.failed: str | None = None        # why the controller stopped (a diverged run)

    def warm_up(self) -> None:
        """Compile the controller and the planner now (a first step would otherwise stall the loop for as long as
        numba compiles, up to a minute on an empty cache): one step of a throw-away controller, state unchanged."""
        ctl = RealtimeController(self.vehicle, self.eta[:3].copy(), start_heading=float(self.eta[5]),
                                 speed=self.cruise_speed, **self._controller_kwargs)
        ctl.add_waypoint((self.eta[0] + 10.0, self.eta[1], self.eta[2]), self.cruise_speed)
        if self.vehicle.thrusters:
            ctl.step_thrusters(0.0, self.eta, self.nu)
        else:
            ctl.step(0.0, self.eta, self.nu)
        self.plant.step(self.eta, self.nu, np.zeros(6))

    # -- state --------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self.controller is not None

    @property
    def current_seq(self) -> int:
        """The sequence number of the mission item the vehicle heads for: 0 before the start, the count when all
        are reached."""
        if not self.started:
            return self._start_at
        if self.current < len(self.planned):
            return self.planned[self.current].seq
        return len(self.items)

    @property
    def velocity_ned(self) -> np.ndarray:
        out = np.empty(6)
        J_times_into(self.eta, self.nu, out)
        return out[:3]

    @property
    def geodetic(self) -> tuple[float, float] | None:
        """(latitude, longitude) [deg] of the vehicle, or None without a home."""
        return None if self.home is None else ned_to_geodetic(self.eta[0], self.eta[1], self.home)

    @property
    def waypoint_positions(self) -> list[tuple[float, float, float]]:
        """NED positions [m] of the mission's way-point items, in order (whether given to the planner or not)."""
        from auvtrack.live.mission import item_meaning

        if self._positions[0] is not self.items:
            points = []
            for item in self.items:
                meaning = item_meaning(item, home=self.home, max_range=self.max_range, max_depth=self.max_depth,
                                       max_speed=self.max_speed)
                if isinstance(meaning, WayPoint):
                    points.append(meaning.position)
            self._positions = (self.items, points)
        return list(self._positions[1])

    @property
    def reference(self):
        """(eta_d, eta_d_dot) of the last control step, or None (disarmed)."""
        return None if self.controller is None else self.controller.last_reference

    # -- commands -----------------------------------------------------------------------------
    def arm(self) -> None:
        """Arm: a controller starts at the vehicle's pose and holds it."""
        if self.controller is not None:
            return
        if self.failed:
            raise MissionRefused(f"the vehicle stopped: {self.failed}")
        self.controller = self._new_controller()
        self.started, self.paused = False, False
        self.planned, self._given, self.current = [], 0, 0
        self._hold, self._hold_until = None, None
        self._speed = self._base_speed
        self._last_point = tuple(self.eta[:3].tolist())
        if self.mode == "AUTO" and self.items:    # armed in AUTO: the mission starts (as ArduSub's)
            self.start()

    def _new_controller(self) -> RealtimeController:
        """A controller that starts at the vehicle's pose and holds it."""
        return RealtimeController(self.vehicle, self.eta[:3].copy(), start_heading=float(self.eta[5]),
                                  start_pitch=float(self.eta[4]), speed=self.cruise_speed, **self._controller_kwargs)

    # -- flight modes (auvtrack.live.modes) -------------------------------------------------------
    def set_mode(self, name: str) -> None:
        """Switch to ArduSub's mode ``name`` (see :mod:`auvtrack.live.modes`): AUTO flies the mission (starts it,
        or resumes it where it paused); MANUAL, STABILIZE, ALT_HOLD and POSHOLD hold the pose where they were
        entered (a mission pauses); GUIDED holds and flies to each target (:meth:`goto`); SURFACE ascends to the
        surface above the vehicle.  Disarmed, the mode is kept for the arming.

        Raises
        ------
        MissionRefused
            For a mode this vehicle does not fly, AUTO without a mission, or a way-point the planner refuses
            (nothing changed).
        """
        from auvtrack.live.modes import FLOWN, HOLDS

        if name not in FLOWN:
            raise MissionRefused(f"mode {name}: not flown by this vehicle; allowed: {', '.join(FLOWN)}")
        if name == "AUTO" and not self.items:
            raise MissionRefused("mode AUTO: there is no mission; upload one first")
        moving = self.mode in ("AUTO", "SURFACE") or (self.mode == "GUIDED" and self._guided)
        if self.controller is not None and name != self.mode:
            if name == "AUTO":
                if not self.started:
                    self.start()
                elif self.paused:
                    self._resume()
            elif name == "SURFACE":
                self._fly_from_here([(float(self.eta[0]), float(self.eta[1]), 0.0)] if self.eta[2] > SAME_POINT
                                    else [])
            elif (name in HOLDS or name == "GUIDED") and moving:
                self._fly_from_here([])
        if name != self.mode:
            self._guided = False
        self.mode = name

    def goto(self, position) -> None:
        """GUIDED: fly from here to ``position`` (NED [m]) and hold there; a started mission stays paused.

        Raises
        ------
        MissionRefused
            Outside GUIDED, disarmed, or for a target the planner refuses (nothing changed).
        """
        if self.mode != "GUIDED":
            raise MissionRefused(f"a target needs mode GUIDED (the mode is {self.mode})")
        if self.controller is None:
            raise MissionRefused("the vehicle is not armed")
        p = tuple(float(v) for v in position)
        self._fly_from_here([p] if math.dist(p, self.eta[:3].tolist()) >= SAME_POINT else [])
        self._guided = True

    def _fly_from_here(self, points) -> None:
        """A new controller at the vehicle's pose flying ``points`` (none: it holds); a started mission pauses."""
        from auvtrack.errors import PlanningError

        ctl = self._new_controller()
        for p in points:
            try:
                ctl.add_waypoint(p, self._speed)
            except PlanningError as exc:
                raise MissionRefused(f"the target {list(p)}: {exc}") from None
        self.controller = ctl
        self.paused = self.started and not self.finished

    def _resume(self) -> None:
        """AUTO after a pause: a controller from here through the way-points the vehicle has not reached."""
        ctl = self._new_controller()
        saved = (self._given, self._last_point, self.planned)
        nxt = self.planned[self.current].seq if self.current < len(self.planned) else None
        self._given = next((i for i, item in enumerate(self.items) if item.seq == nxt), self._given)
        self._last_point, self.planned = tuple(self.eta[:3].tolist()), self.planned[:self.current]
        hold, self._hold, self._hold_until = self._hold, None, None    # a hold ahead is met again; one under way ends
        try:
            self._give(self.items, ctl)
        except MissionRefused:
            self._given, self._last_point, self.planned = saved
            self._hold = hold
            raise
        self.controller, self.paused = ctl, False

    def disarm(self) -> None:
        """Disarm: no force from the next step; the mission stays."""
        self.controller = None
        self.started = False
        self.tau[:] = 0.0
        self.thrust[:] = 0.0
        self.pwm[:] = 1500.0

    def start(self) -> None:
        """Start the mission: its way-points go to the planner.

        Raises
        ------
        MissionRefused
            If the vehicle is not armed, has no mission, or the planner refuses a way-point.
        """
        if self.controller is None:
            raise MissionRefused("the vehicle is not armed")
        if not self.items:
            raise MissionRefused("there is no mission")
        if not self.started:
            self._given = self._start_at
            trial = copy.deepcopy(self.controller.reference)
            self._give(self.items, None, reference=trial)          # raises, changing nothing
            self._give(self.items, self.controller)
            self.started = True
        elif self.paused:
            self._resume()
        self.mode = "AUTO"

    def set_current(self, seq: int) -> None:
        """The mission goes on from item ``seq`` (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT): before the start,
        the start begins there; once started, a controller from the vehicle's pose flies the items from ``seq``
        on (the way-points reached stay reached; a pause stays a pause until AUTO).

        Raises
        ------
        MissionRefused
            For a sequence number outside the mission, or a way-point the planner refuses (nothing changed).
        """
        if isinstance(seq, bool) or not (isinstance(seq, (int, float)) and float(seq).is_integer()
                                         and 0 <= seq < len(self.items)):
            raise MissionRefused(f"mission item {seq!r}: the mission has {len(self.items)} items; allowed: 0 .. "
                                 f"{len(self.items) - 1}" if self.items else f"mission item {seq!r}: there is no "
                                 "mission")
        seq = int(seq)
        if not self.started or self.controller is None:
            self._start_at = seq
            return
        if self.paused:                       # resumed from there by AUTO
            self.planned = self.planned[:self.current]
            self._given, self._hold, self._hold_until = seq, None, None
            return
        ctl = self._new_controller()
        saved = (self._given, self._last_point, self.planned, self._hold, self._hold_until)
        self._given, self._last_point = seq, tuple(self.eta[:3].tolist())
        self.planned, self._hold, self._hold_until = self.planned[:self.current], None, None
        try:
            self._give(self.items, ctl)
        except MissionRefused:
            self._given, self._last_point, self.planned, self._hold, self._hold_until = saved
            raise
        self.controller = ctl

    def set_speed(self, speed: float) -> None:
        """The surge speed [m/s] of the way-points given to the planner from now on (the path already planned keeps
        its speeds); it holds across a disarm and a new arming."""
        if isinstance(speed, bool) or not (isinstance(speed, (int, float)) and math.isfinite(speed)
                                           and 0.0 < speed <= self.max_speed):
            raise MissionRefused(f"speed {speed!r} m/s; allowed: (0, {self.max_speed:g}]")
        self._speed = self._base_speed = float(speed)

    def replace_mission(self, items: list[Item]) -> None:
        """A new mission.  Before the start it replaces the old one.  Once started, the way-points already given
        to the planner cannot change: the new mission must begin with the old one, and its further items
        extend the path.

        Raises
        ------
        MissionRefused
            Naming the item that changes a flown one, or the way-point the planner refuses.
        """
        from auvtrack.live.mission import item_meaning

        for item in items:
            item_meaning(item, home=self.home, max_range=self.max_range, max_depth=self.max_depth,
                         max_speed=self.max_speed)
        if not self.started:
            if items:
                self._dry_run(items)
            self.items = list(items)
            self._given = 0
            return
        for old, new in zip(self.items[: self._given], items):
            if dataclasses.replace(old, seq=0) != dataclasses.replace(new, seq=0):
                raise MissionRefused(f"item {new.seq} changes a way-point the planner already has; allowed: the "
                                     f"flown mission's {self._given} items first, then new ones")
        if len(items) < self._given:
            raise MissionRefused(f"{len(items)} items: the planner already has {self._given}; allowed: a mission "
                                 "that begins with them")
        trial = copy.deepcopy(self.controller.reference)
        self._give(items, None, reference=trial)              # raises, changing nothing
        self._give(items, self.controller)                    # (refused only by a broken controller: unchanged)
        self.items = list(items)

    def append(self, position) -> Item | None:
        """A way-point [m] (NED) appended to the mission (a set-point of the ground station); flown at once when
        the vehicle is armed.  None for the last way-point again (a repeated set-point adds nothing).

        Raises
        ------
        MissionRefused
            For a mission of :data:`MISSION_ITEMS_MAX` items already, or a way-point the planner refuses.
        """
        m = _mav()
        x, y, z = (float(v) for v in position)
        if len(self.items) >= MISSION_ITEMS_MAX:
            raise MissionRefused(f"the mission has {len(self.items)} items: at most {MISSION_ITEMS_MAX}")
        points = self.waypoint_positions
        last = points[-1] if points else tuple(self.eta[:3].tolist())
        if math.dist((x, y, z), last) < SAME_POINT:
            return None                       # a repeated set-point (ground stations resend them): nothing new
        item = Item(seq=len(self.items), frame=m.MAV_FRAME_LOCAL_NED, command=m.MAV_CMD_NAV_WAYPOINT, param1=0.0,
                    param2=0.0, param3=0.0, param4=0.0, x=int(round(x * 1e4)), y=int(round(y * 1e4)), z=z)
        self.replace_mission(self.items + [item])
        if self.controller is not None and not self.started:
            self.start()
        return item

    def clear(self) -> None:
        """Clear the mission: refused once started (the planner's path cannot be cut)."""
        if self.started and not self.finished:
            raise MissionRefused("the mission is flying: its path cannot be cut; disarm, or clear it once the "
                                 "vehicle holds at its last way-point")
        self.items, self._given, self.planned, self.current, self.started = [], 0, [], 0, False
        self._hold, self._hold_until, self._start_at = None, None, 0

    @property
    def finished(self) -> bool:
        """Every way-point of the mission given to the planner has been reached."""
        return self.started and self.current >= len(self.planned) and self._given == len(self.items)

    # -- the planner --------------------------------------------------------------------------
    def _dry_run(self, items: list[Item]) -> None:
        trial = RealtimeController(self.vehicle, self.eta[:3].copy(), start_heading=float(self.eta[5]),
                                   start_pitch=float(self.eta[4]), speed=self.cruise_speed,
                                   **self._controller_kwargs).reference
        saved = (self._given, self._last_point)
        try:
            self._given, self._last_point = 0, tuple(self.eta[:3].tolist())
            self._give(items, None, reference=trial)
        finally:
            self._given, self._last_point = saved

    def _give(self, items: list[Item], controller, reference=None) -> None:
        """Items from ``self._given`` on to the planner of ``controller`` (or to ``reference`` only, a trial)."""
        from auvtrack.live.mission import item_meaning

        ref = controller.reference if controller is not None else reference
        if controller is not None and self._hold is not None:
            return                            # after the hold: the items wait for it to end
        speed = self._speed
        planned = []
        last = self._last_point
        given = len(items)
        for index, item in enumerate(items[self._given:], start=self._given):
            meaning = item_meaning(item, home=self.home, max_range=self.max_range, max_depth=self.max_depth,
                                   max_speed=self.max_speed)
            if isinstance(meaning, SpeedChange):
                speed = speed if meaning.speed is None else meaning.speed
                continue
            assert isinstance(meaning, WayPoint)
            p = meaning.position
            if math.dist(p, last) >= SAME_POINT:
                try:
                    with warnings.catch_warnings(record=True) as said:    # a trial's warnings are the flight's
                        warnings.simplefilter("always" if controller is not None else "ignore")
                        if controller is not None:
                            controller.add_waypoint(p, speed)
                        else:
                            ref.add_waypoint(p, speed)
                except AuvtrackError as exc:      # the planner's refusal, or a controller whose reference broke
                    raise MissionRefused(f"item {item.seq}: {exc}") from None
                for w in said:
                    self.notices.append(f"item {item.seq}: {w.message}")
                last = p
            planned.append(_Planned(item.seq, p, meaning.acceptance_radius or self.acceptance_radius))
            if meaning.hold > 0.0 and controller is not None:    # the planner stops here: the rest after the hold
                self._hold, self._hold_until = (item.seq, meaning.hold), None
                given = index + 1
                break
        if controller is not None:
            self.planned.extend(planned)
            self._given = given
            self._speed, self._last_point = speed, last

    # -- one period ---------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one control period T: the controller's force (none when disarmed), the plant, the reached
        way-points."""
        if self.controller is not None and self.failed is None:
            try:
                if self.vehicle.thrusters:
                    self.thrust, self.pwm = self.controller.step_thrusters(self.t, self.eta, self.nu)
                    self.tau = self.controller.last_tau
                else:
                    self.tau = self.controller.step(self.t, self.eta, self.nu)
            except AuvtrackError as exc:
                self.failed = str(exc)
                self.disarm()
        d = np.asarray(self.disturbance(np.array([self.t]))[0], dtype=float) if self.disturbance is not None else None
        nu_c = np.zeros(6)
        if self.current_ned.any():
            R = rotation_matrix(*self.eta[3:])
            nu_c[:3] = R.T @ self.current_ned
        eta, nu = self.plant.step(self.eta, self.nu, self.tau, d, nu_c)
        if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
            self.failed = f"the plant's state is not finite at t = {self.t:.1f} s"
            self.disarm()
        else:
            self.eta, self.nu = eta, nu
        self.t = round(self.t + self.T, 9)
        while self.started and self.current < len(self.planned):
            p = self.planned[self.current]
            if math.dist(self.eta[:3].tolist(), p.position) > p.radius:
                break
            self.reached.append(p.seq)
            self.current += 1
        self._hold_step()

    def _hold_step(self) -> None:
        """A hold way-point reached, the reference at rest there: the hold's clock; at its end, the rest."""
        if self._hold is None or not self.started or self.paused or self.controller is None or self.mode != "AUTO":
            return
        seq, seconds = self._hold
        if seq not in {p.seq for p in self.planned[:self.current]} or not self.controller.reference.at_rest:
            return
        if self._hold_until is None:
            self._hold_until = self.t + seconds
        elif self.t >= self._hold_until - 1e-9:
            self._hold, self._hold_until = None, None
            self._give(self.items, self.controller)


def warm_up_served(name: str) -> None:
    """Compile what ``auvtrack serve`` of the scenario ``name`` (shipped name or file) runs: its warm-up step."""
    from auvtrack.io.scenario import find_scenario

    LiveVehicle(find_scenario(name)).warm_up()


def served_units(names) -> list:
    """The compile-ahead units (:class:`~auvtrack.sim.ahead.Unit`) of the served vehicles of these scenarios: the
    real-time controller with its online planner, and the plant, for each scenario ``auvtrack serve`` flies (a
    tracking law, no navigation in the loop); none for the others."""
    from auvtrack.io.scenario import find_scenario
    from auvtrack.sim.ahead import Unit

    units = []
    for name in names:
        scenario = find_scenario(name)
        if not scenario.path_following and scenario.navigation is None:
            units.append(Unit(f"served vehicle of {name}", warm_up_served, (str(name),)))
    return units


def _mav():
    from auvtrack.live.link import mavlink_module

    return mavlink_module()
