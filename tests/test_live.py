"""Live missions: the vehicle of ``auvtrack serve`` tasked by a pymavlink ground station, all on loopback.

Unit parts first (the flat-Earth map against the WGS-84 arc lengths, mission items against
the MAV_MISSION_RESULT codes of the MAVLink spec, the mission's rules on the vehicle
itself), then the served vehicle in a subprocess with a ground station in the test: a
mission flown and extended, bad traffic, the ground station's silence and signing.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from auvtrack.errors import ConfigurationError  # noqa: E402
from auvtrack.io.scenario import parse_scenario  # noqa: E402
from auvtrack.live.geodesy import geodetic_to_ned, ned_to_geodetic  # noqa: E402
from auvtrack.live.mission import Item, ItemRefused, SpeedChange, WayPoint, item_meaning  # noqa: E402

SCENARIO = """
name = "live test"
[vehicle]
name = "paper-auv"
[mission]
waypoints = [[0.0, 0.0, 5.0, 0.0], [10.0, 0.0, 5.0, 1.0]]
[controller]
T = 0.1
pd_eigenvalues = 0.9
law = "sampled"
[controller.observer]
order = 4
eigenvalues = 0.9
[plant]
kind = "rk4"
[home]
latitude = 43.0
longitude = 5.0
"""
HOME = (43.0, 5.0)
LIMITS = dict(home=HOME, max_range=5000.0, max_depth=1000.0, max_speed=3.0)


# ---------------------------------------------------------------------------------------------
# the flat-Earth map
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("lat, meridian_deg, parallel_deg", [
    # length of a degree of latitude and of longitude on the WGS-84 ellipsoid (e.g. the table of
    # "Latitude", Wikipedia, from the ellipsoid's arc-length formulas): 110.574 / 111.320 km at 0 deg,
    # 111.132 / 78.847 km at 45 deg
    (0.0, 110_574.0, 111_320.0), (45.0, 111_132.0, 78_847.0)])
def test_the_flat_earth_map_has_the_ellipsoid_s_arc_lengths(lat, meridian_deg, parallel_deg):
    # a small step: the local radius times the angle is the arc length, to 1e-4
    north, _ = geodetic_to_ned(lat + 0.01, 0.0, (lat, 0.0))
    _, east = geodetic_to_ned(lat, 0.01, (lat, 0.0))
    assert north / 0.01 == pytest.approx(meridian_deg, rel=2e-4)
    assert east / 0.01 == pytest.approx(parallel_deg, rel=2e-4)


def test_the_map_and_its_inverse_round_trip_across_the_date_line():
    home = (-33.9, 179.999)
    lat, lon = ned_to_geodetic(120.0, 500.0, home)
    assert -180.0 <= lon < -179.99                     # wrapped past the date line
    n, e = geodetic_to_ned(lat, lon, home)
    assert (n, e) == (pytest.approx(120.0, abs=1e-6), pytest.approx(500.0, abs=1e-6))


# ---------------------------------------------------------------------------------------------
# mission items
# ---------------------------------------------------------------------------------------------

def _item(seq=0, frame=mavlink.MAV_FRAME_LOCAL_NED, command=mavlink.MAV_CMD_NAV_WAYPOINT, x=0.0, y=0.0, z=5.0,
          p1=0.0, p2=0.0, scale=1e4):
    return Item(seq, frame, command, p1, p2, 0.0, 0.0, int(round(x * scale)), int(round(y * scale)), z)


def test_a_local_and_a_global_way_point_mean_ned_positions():
    w = item_meaning(_item(x=12.5, y=-3.25, z=7.0), **LIMITS)
    assert w == WayPoint((12.5, -3.25, 7.0), None)
    lat, lon = ned_to_geodetic(100.0, 50.0, HOME)
    g = item_meaning(_item(frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, x=lat, y=lon, z=-8.0, p2=2.0, scale=1e7),
                     **LIMITS)
    assert g.position == (pytest.approx(100.0, abs=0.01), pytest.approx(50.0, abs=0.01), 8.0)  # 1e-7 deg ~ 1 cm
    assert g.acceptance_radius == 2.0
    assert item_meaning(_item(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, p2=0.7), **LIMITS) == SpeedChange(0.7)


@pytest.mark.parametrize("item, code", [
    (_item(command=mavlink.MAV_CMD_NAV_LOITER_UNLIM), mavlink.MAV_MISSION_UNSUPPORTED),
    (_item(frame=mavlink.MAV_FRAME_BODY_FRD), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    (_item(z=float("nan")), mavlink.MAV_MISSION_INVALID_PARAM7),
    (_item(z=-1.0), mavlink.MAV_MISSION_INVALID_PARAM7),                       # above the surface
    (_item(z=2000.0), mavlink.MAV_MISSION_INVALID_PARAM7),                     # below max_depth
    (_item(x=6000.0), mavlink.MAV_MISSION_INVALID_PARAM5_X),                   # beyond max_range
    (_item(y=-6000.0), mavlink.MAV_MISSION_INVALID_PARAM6_Y),
    (_item(frame=mavlink.MAV_FRAME_GLOBAL_INT, x=91.0, y=5.0, scale=1e7), mavlink.MAV_MISSION_INVALID_PARAM5_X),
    (_item(p1=-3.0), mavlink.MAV_MISSION_INVALID_PARAM1),                      # a negative hold time
    (_item(p1=float("inf")), mavlink.MAV_MISSION_INVALID_PARAM1),
    (_item(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, p2=-3.0), mavlink.MAV_MISSION_INVALID_PARAM2),
])
def test_an_item_the_vehicle_cannot_fly_is_refused_with_its_mission_result(item, code):
    with pytest.raises(ItemRefused) as exc:
        item_meaning(item, **LIMITS)
    assert exc.value.code == code and exc.value.text


def test_a_global_item_without_a_home_is_refused():
    with pytest.raises(ItemRefused) as exc:
        item_meaning(_item(frame=mavlink.MAV_FRAME_GLOBAL_INT, x=43.0, y=5.0, scale=1e7),
                     **{**LIMITS, "home": None})
    assert exc.value.code == mavlink.MAV_MISSION_UNSUPPORTED_FRAME and "[home]" in exc.value.text


# ---------------------------------------------------------------------------------------------
# the vehicle's mission rules (no link)
# ---------------------------------------------------------------------------------------------

LEGS = [(0, 0, 5), (10, 0, 5), (20, 10, 5), (30, 10, 5), (40, 0, 5)]
MORE = [(50, 0, 5), (60, 8, 5), (70, 8, 5)]


def _items(points, start=0):
    return [_item(seq=start + i, x=p[0], y=p[1], z=p[2]) for i, p in enumerate(points)]


@pytest.fixture(scope="module")
def live_vehicle():
    from auvtrack.live.vehicle import LiveVehicle

    def make():
        return LiveVehicle(parse_scenario(SCENARIO, source="live.toml"))
    return make


def _reference_is_continuous(refs, T):
    """Each sample of the reference follows from the one before by its velocity (trapezoid rule)."""
    p = np.array([r[0] for r in refs])
    v = np.array([r[1] for r in refs])
    predicted = p[:-1, :3] + 0.5 * T * (v[:-1, :3] + v[1:, :3])
    return float(np.abs(p[1:, :3] - predicted).max()), float(np.abs(np.diff(v[:, :3], axis=0)).max())


def test_the_vehicle_flies_its_mission_and_an_extension_joins_without_a_jump(live_vehicle):
    v = live_vehicle()
    v.replace_mission(_items(LEGS))
    v.arm()
    v.start()
    refs, reached, extended = [], [], False
    closest, end = {}, 300.0
    while v.t < end:
        if v.finished:
            end = min(end, v.t + 30.0)               # on to the last way-point, where the reference stops
        v.step()
        refs.append(tuple(np.asarray(a, dtype=float).copy() for a in v.reference))
        reached += v.reached
        v.reached.clear()
        if 2 in reached and not extended:          # mid-run: the same mission with 3 more items
            v.replace_mission(_items(LEGS + MORE))
            extended = True
        for i, p in enumerate(LEGS + MORE):
            closest[i] = min(closest.get(i, math.inf), math.dist(v.eta[:3], p))
    assert reached == list(range(8)) and v.finished and v.failed is None
    assert max(closest.values()) < 0.05                        # each way-point passed within 5 cm
    jump, dv = _reference_is_continuous(refs, v.T)
    # a jump of the reference would show as a position step not explained by its velocity; the trapezoid rule's
    # own error is jerk T^3 / 12, far below 1 mm; the velocity changes by at most the braking rate x T
    assert jump < 1e-3 and dv < 0.06


def _flying(live_vehicle, steps: int = 50):
    """A vehicle flying LEGS, ``steps`` periods after its start."""
    v = live_vehicle()
    v.replace_mission(_items(LEGS))
    v.arm()
    v.start()
    for _ in range(steps):
        v.step()
    return v


def test_a_mission_that_changes_a_flown_way_point_or_holds_a_bad_item_changes_nothing(live_vehicle):
    from auvtrack.live.vehicle import MissionRefused

    v = _flying(live_vehicle)
    before = (list(v.items), list(v.planned))
    moved = _items(LEGS)
    moved[3] = _item(seq=3, x=30.0, y=12.0, z=5.0)
    with pytest.raises(MissionRefused, match="item 3 changes a way-point"):
        v.replace_mission(moved + _items(MORE, 5))
    bad = _items(LEGS + MORE)
    bad[6] = _item(seq=6, x=60.0, y=8.0, z=float("nan"))
    with pytest.raises(ItemRefused):
        v.replace_mission(bad)
    with pytest.raises(MissionRefused, match="cannot be cut"):
        v.clear()
    assert (list(v.items), list(v.planned)) == before


def test_disarmed_the_vehicle_gets_no_force_and_a_start_needs_arming():
    from auvtrack.live.vehicle import LiveVehicle, MissionRefused

    # a steady 10 N downward push on the neutral paper-auv (weight = buoyancy)
    scenario = parse_scenario(SCENARIO, source="live.toml").replace(
        {"disturbances": [{"kind": "step", "value": [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]}]})
    v = LiveVehicle(scenario)
    v.replace_mission(_items(LEGS))
    with pytest.raises(MissionRefused, match="not armed"):
        v.start()
    for _ in range(20):
        v.step()
    assert not v.tau.any()
    # no force but the push: the vehicle moves as the plant alone under it (the plant's own tests check its physics)
    from auvtrack.plants import make_plant

    plant = make_plant("rk4", v.vehicle, 0.1)
    eta, nu = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0]), np.zeros(6)
    for _ in range(20):
        eta, nu = plant.step(eta, nu, np.zeros(6), np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(v.eta, eta, rtol=0, atol=1e-12)
    assert eta[2] - 5.0 > 0.05                        # it sank: the push acted


@pytest.mark.timeout(900)
def test_a_vehicle_with_thrusters_reports_the_pulse_widths_it_commands():
    from auvtrack.io.scenario import find_scenario
    from auvtrack.live.server import MavlinkServer
    from auvtrack.live.vehicle import LiveVehicle

    v = LiveVehicle(find_scenario("bluerov2_survey"))
    v.arm()
    for _ in range(40):                                   # holding its start pose against its net buoyancy
        v.step()
    # the force the plant gets is the allocation of the thrust commanded: tau = B f (Fossen 2011, eq. 11.2)
    np.testing.assert_allclose(v.vehicle.B @ v.thrust, v.tau, rtol=0, atol=1e-9)
    assert np.abs(v.thrust).max() > 0.1 and np.all((v.pwm >= 1100) & (v.pwm <= 1900))
    sent = []

    class Recorder:
        def servo_output_raw_send(self, *args):
            sent.append(args)

    server = MavlinkServer(v, f"udpout:127.0.0.1:{_free_udp_port()}")
    try:
        server.mav = Recorder()
        server._send_servo()
    finally:
        server.close()
    (time_us, port, *widths), = sent
    assert time_us == round(v.t * 1e6) and port == 0
    assert widths[:8] == [round(p) for p in v.pwm] and widths[8:] == [0] * 8     # 8 thrusters, 16 channels


class _Recorder:
    """Stands for the server's pymavlink encoder: keeps what would be sent, by message."""

    def __init__(self):
        self.sent: list[tuple[str, tuple]] = []

    def __getattr__(self, name):
        if not name.endswith("_send"):
            raise AttributeError(name)
        return lambda *args: self.sent.append((name.removesuffix("_send"), args))


