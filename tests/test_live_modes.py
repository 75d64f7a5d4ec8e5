"""Flight modes as ArduSub's: the numbers against pymavlink's dialect, the requests of ArduPilot and PX4 clients,
and what each mode flies (the vehicle alone, then over the wire with pymavlink's own mode switching)."""

from __future__ import annotations

import contextlib
import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("pymavlink")

import test_live  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as apm  # noqa: E402
from test_live import LEGS, SCENARIO, _items, _reached, _wire  # noqa: E402

from auvtrack.io.scenario import parse_scenario  # noqa: E402
from auvtrack.live.modes import FLOWN, MODES, ModeRefused, requested_mode  # noqa: E402
from auvtrack.live.vehicle import LiveVehicle, MissionRefused  # noqa: E402

mavlink = mavutil.mavlink
station = test_live.station                  # the fixture of a served vehicle and its pymavlink ground station
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_the_mode_numbers_are_ardusubs_as_pymavlink_ships_them():
    assert {name: number for name, number in MODES.items()} == \
        {name: number for number, name in mavutil.mode_mapping_sub.items()}
    for name, number in MODES.items():
        assert getattr(apm, f"SUB_MODE_{name}") == number          # the ardupilotmega dialect's SUB_MODE enum


@pytest.mark.parametrize("name", FLOWN)
def test_an_ardupilot_request_names_its_mode_in_set_mode_and_do_set_mode(name):
    assert requested_mode(CUSTOM, MODES[name]) == name
    assert requested_mode(CUSTOM | mavlink.MAV_MODE_FLAG_SAFETY_ARMED, float(MODES[name]), 0.0) == name


@pytest.mark.parametrize("px4, name", [("MISSION", "AUTO"), ("LOITER", "POSHOLD"), ("POSCTL", "POSHOLD"),
                                       ("OFFBOARD", "GUIDED"), ("RTL", "SURFACE"), ("LAND", "SURFACE"),
                                       ("ALTCTL", "ALT_HOLD"), ("MANUAL", "MANUAL"), ("STABILIZED", "STABILIZE")])
def test_a_px4_request_is_taken_for_the_ardusub_mode_it_means(px4, name):
    base, main, sub = mavutil.px4_map[px4]                         # PX4's (base, main, sub), as pymavlink has them
    assert requested_mode(base, (main << 16) | (sub << 24)) == name  # SET_MODE: PX4's custom_mode encoding
    if sub or main == 6:                                            # DO_SET_MODE: param2 main, param3 sub
        assert requested_mode(base, main, sub) == name
    elif mavutil.mode_mapping_sub[main] in FLOWN:                   # without a sub mode, param2 is ArduSub's number
        assert requested_mode(base, main, sub) == mavutil.mode_mapping_sub[main]
    else:
        with pytest.raises(ModeRefused, match=f"mode {mavutil.mode_mapping_sub[main]}: not flown"):
            requested_mode(base, main, sub)


@pytest.mark.parametrize("args, text", [((CUSTOM, 1), "mode ACRO: not flown"), ((CUSTOM, 7), "mode CIRCLE: not flown"),
                                        ((CUSTOM, 5), "custom mode 5 is not one of ArduSub's"),
                                        ((0, 3), "without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED"),
                                        ((CUSTOM, float("nan")), "whole numbers"), ((CUSTOM, 4, 9), "PX4 mode 4/9")])
def test_a_mode_the_vehicle_does_not_fly_is_refused_saying_why(args, text):
    with pytest.raises(ModeRefused, match=text) as exc:
        requested_mode(*args)
    assert "\n" not in str(exc.value)


@pytest.fixture
def vehicle():
    return LiveVehicle(parse_scenario(SCENARIO, source="live.toml"))


def _fly(v, steps):
    track = []
    for _ in range(steps):
        v.step()
        track.append(v.eta[:3].copy())
    return np.array(track)


