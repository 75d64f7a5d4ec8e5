"""Flight modes as ArduSub numbers them on the wire, and the requests ground stations send to switch them.

The served vehicle says MAV_AUTOPILOT_ARDUPILOTMEGA and MAV_TYPE_SUBMARINE in its heartbeat
and ArduSub's custom mode numbers (pymavlink's ``mavutil.mode_mapping_sub``, the ``SUB_MODE``
enum of the ardupilotmega dialect), so that QGroundControl, MAVProxy and MAVSDK show and
switch its modes as they do a BlueROV2's:

==========  ==  =====================================================================
mode        #   here
==========  ==  =====================================================================
STABILIZE   0   hold the pose where the mode was entered (the mission pauses)
ALT_HOLD    2   hold the pose where the mode was entered (the mission pauses)
AUTO        3   fly the mission (start it, or resume it from where it paused)
GUIDED      4   hold, and fly to each target (SET_POSITION_TARGET_LOCAL_NED, DO_REPOSITION)
SURFACE     9   ascend to the surface above the vehicle, and hold there
POSHOLD     16  hold the pose where the mode was entered (the mission pauses)
MANUAL      19  hold the pose where the mode was entered (the mission pauses)
ACRO, CIRCLE    refused: a body-rate and a circling mode the tracking controller does not fly
==========  ==  =====================================================================

A request comes as SET_MODE (base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, the custom
mode) or as MAV_CMD_DO_SET_MODE (param1 the base mode, param2 the custom mode).  Clients
written for PX4 send its main and sub modes instead: in SET_MODE the custom mode
main << 16 | sub << 24, in DO_SET_MODE param2 the main mode and param3 the sub mode; those
are taken for the ArduSub mode they mean (AUTO/MISSION: AUTO, AUTO/LOITER or POSCTL: POSHOLD,
OFFBOARD: GUIDED, AUTO/RTL or AUTO/LAND: SURFACE, ALTCTL: ALT_HOLD, MANUAL: MANUAL,
STABILIZED: STABILIZE).  A DO_SET_MODE without a sub mode (param3 = 0) is ArduSub's number,
as ArduSub reads it (PX4's POSCTL, 3, would be ArduSub's AUTO), except PX4's OFFBOARD (6, a
number ArduSub does not use).
"""

from __future__ import annotations

__all__ = ["MODES", "FLOWN", "ModeRefused", "mode_name", "requested_mode"]

#: ArduSub's custom mode numbers (ArduSub's mode.h; pymavlink's mode_mapping_sub)
MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "CIRCLE": 7, "SURFACE": 9,
         "POSHOLD": 16, "MANUAL": 19}
#: the modes the served vehicle flies (see the module's table)
FLOWN = ("MANUAL", "STABILIZE", "ALT_HOLD", "POSHOLD", "AUTO", "GUIDED", "SURFACE")
#: the modes that hold the pose where they were entered
HOLDS = ("MANUAL", "STABILIZE", "ALT_HOLD", "POSHOLD")
#: PX4's (main, sub) custom modes, as MAVSDK and other PX4 clients send them, to the ArduSub mode they mean
PX4 = {(1, 0): "MANUAL", (2, 0): "ALT_HOLD", (3, 0): "POSHOLD", (4, 3): "POSHOLD", (4, 4): "AUTO",
       (4, 5): "SURFACE", (4, 6): "SURFACE", (6, 0): "GUIDED", (7, 0): "STABILIZE"}
_CUSTOM_MODE_ENABLED = 1
_NAMES = {number: name for name, number in MODES.items()}


class ModeRefused(Exception):
    """A mode request the vehicle does not take: its text says why."""


def mode_name(number: int) -> str:
    """The ArduSub mode of a custom mode number (``ModeRefused`` for one ArduSub does not have)."""
    if number not in _NAMES:
        raise ModeRefused(f"custom mode {number} is not one of ArduSub's ({_listed()})")
    return _NAMES[number]


def requested_mode(base_mode: float, custom_mode: float, sub_mode: float = 0.0) -> str:
    """The mode a SET_MODE (``base_mode``, ``custom_mode``) or a DO_SET_MODE (param1, param2, param3) asks for.

    Raises
    ------
    ModeRefused
        For a request that names no mode, a mode ArduSub does not have, or one this vehicle does not fly.
    """
    values = (base_mode, custom_mode, sub_mode)
    if not all(isinstance(v, (int, float)) and v == v and 0 <= v < 2 ** 32 and float(v).is_integer() for v in values):
        raise ModeRefused(f"mode request {list(values)}: base, custom and sub mode must be whole numbers >= 0")
    base, custom, sub = (int(v) for v in values)
    if not base & _CUSTOM_MODE_ENABLED:
        raise ModeRefused(f"base mode {base} without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: the modes are ArduSub's "
                          f"custom modes ({_listed()})")
    if custom > 0xFFFF:                     # PX4's encoding in SET_MODE: main << 16 | sub << 24
        custom, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        return _px4(custom, sub)
    if sub or custom == 6:                  # a sub mode given, or PX4's OFFBOARD (ArduSub has no mode 6)
        return _px4(custom, sub)
    name = mode_name(custom)
    if name not in FLOWN:
        raise ModeRefused(f"mode {name}: not flown by this vehicle; allowed: {', '.join(FLOWN)}")
    return name


def _px4(main: int, sub: int) -> str:
    name = PX4.get((main, sub))
    if name is None:
        raise ModeRefused(f"PX4 mode {main}/{sub}: no ArduSub mode this vehicle flies means it; allowed: ArduSub's "
                          f"{_listed()}, or PX4's AUTO/MISSION, AUTO/LOITER, POSCTL, OFFBOARD, AUTO/RTL, ALTCTL, "
                          "MANUAL, STABILIZED")
    return name


def _listed() -> str:
    return ", ".join(f"{name} = {number}" for name, number in MODES.items() if name in FLOWN)