@pytest.fixture
def signed_server(live_vehicle):
    import hashlib

    from auvtrack.live.server import MavlinkServer

    key = hashlib.sha256(b"correct horse battery staple").digest()
    server = MavlinkServer(live_vehicle(), f"udpout:127.0.0.1:{_free_udp_port()}", signing_key=key)
    yield server, key
    server.close()


def _packet(message, key=None, timestamp=None):
    """The bytes of ``message`` from the ground station (255, 190), signed with ``key`` at ``timestamp`` (in
    MAVLink's 10 us units) or unsigned."""
    enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        enc.signing.secret_key, enc.signing.sign_outgoing, enc.signing.link_id = key, True, 0
        enc.signing.timestamp = timestamp
    return message.pack(enc)


def test_signing_tells_unsigned_from_wrongly_signed_and_a_forged_timestamp_locks_nobody_out(signed_server):
    import hashlib

    server, key = signed_server
    texts = []
    server.statustext = lambda severity, text: texts.append(text)
    now = int((time.time() - 1420070400) * 1e5)                     # MAVLink 2 signing's epoch and units
    arm = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)

    def parsed(data):
        return [msg.get_type() for msg in server.mav.parse_buffer(data) or []]

    assert parsed(_packet(arm, key, now)) == ["COMMAND_LONG"]                  # signed with the key: taken
    # signed with another key, 10^7 s in the future: refused, and it does not move the stream's timestamp
    forged = _packet(arm, hashlib.sha256(b"wrong").digest(), now + 10 ** 12)
    assert parsed(forged) == ["BAD_DATA"] and texts == ["dropped wrongly signed COMMAND_LONG"]
    assert parsed(_packet(arm, key, now + 100)) == ["COMMAND_LONG"]           # the ground station still gets in
    mission = mavlink.MAVLink_mission_count_message(1, 1, 5, mavlink.MAV_MISSION_TYPE_MISSION)
    assert parsed(_packet(mission)) == ["BAD_DATA"] and texts[-1] == "dropped unsigned MISSION_COUNT"
    assert parsed(_packet(mission)) == ["BAD_DATA"] and len(texts) == 2        # told at most every 5 s per kind
    # a replay of a packet the vehicle took is refused (its timestamp is not newer)
    assert parsed(_packet(arm, key, now + 100)) == ["BAD_DATA"]