def test_auto_flies_the_mission_a_hold_pauses_it_where_it_was_and_auto_resumes_it(vehicle):
    v = vehicle
    with pytest.raises(MissionRefused, match="no mission"):
        v.set_mode("AUTO")
    v.replace_mission(_items(LEGS))
    v.set_mode("AUTO")                         # disarmed: the mode waits for the arming, which starts the mission
    assert v.mode == "AUTO" and not v.started
    v.arm()
    assert v.started
    for _ in range(1000):
        v.step()
        if v.current_seq == 2:                 # past (10, 0, 5), on the way to (20, 10, 5)
            break
    _fly(v, 30)
    assert v.current_seq == 2
    v.set_mode("POSHOLD")
    entered = v.eta[:3].copy()
    track = _fly(v, 600)
    assert v.paused and v.current_seq == 2
    assert np.linalg.norm(track - entered, axis=1).max() < 3.0      # it brakes (from about 1 m/s) and comes back
    np.testing.assert_allclose(track[-1], entered, atol=0.02)       # and holds where the mode was entered
    v.set_mode("ALT_HOLD")                     # another hold: nothing moves
    np.testing.assert_allclose(_fly(v, 50)[-1], entered, atol=0.02)
    v.set_mode("AUTO")
    assert not v.paused
    _fly(v, 1200)
    assert v.finished
    np.testing.assert_allclose(v.eta[:3], LEGS[-1], atol=0.05)


