"""``auvtrack serve SCENARIO --mavlink ADDRESS``: a simulated vehicle that a ground station tasks over MAVLink.

The scenario gives the vehicle, the plant, the controller, the disturbances and the
current; its first way-point is where the vehicle starts, and its ``[home]`` (latitude,
longitude) places the NED origin on the Earth.  The mission comes from the ground
station (:mod:`auvtrack.live.server` lists the messages).
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``auvtrack serve``."""
    p = sub.add_parser(
        "serve", help="fly a scenario's vehicle as a MAVLink vehicle that ground-control software tasks",
        description="Fly the scenario's vehicle with the real-time controller, in real time or faster, as a MAVLink "
                    "vehicle (MAV_TYPE_SUBMARINE): a ground station (QGroundControl, pymavlink) uploads a mission, "
                    "arms and starts it, and adds way-points while the vehicle moves. Ctrl-C stops it.")
    p.add_argument("scenario", metavar="SCENARIO.toml", help="a scenario file, or the name of a shipped one")
    p.add_argument("--mavlink", required=True, metavar="ADDRESS",
                   help="udpout:HOST:PORT (send to a ground station listening there, e.g. udpout:127.0.0.1:14550), "
                        "udpin:HOST:PORT (listen), tcpin:HOST:PORT or tcp:HOST:PORT; loopback only, unless "
                        "--allow-remote")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow an address that is not a loopback address (anyone who reaches it can command the "
                        "vehicle, unless --signing-key)")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="accept only MAVLink 2 messages signed with the key of this passphrase file (the key is "
                        "SHA-256 of its first line, as MAVProxy and QGroundControl derive it)")
    p.add_argument("--heartbeat-timeout", type=float, default=5.0,
                   help="seconds without a ground-station heartbeat before the failsafe: the vehicle flies to its "
                        "last known way-point and holds (default 5)")
    p.add_argument("--acceptance-radius", type=float, default=1.0,
                   help="distance [m] at which a way-point is reached (default 1; an item's param2 overrides it)")
    p.add_argument("--duration", type=float, default=None,
                   help="stop after this many simulated seconds (default: run until stopped)")
    p.add_argument("--web", metavar="HOST:PORT", default=None,
                   help="also serve the live view at http://HOST:PORT/ (the page of auvtrack view, updated 10 times "
                        "a second over a WebSocket; read-only); loopback only, unless --allow-remote")
    p.add_argument("--system-id", type=int, default=1, help="the vehicle's MAVLink system id (default 1)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from auvtrack.errors import ConfigurationError
    from auvtrack.io.scenario import find_scenario
    from auvtrack.live.link import check_address, signing_key
    from auvtrack.live.server import MavlinkServer, check_options
    from auvtrack.live.vehicle import LiveVehicle

    address = check_address(args.mavlink, allow_remote=args.allow_remote)
    check_options(args.speed, args.heartbeat_timeout)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigurationError(f"--duration {args.duration}; allowed: a number of seconds > 0", field="duration")
    if not 1 <= args.system_id <= 255:
        raise ConfigurationError(f"--system-id {args.system_id}; allowed: 1 to 255", field="system_id")
    key = signing_key(args.signing_key) if args.signing_key else None
    scenario = find_scenario(args.scenario)
    vehicle = LiveVehicle(scenario, acceptance_radius=args.acceptance_radius)
    vehicle.warm_up()
    web = None
    if args.web is not None:
        from auvtrack.live.web import WebView, check_web_address

        check_web_address(args.web, allow_remote=args.allow_remote)
    server = MavlinkServer(vehicle, address, speed=args.speed, signing_key=key,
                           heartbeat_timeout=args.heartbeat_timeout, system_id=args.system_id)
    if args.web is not None:
        try:
            web = WebView(vehicle, args.web, allow_remote=args.allow_remote)
        except BaseException:
            server.close()
            raise
        server.web = web
        print(f"auvtrack serve: the live view is at {web.url}", file=sys.stderr, flush=True)
    print(f"auvtrack serve: {vehicle.vehicle.name} on {address} ({server.describe()}); start at "
          f"{vehicle.eta[:3].tolist()} m NED{'' if vehicle.home is None else f', home {vehicle.home}'}; "
          "Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        server.run(args.duration)
    finally:
        server.close()
        print(f"auvtrack serve: stopped at t = {vehicle.t:.1f} s after {server.steps} steps"
              f"{f', {server.late_steps} times more than 1 s behind' if server.late_steps else ''}",
              file=sys.stderr, flush=True)
    return 0