def test_a_long_statustext_goes_in_chunks_and_mission_current_follows_the_spec(live_vehicle):
    from auvtrack.live.server import MavlinkServer

    server = MavlinkServer(live_vehicle(), f"udpout:127.0.0.1:{_free_udp_port()}")
    try:
        server.mav = rec = _Recorder()
        text = "item 5 changes a way-point the planner already has; allowed: the flown mission's 5 items first"
        server.statustext(mavlink.MAV_SEVERITY_WARNING, text)
        chunks = [args for name, args in rec.sent if name == "statustext"]
        assert [c[3] for c in chunks] == [0, 1] and len({c[2] for c in chunks}) == 1 and chunks[0][2] > 0
        assert b"".join(c[1] for c in chunks).decode() == text and len(chunks[-1][1]) < 50
        rec.sent.clear()
        server.statustext(mavlink.MAV_SEVERITY_WARNING, "x" * 100)      # fills its chunks: an empty one ends it
        assert [len(args[1]) for _, args in rec.sent] == [50, 50, 0]
        # MISSION_CURRENT: total UINT16_MAX with no mission (the spec's "no mission"); seq 0 before the start
        rec.sent.clear()
        server._mission_current()
        v = server.vehicle
        v.replace_mission(_items(LEGS))
        server._mission_current()
        (_, none), (_, loaded) = rec.sent
        assert none == (0, 0xFFFF, mavlink.MISSION_STATE_NO_MISSION)
        assert loaded == (0, 5, mavlink.MISSION_STATE_NOT_STARTED)
    finally:
        server.close()