def test_guided_flies_to_its_target_and_surface_ascends(vehicle):
    v = vehicle
    v.replace_mission(_items(LEGS))
    v.arm()
    with pytest.raises(MissionRefused, match="needs mode GUIDED"):
        v.goto((5.0, 5.0, 5.0))
    v.set_mode("GUIDED")
    v.goto((6.0, -4.0, 8.0))
    _fly(v, 1000)
    np.testing.assert_allclose(v.eta[:3], (6.0, -4.0, 8.0), atol=0.02)
    v.set_mode("SURFACE")
    _fly(v, 600)
    np.testing.assert_allclose(v.eta[:3], (6.0, -4.0, 0.0), atol=0.02)
    with pytest.raises(MissionRefused, match="ACRO: not flown"):
        v.set_mode("ACRO")
    assert v.mode == "SURFACE"


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_pymavlink_sees_an_ardusub_and_switches_its_modes_as_it_switches_ardusubs(station):  # noqa: F811
    gs = station()
    beat = gs.wait("HEARTBEAT", timeout=10.0)
    assert (beat.type, beat.autopilot) == (mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert beat.custom_mode == MODES["MANUAL"] and beat.base_mode & CUSTOM
    gs.link.target_system, gs.link.target_component = 1, 1
    assert gs.link.mode_mapping() == {name: number for number, name in mavutil.mode_mapping_sub.items()}
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    assert gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED

    def switch(name):
        gs.link.set_mode(name)                 # pymavlink's own: DO_SET_MODE with ArduSub's number
        ack = gs.wait("COMMAND_ACK", timeout=5.0, where=lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
        return None if ack is None else ack.result

    assert switch("AUTO") == mavlink.MAV_RESULT_ACCEPTED
    assert gs.wait("HEARTBEAT", timeout=5.0, where=lambda m: m.custom_mode == MODES["AUTO"]) is not None
    assert _reached(gs, 1) is not None
    assert switch("POSHOLD") == mavlink.MAV_RESULT_ACCEPTED
    beat = gs.wait("HEARTBEAT", timeout=5.0, where=lambda m: m.custom_mode == MODES["POSHOLD"])
    assert beat is not None and not beat.base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    t0 = gs.seen["LOCAL_POSITION_NED"][-1].time_boot_ms        # 60 s of simulated time on (however busy the
    assert gs.wait("LOCAL_POSITION_NED", timeout=180.0, where=lambda m: m.time_boot_ms >= t0 + 60_000)   # machine)
    held = np.array([(m.x, m.y, m.z) for m in gs.seen["LOCAL_POSITION_NED"] if m.time_boot_ms >= t0 + 50_000])
    assert len(held) > 10 and np.ptp(held, axis=0).max() < 0.05              # holding, the last 10 s
    assert switch("ACRO") == mavlink.MAV_RESULT_DENIED
    assert any("ACRO: not flown" in text for text in gs.texts)     # the reason, sent before the ACK
    # the same switch as a COMMAND_INT, and SET_MODE as MAVProxy's older form sends it
    gs.link.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, CUSTOM,
                                 MODES["AUTO"], 0, 0, 0, 0, 0)
    ack = gs.wait("COMMAND_ACK", timeout=5.0, where=lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _reached(gs, len(LEGS) - 1) is not None                 # resumed, to the end
    gs.link.mav.set_mode_send(1, CUSTOM, MODES["STABILIZE"])
    assert gs.wait("HEARTBEAT", timeout=5.0, where=lambda m: m.custom_mode == MODES["STABILIZE"]) is not None
    assert math.isfinite(gs.seen["LOCAL_POSITION_NED"][-1].x)


def test_nan_is_not_set_in_every_unused_parameter_and_a_hold_time_is_taken():
    from test_live import LIMITS, _item

    from auvtrack.live.mission import SpeedChange, WayPoint, item_meaning

    nan = float("nan")
    item = dataclasses.replace(_item(x=4.0, y=2.0, z=6.0, p1=nan, p2=nan), param3=nan, param4=nan)
    assert item_meaning(item, **LIMITS) == WayPoint((4.0, 2.0, 6.0), None, 0.0)     # MAVSDK's unset fields
    assert item_meaning(_item(x=4.0, z=6.0, p1=2.5), **LIMITS).hold == 2.5
    assert item_meaning(_item(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, p2=nan), **LIMITS) == SpeedChange(None)


def test_the_vehicle_stops_at_a_hold_way_point_for_its_hold_time_then_flies_on(vehicle):
    from test_live import _item

    v = vehicle
    items = _items(LEGS)
    hold = 8.0
    items[2] = _item(seq=2, x=LEGS[2][0], y=LEGS[2][1], z=LEGS[2][2], p1=hold)
    v.replace_mission(items)
    v.arm()
    v.set_mode("AUTO")
    assert v.planned[-1].seq == 2 and not v.finished           # the planner has the way-points up to the hold
    rest = []                                                  # the reference at rest at the hold way-point
    for _ in range(2500):
        v.step()
        eta_d, rate_d = v.reference
        rest.append(bool(np.abs(rate_d).max() == 0.0 and np.linalg.norm(eta_d[:3] - LEGS[2]) < 1e-9))
        if v.finished and v.controller.reference.at_rest:
            break
    held = max(len(run) for run in "".join("x" if r else " " for r in rest).split())
    # it stopped there for the hold time, then flew on: the clock starts the step after the reference comes to rest,
    # and the way-points after it enter the reference's window (3 rows) the step after the clock ends
    assert hold <= held * v.T <= hold + 5 * v.T
    assert v.finished
    np.testing.assert_allclose(v.eta[:3], LEGS[-1], atol=0.05)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_what_a_ground_station_reads_at_connect_sensors_home_and_capabilities(station):
    from test_live import HOME

    gs = station()
    status = gs.wait("SYS_STATUS", timeout=10.0)
    sensors = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
               | mavlink.MAV_SYS_STATUS_SENSOR_GPS)               # the scenario has a [home]: a global position
    for field in ("onboard_control_sensors_present", "onboard_control_sensors_enabled",
                  "onboard_control_sensors_health"):
        assert getattr(status, field) & sensors == sensors, field
    loops = mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    assert status.onboard_control_sensors_enabled & loops == 0                 # disarmed: no loop runs
    assert status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK     # armable
    assert gs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    armed = gs.wait("SYS_STATUS", timeout=5.0, where=lambda m: m.onboard_control_sensors_enabled & loops == loops)
    assert armed is not None
    assert gs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == \
        mavlink.MAV_RESULT_ACCEPTED
    home = gs.wait("HOME_POSITION", timeout=5.0)
    assert (home.latitude, home.longitude, home.altitude) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7), 0)
    assert gs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
        mavlink.MAV_RESULT_ACCEPTED
    version = gs.wait("AUTOPILOT_VERSION", timeout=5.0)
    for cap in (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2):
        assert version.capabilities & cap
    assert gs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_RAW_IMU) == mavlink.MAV_RESULT_DENIED
    # the current item, set before the start, as MISSION_SET_CURRENT and as DO_SET_MISSION_CURRENT
    assert gs.upload(_wire(LEGS)) == mavlink.MAV_MISSION_ACCEPTED
    gs.link.mav.mission_set_current_send(1, 1, 3)
    assert gs.wait("MISSION_CURRENT", timeout=5.0, where=lambda m: m.seq == 3) is not None
    assert gs.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == mavlink.MAV_RESULT_ACCEPTED
    assert gs.wait("MISSION_CURRENT", timeout=5.0, where=lambda m: m.seq == 2) is not None
    assert gs.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 9) == mavlink.MAV_RESULT_DENIED


