"""``auvtrack serve``: the live vehicle as a MAVLink vehicle that a ground station tasks, seen as an ArduSub.

One loop, one thread: every control period (T / speed of wall time) it reads what has
arrived, steps the :class:`~auvtrack.live.vehicle.LiveVehicle` and sends the telemetry
that is due.  Telemetry rates are in simulated time (``--speed 10`` sends ten times as
many messages a second), except the heartbeat and SYS_STATUS, at 1 Hz of wall time.

Sent
    HEARTBEAT (MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA, ArduSub's mode number and
    flags: :mod:`auvtrack.live.modes`; armed state), SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED,
    GLOBAL_POSITION_INT (with a ``[home]`` in the scenario), VFR_HUD, SERVO_OUTPUT_RAW
    (vehicles with thrusters: the ESC pulse widths), POSITION_TARGET_LOCAL_NED (the
    reference the controller tracks), MISSION_CURRENT, MISSION_ITEM_REACHED, STATUSTEXT.
Taken
    The mission protocol: upload (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT or
    MISSION_ITEM, MISSION_ACK), download (MISSION_REQUEST_LIST, MISSION_REQUEST_INT or
    MISSION_REQUEST), MISSION_CLEAR_ALL; COMMAND_LONG and COMMAND_INT: COMPONENT_ARM_DISARM,
    MISSION_START, DO_SET_MODE, DO_CHANGE_SPEED (others: MAV_RESULT_UNSUPPORTED); SET_MODE;
    SET_POSITION_TARGET_LOCAL_NED (position only): a GUIDED target, else a way-point appended.

A malformed, out-of-order or out-of-range upload is answered with the MISSION_ACK of its
MAV_MISSION_RESULT and changes nothing; bytes that are not MAVLink are ignored.  A ground
station silent for ``heartbeat_timeout`` seconds: the vehicle says so (STATUSTEXT) and
flies on to its last known way-point, where it holds.  With a signing key, messages that
are not signed with it are dropped (one STATUSTEXT per kind of message, at most every
5 s); telemetry is signed and still flows.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np

from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.live.link import is_loopback, mavlink_module, mavutil_module
from auvtrack.live.mission import Item, ItemRefused, item_meaning
from auvtrack.live.modes import MODES, ModeRefused, requested_mode
from auvtrack.live.vehicle import MISSION_ITEMS_MAX, LiveVehicle, MissionRefused

__all__ = ["MavlinkServer", "MISSION_ITEMS_MAX", "check_options"]

#: a mission upload waits this long [s, wall] for an item before it asks again, at most RETRIES times
ITEM_TIMEOUT = 1.0
RETRIES = 5
#: simulated-time rates [Hz] of the telemetry
RATES = {"attitude": 10.0, "position": 10.0, "global": 5.0, "hud": 4.0, "servo": 5.0, "target": 10.0,
         "mission_current": 1.0}


def check_options(speed, heartbeat_timeout) -> None:
    """``--speed`` in [0.01, 1000] and ``--heartbeat-timeout`` > 0, or :class:`ConfigurationError` naming it."""
    if isinstance(speed, bool) or not (isinstance(speed, (int, float)) and math.isfinite(speed)
                                       and 0.01 <= speed <= 1000):
        raise ConfigurationError(f"--speed {speed!r}; allowed: a number in [0.01, 1000]", field="speed")
    if isinstance(heartbeat_timeout, bool) or not (isinstance(heartbeat_timeout, (int, float))
                                                   and 0 < heartbeat_timeout < math.inf):
        raise ConfigurationError(f"--heartbeat-timeout {heartbeat_timeout!r}; allowed: a finite number > 0 [s]",
                                 field="heartbeat_timeout")


@dataclasses.dataclass
class _Upload:
    count: int
    peer: tuple[int, int]
    items: list
    deadline: float
    retries: int = 0


class MavlinkServer:
    """The MAVLink face of a :class:`LiveVehicle`.

    Parameters
    ----------
    vehicle : LiveVehicle
    address : str
        A pymavlink address (checked by :func:`auvtrack.live.link.check_address`).
    speed : float
        Simulated seconds per wall second (1: real time).
    signing_key : bytes, optional
        32 bytes: accept only MAVLink 2 messages signed with it.
    heartbeat_timeout : float
        Wall seconds without a ground-station heartbeat before the failsafe.
    system_id, component_id : int
        The vehicle's MAVLink ids.
    """

    def __init__(self, vehicle: LiveVehicle, address: str, *, speed: float = 1.0, signing_key: bytes | None = None,
                 heartbeat_timeout: float = 5.0, system_id: int = 1, component_id: int = 1, web=None):
        check_options(speed, heartbeat_timeout)
        self.vehicle = vehicle
        self.speed = float(speed)
        self.heartbeat_timeout = float(heartbeat_timeout)
        self.m = mavlink_module()
        mavutil = mavutil_module()
        self.conn = mavutil.mavlink_connection(address, source_system=system_id, source_component=component_id,
                                               dialect="common", autoreconnect=True)
        self.mav = self.conn.mav
        if hasattr(self.conn, "retries"):    # TCP: one connection attempt per try, not six a second apart that
            self.conn.retries = 0            # would stop the vehicle's loop for six seconds
        self._udp = address.startswith("udp")
        if address.startswith("udpout:") and is_loopback(address.split(":")[1]):
            # an unbound UDP socket is bound to every interface by its first send: anyone who reaches its port
            # could command the vehicle; bound to loopback, only this machine can
            self.conn.port.bind(("127.0.0.1", 0))
        self.system_id, self.component_id = system_id, component_id
        self.signed = signing_key is not None
        self._dropped: dict[str, float] = {}
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ConfigurationError("signing key: 32 bytes needed", field="signing_key")
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=self._unsigned)
            _keep_timestamps_of_good_signatures(self.mav)
            self._badsig = 0
        self._finished_upload: tuple | None = None     # (peer, count, result) of the last upload, for a lost ACK
        self._text_id = 0
        self._upload: _Upload | None = None
        self._due = {name: 0.0 for name in RATES}
        self._wall_due = {"heartbeat": 0.0, "status": 0.0}
        self._last_gcs: float | None = None
        self._gcs_lost = False
        self._boot = time.monotonic()
        self.stopped = False
        self.steps = 0
        self.late_steps = 0
        self.web = web                      # a WebView to feed after each step, or None
        self._link_retry = 0.0              # [s, monotonic] when to send again after the link's other end went
        self._link_down = False

    # -- the loop -----------------------------------------------------------------------------
    def run(self, duration: float | None = None) -> None:
        """Serve until :attr:`stopped` is set (or ``duration`` simulated seconds have passed)."""
        period = self.vehicle.T / self.speed
        tick = time.monotonic()
        while not self.stopped and (duration is None or self.vehicle.t < duration):
            self.poll()
            self.vehicle.step()
            self.steps += 1
            self._send_step()
            tick += period
            wait = tick - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif wait < -1.0:                 # more than a second behind: start the clock again
                self.late_steps += 1
                tick = time.monotonic()

    def poll(self) -> None:
        """Handle every message that has arrived."""
        try:
            if time.monotonic() >= self._link_retry:     # (a link whose other end went: tried once a second)
                for msg in self._received():
                    self.handle(msg)
        except (OSError, AttributeError):     # a reset connection, a TCP peer gone (pymavlink's socket closed)
            self._link_lost()
        except ValueError:                    # garbage a lower layer refused
            pass
        self._upload_timeout()
        self._gcs_watch()

    def _received(self, limit: int = 1000):
        """The messages that have arrived, at most ``limit``.

        On UDP a datagram holds whole packets, so the bytes a datagram leaves unparsed are
        garbage (a stray start byte and a length of 254, say): they are dropped with the
        datagram, where a stream parser would wait for them to be completed by the
        ground station's next packets and swallow those.
        """
        if not self._udp:
            for _ in range(limit):
                msg = self.conn.recv_msg()
                if msg is None:
                    return
                yield msg
            return
        mav = self.mav
        for _ in range(limit):
            data = self.conn.recv()
            if not data:
                return
            messages = mav.parse_buffer(data) or []
            if mav.buf_len():                       # the parser's state, as MAVLink.__init__ sets it
                mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, self.m.HEADER_LEN_V1 + 2
            for msg in messages:
                self.conn.post_message(msg)
                yield msg

    def _send_step(self) -> None:
        """:meth:`after_step`, on a link that may have lost its other end: a ground station that closed a TCP
        connection makes every send fail (pymavlink's reconnect is refused); the vehicle flies on, its failsafe
        clock running, and tries the link again once a second until the ground station is back."""
        now = time.monotonic()
        if now < self._link_retry:
            if self.web is not None:
                self.web.record()
            self.vehicle.reached.clear()      # (told again by MISSION_CURRENT once the link is back)
            return
        try:
            self.after_step()
        except (OSError, AttributeError):     # AttributeError: pymavlink's socket gone in a failed reconnect
            self._link_lost()
        else:
            if self._link_down:
                print("auvtrack serve: the link is back", file=sys.stderr, flush=True)
            self._link_down, self._link_retry = False, 0.0

    def _link_lost(self) -> None:
        """The link's other end is gone: said once on stderr; tried again in a second."""
        if not self._link_down:
            print("auvtrack serve: the ground station's end of the link is gone; trying again each second (the "
                  "vehicle flies on; its failsafe counts)", file=sys.stderr, flush=True)
        self._link_down, self._link_retry = True, time.monotonic() + 1.0

    def after_step(self) -> None:
        """Telemetry that is due, and the events of the step."""
        v = self.vehicle
        if self.web is not None:
            self.web.record()
        for seq in v.reached:
            self.mav.mission_item_reached_send(seq)
            self._mission_current()
        v.reached.clear()
        for text in v.notices:                # the planner's warnings, once each, to the pilot
            self.statustext(self.m.MAV_SEVERITY_WARNING, f"planner: {text}")
        v.notices.clear()
        if v.failed and not getattr(self, "_failed_told", False):
            self.statustext(self.m.MAV_SEVERITY_CRITICAL, f"stopped: {v.failed}")
            self._failed_told = True
        now = time.monotonic()
        if now >= self._wall_due["heartbeat"]:
            self._wall_due["heartbeat"] = now + 1.0
            self._heartbeat()
        if now >= self._wall_due["status"]:
            self._wall_due["status"] = now + 1.0
            self._sys_status()
        for name, rate in RATES.items():
            if v.t + 1e-9 >= self._due[name]:
                self._due[name] = v.t + 1.0 / rate
                getattr(self, f"_send_{name}")()

    # -- telemetry ----------------------------------------------------------------------------
    def _time_ms(self) -> int:
        return int(round(self.vehicle.t * 1000.0)) & 0xFFFFFFFF

    def _heartbeat(self) -> None:
        m, v = self.m, self.vehicle
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED        # and the standard flags of the mode, as ArduSub sets them
        if v.mode != "MANUAL":
            base |= m.MAV_MODE_FLAG_STABILIZE_ENABLED
        if v.mode in ("AUTO", "GUIDED"):
            base |= m.MAV_MODE_FLAG_GUIDED_ENABLED
        if v.mode == "AUTO":
            base |= m.MAV_MODE_FLAG_AUTO_ENABLED
        if v.armed:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        state = (m.MAV_STATE_EMERGENCY if v.failed else m.MAV_STATE_CRITICAL if self._gcs_lost
                 else m.MAV_STATE_ACTIVE if v.armed else m.MAV_STATE_STANDBY)
        self.mav.heartbeat_send(m.MAV_TYPE_SUBMARINE, m.MAV_AUTOPILOT_ARDUPILOTMEGA, base, MODES[v.mode], state)

    def _sys_status(self) -> None:
        """SYS_STATUS: the simulated sensors and the controllers, present, enabled and healthy as they are."""
        present, enabled, health = self._sensor_bits()
        self.mav.sys_status_send(present, enabled, health, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
        if self.vehicle.home is not None:
            self._home_position()

    def _sensor_bits(self) -> tuple[int, int, int]:
        """(present, enabled, healthy) MAV_SYS_STATUS_SENSOR bits.

        The served vehicle measures its true state: attitude and rates (gyro, accelerometer,
        compass), depth (absolute pressure) and, with a ``[home]``, a global position (the GPS
        bit, which ground stations read as "global position ok"); all present, enabled and
        healthy.  The tracking controller's loops (rates, attitude, yaw, depth, position) and
        the motor outputs are enabled while armed, unhealthy after a run that failed; the
        pre-arm check passes unless the run failed.
        """
        m, v = self.m, self.vehicle
        sensors = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL | m.MAV_SYS_STATUS_SENSOR_3D_MAG
                   | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
        if v.home is not None:
            sensors |= m.MAV_SYS_STATUS_SENSOR_GPS
        loops = (m.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | m.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                 | m.MAV_SYS_STATUS_SENSOR_YAW_POSITION | m.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                 | m.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        present = sensors | loops | m.MAV_SYS_STATUS_PREARM_CHECK
        enabled = sensors | (loops if v.armed else 0) | m.MAV_SYS_STATUS_PREARM_CHECK
        health = sensors | (0 if v.failed else loops | m.MAV_SYS_STATUS_PREARM_CHECK)
        return present, enabled, health

    def _home_position(self) -> None:
        """HOME_POSITION: the scenario's ``[home]``, the NED origin at the sea surface."""
        lat, lon = self.vehicle.home
        self.mav.home_position_send(int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0.0, 0.0, 0.0,
                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(round(self.vehicle.t * 1e6)))

    def _autopilot_version(self) -> None:
        """AUTOPILOT_VERSION: what the vehicle takes (MISSION_INT, COMMAND_INT, MAVLink 2, local set-points), and
        auvtrack's version as the flight software's (major << 24 | minor << 16 | patch << 8 | 255, released)."""
        m = self.m
        caps = (m.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | m.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | m.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
        self.mav.autopilot_version_send(caps, _version_number(), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                                        self.system_id)

    def _send_attitude(self) -> None:
        e, n = self.vehicle.eta, self.vehicle.nu
        self.mav.attitude_send(self._time_ms(), e[3], e[4], e[5], n[3], n[4], n[5])

    def _send_position(self) -> None:
        e, vel = self.vehicle.eta, self.vehicle.velocity_ned
        self.mav.local_position_ned_send(self._time_ms(), e[0], e[1], e[2], vel[0], vel[1], vel[2])

    def _send_global(self) -> None:
        g = self.vehicle.geodetic
        if g is None:
            return
        e, vel = self.vehicle.eta, self.vehicle.velocity_ned
        hdg = int(round(math.degrees(e[5]) * 100.0)) % 36000
        self.mav.global_position_int_send(self._time_ms(), int(round(g[0] * 1e7)), int(round(g[1] * 1e7)),
                                          int(round(-e[2] * 1000.0)), int(round(-e[2] * 1000.0)),
                                          *(int(np.clip(round(c * 100.0), -32767, 32767)) for c in vel), hdg)

    def _send_hud(self) -> None:
        v = self.vehicle
        vel = v.velocity_ned
        water = float(np.linalg.norm(vel - v.current_ned))
        heading = int(round(math.degrees(v.eta[5]))) % 360
        self.mav.vfr_hud_send(water, float(np.hypot(vel[0], vel[1])), heading, 0, -float(v.eta[2]), -float(vel[2]))

    def _send_servo(self) -> None:
        pwm = self.vehicle.pwm
        if not len(pwm):
            return
        out = [int(round(p)) for p in pwm[:16]] + [0] * (16 - min(len(pwm), 16))
        self.mav.servo_output_raw_send(int(round(self.vehicle.t * 1e6)) & 0xFFFFFFFF, 0, *out)

    def _send_target(self) -> None:
        ref = self.vehicle.reference
        if ref is None:
            return
        eta_d, vel = ref                               # eta_d and its time derivative: NED velocity, Euler rates
        self.mav.position_target_local_ned_send(self._time_ms(), self.m.MAV_FRAME_LOCAL_NED, 0b0000_0001_1100_0000,
                                                eta_d[0], eta_d[1], eta_d[2], vel[0], vel[1], vel[2], 0, 0, 0,
                                                eta_d[5], vel[5])

    def _send_mission_current(self) -> None:
        self._mission_current()

    def _mission_current(self) -> None:
        v = self.vehicle
        m = self.m
        state = (m.MISSION_STATE_NO_MISSION if not v.items else m.MISSION_STATE_COMPLETE if v.finished
                 else m.MISSION_STATE_ACTIVE if v.started else m.MISSION_STATE_NOT_STARTED)
        total = len(v.items) if v.items else 0xFFFF          # UINT16_MAX: no mission
        self.mav.mission_current_send(min(v.current_seq, 0xFFFF), total, state)

    def statustext(self, severity: int, text: str) -> None:
        """A STATUSTEXT; a text longer than one message's 50 bytes goes in chunks (MAVLink 2: the same ``id``,
        ``chunk_seq`` 0, 1, ...; the last chunk shorter than 50 bytes, an empty one when the text fills the last)."""
        data = text.encode("utf-8")
        if len(data) <= 50:
            self.mav.statustext_send(severity, data)
            return
        self._text_id = self._text_id % 65535 + 1
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")
        for seq, chunk in enumerate(chunks):
            self.mav.statustext_send(severity, chunk, self._text_id, seq)

    # -- what arrives -------------------------------------------------------------------------
    def _unsigned(self, mav, msg_id) -> bool:
        """Signing on: a message that is unsigned, or signed with another key, is dropped (and told, at most every
        5 s per kind).  pymavlink asks this for both; a bad signature has just been counted."""
        name = self.m.mavlink_map[msg_id].msgname if msg_id in self.m.mavlink_map else str(msg_id)
        badly = mav.signing.badsig_count > self._badsig
        self._badsig = mav.signing.badsig_count
        self._told_dropped(name, "wrongly signed" if badly else "unsigned")
        return False

    def _told_dropped(self, name: str, why: str) -> None:
        now = time.monotonic()
        if now >= self._dropped.get(name, 0.0):
            self._dropped[name] = now + 5.0
            self.statustext(self.m.MAV_SEVERITY_WARNING, f"dropped {why} {name}")

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", self.system_id)
        tc = getattr(msg, "target_component", self.component_id)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    def handle(self, msg) -> None:
        """One message from the ground station."""
        kind = msg.get_type()
        if kind == "BAD_DATA":                  # garbage, or a message whose signature _unsigned refused (told there)
            return
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            return                              # our own echo
        if kind == "HEARTBEAT":
            if msg.type == self.m.MAV_TYPE_GCS:  # a ground station's, not another vehicle's
                self._last_gcs = time.monotonic()
            return
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None and self._for_us(msg):
            handler(msg)

    def _gcs_watch(self) -> None:
        if self._last_gcs is None:
            return
        silent = time.monotonic() - self._last_gcs
        if silent > self.heartbeat_timeout and not self._gcs_lost:
            self._gcs_lost = True
            self.statustext(self.m.MAV_SEVERITY_WARNING, "ground station lost: finishing, then holding")
        elif silent <= self.heartbeat_timeout and self._gcs_lost:
            self._gcs_lost = False
            self.statustext(self.m.MAV_SEVERITY_INFO, "ground station back")

    @property
    def gcs_lost(self) -> bool:
        return self._gcs_lost

    # mission upload
    def _ack(self, peer, code: int) -> None:
        self.mav.mission_ack_send(peer[0], peer[1], code, self.m.MAV_MISSION_TYPE_MISSION)

    def _other_type(self, msg, peer) -> bool:
        """A fence or rally message: answered MAV_MISSION_UNSUPPORTED in its own mission type (True)."""
        kind = getattr(msg, "mission_type", self.m.MAV_MISSION_TYPE_MISSION)
        if kind == self.m.MAV_MISSION_TYPE_MISSION:
            return False
        self.mav.mission_ack_send(peer[0], peer[1], self.m.MAV_MISSION_UNSUPPORTED, kind)
        return True

    def _on_mission_count(self, msg) -> None:
        m = self.m
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._other_type(msg, peer):
            return
        if msg.count == 0:
            self._clear(peer)
            return
        if msg.count > MISSION_ITEMS_MAX:
            self._ack(peer, m.MAV_MISSION_NO_SPACE)
            self.statustext(m.MAV_SEVERITY_WARNING, f"mission of {msg.count} items: at most {MISSION_ITEMS_MAX}")
            return
        self._upload = _Upload(msg.count, peer, [], time.monotonic() + ITEM_TIMEOUT)
        self._request(0)

    def _request(self, seq: int) -> None:
        u = self._upload
        self.mav.mission_request_int_send(u.peer[0], u.peer[1], seq, self.m.MAV_MISSION_TYPE_MISSION)

    def _upload_timeout(self) -> None:
        u = self._upload
        if u is None or time.monotonic() < u.deadline:
            return
        u.retries += 1
        if u.retries > RETRIES:
            self._ack(u.peer, self.m.MAV_MISSION_OPERATION_CANCELLED)
            self.statustext(self.m.MAV_SEVERITY_WARNING, "mission upload timed out: mission unchanged")
            self._upload = None
            return
        u.deadline = time.monotonic() + ITEM_TIMEOUT
        self._request(len(u.items))

    def _on_mission_item_int(self, msg) -> None:
        self._item(msg)

    def _on_mission_item(self, msg) -> None:
        self._item(msg)

    def _item(self, msg) -> None:
        m = self.m
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        u = self._upload
        if self._other_type(msg, peer):
            return
        if u is None:
            done = self._finished_upload
            if done is not None and done[0] == peer and msg.seq == done[1] - 1:
                self._ack(peer, done[2])             # the last item again: the ground station lost the ACK
                return
            self._ack(peer, m.MAV_MISSION_INVALID_SEQUENCE)      # an item with no upload under way
            return
        expected = len(u.items)
        if msg.seq == expected - 1:                             # a repeat: ask for the next again
            self._request(expected)
            return
        if msg.seq != expected:
            self._upload = None
            self._ack(peer, m.MAV_MISSION_INVALID_SEQUENCE)
            self.statustext(m.MAV_SEVERITY_WARNING, f"item {msg.seq} out of sequence ({expected} expected)")
            return
        try:
            item = Item.from_message(msg)
            from auvtrack.live.mission import item_meaning

            v = self.vehicle
            item_meaning(item, home=v.home, max_range=v.max_range, max_depth=v.max_depth, max_speed=v.max_speed)
        except ItemRefused as exc:
            self._upload = None
            self._ack(peer, exc.code)
            self.statustext(m.MAV_SEVERITY_WARNING, exc.text)
            return
        u.items.append(item)
        if len(u.items) < u.count:
            u.deadline = time.monotonic() + ITEM_TIMEOUT
            u.retries = 0
            self._request(len(u.items))
            return
        self._upload = None
        try:
            self.vehicle.replace_mission(u.items)
        except (MissionRefused, ItemRefused) as exc:
            result = m.MAV_MISSION_DENIED if isinstance(exc, MissionRefused) else exc.code
            self._finished_upload = (peer, u.count, result)
            self._ack(peer, result)
            self.statustext(m.MAV_SEVERITY_WARNING, str(exc))
            return
        self._finished_upload = (peer, u.count, m.MAV_MISSION_ACCEPTED)
        self._ack(peer, m.MAV_MISSION_ACCEPTED)
        self._mission_current()

    # mission download
    def _on_mission_request_list(self, msg) -> None:
        m = self.m
        if getattr(msg, "mission_type", m.MAV_MISSION_TYPE_MISSION) != m.MAV_MISSION_TYPE_MISSION:
            self.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type)
            return        # no fence or rally points: an empty list of them
        self.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), len(self.vehicle.items),
                                    m.MAV_MISSION_TYPE_MISSION)

    def _on_mission_request_int(self, msg) -> None:
        self._send_item(msg, as_int=True)

    def _on_mission_request(self, msg) -> None:
        self._send_item(msg, as_int=False)           # the float form asked: MISSION_ITEM

    def _send_item(self, msg, *, as_int: bool) -> None:
        items = self.vehicle.items
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._other_type(msg, peer):
            return
        if not 0 <= msg.seq < len(items):
            self._ack(peer, self.m.MAV_MISSION_INVALID_SEQUENCE)
            return
        items[msg.seq].send(self.mav, *peer, as_int=as_int)

    def _on_mission_set_current(self, msg) -> None:
        """MISSION_SET_CURRENT: answered with MISSION_CURRENT (a refusal with a STATUSTEXT that says why)."""
        try:
            self.vehicle.set_current(msg.seq)
        except MissionRefused as exc:
            self.statustext(self.m.MAV_SEVERITY_WARNING, str(exc))
        self._mission_current()

    def _on_mission_ack(self, msg) -> None:
        pass                                   # the end of a download

    def _on_mission_clear_all(self, msg) -> None:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._other_type(msg, peer):
            return
        self._clear(peer)

    def _clear(self, peer) -> None:
        try:
            self.vehicle.clear()
        except MissionRefused as exc:
            self._ack(peer, self.m.MAV_MISSION_DENIED)
            self.statustext(self.m.MAV_SEVERITY_WARNING, str(exc))
            return
        self._ack(peer, self.m.MAV_MISSION_ACCEPTED)
        self._mission_current()

    # commands
    def _on_command_long(self, msg) -> None:
        self._command(msg, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7))

    def _on_command_int(self, msg) -> None:
        """COMMAND_INT: the commands COMMAND_LONG takes (x, y as their integers, z as param7)."""
        self._command(msg, (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z))

    def _command(self, msg, params) -> None:
        m, v = self.m, self.vehicle
        result = m.MAV_RESULT_ACCEPTED
        try:
            if msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
                if params[0] == 1.0:
                    v.arm()
                elif params[0] == 0.0:
                    v.disarm()
                else:
                    result = m.MAV_RESULT_DENIED
            elif msg.command == m.MAV_CMD_MISSION_START:
                v.start()
            elif msg.command == m.MAV_CMD_DO_SET_MODE:
                self._set_mode(params[0], params[1], params[2])
            elif msg.command == m.MAV_CMD_DO_SET_MISSION_CURRENT:
                v.set_current(params[0])
                self._mission_current()
            elif msg.command == m.MAV_CMD_DO_REPOSITION:
                self._reposition(msg, params)
            elif msg.command in (m.MAV_CMD_REQUEST_MESSAGE, m.MAV_CMD_GET_HOME_POSITION,
                                 m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
                wanted = {m.MAV_CMD_GET_HOME_POSITION: m.MAVLINK_MSG_ID_HOME_POSITION,
                          m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: m.MAVLINK_MSG_ID_AUTOPILOT_VERSION}
                send = self._requested(wanted.get(msg.command, params[0]))
                if send is None:
                    result = m.MAV_RESULT_DENIED
                else:                              # acknowledged first, then the message (as the spec orders)
                    self.mav.command_ack_send(msg.command, result)
                    send()
                    return
            elif msg.command == m.MAV_CMD_DO_CHANGE_SPEED and (params[1] == -1.0 or params[1] != params[1]):
                self.statustext(m.MAV_SEVERITY_INFO, "speed unchanged (-1 or NaN: no change, as in a mission item)")
            elif msg.command == m.MAV_CMD_DO_CHANGE_SPEED:
                v.set_speed(params[1])
                self.statustext(m.MAV_SEVERITY_INFO, f"speed {params[1]:g} m/s for the way-points that come from "
                                "now on (the planned path keeps its speeds)")
            else:
                result = m.MAV_RESULT_UNSUPPORTED
        except (MissionRefused, AuvtrackError, ModeRefused) as exc:
            result = m.MAV_RESULT_DENIED
            self.statustext(m.MAV_SEVERITY_WARNING, str(exc))
        self.mav.command_ack_send(msg.command, result)

    def _reposition(self, msg, params) -> None:
        """DO_REPOSITION: fly to a latitude, longitude and altitude (NaN: where the vehicle is) in GUIDED (param2
        bit MAV_DO_REPOSITION_FLAGS_CHANGE_MODE switches to GUIDED first); checked as a mission item is."""
        m, v = self.m, self.vehicle
        if v.mode != "GUIDED" and not int(params[1] if params[1] == params[1] else 0) & \
                m.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
            raise MissionRefused(f"DO_REPOSITION needs mode GUIDED (the mode is {v.mode}), or param2 "
                                 "MAV_DO_REPOSITION_FLAGS_CHANGE_MODE")
        as_int = msg.get_type() == "COMMAND_INT"
        frame = msg.frame if as_int else m.MAV_FRAME_GLOBAL
        scale = 1.0 if as_int else 1e7        # COMMAND_INT carries degrees x 1e7, COMMAND_LONG degrees

        def unset(c):                         # NaN, or in COMMAND_INT INT32_MAX: the vehicle's own
            return c != c or (as_int and c == 2 ** 31 - 1)

        here = v.geodetic
        lat, lon, alt = params[4], params[5], params[6]
        if here is not None:
            lat = here[0] * 1e7 / scale if unset(lat) else lat
            lon = here[1] * 1e7 / scale if unset(lon) else lon
        alt = -float(v.eta[2]) if alt != alt else alt
        if not all(math.isfinite(c) for c in (lat, lon)):
            raise MissionRefused("DO_REPOSITION: a latitude and longitude are needed (the scenario has no [home])")
        item = Item(0, frame, m.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, int(round(lat * scale)),
                    int(round(lon * scale)), float(alt))
        try:
            meaning = item_meaning(item, home=v.home, max_range=v.max_range, max_depth=v.max_depth,
                                   max_speed=v.max_speed)
        except ItemRefused as exc:
            raise MissionRefused(f"DO_REPOSITION: {exc.text.removeprefix('item 0: ')}") from None
        if v.mode != "GUIDED":
            v.set_mode("GUIDED")
        v.goto(meaning.position)

    def _requested(self, message_id):
        """The sender of the message a MAV_CMD_REQUEST_MESSAGE asks for, or None (one the vehicle does not send)."""
        m = self.m
        senders = {m.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat, m.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
                   m.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
                   m.MAVLINK_MSG_ID_ATTITUDE: self._send_attitude,
                   m.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._send_position,
                   m.MAVLINK_MSG_ID_MISSION_CURRENT: self._send_mission_current}
        if self.vehicle.home is not None:
            senders[m.MAVLINK_MSG_ID_HOME_POSITION] = self._home_position
            senders[m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] = self._send_global
        if message_id == m.MAVLINK_MSG_ID_HOME_POSITION and self.vehicle.home is None:
            self.statustext(m.MAV_SEVERITY_WARNING, "no home position: the scenario has no [home] (latitude, "
                            "longitude)")
        return senders.get(int(message_id)) if message_id == message_id else None

    def _on_set_mode(self, msg) -> None:
        """SET_MODE: answered as ArduSub answers it, with the COMMAND_ACK of MAV_CMD_DO_SET_MODE."""
        m = self.m
        if msg.target_system not in (0, self.system_id):
            return
        result = m.MAV_RESULT_ACCEPTED
        try:
            self._set_mode(msg.base_mode, msg.custom_mode)
        except (MissionRefused, AuvtrackError, ModeRefused) as exc:
            result = m.MAV_RESULT_DENIED
            self.statustext(m.MAV_SEVERITY_WARNING, str(exc))
        self.mav.command_ack_send(m.MAV_CMD_DO_SET_MODE, result)

    def _set_mode(self, base, custom, sub=0.0) -> None:
        name = requested_mode(base, custom, sub)
        before = self.vehicle.mode
        self.vehicle.set_mode(name)
        if name != before:
            self.statustext(self.m.MAV_SEVERITY_INFO, f"mode {name}")
        self._heartbeat()                     # the new mode at once, as ArduSub does

    def _on_set_position_target_local_ned(self, msg) -> None:
        m = self.m
        if msg.coordinate_frame != m.MAV_FRAME_LOCAL_NED or msg.type_mask & 0b111:
            self.statustext(m.MAV_SEVERITY_WARNING, "set-point: a position in MAV_FRAME_LOCAL_NED is needed")
            return
        p = (msg.x, msg.y, msg.z)
        if not all(math.isfinite(c) for c in p):
            self.statustext(m.MAV_SEVERITY_WARNING, "set-point: not a finite position")
            return
        try:
            if self.vehicle.mode == "GUIDED":     # a target to fly to, not a mission item
                self.vehicle.goto(p)
            else:
                self.vehicle.append(p)
        except (MissionRefused, ItemRefused) as exc:
            self.statustext(m.MAV_SEVERITY_WARNING, f"set-point refused: {exc}")
            return
        self._mission_current()

    def close(self) -> None:
        try:
            self.conn.close()
        except (OSError, AttributeError):     # a TCP link whose reconnect failed has no socket left to close
            pass
        if self.web is not None:
            self.web.close()

    def describe(self) -> str:
        return (f"MAV_TYPE_SUBMARINE, system {self.system_id}, T = {self.vehicle.T} s, speed x{self.speed:g}"
                f"{', signed' if self.signed else ''}")


def _version_number() -> int:
    """auvtrack's version as MAVLink's flight_sw_version: major << 24 | minor << 16 | patch << 8 | 255 (released)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        parts = [int("".join(c for c in p if c.isdigit()) or 0) for p in version("auvtrack").split(".")[:3]]
    except PackageNotFoundError:
        parts = []
    major, minor, patch = (parts + [0, 0, 0])[:3]
    return (major & 0xFF) << 24 | (minor & 0xFF) << 16 | (patch & 0xFF) << 8 | 0xFF


def _keep_timestamps_of_good_signatures(mav) -> None:
    """pymavlink stores a signed packet's timestamp before it checks the signature: one packet signed with
    another key and a far-future timestamp would make every later packet of the ground station's stream
    "old" (a lock-out by anyone who can send).  The check, wrapped: a failed one leaves the timestamps as
    they were."""
    check = mav.check_signature

    def checked(msgbuf, src_system, src_component):
        saved = dict(mav.signing.stream_timestamps)
        ok = check(msgbuf, src_system, src_component)
        if not ok:
            mav.signing.stream_timestamps.clear()
            mav.signing.stream_timestamps.update(saved)
        return ok

    mav.check_signature = checked