def test_a_repeated_set_point_adds_nothing(live_vehicle):
    v = live_vehicle()
    v.arm()
    assert v.append((10.0, 0.0, 5.0)) is not None and v.started
    assert v.append((10.0, 0.0, 5.0)) is None                 # a ground station resending its set-point
    assert v.append((20.0, 5.0, 5.0)) is not None
    assert [it.seq for it in v.items] == [0, 1] and v.waypoint_positions == [(10.0, 0.0, 5.0), (20.0, 5.0, 5.0)]


@pytest.mark.timeout(600)
def test_a_run_that_fails_is_told_in_a_statustext_and_the_heartbeat(live_vehicle):
    from auvtrack.live.server import MavlinkServer
    from auvtrack.live.vehicle import LiveVehicle

    # the paper's design as printed on the continuous plant: it diverges within seconds (docs/continuous-plant.md)
    scenario = parse_scenario(SCENARIO.replace('law = "sampled"', 'law = "paper"').replace(
        "eigenvalues = 0.9\n[plant]", "eigenvalues = 0.1\n[plant]"), source="live.toml")
    v = LiveVehicle(scenario)
    server = MavlinkServer(v, f"udpout:127.0.0.1:{_free_udp_port()}")
    try:
        server.mav = rec = _Recorder()
        v.replace_mission(_items(LEGS))
        v.arm()
        v.start()
        while v.failed is None and v.t < 120.0:
            v.step()
            server.after_step()
        assert v.failed is not None and not v.armed, v.failed    # stopped, and disarmed: no force from then on
        texts = [args for name, args in rec.sent if name == "statustext"]
        assert texts[0][0] == mavlink.MAV_SEVERITY_CRITICAL and texts[0][1].startswith(b"stopped: ")
        server._heartbeat()
        beat = [args for name, args in rec.sent if name == "heartbeat"][-1]
        assert beat[4] == mavlink.MAV_STATE_EMERGENCY and not beat[2] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        server.close()


