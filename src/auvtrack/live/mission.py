"""Mission items as a ground station sends them, and what they mean to the online planner.

An item is kept as it arrived (its MAVLink fields), so that a download returns what was
uploaded; :func:`item_meaning` reads it once, checks it and gives either a way-point (a
NED position [m]) or a speed change, or the ``MAV_MISSION_RESULT`` that refuses it:

=================================  ==========================================================
``MAV_CMD_NAV_WAYPOINT`` (16)      a way-point; frames ``MAV_FRAME_LOCAL_NED`` (x, y, z [m],
                                   z down) and the global frames (latitude, longitude; depth =
                                   −altitude, home at the sea surface: ``MAV_FRAME_GLOBAL``,
                                   ``GLOBAL_RELATIVE_ALT`` and their ``_INT`` forms)
``MAV_CMD_DO_CHANGE_SPEED`` (178)  the surge speed [m/s] (param2) of the way-points after it
                                   (param2 = −1: no change)
=================================  ==========================================================

param1 of a way-point is its hold time [s]: the vehicle stops there and holds that long
before it flies on (0: it passes); param2 its acceptance radius [m] (0: the server's);
params 3 and 4 (pass radius, yaw) are ignored.  NaN in a parameter is MAVLink's "not set":
the parameter's default (0, the server's radius; a DO_CHANGE_SPEED of NaN, as one of −1, is no
change).  A coordinate that is not a
finite number, a depth above the surface or below ``max_depth``, or a position farther from
home than ``max_range``, is refused with the result that names the parameter.
"""

from __future__ import annotations

import dataclasses
import math

from auvtrack.live.geodesy import geodetic_to_ned

__all__ = ["Item", "WayPoint", "SpeedChange", "ItemRefused", "item_meaning", "result_name", "MAX_HOLD"]

#: the longest hold at a way-point [s] (a day)
MAX_HOLD = 86400.0


def _mav():
    from auvtrack.live.link import mavlink_module

    return mavlink_module()


@dataclasses.dataclass(frozen=True)
class Item:
    """One mission item as received (``MISSION_ITEM_INT`` fields; ``MISSION_ITEM``'s are converted)."""

    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int                 # local frames: metres x 1e4; global frames: degrees x 1e7
    y: int
    z: float
    autocontinue: int = 1

    @classmethod
    def from_message(cls, msg) -> Item:
        """An item of a ``MISSION_ITEM_INT`` or ``MISSION_ITEM`` message (the float form scaled to the int one).

        Raises
        ------
        ItemRefused
            For a float-form x or y that is not a finite number (``MAV_MISSION_INVALID_PARAM5_X``/``6_Y``).
        """
        m = _mav()
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            scale = 1e7 if msg.frame in _GLOBAL_FRAMES(m) else 1e4
            for name, v, code in (("x", x, m.MAV_MISSION_INVALID_PARAM5_X), ("y", y, m.MAV_MISSION_INVALID_PARAM6_Y)):
                if not math.isfinite(v) or abs(v * scale) >= 2 ** 31:
                    raise ItemRefused(code, f"item {msg.seq}: {name} = {v!r} is not a finite coordinate")
            x, y = int(round(x * scale)), int(round(y * scale))
        return cls(seq=int(msg.seq), frame=int(msg.frame), command=int(msg.command), param1=float(msg.param1),
                   param2=float(msg.param2), param3=float(msg.param3), param4=float(msg.param4), x=int(x), y=int(y),
                   z=float(msg.z), autocontinue=int(msg.autocontinue))

    def send(self, mav, target_system: int, target_component: int, *, as_int: bool = True) -> None:
        """Send the item as ``MISSION_ITEM_INT`` (a download), or as ``MISSION_ITEM`` (floats: the int form's x, y
        unscaled) to a ground station that asked with MISSION_REQUEST."""
        if as_int:
            mav.mission_item_int_send(target_system, target_component, self.seq, self.frame, self.command, 0,
                                      self.autocontinue, self.param1, self.param2, self.param3, self.param4,
                                      self.x, self.y, self.z, 0)
            return
        scale = 1e7 if self.frame in _GLOBAL_FRAMES(_mav()) else 1e4
        mav.mission_item_send(target_system, target_component, self.seq, self.frame, self.command, 0,
                              self.autocontinue, self.param1, self.param2, self.param3, self.param4,
                              self.x / scale, self.y / scale, self.z, 0)


@dataclasses.dataclass(frozen=True)
class WayPoint:
    position: tuple[float, float, float]      # NED [m]
    acceptance_radius: float | None           # [m]; None: the server's
    hold: float = 0.0                         # [s] at the way-point before the vehicle flies on; 0: it passes