@contextlib.contextmanager
def _recorded_server():
    """A server of the test scenario whose sends are recorded: (server, sent messages, STATUSTEXT texts)."""
    from test_live import _free_udp_port, _Recorder

    from auvtrack.live.server import MavlinkServer

    server = MavlinkServer(LiveVehicle(parse_scenario(SCENARIO, source="live.toml")),
                           f"udpout:127.0.0.1:{_free_udp_port()}")
    try:
        server.mav = rec = _Recorder()
        told = []
        server.statustext = lambda severity, text: told.append(text)
        yield server, rec, told
    finally:
        server.close()


def test_the_planners_warnings_reach_the_pilot_once_each_and_speed_minus_one_changes_nothing():
    with _recorded_server() as (server, rec, told):
        v = server.vehicle
        # a 2 mm leg between two long ones: planned, with the planner's warnings that the path strays around it
        v.replace_mission(_items([(0, 0, 5), (30, 10, 5), (30.002, 10, 5), (60, 10, 5)]))
        v.arm()
        server._command(_Cmd(mavlink.MAV_CMD_MISSION_START), (0.0,) * 7)
        for _ in range(3):
            server.after_step()
        strays = [t for t in told if t.startswith("planner: item ") and "strays" in t]
        # once for each way-point that made the path stray (2 and 3), though the upload was planned three times
        assert [t.split(":")[1] for t in strays] == [" item 2", " item 3"]
        speed = v._speed
        rec.sent.clear()
        server._command(_Cmd(mavlink.MAV_CMD_DO_CHANGE_SPEED), (0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        assert ("command_ack", (mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_RESULT_ACCEPTED)) in rec.sent
        assert v._speed == speed and "speed unchanged" in told[-1]


class _Cmd:
    """A command message as the server reads it (its command number)."""

    def __init__(self, command):
        self.command = command


def test_the_current_mission_item_can_be_set_before_the_start_and_while_flying(vehicle):
    v = vehicle
    v.replace_mission(_items(LEGS))
    with pytest.raises(MissionRefused, match="allowed: 0 .. 4"):
        v.set_current(5)
    v.set_current(3)                           # the mission begins at item 3: (30, 10, 5)
    assert v.current_seq == 3
    v.arm()
    v.set_mode("AUTO")
    track = _fly(v, 700)
    assert v.reached[0] == 3 and 1 not in v.reached and 2 not in v.reached
    assert np.linalg.norm(track - LEGS[1], axis=1).min() > 1.0      # it did not pass item 1 on its way
    v.reached.clear()
    v.set_current(1)                           # back to item 1 (it stops and turns there), then on through 2, 3, 4
    _fly(v, 3000)
    assert v.reached[:1] == [1] and v.finished
    np.testing.assert_allclose(v.eta[:3], LEGS[-1], atol=0.05)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_tcp_link_outlives_a_ground_station_that_leaves_and_comes_back(tmp_path):
    """``--mavlink tcp:``: the ground station (a listener here) closes its connection and its listening socket for
    3 s, then listens again: the vehicle flies on (no traceback), says so once, and its heartbeats come back."""
    import socket
    import subprocess
    import sys
    import time

    from test_live import _free_tcp_port

    def listen(port):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(1)
        s.settimeout(120)
        return s

    def heartbeats(conn, seconds):
        parser, beats, end = mavlink.MAVLink(None), 0, time.monotonic() + seconds
        conn.settimeout(0.2)
        while time.monotonic() < end:
            try:
                data = conn.recv(4096)
            except TimeoutError:
                continue
            for msg in parser.parse_buffer(data) or []:
                beats += msg.get_type() == "HEARTBEAT"
        return beats

    scenario = tmp_path / "live.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    port = _free_tcp_port()
    server = listen(port)
    proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "serve", str(scenario), "--mavlink",
                             f"tcp:127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        conn, _ = server.accept()
        assert heartbeats(conn, 3.0) >= 2
        conn.close()
        server.close()                          # the ground station is gone altogether
        time.sleep(3.0)
        assert proc.poll() is None              # flying on
        server = listen(port)
        conn, _ = server.accept()               # the vehicle calls again
        assert heartbeats(conn, 3.0) >= 2
        conn.close()
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
        server.close()
    assert "Traceback" not in err
    # said once each time it went and once each time it came back (the test's own close at its end may add a pair)
    events = ["gone" if "end of the link is gone" in line else "back" for line in err.splitlines()
              if "end of the link is gone" in line or "the link is back" in line]
    assert events[:2] == ["gone", "back"] and all(a != b for a, b in zip(events, events[1:]))


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_tcpin_link_takes_a_ground_station_that_comes_back(tmp_path):
    import socket
    import subprocess
    import sys
    import time

    from test_live import _free_tcp_port

    def session(port, seconds=2.0):
        for _ in range(240):                    # the vehicle listens once it has compiled
            try:
                conn = socket.create_connection(("127.0.0.1", port), timeout=1.0)
                break
            except OSError:
                time.sleep(0.5)
        parser, beats, end = mavlink.MAVLink(None), 0, time.monotonic() + seconds
        conn.settimeout(0.2)
        while time.monotonic() < end:
            try:
                beats += sum(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(conn.recv(4096)) or [])
            except TimeoutError:
                pass
        conn.close()
        return beats

    scenario = tmp_path / "live.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    port = _free_tcp_port()
    proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "serve", str(scenario), "--mavlink",
                             f"tcpin:127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert session(port) >= 1
        time.sleep(2.0)
        assert proc.poll() is None
        assert session(port) >= 1               # the ground station, connected again
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err


def test_do_reposition_flies_to_a_global_target_in_guided():
    from test_live import HOME

    from auvtrack.live.geodesy import ned_to_geodetic

    with _recorded_server() as (server, rec, told):
        v = server.vehicle
        v.arm()
        lat, lon = ned_to_geodetic(8.0, -6.0, HOME)

        def reposition(flags, lat, lon, alt):
            msg = mavlink.MAVLink_command_int_message(1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                      mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1.0, flags, 0.0,
                                                      float("nan"), int(round(lat * 1e7)), int(round(lon * 1e7)), alt)
            rec.sent.clear()
            server._on_command_int(msg)
            return [args[1] for name, args in rec.sent if name == "command_ack"][-1]

        assert reposition(0, lat, lon, -7.0) == mavlink.MAV_RESULT_DENIED          # MANUAL, no mode change asked
        assert "needs mode GUIDED" in told[-1]
        far = ned_to_geodetic(9000.0, 0.0, HOME)
        assert reposition(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, *far, -7.0) == mavlink.MAV_RESULT_DENIED
        assert "north of home" in told[-1] and v.mode == "MANUAL"
        assert reposition(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, lat, lon, -7.0) == mavlink.MAV_RESULT_ACCEPTED
        assert v.mode == "GUIDED"
        _fly(v, 1200)
        np.testing.assert_allclose(v.eta[:3], (8.0, -6.0, 7.0), atol=0.02)        # 1e-7 deg is about 1 cm