def test_udpout_listens_on_loopback_only(live_vehicle):
    from auvtrack.live.server import MavlinkServer

    server = MavlinkServer(live_vehicle(), f"udpout:127.0.0.1:{_free_udp_port()}")
    try:
        server._heartbeat()
        assert server.conn.port.getsockname()[0] == "127.0.0.1"   # unbound, the first send binds 0.0.0.0
    finally:
        server.close()


# ---------------------------------------------------------------------------------------------
# the served vehicle and a ground station
# ---------------------------------------------------------------------------------------------

def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class GroundStation:
    """A pymavlink ground station listening on a loopback port, with the vehicle started by ``auvtrack serve``."""

    def __init__(self, tmp_path: Path, *args, key: bytes | None = None):
        self.port = _free_udp_port()
        scenario = tmp_path / "live.toml"
        scenario.write_text(SCENARIO, encoding="utf-8")
        self.link = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=255,
                                               source_component=190, dialect="common")
        if key is not None:
            self.link.setup_signing(key, sign_outgoing=True)
        self.proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "serve", str(scenario), "--mavlink",
                                      f"udpout:127.0.0.1:{self.port}", "--speed", "20", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.seen: dict[str, list] = {}
        self.texts: list[str] = []
        self._beat = 0.0
        self.beating = True
        assert self.wait("HEARTBEAT", timeout=240) is not None, self.stop()

    def stop(self) -> str:
        self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        self.link.close()
        return err

    def pump(self, seconds: float = 0.0):
        """Receive for ``seconds`` (at least one pass), keeping every message, beating at 1 Hz."""
        end = time.monotonic() + seconds
        while True:
            if self.beating and time.monotonic() > self._beat:
                self.link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self._beat = time.monotonic() + 1.0
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is not None:
                self._keep(msg)
            if time.monotonic() >= end:
                return

    def _keep(self, msg):
        kind = msg.get_type()
        self.seen.setdefault(kind, []).append(msg)
        if kind == "STATUSTEXT":
            self.texts.append(msg.text)

    def wait(self, kind: str | tuple[str, ...], timeout: float = 30.0, where=lambda m: True):
        """The next message of ``kind`` (a type or a tuple of types) that satisfies ``where``, or None after
        ``timeout`` seconds."""
        kinds = (kind,) if isinstance(kind, str) else kind
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.beating and time.monotonic() > self._beat:
                self.link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self._beat = time.monotonic() + 1.0
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            self._keep(msg)
            if msg.get_type() in kinds and where(msg):
                return msg
        return None

    def upload(self, items) -> int | None:
        """Upload MISSION_ITEM_INT messages; the MISSION_ACK's result, or None if the vehicle never answered."""
        self.link.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
        while True:
            msg = self.wait(("MISSION_REQUEST_INT", "MISSION_ACK"), timeout=5.0)
            if msg is None:
                return None
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            self.link.mav.send(items[msg.seq])

    def command(self, command: int, *params) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.link.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.wait("COMMAND_ACK", timeout=5.0, where=lambda m: m.command == command)
        return None if ack is None else ack.result

    def download(self) -> list:
        self.link.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
        count = self.wait("MISSION_COUNT", timeout=5.0)
        items = []
        for seq in range(count.count):
            self.link.mav.mission_request_int_send(1, 1, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            items.append(self.wait("MISSION_ITEM_INT", timeout=5.0, where=lambda m, s=seq: m.seq == s))
        self.link.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
        return items


def _wire(points, start=0):
    return [mavlink.MAVLink_mission_item_int_message(1, 1, start + i, mavlink.MAV_FRAME_LOCAL_NED,
                                                     mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                                     int(round(p[0] * 1e4)), int(round(p[1] * 1e4)), float(p[2]), 0)
            for i, p in enumerate(points)]


@pytest.fixture
def station(tmp_path):
    stations = []

    def start(*args, key=None):
        gs = GroundStation(tmp_path, *args, key=key)
        stations.append(gs)
        return gs
    yield start
    for gs in stations:
        gs.stop()


def _reached(gs, seq, timeout=180.0):     # generous: two test processes and a browser may share 2 cores
    return gs.wait("MISSION_ITEM_REACHED", timeout=timeout, where=lambda m: m.seq == seq)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_ground_station_uploads_flies_extends_and_downloads_a_mission(station):
    gs = station()
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    assert gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_ACCEPTED
    assert _reached(gs, 2) is not None
    assert gs.upload(_wire(LEGS + MORE)) == mavlink.MAV_MISSION_ACCEPTED       # 3 more, mid-run
    assert _reached(gs, 7) is not None
    gs.pump(2.0)                                  # 40 s of simulated time: on to the last way-point, and the hold
    reached = [m.seq for m in gs.seen["MISSION_ITEM_REACHED"]]
    assert reached == list(range(8))
    positions = np.array([(m.x, m.y, m.z) for m in gs.seen["LOCAL_POSITION_NED"]])
    for p in LEGS + MORE:             # at 1 m/s and 10 Hz the samples are 0.1 m apart: the nearest within 0.1 m
        assert np.linalg.norm(positions - p, axis=1).min() < 0.1
    # the served reference (POSITION_TARGET_LOCAL_NED, one sample per control step) has no jump
    targets = gs.seen["POSITION_TARGET_LOCAL_NED"]
    rows = [(m.time_boot_ms, np.array([m.x, m.y, m.z]), np.array([m.vx, m.vy, m.vz])) for m in targets]
    steps = [(a, b) for a, b in zip(rows, rows[1:]) if b[0] - a[0] == 100]
    assert len(steps) > 0.9 * len(rows)                   # loopback UDP loses next to nothing
    err = max(float(np.abs(b[1] - a[1] - 0.05 * (a[2] + b[2])).max()) for a, b in steps)
    assert err < 2e-3                                     # float32 positions: ~1e-5 m; a jump would be > 1 cm
    back = gs.download()
    sent = _wire(LEGS + MORE)
    assert [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in back] == \
        [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in sent]
    # the vehicle holds at the last way-point: the mission is complete
    current = gs.wait("MISSION_CURRENT", timeout=10.0)
    assert current.seq == 8 and current.mission_state == mavlink.MISSION_STATE_COMPLETE
    g = gs.wait("GLOBAL_POSITION_INT", timeout=5.0)
    north, east = geodetic_to_ned(g.lat / 1e7, g.lon / 1e7, HOME)
    assert (north, east) == (pytest.approx(70.0, abs=0.05), pytest.approx(8.0, abs=0.05))
    assert g.relative_alt == pytest.approx(-5000, abs=50)           # 5 m deep: -5 m of altitude, in mm


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_bad_traffic_is_answered_and_the_vehicle_flies_on(station):
    gs = station()
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gs.command(mavlink.MAV_CMD_MISSION_START)
    assert _reached(gs, 1) is not None
    link = gs.link.mav
    # an item out of sequence: the vehicle asked for item 0 and gets item 2
    link.mission_count_send(1, 1, 8, mavlink.MAV_MISSION_TYPE_MISSION)
    assert gs.wait("MISSION_REQUEST_INT", timeout=5.0).seq == 0
    link.send(_wire(LEGS + MORE)[2])
    assert gs.wait("MISSION_ACK", timeout=5.0).type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    # a count of 0 while the mission flies: clearing would cut the planned path
    link.mission_count_send(1, 1, 0, mavlink.MAV_MISSION_TYPE_MISSION)
    assert gs.wait("MISSION_ACK", timeout=5.0).type == mavlink.MAV_MISSION_DENIED
    # a NaN coordinate, and an unknown command
    nan = _wire(LEGS + MORE)
    nan[6] = mavlink.MAVLink_mission_item_int_message(1, 1, 6, 1, 16, 0, 1, 0, 0, 0, 0, 600000, 80000, float("nan"), 0)
    assert gs.upload(nan) == mavlink.MAV_MISSION_INVALID_PARAM7
    odd = _wire(LEGS + MORE)
    odd[5] = mavlink.MAVLink_mission_item_int_message(1, 1, 5, 1, mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0, 1, 0, 0, 0, 0,
                                                      500000, 0, 5.0, 0)
    assert gs.upload(odd) == mavlink.MAV_MISSION_UNSUPPORTED
    assert gs.command(mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_UNSUPPORTED
    # a fence clear: not a mission, answered in its own type, the mission unchanged
    link.mission_clear_all_send(1, 1, mavlink.MAV_MISSION_TYPE_FENCE)
    ack = gs.wait("MISSION_ACK", timeout=5.0)
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED, mavlink.MAV_MISSION_TYPE_FENCE)
    # the mission's last item again after its ACK (a ground station that lost the ACK): the same ACK again
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    link.send(_wire(LEGS)[-1])
    assert gs.wait("MISSION_ACK", timeout=5.0).type == mavlink.MAV_MISSION_ACCEPTED
    # garbage bytes: silence
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle_address = next(iter(gs.link.clients))          # where the vehicle sends from
    for junk in (b"\xfd\x09\x00\x00\x00garbage", os.urandom(300), b"\xfe" * 64):
        raw.sendto(junk, vehicle_address)
    raw.close()
    gs.pump(1.0)
    # the vehicle flies on with its mission unchanged, to its end
    assert _reached(gs, 4) is not None
    assert [m.seq for m in gs.seen["MISSION_ITEM_REACHED"]] == list(range(5))
    assert len(gs.download()) == 5
    assert gs.proc.poll() is None


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_silent_ground_station_leaves_the_vehicle_to_finish_and_hold(station):
    gs = station("--heartbeat-timeout", "1")
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gs.command(mavlink.MAV_CMD_MISSION_START)
    assert _reached(gs, 1) is not None
    gs.beating = False                                   # the ground station goes silent (it still listens)
    assert gs.wait("STATUSTEXT", timeout=10.0, where=lambda m: "ground station lost" in m.text) is not None
    assert _reached(gs, 4) is not None
    gs.pump(3.0)                                         # 60 s of simulated time at --speed 20
    last = np.array([(m.x, m.y, m.z) for m in gs.seen["LOCAL_POSITION_NED"][-100:]])
    assert np.linalg.norm(last - LEGS[-1], axis=1).max() < 0.05       # holding at the last way-point
    beat = gs.seen["HEARTBEAT"][-1]
    assert beat.system_status == mavlink.MAV_STATE_CRITICAL and beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_with_a_signing_key_only_signed_missions_are_flown(station, tmp_path):
    import hashlib

    key_file = tmp_path / "key.txt"
    key_file.write_text("correct horse battery staple\n", encoding="utf-8")
    key = hashlib.sha256(b"correct horse battery staple").digest()
    gs = station("--signing-key", str(key_file))
    # unsigned: dropped, and said so; nothing asked for, nothing changed
    assert gs.upload(_wire(LEGS)) is None
    assert any("dropped unsigned MISSION_COUNT" in t for t in gs.texts)
    # signed with another key: dropped too (this link cannot read the vehicle's answers either: they
    # fail its signature check, so what the vehicle did is asked once the key is right)
    gs.link.setup_signing(hashlib.sha256(b"wrong").digest(), sign_outgoing=True)
    assert gs.upload(_wire(LEGS)) is None
    assert gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None
    # signed with the key: nothing of the above took effect, and the mission is flown
    gs.link.setup_signing(key, sign_outgoing=True)
    assert gs.wait("HEARTBEAT", timeout=5.0).base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 0
    assert gs.download() == []
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    assert gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_ACCEPTED
    assert _reached(gs, 1) is not None
    # telemetry flowed all along, signed with the key
    assert len(gs.seen["LOCAL_POSITION_NED"]) > 10 and gs.link.mav.signing.goodsig_count > 0


@pytest.mark.parametrize("args, field", [
    (["--mavlink", "udpout:10.1.2.3:14550"], "not a loopback address"),
    (["--mavlink", "serial:/dev/ttyUSB0"], "allowed: KIND:HOST:PORT"),
    (["--mavlink", "udpin:127.0.0.1:99999"], "port '99999'"),
    (["--mavlink", "udpin:127.0.0.1:14550", "--speed", "0"], "--speed 0.0"),
    (["--mavlink", "udpin:127.0.0.1:14550", "--signing-key", "/nonexistent/key"], "cannot be read"),
    (["--mavlink", "udpin:127.0.0.1:14550", "--duration", "nan"], "--duration nan"),
    (["--mavlink", "udpin:127.0.0.1:14550", "--duration", "-5"], "--duration -5"),
])
def test_a_bad_serve_option_is_one_line_naming_it(tmp_path, capsys, args, field):
    from auvtrack.cli.main import main

    scenario = tmp_path / "live.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    assert main(["serve", str(scenario), *args]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("auvtrack: compiling")]
    assert len(err) == 1 and field in err[0]


def test_check_address_allows_a_remote_host_only_when_asked():
    from auvtrack.live.link import check_address

    assert check_address("udpin:0.0.0.0:14550", allow_remote=True) == "udpin:0.0.0.0:14550"
    with pytest.raises(ConfigurationError, match="--allow-remote"):
        check_address("udpin:0.0.0.0:14550")


# ---------------------------------------------------------------------------------------------
# the live page (serve --web)
# ---------------------------------------------------------------------------------------------

def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_live_page_streams_the_vehicle_and_takes_no_command(station):
    import json
    import urllib.error
    import urllib.request

    from browser import PLOT_READY, console_errors, screenshot, start_browser, wait_for
    from websockets.sync.client import connect

    port = _free_tcp_port()
    gs = station("--web", f"127.0.0.1:{port}", "--speed", "5")
    page = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
    assert page.headers["Content-Type"].startswith("text/html") and b"Plotly.newPlot" in page.read()
    with pytest.raises(urllib.error.HTTPError) as missing:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/other", timeout=10)
    assert missing.value.code == 404
    # the stream: snapshots at 10 Hz of the server's clock (>= 5 Hz asked); what a client sends is not read
    with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=10) as ws:
        ws.send(json.dumps({"command": "arm"}))
        ws.send("MISSION_START")
        snaps = [json.loads(ws.recv(timeout=10)) for _ in range(20)]
    # another site's page may not open the stream (it would read the telemetry)
    from websockets.exceptions import InvalidStatus

    with pytest.raises(InvalidStatus) as refused:
        connect(f"ws://127.0.0.1:{port}/ws", open_timeout=10, origin="http://elsewhere.example")
    assert refused.value.response.status_code == 403
    walls = np.diff([s["wall"] for s in snaps])
    assert np.median(walls) <= 0.2
    assert all(s["state"] == "disarmed" for s in snaps)
    gs.pump(1.5)
    assert gs.seen["HEARTBEAT"][-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 0
    # flown: the page's vehicle moves between two screenshots
    driver = start_browser()
    try:
        driver.get(f"http://127.0.0.1:{port}/")
        wait_for(driver, PLOT_READY, what="the live page")
        wait_for(driver, "return Number(document.getElementById('view').dataset.updates || 0) > 2;",
                 what="the stream")
        assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
        gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        gs.command(mavlink.MAV_CMD_MISSION_START)
        assert _reached(gs, 1) is not None
        vehicle = "var g = document.getElementById('view'); return [g.data[3].x[0], g.data[3].y[0]];"
        first, where = screenshot(driver), driver.execute_script(vehicle)
        gs.pump(1.0)                                       # 5 s of simulated time: about 5 m at 1 m/s
        second, there = screenshot(driver), driver.execute_script(vehicle)
        status = driver.execute_script("return [document.getElementById('live-time').textContent, "
                                       "document.getElementById('live-status').textContent, "
                                       "document.getElementById('view').dataset.updates];")
        assert math.dist(where, there) > 1.0, (where, there, status, console_errors(driver))
        assert np.abs(second.astype(int) - first.astype(int)).max(axis=2).astype(bool).mean() > 1e-4
        # the way-points drawn are the mission's (east, north)
        drawn = driver.execute_script("var g = document.getElementById('view'); return [g.data[0].x, g.data[0].y];")
        assert np.column_stack(drawn).tolist() == [[p[1], p[0]] for p in LEGS]
        text = driver.find_element("id", "live-time").text
        assert "flying to item" in text or "mission complete" in text, text
        assert console_errors(driver) == []
    finally:
        driver.quit()


def test_a_bad_web_address_is_one_line(tmp_path, capsys):
    from auvtrack.cli.main import main

    scenario = tmp_path / "live.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    for address, words in (("10.1.2.3:8000", "not a loopback address"), ("127.0.0.1", "HOST:PORT"),
                           ("127.0.0.1:0", "HOST:PORT")):
        assert main(["serve", str(scenario), "--mavlink", "udpin:127.0.0.1:14550", "--web", address]) == 2
        err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("auvtrack: compiling")]
        assert len(err) == 1 and words in err[0], err


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_ground_station_script_of_the_docs_flies_its_mission(tmp_path):
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "live.md").read_text(encoding="utf-8")
    code = re.search(r"## A session with pymavlink\n\n```python\n(.*?)```", text, re.S).group(1)
    port = _free_udp_port()
    assert code.count("14550") == 2
    script = tmp_path / "gcs.py"
    script.write_text(code.replace("14550", str(port)), encoding="utf-8")
    scenario = tmp_path / "live.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    vehicle = subprocess.Popen([sys.executable, "-m", "auvtrack", "serve", str(scenario), "--mavlink",
                                f"udpout:127.0.0.1:{port}", "--speed", "20"], stderr=subprocess.PIPE, text=True)
    try:
        done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=400)
    finally:
        vehicle.terminate()
        vehicle.communicate(timeout=30)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "upload: MAV_MISSION_ACCEPTED"
    assert lines[1:] == [f"reached way-point {i}" for i in range(5)]


def test_a_mission_upload_to_a_controller_whose_reference_broke_is_refused_and_changes_nothing(live_vehicle):
    from auvtrack.live.vehicle import MissionRefused

    v = _flying(live_vehicle)

    def fault(*args):
        raise FloatingPointError("injected fault")

    v.controller.reference.advance = fault        # breaks after this step's tau: the step itself succeeds
    v.step()
    assert v.failed is None
    with pytest.raises(MissionRefused, match=r"item 5: .*the reference failed .*FloatingPointError"):
        v.replace_mission(_items(LEGS + MORE))
    assert len(v.items) == len(LEGS)              # the mission as it was
    v.step()                                      # the next step says so, and the vehicle stops
    assert "the reference failed" in v.failed and v.controller is None