@dataclasses.dataclass(frozen=True)
class SpeedChange:
    speed: float | None                       # [m/s]; None: no change


class ItemRefused(Exception):
    """An item the vehicle does not take: ``code`` is its ``MAV_MISSION_RESULT``, ``text`` says why."""

    def __init__(self, code: int, text: str):
        super().__init__(text)
        self.code, self.text = code, text


def _GLOBAL_FRAMES(m):
    return {m.MAV_FRAME_GLOBAL, m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_INT,
            m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


def result_name(code: int) -> str:
    """The ``MAV_MISSION_RESULT`` name of a code (for messages)."""
    m = _mav()
    entry = m.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else str(code)


def item_meaning(item: Item, *, home: tuple[float, float] | None, max_range: float, max_depth: float,
                 max_speed: float):
    """A :class:`WayPoint` or a :class:`SpeedChange` for ``item``, or :class:`ItemRefused` with its result."""
    m = _mav()
    where = f"item {item.seq}"
    if item.command == m.MAV_CMD_DO_CHANGE_SPEED:
        v = item.param2
        if v == -1.0 or v != v:                                   # -1 or NaN (not set): no change
            return SpeedChange(None)
        if not (math.isfinite(v) and 0.0 < v <= max_speed):
            raise ItemRefused(m.MAV_MISSION_INVALID_PARAM2, f"{where}: speed {v!r} m/s; allowed: (0, {max_speed:g}]")
        return SpeedChange(float(v))
    if item.command != m.MAV_CMD_NAV_WAYPOINT:
        raise ItemRefused(m.MAV_MISSION_UNSUPPORTED, f"{where}: command {item.command} is not supported; allowed: "
                          "NAV_WAYPOINT (16), DO_CHANGE_SPEED (178)")
    hold = item.param1 if item.param1 == item.param1 else 0.0    # NaN: not set
    if not (math.isfinite(hold) and 0.0 <= hold <= MAX_HOLD):
        raise ItemRefused(m.MAV_MISSION_INVALID_PARAM1, f"{where}: hold time {item.param1!r} s; allowed: "
                          f"[0, {MAX_HOLD:g}] s (or NaN, not set)")
    radius = item.param2 if (item.param2 == item.param2 and item.param2 > 0.0) else None
    if not math.isfinite(item.z):
        raise ItemRefused(m.MAV_MISSION_INVALID_PARAM7, f"{where}: z = {item.z!r} is not a finite number")
    if item.frame == m.MAV_FRAME_LOCAL_NED:
        north, east, depth = item.x / 1e4, item.y / 1e4, item.z
    elif item.frame in _GLOBAL_FRAMES(m):
        if home is None:
            raise ItemRefused(m.MAV_MISSION_UNSUPPORTED_FRAME, f"{where}: a global frame needs the scenario's [home] "
                              "(latitude, longitude); allowed without it: MAV_FRAME_LOCAL_NED")
        lat, lon = item.x / 1e7, item.y / 1e7
        if not -90.0 <= lat <= 90.0:
            raise ItemRefused(m.MAV_MISSION_INVALID_PARAM5_X, f"{where}: latitude {lat:g} deg; allowed: [-90, 90]")
        if not -180.0 <= lon <= 180.0:
            raise ItemRefused(m.MAV_MISSION_INVALID_PARAM6_Y, f"{where}: longitude {lon:g} deg; allowed: [-180, 180]")
        north, east = geodetic_to_ned(lat, lon, home)
        depth = -item.z                      # altitude above the sea surface (home) -> depth
    else:
        raise ItemRefused(m.MAV_MISSION_UNSUPPORTED_FRAME, f"{where}: frame {item.frame} is not supported; allowed: "
                          "MAV_FRAME_LOCAL_NED (1) and the global frames (0, 3, 5, 6)")
    if abs(north) > max_range:
        raise ItemRefused(m.MAV_MISSION_INVALID_PARAM5_X, f"{where}: {north:.1f} m north of home; allowed: "
                          f"within {max_range:g} m")
    if abs(east) > max_range:
        raise ItemRefused(m.MAV_MISSION_INVALID_PARAM6_Y, f"{where}: {east:.1f} m east of home; allowed: "
                          f"within {max_range:g} m")
    if not 0.0 <= depth <= max_depth:
        raise ItemRefused(m.MAV_MISSION_INVALID_PARAM7, f"{where}: depth {depth:g} m; allowed: [0, {max_depth:g}] m "
                          "(0 is the surface)")
    return WayPoint((float(north), float(east), float(depth)), radius, float(hold))
